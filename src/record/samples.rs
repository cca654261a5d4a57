//! Sample decoding: the `/samples` message formats and their samples.

use super::RecordError;
use super::scan::bad;
use super::schema::{self, SampleBlockIn, SampleIn};
use crate::sim::{Calibration, Channel, N_CHANNELS, Sample};
use serde::Deserialize;
use std::path::Path;

/// How a `/samples` channel's messages hold samples (from its schema name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SampleFormat {
    /// [`schema::SAMPLE_BLOCK_SCHEMA`]: columns of consecutive samples.
    Block,
    /// [`schema::SAMPLE_SCHEMA`]: one sample a message (earlier builds).
    Single,
    /// [`schema::SAMPLE_CDR_SCHEMA`]: one ROS 2 CDR sample a message (the default).
    Cdr,
}

impl SampleFormat {
    pub(super) fn from_schema(name: &str) -> Option<SampleFormat> {
        match name {
            schema::SAMPLE_BLOCK_SCHEMA => Some(SampleFormat::Block),
            schema::SAMPLE_SCHEMA => Some(SampleFormat::Single),
            schema::SAMPLE_CDR_SCHEMA => Some(SampleFormat::Cdr),
            _ => None,
        }
    }
}

pub(super) fn decode<'de, T: Deserialize<'de>>(
    path: &Path,
    place: &str,
    data: &'de [u8],
    what: &str,
) -> Result<T, RecordError> {
    serde_json::from_slice(data).map_err(|e| bad(path, place, format!("bad {what} JSON: {e}")))
}

fn decode_sample(
    path: &Path,
    place: &str,
    data: &[u8],
    cal: Option<&Calibration>,
) -> Result<Sample, RecordError> {
    let s: SampleIn = decode(path, place, data, "sample")?;
    let pad = |what: &str, e: String| bad(path, place, format!("bad sample {what}: {}", e));
    let counts =
        crate::sim::channels::pad_channels("counts", &s.counts, 0).map_err(|e| pad("counts", e))?;
    let values = match (s.values, cal) {
        (Some(v), _) => {
            crate::sim::channels::pad_channels("values", &v, 0.0).map_err(|e| pad("values", e))?
        }
        (None, Some(c)) => c.values(&counts),
        (None, None) => {
            return Err(bad(
                path,
                place,
                "the sample has no values and the recording no calibration (/profile) to compute them",
            ));
        }
    };
    Ok(Sample {
        t_s: s.t_s,
        counts,
        values,
    })
}

/// Decodes the samples of one `/samples` message onto `out`.
pub(super) fn decode_samples(
    path: &Path,
    place: &str,
    data: &[u8],
    format: SampleFormat,
    cal: Option<&Calibration>,
    out: &mut Vec<Sample>,
) -> Result<(), RecordError> {
    if format == SampleFormat::Single {
        out.push(decode_sample(path, place, data, cal)?);
        return Ok(());
    }
    if format == SampleFormat::Cdr {
        let (t_s, stored) = schema::decode_sample_cdr(data)
            .map_err(|e| bad(path, place, format!("bad CDR sample: {e}")))?;
        let Some(cal) = cal else {
            return Err(bad(
                path,
                place,
                "a CDR sample needs the recording's calibration (/profile) for its counts",
            ));
        };
        // Each count is the value's; the value is then exactly the count's.
        let counts: [i32; N_CHANNELS] = std::array::from_fn(|i| cal.counts(i, stored[i]));
        out.push(Sample {
            t_s,
            counts,
            values: cal.values(&counts),
        });
        return Ok(());
    }
    let b: SampleBlockIn = decode(path, place, data, "sample block")?;
    let n = b.t_s.len();
    if n == 0 {
        return Err(bad(path, place, "the sample block holds no samples"));
    }
    let counts = b.counts.into_array();
    let values = b.values.map(|v| v.into_array());
    let check = |what: &str, lens: [usize; N_CHANNELS]| match lens.iter().position(|&l| l != n) {
        Some(i) => Err(bad(
            path,
            place,
            format!(
                "the sample block has {n} times but {} {} {what}",
                lens[i],
                Channel::ALL[i].name()
            ),
        )),
        None => Ok(()),
    };
    check("counts", counts.each_ref().map(Vec::len))?;
    if let Some(v) = &values {
        check("values", v.each_ref().map(Vec::len))?;
    }
    let decimals = cal.map(|c| c.scale.map(schema::value_decimals));
    out.reserve(n);
    for k in 0..n {
        let c: [i32; N_CHANNELS] = std::array::from_fn(|i| counts[i][k]);
        let v: [f64; N_CHANNELS] = match (&values, cal, &decimals) {
            // A value that is its count's, rounded as the writer rounds, reads back exact.
            (Some(v), Some(cal), Some(d)) => std::array::from_fn(|i| {
                let derived = cal.value(i, c[i]);
                if schema::is_rounded_value(v[i][k], derived, d[i]) {
                    derived
                } else {
                    v[i][k]
                }
            }),
            (Some(v), _, _) => std::array::from_fn(|i| v[i][k]),
            (None, Some(cal), _) => cal.values(&c),
            (None, None, _) => {
                return Err(bad(
                    path,
                    place,
                    "the sample block has no values and the recording no calibration \
                     (/profile) to compute them",
                ));
            }
        };
        out.push(Sample {
            t_s: b.t_s[k],
            counts: c,
            values: v,
        });
    }
    Ok(())
}

/// The number of samples in a `/samples` message and the time of its last, if it reads.
pub(super) fn sample_times(format: SampleFormat, data: &[u8]) -> Option<(u64, f64)> {
    #[derive(Deserialize)]
    struct One {
        t_s: f64,
    }
    #[derive(Deserialize)]
    struct Block {
        t_s: Vec<f64>,
    }
    match format {
        SampleFormat::Single => serde_json::from_slice::<One>(data).ok().map(|s| (1, s.t_s)),
        SampleFormat::Cdr => schema::decode_sample_cdr(data).ok().map(|s| (1, s.0)),
        SampleFormat::Block => serde_json::from_slice::<Block>(data)
            .ok()
            .and_then(|b| Some((b.t_s.len() as u64, *b.t_s.last()?))),
    }
}

/// The time of the first sample in a `/samples` message, if it reads.
pub(super) fn first_sample_time(format: SampleFormat, data: &[u8]) -> Option<f64> {
    #[derive(Deserialize)]
    struct Block {
        t_s: Vec<f64>,
    }
    match format {
        SampleFormat::Single | SampleFormat::Cdr => sample_times(format, data).map(|(_, t)| t),
        SampleFormat::Block => serde_json::from_slice::<Block>(data)
            .ok()
            .and_then(|b| b.t_s.first().copied()),
    }
}
