//! host-sim behind the HAL: the simulated robot as a `hal::clock::Clock`,
//! `hal::sensors::SensorSource`, `hal::sensors::LoadSource` and `hal::valves::ValveSink`, and the
//! scheduler that runs physics at 20 kHz, a 5 kHz joint-servo tick and a 400 Hz balance tick as
//! on the robot.
//!
//! Physics rate: 20 kHz ([`PHYSICS_HZ`]) is the reference every fidelity figure is checked at.
//! [`SimHal::set_physics_hz`] selects another of [`PHYSICS_RATES_HZ`], e.g. 10 kHz: the same
//! model at twice the step, with the actuators' seal friction and the contact dampers taken
//! implicitly ([`crate::plant::robot::Integrator::SemiImplicit`]; explicit, they ring at 5 kHz there),
//! validated against 20 kHz by `host-sim push --compare-reference` and `tests/physics_rate.rs`.
//!
//! Timing: every physics step samples the sensors; `SensorSource::read` delivers the newest frame
//! that is `delay_s` old (default one balance tick); `LoadSource::read_loads` the newest raw loads
//! without that delay (the load loop runs next to the joint; 1 count = 1 N); a valve command takes
//! effect `[hal] command_delay_s` later (at the first physics step at or after that time).

use crate::error::Error;
use crate::plant::config::PlantConfig;
use crate::plant::faults::{FaultState, Faults};
use crate::plant::robot::Robot;
use crate::plant::sensors::Sensors;
use hal::clock::{Clock, Instant};
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::{VALVE_FULL_SCALE, ValveCommand, ValveSink};
use hal::{ErrorKind, ErrorType};

/// The reference physics rate (Hz).
pub const PHYSICS_HZ: u64 = 20_000;
/// Physics rates the scheduler runs (Hz): multiples of 10 kHz, so that every 5 kHz servo and
/// 400 Hz balance tick falls on a physics step, and divisors of 1 MHz, so that a step is a whole
/// number of µs.
pub const PHYSICS_RATES_HZ: [u64; 6] = [10_000, 20_000, 40_000, 50_000, 100_000, 200_000];
/// `hz` if it is one of [`PHYSICS_RATES_HZ`], else an error naming them.
pub fn check_physics_hz(hz: u64) -> Result<u64, Error> {
    if PHYSICS_RATES_HZ.contains(&hz) {
        Ok(hz)
    } else {
        Err(Error::invalid(
            "physics rate",
            format!(
                "{hz} Hz is not one of {PHYSICS_RATES_HZ:?} (multiples of 10 kHz that divide 1 MHz)"
            ),
        ))
    }
}
/// Joint-servo rate (Hz): `hal`'s.
pub const SERVO_HZ: u64 = hal::SERVO_HZ as u64;
/// Balance-loop rate (Hz): `hal`'s.
pub const BALANCE_HZ: u64 = hal::BALANCE_HZ as u64;

/// An error of the simulated HAL.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimError(pub ErrorKind);

impl hal::Error for SimError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

/// The simulated robot behind the HAL.
#[derive(Debug, Clone)]
pub struct SimHal {
    /// The plant.
    pub robot: Robot,
    /// Its sensors.
    pub sensors: Sensors,
    /// Model joint index of each HAL joint.
    map: [usize; hal::N_JOINTS],
    /// Valve commands in force, model joint order, normalised.
    valve: Vec<f64>,
    /// Commands written but not yet at the valves: (due time in µs, counts per HAL joint,
    /// isolation bits).
    pending: std::collections::VecDeque<(u64, [i16; hal::N_JOINTS], u16)>,
    /// Command transport delay (µs).
    command_delay_us: u64,
    latest: Option<SensorFrame>,
    last_read_seq: Option<u32>,
    load_seq: u32,
    last_load_seq: Option<u32>,
    step: u64,
    /// Physics rate (Hz), one of [`PHYSICS_RATES_HZ`].
    physics_hz: u64,
    /// Valve commands rejected as out of range.
    rejected_commands: u64,
    /// Faults injected (none by default).
    pub faults: Faults,
    /// What the faults have done.
    pub fault_state: FaultState,
}

impl SimHal {
    /// The robot of `cfg` in its nominal pose.
    pub fn new(urdf: &str, cfg: &PlantConfig) -> Result<SimHal, Error> {
        let robot = Robot::new(urdf, cfg)?;
        let sensors = Sensors::new(&robot, cfg.sensors, cfg.feet.ft_sensor_origin)?;
        let map = robot.hal_joint_map()?;
        let n = robot.plant.model.n_joints();
        let command_delay_us = (cfg.hal.command_delay_s.max(0.0) * 1e6).round() as u64;
        Ok(SimHal {
            robot,
            sensors,
            map,
            valve: vec![0.0; n],
            // Room for a second of 5 kHz commands: no allocation in the loop.
            pending: std::collections::VecDeque::with_capacity(8192),
            command_delay_us,
            latest: None,
            last_read_seq: None,
            load_seq: 0,
            last_load_seq: None,
            step: 0,
            physics_hz: PHYSICS_HZ,
            rejected_commands: 0,
            faults: Faults::default(),
            fault_state: FaultState::default(),
        })
    }

    /// Valve commands rejected so far because a joint's count was beyond full scale.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_commands
    }

    /// Selects the physics rate (Hz) before the first step; an error names a rate that is not
    /// one of [`PHYSICS_RATES_HZ`] or a simulation already under way.
    pub fn set_physics_hz(&mut self, hz: u64) -> Result<(), Error> {
        check_physics_hz(hz)?;
        if self.step != 0 {
            return Err(Error::invalid(
                "physics rate",
                "it is chosen before the first step",
            ));
        }
        self.physics_hz = hz;
        self.robot
            .set_integrator(crate::plant::robot::Integrator::for_rate_hz(hz));
        Ok(())
    }

    /// The physics rate (Hz).
    pub fn physics_hz(&self) -> u64 {
        self.physics_hz
    }

    /// Model joint index of HAL joint `k`.
    pub fn model_joint(&self, k: usize) -> usize {
        self.map[k.min(hal::N_JOINTS - 1)]
    }

    /// Simulated time in µs.
    fn now_us(&self) -> u64 {
        self.step * (1_000_000 / self.physics_hz)
    }

    /// One physics step with the valve commands due by now; samples the sensors.
    pub fn physics_step(&mut self) -> Result<(), Error> {
        let dt = 1.0 / self.physics_hz as f64;
        let now = self.now_us();
        while let Some(&(due, counts, isolate)) = self.pending.front() {
            if due > now {
                break;
            }
            self.pending.pop_front();
            for (k, (c, b)) in counts.iter().zip(self.faults.valve_bias).enumerate() {
                let u = *c as f64 / VALVE_FULL_SCALE as f64;
                // Only a set bias is added (keeps a command's −0 a −0 without one).
                self.valve[self.map[k]] = if b != 0.0 { u + b } else { u };
                self.robot.actuators[self.map[k]].isolated = isolate >> k & 1 == 1;
            }
        }
        let t_now = self.robot.plant.time_s;
        if let Some(v) = self.faults.stuck_valve.filter(|v| t_now >= v.from_s) {
            self.valve[self.map[v.joint.min(hal::N_JOINTS - 1)]] = v.opening;
        }
        if !self.robot.step(dt, &self.valve) {
            return Err(Error::Singular {
                t_s: self.robot.plant.time_s,
            });
        }
        self.step += 1;
        self.load_seq = self.load_seq.wrapping_add(1);
        self.sensors.sample(&self.robot);
        if self.faults.touches_sensors() {
            let t = self.robot.plant.time_s;
            if let Some(f) = self.sensors.newest_mut() {
                self.faults.corrupt_frame(&mut self.fault_state, t, f);
            }
        }
        self.move_floor();
        if let Some(f) = self.sensors.deliver(self.robot.plant.time_s) {
            self.latest = Some(f);
        }
        Ok(())
    }

    /// The floor step of [`Faults::floor_step`]: under each foot, once armed, the first time the
    /// foot carries no load (and, for a higher floor, all its corners are above it).
    fn move_floor(&mut self) {
        let Some(step) = self.faults.floor_step else {
            return;
        };
        if self.robot.plant.time_s < step.from_s {
            return;
        }
        let lowest = self.robot.feet_lowest_z();
        for side in 0..2 {
            let range = self.robot.foot_points[side].clone();
            let c = &mut self.robot.plant.contacts;
            let unloaded = range.clone().all(|k| c.force[k].z == 0.0);
            let clear = step.height_m <= 0.0 || lowest[side] > step.height_m;
            if !self.fault_state.floor_moved[side] && unloaded && clear {
                for k in range {
                    c.ground_z[k] = step.height_m;
                }
                self.fault_state.floor_moved[side] = true;
            }
        }
    }

    /// Runs for `seconds` of simulated time: physics at its rate, `servo` at 5 kHz and `balance`
    /// at 400 Hz, each called with the HAL between physics steps (balance first when both fall
    /// due), as the robot's computers would see it.
    pub fn run(
        &mut self,
        seconds: f64,
        mut servo: impl FnMut(&mut SimHal),
        mut balance: impl FnMut(&mut SimHal),
    ) -> Result<(), Error> {
        self.try_run(
            seconds,
            |h| {
                servo(h);
                Ok(())
            },
            |h| {
                balance(h);
                Ok(())
            },
        )
    }

    /// [`SimHal::run`] with ticks that can fail (a controller across a link): stops at the first
    /// error and returns it.
    pub fn try_run(
        &mut self,
        seconds: f64,
        mut servo: impl FnMut(&mut SimHal) -> Result<(), Error>,
        mut balance: impl FnMut(&mut SimHal) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let hz = self.physics_hz;
        let steps = (seconds * hz as f64).round() as u64;
        for _ in 0..steps {
            if self.step.is_multiple_of(hz / BALANCE_HZ) {
                balance(self)?;
            }
            if self.step.is_multiple_of(hz / SERVO_HZ) {
                servo(self)?;
            }
            self.physics_step()?;
        }
        Ok(())
    }
}

impl ErrorType for SimHal {
    type Error = SimError;
}

impl Clock for SimHal {
    /// Simulated microseconds.
    const TICKS_PER_SECOND: u64 = 1_000_000;
    fn now(&mut self) -> Instant {
        Instant {
            ticks: self.now_us(),
        }
    }
}

impl SensorSource for SimHal {
    fn read(&mut self, frame: &mut SensorFrame) -> Result<(), SimError> {
        match self.latest {
            Some(f) if Some(f.seq) != self.last_read_seq => {
                *frame = f;
                frame.stamp = Instant {
                    ticks: self.now_us(),
                };
                self.last_read_seq = Some(f.seq);
                Ok(())
            }
            Some(_) => Err(SimError(ErrorKind::Stale)),
            None => Err(SimError(ErrorKind::Timeout)),
        }
    }
}

impl LoadSource for SimHal {
    fn read_loads(&mut self, frame: &mut LoadFrame) -> Result<(), SimError> {
        if Some(self.load_seq) == self.last_load_seq {
            return Err(SimError(ErrorKind::Stale));
        }
        let latest = self.sensors.newest().ok_or(SimError(ErrorKind::Timeout))?;
        frame.seq = self.load_seq;
        for (c, l) in frame.load_counts.iter_mut().zip(latest.joint_load_n.iter()) {
            *c = l.round() as i32;
        }
        self.last_load_seq = Some(self.load_seq);
        Ok(())
    }
}

impl ValveSink for SimHal {
    fn write(&mut self, cmd: &ValveCommand) -> Result<(), SimError> {
        if !cmd.in_range() {
            self.rejected_commands += 1;
            return Err(SimError(ErrorKind::OutOfRange));
        }
        let due = self.now_us() + self.command_delay_us;
        self.pending.push_back((due, cmd.valve_counts, cmd.isolate));
        Ok(())
    }
}
