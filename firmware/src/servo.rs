//! The hydraulic torque loop (paper eqs. 34-37).
//!
//! * [`JointServo`] — the 5 kHz local load feedback, per joint, in fixed point only:
//!   `v = v_ff − K_u·u` (eqs. 34-35), with `u` the load-cell count, `K_u` in Q16.16 valve counts
//!   per load count, saturating i32 arithmetic and a saturated i16 valve command. No floats.
//! * [`TorqueLoop`] — the 400 Hz part: desired torque → desired load through the actuator's
//!   moment arm Φ(τ) = τ/r(q), the slow bias integrator on τ − Φ⁻¹(u) (eq. 37), and the
//!   feed-forward valve command v_ff = K_u·u_des + K_v·Ψ(q̇) with Ψ(q̇) = r(q)·q̇ the piston
//!   velocity (eq. 36).
//! * [`ValveWatch`] — the 400 Hz check that each valve's spool follows its commands: the flow the
//!   servo's commands asked for against the piston's travel (not in the paper: a stuck
//!   valve).
//!
//! The linkage: the cylinder spans a triangle with arms a (parent) and b (child) at angle
//! θ₀ + q, with θ₀ = π/2 − (middle of the joint range), so r(q) = ab·sin(θ₀+q)/L(q). The
//! constants come from the robot description through codegen ([`crate::generated_robot`]).

use crate::generated as g;
use crate::generated_robot as gr;
use crate::settings::{InvalidSetting, non_negative, positive};
use crate::wbc::model::N_JOINTS;
use hal::valves::VALVE_FULL_SCALE;

/// The servo's rate (Hz): `hal`'s.
pub const SERVO_HZ: u32 = hal::SERVO_HZ;

/// Q16.16 one.
pub const Q16: i32 = 1 << 16;

/// The 5 kHz load loop of all joints, fixed point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointServo {
    /// K_u per joint, Q16.16 valve counts per load count.
    pub ku_q16: [i32; N_JOINTS],
    /// Feed-forward valve command v_ff per joint (counts), set by the balance loop.
    pub v_ff: [i32; N_JOINTS],
    /// When false the servo centres every valve (the hydraulics then hold the joints).
    pub enabled: bool,
}

impl JointServo {
    /// All joints with gain `ku_q16`, no feed-forward, disabled.
    pub const fn new(ku_q16: i32) -> Self {
        JointServo {
            ku_q16: [ku_q16; N_JOINTS],
            v_ff: [0; N_JOINTS],
            enabled: false,
        }
    }

    /// One servo tick: valve counts from the load counts. Bounded: one multiply, shift, add and
    /// two clamps per joint.
    pub fn tick(&self, loads: &[i32; N_JOINTS], out: &mut [i16; N_JOINTS]) {
        for j in 0..N_JOINTS {
            out[j] = if self.enabled {
                Self::joint(self.ku_q16[j], self.v_ff[j], loads[j])
            } else {
                0
            };
        }
    }

    /// v = sat(v_ff − (K_u·u) >> 16) for one joint.
    #[inline]
    pub fn joint(ku_q16: i32, v_ff: i32, load: i32) -> i16 {
        let fb = ((ku_q16 as i64 * load as i64) >> 16).clamp(i32::MIN as i64, i32::MAX as i64);
        let v = v_ff.saturating_sub(fb as i32);
        v.clamp(-VALVE_FULL_SCALE as i32, VALVE_FULL_SCALE as i32) as i16
    }
}

/// Moment arm r(q) (m) of joint `j`'s actuator.
pub fn moment_arm(j: usize, q: f32) -> f32 {
    let j = j.min(N_JOINTS - 1);
    let (a, b) = (gr::ACT_MOUNT_PARENT_M as f32, gr::ACT_MOUNT_CHILD_M as f32);
    let mid = 0.5 * (gr::JOINT_LIMITS_RAD[j][0] + gr::JOINT_LIMITS_RAD[j][1]) as f32;
    let theta = core::f32::consts::FRAC_PI_2 - mid + q;
    let (sin, cos) = crate::num::sin_cos_f32(theta);
    let l = libm::sqrtf(a * a + b * b - 2.0 * a * b * cos);
    let r = a * b * sin / l.max(1e-6);
    // Keep a usable arm near the singular ends of the linkage.
    if r.abs() < 1e-3 { 1e-3 } else { r }
}

/// Settings of the 400 Hz torque loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueSettings {
    /// K_u: valve (normalised) per N of load error.
    pub ku: f32,
    /// K_v: valve (normalised) per m/s of piston velocity (the velocity compensation of eq. 36).
    pub kv: f32,
    /// K_τ: bias-integrator gain (1/s).
    pub k_tau: f32,
    /// Integrator clamp (N·m).
    pub integrator_limit_nm: f32,
    /// Load-cell scale (N per count).
    pub n_per_count: f32,
}

impl Default for TorqueSettings {
    /// `controller.toml` `[balance.torque]`.
    fn default() -> Self {
        TorqueSettings {
            ku: g::TORQUE_KU as f32,
            kv: g::TORQUE_KV_FRACTION as f32 * TorqueSettings::nominal_kv(),
            k_tau: g::TORQUE_K_TAU as f32,
            integrator_limit_nm: g::TORQUE_INTEGRATOR_LIMIT_NM as f32,
            n_per_count: g::LOAD_CELL_N_PER_COUNT as f32,
        }
    }
}

impl TorqueSettings {
    /// Checks the settings: gains and clamp finite and ≥ 0, the load-cell scale > 0.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let gains = [self.ku, self.kv, self.k_tau, self.integrator_limit_nm];
        non_negative(&gains, InvalidSetting::TorqueGain)?;
        positive(&[self.n_per_count], InvalidSetting::LoadCellScale)
    }

    /// K_u in Q16.16 valve counts per load count.
    pub fn ku_q16(&self) -> i32 {
        let v = self.ku * VALVE_FULL_SCALE as f32 * self.n_per_count * Q16 as f32;
        if v.is_finite() {
            v.clamp(0.0, i32::MAX as f32) as i32
        } else {
            0
        }
    }

    /// The velocity-compensation gain that makes the valve flow match a piston velocity at half
    /// the supply-to-return drop: K_v = A_cap/(K_flow·√Δp).
    pub fn nominal_kv() -> f32 {
        let kflow = gr::ACT_VALVE_RATED_FLOW_M3PS / libm::sqrt(gr::ACT_VALVE_RATED_DROP_PA);
        let dp = 0.5 * (gr::ACT_SUPPLY_PA - gr::ACT_RETURN_PA);
        (gr::ACT_AREA_CAP_M2 / (kflow * libm::sqrt(dp))) as f32
    }
}

/// The 400 Hz torque-to-valve part, per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLoop {
    /// Settings.
    pub settings: TorqueSettings,
    /// Bias integrator state per joint (N·m).
    pub integral: [f32; N_JOINTS],
}

impl TorqueLoop {
    /// A loop with zeroed integrators.
    pub fn new(settings: TorqueSettings) -> Self {
        TorqueLoop {
            settings,
            integral: [0.0; N_JOINTS],
        }
    }

    /// Eqs. 36-37: feed-forward valve counts per joint from desired torques, joint angles and
    /// velocities and measured loads (N), over a tick of `dt`. Non-finite inputs give 0 for that
    /// joint and leave its integrator alone.
    pub fn update(
        &mut self,
        tau_des: &[f32; N_JOINTS],
        q: &[f32; N_JOINTS],
        qd: &[f32; N_JOINTS],
        load_n: &[f32; N_JOINTS],
        dt: f32,
    ) -> [i32; N_JOINTS] {
        let s = self.settings;
        let mut out = [0i32; N_JOINTS];
        for j in 0..N_JOINTS {
            let (t, qj, qdj, u) = (tau_des[j], q[j], qd[j], load_n[j]);
            if !(t.is_finite() && qj.is_finite() && qdj.is_finite() && u.is_finite()) {
                continue;
            }
            let r = moment_arm(j, qj);
            let lim = s.integrator_limit_nm;
            self.integral[j] =
                crate::num::clamp_f32(self.integral[j] + s.k_tau * (t - r * u) * dt, -lim, lim);
            let u_des = (t + self.integral[j]) / r;
            let v = s.ku * u_des + s.kv * r * qdj;
            let counts = v * VALVE_FULL_SCALE as f32;
            out[j] = if counts.is_finite() {
                counts.clamp(-(VALVE_FULL_SCALE as f32), VALVE_FULL_SCALE as f32) as i32
            } else {
                0
            };
        }
        out
    }
}

/// Settings of [`ValveWatch`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveWatchSettings {
    /// Time constant of the filter on the flow mismatch (s).
    pub filter_s: f32,
    /// Filtered mismatch, as a fraction of full opening, beyond which a valve is suspect.
    pub threshold: f32,
    /// Balance ticks in a row a valve must stay suspect to be found stuck.
    pub ticks: u16,
}

/// Watches each joint's servo valve against its joint's motion: the flow the valve should pass
/// for the opening the servo commanded, against the flow the piston took, r(q)·Δq. A spool that
/// follows its commands keeps the two together (the oil's compression, leakage, a spool lag and
/// a null bias account for a few per cent of full opening); a spool stuck at an offset does
/// not, once the controller commands anything else. Runs at the balance rate on the servo's
/// summed commands; no state but one filter per joint.
///
/// The valve's flow for a normalised opening c under the actuator's load F is taken as the
/// nominal flow at half the supply-to-return drop (the velocity compensation's
/// K_v, [`TorqueSettings::nominal_kv`]) scaled by √(1 − sign(c)·F/F_s), F_s = (p_s − p_r)·A_cap:
/// the drop across the metering lands shrinks as the load opposes the motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveWatch {
    /// Settings.
    pub settings: ValveWatchSettings,
    /// Filtered mismatch per joint (fraction of full opening; positive: the piston moved more
    /// toward extension than commanded).
    pub mismatch: [f32; N_JOINTS],
    /// Balance ticks in a row each joint has been suspect.
    suspect: [u16; N_JOINTS],
    /// The joint angles of the last update (`None` before the first).
    q_prev: Option<[f32; N_JOINTS]>,
    /// Piston travel the commands summed for the previous update asked for (m; `None` if that
    /// window is not to be compared).
    asked_prev: Option<[f32; N_JOINTS]>,
}

impl ValveWatch {
    /// A watch that has seen nothing yet.
    pub const fn new(settings: ValveWatchSettings) -> Self {
        ValveWatch {
            settings,
            mismatch: [0.0; N_JOINTS],
            suspect: [0; N_JOINTS],
            q_prev: None,
            asked_prev: None,
        }
    }

    /// One balance tick: `counts_sum` the servo's valve counts summed over the `servo_ticks` 5 kHz
    /// ticks since the last update, `q` the frame's joint angles and `load_n` its loads, `dt` the
    /// balance period. The commands summed for the update before are compared with the motion
    /// from that update's frame to this one's (a frame is a balance tick old when it arrives).
    /// A window of no servo tick or of more than two balance periods' (balance ticks missed)
    /// is not compared, nor the one after it. Returns the first joint that has been suspect for
    /// [`ValveWatchSettings::ticks`] ticks in a row. A non-finite input resets its joint's filter.
    /// `unknown_load`: a joint whose load reading is not to be trusted (a stuck load cell), so
    /// its valve's flow cannot be predicted: not watched.
    pub fn update(
        &mut self,
        counts_sum: &[i32; N_JOINTS],
        servo_ticks: u32,
        q: &[f32; N_JOINTS],
        load_n: &[f32; N_JOINTS],
        unknown_load: Option<usize>,
        dt: f32,
    ) -> Option<usize> {
        let st = self.settings;
        let kv = TorqueSettings::nominal_kv();
        let stall = ((gr::ACT_SUPPLY_PA - gr::ACT_RETURN_PA) * gr::ACT_AREA_CAP_M2) as f32;
        let servo_dt = 1.0 / SERVO_HZ as f32;
        let window = (1..=2 * balance_servo_ticks(dt)).contains(&servo_ticks);
        let alpha = dt / (st.filter_s.max(dt) + dt);
        let mut asked = [0.0f32; N_JOINTS];
        let mut found = None;
        for j in 0..N_JOINTS {
            // Mean opening over the window, and the piston travel it asks for under this load.
            let c = counts_sum[j] as f32 / (VALVE_FULL_SCALE as f32 * servo_ticks.max(1) as f32);
            let drop = (1.0 - c.signum() * load_n[j] / stall).max(0.0);
            asked[j] = c / kv * libm::sqrtf(drop) * servo_dt * servo_ticks as f32;
            let (Some(p), Some(a), true) = (self.q_prev, self.asked_prev, window) else {
                continue;
            };
            if unknown_load == Some(j) {
                self.mismatch[j] = 0.0;
                self.suspect[j] = 0;
                continue;
            }
            let moved = moment_arm(j, q[j]) * (q[j] - p[j]);
            let m = kv * (moved - a[j]) / dt;
            if m.is_finite() {
                self.mismatch[j] += alpha * (m - self.mismatch[j]);
            } else {
                self.mismatch[j] = 0.0;
            }
            self.suspect[j] = if self.mismatch[j].abs() > st.threshold {
                self.suspect[j].saturating_add(1)
            } else {
                0
            };
            if self.suspect[j] >= st.ticks && found.is_none() {
                found = Some(j);
            }
        }
        self.q_prev = Some(*q);
        self.asked_prev = window.then_some(asked);
        found
    }
}

/// Servo ticks in a balance period of `dt` seconds, rounded up.
fn balance_servo_ticks(dt: f32) -> u32 {
    let n = libm::ceilf(dt * SERVO_HZ as f32);
    if n.is_finite() && n >= 1.0 {
        (n as u32).min(1 << 16)
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn servo_is_proportional_and_saturates() {
        // K_u = 6.5 counts/N (exact in Q16.16).
        let ku = 6 * Q16 + Q16 / 2;
        assert_eq!(JointServo::joint(ku, 1000, 100), 1000 - 650);
        assert_eq!(JointServo::joint(ku, 0, -100), 650);
        assert_eq!(JointServo::joint(ku, 30000, -10_000), VALVE_FULL_SCALE);
        assert_eq!(JointServo::joint(ku, i32::MIN, i32::MAX), -VALVE_FULL_SCALE);
        assert_eq!(
            JointServo::joint(i32::MAX, i32::MAX, i32::MIN),
            VALVE_FULL_SCALE
        );
        let s = JointServo::new(ku);
        let mut out = [7i16; N_JOINTS];
        s.tick(&[500; N_JOINTS], &mut out);
        assert_eq!(out, [0; N_JOINTS], "a disabled servo centres the valves");
    }

    #[test]
    fn moment_arm_is_the_derivative_of_the_cylinder_length() {
        let (a, b) = (gr::ACT_MOUNT_PARENT_M, gr::ACT_MOUNT_CHILD_M);
        for j in [0usize, 3, 4, 12] {
            let mid = 0.5 * (gr::JOINT_LIMITS_RAD[j][0] + gr::JOINT_LIMITS_RAD[j][1]);
            let len = |q: f64| {
                let th = core::f64::consts::FRAC_PI_2 - mid + q;
                libm::sqrt(a * a + b * b - 2.0 * a * b * libm::cos(th))
            };
            for q in [-0.3f64, 0.0, 0.4] {
                let d = (len(q + 1e-6) - len(q - 1e-6)) / 2e-6;
                assert!(
                    (moment_arm(j, q as f32) as f64 - d).abs() < 1e-5,
                    "joint {j} q {q}"
                );
            }
        }
    }

    /// A balance tick of 12 servo ticks (2.4 ms), so the test's windows are whole.
    const TICK: u32 = 12;
    const DT: f32 = TICK as f32 / SERVO_HZ as f32;

    /// `n` balance ticks in which the servo commands `c` to every joint (no load) and joint 0's
    /// piston takes the flow of the opening `spool(c)`, the others' that of `c`: the tick the
    /// watch first reports a joint, and joint 0's final filtered mismatch.
    fn watch(n: usize, c: f32, spool: impl Fn(f32) -> f32) -> (Option<usize>, f32) {
        let mut w = ValveWatch::new(ValveWatchSettings {
            filter_s: 0.05,
            threshold: 0.25,
            ticks: 40,
        });
        let kv = TorqueSettings::nominal_kv();
        let mut q = [0.2f32; N_JOINTS];
        let counts = [(c * VALVE_FULL_SCALE as f32) as i32 * TICK as i32; N_JOINTS];
        let mut first = None;
        for k in 0..n {
            if let (Some(j), None) = (
                w.update(&counts, TICK, &q, &[0.0; N_JOINTS], None, DT),
                first,
            ) {
                assert_eq!(j, 0, "only joint 0's valve is off");
                first = Some(k);
            }
            for (j, qj) in q.iter_mut().enumerate() {
                // The travel of this window, at the arm of the angle the watch will see:
                // r(q′)·(q′ − q) = travel, by fixed-point iteration.
                let travel = if j == 0 { spool(c) } else { c } / kv * DT;
                let mut next = *qj;
                for _ in 0..6 {
                    next = *qj + travel / moment_arm(j, next);
                }
                *qj = next;
            }
        }
        (first, w.mismatch[0])
    }

    #[test]
    fn a_valve_that_follows_is_never_suspect_and_one_stuck_is_found_when_the_closed_form_says() {
        // Following its command, or with a 2 % null bias, the valve's travel is what the watch
        // expects (to the bias): not found in a second (0.03 m of travel).
        let (found, m) = watch(400, 0.1, |c| c);
        assert_eq!(found, None);
        assert!(m.abs() < 1e-3, "{m}");
        let (found, m) = watch(400, -0.1, |c| c + 0.02);
        assert_eq!(found, None);
        assert!((m - 0.02).abs() < 2e-3, "{m}");
        // Stuck at +2 % while the servo asks for −30 %: a mismatch step of 0.32, filtered with
        // α = dt/(τ + dt) from the second tick on (the first has nothing to compare), crosses
        // 0.25 at k* = ⌈ln(1 − 0.25/0.32)/ln(1 − α)⌉ and is reported 40 ticks after that.
        let (found, m) = watch(200, -0.3, |_| 0.02);
        let alpha = DT / (0.05 + DT);
        let cross = (libm::logf(1.0 - 0.25 / 0.32) / libm::logf(1.0 - alpha)).ceil() as usize;
        let expect = 1 + (cross - 1) + 39;
        let k = found.expect("found");
        assert!(
            k.abs_diff(expect) <= 1,
            "found at tick {k}, closed form {expect}"
        );
        assert!((m - 0.32).abs() < 5e-3, "{m}");
    }

    #[test]
    fn a_gap_in_the_ticks_a_non_finite_angle_or_an_unknown_load_is_not_compared() {
        let mut w = ValveWatch::new(ValveWatchSettings {
            filter_s: 0.05,
            threshold: 0.25,
            ticks: 1,
        });
        let still = [0.1f32; N_JOINTS];
        let counts = [0i32; N_JOINTS];
        let load = [0.0f32; N_JOINTS];
        assert_eq!(w.update(&counts, TICK, &still, &load, None, DT), None);
        // Ten missed balance ticks (the servo ran on): the joints moved 0.3 rad meanwhile.
        let moved = [0.4f32; N_JOINTS];
        assert_eq!(w.update(&counts, 10 * TICK, &moved, &load, None, DT), None);
        assert_eq!(w.mismatch, [0.0; N_JOINTS]);
        // The window after the gap is not compared either; the one after that is.
        assert_eq!(w.update(&counts, TICK, &moved, &load, None, DT), None);
        assert_eq!(w.mismatch, [0.0; N_JOINTS]);
        let mut q = moved;
        q[5] = f32::NAN;
        assert_eq!(w.update(&counts, TICK, &q, &load, None, DT), None);
        assert_eq!(w.mismatch[5], 0.0, "reset, not NaN");
        // A real jump now is found (threshold 0.25, one tick), except on a joint whose load is
        // not known.
        let jumped = [0.6f32; N_JOINTS];
        assert_eq!(
            w.update(&counts, TICK, &jumped, &load, Some(0), DT),
            Some(1)
        );
        assert_eq!(w.mismatch[0], 0.0);
        assert!(w.mismatch.iter().all(|m| m.is_finite()));
    }

    #[test]
    fn bias_integrator_removes_a_steady_torque_error() {
        // A plant whose load is 80 % of what is asked (a valve bias / gain error): the integrator
        // drives the measured torque to the desired one.
        let mut l = TorqueLoop::new(TorqueSettings {
            ku: 2e-4,
            kv: 0.0,
            k_tau: 5.0,
            integrator_limit_nm: 100.0,
            n_per_count: 1.0,
        });
        let q = [0.1f32; N_JOINTS];
        let tau = [50.0f32; N_JOINTS];
        let mut load = [0.0f32; N_JOINTS];
        for _ in 0..2000 {
            let v = l.update(&tau, &q, &[0.0; N_JOINTS], &load, 0.0025);
            for j in 0..N_JOINTS {
                // Steady load of the local loop: u = 0.8·v_ff/K_u.
                load[j] = 0.8 * v[j] as f32 / (2e-4 * VALVE_FULL_SCALE as f32);
            }
        }
        for j in 0..N_JOINTS {
            let torque = moment_arm(j, 0.1) * load[j];
            assert!((torque - 50.0).abs() < 0.5, "joint {j}: {torque}");
        }
    }
}
