//! Plunge and pitch traces, or the phase portrait. Per-frame work is bounded: the ring buffer
//! is decimated to the chart's pixel width (min and max per column).

use super::Theme;
use crate::tui::app::{Point, State, View};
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
    value: impl Fn(&Point) -> f64,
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

/// A round half-range (1, 2 or 5 times a power of ten) that holds `peak` with some margin,
/// at least `floor`.
pub fn nice_scale(peak: f64, floor: f64) -> f64 {
    let x = (peak * 1.15).max(floor);
    let p = 10f64.powf(x.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= x {
            return m * p;
        }
    }
    10.0 * p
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
    } else {
        format!("{v:.1}")
    }
}

pub fn render(state: &State, frame: &mut Frame, area: Rect, theme: &Theme) {
    match state.display.view {
        View::Traces => {
            let [top, bottom] =
                Layout::vertical([Constraint::Percentage(50), Constraint::Percentage(50)])
                    .areas(area);
            trace_chart(state, frame, top, theme, Trace::Plunge);
            trace_chart(state, frame, bottom, theme, Trace::Pitch);
        }
        View::Phase => phase_chart(state, frame, area, theme),
    }
}

type ValueFn = fn(&Point) -> f64;

#[derive(Clone, Copy, PartialEq)]
enum Trace {
    Plunge,
    Pitch,
}

fn trace_chart(state: &State, frame: &mut Frame, area: Rect, theme: &Theme, which: Trace) {
    let trace = state.shown_trace();
    let (t0, t1) = time_span(trace.last().map_or(0.0, |p| p.t_s), state.display.window_s);
    let (value, unit, name, color, limit): (ValueFn, &str, &str, Color, f64) = match which {
        Trace::Plunge => (
            |p| p.h_m * 1e3,
            "mm",
            "plunge h",
            Color::Cyan,
            state.limits.plunge_m * 1e3,
        ),
        Trace::Pitch => (
            |p| p.alpha_rad.to_degrees(),
            "deg",
            "pitch alpha",
            Color::Yellow,
            state.limits.pitch_rad.to_degrees(),
        ),
    };
    // Braille gives two pixels per cell across; the y labels take about 6 cells.
    let columns = (area.width.saturating_sub(8) as usize) * if state.config.ascii { 1 } else { 2 };
    let mut data = Vec::with_capacity(columns * 2);
    decimate(trace.since(t0), t0, t1, columns, value, &mut data);
    let peak = data.iter().fold(0.0f64, |m, (_, v)| m.max(v.abs()));
    let y = if state.display.autoscale {
        nice_scale(peak, 0.5)
    } else {
        limit
    };
    let markers: Vec<[(f64, f64); 2]> = state
        .markers
        .iter()
        .map(|m| m.t_s)
        .chain(state.replay_markers().iter().map(|m| m.t_s))
        .filter(|t| *t >= t0 && *t <= t1)
        .map(|t| [(t, -y), (t, y)])
        .collect();
    // A gap in the data (lost frames, the link down) is drawn as a gap, not bridged.
    let gap_s = 2.5 * (t1 - t0) / columns.max(1) as f64;
    let segments = split_at_gaps(&data, gap_s);
    let mut datasets: Vec<Dataset> = segments
        .iter()
        .map(|seg| {
            Dataset::default()
                .marker(marker(state))
                .graph_type(GraphType::Line)
                .style(theme.fg(color))
                .data(seg)
        })
        .collect();
    for m in &markers {
        datasets.push(
            Dataset::default()
                .marker(marker(state))
                .graph_type(GraphType::Line)
                .style(theme.fg(Color::Magenta))
                .data(m),
        );
    }
    let scale = if state.display.autoscale {
        "auto"
    } else {
        "fixed"
    };
    let title = format!(" {name} ({unit}, {scale}) +/-{} ", label(y));
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(Span::styled(title, theme.title())))
        .x_axis(
            Axis::default()
                .bounds([t0, t1])
                .labels(if which == Trace::Pitch {
                    vec![format!("{t0:.1} s"), format!("{t1:.1} s")]
                } else {
                    Vec::new()
                }),
        )
        .y_axis(
            Axis::default()
                .bounds([-y, y])
                .labels(vec![label(-y), "0".to_string(), label(y)]),
        );
    frame.render_widget(chart, area);
    // Kicks, speed set points, markers, ... on the time axis (ui/events.rs).
    let text = which == Trace::Plunge;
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
        decimate(pts.iter(), 0.0, 10.0, 100, |p| p.h_m, &mut out);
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
