//! Snapshots of named multi-step console scenarios, at 80x24 and 120x40, driven headless
//! (TestBackend, scripted keys, virtual clock).

use flutterlab::model::Profile;
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless, Step};
use flutterlab::tui::source::TestSource;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;

fn test_console(w: u16, h: u16) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    let app = App::new(
        Config::default(),
        &profile,
        Box::new(TestSource::new(profile.rig.sample_rate_hz)),
    )
    .recording_off("--no-record");
    Headless::new(app, TestBackend::new(w, h)).unwrap()
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

#[test]
fn test_source_lco_80x24() {
    let mut c = test_console(80, 24);
    c.run(&[
        Step::Type("s".into()),
        Step::Type("13".into()),
        Step::Key(KeyCode::Enter),
        Step::Key(KeyCode::Char('k')),
        Step::Wait(12.0),
    ])
    .unwrap();
    insta::assert_snapshot!(screen(&c));
}

#[test]
fn test_source_lco_120x40_help() {
    let mut c = test_console(120, 40);
    c.run(&[
        Step::Key(KeyCode::PageUp),
        Step::Wait(1.0),
        Step::Key(KeyCode::Char('?')),
    ])
    .unwrap();
    insta::assert_snapshot!(screen(&c));
}
