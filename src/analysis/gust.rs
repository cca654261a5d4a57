//! The section's response to harmonic gusts (the dissertation's Fig 46): plunge, pitch, lift
//! and the balance's `F_y` per unit gust angle, frequency by frequency.
//!
//! - [`linear_response`]: the frequency response of the linearised model (linear stiffness,
//!   viscous damping), `H(i omega) = (i omega I - A)^-1 B_g` from its state matrix
//!   ([`System::state_matrix`]) and gust input vector ([`System::gust_input`]), the lift and
//!   `F_y` from its output rows ([`System::linear_outputs`]).
//! - [`simulated_response`]: the same by simulation on the simulated rig (any stiffness and
//!   damping law): a harmonic gust from rest, a wait for the steady response, then the first
//!   harmonic of each signal fitted by least squares over whole gust periods.
//!
//! Phasors: for a gust `alpha_g = A sin(omega t)`, a response of phasor `H` is
//! `|H| A sin(omega t + arg H)`: `|H|` per radian of gust, `arg H` its phase lead.

use crate::model::eigen;
use crate::model::gust::{EQ87_D0, EQ87_D1, EQ87_N0, EQ87_N1, EQ87_SPEED_M_S, Gust};
use crate::model::structure::{ALPHA, H};
use crate::model::{ModelConfig, PitchStiffness, PlungeDamping, Profile, System};
use crate::sim::{RigSim, SimError};
use nalgebra::{Complex, DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::TAU;

/// Decay (relative to the start's transient) the automatic settling time waits for.
pub const SETTLE_DECAY: f64 = 1e-6;
/// Shortest and longest automatic settling time, s.
pub const SETTLE_MIN_S: f64 = 10.0;
pub const SETTLE_MAX_S: f64 = 600.0;
/// Gust periods the steady response is fitted over, by default.
pub const DEFAULT_FIT_CYCLES: usize = 20;

/// Why a gust response cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GustResponseError {
    #[error(
        "the linear gust response needs linear pitch stiffness and viscous plunge damping \
         (got {stiffness} and {damping})"
    )]
    NotLinear {
        stiffness: PitchStiffness,
        damping: PlungeDamping,
    },
    #[error("a gust frequency must be positive and finite, got {0} Hz")]
    BadFrequency(f64),
    #[error("the state matrix at {speed} m/s has no eigenvalues: {reason}")]
    Eigen { speed: f64, reason: String },
    #[error("the simulated rig refused the gust response run: {0}")]
    Sim(#[from] SimError),
    #[error("the simulated rig tripped at {frequency_hz} Hz ({reason}): no steady response to fit")]
    Tripped { frequency_hz: f64, reason: String },
}

/// The response at one gust frequency, per radian of gust angle (see the module doc for the
/// phasor convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponsePoint {
    pub frequency_hz: f64,
    /// Plunge, m per rad of gust.
    pub plunge: Complex<f64>,
    /// Pitch, rad per rad of gust.
    pub pitch: Complex<f64>,
    /// Aerodynamic lift on the wing (up positive), N per rad of gust.
    pub lift: Complex<f64>,
    /// The balance's normal force `F_y` (down positive), N per rad of gust.
    pub balance_fy: Complex<f64>,
}

/// Amplitude and phase of a phasor, in the units of the JSON output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Polar {
    pub amplitude: f64,
    pub phase_deg: f64,
}

/// `|z|` and `arg z` in degrees, in (-180, 180].
pub fn polar(z: Complex<f64>) -> Polar {
    Polar {
        amplitude: z.norm(),
        phase_deg: z.im.atan2(z.re).to_degrees(),
    }
}

/// The linearised model's gust response over a list of frequencies.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearResponse {
    pub speed_m_s: f64,
    pub points: Vec<ResponsePoint>,
    /// All eigenvalues of the state matrix have negative real parts: the responses are the
    /// steady ones a simulation reaches.
    pub stable: bool,
    /// The slowest decay rate of the free motion, 1/s (`-max Re(lambda)`; negative when
    /// unstable).
    pub slowest_decay_per_s: f64,
}

fn check_frequencies(freqs: &[f64]) -> Result<(), GustResponseError> {
    match freqs.iter().find(|f| !(f.is_finite() && **f > 0.0)) {
        Some(f) => Err(GustResponseError::BadFrequency(*f)),
        None => Ok(()),
    }
}

/// The frequency response of the linear system `x' = A x + B_g alpha_g` at `speed` (m/s), at
/// each frequency of `freqs_hz`. `sys` must have linear stiffness and viscous damping (the
/// p-method's linearisation, [`ModelConfig::linear`]).
pub fn linear_response(
    sys: &System,
    speed: f64,
    freqs_hz: &[f64],
) -> Result<LinearResponse, GustResponseError> {
    let cfg = sys.config;
    if cfg.stiffness != PitchStiffness::Linear || cfg.damping != PlungeDamping::Viscous {
        return Err(GustResponseError::NotLinear {
            stiffness: cfg.stiffness,
            damping: cfg.damping,
        });
    }
    check_frequencies(freqs_hz)?;
    let a = sys.state_matrix(speed);
    let b = sys.gust_input(speed);
    let [(c_lift, d_lift), (c_fy, d_fy)] = sys.linear_outputs(speed);
    let eig = eigen::eigenvalues(&a).map_err(|e| GustResponseError::Eigen {
        speed,
        reason: e.to_string(),
    })?;
    let max_re = eig.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max);
    let n = a.nrows();
    let ac: DMatrix<Complex<f64>> = a.map(|v| Complex::new(-v, 0.0));
    let bc: DVector<Complex<f64>> = b.map(|v| Complex::new(v, 0.0));
    let dot = |c: &DVector<f64>, d: f64, x: &DVector<Complex<f64>>| {
        c.iter()
            .zip(x.iter())
            .map(|(ci, xi)| xi * *ci)
            .sum::<Complex<f64>>()
            + d
    };
    let mut points = Vec::with_capacity(freqs_hz.len());
    for &f in freqs_hz {
        let w = TAU * f;
        let mut m = ac.clone();
        for i in 0..n {
            m[(i, i)] += Complex::new(0.0, w);
        }
        let x = m.lu().solve(&bc).ok_or_else(|| GustResponseError::Eigen {
            speed,
            reason: format!("i omega - A is singular at {f} Hz"),
        })?;
        points.push(ResponsePoint {
            frequency_hz: f,
            plunge: x[H],
            pitch: x[ALPHA],
            lift: dot(&c_lift, d_lift, &x),
            balance_fy: dot(&c_fy, d_fy, &x),
        });
    }
    Ok(LinearResponse {
        speed_m_s: speed,
        points,
        stable: max_re < 0.0,
        slowest_decay_per_s: -max_re,
    })
}

/// How a simulated gust response is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPlan {
    /// Gust amplitude, rad.
    pub amplitude_rad: f64,
    /// Time from the gust's start to the fit, s; `None`: long enough for the linearised
    /// model's slowest free motion to decay by [`SETTLE_DECAY`] (within [`SETTLE_MIN_S`] and
    /// [`SETTLE_MAX_S`]).
    pub settle_s: Option<f64>,
    /// Gust periods fitted.
    pub cycles: usize,
}

impl SimPlan {
    pub fn new(amplitude_rad: f64) -> SimPlan {
        SimPlan {
            amplitude_rad,
            settle_s: None,
            cycles: DEFAULT_FIT_CYCLES,
        }
    }
}

/// A simulated point: the first harmonic of each signal per radian of gust, and what the
/// motion did over the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulatedPoint {
    pub response: ResponsePoint,
    /// Half peak-to-peak of the plunge (m) and pitch (rad) over the fit.
    pub plunge_half_p2p_m: f64,
    pub pitch_half_p2p_rad: f64,
    /// Mean plunge (m) and pitch (rad) over the fit.
    pub plunge_mean_m: f64,
    pub pitch_mean_rad: f64,
    /// The settling time used and the time fitted, s.
    pub settle_s: f64,
    pub fit_s: f64,
}

/// Which of a simulated point's responses (plunge, pitch, lift, balance `F_y`) the simulated
/// sensors resolve: an amplitude (at the gust `amplitude_rad`) above half a count of the
/// sensor (the encoders for plunge and pitch, the balance's `F_y` for the two forces). A
/// response below has no phase (a carriage held by its friction does not move: the phase of
/// its fit's rounding error means nothing).
pub fn resolved_by_sensors(profile: &Profile, amplitude_rad: f64, p: &ResponsePoint) -> [bool; 4] {
    let s = &profile.sensors;
    let floors = [
        s.plunge_encoder_m_per_count,
        s.pitch_encoder_rad_per_count,
        s.balance_fy_n_per_count,
        s.balance_fy_n_per_count,
    ];
    let amps = [p.plunge, p.pitch, p.lift, p.balance_fy].map(|z| z.norm() * amplitude_rad.abs());
    std::array::from_fn(|k| amps[k].is_finite() && amps[k] > 0.5 * floors[k])
}

/// The automatic settling time at `speed` for `model`'s linearisation.
pub fn auto_settle_s(profile: &Profile, model: ModelConfig, speed: f64) -> f64 {
    let lin = ModelConfig::linear(model.aero).with_gust(model.gust);
    let sys = System::new(profile, lin);
    let sigma = eigen::eigenvalues(&sys.state_matrix(speed))
        .ok()
        .map(|e| -e.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max))
        .unwrap_or(0.0);
    if sigma > 0.0 {
        (-SETTLE_DECAY.ln() / sigma).clamp(SETTLE_MIN_S, SETTLE_MAX_S)
    } else {
        SETTLE_MAX_S
    }
}

/// Least-squares fit of `y = c + p sin(w t) + q cos(w t)`; returns `(c, p, q)`. The phasor of
/// the first harmonic (the module doc's convention) is `p + i q`.
pub fn fit_harmonic(t: &[f64], y: &[f64], w: f64) -> (f64, f64, f64) {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for (&ti, &yi) in t.iter().zip(y) {
        let (s, c) = (w * ti).sin_cos();
        let v = nalgebra::Vector3::new(1.0, s, c);
        m += v * v.transpose();
        r += v * yi;
    }
    let sol = m.lu().solve(&r).unwrap_or_else(nalgebra::Vector3::zeros);
    (sol[0], sol[1], sol[2])
}

/// The gust response at one frequency by simulation: the rig at rest at `speed`, a harmonic
/// gust of `plan.amplitude_rad` at `freq_hz` from `t = 0`, the first harmonic of plunge,
/// pitch, lift and `F_y` fitted over `plan.cycles` periods after the settling time.
pub fn simulated_point(
    profile: &Profile,
    model: ModelConfig,
    speed: f64,
    freq_hz: f64,
    plan: &SimPlan,
) -> Result<SimulatedPoint, GustResponseError> {
    check_frequencies(&[freq_hz])?;
    let settle = plan
        .settle_s
        .unwrap_or_else(|| auto_settle_s(profile, model, speed));
    let mut rig = RigSim::new(profile, model);
    rig.set_speed(speed)?;
    let gust = Gust::Harmonic {
        freq_hz,
        amp_rad: plan.amplitude_rad,
        phase_rad: 0.0,
    };
    rig.set_gust_input(&gust)?;
    let t0 = rig.time_s();
    rig.run(settle, |_| {});
    let fit_s = plan.cycles.max(1) as f64 / freq_hz;
    let n = (fit_s / rig.sample_period_s()).round().max(3.0) as usize;
    let (m_w, x_w) = (profile.inertia.m_w_kg, profile.inertia.x_w_m);
    let mut t = Vec::with_capacity(n);
    let mut sig: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(n));
    for _ in 0..n {
        let tr = rig.advance();
        t.push(tr.t_s - t0);
        sig[0].push(tr.h_m);
        sig[1].push(tr.alpha_rad);
        // The balance reads F_y = F_hand - L - m_w (hdd + x_w add), hands off.
        sig[2].push(-tr.fy_n - m_w * (tr.hdd_m_s2 + x_w * tr.add_rad_s2));
        sig[3].push(tr.fy_n);
    }
    if let Some(trip) = rig.trip() {
        return Err(GustResponseError::Tripped {
            frequency_hz: freq_hz,
            reason: trip.reason.clone(),
        });
    }
    let w = TAU * freq_hz;
    let a = plan.amplitude_rad;
    let fit: [(f64, Complex<f64>); 4] = std::array::from_fn(|k| {
        let (c, p, q) = fit_harmonic(&t, &sig[k], w);
        (c, Complex::new(p, q) / a)
    });
    let half_p2p = |v: &[f64]| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        0.5 * (hi - lo)
    };
    Ok(SimulatedPoint {
        response: ResponsePoint {
            frequency_hz: freq_hz,
            plunge: fit[0].1,
            pitch: fit[1].1,
            lift: fit[2].1,
            balance_fy: fit[3].1,
        },
        plunge_half_p2p_m: half_p2p(&sig[0]),
        pitch_half_p2p_rad: half_p2p(&sig[1]),
        plunge_mean_m: fit[0].0,
        pitch_mean_rad: fit[1].0,
        settle_s: settle,
        fit_s: n as f64 * rig.sample_period_s(),
    })
}

/// [`simulated_point`] at every frequency, in parallel (the result does not depend on the
/// number of threads), in the order of `freqs_hz`.
pub fn simulated_response(
    profile: &Profile,
    model: ModelConfig,
    speed: f64,
    freqs_hz: &[f64],
    plan: &SimPlan,
) -> Result<Vec<SimulatedPoint>, GustResponseError> {
    check_frequencies(freqs_hz)?;
    freqs_hz
        .par_iter()
        .map(|&f| simulated_point(profile, model, speed, f, plan))
        .collect()
}

/// The frequency of the largest response of the points by `pick` (e.g. the pitch amplitude),
/// refined by a parabola through the largest and its neighbours; `None` when nothing responds
/// (every value zero, negative or not a number: e.g. a carriage stuck by its friction, or
/// points below the noise that the caller gave as NaN).
pub fn peak_frequency(
    points: &[ResponsePoint],
    pick: impl Fn(&ResponsePoint) -> f64,
) -> Option<f64> {
    let v: Vec<f64> = points
        .iter()
        .map(&pick)
        .map(|x| if x.is_nan() { f64::NEG_INFINITY } else { x })
        .collect();
    let i = (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b]))?;
    // No response at all (e.g. a carriage stuck by its friction): no peak.
    if !(v[i].is_finite() && v[i] > 0.0) {
        return None;
    }
    if i == 0 || i + 1 == v.len() || !(v[i - 1].is_finite() && v[i + 1].is_finite()) {
        return Some(points[i].frequency_hz);
    }
    let (f0, f1, f2) = (
        points[i - 1].frequency_hz,
        points[i].frequency_hz,
        points[i + 1].frequency_hz,
    );
    let (y0, y1, y2) = (v[i - 1], v[i], v[i + 1]);
    // Vertex of the parabola through the three points.
    let d0 = (y1 - y0) / (f1 - f0);
    let d1 = (y2 - y1) / (f2 - f1);
    let curv = (d1 - d0) / (f2 - f0);
    if curv >= 0.0 {
        return Some(f1);
    }
    Some((0.5 * (f0 + f1) - d0 / (2.0 * curv)).clamp(f0, f2))
}

/// A second-order gust-to-lift transfer function in the form of eq 87,
/// `G(p) = (n1 p + n0) / (p^2 + d1 p + d0)` in the Laplace variable `p` of the nondimensional
/// time `s = U t / b`, lift in N per degree of gust at [`EQ87_SPEED_M_S`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LiftTransfer {
    pub n1: f64,
    pub n0: f64,
    pub d1: f64,
    pub d0: f64,
}

impl LiftTransfer {
    /// Eq 87's coefficients.
    pub fn eq87() -> LiftTransfer {
        LiftTransfer {
            n1: EQ87_N1,
            n0: EQ87_N0,
            d1: EQ87_D1,
            d0: EQ87_D0,
        }
    }

    /// Kussner's function (Sears-Sparks) in the same form: the quasi-steady lift per degree at
    /// [`EQ87_SPEED_M_S`] (`q_deg`, N/deg) times `p Psi(p) = 0.065/(p + 0.13) + 0.5/(p + 1)`,
    /// i.e. `q_deg (0.565 p + 0.13) / (p^2 + 1.13 p + 0.13)`.
    pub fn kussner(q_deg: f64) -> LiftTransfer {
        LiftTransfer {
            n1: 0.565 * q_deg,
            n0: 0.13 * q_deg,
            d1: 1.13,
            d0: 0.13,
        }
    }

    /// `G(i k)`, N per degree at [`EQ87_SPEED_M_S`].
    pub fn at(&self, k: f64) -> Complex<f64> {
        Complex::new(self.n0, self.n1 * k) / Complex::new(self.d0 - k * k, self.d1 * k)
    }

    /// The steady gain `G(0) = n0/d0`, N/deg.
    pub fn steady_gain(&self) -> f64 {
        self.n0 / self.d0
    }
}

/// The quasi-steady lift per degree of gust at [`EQ87_SPEED_M_S`], N/deg:
/// `CL_alpha rho b s U_id^2 * pi/180` (2.094 N/deg with Table 3).
pub fn quasi_steady_lift_per_deg(profile: &Profile) -> f64 {
    profile.aero.cl_alpha_per_rad
        * profile.air.rho_kg_m3
        * profile.geometry.semichord_m
        * profile.geometry.span_m
        * EQ87_SPEED_M_S
        * EQ87_SPEED_M_S
        * std::f64::consts::PI
        / 180.0
}

/// A measured gust lift per radian of gust `lift` (N/rad) at `freq_hz` and speed `speed` (m/s)
/// on a section of semichord `b` (m), as eq 87 reads: `(k, G)` with `k = omega b / U` and `G`
/// in N per degree scaled to [`EQ87_SPEED_M_S`] by the dynamic pressure.
pub fn eq87_units(lift: Complex<f64>, freq_hz: f64, speed: f64, b: f64) -> (f64, Complex<f64>) {
    let k = TAU * freq_hz * b / speed;
    let scale = (EQ87_SPEED_M_S / speed).powi(2) * std::f64::consts::PI / 180.0;
    (k, lift * scale)
}

/// Why a transfer function could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferFitError {
    #[error("a second-order fit needs at least {need} frequencies, got {got}")]
    TooFew { got: usize, need: usize },
    #[error("point {index} (k = {k}): its noise must be positive and finite, got {sigma}")]
    BadNoise { index: usize, k: f64, sigma: f64 },
    #[error(
        "the fit's equations are singular (the frequencies do not tell the coefficients apart)"
    )]
    Singular,
}

/// Fits `G(p) = (n1 p + n0) / (p^2 + d1 p + d0)` to frequency response points `(k, G(i k))` by
/// Levy's linear least squares: `G (d0 - k^2 + i d1 k) = n0 + i n1 k` is linear in the four
/// coefficients; its real and imaginary parts at every point are the equations. Exact on exact
/// data of a second-order function; with noise it weights each point by `|D(i k)|`.
pub fn fit_lift_transfer(points: &[(f64, Complex<f64>)]) -> Result<LiftTransfer, TransferFitError> {
    if points.len() < 2 {
        return Err(TransferFitError::TooFew {
            got: points.len(),
            need: 2,
        });
    }
    // Unknowns x = [n1, n0, d1, d0]:
    //   re: n0 - Re(G) d0 + k Im(G) d1 = -k^2 Re(G)
    //   im: k n1 - Im(G) d0 - k Re(G) d1 = -k^2 Im(G)
    let n = points.len();
    let mut a = DMatrix::<f64>::zeros(2 * n, 4);
    let mut y = DVector::<f64>::zeros(2 * n);
    for (i, &(k, g)) in points.iter().enumerate() {
        let (re, im) = (2 * i, 2 * i + 1);
        a[(re, 1)] = 1.0;
        a[(re, 2)] = k * g.im;
        a[(re, 3)] = -g.re;
        y[re] = -k * k * g.re;
        a[(im, 0)] = k;
        a[(im, 2)] = -k * g.re;
        a[(im, 3)] = -g.im;
        y[im] = -k * k * g.im;
    }
    // Columns scaled to unit norm before the SVD (the k's are small): least squares that
    // does not square the condition number.
    let norms: Vec<f64> = (0..4).map(|j| a.column(j).norm()).collect();
    if norms.iter().any(|v| *v == 0.0 || !v.is_finite()) {
        return Err(TransferFitError::Singular);
    }
    for (j, nj) in norms.iter().enumerate() {
        a.column_mut(j).scale_mut(1.0 / nj);
    }
    let svd = a.svd(true, true);
    let sv = &svd.singular_values;
    let (smax, smin) = (sv.max(), sv.min());
    if smin.is_nan() || smin <= 1e-12 * smax {
        return Err(TransferFitError::Singular);
    }
    let z = svd.solve(&y, 0.0).map_err(|_| TransferFitError::Singular)?;
    let x: Vec<f64> = (0..4).map(|j| z[j] / norms[j]).collect();
    if x.iter().any(|v| !v.is_finite()) {
        return Err(TransferFitError::Singular);
    }
    Ok(LiftTransfer {
        n1: x[0],
        n0: x[1],
        d1: x[2],
        d0: x[3],
    })
}

/// A transfer function fitted to points with their noise ([`fit_lift_transfer_weighted`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WeightedTransferFit {
    pub fitted: LiftTransfer,
    /// The standard uncertainty (one standard deviation) of each coefficient: from the points'
    /// noise through the fit's Jacobian, scaled by `sqrt(chi2_per_dof)` when the misfit is
    /// larger than the noise explains.
    pub uncertainty: LiftTransfer,
    /// The weighted residuals' chi-square per degree of freedom (about 1 when the points
    /// scatter about the fit by their noise alone).
    pub chi2_per_dof: f64,
    /// Degrees of freedom: two equations a point less the four coefficients.
    pub dof: usize,
    /// The coefficients' covariance is this ill-conditioned (largest over smallest singular
    /// value of the column-scaled Jacobian).
    pub condition: f64,
}

impl WeightedTransferFit {
    /// The poles (roots of `p^2 + d1 p + d0`) lie in the left half plane: a stable lag.
    pub fn stable(&self) -> bool {
        self.fitted.d1 > 0.0 && self.fitted.d0 > 0.0
    }
}

/// The residuals `(G(i k) - G_i) / sigma_i` (real and imaginary parts) of `x = [n1, n0, d1,
/// d0]`, and their Jacobian.
fn weighted_residuals(
    points: &[(f64, Complex<f64>, f64)],
    x: &[f64; 4],
) -> (DVector<f64>, DMatrix<f64>) {
    let n = points.len();
    let mut r = DVector::<f64>::zeros(2 * n);
    let mut j = DMatrix::<f64>::zeros(2 * n, 4);
    for (i, &(k, g, sigma)) in points.iter().enumerate() {
        let ik = Complex::new(0.0, k);
        let d = Complex::new(x[3] - k * k, x[2] * k);
        let model = (ik * x[0] + x[1]) / d;
        let e = (model - g) / sigma;
        r[2 * i] = e.re;
        r[2 * i + 1] = e.im;
        let partial = [
            ik / d,
            Complex::new(1.0, 0.0) / d,
            -model * ik / d,
            -model / d,
        ];
        for (c, dz) in partial.iter().enumerate() {
            j[(2 * i, c)] = dz.re / sigma;
            j[(2 * i + 1, c)] = dz.im / sigma;
        }
    }
    (r, j)
}

/// Fits `G(p) = (n1 p + n0) / (p^2 + d1 p + d0)` to points `(k, G(i k), sigma)`, `sigma` the
/// standard deviation of each of the real and imaginary parts of `G`: weighted least squares
/// (Levenberg-Marquardt from Levy's fit, [`fit_lift_transfer`]), the maximum likelihood fit
/// for independent Gaussian noise, with the coefficients' standard uncertainties from the
/// covariance `(J^T J)^-1`. Needs 3 points or more (a misfit to compare with the noise).
/// [`TransferFitError::Singular`] when the points do not tell the coefficients apart (the
/// Jacobian's condition beyond 1e10).
pub fn fit_lift_transfer_weighted(
    points: &[(f64, Complex<f64>, f64)],
) -> Result<WeightedTransferFit, TransferFitError> {
    if points.len() < 3 {
        return Err(TransferFitError::TooFew {
            got: points.len(),
            need: 3,
        });
    }
    if let Some((index, &(k, _, sigma))) = points
        .iter()
        .enumerate()
        .find(|(_, p)| !(p.2.is_finite() && p.2 > 0.0))
    {
        return Err(TransferFitError::BadNoise { index, k, sigma });
    }
    let plain: Vec<(f64, Complex<f64>)> = points.iter().map(|p| (p.0, p.1)).collect();
    let start = fit_lift_transfer(&plain)?;
    let mut x = [start.n1, start.n0, start.d1, start.d0];
    let (mut r, mut j) = weighted_residuals(points, &x);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let jtj = j.transpose() * &j;
        let g = j.transpose() * &r;
        let mut m = jtj.clone();
        for c in 0..4 {
            m[(c, c)] += lambda * jtj[(c, c)].max(1e-300);
        }
        let Some(step) = m.lu().solve(&(-g)) else {
            lambda *= 10.0;
            continue;
        };
        let trial = [
            x[0] + step[0],
            x[1] + step[1],
            x[2] + step[2],
            x[3] + step[3],
        ];
        let (rt, jt) = weighted_residuals(points, &trial);
        let ct = rt.norm_squared();
        if ct.is_finite() && ct <= cost {
            let done = cost - ct <= 1e-12 * cost.max(1e-300);
            x = trial;
            (r, j, cost) = (rt, jt, ct);
            lambda = (lambda / 3.0).max(1e-12);
            if done {
                break;
            }
        } else {
            lambda *= 4.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(TransferFitError::Singular);
    }
    // Covariance (J^T J)^-1 through the SVD of the column-scaled Jacobian.
    let norms: Vec<f64> = (0..4).map(|c| j.column(c).norm()).collect();
    if norms.iter().any(|v| *v == 0.0 || !v.is_finite()) {
        return Err(TransferFitError::Singular);
    }
    let mut js = j.clone();
    for (c, nc) in norms.iter().enumerate() {
        js.column_mut(c).scale_mut(1.0 / nc);
    }
    let svd = js.svd(false, true);
    let sv = &svd.singular_values;
    let (smax, smin) = (sv.max(), sv.min());
    let condition = smax / smin;
    if !(condition.is_finite() && condition < 1e10) {
        return Err(TransferFitError::Singular);
    }
    let vt = svd.v_t.expect("asked for V^T");
    let dof = 2 * points.len() - 4;
    let chi2_per_dof = cost / dof as f64;
    let scale = chi2_per_dof.max(1.0);
    let u: Vec<f64> = (0..4)
        .map(|c| {
            let var: f64 = (0..4).map(|s| (vt[(s, c)] / sv[s]).powi(2)).sum();
            (var * scale).sqrt() / norms[c]
        })
        .collect();
    Ok(WeightedTransferFit {
        fitted: LiftTransfer {
            n1: x[0],
            n0: x[1],
            d1: x[2],
            d0: x[3],
        },
        uncertainty: LiftTransfer {
            n1: u[0],
            n0: u[1],
            d1: u[2],
            d0: u[3],
        },
        chi2_per_dof,
        dof,
        condition,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(amps: &[f64]) -> Vec<ResponsePoint> {
        let zero = Complex::new(0.0, 0.0);
        amps.iter()
            .enumerate()
            .map(|(i, &a)| ResponsePoint {
                frequency_hz: 2.0 + 0.5 * i as f64,
                plunge: zero,
                pitch: Complex::new(a, 0.0),
                lift: zero,
                balance_fy: zero,
            })
            .collect()
    }

    #[test]
    fn the_peak_frequency_is_refined_between_points_and_absent_without_a_response() {
        let pitch = |p: &ResponsePoint| p.pitch.re;
        // The parabola y = 1 - (f - 2.7)^2 sampled at 2, 2.5, 3, 3.5: its vertex.
        let y: Vec<f64> = [2.0, 2.5, 3.0, 3.5]
            .iter()
            .map(|f: &f64| 1.0 - (f - 2.7) * (f - 2.7))
            .collect();
        let f = peak_frequency(&points(&y), pitch).unwrap();
        assert!((f - 2.7).abs() < 1e-12, "{f}");
        // The largest at an end: that point's frequency.
        assert_eq!(peak_frequency(&points(&[0.1, 0.2, 0.3]), pitch), Some(3.0));
        // A point not resolved (NaN) beside the largest: that point's frequency, no parabola
        // through the NaN.
        assert_eq!(
            peak_frequency(&points(&[0.1, 0.3, f64::NAN]), pitch),
            Some(2.5)
        );
        // Nothing responds (a stuck carriage), or nothing was measured: no peak, wherever the
        // largest of the zeros or the NaNs lies.
        for amps in [
            [0.0, 0.0, 0.0],
            [f64::NAN, f64::NAN, f64::NAN],
            [0.0, 0.0, -0.1],
        ] {
            let f = peak_frequency(&points(&amps), pitch);
            assert!(f.is_none(), "{amps:?}: {f:?}");
        }
        assert!(peak_frequency(&[], pitch).is_none());
    }

    #[test]
    fn the_weighted_fit_recovers_eq_87_within_its_uncertainty_and_refuses_a_constant() {
        // Eq 87 at 8 reduced frequencies with a known noise (a fixed pseudo-random sequence of
        // plus/minus sigma): each coefficient within 3 of its standard uncertainties, which
        // scale with the noise.
        let e = LiftTransfer::eq87();
        let ks = [0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5];
        let noisy = |sigma: f64| -> Vec<(f64, Complex<f64>, f64)> {
            ks.iter()
                .enumerate()
                .map(|(i, &k)| {
                    let s = |j: usize| if (i * 7 + j * 3) % 5 < 2 { 1.0 } else { -1.0 };
                    (k, e.at(k) + Complex::new(s(0), s(1)) * sigma, sigma)
                })
                .collect()
        };
        let a = fit_lift_transfer_weighted(&noisy(1e-4)).unwrap();
        let b = fit_lift_transfer_weighted(&noisy(1e-3)).unwrap();
        for (f, truth) in [(a, e), (b, e)] {
            for (got, u, want) in [
                (f.fitted.n1, f.uncertainty.n1, truth.n1),
                (f.fitted.n0, f.uncertainty.n0, truth.n0),
                (f.fitted.d1, f.uncertainty.d1, truth.d1),
                (f.fitted.d0, f.uncertainty.d0, truth.d0),
            ] {
                assert!(u > 0.0 && (got - want).abs() <= 3.0 * u, "{f:?}");
            }
            assert!(f.stable());
            assert_eq!(f.dof, 12);
        }
        let ratio = b.uncertainty.d0 / a.uncertainty.d0;
        assert!((ratio - 10.0).abs() < 1.0, "{ratio}");
        // Too few points, or a bad noise: refused, named.
        let two = &noisy(1e-3)[..2];
        assert_eq!(
            fit_lift_transfer_weighted(two).unwrap_err(),
            TransferFitError::TooFew { got: 2, need: 3 }
        );
        let mut bad = noisy(1e-3);
        bad[4].2 = 0.0;
        assert!(matches!(
            fit_lift_transfer_weighted(&bad),
            Err(TransferFitError::BadNoise { index: 4, .. })
        ));
    }
}
