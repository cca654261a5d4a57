//! Plunge and pitch traces, or the phase portrait. Per-frame work is bounded: the ring buffer
//! is decimated to the chart's pixel width (min and max per column).

use super::base::Theme;
use super::plot::nice_scale;
use crate::tui::app::{Point, SecondTrace, State, View};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Color;
use ratatui::symbols::Marker;
use ratatui::text::Span;
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType};

/// Decimates points with `t0 <= t < t1` to at most two per column (the column's minimum and
/// maximum, in time order), appending `(t, value)` pairs to `out`.
pub fn decimate<'a>(
    points: impl Iterator<Item = &'a Point>,
    t0: f64,
    t1: f64,
    columns: usize,
    value: &dyn Fn(&Point) -> f64,
    out: &mut Vec<(f64, f64)>,
) {
    if columns == 0 || t1 <= t0 {
        return;
    }
    let scale = columns as f64 / (t1 - t0);
    let mut col = usize::MAX;
    let mut lo = (0.0, f64::INFINITY);
    let mut hi = (0.0, f64::NEG_INFINITY);
    let flush = |lo: (f64, f64), hi: (f64, f64), out: &mut Vec<(f64, f64)>| {
        if lo.1.is_finite() {
            if lo.0 <= hi.0 {
                out.push(lo);
                if hi.0 != lo.0 {
                    out.push(hi);
                }
            } else {
                out.push(hi);
                out.push(lo);
            }
        }
    };
    for p in points {
        if p.t_s < t0 || p.t_s > t1 {
            continue;
        }
        let c = (((p.t_s - t0) * scale) as usize).min(columns - 1);
        if c != col {
            flush(lo, hi, out);
            col = c;
            lo = (0.0, f64::INFINITY);
            hi = (0.0, f64::NEG_INFINITY);
        }
        let v = value(p);
        if v < lo.1 {
            lo = (p.t_s, v);
        }
        if v > hi.1 {
            hi = (p.t_s, v);
        }
    }
    flush(lo, hi, out);
}

/// Steps of the time axis per window: the axis moves on in steps of a fifth of the window
/// rather than every frame, so between steps only the newest columns change on screen (a
/// fraction of the terminal output of a scrolling chart, which redraws every column).
pub const SCROLL_STEPS: f64 = 5.0;

/// The time span `[t0, t1]` the traces show for the newest sample time `t_last`.
pub fn time_span(t_last: f64, window_s: f64) -> (f64, f64) {
    let step = window_s / SCROLL_STEPS;
    let t1 = ((t_last / step).ceil() * step).max(window_s);
    (t1 - window_s, t1)
}

fn marker(state: &State) -> Marker {
    if state.config.ascii {
        Marker::Dot
    } else {
        Marker::Braille
    }
}

fn label(v: f64) -> String {
    if v.abs() >= 10.0 || v == 0.0 {
        format!("{v:.0}")
    } else if v.abs() >= 0.1 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// A round step (1, 2 or 5 times a power of ten) of at least `x`.
fn nice_step(x: f64) -> f64 {
    let x = x.max(f64::MIN_POSITIVE);
    let p = 10f64.powf(x.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= x {
            return m * p;
        }
    }
    10.0 * p
}

/// Bounds on round steps that hold `[lo, hi]`, at least `min_span` wide (for channels that
/// do not swing about zero: the speed, the balance with its tare, the sniffer's offset).
pub fn nice_range(lo: f64, hi: f64, min_span: f64) -> (f64, f64) {
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 0.0) };
    let mid = 0.5 * (lo + hi);
    let span = (hi - lo).max(min_span) * 1.1;
    let step = nice_step(span / 4.0);
    let a = ((mid - 0.5 * span) / step).floor() * step;
    let b = ((mid + 0.5 * span) / step).ceil() * step;
    (a, b)
}

/// The share of the window, at its newest end, whose envelope sets the autoscale (at least
/// [`RECENT_MIN_S`]): an old transient still in the window does not hold the scale wide.
pub const RECENT_FRACTION: f64 = 0.3;
pub const RECENT_MIN_S: f64 = 1.0;

/// The time span the traces show: the newest samples (moving on in fifths of the window), or
/// on a frozen display the panned view.
pub fn view_span(state: &State) -> (f64, f64) {
    let trace = state.shown_trace();
    let last = trace.last().map_or(0.0, |p| p.t_s);
    let w = state.display.window_s;
    if state.display.frozen.is_some() && state.display.pan_s > 0.0 {
        let t1 = last - state.display.pan_s;
        (t1 - w, t1)
    } else {
        time_span(last, w)
    }
}

pub fn render(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    match state.display.view {
        View::Traces => {
            // Equal rows of data in both charts: the lower one also carries the time axis.
            let top_h = area.height.saturating_sub(2) / 2;
            let [top, bottom] =
                Layout::vertical([Constraint::Length(top_h), Constraint::Min(4)]).areas(area);
            let (t0, t1) = view_span(state);
            let plunge = TraceSpec::new(state, Series::Plunge, top.width, (t0, t1));
            let second = TraceSpec::new(
                state,
                Series::Second(state.display.second),
                bottom.width,
                (t0, t1),
            );
            // One y gutter for both, so the two time axes line up: as wide as the widest
            // y label, and as the time axis's first label (the chart reserves room for it;
            // the unit is on the last label only).
            let x_first = format!("{t0:.1}");
            let gutter = plunge
                .labels
                .iter()
                .chain(second.labels.iter())
                .map(|l| l.chars().count())
                .chain([x_first.chars().count().saturating_sub(1)])
                .max()
                .unwrap_or(1);
            trace_chart(state, frame, top, theme, &plunge, gutter, None);
            trace_chart(
                state,
                frame,
                bottom,
                theme,
                &second,
                gutter,
                Some([x_first, format!("{t1:.1} s")]),
            );
        }
        View::Phase => phase_chart(state, frame, area, theme),
    }
}

/// A series' value, unit, name, colour and alarm limit (none: not about zero).
type SeriesLook = (
    Box<dyn Fn(&Point) -> f64>,
    &'static str,
    &'static str,
    Color,
    Option<f64>,
);

#[derive(Clone, Copy, PartialEq)]
enum Series {
    Plunge,
    Second(SecondTrace),
}

/// One chart's data and scale, worked out before drawing (both charts' labels set the gutter).
struct TraceSpec {
    data: Vec<(f64, f64)>,
    bounds: (f64, f64),
    labels: Vec<String>,
    title: String,
    color: Color,
    t_span: (f64, f64),
    columns: usize,
    /// The twin's trace of the same quantity (`w`), drawn dotted over the measured one.
    twin: Vec<(f64, f64)>,
}

impl TraceSpec {
    fn new(state: &State, which: Series, width: u16, (t0, t1): (f64, f64)) -> TraceSpec {
        let trace = state.shown_trace();
        let (value, unit, name, color, limit): SeriesLook = match which {
            Series::Plunge => (
                Box::new(|p: &Point| p.h_m * 1e3),
                "mm",
                "plunge h",
                Color::Cyan,
                Some(state.limits.plunge_m * 1e3),
            ),
            Series::Second(SecondTrace::Pitch) => (
                Box::new(|p: &Point| p.alpha_rad.to_degrees()),
                "deg",
                "pitch alpha",
                Color::Yellow,
                Some(state.limits.pitch_rad.to_degrees()),
            ),
            Series::Second(c) => (
                Box::new(move |p: &Point| c.value(p)),
                c.unit(),
                c.name(),
                Color::LightGreen,
                None,
            ),
        };
        // Braille gives two pixels per cell across; the y labels take about 6 cells.
        let columns = (width.saturating_sub(8) as usize) * if state.config.ascii { 1 } else { 2 };
        let mut data = Vec::with_capacity(columns * 2);
        decimate(trace.between(t0, t1), t0, t1, columns, &value, &mut data);
        let mut twin = Vec::new();
        if let (Some(tw), Series::Plunge | Series::Second(SecondTrace::Pitch)) =
            (&state.twin, which)
        {
            // dotted: one point in three columns
            decimate(
                tw.trace.between(t0, t1),
                t0,
                t1,
                columns.div_ceil(3),
                &value,
                &mut twin,
            );
        }
        // the newest samples, not the end of the axis (which runs up to a fifth ahead)
        let newest = trace.last().map_or(t1, |p| p.t_s.min(t1));
        let recent_from = newest - (RECENT_FRACTION * (t1 - t0)).max(RECENT_MIN_S);
        let auto = state.display.autoscale;
        let scale_from = if auto { recent_from } else { t0 };
        let scaled = data.iter().filter(|(t, _)| *t >= scale_from);
        let (bounds, labels) = match limit {
            // Plunge and pitch swing about zero: a symmetric scale, or the alarm limit.
            Some(limit) => {
                let peak = scaled.fold(0.0f64, |m, (_, v)| m.max(v.abs()));
                let y = if auto { nice_scale(peak, 0.5) } else { limit };
                ((-y, y), vec![label(-y), "0".to_string(), label(y)])
            }
            None => {
                let (lo, hi) = scaled.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, v)| {
                    (a.min(*v), b.max(*v))
                });
                let (a, b) = nice_range(lo, hi, 1e-3);
                ((a, b), vec![label(a), label(0.5 * (a + b)), label(b)])
            }
        };
        let clipped = data.iter().any(|(_, v)| *v < bounds.0 || *v > bounds.1);
        let scale = if auto { "auto" } else { "fixed" };
        let range = if limit.is_some() {
            format!("+/-{}", label(bounds.1))
        } else {
            format!("{} to {}", label(bounds.0), label(bounds.1))
        };
        let mut title = format!(" {name} ({unit}, {scale}) {range}");
        if !twin.is_empty() {
            title.push_str(", model dotted");
        }
        if clipped {
            title.push_str(", older peaks clipped");
        }
        let at_cursor = state
            .display
            .cursor_s
            .filter(|_| state.display.frozen.is_some())
            .and_then(|t| trace.nearest(t))
            .map(&value);
        if let (Some(v), Some(t)) = (at_cursor, state.display.cursor_s) {
            title.push_str(&format!(" | {t:.3} s: {v:.3} {unit}"));
        }
        title.push(' ');
        TraceSpec {
            data,
            bounds,
            labels,
            title,
            color,
            t_span: (t0, t1),
            columns,
            twin,
        }
    }
}

fn trace_chart(
    state: &State,
    frame: &mut Frame,
    area: Rect,
    theme: &Theme,
    spec: &TraceSpec,
    gutter: usize,
    x_labels: Option<[String; 2]>,
) {
    let (t0, t1) = spec.t_span;
    let (lo, hi) = spec.bounds;
    let markers: Vec<[(f64, f64); 2]> = state
        .markers
        .iter()
        .map(|m| m.t_s)
        .chain(state.replay_markers().iter().map(|m| m.t_s))
        .filter(|t| *t >= t0 && *t <= t1)
        .map(|t| [(t, lo), (t, hi)])
        .collect();
    let cursor: Option<[(f64, f64); 2]> = state
        .display
        .cursor_s
        .filter(|t| state.display.frozen.is_some() && *t >= t0 && *t <= t1)
        .map(|t| [(t, lo), (t, hi)]);
    // A gap in the data (lost frames, the link down) is drawn as a gap, not bridged.
    let gap_s = 2.5 * (t1 - t0) / spec.columns.max(1) as f64;
    let segments = split_at_gaps(&spec.data, gap_s);
    let mut datasets: Vec<Dataset> = segments
        .iter()
        .map(|seg| {
            Dataset::default()
                .marker(marker(state))
                .graph_type(GraphType::Line)
                .style(theme.fg(spec.color))
                .data(seg)
        })
        .collect();
    if !spec.twin.is_empty() {
        datasets.push(
            Dataset::default()
                .marker(Marker::Dot)
                .graph_type(GraphType::Scatter)
                .style(theme.fg(Color::LightRed))
                .data(&spec.twin),
        );
    }
    for m in &markers {
        datasets.push(
            Dataset::default()
                .marker(marker(state))
                .graph_type(GraphType::Line)
                .style(theme.fg(Color::Magenta))
                .data(m),
        );
    }
    if let Some(c) = &cursor {
        datasets.push(
            Dataset::default()
                .marker(marker(state))
                .graph_type(GraphType::Line)
                .style(theme.fg(Color::White))
                .data(c),
        );
    }
    // the plunge chart (no time labels) carries the events' text
    let text = x_labels.is_none();
    let pad = |l: &String| format!("{l:>gutter$}");
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(Span::styled(spec.title.clone(), theme.title())))
        .x_axis(
            Axis::default()
                .bounds([t0, t1])
                .labels(x_labels.map_or_else(Vec::new, |l| l.to_vec())),
        )
        .y_axis(
            Axis::default()
                .bounds([lo, hi])
                .labels(spec.labels.iter().map(pad).collect::<Vec<_>>()),
        );
    frame.render_widget(chart, area);
    // Kicks, speed set points, markers, ... on the time axis (ui/events.rs).
    super::events::draw(state, frame.buffer_mut(), area, (t0, t1), text, theme);
}

/// The runs of `data` (time, value) between jumps in time longer than `gap_s`.
pub fn split_at_gaps(data: &[(f64, f64)], gap_s: f64) -> Vec<&[(f64, f64)]> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..data.len() {
        if data[i].0 - data[i - 1].0 > gap_s {
            out.push(&data[start..i]);
            start = i;
        }
    }
    if start < data.len() {
        out.push(&data[start..]);
    }
    out
}

/// Most points the phase portrait draws.
const PHASE_POINTS: usize = 4000;
/// Time span of the phase portrait, s (at most the window).
const PHASE_SPAN_S: f64 = 2.0;

fn phase_chart(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    let trace = state.shown_trace();
    let t1 = trace.last().map_or(0.0, |p| p.t_s);
    let span = PHASE_SPAN_S.min(state.display.window_s);
    let pts: Vec<&Point> = trace.since(t1 - span).collect();
    let stride = (pts.len() / PHASE_POINTS).max(1);
    let mut data = Vec::with_capacity(pts.len() / stride + 1);
    let mut i = stride;
    while i + stride < pts.len() {
        let (a, b) = (pts[i - stride], pts[i + stride]);
        let dt = b.t_s - a.t_s;
        if dt > 0.0 {
            data.push((pts[i].h_m * 1e3, (b.h_m - a.h_m) / dt * 1e3));
        }
        i += stride;
    }
    let (px, pv) = data.iter().fold((0.0f64, 0.0f64), |(x, v), (a, b)| {
        (x.max(a.abs()), v.max(b.abs()))
    });
    let (x, v) = if state.display.autoscale {
        (nice_scale(px, 0.5), nice_scale(pv, 5.0))
    } else {
        let h = state.limits.plunge_m * 1e3;
        (h, nice_scale(h * 40.0, 5.0))
    };
    let chart = Chart::new(vec![
        Dataset::default()
            .marker(marker(state))
            .graph_type(GraphType::Line)
            .style(theme.fg(Color::Cyan))
            .data(&data),
    ])
    .block(Block::bordered().title(Span::styled(
        format!(" phase portrait: plunge h (mm) vs dh/dt (mm/s), last {span:.1} s "),
        theme.title(),
    )))
    .x_axis(
        Axis::default()
            .bounds([-x, x])
            .labels(vec![label(-x), "0".into(), label(x)]),
    )
    .y_axis(
        Axis::default()
            .bounds([-v, v])
            .labels(vec![label(-v), "0".into(), label(v)]),
    );
    frame.render_widget(chart, area);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gap_in_time_splits_the_trace() {
        let mut data: Vec<(f64, f64)> = (0..100).map(|i| (i as f64 * 0.01, 1.0)).collect();
        // 0.5 s lost after 1 s.
        data.extend((150..200).map(|i| (i as f64 * 0.01, 2.0)));
        let segs = split_at_gaps(&data, 0.025);
        assert_eq!(segs.len(), 2);
        assert_eq!(segs[0].len(), 100);
        assert_eq!(segs[1][0], (1.5, 2.0));
        assert_eq!(split_at_gaps(&data[..100], 0.025).len(), 1);
        assert!(split_at_gaps(&[], 0.025).is_empty());
    }

    #[test]
    fn decimation_keeps_extremes_and_bounds_the_points() {
        let pts: Vec<Point> = (0..10_000)
            .map(|i| {
                let t = i as f64 * 1e-3;
                Point {
                    t_s: t,
                    h_m: (t * 40.0).sin(),
                    ..Point::default()
                }
            })
            .collect();
        let mut out = Vec::new();
        decimate(pts.iter(), 0.0, 10.0, 100, &|p| p.h_m, &mut out);
        assert!(out.len() <= 200);
        let max = out.iter().fold(f64::MIN, |m, p| m.max(p.1));
        let min = out.iter().fold(f64::MAX, |m, p| m.min(p.1));
        assert!(max > 0.9999 && min < -0.9999);
        assert!(out.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn time_axis_moves_in_fifths_of_the_window() {
        assert_eq!(time_span(0.0, 10.0), (0.0, 10.0));
        assert_eq!(time_span(10.5, 10.0), (2.0, 12.0));
        assert_eq!(time_span(12.0, 10.0), (2.0, 12.0));
        assert_eq!(time_span(12.01, 10.0), (4.0, 14.0));
    }

    #[test]
    fn nice_scales() {
        assert_eq!(nice_scale(0.0, 0.5), 0.5);
        assert_eq!(nice_scale(9.0, 0.5), 20.0);
        assert_eq!(nice_scale(4.0, 0.5), 5.0);
        assert_eq!(nice_scale(0.3, 0.5), 0.5);
    }
}
