//! The loop's timing: the latency of each step (a sample's arrival to its command's
//! departure) over the last [`TIMING_WINDOW`] steps, and the deadline misses.

use std::collections::VecDeque;

/// Steps the latency statistics are taken over.
pub const TIMING_WINDOW: usize = 256;

/// The latency of the last steps, s.
#[derive(Debug, Clone)]
pub struct LoopTiming {
    buf: [f64; TIMING_WINDOW],
    len: usize,
    next: usize,
    /// Sample times of the deadline misses within the miss window, oldest first.
    misses: VecDeque<f64>,
    total_misses: u64,
    steps: u64,
}

/// The latency now: mean, largest and jitter (standard deviation) over the window, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingSummary {
    pub steps: usize,
    pub mean_s: f64,
    pub max_s: f64,
    pub jitter_s: f64,
    pub total_misses: u64,
}

impl Default for LoopTiming {
    fn default() -> Self {
        LoopTiming {
            buf: [0.0; TIMING_WINDOW],
            len: 0,
            next: 0,
            misses: VecDeque::with_capacity(64),
            total_misses: 0,
            steps: 0,
        }
    }
}

impl LoopTiming {
    /// One step's latency at sample time `t_s`; `missed` when it came after its deadline.
    pub fn push(&mut self, t_s: f64, latency_s: f64, missed: bool, window_s: f64) {
        let latency_s = if latency_s.is_finite() {
            latency_s.max(0.0)
        } else {
            0.0
        };
        self.buf[self.next] = latency_s;
        self.next = (self.next + 1) % TIMING_WINDOW;
        self.len = (self.len + 1).min(TIMING_WINDOW);
        self.steps += 1;
        if missed {
            self.total_misses += 1;
            if self.misses.len() == self.misses.capacity() {
                self.misses.pop_front();
            }
            self.misses.push_back(t_s);
        }
        while self.misses.front().is_some_and(|&m| m < t_s - window_s) {
            self.misses.pop_front();
        }
    }

    /// Deadline misses within the window ending at the last step.
    pub fn recent_misses(&self) -> usize {
        self.misses.len()
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn summary(&self) -> TimingSummary {
        let v = &self.buf[..self.len];
        if v.is_empty() {
            return TimingSummary {
                steps: 0,
                mean_s: 0.0,
                max_s: 0.0,
                jitter_s: 0.0,
                total_misses: self.total_misses,
            };
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        TimingSummary {
            steps: v.len(),
            mean_s: mean,
            max_s: v.iter().copied().fold(0.0, f64::max),
            jitter_s: var.sqrt(),
            total_misses: self.total_misses,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_jitter_and_misses_over_the_window() {
        let mut t = LoopTiming::default();
        for k in 0..10 {
            // 100 us and 300 us alternately: mean 200 us, standard deviation 100 us.
            let l = if k % 2 == 0 { 100e-6 } else { 300e-6 };
            t.push(k as f64 * 1e-3, l, false, 1.0);
        }
        let s = t.summary();
        assert_eq!(s.steps, 10);
        assert!((s.mean_s - 200e-6).abs() < 1e-12);
        assert!((s.jitter_s - 100e-6).abs() < 1e-12);
        assert!((s.max_s - 300e-6).abs() < 1e-15);
        t.push(0.5, 5e-3, true, 1.0);
        t.push(0.9, 5e-3, true, 1.0);
        assert_eq!(t.recent_misses(), 2);
        // 1.2 s: the miss at 0.5 s fell out of the 1 s window, the count of all stays.
        t.push(1.6, 1e-4, false, 1.0);
        assert_eq!(t.recent_misses(), 1);
        assert_eq!(t.summary().total_misses, 2);
    }
}
