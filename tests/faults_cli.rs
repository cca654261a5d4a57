//! Bad input and faults at the command line, as a user meets them: speeds outside the
//! tunnel's range, negative numbers that must reach their range check, output files that are
//! never replaced by a failing command, damaged recordings, `record` stopped by a signal,
//! a closed stdout.

mod record_support;

use flutterlab::model::Profile;
use flutterlab::record::{Recorder, Recording};
use record_support::Synth;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flutterlab"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn flutterlab(args: &[&str]) -> Output {
    bin()
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run flutterlab")
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit status 2 and a message on stderr holding every one of `words`.
fn assert_usage(o: &Output, words: &[&str]) {
    assert_eq!(o.status.code(), Some(2), "{}", text(o));
    let e = stderr(o);
    for w in words {
        assert!(e.contains(w), "`{w}` missing: {}", text(o));
    }
    assert!(!e.contains("panicked"), "{}", text(o));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn speeds_beyond_the_tunnel_range_are_refused_naming_the_argument() {
    let range = "limits.tunnel_speed_max_m_s";
    assert_usage(
        &flutterlab(&["simulate", "--speed", "1e25", "--h0", "0.01"]),
        &["--speed", "1e25", range],
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.mcap");
    assert_usage(
        &flutterlab(&[
            "record",
            "--sim",
            "--speed",
            "1e25",
            "--duration",
            "1",
            "--out",
            s(&out),
        ]),
        &["--speed", range],
    );
    assert!(!out.exists(), "nothing recorded");
    let link = dir.path().join("pty");
    let emulate = |extra: &[&str]| {
        let mut args = vec!["emulate", "--pty", "--link", s(&link), "--duration", "5"];
        args.extend_from_slice(extra);
        flutterlab(&args)
    };
    assert_usage(&emulate(&["--speed", "1e50"]), &["--speed", "1e50", range]);
    assert_usage(
        &emulate(&["--schedule", "0:speed=11;2:speed=60"]),
        &["--schedule", "item 2", "60", range],
    );
    // A 5 m kick, as `simulate` refuses h0 beyond the stops.
    assert_usage(
        &emulate(&["--schedule", "1:kick=5"]),
        &["--schedule", "kick=5", "plunge stops"],
    );
    assert_usage(
        &emulate(&["--schedule", "1:kick-pitch=2"]),
        &["--schedule", "kick-pitch=2", "pitch stops"],
    );
    assert!(!link.exists(), "no pty was served");
}

#[test]
fn negative_numbers_reach_their_range_checks() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.mcap");
    for args in [
        vec!["record", "--sim", "--duration", "-1", "--out", s(&out)],
        vec!["simulate", "--speed", "10", "--duration", "-1"],
        vec!["emulate", "--pty", "--duration", "-1"],
        vec!["emulate", "--pty", "--disconnect-for", "-2"],
    ] {
        let o = flutterlab(&args);
        let flag = args.iter().find(|a| a.starts_with("--d")).unwrap();
        assert_usage(&o, &[flag, "-"]);
        assert!(!stderr(&o).contains("unexpected argument"), "{}", text(&o));
    }
    assert_usage(
        &flutterlab(&[
            "record",
            "--sim",
            "--speed",
            "-3",
            "--duration",
            "1",
            "--out",
            s(&out),
        ]),
        &["--speed", "-3"],
    );
    assert_usage(
        &flutterlab(&["emulate", "--pty", "--drop-rate", "-0.5"]),
        &["drop-rate", "-0.5"],
    );
    // record --sim has simulate's duration cap.
    assert_usage(
        &flutterlab(&["record", "--sim", "--duration", "1e6", "--out", s(&out)]),
        &["--duration", "36000"],
    );
    assert!(!out.exists());
}

/// Runs `args` with stdout a pipe closed after its first line; the command must end quietly.
fn first_line_then_close(args: &[&str]) {
    let mut child = bin()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert!(!line.is_empty(), "{args:?} printed nothing");
    drop(out);
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert!(
        status.success() || status.signal() == Some(libc::SIGPIPE),
        "{args:?}: {status:?}\n{err}"
    );
    assert!(!err.contains("panicked"), "{args:?}: {err}");
}

#[test]
fn a_closed_stdout_ends_printing_commands_quietly() {
    first_line_then_close(&["flutter", "--table"]);
    first_line_then_close(&["flutter", "--table", "--json"]);
    first_line_then_close(&[
        "simulate",
        "--speed",
        "12",
        "--h0",
        "0.01",
        "--duration",
        "2",
        "--json",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let p = recording(dir.path(), "run.mcap", 2);
    first_line_then_close(&["info", s(&p)]);
    first_line_then_close(&["info", "--json", s(&p)]);
}

fn recording(dir: &Path, name: &str, seconds: usize) -> PathBuf {
    let path = dir.join(name);
    let profile = Profile::nata2();
    let mut rec = Recorder::create(&path, &profile, "test synth").unwrap();
    for s in Synth::new(&profile).take(seconds * 1000) {
        rec.write_sample(&s).unwrap();
    }
    rec.finish().unwrap();
    path
}

/// Files in `dir` other than `keep`: temporary files left behind.
fn others(dir: &Path, keep: &[&Path]) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !keep.contains(&p.as_path()))
        .collect()
}

#[test]
fn record_never_replaces_a_file_when_it_fails_nor_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let existing = recording(dir.path(), "existing.mcap", 1);
    let before = std::fs::read(&existing).unwrap();
    // Without --force: refused, naming the file and --force.
    let o = flutterlab(&["record", "--sim", "--duration", "1", "--out", s(&existing)]);
    assert_usage(&o, &["existing.mcap", "exists", "--force"]);
    assert_eq!(std::fs::read(&existing).unwrap(), before);
    // A source that does not open: nothing is replaced, even with --force.
    let o = flutterlab(&[
        "record",
        "--rig",
        "/dev/null",
        "--duration",
        "5",
        "--out",
        s(&existing),
        "--force",
    ]);
    assert_usage(&o, &["/dev/null"]);
    assert_eq!(std::fs::read(&existing).unwrap(), before);
    assert_eq!(others(dir.path(), &[&existing]), Vec::<PathBuf>::new());
    // With --force a run that succeeds replaces it, leaving no temporary file.
    let o = flutterlab(&[
        "record",
        "--sim",
        "--duration",
        "2",
        "--speed",
        "12",
        "--out",
        s(&existing),
        "--force",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert_ne!(std::fs::read(&existing).unwrap(), before);
    assert_eq!(Recording::open(&existing).unwrap().sample_count(), 2000);
    assert_eq!(others(dir.path(), &[&existing]), Vec::<PathBuf>::new());
    // A directory that does not exist is named, and not created.
    let o = flutterlab(&[
        "record",
        "--sim",
        "--duration",
        "1",
        "--out",
        "/no/such/dir/x.mcap",
    ]);
    assert_usage(&o, &["/no/such/dir", "does not exist"]);
    assert!(!Path::new("/no/such/dir").exists());
}

#[test]
fn recover_never_replaces_a_file_without_force_and_fails_when_it_recovers_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let input = recording(dir.path(), "in.mcap", 2);
    let out = dir.path().join("out.mcap");
    std::fs::write(&out, b"precious").unwrap();
    let o = flutterlab(&["recover", s(&input), "--out", s(&out)]);
    assert_usage(&o, &["out.mcap", "exists", "--force"]);
    assert_eq!(std::fs::read(&out).unwrap(), b"precious");
    let o = flutterlab(&["recover", s(&input), "--out", s(&out), "--force", "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(Recording::open(&out).unwrap().sample_count(), 2000);
    assert_eq!(others(dir.path(), &[&input, &out]), Vec::<PathBuf>::new());
    // The default output exists after the first run: refused the second time.
    let o = flutterlab(&["recover", s(&input)]);
    assert!(o.status.success(), "{}", text(&o));
    let o = flutterlab(&["recover", s(&input)]);
    assert_usage(&o, &["in.recovered.mcap", "--force"]);
    // Nothing to recover (cut inside the first chunk): non-zero, no output, the old file kept.
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &std::fs::read(&input).unwrap()[..200]).unwrap();
    let o = flutterlab(&["recover", s(&cut), "--out", s(&out), "--force"]);
    assert_ne!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        stderr(&o).contains("nothing could be recovered"),
        "{}",
        text(&o)
    );
    assert_eq!(Recording::open(&out).unwrap().sample_count(), 2000);
    let fresh = dir.path().join("fresh.mcap");
    let o = flutterlab(&["recover", s(&cut), "--out", s(&fresh)]);
    assert_ne!(o.status.code(), Some(0), "{}", text(&o));
    assert!(!fresh.exists());
}

#[test]
fn info_refuses_a_damaged_file_suggesting_recover_and_recover_says_what_it_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let good = recording(dir.path(), "good.mcap", 20);
    let mut bytes = std::fs::read(&good).unwrap();
    let from = bytes.len() / 2 - (32 << 10);
    bytes[from..from + (64 << 10)].fill(0);
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let o = flutterlab(&["info", s(&bad)]);
    assert_usage(&o, &["bad.mcap", "damaged at byte", "flutterlab recover"]);
    let out = dir.path().join("bad.recovered.mcap");
    let o = flutterlab(&["recover", s(&bad)]);
    assert!(o.status.success(), "{}", text(&o));
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(t.contains("skipped bytes"), "{t}");
    let n = Recording::open(&out).unwrap().sample_count();
    assert!(n >= 17_000, "recovered {n} of 20000 samples");
}

/// `record --sim` for a long run, stopped by `sig` once it has written something.
fn record_stopped_by(
    sig: libc::c_int,
) -> (std::process::ExitStatus, String, PathBuf, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sig.mcap");
    let child = bin()
        .args([
            "record",
            "--sim",
            "--speed",
            "12",
            "--duration",
            "36000",
            "--json",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait (without a time limit on the outcome) until a few chunks are on disk.
    while std::fs::metadata(&out).map_or(0, |m| m.len()) < 100_000 {
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: a signal to the child this test spawned.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
    let o = child.wait_with_output().unwrap();
    (o.status, text(&o), out, dir)
}

#[test]
fn record_closes_its_file_properly_on_sigint_and_sigterm() {
    for (sig, name) in [(libc::SIGINT, "SIGINT"), (libc::SIGTERM, "SIGTERM")] {
        let (status, t, out, _dir) = record_stopped_by(sig);
        assert_eq!(status.code(), Some(128 + sig), "{t}");
        assert!(t.contains(name) && t.contains("complete"), "{t}");
        let rec = Recording::open(&out).unwrap_or_else(|e| panic!("{name}: {e}\n{t}"));
        assert!(rec.truncation().is_none());
        let n = rec.sample_count();
        assert!(n > 1000, "{n}");
        assert_eq!(rec.read_samples().unwrap().len() as u64, n);
        assert!(!rec.analysis().is_empty());
        let stdout = t
            .split("stdout:\n")
            .nth(1)
            .unwrap()
            .split("\nstderr:")
            .next()
            .unwrap();
        let v: serde_json::Value = serde_json::from_str(stdout).unwrap();
        assert_eq!(v["interrupted_by"], name);
        assert_eq!(v["samples"].as_u64(), Some(n));
    }
}

#[test]
fn record_rig_closes_its_file_properly_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig-pty");
    let mut emulator = bin()
        .args([
            "emulate",
            "--pty",
            "--duration",
            "60",
            "--speed",
            "10",
            "--link",
        ])
        .arg(&link)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(emulator.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let out = dir.path().join("rig.mcap");
    let child = bin()
        .args([
            "record",
            "--rig",
            line.trim(),
            "--duration",
            "600",
            "--json",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A chunk closes every second: wait for the second one.
    while std::fs::metadata(&out).map_or(0, |m| m.len()) < 60_000 {
        std::thread::sleep(Duration::from_millis(50));
    }
    // SAFETY: signals to the children this test spawned.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let o = child.wait_with_output().unwrap();
    unsafe { libc::kill(emulator.id() as i32, libc::SIGTERM) };
    let _ = emulator.wait();
    assert_eq!(o.status.code(), Some(128 + libc::SIGTERM), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["interrupted_by"], "SIGTERM");
    let rec = Recording::open(&out).unwrap();
    assert!(rec.truncation().is_none());
    assert_eq!(rec.sample_count(), v["samples"].as_u64().unwrap());
    assert!(rec.sample_count() > 1000);
}
