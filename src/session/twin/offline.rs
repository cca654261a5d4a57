//! `flutterlab twin --from REC.mcap`: the [`Twin`] over a recording's samples and events, per
//! segment between the events that restart it.

use super::{Segment, Twin, TwinAlarm, TwinConfig, TwinError};
use crate::model::{AeroKind, AeroModel, ModelConfig, Profile};
use crate::record::{Event, Recording};
use serde::Serialize;

/// The twin's comparison over a whole recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwinReport {
    pub profile: String,
    pub model: String,
    pub config: TwinConfig,
    /// The encoders' quantisation RMS (one count over sqrt 12), m and rad: the noise level a
    /// matched twin's residual comes down to.
    pub noise_h_m: f64,
    pub noise_alpha_rad: f64,
    pub segments: Vec<Segment>,
    /// The largest residual ratio of a compared segment, and its segment's start.
    pub worst_ratio: Option<f64>,
    pub worst_start_s: Option<f64>,
    /// The latched alarm, where the residual stayed beyond the threshold long enough.
    pub alarm: Option<TwinAlarm>,
    /// One line: matched, or where and how the model parts from the recording.
    pub verdict: String,
}

/// The model the recording was made with (its first model event), else section 6.2 with the
/// cam and Coulomb friction.
pub fn recorded_model(rec: &Recording) -> ModelConfig {
    rec.events()
        .iter()
        .find_map(|e| match &e.event {
            Event::ModelChanged { model } => Some(*model),
            _ => None,
        })
        .unwrap_or_else(|| ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)))
}

/// Runs the twin of `profile` over the recording.
pub fn run(
    rec: &Recording,
    profile: &Profile,
    model: ModelConfig,
    cfg: TwinConfig,
) -> Result<TwinReport, TwinError> {
    let info = rec.info();
    if let Some(hz) = info.sample_rate_hz {
        let p = profile.rig.sample_rate_hz;
        if (hz - p).abs() > 1e-3 * p {
            return Err(TwinError::SampleRate {
                recording_hz: hz,
                profile_hz: p,
            });
        }
    }
    let mut twin = Twin::new(profile, model, cfg)?;
    let events = rec.events();
    let mut next = 0;
    let mut last_t = 0.0;
    let mut n = 0u64;
    for s in rec.samples() {
        let s = s.map_err(|e| TwinError::NoSamples(e.to_string()))?;
        while next < events.len() && events[next].t_s <= s.t_s {
            twin.event(events[next].t_s, &events[next].event);
            next += 1;
        }
        twin.sample(&s);
        last_t = s.t_s;
        n += 1;
    }
    if n == 0 {
        return Err(TwinError::NoSamples("none recorded".into()));
    }
    let alarm = twin.status().alarm;
    let segments = twin.finish(last_t);
    let worst = segments
        .iter()
        .filter_map(|s| s.worst.map(|c| (c.residual_ratio, s.start_s)))
        .fold(None::<(f64, f64)>, |acc, x| match acc {
            Some(a) if a.0 >= x.0 => Some(a),
            _ => Some(x),
        });
    let verdict = match (&alarm, worst) {
        (Some(a), _) => a.message.clone(),
        (None, Some((r, t))) if r > cfg.alarm_ratio => format!(
            "the model parts from the recording in the segment from {t:.2} s (plunge residual \
             {:.0} % of the motion), but not for {} cycles running: no alarm",
            r * 100.0,
            cfg.alarm_cycles
        ),
        (None, Some((r, _))) => format!(
            "the model matches the recording: the largest plunge residual is {:.1} % of the \
             motion (the alarm is at {:.0} %)",
            r * 100.0,
            cfg.alarm_ratio * 100.0
        ),
        (None, None) => "no segment long enough to compare".to_string(),
    };
    Ok(TwinReport {
        profile: profile.name.clone(),
        model: model.aero.label(),
        config: cfg,
        noise_h_m: profile.sensors.plunge_encoder_m_per_count / 12f64.sqrt(),
        noise_alpha_rad: profile.sensors.pitch_encoder_rad_per_count / 12f64.sqrt(),
        segments,
        worst_ratio: worst.map(|w| w.0),
        worst_start_s: worst.map(|w| w.1),
        alarm,
        verdict,
    })
}
