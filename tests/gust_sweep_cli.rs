//! `flutterlab gust-response --sim`: the gust response sweep on the simulator at the command
//! line: its JSON, CSV, SVG and recording, output files never replaced, arguments named.

use serde_json::Value;
use std::process::{Command, Output};

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs the binary")
}

fn fails(args: &[&str], needles: &[&str]) {
    let out = flutterlab(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
}

const BASE: [&str; 10] = [
    "gust-response",
    "--sim",
    "--speed",
    "10",
    "--freqs",
    "2.5:3.5:0.5",
    "--stiffness",
    "linear",
    "--damping",
    "viscous",
];

#[test]
fn the_sweep_writes_json_csv_svg_and_its_recording() {
    let dir = tempfile::tempdir().unwrap();
    let (svg, csv, mcap) = (
        dir.path().join("g.svg"),
        dir.path().join("g.csv"),
        dir.path().join("g.mcap"),
    );
    let mut args = BASE.to_vec();
    let (s, c, m) = (
        svg.to_str().unwrap(),
        csv.to_str().unwrap(),
        mcap.to_str().unwrap(),
    );
    args.extend([
        "--amp-deg",
        "1",
        "--json",
        "--svg",
        s,
        "--csv",
        c,
        "--out",
        m,
    ]);
    let out = flutterlab(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("one JSON document");
    assert_eq!(v["source"], "sim");
    assert_eq!(v["gust_model"], "eq87");
    assert_eq!(v["speed_m_s"], 10.0);
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 3);
    for p in pts {
        for k in [
            "frequency_hz",
            "gust_amplitude_rad",
            "plunge_per_gust_m_per_rad",
            "plunge_phase_deg",
            "pitch_per_gust_rad_per_rad",
            "pitch_phase_deg",
            "lift_per_gust_n_per_rad",
            "lift_phase_deg",
            "gust_lift_per_gust_n_per_rad",
            "settle_time_s",
            "t_start_s",
            "t_end_s",
        ] {
            assert!(p[k].is_number(), "{k} in {p}");
        }
        for g in ["quasi-steady", "kussner", "eq87"] {
            assert!(
                p["model"][g]["plunge_per_gust_m_per_rad"].is_number(),
                "{g}"
            );
        }
        // eq87 on the simulator: the measured plunge is the eq87 model's.
        let (a, b) = (
            p["plunge_per_gust_m_per_rad"].as_f64().unwrap(),
            p["model"]["eq87"]["plunge_per_gust_m_per_rad"]
                .as_f64()
                .unwrap(),
        );
        assert!((a / b - 1.0).abs() < 0.03, "{a} {b}");
    }
    let tf = &v["transfer_function"];
    for w in ["fitted", "eq87", "kussner"] {
        for k in ["n1", "n0", "d1", "d0", "steady_gain_n_per_deg"] {
            assert!(tf[w][k].is_number(), "{w}.{k}");
        }
    }
    assert_eq!(tf["eq87"]["d1"], 1.301);
    // CSV: a header with units, one line a frequency.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.ends_with('\n') && !text.ends_with("\n\n"),
        "one final newline"
    );
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert!(header.contains(&"plunge_per_gust_m_per_rad"));
    assert!(header.contains(&"gust_lift_phase_deg"));
    assert_eq!(lines.clone().count(), 3);
    for l in lines {
        assert_eq!(l.split(',').count(), header.len());
    }
    // SVG: XML, the measured points on both panels, a curve per gust lift model on each,
    // axis labels with units.
    let text = std::fs::read_to_string(&svg).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the SVG is XML");
    let class = |c: &str| {
        doc.descendants()
            .filter(|n| n.attribute("class") == Some(c))
            .count()
    };
    assert_eq!(class("measured"), 6);
    assert_eq!(class("model"), 6);
    for label in ["gust frequency, Hz", "mm/deg", "deg/deg"] {
        assert!(
            doc.descendants()
                .any(|n| n.text().is_some_and(|t| t.contains(label))),
            "{label}"
        );
    }
    // The recording: the samples and the sweep's own topic.
    let rec = flutterlab::record::Recording::open(&mcap).unwrap();
    let msgs = rec.procedure("/gust_sweep");
    let kinds: Vec<&str> = msgs.iter().filter_map(|m| m["kind"].as_str()).collect();
    for k in [
        "plan",
        "point_started",
        "window",
        "point",
        "transfer_fit",
        "finished",
    ] {
        assert!(kinds.contains(&k), "{k} not in {kinds:?}");
    }
    assert_eq!(kinds.iter().filter(|k| **k == "point").count(), 3);
    assert_eq!(kinds.last(), Some(&"finished"));
    // Text: the table, the fit beside eq 87 and Kussner.
    let out = flutterlab(&BASE);
    assert!(out.status.success());
    let t = String::from_utf8_lossy(&out.stdout);
    for n in ["mm/deg", "eq87:", "fitted", "eq 87", "Kussner", "peaks at"] {
        assert!(t.contains(n), "{n} in {t}");
    }
}

#[test]
fn an_output_file_is_never_replaced() {
    let dir = tempfile::tempdir().unwrap();
    for flag in ["--svg", "--csv", "--out"] {
        let path = dir.path().join(format!("x{}", &flag[2..]));
        std::fs::write(&path, "keep").unwrap();
        let mut args = BASE.to_vec();
        args.extend([flag, path.to_str().unwrap()]);
        fails(&args, &[flag, "exists"]);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "keep");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_flag() {
    let g = |extra: &[&'static str]| {
        let mut v = BASE.to_vec();
        v.extend_from_slice(extra);
        v
    };
    fails(
        &["gust-response", "--rig", "/dev/null", "--speed", "10"],
        &["--rig", "/dev/null", "cannot open serial port"],
    );
    fails(&["gust-response", "--speed", "10"], &["--predict", "--sim"]);
    let with_freqs = |f: &'static str| {
        let mut v = BASE.to_vec();
        v[5] = f;
        v
    };
    fails(&with_freqs("4:2:0.5"), &["--freqs", "FROM"]);
    fails(&with_freqs("5:12:1"), &["--freqs", "10 Hz"]);
    fails(&g(&["--amp-deg", "6"]), &["--amp-deg", "linear range"]);
    fails(&g(&["--amp-deg", "0"]), &["--amp-deg"]);
    fails(&g(&["--tolerance", "0"]), &["--tolerance"]);
    fails(&g(&["--window-cycles", "1"]), &["--window-cycles"]);
    fails(&g(&["--time-limit", "-3"]), &["--time-limit"]);
    fails(&g(&["--gust-model", "sears"]), &["--gust-model"]);
    fails(&g(&["--method", "simulation"]), &["--method"]);
    fails(&g(&["--stiffness", "soft"]), &["--stiffness"]);
    let mut s = BASE.to_vec();
    s[3] = "80";
    fails(&s, &["--speed"]);
    fails(
        &[
            "gust-response",
            "--predict",
            "--speed",
            "10",
            "--svg",
            "x.svg",
        ],
        &["--svg", "--sim only"],
    );
}

#[test]
fn a_wing_held_by_its_friction_prints_no_phase_and_no_nan() {
    // Issue 21: on the chapter 8 rig (cam, Coulomb) a 0.5 deg gust leaves the wing stuck: the
    // plunge and pitch rows read `<floor -` (no phase for no motion), the peaks `- Hz`, no
    // NaN anywhere; the JSON has no phase (null), `plunge_resolved` false, no peak (null).
    let args = [
        "gust-response",
        "--sim",
        "--speed",
        "10",
        "--freqs",
        "2:4:1",
        "--amp-deg",
        "0.5",
        "--stiffness",
        "cam",
        "--damping",
        "coulomb",
    ];
    let out = flutterlab(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!text.contains("NaN"), "{text}");
    assert!(
        text.contains("peaks at - Hz (plunge), - Hz (pitch) (-: no response above the noise)"),
        "{text}"
    );
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| {
            [" 2.000", " 3.000", " 4.000"]
                .iter()
                .any(|f| l.starts_with(f))
        })
        .collect();
    assert_eq!(rows.len(), 3, "{text}");
    for row in rows {
        let c: Vec<&str> = row.split_whitespace().collect();
        assert!(c[2].starts_with('<') && c[3] == "-", "{row}");
        assert!(c[4].starts_with('<') && c[5] == "-", "{row}");
    }
    assert!(text.contains("+-"), "the fit's uncertainties: {text}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("did not move beyond its noise at 3 of 3"),
        "{err}"
    );
    let mut j = args.to_vec();
    j.push("--json");
    let out = flutterlab(&j);
    let raw = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(!raw.contains("NaN"), "{raw}");
    let v: Value = serde_json::from_str(&raw).expect("JSON");
    for p in v["points"].as_array().unwrap() {
        assert_eq!(p["plunge_phase_deg"], Value::Null, "{p}");
        assert_eq!(p["pitch_phase_deg"], Value::Null, "{p}");
        assert_eq!(p["plunge_resolved"], false, "{p}");
        assert!(p["plunge_floor_m_per_rad"].as_f64().unwrap() > 0.0, "{p}");
        assert_eq!(p["gust_lift_resolved"], true, "{p}");
    }
    assert_eq!(v["peak_plunge_frequency_hz"], Value::Null);
    let tf = &v["transfer_function"];
    assert_eq!(
        tf["used_frequencies_hz"],
        serde_json::json!([2.0, 3.0, 4.0])
    );
    assert_eq!(tf["stable"], true);
    for k in ["n1", "n0", "d1", "d0"] {
        assert!(tf["uncertainty"][k].as_f64().unwrap() > 0.0, "{k}");
    }
    // The quasi-steady gust lift has no lag to fit: refused, with the reason.
    j.extend(["--gust-model", "quasi-steady"]);
    let v: Value = serde_json::from_slice(&flutterlab(&j).stdout).expect("JSON");
    let tf = &v["transfer_function"];
    assert!(
        tf["refused"].as_str().unwrap().contains("no lag to fit"),
        "{tf}"
    );
    assert!(tf["advice"].as_str().unwrap().contains("eq87"), "{tf}");
    assert!(tf.get("fitted").is_none(), "{tf}");
}
