//! State estimation (paper Sec. IV-A, IV-B): joint velocities from 2nd-order Butterworth-filtered
//! differences, the floating base from the fixed-foot assumption with IMU orientation and yaw
//! correction, the centre of pressure from the foot force/torque sensors (eqs. 24-25), and the COM
//! Kalman filter on the LIPM with external force (eqs. 22-27).

use crate::generated as g;
use crate::settings::{InvalidSetting, non_negative, positive};
use crate::wbc::math3::*;
use crate::wbc::model::{Kinematics, Model, N_JOINTS, NV, Pose};
use hal::Side;
use nalgebra::{Matrix4, Vector4};

/// A 2nd-order Butterworth low-pass (bilinear transform, prewarped), direct form II transposed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Butterworth2 {
    b: [f32; 3],
    a: [f32; 2],
    z: [f32; 2],
}

impl Butterworth2 {
    /// Cut-off `fc` (Hz) at sample rate `fs` (Hz); `fc` is clamped below 0.45 fs.
    pub fn new(fc: f32, fs: f32) -> Self {
        let fc = crate::num::clamp_f32(fc, 1e-3 * fs, 0.45 * fs);
        let k = libm::tanf(core::f32::consts::PI * fc / fs);
        let q = core::f32::consts::FRAC_1_SQRT_2;
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Butterworth2 {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
            z: [0.0; 2],
        }
    }

    /// Sets the state so a constant input `x` gives output `x` from now on.
    pub fn reset(&mut self, x: f32) {
        // Steady state of DF-II transposed with unit DC gain.
        self.z[1] = x * (self.b[2] - self.a[1]);
        self.z[0] = x * (self.b[1] - self.a[0]) + self.z[1];
    }

    /// Filters one sample.
    pub fn step(&mut self, x: f32) -> f32 {
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[1] * y;
        if !y.is_finite() {
            *self = Butterworth2 {
                z: [0.0; 2],
                ..*self
            };
            return 0.0;
        }
        y
    }
}

/// The COP of one foot's wrench (force and torque about the sole origin, foot frame), in the
/// foot frame, with its normal force; `None` below `min_fz` (N) of load.
pub fn foot_cop(force: [f32; 3], torque: [f32; 3], min_fz: f32) -> Option<([f32; 2], f32)> {
    let fz = force[2];
    if !(fz.is_finite() && fz > min_fz && torque.iter().all(|t| t.is_finite())) {
        return None;
    }
    Some(([-torque[1] / fz, torque[0] / fz], fz))
}

/// Eqs. 24-25: the combined COP of both feet in the world, weighted by their normal forces, from
/// each foot's COP in its own frame and the sole poses; `None` when neither foot is loaded.
pub fn combined_cop(feet: &[Option<([f32; 2], f32)>; 2], soles: &[Pose; 2]) -> Option<[f32; 2]> {
    let mut sum = [0.0f32; 2];
    let mut fz = 0.0f32;
    for (f, s) in feet.iter().zip(soles) {
        if let Some((c, z)) = f {
            let w = s.pos + s.rot * V3::new(c[0], c[1], 0.0);
            sum[0] += w[0] * z;
            sum[1] += w[1] * z;
            fz += z;
        }
    }
    if fz > 0.0 {
        Some([sum[0] / fz, sum[1] / fz])
    } else {
        None
    }
}

/// Kalman filter noise settings (per axis, both axes alike).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanNoise {
    /// Process noise variances per tick of (c, ċ, c_p, f).
    pub q: [f32; 4],
    /// Measurement noise variances of (c from kinematics, c_p from the feet, c̈ from the IMU, ċ
    /// from the kinematics).
    pub r: [f32; 4],
}

impl Default for KalmanNoise {
    fn default() -> Self {
        // `controller.toml` `[balance.kalman]`, with the reasons.
        KalmanNoise {
            q: g::KALMAN_PROCESS.map(|v| v as f32),
            r: g::KALMAN_MEASUREMENT.map(|v| v as f32),
        }
    }
}

impl KalmanNoise {
    /// Checks the variances: process noise ≥ 0, measurement noise > 0 (each scalar update
    /// divides by it plus the predicted variance).
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        non_negative(&self.q, InvalidSetting::KalmanNoise)?;
        positive(&self.r, InvalidSetting::KalmanNoise)
    }
}

/// The COM Kalman filter of one horizontal axis: state (c, ċ, c_p, f) (eq. 26, Euler at the
/// balance rate), measurements (c, c_p, c̈) (eqs. 22-23), processed one scalar at a time (R is
/// diagonal), so there is no matrix inverse. nalgebra's fixed-size types: no allocation, and the
/// 4 × 4 products run in the same order as written-out sums.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisKalman {
    /// State estimate (c, ċ, c_p, f).
    pub x: Vector4<f32>,
    /// Covariance.
    pub p: Matrix4<f32>,
}

impl AxisKalman {
    /// At rest at `c` (the COP under the COM, no force), with the start-up covariance.
    fn at_rest(c: f32) -> Self {
        AxisKalman {
            x: Vector4::new(c, 0.0, c, 0.0),
            p: Matrix4::from_diagonal(&Vector4::new(1e-4, 1e-2, 1e-3, 1e4)),
        }
    }

    /// The scalar measurement y = h·x with variance r; skipped when y is missing or not finite,
    /// or the innovation variance is not positive.
    fn correct(&mut self, h: &Vector4<f32>, y: Option<f32>, r: f32) {
        let Some(y) = y.filter(|v| v.is_finite()) else {
            return;
        };
        let ph = self.p * h;
        let s = dot_in_order(h, &ph) + r;
        if !(s.is_finite() && s > 0.0) {
            return;
        }
        let innov = y - dot_in_order(h, &self.x);
        self.x += ph.map(|v| v / s * innov);
        self.p -= (ph * ph.transpose()).map(|v| v / s);
    }
}

/// a·b summed in index order. nalgebra's `dot` of 4-vectors adds the products in pairs,
/// (a₀b₀ + a₂b₂) + (a₁b₁ + a₃b₃): the same value to a rounding, but the filter (and with it
/// every closed-loop run and the processor-in-the-loop comparison) keeps its results bit for
/// bit with the order the products of `Matrix4 * Vector4` use.
fn dot_in_order(a: &Vector4<f32>, b: &Vector4<f32>) -> f32 {
    a.iter().zip(b.iter()).map(|(x, y)| x * y).sum()
}

/// Both axes of the COM filter (the paper's 8-state filter is block-diagonal per axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComKalman {
    /// x and y axes.
    pub axis: [AxisKalman; 2],
    /// ω² (1/s²).
    pub omega_sq: f32,
    /// Mass (kg).
    pub mass: f32,
    /// Tick (s).
    pub dt: f32,
    /// Noise.
    pub noise: KalmanNoise,
}

/// One tick's measurements of one axis; `None` for a missing one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisMeasurement {
    /// COM position from kinematics (m).
    pub com_m: Option<f32>,
    /// COP from the foot sensors (m).
    pub cop_m: Option<f32>,
    /// COM acceleration from the IMU (m/s²).
    pub accel_mps2: Option<f32>,
    /// COM velocity from the kinematics (m/s).
    pub com_vel_mps: Option<f32>,
}

impl ComKalman {
    /// A filter at rest at `com` (x, y) with the COP under it and no force; covariance from the
    /// noise settings.
    pub fn new(omega_sq: f32, mass: f32, dt: f32, noise: KalmanNoise, com: [f32; 2]) -> Self {
        ComKalman {
            axis: com.map(AxisKalman::at_rest),
            omega_sq,
            mass,
            dt,
            noise,
        }
    }

    /// Restarts at rest at `com`.
    pub fn reset(&mut self, com: [f32; 2]) {
        self.axis = com.map(AxisKalman::at_rest);
    }

    /// Predict with the COP increment `u` (x, y) then correct with `meas`.
    pub fn step(&mut self, u: [f32; 2], meas: &[AxisMeasurement; 2]) {
        let (w2, m, dt, n) = (self.omega_sq, self.mass, self.dt, self.noise);
        // Eq. 10 with T = dt.
        #[rustfmt::skip]
        let am = Matrix4::new(
            1.0, dt, 0.0, 0.0,
            w2 * dt, 1.0, -w2 * dt, dt / m,
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
        );
        let q = Matrix4::from_diagonal(&Vector4::from(n.q));
        // The measurement rows h and their variances, in the order they are applied.
        let rows = [
            (Vector4::new(1.0, 0.0, 0.0, 0.0), n.r[0]),
            (Vector4::new(0.0, 1.0, 0.0, 0.0), n.r[3]),
            (Vector4::new(0.0, 0.0, 1.0, 0.0), n.r[1]),
            (Vector4::new(w2, 0.0, -w2, 1.0 / m), n.r[2]),
        ];
        for (a, (u, z)) in self.axis.iter_mut().zip(u.iter().zip(meas)) {
            // Predict.
            a.x = am * a.x;
            a.x[2] += if u.is_finite() { *u } else { 0.0 };
            a.p = am * a.p * am.transpose() + q;
            // Correct, one scalar measurement at a time.
            let ys = [z.com_m, z.com_vel_mps, z.cop_m, z.accel_mps2];
            for ((h, r), y) in rows.iter().zip(ys) {
                a.correct(h, y, *r);
            }
            // Keep P symmetric with a non-negative diagonal.
            a.p = (a.p + a.p.transpose()).map(|v| 0.5 * v);
            for i in 0..4 {
                a.p[(i, i)] = a.p[(i, i)].max(0.0);
            }
            if !(a.x.iter().all(|v| v.is_finite()) && a.p.iter().all(|v| v.is_finite())) {
                let c = z.com_m.unwrap_or(0.0);
                a.x = Vector4::new(c, 0.0, c, 0.0);
                a.p = Matrix4::identity();
            }
        }
    }
}

/// One IMU reading (the IMU sits at the pelvis origin, axes along the pelvis').
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuInput {
    /// Orientation, world ← pelvis.
    pub rot: Rot3,
    /// Angular rate, pelvis frame (rad/s).
    pub gyro: V3,
    /// Specific force (acceleration minus gravity), pelvis frame (m/s²).
    pub specific_force: V3,
}

/// Floating-base estimate (Sec. IV-B).
#[derive(Debug, Clone, Copy)]
pub struct BaseState {
    /// Joint angles (rad).
    pub q: [f32; N_JOINTS],
    /// Generalised velocity ν (pelvis linear and angular in the world, then q̇).
    pub nu: [f32; NV],
    /// Forward kinematics at the estimate.
    pub kin: Kinematics,
    /// Pelvis acceleration in the world from the IMU (m/s²).
    pub accel_w: V3,
    /// Sole poses (left, right).
    pub soles: [Pose; 2],
}

/// The floating-base estimator: Butterworth-differenced joint velocities, IMU orientation, and
/// the pelvis placed from the fixed foot.
#[derive(Debug, Clone)]
pub struct BaseEstimator {
    q_prev: [f32; N_JOINTS],
    dq_filter: [Butterworth2; N_JOINTS],
    started: bool,
    /// The known (flat) pose of each foot while it is on the ground.
    pub foot_world: [Pose; 2],
    /// The pelvis's world yaw (rad): the gyro's yaw rate integrated, pulled toward the yaw the
    /// fixed foot's record gives while that foot is not alone on the ground.
    yaw: f32,
    /// Fraction of the gap to the fixed foot's yaw removed per frame (0..=1).
    yaw_gain: f32,
    dt: f32,
}

/// `a` wrapped into (−π, π] (rad).
fn wrap_pi(a: f32) -> f32 {
    let tau = core::f32::consts::TAU;
    let w = a - tau * libm::floorf((a + core::f32::consts::PI) / tau);
    if w.is_finite() { w } else { 0.0 }
}

/// The pose flattened to its yaw (a foot assumed flat on the ground at height `z`).
pub fn flatten(p: &Pose, z: f32) -> Pose {
    Pose {
        pos: V3::new(p.pos[0], p.pos[1], z),
        rot: rot_z(yaw_of(&p.rot)),
    }
}

impl BaseEstimator {
    /// Velocities filtered at `cutoff_hz` for samples every `dt` s; the yaw pulled toward the
    /// fixed foot's with time constant `yaw_tau_s` (0: taken from it, the gyro unused).
    pub fn new(cutoff_hz: f32, dt: f32, yaw_tau_s: f32) -> Self {
        let gain = if yaw_tau_s > 0.0 { dt / yaw_tau_s } else { 1.0 };
        BaseEstimator {
            q_prev: [0.0; N_JOINTS],
            dq_filter: [Butterworth2::new(cutoff_hz, 1.0 / dt); N_JOINTS],
            started: false,
            foot_world: [Pose::default(); 2],
            yaw: 0.0,
            yaw_gain: if gain.is_finite() {
                gain.clamp(0.0, 1.0)
            } else {
                1.0
            },
            dt,
        }
    }

    /// Whether the first frame has been seen.
    pub fn started(&self) -> bool {
        self.started
    }

    /// One frame: joint angles, the IMU reading, which foot is fixed, and whether it is alone
    /// on the ground (the other foot carries nothing). On the first call the world frame is
    /// placed with the feet's midpoint at the origin, the soles at z = 0 and both feet fixed
    /// where they are.
    ///
    /// The yaw (steps 1-3 of the paper take the IMU's roll and pitch and the fixed foot's yaw):
    /// a fixed foot alone on the ground can spin on it under a fast swing (measured: 0.33 rad
    /// in the 0.35 s of a closing step's swing), and a pelvis yaw that assumes it did not puts
    /// every later foot record off by that angle times the step (15-18 cm). So the pelvis yaw
    /// integrates the gyro's world yaw rate; while the fixed foot is alone its record turns with
    /// it (it spins where it stands), and otherwise the yaw is pulled toward the yaw the fixed
    /// foot's record gives, which bounds the gyro bias's drift.
    pub fn update(
        &mut self,
        model: &Model,
        q: &[f32; N_JOINTS],
        imu: &ImuInput,
        fixed: Side,
        alone: bool,
        gravity: f32,
    ) -> BaseState {
        let (gyro, specific_force) = (imu.gyro, imu.specific_force);
        let mut dq = [0.0f32; N_JOINTS];
        if !self.started {
            self.q_prev = *q;
            for f in self.dq_filter.iter_mut() {
                f.reset(0.0);
            }
        }
        for j in 0..N_JOINTS {
            let d = (q[j] - self.q_prev[j]) / self.dt;
            dq[j] = self.dq_filter[j].step(if d.is_finite() { d } else { 0.0 });
        }
        self.q_prev = *q;
        // Steps 1-3: orientation from the IMU, yaw corrected so the fixed foot has its known yaw.
        // The tree is computed once with the pelvis at the origin and then moved rigidly.
        let k0 = model.kinematics(
            &Pose {
                pos: ZERO,
                rot: imu.rot,
            },
            q,
        );
        let sole0 = Side::BOTH.map(|s| model.sole(&k0, s));
        let imu_yaw = yaw_of(&imu.rot);
        if !self.started {
            let mid = 0.5 * (sole0[0].pos + sole0[1].pos);
            let z = 0.5 * (sole0[0].pos[2] + sole0[1].pos[2]);
            for s in 0..2 {
                let p = sole0[s].pos - V3::new(mid[0], mid[1], z);
                self.foot_world[s] = flatten(&Pose { pos: p, ..sole0[s] }, 0.0);
            }
            self.yaw = imu_yaw;
            self.started = true;
        } else {
            let rate = (imu.rot * gyro)[2];
            self.yaw += if rate.is_finite() {
                rate * self.dt
            } else {
                0.0
            };
        }
        let f = fixed.index();
        // The fixed sole's yaw relative to the IMU's heading, and the pelvis yaw its record gives.
        let sole_rel = yaw_of(&sole0[f].rot) - imu_yaw;
        let from_foot = yaw_of(&self.foot_world[f].rot) - sole_rel;
        if alone && self.yaw_gain < 1.0 {
            self.foot_world[f].rot = rot_z(self.yaw + sole_rel);
        } else {
            self.yaw += self.yaw_gain * wrap_pi(from_foot - self.yaw);
        }
        if !self.yaw.is_finite() {
            self.yaw = from_foot;
        }
        let fix = rot_z(self.yaw - imu_yaw);
        // Step 5: the pelvis from the fixed foot: p = p_foot − (foot relative to the pelvis).
        let pos = self.foot_world[f].pos - fix * sole0[f].pos;
        let kin = k0.transformed(&Pose { pos, rot: fix });
        let rot = kin.pelvis.rot;
        let omega = rot * gyro;
        // Pelvis velocity so that the fixed sole does not move: v_sole = v + ω×r + J_q q̇ = 0.
        let sole_p = model.sole(&kin, fixed).pos;
        let jac = model.point_jacobian(&kin, Some(model.sole_body(fixed)), sole_p);
        let mut nu = [0.0f32; NV];
        nu[3..6].copy_from_slice(omega.as_slice());
        nu[6..].copy_from_slice(&dq);
        let mut v = [0.0f32; 3];
        for a in 0..3 {
            let mut s = 0.0;
            for c in 3..NV {
                s += jac[(a, c)] * nu[c];
            }
            v[a] = -s;
        }
        nu[0..3].copy_from_slice(&v);
        // Step 4: IMU acceleration into the world frame (specific force + gravity).
        let accel_w = rot * specific_force + V3::new(0.0, 0.0, -gravity);
        BaseState {
            q: *q,
            nu,
            soles: Side::BOTH.map(|s| model.sole(&kin, s)),
            kin,
            accel_w,
        }
    }

    /// Records foot `side` as fixed at its current estimated pose (flattened onto the ground):
    /// called at touchdown.
    pub fn set_foot(&mut self, side: Side, pose: &Pose) {
        self.foot_world[side.index()] = flatten(pose, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_has_unit_dc_gain_and_minus_3db_at_cutoff() {
        let mut f = Butterworth2::new(20.0, 400.0);
        let mut y = 0.0;
        for _ in 0..400 {
            y = f.step(1.0);
        }
        assert!((y - 1.0).abs() < 1e-4, "dc {y}");
        // Amplitude of a 20 Hz sine after settling.
        let mut f = Butterworth2::new(20.0, 400.0);
        let mut peak = 0.0f32;
        for i in 0..4000 {
            let t = i as f32 / 400.0;
            let y = f.step(libm::sinf(2.0 * core::f32::consts::PI * 20.0 * t));
            if i > 2000 {
                peak = peak.max(y.abs());
            }
        }
        assert!(
            (peak - core::f32::consts::FRAC_1_SQRT_2).abs() < 0.01,
            "gain {peak}"
        );
    }

    #[test]
    fn butterworth_reset_holds_a_constant() {
        let mut f = Butterworth2::new(30.0, 400.0);
        f.reset(2.5);
        for _ in 0..10 {
            assert!((f.step(2.5) - 2.5).abs() < 1e-5);
        }
    }

    #[test]
    fn cop_of_two_feet_is_the_load_weighted_mean() {
        // Left foot at y = +0.1 carries 300 N with its COP 2 cm forward; right at y = −0.1 carries
        // 600 N centred. COP_y = (0.1·300 − 0.1·600)/900, COP_x = 0.02·300/900.
        let soles = [
            Pose {
                pos: V3::new(0.0, 0.1, 0.0),
                rot: IDENTITY,
            },
            Pose {
                pos: V3::new(0.0, -0.1, 0.0),
                rot: IDENTITY,
            },
        ];
        // Torque about the sole origin of a 300 N load at x = +0.02: τ_y = −x·F.
        let left = foot_cop([0.0, 0.0, 300.0], [0.0, -0.02 * 300.0, 0.0], 10.0);
        let right = foot_cop([0.0, 0.0, 600.0], [0.0, 0.0, 0.0], 10.0);
        let c = combined_cop(&[left, right], &soles).unwrap();
        assert!((c[0] - 0.02 * 300.0 / 900.0).abs() < 1e-6);
        assert!((c[1] - (0.1 * 300.0 - 0.1 * 600.0) / 900.0).abs() < 1e-6);
        assert!(foot_cop([0.0, 0.0, 5.0], [0.0; 3], 10.0).is_none());
        assert!(combined_cop(&[None, None], &soles).is_none());
    }
}

#[cfg(test)]
mod yaw_tests {
    use super::*;

    /// The IMU of a pelvis at yaw `yaw` turning at `rate` (rad/s) about the vertical, plus a gyro
    /// bias `bias` on its z axis.
    fn imu(yaw: f32, rate: f32, bias: f32) -> ImuInput {
        ImuInput {
            rot: rot_z(yaw),
            gyro: V3::new(0.0, 0.0, rate + bias),
            specific_force: V3::new(0.0, 0.0, 9.81),
        }
    }

    #[test]
    fn a_lone_fixed_foot_that_spins_turns_with_the_gyro_and_both_feet_bound_the_drift() {
        let model = Model::new();
        let q = [0.0f32; N_JOINTS];
        let dt = 0.0025;
        let mut b = BaseEstimator::new(30.0, dt, 0.2);
        b.update(&model, &q, &imu(0.0, 0.0, 0.0), Side::Left, false, 9.81);
        let left0 = b.foot_world[0].pos;
        // Standing on the left foot alone, the robot (and that foot under it) turns by 0.3 rad
        // in 0.3 s: the record turns with the gyro, the pelvis with it, the foot stays put.
        let (rate, n) = (1.0, 120);
        let mut est = None;
        for k in 1..=n {
            let yaw = rate * k as f32 * dt;
            est = Some(b.update(&model, &q, &imu(yaw, rate, 0.0), Side::Left, true, 9.81));
        }
        let turned = rate * n as f32 * dt;
        let est = est.unwrap();
        assert!((yaw_of(&b.foot_world[0].rot) - turned).abs() < 2e-3);
        assert!((yaw_of(&est.kin.pelvis.rot) - turned).abs() < 2e-3);
        assert!((b.foot_world[0].pos - left0).norm() < 1e-6);
        // The right sole, where the kinematics put it from the turned pelvis: 0.2 m to the right
        // of the left foot across the turned heading.
        let across = est.soles[1].pos - est.soles[0].pos;
        let heading = libm::atan2f(across[0], -across[1]);
        assert!((heading - turned).abs() < 2e-3, "{heading} vs {turned}");
        // Taking the yaw from the record alone (τ = 0, the gyro unused) the record stays and the
        // estimate does not turn: what the gyro is for.
        let mut frozen = BaseEstimator::new(30.0, dt, 0.0);
        frozen.update(&model, &q, &imu(0.0, 0.0, 0.0), Side::Left, false, 9.81);
        for k in 1..=n {
            let yaw = rate * k as f32 * dt;
            frozen.update(&model, &q, &imu(yaw, rate, 0.0), Side::Left, true, 9.81);
        }
        assert!(yaw_of(&frozen.foot_world[0].rot).abs() < 1e-6);
        // Both feet down and still, a gyro bias of 0.05 rad/s drifts the yaw by bias × τ at
        // most (0.01 rad), not by bias × t (0.1 rad over 2 s).
        let mut est = est;
        for _ in 0..800 {
            est = b.update(&model, &q, &imu(turned, 0.0, 0.05), Side::Left, false, 9.81);
        }
        let drift = yaw_of(&est.kin.pelvis.rot) - turned;
        assert!(drift > 0.0 && drift < 0.05 * 0.2 + 1e-3, "{drift}");
    }
}

#[cfg(test)]
mod kalman_tests {
    use super::*;

    /// A deterministic normal sampler (Box-Muller over an LCG): the firmware has no rand.
    struct Noise(u64);
    impl Noise {
        fn uniform(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let (u, v) = (self.uniform(), self.uniform());
            libm::sqrt(-2.0 * libm::log(u)) * libm::cos(2.0 * core::f64::consts::PI * v)
        }
    }

    const W2: f64 = 9.80665 / 0.95;
    const M: f64 = 95.0;
    const DT: f64 = 0.0025;

    /// Simulates the LIPM (fine steps) with the COP regulating the COM to 0 and a constant push
    /// `f` from `t_push`; feeds the filter noisy c, c_p and c̈; returns RMS errors of the raw
    /// measurements and of the filter for c and ċ (ċ's raw measurement: differenced c), and the
    /// force estimate's error at the times in `probe`.
    fn run(f: f64, t_push: f64, seconds: f64, probe: &[f64]) -> ([f64; 4], [f64; 4]) {
        let mut kf = ComKalman::new(
            W2 as f32,
            M as f32,
            DT as f32,
            KalmanNoise::default(),
            [0.0; 2],
        );
        let mut n = Noise(7);
        let (sc, scp, sa) = (3e-3, 1e-2, 0.5);
        let (mut c, mut v, mut cp) = (0.0f64, 0.0f64, 0.0f64);
        let mut prev_meas = 0.0f64;
        let (mut e_raw_c, mut e_kf_c, mut e_raw_v, mut e_kf_v) = (0.0, 0.0, 0.0, 0.0);
        let mut force_err = [f64::NAN; 4];
        let steps = (seconds / DT) as usize;
        let mut count = 0.0;
        for k in 0..steps {
            let t = k as f64 * DT;
            let push = if t >= t_push { f } else { 0.0 };
            // Controller: COP at the capture point plus a pull to 0 (what the robot would do).
            let xi = c + v / W2.sqrt() + push / (M * W2);
            let cp_cmd = (xi + 0.5 * xi).clamp(-0.1, 0.1);
            let du = (cp_cmd - cp).clamp(-0.01, 0.01);
            for _ in 0..25 {
                let a = W2 * (c - cp) + push / M;
                v += a * DT / 25.0;
                c += v * DT / 25.0;
            }
            cp += du;
            let a = W2 * (c - cp) + push / M;
            let zc = c + sc * n.normal();
            let zcp = cp + scp * n.normal();
            let za = a + sa * n.normal();
            let meas = AxisMeasurement {
                com_m: Some(zc as f32),
                cop_m: Some(zcp as f32),
                accel_mps2: Some(za as f32),
                com_vel_mps: None,
            };
            kf.step([du as f32, 0.0], &[meas, AxisMeasurement::default()]);
            let x = kf.axis[0].x;
            if t > 0.5 {
                e_raw_c += (zc - c).powi(2);
                e_kf_c += (x[0] as f64 - c).powi(2);
                e_raw_v += ((zc - prev_meas) / DT - v).powi(2);
                e_kf_v += (x[1] as f64 - v).powi(2);
                count += 1.0;
            }
            prev_meas = zc;
            for (p, e) in probe.iter().zip(force_err.iter_mut()) {
                if (t - p).abs() < 0.5 * DT {
                    *e = x[3] as f64 - push;
                }
            }
        }
        let rms = |s: f64| (s / count).sqrt();
        (
            [rms(e_raw_c), rms(e_kf_c), rms(e_raw_v), rms(e_kf_v)],
            force_err,
        )
    }

    #[test]
    fn filtered_com_and_velocity_beat_the_raw_measurements() {
        let ([raw_c, kf_c, raw_v, kf_v], _) = run(0.0, 10.0, 5.0, &[]);
        assert!(kf_c < 0.5 * raw_c, "COM: filter {kf_c} vs raw {raw_c}");
        assert!(
            kf_v < 0.1 * raw_v,
            "velocity: filter {kf_v} vs differenced {raw_v}"
        );
    }

    #[test]
    fn force_estimate_converges_to_a_constant_push() {
        // A constant 40 N push from 1 s: within 1 s the estimate is within 10 % of it, and
        // stays there.
        let (_, err) = run(40.0, 1.0, 4.0, &[1.05, 2.0, 3.0, 3.9]);
        assert!(err[0].abs() > 20.0, "not instant: {err:?}");
        for e in &err[1..] {
            assert!(e.abs() < 4.0, "force error {err:?}");
        }
    }
}
