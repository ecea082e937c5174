//! `host-sim model` and `host-sim run --scenario FILE`.

use super::*;
use host_sim::error::Error;
use std::process::ExitCode;

pub(crate) fn model_command(
    urdf: Option<&std::path::Path>,
    json: bool,
    mjcf: Option<&std::path::Path>,
) -> Status {
    use host_sim::dynamics::{Model, PRIMUS_URDF};
    let (model, notes) = match urdf {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| usage(Error::io(path)(e)))?;
            Model::from_urdf_str_noted(&text)
                .map_err(|e| usage(Error::parse(path.display().to_string())(e)))?
        }
        None => Model::from_urdf_str_noted(PRIMUS_URDF)?,
    };
    for n in notes {
        eprintln!("note: {n}");
    }
    if let Some(out) = mjcf {
        let cfg = host_sim::config::PlantConfig::checked_in()?;
        let text = host_sim::mjcf::mjcf(&model, &cfg)?;
        std::fs::write(out, text).map_err(Error::io(out))?;
        eprintln!("wrote {}", out.display());
    }
    if json {
        let json = host_sim::model_info::to_json(&model);
        say(&serde_json::to_string_pretty(&json)?);
    } else {
        say(host_sim::model_info::to_text(&model).trim_end());
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn parameters_command() -> Status {
    say(host_sim::model_info::parameters_markdown()?.trim_end());
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn run_command(path: &std::path::Path, out: &std::path::Path) -> Status {
    let text = std::fs::read_to_string(path).map_err(|e| usage(Error::io(path)(e)))?;
    let scenario = host_sim::scenario::Scenario::from_toml(&text, &path.display().to_string())
        .map_err(usage)?;
    let cfg = host_sim::config::PlantConfig::checked_in()?;
    let bar = indicatif::ProgressBar::new((scenario.duration_s * 1000.0) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} ms simulated ({elapsed})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = std::time::Instant::now();
    let log = host_sim::run::run(host_sim::dynamics::PRIMUS_URDF, &cfg, &scenario, |t| {
        bar.set_position((t * 1000.0) as u64)
    });
    bar.finish_and_clear();
    let log = log?;
    let wall = started.elapsed().as_secs_f64();
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    for (name, text) in [
        ("log.csv", log.csv()),
        ("animation.html", host_sim::animation::html(&log)),
    ] {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(Error::io(&path))?;
    }
    host_sim::plot::write_run_plots(out, &log)?;
    say(&format!(
        "simulated {:.2} s in {wall:.2} s wall ({:.1}× real time); push impulse ({:.2}, {:.2}, {:.2}) N·s",
        scenario.duration_s,
        scenario.duration_s / wall,
        log.impulse_ns[0],
        log.impulse_ns[1],
        log.impulse_ns[2]
    ));
    say(&format!(
        "wrote {}/log.csv, com_cop.png/.svg, topdown.png/.svg, animation.html",
        out.display()
    ));
    Ok(ExitCode::SUCCESS)
}
