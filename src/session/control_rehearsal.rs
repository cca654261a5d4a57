//! A design rehearsed on the nonlinear simulator before it is armed on the rig: the
//! section-6.2 model with the cam and the Coulomb friction at the design speed, kicked to
//! [`REHEARSAL_H0_M`] of plunge and left [`REHEARSAL_OPEN_S`] to settle (into its LCO above
//! the onset), then the law armed for [`REHEARSAL_ARMED_S`], the command a sample after its
//! sample as on the rig. What the armed loop's safety ([`crate::session::arming`]) would do
//! with it is the point: a flap held at a limit for longer than
//! [`crate::session::arming::SATURATION_HOLD_S`] at a stretch disarms the live loop, so a law
//! that does so here is one the console will not keep armed in that condition.
//! `control design` prints the rehearsal, warns on it, and (for an LQR design) says which
//! command weight `r` would keep the saturation within the hold.

use super::closed_loop::{ClosedLoop, Measuring};
use super::control_analysis::ControlAnalysisError;
use crate::control::file::ControllerFile;
use crate::model::{AeroKind, AeroModel, ModelConfig, Profile};
use crate::session::arming::SATURATION_HOLD_S;
use crate::sim::{RigSim, SensorModel};

/// The rehearsal's kick, m of plunge.
pub const REHEARSAL_H0_M: f64 = 0.01;
/// Time left to settle before arming, s.
pub const REHEARSAL_OPEN_S: f64 = 8.0;
/// Time armed, s.
pub const REHEARSAL_ARMED_S: f64 = 6.0;

/// What the law did in the rehearsal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Rehearsal {
    pub speed_m_s: f64,
    pub h0_m: f64,
    /// Half the plunge's peak to peak over the 2 s before arming and the last 1 s armed, m.
    pub plunge_before_m: f64,
    pub plunge_after_m: f64,
    /// The longest stretch the command was held at a limit, and the time held in all, s.
    pub longest_saturation_s: f64,
    pub saturated_s: f64,
    pub flap_max_rad: f64,
    pub flap_rate_max_rad_s: f64,
    /// The simulated rig tripped (a stop hit) before the end.
    pub tripped: bool,
}

impl Rehearsal {
    /// The armed loop's safety would disarm it on saturation.
    pub fn disarms(&self) -> bool {
        self.longest_saturation_s > SATURATION_HOLD_S
    }

    /// The rehearsal in a sentence, with the verdict.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "rehearsal (section-6.2, cam, Coulomb) at {} m/s from a {:.0} mm kick: plunge \
             {:.2} mm before arming, {:.2} mm after {:.0} s armed; flap at most {:.2} deg, \
             {:.0} deg/s; at a limit {:.2} s in all, {:.2} s at a stretch",
            self.speed_m_s,
            self.h0_m * 1e3,
            self.plunge_before_m * 1e3,
            self.plunge_after_m * 1e3,
            REHEARSAL_ARMED_S,
            self.flap_max_rad.to_degrees(),
            self.flap_rate_max_rad_s.to_degrees(),
            self.saturated_s,
            self.longest_saturation_s
        );
        if self.tripped {
            s.push_str("; the simulated rig hit a stop");
        }
        if self.disarms() {
            s.push_str(&format!(
                ": the armed loop would disarm (saturation held beyond {SATURATION_HOLD_S} s)"
            ));
        }
        s
    }
}

/// Rehearses `file` on `profile`'s nonlinear simulator at `speed_m_s`.
pub fn rehearse(
    profile: &Profile,
    file: &ControllerFile,
    speed_m_s: f64,
) -> Result<Rehearsal, ControlAnalysisError> {
    let bad = |e: String| ControlAnalysisError::Invalid(format!("the rehearsal: {e}"));
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let mut rig = RigSim::new(profile, model);
    rig.set_speed(speed_m_s).map_err(|e| bad(e.to_string()))?;
    rig.set_state(REHEARSAL_H0_M, 0.0, 0.0, 0.0)
        .map_err(|e| bad(e.to_string()))?;
    let mut sensors = SensorModel::new(profile);
    let dt = 1.0 / profile.rig.sample_rate_hz;
    let lp = file.build_loop()?;
    let mut cl = ClosedLoop::new(lp, Measuring::from_profile(profile), REHEARSAL_OPEN_S, dt);
    let end_s = REHEARSAL_OPEN_S + REHEARSAL_ARMED_S;
    let n = (end_s / dt).round() as usize;
    let (mut before, mut after) = (Span::default(), Span::default());
    let (mut run, mut longest) = (0.0f64, 0.0f64);
    let mut truth = rig.truth();
    let mut tripped = false;
    for k in 0..=n {
        if k > 0 {
            truth = rig.advance();
        }
        let (_, c) = cl.sim_step(&mut rig, &mut sensors, &truth);
        let t = truth.t_s;
        if (REHEARSAL_OPEN_S - 2.0..REHEARSAL_OPEN_S).contains(&t) {
            before.push(truth.h_m);
        }
        if t >= end_s - 1.0 {
            after.push(truth.h_m);
        }
        if let Some(c) = c {
            if c.saturated {
                run += dt;
                longest = longest.max(run);
            } else {
                run = 0.0;
            }
        }
        if rig.trips() > 0 {
            tripped = true;
            break;
        }
    }
    let f = cl.figures();
    Ok(Rehearsal {
        speed_m_s,
        h0_m: REHEARSAL_H0_M,
        plunge_before_m: before.half(),
        plunge_after_m: after.half(),
        longest_saturation_s: longest,
        saturated_s: f.saturated_s,
        flap_max_rad: f.flap_max_rad,
        flap_rate_max_rad_s: f.flap_rate_max_rad_s,
        tripped,
    })
}

/// The range of a signal over a window.
#[derive(Default)]
struct Span {
    lo: Option<f64>,
    hi: Option<f64>,
}

impl Span {
    fn push(&mut self, x: f64) {
        self.lo = Some(self.lo.map_or(x, |l| l.min(x)));
        self.hi = Some(self.hi.map_or(x, |h| h.max(x)));
    }

    /// Half the peak to peak; NaN for an empty window (a run that stopped before it).
    fn half(&self) -> f64 {
        match (self.lo, self.hi) {
            (Some(l), Some(h)) => 0.5 * (h - l),
            _ => f64::NAN,
        }
    }
}
