//! Declarative parameter tables: each parameter of a configuration file is one line of a
//! [`param_table!`](crate::param_table), and that line makes its serde field, its range check, its
//! row in `docs/parameters.md` and, where the firmware uses it, the constant codegen emits.
//!
//! ```text
//! /// Swing foot clearance above the higher end of the swing.
//! swing_height_m: f64, "m", Range::Within(0.01, 0.3), Estimate => SWING_HEIGHT_M;
//! ```
//!
//! A range may use the whole configuration (the context the table names), so a bound that
//! depends on another key (the robot's weight, the sole's size) is still written once, beside
//! the key it bounds. Relations between keys that are not a range of one of them (`unload_n <
//! contact_n`) are checked by the file's own `validate`.

use std::fmt::Write as _;

/// Where a parameter's value comes from (the reasoning is beside the key in the TOML file).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Stephens & Atkeson 2010.
    Paper,
    /// Exact by definition (standard gravity).
    Exact,
    /// Our choice for a Sarcos-Primus-class robot.
    Estimate,
    /// Chosen by closed-loop measurements on tuning trials (named in the TOML comment).
    Tuned,
    /// A property of the plant, measured or read from its datasheet.
    Measured,
    /// The literature on such robots (named in the TOML comment).
    Literature,
}

impl Source {
    /// The word used in the docs' tables.
    pub fn name(self) -> &'static str {
        match self {
            Source::Paper => "paper",
            Source::Exact => "exact",
            Source::Estimate => "estimate",
            Source::Tuned => "tuned",
            Source::Measured => "measured",
            Source::Literature => "literature",
        }
    }
}

/// The values a parameter may take. Every bound also requires a finite value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Anything of the type (enumerations, seeds).
    Any,
    /// A string that is not empty (a file or link name).
    NonEmpty,
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ the bound.
    AtLeast(f64),
    /// Finite and in `[lo, hi]`.
    Within(f64, f64),
    /// One `[lo, hi]` per element of an array parameter.
    Elementwise(&'static [(f64, f64)]),
}

impl Range {
    /// Checks `v`, the element `index` of its parameter (0 for a scalar); `why` is the reason.
    fn check(self, v: f64, index: usize) -> Result<(), String> {
        let (lo, hi, open) = match self {
            Range::Any | Range::NonEmpty => return Ok(()),
            Range::Positive => (0.0, f64::INFINITY, true),
            Range::AtLeast(lo) => (lo, f64::INFINITY, false),
            Range::Within(lo, hi) => (lo, hi, false),
            Range::Elementwise(bounds) => match bounds.get(index) {
                Some(&(lo, hi)) => (lo, hi, false),
                None => return Err(format!("has more than {} elements", bounds.len())),
            },
        };
        let ok = v.is_finite() && if open { v > lo } else { v >= lo } && v <= hi;
        if ok {
            Ok(())
        } else {
            Err(format!("must be {}, is {v}", self.describe_element(index)))
        }
    }

    /// The range as the docs and the error messages write it.
    pub fn describe(self) -> String {
        match self {
            Range::Elementwise(bounds) => {
                let parts: Vec<String> = bounds
                    .iter()
                    .map(|(lo, hi)| format!("[{lo}, {hi}]"))
                    .collect();
                parts.join(" × ")
            }
            _ => self.describe_element(0),
        }
    }

    fn describe_element(self, index: usize) -> String {
        match self {
            Range::Any => "any".into(),
            Range::NonEmpty => "not empty".into(),
            Range::Positive => "finite and > 0".into(),
            Range::AtLeast(lo) => format!("finite and ≥ {lo}"),
            Range::Within(lo, hi) if lo == hi => format!("= {lo}"),
            Range::Within(lo, hi) => format!("in [{lo}, {hi}]"),
            Range::Elementwise(bounds) => bounds
                .get(index)
                .map_or_else(String::new, |(lo, hi)| format!("in [{lo}, {hi}]")),
        }
    }
}

/// A value outside its parameter's range, with the parameter's key (`balance.ik.weights[2]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Invalid {
    /// The dotted key; an array's element carries its index.
    pub key: String,
    /// What is wrong.
    pub why: String,
}

/// A type a parameter can have.
pub trait ParamValue {
    /// The type as the docs write it.
    fn type_name() -> String;
    /// Checks the value against `range`; `key` names it in the error.
    fn check(&self, key: &str, range: Range) -> Result<(), Invalid>;
    /// The value as a Rust constant: (type, literal), or `None` when it has no constant form.
    fn rust(&self) -> Option<(String, String)>;
    /// The value as the docs write it.
    fn show(&self) -> String;
}

/// `{:?}`: Rust's shortest representation that parses back to the same bits.
fn literal(v: f64) -> String {
    format!("{v:?}")
}

impl ParamValue for f64 {
    fn type_name() -> String {
        "float".into()
    }
    fn check(&self, key: &str, range: Range) -> Result<(), Invalid> {
        range.check(*self, 0).map_err(|why| Invalid {
            key: key.into(),
            why,
        })
    }
    fn rust(&self) -> Option<(String, String)> {
        Some(("f64".into(), literal(*self)))
    }
    fn show(&self) -> String {
        format!("{self}")
    }
}

impl ParamValue for usize {
    fn type_name() -> String {
        "integer".into()
    }
    fn check(&self, key: &str, range: Range) -> Result<(), Invalid> {
        // The integers a configuration holds are far below 2⁵³: exact as f64.
        (*self as f64).check(key, range)
    }
    fn rust(&self) -> Option<(String, String)> {
        Some(("usize".into(), format!("{self}")))
    }
    fn show(&self) -> String {
        format!("{self}")
    }
}

impl ParamValue for u64 {
    fn type_name() -> String {
        "integer".into()
    }
    fn check(&self, key: &str, range: Range) -> Result<(), Invalid> {
        (*self as f64).check(key, range)
    }
    fn rust(&self) -> Option<(String, String)> {
        Some(("u64".into(), format!("{self}")))
    }
    fn show(&self) -> String {
        format!("{self}")
    }
}

impl ParamValue for String {
    fn type_name() -> String {
        "string".into()
    }
    fn check(&self, key: &str, range: Range) -> Result<(), Invalid> {
        if self.is_empty() && range == Range::NonEmpty {
            return Err(Invalid {
                key: key.into(),
                why: "must not be empty".into(),
            });
        }
        Ok(())
    }
    fn rust(&self) -> Option<(String, String)> {
        Some(("&str".into(), format!("{self:?}")))
    }
    fn show(&self) -> String {
        format!("\"{self}\"")
    }
}

impl<const K: usize> ParamValue for [f64; K] {
    fn type_name() -> String {
        format!("{K} floats")
    }
    fn check(&self, key: &str, range: Range) -> Result<(), Invalid> {
        for (i, v) in self.iter().enumerate() {
            range.check(*v, i).map_err(|why| Invalid {
                key: format!("{key}[{i}]"),
                why,
            })?;
        }
        Ok(())
    }
    fn rust(&self) -> Option<(String, String)> {
        let items: Vec<String> = self.iter().map(|v| literal(*v)).collect();
        Some((format!("[f64; {K}]"), format!("[{}]", items.join(", "))))
    }
    fn show(&self) -> String {
        let items: Vec<String> = self.iter().map(|v| format!("{v}")).collect();
        format!("[{}]", items.join(", "))
    }
}

/// One row of a table, as the docs list it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamInfo {
    /// Dotted key (`stepping.swing_height_m`).
    pub key: &'static str,
    /// The value's type.
    pub type_name: String,
    /// SI unit, `""` for a pure number.
    pub unit: &'static str,
    /// Allowed values.
    pub range: Range,
    /// What it is.
    pub doc: &'static str,
    /// Where the value comes from.
    pub source: Source,
    /// The constant codegen emits for the firmware, if any.
    pub constant: Option<&'static str>,
    /// The checked-in value, as the docs write it.
    pub value: String,
}

/// A constant for the firmware's generated tables.
#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    /// Rust name.
    pub name: &'static str,
    /// Doc comment.
    pub doc: String,
    /// Rust type.
    pub ty: String,
    /// Rust literal.
    pub value: String,
}

impl Constant {
    /// The constant as Rust source (`/// doc` and `pub const`).
    pub fn render(&self) -> String {
        format!(
            "/// {}\npub const {}: {} = {};\n",
            self.doc, self.name, self.ty, self.value
        )
    }
}

/// Doc-comment lines as one line of text.
pub fn one_line(doc: &str) -> String {
    let lines: Vec<&str> = doc
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    lines.join(" ")
}

/// The doc of a table row: its doc lines joined, with ", in UNIT" when it has a unit (not in
/// brackets, which rustdoc would take for a link).
pub fn constant_doc(doc: &str, unit: &str) -> String {
    let doc = one_line(doc);
    let doc = doc.trim_end_matches('.');
    if unit.is_empty() {
        format!("{doc}.")
    } else {
        format!("{doc}, in {unit}.")
    }
}

/// A Markdown table of parameter rows: key, value, unit, range, source, firmware constant, doc.
pub fn markdown(rows: &[ParamInfo]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "| key | value | unit | range | source | constant | meaning |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|");
    for r in rows {
        let constant = r.constant.map_or_else(String::new, |c| format!("`{c}`"));
        let _ = writeln!(
            o,
            "| `{}` | {} | {} | {} | {} | {} | {} |",
            r.key,
            r.value,
            r.unit,
            r.range.describe(),
            r.source.name(),
            constant,
            one_line(r.doc).replace('|', "\\|")
        );
    }
    o
}

/// A TOML document's leaf keys, dotted (`mpc.reach.max_step_length_m`), without the tables named in
/// `except` (free-form maps whose keys are data, not parameters), sorted: what a file's tables
/// must have a row for.
pub fn leaf_keys(doc: &toml::Table, except: &[&str]) -> Vec<String> {
    fn walk(prefix: &str, t: &toml::Table, except: &[&str], out: &mut Vec<String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            if except.contains(&key.as_str()) {
                continue;
            }
            match v.as_table() {
                Some(sub) => walk(&key, sub, except, out),
                None => out.push(key),
            }
        }
    }
    let mut out = Vec::new();
    walk("", doc, except, &mut out);
    out.sort();
    out
}

/// Declares a TOML table's struct with one line per parameter (see the [module docs](self)):
///
/// ```text
/// param_table! {
///     /// `[qp]`.
///     pub struct Qp("qp") for cfg: Config {
///         /// Iteration cap of the dual active-set solver.
///         max_iterations: usize, "", Range::Within(1.0, 1e4), Estimate => QP_MAX_ITERATIONS;
///     }
/// }
/// ```
///
/// Each line is `doc, name: type, unit, range, source` and, for a parameter the firmware reads,
/// `=> CONSTANT`. The range is an expression that may use the context (`cfg` above). After the
/// parameters, `extra { … }` declares fields the table holds that are not parameters of the
/// file (sub-tables, values filled in from other files), with their own attributes. The struct
/// gains `params` (its rows for the docs), `check` (every range) and
/// `constants` (what codegen emits).
#[macro_export]
macro_rules! param_table {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident ($prefix:literal) for $ctx:ident : $ctx_ty:ty {
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty, $unit:literal, $range:expr, $source:ident
                    $(=> $constant:ident)? ;
            )*
        }
        $( extra { $( $(#[$xmeta:meta])* $xfield:ident : $xty:ty ),* $(,)? } )?
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        $vis struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
            $( $( $(#[$xmeta])* pub $xfield: $xty, )* )?
        }

        impl $name {
            /// The table's rows for the docs, with this value and the ranges in `context`.
            pub fn params(&self, $ctx: &$ctx_ty) -> Vec<$crate::params::ParamInfo> {
                #[allow(unused_imports)]
                use $crate::params::Range;
                let _ = $ctx;
                vec![$(
                    $crate::params::ParamInfo {
                        key: concat!($prefix, ".", stringify!($field)),
                        type_name: <$ty as $crate::params::ParamValue>::type_name(),
                        unit: $unit,
                        range: $range,
                        doc: concat!($($doc, "\n"),+),
                        source: $crate::params::Source::$source,
                        constant: $crate::param_table!(@constant $($constant)?),
                        value: $crate::params::ParamValue::show(&self.$field),
                    }
                ),*]
            }

            /// Checks every parameter against its range; the error names the key.
            pub fn check(&self, $ctx: &$ctx_ty) -> Result<(), $crate::params::Invalid> {
                #[allow(unused_imports)]
                use $crate::params::Range;
                let _ = $ctx;
                $(
                    $crate::params::ParamValue::check(
                        &self.$field,
                        concat!($prefix, ".", stringify!($field)),
                        $range,
                    )?;
                )*
                Ok(())
            }

            /// The constants the firmware's generated tables carry for this table.
            pub fn constants(&self) -> Vec<$crate::params::Constant> {
                #[allow(unused_mut)]
                let mut out = Vec::new();
                $( $crate::param_table!(@push out, self, $field, $unit, concat!($($doc, "\n"),+) $(, $constant)?); )*
                out
            }
        }
    };
    (@constant) => { None };
    (@constant $c:ident) => { Some(stringify!($c)) };
    (@push $out:ident, $self:ident, $field:ident, $unit:literal, $doc:expr) => {};
    (@push $out:ident, $self:ident, $field:ident, $unit:literal, $doc:expr, $c:ident) => {
        if let Some((ty, value)) = $crate::params::ParamValue::rust(&$self.$field) {
            $out.push($crate::params::Constant {
                name: stringify!($c),
                doc: $crate::params::constant_doc($doc, $unit),
                ty,
                value,
            });
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Ctx {
        hi: f64,
    }

    param_table! {
        /// A test table.
        struct Demo("demo") for ctx: Ctx {
            /// A length.
            length_m: f64, "m", Range::Within(0.0, ctx.hi), Estimate => DEMO_LENGTH_M;
            /// Two gains.
            gains: [f64; 2], "", Range::Elementwise(&[(0.0, 1.0), (0.0, 10.0)]), Tuned;
            /// A count.
            passes: usize, "", Range::Within(1.0, 4.0), Paper => DEMO_PASSES;
        }
    }

    fn demo(text: &str) -> Demo {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn ranges_name_the_key_and_element() {
        let ctx = Ctx { hi: 2.0 };
        let ok = demo("length_m = 1.5\ngains = [0.5, 5.0]\npasses = 2\n");
        assert_eq!(ok.check(&ctx), Ok(()));
        // The bound comes from the context.
        assert_eq!(ok.check(&Ctx { hi: 1.0 }).unwrap_err().key, "demo.length_m");
        let bad = demo("length_m = 1.5\ngains = [0.5, 11.0]\npasses = 2\n");
        let e = bad.check(&ctx).unwrap_err();
        assert_eq!(e.key, "demo.gains[1]");
        assert_eq!(e.why, "must be in [0, 10], is 11");
        let bad = demo("length_m = 1.5\ngains = [0.5, 5.0]\npasses = 5\n");
        assert_eq!(bad.check(&ctx).unwrap_err().key, "demo.passes");
        let nan = Demo {
            length_m: f64::NAN,
            ..ok.clone()
        };
        assert_eq!(nan.check(&ctx).unwrap_err().key, "demo.length_m");
    }

    #[test]
    fn unknown_and_missing_keys_do_not_parse() {
        assert!(toml::from_str::<Demo>("length_m = 1.0\ngains = [0.0, 0.0]\n").is_err());
        assert!(
            toml::from_str::<Demo>("length_m = 1.0\ngains = [0.0, 0.0]\npasses = 1\nx = 1\n")
                .is_err()
        );
    }

    #[test]
    fn constants_and_docs_come_from_the_same_line() {
        let d = demo("length_m = 0.25\ngains = [0.5, 5.0]\npasses = 3\n");
        let consts = d.constants();
        assert_eq!(consts.len(), 2, "gains has no constant");
        assert_eq!(
            consts[0].render(),
            "/// A length, in m.\npub const DEMO_LENGTH_M: f64 = 0.25;\n"
        );
        assert_eq!(
            consts[1].render(),
            "/// A count.\npub const DEMO_PASSES: usize = 3;\n"
        );
        let rows = d.params(&Ctx { hi: 2.0 });
        assert_eq!(rows[1].key, "demo.gains");
        assert_eq!(rows[1].range.describe(), "[0, 1] × [0, 10]");
        assert_eq!(rows[0].range, Range::Within(0.0, 2.0));
        let md = markdown(&rows);
        assert!(md.contains("| `demo.length_m` | 0.25 | m | in [0, 2] | estimate | `DEMO_LENGTH_M` | A length. |"), "{md}");
    }
}
