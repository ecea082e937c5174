//! What the fuzz targets share: reading typed values off the fuzzer's bytes.

/// The fuzzer's bytes, taken from the front; past the end every read gives zeros.
#[derive(Debug)]
pub struct Bytes<'a>(pub &'a [u8]);

impl Bytes<'_> {
    /// The next byte.
    pub fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((b, rest)) => {
                self.0 = rest;
                *b
            }
            None => 0,
        }
    }

    /// The next `N` bytes.
    pub fn array<const N: usize>(&mut self) -> [u8; N] {
        [(); N].map(|_| self.u8())
    }

    /// Any f64 bit pattern (NaN, ±inf, subnormals and huge values included).
    pub fn any_f64(&mut self) -> f64 {
        f64::from_le_bytes(self.array())
    }

    /// A value in [-scale, scale]: from one byte, so that the fuzzer reaches ordinary data.
    pub fn small(&mut self, scale: f64) -> f64 {
        (f64::from(self.u8()) / 127.5 - 1.0) * scale
    }

    /// A value in [-scale, scale], or (when the selector byte says so) any bit pattern.
    pub fn value(&mut self, scale: f64) -> f64 {
        if self.u8() < 32 {
            self.any_f64()
        } else {
            self.small(scale)
        }
    }

    /// What is left.
    pub fn rest(&self) -> &[u8] {
        self.0
    }
}
