//! Replay seeks (issue 14): a page at a time, to the next and previous event or marker, to a
//! typed time (and the reasons a typed time is refused), to the start and the end; the marks
//! a replay draws. Headless, on a 30 s recording of the deterministic test source.

use flutterlab::model::{Axis, Profile};
use flutterlab::record::{Event, Recorder};
use flutterlab::session::{Health, ReplaySource, Source, TestSource};
use flutterlab::tui::app::{Config, parse_time};
use flutterlab::tui::event_loop::{App, Headless};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::path::Path;

/// 30 s at 1 kHz (29.999 s of playback): speed 13 m/s at 2 s, a 5 mm kick at 5 s, a marker at 12.5 s, a pitch lock
/// at 20 s.
fn recording(path: &Path) {
    let profile = Profile::nata2();
    let mut rec = Recorder::create(path, &profile, "test").unwrap();
    let mut src = TestSource::new(1000.0);
    let mut out = Vec::new();
    // A source gives at most a quarter second a poll.
    for k in 1..=120 {
        src.poll(f64::from(k) * 0.25, &mut out);
    }
    // Events at 2 s etc. of playback (the first sample is at 1 ms).
    let t0 = out[0].t_s;
    let mut events = vec![
        (2.0, Event::SpeedSet { u_m_s: 13.0 }),
        (
            5.0,
            Event::Kick {
                axis: Axis::Plunge,
                size: 0.005,
            },
        ),
        (
            12.5,
            Event::Marker {
                note: "LCO onset".into(),
            },
        ),
        (
            20.0,
            Event::Lock {
                axis: Axis::Pitch,
                locked: true,
            },
        ),
    ]
    .into_iter()
    .peekable();
    for s in &out {
        rec.write_sample(s).unwrap();
        while let Some((t, e)) = events.next_if(|(t, _)| s.t_s >= t0 + *t) {
            rec.write_event(t0 + t, &e).unwrap();
        }
    }
    rec.finish().unwrap();
}

/// The console on the recording, paused at the start.
fn console(path: &Path) -> Headless<TestBackend> {
    let src = ReplaySource::open(path).unwrap();
    let profile = src.profile().clone();
    let app = App::new(Config::default(), &profile, Box::new(src)).recording_off("replay");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    c.key(KeyCode::Char(' '));
    c.wait(0.1).unwrap();
    c
}

/// The position of the source itself (not what the screen was told), s.
fn position(c: &Headless<TestBackend>) -> f64 {
    match c.app.acquisition().status().health {
        Health::Replay { position_s, .. } => position_s,
        h => panic!("not a replay: {h:?}"),
    }
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

fn message(c: &Headless<TestBackend>) -> String {
    c.app.state.message.clone().unwrap_or_default()
}

fn press(c: &mut Headless<TestBackend>, code: KeyCode) {
    c.key(code);
    c.wait(0.05).unwrap();
}

#[test]
fn pages_and_the_ends() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    recording(&path);
    let mut c = console(&path);
    press(&mut c, KeyCode::Home);
    assert_eq!(position(&c), 0.0);
    // A page is the trace window (10 s by default; `-` makes it 20 s).
    press(&mut c, KeyCode::PageDown);
    assert_eq!(position(&c), 10.0);
    press(&mut c, KeyCode::Char('-'));
    press(&mut c, KeyCode::PageDown);
    assert!((position(&c) - 29.999).abs() < 1e-6, "{}", position(&c));
    press(&mut c, KeyCode::PageUp);
    assert!((position(&c) - 9.999).abs() < 1e-6, "{}", position(&c));
    press(&mut c, KeyCode::Home);
    assert_eq!(position(&c), 0.0);
    press(&mut c, KeyCode::PageUp);
    assert_eq!(position(&c), 0.0, "clamped at the start");
    press(&mut c, KeyCode::End);
    assert!((position(&c) - 29.999).abs() < 1e-6, "{}", position(&c));
    // The traces show the signal before the end again.
    assert!(c.app.state.display.trace.len() > 1000);
}

#[test]
fn next_and_previous_event_or_marker() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    recording(&path);
    let mut c = console(&path);
    press(&mut c, KeyCode::Home);
    let mut seen = Vec::new();
    for _ in 0..4 {
        press(&mut c, KeyCode::Char(']'));
        seen.push(((position(&c) * 1e6).round() / 1e6, message(&c)));
    }
    assert_eq!(
        seen,
        [
            (2.0, "next: speed 13.0 m/s at 2.000 s".to_string()),
            (5.0, "next: plunge kick 5.0 mm at 5.000 s".to_string()),
            (12.5, "next: marker: LCO onset at 12.500 s".to_string()),
            (20.0, "next: pitch locked at 20.000 s".to_string()),
        ]
    );
    press(&mut c, KeyCode::Char(']'));
    assert!(near(position(&c), 20.0), "nothing after the last");
    assert_eq!(
        message(&c),
        "no event or marker after 20.0 s (the recording ends at 30.0 s)"
    );
    press(&mut c, KeyCode::Char('['));
    assert!(near(position(&c), 12.5));
    assert_eq!(message(&c), "previous: marker: LCO onset at 12.500 s");
    press(&mut c, KeyCode::Char('['));
    press(&mut c, KeyCode::Char('['));
    assert!(near(position(&c), 2.0));
    press(&mut c, KeyCode::Char('['));
    assert!(near(position(&c), 2.0));
    assert_eq!(message(&c), "no event or marker before 2.0 s");
    // The help lists the keys.
    press(&mut c, KeyCode::Char('?'));
    let screen = format!("{}", c.backend());
    for want in [
        "next event or marker",
        "go to a typed time",
        "seek a page (window) on",
    ] {
        assert!(screen.contains(want), "help lacks `{want}`:\n{screen}");
    }
}

fn go_to(c: &mut Headless<TestBackend>, text: &str) {
    press(c, KeyCode::Char('g'));
    assert!(
        matches!(
            c.app.state.modal(),
            Some(flutterlab::tui::app::Modal::SeekTime(_))
        ),
        "{:?}",
        c.app.state.modal()
    );
    c.type_text(text);
    press(c, KeyCode::Enter);
    assert_eq!(c.app.state.modal(), None);
}

#[test]
fn a_typed_time_and_the_reasons_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    recording(&path);
    let mut c = console(&path);
    go_to(&mut c, "0:12.5");
    assert_eq!(position(&c), 12.5);
    assert_eq!(message(&c), "to 12.5 s of 30.0 s");
    go_to(&mut c, "7");
    assert_eq!(position(&c), 7.0);
    for (typed, why) in [
        ("99:99", "time 99:99: seconds must be below 60"),
        ("200", "time 200: the recording ends at 30.0 s"),
        ("1:00", "time 1:00: the recording ends at 30.0 s"),
        (
            "1:2:3",
            "time 1:2:3: type seconds (e.g. 75.5) or m:ss (e.g. 1:15.5)",
        ),
        (":5", "time :5: `` is not a number of minutes"),
        // Letters are not taken by the prompt: nothing is typed.
        ("abc", "no seek: nothing typed"),
    ] {
        go_to(&mut c, typed);
        assert!(message(&c).starts_with(why), "{typed}: {}", message(&c));
        assert_eq!(position(&c), 7.0, "{typed} moved the replay");
    }
    // Esc leaves the prompt without a seek.
    press(&mut c, KeyCode::Char('g'));
    c.type_text("3");
    press(&mut c, KeyCode::Esc);
    assert_eq!(position(&c), 7.0);
}

#[test]
fn typed_times() {
    assert_eq!(parse_time("75.5"), Ok(75.5));
    assert_eq!(parse_time(" 1:15.5 "), Ok(75.5));
    assert_eq!(parse_time("0:00"), Ok(0.0));
    assert_eq!(parse_time("10:05"), Ok(605.0));
    assert_eq!(
        parse_time("2:60"),
        Err("seconds must be below 60".to_string())
    );
    assert!(parse_time("").unwrap_err().contains("nothing typed"));
    assert!(parse_time("1..2").unwrap_err().contains("`1..2`"));
    assert!(parse_time("-3").is_err());
}

#[test]
fn a_replay_draws_its_marks_and_no_live_ones() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    recording(&path);
    let mut c = console(&path);
    go_to(&mut c, "9");
    let kinds: Vec<_> = c.app.state.chart_marks().iter().map(|m| m.kind).collect();
    use flutterlab::record::MarkKind::*;
    assert_eq!(kinds, [Speed, Kick, Marker, Lock]);
    let screen = format!("{}", c.backend());
    assert!(screen.contains("U speed 13.0 m/s"), "{screen}");
    assert!(screen.contains("K plunge kick"), "{screen}");
}

/// 40 s at 1 kHz: a 16 mm, 2.99 Hz LCO (pitch 6.5 deg) for the first 20 s, then the wing at
/// rest at zero.
fn lco_then_rest(path: &Path) {
    use flutterlab::sim::{Calibration, Channel, N_CHANNELS, Sample};
    let profile = Profile::nata2();
    let cal = Calibration::from_profile(&profile);
    let mut rec = Recorder::create(path, &profile, "test").unwrap();
    for k in 1..=40_000 {
        let t = f64::from(k) / 1000.0;
        let w = std::f64::consts::TAU * 2.99 * t;
        let on = if t < 20.0 { 1.0 } else { 0.0 };
        let mut v = [0.0; N_CHANNELS];
        v[Channel::Plunge as usize] = on * 0.016 * w.sin();
        v[Channel::Pitch as usize] = on * 0.1128 * (w + 0.6).sin();
        let counts: [i32; N_CHANNELS] = std::array::from_fn(|i| cal.counts(i, v[i]));
        rec.write_sample(&Sample::from_counts(t, counts, &cal))
            .unwrap();
    }
    rec.finish().unwrap();
}

/// The LCO panel's state and plunge amplitude (mm), and the sample time it was taken at.
fn panel(c: &Headless<TestBackend>) -> (String, f64) {
    let v = c.app.state.lco.as_ref().expect("an analysis on the panel");
    (v.state.name().to_string(), v.plunge_amplitude_m * 1e3)
}

#[test]
fn a_seek_restarts_the_analysis_on_the_data_at_the_new_time() {
    // Issue 21: after End, Home, `[`/`]`, a rate change or `g`, the panel read "at rest h 0.00
    // mm" for the rest of the replay while the traces showed the LCO: the analysis skipped the
    // samples before the last one it had (or the panel was not refreshed until the replay got
    // back past the time it left).
    use flutterlab::analysis::lco::LcoAnalyzer;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lco.mcap");
    lco_then_rest(&path);
    let src = ReplaySource::open(&path).unwrap();
    let profile = src.profile().clone();
    let app = App::new(Config::default(), &profile, Box::new(src))
        .with_analyzer(Box::new(LcoAnalyzer::new(&profile, 1000.0)))
        .recording_off("replay");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    let lco = |c: &Headless<TestBackend>, what: &str| {
        let (state, h) = panel(c);
        assert_eq!(state, "LCO", "{what}: {state} h {h:.2} mm\n{}", c.backend());
        assert!((h - 16.0).abs() < 0.2, "{what}: h {h:.2} mm");
    };
    let at_rest = |c: &Headless<TestBackend>, what: &str| {
        let (state, h) = panel(c);
        assert_eq!(state, "at rest", "{what}: {state} h {h:.2} mm");
    };
    // Playing from the start: the LCO.
    c.wait(10.0).unwrap();
    lco(&c, "10 s in");
    // To 35 s: the analysis runs on the minute before (the LCO's end, then 15 s at rest).
    go_to(&mut c, "35");
    c.wait(0.2).unwrap();
    at_rest(&c, "g 35");
    // Home and play on: the LCO again, as soon as the analysis has seen it.
    press(&mut c, KeyCode::Home);
    c.wait(10.0).unwrap();
    lco(&c, "Home, then 10 s");
    // End (at rest there), then Space plays the recording again from its start.
    press(&mut c, KeyCode::End);
    c.wait(0.2).unwrap();
    at_rest(&c, "End");
    press(&mut c, KeyCode::Char(' '));
    c.wait(10.0).unwrap();
    lco(&c, "End, Space, then 10 s");
    // A rate change and a page back: the LCO still.
    press(&mut c, KeyCode::Char('>'));
    c.wait(2.0).unwrap();
    press(&mut c, KeyCode::PageUp);
    c.wait(5.0).unwrap();
    lco(&c, "2x, a page back, 5 s");
    // The strip says so too.
    let screen = format!("{}", c.backend());
    assert!(screen.contains(" LCO  h 1"), "{screen}");
}

#[test]
fn a_bring_to_rest_is_not_called_a_kick_of_zero() {
    // Issue 21: replay `]` named a sweep's bring-to-rest (a kick of 0) "plunge kick 0.0 mm".
    let mark = |size: f64| {
        Event::Kick {
            axis: Axis::Plunge,
            size,
        }
        .mark(1.0)
        .unwrap()
        .label
    };
    assert_eq!(mark(0.0), "plunge brought to rest at zero");
    assert_eq!(mark(0.005), "plunge kick 5.0 mm");
}
