//! A campaign's files: the manifest, runs.jsonl, runs.csv, summary.json/.md, the worst runs'
//! re-runs, and the merge of shards.

use super::plot::write_campaign_plots;
use super::run::{Base, Record, Shard, rerun};
use super::spec::Spec;
use super::summary::{Summary, markdown, scalars, summarise, worst};
use crate::error::Error;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `campaign.json` in an output folder: what the records there are of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The spec, with `--runs`/`--seed` applied.
    pub spec: Spec,
    /// The slice this folder holds.
    pub shard: Shard,
    /// The spec's file as given on the command line (for the reproduce commands).
    pub spec_path: String,
    /// `--runs`, if given.
    pub runs_override: Option<usize>,
    /// `--seed`, if given.
    pub seed_override: Option<u64>,
    /// `--urdf` / `--plant`, if given.
    pub files: crate::harness::push::PlantFiles,
}

impl Manifest {
    /// The command that reruns run `k` with its full outputs.
    pub fn reproduce(&self, k: usize) -> String {
        let mut c = format!("host-sim campaign {} --only-run {k}", self.spec_path);
        if let Some(n) = self.runs_override {
            c.push_str(&format!(" --runs {n}"));
        }
        if let Some(s) = self.seed_override {
            c.push_str(&format!(" --seed {s}"));
        }
        if let Some(p) = &self.files.urdf {
            c.push_str(&format!(" --urdf {}", p.display()));
        }
        if let Some(p) = &self.files.plant {
            c.push_str(&format!(" --plant {}", p.display()));
        }
        c.push_str(&format!(" --out out/campaign-run-{k}"));
        c
    }
}

/// Re-runs the `n` [`worst`] of `records` alone and writes each one's full outputs (run.csv,
/// run.mcap, plots, animation) into `out/worst/run-K/`; an error if a re-run does not give
/// its record again (every run is a function of its seed). Returns the runs written.
pub fn write_worst(
    spec: &Spec,
    base: &Base,
    records: &[Record],
    n: usize,
    out: &Path,
) -> Result<Vec<usize>, Error> {
    let mut written = Vec::new();
    for r in worst(records, n) {
        let (cl, again) = rerun(spec, base, r.run)?;
        if again != *r {
            return Err(Error::invalid(
                format!("campaign run {}", r.run),
                "did not reproduce its record when re-run alone",
            ));
        }
        crate::harness::push::write_outputs(
            &cl,
            &out.join("worst").join(format!("run-{}", r.run)),
        )?;
        written.push(r.run);
    }
    Ok(written)
}

/// Writes `campaign.json`, `runs.jsonl`, `runs.csv`, `summary.json`, `summary.md` and the plots
/// into `dir`; returns the summary.
pub fn write_outputs(
    dir: &std::path::Path,
    m: &Manifest,
    records: &[Record],
) -> Result<Summary, Error> {
    std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
    let s = summarise(&m.spec, records);
    let files = [
        ("campaign.json", pretty(m)?),
        ("runs.jsonl", jsonl(records)?),
        ("runs.csv", csv(records)),
        ("summary.json", pretty(&s)?),
        ("summary.md", markdown(&s, records, &|k| m.reproduce(k))),
    ];
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(Error::io(&path))?;
    }
    write_campaign_plots(dir, &m.spec, &s, records)?;
    Ok(s)
}

/// Pretty JSON with a trailing newline.
pub(crate) fn pretty<T: Serialize>(v: &T) -> Result<String, Error> {
    Ok(serde_json::to_string_pretty(v)? + "\n")
}

/// Reads the folders of a campaign's slices: their manifests must agree (spec, files) and their
/// runs must cover the campaign once each. Returns the whole campaign's manifest and the
/// records in run order.
pub fn merge(dirs: &[std::path::PathBuf]) -> Result<(Manifest, Vec<Record>), Error> {
    let mut manifest: Option<Manifest> = None;
    let mut records = Vec::new();
    let invalid = |why: String| Err(Error::invalid("campaign merge", why));
    for d in dirs {
        let read = |name: &str| {
            let path = d.join(name);
            std::fs::read_to_string(&path).map_err(Error::io(&path))
        };
        let m: Manifest = serde_json::from_str(&read("campaign.json")?)
            .map_err(Error::parse(d.join("campaign.json").display().to_string()))?;
        match &manifest {
            None => manifest = Some(m.clone()),
            Some(first) => {
                let same = Manifest {
                    shard: first.shard,
                    ..m.clone()
                } == *first;
                if !same {
                    return invalid(format!(
                        "{} is not a slice of the same campaign as {} (spec, seed, runs or plant files differ)",
                        d.display(),
                        dirs[0].display()
                    ));
                }
            }
        }
        let rs = read_jsonl(&read("runs.jsonl")?)
            .map_err(Error::parse(d.join("runs.jsonl").display().to_string()))?;
        records.extend(
            rs.into_iter()
                .filter(|r| m.shard.runs(m.spec.runs).contains(&r.run)),
        );
    }
    let Some(mut m) = manifest else {
        return invalid("no folders".into());
    };
    records.sort_by_key(|r| r.run);
    let runs: Vec<usize> = records.iter().map(|r| r.run).collect();
    if let Some(w) = runs.windows(2).find(|w| w[0] == w[1]) {
        return invalid(format!("run {} is in two folders", w[0]));
    }
    if let Some(k) = (0..m.spec.runs).find(|k| runs.binary_search(k).is_err()) {
        return invalid(format!(
            "run {k} of {} is in no folder (a slice is missing or unfinished)",
            m.spec.runs
        ));
    }
    m.shard = Shard::ALL;
    Ok((m, records))
}

/// `runs.jsonl` text: one record per line, sorted by run.
pub fn jsonl(records: &[Record]) -> Result<String, Error> {
    let mut rs: Vec<&Record> = records.iter().collect();
    rs.sort_by_key(|r| r.run);
    let mut out = String::new();
    for r in rs {
        out.push_str(&serde_json::to_string(r)?);
        out.push('\n');
    }
    Ok(out)
}

/// Reads `runs.jsonl`; errors name the line.
pub fn read_jsonl(text: &str) -> Result<Vec<Record>, Error> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(Error::parse(format!("line {}", i + 1))))
        .collect()
}

/// `runs.csv`'s columns of one record as (name, value), in order; the header and every row come
/// from this one list. Names carry their unit (`max_com_speed_mps`), as the record's fields do.
fn csv_columns(r: &Record) -> Vec<(String, String)> {
    let o = &r.outcome;
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
    let mut columns = vec![
        ("run".to_string(), r.run.to_string()),
        ("sensor_seed".to_string(), r.params.sensor_seed.to_string()),
    ];
    columns.extend(
        scalars(&r.params)
            .into_iter()
            .map(|(name, v)| (name, v.to_string())),
    );
    for (name, value) in [
        ("recovered", o.recovered.to_string()),
        ("steps", o.steps.to_string()),
        ("max_com_speed_mps", opt(o.max_com_speed_mps)),
        ("min_pelvis_height_m", opt(o.min_pelvis_height_m)),
        ("max_pelvis_tilt_rad", opt(o.max_pelvis_tilt_rad)),
        ("max_foot_slip_m", opt(o.max_foot_slip_m)),
        ("safe_mode_entries", o.safe_mode_entries.to_string()),
        ("non_optimal_plans", o.non_optimal_plans.to_string()),
        ("contact_failures", o.contact_failures.to_string()),
        ("ik_failures", o.ik_failures.to_string()),
        ("valve_isolations", o.valve_isolations.to_string()),
        (
            "valve_isolations_while_up",
            o.valve_isolations_while_up.to_string(),
        ),
        ("out_of_range_commands", o.out_of_range_commands.to_string()),
        ("nan_commands", o.nan_commands.to_string()),
        ("panicked", o.panicked.to_string()),
        (
            "error",
            o.error.as_deref().unwrap_or("").replace([',', '\n'], " "),
        ),
    ] {
        columns.push((name.to_string(), value));
    }
    columns
}

/// `runs.csv` text: one row per run (in run order), every sampled value and outcome as a column
/// (`csv_columns`); no runs, no text.
pub fn csv(records: &[Record]) -> String {
    let mut rs: Vec<&Record> = records.iter().collect();
    rs.sort_by_key(|r| r.run);
    crate::output::table::csv(rs.into_iter().map(csv_columns))
}
