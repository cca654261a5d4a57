//! `flutterlab gust-response --from RECORDING`: a recorded gust sweep rebuilt from its
//! `/gust_sweep` points (the transfer function fitted again) reports what the run itself did;
//! a recording without the topic is refused.

use serde_json::Value;
use std::process::{Command, Output};

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("flutterlab runs")
}

fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

#[test]
fn a_recorded_gust_sweep_is_rebuilt_as_it_ran() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("gust.mcap");
    let rec = rec.to_str().unwrap();
    let ran = json(&flutterlab(&[
        "gust-response",
        "--sim",
        "--speed",
        "10",
        "--freqs",
        "2.5:3.5:0.5",
        "--amp-deg",
        "1",
        "--json",
        "--out",
        rec,
    ]));
    let csv = dir.path().join("again.csv");
    let again = json(&flutterlab(&[
        "gust-response",
        "--from",
        rec,
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]));
    assert_eq!(again["source"], "recording");
    assert_eq!(again["speed_m_s"], ran["speed_m_s"]);
    assert_eq!(again["points"], ran["points"]);
    assert_eq!(again["transfer_function"], ran["transfer_function"]);
    assert!(again["transfer_function"]["fitted"]["n1"].is_f64());
    let mut k1: Vec<&String> = ran.as_object().unwrap().keys().collect();
    let mut k2: Vec<&String> = again.as_object().unwrap().keys().collect();
    k1.sort();
    k2.sort();
    assert_eq!(k1, k2, "the same fields as --sim");
    let text = std::fs::read_to_string(&csv).unwrap();
    // A header and a line a frequency (three: the fewest a transfer function is fitted to).
    assert_eq!(text.lines().count(), 4, "{text}");
    // --from takes its plan from the recording.
    let out = flutterlab(&["gust-response", "--from", rec, "--speed", "10"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_recording_without_a_gust_sweep_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("plain.mcap");
    let rec = rec.to_str().unwrap();
    let out = flutterlab(&["record", "--sim", "--duration", "0.5", "--out", rec]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = flutterlab(&["gust-response", "--from", rec]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("not a recorded gust sweep"), "{err}");
}
