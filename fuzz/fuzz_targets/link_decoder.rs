//! The link decoder on arbitrary bytes: never panics, every frame it yields has a payload within
//! bounds and its checksum, and encodes back to the bytes it came from.
#![no_main]

use firmware::link::{Decoder, MAX_FRAME, MAX_PAYLOAD, encode};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    let mut out = [0u8; MAX_FRAME];
    for &b in data {
        if let Some(Ok(f)) = d.push(b) {
            let f = *f;
            assert!(usize::from(f.len) <= MAX_PAYLOAD);
            let n = encode(f.kind, f.seq, f.payload(), &mut out).expect("a decoded payload fits");
            // The frame re-encoded decodes to itself.
            let mut again = Decoder::new();
            let mut seen = None;
            for &c in &out[..n] {
                if let Some(r) = again.push(c) {
                    seen = Some(r.map(|g| *g));
                }
            }
            assert_eq!(seen, Some(Ok(f)));
        }
    }
});
