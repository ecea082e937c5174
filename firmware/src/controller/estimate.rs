//! Stage 1, estimation (paper Sec. IV-B steps 1-7): the floating base from the IMU and the fixed
//! foot, the measured COP, and the COM Kalman filter with its capture points.

use super::Controller;
use crate::estimation::{AxisMeasurement, BaseState, ImuInput, combined_cop, foot_cop};
use crate::generated as g;
use crate::mpc::PlannerFloat;
use crate::mpc::planner::force_offset_m;
use crate::stepping::capture_point;
use crate::wbc::math3::{V3, ZERO, quat_to_rot};
use crate::wbc::model::NV;

/// What one tick knows about the robot, for every later stage.
#[derive(Debug, Clone, Copy)]
pub(super) struct Estimate {
    /// Floating base, kinematics, soles, joint state.
    pub est: BaseState,
    /// Measured COP (x, y); `None` in flight.
    pub cop: Option<[f32; 2]>,
    /// COM from the kinematics (x, y, z).
    pub com: V3,
    /// COM velocity from the kinematics (x, y, z).
    pub com_vel: V3,
    /// The Kalman state per axis: (c, ċ, c_p, f).
    pub kf: [[f32; 4]; 2],
    /// ω² of the LIPM (1/s²).
    pub w2: f32,
    /// ω (1/s).
    pub omega: f32,
    /// The model's total mass (kg).
    pub mass: f32,
    /// Capture point with the force estimate as a constant force (x, y).
    pub xi: [f32; 2],
    /// The step trigger's capture point: the force estimate as a push in progress that fades,
    /// as the plan models it.
    pub xi_step: [f32; 2],
}

impl<P: PlannerFloat> Controller<P> {
    /// Finds F/T sensors that have dropped out (all six readings zero, or bit for bit the last
    /// tick's, for [`super::FT_DROPOUT_TICKS`] ticks) and writes a stand-in wrench into the frame
    /// for each: on the floor (sole within [`super::TOUCH_HEIGHT_M`] of the fixed foot's floor,
    /// by the kinematics) the weight the other foot's reading leaves (at least the touchdown
    /// threshold), else nothing; the COP under the sensor (no torque).
    fn stand_in_for_dropped_ft(&mut self, est: &BaseState) {
        let weight = self.model.total_mass * g::GRAVITY_MPS2 as f32;
        let floor = self.base.foot_world[self.fixed_foot.index()].pos[2];
        let raw = self.frame.feet;
        let mut dead = [false; 2];
        for (i, d) in dead.iter_mut().enumerate() {
            let w = &raw[i];
            let zero = w.force_n.iter().chain(&w.torque_nm).all(|v| *v == 0.0);
            let frozen = *w == self.ft_last[i];
            self.ft_dead_ticks[i] = if zero || frozen {
                self.ft_dead_ticks[i].saturating_add(1)
            } else {
                0
            };
            *d = self.ft_dead_ticks[i] >= super::FT_DROPOUT_TICKS;
        }
        self.ft_last = raw;
        for (i, o) in [(0, 1), (1, 0)] {
            if !dead[i] {
                continue;
            }
            let other = if dead[o] {
                0.5 * weight
            } else {
                raw[o].force_n[2]
            };
            let down = est.soles[i].pos[2] - floor <= super::TOUCH_HEIGHT_M;
            let fz = if down {
                (weight - other).max(self.machine.timing.contact_n + 1.0)
            } else {
                0.0
            };
            self.frame.feet[i] = hal::sensors::Wrench {
                force_n: [0.0, 0.0, fz],
                torque_nm: [0.0; 3],
            };
        }
    }

    /// The floating base from the current frame, the IMU and the fixed foot.
    pub(super) fn estimate_base(&mut self) -> BaseState {
        let f = &self.frame;
        let q = f.joint_position_rad;
        let rot = quat_to_rot(f.imu.orientation_wxyz);
        let imu = ImuInput {
            rot,
            gyro: f.imu.angular_rate_rps.into(),
            specific_force: f.imu.accel_mps2.into(),
        };
        // Alone on the ground: the other foot carries nothing (in the swing, or standing on one
        // foot).
        let other = self.fixed_foot.other().index();
        let alone = f.feet[other].force_n[2] < self.machine.timing.unload_n;
        self.base.update(
            &self.model,
            &q,
            &imu,
            self.fixed_foot,
            alone,
            g::GRAVITY_MPS2 as f32,
        )
    }

    /// Stage 1: base, COP, COM Kalman filter (its input the last commanded COP) and capture points.
    pub(super) fn estimate(&mut self) -> Estimate {
        let est = self.estimate_base();
        self.stand_in_for_dropped_ft(&est);
        let frame = self.frame;
        let min_fz = g::COP_MIN_NORMAL_N as f32;
        let feet_cop = [
            foot_cop(frame.feet[0].force_n, frame.feet[0].torque_nm, min_fz),
            foot_cop(frame.feet[1].force_n, frame.feet[1].torque_nm, min_fz),
        ];
        let cop = combined_cop(&feet_cop, &est.soles);
        let com = est.kin.com;
        let jc = self.model.com_jacobian(&est.kin);
        let mut com_vel = ZERO;
        for a in 0..3 {
            com_vel[a] = (0..NV).map(|c| jc[(a, c)] * est.nu[c]).sum();
        }
        let meas = [0, 1].map(|a| AxisMeasurement {
            com_m: Some(com[a]),
            cop_m: cop.map(|c| c[a]),
            accel_mps2: Some(est.accel_w[a]),
            com_vel_mps: Some(com_vel[a]),
        });
        let u = [
            self.last_cop_des[0] - self.kf.axis[0].x[2],
            self.last_cop_des[1] - self.kf.axis[1].x[2],
        ];
        // The COP input is a per-tick increment toward the commanded COP, limited to what the
        // feet can do in a tick.
        let step = g::KALMAN_COP_STEP_M as f32;
        let u = u.map(|v| v.clamp(-step, step));
        self.kf.step(u, &meas);
        let kf: [[f32; 4]; 2] = self.kf.axis.map(|a| a.x.into());
        let (w2, mass) = (g::OMEGA_SQ as f32, self.model.total_mass);
        let omega = libm::sqrtf(w2);
        let xi = [
            capture_point(kf[0][0], kf[0][1], kf[0][3], omega, mass),
            capture_point(kf[1][0], kf[1][1], kf[1][3], omega, mass),
        ];
        let xi_step = [0, 1].map(|a| {
            capture_point(kf[a][0], kf[a][1], 0.0, omega, mass)
                + force_offset_m(kf[a][3] as f64) as f32
        });
        Estimate {
            est,
            cop,
            com,
            com_vel,
            kf,
            w2,
            omega,
            mass,
            xi,
            xi_step,
        }
    }
}
