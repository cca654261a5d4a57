//! The sweep's points as data, the forward model on them, the residuals.

use super::*;
use crate::model::Axis;
use crate::session::sweep::{Point, SpeedRow};
use serde::Serialize;

/// One measured point the model is compared with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Datum {
    /// The point's index in the sweep's table.
    pub point: usize,
    /// Position of its speed in the plan.
    pub speed_index: usize,
    /// The measured mean speed, m/s (the set speed when the pitot gave none).
    pub speed_m_s: f64,
    /// The plunge kick as measured, m.
    pub kick_m: f64,
    pub bisection: bool,
    pub outcome: Outcome,
    /// LCO: the plunge amplitude, m.
    pub amplitude_m: Option<f64>,
    /// LCO: the frequency, Hz.
    pub frequency_hz: Option<f64>,
    /// The LCO of the largest plunge kick at its speed: the stable amplitude of the table,
    /// whose amplitude and frequency are residuals.
    pub stable: bool,
}

/// A point left out, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Unused {
    pub point: usize,
    pub reason: String,
}

/// What the points at one speed say of the unstable boundary (plunge kicks): it lies above
/// the largest kick that decayed (or 0) and below the smallest larger one that reached an LCO
/// (or anywhere above when none did).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoundaryDatum {
    pub speed_index: usize,
    /// Mean measured speed of the points used at that speed, m/s.
    pub speed_m_s: f64,
    /// The largest kick that decayed below the smallest LCO, m (0: every kick reached one).
    pub lower_m: f64,
    /// The smallest kick above it that reached an LCO, m (none: every kick decayed).
    pub upper_m: Option<f64>,
    /// The kicks of the points used at that speed, m, ascending.
    pub kicks_m: Vec<f64>,
}

impl BoundaryDatum {
    /// How far a boundary `m` (m) lies outside what the points say (negative below, 0 inside).
    pub fn outside_m(&self, m: f64) -> f64 {
        if m < self.lower_m {
            m - self.lower_m
        } else {
            match self.upper_m {
                Some(u) if m > u => m - u,
                _ => 0.0,
            }
        }
    }
}

/// What of a sweep the model is compared with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Data {
    pub points: Vec<Datum>,
    pub boundaries: Vec<BoundaryDatum>,
    pub unused: Vec<Unused>,
    /// Points in the sweep's table.
    pub total: usize,
}

impl Data {
    /// Rows of the residual vector ([`residuals`]).
    pub fn rows(&self) -> usize {
        row_kinds(self).len()
    }
}

/// The sweep's points the model can be compared with, the rest with their reasons, and the
/// measured brackets of the unstable boundary (`rows` the sweep's table).
pub fn data(points: &[Point], rows: &[SpeedRow]) -> Data {
    let mut used = Vec::new();
    let mut unused = Vec::new();
    for p in points {
        let skip = |reason: &str| Unused {
            point: p.index,
            reason: reason.to_string(),
        };
        let why = if p.kick_axis != Axis::Plunge {
            Some(
                "a pitch kick: the forward model starts from a plunge displacement at rest (as \
                 the prediction does)",
            )
        } else if p.outcome == Outcome::Undecided {
            Some("undecided: no outcome to compare")
        } else if p.semi_stable.is_some() {
            Some("a semi-stable LCO: the model has no state that jumps")
        } else if !(p.kick_measured.is_finite() && p.kick_measured > 0.0) {
            Some("no measured kick")
        } else if p.outcome == Outcome::Lco && p.plunge_amplitude_m.is_none_or(|a| !a.is_finite()) {
            Some("an LCO without a plunge amplitude")
        } else {
            None
        };
        if let Some(r) = why {
            unused.push(skip(r));
            continue;
        }
        let speed = if p.speed_m_s.is_finite() && p.speed_m_s > 0.0 {
            p.speed_m_s
        } else {
            p.set_speed_m_s
        };
        used.push(Datum {
            point: p.index,
            speed_index: p.speed_index,
            speed_m_s: speed,
            kick_m: p.kick_measured,
            bisection: p.bisection,
            outcome: p.outcome,
            amplitude_m: (p.outcome == Outcome::Lco)
                .then_some(p.plunge_amplitude_m)
                .flatten(),
            frequency_hz: (p.outcome == Outcome::Lco)
                .then_some(p.frequency_hz)
                .flatten()
                .filter(|f| f.is_finite() && *f > 0.0),
            stable: false,
        });
    }
    for i in 0..used.len() {
        let d = used[i];
        used[i].stable = d.outcome == Outcome::Lco
            && !used.iter().any(|e| {
                e.speed_index == d.speed_index
                    && e.outcome == Outcome::Lco
                    && (e.kick_m > d.kick_m || e.kick_m == d.kick_m && e.point < d.point)
            });
    }
    let mut boundaries = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let here: Vec<&Datum> = used.iter().filter(|d| d.speed_index == i).collect();
        let kicks = |o: Outcome| {
            let mut k: Vec<f64> = here
                .iter()
                .filter(|d| d.outcome == o)
                .map(|d| d.kick_m)
                .collect();
            k.sort_by(f64::total_cmp);
            k
        };
        let (decays, lcos) = (kicks(Outcome::Decayed), kicks(Outcome::Lco));
        let (lower, upper) = match (r.unstable_bracket_m, decays.last(), lcos.first()) {
            // The table's bracket, when both its ends are points compared.
            (Some(b), _, _) if decays.contains(&b.0) && lcos.contains(&b.1) => (b.0, Some(b.1)),
            (_, Some(&d), None) => (d, None),
            (_, None, Some(&l)) => (0.0, Some(l)),
            _ => continue,
        };
        let mut all: Vec<f64> = here.iter().map(|d| d.kick_m).collect();
        all.sort_by(f64::total_cmp);
        all.dedup();
        boundaries.push(BoundaryDatum {
            speed_index: i,
            speed_m_s: here.iter().map(|d| d.speed_m_s).sum::<f64>() / here.len() as f64,
            lower_m: lower,
            upper_m: upper,
            kicks_m: all,
        });
    }
    Data {
        points: used,
        boundaries,
        unused,
        total: points.len(),
    }
}

/// The model's unstable boundary at one speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModelBoundary {
    /// The boundary, m: the middle of the model's bracket; 0 when every kick down to the
    /// smallest tried reaches an LCO, the largest tried when every kick decays.
    pub boundary_m: f64,
    /// A bracket was found (a decay below an LCO).
    pub found: bool,
}

/// What the model gives on the data: a run per point, a boundary per measured bracket.
#[derive(Debug, Clone, PartialEq)]
pub struct Forward {
    pub runs: Vec<Run>,
    pub boundaries: Vec<ModelBoundary>,
    /// Runs simulated.
    pub run_count: usize,
}

/// The model's run of one point (its speed and kick).
fn run(profile: &Profile, plan: &PredictPlan, u: f64, h0: f64) -> Result<Run, PredictError> {
    predict::run_one(profile, plan, u, h0)
}

/// The model on the data: every point's run and every measured bracket's model boundary, in
/// parallel.
pub fn forward(
    profile: &Profile,
    plan: &PredictPlan,
    data: &Data,
) -> Result<Forward, PredictError> {
    let runs: Vec<Run> = par_map(&data.points, |d| run(profile, plan, d.speed_m_s, d.kick_m))
        .into_iter()
        .collect::<Result<_, _>>()?;
    let bounds: Vec<(ModelBoundary, usize)> = par_map(&data.boundaries, |b| {
        let at: Vec<(f64, Outcome)> = data
            .points
            .iter()
            .zip(&runs)
            .filter(|(d, _)| d.speed_index == b.speed_index)
            .map(|(d, r)| (d.kick_m, r.outcome))
            .collect();
        model_boundary(profile, plan, b, &at)
    })
    .into_iter()
    .collect::<Result<_, _>>()?;
    let run_count = runs.len() + bounds.iter().map(|b| b.1).sum::<usize>();
    Ok(Forward {
        runs,
        boundaries: bounds.into_iter().map(|b| b.0).collect(),
        run_count,
    })
}

/// The model's boundary at a speed of the data from the model's outcomes of the kicks there
/// (`at`), by bisection to [`BOUNDARY_TOL_M`] (one more run below or above the kicks when the
/// model's outcomes there do not bracket it and the measured ones do); with the runs it took.
fn model_boundary(
    profile: &Profile,
    plan: &PredictPlan,
    b: &BoundaryDatum,
    at: &[(f64, Outcome)],
) -> Result<(ModelBoundary, usize), PredictError> {
    let u = b.speed_m_s;
    let mut runs = 0;
    let decayed = at
        .iter()
        .filter(|k| k.1 == Outcome::Decayed)
        .map(|k| k.0)
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
    let lco_above = |d: f64| {
        at.iter()
            .filter(|k| k.1 == Outcome::Lco && k.0 > d)
            .map(|k| k.0)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))))
    };
    let smallest = b.kicks_m.first().copied().unwrap_or(b.lower_m);
    let largest = b.kicks_m.last().copied().unwrap_or(b.lower_m);
    let none = |boundary_m: f64, runs: usize| {
        Ok((
            ModelBoundary {
                boundary_m,
                found: false,
            },
            runs,
        ))
    };
    let (mut d, mut l) = match decayed.map(|d| (d, lco_above(d))) {
        Some((d, Some(l))) => (d, l),
        Some((d, None)) => {
            // No LCO above the model's decays: the boundary is above the largest kick.
            if b.upper_m.is_none() {
                return none(largest, runs);
            }
            let hi = 1.5 * largest;
            runs += 1;
            match run(profile, plan, u, hi) {
                Ok(r) if r.outcome == Outcome::Lco => (d.max(largest), hi),
                _ => return none(hi, runs),
            }
        }
        None => {
            // Every kick reaches an LCO (or diverges): the boundary is below the smallest.
            if b.lower_m == 0.0 {
                return none(0.0, runs);
            }
            let lo = 0.1 * smallest;
            runs += 1;
            if run(profile, plan, u, lo)?.outcome != Outcome::Decayed {
                return none(0.0, runs);
            }
            (lo, lco_above(lo).unwrap_or(smallest))
        }
    };
    while l - d > BOUNDARY_TOL_M {
        let m = 0.5 * (d + l);
        if !(m > d && m < l) {
            break;
        }
        runs += 1;
        match run(profile, plan, u, m)?.outcome {
            Outcome::Decayed => d = m,
            Outcome::Lco => l = m,
            _ => break,
        }
    }
    Ok((
        ModelBoundary {
            boundary_m: 0.5 * (d + l),
            found: true,
        },
        runs,
    ))
}

/// What a residual row stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Row {
    /// The amplitude of point `i` of the data.
    Amplitude(usize),
    /// The frequency of point `i` (an LCO).
    Frequency(usize),
    /// The boundary of bracket `i`.
    Boundary(usize),
}

/// The rows of the residual vector, in order: the amplitude of every stable point (the LCO
/// of the largest kick at its speed), their frequencies, every speed's boundary.
pub fn row_kinds(data: &Data) -> Vec<Row> {
    let stable = || data.points.iter().enumerate().filter(|(_, d)| d.stable);
    let mut rows: Vec<Row> = stable().map(|(i, _)| Row::Amplitude(i)).collect();
    rows.extend(
        stable()
            .filter(|(_, d)| d.frequency_hz.is_some())
            .map(|(i, _)| Row::Frequency(i)),
    );
    rows.extend((0..data.boundaries.len()).map(Row::Boundary));
    rows
}

/// The residuals, mm (see the module documentation), in the order of [`row_kinds`].
pub fn residuals(data: &Data, f: &Forward, alarm_m: f64) -> Vec<f64> {
    row_kinds(data)
        .into_iter()
        .map(|row| match row {
            Row::Amplitude(i) => {
                let (d, r) = (&data.points[i], &f.runs[i]);
                let model = counted_amplitude(r.outcome, r.plunge_amplitude_m, alarm_m);
                let meas = counted_amplitude(d.outcome, d.amplitude_m.unwrap_or(0.0), alarm_m);
                // An LCO the model does not reach costs its whole amplitude (the model's
                // counts as 0, a constant: no slope).
                1e3 * (model - meas)
            }
            Row::Frequency(i) => {
                let (d, r) = (&data.points[i], &f.runs[i]);
                match (d.frequency_hz, r.frequency_hz, r.outcome) {
                    (Some(m), Some(x), Outcome::Lco) if x.is_finite() => {
                        100.0 * (x / m - 1.0) * FREQUENCY_MM_PER_PERCENT
                    }
                    _ => 0.0,
                }
            }
            Row::Boundary(i) => 1e3 * data.boundaries[i].outside_m(f.boundaries[i].boundary_m),
        })
        .map(finite)
        .collect()
}

/// How well a model reproduces the data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Misfit {
    /// RMS of the amplitude misfit over the points, mm (a decay counts as amplitude 0, a
    /// divergence as the plunge alarm limit).
    pub rms_amplitude_mm: f64,
    /// RMS of the amplitude misfit over the LCO points the model also gives as LCOs, mm.
    pub rms_lco_amplitude_mm: f64,
    /// Largest relative amplitude misfit over those points.
    pub max_lco_amplitude_rel: f64,
    /// RMS of the frequency misfit over them, Hz.
    pub rms_frequency_hz: f64,
    /// RMS over the brackets of how far the model's boundary lies outside each, mm.
    pub rms_boundary_mm: f64,
    /// Speeds whose model boundary lies outside what their points say.
    pub boundaries_outside: usize,
    /// Points whose outcome the model gets wrong.
    pub outcomes_wrong: usize,
    /// Points compared.
    pub points: usize,
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        finite((v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
    }
}

/// The misfit of a forward on the data.
pub fn misfit(data: &Data, f: &Forward, alarm_m: f64) -> Misfit {
    let amp: Vec<f64> = data
        .points
        .iter()
        .zip(&f.runs)
        .map(|(d, r)| {
            1e3 * (counted_amplitude(r.outcome, r.plunge_amplitude_m, alarm_m)
                - counted_amplitude(d.outcome, d.amplitude_m.unwrap_or(0.0), alarm_m))
        })
        .collect();
    let mut lco = Vec::new();
    let mut rel: f64 = 0.0;
    let mut freq = Vec::new();
    for (d, run) in data.points.iter().zip(&f.runs) {
        if d.outcome == Outcome::Lco && run.outcome == Outcome::Lco {
            let a = d.amplitude_m.unwrap_or(0.0);
            lco.push(1e3 * (run.plunge_amplitude_m - a));
            if a > 0.0 {
                rel = rel.max(((run.plunge_amplitude_m - a) / a).abs());
            }
            if let (Some(m), Some(x)) = (d.frequency_hz, run.frequency_hz) {
                freq.push(x - m);
            }
        }
    }
    let bnd: Vec<f64> = data
        .boundaries
        .iter()
        .zip(&f.boundaries)
        .map(|(b, m)| 1e3 * b.outside_m(m.boundary_m))
        .collect();
    Misfit {
        rms_amplitude_mm: rms(&amp),
        rms_lco_amplitude_mm: rms(&lco),
        max_lco_amplitude_rel: finite(rel),
        rms_frequency_hz: rms(&freq),
        rms_boundary_mm: rms(&bnd),
        boundaries_outside: data
            .boundaries
            .iter()
            .zip(&f.boundaries)
            .filter(|(b, m)| b.outside_m(m.boundary_m) != 0.0)
            .count(),
        outcomes_wrong: data
            .points
            .iter()
            .zip(&f.runs)
            .filter(|(d, r)| d.outcome != r.outcome)
            .count(),
        points: data.points.len(),
    }
}
