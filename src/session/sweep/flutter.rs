//! The flutter speed estimated from the subcritical decays, and the model's prediction beside the points.

use super::*;

/// The flutter prediction of the decays of one kick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KickPrediction {
    /// The kick (planned), the amplitude the prediction holds for.
    pub kick: Kick,
    pub prediction: FlutterPrediction,
}

impl KickPrediction {
    /// The preferred extrapolation: the flutter margin when it gives a speed, else the damping
    /// extrapolation.
    pub fn primary(&self) -> &margin::Extrapolation {
        let p = &self.prediction;
        if p.margin.flutter_speed_m_s.is_some() || p.damping.flutter_speed_m_s.is_none() {
            &p.margin
        } else {
            &p.damping
        }
    }
}

/// The flutter prediction from the points, per kick, compared with the p-method's speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlutterEstimate {
    /// The prediction shown first (see [`FlutterEstimate::primary`]): of the kick in `kick`.
    pub prediction: FlutterPrediction,
    /// Its kick; none without decays below onset.
    pub kick: Option<Kick>,
    /// Every kick's prediction, by axis and size.
    pub by_kick: Vec<KickPrediction>,
    /// The p-method's flutter speed of the profile's linearised model, m/s.
    pub p_method_m_s: Option<f64>,
}

impl FlutterEstimate {
    /// The preferred extrapolation of the kick shown first: the flutter margin when it gives a
    /// speed, else the damping extrapolation.
    pub fn primary(&self) -> &margin::Extrapolation {
        let p = &self.prediction;
        if p.margin.flutter_speed_m_s.is_some() || p.damping.flutter_speed_m_s.is_none() {
            &p.margin
        } else {
            &p.damping
        }
    }

    /// What the primary extrapolation says, for a screen: `margin 10.84 m/s [10.70, 10.98]
    /// from 4 speeds, 12.00 mm kicks`, or its refusal.
    pub fn summary(&self) -> String {
        let p = self.primary();
        let method = match p.method {
            margin::Method::FlutterMargin => "margin",
            margin::Method::DampingExtrapolation => "damping",
        };
        let kick = self
            .kick
            .map_or(String::new(), |k| format!(", {} kicks", k.label()));
        match p.flutter_speed_m_s {
            Some(u) => {
                let iv = p
                    .interval_m_s
                    .map_or(String::new(), |(a, b)| format!(" [{a:.2}, {b:.2}]"));
                format!("{method} {u:.2} m/s{iv} from {} speeds{kick}", p.speeds)
            }
            None => format!(
                "{}{kick}",
                p.note.clone().unwrap_or_else(|| "no prediction".into())
            ),
        }
    }

    /// `{method, flutter_speed_m_s, interval_m_s, kick, p_method_m_s, points, speeds, note,
    /// flutter_margin, damping_extrapolation, by_kick}`.
    pub fn to_json(&self) -> Value {
        let p = self.primary();
        json!({
            "method": p.method.name(),
            "flutter_speed_m_s": p.flutter_speed_m_s,
            "interval_m_s": p.interval_m_s.map(|(a, b)| [a, b]),
            "kick": self.kick,
            "p_method_m_s": self.p_method_m_s,
            "points": p.points,
            "speeds": p.speeds,
            "note": p.note,
            "flutter_margin": self.prediction.margin,
            "damping_extrapolation": self.prediction.damping,
            "by_kick": self.by_kick,
        })
    }
}

/// The flutter prediction from the points: one per kick (see [`subcritical_kicks`]); shown
/// first a kick with a predicted speed, from the most speeds, then the largest kick.
pub fn flutter_estimate(points: &[Point], rho: f64, p_method_m_s: Option<f64>) -> FlutterEstimate {
    let by_kick: Vec<KickPrediction> = subcritical_kicks(points)
        .into_iter()
        .map(|kick| KickPrediction {
            kick,
            prediction: margin::predict_flutter(&subcritical(points, kick), rho),
        })
        .collect();
    let first = by_kick.iter().max_by(|a, b| {
        let key =
            |k: &KickPrediction| (k.primary().flutter_speed_m_s.is_some(), k.primary().speeds);
        key(a)
            .cmp(&key(b))
            .then(a.kick.size.total_cmp(&b.kick.size))
    });
    FlutterEstimate {
        prediction: first
            .map(|k| k.prediction.clone())
            .unwrap_or_else(|| margin::predict_flutter(&[], rho)),
        kick: first.map(|k| k.kick),
        by_kick: by_kick.clone(),
        p_method_m_s,
    }
}

/// The model's prediction beside the measurement: the bifurcation diagram of the profile's model
/// for the plan's speeds and its band from the profile's `[uncertainty]` ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelPrediction {
    pub prediction: Prediction,
    pub envelope: Option<predict::Envelope>,
}

/// The model's prediction for the plan's speeds, from its plunge kicks (or predict's default
/// starts), with its band from the profile's `[uncertainty]`.
pub fn model_prediction(
    profile: &Profile,
    model: crate::model::ModelConfig,
    plan: &SweepPlan,
) -> Result<ModelPrediction, predict::PredictError> {
    let pp = prediction_plan(model, plan);
    let (nominal, bands) = rayon::join(
        || predict::predict(profile, &pp),
        || predict::predict_bands(profile, &pp),
    );
    let nominal = nominal?;
    let envelope = bands.ok().map(|b| predict::envelope(&nominal, &b));
    Ok(ModelPrediction {
        prediction: nominal,
        envelope,
    })
}

/// What the model's prediction beside a sweep runs: the plan's speeds, from its plunge kicks
/// (or predict's default starts).
pub fn prediction_plan(model: crate::model::ModelConfig, plan: &SweepPlan) -> predict::PredictPlan {
    let mut starts: Vec<f64> = plan
        .kicks
        .iter()
        .filter(|k| k.axis == crate::model::Axis::Plunge)
        .map(|k| k.size)
        .collect();
    if starts.is_empty() {
        // `flutterlab predict`'s default starts (0.0025:0.03:0.0025 m).
        starts = (0..12)
            .map(|i| ((0.0025 + i as f64 * 0.0025) * 1e9).round() / 1e9)
            .collect();
    }
    starts.sort_by(f64::total_cmp);
    starts.dedup();
    predict::PredictPlan::new(model, plan.speeds_m_s.clone(), starts)
}

/// The model's prediction alone (no band), as [`model_prediction`] draws it: an updated
/// profile's beside the prior's.
pub fn nominal_prediction(
    profile: &Profile,
    model: crate::model::ModelConfig,
    plan: &SweepPlan,
) -> Result<Prediction, predict::PredictError> {
    predict::predict(profile, &prediction_plan(model, plan))
}

/// The p-method's flutter speed of the profile's linearised model.
pub fn p_method(profile: &Profile, aero: crate::model::AeroModel) -> Option<f64> {
    crate::model::flutter::analyze(
        profile,
        aero,
        &crate::model::flutter::default_range(profile),
    )
    .ok()?
    .flutter
    .map(|f| f.flutter_speed)
}
