//! The sniffer feed-forward (the dissertation's Figure 4): the gust sniffer's vane angle,
//! ahead of the wing, to a flap demand through a gain, a first-order lead-lag
//! `(1 + lead s) / (1 + lag s)` (Tustin) and a pure delay of whole samples (the gust's travel
//! from the sniffer to the wing less the servo's lag, at the design speed):
//! `flap = gain * LL(sniffer[k - delay])`.

use super::analysis::LinearLaw;
use super::{ControlError, Controller, Measured};

/// The parameters of a [`SnifferFeedforward`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedforwardGains {
    /// rad of flap per rad of sniffer angle
    pub gain: f64,
    /// the pure delay, rounded to whole samples
    #[serde(default)]
    pub delay_s: f64,
    /// lead and lag time constants (0 and 0: no lead-lag)
    #[serde(default)]
    pub lead_s: f64,
    #[serde(default)]
    pub lag_s: f64,
}

/// The longest feed-forward delay accepted.
pub const MAX_DELAY_S: f64 = 1.0;

/// The sniffer feed-forward as a state machine.
#[derive(Debug, Clone)]
pub struct SnifferFeedforward {
    gains: FeedforwardGains,
    line: Vec<f64>,
    head: usize,
    // Tustin lead-lag: y = b0 x + b1 x' - a1 y'
    b0: f64,
    b1: f64,
    a1: f64,
    x_prev: f64,
    y_prev: f64,
}

impl SnifferFeedforward {
    pub fn new(gains: FeedforwardGains, dt_s: f64) -> Result<SnifferFeedforward, ControlError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ControlError::OutOfRange {
                what: "the sample period".to_string(),
                bound: "finite and > 0 s".to_string(),
                got: dt_s,
            });
        }
        if !gains.gain.is_finite() {
            return Err(ControlError::NotFinite {
                what: "feedforward.gain".to_string(),
            });
        }
        for (what, v, hi) in [
            ("feedforward.delay_s", gains.delay_s, MAX_DELAY_S),
            ("feedforward.lead_s", gains.lead_s, 10.0),
            ("feedforward.lag_s", gains.lag_s, 10.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(ControlError::OutOfRange {
                    what: what.to_string(),
                    bound: format!("between 0 and {hi} s"),
                    got: v,
                });
            }
        }
        let c = 2.0 / dt_s;
        let den = 1.0 + gains.lag_s * c;
        let samples = (gains.delay_s / dt_s).round() as usize;
        Ok(SnifferFeedforward {
            gains,
            line: vec![0.0; samples],
            head: 0,
            b0: (1.0 + gains.lead_s * c) / den,
            b1: (1.0 - gains.lead_s * c) / den,
            a1: (1.0 - gains.lag_s * c) / den,
            x_prev: 0.0,
            y_prev: 0.0,
        })
    }

    pub fn gains(&self) -> &FeedforwardGains {
        &self.gains
    }

    /// the delay in whole samples
    pub fn delay_samples(&self) -> usize {
        self.line.len()
    }

    /// The law's frequency response at `omega` (rad/s) with the sample period `dt_s`:
    /// `gain (b0 + b1 z^-1) / (1 + a1 z^-1) z^-delay`, `z = exp(i omega T)` (flap per sniffer
    /// angle, for the closed loop's gust response).
    pub fn frequency_response(&self, omega: f64, dt_s: f64) -> nalgebra::Complex<f64> {
        let zi = nalgebra::Complex::new(0.0, -omega * dt_s).exp();
        let ll = (zi * self.b1 + self.b0) / (zi * self.a1 + 1.0);
        ll * zi.powu(self.line.len() as u32) * self.gains.gain
    }
}

impl Controller for SnifferFeedforward {
    fn demand(&mut self, m: &Measured) -> f64 {
        let Some(s) = m.sniffer_rad.filter(|v| v.is_finite()) else {
            return f64::NAN;
        };
        let x = if self.line.is_empty() {
            s
        } else {
            let out = self.line[self.head];
            self.line[self.head] = s;
            self.head = (self.head + 1) % self.line.len();
            out
        };
        let y = self.b0 * x + self.b1 * self.x_prev - self.a1 * self.y_prev;
        self.x_prev = x;
        self.y_prev = y;
        self.gains.gain * y
    }

    fn applied(&mut self, _flap_rad: f64) {}

    fn reset(&mut self) {
        self.line.fill(0.0);
        self.head = 0;
        self.x_prev = 0.0;
        self.y_prev = 0.0;
    }

    fn linear(&self) -> Option<LinearLaw> {
        None
    }

    fn kind(&self) -> &'static str {
        "feedforward"
    }
}
