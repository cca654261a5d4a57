//! The rig's mechanics, simulated exactly and paced by sample periods.
//!
//! [`RigSim`] integrates [`System::derivatives`] with the Dormand-Prince integrator and reports
//! a [`Truth`] at every multiple of the sample period, interpolated from the dense output.
//!
//! - **Coulomb friction** is treated as stick and slip modes. While slipping, the friction
//!   force is `F_d*sign(hdot)` with the sign fixed for the whole mode; `hdot = 0` is located as
//!   an event. There the force friction must supply to hold the carriage (the plunge constraint
//!   reaction, which includes the inertial coupling from pitch) decides: the carriage sticks
//!   while `|reaction| <= F_d` (a second event function, `|reaction| - F_d`, watches this) and
//!   slips again in the direction of the reaction once it exceeds `F_d`. While stuck `h` and
//!   `hdot` are held exactly (no creeping), and each switch is one event (no chattering).
//! - **Viscous damping**: no events.
//! - **Locks** hold an axis still exactly, its velocity zeroed. The lock's load goes to the mount,
//!   not through the balance.
//! - **Hand loads** ([`Hand`]): the operator moves the wing to a target along a smooth path
//!   (quintic, zero acceleration at both ends, starting with the axis's current velocity) over
//!   [`HAND_MOVE_S`] and then holds it. The hand is a kinematic constraint on the wing: its load
//!   is the constraint reaction, and it passes through the balance. While moving, the carriage
//!   slips with friction opposing the motion. With Coulomb damping the hand keeps pushing as it
//!   stops, so in a plunge hold the bearing friction stays as it was in the last motion: `F_d`,
//!   against the direction the wing was moving just before it arrived. The hand holds the wing
//!   against the spring and that friction, so held static, wind off, the balance and the hand's
//!   force read `F_y = k_h*h + F_d` for a hold reached moving down (+h) and `k_h*h - F_d` for
//!   one reached moving up. A new target starts a new move; a hold at the position the wing is
//!   already at does not move it and keeps the friction it had (none if it was not held). With
//!   viscous damping (no friction at rest), and in pitch (no friction), a static hold reads
//!   `F_y = k_h*h` or `T_z = F_ka(alpha)`. Letting go ends the hold: the carriage sticks where it
//!   is, or slips if the spring load there exceeds `F_d`.
//! - A kick releases the hand.
//! - **Gusts** ([`RigSim::set_gust_input`]): the gust angle is a time-driven input, a
//!   [`GustSignal`] the right-hand side evaluates at every stage's time (with the gust lift
//!   model's states, if any, part of the state). It is smooth between its breakpoints (its
//!   start, the end of a 1-cos gust, the ends of a record): the integrator stops at each and
//!   restarts once there, never per sample. A constant gust angle ([`RigSim::set_gust`]) is a
//!   constant input, as it always was.
//!
//! Wind off (`U = 0`) the model drops the aerodynamic loads (see `model::structure`).

use super::channels::Truth;
use super::integrator::{Dopri5, MAX_DIM, Rhs, State, Stats, Tolerances};
use super::servo::Servo;
use crate::model::aero::{AeroKind, PetersMatrices};
use crate::model::flap::{FlapAero, FlapLoads};
use crate::model::gust::{Gust, GustError, GustSignal, HarmonicNear};
use crate::model::structure::{AD, ALPHA, Accel, FLAP_STATES, H, HD, Kernel, LAG};
use crate::model::{Axis, Constraints, Inputs, ModelConfig, PlungeDamping, Profile, System};

/// Time the operator's hand takes to move the wing to a target, s.
pub const HAND_MOVE_S: f64 = 0.5;

/// What the operator's hand does to the wing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hand {
    /// Hands off.
    Free,
    /// Displace the plunge to `target_m` (over [`HAND_MOVE_S`]) and hold it there.
    HoldPlunge { target_m: f64 },
    /// Twist the pitch to `target_rad` (over [`HAND_MOVE_S`]) and hold it there.
    HoldPitch { target_rad: f64 },
    /// Apply a constant force (down positive) and moment (nose up positive).
    Load { force_n: f64, moment_nm: f64 },
}

/// A smooth move of one axis from `(p0, v0)` at `t0` to `(p1, 0)` at `t0 + dur`, zero
/// acceleration at both ends (quintic Hermite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    pub t0: f64,
    pub dur: f64,
    pub p0: f64,
    pub v0: f64,
    pub p1: f64,
}

impl Move {
    /// Position, velocity and acceleration at `t`.
    #[inline]
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let tau = ((t - self.t0) / self.dur).clamp(0.0, 1.0);
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let (t4, t5) = (t3 * tau, t3 * t2);
        let h1 = tau - 6.0 * t3 + 8.0 * t4 - 3.0 * t5;
        let h5 = 10.0 * t3 - 15.0 * t4 + 6.0 * t5;
        let d0 = -30.0 * t2 + 60.0 * t3 - 30.0 * t4;
        let d1 = 1.0 - 18.0 * t2 + 32.0 * t3 - 15.0 * t4;
        let dd0 = -60.0 * tau + 180.0 * t2 - 120.0 * t3;
        let dd1 = -36.0 * tau + 96.0 * t2 - 60.0 * t3;
        let (dp, vt) = (self.p1 - self.p0, self.v0 * self.dur);
        let p = self.p0 + dp * h5 + vt * h1;
        let v = (-dp * d0 + vt * d1) / self.dur;
        let a = (-dp * dd0 + vt * dd1) / (self.dur * self.dur);
        (p, v, a)
    }

    pub fn end(&self) -> f64 {
        self.t0 + self.dur
    }

    /// The direction the axis moves in just before the end: `1.0`, `-1.0`, or `0.0` for no
    /// move at all (`p1 == p0` from rest). Without a starting velocity it is the sign of
    /// `p1 - p0`; with one the path may overshoot the target and come back to it. The velocity
    /// and acceleration vanish at the end, so near it the velocity has the sign of the jerk there
    /// (`60*(p1 - p0) - 24*v0*dur`, over `dur^3`), or where that is zero, of `v0`.
    pub fn end_direction(&self) -> f64 {
        let (dp, vt) = (self.p1 - self.p0, self.v0 * self.dur);
        let jerk = 5.0 * dp - 2.0 * vt;
        let s = if jerk != 0.0 { jerk } else { vt };
        if s > 0.0 {
            1.0
        } else if s < 0.0 {
            -1.0
        } else {
            0.0
        }
    }
}

/// The regime of the plunge axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlungeRegime {
    /// Viscous damping, free.
    Free,
    /// Coulomb friction, slipping; `true` for `hdot > 0`.
    Slip(bool),
    /// Coulomb friction, stuck.
    Stick,
    /// Plunge lock engaged.
    Locked,
    /// The hand is moving the plunge.
    HandMove(Move),
    /// The hand holds the plunge at a position. With Coulomb damping the bearings keep the
    /// friction of the hand's last motion (see the module doc).
    HandHold,
}

/// The regime of the pitch axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PitchRegime {
    Free,
    Locked,
    HandMove(Move),
    HandHold,
}

/// The trailing-edge flap in the right-hand side: its two states after the section's, the
/// servo that moves them and the loads they make (module doc).
#[derive(Debug, Clone)]
struct FlapCore {
    /// Index of the flap angle in the state (its rate follows).
    idx: usize,
    servo: Servo,
    aero: FlapAero,
    /// The flap's loads at the kernel's speed ([`Core::refresh`]).
    loads: FlapLoads,
    /// `A^-1 c` of the Peters inflow (zeros for the other models): the inflow rates per unit
    /// rate of the flap's downwash.
    ainv_c: [f64; MAX_DIM],
    /// The flap moves, or will (a command not zero, or the flap off centre, at the last
    /// restart): otherwise its states stay zero and the right-hand side skips it.
    active: bool,
}

/// What the flap does at one state: its acceleration and its loads on the wing.
#[derive(Debug, Clone, Copy, Default)]
struct FlapTerms {
    beta_dd: f64,
    /// Lift up, N; moment nose up, N m.
    lift: f64,
    moment: f64,
    /// The flap's part of the downwash rate driving the Peters inflow, m/s^2.
    wdot: f64,
}

impl FlapCore {
    fn new(sys: &System, profile: &Profile, flap: &crate::model::flap::FlapProfile) -> FlapCore {
        let params = crate::model::Params::from_profile(profile);
        let aero = FlapAero::new(&params, flap.hinge_c, sys.config.aero);
        let mut ainv_c = [0.0; MAX_DIM];
        if sys.config.aero.kind == AeroKind::Peters {
            let n = sys.config.aero.lag_states;
            let pm = PetersMatrices::new(n);
            let am = nalgebra::DMatrix::from_row_slice(n, n, &pm.a);
            let inv = am.try_inverse().expect("Peters A matrix is invertible");
            for (i, v) in ainv_c.iter_mut().enumerate().take(n) {
                *v = (0..n).map(|j| inv[(i, j)] * pm.c[j]).sum();
            }
        }
        FlapCore {
            idx: sys.dim(),
            servo: Servo::new(flap),
            aero,
            loads: FlapLoads::default(),
            ainv_c,
            active: false,
        }
    }

    /// The flap's acceleration and loads at the state `x`.
    #[inline(always)]
    fn terms(&self, x: &[f64]) -> FlapTerms {
        let (beta, beta_d) = (x[self.idx], x[self.idx + 1]);
        let beta_dd = self.servo.acceleration(beta, beta_d);
        let m = [beta, beta_d, beta_dd];
        let (lift, moment) = self.loads.eval(m);
        let w = &self.loads.wdot;
        FlapTerms {
            beta_dd,
            lift,
            moment,
            wdot: w[0] * m[0] + w[1] * m[1] + w[2] * m[2],
        }
    }
}

/// The right-hand side: the section under the current regimes and inputs.
#[derive(Debug, Clone)]
struct Core {
    sys: System,
    n: usize,
    /// Speed, gust and constant hand loads.
    inp: Inputs,
    f_d: f64,
    plunge: PlungeRegime,
    pitch: PitchRegime,
    /// The direction the hand last moved the plunge in (`1.0` down, `-1.0` up, `0.0` not yet),
    /// while the hand has the plunge: in a hold the bearings keep the friction `f_d` times this
    /// (the hand pushed through the friction to get there and keeps pushing). Zero for viscous
    /// damping since `f_d` is.
    hold_dir: f64,
    /// Accelerations at the last right-hand side evaluation (the end of an accepted step).
    last_acc: Accel,
    /// The right-hand side precomputed for `inp` and the regimes' mode (not hand-driven
    /// regimes, which change the inputs with time); see [`Core::refresh`].
    kernel: Kernel,
    /// A time-driven gust (its angle adds to `inp.gust_rad`, which is then zero).
    gust: Option<GustSignal>,
    /// The gust's piece the integrator is in (see [`GustSignal::eval`]).
    gust_piece: usize,
    /// A harmonic gust near the integrator's last stage (cheap evaluation at every stage).
    harmonic: Option<HarmonicNear>,
    /// The trailing-edge flap, on a profile with a `[flap]` table.
    flap: Option<FlapCore>,
}

impl Core {
    /// Rebuilds the kernel after a change of inputs or regimes.
    fn refresh(&mut self) {
        self.kernel = self.sys.kernel(&self.inp, &self.mode());
        if let Some(f) = &mut self.flap {
            f.loads = f.aero.loads(self.inp.speed);
        }
    }

    /// The flap's terms at `x` while it moves (`None` without a flap or with it at rest).
    #[inline(always)]
    fn flap_terms(&self, x: &[f64]) -> Option<FlapTerms> {
        self.flap.as_ref().filter(|f| f.active).map(|f| f.terms(x))
    }

    /// The flap's angle and rate in a state (see [`RigSim::flap_state`]).
    fn flap_state(&self, x: &[f64]) -> [f64; 2] {
        match &self.flap {
            Some(f) if f.active => [x[f.idx], x[f.idx + 1]],
            _ => [0.0; 2],
        }
    }

    /// Whether the right-hand side must take the flap's terms.
    #[inline(always)]
    fn flap_active(&self) -> bool {
        self.flap.as_ref().is_some_and(|f| f.active)
    }

    /// Fills the flap's rates and its part of the inflow's rates in `dx` (zeros for a flap at
    /// rest).
    #[inline(always)]
    fn flap_rates(&self, x: &[f64], terms: Option<&FlapTerms>, dx: &mut [f64]) {
        let Some(f) = &self.flap else { return };
        match terms {
            Some(t) => {
                dx[f.idx] = x[f.idx + 1];
                dx[f.idx + 1] = t.beta_dd;
                if t.wdot != 0.0 {
                    let n = self.sys.config.aero.lag_states;
                    for (i, c) in f.ainv_c.iter().enumerate().take(n) {
                        dx[LAG + i] += c * t.wdot;
                    }
                }
            }
            None => {
                dx[f.idx] = 0.0;
                dx[f.idx + 1] = 0.0;
            }
        }
    }

    /// The time-driven gust angle at `t` in the integrator's piece, rad (zero without one).
    #[inline(always)]
    fn gust_angle(&self, t: f64) -> f64 {
        match (&self.gust, &self.harmonic) {
            (Some(_), Some(h)) if self.gust_piece >= 1 => h.angle_at(t),
            (Some(g), _) => g.angle(t, self.gust_piece),
            (None, _) => 0.0,
        }
    }

    /// Sets the time-driven gust (or none).
    fn set_gust(&mut self, signal: Option<GustSignal>) {
        self.harmonic = signal.as_ref().and_then(HarmonicNear::new);
        self.gust = signal;
    }

    /// The inputs at `t`: the constant ones and the time-driven gust.
    #[inline(always)]
    fn inputs_at(&self, t: f64) -> Inputs {
        let mut inp = self.inp;
        if self.gust.is_some() {
            inp.gust_rad += self.gust_angle(t);
        }
        inp
    }

    fn mode(&self) -> Constraints {
        let mut mode = Constraints::default();
        match self.plunge {
            PlungeRegime::Free | PlungeRegime::HandMove(_) => {}
            PlungeRegime::Slip(pos) => {
                mode.plunge_friction_n = if pos { self.f_d } else { -self.f_d };
            }
            PlungeRegime::Stick | PlungeRegime::Locked | PlungeRegime::HandHold => {
                mode.plunge_held = true;
            }
        }
        mode.pitch_held = matches!(self.pitch, PitchRegime::Locked | PitchRegime::HandHold);
        mode
    }

    /// Everything at `(t, x)`: overrides hand-driven axes in `x`, fills `dx` if given, returns
    /// the accelerations and the inputs including the hand's loads.
    #[inline]
    ///
    /// The inputs returned carry the flap's loads as external loads (`force_n` less its lift,
    /// `moment_nm` plus its moment); [`Core::flap_terms`] gives them to take back out.
    fn full(&self, t: f64, x: &mut State, dx: Option<&mut State>) -> (Accel, Inputs) {
        let n = self.n;
        let mut inp = self.inputs_at(t);
        let flap = self.flap_terms(&x[..n]);
        if let Some(f) = &flap {
            inp.force_n -= f.lift;
            inp.moment_nm += f.moment;
        }
        let mut mode = self.mode();
        if let PlungeRegime::HandMove(m) = self.plunge {
            let (p, v, a) = m.at(t);
            x[H] = p;
            x[HD] = v;
            mode.plunge_friction_n = if v > 0.0 {
                self.f_d
            } else if v < 0.0 {
                -self.f_d
            } else {
                // At rest (the end of the move, the instant a move from rest starts, or a move
                // that does not move) the bearings keep the friction of the last motion.
                let dir = if t >= m.end() { m.end_direction() } else { 0.0 };
                self.f_d * if dir != 0.0 { dir } else { self.hold_dir }
            };
            let a0 = self.sys.accelerations(&x[..n], &inp, &mode);
            let mut i1 = inp;
            i1.force_n += 1.0;
            let a1 = self.sys.accelerations(&x[..n], &i1, &mode);
            inp.force_n += (a - a0.hdd) / (a1.hdd - a0.hdd);
        }
        if let PitchRegime::HandMove(m) = self.pitch {
            let (p, v, a) = m.at(t);
            x[ALPHA] = p;
            x[AD] = v;
            let a0 = self.sys.accelerations(&x[..n], &inp, &mode);
            let mut i1 = inp;
            i1.moment_nm += 1.0;
            let a1 = self.sys.accelerations(&x[..n], &i1, &mode);
            inp.moment_nm += (a - a0.add) / (a1.add - a0.add);
        }
        let mut acc = match dx {
            Some(dx) => {
                let acc = self.sys.derivatives(&x[..n], &inp, &mode, &mut dx[..n]);
                self.flap_rates(&x[..n], flap.as_ref(), &mut dx[..n]);
                acc
            }
            None => self.sys.accelerations(&x[..n], &inp, &mode),
        };
        if self.plunge == PlungeRegime::HandHold {
            // Of the force holding the carriage, the bearings carry the friction of the last
            // motion (on the left of the plunge equation, like a slip's) and the hand the rest;
            // the friction stays a reaction on the carriage (not through the balance), the
            // hand's share becomes its load on the wing.
            let friction = self.hold_friction_n();
            inp.force_n += friction - acc.plunge_reaction_n;
            acc.plunge_reaction_n = friction;
        }
        if self.pitch == PitchRegime::HandHold {
            inp.moment_nm -= acc.pitch_reaction_nm;
            acc.pitch_reaction_nm = 0.0;
        }
        (acc, inp)
    }

    /// The friction the bearings carry in a plunge hold, N (on the left of the plunge
    /// equation: positive after a move down).
    fn hold_friction_n(&self) -> f64 {
        self.f_d * self.hold_dir
    }

    fn hand_driven(&self) -> bool {
        matches!(self.plunge, PlungeRegime::HandMove(_))
            || matches!(self.pitch, PitchRegime::HandMove(_))
    }

    /// The plunge reaction at a state with the carriage held (hdot = 0).
    fn stick_reaction(&self, t: f64, x: &State) -> f64 {
        let mut c = self.clone_light();
        c.plunge = PlungeRegime::Stick;
        let mut xl = *x;
        c.full(t, &mut xl).0.plunge_reaction_n
    }

    fn clone_light(&self) -> CoreView<'_> {
        CoreView {
            core: self,
            plunge: self.plunge,
        }
    }
}

/// A view of the core with another plunge regime (no copy of the system).
struct CoreView<'a> {
    core: &'a Core,
    plunge: PlungeRegime,
}

impl CoreView<'_> {
    fn full(&self, t: f64, x: &mut State) -> (Accel, Inputs) {
        let c = self.core;
        let n = c.n;
        let mut mode = c.mode();
        mode.plunge_held = matches!(
            self.plunge,
            PlungeRegime::Stick | PlungeRegime::Locked | PlungeRegime::HandHold
        );
        mode.plunge_friction_n = 0.0;
        let mut inp = c.inputs_at(t);
        if let Some(f) = c.flap_terms(&x[..n]) {
            inp.force_n -= f.lift;
            inp.moment_nm += f.moment;
        }
        if let PitchRegime::HandMove(m) = c.pitch {
            let (p, v, a) = m.at(t);
            x[ALPHA] = p;
            x[AD] = v;
            let a0 = c.sys.accelerations(&x[..n], &inp, &mode);
            let mut i1 = inp;
            i1.moment_nm += 1.0;
            let a1 = c.sys.accelerations(&x[..n], &i1, &mode);
            inp.moment_nm += (a - a0.add) / (a1.add - a0.add);
        }
        let mut acc = c.sys.accelerations(&x[..n], &inp, &mode);
        if c.pitch == PitchRegime::HandHold {
            inp.moment_nm -= acc.pitch_reaction_nm;
            acc.pitch_reaction_nm = 0.0;
        }
        (acc, inp)
    }
}

impl Rhs for Core {
    #[inline]
    fn eval(&mut self, t: f64, x: &State, dx: &mut State) {
        self.eval_fixed(t, x, dx);
    }

    #[inline(always)]
    fn eval_fixed<const N: usize>(&mut self, t: f64, x: &[f64; N], dx: &mut [f64; N]) {
        if self.hand_driven() || self.flap_active() {
            let mut xl = [0.0; MAX_DIM];
            xl[..N].copy_from_slice(x);
            let mut dl = [0.0; MAX_DIM];
            self.last_acc = self.full(t, &mut xl, Some(&mut dl)).0;
            dx.copy_from_slice(&dl[..N]);
        } else if let Some(g) = &self.gust {
            let a = match &mut self.harmonic {
                Some(h) if self.gust_piece >= 1 => h.angle(t),
                _ => g.angle(t, self.gust_piece),
            };
            self.last_acc = self.kernel.derivatives_with_gust(x, dx, a);
        } else {
            self.last_acc = self.kernel.derivatives(x, dx);
        }
    }
}

/// A mode switch found at the end of a (truncated) step, applied before stepping on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Switch {
    /// The carriage stopped (hdot = 0) while slipping.
    Stopped,
    /// The friction needed to hold the carriage exceeded F_d.
    Breakaway,
    /// A stop time was reached: a hand move ended, or the gust reached a breakpoint.
    StopReached,
}

/// The weight of the flap's states (angle, rate) in the integrator's error norm: their
/// tolerances are this much looser than the wing's (rtol 1e-6 and atol 1e-8 rad for the
/// defaults, far below the flap encoder's count of 1.5e-3 rad). Each flap command (one a
/// sample in a closed loop) starts a fresh servo transient; held to the wing's rtol of 1e-8
/// the flap's states set the step (2.5 steps a sample from the 13 m/s LCO, against 1.8 with
/// this weight, where the wing's states, still held to theirs, set it). tests/sim_flap.rs
/// checks the wing's and the flap's truth against a run at rtol 1e-11.
pub const FLAP_ERROR_WEIGHT: f64 = 1e-2;

/// The rig's mechanics, exact state, paced by sample periods.
/// Most integration steps one sample period may take before the rig trips (a normal sample
/// takes well under one).
pub const MAX_STEPS_PER_SAMPLE: u32 = 20_000;

/// Why the simulated rig refused an input. The callers (the console, the procedures, the command
/// line) match on it and say it in their own terms.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("{what} must be a finite number, got {value}")]
    NotFinite { what: &'static str, value: f64 },
    #[error("a tunnel speed of {value} m/s is outside {min} to {max} m/s")]
    SpeedOutOfRange { value: f64, min: f64, max: f64 },
    /// A gust the simulated rig cannot start.
    #[error(transparent)]
    Gust(#[from] GustError),
    /// A displacement beyond the rig's stops ([`Stops`]): m for plunge, rad for pitch.
    #[error("{axis} {value} {unit} is beyond the rig's {axis} stops {range} ({why})", axis = .axis.name(), unit = axis_unit(*.axis), range = stops_range(*.lo, *.hi, axis_unit(*.axis)))]
    BeyondStops {
        axis: Axis,
        value: f64,
        lo: f64,
        hi: f64,
        why: &'static str,
    },
}

/// The SI unit of an axis's displacement.
pub fn axis_unit(axis: Axis) -> &'static str {
    match axis {
        Axis::Plunge => "m",
        Axis::Pitch => "rad",
    }
}

/// `at +-0.08 m`, or `at -0.4150 / 0.6981 rad` for stops that are not symmetric.
pub fn stops_range(lo: f64, hi: f64, unit: &str) -> String {
    if lo == -hi {
        format!("at +-{hi} {unit}")
    } else {
        format!("at {lo:.4} / {hi:.4} {unit}")
    }
}

/// The simulated rig's interlock: the wing reached a stop, or the integration ran away. The
/// tunnel is shut down (speed 0) and the wing released at rest at the stop it reached.
#[derive(Debug, Clone, PartialEq)]
pub struct Trip {
    /// Sample time of the trip, s.
    pub t_s: f64,
    /// What happened, for the operator.
    pub reason: String,
}

/// Where the simulated wing's travel ends: the rig trips there ([`Trip`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stops {
    /// Plunge travel, +- m.
    pub plunge_m: f64,
    /// Pitch travel below and above zero, rad.
    pub pitch_rad: (f64, f64),
}

impl Stops {
    /// Twice the profile's alarm limits, and in pitch no further than 95 % of the range over
    /// which the pitch spring restores the wing ([`System::pitch_spring_range`]): the cam
    /// polynomial is a fit over the rig's travel, and beyond its range it would push the wing
    /// on instead of back.
    pub fn new(profile: &Profile, sys: &System) -> Stops {
        let l = &profile.limits;
        let (lo, hi) = sys.pitch_spring_range();
        let p = 2.0 * l.pitch_alarm_rad;
        Stops {
            plunge_m: 2.0 * l.plunge_alarm_m,
            pitch_rad: ((-p).max(0.95 * lo), p.min(0.95 * hi)),
        }
    }

    /// Checks a start displaced by `h0_m` and `alpha0_rad`; the error names the axis and the
    /// stop it passes.
    pub fn check_start(&self, h0_m: f64, alpha0_rad: f64) -> Result<(), SimError> {
        self.check(Axis::Plunge, h0_m)?;
        self.check(Axis::Pitch, alpha0_rad)
    }

    /// Checks a displacement of one axis (m or rad) against its stops.
    pub fn check(&self, axis: Axis, value: f64) -> Result<(), SimError> {
        if !value.is_finite() {
            return Err(SimError::NotFinite {
                what: axis.name(),
                value,
            });
        }
        let (lo, hi, why) = match axis {
            Axis::Plunge => (
                -self.plunge_m,
                self.plunge_m,
                "twice the profile's limits.plunge_alarm_m",
            ),
            Axis::Pitch => (
                self.pitch_rad.0,
                self.pitch_rad.1,
                "twice the profile's limits.pitch_alarm_rad, within the range where the pitch \
                 spring restores",
            ),
        };
        if (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(SimError::BeyondStops {
                axis,
                value,
                lo,
                hi,
                why,
            })
        }
    }

    /// Why `x` is beyond the stops (or not finite), if it is.
    fn beyond(&self, x: &[f64]) -> Option<String> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Some(format!("state {i} of the simulation is not finite"));
        }
        let (h, a) = (x[H], x[ALPHA]);
        if h.abs() > self.plunge_m {
            return Some(format!(
                "plunge reached {:.1} mm, its stop at +-{:.1} mm",
                h * 1e3,
                self.plunge_m * 1e3
            ));
        }
        let (lo, hi) = self.pitch_rad;
        if a < lo || a > hi {
            return Some(format!(
                "pitch reached {:.1} deg, its stops at {:.1} / {:.1} deg",
                a.to_degrees(),
                lo.to_degrees(),
                hi.to_degrees()
            ));
        }
        None
    }
}

/// The simulated rig: the section's state integrated exactly between sample times, with the
/// locks, the operator's hand, the tunnel speed and the interlock at the stops.
#[derive(Debug, Clone)]
pub struct RigSim {
    core: Core,
    integ: Dopri5,
    dt: f64,
    /// The profile's sample rate, Hz.
    rate_hz: f64,
    /// Index of the current sample (time = k / rate_hz).
    k: u64,
    pending: Option<Switch>,
    hand: Hand,
    plunge_locked: bool,
    pitch_locked: bool,
    profile: Profile,
    stops: Stops,
    /// The last trip, and how many there have been.
    trip: Option<Trip>,
    trips: u64,
    /// The flap states' weight in the error norm ([`FLAP_ERROR_WEIGHT`]).
    flap_error_weight: f64,
}

impl RigSim {
    /// The rig at rest, wind off (U = 0), hands off, locks released.
    pub fn new(profile: &Profile, model: ModelConfig) -> RigSim {
        let sys = System::new(profile, model);
        let flap = profile
            .flap
            .as_ref()
            .map(|f| FlapCore::new(&sys, profile, f));
        // The flap's states join the integration once it moves (`restart_integrator`).
        let n = sys.dim();
        let f_d = sys.friction_n();
        let kernel = sys.kernel(&Inputs::default(), &Constraints::default());
        let mut core = Core {
            sys,
            n,
            inp: Inputs::default(),
            f_d,
            plunge: PlungeRegime::Free,
            pitch: PitchRegime::Free,
            hold_dir: 0.0,
            last_acc: Accel::default(),
            kernel,
            gust: None,
            gust_piece: 0,
            harmonic: None,
            flap,
        };
        let x = [0.0; MAX_DIM];
        core.plunge = if model.damping == PlungeDamping::Coulomb {
            PlungeRegime::Stick
        } else {
            PlungeRegime::Free
        };
        core.refresh();
        let integ = Dopri5::new(n, 0.0, &x, Tolerances::default(), &mut core);
        let stops = Stops::new(profile, &core.sys);
        RigSim {
            core,
            integ,
            dt: 1.0 / profile.rig.sample_rate_hz,
            rate_hz: profile.rig.sample_rate_hz,
            k: 0,
            pending: None,
            hand: Hand::Free,
            plunge_locked: false,
            pitch_locked: false,
            profile: profile.clone(),
            stops,
            trip: None,
            trips: 0,
            flap_error_weight: FLAP_ERROR_WEIGHT,
        }
    }

    /// The flap states' weight in the integrator's error norm, in (0, 1]
    /// ([`FLAP_ERROR_WEIGHT`] by default; 1 holds them to the wing's tolerances, to check
    /// what the default costs in accuracy).
    ///
    /// # Panics
    /// On a weight outside (0, 1].
    pub fn with_flap_error_weight(mut self, w: f64) -> RigSim {
        assert!(
            w > 0.0 && w <= 1.0,
            "the flap's error weight must be in (0, 1], got {w}"
        );
        self.flap_error_weight = w;
        let x = self.sync();
        self.restart_integrator(self.time_s(), &x);
        self
    }

    /// Where the wing's travel ends.
    pub fn stops(&self) -> Stops {
        self.stops
    }

    /// The last trip of the interlock, if there was one.
    pub fn trip(&self) -> Option<&Trip> {
        self.trip.as_ref()
    }

    /// How many times the interlock has tripped.
    pub fn trips(&self) -> u64 {
        self.trips
    }

    /// Sets the integration tolerances.
    ///
    /// # Panics
    /// On invalid tolerances (non-positive or non-finite), naming the field.
    pub fn with_tolerances(mut self, tol: Tolerances) -> RigSim {
        if let Err(e) = tol.validate() {
            panic!("RigSim::with_tolerances: {e}");
        }
        self.integ.set_tolerances(tol);
        self
    }

    pub fn tolerances(&self) -> Tolerances {
        self.integ.tolerances()
    }

    /// 1 / profile.rig.sample_rate_hz.
    pub fn sample_period_s(&self) -> f64 {
        self.dt
    }

    /// Current sample time, s: `k / rate` (a division, so that at 1 kHz sample 57157 is at
    /// exactly the double nearest 57.157 s, not at 57.157000000000004).
    pub fn time_s(&self) -> f64 {
        self.k as f64 / self.rate_hz
    }

    /// Integration statistics since the start.
    pub fn stats(&self) -> Stats {
        self.integ.stats()
    }

    /// The coupled system being integrated.
    pub fn system(&self) -> &System {
        &self.core.sys
    }

    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    pub fn plunge_regime(&self) -> PlungeRegime {
        self.core.plunge
    }

    pub fn pitch_regime(&self) -> PitchRegime {
        self.core.pitch
    }

    pub fn hand(&self) -> Hand {
        self.hand
    }

    /// Sets the tunnel speed, m/s: finite, within the profile's tunnel range
    /// (`limits.tunnel_speed_min_m_s` to `limits.tunnel_speed_max_m_s`).
    pub fn set_speed(&mut self, u_m_s: f64) -> Result<(), SimError> {
        if !u_m_s.is_finite() {
            return Err(SimError::NotFinite {
                what: "the tunnel speed",
                value: u_m_s,
            });
        }
        let l = &self.profile.limits;
        let (min, max) = (l.tunnel_speed_min_m_s, l.tunnel_speed_max_m_s);
        // Zero is wind off, and always allowed: the interlock sets it.
        if u_m_s != 0.0 && !(min..=max).contains(&u_m_s) {
            return Err(SimError::SpeedOutOfRange {
                value: u_m_s,
                min,
                max,
            });
        }
        let x = self.sync();
        self.core.inp.speed = u_m_s;
        self.restart(x);
        Ok(())
    }

    pub fn speed(&self) -> f64 {
        self.core.inp.speed
    }

    /// Switches the model; keeps h, hdot, alpha, alphadot (inflow and gust lift states restart
    /// at 0) and the gust input.
    pub fn set_model(&mut self, model: ModelConfig) {
        let old = self.sync();
        let old_flap = self.flap_state(&old);
        let sys = System::new(&self.profile, model);
        self.core.n = sys.dim();
        if let (Some(f), Some(p)) = (&mut self.core.flap, &self.profile.flap) {
            let servo = f.servo.clone();
            *f = FlapCore::new(&sys, &self.profile, p);
            f.servo = servo;
        }
        self.core.f_d = sys.friction_n();
        self.core.sys = sys;
        self.stops = Stops::new(&self.profile, &self.core.sys);
        let mut x = [0.0; MAX_DIM];
        x[..LAG].copy_from_slice(&old[..LAG]);
        self.put_flap_state(&mut x, old_flap);
        self.restart(x);
    }

    pub fn model(&self) -> ModelConfig {
        self.core.sys.config
    }

    /// Displaces the plunge to `h0_m` and releases it at rest (hdot = 0). Releases the hand.
    /// A locked plunge stays where it is (only the hand is released). Refused beyond the stops.
    pub fn kick_plunge(&mut self, h0_m: f64) -> Result<(), SimError> {
        self.stops.check(Axis::Plunge, h0_m)?;
        let mut x = self.sync();
        self.release_hand();
        if !self.plunge_locked {
            x[H] = h0_m;
            x[HD] = 0.0;
        }
        self.restart(x);
        Ok(())
    }

    /// Displaces the pitch to `alpha0_rad` and releases it at rest. Releases the hand.
    /// A locked pitch stays where it is (only the hand is released). Refused beyond the stops.
    pub fn kick_pitch(&mut self, alpha0_rad: f64) -> Result<(), SimError> {
        self.stops.check(Axis::Pitch, alpha0_rad)?;
        let mut x = self.sync();
        self.release_hand();
        if !self.pitch_locked {
            x[ALPHA] = alpha0_rad;
            x[AD] = 0.0;
        }
        self.restart(x);
        Ok(())
    }

    /// Sets the structural state (the inflow states restart at 0; the gust lift states carry
    /// on). Locked axes keep zero velocity.
    /// Refused when a value is not finite or a displacement is beyond the stops.
    pub fn set_state(
        &mut self,
        h_m: f64,
        hd_m_s: f64,
        alpha_rad: f64,
        ad_rad_s: f64,
    ) -> Result<(), SimError> {
        for (what, value) in [("plunge rate", hd_m_s), ("pitch rate", ad_rad_s)] {
            if !value.is_finite() {
                return Err(SimError::NotFinite { what, value });
            }
        }
        self.stops.check_start(h_m, alpha_rad)?;
        let old = self.sync();
        let mut x = [0.0; MAX_DIM];
        // The gust lift states are the flow's history, not the wing's: they carry on.
        if let Some(i) = self.core.sys.gust_state_index() {
            x[i..i + 2].copy_from_slice(&old[i..i + 2]);
        }
        // So is the flap's: the servo holds it.
        self.put_flap_state(&mut x, self.flap_state(&old));
        x[H] = h_m;
        x[HD] = if self.plunge_locked { 0.0 } else { hd_m_s };
        x[ALPHA] = alpha_rad;
        x[AD] = if self.pitch_locked { 0.0 } else { ad_rad_s };
        self.release_hand_axis_moves();
        // A new state has no history: a hold from it starts with no friction to keep.
        self.core.hold_dir = 0.0;
        self.restart(x);
        Ok(())
    }

    /// Engages or releases the plunge lock (the axis is held where it is, its velocity zeroed).
    pub fn lock_plunge(&mut self, locked: bool) {
        let mut x = self.sync();
        self.plunge_locked = locked;
        if locked {
            x[HD] = 0.0;
        }
        self.restart(x);
    }

    /// Engages or releases the pitch lock.
    pub fn lock_pitch(&mut self, locked: bool) {
        let mut x = self.sync();
        self.pitch_locked = locked;
        if locked {
            x[AD] = 0.0;
        }
        self.restart(x);
    }

    pub fn plunge_locked(&self) -> bool {
        self.plunge_locked
    }

    pub fn pitch_locked(&self) -> bool {
        self.pitch_locked
    }

    /// Sets what the operator's hand does. Refused for a non-finite load or a hold beyond the
    /// stops.
    pub fn set_hand(&mut self, hand: Hand) -> Result<(), SimError> {
        match hand {
            Hand::Free => {}
            Hand::HoldPlunge { target_m } => self.stops.check(Axis::Plunge, target_m)?,
            Hand::HoldPitch { target_rad } => self.stops.check(Axis::Pitch, target_rad)?,
            Hand::Load { force_n, moment_nm } => {
                for (what, value) in [("hand force", force_n), ("hand moment", moment_nm)] {
                    if !value.is_finite() {
                        return Err(SimError::NotFinite { what, value });
                    }
                }
            }
        }
        let x = self.sync();
        self.hand = hand;
        // New holds start a fresh move from where the axis is.
        self.release_hand_axis_moves();
        self.restart(x);
        Ok(())
    }

    /// Sets the gust (flow) angle, rad.
    pub fn set_gust(&mut self, gust_rad: f64) -> Result<(), SimError> {
        if !gust_rad.is_finite() {
            return Err(SimError::NotFinite {
                what: "the gust angle",
                value: gust_rad,
            });
        }
        let x = self.sync();
        self.core.inp.gust_rad = gust_rad;
        self.core.set_gust(None);
        self.restart(x);
        Ok(())
    }

    /// The constant gust angle of [`RigSim::set_gust`], rad (zero while a time-driven gust
    /// runs; see [`RigSim::gust_angle_rad`]).
    pub fn gust(&self) -> f64 {
        self.core.inp.gust_rad
    }

    /// Starts a time-driven gust at the current sample time (replacing the constant gust angle
    /// and any gust before it). The gust lift model's states carry on from where they are.
    /// Refused, naming what is wrong, for a gust whose numbers are not usable, or a 1-cos
    /// length in semichords with the wind off.
    pub fn set_gust_input(&mut self, gust: &Gust) -> Result<(), SimError> {
        let signal = gust.start(self.time_s(), self.speed(), self.core.sys.semichord())?;
        self.set_gust_signal(signal);
        Ok(())
    }

    /// Runs an already started gust (e.g. one carried over from another simulator, with its
    /// start time on this one's clock).
    pub fn set_gust_signal(&mut self, signal: GustSignal) {
        let x = self.sync();
        self.core.inp.gust_rad = 0.0;
        self.core.set_gust(Some(signal));
        self.restart(x);
    }

    /// Ends any gust: time-driven or constant, the gust angle is zero from now on.
    pub fn clear_gust(&mut self) {
        let x = self.sync();
        self.core.inp.gust_rad = 0.0;
        self.core.set_gust(None);
        self.restart(x);
    }

    /// The time-driven gust running, if any.
    pub fn gust_signal(&self) -> Option<&GustSignal> {
        self.core.gust.as_ref()
    }

    /// The gust angle at the current sample time, rad: the constant one plus the time-driven
    /// gust's.
    pub fn gust_angle_rad(&self) -> f64 {
        self.core.inputs_at(self.time_s()).gust_rad
    }

    /// Whether the wing has a trailing-edge flap (the profile's `[flap]` table).
    pub fn has_flap(&self) -> bool {
        self.core.flap.is_some()
    }

    /// Commands the flap, rad (trailing edge down positive), from the current sample time on:
    /// the command is held until the next call, reaches the servo after the `[flap]` table's
    /// delay, clamped to its deflection limit, and the servo (`sim::servo`) moves the flap
    /// within its rate limit; the flap's loads act on the wing while it is off centre. The same
    /// command again costs nothing. Ignored on a wing without a flap (the flap reads 0), and a
    /// command that is not a finite number is ignored (the last one holds) with a warning.
    pub fn set_flap_command(&mut self, rad: f64) {
        let t = self.time_s();
        let Some(f) = &mut self.core.flap else {
            return;
        };
        if !rad.is_finite() {
            tracing::warn!("flap command {rad} rad ignored: not a finite number");
            return;
        }
        // A delay of a whole number of samples arrives exactly at a sample time (`k / rate`,
        // the clock `advance` integrates to): `t + delay` may miss it by an ulp, and the
        // integrator would then stop twice a sample (at the arrival and at the sample).
        let delay = f.servo.delay_s();
        let samples = delay * self.rate_hz;
        let at = if (samples - samples.round()).abs() < 1e-9 {
            (self.k + samples.round() as u64) as f64 / self.rate_hz
        } else {
            t + delay
        };
        let Some(at) = f.servo.command_arriving(at, rad) else {
            return;
        };
        if self.integ.t() > at || at <= t {
            // The integrator is past the command's arrival (or it arrives now): back to the
            // sample time, from where the integrator stops at the arrival.
            let x = self.sync();
            self.restart_integrator(t, &x);
        }
    }

    /// The flap's servo (its command, delay and limits), on a wing with a flap.
    pub fn servo(&self) -> Option<&Servo> {
        self.core.flap.as_ref().map(|f| &f.servo)
    }

    /// Advances one sample period; returns the truth at the new sample time.
    pub fn advance(&mut self) -> Truth {
        self.k += 1;
        let t = self.time_s();
        self.integrate_to(t);
        self.truth()
    }

    /// Runs for `duration_s` (rounded to whole samples), calling `f` with every new sample.
    pub fn run(&mut self, duration_s: f64, mut f: impl FnMut(&Truth)) {
        let n = (duration_s / self.dt).round().max(0.0) as u64;
        for _ in 0..n {
            let tr = self.advance();
            f(&tr);
        }
    }

    /// The truth at the current sample time.
    pub fn truth(&self) -> Truth {
        let t = self.time_s();
        let mode = self.core.mode();
        let free = !self.core.hand_driven()
            && !mode.plunge_held
            && !mode.pitch_held
            && !self.core.flap_active();
        let mut x = [0.0; MAX_DIM];
        let (acc, inp) = if free && self.integ.t_old() < t && t <= self.integ.t() {
            // Both axes free within one step: the accelerations are the rates of the dense
            // output (no constraint forces to find), which saves a model evaluation per sample,
            // and only the structural states are needed.
            let (xs, [hdd, add]) = self.integ.dense_head_and_rates::<LAG, 2>(t, [HD, AD]);
            x[..LAG].copy_from_slice(&xs);
            let acc = Accel {
                hdd,
                add,
                ..Accel::default()
            };
            (acc, self.core.inputs_at(t))
        } else {
            self.integ.dense(t, &mut x);
            self.core.full(t, &mut x, None)
        };
        let n = self.core.n;
        // The inputs carry the flap's loads (see `Core::full`): the hand's are the rest.
        let (mut hand_force_n, mut hand_moment_nm) = (inp.force_n, inp.moment_nm);
        let (mut flap_rad, mut flap_rate_rad_s, mut flap_cmd_rad) = (0.0, 0.0, 0.0);
        if let Some(f) = &self.core.flap {
            [flap_rad, flap_rate_rad_s] = self.core.flap_state(&x);
            flap_cmd_rad = f.servo.commanded();
            if let Some(ft) = self.core.flap_terms(&x[..n]) {
                hand_force_n += ft.lift;
                hand_moment_nm -= ft.moment;
            }
        }
        let (fy, tz) = if self.core.hand_driven() {
            self.core.sys.balance(&x[..n], &inp, acc.hdd, acc.add)
        } else {
            // Same loads without evaluating the aerodynamics again (the sample path is hot).
            self.core.sys.balance_from_mount(&x[..n], &acc, &mode)
        };
        Truth {
            t_s: t,
            h_m: x[H],
            hd_m_s: x[HD],
            alpha_rad: x[ALPHA],
            ad_rad_s: x[AD],
            hdd_m_s2: acc.hdd,
            add_rad_s2: acc.add,
            fy_n: fy,
            tz_nm: tz,
            speed_m_s: inp.speed,
            gust_rad: inp.gust_rad,
            hand_force_n,
            hand_moment_nm,
            plunge_locked: self.plunge_locked,
            pitch_locked: self.pitch_locked,
            sticking: self.core.plunge == PlungeRegime::Stick,
            flap_rad,
            flap_rate_rad_s,
            flap_cmd_rad,
        }
    }

    /// The full state (h, hdot, alpha, alphadot, lag states) at the current sample time.
    pub fn state(&self) -> State {
        let t = self.time_s();
        let mut x = [0.0; MAX_DIM];
        self.integ.dense(t, &mut x);
        self.core.full(t, &mut x, None);
        x
    }

    // ----- internals -----

    /// The flap's angle and rate in a state (zeros without a flap, or with it at rest: then
    /// its states are not integrated).
    fn flap_state(&self, x: &State) -> [f64; 2] {
        self.core.flap_state(x)
    }

    /// Puts the flap's angle and rate into a state (nothing without a flap).
    fn put_flap_state(&self, x: &mut State, v: [f64; 2]) {
        if let Some(f) = &self.core.flap {
            x[f.idx..f.idx + 2].copy_from_slice(&v);
        }
    }

    /// Brings the integrator back to the current sample time; returns the state there.
    fn sync(&mut self) -> State {
        let t = self.time_s();
        if let Some(sw) = self.pending {
            if self.integ.t() <= t {
                self.apply(sw);
            }
            self.pending = None;
        }
        let mut x = [0.0; MAX_DIM];
        self.integ.dense(t, &mut x);
        self.core.full(t, &mut x, None);
        x
    }

    fn release_hand(&mut self) {
        self.hand = Hand::Free;
        self.release_hand_axis_moves();
    }

    /// Forgets hand-driven regimes so that [`RigSim::restart`] sets them up afresh.
    fn release_hand_axis_moves(&mut self) {
        if matches!(
            self.core.plunge,
            PlungeRegime::HandMove(_) | PlungeRegime::HandHold
        ) {
            self.core.plunge = PlungeRegime::Free;
        }
        if matches!(
            self.core.pitch,
            PitchRegime::HandMove(_) | PitchRegime::HandHold
        ) {
            self.core.pitch = PitchRegime::Free;
        }
    }

    /// Sets up the regimes for state `x` at the current sample time and restarts the
    /// integrator there.
    fn restart(&mut self, mut x: State) {
        let t = self.time_s();
        self.pending = None;
        self.core.inp.force_n = 0.0;
        self.core.inp.moment_nm = 0.0;
        if let Hand::Load { force_n, moment_nm } = self.hand {
            self.core.inp.force_n = force_n;
            self.core.inp.moment_nm = moment_nm;
        }
        // Pitch.
        self.core.pitch = if self.pitch_locked {
            x[AD] = 0.0;
            PitchRegime::Locked
        } else if let Hand::HoldPitch { target_rad } = self.hand {
            match self.core.pitch {
                r @ (PitchRegime::HandMove(_) | PitchRegime::HandHold) => r,
                _ => PitchRegime::HandMove(Move {
                    t0: t,
                    dur: HAND_MOVE_S,
                    p0: x[ALPHA],
                    v0: x[AD],
                    p1: target_rad,
                }),
            }
        } else {
            PitchRegime::Free
        };
        // Plunge.
        self.core.plunge = if self.plunge_locked {
            x[HD] = 0.0;
            PlungeRegime::Locked
        } else if let Hand::HoldPlunge { target_m } = self.hand {
            match self.core.plunge {
                r @ (PlungeRegime::HandMove(_) | PlungeRegime::HandHold) => r,
                _ => PlungeRegime::HandMove(Move {
                    t0: t,
                    dur: HAND_MOVE_S,
                    p0: x[H],
                    v0: x[HD],
                    p1: target_m,
                }),
            }
        } else if self.core.sys.config.damping == PlungeDamping::Viscous {
            PlungeRegime::Free
        } else if x[HD] > 0.0 {
            PlungeRegime::Slip(true)
        } else if x[HD] < 0.0 {
            PlungeRegime::Slip(false)
        } else {
            self.rest_regime(t, &x)
        };
        if !matches!(
            self.core.plunge,
            PlungeRegime::HandMove(_) | PlungeRegime::HandHold
        ) {
            // The hand let go (or the lock took the load): the friction it held is gone.
            self.core.hold_dir = 0.0;
        }
        self.restart_integrator(t, &x);
    }

    /// Restarts the integrator at `(t, x)` under the current regimes and inputs.
    fn restart_integrator(&mut self, t: f64, x: &State) {
        if let Some(g) = &self.core.gust {
            self.core.gust_piece = g.piece_at(t);
        }
        if let Some(f) = &mut self.core.flap {
            f.servo.arrive(t);
            f.active = f.servo.current() != 0.0 || x[f.idx] != 0.0 || x[f.idx + 1] != 0.0;
        }
        // A flap at rest is not integrated: the run is the one of a wing without a flap.
        self.core.n = self.core.sys.dim()
            + if self.core.flap_active() {
                FLAP_STATES
            } else {
                0
            };
        self.core.refresh();
        // The flap's states (the last two) are held to FLAP_ERROR_WEIGHT's looser tolerance.
        let flap_from = match &self.core.flap {
            Some(f) if f.active => f.idx,
            _ => MAX_DIM,
        };
        self.integ
            .set_error_weight(flap_from, self.flap_error_weight);
        self.integ.restart(self.core.n, t, x, &mut self.core);
    }

    /// Stick or slip for a carriage at rest (Coulomb).
    fn rest_regime(&self, t: f64, x: &State) -> PlungeRegime {
        let r = self.core.stick_reaction(t, x);
        if r.abs() <= self.core.f_d {
            PlungeRegime::Stick
        } else {
            PlungeRegime::Slip(r > 0.0)
        }
    }

    fn integrate_to(&mut self, t_target: f64) {
        let mut steps = 0u32;
        while self.integ.t() < t_target {
            steps += 1;
            if steps > MAX_STEPS_PER_SAMPLE {
                self.trip_now(format!(
                    "the integration took more than {MAX_STEPS_PER_SAMPLE} steps for one sample"
                ));
                return;
            }
            if let Some(sw) = self.pending.take() {
                self.apply(sw);
            }
            let t_stop = self.stop_time();
            let t_start = self.integ.t();
            // The last right-hand side evaluation was at the step's start (FSAL or restart).
            let acc_start = self.core.last_acc;
            let g_start = self.event_value(t_start, self.integ.x(), Some(&acc_start));
            self.integ.step(&mut self.core, t_stop);
            if let Some(reason) = self.stops.beyond(&self.integ.x()[..self.core.n]) {
                self.trip_now(reason);
                return;
            }
            if !self.check_event(t_start, g_start) && self.integ.t() == t_stop {
                self.pending = Some(Switch::StopReached);
            }
        }
    }

    /// The interlock: shuts the tunnel down and releases the wing at rest where it is, held
    /// inside its stops, at the current sample time.
    fn trip_now(&mut self, reason: String) {
        let t = self.time_s();
        let mut x = [0.0; MAX_DIM];
        let now = self.integ.x();
        let (lo, hi) = self.stops.pitch_rad;
        let inside = |v: f64, lo: f64, hi: f64| if v.is_finite() { v.clamp(lo, hi) } else { 0.0 };
        x[H] = inside(now[H], -self.stops.plunge_m, self.stops.plunge_m);
        x[ALPHA] = inside(now[ALPHA], lo, hi);
        let flap = self.flap_state(now);
        self.put_flap_state(&mut x, flap);
        tracing::warn!("simulated rig tripped at t = {t} s: {reason}");
        self.core.inp.speed = 0.0;
        self.hand = Hand::Free;
        self.trip = Some(Trip {
            t_s: t,
            reason: format!("{reason}: tunnel shut down, wing released at rest"),
        });
        self.trips += 1;
        self.restart(x);
    }

    /// The end of a hand move in progress (a time the integrator must stop at).
    fn stop_time(&self) -> f64 {
        let mut t = f64::INFINITY;
        if let PlungeRegime::HandMove(m) = self.core.plunge {
            t = t.min(m.end());
        }
        if let PitchRegime::HandMove(m) = self.core.pitch {
            t = t.min(m.end());
        }
        if let Some(end) = self
            .core
            .gust
            .as_ref()
            .and_then(|g| g.piece_end(self.core.gust_piece))
        {
            t = t.min(end);
        }
        if let Some(at) = self.core.flap.as_ref().and_then(|f| f.servo.next_arrival()) {
            t = t.min(at);
        }
        t
    }

    /// The event function of the current plunge regime; `acc` is the acceleration at `(t, x)`
    /// if known.
    #[inline]
    fn event_value(&self, t: f64, x: &State, acc: Option<&Accel>) -> f64 {
        match self.core.plunge {
            PlungeRegime::Slip(pos) => {
                if pos {
                    x[HD]
                } else {
                    -x[HD]
                }
            }
            PlungeRegime::Stick => {
                let r = match acc {
                    Some(a) => a.plunge_reaction_n,
                    None => {
                        let mut xl = *x;
                        self.core.full(t, &mut xl, None).0.plunge_reaction_n
                    }
                };
                r.abs() - self.core.f_d
            }
            _ => 0.0,
        }
    }

    /// Looks for an event in the last step; truncates it and sets the pending switch if found.
    fn check_event(&mut self, t0: f64, g0: f64) -> bool {
        let t1 = self.integ.t();
        let x1 = *self.integ.x();
        let acc = self.core.last_acc;
        let g1 = self.event_value(t1, &x1, Some(&acc));
        let t_tol = 1e-12 * t1.abs().max(1.0);
        match self.core.plunge {
            PlungeRegime::Slip(_) => {
                // g = +-hdot, positive while slipping; the carriage stops when it reaches 0.
                if g1 > 0.0 {
                    return false;
                }
                let (mut a, mut ga) = (t0, g0);
                if ga <= 0.0 {
                    // Just started slipping: find a point inside the step where it is moving.
                    let mut found = false;
                    for j in 1..8 {
                        let tj = t0 + (t1 - t0) * j as f64 / 8.0;
                        let mut xj = [0.0; MAX_DIM];
                        self.integ.dense(tj, &mut xj);
                        let gj = self.event_value(tj, &xj, None);
                        if gj > 0.0 {
                            (a, ga) = (tj, gj);
                            found = true;
                        }
                    }
                    if !found {
                        a = t1;
                    }
                }
                let te = if a < t1 {
                    let this = &*self;
                    self.integ
                        .locate(|t, x| this.event_value(t, x, None), a, ga, t1, g1, t_tol)
                        .1
                } else {
                    t1
                };
                self.finish_event(te, Switch::Stopped);
                true
            }
            PlungeRegime::Stick => {
                if g1 <= 0.0 {
                    return false;
                }
                let ga = if g0 < 0.0 { g0 } else { -f64::MIN_POSITIVE };
                let this = &*self;
                let te = self
                    .integ
                    .locate(|t, x| this.event_value(t, x, None), t0, ga, t1, g1, t_tol)
                    .1;
                self.finish_event(te, Switch::Breakaway);
                true
            }
            _ => false,
        }
    }

    fn finish_event(&mut self, te: f64, sw: Switch) {
        let mut x = [0.0; MAX_DIM];
        self.integ.dense(te, &mut x);
        self.integ.truncate(te, &x);
        self.integ.count_event();
        self.pending = Some(sw);
    }

    /// Applies a pending switch at the integrator's time and restarts there.
    fn apply(&mut self, sw: Switch) {
        let t = self.integ.t();
        let mut x = *self.integ.x();
        match sw {
            Switch::Stopped => {
                x[HD] = 0.0;
                self.core.plunge = self.rest_regime(t, &x);
            }
            Switch::Breakaway => {
                let r = self.core.stick_reaction(t, &x);
                x[HD] = 0.0;
                self.core.plunge = PlungeRegime::Slip(r > 0.0);
            }
            Switch::StopReached => {
                if let PlungeRegime::HandMove(m) = self.core.plunge
                    && m.end() <= t
                {
                    x[H] = m.p1;
                    x[HD] = 0.0;
                    // The friction of the last motion stays; a move that did not move keeps
                    // what the hold before it had.
                    let dir = m.end_direction();
                    if dir != 0.0 {
                        self.core.hold_dir = dir;
                    }
                    self.core.plunge = PlungeRegime::HandHold;
                }
                if let PitchRegime::HandMove(m) = self.core.pitch
                    && m.end() <= t
                {
                    x[ALPHA] = m.p1;
                    x[AD] = 0.0;
                    self.core.pitch = PitchRegime::HandHold;
                }
            }
        }
        self.pending = None;
        self.restart_integrator(t, &x);
    }
}

/// A stretch of the exact motion covered by one integrator step (or the part of it within a
/// [`RigSim::run_steps`] call): the dense output between `from_s` and `to_s`.
///
/// The values are the integrator's states, exact for free, stuck and locked axes (a held axis
/// is held exactly); an axis the hand is moving reads its path from [`RigSim::truth`] instead.
#[derive(Clone, Copy)]
pub struct StepSpan<'a> {
    /// Start of the stretch, s.
    pub from_s: f64,
    /// End of the stretch, s.
    pub to_s: f64,
    integ: &'a Dopri5,
}

impl StepSpan<'_> {
    /// Plunge h (m), plunge rate (m/s), pitch alpha (rad) and pitch rate (rad/s) at `t` in
    /// `[from_s, to_s]`.
    #[inline]
    pub fn at(&self, t: f64) -> [f64; 4] {
        if t == self.integ.t() {
            let x = self.integ.x();
            return [x[H], x[HD], x[ALPHA], x[AD]];
        }
        let (x, _) = self.integ.dense_head_and_rates::<LAG, 0>(t, []);
        [x[H], x[HD], x[ALPHA], x[AD]]
    }

    /// One structural state (`0` h, `1` hdot, `2` alpha, `3` alphadot) at `t` in
    /// `[from_s, to_s]`.
    #[inline]
    pub fn component(&self, i: usize, t: f64) -> f64 {
        assert!(i < LAG, "structural states are 0..{LAG}");
        if t == self.integ.t() {
            self.integ.x()[i]
        } else {
            self.integ.dense_component(i, t)
        }
    }
}

impl std::fmt::Debug for StepSpan<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StepSpan")
            .field("from_s", &self.from_s)
            .field("to_s", &self.to_s)
            .finish_non_exhaustive()
    }
}

/// How [`RigSim::run_steps`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepsEnd {
    /// The whole duration was run.
    Completed,
    /// The caller's function stopped the run (at the first sample time at or after the step it
    /// stopped at).
    Stopped,
    /// The rig tripped at its stops (see [`RigSim::trip`]), at the sample time the step was
    /// taken for.
    Tripped,
}

// Batch runs (the model's bifurcation diagram): the motion by integrator steps, no samples.
impl RigSim {
    /// Runs for `duration_s` (rounded to whole samples, like [`RigSim::run`]) without forming
    /// samples: `f` sees the motion step by step, as the integrator's own steps and their dense
    /// output ([`StepSpan`]), covering the run from the current sample time on without gaps or
    /// overlaps, and may stop the run early by returning [`std::ops::ControlFlow::Break`]. Events, hand
    /// moves and the interlock behave exactly as under [`RigSim::advance`], and a run of the
    /// whole duration ends at the same sample time and state. A trip ends the run early, at the
    /// sample time [`RigSim::advance`] would have tripped at; so does a stop, at the first
    /// sample time at or after the step it was asked at.
    pub fn run_steps(
        &mut self,
        duration_s: f64,
        mut f: impl FnMut(&StepSpan<'_>) -> std::ops::ControlFlow<()>,
    ) -> StepsEnd {
        let n = (duration_s / self.dt).round().max(0.0) as u64;
        let t_begin = self.time_s();
        let mut k_end = self.k + n;
        let mut t_end = k_end as f64 / self.rate_hz;
        if n == 0 {
            return StepsEnd::Completed;
        }
        let mut end = StepsEnd::Completed;
        // The last step may already reach past the current sample time (as after `advance`).
        let mut reported = t_begin;
        if self.integ.t() > t_begin {
            let to = self.integ.t().min(t_end);
            let span = StepSpan {
                from_s: t_begin,
                to_s: to,
                integ: &self.integ,
            };
            reported = to;
            if f(&span).is_break() {
                k_end = self.k;
                t_end = t_begin;
                end = StepsEnd::Stopped;
            }
        }
        let mut steps = 0u32;
        let mut sample = self.sample_after(self.integ.t());
        while self.integ.t() < t_end {
            steps += 1;
            if steps > MAX_STEPS_PER_SAMPLE {
                self.k = self.sample_after(self.integ.t()).min(k_end);
                self.trip_now(format!(
                    "the integration took more than {MAX_STEPS_PER_SAMPLE} steps for one sample"
                ));
                return StepsEnd::Tripped;
            }
            if let Some(sw) = self.pending.take() {
                self.apply(sw);
            }
            let t_stop = self.stop_time();
            let t_start = self.integ.t();
            let acc_start = self.core.last_acc;
            let g_start = self.event_value(t_start, self.integ.x(), Some(&acc_start));
            self.integ.step(&mut self.core, t_stop);
            if let Some(reason) = self.stops.beyond(&self.integ.x()[..self.core.n]) {
                // The interlock acts at the sample the step was taken for under `advance`:
                // the first after the step's start.
                self.k = self.sample_after(t_start).min(k_end);
                self.trip_now(reason);
                return StepsEnd::Tripped;
            }
            if !self.check_event(t_start, g_start) && self.integ.t() == t_stop {
                self.pending = Some(Switch::StopReached);
            }
            let to = self.integ.t().min(t_end);
            if end == StepsEnd::Completed && to > reported {
                let span = StepSpan {
                    from_s: reported,
                    to_s: to,
                    integ: &self.integ,
                };
                reported = to;
                if f(&span).is_break() {
                    // End at the first sample time at or after the step's end.
                    end = StepsEnd::Stopped;
                    let k = self.sample_after(self.integ.t());
                    k_end = if (k - 1) as f64 / self.rate_hz == self.integ.t() {
                        k - 1
                    } else {
                        k
                    }
                    .min(k_end);
                    t_end = k_end as f64 / self.rate_hz;
                }
            }
            // The step limit counts per sample period of progress, as under `advance`.
            let now = self.sample_after(self.integ.t());
            if now > sample {
                sample = now;
                steps = 0;
            }
        }
        self.k = k_end;
        end
    }

    /// The index of the first sample time after `t` (`k / rate > t`).
    fn sample_after(&self, t: f64) -> u64 {
        let mut k = (t * self.rate_hz).floor().max(0.0) as u64;
        while k > 0 && k as f64 / self.rate_hz > t {
            k -= 1;
        }
        while k as f64 / self.rate_hz <= t {
            k += 1;
        }
        k
    }
}
