//! The plant's integrator: rigid bodies + contacts, semi-implicit Euler at a fixed step.
//!
//! (Hydraulic actuators, sensors, pushes and the HAL scheduler are not built yet; joint torques
//! are applied directly for now.)

use crate::error::Error;
use crate::plant::config::{JointStops, PlantConfig};
use crate::plant::contact::Contacts;
use crate::plant::dynamics::Model;
use crate::plant::dynamics::algorithms::{self, State, Workspace};
use crate::plant::dynamics::spatial::SVec;
use crate::plant::engine::{Engine, EngineKind};
use nalgebra::DVector;

/// A simulated robot.
#[derive(Debug, Clone)]
pub struct Plant {
    /// The rigid-body model.
    pub model: Model,
    /// Kinematic workspace (current after each step).
    pub ws: Workspace,
    /// The state.
    pub state: State,
    /// Ground contacts.
    pub contacts: Contacts,
    /// External wrenches per body for the next step (body frame), e.g. a push; cleared by no one.
    pub external: Vec<SVec>,
    f_ext: Vec<SVec>,
    tau: DVector<f64>,
    acc: DVector<f64>,
    /// Simulated time (s).
    pub time_s: f64,
    /// The contact dampers implicit ([`Contacts::apply_implicit`]) instead of explicit (the
    /// reference); a [`crate::plant::robot::Robot`] takes its actuators' friction the same way
    /// ([`crate::plant::robot::Robot::set_integrator`] sets it).
    pub implicit_contact_damping: bool,
    /// Which arithmetic a step runs ([`Kernel::Reference`] unless set).
    pub kernel: Kernel,
    /// What integrates the rigid bodies and contacts ([`Engine::Native`] unless
    /// [`Plant::use_engine`] chose MuJoCo).
    pub engine: Engine,
    /// The joints' end stops at the model's ranges, on the native engine (none unless set;
    /// a [`crate::plant::robot::Robot`] sets `plant.toml`'s).
    pub joint_stops: Option<JointStops>,
}

/// The arithmetic of a plant step: the same model (URDF, contacts, hydraulics, sensors) and
/// integrator either way, different rounding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kernel {
    /// ABA by dense 6 × 6 articulated inertias ([`algorithms::aba_dense`]), libm's `sin_cos`
    /// and `tanh`: the arithmetic every closed-loop figure in docs/ was measured with
    /// (its speed-ups since keep those values to the bit).
    #[default]
    Reference,
    /// The block-structured ABA of [`crate::plant::dynamics::axes`], musl's `sincos` (the `libm`
    /// crate, inlined) and the friction's tanh by one `exp` ([`crate::plant::hydraulics::tanh`]):
    /// about 1.2× faster (1.16× fewer instructions). Its trajectories leave the reference's by
    /// rounding only; `host-sim push --fast-plant --compare-reference` prints how far.
    Fast,
}

impl Kernel {
    /// The kernel a `--fast-plant` flag (or a campaign's `fast_plant`) selects.
    pub fn fast_if(fast: bool) -> Kernel {
        if fast {
            Kernel::Fast
        } else {
            Kernel::Reference
        }
    }

    /// Its name in what the commands print.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Reference => "reference",
            Kernel::Fast => "fast",
        }
    }

    /// (sin q, cos q) as this kernel takes it.
    pub fn sin_cos(self) -> fn(f64) -> (f64, f64) {
        match self {
            Kernel::Reference => f64::sin_cos,
            Kernel::Fast => libm::sincos,
        }
    }

    /// tanh as this kernel takes it.
    pub fn tanh(self) -> fn(f64) -> f64 {
        match self {
            Kernel::Reference => f64::tanh,
            Kernel::Fast => crate::plant::hydraulics::tanh,
        }
    }
}

impl Plant {
    /// A plant at `state`.
    pub fn new(model: Model, state: State, contacts: Contacts) -> Plant {
        let n = model.bodies.len();
        let nv = model.nv();
        Plant {
            ws: Workspace::new(&model),
            model,
            state,
            contacts,
            external: vec![SVec::zeros(); n],
            f_ext: vec![SVec::zeros(); n],
            tau: DVector::zeros(nv),
            acc: DVector::zeros(nv),
            time_s: 0.0,
            implicit_contact_damping: false,
            kernel: Kernel::Reference,
            engine: Engine::Native,
            joint_stops: None,
        }
    }

    /// Integrates with `kind` from now on, MuJoCo on the MJCF of this plant's model and `cfg`
    /// stepping `dt` (s) (an error if this build has no MuJoCo, or the model does not load).
    pub fn use_engine(
        &mut self,
        kind: EngineKind,
        cfg: &PlantConfig,
        dt: f64,
    ) -> Result<(), Error> {
        let _ = (cfg, dt);
        match kind.check_available()? {
            EngineKind::Native => self.engine = Engine::Native,
            #[cfg(feature = "mujoco")]
            EngineKind::Mujoco => {
                let mj = crate::plant::mujoco::MujocoEngine::new(&self.model, cfg, dt)?;
                self.engine = Engine::Mujoco(Box::new(mj));
            }
            // Without the feature `check_available` refused it above.
            #[cfg(not(feature = "mujoco"))]
            EngineKind::Mujoco => {}
        }
        Ok(())
    }

    /// The inertia joint `j`'s torque drives, the rest of the tree free (kg·m²), from the last
    /// step: the articulated inertia D of the native ABA, or MuJoCo's equivalent.
    pub fn joint_inertia(&self, j: usize) -> f64 {
        match &self.engine {
            Engine::Native => self.ws.joint_inertia(j + 1),
            #[cfg(feature = "mujoco")]
            Engine::Mujoco(mj) => mj.joint_inertia(j),
        }
    }

    /// The base's spatial acceleration [α; a] (base frame) of the last step.
    pub fn base_acceleration(&self) -> nalgebra::Vector6<f64> {
        self.acc.fixed_rows::<6>(0).into_owned()
    }

    /// One step of `dt` with joint torques `joint_tau` (N·m, joint order). No allocation.
    /// Returns false (state unchanged) if the dynamics became singular or non-finite.
    pub fn step(&mut self, dt: f64, joint_tau: &[f64]) -> bool {
        self.update_kinematics();
        self.step_prepared(dt, joint_tau)
    }

    /// The kinematics (transforms, velocities, joint sines and cosines) of the current state, in
    /// `ws`.
    pub fn update_kinematics(&mut self) {
        algorithms::kinematics_with(
            &self.model,
            &self.state,
            &mut self.ws,
            true,
            self.kernel.sin_cos(),
        );
    }

    /// [`Plant::step`] when `ws` already holds the current state's kinematics
    /// ([`Plant::update_kinematics`] since the state last changed): saves the pass when the
    /// caller needed them first (pushes, the actuators' linkages).
    pub fn step_prepared(&mut self, dt: f64, joint_tau: &[f64]) -> bool {
        #[cfg(feature = "mujoco")]
        if let Engine::Mujoco(mj) = &mut self.engine {
            let ok = mj.step(
                dt,
                joint_tau,
                &self.external,
                &self.model,
                &self.ws,
                &mut self.state,
                &mut self.acc,
                &mut self.contacts,
            );
            if ok {
                self.time_s += dt;
            }
            return ok;
        }
        self.f_ext.copy_from_slice(&self.external);
        if self.implicit_contact_damping {
            self.contacts
                .apply_implicit(&self.ws, &mut self.f_ext, &self.model, dt);
        } else {
            self.contacts.apply(&self.ws, &mut self.f_ext);
        }
        // Plain slices: nalgebra's iterators over a DVector (skip, zip) cost more than the
        // arithmetic here.
        let tau = self.tau.as_mut_slice();
        tau.fill(0.0);
        for (t, j) in tau.iter_mut().skip(6).zip(joint_tau) {
            *t = *j;
        }
        if let Some(stops) = &self.joint_stops {
            for (i, t) in tau.iter_mut().enumerate().skip(6) {
                let b = i - 5;
                let q = self.state.q[i - 6];
                let qd = self.state.v[i];
                *t += stops.torque(self.model.bodies[b].limits, q, qd, self.ws.joint_inertia(b));
            }
        }
        let aba = match self.kernel {
            Kernel::Reference => algorithms::aba_dense,
            Kernel::Fast => algorithms::aba_prepared,
        };
        if !aba(
            &self.model,
            &self.state,
            &self.tau,
            &self.f_ext,
            &mut self.ws,
            &mut self.acc,
        ) || !self.acc.as_slice().iter().all(|a| a.is_finite())
        {
            return false;
        }
        // Semi-implicit Euler: velocity first, then the configuration with the new velocity.
        self.state.v.axpy(dt, &self.acc, 1.0);
        let v = &self.state.v;
        let w = nalgebra::Vector3::new(v[0], v[1], v[2]);
        let lin = nalgebra::Vector3::new(v[3], v[4], v[5]);
        self.state.base_pos += (self.state.base_rot * lin) * dt;
        self.state.base_rot *= nalgebra::UnitQuaternion::from_scaled_axis(w * dt);
        for (q, qd) in self
            .state
            .q
            .as_mut_slice()
            .iter_mut()
            .zip(v.as_slice().iter().skip(6))
        {
            *q += qd * dt;
        }
        self.time_s += dt;
        true
    }
}
