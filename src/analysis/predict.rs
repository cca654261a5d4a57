//! The model's bifurcation diagram by simulation: for each tunnel speed and plunge start `h0`
//! (the wing otherwise at rest, wind on), the outcome and the amplitudes of the exact simulated
//! motion; per speed the stable amplitude and the unstable boundary; the LCO onset speed; and
//! the same at the ends of each of the profile's `[uncertainty]` ranges.
//!
//! A run is the simulated rig ([`RigSim`]) from `h0` for the plan's duration, seen by the
//! integrator's own steps ([`RigSim::run_steps`]): no samples, no sensor model, no live
//! analysis. Per axis the extrema of the motion are found where its rate changes sign (located
//! on the dense output; a stuck carriage's extremum is where it stuck). From them:
//! - **amplitude**: half the peak-to-peak over the last `tail_s` seconds (as `flutterlab
//!   simulate` reports it from the exact motion);
//! - **frequency**: from the spacing of the maxima of plunge over the tail (of pitch when plunge
//!   has fewer than two there); for a decay, from the last cycles (up to four) whose amplitude
//!   is above the rest band;
//! - **outcome**: `diverged` when the rig tripped at its stops (not at the alarm limits: an LCO
//!   larger than the alarm limit is an LCO, flagged [`Run::over_limit`]); `decayed` when both
//!   axes stayed within the rest band (half peak-to-peak below [`HYSTERESIS_COUNTS`] encoder
//!   counts, the live analyser's floor) over the last rest window (two periods of the slowest
//!   uncoupled mode, as the live analyser's); `lco` when the envelope of the leading axis (the
//!   larger amplitude relative to its alarm limit) over the tail changed by no more than
//!   [`STEADY_TOLERANCE`] from its first cycle to its last, over at least two cycles;
//!   otherwise `undecided`.
//!
//! A run stops early once its motion repeats ([`PredictPlan::stop_on_repeat`], on by
//! default): when the last [`REPEAT_CYCLES`] cycles of both axes are alike to
//! [`REPEAT_TOLERANCE`] of their amplitude and converged, the rest of the run would repeat
//! them, so it is an LCO with their amplitude and frequency (the same as the full run's tail
//! to that tolerance; the limit cycles of the chapter 8 model settle in 10-30 s of a 60 s run).
//! [`Run::simulated_s`] says how long each run was simulated.
//!
//! Per speed: the **stable amplitude** is the amplitude of the largest start that reaches an
//! LCO; the **unstable boundary** is the largest start that decays, refined by bisection
//! between the largest decaying start and the smallest LCO start above it until the bracket is
//! narrower than the plan's tolerance (a bisection run that is neither decayed nor an LCO ends
//! the bisection at that speed with the bracket it has). The **onset speed** is the lowest
//! speed at which the largest start gives an LCO.
//!
//! Runs are independent and run in parallel (rayon); results are collected in plan order, so
//! the prediction is the same whatever the number of threads.

use super::lco::{HYSTERESIS_COUNTS, Outcome, STEADY_TOLERANCE};
use crate::model::{Axis, ModelConfig, Param, Params, Profile};
use crate::sim::{RigSim, SimError, StepSpan, StepsEnd};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// Simulated time per run without a plan's own, s (the dissertation's reference runs).
pub const DEFAULT_DURATION_S: f64 = 60.0;
/// Tail the amplitudes are taken over, s.
pub const DEFAULT_TAIL_S: f64 = 5.0;
/// Width of the bisection bracket the unstable boundary is refined to, m (20 um).
pub const DEFAULT_BISECT_TOL_M: f64 = 20e-6;
/// Most speeds, and most starts, a plan may hold.
pub const MAX_POINTS: usize = 1000;
/// Longest run a plan may ask for, s.
pub const MAX_DURATION_S: f64 = 36_000.0;
/// Rates (m/s, rad/s) at or below this magnitude count as zero when extrema are found: the
/// carriage stuck, or a rate at an event located to rounding.
const RATE_DEADBAND: f64 = 1e-7;
/// Cycles a decay's frequency is taken over, at most.
const DECAY_CYCLES: usize = 4;
/// Cycles that must repeat before a run stops early ([`PredictPlan::stop_on_repeat`]).
pub const REPEAT_CYCLES: usize = 4;
/// How closely they must repeat, relative to the amplitude.
pub const REPEAT_TOLERANCE: f64 = 1e-7;

/// What to predict: the model, the speed and start grids, the run length, the bisection.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictPlan {
    pub model: ModelConfig,
    /// Tunnel speeds, m/s, in the order they are reported.
    pub speeds_m_s: Vec<f64>,
    /// Plunge starts `h0`, m (down positive, released at rest), in the order they are run.
    pub starts_m: Vec<f64>,
    /// Simulated time per run, s.
    pub duration_s: f64,
    /// Tail the amplitudes and frequency are taken over, s.
    pub tail_s: f64,
    /// Bisection tolerance of the unstable boundary, m; `None`: no bisection (the boundary is
    /// the largest decaying start of the grid).
    pub bisect_tol_m: Option<f64>,
    /// End a run early once its motion repeats: the last [`REPEAT_CYCLES`] cycles of both
    /// axes alike to [`REPEAT_TOLERANCE`] of their amplitude, converged. A longer run would
    /// repeat them (its tail shows the same amplitudes and frequency to that tolerance), so
    /// the run is an LCO with their amplitudes. Default `true`; `false` runs every run for the
    /// whole duration.
    pub stop_on_repeat: bool,
}

impl PredictPlan {
    /// A plan with the defaults for duration, tail and bisection.
    pub fn new(model: ModelConfig, speeds_m_s: Vec<f64>, starts_m: Vec<f64>) -> PredictPlan {
        PredictPlan {
            model,
            speeds_m_s,
            starts_m,
            duration_s: DEFAULT_DURATION_S,
            tail_s: DEFAULT_TAIL_S,
            bisect_tol_m: Some(DEFAULT_BISECT_TOL_M),
            stop_on_repeat: true,
        }
    }

    /// Checks the plan against a profile (speeds within the tunnel's range, starts positive and
    /// within the rig's stops, durations); the error names the field.
    pub fn validate(&self, profile: &Profile) -> Result<(), PredictError> {
        if self.speeds_m_s.is_empty() {
            return Err(PredictError::Empty { what: "speeds" });
        }
        if self.starts_m.is_empty() {
            return Err(PredictError::Empty { what: "starts" });
        }
        for (what, n) in [
            ("speeds", self.speeds_m_s.len()),
            ("starts", self.starts_m.len()),
        ] {
            if n > MAX_POINTS {
                return Err(PredictError::TooMany { what, n });
            }
        }
        for &u in &self.speeds_m_s {
            profile
                .limits
                .check_speed("speed", u)
                .map_err(|reason| PredictError::Speed {
                    speed_m_s: u,
                    reason,
                })?;
        }
        let stops = RigSim::new(profile, self.model).stops();
        for &h0 in &self.starts_m {
            if !(h0.is_finite() && h0 > 0.0) {
                return Err(PredictError::StartNotPositive { h0_m: h0 });
            }
            stops
                .check(Axis::Plunge, h0)
                .map_err(|source| PredictError::Start { h0_m: h0, source })?;
        }
        let d = self.duration_s;
        if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S) {
            return Err(PredictError::Duration { duration_s: d });
        }
        let t = self.tail_s;
        if !(t.is_finite() && t > 0.0 && t <= d) {
            return Err(PredictError::Tail {
                tail_s: t,
                duration_s: d,
            });
        }
        if let Some(tol) = self.bisect_tol_m
            && !(tol.is_finite() && tol > 0.0)
        {
            return Err(PredictError::BisectTol { tol_m: tol });
        }
        Ok(())
    }
}

/// Why a prediction was refused. Each variant names the plan field (or the profile key) at
/// fault, for the caller to say in its own terms.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PredictError {
    #[error("no {what} to run")]
    Empty { what: &'static str },
    #[error("{n} {what} is more than the {MAX_POINTS} a prediction takes")]
    TooMany { what: &'static str, n: usize },
    /// `reason` is the profile's own message (tunnel range).
    #[error("{reason}")]
    Speed { speed_m_s: f64, reason: String },
    #[error("a plunge start must be a positive displacement (down), got {h0_m} m")]
    StartNotPositive { h0_m: f64 },
    #[error("{source}")]
    Start { h0_m: f64, source: SimError },
    #[error("the run length must be positive and at most {MAX_DURATION_S} s, got {duration_s} s")]
    Duration { duration_s: f64 },
    #[error(
        "the tail must be positive and no longer than the run ({duration_s} s), got {tail_s} s"
    )]
    Tail { tail_s: f64, duration_s: f64 },
    #[error("the bisection tolerance must be a positive length, got {tol_m} m")]
    BisectTol { tol_m: f64 },
    /// An end of an `[uncertainty]` range makes the profile invalid (e.g. a negative mass).
    #[error(
        "uncertainty.{key}: the {end} end of the range, {value}, makes the profile invalid: {field}: {reason}",
        end = .end.name()
    )]
    Band {
        key: String,
        end: BandEnd,
        value: f64,
        field: String,
        reason: String,
    },
}

/// One run: a speed, a start, what came of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Run {
    pub speed_m_s: f64,
    pub h0_m: f64,
    pub outcome: Outcome,
    /// Half peak-to-peak of plunge over the tail, m.
    pub plunge_amplitude_m: f64,
    /// Half peak-to-peak of pitch over the tail, rad.
    pub pitch_amplitude_rad: f64,
    /// Frequency of the motion over the tail (of the decaying motion for a decay), Hz.
    pub frequency_hz: Option<f64>,
    /// The motion over the tail went beyond a safety limit (`profile.limits`): for an LCO, an
    /// LCO over the limit.
    pub over_limit: bool,
    /// When the rig tripped at its stops, s (the outcome is then `diverged`).
    pub trip_at_s: Option<f64>,
    /// Simulated time, s: the plan's duration, or less when the rig tripped or the motion
    /// repeated ([`PredictPlan::stop_on_repeat`]).
    pub simulated_s: f64,
    /// A run of the bisection of the unstable boundary (not of the start grid).
    pub bisection: bool,
}

/// What the runs at one speed say.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedSummary {
    pub speed_m_s: f64,
    /// Plunge amplitude of the largest start that reaches an LCO, m.
    pub stable_amplitude_m: Option<f64>,
    /// Pitch amplitude of the same run, rad.
    pub stable_pitch_amplitude_rad: Option<f64>,
    /// The largest start found to decay below the smallest start that reaches an LCO, m.
    pub unstable_boundary_m: Option<f64>,
    /// The bracket the boundary lies in: the largest start that decays and the smallest that
    /// reaches an LCO, m.
    pub unstable_bracket_m: Option<(f64, f64)>,
}

/// The model's bifurcation diagram.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// The grid's runs, speed by speed in plan order and start by start in plan order within
    /// each; then the bisection runs, speed by speed, in the order they were taken.
    pub runs: Vec<Run>,
    /// One per speed, in plan order.
    pub speeds: Vec<SpeedSummary>,
    /// The lowest speed at which the largest start gives an LCO, m/s.
    pub onset_speed_m_s: Option<f64>,
}

impl Prediction {
    /// The summary at a speed of the plan.
    pub fn at_speed(&self, speed_m_s: f64) -> Option<&SpeedSummary> {
        self.speeds.iter().find(|s| s.speed_m_s == speed_m_s)
    }
}

/// An end of an uncertainty range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BandEnd {
    /// The value less its spread.
    Low,
    /// The value plus its spread.
    High,
}

impl BandEnd {
    /// `low` or `high`, as in JSON.
    pub fn name(self) -> &'static str {
        match self {
            BandEnd::Low => "low",
            BandEnd::High => "high",
        }
    }
}

/// The prediction at one end of one `[uncertainty]` range.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// The profile's dotted key (`damping.coulomb_f_d_n`).
    pub key: String,
    pub param: Param,
    pub end: BandEnd,
    /// The parameter's value at this end.
    pub value: f64,
    pub prediction: Prediction,
}

/// The profile with one `[uncertainty]` parameter at one end of its range.
#[derive(Debug, Clone, PartialEq)]
pub struct BandProfile {
    /// The profile's dotted key (`damping.coulomb_f_d_n`).
    pub key: String,
    pub param: Param,
    pub end: BandEnd,
    /// The parameter's value at this end.
    pub value: f64,
    pub profile: Profile,
}

/// The profile with each `[uncertainty]` parameter at each end of its range, in the order of
/// the profile's keys (low end first). A key with no spread (zero) gives none.
pub fn band_profiles(profile: &Profile) -> Result<Vec<BandProfile>, PredictError> {
    let nominal = Params::from_profile(profile);
    let mut out = Vec::new();
    for (key, &spread) in &profile.uncertainty {
        if spread == 0.0 {
            continue;
        }
        // The profile's checks allow only keys of model parameters (UNCERTAIN_KEYS).
        let Some(param) = Param::from_key(key) else {
            continue;
        };
        for (end, value) in [
            (BandEnd::Low, nominal[param] - spread),
            (BandEnd::High, nominal[param] + spread),
        ] {
            let mut p = profile.clone();
            nominal.with(param, value).write_to(&mut p);
            p.validate().map_err(|e| PredictError::Band {
                key: key.clone(),
                end,
                value,
                field: e.field,
                reason: e.problem,
            })?;
            out.push(BandProfile {
                key: key.clone(),
                param,
                end,
                value,
                profile: p,
            });
        }
    }
    Ok(out)
}

/// The bifurcation diagram of the profile's model (see the module documentation).
pub fn predict(profile: &Profile, plan: &PredictPlan) -> Result<Prediction, PredictError> {
    plan.validate(profile)?;
    Ok(predict_checked(profile, plan))
}

/// [`predict`] at both ends of each of the profile's `[uncertainty]` ranges
/// ([`band_profiles`]), in their order.
pub fn predict_bands(profile: &Profile, plan: &PredictPlan) -> Result<Vec<Band>, PredictError> {
    plan.validate(profile)?;
    let profiles = band_profiles(profile)?;
    for b in &profiles {
        plan.validate(&b.profile)?;
    }
    Ok(profiles
        .into_par_iter()
        .map(|b| Band {
            prediction: predict_checked(&b.profile, plan),
            key: b.key,
            param: b.param,
            end: b.end,
            value: b.value,
        })
        .collect())
}

/// What the nominal prediction and its bands span at one speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeAt {
    pub speed_m_s: f64,
    /// Smallest and largest stable amplitude over the predictions that have one there, m.
    pub stable_amplitude_m: Option<(f64, f64)>,
    /// Every prediction (nominal and each band) has a stable amplitude there.
    pub stable_in_all: bool,
    /// Smallest and largest unstable boundary over the predictions that have one there, m.
    pub unstable_boundary_m: Option<(f64, f64)>,
    /// Every prediction has an unstable boundary there.
    pub boundary_in_all: bool,
}

/// The band of the prediction: per speed and for the onset, the range over the nominal
/// prediction and the bands (the bands of [`predict_bands`] for the same plan).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// One per speed of the nominal prediction, in its order.
    pub speeds: Vec<EnvelopeAt>,
    /// Lowest and highest onset speed over the predictions that have one, m/s.
    pub onset_speed_m_s: Option<(f64, f64)>,
    /// Every prediction has an onset.
    pub onset_in_all: bool,
}

/// The range of the values that are there, and whether all are.
fn span(values: impl Iterator<Item = Option<f64>>) -> (Option<(f64, f64)>, bool) {
    let mut all = true;
    let mut out: Option<(f64, f64)> = None;
    for v in values {
        match v {
            Some(x) => out = Some(out.map_or((x, x), |(lo, hi)| (lo.min(x), hi.max(x)))),
            None => all = false,
        }
    }
    (out, all)
}

/// The envelope of `nominal` and its `bands` (see [`Envelope`]). A band without a speed of
/// the nominal prediction counts as having nothing there.
pub fn envelope(nominal: &Prediction, bands: &[Band]) -> Envelope {
    let all = || std::iter::once(nominal).chain(bands.iter().map(|b| &b.prediction));
    let speeds = nominal
        .speeds
        .iter()
        .map(|s| {
            let at = |p: &Prediction| p.at_speed(s.speed_m_s).copied();
            let (stable, stable_in_all) =
                span(all().map(|p| at(p).and_then(|x| x.stable_amplitude_m)));
            let (boundary, boundary_in_all) =
                span(all().map(|p| at(p).and_then(|x| x.unstable_boundary_m)));
            EnvelopeAt {
                speed_m_s: s.speed_m_s,
                stable_amplitude_m: stable,
                stable_in_all,
                unstable_boundary_m: boundary,
                boundary_in_all,
            }
        })
        .collect();
    let (onset, onset_in_all) = span(all().map(|p| p.onset_speed_m_s));
    Envelope {
        speeds,
        onset_speed_m_s: onset,
        onset_in_all,
    }
}

/// [`predict`] of a plan already checked against the profile.
pub(crate) fn predict_checked(profile: &Profile, plan: &PredictPlan) -> Prediction {
    let grid: Vec<(f64, f64)> = plan
        .speeds_m_s
        .iter()
        .flat_map(|&u| plan.starts_m.iter().map(move |&h0| (u, h0)))
        .collect();
    let runs: Vec<Run> = grid
        .par_iter()
        .map(|&(u, h0)| run_checked(profile, plan, u, h0, false))
        .collect();
    let per_speed = plan.starts_m.len();
    let largest = plan
        .starts_m
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let summaries: Vec<(SpeedSummary, Vec<Run>)> = plan
        .speeds_m_s
        .par_iter()
        .enumerate()
        .map(|(i, &u)| summarise(profile, plan, u, &runs[i * per_speed..(i + 1) * per_speed]))
        .collect();
    let onset_speed_m_s = plan
        .speeds_m_s
        .iter()
        .enumerate()
        .filter(|&(i, _)| {
            runs[i * per_speed..(i + 1) * per_speed]
                .iter()
                .any(|r| r.h0_m == largest && r.outcome == Outcome::Lco)
        })
        .map(|(_, &u)| u)
        .fold(None, |lo: Option<f64>, u| Some(lo.map_or(u, |l| l.min(u))));
    let mut all = runs;
    let mut speeds = Vec::with_capacity(summaries.len());
    for (s, extra) in summaries {
        speeds.push(s);
        all.extend(extra);
    }
    Prediction {
        runs: all,
        speeds,
        onset_speed_m_s,
    }
}

/// The summary of one speed from its grid runs, with the bisection runs it took.
fn summarise(
    profile: &Profile,
    plan: &PredictPlan,
    u: f64,
    runs: &[Run],
) -> (SpeedSummary, Vec<Run>) {
    let largest_lco = runs
        .iter()
        .filter(|r| r.outcome == Outcome::Lco)
        .max_by(|a, b| a.h0_m.total_cmp(&b.h0_m));
    let decayed = runs
        .iter()
        .filter(|r| r.outcome == Outcome::Decayed)
        .map(|r| r.h0_m)
        .fold(None, |m: Option<f64>, h| Some(m.map_or(h, |m| m.max(h))));
    let bracket = decayed.and_then(|d| {
        runs.iter()
            .filter(|r| r.outcome == Outcome::Lco && r.h0_m > d)
            .map(|r| r.h0_m)
            .fold(None, |m: Option<f64>, h| Some(m.map_or(h, |m| m.min(h))))
            .map(|l| (d, l))
    });
    let mut extra = Vec::new();
    let bracket = match (bracket, plan.bisect_tol_m) {
        (Some((mut d, mut l)), Some(tol)) => {
            while l - d > tol {
                let m = 0.5 * (d + l);
                if !(m > d && m < l) {
                    break;
                }
                let r = run_checked(profile, plan, u, m, true);
                extra.push(r);
                match r.outcome {
                    Outcome::Decayed => d = m,
                    Outcome::Lco => l = m,
                    _ => break,
                }
            }
            Some((d, l))
        }
        (b, _) => b,
    };
    (
        SpeedSummary {
            speed_m_s: u,
            stable_amplitude_m: largest_lco.map(|r| r.plunge_amplitude_m),
            stable_pitch_amplitude_rad: largest_lco.map(|r| r.pitch_amplitude_rad),
            unstable_boundary_m: bracket.map(|b| b.0),
            unstable_bracket_m: bracket,
        },
        extra,
    )
}

/// One run of the plan's model at speed `u` from `h0` (the plan's duration and tail).
pub fn run_one(
    profile: &Profile,
    plan: &PredictPlan,
    u: f64,
    h0: f64,
) -> Result<Run, PredictError> {
    let one = PredictPlan {
        speeds_m_s: vec![u],
        starts_m: vec![h0],
        ..plan.clone()
    };
    one.validate(profile)?;
    Ok(run_checked(profile, &one, u, h0, false))
}

fn run_checked(profile: &Profile, plan: &PredictPlan, u: f64, h0: f64, bisection: bool) -> Run {
    let mut rig = RigSim::new(profile, plan.model);
    rig.set_speed(u).expect("the plan's speeds are checked");
    rig.set_state(h0, 0.0, 0.0, 0.0)
        .expect("the plan's starts are checked");
    let (fh, fa) = profile.uncoupled_frequencies_hz();
    let t0 = rig.time_s();
    let n = (plan.duration_s / rig.sample_period_s()).round();
    let t_end = t0 + n * rig.sample_period_s();
    let rest_window = (2.0 / fh.min(fa)).min(plan.duration_s);
    let s = &profile.sensors;
    let l = &profile.limits;
    let band = [
        HYSTERESIS_COUNTS * s.plunge_encoder_m_per_count.abs(),
        HYSTERESIS_COUNTS * s.pitch_encoder_rad_per_count.abs(),
    ];
    let limit = [l.plunge_alarm_m, l.pitch_alarm_rad];
    let mut obs = Observer::new(
        t0,
        [h0, 0.0, 0.0, 0.0],
        t_end - plan.tail_s,
        t_end - rest_window,
        plan.stop_on_repeat.then_some(band),
    );
    let end = rig.run_steps(plan.duration_s, |span| obs.span(span));
    let trip_at_s = (end == StepsEnd::Tripped).then(|| rig.trip().map_or(rig.time_s(), |t| t.t_s));
    obs.finish();
    let (tail, max_abs, tail_frequency) = match obs.repeat {
        // The motion repeats: every later tail would show what its last cycles show.
        Some(r) => (
            [r[0].half_range, r[1].half_range],
            [r[0].max_abs, r[1].max_abs],
            r[0].frequency_hz.or(r[1].frequency_hz),
        ),
        None => (
            [obs.axes[0].tail.half_range(), obs.axes[1].tail.half_range()],
            [obs.axes[0].tail.max_abs(), obs.axes[1].tail.max_abs()],
            obs.axes[0]
                .tail_frequency(obs.tail_from)
                .or_else(|| obs.axes[1].tail_frequency(obs.tail_from)),
        ),
    };
    let at_rest = obs.repeat.is_none() && (0..2).all(|i| obs.axes[i].rest.half_range() < band[i]);
    let over_limit = (0..2).any(|i| max_abs[i] > limit[i]);
    let lead = if tail[1] / limit[1] > tail[0] / limit[0] {
        1
    } else {
        0
    };
    let outcome = if trip_at_s.is_some() {
        Outcome::Diverged
    } else if obs.repeat.is_some() {
        Outcome::Lco
    } else if at_rest {
        Outcome::Decayed
    } else if tail[lead] >= band[lead] && obs.axes[lead].steady(obs.tail_from) {
        Outcome::Lco
    } else {
        Outcome::Undecided
    };
    let frequency_hz = if outcome == Outcome::Decayed {
        obs.axes[0]
            .decay_frequency(band[0])
            .or_else(|| obs.axes[1].decay_frequency(band[1]))
    } else {
        tail_frequency
    };
    Run {
        speed_m_s: u,
        h0_m: h0,
        outcome,
        plunge_amplitude_m: tail[0],
        pitch_amplitude_rad: tail[1],
        frequency_hz,
        over_limit,
        trip_at_s,
        simulated_s: rig.time_s() - t0,
        bisection,
    }
}

/// The last cycles of an axis that repeat ([`AxisObserver::repeating`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Repeat {
    /// Half the peak-to-peak over them.
    half_range: f64,
    /// The largest magnitude reached.
    max_abs: f64,
    /// From the spacing of their maxima.
    frequency_hz: Option<f64>,
}

/// An extremum of one axis: time, value, and whether it is a maximum.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Extremum {
    t: f64,
    v: f64,
    max: bool,
}

/// Range of one axis from a time on.
#[derive(Debug, Clone, Copy)]
struct Window {
    from: f64,
    lo: f64,
    hi: f64,
    started: bool,
}

impl Window {
    fn new(from: f64) -> Window {
        Window {
            from,
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            started: false,
        }
    }

    fn add(&mut self, v: f64) {
        self.lo = self.lo.min(v);
        self.hi = self.hi.max(v);
    }

    fn half_range(&self) -> f64 {
        if self.hi >= self.lo {
            0.5 * (self.hi - self.lo)
        } else {
            0.0
        }
    }

    fn max_abs(&self) -> f64 {
        if self.hi >= self.lo {
            self.hi.abs().max(self.lo.abs())
        } else {
            0.0
        }
    }
}

/// The extrema and windows of one axis (position state `pos`, rate state `pos + 1`).
#[derive(Debug, Clone)]
struct AxisObserver {
    pos: usize,
    /// Sign of the latest rate beyond the dead band (0 before the first).
    sign: i8,
    /// Where the rate fell into the dead band (the carriage stuck, or released at rest).
    still_at: Option<(f64, f64)>,
    extrema: Vec<Extremum>,
    tail: Window,
    rest: Window,
}

fn sign(v: f64) -> i8 {
    if v > RATE_DEADBAND {
        1
    } else if v < -RATE_DEADBAND {
        -1
    } else {
        0
    }
}

impl AxisObserver {
    fn new(pos: usize, t0: f64, x0: f64, tail_from: f64, rest_from: f64) -> AxisObserver {
        AxisObserver {
            pos,
            sign: 0,
            still_at: Some((t0, x0)),
            extrema: Vec::with_capacity(256),
            tail: Window::new(tail_from),
            rest: Window::new(rest_from),
        }
    }

    fn emit(&mut self, t: f64, v: f64, max: bool) {
        self.extrema.push(Extremum { t, v, max });
        for w in [&mut self.tail, &mut self.rest] {
            if w.started && t >= w.from {
                w.add(v);
            }
        }
    }

    fn span(&mut self, s: &StepSpan<'_>) {
        let (p, r) = (self.pos, self.pos + 1);
        for w in [&mut self.tail, &mut self.rest] {
            if !w.started && s.to_s >= w.from {
                w.started = true;
                w.add(s.component(p, w.from.max(s.from_s)));
            }
        }
        let (r0, r1) = (s.component(r, s.from_s), s.component(r, s.to_s));
        let (s0, s1) = (sign(r0), sign(r1));
        if s0 != 0 && s1 != 0 && s0 != s1 {
            // The rate changes sign inside the stretch: an extremum there.
            let (a, b) = crate::sim::integrator::locate_root(
                |t| s.component(r, t),
                s.from_s,
                r0,
                s.to_s,
                r1,
                1e-9,
            );
            let t = 0.5 * (a + b);
            self.emit(t, s.component(p, t), s0 > 0);
            self.sign = s1;
            self.still_at = None;
            return;
        }
        if s1 == 0 {
            if self.still_at.is_none() {
                self.still_at = Some((s.to_s, s.component(p, s.to_s)));
            }
            return;
        }
        // Moving at the end of the stretch.
        if let Some((t, v)) = self.still_at.take()
            && s1 != self.sign
        {
            // It stopped and now moves the other way (or moves for the first time): the
            // stop was an extremum.
            self.emit(t, v, s1 < 0);
        } else if s0 == 0 && self.sign != 0 && s1 != self.sign {
            // Through zero within the dead band between two stretches.
            let t = s.from_s;
            self.emit(t, s.component(p, t), s1 < 0);
        }
        self.sign = s1;
    }

    /// The last value of the run closes the windows (a run that tripped before a window
    /// began has only that value in it).
    fn end(&mut self, v: f64) {
        for w in [&mut self.tail, &mut self.rest] {
            w.started = true;
            w.add(v);
        }
    }

    /// Half-cycle amplitudes of the extrema from `from` on.
    fn half_cycles(&self, from: f64) -> Vec<f64> {
        let start = self.extrema.partition_point(|e| e.t < from);
        self.extrema[start..]
            .windows(2)
            .map(|w| 0.5 * (w[1].v - w[0].v).abs())
            .collect()
    }

    /// The envelope from `from` on changed by no more than [`STEADY_TOLERANCE`] between its
    /// first and last cycles, over at least two cycles.
    fn steady(&self, from: f64) -> bool {
        let h = self.half_cycles(from);
        if h.len() < 4 {
            return false;
        }
        let first = 0.5 * (h[0] + h[1]);
        let last = 0.5 * (h[h.len() - 1] + h[h.len() - 2]);
        first > 0.0 && (last / first - 1.0).abs() <= STEADY_TOLERANCE
    }

    /// Frequency from the maxima from `from` on.
    fn tail_frequency(&self, from: f64) -> Option<f64> {
        let start = self.extrema.partition_point(|e| e.t < from);
        maxima_frequency(&self.extrema[start..])
    }

    /// Frequency of a decay: the last cycles (up to [`DECAY_CYCLES`]) whose half-cycle
    /// amplitudes are above `band`.
    fn decay_frequency(&self, band: f64) -> Option<f64> {
        let e = &self.extrema;
        // The last extremum that ends a half cycle above the band.
        let last = (1..e.len())
            .rev()
            .find(|&i| 0.5 * (e[i].v - e[i - 1].v).abs() > band)?;
        let mut first = last;
        while first > 0
            && last - (first - 1) <= 2 * DECAY_CYCLES
            && 0.5 * (e[first].v - e[first - 1].v).abs() > band
        {
            first -= 1;
        }
        maxima_frequency(&e[first..=last])
    }

    /// The last [`REPEAT_CYCLES`] cycles, if they repeat: an oscillation above `band` whose
    /// successive maxima, and successive minima, differ by no more than [`REPEAT_TOLERANCE`]
    /// of its amplitude, converging so that what is left to come (extrapolated geometrically)
    /// is within that too, at a period steady to [`REPEAT_TOLERANCE`] x 100.
    fn repeating(&self, band: f64) -> Option<Repeat> {
        let m = 2 * (REPEAT_CYCLES + 1);
        let e = self.extrema.get(self.extrema.len().checked_sub(m)?..)?;
        let (lo, hi) = e
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(x.v), h.max(x.v))
            });
        let amp = 0.5 * (hi - lo);
        if amp.is_nan() || amp <= band {
            return None;
        }
        let tol = REPEAT_TOLERANCE * amp;
        for kind in [true, false] {
            let seq: Vec<&Extremum> = e.iter().filter(|x| x.max == kind).collect();
            if seq.len() < 3 {
                return None;
            }
            let d: Vec<f64> = seq.windows(2).map(|w| w[1].v - w[0].v).collect();
            let p: Vec<f64> = seq.windows(2).map(|w| w[1].t - w[0].t).collect();
            if d.iter().any(|d| d.abs() > tol) {
                return None;
            }
            let (dk, dk1) = (d[d.len() - 1].abs(), d[d.len() - 2].abs());
            let ratio = if dk == 0.0 {
                0.0
            } else if dk1 == 0.0 {
                0.99
            } else {
                (dk / dk1).min(0.99)
            };
            if dk / (1.0 - ratio) > tol {
                return None;
            }
            if p.iter()
                .any(|q| (q - p[0]).abs() > 100.0 * REPEAT_TOLERANCE * p[0])
            {
                return None;
            }
        }
        Some(Repeat {
            half_range: amp,
            max_abs: hi.abs().max(lo.abs()),
            frequency_hz: maxima_frequency(e),
        })
    }
}

/// `(n - 1) / (t_last - t_first)` over the `n >= 2` maxima among `e`.
fn maxima_frequency(e: &[Extremum]) -> Option<f64> {
    let mut maxima = e.iter().filter(|x| x.max);
    let first = maxima.next()?;
    let (n, last) = maxima.fold((1usize, first), |(n, _), x| (n + 1, x));
    (n >= 2 && last.t > first.t).then(|| (n - 1) as f64 / (last.t - first.t))
}

/// Watches a run's motion stretch by stretch.
struct Observer {
    axes: [AxisObserver; 2],
    tail_from: f64,
    last: Option<(f64, [f64; 4])>,
    /// The rest bands of the axes, when the run is to stop once its motion repeats.
    stop_bands: Option<[f64; 2]>,
    /// The axes' repeating cycles, once the motion repeats.
    repeat: Option<[Repeat; 2]>,
}

impl Observer {
    fn new(
        t0: f64,
        x0: [f64; 4],
        tail_from: f64,
        rest_from: f64,
        stop_bands: Option<[f64; 2]>,
    ) -> Observer {
        Observer {
            axes: [
                AxisObserver::new(0, t0, x0[0], tail_from, rest_from),
                AxisObserver::new(2, t0, x0[2], tail_from, rest_from),
            ],
            tail_from,
            last: Some((t0, x0)),
            stop_bands,
            repeat: None,
        }
    }

    fn span(&mut self, s: &StepSpan<'_>) -> ControlFlow<()> {
        let before = self.axes[0].extrema.len();
        for a in &mut self.axes {
            a.span(s);
        }
        self.last = Some((s.to_s, s.at(s.to_s)));
        // Checked at each new maximum of plunge.
        if let Some(band) = self.stop_bands
            && self.axes[0].extrema.len() > before
            && self.axes[0].extrema.last().is_some_and(|e| e.max)
            && let Some(h) = self.axes[0].repeating(band[0])
            && let Some(a) = self.axes[1].repeating(band[1])
        {
            self.repeat = Some([h, a]);
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }

    /// The run ended (at its end or at a trip): the last values close the windows.
    fn finish(&mut self) {
        if let Some((_, x)) = self.last {
            self.axes[0].end(x[0]);
            self.axes[1].end(x[2]);
        }
    }
}
