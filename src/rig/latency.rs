//! The host loop's latency: from a sample frame's arrival (the read from the port that
//! completed it) to the departure of the flap command sent in answer (its write to the port
//! returned). [`RigLink`](super::RigLink) records it for every flap command it can match to
//! a sample; [`bench_over_emulator`] measures it over the emulator's pseudo-terminal.

use serde::Serialize;

/// How many of the latest latencies the percentiles are taken over.
pub const LATENCY_WINDOW: usize = 2048;

/// The loop latency, microseconds: over every command (`count`, `mean_us`, `max_us`) and
/// over the latest [`LATENCY_WINDOW`] (`p99_us`, `window_max_us`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct LatencySummary {
    /// Commands measured.
    pub count: u64,
    pub mean_us: f64,
    /// 99th percentile of the window.
    pub p99_us: f64,
    pub max_us: f64,
    /// Largest in the window (the recent worst, which `max_us` keeps for the whole run).
    pub window_max_us: f64,
    /// The latest.
    pub last_us: f64,
}

/// Keeps the count, sum and maximum, and a ring of the latest latencies.
#[derive(Debug, Clone)]
pub struct LatencyRecorder {
    ring: Vec<f64>,
    pos: usize,
    count: u64,
    sum_us: f64,
    max_us: f64,
    last_us: f64,
}

impl Default for LatencyRecorder {
    fn default() -> Self {
        LatencyRecorder {
            ring: Vec::with_capacity(LATENCY_WINDOW),
            pos: 0,
            count: 0,
            sum_us: 0.0,
            max_us: 0.0,
            last_us: 0.0,
        }
    }
}

impl LatencyRecorder {
    pub fn record(&mut self, us: f64) {
        if !us.is_finite() || us < 0.0 {
            return;
        }
        if self.ring.len() < LATENCY_WINDOW {
            self.ring.push(us);
        } else {
            self.ring[self.pos] = us;
        }
        self.pos = (self.pos + 1) % LATENCY_WINDOW;
        self.count += 1;
        self.sum_us += us;
        self.max_us = self.max_us.max(us);
        self.last_us = us;
    }

    pub fn summary(&self) -> LatencySummary {
        if self.count == 0 {
            return LatencySummary::default();
        }
        let mut w = self.ring.clone();
        w.sort_by(f64::total_cmp);
        // The nearest-rank 99th percentile.
        let rank = ((0.99 * w.len() as f64).ceil() as usize).clamp(1, w.len());
        LatencySummary {
            count: self.count,
            mean_us: self.sum_us / self.count as f64,
            p99_us: w[rank - 1],
            max_us: self.max_us,
            window_max_us: w[w.len() - 1],
            last_us: self.last_us,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_known_latencies() {
        let mut r = LatencyRecorder::default();
        assert_eq!(r.summary(), LatencySummary::default());
        for i in 1..=100 {
            r.record(i as f64);
        }
        r.record(f64::NAN);
        let s = r.summary();
        assert_eq!(s.count, 100);
        assert_eq!(s.mean_us, 50.5);
        assert_eq!(s.p99_us, 99.0);
        assert_eq!(s.max_us, 100.0);
        assert_eq!(s.last_us, 100.0);
        // The window forgets, the maximum does not.
        for _ in 0..LATENCY_WINDOW {
            r.record(1.0);
        }
        let s = r.summary();
        assert_eq!((s.p99_us, s.window_max_us, s.max_us), (1.0, 1.0, 100.0));
    }
}
