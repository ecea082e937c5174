//! `host-sim run --scenario FILE`: a TOML description of a simulation run.
//!
//! ```toml
//! duration_s = 3.0
//! physics_hz = 20000          # ≥ 20 kHz
//! controller = "pd-stand"     # the joint PD through the actuators' load loop (no balance yet)
//! [[push]]
//! link = "pelvis"
//! point_m = [-0.11, 0.0, 0.05] # in the link frame (or at_com = true: the link's COM)
//! force_n = [100.0, 0.0, 0.0]  # world frame
//! start_s = 1.0
//! duration_s = 0.1
//! ```

use crate::error::Error;
use serde::{Deserialize, Serialize};

pub use crate::plant::robot::PushSpec;

/// Where a generated push lands: the pelvis origin, or the torso's COM (0.43 m above the
/// pelvis in the nominal pose, with the arms and head lumped into the torso).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PushPoint {
    /// The pelvis origin (the paper's pushes; `sweep fig14`'s default).
    #[default]
    Pelvis,
    /// The torso's COM.
    Torso,
}

impl PushPoint {
    /// Its name in outputs: "pelvis" or "torso's COM".
    pub fn name(self) -> &'static str {
        match self {
            PushPoint::Pelvis => "pelvis",
            PushPoint::Torso => "torso's COM",
        }
    }

    /// The link pushed and the point on it (link frame, m); `None`: the link's COM, from the
    /// robot's description.
    pub fn link_and_point(self) -> (&'static str, Option<[f64; 3]>) {
        match self {
            PushPoint::Pelvis => ("pelvis", Some([0.0, 0.0, 0.0])),
            PushPoint::Torso => ("torso", None),
        }
    }
}

/// A push, as every closed-loop run, sweep and campaign gives it: an impulse applied as a
/// constant horizontal force of `impulse_ns / duration_s` at `point` from `start_s` (the
/// scenario file's lower-level form is [`PushSpec`], a force on any link).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Push {
    /// Impulse (N·s).
    pub impulse_ns: f64,
    /// Horizontal direction (deg): 0 = forward (from behind), 90 = toward the robot's left,
    /// 180 = backward, −90 = toward its right.
    pub heading_deg: f64,
    /// Duration (s).
    pub duration_s: f64,
    /// Start (s).
    pub start_s: f64,
    /// Where it lands.
    #[serde(default)]
    pub point: PushPoint,
}

impl Default for Push {
    /// No push yet: forward at the pelvis, 1 s into the run, over 0.1 s (the paper's pushes).
    fn default() -> Self {
        Push {
            impulse_ns: 0.0,
            heading_deg: 0.0,
            duration_s: 0.1,
            start_s: 1.0,
            point: PushPoint::Pelvis,
        }
    }
}

impl Push {
    /// A forward push of `impulse_ns` at the pelvis over 0.1 s from 1 s ([`Push::default`]).
    pub fn forward(impulse_ns: f64) -> Push {
        Push {
            impulse_ns,
            ..Push::default()
        }
    }

    /// The same push from `heading_deg`.
    pub fn toward(self, heading_deg: f64) -> Push {
        Push {
            heading_deg,
            ..self
        }
    }
}

impl From<Push> for PushSpec {
    fn from(i: Push) -> PushSpec {
        let f = i.impulse_ns / i.duration_s;
        let (link, point) = i.point.link_and_point();
        let heading_rad = i.heading_deg.to_radians();
        PushSpec {
            link: link.into(),
            point_m: point.unwrap_or([0.0; 3]),
            at_com: point.is_none(),
            force_n: [f * heading_rad.cos(), f * heading_rad.sin(), 0.0],
            start_s: i.start_s,
            duration_s: i.duration_s,
        }
    }
}

impl PushSpec {
    /// A forward push of `impulse_ns` at the pelvis over 0.1 s from 1 s ([`Push::forward`]).
    pub fn forward(impulse_ns: f64) -> PushSpec {
        Push::forward(impulse_ns).into()
    }
}

/// A scenario.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Simulated time (s).
    pub duration_s: f64,
    /// Physics rate (Hz), at least 20 kHz.
    #[serde(default = "default_hz")]
    pub physics_hz: f64,
    /// The controller: only "pd-stand" exists until the balance controller lands.
    #[serde(default = "default_controller")]
    pub controller: String,
    /// Pushes.
    #[serde(default, rename = "push")]
    pub pushes: Vec<PushSpec>,
}

fn default_hz() -> f64 {
    20_000.0
}

fn default_controller() -> String {
    "pd-stand".into()
}

impl Scenario {
    /// Parses and checks a scenario; errors name the file, the line (from the TOML parser) and
    /// the problem.
    pub fn from_toml(text: &str, file: &str) -> Result<Scenario, Error> {
        let s: Scenario = toml::from_str(text).map_err(Error::parse(file))?;
        let bad = |why: String| Err(Error::invalid(file, why));
        if !(s.duration_s > 0.0 && s.duration_s <= 600.0) {
            return bad(format!(
                "duration_s must be in (0, 600] s, got {}",
                s.duration_s
            ));
        }
        if !(s.physics_hz >= 20_000.0 && s.physics_hz <= 200_000.0) {
            return bad(format!(
                "physics_hz must be in [20000, 200000] (contact and hydraulics need ≥ 20 kHz), got {}",
                s.physics_hz
            ));
        }
        if s.controller != "pd-stand" {
            return bad(format!(
                "controller `{}` is unknown (available: pd-stand)",
                s.controller
            ));
        }
        for (i, p) in s.pushes.iter().enumerate() {
            let finite = p
                .point_m
                .iter()
                .chain(&p.force_n)
                .chain([&p.start_s, &p.duration_s])
                .all(|v| v.is_finite());
            if !finite || p.duration_s <= 0.0 || p.start_s < 0.0 {
                return bad(format!(
                    "push {} needs finite values, start_s ≥ 0 and duration_s > 0",
                    i + 1
                ));
            }
        }
        Ok(s)
    }
}
