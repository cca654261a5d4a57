//! The twin: the model run beside a live source (the simulator, the rig, a replay), restarted
//! from the measured state at every kick, release or speed change, and compared with the
//! measurement sample by sample (issue 25).
//!
//! [`Twin`] is the one state machine: the console feeds it the live samples and events, and
//! `flutterlab twin --from REC.mcap` feeds it a recording's ([`offline`]). Per segment (from
//! one restart to the next) it keeps the measured and the twin's plunge and pitch, counts the
//! measured cycles, and gives over the last [`TwinConfig::window_cycles`] cycles:
//! - the residual: RMS of `h_measured - h_twin` and of `alpha_measured - alpha_twin`, and the
//!   plunge residual over the measured motion's RMS (the *residual ratio*);
//! - the amplitude drift (the twin's amplitude over the measured one, minus 1), the phase
//!   drift (the twin's phase against the measured at the measured frequency), both
//!   frequencies, and the decay per cycle of each (the damping).
//!
//! When the residual ratio stays beyond [`TwinConfig::alarm_ratio`] for
//! [`TwinConfig::alarm_cycles`] consecutive cycles, a latched [`TwinAlarm`] says the rig no
//! longer matches its profile, with what differs most and what to do.
//!
//! The restart state: a first guess of `h`, `alpha` and their rates from a trailing quadratic
//! least-squares fit over the last [`RATE_FIT_S`] of samples, refined so that the model's own
//! run from it fits the next [`INIT_FIT_S`] of encoder readings (output-error least squares,
//! Levenberg-Marquardt in encoder counts; live and offline alike: the twin's traces appear
//! that much after the restart); the tunnel speed from the pitot (mean over the
//! last [`SPEED_FIT_S`]). The model's inflow states start at zero (`RigSim::set_state`).

pub mod offline;

use crate::model::{Axis, ModelConfig, Profile};
use crate::record::Event;
use crate::sim::channels::speed_from_pitot;
use crate::sim::{Channel, RigSim, Sample};
use serde::Serialize;
use std::collections::VecDeque;

/// Span of the trailing fit that gives the restart rates, s.
pub const RATE_FIT_S: f64 = 0.020;
/// Span of samples after a restart the start state is refined on (by the model's own run over
/// it: the twin's traces start this much after the restart, drawn from the restart), s.
pub const INIT_FIT_S: f64 = 0.1;
/// Gauss-Newton (Levenberg-Marquardt) iterations of that refinement.
pub const INIT_ITERATIONS: usize = 6;
/// Span the restart speed is averaged over, s.
pub const SPEED_FIT_S: f64 = 0.5;
/// Plunge RMS, in encoder counts, below which the wing counts as at rest: the residual ratio's
/// smallest denominator (10 counts: 50 um on NATA II).
pub const REST_COUNTS: f64 = 10.0;
/// Longest segment kept for the comparison, s (older samples of a segment are dropped).
pub const MAX_KEEP_S: f64 = 60.0;

/// What the twin compares over, and when it raises its alarm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TwinConfig {
    /// Time after an event before the twin restarts from the measured state (the hand's
    /// release and the tunnel's settling), s.
    pub settle_s: f64,
    /// Cycles of the measured motion the residual is taken over.
    pub window_cycles: usize,
    /// Span the residual is taken over when the motion has no cycles (decayed to rest), s.
    pub rest_window_s: f64,
    /// Residual ratio (plunge residual RMS over the measured plunge RMS) beyond which a cycle
    /// counts as not matching.
    pub alarm_ratio: f64,
    /// Consecutive non-matching cycles that raise the (latched) alarm.
    pub alarm_cycles: usize,
}

impl Default for TwinConfig {
    fn default() -> Self {
        TwinConfig {
            settle_s: 0.05,
            window_cycles: 5,
            rest_window_s: 1.0,
            alarm_ratio: 0.25,
            alarm_cycles: 10,
        }
    }
}

/// Why the twin cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TwinError {
    #[error(
        "the recording's sample rate {recording_hz:.3} Hz is not the profile's {profile_hz:.3} Hz: \
         the twin steps the model at the profile's rate (use the profile the recording was made with)"
    )]
    SampleRate { recording_hz: f64, profile_hz: f64 },
    #[error("twin setting {field}: {problem}")]
    Config {
        field: &'static str,
        problem: String,
    },
    #[error("the recording has no samples the twin can compare with: {0}")]
    NoSamples(String),
}

impl TwinConfig {
    pub fn validate(&self) -> Result<(), TwinError> {
        let bad = |field, problem: &str| TwinError::Config {
            field,
            problem: problem.to_string(),
        };
        if !(self.settle_s.is_finite() && (0.0..=10.0).contains(&self.settle_s)) {
            return Err(bad("settle_s", "must be 0-10 s"));
        }
        if !(1..=100).contains(&self.window_cycles) {
            return Err(bad("window_cycles", "must be 1-100"));
        }
        if !(self.rest_window_s.is_finite() && self.rest_window_s > 0.0) {
            return Err(bad("rest_window_s", "must be > 0 s"));
        }
        if !(self.alarm_ratio.is_finite() && self.alarm_ratio > 0.0) {
            return Err(bad("alarm_ratio", "must be > 0"));
        }
        if !(1..=10_000).contains(&self.alarm_cycles) {
            return Err(bad("alarm_cycles", "must be 1-10000"));
        }
        Ok(())
    }
}

/// What the twin differs in most, when it parts from the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Differs {
    Amplitude,
    Frequency,
    Damping,
}

impl Differs {
    pub fn name(self) -> &'static str {
        match self {
            Differs::Amplitude => "amplitude",
            Differs::Frequency => "frequency",
            Differs::Damping => "damping",
        }
    }
}

/// The latched alarm: the rig no longer behaves like its profile.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwinAlarm {
    /// Sample time the alarm was raised, s.
    pub t_s: f64,
    pub differs: Differs,
    pub message: String,
}

/// The comparison over the last cycles of the current segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Comparison {
    /// Span compared, s, and the measured cycles in it (0: the motion is at rest).
    pub window_s: f64,
    pub cycles: usize,
    /// RMS of measured minus twin, m and rad.
    pub residual_h_m: f64,
    pub residual_alpha_rad: f64,
    /// RMS of the measured motion about its mean over the window, m and rad.
    pub measured_rms_h_m: f64,
    pub measured_rms_alpha_rad: f64,
    /// `residual_h_m` over the larger of the measured and the twin's plunge RMS (at least
    /// [`REST_COUNTS`] encoder counts).
    pub residual_ratio: f64,
    /// Half peak-to-peak plunge, measured and twin, m.
    pub amplitude_m: f64,
    pub twin_amplitude_m: f64,
    /// `twin_amplitude / amplitude - 1` (0 when the measured motion is at the noise level).
    pub amplitude_drift: f64,
    /// Twin's plunge phase minus the measured one at the measured frequency, deg (-180..180];
    /// 0 at rest.
    pub phase_drift_deg: f64,
    /// Frequencies from upward crossings, Hz (0 where no full cycle).
    pub frequency_hz: f64,
    pub twin_frequency_hz: f64,
    /// Logarithmic decrement per cycle of the plunge peaks (positive: decaying), measured
    /// and twin; 0 where fewer than two cycles.
    pub decrement: f64,
    pub twin_decrement: f64,
}

/// The twin's state as the console shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwinStatus {
    /// Running (comparing), waiting for a restart, or held (hands on, link down).
    pub state: TwinState,
    /// Segment start (the restart time), s.
    pub segment_start_s: Option<f64>,
    pub comparison: Option<Comparison>,
    pub alarm: Option<TwinAlarm>,
    /// Consecutive cycles beyond the alarm ratio.
    pub mismatched_cycles: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TwinState {
    /// Waiting for the first restart (no samples yet, or an event's settling time).
    Waiting,
    Running,
    /// A hand holds the wing, or the link is down: no comparison until the next release.
    Held,
    /// The model could not start from the measured state (the reason).
    Failed,
}

/// Where the twin's tunnel speed came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedSource {
    /// the recorded set point, confirmed by the pitot
    SetPoint,
    /// the pitot's mean (no set point, or the tunnel not at it)
    Pitot,
}

/// One sample's pair, measured and twin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    pub t_s: f64,
    pub h_m: f64,
    pub alpha_rad: f64,
    pub twin_h_m: f64,
    pub twin_alpha_rad: f64,
}

/// A finished (or current) segment, for the offline report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Segment {
    pub start_s: f64,
    pub end_s: f64,
    /// What started it (the event).
    pub cause: String,
    pub speed_m_s: f64,
    pub speed_source: SpeedSource,
    /// The last comparison of the segment (over its last cycles, or its last rest window).
    pub comparison: Option<Comparison>,
    /// The comparison with the largest residual ratio in the segment (e.g. during a decay
    /// that ended at rest).
    pub worst: Option<Comparison>,
    /// Why there is no comparison, where there is none.
    pub note: Option<String>,
}

/// The twin beside a source. Feed it every sample ([`Twin::sample`]) and event
/// ([`Twin::event`]) in time order.
pub struct Twin {
    profile: Profile,
    model: ModelConfig,
    cfg: TwinConfig,
    dt_s: f64,
    rig: Option<RigSim>,
    state: TwinState,
    restart_at: Option<f64>,
    cause: String,
    locks: (bool, bool),
    /// recent measured samples, for the restart fit
    recent: VecDeque<(f64, f64, f64, f64)>,
    /// the segment's pairs
    pairs: VecDeque<Pair>,
    segment_start: Option<f64>,
    segment_speed: f64,
    /// upward crossing times of the measured plunge (about the segment's mean)
    crossings: Vec<f64>,
    above: Option<bool>,
    mean_h: Mean,
    mismatched: usize,
    alarm: Option<TwinAlarm>,
    last_cmp: Option<Comparison>,
    last_cmp_t: Option<f64>,
    worst_cmp: Option<Comparison>,
    finished: Vec<Segment>,
    fail_note: Option<String>,
    set_speed: Option<f64>,
    speed_source: SpeedSource,
    init: Option<InitFit>,
    /// plunge RMS below which the motion counts as at rest (the ratio's smallest denominator)
    floor_h_m: f64,
    /// flap angle beyond which the twin holds (its model has no flap input), rad
    flap_hold_rad: f64,
    /// held because the flap reads off centre
    flap_held: bool,
}

/// The flap encoder's counts off centre beyond which the twin holds: a controller is moving
/// the flap, and the twin's model has no flap input.
pub const FLAP_HOLD_COUNTS: f64 = 3.0;

/// A restart collecting the samples its start state is fitted to.
#[derive(Debug, Clone)]
struct InitFit {
    t0: f64,
    guess: [f64; 4],
    speed: f64,
    /// measured (h, alpha) from t0 on
    samples: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, Copy, Default)]
struct Mean {
    n: f64,
    sum: f64,
}

impl Mean {
    fn push(&mut self, x: f64) {
        self.n += 1.0;
        self.sum += x;
    }
    fn get(&self) -> f64 {
        if self.n > 0.0 { self.sum / self.n } else { 0.0 }
    }
}

impl Twin {
    pub fn new(profile: &Profile, model: ModelConfig, cfg: TwinConfig) -> Result<Twin, TwinError> {
        cfg.validate()?;
        let rig = RigSim::new(profile, model);
        let dt_s = rig.sample_period_s();
        let floor_h_m = REST_COUNTS * profile.sensors.plunge_encoder_m_per_count;
        Ok(Twin {
            profile: profile.clone(),
            model,
            cfg,
            dt_s,
            rig: None,
            state: TwinState::Waiting,
            restart_at: None,
            cause: "start".to_string(),
            locks: (false, false),
            recent: VecDeque::new(),
            pairs: VecDeque::new(),
            segment_start: None,
            segment_speed: 0.0,
            crossings: Vec::new(),
            above: None,
            mean_h: Mean::default(),
            mismatched: 0,
            alarm: None,
            last_cmp: None,
            last_cmp_t: None,
            worst_cmp: None,
            finished: Vec::new(),
            fail_note: None,
            floor_h_m,
            flap_hold_rad: FLAP_HOLD_COUNTS
                * profile
                    .flap
                    .as_ref()
                    .map_or(1e-4, |f| f.encoder_rad_per_count),
            flap_held: false,
            set_speed: None,
            speed_source: SpeedSource::Pitot,
            init: None,
        })
    }

    /// The tunnel's set point when the twin joins a running source (it is used where the
    /// pitot confirms it, as a recorded set point is).
    pub fn with_set_point(mut self, u_m_s: f64) -> Twin {
        if u_m_s.is_finite() {
            self.set_speed = Some(u_m_s);
        }
        self
    }

    pub fn config(&self) -> TwinConfig {
        self.cfg
    }

    /// The sample period the twin steps at, s.
    pub fn sample_period_s(&self) -> f64 {
        self.dt_s
    }

    /// An event at `t_s`: kicks, releases, speed and model changes restart the twin after
    /// the settling time; a hold or a lost link holds it.
    pub fn event(&mut self, t_s: f64, event: &Event) {
        match event {
            Event::Kick { axis, .. } => {
                let what = match axis {
                    Axis::Plunge => "plunge kick",
                    Axis::Pitch => "pitch kick",
                };
                self.restart_after(t_s, what)
            }
            Event::Release => self.restart_after(t_s, "release"),
            Event::SpeedSet { u_m_s } => {
                self.set_speed = Some(*u_m_s);
                self.restart_after(t_s, &format!("speed {u_m_s:.2} m/s"))
            }
            Event::ModelChanged { model } => {
                self.model = *model;
                self.restart_after(t_s, "model changed")
            }
            Event::Gust { .. } => self.restart_after(t_s, "gust set"),
            Event::Lock { axis, locked } => {
                match axis {
                    Axis::Plunge => self.locks.0 = *locked,
                    Axis::Pitch => self.locks.1 = *locked,
                }
                self.restart_after(t_s, if *locked { "lock" } else { "unlock" })
            }
            Event::Reconnected => self.restart_after(t_s, "link back"),
            Event::Hold { .. } => self.hold(t_s, "hand on the wing"),
            Event::LinkLost { .. } => self.hold(t_s, "link lost"),
            Event::Gap { .. } => self.restart_after(t_s, "samples lost"),
            Event::Marker { .. }
            | Event::Alarm { .. }
            | Event::Note { .. }
            | Event::Command { .. } => {}
        }
    }

    /// Restarts the twin from the measured state after the settling time (e.g. a replay
    /// sought to another time).
    pub fn restart_now(&mut self, t_s: f64, cause: &str) {
        self.restart_after(t_s, cause);
    }

    fn restart_after(&mut self, t_s: f64, cause: &str) {
        self.close_segment(t_s);
        self.restart_at = Some(t_s + self.cfg.settle_s);
        self.cause = cause.to_string();
        if self.state != TwinState::Held || cause != "samples lost" {
            self.state = TwinState::Waiting;
        }
    }

    fn hold(&mut self, t_s: f64, cause: &str) {
        self.close_segment(t_s);
        self.restart_at = None;
        self.cause = cause.to_string();
        self.state = TwinState::Held;
    }

    fn close_segment(&mut self, t_s: f64) {
        if let Some(start) = self.segment_start.take() {
            self.finished.push(Segment {
                start_s: start,
                end_s: t_s,
                cause: self.cause.clone(),
                speed_m_s: self.segment_speed,
                speed_source: self.speed_source,
                comparison: self.last_cmp,
                worst: self.worst_cmp,
                note: match (&self.last_cmp, &self.fail_note) {
                    (None, Some(n)) => Some(n.clone()),
                    (None, None) => Some("too short to compare".to_string()),
                    _ => None,
                },
            });
        } else if let Some(note) = self.fail_note.take() {
            self.finished.push(Segment {
                start_s: t_s,
                end_s: t_s,
                cause: self.cause.clone(),
                speed_m_s: self.segment_speed,
                speed_source: self.speed_source,
                comparison: None,
                worst: None,
                note: Some(note),
            });
        }
        self.rig = None;
        self.init = None;
        self.pairs.clear();
        self.crossings.clear();
        self.above = None;
        self.mean_h = Mean::default();
        self.last_cmp = None;
        self.last_cmp_t = None;
        self.worst_cmp = None;
        self.fail_note = None;
    }

    /// One measured sample; returns the twin's pair for it while the twin runs.
    pub fn sample(&mut self, s: &Sample) -> Option<Pair> {
        let h = s.get(Channel::Plunge);
        let alpha = s.get(Channel::Pitch);
        let q = s.get(Channel::Pitot);
        self.recent.push_back((s.t_s, h, alpha, q));
        let keep = ((SPEED_FIT_S / self.dt_s).ceil() as usize).max(8);
        while self.recent.len() > keep {
            self.recent.pop_front();
        }
        let flap = s.get(Channel::Flap);
        let off_centre = flap.is_finite() && flap.abs() > self.flap_hold_rad;
        if off_centre && !self.flap_held {
            self.flap_held = true;
            self.hold(s.t_s, "flap off centre (the twin has no flap input)");
        } else if !off_centre && self.flap_held {
            self.flap_held = false;
            self.restart_after(s.t_s, "flap centred");
        }
        if self.state == TwinState::Held {
            return None;
        }
        if let Some(mut init) = self.init.take() {
            init.samples.push((h, alpha));
            if init.samples.len() >= self.init_len() {
                self.start(init);
            } else {
                self.init = Some(init);
            }
            return None;
        }
        if self.rig.is_none() {
            let due = match self.restart_at {
                Some(t) => s.t_s >= t - 0.5 * self.dt_s,
                // no event yet: start on the first samples (a live source joined mid-run)
                None => self.state == TwinState::Waiting && self.segment_start.is_none(),
            };
            // the pitot's mean needs its span where no set point says the speed
            let need = if self.set_speed.is_some() {
                self.fit_len()
            } else {
                self.fit_len()
                    .max((SPEED_FIT_S / self.dt_s).round() as usize)
            };
            if due && self.recent.len() >= need {
                self.restart(s.t_s);
            }
            return None;
        }
        let rig = self.rig.as_mut()?;
        let truth = rig.advance();
        if rig.trip().is_some() {
            self.fail_note = Some(format!(
                "the model tripped at {:.3} s ({}): it left the rig's stops",
                s.t_s,
                rig.trip().map(|t| t.reason.clone()).unwrap_or_default()
            ));
            self.state = TwinState::Failed;
            self.rig = None;
            return None;
        }
        let pair = Pair {
            t_s: s.t_s,
            h_m: h,
            alpha_rad: alpha,
            twin_h_m: truth.h_m,
            twin_alpha_rad: truth.alpha_rad,
        };
        self.push_pair(pair);
        Some(pair)
    }

    fn init_len(&self) -> usize {
        ((INIT_FIT_S / self.dt_s).round() as usize).max(8)
    }

    fn fit_len(&self) -> usize {
        ((RATE_FIT_S / self.dt_s).round() as usize + 1).max(5)
    }

    /// The restart is due at this sample: the first guess of the state from the trailing fit,
    /// then [`INIT_FIT_S`] of samples to refine it ([`Twin::start`]).
    fn restart(&mut self, t_s: f64) {
        let n = self.fit_len();
        let pts: Vec<(f64, f64, f64)> = self
            .recent
            .iter()
            .rev()
            .take(n)
            .map(|&(t, h, a, _)| (t - t_s, h, a))
            .collect();
        let (h, hd) = quadratic_end(pts.iter().map(|p| (p.0, p.1)));
        let (a, ad) = quadratic_end(pts.iter().map(|p| (p.0, p.2)));
        let Some(&(_, h0, a0, _)) = self.recent.back() else {
            // no sample to start from (restart() is called on a sample, after it is kept)
            return;
        };
        let speed = self.restart_speed();
        self.restart_at = None;
        self.init = Some(InitFit {
            t0: t_s,
            guess: [h, hd, a, ad],
            speed,
            samples: vec![(h0, a0)],
        });
        self.state = TwinState::Waiting;
    }

    /// The refined start: the state at `t0` whose model run best fits the first
    /// [`INIT_FIT_S`] of samples (Gauss-Newton, in encoder counts), then the model run from it
    /// through those samples.
    fn start(&mut self, init: InitFit) {
        let InitFit {
            t0,
            guess,
            speed,
            samples,
        } = init;
        let x0 = self.refine(guess, speed, &samples).unwrap_or(guess);
        let mut rig = RigSim::new(&self.profile, self.model);
        let started = (|| {
            rig.set_speed(speed)?;
            rig.lock_plunge(self.locks.0);
            rig.lock_pitch(self.locks.1);
            rig.set_state(x0[0], x0[1], x0[2], x0[3])
        })();
        match started {
            Ok(()) => {
                self.segment_start = Some(t0);
                self.segment_speed = speed;
                self.fail_note = None;
                self.state = TwinState::Running;
                let first = rig.truth();
                self.rig = Some(rig);
                self.push_pair(Pair {
                    t_s: t0,
                    h_m: samples[0].0,
                    alpha_rad: samples[0].1,
                    twin_h_m: first.h_m,
                    twin_alpha_rad: first.alpha_rad,
                });
                for (k, &(h, a)) in samples.iter().enumerate().skip(1) {
                    let Some(rig) = self.rig.as_mut() else { break };
                    let truth = rig.advance();
                    self.push_pair(Pair {
                        t_s: t0 + k as f64 * self.dt_s,
                        h_m: h,
                        alpha_rad: a,
                        twin_h_m: truth.h_m,
                        twin_alpha_rad: truth.alpha_rad,
                    });
                }
            }
            Err(e) => {
                self.fail_note = Some(format!(
                    "the model could not start from the measured state at {t0:.3} s \
                     (h {:.2} mm, alpha {:.4} rad, {speed:.2} m/s): {e}",
                    x0[0] * 1e3,
                    x0[2]
                ));
                self.state = TwinState::Failed;
            }
        }
    }

    /// The model's plunge and pitch over `n` samples from the state `x0` at the first.
    fn run_from(&self, x0: [f64; 4], speed: f64, n: usize) -> Option<Vec<(f64, f64)>> {
        let mut rig = RigSim::new(&self.profile, self.model);
        rig.set_speed(speed).ok()?;
        rig.lock_plunge(self.locks.0);
        rig.lock_pitch(self.locks.1);
        rig.set_state(x0[0], x0[1], x0[2], x0[3]).ok()?;
        let mut out = Vec::with_capacity(n);
        let t = rig.truth();
        out.push((t.h_m, t.alpha_rad));
        for _ in 1..n {
            let t = rig.advance();
            if rig.trip().is_some() {
                return None;
            }
            out.push((t.h_m, t.alpha_rad));
        }
        Some(out)
    }

    /// Levenberg-Marquardt on the four start states, residuals in encoder counts.
    fn refine(&self, guess: [f64; 4], speed: f64, samples: &[(f64, f64)]) -> Option<[f64; 4]> {
        let qh = self.profile.sensors.plunge_encoder_m_per_count;
        let qa = self.profile.sensors.pitch_encoder_rad_per_count;
        let n = samples.len();
        let resid = |x: [f64; 4]| -> Option<Vec<f64>> {
            let run = self.run_from(x, speed, n)?;
            let mut r = Vec::with_capacity(2 * n);
            for (m, t) in samples.iter().zip(&run) {
                r.push((m.0 - t.0) / qh);
                r.push((m.1 - t.1) / qa);
            }
            Some(r)
        };
        let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
        let steps = [qh, qh / self.dt_s * 0.1, qa, qa / self.dt_s * 0.1];
        let mut x = guess;
        let mut r = resid(x)?;
        let mut c = cost(&r);
        let mut lambda = 1e-3;
        for _ in 0..INIT_ITERATIONS {
            let mut jac = nalgebra::DMatrix::<f64>::zeros(r.len(), 4);
            for j in 0..4 {
                let mut xp = x;
                xp[j] += steps[j];
                let rp = resid(xp)?;
                for i in 0..r.len() {
                    // d(model)/dx = -(d resid)/dx
                    jac[(i, j)] = (rp[i] - r[i]) / steps[j];
                }
            }
            let rv = nalgebra::DVector::from_vec(r.clone());
            let jtj = jac.transpose() * &jac;
            let jtr = jac.transpose() * &rv;
            let mut improved = false;
            for _ in 0..6 {
                let mut a = jtj.clone();
                for k in 0..4 {
                    a[(k, k)] *= 1.0 + lambda;
                    a[(k, k)] += 1e-12;
                }
                let Some(d) = a.lu().solve(&(-&jtr)) else {
                    lambda *= 10.0;
                    continue;
                };
                let xn = [x[0] + d[0], x[1] + d[1], x[2] + d[2], x[3] + d[3]];
                if let Some(rn) = resid(xn) {
                    let cn = cost(&rn);
                    if cn < c {
                        x = xn;
                        r = rn;
                        c = cn;
                        lambda = (lambda * 0.3).max(1e-9);
                        improved = true;
                        break;
                    }
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        Some(x)
    }

    /// The tunnel speed the twin restarts at: the last set point where the pitot's mean
    /// agrees with it (within three standard errors of the mean, or 0.5 %), else the pitot's
    /// mean (a tunnel not yet at its set point, or no set point recorded).
    fn restart_speed(&mut self) -> f64 {
        let nq = ((SPEED_FIT_S / self.dt_s).round() as usize).max(1);
        let q: Vec<f64> = self.recent.iter().rev().take(nq).map(|r| r.3).collect();
        let n = q.len() as f64;
        let q_mean = q.iter().sum::<f64>() / n;
        let q_sd = if q.len() > 1 {
            (q.iter().map(|v| (v - q_mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        let rho = self.profile.air.rho_kg_m3;
        let pitot = speed_from_pitot(q_mean, rho);
        // dU = dq / (rho U)
        let se_u = if pitot > 0.0 {
            q_sd / n.sqrt() / (rho * pitot)
        } else {
            0.0
        };
        match self.set_speed {
            Some(u) if (pitot - u).abs() <= (3.0 * se_u).max(0.005 * u.abs()) => {
                self.speed_source = SpeedSource::SetPoint;
                u
            }
            _ => {
                self.speed_source = SpeedSource::Pitot;
                pitot
            }
        }
    }

    fn push_pair(&mut self, p: Pair) {
        self.mean_h.push(p.h_m);
        let mean = self.mean_h.get();
        // hysteresis of 3 encoder counts against quantisation chatter
        let band = 3.0 * self.profile.sensors.plunge_encoder_m_per_count;
        let x = p.h_m - mean;
        let new_above = if x > band {
            Some(true)
        } else if x < -band {
            Some(false)
        } else {
            self.above
        };
        let crossed = self.above == Some(false) && new_above == Some(true);
        self.above = new_above;
        self.pairs.push_back(p);
        let keep = (MAX_KEEP_S / self.dt_s) as usize;
        while self.pairs.len() > keep {
            self.pairs.pop_front();
        }
        if crossed {
            self.crossings.push(p.t_s);
            if self.crossings.len() > 4 * self.cfg.window_cycles + 8 {
                self.crossings.remove(0);
            }
            self.cycle_done(p.t_s);
        } else if self.at_rest(p.t_s) {
            // no cycle for a while (at rest, or decayed): compare once per rest window
            let since = self.last_cmp_t.or(self.segment_start).unwrap_or(p.t_s);
            if p.t_s - since >= self.cfg.rest_window_s - 0.5 * self.dt_s {
                self.cycle_done(p.t_s);
            }
        }
    }

    /// No upward crossing for longer than the rest window or two of the last periods.
    fn at_rest(&self, t_s: f64) -> bool {
        match self.crossings.as_slice() {
            [] | [_] => true,
            [.., a, b] => t_s - b > self.cfg.rest_window_s.max(2.0 * (b - a)),
        }
    }

    fn cycle_done(&mut self, t_s: f64) {
        self.last_cmp_t = Some(t_s);
        let cmp = self.compare();
        self.last_cmp = cmp;
        let Some(c) = cmp else { return };
        if self
            .worst_cmp
            .is_none_or(|w| c.residual_ratio > w.residual_ratio)
        {
            self.worst_cmp = Some(c);
        }
        if c.residual_ratio > self.cfg.alarm_ratio {
            self.mismatched += 1;
        } else {
            self.mismatched = 0;
        }
        if self.alarm.is_none() && self.mismatched >= self.cfg.alarm_cycles {
            let differs = most_different(&c);
            let what = match differs {
                Differs::Amplitude => format!(
                    "the amplitude: the model's {:.2} mm against the rig's {:.2} mm",
                    c.twin_amplitude_m * 1e3,
                    c.amplitude_m * 1e3
                ),
                Differs::Frequency => format!(
                    "the frequency: the model's {:.3} Hz against the rig's {:.3} Hz",
                    c.twin_frequency_hz, c.frequency_hz
                ),
                Differs::Damping => format!(
                    "the damping: the model's decrement {:.3} per cycle against the rig's {:.3}",
                    c.twin_decrement, c.decrement
                ),
            };
            self.alarm = Some(TwinAlarm {
                t_s,
                differs,
                message: format!(
                    "the rig no longer matches its profile: the plunge residual is {:.0} % of \
                     the motion for {} cycles (the alarm is at {:.0} %); most different is {what}. \
                     Re-identify the rig, or update the profile from the last sweep \
                     (flutterlab update --from SWEEP.mcap)",
                    c.residual_ratio * 100.0,
                    self.mismatched,
                    self.cfg.alarm_ratio * 100.0
                ),
            });
        }
    }

    /// The comparison over the window that ends at the latest sample.
    fn compare(&self) -> Option<Comparison> {
        let last = self.pairs.back()?;
        let cycles_avail = self.crossings.len().saturating_sub(1);
        let (from, cycles) = if cycles_avail >= 1 && !self.at_rest(last.t_s) {
            let k = cycles_avail.min(self.cfg.window_cycles);
            (self.crossings[self.crossings.len() - 1 - k], k)
        } else {
            (last.t_s - self.cfg.rest_window_s, 0)
        };
        let w: Vec<&Pair> = self
            .pairs
            .iter()
            .filter(|p| p.t_s >= from - 0.5 * self.dt_s)
            .collect();
        if w.len() < 4 {
            return None;
        }
        let n = w.len() as f64;
        let rms =
            |f: &dyn Fn(&Pair) -> f64| (w.iter().map(|p| f(p).powi(2)).sum::<f64>() / n).sqrt();
        let mh = w.iter().map(|p| p.h_m).sum::<f64>() / n;
        let ma = w.iter().map(|p| p.alpha_rad).sum::<f64>() / n;
        // At rest the comparison is of the motion about each one's mean: where dry friction
        // stopped the wing is chance, not a property of the model.
        let (oh, oa) = if cycles == 0 {
            (
                w.iter().map(|p| p.twin_h_m).sum::<f64>() / n - mh,
                w.iter().map(|p| p.twin_alpha_rad).sum::<f64>() / n - ma,
            )
        } else {
            (0.0, 0.0)
        };
        let residual_h_m = rms(&|p| p.h_m - p.twin_h_m + oh);
        let residual_alpha_rad = rms(&|p| p.alpha_rad - p.twin_alpha_rad + oa);
        let measured_rms_h_m = rms(&|p| p.h_m - mh);
        let measured_rms_alpha_rad = rms(&|p| p.alpha_rad - ma);
        // over the larger of the two motions: a model in LCO beside a rig at rest is 100 %
        let mt = w.iter().map(|p| p.twin_h_m).sum::<f64>() / n;
        let twin_rms_h_m = rms(&|p| p.twin_h_m - mt);
        let residual_ratio = residual_h_m / measured_rms_h_m.max(twin_rms_h_m).max(self.floor_h_m);
        let half_pp = |f: &dyn Fn(&Pair) -> f64| {
            let (lo, hi) = w
                .iter()
                .map(|p| f(p))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                });
            0.5 * (hi - lo)
        };
        let amplitude_m = half_pp(&|p| p.h_m);
        let twin_amplitude_m = half_pp(&|p| p.twin_h_m);
        let count = self.profile.sensors.plunge_encoder_m_per_count;
        let moving = amplitude_m > 4.0 * count;
        // against at least 4 counts: a model moving beside a rig at rest is a large drift
        let amplitude_drift = if moving || twin_amplitude_m > 4.0 * count {
            (twin_amplitude_m - amplitude_m) / amplitude_m.max(4.0 * count)
        } else {
            0.0
        };
        let span = last.t_s - from;
        let frequency_hz = if cycles >= 1 {
            cycles as f64 / span
        } else {
            0.0
        };
        let twin_cross = upward_crossings(
            &w,
            |p| p.twin_h_m,
            self.profile.sensors.plunge_encoder_m_per_count,
        );
        let twin_frequency_hz = if twin_cross.len() >= 2 {
            (twin_cross.len() - 1) as f64 / (twin_cross[twin_cross.len() - 1] - twin_cross[0])
        } else {
            0.0
        };
        let phase_drift_deg = if cycles >= 1 && moving {
            let om = 2.0 * std::f64::consts::PI * frequency_hz;
            let (mut mr, mut mi, mut tr, mut ti) = (0.0, 0.0, 0.0, 0.0);
            for p in &w {
                let (s, c) = (om * p.t_s).sin_cos();
                mr += (p.h_m - mh) * c;
                mi -= (p.h_m - mh) * s;
                tr += (p.twin_h_m - mh) * c;
                ti -= (p.twin_h_m - mh) * s;
            }
            let d = ti.atan2(tr) - mi.atan2(mr);
            let d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            d.to_degrees()
        } else {
            0.0
        };
        let decrement = decrement_of(&w, |p| p.h_m - mh, cycles);
        let twin_decrement = decrement_of(&w, |p| p.twin_h_m - mh, cycles);
        Some(Comparison {
            window_s: span,
            cycles,
            residual_h_m,
            residual_alpha_rad,
            measured_rms_h_m,
            measured_rms_alpha_rad,
            residual_ratio,
            amplitude_m,
            twin_amplitude_m,
            amplitude_drift,
            phase_drift_deg,
            frequency_hz,
            twin_frequency_hz,
            decrement,
            twin_decrement,
        })
    }

    pub fn status(&self) -> TwinStatus {
        TwinStatus {
            state: self.state,
            segment_start_s: self.segment_start,
            comparison: self.last_cmp,
            alarm: self.alarm.clone(),
            mismatched_cycles: self.mismatched,
        }
    }

    /// Clears the latched alarm (the operator acknowledged it).
    pub fn acknowledge(&mut self) {
        self.alarm = None;
        self.mismatched = 0;
    }

    /// The segments so far, the current one closed at `end_s`.
    pub fn finish(mut self, end_s: f64) -> Vec<Segment> {
        self.close_segment(end_s);
        self.finished
    }

    /// The current segment's pairs (for drawing the twin's traces over the measured ones).
    pub fn pairs(&self) -> impl Iterator<Item = &Pair> {
        self.pairs.iter()
    }
}

/// Which of amplitude, frequency and damping differs most (each scaled to what a mismatch
/// of it does to the residual over the window).
fn most_different(c: &Comparison) -> Differs {
    let amp = c.amplitude_drift.abs();
    // a frequency error drifts the phase by 2 pi df/f per cycle: over the window's cycles
    let freq = if c.frequency_hz > 0.0 && c.twin_frequency_hz > 0.0 {
        2.0 * std::f64::consts::PI
            * (c.twin_frequency_hz / c.frequency_hz - 1.0).abs()
            * c.cycles.max(1) as f64
    } else {
        0.0
    };
    let damp = (c.twin_decrement - c.decrement).abs() * c.cycles.max(1) as f64;
    if freq >= amp && freq >= damp {
        Differs::Frequency
    } else if damp > amp {
        Differs::Damping
    } else {
        Differs::Amplitude
    }
}

fn upward_crossings(w: &[&Pair], f: impl Fn(&Pair) -> f64, count: f64) -> Vec<f64> {
    let n = w.len() as f64;
    let m = w.iter().map(|p| f(p)).sum::<f64>() / n;
    let band = 3.0 * count;
    let mut above: Option<bool> = None;
    let mut out = Vec::new();
    for p in w {
        let x = f(p) - m;
        let a = if x > band {
            Some(true)
        } else if x < -band {
            Some(false)
        } else {
            above
        };
        if above == Some(false) && a == Some(true) {
            out.push(p.t_s);
        }
        above = a;
    }
    out
}

/// Log decrement per cycle from the first and last cycle's peaks of the window.
fn decrement_of(w: &[&Pair], f: impl Fn(&Pair) -> f64, cycles: usize) -> f64 {
    if cycles < 2 || w.len() < 8 {
        return 0.0;
    }
    let per = w.len() / cycles;
    let peak = |s: &[&Pair]| s.iter().map(|p| f(p).abs()).fold(0.0, f64::max);
    let first = peak(&w[..per]);
    let last = peak(&w[w.len() - per..]);
    if first > 0.0 && last > 0.0 {
        (first / last).ln() / (cycles - 1) as f64
    } else {
        0.0
    }
}

/// Value and slope at `t = 0` of the least-squares quadratic through `(t, y)` points.
pub fn quadratic_end(points: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = points.collect();
    if pts.is_empty() {
        return (0.0, 0.0);
    }
    if pts.len() < 3 {
        return (pts[0].1, 0.0);
    }
    // normal equations in (1, t, t^2), scaled by the span for conditioning
    let span = pts.iter().map(|p| p.0.abs()).fold(0.0, f64::max).max(1e-12);
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for &(t, y) in &pts {
        let u = t / span;
        let b = nalgebra::Vector3::new(1.0, u, u * u);
        m += b * b.transpose();
        r += b * y;
    }
    match m.lu().solve(&r) {
        Some(c) => (c[0], c[1] / span),
        None => (pts[0].1, 0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_end_gives_value_and_slope_of_a_parabola_exactly() {
        let pts = (0..11).map(|j| {
            let t = -(j as f64) * 1e-3;
            (t, 2.0 + 3.0 * t - 40.0 * t * t)
        });
        let (v, s) = quadratic_end(pts);
        assert!((v - 2.0).abs() < 1e-12, "{v}");
        assert!((s - 3.0).abs() < 1e-9, "{s}");
    }

    #[test]
    fn a_bad_config_is_refused_naming_the_field() {
        let cfg = TwinConfig {
            alarm_cycles: 0,
            ..TwinConfig::default()
        };
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("alarm_cycles"), "{e}");
    }
}
