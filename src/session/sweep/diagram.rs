//! The bifurcation diagram: the points and the model's branches, for the console and the figure.

use super::*;

/// A point as the diagram draws it: at its kick (start) with the marker of its outcome; an
/// LCO also at its amplitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiagramPoint {
    pub speed_m_s: f64,
    /// The kick, m (plunge kicks) or rad (pitch).
    pub start: f64,
    pub axis: Axis,
    pub outcome: Outcome,
    pub semi_stable: bool,
    pub bisection: bool,
    /// LCO plunge amplitude, m, and pitch amplitude, rad.
    pub plunge_amplitude_m: Option<f64>,
    pub pitch_amplitude_rad: Option<f64>,
}

/// What the sweep's diagram shows (plunge amplitude against speed, pitch on a second one): the
/// points, the measured boundaries, the model's prediction and its band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diagram {
    pub points: Vec<DiagramPoint>,
    /// Stable boundary: (speed, plunge amplitude m, pitch amplitude rad) per speed with an LCO.
    pub stable: Vec<(f64, f64, f64)>,
    /// Unstable boundary: (speed, boundary m) per speed with a bracket, in plunge.
    pub unstable: Vec<(f64, f64)>,
    /// The prediction: stable (speed, m, rad) and unstable (speed, m) lines, and the band per
    /// speed (speed, lowest and highest stable amplitude m; lowest and highest boundary m).
    pub predicted_stable: Vec<(f64, f64, f64)>,
    pub predicted_unstable: Vec<(f64, f64)>,
    pub band_stable: Vec<(f64, f64, f64)>,
    pub band_unstable: Vec<(f64, f64, f64)>,
    pub predicted_onset_m_s: Option<f64>,
    pub onset_band_m_s: Option<(f64, f64)>,
    /// The updated model's prediction (the console's `u`: the model updated from the sweep's
    /// points), beside the prior's: stable (speed, m, rad) and unstable (speed, m) lines.
    #[serde(default)]
    pub updated_stable: Vec<(f64, f64, f64)>,
    #[serde(default)]
    pub updated_unstable: Vec<(f64, f64)>,
    /// The point being run, if any: (speed, kick).
    pub current: Option<(f64, Kick)>,
}

impl Diagram {
    pub fn new(
        points: &[Point],
        rows: &[SpeedRow],
        model: Option<&ModelPrediction>,
        current: Option<(f64, Kick)>,
    ) -> Diagram {
        let mut d = Diagram {
            points: points
                .iter()
                .map(|p| DiagramPoint {
                    speed_m_s: p.speed_m_s,
                    start: p.kick_measured,
                    axis: p.kick_axis,
                    outcome: p.outcome,
                    semi_stable: p.semi_stable.is_some(),
                    bisection: p.bisection,
                    plunge_amplitude_m: p.plunge_amplitude_m,
                    pitch_amplitude_rad: p.pitch_amplitude_rad,
                })
                .collect(),
            stable: rows
                .iter()
                .filter_map(|r| {
                    Some((
                        r.measured_speed_m_s.unwrap_or(r.speed_m_s),
                        r.stable_amplitude_m?,
                        r.stable_pitch_amplitude_rad.unwrap_or(f64::NAN),
                    ))
                })
                .collect(),
            unstable: rows
                .iter()
                .filter_map(|r| {
                    Some((
                        r.measured_speed_m_s.unwrap_or(r.speed_m_s),
                        r.unstable_boundary_m?,
                    ))
                })
                .collect(),
            predicted_stable: Vec::new(),
            predicted_unstable: Vec::new(),
            band_stable: Vec::new(),
            band_unstable: Vec::new(),
            predicted_onset_m_s: None,
            onset_band_m_s: None,
            updated_stable: Vec::new(),
            updated_unstable: Vec::new(),
            current,
        };
        d.stable.sort_by(|a, b| a.0.total_cmp(&b.0));
        d.unstable.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(m) = model {
            (d.predicted_stable, d.predicted_unstable) = lines(&m.prediction);
            d.predicted_onset_m_s = m.prediction.onset_speed_m_s;
            if let Some(e) = &m.envelope {
                let mut es = e.speeds.clone();
                es.sort_by(|a, b| a.speed_m_s.total_cmp(&b.speed_m_s));
                d.band_stable = es
                    .iter()
                    .filter_map(|s| s.stable_amplitude_m.map(|(lo, hi)| (s.speed_m_s, lo, hi)))
                    .collect();
                d.band_unstable = es
                    .iter()
                    .filter_map(|s| s.unstable_boundary_m.map(|(lo, hi)| (s.speed_m_s, lo, hi)))
                    .collect();
                d.onset_band_m_s = e.onset_speed_m_s;
            }
        }
        d
    }

    /// The updated model's prediction drawn beside the prior's.
    pub fn set_updated(&mut self, p: &Prediction) {
        (self.updated_stable, self.updated_unstable) = lines(p);
    }

    /// The plunge diagram as an SVG document (see [`svg`]).
    pub fn to_svg(&self, title: &str) -> String {
        svg(self, title)
    }
}

/// A prediction's stable (speed, m, rad) and unstable (speed, m) lines, by speed.
type Lines = (Vec<(f64, f64, f64)>, Vec<(f64, f64)>);

fn lines(p: &Prediction) -> Lines {
    let mut sp: Vec<_> = p.speeds.clone();
    sp.sort_by(|a, b| a.speed_m_s.total_cmp(&b.speed_m_s));
    let stable = sp
        .iter()
        .filter_map(|s| {
            Some((
                s.speed_m_s,
                s.stable_amplitude_m?,
                s.stable_pitch_amplitude_rad.unwrap_or(f64::NAN),
            ))
        })
        .collect();
    let unstable = sp
        .iter()
        .filter_map(|s| Some((s.speed_m_s, s.unstable_boundary_m?)))
        .collect();
    (stable, unstable)
}
