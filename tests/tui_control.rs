//! The control screen in the console, driven headless (seeded simulator with the flap, virtual
//! clock, a loop timer moved by 20 us a call, scripted keys: deterministic): snapshots at 80x24
//! and 120x40 disarmed, armed, and auto-disarmed (the flap saturated); the arming needs its
//! confirmation; `D` disarms from every screen, above a typed entry too; the help lists it.

use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::session::arming::{Arming, ArmingLimits, Phase};
use flutterlab::tui::app::{Config, Modal, ScreenKind};
use flutterlab::tui::event_loop::{App, Headless};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;
use std::cell::Cell;
use std::rc::Rc;

const SIZES: [(u16, u16); 2] = [(80, 24), (120, 40)];

/// A plunge-rate feedback within +-`deflection_deg`.
fn controller(k_h_dot: f64, deflection_deg: f64) -> String {
    format!(
        "kind = \"rate-feedback\"\nsample_rate_hz = 1000.0\ndesign_speed_m_s = 12.0\n\
         [limits]\ndeflection_rad = {}\nrate_rad_s = 6.0\n\
         [rate_feedback]\nk_alpha_dot_s = 0.0\nk_h_dot_rad_s_per_m = {k_h_dot}\ncutoff_hz = 25.0\n",
        f64::to_radians(deflection_deg)
    )
}

fn console(w: u16, h: u16, profile: &Profile, ctl: &str, config: Config) -> Headless<TestBackend> {
    let file = flutterlab::control::file::ControllerFile::parse(ctl).unwrap();
    let arming = Arming::new(
        file.build_loop().unwrap(),
        ArmingLimits::from_profile(profile),
    );
    let clock = Rc::new(Cell::new(0.0));
    let app = App::new(
        config,
        profile,
        Box::new(
            SimSource::new(
                profile,
                ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
            )
            .with_seed(7),
        ),
    )
    .recording_off("--no-record")
    .with_loop_timer(Box::new(move || {
        clock.set(clock.get() + 20e-6);
        clock.get()
    }))
    .with_controller(arming, "lco.toml");
    let mut c = Headless::new(app, TestBackend::new(w, h)).unwrap();
    c.wait(0.2).unwrap();
    c
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

fn phase(c: &Headless<TestBackend>) -> Phase {
    c.app.state.control.as_ref().unwrap().status.phase.clone()
}

/// Wind at 13 m/s, the wing kicked into its LCO, then the control screen.
fn in_lco(c: &mut Headless<TestBackend>) {
    c.key(KeyCode::Char('s'));
    c.type_text("13");
    c.key(KeyCode::Enter);
    c.key(KeyCode::Char('k'));
    c.wait(3.0).unwrap();
    c.key(KeyCode::Char('C'));
    assert_eq!(c.app.state.screen.kind(), ScreenKind::Control);
    c.wait(0.2).unwrap();
}

fn arm(c: &mut Headless<TestBackend>) {
    c.key(KeyCode::Char('A'));
    assert_eq!(c.app.state.modal(), Some(&Modal::ConfirmArm));
    c.key(KeyCode::Enter);
    c.wait(0.5).unwrap();
}

#[test]
fn the_control_screen_disarmed_armed_and_auto_disarmed() {
    let profile = Profile::nata2_flap();
    for (w, h) in SIZES {
        // A plunge-rate feedback within +-10 deg.
        let mut c = console(w, h, &profile, &controller(0.2, 10.0), Config::default());
        in_lco(&mut c);
        c.draw_now().unwrap();
        let s = screen(&c);
        assert!(s.contains("DISARMED"), "{s}");
        insta::assert_snapshot!(format!("disarmed_{w}x{h}"), s);

        // The confirmation shows the preconditions.
        c.key(KeyCode::Char('A'));
        c.draw_now().unwrap();
        let s = screen(&c);
        assert!(
            s.contains("Arm the controller?") && s.contains("centred"),
            "{s}"
        );
        c.key(KeyCode::Enter);
        c.wait(1.0).unwrap();
        assert!(matches!(phase(&c), Phase::Armed { .. }), "{:?}", phase(&c));
        c.draw_now().unwrap();
        insta::assert_snapshot!(format!("armed_{w}x{h}"), screen(&c));
    }
    // Auto-disarmed: the same law within +-0.5 deg saturates in the LCO.
    for (w, h) in SIZES {
        let mut c = console(w, h, &profile, &controller(5.0, 0.5), Config::default());
        in_lco(&mut c);
        arm(&mut c);
        c.wait(2.0).unwrap();
        assert_eq!(phase(&c), Phase::Disarmed);
        c.draw_now().unwrap();
        let s = screen(&c);
        assert!(s.contains("flap saturated for 0.5"), "{s}");
        insta::assert_snapshot!(format!("auto_disarmed_{w}x{h}"), s);
    }
}

#[test]
fn arming_needs_its_confirmation_and_any_other_key_cancels() {
    let profile = Profile::nata2_flap();
    let mut c = console(80, 24, &profile, &controller(1.0, 10.0), Config::default());
    in_lco(&mut c);
    c.key(KeyCode::Char('A'));
    c.key(KeyCode::Char('n'));
    c.wait(0.5).unwrap();
    assert_eq!(phase(&c), Phase::Disarmed);
    assert_eq!(c.app.state.message.as_deref(), Some("arming cancelled"));
}

#[test]
fn d_disarms_from_every_screen_and_above_a_typed_entry() {
    let profile = Profile::nata2_flap();
    let mut c = console(80, 24, &profile, &controller(1.0, 10.0), Config::default());
    in_lco(&mut c);
    arm(&mut c);
    assert!(matches!(phase(&c), Phase::Armed { .. }));
    // From the live screen with a marker note half typed: D disarms, the note stays open.
    c.key(KeyCode::Esc);
    assert_eq!(c.app.state.screen.kind(), ScreenKind::Live);
    c.key(KeyCode::Char('n'));
    c.type_text("flap");
    c.key(KeyCode::Char('D'));
    assert_eq!(c.app.state.modal(), Some(&Modal::Marker("flap".into())));
    c.wait(0.2).unwrap();
    assert!(!phase(&c).active() || phase(&c) == Phase::Disarming);
    c.wait(0.5).unwrap();
    assert_eq!(phase(&c), Phase::Disarmed);
    let last = c
        .app
        .state
        .control
        .as_ref()
        .unwrap()
        .status
        .last_disarm
        .clone();
    assert_eq!(last.unwrap().1, "disarmed by the operator");
    c.key(KeyCode::Esc);
    // From the sweep screen.
    c.key(KeyCode::Char('C'));
    arm(&mut c);
    assert!(matches!(phase(&c), Phase::Armed { .. }));
    c.key(KeyCode::Esc);
    c.key(KeyCode::Char('b'));
    assert_eq!(c.app.state.screen.kind(), ScreenKind::Sweep);
    c.key(KeyCode::Char('D'));
    c.wait(0.5).unwrap();
    assert_eq!(phase(&c), Phase::Disarmed);
}

#[test]
fn the_help_lists_the_disarm_key_on_every_screen_and_ascii_holds() {
    let profile = Profile::nata2_flap();
    let config = Config {
        ascii: true,
        color: false,
        ..Config::default()
    };
    let mut c = console(120, 40, &profile, &controller(1.0, 10.0), config);
    for screen in [None, Some('C'), Some('b')] {
        if let Some(k) = screen {
            c.key(KeyCode::Esc);
            c.key(KeyCode::Char(k));
        }
        c.key(KeyCode::Char('?'));
        c.draw_now().unwrap();
        let s = screen_text(&c);
        assert!(s.contains("DISARM, from every screen"), "{s}");
        c.key(KeyCode::Esc);
    }
    c.key(KeyCode::Esc);
    c.key(KeyCode::Char('C'));
    c.wait(0.3).unwrap();
    c.draw_now().unwrap();
    let s = screen_text(&c);
    assert!(s.is_ascii(), "{s}");
    assert!(s.contains("D DISARM"), "the footer offers it: {s}");
}

fn screen_text(c: &Headless<TestBackend>) -> String {
    screen(c)
}

/// With a controller loaded the console brings the source up to the clock every sample
/// period (1 ms at 1 kHz), so the loop steps each sample as it comes; without one every
/// `TICK_S`.
#[test]
fn with_a_controller_the_source_is_polled_every_sample() {
    use flutterlab::tui::event_loop::TICK_S;
    let profile = Profile::nata2_flap();
    let c = console(80, 24, &profile, &controller(1.0, 10.0), Config::default());
    assert_eq!(c.app.tick_period_s(), 1.0 / profile.rig.sample_rate_hz);
    let plain = App::new(
        Config::default(),
        &profile,
        Box::new(SimSource::new(
            &profile,
            ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
        )),
    );
    assert_eq!(plain.tick_period_s(), TICK_S);
}
