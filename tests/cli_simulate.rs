//! `flutterlab simulate`: JSON fields, CSV time history, argument errors, and the chapter 8
//! cases of PHYSICS.md at the CLI level.

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs the binary")
}

fn json(args: &[&str]) -> Value {
    let mut all = vec!["simulate"];
    all.extend_from_slice(args);
    all.push("--json");
    let out = flutterlab(&all);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON document")
}

fn fails(args: &[&str], needle: &str) {
    let mut all = vec!["simulate"];
    all.extend_from_slice(args);
    let out = flutterlab(&all);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
    assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
}

#[test]
fn json_fields_are_present_and_typed() {
    let v = json(&["--speed", "13", "--h0", "0.005", "--duration", "12"]);
    for key in [
        "plunge_amplitude_m",
        "pitch_amplitude_rad",
        "frequency_hz",
        "settle_time_s",
        "speed_m_s",
        "h0_m",
        "alpha0_rad",
        "duration_s",
        "tail_s",
        "sample_rate_hz",
        "simulated_s",
        "wall_s",
    ] {
        assert!(v[key].is_f64(), "{key}: {}", v[key]);
    }
    assert!(v["outcome"].is_string());
    assert!(v["samples"].is_u64());
    assert!(v["stopped_early"].is_boolean());
    assert_eq!(v["model"], "section-6.2");
    assert_eq!(v["stiffness"], "cam");
    assert_eq!(v["damping"], "coulomb");
    assert_eq!(v["speed_m_s"], 13.0);
    assert_eq!(v["h0_m"], 0.005);
    assert_eq!(v["tail_s"], 5.0);
    assert_eq!(v["samples"], 12_001);
    assert!(v["analysis"]["plunge"]["amplitude"].is_f64());
    assert!(v["integrator"]["steps"].as_u64().unwrap() > 0);
}

#[test]
fn thirteen_metres_per_second_from_five_millimetres_is_an_lco() {
    // PHYSICS.md (Fig 38/39): model 5, cam, Coulomb F_d = 2 N; 13 m/s from h0 = 5 mm grows
    // into an LCO, from 4 mm it decays; 10 m/s from 5 mm decays.
    let v = json(&["--speed", "13", "--h0", "0.005"]);
    assert_eq!(v["outcome"], "lco", "{v:#}");
    // PHYSICS.md, independent integrator: "LCO plunge amplitude ... 16.130 mm at 13 [m/s];
    // pitch 0.1128 rad at 13 m/s" (from 30 mm; "LCO amplitude is independent of the start",
    // and by 30 s the run from 5 mm has settled on it). Within 0.5 %.
    let a = v["plunge_amplitude_m"].as_f64().unwrap();
    assert!(
        (a - 0.016130).abs() < 0.005 * 0.016130,
        "LCO plunge amplitude {a} m, independent integrator 0.016130 m"
    );
    let pa = v["pitch_amplitude_rad"].as_f64().unwrap();
    assert!(
        (pa - 0.1128).abs() < 0.005 * 0.1128,
        "LCO pitch amplitude {pa} rad, independent integrator 0.1128 rad"
    );
    // PHYSICS.md gives no LCO frequency. Between the uncoupled 2.55 and 3.16 Hz, and pinned
    // within 1 % to 2.991 Hz, the value this simulator gave when the amplitudes above were
    // checked against the independent integrator (a regression pin, not an independent value).
    let f = v["frequency_hz"].as_f64().unwrap();
    assert!(
        f > 2.55 && f < 3.16,
        "between the uncoupled frequencies: {f}"
    );
    assert!((f - 2.991).abs() < 0.01 * 2.991, "LCO frequency {f} Hz");
    // The live analysis (on the encoders) gives the same frequency as the exact tail.
    let live_f = v["analysis"]["frequency_hz"].as_f64().unwrap();
    assert!((live_f / f - 1.0).abs() < 0.005, "{live_f} vs {f}");
    assert!(v["settle_time_s"].as_f64().unwrap() < 25.0);
    // the live analysis (on the quantised encoders) agrees with the tail of the exact motion
    let live = v["analysis"]["plunge_amplitude_m"].as_f64().unwrap();
    assert!((live / a - 1.0).abs() < 0.01, "{live} vs {a}");

    let v = json(&["--speed", "13", "--h0", "0.004"]);
    assert_eq!(v["outcome"], "decayed", "{v:#}");
    let v = json(&["--speed", "10", "--h0", "0.005"]);
    assert_eq!(v["outcome"], "decayed", "{v:#}");
    assert!(v["plunge_amplitude_m"].as_f64().unwrap() < 1e-4);
    assert!(v["settle_time_s"].as_f64().unwrap() < 10.0);
}

#[test]
fn linear_flutter_above_the_boundary_diverges_and_stops() {
    // linear stiffness, viscous damping: divergent flutter above ~10.4 m/s (Fig 49)
    let v = json(&[
        "--speed",
        "13",
        "--h0",
        "0.005",
        "--stiffness",
        "linear",
        "--damping",
        "viscous",
    ]);
    assert_eq!(v["outcome"], "diverged", "{v:#}");
    assert_eq!(v["stopped_early"], true);
    let t_over = v["over_limit_at_s"].as_f64().unwrap();
    assert_eq!(v["settle_time_s"].as_f64().unwrap(), t_over);
    assert!(v["simulated_s"].as_f64().unwrap() < 30.0);
}

#[test]
fn csv_has_a_header_and_one_row_per_sample() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.csv");
    let p = path.to_str().unwrap();
    let v = json(&[
        "--speed",
        "12",
        "--h0",
        "0.006",
        "--duration",
        "2",
        "--tail",
        "1",
        "--csv",
        p,
    ]);
    assert_eq!(v["csv"], p);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 2 s at 1 kHz: samples at 0, 1 ms, ..., 2 s
    assert_eq!(rows.len(), 2001);
    assert_eq!(v["samples"], 2001);
    for name in [
        "t_s",
        "h_m",
        "alpha_rad",
        "fy_n",
        "tz_nm",
        "sticking",
        "plunge_value",
        "pitch_counts",
        "balance_fy_value",
        "pitot_value",
        "sniffer_counts",
        "state",
    ] {
        assert!(header.contains(&name), "{name} in {header:?}");
    }
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let profile = flutterlab::model::Profile::nata2();
    let cal = flutterlab::sim::Calibration::from_profile(&profile);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "row {i}");
        let t: f64 = r[col("t_s")].parse().unwrap();
        assert!((t - i as f64 * 1e-3).abs() < 1e-9);
        // values are what the counts give
        let c: i32 = r[col("plunge_counts")].parse().unwrap();
        let val: f64 = r[col("plunge_value")].parse().unwrap();
        assert_eq!(val, cal.value(0, c));
        let h: f64 = r[col("h_m")].parse().unwrap();
        assert!((val - h).abs() <= 0.5 * profile.sensors.plunge_encoder_m_per_count + 1e-12);
        let q: f64 = r[col("pitot_value")].parse().unwrap();
        assert!(q.is_finite());
    }
    assert_eq!(rows[0][col("h_m")].parse::<f64>().unwrap(), 0.006);
    assert_eq!(rows[0][col("speed_m_s")].parse::<f64>().unwrap(), 12.0);
}

#[test]
fn text_output_by_default() {
    let out = flutterlab(&[
        "simulate",
        "--speed",
        "10",
        "--h0",
        "0.005",
        "--duration",
        "4",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("outcome: decayed"), "{text}");
    assert!(text.contains("U = 10 m/s"), "{text}");
}

#[test]
fn noise_seed_changes_the_readings_not_the_motion() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.csv");
    let b = dir.path().join("b.csv");
    let c = dir.path().join("c.csv");
    for (p, seed) in [(&a, None), (&b, None), (&c, Some("99"))] {
        let mut args = vec![
            "simulate",
            "--speed",
            "11",
            "--h0",
            "0.003",
            "--duration",
            "0.5",
            "--tail",
            "0.5",
            "--csv",
        ];
        args.push(p.to_str().unwrap());
        if let Some(s) = seed {
            args.extend(["--seed", s]);
        }
        assert!(flutterlab(&args).status.success());
    }
    let read = |p: &Path| std::fs::read_to_string(p).unwrap();
    assert_eq!(read(&a), read(&b), "same seed, same file");
    assert_ne!(read(&a), read(&c));
    let h = |p: &Path| {
        read(p)
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(
        h(&a),
        h(&c),
        "the truth does not depend on the sensor noise"
    );
}

#[test]
fn bad_arguments_exit_2_with_a_message() {
    fails(&["--speed", "13", "--duration", "-1"], "--duration");
    fails(&["--speed", "13", "--duration", "0"], "must be positive");
    fails(
        &["--speed", "13", "--duration", "4", "--tail", "5"],
        "longer than the run",
    );
    fails(&["--speed", "13", "--tail", "0"], "--tail");
    fails(
        &["--speed", "13", "--model", "vortex"],
        "unknown aerodynamic model `vortex`",
    );
    fails(&["--speed", "13", "--stiffness", "soft"], "--stiffness");
    fails(&["--speed", "13", "--damping", "magnetic"], "coulomb");
    fails(&["--speed", "-3"], "cannot be negative");
    fails(&["--speed", "NaN"], "finite");
    fails(&["--speed", "13", "--h0", "inf"], "--h0");
    fails(
        &["--speed", "13", "--model", "peters", "--lag-states", "0"],
        "--lag-states",
    );
    fails(
        &["--speed", "13", "--profile", "no/such.toml"],
        "no/such.toml",
    );
    fails(&["--speed", "13", "--csv", "/no/such/dir/run.csv"], "--csv");
    fails(&["--speed", "fast"], "fast");
    fails(&["--h0", "0.005"], "--speed");
    fails(&["--speed", "13", "--duration", "1e9"], "--duration");
}

#[test]
fn far_past_flutter_the_run_ends_at_the_trip_as_diverged() {
    // 30 and 50 m/s: the wing runs away to its stop; the interlock ends the run (it used to
    // spin forever on a cam polynomial that no longer restores).
    for speed in ["30", "50"] {
        let v = json(&["--speed", speed, "--h0", "0.005", "--duration", "30"]);
        assert_eq!(v["outcome"], "diverged", "{speed}: {v}");
        assert_eq!(v["stopped_early"], true);
        let t = v["trip"]["t_s"].as_f64().unwrap();
        assert!(t < 5.0 && v["simulated_s"].as_f64().unwrap() == t, "{v}");
        assert!(
            v["trip"]["reason"].as_str().unwrap().contains("stop"),
            "{v}"
        );
    }
    // Starts beyond the stops are refused.
    fails(
        &["--speed", "13", "--h0", "0.3"],
        "--h0 0.3 m is beyond the rig's plunge stops",
    );
    fails(
        &["--speed", "13", "--alpha0", "-0.5"],
        "--alpha0 -0.5 rad is beyond the rig's pitch stops",
    );
    // A normal LCO run never trips.
    let v = json(&["--speed", "13", "--h0", "0.005", "--duration", "20"]);
    assert_eq!(v["outcome"], "lco");
    assert!(v["trip"].is_null());
}

#[test]
fn every_command_uses_the_built_in_default_profile_outside_the_project() {
    // From a directory without profiles/: flutter, record and simulate all run on the
    // built-in copy of profiles/nata2.toml and say so on stderr (stdout stays JSON).
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_flutterlab"))
            .args(args)
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    for args in [
        &["flutter", "--model", "quasi-static", "--json"][..],
        &[
            "record",
            "--sim",
            "--duration",
            "0.5",
            "--out",
            "r.mcap",
            "--json",
        ][..],
    ] {
        let o = run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{args:?}: {err}");
        assert!(err.contains("using the built-in copy"), "{args:?}: {err}");
        let _: Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    }
    let o = run(&["simulate", "--speed", "5", "--duration", "1", "--json"]);
    assert!(o.status.success());
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["profile"], "profiles/nata2.toml (built in)");
    // A profile named explicitly that is not there is an error, naming it.
    let o = run(&["flutter", "--profile", "mine.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("mine.toml: cannot read profile"));
}

/// Issue 14: a bounded oscillation larger than the 40 mm alarm limit is not a divergence
/// (from 30 mm at 16.5 to 20 m/s; the rig's stops are at 80 mm and it does not trip).
#[test]
fn a_bounded_motion_beyond_the_alarm_limit_is_not_a_divergence() {
    for u in ["16.5", "20"] {
        let v = json(&["--speed", u, "--h0", "0.03", "--duration", "40"]);
        assert_ne!(v["outcome"], "diverged", "{u} m/s: {v:#}");
        assert!(v["trip"].is_null(), "{u} m/s: {v:#}");
        let a = v["plunge_amplitude_m"].as_f64().unwrap();
        assert!(a > 0.035 && a < 0.080, "{u} m/s: {a}");
        assert!(v["analysis"]["over_limit_at_s"].is_f64(), "{u} m/s: {v:#}");
    }
}

/// Without `--csv` the run senses the encoders alone (the other channels' noise is not
/// drawn); with it every channel. The figures must not depend on which.
#[test]
fn the_figures_are_the_same_with_and_without_the_csv() {
    let dir = std::env::temp_dir().join(format!("flutterlab-simcsv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("run.csv");
    for (speed, h0) in [("13", "0.005"), ("11", "0.006"), ("9", "0.004")] {
        let base = ["--speed", speed, "--h0", h0, "--duration", "15"];
        let mut with = base.to_vec();
        // The file of the previous speed is replaced: --csv never overwrites without --force.
        with.extend(["--csv", csv.to_str().unwrap(), "--force"]);
        let (mut a, mut b) = (json(&base), json(&with));
        for v in [&mut a, &mut b] {
            let o = v.as_object_mut().unwrap();
            o.remove("wall_s");
            o.remove("csv");
        }
        assert_eq!(a, b, "at {speed} m/s from {h0} m");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bench_reports_simulate_against_the_integrator() {
    let out = flutterlab(&["bench", "--sim-seconds", "2", "--repeats", "1", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let c = &v["simulate_path"][0];
    assert_eq!(c["target_min_ratio"], 0.5);
    for key in [
        "ratio",
        "median_ratio",
        "integrator_real_time_factor",
        "simulate_real_time_factor",
    ] {
        assert!(
            c[key].as_f64().is_some_and(|x| x > 0.0),
            "{key}: {}",
            c[key]
        );
    }
}
