//! Control layer: pure control laws for the NATA II trailing-edge flap, below `session` and
//! like `analysis` free of I/O (nalgebra, serde and std only).
//!
//! - [`discretize`]: zero-order-hold discretisation of a continuous `(A, B)` at the sample
//!   period, and the loop's input delay (whole and fractional samples) as extra states.
//! - [`riccati`]: the discrete algebraic Riccati equation (structured doubling, checked).
//! - [`lqr`]: `dlqr`, the discrete LQR gain with python-control's argument checks.
//! - [`observer`]: the steady-state Kalman observer (the dual Riccati equation) and the
//!   observer-based controller [`LqrObserver`].
//! - [`rate_feedback`], [`feedforward`]: the hand-tuned output feedback on the pitch and plunge
//!   rates, and the sniffer feed-forward; [`Sum`] adds laws.
//! - [`analysis`]: the closed loop on matrices (spectral radius with the observer and with the
//!   loop's delay, the delay margin) and [`analysis::check`], which refuses or warns in words.
//! - [`file`]: controllers as TOML files.
//! - [`flutter`]: the closed loop's flutter speed (a spectral radius crossing 1 over speed),
//!   its poles' continuous equivalents, and its responses to a disturbance (the gust).
//!
//! A control law is a state machine ([`Controller`]) stepped once per sample from the
//! [`Measured`] channels to a flap demand; [`Loop`] applies the flap's limits (deflection and
//! rate), says when it saturated and tells the law the command that was really sent, so an
//! observer predicts with what the servo got. A step allocates nothing: every buffer is sized
//! when the law is built.
//!
//! Sign conventions are the crate's: `h` down positive (m), `alpha` nose up positive (rad); the
//! flap angle `beta` trailing edge down positive (rad).

pub mod analysis;
pub mod discretize;
pub mod feedforward;
pub mod file;
pub mod flutter;
pub mod lqr;
pub mod observer;
pub mod rate_feedback;
pub mod riccati;

pub use feedforward::SnifferFeedforward;
pub use lqr::{Lqr, dlqr};
pub use observer::{Kalman, LqrObserver, kalman};
pub use rate_feedback::RateFeedback;
pub use riccati::{Dare, dare};

use nalgebra::DMatrix;

/// Why a design, an analysis or a controller could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// `(A, B)` (or, for an observer, `(A, W)`) has a mode on or outside the unit circle that the input cannot move.
    #[error(
        "the pair (A, {by}) is not stabilizable: the mode at {re:.6} {im:+.6}i \
         (|z| = {modulus:.6}) cannot be moved by {by}"
    )]
    NotStabilizable {
        by: &'static str,
        re: f64,
        im: f64,
        modulus: f64,
    },
    /// A mode on or outside the unit circle that the weights (`Q` of an LQR) or the outputs
    /// (`C` of an observer) do not see.
    #[error(
        "the pair (A, {seen_by}) is not detectable: the mode at {re:.6} {im:+.6}i \
         (|z| = {modulus:.6}) is not seen by {seen_by}"
    )]
    NotDetectable {
        seen_by: &'static str,
        re: f64,
        im: f64,
        modulus: f64,
    },
    #[error("{which} is not symmetric (largest |{which} - {which}^T| = {asymmetry:.3e})")]
    NotSymmetric { which: &'static str, asymmetry: f64 },
    #[error("{which} is not positive {kind} (smallest eigenvalue {smallest:.6e})")]
    NotPositiveDefinite {
        which: &'static str,
        /// "definite" or "semidefinite"
        kind: &'static str,
        smallest: f64,
    },
    #[error("{what}: expected {expected}, got {got}")]
    DimensionMismatch {
        what: String,
        expected: String,
        got: String,
    },
    #[error(
        "the Riccati iteration did not converge in {iterations} iterations \
         (relative residual {residual:.3e})"
    )]
    NoConvergence { iterations: usize, residual: f64 },
    #[error("{what} is not finite")]
    NotFinite { what: String },
    #[error("{what} must be {bound}, got {got}")]
    OutOfRange {
        what: String,
        bound: String,
        got: f64,
    },
}

/// Checks that a matrix has the shape a design expects.
pub(crate) fn check_shape(
    what: &str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), ControlError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(ControlError::DimensionMismatch {
            what: what.to_string(),
            expected: format!("{rows}x{cols}"),
            got: format!("{}x{}", m.nrows(), m.ncols()),
        });
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NotFinite {
            what: what.to_string(),
        });
    }
    Ok(())
}

/// A measured channel a feedback law can use (one row of the plant's output matrix `C`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// pitch encoder, rad, nose up positive
    Alpha,
    /// plunge encoder, m, down positive
    H,
    /// flap encoder, rad, trailing edge down positive
    Flap,
    /// plunge accelerometer, m/s^2, down positive
    AccelH,
    /// pitch acceleration (from a pair of accelerometers), rad/s^2, nose up positive
    AccelAlpha,
}

impl Channel {
    pub const ALL: [Channel; 5] = [
        Channel::Alpha,
        Channel::H,
        Channel::Flap,
        Channel::AccelH,
        Channel::AccelAlpha,
    ];

    /// The channel's name in a controller file.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Alpha => "alpha",
            Channel::H => "h",
            Channel::Flap => "flap",
            Channel::AccelH => "accel_h",
            Channel::AccelAlpha => "accel_alpha",
        }
    }
}

/// One sample of the measured channels, as the acquisition delivers it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measured {
    pub alpha_rad: f64,
    pub h_m: f64,
    pub flap_rad: f64,
    /// the gust sniffer's vane angle, where the rig has one
    pub sniffer_rad: Option<f64>,
    pub speed_m_s: f64,
    pub accel_h_m_s2: Option<f64>,
    pub accel_alpha_rad_s2: Option<f64>,
}

impl Measured {
    /// The value of a channel, `None` where the rig does not measure it.
    pub fn get(&self, channel: Channel) -> Option<f64> {
        match channel {
            Channel::Alpha => Some(self.alpha_rad),
            Channel::H => Some(self.h_m),
            Channel::Flap => Some(self.flap_rad),
            Channel::AccelH => self.accel_h_m_s2,
            Channel::AccelAlpha => self.accel_alpha_rad_s2,
        }
    }
}

/// A control law: a state machine stepped once per sample.
///
/// [`Loop`] calls [`Controller::demand`] with the sample, clamps the demand to the flap's
/// limits, then calls [`Controller::applied`] with the command really sent. Neither may
/// allocate.
pub trait Controller: Send {
    /// The flap demand (rad) for this sample; NaN where a channel the law needs is missing or
    /// not finite (the [`Loop`] then sends no new demand).
    fn demand(&mut self, measured: &Measured) -> f64;
    /// The command sent for this sample after the limits (rad).
    fn applied(&mut self, flap_rad: f64);
    /// Back to the state at arming: estimates, filters and delay lines cleared.
    fn reset(&mut self);
    /// The law's linear feedback part, for the closed-loop analysis ([`analysis`]); `None`
    /// for a law with no feedback (the feed-forward).
    fn linear(&self) -> Option<analysis::LinearLaw>;
    /// A short name for logs and screens.
    fn kind(&self) -> &'static str;
}

/// The flap's limits, applied once to the summed demand.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// largest deflection either side of centre, rad
    pub deflection_rad: f64,
    /// largest rate, rad/s
    pub rate_rad_s: f64,
}

impl Limits {
    pub fn validate(&self) -> Result<(), ControlError> {
        for (what, v) in [
            ("limits.deflection_rad", self.deflection_rad),
            ("limits.rate_rad_s", self.rate_rad_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::OutOfRange {
                    what: what.to_string(),
                    bound: "finite and > 0".to_string(),
                    got: v,
                });
            }
        }
        Ok(())
    }
}

/// What one step sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// the flap command sent (rad), within the limits
    pub flap_rad: f64,
    /// what the law asked for (rad); NaN where it could not say
    pub demand_rad: f64,
    /// the command differs from the demand: a limit (deflection or rate) held it
    pub saturated: bool,
    /// the law gave no finite demand (a channel missing or not finite): the command moved
    /// towards centre at the rate limit
    pub invalid: bool,
}

/// A law with the flap's limits: what the acquisition steps at the sample rate.
pub struct Loop {
    law: Box<dyn Controller>,
    limits: Limits,
    dt_s: f64,
    last_rad: f64,
}

impl Loop {
    /// The sample period the law was built for, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    pub fn new(law: Box<dyn Controller>, limits: Limits, dt_s: f64) -> Result<Loop, ControlError> {
        limits.validate()?;
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ControlError::OutOfRange {
                what: "sample period".to_string(),
                bound: "finite and > 0 s".to_string(),
                got: dt_s,
            });
        }
        Ok(Loop {
            law,
            limits,
            dt_s,
            last_rad: 0.0,
        })
    }

    /// One sample: the law's demand, clamped to the rate limit (from the last command) and
    /// to the deflection limit.
    pub fn step(&mut self, measured: &Measured) -> Command {
        let demand = self.law.demand(measured);
        let invalid = !demand.is_finite();
        let target = if invalid { 0.0 } else { demand };
        let max_step = self.limits.rate_rad_s * self.dt_s;
        let d = self.limits.deflection_rad;
        let stepped = target.clamp(self.last_rad - max_step, self.last_rad + max_step);
        let flap = stepped.clamp(-d, d);
        self.last_rad = flap;
        self.law.applied(flap);
        let saturated = !invalid && (flap - demand).abs() > 1e-12 * demand.abs().max(1.0);
        Command {
            flap_rad: flap,
            demand_rad: demand,
            saturated,
            invalid,
        }
    }

    /// Disarmed and armed again: the law's state cleared, the flap taken as centred.
    pub fn reset(&mut self) {
        self.law.reset();
        self.last_rad = 0.0;
    }

    pub fn law(&self) -> &dyn Controller {
        self.law.as_ref()
    }

    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// The last command sent (rad).
    pub fn last_command_rad(&self) -> f64 {
        self.last_rad
    }
}

/// Laws added: e.g. a feedback and the sniffer feed-forward. Every part is told the summed
/// command that was applied (the plant sees the sum).
pub struct Sum {
    parts: Vec<Box<dyn Controller>>,
}

impl Sum {
    pub fn new(parts: Vec<Box<dyn Controller>>) -> Result<Sum, ControlError> {
        let feedbacks = parts.iter().filter(|p| p.linear().is_some()).count();
        if parts.is_empty() || feedbacks > 1 {
            return Err(ControlError::DimensionMismatch {
                what: "the parts of a sum".to_string(),
                expected: "at least one part, at most one of them a feedback".to_string(),
                got: format!("{} parts, {feedbacks} feedbacks", parts.len()),
            });
        }
        Ok(Sum { parts })
    }
}

impl Controller for Sum {
    fn demand(&mut self, measured: &Measured) -> f64 {
        let mut total = 0.0;
        for p in &mut self.parts {
            total += p.demand(measured);
        }
        total
    }
    fn applied(&mut self, flap_rad: f64) {
        for p in &mut self.parts {
            p.applied(flap_rad);
        }
    }
    fn reset(&mut self) {
        for p in &mut self.parts {
            p.reset();
        }
    }
    fn linear(&self) -> Option<analysis::LinearLaw> {
        self.parts.iter().find_map(|p| p.linear())
    }
    fn kind(&self) -> &'static str {
        "sum"
    }
}

/// The channels a rate feedback or a design reads, checked for duplicates.
pub(crate) fn check_channels(channels: &[Channel]) -> Result<(), ControlError> {
    for (i, c) in channels.iter().enumerate() {
        if channels[..i].contains(c) {
            return Err(ControlError::DimensionMismatch {
                what: "channels".to_string(),
                expected: "each channel once".to_string(),
                got: format!("{} twice", c.name()),
            });
        }
    }
    Ok(())
}
