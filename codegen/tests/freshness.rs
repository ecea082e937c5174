//! The checked-in `firmware/src/generated.rs` must be exactly what codegen writes today.

#[test]
fn checked_in_tables_are_fresh() {
    let cfg = codegen::Config::checked_in().expect("checked-in config is valid");
    let fresh = codegen::generate(&cfg).expect("generation succeeds");
    let path = codegen::workspace_root().join(codegen::emit::OUTPUT_PATH);
    let on_disk = std::fs::read_to_string(&path).expect("generated file exists");
    assert!(
        on_disk == fresh,
        "{} is stale: run `cargo run -p codegen` and commit the result",
        path.display()
    );
    assert!(on_disk.starts_with(codegen::emit::HEADER));
    assert!(
        !on_disk.contains("2026-"),
        "no timestamps in generated code"
    );
}

#[test]
fn floats_are_written_bit_exact() {
    // Every literal in the generated Ā parses back to the exact bits codegen computed.
    let cfg = codegen::Config::checked_in().unwrap();
    let c = codegen::condense::condense(&cfg, 1);
    let text = codegen::generate(&cfg).unwrap();
    let start = text.find("pub const A_BAR").unwrap();
    let body = &text[start..];
    let body = &body[body.find("= [").unwrap() + 3..];
    let body = &body[..body.find("\n];").unwrap()];
    let parsed: Vec<f64> = body
        .split(|ch: char| ch == ',' || ch == '[' || ch == ']' || ch.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<f64>().unwrap())
        .collect();
    let n = cfg.mpc.horizon_steps;
    assert_eq!(parsed.len(), 4 * n * 4);
    for (i, v) in parsed.iter().enumerate() {
        assert_eq!(v.to_bits(), c.abar[(i / 4, i % 4)].to_bits(), "entry {i}");
    }
}

#[test]
fn checked_in_robot_tables_are_fresh() {
    let t = codegen::robot::checked_in().expect("robot description is valid");
    let fresh = codegen::robot::generate(&t).expect("generation succeeds");
    let path = codegen::workspace_root().join(codegen::robot::ROBOT_OUTPUT_PATH);
    let on_disk = std::fs::read_to_string(&path).expect("generated robot file exists");
    assert!(
        on_disk == fresh,
        "{} is stale: run `cargo run -p codegen` and commit the result",
        path.display()
    );
    // The tables carry the URDF's mass, all of it.
    let total = t.pelvis.0 + t.bodies.iter().map(|b| b.mass).sum::<f64>();
    let urdf = std::fs::read_to_string(codegen::workspace_root().join("codegen/robot/primus.urdf"))
        .unwrap();
    assert!((total - codegen::config::urdf_total_mass(&urdf).unwrap()).abs() < 1e-12);
}
