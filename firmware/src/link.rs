//! The framed serial link between a host and an MCU image (processor-in-the-loop).
//!
//! Wire format of one frame (all integers little-endian):
//!
//! ```text
//! 0xA5 0x5A | kind: u8 | seq: u16 | len: u16 | payload: len bytes | crc: u16
//! ```
//!
//! `crc` is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over `kind`, `seq`, `len` and the
//! payload. [`Decoder`] takes bytes one at a time and yields a [`Frame`] or a [`LinkError`];
//! after an error it hunts for the next sync pair, so garbage on the line costs frames, never the
//! link. Sequence order is the receiver's policy ([`SeqCheck`]): the request stream counts up by
//! one per frame, a repeat of the last number is a retransmission, anything else is out of order.
//!
//! [`Writer`] and [`Reader`] put and take a payload's bytes with bounds checks (a short payload is
//! an error, not a panic). Every message has one declaration of its layout,
//! a [`Wire`] impl (for a struct, the crate's `wire_struct!`: its fields in order), from which both its
//! encoder and its decoder come; the HAL's frame types are declared here.
// Bytes off the wire are indexed only through checked accessors (as in `hal`, where this began).
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use hal::ErrorKind;
use hal::clock::Instant;
use hal::sensors::{ImuSample, LoadFrame, SensorFrame, Wrench};
use hal::valves::ValveCommand;
use hal::{N_FEET, N_JOINTS};

/// First sync byte.
pub const SYNC0: u8 = 0xA5;
/// Second sync byte.
pub const SYNC1: u8 = 0x5A;
/// Largest payload a frame may carry.
pub const MAX_PAYLOAD: usize = 256;
/// Header bytes before the payload (sync pair, kind, seq, len).
pub const HEADER_LEN: usize = 7;
/// Largest frame on the wire.
pub const MAX_FRAME: usize = HEADER_LEN + MAX_PAYLOAD + 2;

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkError {
    /// The checksum did not match.
    Checksum,
    /// The length field exceeds [`MAX_PAYLOAD`].
    Length,
    /// The sequence number is neither the next nor a repeat of the last one.
    OutOfOrder,
    /// The payload is shorter than its kind needs, or has trailing bytes.
    Payload,
    /// The kind is not one the receiver knows.
    Kind,
}

impl LinkError {
    /// A one-byte code for NAK frames.
    pub const fn code(self) -> u8 {
        match self {
            LinkError::Checksum => 1,
            LinkError::Length => 2,
            LinkError::OutOfOrder => 3,
            LinkError::Payload => 4,
            LinkError::Kind => 5,
        }
    }

    /// The error of a NAK code (unknown codes read as [`LinkError::Kind`]).
    pub const fn from_code(c: u8) -> LinkError {
        match c {
            1 => LinkError::Checksum,
            2 => LinkError::Length,
            3 => LinkError::OutOfOrder,
            4 => LinkError::Payload,
            _ => LinkError::Kind,
        }
    }
}

/// CRC-16/CCITT-FALSE of `data`, continuing from `crc` (start with `0xFFFF`).
pub const fn crc16(mut crc: u16, data: &[u8]) -> u16 {
    let mut rest = data;
    while let [byte, tail @ ..] = rest {
        crc ^= (*byte as u16) << 8;
        let mut b = 0;
        while b < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
            b += 1;
        }
        rest = tail;
    }
    crc
}

/// One received frame. Two frames are equal when their kind, sequence number and valid payload
/// bytes are (the buffer past `len` holds whatever an earlier frame left there).
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// Message kind.
    pub kind: u8,
    /// Sequence number.
    pub seq: u16,
    /// Payload length.
    pub len: u16,
    /// Payload (the first `len` bytes are valid).
    pub payload: [u8; MAX_PAYLOAD],
}

impl PartialEq for Frame {
    fn eq(&self, other: &Frame) -> bool {
        self.kind == other.kind
            && self.seq == other.seq
            && self.len == other.len
            && self.payload() == other.payload()
    }
}

impl Eq for Frame {}

impl Frame {
    /// The valid payload bytes.
    pub fn payload(&self) -> &[u8] {
        let n = (self.len as usize).min(MAX_PAYLOAD);
        self.payload.get(..n).unwrap_or(&[])
    }
}

/// Encodes a frame into `out`; returns the number of bytes written, or `None` if the payload is
/// longer than [`MAX_PAYLOAD`].
pub fn encode(kind: u8, seq: u16, payload: &[u8], out: &mut [u8; MAX_FRAME]) -> Option<usize> {
    let n = payload.len();
    if n > MAX_PAYLOAD {
        return None;
    }
    let [s0, s1] = seq.to_le_bytes();
    let [l0, l1] = (n as u16).to_le_bytes();
    let header = [SYNC0, SYNC1, kind, s0, s1, l0, l1];
    out.get_mut(..HEADER_LEN)?.copy_from_slice(&header);
    out.get_mut(HEADER_LEN..HEADER_LEN + n)?
        .copy_from_slice(payload);
    let crc = crc16(crc16(0xFFFF, header.get(2..)?), payload);
    out.get_mut(HEADER_LEN + n..HEADER_LEN + n + 2)?
        .copy_from_slice(&crc.to_le_bytes());
    Some(HEADER_LEN + n + 2)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Sync0,
    Sync1,
    /// Reading the five header bytes after the sync pair.
    Header(u8),
    Payload(u16),
    Crc(u8),
}

/// A byte-at-a-time frame decoder with a fixed buffer.
#[derive(Debug, Clone)]
pub struct Decoder {
    state: State,
    header: [u8; 5],
    frame: Frame,
    crc: [u8; 2],
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder hunting for a sync pair.
    pub const fn new() -> Decoder {
        Decoder {
            state: State::Sync0,
            header: [0; 5],
            frame: Frame {
                kind: 0,
                seq: 0,
                len: 0,
                payload: [0; MAX_PAYLOAD],
            },
            crc: [0; 2],
        }
    }

    /// Feeds one byte: `Some(Ok)` when a frame is complete and its checksum holds, `Some(Err)`
    /// when one is rejected (the decoder then hunts for the next sync pair), `None` otherwise.
    pub fn push(&mut self, byte: u8) -> Option<Result<&Frame, LinkError>> {
        match self.state {
            State::Sync0 => {
                if byte == SYNC0 {
                    self.state = State::Sync1;
                }
                None
            }
            State::Sync1 => {
                self.state = match byte {
                    SYNC1 => State::Header(0),
                    SYNC0 => State::Sync1,
                    _ => State::Sync0,
                };
                None
            }
            State::Header(i) => {
                if let Some(h) = self.header.get_mut(i as usize) {
                    *h = byte;
                }
                if i < 4 {
                    self.state = State::Header(i + 1);
                    return None;
                }
                let [k, s0, s1, l0, l1] = self.header;
                let len = u16::from_le_bytes([l0, l1]);
                if len as usize > MAX_PAYLOAD {
                    self.state = State::Sync0;
                    return Some(Err(LinkError::Length));
                }
                self.frame.kind = k;
                self.frame.seq = u16::from_le_bytes([s0, s1]);
                self.frame.len = len;
                self.state = if len == 0 {
                    State::Crc(0)
                } else {
                    State::Payload(0)
                };
                None
            }
            State::Payload(i) => {
                if let Some(p) = self.frame.payload.get_mut(i as usize) {
                    *p = byte;
                }
                self.state = if i + 1 >= self.frame.len {
                    State::Crc(0)
                } else {
                    State::Payload(i + 1)
                };
                None
            }
            State::Crc(0) => {
                self.crc[0] = byte;
                self.state = State::Crc(1);
                None
            }
            State::Crc(_) => {
                self.crc[1] = byte;
                self.state = State::Sync0;
                let want = crc16(crc16(0xFFFF, &self.header), self.frame.payload());
                if u16::from_le_bytes(self.crc) == want {
                    Some(Ok(&self.frame))
                } else {
                    Some(Err(LinkError::Checksum))
                }
            }
        }
    }
}

/// What a receiver does with a request's sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqVerdict {
    /// The next number: process it.
    Next,
    /// The last number again: the sender missed the reply; resend it without processing again.
    Repeat,
}

/// The request stream's order check: the first frame may carry any number, each later one must be
/// the next (wrapping) or a repeat of the last.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqCheck {
    last: Option<u16>,
}

impl SeqCheck {
    /// A check that has seen no request yet.
    pub const fn new() -> SeqCheck {
        SeqCheck { last: None }
    }

    /// Checks `seq` and, if it is the next one, accepts it.
    pub fn check(&mut self, seq: u16) -> Result<SeqVerdict, LinkError> {
        match self.last {
            None => {
                self.last = Some(seq);
                Ok(SeqVerdict::Next)
            }
            Some(l) if seq == l.wrapping_add(1) => {
                self.last = Some(seq);
                Ok(SeqVerdict::Next)
            }
            Some(l) if seq == l => Ok(SeqVerdict::Repeat),
            Some(_) => Err(LinkError::OutOfOrder),
        }
    }

    /// The number the next request must carry (0 before the first).
    pub fn expected(&self) -> u16 {
        self.last.map_or(0, |l| l.wrapping_add(1))
    }
}

/// Appends bytes to a payload buffer (the fields' encodings are [`Wire`]'s).
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut [u8],
    len: usize,
    overflow: bool,
}

impl<'a> Writer<'a> {
    /// A writer filling `buf` from the start.
    pub fn new(buf: &'a mut [u8]) -> Writer<'a> {
        Writer {
            buf,
            len: 0,
            overflow: false,
        }
    }

    /// Appends raw bytes (sets the overflow flag instead of writing past the end).
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        match self.buf.get_mut(self.len..self.len + b.len()) {
            Some(dst) => {
                dst.copy_from_slice(b);
                self.len += b.len();
            }
            None => self.overflow = true,
        }
        self
    }
    /// Appends a `u8`.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.bytes(&[v])
    }
    /// Bytes written, or `None` if anything did not fit.
    pub fn finish(&self) -> Option<usize> {
        (!self.overflow).then_some(self.len)
    }
}

/// Takes bytes from a payload (the fields' decodings are [`Wire`]'s); a short payload is an
/// error.
#[derive(Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `buf`.
    pub fn new(buf: &'a [u8]) -> Reader<'a> {
        Reader { buf, pos: 0 }
    }
    /// Takes `n` raw bytes.
    pub fn bytes(&mut self, n: usize) -> Result<&'a [u8], LinkError> {
        let s = self
            .buf
            .get(self.pos..self.pos + n)
            .ok_or(LinkError::Payload)?;
        self.pos += n;
        Ok(s)
    }
    /// Takes a `u8`.
    pub fn u8(&mut self) -> Result<u8, LinkError> {
        let b = self.bytes(1)?;
        b.first().copied().ok_or(LinkError::Payload)
    }
    /// Succeeds only if every byte was taken.
    pub fn end(&self) -> Result<(), LinkError> {
        if self.pos == self.buf.len() {
            Ok(())
        } else {
            Err(LinkError::Payload)
        }
    }
}

/// The one-byte code of a HAL read result: 0 for success, else the error kind.
pub const fn status_code(r: Result<(), ErrorKind>) -> u8 {
    match r {
        Ok(()) => 0,
        Err(ErrorKind::Timeout) => 1,
        Err(ErrorKind::Stale) => 2,
        Err(ErrorKind::Corrupt) => 3,
        Err(ErrorKind::OutOfRange) => 4,
        Err(ErrorKind::Disconnected) => 5,
        // `Other`, and any kind a later `hal` adds (the enum is non-exhaustive).
        Err(_) => 6,
    }
}

/// The HAL read result of a status code (unknown codes are [`ErrorKind::Other`]).
pub const fn status_from_code(c: u8) -> Result<(), ErrorKind> {
    match c {
        0 => Ok(()),
        1 => Err(ErrorKind::Timeout),
        2 => Err(ErrorKind::Stale),
        3 => Err(ErrorKind::Corrupt),
        4 => Err(ErrorKind::OutOfRange),
        5 => Err(ErrorKind::Disconnected),
        _ => Err(ErrorKind::Other),
    }
}

/// A value with one wire layout: [`Wire::put`] and [`Wire::take`] come from one declaration
/// (the impls below for the primitives, and `wire_struct!` for a struct: its fields in order),
/// so the encoder and the decoder of a message cannot disagree.
pub trait Wire: Sized {
    /// Appends the value.
    fn put(&self, w: &mut Writer<'_>);
    /// Takes the value (a short payload is [`LinkError::Payload`]).
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError>;
}

macro_rules! wire_primitive {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            fn put(&self, w: &mut Writer<'_>) {
                w.bytes(&self.to_le_bytes());
            }
            fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
                const N: usize = core::mem::size_of::<$t>();
                let mut b = [0u8; N];
                b.copy_from_slice(r.bytes(N)?);
                Ok(<$t>::from_le_bytes(b))
            }
        }
    )*};
}
// Little-endian; floats by their bit pattern (`to_le_bytes`), so NaN survives.
wire_primitive!(u8, u16, i16, u32, i32, u64, f32, f64);

/// One byte, 0 or 1; any other byte reads as true.
impl Wire for bool {
    fn put(&self, w: &mut Writer<'_>) {
        w.u8(*self as u8);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
        Ok(r.u8()? != 0)
    }
}

/// The elements in order.
impl<T: Wire + Copy + Default, const N: usize> Wire for [T; N] {
    fn put(&self, w: &mut Writer<'_>) {
        for v in self {
            v.put(w);
        }
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
        let mut out = [T::default(); N];
        for v in &mut out {
            *v = T::take(r)?;
        }
        Ok(out)
    }
}

/// A HAL read result: its [`status_code`], then the value (the default one after an error, so
/// the payload has one length).
impl<T: Wire + Default> Wire for Result<T, ErrorKind> {
    fn put(&self, w: &mut Writer<'_>) {
        w.u8(status_code(self.as_ref().map(|_| ()).map_err(|e| *e)));
        match self {
            Ok(v) => v.put(w),
            Err(_) => T::default().put(w),
        }
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
        let status = status_from_code(r.u8()?);
        let v = T::take(r)?;
        Ok(status.map(|()| v))
    }
}

/// A flag byte (as `bool`), then the value (the default one for `None`).
impl<T: Wire + Default> Wire for Option<T> {
    fn put(&self, w: &mut Writer<'_>) {
        self.is_some().put(w);
        match self {
            Some(v) => v.put(w),
            None => T::default().put(w),
        }
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
        let some = bool::take(r)?;
        let v = T::take(r)?;
        Ok(some.then_some(v))
    }
}

/// Nothing: an empty payload.
impl Wire for () {
    fn put(&self, _: &mut Writer<'_>) {}
    fn take(_: &mut Reader<'_>) -> Result<Self, LinkError> {
        Ok(())
    }
}

macro_rules! wire_tuple {
    ($($name:ident),+) => {
        /// The elements in order.
        impl<$($name: Wire),+> Wire for ($($name,)+) {
            #[allow(non_snake_case)]
            fn put(&self, w: &mut Writer<'_>) {
                let ($($name,)+) = self;
                $( $name.put(w); )+
            }
            fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
                Ok(($( $name::take(r)?, )+))
            }
        }
    };
}
wire_tuple!(A, B);
wire_tuple!(A, B, C);

/// [`Wire`] for a struct, its fields in the order listed: every field (a missing one does not
/// compile), or with a trailing `..` the listed ones and the rest from `Default` (not on the
/// wire).
macro_rules! wire_struct {
    ($t:ty { $($f:ident),+ $(,)? }) => {
        $crate::link::wire_struct!(@impl $t { $($f),+ } {});
    };
    ($t:ty { $($f:ident),+ , .. }) => {
        $crate::link::wire_struct!(@impl $t { $($f),+ } { ..Default::default() });
    };
    (@impl $t:ty { $($f:ident),+ } { $($rest:tt)* }) => {
        impl $crate::link::Wire for $t {
            fn put(&self, w: &mut $crate::link::Writer<'_>) {
                $( $crate::link::Wire::put(&self.$f, w); )+
            }
            fn take(
                r: &mut $crate::link::Reader<'_>,
            ) -> Result<Self, $crate::link::LinkError> {
                Ok(Self { $( $f: $crate::link::Wire::take(r)?, )+ $($rest)* })
            }
        }
    };
}
pub(crate) use wire_struct;

wire_struct!(Instant { ticks });
wire_struct!(ImuSample {
    orientation_wxyz,
    angular_rate_rps,
    accel_mps2
});
wire_struct!(Wrench { force_n, torque_nm });
wire_struct!(SensorFrame {
    seq,
    stamp,
    joint_position_rad,
    joint_load_n,
    imu,
    feet
});
wire_struct!(LoadFrame { seq, load_counts });
// The command's sequence number is the writer's own counter on each side, not sent.
wire_struct!(ValveCommand {
    valve_counts,
    isolate,
    ..
});

/// Encoded size of a [`SensorFrame`].
pub const SENSOR_FRAME_LEN: usize = 4 + 8 + 4 * (2 * N_JOINTS + 10 + 6 * N_FEET);

/// `v` as a whole payload in `buf`; its length, or `None` if it does not fit.
pub fn encode_payload<T: Wire>(v: &T, buf: &mut [u8; MAX_PAYLOAD]) -> Option<usize> {
    let mut w = Writer::new(buf);
    v.put(&mut w);
    w.finish()
}

/// A whole payload as one `T` (bytes left over are [`LinkError::Payload`]).
pub fn decode_payload<T: Wire>(payload: &[u8]) -> Result<T, LinkError> {
    let mut r = Reader::new(payload);
    let v = T::take(&mut r)?;
    r.end()?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame_bytes(kind: u8, seq: u16, payload: &[u8]) -> Vec<u8> {
        let mut out = [0u8; MAX_FRAME];
        let n = encode(kind, seq, payload, &mut out).unwrap();
        out[..n].to_vec()
    }

    /// (kind, seq, payload) of each decoded frame, or why it was rejected.
    type Decoded = Result<(u8, u16, Vec<u8>), LinkError>;

    /// The last frame a decoder yields for `bytes`.
    fn last_frame(d: &mut Decoder, bytes: &[u8]) -> Option<Frame> {
        let mut last = None;
        for &b in bytes {
            if let Some(Ok(f)) = d.push(b) {
                last = Some(*f);
            }
        }
        last
    }

    #[test]
    fn frames_compare_by_their_valid_bytes_only() {
        // Found by the link_decoder fuzz target: a short frame decoded after a long one kept the
        // long one's bytes past its length in the buffer, and compared unequal to the same
        // frame decoded fresh.
        let mut used = Decoder::new();
        last_frame(&mut used, &frame_bytes(2, 0, &[7; 60])).unwrap();
        let short = frame_bytes(4, 1, &[1, 2]);
        let a = last_frame(&mut used, &short).unwrap();
        let b = last_frame(&mut Decoder::new(), &short).unwrap();
        assert_ne!(a.payload, b.payload, "the buffers differ past the length");
        assert_eq!(a, b);
        let other = last_frame(&mut Decoder::new(), &frame_bytes(4, 1, &[1, 3])).unwrap();
        assert_ne!(a, other);
    }

    fn decode_all(bytes: &[u8]) -> Vec<Decoded> {
        let mut d = Decoder::new();
        let mut got = Vec::new();
        for b in bytes {
            if let Some(r) = d.push(*b) {
                got.push(r.map(|f| (f.kind, f.seq, f.payload().to_vec())));
            }
        }
        got
    }

    #[test]
    fn crc_matches_the_standard_check_value() {
        // CRC-16/CCITT-FALSE of "123456789" is 0x29B1 (the catalogue's check value).
        assert_eq!(crc16(0xFFFF, b"123456789"), 0x29B1);
    }

    #[test]
    fn frames_round_trip_through_garbage() {
        let mut bytes = vec![0x00, SYNC0, 0x13, SYNC0];
        bytes.extend(frame_bytes(3, 7, &[1, 2, 3]));
        bytes.extend([SYNC1, 0xFF]);
        bytes.extend(frame_bytes(4, 8, &[]));
        let got = decode_all(&bytes);
        assert_eq!(got, vec![Ok((3, 7, vec![1, 2, 3])), Ok((4, 8, vec![]))]);
    }

    #[test]
    fn every_single_bit_flip_is_rejected_or_resynchronised() {
        let payload: Vec<u8> = (0..40).collect();
        let good = frame_bytes(1, 300, &payload);
        for bit in 0..good.len() * 8 {
            let mut bad = good.clone();
            bad[bit / 8] ^= 1 << (bit % 8);
            // The corrupted frame followed by a good one: the corrupted one is never accepted,
            // and the good one after it always is.
            let mut stream = bad.clone();
            stream.extend(frame_bytes(1, 301, &payload));
            let got = decode_all(&stream);
            assert!(
                !got.iter().any(|r| matches!(r, Ok((_, 300, _)))),
                "bit {bit}: corrupted frame accepted"
            );
            let last = got.last().cloned();
            if bit / 8 >= 5 && bit / 8 < 7 {
                // A flipped length field can swallow the next frame's bytes as payload; the
                // decoder must still report an error, never a false frame.
                assert!(
                    got.iter()
                        .all(|r| r.is_err() || matches!(r, Ok((_, 301, _)))),
                    "bit {bit}: {got:?}"
                );
            } else {
                assert_eq!(last, Some(Ok((1, 301, payload.clone()))), "bit {bit}");
            }
        }
    }

    #[test]
    fn oversize_length_is_rejected() {
        let mut bytes = vec![SYNC0, SYNC1, 1, 0, 0];
        bytes.extend(((MAX_PAYLOAD + 1) as u16).to_le_bytes());
        assert_eq!(decode_all(&bytes), vec![Err(LinkError::Length)]);
        let mut out = [0u8; MAX_FRAME];
        assert_eq!(encode(1, 0, &[0; MAX_PAYLOAD + 1], &mut out), None);
    }

    #[test]
    fn sequence_check_accepts_next_and_repeat_only() {
        let mut s = SeqCheck::default();
        assert_eq!(s.check(u16::MAX), Ok(SeqVerdict::Next));
        assert_eq!(s.check(0), Ok(SeqVerdict::Next), "wraps");
        assert_eq!(s.check(0), Ok(SeqVerdict::Repeat));
        assert_eq!(s.check(2), Err(LinkError::OutOfOrder));
        assert_eq!(s.check(u16::MAX), Err(LinkError::OutOfOrder));
        assert_eq!(s.expected(), 1);
        assert_eq!(s.check(1), Ok(SeqVerdict::Next));
    }

    #[test]
    fn hal_frames_round_trip_bit_exactly() {
        let mut f = SensorFrame {
            seq: 99,
            stamp: Instant { ticks: 1 << 40 },
            ..SensorFrame::default()
        };
        for (i, v) in f.joint_position_rad.iter_mut().enumerate() {
            *v = i as f32 * 0.1 - 0.7;
        }
        f.joint_load_n[3] = f32::NAN;
        f.imu.orientation_wxyz = [1.0, -0.0, 1e-30, 3.5];
        f.feet[1].torque_nm = [4.0, -5.0, 6.0];
        let mut buf = [0u8; MAX_PAYLOAD];
        let mut w = Writer::new(&mut buf);
        f.put(&mut w);
        let n = w.finish().unwrap();
        assert_eq!(n, SENSOR_FRAME_LEN);
        let mut r = Reader::new(&buf[..n]);
        let g = SensorFrame::take(&mut r).unwrap();
        r.end().unwrap();
        assert!(g.joint_load_n[3].is_nan());
        let bits = |f: &SensorFrame| {
            let mut b = [0u8; MAX_PAYLOAD];
            let mut w = Writer::new(&mut b);
            f.put(&mut w);
            b
        };
        assert_eq!(bits(&f), bits(&g));
        // A short payload is an error.
        let mut r = Reader::new(&buf[..n - 1]);
        assert_eq!(SensorFrame::take(&mut r), Err(LinkError::Payload));

        let mut l = LoadFrame {
            seq: 5,
            ..LoadFrame::default()
        };
        l.load_counts[14] = -123_456;
        let mut w = Writer::new(&mut buf);
        l.put(&mut w);
        let n = w.finish().unwrap();
        assert_eq!(LoadFrame::take(&mut Reader::new(&buf[..n])).unwrap(), l);

        let mut c = ValveCommand::default();
        c.valve_counts[0] = -32000;
        c.valve_counts[14] = 32000;
        c.isolate = 1 << 14;
        let mut w = Writer::new(&mut buf);
        c.put(&mut w);
        let n = w.finish().unwrap();
        assert_eq!(ValveCommand::take(&mut Reader::new(&buf[..n])).unwrap(), c);
    }

    #[test]
    fn writer_reports_overflow() {
        let mut buf = [0u8; 3];
        let mut w = Writer::new(&mut buf);
        1u16.put(&mut w);
        2u16.put(&mut w);
        assert_eq!(w.finish(), None);
    }

    #[test]
    fn status_codes_round_trip() {
        for k in [
            ErrorKind::Timeout,
            ErrorKind::Stale,
            ErrorKind::Corrupt,
            ErrorKind::OutOfRange,
            ErrorKind::Disconnected,
            ErrorKind::Other,
        ] {
            assert_eq!(status_from_code(status_code(Err(k))), Err(k));
        }
        assert_eq!(status_from_code(status_code(Ok(()))), Ok(()));
    }
}
