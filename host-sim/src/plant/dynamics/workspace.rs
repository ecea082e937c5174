//! The state of the floating-base tree ([`State`]) and the algorithms' scratch space
//! ([`Workspace`]), shared by the dense and the block-structured paths.

use super::blocks::Blocks;
use super::model::Model;
use super::spatial::{SVec, Xform, svec};
use nalgebra::{DVector, Matrix6, UnitQuaternion, Vector3};

/// Position and velocity of the whole robot.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Base origin in world coordinates.
    pub base_pos: Vector3<f64>,
    /// Base orientation (base → world rotation).
    pub base_rot: UnitQuaternion<f64>,
    /// Joint angles.
    pub q: DVector<f64>,
    /// ν = (base [ω; v] in base coordinates, joint rates).
    pub v: DVector<f64>,
}

impl State {
    /// The model's zero configuration at rest, base at `base_pos`.
    pub fn zero(model: &Model, base_pos: Vector3<f64>) -> State {
        State {
            base_pos,
            base_rot: UnitQuaternion::identity(),
            q: DVector::zeros(model.n_joints()),
            v: DVector::zeros(model.nv()),
        }
    }
}

/// Scratch space for one model.
#[derive(Debug, Clone)]
pub struct Workspace {
    /// Parent → body transforms.
    pub x_parent: Vec<Xform>,
    /// World → body transforms.
    pub x_world: Vec<Xform>,
    /// Body spatial velocities (body coordinates).
    pub vel: Vec<SVec>,
    /// (sin q, cos q) of each body's joint angle (entry 0, the base, unused), from the last
    /// kinematics pass: the actuators' linkages reuse them.
    pub joint_trig: Vec<(f64, f64)>,
    pub(super) acc: Vec<SVec>,
    pub(super) force: Vec<SVec>,
    pub(super) c: Vec<SVec>,
    pub(super) ia: Vec<Matrix6<f64>>,
    pub(super) pa: Vec<SVec>,
    pub(super) u_vec: Vec<SVec>,
    pub(super) d: Vec<f64>,
    /// 1/D of the block-structured ABA.
    pub(super) inv_d: Vec<f64>,
    pub(super) u: Vec<f64>,
    pub(super) ic: Vec<Matrix6<f64>>,
    /// Articulated inertias by blocks ([`super::axes`]).
    pub(super) blocks: Vec<Blocks>,
    /// The bodies' rigid inertias by blocks.
    pub(super) rigid: Vec<Blocks>,
    /// The bodies' rigid inertias as 6 × 6 matrices, for one copy of them all per
    /// [`aba_dense`] (a copy per body cost a `memcpy` call each).
    pub(super) rigid_dense: Vec<Matrix6<f64>>,
    /// Each rigid inertia's (m, m c) when it has the rigid form to the bit.
    pub(super) rigid_form: Vec<Option<(f64, [f64; 3])>>,
}

impl Workspace {
    /// The articulated inertia about body `i`'s joint axis, Sᵀ Iᴬ S (kg·m² for a revolute
    /// joint), from the last [`super::algorithms::aba_prepared`]: the inertia the joint's torque
    /// drives with the parent held; 0 before the first call or for the base.
    pub fn joint_inertia(&self, i: usize) -> f64 {
        if i == 0 {
            return 0.0;
        }
        self.d.get(i).copied().unwrap_or(0.0)
    }

    /// Sized for `model`, with its rigid inertias copied: a workspace serves the model it was
    /// made for.
    pub fn new(model: &Model) -> Workspace {
        let n = model.bodies.len();
        Workspace {
            x_parent: vec![Xform::identity(); n],
            x_world: vec![Xform::identity(); n],
            vel: vec![SVec::zeros(); n],
            joint_trig: vec![(0.0, 1.0); n],
            acc: vec![SVec::zeros(); n],
            force: vec![SVec::zeros(); n],
            c: vec![SVec::zeros(); n],
            ia: vec![Matrix6::zeros(); n],
            pa: vec![SVec::zeros(); n],
            u_vec: vec![SVec::zeros(); n],
            d: vec![0.0; n],
            inv_d: vec![0.0; n],
            u: vec![0.0; n],
            ic: vec![Matrix6::zeros(); n],
            blocks: vec![Blocks::default(); n],
            rigid: model
                .bodies
                .iter()
                .map(|b| Blocks::from_matrix(&b.inertia))
                .collect(),
            rigid_form: model
                .bodies
                .iter()
                .map(|b| Blocks::from_matrix(&b.inertia).rigid_form())
                .collect(),
            rigid_dense: model.bodies.iter().map(|b| b.inertia).collect(),
        }
    }
}

/// Gravity as a spatial acceleration in base coordinates.
pub(super) fn gravity_base(model: &Model, ws: &Workspace) -> SVec {
    ws.x_world[0].motion(&svec(&Vector3::zeros(), &model.gravity))
}
