//! The simulated robot: rigid bodies with foot contacts (from the URDF and `plant.toml`) driven
//! through one hydraulic actuator per joint.

use crate::error::Error;
use crate::plant::config::PlantConfig;
use crate::plant::config::StandGains;
use crate::plant::contact::{ContactPoint, Contacts};
use crate::plant::dynamics::algorithms::{self, State};
use crate::plant::dynamics::spatial::{SVec, svec};
use crate::plant::dynamics::{Model, ModelError};
use crate::plant::hydraulics::{Actuator, HydraulicParams};
use crate::plant::sim::Plant;
use nalgebra::Vector3;
use serde::Deserialize;

/// A push: a world-frame force on a link at a point of it, over a time window (a scenario
/// file's `[[push]]`; the generated pushes of `harness::scenario` convert to it).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushSpec {
    /// Link pushed.
    pub link: String,
    /// Point of application, link frame (m); ignored with `at_com`.
    #[serde(default)]
    pub point_m: [f64; 3],
    /// Apply the force at the link's centre of mass as the robot's description gives it (the
    /// model's, so it follows `--urdf`), not at `point_m`.
    #[serde(default)]
    pub at_com: bool,
    /// Force, world frame (N).
    pub force_n: [f64; 3],
    /// Start (s).
    pub start_s: f64,
    /// Duration (s).
    pub duration_s: f64,
}

impl PushSpec {
    /// This push with an `at_com` point fixed where `model` puts the link's COM: a pusher aiming
    /// at the robot as described, whatever COM error the simulated plant was given.
    pub fn aimed_on(&self, model: &Model) -> PushSpec {
        match model.body_of(&self.link) {
            Some(body) if self.at_com => PushSpec {
                point_m: model.bodies[body].com.into(),
                at_com: false,
                ..self.clone()
            },
            _ => self.clone(),
        }
    }
}

/// How [`Robot::step`] integrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Every force explicit, semi-implicit Euler on the rigid bodies: the reference, run at
    /// 20 kHz.
    Explicit,
    /// The two stiff dampings implicit, everything else as [`Integrator::Explicit`]: the
    /// actuators' seal friction against each joint's articulated inertia of the last step
    /// ([`crate::plant::hydraulics::Actuator::step_trig`]) and the contact dampers against each foot's
    /// inertia ([`crate::plant::contact::Contacts::apply_implicit`]). On a sole's roll they reach
    /// ~1.6e4 and ~1.2e4 1/s, beyond the 1/dt an explicit 10 kHz step follows: there the
    /// contact forces ring at 5 kHz and the corners stick-slip.
    SemiImplicit,
}

impl Integrator {
    /// The integrator a physics rate runs: the reference at 20 kHz and above, the semi-implicit
    /// friction below.
    pub fn for_rate_hz(hz: u64) -> Integrator {
        if hz >= 20_000 {
            Integrator::Explicit
        } else {
            Integrator::SemiImplicit
        }
    }
}

/// An external force as the plant applies it: a [`PushSpec`] resolved to a body of the model, a
/// constant force at a point of it over an interval.
#[derive(Debug, Clone, PartialEq)]
pub struct AppliedForce {
    /// Body index pushed.
    pub body: usize,
    /// Point of application in the body frame (m).
    pub point: Vector3<f64>,
    /// Force in the world frame (N).
    pub force_n: Vector3<f64>,
    /// Start time (s).
    pub start_s: f64,
    /// Duration (s).
    pub duration_s: f64,
}

/// Plant + actuators.
#[derive(Debug, Clone)]
pub struct Robot {
    /// Rigid bodies, contacts, integrator.
    pub plant: Plant,
    /// Per-joint actuator parameters (mounting angle per joint range).
    pub params: Vec<HydraulicParams>,
    /// Per-joint actuator states.
    pub actuators: Vec<Actuator>,
    /// Contact point ranges per foot (left, right) in `plant.contacts.points`; within a foot the
    /// corners are in `plant.toml`'s name order (back_left, back_right, front_left, front_right).
    pub foot_points: [std::ops::Range<usize>; 2],
    /// Pushes to apply (any number, may overlap).
    pub pushes: Vec<AppliedForce>,
    /// Impulse applied by the pushes so far, world frame (N·s).
    pub applied_impulse_ns: Vector3<f64>,
    /// Gains of [`Robot::pd_stand`] (`plant.toml` `[pd_stand]`).
    pub stand_gains: StandGains,
    tau: Vec<f64>,
}

impl Robot {
    /// Builds the robot from a URDF and the plant configuration, in the nominal pose with its soles
    /// at z = 0.
    pub fn new(urdf: &str, cfg: &PlantConfig) -> Result<Robot, ModelError> {
        let model = Model::from_urdf_str(urdf)?;
        let mut points = Vec::new();
        let mut ranges = Vec::new();
        for link in [&cfg.feet.left, &cfg.feet.right] {
            let body = model.body_of(link).ok_or_else(|| {
                ModelError(format!(
                    "plant config: foot link `{link}` is not in the URDF"
                ))
            })?;
            let start = points.len();
            for c in cfg.feet.corners.values() {
                points.push(ContactPoint {
                    body,
                    point: Vector3::new(c[0], c[1], c[2]),
                });
            }
            ranges.push(start..points.len());
        }
        let params: Vec<HydraulicParams> = model
            .bodies
            .iter()
            .skip(1)
            .map(|b| cfg.hydraulics.for_joint(b.limits))
            .collect();
        let mut actuators: Vec<Actuator> = params.iter().map(Actuator::new).collect();
        let n = model.n_joints();
        let mut state = State::zero(&model, Vector3::zeros());
        let names = model.joint_names();
        for (name, angle) in &cfg.nominal_pose {
            let j = names.iter().position(|n| n == name).ok_or_else(|| {
                ModelError(format!(
                    "plant config: nominal_pose names unknown joint `{name}`"
                ))
            })?;
            state.q[j] = *angle;
        }
        // Put the lowest corner on the ground.
        let mut ws = algorithms::Workspace::new(&model);
        algorithms::kinematics(&model, &state, &mut ws, false);
        let lowest = points
            .iter()
            .map(|p| (ws.x_world[p.body].e.transpose() * p.point + ws.x_world[p.body].r).z)
            .fold(f64::INFINITY, f64::min);
        state.base_pos.z = -lowest;
        for ((a, p), q) in actuators.iter_mut().zip(&params).zip(state.q.iter()) {
            a.moment_arm_m = p.moment_arm(*q);
        }
        let [left, right]: [std::ops::Range<usize>; 2] = ranges
            .try_into()
            .map_err(|_| ModelError("two feet expected".into()))?;
        let mut plant = Plant::new(model, state, Contacts::new(points, cfg.contact));
        plant.joint_stops = Some(cfg.joint_stops);
        Ok(Robot {
            plant,
            params,
            actuators,
            foot_points: [left, right],
            pushes: Vec::new(),
            applied_impulse_ns: Vector3::zeros(),
            stand_gains: cfg.pd_stand,
            tau: vec![0.0; n],
        })
    }

    /// One step: every actuator advanced with its valve command (normalised, clamped to ±1),
    /// then the rigid bodies. Returns false if the dynamics failed (state unchanged).
    pub fn step(&mut self, dt: f64, valve: &[f64]) -> bool {
        // Pushes active over this step (judged at mid-step, so a push lasts a whole number of
        // steps), as body-frame wrenches at the current configuration.
        let t = self.plant.time_s + 0.5 * dt;
        self.plant
            .external
            .iter_mut()
            .for_each(|w| *w = SVec::zeros());
        let active = |p: &AppliedForce| t >= p.start_s && t < p.start_s + p.duration_s;
        // One kinematics pass serves the pushes, the actuators' linkages and the dynamics.
        self.plant.update_kinematics();
        for push in &self.pushes {
            if active(push) {
                let x = &self.plant.ws.x_world[push.body];
                let fb = x.e * push.force_n;
                self.plant.external[push.body] += svec(&push.point.cross(&fb), &fb);
                self.applied_impulse_ns += push.force_n * dt;
            }
        }
        let s = &self.plant.state;
        let ws = &self.plant.ws;
        let trig = &ws.joint_trig;
        let implicit = self.integrator() == Integrator::SemiImplicit;
        let tanh = self.plant.kernel.tanh();
        for (j, ((a, p), t)) in self
            .actuators
            .iter_mut()
            .zip(&self.params)
            .zip(self.tau.iter_mut())
            .enumerate()
        {
            let u = valve.get(j).copied().unwrap_or(0.0);
            let inertia = implicit.then(|| self.plant.joint_inertia(j));
            *t = a.step_trig(p, dt, u, trig[j + 1], s.v[6 + j], inertia, tanh);
        }
        self.plant.step_prepared(dt, &self.tau)
    }

    /// How a step integrates (from [`Robot::new`]: the reference, [`Integrator::Explicit`]). The
    /// plant's `implicit_contact_damping` is the one state: the actuators follow it.
    pub fn integrator(&self) -> Integrator {
        if self.plant.implicit_contact_damping {
            Integrator::SemiImplicit
        } else {
            Integrator::Explicit
        }
    }

    /// Sets how a step integrates.
    pub fn set_integrator(&mut self, i: Integrator) {
        self.plant.implicit_contact_damping = i == Integrator::SemiImplicit;
    }

    /// Adds a push given by link name (world-frame force).
    pub fn add_push(&mut self, p: &PushSpec) -> Result<(), Error> {
        let body = self
            .plant
            .model
            .body_of(&p.link)
            .ok_or_else(|| Error::invalid("push", format!("on unknown link `{}`", p.link)))?;
        self.pushes.push(AppliedForce {
            body,
            point: if p.at_com {
                self.plant.model.bodies[body].com
            } else {
                Vector3::from(p.point_m)
            },
            force_n: Vector3::from(p.force_n),
            start_s: p.start_s,
            duration_s: p.duration_s,
        });
        Ok(())
    }

    /// The ground's centre of pressure (x, y) over both feet (NaN below 1 N of total load) and
    /// each foot's normal load (left, right) (N), from the last step's contact forces.
    pub fn ground_cop(&self) -> ([f64; 2], [f64; 2]) {
        let c = &self.plant.contacts;
        let mut fz = [0.0; 2];
        let mut m = [0.0; 2];
        for (side, r) in self.foot_points.iter().enumerate() {
            for k in r.clone() {
                let (f, x) = (c.force[k], c.position[k]);
                fz[side] += f.z;
                m[0] += x.x * f.z;
                m[1] += x.y * f.z;
            }
        }
        let total = fz[0] + fz[1];
        let cop = if total > 1.0 {
            [m[0] / total, m[1] / total]
        } else {
            [f64::NAN; 2]
        };
        (cop, fz)
    }

    /// The sum of the pushes active at the plant's current time (world, N).
    pub fn active_push_force(&self) -> Vector3<f64> {
        let t = self.plant.time_s;
        self.pushes
            .iter()
            .filter(|p| t >= p.start_s && t < p.start_s + p.duration_s)
            .map(|p| p.force_n)
            .sum()
    }

    /// Every body's origin in the world from the last kinematics pass (for the animation).
    pub fn body_origins(&self) -> Vec<[f64; 3]> {
        self.plant
            .ws
            .x_world
            .iter()
            .map(|x| [x.r.x, x.r.y, x.r.z])
            .collect()
    }

    /// Model joint index of each HAL joint (`hal::JOINT_NAMES` order), or the missing name.
    pub fn hal_joint_map(&self) -> Result<[usize; hal::N_JOINTS], Error> {
        let names = self.plant.model.joint_names();
        let mut map = [0usize; hal::N_JOINTS];
        for (m, h) in map.iter_mut().zip(hal::JOINT_NAMES) {
            *m = names.iter().position(|n| *n == h).ok_or_else(|| {
                Error::invalid("robot model", format!("no joint `{h}` the HAL expects"))
            })?;
        }
        Ok(map)
    }

    /// The plant-validation controller (no balance control): a joint PD about `q0` realised
    /// through each actuator's load loop, valve = K_u (τ_PD / r(q) − F_load), written to `valve`
    /// (model joint order), with r(q) the moment arm of the actuator's last step (what a joint
    /// controller has from the last sample). Gains: [`Robot::stand_gains`].
    pub fn pd_stand(&self, q0: &[f64], valve: &mut [f64]) {
        let StandGains {
            kp_nm_per_rad: kp,
            kd_nms_per_rad: kd,
            ku_per_n: ku,
        } = self.stand_gains;
        let s = &self.plant.state;
        for (j, v) in valve.iter_mut().enumerate() {
            let tau = kp * (q0[j] - s.q[j]) - kd * s.v[6 + j];
            let a = &self.actuators[j];
            *v = ku * (tau / a.moment_arm_m - a.force_n);
        }
    }

    /// The nominal pose's joint angles.
    pub fn nominal(&self, cfg: &PlantConfig) -> Vec<f64> {
        let names = self.plant.model.joint_names();
        names
            .iter()
            .map(|n| cfg.nominal_pose.get(*n).copied().unwrap_or(0.0))
            .collect()
    }

    /// Whole-body COM (world).
    pub fn com(&mut self) -> Vector3<f64> {
        algorithms::center_of_mass(&self.plant.model, &self.plant.state, &mut self.plant.ws)
    }

    /// Total ground force on each foot (left, right), world, from the last step (N).
    pub fn foot_forces(&self) -> [Vector3<f64>; 2] {
        self.foot_points.clone().map(|r| {
            r.map(|k| self.plant.contacts.force[k])
                .fold(Vector3::zeros(), |a, b| a + b)
        })
    }

    /// Height of each foot's lowest contact point (left, right), world, from the last step: on a
    /// flat foot the sole's height, on a tilted one its heel's or toe's.
    pub fn feet_lowest_z(&self) -> [f64; 2] {
        self.foot_points.clone().map(|r| {
            r.map(|k| self.plant.contacts.position[k].z)
                .fold(f64::INFINITY, f64::min)
        })
    }

    /// Each foot's yaw (left, right), world (rad): the heading of its toe corners' midpoint seen
    /// from its heel corners' (corners in `plant.toml`'s order: back left, back right, front
    /// left, front right).
    pub fn feet_yaw(&self) -> [f64; 2] {
        self.foot_points.clone().map(|r| {
            let p = &self.plant.contacts.position[r];
            if p.len() < 4 {
                return f64::NAN;
            }
            let d = (p[2] + p[3]) - (p[0] + p[1]);
            d.y.atan2(d.x)
        })
    }

    /// Mean position of each foot's contact points (left, right), world, from the last step.
    pub fn feet(&self) -> [Vector3<f64>; 2] {
        self.foot_points.clone().map(|r| {
            let n = r.len() as f64;
            r.map(|k| self.plant.contacts.position[k])
                .fold(Vector3::zeros(), |a, b| a + b)
                / n
        })
    }
}
