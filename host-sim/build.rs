//! With the `mujoco` feature, the binaries find MuJoCo's library where they were linked against
//! it: an rpath to `MUJOCO_DYNAMIC_LINK_DIR` (the folder `.ci/install-mujoco` fills and
//! `.cargo/config.toml` names), so no `LD_LIBRARY_PATH` is needed to run them.

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.to_string_lossy());
    }
}
