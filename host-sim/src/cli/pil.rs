//! `host-sim pil`: the push with the firmware image on QEMU.

use super::*;
use clap::ValueEnum;
use host_sim::error::Error;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub(crate) struct PilCli {
    #[command(flatten)]
    pub(crate) push: PushShape,
    #[command(flatten)]
    pub(crate) files: host_sim::push::PlantFiles,
    /// Seconds simulated after the push starts (at most 600).
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true, value_parser = run_length)]
    pub(crate) after: f64,
    /// Plant masses relative to the controller's model.
    #[arg(long, default_value_t = host_sim::push::DEFAULT_PLANT_MASS_SCALE, allow_negative_numbers = true, value_parser = positive)]
    pub(crate) plant_mass_scale: f64,
    /// Emulated board: m7 (mps2-an500, the reference) or m4f (mps2-an386).
    #[arg(long, value_enum, default_value_t = BoardArg::M7)]
    pub(crate) board: BoardArg,
    /// Footsteps the controller plans ahead, in process and on the MCU (2: the image is built
    /// with the `lookahead2` feature).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub(crate) lookahead: u8,
    /// A prebuilt image (default: build firmware/image for the board).
    #[arg(long)]
    pub(crate) image: Option<PathBuf>,
    /// Before every N-th request, send a copy with a flipped bit (the MCU must reject it).
    #[arg(long, default_value_t = 0)]
    pub(crate) corrupt_every: u32,
    /// Before every N-th request, send a copy numbered out of order (the MCU must reject it).
    #[arg(long, default_value_t = 0)]
    pub(crate) reorder_every: u32,
    /// The link's transport: semihosting block transfers over host FIFOs, or UART0 on a socket
    /// (one byte per QEMU event-loop turn, as a serial line; the same frames either way).
    #[arg(long, value_enum, default_value_t = host_sim::pil::Transport::Semihosting)]
    pub(crate) link: host_sim::pil::Transport,
    /// Output folder (the PIL run's CSV, plots, animation, and pil.json with the counts).
    #[arg(long, default_value = "out/pil")]
    pub(crate) out: PathBuf,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum BoardArg {
    M7,
    M4f,
}

pub(crate) fn pil_command(p: &PilCli) -> Status {
    use host_sim::pil::{Board, Injection, PilOptions};
    let a = host_sim::push::PushArgs {
        pushes: vec![p.push.push()],
        after_s: p.after,
        controller: host_sim::push::ControllerArgs {
            lookahead: p.lookahead,
            ..host_sim::push::ControllerArgs::default()
        },
        plant: host_sim::push::PlantArgs {
            mass_scale: p.plant_mass_scale,
            files: p.files.clone(),
            ..host_sim::push::PlantArgs::default()
        },
    };
    let o = PilOptions {
        board: match p.board {
            BoardArg::M7 => Board::CortexM7,
            BoardArg::M4f => Board::CortexM4F,
        },
        image: p.image.clone(),
        inject: Injection {
            corrupt_every: p.corrupt_every,
            reorder_every: p.reorder_every,
        },
        transport: p.link,
    };
    say(&format!(
        "PIL: {:.1} s of simulation, in process and with the firmware on QEMU {} (one link exchange per {} kHz and {} Hz tick)...",
        a.end_s(),
        o.board.qemu_machine().0,
        hal::SERVO_HZ as f64 / 1000.0,
        hal::BALANCE_HZ
    ));
    let r = host_sim::pil::run_pil(&a, &o).map_err(usage)?;
    say(&r.banner);
    say(&format!(
        "in process: {}",
        host_sim::push::describe(&a, &r.host_outcome)
    ));
    say(&format!(
        "on the MCU: {}",
        host_sim::push::describe(&a, &r.pil_outcome)
    ));
    let d = &r.diff;
    say(&format!(
        "trajectory difference over {} samples: COM {:.3e} m, pelvis {:.3e} m, feet {:.3e} m, estimated COM {:.3e} m; {} phase mismatches; {} ticks with telemetry not bit-identical",
        d.samples,
        d.com_m,
        d.pelvis_m,
        d.feet_m,
        d.com_estimate_m,
        d.phase_mismatches,
        r.telemetry_mismatches
    ));
    let bal = print_instruction_counts(&r);
    let l = &r.link;
    say(&format!(
        "link: {} requests, {} bytes; injected {} corrupt + {} out-of-order copies, MCU rejected {} ({} checksum + {} order NAKs), {} other NAKs, {} bad replies; wall {:.1} s ({:.2}x real time)",
        l.requests,
        l.bytes,
        l.injected_corrupt,
        l.injected_reorder,
        r.stats.rejected,
        l.nak_checksum,
        l.nak_order,
        l.nak_other,
        l.bad_replies,
        r.wall_s,
        r.sim_s / r.wall_s
    ));
    host_sim::push::write_outputs(&r.pil, &p.out)?;
    let json = serde_json::json!({
        "board": o.board.qemu_machine().0,
        "banner": r.banner,
        "sim_s": r.sim_s,
        "wall_s": r.wall_s,
        "host_recovered": r.host_outcome.recovered,
        "pil_recovered": r.pil_outcome.recovered,
        "steps": [r.host_outcome.steps, r.pil_outcome.steps],
        "diff": {"samples": d.samples, "com_m": d.com_m, "pelvis_m": d.pelvis_m, "feet_m": d.feet_m,
                 "com_estimate_m": d.com_estimate_m, "phase_mismatches": d.phase_mismatches,
                 "telemetry_mismatches": r.telemetry_mismatches},
        "servo_instructions": r.counts.servo,
        "balance_instructions": bal,
        "balance_planned": r.counts.balance.iter().map(|b| b.planned).collect::<Vec<_>>(),
        "stack_high_water": r.stats.stack_high_water,
        "rejected": r.stats.rejected,
        "injected": l.injected_corrupt + l.injected_reorder,
    });
    let path = p.out.join("pil.json");
    std::fs::write(&path, json.to_string()).map_err(Error::io(&path))?;
    say(&format!(
        "wrote {0}/run.csv, plots, animation.html and pil.json",
        p.out.display()
    ));
    let injected = l.injected_corrupt + l.injected_reorder;
    Ok(status(
        r.host_outcome.recovered == r.pil_outcome.recovered
            && r.host_outcome.steps == r.pil_outcome.steps
            && r.stats.rejected as u64 == injected,
    ))
}

/// Prints the MCU's instruction counts of a PIL run (servo and balance ticks, with and without a
/// plan, the worst planning tick by stage); returns the balance ticks' counts.
fn print_instruction_counts(r: &host_sim::pil::PilRun) -> Vec<u32> {
    use host_sim::pil::percentiles;
    let bal: Vec<u32> = r.counts.balance.iter().map(|b| b.instructions).collect();
    let (with, without) = r.counts.balance_split();
    let (sm, _, sx) = percentiles(&r.counts.servo);
    let (bm, _, bx) = percentiles(&bal);
    let (wm, _, wx) = percentiles(&with);
    let (nm, _, nx) = percentiles(&without);
    say(&format!(
        "instructions on the MCU: servo tick median {sm} / max {sx}; balance tick median {bm} / max {bx} ({} ticks with a plan: median {wm} / max {wx}; without: median {nm} / max {nx}); stack high-water {} bytes",
        with.len(),
        r.stats.stack_high_water
    ));
    if let Some(w) = r
        .counts
        .balance
        .iter()
        .filter(|b| b.planned)
        .max_by_key(|b| b.instructions)
    {
        let parts: Vec<String> = firmware::controller::STAGES
            .iter()
            .zip(w.stages)
            .map(|(n, c)| format!("{n} {c}"))
            .collect();
        say(&format!(
            "the worst balance tick with a plan by stage: {}",
            parts.join(", ")
        ));
    }
    bal
}
