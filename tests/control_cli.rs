//! Issue 24's design and analysis commands: `control design`, `flutter --controller`,
//! `gust-response --predict --controller`, and the demonstrations they carry (1: the closed
//! loop's flutter speed; 3: gust load alleviation, the prediction's part).

use flutterlab::analysis::gust::linear_response;
use flutterlab::control::file::ControllerFile;
use flutterlab::model::{AeroKind, AeroModel, GustModel, ModelConfig, Profile, System};
use flutterlab::session::control_analysis as ca;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FLAP: &str = "profiles/nata2-flap.toml";

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs the binary")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.push("--json");
    let out = flutterlab(&all);
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    serde_json::from_slice(&out.stdout).expect("one JSON document")
}

fn flap_profile() -> Profile {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(FLAP);
    let text = std::fs::read_to_string(&path).unwrap();
    Profile::from_toml_str(&text, &path.display().to_string()).unwrap()
}

/// Designs a controller into `dir` with `extra` flags; the file's path.
fn design(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let o = out.to_str().unwrap();
    let mut args = vec!["control", "design", "--out", o];
    args.extend_from_slice(extra);
    let r = flutterlab(&args);
    assert!(r.status.success(), "{args:?}: {}", stderr(&r));
    out
}

fn section62() -> AeroModel {
    AeroModel::new(AeroKind::Section62)
}

#[test]
fn demonstration_1_an_lqr_design_at_12_m_s_raises_the_flutter_speed_by_20_percent() {
    let dir = tempfile::tempdir().unwrap();
    let c = design(dir.path(), "c12.toml", &["--speed", "12"]);
    let doc = json(&[
        "flutter",
        "--controller",
        c.to_str().unwrap(),
        "--model",
        "section-6.2",
    ]);
    let m = &doc["models"][0];
    let open = m["flutter_speed"].as_f64().unwrap();
    assert!((open - 10.84).abs() < 0.01, "open loop {open}");
    let cl = &m["closed_loop"];
    let closed = cl["stability_speed"].as_f64().unwrap();
    assert_eq!(cl["unstable_at_start"], false);
    assert!(
        closed >= 1.2 * open,
        "closed loop {closed} m/s against the open loop's {open}"
    );
    let change = cl["change_percent"].as_f64().unwrap();
    assert!((change - 100.0 * (closed - open) / open).abs() < 1e-9);
    // the crossing is where the discrete closed loop's spectral radius reaches 1: 3 % below
    // it is stable, 3 % above not
    let profile = flap_profile();
    let file = ControllerFile::parse(&std::fs::read_to_string(&c).unwrap()).unwrap();
    let law = file.linear().unwrap();
    let delay = ca::total_delay_s(&profile, ca::DEFAULT_LOOP_DELAY_S);
    let rho =
        |u: f64| ca::closed_loop_rho(&profile, section62(), &file, law.as_ref(), delay, u).unwrap();
    assert!(rho(0.97 * closed) < 1.0 && rho(1.03 * closed) > 1.0);
    // the design speed, above the open loop's flutter speed, is stable closed loop
    assert!(rho(12.0) < 1.0);
    eprintln!(
        "demonstration 1: open loop {open:.3} m/s, closed loop {closed:.3} m/s ({}, {change:+.1} %)",
        cl["kind"]
    );
}

#[test]
fn the_design_prints_its_poles_and_verdict_and_its_file_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.toml");
    let doc = json(&[
        "control",
        "design",
        "--speed",
        "12",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(doc["verdict"], "stable");
    assert_eq!(doc["written"], true);
    assert_eq!(doc["delay_s"].as_f64().unwrap(), 0.002);
    let poles = doc["poles"].as_array().unwrap();
    assert!(!poles.is_empty());
    for p in poles {
        let m = p["modulus"].as_f64().unwrap();
        assert!(m < 1.0, "{p}");
        assert!(p["frequency_hz"].as_f64().unwrap().is_finite());
    }
    let file = ControllerFile::parse(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(file.design_speed_m_s, 12.0);
    assert_eq!(file.lqr.as_ref().unwrap().delay_samples, 2);
    file.build_loop().unwrap();
    // no temporary file is left beside it
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn an_existing_out_is_never_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.toml");
    std::fs::write(&out, "mine\n").unwrap();
    let r = flutterlab(&[
        "control",
        "design",
        "--speed",
        "12",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    let e = stderr(&r);
    assert!(
        e.contains("--out") && e.contains("c.toml") && e.contains("exists"),
        "{e}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "mine\n");
}

#[test]
fn a_gain_stable_on_paper_and_unstable_with_the_delay_is_refused_and_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.toml");
    let r = flutterlab(&[
        "control",
        "design",
        "--speed",
        "10",
        "--method",
        "rate-feedback",
        "--k-alpha-dot",
        "0.05",
        "--k-h-dot",
        "-25",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    let e = stderr(&r);
    assert!(
        e.contains("stable on paper") && e.contains("unstable with the loop's 2.0 ms of delay"),
        "{e}"
    );
    assert!(e.contains("nothing written"), "{e}");
    assert!(!out.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    // the default rate feedback is stable there
    let doc = json(&[
        "control",
        "design",
        "--speed",
        "10",
        "--method",
        "rate-feedback",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(doc["verdict"], "stable", "{doc}");
}

#[test]
fn bad_design_flags_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.toml");
    let o = out.to_str().unwrap();
    for (args, needles) in [
        (vec!["--speed", "-3"], vec!["--speed", "positive"]),
        (vec!["--speed", "0"], vec!["--speed", "positive"]),
        (vec!["--speed", "NaN"], vec!["--speed"]),
        (vec!["--speed", "12", "--r", "0"], vec!["--r", "> 0"]),
        (vec!["--speed", "12", "--r", "-1"], vec!["--r", "> 0"]),
        (
            vec!["--speed", "12", "--q", "1,-1,1,1"],
            vec!["--q", "h'", ">= 0"],
        ),
        (vec!["--speed", "12", "--q", "1,1"], vec!["--q", "four"]),
        (
            vec!["--speed", "12", "--profile", "profiles/nata2.toml"],
            vec!["--profile", "no [flap] table", "nata2.toml"],
        ),
        (
            vec!["--speed", "12", "--delay-ms", "-1"],
            vec!["--delay-ms"],
        ),
        (
            vec!["--speed", "12", "--method", "pid"],
            vec!["--method", "pid"],
        ),
        (
            vec!["--speed", "12", "--method", "rate-feedback", "--r", "3"],
            vec!["--r", "lqr only"],
        ),
        (
            vec!["--speed", "12", "--k-h-dot", "3"],
            vec!["--k-h-dot", "rate-feedback only"],
        ),
    ] {
        let mut all = vec!["control", "design", "--out", o];
        all.extend(args.iter());
        let r = flutterlab(&all);
        let e = stderr(&r);
        assert_eq!(r.status.code(), Some(2), "{all:?}: {e}");
        for n in needles {
            assert!(e.contains(n), "{all:?}: `{n}` not in {e}");
        }
        assert!(!out.exists(), "{all:?} wrote a file");
    }
}

#[test]
fn flutter_with_a_controller_refuses_a_profile_without_a_flap_and_a_bad_file() {
    let dir = tempfile::tempdir().unwrap();
    let c = design(dir.path(), "c.toml", &["--speed", "12"]);
    let r = flutterlab(&[
        "flutter",
        "--controller",
        c.to_str().unwrap(),
        "--profile",
        "profiles/nata2.toml",
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(stderr(&r).contains("no [flap] table"), "{}", stderr(&r));
    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(&c)
        .unwrap()
        .replace("rate_rad_s = 6.0", "rate_rad_s = -6.0");
    std::fs::write(&bad, text).unwrap();
    let r = flutterlab(&["flutter", "--controller", bad.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    let e = stderr(&r);
    assert!(
        e.contains("bad.toml") && e.contains("--controller") && e.contains("limits.rate_rad_s"),
        "{e}"
    );
    let r = flutterlab(&["flutter", "--delay-ms", "2"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(stderr(&r).contains("--controller"), "{}", stderr(&r));
}

#[test]
fn the_closed_loop_v_g_table_starts_at_the_open_loop_modes_wind_off() {
    let dir = tempfile::tempdir().unwrap();
    let c = design(dir.path(), "c.toml", &["--speed", "12"]);
    let doc = json(&[
        "flutter",
        "--controller",
        c.to_str().unwrap(),
        "--model",
        "section-6.2",
        "--speeds",
        "0.1:14:0.5",
        "--table",
    ]);
    let m = &doc["models"][0];
    let open = m["table"].as_array().unwrap();
    let closed = m["closed_loop"]["table"].as_array().unwrap();
    assert_eq!(open.len(), closed.len());
    // at 0.1 m/s the flap has next to no authority: the closed loop's structural modes are
    // the open loop's
    for k in 0..2 {
        let fo = open[0]["modes"][k]["frequency_hz"].as_f64().unwrap();
        let fc = closed[0]["modes"][k]["frequency_hz"].as_f64().unwrap();
        assert!(
            (fo - fc).abs() < 0.01 * fo,
            "mode {k}: open {fo} Hz, closed {fc} Hz"
        );
    }
    // above the open loop's flutter speed the closed loop's modes are all damped
    let last = closed.last().unwrap();
    for k in 0..2 {
        let z = last["modes"][k]["damping_ratio"].as_f64().unwrap();
        assert!(z > 0.0, "mode {k} at {}: zeta {z}", last["speed"]);
    }
    let text = String::from_utf8_lossy(
        &flutterlab(&[
            "flutter",
            "--controller",
            c.to_str().unwrap(),
            "--model",
            "section-6.2",
            "--speeds",
            "1:3:1",
            "--table",
        ])
        .stdout,
    )
    .into_owned();
    assert!(
        text.contains("f0 closed") && text.contains("V-g / V-f table"),
        "{text}"
    );
    assert!(!text.contains("NaN"), "{text}");
}

#[test]
fn the_open_loop_of_the_discrete_prediction_is_the_continuous_gust_response() {
    // an independent path: analysis::gust's (i omega - A)^-1 B_g on the model without the flap
    let profile = flap_profile();
    let freqs: Vec<f64> = (0..=30).map(|i| 1.5 + 0.1 * i as f64).collect();
    let file = ControllerFile::parse(
        "kind = \"feedforward\"\nsample_rate_hz = 1000.0\ndesign_speed_m_s = 10.0\n\
         [limits]\ndeflection_rad = 0.26\nrate_rad_s = 6.0\n[feedforward]\ngain = 0.0\n",
    )
    .unwrap();
    let g = ca::gust_prediction(
        &profile,
        section62(),
        GustModel::Kussner,
        &file,
        10.0,
        &freqs,
        ca::DEFAULT_LOOP_DELAY_S,
        0.0,
        None,
    )
    .unwrap();
    let sys = System::new(
        &profile,
        ModelConfig::linear(section62()).with_gust(GustModel::Kussner),
    );
    let lin = linear_response(&sys, 10.0, &freqs).unwrap();
    for (p, q) in g.open.iter().zip(&lin.points) {
        let err = (p.plunge - q.plunge).norm() / q.plunge.norm();
        assert!(
            err < 1e-3,
            "{} Hz: {} against {}",
            q.frequency_hz,
            p.plunge,
            q.plunge
        );
        let err = (p.pitch - q.pitch).norm() / q.pitch.norm();
        assert!(
            err < 1e-3,
            "{} Hz: pitch {} against {}",
            q.frequency_hz,
            p.pitch,
            q.pitch
        );
    }
    // a feed-forward of gain 0 is the open loop
    for (p, q) in g.open.iter().zip(&g.closed) {
        assert!((p.plunge - q.plunge).norm() < 1e-12 * p.plunge.norm());
    }
}

#[test]
fn demonstration_3_feedback_and_sniffer_feedforward_halve_the_gust_response() {
    let dir = tempfile::tempdir().unwrap();
    let c = design(
        dir.path(),
        "c10.toml",
        &["--speed", "10", "--gust-feedforward"],
    );
    let file = ControllerFile::parse(&std::fs::read_to_string(&c).unwrap()).unwrap();
    assert!(file.feedforward.is_some() && file.lqr.is_some());
    let doc = json(&[
        "gust-response",
        "--predict",
        "--controller",
        c.to_str().unwrap(),
        "--speed",
        "10",
        "--gust-model",
        "kussner",
        "--freqs",
        "1.5:4.5:0.1",
    ]);
    let m = &doc["models"][0];
    assert_eq!(m["open_stable"], true);
    assert_eq!(m["closed_stable"], true);
    let factor = m["peak_reduction_factor"].as_f64().unwrap();
    assert!(factor >= 2.0, "peak plunge falls {factor}x");
    let one_cos = m["one_cos"]["reduction_percent"].as_f64().unwrap();
    assert!(one_cos >= 40.0, "1-cos peak plunge falls {one_cos} %");
    // the flap stays within its limit for the 1 deg gust
    let flap = m["one_cos"]["closed_peak_flap_rad"].as_f64().unwrap();
    assert!(flap < file.limits.deflection_rad, "{flap}");
    eprintln!(
        "demonstration 3: peak plunge {:.3} -> {:.3} mm/deg ({factor:.2}x, {:.1} dB); 1-cos \
         {:.3} s: {:.4} -> {:.4} mm ({one_cos:.1} %), flap {:.2} deg",
        m["peak_plunge_open_m_per_rad"].as_f64().unwrap() * 1e3 / 57.29578,
        m["peak_plunge_closed_m_per_rad"].as_f64().unwrap() * 1e3 / 57.29578,
        m["peak_reduction_db"].as_f64().unwrap(),
        m["one_cos"]["length_s"].as_f64().unwrap(),
        m["one_cos"]["open_peak_plunge_m"].as_f64().unwrap() * 1e3,
        m["one_cos"]["closed_peak_plunge_m"].as_f64().unwrap() * 1e3,
        flap.to_degrees()
    );
    // text: the same figures, no NaN
    let r = flutterlab(&[
        "gust-response",
        "--predict",
        "--controller",
        c.to_str().unwrap(),
        "--speed",
        "10",
        "--gust-model",
        "kussner",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        text.contains("peak plunge: open") && text.contains("1-cos gust"),
        "{text}"
    );
    assert!(!text.contains("NaN"));
    // the controller flag is for --predict here
    let r = flutterlab(&[
        "gust-response",
        "--predict",
        "--speed",
        "10",
        "--delay-ms",
        "2",
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(stderr(&r).contains("--delay-ms"), "{}", stderr(&r));
}

#[test]
fn a_thin_delay_margin_is_warned_about_and_the_file_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("w.toml");
    let r = flutterlab(&[
        "control",
        "design",
        "--speed",
        "10",
        "--method",
        "rate-feedback",
        "--k-alpha-dot",
        "0.05",
        "--k-h-dot",
        "-22",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    let doc: Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(doc["verdict"], "warning", "{doc}");
    let e = stderr(&r);
    assert!(
        e.contains("warning:") && e.contains("one more sample"),
        "{e}"
    );
    let file = ControllerFile::parse(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(file.rate_feedback.unwrap().k_h_dot_rad_s_per_m, -22.0);
}

/// Demonstration 3 confirmed by the simulator: `gust-response --sim --controller` runs the gust
/// sweep twice on the same plan and noise (the flap at centre, then the controller armed),
/// Kussner's lift at 10 m/s over 1.5-4.5 Hz; the measured peak plunge falls by at least a
/// factor 2, and by the factor the linear prediction gives (within 15 %).
#[test]
fn demonstration_3_the_simulator_confirms_the_gust_alleviation() {
    let dir = tempfile::tempdir().unwrap();
    let c = design(
        dir.path(),
        "c10.toml",
        &["--speed", "10", "--gust-feedforward"],
    );
    let doc = json(&[
        "gust-response",
        "--sim",
        "--profile",
        FLAP,
        "--controller",
        c.to_str().unwrap(),
        "--speed",
        "10",
        "--gust-model",
        "kussner",
        "--freqs",
        "1.5:4.5:0.1",
    ]);
    let measured = doc["peak_reduction_factor"].as_f64().unwrap();
    let predicted = doc["predicted_peak_reduction_factor"].as_f64().unwrap();
    eprintln!(
        "demonstration 3 on the simulator: peak plunge {:.4} -> {:.4} mm per deg of gust \
         ({measured:.2}x, {:.1} dB; predicted {predicted:.2}x), flap max {:.2} deg, rate max \
         {:.1} deg/s, saturated {} s",
        doc["peak_plunge_open_m_per_rad"].as_f64().unwrap() * 1e3 / 57.29578,
        doc["peak_plunge_closed_m_per_rad"].as_f64().unwrap() * 1e3 / 57.29578,
        doc["peak_reduction_db"].as_f64().unwrap(),
        doc["flap_max_rad"].as_f64().unwrap().to_degrees(),
        doc["flap_rate_max_rad_s"].as_f64().unwrap().to_degrees(),
        doc["saturated_s"]
    );
    assert_eq!(doc["peak_closed_is_upper_bound"], false, "{doc}");
    assert!(measured >= 2.0, "the measured peak falls only {measured}x");
    assert!(
        (measured / predicted - 1.0).abs() < 0.15,
        "measured {measured}x against the predicted {predicted}x"
    );
    let file = ControllerFile::parse(&std::fs::read_to_string(&c).unwrap()).unwrap();
    assert!(doc["flap_max_rad"].as_f64().unwrap() <= file.limits.deflection_rad * (1.0 + 1e-9));
    // Each frequency's measured closed-loop plunge beside its prediction.
    for p in doc["points"].as_array().unwrap() {
        let m = p["closed"]["plunge_per_gust_m_per_rad"].as_f64().unwrap();
        let q = p["predicted_closed_plunge_m_per_rad"].as_f64().unwrap();
        assert!(
            (m / q - 1.0).abs() < 0.2,
            "{} Hz: closed loop measured {m} m/rad, predicted {q}",
            p["frequency_hz"]
        );
    }
    // What cannot run with it is refused, naming the flag.
    for (extra, needle) in [
        (&["--svg", "x.svg"][..], "--svg"),
        (&["--rig", "/dev/null"][..], "--controller"),
    ] {
        let mut args = vec![
            "gust-response",
            "--sim",
            "--controller",
            c.to_str().unwrap(),
            "--speed",
            "10",
        ];
        if extra[0] == "--rig" {
            args.remove(1);
        }
        args.extend_from_slice(extra);
        let out = flutterlab(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{}", stderr(&out));
    }
}

/// The design is rehearsed on the nonlinear simulator at its speed (a 10 mm kick, the LCO,
/// then armed): the default LQR at 12 m/s holds the flap at its limit 0.7 s at a stretch, so
/// the console's armed loop would disarm on saturation; `control design` writes the file,
/// warns, and names the r that keeps it armed (checked against the armed loop itself in
/// tests/arming.rs). The r = 1000 design is rehearsed clean.
#[test]
fn the_design_is_rehearsed_and_a_saturating_one_is_warned_about_with_the_r_that_holds() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d.toml");
    let r = flutterlab(&[
        "control",
        "design",
        "--speed",
        "12",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(out.exists(), "the file is written all the same");
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        text.contains("rehearsal (section-6.2, cam, Coulomb) at 12 m/s from a 10 mm kick"),
        "{text}"
    );
    let e = stderr(&r);
    assert!(
        e.contains("warning: rehearsal")
            && e.contains("the armed loop would disarm")
            && e.contains("--r 1000 keeps it"),
        "{e}"
    );
    let out2 = dir.path().join("d2.toml");
    let doc = json(&[
        "control",
        "design",
        "--speed",
        "12",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(doc["rehearsal_disarms"], true, "{doc}");
    assert_eq!(doc["suggested_r"], 1000.0, "{doc}");
    let h = &doc["rehearsal"];
    assert!(h["longest_saturation_s"].as_f64().unwrap() > 0.5, "{h}");
    assert!(
        h["plunge_before_m"].as_f64().unwrap() > 0.01,
        "the LCO: {h}"
    );
    let out3 = dir.path().join("d3.toml");
    let doc = json(&[
        "control",
        "design",
        "--speed",
        "12",
        "--r",
        "1000",
        "--out",
        out3.to_str().unwrap(),
    ]);
    assert_eq!(doc["rehearsal_disarms"], false, "{doc}");
    assert!(doc["suggested_r"].is_null(), "{doc}");
    let h = &doc["rehearsal"];
    assert!(h["longest_saturation_s"].as_f64().unwrap() < 0.5, "{h}");
    assert!(h["plunge_after_m"].as_f64().unwrap() < 0.5e-3, "{h}");
}
