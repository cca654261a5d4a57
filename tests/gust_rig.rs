//! `flutterlab gust-response --rig` on the emulator through a pty: automatic where the device
//! takes tunnel-speed (the PPDS commands go out on the link), its measured response per gust
//! angle the simulator's (`gust-response --sim` of the same plan on the same model) within
//! the stated tolerance; `--drive auto` on a device without fan control (`emulate --no-remote`)
//! refused naming the status bit. The emulator runs in real time: the sweep takes about a
//! minute.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Output, Stdio};
use std::time::Instant;

/// The simulated rig of both runs: linear stiffness, viscous damping, eq 87's gust lift.
const MODEL: [&str; 6] = [
    "--stiffness",
    "linear",
    "--damping",
    "viscous",
    "--gust-model",
    "eq87",
];

/// The plan: 10 m/s, 2.5, 3 and 3.5 Hz at 1 deg, the free response only, windows of 6 gust
/// periods agreeing within 2 %.
const PLAN: [&str; 11] = [
    "--speed",
    "10",
    "--freqs",
    "2.5:3.5:0.5",
    "--amp-deg",
    "1",
    "--no-locked-lift",
    "--window-cycles",
    "6",
    "--tolerance",
    "0.02",
];

/// Amplitudes agree within this fraction, phases within this many degrees (the sensors'
/// noise, the windows' 2 % tolerance, and the link's own timing).
const AMP_TOL: f64 = 0.05;
const PHASE_TOL_DEG: f64 = 5.0;

struct Emulator {
    child: Child,
    link: String,
}

impl Emulator {
    fn start(name: &str, extra: &[&str]) -> Emulator {
        let link =
            std::env::temp_dir().join(format!("flutterlab-gust-rig-{name}-{}", std::process::id()));
        let mut child = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["emulate", "--pty", "--duration", "240", "--link"])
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
        Emulator {
            child,
            link: line.trim().to_string(),
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn flutterlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("flutterlab runs")
}

fn f(p: &Value, key: &str) -> f64 {
    p[key].as_f64().unwrap_or_else(|| panic!("{key} in {p:#}"))
}

fn phase_diff(a: f64, b: f64) -> f64 {
    (a - b + 540.0).rem_euclid(360.0) - 180.0
}

#[test]
fn an_automatic_gust_sweep_on_the_emulator_measures_the_simulators_response() {
    let emu = Emulator::start("auto", &MODEL);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gust-rig.mcap");
    let t0 = Instant::now();
    let rig = flutterlab(
        &[
            &["gust-response", "--rig", &emu.link, "--json", "--out"][..],
            &[out.to_str().unwrap()],
            &PLAN,
        ]
        .concat(),
    );
    let wall = t0.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&rig.stderr).to_string();
    assert!(rig.status.success(), "{err}");
    assert!(
        err.contains("automatic on the rig (the device takes tunnel-speed)"),
        "{err}"
    );
    let rig: Value = serde_json::from_slice(&rig.stdout).expect("JSON");
    let sim = flutterlab(&[&["gust-response", "--sim", "--json"][..], &PLAN, &MODEL].concat());
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let sim: Value = serde_json::from_slice(&sim.stdout).expect("JSON");
    // The same fields as --sim.
    let keys = |v: &Value| {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    assert_eq!(keys(&rig), keys(&sim));
    assert_eq!(rig["source"], "rig");
    assert_eq!(rig["drive"], "automatic");
    assert_eq!(sim["drive"], "automatic");
    let (rp, sp) = (
        rig["points"].as_array().unwrap(),
        sim["points"].as_array().unwrap(),
    );
    assert_eq!(rp.len(), 3, "{rig:#}");
    assert_eq!(sp.len(), 3);
    let (mut worst_amp, mut worst_phase) = (0.0f64, 0.0f64);
    for (r, s) in rp.iter().zip(sp) {
        assert_eq!(r["frequency_hz"], s["frequency_hz"]);
        assert!(
            (f(r, "gust_amplitude_rad").to_degrees() - 1.0).abs() < 0.05,
            "the sniffer reads the PPDS's 1 deg: {r:#}"
        );
        for (amp, phase) in [
            ("plunge_per_gust_m_per_rad", "plunge_phase_deg"),
            ("pitch_per_gust_rad_per_rad", "pitch_phase_deg"),
        ] {
            let da = (f(r, amp) / f(s, amp) - 1.0).abs();
            let dp = phase_diff(f(r, phase), f(s, phase)).abs();
            worst_amp = worst_amp.max(da);
            worst_phase = worst_phase.max(dp);
            assert!(
                da < AMP_TOL && dp < PHASE_TOL_DEG,
                "{amp} at {} Hz: rig {} / {} deg, sim {} / {} deg",
                f(r, "frequency_hz"),
                f(r, amp),
                f(r, phase),
                f(s, amp),
                f(s, phase)
            );
        }
    }
    eprintln!(
        "rig vs sim: amplitudes within {:.2} %, phases within {worst_phase:.2} deg; {wall:.1} s \
         wall",
        worst_amp * 100.0
    );
    // Recorded like --sim: the samples and the /gust_sweep topic.
    let info = flutterlab(&["info", "--json", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.status.success(),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
    assert!(text.contains("/gust_sweep"), "{text}");
}

#[test]
fn drive_auto_on_a_device_without_fan_control_names_the_status_bit() {
    let emu = Emulator::start("noremote", &["--no-remote"]);
    let out = flutterlab(
        &[
            &["gust-response", "--rig", &emu.link, "--drive", "auto"][..],
            &PLAN,
        ]
        .concat(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--drive auto"), "{err}");
    assert!(err.contains("tunnel-speed (status bit 3)"), "{err}");
    assert!(err.contains("--drive guided"), "{err}");
}

#[test]
fn drive_is_for_the_rig_and_seed_for_the_simulator() {
    let out = flutterlab(&[&["gust-response", "--sim", "--drive", "auto"][..], &PLAN].concat());
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--drive: for --rig only"));
    let out = flutterlab(
        &[
            &["gust-response", "--rig", "/nonexistent", "--seed", "3"][..],
            &PLAN,
        ]
        .concat(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--seed: applies to --sim only"));
}
