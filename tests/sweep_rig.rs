//! `flutterlab sweep --rig` on the emulator through a pty: automatic where the device takes
//! the tunnel-speed and kick commands (the simulator's figures come back through the link, on
//! a clean and on a faulty link), guided on a device without them (`emulate --no-remote`,
//! `--synthetic`), `--drive auto` refused there naming the capability, and a kick the rig
//! refuses stopping the sweep with the command and the result named. The emulator runs in
//! real time: each sweep takes about 20 s.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The simulator's figures for a 6 mm plunge kick at 13 m/s (profiles/nata2.toml,
/// section-6.2, cam stiffness, Coulomb damping): `flutterlab simulate --speed 13 --h0 0.006`.
const LCO_PLUNGE_M: f64 = 0.016130;
const LCO_PITCH_DEG: f64 = 6.463;
const LCO_HZ: f64 = 2.992;

struct Emulator {
    child: Child,
    link: String,
}

impl Emulator {
    fn start(name: &str, extra: &[&str]) -> Emulator {
        let link = std::env::temp_dir().join(format!(
            "flutterlab-sweep-rig-{name}-{}",
            std::process::id()
        ));
        let mut child = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["emulate", "--pty", "--duration", "90", "--link"])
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

fn sweep(link: &str, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["sweep", "--rig", link])
        .args(extra)
        .stdin(Stdio::null())
        .output()
        .expect("flutterlab sweep runs")
}

/// The short plan of the tests: 11 and 13 m/s, one 6 mm plunge kick each, a 5 s watch.
const PLAN: [&str; 8] = [
    "--speeds",
    "11,13",
    "--kicks",
    "0.006",
    "--watch",
    "5",
    "--time-limit",
    "40",
];

fn automatic_sweep(emu: &Emulator) -> (Value, String) {
    let out = sweep(
        &emu.link,
        &[&PLAN[..], &["--json", "--no-prediction"]].concat(),
    );
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{err}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    (v, err)
}

fn f(p: &Value, key: &str) -> f64 {
    p[key].as_f64().unwrap_or_else(|| panic!("{key} in {p:#}"))
}

/// The points: 11 m/s decays, 13 m/s an LCO within `tol` of the simulator's figures.
fn check_points(v: &Value, err: &str, tol: f64) -> (f64, f64, f64) {
    assert_eq!(v["drive"], "automatic", "{err}");
    let pts = v["points"].as_array().expect("points");
    assert_eq!(pts.len(), 2, "{v:#}\n{err}");
    // `flutterlab simulate --speed 11 --h0 0.006`: decayed, settled at 3.38 s, 2.82 Hz.
    assert_eq!(pts[0]["set_speed_m_s"], 11.0);
    assert_eq!(pts[0]["outcome"], "decayed", "{:#}", pts[0]);
    let p = &pts[1];
    assert_eq!(p["set_speed_m_s"], 13.0);
    assert_eq!(p["outcome"], "lco", "{p:#}");
    let (h, a, hz) = (
        f(p, "plunge_amplitude_m"),
        f(p, "pitch_amplitude_rad").to_degrees(),
        f(p, "frequency_hz"),
    );
    for (what, got, want) in [
        ("plunge", h, LCO_PLUNGE_M),
        ("pitch", a, LCO_PITCH_DEG),
        ("frequency", hz, LCO_HZ),
    ] {
        assert!(
            (got / want - 1.0).abs() < tol,
            "{what}: {got} against {want}\n{p:#}"
        );
    }
    // The measured speed is the pitot's, near the set point.
    assert!((f(p, "speed_m_s") - 13.0).abs() < 0.2, "{p:#}");
    (h, a, hz)
}

#[test]
fn an_automatic_sweep_on_the_emulator_decays_at_11_and_reaches_the_lco_at_13() {
    let emu = Emulator::start("auto", &[]);
    let (v, err) = automatic_sweep(&emu);
    assert!(
        err.contains("automatic on the rig (the device takes tunnel-speed and kick)"),
        "{err}"
    );
    assert!(err.contains(">> tunnel set to 13.00 m/s"), "{err}");
    let (h, a, hz) = check_points(&v, &err, 0.01);
    eprintln!("clean link: LCO {:.3} mm, {a:.3} deg, {hz:.4} Hz", h * 1e3);
}

#[test]
fn an_automatic_sweep_through_a_faulty_link_logs_the_same_lco() {
    let emu = Emulator::start(
        "faulty",
        &[
            "--drop-rate",
            "0.002",
            "--corrupt-rate",
            "0.01",
            "--seed",
            "7",
        ],
    );
    let (v, err) = automatic_sweep(&emu);
    let (h, a, hz) = check_points(&v, &err, 0.01);
    eprintln!("faulty link: LCO {:.3} mm, {a:.3} deg, {hz:.4} Hz", h * 1e3);
}

#[test]
fn a_device_without_fan_control_or_kicker_runs_guided_and_refuses_drive_auto() {
    for (name, extra) in [("no-remote", "--no-remote"), ("synthetic", "--synthetic")] {
        let emu = Emulator::start(name, &[extra]);
        let out = sweep(&emu.link, &[&PLAN[..], &["--drive", "auto"]].concat());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra}: {err}");
        assert!(
            err.contains("--drive auto")
                && err
                    .contains("does not take tunnel-speed (status bit 3) and kick (status bit 4)"),
            "{extra}: {err}"
        );
        // Without --drive: guided, saying why; the operator's prompt follows.
        let mut child = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["sweep", "--rig", &emu.link])
            .args(PLAN)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn the sweep");
        let stderr = BufReader::new(child.stderr.take().unwrap());
        let (tx, rx) = std::sync::mpsc::channel::<String>();
        std::thread::spawn(move || {
            for l in stderr.lines().map_while(Result::ok) {
                let _ = tx.send(l);
            }
        });
        let start = Instant::now();
        let mut seen = Vec::new();
        while start.elapsed() < Duration::from_secs(10) {
            if let Ok(l) = rx.recv_timeout(Duration::from_millis(100)) {
                let done = l.contains(">> set the tunnel to 11.00 m/s");
                seen.push(l);
                if done {
                    break;
                }
            }
        }
        let _ = child.kill();
        let _ = child.wait();
        let all = seen.join("\n");
        assert!(
            all.contains(
                "guided on the rig (the device does not take tunnel-speed (status bit 3) and \
                 kick (status bit 4))"
            ),
            "{extra}: {all}"
        );
        assert!(
            all.contains(">> set the tunnel to 11.00 m/s"),
            "{extra}: {all}"
        );
    }
}

#[test]
fn a_kick_the_rig_refuses_stops_the_automatic_sweep_naming_the_command_and_result() {
    let emu = Emulator::start("refused", &[]);
    // 0.5 m is far beyond the simulated rig's plunge stops: the device answers bad argument.
    let out = sweep(
        &emu.link,
        &["--speeds", "11", "--kicks", "0.5", "--no-prediction"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the automatic sweep stopped: the rig did not carry out kick")
            && err.contains("result 1, bad argument"),
        "{err}"
    );
}

#[test]
fn a_trip_of_the_emulated_rig_is_logged_as_diverged() {
    // At 25 m/s a 6 mm kick grows to the stops within a second (`sweep --sim` says diverged):
    // the simulated rig's interlock stops the tunnel, which the pitot shows.
    let emu = Emulator::start("trip", &[]);
    let out = sweep(
        &emu.link,
        &[
            "--speeds",
            "25",
            "--kicks",
            "0.006",
            "--time-limit",
            "20",
            "--watch",
            "5",
            "--no-prediction",
            "--json",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let p = &v["points"][0];
    assert_eq!(p["outcome"], "diverged", "{p:#}\n{err}");
    assert_eq!(p["note"], "the rig tripped at its stops", "{p:#}");
}
