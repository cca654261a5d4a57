//! The closed loop's flutter speed, poles and responses on matrices (pure: matrices in,
//! numbers out; the caller linearises the model at each speed).
//!
//! - [`find_crossing`]: the first speed of a grid where a spectral radius reaches 1, then
//!   bisected (the closed loop's flutter speed, or the open loop's on its discrete plant).
//! - [`continuous_pole`]: a discrete pole's continuous equivalent `s = ln z / T`, its
//!   frequency `|Im s| / 2 pi` and damping ratio `-Re s / |s|`.
//! - [`track_nearest`]: poles followed from speed to speed by continuity (the V-g table).
//! - [`ClosedLoopIo`]: the closed loop of [`super::analysis::closed_loop`] with two inputs
//!   more, a disturbance on the plant (the gust, not delayed) and an added command (the
//!   feed-forward, through the loop's delay like the feedback's), its frequency response at
//!   `z = exp(i omega T)` and its time response.

use super::analysis::{LinearLaw, Plant};
use super::discretize::{zoh, zoh_with_delay};
use super::riccati::eigenvalues;
use super::{ControlError, check_shape};
use nalgebra::{Complex, DMatrix, DVector};

/// A discrete pole and its continuous equivalent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pole {
    pub z: Complex<f64>,
    /// `ln z / T`, 1/s
    pub s: Complex<f64>,
    pub frequency_hz: f64,
    /// `-Re s / |s|` (1 for a pole at z = 0: infinitely fast)
    pub damping_ratio: f64,
}

/// The continuous equivalent of the discrete pole `z` at the sample period `dt_s`.
pub fn continuous_pole(z: Complex<f64>, dt_s: f64) -> Pole {
    if z.norm() < 1e-300 {
        return Pole {
            z,
            s: Complex::new(f64::NEG_INFINITY, 0.0),
            frequency_hz: 0.0,
            damping_ratio: 1.0,
        };
    }
    let s = z.ln() / dt_s;
    let n = s.norm();
    Pole {
        z,
        s,
        frequency_hz: s.im.abs() / std::f64::consts::TAU,
        damping_ratio: if n > 0.0 { -s.re / n } else { 0.0 },
    }
}

/// Where a spectral radius first reaches 1 over a speed grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// the speed where the radius reaches 1 (bisected to `tol`), `None` if it stays below 1
    pub speed: Option<f64>,
    /// the radius is already at or above 1 at the grid's first speed
    pub unstable_at_start: bool,
    /// the radius at the crossing's stable end (or at the last speed without a crossing)
    pub rho: f64,
}

/// The first speed of `speeds` (ascending) at which `rho(speed) >= 1`, bisected between it and
/// the speed before to `tol` (m/s).
pub fn find_crossing<E>(
    speeds: &[f64],
    tol: f64,
    mut rho: impl FnMut(f64) -> Result<f64, E>,
) -> Result<Crossing, E> {
    let mut prev: Option<(f64, f64)> = None;
    for &u in speeds {
        let r = rho(u)?;
        if r >= 1.0 {
            let Some((mut lo, mut r_lo)) = prev else {
                return Ok(Crossing {
                    speed: Some(u),
                    unstable_at_start: true,
                    rho: r,
                });
            };
            let mut hi = u;
            while hi - lo > tol {
                let mid = 0.5 * (lo + hi);
                let rm = rho(mid)?;
                if rm >= 1.0 {
                    hi = mid;
                } else {
                    lo = mid;
                    r_lo = rm;
                }
            }
            return Ok(Crossing {
                speed: Some(0.5 * (lo + hi)),
                unstable_at_start: false,
                rho: r_lo,
            });
        }
        prev = Some((u, r));
    }
    Ok(Crossing {
        speed: None,
        unstable_at_start: false,
        rho: prev.map_or(f64::NAN, |p| p.1),
    })
}

/// The discrete poles of `a` with their continuous equivalents.
pub fn poles(a: &DMatrix<f64>, dt_s: f64) -> Result<Vec<Pole>, ControlError> {
    Ok(eigenvalues(a)?
        .into_iter()
        .map(|z| continuous_pole(z, dt_s))
        .collect())
}

/// The pole of largest modulus in the upper half-plane (a real pole where there is none).
pub fn dominant(poles: &[Pole]) -> Option<Pole> {
    poles
        .iter()
        .filter(|p| p.z.im >= 0.0)
        .copied()
        .max_by(|a, b| a.z.norm().total_cmp(&b.z.norm()))
}

/// Follows `reference` (continuous poles, 1/s) into `candidates`: for each reference pole, in
/// order, the nearest candidate (by `|s - s_ref|`) not yet taken; `None` where none is left.
pub fn track_nearest(reference: &[Complex<f64>], candidates: &[Pole]) -> Vec<Option<Pole>> {
    let mut taken = vec![false; candidates.len()];
    reference
        .iter()
        .map(|r| {
            let best = candidates
                .iter()
                .enumerate()
                .filter(|(i, p)| !taken[*i] && p.s.re.is_finite() && p.z.im >= 0.0)
                .min_by(|(_, a), (_, b)| (a.s - r).norm().total_cmp(&(b.s - r).norm()));
            best.map(|(i, p)| {
                taken[i] = true;
                *p
            })
        })
        .collect()
}

/// The closed loop with its inputs: `x[k+1] = A x[k] + bw w[k] + bu u_add[k]`, the state
/// `[plant; delay line; law]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopIo {
    pub a: DMatrix<f64>,
    /// the disturbance's column (zero-order held, not delayed)
    pub bw: DVector<f64>,
    /// an added command's column (through the loop's delay; the law told of it when
    /// `law_applied` was given)
    pub bu: DVector<f64>,
    /// the plant's states are the first `plant_states`
    pub plant_states: usize,
    pub dt_s: f64,
}

/// The closed loop of `plant` around `law` (none: the open loop, the flap held at centre) with
/// `delay_s` of loop delay, a continuous disturbance column `g` on the plant
/// (`x' = A x + B u + g w`) and an added command. `law_applied` is how the law's state takes
/// the command applied (an observer predicts with it: its model's input column), `None` for a
/// law that ignores it.
pub fn closed_loop_io(
    plant: &Plant,
    law: Option<&LinearLaw>,
    delay_s: f64,
    g: &DVector<f64>,
    law_applied: Option<&DVector<f64>>,
) -> Result<ClosedLoopIo, ControlError> {
    plant.validate()?;
    let n = plant.a.nrows();
    check_shape(
        "the disturbance column",
        &DMatrix::from_column_slice(g.len(), 1, g.as_slice()),
        n,
        1,
    )?;
    let delayed = zoh_with_delay(&plant.a, &plant.b, plant.dt_s, delay_s)?;
    let (_, gd) = zoh(
        &plant.a,
        &DMatrix::from_column_slice(n, 1, g.as_slice()),
        plant.dt_s,
    )?;
    let np = delayed.a.nrows();
    let (a, nc) = match law {
        Some(law) => (
            super::analysis::closed_loop(plant, law, delay_s)?,
            law.a.nrows(),
        ),
        None => (delayed.a.clone(), 0),
    };
    let mut bw = DVector::zeros(np + nc);
    bw.rows_mut(0, n).copy_from(&gd.column(0));
    let mut bu = DVector::zeros(np + nc);
    bu.rows_mut(0, np).copy_from(&delayed.b.column(0));
    if let (Some(_), Some(la)) = (law, law_applied) {
        check_shape(
            "the law's applied-command column",
            &DMatrix::from_column_slice(la.len(), 1, la.as_slice()),
            nc,
            1,
        )?;
        bu.rows_mut(np, nc).copy_from(la);
    }
    Ok(ClosedLoopIo {
        a,
        bw,
        bu,
        plant_states: n,
        dt_s: plant.dt_s,
    })
}

impl ClosedLoopIo {
    /// The state's steady response at `omega` (rad/s) to the input column `b` (complex: a
    /// disturbance and a filtered command together), `(z I - A)^-1 b`, `z = exp(i omega T)`.
    pub fn response(
        &self,
        omega: f64,
        b: &DVector<Complex<f64>>,
    ) -> Result<DVector<Complex<f64>>, ControlError> {
        let n = self.a.nrows();
        let z = Complex::new(0.0, omega * self.dt_s).exp();
        let mut m: DMatrix<Complex<f64>> = self.a.map(|v| Complex::new(-v, 0.0));
        for i in 0..n {
            m[(i, i)] += z;
        }
        m.lu().solve(b).ok_or_else(|| ControlError::NotFinite {
            what: format!(
                "the response at {:.4} Hz (z I - A singular)",
                omega / std::f64::consts::TAU
            ),
        })
    }

    /// The state's response at `omega` to a disturbance `w` of phasor 1 (sampled at the middle
    /// of each period, `exp(i omega T/2)`) with an added command of phasor `u_add` per unit `w`.
    pub fn disturbance_response(
        &self,
        omega: f64,
        u_add: Complex<f64>,
    ) -> Result<DVector<Complex<f64>>, ControlError> {
        let half = Complex::new(0.0, 0.5 * omega * self.dt_s).exp();
        let b = DVector::from_fn(self.a.nrows(), |i, _| {
            half * self.bw[i] + u_add * self.bu[i]
        });
        self.response(omega, &b)
    }

    /// One step of the time response from `x`: `x <- A x + bw w + bu u_add` (into `next`).
    pub fn step(&self, x: &DVector<f64>, w: f64, u_add: f64, next: &mut DVector<f64>) {
        next.gemv(1.0, &self.a, x, 0.0);
        next.axpy(w, &self.bw, 1.0);
        next.axpy(u_add, &self.bu, 1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_crossing_is_bisected_to_the_tolerance() {
        // rho(u) = u / 7.3: crosses 1 at 7.3
        let speeds: Vec<f64> = (1..=20).map(|i| i as f64).collect();
        let c = find_crossing(&speeds, 1e-6, |u| Ok::<_, ()>(u / 7.3)).unwrap();
        assert!((c.speed.unwrap() - 7.3).abs() < 1e-6, "{c:?}");
        assert!(!c.unstable_at_start);
        let none = find_crossing(&speeds, 1e-6, |u| Ok::<_, ()>(u / 70.0)).unwrap();
        assert_eq!(none.speed, None);
        let start = find_crossing(&speeds, 1e-6, |_| Ok::<_, ()>(1.5)).unwrap();
        assert!(start.unstable_at_start);
    }

    #[test]
    fn a_continuous_pole_comes_back_from_its_discrete_one() {
        // s = -zeta w + i w sqrt(1 - zeta^2), z = exp(s T)
        let (w, zeta, dt) = (2.0 * std::f64::consts::PI * 3.0, 0.05, 0.001);
        let s = Complex::new(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
        let p = continuous_pole((s * dt).exp(), dt);
        assert!((p.frequency_hz - 3.0 * (1.0 - zeta * zeta).sqrt()).abs() < 1e-9);
        assert!((p.damping_ratio - zeta).abs() < 1e-9);
    }
}
