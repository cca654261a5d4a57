//! `flutterlab sniffer-cal`: the gust sniffer's calibration at the command line: its JSON
//! (fields named with units), the calibrated profile and the recording, output files never
//! replaced (not even with --force when the calibration fails), arguments named.
//! PHYSICS.md, "Gust (chapter 7)": linear for |angle| < 5 deg, 0.2 V/deg about 23.5 V.

use flutterlab::model::Profile;
use serde_json::Value;
use std::process::{Command, Output};

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs the binary")
}

fn fails(args: &[&str], status: i32, needles: &[&str]) {
    let out = flutterlab(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(status), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
}

#[test]
fn the_calibration_prints_json_with_units_and_writes_the_profile_and_recording() {
    let dir = tempfile::tempdir().unwrap();
    let (out, mcap, csv) = (
        dir.path().join("cal.toml"),
        dir.path().join("cal.mcap"),
        dir.path().join("cal.csv"),
    );
    let (o, m, c) = (
        out.to_str().unwrap(),
        mcap.to_str().unwrap(),
        csv.to_str().unwrap(),
    );
    let r = flutterlab(&[
        "sniffer-cal",
        "--sim",
        "--speeds",
        "7.6,10.8",
        "--angles",
        "-7:7:1",
        "--json",
        "--out",
        o,
        "--record",
        m,
        "--csv",
        c,
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: Value = serde_json::from_slice(&r.stdout).unwrap();
    let pooled = &v["pooled"];
    let slope = pooled["slope_v_per_deg"].as_f64().unwrap();
    let u_slope = pooled["slope_uncertainty_v_per_deg"].as_f64().unwrap();
    let offset = pooled["offset_v"].as_f64().unwrap();
    let u_offset = pooled["offset_uncertainty_v"].as_f64().unwrap();
    assert!((slope - 0.2).abs() <= 3.0 * u_slope, "{slope} +- {u_slope}");
    assert!(
        (offset - 23.5).abs() <= 3.0 * u_offset,
        "{offset} +- {u_offset}"
    );
    assert_eq!(pooled["linear_range_deg"], 5.0);
    assert!((pooled["slope_v_per_rad"].as_f64().unwrap() - slope.to_degrees()).abs() < 1e-9);
    assert_eq!(v["speeds"].as_array().unwrap().len(), 2);
    assert_eq!(v["independence"]["ok"], true);
    assert_eq!(v["points"].as_array().unwrap().len(), 30);
    assert_eq!(v["points"][0]["angle_deg"], -7.0);
    assert!(v["points"][0]["mean_v"].is_f64() && v["points"][0]["sigma_v"].is_f64());
    assert_eq!(v["profile_written"], o);
    assert_eq!(v["problem"], Value::Null);
    let p = Profile::from_toml_str(&std::fs::read_to_string(&out).unwrap(), o).unwrap();
    assert_eq!(p.sensors.sniffer_v_per_rad, slope.to_degrees());
    assert_eq!(p.sensors.sniffer_offset_v, offset);
    assert_eq!(p.uncertainty["sensors.sniffer_offset_v"], u_offset);
    assert!(p.provenance["sensors.sniffer_v_per_rad"].starts_with("sim: sniffer calibration"));
    let rec = flutterlab::record::Recording::open(&mcap).unwrap();
    assert!(!rec.procedure("/sniffer_cal").is_empty());
    let csv = std::fs::read_to_string(&csv).unwrap();
    assert!(csv.starts_with("speed_m_s,measured_speed_m_s,angle_deg,mean_v,sigma_v"));
    assert_eq!(csv.lines().count(), 31);
    // the text report names the fit, the range and the check
    let t = flutterlab(&[
        "sniffer-cal",
        "--sim",
        "--speeds",
        "9",
        "--angles",
        "-6:6:2",
    ]);
    let text = String::from_utf8_lossy(&t.stdout);
    assert!(t.status.success());
    assert!(text.contains("pooled: 0.2000"), "{text}");
    assert!(text.contains("linear to +-4 deg"), "{text}");
    assert!(
        text.contains("speed independence: not checked (one speed)"),
        "{text}"
    );
}

#[test]
fn a_failed_calibration_writes_no_profile_and_keeps_the_old_one_even_with_force() {
    // A sniffer that does not respond (1e-4 V/rad, below its 1 mV count): the line's slope is
    // not told from zero; exit 1, and the existing --out file is left as it was.
    let dir = tempfile::tempdir().unwrap();
    let mut p = Profile::nata2();
    p.sensors.sniffer_v_per_rad = 1e-4;
    let prof = dir.path().join("dead.toml");
    std::fs::write(&prof, p.to_toml_string()).unwrap();
    let out = dir.path().join("out.toml");
    std::fs::write(&out, "the old profile\n").unwrap();
    let args = [
        "sniffer-cal",
        "--sim",
        "--speeds",
        "9",
        "--angles",
        "-3:3:1",
        "--profile",
        prof.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    fails(&args, 2, &["--out: the file exists; pass --force"]);
    let mut forced = args.to_vec();
    forced.push("--force");
    fails(
        &forced,
        1,
        &[
            "does not respond to the probe's angle",
            "no profile written",
        ],
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "the old profile\n");
    // nothing left beside it either
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn bad_arguments_are_named() {
    fails(&["sniffer-cal"], 2, &["--sim or --rig PORT"]);
    fails(
        &["sniffer-cal", "--sim", "--angles", "0:1:1"],
        2,
        &["--angles", "3 or more different angles"],
    );
    fails(
        &["sniffer-cal", "--sim", "--angles", "x"],
        2,
        &["--angles", "`x`"],
    );
    fails(
        &["sniffer-cal", "--sim", "--speeds", "9,-1"],
        2,
        &["--speeds"],
    );
    fails(
        &["sniffer-cal", "--sim", "--speeds", "90"],
        2,
        &["--speeds"],
    );
    fails(&["sniffer-cal", "--sim", "--window", "0"], 2, &["--window"]);
    fails(
        &["sniffer-cal", "--sim", "--angles", "-30:0:10"],
        2,
        &["--angles", "-20..20"],
    );
    fails(
        &["sniffer-cal", "--rig", "/nonexistent/flutterlab-port"],
        2,
        &["--rig"],
    );
}
