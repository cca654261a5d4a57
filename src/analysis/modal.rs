//! Modal parameters of a free decay: the frequency and damping of each mode present in the
//! plunge and pitch responses after a kick, fitted to both channels at once.
//!
//! The method is the matrix pencil (Hua & Sarkar 1990, in its total-least-squares form of
//! Sarkar & Pereira 1995), applied to a block Hankel matrix of both channels. Chosen over
//! Prony's method because it needs no polynomial rooting (which is ill-conditioned with noise
//! and quantisation), and over ERA because for a free decay (no input) the two coincide while
//! the pencil is simpler: the signal space comes from one SVD, truncated to the model order,
//! and the poles are the eigenvalues of the shift between its rows. Each channel is scaled to
//! unit RMS, so the small pitch response weighs as much as the plunge.
//!
//! Steps: the response from the kick is cut where it has fallen to the noise floor of both
//! channels (less its final value, so a carriage that sticks off zero ends the data too),
//! block-averaged down to a few samples per period of the highest frequency of interest (an
//! FIR filter: it keeps the poles of a sum of damped exponentials), and fitted with
//! `2*modes + 1` poles (the extra real one takes an offset or a drift); the complex poles
//! with the largest amplitudes are the modes.

use crate::model::eigen;
use nalgebra::{Complex, DMatrix};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Most samples the pencil is built from after decimation.
pub const MAX_PENCIL_SAMPLES: usize = 400;
/// Fewest samples (after decimation) a fit is attempted on.
pub const MIN_PENCIL_SAMPLES: usize = 24;
/// Decimated samples per period of the highest frequency of interest, at least.
pub const SAMPLES_PER_PERIOD: f64 = 5.0;

/// One mode of a fitted decay.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModeEstimate {
    /// Damped frequency, Im(s)/(2 pi), Hz.
    pub frequency_hz: f64,
    /// zeta = -Re(s)/|s| (positive decaying).
    pub damping_ratio: f64,
    /// -Re(s), 1/s (positive decaying).
    pub decay_rate_per_s: f64,
}

impl ModeEstimate {
    /// The pole `s` (1/s).
    pub fn pole(&self) -> Complex<f64> {
        Complex::new(-self.decay_rate_per_s, TAU * self.frequency_hz)
    }
}

/// A fitted decay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModalFit {
    /// By increasing frequency.
    pub modes: Vec<ModeEstimate>,
    /// Length of the data fitted, s.
    pub duration_s: f64,
    /// Samples after decimation.
    pub samples: usize,
    /// RMS of the residual over the RMS of the (scaled) data.
    pub residual: f64,
}

/// Why a decay could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModalError {
    #[error("too short a decay: {0} samples above the noise floor after decimation")]
    TooShort(usize),
    #[error("found {found} of the {wanted} modes")]
    Modes { found: usize, wanted: usize },
    #[error("the fit failed: {0}")]
    Numerical(String),
}

/// Fits `modes` modes to the decays `h` and `alpha` (same length, sample period `dt_s`, from
/// the release on). `floor` is, per channel, the amplitude below which the data are noise (e.g.
/// a few encoder counts); `band_hz` the highest frequency of interest.
pub fn fit_decay(
    dt_s: f64,
    h: &[f64],
    alpha: &[f64],
    floor: [f64; 2],
    band_hz: f64,
    modes: usize,
) -> Result<ModalFit, ModalError> {
    let n = h.len().min(alpha.len());
    if n < 4 || dt_s.is_nan() || dt_s <= 0.0 || modes == 0 {
        return Err(ModalError::TooShort(n));
    }
    // Where the response has died into the noise: the final value is what it comes to.
    let tail = ((0.5 / dt_s) as usize).clamp(1, n);
    let fin = |x: &[f64]| x[n - tail..n].iter().sum::<f64>() / tail as f64;
    let ends = [fin(h), fin(alpha)];
    let chans = [&h[..n], &alpha[..n]];
    let end = (0..n)
        .rev()
        .find(|&i| (0..2).any(|c| (chans[c][i] - ends[c]).abs() > floor[c]))
        .map_or(0, |i| i + 1);
    // Decimation: a few samples per period of the band, at most MAX_PENCIL_SAMPLES.
    let d = ((1.0 / (SAMPLES_PER_PERIOD * band_hz)) / dt_s)
        .floor()
        .max(1.0) as usize;
    let m_all = end / d;
    let m = m_all.min(MAX_PENCIL_SAMPLES);
    if m < MIN_PENCIL_SAMPLES {
        return Err(ModalError::TooShort(m));
    }
    let mut y = [vec![0.0; m], vec![0.0; m]];
    for c in 0..2 {
        for (k, v) in y[c].iter_mut().enumerate() {
            let block = &chans[c][k * d..(k + 1) * d];
            *v = block.iter().sum::<f64>() / d as f64 - ends[c];
        }
        let rms = (y[c].iter().map(|v| v * v).sum::<f64>() / m as f64).sqrt();
        if rms > 0.0 {
            for v in y[c].iter_mut() {
                *v /= rms;
            }
        }
    }
    let dt = dt_s * d as f64;
    let order = 2 * modes + 1;
    let l = (m / 3).max(order + 1);
    let rows = m - l;
    let mut hank = DMatrix::<f64>::zeros(2 * rows, l + 1);
    for c in 0..2 {
        for i in 0..rows {
            for j in 0..=l {
                hank[(c * rows + i, j)] = y[c][i + j];
            }
        }
    }
    let svd = hank.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| ModalError::Numerical("no right singular vectors".into()))?;
    let mut idx: Vec<usize> = (0..svd.singular_values.len()).collect();
    idx.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let k = order.min(idx.len());
    // V' (l+1) x k: the leading right singular vectors as columns.
    let v = DMatrix::from_fn(l + 1, k, |r, c| vt[(idx[c], r)]);
    let v1 = v.rows(0, l).into_owned();
    let v2 = v.rows(1, l).into_owned();
    let pinv = v1
        .pseudo_inverse(1e-12)
        .map_err(|e| ModalError::Numerical(e.to_string()))?;
    let a = pinv * v2;
    let z = eigen::eigenvalues(&a).map_err(|e| ModalError::Numerical(e.to_string()))?;
    // Amplitudes of every pole by least squares on both channels, for ranking and residual.
    let zc: Vec<Complex<f64>> = z.clone();
    let vand = DMatrix::<Complex<f64>>::from_fn(m, zc.len(), |r, c| zc[c].powu(r as u32));
    let vsvd = vand.clone().svd(true, true);
    let mut amp = vec![0.0; zc.len()];
    let mut resid = 0.0;
    let mut total = 0.0;
    for ch in y.iter() {
        let b = DMatrix::<Complex<f64>>::from_fn(m, 1, |r, _| Complex::new(ch[r], 0.0));
        let x = vsvd
            .solve(&b, 1e-12)
            .map_err(|e| ModalError::Numerical(e.to_string()))?;
        for (i, a) in amp.iter_mut().enumerate() {
            *a += x[(i, 0)].norm();
        }
        let fit = &vand * &x;
        for r in 0..m {
            resid += (fit[(r, 0)].re - ch[r]).powi(2);
            total += ch[r] * ch[r];
        }
    }
    let nyquist = 0.5 / dt;
    let mut found: Vec<(f64, ModeEstimate)> = zc
        .iter()
        .zip(&amp)
        .filter(|(z, _)| z.im > 1e-9 && z.norm() > 0.0)
        .map(|(z, &a)| {
            let s = z.ln() / dt;
            (
                a,
                ModeEstimate {
                    frequency_hz: s.im / TAU,
                    damping_ratio: -s.re / s.norm(),
                    decay_rate_per_s: -s.re,
                },
            )
        })
        .filter(|(_, e)| e.frequency_hz > 0.0 && e.frequency_hz < 0.95 * nyquist)
        .collect();
    if found.len() < modes {
        return Err(ModalError::Modes {
            found: found.len(),
            wanted: modes,
        });
    }
    found.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<ModeEstimate> = found.into_iter().take(modes).map(|(_, e)| e).collect();
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    Ok(ModalFit {
        modes: out,
        duration_s: m as f64 * dt,
        samples: m,
        residual: if total > 0.0 {
            (resid / total).sqrt()
        } else {
            0.0
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_damped_modes_in_two_channels_are_found() {
        let dt = 1e-3;
        let (f1, z1, f2, z2) = (2.6, 0.03, 3.1, 0.012);
        let mode = |f: f64, z: f64, t: f64, ph: f64| {
            let w = TAU * f / (1.0 - z * z).sqrt();
            (-z * w * t).exp() * (TAU * f * t + ph).cos()
        };
        let n = 20_000;
        let q = 5e-6;
        let quant = |v: f64| (v / q).round() * q;
        let h: Vec<f64> = (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                quant(0.004 * mode(f1, z1, t, 0.0) + 0.001 * mode(f2, z2, t, 0.4))
            })
            .collect();
        let a: Vec<f64> = (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                quant(0.01 * mode(f1, z1, t, 1.0) - 0.03 * mode(f2, z2, t, 0.2))
            })
            .collect();
        let fit = fit_decay(dt, &h, &a, [15e-6, 3e-4], 6.3, 2).expect("fits");
        assert_eq!(fit.modes.len(), 2);
        let (m1, m2) = (fit.modes[0], fit.modes[1]);
        assert!((m1.frequency_hz - f1).abs() < 0.01, "{m1:?}");
        assert!((m2.frequency_hz - f2).abs() < 0.01, "{m2:?}");
        assert!((m1.damping_ratio - z1).abs() < 0.002, "{m1:?}");
        assert!((m2.damping_ratio - z2).abs() < 0.002, "{m2:?}");
        // The decay rate is zeta w_n (positive, decaying), and the pole is -rate + i w_d.
        for (m, f, z) in [(m1, f1, z1), (m2, f2, z2)] {
            let rate = z * TAU * f / (1.0 - z * z).sqrt();
            assert!(
                (m.decay_rate_per_s - rate).abs() < 0.1 * rate,
                "{m:?}: {rate}"
            );
            let p = m.pole();
            assert!(
                p.re < 0.0 && (p.im - TAU * m.frequency_hz).abs() < 1e-12,
                "{p}"
            );
        }
    }

    #[test]
    fn four_samples_are_too_short() {
        for n in [3, 4] {
            let x = vec![1e-3; n];
            let e = fit_decay(1e-3, &x, &x, [1e-6, 1e-6], 6.0, 2).unwrap_err();
            assert!(matches!(e, ModalError::TooShort(_)), "{n}: {e}");
        }
    }
}
