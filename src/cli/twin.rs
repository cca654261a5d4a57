//! `flutterlab twin --from REC.mcap`: the model beside a recording, per segment between the
//! events that restart it (kicks, releases, speed changes), with the residuals
//! (`session::twin`).

use super::{CliError, emit};
use crate::session::twin::{self, TwinConfig, offline::TwinReport};
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The model run beside a recording: residuals, amplitude and phase drift per segment.
#[derive(Debug, Args)]
pub struct TwinArgs {
    /// The recording (MCAP).
    #[arg(long, value_name = "REC.mcap")]
    pub from: PathBuf,
    /// The profile the twin runs [default: the one stored in the recording].
    #[arg(long, value_name = "PATH")]
    pub profile: Option<PathBuf>,
    /// Residual ratio (plunge residual RMS over the measured plunge RMS) beyond which a cycle
    /// does not match.
    #[arg(long, value_name = "R", default_value_t = TwinConfig::default().alarm_ratio)]
    pub alarm_ratio: f64,
    /// Consecutive cycles beyond the ratio that raise the alarm.
    #[arg(long, value_name = "N", default_value_t = TwinConfig::default().alarm_cycles)]
    pub alarm_cycles: usize,
    /// Cycles the residual is taken over.
    #[arg(long, value_name = "N", default_value_t = TwinConfig::default().window_cycles)]
    pub window_cycles: usize,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: TwinArgs) -> Result<(), CliError> {
    let rec = super::runner::open_recording(&args.from, "--from")?;
    let profile = match &args.profile {
        Some(p) => super::load_profile(p)?,
        None => rec.profile().map_err(|e| {
            CliError::usage(format!(
                "{}: --from: the recording's profile cannot be read ({e}); pass --profile",
                args.from.display()
            ))
        })?,
    };
    let cfg = TwinConfig {
        alarm_ratio: args.alarm_ratio,
        alarm_cycles: args.alarm_cycles,
        window_cycles: args.window_cycles,
        ..TwinConfig::default()
    };
    let model = twin::offline::recorded_model(&rec);
    let report = twin::offline::run(&rec, &profile, model, cfg)
        .map_err(|e| CliError::usage(format!("{}: --from: {e}", args.from.display())))?;
    if args.json {
        let v = serde_json::to_value(&report).expect("the twin report serialises");
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("json")
        ))
    } else {
        emit(&text(&report))
    }
}

fn text(r: &TwinReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "twin of {} ({}) beside the recording",
        r.profile, r.model
    );
    let _ = writeln!(
        s,
        "{:>8} {:>8} {:<16} {:>6} {:>7} {:>9} {:>9} {:>7} {:>8} {:>7} {:>7}",
        "from s",
        "to s",
        "segment",
        "U m/s",
        "cycles",
        "res h mm",
        "res a mrad",
        "ratio",
        "amp mm",
        "amp dr",
        "phase"
    );
    for seg in &r.segments {
        match &seg.comparison {
            Some(c) => {
                let worst = seg.worst.filter(|w| w.residual_ratio > c.residual_ratio);
                let _ = writeln!(
                    s,
                    "{:>8.2} {:>8.2} {:<16} {:>6.2} {:>7} {:>9.4} {:>9.4} {:>6.1}% {:>8.3} {:>6.1}% {:>6.1}°",
                    seg.start_s,
                    seg.end_s,
                    seg.cause,
                    seg.speed_m_s,
                    c.cycles,
                    c.residual_h_m * 1e3,
                    c.residual_alpha_rad * 1e3,
                    c.residual_ratio * 100.0,
                    c.amplitude_m * 1e3,
                    c.amplitude_drift * 100.0,
                    c.phase_drift_deg
                );
                if let Some(w) = worst {
                    let _ = writeln!(
                        s,
                        "{:>17} worst in the segment: residual {:.4} mm, {:.1}% of the motion, \
                         amplitude {:.3} mm (model {:.3} mm), phase {:.1}°",
                        "",
                        w.residual_h_m * 1e3,
                        w.residual_ratio * 100.0,
                        w.amplitude_m * 1e3,
                        w.twin_amplitude_m * 1e3,
                        w.phase_drift_deg
                    );
                }
            }
            None => {
                let _ = writeln!(
                    s,
                    "{:>8.2} {:>8.2} {:<16} {:>6.2} no comparison: {}",
                    seg.start_s,
                    seg.end_s,
                    seg.cause,
                    seg.speed_m_s,
                    seg.note.as_deref().unwrap_or("-")
                );
            }
        }
    }
    let _ = writeln!(s, "{}", r.verdict);
    s
}
