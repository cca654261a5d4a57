//! The armed controller's record: the `/control` topic (schema [`super::schema::PROCEDURE_SCHEMA`],
//! like the procedures' topics), written by `session::arming` through the acquisition.
//!
//! One message per arm request, refusal, arming, disarm (with its cause and reason) and
//! centring, and the commands sent in blocks ([`ControlRecord::Commands`], every sample's
//! command while the flap is driven: armed, checking or returning to centre). Each message is
//! a JSON object with `t_s` (the sample time it was written at) and `kind`.

use serde::{Deserialize, Serialize};

/// The armed controller's topic.
pub const CONTROL_TOPIC: &str = "/control";

/// One precondition of arming, as checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreconditionRecord {
    pub name: String,
    pub ok: bool,
    pub detail: String,
}

/// A message of the `/control` topic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControlRecord {
    /// A controller was loaded (its law, its limits, the file it came from).
    Loaded {
        law: String,
        file: String,
        deflection_rad: f64,
        rate_rad_s: f64,
    },
    /// The operator asked to arm: the preconditions as they were.
    ArmRequested {
        preconditions: Vec<PreconditionRecord>,
    },
    /// Arming refused or the flap check failed, and why.
    ArmRefused { reason: String },
    /// The flap check passed: the law drives the flap from now on.
    Armed,
    /// The loop was disarmed: `cause` a short code (`operator`, `link_lost`, `link_stale`,
    /// `saturation`, `motion`, `growing_oscillation`, `deadline_misses`), `reason` the text.
    Disarm { cause: String, reason: String },
    /// The flap is back at centre after a disarm (the last command 0).
    Centred,
    /// The commands sent, one per sample: sample times, the command (rad), the law's demand
    /// (rad; `null` where it gave none or the law was not driving), and whether a limit held
    /// the command.
    Commands {
        sample_t_s: Vec<f64>,
        flap_rad: Vec<f64>,
        demand_rad: Vec<Option<f64>>,
        saturated: Vec<bool>,
    },
}

impl ControlRecord {
    /// The message as the recorder writes it (a JSON object with `kind`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self)
            .unwrap_or_else(|e| serde_json::json!({"kind": "unwritable", "reason": e.to_string()}))
    }
}

/// A `/control` message read back with its sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedControl {
    pub t_s: f64,
    pub record: ControlRecord,
}

/// Why a `/control` message could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("/control message {index}: {reason}")]
pub struct ControlReadError {
    pub index: usize,
    pub reason: String,
}

/// The `/control` messages of a recording ([`super::Recording::procedure`]`(CONTROL_TOPIC)`),
/// typed, in order.
pub fn read(messages: &[serde_json::Value]) -> Result<Vec<TimedControl>, ControlReadError> {
    messages
        .iter()
        .enumerate()
        .map(|(index, m)| {
            let t_s = m
                .get("t_s")
                .and_then(serde_json::Value::as_f64)
                .ok_or_else(|| ControlReadError {
                    index,
                    reason: "no t_s".into(),
                })?;
            let record = serde_json::from_value(m.clone()).map_err(|e| ControlReadError {
                index,
                reason: e.to_string(),
            })?;
            Ok(TimedControl { t_s, record })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_disarm_reads_back_with_its_cause_and_time() {
        let mut m = ControlRecord::Disarm {
            cause: "saturation".into(),
            reason: "saturated for 0.50 s".into(),
        }
        .to_json();
        m.as_object_mut()
            .unwrap()
            .insert("t_s".into(), serde_json::json!(2.5));
        let back = read(&[m]).unwrap();
        assert_eq!(back[0].t_s, 2.5);
        assert!(
            matches!(&back[0].record, ControlRecord::Disarm { cause, .. } if cause == "saturation")
        );
        let bad = serde_json::json!({"t_s": 1.0, "kind": "nonsense"});
        let e = read(&[bad]).unwrap_err();
        assert_eq!(e.index, 0);
    }
}
