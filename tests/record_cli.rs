//! `flutterlab info`, `recover` and `record --sim` as a user runs them; the Python `mcap`
//! reader as an independent check; a recorder killed with SIGKILL.

mod record_support;

use flutterlab::model::Profile;
use flutterlab::record::{Event, Recorder, Recording};
use record_support::Synth;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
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

/// 3 s at 1 kHz with two markers.
fn small_recording(dir: &Path) -> PathBuf {
    let path = dir.join("run.mcap");
    let profile = Profile::nata2();
    let mut rec = Recorder::create(&path, &profile, "test synth").unwrap();
    for s in Synth::new(&profile).take(3000) {
        rec.write_sample(&s).unwrap();
        if s.t_s == 0.5 {
            rec.write_event(
                s.t_s,
                &Event::Marker {
                    note: "LCO onset".into(),
                },
            )
            .unwrap();
        }
        if s.t_s == 2.25 {
            rec.write_event(
                s.t_s,
                &Event::Marker {
                    note: "speed up".into(),
                },
            )
            .unwrap();
        }
    }
    rec.finish().unwrap();
    path
}

/// Starts `flutterlab emulate --pty --link LINK ARGS...` and waits for the line that says it
/// serves; returns the process and that line (the pty's path).
fn emulator(link: &Path, args: &[&str]) -> (std::process::Child, String) {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let mut e = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(["emulate", "--pty"])
        .args(args)
        .arg("--link")
        .arg(link)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(e.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    (e, line.trim().to_string())
}

#[test]
fn info_shows_channels_topics_duration_rate_markers_and_profile() {
    let dir = tempfile::tempdir().unwrap();
    let path = small_recording(dir.path());
    let p = path.to_str().unwrap();
    let o = flutterlab(&["info", p]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    for want in [
        "complete",
        "NATA II (Table 3)",
        "test synth",
        "3000 over 2.999 s",
        "1000.000 Hz measured, 1000 Hz nominal",
        "/samples",
        "/events",
        "/profile",
        "plunge",
        "balance_fy",
        "sniffer",
        "0.500 s  LCO onset",
        "2.250 s  speed up",
    ] {
        assert!(out.contains(want), "missing `{want}` in:\n{out}");
    }
    let o = flutterlab(&["info", p, "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["samples"], 3000);
    assert_eq!(v["complete"], true);
    assert_eq!(v["profile_name"], "NATA II (Table 3)");
    assert_eq!(
        v["channels"].as_array().unwrap().len(),
        9,
        "eight channels and the flap"
    );
    assert_eq!(v["channels"][1]["name"], "pitch");
    assert_eq!(v["channels"][1]["unit"], "rad");
    assert_eq!(v["markers"][0]["note"], "LCO onset");
    assert_eq!(v["markers"][1]["t_s"], 2.25);
    let topics = v["topics"].as_array().unwrap();
    let samples = topics.iter().find(|t| t["topic"] == "/samples").unwrap();
    // One CDR message a sample.
    assert_eq!(samples["schema"], "flutterlab_msgs/msg/Sample");
    assert_eq!(samples["messages"], 3000, "{samples}");
    assert!((v["duration_s"].as_f64().unwrap() - 2.999).abs() < 1e-12);
}

#[test]
fn info_and_recover_on_bad_or_cut_files() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"definitely not mcap").unwrap();
    let o = flutterlab(&["info", junk.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("junk.mcap") && err.contains("not an MCAP file"),
        "{err}"
    );

    // A recording cut in the middle: info says incomplete, recover makes it whole.
    let path = small_recording(dir.path());
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let o = flutterlab(&["info", cut.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("INCOMPLETE") && out.contains("flutterlab recover"),
        "{out}"
    );

    let o = flutterlab(&["recover", cut.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fixed = dir.path().join("cut.recovered.mcap");
    assert_eq!(v["output"], fixed.to_str().unwrap());
    assert_eq!(v["input_was_complete"], false);
    let n = v["samples_recovered"].as_u64().unwrap();
    assert!((1000..3000).contains(&n), "{v}");
    assert!(v["bytes_dropped"].as_u64().unwrap() > 0);
    let rec = Recording::open(&fixed).unwrap();
    assert_eq!(rec.sample_count(), n);

    let other = dir.path().join("elsewhere.mcap");
    let o = flutterlab(&[
        "recover",
        cut.to_str().unwrap(),
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("recovered") && out.contains("elsewhere.mcap"),
        "{out}"
    );
    assert!(out.contains("dropped"), "{out}");
    assert_eq!(Recording::open(&other).unwrap().sample_count(), n);
}

#[test]
fn record_sim_writes_every_sample_events_and_analysis() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sim.mcap");
    let o = flutterlab(&[
        "record",
        "--sim",
        "--speed",
        "12",
        "--h0",
        "0.005",
        "--duration",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["samples"], 3000);
    assert_eq!(v["bytes"], std::fs::metadata(&out).unwrap().len());
    let rec = Recording::open(&out).unwrap();
    let samples = rec.read_samples().unwrap();
    assert_eq!(samples.len(), 3000);
    for (i, s) in samples.iter().enumerate() {
        assert!(
            (s.t_s - (i + 1) as f64 * 1e-3).abs() < 1e-9,
            "sample {i} at {}",
            s.t_s
        );
    }
    let kinds: Vec<&Event> = rec.events().iter().map(|e| &e.event).collect();
    assert!(
        kinds.contains(&&Event::SpeedSet { u_m_s: 12.0 }),
        "{kinds:?}"
    );
    assert!(
        kinds
            .iter()
            .any(|e| matches!(e, Event::Kick { size, .. } if *size == 0.005))
    );
    assert_eq!(rec.analysis().len(), 3);
    assert!(rec.analysis()[0].report.get("state").is_some());
    assert_eq!(rec.profile().unwrap(), Profile::nata2());
    assert!(
        rec.profile_record().unwrap().toml.contains("# NATA II"),
        "original TOML kept"
    );

    let o = flutterlab(&["record", "--sim", "--duration", "-1", "--out", "x.mcap"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--duration"));

    // JSON blocks on request (the earlier format): the same samples, blocks of 50.
    let one = dir.path().join("one.mcap");
    let o = flutterlab(&[
        "record",
        "--sim",
        "--speed",
        "12",
        "--h0",
        "0.005",
        "--duration",
        "3",
        "--sample-encoding",
        "json",
        "--out",
        one.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r1 = Recording::open(&one).unwrap();
    assert!(r1.topic_counts()["/samples"] <= 3000 / 50 + 3 + 3);
    assert_eq!(rec.topic_counts()["/samples"], 3000);
    assert!(
        r1.read_samples().unwrap() == samples,
        "same samples either way"
    );
    for bad in ["0", "100001", "many"] {
        let o = flutterlab(&[
            "record",
            "--sim",
            "--duration",
            "1",
            "--samples-per-message",
            bad,
            "--out",
            "x.mcap",
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("--samples-per-message") && err.contains(bad),
            "{err}"
        );
    }
}

#[test]
fn a_recorder_killed_with_sigkill_is_recovered_but_for_the_last_second() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args([
            "record",
            "--sim",
            "--speed",
            "12",
            "--duration",
            "36000",
            "--out",
        ])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .spawn()
        .unwrap();
    // Wait for a few closed chunks to reach the file, then SIGKILL.
    let start = Instant::now();
    while std::fs::metadata(&out).map_or(0, |m| m.len()) < 120_000 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the recorder wrote nothing"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let cut = std::fs::read(&out).unwrap();
    let o = flutterlab(&["recover", out.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["input_was_complete"], false);
    let fixed = dir.path().join("killed.recovered.mcap");
    let rec = Recording::open(&fixed).unwrap();
    let samples = rec.read_samples().unwrap();
    assert!(samples.len() >= 1000, "{} samples", samples.len());
    // Every sample up to the last one recovered, none missing.
    for (i, s) in samples.iter().enumerate() {
        assert!(
            (s.t_s - (i + 1) as f64 * 1e-3).abs() < 1e-9,
            "sample {i} at {}",
            s.t_s
        );
    }
    // What is lost is at most the cut record at the end: less than one chunk (a second).
    let dropped = v["bytes_dropped"].as_u64().unwrap();
    let per_second = cut.len() as f64 / (samples.len() as f64 / 1000.0);
    assert!(
        (dropped as f64) < 1.5 * per_second,
        "dropped {dropped} B, {per_second} B/s"
    );
    assert!(rec.analysis().len() + 1 >= samples.len() / 1000);
}

#[test]
#[ignore = "needs python3 with the mcap, mcap-ros2-support and zstandard packages; run with --include-ignored (.ci/run does)"]
fn python_mcap_reader_reads_the_files() {
    // Ignored by default (listed as ignored, never as passed); once run, a missing reader is
    // a failure, not a skip.
    let have = Command::new("python3")
        .args(["-c", "import mcap, mcap_ros2, zstandard"])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        have,
        "this test needs python3 with the `mcap`, `mcap-ros2-support` and `zstandard` packages \
         (pip install mcap mcap-ros2-support zstandard)"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = small_recording(dir.path());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/record_support/check_mcap.py");
    let check = |p: &Path| -> serde_json::Value {
        let o = Command::new("python3")
            .arg(&script)
            .arg(p)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let v = check(&path);
    assert_eq!(v["samples"], 3000);
    assert_eq!(v["columns_ok"], true);
    assert_eq!(v["counts"]["/events"], 2);
    assert_eq!(v["counts"]["/profile"], 1);
    assert_eq!(
        v["encodings"]["/samples"],
        serde_json::json!(["ros2msg", "cdr"])
    );
    assert_eq!(v["markers"], serde_json::json!(["LCO onset", "speed up"]));
    assert_eq!(v["time_base_ok"], true);
    let rec = Recording::open(&path).unwrap();
    assert_eq!(
        v["stats_message_count"].as_u64(),
        Some(rec.info().messages),
        "the summary's count is the messages written"
    );
    let first = rec.samples().next().unwrap().unwrap();
    let cal = rec.calibration().unwrap();
    for (i, ch) in flutterlab::sim::Channel::ALL.iter().enumerate() {
        let block = &v["first_sample"];
        assert_eq!(block["counts"][ch.name()][0], first.counts[i]);
        let py = block["values"][ch.name()][0].as_f64().unwrap();
        assert!(
            (py - first.values[i]).abs() <= cal.scale[i] / 200.0,
            "{}: {py} against {}",
            ch.name(),
            first.values[i]
        );
    }
    // A recovered file too.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let fixed = dir.path().join("fixed.mcap");
    let report = flutterlab::record::recover(&cut, &fixed).unwrap();
    let v = check(&fixed);
    assert_eq!(v["samples"].as_u64(), Some(report.samples_recovered));
    assert_eq!(v["time_base_ok"], true);
}

#[test]
fn record_rig_records_the_emulated_rig_over_its_pty() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig-pty");
    let (mut emulator, pty) = emulator(
        &link,
        &[
            "--duration",
            "8",
            "--speed",
            "10",
            "--schedule",
            "0.2:kick=0.01",
            "--drop-rate",
            "0.002",
        ],
    );
    let out = dir.path().join("rig.mcap");
    let o = flutterlab(&[
        "record",
        "--rig",
        &pty,
        "--duration",
        "2.5",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let link = &v["link"];
    let received = link["samples_received"].as_u64().unwrap();
    assert!(received > 1500, "{v}");
    assert_eq!(
        v["samples"].as_u64().unwrap(),
        received,
        "every sample received is recorded"
    );
    assert!(link["frames_good"].as_u64().unwrap() >= received);
    assert_eq!(link["crc_errors"], 0);
    let rec = Recording::open(&out).unwrap();
    assert_eq!(rec.sample_count(), received);
    let samples = rec.read_samples().unwrap();
    assert!(
        samples.windows(2).all(|w| w[1].t_s > w[0].t_s),
        "in time order"
    );
    // Dropped frames show as gap events whose sizes add up to the link's count; and frames
    // were dropped (at 0.002 per frame over some 2500 frames, about five; the emulator's
    // fault injection is seeded, so the first thousands of draws are always the same).
    let gaps: Vec<u64> = rec
        .events()
        .iter()
        .filter_map(|e| match e.event {
            Event::Gap { lost_samples, .. } => Some(lost_samples),
            _ => None,
        })
        .collect();
    let lost: u64 = gaps.iter().sum();
    let link_lost = link["samples_lost"].as_u64().unwrap();
    assert!(link_lost > 0, "no sample lost under --drop-rate 0.002: {v}");
    assert!(!gaps.is_empty(), "no gap event in the recording: {v}");
    assert_eq!(lost, link_lost, "{v}");
    assert!(rec.profile_record().unwrap().source.starts_with("rig "));
    assert!(!rec.analysis().is_empty());
}

#[test]
fn record_rig_through_a_disconnect_marks_it_and_goes_on_after_the_reconnect() {
    // The emulator drops the link 1 s into the run for 0.5 s (its pty closed, then re-created
    // at the same path); the recorder writes LinkLost and Reconnected events, the samples the
    // rig produced meanwhile show as a gap, and recording goes on after it.
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig-pty");
    let (mut emulator, pty) = emulator(
        &link,
        &[
            "--duration",
            "8",
            "--speed",
            "10",
            "--disconnect-after",
            "1",
            "--disconnect-for",
            "0.5",
        ],
    );
    let out = dir.path().join("rig.mcap");
    let o = flutterlab(&[
        "record",
        "--rig",
        &pty,
        "--duration",
        "3.5",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["link"]["reconnects"], 1, "{v}");
    let rec = Recording::open(&out).unwrap();
    let events = rec.events();
    let at = |want: fn(&Event) -> bool| {
        events
            .iter()
            .filter(|e| want(&e.event))
            .map(|e| e.t_s)
            .collect::<Vec<f64>>()
    };
    let lost = at(|e| matches!(e, Event::LinkLost { .. }));
    let back = at(|e| matches!(e, Event::Reconnected));
    assert_eq!(lost.len(), 1, "{events:?}");
    assert_eq!(back.len(), 1, "{events:?}");
    assert!(lost[0] <= back[0], "{events:?}");
    let reason = events
        .iter()
        .find_map(|e| match &e.event {
            Event::LinkLost { reason } => Some(reason.clone()),
            _ => None,
        })
        .unwrap();
    assert!(!reason.is_empty());
    // The samples of the half second without a link are missing, as a gap after the
    // reconnect (about 500 at 1 kHz), and counted as lost.
    let gap: u64 = events
        .iter()
        .filter_map(|e| match e.event {
            Event::Gap { lost_samples, .. } if e.t_s >= back[0] => Some(lost_samples),
            _ => None,
        })
        .sum();
    assert!(
        (300..800).contains(&gap),
        "gap of {gap} samples: {events:?}"
    );
    assert_eq!(v["link"]["samples_lost"].as_u64().unwrap(), gap, "{v}");
    // Recording went on after the link came back, in time order, with the gap in time too.
    let samples = rec.read_samples().unwrap();
    assert!(samples.windows(2).all(|w| w[1].t_s > w[0].t_s));
    let after = samples.iter().filter(|s| s.t_s > back[0]).count();
    assert!(after > 1000, "{after} samples after the reconnect");
    let widest = samples
        .windows(2)
        .map(|w| w[1].t_s - w[0].t_s)
        .fold(0.0, f64::max);
    assert!((0.3..0.8).contains(&widest), "widest step {widest} s");
}

#[test]
fn record_rig_through_an_emulator_restart_keeps_one_timeline() {
    // Issue 14: the rig restarts (a new emulator at the same link path, its clock back at
    // zero): time in the recording never goes back, and the new epoch is noted with both
    // clocks.
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig-pty");
    let start = |duration: &str| emulator(&link, &["--duration", duration, "--speed", "10"]).0;
    let mut first = start("1.5");
    let out = dir.path().join("rig.mcap");
    let recorder = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(["record", "--rig"])
        .arg(&link)
        .args(["--duration", "4", "--json", "--out"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The first rig stops after 1.5 s; the second starts at once, its clock at zero.
    let _ = first.wait();
    let mut second = start("6");
    let o = recorder.wait_with_output().unwrap();
    let _ = second.kill();
    let _ = second.wait();
    assert!(o.status.success(), "{}", text(&o));
    let rec = Recording::open(&out).unwrap();
    let samples = rec.read_samples().unwrap();
    assert!(
        samples.windows(2).all(|w| w[1].t_s > w[0].t_s),
        "time went back in the recording"
    );
    let notes: Vec<String> = rec
        .events()
        .iter()
        .filter_map(|e| match &e.event {
            Event::Note { text } if text.contains("link epoch") => Some(text.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(notes.len(), 1, "{:?}", rec.events());
    assert!(notes[0].contains("back to"), "{}", notes[0]);
    // Samples of both rigs are there: over the 1.5 s of the first and well past it.
    let last = samples.last().unwrap().t_s;
    assert!(last > 2.5, "last sample at {last} s");
}

#[test]
fn info_lists_the_controls_beside_the_markers() {
    // Issue 14: `info` lists the kicks and speed changes with their times, not only markers.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sim.mcap");
    let o = flutterlab(&[
        "record",
        "--sim",
        "--speed",
        "13",
        "--h0",
        "0.005",
        "--duration",
        "0.2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = flutterlab(&["info", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let s = String::from_utf8(o.stdout).unwrap();
    for want in [
        "controls  2",
        "0.000 s  speed 13.0 m/s",
        "0.000 s  plunge kick 5.0 mm",
        "markers   none",
    ] {
        assert!(s.contains(want), "missing `{want}` in:\n{s}");
    }
    let o = flutterlab(&["info", out.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = v["controls"].as_array().unwrap();
    assert_eq!(c.len(), 2, "{c:?}");
    assert_eq!(c[0]["kind"], "speed");
    assert_eq!(c[1]["kind"], "kick");
    assert_eq!(c[1]["label"], "plunge kick 5.0 mm");
    assert_eq!(c[1]["t_s"], 0.0);
    // A recording without controls says so; its markers stay listed as before.
    let small = small_recording(dir.path());
    let o = flutterlab(&["info", small.to_str().unwrap()]);
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(
        s.contains("controls  none") && s.contains("2.250 s  speed up"),
        "{s}"
    );
}

#[test]
fn record_rig_runs_the_consoles_pipeline_device_warnings_are_alarms_in_the_file() {
    // `record --rig` drives the same `session::Acquisition` on a `LinkSource` as the console:
    // a device whose calibration differs from the profile's is an alarm there (the operator
    // is told) and so an alarm event in the recording, printed on stderr with its time; the
    // final analysis is in the JSON as `simulate --json` gives it.
    let dir = tempfile::tempdir().unwrap();
    let profile = dir.path().join("other-cal.toml");
    let toml =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("profiles/nata2.toml"))
            .unwrap();
    assert!(toml.contains("sniffer_v_per_count = 0.001"));
    std::fs::write(
        &profile,
        toml.replace("sniffer_v_per_count = 0.001", "sniffer_v_per_count = 0.002"),
    )
    .unwrap();
    let link = dir.path().join("rig-pty");
    let (mut emulator, pty) = emulator(&link, &["--duration", "6", "--speed", "10"]);
    let out = dir.path().join("rig.mcap");
    let o = flutterlab(&[
        "record",
        "--rig",
        &pty,
        "--profile",
        profile.to_str().unwrap(),
        "--duration",
        "1.5",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert!(o.status.success(), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("alarm at t = ") && stderr.contains("device calibration"),
        "{stderr}"
    );
    let rec = Recording::open(&out).unwrap();
    let alarms: Vec<String> = rec
        .events()
        .iter()
        .filter_map(|e| match &e.event {
            Event::Alarm { message } => Some(message.clone()),
            _ => None,
        })
        .collect();
    assert!(
        alarms
            .iter()
            .any(|m| m.contains("channel `sniffer`") && m.contains("using the profile's")),
        "{alarms:?}"
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "plunge_amplitude_m",
        "pitch_amplitude_rad",
        "final_state",
        "analysis",
    ] {
        assert!(v.get(key).is_some(), "{key} missing: {v}");
    }
    assert_eq!(v["samples"].as_u64(), Some(rec.sample_count()), "{v}");
    assert!(v["messages"].as_u64().unwrap() >= rec.sample_count(), "{v}");
}

#[test]
fn record_rig_exits_3_when_the_link_drops_and_never_comes_back() {
    // Issue 22: the link dropped at 14 % of the run and never came back, and `record --rig`
    // exited 0. The emulator drops its link 0.5 s in and stays away.
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig-pty");
    let (mut emulator, pty) = emulator(
        &link,
        &[
            "--duration",
            "30",
            "--speed",
            "10",
            "--disconnect-after",
            "0.5",
            "--disconnect-for",
            "100",
        ],
    );
    let out = dir.path().join("rig.mcap");
    let o = flutterlab(&[
        "record",
        "--rig",
        &pty,
        "--duration",
        "3.5",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("the link was degraded"), "{}", text(&o));
    assert!(err.contains("is complete and readable"), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["written"], true, "{v}");
    assert_eq!(v["link"]["reconnects"], 0, "{v}");
    let why = v["degraded"].as_array().unwrap();
    assert!(
        why.iter()
            .any(|w| w.as_str().unwrap().contains("lost and not back")),
        "{v}"
    );
    let rec = Recording::open(&out).unwrap();
    assert!(rec.sample_count() > 100, "{v}");
    // A clean run still exits 0 (record_rig_records_the_emulated_rig_over_its_pty), and a
    // link that came back too (record_rig_through_a_disconnect_...).
}
