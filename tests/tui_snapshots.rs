//! Snapshots of named multi-step console scenarios at 80x24 and 120x40, driven headless:
//! TestBackend, scripted keys, a virtual clock and the seeded simulator, so frames are
//! deterministic (the header shows sample time, never the wall clock).

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::record::Recorder;
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless, Step};
use flutterlab::tui::pipeline::RecordSink;
use flutterlab::tui::replay_source::ReplaySource;
use flutterlab::tui::sim_source::SimSource;
use flutterlab::tui::source::TestSource;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::path::Path;

const SIZES: [(u16, u16); 2] = [(80, 24), (120, 40)];

fn sim_app(profile: &Profile) -> App {
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    App::new(
        Config::default(),
        profile,
        Box::new(SimSource::new(profile, model)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(
        profile,
        profile.rig.sample_rate_hz,
    )))
}

fn sim_console(w: u16, h: u16) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    Headless::new(
        sim_app(&profile).recording_off("--no-record"),
        TestBackend::new(w, h),
    )
    .unwrap()
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

/// Runs a scenario at both sizes and snapshots each final screen as `<name>_<w>x<h>`.
fn scenario(name: &str, steps: &[Step]) -> Vec<Headless<TestBackend>> {
    SIZES
        .iter()
        .map(|&(w, h)| {
            let mut c = sim_console(w, h);
            c.run(steps).unwrap();
            insta::assert_snapshot!(format!("{name}_{w}x{h}"), screen(&c));
            c
        })
        .collect()
}

fn speed(u: &str) -> Vec<Step> {
    vec![
        Step::Key(KeyCode::Char('s')),
        Step::Type(u.into()),
        Step::Key(KeyCode::Enter),
    ]
}

#[test]
fn at_rest() {
    for c in scenario("at_rest", &[Step::Wait(3.0)]) {
        let s = screen(&c);
        assert!(s.contains("U 0.0 m/s") && s.contains("t 3.000 s"), "{s}");
    }
}

#[test]
fn lco_at_13_after_a_5mm_kick() {
    let mut steps = speed("13");
    steps.push(Step::Key(KeyCode::Char('k')));
    steps.push(Step::Wait(20.0));
    for c in scenario("lco_13ms_kick5mm", &steps) {
        let lco = c.app.state.lco.expect("analysis on screen");
        assert_eq!(lco.state.label(), "LCO", "{lco:?}");
    }
}

#[test]
fn alarm_beyond_a_limit() {
    let mut steps = speed("20");
    steps.push(Step::Key(KeyCode::Char('K')));
    steps.push(Step::Type("30".into()));
    steps.push(Step::Key(KeyCode::Enter));
    steps.push(Step::Wait(6.0));
    for c in scenario("alarm", &steps) {
        assert!(c.app.state.alarm.is_some(), "{}", screen(&c));
        assert!(c.app.stats.bells >= 1);
        // The LCO panel says so too, not "LCO" between the peaks.
        assert!(screen(&c).contains("OVER LIMIT"), "{}", screen(&c));
    }
}

#[test]
fn frozen_with_a_marker() {
    let mut steps = speed("13");
    steps.extend([
        Step::Key(KeyCode::Char('k')),
        Step::Wait(4.0),
        Step::Key(KeyCode::Char('n')),
        Step::Type("growing, 13 m/s".into()),
        Step::Key(KeyCode::Enter),
        Step::Wait(1.0),
        Step::Key(KeyCode::Char('f')),
        Step::Wait(3.0),
    ]);
    for c in scenario("frozen_marker", &steps) {
        assert!(c.app.state.frozen.is_some());
        assert_eq!(c.app.state.markers.len(), 1);
    }
}

#[test]
fn help_overlay() {
    for c in scenario("help", &[Step::Wait(0.5), Step::Key(KeyCode::Char('?'))]) {
        let s = screen(&c);
        for b in flutterlab::tui::keymap::bindings_for(flutterlab::tui::SourceKind::Sim) {
            assert!(s.contains(b.help), "help lacks `{}`:\n{s}", b.help);
        }
    }
}

#[test]
fn terminal_too_small_then_resized() {
    let mut c = sim_console(50, 12);
    c.run(&[Step::Wait(0.5)]).unwrap();
    insta::assert_snapshot!("too_small_50x12", screen(&c));
    assert!(screen(&c).contains("Terminal too small"));
    c.run(&[Step::Resize(80, 24), Step::Wait(0.5)]).unwrap();
    assert!(screen(&c).contains("flutterlab [sim]"));
}

#[test]
fn test_source_at_13() {
    // The deterministic test source (no simulator): the layer's own check of the layout.
    let profile = Profile::nata2();
    let app = App::new(
        Config {
            ascii: true,
            ..Config::default()
        },
        &profile,
        Box::new(TestSource::new(1000.0)),
    )
    .recording_off("--no-record");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    let mut steps = speed("13");
    steps.extend([Step::Key(KeyCode::Char('k')), Step::Wait(12.0)]);
    c.run(&steps).unwrap();
    // --ascii: every cell 7-bit, borders and chart axes included.
    let text = screen(&c);
    assert!(
        text.is_ascii(),
        "non-ASCII: {:?}",
        text.chars().filter(|c| !c.is_ascii()).collect::<String>()
    );
    insta::assert_snapshot!("test_source_ascii_80x24", text);
}

/// Records 12 s of the simulator (speed 13 m/s, a kick, two markers) to `path`.
fn make_recording(path: &Path) {
    let profile = Profile::nata2();
    let p = path.to_path_buf();
    let prof = profile.clone();
    let app = sim_app(&profile).with_recorder(
        Box::new(move |src: &str| {
            Recorder::create(&p, &prof, src)
                .map(|r| Box::new(r) as Box<dyn RecordSink>)
                .map_err(|e| e.to_string())
        }),
        true,
    );
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    let mut steps = speed("13");
    steps.extend([
        Step::Key(KeyCode::Char('k')),
        Step::Wait(3.0),
        Step::Key(KeyCode::Char('n')),
        Step::Type("kick".into()),
        Step::Key(KeyCode::Enter),
        Step::Wait(6.0),
        Step::Key(KeyCode::Char('n')),
        Step::Type("steady".into()),
        Step::Key(KeyCode::Enter),
        Step::Wait(3.0),
    ]);
    c.run(&steps).unwrap();
    c.app.finish();
}

#[test]
fn replay() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    make_recording(&path);
    for (w, h) in SIZES {
        let src = ReplaySource::open(&path).unwrap();
        let profile = src.profile().clone();
        let app = App::new(Config::default(), &profile, Box::new(src))
            .with_analyzer(Box::new(LcoAnalyzer::new(&profile, 1000.0)))
            .recording_off("replay");
        let mut c = Headless::new(app, TestBackend::new(w, h)).unwrap();
        c.run(&[
            Step::Key(KeyCode::Char('>')),
            Step::Wait(2.0), // 4 s of the recording at 2x
            Step::Key(KeyCode::Char(' ')),
            Step::Key(KeyCode::Right), // seek to 9 s, paused
            Step::Wait(0.5),
        ])
        .unwrap();
        insta::assert_snapshot!(format!("replay_{w}x{h}"), screen(&c));
        let s = screen(&c);
        assert!(s.contains("paused") && s.contains("run.mcap"), "{s}");
        assert_eq!(c.app.state.replay_markers.len(), 2);
    }
}
