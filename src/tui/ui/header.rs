//! Header: source, profile, model, tunnel speed, sample time; recording state and source health.

use super::{Theme, human_bytes, mmss};
use crate::tui::app::{RecStatus, State};
use crate::tui::source::{Health, SourceKind};
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

pub fn render(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let src = &state.source;
    let mut l1 = vec![
        Span::styled(" flutterlab ", theme.title()),
        Span::styled(
            format!("[{}]", src.kind.label()),
            theme.fg(Color::Green).add_modifier(Modifier::BOLD),
        ),
        Span::raw(format!(" {}", state.profile_name)),
        Span::styled(" | ", theme.dim()),
        Span::raw(src.model.clone()),
        Span::styled(" | ", theme.dim()),
    ];
    match src.kind {
        SourceKind::Sim => l1.push(Span::styled(
            format!("U {:.1} m/s", src.speed_m_s),
            theme.fg(Color::Cyan).add_modifier(Modifier::BOLD),
        )),
        _ => l1.push(Span::styled(
            format!("U {:.1} m/s", state.pitot_speed_m_s),
            theme.fg(Color::Cyan).add_modifier(Modifier::BOLD),
        )),
    }

    let mut l2 = vec![Span::raw(" ")];
    match &state.rec {
        RecStatus::On {
            path,
            bytes,
            duration_s,
        } => {
            l2.push(Span::styled(
                "REC ",
                theme.fg(Color::Red).add_modifier(Modifier::BOLD),
            ));
            let name = std::path::Path::new(path)
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.clone());
            l2.push(Span::raw(format!(
                "{name} {} {}",
                human_bytes(*bytes),
                mmss(*duration_s)
            )));
        }
        RecStatus::Off { reason } => {
            l2.push(Span::styled(
                format!("recording off ({reason})"),
                theme.dim(),
            ));
        }
    }
    l2.push(Span::styled(" | ", theme.dim()));
    match &src.health {
        Health::RealTime { factor } => {
            let ok = *factor > 0.95;
            l2.push(Span::styled(
                format!("RT {factor:.2}x {}", if ok { "OK" } else { "BEHIND" }),
                if ok {
                    theme.fg(Color::Green)
                } else {
                    theme.fg(Color::Yellow).add_modifier(Modifier::BOLD)
                },
            ));
        }
        Health::Link {
            up,
            samples,
            lost,
            crc_errors,
            reconnects,
        } => {
            let q = if *samples + *lost == 0 {
                100.0
            } else {
                100.0 * *samples as f64 / (*samples + *lost) as f64
            };
            l2.push(Span::styled(
                format!(
                    "{} {}: {q:.1}% lost {lost} crc {crc_errors} re {reconnects}",
                    src.name,
                    if *up { "link up" } else { "LINK DOWN" }
                ),
                if *up && *lost == 0 {
                    theme.fg(Color::Green)
                } else {
                    theme.fg(Color::Yellow).add_modifier(Modifier::BOLD)
                },
            ));
        }
        Health::Replay {
            position_s,
            duration_s,
            rate,
            playing,
        } => {
            l2.push(Span::styled(
                format!(
                    "{} {} {rate}x {:.1}/{:.1} s",
                    src.name,
                    if *playing { "playing" } else { "paused" },
                    position_s,
                    duration_s
                ),
                theme.fg(Color::Green),
            ));
        }
    }
    l2.push(Span::styled(" | ", theme.dim()));
    l2.push(Span::raw(format!("t {:.3} s", state.t_s)));
    let mut flags = Vec::new();
    if src.plunge_locked {
        flags.push("PLUNGE LOCKED");
    }
    if src.pitch_locked {
        flags.push("PITCH LOCKED");
    }
    if state.frozen.is_some() {
        flags.push("FROZEN");
    }
    for f in flags {
        l2.push(Span::raw(" "));
        l2.push(Span::styled(
            f,
            theme.fg(Color::Yellow).add_modifier(Modifier::REVERSED),
        ));
    }
    frame.render_widget(Paragraph::new(vec![Line::from(l1), Line::from(l2)]), area);
}
