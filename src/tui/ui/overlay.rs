//! Modal steps drawn over the screen: typed entries, the quit confirmation and the help overlay
//! (generated from the keymap).

use super::base::Theme;
use super::text_fit;
use crate::model::Axis;
use crate::session::SourceKind;
use crate::session::acquisition::RecStatus;
use crate::tui::app::{LogKind, Modal, Screen, State};
use crate::tui::keymap;
use ratatui::Frame;
use ratatui::layout::{Constraint, Flex, Layout, Rect};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Clear, Paragraph};

fn centered(area: Rect, w: u16, h: u16) -> Rect {
    let [r] = Layout::horizontal([Constraint::Length(w.min(area.width))])
        .flex(Flex::Center)
        .areas(area);
    let [r] = Layout::vertical([Constraint::Length(h.min(area.height))])
        .flex(Flex::Center)
        .areas(r);
    r
}

fn prompt(frame: &mut Frame, area: Rect, theme: &Theme, title: &str, text: &str, hint: &str) {
    let r = centered(area, 50, 5);
    frame.render_widget(Clear, r);
    let lines = vec![
        Line::from(vec![
            Span::raw("> "),
            Span::styled(format!("{text}_"), theme.title()),
        ]),
        Line::styled(hint.to_string(), theme.dim()),
    ];
    let block = Block::bordered().title(Span::styled(format!(" {title} "), theme.title()));
    frame.render_widget(Paragraph::new(lines).block(block), r);
}

pub fn render(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let Some(modal) = &state.modal() else { return };
    let enter = "Enter to apply, Esc to cancel";
    match modal {
        Modal::Speed(t) => prompt(frame, area, theme, "Tunnel speed, m/s", t, enter),
        Modal::Kick {
            axis: Axis::Plunge,
            text,
        } => prompt(frame, area, theme, "Plunge kick, mm", text, enter),
        Modal::Kick {
            axis: Axis::Pitch,
            text,
        } => prompt(frame, area, theme, "Pitch kick, deg", text, enter),
        Modal::Marker(t) => prompt(
            frame,
            area,
            theme,
            &format!("Marker at {:.3} s: note", state.t_s),
            t,
            "Enter to drop the marker, Esc to cancel",
        ),
        Modal::Gust(t) => prompt(
            frame,
            area,
            theme,
            if state.source.kind == crate::session::SourceKind::Sim {
                "Gust: F A (Hz deg), 1cos LEN_S A, step A, off"
            } else {
                "Gust: F Hz A deg (3 0.5), or off"
            },
            t,
            enter,
        ),
        Modal::SeekTime(t) => {
            let title = match state.source.health {
                crate::session::Health::Replay { duration_s, .. } => {
                    format!("Go to time, s or m:ss (0 to {duration_s:.1} s)")
                }
                _ => "Go to time, s or m:ss".to_string(),
            };
            prompt(
                frame,
                area,
                theme,
                &title,
                t,
                "Enter to go there, Esc to cancel",
            )
        }
        Modal::ConfirmQuit => {
            let r = centered(area, 46, 4);
            frame.render_widget(Clear, r);
            let block = Block::bordered().title(Span::styled(" Quit? ", theme.alarm()));
            frame.render_widget(
                Paragraph::new(vec![
                    Line::raw("Recording is on; it is closed on quit."),
                    Line::styled("y or Enter quits, any other key stays", theme.dim()),
                ])
                .block(block),
                r,
            );
        }
        Modal::Mass { text, error } => {
            let r = centered(area, 64, if error.is_some() { 7 } else { 5 });
            frame.render_widget(Clear, r);
            let mut lines = vec![Line::from(vec![
                Span::raw("> "),
                Span::styled(format!("{text}_"), theme.title()),
                Span::raw(" kg"),
            ])];
            if let Some(e) = error {
                for l in text_fit::wrap(e, r.width.saturating_sub(2) as usize)
                    .into_iter()
                    .take(3)
                {
                    lines.push(Line::styled(l, theme.fg(ratatui::style::Color::Red)));
                }
            }
            lines.push(Line::styled(
                "Enter takes it (scale uncertainty 5 g), Esc cancels",
                theme.dim(),
            ));
            let block = Block::bordered().title(Span::styled(
                " Plunge mass m_h, kg (weighed) ",
                theme.title(),
            ));
            frame.render_widget(Paragraph::new(lines).block(block), r);
        }
        Modal::ConfirmLeave => {
            let r = centered(area, 60, 5);
            frame.render_widget(Clear, r);
            let block =
                Block::bordered().title(Span::styled(" Leave the identification? ", theme.alarm()));
            frame.render_widget(
                Paragraph::new(vec![
                    Line::raw("The steps done so far are dropped (the recording keeps"),
                    Line::raw("them: flutterlab identify --from refits a recording)."),
                    Line::styled("y or Enter leaves, any other key stays", theme.dim()),
                ])
                .block(block),
                r,
            );
        }
        Modal::ConfirmLeaveSweep => {
            let r = centered(area, 60, 5);
            frame.render_widget(Clear, r);
            let block = Block::bordered().title(Span::styled(" Leave the sweep? ", theme.alarm()));
            frame.render_widget(
                Paragraph::new(if state.recording() {
                    vec![
                        Line::raw("The points logged so far leave the screen (the recording"),
                        Line::raw("keeps them: flutterlab sweep --from rebuilds the table)."),
                        Line::styled("y or Enter leaves, any other key stays", theme.dim()),
                    ]
                } else {
                    vec![
                        Line::raw("Nothing records the points logged so far: they are lost"),
                        Line::raw("unless exported first (any other key, then e)."),
                        Line::styled("y or Enter leaves, any other key stays", theme.dim()),
                    ]
                })
                .block(block),
                r,
            );
        }
        Modal::GustPlan { text, error } => {
            let r = centered(area, 64, if error.is_some() { 8 } else { 6 });
            frame.render_widget(Clear, r);
            let mut lines = vec![Line::from(vec![
                Span::raw("> "),
                Span::styled(format!("{text}_"), theme.title()),
            ])];
            lines.push(Line::styled(
                "speed m/s, frequencies FROM:TO:STEP or F1,F2 Hz, amplitude deg",
                theme.dim(),
            ));
            if let Some(e) = error {
                for l in text_fit::wrap(e, r.width.saturating_sub(2) as usize)
                    .into_iter()
                    .take(2)
                {
                    lines.push(Line::styled(l, theme.fg(ratatui::style::Color::Red)));
                }
            }
            lines.push(Line::styled(
                "Enter starts the sweep, Esc cancels",
                theme.dim(),
            ));
            let block = Block::bordered().title(Span::styled(
                " Gust response sweep: U FREQS AMP ",
                theme.title(),
            ));
            frame.render_widget(Paragraph::new(lines).block(block), r);
        }
        Modal::ConfirmArm => {
            let pre = state
                .control
                .as_ref()
                .map_or_else(Vec::new, |c| c.preconditions.clone());
            let r = centered(area, 72, pre.len() as u16 + 5);
            frame.render_widget(Clear, r);
            let block =
                Block::bordered().title(Span::styled(" Arm the controller? ", theme.alarm()));
            let mut lines = Vec::new();
            for p in &pre {
                let (mark, style) = if p.ok {
                    ("ok ", theme.fg(ratatui::style::Color::Green))
                } else {
                    ("NO ", theme.alarm())
                };
                lines.push(Line::from(vec![
                    Span::styled(mark, style),
                    Span::raw(text_fit::shorten(
                        &format!("{}: {}", p.name, p.detail),
                        r.width.saturating_sub(6) as usize,
                    )),
                ]));
            }
            lines.push(Line::raw(
                "The flap is checked out and back, then the law drives it.",
            ));
            lines.push(Line::styled(
                "y or Enter arms, any other key cancels; D disarms, always",
                theme.dim(),
            ));
            frame.render_widget(Paragraph::new(lines).block(block), r);
        }
        Modal::ConfirmLeaveGust => {
            let r = centered(area, 60, 5);
            frame.render_widget(Clear, r);
            let block =
                Block::bordered().title(Span::styled(" Leave the gust sweep? ", theme.alarm()));
            frame.render_widget(
                Paragraph::new(vec![
                    Line::raw("The sweep stops and its gust is switched off (the"),
                    Line::raw("recording keeps the points on its /gust_sweep topic)."),
                    Line::styled("y or Enter leaves, any other key stays", theme.dim()),
                ])
                .block(block),
                r,
            );
        }
        Modal::ProbeAngle(t) => prompt(
            frame,
            area,
            theme,
            "Probe angle the window shows, deg",
            t,
            enter,
        ),
        Modal::Help => help(state, frame, area, theme),
        Modal::Log => log(state, frame, area, theme),
    }
}

/// The alarm and event log, newest first, as many lines as fit.
fn log(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let w = area.width.saturating_sub(4).min(100);
    let h = area.height.saturating_sub(2);
    let rows = h.saturating_sub(3) as usize;
    let text_w = (w as usize).saturating_sub(2 + 12);
    let mut lines = vec![Line::styled(
        format!(
            "{} entries, newest first; ALARM: not yet acknowledged (x); any key closes",
            state.log.len()
        ),
        theme.dim(),
    )];
    if state.log.is_empty() {
        lines.push(Line::raw("nothing yet"));
    }
    // Each entry whole, wrapped under its text's column (an entry is never cut: the newest
    // that fit are shown, and the rest are counted).
    let indent = " ".repeat(12 + 5 + 1);
    let mut left = rows;
    let mut shown = 0;
    for e in state.log.iter().rev() {
        let (tag, style) = match (e.kind, e.acknowledged) {
            (LogKind::Alarm, false) => ("ALARM", theme.alarm()),
            (LogKind::Alarm, true) => ("alarm", theme.fg(ratatui::style::Color::Red)),
            (LogKind::Event, _) => ("", ratatui::style::Style::default()),
        };
        let text = text_fit::wrap(&e.text, text_w.saturating_sub(6).max(8));
        if text.len() > left || (text.len() == left && shown + 1 < state.log.len()) {
            break;
        }
        left -= text.len();
        shown += 1;
        let mut text = text.into_iter();
        lines.push(Line::from(vec![
            Span::styled(format!("{:>9.3} s ", e.t_s), theme.dim()),
            Span::styled(format!("{tag:<5}"), style),
            Span::raw(format!(" {}", text.next().unwrap_or_default())),
        ]));
        lines.extend(text.map(|l| Line::raw(format!("{indent}{l}"))));
    }
    if shown < state.log.len() && !state.log.is_empty() {
        lines.push(Line::styled(
            format!("... and {} older entries", state.log.len() - shown),
            theme.dim(),
        ));
    }
    let r = centered(area, w, (lines.len() as u16 + 2).min(h));
    frame.render_widget(Clear, r);
    let block = Block::bordered().title(Span::styled(" Alarms and events ", theme.title()));
    frame.render_widget(Paragraph::new(lines).block(block), r);
}

fn help(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let items: Vec<(String, &str)> = keymap::active_bindings(state)
        .iter()
        .filter(|b| !b.help.is_empty())
        .map(|b| (keymap::keys_label(b), b.help))
        .collect();
    let key_w = items.iter().map(|(k, _)| k.len()).max().unwrap_or(4);
    // The abbreviations the screen uses, wrapped to the screen.
    let mut glossary = text_fit::wrap(
        "RT: real-time factor; amplitude: half peak-to-peak; crc: frames with a bad checksum; \
         STALE: the newest sample is late",
        (area.width as usize).saturating_sub(4).clamp(20, 76),
    );
    // The recording state's lines at about the overlay's width (its height budget).
    let rec_h = text_fit::wrap(
        &super::base::rec_text(&state.rec),
        (area.width as usize).saturating_sub(4).clamp(20, 76),
    )
    .len();
    // Borders, the note line, the recording's lines and the glossary.
    let inner_h = (area.height as usize).saturating_sub(3 + rec_h + glossary.len());
    let columns = if items.len() <= inner_h { 1 } else { 2 };
    let rows = items.len().div_ceil(columns);
    if rows > inner_h {
        // Every key before the glossary: it goes when both do not fit.
        glossary.clear();
    }
    // Each column as wide as its longest text; where they do not fit the screen side by
    // side, the wider is narrowed first and a text too long for it shortened, its end marked
    // (the keys are what must not be cut off).
    let mut text_ws: Vec<usize> = (0..columns)
        .map(|c| {
            items
                .iter()
                .skip(c * rows)
                .take(rows)
                .map(|(_, h)| h.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let room = (area.width as usize).saturating_sub(2 + columns * (key_w + 4));
    while text_ws.iter().sum::<usize>() > room {
        let Some(widest) = (0..columns).max_by_key(|&c| text_ws[c]) else {
            break;
        };
        if text_ws[widest] <= 8 {
            break;
        }
        text_ws[widest] -= 1;
    }
    let note = match &state.screen {
        Screen::Live(l) if state.source.kind == SourceKind::Sim => format!(
            "kick presets: plunge {:.1} mm, pitch {:.2} deg; any key closes",
            l.kick_plunge_m * 1e3,
            l.kick_pitch_rad.to_degrees()
        ),
        Screen::Identify(_) if state.source.kind == SourceKind::Sim => format!(
            "hand steps: {:.0} mm plunge, {:.2} rad pitch; any key closes",
            crate::tui::wizard::HAND_STEP_PLUNGE_M * 1e3,
            crate::tui::wizard::HAND_STEP_PITCH_RAD
        ),
        Screen::Identify(_) => {
            "on the rig the wing is moved and locked by hand; any key closes".to_string()
        }
        Screen::Sweep(_) if state.source.kind == SourceKind::Sim => {
            "the simulator sets the speed and kicks; any key closes".to_string()
        }
        Screen::Sweep(w) if w.view.drive == crate::session::sweep::Drive::Automatic => {
            "the rig's device sets the speed and kicks; any key closes".to_string()
        }
        Screen::Sweep(_) => {
            "on the rig the operator sets the speed and kicks as asked; any key closes".to_string()
        }
        Screen::Gust(w) if w.view.drive == crate::session::gust_sweep::Drive::Automatic => {
            "the source sets the speed and the gust (the rig's locks by hand); any key closes"
                .to_string()
        }
        Screen::Gust(_) => {
            "the operator sets the speed and the PPDS as asked, then Enter; any key closes"
                .to_string()
        }
        Screen::Sniffer(_) if state.source.kind == SourceKind::Sim => format!(
            "]/[ turn the probe {} deg (after a); any key closes",
            crate::tui::sniffer::PROBE_STEP_DEG
        ),
        Screen::Sniffer(_) => {
            "on the rig the probe's window is turned by hand as asked; any key closes".to_string()
        }
        _ => "any key closes".to_string(),
    };
    let note_w = glossary
        .iter()
        .map(|g| g.len())
        .fold(note.len(), usize::max);
    let mut lines = vec![Line::styled(note, theme.dim())];
    for g in glossary {
        lines.push(Line::styled(g, theme.dim()));
    }
    let rec_lines = lines.len();
    for r in 0..rows {
        let mut spans = Vec::new();
        for (c, &text_w) in text_ws.iter().enumerate() {
            if let Some((k, h)) = items.get(c * rows + r) {
                spans.push(Span::styled(format!("{k:>key_w$}"), theme.key()));
                let h = if h.chars().count() > text_w {
                    let cut: String = h.chars().take(text_w.saturating_sub(1)).collect();
                    format!("{cut}~")
                } else {
                    h.to_string()
                };
                spans.push(Span::raw(format!("  {h:<text_w$}  ")));
            }
        }
        lines.push(Line::from(spans));
    }
    let w = (text_ws.iter().sum::<usize>() + columns * (key_w + 4) + 2).max(note_w + 2);
    // The recording state in full, whatever the header had room for.
    let rec_style = if matches!(state.rec, RecStatus::Failed { .. }) {
        theme.alarm()
    } else {
        theme.dim()
    };
    let rec: Vec<Line> = text_fit::wrap(&super::base::rec_text(&state.rec), w - 2)
        .into_iter()
        .map(|l| Line::styled(l, rec_style))
        .collect();
    let h = (lines.len() + rec.len() + 2) as u16;
    lines.splice(rec_lines..rec_lines, rec);
    let w = w as u16;
    let r = centered(area, w, h);
    frame.render_widget(Clear, r);
    let block = Block::bordered().title(Span::styled(" Keys ", theme.title()));
    frame.render_widget(Paragraph::new(lines).block(block), r);
}
