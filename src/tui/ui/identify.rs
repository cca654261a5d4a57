//! The identification wizard's screens: a step (what to do, the preconditions checked live,
//! the tare, the progress, and the traces that matter for the step), its result (the values
//! and the fit drawn against its data), a refusal with its reason, and the summary.

use super::base::Theme;
use super::charts::{decimate, split_at_gaps, time_span};
use super::plot::nice_scale;
use super::text_fit;
use crate::model::Axis;
use crate::session::SourceKind;
use crate::session::identify::{Phase, Plot, Step, TARE_S, short_name};
use crate::tui::app::{Point, State};
use crate::tui::wizard::{IdentifyScreen, StepStatus, SummaryView, displacement};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis as ChartAxis, Block, Chart, Dataset, GraphType, Paragraph};

/// From this height on a step shows the acceleration trace below the other two.
const THREE_CHARTS_H: u16 = 27;

pub fn render(state: &State, w: &IdentifyScreen, frame: &mut Frame, area: Rect, theme: &Theme) {
    let v = &w.view;
    let [title, rest] = Layout::vertical([Constraint::Length(1), Constraint::Min(1)]).areas(area);
    title_line(state, w, frame, title, theme);
    match &v.phase {
        Phase::Summary => summary(w, frame, rest, theme),
        Phase::Result => result(state, w, frame, rest, theme),
        _ => step(state, w, frame, rest, theme),
    }
}

/// ` Step 3/7  Static plunge stiffness k_h` and, at the right, where the step is.
fn title_line(state: &State, w: &IdentifyScreen, frame: &mut Frame, area: Rect, theme: &Theme) {
    let v = &w.view;
    let cols = area.width as usize;
    let (head, title) = match v.phase {
        Phase::Summary => (
            " Identification summary".to_string(),
            format!(
                "  {} of 7 steps accepted; compared with {}",
                v.status
                    .iter()
                    .filter(|s| **s == StepStatus::Accepted)
                    .count(),
                v.summary
                    .as_ref()
                    .map_or("the profile", |s| s.profile_name.as_str())
            ),
        ),
        _ => (
            format!(" Step {}/7", v.step.number()),
            format!("  {}", v.step.title()),
        ),
    };
    let (status, style) = match &v.phase {
        Phase::Checking => (
            "waiting for the checks".to_string(),
            theme.fg(Color::Yellow),
        ),
        Phase::Taring { since_s } => (
            format!(
                "taring {:.1}/{TARE_S:.1} s",
                (state.t_s - since_s).clamp(0.0, TARE_S)
            ),
            theme.fg(Color::Cyan),
        ),
        Phase::Collecting => (
            format!("recording {:.1} s", v.collected_s),
            theme.fg(Color::Green).add_modifier(Modifier::BOLD),
        ),
        Phase::Typing => ("type the mass".to_string(), theme.fg(Color::Cyan)),
        Phase::Result => (
            "result".to_string(),
            theme.fg(Color::Green).add_modifier(Modifier::BOLD),
        ),
        Phase::Refused { .. } => ("REFUSED".to_string(), theme.alarm()),
        Phase::Summary => (String::new(), Style::default()),
    };
    let status = if w.rehearsing {
        format!("rehearsal | {status}")
    } else {
        status
    };
    let status = format!("{status} ");
    let room = cols.saturating_sub(head.len() + text_fit::width(&status) + 1);
    let title = text_fit::shorten(&title, room);
    let pad = cols.saturating_sub(head.len() + text_fit::width(&title) + text_fit::width(&status));
    let line = Line::from(vec![
        Span::styled(head, theme.title()),
        Span::styled(title, theme.title()),
        Span::raw(" ".repeat(pad)),
        Span::styled(status, style),
    ]);
    frame.render_widget(Paragraph::new(line), area);
}

/// Lines of `text` wrapped to `cols`, the first after `first`, the others indented as much.
fn hanging(first: Vec<Span<'static>>, text: &str, cols: usize, style: Style) -> Vec<Line<'static>> {
    let indent: usize = first.iter().map(|s| s.width()).sum();
    let wrapped = text_fit::wrap(text, cols.saturating_sub(indent).max(8));
    wrapped
        .into_iter()
        .enumerate()
        .map(|(i, l)| {
            let mut spans = if i == 0 {
                first.clone()
            } else {
                vec![Span::raw(" ".repeat(indent))]
            };
            spans.push(Span::styled(l, style));
            Line::from(spans)
        })
        .collect()
}

fn plain(text: &str, cols: usize, style: Style) -> Vec<Line<'static>> {
    hanging(Vec::new(), text, cols, style)
}

/// A step being done: the instructions, the checks and progress at the left, the traces at
/// the right.
fn step(state: &State, w: &IdentifyScreen, frame: &mut Frame, area: Rect, theme: &Theme) {
    let v = &w.view;
    let cols = area.width.saturating_sub(2) as usize;
    let mut instr: Vec<Line> = Vec::new();
    for l in v.step.instructions() {
        for s in text_fit::wrap(l, cols) {
            instr.push(Line::raw(format!(" {s}")));
        }
    }
    let [top, body] =
        Layout::vertical([Constraint::Length(instr.len() as u16), Constraint::Min(4)]).areas(area);
    frame.render_widget(Paragraph::new(instr), top);
    let Some(axis) = v.step.moving() else {
        // The typed mass: no traces.
        let lines = typing_lines(state, w, (body.width as usize).saturating_sub(4), theme);
        let block = Block::bordered().title(Span::styled(" Plunge mass ", theme.title()));
        frame.render_widget(Paragraph::new(lines).block(block), body);
        return;
    };
    let left_w = (body.width * 42 / 100).clamp(36, 56);
    let [left, right] =
        Layout::horizontal([Constraint::Length(left_w), Constraint::Min(20)]).areas(body);
    let inner_cols = left.width.saturating_sub(3) as usize;
    let rows = left.height.saturating_sub(2) as usize;
    let mut lines = status_lines(state, w, inner_cols, theme);
    lines.truncate(rows);
    // The session's steps below, when there is room.
    if lines.len() + 9 <= rows {
        lines.push(Line::raw(""));
        lines.extend(step_list(v.status, inner_cols, theme));
    }
    let title = match v.phase {
        Phase::Collecting => " Progress ",
        Phase::Refused { .. } => " Refused ",
        _ => " Preconditions ",
    };
    let block = Block::bordered()
        .padding(ratatui::widgets::Padding::left(1))
        .title(Span::styled(title, theme.title()));
    frame.render_widget(Paragraph::new(lines).block(block), left);
    traces(state, w, axis, frame, right, theme);
}

fn ok_mark(ok: bool, theme: &Theme) -> Span<'static> {
    if ok {
        Span::styled("ok", theme.fg(Color::Green).add_modifier(Modifier::BOLD))
    } else {
        Span::styled("NO", theme.alarm())
    }
}

/// The left panel of a step: checks, tare, progress, refusal and the hand, by phase.
fn status_lines(
    state: &State,
    w: &IdentifyScreen,
    cols: usize,
    theme: &Theme,
) -> Vec<Line<'static>> {
    let v = &w.view;
    let plain_style = Style::default();
    let mut out: Vec<Line<'static>> = Vec::new();
    let checks = |out: &mut Vec<Line<'static>>| {
        for c in &v.checks {
            out.extend(hanging(
                vec![ok_mark(c.ok, theme), Span::raw(" ")],
                &c.what,
                cols,
                plain_style,
            ));
        }
        if v.checks.is_empty() {
            out.push(Line::styled("checking...", theme.dim()));
        }
    };
    let tare = format!("tare: F_y {:.3} N, T_z {:.3} N m", v.tare[0], v.tare[1]);
    let hand = (state.source.kind == SourceKind::Sim).then(|| {
        let text = match (w.rehearsing, w.hand) {
            (true, _) => "hand: the rehearsal's".to_string(),
            (false, Some((axis, x))) => {
                format!("hand: {} held at {}", axis.name(), displacement(axis, x))
            }
            (false, None) => "hand: off the wing".to_string(),
        };
        plain(&text, cols, theme.fg(Color::Magenta))
    });
    match &v.phase {
        Phase::Checking => {
            checks(&mut out);
            out.push(Line::raw(""));
            out.extend(plain(
                &format!("then a tare: {TARE_S:.0} s at rest, the wing still"),
                cols,
                theme.dim(),
            ));
        }
        Phase::Taring { since_s } => {
            checks(&mut out);
            out.push(Line::raw(""));
            out.extend(plain(
                &format!(
                    "taring the balance: {:.1} of {TARE_S:.0} s; keep the wing still",
                    (state.t_s - since_s).clamp(0.0, TARE_S)
                ),
                cols,
                theme.fg(Color::Cyan),
            ));
        }
        Phase::Collecting => {
            // Most important first: the panel is cut at its height.
            for p in &v.progress {
                out.extend(plain(p, cols, plain_style));
            }
            out.extend(hand.clone().unwrap_or_default());
            out.extend(plain(&tare, cols, theme.dim()));
            out.extend(plain("Enter fits what is recorded now", cols, theme.dim()));
            let met: Vec<&str> = v.checks.iter().map(|c| c.what.as_str()).collect();
            if !met.is_empty() {
                out.extend(plain(
                    &format!("checked: {}", met.join(", ")),
                    cols,
                    theme.dim(),
                ));
            }
            return out;
        }
        Phase::Refused { reason } => {
            out.extend(plain(
                reason,
                cols,
                theme.fg(Color::Red).add_modifier(Modifier::BOLD),
            ));
            out.push(Line::raw(""));
            out.extend(plain("r redoes the step, s skips it", cols, theme.dim()));
        }
        Phase::Typing | Phase::Result | Phase::Summary => {}
    }
    out.extend(hand.unwrap_or_default());
    out
}

/// The typed mass's panel.
fn typing_lines(
    state: &State,
    w: &IdentifyScreen,
    cols: usize,
    theme: &Theme,
) -> Vec<Line<'static>> {
    let mut out = plain(
        "Enter opens the prompt; the mass is typed in kg (the scale's standard uncertainty \
         taken as 5 g). s skips the step: m_h stays the profile's.",
        cols,
        Style::default(),
    );
    if state.modal().is_none() {
        out.push(Line::raw(""));
        out.extend(plain("no mass typed yet", cols, theme.dim()));
    }
    out.push(Line::raw(""));
    out.extend(step_list(w.view.status, cols, theme));
    out
}

/// The seven steps with where each stands.
fn step_list(status: [StepStatus; 7], cols: usize, theme: &Theme) -> Vec<Line<'static>> {
    let mut out = vec![Line::styled("Steps (+ accepted, - skipped)", theme.dim())];
    for (i, s) in Step::ALL.iter().enumerate() {
        let (mark, style) = match status[i] {
            StepStatus::Accepted => ("+", theme.fg(Color::Green)),
            StepStatus::Skipped => ("-", theme.dim()),
            StepStatus::Now => (">", theme.title()),
            StepStatus::ToDo => (" ", Style::default()),
        };
        let text = format!("{mark} {} {}", s.number(), s.title());
        out.push(Line::styled(text_fit::shorten(&text, cols), style));
    }
    out
}

type Value = fn(&Point, [f64; 2]) -> f64;

/// The traces of the step: the moving axis, its balance channel (tared once the step records),
/// and its acceleration when there is room; from the live screen's trace buffer.
fn traces(
    state: &State,
    w: &IdentifyScreen,
    axis: Axis,
    frame: &mut Frame,
    area: Rect,
    theme: &Theme,
) {
    let v = &w.view;
    let tared = matches!(v.phase, Phase::Collecting | Phase::Refused { .. });
    let tare = if tared { v.tare } else { [0.0; 2] };
    let bal = if tared { "tared" } else { "raw" };
    let charts: Vec<(String, Value, f64, Color)> = match axis {
        Axis::Plunge => vec![
            ("plunge h (mm)".into(), |p, _| p.h_m * 1e3, 0.5, Color::Cyan),
            (
                format!("balance F_y (N, {bal})"),
                |p, t| p.fy_n - t[0],
                0.5,
                Color::Green,
            ),
            (
                "accel. hdd (m/s^2)".into(),
                |p, _| p.accel_h,
                0.5,
                Color::Blue,
            ),
        ],
        Axis::Pitch => vec![
            (
                "pitch alpha (rad)".into(),
                |p, _| p.alpha_rad,
                0.005,
                Color::Yellow,
            ),
            (
                format!("balance T_z (N m, {bal})"),
                |p, t| p.tz_nm - t[1],
                0.05,
                Color::Green,
            ),
            (
                "accel. add (rad/s^2)".into(),
                |p, _| p.accel_a,
                0.5,
                Color::Blue,
            ),
        ],
    };
    let n = if area.height >= THREE_CHARTS_H { 3 } else { 2 };
    let areas = Layout::vertical(vec![Constraint::Ratio(1, n as u32); n]).split(area);
    let target = w
        .hand
        .filter(|(a, _)| *a == axis)
        .map(|(_, x)| if axis == Axis::Plunge { x * 1e3 } else { x });
    for (i, (name, value, floor, color)) in charts.into_iter().take(n).enumerate() {
        let last = i + 1 == n;
        let target = if i == 0 { target } else { None };
        trace(
            state,
            frame,
            areas[i],
            theme,
            &name,
            |p| value(p, tare),
            floor,
            color,
            last,
            target,
        );
    }
}

/// Bounds holding `lo..hi` on a round step, at least `floor` each side of the middle.
fn bounds(lo: f64, hi: f64, floor: f64) -> (f64, f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 0.0)
    };
    let step = nice_scale((hi - lo) / 2.0, floor);
    let mut a = (lo / step).floor() * step;
    let mut b = (hi / step).ceil() * step;
    if b - a < 2.0 * step {
        let mid = ((lo + hi) / 2.0 / step).round() * step;
        a = mid - step;
        b = mid + step;
        if lo < a || hi > b {
            a = (lo / step).floor() * step;
            b = a + 2.0 * step;
        }
    }
    (a, b, step)
}

/// A tick label: as many decimals as the step needs.
fn tick(v: f64, step: f64) -> String {
    let d = if step > 0.0 && step.is_finite() {
        (-(step.log10().floor())).clamp(0.0, 6.0) as usize
    } else {
        1
    };
    let s = format!("{v:.d$}");
    // No "-0.00".
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

#[allow(clippy::too_many_arguments)]
fn trace(
    state: &State,
    frame: &mut Frame,
    area: Rect,
    theme: &Theme,
    name: &str,
    value: impl Fn(&Point) -> f64,
    floor: f64,
    color: Color,
    x_labels: bool,
    target: Option<f64>,
) {
    let trace = state.shown_trace();
    let (t0, t1) = time_span(trace.last().map_or(0.0, |p| p.t_s), state.display.window_s);
    let columns = (area.width.saturating_sub(8) as usize) * if state.config.ascii { 1 } else { 2 };
    let mut data = Vec::with_capacity(columns * 2);
    decimate(trace.since(t0), t0, t1, columns, &value, &mut data);
    let (mut lo, mut hi) = data
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), (_, v)| {
            (l.min(*v), h.max(*v))
        });
    if let Some(x) = target {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    let (a, b, step) = bounds(lo, hi, floor);
    let marker = if state.config.ascii {
        Marker::Dot
    } else {
        Marker::Braille
    };
    let gap_s = 2.5 * (t1 - t0) / columns.max(1) as f64;
    let target_line = target.map(|x| [(t0, x), (t1, x)]);
    let mut datasets: Vec<Dataset> = split_at_gaps(&data, gap_s)
        .into_iter()
        .map(|seg| {
            Dataset::default()
                .marker(marker)
                .graph_type(GraphType::Line)
                .style(theme.fg(color))
                .data(seg)
        })
        .collect();
    if let Some(l) = &target_line {
        datasets.push(
            Dataset::default()
                .marker(marker)
                .graph_type(GraphType::Line)
                .style(theme.fg(Color::Magenta))
                .data(l),
        );
    }
    let now = data
        .last()
        .map(|(_, v)| format!(" now {} ", tick(*v, step / 10.0)));
    let title = match (target, now) {
        (Some(x), Some(n)) => format!(" {name}{n}hand {} ", tick(x, step / 10.0)),
        (None, Some(n)) => format!(" {name}{n}"),
        (_, None) => format!(" {name} "),
    };
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(Span::styled(title, theme.title())))
        .x_axis(ChartAxis::default().bounds([t0, t1]).labels(if x_labels {
            vec![format!("{t0:.1} s"), format!("{t1:.1} s")]
        } else {
            Vec::new()
        }))
        .y_axis(
            ChartAxis::default()
                .bounds([a, b])
                .labels(vec![tick(a, step), tick(b, step)]),
        );
    frame.render_widget(chart, area);
}

/// A step's result: its values and the fit drawn against its data.
fn result(state: &State, w: &IdentifyScreen, frame: &mut Frame, area: Rect, theme: &Theme) {
    let v = &w.view;
    let cols = area.width.saturating_sub(2) as usize;
    let mut lines: Vec<Line> = Vec::new();
    if let Some(r) = &v.result {
        for (i, l) in r.lines.iter().enumerate() {
            let style = if i < value_lines(&r.lines) {
                theme.title()
            } else {
                Style::default()
            };
            lines.push(Line::styled(
                format!(" {}", text_fit::shorten(l, cols)),
                style,
            ));
        }
    }
    let next = if v.step == Step::PlungeMass {
        "the summary".to_string()
    } else {
        format!("step {}", v.step.number() + 1)
    };
    lines.push(Line::styled(
        format!(
            " {}",
            text_fit::shorten(
                &format!("Enter accepts and goes to {next}; r redoes the step; s skips it"),
                cols
            )
        ),
        theme.dim(),
    ));
    let plot = v
        .result
        .as_ref()
        .map(|r| &r.plot)
        .filter(|p| !p.points.is_empty());
    let Some(plot) = plot else {
        frame.render_widget(Paragraph::new(lines), area);
        return;
    };
    let [top, chart] =
        Layout::vertical([Constraint::Length(lines.len() as u16), Constraint::Min(6)]).areas(area);
    frame.render_widget(Paragraph::new(lines), top);
    fit_chart(plot, state.config.ascii, frame, chart, theme);
}

/// How many of a result's lines are values (`name = value +- u`).
fn value_lines(lines: &[String]) -> usize {
    lines.iter().take_while(|l| l.contains(" +- ")).count()
}

/// The fit against its data: the points as a scatter, the fitted curve as a line.
fn fit_chart(plot: &Plot, ascii: bool, frame: &mut Frame, area: Rect, theme: &Theme) {
    let all = plot.points.iter().chain(plot.curve.iter());
    let (x0, x1, y0, y1) = all.fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), (x, y)| (a.min(*x), b.max(*x), c.min(*y), d.max(*y)),
    );
    // Round bounds a step beyond the data, so the labels are round numbers.
    let round = |lo: f64, hi: f64| {
        let step = nice_scale((hi - lo) / 6.0, hi.abs().max(lo.abs()).max(1e-9) * 1e-6);
        let (a, b) = ((lo / step).floor() * step, (hi / step).ceil() * step);
        let (a, b) = if b - a < step {
            (a - step, b + step)
        } else {
            (a, b)
        };
        (a, b, step)
    };
    let (x0, x1, xs) = round(x0, x1);
    let (y0, y1, ys) = round(y0, y1);
    let curve_desc = if plot.curve.is_empty() {
        "peak amplitudes"
    } else {
        "data (dots) and the fit (line)"
    };
    let title = format!(" {} against {}: {curve_desc} ", plot.y_label, plot.x_label);
    // The curve first, the points over it; in ASCII the curve is `*` and the points `#`.
    let (curve_marker, point_marker) = if ascii {
        (Marker::Dot, Marker::Block)
    } else {
        (Marker::Braille, Marker::Dot)
    };
    let mut datasets = Vec::new();
    if !plot.curve.is_empty() {
        datasets.push(
            Dataset::default()
                .marker(curve_marker)
                .graph_type(GraphType::Line)
                .style(theme.fg(Color::Yellow))
                .data(&plot.curve),
        );
    }
    datasets.push(
        Dataset::default()
            .marker(point_marker)
            .graph_type(GraphType::Scatter)
            .style(theme.fg(Color::Cyan))
            .data(&plot.points),
    );
    let labels = |lo: f64, hi: f64, step: f64| {
        vec![
            tick(lo, step),
            tick((lo + hi) / 2.0, step / 2.0),
            tick(hi, step),
        ]
    };
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(Span::styled(title, theme.title())))
        .x_axis(
            ChartAxis::default()
                .title(Span::styled(plot.x_label, theme.dim()))
                .bounds([x0, x1])
                .labels(labels(x0, x1, xs)),
        )
        .y_axis(
            ChartAxis::default()
                .title(Span::styled(plot.y_label, theme.dim()))
                .bounds([y0, y1])
                .labels(labels(y0, y1, ys)),
        );
    frame.render_widget(chart, area);
}

/// A summary row's name for the screen.
fn row_name(key: &str) -> String {
    match key.strip_prefix("stiffness.cam_nm[") {
        Some(rest) => {
            let i: usize = rest.trim_end_matches(']').parse().unwrap_or(0);
            format!("cam k{} [N m]", i + 1)
        }
        None => short_name(key).to_string(),
    }
}

/// Every identified value against the current profile, the flutter speed with both, the
/// warnings, and where the profile goes.
fn summary(w: &IdentifyScreen, frame: &mut Frame, area: Rect, theme: &Theme) {
    let v = &w.view;
    let cols = area.width.saturating_sub(1) as usize;
    let Some(s) = &v.summary else {
        frame.render_widget(Paragraph::new(" computing the summary..."), area);
        return;
    };
    let wide = area.width >= 110;
    let mut lines: Vec<Line> = Vec::new();
    let header = format!(
        " {:<18} {:>12} {:>10} {:>12} {:>8}",
        "parameter", "identified", "+- 1 sd", "profile", "change"
    );
    let header = if wide {
        format!("{header}  method")
    } else {
        header
    };
    lines.push(Line::styled(
        text_fit::shorten(&header, cols),
        theme.title(),
    ));
    for (i, r) in s.rows.iter().enumerate() {
        let change = r.change_pct();
        let change = if change.is_finite() {
            format!("{change:+.2}%")
        } else {
            "--".into()
        };
        // The identified value and its sd with the digits the sd supports (format_pm's rule).
        let pm = crate::analysis::uncertain::format_pm(r.value, r.uncertainty);
        let (value, sd) = pm.split_once(" +- ").unwrap_or((pm.as_str(), "--"));
        let mut text = format!(
            " {:<18} {:>12} {:>10} {:>12} {:>8}",
            row_name(&r.key),
            value,
            sd,
            text_fit::sig(r.current, 6),
            change
        );
        if wide && let Some(m) = s.methods.get(i) {
            text.push_str("  ");
            text.push_str(m);
        }
        let big = r.change_pct().abs() >= 5.0;
        let style = if big {
            theme.fg(Color::Yellow)
        } else {
            Style::default()
        };
        lines.push(Line::styled(text_fit::shorten(&text, cols), style));
    }
    if s.rows.is_empty() {
        lines.push(Line::styled(
            " nothing identified: every step was skipped",
            theme.dim(),
        ));
    }
    lines.push(flutter_line(s, cols, theme));
    let write = match &w.written {
        None => Line::from(vec![
            Span::styled(" w", theme.key()),
            Span::raw(text_fit::shorten(
                &format!(" writes {} (a new file, never over one)", w.target),
                cols.saturating_sub(2),
            )),
        ]),
        Some(Ok(path)) => Line::styled(
            format!(" {}", text_fit::shorten(&format!("written: {path}"), cols)),
            theme.fg(Color::Green).add_modifier(Modifier::BOLD),
        ),
        Some(Err(e)) => Line::styled(
            format!(
                " {}",
                text_fit::shorten_reason(&format!("not written: {e}"), cols)
            ),
            theme.alarm(),
        ),
    };
    let rows = area.height as usize;
    // The warnings in what room is left (the log has them all).
    let room = rows.saturating_sub(lines.len() + 1);
    // Each warning whole, wrapped under its label (never cut); those with no room left are
    // counted.
    let mut warn: Vec<Line> = Vec::new();
    let yellow = theme.fg(Color::Yellow);
    for (i, text) in v.warnings.iter().enumerate() {
        let wrapped = hanging(vec![Span::styled(" warning: ", yellow)], text, cols, yellow);
        let last = i + 1 == v.warnings.len();
        let needed = wrapped.len() + usize::from(!last);
        if warn.len() + needed > room {
            warn.push(Line::styled(
                format!(
                    " ... and {} more warnings (h: the log)",
                    v.warnings.len() - i
                ),
                yellow,
            ));
            break;
        }
        warn.extend(wrapped);
    }
    lines.extend(warn);
    lines.push(write);
    // Where each value came from, when there is room.
    if lines.len() + 10 <= rows {
        lines.push(Line::raw(""));
        lines.push(Line::styled(
            " Steps (the written profile's provenance names the recording and these times)",
            theme.dim(),
        ));
        for (i, st) in Step::ALL.iter().enumerate() {
            let what = match (v.status[i], v.windows[i]) {
                (StepStatus::Accepted, Some((t0, t1))) => {
                    format!("accepted, data {t0:.1} to {t1:.1} s")
                }
                (StepStatus::Accepted, None) => "accepted (typed in)".to_string(),
                _ => "skipped: the profile's values stay".to_string(),
            };
            let text = format!(" {} {:<48} {what}", st.number(), st.title());
            lines.push(Line::raw(text_fit::shorten(&text, cols)));
        }
    }
    frame.render_widget(Paragraph::new(lines), area);
}

fn flutter_line(s: &SummaryView, cols: usize, theme: &Theme) -> Line<'static> {
    let speed =
        |u: Option<f64>| u.map_or_else(|| "none in range".to_string(), |u| format!("{u:.2} m/s"));
    let change = match (s.flutter_new, s.flutter_now) {
        (Some(a), Some(b)) => format!(", {:+.1}%", 100.0 * (a - b) / b),
        _ => String::new(),
    };
    let text = format!(
        "flutter speed (p-method): identified {}, profile {}{change}",
        speed(s.flutter_new),
        speed(s.flutter_now),
    );
    Line::styled(
        format!(" {}", text_fit::shorten(&text, cols)),
        theme.title(),
    )
}
