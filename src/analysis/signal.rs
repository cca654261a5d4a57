//! Signal processing shared by the analyses: fixed ring buffers, a Butterworth low-pass, a
//! raw-noise estimate from third differences, and an extremum (peak) detector with hysteresis,
//! which work one sample at a time, in O(1) and without allocating; and the smoothing
//! differentiator ([`KernelDiff`]) that the identification fits apply to whole records.

use std::f64::consts::PI;

/// A fixed-capacity ring buffer of `Copy` values (newest last).
#[derive(Debug, Clone)]
pub struct Ring<T: Copy + Default, const N: usize> {
    buf: [T; N],
    head: usize,
    len: usize,
}

impl<T: Copy + Default, const N: usize> Default for Ring<T, N> {
    fn default() -> Self {
        Ring::new()
    }
}

impl<T: Copy + Default, const N: usize> Ring<T, N> {
    pub fn new() -> Self {
        Ring {
            buf: [T::default(); N],
            head: 0,
            len: 0,
        }
    }

    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }

    pub fn push(&mut self, v: T) {
        self.buf[self.head] = v;
        self.head = (self.head + 1) % N;
        self.len = (self.len + 1).min(N);
    }

    /// The value `back` places before the newest (0: newest).
    pub fn back(&self, back: usize) -> Option<T> {
        if back >= self.len {
            None
        } else {
            Some(self.buf[(self.head + N - 1 - back) % N])
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Second-order low-pass, direct form II transposed.
#[derive(Debug, Clone, Copy)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    z: [f64; 2],
}

impl Biquad {
    /// Butterworth low-pass at `fc` for sample rate `fs` (bilinear, prewarped).
    pub fn butterworth(fc: f64, fs: f64) -> Biquad {
        let k = (PI * fc / fs).tan();
        let q = std::f64::consts::FRAC_1_SQRT_2;
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Biquad {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
            z: [0.0; 2],
        }
    }

    /// Puts the filter in its steady state for a constant input `x`.
    pub fn settle(&mut self, x: f64) {
        self.z[1] = (self.b[2] - self.a[1]) * x;
        self.z[0] = (1.0 - self.b[0]) * x;
    }

    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[1] * y;
        y
    }

    /// Ratio of output to input standard deviation for white noise (square root of the sum
    /// of the squared impulse response).
    pub fn noise_gain(&self) -> f64 {
        let mut f = *self;
        f.z = [0.0; 2];
        let mut sum = 0.0;
        let mut y = f.step(1.0);
        for _ in 0..1_000_000 {
            sum += y * y;
            y = f.step(0.0);
            if y.abs() < 1e-12 && sum > 0.0 {
                break;
            }
        }
        sum.sqrt()
    }
}

/// A value at a time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Extremum {
    pub t: f64,
    pub v: f64,
}

/// The standard deviation of a signal's noise, from its third differences, which a smooth
/// oscillation barely excites: `var(d3) = 20 sigma^2` for white noise. The mean square is
/// averaged over the samples so far, then exponentially with weight `w_min` per sample
/// (`dt / tau_s` for a time constant `tau_s`); past the first 20 differences a single glitch
/// is capped at 25 times the running mean square (plus `floor^2`).
#[derive(Debug, Clone, Copy, Default)]
pub struct ThirdDifferenceNoise {
    raw: [f64; 3],
    n: u64,
    ms: f64,
    /// The running average's weight `1/n` has fallen below `w_min` (it stays below).
    exponential: bool,
}

impl ThirdDifferenceNoise {
    pub fn push(&mut self, x: f64, w_min: f64, floor: f64) {
        if self.n >= 3 {
            let d3 = x - 3.0 * self.raw[2] + 3.0 * self.raw[1] - self.raw[0];
            let n = (self.n - 2) as f64;
            let mut d2 = d3 * d3;
            if n > 20.0 {
                d2 = d2.min(25.0 * self.ms + floor * floor);
            }
            // max(1/n, w_min), without the division once 1/n has fallen below w_min
            let w = if self.exponential {
                w_min
            } else {
                let inv = 1.0 / n;
                if inv < w_min {
                    self.exponential = true;
                }
                inv.max(w_min)
            };
            self.ms += w * (d2 - self.ms);
        }
        self.raw = [self.raw[1], self.raw[2], x];
        self.n += 1;
    }

    /// The plain average over the samples so far has given way to the exponential one.
    pub fn exponential(&self) -> bool {
        self.exponential
    }

    /// Estimated standard deviation of the raw noise.
    pub fn sigma(&self) -> f64 {
        (self.ms / 20.0).sqrt()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dir {
    Unknown,
    Rising,
    Falling,
}

/// Extrema with hysteresis: a maximum is confirmed once the signal has fallen `hyst` below it,
/// a minimum once it has risen `hyst` above it; maxima and minima alternate.
#[derive(Debug, Clone, Copy)]
pub struct PeakDetector {
    dir: Dir,
    run_max: Extremum,
    run_min: Extremum,
}

impl Default for PeakDetector {
    fn default() -> Self {
        PeakDetector {
            dir: Dir::Unknown,
            run_max: Extremum::default(),
            run_min: Extremum::default(),
        }
    }
}

impl PeakDetector {
    /// Starts over from `(t, y)`, direction unknown.
    pub fn restart(&mut self, t: f64, y: f64) {
        self.dir = Dir::Unknown;
        self.run_max = Extremum { t, v: y };
        self.run_min = self.run_max;
    }

    /// Keeps the direction, takes `(t, y)` as the running extremes (e.g. after a settle).
    pub fn rebase(&mut self, t: f64, y: f64) {
        self.run_max = Extremum { t, v: y };
        self.run_min = self.run_max;
    }

    /// Takes a sample; returns the extremum it confirms, if any.
    pub fn push(&mut self, t: f64, y: f64, hyst: f64) -> Option<Extremum> {
        let here = Extremum { t, v: y };
        let (look_up, look_down) = match self.dir {
            Dir::Unknown => (true, true),
            Dir::Rising => (true, false),
            Dir::Falling => (false, true),
        };
        if look_up && y > self.run_max.v {
            self.run_max = here;
        }
        if look_down && y < self.run_min.v {
            self.run_min = here;
        }
        if look_up && y < self.run_max.v - hyst {
            // fallen `hyst` below the running maximum: that maximum is confirmed
            self.dir = Dir::Falling;
            self.run_min = here;
            Some(self.run_max)
        } else if look_down && y > self.run_min.v + hyst {
            self.dir = Dir::Rising;
            self.run_max = here;
            Some(self.run_min)
        } else {
            None
        }
    }
}

/// A smoothing second-differentiator and its matching smoother.
///
/// The smoother is the window `w(u) = (1 - u^2)^4` over `|u| <= 1`, `u = t/T` (half-width `T`),
/// normalised to unit sum; the differentiator is convolution with the window's exact second
/// derivative `w''`, so that `diff(x) = d^2/dt^2 smooth(x)` exactly (up to the sums standing
/// for integrals, which are made exact for polynomials to second order by moment
/// normalisation). A fit of a balance load against an acceleration applies [`KernelDiff::smooth`]
/// to the load and [`KernelDiff::second_derivative`] to the encoder: both sides see the same
/// window, so its attenuation cancels at every frequency, jumps included (the Coulomb friction
/// reversals), and no model of the motion is needed. The window is an eighth-order polynomial
/// whose first three derivatives vanish at its ends, so `w''` is continuous and its sums are
/// accurate with a few tens of samples per half-width.
#[derive(Debug, Clone)]
pub struct KernelDiff {
    half: usize,
    w: Vec<f64>,
    w2: Vec<f64>,
}

impl KernelDiff {
    /// The window of half-width `half_width_s` at sample period `dt_s` (at least 4 samples).
    pub fn new(half_width_s: f64, dt_s: f64) -> KernelDiff {
        let half = ((half_width_s / dt_s).round() as usize).max(4);
        let mut w = Vec::with_capacity(2 * half + 1);
        let mut w2 = Vec::with_capacity(2 * half + 1);
        for k in 0..=2 * half {
            let u = (k as f64 - half as f64) / half as f64;
            let a = 1.0 - u * u;
            w.push(a.powi(4));
            w2.push(a * a * (56.0 * u * u - 8.0));
        }
        let sw: f64 = w.iter().sum();
        w.iter_mut().for_each(|v| *v /= sw);
        // Moments: sum w2 = 0, sum w2*tau^2 = 2 (so t^2 differentiates to exactly 2).
        let mean: f64 = w2.iter().sum::<f64>() / w2.len() as f64;
        w2.iter_mut().for_each(|v| *v -= mean);
        let m2: f64 = w2
            .iter()
            .enumerate()
            .map(|(k, v)| {
                let tau = (k as f64 - half as f64) * dt_s;
                v * tau * tau
            })
            .sum();
        w2.iter_mut().for_each(|v| *v *= 2.0 / m2);
        KernelDiff { half, w, w2 }
    }

    /// Samples lost at each end of a record.
    pub fn half(&self) -> usize {
        self.half
    }

    fn apply(k: &[f64], x: &[f64]) -> Vec<f64> {
        if x.len() < k.len() {
            return Vec::new();
        }
        (0..=x.len() - k.len())
            .map(|i| k.iter().zip(&x[i..]).map(|(a, b)| a * b).sum())
            .collect()
    }

    /// The smoothed signal at samples `half..len-half` (empty if too short).
    pub fn smooth(&self, x: &[f64]) -> Vec<f64> {
        KernelDiff::apply(&self.w, x)
    }

    /// The second derivative of the smoothed signal at samples `half..len-half`.
    pub fn second_derivative(&self, x: &[f64]) -> Vec<f64> {
        KernelDiff::apply(&self.w2, x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_differentiator_is_exact_for_the_smoothed_signal() {
        let dt = 1e-3;
        let k = KernelDiff::new(0.04, dt);
        // A parabola differentiates exactly.
        let x: Vec<f64> = (0..500)
            .map(|i| 3.0 * (i as f64 * dt).powi(2) + 1.0)
            .collect();
        for v in k.second_derivative(&x) {
            assert!((v - 6.0).abs() < 1e-9, "{v}");
        }
        // A 3 Hz sine: the derivative of the smoothed sine equals -omega^2 times the smoothed
        // sine (the window attenuates both alike), within 1e-5 relative.
        let w = 2.0 * PI * 3.0;
        let x: Vec<f64> = (0..2000).map(|i| (w * i as f64 * dt).sin()).collect();
        let (s, d) = (k.smooth(&x), k.second_derivative(&x));
        let peak = s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(peak > 0.9 && peak < 1.0, "window attenuation {peak}");
        for (a, b) in s.iter().zip(&d) {
            assert!((b + w * w * a).abs() < 1e-5 * w * w, "{a} {b}");
        }
    }

    #[test]
    fn a_flat_extremum_of_a_quantised_signal_is_timed_at_its_first_sample() {
        // An encoder's counts hold a peak for several samples: the extremum is the first of
        // them, for maxima and minima alike.
        let ys = [
            0.0, 1.0, 2.0, 3.0, 3.0, 3.0, 2.0, 1.0, -1.0, -2.0, -2.0, -2.0, -1.0, 1.0,
        ];
        let mut p = PeakDetector::default();
        p.restart(0.0, 0.0);
        let found: Vec<Extremum> = ys
            .iter()
            .enumerate()
            .filter_map(|(k, &y)| p.push(k as f64, y, 1.5))
            .collect();
        assert_eq!(
            found[1..],
            [Extremum { t: 3.0, v: 3.0 }, Extremum { t: 9.0, v: -2.0 }],
            "{found:?}"
        );
    }

    #[test]
    fn peak_detector_confirms_alternating_extrema_of_a_sine() {
        let mut p = PeakDetector::default();
        p.restart(0.0, 0.0);
        let mut found = Vec::new();
        for k in 0..=2000 {
            let t = k as f64 * 1e-3;
            let y = (std::f64::consts::TAU * 2.0 * t).sin();
            if let Some(e) = p.push(t, y, 0.1) {
                found.push(e);
            }
        }
        // The start is the lowest point before the first rise: a minimum. Then 2 Hz over 2 s:
        // maxima at 0.125 + k/2, minima at 0.375 + k/2 (the last minimum at 1.875 s is
        // confirmed too).
        assert_eq!(found.len(), 9, "{found:?}");
        assert_eq!(found[0], Extremum { t: 0.0, v: 0.0 });
        for (i, e) in found[1..].iter().enumerate() {
            assert!((e.t - (0.125 + 0.25 * i as f64)).abs() < 1.5e-3, "{e:?}");
            assert!((e.v.abs() - 1.0).abs() < 1e-5);
            assert_eq!(e.v > 0.0, i % 2 == 0);
        }
    }

    #[test]
    fn third_differences_estimate_white_noise() {
        let mut rng = crate::sim::NoiseGen::new(7);
        let mut n = ThirdDifferenceNoise::default();
        for k in 0..20_000 {
            let x = (k as f64 * 0.01).sin() * 1e-3 + 0.5 * rng.normal();
            n.push(x, 1e-3 / 1e9, 0.0);
        }
        assert!((n.sigma() - 0.5).abs() < 0.02, "{}", n.sigma());
    }

    #[test]
    fn butterworth_settles_to_a_constant_and_passes_dc() {
        let mut f = Biquad::butterworth(30.0, 1000.0);
        f.settle(2.0);
        assert!((f.step(2.0) - 2.0).abs() < 1e-12);
        let g = f.noise_gain();
        assert!(g > 0.0 && g < 1.0, "{g}");
    }
}
