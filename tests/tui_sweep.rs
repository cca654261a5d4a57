//! The bifurcation sweep in the console, driven headless: snapshots of its screen at 80x24 and
//! 120x40 (seeded simulator, virtual clock, scripted keys: deterministic), and its keys.

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::session::sweep::{self as sw, Phase, SweepPlan};
use flutterlab::tui::app::{Config, Modal};
use flutterlab::tui::event_loop::{App, Headless, Step};
use flutterlab::tui::sweep::SweepSetup;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::path::Path;

const SIZES: [(u16, u16); 2] = [(80, 24), (120, 40)];

fn model() -> ModelConfig {
    ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62))
}

/// A short plan: two speeds, two kicks, a short watch and a coarse bisection.
fn short_plan() -> SweepPlan {
    let mut plan = SweepPlan::new(
        sw::parse_speeds("11:12:1").unwrap(),
        sw::parse_kicks("0.003,0.008").unwrap(),
    );
    plan.decision.watch_s = 2.0;
    plan.bisection.tolerance_m = 2e-3;
    plan.validate().unwrap();
    plan
}

fn sim_app(profile: &Profile, export_dir: &Path) -> App {
    App::new(
        Config::default(),
        profile,
        Box::new(SimSource::new(profile, model()).with_seed(7)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(
        profile,
        profile.rig.sample_rate_hz,
    )))
    .recording_off("--no-record")
    .with_sweep_setup(SweepSetup {
        plan: short_plan(),
        model: Some(model()),
        export_dir: export_dir.to_path_buf(),
    })
}

/// The console started in the sweep (`console --sweep PLAN`).
fn console(w: u16, h: u16, dir: &Path) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    let app = sim_app(&profile, dir).open_sweep();
    Headless::new(app, TestBackend::new(w, h)).unwrap()
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

fn phase(c: &Headless<TestBackend>) -> Phase {
    c.app.sweep().expect("sweep open").phase()
}

fn points(c: &Headless<TestBackend>) -> usize {
    c.app.sweep().expect("sweep open").points().len()
}

/// Lets time pass until `done` holds (checked every 0.1 s), at most `max_s`.
fn wait_until(
    c: &mut Headless<TestBackend>,
    max_s: f64,
    done: impl Fn(&Headless<TestBackend>) -> bool,
) {
    let t0 = c.now_s();
    while !done(c) {
        assert!(
            c.now_s() - t0 < max_s,
            "not done after {max_s} s: {:?}\n{}",
            phase(c),
            screen(c)
        );
        c.wait(0.1).unwrap();
    }
}

fn keys(k: &str) -> Vec<Step> {
    k.chars()
        .map(|ch| match ch {
            '\x1b' => Step::Key(KeyCode::Esc),
            c => Step::Key(KeyCode::Char(c)),
        })
        .collect()
}

/// Runs a scenario at both sizes and snapshots each final screen as `<name>_<w>x<h>`.
fn scenario(name: &str, script: impl Fn(&mut Headless<TestBackend>)) -> Vec<Headless<TestBackend>> {
    SIZES
        .iter()
        .map(|&(w, h)| {
            let dir = tempfile::tempdir().unwrap();
            let mut c = console(w, h, dir.path());
            script(&mut c);
            c.draw_now().unwrap();
            insta::assert_snapshot!(format!("{name}_{w}x{h}"), screen(&c));
            c
        })
        .collect()
}

#[test]
fn just_opened_waiting_for_flow() {
    for c in scenario("empty", |c| c.wait(0.3).unwrap()) {
        let s = screen(&c);
        assert_eq!(phase(&c), Phase::Flow);
        assert!(
            s.contains("Sweep") && s.contains("point 1: 11.00 m/s"),
            "{s}"
        );
        assert!(s.contains("waiting: flow"), "{s}");
        assert!(s.contains("no point logged yet"), "{s}");
        assert!(s.contains("flutter:"), "{s}");
    }
}

#[test]
fn mid_sweep_waiting_for_a_point_to_settle() {
    let settling = |c: &mut Headless<TestBackend>| {
        wait_until(c, 60.0, |c| phase(c) == Phase::Response);
        c.wait(1.5).unwrap();
    };
    for c in scenario("settling", settling) {
        let s = screen(&c);
        assert_eq!(phase(&c), Phase::Response, "{s}");
        assert!(s.contains("cycles since the kick"), "{s}");
        assert!(s.contains("response"), "{s}");
    }
}

#[test]
fn a_bisection_in_progress() {
    let bisecting = |c: &mut Headless<TestBackend>| {
        wait_until(c, 600.0, |c| {
            let s = c.app.sweep().unwrap();
            s.current_is_bisection() && s.phase() == Phase::Response
        });
        c.wait(1.0).unwrap();
    };
    for c in scenario("bisection", bisecting) {
        let s = screen(&c);
        assert!(s.contains("(bisection)"), "{s}");
        assert!(points(&c) >= 2, "{s}");
    }
}

#[test]
fn a_finished_sweep_with_prediction_and_band() {
    let finished = |c: &mut Headless<TestBackend>| {
        wait_until(c, 1500.0, |c| phase(c) == Phase::Finished);
    };
    for c in scenario("finished", finished) {
        let s = screen(&c);
        assert!(s.contains("finished"), "{s}");
        assert!(s.contains("model onset"), "{s}");
        assert!(s.contains("band"), "{s}");
        let d = c.app.sweep().unwrap().diagram();
        assert!(!d.band_stable.is_empty() && !d.predicted_stable.is_empty());
    }
}

#[test]
fn b_opens_the_sweep_and_esc_leaves() {
    let dir = tempfile::tempdir().unwrap();
    let profile = Profile::nata2();
    let mut c = Headless::new(sim_app(&profile, dir.path()), TestBackend::new(80, 24)).unwrap();
    c.run(&keys("b")).unwrap();
    assert!(c.app.state.sweep().is_some());
    assert!(c.app.sweep().is_some());
    assert!(screen(&c).contains("e export"), "{}", screen(&c));
    c.run(&keys("\x1b")).unwrap();
    assert!(c.app.state.sweep().is_none());
    assert!(c.app.sweep().is_none());
}

#[test]
fn esc_asks_once_points_are_logged() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(80, 24, dir.path());
    wait_until(&mut c, 300.0, |c| points(c) >= 1);
    c.run(&keys("\x1b")).unwrap();
    assert_eq!(c.app.state.modal(), Some(&Modal::ConfirmLeaveSweep));
    // Recording is off (--no-record): nothing keeps the points, and the question says so.
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("Nothing records the points"), "{s}");
    assert!(!s.contains("recording keeps"), "{s}");
    c.run(&keys("n")).unwrap();
    assert!(c.app.state.sweep().is_some());
    c.run(&keys("\x1by")).unwrap();
    assert!(c.app.state.sweep().is_none());
}

#[test]
fn b_on_a_replay_is_refused_with_the_reason() {
    // A short recording of the simulator, then the console on it.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let profile = Profile::nata2();
    {
        let p = path.clone();
        let prof = profile.clone();
        let app = sim_app(&profile, dir.path()).with_recorder(
            Box::new(move |src: &str| {
                flutterlab::record::Recorder::create(&p, &prof, src)
                    .map(|r| Box::new(r) as Box<dyn flutterlab::session::RecordSink>)
            }),
            true,
        );
        let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
        c.wait(1.0).unwrap();
        c.app.finish();
    }
    let replay = flutterlab::session::ReplaySource::open(&path).unwrap();
    let app = App::new(Config::default(), &profile, Box::new(replay)).recording_off("replay");
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    c.run(&keys("b")).unwrap();
    assert!(c.app.state.sweep().is_none());
    let msg = c.app.state.message.clone().unwrap();
    assert!(msg.contains("the sweep needs a live source"), "{msg}");
    assert!(msg.contains("flutterlab sweep --from"), "{msg}");
    c.run(&keys("?")).unwrap();
    assert!(screen(&c).contains("sweep: live only"), "{}", screen(&c));
}

#[test]
fn s_skips_r_redoes_and_p_pauses_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(80, 24, dir.path());
    // p pauses, p resumes.
    c.run(&keys("p")).unwrap();
    assert_eq!(phase(&c), Phase::Paused);
    assert!(screen(&c).contains("PAUSED"), "{}", screen(&c));
    c.run(&keys("p")).unwrap();
    assert_ne!(phase(&c), Phase::Paused);
    wait_until(&mut c, 10.0, |c| c.app.sweep().unwrap().current().is_some());
    // r with nothing logged is refused with the reason.
    c.run(&keys("r")).unwrap();
    let msg = c.app.state.message.clone().unwrap();
    assert!(msg.contains("no point is logged yet"), "{msg}");
    // s skips the first point: the next kick (8 mm) comes up.
    let before = c.app.sweep().unwrap().current().unwrap();
    c.run(&keys("s")).unwrap();
    wait_until(&mut c, 10.0, |c| c.app.sweep().unwrap().current().is_some());
    let after = c.app.sweep().unwrap().current().unwrap();
    assert_ne!(before.1, after.1, "{before:?} {after:?}");
    assert_eq!(points(&c), 0);
    // A point logged, then r throws it away.
    wait_until(&mut c, 300.0, |c| points(c) == 1);
    c.run(&keys("r")).unwrap();
    assert_eq!(points(&c), 0);
    let msg = c.app.state.message.clone().unwrap();
    assert!(msg.contains("done again"), "{msg}");
}

#[test]
fn e_exports_svg_and_csv_and_never_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(120, 40, dir.path());
    wait_until(&mut c, 300.0, |c| points(c) >= 1);
    c.run(&keys("e")).unwrap();
    let first = c
        .app
        .state
        .sweep()
        .unwrap()
        .exported
        .clone()
        .unwrap()
        .unwrap();
    assert!(Path::new(&first.0).exists() && Path::new(&first.1).exists());
    assert!(
        first.0.ends_with(".svg") && first.1.ends_with(".csv"),
        "{first:?}"
    );
    assert!(first.0.starts_with(&dir.path().display().to_string()));
    let svg = std::fs::read_to_string(&first.0).unwrap();
    let csv = std::fs::read_to_string(&first.1).unwrap();
    assert!(svg.contains("<svg"));
    assert!(csv.lines().count() >= 2, "{csv}");
    assert!(screen(&c).contains("exported"), "{}", screen(&c));
    c.run(&keys("e")).unwrap();
    let second = c
        .app
        .state
        .sweep()
        .unwrap()
        .exported
        .clone()
        .unwrap()
        .unwrap();
    assert_ne!(first, second);
    assert!(
        second.0.ends_with("-2.svg") && second.1.ends_with("-2.csv"),
        "{second:?}"
    );
    // The first files are as they were.
    assert_eq!(std::fs::read_to_string(&first.0).unwrap(), svg);
    assert_eq!(std::fs::read_to_string(&first.1).unwrap(), csv);
}

#[test]
fn ascii_and_no_color_draw_the_markers_in_seven_bits() {
    let dir = tempfile::tempdir().unwrap();
    let profile = Profile::nata2();
    let config = Config {
        ascii: true,
        color: false,
        ..Config::default()
    };
    let app = App::new(
        config,
        &profile,
        Box::new(SimSource::new(&profile, model()).with_seed(7)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(
        &profile,
        profile.rig.sample_rate_hz,
    )))
    .recording_off("--no-record")
    .with_sweep_setup(SweepSetup {
        plan: short_plan(),
        model: Some(model()),
        export_dir: dir.path().to_path_buf(),
    })
    .open_sweep();
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    wait_until(&mut c, 300.0, |c| points(c) >= 2);
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.is_ascii(), "{s}");
    assert!(s.contains("o LCO") && s.contains(". decay"), "{s}");
    for cell in c.backend().buffer().content.iter() {
        assert_eq!(cell.fg, ratatui::style::Color::Reset, "{s}");
    }
    // t: the pitch diagram.
    c.run(&keys("t")).unwrap();
    assert!(
        screen(&c).contains("pitch LCO amplitude, deg"),
        "{}",
        screen(&c)
    );
}

/// The simulator dressed as the rig: the console drives it as it drives the rig (guided, no
/// controls sent), the test's hand sets the tunnel and kicks through the shared simulator.
struct FakeRig(std::rc::Rc<std::cell::RefCell<SimSource>>);

impl flutterlab::session::Source for FakeRig {
    fn sample_rate_hz(&self) -> f64 {
        self.0.borrow().sample_rate_hz()
    }
    fn poll(&mut self, now_s: f64, out: &mut Vec<flutterlab::sim::Sample>) {
        self.0.borrow_mut().poll(now_s, out)
    }
    fn control(
        &mut self,
        control: &flutterlab::session::Control,
    ) -> Result<(), flutterlab::session::source::ControlError> {
        self.0.borrow_mut().control(control)
    }
    fn status(&self) -> flutterlab::session::SourceStatus {
        let mut s = self.0.borrow().status();
        s.kind = flutterlab::session::SourceKind::Rig;
        s
    }
    fn take_alarm(&mut self) -> Option<String> {
        self.0.borrow_mut().take_alarm()
    }
}

#[test]
fn on_the_rig_the_screen_asks_and_l_logs_and_x_stops_by_hand() {
    use flutterlab::session::{Control, Source as _};
    let dir = tempfile::tempdir().unwrap();
    let profile = Profile::nata2();
    let sim = std::rc::Rc::new(std::cell::RefCell::new(
        SimSource::new(&profile, model()).with_seed(7),
    ));
    let app = App::new(Config::default(), &profile, Box::new(FakeRig(sim.clone())))
        .with_analyzer(Box::new(LcoAnalyzer::new(
            &profile,
            profile.rig.sample_rate_hz,
        )))
        .recording_off("--no-record")
        .with_sweep_setup(SweepSetup {
            plan: short_plan(),
            model: None,
            export_dir: dir.path().to_path_buf(),
        })
        .open_sweep();
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    c.wait(0.3).unwrap();
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("DO: set the tunnel to 11.00 m/s"), "{s}");
    assert!(s.contains("l log") && s.contains("x stop"), "{s}");
    // l before a kick is refused with the reason.
    c.run(&keys("l")).unwrap();
    let msg = c.app.state.message.clone().unwrap();
    assert!(msg.contains("no point is waiting for its outcome"), "{msg}");
    // The operator sets the tunnel; the point waits for the kick.
    sim.borrow_mut().control(&Control::SetSpeed(11.0)).unwrap();
    wait_until(&mut c, 30.0, |c| phase(c) == Phase::Kick);
    sim.borrow_mut()
        .control(&Control::Kick {
            axis: flutterlab::model::Axis::Plunge,
            size: 0.008,
        })
        .unwrap();
    wait_until(&mut c, 10.0, |c| phase(c) == Phase::Response);
    c.wait(1.0).unwrap();
    // x: the run stopped by hand, logged as diverged.
    c.run(&keys("x")).unwrap();
    let p = c.app.sweep().unwrap().points()[0].clone();
    assert_eq!(p.outcome, flutterlab::analysis::Outcome::Diverged);
    assert!(p.by_hand);
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("DO: stop the LCO"), "{s}");
    assert!(s.contains("diverged*"), "{s}");
}

/// The row of the table (right of the diagram) that starts with point number `n`.
fn table_has_point(s: &str, n: usize) -> bool {
    s.lines().any(|l| {
        l.split('│')
            .nth(3)
            .is_some_and(|cell| cell.trim_start().starts_with(&format!("{n} ")))
    })
}

#[test]
fn the_table_scrolls_back_and_end_follows_the_newest_again() {
    let dir = tempfile::tempdir().unwrap();
    // 80x18: the table has room for six points of the eight
    let mut c = console(80, 18, dir.path());
    wait_until(&mut c, 1500.0, |c| phase(c) == Phase::Finished);
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("Points 3-8 of 8, Up: older"), "{s}");
    assert!(table_has_point(&s, 8) && !table_has_point(&s, 2), "{s}");
    // Up: one point back
    c.run(&[Step::Key(KeyCode::Up)]).unwrap();
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("Points 2-7 of 8, End: newest"), "{s}");
    assert!(table_has_point(&s, 2) && !table_has_point(&s, 8), "{s}");
    // Home: the first point; PgUp beyond the top stays there
    c.run(&[Step::Key(KeyCode::Home), Step::Key(KeyCode::PageUp)])
        .unwrap();
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("Points 1-6 of 8"), "{s}");
    assert!(table_has_point(&s, 1), "{s}");
    // Down, then End: back to the newest
    c.run(&[Step::Key(KeyCode::Down)]).unwrap();
    c.draw_now().unwrap();
    assert!(screen(&c).contains("Points 2-7 of 8"), "{}", screen(&c));
    c.run(&[Step::Key(KeyCode::End)]).unwrap();
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("Points 3-8 of 8, Up: older"), "{s}");
    // the keys are in the help
    c.run(&keys("?")).unwrap();
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("table: one point back"), "{s}");
}
