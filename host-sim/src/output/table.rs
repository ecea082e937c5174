//! The small CSV tables the experiments write (`fig12.csv`, `fig14.csv`, `phase_plane.csv`,
//! a campaign's `runs.csv`): each row is a list of (column name, value), and the header is the
//! first row's names, so a column's name and its value are written in one place.

/// CSV text of `rows`; no rows, no text. Every row must have the first row's columns (checked
/// in debug builds).
pub fn csv<N: AsRef<str>>(rows: impl IntoIterator<Item = Vec<(N, String)>>) -> String {
    let mut out = String::new();
    let mut names: Option<Vec<String>> = None;
    for row in rows {
        let header = names.get_or_insert_with(|| {
            let n: Vec<String> = row.iter().map(|(n, _)| n.as_ref().to_string()).collect();
            out.push_str(&n.join(","));
            out.push('\n');
            n
        });
        debug_assert!(
            row.len() == header.len()
                && row
                    .iter()
                    .zip(header.iter())
                    .all(|((a, _), b)| a.as_ref() == b),
            "a row's columns differ from the header's"
        );
        let values: Vec<&str> = row.iter().map(|(_, v)| v.as_str()).collect();
        out.push_str(&values.join(","));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn header_from_the_first_row_and_one_line_per_row() {
        let rows = (1..=2).map(|k| vec![("k", k.to_string()), ("sq", (k * k).to_string())]);
        assert_eq!(super::csv(rows), "k,sq\n1,1\n2,4\n");
        assert_eq!(super::csv(Vec::<Vec<(&str, String)>>::new()), "");
    }
}
