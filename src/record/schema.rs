//! Topics, their JSON Schemas and the JSON bodies of the messages.

use crate::sim::{Calibration, Channel, N_CHANNELS};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// Every sample: counts and engineering values of all channels.
pub const SAMPLES_TOPIC: &str = "/samples";
/// Console events ([`super::Event`]).
pub const EVENTS_TOPIC: &str = "/events";
/// The profile in use when the recording started.
pub const PROFILE_TOPIC: &str = "/profile";
/// Analysis reports (LCO analysis, about once a second).
pub const ANALYSIS_TOPIC: &str = "/analysis";

/// Schema names (MCAP `Schema.name`).
pub const SAMPLE_SCHEMA: &str = "flutterlab.Sample";
pub const EVENT_SCHEMA: &str = "flutterlab.Event";
pub const PROFILE_SCHEMA: &str = "flutterlab.Profile";
pub const ANALYSIS_SCHEMA: &str = "flutterlab.Analysis";

pub const JSON_SCHEMA_DRAFT: &str = "http://json-schema.org/draft-07/schema#";

/// Body of a `/samples` message (borrowed for writing).
#[derive(Serialize)]
pub struct SampleOut<'a> {
    pub t_s: f64,
    pub counts: &'a [i32; N_CHANNELS],
    pub values: &'a [f64; N_CHANNELS],
}

/// Body of a `/samples` message (owned, for reading).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleIn {
    pub t_s: f64,
    pub counts: [i32; N_CHANNELS],
    pub values: [f64; N_CHANNELS],
}

/// Body of an `/analysis` message.
#[derive(Serialize)]
pub struct AnalysisOut<'a, T: Serialize> {
    pub t_s: f64,
    pub report: &'a T,
}

fn channel_list() -> String {
    Channel::ALL
        .iter()
        .map(|c| format!("{} [{}]", c.name(), c.unit()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// JSON Schema of `/samples`.
pub fn sample_schema() -> Value {
    json!({
        "$schema": JSON_SCHEMA_DRAFT,
        "title": SAMPLE_SCHEMA,
        "description": format!(
            "One rig sample: raw counts and engineering values (value = offset + scale * counts, \
             calibration in /profile) of every channel, in this order: {}.", channel_list()),
        "type": "object",
        "properties": {
            "t_s": { "type": "number", "description": "Sample time since the start of acquisition, s" },
            "counts": {
                "type": "array",
                "description": format!("Raw counts, channels in order: {}", channel_list()),
                "items": { "type": "integer", "minimum": i32::MIN, "maximum": i32::MAX },
                "minItems": N_CHANNELS,
                "maxItems": N_CHANNELS
            },
            "values": {
                "type": "array",
                "description": format!("Engineering values, channels in order: {}", channel_list()),
                "items": { "type": "number" },
                "minItems": N_CHANNELS,
                "maxItems": N_CHANNELS
            }
        },
        "required": ["t_s", "counts", "values"],
        "additionalProperties": false
    })
}

fn axis_schema() -> Value {
    json!({ "type": "string", "enum": ["plunge", "pitch"] })
}

fn event_kind(kind: &str, description: &str, fields: Value, required: &[&str]) -> Value {
    let mut properties = serde_json::Map::new();
    properties.insert(
        "t_s".into(),
        json!({ "type": "number", "description": "Sample time of the event, s" }),
    );
    properties.insert("kind".into(), json!({ "const": kind }));
    if let Value::Object(f) = fields {
        properties.extend(f);
    }
    let mut req = vec!["t_s".to_string(), "kind".to_string()];
    req.extend(required.iter().map(|s| s.to_string()));
    json!({
        "description": description,
        "type": "object",
        "properties": properties,
        "required": req,
        "additionalProperties": false
    })
}

/// JSON Schema of `/events`.
pub fn event_schema() -> Value {
    let text = json!({ "type": "string" });
    json!({
        "$schema": JSON_SCHEMA_DRAFT,
        "title": EVENT_SCHEMA,
        "description": "A console event with its sample time; `kind` tells which.",
        "type": "object",
        "properties": {
            "t_s": { "type": "number", "description": "Sample time of the event, s" },
            "kind": { "type": "string", "enum": [
                "speed_set", "kick", "lock", "marker", "alarm", "model_changed", "gap", "note",
                "link_lost", "reconnected", "gust", "command"] }
        },
        "required": ["t_s", "kind"],
        "oneOf": [
            event_kind("speed_set", "Tunnel speed set point changed",
                json!({ "u_m_s": { "type": "number", "description": "Speed, m/s" } }), &["u_m_s"]),
            event_kind("kick", "Wing displaced and released",
                json!({ "axis": axis_schema(),
                        "size": { "type": "number", "description": "Displacement: m (plunge) or rad (pitch)" } }),
                &["axis", "size"]),
            event_kind("lock", "Axis lock engaged or released",
                json!({ "axis": axis_schema(), "locked": { "type": "boolean" } }), &["axis", "locked"]),
            event_kind("marker", "Operator's marker",
                json!({ "note": text }), &["note"]),
            event_kind("alarm", "Alarm raised by the console",
                json!({ "message": text }), &["message"]),
            event_kind("model_changed", "Simulated model changed",
                json!({ "model": { "type": "object", "description": "Aerodynamic model, pitch stiffness and plunge damping laws",
                                   "properties": { "aero": { "type": "object" }, "stiffness": text, "damping": text },
                                   "required": ["aero", "stiffness", "damping"] } }),
                &["model"]),
            event_kind("gap", "Samples lost",
                json!({ "lost_samples": { "type": "integer", "minimum": 0 }, "reason": text }),
                &["lost_samples", "reason"]),
            event_kind("note", "Free-text note about the recording", json!({ "text": text }), &["text"]),
            event_kind("link_lost", "Rig link lost", json!({ "reason": text }), &["reason"]),
            event_kind("reconnected", "Rig link back", json!({}), &[]),
            event_kind("gust", "Gust vane angle set",
                json!({ "gust_rad": { "type": "number", "description": "Gust angle, rad" } }), &["gust_rad"]),
            event_kind("command", "Other operator command", json!({ "text": text }), &["text"])
        ]
    })
}

/// JSON Schema of `/profile`.
pub fn profile_schema() -> Value {
    let per_channel = |d: &str| {
        json!({ "type": "array", "items": { "type": "number" }, "minItems": N_CHANNELS,
                "maxItems": N_CHANNELS, "description": d })
    };
    json!({
        "$schema": JSON_SCHEMA_DRAFT,
        "title": PROFILE_SCHEMA,
        "description": "The parameter profile in use when the recording started, the data source and the time base.",
        "type": "object",
        "properties": {
            "t_s": { "type": "number", "description": "Sample time of the first message of the recording, s" },
            "name": { "type": "string", "description": "Profile name" },
            "source": { "type": "string", "description": "Where the samples come from (sim, rig port)" },
            "flutterlab_version": { "type": "string" },
            "time_zero_unix_ns": { "type": "integer", "minimum": 0,
                "description": "Wall-clock time of sample time zero, ns since the Unix epoch; log_time = time_zero_unix_ns + t_s * 1e9" },
            "sample_rate_hz": { "type": "number", "description": "Nominal sample rate, Hz" },
            "channels": { "type": "array", "items": { "type": "object",
                "properties": { "name": { "type": "string" }, "unit": { "type": "string" } },
                "required": ["name", "unit"] } },
            "calibration": { "type": "object", "description": "value = offset + scale * counts, per channel",
                "properties": { "scale": per_channel("Scale, unit per count"), "offset": per_channel("Offset, unit") },
                "required": ["scale", "offset"], "additionalProperties": false },
            "toml": { "type": "string", "description": "The profile as TOML" },
            "profile": { "type": "object", "description": "The profile as JSON (same content as `toml`)" }
        },
        "required": ["t_s", "name", "source", "flutterlab_version", "time_zero_unix_ns",
                     "sample_rate_hz", "channels", "calibration", "toml", "profile"],
        "additionalProperties": false
    })
}

/// JSON Schema of `/analysis`.
pub fn analysis_schema() -> Value {
    json!({
        "$schema": JSON_SCHEMA_DRAFT,
        "title": ANALYSIS_SCHEMA,
        "description": "A report of the live analysis (LCO analysis: response state, amplitudes, frequency, damping).",
        "type": "object",
        "properties": {
            "t_s": { "type": "number", "description": "Sample time of the report, s" },
            "report": { "description": "The analysis report (e.g. flutterlab's LcoReport)" }
        },
        "required": ["t_s", "report"],
        "additionalProperties": false
    })
}

/// A channel's name and unit, as stored in `/profile`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelName {
    pub name: String,
    pub unit: String,
}

/// Body of the `/profile` message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileBody {
    pub t_s: f64,
    pub name: String,
    pub source: String,
    pub flutterlab_version: String,
    pub time_zero_unix_ns: u64,
    pub sample_rate_hz: f64,
    pub channels: Vec<ChannelName>,
    pub calibration: Calibration,
    pub toml: String,
    pub profile: Value,
}

pub fn channel_names() -> Vec<ChannelName> {
    Channel::ALL
        .iter()
        .map(|c| ChannelName {
            name: c.name().to_string(),
            unit: c.unit().to_string(),
        })
        .collect()
}
