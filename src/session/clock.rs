//! Console clocks: the wall clock for the live console, a virtual clock for headless runs.

use std::cell::Cell;
use std::time::Instant;

/// Seconds since the console started.
pub trait Clock {
    fn now_s(&self) -> f64;
}

/// Real time since creation.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    start: Instant,
}

impl WallClock {
    pub fn new() -> WallClock {
        WallClock {
            start: Instant::now(),
        }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        WallClock::new()
    }
}

impl Clock for WallClock {
    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
}

/// A clock that moves only when told to (headless runs, tests, benches): counted in whole
/// microseconds so that repeated steps do not accumulate rounding.
#[derive(Debug, Default)]
pub struct VirtualClock {
    micros: Cell<u64>,
}

impl VirtualClock {
    pub fn new() -> VirtualClock {
        VirtualClock::default()
    }

    pub fn advance_us(&self, us: u64) {
        self.micros.set(self.micros.get() + us);
    }

    pub fn micros(&self) -> u64 {
        self.micros.get()
    }
}

impl Clock for VirtualClock {
    fn now_s(&self) -> f64 {
        self.micros.get() as f64 * 1e-6
    }
}
