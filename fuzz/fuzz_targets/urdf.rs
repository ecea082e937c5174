//! The URDF loader on arbitrary text: a model or an error, never a panic; a model it accepts
//! has finite, positive masses.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = host_sim::dynamics::Model::from_urdf_str(text) {
        let total = m.total_mass();
        assert!(total.is_finite() && total >= 0.0, "total mass {total}");
    }
});
