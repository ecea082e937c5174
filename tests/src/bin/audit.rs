//! `cargo run --release -p verification --bin audit [-- --bless]`: the MCU image's static memory
//! and timing audit, in one command.
//!
//! Builds the firmware image for the reference Cortex-M7 (STM32H743-class layout) and the
//! Cortex-M4F (STM32F405-class), each also with `panic-never` (the link fails if a panicking
//! branch is reachable) and with `-Z emit-stack-sizes` (the static stack bound). Runs on QEMU
//! under `-icount shift=0`: the push-recovery scenario processor-in-the-loop (per-tick instruction
//! counts, painted-stack high-water mark, trajectory against the in-process run) and the 240
//! benchmark plans of `tests/data/prmpc_bench_set.json` (per-axis QP solve and whole plan, cold
//! and warm). Writes `tests/audit/report.md` and `report.json`, compares every figure with its
//! budget and with `tests/audit/blessed.json`, and exits non-zero on a gated budget overrun, a
//! drift beyond a figure's tolerance, or a PIL run that does not reproduce the in-process one.
//! `--bless` rewrites the blessed values from this run (after a deliberate change).

use anyhow::Context;
use firmware::mpc::planner::Lookahead;
use firmware::mpc::{StepPlanner, StepPlanner2};
use firmware::pil::{self, Request, kind};
use host_sim::pil::{
    Board, Injection, LinkClient, PilOptions, QemuImage, Transport, build_image, build_image_with,
    percentiles, repo_root, run_pil,
};
use std::collections::BTreeMap;
use std::process::ExitCode;
use verification::audit::{self, Figure, markdown_table, read_image, stack_bound};

/// Per-joint servo budget (docs/architecture.md).
const SERVO_PER_JOINT: f64 = 200.0;
/// Balance tick worst case, instructions.
const BALANCE_BUDGET: f64 = 1.2e6;
/// QP solve worst case, instructions.
const QP_BUDGET: f64 = 3.0e5;
/// The push of the PIL run planned two footsteps ahead (N·s, from behind): one the M = 2
/// controller catches (`host-sim push --impulse 48 --lookahead 2`).
const LOOKAHEAD2_PUSH_NS: f64 = 48.0;
/// The third PIL run's push: forward-left (heading 45°), one the M = 1 controller catches with a
/// step whose weight shift plans the cross-over candidates (`host-sim push --impulse 70
/// --heading 45`). The other two runs are forward pushes.
const DIAGONAL_PUSH_NS: f64 = 70.0;
const DIAGONAL_PUSH_DEG: f64 = 45.0;

struct Part {
    board: Board,
    key: &'static str,
    name: &'static str,
    flash: f64,
    ram: f64,
    /// Budgets gate the audit (both parts today; a part whose budgets are only reported would say
    /// "not gated" in the report).
    gated: bool,
    /// Seconds simulated after the push in the PIL run.
    pil_after_s: f64,
    /// The balance tick's goal beside the gate (docs/architecture.md, "Target MCU and budgets"):
    /// gated too, on the worst tick of both PIL runs (M = 1 and M = 2 plans).
    balance_goal: f64,
}

const PARTS: [Part; 2] = [
    Part {
        board: Board::CortexM7,
        key: "m7",
        name: "Cortex-M7, STM32H743-class (QEMU mps2-an500), planner in f64",
        flash: 2048.0 * 1024.0,
        ram: 512.0 * 1024.0,
        gated: true,
        pil_after_s: 2.5,
        balance_goal: 250_000.0,
    },
    Part {
        board: Board::CortexM4F,
        key: "m4f",
        name: "Cortex-M4F, STM32F405-class (QEMU mps2-an386), planner in f32",
        flash: 1024.0 * 1024.0,
        ram: 128.0 * 1024.0,
        gated: true,
        pil_after_s: 2.5,
        balance_goal: 350_000.0,
    },
];

struct Figures(Vec<Figure>);

impl Figures {
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        key: String,
        label: String,
        value: f64,
        unit: &str,
        budget: Option<f64>,
        gated: bool,
        tolerance: f64,
    ) {
        self.0.push(Figure {
            key,
            label,
            value,
            unit: unit.into(),
            budget,
            gated,
            tolerance,
        });
    }
}

/// Exact instruction counts drift only when code or toolchain change: 3 %.
const TOL_INSTR: f64 = 0.03;
/// Sizes: 2 %.
const TOL_SIZE: f64 = 0.02;
/// Stack figures: 10 %.
const TOL_STACK: f64 = 0.10;

fn main() -> ExitCode {
    let bless = std::env::args().any(|a| a == "--bless");
    match run(bless) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("audit error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(bless: bool) -> anyhow::Result<bool> {
    let out_dir = repo_root().join("tests/audit");
    std::fs::create_dir_all(&out_dir)?;
    let mut figs = Figures(Vec::new());
    let mut md = String::new();
    let mut details = serde_json::Map::new();
    let mut hard_failures: Vec<String> = Vec::new();
    let set = verification::bench_set::load();
    let set2 = verification::bench_set::load_two_step();
    // The in-process reference of the M7 run (f64 planner), to compare the M4F's f32 loop with.
    let mut f64_log: Option<Vec<host_sim::closed_loop::Sample>> = None;
    let mut reference_outcome: Option<host_sim::closed_loop::Outcome> = None;

    for part in &PARTS {
        let k = part.key;
        eprintln!("== {}", part.name);
        let elf = build_image(part.board, &[])?;
        // 5. No panic path: this build fails to link if any panicking branch is reachable.
        let never = build_image(part.board, &["panic-never"]);
        let no_panic = never.is_ok();
        if let Err(e) = &never {
            hard_failures.push(format!("{k}: a panicking branch is linked: {e}"));
        }
        figs.add(
            format!("{k}.panic_paths"),
            format!("{k}: panicking branches linked (panic-never link)"),
            if no_panic { 0.0 } else { 1.0 },
            "",
            Some(0.0),
            true,
            0.0,
        );

        // 4. Memory.
        let img = read_image(&elf)?;
        let s = &img.sections;
        figs.add(
            format!("{k}.flash"),
            format!("{k}: flash (text + rodata + data)"),
            s.flash() as f64,
            "B",
            Some(part.flash),
            part.gated,
            TOL_SIZE,
        );
        figs.add(
            format!("{k}.text"),
            format!("{k}: .text"),
            s.text as f64,
            "B",
            None,
            false,
            TOL_SIZE,
        );
        figs.add(
            format!("{k}.rodata"),
            format!("{k}: .rodata"),
            s.rodata as f64,
            "B",
            None,
            false,
            TOL_SIZE,
        );
        figs.add(
            format!("{k}.data"),
            format!("{k}: .data"),
            s.data as f64,
            "B",
            None,
            false,
            TOL_SIZE,
        );
        figs.add(
            format!("{k}.bss"),
            format!("{k}: .bss + .uninit"),
            s.bss as f64,
            "B",
            None,
            false,
            TOL_SIZE,
        );
        figs.add(
            format!("{k}.heap_symbols"),
            format!("{k}: heap allocator symbols linked"),
            img.heap_symbols.len() as f64,
            "",
            Some(0.0),
            true,
            0.0,
        );
        let stack_room = part.ram - s.static_ram() as f64;

        // Static stack bound: the same build with .stack_sizes.
        let ss_elf = build_image_with(part.board, &[], true)?;
        let ss = read_image(&ss_elf)?;
        let reset = ss
            .function("Reset")
            .context("no Reset handler in the image")?
            .addr;
        let bound = stack_bound(&ss, reset);
        let on_byte = ss
            .functions
            .iter()
            // Legacy or v0 mangling: `firmware::pil::Server::on_byte` / `<firmware::pil::Server>::on_byte::<…>`.
            .find(|f| f.name.contains("firmware::pil::Server") && f.name.contains("::on_byte"))
            .map(|f| stack_bound(&ss, f.addr));
        if bound.recursive {
            hard_failures.push(format!("{k}: the call graph has a cycle; no stack bound"));
        }
        figs.add(
            format!("{k}.stack_bound"),
            format!("{k}: stack bound from Reset (emit-stack-sizes + call graph)"),
            bound.bytes as f64,
            "B",
            Some(stack_room),
            part.gated,
            TOL_STACK,
        );
        if let Some(b) = &on_byte {
            figs.add(
                format!("{k}.stack_bound_tick"),
                format!("{k}: stack bound of one request (Server::on_byte)"),
                b.bytes as f64,
                "B",
                Some(stack_room),
                part.gated,
                TOL_STACK,
            );
        }

        // 2/3. PIL run: outcome vs in process, per-tick counts, painted stack.
        eprintln!(
            "   PIL push-recovery run ({:.1} s simulated)",
            1.0 + part.pil_after_s
        );
        let a = host_sim::push::PushArgs {
            after_s: part.pil_after_s,
            ..Default::default()
        };
        let r = run_pil(
            &a,
            &PilOptions {
                board: part.board,
                image: Some(elf.clone()),
                inject: Injection {
                    corrupt_every: 499,
                    reorder_every: 997,
                },
                transport: Transport::Semihosting,
            },
        )?;
        let same = r.diff.com_m == 0.0
            && r.diff.pelvis_m == 0.0
            && r.diff.feet_m == 0.0
            && r.telemetry_mismatches == 0;
        let injected = r.link.injected_corrupt + r.link.injected_reorder;
        if r.host_outcome.recovered != r.pil_outcome.recovered
            || r.host_outcome.steps != r.pil_outcome.steps
        {
            hard_failures.push(format!("{k}: PIL outcome differs from in process"));
        }
        if r.stats.rejected as u64 != injected {
            hard_failures.push(format!(
                "{k}: MCU rejected {} of {injected} injected frames",
                r.stats.rejected
            ));
        }
        let servo: Vec<u32> = r.counts.servo.clone();
        let (with, without) = r.counts.balance_split();
        let (sm, _, sx) = percentiles(&servo);
        let (wm, _, wx) = percentiles(&with);
        let (nm, _, nx) = percentiles(&without);
        let nj = hal::N_JOINTS as f64;
        figs.add(
            format!("{k}.servo_max"),
            format!("{k}: 5 kHz servo tick, worst"),
            sx as f64,
            "instr",
            Some(SERVO_PER_JOINT * nj),
            part.gated,
            TOL_INSTR,
        );
        figs.add(
            format!("{k}.servo_per_joint_max"),
            format!("{k}: 5 kHz servo tick, worst per joint"),
            (sx as f64 / nj).round(),
            "instr",
            Some(SERVO_PER_JOINT),
            part.gated,
            TOL_INSTR,
        );
        figs.add(
            format!("{k}.servo_median"),
            format!("{k}: 5 kHz servo tick, median"),
            sm as f64,
            "instr",
            None,
            false,
            TOL_INSTR,
        );
        figs.add(
            format!("{k}.balance_qp_max"),
            format!(
                "{k}: 400 Hz balance tick with a PR-MPC solve, worst ({} ticks)",
                with.len()
            ),
            wx as f64,
            "instr",
            Some(BALANCE_BUDGET),
            part.gated,
            TOL_INSTR,
        );
        figs.add(
            format!("{k}.balance_qp_median"),
            format!("{k}: 400 Hz balance tick with a PR-MPC solve, median"),
            wm as f64,
            "instr",
            None,
            false,
            TOL_INSTR,
        );
        figs.add(
            format!("{k}.balance_noqp_max"),
            format!(
                "{k}: 400 Hz balance tick without a solve, worst ({} ticks)",
                without.len()
            ),
            nx as f64,
            "instr",
            Some(BALANCE_BUDGET),
            part.gated,
            TOL_INSTR,
        );
        figs.add(
            format!("{k}.balance_noqp_median"),
            format!("{k}: 400 Hz balance tick without a solve, median"),
            nm as f64,
            "instr",
            None,
            false,
            TOL_INSTR,
        );
        let startup = r
            .banner
            .split("start-up used ")
            .nth(1)
            .and_then(|t| t.split(')').next())
            .and_then(|t| t.trim().parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        figs.add(
            format!("{k}.stack_painted_run"),
            format!("{k}: painted-stack high-water, whole PIL run (≤ 64 B of it unpainted margin)"),
            r.stats.stack_high_water as f64,
            "B",
            Some(stack_room),
            part.gated,
            TOL_STACK,
        );
        figs.add(
            format!("{k}.stack_painted_startup"),
            format!("{k}: painted-stack high-water, start-up (≤ 64 B of it unpainted margin)"),
            startup,
            "B",
            Some(stack_room),
            part.gated,
            TOL_STACK,
        );
        // The measurement must not exceed the bound (the paint leaves 64 B under the stack pointer
        // it starts from, which then count as used).
        for (what, used) in [
            ("run", r.stats.stack_high_water as f64),
            ("start-up", startup),
        ] {
            if used.is_nan() || used > (bound.bytes + 64) as f64 {
                hard_failures.push(format!(
                    "{k}: painted stack ({what}) {used} B exceeds the static bound {} B",
                    bound.bytes
                ));
            }
        }

        // 3. The QP over the fixed instance sets: one and two footsteps of lookahead.
        let (qemu, stream) = QemuImage::boot(&elf, part.board, Transport::Semihosting)?;
        let mut c = LinkClient::new(stream, Injection::default());
        eprintln!("   {} benchmark plans, cold and warm", set.len());
        let one = bench_set_on_mcu(&mut c, &set, 1, part.board.plans_in_f32())?;
        eprintln!("   {} two-step benchmark plans, cold and warm", set2.len());
        let two = bench_set_on_mcu(&mut c, &set2, 2, part.board.plans_in_f32())?;
        drop(qemu);
        for (b, what) in [(&one, "benchmark"), (&two, "two-step benchmark")] {
            if b.mismatches > 0 {
                hard_failures.push(format!(
                    "{k}: {} {what} plans differ from the host's planner",
                    b.mismatches
                ));
            }
        }
        for (b, tag, what) in [(&one, "", ""), (&two, "2", ", M = 2")] {
            let (qm, qp99, qx) = percentiles(&b.qp_cold);
            let (wqm, _, wqx) = percentiles(&b.qp_warm);
            let (pm, _, px) = percentiles(&b.plan_cold);
            let (wpm, _, wpx) = percentiles(&b.plan_warm);
            let rows: [(&str, String, u32, Option<f64>); 9] = [
                (
                    "qp_cold_max",
                    format!(
                        "QP solve (one axis{what}), cold, worst of {}",
                        b.qp_cold.len()
                    ),
                    qx,
                    Some(QP_BUDGET),
                ),
                (
                    "qp_cold_p99",
                    format!("QP solve (one axis{what}), cold, p99"),
                    qp99,
                    None,
                ),
                (
                    "qp_cold_median",
                    format!("QP solve (one axis{what}), cold, median"),
                    qm,
                    None,
                ),
                (
                    "qp_warm_max",
                    format!("QP solve (one axis{what}), warm from the previous tick, worst"),
                    wqx,
                    Some(QP_BUDGET),
                ),
                (
                    "qp_warm_median",
                    format!("QP solve (one axis{what}), warm, median"),
                    wqm,
                    None,
                ),
                (
                    "plan_cold_max",
                    format!("whole plan (both axes{what}), cold, worst"),
                    px,
                    None,
                ),
                (
                    "plan_cold_median",
                    format!("whole plan (both axes{what}), cold, median"),
                    pm,
                    None,
                ),
                (
                    "plan_warm_max",
                    format!("whole plan (both axes{what}), warm, worst"),
                    wpx,
                    None,
                ),
                (
                    "plan_warm_median",
                    format!("whole plan (both axes{what}), warm, median"),
                    wpm,
                    None,
                ),
            ];
            for (key, label, value, budget) in rows {
                let key = key.replacen('_', &format!("{tag}_"), 1);
                figs.add(
                    format!("{k}.{key}"),
                    format!("{k}: {label}"),
                    value as f64,
                    "instr",
                    budget,
                    part.gated && budget.is_some(),
                    TOL_INSTR,
                );
            }
        }
        // A second PIL run with the controller planning two footsteps ahead (the image built
        // with `lookahead2`): a push it catches with an M = 2 plan, bit-identical in process.
        eprintln!("   PIL run planning two footsteps ahead");
        let elf2 = build_image(part.board, &["lookahead2"])?;
        let a2 = host_sim::push::PushArgs {
            after_s: part.pil_after_s,
            controller: host_sim::push::ControllerArgs {
                lookahead: 2,
                ..Default::default()
            },
            ..host_sim::push::PushArgs::with_push(host_sim::push::Push::forward(LOOKAHEAD2_PUSH_NS))
        };
        let r2 = clean_pil_run(&a2, part.board, elf2)?;
        if !same_as_in_process(&r2) {
            hard_failures.push(format!(
                "{k}: the two-footstep PIL run differs from in process"
            ));
        }
        let (with2, without2) = r2.counts.balance_split();
        let (wm2, _, wx2) = percentiles(&with2);
        let (_, _, nx2) = percentiles(&without2);
        figs.add(
            format!("{k}.balance_qp2_max"),
            format!(
                "{k}: 400 Hz balance tick with an M = 2 PR-MPC solve, worst ({} ticks, {LOOKAHEAD2_PUSH_NS} N·s push planned two footsteps ahead)",
                with2.len()
            ),
            wx2 as f64,
            "instr",
            Some(BALANCE_BUDGET),
            part.gated,
            TOL_INSTR,
        );
        figs.add(
            format!("{k}.balance_qp2_median"),
            format!("{k}: 400 Hz balance tick with an M = 2 PR-MPC solve, median"),
            wm2 as f64,
            "instr",
            None,
            false,
            TOL_INSTR,
        );
        // A third PIL run, a diagonal push: its tick is reported beside the goal, not gated.
        eprintln!("   PIL run with a diagonal push");
        let a3 = host_sim::push::PushArgs {
            after_s: part.pil_after_s,
            ..host_sim::push::PushArgs::with_push(
                host_sim::push::Push::forward(DIAGONAL_PUSH_NS).toward(DIAGONAL_PUSH_DEG),
            )
        };
        let r3 = clean_pil_run(&a3, part.board, elf.clone())?;
        if !same_as_in_process(&r3) {
            hard_failures.push(format!("{k}: the diagonal PIL run differs from in process"));
        }
        let (with3, without3) = r3.counts.balance_split();
        let (_, _, wx3) = percentiles(&with3);
        let (_, _, nx3) = percentiles(&without3);
        figs.add(
            format!("{k}.balance_diagonal_max"),
            format!(
                "{k}: 400 Hz balance tick, worst of a diagonal push's PIL run ({DIAGONAL_PUSH_NS} N·s at {DIAGONAL_PUSH_DEG}°; {}; reported against the goal, not gated)",
                if r3.pil_outcome.recovered { "recovered" } else { "not at rest" }
            ),
            wx3.max(nx3) as f64,
            "instr",
            Some(part.balance_goal),
            false,
            TOL_INSTR,
        );
        figs.add(
            format!("{k}.balance_goal"),
            format!("{k}: 400 Hz balance tick, worst of both PIL runs, against the goal"),
            wx.max(nx).max(wx2).max(nx2) as f64,
            "instr",
            Some(part.balance_goal),
            part.gated,
            TOL_INSTR,
        );
        let mismatches = one.mismatches;
        let mismatches2 = two.mismatches;

        // Details for the report.
        let layout = img.words_of("CONTROLLER_LAYOUT", 12).unwrap_or_default();
        let mut sect = format!(
            "\n## {}\n\nImage: `{}`\n\n{}\n\nSections: .text {} B, .rodata {} B, .data {} B, .bss {} B → flash {} B of {} B, static RAM {} B of {} B (stack room {} B).\n\nStatics (RAM, from the symbol table):\n\n| symbol | bytes |\n|---|---:|\n",
            part.name,
            elf.strip_prefix(repo_root()).unwrap_or(&elf).display(),
            r.banner,
            s.text,
            s.rodata,
            s.data,
            s.bss,
            s.flash(),
            part.flash,
            s.static_ram(),
            part.ram,
            stack_room
        );
        for (n, b) in img.statics.iter().filter(|x| x.1 >= 16) {
            sect.push_str(&format!("| `{n}` | {b} |\n"));
        }
        sect.push_str("\nThe controller static by module (sizes compiled into the image, `CONTROLLER_LAYOUT`):\n\n| part | bytes |\n|---|---:|\n");
        for ((name, _), b) in firmware::controller::MEMORY_MAP.iter().zip(layout.iter()) {
            sect.push_str(&format!("| {name} | {b} |\n"));
        }
        sect.push_str(&format!(
            "\nStack: bound from Reset {} B{}; painted high-water {} B over the PIL run, {} B at start-up. Deepest path from Reset: {}.\nFunctions on reachable paths without a `.stack_sizes` entry (compiler intrinsics, taken as 0 B): {}.\nReachable functions with indirect calls (not followed; boot-banner formatting only): {}.\n",
            bound.bytes,
            on_byte.as_ref().map_or(String::new(), |b| format!(", of one request {} B", b.bytes)),
            r.stats.stack_high_water,
            startup,
            bound.path.iter().map(|(n, b)| format!("`{n}` ({b})")).collect::<Vec<_>>().join(" → "),
            if bound.unknown.is_empty() { "none".into() } else { bound.unknown.join(", ") },
            if bound.indirect.is_empty() { "none".into() } else { bound.indirect.join(", ") },
        ));
        if let Some(b) = &on_byte
            && !b.indirect.is_empty()
        {
            hard_failures.push(format!(
                "{k}: a request's call graph has indirect calls: {:?}",
                b.indirect
            ));
        }
        sect.push_str(&format!(
            "\nPIL ({} N·s push, {:.1} s): in process {} / on the MCU {}; trajectories {} (COM {:.1e} m, pelvis {:.1e} m, feet {:.1e} m, telemetry mismatches {}); link {} requests, {} injected faults, {} rejected; {:.0} s wall.\nBenchmark plans identical to the host's planner in the same precision: {} of {} (one footstep ahead), {} of {} (two).\n",
            a.push().impulse_ns,
            1.0 + part.pil_after_s,
            if r.host_outcome.recovered { "recovered" } else { "not at rest" },
            if r.pil_outcome.recovered { "recovered" } else { "not at rest" },
            if same { "bit-identical" } else { "differ" },
            r.diff.com_m, r.diff.pelvis_m, r.diff.feet_m, r.telemetry_mismatches,
            r.link.requests, injected, r.stats.rejected, r.wall_s,
            set.len() - mismatches, set.len(), set2.len() - mismatches2, set2.len()
        ));
        sect.push_str(&stage_table(&[
            ("M = 1 run", &r.counts),
            ("M = 2 run", &r2.counts),
            ("diagonal run", &r3.counts),
        ]));
        if let Some(reference) = &f64_log {
            let d = host_sim::pil::compare(reference, &r.host.log);
            sect.push_str(&format!(
                "Planner in f32 against f64, same closed loop: COM within {:.2} mm, pelvis {:.2} mm, feet {:.2} mm; {} of {} samples in a different stepping phase; f64 {} / f32 {}.\n",
                1e3 * d.com_m, 1e3 * d.pelvis_m, 1e3 * d.feet_m, d.phase_mismatches, d.samples,
                f64_outcome_text(&reference_outcome), if r.host_outcome.recovered { "recovered" } else { "not at rest" }
            ));
        }
        if !part.board.plans_in_f32() {
            f64_log = Some(r.host.log.clone());
            reference_outcome = Some(r.host_outcome);
        }
        if !same {
            hard_failures.push(format!(
                "{k}: PIL trajectory differs from in process ({:?})",
                r.diff
            ));
        }
        md.push_str(&sect);
        details.insert(
            k.into(),
            serde_json::json!({
                "part": part.name,
                "sections": s,
                "statics": img.statics.iter().filter(|x| x.1 >= 16).collect::<Vec<_>>(),
                "controller_layout": firmware::controller::MEMORY_MAP.iter().zip(layout.iter()).map(|((n, _), b)| (n.to_string(), *b)).collect::<Vec<_>>(),
                "stack_bound": bound,
                "stack_bound_request": on_byte,
                "pil": {"banner": r.banner, "diff_com_m": r.diff.com_m, "diff_pelvis_m": r.diff.pelvis_m,
                        "telemetry_mismatches": r.telemetry_mismatches, "host_recovered": r.host_outcome.recovered,
                        "pil_recovered": r.pil_outcome.recovered, "requests": r.link.requests,
                        "injected": injected, "rejected": r.stats.rejected, "wall_s": r.wall_s},
                "bench_mismatches": mismatches,
            }),
        );
    }

    // 6. Judge, write, bless.
    let blessed_path = out_dir.join("blessed.json");
    let mut blessed: BTreeMap<String, f64> = std::fs::read_to_string(&blessed_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    if bless {
        blessed = figs.0.iter().map(|f| (f.key.clone(), f.value)).collect();
        let text = serde_json::to_string_pretty(&blessed)?;
        std::fs::write(&blessed_path, text + "\n")?;
        eprintln!(
            "blessed {} figures into {}",
            blessed.len(),
            blessed_path.display()
        );
    }
    let verdicts = audit::judge(&figs.0, &blessed);
    let failing: Vec<&audit::Verdict> = verdicts.iter().filter(|v| v.fails()).collect();
    let qemu_version = std::process::Command::new(host_sim::pil::qemu_binary())
        .arg("--version")
        .output()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .next()
                .unwrap_or("")
                .to_string()
        })
        .unwrap_or_default();
    let rustc = std::process::Command::new("rustc")
        .arg("--version")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    let mut report = format!(
        "# MCU audit\n\nGenerated by `cargo run --release -p verification --bin audit` ({rustc}; {qemu_version}; `-icount shift=0,align=off,sleep=off`, SysTick calibrated against a loop of known length, resolution one SysTick tick = 40 instructions). Budgets from docs/architecture.md gate both images: the reference Cortex-M7 (planner in f64) and the Cortex-M4F stretch target (planner in f32, the capture-point form). Every figure must also stay within its tolerance of `tests/audit/blessed.json` (re-bless after a deliberate change with `-- --bless`).\n\n"
    );
    report.push_str(&markdown_table(&verdicts));
    if !hard_failures.is_empty() {
        report.push_str("\n**Failures:**\n\n");
        for f in &hard_failures {
            report.push_str(&format!("- {f}\n"));
        }
    }
    report.push_str(&md);
    std::fs::write(out_dir.join("report.md"), &report)?;
    let json = serde_json::json!({
        "rustc": rustc, "qemu": qemu_version, "verdicts": verdicts, "failures": hard_failures, "details": details,
    });
    std::fs::write(
        out_dir.join("report.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    println!("{}", markdown_table(&verdicts));
    for f in &failing {
        eprintln!(
            "FAIL {}: {} {} (budget {:?}, blessed {:?})",
            f.figure.key, f.figure.value, f.figure.unit, f.figure.budget, f.blessed
        );
    }
    for f in &hard_failures {
        eprintln!("FAIL {f}");
    }
    println!("wrote tests/audit/report.md and report.json");
    Ok(failing.is_empty() && hard_failures.is_empty())
}

/// Instruction counts of one benchmark set on the MCU.
struct BenchCounts {
    qp_cold: Vec<u32>,
    qp_warm: Vec<u32>,
    plan_cold: Vec<u32>,
    plan_warm: Vec<u32>,
    /// Plans that differ from the host planner's in the image's precision.
    mismatches: usize,
}

/// Runs every instance of `set` on the MCU with `lookahead` footsteps, cold and warm (from the
/// tick 2.5 ms earlier), and compares each cold plan with the host's planner bit for bit.
fn bench_set_on_mcu<T: std::io::Read + std::io::Write>(
    c: &mut LinkClient<T>,
    set: &[verification::bench_set::Instance],
    lookahead: u8,
    f32_planner: bool,
) -> anyhow::Result<BenchCounts> {
    fn host<P: firmware::mpc::PlannerFloat + Lookahead<V>, const V: usize, const C: usize>(
        p: &mut StepPlanner<P, V, C>,
        req: &firmware::mpc::PlanRequest<f64>,
    ) -> anyhow::Result<[f64; 6]> {
        let p = p
            .plan(&pil::cast_request::<P>(req))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let f = p.footstep_m.map(|v| v.to_f64());
        let s = p
            .second_footstep_m
            .map_or([0.0; 2], |v| v.map(|x| x.to_f64()));
        let o = p.objective.map(|v| v.to_f64());
        Ok([f[0], f[1], s[0], s[1], o[0], o[1]])
    }
    let mut out = BenchCounts {
        qp_cold: vec![],
        qp_warm: vec![],
        plan_cold: vec![],
        plan_warm: vec![],
        mismatches: 0,
    };
    let (mut h64, mut h32) = (StepPlanner::<f64>::new(), StepPlanner::<f32>::new());
    let (mut h64b, mut h32b) = (StepPlanner2::<f64>::new(), StepPlanner2::<f32>::new());
    for inst in set {
        let req = inst.request();
        let cold = bench(c, req, false, lookahead)?;
        // The host's planner in the image's precision must give the same numbers, bit for bit.
        let want = match (lookahead >= 2, f32_planner) {
            (false, false) => host(&mut h64, &req)?,
            (false, true) => host(&mut h32, &req)?,
            (true, false) => host(&mut h64b, &req)?,
            (true, true) => host(&mut h32b, &req)?,
        };
        let got = [
            cold.footstep_m[0],
            cold.footstep_m[1],
            cold.second_footstep_m[0],
            cold.second_footstep_m[1],
            cold.objective[0],
            cold.objective[1],
        ];
        if got != want {
            out.mismatches += 1;
        }
        out.qp_cold.extend(cold.qp_instructions);
        out.plan_cold.push(cold.plan_instructions);
        bench(
            c,
            verification::previous_tick(&req, 0.0025),
            false,
            lookahead,
        )?;
        let warm = bench(c, req, true, lookahead)?;
        out.qp_warm.extend(warm.qp_instructions);
        out.plan_warm.push(warm.plan_instructions);
    }
    Ok(out)
}

fn bench<T: std::io::Read + std::io::Write>(
    c: &mut LinkClient<T>,
    req: firmware::mpc::PlanRequest<f64>,
    warm: bool,
    lookahead: u8,
) -> anyhow::Result<pil::PlanReport> {
    let r = c.request(&Request::PlanBench {
        req,
        warm,
        lookahead,
    })?;
    if r.kind != kind::PLAN_RESULT {
        anyhow::bail!("expected a plan result, got kind {:#04x}", r.kind);
    }
    pil::decode_plan_report(&r.payload).map_err(|e| anyhow::anyhow!("plan result: {e:?}"))
}

/// The balance tick by controller stage: for each run, the breakdown of its worst tick with a
/// PR-MPC solve, and per stage the median and the worst over all its ticks.
/// A PIL run of `a` on `image` over the semihosting transport, without injected link faults.
fn clean_pil_run(
    a: &host_sim::push::PushArgs,
    board: Board,
    image: std::path::PathBuf,
) -> Result<host_sim::pil::PilRun, host_sim::error::Error> {
    run_pil(
        a,
        &PilOptions {
            board,
            image: Some(image),
            inject: Injection::default(),
            transport: Transport::Semihosting,
        },
    )
}

/// The PIL run reproduced the in-process loop: trajectories and telemetry bit for bit, and the
/// same steps.
fn same_as_in_process(r: &host_sim::pil::PilRun) -> bool {
    r.diff.com_m == 0.0
        && r.diff.pelvis_m == 0.0
        && r.diff.feet_m == 0.0
        && r.telemetry_mismatches == 0
        && r.host_outcome.steps == r.pil_outcome.steps
}

fn stage_table(runs: &[(&str, &host_sim::pil::TickCounts)]) -> String {
    use firmware::controller::{N_STAGES, STAGES};
    let mut out = String::from(
        "\nThe 400 Hz balance tick by controller stage (instructions; `Controller::stage_counts`, read from SysTick between the stages; the whole tick also counts the ~10 clock reads):\n\n| stage |",
    );
    for (name, _) in runs {
        out.push_str(&format!(
            " {name}: worst tick with a solve | {name}: median | {name}: worst |"
        ));
    }
    out.push_str("\n|---|");
    for _ in runs {
        out.push_str("---:|---:|---:|");
    }
    out.push('\n');
    let worst: Vec<Option<&host_sim::pil::BalanceCount>> = runs
        .iter()
        .map(|(_, c)| {
            c.balance
                .iter()
                .filter(|b| b.planned)
                .max_by_key(|b| b.instructions)
        })
        .collect();
    for k in 0..=N_STAGES {
        out.push_str(&format!(
            "| {} |",
            STAGES.get(k).copied().unwrap_or("**whole tick**")
        ));
        for ((_, c), w) in runs.iter().zip(&worst) {
            let pick = |b: &host_sim::pil::BalanceCount| {
                if k < N_STAGES {
                    b.stages[k]
                } else {
                    b.instructions
                }
            };
            let all: Vec<u32> = c
                .balance
                .iter()
                .filter(|b| b.stages.iter().any(|s| *s > 0))
                .map(pick)
                .collect();
            let (med, _, max) = percentiles(&all);
            out.push_str(&format!(
                " {} | {med} | {max} |",
                w.map_or("—".to_string(), |b| pick(b).to_string())
            ));
        }
        out.push('\n');
    }
    out
}

fn f64_outcome_text(o: &Option<host_sim::closed_loop::Outcome>) -> &'static str {
    match o {
        Some(o) if o.recovered => "recovered",
        Some(_) => "not at rest",
        None => "not run",
    }
}
