//! The armed controller: a pure state machine stepped once per sample between the acquisition
//! and the source's flap.
//!
//! ```text
//! Disarmed --arm request (preconditions)--> Checking --flap follows--> Armed
//!     ^                                        |                         |
//!     +---- centred <--- Disarming <-----------+---- disarm (reason) ----+
//! ```
//!
//! - **Arm request** ([`Arming::request_arm`]): refused unless every precondition holds
//!   ([`Arming::preconditions`]): the source has a flap; the flap reads centred within
//!   [`CENTRE_TOLERANCE_RAD`]; the link is up; the loop's timing is healthy (at least
//!   [`TIMING_MIN_STEPS`] steps measured, mean latency at most half the deadline, jitter at
//!   most a quarter of it, no deadline missed in the last [`MISS_WINDOW_S`]).
//! - **Checking**: the flap moves freely: it is commanded to [`PROBE_RAD`] and must read at
//!   least half of it within [`PROBE_TIMEOUT_S`], then back to centre within the tolerance in
//!   the same time. A flap that does not follow refuses the arming (the flap returns to centre).
//! - **Armed**: the law ([`control::Loop`]) drives the flap within its limits. Auto-disarm,
//!   each with its [`DisarmCause`]: the link lost, or stale (no sample for [`STALE_S`]); the
//!   command saturated for longer than [`SATURATION_HOLD_S`]; the plunge or the pitch beyond
//!   the profile's alarm limits (`[limits] plunge_alarm_m`, `pitch_alarm_rad`, the console's
//!   limit alarms); a growing oscillation (each of [`GROWTH_CYCLES`] cycles in a row larger
//!   than the last by [`GROWTH_RATIO`], above [`GROWTH_FLOOR_PLUNGE_M`] or
//!   [`GROWTH_FLOOR_PITCH_RAD`]); [`MISS_LIMIT`] deadline misses within [`MISS_WINDOW_S`]; the
//!   source refusing a command.
//! - **Disarming**: the flap returns to centre at the law's rate limit, then Disarmed.
//!   The operator's disarm works in every state.
//!
//! Every request, refusal, arming, disarm (cause and reason), centring and command is kept as
//! a [`ControlRecord`] for the recording's `/control` topic ([`Arming::take_records`]).

pub mod growth;
pub mod live;
pub mod timing;

pub use growth::{Growth, GrowthDetector};
pub use live::{LiveLoop, SharedLoop};
pub use timing::{LoopTiming, TimingSummary};

use crate::control::{Command, Loop, Measured};
use crate::record::control::{ControlRecord, PreconditionRecord};

/// The flap reads centred within this, rad (0.5 deg).
pub const CENTRE_TOLERANCE_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// The flap check's command, rad (1 deg).
pub const PROBE_RAD: f64 = std::f64::consts::PI / 180.0;
/// Time the flap has to follow the check's command out and back, s.
pub const PROBE_TIMEOUT_S: f64 = 0.25;
/// Saturation held this long disarms, s.
pub const SATURATION_HOLD_S: f64 = 0.5;
/// No sample for this long (console time) while armed: the link is stale, s.
pub const STALE_S: f64 = 0.1;
/// Deadline misses within [`MISS_WINDOW_S`] that disarm.
pub const MISS_LIMIT: usize = 5;
/// The window the deadline misses are counted in, s of sample time.
pub const MISS_WINDOW_S: f64 = 1.0;
/// Steps of timing measured before the timing counts as known.
pub const TIMING_MIN_STEPS: usize = 50;
/// Cycles growing in a row that disarm.
pub const GROWTH_CYCLES: usize = 4;
/// Each of those cycles at least this much larger than the one before.
pub const GROWTH_RATIO: f64 = 1.05;
/// A growing plunge oscillation counts from this amplitude, m.
pub const GROWTH_FLOOR_PLUNGE_M: f64 = 1e-3;
/// A growing pitch oscillation counts from this amplitude, rad (0.5 deg).
pub const GROWTH_FLOOR_PITCH_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// The limits the machine checks against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmingLimits {
    /// The step's deadline: one sample period, s.
    pub deadline_s: f64,
    /// The profile's plunge alarm limit, m.
    pub plunge_alarm_m: f64,
    /// The profile's pitch alarm limit, rad.
    pub pitch_alarm_rad: f64,
    pub centre_tolerance_rad: f64,
    pub saturation_hold_s: f64,
    pub stale_s: f64,
    pub miss_limit: usize,
    pub miss_window_s: f64,
}

impl ArmingLimits {
    /// The stated limits, with a deadline of one sample period and the profile's alarm limits.
    pub fn new(sample_rate_hz: f64, plunge_alarm_m: f64, pitch_alarm_rad: f64) -> ArmingLimits {
        ArmingLimits {
            deadline_s: 1.0 / sample_rate_hz,
            plunge_alarm_m,
            pitch_alarm_rad,
            centre_tolerance_rad: CENTRE_TOLERANCE_RAD,
            saturation_hold_s: SATURATION_HOLD_S,
            stale_s: STALE_S,
            miss_limit: MISS_LIMIT,
            miss_window_s: MISS_WINDOW_S,
        }
    }

    pub fn from_profile(p: &crate::model::Profile) -> ArmingLimits {
        ArmingLimits::new(
            p.rig.sample_rate_hz,
            p.limits.plunge_alarm_m,
            p.limits.pitch_alarm_rad,
        )
    }
}

/// Why arming was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArmError {
    /// The loop is already checking, armed or returning to centre.
    #[error("cannot arm: the loop is {0}")]
    Busy(&'static str),
    /// Preconditions that do not hold, each `name: detail`, joined by `; `.
    #[error("arming refused: {0}")]
    Preconditions(String),
    #[error("no controller loaded (console --controller C.toml)")]
    NoController,
}

/// Why the loop was disarmed.
#[derive(Debug, Clone, PartialEq)]
pub enum DisarmCause {
    Operator,
    LinkLost {
        detail: String,
    },
    LinkStale {
        age_s: f64,
    },
    Saturation {
        held_s: f64,
    },
    Motion {
        detail: String,
    },
    GrowingOscillation {
        axis: &'static str,
        growth: Growth,
    },
    DeadlineMisses {
        misses: usize,
        window_s: f64,
    },
    /// The source refused a flap command.
    SourceRefused {
        detail: String,
    },
    /// The flap check failed while arming.
    CheckFailed {
        detail: String,
    },
}

impl DisarmCause {
    /// A short code (the `/control` record's `cause`).
    pub fn code(&self) -> &'static str {
        match self {
            DisarmCause::Operator => "operator",
            DisarmCause::LinkLost { .. } => "link_lost",
            DisarmCause::LinkStale { .. } => "link_stale",
            DisarmCause::Saturation { .. } => "saturation",
            DisarmCause::Motion { .. } => "motion",
            DisarmCause::GrowingOscillation { .. } => "growing_oscillation",
            DisarmCause::DeadlineMisses { .. } => "deadline_misses",
            DisarmCause::SourceRefused { .. } => "source_refused",
            DisarmCause::CheckFailed { .. } => "check_failed",
        }
    }
}

impl std::fmt::Display for DisarmCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DisarmCause::Operator => write!(f, "disarmed by the operator"),
            DisarmCause::LinkLost { detail } => write!(f, "link lost: {detail}"),
            DisarmCause::LinkStale { age_s } => write!(
                f,
                "link stale: no sample for {:.0} ms (limit {:.0} ms)",
                age_s * 1e3,
                STALE_S * 1e3
            ),
            DisarmCause::Saturation { held_s } => write!(
                f,
                "flap saturated for {held_s:.2} s (limit {SATURATION_HOLD_S:.2} s)"
            ),
            DisarmCause::Motion { detail } => write!(f, "motion beyond the alarm limits: {detail}"),
            DisarmCause::GrowingOscillation { axis, growth } => {
                let (k, unit) = if *axis == "plunge" {
                    (1e3, "mm")
                } else {
                    (180.0 / std::f64::consts::PI, "deg")
                };
                write!(
                    f,
                    "growing {axis} oscillation: {} cycles growing from {:.2} to {:.2} {unit}",
                    growth.cycles,
                    growth.from * k,
                    growth.to * k
                )
            }
            DisarmCause::DeadlineMisses { misses, window_s } => write!(
                f,
                "{misses} missed deadlines within {window_s:.1} s (limit {MISS_LIMIT})"
            ),
            DisarmCause::SourceRefused { detail } => {
                write!(f, "the source refused the flap command: {detail}")
            }
            DisarmCause::CheckFailed { detail } => write!(f, "flap check failed: {detail}"),
        }
    }
}

/// Where the machine is.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    Disarmed,
    /// The flap check: out to the probe (`back` false), then back to centre.
    Checking {
        back: bool,
        since_s: f64,
    },
    Armed {
        since_s: f64,
    },
    /// Returning the flap to centre at the rate limit after a disarm.
    Disarming,
}

impl Phase {
    pub fn label(&self) -> &'static str {
        match self {
            Phase::Disarmed => "DISARMED",
            Phase::Checking { .. } => "CHECKING",
            Phase::Armed { .. } => "ARMED",
            Phase::Disarming => "DISARMING",
        }
    }

    /// The flap is driven (a command goes to the source every sample).
    pub fn active(&self) -> bool {
        !matches!(self, Phase::Disarmed)
    }
}

/// The link as the source reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkHealth {
    pub up: bool,
    /// Why it is down, when it is.
    pub detail: String,
}

impl LinkHealth {
    pub const UP: LinkHealth = LinkHealth {
        up: true,
        detail: String::new(),
    };
}

/// What a step gets: the sample's measured channels and its flap encoder reading (`None` where
/// the source has no flap channel), and the link.
#[derive(Debug, Clone, PartialEq)]
pub struct StepInput {
    pub t_s: f64,
    pub measured: Measured,
    pub flap_rad: Option<f64>,
    pub link: LinkHealth,
}

/// One precondition of arming.
#[derive(Debug, Clone, PartialEq)]
pub struct Precondition {
    pub name: &'static str,
    pub ok: bool,
    pub detail: String,
}

/// What the screen shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmingStatus {
    pub phase: Phase,
    /// The last command sent, rad.
    pub command_rad: f64,
    /// The law's last demand, rad (armed, finite only).
    pub demand_rad: Option<f64>,
    pub saturated: bool,
    /// Saturated since this sample time, s.
    pub saturated_since_s: Option<f64>,
    pub flap_rad: Option<f64>,
    pub timing: TimingSummary,
    pub recent_misses: usize,
    pub last_disarm: Option<(f64, String)>,
    pub arms: u64,
    pub law: &'static str,
}

/// Commands per `/control` block.
pub const COMMAND_BLOCK: usize = 100;

/// The armed controller.
pub struct Arming {
    lp: Loop,
    limits: ArmingLimits,
    dt_s: f64,
    phase: Phase,
    command_rad: f64,
    last: Option<Command>,
    sat_since: Option<f64>,
    growth_h: GrowthDetector,
    growth_a: GrowthDetector,
    timing: LoopTiming,
    flap_rad: Option<f64>,
    t_s: f64,
    last_disarm: Option<(f64, DisarmCause)>,
    arms: u64,
    file: String,
    records: Vec<(f64, ControlRecord)>,
    block_t: Vec<f64>,
    block_flap: Vec<f64>,
    block_demand: Vec<Option<f64>>,
    block_sat: Vec<bool>,
}

impl Arming {
    pub fn new(lp: Loop, limits: ArmingLimits) -> Arming {
        // The centring ramps step at the law's sample period (the deadline may be set apart).
        let dt_s = lp.dt_s();
        Arming {
            lp,
            limits,
            dt_s,
            phase: Phase::Disarmed,
            command_rad: 0.0,
            last: None,
            sat_since: None,
            growth_h: GrowthDetector::new(GROWTH_FLOOR_PLUNGE_M, GROWTH_RATIO, GROWTH_CYCLES),
            growth_a: GrowthDetector::new(GROWTH_FLOOR_PITCH_RAD, GROWTH_RATIO, GROWTH_CYCLES),
            timing: LoopTiming::default(),
            flap_rad: None,
            t_s: 0.0,
            last_disarm: None,
            arms: 0,
            file: String::new(),
            records: Vec::new(),
            block_t: Vec::with_capacity(COMMAND_BLOCK),
            block_flap: Vec::with_capacity(COMMAND_BLOCK),
            block_demand: Vec::with_capacity(COMMAND_BLOCK),
            block_sat: Vec::with_capacity(COMMAND_BLOCK),
        }
    }

    /// Says which file the controller came from (the first `/control` record of every
    /// recording, [`Arming::loaded_record`]).
    pub fn loaded(mut self, file: &str) -> Arming {
        self.file = file.to_string();
        self
    }

    /// The controller as loaded: its law, file and limits.
    pub fn loaded_record(&self) -> ControlRecord {
        let l = self.lp.limits();
        ControlRecord::Loaded {
            law: self.lp.law().kind().to_string(),
            file: self.file.clone(),
            deflection_rad: l.deflection_rad,
            rate_rad_s: l.rate_rad_s,
        }
    }

    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    pub fn limits(&self) -> &ArmingLimits {
        &self.limits
    }

    pub fn control_loop(&self) -> &Loop {
        &self.lp
    }

    pub fn last_disarm(&self) -> Option<&(f64, DisarmCause)> {
        self.last_disarm.as_ref()
    }

    pub fn timing(&self) -> TimingSummary {
        self.timing.summary()
    }

    /// Steps taken since the controller was loaded (armed or not).
    pub fn steps(&self) -> u64 {
        self.timing.steps()
    }

    pub fn status(&self) -> ArmingStatus {
        ArmingStatus {
            phase: self.phase.clone(),
            command_rad: self.command_rad,
            demand_rad: self
                .last
                .map(|c| c.demand_rad)
                .filter(|d| d.is_finite() && matches!(self.phase, Phase::Armed { .. })),
            saturated: self.sat_since.is_some(),
            saturated_since_s: self.sat_since,
            flap_rad: self.flap_rad,
            timing: self.timing.summary(),
            recent_misses: self.timing.recent_misses(),
            last_disarm: self.last_disarm.as_ref().map(|(t, c)| (*t, c.to_string())),
            arms: self.arms,
            law: self.lp.law().kind(),
        }
    }

    /// The preconditions of arming as they are now.
    pub fn preconditions(&self, has_flap: bool, link: &LinkHealth) -> Vec<Precondition> {
        let tol = self.limits.centre_tolerance_rad;
        let deg = |r: f64| r.to_degrees();
        let centred = match (has_flap, self.flap_rad) {
            (false, _) => (false, "no flap to read".to_string()),
            (true, None) => (false, "no flap reading yet".to_string()),
            (true, Some(f)) => (
                f.abs() <= tol,
                format!("reads {:+.2} deg (within {:.2} deg)", deg(f), deg(tol)),
            ),
        };
        let t = self.timing.summary();
        let d = self.limits.deadline_s;
        let timing = if t.steps < TIMING_MIN_STEPS {
            (
                false,
                format!("{} steps measured (at least {TIMING_MIN_STEPS})", t.steps),
            )
        } else {
            let ok =
                t.mean_s <= 0.5 * d && t.jitter_s <= 0.25 * d && self.timing.recent_misses() == 0;
            (
                ok,
                format!(
                    "latency {:.0} us (at most {:.0}), jitter {:.0} us (at most {:.0}), \
                     {} missed in {:.0} s",
                    t.mean_s * 1e6,
                    0.5 * d * 1e6,
                    t.jitter_s * 1e6,
                    0.25 * d * 1e6,
                    self.timing.recent_misses(),
                    self.limits.miss_window_s
                ),
            )
        };
        vec![
            Precondition {
                name: "flap",
                ok: has_flap,
                detail: if has_flap {
                    "the source has a flap".into()
                } else {
                    "the source has no flap".into()
                },
            },
            Precondition {
                name: "centred",
                ok: centred.0,
                detail: centred.1,
            },
            Precondition {
                name: "moving freely",
                ok: has_flap,
                detail: format!(
                    "checked on arming: {:.1} deg out and back within {:.2} s",
                    deg(PROBE_RAD),
                    PROBE_TIMEOUT_S
                ),
            },
            Precondition {
                name: "timing",
                ok: timing.0,
                detail: timing.1,
            },
            Precondition {
                name: "link",
                ok: link.up,
                detail: if link.up {
                    "up".into()
                } else {
                    format!("down: {}", link.detail)
                },
            },
        ]
    }

    /// The operator asks to arm: the flap check starts when every precondition holds; else
    /// the refusal names the ones that do not.
    pub fn request_arm(&mut self, has_flap: bool, link: &LinkHealth) -> Result<(), ArmError> {
        let t = self.t_s;
        if self.phase != Phase::Disarmed {
            return Err(ArmError::Busy(self.phase.label()));
        }
        let pre = self.preconditions(has_flap, link);
        self.flush_commands();
        self.records.push((
            t,
            ControlRecord::ArmRequested {
                preconditions: pre
                    .iter()
                    .map(|p| PreconditionRecord {
                        name: p.name.into(),
                        ok: p.ok,
                        detail: p.detail.clone(),
                    })
                    .collect(),
            },
        ));
        let failed: Vec<String> = pre
            .iter()
            .filter(|p| !p.ok)
            .map(|p| format!("{}: {}", p.name, p.detail))
            .collect();
        if !failed.is_empty() {
            let e = ArmError::Preconditions(failed.join("; "));
            self.records.push((
                t,
                ControlRecord::ArmRefused {
                    reason: e.to_string(),
                },
            ));
            return Err(e);
        }
        self.phase = Phase::Checking {
            back: false,
            since_s: t,
        };
        Ok(())
    }

    /// Disarms (the operator's always works); the flap returns to centre at the rate limit.
    /// False when there was nothing to disarm.
    pub fn disarm(&mut self, cause: DisarmCause) -> bool {
        match self.phase {
            Phase::Disarmed | Phase::Disarming => false,
            Phase::Checking { .. } | Phase::Armed { .. } => {
                let t = self.t_s;
                tracing::warn!(cause = %cause, "controller disarmed");
                self.flush_commands();
                self.records.push((
                    t,
                    ControlRecord::Disarm {
                        cause: cause.code().into(),
                        reason: cause.to_string(),
                    },
                ));
                if let DisarmCause::CheckFailed { detail } = &cause {
                    self.records.push((
                        t,
                        ControlRecord::ArmRefused {
                            reason: format!("flap check failed: {detail}"),
                        },
                    ));
                }
                self.last_disarm = Some((t, cause));
                self.phase = Phase::Disarming;
                self.sat_since = None;
                true
            }
        }
    }

    /// The command moved towards `target` by at most the rate limit over `dt_s`.
    fn ramp(&self, target: f64, dt_s: f64) -> f64 {
        let max = self.lp.limits().rate_rad_s * dt_s;
        let d = self.lp.limits().deflection_rad;
        target
            .clamp(self.command_rad - max, self.command_rad + max)
            .clamp(-d, d)
    }

    /// One sample: the flap command to send, or none (disarmed).
    pub fn step(&mut self, input: &StepInput) -> Option<f64> {
        self.t_s = input.t_s;
        self.flap_rad = input.flap_rad;
        if !input.link.up {
            self.disarm(DisarmCause::LinkLost {
                detail: input.link.detail.clone(),
            });
        }
        let t = input.t_s;
        let mut demand = None;
        let mut saturated = false;
        let cmd = match self.phase.clone() {
            Phase::Disarmed => return None,
            Phase::Checking { back, since_s } => self.check_step(back, since_s, t),
            Phase::Armed { .. } => {
                if let Some(cause) = self.watch(&input.measured) {
                    self.disarm(cause);
                    self.ramp(0.0, self.dt_s)
                } else {
                    let c = self.lp.step(&input.measured);
                    self.last = Some(c);
                    demand = c.demand_rad.is_finite().then_some(c.demand_rad);
                    saturated = c.saturated;
                    if c.saturated {
                        let since = *self.sat_since.get_or_insert(t);
                        // The step that exceeds the hold disarms; its command still goes.
                        if t - since > self.limits.saturation_hold_s {
                            self.disarm(DisarmCause::Saturation { held_s: t - since });
                        }
                    } else {
                        self.sat_since = None;
                    }
                    c.flap_rad
                }
            }
            Phase::Disarming => self.ramp(0.0, self.dt_s),
        };
        self.command_rad = cmd;
        self.push_command(t, cmd, demand, saturated);
        if self.phase == Phase::Disarming && cmd == 0.0 {
            self.centred();
        }
        Some(cmd)
    }

    fn centred(&mut self) {
        self.flush_commands();
        self.records.push((self.t_s, ControlRecord::Centred));
        self.phase = Phase::Disarmed;
    }

    /// The flap check's step: out to the probe, then back.
    fn check_step(&mut self, back: bool, since_s: f64, t: f64) -> f64 {
        let reading = self.flap_rad;
        let Some(f) = reading else {
            self.disarm(DisarmCause::CheckFailed {
                detail: "the source gives no flap reading".into(),
            });
            return self.ramp(0.0, self.dt_s);
        };
        let tol = self.limits.centre_tolerance_rad;
        if !back {
            let cmd = self.ramp(PROBE_RAD, self.dt_s);
            if f >= 0.5 * PROBE_RAD {
                self.phase = Phase::Checking {
                    back: true,
                    since_s: t,
                };
            } else if t - since_s > PROBE_TIMEOUT_S {
                self.disarm(DisarmCause::CheckFailed {
                    detail: format!(
                        "the flap reads {:+.2} deg {:.2} s after a {:.1} deg command \
                         (at least {:.2} deg expected): stuck or not following",
                        f.to_degrees(),
                        t - since_s,
                        PROBE_RAD.to_degrees(),
                        0.5 * PROBE_RAD.to_degrees()
                    ),
                });
            }
            cmd
        } else {
            let cmd = self.ramp(0.0, self.dt_s);
            if cmd == 0.0 && f.abs() <= tol {
                self.arm(t);
            } else if t - since_s > PROBE_TIMEOUT_S {
                self.disarm(DisarmCause::CheckFailed {
                    detail: format!(
                        "the flap reads {:+.2} deg {:.2} s after the command back to centre \
                         (within {:.2} deg expected)",
                        f.to_degrees(),
                        t - since_s,
                        tol.to_degrees()
                    ),
                });
            }
            cmd
        }
    }

    fn arm(&mut self, t: f64) {
        self.lp.reset();
        self.growth_h.reset();
        self.growth_a.reset();
        self.sat_since = None;
        self.arms += 1;
        self.flush_commands();
        self.records.push((t, ControlRecord::Armed));
        tracing::info!(law = self.lp.law().kind(), "controller armed");
        self.phase = Phase::Armed { since_s: t };
    }

    /// The armed loop's safety checks on this sample (motion, growth, deadline misses).
    fn watch(&mut self, m: &Measured) -> Option<DisarmCause> {
        let l = &self.limits;
        if m.h_m.abs() > l.plunge_alarm_m {
            return Some(DisarmCause::Motion {
                detail: format!(
                    "plunge {:.1} mm beyond the {:.1} mm limit",
                    m.h_m * 1e3,
                    l.plunge_alarm_m * 1e3
                ),
            });
        }
        if m.alpha_rad.abs() > l.pitch_alarm_rad {
            return Some(DisarmCause::Motion {
                detail: format!(
                    "pitch {:.1} deg beyond the {:.1} deg limit",
                    m.alpha_rad.to_degrees(),
                    l.pitch_alarm_rad.to_degrees()
                ),
            });
        }
        let gh = self.growth_h.push(m.h_m);
        let ga = self.growth_a.push(m.alpha_rad);
        if let Some(growth) = gh {
            return Some(DisarmCause::GrowingOscillation {
                axis: "plunge",
                growth,
            });
        }
        if let Some(growth) = ga {
            return Some(DisarmCause::GrowingOscillation {
                axis: "pitch",
                growth,
            });
        }
        let misses = self.timing.recent_misses();
        if misses >= l.miss_limit {
            return Some(DisarmCause::DeadlineMisses {
                misses,
                window_s: l.miss_window_s,
            });
        }
        None
    }

    /// The step's latency (the sample's arrival to its command's departure, s): counted, and
    /// a miss past the deadline. Measured whether armed or not (the arming precondition).
    pub fn record_timing(&mut self, latency_s: f64) {
        let missed = latency_s > self.limits.deadline_s;
        self.timing
            .push(self.t_s, latency_s, missed, self.limits.miss_window_s);
    }

    /// No sample came for `age_s` of console time: a stale link disarms. While disarming
    /// without samples the flap is ramped to centre over `dt_s` (console time since the last
    /// call); returns the command to send, if any.
    pub fn idle(&mut self, age_s: f64, dt_s: f64) -> Option<f64> {
        if !self.phase.active() {
            return None;
        }
        if age_s > self.limits.stale_s {
            self.disarm(DisarmCause::LinkStale { age_s });
        }
        if self.phase != Phase::Disarming || age_s <= self.limits.stale_s {
            return None;
        }
        let cmd = self.ramp(0.0, dt_s.max(0.0));
        self.command_rad = cmd;
        let t = self.t_s;
        self.push_command(t, cmd, None, false);
        if cmd == 0.0 {
            self.centred();
        }
        Some(cmd)
    }

    /// The source refused the command just sent.
    pub fn refused(&mut self, detail: String) {
        self.disarm(DisarmCause::SourceRefused { detail });
    }

    fn push_command(&mut self, t: f64, cmd: f64, demand: Option<f64>, saturated: bool) {
        self.block_t.push(t);
        self.block_flap.push(cmd);
        self.block_demand.push(demand);
        self.block_sat.push(saturated);
        if self.block_t.len() >= COMMAND_BLOCK {
            self.flush_commands();
        }
    }

    fn flush_commands(&mut self) {
        if self.block_t.is_empty() {
            return;
        }
        let t0 = self.block_t[0];
        self.records.push((
            t0,
            ControlRecord::Commands {
                sample_t_s: std::mem::take(&mut self.block_t),
                flap_rad: std::mem::take(&mut self.block_flap),
                demand_rad: std::mem::take(&mut self.block_demand),
                saturated: std::mem::take(&mut self.block_sat),
            },
        ));
        self.block_t.reserve(COMMAND_BLOCK);
        self.block_flap.reserve(COMMAND_BLOCK);
        self.block_demand.reserve(COMMAND_BLOCK);
        self.block_sat.reserve(COMMAND_BLOCK);
    }

    /// The `/control` records since the last call, with the sample time each belongs to;
    /// `flush` also closes the open block of commands (at the end of a run).
    pub fn take_records(&mut self, flush: bool) -> Vec<(f64, ControlRecord)> {
        if flush {
            self.flush_commands();
        }
        std::mem::take(&mut self.records)
    }
}

#[cfg(test)]
mod tests;
