//! MuJoCo as the plant's engine ([`crate::plant::engine::EngineKind::Mujoco`], host-sim's
//! `mujoco` feature): MuJoCo integrates the rigid bodies and solves the contacts on the MJCF of
//! [`crate::plant::mjcf`], generated from the plant's own model (so a campaign's sampled mass
//! and COM errors are in it) and `plant.toml`.
//!
//! The coupling, once per physics step (the HAL's rate; MuJoCo's timestep is set to it):
//! 1. the plant's state is written into MuJoCo's `qpos`/`qvel` (the free joint's linear velocity
//!    is world-frame in MuJoCo, base-frame in [`State`]; its angular velocity is base-frame in
//!    both), so whatever set the plant's state (a test, a pose) holds;
//! 2. the hydraulic actuators' joint torques go into `qfrc_applied`, the pushes' wrenches into
//!    `xfrc_applied` (world frame, about each body's COM), each sole's floor plane to its
//!    corners' ground height ([`Contacts::ground_z`], which a floor-step fault moves);
//! 3. `mj_step`: contacts found and solved at the step's start configuration, then MuJoCo's
//!    semi-implicit Euler (the MJCF's `integrator="Euler"`);
//! 4. the new state is mirrored back, the base's acceleration taken as the step's velocity
//!    change (what the IMU reads), and each MuJoCo contact's force assigned to the nearest sole
//!    corner of [`Contacts`] (MuJoCo's box–plane contacts sit at the box's corners, which are
//!    `plant.toml`'s), so the foot F/T sensors, the COP and the logs read the same channels as
//!    on the native engine.
//!
//! A step MuJoCo flags as diverged (its bad-acceleration warning, which resets its data) or that
//! ends non-finite leaves the plant's state unchanged and returns false, as the native step does.

use crate::error::{Error, Result};
use crate::plant::config::PlantConfig;
use crate::plant::contact::Contacts;
use crate::plant::dynamics::Model;
use crate::plant::dynamics::algorithms::{State, Workspace};
use crate::plant::dynamics::spatial::SVec;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{DVector, Quaternion, UnitQuaternion, Vector3};

/// MuJoCo's model and data for one plant, and where our bodies, joints and soles are in them.
#[derive(Debug, Clone)]
pub struct MujocoEngine {
    data: MjData<Box<MjModel>>,
    /// Per body of our model, its MuJoCo body id.
    body: Vec<usize>,
    /// Per joint of our model (body j + 1), its `qpos` address.
    qpos_adr: Vec<usize>,
    /// Per joint of our model, its `qvel` (dof) address.
    dof_adr: Vec<usize>,
    /// Per MuJoCo geom, our body it belongs to if it is a sole, else None.
    sole_body: Vec<Option<usize>>,
    /// (our foot body, its floor's mocap index) per sole.
    floors: Vec<(usize, usize)>,
    /// The bad-acceleration warning count before the last step.
    bad_qacc: i32,
    /// Velocity before the last step (scratch for the acceleration).
    v_before: DVector<f64>,
}

fn load_error(e: impl std::fmt::Display) -> Error {
    Error::invalid("MuJoCo model", e.to_string())
}

impl MujocoEngine {
    /// MuJoCo on the MJCF of `model` and `cfg`, stepping `dt` (s).
    pub fn new(model: &Model, cfg: &PlantConfig, dt: f64) -> Result<MujocoEngine> {
        let xml = crate::plant::mjcf::mjcf(model, cfg)?;
        let mut mj = MjModel::from_xml_string(&xml).map_err(load_error)?;
        mj.opt_mut().timestep = dt;
        let id = |kind: MjtObjBase, name: &str| {
            mj.name_to_id(kind, name)
                .ok_or_else(|| load_error(format!("no `{name}` in the generated MJCF")))
        };
        let body = model
            .bodies
            .iter()
            .map(|b| id(MjtObjBase::mjOBJ_BODY, &b.name))
            .collect::<Result<Vec<_>>>()?;
        let joints = model
            .bodies
            .iter()
            .skip(1)
            .map(|b| id(MjtObjBase::mjOBJ_JOINT, &b.joint))
            .collect::<Result<Vec<_>>>()?;
        let qpos_adr = joints
            .iter()
            .map(|&j| mj.jnt_qposadr()[j] as usize)
            .collect();
        let dof_adr = joints
            .iter()
            .map(|&j| mj.jnt_dofadr()[j] as usize)
            .collect();
        let ours = |mj_body: usize| body.iter().position(|&b| b == mj_body);
        let mut sole_body = vec![None; mj.ffi().ngeom as usize];
        let mut floors = Vec::new();
        for (side, link) in [&cfg.feet.left, &cfg.feet.right].into_iter().enumerate() {
            let name = crate::plant::mjcf::SOLE_GEOMS[side];
            let g = id(MjtObjBase::mjOBJ_GEOM, name)?;
            let b = ours(mj.geom_bodyid()[g] as usize);
            let Some(foot) = b.filter(|b| Some(*b) == model.body_of(link)) else {
                return Err(load_error(format!("`{name}` is not on `{link}`")));
            };
            sole_body[g] = b;
            let floor = id(MjtObjBase::mjOBJ_BODY, crate::plant::mjcf::FLOORS[side])?;
            let mocap = usize::try_from(mj.body_mocapid()[floor])
                .map_err(|_| load_error("a floor body is not a mocap body"))?;
            floors.push((foot, mocap));
        }
        let nv = model.nv();
        Ok(MujocoEngine {
            data: MjData::new(Box::new(mj)),
            body,
            qpos_adr,
            dof_adr,
            sole_body,
            floors,
            bad_qacc: 0,
            v_before: DVector::zeros(nv),
        })
    }

    /// The inertia joint `j`'s torque drives with the rest of the tree free (kg·m²): 1/D_jj of
    /// MuJoCo's L′DL factor of the mass matrix at the last step, the articulated inertia the
    /// native ABA's D_j is (0 before the first step).
    pub fn joint_inertia(&self, j: usize) -> f64 {
        let d_inv = self.data.q_ldiag_inv()[self.dof_adr[j]];
        if d_inv > 0.0 { 1.0 / d_inv } else { 0.0 }
    }

    /// One step of `dt` from `state` with joint torques `tau` (joint order) and the body-frame
    /// wrenches `external` (about each body's origin), `ws` holding `state`'s kinematics. On
    /// success `state`, `acc` (the base's and joints' velocity change over `dt`) and the contacts'
    /// forces and positions are the step's; on failure (false) nothing changed.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        dt: f64,
        tau: &[f64],
        external: &[SVec],
        model: &Model,
        ws: &Workspace,
        state: &mut State,
        acc: &mut DVector<f64>,
        contacts: &mut Contacts,
    ) -> bool {
        self.write_state(state);
        self.apply_forces(tau, external, model, ws);
        // Each sole's floor at its corners' ground height (moved by a floor-step fault).
        for &(foot, mocap) in &self.floors {
            let z = contacts
                .points
                .iter()
                .position(|p| p.body == foot)
                .map_or(0.0, |k| contacts.ground_z[k]);
            self.data.mocap_pos_mut()[mocap][2] = z;
        }
        if self.data.model().opt().timestep != dt {
            // Only a changed physics rate gets here; MuJoCo reads its timestep every step.
            self.data.model_opt_mut().timestep = dt;
        }
        self.data.step();
        let bad = self.data.ffi().warning[MjtWarning::mjWARN_BADQACC as usize].number;
        let diverged = bad != self.bad_qacc;
        self.bad_qacc = bad;
        if diverged
            || !self
                .data
                .qpos()
                .iter()
                .chain(self.data.qvel())
                .all(|x| x.is_finite())
        {
            return false;
        }
        self.v_before.copy_from(&state.v);
        self.read_state(state);
        for ((a, v1), v0) in acc.iter_mut().zip(state.v.iter()).zip(self.v_before.iter()) {
            *a = (v1 - v0) / dt;
        }
        self.read_contacts(ws, contacts);
        true
    }

    fn write_state(&mut self, s: &State) {
        let lin_world = s.base_rot * Vector3::new(s.v[3], s.v[4], s.v[5]);
        let q = s.base_rot.quaternion();
        let qpos = self.data.qpos_mut();
        qpos[..3].copy_from_slice(s.base_pos.as_slice());
        qpos[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
        for (j, &a) in self.qpos_adr.iter().enumerate() {
            qpos[a] = s.q[j];
        }
        let qvel = self.data.qvel_mut();
        qvel[..3].copy_from_slice(lin_world.as_slice());
        qvel[3..6].copy_from_slice(&[s.v[0], s.v[1], s.v[2]]);
        for (j, &a) in self.dof_adr.iter().enumerate() {
            qvel[a] = s.v[6 + j];
        }
    }

    fn read_state(&self, s: &mut State) {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        s.base_pos = Vector3::new(qpos[0], qpos[1], qpos[2]);
        s.base_rot =
            UnitQuaternion::from_quaternion(Quaternion::new(qpos[3], qpos[4], qpos[5], qpos[6]));
        let lin_base = s.base_rot.inverse() * Vector3::new(qvel[0], qvel[1], qvel[2]);
        s.v.fixed_rows_mut::<3>(0).copy_from_slice(&qvel[3..6]);
        s.v.fixed_rows_mut::<3>(3).copy_from(&lin_base);
        for (j, (&qa, &da)) in self.qpos_adr.iter().zip(&self.dof_adr).enumerate() {
            s.q[j] = qpos[qa];
            s.v[6 + j] = qvel[da];
        }
    }

    fn apply_forces(&mut self, tau: &[f64], external: &[SVec], model: &Model, ws: &Workspace) {
        let qfrc = self.data.qfrc_applied_mut();
        qfrc.fill(0.0);
        for (&a, t) in self.dof_adr.iter().zip(tau) {
            qfrc[a] = *t;
        }
        let xfrc = self.data.xfrc_applied_mut();
        for row in xfrc.iter_mut() {
            *row = [0.0; 6];
        }
        for (b, w) in external.iter().enumerate() {
            if w.iter().all(|x| *x == 0.0) {
                continue;
            }
            // Body frame [n; f] about the origin → world force and torque about the COM.
            let e_t = ws.x_world[b].e.transpose();
            let f = e_t * Vector3::new(w[3], w[4], w[5]);
            let n_origin = e_t * Vector3::new(w[0], w[1], w[2]);
            let n_com = n_origin - (e_t * model.bodies[b].com).cross(&f);
            xfrc[self.body[b]] = [f.x, f.y, f.z, n_com.x, n_com.y, n_com.z];
        }
    }

    fn read_contacts(&self, ws: &Workspace, c: &mut Contacts) {
        for (k, p) in c.points.iter().enumerate() {
            let x = &ws.x_world[p.body];
            c.position[k] = x.e.transpose() * p.point + x.r;
            c.force[k] = Vector3::zeros();
            c.sliding[k] = false;
        }
        let n = self.data.ncon().max(0) as usize;
        for (i, con) in self.data.contact().iter().enumerate().take(n) {
            let g = [con.geom[0], con.geom[1]].map(|g| {
                usize::try_from(g)
                    .ok()
                    .and_then(|g| self.sole_body.get(g).copied().flatten())
            });
            // The force on geom 2 along the contact frame (normal from geom 1 to geom 2).
            let (body, sign) = match g {
                [_, Some(b)] => (b, 1.0),
                [Some(b), None] => (b, -1.0),
                [None, None] => continue,
            };
            let f = self.data.contact_force(i);
            let fr = &con.frame;
            let world = Vector3::new(
                f[0] * fr[0] + f[1] * fr[3] + f[2] * fr[6],
                f[0] * fr[1] + f[1] * fr[4] + f[2] * fr[7],
                f[0] * fr[2] + f[1] * fr[5] + f[2] * fr[8],
            ) * sign;
            let at = Vector3::from(con.pos);
            let nearest = c
                .points
                .iter()
                .enumerate()
                .filter(|(_, p)| p.body == body)
                .map(|(k, _)| (k, (c.position[k] - at).norm_squared()))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((k, _)) = nearest {
                c.force[k] += world;
            }
        }
    }
}
