//! The command line's common runner (issue 22), table-driven over the commands: the inputs a
//! user names (regular files only, bounded, a byte-order mark accepted), the outputs (reserved
//! before the work, `--force` on regular files only, never over an input, nothing cut left
//! behind), the time and count arguments bounded at parse time, long runs asking first, and
//! SIGINT, SIGTERM, SIGHUP ending a long command the same way.

use flutterlab::record::Recording;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flutterlab"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn run(args: &[&str]) -> Output {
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

/// Exit `status`, no panic, and stderr holding every one of `words`.
fn fails(o: &Output, status: i32, words: &[&str]) {
    assert_eq!(o.status.code(), Some(status), "{}", text(o));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!e.contains("panicked"), "{}", text(o));
    for w in words {
        assert!(e.contains(w), "`{w}` missing: {}", text(o));
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn mkfifo(p: &Path) {
    let c = CString::new(s(p)).unwrap();
    // SAFETY: a NUL-terminated path; mkfifo only creates the node.
    assert_eq!(
        unsafe { libc::mkfifo(c.as_ptr(), 0o644) },
        0,
        "mkfifo {p:?}"
    );
}

/// Every file a user names is read from a regular file only: `/dev/zero` behind a symlink and
/// a FIFO are refused by what they are (before: 5-10 GB read in seconds, or a wait forever).
#[test]
fn devices_and_fifos_are_refused_as_inputs_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let zero = dir.path().join("zero.toml");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let fifo = dir.path().join("fifo.toml");
    mkfifo(&fifo);
    for (input, what) in [(&zero, "a character device"), (&fifo, "a FIFO")] {
        let gust = format!("csv:{}", s(input));
        let cases: Vec<(Vec<&str>, &str)> = vec![
            (vec!["flutter", "--profile", s(input)], "--profile"),
            (
                vec![
                    "simulate",
                    "--speed",
                    "12",
                    "--duration",
                    "1",
                    "--gust",
                    &gust,
                ],
                "--gust csv",
            ),
            (vec!["sweep", "--sim", "--plan", s(input)], "--plan"),
        ];
        for (args, flag) in cases {
            fails(
                &run(&args),
                2,
                &[s(input), flag, what, "not a regular file"],
            );
        }
    }
    // identify's CSV directory: the step's file is refused, the others read.
    let csv = dir.path().join("csv");
    std::fs::create_dir(&csv).unwrap();
    std::os::unix::fs::symlink("/dev/zero", csv.join("pitch_decay.csv")).unwrap();
    mkfifo(&csv.join("plunge_decay.csv"));
    let o = run(&["identify", "--csv", s(&csv), "--plunge-mass-kg", "10"]);
    fails(&o, 1, &[]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("pitch_decay.csv: --csv: is a character device"),
        "{}",
        text(&o)
    );
    assert!(
        out.contains("plunge_decay.csv: --csv: is a FIFO"),
        "{}",
        text(&o)
    );
}

/// A profile beyond its size limit is refused with the limit, before parsing.
#[test]
fn inputs_are_bounded_in_size_with_the_limit_said() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.toml");
    let mut t =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("profiles/nata2.toml"))
            .unwrap();
    t.push_str(&"#".repeat(1 << 20));
    std::fs::write(&big, t).unwrap();
    fails(
        &run(&["flutter", "--profile", s(&big)]),
        2,
        &["big.toml", "--profile", "larger than the 1 MiB accepted"],
    );
}

/// A spreadsheet's byte-order mark before the header is accepted (before: "the header ... has
/// no column `t_s`", the mark invisible).
#[test]
fn a_byte_order_mark_before_a_csv_header_is_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let g = dir.path().join("gust.csv");
    let mut body = String::from("\u{feff}t_s,alpha_g_rad\n");
    for i in 0..=100 {
        let t = i as f64 * 0.01;
        body.push_str(&format!("{t},{}\n", 0.01 * (t * 10.0).sin()));
    }
    std::fs::write(&g, body).unwrap();
    let gust = format!("csv:{}", s(&g));
    let o = run(&[
        "simulate",
        "--speed",
        "12",
        "--duration",
        "2",
        "--gust",
        &gust,
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

/// `--force` replaces a regular file only: a device, a FIFO and a symlink are refused, and
/// stay what they were (before: exit 0, the path made a regular file).
#[test]
fn force_never_replaces_a_device_a_fifo_or_a_symlink() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("myfifo");
    mkfifo(&fifo);
    let target = dir.path().join("target.txt");
    std::fs::write(&target, "keep").unwrap();
    let link = dir.path().join("mylink");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    for (out, what) in [
        (Path::new("/dev/null"), "a character device"),
        (fifo.as_path(), "a FIFO"),
        (link.as_path(), "a symbolic link"),
    ] {
        let cases: Vec<Vec<&str>> = vec![
            vec![
                "record",
                "--sim",
                "--speed",
                "12",
                "--duration",
                "1",
                "--out",
                s(out),
                "--force",
            ],
            vec!["identify", "--sim", "--out", s(out), "--force"],
            vec![
                "simulate",
                "--speed",
                "12",
                "--duration",
                "1",
                "--csv",
                s(out),
                "--force",
            ],
        ];
        for args in cases {
            fails(&run(&args), 2, &[s(out), what, "regular file only"]);
        }
    }
    let ft = std::fs::symlink_metadata(&fifo).unwrap().file_type();
    assert!(std::os::unix::fs::FileTypeExt::is_fifo(&ft));
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
}

/// `simulate --csv` had no `--force` and overwrote anything, its own profile included.
#[test]
fn simulate_csv_never_overwrites_a_file_nor_the_profile_it_reads() {
    let dir = tempfile::tempdir().unwrap();
    let prof = dir.path().join("myprof.toml");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("profiles/nata2.toml"),
        &prof,
    )
    .unwrap();
    let before = std::fs::read(&prof).unwrap();
    let base = [
        "simulate",
        "--profile",
        s(&prof),
        "--speed",
        "13",
        "--duration",
        "1",
        "--csv",
        s(&prof),
    ];
    fails(&run(&base), 2, &["--csv", "--profile", "never overwritten"]);
    let mut forced = base.to_vec();
    forced.push("--force");
    fails(
        &run(&forced),
        2,
        &["--csv", "--profile", "never overwritten"],
    );
    assert_eq!(std::fs::read(&prof).unwrap(), before);
    // An existing regular file is replaced with --force, whole.
    let other = dir.path().join("old.csv");
    std::fs::write(&other, "old").unwrap();
    let o = run(&[
        "simulate",
        "--speed",
        "13",
        "--duration",
        "1",
        "--csv",
        s(&other),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(std::fs::read_to_string(&other).unwrap().starts_with("t_s,"));
}

/// `emulate --link FILE` replaced a regular file with its symlink and removed it on exit.
#[test]
fn emulate_never_takes_a_regular_file_for_its_link() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("notes.txt");
    std::fs::write(&f, "mine").unwrap();
    fails(
        &run(&["emulate", "--pty", "--link", s(&f), "--duration", "1"]),
        2,
        &["--link", "not a symlink"],
    );
    assert_eq!(std::fs::read_to_string(&f).unwrap(), "mine");
}

/// Two outputs on one path are refused before the work (before: the whole sweep ran, then
/// it failed).
#[test]
fn two_outputs_on_one_path_are_refused_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let x = dir.path().join("X");
    let o = run(&[
        "sweep",
        "--sim",
        "--out",
        s(&x),
        "--csv",
        s(&x),
        "--svg",
        s(&x),
    ]);
    fails(&o, 2, &["name the same file"]);
    assert!(!x.exists());
    let o = run(&["sniffer-cal", "--sim", "--out", s(&x), "--csv", s(&x)]);
    fails(&o, 2, &["--csv and --out name the same file"]);
}

/// The durations that panicked ("cannot convert float seconds to Duration", exit 101) and
/// the counts that aborted on a 26 GB allocation are bounded at parse time, the flag named.
#[test]
fn huge_durations_and_counts_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pd.mcap");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["emulate", "--pty", "--duration", "1e308"],
            "--duration",
        ),
        (
            vec!["emulate", "--pty", "--disconnect-after", "1e308"],
            "--disconnect-after",
        ),
        (
            vec!["emulate", "--pty", "--disconnect-for", "1e308"],
            "--disconnect-for",
        ),
        (
            vec![
                "record",
                "--rig",
                "/dev/null",
                "--duration",
                "1e308",
                "--out",
                s(&out),
            ],
            "--duration",
        ),
        (
            vec![
                "gust-response",
                "--predict",
                "--speed",
                "10",
                "--method",
                "simulation",
                "--freqs",
                "3:3:1",
                "--cycles",
                "10000000",
            ],
            "--cycles",
        ),
        (
            vec![
                "gust-response",
                "--predict",
                "--speed",
                "10",
                "--method",
                "simulation",
                "--freqs",
                "3:3:1",
                "--settle",
                "1e308",
            ],
            "--settle",
        ),
        (
            vec![
                "gust-response",
                "--sim",
                "--speed",
                "10",
                "--window-cycles",
                "100000",
            ],
            "--window-cycles",
        ),
        (
            vec![
                "gust-response",
                "--sim",
                "--speed",
                "10",
                "--freqs",
                "0.001:0.001:1",
            ],
            "--time-limit",
        ),
        (
            vec![
                "gust-response",
                "--predict",
                "--speed",
                "10",
                "--freqs",
                "1:1e308:1e307",
            ],
            "--freqs",
        ),
        (
            vec!["sniffer-cal", "--sim", "--window", "1e308"],
            "--window",
        ),
        (vec!["sniffer-cal", "--sim", "--window", "1e-9"], "--window"),
        (vec!["sniffer-cal", "--sim", "--flow", "1e308"], "--flow"),
        (
            vec!["identify", "--sim", "--plunge-mass-kg", "1e308"],
            "--plunge-mass-kg",
        ),
    ];
    for (args, flag) in cases {
        let o = run(&args);
        fails(&o, 2, &[flag]);
        // Huge values are said short, not as 300 digits.
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!e.contains("0000000000000"), "{}", text(&o));
    }
    assert!(!out.exists(), "no 0-sample file");
}

/// A plan that would run longer than an hour prints its estimate and needs `--yes`; on a
/// closed stdin it is refused (before: 790,000 runs started silently).
#[test]
fn a_run_longer_than_an_hour_asks_first() {
    let o = run(&[
        "predict",
        "--speeds",
        "0.1:50:0.05",
        "--starts",
        "0.0001:0.079:0.0001",
        "--duration",
        "36000",
    ]);
    fails(&o, 2, &["estimated", " h", "--yes"]);
    // The rig sweep: refused before the port is opened.
    let o = run(&[
        "sweep",
        "--rig",
        "/nonexistent/port",
        "--speeds",
        "5:40:0.18",
        "--time-limit",
        "3600",
    ]);
    fails(&o, 2, &["sweep --rig", "points", "estimated", "--yes"]);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("/nonexistent/port: "));
}

/// Negative values reach their range check (before: "unexpected argument '-5' found").
#[test]
fn negative_grids_and_lists_reach_their_checks() {
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["predict", "--speeds", "-5:10:1"], "--speeds"),
        (vec!["predict", "--starts", "-0.01:0.01:0.005"], "--starts"),
        (
            vec![
                "gust-response",
                "--predict",
                "--speed",
                "10",
                "--freqs",
                "-1:5:1",
            ],
            "--freqs",
        ),
        (vec!["sniffer-cal", "--sim", "--speeds", "-5"], "--speeds"),
        (
            vec!["emulate", "--pty", "--schedule", "-1:speed=10"],
            "--schedule",
        ),
        (vec!["flutter", "--speeds", "-1:10:1"], "--speeds"),
    ];
    for (args, flag) in cases {
        let o = run(&args);
        fails(&o, 2, &[flag]);
        assert!(
            !String::from_utf8_lossy(&o.stderr).contains("unexpected argument"),
            "{}",
            text(&o)
        );
    }
}

/// On a full filesystem a recording's failed write is an error with exit 1 and the reason,
/// and a text output leaves no 0-byte or cut file (before: exit 0 and an INCOMPLETE recording,
/// or a 0-byte file making the rerun fail with "file exists"). Needs a small tmpfs (root);
/// said and skipped otherwise.
#[test]
fn a_full_disk_is_an_error_and_leaves_no_cut_text_file() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full");
    std::fs::create_dir(&full).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&full)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("skipped: no tmpfs (not root)");
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _guard = Unmount(full.clone());
    let rec = full.join("F.mcap");
    let o = run(&["identify", "--sim", "--record", s(&rec)]);
    fails(&o, 1, &["F.mcap", "No space left", "recover"]);
    std::fs::remove_file(&rec).unwrap();
    let o = run(&[
        "sweep",
        "--sim",
        "--speeds",
        "11,13",
        "--kicks",
        "0.006",
        "--out",
        s(&rec),
    ]);
    fails(&o, 1, &["F.mcap", "No space left"]);
    std::fs::remove_file(&rec).unwrap();
    // Fill it, then write text outputs.
    std::fs::write(full.join("pad"), vec![0u8; 60 * 1024]).unwrap();
    let csv = full.join("s.csv");
    fails(
        &run(&[
            "simulate",
            "--speed",
            "12",
            "--duration",
            "5",
            "--csv",
            s(&csv),
        ]),
        1,
        &["s.csv", "No space left"],
    );
    assert!(!csv.exists(), "no cut CSV left");
    let (c, g) = (full.join("p.csv"), full.join("p.svg"));
    fails(
        &run(&[
            "sweep",
            "--sim",
            "--speeds",
            "11,13",
            "--kicks",
            "0.006",
            "--csv",
            s(&c),
            "--svg",
            s(&g),
        ]),
        1,
        &["No space left"],
    );
    assert!(!c.exists() && !g.exists(), "no 0-byte file left");
    let names: Vec<_> = std::fs::read_dir(&full)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("pad")]);
}

/// A long command stopped by `sig` once its recording has something in it.
fn stopped_sweep(sig: i32, out: &Path, force: bool) -> Output {
    let mut c = bin();
    c.args([
        "sweep",
        "--sim",
        "--speeds",
        "9:15:0.25",
        "--kicks",
        "0.003,0.008",
        "--out",
        s(out),
    ]);
    if force {
        c.arg("--force");
    }
    let child = c
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A replacement is written beside the old file: wait for either to grow.
    let dir = out.parent().unwrap().to_path_buf();
    let size = || -> u64 {
        std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .map(|e| e.metadata().map_or(0, |m| m.len()))
            .sum::<u64>()
            + if force {
                0
            } else {
                std::fs::metadata(out).map_or(0, |m| m.len())
            }
    };
    while size() < 200_000 {
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: a signal to the child this test spawned.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
    child.wait_with_output().unwrap()
}

/// SIGINT, SIGTERM and SIGHUP end a sweep the same way: exit 128+n, one line on stderr saying
/// what was kept, the recording closed and complete (before: no message and an INCOMPLETE
/// recording; with --force a 15 MB `.old.mcap.tmp-NNNN` left behind).
#[test]
fn stop_signals_end_a_sweep_with_its_recording_complete() {
    let dir = tempfile::tempdir().unwrap();
    for (sig, name) in [
        (libc::SIGINT, "SIGINT"),
        (libc::SIGTERM, "SIGTERM"),
        (libc::SIGHUP, "SIGHUP"),
    ] {
        let out = dir.path().join(format!("{name}.mcap"));
        let o = stopped_sweep(sig, &out, false);
        fails(&o, 128 + sig, &[name, "closed and complete"]);
        let lines: Vec<_> = String::from_utf8_lossy(&o.stderr)
            .lines()
            .filter(|l| l.contains(name))
            .map(str::to_string)
            .collect();
        assert_eq!(lines.len(), 1, "{}", text(&o));
        let rec = Recording::open(&out).unwrap_or_else(|e| panic!("{name}: {e}\n{}", text(&o)));
        assert!(rec.truncation().is_none());
        assert!(rec.sample_count() > 1000);
    }
    // Replacing an old file: the new one is put in place, no temporary file stays.
    let old = dir.path().join("old.mcap");
    std::fs::write(&old, "old").unwrap();
    let o = stopped_sweep(libc::SIGINT, &old, true);
    fails(&o, 130, &["SIGINT"]);
    assert!(Recording::open(&old).is_ok(), "{}", text(&o));
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// `record` handled SIGINT and SIGTERM but SIGHUP left an INCOMPLETE file.
#[test]
fn record_closes_its_file_on_sighup_too() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hup.mcap");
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
    while std::fs::metadata(&out).map_or(0, |m| m.len()) < 100_000 {
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: a signal to the child this test spawned.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGHUP) }, 0);
    let o = child.wait_with_output().unwrap();
    fails(&o, 128 + libc::SIGHUP, &["SIGHUP", "complete"]);
    let rec = Recording::open(&out).unwrap();
    assert!(rec.truncation().is_none());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["interrupted_by"], "SIGHUP");
}

/// Runs `args` with stdin closed; a run that has not ended after `guard_s` is killed and fails
/// the test (a hang guard, not a measure of speed).
fn run_guarded(args: &[&str], guard_s: u64) -> Output {
    let mut child = bin()
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run flutterlab");
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(guard_s) {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!(
                "{args:?} still running after {guard_s} s (hung)\n{}",
                text(&o)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// Recordings are inputs like any other: `info`, `recover`, `console --replay` and the
/// `--from` of `identify`, `sweep`, `gust-response` refuse a FIFO and a symlink to /dev/zero
/// by what they are, naming the flag (before: `info FIFO` waited forever, `info zero.mcap`
/// read /dev/zero without end).
#[test]
fn recordings_as_inputs_are_regular_files_only() {
    let dir = tempfile::tempdir().unwrap();
    let zero = dir.path().join("zero.mcap");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let fifo = dir.path().join("fifo.mcap");
    mkfifo(&fifo);
    let recovered = dir.path().join("r.mcap");
    for (input, what) in [(&zero, "a character device"), (&fifo, "a FIFO")] {
        let cases: Vec<(Vec<&str>, &str)> = vec![
            (vec!["info", s(input)], "FILE"),
            (vec!["info", "--json", s(input)], "FILE"),
            (vec!["recover", s(input), "--out", s(&recovered)], "FILE"),
            (vec!["console", "--replay", s(input)], "--replay"),
            (vec!["identify", "--from", s(input)], "--from"),
            (vec!["sweep", "--from", s(input)], "--from"),
            (vec!["gust-response", "--from", s(input)], "--from"),
        ];
        for (args, flag) in cases {
            let o = run_guarded(&args, 60);
            fails(
                &o,
                2,
                &[s(input), &format!("{flag}:"), what, "not a regular file"],
            );
        }
    }
    assert!(!dir.path().join("r.mcap").exists());
}

/// `args` (its output `out` last, `--force` added when `force`) stopped by `sig` once its
/// recording holds `min_bytes`; a run that ends first fails the test, with its output.
fn stopped_run(args: &[&str], sig: i32, out: &Path, force: bool, min_bytes: u64) -> Output {
    let mut c = bin();
    c.args(args).arg(out);
    if force {
        c.arg("--force");
    }
    let mut child = c
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let dir = out.parent().unwrap().to_path_buf();
    let size = || -> u64 {
        std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .map(|e| e.metadata().map_or(0, |m| m.len()))
            .sum::<u64>()
            + if force {
                0
            } else {
                std::fs::metadata(out).map_or(0, |m| m.len())
            }
    };
    while size() < min_bytes {
        if child.try_wait().unwrap().is_some() {
            let o = child.wait_with_output().unwrap();
            panic!("{args:?} ended before the signal\n{}", text(&o));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: a signal to the child this test spawned.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
    child.wait_with_output().unwrap()
}

/// SIGINT, SIGTERM and SIGHUP end `gust-response --sim`, `sniffer-cal --sim` and `identify
/// --sim` as they end a sweep: exit 128+n, one stderr line naming the signal and the file
/// kept, the recording complete (`flutterlab info` says so), no temporary file left with
/// `--force` (before: the line said "the recording is closed and complete" without the file).
#[test]
fn stop_signals_end_every_recording_command_the_same_way() {
    let commands: [(&str, Vec<&str>, u64); 3] = [
        (
            "gust",
            vec![
                "gust-response",
                "--sim",
                "--speed",
                "12",
                "--freqs",
                "0.5:8:0.25",
                "--out",
            ],
            50_000,
        ),
        ("sniffer", vec!["sniffer-cal", "--sim", "--record"], 50_000),
        ("identify", vec!["identify", "--sim", "--record"], 50_000),
    ];
    for (name, args, min) in &commands {
        let dir = tempfile::tempdir().unwrap();
        for (sig, sig_name) in [
            (libc::SIGINT, "SIGINT"),
            (libc::SIGTERM, "SIGTERM"),
            (libc::SIGHUP, "SIGHUP"),
        ] {
            for force in [false, true] {
                let out = dir.path().join(format!("{name}-{sig_name}-{force}.mcap"));
                if force {
                    std::fs::write(&out, "old").unwrap();
                }
                let o = stopped_run(args, sig, &out, force, *min);
                fails(&o, 128 + sig, &[sig_name, "closed and complete", s(&out)]);
                let lines: Vec<_> = String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .filter(|l| l.contains(sig_name))
                    .map(str::to_string)
                    .collect();
                assert_eq!(lines.len(), 1, "{name}: {}", text(&o));
                assert!(lines[0].contains(s(&out)), "{name}: {}", text(&o));
                let rec = Recording::open(&out)
                    .unwrap_or_else(|e| panic!("{name} {sig_name}: {e}\n{}", text(&o)));
                assert!(rec.truncation().is_none());
                let info = run(&["info", s(&out)]);
                assert_eq!(info.status.code(), Some(0), "{}", text(&info));
                let shown = String::from_utf8_lossy(&info.stdout).to_lowercase();
                assert!(!shown.contains("incomplete"), "{}", text(&info));
                let left: Vec<_> = std::fs::read_dir(dir.path())
                    .unwrap()
                    .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                    .filter(|n| n.contains(".tmp-"))
                    .collect();
                assert!(left.is_empty(), "{name}: {left:?}");
            }
        }
    }
}

/// An emulator on a pty (`emulate --pty --link L extra`), killed when dropped.
struct PtyRig {
    child: std::process::Child,
    link: String,
}

impl PtyRig {
    fn start(name: &str, extra: &[&str]) -> PtyRig {
        use std::io::{BufRead, BufReader};
        let link =
            std::env::temp_dir().join(format!("flutterlab-runner-{name}-{}", std::process::id()));
        let mut child = bin()
            .args(["emulate", "--pty", "--duration", "300", "--link"])
            .arg(&link)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn the emulator");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        PtyRig {
            child,
            link: line.trim().to_string(),
        }
    }
}

impl Drop for PtyRig {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `sweep --rig` on a rig that goes silent (`--disconnect-after 4 --disconnect-for 100`) ends
/// on its `--time-limit` of silence, and a guided sweep on a closed stdin ends when it waits
/// for the operator: exit 1, the reason said, the recording closed and complete and named
/// (the run: 11,13 m/s, --watch 5, --time-limit 20 against a disconnect after 14 s;
/// here shorter). A run still going after 120 s fails the test (a hang guard, not a timing).
#[test]
fn a_rig_sweep_ends_on_silence_and_on_the_end_of_stdin_with_its_recording_closed() {
    let dir = tempfile::tempdir().unwrap();
    let silent = PtyRig::start(
        "silent",
        &["--disconnect-after", "4", "--disconnect-for", "100"],
    );
    let out = dir.path().join("silent.mcap");
    let o = run_guarded(
        &[
            "sweep",
            "--rig",
            &silent.link,
            "--speeds",
            "11,13",
            "--kicks",
            "0.006",
            "--watch",
            "2",
            "--time-limit",
            "5",
            "--out",
            s(&out),
        ],
        120,
    );
    fails(
        &o,
        1,
        &[
            "no sample from the rig for 5 s of wall time (--time-limit)",
            "closed and complete",
            s(&out),
        ],
    );
    let rec = Recording::open(&out).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
    assert!(rec.truncation().is_none());
    assert!(rec.sample_count() > 100, "{}", text(&o));
    drop(silent);

    let guided = PtyRig::start("guided", &["--no-remote"]);
    let out = dir.path().join("guided.mcap");
    let o = run_guarded(
        &[
            "sweep",
            "--rig",
            &guided.link,
            "--speeds",
            "11,13",
            "--kicks",
            "0.006",
            "--watch",
            "2",
            "--time-limit",
            "5",
            "--out",
            s(&out),
        ],
        120,
    );
    fails(
        &o,
        1,
        &[
            "stdin ended while waiting for the operator",
            "closed and complete",
            s(&out),
        ],
    );
    assert!(Recording::open(&out).is_ok(), "{}", text(&o));
}
