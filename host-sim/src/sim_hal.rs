//! host-sim behind the HAL: the simulated robot as a `hal::clock::Clock`,
//! `hal::sensors::SensorSource`, `hal::sensors::LoadSource` and `hal::valves::ValveSink`, and the
//! scheduler that runs physics at 20 kHz, a 5 kHz joint-servo tick and a 400 Hz balance tick as
//! on the robot.
//!
//! Timing: every physics step samples the sensors; `SensorSource::read` delivers the newest frame
//! that is `delay_s` old (default one balance tick); `LoadSource::read_loads` the newest raw loads
//! without that delay (the load loop runs next to the joint; 1 count = 1 N); a valve command takes
//! effect `[hal] command_delay_s` later (at the first physics step at or after that time).

use crate::config::PlantConfig;
use crate::robot::Robot;
use crate::sensors::Sensors;
use hal::clock::{Clock, Instant};
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::{VALVE_FULL_SCALE, ValveCommand, ValveSink};
use hal::{ErrorKind, ErrorType};

/// Physics rate (Hz).
pub const PHYSICS_HZ: u64 = 20_000;
/// Joint-servo rate (Hz).
pub const SERVO_HZ: u64 = 5_000;
/// Balance-loop rate (Hz).
pub const BALANCE_HZ: u64 = 400;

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
    /// Commands written but not yet at the valves: (due time in µs, counts per HAL joint).
    pending: std::collections::VecDeque<(u64, [i16; hal::N_JOINTS])>,
    /// Command transport delay (µs).
    command_delay_us: u64,
    latest: Option<SensorFrame>,
    last_read_seq: Option<u32>,
    load_seq: u32,
    last_load_seq: Option<u32>,
    step: u64,
}

impl SimHal {
    /// The robot of `cfg` in its nominal pose.
    pub fn new(urdf: &str, cfg: &PlantConfig) -> Result<SimHal, String> {
        let robot = Robot::new(urdf, cfg).map_err(|e| e.to_string())?;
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
        })
    }

    /// Model joint index of HAL joint `k`.
    pub fn model_joint(&self, k: usize) -> usize {
        self.map[k.min(hal::N_JOINTS - 1)]
    }

    /// Simulated time in µs.
    fn now_us(&self) -> u64 {
        self.step * (1_000_000 / PHYSICS_HZ)
    }

    /// One physics step with the valve commands due by now; samples the sensors.
    pub fn physics_step(&mut self) -> Result<(), String> {
        let dt = 1.0 / PHYSICS_HZ as f64;
        let now = self.now_us();
        while let Some(&(due, counts)) = self.pending.front() {
            if due > now {
                break;
            }
            self.pending.pop_front();
            for (k, c) in counts.iter().enumerate() {
                self.valve[self.map[k]] = *c as f64 / VALVE_FULL_SCALE as f64;
            }
        }
        if !self.robot.step(dt, &self.valve) {
            return Err(format!(
                "the simulation became singular at t = {:.4} s",
                self.robot.plant.time_s
            ));
        }
        self.step += 1;
        self.load_seq = self.load_seq.wrapping_add(1);
        self.sensors.sample(&self.robot);
        if let Some(f) = self.sensors.deliver(self.robot.plant.time_s) {
            self.latest = Some(f);
        }
        Ok(())
    }

    /// Runs for `seconds` of simulated time: physics at 20 kHz, `servo` at 5 kHz and `balance`
    /// at 400 Hz, each called with the HAL between physics steps (balance first when both fall
    /// due), as the robot's computers would see it.
    pub fn run(
        &mut self,
        seconds: f64,
        mut servo: impl FnMut(&mut SimHal),
        mut balance: impl FnMut(&mut SimHal),
    ) -> Result<(), String> {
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
        mut servo: impl FnMut(&mut SimHal) -> Result<(), String>,
        mut balance: impl FnMut(&mut SimHal) -> Result<(), String>,
    ) -> Result<(), String> {
        let steps = (seconds * PHYSICS_HZ as f64).round() as u64;
        for _ in 0..steps {
            if self.step.is_multiple_of(PHYSICS_HZ / BALANCE_HZ) {
                balance(self)?;
            }
            if self.step.is_multiple_of(PHYSICS_HZ / SERVO_HZ) {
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
            ticks: self.step * (1_000_000 / PHYSICS_HZ),
        }
    }
}

impl SensorSource for SimHal {
    fn read(&mut self, frame: &mut SensorFrame) -> Result<(), SimError> {
        match self.latest {
            Some(f) if Some(f.seq) != self.last_read_seq => {
                *frame = f;
                frame.stamp = Instant {
                    ticks: self.step * (1_000_000 / PHYSICS_HZ),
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
            return Err(SimError(ErrorKind::OutOfRange));
        }
        self.pending
            .push_back((self.now_us() + self.command_delay_us, cmd.valve_counts));
        Ok(())
    }
}
