//! `run.mcap`: a closed-loop run as an MCAP file in the Foxglove conventions, so it opens in
//! Foxglove (or any MCAP tool) and the robot moves in its 3-D panel.
//!
//! JSON-encoded messages with JSON-schema schemas, at [`MCAP_HZ`] (every fourth 400 Hz sample of
//! the run log; the same samples as `run.csv`'s rows 0, 4, 8, …), log time = simulated time:
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/robot_description` | `std_msgs/String` | the simulated robot's URDF, once at t = 0 (also an attachment) |
//! | `/tf` | `foxglove.FrameTransforms` | every link's pose in `world` (true state, from the joint angles and the pelvis pose) |
//! | `/joint_states` | `sensor_msgs/JointState` | the 15 joints' true angles and rates, HAL order and names |
//! | `/markers` | `foxglove.SceneUpdate` | the robot as a stick figure with its feet, the true COM and COP, the controller's capture point, COM reference, footstep target and recorded feet, the plan in force (its COP over the horizon; not over the PIL link, which does not carry it), and the push force as an arrow |
//! | `/controller` | `host_sim.Controller` | phase (name and number), plans, steps, safe mode, whether the plan was optimal |
//!
//! Foxglove's built-in schemas are written out only as far as the fields used here.

use crate::error::Error;
use crate::output::log::Sample;
use crate::plant::dynamics::algorithms::{self, State};
use crate::plant::dynamics::{Model, Workspace};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::Path;

/// Message rate of `run.mcap` (Hz): every fourth sample of the 400 Hz log.
pub const MCAP_HZ: f64 = 100.0;

/// Samples of the 400 Hz log per MCAP message.
pub const DECIMATION: usize = 4;

/// Sole box drawn for each foot (m): the sole of `plant.toml`'s contact corners (the firmware's
/// `FOOT_LENGTH_M` × `FOOT_WIDTH_M`), 2 cm thick.
const SOLE_M: [f64; 3] = [
    firmware::generated::FOOT_LENGTH_M,
    firmware::generated::FOOT_WIDTH_M,
    0.02,
];

fn vec3(v: [f64; 3]) -> Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}

fn stamp(t: f64) -> Value {
    let ns = (t.max(0.0) * 1e9).round() as u64;
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn pose(p: [f64; 3], q: [f64; 4]) -> Value {
    json!({"position": vec3(p), "orientation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]}})
}

fn color(r: f64, g: f64, b: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": 1.0})
}

const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

/// The JSON schema of `name`, as much of it as these messages use.
fn schema(name: &str) -> Value {
    let num = json!({"type": "number"});
    let v3 = json!({"type": "object", "properties": {"x": num, "y": num, "z": num}});
    let quat = json!({"type": "object", "properties": {"x": num, "y": num, "z": num, "w": num}});
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}});
    let pose = json!({"type": "object", "properties": {"position": v3, "orientation": quat}});
    let rgba = json!({"type": "object", "properties": {"r": num, "g": num, "b": num, "a": num}});
    let shape = |extra: Value| {
        let mut p = json!({"pose": pose, "color": rgba});
        if let (Some(p), Some(e)) = (p.as_object_mut(), extra.as_object()) {
            p.extend(e.clone());
        }
        json!({"type": "array", "items": {"type": "object", "properties": p}})
    };
    let props = match name {
        "std_msgs/String" => json!({"data": {"type": "string"}}),
        "foxglove.FrameTransforms" => json!({"transforms": {"type": "array", "items": {
            "type": "object",
            "properties": {"timestamp": time, "parent_frame_id": {"type": "string"},
                "child_frame_id": {"type": "string"}, "translation": v3, "rotation": quat}}}}),
        "sensor_msgs/JointState" => json!({
            "header": {"type": "object", "properties": {"stamp": time, "frame_id": {"type": "string"}}},
            "name": {"type": "array", "items": {"type": "string"}},
            "position": {"type": "array", "items": num},
            "velocity": {"type": "array", "items": num},
            "effort": {"type": "array", "items": num}}),
        "foxglove.SceneUpdate" => json!({
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": time, "frame_locked": {"type": "boolean"},
                "cubes": shape(json!({"size": v3})),
                "spheres": shape(json!({"size": v3})),
                "arrows": shape(json!({"shaft_length": num, "shaft_diameter": num,
                    "head_length": num, "head_diameter": num})),
                "lines": shape(json!({"type": {"type": "integer"}, "thickness": num,
                    "scale_invariant": {"type": "boolean"},
                    "points": {"type": "array", "items": v3}}))}}}}),
        _ => json!({
            "phase": {"type": "string"}, "phase_index": {"type": "integer"},
            "plans": {"type": "integer"}, "steps": {"type": "integer"},
            "safe": {"type": "boolean"}, "plan_optimal": {"type": "boolean"}}),
    };
    json!({"type": "object", "title": name, "properties": props})
}

/// Topics in the order they are added: (topic, schema name).
pub const TOPICS: [(&str, &str); 5] = [
    ("/robot_description", "std_msgs/String"),
    ("/tf", "foxglove.FrameTransforms"),
    ("/joint_states", "sensor_msgs/JointState"),
    ("/markers", "foxglove.SceneUpdate"),
    ("/controller", "host_sim.Controller"),
];

/// Every link's pose in the world at sample `s`: (link, position, quaternion w x y z).
fn link_poses(
    model: &Model,
    map: &[usize; hal::N_JOINTS],
    s: &Sample,
    ws: &mut Workspace,
) -> Vec<(String, [f64; 3], [f64; 4])> {
    let [w, x, y, z] = s.pelvis_rot;
    let mut st = State::zero(model, Vector3::from(s.pelvis));
    st.base_rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    for (k, &j) in map.iter().enumerate() {
        if let Some(q) = st.q.get_mut(j) {
            *q = s.joint_pos[k];
        }
    }
    algorithms::kinematics(model, &st, ws, false);
    model
        .bodies
        .iter()
        .zip(&ws.x_world)
        .map(|(b, x)| {
            // x.e maps world to body coordinates: the body's orientation is its transpose.
            let r: Matrix3<f64> = x.e.transpose();
            let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            (b.name.clone(), [x.r.x, x.r.y, x.r.z], [q.w, q.i, q.j, q.k])
        })
        .collect()
}

/// The `/markers` scene of sample `s` with the links at `links`.
fn scene(s: &Sample, model: &Model, links: &[(String, [f64; 3], [f64; 4])]) -> Value {
    let tm = &s.telemetry;
    let (ts, life) = (stamp(s.t), stamp(0.0));
    let entity = |id: &str, body: Value| {
        let mut e = json!({"timestamp": ts, "frame_id": "world", "id": id, "lifetime": life,
            "frame_locked": false, "metadata": [], "arrows": [], "cubes": [], "spheres": [],
            "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": []});
        if let (Some(e), Some(b)) = (e.as_object_mut(), body.as_object()) {
            e.extend(b.clone());
        }
        e
    };
    let sphere = |p: [f64; 3], d: f64, c: Value| json!({"pose": pose(p, IDENTITY), "size": vec3([d; 3]), "color": c});
    // The stick figure: each link's origin to its parent's.
    let mut bones = Vec::new();
    for (i, b) in model.bodies.iter().enumerate() {
        if let Some(p) = b.parent {
            bones.push(vec3(links[p].1));
            bones.push(vec3(links[i].1));
        }
    }
    let soles: Vec<Value> = s
        .feet
        .iter()
        .map(|f| json!({"pose": pose([f[0], f[1], f[2] - 0.5 * SOLE_M[2]], IDENTITY), "size": vec3(SOLE_M), "color": color(0.3, 0.3, 0.35)}))
        .collect();
    let f32s = |v: [f32; 2]| [f64::from(v[0]), f64::from(v[1]), 0.0];
    let mut entities = vec![
        entity(
            "robot",
            json!({"lines": [{"type": 2, "pose": pose([0.0; 3], IDENTITY), "thickness": 0.03,
                "scale_invariant": false, "points": bones, "color": color(0.2, 0.45, 0.8),
                "colors": [], "indices": []}], "cubes": soles}),
        ),
        entity(
            "com",
            json!({"spheres": [sphere(s.com, 0.06, color(0.9, 0.2, 0.2)),
                sphere([s.com[0], s.com[1], 0.0], 0.03, color(0.9, 0.2, 0.2))]}),
        ),
        entity(
            "controller",
            json!({"spheres": [
                sphere(f32s(tm.capture_point), 0.04, color(0.95, 0.6, 0.1)),
                sphere([f64::from(tm.com_ref[0]), f64::from(tm.com_ref[1]), f64::from(tm.com_ref[2])], 0.04, color(0.2, 0.8, 0.3))],
                "cubes": tm.feet.iter().map(|f| json!({"pose": pose(f32s(*f), IDENTITY),
                    "size": vec3([SOLE_M[0], SOLE_M[1], 0.002]), "color": color(0.5, 0.5, 0.5)})).collect::<Vec<_>>()}),
        ),
    ];
    if s.cop.iter().all(|v| v.is_finite()) {
        entities.push(entity(
            "cop",
            json!({"spheres": [sphere([s.cop[0], s.cop[1], 0.0], 0.04, color(0.1, 0.1, 0.1))]}),
        ));
    }
    if let Some(cop) = s.planned_cop {
        let points: Vec<Value> = (0..cop[0].len())
            .map(|k| vec3([f64::from(cop[0][k]), f64::from(cop[1][k]), 0.005]))
            .collect();
        entities.push(entity(
            "plan",
            json!({"lines": [{"type": 0, "pose": pose([0.0; 3], IDENTITY), "thickness": 0.015,
                "scale_invariant": false, "points": points, "color": color(0.95, 0.6, 0.1),
                "colors": [], "indices": []}]}),
        ));
    }
    if tm.phase != firmware::stepping::StepPhase::Stand {
        entities.push(entity(
            "footstep",
            json!({"cubes": [{"pose": pose(f32s(tm.footstep), IDENTITY),
                "size": vec3([SOLE_M[0], SOLE_M[1], 0.004]), "color": color(0.95, 0.6, 0.1)}]}),
        ));
    }
    let f = Vector3::from(s.push_force);
    if f.norm() > 0.0 {
        // An arrow 1 m long per 1000 N toward the pelvis, pointing along the force.
        let len = f.norm() / 1000.0;
        let dir = f / f.norm();
        let q = UnitQuaternion::rotation_between(&Vector3::x(), &dir)
            .unwrap_or_else(UnitQuaternion::identity);
        let tail = Vector3::from(s.pelvis) - dir * len;
        entities.push(entity(
            "push",
            json!({"arrows": [{"pose": pose([tail.x, tail.y, tail.z], [q.w, q.i, q.j, q.k]),
                "shaft_length": 0.8 * len, "shaft_diameter": 0.02, "head_length": 0.2 * len,
                "head_diameter": 0.05, "color": color(0.8, 0.1, 0.6)}]}),
        ));
    }
    json!({"deletions": [], "entities": entities})
}

/// Writes a run's `samples` as `path` (see the module docs): the robot `urdf` describes, its
/// `model`, and the model's joint index of each HAL joint (`hal_joint_map`).
pub fn write(
    samples: &[Sample],
    urdf: &str,
    model: &Model,
    hal_joint_map: [usize; hal::N_JOINTS],
    path: &Path,
) -> Result<(), Error> {
    let mut m = McapStream::create(path, urdf, model, hal_joint_map)?;
    for s in samples {
        m.sample(s)?;
    }
    m.finish()
}

/// `run.mcap` written as a run goes: [`McapStream::sample`] with every sample of the 400 Hz log in
/// order, then [`McapStream::finish`]; the same file as [`write()`] of the whole log.
pub struct McapStream {
    path: std::path::PathBuf,
    w: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    channels: Vec<u16>,
    seq: [u32; TOPICS.len()],
    urdf: String,
    model: Model,
    map: [usize; hal::N_JOINTS],
    ws: Workspace,
    samples: usize,
}

impl std::fmt::Debug for McapStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapStream")
            .field("path", &self.path)
            .field("samples", &self.samples)
            .finish_non_exhaustive()
    }
}

impl McapStream {
    /// Creates `path` for a run of `model` (described by `urdf`; HAL joint `j` is model joint
    /// `map[j]`), with its schemas and channels.
    pub fn create(
        path: &Path,
        urdf: &str,
        model: &Model,
        map: [usize; hal::N_JOINTS],
    ) -> Result<McapStream, Error> {
        let err = Self::err(path);
        let file = std::fs::File::create(path).map_err(Error::io(path))?;
        let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).map_err(&err)?;
        let mut channels = Vec::new();
        for (topic, name) in TOPICS {
            let s = serde_json::to_vec(&schema(name))?;
            let id = w.add_schema(name, "jsonschema", &s).map_err(&err)?;
            channels.push(
                w.add_channel(id, topic, "json", &BTreeMap::new())
                    .map_err(&err)?,
            );
        }
        Ok(McapStream {
            path: path.to_path_buf(),
            w,
            channels,
            seq: [0; TOPICS.len()],
            urdf: urdf.to_string(),
            model: model.clone(),
            map,
            ws: Workspace::new(model),
            samples: 0,
        })
    }

    /// An MCAP error of this file (the path cloned only when there is one).
    fn err(path: &Path) -> impl Fn(mcap::McapError) -> Error + '_ {
        move |source| Error::Mcap {
            path: path.to_path_buf(),
            source,
        }
    }

    fn put(&mut self, k: usize, t: f64, v: &Value) -> Result<(), Error> {
        let ns = (t.max(0.0) * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[k],
            sequence: self.seq[k],
            log_time: ns,
            publish_time: ns,
        };
        self.seq[k] += 1;
        let data = serde_json::to_vec(v)?;
        self.w
            .write_to_known_channel(&header, &data)
            .map_err(Self::err(&self.path))
    }

    /// The robot description, at the run's first time, as a message and an attachment.
    fn describe(&mut self, t0: f64) -> Result<(), Error> {
        let urdf = std::mem::take(&mut self.urdf);
        self.put(0, t0, &json!({ "data": urdf }))?;
        self.w
            .attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: "robot.urdf".into(),
                media_type: "application/xml".into(),
                data: std::borrow::Cow::Borrowed(urdf.as_bytes()),
            })
            .map_err(Self::err(&self.path))
    }

    /// The next sample of the log (every [`DECIMATION`]th becomes messages).
    pub fn sample(&mut self, s: &Sample) -> Result<(), Error> {
        if self.samples == 0 {
            self.describe(s.t)?;
        }
        let index = self.samples;
        self.samples += 1;
        if !index.is_multiple_of(DECIMATION) {
            return Ok(());
        }
        let links = link_poses(&self.model, &self.map, s, &mut self.ws);
        let tf: Vec<Value> = links
            .iter()
            .map(|(name, p, q)| {
                json!({"timestamp": stamp(s.t), "parent_frame_id": "world",
                    "child_frame_id": name, "translation": vec3(*p),
                    "rotation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]}})
            })
            .collect();
        self.put(1, s.t, &json!({"transforms": tf}))?;
        self.put(
            2,
            s.t,
            &json!({"header": {"stamp": stamp(s.t), "frame_id": ""},
                "name": hal::JOINT_NAMES, "position": s.joint_pos.to_vec(),
                "velocity": s.joint_speed.to_vec(), "effort": []}),
        )?;
        let markers = scene(s, &self.model, &links);
        self.put(3, s.t, &markers)?;
        let tm = &s.telemetry;
        self.put(
            4,
            s.t,
            &json!({"phase": format!("{:?}", tm.phase), "phase_index": tm.phase.number(),
                "plans": tm.plans, "steps": tm.steps, "safe": tm.safe,
                "plan_optimal": tm.plan_optimal}),
        )
    }

    /// Ends the file (a run without samples still gets its description, at t = 0).
    pub fn finish(mut self) -> Result<(), Error> {
        if self.samples == 0 {
            self.describe(0.0)?;
        }
        self.w.finish().map_err(Self::err(&self.path))?;
        Ok(())
    }
}
