//! The envelope of a response after a kick, one value per half cycle, and what a sweep point
//! decides from it: whether it has been steady within a tolerance for N cycles (an LCO), its
//! growth per cycle while it settles, its level and cycle-to-cycle spread over the last N
//! cycles, and whether an LCO that was steady left its level and settled at another (a
//! semi-stable LCO that jumps, the dissertation's Figs 58-59).
//!
//! The values come from the live analysis ([`crate::analysis::LcoReport`]): at each confirmed
//! extremum of an axis, its amplitude (half peak-to-peak over the latest cycle). Everything
//! here is pure: the procedure (`session::sweep`) feeds it and asks.

use serde::{Deserialize, Serialize};

/// One value of the envelope: the time of the extremum that gave it, s, and the amplitude
/// there (axis unit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeSample {
    pub t_s: f64,
    pub amplitude: f64,
}

/// A steady stretch at the end of the envelope.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Steady {
    /// Mean amplitude over the stretch.
    pub level: f64,
    /// Half the range of the amplitudes over it (cycle to cycle), axis unit.
    pub spread: f64,
    /// Time of the first value of the stretch, s.
    pub since_s: f64,
    /// Index of its first value.
    pub from: usize,
}

/// A jump of the envelope from one steady level to another.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Jump {
    /// When the envelope left the first level, s.
    pub at_s: f64,
    /// The level it left and the level it settled at (axis unit).
    pub from: f64,
    pub to: f64,
}

/// What the envelope did after a steady stretch (see [`Envelope::after_steady`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AfterSteady {
    /// Still within the tolerance of the level.
    Holding,
    /// Left the level at `at_s`, not steady anywhere else yet.
    Departed { at_s: f64 },
    /// Left it and is steady at another level: a jump.
    Jumped(Jump),
}

/// The envelope of one axis since a kick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Envelope {
    samples: Vec<EnvelopeSample>,
}

impl Envelope {
    pub fn new() -> Envelope {
        Envelope::default()
    }

    pub fn push(&mut self, t_s: f64, amplitude: f64) {
        if t_s.is_finite() && amplitude.is_finite() {
            self.samples.push(EnvelopeSample { t_s, amplitude });
        }
    }

    pub fn clear(&mut self) {
        self.samples.clear();
    }

    pub fn samples(&self) -> &[EnvelopeSample] {
        &self.samples
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Full cycles seen (two values a cycle).
    pub fn cycles(&self) -> usize {
        self.samples.len() / 2
    }

    /// The last `cycles` cycles (`2*cycles` values) from index `end` back, when there are
    /// that many after the first value (the first runs from the release, not a peak).
    fn window(&self, end: usize, cycles: usize) -> Option<&[EnvelopeSample]> {
        let n = 2 * cycles.max(1);
        (end > n).then(|| &self.samples[end - n..end])
    }

    /// The level and spread of `w`, and whether its range is within `tol` of its mean.
    fn judge(w: &[EnvelopeSample], tol: f64) -> (f64, f64, bool) {
        let (lo, hi) = w
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), s| {
                (l.min(s.amplitude), h.max(s.amplitude))
            });
        let mean = w.iter().map(|s| s.amplitude).sum::<f64>() / w.len() as f64;
        (mean, 0.5 * (hi - lo), mean > 0.0 && hi - lo <= tol * mean)
    }

    /// Steady over the last `cycles` cycles: the range of the amplitudes within `tol` of their
    /// mean (e.g. 0.03: 3 %). The stretch is extended back as far as it stays so.
    pub fn steady(&self, cycles: usize, tol: f64) -> Option<Steady> {
        let end = self.samples.len();
        let w = self.window(end, cycles)?;
        let (level, spread, ok) = Envelope::judge(w, tol);
        if !ok {
            return None;
        }
        let mut from = end - w.len();
        while from > 1 {
            let a = self.samples[from - 1].amplitude;
            if (a - level).abs() > 0.5 * tol * level {
                break;
            }
            from -= 1;
        }
        Some(Steady {
            level,
            spread,
            since_s: self.samples[from].t_s,
            from,
        })
    }

    /// The level and the cycle-to-cycle spread (half the range) over the last `cycles` cycles,
    /// whether or not they are steady.
    pub fn level(&self, cycles: usize) -> Option<(f64, f64)> {
        let w = self.window(self.samples.len(), cycles).or_else(|| {
            // fewer values: all but the first
            (self.samples.len() > 1).then(|| &self.samples[1..])
        })?;
        let (level, spread, _) = Envelope::judge(w, 0.0);
        Some((level, spread))
    }

    /// Relative change of the amplitude per cycle over the last `cycles` cycles (a
    /// least-squares line through the logarithm of the amplitudes, two values a cycle).
    pub fn growth_per_cycle(&self, cycles: usize) -> Option<f64> {
        let n = (2 * cycles.max(1)).min(self.samples.len().saturating_sub(1));
        if n < 3 {
            return None;
        }
        let w = &self.samples[self.samples.len() - n..];
        if w.iter().any(|s| s.amplitude <= 0.0) {
            return None;
        }
        let xm = (n - 1) as f64 / 2.0;
        let ym = w.iter().map(|s| s.amplitude.ln()).sum::<f64>() / n as f64;
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (i, s) in w.iter().enumerate() {
            let dx = i as f64 - xm;
            sxy += dx * (s.amplitude.ln() - ym);
            sxx += dx * dx;
        }
        Some((2.0 * sxy / sxx).exp() - 1.0)
    }

    /// After a steady stretch at `level` that was judged at index `decided` (the number of
    /// values then): whether the envelope still holds the level (every later value within
    /// `tol` of it, relative), left it, or left it and is now steady (over `cycles` cycles,
    /// within `tol`) at a level more than `jump_tol` away from it.
    pub fn after_steady(
        &self,
        level: f64,
        decided: usize,
        cycles: usize,
        tol: f64,
        jump_tol: f64,
    ) -> AfterSteady {
        let later = &self.samples[decided.min(self.samples.len())..];
        let Some(first_out) = later
            .iter()
            .position(|s| (s.amplitude - level).abs() > tol * level)
        else {
            return AfterSteady::Holding;
        };
        let at_s = later[first_out].t_s;
        let start = decided + first_out;
        match self.steady(cycles, tol) {
            Some(s) if s.from >= start && (s.level / level - 1.0).abs() > jump_tol => {
                AfterSteady::Jumped(Jump {
                    at_s,
                    from: level,
                    to: s.level,
                })
            }
            _ => AfterSteady::Departed { at_s },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(values: impl Iterator<Item = (f64, f64)>) -> Envelope {
        let mut e = Envelope::new();
        for (t, a) in values {
            e.push(t, a);
        }
        e
    }

    #[test]
    fn a_growth_settles_into_a_steady_level() {
        // 5 % a cycle for 20 cycles, then flat at the level reached
        let e = env((0..80).map(|k| {
            let c = (k as f64 / 2.0).min(20.0);
            (k as f64 * 0.17, 0.005 * 1.05f64.powf(c))
        }));
        let s = e.steady(10, 0.03).expect("steady");
        assert!((s.level - 0.005 * 1.05f64.powi(20)).abs() < 1e-12);
        assert!(s.spread < 1e-12);
        assert!((s.since_s - 40.0 * 0.17).abs() < 0.2, "{}", s.since_s);
        let g = env((0..30).map(|k| (k as f64, 1.05f64.powf(k as f64 / 2.0))));
        assert!((g.growth_per_cycle(5).unwrap() - 0.05).abs() < 1e-9);
        assert!(g.steady(10, 0.03).is_none());
    }

    #[test]
    fn a_jump_to_another_level_is_found_with_its_time() {
        let e = env((0..200).map(|k| {
            let t = k as f64 * 0.17;
            (t, if t < 20.0 { 0.008 } else { 0.012 })
        }));
        let at20 = (20.0f64 / 0.17).ceil() as usize;
        match e.after_steady(0.008, 40, 10, 0.03, 0.1) {
            AfterSteady::Jumped(j) => {
                assert!((j.at_s - at20 as f64 * 0.17).abs() < 1e-9);
                assert_eq!(j.from, 0.008);
                assert!((j.to - 0.012).abs() < 1e-12, "{j:?}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            e.after_steady(0.012, at20 + 1, 10, 0.03, 0.1),
            AfterSteady::Holding
        );
    }
}
