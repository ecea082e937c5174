//! Dynamic Balance Force Control (paper Sec. IV-E): the contact wrenches that realise a desired
//! COM acceleration and angular-momentum rate (eq. 1) within friction, COP and load limits — a
//! 12-variable QP solved by the same dual active-set solver as PR-MPC, statically allocated —
//! then the feed-forward joint torques by floating-base inverse dynamics (eq. 33).

use super::math3::*;
use super::model::Pose;
use crate::generated as g;
use crate::mpc::qp::{self, DualActiveSet, Problem, Settings, Status};
use crate::settings::{InvalidSetting, non_negative, positive};

/// Variables: per foot the force and torque (about the sole origin) in the foot frame.
pub const NX: usize = 12;
/// Rows: 12 per foot.
pub const NR: usize = 24;

/// Contact limits and weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSettings {
    /// Friction coefficient used (below the real one for margin).
    pub friction: f32,
    /// Yaw-torque coefficient: |τz| ≤ this · fz (m).
    pub yaw_coefficient: f32,
    /// COP limits in the sole frame: (back, front, half-width) (m), inside the real sole.
    pub cop_box: [f32; 3],
    /// Largest normal force of a fully loaded foot (N).
    pub max_normal_n: f32,
    /// Weight of the torque rows relative to the force rows (1/m²).
    pub torque_weight: f32,
    /// Regularisation of the wrench variables.
    pub regularisation: f32,
    /// Least normal force of each foot while both are full contacts (N; `controller.toml`
    /// `balance.min_normal_force_n`): a foot the solve would leave unloaded in double support
    /// (the rear foot while the COM is braked over the front one) stays pressed to the floor
    /// instead of being lifted by its leg's servo. At most a quarter of the largest normal force.
    pub min_normal_n: f32,
}

impl Default for ContactSettings {
    /// `controller.toml` `[balance.contact]`: the sole (`FOOT_LENGTH_M` × `FOOT_WIDTH_M`, from
    /// `plant.toml`'s contact corners, centred on the sensor origin) shrunk by the margins, and
    /// the largest normal force in robot weights.
    fn default() -> Self {
        let half_length = 0.5 * g::FOOT_LENGTH_M as f32 - g::CONTACT_COP_MARGIN_LENGTH_M as f32;
        ContactSettings {
            friction: g::CONTACT_FRICTION as f32,
            yaw_coefficient: g::CONTACT_YAW_COEFFICIENT as f32,
            cop_box: [
                half_length,
                half_length,
                0.5 * g::FOOT_WIDTH_M as f32 - g::CONTACT_COP_MARGIN_WIDTH_M as f32,
            ],
            max_normal_n: g::CONTACT_MAX_NORMAL_WEIGHTS as f32
                * g::MASS_KG as f32
                * g::GRAVITY_MPS2 as f32,
            torque_weight: g::CONTACT_TORQUE_WEIGHT as f32,
            regularisation: g::CONTACT_REGULARISATION as f32,
            min_normal_n: g::MIN_NORMAL_FORCE_N as f32,
        }
    }
}

impl ContactSettings {
    /// Checks the settings: friction > 0, yaw coefficient ≥ 0, every side of the COP box > 0,
    /// the largest normal force > 0 and the least in [0, a quarter of it], the torque weight and
    /// the regularisation > 0.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        positive(&[self.friction], InvalidSetting::ContactFriction)?;
        non_negative(&[self.yaw_coefficient], InvalidSetting::ContactFriction)?;
        positive(&self.cop_box, InvalidSetting::CopBox)?;
        positive(&[self.max_normal_n], InvalidSetting::NormalForce)?;
        non_negative(&[self.min_normal_n], InvalidSetting::NormalForce)?;
        if self.min_normal_n > 0.25 * self.max_normal_n {
            return Err(InvalidSetting::NormalForce);
        }
        positive(
            &[self.torque_weight, self.regularisation],
            InvalidSetting::ContactWeight,
        )
    }
}

/// The contact-force solver's workspace.
#[derive(Debug, Clone)]
pub struct ContactSolver {
    qp: DualActiveSet<f32, NX, NR>,
    a: [[f32; NX]; NR],
    b: [f32; NR],
    settings: Settings<f32>,
    /// Limits and weights.
    pub contact: ContactSettings,
}

/// The result: wrenches per foot in the world (force, torque about the sole origin) and how the
/// solve went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactWrenches {
    /// (force, torque) per foot, world frame.
    pub world: [(V3, V3); 2],
    /// Solver status.
    pub status: Status,
    /// The total wrench achieved (force, torque about the COM).
    pub achieved: (V3, V3),
}

impl ContactSolver {
    /// A solver with `contact` limits.
    pub fn new(contact: ContactSettings) -> Self {
        ContactSolver {
            qp: DualActiveSet::new(),
            a: [[0.0; NX]; NR],
            b: [0.0; NR],
            settings: Settings {
                max_iterations: 60,
                ..Settings::default()
            },
            contact,
        }
    }

    /// Distributes the wanted total force `force` and torque `torque` (about `com`) over the
    /// feet at `soles`; `load[i]` ∈ [0, 1] caps foot i's normal force (0 = not in contact).
    pub fn solve(
        &mut self,
        com: V3,
        force: V3,
        torque: V3,
        soles: &[Pose; 2],
        load: [f32; 2],
    ) -> ContactWrenches {
        let c = self.contact;
        // Wrench map A_w (6 × 12): total wrench of the local foot wrenches.
        let mut aw = [[0.0f32; NX]; 6];
        for (i, s) in soles.iter().enumerate() {
            if load[i] <= 0.0 {
                continue;
            }
            let r = s.pos - com;
            for k in 0..3 {
                let col = s.rot.matrix().column(k).into_owned();
                let m = r.cross(&col);
                for a in 0..3 {
                    aw[a][6 * i + k] = col[a];
                    aw[3 + a][6 * i + k] = m[a];
                    aw[3 + a][6 * i + 3 + k] = col[a];
                }
            }
        }
        let want = [
            force[0], force[1], force[2], torque[0], torque[1], torque[2],
        ];
        let sw = [
            1.0,
            1.0,
            1.0,
            c.torque_weight,
            c.torque_weight,
            c.torque_weight,
        ];
        let mut h = [[0.0f32; NX]; NX];
        let mut f = [0.0f32; NX];
        for i in 0..NX {
            for j in 0..NX {
                h[i][j] = (0..6).map(|r| aw[r][i] * sw[r] * aw[r][j]).sum();
            }
            f[i] = -(0..6).map(|r| aw[r][i] * sw[r] * want[r]).sum::<f32>();
            let foot = i / 6;
            h[i][i] += if load[foot] > 0.0 {
                c.regularisation
            } else {
                1.0
            };
        }
        // Rows per foot, local frame: fz ≥ 0, fz ≤ cap, friction pyramid, COP box, yaw torque.
        self.a = [[0.0; NX]; NR];
        self.b = [0.0; NR];
        for i in 0..2 {
            let o = 6 * i;
            let r0 = 12 * i;
            let cap = (load[i].clamp(0.0, 1.0) * c.max_normal_n).max(1.0);
            // NaN or negative: no floor.
            let floor = if load[0] >= 1.0 && load[1] >= 1.0 && c.min_normal_n > 0.0 {
                -c.min_normal_n.min(0.25 * c.max_normal_n)
            } else {
                0.0
            };
            let rows: [([(usize, f32); 2], f32); 12] = [
                ([(2, -1.0), (2, 0.0)], floor),
                ([(2, 1.0), (2, 0.0)], cap),
                ([(0, 1.0), (2, -c.friction)], 0.0),
                ([(0, -1.0), (2, -c.friction)], 0.0),
                ([(1, 1.0), (2, -c.friction)], 0.0),
                ([(1, -1.0), (2, -c.friction)], 0.0),
                // cop_x = −τy/fz ≤ front; ≥ −back.
                ([(4, -1.0), (2, -c.cop_box[1])], 0.0),
                ([(4, 1.0), (2, -c.cop_box[0])], 0.0),
                // cop_y = τx/fz within ±half-width.
                ([(3, 1.0), (2, -c.cop_box[2])], 0.0),
                ([(3, -1.0), (2, -c.cop_box[2])], 0.0),
                ([(5, 1.0), (2, -c.yaw_coefficient)], 0.0),
                ([(5, -1.0), (2, -c.yaw_coefficient)], 0.0),
            ];
            for (k, (terms, rhs)) in rows.iter().enumerate() {
                let (Some(row), Some(b)) = (self.a.get_mut(r0 + k), self.b.get_mut(r0 + k)) else {
                    continue;
                };
                for (v, coef) in terms {
                    if let Some(x) = row.get_mut(o + v) {
                        *x += coef;
                    }
                }
                *b = *rhs;
            }
        }
        let zero = ContactWrenches {
            world: [(ZERO, ZERO); 2],
            status: Status::NumericalError,
            achieved: (ZERO, ZERO),
        };
        let Some(jt) = qp::inverse_cholesky(&h) else {
            return zero;
        };
        let p = Problem::dense(&h, &jt, &f, &self.a, &self.b);
        let sol = self.qp.solve(&p, &self.settings);
        let x = sol.x;
        let mut out = ContactWrenches {
            world: [(ZERO, ZERO); 2],
            status: sol.status,
            achieved: (ZERO, ZERO),
        };
        for (i, s) in soles.iter().enumerate() {
            if load[i] <= 0.0 {
                continue;
            }
            let fl = V3::new(x[6 * i], x[6 * i + 1], x[6 * i + 2]);
            let tl = V3::new(x[6 * i + 3], x[6 * i + 4], x[6 * i + 5]);
            out.world[i] = (s.rot * fl, s.rot * tl);
        }
        let mut ach = [0.0f32; 6];
        for r in 0..6 {
            ach[r] = (0..NX).map(|j| aw[r][j] * x[j]).sum();
        }
        out.achieved = (
            V3::new(ach[0], ach[1], ach[2]),
            V3::new(ach[3], ach[4], ach[5]),
        );
        if !out.world.iter().all(|(f, t)| finite(f) && finite(t)) {
            return zero;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> ContactSettings {
        ContactSettings {
            min_normal_n: 0.0,
            friction: 0.6,
            yaw_coefficient: 0.02,
            cop_box: [0.08, 0.1, 0.05],
            max_normal_n: 2000.0,
            torque_weight: 1.0,
            regularisation: 1e-5,
        }
    }

    /// Flat feet at `left` and `right`.
    fn feet_at(left: V3, right: V3) -> [Pose; 2] {
        [left, right].map(|pos| Pose { pos, rot: IDENTITY })
    }

    fn feet() -> [Pose; 2] {
        feet_at(V3::new(0.0, 0.1, 0.0), V3::new(0.0, -0.1, 0.0))
    }

    #[test]
    fn feasible_wrench_is_met_exactly_and_split_by_lever_arms() {
        let mut s = ContactSolver::new(settings());
        // COM 2 cm left of centre: 932 N split 60/40 (moment balance about the COM).
        let com = V3::new(0.0, 0.02, 0.9);
        let w = s.solve(com, V3::new(0.0, 0.0, 932.0), ZERO, &feet(), [1.0, 1.0]);
        assert_eq!(w.status, Status::Optimal);
        let (fl, fr) = (w.world[0].0[2], w.world[1].0[2]);
        assert!((fl + fr - 932.0).abs() < 0.5, "{fl} + {fr}");
        // Pure normal forces give no moment iff fl·0.08 = fr·0.12 (the regularisation may also use
        // ankle torques; the total moment must vanish either way).
        let m = w.achieved.1;
        assert!(m.norm() < 0.5, "moment {m:?}");
        assert!(fl > fr, "more load on the nearer foot");
    }

    #[test]
    fn friction_and_cop_limits_hold_when_the_demand_is_infeasible() {
        let mut s = ContactSolver::new(settings());
        let com = V3::new(0.0, 0.0, 0.9);
        // Far too much horizontal force for μ = 0.6, and a large pitch moment.
        let w = s.solve(
            com,
            V3::new(900.0, 0.0, 900.0),
            V3::new(0.0, 400.0, 0.0),
            &feet(),
            [1.0, 1.0],
        );
        for (f, t) in w.world {
            assert!(f[2] >= -1e-3);
            assert!(f[0].abs() <= 0.6 * f[2] + 1e-2, "{f:?}");
            let cop_x = -t[1] / f[2].max(1e-6);
            assert!((-0.08 - 1e-3..=0.1 + 1e-3).contains(&cop_x), "cop {cop_x}");
        }
    }

    #[test]
    fn an_unloaded_foot_carries_nothing() {
        let mut s = ContactSolver::new(settings());
        let com = V3::new(0.0, 0.1, 0.9);
        let w = s.solve(com, V3::new(0.0, 0.0, 900.0), ZERO, &feet(), [1.0, 0.0]);
        assert_eq!(w.world[1], (ZERO, ZERO));
        assert!((w.world[0].0[2] - 900.0).abs() < 0.5);
        // A half-loaded foot is capped.
        let w = s.solve(
            V3::new(0.0, -0.1, 0.9),
            V3::new(0.0, 0.0, 900.0),
            ZERO,
            &feet(),
            [1.0, 0.1],
        );
        assert!(w.world[1].0[2] <= 200.0 + 1e-2, "{:?}", w.world[1]);
    }

    /// A long step: the front foot 0.4 m ahead, the COM over its toe. Without a floor the rear
    /// foot gets nothing (all the load where the COP must be); with a 30 N floor it carries
    /// exactly 30 N and the front foot the rest, in double support only.
    #[test]
    fn the_normal_force_floor_keeps_the_rear_foot_loaded_in_double_support() {
        let feet = feet_at(V3::new(0.4, 0.1, 0.0), V3::new(0.0, -0.1, 0.0));
        let com = V3::new(0.5, 0.1, 0.9);
        let rear = |min: f32, load: [f32; 2]| {
            let mut s = ContactSolver::new(ContactSettings {
                min_normal_n: min,
                ..settings()
            });
            let w = s.solve(com, V3::new(0.0, 0.0, 900.0), ZERO, &feet, load);
            (w.world[1].0[2], w.world[0].0[2])
        };
        let (r0, _) = rear(0.0, [1.0, 1.0]);
        assert!(r0 < 1.0, "no floor: rear foot {r0} N");
        let (r30, f30) = rear(30.0, [1.0, 1.0]);
        assert!((r30 - 30.0).abs() < 0.5, "floor: rear foot {r30} N");
        assert!((r30 + f30 - 900.0).abs() < 1.0, "total {}", r30 + f30);
        // Weight shift (the rear foot's load capped below 1): no floor.
        let (r_shift, _) = rear(30.0, [1.0, 0.5]);
        assert!(r_shift < 1.0, "shifting: rear foot {r_shift} N");
        // A NaN floor is no floor.
        let (r_nan, _) = rear(f32::NAN, [1.0, 1.0]);
        assert!(r_nan < 1.0, "NaN floor: rear foot {r_nan} N");
    }
}
