//! Stages 5-7, whole-body control (paper Sec. IV-C, IV-E): DBFC's contact wrenches for the
//! desired COM acceleration and posture (eq. 1), the feed-forward joint torques by inverse
//! dynamics (eq. 33) plus the low-gain PD (eq. 38), and the hydraulic torque loop's feed-forward
//! valve commands (eqs. 36-37) for the 5 kHz servo. (Stage 4, the IK, is one call in
//! [`Controller::control`].)

use super::estimate::Estimate;
use super::references::References;
use super::{BALANCE_DT_S, Controller};
use crate::estimation::{combined_cop, foot_cop};
use crate::generated as g;
use crate::mpc::{PlannerFloat, Status};
use crate::stepping::StepPhase;
use crate::wbc::math3::{V3, rotation_error};
use crate::wbc::model::{N_JOINTS, NV};
use hal::valves::VALVE_FULL_SCALE;

pub use hal::{LEG_JOINTS, leg_of};

/// The contact solve's result.
#[derive(Debug, Clone, Copy)]
pub(super) struct Wrenches {
    /// Per foot (left, right): force and torque about the sole origin, world frame.
    pub world: [(V3, V3); 2],
    /// Solved (optimal or at its iteration cap with a usable answer).
    pub ok: bool,
}

impl<P: PlannerFloat> Controller<P> {
    /// Stage 5: contact wrenches for the COM acceleration and the pelvis posture (eq. 1); their
    /// COP becomes the Kalman filter's next input.
    pub(super) fn contact_forces(&mut self, e: &Estimate, r: &References) -> Wrenches {
        let t = self.tuning;
        let est = &e.est;
        let fext = V3::new(e.kf[0][3], e.kf[1][3], 0.0);
        let gz = g::GRAVITY_MPS2 as f32;
        let force = e.mass * (r.com_acc + V3::new(0.0, 0.0, gz)) - fext;
        let rot_err = rotation_error(&(r.target.pelvis_rot * est.kin.pelvis.rot.inverse()));
        let omega_p = V3::new(est.nu[3], est.nu[4], est.nu[5]);
        let torque = t.posture_gains[0] * rot_err - t.posture_gains[1] * omega_p;
        let load = self.machine.load_fraction();
        let w = self.contact.solve(e.com, force, torque, &est.soles, load);
        // Desired COP for the Kalman filter's input and the plots: eqs. 24-25 on the wrenches
        // the contact solve chose, each taken back into its sole frame.
        let local = |i: usize| {
            let (f, tq) = w.world[i];
            let r = &est.soles[i].rot;
            let (f, tq) = (r.inverse() * f, r.inverse() * tq);
            foot_cop(f.into(), tq.into(), g::DESIRED_COP_MIN_NORMAL_N as f32)
        };
        if let Some(c) = combined_cop(&[local(0), local(1)], &est.soles) {
            self.last_cop_des = c;
        }
        Wrenches {
            world: w.world,
            ok: w.status == Status::Optimal || w.status == Status::IterationLimit,
        }
    }

    /// The swing leg gets stiff gains and its feed-forward acceleration only while the foot is in
    /// the air: from touchdown the leg is a stance leg again (stiff gains there would press a foot
    /// that landed on its heel or toe flat with a jolt that bounces the robot off the ground).
    /// A standing foot that lifted off is flown back to its place the same way.
    fn in_swing_leg(&self, joint: usize) -> bool {
        let leg = leg_of(joint);
        let swinging = matches!(self.machine.phase, StepPhase::Lift | StepPhase::Swing)
            && leg == Some(self.machine.swing);
        let lifted = self.machine.phase == StepPhase::Stand
            && leg.is_some()
            && leg == self.landing_unconfirmed;
        swinging || lifted
    }

    /// Stage 6: joint torques, inverse dynamics with the contact wrenches (eq. 33) plus the PD
    /// toward the IK's joint targets (eq. 38).
    pub(super) fn joint_torques(
        &mut self,
        e: &Estimate,
        r: &References,
        w: &Wrenches,
    ) -> [f32; N_JOINTS] {
        let t = self.tuning;
        let est = &e.est;
        let gz = g::GRAVITY_MPS2 as f32;
        // Eq. 33's accelerations: the COM's for the base, and the IK's joint accelerations (the
        // swing foot's P̈ through the IK), by differencing its joint velocities.
        let mut dnu = [0.0f32; NV];
        dnu[0..3].copy_from_slice(r.com_acc.as_slice());
        let limit = g::SWING_ACCEL_LIMIT_RPS2 as f32;
        for j in 0..N_JOINTS {
            let a = (self.ik.qd[j] - self.last_ik_qd[j]) / BALANCE_DT_S;
            if self.in_swing_leg(j) && a.is_finite() {
                dnu[6 + j] = a.clamp(-limit, limit);
            }
        }
        self.last_ik_qd = self.ik.qd;
        let (tau_id, _residual) =
            self.model
                .inverse_dynamics(&est.kin, &est.nu, &dnu, V3::new(0.0, 0.0, -gz), &w.world);
        let mut tau = [0.0f32; N_JOINTS];
        for j in 0..N_JOINTS {
            let [kp, kd] = if self.in_swing_leg(j) {
                t.swing_pd
            } else {
                t.joint_pd
            };
            let qd = est.nu[6 + j];
            tau[j] = tau_id[j] + kp * (self.ik.q[j] - est.q[j]) + kd * (self.ik.qd[j] - qd);
        }
        tau
    }

    /// Stage 7: the torque loop (eqs. 36-37) turns the joint torques into the servo's
    /// feed-forward valve commands.
    pub(super) fn torque_loop(&mut self, e: &Estimate, tau: &[f32; N_JOINTS]) {
        let est = &e.est;
        let mut qd = [0.0f32; N_JOINTS];
        qd.copy_from_slice(&est.nu[6..]);
        let mut v_ff = self
            .torque
            .update(tau, &est.q, &qd, &self.frame.joint_load_n, BALANCE_DT_S);
        if let Some(j) = self.stuck_load.map(usize::from).filter(|j| *j < N_JOINTS) {
            // A stuck load cell: the joint follows the IK by flow alone (the servo gives it no
            // load feedback).
            let w = g::STUCK_JOINT_BANDWIDTH_RPS as f32;
            let (q, q_ik, qd_ik) = (est.q[j], self.ik.q[j], self.ik.qd[j]);
            let r = crate::servo::moment_arm(j, q);
            let speed = qd_ik + w * (q_ik - q);
            let counts = self.torque.settings.kv * r * speed * VALVE_FULL_SCALE as f32;
            let full = VALVE_FULL_SCALE as f32;
            v_ff[j] = if counts.is_finite() {
                counts.clamp(-full, full) as i32
            } else {
                0
            };
        }
        if let Some(j) = self.stuck_valve.map(usize::from).filter(|j| *j < N_JOINTS) {
            // An isolated joint: no flow to ask for, nothing to integrate.
            v_ff[j] = 0;
            self.torque.integral[j] = 0.0;
        }
        self.servo.v_ff = v_ff;
        self.servo.enabled = true;
    }
}
