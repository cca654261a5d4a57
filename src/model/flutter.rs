//! Flutter by the p-method (PHYSICS.md, "Flutter by the p-method"; dissertation section 6.1).
//!
//! The linearised section (linear pitch stiffness, viscous damping in both axes) is cast as
//! `x' = A(U) x` with `x = [h, hdot, alpha, alphadot, lambda...]`; at each speed of a grid the
//! eigenvalues of `A(U)` are computed ([`super::eigen`]) and **tracked** from speed to speed:
//! each mode is matched to the eigenvalue nearest its prediction (linear extrapolation from the
//! two previous speeds) by an optimal assignment (Hungarian method), so modes keep their
//! identity through frequency crossings and veerings instead of being re-sorted per speed.
//!
//! The flutter speed is the lowest speed at which an oscillatory mode's real part crosses zero
//! from below; it is located by bisection between grid speeds, re-evaluating the eigenvalues.
//! A real part counts as positive only above `crossing_tol * |lambda|`: undamped models
//! (quasi-static aerodynamics without structural damping) have real parts that are zero to
//! rounding below flutter, and their flutter is the coalescence of two frequencies.
//! A real eigenvalue crossing zero (static divergence) is reported separately.
//!
//! Damping in the V-g table is given both as the real part of the eigenvalue, 1/s (positive:
//! growing), and as the damping ratio `zeta = -Re(lambda)/|lambda|` (positive: decaying).

use super::aero::{AeroKind, AeroModel, MAX_LAG_STATES};
use super::eigen::{self, EigenError};
use super::profile::Profile;
use super::structure::{Constraints, Inputs, MAX_DIM, ModelConfig, System};
use nalgebra::Complex;
use serde::Serialize;
use std::f64::consts::TAU;
use std::fmt;

/// Default relative tolerance on a positive real part: `Re > 1e-9 * |lambda|` is unstable.
pub const DEFAULT_CROSSING_TOL: f64 = 1e-9;
/// Most speeds a range may hold.
pub const MAX_SPEEDS: usize = 1_000_000;

/// What went wrong in a flutter analysis.
#[derive(Debug, Clone, PartialEq)]
pub enum FlutterError {
    /// The speed range is unusable; the message names the part at fault.
    BadRange(String),
    /// The number of Peters lag states is out of range.
    LagStates(usize),
    /// The eigenvalue solver failed at a speed.
    Eigen { speed: f64, error: EigenError },
}

impl fmt::Display for FlutterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FlutterError::BadRange(m) => write!(f, "speed range: {m}"),
            FlutterError::LagStates(n) => write!(
                f,
                "Peters lag states: N = {n} is out of range; use 1 to {MAX_LAG_STATES}"
            ),
            FlutterError::Eigen { speed, error } => {
                write!(f, "eigenvalues at U = {speed}: {error}")
            }
        }
    }
}

impl std::error::Error for FlutterError {}

/// An evenly spaced grid of speeds `from, from + step, ...`, ending at `to` (included).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedRange {
    pub from: f64,
    pub to: f64,
    pub step: f64,
}

impl SpeedRange {
    /// Checks `0 <= from < to`, `step > 0`, all finite, and at most [`MAX_SPEEDS`] speeds.
    pub fn new(from: f64, to: f64, step: f64) -> Result<SpeedRange, FlutterError> {
        let bad = |m: String| Err(FlutterError::BadRange(m));
        for (name, v) in [("FROM", from), ("TO", to), ("STEP", step)] {
            if !v.is_finite() {
                return bad(format!("{name} must be a finite number, got {v}"));
            }
        }
        if from < 0.0 {
            return bad(format!("FROM must not be negative, got {from}"));
        }
        if from >= to {
            return bad(format!("FROM ({from}) must be less than TO ({to})"));
        }
        if step <= 0.0 {
            return bad(format!("STEP must be positive, got {step}"));
        }
        let intervals = (to - from) / step;
        if intervals + 2.0 > MAX_SPEEDS as f64 {
            return bad(format!(
                "{from}:{to}:{step} holds about {intervals:.0} speeds; at most {MAX_SPEEDS} allowed"
            ));
        }
        Ok(SpeedRange { from, to, step })
    }

    /// Re-checks a range built field by field.
    pub fn validate(&self) -> Result<(), FlutterError> {
        SpeedRange::new(self.from, self.to, self.step).map(|_| ())
    }

    /// Number of speeds in the grid.
    pub fn len(&self) -> usize {
        let k = ((self.to - self.from) / self.step + 1e-9).floor() as usize;
        let last = self.from + k as f64 * self.step;
        if self.to - last > 1e-9 * self.step {
            k + 2
        } else {
            k + 1
        }
    }

    /// Never empty (`from < to`); present for completeness.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The `i`-th speed (the last is `to`).
    pub fn speed(&self, i: usize) -> f64 {
        if i + 1 >= self.len() {
            self.to
        } else {
            self.from + i as f64 * self.step
        }
    }

    /// All speeds.
    pub fn speeds(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.len()).map(|i| self.speed(i))
    }
}

/// The flutter point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlutterResult {
    /// Flutter speed U_F, profile units (m/s; U/(b w_a) for nondimensional profiles).
    pub flutter_speed: f64,
    /// U_F / (b * omega_alpha).
    pub reduced_speed: f64,
    /// Flutter frequency Im(lambda)/(2 pi), Hz (per unit time for nondimensional profiles).
    pub frequency_hz: f64,
    /// Omega_F / omega_alpha.
    pub frequency_ratio: f64,
    /// Index of the mode that goes unstable (tracked-mode index, see [`VgTable`]).
    pub mode: usize,
}

/// Static divergence: a real eigenvalue crossing zero.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DivergenceResult {
    /// Divergence speed, profile units.
    pub divergence_speed: f64,
    /// U_D / (b * omega_alpha).
    pub reduced_speed: f64,
    /// Index of the tracked mode.
    pub mode: usize,
}

/// One mode at one speed, as printed in the V-g / V-f table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModePoint {
    pub speed: f64,
    /// Tracked-mode index.
    pub mode: usize,
    /// Im(lambda)/(2 pi), Hz; zero when the mode is (momentarily) non-oscillatory.
    pub frequency_hz: f64,
    /// Re(lambda), 1/s: positive means growing.
    pub real_part: f64,
    /// Re(lambda)/omega_alpha.
    pub real_over_omega_alpha: f64,
    /// zeta = -Re(lambda)/|lambda|: positive means decaying.
    pub damping_ratio: f64,
    /// Im(lambda), rad/s.
    pub imag_part: f64,
}

/// Tracked eigenvalues over the speed grid: `eigenvalues[i * n_modes + m]` is mode `m` at
/// speed `i`. All `n_modes` eigenvalues are tracked (conjugates and real aerodynamic lag roots
/// included); `modes` lists the oscillatory ones (imaginary part positive at some speed),
/// which the V-g / V-f table shows. Modes are numbered at the first speed: first the
/// `structural` modes, those nearest the wind-off (U = 0) structural eigenvalues, by
/// increasing wind-off frequency; then the other oscillatory ones (aerodynamic, e.g. a
/// Peters inflow pair) by increasing frequency; then the real ones by decreasing real part;
/// then the conjugates in the order of their partners.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VgTable {
    pub speeds: Vec<f64>,
    pub n_modes: usize,
    pub eigenvalues: Vec<Complex<f64>>,
    pub modes: Vec<usize>,
    /// Modes `0..structural` are the structural ones.
    pub structural: usize,
    pub omega_alpha: f64,
}

impl VgTable {
    pub fn eigenvalue(&self, speed_index: usize, mode: usize) -> Complex<f64> {
        self.eigenvalues[speed_index * self.n_modes + mode]
    }

    /// Mode `mode` at speed `speed_index`.
    pub fn point(&self, speed_index: usize, mode: usize) -> ModePoint {
        let l = self.eigenvalue(speed_index, mode);
        let norm = l.norm();
        ModePoint {
            speed: self.speeds[speed_index],
            mode,
            frequency_hz: l.im.max(0.0) / TAU,
            real_part: l.re,
            real_over_omega_alpha: l.re / self.omega_alpha,
            damping_ratio: if norm > 0.0 { -l.re / norm } else { 0.0 },
            imag_part: l.im,
        }
    }

    /// The shown modes at one speed.
    pub fn row(&self, speed_index: usize) -> impl Iterator<Item = ModePoint> + '_ {
        self.modes.iter().map(move |&m| self.point(speed_index, m))
    }
}

/// The result of a p-method sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct FlutterAnalysis {
    pub model: AeroModel,
    pub range: SpeedRange,
    pub table: VgTable,
    pub flutter: Option<FlutterResult>,
    pub divergence: Option<DivergenceResult>,
    /// A mode is already unstable (oscillatory or real) at the first speed: the crossing, if
    /// any, lies below the range, and is not reported as `flutter`/`divergence`.
    pub unstable_at_start: bool,
}

type Eig = [Complex<f64>; MAX_DIM];
const ZERO: Complex<f64> = Complex { re: 0.0, im: 0.0 };

/// Matches eigenvalue sets from speed to speed. Allocation-free; order at most `MAX_DIM`.
#[derive(Debug, Clone)]
pub struct ModeTracker {
    n: usize,
    count: usize,
    /// Reference eigenvalues (Im > 0) that number the first speed's modes, and how many.
    reference: Eig,
    n_reference: usize,
    /// How many leading modes matched a reference at the first speed.
    matched: usize,
    prev: [Eig; 2],
    speeds: [f64; 2],
}

impl ModeTracker {
    pub fn new(n: usize) -> ModeTracker {
        assert!(n <= MAX_DIM, "at most {MAX_DIM} modes");
        ModeTracker {
            n,
            count: 0,
            reference: [ZERO; MAX_DIM],
            n_reference: 0,
            matched: 0,
            prev: [[ZERO; MAX_DIM]; 2],
            speeds: [0.0; 2],
        }
    }

    /// Numbers the first speed's modes after `reference` (e.g. the wind-off structural
    /// eigenvalues; those with Im > 0 are used): the oscillatory eigenvalues nearest to them
    /// (optimal assignment) become modes `0..k` in the order of the reference frequencies,
    /// before the other oscillatory ones.
    pub fn with_reference(mut self, reference: &[Complex<f64>]) -> ModeTracker {
        let mut k = 0;
        for &z in reference {
            if z.im > 0.0 && k < MAX_DIM {
                self.reference[k] = z;
                k += 1;
            }
        }
        self.reference[..k].sort_by(canonical_order);
        self.n_reference = k;
        self
    }

    /// Number of leading modes matched to the reference at the first speed.
    pub fn matched(&self) -> usize {
        self.matched
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.count = 0;
    }

    /// Predicted eigenvalue of every mode at `speed` (empty before the first push).
    fn predict(&self, speed: f64, out: &mut [Complex<f64>]) {
        let n = self.n;
        match self.count {
            0 => {}
            1 => out[..n].copy_from_slice(&self.prev[1][..n]),
            _ => {
                let (u0, u1) = (self.speeds[0], self.speeds[1]);
                let f = if u1 != u0 {
                    (speed - u1) / (u1 - u0)
                } else {
                    0.0
                };
                let (p0, p1) = (&self.prev[0][..n], &self.prev[1][..n]);
                for ((o, a), b) in out[..n].iter_mut().zip(p1).zip(p0) {
                    *o = a + (a - b) * f;
                }
            }
        }
    }

    /// Orders the eigenvalues `eig[..n]` of a new speed as the tracked modes, into `out[..n]`.
    pub fn push(&mut self, speed: f64, eig: &[Complex<f64>], out: &mut [Complex<f64>]) {
        let n = self.n;
        if self.count == 0 {
            self.matched = first_order(&eig[..n], &self.reference[..self.n_reference], out);
        } else {
            let mut pred = [ZERO; MAX_DIM];
            self.predict(speed, &mut pred);
            let mut cost = [0.0; MAX_DIM * MAX_DIM];
            for i in 0..n {
                for j in 0..n {
                    cost[i * n + j] = (pred[i] - eig[j]).norm();
                }
            }
            let mut assign = [0usize; MAX_DIM];
            hungarian(&cost[..n * n], n, n, &mut assign);
            for i in 0..n {
                out[i] = eig[assign[i]];
            }
        }
        self.prev[0] = self.prev[1];
        self.speeds[0] = self.speeds[1];
        self.prev[1][..n].copy_from_slice(&out[..n]);
        self.speeds[1] = speed;
        self.count += 1;
    }
}

/// Orders the first speed's eigenvalues: those matching `reference` first (in its order),
/// the other oscillatory ones by increasing frequency, the real ones by decreasing real part,
/// then the conjugates of the oscillatory ones in the same order. Returns the number matched.
fn first_order(
    eig: &[Complex<f64>],
    reference: &[Complex<f64>],
    out: &mut [Complex<f64>],
) -> usize {
    let n = eig.len();
    let mut sorted = [ZERO; MAX_DIM];
    sorted[..n].copy_from_slice(eig);
    sorted[..n].sort_by(canonical_order);
    let upper = sorted[..n].iter().take_while(|z| z.im > 0.0).count();
    let reals = sorted[upper..n].iter().take_while(|z| z.im == 0.0).count();
    let k = reference.len().min(upper);
    let mut taken = [false; MAX_DIM];
    let mut next = 0;
    if k > 0 {
        let mut cost = [0.0; MAX_DIM * MAX_DIM];
        for (i, r) in reference[..k].iter().enumerate() {
            for j in 0..upper {
                cost[i * upper + j] = (r - sorted[j]).norm();
            }
        }
        let mut assign = [0usize; MAX_DIM];
        hungarian(&cost[..k * upper], k, upper, &mut assign);
        for &j in &assign[..k] {
            out[next] = sorted[j];
            taken[j] = true;
            next += 1;
        }
    }
    for j in 0..upper {
        if !taken[j] {
            out[next] = sorted[j];
            next += 1;
        }
    }
    out[next..next + reals].copy_from_slice(&sorted[upper..upper + reals]);
    next += reals;
    // Conjugates, in the order of their partners; any unpaired ones after.
    let mut lower_taken = [false; MAX_DIM];
    let lower = upper + reals;
    for m in 0..upper {
        let want = out[m].conj();
        let mut best: Option<usize> = None;
        for j in lower..n {
            if !lower_taken[j]
                && best.is_none_or(|b| (sorted[j] - want).norm() < (sorted[b] - want).norm())
            {
                best = Some(j);
            }
        }
        if let Some(b) = best {
            lower_taken[b] = true;
            out[next] = sorted[b];
            next += 1;
        }
    }
    for j in lower..n {
        if !lower_taken[j] {
            out[next] = sorted[j];
            next += 1;
        }
    }
    k
}

/// Oscillatory (Im > 0) by increasing frequency, then real by decreasing real part, then
/// Im < 0 by increasing |Im|.
fn canonical_order(a: &Complex<f64>, b: &Complex<f64>) -> std::cmp::Ordering {
    let class = |z: &Complex<f64>| {
        if z.im > 0.0 {
            0
        } else if z.im == 0.0 {
            1
        } else {
            2
        }
    };
    class(a).cmp(&class(b)).then_with(|| match class(a) {
        0 => a.im.total_cmp(&b.im).then(b.re.total_cmp(&a.re)),
        1 => b.re.total_cmp(&a.re),
        _ => b.im.total_cmp(&a.im).then(b.re.total_cmp(&a.re)),
    })
}

/// Minimum-cost assignment (Hungarian method, O(rows^2 cols)) of `rows <= cols` rows to
/// distinct columns; `cost` is row-major `rows x cols`; row `i` gets column `out[i]`.
fn hungarian(cost: &[f64], rows: usize, cols: usize, out: &mut [usize]) {
    const K: usize = MAX_DIM + 1;
    debug_assert!(rows <= cols && cols <= MAX_DIM);
    let mut u = [0.0f64; K];
    let mut v = [0.0f64; K];
    let mut p = [0usize; K]; // p[j]: row (1-based) assigned to column j
    let mut way = [0usize; K];
    for i in 1..=rows {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = [f64::INFINITY; K];
        let mut used = [false; K];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=cols {
                if !used[j] {
                    let cur = cost[(i0 - 1) * cols + (j - 1)] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=cols {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    for j in 1..=cols {
        if p[j] != 0 {
            out[p[j] - 1] = j - 1;
        }
    }
}

/// The p-method on one profile and aerodynamic model, with its work buffers.
#[derive(Debug, Clone)]
pub struct PMethod {
    system: System,
    model: AeroModel,
    n: usize,
    omega_alpha: f64,
    semichord: f64,
    /// Relative tolerance on a positive real part.
    pub crossing_tol: f64,
    a: [f64; MAX_DIM * MAX_DIM],
    eig: Eig,
    /// Eigenvalues at U = 0 (the structure alone; inflow roots at zero): they number the
    /// structural modes.
    wind_off: Eig,
}

impl PMethod {
    /// The linearised section (linear stiffness, viscous damping) with `aero`.
    pub fn new(profile: &Profile, aero: AeroModel) -> Result<PMethod, FlutterError> {
        if aero.kind == AeroKind::Peters && !(1..=MAX_LAG_STATES).contains(&aero.lag_states) {
            return Err(FlutterError::LagStates(aero.lag_states));
        }
        let system = System::new(profile, ModelConfig::linear(aero));
        let n = system.dim();
        let mut pm = PMethod {
            omega_alpha: system.omega_alpha(),
            semichord: system.semichord(),
            system,
            model: aero,
            n,
            crossing_tol: DEFAULT_CROSSING_TOL,
            a: [0.0; MAX_DIM * MAX_DIM],
            eig: [ZERO; MAX_DIM],
            wind_off: [ZERO; MAX_DIM],
        };
        pm.eigenvalues(0.0)?;
        pm.wind_off = pm.eig;
        Ok(pm)
    }

    /// State dimension (number of eigenvalues).
    pub fn dim(&self) -> usize {
        self.n
    }

    pub fn omega_alpha(&self) -> f64 {
        self.omega_alpha
    }

    /// U / (b * omega_alpha).
    pub fn reduced_speed(&self, speed: f64) -> f64 {
        speed / (self.semichord * self.omega_alpha)
    }

    /// Fills the row-major state matrix A(U) (same construction as
    /// [`System::state_matrix`], without allocating).
    fn fill_matrix(&mut self, speed: f64) {
        let n = self.n;
        let inp = Inputs {
            speed,
            ..Inputs::default()
        };
        let mode = Constraints::default();
        let mut x = [0.0; MAX_DIM];
        let mut dx = [0.0; MAX_DIM];
        for j in 0..n {
            x[..n].fill(0.0);
            x[j] = 1.0;
            self.system.derivatives(&x[..n], &inp, &mode, &mut dx[..n]);
            for (i, d) in dx[..n].iter().enumerate() {
                self.a[i * n + j] = *d;
            }
        }
    }

    /// Eigenvalues of A(U), unordered (conjugate pairs adjacent).
    pub fn eigenvalues(&mut self, speed: f64) -> Result<&[Complex<f64>], FlutterError> {
        self.fill_matrix(speed);
        let n = self.n;
        eigen::eigenvalues_in_place(&mut self.a[..n * n], n, &mut self.eig[..n])
            .map_err(|error| FlutterError::Eigen { speed, error })?;
        Ok(&self.eig[..n])
    }

    fn unstable(&self, l: Complex<f64>) -> bool {
        l.re > self.crossing_tol * l.norm()
    }

    /// The eigenvalue at `speed` nearest to `guess`.
    fn nearest(&mut self, speed: f64, guess: Complex<f64>) -> Result<Complex<f64>, FlutterError> {
        let e = self.eigenvalues(speed)?;
        let mut best = e[0];
        for &z in e {
            if (z - guess).norm() < (best - guess).norm() {
                best = z;
            }
        }
        Ok(best)
    }

    /// Bisection for the speed where a mode, stable at `lo` (eigenvalue `l_lo`) and unstable
    /// at `hi` (`l_hi`), crosses; follows the mode by interpolating between the bracket ends.
    fn locate(
        &mut self,
        (mut lo, mut l_lo): (f64, Complex<f64>),
        (mut hi, mut l_hi): (f64, Complex<f64>),
    ) -> Result<(f64, Complex<f64>), FlutterError> {
        for _ in 0..200 {
            if hi - lo <= 1e-12 * hi.abs().max(1e-300) {
                break;
            }
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            let guess = l_lo + (l_hi - l_lo) * ((mid - lo) / (hi - lo));
            let l = self.nearest(mid, guess)?;
            if self.unstable(l) {
                hi = mid;
                l_hi = l;
            } else {
                lo = mid;
                l_lo = l;
            }
        }
        Ok((0.5 * (lo + hi), l_hi))
    }

    /// Sweeps the range, fills `table` (its buffers are reused) and locates the first flutter
    /// and divergence crossings.
    pub fn analyze_into(
        &mut self,
        range: &SpeedRange,
        table: &mut VgTable,
    ) -> Result<(Option<FlutterResult>, Option<DivergenceResult>), FlutterError> {
        range.validate()?;
        let n = self.n;
        let len = range.len();
        table.n_modes = n;
        table.omega_alpha = self.omega_alpha;
        table.speeds.clear();
        table.speeds.reserve(len);
        table.eigenvalues.clear();
        table.eigenvalues.reserve(len * n);
        table.modes.clear();
        let mut tracker = ModeTracker::new(n).with_reference(&self.wind_off[..n]);
        let mut ordered = [ZERO; MAX_DIM];
        let mut oscillatory = [false; MAX_DIM];
        // First grid crossings: (mode, index of the speed after the crossing).
        let mut flutter_at: Option<(usize, usize)> = None;
        let mut diverge_at: Option<(usize, usize)> = None;
        for i in 0..len {
            let u = range.speed(i);
            self.eigenvalues(u)?;
            let eig = self.eig;
            tracker.push(u, &eig[..n], &mut ordered);
            table.speeds.push(u);
            table.eigenvalues.extend_from_slice(&ordered[..n]);
            for m in 0..n {
                let l = ordered[m];
                if l.im > 0.0 {
                    oscillatory[m] = true;
                }
                if i == 0 {
                    continue;
                }
                let before = table.eigenvalues[(i - 1) * n + m];
                if self.unstable(l) && !self.unstable(before) {
                    if l.im > 0.0 {
                        if flutter_at.is_none() {
                            flutter_at = Some((m, i));
                        }
                    } else if l.im == 0.0 && diverge_at.is_none() {
                        diverge_at = Some((m, i));
                    }
                }
            }
        }
        table.modes.extend((0..n).filter(|&m| oscillatory[m]));
        table.structural = tracker.matched();
        let flutter = match flutter_at {
            Some((m, i)) => {
                let lo = (table.speeds[i - 1], table.eigenvalues[(i - 1) * n + m]);
                let hi = (table.speeds[i], table.eigenvalues[i * n + m]);
                let (u, l) = self.locate(lo, hi)?;
                Some(FlutterResult {
                    flutter_speed: u,
                    reduced_speed: self.reduced_speed(u),
                    frequency_hz: l.im / TAU,
                    frequency_ratio: l.im / self.omega_alpha,
                    mode: m,
                })
            }
            None => None,
        };
        let divergence = match diverge_at {
            Some((m, i)) => {
                let lo = (table.speeds[i - 1], table.eigenvalues[(i - 1) * n + m]);
                let hi = (table.speeds[i], table.eigenvalues[i * n + m]);
                let (u, _) = self.locate(lo, hi)?;
                Some(DivergenceResult {
                    divergence_speed: u,
                    reduced_speed: self.reduced_speed(u),
                    mode: m,
                })
            }
            None => None,
        };
        Ok((flutter, divergence))
    }

    /// Sweeps the range: the V-g / V-f table, flutter and divergence.
    pub fn analyze(&mut self, range: &SpeedRange) -> Result<FlutterAnalysis, FlutterError> {
        let mut table = VgTable::default();
        let (flutter, divergence) = self.analyze_into(range, &mut table)?;
        let unstable_at_start = (0..table.n_modes).any(|m| self.unstable(table.eigenvalue(0, m)));
        Ok(FlutterAnalysis {
            unstable_at_start,
            model: self.model,
            range: *range,
            table,
            flutter,
            divergence,
        })
    }
}

/// One-call p-method: the linearised `profile` with `aero` over `range`.
pub fn analyze(
    profile: &Profile,
    aero: AeroModel,
    range: &SpeedRange,
) -> Result<FlutterAnalysis, FlutterError> {
    PMethod::new(profile, aero)?.analyze(range)
}

/// The default speed grid for a profile: 0.1..30 m/s by 0.05 (dimensional) or 0.01..4 by
/// 0.005 (nondimensional, U/(b w_a)).
pub fn default_range(profile: &Profile) -> SpeedRange {
    if profile.nondimensional {
        SpeedRange {
            from: 0.01,
            to: 4.0,
            step: 0.005,
        }
    } else {
        SpeedRange {
            from: 0.1,
            to: 30.0,
            step: 0.05,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hungarian_finds_the_optimal_assignment() {
        // Greedy would take (0,0)=1 then (1,1)=10: total 11; optimal is 2 + 3 = 5.
        let cost = [1.0, 2.0, 3.0, 10.0];
        let mut out = [0; 2];
        hungarian(&cost, 2, 2, &mut out);
        assert_eq!(out, [1, 0]);
        let cost3 = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0];
        let mut out3 = [0; 3];
        hungarian(&cost3, 3, 3, &mut out3);
        // Rectangular: two rows, three columns.
        let cost23 = [5.0, 1.0, 4.0, 1.0, 2.0, 9.0];
        let mut out23 = [0; 2];
        hungarian(&cost23, 2, 3, &mut out23);
        assert_eq!(out23, [1, 0]);
        assert_eq!(out3, [1, 0, 2]);
    }

    #[test]
    fn speed_range_grid_ends_at_to() {
        let r = SpeedRange::new(1.0, 2.0, 0.3).unwrap();
        let v: Vec<f64> = r.speeds().collect();
        assert_eq!(v.len(), 5);
        assert!((v[3] - 1.9).abs() < 1e-12 && v[4] == 2.0);
        let r = SpeedRange::new(0.0, 1.0, 0.25).unwrap();
        assert_eq!(r.len(), 5);
        assert_eq!(r.speed(4), 1.0);
        assert!(SpeedRange::new(2.0, 1.0, 0.1).is_err());
        assert!(SpeedRange::new(0.0, 1.0, 0.0).is_err());
        assert!(SpeedRange::new(0.0, 1.0, 1e-9).is_err());
        assert!(SpeedRange::new(-1.0, 1.0, 0.1).is_err());
    }

    #[test]
    fn canonical_order_puts_oscillatory_modes_first() {
        let mut v = [
            Complex::new(-1.0, -2.0),
            Complex::new(-3.0, 0.0),
            Complex::new(-0.5, 1.0),
            Complex::new(-1.0, 2.0),
            Complex::new(-0.5, -1.0),
            Complex::new(-0.1, 0.0),
        ];
        v.sort_by(canonical_order);
        let im: Vec<f64> = v.iter().map(|z| z.im).collect();
        assert_eq!(im, [1.0, 2.0, 0.0, 0.0, -1.0, -2.0]);
        assert_eq!(v[2].re, -0.1);
    }
}
