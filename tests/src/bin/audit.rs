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
use verification::audit::{self, Figure, StackBound, markdown_table, read_image, stack_bound};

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
    let mut out = AuditOutput::default();
    let sets = (
        verification::bench_set::load(),
        verification::bench_set::load_two_step(),
    );
    // The in-process reference of the M7 run (f64 planner), to compare the M4F's f32 loop with.
    let mut reference: Option<F64Reference> = None;
    for part in &PARTS {
        eprintln!("== {}", part.name);
        audit_part(part, &sets, &mut reference, &mut out)?;
    }
    finish(&out_dir, bless, out)
}

/// What the parts add up to: the figures, the failures that are not a figure, the report's
/// sections and the JSON details.
#[derive(Default)]
struct AuditOutput {
    figs: Vec<Figure>,
    hard_failures: Vec<String>,
    md: String,
    details: serde_json::Map<String, serde_json::Value>,
}

/// The M7's in-process closed loop (planner in f64) and its outcome.
struct F64Reference {
    log: Vec<host_sim::closed_loop::Sample>,
    outcome: host_sim::closed_loop::Outcome,
}

/// One part's figures and failures, keyed and labelled with the part's key.
struct PartAudit<'a> {
    part: &'a Part,
    figs: &'a mut Vec<Figure>,
    hard_failures: &'a mut Vec<String>,
}

impl PartAudit<'_> {
    /// Adds the figure `{k}.{key}` labelled `{k}: {label}`.
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        key: &str,
        label: &str,
        value: f64,
        unit: &str,
        budget: Option<f64>,
        gated: bool,
        tolerance: f64,
    ) {
        let k = self.part.key;
        self.figs.push(Figure {
            key: format!("{k}.{key}"),
            label: format!("{k}: {label}"),
            value,
            unit: unit.into(),
            budget,
            gated,
            tolerance,
        });
    }

    /// A failure of this part that is not a figure over its budget.
    fn fail(&mut self, why: String) {
        self.hard_failures.push(format!("{}: {why}", self.part.key));
    }
}

/// Everything the audit checks of one part, in the report's order: no panic path, memory, the
/// stack bounds, the three PIL runs and the benchmark plans.
fn audit_part(
    part: &Part,
    sets: &(
        Vec<verification::bench_set::Instance>,
        Vec<verification::bench_set::Instance>,
    ),
    reference: &mut Option<F64Reference>,
    out: &mut AuditOutput,
) -> anyhow::Result<()> {
    let mut pa = PartAudit {
        part,
        figs: &mut out.figs,
        hard_failures: &mut out.hard_failures,
    };
    let elf = build_image(part.board, &[])?;
    no_panic_path(&mut pa);
    let img = read_image(&elf)?;
    memory_figures(&mut pa, &img);
    let stack_room = part.ram - img.sections.static_ram() as f64;
    let stacks = stack_bounds(&mut pa, stack_room)?;
    let main = main_pil_run(&mut pa, &elf, stack_room, &stacks.0)?;
    let bench = bench_figures(&mut pa, &elf, sets)?;
    let (r2, worst2) = lookahead2_run(&mut pa)?;
    let r3 = diagonal_run(&mut pa, &elf)?;
    pa.add(
        "balance_goal",
        "400 Hz balance tick, worst of both PIL runs, against the goal",
        main.worst.max(worst2) as f64,
        "instr",
        Some(part.balance_goal),
        part.gated,
        TOL_INSTR,
    );
    let sect = part_section(
        &mut pa,
        &PartReport {
            elf: &elf,
            img: &img,
            stack_room,
            stacks: &stacks,
            main: &main,
            bench,
            sets,
            r2: &r2,
            r3: &r3,
        },
        reference,
    );
    let r = &main.run;
    if !part.board.plans_in_f32() {
        *reference = Some(F64Reference {
            log: r.host.log.clone(),
            outcome: r.host_outcome,
        });
    }
    if !main.same {
        pa.fail(format!(
            "PIL trajectory differs from in process ({:?})",
            r.diff
        ));
    }
    out.md.push_str(&sect);
    let layout = img.words_of("CONTROLLER_LAYOUT", 12).unwrap_or_default();
    out.details.insert(
        part.key.into(),
        serde_json::json!({
            "part": part.name,
            "sections": img.sections,
            "statics": img.statics.iter().filter(|x| x.1 >= 16).collect::<Vec<_>>(),
            "controller_layout": firmware::controller::MEMORY_MAP.iter().zip(layout.iter()).map(|((n, _), b)| (n.to_string(), *b)).collect::<Vec<_>>(),
            "stack_bound": stacks.0,
            "stack_bound_request": stacks.1,
            "pil": {"banner": r.banner, "diff_com_m": r.diff.com_m, "diff_pelvis_m": r.diff.pelvis_m,
                    "telemetry_mismatches": r.telemetry_mismatches, "host_recovered": r.host_outcome.recovered,
                    "pil_recovered": r.pil_outcome.recovered, "requests": r.link.requests,
                    "injected": main.injected, "rejected": r.stats.rejected, "wall_s": r.wall_s},
            "bench_mismatches": bench.0,
        }),
    );
    Ok(())
}

/// No panic path: the `panic-never` build fails to link if any panicking branch is
/// reachable.
fn no_panic_path(pa: &mut PartAudit<'_>) {
    let never = build_image(pa.part.board, &["panic-never"]);
    let no_panic = never.is_ok();
    if let Err(e) = &never {
        pa.fail(format!("a panicking branch is linked: {e}"));
    }
    pa.add(
        "panic_paths",
        "panicking branches linked (panic-never link)",
        if no_panic { 0.0 } else { 1.0 },
        "",
        Some(0.0),
        true,
        0.0,
    );
}

/// Memory: the sections against the part's flash, and no heap allocator linked.
fn memory_figures(pa: &mut PartAudit<'_>, img: &verification::audit::Image) {
    let s = &img.sections;
    let (flash, gated) = (pa.part.flash, pa.part.gated);
    pa.add(
        "flash",
        "flash (text + rodata + data)",
        s.flash() as f64,
        "B",
        Some(flash),
        gated,
        TOL_SIZE,
    );
    for (key, label, bytes) in [
        ("text", ".text", s.text),
        ("rodata", ".rodata", s.rodata),
        ("data", ".data", s.data),
        ("bss", ".bss + .uninit", s.bss),
    ] {
        pa.add(key, label, bytes as f64, "B", None, false, TOL_SIZE);
    }
    pa.add(
        "heap_symbols",
        "heap allocator symbols linked",
        img.heap_symbols.len() as f64,
        "",
        Some(0.0),
        true,
        0.0,
    );
}

/// The static stack bounds from Reset and of one request (`Server::on_byte`), from the build with
/// `.stack_sizes`.
fn stack_bounds(
    pa: &mut PartAudit<'_>,
    stack_room: f64,
) -> anyhow::Result<(StackBound, Option<StackBound>)> {
    let ss_elf = build_image_with(pa.part.board, &[], true)?;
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
        pa.fail("the call graph has a cycle; no stack bound".into());
    }
    let gated = pa.part.gated;
    pa.add(
        "stack_bound",
        "stack bound from Reset (emit-stack-sizes + call graph)",
        bound.bytes as f64,
        "B",
        Some(stack_room),
        gated,
        TOL_STACK,
    );
    if let Some(b) = &on_byte {
        pa.add(
            "stack_bound_tick",
            "stack bound of one request (Server::on_byte)",
            b.bytes as f64,
            "B",
            Some(stack_room),
            gated,
            TOL_STACK,
        );
    }
    Ok((bound, on_byte))
}

/// The main PIL run and what it showed.
struct MainRun {
    args: host_sim::push::PushArgs,
    run: host_sim::pil::PilRun,
    /// Trajectories and telemetry bit for bit the in-process run's.
    same: bool,
    /// Link faults injected.
    injected: u64,
    /// Painted-stack high-water at start-up (B).
    startup: f64,
    /// Worst balance tick, with or without a solve (instructions).
    worst: u32,
}

/// The PIL push-recovery run with injected link faults: outcome against in
/// process, the per-tick counts, the painted stack.
fn main_pil_run(
    pa: &mut PartAudit<'_>,
    elf: &std::path::Path,
    stack_room: f64,
    bound: &StackBound,
) -> anyhow::Result<MainRun> {
    let part = pa.part;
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
            image: Some(elf.to_path_buf()),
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
        pa.fail("PIL outcome differs from in process".into());
    }
    if r.stats.rejected as u64 != injected {
        pa.fail(format!(
            "MCU rejected {} of {injected} injected frames",
            r.stats.rejected
        ));
    }
    let (with, without) = r.counts.balance_split();
    let worst = tick_figures(pa, &r.counts.servo, &with, &without);
    let startup = r
        .banner
        .split("start-up used ")
        .nth(1)
        .and_then(|t| t.split(')').next())
        .and_then(|t| t.trim().parse::<f64>().ok())
        .unwrap_or(f64::NAN);
    for (key, label, used) in [
        (
            "stack_painted_run",
            "painted-stack high-water, whole PIL run (≤ 64 B of it unpainted margin)",
            r.stats.stack_high_water as f64,
        ),
        (
            "stack_painted_startup",
            "painted-stack high-water, start-up (≤ 64 B of it unpainted margin)",
            startup,
        ),
    ] {
        pa.add(
            key,
            label,
            used,
            "B",
            Some(stack_room),
            part.gated,
            TOL_STACK,
        );
    }
    // The measurement must not exceed the bound (the paint leaves 64 B under the stack pointer
    // it starts from, which then count as used).
    for (what, used) in [
        ("run", r.stats.stack_high_water as f64),
        ("start-up", startup),
    ] {
        if used.is_nan() || used > (bound.bytes + 64) as f64 {
            pa.fail(format!(
                "painted stack ({what}) {used} B exceeds the static bound {} B",
                bound.bytes
            ));
        }
    }
    Ok(MainRun {
        args: a,
        run: r,
        same,
        injected,
        startup,
        worst,
    })
}

/// The servo and balance tick figures of the main run; returns its worst balance tick.
fn tick_figures(pa: &mut PartAudit<'_>, servo: &[u32], with: &[u32], without: &[u32]) -> u32 {
    let gated = pa.part.gated;
    let (sm, _, sx) = percentiles(servo);
    let (wm, _, wx) = percentiles(with);
    let (nm, _, nx) = percentiles(without);
    let nj = hal::N_JOINTS as f64;
    let rows: [(&str, String, f64, Option<f64>); 7] = [
        (
            "servo_max",
            "5 kHz servo tick, worst".into(),
            sx as f64,
            Some(SERVO_PER_JOINT * nj),
        ),
        (
            "servo_per_joint_max",
            "5 kHz servo tick, worst per joint".into(),
            (sx as f64 / nj).round(),
            Some(SERVO_PER_JOINT),
        ),
        (
            "servo_median",
            "5 kHz servo tick, median".into(),
            sm as f64,
            None,
        ),
        (
            "balance_qp_max",
            format!(
                "400 Hz balance tick with a PR-MPC solve, worst ({} ticks)",
                with.len()
            ),
            wx as f64,
            Some(BALANCE_BUDGET),
        ),
        (
            "balance_qp_median",
            "400 Hz balance tick with a PR-MPC solve, median".into(),
            wm as f64,
            None,
        ),
        (
            "balance_noqp_max",
            format!(
                "400 Hz balance tick without a solve, worst ({} ticks)",
                without.len()
            ),
            nx as f64,
            Some(BALANCE_BUDGET),
        ),
        (
            "balance_noqp_median",
            "400 Hz balance tick without a solve, median".into(),
            nm as f64,
            None,
        ),
    ];
    for (key, label, value, budget) in rows {
        pa.add(
            key,
            &label,
            value,
            "instr",
            budget,
            gated && budget.is_some(),
            TOL_INSTR,
        );
    }
    wx.max(nx)
}

/// The QP over the fixed instance sets, one and two footsteps of lookahead, cold and
/// warm; returns the plans that differ from the host's planner (one, two footsteps).
fn bench_figures(
    pa: &mut PartAudit<'_>,
    elf: &std::path::Path,
    (set, set2): &(
        Vec<verification::bench_set::Instance>,
        Vec<verification::bench_set::Instance>,
    ),
) -> anyhow::Result<(usize, usize)> {
    let board = pa.part.board;
    let (qemu, stream) = QemuImage::boot(elf, board, Transport::Semihosting)?;
    let mut c = LinkClient::new(stream, Injection::default());
    eprintln!("   {} benchmark plans, cold and warm", set.len());
    let one = bench_set_on_mcu(&mut c, set, 1, board.plans_in_f32())?;
    eprintln!("   {} two-step benchmark plans, cold and warm", set2.len());
    let two = bench_set_on_mcu(&mut c, set2, 2, board.plans_in_f32())?;
    drop(qemu);
    for (b, what) in [(&one, "benchmark"), (&two, "two-step benchmark")] {
        if b.mismatches > 0 {
            pa.fail(format!(
                "{} {what} plans differ from the host's planner",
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
        let gated = pa.part.gated;
        for (key, label, value, budget) in rows {
            let key = key.replacen('_', &format!("{tag}_"), 1);
            pa.add(
                &key,
                &label,
                value as f64,
                "instr",
                budget,
                gated && budget.is_some(),
                TOL_INSTR,
            );
        }
    }
    Ok((one.mismatches, two.mismatches))
}

/// A second PIL run with the controller planning two footsteps ahead (the image built with
/// `lookahead2`): a push it catches with an M = 2 plan, bit-identical in process. Returns the
/// run and its worst balance tick.
fn lookahead2_run(pa: &mut PartAudit<'_>) -> anyhow::Result<(host_sim::pil::PilRun, u32)> {
    let part = pa.part;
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
        pa.fail("the two-footstep PIL run differs from in process".into());
    }
    let (with2, without2) = r2.counts.balance_split();
    let (wm2, _, wx2) = percentiles(&with2);
    let (_, _, nx2) = percentiles(&without2);
    pa.add(
        "balance_qp2_max",
        &format!(
            "400 Hz balance tick with an M = 2 PR-MPC solve, worst ({} ticks, {LOOKAHEAD2_PUSH_NS} N·s push planned two footsteps ahead)",
            with2.len()
        ),
        wx2 as f64,
        "instr",
        Some(BALANCE_BUDGET),
        part.gated,
        TOL_INSTR,
    );
    pa.add(
        "balance_qp2_median",
        "400 Hz balance tick with an M = 2 PR-MPC solve, median",
        wm2 as f64,
        "instr",
        None,
        false,
        TOL_INSTR,
    );
    Ok((r2, wx2.max(nx2)))
}

/// A third PIL run, a diagonal push: its tick is reported beside the goal, not gated.
fn diagonal_run(
    pa: &mut PartAudit<'_>,
    elf: &std::path::Path,
) -> anyhow::Result<host_sim::pil::PilRun> {
    let part = pa.part;
    eprintln!("   PIL run with a diagonal push");
    let a3 = host_sim::push::PushArgs {
        after_s: part.pil_after_s,
        ..host_sim::push::PushArgs::with_push(
            host_sim::push::Push::forward(DIAGONAL_PUSH_NS).toward(DIAGONAL_PUSH_DEG),
        )
    };
    let r3 = clean_pil_run(&a3, part.board, elf.to_path_buf())?;
    if !same_as_in_process(&r3) {
        pa.fail("the diagonal PIL run differs from in process".into());
    }
    let (with3, without3) = r3.counts.balance_split();
    let (_, _, wx3) = percentiles(&with3);
    let (_, _, nx3) = percentiles(&without3);
    pa.add(
        "balance_diagonal_max",
        &format!(
            "400 Hz balance tick, worst of a diagonal push's PIL run ({DIAGONAL_PUSH_NS} N·s at {DIAGONAL_PUSH_DEG}°; {}; reported against the goal, not gated)",
            if r3.pil_outcome.recovered { "recovered" } else { "not at rest" }
        ),
        wx3.max(nx3) as f64,
        "instr",
        Some(part.balance_goal),
        false,
        TOL_INSTR,
    );
    Ok(r3)
}

/// What a part's report section is written from.
struct PartReport<'a> {
    elf: &'a std::path::Path,
    img: &'a verification::audit::Image,
    stack_room: f64,
    stacks: &'a (StackBound, Option<StackBound>),
    main: &'a MainRun,
    /// Plans that differ from the host's (one, two footsteps).
    bench: (usize, usize),
    sets: &'a (
        Vec<verification::bench_set::Instance>,
        Vec<verification::bench_set::Instance>,
    ),
    r2: &'a host_sim::pil::PilRun,
    r3: &'a host_sim::pil::PilRun,
}

/// A part's section of report.md: the image, the statics, the stack, the PIL runs and the stage
/// table (and, for the f32 part, its closed loop against the f64 reference).
fn part_section(
    pa: &mut PartAudit<'_>,
    p: &PartReport<'_>,
    reference: &Option<F64Reference>,
) -> String {
    let (part, img, r) = (pa.part, p.img, &p.main.run);
    let s = &img.sections;
    let (bound, on_byte) = p.stacks;
    let layout = img.words_of("CONTROLLER_LAYOUT", 12).unwrap_or_default();
    let mut sect = format!(
        "\n## {}\n\nImage: `{}`\n\n{}\n\nSections: .text {} B, .rodata {} B, .data {} B, .bss {} B → flash {} B of {} B, static RAM {} B of {} B (stack room {} B).\n\nStatics (RAM, from the symbol table):\n\n| symbol | bytes |\n|---|---:|\n",
        part.name,
        p.elf.strip_prefix(repo_root()).unwrap_or(p.elf).display(),
        r.banner,
        s.text,
        s.rodata,
        s.data,
        s.bss,
        s.flash(),
        part.flash,
        s.static_ram(),
        part.ram,
        p.stack_room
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
        p.main.startup,
        bound.path.iter().map(|(n, b)| format!("`{n}` ({b})")).collect::<Vec<_>>().join(" → "),
        if bound.unknown.is_empty() { "none".into() } else { bound.unknown.join(", ") },
        if bound.indirect.is_empty() { "none".into() } else { bound.indirect.join(", ") },
    ));
    if let Some(b) = on_byte
        && !b.indirect.is_empty()
    {
        pa.fail(format!(
            "a request's call graph has indirect calls: {:?}",
            b.indirect
        ));
    }
    let (set, set2) = p.sets;
    let (mismatches, mismatches2) = p.bench;
    sect.push_str(&format!(
        "\nPIL ({} N·s push, {:.1} s): in process {} / on the MCU {}; trajectories {} (COM {:.1e} m, pelvis {:.1e} m, feet {:.1e} m, telemetry mismatches {}); link {} requests, {} injected faults, {} rejected; {:.0} s wall.\nBenchmark plans identical to the host's planner in the same precision: {} of {} (one footstep ahead), {} of {} (two).\n",
        p.main.args.push().impulse_ns,
        1.0 + part.pil_after_s,
        if r.host_outcome.recovered { "recovered" } else { "not at rest" },
        if r.pil_outcome.recovered { "recovered" } else { "not at rest" },
        if p.main.same { "bit-identical" } else { "differ" },
        r.diff.com_m, r.diff.pelvis_m, r.diff.feet_m, r.telemetry_mismatches,
        r.link.requests, p.main.injected, r.stats.rejected, r.wall_s,
        set.len() - mismatches, set.len(), set2.len() - mismatches2, set2.len()
    ));
    sect.push_str(&stage_table(&[
        ("M = 1 run", &r.counts),
        ("M = 2 run", &p.r2.counts),
        ("diagonal run", &p.r3.counts),
    ]));
    if let Some(reference) = reference {
        let d = host_sim::pil::compare(&reference.log, &r.host.log);
        sect.push_str(&format!(
            "Planner in f32 against f64, same closed loop: COM within {:.2} mm, pelvis {:.2} mm, feet {:.2} mm; {} of {} samples in a different stepping phase; f64 {} / f32 {}.\n",
            1e3 * d.com_m, 1e3 * d.pelvis_m, 1e3 * d.feet_m, d.phase_mismatches, d.samples,
            f64_outcome_text(&Some(reference.outcome)), if r.host_outcome.recovered { "recovered" } else { "not at rest" }
        ));
    }
    sect
}

/// Judges every figure against its budget and the blessed value, writes report.md and
/// report.json, blesses if asked; true if nothing failed.
fn finish(out_dir: &std::path::Path, bless: bool, out: AuditOutput) -> anyhow::Result<bool> {
    let AuditOutput {
        figs,
        hard_failures,
        md,
        details,
    } = out;
    let blessed_path = out_dir.join("blessed.json");
    let mut blessed: BTreeMap<String, f64> = std::fs::read_to_string(&blessed_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    if bless {
        blessed = figs.iter().map(|f| (f.key.clone(), f.value)).collect();
        let text = serde_json::to_string_pretty(&blessed)?;
        std::fs::write(&blessed_path, text + "\n")?;
        eprintln!(
            "blessed {} figures into {}",
            blessed.len(),
            blessed_path.display()
        );
    }
    let verdicts = audit::judge(&figs, &blessed);
    let failing: Vec<&audit::Verdict> = verdicts.iter().filter(|v| v.fails()).collect();
    let (rustc, qemu_version) = tool_versions();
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

/// `rustc --version` and the first line of `qemu-system-arm --version` (empty if missing).
fn tool_versions() -> (String, String) {
    let first_line = |cmd: &mut std::process::Command| {
        cmd.output()
            .map(|o| {
                String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .next()
                    .unwrap_or("")
                    .trim()
                    .to_string()
            })
            .unwrap_or_default()
    };
    let rustc = first_line(std::process::Command::new("rustc").arg("--version"));
    let qemu =
        first_line(std::process::Command::new(host_sim::pil::qemu_binary()).arg("--version"));
    (rustc, qemu)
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
