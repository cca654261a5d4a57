//! Console behaviour driven headless on the deterministic test source: typed entries, events
//! recorded for every control, the quit question, alarms and the bell, freeze, recording
//! failures, replay-only keys.

use flutterlab::analysis::LcoReport;
use flutterlab::model::Axis;
use flutterlab::model::Profile;
use flutterlab::record::{Event as ConsoleEvent, RecordError};
use flutterlab::session::acquisition::RecStatus;
use flutterlab::session::pipeline::RecordSink;
use flutterlab::session::source::{SourceKind, TestSource};
use flutterlab::sim::Sample;
use flutterlab::tui::app::{Config, Modal, View};
use flutterlab::tui::event_loop::{App, Headless};
use flutterlab::tui::keymap;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::cell::RefCell;
use std::rc::Rc;

#[derive(Default)]
struct Log {
    samples: u64,
    events: Vec<(f64, ConsoleEvent)>,
    analyses: u64,
    finished: bool,
}

/// A recorder in memory; fails every write after `fail_after` samples when set.
struct MemorySink {
    log: Rc<RefCell<Log>>,
    fail_after: Option<u64>,
}

impl RecordSink for MemorySink {
    fn write_sample(&mut self, _s: &Sample) -> Result<(), RecordError> {
        let mut l = self.log.borrow_mut();
        if self.fail_after.is_some_and(|n| l.samples >= n) {
            return Err(RecordError::Io {
                path: self.path().into(),
                what: "writing the recording",
                source: std::io::Error::from_raw_os_error(28),
            });
        }
        l.samples += 1;
        Ok(())
    }
    fn write_event(&mut self, t_s: f64, e: &ConsoleEvent) -> Result<(), RecordError> {
        self.log.borrow_mut().events.push((t_s, e.clone()));
        Ok(())
    }
    fn write_analysis(&mut self, _t: f64, _r: &LcoReport) -> Result<(), RecordError> {
        self.log.borrow_mut().analyses += 1;
        Ok(())
    }
    fn bytes_written(&self) -> u64 {
        self.log.borrow().samples * 40
    }
    fn duration_s(&self) -> f64 {
        self.log.borrow().samples as f64 * 1e-3
    }
    fn path(&self) -> String {
        "logs/memory.mcap".into()
    }
    fn finish(self: Box<Self>) -> Result<(), RecordError> {
        self.log.borrow_mut().finished = true;
        Ok(())
    }
}

fn console(fail_after: Option<u64>) -> (Headless<TestBackend>, Rc<RefCell<Log>>) {
    let profile = Profile::nata2();
    let log = Rc::new(RefCell::new(Log::default()));
    let l2 = log.clone();
    let app = App::new(
        Config::default(),
        &profile,
        Box::new(TestSource::new(1000.0)),
    )
    .with_recorder(
        Box::new(move |_src: &str| {
            Ok(Box::new(MemorySink {
                log: l2.clone(),
                fail_after,
            }) as Box<dyn RecordSink>)
        }),
        true,
    );
    (Headless::new(app, TestBackend::new(80, 24)).unwrap(), log)
}

#[test]
fn every_control_is_recorded_as_an_event() {
    let (mut c, log) = console(None);
    c.wait(0.5).unwrap();
    c.key(KeyCode::PageUp);
    c.key(KeyCode::Up);
    c.type_text("s12.5");
    c.key(KeyCode::Enter);
    c.key(KeyCode::Char('k'));
    // Pitch kicks are typed in degrees and recorded in radians.
    c.type_text("J2");
    c.key(KeyCode::Enter);
    c.key(KeyCode::Char('l'));
    c.key(KeyCode::Char('L'));
    c.key(KeyCode::Char('m'));
    c.type_text("nonset seen");
    c.key(KeyCode::Enter);
    c.wait(1.0).unwrap();
    let l = log.borrow();
    let kinds: Vec<&ConsoleEvent> = l.events.iter().map(|(_, e)| e).collect();
    assert_eq!(
        kinds,
        vec![
            // The set-up at the start of the file.
            &ConsoleEvent::SpeedSet { u_m_s: 0.0 },
            &ConsoleEvent::SpeedSet { u_m_s: 1.0 },
            &ConsoleEvent::SpeedSet { u_m_s: 1.1 },
            &ConsoleEvent::SpeedSet { u_m_s: 12.5 },
            &ConsoleEvent::Kick {
                axis: Axis::Plunge,
                size: 0.005
            },
            &ConsoleEvent::Kick {
                axis: Axis::Pitch,
                size: 2f64.to_radians()
            },
            &ConsoleEvent::Lock {
                axis: Axis::Plunge,
                locked: true
            },
            &ConsoleEvent::Lock {
                axis: Axis::Pitch,
                locked: true
            },
            &ConsoleEvent::Command {
                text: "model changed to test-signal-b".into()
            },
            &ConsoleEvent::Marker {
                note: "onset seen".into()
            },
        ]
    );
    // Events carry the sample time; every sample was recorded, the analysis is not (no
    // analyzer here).
    assert_eq!(l.events[0].0, 0.0);
    assert!((l.events[1].0 - 0.5).abs() < 1e-9);
    assert_eq!(l.samples, 1500);
    assert_eq!(c.app.state.markers[0].note, "onset seen");
    assert_eq!(c.app.state.source.speed_m_s, 12.5);
    assert!(c.app.state.source.plunge_locked && c.app.state.source.pitch_locked);
}

#[test]
fn quit_asks_while_recording_and_closes_the_file() {
    let (mut c, log) = console(None);
    c.wait(0.1).unwrap();
    c.key(KeyCode::Char('q'));
    assert_eq!(c.app.state.modal(), Some(&Modal::ConfirmQuit));
    assert!(!c.app.state.quit);
    c.key(KeyCode::Char('x'));
    assert_eq!(c.app.state.modal(), None);
    assert!(!c.app.state.quit);
    c.key(KeyCode::Char('q'));
    c.key(KeyCode::Char('y'));
    assert!(c.app.state.quit);
    c.app.finish();
    assert!(log.borrow().finished);
    assert_eq!(c.app.recordings(), vec!["logs/memory.mcap".to_string()]);
}

#[test]
fn stop_and_start_recording() {
    let (mut c, log) = console(None);
    c.wait(0.1).unwrap();
    c.key(KeyCode::Char('r'));
    assert!(log.borrow().finished);
    assert!(matches!(c.app.state.rec, RecStatus::Off { .. }));
    c.key(KeyCode::Char('q'));
    assert!(c.app.state.quit, "not recording: quit without asking");
    c.app.state.quit = false;
    c.key(KeyCode::Char('r'));
    assert!(c.app.state.recording());
}

#[test]
fn bad_typed_entries_are_refused_with_a_reason() {
    let (mut c, _log) = console(None);
    c.type_text("s");
    c.type_text("abc"); // letters are not taken by a numeric entry
    c.key(KeyCode::Enter);
    assert_eq!(
        c.app.state.message.as_deref(),
        Some("speed not set: nothing typed")
    );
    c.type_text("s99");
    c.key(KeyCode::Enter);
    assert!(c.app.state.message.as_deref().unwrap().contains("refused"));
    c.type_text("K50");
    c.key(KeyCode::Enter);
    assert!(
        c.app
            .state
            .message
            .as_deref()
            .unwrap()
            .contains("larger than the plunge limit")
    );
    c.type_text("s1..2");
    c.key(KeyCode::Enter);
    assert_eq!(
        c.app.state.message.as_deref(),
        Some("speed not set: `1..2` is not a number")
    );
    c.type_text("s5");
    c.key(KeyCode::Esc);
    assert_eq!(c.app.state.source.speed_m_s, 0.0);
}

#[test]
fn alarm_rings_once_per_onset_and_is_recorded() {
    let (mut c, log) = console(None);
    // The test source's LCO is 3 mm per m/s above 10 m/s: 45 mm at 25 m/s, beyond 40 mm.
    c.type_text("s25");
    c.key(KeyCode::Enter);
    c.key(KeyCode::Char('k'));
    c.wait(10.0).unwrap();
    let alarm = c.app.state.alarm().expect("alarm on").0.text.clone();
    assert!(alarm.contains("beyond the 40.0 mm limit"), "{alarm}");
    assert_eq!(c.app.stats.bells, 1, "many crossings, one onset");
    let alarms = log
        .borrow()
        .events
        .iter()
        .filter(|(_, e)| matches!(e, ConsoleEvent::Alarm { .. }))
        .count();
    assert_eq!(alarms, 1);
    // Back to rest: the alarm stays latched until acknowledged, and a status message does
    // not take its place on the alarm line.
    c.key(KeyCode::Char('0'));
    c.wait(15.0).unwrap();
    assert!(c.app.state.alarm().is_some(), "latched");
    let screen = format!("{}", c.backend());
    assert!(
        screen.contains("ALARM") && screen.contains("x ack"),
        "{screen}"
    );
    c.key(KeyCode::Char('x'));
    assert!(c.app.state.alarm().is_none());
    // The log keeps it, acknowledged.
    assert!(
        c.app
            .state
            .log
            .iter()
            .any(|e| e.acknowledged && e.text.contains("40.0 mm"))
    );
    // A new onset rings again and latches again.
    c.type_text("s25");
    c.key(KeyCode::Enter);
    c.key(KeyCode::Char('k'));
    c.wait(10.0).unwrap();
    assert_eq!(c.app.stats.bells, 2);
}

#[test]
fn a_failed_write_stops_recording_with_an_alarm() {
    let (mut c, log) = console(Some(300));
    c.wait(1.0).unwrap();
    assert_eq!(log.borrow().samples, 300);
    assert!(
        log.borrow().finished,
        "the file is closed and stays readable"
    );
    match &c.app.state.rec {
        RecStatus::Failed { reason, .. } => {
            assert!(reason.contains("No space left"), "{reason}")
        }
        r => panic!("still recording: {r:?}"),
    }
    assert!(
        c.app
            .state
            .alarm()
            .unwrap()
            .0
            .text
            .contains("recording stopped")
    );
    assert_eq!(c.app.stats.bells, 1);
    // Acquisition goes on.
    assert_eq!(c.app.stats.samples, 1000);
}

#[test]
fn freeze_keeps_the_picture_while_acquisition_goes_on() {
    let (mut c, log) = console(None);
    c.wait(1.0).unwrap();
    c.key(KeyCode::Char('f'));
    let frozen_at = c.app.state.shown_trace().last().unwrap().t_s;
    c.wait(2.0).unwrap();
    assert_eq!(c.app.state.shown_trace().last().unwrap().t_s, frozen_at);
    assert!((c.app.state.t_s - 3.0).abs() < 1e-9);
    assert_eq!(log.borrow().samples, 3000);
    c.key(KeyCode::Char('f'));
    assert!((c.app.state.shown_trace().last().unwrap().t_s - 3.0).abs() < 1e-9);
}

#[test]
fn view_keys_zoom_scale_and_phase() {
    let (mut c, _log) = console(None);
    assert_eq!(c.app.state.display.window_s, 10.0);
    for _ in 0..5 {
        c.key(KeyCode::Char('+'));
    }
    assert_eq!(c.app.state.display.window_s, 2.0);
    for _ in 0..10 {
        c.key(KeyCode::Char('-'));
    }
    assert_eq!(c.app.state.display.window_s, 60.0);
    c.key(KeyCode::Char('a'));
    assert!(!c.app.state.display.autoscale);
    c.key(KeyCode::Char('p'));
    assert_eq!(c.app.state.display.view, View::Phase);
}

#[test]
fn playback_keys_say_they_are_for_replay() {
    let (mut c, _log) = console(None);
    c.app.state.message = None;
    // Right moves the cursor of a frozen display on the live screen, not a replay's seek
    c.key(KeyCode::Right);
    let m = c.app.state.message.take().unwrap_or_default();
    assert!(
        m.contains("frozen display") && m.contains("f freezes"),
        "{m}"
    );
    c.key(KeyCode::Char(' '));
    assert_eq!(c.app.state.message, None);
    assert!(
        keymap::bindings_for(flutterlab::tui::app::ScreenKind::Live, SourceKind::Sim)
            .iter()
            .all(|b| b.help != "play / pause")
    );
}

#[test]
fn frames_are_capped_and_coalesced() {
    let (mut c, _log) = console(None);
    c.wait(10.0).unwrap();
    // 20 fps over 10 s of samples.
    assert_eq!(c.app.stats.frames, 200);
}

#[test]
fn a_runaway_simulator_trips_the_rig_and_the_console_stays_responsive() {
    use flutterlab::analysis::lco::LcoAnalyzer;
    use flutterlab::model::{AeroKind, AeroModel, ModelConfig};
    use flutterlab::session::SimSource;
    let profile = Profile::nata2();
    let log = Rc::new(RefCell::new(Log::default()));
    let l2 = log.clone();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let app = App::new(
        Config::default(),
        &profile,
        Box::new(SimSource::new(&profile, model)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(&profile, 1000.0)))
    .with_recorder(
        Box::new(move |_src: &str| {
            Ok(Box::new(MemorySink {
                log: l2.clone(),
                fail_after: None,
            }) as Box<dyn RecordSink>)
        }),
        true,
    );
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    // 50 m/s, the simulator's top speed, far past flutter; a kick.
    c.type_text("s50");
    c.key(KeyCode::Enter);
    c.key(KeyCode::Char('k'));
    c.wait(5.0).unwrap();
    let alarm = c.app.state.alarm().expect("alarm on").0.text.clone();
    assert!(
        alarm.contains("simulated rig tripped") && alarm.contains("stop"),
        "{alarm}"
    );
    let screen = format!("{}", c.backend());
    assert!(screen.contains("U 0.0 m/s"), "tunnel shut down:\n{screen}");
    let tripped =
        log.borrow().events.iter().any(
            |(_, e)| matches!(e, ConsoleEvent::Alarm { message } if message.contains("tripped")),
        );
    assert!(tripped, "the trip is recorded");
    // The clock went on: 5 s of samples arrived, and the console still answers its keys.
    assert!(
        log.borrow().samples >= 4_900,
        "{} samples",
        log.borrow().samples
    );
    c.key(KeyCode::Char('q'));
    c.key(KeyCode::Char('y'));
    assert!(c.app.state.quit);
}

/// A source that goes silent between two console times (a link that stops delivering).
struct Silent {
    inner: TestSource,
    from_s: f64,
    to_s: f64,
}

impl flutterlab::session::Source for Silent {
    fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz()
    }
    fn poll(&mut self, now_s: f64, out: &mut Vec<Sample>) {
        let mut all = Vec::new();
        self.inner.poll(now_s, &mut all);
        out.extend(
            all.into_iter()
                .filter(|s| s.t_s < self.from_s || s.t_s >= self.to_s),
        );
    }
    fn control(
        &mut self,
        c: &flutterlab::session::Control,
    ) -> Result<(), flutterlab::session::ControlError> {
        self.inner.control(c)
    }
    fn status(&self) -> flutterlab::session::SourceStatus {
        self.inner.status()
    }
}

#[test]
fn numbers_of_a_silent_source_are_marked_stale_with_their_age() {
    let profile = Profile::nata2();
    let app = App::new(
        Config::default(),
        &profile,
        Box::new(Silent {
            inner: TestSource::new(1000.0),
            from_s: 2.0,
            to_s: 6.0,
        }),
    )
    .with_analyzer(Box::new(flutterlab::analysis::LcoAnalyzer::new(
        &profile, 1000.0,
    )))
    .recording_off("test");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    c.type_text("s13");
    c.key(KeyCode::Enter);
    c.key(KeyCode::Char('k'));
    c.wait(1.9).unwrap();
    assert_eq!(c.app.state.stale_s, None, "current while samples arrive");
    c.wait(2.0).unwrap();
    c.draw_now().unwrap();
    let age = c.app.state.stale_s.expect("stale after 2 s of silence");
    assert!((age - 1.9).abs() < 0.05, "{age}");
    let screen = format!("{}", c.backend());
    assert!(screen.contains("STALE 1.9 s"), "{screen}");
    // Samples again: current again.
    c.wait(2.5).unwrap();
    c.draw_now().unwrap();
    assert_eq!(c.app.state.stale_s, None);
    assert!(!format!("{}", c.backend()).contains("STALE"));
}

#[test]
fn a_marker_on_a_replay_is_refused_not_dropped() {
    // Issue 14: markers typed during a replay were shown and then lost with the session. A
    // replay does not write its recording, so the key says so instead.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let profile = Profile::nata2();
    {
        let mut rec = flutterlab::record::Recorder::create(&path, &profile, "test").unwrap();
        let mut src = TestSource::new(1000.0);
        let mut out = Vec::new();
        flutterlab::session::Source::poll(&mut src, 1.0, &mut out);
        for s in &out {
            rec.write_sample(s).unwrap();
        }
        rec.finish().unwrap();
    }
    let replay = flutterlab::session::ReplaySource::open(&path).unwrap();
    let app = App::new(Config::default(), &profile, Box::new(replay)).recording_off("replay");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    // The key is not offered on the replay screen (footer and help), and does nothing there.
    assert!(
        keymap::active_bindings(&c.app.state)
            .iter()
            .all(|b| b.action != flutterlab::tui::Action::MarkerEntry)
    );
    c.key(KeyCode::Char('n'));
    assert_eq!(c.app.state.modal(), None, "no note prompt");
    assert!(c.app.state.markers.is_empty());
    // Were it asked for anyway, the console says why instead of dropping the marker later.
    flutterlab::tui::update(&mut c.app.state, flutterlab::tui::Action::MarkerEntry);
    assert_eq!(c.app.state.modal(), None);
    assert!(
        c.app
            .state
            .message
            .as_deref()
            .unwrap()
            .contains("not saved on a replay"),
        "{:?}",
        c.app.state.message
    );
}

#[test]
fn the_live_traces_get_the_controls_and_markers_as_they_are_recorded() {
    // Issue 14: kicks, speed changes and markers are drawn on the live traces too.
    use flutterlab::record::MarkKind;
    let (mut c, log) = console(None);
    c.wait(0.5).unwrap();
    c.type_text("s13");
    c.key(KeyCode::Enter);
    c.wait(0.2).unwrap();
    c.key(KeyCode::Char('k'));
    c.wait(0.2).unwrap();
    c.key(KeyCode::Char('n'));
    c.type_text("onset");
    c.key(KeyCode::Enter);
    c.wait(0.2).unwrap();
    let marks: Vec<_> = c
        .app
        .state
        .chart_marks()
        .iter()
        .map(|m| (m.kind, m.label.clone()))
        .collect();
    assert_eq!(
        marks,
        [
            (MarkKind::Speed, "speed 13.0 m/s".to_string()),
            (MarkKind::Kick, "plunge kick 5.0 mm".to_string()),
            (MarkKind::Marker, "marker: onset".to_string()),
        ],
        "the speed at the recording's start is not a mark"
    );
    // At the times the recording has them.
    let recorded: Vec<f64> = log
        .borrow()
        .events
        .iter()
        .filter(|(_, e)| !matches!(e, ConsoleEvent::ModelChanged { .. }))
        .skip(1)
        .map(|(t, _)| *t)
        .collect();
    let drawn: Vec<f64> = c.app.state.chart_marks().iter().map(|m| m.t_s).collect();
    assert_eq!(recorded, drawn);
    let screen = format!("{}", c.backend());
    // each mark's letter tops its tick on the plunge chart's first row (the text beside it
    // only where the trace leaves the cells empty)
    let top = screen.lines().nth(4).unwrap_or_default();
    for letter in ['U', 'K', 'M'] {
        assert!(
            top.contains(letter),
            "{letter} not on the first row: {screen}"
        );
    }
}
