//! The control screen: the armed loop's state, the flap against its command, the saturation,
//! the loop's latency and jitter, the last disarm, and the preconditions of arming.

use super::base::Theme;
use super::text_fit;
use crate::session::arming::Phase;
use crate::tui::app::State;
use crate::tui::control::ControlView;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType, Paragraph};

/// The flap trace's window, s.
pub const TRACE_WINDOW_S: f64 = 10.0;

pub fn render(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let cols = area.width as usize;
    let Some(c) = &state.control else {
        let lines = vec![
            Line::styled(" Control", theme.title()),
            Line::raw(""),
            Line::raw(" No controller loaded."),
            Line::raw(text_fit::shorten(
                " Start the console with --controller C.toml (flutterlab control design \
                 writes one); Esc goes back.",
                cols,
            )),
        ];
        frame.render_widget(Paragraph::new(lines), area);
        return;
    };
    let pre_rows = if area.height >= 30 {
        c.preconditions.len() as u16 + 1
    } else {
        0
    };
    let [head, chart_area, pre] = Layout::vertical([
        Constraint::Length(5),
        Constraint::Min(5),
        Constraint::Length(pre_rows),
    ])
    .areas(area);
    frame.render_widget(Paragraph::new(status_lines(c, cols, theme)), head);
    chart(state, c, frame, chart_area, theme);
    if pre_rows > 0 {
        let mut lines = vec![Line::styled(" Preconditions of arming", theme.title())];
        for p in &c.preconditions {
            let (mark, style) = if p.ok {
                ("ok  ", theme.fg(Color::Green))
            } else {
                ("NO  ", theme.alarm())
            };
            lines.push(Line::from(vec![
                Span::raw(" "),
                Span::styled(mark, style),
                Span::raw(text_fit::shorten(
                    &format!("{}: {}", p.name, p.detail),
                    cols.saturating_sub(5),
                )),
            ]));
        }
        frame.render_widget(Paragraph::new(lines), pre);
    }
}

/// An axis label in degrees: whole degrees from 10 on, tenths below.
fn deg_label(d: f64) -> String {
    if d.abs() >= 10.0 {
        format!("{d:.0}")
    } else {
        format!("{d:.1}")
    }
}

fn deg(r: f64) -> f64 {
    r.to_degrees()
}

fn status_lines(c: &ControlView, cols: usize, theme: &Theme) -> Vec<Line<'static>> {
    let s = &c.status;
    let phase_style = match s.phase {
        Phase::Armed { .. } => theme
            .fg(Color::Black)
            .bg(Color::Green)
            .add_modifier(Modifier::BOLD),
        Phase::Checking { .. } | Phase::Disarming => theme.fg(Color::Yellow),
        Phase::Disarmed => theme.title(),
    };
    let phase = format!(" {} ", s.phase.label());
    let law = format!(
        "  {} from {}, limits {:.1} deg, {:.0} deg/s, arms {}",
        s.law,
        c.file,
        deg(c.deflection_rad),
        deg(c.rate_rad_s),
        s.arms
    );
    let flap = match s.flap_rad {
        Some(f) => format!("{:+.2} deg", deg(f)),
        None => "no reading".into(),
    };
    let demand = match s.demand_rad {
        Some(d) => format!("{:+.2} deg", deg(d)),
        None => "-".into(),
    };
    let line2 = format!(
        " flap {flap}   command {:+.2} deg   law asks {demand}",
        deg(s.command_rad)
    );
    let (sat, sat_style) = match (s.saturated, s.saturated_since_s) {
        (true, Some(since)) => (
            format!(
                " SATURATED {:.2} s (disarms after {:.2} s)",
                (c.trace.back().map_or(since, |p| p.t_s) - since).max(0.0),
                crate::session::arming::SATURATION_HOLD_S
            ),
            theme.alarm(),
        ),
        _ => (" not saturated".to_string(), theme.dim()),
    };
    let t = &s.timing;
    // On the rig the link's own figure, from the frame's read to the command's write, comes
    // first, then the loop's step on the reader thread (the read to the command queued).
    let port = c.port_latency.map(|l| {
        format!(
            " port to port {:.0} us (p99 {:.0}, max {:.0}); step {:.0} us, {} missed{}",
            l.mean_us,
            l.p99_us,
            l.max_us,
            t.mean_s * 1e6,
            t.total_misses,
            match c.realtime {
                Some(true) => ", RT",
                Some(false) => ", not RT",
                None => "",
            }
        )
    });
    let timing = format!(
        " latency {:.0} us (max {:.0}), jitter {:.0} us, deadlines missed {} ({} in last {:.0} s)",
        t.mean_s * 1e6,
        t.max_s * 1e6,
        t.jitter_s * 1e6,
        t.total_misses,
        s.recent_misses,
        crate::session::arming::MISS_WINDOW_S
    );
    let (last, last_style) = match &s.last_disarm {
        Some((t, r)) => (
            format!(" last disarm at {t:.2} s: {r}"),
            theme.fg(Color::Yellow),
        ),
        None => (" no disarm yet".to_string(), theme.dim()),
    };
    vec![
        Line::from(vec![
            Span::styled(phase, phase_style),
            Span::raw(text_fit::shorten(&law, cols.saturating_sub(12))),
        ]),
        Line::raw(text_fit::shorten(&line2, cols)),
        Line::from(vec![Span::styled(text_fit::shorten(&sat, cols), sat_style)]),
        Line::raw(text_fit::shorten(port.as_ref().unwrap_or(&timing), cols)),
        Line::styled(text_fit::shorten(&last, cols), last_style),
    ]
}

fn chart(state: &State, c: &ControlView, frame: &mut Frame, area: Rect, theme: &Theme) {
    let t_last = c.trace.back().map_or(0.0, |p| p.t_s);
    let (t0, t1) = super::charts::time_span(t_last, TRACE_WINDOW_S);
    let cmd: Vec<(f64, f64)> = c
        .trace
        .iter()
        .filter(|p| p.t_s >= t0)
        .map(|p| (p.t_s, deg(p.command_rad)))
        .collect();
    let flap: Vec<(f64, f64)> = c
        .trace
        .iter()
        .filter(|p| p.t_s >= t0)
        .filter_map(|p| p.flap_rad.map(|f| (p.t_s, deg(f))))
        .collect();
    let y = deg(c.deflection_rad);
    let marker = if state.config.ascii {
        Marker::Dot
    } else {
        Marker::Braille
    };
    let chart = Chart::new(vec![
        Dataset::default()
            .name("command")
            .marker(marker)
            .graph_type(GraphType::Line)
            .style(theme.fg(Color::Yellow))
            .data(&cmd),
        Dataset::default()
            .name("flap")
            .marker(marker)
            .graph_type(GraphType::Line)
            .style(theme.fg(Color::Cyan))
            .data(&flap),
    ])
    .block(Block::bordered().title(Span::styled(
        " flap (deg) against its command, limits +-deflection ",
        theme.title(),
    )))
    .x_axis(
        Axis::default()
            .bounds([t0, t1])
            .labels(vec![format!("{t0:.0} s"), format!("{t1:.0} s")]),
    )
    .y_axis(Axis::default().bounds([-y, y]).labels(vec![
        deg_label(-y),
        "0".into(),
        deg_label(y),
    ]));
    frame.render_widget(chart, area);
}
