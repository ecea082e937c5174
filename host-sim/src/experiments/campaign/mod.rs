//! Monte Carlo push campaigns: many closed-loop pushes, each with its own sampled push and model
//! errors, and what fraction the controller recovers from.
//!
//! A campaign is a TOML spec of uniform ranges (`[lo, hi]`; `lo == hi` is a constant) for the
//! push and for the plant's departures from the controller's model. Run `k` of a campaign draws
//! every one of its values from its own generator, seeded from the campaign seed and `k` alone,
//! so any run is reproduced by its index (`host-sim campaign SPEC --only-run K`) and any slice of
//! the runs (`--shard K/N`) gives the same records as the whole campaign does. [`summarise`]
//! depends on the sorted records only: merged shards give the single process's summary to the
//! byte.

pub mod plot;

use crate::error::Error;
use crate::harness::closed_loop::{ClosedLoop, Outcome, PushSpec, RecoveryCriterion};
use crate::harness::push::PushArgs;
use crate::harness::scenario::{Impulse, PushPoint};
use crate::plant::config::PlantConfig;
use firmware::controller::{Controller, Telemetry, Tuning};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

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
        let a = PushArgs::default();
        ControllerSpec {
            lookahead: a.lookahead,
            replan_every_ticks: a.replan_every_ticks,
            max_steps: a.max_steps,
            cross_over: a.cross_over,
        }
    }
}

/// The defaults of a spec's optional fields.
fn every_heading() -> Range {
    [-180.0, 180.0]
}

fn push_duration() -> Range {
    let d = PushArgs::default().duration_s;
    [d, d]
}

fn push_start() -> Range {
    let s = PushArgs::default().start_s;
    [s, s]
}

fn default_seed() -> u64 {
    1
}

fn default_after_s() -> f64 {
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

/// The generator of run `k` of a campaign seeded `seed`: ChaCha8 (as the sensor noise), one
/// stream per run.
fn run_rng(seed: u64, k: usize) -> ChaCha8Rng {
    let mut g = ChaCha8Rng::seed_from_u64(seed);
    g.set_stream(k as u64);
    g
}

/// Uniform in `[lo, hi]`; drawn even for a constant, so adding a range to a spec moves no other
/// draw.
fn in_range(g: &mut ChaCha8Rng, [lo, hi]: Range) -> f64 {
    let u: f64 = g.random();
    if hi > lo { lo + (hi - lo) * u } else { lo }
}

/// One link's sampled departure from the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkError {
    /// Mass (and inertia) factor.
    pub mass: f64,
    /// Further inertia factor.
    pub inertia: f64,
    /// COM offset in the link frame (m).
    pub com_offset_m: [f64; 3],
}

/// Everything sampled for one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Impulse (N·s).
    pub impulse_ns: f64,
    /// Heading (deg).
    pub heading_deg: f64,
    /// Push duration (s).
    pub duration_s: f64,
    /// Push start (s).
    pub start_s: f64,
    /// Plant mass scale.
    pub plant_mass_scale: f64,
    /// Sensor noise factor.
    pub sensor_noise_scale: f64,
    /// Sensor delay (s).
    pub sensor_delay_s: f64,
    /// Command delay (s).
    pub command_delay_s: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Contact stiffness factor.
    pub contact_stiffness_scale: f64,
    /// Sensor-noise seed.
    pub sensor_seed: u64,
    /// Per-link errors, by URDF link name (links with mass only).
    pub links: BTreeMap<String, LinkError>,
    /// Delay of the balance commands to the joint servos (s).
    #[serde(default)]
    pub balance_command_delay_s: f64,
    /// Valve null bias per HAL joint (fraction of full opening).
    #[serde(default)]
    pub valve_bias: [f64; hal::N_JOINTS],
    /// Whole-body COM height error of the plant against the model (m).
    #[serde(default)]
    pub com_height_error_m: f64,
    /// Floor step under a landing foot (m).
    #[serde(default)]
    pub floor_step_m: f64,
    /// The push is at the torso (else the pelvis).
    #[serde(default)]
    pub torso_push: bool,
    /// The second push: (impulse N·s, heading deg, duration s, start s), if any.
    #[serde(default)]
    pub second_push: Option<[f64; 4]>,
}

/// What one run did (a measurement is `None` when the run did not finish or it is not finite).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    /// Stands at the end ([`RecoveryCriterion::DEFAULT`]): [`Outcome::recovered`].
    pub recovered: bool,
    /// Touchdowns.
    pub steps: u32,
    /// Largest true COM speed (m/s).
    pub max_com_speed_mps: Option<f64>,
    /// Lowest pelvis height (m).
    pub min_pelvis_height_m: Option<f64>,
    /// Largest pelvis tilt, pitch or roll (rad).
    pub max_pelvis_tilt_rad: Option<f64>,
    /// Largest horizontal travel of a loaded foot (normal force above 100 N) (m).
    pub max_foot_slip_m: Option<f64>,
    /// Times the controller entered safe mode.
    pub safe_mode_entries: u32,
    /// PR-MPC plans the controller used although the QP did not report them optimal.
    pub non_optimal_plans: u32,
    /// Balance ticks that ran control and whose contact-force QP failed (neither optimal nor at
    /// its iteration cap: `Telemetry::contact_ok` false).
    #[serde(default)]
    pub contact_failures: u32,
    /// Balance ticks that ran control and whose IK least-squares system could not be solved
    /// (`Telemetry::ik_ok` false: the IK kept its last configuration).
    #[serde(default)]
    pub ik_failures: u32,
    /// Joints whose valve the controller found stuck and isolated (`Telemetry::isolated` at the
    /// end of the run). No valve is stuck in a campaign: each is a false alarm, or the watch
    /// seeing a fallen robot's joints move in ways no valve commanded.
    #[serde(default)]
    pub valve_isolations: u32,
    /// Of those, the ones isolated while the robot was up (pelvis above 80 % of its start
    /// height, the height "recovered" asks for): false alarms that could have made it fall.
    #[serde(default)]
    pub valve_isolations_while_up: u32,
    /// Valve commands the plant rejected as out of range.
    pub out_of_range_commands: u64,
    /// Logged samples with a non-finite valve opening (the state the commands drive; the HAL's
    /// command is an integer count, so a non-finite command cannot reach the valves as such).
    pub nan_commands: u64,
    /// The run panicked (caught; the campaign goes on).
    pub panicked: bool,
    /// The run stopped with an error (the message).
    pub error: Option<String>,
}

/// One line of `runs.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Run index in the campaign.
    pub run: usize,
    /// What was sampled.
    pub params: Params,
    /// What happened.
    pub outcome: RunOutcome,
}

/// The URDF's links that have mass, in file order.
fn massive_links(urdf: &str) -> Result<Vec<String>, Error> {
    let robot = urdf_rs::read_from_string(urdf).map_err(Error::parse("URDF"))?;
    Ok(robot
        .links
        .iter()
        .filter(|l| l.inertial.mass.value > 0.0)
        .map(|l| l.name.clone())
        .collect())
}

/// Run `k`'s values (`links`: the URDF's links with mass).
pub fn sample(spec: &Spec, k: usize, links: &[String]) -> Params {
    let mut g = run_rng(spec.seed, k);
    let (p, m) = (&spec.push, &spec.model);
    let spread = |g: &mut ChaCha8Rng, s: f64| in_range(g, [1.0 - s, 1.0 + s]);
    // Fields are drawn in the order written (a struct literal evaluates in source order); the
    // ones after `links` came later, so a spec without them gives the same runs as before.
    let (impulse_ns, heading_deg, duration_s, start_s) = (
        in_range(&mut g, p.impulse_ns),
        in_range(&mut g, p.heading_deg),
        in_range(&mut g, p.duration_s),
        in_range(&mut g, p.start_s),
    );
    Params {
        impulse_ns,
        heading_deg,
        duration_s,
        start_s,
        plant_mass_scale: in_range(&mut g, m.plant_mass_scale),
        sensor_noise_scale: in_range(&mut g, m.sensor_noise_scale),
        sensor_delay_s: in_range(&mut g, m.sensor_delay_s),
        command_delay_s: in_range(&mut g, m.command_delay_s),
        friction: in_range(&mut g, m.friction),
        contact_stiffness_scale: in_range(&mut g, m.contact_stiffness_scale),
        sensor_seed: g.random(),
        links: links
            .iter()
            .map(|name| {
                let e = LinkError {
                    mass: spread(&mut g, m.link_mass_spread),
                    inertia: spread(&mut g, m.link_inertia_spread),
                    com_offset_m: [0; 3]
                        .map(|_| in_range(&mut g, [-m.link_com_offset_m, m.link_com_offset_m])),
                };
                (name.clone(), e)
            })
            .collect(),
        balance_command_delay_s: in_range(&mut g, m.balance_command_delay_s),
        valve_bias: [(); hal::N_JOINTS].map(|_| in_range(&mut g, [-m.valve_bias, m.valve_bias])),
        com_height_error_m: in_range(&mut g, m.com_height_error_m),
        floor_step_m: in_range(&mut g, m.floor_step_m),
        torso_push: g.random::<f64>() < p.torso_fraction,
        second_push: spec.second_push.as_ref().map(|s| {
            [
                in_range(&mut g, s.impulse_ns),
                in_range(&mut g, s.heading_deg),
                in_range(&mut g, s.duration_s),
                start_s + in_range(&mut g, s.delay_s),
            ]
        }),
    }
}

/// The link whose COM carries the whole-body COM height error.
const TORSO: &str = "torso";

/// The URDF with each link's sampled error applied, and the torso's COM raised by
/// `com_height_error_m` × total mass / torso mass.
fn perturbed_urdf(
    urdf: &str,
    links: &BTreeMap<String, LinkError>,
    com_height_error_m: f64,
) -> Result<String, Error> {
    let mut robot = urdf_rs::read_from_string(urdf).map_err(Error::parse("URDF"))?;
    if com_height_error_m != 0.0 {
        let total: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
        let torso = robot
            .links
            .iter_mut()
            .find(|l| l.name == TORSO)
            .ok_or_else(|| {
                Error::invalid(
                    "campaign spec",
                    format!("a COM height error needs a link `{TORSO}` in the URDF"),
                )
            })?;
        let m = torso.inertial.mass.value.max(1e-9);
        // Raised before the per-link errors scale the masses: the error is against the model.
        torso.inertial.origin.xyz.0[2] += com_height_error_m * total / m;
    }
    for l in &mut robot.links {
        let Some(e) = links.get(&l.name) else {
            continue;
        };
        let i = &mut l.inertial;
        i.mass.value *= e.mass;
        let s = e.mass * e.inertia;
        for v in [
            &mut i.inertia.ixx,
            &mut i.inertia.ixy,
            &mut i.inertia.ixz,
            &mut i.inertia.iyy,
            &mut i.inertia.iyz,
            &mut i.inertia.izz,
        ] {
            *v *= s;
        }
        for (x, d) in i.origin.xyz.0.iter_mut().zip(e.com_offset_m) {
            *x += d;
        }
    }
    urdf_rs::write_to_string(&robot).map_err(Error::parse("URDF (writing)"))
}

/// The plant configuration of one run.
fn perturbed_config(base: &PlantConfig, p: &Params) -> PlantConfig {
    let mut c = base.clone();
    c.contact.friction = p.friction;
    c.contact.normal_stiffness_npm *= p.contact_stiffness_scale;
    c.contact.tangential_stiffness_npm *= p.contact_stiffness_scale;
    let s = &mut c.sensors;
    s.seed = p.sensor_seed;
    s.delay_s = p.sensor_delay_s;
    for v in [
        &mut s.pot_noise_rad,
        &mut s.load_noise_n,
        &mut s.imu_orientation_noise_rad,
        &mut s.gyro_noise_rps,
        &mut s.accel_noise_mps2,
        &mut s.ft_force_noise_n,
        &mut s.ft_torque_noise_nm,
    ] {
        *v *= p.sensor_noise_scale;
    }
    c.hal.command_delay_s = p.command_delay_s;
    c
}

/// The plant every run starts from: the checked-in URDF and configuration (or `files`).
#[derive(Debug, Clone)]
pub struct Base {
    /// URDF text.
    pub urdf: String,
    /// Configuration.
    pub config: PlantConfig,
    /// Links with mass, in file order.
    pub links: Vec<String>,
}

impl Base {
    /// From the run-time files, or the compiled-in ones.
    pub fn load(files: &crate::harness::push::PlantFiles) -> Result<Base, Error> {
        let urdf = files.urdf()?;
        let links = massive_links(&urdf)?;
        Ok(Base {
            config: files.config()?,
            urdf,
            links,
        })
    }
}

/// The closed loop of run `p`, set up and not yet run, and the seconds to run.
pub fn setup_run(spec: &Spec, base: &Base, p: &Params) -> Result<(ClosedLoop, f64), Error> {
    let args = PushArgs {
        impulse_ns: p.impulse_ns,
        heading_deg: p.heading_deg,
        duration_s: p.duration_s,
        start_s: p.start_s,
        point: if p.torso_push {
            PushPoint::Torso
        } else {
            PushPoint::Pelvis
        },
        after_s: spec.after_s,
        max_steps: spec.controller.max_steps,
        lookahead: spec.controller.lookahead,
        replan_every_ticks: spec.controller.replan_every_ticks,
        cross_over: spec.controller.cross_over,
        plant_mass_scale: p.plant_mass_scale,
        seed: Some(p.sensor_seed),
        kernel: crate::plant::sim::Kernel::fast_if(spec.fast_plant),
        ..PushArgs::default()
    };
    let urdf = perturbed_urdf(&base.urdf, &p.links, p.com_height_error_m)?;
    let (mut cl, seconds) =
        crate::harness::push::setup_push_with(&args, &urdf, perturbed_config(&base.config, p))?;
    if let Some([impulse, heading, duration, start]) = p.second_push {
        let push = PushSpec::from(Impulse {
            impulse_ns: impulse,
            heading_rad: heading.to_radians(),
            start_s: start,
            duration_s: duration,
            ..Impulse::default()
        });
        cl.hal.robot.add_push(&push)?;
    }
    cl.link.command_delay_s = p.balance_command_delay_s;
    cl.hal.faults.valve_bias = p.valve_bias;
    if p.floor_step_m != 0.0 {
        cl.hal.faults.floor_step = Some(crate::plant::faults::FloorStep {
            height_m: p.floor_step_m,
            from_s: p.start_s,
        });
    }
    let end = p.second_push.map_or(0.0, |s| s[3] - p.start_s);
    Ok((cl, seconds + end))
}

/// What the log of a finished run shows.
fn measure(cl: &ClosedLoop, o: &Outcome) -> RunOutcome {
    let log = &cl.log;
    let speed = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let mut slip: f64 = 0.0;
    for foot in 0..2 {
        // Horizontal travel from where a foot was when it took load, while it carries load.
        let mut anchor: Option<[f64; 2]> = None;
        for s in log {
            let loaded = s.foot_fz[foot] > 100.0;
            let at = [s.feet[foot][0], s.feet[foot][1]];
            match (loaded, anchor) {
                (true, None) => anchor = Some(at),
                (true, Some(a)) => slip = slip.max((at[0] - a[0]).hypot(at[1] - a[1])),
                (false, _) => anchor = None,
            }
        }
    }
    let safe_entries = log
        .windows(2)
        .filter(|w| !w[0].telemetry.safe && w[1].telemetry.safe)
        .count()
        + usize::from(log.first().is_some_and(|s| s.telemetry.safe));
    // Up: the pelvis above the height `Outcome::recovered` asks for.
    let up_z =
        RecoveryCriterion::DEFAULT.min_pelvis_fraction * log.first().map_or(0.0, |f| f.pelvis[2]);
    RunOutcome {
        recovered: o.recovered,
        steps: o.steps,
        max_com_speed_mps: finite(log.iter().map(|s| speed(&s.com_vel)).fold(0.0, f64::max)),
        min_pelvis_height_m: finite(
            log.iter()
                .map(|s| s.pelvis[2])
                .fold(f64::INFINITY, f64::min),
        ),
        max_pelvis_tilt_rad: finite(
            log.iter()
                .map(|s| s.pelvis_tilt[0].abs().max(s.pelvis_tilt[1].abs()))
                .fold(0.0, f64::max),
        ),
        max_foot_slip_m: finite(slip),
        safe_mode_entries: safe_entries as u32,
        non_optimal_plans: log
            .windows(2)
            .filter(|w| w[1].telemetry.plans > w[0].telemetry.plans && !w[1].telemetry.plan_optimal)
            .count() as u32,
        contact_failures: control_ticks(log).filter(|t| !t.contact_ok).count() as u32,
        ik_failures: control_ticks(log).filter(|t| !t.ik_ok).count() as u32,
        valve_isolations: log.last().map_or(0, |s| s.telemetry.isolated.count_ones()),
        valve_isolations_while_up: log
            .iter()
            .take_while(|s| s.pelvis[2] > up_z)
            .last()
            .map_or(0, |s| s.telemetry.isolated.count_ones()),
        out_of_range_commands: cl.hal.rejected_commands(),
        nan_commands: log
            .iter()
            .filter(|s| s.valve_opening.iter().any(|v| !v.is_finite()))
            .count() as u64,
        panicked: false,
        error: None,
    }
}

/// The telemetry of the logged balance ticks that ran control: a good frame (the bad-frame count
/// did not grow) outside safe mode. A tick without control keeps the last tick's flags, so
/// counting every sample would count a failure again for each tick held after it.
fn control_ticks(log: &[crate::harness::closed_loop::Sample]) -> impl Iterator<Item = &Telemetry> {
    log.windows(2)
        .filter(|w| w[1].telemetry.bad_ticks == w[0].telemetry.bad_ticks && !w[1].telemetry.safe)
        .map(|w| &w[1].telemetry)
}

/// `Some(x)` for a finite `x` (JSON has no NaN).
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// A run that did not finish: what it says instead of an outcome.
fn failed(panicked: bool, error: Option<String>) -> RunOutcome {
    RunOutcome {
        recovered: false,
        steps: 0,
        max_com_speed_mps: None,
        min_pelvis_height_m: None,
        max_pelvis_tilt_rad: None,
        max_foot_slip_m: None,
        safe_mode_entries: 0,
        non_optimal_plans: 0,
        contact_failures: 0,
        ik_failures: 0,
        valve_isolations: 0,
        valve_isolations_while_up: 0,
        out_of_range_commands: 0,
        nan_commands: 0,
        panicked,
        error,
    }
}

/// Run `k` run to the end with its controller's tuning changed by `tweak` before it starts
/// (what a fix decides: the same run with the fix turned off), for diagnosis; errors are
/// returned, panics are not caught.
pub fn run_tweaked(
    spec: &Spec,
    base: &Base,
    k: usize,
    tweak: &dyn Fn(&mut Tuning),
) -> Result<ClosedLoop, Error> {
    let params = sample(spec, k, &base.links);
    let (mut cl, seconds) = setup_run(spec, base, &params)?;
    let mut tuning = cl.ctrl.tuning;
    tweak(&mut tuning);
    *cl.ctrl = Controller::new(tuning);
    cl.run(seconds)?;
    Ok(cl)
}

/// Runs run `k` to the end (a panic is caught and recorded).
pub fn run_one(spec: &Spec, base: &Base, k: usize) -> Record {
    let params = sample(spec, k, &base.links);
    let go = || -> Result<RunOutcome, Error> {
        let (mut cl, seconds) = setup_run(spec, base, &params)?;
        cl.run(seconds)?;
        Ok(measure(&cl, &cl.outcome()))
    };
    let outcome = match std::panic::catch_unwind(std::panic::AssertUnwindSafe(go)) {
        Ok(Ok(o)) => o,
        Ok(Err(e)) => failed(false, Some(e.to_string())),
        Err(p) => failed(
            true,
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())),
        ),
    };
    Record {
        run: k,
        params,
        outcome,
    }
}

/// Which runs a process takes: `index`-th of `count` interleaved slices (runs k with
/// k mod count = index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This slice, 0-based.
    pub index: usize,
    /// Slices in all.
    pub count: usize,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` (0 ≤ K < N).
    pub fn parse(s: &str) -> Result<Shard, Error> {
        let bad = || Error::invalid(format!("--shard {s}"), "expected K/N with 0 <= K < N");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The run indices of this slice.
    pub fn runs(&self, total: usize) -> Vec<usize> {
        (self.index..total).step_by(self.count.max(1)).collect()
    }
}

/// Runs a slice of a campaign on `threads` threads; records in run order.
pub fn run(
    spec: &Spec,
    base: &Base,
    shard: Shard,
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Record> {
    let runs = shard.runs(spec.runs);
    crate::harness::sweep::parallel_map(runs.len(), threads, progress, &|i| {
        run_one(spec, base, runs[i])
    })
}

/// Recovered runs in one impulse bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bin {
    /// Lower edge (N·s).
    pub impulse_lo_ns: f64,
    /// Upper edge (N·s).
    pub impulse_hi_ns: f64,
    /// Runs in the bin.
    pub runs: usize,
    /// Of them recovered.
    pub recovered: usize,
}

/// Recovered runs of one class of runs (steps taken, heading sector), with the Wilson 95 %
/// interval of its rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Group {
    /// What the runs have in common ("1 step", "forward-left", …).
    pub label: String,
    /// Runs in the class.
    pub runs: usize,
    /// Of them recovered.
    pub recovered: usize,
    /// recovered / runs (0 without runs).
    pub success_rate: f64,
    /// Wilson score interval (95 %): lower end.
    pub wilson95_low: f64,
    /// Upper end.
    pub wilson95_high: f64,
}

impl Group {
    /// The class `label` of `runs`.
    fn of(label: &str, runs: &[&Record]) -> Group {
        let n = runs.len();
        let k = runs.iter().filter(|r| r.outcome.recovered).count();
        let (lo, hi) = wilson95(k, n);
        Group {
            label: label.to_string(),
            runs: n,
            recovered: k,
            success_rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
            wilson95_low: lo,
            wilson95_high: hi,
        }
    }

    /// "k of n (r %, Wilson lo-hi %)".
    pub fn describe(&self) -> String {
        if self.runs == 0 {
            return "no runs".into();
        }
        format!(
            "{} of {} ({:.1} %, Wilson 95 % {:.1}-{:.1} %)",
            self.recovered,
            self.runs,
            100.0 * self.success_rate,
            100.0 * self.wilson95_low,
            100.0 * self.wilson95_high
        )
    }
}

/// The classes of steps taken ([`RunOutcome::steps`], touchdowns): 0, 1, 2, 3 or more.
pub const STEP_CLASSES: [&str; 4] = ["no step", "1 step", "2 steps", "3+ steps"];

/// The class of `steps` touchdowns in [`STEP_CLASSES`].
pub fn step_class(steps: u32) -> usize {
    (steps as usize).min(STEP_CLASSES.len() - 1)
}

/// The eight heading sectors, 45° wide and centred on their name's direction (the push's
/// heading: 0° from behind, pushing forward; 90° toward the left).
pub const HEADING_SECTORS: [&str; 8] = [
    "forward",
    "forward-left",
    "left",
    "back-left",
    "backward",
    "back-right",
    "right",
    "forward-right",
];

/// The sector of `heading_deg` in [`HEADING_SECTORS`] (sector k spans 45k ± 22.5°, any turn).
pub fn heading_sector(heading_deg: f64) -> usize {
    let h = (heading_deg + 22.5).rem_euclid(360.0);
    ((h / 45.0) as usize).min(HEADING_SECTORS.len() - 1)
}

/// How one sampled parameter separates failures from recoveries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensitivity {
    /// Parameter (a `Params` field, or `mass:LINK`).
    pub parameter: String,
    /// Mean over the runs that failed.
    pub mean_failed: f64,
    /// Mean over the runs that recovered.
    pub mean_recovered: f64,
    /// Probability that a failed run's value exceeds a recovered run's (ties count half): 0.5
    /// when the parameter does not matter, toward 1 when large values fail, toward 0 when small
    /// ones do (the Mann-Whitney statistic as a fraction).
    pub auc_failed_above: f64,
}

/// `summary.json`: everything is a function of the sorted records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// What "recovered" means here.
    #[serde(default)]
    pub recovery_criterion: RecoveryCriterion,
    /// Runs recorded.
    pub runs: usize,
    /// Of them recovered.
    pub recovered: usize,
    /// recovered / runs.
    pub success_rate: f64,
    /// Wilson score interval (95 %) of the success rate: lower end.
    pub wilson95_low: f64,
    /// Upper end.
    pub wilson95_high: f64,
    /// Samples with a non-finite valve opening, over every run.
    pub nan_commands: u64,
    /// Valve commands rejected as out of range, over every run.
    pub out_of_range_commands: u64,
    /// Runs that panicked.
    pub panics: usize,
    /// Runs that stopped with an error.
    pub errors: usize,
    /// Safe-mode entries over every run.
    pub safe_mode_entries: u64,
    /// Plans used although not optimal, over every run.
    pub non_optimal_plans: u64,
    /// Balance ticks whose contact QP failed, over every run.
    #[serde(default)]
    pub contact_failures: u64,
    /// Balance ticks whose IK system could not be solved, over every run.
    #[serde(default)]
    pub ik_failures: u64,
    /// Valves found stuck and isolated, over every run.
    #[serde(default)]
    pub valve_isolations: u64,
    /// Of those, the ones isolated while the robot was up.
    #[serde(default)]
    pub valve_isolations_while_up: u64,
    /// Success by steps taken ([`STEP_CLASSES`]: 0, 1, 2, 3+).
    #[serde(default)]
    pub by_steps: Vec<Group>,
    /// Success of the runs that took at least one step.
    #[serde(default)]
    pub stepped: Option<Group>,
    /// Success of the runs that took two or more steps.
    #[serde(default)]
    pub two_or_more_steps: Option<Group>,
    /// Success per heading sector ([`HEADING_SECTORS`]), every run.
    #[serde(default)]
    pub by_heading: Vec<Group>,
    /// Success per heading sector of the runs that stepped.
    #[serde(default)]
    pub stepped_by_heading: Vec<Group>,
    /// Success by impulse, ten bins over the spec's range.
    pub by_impulse: Vec<Bin>,
    /// Parameters by how well they separate failures from recoveries (|AUC − 0.5| first).
    pub sensitivity: Vec<Sensitivity>,
}

impl Summary {
    /// One sentence of the figures: runs, recovered, the rate and its interval, the bad
    /// commands, panics, errors and safe-mode entries, and the runs that stepped (one step or
    /// more, two or more) with their rates.
    pub fn headline(&self) -> String {
        format!(
            "{} runs, {} recovered: success {:.1} % (Wilson 95 % interval {:.1}-{:.1} %); \
             {} non-finite valve openings, {} out-of-range valve commands, {} panics, {} errors, \
             {} safe-mode entries; {} plans used though not optimal, {} failed contact solves, \
             {} failed IK solves, {} valves isolated ({} while the robot was up); stepped: {}; \
             two or more steps: {}",
            self.runs,
            self.recovered,
            100.0 * self.success_rate,
            100.0 * self.wilson95_low,
            100.0 * self.wilson95_high,
            self.nan_commands,
            self.out_of_range_commands,
            self.panics,
            self.errors,
            self.safe_mode_entries,
            self.non_optimal_plans,
            self.contact_failures,
            self.ik_failures,
            self.valve_isolations,
            self.valve_isolations_while_up,
            self.stepped.as_ref().map_or("—".into(), Group::describe),
            self.two_or_more_steps
                .as_ref()
                .map_or("—".into(), Group::describe),
        )
    }
}

/// The Wilson score interval of `k` successes in `n` trials at z = 1.96.
pub fn wilson95(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, 1.959_963_984_540_054);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z / d * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((c - h).max(0.0), (c + h).min(1.0))
}

/// The sampled scalars of a run by name (the sensitivity table's rows).
fn scalars(p: &Params) -> Vec<(String, f64)> {
    let mut v = vec![
        ("impulse_ns".to_string(), p.impulse_ns),
        ("heading_deg".into(), p.heading_deg),
        ("duration_s".into(), p.duration_s),
        ("start_s".into(), p.start_s),
        ("plant_mass_scale".into(), p.plant_mass_scale),
        ("sensor_noise_scale".into(), p.sensor_noise_scale),
        ("sensor_delay_s".into(), p.sensor_delay_s),
        ("command_delay_s".into(), p.command_delay_s),
        ("friction".into(), p.friction),
        ("contact_stiffness_scale".into(), p.contact_stiffness_scale),
        ("balance_command_delay_s".into(), p.balance_command_delay_s),
        (
            "valve_bias_max_abs".into(),
            p.valve_bias.iter().fold(0.0, |a, b| a.max(b.abs())),
        ),
        ("com_height_error_m".into(), p.com_height_error_m),
        ("floor_step_m".into(), p.floor_step_m),
        ("torso_push".into(), f64::from(u8::from(p.torso_push))),
    ];
    if let Some([impulse, heading, _, start]) = p.second_push {
        v.push(("second_push_impulse_ns".into(), impulse));
        v.push(("second_push_heading_deg".into(), heading));
        v.push(("second_push_start_s".into(), start));
    }
    for (name, e) in &p.links {
        v.push((format!("mass:{name}"), e.mass));
        v.push((format!("inertia:{name}"), e.inertia));
        for (a, d) in ["x", "y", "z"].iter().zip(e.com_offset_m) {
            v.push((format!("com_{a}:{name}"), d));
        }
    }
    v
}

/// The fraction of (failed, recovered) pairs where the failed value is larger, ties half.
fn auc(failed: &[f64], recovered: &[f64]) -> f64 {
    if failed.is_empty() || recovered.is_empty() {
        return 0.5;
    }
    let mut all: Vec<(f64, bool)> = failed
        .iter()
        .map(|v| (*v, true))
        .chain(recovered.iter().map(|v| (*v, false)))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Mid-ranks (1-based) over ties; the failed runs' rank sum gives the statistic.
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < all.len() {
        let mut j = i;
        while j + 1 < all.len() && all[j + 1].0 == all[i].0 {
            j += 1;
        }
        let mid = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += mid * all[i..=j].iter().filter(|x| x.1).count() as f64;
        i = j + 1;
    }
    let (nf, nr) = (failed.len() as f64, recovered.len() as f64);
    (rank_sum - nf * (nf + 1.0) / 2.0) / (nf * nr)
}

/// The summary of a campaign's records (any order: they are sorted by run first).
pub fn summarise(spec: &Spec, records: &[Record]) -> Summary {
    let mut rs: Vec<&Record> = records.iter().collect();
    rs.sort_by_key(|r| r.run);
    let n = rs.len();
    let k = rs.iter().filter(|r| r.outcome.recovered).count();
    let (lo, hi) = wilson95(k, n);
    let [i0, i1] = spec.push.impulse_ns;
    let width = ((i1 - i0) / 10.0).max(1e-9);
    let mut by_impulse: Vec<Bin> = (0..10)
        .map(|b| Bin {
            impulse_lo_ns: i0 + width * b as f64,
            impulse_hi_ns: i0 + width * (b + 1) as f64,
            runs: 0,
            recovered: 0,
        })
        .collect();
    for r in &rs {
        let b = (((r.params.impulse_ns - i0) / width).floor().max(0.0) as usize).min(9);
        by_impulse[b].runs += 1;
        by_impulse[b].recovered += usize::from(r.outcome.recovered);
    }
    by_impulse.retain(|b| b.runs > 0 || i1 > i0);
    let mut columns: BTreeMap<String, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for r in &rs {
        for (name, v) in scalars(&r.params) {
            let c = columns.entry(name).or_default();
            if r.outcome.recovered {
                &mut c.1
            } else {
                &mut c.0
            }
            .push(v);
        }
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let mut sensitivity: Vec<Sensitivity> = columns
        .into_iter()
        .map(|(parameter, (f, r))| Sensitivity {
            mean_failed: mean(&f),
            mean_recovered: mean(&r),
            auc_failed_above: auc(&f, &r),
            parameter,
        })
        .collect();
    sensitivity.sort_by(|a, b| {
        (b.auc_failed_above - 0.5)
            .abs()
            .total_cmp(&(a.auc_failed_above - 0.5).abs())
            .then_with(|| a.parameter.cmp(&b.parameter))
    });
    let class = |label: &str, keep: &dyn Fn(&Record) -> bool| {
        let runs: Vec<&Record> = rs.iter().copied().filter(|r| keep(r)).collect();
        Group::of(label, &runs)
    };
    let steps = |r: &Record| r.outcome.steps;
    let sector = |r: &Record| heading_sector(r.params.heading_deg);
    // A per-run count summed over the runs.
    let total = |count: fn(&RunOutcome) -> u32| -> u64 {
        rs.iter().map(|r| u64::from(count(&r.outcome))).sum()
    };
    Summary {
        recovery_criterion: RecoveryCriterion::DEFAULT,
        runs: n,
        recovered: k,
        success_rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
        wilson95_low: lo,
        wilson95_high: hi,
        nan_commands: rs.iter().map(|r| r.outcome.nan_commands).sum(),
        out_of_range_commands: rs.iter().map(|r| r.outcome.out_of_range_commands).sum(),
        panics: rs.iter().filter(|r| r.outcome.panicked).count(),
        errors: rs.iter().filter(|r| r.outcome.error.is_some()).count(),
        safe_mode_entries: total(|o| o.safe_mode_entries),
        non_optimal_plans: total(|o| o.non_optimal_plans),
        contact_failures: total(|o| o.contact_failures),
        ik_failures: total(|o| o.ik_failures),
        valve_isolations: total(|o| o.valve_isolations),
        valve_isolations_while_up: total(|o| o.valve_isolations_while_up),
        by_steps: (0..STEP_CLASSES.len())
            .map(|c| class(STEP_CLASSES[c], &|r| step_class(steps(r)) == c))
            .collect(),
        stepped: Some(class("stepped", &|r| steps(r) >= 1)),
        two_or_more_steps: Some(class("2+ steps", &|r| steps(r) >= 2)),
        by_heading: (0..HEADING_SECTORS.len())
            .map(|h| class(HEADING_SECTORS[h], &|r| sector(r) == h))
            .collect(),
        stepped_by_heading: (0..HEADING_SECTORS.len())
            .map(|h| class(HEADING_SECTORS[h], &|r| sector(r) == h && steps(r) >= 1))
            .collect(),
        by_impulse,
        sensitivity,
    }
}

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

/// The record of run `k` from its finished closed loop.
pub fn record_of(k: usize, params: Params, cl: &ClosedLoop) -> Record {
    Record {
        run: k,
        params,
        outcome: measure(cl, &cl.outcome()),
    }
}

/// Run `k` of `spec` alone, run to its end: its closed loop (for the full outputs) and record.
pub fn rerun(spec: &Spec, base: &Base, k: usize) -> Result<(ClosedLoop, Record), Error> {
    let params = sample(spec, k, &base.links);
    let (mut cl, seconds) = setup_run(spec, base, &params)?;
    cl.run(seconds)?;
    let record = record_of(k, params, &cl);
    Ok((cl, record))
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
    plot::write_campaign_plots(dir, &m.spec, &s, records)?;
    Ok(s)
}

/// Pretty JSON with a trailing newline.
fn pretty<T: Serialize>(v: &T) -> Result<String, Error> {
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

/// `runs.csv` text: one row per run, every sampled value and outcome as a column.
pub fn csv(records: &[Record]) -> String {
    let mut rs: Vec<&Record> = records.iter().collect();
    rs.sort_by_key(|r| r.run);
    let names: Vec<String> = rs.first().map_or_else(Vec::new, |r| {
        scalars(&r.params).into_iter().map(|(n, _)| n).collect()
    });
    let mut out = format!(
        "run,sensor_seed,{},recovered,steps,max_com_speed_mps,min_pelvis_height_m,max_pelvis_tilt_rad,max_foot_slip_m,safe_mode_entries,non_optimal_plans,contact_failures,ik_failures,valve_isolations,valve_isolations_while_up,out_of_range_commands,nan_commands,panicked,error\n",
        names.join(",")
    );
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
    for r in rs {
        let o = &r.outcome;
        let vals: Vec<String> = scalars(&r.params)
            .iter()
            .map(|(_, v)| v.to_string())
            .collect();
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.run,
            r.params.sensor_seed,
            vals.join(","),
            o.recovered,
            o.steps,
            opt(o.max_com_speed_mps),
            opt(o.min_pelvis_height_m),
            opt(o.max_pelvis_tilt_rad),
            opt(o.max_foot_slip_m),
            o.safe_mode_entries,
            o.non_optimal_plans,
            o.contact_failures,
            o.ik_failures,
            o.valve_isolations,
            o.valve_isolations_while_up,
            o.out_of_range_commands,
            o.nan_commands,
            o.panicked,
            o.error.as_deref().unwrap_or("").replace([',', '\n'], " "),
        ));
    }
    out
}

/// The runs that fared worst: failures first (lowest pelvis first), then the recovered runs
/// with the lowest pelvis.
pub fn worst(records: &[Record], n: usize) -> Vec<&Record> {
    let mut rs: Vec<&Record> = records.iter().collect();
    let key = |r: &Record| r.outcome.min_pelvis_height_m.unwrap_or(f64::NEG_INFINITY);
    rs.sort_by(|a, b| {
        a.outcome
            .recovered
            .cmp(&b.outcome.recovered)
            .then_with(|| key(a).total_cmp(&key(b)))
            .then_with(|| a.run.cmp(&b.run))
    });
    rs.truncate(n);
    rs
}

/// The success tables by steps taken and by heading sector (all runs, and the runs that
/// stepped), each rate with its Wilson 95 % interval.
fn group_tables(s: &Summary) -> String {
    // " total | recovered | rate | Wilson " of a class.
    let cells = |g: &Group| {
        if g.runs == 0 {
            " 0 | 0 | — | — ".to_string()
        } else {
            format!(
                " {} | {} | {:.1} % | {:.1}-{:.1} % ",
                g.runs,
                g.recovered,
                100.0 * g.success_rate,
                100.0 * g.wilson95_low,
                100.0 * g.wilson95_high
            )
        }
    };
    let mut m = String::from(
        "By steps taken (touchdowns):\n\n| runs | total | recovered | rate | Wilson 95 % |\n\
         |---|---:|---:|---:|---|\n",
    );
    for g in s
        .by_steps
        .iter()
        .chain(&s.stepped)
        .chain(&s.two_or_more_steps)
    {
        m.push_str(&format!("| {} |{}|\n", g.label, cells(g)));
    }
    m.push_str(
        "\nBy heading sector (45° each, centred on the direction the push drives the robot; \
         all runs, then the runs that stepped):\n\n| sector | total | recovered | rate | \
         Wilson 95 % | stepped | recovered | rate | Wilson 95 % |\n\
         |---|---:|---:|---:|---|---:|---:|---:|---|\n",
    );
    for (a, b) in s.by_heading.iter().zip(&s.stepped_by_heading) {
        m.push_str(&format!("| {} |{}|{}|\n", a.label, cells(a), cells(b)));
    }
    m.push('\n');
    m
}

/// `summary.md`: the figures, success by impulse, the worst runs with the command that
/// reproduces each, and the sensitivity table. `reproduce(k)` is the command line of run k.
pub fn markdown(s: &Summary, records: &[Record], reproduce: &dyn Fn(usize) -> String) -> String {
    let mut m = format!(
        "# Push campaign\n\n{}.\n\nRecovered: {}.\n\n",
        s.headline(),
        s.recovery_criterion.describe()
    );
    m.push_str(&group_tables(s));
    m.push_str("| impulse (N·s) | runs | recovered | rate |\n|---|---:|---:|---:|\n");
    for b in &s.by_impulse {
        let rate = if b.runs > 0 {
            format!("{:.0} %", 100.0 * b.recovered as f64 / b.runs as f64)
        } else {
            "—".into()
        };
        m.push_str(&format!(
            "| {:.1}-{:.1} | {} | {} | {rate} |\n",
            b.impulse_lo_ns, b.impulse_hi_ns, b.runs, b.recovered
        ));
    }
    m.push_str("\nWorst runs (failures first, lowest pelvis first):\n\n| run | impulse (N·s) | heading (°) | duration (s) | recovered | steps | lowest pelvis (m) | reproduce |\n|---:|---:|---:|---:|---|---:|---:|---|\n");
    for r in worst(records, 10) {
        let p = &r.params;
        m.push_str(&format!(
            "| {} | {:.1} | {:.0} | {:.2} | {} | {} | {} | `{}` |\n",
            r.run,
            p.impulse_ns,
            p.heading_deg,
            p.duration_s,
            r.outcome.recovered,
            r.outcome.steps,
            r.outcome
                .min_pelvis_height_m
                .map_or("—".into(), |z| format!("{z:.3}")),
            reproduce(r.run)
        ));
    }
    m.push_str("\nSensitivity: how well each sampled parameter separates failures from recoveries (AUC: the chance a failed run's value is above a recovered run's; 0.5 = no effect). Top 15:\n\n| parameter | mean, failed | mean, recovered | AUC |\n|---|---:|---:|---:|\n");
    for x in s.sensitivity.iter().take(15) {
        m.push_str(&format!(
            "| {} | {:.4} | {:.4} | {:.3} |\n",
            x.parameter, x.mean_failed, x.mean_recovered, x.auc_failed_above
        ));
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sectors_and_step_classes_split_at_their_edges() {
        // Sector k spans 45k ± 22.5° whatever the turn the heading is written in.
        for (h, k) in [
            (0.0, 0),
            (22.4, 0),
            (22.6, 1),
            (-22.4, 0),
            (-22.6, 7),
            (90.0, 2),
            (180.0, 4),
            (-180.0, 4),
            (-135.0, 5),
            (-90.0, 6),
            (315.0, 7),
            (-315.0, 1),
        ] {
            assert_eq!(heading_sector(h), k, "{h}°");
        }
        assert_eq!(
            [0, 1, 2, 3, 7].map(step_class),
            [0, 1, 2, 3, 3],
            "3 or more steps are one class"
        );
    }

    #[test]
    fn the_summary_counts_each_class_with_its_wilson_interval() {
        let spec = Spec::from_toml(
            "runs = 6\nseed = 3\nafter_s = 1.0\n[push]\nimpulse_ns = [40.0, 60.0]\n\
             heading_deg = [0.0, 0.0]\nduration_s = [0.1, 0.1]\nstart_s = [1.0, 1.0]\n",
        )
        .unwrap();
        // (heading, steps, recovered) by hand: two standing forward (both up), a forward
        // step (up), two left with two steps (one up), a backward three-step run (down).
        let runs = [
            (0.0, 0, true),
            (10.0, 0, true),
            (-5.0, 1, true),
            (90.0, 2, true),
            (100.0, 2, false),
            (170.0, 3, false),
        ];
        let records: Vec<Record> = runs
            .iter()
            .enumerate()
            .map(|(k, &(h, steps, recovered))| {
                let mut params = sample(&spec, k, &[]);
                params.heading_deg = h;
                let mut outcome = failed(false, None);
                outcome.steps = steps;
                outcome.recovered = recovered;
                Record {
                    run: k,
                    params,
                    outcome,
                }
            })
            .collect();
        let s = summarise(&spec, &records);
        let counts = |g: &[Group]| g.iter().map(|g| (g.runs, g.recovered)).collect::<Vec<_>>();
        assert_eq!(counts(&s.by_steps), [(2, 2), (1, 1), (2, 1), (1, 0)]);
        let stepped = s.stepped.as_ref().unwrap();
        assert_eq!((stepped.runs, stepped.recovered), (4, 2));
        assert_eq!(
            (stepped.wilson95_low, stepped.wilson95_high),
            wilson95(2, 4)
        );
        let two = s.two_or_more_steps.as_ref().unwrap();
        assert_eq!((two.runs, two.recovered), (3, 1));
        assert_eq!(
            counts(&s.by_heading),
            [
                (3, 3),
                (0, 0),
                (2, 1),
                (0, 0),
                (1, 0),
                (0, 0),
                (0, 0),
                (0, 0)
            ]
        );
        assert_eq!(
            counts(&s.stepped_by_heading),
            [
                (1, 1),
                (0, 0),
                (2, 1),
                (0, 0),
                (1, 0),
                (0, 0),
                (0, 0),
                (0, 0)
            ]
        );
        let md = markdown(&s, &records, &|k| format!("run {k}"));
        assert!(md.contains("| stepped | 4 | 2 | 50.0 % |"), "{md}");
        assert!(md.contains("| left | 2 | 1 | 50.0 % |"), "{md}");
        assert!(s.headline().contains("stepped: 2 of 4 (50.0 %"));
    }

    /// The rank statistic against counting the pairs by hand.
    #[test]
    fn auc_counts_the_pairs_where_the_failed_value_is_larger() {
        assert_eq!(auc(&[3.0, 4.0], &[1.0, 2.0]), 1.0);
        assert_eq!(auc(&[1.0, 2.0], &[3.0, 4.0]), 0.0);
        // (1, 3) against (2, 4): only 3 > 2 of the four pairs.
        assert_eq!(auc(&[1.0, 3.0], &[2.0, 4.0]), 0.25);
        // Ties count half: (2) against (2, 1): 0.5 + 1 of 2 pairs.
        assert_eq!(auc(&[2.0], &[2.0, 1.0]), 0.75);
        assert_eq!(auc(&[], &[1.0]), 0.5);
    }

    /// A spec of only the run count and the impulse gets the documented defaults: the same
    /// campaign as one that writes them out.
    #[test]
    fn a_spec_of_runs_and_impulses_gets_push_s_defaults() {
        let short = Spec::from_toml("runs = 4\n[push]\nimpulse_ns = [30.0, 50.0]\n").unwrap();
        let a = PushArgs::default();
        let long = Spec::from_toml(&format!(
            "runs = 4\nseed = 1\nafter_s = {}\n[push]\nimpulse_ns = [30.0, 50.0]\n\
             heading_deg = [-180.0, 180.0]\nduration_s = [{d}, {d}]\nstart_s = [{s}, {s}]\n",
            a.after_s,
            d = a.duration_s,
            s = a.start_s,
        ))
        .unwrap();
        assert_eq!(short, long);
        assert_eq!(short.model, ModelDist::default());
        assert_eq!(short.controller, ControllerSpec::default());
        // The impulse stays required, and the error names it.
        let err = Spec::from_toml("runs = 4\n[push]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("impulse_ns"), "{err}");
    }
}
