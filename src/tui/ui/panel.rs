//! The LCO panel (state, amplitudes, frequency, damping) and the marker list.

use super::base::Theme;
use crate::analysis::{LcoReport, ResponseState};
use crate::session::SourceKind;
use crate::session::source::Health;
use crate::tui::app::{Screen, State};
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};

fn state_style(s: ResponseState, theme: &Theme) -> Style {
    let b = Modifier::BOLD;
    match s {
        ResponseState::AtRest => theme.fg(Color::Green).add_modifier(b),
        ResponseState::Settling => theme.fg(Color::Cyan).add_modifier(b),
        ResponseState::Decaying => theme.fg(Color::Green).add_modifier(b),
        ResponseState::Lco => theme.fg(Color::Yellow).add_modifier(b),
        ResponseState::Growing => theme.fg(Color::Yellow).add_modifier(b | Modifier::REVERSED),
        ResponseState::OverLimit => theme.alarm(),
    }
}

fn opt(v: Option<f64>, fmt: impl Fn(f64) -> String) -> String {
    v.map_or_else(|| "--".to_string(), fmt)
}

/// A damping ratio to three decimals, without a "-0.000".
fn zeta(z: f64) -> String {
    let z = if z.abs() < 5e-4 { 0.0 } else { z };
    format!("{z:.3}")
}

/// All markers on screen: this session's, then the recording's (replay).
fn marker_lines(state: &State) -> Vec<(f64, String)> {
    let mut all: Vec<(f64, String)> = state
        .replay_markers()
        .iter()
        .map(|m| (m.t_s, m.note.clone()))
        .chain(state.markers.iter().map(|m| (m.t_s, m.note.clone())))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    all
}

/// The narrow layout: one line under the charts, fitted to the width: the staleness, the
/// state and the amplitudes always, then the frequency, the damping or envelope, the
/// "(half p-p)" note and the markers while they fit; a figure is shown whole or not at all.
pub fn render_strip(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    use super::text_fit::{Fit, Piece, fit_line};
    let mut p = vec![Piece::whole(0, " ", Style::default())];
    if let Some(s) = stale_label(state) {
        p.push(Piece::whole(0, s, theme.alarm()));
        p.push(Piece::whole(0, " ", Style::default()));
    }
    let numbers = numbers_style(state, theme);
    match &state.lco {
        Some(v) => {
            p.push(Piece::whole(0, v.state.name(), state_style(v.state, theme)));
            p.push(Piece::whole(
                0,
                format!(
                    "  h {:.2} mm  a {:.2} deg",
                    v.plunge_amplitude_m * 1e3,
                    v.pitch_amplitude_rad.to_degrees(),
                ),
                numbers,
            ));
            p.push(Piece::whole(3, " (half p-p)", numbers));
            p.push(Piece::whole(
                1,
                format!("  {}", opt(frequency(v), |f| format!("{f:.2} Hz"))),
                numbers,
            ));
            let progress = progress(v);
            if !progress.is_empty() {
                p.push(Piece::whole(2, format!("  {progress}"), numbers));
            }
        }
        None => p.push(Piece::free(
            0,
            Fit::Text,
            "",
            first_steps(state),
            "",
            theme.dim(),
        )),
    }
    if let Some(tw) = &state.twin {
        let (text, style) = twin_short(tw, theme);
        p.push(Piece::whole(1, format!("  {text}"), style));
    }
    let markers = marker_lines(state);
    if let Some((t, note)) = markers.last() {
        let style = theme.fg(Color::Magenta);
        p.push(Piece::whole(
            4,
            format!("  | {} markers, last {t:.1} s", markers.len()),
            style,
        ));
        p.push(Piece::free(4, Fit::Text, " ", note.clone(), "", style));
    }
    // One line under the charts (the charts take the rows a border would).
    let line = fit_line(p, area.width as usize);
    frame.render_widget(Paragraph::new(line), area);
}

/// `STALE 3.2 s` while a live source's newest sample is late or its link is down.
fn stale_label(state: &State) -> Option<String> {
    let link_down = matches!(state.source.health, Health::Link { up: false, .. });
    match (state.stale_s, link_down) {
        (Some(age), _) => Some(format!("STALE {age:.1} s")),
        (None, true) => Some("LINK DOWN".to_string()),
        (None, false) => None,
    }
}

/// Numbers that are not current are dimmed.
fn numbers_style(state: &State, theme: &Theme) -> Style {
    if stale_label(state).is_some() {
        theme.dim()
    } else {
        Style::default()
    }
}

/// What a newcomer does first, before there is anything to analyse.
fn first_steps(state: &State) -> &'static str {
    match (&state.screen, state.source.kind) {
        (Screen::Live(_), SourceKind::Sim) => "tunnel at rest: s sets a speed, k kicks the wing",
        (Screen::Live(_), _) => "waiting for samples from the rig",
        (Screen::Replay(_), _) => "Space plays the recording",
        (Screen::Identify(_), _) => "identification",
        (Screen::Sweep(_), _) => "sweep",
        (Screen::Gust(_), _) => "gust sweep",
        (Screen::Sniffer(_), _) => "sniffer calibration",
        (Screen::Control(_), _) => "control",
    }
}

fn lco_lines(v: &LcoReport, numbers: Style, theme: &Theme) -> Vec<Line<'static>> {
    vec![
        Line::from(vec![
            Span::raw("state      "),
            Span::styled(v.state.name(), state_style(v.state, theme)),
        ]),
        Line::styled("amplitude, half peak-to-peak", theme.dim()),
        Line::styled(
            format!("  plunge   {:.2} mm", v.plunge_amplitude_m * 1e3),
            numbers,
        ),
        Line::styled(
            format!("  pitch    {:.2} deg", v.pitch_amplitude_rad.to_degrees()),
            numbers,
        ),
        Line::styled(
            format!("frequency  {}", opt(frequency(v), |f| format!("{f:.2} Hz"))),
            numbers,
        ),
        Line::styled(
            format!(
                "damping    {}",
                damping(v).unwrap_or_else(|| "--".to_string())
            ),
            numbers,
        ),
        Line::styled(
            format!("envelope   {}", envelope(v).unwrap_or_else(|| "--".into())),
            numbers,
        ),
        Line::styled(format!("since kick {}", since(v)), theme.dim()),
    ]
}

/// The frequency of the motion there is: none at rest (the last cycles' frequency and
/// envelope belong to a motion that has stopped).
fn frequency(v: &LcoReport) -> Option<f64> {
    match v.state {
        ResponseState::AtRest => None,
        _ => v.frequency_hz,
    }
}

/// The leading axis's report.
fn lead(v: &LcoReport) -> &crate::analysis::AxisReport {
    match v.leader {
        crate::model::Axis::Plunge => &v.plunge,
        crate::model::Axis::Pitch => &v.pitch,
    }
}

/// The damping ratio where it means something: a decay or a growth (not an LCO, not while
/// settling).
fn damping(v: &LcoReport) -> Option<String> {
    match v.state {
        ResponseState::Decaying | ResponseState::Growing => {
            v.damping_ratio.map(|z| format!("zeta {}", zeta(z)))
        }
        _ => None,
    }
}

/// The envelope's change per cycle, and for a decay the drop per cycle (constant for Coulomb
/// friction).
fn envelope(v: &LcoReport) -> Option<String> {
    if v.state == ResponseState::AtRest {
        return None;
    }
    let a = lead(v);
    let rel = a.change_per_cycle?;
    let pct = rel * 100.0;
    let pct = if pct.abs() < 0.05 { 0.0 } else { pct };
    let mut s = format!("{pct:+.1} %/cycle");
    if v.state == ResponseState::Decaying
        && let Some(d) = a.drop_per_cycle
    {
        match v.leader {
            crate::model::Axis::Plunge => s.push_str(&format!(", -{:.2} mm", d * 1e3)),
            crate::model::Axis::Pitch => s.push_str(&format!(", -{:.2} deg", d.to_degrees())),
        }
    }
    Some(s)
}

/// Time and cycles since the analysis began (the last kick).
fn since(v: &LcoReport) -> String {
    format!("{:.1} s, {} cycles", v.run_s, lead(v).extrema / 2)
}

/// The strip's last figure: damping where it means something, else what settling waits on.
fn progress(v: &LcoReport) -> String {
    match v.state {
        ResponseState::Settling => format!(
            "{} {}",
            since(v),
            envelope(v).map(|e| format!("({e})")).unwrap_or_default()
        ),
        _ => damping(v).unwrap_or_else(|| envelope(v).unwrap_or_default()),
    }
}

/// The wide layout: a column beside the charts.
pub fn render_side(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let mut lines = Vec::new();
    if let Some(s) = stale_label(state) {
        lines.push(Line::styled(s, theme.alarm()));
    }
    match &state.lco {
        Some(v) => lines.extend(lco_lines(v, numbers_style(state, theme), theme)),
        None => lines.push(Line::styled(first_steps(state), theme.dim())),
    }
    if let Some(tw) = &state.twin {
        lines.push(Line::raw(""));
        lines.extend(twin_lines(tw, theme));
    }
    lines.push(Line::raw(""));
    lines.push(Line::raw(format!(
        "limits     {:.0} mm, {:.1} deg",
        state.limits.plunge_m * 1e3,
        state.limits.pitch_rad.to_degrees()
    )));
    lines.push(Line::raw(format!(
        "window     {:.0} s, {}",
        state.display.window_s,
        if state.display.autoscale {
            "autoscale"
        } else {
            "fixed scale"
        }
    )));
    // Kick presets where the console kicks: the simulator's live screen, and the rig's where
    // the device has a kicker.
    if let Screen::Live(l) = &state.screen
        && (state.source.kind == SourceKind::Sim || state.remote.kick)
    {
        lines.push(Line::raw(format!(
            "kicks      {:.1} mm, {:.2} deg",
            l.kick_plunge_m * 1e3,
            l.kick_pitch_rad.to_degrees()
        )));
    }
    lines.push(Line::raw(""));
    let markers = marker_lines(state);
    lines.push(Line::styled(
        format!("markers ({})", markers.len()),
        theme.title(),
    ));
    let room = (area.height as usize).saturating_sub(lines.len() + 2);
    let skip = markers.len().saturating_sub(room);
    for (t, note) in markers.into_iter().skip(skip) {
        lines.push(Line::styled(
            format!("{t:>8.2} s {note}"),
            theme.fg(Color::Magenta),
        ));
    }
    let block = Block::bordered().title(Span::styled(" LCO ", theme.title()));
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// The twin in a few words for the one-line strip: its residual, or its alarm.
fn twin_short(tw: &crate::tui::app::TwinView, theme: &Theme) -> (String, Style) {
    use crate::session::twin::TwinState;
    let Some(st) = &tw.status else {
        return ("twin starting".into(), theme.dim());
    };
    if st.alarm.is_some() {
        return ("TWIN PARTS".into(), theme.alarm());
    }
    match (st.state, &st.comparison) {
        (TwinState::Running, Some(c)) => (
            format!("twin res {:.0} %", c.residual_ratio * 100.0),
            Style::default(),
        ),
        (TwinState::Held, _) => ("twin held".into(), theme.dim()),
        (TwinState::Failed, _) => ("twin failed".into(), theme.alarm()),
        _ => ("twin waiting".into(), theme.dim()),
    }
}

/// The twin's lines on the side panel: residual, amplitude and phase drift, the alarm.
fn twin_lines(tw: &crate::tui::app::TwinView, theme: &Theme) -> Vec<Line<'static>> {
    use crate::session::twin::TwinState;
    let mut out = vec![Line::styled("twin (model dotted)", theme.title())];
    let Some(st) = &tw.status else {
        out.push(Line::styled("starting", theme.dim()));
        return out;
    };
    match (st.state, &st.comparison) {
        (TwinState::Held, _) => out.push(Line::styled("held: hand or link", theme.dim())),
        (TwinState::Failed, _) => out.push(Line::styled("failed: see the log", theme.alarm())),
        (_, Some(c)) => {
            out.push(Line::raw(format!(
                "res h      {:.3} mm {:.1} %",
                c.residual_h_m * 1e3,
                c.residual_ratio * 100.0
            )));
            out.push(Line::raw(format!(
                "res a      {:.3} deg",
                c.residual_alpha_rad.to_degrees()
            )));
            out.push(Line::raw(format!(
                "amp drift  {:+.1} %",
                c.amplitude_drift * 100.0
            )));
            out.push(Line::raw(format!(
                "phase      {:+.1} deg",
                c.phase_drift_deg
            )));
        }
        _ => out.push(Line::styled("waiting for cycles", theme.dim())),
    }
    if let Some(a) = &st.alarm {
        out.push(Line::styled(
            format!("PARTS: {} differs", a.differs.name()),
            theme.alarm(),
        ));
    }
    out
}
