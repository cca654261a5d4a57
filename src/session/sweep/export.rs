//! The sweep's reports: JSON, CSV, the text table and the SVG figure.

use super::*;
use crate::report::csv::Csv;
use crate::report::svg::{
    self, Axis as PlotAxis, Figure, Item, Legend, Marker, Panel, Rect, Shape, Swatch,
};
use crate::report::table::{Column, Table};

/// The JSON document of `flutterlab sweep`: `points`, `speeds`, `flutter_prediction`, the
/// `plan` and the model's `prediction` (null without one).
pub fn report_json(
    plan: &SweepPlan,
    points: &[Point],
    rows: &[SpeedRow],
    flutter: &FlutterEstimate,
    model: Option<&ModelPrediction>,
) -> Value {
    json!({
        "points": points,
        "speeds": rows,
        "flutter_prediction": flutter.to_json(),
        "plan": plan,
        "prediction": model.map(|m| json!({
            "speeds": m.prediction.speeds,
            "onset_speed_m_s": m.prediction.onset_speed_m_s,
            "band": m.envelope,
        })),
    })
}

/// The points as CSV, one row each, SI units, a header line (a note quoted when it needs it).
pub fn points_csv(points: &[Point]) -> String {
    let mut c = Csv::new(&[
        "index",
        "speed_index",
        "set_speed_m_s",
        "speed_m_s",
        "speed_spread_m_s",
        "kick_axis",
        "kick_size",
        "kick_measured",
        "bisection",
        "outcome",
        "plunge_amplitude_m",
        "pitch_amplitude_rad",
        "amplitude_spread_m",
        "pitch_amplitude_spread_rad",
        "frequency_hz",
        "settle_time_s",
        "damping_ratio",
        "mode1_frequency_hz",
        "mode1_damping_ratio",
        "mode2_frequency_hz",
        "mode2_damping_ratio",
        "semi_stable_jump_s",
        "semi_stable_from_m",
        "by_hand",
        "t_start_s",
        "t_kick_s",
        "t_end_s",
        "note",
    ]);
    for p in points {
        let m = |i: usize| p.modes.get(i);
        c.row(&[
            p.index.into(),
            p.speed_index.into(),
            p.set_speed_m_s.into(),
            p.speed_m_s.into(),
            p.speed_spread_m_s.into(),
            p.kick_axis.name().into(),
            p.kick_size.into(),
            p.kick_measured.into(),
            p.bisection.into(),
            p.outcome.name().into(),
            p.plunge_amplitude_m.into(),
            p.pitch_amplitude_rad.into(),
            p.amplitude_spread_m.into(),
            p.pitch_amplitude_spread_rad.into(),
            p.frequency_hz.into(),
            p.settle_time_s.into(),
            p.damping_ratio.into(),
            m(0).map(|m| m.frequency_hz).into(),
            m(0).map(|m| m.damping_ratio).into(),
            m(1).map(|m| m.frequency_hz).into(),
            m(1).map(|m| m.damping_ratio).into(),
            p.semi_stable.map(|j| j.at_s).into(),
            p.semi_stable.map(|j| j.from).into(),
            p.by_hand.into(),
            p.t_start_s.into(),
            p.t_kick_s.into(),
            p.t_end_s.into(),
            p.note.clone().unwrap_or_default().into(),
        ]);
    }
    c.finish()
}

/// Metres as millimetres with 3 decimals, `-` without a value.
fn mm(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{:.3}", x * 1e3))
}

/// The table as text: the points, the speeds, the flutter prediction.
pub fn table_text(
    plan: &SweepPlan,
    points: &[Point],
    rows: &[SpeedRow],
    flutter: &FlutterEstimate,
    model: Option<&ModelPrediction>,
) -> String {
    let mut s = String::new();
    let d = &plan.decision;
    let _ = writeln!(
        s,
        "{} speeds x {} kicks; {}; LCO when the envelope is steady within {} % for {} cycles, watched {} s; limit {} s a point",
        plan.speeds_m_s.len(),
        plan.kicks.len(),
        if plan.bisection.enabled {
            format!(
                "unstable boundary by bisection to {} mm",
                plan.bisection.tolerance_m * 1e3
            )
        } else {
            "no bisection".into()
        },
        d.steady_tolerance * 100.0,
        d.steady_cycles,
        d.watch_s,
        d.time_limit_s
    );
    let mut cols: Vec<Column> = [3, 6, 6, 10, 3, 9, 10, 7, 9, 6, 8, 7]
        .into_iter()
        .map(Column::right)
        .collect();
    cols.push(Column::left(0).gap(2));
    let mut tab = Table::new(cols);
    tab.line("");
    tab.row(&[
        "#",
        "U set",
        "U m/s",
        "kick",
        "b",
        "outcome",
        "plunge mm",
        "+- mm",
        "pitch deg",
        "f Hz",
        "settle s",
        "zeta",
        "note",
    ]);
    for p in points {
        let kick = Kick {
            axis: p.kick_axis,
            size: p.kick_measured,
        };
        let outcome = if p.semi_stable.is_some() {
            "semi-lco"
        } else {
            p.outcome.name()
        };
        let mut note = p.note.clone().unwrap_or_default();
        if let Some(j) = p.semi_stable {
            note = format!(
                "jumped at {:.1} s from {:.3} mm {note}",
                j.at_s,
                j.from * 1e3
            );
        }
        tab.row(&[
            p.index.to_string(),
            format!("{:.2}", p.set_speed_m_s),
            format!("{:.2}", p.speed_m_s),
            kick.label(),
            if p.bisection { "b" } else { "" }.into(),
            outcome.into(),
            mm(p.plunge_amplitude_m),
            mm(p.amplitude_spread_m),
            p.pitch_amplitude_rad
                .map_or("-".into(), |a| format!("{:.2}", a.to_degrees())),
            p.frequency_hz.map_or("-".into(), |f| format!("{f:.3}")),
            p.settle_time_s.map_or("-".into(), |t| format!("{t:.1}")),
            p.damping_ratio.map_or("-".into(), |z| format!("{z:.4}")),
            note.trim().into(),
        ]);
    }
    s.push_str(&tab.render());
    let mut tab = Table::new(
        [6, 10, 10, 12, 19, 14, 14]
            .into_iter()
            .map(Column::right)
            .collect(),
    );
    tab.line("");
    tab.row(&[
        "U m/s",
        "stable mm",
        "pitch deg",
        "boundary mm",
        "bracket mm",
        "model stable",
        "model bound.",
    ]);
    for r in rows {
        let pred = model.and_then(|m| m.prediction.at_speed(r.speed_m_s));
        tab.row(&[
            format!("{:.2}", r.speed_m_s),
            mm(r.stable_amplitude_m),
            r.stable_pitch_amplitude_rad
                .map_or("-".into(), |a| format!("{:.2}", a.to_degrees())),
            mm(r.unstable_boundary_m),
            r.unstable_bracket_m.map_or("-".into(), |(a, b)| {
                format!("{:.3}..{:.3}", a * 1e3, b * 1e3)
            }),
            mm(pred.and_then(|p| p.stable_amplitude_m)),
            mm(pred.and_then(|p| p.unstable_boundary_m)),
        ]);
    }
    s.push_str(&tab.render());
    let _ = writeln!(s, "\nflutter prediction from the decays below onset:");
    if flutter.by_kick.is_empty() {
        let _ = writeln!(s, "  {}", flutter.summary());
    }
    for k in &flutter.by_kick {
        let _ = writeln!(s, "  {} kicks:", k.kick.label());
        for e in [&k.prediction.margin, &k.prediction.damping] {
            let what = match e.method {
                margin::Method::FlutterMargin => "flutter margin (Zimmerman-Weissenburger)",
                margin::Method::DampingExtrapolation => "damping extrapolation",
            };
            let v = match (e.flutter_speed_m_s, e.interval_m_s) {
                (Some(u), Some((a, b))) => format!("{u:.2} m/s (95 %: {a:.2} to {b:.2})"),
                (Some(u), None) => format!("{u:.2} m/s (no interval)"),
                _ => "none".into(),
            };
            let note = e.note.as_ref().map_or(String::new(), |n| format!("; {n}"));
            let _ = writeln!(
                s,
                "    {what}: {v}, {} decays at {} speeds{note}",
                e.points, e.speeds
            );
        }
    }
    if let Some(u) = flutter.p_method_m_s {
        let _ = writeln!(s, "  p-method (linearised model): {u:.2} m/s");
    }
    if let Some(m) = model {
        let onset = m
            .prediction
            .onset_speed_m_s
            .map_or("none in the speeds".into(), |u| format!("{u} m/s"));
        let _ = writeln!(s, "model's LCO onset: {onset}");
    }
    s
}

/// The plunge bifurcation diagram as SVG: the model's prediction (dashed) with its band
/// (shaded), the measured stable boundary through the LCO amplitudes and the unstable boundary
/// through the bisected kicks, every plunge kick at its start with a marker per outcome
/// (decayed: open circle, LCO: filled triangle, semi-stable LCO: diamond, diverged: cross,
/// undecided: question mark) and each LCO's amplitude as a filled circle; axes with units.
pub fn svg(d: &Diagram, title: &str) -> String {
    let (w, h) = (800.0, 520.0);
    let (l, r, t, b) = (80.0, 180.0, 50.0, 60.0);
    let pw = w - l - r;
    let ph = h - t - b;
    let pts: Vec<&DiagramPoint> = d.points.iter().filter(|p| p.axis == Axis::Plunge).collect();
    let xs = pts
        .iter()
        .map(|p| p.speed_m_s)
        .chain(d.predicted_stable.iter().map(|p| p.0))
        .chain(d.band_stable.iter().map(|p| p.0))
        .chain(d.stable.iter().map(|p| p.0));
    let (x0, x1) = svg::extent(xs).unwrap_or((0.0, 20.0));
    let pad = ((x1 - x0) * 0.05).max(0.5);
    let ys = pts
        .iter()
        .flat_map(|p| [Some(p.start), p.plunge_amplitude_m])
        .flatten()
        .chain(d.predicted_stable.iter().map(|p| p.1))
        .chain(d.updated_stable.iter().map(|p| p.1))
        .chain(d.band_stable.iter().map(|p| p.2))
        .chain(d.predicted_unstable.iter().map(|p| p.1));
    let ymax = svg::extent(ys).map_or(0.0, |e| e.1.max(0.0)) * 1e3;
    let ymax = if ymax > 0.0 {
        svg::nice(ymax * 1.1)
    } else {
        10.0
    };
    let mut panel = Panel::new(
        Rect {
            x: l,
            y: t,
            w: pw,
            h: ph,
        },
        PlotAxis::linear("tunnel speed U (m/s)", x0 - pad, x1 + pad)
            .ticks(8)
            .id("x-label"),
        PlotAxis::linear("plunge amplitude, half peak-to-peak (mm)", 0.0, ymax)
            .ticks(6)
            .id("y-label"),
    );
    // in mm from here on
    let band = |v: &[(f64, f64, f64)]| -> Vec<(f64, f64, f64)> {
        v.iter()
            .map(|(u, lo, hi)| (*u, lo * 1e3, hi * 1e3))
            .collect()
    };
    let two =
        |v: &[(f64, f64, f64)]| -> Vec<(f64, f64)> { v.iter().map(|p| (p.0, p.1 * 1e3)).collect() };
    let mm = |v: &[(f64, f64)]| -> Vec<(f64, f64)> { v.iter().map(|p| (p.0, p.1 * 1e3)).collect() };
    let (blue, red) = ("#1f77b4", "#d62728");
    for (id, v, fill) in [
        ("band-stable", &d.band_stable, blue),
        ("band-unstable", &d.band_unstable, red),
    ] {
        panel.push(Item::band(band(v), fill, 0.25).id(id).class("band"));
    }
    for (id, v, color, dash) in [
        ("predicted-stable", two(&d.predicted_stable), blue, true),
        ("predicted-unstable", mm(&d.predicted_unstable), red, true),
        ("stable-boundary", two(&d.stable), blue, false),
        ("unstable-boundary", mm(&d.unstable), red, false),
    ] {
        let line = Item::line(v, color).id(id).width(2.0);
        panel.push(if dash { line.dashed("6 4") } else { line });
    }
    // The model updated from the sweep's points (the console's `u`), when there is one.
    let updated = "#e377c2";
    for (id, v) in [
        ("updated-stable", two(&d.updated_stable)),
        ("updated-unstable", mm(&d.updated_unstable)),
    ] {
        if !v.is_empty() {
            panel.push(Item::line(v, updated).id(id).width(2.0).dashed("2 3"));
        }
    }
    let decayed = Marker::hollow(Shape::Circle, 4.5, "black");
    let lco = Marker::filled(Shape::Triangle, 6.0, blue).outlined("black");
    let amplitude = Marker::filled(Shape::Circle, 3.5, blue);
    let semi = Marker::filled(Shape::Diamond, 6.0, "#9467bd").outlined("black");
    let diverged = Marker::hollow(Shape::Cross, 5.0, red).stroke_width(2.0);
    let undecided = Marker::filled(Shape::Glyph("?"), 4.0, "black");
    let mut marks = Vec::new();
    for p in &pts {
        let (x, y) = (p.speed_m_s, p.start * 1e3);
        let bis = if p.bisection { " bisection" } else { "" };
        let (class, marker) = match (p.outcome, p.semi_stable) {
            (Outcome::Lco, true) => ("semi-stable", &semi),
            (Outcome::Decayed, _) => ("decayed", &decayed),
            (Outcome::Lco, false) => ("lco", &lco),
            (Outcome::Diverged, _) => ("diverged", &diverged),
            (Outcome::Undecided, _) => ("undecided", &undecided),
        };
        marks.push(Item::mark(x, y, marker.clone()).class(&format!("point {class}{bis}")));
        if let Some(a) = p.plunge_amplitude_m
            && p.outcome == Outcome::Lco
        {
            let semi = if p.semi_stable { " semi-stable" } else { "" };
            marks.push(
                Item::mark(x, a * 1e3, amplitude.clone()).class(&format!("lco-amplitude{semi}")),
            );
        }
    }
    if let Some((u, k)) = d.current
        && k.axis == Axis::Plunge
    {
        marks.push(
            Item::mark(
                u,
                k.size * 1e3,
                Marker::hollow(Shape::Circle, 8.0, "orange").stroke_width(2.0),
            )
            .id("current"),
        );
    }
    panel.push(Item::group(marks).id("points"));
    let mut fig = Figure::new(w, h, title);
    fig.panels.push(panel);
    let mut legend = Legend::new(l + pw + 15.0, t + 14.0);
    for (name, swatch) in [
        ("decayed (at its kick)", Swatch::Marker(decayed)),
        ("LCO (at its kick)", Swatch::Marker(lco)),
        ("LCO amplitude", Swatch::Marker(amplitude)),
        ("semi-stable LCO", Swatch::Marker(semi)),
        ("diverged", Swatch::Marker(diverged)),
        ("undecided", Swatch::Marker(undecided)),
        ("stable boundary", Swatch::line(blue, 2.0)),
        ("unstable boundary", Swatch::line(red, 2.0)),
        ("model (dashed)", Swatch::dashed("gray", 2.0, "6 4")),
        (
            "model band",
            Swatch::Band {
                fill: blue.into(),
                opacity: 0.25,
            },
        ),
    ] {
        legend.entry(name, swatch);
    }
    if !d.updated_stable.is_empty() || !d.updated_unstable.is_empty() {
        legend.entry(
            "updated model (dotted)",
            Swatch::dashed(updated, 2.0, "2 3"),
        );
    }
    fig.legend = Some(legend);
    fig.render()
}
