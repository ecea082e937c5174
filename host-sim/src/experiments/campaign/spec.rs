//! The campaign spec (`SPEC.toml`): the distributions of the push and of the model errors, the
//! controller, and their defaults and range checks.

use crate::error::Error;
use crate::harness::push::{ControllerArgs, Push, PushArgs};
use crate::plant::config::PlantConfig;
use serde::{Deserialize, Serialize};

/// A uniform range `[lo, hi]` (`lo == hi`: that value).
pub type Range = [f64; 2];

/// The push of each run. Only the impulse has no default: the others default to every heading,
/// and `host-sim push`'s duration and start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushDist {
    /// Impulse (N·s), a constant force at the pelvis over the duration.
    pub impulse_ns: Range,
    /// Direction (deg): 0 from behind (forward), 90 toward the left. Default every heading.
    #[serde(default = "every_heading")]
    pub heading_deg: Range,
    /// Duration (s). Default `host-sim push`'s.
    #[serde(default = "push_duration")]
    pub duration_s: Range,
    /// Start (s after the run starts, standing). Default `host-sim push`'s.
    #[serde(default = "push_start")]
    pub start_s: Range,
    /// Fraction of the runs pushed at the torso (its COM, 0.43 m above the pelvis) instead of
    /// the pelvis.
    #[serde(default)]
    pub torso_fraction: f64,
}

/// A second push, some time after the first one starts (e.g. during the step it causes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecondPushDist {
    /// Impulse (N·s), at the pelvis.
    pub impulse_ns: Range,
    /// Direction (deg), as the first push's.
    pub heading_deg: Range,
    /// Duration (s).
    pub duration_s: Range,
    /// Start after the first push starts (s).
    pub delay_s: Range,
}

/// The plant's departures from the controller's model. Every field defaults to none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelDist {
    /// Every link's mass and inertia scaled by its own factor in 1 ± this.
    pub link_mass_spread: f64,
    /// Every link's COM moved by up to ± this along each axis of its frame (m).
    pub link_com_offset_m: f64,
    /// Every link's inertia tensor scaled by a further factor in 1 ± this.
    pub link_inertia_spread: f64,
    /// All plant masses relative to the controller's model, on top of the per-link factors.
    pub plant_mass_scale: Range,
    /// Every sensor noise level (potentiometers, load cells, IMU, F/T) times this.
    pub sensor_noise_scale: Range,
    /// Sensor delay (s).
    pub sensor_delay_s: Range,
    /// Valve command transport delay (s).
    pub command_delay_s: Range,
    /// Coulomb friction coefficient of the ground.
    pub friction: Range,
    /// Ground contact stiffness (normal and tangential) relative to `plant.toml`'s.
    pub contact_stiffness_scale: Range,
    /// Delay of the balance computer's commands (the servo's feed-forward, sent at 400 Hz) to
    /// the 5 kHz joint servos (s): the paper's off-board link.
    pub balance_command_delay_s: Range,
    /// Every valve's null bias within ± this (fraction of full opening), one draw per joint.
    pub valve_bias: f64,
    /// The plant's whole-body COM this much higher than the controller's model puts it (m): the
    /// torso's COM moved up by this × total mass / torso mass.
    pub com_height_error_m: Range,
    /// The floor under each foot moved by this (m) from where it lands after the push starts
    /// (positive: higher, the foot lands early).
    pub floor_step_m: Range,
}

impl Default for ModelDist {
    fn default() -> Self {
        let cfg = PlantConfig::checked_in().ok();
        let s = crate::harness::push::DEFAULT_PLANT_MASS_SCALE;
        let (delay, cmd, mu) = cfg.map_or((0.0025, 2e-4, 0.9), |c| {
            (c.sensors.delay_s, c.hal.command_delay_s, c.contact.friction)
        });
        ModelDist {
            link_mass_spread: 0.0,
            link_com_offset_m: 0.0,
            link_inertia_spread: 0.0,
            plant_mass_scale: [s, s],
            sensor_noise_scale: [1.0, 1.0],
            sensor_delay_s: [delay, delay],
            command_delay_s: [cmd, cmd],
            friction: [mu, mu],
            contact_stiffness_scale: [1.0, 1.0],
            balance_command_delay_s: [0.0, 0.0],
            valve_bias: 0.0,
            com_height_error_m: [0.0, 0.0],
            floor_step_m: [0.0, 0.0],
        }
    }
}

/// The controller every run uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// Footsteps planned ahead (1 or 2).
    pub lookahead: u8,
    /// Replan every this many balance ticks during the weight shift (0: only at the push).
    pub replan_every_ticks: u32,
    /// Steps allowed (0: no-step mode).
    pub max_steps: u32,
    /// Cross-over steps considered beside side steps (default on).
    pub cross_over: bool,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        let a = ControllerArgs::default();
        ControllerSpec {
            lookahead: a.lookahead,
            replan_every_ticks: a.replan_every_ticks,
            max_steps: a.max_steps,
            cross_over: a.cross_over,
        }
    }
}

/// The defaults of a spec's optional fields.
pub(crate) fn every_heading() -> Range {
    [-180.0, 180.0]
}

pub(crate) fn push_duration() -> Range {
    let d = Push::default().duration_s;
    [d, d]
}

pub(crate) fn push_start() -> Range {
    let s = Push::default().start_s;
    [s, s]
}

pub(crate) fn default_seed() -> u64 {
    1
}

pub(crate) fn default_after_s() -> f64 {
    PushArgs::default().after_s
}

/// A campaign (`SPEC.toml`). Only `runs` and `push.impulse_ns` are required; `seed` defaults to
/// 1, `after_s` to `host-sim push`'s 5 s, the controller and the model errors to `host-sim
/// push`'s (no error but its plant mass scale; [`ModelDist`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Runs.
    pub runs: usize,
    /// Campaign seed: run k's values come from (seed, k) only. Default 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Seconds simulated after each push starts. Default `host-sim push`'s.
    #[serde(default = "default_after_s")]
    pub after_s: f64,
    /// The controller.
    #[serde(default)]
    pub controller: ControllerSpec,
    /// The pushes.
    pub push: PushDist,
    /// The model errors.
    #[serde(default)]
    pub model: ModelDist,
    /// A second push in every run (none without).
    #[serde(default)]
    pub second_push: Option<SecondPushDist>,
    /// The plant's fast kernel ([`crate::plant::sim::Kernel::Fast`]) instead of the reference (`host-sim
    /// campaign --fast-plant` sets it).
    #[serde(default)]
    pub fast_plant: bool,
    /// The physics engine under the plant (`native` or `mujoco`; `host-sim campaign --engine`
    /// sets it). Default native.
    #[serde(default)]
    pub engine: crate::plant::engine::EngineKind,
    /// Physics rate (Hz), one of [`crate::sim_hal::PHYSICS_RATES_HZ`] (`host-sim campaign
    /// --physics-hz` sets it). Default the 20 kHz reference.
    #[serde(default = "default_physics_hz")]
    pub physics_hz: u64,
}

fn default_physics_hz() -> u64 {
    crate::sim_hal::PHYSICS_HZ
}

impl Spec {
    /// Parses and validates a spec; errors name the field.
    pub fn from_toml(text: &str) -> Result<Spec, Error> {
        let s: Spec = toml::from_str(text).map_err(Error::parse("campaign spec"))?;
        s.validate()?;
        Ok(s)
    }

    /// Checks every range: finite, `lo ≤ hi`, and inside what the plant and controller accept.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |why: String| Err(Error::invalid("campaign spec", why));
        let p = &self.push;
        let m = &self.model;
        let second = self.second_push.as_ref();
        let none = [0.0, 0.0];
        let ranges: [(&str, Range, f64, f64); 21] = [
            ("push.impulse_ns", p.impulse_ns, 0.0, 1e3),
            ("push.heading_deg", p.heading_deg, -360.0, 360.0),
            ("push.duration_s", p.duration_s, 1e-3, 2.0),
            ("push.start_s", p.start_s, 0.0, 30.0),
            ("model.plant_mass_scale", m.plant_mass_scale, 0.1, 10.0),
            ("model.sensor_noise_scale", m.sensor_noise_scale, 0.0, 100.0),
            ("model.sensor_delay_s", m.sensor_delay_s, 0.0, 0.05),
            ("model.command_delay_s", m.command_delay_s, 0.0, 0.05),
            ("model.friction", m.friction, 0.05, 5.0),
            (
                "model.contact_stiffness_scale",
                m.contact_stiffness_scale,
                0.1,
                10.0,
            ),
            ("model.link_mass_spread", [m.link_mass_spread; 2], 0.0, 0.9),
            (
                "model.balance_command_delay_s",
                m.balance_command_delay_s,
                0.0,
                0.05,
            ),
            ("model.valve_bias", [m.valve_bias; 2], 0.0, 0.2),
            ("model.com_height_error_m", m.com_height_error_m, -0.1, 0.1),
            ("model.floor_step_m", m.floor_step_m, -0.05, 0.05),
            ("push.torso_fraction", [p.torso_fraction; 2], 0.0, 1.0),
            (
                "second_push.impulse_ns",
                second.map_or(none, |s| s.impulse_ns),
                0.0,
                1e3,
            ),
            (
                "second_push.heading_deg",
                second.map_or(none, |s| s.heading_deg),
                -360.0,
                360.0,
            ),
            (
                "second_push.duration_s",
                second.map_or([0.1; 2], |s| s.duration_s),
                1e-3,
                2.0,
            ),
            (
                "second_push.delay_s",
                second.map_or(none, |s| s.delay_s),
                0.0,
                10.0,
            ),
            (
                "model.link_inertia_spread",
                [m.link_inertia_spread; 2],
                0.0,
                0.9,
            ),
        ];
        for (name, [lo, hi], min, max) in ranges {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= min && hi <= max) {
                return bad(format!(
                    "{name} = [{lo}, {hi}] must be finite, ordered and within [{min}, {max}]"
                ));
            }
        }
        crate::sim_hal::check_physics_hz(self.physics_hz)?;
        if !(m.link_com_offset_m.is_finite() && (0.0..=0.1).contains(&m.link_com_offset_m)) {
            return bad("model.link_com_offset_m must be within [0, 0.1] m".into());
        }
        if !(self.after_s.is_finite() && self.after_s > 0.0 && self.after_s <= 60.0) {
            return bad("after_s must be within (0, 60] s".into());
        }
        if self.runs == 0 {
            return bad("runs must be at least 1".into());
        }
        if !matches!(self.controller.lookahead, 1 | 2) {
            return bad("controller.lookahead must be 1 or 2".into());
        }
        Ok(())
    }
}
