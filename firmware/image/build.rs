//! Puts the selected part's memory layout on the linker's search path as `memory.x`.

use std::path::PathBuf;

fn main() {
    let file = if std::env::var_os("CARGO_FEATURE_PART_F405").is_some() {
        "memory/stm32f405.x"
    } else {
        "memory/stm32h743.x"
    };
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::copy(file, out.join("memory.x")).expect("memory layout is readable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed={file}");
    println!("cargo:rerun-if-changed=build.rs");
}
