//! `cargo run -p codegen` regenerates `firmware/src/generated.rs` (PR-MPC tables) and
//! `firmware/src/generated_robot.rs` (robot tables); `-- --check` only verifies them.

use std::process::ExitCode;

fn outputs() -> Result<Vec<(&'static str, String)>, codegen::Error> {
    let cfg = codegen::Config::checked_in()?;
    let robot = codegen::robot::checked_in()?;
    Ok(vec![
        (codegen::emit::OUTPUT_PATH, codegen::generate(&cfg)?),
        (
            codegen::robot::ROBOT_OUTPUT_PATH,
            codegen::robot::generate(&robot)?,
        ),
    ])
}

fn main() -> ExitCode {
    let check = std::env::args().any(|a| a == "--check");
    let files = match outputs() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut ok = true;
    for (rel, text) in files {
        let path = codegen::workspace_root().join(rel);
        if check {
            let current = std::fs::read_to_string(&path).unwrap_or_default();
            if current == text {
                println!("{} is up to date", path.display());
            } else {
                eprintln!("{} is stale: run `cargo run -p codegen`", path.display());
                ok = false;
            }
        } else if let Err(e) = std::fs::write(&path, text) {
            eprintln!("error: cannot write {}: {e}", path.display());
            ok = false;
        } else {
            println!("wrote {}", path.display());
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
