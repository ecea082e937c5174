//! The robot's sensors as the controller sees them: joint potentiometers (quantised, noisy,
//! biased; no velocity), piston load cells, the hip IMU (orientation, rate, specific force, with
//! biases) and the two 6-axis foot force/torque sensors; a configurable delay; all randomness from
//! one seed, so a run is bit-reproducible. Frames are `hal::SensorFrame`s in `hal::JOINT_NAMES`
//! order.

use crate::plant::normals::Normals;
use crate::plant::robot::Robot;
use hal::sensors::{SensorFrame, Wrench};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

pub use crate::plant::config::SensorParams;

fn quantise(v: f64, step: f64) -> f64 {
    if step > 0.0 {
        round(v / step) * step
    } else {
        v
    }
}

/// `x.round()` (half away from zero) to the bit, inline: on a baseline x86-64 build (no SSE4.1
/// `roundsd`) `f64::round` is a library call, and the sensors' 30 per physics step were 2 % of
/// a closed-loop run.
fn round(x: f64) -> f64 {
    // From 2⁵² on every f64 is an integer; NaN and ±∞ pass through too.
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x;
    }
    // Truncation (exact below 2⁵²), and x − t, its fraction, is exact too.
    let t = x as i64 as f64;
    let r = if (x - t).abs() >= 0.5 {
        t + x.signum()
    } else {
        t
    };
    // A zero result keeps x's sign, as `round` gives it.
    r.copysign(x)
}

/// The sensor suite of one robot.
#[derive(Debug, Clone)]
pub struct Sensors {
    /// Parameters.
    pub params: SensorParams,
    /// The noise draws (after the biases, from the same generator).
    noise: Normals,
    /// Model joint index of each HAL joint.
    map: [usize; hal::N_JOINTS],
    pot_bias: [f64; hal::N_JOINTS],
    load_bias: [f64; hal::N_JOINTS],
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
    /// Frames sampled but not yet delivered, with their sample times (with jitter: the times
    /// they would be sampled at to arrive when they do).
    queue: VecDeque<(f64, SensorFrame)>,
    /// Frame jitter: each frame's delay lengthened by up to this (s), from its own generator;
    /// frames keep their order (an in-order link).
    jitter: Option<(f64, ChaCha8Rng)>,
    /// The last frame's queue time under jitter.
    last_queued_s: f64,
    seq: u32,
    ft_origin: Vector3<f64>,
}

impl Sensors {
    /// Sensors for `robot`; fails if a HAL joint is missing from the model.
    pub fn new(
        robot: &Robot,
        params: SensorParams,
        ft_origin: [f64; 3],
    ) -> Result<Sensors, crate::error::Error> {
        let map = robot.hal_joint_map()?;
        let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
        let mut uniform = |b: f64| {
            if b > 0.0 {
                rng.random_range(-b..b)
            } else {
                0.0
            }
        };
        let pot_bias = [(); hal::N_JOINTS].map(|_| uniform(params.pot_bias_rad));
        let load_bias = [(); hal::N_JOINTS].map(|_| uniform(params.load_bias_n));
        let gyro_bias = Vector3::new(
            uniform(params.gyro_bias_rps),
            uniform(params.gyro_bias_rps),
            uniform(params.gyro_bias_rps),
        );
        let accel_bias = Vector3::new(
            uniform(params.accel_bias_mps2),
            uniform(params.accel_bias_mps2),
            uniform(params.accel_bias_mps2),
        );
        Ok(Sensors {
            params,
            noise: Normals::new(rng),
            map,
            pot_bias,
            load_bias,
            gyro_bias,
            accel_bias,
            queue: VecDeque::new(),
            jitter: None,
            last_queued_s: f64::NEG_INFINITY,
            seq: 0,
            ft_origin: Vector3::from(ft_origin),
        })
    }

    /// Samples the robot now (after a step: its kinematics and last acceleration are current) and
    /// queues the frame for delivery `delay_s` later.
    pub fn sample(&mut self, robot: &Robot) {
        let p = self.params;
        let s = &robot.plant.state;
        let mut f = SensorFrame {
            seq: self.seq,
            ..SensorFrame::default()
        };
        self.seq = self.seq.wrapping_add(1);
        for (k, &j) in self.map.iter().enumerate() {
            let q = s.q[j] + self.pot_bias[k] + p.pot_noise_rad * self.noise.draw();
            f.joint_position_rad[k] = quantise(q, p.pot_resolution_rad) as f32;
            let load =
                robot.actuators[j].force_n + self.load_bias[k] + p.load_noise_n * self.noise.draw();
            f.joint_load_n[k] = quantise(load, p.load_resolution_n) as f32;
        }
        // IMU on the base: orientation, body rate, specific force (a − g) in the base frame.
        let noise = self.noise.draw3() * p.imu_orientation_noise_rad;
        let q = s.base_rot * UnitQuaternion::from_scaled_axis(noise);
        f.imu.orientation_wxyz = [q.w as f32, q.i as f32, q.j as f32, q.k as f32];
        let w = Vector3::new(s.v[0], s.v[1], s.v[2]);
        let v = Vector3::new(s.v[3], s.v[4], s.v[5]);
        let acc = robot.plant.base_acceleration();
        let a_origin = Vector3::new(acc[3], acc[4], acc[5]) + w.cross(&v);
        let g_body = s.base_rot.inverse() * robot.plant.model.gravity;
        let rate = w + self.gyro_bias + self.noise.draw3() * p.gyro_noise_rps;
        let spec = a_origin - g_body + self.accel_bias + self.noise.draw3() * p.accel_noise_mps2;
        f.imu.angular_rate_rps = [rate.x as f32, rate.y as f32, rate.z as f32];
        f.imu.accel_mps2 = [spec.x as f32, spec.y as f32, spec.z as f32];
        // Foot F/T: the corner forces on each foot, about the sensor origin, in the foot frame.
        for (side, range) in robot.foot_points.iter().enumerate() {
            let mut force = Vector3::zeros();
            let mut torque = Vector3::zeros();
            for k in range.clone() {
                let cp = &robot.plant.contacts.points[k];
                let e = robot.plant.ws.x_world[cp.body].e;
                let fb = e * robot.plant.contacts.force[k];
                force += fb;
                torque += (cp.point - self.ft_origin).cross(&fb);
            }
            let fnz = self.noise.draw3() * p.ft_force_noise_n;
            let tnz = self.noise.draw3() * p.ft_torque_noise_nm;
            let (fo, to) = (force + fnz, torque + tnz);
            f.feet[side] = Wrench {
                force_n: [fo.x as f32, fo.y as f32, fo.z as f32],
                torque_nm: [to.x as f32, to.y as f32, to.z as f32],
            };
        }
        let t = match &mut self.jitter {
            None => robot.plant.time_s,
            Some((max_s, rng)) => {
                let late = robot.plant.time_s + *max_s * rng.random::<f64>();
                self.last_queued_s = late.max(self.last_queued_s);
                self.last_queued_s
            }
        };
        self.queue.push_back((t, f));
    }

    /// Draws the noise ahead on a thread of its own from now on ([`Normals::draw_ahead`]): the
    /// same frames, with the draws off the caller's thread.
    pub fn draw_noise_ahead(&mut self) {
        self.noise.draw_ahead();
    }

    /// Delays every frame from now on by a further uniform 0..`max_s` (s), drawn from a generator
    /// seeded `seed` (the noise draws are unchanged); frames still arrive in order.
    pub fn set_jitter(&mut self, max_s: f64, seed: u64) {
        self.jitter = (max_s > 0.0).then(|| (max_s, ChaCha8Rng::seed_from_u64(seed)));
    }

    /// The newest frame sampled, to change (a fault injected at the sensor).
    pub fn newest_mut(&mut self) -> Option<&mut SensorFrame> {
        self.queue.back_mut().map(|(_, f)| f)
    }

    /// The newest frame sampled, before any delay (what a sensor read locally, next to the joint,
    /// would give: the 5 kHz load loop's view).
    pub fn newest(&self) -> Option<&SensorFrame> {
        self.queue.back().map(|(_, f)| f)
    }

    /// The newest frame sampled at least `delay_s` before `now_s`, if any; older ones are dropped.
    pub fn deliver(&mut self, now_s: f64) -> Option<SensorFrame> {
        let mut out = None;
        while let Some((t, _)) = self.queue.front() {
            if *t <= now_s - self.params.delay_s + 1e-9 {
                out = self.queue.pop_front().map(|(_, f)| f);
            } else {
                break;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::round;

    #[test]
    fn round_is_f64_round_to_the_bit() {
        let two52 = 4_503_599_627_370_496.0;
        let mut xs = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            1e-300,
            -1e-300,
            two52 - 0.5,
            -(two52 - 0.5),
            two52,
            two52 + 1.0,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN_POSITIVE,
        ];
        // Values across the ranges the sensors quantise (±1e5 steps) and beyond.
        let mut x = 0.123_456_789_f64;
        for _ in 0..200_000 {
            x = (x * 7.919 + 0.317).fract();
            xs.push((x - 0.5) * 2e5);
            xs.push((x - 0.5) * 8.0);
            xs.push((x - 0.5) * 1e16);
        }
        for x in xs {
            assert_eq!(round(x).to_bits(), x.round().to_bits(), "round({x:e})");
        }
        assert!(round(f64::NAN).is_nan());
    }
}
