//! `run.mcap` read back with the `mcap` crate's reader and checked against `run.csv` of the same
//! run: channels and schemas, one message per fourth log row, and the values (joint angles, the
//! pelvis transform, the COM marker, the controller phase) equal to the CSV's, bit for bit.

use host_sim::mcap_log::{DECIMATION, TOPICS};
use host_sim::push::{PushArgs, run_push, write_outputs};
use std::collections::BTreeMap;

/// run.csv's header and rows.
fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let csv = std::fs::read_to_string(path).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// The file's channels are [`TOPICS`], each JSON with a JSON schema.
fn assert_channels_are_the_topics(bytes: &[u8]) {
    let summary = mcap::Summary::read(bytes)
        .unwrap()
        .expect("a summary section");
    let mut topics: Vec<(String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("every channel has a schema");
            assert_eq!(c.message_encoding, "json");
            assert_eq!(s.encoding, "jsonschema");
            (c.topic.clone(), s.name.clone())
        })
        .collect();
    topics.sort();
    let mut want: Vec<(String, String)> = TOPICS
        .iter()
        .map(|(t, s)| (t.to_string(), s.to_string()))
        .collect();
    want.sort();
    assert_eq!(topics, want);
}

/// Every message, (log time, JSON), by topic in file order.
fn messages_by_topic(bytes: &[u8]) -> BTreeMap<String, Vec<(u64, serde_json::Value)>> {
    let mut by_topic: BTreeMap<String, Vec<(u64, serde_json::Value)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        by_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, v));
    }
    by_topic
}

#[test]
fn run_mcap_has_every_channel_and_the_values_of_run_csv() {
    let a = PushArgs {
        after_s: 1.0,
        ..PushArgs::default()
    };
    let (cl, o) = run_push(&a).unwrap();
    assert!(o.steps >= 1, "the run steps: {o:?}");
    let dir = std::env::temp_dir().join(format!("host-sim-mcap-{}", std::process::id()));
    write_outputs(&cl, &dir).unwrap();
    let (header, rows) = read_csv(&dir.join("run.csv"));
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h.split(' ').next() == Some(name))
            .unwrap_or_else(|| panic!("run.csv has no {name}"))
    };

    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    assert_channels_are_the_topics(&bytes);
    let by_topic = messages_by_topic(&bytes);
    let n = rows.len().div_ceil(DECIMATION);
    assert_eq!(by_topic["/robot_description"].len(), 1);
    assert_eq!(
        by_topic["/robot_description"][0].1["data"],
        cl.urdf.as_str()
    );
    for topic in ["/tf", "/joint_states", "/markers", "/controller"] {
        assert_eq!(by_topic[topic].len(), n, "{topic}");
    }
    let joints: Vec<usize> = hal::JOINT_NAMES
        .iter()
        .map(|j| col(&format!("q_{j}")))
        .collect();
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    for (k, row) in rows.iter().step_by(DECIMATION).enumerate() {
        let t = row[col("time")];
        let ns = (t * 1e9).round() as u64;
        let js = &by_topic["/joint_states"][k];
        assert_eq!(js.0, ns, "log time of message {k}");
        for (i, &c) in joints.iter().enumerate() {
            assert_eq!(num(&js.1["position"][i]), row[c], "joint {i} at {t}");
        }
        let tf = &by_topic["/tf"][k].1["transforms"];
        let pelvis = tf
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["child_frame_id"] == "pelvis")
            .unwrap();
        for (a, c) in ["x", "y", "z"]
            .iter()
            .zip(["pelvis_x", "pelvis_y", "pelvis_z"])
        {
            assert_eq!(num(&pelvis["translation"][a]), row[col(c)], "{c} at {t}");
        }
        let com = by_topic["/markers"][k].1["entities"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == "com")
            .unwrap()["spheres"][0]["pose"]["position"]
            .clone();
        for (a, c) in ["x", "y", "z"].iter().zip(["com_x", "com_y", "com_z"]) {
            assert_eq!(num(&com[a]), row[col(c)], "{c} at {t}");
        }
        let phase = &by_topic["/controller"][k].1["phase_index"];
        assert_eq!(num(phase), row[col("phase")], "phase at {t}");
    }
    // The plan in force is drawn: the plan entity's 15 COP points are the controller's.
    let (k, plan) = cl
        .log
        .iter()
        .step_by(DECIMATION)
        .enumerate()
        .find_map(|(k, s)| s.planned_cop.map(|p| (k, p)))
        .expect("a plan during the run");
    let drawn = by_topic["/markers"][k].1["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == "plan")
        .unwrap()["lines"][0]["points"]
        .clone();
    assert_eq!(drawn.as_array().unwrap().len(), plan[0].len());
    for (i, p) in drawn.as_array().unwrap().iter().enumerate() {
        assert_eq!(num(&p["x"]), f64::from(plan[0][i]));
        assert_eq!(num(&p["y"]), f64::from(plan[1][i]));
    }
    // The step is in it: some message reports the swing.
    assert!(
        by_topic["/controller"]
            .iter()
            .any(|(_, v)| v["phase"] == "Swing")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `host-sim push` writes `run.mcap` while the closed loop runs (`run_push_writing`, the loop in
/// pieces of 0.25 s): the same run (every logged sample equal) and the same file, byte for byte,
/// as the run in one piece with the file written after it.
#[test]
fn run_mcap_written_during_the_run_is_the_file_written_after_it() {
    let a = PushArgs {
        after_s: 1.1,
        ..PushArgs::default()
    };
    let base = std::env::temp_dir().join(format!("host-sim-mcap-stream-{}", std::process::id()));
    let (during, after) = (base.join("during"), base.join("after"));
    let (streamed, o1) = host_sim::push::run_push_writing(&a, &during).unwrap();
    let (whole, o2) = run_push(&a).unwrap();
    host_sim::push::write_outputs(&whole, &after).unwrap();
    assert_eq!(o1, o2);
    assert_eq!(streamed.log.len(), whole.log.len());
    // By their printed values (a sample holds NaN where a quantity is undefined, e.g. the COP
    // with the feet unloaded; Debug prints each f64 exactly).
    assert!(
        streamed
            .log
            .iter()
            .zip(&whole.log)
            .all(|(x, y)| format!("{x:?}") == format!("{y:?}"))
    );
    let read = |d: &std::path::Path| std::fs::read(d.join("run.mcap")).unwrap();
    let (x, y) = (read(&during), read(&after));
    assert!(x.len() > 10_000);
    assert!(
        x == y,
        "run.mcap differs ({} against {} bytes)",
        x.len(),
        y.len()
    );
    let _ = std::fs::remove_dir_all(&base);
}
