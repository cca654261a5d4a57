//! Issue 14: the live LCO analysis through link faults. The same emulated rig (simulator and
//! sensor model, 13 m/s, a 6 mm kick) is recorded over its pty clean and with lost, corrupted
//! and garbage frames; `record --rig --json` reports the analysis at the end. The amplitude must
//! stay within 1 % of the clean link's and the frequency within 0.5 %.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

fn record_through(dir: &Path, name: &str, faults: &[&str]) -> serde_json::Value {
    let link = dir.join(format!("{name}-pty"));
    let mut emulator = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(["emulate", "--pty", "--duration", "40"])
        .args(["--schedule", "0:speed=13;1:kick=0.006"])
        .args(faults)
        .arg("--link")
        .arg(&link)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(emulator.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let out = dir.join(format!("{name}.mcap"));
    let o = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(["record", "--rig", line.trim(), "--duration", "16", "--json"])
        .arg("--out")
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert!(
        o.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_lco_amplitude_and_frequency_hold_through_link_faults() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 4] = [
        ("clean", &[]),
        ("drop-0.2%", &["--drop-rate", "0.002"]),
        ("drop-2%", &["--drop-rate", "0.02"]),
        (
            "corrupt-1%",
            &["--corrupt-rate", "0.01", "--garbage-rate", "0.01"],
        ),
    ];
    // The four links run at once (each is paced in real time).
    let results: Vec<(String, serde_json::Value)> = std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .iter()
            .map(|(name, faults)| {
                let d = dir.path();
                s.spawn(move || (name.to_string(), record_through(d, name, faults)))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let clean = &results[0].1;
    let a0 = clean["plunge_amplitude_m"].as_f64().unwrap();
    let f0 = clean["frequency_hz"].as_f64().unwrap();
    assert_eq!(clean["final_state"], "LCO", "{clean:#}");
    // PHYSICS.md: the LCO at 13 m/s is about 16.13 mm (the independent integrator, from 30 mm).
    assert!((a0 - 0.01613).abs() < 0.0005, "clean amplitude {a0}");
    for (name, v) in &results[1..] {
        let a = v["plunge_amplitude_m"].as_f64().unwrap();
        let f = v["frequency_hz"].as_f64().unwrap();
        eprintln!(
            "{name}: amplitude {:.3} mm ({:+.3} %), frequency {f:.4} Hz ({:+.3} %), lost {}",
            a * 1e3,
            100.0 * (a / a0 - 1.0),
            100.0 * (f / f0 - 1.0),
            v["link"]["samples_lost"]
        );
        assert_eq!(v["final_state"], "LCO", "{name}: {v:#}");
        assert!((a / a0 - 1.0).abs() < 0.01, "{name}: amplitude {a} vs {a0}");
        assert!(
            (f / f0 - 1.0).abs() < 0.005,
            "{name}: frequency {f} vs {f0}"
        );
    }
    // The faults happened.
    for (name, v) in &results[1..3] {
        assert!(
            v["link"]["samples_lost"].as_u64().unwrap() > 0,
            "{name}: {v:#}"
        );
    }
}

/// The rig restarts mid-recording (a new emulator at the same link path, its clock back at
/// zero, kicked again): the outage stays on the session timeline as a gap, the analysis starts
/// over on the new rig's data instead of joining it to the old, and once the new LCO has
/// settled the reported amplitude and frequency are the clean link's.
#[test]
fn after_a_rig_restart_the_lco_is_read_right_again() {
    use flutterlab::record::{Event, Recording};
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("restart-pty");
    let emulator = |duration: &str| {
        let mut e = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
            .args(["emulate", "--pty", "--duration", duration])
            .args(["--schedule", "0:speed=13;1:kick=0.006"])
            .arg("--link")
            .arg(&link)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(e.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        e
    };
    let mut first = emulator("6");
    let out = dir.path().join("restart.mcap");
    let recorder = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(["record", "--rig"])
        .arg(&link)
        .args(["--duration", "24", "--json", "--out"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // the first rig stops after 6 s (an LCO by then); the second starts a second later
    let _ = first.wait();
    std::thread::sleep(std::time::Duration::from_secs(1));
    let mut second = emulator("40");
    let o = recorder.wait_with_output().unwrap();
    let _ = second.kill();
    let _ = second.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let a = v["plunge_amplitude_m"].as_f64().unwrap();
    let f = v["frequency_hz"].as_f64().unwrap();
    let settled = v["analysis"]["settle_time_s"].as_f64().unwrap();
    let end = v["duration_s"].as_f64().unwrap();
    eprintln!(
        "after the restart: amplitude {:.3} mm ({:+.3} % of 16.13), frequency {f:.4} Hz, \
         settled at {settled:.1} s, end {end:.1} s, gap restarts {}",
        a * 1e3,
        100.0 * (a / 0.01613 - 1.0),
        v["analysis"]["gap_restarts"]
    );
    assert_eq!(v["final_state"], "LCO", "{v:#}");
    // the analysis started over on the new rig's data
    assert!(
        v["analysis"]["gap_restarts"].as_u64().unwrap() >= 1,
        "{v:#}"
    );
    // at least 10 s of the new LCO settled before the end
    assert!(
        end - settled >= 10.0,
        "settled at {settled} s, ended {end} s"
    );
    // the clean link's figures (the four-link test above: 16.13 mm, 2.992 Hz)
    assert!((a / 0.01613 - 1.0).abs() < 0.01, "amplitude {a}");
    assert!((f / 2.9918 - 1.0).abs() < 0.005, "frequency {f}");
    // one timeline: never back, the outage kept as a gap, the epoch noted with both clocks
    let rec = Recording::open(&out).unwrap();
    let samples = rec.read_samples().unwrap();
    assert!(samples.windows(2).all(|w| w[1].t_s > w[0].t_s));
    let widest = samples
        .windows(2)
        .map(|w| w[1].t_s - w[0].t_s)
        .fold(0.0, f64::max);
    assert!(
        widest >= 0.5,
        "the outage left no gap: widest step {widest} s"
    );
    let notes: Vec<String> = rec
        .events()
        .iter()
        .filter_map(|e| match &e.event {
            Event::Note { text } if text.contains("link epoch") => Some(text.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(notes[0].contains("silent"), "{}", notes[0]);
}
