//! The console on the rig link (`tui::rig_source`), fed by a scripted device on a real
//! pseudo-terminal: the test writes every frame itself (device info, status, samples with
//! chosen sequence numbers), closes the device side to lose the link and opens a new one to
//! bring it back, and reads the commands the console sends. The header's link health and the
//! link-lost alarm are snapshotted (the lines above the charts), and the start command is
//! checked to be sent again after the reconnect.
//!
//! Waits are for the link's reader thread to pass on what was written (real time, with a
//! timeout); nothing is timed. The console itself runs headless on its virtual clock, and it
//! draws from the data alone, so the snapshots do not depend on how fast the link was.

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::Profile;
use flutterlab::rig::protocol::encode_frame;
use flutterlab::rig::{
    Body, ChannelInfo, Command, Decoder, DeviceInfo, Frame, LinkConfig, RawSample, RigStatus,
};
use flutterlab::session::LinkSource;
use flutterlab::session::source::Health;
use flutterlab::sim::{Calibration, Channel, N_CHANNELS};
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless};
use ratatui::backend::TestBackend;
use serialport::{SerialPort, TTYPort};
use std::io::{ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const RATE_HZ: f64 = 1000.0;
const WAIT: Duration = Duration::from_secs(20);

/// The device end of the link: the master of a pty whose slave the link opens through a
/// symlink (re-pointed on a reconnect, as the emulator does).
struct Device {
    master: TTYPort,
    _slave: TTYPort,
    /// Next sequence number per frame type: info, sample, status.
    seq: [u32; 3],
    decoder: Decoder,
}

impl Device {
    fn open(link: &Path) -> Device {
        let (mut master, slave) = TTYPort::pair().expect("a pseudo-terminal");
        master.set_timeout(Duration::from_millis(20)).unwrap();
        let name = slave.name().expect("slave name");
        let tmp = link.with_extension("new");
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&name, &tmp).unwrap();
        std::fs::rename(&tmp, link).unwrap();
        Device {
            master,
            _slave: slave,
            seq: [0; 3],
            decoder: Decoder::new(),
        }
    }

    /// Continues the sequence numbers of an earlier connection (the same device).
    fn continuing(mut self, seq: [u32; 3]) -> Device {
        self.seq = seq;
        self
    }

    fn send(&mut self, body: Body) {
        let ti = match body {
            Body::Info(_) => 0,
            Body::Sample(_) => 1,
            _ => 2,
        };
        let frame = Frame {
            seq: self.seq[ti],
            body,
        };
        self.seq[ti] += 1;
        let mut out = Vec::new();
        encode_frame(&frame, &mut out).unwrap();
        let mut pos = 0;
        let start = Instant::now();
        while pos < out.len() {
            match self.master.write(&out[pos..]) {
                Ok(n) => pos += n,
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {
                    assert!(start.elapsed() < WAIT, "the link does not read");
                }
                Err(e) => panic!("device write: {e}"),
            }
        }
    }

    fn hello(&mut self, cal: &Calibration) {
        self.send(Body::Info(DeviceInfo {
            firmware: [1, 0, 0],
            sample_rate_mhz: (RATE_HZ * 1000.0) as u32,
            channels: Channel::ALL
                .iter()
                .map(|c| ChannelInfo {
                    name: c.name().to_string(),
                    unit: c.unit().to_string(),
                    scale: cal.scale[*c as usize],
                    offset: cal.offset[*c as usize],
                })
                .collect(),
        }));
        self.send(Body::Status(RigStatus {
            streaming: true,
            ..RigStatus::default()
        }));
    }

    /// Samples `k0..k0 + n` of a steady 2.8 Hz oscillation at 12 m/s (device time k ms).
    fn samples(&mut self, cal: &Calibration, k0: u64, n: u64) {
        for k in k0..k0 + n {
            let t = k as f64 / RATE_HZ;
            let w = std::f64::consts::TAU * 2.8 * t;
            let mut v = [0.0; N_CHANNELS];
            v[Channel::Plunge as usize] = 0.008 * w.sin();
            v[Channel::Pitch as usize] = 0.05 * (w + 0.5).sin();
            v[Channel::Pitot as usize] = 0.5 * 1.225 * 12.0 * 12.0;
            v[Channel::Sniffer as usize] = cal.offset[Channel::Sniffer as usize];
            let counts: Vec<i32> = (0..N_CHANNELS).map(|i| cal.counts(i, v[i])).collect();
            self.send(Body::Sample(RawSample::new(k * 1000, &counts)));
        }
    }

    /// Reads what the link has sent so far (waiting at most the port's timeout) and appends
    /// the commands to `got`.
    fn read_commands(&mut self, got: &mut Vec<Command>) {
        let mut buf = [0u8; 256];
        match self.master.read(&mut buf) {
            Ok(n) => self.decoder.feed(&buf[..n], |r| {
                if let Ok(Frame {
                    body: Body::Command(c),
                    ..
                }) = r
                {
                    got.push(c);
                }
            }),
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {}
            Err(e) => panic!("device read: {e}"),
        }
    }
}

/// Steps the console (which passes link events on, and answers a reconnect) while the device
/// reads commands, until `done` holds for those read; returns them.
fn commands_until(
    dev: &mut Device,
    c: &mut Headless<TestBackend>,
    done: impl Fn(&[Command]) -> bool,
) -> Vec<Command> {
    let mut got = Vec::new();
    let start = Instant::now();
    while !done(&got) {
        assert!(start.elapsed() < WAIT, "commands so far: {got:?}");
        c.wait(0.01).unwrap();
        dev.read_commands(&mut got);
    }
    got
}

fn starts(c: &[Command]) -> usize {
    c.iter().filter(|c| **c == Command::Start).count()
}

/// The link health the header shows, as (up, samples, lost, reconnects).
fn health(c: &Headless<TestBackend>) -> (bool, u64, u64, u64) {
    match c.app.state.source.health {
        Health::Link {
            up,
            samples,
            lost,
            reconnects,
            ..
        } => (up, samples, lost, reconnects),
        ref h => panic!("not a link: {h:?}"),
    }
}

/// Steps the console on its virtual clock until it has taken `samples` samples in all and
/// `done` holds for the link health (the link's counters run ahead of the samples it has
/// handed over).
fn wait_for(
    c: &mut Headless<TestBackend>,
    what: &str,
    samples: u64,
    done: impl Fn((bool, u64, u64, u64)) -> bool,
) {
    let start = Instant::now();
    while !(c.app.stats.samples == samples && done(health(c))) {
        assert!(
            start.elapsed() < WAIT,
            "{what}: health {:?}; screen:\n{}",
            health(c),
            c.backend()
        );
        c.wait(0.01).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    c.draw_now().unwrap();
}

/// The header and alarm lines (above the charts), with the digits of the link's folder
/// (`/tmp/flutterlab-rig-NNNNNNN`, the test's pid) masked.
fn head(c: &Headless<TestBackend>) -> String {
    let text = format!("{}", c.backend())
        .lines()
        .take(3)
        .collect::<Vec<_>>()
        .join("\n");
    match text.split_once(DIR_PREFIX) {
        Some((a, b)) => {
            let digits = b.chars().take_while(|ch| ch.is_ascii_digit()).count();
            format!("{a}{DIR_PREFIX}{}{}", "#".repeat(digits), &b[digits..])
        }
        None => text,
    }
}

const DIR_PREFIX: &str = "/tmp/flutterlab-rig-";

/// A folder of fixed length for the link (the header shows the port's path, shortened to fit
/// the width, so its length must not vary from run to run).
struct LinkDir(PathBuf);

impl LinkDir {
    /// A folder of its own for a test that snapshots no header (the tests run at once).
    fn for_test(tag: &str) -> LinkDir {
        let dir = PathBuf::from(format!("{DIR_PREFIX}{:07}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        LinkDir(dir)
    }

    fn new() -> LinkDir {
        let dir = PathBuf::from(format!("{DIR_PREFIX}{:07}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        LinkDir(dir)
    }
}

impl Drop for LinkDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn console_on_the_rig_link_shows_health_alarms_a_lost_link_and_restarts_after_reconnect() {
    let profile = Profile::nata2();
    let cal = Calibration::from_profile(&profile);
    let dir = LinkDir::new();
    let link = dir.0.join("rig");
    for (w, h) in [(80u16, 24u16), (120, 40)] {
        let mut dev = Device::open(&link);
        // The device falls silent between the test's steps, for as long as this machine takes
        // to run them: the link is lost here by closing the port, never by a silence timeout.
        let mut cfg = LinkConfig::from_profile(link.to_str().unwrap(), 921_600, &profile);
        cfg.silence_timeout = Duration::from_secs(3600);
        let rig = LinkSource::open_with(cfg, &profile).expect("opens");
        let app = App::new(Config::default(), &profile, Box::new(rig))
            .with_analyzer(Box::new(LcoAnalyzer::new(&profile, RATE_HZ)))
            .recording_off("--no-record");
        let mut c = Headless::new(app, TestBackend::new(w, h)).unwrap();

        // On opening: the console sets the rate and starts the stream.
        let cmds = commands_until(&mut dev, &mut c, |c| starts(c) >= 2);
        assert!(
            cmds.contains(&Command::SetRate {
                millihertz: 1_000_000
            }),
            "{cmds:?}"
        );
        dev.hello(&cal);
        dev.samples(&cal, 0, 3000);
        wait_for(&mut c, "3 s of samples", 3000, |(up, n, _, _)| {
            up && n == 3000
        });
        let s = head(&c);
        assert!(
            s.contains("link up: 100.0% lost 0 crc 0 reconnects 0"),
            "{s}"
        );
        assert!(s.contains("[rig]") && s.contains("U 12.0 m/s"), "{s}");
        assert!(c.app.state.alarm().is_none());
        insta::assert_snapshot!(format!("rig_link_up_{w}x{h}"), s);

        // The device goes away: LINK DOWN in the header and the alarm.
        let seq = dev.seq;
        drop(dev);
        let _ = std::fs::remove_file(&link);
        wait_for(&mut c, "link down", 3000, |(up, _, _, _)| !up);
        // The alarm is raised on the poll that finds the link down, or the next.
        let start = Instant::now();
        while c.app.state.alarm().is_none() {
            assert!(
                start.elapsed() < WAIT,
                "no alarm after the link went down:\n{}",
                c.backend()
            );
            c.wait(0.01).unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
        c.draw_now().unwrap();
        let s = head(&c);
        assert!(s.contains("LINK DOWN"), "{s}");
        let alarm = c.app.state.alarm().expect("an alarm").0.text.clone();
        assert!(alarm.starts_with("rig link lost: "), "{alarm}");
        insta::assert_snapshot!(format!("rig_link_lost_{w}x{h}"), s);

        // It comes back (a new pty at the same path) a minute later, 60,000 samples on: the
        // console starts the stream again, and the missing samples count as lost. (The session
        // timeline keeps the longer of the device's gap and the wall time the link was silent;
        // a minute is longer than this test ever takes, so the times shown do not depend on
        // how fast the machine is.)
        // On the new connection the link asks for the device info and starts the stream, and
        // the console, told of the reconnect, sends Start once more.
        let mut dev = Device::open(&link).continuing(seq);
        let cmds = commands_until(&mut dev, &mut c, |c| starts(c) >= 2);
        assert_eq!(
            cmds,
            [Command::RequestInfo, Command::Start, Command::Start],
            "after the reconnect"
        );
        dev.seq[1] += 60_000;
        dev.hello(&cal);
        dev.samples(&cal, 63_000, 1000);
        wait_for(&mut c, "back with 1 s more", 4000, |(up, n, _, re)| {
            up && n == 4000 && re == 1
        });
        let (_, _, lost, _) = health(&c);
        assert_eq!(lost, 60_000);
        let s = head(&c);
        assert!(
            s.contains("link up: 6.2% lost 60000 crc 0 reconnects 1"),
            "{s}"
        );
        insta::assert_snapshot!(format!("rig_link_back_{w}x{h}"), s);
        drop(c);
        drop(dev);
        let _ = std::fs::remove_file(&link);
    }
}

/// The footer line (the last row).
fn footer(c: &Headless<TestBackend>) -> String {
    format!("{}", c.backend())
        .lines()
        .last()
        .unwrap_or_default()
        .to_string()
}

/// Steps the console until `done` holds for its state (real time, with a timeout).
fn until(c: &mut Headless<TestBackend>, what: &str, done: impl Fn(&Headless<TestBackend>) -> bool) {
    let start = Instant::now();
    while !done(c) {
        assert!(start.elapsed() < WAIT, "{what}:\n{}", c.backend());
        c.wait(0.01).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    c.draw_now().unwrap();
}

#[test]
fn kicks_on_the_rig_where_the_device_takes_them_and_why_not_where_not() {
    // Issue 21: on a rig whose status says it has the kicker, `k` did nothing and said nothing.
    use flutterlab::model::Axis;
    use ratatui::crossterm::event::KeyCode;
    let profile = Profile::nata2();
    let cal = Calibration::from_profile(&profile);
    let dir = LinkDir::for_test("kicks");
    let link = dir.0.join("rig");
    let mut dev = Device::open(&link);
    let mut cfg = LinkConfig::from_profile(link.to_str().unwrap(), 921_600, &profile);
    cfg.silence_timeout = Duration::from_secs(3600);
    let rig = LinkSource::open_with(cfg, &profile).expect("opens");
    let app = App::new(Config::default(), &profile, Box::new(rig)).recording_off("--no-record");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    commands_until(&mut dev, &mut c, |c| starts(c) >= 2);
    // A device without a kicker (status bit 4 clear): the key says why not, the footer does
    // not offer it, and nothing is sent.
    dev.hello(&cal);
    dev.samples(&cal, 0, 500);
    wait_for(&mut c, "samples", 500, |(up, n, _, _)| up && n == 500);
    assert!(!footer(&c).contains("kick"), "{}", footer(&c));
    c.key(KeyCode::Char('k'));
    let said = c.app.state.message.clone().unwrap_or_default();
    assert_eq!(
        said,
        "a kick is not available on the rig: the device does not take kick (no kicker, status \
         bit 4 clear): kicks are done by hand at the wing"
    );
    let mut got = Vec::new();
    for _ in 0..20 {
        c.wait(0.01).unwrap();
        dev.read_commands(&mut got);
    }
    assert!(
        !got.iter().any(|c| matches!(c, Command::Kick { .. })),
        "{got:?}"
    );
    // The status now says a kicker is fitted (the emulator's): offered, and sent.
    dev.send(Body::Status(RigStatus {
        streaming: true,
        takes_kick: true,
        ..RigStatus::default()
    }));
    until(&mut c, "the kicker in the status", |c| {
        c.app.state.remote.kick
    });
    assert!(footer(&c).contains("k/j kick"), "{}", footer(&c));
    c.key(KeyCode::Char('k'));
    assert_eq!(
        c.app.state.message.as_deref(),
        Some("plunge kick 5.0 mm"),
        "{}",
        c.backend()
    );
    let cmds = commands_until(&mut dev, &mut c, |c| {
        c.iter().any(|c| matches!(c, Command::Kick { .. }))
    });
    assert!(
        cmds.contains(&Command::Kick {
            axis: Axis::Plunge,
            size: 5000
        }),
        "{cmds:?}"
    );
    // A typed pitch kick, in degrees, goes as microradians.
    c.key(KeyCode::Char('J'));
    c.type_text("1");
    c.key(KeyCode::Enter);
    let cmds = commands_until(&mut dev, &mut c, |c| {
        c.iter().any(|c| matches!(c, Command::Kick { .. }))
    });
    assert!(
        cmds.contains(&Command::Kick {
            axis: Axis::Pitch,
            size: 17453
        }),
        "{cmds:?}"
    );
}

#[test]
fn a_rig_restarted_on_the_same_link_is_said_to_have_restarted() {
    // Issue 21: an emulator killed and started again on the same link gave no "rig restarted"
    // message, and the note read "device time 13.499 s after 13.498 s". Here the first rig's
    // clock runs from 5 s (the console came after it started), the second's from 1 s, both
    // counting their frames from 0.
    let profile = Profile::nata2();
    let cal = Calibration::from_profile(&profile);
    let dir = LinkDir::for_test("restart");
    let link = dir.0.join("rig");
    let mut dev = Device::open(&link);
    let mut cfg = LinkConfig::from_profile(link.to_str().unwrap(), 921_600, &profile);
    cfg.silence_timeout = Duration::from_secs(3600);
    let rig = LinkSource::open_with(cfg, &profile).expect("opens");
    let app = App::new(Config::default(), &profile, Box::new(rig))
        .with_analyzer(Box::new(LcoAnalyzer::new(&profile, RATE_HZ)))
        .recording_off("--no-record");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    commands_until(&mut dev, &mut c, |c| starts(c) >= 2);
    dev.hello(&cal);
    dev.samples(&cal, 5000, 2000);
    wait_for(&mut c, "the first rig", 2000, |(up, n, _, _)| {
        up && n == 2000
    });
    drop(dev);
    let _ = std::fs::remove_file(&link);
    wait_for(&mut c, "link down", 2000, |(up, _, _, _)| !up);
    // A new rig at the same path: its frames numbered from 0, its clock at 1 s.
    let mut dev = Device::open(&link);
    commands_until(&mut dev, &mut c, |c| starts(c) >= 2);
    dev.hello(&cal);
    dev.samples(&cal, 1000, 1500);
    wait_for(&mut c, "the second rig", 3500, |(up, n, _, re)| {
        up && n == 3500 && re == 1
    });
    let stats = c.app.acquisition().link_stats().unwrap();
    assert_eq!((stats.restarts, stats.samples_lost), (1, 0), "{stats:?}");
    let notes: Vec<&str> = c
        .app
        .state
        .log
        .iter()
        .map(|e| e.text.as_str())
        .filter(|t| t.contains("link epoch"))
        .collect();
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0].starts_with(
            "rig restarted (its sample counter back at 0): link epoch 1, the rig's clock went \
             from 6.999 s back to 1.000 s; that sample is session time "
        ),
        "{}",
        notes[0]
    );
    // The log view (h) has it whole at 80 columns, wrapped, not cut.
    let note = notes[0].to_string();
    c.key(ratatui::crossterm::event::KeyCode::Char('h'));
    c.draw_now().unwrap();
    let screen = format!("{}", c.backend());
    let joined = screen
        .lines()
        // the log's box spans columns 2 to 77 at 80: its text is columns 3 to 76
        .map(|l| {
            l.trim_matches('"')
                .chars()
                .skip(3)
                .take(74)
                .collect::<String>()
                .trim()
                .to_string()
        })
        .collect::<Vec<_>>()
        .join(" ");
    assert!(joined.contains(&note), "{note}\n{screen}");
    // Time went on: every sample of the second rig after the first's.
    let last = c.app.state.display.trace.last().unwrap().t_s;
    assert!(last >= 3.499 - 1e-9, "last sample at {last} s");
}
