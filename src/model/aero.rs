//! Aerodynamic models of PHYSICS.md (section 2.1 of the dissertation): lift and moment on the
//! section as linear functions of the motion, split into apparent-mass terms (multiplying the
//! accelerations, moved to the left side of the equations of motion) and the rest.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Default number of Peters inflow states (the dissertation uses 6).
pub const DEFAULT_LAG_STATES: usize = 6;
/// Largest number of Peters inflow states supported.
pub const MAX_LAG_STATES: usize = 12;

/// The five aerodynamic models, by their command-line names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AeroKind {
    /// Model 1 (eqs 3, 75-76): lift from the angle alone.
    QuasiStatic,
    /// Model 2 (eq 5): lift from the three-quarter-chord downwash.
    QuasiSteady,
    /// Model 3 (eqs 17, 79-80): apparent mass plus quasi-steady circulation, C(k) = 1.
    Unsteady,
    /// Model 4 (eqs 9-16, 57-63): Peters finite-state inflow with N lag states.
    Peters,
    /// Model 5 (eqs 81-86): circulatory lift, moment of model 3; chapter 8's time-domain model.
    Section62,
}

impl AeroKind {
    pub const ALL: [AeroKind; 5] = [
        AeroKind::QuasiStatic,
        AeroKind::QuasiSteady,
        AeroKind::Unsteady,
        AeroKind::Peters,
        AeroKind::Section62,
    ];

    pub fn name(self) -> &'static str {
        match self {
            AeroKind::QuasiStatic => "quasi-static",
            AeroKind::QuasiSteady => "quasi-steady",
            AeroKind::Unsteady => "unsteady",
            AeroKind::Peters => "peters",
            AeroKind::Section62 => "section-6.2",
        }
    }

    /// The next model in [`AeroKind::ALL`] (the console's model switch).
    pub fn next(self) -> AeroKind {
        let i = AeroKind::ALL.iter().position(|k| *k == self).unwrap_or(0);
        AeroKind::ALL[(i + 1) % AeroKind::ALL.len()]
    }
}

impl fmt::Display for AeroKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for AeroKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        AeroKind::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown aerodynamic model `{s}`; expected one of {}",
                    AeroKind::ALL.map(|k| k.name()).join(", ")
                )
            })
    }
}

/// How the circulatory moment about the pitch axis is formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MomentForm {
    /// `M = b*(1/2 + a)*L` (lift acting at the quarter chord).
    #[default]
    Geometric,
    /// `M = (CM_alpha/CL_alpha)*b*L`, i.e. eq 4 / eq 6 with the measured CM_alpha.
    CmAlpha,
}

/// An aerodynamic model with its options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AeroModel {
    pub kind: AeroKind,
    /// Peters inflow states N (used by `peters` only).
    pub lag_states: usize,
    pub moment: MomentForm,
}

impl AeroModel {
    pub fn new(kind: AeroKind) -> Self {
        AeroModel {
            kind,
            lag_states: DEFAULT_LAG_STATES,
            moment: MomentForm::Geometric,
        }
    }

    /// Number of aerodynamic states the model adds to the structure's four.
    pub fn states(&self) -> usize {
        if self.kind == AeroKind::Peters {
            self.lag_states
        } else {
            0
        }
    }

    /// A label such as `peters N=6` or `section-6.2`.
    pub fn label(&self) -> String {
        let mut s = self.kind.name().to_string();
        if self.kind == AeroKind::Peters {
            s.push_str(&format!(" N={}", self.lag_states));
        }
        if self.moment == MomentForm::CmAlpha {
            s.push_str(" (CM_alpha)");
        }
        s
    }
}

/// Peters inflow matrices for N states (PHYSICS.md model 4).
#[derive(Debug, Clone, PartialEq)]
pub struct PetersMatrices {
    /// `A = D + d*b^T + c*d^T + 1/2*c*b^T`, N x N, row-major.
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
    pub d: Vec<f64>,
}

fn factorial_ratio(hi: usize, lo: usize) -> f64 {
    // hi! / lo!
    (lo + 1..=hi).fold(1.0, |acc, k| acc * k as f64)
}

impl PetersMatrices {
    pub fn new(n: usize) -> Self {
        assert!(
            (1..=MAX_LAG_STATES).contains(&n),
            "1 <= N <= {MAX_LAG_STATES}"
        );
        let mut b = vec![0.0; n];
        let mut c = vec![0.0; n];
        let mut d = vec![0.0; n];
        for i in 1..=n {
            let sign = if (i - 1) % 2 == 0 { 1.0 } else { -1.0 };
            b[i - 1] = if i < n {
                let fact_i = factorial_ratio(i, 0);
                sign * factorial_ratio(n + i - 1, n - i - 1) / (fact_i * fact_i)
            } else {
                sign
            };
            c[i - 1] = 2.0 / i as f64;
        }
        d[0] = 0.5;
        let mut a = vec![0.0; n * n];
        for i in 1..=n {
            for j in 1..=n {
                let dij = if i == j + 1 {
                    1.0 / (2.0 * i as f64)
                } else if j == i + 1 {
                    -1.0 / (2.0 * i as f64)
                } else {
                    0.0
                };
                let (ii, jj) = (i - 1, j - 1);
                a[ii * n + jj] = dij + d[ii] * b[jj] + c[ii] * d[jj] + 0.5 * c[ii] * b[jj];
            }
        }
        PetersMatrices { a, b, c, d }
    }
}

/// Linear aerodynamic loads, `L = la·[hdd, add] + lift_rest`, `M = ma·[hdd, add] + moment_rest`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Loads {
    /// Lift, N (up positive).
    pub lift: f64,
    /// Moment about the pitch axis, N m (nose up positive).
    pub moment: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peters_b_for_six_states_matches_physics_md() {
        // PHYSICS.md: "Check: for N = 6, b = [30, -210, 560, -630, 252, -1]."
        let p = PetersMatrices::new(6);
        assert_eq!(p.b, vec![30.0, -210.0, 560.0, -630.0, 252.0, -1.0]);
        assert_eq!(p.c[2], 2.0 / 3.0);
    }

    #[test]
    fn names_round_trip() {
        for k in AeroKind::ALL {
            assert_eq!(k.name().parse::<AeroKind>().unwrap(), k);
        }
        let e = "vortex".parse::<AeroKind>().unwrap_err();
        assert!(e.contains("vortex") && e.contains("section-6.2"), "{e}");
    }
}
