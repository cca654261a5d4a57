//! Streaming response analysis of plunge and pitch: peaks, LCO amplitude, frequency, damping,
//! a live state for the console and the outcome of a run.
//!
//! [`LcoAnalyzer`] takes one sample at a time (live, noisy, quantised data at 1-2 kHz), in
//! O(1) time and without allocating: every history is a fixed ring buffer.
//!
//! Per axis (plunge `h`, pitch `alpha`):
//! 1. a second-order Butterworth low-pass at ten times the profile's fastest uncoupled
//!    frequency (at most a fifth of the sample rate) takes the edge off noise and encoder steps;
//! 2. the noise of the raw signal is estimated from its third differences (which a smooth
//!    oscillation barely excites), and carried through the filter's noise gain (its standard
//!    deviation is refreshed every [`SIGMA_EVERY`] samples once the estimate has averaged
//!    its first second of data: it has a 1 s time constant, and a square root per sample
//!    was a fifth of the analysis);
//! 3. extrema are found with hysteresis: a maximum is confirmed once the signal has fallen
//!    `hyst` below it (and a minimum likewise), `hyst = max(3 encoder counts, 10 sigma of the
//!    filtered noise, 10 % of the latest half-cycle amplitude)`;
//! 4. each confirmed extremum gives a half-cycle amplitude `a_k = |e_k - e_(k-1)|/2` (half the
//!    peak-to-peak, insensitive to an offset). The amplitude is the mean of the latest two
//!    (one cycle); the frequency comes from the extremum spacing over up to four cycles; the
//!    change per cycle compares this cycle's amplitude with the previous one's; the
//!    logarithmic decrement over up to four cycles, `delta = (2/n) ln(a_(k-n)/a_k)` for `n`
//!    half cycles, gives `zeta = delta/sqrt(4 pi^2 + delta^2)` (= `1/sqrt(1 + (2 pi/delta)^2)`,
//!    negative for growth), computed only from amplitudes well above the hysteresis;
//! 5. an axis is at rest when its filtered signal has stayed within a band of twice the
//!    hysteresis floor for a rest window of two periods of the slowest uncoupled mode. This
//!    is how a Coulomb decay ends: stuck, with a constant encoder count.
//!
//! The live [`ResponseState`] is `OverLimit` while either axis is beyond its safety limit
//! (`profile.limits`); otherwise the state of the leading moving axis (largest amplitude
//! relative to its limit): `Growing` / `Decaying` when the amplitude changes by more than
//! [`STEADY_TOLERANCE`] per cycle, `Lco` once it has stayed within that for
//! [`STEADY_HALF_CYCLES`] successive half cycles, `AtRest` when no axis moves.
//!
//! The [`Outcome`]: `Diverged` (latched) once a limit was crossed; `Decayed` once both axes
//! are at rest, settled when the later axis last moved more than the rest band (where the
//! motion died out, or where a Coulomb decay stuck); `Lco` while the
//! state is `Lco`, settled at the start of the steady stretch; otherwise `Undecided`. A
//! linear (Coulomb) decay ends stuck at rest and is `Decayed`. Call [`LcoAnalyzer::reset`]
//! when a new run starts (e.g. after a kick).

use super::signal::{Biquad, Extremum, PeakDetector, Ring, ThirdDifferenceNoise};
use crate::model::Profile;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Relative amplitude change per cycle below which an oscillation counts as steady (3 %).
pub const STEADY_TOLERANCE: f64 = 0.03;
/// An axis stays "over limit" this long after its last sample beyond the limit, s: the state
/// holds through the cycle of an oscillation whose peaks cross the limit (down to 0.5 Hz)
/// instead of falling back between the peaks.
pub const OVER_LIMIT_HOLD_S: f64 = 2.0;
/// Successive steady half cycles before a steady oscillation counts as an LCO (two cycles).
pub const STEADY_HALF_CYCLES: u32 = 4;
/// Gaps in the samples up to this fraction of the fastest uncoupled structural period are
/// bridged (for NATA II 32 ms): two extrema are half a period apart, so no extremum can be lost
/// inside such a gap and the amplitude and frequency stay right. A longer gap restarts the
/// cycle analysis ([`LcoReport::gap_restarts`]).
pub const BRIDGE_PERIOD_FRACTION: f64 = 0.1;
/// Half cycles since a motion began before it is anything but settling.
pub const SETTLE_HALF_CYCLES: usize = 6;
/// The envelope's drift is measured over up to this many half cycles (ten cycles): an LCO
/// drifts by no more than [`STEADY_TOLERANCE`] over them.
pub const DRIFT_HALF_CYCLES: usize = 20;
/// Hysteresis floor in encoder counts.
pub const HYSTERESIS_COUNTS: f64 = 3.0;
/// Hysteresis in standard deviations of the filtered noise.
pub const HYSTERESIS_SIGMAS: f64 = 10.0;
/// Hysteresis as a fraction of the latest half-cycle amplitude.
pub const HYSTERESIS_FRACTION: f64 = 0.1;
/// Damping is estimated only from half-cycle amplitudes above this many hysteresis floors.
pub const RELIABLE_FLOORS: f64 = 5.0;

/// Live state of the response, for the console.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResponseState {
    /// No axis moves beyond the noise and quantisation band.
    AtRest,
    /// Moving, but too few cycles since the motion began (or the last kick) to say more, or
    /// the envelope is within the steadiness tolerance but not yet for long enough.
    Settling,
    /// The amplitude falls by more than a few percent per cycle.
    Decaying,
    /// A steady oscillation: a limit-cycle oscillation.
    Lco,
    /// The amplitude grows by more than a few percent per cycle.
    Growing,
    /// An axis is beyond its safety limit.
    OverLimit,
}

impl ResponseState {
    /// Machine name, as in JSON and CSV (`at-rest`, `decaying`, `lco`, `growing`,
    /// `over-limit`).
    pub fn key(self) -> &'static str {
        match self {
            ResponseState::AtRest => "at-rest",
            ResponseState::Settling => "settling",
            ResponseState::Decaying => "decaying",
            ResponseState::Lco => "lco",
            ResponseState::Growing => "growing",
            ResponseState::OverLimit => "over-limit",
        }
    }

    /// Display name for the console.
    pub fn name(self) -> &'static str {
        match self {
            ResponseState::AtRest => "at rest",
            ResponseState::Settling => "settling",
            ResponseState::Decaying => "decaying",
            ResponseState::Lco => "LCO",
            ResponseState::Growing => "growing",
            ResponseState::OverLimit => "OVER LIMIT",
        }
    }
}

/// Outcome of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// The response died out (exponentially, or linearly and stuck, with Coulomb friction).
    Decayed,
    /// The response settled into a limit-cycle oscillation.
    Lco,
    /// A safety limit was crossed.
    Diverged,
    /// Not settled yet.
    Undecided,
}

impl Outcome {
    /// Machine name, as in JSON (`decayed`, `lco`, `diverged`, `undecided`).
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Decayed => "decayed",
            Outcome::Lco => "lco",
            Outcome::Diverged => "diverged",
            Outcome::Undecided => "undecided",
        }
    }
}

pub use crate::model::Axis;

/// Analysis of one axis (units of the axis: m for plunge, rad for pitch).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisReport {
    pub state: ResponseState,
    /// Half the peak-to-peak over the latest cycle (over the rest window when at rest).
    pub amplitude: f64,
    /// Mid level of the latest cycle (or of the rest window).
    pub mean: f64,
    /// From the extremum spacing over up to four cycles (the last estimate, once at rest).
    pub frequency_hz: Option<f64>,
    /// From the logarithmic decrement over up to four cycles; negative while growing.
    pub damping_ratio: Option<f64>,
    /// Relative amplitude change over the latest cycle (e.g. -0.1: ten percent smaller).
    pub change_per_cycle: Option<f64>,
    /// Amplitude drop over the latest cycle, in the axis unit (constant for a Coulomb decay).
    pub drop_per_cycle: Option<f64>,
    /// Relative change of the envelope over up to ten cycles ([`DRIFT_HALF_CYCLES`]); an LCO
    /// stays within [`STEADY_TOLERANCE`].
    #[serde(default)]
    pub drift: Option<f64>,
    /// Extrema confirmed since the last reset.
    pub extrema: u64,
    /// Time of the latest confirmed extremum, s.
    pub last_extremum_s: Option<f64>,
    /// Current hysteresis of the extremum detector, in the axis unit.
    pub hysteresis: f64,
    /// Estimated noise standard deviation of the raw signal, in the axis unit.
    pub noise_sigma: f64,
}

/// What [`LcoAnalyzer::report`] gives: state, outcome and the figures behind them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LcoReport {
    /// Time of the latest sample, s (on the time axis of [`LcoAnalyzer::push`]).
    pub t_s: f64,
    pub state: ResponseState,
    pub outcome: Outcome,
    /// Plunge amplitude (half peak-to-peak over the latest cycle), m.
    pub plunge_amplitude_m: f64,
    /// Pitch amplitude (half peak-to-peak over the latest cycle), rad.
    pub pitch_amplitude_rad: f64,
    /// Frequency of the leading axis, Hz.
    pub frequency_hz: Option<f64>,
    /// Damping ratio of the leading axis (negative while growing).
    pub damping_ratio: Option<f64>,
    /// When the outcome was settled, s: start of the steady stretch (LCO), arrival at the
    /// value the response came to rest at (decayed), first limit crossing (diverged).
    pub settle_time_s: Option<f64>,
    /// The axis whose state is reported (largest amplitude relative to its limit).
    pub leader: Axis,
    /// First time a safety limit was crossed since the last reset, s.
    pub over_limit_at_s: Option<f64>,
    /// Time since the analysis started (the last kick or reset), s.
    #[serde(default)]
    pub run_s: f64,
    /// Gaps in the samples bridged, the longest of them (s), and the longest the analysis
    /// bridges (s).
    #[serde(default)]
    pub gaps_bridged: u64,
    #[serde(default)]
    pub longest_bridged_gap_s: f64,
    #[serde(default)]
    pub max_bridged_gap_s: f64,
    /// Gaps too long to bridge: the cycle analysis restarted after each, the last at
    /// `restarted_at_s`.
    #[serde(default)]
    pub gap_restarts: u64,
    #[serde(default)]
    pub restarted_at_s: Option<f64>,
    pub plunge: AxisReport,
    pub pitch: AxisReport,
}

/// Points of the trail kept to time the end of a motion (over two rest windows).
const TRAIL_POINTS: usize = 128;

/// Number of blocks of the rest window.
const REST_BLOCKS: usize = 16;

/// Samples between refreshes of an axis's noise standard deviation.
pub const SIGMA_EVERY: u32 = 8;

/// The range of no values: (min, max) = (+inf, -inf).
const EMPTY_RANGE: (f64, f64) = (f64::INFINITY, f64::NEG_INFINITY);

/// Fixed configuration of an axis.
#[derive(Debug, Clone, Copy)]
struct AxisConfig {
    /// Safety limit, axis unit.
    limit: f64,
    /// Hysteresis floor (a few encoder counts), axis unit.
    floor: f64,
    /// Filtered-to-raw noise standard deviation ratio of the low-pass.
    noise_gain: f64,
    /// Duration of a block of the rest window, s.
    block_s: f64,
    /// The low-pass, unfiltered state.
    filter: Biquad,
    /// Weight per sample of the noise estimate's exponential average (`dt / tau`, a time
    /// constant of 1 s).
    noise_w: f64,
    /// Samples between points of the trail.
    trail_every: u32,
}

/// Streaming analysis of one axis.
#[derive(Debug, Clone)]
struct AxisTracker {
    cfg: AxisConfig,
    limit: f64,
    floor: f64,
    noise_gain: f64,
    // input conditioning
    filter: Biquad,
    noise: ThirdDifferenceNoise,
    /// `noise.sigma()`, refreshed every [`SIGMA_EVERY`] samples (every sample while the
    /// estimate is still a plain average).
    sigma: f64,
    sigma_count: u32,
    y: f64,
    peaks: PeakDetector,
    /// The filtered signal every `trail_every` samples over two rest windows.
    trail: Ring<Extremum, TRAIL_POINTS>,
    trail_count: u32,
    /// When the axis came to rest: the first trail point after the latest one more than the
    /// rest band from the value it rests at (where the motion died out, or where a Coulomb
    /// decay stuck); the start, if it never moved.
    last_move_t: f64,
    extrema: Ring<Extremum, 16>,
    half_amps: Ring<f64, 16>,
    /// The amplitude after each confirmed extremum (the envelope), for its drift.
    amp_hist: Ring<f64, 32>,
    drift: Option<f64>,
    n_extrema: u64,
    // rest window: min and max of the filtered signal per block
    blocks: [(f64, f64); REST_BLOCKS],
    block_idx: usize,
    blocks_used: usize,
    /// Min and max over the window's closed blocks (all but the current one).
    closed: (f64, f64),
    block_start: f64,
    // results
    state: ResponseState,
    at_rest: bool,
    amplitude: f64,
    mean: f64,
    frequency_hz: Option<f64>,
    damping_ratio: Option<f64>,
    change_per_cycle: Option<f64>,
    drop_per_cycle: Option<f64>,
    steady: u32,
    steady_since: Option<f64>,
    last_extremum: Option<f64>,
    /// Beyond the limit now or within [`OVER_LIMIT_HOLD_S`].
    over: bool,
    /// Time of the last sample beyond the limit.
    over_last_t: Option<f64>,
}

impl AxisTracker {
    fn new(limit: f64, quantum: f64, fc: f64, fs: f64, rest_window_s: f64) -> AxisTracker {
        let filter = Biquad::butterworth(fc, fs);
        AxisTracker::fresh(AxisConfig {
            limit,
            floor: HYSTERESIS_COUNTS * quantum.abs(),
            noise_gain: filter.noise_gain(),
            block_s: rest_window_s / REST_BLOCKS as f64,
            filter,
            noise_w: (1.0 / fs) / 1.0,
            trail_every: ((2.0 * rest_window_s * fs / TRAIL_POINTS as f64).round() as u32).max(1),
        })
    }

    fn fresh(cfg: AxisConfig) -> AxisTracker {
        AxisTracker {
            cfg,
            limit: cfg.limit,
            floor: cfg.floor,
            noise_gain: cfg.noise_gain,
            filter: cfg.filter,
            noise: ThirdDifferenceNoise::default(),
            sigma: 0.0,
            sigma_count: 0,
            y: 0.0,
            peaks: PeakDetector::default(),
            trail: Ring::new(),
            trail_count: 0,
            last_move_t: 0.0,
            extrema: Ring::new(),
            half_amps: Ring::new(),
            amp_hist: Ring::new(),
            drift: None,
            n_extrema: 0,
            blocks: [(0.0, 0.0); REST_BLOCKS],
            block_idx: 0,
            blocks_used: 0,
            closed: EMPTY_RANGE,
            block_start: 0.0,
            state: ResponseState::AtRest,
            at_rest: true,
            amplitude: 0.0,
            mean: 0.0,
            frequency_hz: None,
            damping_ratio: None,
            change_per_cycle: None,
            drop_per_cycle: None,
            steady: 0,
            steady_since: None,
            last_extremum: None,
            over: false,
            over_last_t: None,
        }
    }

    fn reset(&mut self) {
        *self = AxisTracker::fresh(self.cfg);
    }

    /// Starts the cycle analysis over after a gap in the data too long to bridge: the filter
    /// settles on the first sample after it, the cycles seen before are forgotten (their
    /// frequency and damping estimates are kept until new ones come).
    fn restart_after_gap(&mut self, t: f64, x: f64) {
        self.filter.settle(x);
        self.y = x;
        self.clear_cycles();
        self.peaks.restart(t, x);
        self.blocks = [(x, x); REST_BLOCKS];
        self.blocks_used = 1;
        self.block_idx = 0;
        self.closed = EMPTY_RANGE;
        self.block_start = t;
        if !self.at_rest {
            self.state = ResponseState::Settling;
        }
    }

    /// Forgets the cycle history (not the last frequency and damping estimates).
    fn clear_cycles(&mut self) {
        self.peaks.restart(0.0, self.y);
        self.extrema.clear();
        self.half_amps.clear();
        self.amp_hist.clear();
        self.drift = None;
        self.change_per_cycle = None;
        self.drop_per_cycle = None;
        self.steady = 0;
        self.steady_since = None;
    }

    /// Standard deviation of the raw noise ([`ThirdDifferenceNoise`]).
    fn noise_sigma(&self) -> f64 {
        self.sigma
    }

    fn hysteresis(&self) -> f64 {
        let last = self.half_amps.back(0).unwrap_or(0.0);
        self.floor
            .max(HYSTERESIS_SIGMAS * self.noise_gain * self.noise_sigma())
            .max(HYSTERESIS_FRACTION * last)
    }

    /// Band within which the axis counts as still (the hysteresis without the relative term).
    fn rest_band(&self) -> f64 {
        self.floor
            .max(HYSTERESIS_SIGMAS * self.noise_gain * self.noise_sigma())
    }

    fn push(&mut self, t: f64, x: f64, first: bool) {
        // noise estimate from the raw signal
        self.noise.push(x, self.cfg.noise_w, self.floor);
        self.sigma_count += 1;
        if self.sigma_count >= SIGMA_EVERY || !self.noise.exponential() {
            self.sigma = self.noise.sigma();
            self.sigma_count = 0;
        }

        if first {
            self.filter.settle(x);
            self.block_start = t;
            self.blocks[0] = (x, x);
            self.blocks_used = 1;
            self.block_idx = 0;
            self.closed = EMPTY_RANGE;
        }
        let y = self.filter.step(x);
        self.y = y;
        if first {
            self.peaks.rebase(t, y);
            self.last_move_t = t;
        }
        if y.abs() > self.limit {
            self.over_last_t = Some(t);
        }
        self.over = self
            .over_last_t
            .is_some_and(|t_over| t - t_over <= OVER_LIMIT_HOLD_S);
        if self.trail_count == 0 {
            self.trail.push(Extremum { t, v: y });
        }
        self.trail_count += 1;
        if self.trail_count >= self.cfg.trail_every {
            self.trail_count = 0;
        }

        // rest window
        if t - self.block_start >= self.cfg.block_s {
            self.block_idx = (self.block_idx + 1) % REST_BLOCKS;
            self.blocks[self.block_idx] = (y, y);
            self.blocks_used = (self.blocks_used + 1).min(REST_BLOCKS);
            self.block_start = t;
            // the closed blocks change only here: their range is kept, not refolded per sample
            let mut c = EMPTY_RANGE;
            for i in 1..self.blocks_used {
                let (a, b) = self.blocks[(self.block_idx + REST_BLOCKS - i) % REST_BLOCKS];
                c = (c.0.min(a), c.1.max(b));
            }
            self.closed = c;
        } else {
            let b = &mut self.blocks[self.block_idx];
            b.0 = b.0.min(y);
            b.1 = b.1.max(y);
        }

        self.detect(t, y);

        let (lo, hi) = self.window_range();
        let band = self.rest_band();
        let still = hi - lo < 2.0 * band;
        if still && !self.at_rest {
            // the motion died out: find where it arrived at the value it rests at
            let rest_at = 0.5 * (lo + hi);
            let mut settled = self
                .trail
                .back(self.trail.len().saturating_sub(1))
                .map_or(t, |p| p.t);
            for i in 0..self.trail.len() {
                let p = self.trail.back(i).expect("within the ring");
                if (p.v - rest_at).abs() > band {
                    settled = if i == 0 {
                        t
                    } else {
                        self.trail.back(i - 1).expect("newer").t
                    };
                    break;
                }
            }
            self.last_move_t = settled;
            self.at_rest = true;
            self.clear_cycles();
            self.peaks.rebase(t, y);
        } else if !still && self.at_rest {
            // moving again: a fresh motion is settling until its cycles show what it does
            self.at_rest = false;
            self.state = ResponseState::Settling;
        }
        if self.at_rest || self.half_amps.is_empty() {
            // no full half cycle yet: the range of motion over the rest window
            self.amplitude = 0.5 * (hi - lo);
            self.mean = 0.5 * (hi + lo);
        }
        if self.at_rest {
            self.state = ResponseState::AtRest;
        }
    }

    fn window_range(&self) -> (f64, f64) {
        if self.blocks_used == 0 {
            return EMPTY_RANGE;
        }
        let (a, b) = self.blocks[self.block_idx];
        (self.closed.0.min(a), self.closed.1.max(b))
    }

    fn detect(&mut self, t: f64, y: f64) {
        let hyst = self.hysteresis();
        if let Some(e) = self.peaks.push(t, y, hyst) {
            self.confirm(e);
        }
    }

    /// A confirmed extremum: update amplitude, frequency, damping and the cycle state.
    fn confirm(&mut self, e: Extremum) {
        self.n_extrema += 1;
        self.last_extremum = Some(e.t);
        let prev = self.extrema.back(0);
        self.extrema.push(e);
        let Some(p) = prev else { return };
        self.half_amps.push(0.5 * (e.v - p.v).abs());
        let a = |k: usize| self.half_amps.back(k);
        let a0 = a(0).unwrap_or(0.0);

        // amplitude and mid level over the latest cycle
        match (a(1), self.extrema.back(2)) {
            (Some(a1), Some(pp)) => {
                self.amplitude = 0.5 * (a0 + a1);
                self.mean = 0.25 * (e.v + pp.v) + 0.5 * p.v;
            }
            _ => {
                self.amplitude = a0;
                self.mean = 0.5 * (e.v + p.v);
            }
        }

        // frequency from the spacing of extrema over up to four cycles
        let cycles = ((self.extrema.len() - 1) / 2).min(4);
        if cycles >= 1
            && let Some(old) = self.extrema.back(2 * cycles)
        {
            let period = (e.t - old.t) / cycles as f64;
            if period > 0.0 {
                self.frequency_hz = Some(1.0 / period);
            }
        }

        // change per cycle
        let change = match (a(1), a(2), a(3)) {
            (Some(a1), Some(a2), Some(a3)) => {
                let now = 0.5 * (a0 + a1);
                let before = 0.5 * (a2 + a3);
                (before > 0.0).then(|| (now / before - 1.0, before - now))
            }
            (Some(_), Some(a2), None) => (a2 > 0.0).then(|| (a0 / a2 - 1.0, a2 - a0)),
            (Some(a1), None, None) => {
                (a1 > 0.0).then(|| ((a0 / a1).powi(2) - 1.0, 2.0 * (a1 - a0)))
            }
            _ => None,
        };
        if let Some((rel, drop)) = change {
            self.change_per_cycle = Some(rel);
            self.drop_per_cycle = Some(drop);
        }

        // logarithmic decrement over up to eight half cycles of reliable amplitudes
        let reliable = RELIABLE_FLOORS * self.floor;
        let n = (self.half_amps.len() - 1).min(8);
        if n >= 2
            && let Some(an) = a(n)
            && a0 > reliable
            && an > reliable
        {
            let delta = 2.0 / n as f64 * (an / a0).ln();
            self.damping_ratio = Some(delta / (TAU * TAU + delta * delta).sqrt());
        }

        // cycle state
        let rel = self.change_per_cycle.unwrap_or(-1.0);
        if rel.abs() <= STEADY_TOLERANCE && self.half_amps.len() >= 3 {
            if self.steady == 0 {
                // the steady stretch began with the cycle just compared
                let back = 2.min(self.extrema.len() - 1);
                self.steady_since = self.extrema.back(back).map(|x| x.t);
            }
            self.steady += 1;
        } else {
            self.steady = 0;
            self.steady_since = None;
        }
        // drift of the envelope over up to DRIFT_HALF_CYCLES: a slow monotonic change that
        // stays within the tolerance from one cycle to the next is not an LCO
        // (from the second full half cycle on: the first runs from the start, not a peak)
        if self.half_amps.len() >= 3 {
            self.amp_hist.push(self.amplitude);
        }
        let k = self.amp_hist.len().saturating_sub(1).min(DRIFT_HALF_CYCLES);
        let drift = match (self.amp_hist.back(0), self.amp_hist.back(k)) {
            (Some(now), Some(then)) if k > 0 && then > 0.0 => now / then - 1.0,
            _ => 0.0,
        };
        self.drift = Some(drift);
        self.state = if self.half_amps.len() < SETTLE_HALF_CYCLES {
            ResponseState::Settling
        } else if self.steady >= STEADY_HALF_CYCLES {
            if drift > STEADY_TOLERANCE {
                ResponseState::Growing
            } else if drift < -STEADY_TOLERANCE {
                ResponseState::Decaying
            } else {
                ResponseState::Lco
            }
        } else if rel > STEADY_TOLERANCE {
            ResponseState::Growing
        } else if rel < -STEADY_TOLERANCE {
            ResponseState::Decaying
        } else {
            ResponseState::Settling
        };
    }

    fn report(&self) -> AxisReport {
        AxisReport {
            state: self.state,
            amplitude: self.amplitude,
            mean: self.mean,
            frequency_hz: self.frequency_hz,
            damping_ratio: self.damping_ratio,
            change_per_cycle: self.change_per_cycle,
            drop_per_cycle: self.drop_per_cycle,
            drift: self.drift,
            extrema: self.n_extrema,
            last_extremum_s: self.last_extremum,
            hysteresis: self.hysteresis(),
            noise_sigma: self.noise_sigma(),
        }
    }
}

/// Streaming LCO analysis of plunge and pitch (see the module documentation).
#[derive(Debug, Clone)]
pub struct LcoAnalyzer {
    axes: [AxisTracker; 2],
    dt: f64,
    rest_window_s: f64,
    /// Longest gap in the samples bridged as if nothing was lost, s.
    max_bridged_gap_s: f64,
    gaps_bridged: u64,
    gap_restarts: u64,
    longest_bridged_gap_s: f64,
    restarted_at_s: Option<f64>,
    t_start: Option<f64>,
    t_last: f64,
    over_limit_at: Option<f64>,
    leader: Axis,
    skipped: u64,
}

impl LcoAnalyzer {
    /// An analyser for a profile's rig (limits, encoder resolutions, structural frequencies)
    /// fed at `sample_rate_hz` (a non-positive or non-finite rate falls back to the
    /// profile's `rig.sample_rate_hz`).
    pub fn new(profile: &Profile, sample_rate_hz: f64) -> LcoAnalyzer {
        let fs = if sample_rate_hz.is_finite() && sample_rate_hz > 0.0 {
            sample_rate_hz
        } else {
            profile.rig.sample_rate_hz
        };
        let (fh, fa) = profile.uncoupled_frequencies_hz();
        let fc = (10.0 * fh.max(fa)).min(0.2 * fs);
        let rest_window_s = 2.0 / fh.min(fa);
        let s = &profile.sensors;
        LcoAnalyzer {
            axes: [
                AxisTracker::new(
                    profile.limits.plunge_alarm_m,
                    s.plunge_encoder_m_per_count,
                    fc,
                    fs,
                    rest_window_s,
                ),
                AxisTracker::new(
                    profile.limits.pitch_alarm_rad,
                    s.pitch_encoder_rad_per_count,
                    fc,
                    fs,
                    rest_window_s,
                ),
            ],
            dt: 1.0 / fs,
            rest_window_s,
            max_bridged_gap_s: BRIDGE_PERIOD_FRACTION / fh.max(fa),
            gaps_bridged: 0,
            gap_restarts: 0,
            longest_bridged_gap_s: 0.0,
            restarted_at_s: None,
            t_start: None,
            t_last: 0.0,
            over_limit_at: None,
            leader: Axis::Plunge,
            skipped: 0,
        }
    }

    /// Samples ignored since the last reset (non-finite values, or time not increasing).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// One sample: time (s, increasing), plunge (m) and pitch (rad). O(1), no allocation.
    /// Samples with non-finite values or a time not after the previous one are ignored (and
    /// counted by [`LcoAnalyzer::skipped`]).
    pub fn push(&mut self, t_s: f64, h_m: f64, alpha_rad: f64) {
        if !(t_s.is_finite() && h_m.is_finite() && alpha_rad.is_finite()) {
            self.skipped += 1;
            return;
        }
        let first = self.t_start.is_none();
        if !first && t_s <= self.t_last {
            self.skipped += 1;
            return;
        }
        if !first {
            let gap = t_s - self.t_last;
            if gap > 1.5 * self.dt {
                if gap <= self.max_bridged_gap_s {
                    self.gaps_bridged += 1;
                    self.longest_bridged_gap_s = self.longest_bridged_gap_s.max(gap);
                } else {
                    self.gap_restarts += 1;
                    self.restarted_at_s = Some(t_s);
                    self.axes[0].restart_after_gap(t_s, h_m);
                    self.axes[1].restart_after_gap(t_s, alpha_rad);
                }
            }
        }
        if first {
            self.t_start = Some(t_s);
        }
        self.t_last = t_s;
        self.axes[0].push(t_s, h_m, first);
        self.axes[1].push(t_s, alpha_rad, first);
        if self.over_limit_at.is_none() && self.axes.iter().any(|a| a.over) {
            self.over_limit_at = Some(t_s);
        }
        // leader: the moving axis with the largest amplitude relative to its limit
        // (amplitude / limit compared across, without dividing: the limits are positive)
        let [ph, pa] = &self.axes;
        let moving: [bool; 2] = [!ph.at_rest, !pa.at_rest];
        self.leader = match moving {
            [true, false] => Axis::Plunge,
            [false, true] => Axis::Pitch,
            [true, true] if pa.amplitude * ph.limit > ph.amplitude * pa.limit => Axis::Pitch,
            [true, true] => Axis::Plunge,
            [false, false] => self.leader,
        };
    }

    /// Forgets everything about the run so far (call it when a new run starts, e.g. after a
    /// kick); the configuration stays.
    pub fn reset(&mut self) {
        for a in &mut self.axes {
            a.reset();
        }
        self.t_start = None;
        self.t_last = 0.0;
        self.over_limit_at = None;
        self.leader = Axis::Plunge;
        self.skipped = 0;
        self.gaps_bridged = 0;
        self.gap_restarts = 0;
        self.longest_bridged_gap_s = 0.0;
        self.restarted_at_s = None;
    }

    /// Live state (see the module documentation).
    pub fn state(&self) -> ResponseState {
        if self.axes.iter().any(|a| a.over) {
            ResponseState::OverLimit
        } else if self.axes.iter().all(|a| a.at_rest) {
            ResponseState::AtRest
        } else {
            self.axes[self.leader as usize].state
        }
    }

    /// First time a safety limit was crossed since the last reset, s (as in the report,
    /// without building it).
    pub fn over_limit_at_s(&self) -> Option<f64> {
        self.over_limit_at
    }

    /// Outcome so far and when it settled.
    pub fn outcome(&self) -> (Outcome, Option<f64>) {
        let lead = &self.axes[self.leader as usize];
        if let Some(t) = self.over_limit_at {
            // Beyond the alarm limit and still growing counts as diverged; a bounded motion
            // beyond it is judged as any other (an LCO over the limit is an LCO), and the
            // report keeps when the limit was crossed. The rig's trip at its stops is the
            // other divergence; the caller knows of it.
            if lead.state == ResponseState::Growing {
                return (Outcome::Diverged, Some(t));
            }
        }
        let Some(t0) = self.t_start else {
            return (Outcome::Undecided, None);
        };
        match self.state() {
            ResponseState::AtRest if self.t_last - t0 >= self.rest_window_s => {
                let t = self.axes.iter().map(|a| a.last_move_t).fold(t0, f64::max);
                (Outcome::Decayed, Some(t))
            }
            ResponseState::Lco => (Outcome::Lco, lead.steady_since),
            ResponseState::OverLimit if lead.state == ResponseState::Lco && !lead.at_rest => {
                (Outcome::Lco, lead.steady_since)
            }
            _ => (Outcome::Undecided, None),
        }
    }

    /// The analysis so far.
    pub fn report(&self) -> LcoReport {
        let (outcome, settle) = self.outcome();
        let lead = &self.axes[self.leader as usize];
        LcoReport {
            t_s: self.t_last,
            state: self.state(),
            outcome,
            plunge_amplitude_m: self.axes[0].amplitude,
            pitch_amplitude_rad: self.axes[1].amplitude,
            frequency_hz: lead.frequency_hz,
            damping_ratio: lead.damping_ratio,
            settle_time_s: settle,
            leader: self.leader,
            over_limit_at_s: self.over_limit_at,
            run_s: self.t_start.map_or(0.0, |t0| self.t_last - t0),
            gaps_bridged: self.gaps_bridged,
            longest_bridged_gap_s: self.longest_bridged_gap_s,
            max_bridged_gap_s: self.max_bridged_gap_s,
            gap_restarts: self.gap_restarts,
            restarted_at_s: self.restarted_at_s,
            plunge: self.axes[0].report(),
            pitch: self.axes[1].report(),
        }
    }
}

/// Figures of the tail of a time history (see [`analyse_tail`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailStats {
    /// Time span analysed, s.
    pub from_s: f64,
    pub to_s: f64,
    /// Samples in the span.
    pub samples: usize,
    /// Half the peak-to-peak of plunge over the span, m.
    pub plunge_amplitude_m: f64,
    /// Half the peak-to-peak of pitch over the span, rad.
    pub pitch_amplitude_rad: f64,
    /// Mid level (between maximum and minimum) of plunge, m, and pitch, rad.
    pub plunge_mid_m: f64,
    pub pitch_mid_rad: f64,
    /// Frequency from the mid-level crossings of plunge (of pitch when plunge has fewer than
    /// two full cycles), Hz.
    pub frequency_hz: Option<f64>,
}

/// Frequency from the upward crossings of the mid level, with a Schmitt band of a quarter of
/// the half range and linear interpolation of each crossing time.
fn crossing_frequency(t: &[f64], x: &[f64]) -> Option<f64> {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let mid = 0.5 * (hi + lo);
    let band = 0.25 * 0.5 * (hi - lo);
    let mut armed = false;
    let mut pending: Option<f64> = None;
    let mut first: Option<f64> = None;
    let mut last = 0.0;
    let mut n = 0usize;
    for i in 1..x.len() {
        let (x0, x1) = (x[i - 1], x[i]);
        if x1 < mid - band {
            armed = true;
            pending = None;
        }
        if armed && x0 <= mid && x1 > mid {
            pending = Some(t[i - 1] + (mid - x0) / (x1 - x0) * (t[i] - t[i - 1]));
        }
        if let Some(tc) = pending
            && x1 >= mid + band
        {
            if first.is_none() {
                first = Some(tc);
            }
            last = tc;
            n += 1;
            armed = false;
            pending = None;
        }
    }
    match first {
        Some(f) if n >= 2 && last > f => Some((n - 1) as f64 / (last - f)),
        _ => None,
    }
}

/// Half peak-to-peak of plunge and pitch over the last `tail_s` seconds of a time history,
/// and the frequency there. `times` must increase; a `tail_s` longer than the history (or
/// infinite) takes all of it.
///
/// # Panics
/// If the three slices differ in length, or `tail_s` is negative or NaN.
pub fn analyse_tail(times: &[f64], h: &[f64], alpha: &[f64], tail_s: f64) -> TailStats {
    assert!(
        times.len() == h.len() && times.len() == alpha.len(),
        "analyse_tail: times, h and alpha differ in length ({}, {}, {})",
        times.len(),
        h.len(),
        alpha.len()
    );
    assert!(
        tail_s >= 0.0,
        "analyse_tail: the tail length must be non-negative, got {tail_s}"
    );
    let Some(&end) = times.last() else {
        return TailStats {
            from_s: 0.0,
            to_s: 0.0,
            samples: 0,
            plunge_amplitude_m: 0.0,
            pitch_amplitude_rad: 0.0,
            plunge_mid_m: 0.0,
            pitch_mid_rad: 0.0,
            frequency_hz: None,
        };
    };
    let start = times.partition_point(|&t| t < end - tail_s);
    let (t, h, a) = (&times[start..], &h[start..], &alpha[start..]);
    let range = |x: &[f64]| {
        x.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            })
    };
    let (hl, hh) = range(h);
    let (al, ah) = range(a);
    TailStats {
        from_s: t[0],
        to_s: end,
        samples: t.len(),
        plunge_amplitude_m: 0.5 * (hh - hl),
        pitch_amplitude_rad: 0.5 * (ah - al),
        plunge_mid_m: 0.5 * (hh + hl),
        pitch_mid_rad: 0.5 * (ah + al),
        frequency_hz: crossing_frequency(t, h).or_else(|| crossing_frequency(t, a)),
    }
}
