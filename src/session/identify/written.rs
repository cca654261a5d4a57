//! The identified profile: the current one with the identified values and their provenance.

use super::*;

/// The current profile with the identified values, their uncertainties in `[uncertainty]` (as
/// that table holds them: expanded, `UNCERTAINTY_COVERAGE_K` times the 1-sd values the fits
/// give) and where each came from in `[provenance]`.
pub fn identified_profile(
    base: &Profile,
    values: &[Identified],
    name: &str,
    provenance: impl Fn(&Identified) -> String,
) -> Profile {
    let mut p = base.clone();
    p.name = name.to_string();
    p.description = format!(
        "Identified by flutterlab from wind-off maneuvers; values not identified are {}'s.",
        base.name
    );
    for v in values {
        let x = v.number();
        let u = v.uncertainty.as_f64().unwrap_or(0.0);
        match v.key {
            "inertia.m_w_kg" => p.inertia.m_w_kg = x,
            "inertia.x_w_m" => p.inertia.x_w_m = x,
            "inertia.i_w_kg_m2" => p.inertia.i_w_kg_m2 = x,
            "inertia.i_a_kg_m2" => p.inertia.i_a_kg_m2 = x,
            "inertia.m_h_kg" => p.inertia.m_h_kg = x,
            "stiffness.k_h_n_m" => p.stiffness.k_h_n_m = x,
            "stiffness.k_a_lin_nm_rad" => p.stiffness.k_a_lin_nm_rad = x,
            "damping.zeta_a" => p.damping.zeta_a = x,
            "damping.zeta_h" => p.damping.zeta_h = x,
            "damping.coulomb_f_d_n" => p.damping.coulomb_f_d_n = x,
            "stiffness.cam_nm" => {
                if let (Value::Array(c), Value::Array(cu)) = (&v.value, &v.uncertainty) {
                    for i in 0..4 {
                        p.stiffness.cam_nm[i] = c[i].as_f64().unwrap_or(f64::NAN);
                        p.uncertainty.insert(
                            format!("stiffness.cam_nm[{i}]"),
                            UNCERTAINTY_COVERAGE_K * cu[i].as_f64().unwrap_or(0.0),
                        );
                    }
                    let u: Vec<f64> = (0..4).map(|i| cu[i].as_f64().unwrap_or(0.0)).collect();
                    p.covariance = v.covariance.as_ref().and_then(|c| cam_covariance(c, &u));
                }
            }
            _ => continue,
        }
        if v.key != "stiffness.cam_nm" {
            p.uncertainty
                .insert(v.key.to_string(), UNCERTAINTY_COVERAGE_K * u);
        }
        p.provenance.insert(v.key.to_string(), provenance(v));
    }
    // A covariance of the base profile that names a value identified anew no longer holds.
    if p.covariance
        .as_ref()
        .is_some_and(|c| c.keys.iter().any(|k| values.iter().any(|v| v.key == k)))
    {
        p.covariance = None;
    }
    p
}

/// The cam terms' `[covariance]`: the fit's correlations at the written uncertainties `u`
/// (1 sd), so that its variances are the `[uncertainty]` entries over `k`. `None` when the
/// fit gives no correlation to carry (a zero or non-finite variance, or a 4 x 4 matrix not
/// given).
pub fn cam_covariance(c: &[Vec<f64>], u: &[f64]) -> Option<crate::model::profile::Covariance> {
    let n = u.len();
    if c.len() != n || c.iter().any(|r| r.len() != n) {
        return None;
    }
    if (0..n).any(|i| !(c[i][i].is_finite() && c[i][i] > 0.0 && u[i].is_finite() && u[i] > 0.0)) {
        return None;
    }
    let matrix: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    if i == j {
                        u[i] * u[i]
                    } else {
                        // Symmetric by construction: the mean of the two correlations.
                        let r = 0.5 * (c[i][j] + c[j][i]) / (c[i][i] * c[j][j]).sqrt();
                        r.clamp(-1.0, 1.0) * u[i] * u[j]
                    }
                })
                .collect()
        })
        .collect();
    let cov = crate::model::profile::Covariance {
        keys: (0..n).map(|i| format!("stiffness.cam_nm[{i}]")).collect(),
        matrix,
    };
    cov.cholesky().is_ok().then_some(cov)
}
