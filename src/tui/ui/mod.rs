//! Rendering: a pure function of the state. Fits 80x24 and uses more room when there is some.

mod charts;
mod header;
mod overlay;
mod panel;

pub use charts::{SCROLL_STEPS, decimate, nice_scale, time_span};

use super::app::State;
use super::keymap;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Wrap};

/// Smallest terminal the console lays out in.
pub const MIN_WIDTH: u16 = 60;
pub const MIN_HEIGHT: u16 = 16;
/// From this width on, the LCO panel sits beside the charts.
pub const WIDE: u16 = 100;

/// Styles; with colours off (`NO_COLOR`) no colour is ever set, only modifiers.
#[derive(Debug, Clone, Copy)]
pub struct Theme {
    pub color: bool,
}

impl Theme {
    pub fn fg(&self, c: Color) -> Style {
        if self.color {
            Style::default().fg(c)
        } else {
            Style::default()
        }
    }

    pub fn alarm(&self) -> Style {
        let s = Style::default().add_modifier(Modifier::BOLD | Modifier::REVERSED);
        if self.color { s.fg(Color::Red) } else { s }
    }

    pub fn key(&self) -> Style {
        self.fg(Color::Cyan).add_modifier(Modifier::BOLD)
    }

    pub fn dim(&self) -> Style {
        if self.color {
            Style::default().fg(Color::DarkGray)
        } else {
            Style::default()
        }
    }

    pub fn title(&self) -> Style {
        Style::default().add_modifier(Modifier::BOLD)
    }
}

/// Draws the whole screen.
pub fn render(state: &State, frame: &mut Frame) {
    let area = frame.area();
    let theme = Theme {
        color: state.config.color,
    };
    if area.width < MIN_WIDTH || area.height < MIN_HEIGHT {
        too_small(area, frame, &theme);
        return;
    }
    let [head, alarm, body, footer] = Layout::vertical([
        Constraint::Length(2),
        Constraint::Length(1),
        Constraint::Min(8),
        Constraint::Length(1),
    ])
    .areas(area);
    header::render(state, frame, head, &theme);
    alarm_line(state, frame, alarm, &theme);
    if area.width >= WIDE {
        let [charts_area, side] =
            Layout::horizontal([Constraint::Min(40), Constraint::Length(34)]).areas(body);
        charts::render(state, frame, charts_area, &theme);
        panel::render_side(state, frame, side, &theme);
    } else {
        let [charts_area, panel_area] =
            Layout::vertical([Constraint::Min(6), Constraint::Length(3)]).areas(body);
        charts::render(state, frame, charts_area, &theme);
        panel::render_strip(state, frame, panel_area, &theme);
    }
    footer_line(state, frame, footer, &theme);
    overlay::render(state, frame, area, &theme);
}

fn too_small(area: Rect, frame: &mut Frame, theme: &Theme) {
    let text = vec![
        Line::styled("Terminal too small", theme.alarm()),
        Line::raw(format!(
            "{}x{}: flutterlab needs at least {MIN_WIDTH}x{MIN_HEIGHT}.",
            area.width, area.height
        )),
        Line::raw("Acquisition and recording go on. q quits."),
    ];
    frame.render_widget(Paragraph::new(text).wrap(Wrap { trim: true }), area);
}

fn alarm_line(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let line = if let Some(msg) = &state.alarm {
        Line::styled(format!(" ALARM: {msg} "), theme.alarm())
    } else if let Some(msg) = &state.message {
        Line::styled(format!(" {msg}"), theme.dim())
    } else {
        Line::raw("")
    };
    frame.render_widget(Paragraph::new(line), area);
}

fn footer_line(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let items: Vec<&'static str> = keymap::bindings_for(state.source.kind)
        .iter()
        .filter_map(|b| b.footer)
        .collect();
    // "? help" and "q quit" always show; the others while they fit.
    let reserved: Vec<&str> = items
        .iter()
        .copied()
        .filter(|t| t.starts_with("? ") || t.starts_with("q "))
        .collect();
    let reserved_len: usize = reserved.iter().map(|t| t.len() + 2).sum();
    let mut used = 1 + reserved_len;
    let mut shown: Vec<&str> = Vec::new();
    for t in items.iter().filter(|t| !reserved.contains(t)) {
        if used + t.len() + 2 <= area.width as usize {
            used += t.len() + 2;
            shown.push(t);
        }
    }
    shown.extend(reserved);
    let mut spans = vec![Span::raw(" ")];
    for t in shown {
        let (k, word) = t.split_once(' ').unwrap_or((t, ""));
        spans.push(Span::styled(k.to_string(), theme.key()));
        spans.push(Span::raw(format!(" {word}  ")));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), area);
}

/// `1.2 MB` style byte counts.
pub fn human_bytes(b: u64) -> String {
    let b = b as f64;
    if b < 1e3 {
        format!("{b} B")
    } else if b < 1e6 {
        format!("{:.1} kB", b / 1e3)
    } else if b < 1e9 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.2} GB", b / 1e9)
    }
}

/// `mm:ss` durations.
pub fn mmss(s: f64) -> String {
    let s = s.max(0.0) as u64;
    format!("{:02}:{:02}", s / 60, s % 60)
}
