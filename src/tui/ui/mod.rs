//! Rendering: a pure function of the state. Fits 80x24 and uses more room when there is some.

mod base;
mod charts;
mod control;
pub mod events;
pub(crate) mod gust;
mod header;
mod identify;
mod overlay;
mod panel;
mod plot;
mod sniffer;
pub(crate) mod sweep;
pub(crate) mod text_fit;

use base::frame_areas;
pub use base::{MIN_HEIGHT, MIN_WIDTH, Theme, WIDE, body_area, human_bytes, mmss, rec_text};
pub use charts::{SCROLL_STEPS, decimate, time_span};
pub use plot::nice_scale;

use super::app::State;
use super::keymap;
use crate::session::acquisition::RecStatus;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Wrap};

/// Draws the whole screen; with `--ascii` every cell is 7-bit ASCII.
pub fn render(state: &State, frame: &mut Frame) {
    render_screen(state, frame);
    if state.config.ascii {
        asciify(frame.buffer_mut());
    }
}

/// The 7-bit stand-in for a symbol ratatui draws (box lines, chart axes and the charts' dot
/// and block markers), `?` for anything else outside ASCII.
pub fn ascii_symbol(symbol: &str) -> &'static str {
    let mut chars = symbol.chars();
    let (Some(c), None) = (chars.next(), chars.next()) else {
        return "?";
    };
    match c {
        '\u{2022}' | '\u{00b7}' | '\u{2219}' => "*",
        '\u{2588}' => "#",
        '\u{2026}' => ".",
        '\u{2013}' | '\u{2014}' | '\u{2212}' => "-",
        '\u{2500}'..='\u{257f}' => {
            // Box drawing: horizontals, verticals, and the corners and tees where they meet.
            match c {
                '\u{2500}' | '\u{2501}' | '\u{2504}' | '\u{2505}' | '\u{2508}' | '\u{2509}'
                | '\u{254c}' | '\u{254d}' | '\u{2550}' | '\u{2574}' | '\u{2576}' | '\u{2578}'
                | '\u{257a}' | '\u{257c}' | '\u{257e}' => "-",
                '\u{2502}' | '\u{2503}' | '\u{2506}' | '\u{2507}' | '\u{250a}' | '\u{250b}'
                | '\u{254e}' | '\u{254f}' | '\u{2551}' | '\u{2575}' | '\u{2577}' | '\u{2579}'
                | '\u{257b}' | '\u{257d}' | '\u{257f}' => "|",
                _ => "+",
            }
        }
        _ => "?",
    }
}

/// Replaces every non-ASCII symbol in the buffer ([`ascii_symbol`]).
fn asciify(buf: &mut ratatui::buffer::Buffer) {
    for cell in buf.content.iter_mut() {
        if !cell.symbol().is_ascii() {
            let s = ascii_symbol(cell.symbol());
            cell.set_symbol(s);
        }
    }
}

/// Rows the alarm line may take where the traces fill the screen (the live and the replay
/// screens): an alarm or a message too long for one row wraps rather than being cut.
pub const ALARM_ROWS: usize = 3;

fn render_screen(state: &State, frame: &mut Frame) {
    let area = frame.area();
    let theme = Theme {
        color: state.config.color,
    };
    if area.width < MIN_WIDTH || area.height < MIN_HEIGHT {
        too_small(area, frame, &theme);
        return;
    }
    let traces = matches!(
        state.screen,
        super::app::Screen::Live(_) | super::app::Screen::Replay(_)
    );
    let alarm_lines = alarm_lines(
        state,
        area.width as usize,
        if traces { ALARM_ROWS } else { 1 },
        &theme,
    );
    let [head, alarm, body, footer] = frame_areas(area, alarm_lines.len() as u16);
    header::render(state, frame, head, &theme);
    frame.render_widget(Paragraph::new(alarm_lines), alarm);
    if let super::app::Screen::Identify(w) = &state.screen {
        identify::render(state, w, frame, body, &theme);
    } else if let super::app::Screen::Sweep(w) = &state.screen {
        sweep::render(w, state.config.ascii, frame, body, &theme);
    } else if let super::app::Screen::Gust(w) = &state.screen {
        gust::render(w, state.config.ascii, frame, body, &theme);
    } else if let super::app::Screen::Sniffer(w) = &state.screen {
        sniffer::render(w, frame, body, &theme);
    } else if let super::app::Screen::Control(_) = &state.screen {
        control::render(state, frame, body, &theme);
    } else if area.width >= WIDE {
        let [charts_area, side] =
            Layout::horizontal([Constraint::Min(40), Constraint::Length(34)]).areas(body);
        charts::render(state, frame, charts_area, &theme);
        panel::render_side(state, frame, side, &theme);
    } else {
        let [charts_area, panel_area] =
            Layout::vertical([Constraint::Min(6), Constraint::Length(1)]).areas(body);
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

/// `text` in at most `rows` rows of `cols` columns: wrapped at spaces (the rows after the
/// first indented by one column), the last row shortened only when even `rows` rows cannot
/// hold it (then the log, `h`, has it whole).
fn wrapped(text: &str, cols: usize, rows: usize) -> Vec<String> {
    let one = format!(" {text}");
    if rows <= 1 || text_fit::width(&one) <= cols {
        return vec![text_fit::shorten(&one, cols)];
    }
    let mut lines: Vec<String> = text_fit::wrap(text, cols.saturating_sub(1))
        .into_iter()
        .map(|l| format!(" {l}"))
        .collect();
    if lines.len() > rows {
        let rest = lines[rows - 1..].join(" ");
        lines.truncate(rows - 1);
        let more = " (h: all of it)";
        let room = cols.saturating_sub(text_fit::width(more));
        lines.push(text_fit::shorten(rest.trim_end(), room) + more);
    }
    lines
}

/// The alarm line: the newest alarm waiting for acknowledgement, a recording that stopped,
/// or the last message; in up to `rows` rows, wrapped.
fn alarm_lines(state: &State, cols: usize, rows: usize, theme: &Theme) -> Vec<Line<'static>> {
    let styled = |lines: Vec<String>, style: Style| -> Vec<Line<'static>> {
        lines.into_iter().map(|l| Line::styled(l, style)).collect()
    };
    if let Some((a, more)) = state.alarm() {
        // The newest alarm waiting for acknowledgement, with its time; it stays until `x`.
        // On the rig's sweep `x` stops the run: the alarms are acknowledged with `a` there.
        let ack = if state.screen.kind() == super::app::ScreenKind::Sweep
            && state.source.kind == crate::session::SourceKind::Rig
        {
            "a ack"
        } else {
            "x ack"
        };
        let tail = if more > 0 {
            format!(" (+{more}, {ack}) ")
        } else {
            format!(" ({ack}) ")
        };
        let head = format!(" ALARM {:.1} s: ", a.t_s);
        let full = format!("{head}{}{tail}", a.text);
        if rows > 1 && text_fit::width(&full) > cols {
            let text = format!("ALARM {:.1} s: {}{}", a.t_s, a.text, tail.trim_end());
            return styled(wrapped(&text, cols, rows), theme.alarm());
        }
        let room = cols.saturating_sub(text_fit::width(&head) + text_fit::width(&tail));
        let msg = text_fit::shorten(&a.text, room);
        return vec![Line::styled(format!("{head}{msg}{tail}"), theme.alarm())];
    }
    if let RecStatus::Failed { reason, t_s } = &state.rec {
        // Stays until the next recording: the limit alarm of the failure lasts 5 s only.
        let head = format!(" REC STOPPED at {t_s:.3} s: ");
        if rows > 1 && text_fit::width(&head) + text_fit::width(reason) + 1 > cols {
            let text = format!("REC STOPPED at {t_s:.3} s: {reason}");
            return styled(wrapped(&text, cols, rows), theme.alarm());
        }
        let reason =
            text_fit::shorten_reason(reason, cols.saturating_sub(text_fit::width(&head) + 1));
        return vec![Line::styled(format!("{head}{reason} "), theme.alarm())];
    }
    if let Some(msg) = &state.message {
        return styled(wrapped(msg, cols, rows), theme.dim());
    }
    if state.source.kind == crate::session::SourceKind::Sim
        && state.source.speed_m_s == 0.0
        && matches!(state.screen, super::app::Screen::Live(_))
    {
        // The first screen tells a newcomer where to start.
        return vec![Line::styled(
            " Wind off. s sets a tunnel speed, k kicks the wing, ? lists every key.",
            theme.dim(),
        )];
    }
    vec![Line::raw("")]
}

fn footer_line(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let items: Vec<&'static str> = keymap::active_bindings(state)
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

#[cfg(test)]
mod tests {
    use super::ascii_symbol;

    #[test]
    fn ascii_stand_ins_for_box_lines_axes_and_markers() {
        for (s, want) in [
            ("─", "-"),
            ("━", "-"),
            ("═", "-"),
            ("│", "|"),
            ("║", "|"),
            ("┌", "+"),
            ("┘", "+"),
            ("╭", "+"),
            ("┼", "+"),
            ("•", "*"),
            ("█", "#"),
            ("…", "."),
            ("⣿", "?"),
            ("ab", "?"),
        ] {
            assert_eq!(ascii_symbol(s), want, "{s}");
        }
    }
}
