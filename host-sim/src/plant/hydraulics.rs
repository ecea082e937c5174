//! Valve-controlled hydraulic actuators, one per joint (Merritt, *Hydraulic Control Systems*;
//! the HyQ model of Boaventura et al.).
//!
//! * Servo valve spool, normalised x_v ∈ [−1, 1]: ẍ_v = ω_v²(u − x_v) − 2ζω_v ẋ_v.
//! * Orifice flows, Q = K_v x_v √Δp (regularised near Δp = 0): x_v > 0 connects supply → A and
//!   B → return, x_v < 0 the opposite.
//! * Isolation (load-holding) valves between the servo valve and the cylinder: closed, both
//!   orifice flows are zero, so the sealed chambers hold the piston (their oil's compliance and
//!   the cross-piston leakage are what lets it move).
//! * Chamber pressures: ṗ_A = β/V_A (Q_A − A_A ẋ − Q_leak), ṗ_B = β/V_B (Q_B + A_B ẋ + Q_leak),
//!   clamped to [0, 1.2 p_supply] (cavitation and relief).
//! * Piston force F = p_A A_A − p_B A_B − friction(ẋ); the load cell reads F.
//! * Linkage: the cylinder spans a triangle with sides a (parent), b (child) at angle θ₀ + q, so
//!   its length is L(q) = √(a² + b² − 2ab cos(θ₀ + q)), the moment arm r(q) = dL/dq =
//!   ab sin(θ₀ + q)/L, the piston velocity ẋ = r q̇ and the joint torque τ = r F.
//!
//! The cylinders have no end stops of their own (the chamber volumes are floored at a tenth of the
//! dead volume); the joints' end stops are the plant's ([`JointStops`]).

pub use crate::plant::config::{HydraulicParams, JointStops};

impl JointStops {
    /// The stop's torque on a joint at `q` moving at `qd` with range `limits` (lower, upper) and
    /// articulated inertia `inertia` (N·m): 0 inside the range (or with an infinite end), past
    /// an end −k·p − d·q̇ towards the range, never pulling into the stop.
    pub fn torque(&self, limits: (f64, f64), q: f64, qd: f64, inertia: f64) -> f64 {
        let k = self.stiffness_nm_per_rad;
        let d = if inertia > 0.0 && inertia.is_finite() {
            2.0 * self.damping_ratio * (k * inertia).sqrt()
        } else {
            0.0
        };
        let (lo, hi) = limits;
        if q > hi {
            (-k * (q - hi) - d * qd).min(0.0)
        } else if q < lo {
            (k * (lo - q) - d * qd).max(0.0)
        } else {
            0.0
        }
    }
}

impl HydraulicParams {
    /// Valve flow gain K_v (m³/s/√Pa).
    pub fn flow_gain(&self) -> f64 {
        self.valve_rated_flow_m3ps / self.valve_rated_drop_pa.sqrt()
    }

    /// Cylinder length L(q) (m).
    pub fn length(&self, q: f64) -> f64 {
        self.linkage((self.mount_angle_rad + q).sin_cos()).0
    }

    /// Moment arm r(q) = dL/dq (m).
    pub fn moment_arm(&self, q: f64) -> f64 {
        self.linkage((self.mount_angle_rad + q).sin_cos()).1
    }

    /// Cylinder length and moment arm (L, r) (m) at the arms' angle θ₀ + q given by its
    /// (sin, cos): L = √(a² + b² − 2ab cos), r = ab sin / L.
    pub fn linkage(&self, (sin, cos): (f64, f64)) -> (f64, f64) {
        let (a, b) = (self.mount_parent_m, self.mount_child_m);
        let l = (a * a + b * b - 2.0 * a * b * cos).sqrt();
        (l, a * b * sin / l)
    }

    /// These parameters with the mounting angle chosen for a joint of range `limits`: the arms
    /// are perpendicular at mid-range (θ₀ = π/2 − q_mid), so the moment arm is largest there and
    /// stays positive over the whole range. An unlimited joint keeps `mount_angle_rad`.
    pub fn for_joint(&self, limits: (f64, f64)) -> HydraulicParams {
        let (lo, hi) = limits;
        let mount_angle_rad = if lo.is_finite() && hi.is_finite() {
            std::f64::consts::FRAC_PI_2 - 0.5 * (lo + hi)
        } else {
            self.mount_angle_rad
        };
        HydraulicParams {
            mount_angle_rad,
            ..*self
        }
    }

    /// Stall torque at q with the valve fully open (N·m): r(q)·(p_s A_A − p_r A_B).
    pub fn stall_torque(&self, q: f64) -> f64 {
        self.moment_arm(q) * (self.supply_pa * self.area_cap_m2 - self.return_pa * self.area_rod_m2)
    }
}

/// tanh x as 1 − 2/(e^{2|x|} + 1) with x's sign: one `exp` (libm's `tanh` goes through
/// `expm1`, about twice the cost, and was the largest single call of a plant step), within
/// 3e-16 of it absolutely (tested), which is what the friction force F_c·tanh needs.
pub fn tanh(x: f64) -> f64 {
    (1.0 - 2.0 / ((2.0 * x.abs()).exp() + 1.0)).copysign(x)
}

/// Velocity over which the seal's Coulomb friction is smoothed, F_c tanh(ẋ/v₀) (m/s).
pub const FRICTION_SMOOTHING_MPS: f64 = 1e-3;

/// The state of one actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    /// Spool position (normalised).
    pub spool: f64,
    /// Spool velocity (1/s).
    pub spool_rate: f64,
    /// Cap-side pressure (Pa).
    pub p_a: f64,
    /// Rod-side pressure (Pa).
    pub p_b: f64,
    /// Last piston force (N), what the load cell reads.
    pub force_n: f64,
    /// Moment arm r(q) at the last step's joint angle (m).
    pub moment_arm_m: f64,
    /// Cylinder length at q = 0 (m; constant, kept so a step computes one sine and cosine).
    length0_m: f64,
    /// Valve flow gain K_v (m³/s/√Pa; constant).
    flow_gain: f64,
    /// (sin θ₀, cos θ₀) of the mounting angle (constant).
    mount_trig: (f64, f64),
    /// Whether the isolation valves are closed (no flow through the servo valve).
    pub isolated: bool,
}

impl Actuator {
    /// At rest with both chambers at the pressures that balance a zero load.
    pub fn new(p: &HydraulicParams) -> Actuator {
        let p_b = 0.5 * (p.supply_pa + p.return_pa);
        let p_a = p_b * p.area_rod_m2 / p.area_cap_m2;
        Actuator {
            spool: 0.0,
            spool_rate: 0.0,
            p_a,
            p_b,
            force_n: 0.0,
            moment_arm_m: p.moment_arm(0.0),
            length0_m: p.length(0.0),
            flow_gain: p.flow_gain(),
            mount_trig: p.mount_angle_rad.sin_cos(),
            isolated: false,
        }
    }

    /// Advances by `dt` with valve command `u` ∈ [−1, 1] (clamped), joint angle `q` and rate
    /// `qd`; returns the joint torque τ = r(q) F.
    pub fn step(&mut self, p: &HydraulicParams, dt: f64, u: f64, q: f64, qd: f64) -> f64 {
        self.step_trig(p, dt, u, q.sin_cos(), qd, None, f64::tanh)
    }

    /// [`Actuator::step`] from the joint angle's (sin q, cos q), e.g. those of the kinematics pass.
    ///
    /// `joint_inertia`: `None` takes the seal friction explicitly (the reference). `Some(m)`, the
    /// inertia m (kg·m²) the joint's torque drives, takes it semi-implicitly: the friction
    /// f(ẋ) = F_c tanh(ẋ/v₀) + b ẋ is scaled by 1/(1 + dt r² f′(ẋ)/m), what implicit Euler gives
    /// a linear damper of slope f′ on that inertia (so the scaled force never overshoots zero
    /// velocity in a step, at any dt). Near rest the smoothed Coulomb slope F_c/v₀ = 3e4 N·s/m
    /// drives a foot at ~1e4 1/s, beyond what an explicit 10 kHz step follows without ringing;
    /// sliding (|ẋ| ≫ v₀, f′ → b) leaves the force almost unchanged. `tanh` is the plant
    /// kernel's ([`crate::plant::sim::Kernel::tanh`]).
    #[allow(clippy::too_many_arguments)]
    pub fn step_trig(
        &mut self,
        p: &HydraulicParams,
        dt: f64,
        u: f64,
        (sin_q, cos_q): (f64, f64),
        qd: f64,
        joint_inertia: Option<f64>,
        tanh: fn(f64) -> f64,
    ) -> f64 {
        let u = if u.is_finite() {
            u.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let w = 2.0 * std::f64::consts::PI * p.valve_hz;
        // Spool: semi-implicit Euler, then the travel limits.
        self.spool_rate +=
            dt * (w * w * (u - self.spool) - 2.0 * p.valve_damping * w * self.spool_rate);
        self.spool += dt * self.spool_rate;
        if self.spool.abs() > 1.0 {
            self.spool = self.spool.clamp(-1.0, 1.0);
            self.spool_rate = 0.0;
        }
        let kv = self.flow_gain;
        let root = |dp: f64| dp / (dp.abs() + p.sqrt_regularisation_pa).sqrt();
        let xv = self.spool;
        let (q_a, q_b) = if self.isolated {
            (0.0, 0.0)
        } else if xv >= 0.0 {
            (
                kv * xv * root(p.supply_pa - self.p_a),
                -kv * xv * root(self.p_b - p.return_pa),
            )
        } else {
            (
                kv * xv * root(self.p_a - p.return_pa),
                -kv * xv * root(p.supply_pa - self.p_b),
            )
        };
        // The linkage at θ₀ + q, its sine and cosine by the angle sum.
        let (s0, c0) = self.mount_trig;
        let (length, r) = p.linkage((s0 * cos_q + c0 * sin_q, c0 * cos_q - s0 * sin_q));
        self.moment_arm_m = r;
        let xd = r * qd;
        let s = length - self.length0_m;
        let floor = 0.1 * p.dead_volume_m3;
        let v_a = (p.dead_volume_m3 + p.area_cap_m2 * (0.5 * p.stroke_m + s)).max(floor);
        let v_b = (p.dead_volume_m3 + p.area_rod_m2 * (0.5 * p.stroke_m - s)).max(floor);
        let leak = p.leakage_m3pspa * (self.p_a - self.p_b);
        let max_p = 1.2 * p.supply_pa;
        self.p_a = (self.p_a + dt * p.bulk_modulus_pa / v_a * (q_a - p.area_cap_m2 * xd - leak))
            .clamp(0.0, max_p);
        self.p_b = (self.p_b + dt * p.bulk_modulus_pa / v_b * (q_b + p.area_rod_m2 * xd + leak))
            .clamp(0.0, max_p);
        let v0 = FRICTION_SMOOTHING_MPS;
        let t = tanh(xd / v0);
        let mut friction = p.coulomb_friction_n * t + p.viscous_friction_nspm * xd;
        if let Some(m) = joint_inertia.filter(|m| *m > 0.0 && m.is_finite()) {
            let slope = p.coulomb_friction_n / v0 * (1.0 - t * t) + p.viscous_friction_nspm;
            friction /= 1.0 + dt * r * r * slope / m;
        }
        self.force_n = self.p_a * p.area_cap_m2 - self.p_b * p.area_rod_m2 - friction;
        r * self.force_n
    }
}
