//! `cargo run -p verification --bin bench-set -- generate` rewrites the checked-in benchmark set;
//! `-- export FILE` writes its per-axis QPs (and a tight reference solution) as JSON for the
//! external solvers (`tests/scripts/bench_external.py`).

use verification::bench_set;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("generate") => {
            for (set, path) in [
                (bench_set::generate(), bench_set::SET_PATH),
                (bench_set::generate_two_step(), bench_set::SET2_PATH),
            ] {
                let text = serde_json::to_string_pretty(&set).expect("serialisable");
                std::fs::write(path, text + "\n").expect("writable");
                println!("wrote {} instances to {path}", set.len());
            }
        }
        Some("export") => {
            let Some(path) = args.get(2) else {
                eprintln!("usage: bench-set export FILE");
                std::process::exit(2);
            };
            let set = bench_set::load();
            let mut h = Vec::new();
            let mut qps = Vec::new();
            for inst in &set {
                let (hh, axes) = bench_set::paper_qp(inst);
                h = hh.clone();
                for (axis, qp) in axes.iter().enumerate() {
                    let reference = verification::clarabel_solve(&hh, &qp.f, &qp.a, &qp.b);
                    qps.push(serde_json::json!({
                        "instance": inst.id, "axis": axis, "kind": inst.kind,
                        "f": qp.f, "A": qp.a, "b": qp.b, "reference": reference.x,
                    }));
                }
            }
            let doc = serde_json::json!({
                "form": "per axis: minimise 0.5 z'Hz + f'z s.t. A z <= b; z = (u_0..u_14, p2)",
                "H": h, "qps": qps,
            });
            std::fs::write(path, serde_json::to_string(&doc).expect("serialisable"))
                .expect("writable");
            println!("exported {} QPs to {path}", qps.len());
        }
        _ => {
            eprintln!("usage: bench-set generate | export FILE");
            std::process::exit(2);
        }
    }
}
