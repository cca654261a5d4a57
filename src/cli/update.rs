//! `flutterlab update`: model updating from a recorded sweep (`session::update`): the chosen
//! profile parameters fitted so that the simulator, run on the sweep's own points, reproduces
//! them; the updated profile written to a new file (never over one).

use super::{CliError, emit};
use crate::model::{PitchStiffness, PlungeDamping};
use crate::session::sweep as sw;
use crate::session::update as up;
use clap::Args;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Fit profile parameters to a measured sweep: stable LCO amplitudes and frequencies, the
/// unstable boundary's brackets, every point's outcome.
#[derive(Debug, Args)]
pub struct UpdateArgs {
    /// The recorded sweep (MCAP: `flutterlab sweep --out`, or the console's sweep).
    #[arg(long, value_name = "SWEEP.mcap")]
    pub from: PathBuf,
    /// The prior profile, the fit's start [default: the profile recorded with the sweep, or
    /// profiles/nata2.toml when it has none].
    #[arg(long, value_name = "PATH")]
    pub profile: Option<PathBuf>,
    /// The parameters to fit, dotted profile keys (stiffness.cam_nm is its four terms)
    /// [default: damping.coulomb_f_d_n,inertia.i_a_kg_m2].
    #[arg(long, value_name = "KEY,KEY,...")]
    pub free: Option<String>,
    /// The updated profile [default: beside the sweep, SWEEP.updated.toml, or -2, -3, ...
    /// after it when taken]. Never replaced: an existing file is refused.
    #[arg(long, value_name = "P.toml")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub model_flags: super::flags::ModelFlags,
    /// Print one JSON document instead of the text.
    #[arg(long)]
    pub json: bool,
}

/// The first free name beside the sweep: `STEM.updated.toml`, then `STEM.updated-2.toml`, ...
pub fn default_out(sweep: &Path) -> Result<PathBuf, CliError> {
    up::default_out(sweep).ok_or_else(|| {
        CliError::usage(format!(
            "{}: --out: {} updated profiles beside the sweep; name one with --out",
            sweep.display(),
            up::MAX_NAMES
        ))
    })
}

pub fn run(args: UpdateArgs) -> Result<(), CliError> {
    let start = Instant::now();
    let shown = args.from.display().to_string();
    let rec = super::runner::open_recording(&args.from, "--from")?;
    let msgs = rec.procedure(sw::SWEEP_TOPIC);
    if msgs.is_empty() {
        return Err(CliError::usage(format!(
            "{shown}: --from: no {} messages: not a recorded sweep",
            sw::SWEEP_TOPIC
        )));
    }
    let recorded = rec.profile().ok();
    let (prior, prior_name) = match (&args.profile, recorded) {
        (Some(p), _) => (super::load_profile(p)?, p.display().to_string()),
        (None, Some(p)) => (p, format!("the profile recorded in {shown}")),
        (None, None) => super::load_profile_named(None)?,
    };
    let r = sw::rebuild(msgs, prior.air.rho_kg_m3)
        .map_err(|e| CliError::usage(format!("{shown}: --from: {e}")))?;
    let free = up::parse_free(args.free.as_deref().unwrap_or(up::EXAMPLE_FREE), &prior)
        .map_err(|e| CliError::usage(e.to_string()))?;
    let model = args
        .model_flags
        .config_or(PitchStiffness::Cam, PlungeDamping::Coulomb)?;
    let out = match &args.out {
        Some(p) => {
            if std::fs::symlink_metadata(p).is_ok() {
                return Err(CliError::usage(format!(
                    "{}: --out: the file exists; update never replaces a profile: name a new file",
                    p.display()
                )));
            }
            p.clone()
        }
        None => default_out(&args.from)?,
    };
    let out_plan = super::plan_file(&out, false, "--out")?;
    let data = up::data(&r.points, &r.rows);
    let u = up::fit(&prior, model, &r.plan, data, &free)
        .map_err(|e| CliError::usage(format!("{shown}: {e}")))?;
    let date = up::now_utc();
    let mut written = None;
    if u.accepted() {
        // The written file must read back as a profile.
        let text = up::profile_text(&u, &prior, &shown, &date, &out.display().to_string())
            .map_err(|e| CliError::failure(e.to_string()))?;
        super::write_planned(out_plan, &text, "--out")?;
        written = Some(out.display().to_string());
    }
    let wall_s = start.elapsed().as_secs_f64();
    if args.json {
        let mut doc = up::report_json(&u);
        doc["sweep"] = json!(shown);
        doc["prior_profile"] = json!(prior_name);
        doc["model"] = json!({
            "aero": model.aero.label(),
            "stiffness": model.stiffness.name(),
            "damping": model.damping.name(),
        });
        doc["profile_written"] = json!(written);
        doc["date"] = json!(date);
        doc["wall_s"] = json!(wall_s);
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&doc).expect("JSON serialises")
        ))?;
    } else {
        emit(&text_report(
            &u,
            &shown,
            &prior_name,
            written.as_deref(),
            wall_s,
        ))?;
    }
    if !u.refused.is_empty()
        && let Some(why) = u.refusal()
    {
        return Err(CliError::failure(format!(
            "refused, no profile written: {why}"
        )));
    }
    Ok(())
}

fn text_report(
    u: &up::Update,
    sweep: &str,
    prior: &str,
    written: Option<&str>,
    wall_s: f64,
) -> String {
    let mut s = format!(
        "update from the sweep {sweep}: {} of {} points compared ({} left out); prior {prior}\n\n",
        u.data.points.len(),
        u.data.total,
        u.data.unused.len()
    );
    for x in &u.data.unused {
        s.push_str(&format!("  point {} left out: {}\n", x.point, x.reason));
    }
    s.push_str(&format!(
        "{:<28} {:>14} {:>14} {:>12} {:>9}\n",
        "parameter", "prior", "updated", "+- (1 sd)", "change"
    ));
    for f in &u.parameters {
        s.push_str(&format!(
            "{:<28} {:>14.6} {:>14.6} {:>12.6} {:>8.2} %\n",
            f.key,
            f.prior,
            f.value,
            f.uncertainty,
            100.0 * (f.value - f.prior) / f.prior
        ));
    }
    if u.parameters.len() > 1 {
        s.push_str("\ncorrelation:\n");
        for (f, row) in u.parameters.iter().zip(&u.correlation) {
            let cells: Vec<String> = row.iter().map(|c| format!("{c:>7.3}")).collect();
            s.push_str(&format!("  {:<28} {}\n", f.key, cells.join(" ")));
        }
    }
    for (name, m) in [("before", &u.before), ("after", &u.after)] {
        s.push_str(&format!(
            "\nmisfit {name}: RMS amplitude {:.4} mm over {} points; LCO amplitudes {:.4} mm RMS \
             (largest {:.2} %), frequency {:.4} Hz RMS; boundary {:.4} mm RMS outside its \
             bracket ({} of {} speeds outside); outcomes wrong {}",
            m.rms_amplitude_mm,
            m.points,
            m.rms_lco_amplitude_mm,
            100.0 * m.max_lco_amplitude_rel,
            m.rms_frequency_hz,
            m.rms_boundary_mm,
            m.boundaries_outside,
            u.data.boundaries.len(),
            m.outcomes_wrong
        ));
    }
    s.push('\n');
    for r in &u.refused {
        s.push_str(&format!("\nrefused {}: {}", r.keys.join(", "), r.reason));
    }
    for w in &u.warnings {
        s.push_str(&format!("\nwarning: {}", w.message));
    }
    s.push_str(&format!(
        "\n\n{} iterations, {} runs in {wall_s:.2} s; {}\n",
        u.iterations,
        u.forward_runs,
        match written {
            Some(p) => format!("updated profile written: {p}"),
            None => "no profile written".into(),
        }
    ));
    s
}
