//! `flutterlab twin --from REC.mcap` (issue 25): the model restarted from the measured state
//! beside a recording. On a recording the simulator made with the same profile (another noise
//! seed: data the twin was not tuned to) the residual is at the encoders' quantisation level;
//! on one made with another profile (Table 3's pitch
//! inertia +15 % and Coulomb friction +20 %) it is not, and the latched alarm names what
//! differs.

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

fn ok(args: &[&str]) -> Output {
    let out = flutterlab(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Table 3 with the pitch inertia +15 % and the Coulomb friction +20 % (and another name).
fn other_profile(dir: &Path) -> String {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("profiles/nata2.toml"))
            .unwrap();
    assert!(text.contains("i_a_kg_m2 = 0.0587") && text.contains("coulomb_f_d_n = 2.0 "));
    let text = text
        .replace("i_a_kg_m2 = 0.0587", "i_a_kg_m2 = 0.067505")
        .replace("coulomb_f_d_n = 2.0 ", "coulomb_f_d_n = 2.4 ")
        .replace(
            "name = \"NATA II (Table 3)\"",
            "name = \"NATA II, I_a +15 %, F_d +20 %\"",
        );
    let p = dir.join("other.toml");
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// Table 3 with another sensor noise seed.
fn reseeded_profile(dir: &Path) -> String {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("profiles/nata2.toml"))
            .unwrap();
    assert!(text.contains("noise_seed = 1\n"));
    let p = dir.join("seed7.toml");
    std::fs::write(&p, text.replace("noise_seed = 1\n", "noise_seed = 7\n")).unwrap();
    p.to_str().unwrap().to_string()
}

fn record(dir: &Path, name: &str, profile: &str, speed: &str, seconds: &str) -> String {
    let out = dir.join(name);
    let out = out.to_str().unwrap().to_string();
    ok(&[
        "record",
        "--sim",
        "--profile",
        profile,
        "--speed",
        speed,
        "--h0",
        "0.01",
        "--duration",
        seconds,
        "--out",
        &out,
    ]);
    out
}

fn twin(rec: &str, profile: Option<&str>) -> Value {
    let mut args = vec!["twin", "--from", rec, "--json"];
    if let Some(p) = profile {
        args.extend_from_slice(&["--profile", p]);
    }
    serde_json::from_slice(&ok(&args).stdout).expect("one JSON document")
}

fn f(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64().unwrap_or_else(|| panic!("{path:?} in {v}"))
}

#[test]
fn on_the_lco_at_13_m_s_the_matched_twin_is_at_the_noise_level_and_the_other_profile_is_not() {
    let dir = tempfile::tempdir().unwrap();
    let seeded = reseeded_profile(dir.path());
    let rec = record(dir.path(), "m13.mcap", &seeded, "13", "20");

    let matched = twin(&rec, None);
    assert!(matched["alarm"].is_null(), "{matched}");
    let segs = matched["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 1, "{matched}");
    let c = &segs[0]["comparison"];
    // PHYSICS.md: the 13 m/s LCO of section 6.2 with the cam and Coulomb friction is 16.13 mm.
    assert!((f(c, &["amplitude_m"]) * 1e3 - 16.13).abs() < 0.05, "{c}");
    assert!(f(c, &["cycles"]) >= 5.0, "{c}");
    // the residual is the encoders' quantisation (one count over sqrt 12: 1.44 um, 27.7 urad)
    let (nh, na) = (
        f(&matched, &["noise_h_m"]),
        f(&matched, &["noise_alpha_rad"]),
    );
    assert!((nh - 5.0e-6 / 12f64.sqrt()).abs() < 1e-12, "{matched}");
    assert!(f(c, &["residual_h_m"]) < 2.0 * nh, "{c}");
    assert!(f(c, &["residual_alpha_rad"]) < 2.0 * na, "{c}");
    assert!(f(&matched, &["worst_ratio"]) < 0.001, "{matched}");
    assert!(f(c, &["amplitude_drift"]).abs() < 0.005, "{c}");
    assert!(f(c, &["phase_drift_deg"]).abs() < 2.0, "{c}");
    assert!(
        (f(c, &["twin_frequency_hz"]) / f(c, &["frequency_hz"]) - 1.0).abs() < 0.005,
        "{c}"
    );

    let other = other_profile(dir.path());
    let apart = twin(&rec, Some(&other));
    assert!(f(&apart, &["worst_ratio"]) > 0.5, "{apart}");
    let alarm = &apart["alarm"];
    assert!(!alarm.is_null(), "{apart}");
    let msg = alarm["message"].as_str().unwrap();
    assert!(msg.contains("no longer matches its profile"), "{msg}");
    assert!(msg.contains("update --from"), "{msg}");
    assert_eq!(alarm["differs"], "amplitude", "{apart}");
    // the +15 % inertia model's LCO is about 20 % larger
    let c = &apart["segments"][0]["comparison"];
    assert!(f(c, &["amplitude_drift"]) > 0.1, "{c}");
}

#[test]
fn a_recording_made_with_the_other_profile_parts_from_table_3s_twin_and_matches_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let other = other_profile(dir.path());
    let rec = record(dir.path(), "o13.mcap", &other, "13", "12");
    // without --profile the twin runs the recording's own profile
    let own = twin(&rec, None);
    assert!(own["alarm"].is_null(), "{own}");
    assert_eq!(own["profile"], "NATA II, I_a +15 %, F_d +20 %");
    assert!(f(&own, &["worst_ratio"]) < 0.001, "{own}");
    let c = &own["segments"][0]["comparison"];
    assert!(
        f(c, &["residual_h_m"]) < 2.0 * f(&own, &["noise_h_m"]),
        "{c}"
    );
    let table3 = twin(&rec, Some("profiles/nata2.toml"));
    assert!(!table3["alarm"].is_null(), "{table3}");
    assert!(f(&table3, &["worst_ratio"]) > 0.5, "{table3}");
}

#[test]
fn a_decay_below_onset_matches_its_own_model_and_the_worst_cycle_shows_the_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let rec = record(dir.path(), "m9.mcap", "profiles/nata2.toml", "9", "10");
    let matched = twin(&rec, None);
    assert!(f(&matched, &["worst_ratio"]) < 0.02, "{matched}");
    let other = other_profile(dir.path());
    let apart = twin(&rec, Some(&other));
    // the decay takes only a few cycles: the mismatch shows in the segment's worst cycle,
    // though not for the alarm's ten cycles running
    assert!(f(&apart, &["worst_ratio"]) > 0.1, "{apart}");
    assert!(apart["alarm"].is_null(), "{apart}");
    let verdict = apart["verdict"].as_str().unwrap();
    assert!(verdict.contains("parts from the recording"), "{verdict}");
}

#[test]
fn bad_inputs_are_refused_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.mcap");
    let out = flutterlab(&["twin", "--from", missing.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("none.mcap") && err.contains("--from"), "{err}");

    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let out = flutterlab(&["twin", "--from", junk.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("junk.mcap"), "{err}");

    // a profile at another sample rate: refused with both rates
    let rec = record(dir.path(), "m.mcap", "profiles/nata2.toml", "9", "2");
    let text = std::fs::read_to_string("profiles/nata2.toml").unwrap();
    assert!(
        text.contains("sample_rate_hz = 1000"),
        "the test edits the rate"
    );
    let p = dir.path().join("rate500.toml");
    std::fs::write(
        &p,
        text.replace("sample_rate_hz = 1000", "sample_rate_hz = 500"),
    )
    .unwrap();
    let out = flutterlab(&["twin", "--from", &rec, "--profile", p.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("1000.000 Hz") && err.contains("500.000 Hz"),
        "{err}"
    );

    let out = flutterlab(&["twin", "--from", &rec, "--alarm-cycles", "0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("alarm_cycles"), "{err}");
}

#[test]
fn a_recorded_sweep_is_compared_segment_by_segment_and_each_lco_matches_its_own_model() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("sweep.mcap");
    let rec = rec.to_str().unwrap();
    ok(&[
        "sweep",
        "--sim",
        "--speeds",
        "11,13",
        "--kicks",
        "0.003,0.012",
        "--no-bisect",
        "--no-prediction",
        "--watch",
        "3",
        "--out",
        rec,
    ]);
    let matched = twin(rec, None);
    assert!(matched["alarm"].is_null(), "{matched}");
    let segs = matched["segments"].as_array().unwrap();
    // each speed change and kick restarts the twin
    assert!(segs.len() >= 6, "{matched}");
    let lcos: Vec<&Value> = segs
        .iter()
        .filter(|s| s["comparison"]["cycles"].as_f64().unwrap_or(0.0) >= 5.0)
        .collect();
    // the two LCOs (PHYSICS.md: 8.545 mm at 11 m/s, 16.13 mm at 13 m/s)
    assert_eq!(lcos.len(), 2, "{matched}");
    for (s, mm) in lcos.iter().zip([8.545, 16.13]) {
        let c = &s["comparison"];
        assert!((f(c, &["amplitude_m"]) * 1e3 - mm).abs() < 0.05, "{c}");
        assert!(
            f(c, &["residual_h_m"]) < 2.0 * f(&matched, &["noise_h_m"]),
            "{c}"
        );
    }
    let other = other_profile(dir.path());
    let apart = twin(rec, Some(&other));
    assert!(!apart["alarm"].is_null(), "{apart}");
}

/// A controller moving the flap: the twin's model has no flap input, so it holds (no
/// comparison, no alarm) while the flap reads off centre, and starts again from the measured
/// state once the flap is back at centre.
#[test]
fn the_twin_holds_while_the_flap_is_off_centre_and_restarts_when_it_is_centred() {
    use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
    use flutterlab::session::twin::{Twin, TwinConfig, TwinState};
    use flutterlab::sim::{RigSim, SensorModel};
    let p = Profile::nata2_flap();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let mut rig = RigSim::new(&p, model);
    rig.set_speed(13.0).unwrap();
    rig.set_state(0.016, 0.0, 0.0, 0.0).unwrap();
    let mut sensors = SensorModel::new(&p);
    let mut twin = Twin::new(&p, model, TwinConfig::default())
        .unwrap()
        .with_set_point(13.0);
    let mut run = |rig: &mut RigSim, twin: &mut Twin, secs: f64| {
        for _ in 0..(secs * 1000.0) as usize {
            let t = rig.advance();
            twin.sample(&sensors.measure(&t));
        }
        twin.status()
    };
    let st = run(&mut rig, &mut twin, 3.0);
    assert_eq!(st.state, TwinState::Running, "{st:?}");
    rig.set_flap_command(5f64.to_radians());
    let st = run(&mut rig, &mut twin, 1.0);
    assert_eq!(st.state, TwinState::Held, "{st:?}");
    assert!(st.alarm.is_none(), "{st:?}");
    rig.set_flap_command(0.0);
    let st = run(&mut rig, &mut twin, 3.0);
    assert_eq!(st.state, TwinState::Running, "{st:?}");
    let segs = twin.finish(7.0);
    // The first segment ends as the flap leaves centre (its servo's delay and a few counts
    // after the command at 3 s); the next starts from the flap's return.
    assert!(
        (segs[0].end_s - 3.0).abs() < 0.05,
        "{:?}",
        segs.iter().map(|s| (&s.cause, s.end_s)).collect::<Vec<_>>()
    );
    assert!(
        segs.iter().any(|s| s.cause == "flap centred"),
        "{:?}",
        segs.iter().map(|s| &s.cause).collect::<Vec<_>>()
    );
}
