//! p-method flutter analysis against the reference results of PHYSICS.md ("Flutter by the
//! p-method"), mode tracking, and the `flutterlab flutter` command line.

use flutterlab::model::eigen;
use flutterlab::model::flutter::{ModeTracker, PMethod, SpeedRange, analyze};
use flutterlab::model::{AeroKind, AeroModel, Inputs, ModelConfig, Profile, System};
use nalgebra::Complex;
use std::process::Command;

fn rel(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs()
}

fn hodges_range() -> SpeedRange {
    SpeedRange::new(0.01, 4.0, 0.005).unwrap()
}

fn nata_range() -> SpeedRange {
    SpeedRange::new(0.1, 30.0, 0.05).unwrap()
}

fn flutter_of(profile: &Profile, kind: AeroKind, range: &SpeedRange) -> (f64, f64, f64) {
    let a = analyze(profile, AeroModel::new(kind), range).unwrap();
    let f = a
        .flutter
        .unwrap_or_else(|| panic!("{kind}: no flutter in range"));
    (f.flutter_speed, f.reduced_speed, f.frequency_ratio)
}

#[test]
fn hodges_quasi_static_flutter_to_the_analytic_solution() {
    // PHYSICS.md: "the Hodges quasi-static case solved analytically gives U_F/(b w_a) =
    // 1.842517, W_F/w_a = 0.556787" (the document rounds these to 1.843 and 0.5565).
    let (_, us, ratio) = flutter_of(&Profile::hodges(), AeroKind::QuasiStatic, &hodges_range());
    assert!((us - 1.842517).abs() < 1e-4, "U_F/(b w_a) = {us}");
    assert!((ratio - 0.556787).abs() < 1e-4, "W_F/w_a = {ratio}");
}

#[test]
fn hodges_quasi_static_flutter_against_the_document_loosely() {
    // Looser check against the document's printed values (PHYSICS.md: "Hodges typical section
    // ..., quasi-static | U_F/(b w_a) = 1.843, W_F/w_a = 0.5565").
    let (_, us, ratio) = flutter_of(&Profile::hodges(), AeroKind::QuasiStatic, &hodges_range());
    assert!(rel(us, 1.843) < 0.005, "U_F/(b w_a) = {us}");
    assert!(rel(ratio, 0.5565) < 0.005, "W_F/w_a = {ratio}");
}

#[test]
fn hodges_peters_six_state_flutter() {
    // PHYSICS.md: "same, Peters N = 6 | U_F/(b w_a) = 2.165, W_F/w_a = 0.6557 (an independent
    // computation gives 0.6545)".
    let (_, us, ratio) = flutter_of(&Profile::hodges(), AeroKind::Peters, &hodges_range());
    assert!(rel(us, 2.165) < 0.005, "U_F/(b w_a) = {us}");
    assert!(rel(ratio, 0.655) < 0.005, "W_F/w_a = {ratio}");
    assert!(rel(ratio, 0.6557) < 0.005 && rel(ratio, 0.6545) < 0.005);
}

#[test]
fn nata_flutter_speeds_pinned_to_the_independent_implementation() {
    // PHYSICS.md: "An independent implementation of exactly these equations (Table 3,
    // rho = 1.225, Peters N = 6) gives quasi-static 9.757, unsteady 10.800, Peters 12.534 m/s".
    // Held within 0.1 %: a few-percent error in any aerodynamic term fails this (doubling the
    // U*alphadot apparent-mass lift term moves the unsteady speed by -5 %).
    let p = Profile::nata2();
    assert_eq!((p.damping.zeta_h, p.damping.zeta_a), (0.0416, 0.0322));
    assert_eq!(p.air.rho_kg_m3, 1.225);
    for (kind, want) in [
        (AeroKind::QuasiStatic, 9.757),
        (AeroKind::Unsteady, 10.800),
        (AeroKind::Peters, 12.534),
    ] {
        let (u, _, _) = flutter_of(&p, kind, &nata_range());
        assert!(
            rel(u, want) < 0.001,
            "{kind}: U_F = {u} m/s, independent implementation {want} m/s"
        );
    }
}

#[test]
fn nata_flutter_speeds_against_the_document_loosely() {
    // Looser check against the document's Fig 36 (PHYSICS.md: "NATA II wing, Table 3, zeta_h
    // 0.0416, zeta_a 0.0322 (Fig 36) | quasi-static 9.73 m/s; unsteady 10.57 m/s; Peters N=6
    // 12.57 m/s"). The document's unsteady value is 2 % below its own equations', so this
    // check is loose (4 %); the tight one is against the independent implementation above.
    let p = Profile::nata2();
    for (kind, want) in [
        (AeroKind::QuasiStatic, 9.73),
        (AeroKind::Unsteady, 10.57),
        (AeroKind::Peters, 12.57),
    ] {
        let (u, _, _) = flutter_of(&p, kind, &nata_range());
        assert!(
            rel(u, want) < 0.04,
            "{kind}: U_F = {u} m/s, document {want}"
        );
    }
}

#[test]
fn more_structural_damping_raises_the_flutter_speed() {
    // PHYSICS.md: "more structural damping raises the flutter speed (Fig 37)".
    for kind in [AeroKind::Unsteady, AeroKind::Peters, AeroKind::Section62] {
        let mut speeds = Vec::new();
        for scale in [0.0, 1.0, 2.0] {
            let mut p = Profile::nata2();
            p.damping.zeta_h *= scale;
            p.damping.zeta_a *= scale;
            speeds.push(flutter_of(&p, kind, &nata_range()).0);
        }
        assert!(
            speeds[0] < speeds[1] && speeds[1] < speeds[2],
            "{kind}: U_F for damping x0, x1, x2 = {speeds:?}"
        );
    }
}

#[test]
fn flutter_point_is_the_zero_damping_crossing() {
    // Just below the located speed the flutter mode is damped, just above it grows.
    let p = Profile::nata2();
    let mut pm = PMethod::new(&p, AeroModel::new(AeroKind::Peters)).unwrap();
    let f = pm.analyze(&nata_range()).unwrap().flutter.unwrap();
    let w = f.frequency_ratio * pm.omega_alpha();
    let near = |pm: &mut PMethod, u: f64| {
        *pm.eigenvalues(u)
            .unwrap()
            .iter()
            .min_by(|a, b| (a.im - w).abs().total_cmp(&(b.im - w).abs()))
            .unwrap()
    };
    assert!(near(&mut pm, f.flutter_speed * 0.999).re < 0.0);
    assert!(near(&mut pm, f.flutter_speed * 1.001).re > 0.0);
    assert!(near(&mut pm, f.flutter_speed).re.abs() < 1e-6);
}

#[test]
fn consistency_p_method_eigenvalues_equal_those_of_the_state_matrix() {
    // A consistency check, not a physics check: the p-method's matrix and
    // `System::state_matrix` are both built from `System::derivatives`, so this shows only
    // that the two constructions agree. The physics of the matrix is checked against the
    // equations written out by hand in `state_matrix_entries_follow_the_equations_by_hand`.
    let p = Profile::nata2();
    for kind in AeroKind::ALL {
        let aero = AeroModel::new(kind);
        let sys = System::new(&p, ModelConfig::linear(aero));
        let mut pm = PMethod::new(&p, aero).unwrap();
        for u in [0.0, 5.0, 12.0] {
            let mut a: Vec<Complex<f64>> = eigen::eigenvalues(&sys.state_matrix(u)).unwrap();
            let mut b: Vec<Complex<f64>> = pm.eigenvalues(u).unwrap().to_vec();
            let key = |z: &Complex<f64>| {
                (z.re * 1e6).round() as i64 * 1_000_000 + (z.im * 1e3).round() as i64
            };
            a.sort_by_key(key);
            b.sort_by_key(key);
            for (x, y) in a.iter().zip(&b) {
                assert!(
                    (x - y).norm() < 1e-9 * (1.0 + x.norm()),
                    "{kind} at {u}: {x} vs {y}"
                );
            }
        }
    }
}

/// Lift and moment of the aerodynamic models of PHYSICS.md written out by hand, as
/// coefficients on `[hdd, add, hd, ad, h, alpha]` (Peters: with its inflow at zero).
fn hand_load_coefficients(p: &Profile, kind: AeroKind, u: f64) -> ([f64; 6], [f64; 6]) {
    let pi = std::f64::consts::PI;
    let (rho, b, s, a) = (
        p.air.rho_kg_m3,
        p.geometry.semichord_m,
        p.geometry.span_m,
        p.geometry.pitch_axis_a,
    );
    let cla = p.aero.cl_alpha_per_rad;
    let nc = pi * rho * b * b * s; // pi rho b^2 s
    let q = cla * rho * u * b * s; // circulatory lift per unit downwash
    let e = b * (0.5 + a); // circulatory moment arm
    let wa = b * (0.5 - a); // downwash at 3/4 chord per alphadot
    // Lift L and moment M as coefficients on [hdd, add, hd, ad, h, alpha].
    match kind {
        AeroKind::QuasiStatic => {
            // L = CLa rho U^2 b s alpha, M = b (1/2 + a) L
            let l = [0.0, 0.0, 0.0, 0.0, 0.0, q * u];
            (l, l.map(|v| e * v))
        }
        AeroKind::QuasiSteady => {
            // L = CLa rho U b s w, w = hd + U alpha + b (1/2 - a) ad
            let l = [0.0, 0.0, q, q * wa, 0.0, q * u];
            (l, l.map(|v| e * v))
        }
        AeroKind::Unsteady | AeroKind::Peters => {
            // L = pi rho b^2 s (hdd + U ad - b a add) + CLa rho U b s w
            let l = [nc, -nc * b * a, q, nc * u + q * wa, 0.0, q * u];
            // M = b (1/2 + a) L - pi rho b^3 s (hdd/2 + U ad + b (1/8 - a/2) add)
            let nm = [
                nc * b / 2.0,
                nc * b * b * (0.125 - a / 2.0),
                0.0,
                nc * b * u,
                0.0,
                0.0,
            ];
            let mut m = [0.0; 6];
            for k in 0..6 {
                m[k] = e * l[k] - nm[k];
            }
            (l, m)
        }
        AeroKind::Section62 => {
            // circulatory lift only; the moment of model 3 (at a = -1/2: its apparent-mass
            // part alone)
            assert_eq!(a, -0.5, "hand model of section-6.2 written for a = -1/2");
            let l = [0.0, 0.0, q, q * wa, 0.0, q * u];
            let nm = [
                nc * b / 2.0,
                nc * b * b * (0.125 - a / 2.0),
                0.0,
                nc * b * u,
                0.0,
                0.0,
            ];
            (l, nm.map(|v| -v))
        }
    }
}

/// The linearised section of PHYSICS.md written out by hand (eqs 37-40 with models 1, 3, 4
/// and 5, linear pitch stiffness, viscous damping), as `Mass * [hdd, add] + C * [hd, ad] +
/// K * [h, alpha] + G * lambda = 0` and, for Peters, `A lambdadot + (U/b) lambda =
/// c (hdd + U ad + b (1/2 - a) add)`; returns the first-order state matrix for
/// `x = [h, hdot, alpha, alphadot, lambda...]`. Independent of `System`.
fn hand_state_matrix(p: &Profile, kind: AeroKind, n_lag: usize, u: f64) -> Vec<Vec<f64>> {
    let (rho, b, s, a) = (
        p.air.rho_kg_m3,
        p.geometry.semichord_m,
        p.geometry.span_m,
        p.geometry.pitch_axis_a,
    );
    let (m_h, i_a) = (p.inertia.m_h_kg, p.inertia.i_a_kg_m2);
    let sx = p.inertia.m_w_kg * p.inertia.x_w_m;
    let (k_h, k_a) = (p.stiffness.k_h_n_m, p.stiffness.k_a_lin_nm_rad);
    // c = 2 zeta sqrt(m k)
    let c_h = 2.0 * p.damping.zeta_h * (m_h * k_h).sqrt();
    let c_a = 2.0 * p.damping.zeta_a * (i_a * k_a).sqrt();
    let cla = p.aero.cl_alpha_per_rad;
    let q = cla * rho * u * b * s; // circulatory lift per unit downwash
    let e = b * (0.5 + a); // circulatory moment arm
    let wa = b * (0.5 - a); // downwash at 3/4 chord per alphadot
    let (lift, moment) = hand_load_coefficients(p, kind, u);
    // Left sides: plunge m_h hdd + S add + c_h hd + k_h h + L = 0,
    //             pitch  I_a add + S hdd + c_a ad + k_a alpha - M = 0.
    let mut r1 = [m_h, sx, c_h, 0.0, k_h, 0.0];
    let mut r2 = [sx, i_a, 0.0, c_a, 0.0, k_a];
    for k in 0..6 {
        r1[k] += lift[k];
        r2[k] -= moment[k];
    }
    // Inflow: lambda0 = 1/2 sum b_n lambda_n enters the circulatory lift as w - lambda0.
    let n_lag = if kind == AeroKind::Peters { n_lag } else { 0 };
    let nn = n_lag as i64;
    let fact = |k: i64| (1..=k).map(|v| v as f64).product::<f64>();
    let bv: Vec<f64> = (1..=nn)
        .map(|n| {
            let sign = if n % 2 == 1 { 1.0 } else { -1.0 };
            if n < nn {
                sign * fact(nn + n - 1) / fact(nn - n - 1) / (fact(n) * fact(n))
            } else {
                sign
            }
        })
        .collect();
    let g1: Vec<f64> = bv.iter().map(|bn| -q * bn / 2.0).collect();
    let g2: Vec<f64> = bv.iter().map(|bn| e * q * bn / 2.0).collect();
    // Solve the 2 x 2 mass system for hdd and add as rows on x.
    let dim = 4 + n_lag;
    let det = r1[0] * r2[1] - r1[1] * r2[0];
    let inv = [[r2[1] / det, -r1[1] / det], [-r2[0] / det, r1[0] / det]];
    // Right side -(C, K, G) in state order.
    let rhs = |r: &[f64; 6], g: &[f64]| {
        let mut v = vec![-r[4], -r[2], -r[5], -r[3]];
        v.extend(g.iter().map(|x| -x));
        v
    };
    let (f1, f2) = (rhs(&r1, &g1), rhs(&r2, &g2));
    let mut m = vec![vec![0.0; dim]; dim];
    m[0][1] = 1.0;
    m[2][3] = 1.0;
    for j in 0..dim {
        m[1][j] = inv[0][0] * f1[j] + inv[0][1] * f2[j];
        m[3][j] = inv[1][0] * f1[j] + inv[1][1] * f2[j];
    }
    if n_lag > 0 {
        // A = D + d b^T + c d^T + 1/2 c b^T, D[n][m] = 1/(2n) if n = m+1, -1/(2n) if n = m-1.
        let cv: Vec<f64> = (1..=n_lag).map(|n| 2.0 / n as f64).collect();
        let mut dv = vec![0.0; n_lag];
        dv[0] = 0.5;
        let mut am = nalgebra::DMatrix::<f64>::zeros(n_lag, n_lag);
        for i in 0..n_lag {
            for j in 0..n_lag {
                let (ni, nj) = (i + 1, j + 1);
                let d = if ni == nj + 1 {
                    1.0 / (2.0 * ni as f64)
                } else if nj == ni + 1 {
                    -1.0 / (2.0 * ni as f64)
                } else {
                    0.0
                };
                am[(i, j)] = d + dv[i] * bv[j] + cv[i] * dv[j] + 0.5 * cv[i] * bv[j];
            }
        }
        let ainv = am.try_inverse().unwrap();
        // lambdadot = A^-1 (c (hdd + U ad + wa add) - (U/b) lambda)
        let mut forcing = vec![0.0; dim];
        for j in 0..dim {
            forcing[j] = m[1][j] + wa * m[3][j];
        }
        forcing[3] += u;
        for i in 0..n_lag {
            for j in 0..dim {
                let mut v = 0.0;
                for k in 0..n_lag {
                    let lam = if j == 4 + k { u / b } else { 0.0 };
                    v += ainv[(i, k)] * (cv[k] * forcing[j] - lam);
                }
                m[4 + i][j] = v;
            }
        }
    }
    m
}

#[test]
fn state_matrix_entries_follow_the_equations_by_hand() {
    // A physics check of the matrix the p-method and the simulator share: every entry of
    // `System::state_matrix` against the equations of PHYSICS.md written out independently
    // above, on NATA II (a = -1/2), on NATA II with the pitch axis moved to a = -0.3 (so that
    // the circulatory moment arm b (1/2 + a) is not zero) and on the Hodges section.
    let nata = Profile::nata2();
    let mut moved = Profile::nata2();
    moved.geometry.pitch_axis_a = -0.3;
    let hodges = Profile::hodges();
    let cases: Vec<(&Profile, AeroKind, usize, f64)> = vec![
        (&nata, AeroKind::QuasiStatic, 0, 9.0),
        (&nata, AeroKind::QuasiSteady, 0, 9.0),
        (&nata, AeroKind::Unsteady, 0, 10.8),
        (&nata, AeroKind::Section62, 0, 10.8),
        (&nata, AeroKind::Peters, 6, 12.5),
        (&nata, AeroKind::Peters, 2, 7.0),
        (&moved, AeroKind::QuasiStatic, 0, 9.0),
        (&moved, AeroKind::QuasiSteady, 0, 9.0),
        (&moved, AeroKind::Unsteady, 0, 11.0),
        (&moved, AeroKind::Peters, 3, 11.0),
        (&hodges, AeroKind::QuasiStatic, 0, 1.8),
        (&hodges, AeroKind::Peters, 6, 2.1),
    ];
    for (p, kind, n_lag, u) in cases {
        let mut aero = AeroModel::new(kind);
        if kind == AeroKind::Peters {
            aero.lag_states = n_lag;
        }
        let sys = System::new(p, ModelConfig::linear(aero));
        let got = sys.state_matrix(u);
        let want = hand_state_matrix(p, kind, n_lag, u);
        assert_eq!(got.nrows(), want.len(), "{kind} N={n_lag}");
        let scale = want
            .iter()
            .flatten()
            .fold(0.0f64, |acc, v| acc.max(v.abs()));
        for (i, row) in want.iter().enumerate() {
            for (j, w) in row.iter().enumerate() {
                let g = got[(i, j)];
                assert!(
                    (g - w).abs() <= 1e-9 * w.abs() + 1e-12 * scale,
                    "{} a = {} {kind} N={n_lag} U {u}: A[{i}][{j}] = {g}, by hand {w}",
                    p.name,
                    p.geometry.pitch_axis_a
                );
            }
        }
    }
    // A few entries with Table 3's numbers written in: NATA II quasi-static at 9 m/s, where
    // the mass matrix is [[m_h, S], [S, I_a]] (S = m_w x_w, no apparent mass), the lift
    // stiffness is CLa rho U^2 b s, and with the pitch axis at the quarter chord the
    // aerodynamic moment vanishes.
    let sys = System::new(
        &nata,
        ModelConfig::linear(AeroModel::new(AeroKind::QuasiStatic)),
    );
    let a = sys.state_matrix(9.0);
    let s = 4.03 * 0.0364;
    let det = 10.25 * 0.0587 - s * s;
    let lift_slope = 5.45 * 1.225 * 81.0 * 0.149 * 1.206;
    assert!(rel(a[(1, 2)], (-lift_slope * 0.0587 + 23.201 * s) / det) < 1e-12);
    assert!(rel(a[(1, 0)], -2641.8 * 0.0587 / det) < 1e-12);
    assert!(rel(a[(3, 0)], 2641.8 * s / det) < 1e-12);
    assert!(rel(a[(3, 2)], (s * lift_slope - 10.25 * 23.201) / det) < 1e-12);
    let c_h = 2.0 * 0.0416 * (10.25f64 * 2641.8).sqrt();
    let c_a = 2.0 * 0.0322 * (0.0587f64 * 23.201).sqrt();
    assert!(rel(a[(1, 1)], -c_h * 0.0587 / det) < 1e-12);
    assert!(rel(a[(3, 3)], -c_a * 10.25 / det) < 1e-12);
    assert_eq!(
        (a[(0, 1)], a[(2, 3)], a[(0, 0)], a[(2, 2)]),
        (1.0, 1.0, 0.0, 0.0)
    );
}

#[test]
fn loads_follow_the_equations_by_hand_and_the_gust_adds_to_the_angle() {
    // `System::loads` (the lift and moment the balance reads) against the equations of
    // PHYSICS.md written out by hand, at a state with velocities and accelerations, for every
    // model; with a gust angle the loads are those of the angle of attack alpha + gust.
    let nata = Profile::nata2();
    let mut moved = Profile::nata2();
    moved.geometry.pitch_axis_a = -0.3;
    let (hdd, add) = (0.7, -3.0);
    let (h, hd, alpha, ad) = (0.004, 0.05, 0.02, -0.4);
    for p in [&nata, &moved] {
        for kind in AeroKind::ALL {
            if kind == AeroKind::Section62 && p.geometry.pitch_axis_a != -0.5 {
                continue;
            }
            let sys = System::new(p, ModelConfig::linear(AeroModel::new(kind)));
            let u = 11.0;
            let mut x = vec![0.0; sys.dim()];
            x[..4].copy_from_slice(&[h, hd, alpha, ad]);
            let inp = Inputs {
                speed: u,
                ..Inputs::default()
            };
            let got = sys.loads(&x, &inp, hdd, add);
            let (lc, mc) = hand_load_coefficients(p, kind, u);
            let v = [hdd, add, hd, ad, h, alpha];
            let dot = |c: &[f64; 6]| c.iter().zip(&v).map(|(c, v)| c * v).sum::<f64>();
            let what = format!("{kind} a = {}", p.geometry.pitch_axis_a);
            assert!(rel(got.lift, dot(&lc)) < 1e-12, "{what}: L {}", got.lift);
            assert!(
                (got.moment - dot(&mc)).abs() < 1e-12 * (1.0 + dot(&mc).abs()),
                "{what}: M {} vs {}",
                got.moment,
                dot(&mc)
            );
            // A gust angle adds to the angle of attack (not to the pitch of the wing).
            let gust = 0.015;
            let with_gust = sys.loads(
                &x,
                &Inputs {
                    gust_rad: gust,
                    ..inp
                },
                hdd,
                add,
            );
            let mut x2 = x.clone();
            x2[2] += gust;
            let pitched = sys.loads(&x2, &inp, hdd, add);
            assert!(rel(with_gust.lift, pitched.lift) < 1e-12, "{what}");
            assert!((with_gust.moment - pitched.moment).abs() < 1e-12, "{what}");
            assert!(
                rel(with_gust.lift, got.lift) > 1e-3,
                "{what}: the gust changes the lift"
            );
        }
    }
    // Wind off there are no aerodynamic loads at all.
    let sys = System::new(
        &nata,
        ModelConfig::linear(AeroModel::new(AeroKind::Unsteady)),
    );
    let off = sys.loads(&[h, hd, alpha, ad], &Inputs::default(), hdd, add);
    assert_eq!((off.lift, off.moment), (0.0, 0.0));
}

#[test]
fn hodges_quasi_static_at_u_1_9_does_not_hang() {
    // nalgebra's Schur iteration never returns on this matrix; ours converges and shows the
    // coalesced, unstable pair (U = 1.9 is above U_F = 1.843).
    let sys = System::new(
        &Profile::hodges(),
        ModelConfig::linear(AeroModel::new(AeroKind::QuasiStatic)),
    );
    let e = eigen::eigenvalues(&sys.state_matrix(1.9)).unwrap();
    assert_eq!(e.len(), 4);
    let unstable = e.iter().filter(|z| z.re > 1e-6).count();
    assert_eq!(unstable, 2, "{e:?}");
    let tr: f64 = e.iter().map(|z| z.re).sum();
    assert!(tr.abs() < 1e-12, "undamped: trace zero, got {tr}");
}

#[test]
fn undamped_model_is_neutral_below_flutter() {
    let a = analyze(
        &Profile::hodges(),
        AeroModel::new(AeroKind::QuasiStatic),
        &hodges_range(),
    )
    .unwrap();
    let uf = a.flutter.unwrap().flutter_speed;
    let t = &a.table;
    for i in 0..t.speeds.len() {
        for m in 0..t.n_modes {
            let z = t.eigenvalue(i, m);
            if t.speeds[i] < uf - 1e-3 {
                assert!(z.re.abs() < 1e-9 * z.norm(), "U {}: {z}", t.speeds[i]);
            }
        }
    }
    // The two structural modes; above U = 2.83 (past divergence) a conjugate pair that went
    // through the real axis comes back as an oscillation too.
    assert_eq!(t.modes[..2], [0, 1]);
    assert!(t.eigenvalue(0, 0).im < t.eigenvalue(0, 1).im);
}

#[test]
fn tracker_keeps_modes_through_a_frequency_crossing() {
    // Two branches whose frequencies cross at U = 1 with different dampings: a per-speed sort
    // by frequency would swap them; tracking must not.
    let mut tr = ModeTracker::new(4);
    let mut out = [Complex::new(0.0, 0.0); 4];
    for k in 0..=40 {
        let u = 0.05 * k as f64;
        let a = Complex::new(-0.1, 1.0 + 0.5 * u);
        let b = Complex::new(-0.3, 2.0 - 0.5 * u);
        // Handed over sorted by frequency, as a solver might.
        let mut e = [a, b, a.conj(), b.conj()];
        e.sort_by(|x, y| y.im.total_cmp(&x.im));
        tr.push(u, &e, &mut out);
        let first_is_a = (out[0] - a).norm() < 1e-12 || (out[1] - a).norm() < 1e-12;
        assert!(first_is_a);
        if k == 0 {
            // Numbered at the first speed: lower frequency first.
            assert_eq!((out[0], out[1]), (a, b));
        } else {
            assert_eq!((out[0], out[1]), (a, b), "U = {u}: {out:?}");
        }
        assert_eq!((out[2], out[3]), (a.conj(), b.conj()));
    }
}

#[test]
fn a_reference_longer_than_the_tracker_holds_is_cut() {
    // More oscillatory reference eigenvalues than the largest system has (MAX_DIM): the first
    // MAX_DIM are kept (sorted), the rest left out, never an index out of bounds.
    use flutterlab::model::structure::MAX_DIM;
    let reference: Vec<Complex<f64>> = (0..MAX_DIM + 3)
        .map(|k| Complex::new(-0.1, 1.0 + k as f64))
        .collect();
    let mut tr = ModeTracker::new(2).with_reference(&reference);
    let mut out = [Complex::new(0.0, 0.0); 2];
    let e = [Complex::new(-0.1, 2.05), Complex::new(-0.1, 0.95)];
    tr.push(0.0, &e, &mut out);
    assert_eq!(tr.matched(), 2);
    assert_eq!(out, [e[1], e[0]]);
}

#[test]
fn tracker_extrapolates_through_a_crossing_of_equal_damping() {
    // Equal dampings and coarse steps (0.4 m/s), the crossing halfway between two speeds (the
    // branches 0.2 apart either side): only the linear extrapolation from the last two speeds
    // tells them apart (the last value alone, or a slope less than half the right one, swaps
    // them).
    let mut tr = ModeTracker::new(4);
    let mut out = [Complex::new(0.0, 0.0); 4];
    for k in 0..=6 {
        let u = 0.4 * k as f64;
        let a = Complex::new(-0.2, 1.0 + 0.5 * u);
        let b = Complex::new(-0.2, 2.0 - 0.5 * u);
        let mut e = [a, b, a.conj(), b.conj()];
        e.sort_by(|x, y| y.im.total_cmp(&x.im));
        tr.push(u, &e, &mut out);
        assert_eq!((out[0], out[1]), (a, b), "U = {u}: {out:?}");
    }
}

#[test]
fn peters_modes_stay_continuous_through_crossings() {
    // On NATA II with Peters N = 6 the inflow pair's frequency grows in proportion to U and
    // crosses both structural frequencies (near 0.35 and 0.47 m/s); the tracked modes keep
    // their identity: the inflow mode stays proportional to U, the structural ones stay near
    // their wind-off values.
    let a = analyze(
        &Profile::nata2(),
        AeroModel::new(AeroKind::Peters),
        &SpeedRange::new(0.1, 1.0, 0.05).unwrap(),
    )
    .unwrap();
    let t = &a.table;
    // Numbered structural first (plunge-like 2.5 Hz, pitch-like 3.3 Hz), then the inflow pair.
    assert_eq!(t.structural, 2);
    assert_eq!(t.modes, [0, 1, 2]);
    let (u0, l0) = (t.speeds[0], t.eigenvalue(0, 2));
    let s0 = t.eigenvalue(0, 0);
    let s1 = t.eigenvalue(0, 1);
    assert!(s0.im < s1.im && l0.im < s0.im);
    let mut crossed = false;
    for i in 0..t.speeds.len() {
        let inflow = t.eigenvalue(i, 2);
        let scaled = l0 * (t.speeds[i] / u0);
        let near = |z: Complex<f64>, w: Complex<f64>, tol: f64| (z - w).norm() < tol;
        assert!(
            near(inflow, scaled, 0.01 * scaled.norm()),
            "inflow mode at {i}"
        );
        assert!(
            near(t.eigenvalue(i, 0), s0, 0.1),
            "structural mode 0 at {i}"
        );
        assert!(
            near(t.eigenvalue(i, 1), s1, 0.1),
            "structural mode 1 at {i}"
        );
        crossed |= inflow.im > s1.im;
    }
    assert!(crossed, "the inflow frequency passes both structural ones");
    // Over the whole range, no tracked eigenvalue jumps more than its neighbours' spacing.
    let full = analyze(
        &Profile::nata2(),
        AeroModel::new(AeroKind::Peters),
        &nata_range(),
    )
    .unwrap();
    let t = &full.table;
    for i in 2..t.speeds.len() {
        for m in 0..t.n_modes {
            let pred = t.eigenvalue(i - 1, m) * 2.0 - t.eigenvalue(i - 2, m);
            let err = (t.eigenvalue(i, m) - pred).norm();
            let scale = t.eigenvalue(i, m).norm().max(1.0);
            assert!(
                err < 0.05 * scale,
                "mode {m} at U {}: jump {err}",
                t.speeds[i]
            );
        }
    }
}

#[test]
fn divergence_is_reported_separately() {
    // Hodges quasi-steady: no flutter but static divergence where the aerodynamic pitch
    // stiffness cancels k_a: U_D^2 = k_a / (CLa*rho*b^2*s*(1/2 + a)) = 8 (nondimensional).
    let a = analyze(
        &Profile::hodges(),
        AeroModel::new(AeroKind::QuasiSteady),
        &hodges_range(),
    )
    .unwrap();
    assert!(a.flutter.is_none());
    let d = a.divergence.expect("divergence");
    assert!(rel(d.divergence_speed, 8f64.sqrt()) < 1e-6, "{d:?}");
}

#[test]
fn range_starting_above_flutter_is_flagged() {
    let p = Profile::nata2();
    let a = analyze(
        &p,
        AeroModel::new(AeroKind::Peters),
        &SpeedRange::new(15.0, 20.0, 0.5).unwrap(),
    )
    .unwrap();
    assert!(a.flutter.is_none() && a.unstable_at_start);
    let b = analyze(&p, AeroModel::new(AeroKind::Peters), &nata_range()).unwrap();
    assert!(!b.unstable_at_start);
    let bad = SpeedRange {
        from: 1.0,
        to: 2.0,
        step: 0.0,
    };
    let e = analyze(&p, AeroModel::new(AeroKind::Peters), &bad).unwrap_err();
    assert!(e.to_string().contains("STEP must be positive"), "{e}");
}

#[test]
fn bad_lag_states_are_rejected() {
    let mut m = AeroModel::new(AeroKind::Peters);
    m.lag_states = 0;
    let e = PMethod::new(&Profile::nata2(), m).unwrap_err();
    assert!(e.to_string().contains("N = 0"), "{e}");
}

#[test]
fn model_names_labels_and_the_console_switch_order() {
    // The console's `m` key steps through the five models in this order and wraps.
    let order = [
        AeroKind::QuasiStatic,
        AeroKind::QuasiSteady,
        AeroKind::Unsteady,
        AeroKind::Peters,
        AeroKind::Section62,
    ];
    assert_eq!(AeroKind::ALL, order);
    for (i, k) in order.iter().enumerate() {
        assert_eq!(k.next(), order[(i + 1) % order.len()], "after {k}");
        assert_eq!(format!("{k}"), k.name());
    }
    // Labels: the inflow states for Peters only, the moment form when it is not geometric.
    let mut peters = AeroModel::new(AeroKind::Peters);
    assert_eq!(peters.label(), "peters N=6");
    peters.lag_states = 4;
    peters.moment = flutterlab::model::MomentForm::CmAlpha;
    assert_eq!(peters.label(), "peters N=4 (CM_alpha)");
    assert_eq!(AeroModel::new(AeroKind::Unsteady).label(), "unsteady");
    assert_eq!(AeroModel::new(AeroKind::Section62).label(), "section-6.2");
    assert_eq!(AeroModel::new(AeroKind::Section62).states(), 0);
    assert_eq!(AeroModel::new(AeroKind::Peters).states(), 6);
}

// ---- command line ----

fn flutterlab(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("runs")
}

#[test]
fn cli_json_lists_every_model() {
    let out = flutterlab(&["flutter", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let list = v.as_array().unwrap();
    let names: Vec<&str> = list.iter().map(|o| o["model"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "quasi-static",
            "quasi-steady",
            "unsteady",
            "peters",
            "section-6.2"
        ]
    );
    for o in list {
        for key in [
            "flutter_speed",
            "reduced_speed",
            "frequency_hz",
            "frequency_ratio",
        ] {
            assert!(o[key].is_f64(), "{key} in {o}");
        }
        assert!(o.get("table").is_none());
        if o["model"] == "peters" {
            assert_eq!(o["lag_states"], 6);
            // PHYSICS.md, independent implementation: Peters N = 6 at 12.534 m/s (0.1 %).
            let u = o["flutter_speed"].as_f64().unwrap();
            assert!(rel(u, 12.534) < 0.001, "peters: {u} m/s");
        } else {
            assert!(o["lag_states"].is_null());
        }
    }
}

#[test]
fn cli_json_table_and_null_without_flutter() {
    let out = flutterlab(&[
        "flutter",
        "--profile",
        "profiles/hodges.toml",
        "--model",
        "quasi-steady",
        "--speeds",
        "0.1:2:0.1",
        "--table",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let o = &v[0];
    assert!(o["flutter_speed"].is_null() && o["frequency_ratio"].is_null());
    let rows = o["table"].as_array().unwrap();
    assert_eq!(rows.len(), 20);
    assert!((rows[0]["speed"].as_f64().unwrap() - 0.1).abs() < 1e-12);
    let m = &rows[0]["modes"][0];
    for key in [
        "mode",
        "frequency_hz",
        "real_part",
        "real_over_omega_alpha",
        "damping_ratio",
    ] {
        assert!(m.get(key).is_some(), "{key} in {m}");
    }
}

#[test]
fn cli_human_output_is_a_table() {
    let out = flutterlab(&[
        "flutter",
        "--model",
        "peters",
        "--lag-states",
        "4",
        "--table",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("peters N=4"), "{text}");
    assert!(text.contains("V-g / V-f table"), "{text}");
    assert!(text.contains("U_F/(b w_a)"));
}

#[test]
fn cli_bad_arguments_exit_2_naming_the_argument() {
    for (args, needle) in [
        (vec!["--speeds", "a:b:c"], "--speeds"),
        (vec!["--speeds", "1:2"], "FROM:TO:STEP"),
        (
            vec!["--speeds", "5:3:0.1"],
            "FROM (5) must be less than TO (3)",
        ),
        (vec!["--speeds", "1:3:0"], "STEP must be positive"),
        (vec!["--lag-states", "0"], "--lag-states"),
        (vec!["--lag-states", "13"], "--lag-states"),
        (vec!["--model", "vortex"], "--model"),
        (vec!["--moment", "x"], "--moment"),
        (vec!["--profile", "no/such.toml"], "no/such.toml"),
        (vec!["--lag-states", "many"], "--lag-states"),
        (
            vec!["--model", "unsteady", "--lag-states", "6"],
            "--lag-states sets the peters model's inflow states; --model unsteady has none",
        ),
    ] {
        let mut full = vec!["flutter"];
        full.extend(&args);
        let out = flutterlab(&full);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
    }
}

#[test]
fn a_table_point_reads_its_eigenvalue() {
    // Each V-g point is its eigenvalue read out: f = Im / 2 pi, g = -Re / |lambda|, the real
    // part over omega_alpha (the NATA II modes ring at 15-25 rad/s, well past 2 pi).
    let p = Profile::nata2();
    let a = analyze(&p, AeroModel::new(AeroKind::QuasiSteady), &nata_range()).unwrap();
    let t = &a.table;
    let mut seen = 0;
    for i in 0..t.speeds.len() {
        for m in 0..t.n_modes {
            let (z, pt) = (t.eigenvalue(i, m), t.point(i, m));
            assert_eq!(pt.speed, t.speeds[i]);
            assert_eq!((pt.real_part, pt.imag_part), (z.re, z.im));
            if z.im > std::f64::consts::TAU {
                seen += 1;
                assert!(
                    rel(pt.frequency_hz * std::f64::consts::TAU, z.im) < 1e-12,
                    "{pt:?}"
                );
                assert!(rel(pt.damping_ratio, -z.re / z.norm()) < 1e-12, "{pt:?}");
            }
        }
    }
    assert!(seen > 0);
}

#[test]
fn eigenvalues_of_a_badly_scaled_matrix_are_those_of_the_matrix_balanced() {
    // D A D^-1 has the eigenvalues of A; with D = diag(1e-4, 1, 1e4) its entries span 16
    // orders of magnitude, which the balancing (powers of the radix) takes out first.
    let a =
        nalgebra::DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.5, -3.0, 0.5, 1.0, 0.25, -1.0, 2.0]);
    let d = [1e-4, 1.0, 1e4];
    let scaled = nalgebra::DMatrix::from_fn(3, 3, |i, j| d[i] * a[(i, j)] / d[j]);
    let sort = |mut v: Vec<Complex<f64>>| {
        v.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
        v
    };
    let want = sort(eigen::eigenvalues(&a).unwrap());
    let got = sort(eigen::eigenvalues(&scaled).unwrap());
    for (g, w) in got.iter().zip(&want) {
        assert!(
            (g - w).norm() < 1e-9 * w.norm().max(1.0),
            "{got:?} vs {want:?}"
        );
    }
}

#[test]
fn the_qr_iteration_gets_past_a_matrix_that_stalls_it() {
    // A cyclic permutation is the classic matrix on which the Francis shifts stall (the
    // trailing block's eigenvalues are 0): only the exceptional shifts after 10 and 20
    // iterations get it going. Its eigenvalues are the n-th roots of unity.
    for n in [3usize, 4, 5] {
        let p = nalgebra::DMatrix::from_fn(n, n, |i, j| if i == (j + 1) % n { 1.0 } else { 0.0 });
        let got = eigen::eigenvalues(&p).unwrap();
        assert_eq!(got.len(), n);
        for k in 0..n {
            let want = Complex::from_polar(1.0, std::f64::consts::TAU * k as f64 / n as f64);
            assert!(
                got.iter().any(|z| (z - want).norm() < 1e-9),
                "n {n}: {want} not among {got:?}"
            );
        }
    }
}
