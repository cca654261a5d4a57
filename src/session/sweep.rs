//! The bifurcation sweep: point by point, one tunnel speed and one kick each, the outcome
//! (decayed, LCO, diverged, undecided) and its figures, the unstable boundary by bisection, the
//! semi-stable LCOs that jump (Figs 58-59), and the flutter speed predicted from the decays below
//! onset.
//!
//! [`Sweep`] is a state machine like `session::identify`: fed with samples
//! ([`Sweep::push`]), the live analysis and the source's status after each poll
//! ([`Sweep::observe`], done by [`service`]), and the operator's inputs ([`Sweep::input`]). A
//! point goes through [`Phase`]s:
//!
//! 1. [`Phase::Flow`]: the speed is set (automatic) or asked for (guided), and the pitot must
//!    read steady at it (mean within `flow.tolerance_m_s` of the set point over
//!    `flow.steady_s`, no trend);
//! 2. [`Phase::Rest`]: the wing at rest (the live analysis says so for `decision.rest_s`);
//! 3. [`Phase::Kick`]: the kick is applied (automatic) or waited for (guided: the wing leaves
//!    rest; held still away from rest is a hold, not a release);
//! 4. [`Phase::Response`]: until the outcome is decided, never before: an LCO when the envelope
//!    of the leading axis has been steady within `decision.steady_tolerance` for
//!    `decision.steady_cycles` cycles; decayed when the wing is back at rest; diverged on a trip
//!    (the simulated rig's interlock) or the operator's stop; undecided after
//!    `decision.time_limit_s`. [`Sweep::waiting_for`] says what it waits for;
//! 5. [`Phase::Watch`]: a steady LCO is watched `decision.watch_s` more: one whose envelope
//!    leaves its level and settles at another (more than `decision.jump_tolerance` away) is
//!    semi-stable, logged at the level it jumped to with the time of the jump;
//! 6. [`Phase::Stopping`]: the point is logged and the wing brought to rest (automatic: released
//!    at rest; guided: the operator is told to stop the LCO by holding the wing, and the step
//!    waits for rest).
//!
//! The points of a speed are the plan's kicks in order, then (where one kick decayed and a
//! larger one reached an LCO) bisection kicks between the largest that decayed and the smallest
//! that reached an LCO until the bracket is below the plan's tolerance, taken (automatic) or
//! suggested (guided, where the kick actually measured counts). Each logged point updates the
//! flutter prediction (`analysis::margin`) from the decays at speeds below the lowest with an
//! LCO.
//!
//! Everything goes out as JSON messages for the recording's `/sweep` topic
//! ([`Sweep::take_messages`]), kinds: `plan`, `point_started`, `kicked`, `point`, `skipped`,
//! `abandoned`, `redo`, `paused`, `resumed`, `boundary`, `flutter_prediction`,
//! `model_prediction`, `finished`. [`rebuild`] turns them back into the table.

use crate::analysis::envelope::{AfterSteady, Envelope, Jump};
use crate::analysis::margin::{self, FlutterPrediction, Subcritical};
use crate::analysis::modal::{self, ModeEstimate};
use crate::analysis::predict::{self, Prediction};
use crate::analysis::{LcoReport, Outcome, ResponseState};
use crate::model::profile::{ProfileError, from_toml_located, key_error};
use crate::model::{Axis, Profile};
use crate::session::{Control, Remote, SourceKind, SourceStatus};
use crate::sim::channels::speed_from_pitot;
use crate::sim::{Channel, Sample};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::collections::VecDeque;
use std::fmt::Write as _;

pub use crate::record::SWEEP_TOPIC;

/// Bisection tolerance of the unstable boundary in plunge without a plan's own, m (0.2 mm).
pub const DEFAULT_BISECT_TOL_M: f64 = 0.2e-3;
/// The same in pitch, rad (about 0.3 deg).
pub const DEFAULT_BISECT_TOL_RAD: f64 = 0.005;
/// Most speeds and most kicks a plan may hold.
pub const MAX_PLAN_POINTS: usize = 200;
/// Encoder counts of the envelope's spread at least (the resolution of a half peak-to-peak).
const SPREAD_FLOOR_COUNTS: f64 = 0.5;
/// Encoder counts a decay must stay above to be fitted for its modes.
const MODAL_FLOOR_COUNTS: f64 = 20.0;

// ---------------------------------------------------------------------------------------------
// Plan

/// A kick: an axis displaced by `size` (m for plunge, rad for pitch) and released at rest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Kick {
    pub axis: Axis,
    pub size: f64,
}

impl Kick {
    pub fn plunge(size_m: f64) -> Kick {
        Kick {
            axis: Axis::Plunge,
            size: size_m,
        }
    }

    pub fn pitch(size_rad: f64) -> Kick {
        Kick {
            axis: Axis::Pitch,
            size: size_rad,
        }
    }

    /// A kick as written: a plunge size in m (`0.003`, or with a unit `3mm`, `0.003m`) or a
    /// pitch size with its unit (`2deg`, `0.035rad`).
    pub fn parse(text: &str) -> Result<Kick, String> {
        let t = text.trim();
        let split = t
            .find(|c: char| c.is_ascii_alphabetic())
            .filter(|&i| {
                !matches!(t[i..].chars().next(), Some('e' | 'E'))
                    || t[i..].len() > 1
                        && !t[i + 1..]
                            .starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '+')
            })
            .unwrap_or(t.len());
        let (num, unit) = t.split_at(split);
        let v: f64 = num
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| {
                format!("`{text}` is not a kick: expected a plunge size in m (0.003, 3mm) or a pitch size with its unit (2deg, 0.035rad)")
            })?;
        let k = match unit.trim() {
            "" | "m" => Kick::plunge(v),
            "mm" => Kick::plunge(v * 1e-3),
            "deg" => Kick::pitch(v.to_radians()),
            "rad" => Kick::pitch(v),
            u => {
                return Err(format!(
                    "`{text}`: unknown unit `{u}` (m or mm for plunge, deg or rad for pitch)"
                ));
            }
        };
        if k.size == 0.0 {
            return Err(format!("`{text}`: a kick of zero does nothing"));
        }
        Ok(k)
    }

    /// `6.00 mm` or `2.00 deg`.
    pub fn label(&self) -> String {
        match self.axis {
            Axis::Plunge => format!("{:.2} mm", self.size * 1e3),
            Axis::Pitch => format!("{:.2} deg", self.size.to_degrees()),
        }
    }
}

/// Kicks separated by commas (`0.003,0.006,2deg`).
pub fn parse_kicks(text: &str) -> Result<Vec<Kick>, String> {
    if text.trim().is_empty() {
        return Err("no kicks given".into());
    }
    list_items(text, "kick")?
        .into_iter()
        .map(Kick::parse)
        .collect()
}

/// The items of a list separated by commas; an empty one (`10,,11`, a trailing comma) is
/// refused, naming its position.
fn list_items<'a>(text: &'a str, what: &str) -> Result<Vec<&'a str>, String> {
    let items: Vec<&str> = text.split(',').collect();
    match items.iter().position(|s| s.trim().is_empty()) {
        Some(i) => Err(format!(
            "{what} {} of {} in `{}` is empty: separate the {what}s by single commas",
            i + 1,
            items.len(),
            text.trim()
        )),
        None => Ok(items),
    }
}

/// Speeds, m/s: a list (`10,11,12.5`) or `FROM:TO:STEP`, up (`9:15:1`) or down (`15:9:1`;
/// the step's sign may be given or not), TO included. Values are rounded to 1e-9 m/s.
pub fn parse_speeds(text: &str) -> Result<Vec<f64>, String> {
    let t = text.trim();
    let num = |s: &str, what: &str| -> Result<f64, String> {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| {
                format!(
                    "{what} `{}` in `{t}` is not a finite number of m/s",
                    s.trim()
                )
            })
    };
    if t.contains(':') {
        let parts: Vec<&str> = t.split(':').collect();
        if parts.len() != 3 {
            return Err(format!(
                "expected FROM:TO:STEP (m/s) or a list of speeds, got `{t}`"
            ));
        }
        let (from, to, step) = (
            num(parts[0], "FROM")?,
            num(parts[1], "TO")?,
            num(parts[2], "STEP")?,
        );
        if step == 0.0 {
            return Err(format!("STEP must not be zero in `{t}`"));
        }
        let down = to < from;
        if (down && step > 0.0 && parts[2].trim().starts_with('+'))
            || (!down && step < 0.0 && to != from)
        {
            return Err(format!(
                "STEP {step} goes the wrong way from {from} to {to} in `{t}`"
            ));
        }
        let step = step.abs();
        let n = ((to - from).abs() / step + 1e-9).floor();
        if n + 1.0 > MAX_PLAN_POINTS as f64 {
            return Err(format!(
                "`{t}` holds about {:.0} speeds; at most {MAX_PLAN_POINTS}",
                n + 1.0
            ));
        }
        let sign = if down { -1.0 } else { 1.0 };
        let round = |x: f64| (x * 1e9).round() / 1e9;
        let mut out: Vec<f64> = (0..=n as usize)
            .map(|i| round(from + sign * i as f64 * step))
            .collect();
        // 0..=n holds FROM at least; TO is added when the step does not land on it.
        if out.last().is_none_or(|last| (to - last).abs() > 1e-9) {
            out.push(round(to));
        }
        Ok(out)
    } else {
        if t.is_empty() {
            return Err("no speeds given".into());
        }
        list_items(t, "speed")?
            .into_iter()
            .map(|s| num(s, "speed"))
            .collect()
    }
}

/// When a point's outcome is decided.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Decision {
    /// The envelope counts as steady when its range over the last `steady_cycles` cycles is
    /// within this fraction of its mean (an LCO).
    pub steady_tolerance: f64,
    /// Cycles the envelope must have been steady (N).
    pub steady_cycles: usize,
    /// A point not decided after this long from its kick is undecided, s.
    pub time_limit_s: f64,
    /// A steady LCO is watched this long more for a jump, s (0: logged when steady).
    pub watch_s: f64,
    /// A jump is a change of the steady level by more than this fraction.
    pub jump_tolerance: f64,
    /// The wing counts as at rest once the live analysis said so for this long, s.
    pub rest_s: f64,
}

impl Default for Decision {
    fn default() -> Self {
        Decision {
            steady_tolerance: crate::analysis::lco::STEADY_TOLERANCE,
            steady_cycles: 10,
            time_limit_s: 120.0,
            watch_s: 30.0,
            jump_tolerance: 0.1,
            rest_s: 1.0,
        }
    }
}

/// When the flow counts as steady.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Flow {
    /// The pitot's mean speed within this of the set point, m/s.
    pub tolerance_m_s: f64,
    /// Over this long, s, with no trend (its halves within half the tolerance).
    pub steady_s: f64,
}

impl Default for Flow {
    fn default() -> Self {
        Flow {
            tolerance_m_s: 0.2,
            steady_s: 1.0,
        }
    }
}

/// The bisection of the unstable boundary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Bisection {
    pub enabled: bool,
    /// Bracket width it stops at in plunge, m.
    pub tolerance_m: f64,
    /// And in pitch, rad.
    pub tolerance_rad: f64,
    /// Most bisection points per speed and axis.
    pub max_points: usize,
}

impl Default for Bisection {
    fn default() -> Self {
        Bisection {
            enabled: true,
            tolerance_m: DEFAULT_BISECT_TOL_M,
            tolerance_rad: DEFAULT_BISECT_TOL_RAD,
            max_points: 12,
        }
    }
}

/// A sweep's plan: speeds in order, the kicks at each, the decision rules, the bisection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    pub speeds_m_s: Vec<f64>,
    pub kicks: Vec<Kick>,
    pub decision: Decision,
    pub flow: Flow,
    pub bisection: Bisection,
}

/// A plan that could not be read or is not valid: file, line and column, key, message.
pub type PlanError = ProfileError;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    #[serde(deserialize_with = "de_speeds")]
    speeds: Vec<f64>,
    #[serde(deserialize_with = "de_kicks")]
    kicks: Vec<Kick>,
    #[serde(default)]
    decision: Decision,
    #[serde(default)]
    flow: Flow,
    #[serde(default)]
    bisection: Bisection,
}

fn de_speeds<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    use serde::de::Error;
    match toml::Value::deserialize(d)? {
        toml::Value::String(s) => parse_speeds(&s).map_err(D::Error::custom),
        toml::Value::Array(a) => a
            .iter()
            .map(|v| match v {
                toml::Value::Float(f) => Ok(*f),
                toml::Value::Integer(i) => Ok(*i as f64),
                other => Err(D::Error::custom(format!(
                    "a speed must be a number of m/s, got {other}"
                ))),
            })
            .collect(),
        other => Err(D::Error::custom(format!(
            "expected \"FROM:TO:STEP\" or a list of speeds in m/s, got {other}"
        ))),
    }
}

fn de_kicks<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<Kick>, D::Error> {
    use serde::de::Error;
    match toml::Value::deserialize(d)? {
        toml::Value::String(s) => parse_kicks(&s).map_err(D::Error::custom),
        toml::Value::Array(a) => a
            .iter()
            .map(|v| match v {
                toml::Value::Float(f) => Kick::parse(&f.to_string()).map_err(D::Error::custom),
                toml::Value::Integer(i) => Kick::parse(&i.to_string()).map_err(D::Error::custom),
                toml::Value::String(s) => Kick::parse(s).map_err(D::Error::custom),
                other => Err(D::Error::custom(format!(
                    "a kick is a plunge size in m or a string with its unit (\"2deg\"), got {other}"
                ))),
            })
            .collect(),
        other => Err(D::Error::custom(format!(
            "expected a list of kicks (0.003, \"2deg\"), got {other}"
        ))),
    }
}

impl SweepPlan {
    /// A plan with the default decision rules and bisection.
    pub fn new(speeds_m_s: Vec<f64>, kicks: Vec<Kick>) -> SweepPlan {
        SweepPlan {
            speeds_m_s,
            kicks,
            decision: Decision::default(),
            flow: Flow::default(),
            bisection: Bisection::default(),
        }
    }

    /// Reads a plan file (TOML: `speeds`, `kicks`, and the tables `[decision]`, `[flow]`,
    /// `[bisection]`); errors name the file, the line and the key.
    pub fn from_toml_str(text: &str, file: &str) -> Result<SweepPlan, PlanError> {
        let f: PlanFile = from_toml_located(text, file)?;
        let plan = SweepPlan {
            speeds_m_s: f.speeds,
            kicks: f.kicks,
            decision: f.decision,
            flow: f.flow,
            bisection: f.bisection,
        };
        plan.validate()
            .map_err(|(key, msg)| key_error(text, file, key, msg))?;
        Ok(plan)
    }

    /// The plan as a TOML file.
    pub fn to_toml_string(&self) -> String {
        let speeds: Vec<String> = self.speeds_m_s.iter().map(|u| format!("{u}")).collect();
        let kicks: Vec<String> = self
            .kicks
            .iter()
            .map(|k| match k.axis {
                Axis::Plunge => format!("{}", k.size),
                Axis::Pitch => format!("\"{}rad\"", k.size),
            })
            .collect();
        let tables = toml::to_string(&json!({
            "decision": self.decision, "flow": self.flow, "bisection": self.bisection,
        }))
        // A table TOML cannot hold (none today) is said in the file rather than panicking.
        .unwrap_or_else(|e| format!("# the plan's tables could not be written: {e}\n"));
        format!(
            "speeds = [{}]\nkicks = [{}]\n\n{tables}",
            speeds.join(", "),
            kicks.join(", ")
        )
    }

    /// Checks that do not depend on the rig; the error names the plan's key.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let err = |k: &str, m: String| Err((k.to_string(), m));
        if self.speeds_m_s.is_empty() {
            return err("speeds", "no speeds".into());
        }
        if self.speeds_m_s.len() > MAX_PLAN_POINTS {
            return err(
                "speeds",
                format!(
                    "{} speeds; at most {MAX_PLAN_POINTS}",
                    self.speeds_m_s.len()
                ),
            );
        }
        if let Some(u) = self
            .speeds_m_s
            .iter()
            .find(|u| !(u.is_finite() && **u > 0.0))
        {
            return err(
                "speeds",
                format!("a sweep speed must be a positive number of m/s, got {u}"),
            );
        }
        if self.kicks.is_empty() {
            return err("kicks", "no kicks".into());
        }
        if self.kicks.len() > MAX_PLAN_POINTS {
            return err(
                "kicks",
                format!("{} kicks; at most {MAX_PLAN_POINTS}", self.kicks.len()),
            );
        }
        if let Some(k) = self
            .kicks
            .iter()
            .find(|k| !(k.size.is_finite() && k.size > 0.0))
        {
            return err(
                "kicks",
                format!(
                    "a kick must be a positive displacement (plunge down, pitch nose up), got {} {}",
                    k.size,
                    crate::sim::rig::axis_unit(k.axis)
                ),
            );
        }
        let d = &self.decision;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(d.steady_tolerance) && d.steady_tolerance < 1.0) {
            return err(
                "decision.steady_tolerance",
                format!(
                    "must be a fraction between 0 and 1, got {}",
                    d.steady_tolerance
                ),
            );
        }
        if !(2..=200).contains(&d.steady_cycles) {
            return err(
                "decision.steady_cycles",
                format!("must be 2 to 200 cycles, got {}", d.steady_cycles),
            );
        }
        if !(positive(d.time_limit_s) && d.time_limit_s <= 3600.0) {
            return err(
                "decision.time_limit_s",
                format!(
                    "must be positive and at most 3600 s, got {}",
                    d.time_limit_s
                ),
            );
        }
        if !(d.watch_s.is_finite() && d.watch_s >= 0.0 && d.watch_s < d.time_limit_s) {
            return err(
                "decision.watch_s",
                format!(
                    "must be at least 0 and below the time limit ({} s), got {}",
                    d.time_limit_s, d.watch_s
                ),
            );
        }
        if !(positive(d.jump_tolerance) && d.jump_tolerance > d.steady_tolerance) {
            return err(
                "decision.jump_tolerance",
                format!(
                    "must be a fraction above the steady tolerance ({}), got {}",
                    d.steady_tolerance, d.jump_tolerance
                ),
            );
        }
        if !(positive(d.rest_s) && d.rest_s <= 60.0) {
            return err(
                "decision.rest_s",
                format!("must be positive and at most 60 s, got {}", d.rest_s),
            );
        }
        if !positive(self.flow.tolerance_m_s) {
            return err(
                "flow.tolerance_m_s",
                format!("must be a positive speed, got {}", self.flow.tolerance_m_s),
            );
        }
        if !(positive(self.flow.steady_s) && self.flow.steady_s <= 600.0) {
            return err(
                "flow.steady_s",
                format!(
                    "must be positive and at most 600 s, got {}",
                    self.flow.steady_s
                ),
            );
        }
        let b = &self.bisection;
        if !positive(b.tolerance_m) {
            return err(
                "bisection.tolerance_m",
                format!("must be a positive length, got {}", b.tolerance_m),
            );
        }
        if !positive(b.tolerance_rad) {
            return err(
                "bisection.tolerance_rad",
                format!("must be a positive angle, got {}", b.tolerance_rad),
            );
        }
        if b.max_points > 100 {
            return err(
                "bisection.max_points",
                format!("at most 100, got {}", b.max_points),
            );
        }
        Ok(())
    }

    /// Checks against the rig: speeds within the profile's tunnel range, kicks within the
    /// simulated rig's stops (the error names the plan's key).
    pub fn validate_for(
        &self,
        profile: &Profile,
        stops: &crate::sim::Stops,
    ) -> Result<(), (String, String)> {
        self.validate()?;
        for &u in &self.speeds_m_s {
            profile
                .limits
                .check_speed("a sweep speed", u)
                .map_err(|m| ("speeds".to_string(), m))?;
        }
        for k in &self.kicks {
            stops
                .check(k.axis, k.size)
                .map_err(|e| ("kicks".to_string(), e.to_string()))?;
        }
        Ok(())
    }

    fn bisect_tol(&self, axis: Axis) -> f64 {
        match axis {
            Axis::Plunge => self.bisection.tolerance_m,
            Axis::Pitch => self.bisection.tolerance_rad,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Points and the table

/// The damping ratio of a decay from its samples `x` (the leading axis, from the release to
/// rest): the logarithmic decrement of its half-cycle peaks (the largest excursion from the
/// final value between crossings of the band `+-floor` around it; the quantisation would bias
/// smaller ones) from the largest on, fitted to `ln(peak)` against half cycles (`delta` twice
/// the slope), `zeta = delta / sqrt(4 pi^2 + delta^2)`. Under
/// Coulomb friction the peaks fall linearly and this is the equivalent viscous damping over
/// the whole decay. None with fewer than three peaks from the largest
/// above the floor.
pub fn decay_damping(x: &[f64], floor: f64) -> Option<f64> {
    let n = x.len();
    if n < 8 {
        return None;
    }
    let tail = (n / 10).max(1);
    let end = x[n - tail..].iter().sum::<f64>() / tail as f64;
    let mut peaks = Vec::new();
    let (mut sign, mut peak) = (0, 0.0f64);
    for &v in x {
        let d = v - end;
        let s = if d > floor {
            1
        } else if d < -floor {
            -1
        } else {
            0
        };
        if s != 0 && s != sign {
            if sign != 0 {
                peaks.push(peak);
            }
            sign = s;
            peak = 0.0;
        }
        if s != 0 {
            peak = peak.max(d.abs());
        }
    }
    if sign != 0 {
        peaks.push(peak);
    }
    // From the largest peak on (a coupled axis grows before it decays): the slope of the
    // logarithm of the peaks against half cycles, by least squares.
    let top = (0..peaks.len()).max_by(|&a, &b| peaks[a].total_cmp(&peaks[b]))?;
    let w: Vec<(f64, f64)> = peaks[top..]
        .iter()
        .enumerate()
        .map(|(i, a)| (i as f64, a.ln()))
        .collect();
    if w.len() < 3 {
        return None;
    }
    let m = w.len() as f64;
    let (mx, my) = (
        w.iter().map(|p| p.0).sum::<f64>() / m,
        w.iter().map(|p| p.1).sum::<f64>() / m,
    );
    let sxy: f64 = w.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = w.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let delta = -2.0 * sxy / sxx;
    (delta.is_finite() && delta > 0.0)
        .then(|| delta / (std::f64::consts::TAU.powi(2) + delta * delta).sqrt())
}

/// One logged point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Position in the table, from 0.
    pub index: usize,
    /// Position of its speed in the plan.
    pub speed_index: usize,
    /// The speed set (or asked for), m/s.
    pub set_speed_m_s: f64,
    /// Mean and standard deviation of the pitot's speed from the kick to the decision, m/s.
    pub speed_m_s: f64,
    pub speed_spread_m_s: f64,
    pub kick_axis: Axis,
    /// The kick planned (m or rad).
    pub kick_size: f64,
    /// The kick as measured (the largest displacement before the first swing back); the
    /// planned size when the kick was applied by the source.
    pub kick_measured: f64,
    /// A kick of the bisection (not of the plan).
    pub bisection: bool,
    pub outcome: Outcome,
    /// LCO: plunge and pitch amplitude (half peak-to-peak, the mean over the last N cycles).
    pub plunge_amplitude_m: Option<f64>,
    pub pitch_amplitude_rad: Option<f64>,
    /// Their cycle-to-cycle spread over those cycles (half the range, at least half an
    /// encoder count).
    pub amplitude_spread_m: Option<f64>,
    pub pitch_amplitude_spread_rad: Option<f64>,
    /// Frequency of the leading axis, Hz (of the LCO, or of the decaying response).
    pub frequency_hz: Option<f64>,
    /// From the kick to the start of the steady stretch (LCO) or to rest (decay), s.
    pub settle_time_s: Option<f64>,
    /// Decay: damping ratio of the leading axis (logarithmic decrement).
    pub damping_ratio: Option<f64>,
    /// Decay: the modes fitted to both axes (matrix pencil), by frequency.
    pub modes: Vec<ModeEstimate>,
    /// A semi-stable LCO: when it jumped, from which level to which (plunge, m).
    pub semi_stable: Option<Jump>,
    /// Logged by the operator's input rather than decided.
    pub by_hand: bool,
    /// What else there is to say (why undecided, ...).
    pub note: Option<String>,
    /// When the point began (waiting for the flow), was kicked and was decided, s.
    pub t_start_s: f64,
    pub t_kick_s: f64,
    pub t_end_s: f64,
}

/// What the points at one speed say.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedRow {
    /// The plan's speed, m/s.
    pub speed_m_s: f64,
    /// Mean measured speed over its points, m/s.
    pub measured_speed_m_s: Option<f64>,
    pub points: usize,
    /// Plunge and pitch amplitude of the largest plunge kick that reached an LCO.
    pub stable_amplitude_m: Option<f64>,
    pub stable_pitch_amplitude_rad: Option<f64>,
    pub stable_spread_m: Option<f64>,
    /// The largest plunge kick that decayed below the smallest that reached an LCO, m.
    pub unstable_boundary_m: Option<f64>,
    pub unstable_bracket_m: Option<(f64, f64)>,
    /// The same for pitch kicks, rad.
    pub unstable_boundary_rad: Option<f64>,
    pub unstable_bracket_rad: Option<(f64, f64)>,
    /// Semi-stable LCOs among the points.
    pub semi_stable: usize,
}

fn is_lco(o: Outcome) -> bool {
    o == Outcome::Lco
}

/// The bracket of the unstable boundary at a speed for an axis: the largest kick that decayed
/// and the smallest larger one that reached an LCO.
fn bracket(points: &[Point], speed_index: usize, axis: Axis) -> Option<(f64, f64)> {
    let at = || {
        points
            .iter()
            .filter(move |p| p.speed_index == speed_index && p.kick_axis == axis)
    };
    let d = at()
        .filter(|p| p.outcome == Outcome::Decayed)
        .map(|p| p.kick_measured)
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))?;
    let l = at()
        .filter(|p| is_lco(p.outcome) && p.kick_measured > d)
        .map(|p| p.kick_measured)
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))))?;
    Some((d, l))
}

/// The table's rows, one per speed of the plan.
pub fn speed_rows(plan: &SweepPlan, points: &[Point]) -> Vec<SpeedRow> {
    plan.speeds_m_s
        .iter()
        .enumerate()
        .map(|(i, &u)| {
            let here: Vec<&Point> = points.iter().filter(|p| p.speed_index == i).collect();
            let measured = (!here.is_empty())
                .then(|| here.iter().map(|p| p.speed_m_s).sum::<f64>() / here.len() as f64);
            let largest_lco = here
                .iter()
                .filter(|p| is_lco(p.outcome) && p.kick_axis == Axis::Plunge)
                .max_by(|a, b| a.kick_measured.total_cmp(&b.kick_measured))
                .or_else(|| {
                    here.iter()
                        .filter(|p| is_lco(p.outcome))
                        .max_by(|a, b| a.kick_measured.total_cmp(&b.kick_measured))
                });
            let bp = bracket(points, i, Axis::Plunge);
            let ba = bracket(points, i, Axis::Pitch);
            SpeedRow {
                speed_m_s: u,
                measured_speed_m_s: measured,
                points: here.len(),
                stable_amplitude_m: largest_lco.and_then(|p| p.plunge_amplitude_m),
                stable_pitch_amplitude_rad: largest_lco.and_then(|p| p.pitch_amplitude_rad),
                stable_spread_m: largest_lco.and_then(|p| p.amplitude_spread_m),
                unstable_boundary_m: bp.map(|b| b.0),
                unstable_bracket_m: bp,
                unstable_boundary_rad: ba.map(|b| b.0),
                unstable_bracket_rad: ba,
                semi_stable: here.iter().filter(|p| p.semi_stable.is_some()).count(),
            }
        })
        .collect()
}

/// The lowest set speed at which a point reached an LCO or diverged: the onset among the
/// points.
pub fn onset_among(points: &[Point]) -> Option<f64> {
    points
        .iter()
        .filter(|p| matches!(p.outcome, Outcome::Lco | Outcome::Diverged))
        .map(|p| p.set_speed_m_s)
        .min_by(f64::total_cmp)
}

/// The decays at speeds below the lowest speed at which a point reached an LCO or diverged,
/// with both modes fitted, of one kick (the plan's, axis and size): the data of the flutter
/// prediction for that kick.
pub fn subcritical(points: &[Point], kick: Kick) -> Vec<Subcritical> {
    let onset = onset_among(points).unwrap_or(f64::INFINITY);
    points
        .iter()
        .filter(|p| {
            p.outcome == Outcome::Decayed
                && p.set_speed_m_s < onset
                && p.modes.len() == 2
                && p.kick_axis == kick.axis
                && p.kick_size == kick.size
        })
        .map(|p| Subcritical {
            speed_m_s: p.speed_m_s,
            set_speed_m_s: p.set_speed_m_s,
            modes: [p.modes[0], p.modes[1]],
        })
        .collect()
}

/// The kicks (planned axis and size) of the decays below onset with their modes, by axis
/// then size: the rig's damping depends on the amplitude (Coulomb friction, the cam), so each
/// kick gets its own prediction and decays of different kicks are never fitted together.
pub fn subcritical_kicks(points: &[Point]) -> Vec<Kick> {
    let onset = onset_among(points).unwrap_or(f64::INFINITY);
    let mut kicks: Vec<Kick> = points
        .iter()
        .filter(|p| p.outcome == Outcome::Decayed && p.set_speed_m_s < onset && p.modes.len() == 2)
        .map(|p| Kick {
            axis: p.kick_axis,
            size: p.kick_size,
        })
        .collect();
    kicks.sort_by(|a, b| {
        (a.axis as u8)
            .cmp(&(b.axis as u8))
            .then(a.size.total_cmp(&b.size))
    });
    kicks.dedup();
    kicks
}

/// The flutter prediction of the decays of one kick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KickPrediction {
    /// The kick (planned), the amplitude the prediction holds for.
    pub kick: Kick,
    pub prediction: FlutterPrediction,
}

impl KickPrediction {
    /// The preferred extrapolation: the flutter margin when it gives a speed, else the damping
    /// extrapolation.
    pub fn primary(&self) -> &margin::Extrapolation {
        let p = &self.prediction;
        if p.margin.flutter_speed_m_s.is_some() || p.damping.flutter_speed_m_s.is_none() {
            &p.margin
        } else {
            &p.damping
        }
    }
}

/// The flutter prediction from the points, per kick, compared with the p-method's speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlutterEstimate {
    /// The prediction shown first (see [`FlutterEstimate::primary`]): of the kick in `kick`.
    pub prediction: FlutterPrediction,
    /// Its kick; none without decays below onset.
    pub kick: Option<Kick>,
    /// Every kick's prediction, by axis and size.
    pub by_kick: Vec<KickPrediction>,
    /// The p-method's flutter speed of the profile's linearised model, m/s.
    pub p_method_m_s: Option<f64>,
}

impl FlutterEstimate {
    /// The preferred extrapolation of the kick shown first: the flutter margin when it gives a
    /// speed, else the damping extrapolation.
    pub fn primary(&self) -> &margin::Extrapolation {
        let p = &self.prediction;
        if p.margin.flutter_speed_m_s.is_some() || p.damping.flutter_speed_m_s.is_none() {
            &p.margin
        } else {
            &p.damping
        }
    }

    /// What the primary extrapolation says, for a screen: `margin 10.84 m/s [10.70, 10.98]
    /// from 4 speeds, 12.00 mm kicks`, or its refusal.
    pub fn summary(&self) -> String {
        let p = self.primary();
        let method = match p.method {
            margin::Method::FlutterMargin => "margin",
            margin::Method::DampingExtrapolation => "damping",
        };
        let kick = self
            .kick
            .map_or(String::new(), |k| format!(", {} kicks", k.label()));
        match p.flutter_speed_m_s {
            Some(u) => {
                let iv = p
                    .interval_m_s
                    .map_or(String::new(), |(a, b)| format!(" [{a:.2}, {b:.2}]"));
                format!("{method} {u:.2} m/s{iv} from {} speeds{kick}", p.speeds)
            }
            None => format!(
                "{}{kick}",
                p.note.clone().unwrap_or_else(|| "no prediction".into())
            ),
        }
    }

    /// `{method, flutter_speed_m_s, interval_m_s, kick, p_method_m_s, points, speeds, note,
    /// flutter_margin, damping_extrapolation, by_kick}`.
    pub fn to_json(&self) -> Value {
        let p = self.primary();
        json!({
            "method": p.method.name(),
            "flutter_speed_m_s": p.flutter_speed_m_s,
            "interval_m_s": p.interval_m_s.map(|(a, b)| [a, b]),
            "kick": self.kick,
            "p_method_m_s": self.p_method_m_s,
            "points": p.points,
            "speeds": p.speeds,
            "note": p.note,
            "flutter_margin": self.prediction.margin,
            "damping_extrapolation": self.prediction.damping,
            "by_kick": self.by_kick,
        })
    }
}

/// The flutter prediction from the points: one per kick (see [`subcritical_kicks`]); shown
/// first a kick with a predicted speed, from the most speeds, then the largest kick.
pub fn flutter_estimate(points: &[Point], rho: f64, p_method_m_s: Option<f64>) -> FlutterEstimate {
    let by_kick: Vec<KickPrediction> = subcritical_kicks(points)
        .into_iter()
        .map(|kick| KickPrediction {
            kick,
            prediction: margin::predict_flutter(&subcritical(points, kick), rho),
        })
        .collect();
    let first = by_kick.iter().max_by(|a, b| {
        let key =
            |k: &KickPrediction| (k.primary().flutter_speed_m_s.is_some(), k.primary().speeds);
        key(a)
            .cmp(&key(b))
            .then(a.kick.size.total_cmp(&b.kick.size))
    });
    FlutterEstimate {
        prediction: first
            .map(|k| k.prediction.clone())
            .unwrap_or_else(|| margin::predict_flutter(&[], rho)),
        kick: first.map(|k| k.kick),
        by_kick: by_kick.clone(),
        p_method_m_s,
    }
}

/// The model's prediction beside the measurement: the bifurcation diagram of the profile's model
/// for the plan's speeds and its band from the profile's `[uncertainty]` ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelPrediction {
    pub prediction: Prediction,
    pub envelope: Option<predict::Envelope>,
}

/// The model's prediction for the plan's speeds, from its plunge kicks (or predict's default
/// starts), with its band from the profile's `[uncertainty]`.
pub fn model_prediction(
    profile: &Profile,
    model: crate::model::ModelConfig,
    plan: &SweepPlan,
) -> Result<ModelPrediction, String> {
    let mut starts: Vec<f64> = plan
        .kicks
        .iter()
        .filter(|k| k.axis == crate::model::Axis::Plunge)
        .map(|k| k.size)
        .collect();
    if starts.is_empty() {
        // `flutterlab predict`'s default starts (0.0025:0.03:0.0025 m).
        starts = (0..12)
            .map(|i| ((0.0025 + i as f64 * 0.0025) * 1e9).round() / 1e9)
            .collect();
    }
    starts.sort_by(f64::total_cmp);
    starts.dedup();
    let pp = predict::PredictPlan::new(model, plan.speeds_m_s.clone(), starts);
    let (nominal, bands) = rayon::join(
        || predict::predict(profile, &pp),
        || predict::predict_bands(profile, &pp),
    );
    let nominal = nominal.map_err(|e| e.to_string())?;
    let envelope = bands.ok().map(|b| predict::envelope(&nominal, &b));
    Ok(ModelPrediction {
        prediction: nominal,
        envelope,
    })
}

/// The p-method's flutter speed of the profile's linearised model.
pub fn p_method(profile: &Profile, aero: crate::model::AeroModel) -> Option<f64> {
    crate::model::flutter::analyze(
        profile,
        aero,
        &crate::model::flutter::default_range(profile),
    )
    .ok()?
    .flutter
    .map(|f| f.flutter_speed)
}

// ---------------------------------------------------------------------------------------------
// The diagram

/// A point as the diagram draws it: at its kick (start) with the marker of its outcome; an
/// LCO also at its amplitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiagramPoint {
    pub speed_m_s: f64,
    /// The kick, m (plunge kicks) or rad (pitch).
    pub start: f64,
    pub axis: Axis,
    pub outcome: Outcome,
    pub semi_stable: bool,
    pub bisection: bool,
    /// LCO plunge amplitude, m, and pitch amplitude, rad.
    pub plunge_amplitude_m: Option<f64>,
    pub pitch_amplitude_rad: Option<f64>,
}

/// What the sweep's diagram shows (plunge amplitude against speed, pitch on a second one): the
/// points, the measured boundaries, the model's prediction and its band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diagram {
    pub points: Vec<DiagramPoint>,
    /// Stable boundary: (speed, plunge amplitude m, pitch amplitude rad) per speed with an LCO.
    pub stable: Vec<(f64, f64, f64)>,
    /// Unstable boundary: (speed, boundary m) per speed with a bracket, in plunge.
    pub unstable: Vec<(f64, f64)>,
    /// The prediction: stable (speed, m, rad) and unstable (speed, m) lines, and the band per
    /// speed (speed, lowest and highest stable amplitude m; lowest and highest boundary m).
    pub predicted_stable: Vec<(f64, f64, f64)>,
    pub predicted_unstable: Vec<(f64, f64)>,
    pub band_stable: Vec<(f64, f64, f64)>,
    pub band_unstable: Vec<(f64, f64, f64)>,
    pub predicted_onset_m_s: Option<f64>,
    pub onset_band_m_s: Option<(f64, f64)>,
    /// The point being run, if any: (speed, kick).
    pub current: Option<(f64, Kick)>,
}

impl Diagram {
    pub fn new(
        points: &[Point],
        rows: &[SpeedRow],
        model: Option<&ModelPrediction>,
        current: Option<(f64, Kick)>,
    ) -> Diagram {
        let mut d = Diagram {
            points: points
                .iter()
                .map(|p| DiagramPoint {
                    speed_m_s: p.speed_m_s,
                    start: p.kick_measured,
                    axis: p.kick_axis,
                    outcome: p.outcome,
                    semi_stable: p.semi_stable.is_some(),
                    bisection: p.bisection,
                    plunge_amplitude_m: p.plunge_amplitude_m,
                    pitch_amplitude_rad: p.pitch_amplitude_rad,
                })
                .collect(),
            stable: rows
                .iter()
                .filter_map(|r| {
                    Some((
                        r.measured_speed_m_s.unwrap_or(r.speed_m_s),
                        r.stable_amplitude_m?,
                        r.stable_pitch_amplitude_rad.unwrap_or(f64::NAN),
                    ))
                })
                .collect(),
            unstable: rows
                .iter()
                .filter_map(|r| {
                    Some((
                        r.measured_speed_m_s.unwrap_or(r.speed_m_s),
                        r.unstable_boundary_m?,
                    ))
                })
                .collect(),
            predicted_stable: Vec::new(),
            predicted_unstable: Vec::new(),
            band_stable: Vec::new(),
            band_unstable: Vec::new(),
            predicted_onset_m_s: None,
            onset_band_m_s: None,
            current,
        };
        d.stable.sort_by(|a, b| a.0.total_cmp(&b.0));
        d.unstable.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(m) = model {
            let mut sp: Vec<_> = m.prediction.speeds.clone();
            sp.sort_by(|a, b| a.speed_m_s.total_cmp(&b.speed_m_s));
            d.predicted_stable = sp
                .iter()
                .filter_map(|s| {
                    Some((
                        s.speed_m_s,
                        s.stable_amplitude_m?,
                        s.stable_pitch_amplitude_rad.unwrap_or(f64::NAN),
                    ))
                })
                .collect();
            d.predicted_unstable = sp
                .iter()
                .filter_map(|s| Some((s.speed_m_s, s.unstable_boundary_m?)))
                .collect();
            d.predicted_onset_m_s = m.prediction.onset_speed_m_s;
            if let Some(e) = &m.envelope {
                let mut es = e.speeds.clone();
                es.sort_by(|a, b| a.speed_m_s.total_cmp(&b.speed_m_s));
                d.band_stable = es
                    .iter()
                    .filter_map(|s| s.stable_amplitude_m.map(|(lo, hi)| (s.speed_m_s, lo, hi)))
                    .collect();
                d.band_unstable = es
                    .iter()
                    .filter_map(|s| s.unstable_boundary_m.map(|(lo, hi)| (s.speed_m_s, lo, hi)))
                    .collect();
                d.onset_band_m_s = e.onset_speed_m_s;
            }
        }
        d
    }

    /// The plunge diagram as an SVG document (see [`svg`]).
    pub fn to_svg(&self, title: &str) -> String {
        svg(self, title)
    }
}

// ---------------------------------------------------------------------------------------------
// The procedure

/// Whether the source takes the speed and the kicks (simulator, emulator) or the operator
/// does them (the rig).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drive {
    /// The procedure sets the speed, kicks and brings the wing to rest through the source.
    Automatic,
    /// The operator does, told what to do ([`Sweep::prompt`]); the data show it done.
    Guided,
}

impl Drive {
    /// Automatic on the simulator, guided on the rig.
    pub fn for_source(kind: SourceKind) -> Drive {
        match kind {
            SourceKind::Sim => Drive::Automatic,
            _ => Drive::Guided,
        }
    }

    /// Automatic on a source that takes both the tunnel speed and the kicks (the simulator; a
    /// rig whose device takes `tunnel-speed` and `kick`), guided otherwise.
    pub fn for_remote(remote: Remote) -> Drive {
        if remote.all() {
            Drive::Automatic
        } else {
            Drive::Guided
        }
    }
}

/// Where the current point is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Waiting for steady flow at the point's speed.
    Flow,
    /// Waiting for the wing at rest.
    Rest,
    /// The kick is due (automatic) or awaited (guided).
    Kick,
    /// Waiting for the outcome.
    Response,
    /// A steady LCO watched for a jump.
    Watch,
    /// The point is logged; the wing is being brought to rest.
    Stopping,
    /// Paused by the operator.
    Paused,
    /// Every point done.
    Finished,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Flow => "flow",
            Phase::Rest => "rest",
            Phase::Kick => "kick",
            Phase::Response => "response",
            Phase::Watch => "watch",
            Phase::Stopping => "stopping",
            Phase::Paused => "paused",
            Phase::Finished => "finished",
        }
    }
}

/// What the procedure needs done now: by the source (automatic) or the operator (guided).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    SetSpeed(f64),
    Kick(Kick),
    /// Bring the wing to rest (stop the LCO).
    Rest,
}

/// The operator's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// Log the point now as the analysis reads it (the rig: the operator judges it done).
    LogNow,
    /// The operator stopped the run (too large, growing): diverged.
    Stop,
    /// Leave the current point out and go on.
    Skip,
    /// Throw the last logged point away and do it again.
    Redo,
    Pause,
    Resume,
}

impl Input {
    pub fn name(self) -> &'static str {
        match self {
            Input::LogNow => "log now",
            Input::Stop => "stop",
            Input::Skip => "skip",
            Input::Redo => "redo",
            Input::Pause => "pause",
            Input::Resume => "resume",
        }
    }
}

/// Why an input was not taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{input} does nothing now: {reason}")]
pub struct InputError {
    pub input: &'static str,
    pub reason: &'static str,
}

/// The point being run.
#[derive(Debug, Clone)]
struct Current {
    speed_index: usize,
    kick: Kick,
    bisection: bool,
    t_start: f64,
    t_kick: f64,
    /// The speed was set (automatic) at this time; the flow window starts after it.
    speed_set_at: Option<f64>,
    u_sum: f64,
    u_sq: f64,
    u_n: u64,
    env: [Envelope; 2],
    seen: [u64; 2],
    /// The LCO decided: when, at how many envelope values, its level (leading axis).
    steady_at: Option<(f64, usize, f64, Axis)>,
    /// Largest displacement along the kick's axis before the first swing back (guided).
    max_disp: f64,
    /// Raw samples from the kick, for the modal fit of a decay.
    buf: [Vec<f64>; 2],
    /// Guided: the wing moved since the point began waiting for the kick.
    moved: bool,
    /// Guided: held still away from rest.
    held: Option<f64>,
}

/// The bifurcation sweep (see the module documentation).
pub struct Sweep {
    plan: SweepPlan,
    drive: Drive,
    rho: f64,
    dt_s: f64,
    quantum: [f64; 2],
    band_hz: f64,
    rest_offset: [f64; 2],
    phase: Phase,
    paused_from: Option<Phase>,
    speed_index: usize,
    /// Per speed of the plan: the plan's kicks still to do, whether the bisection was
    /// stopped (per axis), whether the speed is done.
    pending: Vec<VecDeque<Kick>>,
    bisect_stopped: Vec<[bool; 2]>,
    done: Vec<bool>,
    cur: Option<Current>,
    points: Vec<Point>,
    flutter: Option<FlutterEstimate>,
    p_method_m_s: Option<f64>,
    model: Option<ModelPrediction>,
    messages: Vec<Value>,
    /// The request of the current phase was applied (automatic).
    applied: bool,
    t_s: f64,
    flow: VecDeque<(f64, f64)>,
    rest_since: Option<f64>,
    report: Option<LcoReport>,
    status_speed: f64,
    tripped: bool,
}

impl Sweep {
    /// A sweep of `plan` against `profile` (air density, encoder resolutions, frequencies) at
    /// `sample_rate_hz`, driven as `drive` says.
    pub fn new(plan: SweepPlan, profile: &Profile, drive: Drive, sample_rate_hz: f64) -> Sweep {
        let (fh, fa) = profile.uncoupled_frequencies_hz();
        let s = &profile.sensors;
        let k_h = profile.stiffness.k_h_n_m;
        let mut sw = Sweep {
            rho: profile.air.rho_kg_m3,
            dt_s: 1.0 / sample_rate_hz,
            quantum: [
                s.plunge_encoder_m_per_count.abs(),
                s.pitch_encoder_rad_per_count.abs(),
            ],
            band_hz: 2.0 * fh.max(fa),
            rest_offset: [(3.0 * profile.damping.coulomb_f_d_n / k_h).max(1e-3), 0.02],
            phase: Phase::Flow,
            paused_from: None,
            speed_index: 0,
            pending: vec![plan.kicks.iter().copied().collect(); plan.speeds_m_s.len()],
            bisect_stopped: vec![[false; 2]; plan.speeds_m_s.len()],
            done: vec![false; plan.speeds_m_s.len()],
            cur: None,
            points: Vec::new(),
            flutter: None,
            p_method_m_s: None,
            model: None,
            messages: Vec::new(),
            applied: false,
            t_s: 0.0,
            flow: VecDeque::new(),
            rest_since: None,
            report: None,
            status_speed: 0.0,
            tripped: false,
            drive,
            plan,
        };
        sw.say(
            "plan",
            json!({ "plan": sw.plan, "drive": drive, "profile": profile.name }),
        );
        sw.start_point();
        sw
    }

    /// The p-method's flutter speed to compare the prediction with (recorded with it).
    pub fn with_p_method(mut self, speed_m_s: Option<f64>) -> Sweep {
        self.p_method_m_s = speed_m_s;
        self
    }

    /// The model's prediction for the plan, drawn beside the points (recorded).
    pub fn set_model_prediction(&mut self, m: ModelPrediction) {
        self.say("model_prediction", json!({ "model": m }));
        self.model = Some(m);
    }

    pub fn plan(&self) -> &SweepPlan {
        &self.plan
    }

    pub fn drive(&self) -> Drive {
        self.drive
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// The table's rows, per speed of the plan.
    pub fn speeds(&self) -> Vec<SpeedRow> {
        speed_rows(&self.plan, &self.points)
    }

    /// The flutter prediction after the latest point.
    pub fn flutter(&self) -> Option<&FlutterEstimate> {
        self.flutter.as_ref()
    }

    pub fn model_prediction(&self) -> Option<&ModelPrediction> {
        self.model.as_ref()
    }

    /// The diagram now, the current point marked.
    pub fn diagram(&self) -> Diagram {
        Diagram::new(
            &self.points,
            &self.speeds(),
            self.model.as_ref(),
            self.current(),
        )
    }

    /// The current point: its speed and kick.
    pub fn current(&self) -> Option<(f64, Kick)> {
        self.cur
            .as_ref()
            .map(|c| (self.plan.speeds_m_s[c.speed_index], c.kick))
    }

    /// Whether the current point is a bisection kick.
    pub fn current_is_bisection(&self) -> bool {
        self.cur.as_ref().is_some_and(|c| c.bisection)
    }

    /// Seconds since the current point's kick (none before it).
    pub fn since_kick_s(&self) -> Option<f64> {
        match (&self.cur, self.phase) {
            (Some(c), Phase::Response | Phase::Watch) => Some(self.t_s - c.t_kick),
            _ => None,
        }
    }

    /// The messages for the recording's `/sweep` topic since the last call.
    pub fn take_messages(&mut self) -> Vec<Value> {
        std::mem::take(&mut self.messages)
    }

    fn say(&mut self, kind: &str, mut body: Value) {
        if let Value::Object(m) = &mut body {
            m.insert("kind".into(), json!(kind));
            m.insert("t_s".into(), json!(self.t_s));
        }
        self.messages.push(body);
    }

    // -- the sequence of points ----------------------------------------------------------

    /// The next kick at the current speed: the plan's (taken off the list), then the
    /// bisection's.
    fn next_kick(&mut self) -> Option<(Kick, bool)> {
        if let Some(k) = self.pending[self.speed_index].pop_front() {
            return Some((k, false));
        }
        if !self.plan.bisection.enabled {
            return None;
        }
        for (ai, axis) in Axis::BOTH.into_iter().enumerate() {
            if self.bisect_stopped[self.speed_index][ai] {
                continue;
            }
            let here: Vec<&Point> = self
                .points
                .iter()
                .filter(|p| p.speed_index == self.speed_index && p.kick_axis == axis)
                .collect();
            let done = here.iter().filter(|p| p.bisection).count();
            if let Some(last) = here.iter().rev().find(|p| p.bisection)
                && !matches!(last.outcome, Outcome::Decayed | Outcome::Lco)
            {
                continue;
            }
            if done >= self.plan.bisection.max_points {
                continue;
            }
            if let Some((d, l)) = bracket(&self.points, self.speed_index, axis)
                && l - d > self.plan.bisect_tol(axis)
            {
                let m = 0.5 * (d + l);
                if m > d && m < l {
                    return Some((Kick { axis, size: m }, true));
                }
            }
        }
        None
    }

    /// Starts the next point (or the next speed, or finishes).
    fn start_point(&mut self) {
        loop {
            match self.done.iter().position(|d| !d) {
                Some(i) => self.speed_index = i,
                None => self.speed_index = self.plan.speeds_m_s.len(),
            }
            if self.speed_index >= self.plan.speeds_m_s.len() {
                self.cur = None;
                self.phase = Phase::Finished;
                let rows = self.speeds();
                self.say(
                    "finished",
                    json!({ "points": self.points.len(), "speeds": rows }),
                );
                return;
            }
            if let Some((kick, bisection)) = self.next_kick() {
                let same_speed = self
                    .cur
                    .as_ref()
                    .is_some_and(|c| c.speed_index == self.speed_index);
                let speed_set_at = if same_speed {
                    self.cur.as_ref().and_then(|c| c.speed_set_at)
                } else {
                    None
                };
                self.cur = Some(Current {
                    speed_index: self.speed_index,
                    kick,
                    bisection,
                    t_start: self.t_s,
                    t_kick: self.t_s,
                    speed_set_at,
                    u_sum: 0.0,
                    u_sq: 0.0,
                    u_n: 0,
                    env: [Envelope::new(), Envelope::new()],
                    seen: [0; 2],
                    steady_at: None,
                    max_disp: 0.0,
                    buf: [Vec::new(), Vec::new()],
                    moved: false,
                    held: None,
                });
                self.phase = Phase::Flow;
                self.applied = same_speed && self.drive == Drive::Automatic;
                let u = self.plan.speeds_m_s[self.speed_index];
                self.say(
                    "point_started",
                    json!({ "index": self.points.len(), "speed_index": self.speed_index,
                            "speed_m_s": u, "kick": kick, "bisection": bisection }),
                );
                return;
            }
            // The speed is done.
            let row = self.speeds()[self.speed_index];
            self.say(
                "boundary",
                json!({ "speed_index": self.speed_index, "row": row }),
            );
            self.done[self.speed_index] = true;
        }
    }

    /// The request of the current phase, if any.
    pub fn request(&self) -> Option<Request> {
        if self.phase == Phase::Stopping {
            return Some(Request::Rest);
        }
        let c = self.cur.as_ref()?;
        match self.phase {
            Phase::Flow => Some(Request::SetSpeed(self.plan.speeds_m_s[c.speed_index])),
            Phase::Kick => Some(Request::Kick(c.kick)),
            _ => None,
        }
    }

    /// The controls that carry out the current request on a source that takes them
    /// (automatic), once per phase; none when guided or nothing is due.
    pub fn controls_due(&self) -> Vec<Control> {
        if self.drive != Drive::Automatic || self.applied {
            return Vec::new();
        }
        match self.request() {
            Some(Request::SetSpeed(u)) => vec![Control::SetSpeed(u)],
            Some(Request::Kick(k)) => vec![Control::Kick {
                axis: k.axis,
                size: k.size,
            }],
            Some(Request::Rest) => vec![
                Control::Kick {
                    axis: Axis::Plunge,
                    size: 0.0,
                },
                Control::Kick {
                    axis: Axis::Pitch,
                    size: 0.0,
                },
            ],
            None => Vec::new(),
        }
    }

    /// The source carried out the current request's controls (at the latest sample time).
    pub fn controls_applied(&mut self) {
        if self.applied {
            return;
        }
        self.applied = true;
        let t = self.t_s;
        match (self.phase, self.cur.as_mut()) {
            (Phase::Flow, Some(c)) => {
                c.speed_set_at = Some(t);
                self.flow.clear();
                self.tripped = false;
            }
            (Phase::Kick, Some(c)) => {
                c.max_disp = c.kick.size;
                self.begin_response(true);
            }
            (Phase::Stopping, _) => {
                self.rest_since = None;
            }
            _ => {}
        }
    }

    /// What the operator is asked to do now (guided), or what the source is doing.
    pub fn prompt(&self) -> Option<String> {
        let auto = self.drive == Drive::Automatic;
        match self.phase {
            Phase::Stopping if auto => return Some("releasing the wing at rest".into()),
            Phase::Stopping => {
                return Some("stop the LCO: hold the wing still, then let go gently".into());
            }
            Phase::Paused => return Some("paused (resume to go on)".into()),
            _ => {}
        }
        let c = self.cur.as_ref()?;
        Some(match self.phase {
            Phase::Flow => {
                let u = self.plan.speeds_m_s[c.speed_index];
                if auto {
                    format!("tunnel set to {u:.2} m/s")
                } else {
                    format!("set the tunnel to {u:.2} m/s")
                }
            }
            Phase::Rest => {
                if auto {
                    "waiting for the wing at rest".into()
                } else {
                    "let the wing come to rest".into()
                }
            }
            Phase::Kick => {
                let what = match c.kick.axis {
                    Axis::Plunge => format!("plunge to {} down", c.kick.label()),
                    Axis::Pitch => format!("pitch to {} nose up", c.kick.label()),
                };
                let pre = if c.bisection { "bisection " } else { "" };
                if auto {
                    format!("{pre}kick: {what}")
                } else {
                    format!("{pre}kick: displace the {what}, hold it still, let go")
                }
            }
            Phase::Response | Phase::Watch => {
                if auto {
                    "waiting for the outcome".into()
                } else {
                    "hands off: waiting for the outcome (stop the run if it grows too large)".into()
                }
            }
            Phase::Stopping | Phase::Paused | Phase::Finished => return None,
        })
    }

    // -- samples and the analysis ----------------------------------------------------------

    /// Takes one sample.
    pub fn push(&mut self, s: &Sample) {
        self.t_s = s.t_s;
        let u = speed_from_pitot(s.get(Channel::Pitot), self.rho);
        self.flow.push_back((s.t_s, u));
        while self
            .flow
            .front()
            .is_some_and(|(t, _)| s.t_s - t > self.plan.flow.steady_s)
        {
            self.flow.pop_front();
        }
        let (h, a) = (s.get(Channel::Plunge), s.get(Channel::Pitch));
        let guided = self.drive == Drive::Guided;
        let phase = self.phase;
        if let Some(c) = self.cur.as_mut() {
            let responding = matches!(phase, Phase::Response | Phase::Watch);
            if responding {
                c.u_sum += u;
                c.u_sq += u * u;
                c.u_n += 1;
                c.buf[0].push(h);
                c.buf[1].push(a);
            }
            // Guided: the kick as measured, the largest displacement along its axis from the
            // wait for it to the first swing back.
            if guided
                && (phase == Phase::Kick
                    || (responding && c.env[0].is_empty() && c.env[1].is_empty()))
            {
                let x = match c.kick.axis {
                    Axis::Plunge => h,
                    Axis::Pitch => a,
                };
                c.max_disp = c.max_disp.max(x.abs());
            }
        }
    }

    /// An alarm from the source (e.g. the simulated rig tripped): a trip ends the point as
    /// diverged.
    pub fn alarm(&mut self, message: &str) {
        if message.contains("tripped") {
            self.tripped = true;
        }
    }

    /// Mean speed and its first and second halves over the flow window.
    fn flow_stats(&self, since: Option<f64>) -> Option<(f64, f64, f64, f64)> {
        let v: Vec<(f64, f64)> = self
            .flow
            .iter()
            .copied()
            .filter(|(t, _)| since.is_none_or(|s| *t > s))
            .collect();
        let span = match (v.first(), v.last()) {
            (Some(a), Some(b)) => b.0 - a.0,
            _ => return None,
        };
        let mean = |w: &[(f64, f64)]| w.iter().map(|p| p.1).sum::<f64>() / w.len().max(1) as f64;
        let h = v.len() / 2;
        Some((mean(&v), mean(&v[..h]), mean(&v[h..]), span))
    }

    fn flow_steady(&self, target: f64, since: Option<f64>) -> bool {
        let Some((m, a, b, span)) = self.flow_stats(since) else {
            return false;
        };
        let tol = self.plan.flow.tolerance_m_s;
        span >= 0.95 * self.plan.flow.steady_s - self.dt_s
            && (m - target).abs() <= tol
            && (a - b).abs() <= 0.5 * tol
    }

    fn at_rest(&self) -> bool {
        self.rest_since
            .is_some_and(|t| self.t_s - t >= self.plan.decision.rest_s)
    }

    /// Where the wing rests relative to its equilibrium band: `Some(offset)` along the kick's
    /// axis when held away from it (guided).
    fn held_offset(&self, r: &LcoReport) -> Option<f64> {
        let c = self.cur.as_ref()?;
        let (mean, band) = match c.kick.axis {
            Axis::Plunge => (r.plunge.mean, self.rest_offset[0].max(0.3 * c.kick.size)),
            Axis::Pitch => (r.pitch.mean, self.rest_offset[1].max(0.3 * c.kick.size)),
        };
        (mean.abs() > band).then_some(mean)
    }

    /// The live analysis and the source's status after a poll: decides what it can.
    pub fn observe(&mut self, report: Option<&LcoReport>, status: &SourceStatus) {
        self.status_speed = status.speed_m_s;
        self.report = report.copied();
        let Some(r) = report.copied() else { return };
        if r.state == ResponseState::AtRest {
            if self.rest_since.is_none() {
                self.rest_since = Some(self.t_s);
            }
        } else {
            self.rest_since = None;
        }
        // A trip of the simulated rig sets the tunnel to zero. On the rig (automatic, through
        // a device that sets the speed) the interlock's trip shows as the pitot's speed below
        // half the set point after the kick.
        if self.drive == Drive::Automatic
            && let Some(c) = &self.cur
            && c.speed_set_at.is_some()
            && self.plan.speeds_m_s[c.speed_index] > 0.0
        {
            let target = self.plan.speeds_m_s[c.speed_index];
            let stopped = match status.kind {
                SourceKind::Sim => status.speed_m_s == 0.0,
                SourceKind::Rig => {
                    matches!(self.phase, Phase::Response | Phase::Watch)
                        && status.speed_m_s < 0.5 * target
                }
                SourceKind::Replay => false,
            };
            if stopped {
                self.tripped = true;
            }
        }
        // New extrema: the envelope of each axis.
        if let Some(c) = self.cur.as_mut()
            && matches!(self.phase, Phase::Response | Phase::Watch)
        {
            for (i, ax) in [r.plunge, r.pitch].iter().enumerate() {
                if ax.extrema < c.seen[i] {
                    c.seen[i] = 0;
                }
                if ax.extrema > c.seen[i] {
                    c.seen[i] = ax.extrema;
                    c.env[i].push(ax.last_extremum_s.unwrap_or(self.t_s), ax.amplitude);
                }
            }
        }
        match self.phase {
            Phase::Flow => {
                let Some(c) = self.cur.as_ref() else { return };
                let target = self.plan.speeds_m_s[c.speed_index];
                let since = match self.drive {
                    Drive::Automatic => match c.speed_set_at {
                        Some(t) => Some(t),
                        None => return,
                    },
                    Drive::Guided => None,
                };
                if self.flow_steady(target, since) {
                    self.phase = Phase::Rest;
                }
            }
            Phase::Rest => {
                if self.at_rest() && self.held_offset(&r).is_none() {
                    self.phase = Phase::Kick;
                    self.applied = false;
                    if let Some(c) = self.cur.as_mut() {
                        c.moved = false;
                        c.held = None;
                        c.max_disp = 0.0;
                    }
                }
            }
            Phase::Kick => {
                if self.drive == Drive::Guided {
                    let held = if r.state == ResponseState::AtRest {
                        self.held_offset(&r)
                    } else {
                        None
                    };
                    let Some(c) = self.cur.as_mut() else { return };
                    if r.state != ResponseState::AtRest {
                        c.moved = true;
                    }
                    c.held = held;
                    // The wing moves: the kick (a hold still away from rest sends it back here,
                    // and the release is the motion after it).
                    if c.moved && r.state != ResponseState::AtRest {
                        self.begin_response(false);
                    }
                }
            }
            Phase::Response | Phase::Watch => self.judge(&r),
            Phase::Stopping => {
                let ok = self.at_rest()
                    && (self.drive == Drive::Automatic || self.held_offset(&r).is_none());
                if ok && (self.drive == Drive::Guided || self.applied) {
                    self.start_point();
                }
            }
            Phase::Paused | Phase::Finished => {}
        }
    }

    fn begin_response(&mut self, reset: bool) {
        let t = self.t_s;
        let r = self.report;
        let Some(c) = self.cur.as_mut() else { return };
        c.t_kick = t;
        c.u_sum = 0.0;
        c.u_sq = 0.0;
        c.u_n = 0;
        c.env = [Envelope::new(), Envelope::new()];
        c.buf = [Vec::new(), Vec::new()];
        c.steady_at = None;
        c.seen = match (reset, r) {
            (false, Some(r)) => [r.plunge.extrema, r.pitch.extrema],
            _ => [0, 0],
        };
        self.phase = Phase::Response;
        self.tripped = false;
        let kick = c.kick;
        self.say(
            "kicked",
            json!({ "index": self.points.len(), "kick": kick, "t_kick_s": t }),
        );
    }

    /// Decides the outcome of the current point, or not yet.
    fn judge(&mut self, r: &LcoReport) {
        let d = self.plan.decision.clone();
        let t = self.t_s;
        let guided = self.drive == Drive::Guided;
        let held = self.held_offset(r);
        let Some(c) = self.cur.as_ref() else { return };
        let since = t - c.t_kick;
        if guided && r.state == ResponseState::AtRest && held.is_some() {
            // Held still away from rest: not released yet.
            let Some(c) = self.cur.as_mut() else { return };
            c.held = held;
            c.moved = true;
            self.phase = Phase::Kick;
            return;
        }
        if self.tripped {
            self.finish(
                Outcome::Diverged,
                false,
                Some("the rig tripped at its stops".into()),
            );
            return;
        }
        let rest_ok = r.state == ResponseState::AtRest
            && r.outcome == Outcome::Decayed
            && since >= d.rest_s
            && (!guided || held.is_none());
        if rest_ok {
            let note = (self.phase == Phase::Watch)
                .then(|| "a steady oscillation that died out during the watch".to_string());
            self.finish(Outcome::Decayed, false, note);
            return;
        }
        let lead = match r.leader {
            Axis::Plunge => 0,
            Axis::Pitch => 1,
        };
        match self.phase {
            Phase::Response => {
                if let Some(s) = c.env[lead].steady(d.steady_cycles, d.steady_tolerance) {
                    let n = c.env[lead].len();
                    let axis = r.leader;
                    let Some(c) = self.cur.as_mut() else { return };
                    c.steady_at = Some((s.since_s, n, s.level, axis));
                    if d.watch_s > 0.0 {
                        self.phase = Phase::Watch;
                    } else {
                        self.finish(Outcome::Lco, false, None);
                    }
                    return;
                }
            }
            Phase::Watch => {
                let Some((since_s, n, level, axis)) = c.steady_at else {
                    return;
                };
                let i = match axis {
                    Axis::Plunge => 0,
                    Axis::Pitch => 1,
                };
                match c.env[i].after_steady(
                    level,
                    n,
                    d.steady_cycles,
                    d.steady_tolerance,
                    d.jump_tolerance,
                ) {
                    AfterSteady::Holding => {
                        let watched = c.env[i]
                            .samples()
                            .get(n.wrapping_sub(1))
                            .map_or(0.0, |e| t - e.t_s);
                        let _ = since_s;
                        if watched >= d.watch_s {
                            self.finish(Outcome::Lco, false, None);
                            return;
                        }
                    }
                    AfterSteady::Jumped(j) => {
                        let (j, s) = (j, c.env[i].steady(d.steady_cycles, d.steady_tolerance));
                        let Some(c) = self.cur.as_mut() else { return };
                        if let Some(s) = s {
                            c.steady_at = Some((s.since_s, c.env[i].len(), s.level, axis));
                        }
                        self.finish_semi_stable(j);
                        return;
                    }
                    AfterSteady::Departed { .. } => {}
                }
            }
            _ => {}
        }
        if since >= d.time_limit_s {
            let why = format!(
                "undecided after {:.0} s: {}",
                d.time_limit_s,
                self.waiting_for()
            );
            self.finish(Outcome::Undecided, false, Some(why));
        }
    }

    /// The point under way after its kick is abandoned (its plan kick goes back on the list).
    fn abandon(&mut self, reason: &str) {
        if matches!(self.phase, Phase::Response | Phase::Watch) {
            if let Some(c) = self.cur.take() {
                if !c.bisection {
                    self.pending[c.speed_index].push_front(c.kick);
                }
                self.say(
                    "abandoned",
                    json!({ "reason": reason, "speed_index": c.speed_index, "kick": c.kick }),
                );
            }
        } else if matches!(self.phase, Phase::Flow | Phase::Rest | Phase::Kick)
            && let Some(c) = self.cur.take()
            && !c.bisection
        {
            self.pending[c.speed_index].push_front(c.kick);
        } else if self.phase == Phase::Stopping {
            // the point is logged already
            self.cur = None;
        }
    }

    /// Brings the wing to rest, then the next point.
    fn bring_to_rest(&mut self) {
        self.phase = Phase::Stopping;
        self.applied = false;
        self.rest_since = None;
    }

    fn finish_semi_stable(&mut self, j: Jump) {
        self.finish_with(Outcome::Lco, false, None, Some(j));
    }

    fn finish(&mut self, outcome: Outcome, by_hand: bool, note: Option<String>) {
        self.finish_with(outcome, by_hand, note, None);
    }

    /// Logs the current point with `outcome` and goes on to bring the wing to rest.
    fn finish_with(
        &mut self,
        outcome: Outcome,
        by_hand: bool,
        note: Option<String>,
        jump: Option<Jump>,
    ) {
        let Some(c) = self.cur.as_ref() else { return };
        let r = self.report;
        let d = &self.plan.decision;
        let n = c.u_n.max(1) as f64;
        let mean = c.u_sum / n;
        let spread = (c.u_sq / n - mean * mean).max(0.0).sqrt();
        let floor = [
            SPREAD_FLOOR_COUNTS * self.quantum[0],
            SPREAD_FLOOR_COUNTS * self.quantum[1],
        ];
        let mut p = Point {
            index: self.points.len(),
            speed_index: c.speed_index,
            set_speed_m_s: self.plan.speeds_m_s[c.speed_index],
            speed_m_s: if c.u_n > 0 { mean } else { self.status_speed },
            speed_spread_m_s: spread,
            kick_axis: c.kick.axis,
            kick_size: c.kick.size,
            kick_measured: if self.drive == Drive::Automatic || c.max_disp == 0.0 {
                c.kick.size
            } else {
                c.max_disp
            },
            bisection: c.bisection,
            outcome,
            plunge_amplitude_m: None,
            pitch_amplitude_rad: None,
            amplitude_spread_m: None,
            pitch_amplitude_spread_rad: None,
            frequency_hz: r.and_then(|r| r.frequency_hz),
            settle_time_s: None,
            damping_ratio: None,
            modes: Vec::new(),
            semi_stable: jump,
            by_hand,
            note,
            t_start_s: c.t_start,
            t_kick_s: c.t_kick,
            t_end_s: self.t_s,
        };
        match outcome {
            Outcome::Lco => {
                let levels = [
                    c.env[0].level(d.steady_cycles),
                    c.env[1].level(d.steady_cycles),
                ];
                p.plunge_amplitude_m = levels[0].map(|l| l.0);
                p.amplitude_spread_m = levels[0].map(|l| l.1.max(floor[0]));
                p.pitch_amplitude_rad = levels[1].map(|l| l.0);
                p.pitch_amplitude_spread_rad = levels[1].map(|l| l.1.max(floor[1]));
                let steady_since = c.steady_at.map(|s| s.0).or_else(|| {
                    let lead = r.map_or(0, |r| r.leader as usize);
                    c.env[lead]
                        .steady(d.steady_cycles, d.steady_tolerance)
                        .map(|s| s.since_s)
                });
                p.settle_time_s = steady_since.map(|t| t - c.t_kick);
            }
            Outcome::Decayed => {
                let lead = r.map_or(c.kick.axis, |r| r.leader) as usize;
                p.damping_ratio =
                    decay_damping(&c.buf[lead], MODAL_FLOOR_COUNTS * self.quantum[lead]);
                p.settle_time_s = r
                    .and_then(|r| r.settle_time_s)
                    .map(|t| (t - c.t_kick).max(0.0));
                let fl = [
                    MODAL_FLOOR_COUNTS * self.quantum[0],
                    MODAL_FLOOR_COUNTS * self.quantum[1],
                ];
                if let Ok(f) =
                    modal::fit_decay(self.dt_s, &c.buf[0], &c.buf[1], fl, self.band_hz, 2)
                {
                    p.modes = f.modes;
                }
            }
            Outcome::Diverged | Outcome::Undecided => {
                if let Some(r) = r {
                    p.plunge_amplitude_m = Some(r.plunge_amplitude_m);
                    p.pitch_amplitude_rad = Some(r.pitch_amplitude_rad);
                }
            }
        }
        self.say("point", json!({ "point": p }));
        self.points.push(p);
        self.refresh_flutter();
        self.bring_to_rest();
    }

    fn refresh_flutter(&mut self) {
        let f = flutter_estimate(&self.points, self.rho, self.p_method_m_s);
        self.say("flutter_prediction", json!({ "prediction": f.to_json() }));
        self.flutter = Some(f);
    }

    /// What the current point waits for, for the screen ("settling: envelope +3.1 %/cycle,
    /// 12 cycles since the kick").
    pub fn waiting_for(&self) -> String {
        let Some(c) = self.cur.as_ref() else {
            return match self.phase {
                Phase::Finished => format!("finished: {} points", self.points.len()),
                _ => String::new(),
            };
        };
        let d = &self.plan.decision;
        match self.phase {
            Phase::Flow => {
                let target = self.plan.speeds_m_s[c.speed_index];
                let since = match self.drive {
                    Drive::Automatic => c.speed_set_at,
                    Drive::Guided => None,
                };
                match self.flow_stats(since) {
                    Some((m, _, _, span)) => format!(
                        "flow: {m:.2} m/s (set {target:.2}), steady {:.1} of {:.1} s",
                        span.min(self.plan.flow.steady_s),
                        self.plan.flow.steady_s
                    ),
                    None => format!("flow: waiting for the pitot at {target:.2} m/s"),
                }
            }
            Phase::Rest => match self.rest_since {
                Some(t) => format!("wing at rest {:.1} of {:.1} s", self.t_s - t, d.rest_s),
                None => "wing moving: waiting for rest".into(),
            },
            Phase::Kick => match (self.drive, c.held) {
                (Drive::Automatic, _) => "kicking".into(),
                (Drive::Guided, Some(x)) => format!(
                    "held at {}: let go",
                    Kick {
                        axis: c.kick.axis,
                        size: x
                    }
                    .label()
                ),
                (Drive::Guided, None) => format!("waiting for the kick ({})", c.kick.label()),
            },
            Phase::Response => {
                let Some(r) = &self.report else {
                    return "no live analysis".into();
                };
                let lead = r.leader as usize;
                let env = &c.env[lead];
                let cycles = env.cycles();
                if r.state == ResponseState::AtRest {
                    return format!(
                        "at rest: {:.1} of {:.1} s",
                        self.rest_since.map_or(0.0, |t| self.t_s - t),
                        d.rest_s
                    );
                }
                let growth = env
                    .growth_per_cycle(3)
                    .map_or("--".to_string(), |g| format!("{:+.1} %/cycle", 100.0 * g));
                let over = if r.state == ResponseState::OverLimit {
                    " OVER THE ALARM LIMIT;"
                } else {
                    ""
                };
                format!(
                    "{}:{over} envelope {growth}, {cycles} cycles since the kick",
                    r.state.name()
                )
            }
            Phase::Watch => {
                let Some((_, n, level, axis)) = c.steady_at else {
                    return "LCO steady".into();
                };
                let i = axis as usize;
                let watched = c.env[i]
                    .samples()
                    .get(n.wrapping_sub(1))
                    .map_or(0.0, |e| self.t_s - e.t_s);
                let what = match axis {
                    Axis::Plunge => format!("{:.2} mm", level * 1e3),
                    Axis::Pitch => format!("{:.2} deg", level.to_degrees()),
                };
                let left = match c.env[i].after_steady(
                    level,
                    n,
                    d.steady_cycles,
                    d.steady_tolerance,
                    d.jump_tolerance,
                ) {
                    AfterSteady::Departed { at_s } => {
                        format!(", left it at {at_s:.1} s: waiting for a new level")
                    }
                    _ => String::new(),
                };
                format!(
                    "LCO {what} steady; watching for a jump {:.0} of {:.0} s{left}",
                    watched, d.watch_s
                )
            }
            Phase::Stopping => "bringing the wing to rest".into(),
            Phase::Paused => "paused".into(),
            Phase::Finished => String::new(),
        }
    }

    /// Applies an operator input.
    pub fn input(&mut self, input: Input) -> Result<(), InputError> {
        let not_now = |reason| {
            Err(InputError {
                input: input.name(),
                reason,
            })
        };
        match input {
            Input::LogNow | Input::Stop => {
                if !matches!(self.phase, Phase::Response | Phase::Watch) {
                    return not_now("no point is waiting for its outcome");
                }
                if input == Input::Stop {
                    self.finish(
                        Outcome::Diverged,
                        true,
                        Some("stopped by the operator".into()),
                    );
                } else {
                    let r = self.report;
                    let outcome = match (self.phase, r.map(|r| r.state)) {
                        (Phase::Watch, _) => Outcome::Lco,
                        (_, Some(ResponseState::AtRest)) => Outcome::Decayed,
                        (_, Some(ResponseState::Lco)) => Outcome::Lco,
                        _ => Outcome::Undecided,
                    };
                    self.finish(outcome, true, Some("logged by hand".into()));
                }
            }
            Input::Skip => {
                if matches!(self.phase, Phase::Finished | Phase::Paused) {
                    return not_now("the sweep is not running");
                }
                if self.phase == Phase::Stopping {
                    return not_now("the point is logged; the wing is being brought to rest");
                }
                let Some(c) = self.cur.take() else {
                    return not_now("no point is under way");
                };
                self.say(
                    "skipped",
                    json!({ "speed_index": c.speed_index, "kick": c.kick, "bisection": c.bisection }),
                );
                if c.bisection {
                    self.bisect_stopped[c.speed_index][c.kick.axis as usize] = true;
                }
                self.bring_to_rest();
            }
            Input::Redo => {
                let Some(last) = self.points.last().cloned() else {
                    return not_now("no point is logged yet");
                };
                if self.phase == Phase::Paused {
                    return not_now("the sweep is paused");
                }
                self.abandon("redo of the last point");
                self.points.pop();
                self.say("redo", json!({ "index": last.index }));
                self.refresh_flutter();
                self.done[last.speed_index] = false;
                self.bisect_stopped[last.speed_index] = [false; 2];
                if !last.bisection {
                    self.pending[last.speed_index].push_front(Kick {
                        axis: last.kick_axis,
                        size: last.kick_size,
                    });
                }
                self.bring_to_rest();
            }
            Input::Pause => {
                if matches!(self.phase, Phase::Paused | Phase::Finished) {
                    return not_now("the sweep is not running");
                }
                let back = match self.phase {
                    Phase::Flow | Phase::Rest | Phase::Kick => Phase::Flow,
                    _ => Phase::Stopping,
                };
                self.abandon("paused");
                self.paused_from = Some(back);
                self.phase = Phase::Paused;
                self.say("paused", json!({}));
            }
            Input::Resume => {
                if self.phase != Phase::Paused {
                    return not_now("the sweep is not paused");
                }
                self.say("resumed", json!({}));
                self.phase = self.paused_from.take().unwrap_or(Phase::Stopping);
                self.applied = false;
                self.rest_since = None;
                if self.phase == Phase::Flow
                    && let Some(c) = self.cur.as_mut()
                {
                    c.speed_set_at = None;
                }
                if self.phase == Phase::Flow && self.cur.is_none() {
                    self.phase = Phase::Stopping;
                }
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Driving it

/// After the acquisition was polled (each new sample pushed into `sweep`): the sweep sees the
/// live analysis and the source's status, the controls it needs go to the source (automatic),
/// and its messages to the recording's `/sweep` topic. The console and `flutterlab sweep` both
/// call this, so they behave alike.
pub fn service(acq: &mut crate::session::Acquisition, sweep: &mut Sweep) -> Result<(), String> {
    let report = acq.report();
    let status = acq.status();
    sweep.observe(report.as_ref(), &status);
    let controls = sweep.controls_due();
    if !controls.is_empty() {
        for c in controls {
            acq.apply(c.clone())
                .map_err(|e| format!("the sweep's {} was refused: {e}", c.name()))?;
        }
        sweep.controls_applied();
        // The kick restarted the analysis: the sweep sees the fresh report.
        let report = acq.report();
        sweep.observe(report.as_ref(), &status);
    }
    for m in sweep.take_messages() {
        acq.record_procedure(SWEEP_TOPIC, &m);
    }
    Ok(())
}

/// Runs the sweep to its end on a source that keeps pace with the clock it is given (the
/// simulator: sample time), polling every 10 ms of it from `t0_s` on, for at most `max_s`
/// seconds; the source's alarms reach the sweep. `on_poll` sees the sweep after each poll.
pub fn run(
    acq: &mut crate::session::Acquisition,
    sweep: &mut Sweep,
    t0_s: f64,
    max_s: f64,
    mut on_poll: impl FnMut(&Sweep),
) -> Result<f64, String> {
    let chunk = 0.01;
    let mut k = 0u64;
    let mut t = t0_s;
    while sweep.phase() != Phase::Finished {
        if let Some(why) = acq.stop_requested() {
            return Err(why);
        }
        k += 1;
        t = t0_s + k as f64 * chunk;
        if t - t0_s > max_s {
            return Err(format!(
                "the sweep did not finish in {max_s} s (point {}: {})",
                sweep.points().len(),
                sweep.waiting_for()
            ));
        }
        acq.poll(t, |s| sweep.push(s));
        for n in acq.take_notices() {
            if let crate::session::acquisition::Notice::Alarm { message, .. } = n {
                sweep.alarm(&message);
            }
        }
        service(acq, sweep)?;
        on_poll(sweep);
    }
    Ok(t)
}

// ---------------------------------------------------------------------------------------------
// From a recording

/// A sweep rebuilt from its `/sweep` messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Rebuilt {
    pub plan: SweepPlan,
    pub drive: Drive,
    pub points: Vec<Point>,
    pub rows: Vec<SpeedRow>,
    pub flutter: FlutterEstimate,
    pub model: Option<ModelPrediction>,
    /// The sweep ran to its end.
    pub finished: bool,
}

/// The table of a recorded sweep: the plan, the points logged (less those redone), the rows,
/// the flutter prediction recomputed from them (`rho` the air density) and the model's
/// prediction if it was recorded.
pub fn rebuild(messages: &[Value], rho: f64) -> Result<Rebuilt, String> {
    let mut plan: Option<(SweepPlan, Drive)> = None;
    let mut points: Vec<Point> = Vec::new();
    let mut model = None;
    let mut finished = false;
    let mut p_method = None;
    for (i, m) in messages.iter().enumerate() {
        let kind = m.get("kind").and_then(Value::as_str).unwrap_or("");
        let bad =
            |what: &str, e: String| format!("{SWEEP_TOPIC} message #{i} ({kind}): {what}: {e}");
        match kind {
            "plan" => {
                let p: SweepPlan = serde_json::from_value(m["plan"].clone())
                    .map_err(|e| bad("the plan", e.to_string()))?;
                let d: Drive = serde_json::from_value(m["drive"].clone())
                    .map_err(|e| bad("the drive", e.to_string()))?;
                plan = Some((p, d));
            }
            "point" => {
                let p: Point = serde_json::from_value(m["point"].clone())
                    .map_err(|e| bad("the point", e.to_string()))?;
                points.retain(|q| q.index != p.index);
                points.push(p);
            }
            "redo" => {
                let idx = m["index"]
                    .as_u64()
                    .ok_or_else(|| bad("index", "missing".into()))?;
                points.retain(|q| q.index as u64 != idx);
            }
            "model_prediction" => {
                model = Some(
                    serde_json::from_value(m["model"].clone())
                        .map_err(|e| bad("the model's prediction", e.to_string()))?,
                );
            }
            "flutter_prediction" => {
                p_method = m
                    .pointer("/prediction/p_method_m_s")
                    .and_then(Value::as_f64);
            }
            "finished" => finished = true,
            _ => {}
        }
    }
    let (plan, drive) = plan.ok_or_else(|| format!("no plan message on {SWEEP_TOPIC}"))?;
    let rows = speed_rows(&plan, &points);
    let flutter = flutter_estimate(&points, rho, p_method);
    Ok(Rebuilt {
        plan,
        drive,
        points,
        rows,
        flutter,
        model,
        finished,
    })
}

// ---------------------------------------------------------------------------------------------
// Reports: JSON, CSV, text, SVG

/// The JSON document of `flutterlab sweep`: `points`, `speeds`, `flutter_prediction`, the
/// `plan` and the model's `prediction` (null without one).
pub fn report_json(
    plan: &SweepPlan,
    points: &[Point],
    rows: &[SpeedRow],
    flutter: &FlutterEstimate,
    model: Option<&ModelPrediction>,
) -> Value {
    json!({
        "points": points,
        "speeds": rows,
        "flutter_prediction": flutter.to_json(),
        "plan": plan,
        "prediction": model.map(|m| json!({
            "speeds": m.prediction.speeds,
            "onset_speed_m_s": m.prediction.onset_speed_m_s,
            "band": m.envelope,
        })),
    })
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x}"))
}

/// The points as CSV, one row each, SI units, a header line.
pub fn points_csv(points: &[Point]) -> String {
    let mut s = String::from(
        "index,speed_index,set_speed_m_s,speed_m_s,speed_spread_m_s,kick_axis,kick_size,\
         kick_measured,bisection,outcome,plunge_amplitude_m,pitch_amplitude_rad,\
         amplitude_spread_m,pitch_amplitude_spread_rad,frequency_hz,settle_time_s,\
         damping_ratio,mode1_frequency_hz,mode1_damping_ratio,mode2_frequency_hz,\
         mode2_damping_ratio,semi_stable_jump_s,semi_stable_from_m,by_hand,t_start_s,\
         t_kick_s,t_end_s,note\n",
    );
    for p in points {
        let m = |i: usize| p.modes.get(i);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},\"{}\"",
            p.index,
            p.speed_index,
            p.set_speed_m_s,
            p.speed_m_s,
            p.speed_spread_m_s,
            p.kick_axis.name(),
            p.kick_size,
            p.kick_measured,
            p.bisection,
            p.outcome.name(),
            opt(p.plunge_amplitude_m),
            opt(p.pitch_amplitude_rad),
            opt(p.amplitude_spread_m),
            opt(p.pitch_amplitude_spread_rad),
            opt(p.frequency_hz),
            opt(p.settle_time_s),
            opt(p.damping_ratio),
            opt(m(0).map(|m| m.frequency_hz)),
            opt(m(0).map(|m| m.damping_ratio)),
            opt(m(1).map(|m| m.frequency_hz)),
            opt(m(1).map(|m| m.damping_ratio)),
            opt(p.semi_stable.map(|j| j.at_s)),
            opt(p.semi_stable.map(|j| j.from)),
            p.by_hand,
            p.t_start_s,
            p.t_kick_s,
            p.t_end_s,
            p.note.clone().unwrap_or_default().replace('"', "'"),
        );
    }
    s
}

fn mm(v: Option<f64>, w: usize) -> String {
    v.map_or(format!("{:>w$}", "-"), |x| format!("{:>w$.3}", x * 1e3))
}

/// The table as text: the points, the speeds, the flutter prediction.
pub fn table_text(
    plan: &SweepPlan,
    points: &[Point],
    rows: &[SpeedRow],
    flutter: &FlutterEstimate,
    model: Option<&ModelPrediction>,
) -> String {
    let mut s = String::new();
    let d = &plan.decision;
    let _ = writeln!(
        s,
        "{} speeds x {} kicks; {}; LCO when the envelope is steady within {} % for {} cycles, watched {} s; limit {} s a point",
        plan.speeds_m_s.len(),
        plan.kicks.len(),
        if plan.bisection.enabled {
            format!(
                "unstable boundary by bisection to {} mm",
                plan.bisection.tolerance_m * 1e3
            )
        } else {
            "no bisection".into()
        },
        d.steady_tolerance * 100.0,
        d.steady_cycles,
        d.watch_s,
        d.time_limit_s
    );
    let _ = writeln!(
        s,
        "\n{:>3} {:>6} {:>6} {:>10} {:>3} {:>9} {:>10} {:>7} {:>9} {:>6} {:>8} {:>7}  note",
        "#",
        "U set",
        "U m/s",
        "kick",
        "b",
        "outcome",
        "plunge mm",
        "+- mm",
        "pitch deg",
        "f Hz",
        "settle s",
        "zeta"
    );
    for p in points {
        let kick = Kick {
            axis: p.kick_axis,
            size: p.kick_measured,
        };
        let outcome = if p.semi_stable.is_some() {
            "semi-lco"
        } else {
            p.outcome.name()
        };
        let mut note = p.note.clone().unwrap_or_default();
        if let Some(j) = p.semi_stable {
            note = format!(
                "jumped at {:.1} s from {:.3} mm {note}",
                j.at_s,
                j.from * 1e3
            );
        }
        let _ = writeln!(
            s,
            "{:>3} {:>6.2} {:>6.2} {:>10} {:>3} {:>9} {} {} {:>9} {:>6} {:>8} {:>7}  {}",
            p.index,
            p.set_speed_m_s,
            p.speed_m_s,
            kick.label(),
            if p.bisection { "b" } else { "" },
            outcome,
            mm(p.plunge_amplitude_m, 10),
            mm(p.amplitude_spread_m, 7),
            p.pitch_amplitude_rad
                .map_or("-".into(), |a| format!("{:.2}", a.to_degrees())),
            p.frequency_hz.map_or("-".into(), |f| format!("{f:.3}")),
            p.settle_time_s.map_or("-".into(), |t| format!("{t:.1}")),
            p.damping_ratio.map_or("-".into(), |z| format!("{z:.4}")),
            note.trim()
        );
    }
    let _ = writeln!(
        s,
        "\n{:>6} {:>10} {:>10} {:>12} {:>19} {:>14} {:>14}",
        "U m/s",
        "stable mm",
        "pitch deg",
        "boundary mm",
        "bracket mm",
        "model stable",
        "model bound."
    );
    for r in rows {
        let pred = model.and_then(|m| m.prediction.at_speed(r.speed_m_s));
        let _ = writeln!(
            s,
            "{:>6.2} {} {:>10} {} {:>19} {} {}",
            r.speed_m_s,
            mm(r.stable_amplitude_m, 10),
            r.stable_pitch_amplitude_rad
                .map_or("-".into(), |a| format!("{:.2}", a.to_degrees())),
            mm(r.unstable_boundary_m, 12),
            r.unstable_bracket_m.map_or("-".into(), |(a, b)| format!(
                "{:.3}..{:.3}",
                a * 1e3,
                b * 1e3
            )),
            mm(pred.and_then(|p| p.stable_amplitude_m), 14),
            mm(pred.and_then(|p| p.unstable_boundary_m), 14),
        );
    }
    let _ = writeln!(s, "\nflutter prediction from the decays below onset:");
    if flutter.by_kick.is_empty() {
        let _ = writeln!(s, "  {}", flutter.summary());
    }
    for k in &flutter.by_kick {
        let _ = writeln!(s, "  {} kicks:", k.kick.label());
        for e in [&k.prediction.margin, &k.prediction.damping] {
            let what = match e.method {
                margin::Method::FlutterMargin => "flutter margin (Zimmerman-Weissenburger)",
                margin::Method::DampingExtrapolation => "damping extrapolation",
            };
            let v = match (e.flutter_speed_m_s, e.interval_m_s) {
                (Some(u), Some((a, b))) => format!("{u:.2} m/s (95 %: {a:.2} to {b:.2})"),
                (Some(u), None) => format!("{u:.2} m/s (no interval)"),
                _ => "none".into(),
            };
            let note = e.note.as_ref().map_or(String::new(), |n| format!("; {n}"));
            let _ = writeln!(
                s,
                "    {what}: {v}, {} decays at {} speeds{note}",
                e.points, e.speeds
            );
        }
    }
    if let Some(u) = flutter.p_method_m_s {
        let _ = writeln!(s, "  p-method (linearised model): {u:.2} m/s");
    }
    if let Some(m) = model {
        let onset = m
            .prediction
            .onset_speed_m_s
            .map_or("none in the speeds".into(), |u| format!("{u} m/s"));
        let _ = writeln!(s, "model's LCO onset: {onset}");
    }
    s
}

fn esc(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The plunge bifurcation diagram as SVG: the model's prediction (dashed) with its band
/// (shaded), the measured stable boundary through the LCO amplitudes and the unstable boundary
/// through the bisected kicks, every plunge kick at its start with a marker per outcome
/// (decayed: open circle, LCO: filled triangle, semi-stable LCO: diamond, diverged: cross,
/// undecided: question mark) and each LCO's amplitude as a filled circle; axes with units.
pub fn svg(d: &Diagram, title: &str) -> String {
    let (w, h) = (800.0, 520.0);
    let (l, r, t, b) = (80.0, 180.0, 50.0, 60.0);
    let pw = w - l - r;
    let ph = h - t - b;
    let pts: Vec<&DiagramPoint> = d.points.iter().filter(|p| p.axis == Axis::Plunge).collect();
    let xs = pts
        .iter()
        .map(|p| p.speed_m_s)
        .chain(d.predicted_stable.iter().map(|p| p.0))
        .chain(d.band_stable.iter().map(|p| p.0))
        .chain(d.stable.iter().map(|p| p.0));
    let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !x0.is_finite() {
        (x0, x1) = (0.0, 20.0);
    }
    let pad = ((x1 - x0) * 0.05).max(0.5);
    let (x0, x1) = (x0 - pad, x1 + pad);
    let ys = pts
        .iter()
        .flat_map(|p| [Some(p.start), p.plunge_amplitude_m])
        .flatten()
        .chain(d.predicted_stable.iter().map(|p| p.1))
        .chain(d.band_stable.iter().map(|p| p.2))
        .chain(d.predicted_unstable.iter().map(|p| p.1));
    let ymax = ys.fold(0.0f64, |a, y| if y.is_finite() { a.max(y) } else { a }) * 1e3;
    let ymax = if ymax > 0.0 { nice(ymax * 1.1) } else { 10.0 };
    let sx = |u: f64| l + (u - x0) / (x1 - x0) * pw;
    let sy = |m: f64| t + ph - (m * 1e3) / ymax * ph;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">
<title>{}</title>
<rect x="0" y="0" width="{w}" height="{h}" fill="white"/>
<text id="title" x="{}" y="24" text-anchor="middle" font-size="15">{}</text>"#,
        esc(title),
        l + pw / 2.0,
        esc(title)
    );
    // axes and ticks
    let _ = writeln!(s, r#"<g id="axes" stroke="black" fill="none">"#);
    let _ = writeln!(s, r#"<rect x="{l}" y="{t}" width="{pw}" height="{ph}"/>"#);
    let xstep = nice((x1 - x0) / 8.0);
    let mut u = (x0 / xstep).ceil() * xstep;
    let mut labels = String::new();
    while u <= x1 + 1e-9 {
        let x = sx(u);
        let _ = writeln!(
            s,
            r#"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{}"/>"#,
            t + ph,
            t + ph + 5.0
        );
        let _ = writeln!(
            labels,
            r#"<text class="tick" x="{x:.1}" y="{}" text-anchor="middle">{}</text>"#,
            t + ph + 18.0,
            trim_num(u)
        );
        u += xstep;
    }
    let ystep = nice(ymax / 6.0);
    let mut y = 0.0;
    while y <= ymax + 1e-9 {
        let py = t + ph - y / ymax * ph;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{py:.1}" x2="{l}" y2="{py:.1}"/>"#,
            l - 5.0
        );
        let _ = writeln!(
            labels,
            r#"<text class="tick" x="{}" y="{:.1}" text-anchor="end">{}</text>"#,
            l - 8.0,
            py + 4.0,
            trim_num(y)
        );
        y += ystep;
    }
    let _ = writeln!(s, "</g>\n<g id=\"ticks\">\n{labels}</g>");
    let _ = writeln!(
        s,
        r#"<text id="x-label" x="{}" y="{}" text-anchor="middle">tunnel speed U (m/s)</text>
<text id="y-label" x="20" y="{}" text-anchor="middle" transform="rotate(-90 20 {})">plunge amplitude, half peak-to-peak (mm)</text>"#,
        l + pw / 2.0,
        h - 15.0,
        t + ph / 2.0,
        t + ph / 2.0
    );
    // band
    let band = |id: &str, v: &[(f64, f64, f64)], fill: &str| -> String {
        if v.is_empty() {
            return String::new();
        }
        let mut p = String::new();
        for (i, (u, _, hi)) in v.iter().enumerate() {
            let _ = write!(
                p,
                "{}{:.1},{:.1} ",
                if i == 0 { "M" } else { "L" },
                sx(*u),
                sy(*hi)
            );
        }
        for (u, lo, _) in v.iter().rev() {
            let _ = write!(p, "L{:.1},{:.1} ", sx(*u), sy(*lo));
        }
        format!(
            "<path id=\"{id}\" class=\"band\" d=\"{}Z\" fill=\"{fill}\" fill-opacity=\"0.25\" stroke=\"none\"/>\n",
            p
        )
    };
    s.push_str(&band("band-stable", &d.band_stable, "#1f77b4"));
    s.push_str(&band("band-unstable", &d.band_unstable, "#d62728"));
    let line = |id: &str, v: &[(f64, f64)], color: &str, dash: bool| -> String {
        if v.is_empty() {
            return String::new();
        }
        let pts: Vec<String> = v
            .iter()
            .map(|(u, m)| format!("{:.1},{:.1}", sx(*u), sy(*m)))
            .collect();
        format!(
            "<polyline id=\"{id}\" points=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"2\"{}/>\n",
            pts.join(" "),
            if dash {
                " stroke-dasharray=\"6 4\""
            } else {
                ""
            }
        )
    };
    let two = |v: &[(f64, f64, f64)]| -> Vec<(f64, f64)> { v.iter().map(|p| (p.0, p.1)).collect() };
    s.push_str(&line(
        "predicted-stable",
        &two(&d.predicted_stable),
        "#1f77b4",
        true,
    ));
    s.push_str(&line(
        "predicted-unstable",
        &d.predicted_unstable,
        "#d62728",
        true,
    ));
    s.push_str(&line("stable-boundary", &two(&d.stable), "#1f77b4", false));
    s.push_str(&line("unstable-boundary", &d.unstable, "#d62728", false));
    // points
    let _ = writeln!(s, r#"<g id="points">"#);
    for p in &pts {
        let (x, y) = (sx(p.speed_m_s), sy(p.start));
        let semi = if p.semi_stable { " semi-stable" } else { "" };
        let bis = if p.bisection { " bisection" } else { "" };
        let m = match (p.outcome, p.semi_stable) {
            (Outcome::Lco, true) => format!(
                r##"<path class="point semi-stable{bis}" d="M{x:.1},{:.1} L{:.1},{y:.1} L{x:.1},{:.1} L{:.1},{y:.1} Z" fill="#9467bd" stroke="black"/>"##,
                y - 6.0,
                x + 6.0,
                y + 6.0,
                x - 6.0
            ),
            (Outcome::Decayed, _) => format!(
                r#"<circle class="point decayed{bis}" cx="{x:.1}" cy="{y:.1}" r="4.5" fill="none" stroke="black"/>"#
            ),
            (Outcome::Lco, false) => format!(
                r##"<path class="point lco{bis}" d="M{x:.1},{:.1} L{:.1},{:.1} L{:.1},{:.1} Z" fill="#1f77b4" stroke="black"/>"##,
                y - 6.0,
                x + 5.5,
                y + 4.0,
                x - 5.5,
                y + 4.0
            ),
            (Outcome::Diverged, _) => format!(
                r##"<path class="point diverged{bis}" d="M{:.1},{:.1} L{:.1},{:.1} M{:.1},{:.1} L{:.1},{:.1}" stroke="#d62728" stroke-width="2"/>"##,
                x - 5.0,
                y - 5.0,
                x + 5.0,
                y + 5.0,
                x - 5.0,
                y + 5.0,
                x + 5.0,
                y - 5.0
            ),
            (Outcome::Undecided, _) => format!(
                r#"<text class="point undecided{bis}" x="{x:.1}" y="{:.1}" text-anchor="middle" font-weight="bold">?</text>"#,
                y + 4.0
            ),
        };
        let _ = writeln!(s, "{m}");
        if let Some(a) = p.plunge_amplitude_m
            && p.outcome == Outcome::Lco
        {
            let _ = writeln!(
                s,
                r##"<circle class="lco-amplitude{semi}" cx="{x:.1}" cy="{:.1}" r="3.5" fill="#1f77b4"/>"##,
                sy(a)
            );
        }
    }
    if let Some((u, k)) = d.current
        && k.axis == Axis::Plunge
    {
        let _ = writeln!(
            s,
            r#"<circle id="current" cx="{:.1}" cy="{:.1}" r="8" fill="none" stroke="orange" stroke-width="2"/>"#,
            sx(u),
            sy(k.size)
        );
    }
    let _ = writeln!(s, "</g>");
    // legend
    let lx = l + pw + 15.0;
    let _ = writeln!(s, r#"<g id="legend">"#);
    let items = [
        (
            "decayed (at its kick)",
            r##"<circle cx="6" cy="-4" r="4.5" fill="none" stroke="black"/>"##,
        ),
        (
            "LCO (at its kick)",
            r##"<path d="M6,-10 L11.5,0 L0.5,0 Z" fill="#1f77b4" stroke="black"/>"##,
        ),
        (
            "LCO amplitude",
            r##"<circle cx="6" cy="-4" r="3.5" fill="#1f77b4"/>"##,
        ),
        (
            "semi-stable LCO",
            r##"<path d="M6,-10 L12,-4 L6,2 L0,-4 Z" fill="#9467bd" stroke="black"/>"##,
        ),
        (
            "diverged",
            r##"<path d="M1,-9 L11,1 M1,1 L11,-9" stroke="#d62728" stroke-width="2"/>"##,
        ),
        (
            "undecided",
            r##"<text x="6" y="0" text-anchor="middle" font-weight="bold">?</text>"##,
        ),
        (
            "stable boundary",
            r##"<line x1="0" y1="-4" x2="14" y2="-4" stroke="#1f77b4" stroke-width="2"/>"##,
        ),
        (
            "unstable boundary",
            r##"<line x1="0" y1="-4" x2="14" y2="-4" stroke="#d62728" stroke-width="2"/>"##,
        ),
        (
            "model (dashed)",
            r##"<line x1="0" y1="-4" x2="14" y2="-4" stroke="gray" stroke-width="2" stroke-dasharray="6 4"/>"##,
        ),
        (
            "model band",
            r##"<rect x="0" y="-9" width="14" height="10" fill="#1f77b4" fill-opacity="0.25"/>"##,
        ),
    ];
    for (i, (name, mark)) in items.iter().enumerate() {
        let y = t + 14.0 + i as f64 * 20.0;
        let _ = writeln!(
            s,
            r#"<g transform="translate({lx:.1} {y:.1})">{mark}<text x="20" y="0">{name}</text></g>"#
        );
    }
    let _ = writeln!(s, "</g>\n</svg>");
    s
}

/// 1, 2 or 5 times a power of ten, at least `x`.
fn nice(x: f64) -> f64 {
    if x.is_nan() || x <= 0.0 {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= x * (1.0 - 1e-12) {
            return m * p;
        }
    }
    10.0 * p
}

fn trim_num(v: f64) -> String {
    let s = format!("{:.3}", v);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}
