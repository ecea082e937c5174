//! The paper's Fig. 14 measured as a success rate: `host-sim sweep fig14` runs closed-loop pushes
//! for each stepping mode over a grid of impulses and directions, each impulse on several trials
//! (sensor-noise seed × plant mass scale), and reports per mode and direction the largest impulse
//! up to which the success rate stays at or above 90 % and 50 %, beside the paper's numbers and
//! the LIPM N-step capture bound for the controller's own timing and reach.
//!
//! Outcomes near a threshold are not monotone in the impulse (a harder push can land a luckier
//! step), so the sweep never bisects: every grid point is run, and a threshold is the last grid
//! impulse before the first one whose rate falls below it.

pub mod compare;
pub mod plot;

use crate::harness::closed_loop::RecoveryCriterion;
use crate::harness::push::{ControllerArgs, PlantArgs, Push, PushArgs, run_push};
use crate::harness::scenario::PushPoint;
use firmware::generated as g;
use firmware::mpc::StepSchedule;
use firmware::stepping::n_step_capture_offset;

/// One stepping mode of Fig. 14.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Name in tables and plots.
    pub name: &'static str,
    /// Steps allowed after the push.
    pub max_steps: u32,
    /// Footsteps the planner looks ahead.
    pub lookahead: u8,
    /// Replanning during the step (every 8 balance ticks) or only at the trigger.
    pub replan: bool,
    /// The paper's simulation figure for this mode, forward (N·s).
    pub paper_ns: f64,
}

/// The paper's five modes in its order, the two-step ones twice: planning each step one footstep
/// ahead (M = 1; the second step is planned when the first lands), and planning the first step
/// two footsteps ahead (M = 2, the paper's 2-step planner; the second, last step with M = 1).
pub const MODES: [Mode; 7] = [
    Mode {
        name: "no step",
        max_steps: 0,
        lookahead: 1,
        replan: false,
        paper_ns: 18.0,
    },
    Mode {
        name: "1 step",
        max_steps: 1,
        lookahead: 1,
        replan: false,
        paper_ns: 21.0,
    },
    Mode {
        name: "1 step + replanning",
        max_steps: 1,
        lookahead: 1,
        replan: true,
        paper_ns: 29.0,
    },
    Mode {
        name: "2 steps",
        max_steps: 2,
        lookahead: 1,
        replan: false,
        paper_ns: 36.0,
    },
    Mode {
        name: "2 steps + replanning",
        max_steps: 2,
        lookahead: 1,
        replan: true,
        paper_ns: 42.0,
    },
    Mode {
        name: "2 steps, 2-step plan",
        max_steps: 2,
        lookahead: 2,
        replan: false,
        paper_ns: 36.0,
    },
    Mode {
        name: "2 steps, 2-step plan + replanning",
        max_steps: 2,
        lookahead: 2,
        replan: true,
        paper_ns: 42.0,
    },
];

/// Push directions: name and heading (deg; 0 = from behind, pushing forward; 90 = toward the
/// left): along the feet, to each side, and the four diagonals.
pub const DIRECTIONS: [(&str, f64); 8] = [
    ("forward", 0.0),
    ("forward-left", 45.0),
    ("left", 90.0),
    ("back-left", 135.0),
    ("backward", 180.0),
    ("back-right", -135.0),
    ("right", -90.0),
    ("forward-right", -45.0),
];

/// The paper's push length (s): the default of the duration axis.
pub const PAPER_DURATION_S: f64 = 0.1;

/// One trial's model error and noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trial {
    /// Sensor-noise seed.
    pub seed: u64,
    /// Plant masses relative to the controller's model.
    pub mass_scale: f64,
}

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// Modes (rows).
    pub modes: Vec<Mode>,
    /// Directions.
    pub directions: Vec<(&'static str, f64)>,
    /// Impulses (N·s), ascending.
    pub impulses: Vec<f64>,
    /// Push durations (s): each impulse as a constant force over each of these.
    pub durations: Vec<f64>,
    /// Trials per grid point.
    pub trials: Vec<Trial>,
    /// Worker threads.
    pub threads: usize,
    /// Swing durations the controller chooses from per step (s; all 0: the configured swing).
    pub swing_candidates_s: [f64; firmware::controller::SWING_CANDIDATES],
    /// Physics rate (Hz), [`PlantArgs::physics_hz`].
    pub physics_hz: u64,
    /// The plant step's arithmetic, [`PlantArgs::kernel`].
    pub kernel: crate::plant::sim::Kernel,
    /// The physics engine, [`PlantArgs::engine`].
    pub engine: crate::plant::engine::EngineKind,
    /// Where the pushes land (the paper's: the pelvis).
    pub point: PushPoint,
}

impl Spec {
    /// The full sweep: seven modes, eight directions, 20-80 N·s every 5 N·s over the paper's
    /// 0.1 s, eight trials (seeds 1-2 × mass scale 1.00, 1.02, 1.04, 1.06).
    pub fn full() -> Spec {
        Spec {
            modes: MODES.to_vec(),
            directions: DIRECTIONS.to_vec(),
            impulses: (4..=16).map(|k| 5.0 * k as f64).collect(),
            durations: vec![PAPER_DURATION_S],
            trials: trials(&[1, 2], &[1.00, 1.02, 1.04, 1.06]),
            threads: std::thread::available_parallelism().map_or(2, |n| n.get()),
            swing_candidates_s: [0.0; firmware::controller::SWING_CANDIDATES],
            physics_hz: crate::sim_hal::PHYSICS_HZ,
            kernel: crate::plant::sim::Kernel::Reference,
            engine: crate::plant::engine::EngineKind::Native,
            point: PushPoint::Pelvis,
        }
    }

    /// Closed-loop runs of the sweep.
    pub fn runs(&self) -> usize {
        self.modes.len()
            * self.directions.len()
            * self.durations.len()
            * self.impulses.len()
            * self.trials.len()
    }
}

/// Every combination of `seeds` × `mass_scales`.
pub fn trials(seeds: &[u64], mass_scales: &[f64]) -> Vec<Trial> {
    seeds
        .iter()
        .flat_map(|&seed| {
            mass_scales
                .iter()
                .map(move |&mass_scale| Trial { seed, mass_scale })
        })
        .collect()
}

/// Successes per grid point of one (mode, direction).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Mode.
    pub mode: Mode,
    /// Direction name.
    pub direction: &'static str,
    /// Push duration (s).
    pub duration_s: f64,
    /// Recovered trials per impulse (same order as [`Spec::impulses`]).
    pub recovered: Vec<usize>,
    /// Trials per impulse.
    pub trials: usize,
}

impl Curve {
    /// Success rate per impulse.
    pub fn rates(&self) -> Vec<f64> {
        let n = self.trials.max(1) as f64;
        self.recovered.iter().map(|&r| r as f64 / n).collect()
    }

    /// The largest grid impulse before the first one whose success rate is below `level`
    /// (None if already the first is).
    pub fn threshold(&self, impulses: &[f64], level: f64) -> Option<f64> {
        let rates = self.rates();
        let first_bad = rates.iter().position(|&r| r < level).unwrap_or(rates.len());
        first_bad
            .checked_sub(1)
            .and_then(|i| impulses.get(i).copied())
    }
}

/// A sweep's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig14 {
    /// What was run.
    pub spec: Spec,
    /// One curve per (mode, direction), modes outermost.
    pub curves: Vec<Curve>,
}

/// The impulse grid in words: "20-80 N·s every 5 N·s" when evenly spaced, else the list.
fn impulse_grid(impulses: &[f64]) -> String {
    let steps: Vec<f64> = impulses.windows(2).map(|w| w[1] - w[0]).collect();
    match (impulses.first(), impulses.last(), steps.first()) {
        (Some(a), Some(b), Some(d)) if steps.iter().all(|s| (s - d).abs() < 1e-9) => {
            format!("{a:.0}-{b:.0} N·s every {d:.0} N·s")
        }
        _ => {
            let list: Vec<String> = impulses.iter().map(|v| format!("{v:.0}")).collect();
            format!("{} N·s", list.join(", "))
        }
    }
}

/// Whether one run counts as recovered in `mode`: [`RecoveryCriterion::DEFAULT`] with at most the
/// mode's steps.
fn recovered(spec: &Spec, mode: &Mode, push: (f64, f64, f64), trial: Trial) -> bool {
    let (heading, impulse, duration) = push;
    let d = ControllerArgs::default();
    let a = PushArgs {
        controller: ControllerArgs {
            max_steps: mode.max_steps,
            lookahead: mode.lookahead,
            replan_every_ticks: if mode.replan {
                d.replan_every_ticks.max(1)
            } else {
                0
            },
            swing_candidates_s: spec.swing_candidates_s,
            ..d
        },
        plant: PlantArgs {
            mass_scale: trial.mass_scale,
            seed: Some(trial.seed),
            physics_hz: spec.physics_hz,
            kernel: spec.kernel,
            engine: spec.engine,
            ..PlantArgs::default()
        },
        ..PushArgs::with_push(Push {
            impulse_ns: impulse,
            heading_deg: heading,
            duration_s: duration,
            point: spec.point,
            ..Push::default()
        })
    };
    match run_push(&a) {
        Ok((_, o)) => o.recovered && o.steps <= mode.max_steps,
        Err(_) => false,
    }
}

/// Runs every (mode, direction, duration, impulse, trial) on `spec.threads` threads; `progress`
/// is called after each run with (done, total).
pub fn run(spec: &Spec, progress: &(dyn Fn(usize, usize) + Sync)) -> Fig14 {
    let nd = spec.directions.len();
    let nu = spec.durations.len();
    let ni = spec.impulses.len();
    let nt = spec.trials.len();
    // Job index: ((((mode · nd + direction) · nu + duration) · ni + impulse) · nt + trial).
    let ok = crate::harness::sweep::parallel_map(spec.runs(), spec.threads, progress, &|job| {
        let (cell, t) = (job / nt, job % nt);
        let (rest, i) = (cell / ni, cell % ni);
        let (rest, u) = (rest / nu, rest % nu);
        let (m, d) = (rest / nd, rest % nd);
        let push = (spec.directions[d].1, spec.impulses[i], spec.durations[u]);
        recovered(spec, &spec.modes[m], push, spec.trials[t])
    });
    let mut counts = vec![0usize; spec.modes.len() * nd * nu * ni];
    for (job, r) in ok.iter().enumerate() {
        counts[job / nt] += usize::from(*r);
    }

    let mut curves = Vec::new();
    for (m, mode) in spec.modes.iter().enumerate() {
        for (d, (name, _)) in spec.directions.iter().enumerate() {
            for (u, duration) in spec.durations.iter().enumerate() {
                let base = ((m * nd + d) * nu + u) * ni;
                curves.push(Curve {
                    mode: *mode,
                    direction: name,
                    duration_s: *duration,
                    recovered: counts[base..base + ni].to_vec(),
                    trials: nt,
                });
            }
        }
    }
    Fig14 {
        spec: spec.clone(),
        curves,
    }
}

/// The LIPM N-step capture bound (Koolen et al. 2012) as an impulse from rest: the largest
/// instantaneous push m·ω·d_N whose capture point can be stopped with `steps` steps, with the
/// real foot's half-length as COP reach, the planner's maximum step length, and the first
/// touchdown at the controller's planned touchdown time after the trigger.
pub fn lipm_bound_ns(steps: u32, schedule: &StepSchedule) -> f64 {
    let omega = g::OMEGA_SQ.sqrt();
    let r = 0.5 * g::FOOT_LENGTH_M;
    let d = n_step_capture_offset(
        r as f32,
        g::MAX_STEP_LENGTH_M as f32,
        omega as f32,
        schedule.touchdown_s as f32,
        steps as usize,
    );
    g::MASS_KG * omega * d as f64
}

/// The LIPM bound for a sideways push, as an impulse from rest, at the controller's stance
/// width, real foot width, step width limit and first touchdown time. Standing (`steps` = 0) the
/// capture point may reach the outer edge of the downwind foot: d₀ = w/2 + r_y. Stepping, the
/// downwind foot swings: from the trigger to its touchdown the COP is at best at the inner edge of
/// the upwind stance foot (p = w/2 − r_y on the far side) and the swing foot lands at most
/// ℓ_y = `MAX_STEP_WIDTH_M` beyond the stance foot, so ξ(T) = p + (ξ₀ − p)e^{ωT} must stay
/// within that foot's outer edge: d₁ = ℓ_y·e^{−ωT} − (w/2 − r_y). A second step is the upwind
/// foot closing up (it lands inside the first footstep), which moves the support no further
/// out: d₂ = d₁. (The weight shift's first 0.05 s, when the COP could still be on the downwind
/// foot, is counted as single support: a few per cent.)
pub fn lipm_lateral_bound_ns(steps: u32, schedule: &StepSchedule) -> f64 {
    let omega = g::OMEGA_SQ.sqrt();
    let half_stance = 0.5 * g::STANCE_WIDTH_M;
    let r = 0.5 * g::FOOT_WIDTH_M;
    let d = if steps == 0 {
        half_stance + r
    } else {
        g::MAX_STEP_WIDTH_M * (-omega * schedule.touchdown_s).exp() - (half_stance - r)
    };
    g::MASS_KG * omega * d.max(0.0)
}

/// The LIPM bound of a sideways push caught by a cross-over step, as an impulse from rest: the
/// upwind foot swings across in front of or behind the downwind foot, whose outer edge holds the
/// COP from the trigger on (p = w/2 + r_y), and lands at most ℓ_c = `MAX_CROSS_WIDTH_M` past it.
/// In the recursion of Koolen et al. (2012) about the downwind foot (COP reach r_y):
/// d₁ = r_y + ℓ_c·e^{−ωT}, and a second step — the downwind foot, now inside, stepping out past
/// the crossed one by at most ℓ_y = `MAX_STEP_WIDTH_M`, over the configured step time T₂ —
/// d₂ = r_y + (ℓ_c + ℓ_y·e^{−ωT₂})·e^{−ωT}; from the feet's midpoint w/2 more. `None` without a
/// step.
pub fn lipm_cross_bound_ns(steps: u32, schedule: &StepSchedule) -> Option<f64> {
    if steps == 0 {
        return None;
    }
    let omega = g::OMEGA_SQ.sqrt();
    let decay = |t: f64| (-omega * t).exp();
    let r = 0.5 * g::FOOT_WIDTH_M;
    let (t1, (_, touch2)) = (schedule.touchdown_s, schedule.second_step());
    let beyond = if steps == 1 {
        g::MAX_CROSS_WIDTH_M
    } else {
        g::MAX_CROSS_WIDTH_M + g::MAX_STEP_WIDTH_M * decay(touch2 - t1)
    };
    let d = 0.5 * g::STANCE_WIDTH_M + r + beyond * decay(t1);
    Some(g::MASS_KG * omega * d)
}

/// The LIPM bounds of a push at `heading_deg` with `steps` steps, as impulses from rest: each
/// axis of the push must be caught on its own (the reach and the COP region are boxes in x and
/// y), so the bound is the smaller of the along-the-feet bound over |cos θ| and the lateral one
/// over |sin θ|. Returns (side steps, cross-over step) — the second `None` for a push along the
/// feet or without a step.
pub fn lipm_bounds_ns(heading_deg: f64, steps: u32, schedule: &StepSchedule) -> (f64, Option<f64>) {
    let (sin, cos) = heading_deg.to_radians().sin_cos();
    let per_axis = |along: f64, lateral: f64| {
        let a = if cos.abs() > 1e-9 {
            along / cos.abs()
        } else {
            f64::INFINITY
        };
        let l = if sin.abs() > 1e-9 {
            lateral / sin.abs()
        } else {
            f64::INFINITY
        };
        a.min(l)
    };
    let along = lipm_bound_ns(steps, schedule);
    let side = per_axis(along, lipm_lateral_bound_ns(steps, schedule));
    let cross = lipm_cross_bound_ns(steps, schedule)
        .filter(|_| sin.abs() > 1e-9)
        .map(|c| per_axis(along, c));
    (side, cross)
}

impl Fig14 {
    /// The curve of `mode` (by name) and `direction` at the first push duration of the spec.
    pub fn curve(&self, mode: &str, direction: &str) -> Option<&Curve> {
        let d = self
            .spec
            .durations
            .first()
            .copied()
            .unwrap_or(PAPER_DURATION_S);
        self.curve_at(mode, direction, d)
    }

    /// The curve of `mode`, `direction` and push duration `duration_s`.
    pub fn curve_at(&self, mode: &str, direction: &str, duration_s: f64) -> Option<&Curve> {
        self.curves
            .iter()
            .find(|c| c.mode.name == mode && c.direction == direction && c.duration_s == duration_s)
    }

    /// The table: per direction, push duration and mode the 90 % and 50 % impulses, the
    /// paper's figure (forward, 0.1 s) and the LIPM bounds of side steps and of a cross-over
    /// step ([`lipm_bounds_ns`]).
    pub fn markdown(&self) -> String {
        let sched = StepSchedule::CONFIGURED;
        let fmt = |v: Option<f64>| match v {
            Some(x) => format!("{x:.0}"),
            None => format!(
                "< {:.0}",
                self.spec.impulses.first().copied().unwrap_or(0.0)
            ),
        };
        let mut s = String::from(
            "| direction | push (s) | mode | ≥ 90 % up to (N·s) | ≥ 50 % up to (N·s) | paper, simulation (N·s) | LIPM bound (N·s) | LIPM bound, cross-over step (N·s) |\n|---|---|---|---|---|---|---|---|\n",
        );
        for (dir, heading) in &self.spec.directions {
            for duration in &self.spec.durations {
                for mode in &self.spec.modes {
                    let Some(c) = self.curve_at(mode.name, dir, *duration) else {
                        continue;
                    };
                    let paper = if *dir == "forward" && *duration == PAPER_DURATION_S {
                        format!("{:.0}", mode.paper_ns)
                    } else {
                        "—".into()
                    };
                    let (side, cross) = lipm_bounds_ns(*heading, mode.max_steps, &sched);
                    let cross = cross.map_or("—".into(), |b| format!("{b:.0}"));
                    s.push_str(&format!(
                        "| {dir} | {duration:.2} | {} | {} | {} | {paper} | {side:.0} | {cross} |\n",
                        mode.name,
                        fmt(c.threshold(&self.spec.impulses, 0.9)),
                        fmt(c.threshold(&self.spec.impulses, 0.5)),
                    ));
                }
            }
        }
        let t = &self.spec.trials;
        let mut scales: Vec<String> = t.iter().map(|x| format!("{:.2}", x.mass_scale)).collect();
        scales.sort();
        scales.dedup();
        let durations: Vec<String> = self
            .spec
            .durations
            .iter()
            .map(|d| format!("{d:.2}"))
            .collect();
        s.push_str(&format!(
            "\nConstant-force pushes of {} s at the {}; impulses {}; {} trials per impulse (sensor-noise seeds × plant mass scales {}); \"recovered\": {} 5 s after the push, with at most the mode's steps. A threshold is the last impulse before the first whose success rate falls below it. LIPM bounds are for an instantaneous impulse from rest, each axis of the push caught on its own (`fig14::lipm_bounds_ns`): along the feet m·ω·d_N with d₀ = r = {:.3} m (half the real foot), ℓ = {:.2} m, first touchdown {:.2} s after the trigger (Koolen et al. 2012); sideways the downwind foot steps out at most {:.2} m from the upwind one while the COP stays on that foot (`fig14::lipm_lateral_bound_ns`), or the upwind foot crosses over, at most {:.2} m past the downwind one, whose outer edge holds the COP (`fig14::lipm_cross_bound_ns`). \"2-step plan\": the first step is planned two footsteps ahead (M = 2); otherwise every step is planned one footstep ahead (M = 1) when it starts.\n",
            durations.join(", "),
            self.spec.point.name(),
            impulse_grid(&self.spec.impulses),
            t.len(),
            scales.join(", "),
            RecoveryCriterion::DEFAULT.describe(),
            0.5 * g::FOOT_LENGTH_M,
            g::MAX_STEP_LENGTH_M,
            sched.touchdown_s,
            g::MAX_STEP_WIDTH_M,
            g::MAX_CROSS_WIDTH_M,
        ));
        s
    }

    /// Every grid point as CSV: mode (quoted: names may hold commas), direction, push
    /// duration, impulse, recovered, trials, rate.
    pub fn csv(&self) -> String {
        crate::output::table::csv(self.curves.iter().flat_map(|c| {
            let rates = c.rates();
            self.spec
                .impulses
                .iter()
                .zip(rates)
                .enumerate()
                .map(move |(i, (imp, rate))| {
                    vec![
                        ("mode", format!("\"{}\"", c.mode.name)),
                        ("direction", c.direction.to_string()),
                        ("duration_s", c.duration_s.to_string()),
                        ("impulse_ns", imp.to_string()),
                        ("recovered", c.recovered[i].to_string()),
                        ("trials", c.trials.to_string()),
                        ("success_rate", format!("{rate:.4}")),
                    ]
                })
        }))
    }
}
