//! A growing oscillation: the amplitude of each cycle (the largest |x| between two upward
//! crossings of the band `+-hysteresis`) larger than the last by at least `ratio`, for
//! `cycles` cycles in a row, the last above `floor`.

/// Watches one axis for a growing oscillation.
#[derive(Debug, Clone)]
pub struct GrowthDetector {
    floor: f64,
    ratio: f64,
    cycles: usize,
    hysteresis: f64,
    /// -1 below the band, +1 above, 0 not yet seen outside it.
    side: i8,
    peak: f64,
    prev_amp: Option<f64>,
    run: usize,
    run_start_amp: f64,
}

/// What the detector saw: the cycles that grew in a row, the amplitude they grew from and to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Growth {
    pub cycles: usize,
    pub from: f64,
    pub to: f64,
}

impl GrowthDetector {
    pub fn new(floor: f64, ratio: f64, cycles: usize) -> GrowthDetector {
        GrowthDetector {
            floor,
            ratio,
            cycles: cycles.max(1),
            hysteresis: 0.1 * floor,
            side: 0,
            peak: 0.0,
            prev_amp: None,
            run: 0,
            run_start_amp: 0.0,
        }
    }

    pub fn reset(&mut self) {
        self.side = 0;
        self.peak = 0.0;
        self.prev_amp = None;
        self.run = 0;
        self.run_start_amp = 0.0;
    }

    /// One sample; a growth when this sample closes the cycle that makes it.
    pub fn push(&mut self, x: f64) -> Option<Growth> {
        if !x.is_finite() {
            return None;
        }
        self.peak = self.peak.max(x.abs());
        if x < -self.hysteresis {
            self.side = -1;
            return None;
        }
        if x <= self.hysteresis || self.side != -1 {
            if x > self.hysteresis && self.side == 0 {
                self.side = 1;
            }
            return None;
        }
        // An upward crossing: a cycle ends.
        self.side = 1;
        let amp = std::mem::take(&mut self.peak);
        let out = match self.prev_amp {
            Some(prev) if amp > prev * self.ratio => {
                if self.run == 0 {
                    self.run_start_amp = prev;
                }
                self.run += 1;
                (self.run >= self.cycles && amp >= self.floor).then_some(Growth {
                    cycles: self.run,
                    from: self.run_start_amp,
                    to: amp,
                })
            }
            _ => {
                self.run = 0;
                None
            }
        };
        self.prev_amp = Some(amp);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(
        d: &mut GrowthDetector,
        growth_per_cycle: f64,
        a0: f64,
        cycles: usize,
    ) -> Option<Growth> {
        let per = 200;
        let mut seen = None;
        for k in 0..cycles * per {
            let c = k as f64 / per as f64;
            let x = a0 * growth_per_cycle.powf(c) * (std::f64::consts::TAU * c).sin();
            if let Some(g) = d.push(x) {
                seen.get_or_insert(g);
            }
        }
        seen
    }

    #[test]
    fn a_growing_oscillation_is_seen_and_a_decaying_or_steady_one_is_not() {
        // 10 % a cycle from 1 mm: 4 growing cycles in a row above the 1 mm floor.
        let g = run(&mut GrowthDetector::new(1e-3, 1.05, 4), 1.10, 1e-3, 10).expect("growth");
        assert_eq!(g.cycles, 4);
        assert!(g.to > g.from * 1.05_f64.powi(4), "{g:?}");
        // Steady (an LCO) and decaying: never.
        assert_eq!(
            run(&mut GrowthDetector::new(1e-3, 1.05, 4), 1.0, 5e-3, 20),
            None
        );
        assert_eq!(
            run(&mut GrowthDetector::new(1e-3, 1.05, 4), 0.9, 5e-3, 20),
            None
        );
        // Growing but below the floor (noise, a small start): not yet.
        assert_eq!(
            run(&mut GrowthDetector::new(1e-3, 1.05, 4), 1.10, 1e-5, 10),
            None
        );
    }
}
