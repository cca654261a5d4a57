//! The sweep's screen: what the current point waits for, the live bifurcation diagram (LCO
//! amplitude against speed: the points by outcome, the measured stable and unstable
//! boundaries, the model's prediction and its band, the current point), the table of the
//! logged points (newest at the bottom) and the flutter prediction; once the model is updated
//! from the points (`u`), its prediction dashed beside the prior's and what the update found.

use super::base::Theme;
use super::plot::nice_scale;
use super::text_fit;
use crate::analysis::Outcome;
use crate::model::Axis;
use crate::session::sweep::{Diagram, Drive, Phase, Point};
use crate::tui::sweep::{BandView, SweepScreen, SweepView, UpdateView};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Line as CLine};
use ratatui::widgets::{Block, Paragraph};
use std::path::Path;

/// From this width on the table shows frequency, damping and settling time.
const WIDE_TABLE: u16 = 110;

/// A point's marker on the diagram: (unicode, ASCII, colour, legend word).
pub fn marker(
    outcome: Outcome,
    semi_stable: bool,
) -> (&'static str, &'static str, Color, &'static str) {
    if semi_stable {
        return ("◆", "s", Color::Magenta, "semi-stable");
    }
    match outcome {
        Outcome::Lco => ("●", "o", Color::Red, "LCO"),
        Outcome::Decayed => ("○", ".", Color::Green, "decayed"),
        Outcome::Diverged => ("✕", "x", Color::LightRed, "diverged"),
        Outcome::Undecided => ("?", "?", Color::Yellow, "undecided"),
    }
}

const CURRENT: (&str, &str) = ("◎", "@");
/// A kick that reached an LCO, drawn at the kick's size (its amplitude has the LCO marker).
const LCO_KICK: (&str, &str, Color) = ("▲", "^", Color::Red);

/// The updated prediction's colour and its dashed line's stand-in in text.
const UPDATED: Color = Color::LightMagenta;
const DASH: (&str, &str) = ("╌╌", "--");

/// The screen's rows (title, waiting, prompt and the update, diagram and table, flutter) and
/// whether the flutter text takes one line.
fn areas(area: Rect, w: &SweepScreen) -> ([Rect; 5], bool) {
    let v = &w.view;
    let (f1, f2) = flutter_text(v);
    let one_line = text_fit::width(&f1) + text_fit::width(&f2) + 2 <= area.width as usize;
    let ask_rows = usize::from(!ask_text(w).is_empty() || w.update.is_none());
    let update_rows = update_text(w, false, area.width as usize, area.height).len();
    let prompt_rows = (ask_rows + update_rows).max(1) as u16;
    let rows = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(if gives_up_waiting(w) { 0 } else { 1 }),
        Constraint::Length(prompt_rows),
        Constraint::Min(6),
        Constraint::Length(if one_line || f2.is_empty() { 1 } else { 2 }),
    ])
    .areas(area);
    (rows, one_line)
}

/// The diagram's and the table's areas within the middle rows.
fn middle_areas(middle: Rect, width: u16) -> [Rect; 2] {
    let table_w = if width >= WIDE_TABLE { 54 } else { 34 };
    Layout::horizontal([Constraint::Min(30), Constraint::Length(table_w)]).areas(middle)
}

/// Points the table shows at once in a terminal of this size (what its scroll keys page by).
pub fn table_room(width: u16, height: u16, w: &SweepScreen) -> usize {
    let body = super::base::body_area(width, height);
    let ([_, _, _, middle, _], _) = areas(body, w);
    let [_, table] = middle_areas(middle, body.width);
    (block_inner_height(table) as usize).saturating_sub(1)
}

/// What the operator is asked to do, or where the last export went.
fn ask_text(w: &SweepScreen) -> String {
    let v = &w.view;
    match (&v.prompt, v.drive) {
        (Some(p), Drive::Guided) => format!(" DO: {p}"),
        (Some(p), Drive::Automatic) => format!(" {p}"),
        (None, _) => match &w.exported {
            Some(Ok((s, c))) => format!(" exported {s} and {c}"),
            Some(Err(e)) => format!(" not exported: {e}"),
            None => String::new(),
        },
    }
}

/// Finished with an update on screen, the line of what the sweep waits for (it says
/// `finished`, as the title does) gives its row to the update's lines.
fn gives_up_waiting(w: &SweepScreen) -> bool {
    w.view.phase == Phase::Finished && w.update.is_some()
}

/// The model update's lines, wrapped to `cols` (at most 2 rows in a short terminal, 3 in a
/// tall one, and the waiting line's once finished): running, what it found and where the profile went, or why it was refused.
fn update_text(w: &SweepScreen, ascii: bool, cols: usize, height: u16) -> Vec<String> {
    let Some(u) = &w.update else {
        return Vec::new();
    };
    let rows = usize::from(gives_up_waiting(w)) + if height >= 30 { 3 } else { 2 };
    let text = match u {
        UpdateView::Running { points } => format!("updating the model from {points} points..."),
        UpdateView::Refused { reason } => {
            format!("model not updated, no profile written: {reason}")
        }
        UpdateView::Done(s) => {
            let dash = if ascii { DASH.1 } else { DASH.0 };
            let pm = if ascii { "+-" } else { "±" };
            let arrow = if ascii { "->" } else { "→" };
            let mut t = format!(
                "updated {dash} from {} of {} points: {}; misfit {:.3} {arrow} {:.3} mm, outcomes \
                 wrong {} {arrow} {}",
                s.compared,
                s.total,
                s.parameters_text(pm),
                s.misfit_mm.0,
                s.misfit_mm.1,
                s.wrong.0,
                s.wrong.1
            );
            match &s.written {
                Ok(p) => {
                    let name = Path::new(p)
                        .file_name()
                        .map_or_else(|| p.clone(), |n| n.to_string_lossy().into_owned());
                    t.push_str(&format!("; written {name}"));
                }
                Err(e) => t.push_str(&format!("; not written: {e}")),
            }
            if s.no_prior_prediction {
                t.push_str("; no model prediction before: the updated one alone");
            }
            if let Some(e) = &s.no_curve {
                t.push_str(&format!("; not drawn: {e}"));
            }
            t
        }
    };
    let mut lines: Vec<String> = text_fit::wrap(&text, cols.saturating_sub(2).max(8))
        .into_iter()
        .map(|l| format!(" {l}"))
        .collect();
    if lines.len() > rows {
        let rest = lines[rows - 1..].join(" ");
        lines.truncate(rows - 1);
        lines.push(text_fit::shorten(&rest, cols));
    }
    lines
}

pub fn render(w: &SweepScreen, ascii: bool, frame: &mut Frame, area: Rect, theme: &Theme) {
    let v = &w.view;
    let (f1, f2) = flutter_text(v);
    let ([title, waiting, prompt, middle, flutter], one_line) = areas(area, w);
    title_line(w, frame, title, theme);
    let cols = area.width as usize;
    let wait = format!(" waiting: {}", v.waiting_for);
    let wait_style = match v.phase {
        Phase::Finished => theme.fg(Color::Green),
        Phase::Paused => theme.fg(Color::Yellow).add_modifier(Modifier::BOLD),
        _ => theme.fg(Color::Yellow),
    };
    let wait = if v.phase == Phase::Finished {
        format!(" {}", v.waiting_for)
    } else {
        wait
    };
    frame.render_widget(
        Paragraph::new(Line::styled(text_fit::shorten(&wait, cols), wait_style)),
        waiting,
    );
    let ask = ask_text(w);
    let ask_style = if v.drive == Drive::Guided && v.prompt.is_some() {
        theme.fg(Color::Cyan).add_modifier(Modifier::BOLD)
    } else {
        theme.dim()
    };
    let mut lines = Vec::new();
    if !ask.is_empty() || w.update.is_none() {
        lines.push(Line::styled(text_fit::shorten(&ask, cols), ask_style));
    }
    let update_style = match &w.update {
        Some(UpdateView::Done(_)) => theme.fg(UPDATED),
        Some(UpdateView::Refused { .. }) => theme.fg(Color::Yellow),
        _ => theme.dim(),
    };
    for l in update_text(w, ascii, cols, area.height) {
        lines.push(Line::styled(l, update_style));
    }
    frame.render_widget(Paragraph::new(lines), prompt);
    let [diagram_area, table_area] = middle_areas(middle, area.width);
    diagram(w, ascii, frame, diagram_area, theme);
    table(
        v,
        w.scroll,
        frame,
        table_area,
        theme,
        area.width >= WIDE_TABLE,
    );
    let lines = if f2.is_empty() {
        vec![f1]
    } else if one_line {
        vec![format!("{f1}; {}", f2.trim_start())]
    } else {
        vec![f1, f2]
    };
    let lines: Vec<Line> = lines
        .into_iter()
        .map(|l| Line::styled(text_fit::shorten(&l, cols), theme.title()))
        .collect();
    frame.render_widget(Paragraph::new(lines), flutter);
}

/// ` Sweep  speed 2/3  point 4: 11.00 m/s, kick 3.00 mm (bisection)` and the phase at the right.
fn title_line(w: &SweepScreen, frame: &mut Frame, area: Rect, theme: &Theme) {
    let v = &w.view;
    let cols = area.width as usize;
    let head = " Sweep".to_string();
    let what = match v.current {
        Some((u, k)) => format!(
            "  speed {}/{}  point {}: {u:.2} m/s, kick {}{}",
            (v.speeds_done + 1).min(v.speeds),
            v.speeds,
            v.points.len() + 1,
            k.label(),
            if v.bisection { " (bisection)" } else { "" }
        ),
        None => format!("  {}", w.plan),
    };
    let (status, style) = match v.phase {
        Phase::Finished => ("finished".to_string(), theme.fg(Color::Green)),
        Phase::Paused => ("PAUSED".to_string(), theme.alarm()),
        p => (p.name().to_string(), theme.fg(Color::Yellow)),
    };
    let room = cols.saturating_sub(head.len() + status.len() + 2);
    let what = text_fit::shorten(&what, room);
    let pad = cols.saturating_sub(head.len() + text_fit::width(&what) + status.len() + 1);
    frame.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled(head, theme.title()),
            Span::raw(what),
            Span::raw(" ".repeat(pad)),
            Span::styled(status, style),
        ])),
        area,
    );
}

/// A value on the diagram's vertical axis: plunge in mm, pitch in degrees.
fn y_of(pitch: bool, v: f64) -> f64 {
    if pitch { v.to_degrees() } else { v * 1e3 }
}

/// Everything the diagram draws, in its units: (lines, points).
struct Drawn {
    stable: Vec<(f64, f64)>,
    unstable: Vec<(f64, f64)>,
    predicted_stable: Vec<(f64, f64)>,
    predicted_unstable: Vec<(f64, f64)>,
    updated_stable: Vec<(f64, f64)>,
    updated_unstable: Vec<(f64, f64)>,
    band: Vec<(f64, f64, f64)>,
    /// (speed, value, outcome, semi-stable, at the kick): a kick that reached an LCO is drawn
    /// at its size with its own marker, the LCO at its amplitude.
    marks: Vec<(f64, f64, Outcome, bool, bool)>,
    current: Option<(f64, f64)>,
}

fn drawn(d: &Diagram, pitch: bool) -> Drawn {
    let axis = if pitch { Axis::Pitch } else { Axis::Plunge };
    let amp = |m: f64, rad: f64| if pitch { rad.to_degrees() } else { m * 1e3 };
    let mut marks = Vec::new();
    for p in &d.points {
        if p.axis == axis {
            marks.push((
                p.speed_m_s,
                y_of(pitch, p.start),
                p.outcome,
                p.semi_stable,
                true,
            ));
        }
        let a = if pitch {
            p.pitch_amplitude_rad.map(f64::to_degrees)
        } else {
            p.plunge_amplitude_m.map(|m| m * 1e3)
        };
        if p.outcome == Outcome::Lco
            && let Some(a) = a
        {
            marks.push((p.speed_m_s, a, p.outcome, p.semi_stable, false));
        }
    }
    let finite = |v: Vec<(f64, f64)>| v.into_iter().filter(|p| p.1.is_finite()).collect();
    Drawn {
        stable: finite(d.stable.iter().map(|s| (s.0, amp(s.1, s.2))).collect()),
        unstable: if pitch {
            Vec::new()
        } else {
            d.unstable.iter().map(|s| (s.0, s.1 * 1e3)).collect()
        },
        predicted_stable: finite(
            d.predicted_stable
                .iter()
                .map(|s| (s.0, amp(s.1, s.2)))
                .collect(),
        ),
        predicted_unstable: if pitch {
            Vec::new()
        } else {
            d.predicted_unstable
                .iter()
                .map(|s| (s.0, s.1 * 1e3))
                .collect()
        },
        updated_stable: finite(
            d.updated_stable
                .iter()
                .map(|s| (s.0, amp(s.1, s.2)))
                .collect(),
        ),
        updated_unstable: if pitch {
            Vec::new()
        } else {
            d.updated_unstable
                .iter()
                .map(|s| (s.0, s.1 * 1e3))
                .collect()
        },
        band: if pitch {
            Vec::new()
        } else {
            d.band_stable
                .iter()
                .map(|b| (b.0, b.1 * 1e3, b.2 * 1e3))
                .collect()
        },
        marks,
        current: d
            .current
            .filter(|(_, k)| k.axis == axis)
            .map(|(u, k)| (u, y_of(pitch, k.size))),
    }
}

fn polyline(pts: &[(f64, f64)], color: Color) -> Vec<CLine> {
    pts.windows(2)
        .map(|w| CLine::new(w[0].0, w[0].1, w[1].0, w[1].1, color))
        .collect()
}

/// A dashed polyline: each segment in dashes of about `dash` of the diagram's width and height
/// (`span`), every other one drawn, so that it reads apart from a solid line also without
/// colour.
fn dashed(pts: &[(f64, f64)], color: Color, span: (f64, f64), dash: f64) -> Vec<CLine> {
    let mut out = Vec::new();
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (((b.0 - a.0) / span.0).powi(2) + ((b.1 - a.1) / span.1).powi(2)).sqrt();
        if !len.is_finite() {
            continue;
        }
        let n = ((len / dash).ceil() as usize).clamp(1, 400);
        let at = |t: f64| (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        for i in (0..n).step_by(2) {
            let (p, q) = (at(i as f64 / n as f64), at((i + 1) as f64 / n as f64));
            out.push(CLine::new(p.0, p.1, q.0, q.1, color));
        }
    }
    out
}

fn diagram(w: &SweepScreen, ascii: bool, frame: &mut Frame, area: Rect, theme: &Theme) {
    let v = &w.view;
    let pitch = w.pitch;
    let d = drawn(&v.diagram, pitch);
    let (unit, what) = if pitch {
        ("deg", "pitch")
    } else {
        ("mm", "plunge")
    };
    let title = format!(" {what} LCO amplitude, {unit}, & kick vs m/s ");
    let block = Block::bordered().title(Span::styled(title, theme.title()));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    if inner.height < 4 || inner.width < 12 {
        return;
    }
    // Bounds: the plan's speeds half a step beyond, amplitudes from 0 to a round top.
    let (u0, u1) = v.speed_range;
    let (u0, u1) = if u1 > u0 {
        (u0, u1)
    } else {
        (u0 - 1.0, u0 + 1.0)
    };
    let pad = ((u1 - u0) * 0.08).max(0.3);
    let (x0, x1) = (u0 - pad, u1 + pad);
    let top = d
        .marks
        .iter()
        .map(|m| m.1)
        .chain(d.stable.iter().map(|p| p.1))
        .chain(d.predicted_stable.iter().map(|p| p.1))
        .chain(d.updated_stable.iter().map(|p| p.1))
        .chain(d.band.iter().map(|b| b.2))
        .chain(d.current.iter().map(|c| c.1))
        .filter(|y| y.is_finite())
        .fold(0.0f64, f64::max);
    let step = nice_scale(top.max(1.0) / 4.0, 0.1);
    let y1 = ((top / step).floor() + 1.0) * step;
    let legend_lines = legend_lines(v, &w.band, &d, pitch, ascii, inner.width, theme);
    let [plot, xlabels, legend] = Layout::vertical([
        Constraint::Min(2),
        Constraint::Length(1),
        Constraint::Length(legend_lines.len() as u16),
    ])
    .areas(inner);
    // Vertical axis labels: top, middle, 0.
    let lab = |y: f64| {
        if (y - y.round()).abs() < 1e-9 {
            format!("{y:>4.0}")
        } else {
            format!("{y:>4.1}")
        }
    };
    // Speed labels under the canvas: the plan's ends.
    let ticks = |_: usize| {
        let mut t = vec![(u0, format!("{u0:.1}"))];
        if u1 > u0 {
            t.push((u1, format!("{u1:.1}")));
        }
        t
    };
    let canvas_area = super::plot::axes(frame, plot, xlabels, 5, (x0, x1), y1, lab, ticks, theme);
    let c = |col: Color| if theme.color { col } else { Color::Reset };
    let canvas = Canvas::default()
        .marker(if ascii { Marker::Dot } else { Marker::Braille })
        .x_bounds([x0, x1])
        .y_bounds([0.0, y1])
        .paint(|ctx| {
            // The band first, then the prediction, the measured boundaries, the updated
            // prediction, the points.
            for b in &d.band {
                ctx.draw(&CLine::new(b.0, b.1, b.0, b.2, c(Color::DarkGray)));
            }
            for l in polyline(
                &d.band.iter().map(|b| (b.0, b.1)).collect::<Vec<_>>(),
                c(Color::DarkGray),
            ) {
                ctx.draw(&l);
            }
            for l in polyline(
                &d.band.iter().map(|b| (b.0, b.2)).collect::<Vec<_>>(),
                c(Color::DarkGray),
            ) {
                ctx.draw(&l);
            }
            for l in polyline(&d.predicted_stable, c(Color::Cyan)) {
                ctx.draw(&l);
            }
            for l in polyline(&d.predicted_unstable, c(Color::Blue)) {
                ctx.draw(&l);
            }
            ctx.layer();
            for l in polyline(&d.stable, c(Color::White)) {
                ctx.draw(&l);
            }
            for l in polyline(&d.unstable, c(Color::LightYellow)) {
                ctx.draw(&l);
            }
            // The updated model's prediction dashed, over the prior's and the measured lines
            // (where it runs through the points, they show between its dashes).
            ctx.layer();
            let span = (x1 - x0, y1);
            for pts in [&d.updated_stable, &d.updated_unstable] {
                for l in dashed(pts, c(UPDATED), span, 0.03) {
                    ctx.draw(&l);
                }
            }
            for &(u, y, o, semi, at_kick) in &d.marks {
                let (uni, asc, col, _) = if at_kick && o == Outcome::Lco {
                    (LCO_KICK.0, LCO_KICK.1, LCO_KICK.2, "")
                } else {
                    marker(o, semi)
                };
                let sym = if ascii { asc } else { uni };
                ctx.print(
                    u,
                    y,
                    Span::styled(sym, theme.fg(col).add_modifier(Modifier::BOLD)),
                );
            }
            if let Some((u, y)) = d.current {
                let sym = if ascii { CURRENT.1 } else { CURRENT.0 };
                let style = theme
                    .fg(Color::LightCyan)
                    .add_modifier(Modifier::BOLD | Modifier::REVERSED);
                ctx.print(u, y, Span::styled(sym, style));
            }
        });
    frame.render_widget(canvas, canvas_area);
    frame.render_widget(Paragraph::new(legend_lines), legend);
}

/// The diagram's legend in `width` columns: the markers, then the lines (one row from 70
/// columns on), and the updated prediction where there is one.
#[allow(clippy::too_many_arguments)]
fn legend_lines(
    v: &SweepView,
    band: &BandView,
    d: &Drawn,
    pitch: bool,
    ascii: bool,
    width: u16,
    theme: &Theme,
) -> Vec<Line<'static>> {
    let mut spans = vec![Span::raw(" ")];
    spans.push(Span::styled(
        if ascii { LCO_KICK.1 } else { LCO_KICK.0 },
        theme.fg(LCO_KICK.2),
    ));
    spans.push(Span::raw(" kick "));
    for (o, semi) in [
        (Outcome::Lco, false),
        (Outcome::Decayed, false),
        (Outcome::Diverged, false),
        (Outcome::Undecided, false),
        (Outcome::Lco, true),
    ] {
        let (uni, asc, col, word) = marker(o, semi);
        let word = if width >= 60 {
            word
        } else {
            match o {
                _ if semi => "semi",
                Outcome::Lco => "LCO",
                Outcome::Decayed => "decay",
                Outcome::Diverged => "div",
                Outcome::Undecided => "undec",
            }
        };
        spans.push(Span::styled(if ascii { asc } else { uni }, theme.fg(col)));
        spans.push(Span::raw(format!(" {word} ")));
    }
    // The current point's marker where it fits (it is drawn reversed, apart from the rest).
    let used: usize = spans.iter().map(|s| text_fit::width(&s.content)).sum();
    if used + 5 <= width as usize {
        spans.push(Span::styled(
            if ascii { CURRENT.1 } else { CURRENT.0 },
            theme.fg(Color::LightCyan).add_modifier(Modifier::REVERSED),
        ));
        spans.push(Span::raw(" now"));
    }
    let mut lines = vec![Line::from(spans)];
    let wide = width >= 60;
    let mut l2 = vec![Span::raw(if wide { " lines: " } else { " " })];
    l2.push(Span::styled("stable", theme.fg(Color::White)));
    if !pitch {
        l2.push(Span::raw(if wide { ", " } else { " " }));
        l2.push(Span::styled("unstable", theme.fg(Color::LightYellow)));
    }
    if v.has_prediction {
        l2.push(Span::raw("; model "));
        l2.push(Span::styled("stable", theme.fg(Color::Cyan)));
        if !pitch {
            l2.push(Span::raw(if wide { ", " } else { " " }));
            l2.push(Span::styled("unstable", theme.fg(Color::Blue)));
            l2.push(Span::raw(if wide { ", " } else { " " }));
            // The band's source: the `[uncertainty]` corners, or a Monte Carlo study's
            // central interval (`M`), its draws said while they run.
            let label = match band {
                BandView::Corners => "band".to_string(),
                BandView::Running { .. } if wide => "band (MC...)".to_string(),
                BandView::Running { .. } => "band..".to_string(),
                // (its draws and coverage are in the message and the log; "MC" alone where
                // the legend has no room for more)
                BandView::MonteCarlo { .. } if wide => "MC band".to_string(),
                BandView::MonteCarlo { .. } => "MC".to_string(),
            };
            l2.push(Span::styled(label, theme.fg(Color::DarkGray)));
        }
    }
    if width >= 70 {
        let mut all = lines.pop().unwrap_or_default().spans;
        all.push(Span::raw(" "));
        all.extend(l2);
        lines.push(Line::from(all));
    } else {
        lines.push(Line::from(l2));
    }
    // The updated prediction: after the lines where it fits (without their `lines:`), else on
    // a row of its own.
    if !d.updated_stable.is_empty() || !d.updated_unstable.is_empty() {
        let dash = if ascii { DASH.1 } else { DASH.0 };
        let entry = Span::styled(format!("updated {dash}"), theme.fg(UPDATED));
        let room = |l: &Line| l.width() + 2 + entry.width() <= width as usize;
        let last = lines.last_mut().expect("two lines");
        if !room(last) && last.spans.first().is_some_and(|s| s.content == " lines: ") {
            last.spans[0] = Span::raw(" ");
        }
        if room(last) {
            last.spans.push(Span::raw("; "));
            last.spans.push(entry);
        } else {
            lines.push(Line::from(vec![
                Span::raw(" "),
                entry,
                Span::raw(" the updated model"),
            ]));
        }
    }
    lines
}

/// An outcome as the table writes it.
fn outcome_word(p: &Point) -> String {
    let w = if p.semi_stable.is_some() {
        "semi-st"
    } else {
        match p.outcome {
            Outcome::Lco => "LCO",
            Outcome::Decayed => "decayed",
            Outcome::Diverged => "diverged",
            Outcome::Undecided => "undecid",
        }
    };
    if p.by_hand {
        format!("{w}*")
    } else {
        w.to_string()
    }
}

fn opt(v: Option<f64>, scale: f64, prec: usize, w: usize) -> String {
    match v {
        Some(x) => format!("{:>w$.prec$}", x * scale),
        None => format!("{:>w$}", "--"),
    }
}

fn table(v: &SweepView, scroll: usize, frame: &mut Frame, area: Rect, theme: &Theme, wide: bool) {
    let n = v.points.len();
    let room = (block_inner_height(area) as usize).saturating_sub(1);
    // The newest at the bottom: the table follows new points unless scrolled back (Up, PgUp,
    // Home); then it keeps its rows and the title says which are shown.
    let (scroll, skip, end) = crate::tui::shared::shown_rows(scroll, n, room);
    let title = if n > room && room > 0 {
        let more = if scroll > 0 {
            ", End: newest"
        } else {
            ", Up: older"
        };
        format!(" Points {}-{} of {n}{more} ", skip + 1, end)
    } else {
        format!(" Points ({n}) ")
    };
    let block = Block::bordered().title(Span::styled(title, theme.title()));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let head = if wide {
        format!(
            "{:>2} {:>5} {:>7} {:<9} {:>5} {:>5} {:>6} {:>6}",
            "#", "U m/s", "kick", "outcome", "A mm", "f Hz", "zeta", "t s"
        )
    } else {
        format!(
            "{:>2} {:>5} {:>7} {:<9} {:>5}",
            "#", "U m/s", "kick", "outcome", "A mm"
        )
    };
    let mut lines = vec![Line::styled(head, theme.dim())];
    if v.points.is_empty() && room > 0 {
        lines.push(Line::styled("no point logged yet", theme.dim()));
    }
    for p in v.points[skip..end].iter() {
        let kick = match p.kick_axis {
            Axis::Plunge => format!("{:.2}mm", p.kick_measured * 1e3),
            Axis::Pitch => format!("{:.1}deg", p.kick_measured.to_degrees()),
        };
        let (_, _, col, _) = marker(p.outcome, p.semi_stable.is_some());
        let mut row = format!(
            "{:>2} {:>5.2} {:>7} {:<9} {}",
            p.index + 1,
            p.speed_m_s,
            kick,
            outcome_word(p),
            opt(p.plunge_amplitude_m, 1e3, 2, 5)
        );
        if wide {
            row.push_str(&format!(
                " {} {} {}",
                opt(p.frequency_hz, 1.0, 2, 5),
                opt(p.damping_ratio, 1.0, 3, 6),
                opt(p.settle_time_s, 1.0, 1, 6)
            ));
        }
        let style = if p.bisection {
            theme.fg(col).add_modifier(Modifier::ITALIC)
        } else {
            theme.fg(col)
        };
        lines.push(Line::styled(row, style));
    }
    frame.render_widget(Paragraph::new(lines), inner);
}

/// Rows inside a bordered block of this area.
fn block_inner_height(area: Rect) -> u16 {
    area.height.saturating_sub(2)
}

/// The flutter prediction from the decays below onset with the p-method, and the model's
/// onset.
fn flutter_text(v: &SweepView) -> (String, String) {
    let mut s = String::from(" flutter: ");
    match &v.flutter {
        Some(f) => {
            s.push_str(&f.summary());
            if let Some(pm) = f.p_method_m_s {
                s.push_str(&format!("; p-method {pm:.2} m/s"));
            }
        }
        None => s.push_str("after the first decays below onset"),
    }
    let mut m = String::new();
    if let Some(o) = v.diagram.predicted_onset_m_s {
        m.push_str(&format!(" model onset {o:.2} m/s"));
        if let Some((a, b)) = v.diagram.onset_band_m_s {
            m.push_str(&format!(", band {a:.2} to {b:.2} m/s"));
        }
    } else if v.has_prediction {
        m.push_str(" model: no onset in the plan's speeds");
    }
    (s, m)
}
