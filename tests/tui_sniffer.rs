//! The gust sniffer's calibration in the console, driven headless: snapshots of its screen at
//! 80x24 and 120x40 (seeded simulator, virtual clock, scripted keys: deterministic) of one
//! scenario in three steps (just opened, mid-calibration, the result), its keys, the probe
//! turned by key on the simulator, and the calibrated profile written.
//! PHYSICS.md, "Gust (chapter 7)": linear for |angle| < 5 deg, 0.2 V/deg about 23.5 V.

use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::session::sniffer_cal::{self as sc, Phase, SnifferPlan};
use flutterlab::tui::app::{Config, Modal, ScreenKind};
use flutterlab::tui::event_loop::{App, Headless};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::path::Path;

const SIZES: [(u16, u16); 2] = [(80, 24), (120, 40)];

fn model() -> ModelConfig {
    ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62))
}

/// A short plan: two speeds, -6..6 deg by 2, half-second windows.
fn short_plan() -> SnifferPlan {
    let mut plan = SnifferPlan::new(
        sc::parse_speeds("9,10").unwrap(),
        sc::parse_angles("-6:6:2").unwrap(),
    );
    plan.flow_s = 1.0;
    plan.settle_s = 0.2;
    plan.window_s = 0.5;
    plan.validate().unwrap();
    plan
}

fn sim_app(profile: &Profile, out_dir: &Path) -> App {
    App::new(
        Config::default(),
        profile,
        Box::new(SimSource::new(profile, model()).with_seed(7)),
    )
    .recording_off("--no-record")
    .with_profile_output(out_dir, "nata2")
    .with_sniffer_plan(short_plan())
}

fn console(w: u16, h: u16, out_dir: &Path) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    let app = sim_app(&profile, out_dir);
    let mut c = Headless::new(app, TestBackend::new(w, h)).unwrap();
    c.wait(0.1).unwrap();
    c.key(KeyCode::Char('S'));
    c
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

fn phase(c: &Headless<TestBackend>) -> Phase {
    c.app.sniffer().expect("calibration open").phase()
}

fn points(c: &Headless<TestBackend>) -> usize {
    c.app.sniffer().expect("calibration open").points().len()
}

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

#[test]
fn a_calibration_from_start_through_mid_way_to_its_result() {
    for &(w, h) in &SIZES {
        // a fixed relative folder, so that the screen's "w writes ... to" is the same each run
        let mut c = console(w, h, Path::new("target/sniffer"));
        // 1. just opened: the first speed set, waiting for the flow
        c.wait(0.3).unwrap();
        c.draw_now().unwrap();
        let s = screen(&c);
        assert_eq!(c.app.state.screen.kind(), ScreenKind::Sniffer);
        assert_eq!(phase(&c), Phase::Flow);
        assert!(
            s.contains("Gust sniffer calibration") && s.contains("speed 1 of 2: 9.00 m/s"),
            "{s}"
        );
        assert!(s.contains("waiting: the flow at 9.00 m/s"), "{s}");
        insta::assert_snapshot!(format!("start_{w}x{h}"), s);
        // 2. mid-calibration: the first speed's line is in, the second speed's points coming
        wait_until(&mut c, 30.0, |c| points(c) >= 10);
        c.draw_now().unwrap();
        let s = screen(&c);
        assert!(s.contains("9.00 m/s 0.2"), "{s}");
        assert!(s.contains("speed 2 of 2: 10.00 m/s"), "{s}");
        insta::assert_snapshot!(format!("mid_{w}x{h}"), s);
        // 3. the result: per speed and pooled, the check, and where w writes
        wait_until(&mut c, 30.0, |c| phase(c) == Phase::Finished);
        c.wait(0.2).unwrap();
        c.draw_now().unwrap();
        let s = screen(&c);
        assert!(s.contains("pooled"), "{s}");
        assert!(s.contains("speed independence ok"), "{s}");
        assert!(
            s.contains("w writes it to target/sniffer/nata2-sniffer-<date>.toml"),
            "{s}"
        );
        insta::assert_snapshot!(format!("result_{w}x{h}"), s);
        let r = c.app.sniffer().unwrap().result().unwrap();
        let f = r.pooled.unwrap();
        // 0.2 V/deg, 23.5 V within 3 standard uncertainties; the range is +-4 deg of -6..6 by 2
        // (6 deg is past the 5 deg knee)
        assert!((f.slope_v_per_deg - 0.2).abs() <= 3.0 * f.slope_uncertainty_v_per_deg);
        assert!((f.offset_v - 23.5).abs() <= 3.0 * f.offset_uncertainty_v);
        assert_eq!(f.linear_range_deg, 4.0);
        // Esc goes back to the live screen, the probe back at 0
        c.key(KeyCode::Esc);
        assert_eq!(c.app.state.screen.kind(), ScreenKind::Live);
    }
}

#[test]
fn w_writes_the_calibrated_profile_never_over_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(80, 24, dir.path());
    c.key(KeyCode::Char('w'));
    assert!(
        c.app
            .state
            .message
            .as_deref()
            .unwrap_or("")
            .contains("once the calibration is finished"),
        "{:?}",
        c.app.state.message
    );
    wait_until(&mut c, 30.0, |c| phase(c) == Phase::Finished);
    c.key(KeyCode::Char('w'));
    c.key(KeyCode::Char('w'));
    let mut files: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort_by_key(|f| f.len());
    assert_eq!(files.len(), 2, "{files:?}");
    assert!(files[0].starts_with("nata2-sniffer-") && files[0].ends_with(".toml"));
    assert_eq!(files[1], files[0].replace(".toml", "-2.toml"), "{files:?}");
    let p = Profile::from_toml_str(
        &std::fs::read_to_string(dir.path().join(&files[0])).unwrap(),
        "written",
    )
    .unwrap();
    let f = c.app.sniffer().unwrap().result().unwrap().pooled.unwrap();
    assert_eq!(p.sensors.sniffer_v_per_rad, f.slope_v_per_rad());
    assert!(p.provenance["sensors.sniffer_offset_v"].contains("sniffer calibration"));
    c.draw_now().unwrap();
    assert!(screen(&c).contains("calibrated profile written to"));
}

#[test]
fn on_the_simulator_the_probe_is_a_key() {
    // a: the probe by hand; ]/[ turn it by 1 deg; Enter takes the angle it is at, whatever the
    // plan asked (here -6 deg asked, +3 deg turned): the point is at +3 deg, 24.1 V.
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(80, 24, dir.path());
    c.key(KeyCode::Char('a'));
    wait_until(&mut c, 10.0, |c| {
        c.app.sniffer().unwrap().waiting_for_operator()
    });
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(s.contains("DO: turn the probe's window to -6.0 deg"), "{s}");
    for _ in 0..3 {
        c.key(KeyCode::Char(']'));
    }
    c.key(KeyCode::Char('['));
    c.key(KeyCode::Char(']'));
    c.key(KeyCode::Enter);
    wait_until(&mut c, 10.0, |c| points(c) == 1);
    let p = &c.app.sniffer().unwrap().points()[0];
    assert_eq!(p.angle_deg, 3.0);
    assert!((p.mean_v - 24.1).abs() < 0.002, "{}", p.mean_v);
    // back to automatic: the calibration turns the probe for the next angle
    c.key(KeyCode::Char('a'));
    wait_until(&mut c, 10.0, |c| points(c) == 2);
    assert_eq!(c.app.sniffer().unwrap().points()[1].angle_deg, -4.0);
    // t types an angle only when one is asked
    c.key(KeyCode::Char('t'));
    assert!(c.app.state.modal().is_none());
}

#[test]
fn the_typed_angle_prompt_takes_the_keys_first() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(80, 24, dir.path());
    c.key(KeyCode::Char('a'));
    wait_until(&mut c, 10.0, |c| {
        c.app.sniffer().unwrap().waiting_for_operator()
    });
    // the probe is at 0 (never turned): typed 0, the point is at 0 deg
    c.key(KeyCode::Char('t'));
    assert_eq!(c.app.state.modal(), Some(&Modal::ProbeAngle(String::new())));
    // `s` would skip the angle, `w` write: in the prompt they are text (refused as not numeric)
    c.type_text("sw0");
    assert_eq!(c.app.state.modal(), Some(&Modal::ProbeAngle("0".into())));
    c.key(KeyCode::Enter);
    assert!(c.app.state.modal().is_none());
    wait_until(&mut c, 10.0, |c| points(c) == 1);
    let p = &c.app.sniffer().unwrap().points()[0];
    assert_eq!(p.angle_deg, 0.0);
    assert!((p.mean_v - 23.5).abs() < 0.002, "{}", p.mean_v);
}

#[test]
fn leaving_mid_way_puts_the_probe_back_and_releases_the_wing() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = console(80, 24, dir.path());
    wait_until(&mut c, 10.0, |c| points(c) >= 1);
    assert!(c.app.state.source.plunge_locked && c.app.state.source.pitch_locked);
    c.key(KeyCode::Esc);
    assert_eq!(c.app.state.screen.kind(), ScreenKind::Live);
    assert!(c.app.sniffer().is_none());
    assert!(!c.app.state.source.plunge_locked && !c.app.state.source.pitch_locked);
    // the probe at 0 again: the sniffer reads its offset, 23.5 V
    c.wait(0.5).unwrap();
    let v = c
        .app
        .state
        .shown_trace()
        .last()
        .map(|p| p.sniffer_v)
        .unwrap();
    assert!((v - 23.5).abs() < 0.05, "{v}");
}

/// The simulator seen as the rig: its status says `rig`, it takes no remote command (the
/// speed is set at the tunnel, the probe's window turned by hand), and the test's hand does
/// those through `hand`.
struct HandRig {
    sim: SimSource,
    hand: std::rc::Rc<std::cell::RefCell<Vec<flutterlab::session::Control>>>,
}

impl flutterlab::session::Source for HandRig {
    fn sample_rate_hz(&self) -> f64 {
        self.sim.sample_rate_hz()
    }
    fn poll(&mut self, now_s: f64, out: &mut Vec<flutterlab::sim::Sample>) {
        for c in self.hand.borrow_mut().drain(..) {
            self.sim.control(&c).unwrap();
        }
        self.sim.poll(now_s, out);
    }
    fn control(
        &mut self,
        control: &flutterlab::session::Control,
    ) -> Result<(), flutterlab::session::ControlError> {
        Err(flutterlab::session::ControlError::not_here(
            control,
            flutterlab::session::SourceKind::Rig,
        ))
    }
    fn status(&self) -> flutterlab::session::SourceStatus {
        let mut s = self.sim.status();
        s.kind = flutterlab::session::SourceKind::Rig;
        s.name = "/dev/ttyFAKE".into();
        s
    }
}

#[test]
fn on_the_rig_the_operator_is_asked_for_the_speed_and_each_angle() {
    use flutterlab::session::Control;
    let profile = Profile::nata2();
    let hand = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
    let src = HandRig {
        sim: SimSource::new(&profile, model()).with_seed(7),
        hand: hand.clone(),
    };
    let mut plan = short_plan();
    plan.speeds_m_s = vec![9.0];
    let app = App::new(Config::default(), &profile, Box::new(src))
        .recording_off("--no-record")
        .with_profile_output(Path::new("target/sniffer"), "nata2")
        .with_sniffer_plan(plan);
    let mut c = Headless::new(app, TestBackend::new(80, 24)).unwrap();
    c.wait(0.1).unwrap();
    c.key(KeyCode::Char('S'));
    c.wait(0.2).unwrap();
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(
        s.contains("DO: set the tunnel to 9.00 m/s and press Enter"),
        "{s}"
    );
    // no probe keys on the rig, and no angle the console cannot know
    assert!(!s.contains("]/[ probe") && !s.contains("(at "), "{s}");
    hand.borrow_mut().push(Control::SetSpeed(9.0));
    c.key(KeyCode::Enter);
    wait_until(&mut c, 5.0, |c| {
        c.app.sniffer().unwrap().waiting_for_operator()
    });
    c.draw_now().unwrap();
    let s = screen(&c);
    assert!(
        s.contains("DO: turn the probe's window to -6.0 deg and press Enter"),
        "{s}"
    );
    insta::assert_snapshot!("rig_probe_asked_80x24", s);
    // each angle: the hand turns the window, Enter confirms; at -2 the window shows -1.5: typed
    for a in [-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0] {
        wait_until(&mut c, 5.0, |c| {
            c.app.sniffer().unwrap().waiting_for_operator()
        });
        let actual: f64 = if a == -2.0 { -1.5 } else { a };
        hand.borrow_mut()
            .push(Control::ProbeAngle(actual.to_radians()));
        if a == -2.0 {
            c.key(KeyCode::Char('t'));
            c.type_text("-1.5");
        }
        c.key(KeyCode::Enter);
    }
    wait_until(&mut c, 10.0, |c| phase(c) == Phase::Finished);
    let cal = c.app.sniffer().unwrap();
    let angles: Vec<f64> = cal.points().iter().map(|p| p.angle_deg).collect();
    assert_eq!(angles, vec![-6.0, -4.0, -1.5, 0.0, 2.0, 4.0, 6.0]);
    let f = cal.result().unwrap().pooled.unwrap();
    assert!((f.slope_v_per_deg - 0.2).abs() <= 3.0 * f.slope_uncertainty_v_per_deg);
    assert!((f.offset_v - 23.5).abs() <= 3.0 * f.offset_uncertainty_v);
    assert_eq!(f.linear_range_deg, 4.0);
}
