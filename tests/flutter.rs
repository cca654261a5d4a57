//! p-method flutter analysis against the reference results of PHYSICS.md ("Flutter by the
//! p-method"), mode tracking, and the `flutterlab flutter` command line.

use flutterlab::model::eigen;
use flutterlab::model::flutter::{ModeTracker, PMethod, SpeedRange, analyze};
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile, System};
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
fn hodges_quasi_static_flutter() {
    // PHYSICS.md: "Hodges typical section ..., quasi-static | U_F/(b w_a) = 1.843,
    // W_F/w_a = 0.5565".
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
fn nata_flutter_speeds_of_fig_36() {
    // PHYSICS.md: "NATA II wing, Table 3, zeta_h 0.0416, zeta_a 0.0322 (Fig 36) | quasi-static
    // 9.73 m/s; unsteady 10.57 m/s; Peters N=6 12.57 m/s".
    let p = Profile::nata2();
    assert_eq!((p.damping.zeta_h, p.damping.zeta_a), (0.0416, 0.0322));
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
fn eigenvalues_match_the_state_matrix_of_the_model() {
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
            assert!(rel(o["flutter_speed"].as_f64().unwrap(), 12.57) < 0.04);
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
