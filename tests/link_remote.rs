//! The remote commands over a real pseudo-terminal, the emulator in this process: the
//! simulator takes tunnel-speed and kick (status bits 3 and 4) and answers a value the rig
//! refuses with a bad argument, which the link source raises as an alarm naming the command
//! and the result; a device without them (`EmulatorConfig::remote` off, or the synthetic
//! signals) clears the bits and answers refused, and the link source refuses the controls
//! naming the missing capability.

use flutterlab::model::{AeroKind, AeroModel, Axis, ModelConfig, Profile};
use flutterlab::rig::emulator::{DeviceModel, Emulator, EmulatorConfig, SyntheticSource};
use flutterlab::rig::protocol::kind;
use flutterlab::rig::sim_device::SimDevice;
use flutterlab::rig::{AckResult, Command, LinkConfig, LinkEvent, RigLink};
use flutterlab::session::{Control, ControlError, LinkSource, Remote, Source};
use flutterlab::sim::channels::{Calibration, Channel};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

struct Running {
    path: String,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Drop for Running {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn start(tag: &str, source: Box<dyn DeviceModel>, remote: bool) -> Running {
    let link = std::env::temp_dir().join(format!(
        "flutterlab-remote-test-{}-{tag}",
        std::process::id()
    ));
    let cfg = EmulatorConfig {
        remote,
        ..EmulatorConfig::default()
    };
    let mut emu = Emulator::on_pty(source, cfg, Some(link)).expect("pty");
    let path = emu.path().to_str().unwrap().to_string();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let thread = std::thread::spawn(move || {
        emu.run(&s2).expect("emulator runs");
    });
    Running {
        path,
        stop,
        thread: Some(thread),
    }
}

fn sim() -> Box<dyn DeviceModel> {
    let p = Profile::nata2();
    Box::new(SimDevice::new(
        &p,
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
    ))
}

/// Polls `src` for up to `s` seconds until `done` says so; returns the samples.
fn poll_until(
    src: &mut LinkSource,
    s: f64,
    mut done: impl FnMut(&mut LinkSource, &[flutterlab::sim::Sample]) -> bool,
) -> Vec<flutterlab::sim::Sample> {
    let t0 = Instant::now();
    let mut all = Vec::new();
    while t0.elapsed().as_secs_f64() < s {
        let mut out = Vec::new();
        src.poll(0.0, &mut out);
        all.extend(out);
        if done(src, &all) {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    all
}

#[test]
fn the_simulator_takes_the_speed_and_the_kicks_and_refusals_raise_alarms() {
    let emu = start("sim", sim(), true);
    let p = Profile::nata2();
    let mut src = LinkSource::open(&emu.path, 921_600, &p).expect("link opens");
    let st = src
        .wait_for_status(Duration::from_secs(2))
        .expect("a status");
    assert!(st.takes_tunnel_speed && st.takes_kick, "{st:?}");
    assert_eq!(src.remote(), Remote::ALL);
    src.control(&Control::SetSpeed(13.0)).unwrap();
    src.control(&Control::Kick {
        axis: Axis::Plunge,
        size: 0.006,
    })
    .unwrap();
    // The pitot reads 13 m/s and the plunge is displaced towards 6 mm.
    let rho = p.air.rho_kg_m3;
    let all = poll_until(&mut src, 3.0, |_, all| {
        all.iter().any(|s| {
            flutterlab::sim::channels::speed_from_pitot(s.get(Channel::Pitot), rho) > 12.9
                && s.get(Channel::Plunge) > 0.005
        })
    });
    assert!(
        all.iter().any(|s| s.get(Channel::Plunge) > 0.005
            && flutterlab::sim::channels::speed_from_pitot(s.get(Channel::Pitot), rho) > 12.9),
        "{} samples",
        all.len()
    );
    // Out of the protocol's range: refused here, nothing sent.
    assert!(matches!(
        src.control(&Control::SetSpeed(70.0)),
        Err(ControlError::OutOfRange { .. })
    ));
    // Beyond the stops, and above the profile's tunnel range: the device says bad argument.
    src.control(&Control::Kick {
        axis: Axis::Plunge,
        size: 0.5,
    })
    .unwrap();
    src.control(&Control::SetSpeed(55.0)).unwrap();
    let mut alarms = Vec::new();
    poll_until(&mut src, 3.0, |src, _| {
        while let Some(a) = src.take_alarm() {
            alarms.push(a);
        }
        alarms.len() >= 2
    });
    assert_eq!(alarms.len(), 2, "{alarms:?}");
    assert!(
        alarms[0].starts_with("the rig did not carry out kick (command ")
            && alarms[0].ends_with("result 1, bad argument"),
        "{alarms:?}"
    );
    assert!(
        alarms[1].starts_with("the rig did not carry out tunnel-speed")
            && alarms[1].ends_with("result 1, bad argument"),
        "{alarms:?}"
    );
    // Locks and holds stay at the wing.
    assert!(matches!(
        src.control(&Control::Lock {
            axis: Axis::Pitch,
            locked: true
        }),
        Err(ControlError::NotHere { .. })
    ));
}

#[test]
fn a_device_without_fan_control_or_kicker_clears_the_bits_and_refuses() {
    let p = Profile::nata2();
    let synthetic = Box::new(SyntheticSource::new(
        Calibration::from_profile(&p),
        1000.0,
        p.air.rho_kg_m3,
        3,
    ));
    for (tag, source, remote) in [
        ("off", sim(), false),
        ("synthetic", synthetic as Box<dyn DeviceModel>, true),
    ] {
        let emu = start(tag, source, remote);
        let mut src = LinkSource::open(&emu.path, 921_600, &p).expect("link opens");
        let st = src
            .wait_for_status(Duration::from_secs(2))
            .expect("a status");
        assert!(!st.takes_tunnel_speed && !st.takes_kick, "{tag}: {st:?}");
        assert_eq!(src.remote(), Remote::NONE);
        assert_eq!(
            src.remote().missing(),
            ["tunnel-speed (status bit 3)", "kick (status bit 4)"]
        );
        let e = src
            .control(&Control::SetSpeed(13.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("does not take tunnel-speed (status bit 3 clear)"),
            "{tag}: {e}"
        );
        let e = src
            .control(&Control::Kick {
                axis: Axis::Plunge,
                size: 0.006,
            })
            .unwrap_err()
            .to_string();
        assert!(e.contains("does not take kick (no kicker"), "{tag}: {e}");
        drop(src);
        // Sent anyway: the device answers refused (result 2).
        let mut lc = LinkConfig::from_profile(&emu.path, 921_600, &p);
        lc.retry_interval = Duration::from_millis(100);
        let mut link = RigLink::open_with(lc).expect("link opens");
        link.send(Command::tunnel_speed_m_s(13.0).unwrap()).unwrap();
        link.send(Command::kick_si(Axis::Pitch, 0.02).unwrap())
            .unwrap();
        let t0 = Instant::now();
        let mut acks = Vec::new();
        while acks.len() < 2 && t0.elapsed() < Duration::from_secs(3) {
            while let Ok(e) = link.events().try_recv() {
                if let LinkEvent::Ack(a) = e
                    && matches!(a.command_kind, kind::TUNNEL_SPEED | kind::KICK)
                {
                    acks.push(a);
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        assert_eq!(acks.len(), 2, "{tag}: {acks:?}");
        assert!(
            acks.iter().all(|a| a.result == AckResult::Refused),
            "{tag}: {acks:?}"
        );
        link.close();
    }
}
