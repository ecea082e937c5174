//! The plant.toml loader on arbitrary text: a configuration or an error naming the problem,
//! never a panic; what it accepts builds a robot (or is refused by the URDF's checks).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(cfg) = host_sim::config::PlantConfig::from_toml(text) {
        let _ = host_sim::sim_hal::SimHal::new(host_sim::dynamics::PRIMUS_URDF, &cfg);
    }
});
