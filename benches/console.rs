//! Console cost: CPU share, terminal output and display latency at 1 kHz and 20 fps on a
//! 120x40 terminal, simulation included, with an LCO on screen; plus the cost of one frame.
//!
//! Figures printed first (headless run over 60 s of virtual time, bytes counted at a
//! CrosstermBackend writing to a sink; then the real tokio loop for a few seconds of wall time,
//! CPU time from /proc/self/stat), then a criterion benchmark of one frame.

use criterion::Criterion;
use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::clock::WallClock;
use flutterlab::session::source::Source;
use flutterlab::tui::app::Config;
use flutterlab::tui::event_loop::{App, Headless};
use ratatui::backend::{CrosstermBackend, TestBackend};
use ratatui::crossterm::event::KeyCode;
use ratatui::layout::Rect;
use ratatui::{Terminal, TerminalOptions, Viewport};
use std::io::{self, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Counts the bytes written, then drops them.
#[derive(Clone, Default)]
struct Counting(Arc<AtomicU64>);

impl Write for Counting {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.fetch_add(buf.len() as u64, Ordering::Relaxed);
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

fn source(profile: &Profile) -> Box<dyn Source> {
    Box::new(flutterlab::session::SimSource::new(
        profile,
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
    ))
}

fn app(profile: &Profile) -> App {
    App::new(Config::default(), profile, source(profile))
        .with_analyzer(Box::new(flutterlab::analysis::lco::LcoAnalyzer::new(
            profile,
            profile.rig.sample_rate_hz,
        )))
        .recording_off("bench")
}

/// A 120x40 terminal on a counting sink (a fixed viewport: no tty to ask for the size).
fn fixed(w: Counting) -> Terminal<CrosstermBackend<Counting>> {
    Terminal::with_options(
        CrosstermBackend::new(w),
        TerminalOptions {
            viewport: Viewport::Fixed(Rect::new(0, 0, 120, 40)),
        },
    )
    .unwrap()
}

fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Brings the console to an LCO at 13 m/s after a 5 mm kick.
fn to_lco<B: flutterlab::tui::ConsoleBackend>(h: &mut Headless<B>)
where
    B::Error: std::fmt::Display,
{
    h.type_text("s13");
    h.key(KeyCode::Enter);
    h.key(KeyCode::Char('k'));
    h.wait(20.0).unwrap();
}

fn headless_figures(profile: &Profile) {
    let bytes = Counting::default();
    let mut h = Headless::with_terminal(app(profile), fixed(bytes.clone()));
    to_lco(&mut h);
    let b0 = bytes.0.load(Ordering::Relaxed);
    let f0 = h.app.stats.frames;
    let wall = Instant::now();
    h.wait(60.0).unwrap();
    let wall = wall.elapsed().as_secs_f64();
    let b = bytes.0.load(Ordering::Relaxed) - b0;
    let frames = h.app.stats.frames - f0;
    println!(
        "headless 120x40, sim at 1 kHz, LCO on screen ({}), 60 s virtual: {frames} frames, \
         {:.1} kB/s terminal output, {:.0} B/frame, compute {:.1} % of one core, \
         max sample age on screen {:.1} ms",
        h.app
            .state
            .lco
            .map_or("no analysis".into(), |l| l.state.name().to_string()),
        b as f64 / 60.0 / 1e3,
        b as f64 / frames.max(1) as f64,
        100.0 * wall / 60.0,
        h.app.stats.max_latency_s * 1e3
    );
}

fn live_figures(profile: &Profile, secs: f64) {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let bytes = Counting::default();
    let mut terminal = fixed(bytes.clone());
    let mut a = app(profile);
    // Speed and kick first, through the keymap, as an operator would.
    for c in "s13".chars() {
        a.handle_event(key(KeyCode::Char(c)));
    }
    a.handle_event(key(KeyCode::Enter));
    a.handle_event(key(KeyCode::Char('k')));
    let clock = WallClock::new();
    let cpu0 = cpu_seconds();
    let t0 = Instant::now();
    rt.block_on(async {
        flutterlab::tui::run(
            &mut a,
            &mut terminal,
            futures::stream::pending(),
            &clock,
            tokio::time::sleep(Duration::from_secs_f64(secs)),
        )
        .await
    })
    .unwrap();
    let wall = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds().zip(cpu0).map(|(a, b)| a - b);
    println!(
        "live loop 120x40 for {wall:.1} s wall: {} frames ({:.1} fps), {} samples ({:.0}/s), \
         CPU {} of one core, {:.1} kB/s terminal output, max sample age on screen {:.1} ms",
        a.stats.frames,
        a.stats.frames as f64 / wall,
        a.stats.samples,
        a.stats.samples as f64 / wall,
        cpu.map_or("n/a".into(), |c| format!("{:.1} %", 100.0 * c / wall)),
        bytes.0.load(Ordering::Relaxed) as f64 / wall / 1e3,
        a.stats.max_latency_s * 1e3
    );
}

fn key(code: KeyCode) -> ratatui::crossterm::event::Event {
    ratatui::crossterm::event::Event::Key(ratatui::crossterm::event::KeyEvent::new(
        code,
        ratatui::crossterm::event::KeyModifiers::NONE,
    ))
}

fn bench_frame(c: &mut Criterion, profile: &Profile) {
    let mut h = Headless::new(app(profile), TestBackend::new(120, 40)).unwrap();
    to_lco(&mut h);
    c.bench_function("render one 120x40 frame, 10 s window at 1 kHz", |b| {
        b.iter(|| h.draw_now().unwrap())
    });
}

fn main() {
    let profile = Profile::nata2();
    headless_figures(&profile);
    live_figures(&profile, 10.0);
    let mut c = Criterion::default().configure_from_args();
    bench_frame(&mut c, &profile);
    c.final_summary();
}
