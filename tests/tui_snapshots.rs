//! Snapshots of named multi-step console scenarios at 80x24 and 120x40, driven headless:
//! TestBackend, scripted keys, a virtual clock and the seeded simulator, so frames are
//! deterministic (the header shows sample time, never the wall clock).

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::record::{RecordError, Recorder};
use flutterlab::session::pipeline::RecordSink;
use flutterlab::session::{ReplaySource, SimSource, TestSource};
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless, Step};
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
        assert_eq!(lco.state.name(), "LCO", "{lco:?}");
    }
}

/// The number (the last word) just before `unit` in `line`, after `from`.
fn number_before(line: &str, from: &str, unit: &str) -> f64 {
    let rest = &line[line
        .find(from)
        .unwrap_or_else(|| panic!("no `{from}` in `{line}`"))
        + from.len()..];
    let end = rest
        .find(unit)
        .unwrap_or_else(|| panic!("no `{unit}` in `{rest}`"));
    let token = rest[..end].split_whitespace().last().unwrap_or_default();
    token
        .parse()
        .unwrap_or_else(|e| panic!("`{token}` in `{line}`: {e}"))
}

#[test]
fn the_consoles_13_m_s_numbers_are_the_independent_integrators() {
    // Issue 21: the console's 13 m/s numbers were held only by the snapshots above, so a
    // snapshot accepted once could lock in a wrong model. Here they are tied to the
    // independent values of PHYSICS.md ("Independent integrator (exact stick-slip, 60 s from
    // h0 = 30 mm, half peak-to-peak of h over the last 5 s): LCO plunge amplitude ... 16.130 mm
    // at 13 [m/s]; pitch 0.1128 rad at 13 m/s"; "LCO amplitude is independent of the start"),
    // within the 0.5 % the command line is held to, as read off the screen (the LCO strip at
    // 80 columns) and as the analysis gives them. The frequency has no independent value: it
    // lies between the uncoupled plunge and pitch frequencies (2.55 and 3.16 Hz, PHYSICS.md),
    // and within 1 % of the 2.991 Hz the command line pins.
    const H_MM: f64 = 16.130;
    const ALPHA_RAD: f64 = 0.1128;
    let mut c = sim_console(80, 24);
    let mut steps = speed("13");
    steps.push(Step::Key(KeyCode::Char('k')));
    steps.push(Step::Wait(20.0));
    c.run(&steps).unwrap();
    let lco = c.app.state.lco.expect("analysis on screen");
    assert_eq!(lco.state.name(), "LCO", "{lco:?}");
    let s = screen(&c);
    let strip = s
        .lines()
        .find(|l| l.contains(" LCO  h "))
        .unwrap_or_else(|| panic!("no LCO strip:\n{s}"));
    let h_mm = number_before(strip, " h ", " mm");
    let a_deg = number_before(strip, " a ", " deg");
    let f_hz = number_before(strip, " deg", " Hz");
    let shown = [
        ("plunge on screen, mm", h_mm, H_MM),
        ("pitch on screen, rad", a_deg.to_radians(), ALPHA_RAD),
        (
            "plunge of the analysis, mm",
            lco.plunge_amplitude_m * 1e3,
            H_MM,
        ),
        (
            "pitch of the analysis, rad",
            lco.pitch_amplitude_rad,
            ALPHA_RAD,
        ),
    ];
    for (what, got, want) in shown {
        assert!(
            (got - want).abs() <= 0.005 * want,
            "{what}: {got} against the independent {want} (0.5 %)\n{strip}"
        );
    }
    for f in [f_hz, lco.frequency_hz.expect("a frequency")] {
        assert!(f > 2.55 && f < 3.16, "{f} Hz\n{strip}");
        assert!((f - 2.991).abs() <= 0.01 * 2.991, "{f} Hz\n{strip}");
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
        assert!(c.app.state.alarm().is_some(), "{}", screen(&c));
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
        assert!(c.app.state.display.frozen.is_some());
        assert_eq!(c.app.state.markers.len(), 1);
    }
}

#[test]
fn help_overlay() {
    for c in scenario("help", &[Step::Wait(0.5), Step::Key(KeyCode::Char('?'))]) {
        let s = screen(&c);
        for b in flutterlab::tui::keymap::bindings_for(
            flutterlab::tui::app::ScreenKind::Live,
            flutterlab::session::SourceKind::Sim,
        ) {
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
            Recorder::create(&p, &prof, src).map(|r| Box::new(r) as Box<dyn RecordSink>)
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
        assert_eq!(c.app.state.replay_markers().len(), 2);
    }
}

/// The header's second line.
fn header_line2(c: &Headless<TestBackend>) -> String {
    screen(c).lines().nth(1).unwrap_or_default().to_string()
}

/// A simulator console at `w`x`h` recording through `factory`.
fn recording_console(
    w: u16,
    h: u16,
    factory: flutterlab::session::pipeline::RecorderFactory,
) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    Headless::new(
        sim_app(&profile).with_recorder(factory, true),
        TestBackend::new(w, h),
    )
    .unwrap()
}

#[test]
fn header_at_80_recording_locked_and_frozen() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nata2-sim-2.mcap");
    let profile = Profile::nata2();
    let factory = Box::new(move |src: &str| {
        Recorder::create(&path, &profile, src).map(|r| Box::new(r) as Box<dyn RecordSink>)
    });
    let mut c = recording_console(80, 24, factory);
    c.run(&[
        Step::Wait(1.0),
        Step::Key(KeyCode::Char('l')),
        Step::Key(KeyCode::Char('L')),
        Step::Wait(1.0),
        Step::Key(KeyCode::Char('f')),
        Step::Wait(0.25),
    ])
    .unwrap();
    assert!(c.app.state.recording() && c.app.state.display.frozen.is_some());
    // The file's size depends on when its writer flushes: `##.# kB` in the snapshot.
    let shown = screen(&c);
    let (head, tail) = shown.split_once("| REC ").expect("recording on");
    let (size, rest) = tail.split_once(' ').unwrap();
    assert!(rest.starts_with("kB "), "{tail}");
    let size: String = size
        .chars()
        .map(|ch| if ch.is_ascii_digit() { '#' } else { ch })
        .collect();
    insta::assert_snapshot!(
        "header_rec_locked_frozen_80x24",
        format!("{head}| REC {size} {rest}")
    );
    let l2 = header_line2(&c);
    for want in [
        "RT 1.00x OK",
        "t 2.250 s",
        "PLUNGE LOCKED",
        "PITCH LOCKED",
        "FROZEN",
        "REC",
    ] {
        assert!(l2.contains(want), "header lacks `{want}`: {l2}");
    }
    c.app.finish();
}

#[test]
fn header_at_80_with_logs_not_writable() {
    let profile = Profile::nata2();
    let app = sim_app(&profile)
        .recording_off("cannot create /tmp/review/notadir/logs: Not a directory (os error 20)");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    c.run(&[Step::Wait(2.0)]).unwrap();
    insta::assert_snapshot!("header_logs_not_writable_80x24", screen(&c));
    let l2 = header_line2(&c);
    for want in [
        "RT 1.00x OK",
        "t 2.000 s",
        "recording off (",
        "Not a directory)",
    ] {
        assert!(l2.contains(want), "header lacks `{want}`: {l2}");
    }
}

/// A recorder whose writes fail with a full disk after `n` samples.
struct FullDisk {
    n: u64,
    samples: u64,
}

impl RecordSink for FullDisk {
    fn write_sample(&mut self, _s: &flutterlab::sim::Sample) -> Result<(), RecordError> {
        if self.samples >= self.n {
            return Err(RecordError::Io {
                path: self.path().into(),
                what: "writing the recording",
                source: std::io::Error::from_raw_os_error(28),
            });
        }
        self.samples += 1;
        Ok(())
    }
    fn write_event(
        &mut self,
        _t_s: f64,
        _e: &flutterlab::record::Event,
    ) -> Result<(), RecordError> {
        Ok(())
    }
    fn write_analysis(
        &mut self,
        _t: f64,
        _r: &flutterlab::analysis::LcoReport,
    ) -> Result<(), RecordError> {
        Ok(())
    }
    fn bytes_written(&self) -> u64 {
        self.samples * 40
    }
    fn duration_s(&self) -> f64 {
        self.samples as f64 * 1e-3
    }
    fn path(&self) -> String {
        "/data/tunnel/campaign-2024/logs/nata2-sim-7.mcap".into()
    }
    fn finish(self: Box<Self>) -> Result<(), RecordError> {
        Ok(())
    }
}

#[test]
fn a_recording_stopped_by_a_full_disk_stays_on_screen() {
    for (w, h) in SIZES {
        let factory = Box::new(|_src: &str| {
            Ok(Box::new(FullDisk {
                n: 1500,
                samples: 0,
            }) as Box<dyn RecordSink>)
        });
        let mut c = recording_console(w, h, factory);
        // Fails at 1.5 s; the alarm latches until acknowledged, then the alarm line keeps
        // saying the recording stopped.
        c.run(&[Step::Wait(8.0)]).unwrap();
        assert!(c.app.state.alarm().is_some());
        c.run(&[Step::Key(KeyCode::Char('x'))]).unwrap();
        assert!(c.app.state.alarm().is_none());
        insta::assert_snapshot!(format!("disk_full_{w}x{h}"), screen(&c));
        let s = screen(&c);
        let l2 = header_line2(&c);
        assert!(
            l2.contains("RT 1.00x OK") && l2.contains("t 8.000 s"),
            "{l2}"
        );
        assert!(
            l2.contains("REC STOPPED: ") && l2.contains("No space"),
            "{l2}"
        );
        let alarm_line = s.lines().nth(2).unwrap();
        assert!(alarm_line.contains("REC STOPPED at 1.50"), "{alarm_line}");
        // The whole reason is in the help overlay.
        c.run(&[Step::Key(KeyCode::Char('?'))]).unwrap();
        let help = screen(&c);
        assert!(help.contains("RECORDING STOPPED at"), "{help}");
        assert!(help.contains("(os error 28)"), "{help}");
        if (w, h) == (80, 24) {
            insta::assert_snapshot!("disk_full_help_80x24", help);
        }
    }
}

/// The replay of `make_recording` on a console of `config`, played 4 s, paused, then back to
/// the previous mark (the marker "kick" at 3 s): the traces show the kick and the speed set
/// at the start as marks on the time axis.
fn replay_at_the_kick(path: &Path, config: Config, w: u16, h: u16) -> Headless<TestBackend> {
    let src = ReplaySource::open(path).unwrap();
    let profile = src.profile().clone();
    let app = App::new(config, &profile, Box::new(src))
        .with_analyzer(Box::new(LcoAnalyzer::new(&profile, 1000.0)))
        .recording_off("replay");
    let mut c = Headless::new(app, TestBackend::new(w, h)).unwrap();
    c.run(&[
        Step::Key(KeyCode::Char('>')),
        Step::Wait(2.0),
        Step::Key(KeyCode::Char(' ')),
        Step::Key(KeyCode::Char('[')),
        Step::Wait(0.5),
    ])
    .unwrap();
    c
}

#[test]
fn replay_marks_the_kick_on_the_traces() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    make_recording(&path);
    for (w, h) in SIZES {
        let c = replay_at_the_kick(&path, Config::default(), w, h);
        let s = screen(&c);
        insta::assert_snapshot!(format!("replay_kick_mark_{w}x{h}"), s);
        assert!(s.contains("previous: marker: kick at "), "{s}");
        assert!(s.contains("K plunge kick 5.0 mm"), "{s}");
        assert!(s.contains('\u{250a}'), "no tick: {s}");
    }
    // --ascii: the ticks are colons, every cell 7-bit.
    let c = replay_at_the_kick(
        &path,
        Config {
            ascii: true,
            ..Config::default()
        },
        80,
        24,
    );
    let s = screen(&c);
    assert!(s.is_ascii(), "{s}");
    assert!(
        s.contains("K plunge kick 5.0 mm") && s.contains("M kick"),
        "{s}"
    );
    assert!(s.contains("|:"), "no ASCII tick beside the axis: {s}");
    insta::assert_snapshot!("replay_kick_mark_ascii_80x24", s);
}

#[test]
fn a_decay_to_rest_shows_no_frequency_or_envelope_of_the_motion_that_stopped() {
    // Wind off, a 5 mm kick: the Coulomb friction stops the wing within seconds. At rest the
    // panel and the strip show no frequency and no %/cycle (those of the last cycles belong
    // to a motion that has stopped).
    for (w, h) in SIZES {
        let mut c = sim_console(w, h);
        c.run(&[Step::Key(KeyCode::Char('k')), Step::Wait(20.0)])
            .unwrap();
        let lco = c.app.state.lco.expect("analysis on screen");
        assert_eq!(lco.state.name(), "at rest", "{lco:?}");
        let s = screen(&c);
        assert!(s.contains("at rest"), "{s}");
        assert!(!s.contains(" Hz") && !s.contains("%/cycle"), "{s}");
    }
}
