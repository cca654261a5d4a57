//! The identification through the rig link, on the emulator: the hand's maneuvers scripted in
//! the emulator's schedule (`hold-plunge`, `release`), the locks not sensed by the procedure
//! (as on a rig without lock switches), the samples from the link. The plunge decay step gives
//! the profile's Coulomb friction (2.0 N) as on the built-in simulator.

use flutterlab::model::Profile;
use flutterlab::session::identify::{self as id, Identification, Input, Phase, Step, StepResult};
use flutterlab::session::{Acquisition, LinkSource};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn a_plunge_decay_step_runs_through_the_emulated_rig_link() {
    // A clean link, and one that drops 0.2 % of the frames and corrupts 1 % (the lost samples
    // bridged in the step's data), at once.
    std::thread::scope(|s| {
        let clean = s.spawn(|| plunge_decay_through(&[]));
        let faulty =
            s.spawn(|| plunge_decay_through(&["--drop-rate", "0.002", "--corrupt-rate", "0.01"]));
        let (a, b) = (clean.join().unwrap(), faulty.join().unwrap());
        assert_eq!(a.1, 0, "nothing bridged on a clean link");
        assert!(b.1 > 0, "the faulty link lost samples");
        eprintln!(
            "F_d clean {:.4} N, faulty {:.4} N ({} samples bridged)",
            a.0, b.0, b.1
        );
        assert!(
            (a.0 - b.0).abs() < 0.02 * a.0,
            "clean {} vs faulty {}",
            a.0,
            b.0
        );
    });
}

/// F_d from a plunge decay step through the emulator with `faults`, and the samples bridged.
fn plunge_decay_through(faults: &[&str]) -> (f64, u64) {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("pty");
    let mut emulator = Command::new(env!("CARGO_BIN_EXE_flutterlab"))
        .args(["emulate", "--pty", "--duration", "40"])
        .args([
            "--schedule",
            "0:lock-pitch=on;5:hold-plunge=0.018;7:release=now;10:hold-plunge=-0.015;12:release=now",
        ])
        .args(faults)
        .arg("--link")
        .arg(&link)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(emulator.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let p = Profile::nata2();
    let src = LinkSource::open(line.trim(), 115_200, &p).expect("the link opens");
    let mut acq = Acquisition::new(Box::new(src));
    let mut s = Identification::new(&p, p.rig.sample_rate_hz);
    while s.step() != Step::PlungeDecay {
        s.input(Input::Skip).unwrap();
    }
    let start = Instant::now();
    let mut checks_seen = String::new();
    let mut bridged = 0;
    while start.elapsed() < Duration::from_secs(25) && *s.phase() != Phase::Result {
        std::thread::sleep(Duration::from_millis(20));
        let mut v = Vec::new();
        acq.poll(start.elapsed().as_secs_f64(), |x| v.push(*x));
        let cond = id::conditions(&acq.status());
        assert_eq!(
            cond,
            id::Conditions::default(),
            "locks are not sensed on the rig link"
        );
        for x in &v {
            s.push(x, cond);
        }
        for m in s.take_messages() {
            if m["kind"] == "result" {
                bridged = m["bridged_samples"].as_u64().unwrap();
            }
        }
        if checks_seen.is_empty() && !s.checks().is_empty() {
            checks_seen = s
                .checks()
                .iter()
                .map(|c| c.what.clone())
                .collect::<Vec<_>>()
                .join("; ");
        }
        id::service(&mut acq, &mut s, None, 0.0).unwrap();
        if let Phase::Refused { reason } = s.phase() {
            panic!("refused: {reason}");
        }
    }
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert!(
        checks_seen.contains("pitch lock (not sensed: engage it)"),
        "{checks_seen}"
    );
    let Some(StepResult::PlungeDecay(f)) = s.result(Step::PlungeDecay) else {
        panic!(
            "no result: phase {:?}, progress {:?}",
            s.phase(),
            s.progress()
        );
    };
    assert_eq!(f.releases, 2);
    assert_eq!(f.law, "coulomb");
    let err = (f.f_d.value - 2.0) / 2.0;
    assert!(err.abs() < 0.05, "F_d {:?}", f.f_d);
    assert!(s.warnings().iter().any(|w| w.contains("profile's k_h")));
    (f.f_d.value, bridged)
}
