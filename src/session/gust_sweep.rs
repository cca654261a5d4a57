//! The gust response sweep (issue 11; the dissertation's Fig 46): at one tunnel speed, stepped
//! harmonic gusts over a list of frequencies; at each, the steady response per unit gust angle
//! measured, and from the gust lift a second-order gust-to-lift transfer function fitted in the
//! form of eq 87.
//!
//! [`GustSweep`] is a state machine like `session::sweep`: fed with samples
//! ([`GustSweep::push`]), it asks for controls ([`GustSweep::controls_due`], confirmed with
//! [`GustSweep::controls_applied`]; [`service`] does both on an [`Acquisition`]) and emits JSON
//! messages for the recording's `/gust_sweep` topic ([`GustSweep::take_messages`]; kinds `plan`,
//! `point_started`, `window`, `point`, `operator`, `confirmed`, `transfer_fit`, `finished`,
//! `failed`). [`Drive::Automatic`] (the simulator, a rig whose device takes `tunnel-speed`): the
//! sweep sets the speed and the PPDS gust itself; [`Drive::Guided`]: it asks the operator to
//! (its [`GustSweep::prompt`]) and goes on when told ([`GustSweep::confirm`]). On the rig the
//! locks are the operator's either way ([`GustSweep::with_drive`]): asked for, and done when
//! confirmed or when the device's status shows them ([`GustSweep::status_locks`]).
//! A point goes through [`Phase`]s:
//!
//! 1. [`Phase::Flow`] (first point only): the speed is set and the flow given `plan.flow_s`;
//! 2. [`Phase::Free`]: both axes free, the gust generator on at the point's frequency and
//!    amplitude. The samples are cut into windows of `plan.window_cycles` whole gust periods;
//!    in each, the first harmonics (least squares `c + p sin + q cos` at the gust frequency,
//!    `analysis::gust::fit_harmonic`) of the gust angle (the sniffer, converted with the
//!    profile's sniffer calibration), the plunge, the pitch and the balance's `F_y`. **Steady**
//!    means: the plunge and the pitch per gust angle (complex, so amplitude and phase) of a
//!    window differ from the previous window's by at most `plan.tolerance` of their size, or by
//!    no more than the noise explains (three sigma of the difference of two windows' phasors,
//!    from the fits' residuals: with the encoders' quantisation alone, the tolerance rules). The
//!    point is logged from that last window; after `plan.time_limit_s` without it, from the last
//!    window, marked not steady. [`GustSweep::waiting_for`] says how far it is;
//! 3. [`Phase::Locked`] (with `plan.locked_lift`): both axes locked where they are, the gust on:
//!    the gust lift on a still wing, `L = -F_y`, steady in the same sense (its window-to-window
//!    change within the tolerance). This is what eq 87 describes (lift of the gust alone); the
//!    free wing's lift also carries the lift of its motion.
//!
//! The free wing's aerodynamic lift is the balance's `F_y` without the wing's inertia (see
//! `sim::channels`: `F_y = -L - m_w (hdd + x_w add)` hands off): `L = -F_y - m_w (hdd + x_w
//! add)`, with the accelerations of the first harmonics taken from the encoders' (`-omega^2`
//! times the plunge and pitch phasors; the encoders carry no noise).
//!
//! When every frequency is done the gust is switched off, the axes released, and
//! [`GustSweep::transfer`] fits `(n1 p + n0)/(p^2 + d1 p + d0)` to the locked gust lift per degree
//! (scaled to eq 87's 10 m/s by the dynamic pressure, against the reduced frequency
//! `k = omega b / U`) by Levy's least squares (`analysis::gust::fit_lift_transfer`).

use crate::analysis::gust::{
    self as ag, LiftTransfer, LinearResponse, fit_harmonic, fit_lift_transfer,
};
use crate::model::gust::GustModel;
use crate::model::{AeroModel, ModelConfig, Profile, System};
use crate::session::procedure;
use crate::session::{Acquisition, Control, HarmonicGust, Remote};
use crate::sim::sensors::SNIFFER_LINEAR_RAD;
use crate::sim::{Channel, Sample};
use nalgebra::Complex;
use serde::Serialize;
use serde_json::{Value, json};
use std::f64::consts::TAU;
use std::fmt::Write as _;

pub use crate::record::GUST_SWEEP_TOPIC;

/// Default gust frequencies, Hz (Fig 46).
pub const DEFAULT_FREQS: &str = "1.5:4.5:0.5";
/// Default gust amplitude, deg.
pub const DEFAULT_AMP_DEG: f64 = 0.5;
/// Default window, whole gust periods.
pub const DEFAULT_WINDOW_CYCLES: usize = 10;
/// Default steadiness tolerance (relative change of the per-gust plunge and pitch between
/// successive windows).
pub const DEFAULT_TOLERANCE: f64 = 0.005;
/// Default time limit of one frequency's wait for the steady response, s.
pub const DEFAULT_TIME_LIMIT_S: f64 = 120.0;
/// Default wait for the flow after the speed is set, s.
pub const DEFAULT_FLOW_S: f64 = 2.0;

/// What the sweep does.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct GustPlan {
    pub speed_m_s: f64,
    pub freqs_hz: Vec<f64>,
    /// Gust amplitude asked of the generator, rad.
    pub amp_rad: f64,
    pub window_cycles: usize,
    pub tolerance: f64,
    pub time_limit_s: f64,
    pub flow_s: f64,
    /// Measure the gust lift on the locked wing after the free response (for the transfer
    /// function fit).
    pub locked_lift: bool,
}

impl GustPlan {
    pub fn new(speed_m_s: f64, freqs_hz: Vec<f64>, amp_rad: f64) -> GustPlan {
        GustPlan {
            speed_m_s,
            freqs_hz,
            amp_rad,
            window_cycles: DEFAULT_WINDOW_CYCLES,
            tolerance: DEFAULT_TOLERANCE,
            time_limit_s: DEFAULT_TIME_LIMIT_S,
            flow_s: DEFAULT_FLOW_S,
            locked_lift: true,
        }
    }

    /// Checks the plan: `Err((what, message))`, `what` the plan's field (`speed`, `freqs`,
    /// `amp`, `window_cycles`, `tolerance`, `time_limit`).
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.speed_m_s.is_finite() && self.speed_m_s > 0.0) {
            return Err((
                "speed",
                format!(
                    "a gust needs the wind on: expected a positive speed in m/s, got {}",
                    self.speed_m_s
                ),
            ));
        }
        if self.freqs_hz.is_empty() {
            return Err(("freqs", "no gust frequencies".into()));
        }
        if let Some(f) = self
            .freqs_hz
            .iter()
            .find(|f| !(f.is_finite() && **f > 0.0 && **f <= 10.0))
        {
            return Err((
                "freqs",
                format!("gust frequencies must be within 0-10 Hz (the PPDS vane), got {f} Hz"),
            ));
        }
        if !(self.amp_rad.is_finite() && self.amp_rad > 0.0 && self.amp_rad <= SNIFFER_LINEAR_RAD) {
            return Err((
                "amp",
                format!(
                    "expected a gust amplitude above 0 and within the sniffer's linear range \
                     ({} deg), got {} deg",
                    SNIFFER_LINEAR_RAD.to_degrees(),
                    self.amp_rad.to_degrees()
                ),
            ));
        }
        if self.window_cycles < 2 {
            return Err(("window_cycles", "at least 2 gust periods a window".into()));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err((
                "tolerance",
                format!(
                    "expected a fraction between 0 and 1, got {}",
                    self.tolerance
                ),
            ));
        }
        if !(self.time_limit_s.is_finite() && self.time_limit_s > 0.0) {
            return Err((
                "time_limit",
                format!("expected a positive time in s, got {}", self.time_limit_s),
            ));
        }
        Ok(())
    }
}

/// How the sweep is driven: automatic (the source takes the tunnel speed and the gust
/// generator's commands: the simulator, a rig whose device takes `tunnel-speed`) or guided (the
/// operator sets the speed and the PPDS as prompted and confirms with [`GustSweep::confirm`]).
/// The locks are the source's where it takes them (the simulator) and the operator's on the
/// rig ([`GustSweep::with_drive`]'s `hand_locks`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drive {
    Automatic,
    Guided,
}

impl Drive {
    /// Automatic where the source sets the tunnel speed (the PPDS commands always go out on
    /// the link: the device's acks say if the gust generator did not take them), else guided.
    pub fn for_remote(remote: Remote) -> Drive {
        if remote.speed {
            Drive::Automatic
        } else {
            Drive::Guided
        }
    }

    /// What an automatic sweep needs that `remote` lacks, as the rig's commands and status
    /// bits (empty: it can run automatically).
    pub fn missing(remote: Remote) -> Vec<&'static str> {
        let mut v = remote.missing();
        v.retain(|m| m.starts_with("tunnel-speed"));
        v
    }

    pub fn name(self) -> &'static str {
        match self {
            Drive::Automatic => "automatic",
            Drive::Guided => "guided",
        }
    }
}

/// Something the operator does by hand before a phase can go on (guided, or the locks on the
/// rig).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HandStep {
    /// Set the tunnel speed, m/s.
    Speed(f64),
    /// Set the PPDS to a harmonic gust and switch it on, or switch it off.
    Gust(Option<HarmonicGust>),
    /// Lock (true) or release both axes.
    Locks(bool),
}

impl HandStep {
    pub fn text(&self) -> String {
        match self {
            HandStep::Speed(u) => format!("set the tunnel speed to {u:.2} m/s"),
            HandStep::Gust(Some(g)) => format!(
                "set the PPDS to {:.3} Hz, {:.2} deg and switch the gust on",
                g.freq_hz,
                g.amp_rad.to_degrees()
            ),
            HandStep::Gust(None) => "switch the PPDS gust off".into(),
            HandStep::Locks(true) => "lock the plunge and the pitch".into(),
            HandStep::Locks(false) => "release the plunge and pitch locks".into(),
        }
    }
}

/// Where the sweep is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// The speed set, waiting for the flow.
    Flow,
    /// The gust on, the wing free: waiting for the steady response.
    Free,
    /// The gust on, the wing locked: waiting for the steady gust lift.
    Locked,
    /// The gust switched off and the wing released.
    Ending,
    Finished,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Flow => "flow",
            Phase::Free => "free",
            Phase::Locked => "locked",
            Phase::Ending => "ending",
            Phase::Finished => "finished",
        }
    }
}

/// One logged frequency. Amplitudes per radian of the measured gust angle; phases are leads on
/// the gust angle, deg.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct GustPoint {
    pub index: usize,
    pub frequency_hz: f64,
    /// The gust angle's first-harmonic amplitude as the sniffer measured it, rad.
    pub gust_amplitude_rad: f64,
    pub plunge_per_gust_m_per_rad: f64,
    pub plunge_phase_deg: f64,
    pub pitch_per_gust_rad_per_rad: f64,
    pub pitch_phase_deg: f64,
    /// Aerodynamic lift on the free wing (up positive; balance without the wing's inertia).
    pub lift_per_gust_n_per_rad: f64,
    pub lift_phase_deg: f64,
    /// The balance's `F_y` as read (down positive, inertia included).
    pub balance_fy_per_gust_n_per_rad: f64,
    pub balance_fy_phase_deg: f64,
    /// The steadiness test passed (else logged at the time limit).
    pub steady: bool,
    /// From the gust's start to the end of the window logged, s.
    pub settle_time_s: f64,
    /// The window logged, s (sample time).
    pub t_start_s: f64,
    pub t_end_s: f64,
    /// Gust lift on the locked wing (`-F_y`), when measured.
    pub gust_lift_per_gust_n_per_rad: Option<f64>,
    pub gust_lift_phase_deg: Option<f64>,
    pub gust_lift_steady: Option<bool>,
    pub gust_lift_t_start_s: Option<f64>,
    pub gust_lift_t_end_s: Option<f64>,
}

impl GustPoint {
    pub fn plunge(&self) -> Complex<f64> {
        Complex::from_polar(
            self.plunge_per_gust_m_per_rad,
            self.plunge_phase_deg.to_radians(),
        )
    }
    pub fn pitch(&self) -> Complex<f64> {
        Complex::from_polar(
            self.pitch_per_gust_rad_per_rad,
            self.pitch_phase_deg.to_radians(),
        )
    }
    pub fn gust_lift(&self) -> Option<Complex<f64>> {
        Some(Complex::from_polar(
            self.gust_lift_per_gust_n_per_rad?,
            self.gust_lift_phase_deg?.to_radians(),
        ))
    }
}

/// The fitted transfer function beside eq 87 and Kussner's (same form, N/deg at 10 m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TransferReport {
    pub fitted: LiftTransfer,
    pub eq87: LiftTransfer,
    pub kussner: LiftTransfer,
    /// Points fitted, and their reduced frequencies' range.
    pub points: usize,
    pub k_min: f64,
    pub k_max: f64,
    /// RMS of the fit's misfit relative to the RMS of the data.
    pub relative_rms_misfit: f64,
}

impl TransferReport {
    /// How far `reference` lies from the fitted function over the fitted reduced frequencies:
    /// the RMS of `|G_fit - G_ref|` relative to the RMS of `|G_ref|` on 41 points from `k_min`
    /// to `k_max`.
    pub fn distance(&self, reference: &LiftTransfer) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..=40 {
            let k = self.k_min + (self.k_max - self.k_min) * i as f64 / 40.0;
            let r = reference.at(k);
            num += (self.fitted.at(k) - r).norm_sqr();
            den += r.norm_sqr();
        }
        if den > 0.0 {
            (num / den).sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// One line saying how the fitted function compares with eq 87 and Kussner's: how far
    /// apart ([`TransferReport::distance`]), the ratio of the steady gains, and which is nearer.
    pub fn comparison(&self) -> String {
        let (e, k) = (self.distance(&self.eq87), self.distance(&self.kussner));
        let g = self.fitted.steady_gain();
        let pct = |x: f64| {
            if x < 0.1 {
                format!("{:.1} %", x * 100.0)
            } else {
                format!("{:.0} %", x * 100.0)
            }
        };
        format!(
            "fit vs eq 87 {}, G(0) x{:.2}; vs Kussner {}, G(0) x{:.2}: nearer {}",
            pct(e),
            g / self.eq87.steady_gain(),
            pct(k),
            g / self.kussner.steady_gain(),
            if e <= k { "eq 87" } else { "Kussner" }
        )
    }
}

/// First harmonics of one window (phasors `p + i q`).
#[derive(Debug, Clone, Copy)]
struct WindowFit {
    gust: Complex<f64>,
    h: Complex<f64>,
    a: Complex<f64>,
    fy: Complex<f64>,
    t0: f64,
    t1: f64,
    /// The relative change between windows that noise alone explains (3 sigma).
    noise_floor: f64,
}

impl WindowFit {
    fn per_gust(&self, z: Complex<f64>) -> Complex<f64> {
        z / self.gust
    }
}

#[derive(Debug, Default)]
struct Window {
    t: Vec<f64>,
    g: Vec<f64>,
    h: Vec<f64>,
    a: Vec<f64>,
    fy: Vec<f64>,
}

impl Window {
    fn clear(&mut self) {
        self.t.clear();
        self.g.clear();
        self.h.clear();
        self.a.clear();
        self.fy.clear();
    }
}

/// The gust response sweep (see the module documentation).
pub struct GustSweep {
    plan: GustPlan,
    drive: Drive,
    /// The locks are worked by hand (the rig): the sweep asks for them.
    hand_locks: bool,
    /// The operator's steps of this phase are asked for and not yet confirmed.
    hand_pending: bool,
    /// The plan locked the wing (by hand) and has not released it yet.
    hand_locked: bool,
    rate_hz: f64,
    sniffer_offset_v: f64,
    sniffer_v_per_rad: f64,
    m_w: f64,
    x_w: f64,
    semichord_m: f64,
    q_deg: f64,
    phase: Phase,
    index: usize,
    applied: bool,
    t_s: f64,
    /// When the current phase's controls were applied.
    t_phase: f64,
    win: Window,
    prev: Option<WindowFit>,
    last: Option<WindowFit>,
    last_change: Option<f64>,
    windows: usize,
    free: Option<(WindowFit, bool, f64)>,
    points: Vec<GustPoint>,
    transfer: Option<TransferReport>,
    failed: Option<String>,
    messages: Vec<Value>,
}

impl GustSweep {
    /// A sweep of `plan` (checked with [`GustPlan::validate`]) against `profile` (sniffer
    /// calibration, wing mass, semichord) at `sample_rate_hz`.
    pub fn new(plan: GustPlan, profile: &Profile, sample_rate_hz: f64) -> GustSweep {
        GustSweep::with_drive(plan, profile, sample_rate_hz, Drive::Automatic, false)
    }

    /// A sweep `drive`n so, the locks worked by hand when `hand_locks` (the rig: the link
    /// takes no lock command; the sweep asks for them and goes on when the operator confirms
    /// or the source's status shows them, [`GustSweep::status_locks`]).
    pub fn with_drive(
        plan: GustPlan,
        profile: &Profile,
        sample_rate_hz: f64,
        drive: Drive,
        hand_locks: bool,
    ) -> GustSweep {
        let mut s = GustSweep {
            drive,
            hand_locks,
            hand_pending: false,
            hand_locked: false,
            rate_hz: sample_rate_hz,
            sniffer_offset_v: profile.sensors.sniffer_offset_v,
            sniffer_v_per_rad: profile.sensors.sniffer_v_per_rad,
            m_w: profile.inertia.m_w_kg,
            x_w: profile.inertia.x_w_m,
            semichord_m: profile.geometry.semichord_m,
            q_deg: ag::quasi_steady_lift_per_deg(profile),
            phase: Phase::Flow,
            index: 0,
            applied: false,
            t_s: 0.0,
            t_phase: 0.0,
            win: Window::default(),
            prev: None,
            last: None,
            last_change: None,
            windows: 0,
            free: None,
            points: Vec::new(),
            transfer: None,
            failed: None,
            messages: Vec::new(),
            plan,
        };
        let plan = serde_json::to_value(&s.plan).expect("the plan serialises");
        s.say(
            "plan",
            json!({ "plan": plan, "drive": drive, "hand_locks": hand_locks,
                    "sample_rate_hz": sample_rate_hz }),
        );
        s
    }

    pub fn plan(&self) -> &GustPlan {
        &self.plan
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn drive(&self) -> Drive {
        self.drive
    }
    /// The operator's steps asked for and not yet confirmed ([`GustSweep::confirm`]).
    pub fn hand_pending(&self) -> Option<Vec<HandStep>> {
        self.hand_pending.then(|| self.hand_steps())
    }
    pub fn points(&self) -> &[GustPoint] {
        &self.points
    }
    pub fn transfer(&self) -> Option<&TransferReport> {
        self.transfer.as_ref()
    }
    /// Why the sweep stopped before its end (a trip, a refused control), if it did.
    pub fn failed(&self) -> Option<&str> {
        self.failed.as_deref()
    }
    /// The frequency being measured, Hz.
    pub fn current_hz(&self) -> Option<f64> {
        match self.phase {
            Phase::Free | Phase::Locked => Some(self.plan.freqs_hz[self.index]),
            _ => None,
        }
    }

    /// The messages for the recording's `/gust_sweep` topic since the last call.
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

    /// The controls the current phase needs from the source (once; none once applied; those
    /// the operator does are [`GustSweep::hand_steps`]).
    pub fn controls_due(&self) -> Vec<Control> {
        if self.applied {
            return Vec::new();
        }
        let auto = self.drive == Drive::Automatic;
        let lock = |locked| {
            if self.hand_locks {
                Vec::new()
            } else {
                vec![
                    Control::Lock {
                        axis: crate::model::Axis::Plunge,
                        locked,
                    },
                    Control::Lock {
                        axis: crate::model::Axis::Pitch,
                        locked,
                    },
                ]
            }
        };
        let mut v = Vec::new();
        match self.phase {
            Phase::Flow if auto => v.push(Control::SetSpeed(self.plan.speed_m_s)),
            Phase::Flow => {}
            Phase::Free => {
                v.extend(lock(false));
                if auto {
                    v.push(Control::Gust(Some(self.gust_now())));
                }
            }
            Phase::Locked => v.extend(lock(true)),
            Phase::Ending => {
                if auto {
                    v.push(Control::Gust(None));
                }
                v.extend(lock(false));
            }
            Phase::Finished => {}
        }
        v
    }

    fn gust_now(&self) -> HarmonicGust {
        HarmonicGust {
            freq_hz: self.plan.freqs_hz[self.index.min(self.plan.freqs_hz.len() - 1)],
            amp_rad: self.plan.amp_rad,
        }
    }

    /// The current phase's controls are not yet carried out ([`service`] applies
    /// [`GustSweep::controls_due`], possibly none, and confirms with
    /// [`GustSweep::controls_applied`]).
    pub fn controls_pending(&self) -> bool {
        !self.applied && self.phase != Phase::Finished
    }

    /// What the operator does by hand for the current phase (guided: the speed and the PPDS;
    /// with the locks by hand: locking and releasing the wing).
    pub fn hand_steps(&self) -> Vec<HandStep> {
        let guided = self.drive == Drive::Guided;
        let mut v = Vec::new();
        match self.phase {
            Phase::Flow if guided => v.push(HandStep::Speed(self.plan.speed_m_s)),
            Phase::Free => {
                if self.hand_locks && self.hand_locked {
                    v.push(HandStep::Locks(false));
                }
                if guided {
                    v.push(HandStep::Gust(Some(self.gust_now())));
                }
            }
            Phase::Locked if self.hand_locks => v.push(HandStep::Locks(true)),
            Phase::Ending => {
                if guided {
                    v.push(HandStep::Gust(None));
                }
                if self.hand_locks && self.hand_locked {
                    v.push(HandStep::Locks(false));
                }
            }
            _ => {}
        }
        v
    }

    /// The source carried out [`GustSweep::controls_due`] (at the latest sample time); the
    /// phase begins, or waits for the operator's steps ([`GustSweep::confirm`]).
    pub fn controls_applied(&mut self) {
        if self.applied {
            return;
        }
        self.applied = true;
        let hand = self.hand_steps();
        if hand.is_empty() {
            self.begin_phase();
        } else {
            self.hand_pending = true;
            let steps: Vec<String> = hand.iter().map(HandStep::text).collect();
            self.say(
                "operator",
                json!({ "phase": self.phase.name(), "index": self.index, "asked": steps }),
            );
        }
    }

    /// The operator says the steps asked for are done (Enter): the phase begins.
    pub fn confirm(&mut self) -> Result<(), String> {
        if !self.hand_pending {
            return Err(match self.phase {
                Phase::Finished => "the gust sweep is finished".into(),
                _ => "nothing asked of the operator now: the sweep goes on by itself".into(),
            });
        }
        self.hand_pending = false;
        self.say(
            "confirmed",
            json!({ "phase": self.phase.name(), "index": self.index }),
        );
        self.begin_phase();
        Ok(())
    }

    /// The source's lock status (the rig's status frame): when the only steps asked for are
    /// the locks and the status shows them done, the phase goes on without the operator's
    /// Enter.
    pub fn status_locks(&mut self, plunge_locked: bool, pitch_locked: bool) {
        if !self.hand_pending {
            return;
        }
        let hand = self.hand_steps();
        let all_locks = !hand.is_empty()
            && hand.iter().all(
                |h| matches!(h, HandStep::Locks(l) if *l == plunge_locked && *l == pitch_locked),
            );
        if all_locks {
            let _ = self.confirm();
        }
    }

    fn begin_phase(&mut self) {
        if self.hand_locks {
            match self.phase {
                Phase::Locked => self.hand_locked = true,
                Phase::Free | Phase::Ending => self.hand_locked = false,
                _ => {}
            }
        }
        self.t_phase = self.t_s;
        self.win.clear();
        self.prev = None;
        self.last = None;
        self.last_change = None;
        self.windows = 0;
        if self.phase == Phase::Ending {
            self.finish();
        }
    }

    /// What the sweep is doing, in a few words.
    pub fn prompt(&self) -> Option<String> {
        if self.hand_pending {
            let steps: Vec<String> = self.hand_steps().iter().map(HandStep::text).collect();
            return Some(format!("{}; Enter when done", steps.join(", then ")));
        }
        let f = self.plan.freqs_hz.get(self.index).copied().unwrap_or(0.0);
        let amp = self.plan.amp_rad.to_degrees();
        Some(match self.phase {
            Phase::Flow => format!("tunnel set to {:.2} m/s", self.plan.speed_m_s),
            Phase::Free => format!("gust generator on: {f:.3} Hz, {amp:.2} deg; wing free"),
            Phase::Locked => format!("gust generator on: {f:.3} Hz, {amp:.2} deg; wing locked"),
            Phase::Ending => "gust generator off, wing released".into(),
            Phase::Finished => return None,
        })
    }

    /// What the sweep waits for now, and how far it is.
    pub fn waiting_for(&self) -> String {
        if self.hand_pending {
            let steps: Vec<String> = self.hand_steps().iter().map(HandStep::text).collect();
            return format!("the operator to {} (Enter when done)", steps.join(" and "));
        }
        let tol = self.plan.tolerance * 100.0;
        let since = self.t_s - self.t_phase;
        let change = self
            .last_change
            .map(|c| format!("last change {:.2} %", c * 100.0))
            .unwrap_or_else(|| "no window compared yet".into());
        match self.phase {
            Phase::Flow => format!(
                "the flow at {:.2} m/s: {:.1} of {:.1} s",
                self.plan.speed_m_s, since, self.plan.flow_s
            ),
            Phase::Free | Phase::Locked => {
                let f = self.plan.freqs_hz[self.index];
                let what = if self.phase == Phase::Free {
                    "the plunge and pitch per gust angle"
                } else {
                    "the locked wing's gust lift per gust angle"
                };
                format!(
                    "{f:.3} Hz ({} of {}): the steady response: {what} to agree within {tol} % \
                     over two successive windows of {} gust periods ({change}; {since:.1} s of \
                     {} s)",
                    self.index + 1,
                    self.plan.freqs_hz.len(),
                    self.plan.window_cycles,
                    self.plan.time_limit_s
                )
            }
            Phase::Ending => "the gust generator off and the wing released".into(),
            Phase::Finished => "nothing: finished".into(),
        }
    }

    /// The sniffer's gust angle, rad (its linear calibration).
    pub fn sniffer_rad(&self, volts: f64) -> f64 {
        (volts - self.sniffer_offset_v) / self.sniffer_v_per_rad
    }

    /// Takes one sample.
    pub fn push(&mut self, s: &Sample) {
        self.t_s = s.t_s;
        if !self.applied || self.hand_pending {
            return;
        }
        match self.phase {
            Phase::Flow => {
                if self.t_s - self.t_phase >= self.plan.flow_s {
                    self.start_frequency();
                }
            }
            Phase::Free | Phase::Locked => {
                let g = self.sniffer_rad(s.get(Channel::Sniffer));
                let w = &mut self.win;
                w.t.push(s.t_s);
                w.g.push(g);
                w.h.push(s.get(Channel::Plunge));
                w.a.push(s.get(Channel::Pitch));
                w.fy.push(s.get(Channel::BalanceFy));
                let f = self.plan.freqs_hz[self.index];
                let n = (self.plan.window_cycles as f64 / f * self.rate_hz).round() as usize;
                if self.win.t.len() >= n.max(8) {
                    self.close_window(f);
                }
            }
            Phase::Ending | Phase::Finished => {}
        }
    }

    /// An alarm from the source (the simulated rig tripped): the sweep stops.
    pub fn alarm(&mut self, message: &str) {
        if self.phase == Phase::Finished {
            return;
        }
        self.fail(format!("the source raised an alarm: {message}"));
    }

    /// Ends the sweep before its end (the controls to stop the gust are not sent).
    pub fn fail(&mut self, reason: String) {
        self.failed = Some(reason.clone());
        self.phase = Phase::Finished;
        self.say(
            "failed",
            json!({ "reason": reason, "points": self.points.len() }),
        );
    }

    fn start_frequency(&mut self) {
        self.phase = Phase::Free;
        self.applied = false;
        self.free = None;
        let f = self.plan.freqs_hz[self.index];
        self.say(
            "point_started",
            json!({ "index": self.index, "frequency_hz": f,
                    "amplitude_rad": self.plan.amp_rad }),
        );
    }

    fn close_window(&mut self, f: f64) {
        let w = TAU * f;
        // First harmonic and the residual's RMS (the noise the fit sees).
        let ph = |y: &[f64], t: &[f64]| {
            let (c, p, q) = fit_harmonic(t, y, w);
            let ss: f64 = t
                .iter()
                .zip(y)
                .map(|(&ti, &yi)| {
                    let (sn, cs) = (w * ti).sin_cos();
                    (yi - c - p * sn - q * cs).powi(2)
                })
                .sum();
            (Complex::new(p, q), (ss / t.len() as f64).sqrt())
        };
        let t = &self.win.t;
        let n = t.len() as f64;
        let (gust, ng) = ph(&self.win.g, t);
        let (h, nh) = ph(&self.win.h, t);
        let (a, na) = ph(&self.win.a, t);
        let (fy, nf) = ph(&self.win.fy, t);
        // The relative change two windows' phasors show from noise alone, three sigma: each
        // component of a phasor fitted to N samples of noise sigma has sigma*sqrt(2/N).
        let floor = |z: Complex<f64>, sigma: f64| {
            if z.norm() > 0.0 {
                3.0 * 2.0 * sigma / (n.sqrt() * z.norm())
            } else {
                f64::INFINITY
            }
        };
        let fg = floor(gust, ng);
        let fit = WindowFit {
            gust,
            h,
            a,
            fy,
            t0: t[0],
            t1: t[t.len() - 1],
            noise_floor: match self.phase {
                Phase::Free => floor(h, nh).hypot(fg).max(floor(a, na).hypot(fg)),
                _ => floor(fy, nf).hypot(fg),
            },
        };
        self.win.clear();
        self.windows += 1;
        let rel = |x: Complex<f64>, y: Complex<f64>| {
            let s = x.norm().max(y.norm());
            if s > 0.0 { (x - y).norm() / s } else { 0.0 }
        };
        let change = self.prev.map(|p| match self.phase {
            Phase::Free => rel(fit.per_gust(fit.h), p.per_gust(p.h))
                .max(rel(fit.per_gust(fit.a), p.per_gust(p.a))),
            _ => rel(fit.per_gust(fit.fy), p.per_gust(p.fy)),
        });
        self.last_change = change;
        self.prev = Some(fit);
        self.last = Some(fit);
        self.say(
            "window",
            json!({ "index": self.index, "phase": self.phase.name(), "window": self.windows,
                    "t_start_s": fit.t0, "t_end_s": fit.t1,
                    "gust_amplitude_rad": fit.gust.norm(), "change": change,
                    "noise_floor": fit.noise_floor }),
        );
        let steady = change.is_some_and(|c| c <= self.plan.tolerance.max(fit.noise_floor));
        let timed_out = fit.t1 - self.t_phase >= self.plan.time_limit_s;
        if !(steady || timed_out) {
            return;
        }
        let settle = fit.t1 - self.t_phase;
        match self.phase {
            Phase::Free => {
                self.free = Some((fit, steady, settle));
                if self.plan.locked_lift {
                    self.phase = Phase::Locked;
                    self.applied = false;
                } else {
                    self.log_point(None);
                }
            }
            Phase::Locked => self.log_point(Some((fit, steady))),
            _ => {}
        }
    }

    fn log_point(&mut self, locked: Option<(WindowFit, bool)>) {
        let (fit, steady, settle) = self.free.take().expect("the free response was fitted");
        let f = self.plan.freqs_hz[self.index];
        let w2 = (TAU * f).powi(2);
        // L = -F_y - m_w (hdd + x_w add), the accelerations -omega^2 times the encoders'.
        let lift = -fit.fy + (fit.h + fit.a * self.x_w) * (self.m_w * w2);
        let (h, a, l, fy) = (
            ag::polar(fit.per_gust(fit.h)),
            ag::polar(fit.per_gust(fit.a)),
            ag::polar(fit.per_gust(lift)),
            ag::polar(fit.per_gust(fit.fy)),
        );
        let gl = locked.map(|(lf, s)| (ag::polar(lf.per_gust(-lf.fy)), s, lf));
        let p = GustPoint {
            index: self.index,
            frequency_hz: f,
            gust_amplitude_rad: fit.gust.norm(),
            plunge_per_gust_m_per_rad: h.amplitude,
            plunge_phase_deg: h.phase_deg,
            pitch_per_gust_rad_per_rad: a.amplitude,
            pitch_phase_deg: a.phase_deg,
            lift_per_gust_n_per_rad: l.amplitude,
            lift_phase_deg: l.phase_deg,
            balance_fy_per_gust_n_per_rad: fy.amplitude,
            balance_fy_phase_deg: fy.phase_deg,
            steady,
            settle_time_s: settle,
            t_start_s: fit.t0,
            t_end_s: fit.t1,
            gust_lift_per_gust_n_per_rad: gl.map(|g| g.0.amplitude),
            gust_lift_phase_deg: gl.map(|g| g.0.phase_deg),
            gust_lift_steady: gl.map(|g| g.1),
            gust_lift_t_start_s: gl.map(|g| g.2.t0),
            gust_lift_t_end_s: gl.map(|g| g.2.t1),
        };
        let v = serde_json::to_value(&p).expect("a point serialises");
        self.say("point", json!({ "point": v }));
        self.points.push(p);
        self.index += 1;
        if self.index < self.plan.freqs_hz.len() {
            self.start_frequency();
        } else {
            self.phase = Phase::Ending;
            self.applied = false;
        }
    }

    fn finish(&mut self) {
        self.transfer = transfer_report(
            &self.points,
            self.plan.speed_m_s,
            self.semichord_m,
            self.q_deg,
        );
        if let Some(t) = self.transfer {
            let v = serde_json::to_value(t).expect("serialises");
            self.say("transfer_fit", v);
        }
        self.phase = Phase::Finished;
        self.say("finished", json!({ "points": self.points.len() }));
    }
}

/// The transfer function fitted to the points' locked gust lift ([`fit_lift_transfer`]),
/// beside eq 87 and Kussner's (`q_deg`: the quasi-steady lift per degree at 10 m/s); `None`
/// with fewer than two such points or a singular fit.
pub fn transfer_report(
    points: &[GustPoint],
    speed_m_s: f64,
    semichord_m: f64,
    q_deg: f64,
) -> Option<TransferReport> {
    let data: Vec<(f64, Complex<f64>)> = points
        .iter()
        .filter_map(|p| {
            p.gust_lift()
                .map(|l| ag::eq87_units(l, p.frequency_hz, speed_m_s, semichord_m))
        })
        .collect();
    let fitted = fit_lift_transfer(&data).ok()?;
    let (mut num, mut den) = (0.0, 0.0);
    for &(k, g) in &data {
        num += (fitted.at(k) - g).norm_sqr();
        den += g.norm_sqr();
    }
    let ks = data.iter().map(|d| d.0);
    Some(TransferReport {
        fitted,
        eq87: LiftTransfer::eq87(),
        kussner: LiftTransfer::kussner(q_deg),
        points: data.len(),
        k_min: ks.clone().fold(f64::INFINITY, f64::min),
        k_max: ks.fold(f64::NEG_INFINITY, f64::max),
        relative_rms_misfit: if den > 0.0 { (num / den).sqrt() } else { 0.0 },
    })
}

/// A gust sweep as its recording's `/gust_sweep` messages tell it ([`rebuild`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Rebuilt {
    pub plan: GustPlan,
    pub drive: Drive,
    pub points: Vec<GustPoint>,
    /// It reached its end (a `finished` message).
    pub finished: bool,
    /// Why it stopped before its end (a `failed` message).
    pub failed: Option<String>,
    /// The last message's time, s.
    pub t_end_s: f64,
}

/// The sweep from its recorded messages: the plan, the drive and the points logged (the
/// transfer function is fitted again from the points: [`transfer_report`]).
pub fn rebuild(messages: &[Value]) -> Result<Rebuilt, String> {
    let mut out: Option<Rebuilt> = None;
    for (i, m) in messages.iter().enumerate() {
        let kind = m["kind"].as_str().unwrap_or("");
        if kind == "plan" {
            let plan: GustPlan = serde_json::from_value(m["plan"].clone())
                .map_err(|e| format!("message {}: the plan: {e}", i + 1))?;
            let drive = serde_json::from_value(m["drive"].clone()).unwrap_or(Drive::Automatic);
            if out.is_some() {
                return Err(format!(
                    "message {}: a second plan: one recording holds one gust sweep",
                    i + 1
                ));
            }
            out = Some(Rebuilt {
                plan,
                drive,
                points: Vec::new(),
                finished: false,
                failed: None,
                t_end_s: 0.0,
            });
            continue;
        }
        let Some(r) = out.as_mut() else {
            return Err(format!("message {}: `{kind}` before the plan", i + 1));
        };
        r.t_end_s = m["t_s"].as_f64().unwrap_or(r.t_end_s);
        match kind {
            "point" => r.points.push(
                serde_json::from_value(m["point"].clone())
                    .map_err(|e| format!("message {}: a point: {e}", i + 1))?,
            ),
            "finished" => r.finished = true,
            "failed" => r.failed = Some(m["reason"].as_str().unwrap_or("?").to_string()),
            _ => {}
        }
    }
    out.ok_or_else(|| "no plan message".to_string())
}

/// The linearised model's response at `freqs_hz` for each gust lift model (linear stiffness,
/// viscous damping, `aero`), the predictions drawn beside the measured points.
pub fn model_predictions(
    profile: &Profile,
    aero: AeroModel,
    speed: f64,
    freqs_hz: &[f64],
) -> Result<Vec<(GustModel, LinearResponse)>, String> {
    GustModel::ALL
        .iter()
        .map(|&g| {
            let sys = System::new(profile, ModelConfig::linear(aero).with_gust(g));
            ag::linear_response(&sys, speed, freqs_hz)
                .map(|r| (g, r))
                .map_err(|e| e.to_string())
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Driving it

/// The model's curves: the linearised model (`aero`) on 121 frequencies over the plan's.
pub fn plan_curves(
    profile: &Profile,
    aero: AeroModel,
    plan: &GustPlan,
) -> Result<Vec<(GustModel, LinearResponse)>, String> {
    let lo = plan.freqs_hz.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = plan
        .freqs_hz
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let fine: Vec<f64> = if hi > lo {
        (0..=120)
            .map(|i| lo + (hi - lo) * i as f64 / 120.0)
            .collect()
    } else {
        vec![lo]
    };
    model_predictions(profile, aero, plan.speed_m_s, &fine)
}

/// After the acquisition was polled (each new sample pushed into `gs`): the controls the sweep
/// needs go to the source and its messages to the recording's `/gust_sweep` topic. A refused
/// control ends the sweep (and is the error).
pub fn service(acq: &mut Acquisition, gs: &mut GustSweep) -> Result<(), String> {
    if gs.hand_pending {
        let st = acq.status();
        gs.status_locks(st.plunge_locked, st.pitch_locked);
    }
    if gs.controls_pending() {
        let controls = gs.controls_due();
        procedure::send(acq, gs, controls)?;
        gs.controls_applied();
    }
    procedure::record(acq, gs);
    Ok(())
}

impl procedure::Procedure for GustSweep {
    const WHOSE: &'static str = "the gust sweep's";
    const TOPIC: &'static str = GUST_SWEEP_TOPIC;
    fn fail(&mut self, reason: String) {
        GustSweep::fail(self, reason)
    }
    fn take_messages(&mut self) -> Vec<Value> {
        GustSweep::take_messages(self)
    }
}

/// Runs the sweep to its end on a source that keeps pace with the clock it is given (the
/// simulator: sample time), polling every 10 ms of it from `t0_s` on, for at most `max_s`
/// seconds. Returns the time reached; an error when the sweep failed or ran out of time.
pub fn run(
    acq: &mut Acquisition,
    gs: &mut GustSweep,
    t0_s: f64,
    max_s: f64,
    mut on_poll: impl FnMut(&GustSweep),
) -> Result<f64, String> {
    let chunk = 0.01;
    let mut k = 0u64;
    let mut t = t0_s;
    service(acq, gs)?;
    while gs.phase() != Phase::Finished {
        if let Some(why) = acq.stop_requested() {
            return Err(why);
        }
        k += 1;
        t = t0_s + k as f64 * chunk;
        if t - t0_s > max_s {
            return Err(format!(
                "the gust sweep did not finish in {max_s} s (waiting for {})",
                gs.waiting_for()
            ));
        }
        acq.poll(t, |s| gs.push(s));
        for n in acq.take_notices() {
            if let crate::session::acquisition::Notice::Alarm { message, .. } = n {
                gs.alarm(&message);
            }
        }
        service(acq, gs)?;
        on_poll(gs);
    }
    for m in gs.take_messages() {
        acq.record_procedure(GUST_SWEEP_TOPIC, &m);
    }
    match gs.failed() {
        Some(r) => Err(r.to_string()),
        None => Ok(t),
    }
}

// ---------------------------------------------------------------------------------------------
// Reports

/// The points as CSV, one line a frequency (the column names carry the units).
pub fn points_csv(points: &[GustPoint]) -> String {
    let mut s = String::from(
        "frequency_hz,gust_amplitude_rad,plunge_per_gust_m_per_rad,plunge_phase_deg,\
         pitch_per_gust_rad_per_rad,pitch_phase_deg,lift_per_gust_n_per_rad,lift_phase_deg,\
         balance_fy_per_gust_n_per_rad,balance_fy_phase_deg,gust_lift_per_gust_n_per_rad,\
         gust_lift_phase_deg,steady,settle_time_s,t_start_s,t_end_s\n",
    );
    let opt = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    for p in points {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            p.frequency_hz,
            p.gust_amplitude_rad,
            p.plunge_per_gust_m_per_rad,
            p.plunge_phase_deg,
            p.pitch_per_gust_rad_per_rad,
            p.pitch_phase_deg,
            p.lift_per_gust_n_per_rad,
            p.lift_phase_deg,
            p.balance_fy_per_gust_n_per_rad,
            p.balance_fy_phase_deg,
            opt(p.gust_lift_per_gust_n_per_rad),
            opt(p.gust_lift_phase_deg),
            p.steady,
            p.settle_time_s,
            p.t_start_s,
            p.t_end_s
        );
    }
    s
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A panel of the SVG: its axis label, the value of a model phasor and of a measured point.
type Panel = (
    &'static str,
    Box<dyn Fn(Complex<f64>) -> f64>,
    Box<dyn Fn(&GustPoint) -> f64>,
);

/// A round number at or above `x` (1, 2, 5 times a power of ten).
fn nice(x: f64) -> f64 {
    let e = 10f64.powf(x.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * e >= x {
            return m * e;
        }
    }
    10.0 * e
}

/// The frequency response magnitudes as SVG: plunge (mm/deg) and pitch (deg/deg) per gust
/// angle against frequency (Hz), the measured points as dots and the model's curves per gust
/// lift model (`curves`: the linearised model on a fine grid of frequencies).
pub fn svg(points: &[GustPoint], curves: &[(GustModel, LinearResponse)], title: &str) -> String {
    let (w, h) = (820.0, 620.0);
    let (l, r, t, b, gap) = (80.0, 170.0, 50.0, 50.0, 60.0);
    let pw = w - l - r;
    let ph = (h - t - b - gap) / 2.0;
    let fs = points.iter().map(|p| p.frequency_hz).chain(
        curves
            .iter()
            .flat_map(|c| c.1.points.iter().map(|p| p.frequency_hz)),
    );
    let (mut f0, mut f1) = fs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !f0.is_finite() {
        (f0, f1) = (0.0, 5.0);
    } else if f1 <= f0 {
        (f0, f1) = (f0 - 0.5, f0 + 0.5);
    }
    let sx = |f: f64| l + (f - f0) / (f1 - f0) * pw;
    // plunge in mm per deg, pitch in deg per deg
    let deg = std::f64::consts::PI / 180.0;
    let panels: [Panel; 2] = [
        (
            "plunge per gust angle, mm/deg",
            Box::new(move |z: Complex<f64>| z.norm() * 1e3 * deg),
            Box::new(move |p: &GustPoint| p.plunge_per_gust_m_per_rad * 1e3 * deg),
        ),
        (
            "pitch per gust angle, deg/deg",
            Box::new(|z: Complex<f64>| z.norm()),
            Box::new(|p: &GustPoint| p.pitch_per_gust_rad_per_rad),
        ),
    ];
    let colors = ["#1f77b4", "#d62728", "#2ca02c"];
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="24" text-anchor="middle" font-size="12">{}</text>"#,
        l + pw / 2.0,
        xml_escape(title)
    );
    for (pi, (label, of_z, of_p)) in panels.iter().enumerate() {
        let top = t + pi as f64 * (ph + gap);
        let ys = points.iter().map(of_p).chain(curves.iter().flat_map(|c| {
            match pi {
                0 => {
                    c.1.points
                        .iter()
                        .map(|p| of_z(p.plunge))
                        .collect::<Vec<_>>()
                }
                _ => c.1.points.iter().map(|p| of_z(p.pitch)).collect(),
            }
        }));
        let ymax = ys.fold(0.0f64, |a, y| if y.is_finite() { a.max(y) } else { a });
        let ymax = if ymax > 0.0 { nice(ymax * 1.05) } else { 1.0 };
        let sy = |y: f64| top + ph - y / ymax * ph;
        let _ = writeln!(
            s,
            r##"<rect x="{l}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#444"/>"##
        );
        for i in 0..=5 {
            let y = ymax * i as f64 / 5.0;
            let _ = writeln!(
                s,
                r##"<line x1="{l}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}" stroke="#ddd"/><text x="{2:.1}" y="{3:.1}" text-anchor="end">{y:.3}</text>"##,
                sy(y),
                l + pw,
                l - 6.0,
                sy(y) + 4.0
            );
        }
        let steps = 6;
        for i in 0..=steps {
            let f = f0 + (f1 - f0) * i as f64 / steps as f64;
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{f:.2}</text>"##,
                sx(f),
                top + ph + 16.0
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">gust frequency, Hz</text>"#,
            l + pw / 2.0,
            top + ph + 34.0
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate({:.1},{:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
            l - 55.0,
            top + ph / 2.0,
            xml_escape(label)
        );
        for (ci, (g, resp)) in curves.iter().enumerate() {
            let pts: Vec<String> = resp
                .points
                .iter()
                .map(|p| {
                    let z = if pi == 0 { p.plunge } else { p.pitch };
                    format!("{:.1},{:.1}", sx(p.frequency_hz), sy(of_z(z)))
                })
                .collect();
            let c = colors[ci % colors.len()];
            let _ = writeln!(
                s,
                r#"<polyline class="model" data-gust-model="{}" fill="none" stroke="{c}" stroke-width="1.5" points="{}"/>"#,
                g.name(),
                pts.join(" ")
            );
            if pi == 0 {
                let y = t + 10.0 + 18.0 * ci as f64;
                let _ = writeln!(
                    s,
                    r#"<line x1="{0:.1}" y1="{y:.1}" x2="{1:.1}" y2="{y:.1}" stroke="{c}" stroke-width="1.5"/><text x="{2:.1}" y="{3:.1}">model, {4}</text>"#,
                    l + pw + 10.0,
                    l + pw + 30.0,
                    l + pw + 36.0,
                    y + 4.0,
                    g.name()
                );
            }
        }
        for p in points {
            let _ = writeln!(
                s,
                r#"<circle class="measured" cx="{:.1}" cy="{:.1}" r="4" fill="black"/>"#,
                sx(p.frequency_hz),
                sy(of_p(p))
            );
        }
        if pi == 0 {
            let y = t + 10.0 + 18.0 * curves.len() as f64;
            let _ = writeln!(
                s,
                r#"<circle cx="{:.1}" cy="{y:.1}" r="4" fill="black"/><text x="{:.1}" y="{:.1}">measured</text>"#,
                l + pw + 20.0,
                l + pw + 36.0,
                y + 4.0
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// The table of points with the model's prediction (per gust lift model) beside each, and the
/// fitted transfer function beside eq 87 and Kussner's.
pub fn table_text(
    points: &[GustPoint],
    predictions: &[(GustModel, LinearResponse)],
    transfer: Option<&TransferReport>,
) -> String {
    let deg = std::f64::consts::PI / 180.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>6} {:>7}  {:>9} {:>7}  {:>9} {:>7}  {:>8} {:>7}  {:>8} {:>7}  settle",
        "f Hz", "gust", "plunge", "phase", "pitch", "phase", "lift", "phase", "gust L", "phase",
    );
    let _ = writeln!(
        s,
        "{:>6} {:>7}  {:>9} {:>7}  {:>9} {:>7}  {:>8} {:>7}  {:>8} {:>7}  s",
        "", "deg", "mm/deg", "deg", "deg/deg", "deg", "N/deg", "deg", "N/deg", "deg"
    );
    for (i, p) in points.iter().enumerate() {
        let (gl, glp) = match (p.gust_lift_per_gust_n_per_rad, p.gust_lift_phase_deg) {
            (Some(a), Some(ph)) => (format!("{:.4}", a * deg), format!("{ph:.1}")),
            _ => ("-".into(), "-".into()),
        };
        let _ = writeln!(
            s,
            "{:>6.3} {:>7.3}  {:>9.4} {:>7.1}  {:>9.4} {:>7.1}  {:>8.4} {:>7.1}  {:>8} {:>7}  {:.1}{}",
            p.frequency_hz,
            p.gust_amplitude_rad.to_degrees(),
            p.plunge_per_gust_m_per_rad * 1e3 * deg,
            p.plunge_phase_deg,
            p.pitch_per_gust_rad_per_rad,
            p.pitch_phase_deg,
            p.lift_per_gust_n_per_rad * deg,
            p.lift_phase_deg,
            gl,
            glp,
            p.settle_time_s,
            if p.steady { "" } else { " (not steady)" }
        );
        for (g, r) in predictions {
            if let Some(m) = r.points.get(i) {
                let (h, a, l) = (ag::polar(m.plunge), ag::polar(m.pitch), ag::polar(m.lift));
                let _ = writeln!(
                    s,
                    "{:>14}  {:>9.4} {:>7.1}  {:>9.4} {:>7.1}  {:>8.4} {:>7.1}",
                    format!("{}:", g.name()),
                    h.amplitude * 1e3 * deg,
                    h.phase_deg,
                    a.amplitude,
                    a.phase_deg,
                    l.amplitude * deg,
                    l.phase_deg
                );
            }
        }
    }
    let _ = writeln!(
        s,
        "(measured rows, then the linear model per gust lift model; gust L: the locked wing's gust lift)"
    );
    match transfer {
        Some(t) => {
            let _ = writeln!(
                s,
                "\ngust-to-lift transfer function (N1 p + N0)/(p^2 + D1 p + D0), N/deg at 10 m/s, \
                 p of s = U t/b ({} points, k {:.3}-{:.3}, misfit {:.2} %):",
                t.points,
                t.k_min,
                t.k_max,
                t.relative_rms_misfit * 100.0
            );
            let _ = writeln!(
                s,
                "{:>9} {:>9} {:>9} {:>9} {:>9} {:>11}",
                "", "N1", "N0", "D1", "D0", "G(0) N/deg"
            );
            for (name, c) in [
                ("fitted", t.fitted),
                ("eq 87", t.eq87),
                ("Kussner", t.kussner),
            ] {
                let _ = writeln!(
                    s,
                    "{name:>9} {:>9.4} {:>9.5} {:>9.4} {:>9.5} {:>11.4}",
                    c.n1,
                    c.n0,
                    c.d1,
                    c.d0,
                    c.steady_gain()
                );
            }
        }
        None => {
            let _ = writeln!(
                s,
                "\nno transfer function fitted (it needs the locked wing's gust lift at 2 or more frequencies)"
            );
        }
    }
    s
}
