//! The MCU's PIL server on arbitrary requests: the bytes are either sent raw, or read as a list
//! of (kind, seq, payload) records that are framed with a correct checksum first (so that the
//! fuzzer reaches the request decoders and the controller behind them). The server never
//! panics, and every reply it sends is one well-formed frame.
#![no_main]

use firmware::controller::Controller;
use firmware::pil::{Bench, NoStopwatch, Server};
use fuzz::Bytes;
use firmware::link::{Decoder, MAX_FRAME, encode};
use libfuzzer_sys::fuzz_target;

fn check_reply(reply: &[u8]) {
    let mut d = Decoder::new();
    let mut frames = 0;
    for (i, &b) in reply.iter().enumerate() {
        if let Some(r) = d.push(b) {
            assert!(r.is_ok(), "a reply frame does not decode: {r:?}");
            assert_eq!(i + 1, reply.len(), "a reply is one frame");
            frames += 1;
        }
    }
    assert_eq!(frames, 1);
}

fuzz_target!(|data: &[u8]| {
    let mut server = Server::new();
    let mut ctrl: Box<Controller<f32>> = Box::default();
    let mut bench: Box<Bench<f32>> = Box::default();
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            if let Some(reply) = server.on_byte(b, &mut ctrl, &mut bench, &mut NoStopwatch) {
                check_reply(reply);
            }
        }
    };
    let mut input = Bytes(data);
    if input.u8() & 1 == 0 {
        feed(input.rest());
        return;
    }
    let mut frame = [0u8; MAX_FRAME];
    // At most 64 requests per input (a request can run a balance tick or a plan).
    for _ in 0..64 {
        if input.rest().is_empty() {
            break;
        }
        let kind = input.u8();
        let seq = u16::from_le_bytes(input.array());
        let len = usize::from(input.u8());
        let data: &[u8] = input.0;
        let (payload, rest) = data.split_at(len.min(data.len()));
        input = Bytes(rest);
        if let Some(n) = encode(kind, seq, payload, &mut frame) {
            feed(&frame[..n]);
        }
    }
});
