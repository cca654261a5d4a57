//! Flutter prediction from subcritical decays: the speed at which the section would flutter
//! (linearly), extrapolated from the frequencies and damping of the two modes measured at
//! speeds below it.
//!
//! Two methods, each with a predicted flutter speed and a 95 % confidence interval:
//!
//! - **Flutter margin** (Zimmerman & Weissenburger 1964). The two modes' poles
//!   `s = -beta_i +- i*omega_i` give the quartic `(s^2 + 2 beta_1 s + beta_1^2 + omega_1^2)
//!   (s^2 + 2 beta_2 s + beta_2^2 + omega_2^2) = s^4 + A3 s^3 + A2 s^2 + A1 s + A0`, and Routh's
//!   criterion its stability margin `F = A2*(A1/A3) - (A1/A3)^2 - A0`: positive while stable,
//!   zero at flutter. For a two-degree-of-freedom section with quasi-steady aerodynamics `F`
//!   is a quadratic in the dynamic pressure `q`, so a quadratic fitted to `F(q)` (a line with
//!   three points) is extrapolated to `F = 0`. `F` is scaled by the fourth power of the
//!   lowest-speed mean frequency, so the fit is well conditioned.
//! - **Damping extrapolation** of the critical mode: each mode's damping ratio against the
//!   speed (a quadratic, a line with three points), extrapolated to zero; the mode that gets
//!   there first is the critical one. Simple and common, but a mode whose damping rises before
//!   it falls (a hump mode) fools it; the flutter margin does not need to know which mode goes.
//!
//! Intervals: least squares gives the coefficients' covariance from the residual scatter; the
//! root's standard error follows by the delta method (`d root = -grad_B F / F'(root)`), times
//! Student's t at 95 % for the degrees of freedom. An exact fit (as many points as
//! coefficients) has no interval.

use super::modal::ModeEstimate;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// A decayed response at a speed below flutter: its two modes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Subcritical {
    /// The measured (pitot) speed, m/s.
    pub speed_m_s: f64,
    /// The speed the plan set: points are grouped by it (see [`distinct_speeds`]).
    pub set_speed_m_s: f64,
    /// By increasing frequency.
    pub modes: [ModeEstimate; 2],
}

/// How a flutter speed was extrapolated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    FlutterMargin,
    DampingExtrapolation,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::FlutterMargin => "flutter_margin",
            Method::DampingExtrapolation => "damping_extrapolation",
        }
    }
}

/// One extrapolation to flutter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Extrapolation {
    pub method: Method,
    /// Predicted linear flutter speed, m/s.
    pub flutter_speed_m_s: Option<f64>,
    /// 95 % confidence interval, m/s.
    pub interval_m_s: Option<(f64, f64)>,
    /// Points fitted and distinct speeds among them.
    pub points: usize,
    pub speeds: usize,
    /// Degree of the fitted polynomial.
    pub degree: usize,
    /// The fitted data: dynamic pressure (Pa) and scaled margin for the flutter margin; speed
    /// (m/s) and damping ratio of the critical mode for the damping extrapolation.
    pub data: Vec<(f64, f64)>,
    /// Coefficients of the fit, constant first, in the data's units.
    pub coefficients: Vec<f64>,
    /// For the damping extrapolation: the critical mode (0 the lower frequency).
    pub mode: Option<usize>,
    /// Why there is no prediction, when there is none.
    pub note: Option<String>,
}

/// Both extrapolations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlutterPrediction {
    pub margin: Extrapolation,
    pub damping: Extrapolation,
}

/// The flutter margin `F = A2*(A1/A3) - (A1/A3)^2 - A0` of two modes (rad^4/s^4).
pub fn flutter_margin(modes: &[ModeEstimate; 2]) -> f64 {
    let b1 = modes[0].decay_rate_per_s;
    let b2 = modes[1].decay_rate_per_s;
    let w1 = TAU * modes[0].frequency_hz;
    let w2 = TAU * modes[1].frequency_hz;
    let n1 = b1 * b1 + w1 * w1;
    let n2 = b2 * b2 + w2 * w2;
    let a3 = 2.0 * (b1 + b2);
    let a2 = n1 + n2 + 4.0 * b1 * b2;
    let a1 = 2.0 * (b1 * n2 + b2 * n1);
    let a0 = n1 * n2;
    let r = a1 / a3;
    a2 * r - r * r - a0
}

/// Student's t at 97.5 % (a two-sided 95 % interval) for `dof` degrees of freedom.
pub fn t95(dof: usize) -> f64 {
    const T: [f64; 10] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    ];
    match dof {
        0 => f64::INFINITY,
        1..=10 => T[dof - 1],
        11..=15 => 2.131,
        16..=20 => 2.086,
        21..=30 => 2.042,
        _ => 1.96,
    }
}

/// A polynomial fitted by least squares, with the covariance of its coefficients.
struct Fit {
    coef: Vec<f64>,
    cov: Option<DMatrix<f64>>,
    dof: usize,
}

fn polyfit(data: &[(f64, f64)], degree: usize) -> Option<Fit> {
    let n = data.len();
    let k = degree + 1;
    if n < k {
        return None;
    }
    // Scaled abscissa for conditioning.
    let scale = data.iter().map(|p| p.0.abs()).fold(0.0, f64::max);
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    let x = DMatrix::from_fn(n, k, |r, c| (data[r].0 / scale).powi(c as i32));
    let y = DVector::from_iterator(n, data.iter().map(|p| p.1));
    let xtx = x.transpose() * &x;
    let inv = xtx.try_inverse()?;
    let b = &inv * x.transpose() * &y;
    let dof = n - k;
    let cov = (dof > 0).then(|| {
        let r = &y - &x * &b;
        let s2 = r.dot(&r) / dof as f64;
        &inv * s2
    });
    // Back to unscaled coefficients: b_c / scale^c.
    let coef: Vec<f64> = (0..k).map(|c| b[c] / scale.powi(c as i32)).collect();
    let cov = cov.map(|c| {
        DMatrix::from_fn(k, k, |i, j| {
            c[(i, j)] / (scale.powi(i as i32) * scale.powi(j as i32))
        })
    });
    Some(Fit { coef, cov, dof })
}

fn eval(coef: &[f64], x: f64) -> f64 {
    coef.iter().rev().fold(0.0, |acc, c| acc * x + c)
}

fn deriv(coef: &[f64], x: f64) -> f64 {
    coef.iter()
        .enumerate()
        .skip(1)
        .rev()
        .fold(0.0, |acc, (i, c)| acc * x + i as f64 * c)
}

/// The smallest real root of the polynomial above `from`.
fn root_above(coef: &[f64], from: f64) -> Option<f64> {
    let roots: Vec<f64> = match coef.len() {
        2 if coef[1] != 0.0 => vec![-coef[0] / coef[1]],
        3 if coef[2] != 0.0 => {
            let (c, b, a) = (coef[0], coef[1], coef[2]);
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 {
                return None;
            }
            let sq = disc.sqrt();
            // numerically stable pair
            let qq = -0.5 * (b + b.signum() * sq);
            let mut v = vec![qq / a];
            if qq != 0.0 {
                v.push(c / qq);
            }
            v
        }
        3 => return root_above(&coef[..2], from),
        _ => return None,
    };
    roots
        .into_iter()
        .filter(|r| r.is_finite() && *r > from)
        .min_by(f64::total_cmp)
}

/// Set speeds closer than this are one speed, m/s (a plan's speeds are rounded to 1e-9 m/s).
pub const SAME_SPEED_M_S: f64 = 1e-6;
/// Fewest distinct speeds a prediction is made from.
pub const MIN_SPEEDS: usize = 3;

/// The distinct speeds among the points, ascending: their set speeds (the plan's), so measured
/// speeds a few mm/s apart at one set point are one speed. Every count of speeds (the
/// prediction, the table, the console) is this one.
pub fn distinct_speeds(points: &[Subcritical]) -> Vec<f64> {
    let mut v: Vec<f64> = points.iter().map(|p| p.set_speed_m_s).collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() <= SAME_SPEED_M_S);
    v
}

/// The points at each of [`distinct_speeds`], ascending.
fn by_speed(points: &[Subcritical]) -> Vec<Vec<&Subcritical>> {
    distinct_speeds(points)
        .into_iter()
        .map(|u| {
            points
                .iter()
                .filter(|p| (p.set_speed_m_s - u).abs() <= SAME_SPEED_M_S)
                .collect()
        })
        .collect()
}

/// A speed for a message: `9`, `9.5`, `9.25`.
fn num(u: f64) -> String {
    let s = format!("{u:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Why there are too few speeds, and what to do.
fn too_few(speeds: &[f64]) -> String {
    let Some(lowest) = speeds.first() else {
        return format!("no decays below onset yet: need {MIN_SPEEDS} distinct speeds");
    };
    let list: Vec<String> = speeds.iter().map(|u| format!("{u:.1}")).collect();
    let missing = MIN_SPEEDS - speeds.len();
    format!(
        "{} distinct speed{} below onset ({} m/s): need {MIN_SPEEDS}; add {} below {} m/s",
        speeds.len(),
        if speeds.len() == 1 { "" } else { "s" },
        list.join(", "),
        if missing == 1 {
            "a speed".to_string()
        } else {
            format!("{missing} speeds")
        },
        num(*lowest)
    )
}

/// A fit extrapolated to its root, with the 95 % half-width of the root.
struct Solved {
    fit: Fit,
    root: f64,
    /// 95 % half-width in the abscissa: the fit's scatter (delta method, Student's t for the
    /// fit's degrees of freedom) and the method's own error (the jackknife over the speeds),
    /// added in quadrature.
    half: f64,
}

/// Fits `data` (one value per speed, ascending abscissa) with a polynomial of `degree` and
/// extrapolates it to zero above `from`; the root must lie beyond the data. `what` names the
/// fitted quantity in the refusals.
fn solve(
    data: &[(f64, f64)],
    speeds: &[f64],
    degree: usize,
    from: f64,
    what: &str,
) -> Result<Solved, String> {
    let fit = polyfit(data, degree).ok_or("the fit is singular (the speeds too close)")?;
    let x_max = data.iter().map(|d| d.0).fold(f64::NEG_INFINITY, f64::max);
    let root = root_above(&fit.coef, from)
        .ok_or_else(|| format!("the fitted {what} does not reach zero: no flutter ahead"))?;
    if root <= x_max {
        return Err(format!(
            "the fitted {what} crosses zero among the points although it is positive at each: \
             the fit does not describe them"
        ));
    }
    let slope = deriv(&fit.coef, root);
    let cov = fit
        .cov
        .as_ref()
        .ok_or("no degrees of freedom left for an interval")?;
    if slope == 0.0 {
        return Err(format!(
            "the fitted {what} touches zero without crossing it"
        ));
    }
    let k = fit.coef.len();
    let g = DVector::from_iterator(k, (0..k).map(|i| -root.powi(i as i32) / slope));
    let var = (g.transpose() * cov * &g)[(0, 0)].max(0.0);
    let scatter = t95(fit.dof) * var.sqrt();
    // The method's own error: how far the root moves with each speed left out (the jackknife
    // standard error, times t for its speeds), which also takes a fitted form that does not
    // hold over the range (the margin is quadratic in q only with quasi-steady aerodynamics).
    let n = data.len();
    let mut roots = Vec::with_capacity(n);
    if n > k {
        for skip in 0..n {
            let rest: Vec<(f64, f64)> = data
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != skip)
                .map(|(_, d)| *d)
                .collect();
            let r = polyfit(&rest, degree)
                .and_then(|f| root_above(&f.coef, from))
                .ok_or_else(|| {
                    format!(
                        "without the decays at {} m/s the fitted {what} does not reach zero: \
                         the prediction hangs on that one speed; add speeds",
                        speeds.get(skip).map_or("one".into(), |u| num(*u))
                    )
                })?;
            roots.push(r);
        }
    }
    let jack = if roots.len() > 1 {
        let m = roots.iter().sum::<f64>() / roots.len() as f64;
        let ss: f64 = roots.iter().map(|r| (r - m).powi(2)).sum();
        t95(n - 1) * ((n - 1) as f64 / n as f64 * ss).sqrt()
    } else {
        0.0
    };
    let half = scatter.hypot(jack);
    if !half.is_finite() {
        return Err("the interval is not finite".into());
    }
    Ok(Solved { fit, root, half })
}

fn empty(method: Method, note: String, points: usize, speeds: usize) -> Extrapolation {
    Extrapolation {
        method,
        flutter_speed_m_s: None,
        interval_m_s: None,
        points,
        speeds,
        degree: 0,
        data: Vec::new(),
        coefficients: Vec::new(),
        mode: None,
        note: Some(note),
    }
}

/// Degree of the fit for `speeds` distinct speeds: a line from three, a quadratic from four
/// (one value per speed, so at least one degree of freedom is left for the interval).
fn degree_for(speeds: usize) -> Option<usize> {
    match speeds {
        0..MIN_SPEEDS => None,
        3 => Some(1),
        _ => Some(2),
    }
}

/// The flutter margin against dynamic pressure, extrapolated to zero (see the module
/// documentation); `rho` the air density, kg/m^3. One value per distinct speed (the mean
/// over its points), so replicates at one speed do not pass for more speeds.
pub fn margin_extrapolation(points: &[Subcritical], rho: f64) -> Extrapolation {
    let n = points.len();
    let groups = by_speed(points);
    let speeds = groups.len();
    let Some(degree) = degree_for(speeds) else {
        return empty(
            Method::FlutterMargin,
            too_few(&distinct_speeds(points)),
            n,
            speeds,
        );
    };
    let lowest = &groups[0];
    let w_ref = TAU
        * 0.5
        * lowest
            .iter()
            .map(|p| p.modes[0].frequency_hz + p.modes[1].frequency_hz)
            .sum::<f64>()
        / lowest.len() as f64;
    let data: Vec<(f64, f64)> = groups
        .iter()
        .map(|g| {
            let m = g.len() as f64;
            (
                g.iter()
                    .map(|p| 0.5 * rho * p.speed_m_s * p.speed_m_s)
                    .sum::<f64>()
                    / m,
                g.iter().map(|p| flutter_margin(&p.modes)).sum::<f64>() / m / w_ref.powi(4),
            )
        })
        .collect();
    let mut out = Extrapolation {
        method: Method::FlutterMargin,
        flutter_speed_m_s: None,
        interval_m_s: None,
        points: n,
        speeds,
        degree,
        data: data.clone(),
        coefficients: Vec::new(),
        mode: None,
        note: None,
    };
    if let Some((i, _)) = data
        .iter()
        .enumerate()
        .find(|(_, d)| d.1 <= 0.0 || d.1.is_nan())
    {
        out.note = Some(format!(
            "the margin measured at {} m/s is not positive: that decay is at or beyond flutter",
            num(distinct_speeds(points)[i])
        ));
        return out;
    }
    let to_u = |q: f64| (2.0 * q.max(0.0) / rho).sqrt();
    let q_max = data.iter().map(|d| d.0).fold(0.0, f64::max);
    match solve(&data, &distinct_speeds(points), degree, 0.0, "margin") {
        Ok(s) => {
            out.coefficients = s.fit.coef.clone();
            out.flutter_speed_m_s = Some(to_u(s.root));
            // Below the highest speed that decayed there is no flutter (at that amplitude).
            out.interval_m_s = Some((
                to_u((s.root - s.half).max(q_max).min(s.root)),
                to_u(s.root + s.half),
            ));
        }
        Err(e) => {
            if let Some(f) = polyfit(&data, degree) {
                out.coefficients = f.coef;
            }
            out.note = Some(e);
        }
    }
    out
}

/// Each mode's damping ratio against speed extrapolated to zero; the first to get there. One
/// value per distinct speed, as for the margin.
pub fn damping_extrapolation(points: &[Subcritical]) -> Extrapolation {
    let n = points.len();
    let groups = by_speed(points);
    let speeds = groups.len();
    let Some(degree) = degree_for(speeds) else {
        return empty(
            Method::DampingExtrapolation,
            too_few(&distinct_speeds(points)),
            n,
            speeds,
        );
    };
    let u_max = points
        .iter()
        .map(|p| p.speed_m_s)
        .fold(f64::NEG_INFINITY, f64::max);
    let u_min = points
        .iter()
        .map(|p| p.speed_m_s)
        .fold(f64::INFINITY, f64::min);
    type Best = (usize, Solved, Vec<(f64, f64)>);
    let mut best: Option<Best> = None;
    let mut why = Vec::new();
    for mode in 0..2 {
        let data: Vec<(f64, f64)> = groups
            .iter()
            .map(|g| {
                let m = g.len() as f64;
                (
                    g.iter().map(|p| p.speed_m_s).sum::<f64>() / m,
                    g.iter().map(|p| p.modes[mode].damping_ratio).sum::<f64>() / m,
                )
            })
            .collect();
        let what = format!("damping of mode {}", mode + 1);
        match solve(&data, &distinct_speeds(points), degree, u_min, &what) {
            Ok(s) if best.as_ref().is_none_or(|b| s.root < b.1.root) => {
                best = Some((mode, s, data))
            }
            Ok(_) => {}
            Err(e) => why.push(e),
        }
    }
    match best {
        Some((mode, s, data)) => Extrapolation {
            method: Method::DampingExtrapolation,
            flutter_speed_m_s: Some(s.root),
            interval_m_s: Some(((s.root - s.half).max(u_max).min(s.root), s.root + s.half)),
            points: n,
            speeds,
            degree,
            data,
            coefficients: s.fit.coef,
            mode: Some(mode),
            note: None,
        },
        None => {
            let mut e = empty(Method::DampingExtrapolation, why.join("; "), n, speeds);
            e.degree = degree;
            e
        }
    }
}

/// Both extrapolations from the subcritical decays.
pub fn predict_flutter(points: &[Subcritical], rho: f64) -> FlutterPrediction {
    FlutterPrediction {
        margin: margin_extrapolation(points, rho),
        damping: damping_extrapolation(points),
    }
}

/// The value of a fitted extrapolation at `x` (its data's abscissa).
pub fn evaluate(e: &Extrapolation, x: f64) -> Option<f64> {
    (!e.coefficients.is_empty()).then(|| eval(&e.coefficients, x))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mode(f: f64, z: f64) -> ModeEstimate {
        let w = TAU * f / (1.0 - z * z).sqrt();
        ModeEstimate {
            frequency_hz: f,
            damping_ratio: z,
            decay_rate_per_s: z * w,
        }
    }

    #[test]
    fn margin_is_zero_when_a_mode_is_undamped() {
        let f = flutter_margin(&[mode(2.5, 0.0), mode(3.1, 0.05)]);
        assert!(f.abs() < 1e-6 * (TAU * 3.1f64).powi(4), "{f}");
        assert!(flutter_margin(&[mode(2.5, 0.02), mode(3.1, 0.05)]) > 0.0);
    }

    #[test]
    fn margin_is_the_hurwitz_determinant_of_the_two_modes_quartic() {
        // Zimmerman-Weissenburger: with the quartic s^4 + a3 s^3 + a2 s^2 + a1 s + a0 of the
        // two modes (the product of s^2 + 2 b s + b^2 + w^2), F = (a3 a2 a1 - a1^2 - a3^2 a0)
        // / a3^2, the third Hurwitz determinant over a3^2. The quartic multiplied out here.
        for (m0, m1) in [
            (mode(2.5, 0.02), mode(3.1, 0.05)),
            (mode(1.2, 0.10), mode(4.0, 0.01)),
            (mode(2.9, 0.03), mode(3.0, 0.03)),
        ] {
            let quad = |m: &ModeEstimate| {
                let (b, w) = (m.decay_rate_per_s, TAU * m.frequency_hz);
                [1.0, 2.0 * b, b * b + w * w]
            };
            let (p, q) = (quad(&m0), quad(&m1));
            let mut c = [0.0; 5];
            for i in 0..3 {
                for j in 0..3 {
                    c[i + j] += p[i] * q[j];
                }
            }
            let (a3, a2, a1, a0) = (c[1], c[2], c[3], c[4]);
            let want = (a3 * a2 * a1 - a1 * a1 - a3 * a3 * a0) / (a3 * a3);
            let f = flutter_margin(&[m0, m1]);
            assert!(
                (f - want).abs() <= 1e-9 * want.abs().max(1.0),
                "{f} vs {want}"
            );
        }
    }

    #[test]
    fn a_quadratic_margin_extrapolates_to_its_root() {
        // damping of mode 0 falling linearly to zero at 12 m/s, mode 1 steady
        let pts: Vec<Subcritical> = [4.0, 6.0, 8.0, 10.0]
            .iter()
            .map(|&u| Subcritical {
                speed_m_s: u,
                set_speed_m_s: u,
                modes: [mode(2.6, 0.04 * (1.0 - u / 12.0)), mode(3.1, 0.03)],
            })
            .collect();
        let d = damping_extrapolation(&pts);
        assert!((d.flutter_speed_m_s.unwrap() - 12.0).abs() < 1e-6, "{d:?}");
        assert_eq!(d.mode, Some(0));
        assert!(t95(3) > 3.0 && t95(100) < 2.0);
    }
}
