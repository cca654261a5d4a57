//! The live charts: the two time axes line up (one y gutter), the rows go to the traces at
//! 80x24, autoscale follows the recent envelope, a frozen display pans through the history
//! with a cursor that reads the values, and the second chart's channel is picked with `c`.
//! Named scenarios on the seeded simulator with the virtual clock, at 80x24 and 120x40.

use flutterlab::analysis::lco::LcoAnalyzer;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::SimSource;
use flutterlab::tui::app::{Config, HISTORY_S, SecondTrace};
use flutterlab::tui::event_loop::{App, Headless, Step};
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::KeyCode;

const SIZES: [(u16, u16); 2] = [(80, 24), (120, 40)];

fn sim_console(w: u16, h: u16) -> Headless<TestBackend> {
    let profile = Profile::nata2();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let app = App::new(
        Config::default(),
        &profile,
        Box::new(SimSource::new(&profile, model)),
    )
    .with_analyzer(Box::new(LcoAnalyzer::new(
        &profile,
        profile.rig.sample_rate_hz,
    )))
    .recording_off("--no-record");
    Headless::new(app, TestBackend::new(w, h)).unwrap()
}

fn screen(h: &Headless<TestBackend>) -> String {
    format!("{}", h.backend())
}

fn key(c: char) -> Step {
    Step::Key(KeyCode::Char(c))
}

fn speed(u: &str) -> Vec<Step> {
    vec![key('s'), Step::Type(u.into()), Step::Key(KeyCode::Enter)]
}

fn kick_mm(mm: &str) -> Vec<Step> {
    vec![key('K'), Step::Type(mm.into()), Step::Key(KeyCode::Enter)]
}

/// The rows of the screen, as the backend prints them (without the quotes).
fn rows(s: &str) -> Vec<String> {
    s.lines().map(|l| l.trim_matches('"').to_string()).collect()
}

/// The column of each chart's y axis (the `│` after the labels), per chart, top to bottom:
/// the rows between a chart's title row (`┌ plunge` / `┌ pitch` ...) and its bottom border.
fn axis_columns(s: &str) -> Vec<Vec<usize>> {
    let mut charts = Vec::new();
    let mut cur: Option<Vec<usize>> = None;
    for row in rows(s) {
        let chars: Vec<char> = row.chars().collect();
        if chars.first() == Some(&'┌') {
            if let Some(c) = cur.take() {
                charts.push(c);
            }
            // the side panel at 120 columns has its own box: only the charts' titles
            let title: String = chars.iter().take(20).collect();
            if !title.contains("LCO") && !title.contains("Keys") {
                cur = Some(Vec::new());
            }
            continue;
        }
        if chars.first() == Some(&'└') {
            if let Some(c) = cur.take() {
                charts.push(c);
            }
            continue;
        }
        // (the time labels' row has no axis: its only other `│` is the closing border)
        if let Some(c) = cur.as_mut()
            && let Some(i) = chars
                .iter()
                .skip(1)
                .take(12)
                .position(|ch| *ch == '│' || *ch == '└')
        {
            c.push(i + 1);
        }
    }
    charts
}

fn assert_aligned(s: &str) {
    let charts = axis_columns(s);
    assert_eq!(charts.len(), 2, "two charts:\n{s}");
    let first = charts[0][0];
    for (k, c) in charts.iter().enumerate() {
        assert!(
            c.iter().all(|&i| i == first),
            "chart {k}'s axis is not at column {first}: {c:?}\n{s}"
        );
    }
}

/// Rows of the first chart that hold data (inside the border, not the time axis).
fn plunge_rows(s: &str) -> usize {
    axis_columns(s)[0].len()
}

#[test]
fn the_two_time_axes_line_up_and_the_traces_get_the_rows() {
    let mut steps = speed("13");
    steps.push(key('k'));
    steps.push(Step::Wait(20.0));
    for &(w, h) in &SIZES {
        let mut c = sim_console(w, h);
        c.run(&steps).unwrap();
        let s = screen(&c);
        assert_aligned(&s);
        // 80x24: six rows of plunge, seven of pitch (was seven and four, the LCO panel boxed)
        if h == 24 {
            assert_eq!(plunge_rows(&s), 6, "{s}");
            assert_eq!(
                axis_columns(&s)[1].len(),
                8,
                "seven rows and the axis line: {s}"
            );
        }
        // the analysis keeps its line under the charts (its panel beside them at 120)
        if w == 80 {
            assert!(s.contains("LCO  h 16.13 mm  a 6.46 deg"), "{s}");
        }
    }
    // aligned whatever the second chart shows and at rest
    for steps in [
        vec![Step::Wait(1.0)],
        vec![Step::Wait(1.0), key('c'), key('c')],
    ] {
        let mut c = sim_console(80, 24);
        c.run(&steps).unwrap();
        assert_aligned(&screen(&c));
    }
}

#[test]
fn autoscale_follows_the_recent_envelope_not_an_old_transient() {
    // 30 mm at 13 m/s: the start is clipped once the LCO (16 mm) has settled within the window
    let mut steps = speed("13");
    steps.extend(kick_mm("30"));
    steps.push(Step::Wait(7.0));
    for &(w, h) in &SIZES {
        let mut c = sim_console(w, h);
        c.run(&steps).unwrap();
        let s = screen(&c);
        insta::assert_snapshot!(format!("recent_autoscale_{w}x{h}"), s);
        assert!(
            s.contains("plunge h (mm, auto) +/-20, older peaks clipped"),
            "{s}"
        );
        assert_aligned(&s);
        // a fixed scale is the alarm limit, nothing clipped
        c.run(&[key('a')]).unwrap();
        c.draw_now().unwrap();
        let s = screen(&c);
        assert!(s.contains("plunge h (mm, fixed) +/-40 "), "{s}");
        assert!(!s.contains("clipped"), "{s}");
    }
}

#[test]
fn c_picks_the_second_charts_channel() {
    let mut steps = speed("13");
    steps.push(key('k'));
    steps.push(Step::Wait(6.0));
    steps.push(key('c'));
    for &(w, h) in &SIZES {
        let mut c = sim_console(w, h);
        c.run(&steps).unwrap();
        let s = screen(&c);
        insta::assert_snapshot!(format!("second_chart_balance_{w}x{h}"), s);
        assert!(s.contains("balance F_y (N, auto)"), "{s}");
        assert!(
            s.contains("second chart: balance F_y (N); c for the next"),
            "{s}"
        );
        assert_aligned(&s);
        // every channel in turn, then pitch again; the speed reads the pitot's 13 m/s
        for want in [
            "balance T_z (N m",
            "plunge accel (m/s^2",
            "pitch accel (rad/s^2",
            "tunnel speed (pitot) (m/s",
            "gust angle (sniffer) (deg",
            "pitch alpha (deg",
        ] {
            c.run(&[key('c')]).unwrap();
            c.draw_now().unwrap();
            let s = screen(&c);
            assert!(s.contains(want), "{want}: {s}");
            if want.starts_with("tunnel speed") {
                let title = rows(&s)
                    .into_iter()
                    .find(|r| r.starts_with('┌') && r.contains("tunnel speed (pitot)"))
                    .unwrap();
                // a range about 13 m/s, not +/- about zero
                assert!(title.contains(" to 13") || title.contains("12"), "{title}");
            }
        }
        assert_eq!(c.app.state.display.second, SecondTrace::Pitch);
    }
}

#[test]
fn frozen_the_view_pans_back_and_a_cursor_reads_the_values() {
    let mut steps = speed("13");
    steps.push(key('k'));
    steps.push(Step::Wait(30.0));
    steps.push(key('f'));
    // the cursor starts at the newest sample; ten steps back is a quarter window (2.5 s)
    steps.extend(std::iter::repeat_n(Step::Key(KeyCode::Left), 10));
    for &(w, h) in &SIZES {
        let mut c = sim_console(w, h);
        c.run(&steps).unwrap();
        let d = &c.app.state.display;
        let cursor = d.cursor_s.expect("the cursor is on");
        assert!((cursor - 27.5).abs() < 1e-9, "{cursor}");
        let s = screen(&c);
        insta::assert_snapshot!(format!("frozen_cursor_{w}x{h}"), s);
        // the value at the cursor, in each chart's title
        let point = c.app.state.shown_trace().nearest(cursor).copied().unwrap();
        assert!(
            s.contains(&format!("| 27.500 s: {:.3} mm", point.h_m * 1e3)),
            "{s}"
        );
        assert!(
            s.contains(&format!(
                "| 27.500 s: {:.3} deg",
                point.alpha_rad.to_degrees()
            )),
            "{s}"
        );
        assert_aligned(&s);
        // , pans back half a window twice: the view ends 10 s before the freeze
        c.run(&[key(','), key(',')]).unwrap();
        c.draw_now().unwrap();
        assert_eq!(c.app.state.display.pan_s, 10.0);
        let s = screen(&c);
        assert!(s.contains("20.0 s│"), "the time axis ends at 20 s: {s}");
        // the cursor stays within the view
        let cursor = c.app.state.display.cursor_s.unwrap();
        assert!((10.0..=20.0).contains(&cursor), "{cursor}");
        // . pans on again, never beyond the freeze
        c.run(&[key('.'), key('.'), key('.'), key('.')]).unwrap();
        assert_eq!(c.app.state.display.pan_s, 0.0);
        // live again: cursor and pan gone
        c.run(&[key('f')]).unwrap();
        assert!(c.app.state.display.cursor_s.is_none());
        assert_eq!(c.app.state.display.pan_s, 0.0);
    }
}

#[test]
fn the_history_reaches_ten_minutes_back_and_panning_stops_at_its_start() {
    let mut c = sim_console(80, 24);
    c.run(&speed("13")).unwrap();
    c.run(&[key('k'), Step::Wait(130.0), key('f')]).unwrap();
    const { assert!(HISTORY_S >= 600.0) };
    let (first, last) = c.app.state.shown_trace().span();
    assert!(
        first <= 0.001 && (last - 130.0).abs() < 1e-6,
        "{first} {last}"
    );
    // back to the start: 130 s of history, a 10 s window
    for _ in 0..40 {
        c.run(&[key(',')]).unwrap();
    }
    let pan = c.app.state.display.pan_s;
    assert!((pan - (last - first - 10.0)).abs() < 1e-9, "{pan}");
    c.draw_now().unwrap();
    assert!(screen(&c).contains("0.0 "), "{}", screen(&c));
    // Left and Right outside a freeze say how to use them
    c.run(&[key('f'), Step::Key(KeyCode::Left)]).unwrap();
    let m = c.app.state.message.clone().unwrap_or_default();
    assert!(m.contains("f freezes"), "{m}");
}
