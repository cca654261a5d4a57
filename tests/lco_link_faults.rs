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
