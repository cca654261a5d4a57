//! `flutterlab emulate --pty`: the binary prints its pty path, serves the simulator, and a
//! RigLink reads it; bad arguments are refused with exit status 2.

use flutterlab::model::Profile;
use flutterlab::rig::{LinkConfig, LinkEvent, RigLink};
use flutterlab::sim::channels::Channel;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flutterlab"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn emulate_pty_serves_the_simulator() {
    let link = std::env::temp_dir().join(format!("flutterlab-cli-test-{}", std::process::id()));
    let mut child = bin()
        .args(["emulate", "--pty", "--duration", "6", "--speed", "10"])
        .args(["--schedule", "0.5:kick=0.01", "--link"])
        .arg(&link)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn flutterlab emulate");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert_eq!(line.trim(), link.display().to_string());
    let profile = Profile::nata2();
    let mut rl = RigLink::open_with(LinkConfig::from_profile(line.trim(), 921_600, &profile))
        .expect("open the emulator's pty");
    let start = Instant::now();
    let mut plunge_max: f64 = 0.0;
    let mut n = 0u64;
    let mut info = false;
    while start.elapsed() < Duration::from_secs(3) {
        match rl.events().try_recv() {
            Ok(LinkEvent::Sample(s)) => {
                n += 1;
                plunge_max = plunge_max.max(s.get(Channel::Plunge).abs());
            }
            Ok(LinkEvent::Info(i)) => {
                info = true;
                // The 8 channels and the flap encoder (issue 24).
                assert_eq!(i.channels.len(), 9);
                assert_eq!(i.channels[8].name, "flap");
                assert_eq!(i.sample_rate_hz(), 1000.0);
            }
            Ok(_) => {}
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    }
    let stats = rl.close();
    let _ = child.kill();
    let _ = child.wait();
    assert!(info, "device info received");
    assert!(n > 2000, "samples {n}, stats {stats:?}");
    assert_eq!(stats.samples_lost, 0);
    // The kick of 10 mm shows in the plunge encoder; the pitot gives 10 m/s.
    assert!(plunge_max > 0.005, "plunge max {plunge_max}");
    assert!(
        (stats.speed_m_s - 10.0).abs() < 0.1,
        "speed {}",
        stats.speed_m_s
    );
}

#[test]
fn emulate_refuses_bad_arguments() {
    for (args, needle) in [
        (vec!["emulate"], "--pty"),
        (
            vec!["emulate", "--pty", "--corrupt-rate", "2"],
            "corrupt-rate",
        ),
        (
            vec!["emulate", "--pty", "--schedule", "1:warp=3"],
            "schedule item 1 `1:warp=3`: unknown key `warp`",
        ),
        (vec!["emulate", "--pty", "--model", "magic"], "--model"),
        (vec!["emulate", "--pty", "--speed=-3"], "--speed"),
    ] {
        let out = bin().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
