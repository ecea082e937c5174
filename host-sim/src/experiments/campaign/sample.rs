//! Run k's values, drawn from its own generator (campaign seed, stream k), and the perturbed
//! robot description and plant configuration they give.

use super::spec::{Range, Spec};
use crate::error::Error;
use crate::harness::scenario::{Push, PushPoint};
use crate::plant::config::PlantConfig;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The generator of run `k` of a campaign seeded `seed`: ChaCha8 (as the sensor noise), one
/// stream per run.
pub(crate) fn run_rng(seed: u64, k: usize) -> ChaCha8Rng {
    let mut g = ChaCha8Rng::seed_from_u64(seed);
    g.set_stream(k as u64);
    g
}

/// Uniform in `[lo, hi]`; drawn even for a constant, so adding a range to a spec moves no other
/// draw.
pub(crate) fn in_range(g: &mut ChaCha8Rng, [lo, hi]: Range) -> f64 {
    let u: f64 = g.random();
    if hi > lo { lo + (hi - lo) * u } else { lo }
}

/// One link's sampled departure from the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkError {
    /// Mass (and inertia) factor.
    pub mass: f64,
    /// Further inertia factor.
    pub inertia: f64,
    /// COM offset in the link frame (m).
    pub com_offset_m: [f64; 3],
}

/// Everything sampled for one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// The push (its fields at the top level of the record: `impulse_ns`, `heading_deg`,
    /// `duration_s`, `start_s`, `point`).
    #[serde(flatten)]
    pub push: Push,
    /// Plant mass scale.
    pub plant_mass_scale: f64,
    /// Sensor noise factor.
    pub sensor_noise_scale: f64,
    /// Sensor delay (s).
    pub sensor_delay_s: f64,
    /// Command delay (s).
    pub command_delay_s: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Contact stiffness factor.
    pub contact_stiffness_scale: f64,
    /// Sensor-noise seed.
    pub sensor_seed: u64,
    /// Per-link errors, by URDF link name (links with mass only).
    pub links: BTreeMap<String, LinkError>,
    /// Delay of the balance commands to the joint servos (s).
    #[serde(default)]
    pub balance_command_delay_s: f64,
    /// Valve null bias per HAL joint (fraction of full opening).
    #[serde(default)]
    pub valve_bias: [f64; hal::N_JOINTS],
    /// Whole-body COM height error of the plant against the model (m).
    #[serde(default)]
    pub com_height_error_m: f64,
    /// Floor step under a landing foot (m).
    #[serde(default)]
    pub floor_step_m: f64,
    /// The second push, if any (at the pelvis).
    #[serde(default)]
    pub second_push: Option<Push>,
}

/// The URDF's links that have mass, in file order.
pub(crate) fn massive_links(urdf: &str) -> Result<Vec<String>, Error> {
    let robot = urdf_rs::read_from_string(urdf).map_err(Error::parse("URDF"))?;
    Ok(robot
        .links
        .iter()
        .filter(|l| l.inertial.mass.value > 0.0)
        .map(|l| l.name.clone())
        .collect())
}

/// Run `k`'s values (`links`: the URDF's links with mass).
pub fn sample(spec: &Spec, k: usize, links: &[String]) -> Params {
    let mut g = run_rng(spec.seed, k);
    let (p, m) = (&spec.push, &spec.model);
    let spread = |g: &mut ChaCha8Rng, s: f64| in_range(g, [1.0 - s, 1.0 + s]);
    // Fields are drawn in the order written (a struct literal evaluates in source order; the push
    // point and the second push after it); the ones after `links` came later, so a spec without
    // them gives the same runs as before.
    let (impulse_ns, heading_deg, duration_s, start_s) = (
        in_range(&mut g, p.impulse_ns),
        in_range(&mut g, p.heading_deg),
        in_range(&mut g, p.duration_s),
        in_range(&mut g, p.start_s),
    );
    let mut params = Params {
        push: Push {
            impulse_ns,
            heading_deg,
            duration_s,
            start_s,
            point: PushPoint::Pelvis,
        },
        plant_mass_scale: in_range(&mut g, m.plant_mass_scale),
        sensor_noise_scale: in_range(&mut g, m.sensor_noise_scale),
        sensor_delay_s: in_range(&mut g, m.sensor_delay_s),
        command_delay_s: in_range(&mut g, m.command_delay_s),
        friction: in_range(&mut g, m.friction),
        contact_stiffness_scale: in_range(&mut g, m.contact_stiffness_scale),
        sensor_seed: g.random(),
        links: links
            .iter()
            .map(|name| {
                let e = LinkError {
                    mass: spread(&mut g, m.link_mass_spread),
                    inertia: spread(&mut g, m.link_inertia_spread),
                    com_offset_m: [0; 3]
                        .map(|_| in_range(&mut g, [-m.link_com_offset_m, m.link_com_offset_m])),
                };
                (name.clone(), e)
            })
            .collect(),
        balance_command_delay_s: in_range(&mut g, m.balance_command_delay_s),
        valve_bias: [(); hal::N_JOINTS].map(|_| in_range(&mut g, [-m.valve_bias, m.valve_bias])),
        com_height_error_m: in_range(&mut g, m.com_height_error_m),
        floor_step_m: in_range(&mut g, m.floor_step_m),
        second_push: None,
    };
    if g.random::<f64>() < p.torso_fraction {
        params.push.point = PushPoint::Torso;
    }
    params.second_push = spec.second_push.as_ref().map(|s| {
        let (impulse_ns, heading_deg, duration_s) = (
            in_range(&mut g, s.impulse_ns),
            in_range(&mut g, s.heading_deg),
            in_range(&mut g, s.duration_s),
        );
        Push {
            impulse_ns,
            heading_deg,
            duration_s,
            start_s: start_s + in_range(&mut g, s.delay_s),
            point: PushPoint::Pelvis,
        }
    });
    params
}

/// The link whose COM carries the whole-body COM height error.
pub(crate) const TORSO: &str = "torso";

/// The URDF with each link's sampled error applied, and the torso's COM raised by
/// `com_height_error_m` × total mass / torso mass.
pub(crate) fn perturbed_urdf(
    urdf: &str,
    links: &BTreeMap<String, LinkError>,
    com_height_error_m: f64,
) -> Result<String, Error> {
    let mut robot = urdf_rs::read_from_string(urdf).map_err(Error::parse("URDF"))?;
    if com_height_error_m != 0.0 {
        let total: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
        let torso = robot
            .links
            .iter_mut()
            .find(|l| l.name == TORSO)
            .ok_or_else(|| {
                Error::invalid(
                    "campaign spec",
                    format!("a COM height error needs a link `{TORSO}` in the URDF"),
                )
            })?;
        let m = torso.inertial.mass.value.max(1e-9);
        // Raised before the per-link errors scale the masses: the error is against the model.
        torso.inertial.origin.xyz.0[2] += com_height_error_m * total / m;
    }
    for l in &mut robot.links {
        let Some(e) = links.get(&l.name) else {
            continue;
        };
        let i = &mut l.inertial;
        i.mass.value *= e.mass;
        let s = e.mass * e.inertia;
        for v in [
            &mut i.inertia.ixx,
            &mut i.inertia.ixy,
            &mut i.inertia.ixz,
            &mut i.inertia.iyy,
            &mut i.inertia.iyz,
            &mut i.inertia.izz,
        ] {
            *v *= s;
        }
        for (x, d) in i.origin.xyz.0.iter_mut().zip(e.com_offset_m) {
            *x += d;
        }
    }
    urdf_rs::write_to_string(&robot).map_err(Error::parse("URDF (writing)"))
}

/// The plant configuration of one run.
pub(crate) fn perturbed_config(base: &PlantConfig, p: &Params) -> PlantConfig {
    let mut c = base.clone();
    c.contact.friction = p.friction;
    c.contact.normal_stiffness_npm *= p.contact_stiffness_scale;
    c.contact.tangential_stiffness_npm *= p.contact_stiffness_scale;
    // MuJoCo's contact stiffness goes as 1/time constant².
    c.mujoco.contact_timeconst_s /= p.contact_stiffness_scale.sqrt();
    let s = &mut c.sensors;
    s.seed = p.sensor_seed;
    s.delay_s = p.sensor_delay_s;
    for v in [
        &mut s.pot_noise_rad,
        &mut s.load_noise_n,
        &mut s.imu_orientation_noise_rad,
        &mut s.gyro_noise_rps,
        &mut s.accel_noise_mps2,
        &mut s.ft_force_noise_n,
        &mut s.ft_torque_noise_nm,
    ] {
        *v *= p.sensor_noise_scale;
    }
    c.hal.command_delay_s = p.command_delay_s;
    c
}
