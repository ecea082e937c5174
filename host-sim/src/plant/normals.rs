//! The sensor model's standard normal draws: one generator, one order, drawn either where they
//! are needed or ahead on a thread of their own. Both give the same numbers in the same order, so
//! a run is the same to the bit either way; drawing ahead takes the draws (about a tenth of a
//! closed-loop step: ~50 per 20 kHz physics step) off the loop's thread when a core is idle, as
//! in `host-sim push`.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};

/// A standard normal sample (the ziggurat method of `rand_distr`: a table lookup and a compare
/// for ~99 % of the samples; Box-Muller's logarithm and cosine per sample were a fifth of a
/// closed-loop run).
fn gauss(r: &mut ChaCha8Rng) -> f64 {
    r.sample(rand_distr::StandardNormal)
}

/// Draws per block handed over by the drawing thread (~80 physics steps' worth).
const BLOCK: usize = 4096;
/// Blocks the drawing thread may be ahead by.
const DEPTH: usize = 4;

/// A stream of standard normal draws from one generator.
#[derive(Debug)]
pub struct Normals(Source);

#[derive(Debug)]
enum Source {
    /// Drawn when asked for.
    Inline(ChaCha8Rng),
    /// Drawn ahead by another thread.
    Ahead(Ahead),
}

/// The receiving end of a drawing thread.
#[derive(Debug)]
struct Ahead {
    /// In a mutex only to be `Sync` (a closed loop is shared with the output threads); reached
    /// through `get_mut`, never locked.
    blocks: Mutex<Receiver<Block>>,
    /// Used blocks' buffers back to the thread, so that it allocates only its first few.
    spent: SyncSender<Vec<f64>>,
    block: Block,
    /// The next draw's index in `block`.
    pos: usize,
}

/// Consecutive draws and the generator's state before the first of them.
#[derive(Debug)]
struct Block {
    start: ChaCha8Rng,
    draws: Vec<f64>,
}

impl Block {
    /// The generator's state after `n` of this block's draws.
    fn state_after(&self, n: usize) -> ChaCha8Rng {
        let mut r = self.start.clone();
        for _ in 0..n {
            gauss(&mut r);
        }
        r
    }
}

impl Normals {
    /// Draws from `rng`, where they are needed.
    pub fn new(rng: ChaCha8Rng) -> Normals {
        Normals(Source::Inline(rng))
    }

    /// The next draw.
    #[inline]
    pub fn draw(&mut self) -> f64 {
        // At most two turns: a refill leaves a full block or an inline generator.
        loop {
            match &mut self.0 {
                Source::Inline(r) => return gauss(r),
                Source::Ahead(a) if a.pos < a.block.draws.len() => {
                    a.pos += 1;
                    return a.block.draws[a.pos - 1];
                }
                Source::Ahead(_) => self.refill(),
            }
        }
    }

    /// Three draws, in order, as a vector.
    #[inline]
    pub fn draw3(&mut self) -> nalgebra::Vector3<f64> {
        let x = self.draw();
        let y = self.draw();
        nalgebra::Vector3::new(x, y, self.draw())
    }

    /// From now on, draws ahead on a thread of its own (no change if it already does, or if the
    /// thread cannot be started). The same numbers as [`Normals::draw`] would draw here.
    pub fn draw_ahead(&mut self) {
        let Source::Inline(rng) = &self.0 else {
            return;
        };
        let here = rng.clone();
        let mut rng = rng.clone();
        let (tx, blocks) = sync_channel::<Block>(DEPTH);
        let (spent, spent_rx) = sync_channel::<Vec<f64>>(DEPTH + 2);
        let started = std::thread::Builder::new()
            .name("sensor-noise".into())
            .spawn(move || {
                loop {
                    let mut draws = match spent_rx.try_recv() {
                        Ok(v) => v,
                        Err(TryRecvError::Empty) => Vec::with_capacity(BLOCK),
                        Err(TryRecvError::Disconnected) => return,
                    };
                    draws.clear();
                    let start = rng.clone();
                    draws.extend((0..BLOCK).map(|_| gauss(&mut rng)));
                    // The receiver gone (its `Normals` dropped) ends the thread.
                    if tx.send(Block { start, draws }).is_err() {
                        return;
                    }
                }
            });
        if started.is_ok() {
            // An empty block at the generator's current state: the first `draw` takes the
            // thread's first block.
            self.0 = Source::Ahead(Ahead {
                blocks: Mutex::new(blocks),
                spent,
                block: Block {
                    start: here,
                    draws: Vec::new(),
                },
                pos: 0,
            });
        }
    }

    /// Whether draws come from another thread.
    pub fn is_ahead(&self) -> bool {
        matches!(self.0, Source::Ahead(_))
    }

    /// Takes the drawing thread's next block; if the thread is gone (it never stops while its
    /// receiver lives, but if it did), goes back to drawing inline from where the draws stopped.
    fn refill(&mut self) {
        let Source::Ahead(a) = &mut self.0 else {
            return;
        };
        let blocks = a.blocks.get_mut().unwrap_or_else(|e| e.into_inner());
        match blocks.recv() {
            Ok(next) => {
                let used = std::mem::replace(&mut a.block, next);
                // A full return channel only costs the thread an allocation.
                let _ = a.spent.try_send(used.draws);
                a.pos = 0;
            }
            Err(_) => {
                let rng = a.block.state_after(a.block.draws.len());
                self.0 = Source::Inline(rng);
            }
        }
    }

    /// The generator's state at the next draw.
    fn state(&self) -> ChaCha8Rng {
        match &self.0 {
            Source::Inline(r) => r.clone(),
            Source::Ahead(a) => a.block.state_after(a.pos),
        }
    }
}

/// A copy that continues with the same draws, inline (a drawing thread is not shared).
impl Clone for Normals {
    fn clone(&self) -> Normals {
        Normals::new(self.state())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn first(n: usize, mut s: Normals) -> Vec<f64> {
        (0..n).map(|_| s.draw()).collect()
    }

    #[test]
    fn drawing_ahead_gives_the_same_draws_in_the_same_order() {
        let n = 3 * BLOCK + 17;
        let inline = first(n, Normals::new(ChaCha8Rng::seed_from_u64(7)));
        let mut ahead = Normals::new(ChaCha8Rng::seed_from_u64(7));
        // Switched after some inline draws, as a run that starts the thread late would.
        let mut got: Vec<f64> = (0..5).map(|_| ahead.draw()).collect();
        ahead.draw_ahead();
        assert!(ahead.is_ahead());
        got.extend((5..n).map(|_| ahead.draw()));
        assert_eq!(
            inline.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            got.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        // Not all equal (a stream of one value would pass the comparison too).
        assert!(inline.windows(2).all(|w| w[0] != w[1]));
    }

    #[test]
    fn a_clone_of_a_stream_drawn_ahead_continues_it_inline() {
        let mut ahead = Normals::new(ChaCha8Rng::seed_from_u64(11));
        ahead.draw_ahead();
        for _ in 0..(BLOCK + 100) {
            ahead.draw();
        }
        let copy = ahead.clone();
        assert!(!copy.is_ahead());
        let (a, b) = (first(2 * BLOCK, ahead), first(2 * BLOCK, copy));
        assert_eq!(a, b);
    }
}
