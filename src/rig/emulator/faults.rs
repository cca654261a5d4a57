//! Fault injection: per frame, from one seeded generator (the simulator's [`NoiseGen`]).

use crate::sim::NoiseGen;
use serde::Serialize;

/// Fault injection rates, each a probability per frame in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Faults {
    pub corrupt_rate: f64,
    pub drop_rate: f64,
    pub garbage_rate: f64,
    pub seed: u64,
}

impl Faults {
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("corrupt-rate", self.corrupt_rate),
            ("drop-rate", self.drop_rate),
            ("garbage-rate", self.garbage_rate),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!(
                    "{name} must be a probability between 0 and 1, got {v}"
                ));
            }
        }
        Ok(())
    }
}

/// Applies [`Faults`] to encoded frames, drawing from a generator seeded by
/// [`Faults::seed`]. The draws come in a fixed order per frame (drop, garbage, corruption),
/// so a seed gives the same faults on every run.
#[derive(Debug, Clone)]
pub(super) struct FaultInjector {
    faults: Faults,
    rng: NoiseGen,
}

impl FaultInjector {
    pub(super) fn new(faults: Faults) -> FaultInjector {
        FaultInjector {
            faults,
            rng: NoiseGen::new(faults.seed ^ 0x5EED_F00D),
        }
    }

    fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.rng.uniform() < p
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.rng.next_u64() % n as u64) as usize
    }

    /// Whether to drop the next frame.
    pub(super) fn drop_frame(&mut self) -> bool {
        self.chance(self.faults.drop_rate)
    }

    /// Appends a burst of 1 to 32 random bytes and a delimiter to `out` (before the frame),
    /// or nothing; true if it did.
    pub(super) fn garbage(&mut self, out: &mut Vec<u8>) -> bool {
        if !self.chance(self.faults.garbage_rate) {
            return false;
        }
        let n = 1 + self.below(32);
        for _ in 0..n {
            out.push(self.rng.next_u64() as u8);
        }
        out.push(0);
        true
    }

    /// Flips bits of one byte of `frame` (an encoded frame with its delimiter, which is left
    /// alone), never into a zero, so exactly one frame is spoiled; true if it did.
    pub(super) fn corrupt(&mut self, frame: &mut [u8]) -> bool {
        if frame.len() < 2 || !self.chance(self.faults.corrupt_rate) {
            return false;
        }
        let i = self.below(frame.len() - 1);
        let b = frame[i];
        let mut mask = 1u8 << self.below(8);
        if b ^ mask == 0 {
            mask = mask.rotate_left(1);
        }
        frame[i] = b ^ mask;
        true
    }
}
