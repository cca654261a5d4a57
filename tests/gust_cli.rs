//! Gusts at the command line and on the rig link: `simulate --gust`, `record --sim --gust`,
//! `gust-response --predict`, and the PPDS commands the emulator obeys.

use flutterlab::model::Profile;
use flutterlab::rig::emulator::{Emulator, EmulatorConfig, RigAction, Schedule};
use flutterlab::rig::protocol::{AckResult, Command, kind};
use flutterlab::rig::sim_device::SimDevice;
use flutterlab::rig::{LinkConfig, LinkEvent, RigLink};
use flutterlab::sim::channels::Channel;
use serde_json::Value;
use std::process::{Command as Process, Output};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn flutterlab(args: &[&str]) -> Output {
    Process::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs the binary")
}

fn json(args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.push("--json");
    let out = flutterlab(&all);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON document")
}

fn fails(args: &[&str], needles: &[&str]) {
    let out = flutterlab(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
}

#[test]
fn simulate_takes_every_kind_of_gust() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("gust.csv");
    let mut text = String::from("# a 2 Hz gust of 1 deg\nt_s,alpha_g_rad\n");
    for i in 0..=2000 {
        let t = i as f64 * 1e-3;
        text.push_str(&format!(
            "{t},{}\n",
            1f64.to_radians() * (2.0 * std::f64::consts::PI * 2.0 * t).sin()
        ));
    }
    std::fs::write(&csv, text).unwrap();
    let csv_spec = format!("csv:{}", csv.display());
    for (spec, model, label) in [
        ("harmonic:3:1", "quasi-steady", "harmonic 3 Hz 1 deg"),
        ("1cos:0.3:2", "kussner", "1-cos 0.3 s 2 deg"),
        ("1cos:20b:2", "eq87", "1-cos 20 semichords 2 deg"),
        ("step:1", "eq87", "step 1 deg"),
        (&csv_spec, "kussner", "recorded, 2001 samples over 2 s"),
    ] {
        let v = json(&[
            "simulate",
            "--speed",
            "10",
            "--duration",
            "3",
            "--stiffness",
            "linear",
            "--damping",
            "viscous",
            "--gust",
            spec,
            "--gust-model",
            model,
        ]);
        assert_eq!(v["gust"], label, "{spec}");
        assert_eq!(v["gust_model"], model, "{spec}");
        assert!(
            v["plunge_amplitude_m"].as_f64().unwrap() > 1e-5,
            "{spec}: the gust moves the wing"
        );
    }
    let v = json(&["simulate", "--speed", "10", "--duration", "1"]);
    assert_eq!(v["gust"], Value::Null);
    assert_eq!(v["gust_model"], "quasi-steady");
}

#[test]
fn gust_arguments_are_checked_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "t_s,alpha_g_rad\n0,0\n0.1,0.01\n0.1,0.02\n").unwrap();
    let nohead = dir.path().join("nohead.csv");
    std::fs::write(&nohead, "time,angle\n0,0\n").unwrap();
    let big = dir.path().join("big.csv");
    std::fs::write(&big, "alpha_g_rad,t_s\n0,0\n1.0,0.1\n").unwrap();
    let s = |extra: &[&'static str]| {
        let mut v = vec!["simulate", "--speed", "10", "--duration", "1"];
        v.extend_from_slice(extra);
        v
    };
    fails(
        &s(&["--gust", "harmonic:3"]),
        &["--gust", "harmonic:F_HZ:AMP_DEG"],
    );
    fails(
        &s(&["--gust", "harmonic:x:1"]),
        &["--gust", "frequency `x`"],
    );
    fails(&s(&["--gust", "harmonic:-3:1"]), &["--gust", "positive"]);
    fails(&s(&["--gust", "harmonic:3:45"]), &["--gust", "20 deg"]);
    fails(
        &s(&["--gust", "wobble:1"]),
        &["--gust", "unknown gust `wobble`"],
    );
    fails(&s(&["--gust", "1cos:0:1"]), &["--gust", "length"]);
    fails(&s(&["--gust", "step:"]), &["--gust", "step:AMP_DEG"]);
    fails(&s(&["--gust", "step:x"]), &["--gust", "amplitude `x`"]);
    fails(
        &s(&["--gust-model", "sears"]),
        &["--gust-model", "sears", "eq87"],
    );
    fails(
        &["simulate", "--speed", "0", "--gust", "1cos:20b:1"],
        &["--gust", "wind on"],
    );
    let spec = |p: &std::path::Path| format!("csv:{}", p.display());
    let (b, n, g) = (spec(&bad), spec(&nohead), spec(&big));
    let missing = spec(&dir.path().join("missing.csv"));
    for (arg, needles) in [
        (
            &b,
            vec!["--gust", "bad.csv", "line 4", "does not come after"],
        ),
        (&n, vec!["--gust", "nohead.csv", "line 1", "t_s"]),
        (&g, vec!["--gust", "big.csv", "line 3", "alpha_g_rad"]),
        (&missing, vec!["--gust", "missing.csv", "cannot read"]),
    ] {
        let args = ["simulate", "--speed", "10", "--gust", arg.as_str()];
        fails(&args, &needles);
    }
    // On the rig, gusts come from its PPDS.
    fails(
        &[
            "record",
            "--rig",
            "/dev/null",
            "--duration",
            "1",
            "--gust",
            "step:1",
        ],
        &["--gust", "--sim only"],
    );
    fails(
        &["emulate", "--pty", "--gust", "harmonic:3"],
        &["--gust", "harmonic:F_HZ:AMP_DEG"],
    );
    fails(
        &["emulate", "--pty", "--schedule", "1:ppds-frequency=20"],
        &["--schedule", "ppds-frequency"],
    );
}

#[test]
fn record_sim_records_the_gust() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g.mcap");
    let v = json(&[
        "record",
        "--sim",
        "--speed",
        "10",
        "--h0",
        "0",
        "--duration",
        "2",
        "--gust",
        "harmonic:3:2",
        "--gust-model",
        "kussner",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(v["samples"].as_u64().unwrap() >= 2000, "{v}");
    let r = flutterlab::record::Recording::open(&out).unwrap();
    let notes: Vec<String> = r
        .events()
        .iter()
        .filter_map(|e| match &e.event {
            flutterlab::record::Event::Note { text } => Some(text.clone()),
            _ => None,
        })
        .collect();
    assert!(
        notes
            .iter()
            .any(|n| n == "gust: harmonic 3 Hz 2 deg (kussner gust lift)"),
        "{notes:?}"
    );
    // The sniffer reads the gust: 23.5 V + 0.2 V/deg.
    let sniffer: Vec<f64> = r
        .read_samples()
        .unwrap()
        .iter()
        .map(|s| s.get(Channel::Sniffer))
        .collect();
    let (lo, hi) = sniffer
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    assert!(
        (hi - 23.9).abs() < 0.05 && (lo - 23.1).abs() < 0.05,
        "{lo} .. {hi}"
    );
}

#[test]
fn gust_response_predicts_every_gust_model_fast() {
    let v = json(&["gust-response", "--predict", "--speed", "10"]);
    assert_eq!(v["method"], "linear");
    assert_eq!(v["speed_m_s"], 10.0);
    assert_eq!(v["amplitude_deg"], 1.0);
    let models = v["models"].as_array().unwrap();
    let names: Vec<&str> = models
        .iter()
        .map(|m| m["gust_model"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["quasi-steady", "kussner", "eq87"]);
    for m in models {
        let pts = m["points"].as_array().unwrap();
        assert_eq!(pts.len(), 31);
        assert_eq!(pts[0]["frequency_hz"], 1.5);
        assert_eq!(pts[30]["frequency_hz"], 4.5);
        for key in [
            "plunge_m_per_rad",
            "plunge_phase_deg",
            "pitch_rad_per_rad",
            "pitch_phase_deg",
            "lift_n_per_rad",
            "lift_phase_deg",
            "balance_fy_n_per_rad",
            "balance_fy_phase_deg",
            "plunge_amplitude_m",
            "pitch_amplitude_rad",
            "lift_amplitude_n",
        ] {
            assert!(pts[10][key].is_number(), "{key}");
        }
        assert!(m["linear_stable"].as_bool().unwrap());
        let pk = m["peak_pitch_frequency_hz"].as_f64().unwrap();
        assert!((2.8..3.2).contains(&pk), "{pk}");
    }
    // The eq 87 gust lift is below the quasi-steady one at 1.5 Hz ...
    let lift = |i: usize| models[i]["points"][0]["lift_n_per_rad"].as_f64().unwrap();
    assert!(lift(2) < 0.5 * lift(0));
    // ... and at low frequency it is eq 87's steady gain N0/D0 over the quasi-steady lift per
    // degree (0.158; the free wing's static deflection scales both alike), within 0.5 %.
    // (The time of the 31 frequencies is `flutterlab bench`'s, not a test's.)
    let low = json(&[
        "gust-response",
        "--predict",
        "--speed",
        "10",
        "--freqs",
        "0.01:0.02:0.01",
    ]);
    let low_lift = |i: usize| {
        low["models"][i]["points"][0]["lift_n_per_rad"]
            .as_f64()
            .unwrap()
    };
    let q_deg = flutterlab::analysis::gust::quasi_steady_lift_per_deg(&Profile::nata2());
    let want = flutterlab::model::gust::EQ87_N0 / flutterlab::model::gust::EQ87_D0 / q_deg;
    assert!((want - 0.158).abs() < 0.001, "{want}");
    let ratio = low_lift(2) / low_lift(0);
    assert!((ratio / want - 1.0).abs() < 0.005, "{ratio} against {want}");
    assert!(v["wall_s"].is_number());
    // The simulation agrees with the linear response on a linear rig.
    let common = [
        "gust-response",
        "--predict",
        "--speed",
        "8",
        "--freqs",
        "2.5:3.5:0.5",
        "--gust-model",
        "kussner",
        "--amp-deg",
        "0.2",
    ];
    let lin = json(&common);
    let mut args = common.to_vec();
    args.extend([
        "--method",
        "simulation",
        "--stiffness",
        "linear",
        "--damping",
        "viscous",
    ]);
    let sim = json(&args);
    for (a, b) in lin["models"][0]["points"]
        .as_array()
        .unwrap()
        .iter()
        .zip(sim["models"][0]["points"].as_array().unwrap())
    {
        for key in ["plunge_m_per_rad", "pitch_rad_per_rad", "lift_n_per_rad"] {
            let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
            assert!((x / y - 1.0).abs() < 0.005, "{key}: {x} vs {y}");
        }
        assert!(b["settle_s"].as_f64().unwrap() >= 10.0);
    }
    let text = flutterlab(&[
        "gust-response",
        "--predict",
        "--speed",
        "10",
        "--gust-model",
        "eq87",
    ]);
    assert!(text.status.success());
    let t = String::from_utf8_lossy(&text.stdout);
    assert!(t.contains("gust model eq87: peaks at"), "{t}");
}

#[test]
fn gust_response_arguments_are_checked_and_named() {
    let g = |extra: &[&'static str]| {
        let mut v = vec!["gust-response", "--predict", "--speed", "10"];
        v.extend_from_slice(extra);
        v
    };
    fails(&["gust-response", "--speed", "10"], &["--predict"]);
    fails(
        &["gust-response", "--predict", "--speed", "0"],
        &["--speed", "wind on"],
    );
    fails(
        &["gust-response", "--predict", "--speed", "80"],
        &["--speed"],
    );
    fails(&g(&["--freqs", "3:1:0.1"]), &["--freqs"]);
    fails(&g(&["--freqs", "0:1:0.5"]), &["--freqs", "positive"]);
    fails(&g(&["--amp-deg", "0"]), &["--amp-deg"]);
    fails(&g(&["--gust-model", "sears"]), &["--gust-model", "or all"]);
    fails(
        &g(&["--method", "guess"]),
        &["--method", "linear or simulation"],
    );
    fails(
        &g(&["--stiffness", "cam"]),
        &["--stiffness", "--method simulation"],
    );
    fails(&g(&["--settle", "5"]), &["--settle"]);
    fails(&g(&["--model", "vortex"]), &["--model"]);
}

#[test]
fn the_schedule_takes_the_ppds_keys() {
    let s =
        Schedule::parse("1:ppds-amplitude=1.5;1:ppds-frequency=3;2:ppds=on;9:ppds=off").unwrap();
    assert_eq!(
        s.items,
        vec![
            (1.0, RigAction::PpdsAmplitude(1.5f64.to_radians())),
            (1.0, RigAction::PpdsFrequency(3.0)),
            (2.0, RigAction::PpdsGust(true)),
            (9.0, RigAction::PpdsGust(false)),
        ]
    );
    for bad in ["1:ppds=maybe", "1:ppds-frequency=0", "1:ppds-amplitude=25"] {
        let e = Schedule::parse(bad).unwrap_err();
        assert!(e.contains("ppds"), "{bad}: {e}");
    }
}

/// The sniffer's mean and amplitude at `f_hz` over `samples` (least squares).
fn sniffer_fit(samples: &[(f64, f64)], f_hz: f64) -> (f64, f64) {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for &(t, y) in samples {
        let v = nalgebra::Vector3::new(1.0, (w * t).sin(), (w * t).cos());
        m += v * v.transpose();
        r += v * y;
    }
    let s = m.lu().solve(&r).unwrap();
    (s[0], s[1].hypot(s[2]))
}

#[test]
fn the_emulator_runs_the_ppds_gust_on_command() {
    // The simulator behind the protocol at 10 m/s; the host sets the PPDS's amplitude and
    // frequency, turns it on, then off; the sniffer channel shows the gust.
    let profile = Profile::nata2();
    let device = SimDevice::new(
        &profile,
        flutterlab::model::ModelConfig::nonlinear(flutterlab::model::AeroModel::new(
            flutterlab::model::AeroKind::Section62,
        )),
    );
    let cfg = EmulatorConfig {
        schedule: Schedule::parse("0:speed=10").unwrap(),
        ..EmulatorConfig::default()
    };
    let link_path =
        std::env::temp_dir().join(format!("flutterlab-test-{}-ppds", std::process::id()));
    let mut emu = Emulator::on_pty(Box::new(device), cfg, Some(link_path)).expect("pty");
    let path = emu.path();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let emu_thread = std::thread::spawn(move || emu.run(&s2).expect("emulator runs"));
    let mut lc = LinkConfig::from_profile(path.to_str().unwrap(), 115_200, &profile);
    lc.retry_interval = Duration::from_millis(100);
    let mut link = RigLink::open_with(lc).expect("link opens");
    let mut samples: Vec<(f64, f64)> = Vec::new();
    let mut acks = Vec::new();
    let mut drain = |link: &mut RigLink, for_s: f64, into: &mut Vec<(f64, f64)>| {
        let start = Instant::now();
        while start.elapsed().as_secs_f64() < for_s {
            while let Ok(e) = link.events().try_recv() {
                match e {
                    LinkEvent::Sample(s) => into.push((s.t_s, s.get(Channel::Sniffer))),
                    LinkEvent::Ack(a) => acks.push(a),
                    _ => {}
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    drain(&mut link, 0.5, &mut samples);
    link.send(Command::ppds_amplitude_deg(1.5).unwrap())
        .unwrap();
    link.send(Command::ppds_frequency_hz(3.0).unwrap()).unwrap();
    link.send(Command::PpdsFrequency { millihertz: 20_000 })
        .unwrap();
    link.send(Command::PpdsGust { on: true }).unwrap();
    let mut on = Vec::new();
    drain(&mut link, 0.3, &mut Vec::new());
    drain(&mut link, 2.0, &mut on);
    link.send(Command::PpdsGust { on: false }).unwrap();
    drain(&mut link, 0.3, &mut Vec::new());
    let mut off = Vec::new();
    drain(&mut link, 1.0, &mut off);
    link.close();
    stop.store(true, Ordering::SeqCst);
    emu_thread.join().expect("emulator thread");

    let kinds: Vec<(u8, AckResult)> = acks
        .iter()
        .filter(|a| a.command_kind >= kind::PPDS_GUST)
        .map(|a| (a.command_kind, a.result))
        .collect();
    assert_eq!(
        kinds,
        [
            (kind::PPDS_AMPLITUDE, AckResult::Ok),
            (kind::PPDS_FREQUENCY, AckResult::Ok),
            (kind::PPDS_FREQUENCY, AckResult::BadArgument),
            (kind::PPDS_GUST, AckResult::Ok),
            (kind::PPDS_GUST, AckResult::Ok),
        ]
    );
    assert!(
        on.len() > 1500 && off.len() > 700,
        "{} {}",
        on.len(),
        off.len()
    );
    // 23.5 V + 0.2 V/deg: 1.5 deg at 3 Hz is 0.3 V (the sensors are ideal: 1 mV counts).
    let (mean, amp) = sniffer_fit(&on, 3.0);
    assert!(
        (mean - 23.5).abs() < 0.002 && (amp - 0.3).abs() < 0.002,
        "{mean} {amp}"
    );
    let (lo, hi) = off
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, x)| {
            (a.min(x), b.max(x))
        });
    assert!(
        (lo - 23.5).abs() < 1e-9 && (hi - 23.5).abs() < 1e-9,
        "off: {lo} .. {hi}"
    );
}

#[test]
fn a_simulated_prediction_gives_no_phase_where_friction_holds_the_wing() {
    // Issue 21: `--method simulation --stiffness cam --damping coulomb` printed phases for a
    // wing its friction held still (the phase of the fit's rounding error).
    let args = [
        "gust-response",
        "--predict",
        "--method",
        "simulation",
        "--stiffness",
        "cam",
        "--damping",
        "coulomb",
        "--speed",
        "8",
        "--freqs",
        "2:3:0.5",
        "--amp-deg",
        "0.1",
        "--gust-model",
        "eq87",
    ];
    let v = json(&args);
    let p = Profile::nata2();
    let pts = v["models"][0]["points"].as_array().unwrap();
    for pt in pts {
        let amp = pt["plunge_amplitude_m"].as_f64().unwrap();
        assert!(amp < 0.5 * p.sensors.plunge_encoder_m_per_count, "{pt}");
        assert_eq!(pt["plunge_resolved"], false, "{pt}");
        assert!(pt["plunge_phase_deg"].is_null(), "{pt}");
        let a = pt["pitch_amplitude_rad"].as_f64().unwrap();
        let resolved = a > 0.5 * p.sensors.pitch_encoder_rad_per_count;
        assert_eq!(pt["pitch_resolved"], resolved, "{pt}");
        assert_eq!(pt["pitch_phase_deg"].is_number(), resolved, "{pt}");
        // The gust's lift is there all the same, with its phase.
        assert_eq!(pt["lift_resolved"], true, "{pt}");
        assert!(pt["lift_phase_deg"].is_number(), "{pt}");
    }
    assert!(v["models"][0]["peak_plunge_frequency_hz"].is_null());
    let out = flutterlab(&args[..]);
    assert!(out.status.success());
    let t = String::from_utf8_lossy(&out.stdout);
    let row = t
        .lines()
        .find(|l| l.trim_start().starts_with("2.500"))
        .unwrap();
    let cols: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(cols[2], "-", "{row}");
    assert!(!t.contains("NaN"), "{t}");
    assert!(
        t.contains("a response below half a count of the simulated sensor has no phase"),
        "{t}"
    );
}
