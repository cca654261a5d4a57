//! Topics, their JSON Schemas and the JSON bodies of the messages.

use crate::sim::channels::N_CHANNELS_BEFORE_FLAP;
use crate::sim::{Calibration, Channel, N_CHANNELS};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// Every sample: counts and engineering values of all channels, in blocks of consecutive
/// samples (see [`SampleBlockOut`]).
pub const SAMPLES_TOPIC: &str = "/samples";
/// Console events ([`super::Event`]).
pub const EVENTS_TOPIC: &str = "/events";
/// The profile in use when the recording started.
pub const PROFILE_TOPIC: &str = "/profile";
/// Analysis reports (LCO analysis, about once a second).
pub const ANALYSIS_TOPIC: &str = "/analysis";

/// Schema names (MCAP `Schema.name`).
///
/// `/samples` in blocks of consecutive samples, columns per channel (written since 0.1).
pub const SAMPLE_BLOCK_SCHEMA: &str = "flutterlab.SampleBlock";
/// `/samples` one sample per message (recordings of earlier builds; still read).
pub const SAMPLE_SCHEMA: &str = "flutterlab.Sample";
/// Schema of `/samples` in ROS 2 CDR, one sample a message (the default): a `ros2msg` schema
/// that Foxglove and PlotJuggler decode natively, so their plots show every sample.
pub const SAMPLE_CDR_SCHEMA: &str = "flutterlab_msgs/msg/Sample";

pub const EVENT_SCHEMA: &str = "flutterlab.Event";
pub const PROFILE_SCHEMA: &str = "flutterlab.Profile";
pub const ANALYSIS_SCHEMA: &str = "flutterlab.Analysis";
/// Schema of a procedure's messages (`/identify`, `/sweep`).
pub const PROCEDURE_SCHEMA: &str = "flutterlab.Procedure";
/// The wind-off identification's steps, holds, releases and results.
pub const IDENTIFY_TOPIC: &str = "/identify";
/// The bifurcation sweep's plan, points, boundaries and predictions (`session::sweep`).
pub const SWEEP_TOPIC: &str = "/sweep";
/// The gust response sweep's plan, points and fitted transfer function
/// (`session::gust_sweep`).
pub const GUST_SWEEP_TOPIC: &str = "/gust_sweep";

/// Name of the MCAP metadata record holding a copy of the `/profile` message (key
/// [`PROFILE_METADATA_KEY`], the message's JSON), written when a recording finishes: outside
/// the first chunk, so a damaged first chunk does not take the profile with it.
pub const PROFILE_METADATA: &str = "flutterlab.profile";
pub const PROFILE_METADATA_KEY: &str = "profile";

pub const JSON_SCHEMA_DRAFT: &str = "http://json-schema.org/draft-07/schema#";

/// Body of a legacy one-sample `/samples` message ([`SAMPLE_SCHEMA`], read only).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleIn {
    pub t_s: f64,
    /// [`N_CHANNELS`] counts, or [`N_CHANNELS_BEFORE_FLAP`] in a recording made before the
    /// flap channel (see [`crate::sim::channels::pad_channels`]).
    pub counts: Vec<i32>,
    /// Absent when the values are exactly the calibration's (see `RecordOptions`).
    #[serde(default)]
    pub values: Option<Vec<f64>>,
}

/// One column per channel, serialised as a JSON object keyed by channel name
/// ([`Channel::name`]), in [`Channel::ALL`] order.
pub struct Columns<'a, T>(pub &'a [Vec<T>; N_CHANNELS]);

impl<T: Serialize> Serialize for Columns<'_, T> {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = ser.serialize_map(Some(N_CHANNELS))?;
        for (ch, col) in Channel::ALL.iter().zip(self.0) {
            m.serialize_entry(ch.name(), col)?;
        }
        m.end()
    }
}

/// Body of a `/samples` message ([`SAMPLE_BLOCK_SCHEMA`], borrowed for writing): consecutive
/// samples as columns, `t_s[k]`, `counts[channel][k]` and `values[channel][k]` being sample
/// `k` of the block. Columns compress far better than one object per sample (an hour at
/// 1 kHz: about 125 MB in blocks of 50 against 215 MB one sample a message).
#[derive(Serialize)]
pub struct SampleBlockOut<'a> {
    pub t_s: &'a [f64],
    pub counts: Columns<'a, i32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Columns<'a, f64>>,
}

/// Channel columns as read (field names are [`Channel::name`]).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnsIn<T> {
    plunge: Vec<T>,
    pitch: Vec<T>,
    balance_fy: Vec<T>,
    balance_tz: Vec<T>,
    accel_h: Vec<T>,
    accel_a: Vec<T>,
    pitot: Vec<T>,
    sniffer: Vec<T>,
    /// Absent in a recording made before the flap channel.
    #[serde(default)]
    flap: Option<Vec<T>>,
}

impl<T: Clone + Default> ColumnsIn<T> {
    /// The columns in [`Channel::ALL`] order; a missing flap column is zeros (one per entry of
    /// the plunge column).
    pub fn into_array(self) -> [Vec<T>; N_CHANNELS] {
        let flap = self
            .flap
            .unwrap_or_else(|| vec![T::default(); self.plunge.len()]);
        [
            self.plunge,
            self.pitch,
            self.balance_fy,
            self.balance_tz,
            self.accel_h,
            self.accel_a,
            self.pitot,
            self.sniffer,
            flap,
        ]
    }
}

/// Body of a `/samples` block message (owned, for reading).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleBlockIn {
    pub t_s: Vec<f64>,
    pub counts: ColumnsIn<i32>,
    /// Absent when every value is exactly the calibration's (`RecordOptions`).
    #[serde(default)]
    pub values: Option<ColumnsIn<f64>>,
}

/// Decimal places to which a derived value of a channel with this scale (unit per count) is
/// written: the first decimal place finer than a hundredth of a count, so the rounding moves
/// a value by at most 1/200 of a count (and the counts, written exactly beside it, say which
/// count it was). `None` (full precision) for a scale that is not positive and finite.
pub fn value_decimals(scale: f64) -> Option<i32> {
    (scale > 0.0 && scale.is_finite()).then(|| ((2.0 - scale.log10()).ceil() as i32).clamp(0, 17))
}

/// `v` rounded to `decimals` places: the nearest double to that decimal, which Rust (and JSON
/// writers generally) print with at most `decimals` places.
pub fn round_value(v: f64, decimals: i32) -> f64 {
    let p = 10f64.powi(decimals);
    let scaled = v * p;
    if scaled.abs() < 4.5e15 {
        scaled.round() / p
    } else {
        v
    }
}

/// Whether a value read from a file is `derived` (the calibration's value of its count)
/// written with [`round_value`] to `decimals` places.
pub fn is_rounded_value(read: f64, derived: f64, decimals: Option<i32>) -> bool {
    if read.to_bits() == derived.to_bits() {
        return true;
    }
    match decimals {
        Some(d) => read.to_bits() == round_value(derived, d).to_bits(),
        None => false,
    }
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

/// JSON Schema of `/samples` (blocks, [`SAMPLE_BLOCK_SCHEMA`]).
pub fn sample_schema() -> Value {
    let columns = |item: Value, what: &str| {
        let mut props = serde_json::Map::new();
        for ch in Channel::ALL {
            props.insert(
                ch.name().to_string(),
                json!({ "type": "array", "items": item.clone(),
                        "description": format!("{} of {}, {}", what, ch.name(), ch.unit()) }),
            );
        }
        json!({ "type": "object", "properties": props,
                "required": Channel::ALL.iter().map(|c| c.name()).collect::<Vec<_>>(),
                "additionalProperties": false })
    };
    let mut counts = columns(
        json!({ "type": "integer", "minimum": i32::MIN, "maximum": i32::MAX }),
        "Raw counts",
    );
    counts["description"] =
        json!("Raw counts, one column per channel, sample k of the block at index k");
    let mut values = columns(json!({ "type": "number" }), "Engineering values");
    values["description"] = json!(
        "Engineering values, one column per channel: offset + scale * counts (calibration in \
         /profile), rounded to the first decimal place finer than a hundredth of a count. \
         Absent when the recording was made with omit_derived_values (then computed from \
         the counts)."
    );
    json!({
        "$schema": JSON_SCHEMA_DRAFT,
        "title": SAMPLE_BLOCK_SCHEMA,
        "description": format!(
            "Consecutive rig samples as columns: t_s[k], counts.<channel>[k] and \
             values.<channel>[k] are sample k of the block; every column has as many entries \
             as t_s. The message's log_time is that of its first sample. Channels: {}.",
            channel_list()),
        "type": "object",
        "properties": {
            "t_s": { "type": "array", "items": { "type": "number" }, "minItems": 1,
                     "description": "Sample times since the start of acquisition, s" },
            "counts": counts,
            "values": values
        },
        "required": ["t_s", "counts"],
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
                "speed_set", "kick", "lock", "hold", "release", "marker", "alarm", "model_changed", "gap", "note",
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
            event_kind("hold", "The operator's hand took an axis to a target to hold it",
                json!({ "axis": axis_schema(),
                        "target": { "type": "number", "description": "Target: m (plunge) or rad (pitch)" } }),
                &["axis", "target"]),
            event_kind("release", "The operator's hand let go of the wing", json!({}), &[]),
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

/// JSON Schema of a procedure's messages: each has its sample time and a `kind`; the rest
/// depends on the kind (documented with the procedure, e.g. `session::identify`).
pub fn procedure_schema() -> Value {
    json!({
        "$schema": JSON_SCHEMA_DRAFT,
        "title": PROCEDURE_SCHEMA,
        "description": "A procedure's step, check or result; `kind` tells which.",
        "type": "object",
        "properties": {
            "t_s": { "type": "number", "description": "Sample time, s" },
            "kind": { "type": "string" }
        },
        "required": ["t_s", "kind"]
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

/// `/samples` channel metadata keys holding the calibration (JSON arrays, channel order).
pub const CALIBRATION_SCALE_KEY: &str = "calibration.scale";
pub const CALIBRATION_OFFSET_KEY: &str = "calibration.offset";

/// Bytes of one CDR sample message: the 4-byte encapsulation header, the sample time in ns
/// (int64) and one float32 per channel.
pub const SAMPLE_CDR_LEN: usize = 4 + 8 + 4 * N_CHANNELS;
/// Bytes of one CDR sample message in a recording made before the flap channel (its flap
/// value reads 0).
pub const SAMPLE_CDR_LEN_BEFORE_FLAP: usize = 4 + 8 + 4 * N_CHANNELS_BEFORE_FLAP;

/// The `ros2msg` definition of [`SAMPLE_CDR_SCHEMA`]: the sample time and one field per
/// channel, its engineering unit in its name.
///
/// The raw counts are not stored beside the values: every value is `offset + scale * count`
/// with the calibration in `/profile`, and float32 holds it to better than 1/100 of a count
/// on every channel, so the reader recovers each count exactly (and the value bit-exact). Both
/// in one message would double the file: float mantissas do not compress, and one sample costs
/// about 34 bytes after zstd as counts, 36 as values, 61 as both (60 s of the 13 m/s LCO).
pub fn sample_cdr_msgdef() -> String {
    let mut s = String::from(
        "# One sample of the NATA II rig: the sample time (ns since the recording's time zero,\n\
         # t_s = t_ns / 1e9) and each channel in engineering units. Raw counts are\n\
         # round((value - offset) / scale) with the calibration in /profile.\n\
         int64 t_ns\n",
    );
    for ch in crate::sim::Channel::ALL {
        s += &format!("float32 {}\n", cdr_field(ch));
    }
    s
}

/// The CDR field name of a channel: its name and unit.
pub fn cdr_field(ch: crate::sim::Channel) -> &'static str {
    use crate::sim::Channel::*;
    match ch {
        Plunge => "plunge_m",
        Pitch => "pitch_rad",
        BalanceFy => "balance_fy_n",
        BalanceTz => "balance_tz_nm",
        AccelH => "accel_h_m_s2",
        AccelA => "accel_a_rad_s2",
        Pitot => "pitot_pa",
        Sniffer => "sniffer_v",
        Flap => "flap_rad",
    }
}

/// Whether a sample can be stored as CDR: every value is its count's, and float32 of it
/// rounds back to the count.
pub fn cdr_exact(
    values: &[f64; N_CHANNELS],
    counts: &[i32; N_CHANNELS],
    cal: &Calibration,
) -> bool {
    (0..N_CHANNELS).all(|i| {
        cal.value(i, counts[i]).to_bits() == values[i].to_bits()
            && cal.counts(i, f64::from(values[i] as f32)) == counts[i]
    })
}

/// One sample as a CDR message (little endian, fields naturally aligned after the header).
pub fn encode_sample_cdr(t_s: f64, values: &[f64; N_CHANNELS], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&((t_s * 1e9).round() as i64).to_le_bytes());
    for v in values {
        out.extend_from_slice(&(*v as f32).to_le_bytes());
    }
}

/// The time and the values of a CDR sample message, or why it does not read. A message of
/// the layout before the flap channel ([`SAMPLE_CDR_LEN_BEFORE_FLAP`]) reads with the flap 0.
pub fn decode_sample_cdr(data: &[u8]) -> Result<(f64, [f64; N_CHANNELS]), String> {
    let channels = match data.len() {
        SAMPLE_CDR_LEN => N_CHANNELS,
        SAMPLE_CDR_LEN_BEFORE_FLAP => N_CHANNELS_BEFORE_FLAP,
        n => {
            return Err(format!(
                "{n} bytes, a CDR sample has {SAMPLE_CDR_LEN} ({SAMPLE_CDR_LEN_BEFORE_FLAP} \
                 before the flap channel)"
            ));
        }
    };
    if data[..2] != [0x00, 0x01] {
        return Err(format!(
            "encapsulation {:02x}{:02x}, expected 0001 (CDR little endian)",
            data[0], data[1]
        ));
    }
    let t_ns = i64::from_le_bytes(data[4..12].try_into().expect("8 bytes"));
    let values = std::array::from_fn(|k| {
        if k >= channels {
            return 0.0;
        }
        f64::from(f32::from_le_bytes(
            data[12 + 4 * k..16 + 4 * k].try_into().expect("4 bytes"),
        ))
    });
    Ok((t_ns as f64 / 1e9, values))
}
