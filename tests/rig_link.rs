//! End-to-end tests of the rig link over real pseudo-terminals: the emulator on the master
//! side, [`RigLink`] on the slave side, in real time.

use flutterlab::model::Profile;
use flutterlab::rig::emulator::{
    Emulator, EmulatorConfig, EmulatorReport, Faults, Schedule, SyntheticSource,
};
use flutterlab::rig::{LinkConfig, LinkEvent, LinkStats, RigLink};
use flutterlab::sim::channels::{Calibration, Channel};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

struct Run {
    report: EmulatorReport,
    stats: LinkStats,
    events: Vec<LinkEvent>,
}

fn link_path(tag: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("flutterlab-test-{}-{tag}", std::process::id()))
}

/// Runs the emulator for `n` samples at `rate_hz` and reads them with a RigLink.
fn run(tag: &str, rate_hz: f64, n: u64, cfg: EmulatorConfig, timeout: Duration) -> Run {
    let profile = Profile::nata2();
    let cal = Calibration::from_profile(&profile);
    let source = SyntheticSource::new(cal, rate_hz, profile.air.rho_kg_m3, 7);
    let cfg = EmulatorConfig {
        max_samples: Some(n),
        ..cfg
    };
    let mut emu = Emulator::on_pty(Box::new(source), cfg, Some(link_path(tag))).expect("pty");
    let path = emu.path();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let emu_thread = std::thread::spawn(move || emu.run(&s2).expect("emulator runs"));

    let mut lc = LinkConfig::from_profile(path.to_str().unwrap(), 115_200, &profile);
    lc.retry_interval = Duration::from_millis(100);
    let mut link = RigLink::open_with(lc).expect("link opens");
    let mut events = Vec::new();
    let start = Instant::now();
    loop {
        while let Ok(e) = link.events().try_recv() {
            events.push(e);
        }
        let st = link.stats();
        if st.samples + st.samples_lost >= n || start.elapsed() > timeout {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // Let any trailing frame arrive, then stop both ends.
    std::thread::sleep(Duration::from_millis(50));
    while let Ok(e) = link.events().try_recv() {
        events.push(e);
    }
    let stats = link.close();
    stop.store(true, Ordering::SeqCst);
    let report = emu_thread.join().expect("emulator thread");
    Run {
        report,
        stats,
        events,
    }
}

fn samples(events: &[LinkEvent]) -> Vec<flutterlab::sim::channels::Sample> {
    events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::Sample(s) => Some(*s),
            _ => None,
        })
        .collect()
}

#[test]
fn clean_link_loses_nothing_at_2khz() {
    let cfg = EmulatorConfig {
        schedule: Schedule::parse("0:speed=12;0.5:kick=0.004").unwrap(),
        ..EmulatorConfig::default()
    };
    let n = 10_000; // 5 s at 2 kHz
    let r = run("clean", 2000.0, n, cfg, Duration::from_secs(20));
    assert_eq!(r.report.samples_generated, n);
    assert_eq!(r.stats.samples, n, "stats {:?}", r.stats);
    assert_eq!(r.stats.samples_lost, 0);
    assert_eq!(r.stats.frames_bad, 0);
    assert_eq!(r.stats.gaps, 0);
    let s = samples(&r.events);
    assert_eq!(s.len() as u64, n);
    // Times advance by exactly one period.
    for w in s.windows(2) {
        assert!(
            (w[1].t_s - w[0].t_s - 5e-4).abs() < 2e-6,
            "{} {}",
            w[0].t_s,
            w[1].t_s
        );
    }
    // Info arrived, and the pitot channel gives the scheduled tunnel speed.
    assert!(r.events.iter().any(|e| matches!(e, LinkEvent::Info(_))));
    assert!(
        (r.stats.speed_m_s - 12.0).abs() < 0.2,
        "speed {}",
        r.stats.speed_m_s
    );
    let last = s.last().unwrap();
    assert!(last.get(Channel::Plunge).abs() < 0.01);
}

#[test]
fn corrupted_frames_are_exactly_the_ones_lost() {
    let cfg = EmulatorConfig {
        faults: Faults {
            corrupt_rate: 0.01,
            seed: 42,
            ..Faults::default()
        },
        ..EmulatorConfig::default()
    };
    let n = 8_000; // 8 s at 1 kHz
    let r = run("corrupt", 1000.0, n, cfg, Duration::from_secs(25));
    let rep = &r.report;
    assert!(rep.sample_frames_corrupted > 30, "{rep:?}");
    // Every corrupted frame is rejected (one error each), none accepted.
    assert_eq!(r.stats.frames_bad, rep.frames_corrupted, "{:?}", r.stats);
    assert_eq!(r.stats.samples_lost, rep.sample_frames_corrupted);
    assert_eq!(r.stats.samples, n - rep.sample_frames_corrupted);
    // The gaps reported add up to the samples lost.
    let gap_total: u64 = r
        .events
        .iter()
        .map(|e| match e {
            LinkEvent::Gap { lost } => *lost,
            _ => 0,
        })
        .sum();
    assert_eq!(gap_total, rep.sample_frames_corrupted);
    // No corrupted sample passed: every count is what the source could produce (plunge
    // counts from a 0 amplitude oscillation are noise of at most one count).
    for s in samples(&r.events) {
        assert!(s.counts[Channel::Plunge as usize].abs() <= 1, "{s:?}");
    }
}

#[test]
fn dropped_frames_and_garbage_are_counted() {
    let cfg = EmulatorConfig {
        faults: Faults {
            drop_rate: 0.01,
            garbage_rate: 0.02,
            seed: 9,
            ..Faults::default()
        },
        ..EmulatorConfig::default()
    };
    let n = 6_000;
    let r = run("drop", 1000.0, n, cfg, Duration::from_secs(20));
    let rep = &r.report;
    assert!(
        rep.sample_frames_dropped > 20 && rep.garbage_bursts > 40,
        "{rep:?}"
    );
    assert_eq!(r.stats.samples_lost, rep.sample_frames_dropped);
    assert_eq!(r.stats.samples, n - rep.sample_frames_dropped);
    assert!(
        r.stats.frames_bad >= 1,
        "garbage produces rejected runs: {:?}",
        r.stats
    );
}

#[test]
fn disconnect_and_reconnect_counts_the_gap() {
    let cfg = EmulatorConfig {
        disconnect_after: Some(Duration::from_secs(2)),
        disconnect_for: Duration::from_millis(700),
        ..EmulatorConfig::default()
    };
    let n = 6_000;
    let r = run("disc", 1000.0, n, cfg, Duration::from_secs(20));
    let rep = &r.report;
    assert_eq!(rep.disconnects, 1);
    assert!(rep.samples_while_disconnected >= 500, "{rep:?}");
    assert_eq!(r.stats.link_losses, 1, "{:?}", r.stats);
    assert_eq!(r.stats.reconnects, 1);
    assert!(r.stats.samples_lost >= rep.samples_while_disconnected);
    assert_eq!(r.stats.samples + r.stats.samples_lost, n);
    let lost_at = r
        .events
        .iter()
        .position(|e| matches!(e, LinkEvent::LinkLost { .. }))
        .expect("LinkLost event");
    let back_at = r
        .events
        .iter()
        .position(|e| matches!(e, LinkEvent::Reconnected))
        .expect("Reconnected event");
    let gap_at = r
        .events
        .iter()
        .position(|e| matches!(e, LinkEvent::Gap { .. }))
        .expect("Gap event");
    assert!(lost_at < back_at && back_at < gap_at);
    // The stream continued after the gap, with times continuing the device clock.
    let s = samples(&r.events[gap_at..]);
    assert!(s.len() > 1000);
    let before = samples(&r.events[..lost_at]);
    let dt = s[0].t_s - before.last().unwrap().t_s;
    let lost = r.stats.samples_lost as f64;
    assert!(
        (dt - (lost + 1.0) * 1e-3).abs() < 1e-5,
        "dt {dt} lost {lost}"
    );
}

/// The long run: 1 kHz for 30 s through a pty, no fault, no sample lost.
#[test]
fn thirty_seconds_at_1khz_without_loss() {
    let cfg = EmulatorConfig {
        schedule: Schedule::parse("0:speed=11;5:kick=0.005;20:speed=13").unwrap(),
        ..EmulatorConfig::default()
    };
    let n = 30_000;
    let r = run("long", 1000.0, n, cfg, Duration::from_secs(60));
    assert_eq!(r.stats.samples, n, "{:?}", r.stats);
    assert_eq!(r.stats.samples_lost, 0);
    assert_eq!(r.stats.frames_bad, 0);
    assert_eq!(r.stats.events_dropped, 0);
    let s = samples(&r.events);
    assert!((s.last().unwrap().t_s - s[0].t_s - 29.999).abs() < 1e-6);
    assert!((r.stats.speed_m_s - 13.0).abs() < 0.2);
}
