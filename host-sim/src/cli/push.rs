//! `host-sim demo` and `host-sim push`.

use super::*;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Debug, Clone)]
pub(crate) struct PushCli {
    #[command(flatten)]
    pub(crate) push: PushShape,
    #[command(flatten)]
    pub(crate) files: host_sim::push::PlantFiles,
    /// Seconds simulated after the push starts (at most 600).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true, value_parser = run_length)]
    pub(crate) after: f64,
    /// No-step mode: balance with the ankles only.
    #[arg(long)]
    pub(crate) no_step: bool,
    /// Steps allowed (default unlimited; --no-step means 0).
    #[arg(long)]
    pub(crate) max_steps: Option<u32>,
    /// Footsteps the PR-MPC plans ahead: 1 (the paper's 1-step rows) or 2 (its 2-step rows;
    /// the last step allowed is planned with 1).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub(crate) lookahead: u8,
    /// Swing durations [s] to choose from per step (up to 4): the PR-MPC is solved for each at
    /// the trigger and the step takes the cheapest optimal one (default: the configured swing).
    #[arg(long, num_args = 1..=4)]
    pub(crate) swing_candidates: Vec<f64>,
    /// Replanning during the step (every 8 balance ticks through the shift and the swing), or
    /// only when the step is triggered (the paper's experiments).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub(crate) replan: OnOff,
    /// Cross-over steps: the other foot crossing in front of or behind the stance foot is
    /// planned beside the side step, and the cheaper plan is taken (off: side steps only).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub(crate) cross_over: OnOff,
    /// Sensor-noise seed (default: the one in plant.toml).
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Plant masses relative to the controller's model.
    #[arg(long, default_value_t = host_sim::push::DEFAULT_PLANT_MASS_SCALE, allow_negative_numbers = true, value_parser = positive)]
    pub(crate) plant_mass_scale: f64,
    /// Physics rate [Hz]: 20000 is the reference; 10000 runs the same model at twice the step,
    /// about twice as fast (compare with --compare-reference). Multiples of 10 kHz that divide
    /// 1 MHz, up to 200000.
    #[arg(long, default_value_t = host_sim::sim_hal::PHYSICS_HZ, value_parser = physics_rate)]
    pub(crate) physics_hz: u64,
    /// The plant's fast kernel (block-structured ABA, musl sincos, one-exp tanh; the same
    /// model, other rounding, ~1.2× faster) instead of the reference every documented figure was
    /// measured with.
    #[arg(long)]
    pub(crate) fast_plant: bool,
    /// Physics engine under the plant: ours, or MuJoCo 3.17 (needs host-sim built with
    /// `--features mujoco` after `.ci/install-mujoco`).
    #[arg(long, value_enum, default_value_t = host_sim::engine::EngineKind::Native)]
    pub(crate) engine: host_sim::engine::EngineKind,
    /// Also run the push at the 20 kHz reference (reference kernel), and there once more with
    /// the next sensor-noise seed, and print how far the trajectories are apart (the second
    /// difference is the closed loop's own run-to-run spread, the scale to judge the first by).
    #[arg(long)]
    pub(crate) compare_reference: bool,
    /// Output folder (CSV, plots, animation).
    #[arg(long, default_value = "out/push")]
    pub(crate) out: PathBuf,
}

/// Prints a line; a closed stdout (e.g. piped into `head`) is not an error worth a panic.
pub(crate) fn push_command(
    a: &host_sim::push::PushArgs,
    out: &std::path::Path,
    compare: bool,
) -> Status {
    say(&format!(
        "simulating {:.1} s with the firmware controller behind the HAL ({} kHz physics on the {} engine, {} kHz servo, {} Hz balance)...",
        a.end_s(),
        a.plant.physics_hz as f64 / 1000.0,
        a.plant.engine.name(),
        hal::SERVO_HZ as f64 / 1000.0,
        hal::BALANCE_HZ
    ));
    let started = std::time::Instant::now();
    // run.mcap is written while the loop runs (on the idle core), the rest after it.
    let (cl, o) = host_sim::push::run_push_writing(a, out).map_err(usage)?;
    let run_s = started.elapsed().as_secs_f64();
    say(&host_sim::push::describe(a, &o));
    let swing = cl.swing_report();
    if !swing.is_empty() {
        say(
            "swing leg, peak over the swings against the hydraulics (no-load speed at full opening):",
        );
        for j in &swing {
            say(&format!(
                "  {:<14} {:5.2} rad/s of {:5.2} ({:3.0} %), valve {:3.0} % open",
                j.name,
                j.peak_speed,
                j.no_load_speed,
                100.0 * j.peak_speed / j.no_load_speed,
                100.0 * j.peak_opening
            ));
        }
    }
    host_sim::push::write_outputs_with(&cl, out, false)?;
    let total_s = started.elapsed().as_secs_f64();
    let sim_s = a.end_s();
    say(&format!(
        "wrote {0}/run.csv, {0}/run.mcap, {0}/com_cop.png|svg, {0}/topdown.png|svg, {0}/animation.html",
        out.display()
    ));
    say(&format!(
        "wall time: closed loop {run_s:.2} s ({:.1}× real time), outputs {:.2} s; {:.1}× real time in all",
        sim_s / run_s,
        total_s - run_s,
        sim_s / total_s
    ));
    if compare && !print_reference_comparison(a, &cl, &o)? {
        return Ok(ExitCode::FAILURE);
    }
    Ok(status(o.recovered))
}

/// `push --compare-reference`: the run against the 20 kHz reference and the reference's own
/// spread; false if the outcomes differ, an error if a run failed.
pub(crate) fn print_reference_comparison(
    a: &host_sim::push::PushArgs,
    cl: &host_sim::closed_loop::ClosedLoop,
    o: &host_sim::closed_loop::Outcome,
) -> anyhow::Result<bool> {
    let c = host_sim::push::compare_with_reference(a, &cl.log)?;
    let kind = |o: &host_sim::closed_loop::Outcome| {
        format!(
            "{}, {} step(s)",
            if o.recovered { "recovered" } else { "fell" },
            o.steps
        )
    };
    let ref_khz = host_sim::sim_hal::PHYSICS_HZ as f64 / 1000.0;
    say(&format!(
        "against the {ref_khz} kHz reference ({}): this run at {} kHz on the {} kernel, and for scale the reference with seed {} ({})",
        kind(&c.reference),
        a.plant.physics_hz as f64 / 1000.0,
        a.plant.kernel.name(),
        c.next_seed_value,
        kind(&c.next_seed)
    ));
    let (r, s) = (&c.rate, &c.seed);
    for (name, unit, x, y) in [
        ("COM position", "mm", 1e3 * r.com_m, 1e3 * s.com_m),
        (
            "COM velocity",
            "mm/s",
            1e3 * r.com_vel_mps,
            1e3 * s.com_vel_mps,
        ),
        ("pelvis position", "mm", 1e3 * r.pelvis_m, 1e3 * s.pelvis_m),
        ("pelvis tilt", "mrad", 1e3 * r.tilt_rad, 1e3 * s.tilt_rad),
        (
            "foot normal forces (RMS)",
            "N",
            r.foot_fz_rms_n,
            s.foot_fz_rms_n,
        ),
        (
            "touchdown times",
            "ms",
            1e3 * r.touchdown_s,
            1e3 * s.touchdown_s,
        ),
    ] {
        say(&format!(
            "  {name:<26} max |Δ| {x:8.2} {unit:<5} (next seed {y:8.2} {unit})"
        ));
    }
    let same = o.recovered == c.reference.recovered && o.steps == c.reference.steps;
    say(&format!(
        "  outcome: {} ({} here, {} at the reference)",
        if same { "identical" } else { "DIFFERENT" },
        kind(o),
        kind(&c.reference)
    ));
    Ok(same)
}

/// `host-sim demo`: the default push, recovered with a step.
pub(crate) fn demo(
    files: host_sim::push::PlantFiles,
    seed: Option<u64>,
    engine: host_sim::engine::EngineKind,
    out: &Path,
) -> Status {
    push_command(
        &host_sim::push::PushArgs {
            plant: host_sim::push::PlantArgs {
                files,
                seed,
                engine: engine.check_available()?,
                ..host_sim::push::PlantArgs::default()
            },
            ..host_sim::push::PushArgs::default()
        },
        out,
        false,
    )
}

/// `host-sim push`.
pub(crate) fn run(p: &PushCli) -> Status {
    let d = host_sim::push::ControllerArgs::default();
    let a = host_sim::push::PushArgs {
        pushes: vec![p.push.push()],
        after_s: p.after,
        controller: host_sim::push::ControllerArgs {
            max_steps: if p.no_step {
                0
            } else {
                p.max_steps.unwrap_or(d.max_steps)
            },
            lookahead: p.lookahead,
            swing_candidates_s: host_sim::push::swing_candidates(&p.swing_candidates)
                .map_err(usage)?,
            replan_every_ticks: match p.replan {
                OnOff::On => d.replan_every_ticks,
                OnOff::Off => 0,
            },
            cross_over: p.cross_over == OnOff::On,
        },
        plant: host_sim::push::PlantArgs {
            mass_scale: p.plant_mass_scale,
            seed: p.seed,
            physics_hz: p.physics_hz,
            kernel: host_sim::sim::Kernel::fast_if(p.fast_plant),
            engine: p.engine.check_available()?,
            files: p.files.clone(),
        },
    };
    push_command(&a, &p.out, p.compare_reference)
}
