//! The gust sniffer's calibration fits (the dissertation's section 7.1, Fig 42): a straight
//! line `V = offset + slope * angle` through averaged sensor voltages at known flow angles, by
//! least squares with standard uncertainties from the residuals; the linear range as the
//! largest band of angles whose points all stay on the band's own line; whether the slopes at
//! several speeds agree. The procedure that collects the points is `session::sniffer_cal`.

use serde::Serialize;

/// One averaged window: the probe's angle to the flow, deg, the mean sensor voltage, V, and the
/// standard error of that mean, V.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CalPoint {
    pub angle_deg: f64,
    pub mean_v: f64,
    pub sigma_v: f64,
}

/// A straight line fitted by ordinary least squares, with standard uncertainties from the
/// residuals (`s^2 = SSR / (n - 2)`; `u(slope) = s / sqrt(Sxx)`, `u(offset) = s sqrt(1/n +
/// xbar^2 / Sxx)`, the offset at angle 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Line {
    pub slope_v_per_deg: f64,
    pub slope_uncertainty_v_per_deg: f64,
    pub offset_v: f64,
    pub offset_uncertainty_v: f64,
    pub points: usize,
    /// RMS of the residuals, V.
    pub residual_rms_v: f64,
}

impl Line {
    pub fn at(&self, angle_deg: f64) -> f64 {
        self.offset_v + self.slope_v_per_deg * angle_deg
    }
}

/// The line through `(x, y)` ([`Line`]); `None` with fewer than 3 points or fewer than 2
/// distinct angles.
pub fn fit_line(points: &[(f64, f64)]) -> Option<Line> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let xm = points.iter().map(|p| p.0).sum::<f64>() / nf;
    let ym = points.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = points.iter().map(|p| (p.0 - xm).powi(2)).sum();
    if sxx.is_nan() || sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = points.iter().map(|p| (p.0 - xm) * (p.1 - ym)).sum();
    let slope = sxy / sxx;
    let offset = ym - slope * xm;
    let ssr: f64 = points
        .iter()
        .map(|p| (p.1 - offset - slope * p.0).powi(2))
        .sum();
    let s2 = ssr / (nf - 2.0);
    Some(Line {
        slope_v_per_deg: slope,
        slope_uncertainty_v_per_deg: (s2 / sxx).sqrt(),
        offset_v: offset,
        offset_uncertainty_v: (s2 * (1.0 / nf + xm * xm / sxx)).sqrt(),
        points: n,
        residual_rms_v: (ssr / nf).sqrt(),
    })
}

/// A calibration: the line through the points inside the linear range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Calibration {
    pub line: Line,
    /// The largest |angle| of the points fitted, deg: every point with |angle| up to this lies
    /// on the line within the tolerance; the next band's did not (or there was none).
    pub linear_range_deg: f64,
    /// The largest |angle| measured, deg.
    pub largest_angle_deg: f64,
    /// The worst residual of the points fitted, in tolerances (at most 1).
    pub worst_residual_ratio: f64,
}

/// Why no calibration came out of the points.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalError {
    #[error("too few points: a line needs 3 at 2 or more angles, got {0}")]
    TooFew(usize),
    #[error(
        "no linear range: already within +-{band_deg} deg the point at {angle_deg} deg is \
         {residual_v:.4} V off the line, more than the tolerance {tolerance_v:.4} V"
    )]
    NotLinear {
        band_deg: f64,
        angle_deg: f64,
        residual_v: f64,
        tolerance_v: f64,
    },
}

/// The tolerance of a point's residual: `k_sigma` of the point's standard error, but no less
/// than `tolerance_deg` of flow angle at the line's slope.
pub fn tolerance_v(p: &CalPoint, line: &Line, k_sigma: f64, tolerance_deg: f64) -> f64 {
    (k_sigma * p.sigma_v).max(tolerance_deg * line.slope_v_per_deg.abs())
}

/// The calibration of `points` (any order): bands of |angle| taken from the smallest up, each
/// fitted with its own points; the linear range is the last band whose points all lie on its
/// line within [`tolerance_v`], and its line the calibration. The first band with 3 points is
/// where the search starts.
pub fn calibrate(
    points: &[CalPoint],
    k_sigma: f64,
    tolerance_deg: f64,
) -> Result<Calibration, CalError> {
    let mut bands: Vec<f64> = points.iter().map(|p| p.angle_deg.abs()).collect();
    bands.sort_by(f64::total_cmp);
    bands.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let largest = bands.last().copied().unwrap_or(0.0);
    let mut best: Option<Calibration> = None;
    for b in bands {
        let inside: Vec<&CalPoint> = points
            .iter()
            .filter(|p| p.angle_deg.abs() <= b + 1e-9)
            .collect();
        let xy: Vec<(f64, f64)> = inside.iter().map(|p| (p.angle_deg, p.mean_v)).collect();
        let Some(line) = fit_line(&xy) else {
            continue;
        };
        let mut worst: Option<(f64, &CalPoint, f64, f64)> = None;
        for p in &inside {
            let r = p.mean_v - line.at(p.angle_deg);
            let tol = tolerance_v(p, &line, k_sigma, tolerance_deg);
            let ratio = r.abs() / tol;
            if worst.is_none_or(|w| ratio > w.0) {
                worst = Some((ratio, p, r, tol));
            }
        }
        let (ratio, wp, r, tol) = worst.expect("a band has points");
        if ratio > 1.0 {
            return match best {
                Some(c) => Ok(c),
                None => Err(CalError::NotLinear {
                    band_deg: b,
                    angle_deg: wp.angle_deg,
                    residual_v: r,
                    tolerance_v: tol,
                }),
            };
        }
        best = Some(Calibration {
            line,
            linear_range_deg: b,
            largest_angle_deg: largest,
            worst_residual_ratio: ratio,
        });
    }
    best.ok_or(CalError::TooFew(points.len()))
}

/// The speed-independence check of the slopes (Fig 42: "the slope of the line is invariant of
/// wind speed").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Independence {
    /// Every pair of slopes agrees: their difference is within `k_sigma` of its combined
    /// standard uncertainty, or within `slope_tolerance` of their mean.
    pub ok: bool,
    /// The pair of speeds (m/s) whose slopes differ most in combined uncertainties.
    pub worst_pair_m_s: (f64, f64),
    /// That pair's difference, V/deg, its combined standard uncertainty, and the ratio.
    pub difference_v_per_deg: f64,
    pub combined_uncertainty_v_per_deg: f64,
    pub difference_sigmas: f64,
    /// That pair's difference relative to the mean of the two.
    pub relative_difference: f64,
    pub k_sigma: f64,
    pub slope_tolerance: f64,
}

/// Checks `slopes` (speed m/s, slope V/deg, its standard uncertainty); `None` with fewer than
/// two.
pub fn independence(
    slopes: &[(f64, f64, f64)],
    k_sigma: f64,
    slope_tolerance: f64,
) -> Option<Independence> {
    let mut worst: Option<Independence> = None;
    let mut ok = true;
    for (i, a) in slopes.iter().enumerate() {
        for b in &slopes[i + 1..] {
            let d = b.1 - a.1;
            let u = a.2.hypot(b.2);
            let z = if u > 0.0 {
                d.abs() / u
            } else if d == 0.0 {
                0.0
            } else {
                f64::INFINITY
            };
            let mean = 0.5 * (a.1 + b.1);
            let rel = if mean != 0.0 {
                (d / mean).abs()
            } else {
                f64::INFINITY
            };
            let agree = z <= k_sigma || rel <= slope_tolerance;
            ok &= agree;
            // the worst: a disagreeing pair before an agreeing one, then the larger ratio
            let worse = match &worst {
                None => true,
                Some(w) => {
                    let w_agree =
                        w.difference_sigmas <= k_sigma || w.relative_difference <= slope_tolerance;
                    (w_agree && !agree) || (w_agree == agree && z > w.difference_sigmas)
                }
            };
            if worse {
                worst = Some(Independence {
                    ok: true,
                    worst_pair_m_s: (a.0, b.0),
                    difference_v_per_deg: d,
                    combined_uncertainty_v_per_deg: u,
                    difference_sigmas: z,
                    relative_difference: rel,
                    k_sigma,
                    slope_tolerance,
                });
            }
        }
    }
    worst.map(|mut w| {
        w.ok = ok;
        w
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slopes_agree_within_k_sigma_or_within_the_tolerance() {
        let check = |s: &[(f64, f64, f64)]| independence(s, 3.0, 0.01).unwrap();
        // 0.5 % apart but 70 sigma (very precise slopes): within the tolerance.
        let w = check(&[(7.6, 0.200, 1e-5), (9.0, 0.201, 1e-5)]);
        assert!(w.ok && w.difference_sigmas > 60.0, "{w:?}");
        // 5 % apart but 0.7 sigma (imprecise ones): within k sigma.
        let w = check(&[(7.6, 0.20, 0.01), (9.0, 0.21, 0.01)]);
        assert!(w.ok && w.relative_difference > 0.04, "{w:?}");
        // 5 % and 700 sigma: they differ.
        assert!(!check(&[(7.6, 0.20, 1e-5), (9.0, 0.21, 1e-5)]).ok);
        // The worst pair is a disagreeing one, the most sigmas apart of those, though an
        // agreeing pair is more sigmas apart still.
        let w = check(&[
            (7.6, 0.2000, 1e-6),
            (9.0, 0.2015, 1e-6),
            (9.9, 0.2200, 0.005),
        ]);
        assert!(!w.ok);
        assert_eq!(w.worst_pair_m_s, (7.6, 9.9), "{w:?}");
        assert!(
            (w.difference_sigmas - 0.02 / 1e-6f64.hypot(0.005)).abs() < 1e-9,
            "{w:?}"
        );
        assert!(independence(&[(7.6, 0.2, 1e-5)], 3.0, 0.01).is_none());
    }

    #[test]
    fn a_line_through_exact_points_has_no_uncertainty() {
        let l = fit_line(&[(-1.0, 23.3), (0.0, 23.5), (1.0, 23.7)]).unwrap();
        assert!((l.slope_v_per_deg - 0.2).abs() < 1e-12);
        assert!((l.offset_v - 23.5).abs() < 1e-12);
        assert!(l.slope_uncertainty_v_per_deg < 1e-9);
        assert!(fit_line(&[(1.0, 1.0), (1.0, 2.0), (1.0, 3.0)]).is_none());
    }

    #[test]
    fn the_linear_range_ends_where_the_points_leave_the_line() {
        // 0.2 V/deg to 5 deg, then 0.05 V short per degree further.
        let pts: Vec<CalPoint> = (-7..=7)
            .map(|a| {
                let a = a as f64;
                let sat = (a.abs() - 5.0).max(0.0) * 0.05;
                CalPoint {
                    angle_deg: a,
                    mean_v: 23.5 + 0.2 * a - sat.copysign(a),
                    sigma_v: 1e-4,
                }
            })
            .collect();
        let c = calibrate(&pts, 3.0, 0.02).unwrap();
        assert_eq!(c.linear_range_deg, 5.0);
        assert_eq!(c.line.points, 11);
        assert_eq!(c.largest_angle_deg, 7.0);
    }

    #[test]
    fn slopes_that_differ_beyond_their_uncertainty_and_tolerance_fail() {
        let ok = independence(&[(7.6, 0.2, 1e-4), (9.0, 0.2001, 1e-4)], 3.0, 0.01).unwrap();
        assert!(ok.ok);
        let bad = independence(
            &[(7.6, 0.2, 1e-4), (9.0, 0.2001, 1e-4), (10.8, 0.21, 1e-4)],
            3.0,
            0.01,
        )
        .unwrap();
        assert!(!bad.ok);
        assert_eq!(bad.worst_pair_m_s, (7.6, 10.8));
        assert!(independence(&[(9.0, 0.2, 1e-4)], 3.0, 0.01).is_none());
    }
}
