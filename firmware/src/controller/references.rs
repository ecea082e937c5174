//! Stage 3, references (paper Sec. IV-D): the COM reference — the capture-point regulator while
//! standing, the plan's quintic COM spline tracked with eq. 32 while stepping — and the feet for
//! the IK: the swing trajectory in the air, reaching down when late, the landed foot held.

use super::estimate::Estimate;
use super::{BALANCE_DT_S, Controller, REACH_DOWN_MAX_M, REACH_DOWN_MPS};
use crate::mpc::PlannerFloat;
use crate::stepping::StepPhase;
use crate::wbc::ik::IkTarget;
use crate::wbc::math3::{V3, ZERO, finite, rot_z, yaw_of};
use crate::wbc::model::Pose;

/// The tick's references.
#[derive(Debug, Clone, Copy)]
pub(super) struct References {
    /// Desired COM acceleration (x, y, z) (m/s²).
    pub com_acc: V3,
    /// The IK's targets (soles, COM, pelvis orientation).
    pub target: IkTarget,
}

impl<P: PlannerFloat> Controller<P> {
    /// Stage 3: COM and feet references.
    pub(super) fn references(&mut self, e: &Estimate) -> References {
        let t = self.tuning;
        let (kf, w2, omega, mass) = (&e.kf, e.w2, e.omega, e.mass);
        let (com_ref, com_vel_ref, mut com_acc) = match self.plan {
            None => {
                // Capture-point regulator to the goal (eq. 32 with K_p = kω, K_d = ω + k), the
                // midpoint of the feet as they are recorded now: a foot that lifted off and came
                // down elsewhere moves the goal with it. (A goal kept from the touchdown once
                // stood 6 cm behind both feet after the rear foot was dragged forward 0.36 m,
                // and the regulator walked the COM off the back of the support.)
                let goal = self.feet_mid();
                let k = t.capture_gain;
                let mut acc = [0.0f32; 2];
                for a in 0..2 {
                    let cp_des = e.xi[a] + k * (e.xi[a] - goal[a]) / omega;
                    acc[a] = w2 * (kf[a][0] - cp_des) + kf[a][3] / mass;
                }
                (
                    V3::new(goal[0], goal[1], self.com_height),
                    ZERO,
                    V3::new(acc[0], acc[1], 0.0),
                )
            }
            Some(p) => {
                let r = p.spline.eval(p.age_s);
                let mut acc = [0.0f32; 2];
                for a in 0..2 {
                    acc[a] = r[a][2]
                        + t.com_gains[0] * (r[a][0] - kf[a][0])
                        + t.com_gains[1] * (r[a][1] - kf[a][1]);
                }
                (
                    V3::new(r[0][0], r[1][0], self.com_height),
                    V3::new(r[0][1], r[1][1], 0.0),
                    V3::new(acc[0], acc[1], 0.0),
                )
            }
        };
        if let Some(p) = &mut self.plan {
            p.age_s += BALANCE_DT_S;
        }
        com_acc[2] =
            t.height_gains[0] * (self.com_height - e.com[2]) - t.height_gains[1] * e.com_vel[2];
        let sw = self.machine.swing.index();
        let mut soles = self.base.foot_world;
        let mut sole_vel = [ZERO; 2];
        match self.machine.phase {
            StepPhase::Swing => {
                let ts = self.machine.t_step - self.machine.swing_start_s;
                let r = self.swing.eval(ts);
                soles[sw].pos = V3::new(r[0][0], r[1][0], r[2][0]);
                sole_vel[sw] = V3::new(r[0][1], r[1][1], r[2][1]);
                // Past the planned touchdown without contact: reach down for the ground.
                let late = ts - self.swing.duration();
                if late > 0.0 {
                    soles[sw].pos[2] -= (REACH_DOWN_MPS * late).min(REACH_DOWN_MAX_M);
                    sole_vel[sw][2] = -REACH_DOWN_MPS;
                }
                (soles[sw], sole_vel[sw]) =
                    self.in_ik_frame(&e.est.kin.pelvis, &soles[sw], sole_vel[sw]);
            }
            // Landed with contact: the foot is held where it landed (`foot_world`); until contact
            // is measured it keeps reaching for the planned footstep.
            StepPhase::Touch if self.landing_unconfirmed.is_some() => {
                let r = self.swing.eval(self.swing.duration());
                soles[sw].pos = V3::new(r[0][0], r[1][0], r[2][0]);
            }
            _ => {}
        }
        let yaw = 0.5 * (yaw_of(&soles[0].rot) + yaw_of(&soles[1].rot));
        References {
            com_acc,
            target: IkTarget {
                soles,
                sole_vel,
                com: com_ref,
                com_vel: com_vel_ref,
                pelvis_rot: rot_z(yaw),
            },
        }
    }

    /// The swing sole's world target (and velocity) moved into the frame of the IK's internal
    /// pelvis. The leg's joints are servoed to the IK's angles, so the foot lands where those
    /// angles put it from the *real* pelvis: when the pelvis pitches forward under the swinging
    /// leg's reaction (0.07 rad in a fast forward step), a target given in the world would come
    /// out centimetres behind and below where it was asked for, and the foot would touch down
    /// early and short. Relative to the estimated pelvis, the foot is where it was asked for.
    fn in_ik_frame(&self, pelvis: &Pose, sole: &Pose, vel: V3) -> (Pose, V3) {
        let ik = &self.ik.pelvis;
        let rel = ik.rot * pelvis.rot.inverse();
        let pos = rel * (sole.pos - pelvis.pos) + ik.pos;
        if !finite(&pos) {
            return (*sole, vel);
        }
        let moved = Pose {
            pos,
            rot: rel * sole.rot,
        };
        (moved, rel * vel)
    }
}
