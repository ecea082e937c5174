//! The campaign-spec loader on arbitrary text: a spec or an error naming the field, never a
//! panic; every run of an accepted spec samples values inside its ranges.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(spec) = host_sim::campaign::Spec::from_toml(text) {
        for k in 0..4 {
            let p = host_sim::campaign::sample(&spec, k, &["torso".to_string()]);
            let [lo, hi] = spec.push.impulse_ns;
            assert!((lo..=hi).contains(&p.push.impulse_ns), "{p:?}");
            let [lo, hi] = spec.model.floor_step_m;
            assert!((lo..=hi).contains(&p.floor_step_m), "{p:?}");
        }
    }
});
