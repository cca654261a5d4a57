//! The gust response sweep in the console, driven headless: its plan prompt (`G` on the live
//! screen), the screen mid-sweep with a few points and finished with the gust-to-lift fit,
//! snapshots at 80x24 and 120x40 (seeded simulator, virtual clock, scripted keys:
//! deterministic), and its keys: Esc asks while it runs and switches the gust off, `e` writes
//! the SVG and the CSV.

use flutterlab::model::gust::GustModel;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::session::gust_sweep::Phase;
use flutterlab::tui::app::{Config, Modal, ScreenKind};
use flutterlab::tui::event_loop::{App, Headless};
use flutterlab::tui::sweep::SweepSetup;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::path::Path;

const SIZES: [(u16, u16); 2] = [(80, 24), (120, 40)];

/// The scenario's plan as typed at the prompt: 10 m/s, 2 to 4 Hz in steps of 0.5, 0.5 deg.
const PLAN: &str = "10 2:4:0.5 0.5";

/// The simulated rig: linear stiffness, viscous damping, eq 87's gust lift (the steady
/// response the linearised model predicts).
fn model() -> ModelConfig {
    ModelConfig::linear(AeroModel::new(AeroKind::Section62)).with_gust(GustModel::Eq87)
}

fn console(w: u16, h: u16, dir: &Path) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    let mut setup = SweepSetup::default_for(model());
    setup.export_dir = dir.to_path_buf();
    let app = App::new(
        Config::default(),
        &profile,
        Box::new(SimSource::new(&profile, model()).with_seed(7)),
    )
    .recording_off("--no-record")
    .with_sweep_setup(setup);
    Headless::new(app, TestBackend::new(w, h)).unwrap()
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

fn phase(c: &Headless<TestBackend>) -> Phase {
    c.app.gust_sweep().expect("gust sweep open").phase()
}

fn points(c: &Headless<TestBackend>) -> usize {
    c.app.gust_sweep().map_or(0, |g| g.points().len())
}

/// Lets time pass until `done` holds (checked every 0.5 s), at most `max_s`.
fn wait_until(
    c: &mut Headless<TestBackend>,
    max_s: f64,
    done: impl Fn(&Headless<TestBackend>) -> bool,
) {
    let t0 = c.now_s();
    while !done(c) {
        assert!(
            c.now_s() - t0 < max_s,
            "not done after {max_s} s\n{}",
            screen(c)
        );
        c.wait(0.5).unwrap();
    }
}

/// Opens the plan prompt and types `plan` over the default text.
fn type_plan(c: &mut Headless<TestBackend>, plan: &str) {
    c.key(KeyCode::Char('G'));
    for _ in 0..40 {
        c.key(KeyCode::Backspace);
    }
    c.type_text(plan);
}

fn start(c: &mut Headless<TestBackend>, plan: &str) {
    c.wait(0.2).unwrap();
    type_plan(c, plan);
    c.key(KeyCode::Enter);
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
fn the_plan_prompt_offers_the_defaults() {
    let open = |c: &mut Headless<TestBackend>| {
        c.wait(0.2).unwrap();
        c.key(KeyCode::Char('G'));
    };
    for c in scenario("gust_plan_prompt", open) {
        let s = screen(&c);
        assert!(matches!(c.app.state.modal(), Some(Modal::GustPlan { .. })));
        assert!(s.contains("10 1.5:4.5:0.5 0.5_"), "{s}");
        assert!(s.contains("Gust response sweep"), "{s}");
    }
}

#[test]
fn a_bad_plan_names_the_field_and_the_prompt_stays() {
    let profile_max = Profile::nata2().limits.tunnel_speed_max_m_s;
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(80, 24, dir.path());
    for (typed, field) in [
        ("1.2.3 2:3:0.5 1", "speed: `1.2.3` is not a number"),
        (&format!("{} 2:3:0.5 1", profile_max + 5.0), "speed:"),
        ("12 3:2:0.5 1", "frequencies:"),
        ("12 2:12:1 1", "frequencies:"),
        ("12 2:3:0.5 9", "amplitude:"),
        // Numbers in messages with sensible digits: 30 deg, not 29.999999999999996.
        ("10 2,3 30", "(5 deg), got 30 deg"),
        ("12 2:3:0.5", "three fields"),
    ] {
        type_plan(&mut c, typed);
        c.key(KeyCode::Enter);
        match c.app.state.modal() {
            Some(Modal::GustPlan { error: Some(e), .. }) => {
                assert!(e.contains(field), "{typed}: {e}")
            }
            other => panic!("{typed}: {other:?}"),
        }
        c.key(KeyCode::Esc);
        assert!(c.app.state.modal().is_none());
    }
    assert_eq!(c.app.state.screen.kind(), ScreenKind::Live);
    assert!(c.app.gust_sweep().is_none());
}

#[test]
fn mid_sweep_with_a_few_points() {
    let mid = |c: &mut Headless<TestBackend>| {
        start(c, PLAN);
        wait_until(c, 400.0, |c| points(c) >= 2);
        c.wait(1.0).unwrap();
    };
    for c in scenario("gust_mid_sweep", mid) {
        let s = screen(&c);
        assert_eq!(points(&c), 2, "{s}");
        assert!(s.contains("Gust response"), "{s}");
        assert!(s.contains("waiting:"), "{s}");
        assert!(s.contains("f 3/5"), "{s}");
        assert!(s.contains("transfer fit: at the end"), "{s}");
    }
}

#[test]
fn finished_with_the_transfer_fit() {
    let done = |c: &mut Headless<TestBackend>| {
        start(c, PLAN);
        wait_until(c, 1500.0, |c| phase(c) == Phase::Finished);
        c.wait(0.5).unwrap();
    };
    for c in scenario("gust_finished", done) {
        let s = screen(&c);
        let g = c.app.gust_sweep().unwrap();
        assert!(g.failed().is_none(), "{s}");
        assert_eq!(g.points().len(), 5);
        assert!(g.transfer().is_some(), "{s}");
        assert!(s.contains("finished"), "{s}");
        assert!(s.contains("fitted"), "{s}");
        assert!(s.contains("eq 87"), "{s}");
        assert!(s.contains("Kussner"), "{s}");
        assert!(s.contains("nearer"), "{s}");
        // The gust is off at the end.
        assert_eq!(c.app.state.gust, None);
    }
}

/// The gust angle's peak-to-peak over the last `secs` of the trace, deg.
fn gust_p2p_deg(c: &Headless<TestBackend>, secs: f64) -> f64 {
    let t = c.app.state.t_s;
    let (lo, hi) = c
        .app
        .state
        .display
        .trace
        .since(t - secs)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.gust_rad), b.max(p.gust_rad))
        });
    (hi - lo).to_degrees()
}

#[test]
fn esc_asks_while_the_sweep_runs_and_leaving_switches_the_gust_off() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(80, 24, dir.path());
    start(&mut c, PLAN);
    wait_until(&mut c, 60.0, |c| c.app.state.gust.is_some());
    c.wait(2.0).unwrap();
    let on = gust_p2p_deg(&c, 1.0);
    assert!(on > 1.0, "the gust is on: {on} deg peak to peak");
    c.key(KeyCode::Esc);
    assert_eq!(c.app.state.modal(), Some(&Modal::ConfirmLeaveGust));
    c.draw_now().unwrap();
    assert!(
        screen(&c).contains("Leave the gust sweep?"),
        "{}",
        screen(&c)
    );
    // Any other key stays.
    c.key(KeyCode::Char('n'));
    assert!(c.app.state.modal().is_none());
    assert_eq!(c.app.state.screen.kind(), ScreenKind::Gust);
    c.wait(0.5).unwrap();
    assert_ne!(phase(&c), Phase::Finished);
    c.key(KeyCode::Esc);
    c.key(KeyCode::Char('y'));
    assert_eq!(c.app.state.screen.kind(), ScreenKind::Live);
    assert!(c.app.gust_sweep().is_none());
    assert_eq!(c.app.state.gust, None);
    c.wait(2.0).unwrap();
    let p2p = gust_p2p_deg(&c, 1.0);
    // The sniffer's noise alone.
    assert!(p2p < 0.6, "the gust went off: {p2p} deg peak to peak");
    assert!(!c.app.state.source.plunge_locked && !c.app.state.source.pitch_locked);
}

#[test]
fn a_finished_sweep_leaves_at_once_and_exports_the_svg_and_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(120, 40, dir.path());
    start(&mut c, "10 2.5,3 0.5");
    wait_until(&mut c, 600.0, |c| phase(c) == Phase::Finished);
    c.key(KeyCode::Char('e'));
    c.key(KeyCode::Char('e'));
    c.draw_now().unwrap();
    let s = screen(&c);
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(names.len(), 4, "{names:?}");
    let stem = names[2].trim_end_matches(".csv").to_string();
    assert!(stem.starts_with("gust-"), "{names:?}");
    assert_eq!(
        names,
        vec![
            format!("{stem}-2.csv"),
            format!("{stem}-2.svg"),
            format!("{stem}.csv"),
            format!("{stem}.svg"),
        ]
    );
    assert!(
        s.contains("exported") && s.contains(&format!("{stem}-2.svg")),
        "{s}"
    );
    let csv = std::fs::read_to_string(dir.path().join(format!("{stem}.csv"))).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(
        csv.ends_with("\n") && !csv.ends_with("\n\n"),
        "one final newline: {csv:?}"
    );
    assert!(csv.starts_with("frequency_hz,gust_amplitude_rad,"), "{csv}");
    let svg = std::fs::read_to_string(dir.path().join(format!("{stem}.svg"))).unwrap();
    assert_eq!(
        svg.matches(r#"class="measured""#).count(),
        4,
        "two points, two panels"
    );
    for g in GustModel::ALL {
        assert!(svg.contains(&format!(r#"data-gust-model="{}""#, g.name())));
    }
    // Finished: Esc goes straight back.
    c.key(KeyCode::Esc);
    assert!(c.app.state.modal().is_none());
    assert_eq!(c.app.state.screen.kind(), ScreenKind::Live);
}

#[test]
fn the_screen_under_ascii_uses_letters_for_the_models() {
    let dir = tempfile::tempdir().unwrap();
    let profile = Profile::nata2();
    let mut setup = SweepSetup::default_for(model());
    setup.export_dir = dir.path().to_path_buf();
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
    .recording_off("--no-record")
    .with_sweep_setup(setup);
    let mut c = Headless::new(app, TestBackend::new(120, 40)).unwrap();
    start(&mut c, PLAN);
    wait_until(&mut c, 400.0, |c| points(c) >= 2);
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.is_ascii(), "{s}");
    assert!(s.contains("o measured"), "{s}");
    assert!(
        s.contains("q quasi-steady") && s.contains("k Kussner") && s.contains("e eq 87"),
        "{s}"
    );
    insta::assert_snapshot!("gust_mid_sweep_ascii_120x40", s);
}

#[test]
fn the_plan_prompt_offers_a_measured_speed_to_a_tenth() {
    // On the rig the speed is the pitot's, e.g. 13.0305... m/s: offered as 13 (to 0.1 m/s).
    use flutterlab::tui::gust::default_plan_text;
    assert!(default_plan_text(13.03057628684729).starts_with("13 "));
    assert!(default_plan_text(9.96).starts_with("10 "));
    assert!(default_plan_text(0.0).starts_with("10 "));
}

/// The console's default simulator (cam stiffness, Coulomb friction, the quasi-steady gust
/// lift), as `flutterlab console --sim` starts it.
fn default_console(dir: &Path) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let mut setup = SweepSetup::default_for(model);
    setup.export_dir = dir.to_path_buf();
    let app = App::new(
        Config::default(),
        &profile,
        Box::new(SimSource::new(&profile, model).with_seed(7)),
    )
    .recording_off("--no-record")
    .with_sweep_setup(setup);
    Headless::new(app, TestBackend::new(120, 40)).unwrap()
}

#[test]
fn on_the_default_simulator_a_stuck_wing_has_no_phase_and_the_fit_is_refused() {
    // Issue 21: `G`, `10 2,3,4 0.5` on the default simulator. The friction holds the carriage
    // and the cam's pitch: every point's plunge and pitch below the noise, shown `<floor` with
    // no phase, not plotted; the locked gust lift (quasi-steady) is the same at every
    // frequency: no lag to fit, the fit refused saying why and what to change.
    let dir = tempfile::tempdir().unwrap();
    let mut c = default_console(dir.path());
    start(&mut c, "10 2,3,4 0.5");
    wait_until(&mut c, 900.0, |c| phase(c) == Phase::Finished);
    c.wait(0.5).unwrap();
    c.draw_now().unwrap();
    let s = screen(&c);
    let g = c.app.gust_sweep().unwrap();
    assert_eq!(g.points().len(), 3, "{s}");
    for p in g.points() {
        assert!(!p.plunge_resolved && !p.pitch_resolved, "{p:?}");
        assert_eq!(
            (p.plunge_phase_deg, p.pitch_phase_deg),
            (None, None),
            "{p:?}"
        );
        assert!(p.plunge_floor_m_per_rad > 0.0 && p.pitch_floor_rad_per_rad > 0.0);
        assert_eq!(p.gust_lift_resolved, Some(true), "{p:?}");
    }
    assert!(g.transfer().is_none(), "{s}");
    let r = g.transfer_refused().expect("refused");
    assert!(r.refused.contains("no lag to fit"), "{r:?}");
    assert_eq!(r.used_hz, [2.0, 3.0, 4.0]);
    assert!(
        s.contains("transfer fit refused: the gust lift is the same"),
        "{s}"
    );
    assert!(s.contains("to get one: a gust lift with a lag"), "{s}");
    assert!(
        s.contains("a quasi-steady gust lift)"),
        "the reason in full: {s}"
    );
    assert!(!s.contains("NaN") && !s.contains("inf"), "{s}");
    // The table's rows: below the floor, no phase.
    let rows: Vec<&str> = s
        .lines()
        .filter(|l| l.contains("│ 2.00 ") || l.contains("│ 3.00 ") || l.contains("│ 4.00 "))
        .collect();
    assert_eq!(rows.len(), 3, "{s}");
    for row in rows {
        assert!(row.contains(" <0.0") && row.contains("     - "), "{row}");
    }
    // Nothing measured on the chart: no marker (but the legend's).
    let chart: String = s
        .lines()
        .filter(|l| !l.contains("measured"))
        .map(|l| l.split("││").next().unwrap_or(""))
        .collect();
    assert!(!chart.contains('●'), "{s}");
    assert!(
        c.app
            .state
            .log
            .iter()
            .any(|e| e.text.contains("plunge below the noise (under")),
        "the log says so"
    );
}
