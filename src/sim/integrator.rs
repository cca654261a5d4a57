//! Adaptive Dormand-Prince 5(4) integrator with the standard 4th-order dense output and event
//! location on the dense output.
//!
//! - Fixed-size state ([`State`], `[f64; MAX_DIM]` with a dimension `n`): stepping allocates
//!   nothing. The right-hand side is a generic [`Rhs`], so it is monomorphised (no dynamic
//!   dispatch per step).
//! - FSAL: the last stage of an accepted step is the first stage of the next; 6 evaluations per
//!   accepted step.
//! - Step-size control as in Hairer, Norsett & Wanner's DOPRI5: mixed error
//!   `atol + rtol*max(|y0|, |y1|)`, RMS norm, safety 0.9, factor limits [0.2, 10], PI control
//!   (beta = 0.04), no growth right after a rejection.
//! - Dense output: the continuous extension of DOPRI5 (`contd5`), valid on the last step.
//! - Events: [`Dopri5::locate`] finds the root of an event function of `(t, x)` on the dense
//!   output (Illinois method), returning a bracket; the caller picks the side it needs.
//!
//! Everything is deterministic: the same inputs give bit-identical results.

// Index loops over the stages read like the method's formulas.
#![allow(clippy::needless_range_loop)]

pub use crate::model::structure::MAX_DIM;

/// The integrator's state vector (only the first `n` entries are used).
pub type State = [f64; MAX_DIM];

/// A right-hand side `dx = f(t, x)`.
pub trait Rhs {
    fn eval(&mut self, t: f64, x: &State, dx: &mut State);

    /// [`Rhs::eval`] on a state of exactly `N` entries, where `N` is the dimension (or
    /// `N == MAX_DIM`, the general case). The integrator's monomorphised steps call this, so an
    /// implementation can work on the short arrays directly; the default pads them to a
    /// [`State`] (zeros beyond `N`) and calls [`Rhs::eval`].
    #[inline]
    fn eval_fixed<const N: usize>(&mut self, t: f64, x: &[f64; N], dx: &mut [f64; N]) {
        if let (Ok(xs), Ok(ds)) = (
            <&State>::try_from(&x[..]),
            <&mut State>::try_from(&mut dx[..]),
        ) {
            return self.eval(t, xs, ds);
        }
        let mut xs = [0.0; MAX_DIM];
        xs[..N].copy_from_slice(x);
        let mut ds = [0.0; MAX_DIM];
        self.eval(t, &xs, &mut ds);
        dx.copy_from_slice(&ds[..N]);
    }
}

impl<F: FnMut(f64, &State, &mut State)> Rhs for F {
    #[inline]
    fn eval(&mut self, t: f64, x: &State, dx: &mut State) {
        self(t, x, dx)
    }
}

/// Error tolerances and the largest step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (in the units of each state).
    pub atol: f64,
    /// Largest step, s.
    pub max_step_s: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            rtol: 1e-8,
            atol: 1e-10,
            max_step_s: 0.05,
        }
    }
}

impl Tolerances {
    /// Checks the tolerances, naming the bad field.
    pub fn validate(&self) -> Result<(), ToleranceError> {
        let bad = |field, must, value| Err(ToleranceError { field, must, value });
        if !(self.rtol.is_finite() && self.rtol > 0.0 && self.rtol < 1.0) {
            return bad("rtol", "in (0, 1)", self.rtol);
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return bad("atol", "positive", self.atol);
        }
        if !(self.max_step_s.is_finite() && self.max_step_s > 0.0) {
            return bad("max_step_s", "positive", self.max_step_s);
        }
        Ok(())
    }
}

/// A tolerance out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("tolerances.{field} must be {must}, got {value}")]
pub struct ToleranceError {
    pub field: &'static str,
    pub must: &'static str,
    pub value: f64,
}

/// Integration statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand side evaluations.
    pub rhs_evals: u64,
    /// Events located (mode switches).
    pub events: u64,
    /// Restarts (after an event or an external change of state).
    pub restarts: u64,
}

// Dormand-Prince 5(4) coefficients.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Hairer's contd5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;

/// Dormand-Prince 5(4) with dense output. `t`/`x` are the end of the last accepted step; the
/// dense output covers `[t_old, t]`.
#[derive(Debug, Clone)]
pub struct Dopri5 {
    n: usize,
    tol: Tolerances,
    t: f64,
    x: State,
    /// f(t, x) (FSAL).
    k1: State,
    /// Proposed next step.
    h: f64,
    /// The PI controller's memory, `SAFETY * err_old^BETA` (`err_old` the last accepted
    /// step's error norm, at least 1e-4).
    pi_memory: f64,
    last_rejected: bool,
    t_old: f64,
    h_used: f64,
    rcont: [State; 5],
    stats: Stats,
    /// Each state's weight in the error norm (1 unless [`Dopri5::set_error_weight`] says).
    weight: State,
}

impl Dopri5 {
    /// Starts at `(t0, x0)` with dimension `n` (1..=MAX_DIM).
    pub fn new<R: Rhs>(n: usize, t0: f64, x0: &State, tol: Tolerances, rhs: &mut R) -> Dopri5 {
        assert!((1..=MAX_DIM).contains(&n), "state dimension 1..={MAX_DIM}");
        let mut s = Dopri5 {
            n,
            tol,
            t: t0,
            x: *x0,
            k1: [0.0; MAX_DIM],
            h: 0.0,
            pi_memory: pi_memory(1e-8),
            last_rejected: false,
            t_old: t0,
            h_used: 1.0,
            rcont: [[0.0; MAX_DIM]; 5],
            stats: Stats::default(),
            weight: [1.0; MAX_DIM],
        };
        s.restart(n, t0, x0, rhs);
        s
    }

    /// Restarts at a new state (after a discontinuity): evaluates f there, keeps the last step
    /// size as the first guess (or estimates one). The dense output collapses to the point.
    /// The right-hand side's last evaluation is at `(t, x)` when this returns, and after
    /// [`Dopri5::step`] it is at the new `(t, x)` (FSAL).
    pub fn restart<R: Rhs>(&mut self, n: usize, t: f64, x: &State, rhs: &mut R) {
        assert!((1..=MAX_DIM).contains(&n), "state dimension 1..={MAX_DIM}");
        self.n = n;
        self.t = t;
        self.x = *x;
        rhs.eval(t, &self.x, &mut self.k1);
        self.stats.rhs_evals += 1;
        self.stats.restarts += 1;
        self.t_old = t;
        self.h_used = 1.0;
        self.rcont = [[0.0; MAX_DIM]; 5];
        self.rcont[0] = self.x;
        self.last_rejected = false;
        self.pi_memory = pi_memory(1e-8);
        if self.h.is_nan() || self.h <= 0.0 {
            self.h = self.initial_step(rhs);
            // Leave the right-hand side's last evaluation at the start point.
            rhs.eval(t, &self.x, &mut self.k1);
            self.stats.rhs_evals += 1;
        }
    }

    /// Hairer's starting step estimate.
    fn initial_step<R: Rhs>(&mut self, rhs: &mut R) -> f64 {
        let n = self.n;
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..n {
            let sk = self.tol.atol + self.tol.rtol * self.x[i].abs();
            dnf += (self.k1[i] / sk).powi(2);
            dny += (self.x[i] / sk).powi(2);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            0.01 * (dny / dnf).sqrt()
        };
        h = h.min(self.tol.max_step_s);
        let mut y1 = [0.0; MAX_DIM];
        for i in 0..n {
            y1[i] = self.x[i] + h * self.k1[i];
        }
        let mut f1 = [0.0; MAX_DIM];
        rhs.eval(self.t + h, &y1, &mut f1);
        self.stats.rhs_evals += 1;
        let mut der2 = 0.0;
        for i in 0..n {
            let sk = self.tol.atol + self.tol.rtol * self.x[i].abs();
            der2 += ((f1[i] - self.k1[i]) / sk).powi(2);
        }
        let der2 = der2.sqrt() / h;
        let der12 = der2.max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (1e-6f64).max(h * 1e-3)
        } else {
            (0.01 / der12).powf(0.2)
        };
        (100.0 * h).min(h1).min(self.tol.max_step_s)
    }

    pub fn dim(&self) -> usize {
        self.n
    }
    /// End of the last accepted step.
    pub fn t(&self) -> f64 {
        self.t
    }
    /// Start of the last accepted step (the dense output covers `[t_old, t]`).
    pub fn t_old(&self) -> f64 {
        self.t_old
    }
    /// State at [`Dopri5::t`].
    pub fn x(&self) -> &State {
        &self.x
    }
    /// f at [`Dopri5::t`].
    pub fn dx(&self) -> &State {
        &self.k1
    }
    pub fn stats(&self) -> Stats {
        self.stats
    }
    /// Counts a located event in the statistics.
    pub fn count_event(&mut self) {
        self.stats.events += 1;
    }
    pub fn tolerances(&self) -> Tolerances {
        self.tol
    }
    pub fn set_tolerances(&mut self, tol: Tolerances) {
        self.tol = tol;
        self.h = self.h.min(tol.max_step_s);
    }
    /// Ends the last step early at `t` in `[t_old, t]` with state `x` (an event). The dense
    /// output stays valid on `[t_old, t]`; restart before stepping on.
    pub fn truncate(&mut self, t: f64, x: &State) {
        self.t = t;
        self.x = *x;
    }

    /// Weighs the error of the states from index `from` on by `w` (those before it by 1): a
    /// weight below 1 loosens their tolerances by its inverse. The weights of 1 leave the
    /// steps exactly as without them.
    pub fn set_error_weight(&mut self, from: usize, w: f64) {
        for (i, v) in self.weight.iter_mut().enumerate() {
            *v = if i >= from { w } else { 1.0 };
        }
    }

    /// The step the controller proposes next.
    pub fn proposed_step(&self) -> f64 {
        self.h
    }

    /// Takes one accepted step, not going beyond `t_stop` (> t). Rejected attempts are retried
    /// with smaller steps. Returns the accepted step size.
    pub fn step<R: Rhs>(&mut self, rhs: &mut R, t_stop: f64) -> f64 {
        // Monomorphised loops for the common dimensions (section models 4, section-6.2 6,
        // Peters N = 6: 10; a gust lift model's or a moving flap's two states 8, 12 and 14).
        match self.n {
            4 => self.step_n::<R, 4>(rhs, t_stop),
            6 => self.step_n::<R, 6>(rhs, t_stop),
            8 => self.step_n::<R, 8>(rhs, t_stop),
            10 => self.step_n::<R, 10>(rhs, t_stop),
            12 => self.step_n::<R, 12>(rhs, t_stop),
            14 => self.step_n::<R, 14>(rhs, t_stop),
            _ => self.step_n::<R, MAX_DIM>(rhs, t_stop),
        }
    }

    /// One step on `N`-entry arrays. `N < MAX_DIM` is the dimension itself (loops of known
    /// length, no padding); `N == MAX_DIM` is the general case, with loops over `n`.
    #[inline(always)]
    fn step_n<R: Rhs, const N: usize>(&mut self, rhs: &mut R, t_stop: f64) -> f64 {
        let n = if N < MAX_DIM { N } else { self.n.min(MAX_DIM) };
        debug_assert_eq!(n, self.n);
        let mut k2 = [0.0; N];
        let mut k3 = [0.0; N];
        let mut k4 = [0.0; N];
        let mut k5 = [0.0; N];
        let mut k6 = [0.0; N];
        let mut k7 = [0.0; N];
        let mut y = [0.0; N];
        let mut y1 = [0.0; N];
        let k1: [f64; N] = head(&self.k1);
        let x: [f64; N] = head(&self.x);
        let t = self.t;
        let min_step = 1e-14 * t.abs().max(1.0);
        loop {
            let mut h = self.h.min(self.tol.max_step_s);
            let mut clipped = false;
            if t + h >= t_stop {
                h = t_stop - t;
                clipped = true;
            }
            // Each stage's newest slope enters last, as one product added to a sum formed
            // while it was being evaluated: the stages run one after another, so this keeps
            // the chain from one evaluation to the next short.
            for i in 0..n {
                y[i] = x[i] + h * A21 * k1[i];
            }
            rhs.eval_fixed(t + C2 * h, &y, &mut k2);
            for i in 0..n {
                y[i] = (x[i] + h * (A31 * k1[i])) + (h * A32) * k2[i];
            }
            rhs.eval_fixed(t + C3 * h, &y, &mut k3);
            for i in 0..n {
                y[i] = (x[i] + h * (A41 * k1[i] + A42 * k2[i])) + (h * A43) * k3[i];
            }
            rhs.eval_fixed(t + C4 * h, &y, &mut k4);
            for i in 0..n {
                y[i] = (x[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i])) + (h * A54) * k4[i];
            }
            rhs.eval_fixed(t + C5 * h, &y, &mut k5);
            for i in 0..n {
                y[i] = (x[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i]))
                    + (h * A65) * k5[i];
            }
            let t_new = if clipped { t_stop } else { t + h };
            rhs.eval_fixed(t_new, &y, &mut k6);
            for i in 0..n {
                y1[i] = (x[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i]))
                    + (h * A76) * k6[i];
            }
            // The error weights depend on y1 only, so their reciprocals are ready before k7.
            let mut inv_sk = [0.0; N];
            for i in 0..n {
                inv_sk[i] =
                    self.weight[i] / (self.tol.atol + self.tol.rtol * x[i].abs().max(y1[i].abs()));
            }
            rhs.eval_fixed(t_new, &y1, &mut k7);
            self.stats.rhs_evals += 6;
            // Mean square of the scaled error (the RMS norm squared: no square root on the
            // path from the last stage to the next step size).
            let mut err2 = 0.0;
            for i in 0..n {
                let e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i])
                    + (h * E7) * k7[i];
                let r = e * inv_sk[i];
                err2 += r * r;
            }
            let err2 = err2 * (1.0 / n as f64);
            // err^-(0.2 - 0.75*BETA): Hairer's fac11, inverted so that the new step is a product.
            let grow = if err2 > 1e-300 {
                pow_approx(err2, -0.5 * (0.2 - BETA * 0.75))
            } else {
                f64::INFINITY
            };
            // A NaN error (the right-hand side overflowed) never shrinks the step: take the
            // step, so that the caller sees the non-finite state, instead of retrying forever.
            if err2 <= 1.0 || h <= min_step || err2.is_nan() {
                // PI controller: h * SAFETY * err_old^BETA / err^(0.2 - 0.75*BETA), the factor
                // within [FAC_MIN, FAC_MAX].
                let mut h_new = h * (self.pi_memory * grow).clamp(FAC_MIN, FAC_MAX);
                if self.last_rejected {
                    h_new = h_new.min(h);
                }
                self.pi_memory = pi_memory(err2);
                self.last_rejected = false;
                // Dense output.
                for i in 0..n {
                    let ydiff = y1[i] - x[i];
                    let bspl = h * k1[i] - ydiff;
                    self.rcont[0][i] = x[i];
                    self.rcont[1][i] = ydiff;
                    self.rcont[2][i] = bspl;
                    self.rcont[3][i] = ydiff - h * k7[i] - bspl;
                    self.rcont[4][i] = h
                        * (D1 * k1[i]
                            + D3 * k3[i]
                            + D4 * k4[i]
                            + D5 * k5[i]
                            + D6 * k6[i]
                            + D7 * k7[i]);
                }
                self.t_old = t;
                self.h_used = h;
                self.t = t_new;
                self.x[..N].copy_from_slice(&y1);
                self.k1[..N].copy_from_slice(&k7);
                // A step clipped to t_stop says little about the natural step: keep the larger.
                self.h = if clipped { h_new.max(self.h) } else { h_new };
                self.stats.steps += 1;
                return h;
            }
            self.stats.rejected += 1;
            self.h = h * (SAFETY * grow).max(FAC_MIN);
            self.last_rejected = true;
        }
    }

    /// Position `th = (t - t_old)/h` within the last step and `1 - th`.
    #[inline(always)]
    fn theta(&self, t: f64) -> (f64, f64) {
        let th = (t - self.t_old) / self.h_used;
        (th, 1.0 - th)
    }

    /// The dense output polynomial of component `i` at `theta`.
    #[inline(always)]
    fn poly(&self, (th, th1): (f64, f64), i: usize) -> f64 {
        let r = &self.rcont;
        r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])))
    }

    /// The time derivative of the dense output polynomial of component `i` at `theta`.
    #[inline(always)]
    fn poly_rate(&self, (u, v): (f64, f64), i: usize) -> f64 {
        let r = &self.rcont;
        let c = r[3][i] + v * r[4][i];
        let b = r[2][i] + u * c;
        let a = r[1][i] + v * b;
        let db = c - u * r[4][i];
        let da = -b + v * db;
        (a + u * da) / self.h_used
    }

    /// Dense output of component `i` at `t` in `[t_old, t]`.
    #[inline]
    pub fn dense_component(&self, i: usize, t: f64) -> f64 {
        self.poly(self.theta(t), i)
    }

    /// Time derivative of the dense output of component `i` at `t` in `(t_old, t]` (of the
    /// last step taken; not valid right after a restart, when no step spans `t`).
    #[inline]
    pub fn dense_rate(&self, i: usize, t: f64) -> f64 {
        self.poly_rate(self.theta(t), i)
    }

    /// Dense output of the whole state at `t` in `[t_old, t]`. At `t` exactly it returns the
    /// step's end state bit for bit.
    #[inline]
    pub fn dense(&self, t: f64, out: &mut State) {
        if t == self.t {
            *out = self.x;
            return;
        }
        let th = self.theta(t);
        for i in 0..self.n {
            out[i] = self.poly(th, i);
        }
    }

    /// The first `M` components of [`Dopri5::dense`] and the [`Dopri5::dense_rate`] of the
    /// components `rates`, at `t` in `(t_old, t]`, in one pass (bit for bit the same values).
    /// `M` must not exceed the dimension.
    #[inline]
    pub fn dense_head_and_rates<const M: usize, const R: usize>(
        &self,
        t: f64,
        rates: [usize; R],
    ) -> ([f64; M], [f64; R]) {
        debug_assert!(M <= self.n);
        let th = self.theta(t);
        let x: [f64; M] = if t == self.t {
            head(&self.x)
        } else {
            std::array::from_fn(|i| self.poly(th, i))
        };
        (x, rates.map(|i| self.poly_rate(th, i)))
    }

    /// Locates a root of `g(t, x(t))` on the last step's dense output, given `g` at both ends of
    /// `[a, b]` (a subinterval of `[t_old, t]`) with `ga` and `gb` of opposite signs (or `gb`
    /// zero). Illinois method, to a bracket narrower than `t_tol`. Returns the bracket
    /// `(t_before, t_after)`: `g` has the sign of `ga` at `t_before` and not at `t_after`.
    pub fn locate<G: FnMut(f64, &State) -> f64>(
        &self,
        mut g: G,
        a: f64,
        ga: f64,
        b: f64,
        gb: f64,
        t_tol: f64,
    ) -> (f64, f64) {
        locate_root(
            |t| {
                let mut x = [0.0; MAX_DIM];
                self.dense(t, &mut x);
                g(t, &x)
            },
            a,
            ga,
            b,
            gb,
            t_tol,
        )
    }
}

/// The first `N` entries of a state.
#[inline(always)]
fn head<const N: usize>(x: &State) -> [f64; N] {
    let mut out = [0.0; N];
    out.copy_from_slice(&x[..N]);
    out
}

/// `SAFETY * err^BETA` from the squared error norm (`err` at least 1e-4).
#[inline]
fn pi_memory(err2: f64) -> f64 {
    SAFETY * pow_approx(err2.max(1e-8), 0.5 * BETA)
}

/// `x^p` for the step-size controller, good to about 1e-4 relative (a smooth, deterministic
/// stand-in for `powf`, several times cheaper). Returns 0 for `x <= 1e-300`.
#[inline]
pub fn pow_approx(x: f64, p: f64) -> f64 {
    if x.is_nan() || x <= 1e-300 {
        return 0.0;
    }
    if !x.is_finite() {
        return f64::INFINITY;
    }
    // log2(x) = e + log2(m), m in [1, 2); ln m = 2 atanh(s), s = (m - 1)/(m + 1) <= 1/3.
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | (1023u64 << 52));
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let s4 = s2 * s2;
    // The series' terms paired (Estrin) for a shorter dependency chain than Horner's.
    let ln_m = 2.0 * s * ((1.0 + s2 * (1.0 / 3.0)) + s4 * (1.0 / 5.0 + s2 * (1.0 / 7.0)));
    let y = p * (e as f64 + ln_m * std::f64::consts::LOG2_E);
    // 2^y = 2^k * e^(f ln 2), f in [0, 1).
    let k = y.floor();
    let f = (y - k) * std::f64::consts::LN_2;
    let f2 = f * f;
    let ef = (1.0 + f)
        + f2 * ((0.5 + f * (1.0 / 6.0))
            + f2 * ((1.0 / 24.0 + f * (1.0 / 120.0)) + f2 * (1.0 / 720.0)));
    let k = (k as i64).clamp(-1022, 1023);
    ef * f64::from_bits(((k + 1023) as u64) << 52)
}

/// Illinois (modified regula falsi) root bracketing of a scalar function on `[a, b]` where
/// `fa` is nonzero and `fb` has the other sign or is zero. Returns `(t_before, t_after)`:
/// `f(t_before)` has the sign of `fa`, `f(t_after)` does not, and they are within `t_tol`
/// (or the iteration limit of 100 is reached).
pub fn locate_root<F: FnMut(f64) -> f64>(
    mut f: F,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
    t_tol: f64,
) -> (f64, f64) {
    let sa = fa > 0.0;
    let mut side = 0i8;
    for _ in 0..100 {
        if b - a <= t_tol {
            break;
        }
        let mut c = b - fb * (b - a) / (fb - fa);
        // Keep strictly inside, and bisect when regula falsi stalls against an end.
        let span = b - a;
        if !(c > a + 0.01 * t_tol && c < b - 0.01 * t_tol && c.is_finite()) {
            c = a + 0.5 * span;
        }
        let fc = f(c);
        if (fc > 0.0) == sa && fc != 0.0 {
            a = c;
            fa = fc;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            fb = fc;
            if fc == 0.0 {
                break;
            }
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    (a, b)
}
