//! The trailing-edge flap on the rig link (issue 24): the `flap` command over a real
//! pseudo-terminal with the emulator in this process (the simulator's servo behind it), the
//! device's watchdog, a rig without a flap (`--no-flap`), an old 8-channel device, and the
//! device's command parser fed damaged frames and random bytes (the flap never moves).
//!
//! No wall-clock limits are asserted: waits have generous bounds and the assertions are on
//! the samples' values and the counters.

use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::rig::emulator::{DeviceModel, Emulator, EmulatorConfig, EmulatorReport, Faults};
use flutterlab::rig::protocol::{Body, Command, Frame, encode_to_vec};
use flutterlab::rig::sim_device::SimDevice;
use flutterlab::rig::{LinkConfig, RigError, RigLink};
use flutterlab::session::{Control, ControlError, LinkSource, Source};
use flutterlab::sim::Sample;
use flutterlab::sim::channels::Channel;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

struct Running {
    path: String,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<EmulatorReport>>,
}

impl Running {
    /// Stops the emulator and returns its report.
    fn finish(mut self) -> EmulatorReport {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.take().unwrap().join().expect("emulator thread")
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn link_path(tag: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("flutterlab-flap-test-{}-{tag}", std::process::id()))
}

fn flap_sim() -> Box<dyn DeviceModel> {
    Box::new(SimDevice::new(
        &Profile::nata2_flap(),
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
    ))
}

fn start(tag: &str, source: Box<dyn DeviceModel>, cfg: EmulatorConfig) -> Running {
    let mut emu = Emulator::on_pty(source, cfg, Some(link_path(tag))).expect("pty");
    let path = emu.path().to_str().unwrap().to_string();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let thread = std::thread::spawn(move || emu.run(&s2).expect("emulator runs"));
    Running {
        path,
        stop,
        thread: Some(thread),
    }
}

fn open(path: &str) -> LinkSource {
    let p = Profile::nata2_flap();
    let mut cfg = LinkConfig::from_profile(path, 921_600, &p);
    cfg.retry_interval = Duration::from_millis(50);
    let mut src = LinkSource::open_with(cfg, &p).expect("link opens");
    src.wait_for_status(Duration::from_secs(5))
        .expect("a status frame");
    src
}

/// Polls for up to `s` seconds (a bound, not a limit asserted) until `done`; calls `each`
/// every 5 ms (to send commands) and returns every sample.
fn run_for(
    src: &mut LinkSource,
    s: f64,
    mut each: impl FnMut(&mut LinkSource, &[Sample]),
    mut done: impl FnMut(&LinkSource, &[Sample]) -> bool,
) -> Vec<Sample> {
    let t0 = Instant::now();
    let mut all = Vec::new();
    while t0.elapsed().as_secs_f64() < s {
        let mut out = Vec::new();
        src.poll(0.0, &mut out);
        all.extend(out);
        each(src, &all);
        if done(src, &all) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    all
}

fn flap(s: &Sample) -> f64 {
    s.get(Channel::Flap)
}

const RES: f64 = 1.5339807878856412e-3;

#[test]
fn the_flap_follows_its_command_over_the_emulator_with_the_servo_lag() {
    let emu = start("follow", flap_sim(), EmulatorConfig::default());
    let mut src = open(&emu.path);
    assert!(
        src.has_flap(),
        "the emulator's simulator has the profile's flap"
    );
    // Some samples at rest first: the flap reads centred.
    let rest = run_for(&mut src, 10.0, |_, _| {}, |_, all| all.len() >= 100);
    assert!(rest.len() >= 100 && rest.iter().all(|s| flap(s).abs() < RES));
    let cmd = 0.1;
    let n0 = rest.len();
    let all = run_for(
        &mut src,
        20.0,
        |src, _| src.control(&Control::Flap { command_rad: cmd }).unwrap(),
        |_, all| all.len() >= n0 + 400,
    );
    let after: Vec<f64> = all.iter().map(flap).collect();
    // It gets there (within the encoder's resolution) ...
    let tail = &after[after.len() - 100..];
    assert!(
        tail.iter().all(|b| (b - cmd).abs() <= 2.0 * RES),
        "the flap settles at the command: {:?}",
        &tail[..5]
    );
    // ... not at once: the servo lags (a 25 Hz second-order servo, 6 rad/s rate limit: the
    // 0.1 rad step takes at least 16 samples at 1 kHz), and never faster than the rate
    // limit (6 mrad a sample, plus the encoder's quantisation).
    let moving = after
        .iter()
        .filter(|b| **b > RES && **b < cmd - 2.0 * RES)
        .count();
    assert!(moving >= 10, "samples in transit: {moving}");
    let fastest = after
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert!(fastest <= 6.0e-3 + 2.0 * RES, "fastest step {fastest} rad");
    let stats = src.link_stats().unwrap();
    assert!(stats.flap_commands_sent > 0);
    assert!(stats.loop_latency.count > 0 && stats.loop_latency.max_us > 0.0);
    drop(src);
    let report = emu.finish();
    assert!(report.flap_commands > 0 && report.flap_refused == 0);
}

#[test]
fn the_watchdog_centres_the_flap_when_the_commands_stop() {
    let emu = start("watchdog", flap_sim(), EmulatorConfig::default());
    let mut src = open(&emu.path);
    let cmd = -0.08;
    let held = run_for(
        &mut src,
        20.0,
        |src, _| src.control(&Control::Flap { command_rad: cmd }).unwrap(),
        |_, all| all.len() > 300 && (flap(all.last().unwrap()) - cmd).abs() <= 2.0 * RES,
    );
    assert!((flap(held.last().unwrap()) - cmd).abs() <= 2.0 * RES);
    assert!(!src.rig_status().unwrap().watchdog);
    // The host stops sending (as if its loop stalled): the device's watchdog (50 ms) takes
    // the flap back to centre, at the rate limit, and says so in its status.
    let after = run_for(
        &mut src,
        20.0,
        |_, _| {},
        |src, all| {
            all.len() > 200
                && src.rig_status().is_some_and(|s| s.watchdog)
                && all.last().is_some_and(|s| flap(s).abs() < RES)
        },
    );
    assert!(src.rig_status().unwrap().watchdog, "status bit 6");
    assert!(flap(after.last().unwrap()).abs() < RES, "centred");
    let fastest = after
        .windows(2)
        .map(|w| (flap(&w[1]) - flap(&w[0])).abs())
        .fold(0.0, f64::max);
    assert!(
        fastest <= 6.0e-3 + 2.0 * RES,
        "at the rate limit: {fastest} rad a sample"
    );
    let in_transit = after
        .iter()
        .filter(|s| flap(s) < -RES && flap(s) > cmd + 2.0 * RES)
        .count();
    assert!(
        in_transit >= 5,
        "not a jump: {in_transit} samples in transit"
    );
    // A new command clears the bit (0: nothing for the watchdog to watch when the link
    // closes).
    run_for(
        &mut src,
        20.0,
        |src, _| src.control(&Control::Flap { command_rad: 0.0 }).unwrap(),
        |src, _| src.rig_status().is_some_and(|s| !s.watchdog),
    );
    assert!(!src.rig_status().unwrap().watchdog);
    drop(src);
    let report = emu.finish();
    assert_eq!(report.watchdog_trips, 1);
}

#[test]
fn a_cut_link_centres_the_flap_seen_after_the_reconnection() {
    let cfg = EmulatorConfig {
        disconnect_after: Some(Duration::from_millis(1500)),
        disconnect_for: Duration::from_millis(500),
        ..EmulatorConfig::default()
    };
    let emu = start("cut2", flap_sim(), cfg);
    let mut src = open(&emu.path);
    let cmd = 0.12;
    // Commands until the link is lost; none after (the host gave up on it).
    let mut lost = false;
    let all = run_for(
        &mut src,
        30.0,
        |src, _| {
            if !lost && src.link_stats().unwrap().connected {
                let _ = src.control(&Control::Flap { command_rad: cmd });
            } else {
                lost = true;
            }
        },
        |src, all| {
            src.link_stats().unwrap().reconnects > 0
                && src.rig_status().is_some_and(|s| s.watchdog)
                && all.last().is_some_and(|s| flap(s).abs() < RES)
        },
    );
    let held = all
        .iter()
        .filter(|s| (flap(s) - cmd).abs() <= 2.0 * RES)
        .count();
    assert!(
        held > 100,
        "the flap held the command before the cut: {held}"
    );
    assert!(
        flap(all.last().unwrap()).abs() < RES,
        "centred after the cut"
    );
    assert!(src.rig_status().unwrap().watchdog);
    drop(src);
    assert!(emu.finish().watchdog_trips >= 1);
}

#[test]
fn no_flap_refuses_the_command_at_the_host_and_at_the_device() {
    let cfg = EmulatorConfig {
        flap: false,
        ..EmulatorConfig::default()
    };
    let emu = start("noflap", flap_sim(), cfg);
    let mut src = open(&emu.path);
    assert!(!src.has_flap());
    assert!(!src.rig_status().unwrap().has_flap);
    let e = src
        .control(&Control::Flap { command_rad: 0.05 })
        .unwrap_err();
    assert!(matches!(e, ControlError::NotHere { .. }), "{e:?}");
    assert!(e.to_string().contains("status bit 5 clear"), "{e}");
    drop(src);
    // The link itself refuses it too (the command is never written).
    let p = Profile::nata2_flap();
    let mut link = RigLink::open_with(LinkConfig::from_profile(&emu.path, 921_600, &p)).unwrap();
    let t0 = Instant::now();
    while link.stats().status.is_none() && t0.elapsed() < Duration::from_secs(10) {
        while link.events().try_recv().is_ok() {}
        std::thread::sleep(Duration::from_millis(10));
    }
    let e = link.send(Command::flap_rad(0.05).unwrap()).unwrap_err();
    assert!(matches!(e, RigError::Refused { .. }), "{e:?}");
    assert!(e.to_string().contains("has no flap"), "{e}");
    assert!(!link.has_flap());
    drop(link);
    let report = emu.finish();
    assert_eq!(report.flap_commands, 0);
    assert_eq!(report.flap_command_rad, 0.0);
}

#[test]
fn the_device_refuses_a_flap_command_when_it_has_no_flap() {
    let cfg = EmulatorConfig {
        flap: false,
        ..EmulatorConfig::default()
    };
    let mut emu = Emulator::on_pty(flap_sim(), cfg, Some(link_path("noflap-dev"))).unwrap();
    let f = Frame {
        seq: 3,
        body: Body::Command(Command::flap_rad(0.1).unwrap()),
    };
    emu.receive(&encode_to_vec(&f).unwrap());
    assert_eq!(emu.report().flap_refused, 1);
    assert_eq!(emu.report().flap_commands, 0);
    assert_eq!(emu.flap_command_rad(), 0.0);
}

/// A flap command's wire form, each byte damaged in turn, cut short, and buried in garbage:
/// none reaches the flap; the intact frame does (so the check can fail).
#[test]
fn damaged_frames_never_produce_a_flap_command() {
    let mut emu = Emulator::on_pty(
        flap_sim(),
        EmulatorConfig::default(),
        Some(link_path("damaged")),
    )
    .unwrap();
    let good = encode_to_vec(&Frame {
        seq: 9,
        body: Body::Command(Command::flap_rad(0.1).unwrap()),
    })
    .unwrap();
    for i in 0..good.len() - 1 {
        for flip in [0x01u8, 0x80, 0xff, 0x5a] {
            let mut bad = good.clone();
            bad[i] ^= flip;
            // (A flip into 0 is a delimiter that cuts the frame in two: still not a flap.)
            emu.receive(&bad);
            emu.receive(&[0]);
        }
    }
    for cut in 1..good.len() - 1 {
        emu.receive(&good[..cut]);
        emu.receive(&[0]);
    }
    emu.receive(&[0x13, 0x37, 0xff, 0x01, 0x00, 0xaa]);
    assert_eq!(emu.report().flap_commands, 0, "{:?}", emu.report());
    assert_eq!(emu.flap_command_rad(), 0.0);
    emu.receive(&[0]);
    emu.receive(&good);
    assert_eq!(emu.report().flap_commands, 1);
    assert!((emu.flap_command_rad() - 0.1).abs() < 1e-9);
}

/// Fuzz: random bytes to the device's command parser never move the flap (a random run would
/// have to pass COBS, a CRC-32, the version and the layout).
#[test]
fn random_bytes_to_the_device_never_move_the_flap() {
    use proptest::prelude::*;
    use proptest::test_runner::{Config, TestRunner};
    let emu = std::cell::RefCell::new(
        Emulator::on_pty(
            flap_sim(),
            EmulatorConfig::default(),
            Some(link_path("fuzz")),
        )
        .unwrap(),
    );
    let mut runner = TestRunner::new(Config {
        cases: 2000,
        ..Config::default()
    });
    // Zeros are common in the bytes so that many short "frames" are tried.
    let byte = prop_oneof![Just(0u8), any::<u8>(), Just(0x1b), Just(0x01)];
    runner
        .run(&proptest::collection::vec(byte, 0..300), |bytes| {
            let mut e = emu.borrow_mut();
            e.receive(&bytes);
            prop_assert_eq!(e.report().flap_commands, 0);
            prop_assert_eq!(e.flap_command_rad(), 0.0);
            Ok(())
        })
        .unwrap();
}

/// The device streams damaged and garbage frames to the host: the host never sends a flap
/// command of its own.
#[test]
fn corrupt_and_garbage_frames_from_the_device_never_produce_a_flap_command() {
    let cfg = EmulatorConfig {
        faults: Faults {
            corrupt_rate: 0.05,
            garbage_rate: 0.05,
            drop_rate: 0.0,
            seed: 7,
        },
        ..EmulatorConfig::default()
    };
    let emu = start("faults", flap_sim(), cfg);
    let mut src = open(&emu.path);
    let all = run_for(&mut src, 20.0, |_, _| {}, |_, all| all.len() >= 1000);
    assert!(all.len() >= 1000);
    assert!(all.iter().all(|s| flap(s).abs() < RES));
    let stats = src.link_stats().unwrap();
    assert!(stats.frames_bad > 0, "the faults were injected");
    assert_eq!(stats.flap_commands_sent, 0);
    drop(src);
    let report = emu.finish();
    assert_eq!(report.flap_commands, 0);
    assert_eq!(report.watchdog_trips, 0);
}

#[test]
fn an_old_device_with_eight_channels_still_connects_without_a_flap() {
    let cfg = EmulatorConfig {
        channels: 8,
        ..EmulatorConfig::default()
    };
    // The plain profile's simulator: no flap, 8 channels declared and sent.
    let p = Profile::nata2();
    let dev = SimDevice::new(
        &p,
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
    );
    let emu = start("old", Box::new(dev), cfg);
    let mut src = open(&emu.path);
    let all = run_for(&mut src, 20.0, |_, _| {}, |_, all| all.len() >= 200);
    assert!(all.len() >= 200, "samples from the 8-channel device");
    let stats = src.link_stats().unwrap();
    assert_eq!(stats.device.as_ref().unwrap().channels.len(), 8);
    assert_eq!(stats.malformed, 0, "its samples are not dropped");
    assert!(
        !stats.flap_channel,
        "the flap channel is absent, not a measured 0"
    );
    assert!(!src.has_flap());
    let e = src
        .control(&Control::Flap { command_rad: 0.05 })
        .unwrap_err();
    assert!(e.to_string().contains("has no flap"), "{e}");
}
