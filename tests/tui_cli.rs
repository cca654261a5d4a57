//! The console's command line: bad input is reported before the screen opens (exit 2).

use std::process::Command;

fn flutterlab(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn a_bad_profile_is_reported_with_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let text = flutterlab::model::profile::NATA2_TOML.replace("m_w_kg = 4.03", "m_w_kg = -4.03");
    std::fs::write(&bad, text).unwrap();
    let logs = dir.path().join("logs");
    let out = flutterlab(&[
        "console",
        "--profile",
        bad.to_str().unwrap(),
        "--logs",
        logs.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:"), "{err}");
    assert!(err.contains("inertia.m_w_kg"), "{err}");
    // Nothing was drawn: no escape sequences on stdout.
    assert!(out.stdout.is_empty());
}

#[test]
fn a_missing_profile_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let out = flutterlab(&[
        "console",
        "--profile",
        "profiles/nope.toml",
        "--logs",
        logs.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("profiles/nope.toml: cannot read profile"),
        "{err}"
    );
}

#[test]
fn bad_options_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let l = logs.to_str().unwrap();
    let out = flutterlab(&["console", "--fps", "500", "--logs", l]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--fps 500"));
    let out = flutterlab(&["console", "--model", "warp", "--logs", l]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown aerodynamic model `warp`"));
    let out = flutterlab(&["console", "--replay", "missing.mcap", "--logs", l]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.mcap"));
}

#[test]
fn without_a_terminal_the_console_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let out = flutterlab(&["--logs-unused-check"]);
    assert_eq!(out.status.code(), Some(2), "unknown flags are refused");
    let out = flutterlab(&["console", "--no-record", "--logs", logs.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs a terminal"));
}
