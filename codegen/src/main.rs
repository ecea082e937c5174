//! `cargo run -p codegen` regenerates `firmware/src/generated.rs`; `-- --check` only verifies it.

use std::process::ExitCode;

fn main() -> ExitCode {
    let check = std::env::args().any(|a| a == "--check");
    let cfg = match codegen::Config::checked_in() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let text = match codegen::generate(&cfg) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let path = codegen::workspace_root().join(codegen::emit::OUTPUT_PATH);
    if check {
        let current = std::fs::read_to_string(&path).unwrap_or_default();
        if current == text {
            println!("{} is up to date", path.display());
            ExitCode::SUCCESS
        } else {
            eprintln!("{} is stale: run `cargo run -p codegen`", path.display());
            ExitCode::FAILURE
        }
    } else if let Err(e) = std::fs::write(&path, text) {
        eprintln!("error: cannot write {}: {e}", path.display());
        ExitCode::FAILURE
    } else {
        println!("wrote {}", path.display());
        ExitCode::SUCCESS
    }
}
