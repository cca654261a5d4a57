//! `flutterlab predict` and `analysis::predict`: the model's bifurcation diagram against the
//! dissertation's qualitative results (PHYSICS.md, "Time-domain behaviour": section-6.2, cam
//! stiffness, Coulomb F_d = 2 N, profiles/nata2.toml), agreement with `flutterlab simulate`,
//! determinism, the JSON shape and the argument errors.

use flutterlab::analysis::Outcome;
use flutterlab::analysis::predict::{
    BandEnd, PredictError, PredictPlan, Prediction, envelope, predict, predict_bands, run_one,
};
use flutterlab::cli::predict::parse_grid;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Param, Params, Profile};
use flutterlab::sim::{RigSim, StepsEnd};
use serde_json::Value;
use std::ops::ControlFlow;
use std::process::{Command, Output};

fn chapter8() -> ModelConfig {
    ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62))
}

fn plan(speeds: &[f64], starts: &[f64], duration_s: f64) -> PredictPlan {
    PredictPlan {
        duration_s,
        ..PredictPlan::new(chapter8(), speeds.to_vec(), starts.to_vec())
    }
}

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs the binary")
}

fn json(args: &[&str]) -> Value {
    let out = flutterlab(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON document")
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

/// Fig 39 at 13 m/s, Fig 53 at 11 m/s: the starts up to the unstable boundary decay, every
/// start above it reaches the same LCO (amplitude within 1 %).
#[test]
fn starts_below_the_unstable_boundary_decay_and_above_it_reach_the_same_lco() {
    let p = Profile::nata2();
    let starts: Vec<f64> = (2..=14).map(|i| i as f64 * 1e-3).collect();
    let pr = predict(&p, &plan(&[11.0, 13.0], &starts, 30.0)).unwrap();
    for (u, below, above) in [(11.0, 0.005, 0.010), (13.0, 0.004, 0.005)] {
        let s = pr.at_speed(u).unwrap();
        let boundary = s.unstable_boundary_m.expect("a boundary");
        let (lo, hi) = s.unstable_bracket_m.unwrap();
        assert_eq!(lo, boundary);
        assert!(
            hi - lo <= 20e-6,
            "U {u}: bracket {lo}..{hi} wider than 20 um"
        );
        assert!(
            below <= boundary && boundary < above,
            "U {u}: boundary {boundary} m; PHYSICS.md: {below} m decays, {above} m reaches an LCO"
        );
        let stable = s.stable_amplitude_m.unwrap();
        let pitch = s.stable_pitch_amplitude_rad.unwrap();
        for r in pr.runs.iter().filter(|r| r.speed_m_s == u) {
            if r.h0_m <= boundary {
                assert_eq!(r.outcome, Outcome::Decayed, "{r:?}");
            } else if r.h0_m >= hi {
                assert_eq!(r.outcome, Outcome::Lco, "{r:?}");
                assert!(rel(r.plunge_amplitude_m, stable) < 0.01, "{r:?}: {stable}");
                assert!(rel(r.pitch_amplitude_rad, pitch) < 0.01, "{r:?}: {pitch}");
            }
        }
        // Just either side of the bracket, off the grid.
        let one = plan(&[u], &[0.01], 30.0);
        assert_eq!(
            run_one(&p, &one, u, lo - 1e-4).unwrap().outcome,
            Outcome::Decayed
        );
        let r = run_one(&p, &one, u, hi + 1e-4).unwrap();
        assert_eq!(r.outcome, Outcome::Lco);
        assert!(rel(r.plunge_amplitude_m, stable) < 0.01, "{r:?}: {stable}");
    }
    // Fig 53: the LCO at 11 m/s is near 10 mm (the independent integrator: 8.544 mm).
    let a11 = pr.at_speed(11.0).unwrap().stable_amplitude_m.unwrap();
    assert!((0.008..0.011).contains(&a11), "{a11}");
}

/// Figs 51 and 53: the LCO amplitude grows about linearly with U over the LCO range; and the
/// amplitudes are the independent integrator's (PHYSICS.md, within 0.5 %).
#[test]
fn lco_amplitude_grows_about_linearly_with_speed() {
    let p = Profile::nata2();
    let speeds: Vec<f64> = (11..=20).map(f64::from).collect();
    let mut pl = plan(&speeds, &[0.03], 60.0);
    pl.bisect_tol_m = None;
    let pr = predict(&p, &pl).unwrap();
    let amps: Vec<f64> = pr
        .speeds
        .iter()
        .map(|s| {
            s.stable_amplitude_m
                .expect("an LCO at every speed from 11 m/s")
        })
        .collect();
    let n = speeds.len() as f64;
    let (mu, ma) = (speeds.iter().sum::<f64>() / n, amps.iter().sum::<f64>() / n);
    let sxy: f64 = speeds
        .iter()
        .zip(&amps)
        .map(|(u, a)| (u - mu) * (a - ma))
        .sum();
    let sxx: f64 = speeds.iter().map(|u| (u - mu).powi(2)).sum();
    let slope = sxy / sxx;
    let worst = speeds
        .iter()
        .zip(&amps)
        .map(|(u, a)| (a - (ma + slope * (u - mu))).abs())
        .fold(0.0, f64::max);
    let range = amps[amps.len() - 1] - amps[0];
    assert!(slope > 0.0, "the amplitude grows with U: {amps:?}");
    assert!(
        worst < 0.03 * range,
        "largest residual of the line fit {worst} m, 3 % of the range {range} m: {amps:?}"
    );
    for (u, want_mm) in [
        (11.0, 8.544),
        (13.0, 16.130),
        (16.0, 27.974),
        (20.0, 45.674),
    ] {
        let got = pr.at_speed(u).unwrap().stable_amplitude_m.unwrap() * 1e3;
        assert!(
            rel(got, want_mm) < 0.005,
            "U {u}: {got} mm, reference {want_mm} mm"
        );
    }
    // 45.7 mm at 20 m/s is beyond the 40 mm alarm limit: an LCO over the limit, not divergence.
    let r20 = pr.runs.iter().find(|r| r.speed_m_s == 20.0).unwrap();
    assert_eq!(r20.outcome, Outcome::Lco);
    assert!(r20.over_limit && r20.trip_at_s.is_none(), "{r20:?}");
    assert!(
        !pr.runs
            .iter()
            .find(|r| r.speed_m_s == 13.0)
            .unwrap()
            .over_limit
    );
}

fn onset(p: &Profile) -> f64 {
    let speeds: Vec<f64> = (0..=25).map(|i| 9.5 + 0.1 * i as f64).collect();
    let mut pl = plan(&speeds, &[0.03], 30.0);
    pl.bisect_tol_m = None;
    predict(p, &pl).unwrap().onset_speed_m_s.expect("an onset")
}

fn with(p: &Profile, param: Param, value: f64) -> Profile {
    let mut q = p.clone();
    Params::from_profile(p).with(param, value).write_to(&mut q);
    q
}

/// Fig 55: the onset rises with F_d and falls with I_a, within 9.5-11 m/s over F_d 1.5-2.5 N
/// and I_a 0.0587 +- 0.002; the bands (the profile's `[uncertainty]`) say the same.
#[test]
fn onset_moves_up_with_friction_and_down_with_pitch_inertia() {
    let p = Profile::nata2();
    let nominal = onset(&p);
    let fd_lo = onset(&with(&p, Param::CoulombFdN, 1.5));
    let fd_hi = onset(&with(&p, Param::CoulombFdN, 2.5));
    let ia_lo = onset(&with(&p, Param::IaKgM2, 0.0567));
    let ia_hi = onset(&with(&p, Param::IaKgM2, 0.0607));
    assert!(
        fd_lo < nominal && nominal < fd_hi,
        "F_d 1.5 / 2 / 2.5 N: onset {fd_lo} / {nominal} / {fd_hi} m/s"
    );
    assert!(
        ia_hi < nominal && nominal < ia_lo,
        "I_a 0.0567 / 0.0587 / 0.0607: onset {ia_lo} / {nominal} / {ia_hi} m/s"
    );
    for u in [nominal, fd_lo, fd_hi, ia_lo, ia_hi] {
        assert!(
            (9.5..=11.05).contains(&u),
            "onset {u} m/s outside Fig 55's 9.5-11"
        );
    }
    let speeds: Vec<f64> = (0..=25).map(|i| 9.5 + 0.1 * i as f64).collect();
    let mut pl = plan(&speeds, &[0.03], 30.0);
    pl.bisect_tol_m = None;
    let bands = predict_bands(&p, &pl).unwrap();
    let keys: Vec<(&str, BandEnd)> = bands.iter().map(|b| (b.key.as_str(), b.end)).collect();
    assert_eq!(
        keys,
        [
            ("damping.coulomb_f_d_n", BandEnd::Low),
            ("damping.coulomb_f_d_n", BandEnd::High),
            ("inertia.i_a_kg_m2", BandEnd::Low),
            ("inertia.i_a_kg_m2", BandEnd::High),
        ]
    );
    let o: Vec<f64> = bands
        .iter()
        .map(|b| b.prediction.onset_speed_m_s.unwrap())
        .collect();
    assert!(o[0] < nominal && nominal < o[1], "F_d band onsets {o:?}");
    assert!(o[3] < nominal && nominal < o[2], "I_a band onsets {o:?}");
    assert_eq!(bands[0].value, 1.5);
    assert_eq!(bands[0].param, Param::CoulombFdN);
    // The envelope spans the nominal prediction and the bands.
    let pn = predict(&p, &pl).unwrap();
    let env = envelope(&pn, &bands);
    let lo = o.iter().copied().fold(nominal, f64::min);
    let hi = o.iter().copied().fold(nominal, f64::max);
    assert_eq!(env.onset_speed_m_s, Some((lo, hi)));
    assert!(env.onset_in_all);
    assert_eq!(env.speeds.len(), pn.speeds.len());
    for (e, s) in env.speeds.iter().zip(&pn.speeds) {
        assert_eq!(e.speed_m_s, s.speed_m_s);
        if let Some(a) = s.stable_amplitude_m {
            let (lo, hi) = e.stable_amplitude_m.unwrap();
            assert!(lo <= a && a <= hi);
        }
        // Below the lowest onset no prediction has an LCO; above the highest, all have.
        if e.speed_m_s < lo {
            assert!(e.stable_amplitude_m.is_none());
        }
        if e.speed_m_s >= hi {
            assert!(e.stable_in_all, "{e:?}");
        }
    }
}

fn small() -> PredictPlan {
    plan(&[10.0, 11.0, 13.0], &[0.003, 0.006, 0.012], 20.0)
}

#[test]
fn the_prediction_is_the_same_whatever_the_thread_count() {
    let p = Profile::nata2();
    let in_pool = |threads: usize| -> Prediction {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| predict(&p, &small()).unwrap())
    };
    let one = in_pool(1);
    assert_eq!(one, in_pool(2));
    assert_eq!(one, in_pool(3));
    // Grid runs first, in plan order, then the bisection runs.
    let grid: Vec<(f64, f64)> = one
        .runs
        .iter()
        .take(9)
        .map(|r| (r.speed_m_s, r.h0_m))
        .collect();
    assert_eq!(
        grid[..4],
        [(10.0, 0.003), (10.0, 0.006), (10.0, 0.012), (11.0, 0.003)]
    );
    assert!(one.runs[..9].iter().all(|r| !r.bisection));
    assert!(one.runs.len() > 9 && one.runs[9..].iter().all(|r| r.bisection));
}

/// A run that stops once its motion repeats reports what the whole run's tail shows.
#[test]
fn stopping_once_the_motion_repeats_changes_only_the_time_simulated() {
    let p = Profile::nata2();
    let mut a = plan(&[11.0, 13.0, 16.0, 20.0], &[0.003, 0.01, 0.03], 60.0);
    a.bisect_tol_m = None;
    let b = PredictPlan {
        stop_on_repeat: false,
        ..a.clone()
    };
    let (x, y) = (predict(&p, &a).unwrap(), predict(&p, &b).unwrap());
    let mut stopped = 0;
    for (r, s) in x.runs.iter().zip(&y.runs) {
        assert_eq!(
            (r.speed_m_s, r.h0_m, r.outcome),
            (s.speed_m_s, s.h0_m, s.outcome)
        );
        assert_eq!(s.simulated_s, 60.0);
        if s.outcome == Outcome::Lco {
            assert!(
                rel(r.plunge_amplitude_m, s.plunge_amplitude_m) < 1e-6,
                "{r:?} {s:?}"
            );
            assert!(
                rel(r.pitch_amplitude_rad, s.pitch_amplitude_rad) < 1e-6,
                "{r:?} {s:?}"
            );
            let (f, g) = (r.frequency_hz.unwrap(), s.frequency_hz.unwrap());
            assert!(rel(f, g) < 1e-5, "{r:?} {s:?}");
            assert_eq!(r.over_limit, s.over_limit);
            stopped += usize::from(r.simulated_s < 60.0);
        }
    }
    assert!(stopped >= 6, "most LCO runs stop early ({stopped})");
    assert_eq!(x.onset_speed_m_s, y.onset_speed_m_s);
}

/// `flutterlab simulate` (noise-free tail figures of the exact motion) and `predict` agree
/// for the same speed and start within 1 %.
#[test]
fn predict_agrees_with_simulate() {
    for (u, h0) in ["13", "16", "11"].iter().zip(["0.01", "0.03", "0.003"]) {
        let sim = json(&[
            "simulate",
            "--speed",
            u,
            "--h0",
            h0,
            "--duration",
            "30",
            "--json",
        ]);
        let starts = format!("{h0}:{h0}:1");
        let pred = json(&[
            "predict",
            "--speeds",
            &format!("{u}:{u}:1"),
            "--starts",
            &starts,
            "--duration",
            "30",
            "--no-bisect",
            "--json",
        ]);
        let run = &pred["runs"][0];
        assert_eq!(run["outcome"], sim["outcome"], "U {u}, h0 {h0}");
        assert_eq!(run["speed_m_s"].as_f64(), sim["speed_m_s"].as_f64());
        assert_eq!(run["h0_m"].as_f64(), sim["h0_m"].as_f64());
        if sim["outcome"] == "lco" {
            for key in ["plunge_amplitude_m", "pitch_amplitude_rad", "frequency_hz"] {
                let (a, b) = (run[key].as_f64().unwrap(), sim[key].as_f64().unwrap());
                assert!(
                    rel(a, b) < 0.01,
                    "U {u}, h0 {h0}: {key} predict {a}, simulate {b}"
                );
            }
        } else {
            assert_eq!(run["outcome"], "decayed");
            assert!(run["plunge_amplitude_m"].as_f64().unwrap() < 1e-5);
        }
    }
}

#[test]
fn json_has_runs_speeds_onset_and_bands() {
    let v = json(&[
        "predict",
        "--speeds",
        "10:13:1.5",
        "--starts",
        "0.004:0.012:0.004",
        "--duration",
        "20",
        "--bisect-tol",
        "0.0002",
        "--bands",
        "--json",
    ]);
    let runs = v["runs"].as_array().unwrap();
    assert!(runs.len() >= 9);
    for r in runs {
        for key in [
            "speed_m_s",
            "h0_m",
            "plunge_amplitude_m",
            "pitch_amplitude_rad",
            "simulated_s",
        ] {
            assert!(r[key].is_f64(), "{key}: {r}");
        }
        assert!(
            ["decayed", "lco", "diverged", "undecided"].contains(&r["outcome"].as_str().unwrap())
        );
        assert!(r["frequency_hz"].is_f64() || r["frequency_hz"].is_null());
        assert!(r["over_limit"].is_boolean() && r["bisection"].is_boolean());
    }
    let speeds = v["speeds"].as_array().unwrap();
    assert_eq!(
        speeds
            .iter()
            .map(|s| s["speed_m_s"].as_f64().unwrap())
            .collect::<Vec<_>>(),
        [10.0, 11.5, 13.0]
    );
    // 10 m/s: every start decays, so there is neither a stable amplitude nor a boundary.
    assert!(speeds[0]["stable_amplitude_m"].is_null());
    assert!(speeds[0]["unstable_boundary_m"].is_null());
    assert!(speeds[0]["unstable_bracket_m"].is_null());
    for s in &speeds[1..] {
        assert!(s["stable_amplitude_m"].is_f64(), "{s}");
        assert!(s["stable_pitch_amplitude_rad"].is_f64(), "{s}");
        assert!(s["unstable_boundary_m"].is_f64(), "{s}");
        let b = s["unstable_bracket_m"].as_array().unwrap();
        let (lo, hi) = (b[0].as_f64().unwrap(), b[1].as_f64().unwrap());
        assert!(hi - lo <= 0.0002 + 1e-12 && lo == s["unstable_boundary_m"].as_f64().unwrap());
    }
    assert_eq!(v["onset_speed_m_s"].as_f64(), Some(11.5));
    assert!(runs.iter().any(|r| r["bisection"] == true));
    let bands = v["bands"].as_array().unwrap();
    assert_eq!(bands.len(), 4);
    for b in bands {
        assert!(b["parameter"].is_string() && b["value"].is_f64());
        assert!(b["end"] == "low" || b["end"] == "high");
        assert_eq!(b["speeds"].as_array().unwrap().len(), 3);
        assert!(b["onset_speed_m_s"].is_f64() || b["onset_speed_m_s"].is_null());
    }
    assert_eq!(v["bisect_tol_m"].as_f64(), Some(0.0002));
    assert_eq!(v["model"], "section-6.2");

    let v = json(&[
        "predict",
        "--speeds",
        "9:9:1",
        "--starts",
        "0.005:0.005:1",
        "--duration",
        "5",
        "--json",
    ]);
    assert!(v["bands"].is_null());
    assert!(v["onset_speed_m_s"].is_null());
    assert_eq!(v["tail_s"].as_f64(), Some(5.0));
}

#[test]
fn the_table_has_a_line_per_speed_and_the_onset() {
    let out = flutterlab(&[
        "predict",
        "--speeds",
        "10:12:1",
        "--starts",
        "0.004:0.012:0.004",
        "--duration",
        "20",
        "--no-bisect",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for u in ["10.00", "11.00", "12.00"] {
        assert!(
            text.lines().any(|l| l.trim_start().starts_with(u)),
            "{u}: {text}"
        );
    }
    assert!(
        text.contains("onset (the largest start, 12 mm, reaches an LCO): 11 m/s"),
        "{text}"
    );
    assert!(
        text.contains("  ..."),
        "10 m/s decays from every start: {text}"
    );
}

fn fails(args: &[&str], needle: &str) {
    let mut all = vec!["predict"];
    all.extend_from_slice(args);
    let out = flutterlab(&all);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
    assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
}

#[test]
fn bad_arguments_exit_2_naming_the_argument() {
    fails(
        &["--speeds", "40:60:5"],
        "--speeds: 55 m/s is outside the tunnel's range",
    );
    fails(
        &["--speeds", "12:10:1"],
        "--speeds: FROM (12) must not be above TO (10)",
    );
    fails(&["--speeds", "10:12"], "--speeds: expected FROM:TO:STEP");
    fails(&["--speeds", "10:x:1"], "--speeds: TO `x`");
    fails(&["--speeds", "10:12:0"], "--speeds: STEP must be positive");
    fails(
        &["--speeds", "0:1000:0.01"],
        "--speeds: 0:1000:0.01 holds about 100001 values",
    );
    fails(
        &["--starts", "0.05:0.1:0.01"],
        "--starts: plunge 0.09 m is beyond the rig's plunge stops",
    );
    fails(
        &["--starts", "0:0.01:0.005"],
        "--starts: a plunge start must be a positive displacement",
    );
    fails(&["--starts", "nan:0.01:0.005"], "--starts: FROM `nan`");
    fails(
        &["--duration", "0"],
        "--duration: the run length must be positive",
    );
    fails(
        &["--duration", "1e9"],
        "--duration: 1000000000 s is longer than the 36000 s",
    );
    fails(
        &["--duration", "inf"],
        "--duration: must be a finite number",
    );
    fails(
        &["--duration", "10", "--tail", "20"],
        "--tail: the tail must be positive and no longer than the run (10 s)",
    );
    fails(&["--tail", "-1"], "--tail: the tail must be positive");
    fails(
        &["--bisect-tol", "0"],
        "--bisect-tol: the bisection tolerance must be a positive length",
    );
    fails(&["--bisect-tol", "1e-5", "--no-bisect"], "--no-bisect");
    fails(
        &["--model", "nope"],
        "--model: unknown aerodynamic model `nope`",
    );
    fails(
        &["--profile", "no/such.toml"],
        "no/such.toml: cannot read profile",
    );
}

#[test]
fn the_grid_includes_both_ends_without_rounding_noise() {
    let v = parse_grid("--speeds", "8:20:0.2", "m/s").unwrap();
    assert_eq!(v.len(), 61);
    assert_eq!((v[1], v[3], v[60]), (8.2, 8.6, 20.0));
    let s = parse_grid("--starts", "0.0025:0.03:0.0025", "m").unwrap();
    assert_eq!(s.len(), 12);
    assert_eq!((s[2], s[11]), (0.0075, 0.03));
    assert_eq!(
        parse_grid("--speeds", "10:10.5:0.2", "m/s").unwrap(),
        [10.0, 10.2, 10.4, 10.5]
    );
    assert_eq!(parse_grid("--speeds", "13:13:1", "m/s").unwrap(), [13.0]);
}

#[test]
fn the_plan_is_checked_with_typed_errors() {
    let p = Profile::nata2();
    let e = predict(&p, &plan(&[], &[0.01], 10.0)).unwrap_err();
    assert_eq!(e, PredictError::Empty { what: "speeds" });
    let e = predict(&p, &plan(&[60.0], &[0.01], 10.0)).unwrap_err();
    assert!(
        matches!(e, PredictError::Speed { speed_m_s, .. } if speed_m_s == 60.0),
        "{e}"
    );
    let e = predict(&p, &plan(&[10.0], &[0.2], 10.0)).unwrap_err();
    assert!(
        matches!(e, PredictError::Start { h0_m, .. } if h0_m == 0.2),
        "{e}"
    );
    // One run checks its own point, not the plan it takes the duration and tail from (whose
    // speeds and starts may all be fine).
    let good = plan(&[10.0, 13.0], &[0.01], 10.0);
    let e = run_one(&p, &good, 60.0, 0.01).unwrap_err();
    assert!(
        matches!(e, PredictError::Speed { speed_m_s, .. } if speed_m_s == 60.0),
        "{e}"
    );
    let e = run_one(&p, &good, 10.0, 0.2).unwrap_err();
    assert!(
        matches!(e, PredictError::Start { h0_m, .. } if h0_m == 0.2),
        "{e}"
    );
    let mut bad = p.clone();
    bad.uncertainty.insert("inertia.i_a_kg_m2".into(), 1.0);
    let e = predict_bands(&bad, &plan(&[10.0], &[0.01], 10.0)).unwrap_err();
    assert!(
        matches!(&e, PredictError::Band { key, end: BandEnd::Low, .. } if key == "inertia.i_a_kg_m2"),
        "{e}"
    );
}

/// `RigSim::run_steps` covers the run without gaps and ends where `advance` does, bit for bit;
/// a trip ends it at the sample time `advance` trips at.
#[test]
fn run_steps_ends_where_advance_does() {
    let p = Profile::nata2();
    for (model, u, h0, trips) in [
        (chapter8(), 13.0, 0.01, false),
        (
            ModelConfig::linear(AeroModel::new(AeroKind::Section62)),
            14.0,
            0.005,
            true,
        ),
    ] {
        let mut a = RigSim::new(&p, model);
        let mut b = RigSim::new(&p, model);
        for r in [&mut a, &mut b] {
            r.set_speed(u).unwrap();
            r.kick_plunge(h0).unwrap();
            // Leave the integrator past the sample time, as a console run does.
            r.advance();
        }
        let n = 20_000;
        for _ in 0..n {
            a.advance();
            if a.trips() > 0 {
                break;
            }
        }
        let mut covered = b.time_s();
        let end = b.run_steps(n as f64 * b.sample_period_s(), |s| {
            assert_eq!(s.from_s, covered, "no gap or overlap");
            assert!(s.to_s > s.from_s);
            covered = s.to_s;
            ControlFlow::Continue(())
        });
        assert_eq!(a.time_s(), b.time_s(), "{model:?}");
        assert_eq!(a.trips(), b.trips());
        assert_eq!(
            a.trips() > 0,
            trips,
            "{model:?}: divergent flutter reaches the stops"
        );
        if trips {
            assert_eq!(end, StepsEnd::Tripped);
            assert_eq!(a.trip(), b.trip());
        } else {
            assert_eq!(end, StepsEnd::Completed);
            assert_eq!(covered, b.time_s());
            assert_eq!(a.state(), b.state());
            assert_eq!(a.stats(), b.stats());
        }
    }
    // Stopped by the caller: at the first sample time at or after that step.
    let mut r = RigSim::new(&p, chapter8());
    r.set_speed(13.0).unwrap();
    r.kick_plunge(0.01).unwrap();
    let mut at = 0.0;
    let end = r.run_steps(10.0, |s| {
        at = s.to_s;
        if s.to_s > 1.0 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    assert_eq!(end, StepsEnd::Stopped);
    assert!(
        r.time_s() >= at && r.time_s() - at < r.sample_period_s(),
        "{} {at}",
        r.time_s()
    );
    r.advance();
}
