//! `host-sim campaign SPEC` and `host-sim campaign merge DIR…`.

use super::*;
use anyhow::Context;
use clap::Subcommand;
use host_sim::error::Error;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub(crate) struct CampaignCli {
    #[command(subcommand)]
    pub(crate) merge: Option<CampaignSub>,
    /// The campaign spec (TOML; tests/campaigns/ has the checked-in ones).
    #[arg(required = true)]
    pub(crate) spec: Option<PathBuf>,
    /// Runs (default: the spec's).
    #[arg(long, value_parser = at_least_one())]
    pub(crate) runs: Option<usize>,
    /// Campaign seed (default: the spec's).
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Run only the K-th of N interleaved slices (runs k with k mod N = K); `campaign merge`
    /// joins the slices' folders.
    #[arg(long, value_name = "K/N", value_parser = host_sim::campaign::Shard::parse)]
    pub(crate) shard: Option<host_sim::campaign::Shard>,
    /// Run only run K and write its full outputs (run.csv, plots, animation): the command the
    /// summary prints for each of the worst runs.
    #[arg(long, value_name = "K")]
    pub(crate) only_run: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = at_least_one())]
    pub(crate) threads: Option<usize>,
    /// The plant's fast kernel (the spec's `fast_plant = true`) (block-structured ABA, musl sincos, one-exp tanh; the same
    /// model, other rounding, ~1.2× faster) instead of the reference every documented figure was
    /// measured with.
    #[arg(long)]
    pub(crate) fast_plant: bool,
    /// Physics engine under the plant (the spec's `engine`): ours, or MuJoCo 3.17 (needs
    /// host-sim built with `--features mujoco` after `.ci/install-mujoco`).
    #[arg(long, value_enum)]
    pub(crate) engine: Option<host_sim::engine::EngineKind>,
    /// Physics rate [Hz] (the spec's `physics_hz`; 20000, the reference, by default).
    #[arg(long, value_parser = physics_rate)]
    pub(crate) physics_hz: Option<u64>,
    /// Re-run this many of the worst runs alone and write their full outputs (run.csv,
    /// run.mcap, plots, animation) into OUT/worst/run-K/.
    #[arg(long, default_value_t = 3)]
    pub(crate) worst: usize,
    #[command(flatten)]
    pub(crate) files: host_sim::push::PlantFiles,
    /// Output folder.
    #[arg(long, default_value = "out/campaign")]
    pub(crate) out: PathBuf,
}

#[derive(Subcommand, Debug)]
pub(crate) enum CampaignSub {
    /// Joins the folders of a campaign's `--shard K/N` slices into the summary one process gives.
    Merge {
        /// The slices' folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out/campaign")]
        out: PathBuf,
    },
}

pub(crate) fn campaign_command(c: CampaignCli) -> Status {
    use host_sim::campaign::{self as camp, Manifest, Shard};
    if let Some(CampaignSub::Merge { dirs, out }) = c.merge {
        let (manifest, records) = camp::merge(&dirs)?;
        print_campaign(&out, &camp::write_outputs(&out, &manifest, &records)?);
        return Ok(ExitCode::SUCCESS);
    }
    let path = c.spec.context("campaign: a SPEC.toml is needed")?;
    let text = std::fs::read_to_string(&path).map_err(Error::io(&path))?;
    let mut spec =
        camp::Spec::from_toml(&text).map_err(Error::parse(path.display().to_string()))?;
    if let Some(n) = c.runs {
        spec.runs = n;
    }
    if let Some(s) = c.seed {
        spec.seed = s;
    }
    spec.fast_plant |= c.fast_plant;
    if let Some(e) = c.engine {
        spec.engine = e;
    }
    if let Some(hz) = c.physics_hz {
        spec.physics_hz = hz;
    }
    spec.engine.check_available()?;
    spec.validate()?;
    let manifest = Manifest {
        spec,
        shard: c.shard.unwrap_or(Shard::ALL),
        spec_path: path.display().to_string(),
        runs_override: c.runs,
        seed_override: c.seed,
        files: c.files.clone(),
    };
    let base = camp::Base::load(&c.files)?;
    if let Some(k) = c.only_run {
        if k >= manifest.spec.runs {
            return Err(usage(format!(
                "--only-run {k}: the campaign has {} runs",
                manifest.spec.runs
            )));
        }
        let (cl, record) = camp::rerun(&manifest.spec, &base, k)?;
        host_sim::push::write_outputs(&cl, &c.out)?;
        println!("{}", serde_json::to_string_pretty(&record)?);
        say(&format!(
            "run {k}: {}; wrote {}",
            if record.outcome.recovered {
                "RECOVERED"
            } else {
                "FELL / NOT AT REST"
            },
            c.out.display()
        ));
        return Ok(ExitCode::SUCCESS);
    }
    let threads = c
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let n = manifest.shard.runs(manifest.spec.runs).len();
    say(&format!(
        "campaign {}: {n} of {} runs (shard {}/{}) of {:.1} s on {threads} threads...",
        manifest.spec_path,
        manifest.spec.runs,
        manifest.shard.index,
        manifest.shard.count,
        manifest.spec.push.start_s[1] + manifest.spec.after_s
    ));
    let t0 = std::time::Instant::now();
    let records = camp::run(
        &manifest.spec,
        &base,
        manifest.shard,
        threads,
        &progress_line(t0),
    );
    eprintln!();
    let wall = t0.elapsed().as_secs_f64();
    print_campaign(&c.out, &camp::write_outputs(&c.out, &manifest, &records)?);
    say(&format!(
        "{n} runs in {wall:.0} s on {threads} threads: {:.1} runs per core-minute",
        n as f64 / (wall / 60.0) / threads as f64
    ));
    let worst = camp::write_worst(&manifest.spec, &base, &records, c.worst, &c.out)?;
    if !worst.is_empty() {
        say(&format!(
            "the {} worst runs ({worst:?}) re-run alone and written with run.csv, run.mcap, plots and animation into {}/worst/",
            worst.len(),
            c.out.display()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn print_campaign(out: &Path, summary: &host_sim::campaign::Summary) {
    println!("{}", summary.headline());
    say(&format!(
        "wrote {}/{{runs.jsonl, runs.csv, summary.json, summary.md, success_vs_impulse.png, polar.png}}",
        out.display()
    ));
}
