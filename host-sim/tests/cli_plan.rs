//! `host-sim plan` end to end: outputs, the QP dump, and clear errors for bad arguments.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_host-sim"))
}

/// Runs `cmd`, asserts it succeeded (printing its output if not) and returns its stdout.
fn stdout_of_success(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("host-sim-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn plan_writes_plots_and_a_qp_dump_that_its_solution_satisfies() {
    let out = tmp("ok");
    let dump = out.join("qp.json");
    let stdout = stdout_of_success(
        bin()
            .args(["plan", "--vx", "0.2", "--vy", "0.05", "--fx", "10", "--out"])
            .arg(&out)
            .arg("--dump-qp")
            .arg(&dump),
    );
    assert!(stdout.contains("status: Optimal"), "{stdout}");
    assert!(stdout.contains("next footstep"), "{stdout}");
    for f in ["plan.png", "plan.svg"] {
        let len = std::fs::metadata(out.join(f)).unwrap().len();
        assert!(len > 10_000, "{f} is {len} bytes");
    }
    let png = std::fs::read(out.join("plan.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&dump).unwrap()).unwrap();
    let n = j["n"].as_u64().unwrap() as usize;
    let m = j["m"].as_u64().unwrap() as usize;
    assert_eq!((n, m), (32, 64));
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    let h: Vec<Vec<f64>> = j["H"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_array().unwrap().iter().map(num).collect())
        .collect();
    let a: Vec<Vec<f64>> = j["A"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_array().unwrap().iter().map(num).collect())
        .collect();
    let b: Vec<f64> = j["b"].as_array().unwrap().iter().map(num).collect();
    let f: Vec<f64> = j["f"].as_array().unwrap().iter().map(num).collect();
    let z: Vec<f64> = j["solution"]["z"]
        .as_array()
        .unwrap()
        .iter()
        .map(num)
        .collect();
    assert_eq!(
        (h.len(), a.len(), b.len(), f.len(), z.len()),
        (n, m, m, n, n)
    );
    // The dumped solution is feasible for the dumped constraints, and its active rows are tight.
    for (i, row) in a.iter().enumerate() {
        let ax: f64 = row.iter().zip(&z).map(|(p, q)| p * q).sum();
        assert!(ax <= b[i] + 1e-9, "row {i}: {ax} > {}", b[i]);
    }
    for act in j["solution"]["active_set"].as_array().unwrap() {
        let i = act.as_u64().unwrap() as usize;
        let ax: f64 = a[i].iter().zip(&z).map(|(p, q)| p * q).sum();
        assert!((ax - b[i]).abs() < 1e-8, "active row {i} not tight");
    }
    // H is the block-diagonal stacking of the two identical axis Hessians.
    assert_eq!(h[0][0], h[16][16]);
    assert_eq!(h[0][16], 0.0);
    assert_eq!(j["solution"]["status"], "Optimal");
    assert_eq!(j["meta"]["state_x"][1], 0.2);
    let _ = std::fs::remove_dir_all(&out);
}

fn rejects(args: &[&str], names: &str) {
    let out = tmp("bad");
    let o = bin()
        .arg("plan")
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(
        err.contains(names),
        "{args:?}: stderr does not name {names}: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !out.join("plan.png").exists(),
        "no output for a rejected request"
    );
}

#[test]
fn bad_arguments_are_rejected_with_the_argument_named() {
    rejects(&["--vx", "nan"], "--vx");
    rejects(&["--fy", "inf"], "--fy");
    rejects(&["--vx", "abc"], "--vx");
    rejects(&["--elapsed", "2.5"], "--elapsed");
    rejects(&["--elapsed", "-0.1"], "--elapsed");
    rejects(&["--stance-width", "-0.2"], "--stance-width");
    rejects(&["--stance-width", "0.9"], "--stance-width");
    rejects(&["--vx", "50"], "--vx");
    rejects(&["--swing", "middle"], "--swing");
}

#[test]
fn model_without_json_prints_the_same_facts_as_text() {
    // `--json` selects the format: without it a text summary, not JSON, with the JSON's mass,
    // DOF count and base weight.
    let text = bin().args(["model"]).output().unwrap();
    assert!(text.status.success());
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        serde_json::from_str::<serde_json::Value>(&text).is_err(),
        "{text}"
    );
    let o = bin().args(["model", "--json"]).output().unwrap();
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mass = j["total_mass_kg"].as_f64().unwrap();
    assert!(text.contains(&format!("total mass {mass:.3} kg")), "{text}");
    assert!(text.contains("21 DOF"), "{text}");
    let weight = j["gravity_torques"][5].as_f64().unwrap();
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("base_vz"))
        .unwrap();
    let v: f64 = line.split_whitespace().last().unwrap().parse().unwrap();
    assert!((v - weight).abs() < 1e-4, "{line} against {weight}");
}

#[test]
fn model_json_describes_the_robot_and_bad_urdfs_are_named() {
    let o = bin().args(["model", "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["dof_names"].as_array().unwrap().len(), 21);
    assert!((j["total_mass_kg"].as_f64().unwrap() - 95.0).abs() < 1e-9);
    let m = j["mass_matrix"].as_array().unwrap();
    assert_eq!(m.len(), 21);
    // The base's linear block is the total mass; gravity needs the weight on the base.
    assert!((m[5][5].as_f64().unwrap() - 95.0).abs() < 1e-9);
    let g = j["gravity_torques"].as_array().unwrap();
    assert!(
        (g[5].as_f64().unwrap() - 95.0 * 9.80665).abs() < 1e-6,
        "{}",
        g[5]
    );
    // A bad URDF: the file and the problem are named, exit code 2, no panic.
    let dir = tmp("urdf");
    let bad = dir.join("bad.urdf");
    std::fs::write(&bad, "<robot name='x'><link name='a'/><joint name='j' type='planar'><parent link='a'/><child link='b'/></joint><link name='b'/></robot>").unwrap();
    let o = bin()
        .args(["model", "--json", "--urdf"])
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad.urdf") && err.contains("Planar is not supported"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    // A public humanoid Pinocchio loads: loaded, with what was left out noted on stderr, and
    // Pinocchio's total mass (tests/fixtures/pinocchio_erd.json).
    let fixtures = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let o = bin()
        .args(["model", "--json", "--urdf"])
        .arg(fixtures.join("erd/romeo.urdf"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("note: ignored 88 <visual>, <collision> and <texture>"),
        "{err}"
    );
    assert_eq!(err.matches("massless leaf").count(), 8, "{err}");
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let doc: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(fixtures.join("pinocchio_erd.json")).unwrap(),
    )
    .unwrap();
    let pin_mass = doc["robots"][0]["total_mass"].as_f64().unwrap();
    assert_eq!(doc["robots"][0]["name"], "romeo");
    assert!((j["total_mass_kg"].as_f64().unwrap() - pin_mass).abs() < 1e-9 * pin_mass);
    assert_eq!(j["dof_names"].as_array().unwrap().len(), 61);
}

#[test]
fn run_simulates_a_scenario_and_bad_scenarios_are_named_with_the_line() {
    let dir = tmp("run");
    let sc = dir.join("s.toml");
    std::fs::write(
        &sc,
        "duration_s = 0.3\n[[push]]\nlink = \"pelvis\"\npoint_m = [0.0, 0.0, 0.0]\nforce_n = [50.0, 0.0, 0.0]\nstart_s = 0.1\nduration_s = 0.1\n",
    )
    .unwrap();
    let out = dir.join("out");
    let stdout = stdout_of_success(
        bin()
            .args(["run", "--scenario"])
            .arg(&sc)
            .arg("--out")
            .arg(&out),
    );
    assert!(
        stdout.contains("push impulse (5.00, 0.00, 0.00) N·s"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("time (s),com_x (m)") && header.contains("valve_l_knee (1)"),
        "{header}"
    );
    assert_eq!(
        csv.lines().count(),
        1 + 121,
        "400 Hz rows over 0.3 s plus t = 0"
    );
    for f in ["com_cop.png", "topdown.png", "com_cop.svg", "topdown.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 5_000, "{f}");
    }
    // A typo in a key: the file, the line and the key are named.
    std::fs::write(&sc, "duration_s = 1.0\nphysics_hz = 20000\ndurration = 3\n").unwrap();
    let o = bin().args(["run", "--scenario"]).arg(&sc).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("s.toml") && err.contains("line 3") && err.contains("durration"),
        "{err}"
    );
    std::fs::write(&sc, "duration_s = 1.0\nphysics_hz = 5000\n").unwrap();
    let o = bin().args(["run", "--scenario"]).arg(&sc).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("physics_hz") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn out_of_range_push_options_are_refused_by_the_parser_with_the_option_named() {
    // The push shape, run length and plant scale are parsed with their ranges (clap value
    // parsers): a bad value stops before anything runs, exit code 2, the option named.
    for (args, name) in [
        (&["push", "--impulse", "-1"][..], "--impulse"),
        (&["push", "--duration", "0"], "--duration"),
        (&["push", "--heading", "nan"], "--heading"),
        (&["push", "--after", "-2"], "--after"),
        // Bounded: a day-long run is refused, not started without a word.
        (&["push", "--after", "1e7"], "--after"),
        (&["push", "--after", "601"], "--after"),
        (&["pil", "--after", "1e7"], "--after"),
        (&["push", "--plant-mass-scale", "0"], "--plant-mass-scale"),
        (&["pil", "--impulse", "inf"], "--impulse"),
        (
            &["sweep", "fig14", "--mass-scales", "1.0", "0"],
            "--mass-scales",
        ),
        (
            &["sweep", "phase-plane", "--durations", "0.1", "0"],
            "--durations",
        ),
        // Counts of at least one.
        (&["sweep", "fig14", "--threads", "0"], "--threads"),
        (
            &["campaign", "tests/campaigns/ci.toml", "--runs", "0"],
            "--runs",
        ),
    ] {
        let o = bin().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(name) && err.contains("invalid value"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn push_names_every_file_it_wrote() {
    // The "wrote" line lists run.csv, run.mcap, the plots and the animation: each one named
    // exists, and nothing in the output folder goes unnamed.
    let out = tmp("push-files");
    let stdout = stdout_of_success(
        bin()
            .args(["push", "--impulse", "10", "--after", "3", "--out"])
            .arg(&out),
    );
    let line = stdout
        .lines()
        .find(|l| l.starts_with("wrote "))
        .unwrap_or_else(|| panic!("no 'wrote' line: {stdout}"));
    let mut named = Vec::new();
    for item in line.trim_start_matches("wrote ").split(", ") {
        let file = item.rsplit('/').next().unwrap();
        // "com_cop.png|svg" names two files.
        match file.split_once('|') {
            Some((png, ext)) => {
                named.push(png.to_string());
                named.push(format!("{}.{ext}", png.trim_end_matches(".png")));
            }
            None => named.push(file.to_string()),
        }
    }
    assert!(named.iter().any(|f| f == "run.mcap"), "{line}");
    let mut written: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    named.sort();
    assert_eq!(written, named, "{line}");
}
