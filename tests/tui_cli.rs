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

#[test]
fn console_sweep_reads_its_plan_and_names_a_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let bad = dir.path().join("plan.toml");
    std::fs::write(
        &bad,
        "speeds = \"11:12:1\"\nkicks = [0.003]\n[decision]\nwatch_s = -1\n",
    )
    .unwrap();
    let out = flutterlab(&[
        "console",
        "--no-record",
        "--logs",
        logs.to_str().unwrap(),
        "--sweep",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("plan.toml") && err.contains("watch_s"),
        "{err}"
    );
    // A good plan: the console starts in the sweep with it.
    let good = dir.path().join("good.toml");
    std::fs::write(&good, "speeds = \"11:12:1\"\nkicks = [0.003, 0.008]\n").unwrap();
    let args = flutterlab::cli::console::ConsoleArgs {
        no_record: true,
        logs: logs.clone(),
        sweep: Some(Some(good)),
        ..Default::default()
    };
    let app = flutterlab::cli::console::build_app(&args).unwrap();
    assert!(app.state.sweep().is_some());
    let plan = app.sweep().unwrap().plan();
    assert_eq!(plan.speeds_m_s, vec![11.0, 12.0]);
    assert_eq!(plan.kicks.len(), 2);
}

#[test]
fn a_bad_update_free_key_is_refused_at_start_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let l = logs.to_str().unwrap();
    let out = flutterlab(&[
        "console",
        "--update-free",
        "damping.coulomb_f_d_n,inertia.i_a_kgm2",
        "--logs",
        l,
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--update-free") && err.contains("inertia.i_a_kgm2"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}
