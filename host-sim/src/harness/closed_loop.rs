//! The firmware's balance controller closed around the simulated robot through the HAL only:
//! `SimHal` runs physics at 20 kHz and calls `Controller::servo_tick` at 5 kHz and
//! `Controller::balance_tick` at 400 Hz. The firmware is used unchanged; the plant may differ
//! from the controller's model (mass scale, sensor noise and delays from `plant.toml`).

use crate::error::Error;
use crate::output::log::run_log_table;
pub use crate::output::log::{Log, PlannedCop, Sample};
use crate::plant::config::PlantConfig;
use crate::sim_hal::SimHal;
use firmware::controller::{Controller, Telemetry, Tuning};
use firmware::stepping::StepPhase;
use nalgebra::Vector3;

pub use crate::harness::scenario::PushSpec;

/// How a run ended; "recovered" by [`RecoveryCriterion::DEFAULT`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Lowest pelvis height over the run as a fraction of its start height.
    pub min_pelvis_fraction: f64,
    /// Pelvis height at the end as a fraction of the start height.
    pub end_pelvis_fraction: f64,
    /// True COM speed over the criterion's end window (max, m/s).
    pub end_com_speed: f64,
    /// Steps taken (touchdowns).
    pub steps: u32,
    /// Plans made.
    pub plans: u32,
    /// Horizontal COM travel from start to end (m).
    pub com_travel: f64,
    /// The robot stands at the end, by [`RecoveryCriterion::DEFAULT`] (only the feet have contact
    /// points, so nothing else touches).
    pub recovered: bool,
    /// Largest horizontal COM drift from its start (m).
    pub max_com_drift: f64,
}

/// What "recovered" means, for `push`, the sweeps and the campaigns alike (each summary writes
/// it): the pelvis stays above `min_pelvis_fraction` of its start height throughout the run, and
/// the true COM is slower than `max_end_com_speed_mps` over the run's last `end_window_s`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecoveryCriterion {
    /// Lowest pelvis height allowed, as a fraction of the start height.
    pub min_pelvis_fraction: f64,
    /// Largest COM speed allowed over the end window (m/s).
    pub max_end_com_speed_mps: f64,
    /// The end window (s).
    pub end_window_s: f64,
}

impl RecoveryCriterion {
    /// The criterion of every figure: the pelvis above 80 % of its start height, the COM slower
    /// than 5 cm/s over the last 0.5 s.
    pub const DEFAULT: Self = Self {
        min_pelvis_fraction: 0.8,
        max_end_com_speed_mps: 0.05,
        end_window_s: 0.5,
    };

    /// Whether a run with this lowest pelvis fraction and end COM speed recovered.
    pub fn holds(&self, min_pelvis_fraction: f64, end_com_speed_mps: f64) -> bool {
        min_pelvis_fraction > self.min_pelvis_fraction
            && end_com_speed_mps < self.max_end_com_speed_mps
    }

    /// The criterion in words, with its numbers.
    pub fn describe(&self) -> String {
        format!(
            "pelvis above {:.0} % of its start height throughout and COM slower than {:.0} cm/s over the last {} s",
            100.0 * self.min_pelvis_fraction,
            100.0 * self.max_end_com_speed_mps,
            self.end_window_s
        )
    }
}

impl Default for RecoveryCriterion {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Where the controller runs: its two ticks, given the plant's HAL.
pub trait Brain {
    /// The 5 kHz servo tick: reads loads from `hal`, writes a valve command to it.
    fn servo(&mut self, hal: &mut SimHal) -> Result<(), Error>;
    /// The 400 Hz balance tick: reads a sensor frame from `hal`; returns the telemetry.
    fn balance(&mut self, hal: &mut SimHal) -> Result<Telemetry, Error>;
    /// The planned COP of the plan in force, per horizon sample (x, y), where the brain can
    /// tell (the MCU over the PIL link does not send it).
    fn planned_cop(&self) -> Option<PlannedCop> {
        None
    }
}

/// The firmware controller in this process (planner in f64 or f32).
impl<P: firmware::mpc::PlannerFloat> Brain for Controller<P> {
    fn servo(&mut self, hal: &mut SimHal) -> Result<(), Error> {
        self.servo_tick(hal);
        Ok(())
    }
    fn balance(&mut self, hal: &mut SimHal) -> Result<Telemetry, Error> {
        self.balance_tick(hal);
        Ok(self.telemetry)
    }
    fn planned_cop(&self) -> Option<PlannedCop> {
        Controller::planned_cop(self)
    }
}

/// The link from the 400 Hz balance computer to the 5 kHz joint servos, as on the paper's robot
/// (the feed-forward v_ff is computed off-board and sent at 400 Hz; the load feedback runs next
/// to the joints). Only the controller in this process ([`ClosedLoop::run`]) goes through it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OffboardLink {
    /// A balance tick's servo settings (v_ff, enable) reach the servos this much later (s).
    pub command_delay_s: f64,
    /// Balance ticks due within `[from, from + duration)` (s) do not run: the tick due at `from`
    /// misses its deadline by `duration` and runs with the next one after it.
    pub stall: Option<(f64, f64)>,
}

/// The controller in this process behind an [`OffboardLink`].
struct Offboard<'a> {
    ctrl: &'a mut Controller,
    delay_us: u64,
    stall_us: Option<(u64, u64)>,
    /// Servo settings sent and not yet in force: (due µs, settings).
    queue: &'a mut std::collections::VecDeque<(u64, firmware::servo::JointServo)>,
}

fn now_us(hal: &mut SimHal) -> u64 {
    hal::clock::Clock::now(hal).ticks
}

impl Brain for Offboard<'_> {
    fn servo(&mut self, hal: &mut SimHal) -> Result<(), Error> {
        let now = now_us(hal);
        while let Some(&(due, s)) = self.queue.front() {
            if due > now {
                break;
            }
            self.ctrl.servo = s;
            self.queue.pop_front();
        }
        self.ctrl.servo_tick(hal);
        Ok(())
    }
    fn balance(&mut self, hal: &mut SimHal) -> Result<Telemetry, Error> {
        let now = now_us(hal);
        if self.stall_us.is_some_and(|(a, b)| now >= a && now < b) {
            return Ok(self.ctrl.telemetry);
        }
        let in_force = self.ctrl.servo;
        self.ctrl.balance_tick(hal);
        self.queue.push_back((now + self.delay_us, self.ctrl.servo));
        self.ctrl.servo = in_force;
        Ok(self.ctrl.telemetry)
    }
    fn planned_cop(&self) -> Option<PlannedCop> {
        self.ctrl.planned_cop()
    }
}

/// The closed loop.
#[derive(Debug)]
pub struct ClosedLoop {
    /// The simulated robot behind the HAL.
    pub hal: SimHal,
    /// The firmware controller.
    pub ctrl: Box<Controller>,
    /// 400 Hz log.
    pub log: Vec<Sample>,
    touchdowns: u32,
    last_phase: StepPhase,
    /// Body origins (world) at 50 Hz for the animation.
    pub skeleton: Vec<(f64, Vec<[f64; 3]>)>,
    /// The balance-to-servo link of [`ClosedLoop::run`] (ideal by default).
    pub link: OffboardLink,
    /// The simulated robot's URDF (its masses scaled), for the logs' robot description.
    pub urdf: String,
    servo_queue: std::collections::VecDeque<(u64, firmware::servo::JointServo)>,
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl ClosedLoop {
    /// The robot of `cfg` (masses scaled by `plant_mass_scale` relative to the URDF the
    /// controller was generated from) with the firmware controller of `tuning`.
    pub fn new(
        urdf: &str,
        cfg: &PlantConfig,
        tuning: Tuning,
        plant_mass_scale: f64,
        pushes: &[PushSpec],
    ) -> Result<ClosedLoop, Error> {
        let urdf = if (plant_mass_scale - 1.0).abs() > 0.0 {
            scale_urdf_masses(urdf, plant_mass_scale)?
        } else {
            urdf.to_string()
        };
        let mut hal = SimHal::new(&urdf, cfg)?;
        for p in pushes {
            hal.robot.add_push(p)?;
        }
        Ok(ClosedLoop {
            urdf,
            hal,
            ctrl: Box::new(Controller::new(tuning)),
            log: Vec::new(),
            touchdowns: 0,
            last_phase: StepPhase::Stand,
            skeleton: Vec::new(),
            link: OffboardLink::default(),
            servo_queue: std::collections::VecDeque::with_capacity(64),
        })
    }

    /// Runs `seconds` more with the controller in this process, logging at 400 Hz.
    pub fn run(&mut self, seconds: f64) -> Result<(), Error> {
        let ctrl: &mut Controller = &mut self.ctrl;
        let mut offboard;
        let brain: &mut dyn Brain = if self.link == OffboardLink::default() {
            ctrl
        } else {
            let us = |s: f64| (s.max(0.0) * 1e6).round() as u64;
            offboard = Offboard {
                ctrl,
                delay_us: us(self.link.command_delay_s),
                stall_us: self.link.stall.map(|(a, d)| (us(a), us(a) + us(d))),
                queue: &mut self.servo_queue,
            };
            &mut offboard
        };
        drive(
            &mut self.hal,
            brain,
            &mut self.log,
            &mut self.touchdowns,
            &mut self.last_phase,
            &mut self.skeleton,
            seconds,
        )
    }

    /// Runs `seconds` more with the controller behind `brain` (e.g. on an MCU across a link)
    /// instead of [`ClosedLoop::ctrl`], logging at 400 Hz: the same plant, HAL and log as
    /// [`ClosedLoop::run`].
    pub fn run_with(&mut self, brain: &mut dyn Brain, seconds: f64) -> Result<(), Error> {
        drive(
            &mut self.hal,
            brain,
            &mut self.log,
            &mut self.touchdowns,
            &mut self.last_phase,
            &mut self.skeleton,
            seconds,
        )
    }

    /// The outcome so far ([`RecoveryCriterion::DEFAULT`]).
    pub fn outcome(&self) -> Outcome {
        let first = self.log.first();
        let z0 = first.map_or(1.0, |s| s.pelvis[2]).max(1e-3);
        let c0 = first.map_or([0.0; 3], |s| s.com);
        let min_p = self
            .log
            .iter()
            .map(|s| s.pelvis[2] / z0)
            .fold(f64::INFINITY, f64::min);
        let end = self.log.last();
        let t_end = end.map_or(0.0, |s| s.t);
        let end_speed = self
            .log
            .iter()
            .filter(|s| s.t >= t_end - RecoveryCriterion::DEFAULT.end_window_s)
            .map(|s| (s.com_vel[0].powi(2) + s.com_vel[1].powi(2) + s.com_vel[2].powi(2)).sqrt())
            .fold(0.0, f64::max);
        let drift = self
            .log
            .iter()
            .map(|s| ((s.com[0] - c0[0]).powi(2) + (s.com[1] - c0[1]).powi(2)).sqrt())
            .fold(0.0, f64::max);
        let end_p = end.map_or(0.0, |s| s.pelvis[2] / z0);
        let travel = end.map_or(0.0, |s| {
            ((s.com[0] - c0[0]).powi(2) + (s.com[1] - c0[1]).powi(2)).sqrt()
        });
        Outcome {
            min_pelvis_fraction: min_p,
            end_pelvis_fraction: end_p,
            end_com_speed: end_speed,
            steps: self.touchdowns,
            plans: end.map_or(0, |s| s.telemetry.plans),
            com_travel: travel,
            recovered: RecoveryCriterion::DEFAULT.holds(min_p, end_speed),
            max_com_drift: drift,
        }
    }
}

/// One joint of the swing leg over the swings of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SwingJoint {
    /// HAL joint name.
    pub name: &'static str,
    /// Largest |q̇| while a foot swings (rad/s).
    pub peak_speed: f64,
    /// The actuator's no-load joint speed at full opening (rad/s): k_v·√((p_s − p_r)/2) / A_cap /
    /// r(0), the flow of the fully open valve with equal pressure drops across both lands, through
    /// the cap-side area and the moment arm at the joint's zero angle.
    pub no_load_speed: f64,
    /// Largest |spool| while a foot swings (fraction of full opening).
    pub peak_opening: f64,
}

impl ClosedLoop {
    /// The stepping legs' joints over every SWING of the run (empty without a step): how close
    /// the swing comes to what the hydraulics can do.
    pub fn swing_report(&self) -> Vec<SwingJoint> {
        let mut out = Vec::new();
        for side in [hal::Side::Left, hal::Side::Right] {
            let swings: Vec<&Sample> = self
                .log
                .iter()
                .filter(|s| {
                    s.telemetry.phase == StepPhase::Swing && firmware_swing(s) == Some(side)
                })
                .collect();
            if swings.is_empty() {
                continue;
            }
            for k in 0..hal::N_JOINTS {
                if firmware::controller::leg_of(k) != Some(side) {
                    continue;
                }
                let j = self.hal.model_joint(k);
                let Some(p) = self.hal.robot.params.get(j) else {
                    continue;
                };
                let flow = p.flow_gain() * (0.5 * (p.supply_pa - p.return_pa)).sqrt();
                let arm = p.moment_arm(0.0).abs().max(1e-6);
                out.push(SwingJoint {
                    name: hal::JOINT_NAMES[k],
                    peak_speed: swings
                        .iter()
                        .map(|s| s.joint_speed[k].abs())
                        .fold(0.0, f64::max),
                    no_load_speed: flow / p.area_cap_m2 / arm,
                    peak_opening: swings
                        .iter()
                        .map(|s| s.valve_opening[k].abs())
                        .fold(0.0, f64::max),
                });
            }
        }
        out
    }
}

/// The swinging foot of a sample: the one lifted off the ground (the higher foot), as the
/// telemetry does not carry the side.
fn firmware_swing(s: &Sample) -> Option<hal::Side> {
    if s.feet[0][2] > s.feet[1][2] {
        Some(hal::Side::Left)
    } else {
        Some(hal::Side::Right)
    }
}

impl ClosedLoop {
    /// The run as a [`crate::harness::run::Log`] (CSV columns with units, footprints, skeleton) for the
    /// plots, the CSV and the animation. The controller's estimates and references live in its
    /// own frame (origin between the feet at start-up); they are shifted by that origin's world
    /// position so they overlay the plant's columns.
    pub fn to_log(&self) -> Log {
        let r = &self.hal.robot;
        let i = r.applied_impulse_ns;
        let (header, rows) = run_log_table(&self.log);
        Log {
            header,
            rows,
            impulse_ns: [i.x, i.y, i.z],
            footprints: r
                .plant
                .contacts
                .position
                .iter()
                .map(|p| [p.x, p.y])
                .collect(),
            skeleton: self.skeleton.clone(),
            parents: r
                .plant
                .model
                .bodies
                .iter()
                .map(|b| b.parent.unwrap_or(usize::MAX))
                .collect(),
        }
    }
}

/// The closed loop's inner loop: both ticks drive the one brain (never at the same time).
fn drive(
    hal: &mut SimHal,
    brain: &mut dyn Brain,
    log: &mut Vec<Sample>,
    touchdowns: &mut u32,
    last_phase: &mut StepPhase,
    skeleton: &mut Vec<(f64, Vec<[f64; 3]>)>,
    seconds: f64,
) -> Result<(), Error> {
    let brain = std::cell::RefCell::new(brain);
    hal.try_run(
        seconds,
        |hal| brain.borrow_mut().servo(hal),
        |hal| {
            let tm = brain.borrow_mut().balance(hal)?;
            let ph = tm.phase;
            if *last_phase == StepPhase::Swing && ph == StepPhase::Touch {
                *touchdowns += 1;
            }
            *last_phase = ph;
            let plan = brain.borrow().planned_cop();
            log.push(sample(hal, &tm, plan));
            if log.len() % 8 == 1 {
                skeleton.push((hal.robot.plant.time_s, hal.robot.body_origins()));
            }
            Ok(())
        },
    )
}

fn sample(hal: &mut SimHal, tm: &Telemetry, planned_cop: Option<PlannedCop>) -> Sample {
    let t = hal.robot.plant.time_s;
    let com = hal.robot.com();
    let m = hal.robot.plant.model.total_mass();
    let p = algorithms_momentum(hal) / m;
    let feet = hal.robot.feet();
    let (cop, fz) = hal.robot.ground_cop();
    let push = hal.robot.active_push_force();
    let mut joint_pos = [0.0; hal::N_JOINTS];
    let mut joint_speed = [0.0; hal::N_JOINTS];
    let mut valve_opening = [0.0; hal::N_JOINTS];
    for k in 0..hal::N_JOINTS {
        let j = hal.model_joint(k);
        joint_pos[k] = hal.robot.plant.state.q.get(j).copied().unwrap_or(f64::NAN);
        joint_speed[k] = hal
            .robot
            .plant
            .state
            .v
            .get(6 + j)
            .copied()
            .unwrap_or(f64::NAN);
        valve_opening[k] = hal.robot.actuators.get(j).map_or(f64::NAN, |a| a.spool);
    }
    Sample {
        t,
        joint_pos,
        joint_speed,
        valve_opening,
        com: arr(&com),
        com_vel: arr(&p),
        cop,
        pelvis: arr(&hal.robot.plant.state.base_pos),
        pelvis_rot: {
            let q = hal.robot.plant.state.base_rot.quaternion();
            [q.w, q.i, q.j, q.k]
        },
        feet: [arr(&feet[0]), arr(&feet[1])],
        feet_yaw: hal.robot.feet_yaw(),
        foot_fxy: hal.robot.foot_forces().map(|f| [f.x, f.y]),
        feet_lowest_z: hal.robot.feet_lowest_z(),
        pelvis_tilt: {
            let (roll, pitch, _) = hal.robot.plant.state.base_rot.euler_angles();
            [pitch, roll]
        },
        foot_fz: fz,
        push_force: arr(&push),
        telemetry: *tm,
        planned_cop,
    }
}

fn algorithms_momentum(hal: &mut SimHal) -> Vector3<f64> {
    let r = &mut hal.robot.plant;
    let h = crate::plant::dynamics::algorithms::momentum(&r.model, &r.state, &mut r.ws);
    Vector3::new(h[3], h[4], h[5])
}

/// The URDF text with every `<mass value="…">` multiplied by `s` (and every inertia entry): a
/// plant heavier or lighter than the controller's model.
pub fn scale_urdf_masses(urdf: &str, s: f64) -> Result<String, Error> {
    let mut robot = urdf_rs::read_from_string(urdf).map_err(Error::parse("URDF"))?;
    for l in &mut robot.links {
        let i = &mut l.inertial;
        i.mass.value *= s;
        i.inertia.ixx *= s;
        i.inertia.ixy *= s;
        i.inertia.ixz *= s;
        i.inertia.iyy *= s;
        i.inertia.iyz *= s;
        i.inertia.izz *= s;
    }
    urdf_rs::write_to_string(&robot).map_err(Error::parse("URDF (writing)"))
}
