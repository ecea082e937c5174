//! The host end of the link: [`LinkClient`] frames requests, injects the faults of
//! [`Injection`] and retransmits after a NAK; [`PilBrain`] is the controller on the far end as a
//! [`Brain`], one link exchange per tick.

use super::PilError;
use crate::error::Error;
use crate::harness::closed_loop::Brain;
use crate::sim_hal::SimHal;
use firmware::controller::Telemetry;
use firmware::link::{self, Decoder, HEADER_LEN, LinkError, MAX_FRAME, MAX_PAYLOAD};
use firmware::pil::{self, Request, Stats, kind};
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::ValveSink;
use std::io::{Read, Write};
use std::time::{Duration, Instant};

/// Faults the client injects to exercise the MCU's rejection path (0 = never).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injection {
    /// Before every n-th request, send a copy with one payload bit flipped.
    pub corrupt_every: u32,
    /// Before every n-th request, send a copy numbered two ahead (out of order).
    pub reorder_every: u32,
}

/// What the client saw on the link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Requests completed.
    pub requests: u64,
    /// Corrupted copies injected.
    pub injected_corrupt: u64,
    /// Out-of-order copies injected.
    pub injected_reorder: u64,
    /// NAKs received for injected copies, by reason.
    pub nak_checksum: u64,
    /// NAKs received for out-of-order copies.
    pub nak_order: u64,
    /// Other NAKs (each followed by a retransmission).
    pub nak_other: u64,
    /// Replies that failed their checksum (each followed by a retransmission).
    pub bad_replies: u64,
    /// Bytes sent and received.
    pub bytes: u64,
}

/// The host end of the link over any byte stream.
#[derive(Debug)]
pub struct LinkClient<T> {
    io: T,
    seq: u16,
    decoder: Decoder,
    inject: Injection,
    /// Counters.
    pub counters: LinkCounters,
    /// Longest wait for one reply before the run fails.
    pub timeout: Duration,
    rx: std::collections::VecDeque<u8>,
}

/// One reply: kind, sequence number and payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// Message kind.
    pub kind: u8,
    /// Sequence number (the request's; for a NAK, the one the MCU expects).
    pub seq: u16,
    /// Payload bytes.
    pub payload: Vec<u8>,
}

/// Attempts per request before the run fails.
const ATTEMPTS: u32 = 5;

impl<T: Read + Write> LinkClient<T> {
    /// A client over `io`.
    pub fn new(io: T, inject: Injection) -> Self {
        LinkClient {
            io,
            seq: 0,
            decoder: Decoder::new(),
            inject,
            counters: LinkCounters::default(),
            timeout: Duration::from_secs(30),
            rx: std::collections::VecDeque::with_capacity(4096),
        }
    }

    fn frame(kind: u8, seq: u16, payload: &[u8]) -> Result<Vec<u8>, PilError> {
        let mut out = [0u8; MAX_FRAME];
        let n = link::encode(kind, seq, payload, &mut out).ok_or(PilError::TooLong)?;
        Ok(out[..n].to_vec())
    }

    /// Sends `bytes`, then waits for the next frame: a valid one or a rejected one.
    fn exchange(&mut self, bytes: &[u8]) -> Result<Result<Reply, LinkError>, PilError> {
        self.io
            .write_all(bytes)
            .and_then(|_| self.io.flush())
            .map_err(PilError::io("link write"))?;
        self.counters.bytes += bytes.len() as u64;
        let start = Instant::now();
        let mut buf = [0u8; 1024];
        loop {
            while let Some(b) = self.rx.pop_front() {
                if let Some(r) = self.decoder.push(b) {
                    return Ok(r.map(|f| Reply {
                        kind: f.kind,
                        seq: f.seq,
                        payload: f.payload().to_vec(),
                    }));
                }
            }
            if start.elapsed() > self.timeout {
                return Err(PilError::NoReply {
                    timeout_s: self.timeout.as_secs_f64(),
                    seq: self.seq,
                });
            }
            match self.io.read(&mut buf) {
                Ok(0) => return Err(PilError::Closed),
                Ok(n) => {
                    self.counters.bytes += n as u64;
                    self.rx.extend(&buf[..n]);
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(PilError::io("link read")(e)),
            }
        }
    }

    /// Sends an injected bad copy and checks that the MCU rejects it with `want`.
    fn inject_bad(&mut self, bytes: Vec<u8>, want: LinkError) -> Result<(), PilError> {
        match self.exchange(&bytes)? {
            Ok(r) if r.kind == kind::NAK => {
                let why = pil::decode_nak(&r.payload)
                    .map_err(|error| PilError::BadReply { what: "NAK", error })?;
                if why != want {
                    return Err(PilError::Injection {
                        injected: want,
                        answer: format!("NAK {why:?}"),
                    });
                }
                match want {
                    LinkError::OutOfOrder => self.counters.nak_order += 1,
                    _ => self.counters.nak_checksum += 1,
                }
                Ok(())
            }
            other => Err(PilError::Injection {
                injected: want,
                answer: format!("{other:?}"),
            }),
        }
    }

    /// One request and its reply, retransmitting after a NAK or a corrupt reply.
    pub fn request(&mut self, req: &Request) -> Result<Reply, PilError> {
        let mut payload = [0u8; MAX_PAYLOAD];
        let n = pil::encode_request(req, &mut payload).ok_or(PilError::TooLong)?;
        let kind_byte = pil::request_kind(req);
        self.seq = self.seq.wrapping_add(1);
        let good = Self::frame(kind_byte, self.seq, &payload[..n])?;
        let count = self.counters.requests + 1;
        // The very first request fixes the MCU's sequence origin, so faults start after it.
        if count > 1 {
            if self.inject.corrupt_every > 0
                && count.is_multiple_of(self.inject.corrupt_every as u64)
            {
                let mut bad = good.clone();
                // Flip a bit in the middle of the payload (or in the checksum of an empty one).
                let at = if n > 0 {
                    HEADER_LEN + n / 2
                } else {
                    bad.len() - 1
                };
                bad[at] ^= 0x10;
                self.counters.injected_corrupt += 1;
                self.inject_bad(bad, LinkError::Checksum)?;
            }
            if self.inject.reorder_every > 0
                && count.is_multiple_of(self.inject.reorder_every as u64)
            {
                let ahead = Self::frame(kind_byte, self.seq.wrapping_add(2), &payload[..n])?;
                self.counters.injected_reorder += 1;
                self.inject_bad(ahead, LinkError::OutOfOrder)?;
            }
        }
        for _ in 0..ATTEMPTS {
            match self.exchange(&good)? {
                Ok(r) if r.kind == kind::NAK => self.counters.nak_other += 1,
                Ok(r) if r.seq == self.seq => {
                    self.counters.requests += 1;
                    return Ok(r);
                }
                // A late reply to an earlier request: wait for ours by asking again (the MCU
                // answers a repeat from its cache).
                Ok(_) => {}
                Err(_) => self.counters.bad_replies += 1,
            }
        }
        Err(PilError::Failed {
            seq: self.seq,
            kind: kind_byte,
            attempts: ATTEMPTS,
        })
    }

    /// The MCU's counters.
    pub fn stats(&mut self) -> Result<Stats, PilError> {
        let r = self.request(&Request::Stats)?;
        expect(&r, kind::STATS_REPLY)?;
        pil::decode_stats(&r.payload).map_err(|error| PilError::BadReply {
            what: "stats",
            error,
        })
    }
}

pub(super) fn expect(r: &Reply, kind_byte: u8) -> Result<(), PilError> {
    if r.kind == kind_byte {
        Ok(())
    } else {
        Err(PilError::WrongKind {
            want: kind_byte,
            got: r.kind,
        })
    }
}

/// Per-tick instruction counts the MCU reported.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TickCounts {
    /// Balance ticks.
    pub balance: Vec<BalanceCount>,
    /// Servo ticks: instructions.
    pub servo: Vec<u32>,
}

/// One balance tick's instruction counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BalanceCount {
    /// The whole tick.
    pub instructions: u32,
    /// A plan was made in it.
    pub planned: bool,
    /// Per stage (`firmware::controller::STAGES`).
    pub stages: [u32; firmware::controller::N_STAGES],
}

impl TickCounts {
    /// Balance-tick counts split into ticks that made a plan and ticks that did not.
    pub fn balance_split(&self) -> (Vec<u32>, Vec<u32>) {
        let pick = |planned: bool| {
            self.balance
                .iter()
                .filter(|b| b.planned == planned)
                .map(|b| b.instructions)
                .collect()
        };
        (pick(true), pick(false))
    }
}

/// The controller on the far end of a link, as a [`Brain`].
#[derive(Debug)]
pub struct PilBrain<T> {
    /// The link.
    pub client: LinkClient<T>,
    /// What the MCU reported per tick.
    pub counts: TickCounts,
}

impl<T: Read + Write> PilBrain<T> {
    /// A brain over `client`.
    pub fn new(client: LinkClient<T>) -> Self {
        PilBrain {
            client,
            counts: TickCounts::default(),
        }
    }
}

impl<T: Read + Write> Brain for PilBrain<T> {
    fn servo(&mut self, hal: &mut SimHal) -> Result<(), Error> {
        let mut loads = LoadFrame::default();
        let read = hal.read_loads(&mut loads).map(|()| loads).map_err(|e| e.0);
        let r = self.client.request(&Request::Loads(read))?;
        expect(&r, kind::VALVES)?;
        let (instr, cmd) = pil::decode_valves(&r.payload).map_err(|error| PilError::BadReply {
            what: "valve",
            error,
        })?;
        self.counts.servo.push(instr);
        if let Some(cmd) = cmd {
            // As the controller does: a rejected command is dropped (the HAL says why).
            let _ = hal.write(&cmd);
        }
        Ok(())
    }

    fn balance(&mut self, hal: &mut SimHal) -> Result<Telemetry, Error> {
        let mut frame = SensorFrame::default();
        let read = SensorSource::read(hal, &mut frame)
            .map(|()| frame)
            .map_err(|e| e.0);
        let r = self.client.request(&Request::Sensor(read))?;
        expect(&r, kind::TELEMETRY)?;
        let rep = pil::decode_tick_report(&r.payload).map_err(|error| PilError::BadReply {
            what: "telemetry",
            error,
        })?;
        self.counts.balance.push(BalanceCount {
            instructions: rep.instructions,
            planned: rep.planned,
            stages: rep.stages,
        });
        Ok(rep.telemetry)
    }
}
