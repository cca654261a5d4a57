//! `flutterlab info`, `flutterlab recover` and `flutterlab record`: MCAP recordings from the
//! command line.

use super::CliError;
use crate::record::{RecordError, Recording, RecordingInfo, RecoverReport, recover};
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Summary of a recording: channels, messages per topic, duration, sample rate, markers.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The recording (MCAP).
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Makes a cut recording (writer killed, disk full) whole again.
#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The cut recording (MCAP).
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// Where to write the repaired recording (default: FILE with `.recovered.mcap`).
    #[arg(long, value_name = "FILE2")]
    pub out: Option<PathBuf>,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
}

fn record_error(e: RecordError) -> CliError {
    match e {
        RecordError::Io { .. } | RecordError::BadData { .. } | RecordError::Incomplete { .. } => {
            CliError::usage(e.to_string())
        }
        _ => CliError::failure(e.to_string()),
    }
}

fn json_out<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("report serialises")
}

/// Runs `flutterlab info`.
pub fn run_info(args: InfoArgs) -> Result<(), CliError> {
    // A cut file is shown as it stands (up to its last whole record), marked incomplete.
    let rec = Recording::open_partial(&args.file).map_err(record_error)?;
    let info = rec.info();
    if args.json {
        println!("{}", json_out(&info));
    } else {
        print!("{}", info_text(&info));
    }
    Ok(())
}

fn bytes_text(n: u64) -> String {
    if n >= 1 << 20 {
        format!("{:.2} MiB", n as f64 / (1u64 << 20) as f64)
    } else if n >= 1 << 10 {
        format!("{:.1} KiB", n as f64 / 1024.0)
    } else {
        format!("{n} B")
    }
}

/// The text `flutterlab info` prints.
pub fn info_text(info: &RecordingInfo) -> String {
    let mut s = String::new();
    let state = match &info.truncation {
        None => "complete".to_string(),
        Some(t) => format!("INCOMPLETE: {t}; run `flutterlab recover`"),
    };
    let _ = writeln!(
        s,
        "file      {} ({}, {})",
        info.path,
        bytes_text(info.file_bytes),
        state
    );
    let _ = writeln!(
        s,
        "profile   {}",
        info.profile_name.as_deref().unwrap_or("(none recorded)")
    );
    if let Some(src) = &info.source {
        let _ = writeln!(s, "source    {src}");
    }
    let rate = match (info.sample_rate_hz, info.nominal_sample_rate_hz) {
        (Some(m), Some(n)) => format!("{m:.3} Hz measured, {n} Hz nominal"),
        (Some(m), None) => format!("{m:.3} Hz measured"),
        (None, Some(n)) => format!("{n} Hz nominal"),
        (None, None) => "no rate".to_string(),
    };
    let _ = writeln!(
        s,
        "samples   {} over {:.3} s ({rate})",
        info.samples, info.duration_s
    );
    if let (Some(a), Some(b)) = (info.first_t_s, info.last_t_s) {
        let _ = writeln!(s, "time      t = {a:.6} s to {b:.6} s");
    }
    let _ = writeln!(s, "messages  {} in {} chunks", info.messages, info.chunks);
    for t in &info.topics {
        let _ = writeln!(s, "  {:<10} {:>9}  {}", t.topic, t.messages, t.schema);
    }
    if !info.channels.is_empty() {
        let _ = writeln!(s, "channels  (value = offset + scale * counts)");
        for (i, c) in info.channels.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {i} {:<11} {:<8} scale {:e}  offset {}",
                c.name, c.unit, c.scale, c.offset
            );
        }
    }
    let _ = writeln!(s, "events    {}", info.events);
    if info.markers.is_empty() {
        let _ = writeln!(s, "markers   none");
    } else {
        let _ = writeln!(s, "markers   {}", info.markers.len());
        for m in &info.markers {
            let _ = writeln!(s, "  {:>10.3} s  {}", m.t_s, m.note);
        }
    }
    s
}

/// `FILE.mcap` -> `FILE.recovered.mcap` (other names get `.recovered.mcap` appended).
pub fn default_recovered_path(input: &Path) -> PathBuf {
    let name = input
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = name.strip_suffix(".mcap").unwrap_or(&name);
    input.with_file_name(format!("{stem}.recovered.mcap"))
}

/// Runs `flutterlab recover`.
pub fn run_recover(args: RecoverArgs) -> Result<(), CliError> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_recovered_path(&args.file));
    let report = recover(&args.file, &out).map_err(record_error)?;
    if args.json {
        println!("{}", json_out(&report));
    } else {
        print!("{}", recover_text(&report));
    }
    Ok(())
}

/// The text `flutterlab recover` prints.
pub fn recover_text(r: &RecoverReport) -> String {
    let mut s = String::new();
    match &r.truncation {
        None => {
            let _ = writeln!(s, "{}: already complete; copied", r.input);
        }
        Some(t) => {
            let _ = writeln!(s, "{}: {t}", r.input);
        }
    }
    let _ = writeln!(
        s,
        "recovered {} messages ({} samples) from {} chunks into {} ({})",
        r.messages_recovered,
        r.samples_recovered,
        r.chunks_recovered,
        r.output,
        bytes_text(r.output_bytes)
    );
    for (topic, n) in &r.messages_per_topic {
        let _ = writeln!(s, "  {topic:<10} {n:>9}");
    }
    if let Some(t) = r.last_sample_t_s {
        let _ = writeln!(s, "last sample at t = {t:.6} s");
    }
    let _ = writeln!(
        s,
        "dropped {} bytes of {} ({} unreadable chunks)",
        r.bytes_dropped, r.input_bytes, r.chunks_dropped
    );
    s
}
