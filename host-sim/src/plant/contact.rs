//! Ground contact at named points (the foot corners): a spring-damper normal force and a
//! tangential spring to a stick anchor with Coulomb sliding.
//!
//! Per point, with penetration δ = z_g − z below its ground height z_g (flat ground at z_g = 0
//! unless a test or campaign moves the floor under a foot, [`Contacts::ground_z`]) and
//! velocity ṗ:
//! * normal: F_n = max(0, k_n δ − b_n ż) while δ > 0, else 0 (and the anchor is released);
//! * tangential: on touchdown an anchor a is set at the contact point; F_t = −k_t (p − a) − b_t ṗ_t;
//!   if |F_t| > μ F_n the point slides: F_t is scaled to μ F_n and the anchor is moved to where the
//!   spring alone would give that force (a = p + F_t / k_t), so sliding carries no stored energy.
//!
//! Stiff: the tests run semi-implicit Euler at 20 kHz. The damping must respect the explicit
//! step's limit on the lightest body: on the 1.5 kg foot, 8e3 N·s/m per corner (the design's first
//! figure) gives a foot-rotation damping rate Σbr²/I ≈ 5e4 1/s, beyond 2/dt = 4e4 1/s, and the feet
//! chatter (measured: corners off the ground on a third of the steps, mm of slip in quiet stance);
//! 2e3 N·s/m (1.2× critical per corner) is stable and slip-free.
//!
//! [`Contacts::apply_implicit`] evaluates the dampers at the end-of-step velocity instead, for
//! the 10 kHz step: on a sole's roll the four corners' dampers alone reach Σbr²/I ≈ 1.2e4 1/s,
//! above the 1/dt = 1e4 1/s an explicit 10 kHz step follows without ringing.

pub use crate::plant::config::ContactParams;
use crate::plant::dynamics::Model;
use crate::plant::dynamics::algorithms::Workspace;
use crate::plant::dynamics::spatial::{SVec, skew, svec};
use nalgebra::{Matrix3, Matrix3x6, Matrix6, Vector2, Vector3};

/// A contact point on a body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// Body index.
    pub body: usize,
    /// Position in the body frame (m).
    pub point: Vector3<f64>,
}

/// Per-point contact state and the last forces (world frame).
#[derive(Debug, Clone)]
pub struct Contacts {
    /// The points.
    pub points: Vec<ContactPoint>,
    /// Parameters.
    pub params: ContactParams,
    anchor: Vec<Option<Vector2<f64>>>,
    /// Last force on each point, world frame (N).
    pub force: Vec<Vector3<f64>>,
    /// Last world position of each point (m).
    pub position: Vec<Vector3<f64>>,
    /// Whether each point slid in the last evaluation.
    pub sliding: Vec<bool>,
    /// The floor's height under each point (m; 0 unless moved, e.g. a floor step under a
    /// landing foot).
    pub ground_z: Vec<f64>,
    /// The bodies that carry points, each once.
    bodies: Vec<usize>,
    /// Per body index: the velocity the dampers see (body coordinates; scratch of
    /// [`Contacts::apply_implicit`]).
    damped_vel: Vec<SVec>,
}

impl Contacts {
    /// Contacts at `points`.
    pub fn new(points: Vec<ContactPoint>, params: ContactParams) -> Contacts {
        let n = points.len();
        let mut bodies: Vec<usize> = points.iter().map(|p| p.body).collect();
        bodies.sort_unstable();
        bodies.dedup();
        let slots = bodies.last().map_or(0, |b| b + 1);
        Contacts {
            points,
            params,
            anchor: vec![None; n],
            force: vec![Vector3::zeros(); n],
            position: vec![Vector3::zeros(); n],
            sliding: vec![false; n],
            ground_z: vec![0.0; n],
            bodies,
            damped_vel: vec![SVec::zeros(); slots],
        }
    }

    /// Evaluates the contact forces for the kinematics in `ws` (transforms and body velocities
    /// current) and adds them to `f_ext` as body-frame wrenches. Updates the anchors.
    pub fn apply(&mut self, ws: &Workspace, f_ext: &mut [SVec]) {
        for &b in &self.bodies {
            self.damped_vel[b] = ws.vel[b];
        }
        self.evaluate(ws, f_ext);
    }

    /// [`Contacts::apply`] with the dampers implicit over a step of `dt`: they see each body's
    /// velocity at the step's end as the dampers alone would leave it on the body's own rigid
    /// inertia I (`model`), v⁺ = (I + dt B)⁻¹ I v, where B = Σ Jᵀ D J sums the damping
    /// D = diag(b_t, b_t, b_n) of the body's points below the ground (J: body velocity → point
    /// velocity). The springs stay explicit. The body's real (articulated) inertia is larger, so
    /// v⁺ errs toward more damping, and the scheme is first-order consistent like the explicit
    /// one (v⁺ − v = O(dt)).
    pub fn apply_implicit(&mut self, ws: &Workspace, f_ext: &mut [SVec], model: &Model, dt: f64) {
        let p = self.params;
        let d_world = Matrix3::from_diagonal(&Vector3::new(
            p.tangential_damping_nspm,
            p.tangential_damping_nspm,
            p.normal_damping_nspm,
        ));
        for &b in &self.bodies {
            let x = &ws.x_world[b];
            let v = ws.vel[b];
            let d_body = x.e * d_world * x.e.transpose();
            let mut damping = Matrix6::zeros();
            for (cp, g) in self
                .points
                .iter()
                .zip(&self.ground_z)
                .filter(|(cp, _)| cp.body == b)
            {
                if (x.e.transpose() * cp.point + x.r).z >= *g {
                    continue;
                }
                let mut j = Matrix3x6::zeros();
                j.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(-skew(&cp.point)));
                j.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&Matrix3::identity());
                damping += j.transpose() * d_body * j;
            }
            let inertia = &model.bodies[b].inertia;
            self.damped_vel[b] = (inertia + damping * dt)
                .cholesky()
                .map_or(v, |c| c.solve(&(inertia * v)));
        }
        self.evaluate(ws, f_ext);
    }

    /// The forces with the dampers at `damped_vel`.
    fn evaluate(&mut self, ws: &Workspace, f_ext: &mut [SVec]) {
        let p = self.params;
        for (k, cp) in self.points.iter().enumerate() {
            let x = &ws.x_world[cp.body];
            let v = &self.damped_vel[cp.body];
            let pos = x.e.transpose() * cp.point + x.r;
            let w = Vector3::new(v[0], v[1], v[2]);
            let vb = Vector3::new(v[3], v[4], v[5]) + w.cross(&cp.point);
            let vel = x.e.transpose() * vb;
            self.position[k] = pos;
            // δ = z_g − z; bit for bit −z on the flat floor (z_g = +0).
            let depth = self.ground_z[k] - pos.z;
            let mut f = Vector3::zeros();
            self.sliding[k] = false;
            if depth > 0.0 {
                let fn_ = (p.normal_stiffness_npm * depth - p.normal_damping_nspm * vel.z).max(0.0);
                let here = Vector2::new(pos.x, pos.y);
                let a = *self.anchor[k].get_or_insert(here);
                let vt = Vector2::new(vel.x, vel.y);
                let mut ft =
                    -p.tangential_stiffness_npm * (here - a) - p.tangential_damping_nspm * vt;
                let limit = p.friction * fn_;
                let mag = ft.norm();
                if mag > limit {
                    ft *= if mag > 0.0 { limit / mag } else { 0.0 };
                    self.anchor[k] = Some(here + ft / p.tangential_stiffness_npm);
                    self.sliding[k] = true;
                }
                f = Vector3::new(ft.x, ft.y, fn_);
            } else {
                self.anchor[k] = None;
            }
            self.force[k] = f;
            // Body-frame wrench about the body origin.
            let fb = x.e * f;
            f_ext[cp.body] += svec(&cp.point.cross(&fb), &fb);
        }
    }

    /// Sum of the normal forces (N).
    pub fn total_normal_force(&self) -> f64 {
        self.force.iter().map(|f| f.z).sum()
    }
}
