//! Model updating from a measured sweep (issue 25): the chosen profile parameters fitted so that
//! the simulator, run on the sweep's own points (each point's measured speed and kick), gives
//! back what the sweep measured.
//!
//! The data ([`data`]) are the sweep's points rebuilt from its recording
//! (`session::sweep::rebuild`): every plunge kick that was decided (decayed, LCO, diverged),
//! and per speed what they say of the unstable boundary. Pitch kicks, undecided and semi-stable
//! points are left out, each with its reason (the forward model starts from a plunge
//! displacement at rest, and has no semi-stable state).
//!
//! The forward model ([`forward`]) is the prediction's exact run (`analysis::predict::run_one`:
//! the deterministic simulator without sensor noise or live analysis) of every point at its
//! measured mean speed from its measured kick, released at rest, for the sweep's time limit;
//! and per speed the model's unstable boundary, by bisection between the kicks of that speed
//! to [`BOUNDARY_TOL_M`]. The runs are independent and run in
//! parallel (rayon).
//!
//! The residuals ([`residuals`]), all in mm:
//! - per speed, the stable amplitude (the plunge amplitude of the LCO of the largest kick, as
//!   the sweep's table gives it), the model's less the measured one; an LCO the model does
//!   not reach there costs the whole amplitude (the model's counts as 0, or the plunge alarm
//!   limit for a divergence: the penalty);
//! - its frequency, when the model reaches the LCO too: the misfit in percent times
//!   [`FREQUENCY_MM_PER_PERCENT`];
//! - per speed, how far the model's unstable boundary lies outside what the points there say
//!   (above the largest kick that decayed, below the smallest larger one that reached an
//!   LCO; 0 inside: the measurement says only that the boundary is there). This carries the
//!   outcome of every other point, continuously: a penalty per wrong outcome would make a
//!   step across a bisection kick a jump, and the fit would stop at the edge of a bracket.
//!
//! Every point's outcome is compared, and the count of those the model gets wrong reported
//! ([`Misfit`]).
//!
//! The fit ([`fit`]) is Levenberg-Marquardt (Marquardt's diagonal scaling) on the free
//! parameters relative to their prior values, each step at most [`MAX_STEP`] of them, with a
//! forward-difference Jacobian
//! ([`FD_STEP`]) whose perturbed forwards run in parallel; a row whose point changes outcome
//! under the step gives no slope. The uncertainty of each parameter is from the covariance
//! `s^2 (J'J)^-1` at the solution, `s^2` the residual variance (sum of squares over the
//! informative rows less the free parameters). A parameter the data cannot determine is
//! refused with the reason and left at its prior ([`Refusal`]): no slope (no point depends on
//! it), a correlation beyond [`CORRELATION_LIMIT`] with another, or a standard uncertainty
//! beyond [`UNDETERMINED_REL`] of its value (with the parameter it correlates with: they
//! trade off on these points); the others are fitted again without it.

use crate::analysis::Outcome;
use crate::analysis::predict::{self, PredictError, PredictPlan, Run};
use crate::model::profile::{UNCERTAIN_KEYS, UNCERTAINTY_COVERAGE_K};
use crate::model::{ModelConfig, Param, Params, Profile};
use crate::session::sweep::SweepPlan;
use rayon::prelude::*;
use serde_json::{Value, json};

mod data;
mod fit;
mod output;

pub use data::*;
pub use fit::*;
pub use output::*;

/// Weight of a frequency misfit: 1 % of the measured LCO frequency counts as this many mm of
/// amplitude misfit (the sweep's frequencies are good to about 0.1 %, its amplitudes to a few
/// um: the two are then alike in weight).
pub const FREQUENCY_MM_PER_PERCENT: f64 = 0.1;
/// The finite-difference step of the Jacobian, relative to the parameter's prior value.
pub const FD_STEP: f64 = 2e-3;
/// The bisection tolerance of the model's unstable boundary, m (far below the change a
/// finite-difference step makes).
pub const BOUNDARY_TOL_M: f64 = 0.05e-6;
/// Most Levenberg-Marquardt iterations.
pub const MAX_ITERATIONS: usize = 60;
/// Longest step of an iteration, relative to the prior values (the trust region).
pub const MAX_STEP: f64 = 0.05;
/// Two parameters whose estimates correlate beyond this (in magnitude) trade off on the data
/// (`J'J` all but singular).
pub const CORRELATION_LIMIT: f64 = 0.9999;
/// A value whose standard uncertainty is more than this fraction of it is not determined
/// (refused; with the parameter it correlates with beyond 0.9, as a trade-off).
pub const UNDETERMINED_REL: f64 = 0.25;
/// Most parameters an update fits at once.
pub const MAX_FREE: usize = 8;
/// A fitted value further than this fraction from its prior is flagged (a unit slip, a sign).
pub const FAR_FROM_PRIOR: f64 = 0.5;

/// Why an update was refused before fitting: each names the key, flag or file at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UpdateError {
    #[error(
        "--free: no parameters given; name the profile keys to fit, e.g. {}",
        EXAMPLE_FREE
    )]
    NoFree,
    #[error("--free: `{key}` names no profile parameter; the update fits one of {}", fittable_keys().join(", "))]
    UnknownKey { key: String },
    #[error("--free: `{key}` is {what} in the profile, not a number the update can fit")]
    NotNumeric { key: String, what: String },
    #[error(
        "--free: `{key}` is a number of the profile but not a model parameter the update can fit; use one of {}",
        fittable_keys().join(", ")
    )]
    NotFittable { key: String },
    #[error("--free: `{key}` is given twice")]
    Twice { key: String },
    #[error("--free: {n} parameters; an update fits at most {MAX_FREE}")]
    TooMany { n: usize },
    #[error(
        "--free: `{key}` is {value} in the profile: the fit moves a parameter relative to its value, so it must not be zero"
    )]
    ZeroPrior { key: String, value: f64 },
    #[error("no point of the sweep can be compared with the model: {reason}")]
    NoData { reason: String },
    #[error(
        "{rows} data for {free} free parameters: the sweep has too few decided points to fit them; add speeds or kicks"
    )]
    TooFewData { rows: usize, free: usize },
    #[error("the forward model refused the sweep's points: {0}")]
    Forward(PredictError),
    #[error("the prior profile does not run: {field}: {reason}")]
    Prior { field: String, reason: String },
}

/// An example of `--free`.
pub const EXAMPLE_FREE: &str = "damping.coulomb_f_d_n,inertia.i_a_kg_m2";

/// The keys `--free` takes: the model parameters that may carry an uncertainty, and
/// `stiffness.cam_nm` for its four terms.
pub fn fittable_keys() -> Vec<&'static str> {
    Param::ALL
        .iter()
        .map(|p| p.key())
        .filter(|k| UNCERTAIN_KEYS.contains(k))
        .collect()
}

/// A short symbol of a parameter for messages (`F_d`, `I_a`, `zeta_h`).
pub fn symbol(p: Param) -> String {
    match p {
        Param::CoulombFdN => "F_d".into(),
        Param::IaKgM2 => "I_a".into(),
        Param::IwKgM2 => "I_w".into(),
        Param::MwKg => "m_w".into(),
        Param::MhKg => "m_h".into(),
        Param::XwM => "x_w".into(),
        Param::ZetaA => "zeta_a".into(),
        Param::ZetaH => "zeta_h".into(),
        Param::KhNM => "k_h".into(),
        Param::KaLinNmRad => "k_a_lin".into(),
        Param::Cam(i) => format!("k{}", i + 1),
        Param::ClAlphaPerRad => "cl_alpha".into(),
        Param::CmAlphaPerRad => "cm_alpha".into(),
        other => other.key().to_string(),
    }
}

/// The parameters of `--free` (`KEY,KEY,...`), checked against the profile: each a model
/// parameter the update can fit (`stiffness.cam_nm` is its four terms), once, non-zero.
pub fn parse_free(text: &str, profile: &Profile) -> Result<Vec<Param>, UpdateError> {
    let items: Vec<&str> = text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    if items.is_empty() {
        return Err(UpdateError::NoFree);
    }
    let fittable = fittable_keys();
    let mut out: Vec<Param> = Vec::new();
    for key in items {
        let params: Vec<Param> = if key == "stiffness.cam_nm" {
            (0..crate::model::CAM_TERMS).map(Param::Cam).collect()
        } else {
            match Param::from_key(key).filter(|p| fittable.contains(&p.key())) {
                Some(p) => vec![p],
                None => return Err(key_problem(key, profile)),
            }
        };
        for p in params {
            if out.contains(&p) {
                return Err(UpdateError::Twice { key: key.into() });
            }
            let v = Params::from_profile(profile)[p];
            if v == 0.0 {
                return Err(UpdateError::ZeroPrior {
                    key: p.key().into(),
                    value: v,
                });
            }
            out.push(p);
        }
    }
    if out.len() > MAX_FREE {
        return Err(UpdateError::TooMany { n: out.len() });
    }
    Ok(out)
}

/// Why a key that is no fittable parameter was refused: not in the profile, not a number, or
/// a number that is not a model parameter.
fn key_problem(key: &str, profile: &Profile) -> UpdateError {
    let doc = toml::Value::try_from(profile).ok();
    let mut at = doc.as_ref();
    for part in key.split('.') {
        at = at.and_then(|v| v.get(part));
    }
    match at {
        None => UpdateError::UnknownKey { key: key.into() },
        Some(toml::Value::Integer(_) | toml::Value::Float(_)) => {
            UpdateError::NotFittable { key: key.into() }
        }
        Some(v) => UpdateError::NotNumeric {
            key: key.into(),
            what: match v {
                toml::Value::String(_) => "text".into(),
                toml::Value::Boolean(_) => "a yes/no value".into(),
                toml::Value::Array(_) => "a list".into(),
                toml::Value::Table(_) => "a table".into(),
                _ => "not a number".into(),
            },
        },
    }
}

/// The profile with the free parameters at `x` times their prior values.
pub fn profile_at(base: &Profile, free: &[Param], x: &[f64]) -> Result<Profile, (String, String)> {
    let prior = Params::from_profile(base);
    let mut params = prior;
    for (p, xi) in free.iter().zip(x) {
        params[*p] = prior[*p] * xi;
    }
    let mut out = base.clone();
    params.write_to(&mut out);
    out.validate().map_err(|e| (e.field, e.problem))?;
    Ok(out)
}

/// The forward plan of a sweep: the model, one run of the sweep's time limit (a point not
/// decided by then was undecided on the rig), the tail over its steady cycles.
pub fn forward_plan(model: ModelConfig, plan: &SweepPlan) -> PredictPlan {
    let mut pp = PredictPlan::new(model, vec![], vec![]);
    pp.duration_s = plan.decision.time_limit_s;
    pp.tail_s = predict::DEFAULT_TAIL_S.min(pp.duration_s);
    pp.bisect_tol_m = None;
    pp
}

/// `x`, or 0 for a value that is not finite (none reaches a document as NaN).
pub(crate) fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

/// The amplitude an outcome counts as, m: an LCO's (or an undecided run's) plunge amplitude,
/// 0 for a decay, the alarm limit for a divergence.
pub(crate) fn counted_amplitude(outcome: Outcome, amplitude_m: f64, alarm_m: f64) -> f64 {
    match outcome {
        Outcome::Decayed => 0.0,
        Outcome::Diverged => alarm_m,
        Outcome::Lco | Outcome::Undecided => finite(amplitude_m),
    }
}

/// The serialisable summary of a value, for JSON.
pub(crate) fn json_f(x: f64) -> Value {
    json!(finite(x))
}

/// The coverage factor written into the profile's `[uncertainty]`.
pub const COVERAGE_K: f64 = UNCERTAINTY_COVERAGE_K;

/// Runs each item in parallel (rayon), in order.
pub(crate) fn par_map<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync + Send) -> Vec<U> {
    items.par_iter().map(f).collect()
}
