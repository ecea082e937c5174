//! Closed-loop pushes on the simulated robot: one push with its outputs (`host-sim push`,
//! `host-sim demo`). The sweep over many of them is [`crate::fig14`].

use crate::closed_loop::{ClosedLoop, Outcome, PushSpec};
use crate::config::PlantConfig;
use crate::dynamics::PRIMUS_URDF;
use firmware::controller::Tuning;
use std::path::Path;

/// The demo's push (N·s): from behind at the pelvis over 0.1 s, beyond what the robot holds
/// standing (`sweep fig14`, no-step row), recovered with one step.
pub const DEMO_IMPULSE_NS: f64 = 52.0;

/// The simulated plant's masses relative to the controller's model, unless a run says otherwise
/// (`push`, `demo`, `pil`, the closed-loop tests): 3 % heavier, a model error the controller must
/// tolerate.
pub const DEFAULT_PLANT_MASS_SCALE: f64 = 1.03;

/// One closed-loop push.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushArgs {
    /// Impulse (N·s), applied as a constant force at the pelvis over `duration_s`.
    pub impulse_ns: f64,
    /// Direction (deg): 0 = from behind (forward), 90 = toward the robot's left, 180 = backward,
    /// −90 = toward its right.
    pub heading_deg: f64,
    /// Push length (s).
    pub duration_s: f64,
    /// Push start (s).
    pub start_s: f64,
    /// Simulated time after the push starts (s).
    pub after_s: f64,
    /// Steps allowed (0 = no-step mode).
    pub max_steps: u32,
    /// Footsteps the planner looks ahead (1 or 2).
    pub lookahead: u8,
    /// Swing durations the controller chooses from per step (s; 0 = unused; all 0: the configured
    /// schedule), [`Tuning::swing_candidates_s`].
    pub swing_candidates_s: [f64; firmware::controller::SWING_CANDIDATES],
    /// Replan every this many balance ticks during the weight shift (0 = only at the push).
    pub replan_every_ticks: u32,
    /// Plant masses relative to the controller's model.
    pub plant_mass_scale: f64,
    /// Sensor-noise seed (None: the one in `plant.toml`).
    pub seed: Option<u64>,
}

impl Default for PushArgs {
    fn default() -> Self {
        PushArgs {
            impulse_ns: DEMO_IMPULSE_NS,
            heading_deg: 0.0,
            duration_s: 0.1,
            start_s: 1.0,
            after_s: 5.0,
            max_steps: u32::MAX,
            lookahead: Tuning::default().lookahead,
            swing_candidates_s: [0.0; firmware::controller::SWING_CANDIDATES],
            replan_every_ticks: Tuning::default().replan_every_ticks,
            plant_mass_scale: DEFAULT_PLANT_MASS_SCALE,
            seed: None,
        }
    }
}

/// Usable swing-time candidates (s).
pub const SWING_CANDIDATE_RANGE_S: std::ops::RangeInclusive<f64> = 0.1..=2.0;

/// Up to [`firmware::controller::SWING_CANDIDATES`] swing times as the fixed slots of
/// [`PushArgs::swing_candidates_s`] (unused slots 0); an error names a time out of range or one
/// too many.
pub fn swing_candidates(
    times_s: &[f64],
) -> Result<[f64; firmware::controller::SWING_CANDIDATES], String> {
    let mut c = [0.0; firmware::controller::SWING_CANDIDATES];
    if times_s.len() > c.len() {
        return Err(format!("--swing-candidates: at most {} times", c.len()));
    }
    for (slot, v) in c.iter_mut().zip(times_s) {
        if !SWING_CANDIDATE_RANGE_S.contains(v) {
            return Err(format!(
                "--swing-candidates {v} is out of range (0.1-2.0 s)"
            ));
        }
        *slot = *v;
    }
    Ok(c)
}

/// Runs one push; errors name the invalid argument.
pub fn run_push(a: &PushArgs) -> Result<(ClosedLoop, Outcome), String> {
    let (mut cl, seconds) = setup_push(a)?;
    cl.run(seconds)?;
    let o = cl.outcome();
    Ok((cl, o))
}

/// The closed loop of one push, not yet run, and the seconds to run it for.
pub fn setup_push(a: &PushArgs) -> Result<(ClosedLoop, f64), String> {
    for (name, v, ok) in [
        ("impulse", a.impulse_ns, a.impulse_ns >= 0.0),
        ("duration", a.duration_s, a.duration_s > 0.0),
        ("start", a.start_s, a.start_s >= 0.0),
        ("after", a.after_s, a.after_s > 0.0),
        (
            "plant-mass-scale",
            a.plant_mass_scale,
            a.plant_mass_scale > 0.0,
        ),
        ("heading", a.heading_deg, true),
        (
            "lookahead",
            f64::from(a.lookahead),
            matches!(a.lookahead, 1 | 2),
        ),
        (
            "swing-candidates",
            a.swing_candidates_s.iter().fold(0.0, |m: f64, v| m.max(*v)),
            a.swing_candidates_s
                .iter()
                .all(|v| *v == 0.0 || SWING_CANDIDATE_RANGE_S.contains(v)),
        ),
    ] {
        if !v.is_finite() || !ok {
            return Err(format!("--{name} {v} is out of range"));
        }
    }
    let mut cfg = PlantConfig::checked_in()?;
    if let Some(seed) = a.seed {
        cfg.sensors.seed = seed;
    }
    let tuning = Tuning {
        max_steps: a.max_steps,
        lookahead: a.lookahead,
        swing_candidates_s: a.swing_candidates_s.map(|v| v as f32),
        replan_every_ticks: a.replan_every_ticks,
        ..Tuning::default()
    };
    let pushes = if a.impulse_ns > 0.0 {
        vec![PushSpec::at_pelvis(
            a.impulse_ns,
            a.heading_deg.to_radians(),
            a.start_s,
            a.duration_s,
        )]
    } else {
        Vec::new()
    };
    let cl = ClosedLoop::new(PRIMUS_URDF, &cfg, tuning, a.plant_mass_scale, &pushes)?;
    Ok((cl, a.start_s + a.after_s))
}

/// Writes `run.csv`, `com_cop.{png,svg}`, `topdown.{png,svg}` and `animation.html` into `dir`.
pub fn write_outputs(cl: &ClosedLoop, dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let log = cl.to_log();
    std::fs::write(dir.join("run.csv"), log.csv())
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    crate::plot::write_run_plots(dir, &log)?;
    std::fs::write(dir.join("animation.html"), crate::animation::html(&log))
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(())
}

/// A one-line description of an outcome.
pub fn describe(a: &PushArgs, o: &Outcome) -> String {
    format!(
        "{:.1} N·s at {:.0}° over {:.2} s: {} — {} step(s), {} plan(s), lowest pelvis {:.0} % of start, final COM speed {:.3} m/s, COM moved {:.3} m",
        a.impulse_ns,
        a.heading_deg,
        a.duration_s,
        if o.recovered {
            "RECOVERED"
        } else {
            "FELL / NOT AT REST"
        },
        o.steps,
        o.plans,
        100.0 * o.min_pelvis_fraction,
        o.end_com_speed,
        o.com_travel
    )
}
