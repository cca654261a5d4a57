//! `flutterlab control design`: a controller for the flap designed at a tunnel speed on the
//! profile's linearised model (`session::control_analysis`), its closed-loop poles and its
//! verdict with the loop's delay, written as a controller file (docs/CONTROL.md). Also the
//! reading of a `--controller` file for the other commands.

use super::{CliError, emit, load_profile, note, runner};
use crate::control::analysis::Verdict;
use crate::control::file::{ControllerFile, Provenance};
use crate::model::{AeroKind, AeroModel, Profile};
use crate::session::control_analysis::{self as ca, Design, DesignSpec, Method};
use crate::session::control_rehearsal::{Rehearsal, rehearse};
use clap::{Args, Subcommand};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The default profile of the control commands: the rig with its flap.
pub const DEFAULT_FLAP_PROFILE: &str = "profiles/nata2-flap.toml";
/// The longest loop delay `--delay-ms` takes, ms.
pub const MAX_DELAY_MS: f64 = 100.0;

/// Controllers for the trailing-edge flap.
#[derive(Debug, Args)]
pub struct ControlArgs {
    #[command(subcommand)]
    pub command: ControlCommand,
}

#[derive(Debug, Subcommand)]
pub enum ControlCommand {
    /// Design a controller at a tunnel speed on the profile's linearised model: its
    /// closed-loop poles, its verdict with the loop's delay, written to a controller file.
    Design(DesignArgs),
}

/// `control design`'s flags.
#[derive(Debug, Args)]
pub struct DesignArgs {
    /// Design speed, m/s.
    #[arg(long, value_name = "U", allow_negative_numbers = true)]
    pub speed: f64,
    /// Parameter profile with a [flap] table.
    #[arg(long, value_name = "PATH", default_value = DEFAULT_FLAP_PROFILE)]
    pub profile: PathBuf,
    /// Aerodynamic model of the design: quasi-static, quasi-steady, unsteady, peters,
    /// section-6.2.
    #[arg(long, value_name = "M", default_value = "section-6.2")]
    pub model: String,
    /// lqr (full-state feedback by LQR with a Kalman observer from the encoders) or
    /// rate-feedback (flap on the pitch and plunge rates, the gains as given).
    #[arg(long, value_name = "METHOD", default_value = "lqr")]
    pub method: String,
    /// LQR state weights on h (1/m^2), h' (1/(m/s)^2), alpha (1/rad^2), alpha' (1/(rad/s)^2),
    /// four numbers >= 0 [default: 1e6,2500,1e4,25: Bryson's rule for 1 mm, 20 mm/s,
    /// 0.01 rad, 0.2 rad/s].
    #[arg(long, value_name = "QH,QHD,QA,QAD", allow_hyphen_values = true)]
    pub q: Option<String>,
    /// LQR weight on the flap command, 1/rad^2, > 0 [default: 100: Bryson's rule for 0.1 rad].
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub r: Option<f64>,
    /// rate-feedback: k_alpha_dot in flap = -k_alpha_dot alpha' - k_h_dot h', s [default: -0.2].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub k_alpha_dot: Option<f64>,
    /// rate-feedback: k_h_dot, rad of flap per m/s of plunge rate [default: 0].
    #[arg(long, value_name = "RAD_S_PER_M", allow_negative_numbers = true)]
    pub k_h_dot: Option<f64>,
    /// rate-feedback: the rate filter's cut-off, Hz [default: 25].
    #[arg(long, value_name = "HZ", allow_negative_numbers = true)]
    pub cutoff_hz: Option<f64>,
    /// Add the sniffer feed-forward, its gain chosen for the least peak plunge over
    /// 1.5-4.5 Hz harmonic gusts (Kussner lift) at the design speed, the feedback in place.
    #[arg(long)]
    pub gust_feedforward: bool,
    /// The loop's own delay from a sample's arrival to its command's departure, ms (the
    /// servo's pure delay from the profile is added) [default: 1].
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub delay_ms: Option<f64>,
    /// The controller file to write (never replaced: an existing file is refused).
    #[arg(long, value_name = "C.toml")]
    pub out: PathBuf,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Reads and checks a controller file named by `flag`; errors name the file, line and field.
pub fn load_controller(path: &Path, flag: &str) -> Result<ControllerFile, CliError> {
    let text = runner::read_text(path, runner::InputKind::Profile, flag)?;
    ControllerFile::parse(&text)
        .map_err(|e| CliError::usage(format!("{}: {flag}: {e}", path.display())))
}

/// Checks a controller against the profile it is to run on: the wing must have a flap and
/// the rig sample at the controller's rate (a discrete law is only valid at its own rate).
pub fn check_for_profile(
    path: &Path,
    flag: &str,
    file: &ControllerFile,
    profile: &Profile,
) -> Result<(), CliError> {
    if profile.flap.is_none() {
        return Err(CliError::usage(format!(
            "{}: {flag}: the profile `{}` has no [flap] table: the wing has no flap to command \
             (use a profile with one, e.g. profiles/nata2-flap.toml)",
            path.display(),
            profile.name
        )));
    }
    ca::check_file(profile, file)
        .map_err(|e| CliError::usage(format!("{}: {flag}: {e}", path.display())))
}

/// A controller file for a run on `profile`: read and parsed ([`load_controller`]), then
/// checked against the profile ([`check_for_profile`]).
pub fn controller_for(
    path: &Path,
    flag: &str,
    profile: &Profile,
) -> Result<ControllerFile, CliError> {
    let file = load_controller(path, flag)?;
    check_for_profile(path, flag, &file, profile)?;
    Ok(file)
}

/// `--delay-ms` checked (the flag's default where not given), in s.
pub fn loop_delay_s(delay_ms: Option<f64>) -> Result<f64, CliError> {
    let Some(d) = delay_ms else {
        return Ok(ca::DEFAULT_LOOP_DELAY_S);
    };
    if !(d.is_finite() && (0.0..=MAX_DELAY_MS).contains(&d)) {
        return Err(CliError::usage(format!(
            "--delay-ms: the loop's delay must be between 0 and {MAX_DELAY_MS} ms, got {}",
            runner::num(d)
        )));
    }
    Ok(d * 1e-3)
}

/// A profile for the control commands: it must have a [flap] table.
pub fn load_flap_profile(path: &Path) -> Result<Profile, CliError> {
    let profile = load_profile(path)?;
    if profile.flap.is_none() {
        return Err(CliError::usage(format!(
            "{}: --profile: the profile has no [flap] table: the wing has no flap to command \
             (profiles/nata2-flap.toml has one)",
            path.display()
        )));
    }
    Ok(profile)
}

fn parse_q(text: &str) -> Result<[f64; 4], CliError> {
    let parts: Vec<&str> = text.split(',').collect();
    if parts.len() != 4 {
        return Err(CliError::usage(format!(
            "--q: expected four weights QH,QHD,QA,QAD (h, h', alpha, alpha'), got `{text}`"
        )));
    }
    let mut q = [0.0; 4];
    for (i, (slot, part)) in q.iter_mut().zip(&parts).enumerate() {
        let name = ["h", "h'", "alpha", "alpha'"][i];
        let v: f64 = part.trim().parse().map_err(|_| {
            CliError::usage(format!(
                "--q: the weight on {name} `{part}` is not a number"
            ))
        })?;
        if !(v.is_finite() && v >= 0.0) {
            return Err(CliError::usage(format!(
                "--q: the weight on {name} must be finite and >= 0, got {}",
                runner::num(v)
            )));
        }
        *slot = v;
    }
    if q.iter().all(|v| *v == 0.0) {
        return Err(CliError::usage(
            "--q: at least one weight must be > 0 (all zero weighs nothing but the command)",
        ));
    }
    Ok(q)
}

fn spec(args: &DesignArgs, profile: &Profile, profile_name: &str) -> Result<DesignSpec, CliError> {
    if !(args.speed.is_finite() && args.speed > 0.0) {
        return Err(CliError::usage(format!(
            "--speed: the design speed must be a positive number of m/s, got {}",
            runner::num(args.speed)
        )));
    }
    profile
        .limits
        .check_speed("--speed", args.speed)
        .map_err(CliError::usage)?;
    let kind: AeroKind = args
        .model
        .parse()
        .map_err(|e| CliError::usage(format!("--model: {e}")))?;
    let rate_flags = [
        (args.k_alpha_dot.is_some(), "--k-alpha-dot"),
        (args.k_h_dot.is_some(), "--k-h-dot"),
        (args.cutoff_hz.is_some(), "--cutoff-hz"),
    ];
    let method = match args.method.as_str() {
        "lqr" => {
            if let Some((_, flag)) = rate_flags.iter().find(|(set, _)| *set) {
                return Err(CliError::usage(format!(
                    "{flag}: applies to --method rate-feedback only"
                )));
            }
            let q = match &args.q {
                Some(t) => parse_q(t)?,
                None => ca::DEFAULT_Q,
            };
            let r = args.r.unwrap_or(ca::DEFAULT_R);
            if !(r.is_finite() && r > 0.0) {
                return Err(CliError::usage(format!(
                    "--r: the weight on the flap command must be finite and > 0, got {}",
                    runner::num(r)
                )));
            }
            Method::Lqr { q, r }
        }
        "rate-feedback" => {
            for (set, flag) in [(args.q.is_some(), "--q"), (args.r.is_some(), "--r")] {
                if set {
                    return Err(CliError::usage(format!(
                        "{flag}: applies to --method lqr only"
                    )));
                }
            }
            let d = ca::DEFAULT_RATE_GAINS;
            let gains = crate::control::rate_feedback::RateGains {
                k_alpha_dot_s: args.k_alpha_dot.unwrap_or(d.k_alpha_dot_s),
                k_h_dot_rad_s_per_m: args.k_h_dot.unwrap_or(d.k_h_dot_rad_s_per_m),
                cutoff_hz: args.cutoff_hz.unwrap_or(d.cutoff_hz),
                ..d
            };
            for (v, flag) in [
                (gains.k_alpha_dot_s, "--k-alpha-dot"),
                (gains.k_h_dot_rad_s_per_m, "--k-h-dot"),
            ] {
                if !v.is_finite() {
                    return Err(CliError::usage(format!("{flag}: must be a finite number")));
                }
            }
            let nyquist = 0.5 * profile.rig.sample_rate_hz;
            if !(gains.cutoff_hz.is_finite() && gains.cutoff_hz > 0.0 && gains.cutoff_hz < nyquist)
            {
                return Err(CliError::usage(format!(
                    "--cutoff-hz: must be > 0 and below the Nyquist frequency {} Hz, got {}",
                    runner::num(nyquist),
                    runner::num(gains.cutoff_hz)
                )));
            }
            Method::RateFeedback(gains)
        }
        other => {
            return Err(CliError::usage(format!(
                "--method: unknown method `{other}`; expected lqr or rate-feedback"
            )));
        }
    };
    Ok(DesignSpec {
        speed_m_s: args.speed,
        aero: AeroModel::new(kind),
        method,
        gust_feedforward: args.gust_feedforward,
        loop_delay_s: loop_delay_s(args.delay_ms)?,
        sniffer_lead_s: 0.0,
        provenance: Provenance {
            made_by: Some(format!(
                "flutterlab {} control design",
                env!("CARGO_PKG_VERSION")
            )),
            profile: Some(profile_name.to_string()),
            date: None,
            note: Some(format!(
                "{} at {} m/s, {} model, loop delay {} ms",
                args.method,
                runner::num(args.speed),
                kind.name(),
                runner::num(loop_delay_s(args.delay_ms)? * 1e3)
            )),
        },
    })
}

/// The file name of the temporary file beside `out`.
fn temp_beside(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    out.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Checks `--out` before any work: its folder exists, it does not.
fn check_out(out: &Path) -> Result<(), CliError> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(CliError::usage(format!(
            "{}: --out: the folder {} does not exist",
            out.display(),
            dir.display()
        )));
    }
    if std::fs::symlink_metadata(out).is_ok() {
        return Err(CliError::usage(format!(
            "{}: --out: the file exists; a controller file is never replaced: choose another \
             name or remove it",
            out.display()
        )));
    }
    Ok(())
}

/// Writes `text` to a temporary file beside `out`, then links it to `out` only if `out` does
/// not exist (a hard link fails on an existing name: no race replaces a file made meanwhile),
/// and removes the temporary name.
fn write_new(out: &Path, text: &str) -> Result<(), CliError> {
    use std::io::Write;
    let tmp = temp_beside(out);
    let fail = |e: std::io::Error| {
        CliError::failure(format!("{}: --out: cannot write: {e}", out.display()))
    };
    let result = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        Ok::<(), std::io::Error>(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(e));
    }
    let linked = std::fs::hard_link(&tmp, out);
    let _ = std::fs::remove_file(&tmp);
    match linked {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(CliError::usage(format!(
            "{}: --out: the file exists (made while the design ran); it is not replaced",
            out.display()
        ))),
        Err(e) => Err(fail(e)),
    }
}

fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Stable => "stable",
        Verdict::Warn => "warning",
        Verdict::Refuse => "refused",
    }
}

/// The poles worth printing: the upper half-plane's, none at the origin (the delay line's),
/// slowest first.
fn shown_poles(d: &Design) -> Vec<crate::control::flutter::Pole> {
    let mut p: Vec<_> = d
        .poles
        .iter()
        .filter(|p| p.z.im >= 0.0 && p.z.norm() > 1e-6)
        .copied()
        .collect();
    p.sort_by(|a, b| b.z.norm().total_cmp(&a.z.norm()));
    p
}

fn design_json(args: &DesignArgs, profile: &Profile, d: &Design) -> Value {
    let poles: Vec<Value> = shown_poles(d)
        .iter()
        .map(|p| {
            json!({
                "re_z": p.z.re,
                "im_z": p.z.im,
                "modulus": p.z.norm(),
                "frequency_hz": p.frequency_hz,
                "damping_ratio": p.damping_ratio,
            })
        })
        .collect();
    let servo = profile.flap.as_ref().map_or(0.0, |f| f.servo_delay_s);
    json!({
        "method": args.method,
        "model": args.model,
        "speed_m_s": args.speed,
        "sample_rate_hz": d.file.sample_rate_hz,
        "delay_s": d.delay_s,
        "loop_delay_s": d.delay_s - servo,
        "servo_delay_s": servo,
        "verdict": verdict_name(d.check.verdict),
        "message": d.check.message,
        "spectral_radius": d.check.rho_at_delay,
        "spectral_radius_no_delay": d.check.rho_no_delay,
        "delay_margin_samples": d.check.stable_up_to_samples,
        "feedforward_gain": d.file.feedforward.map(|f| f.gain),
        "feedforward_lag_s": d.file.feedforward.map(|f| f.lag_s),
        "poles": poles,
        "written": d.check.verdict != Verdict::Refuse,
        "out": args.out.display().to_string(),
    })
}

fn design_text(args: &DesignArgs, profile: &Profile, d: &Design) -> String {
    let mut s = String::new();
    let servo = profile.flap.as_ref().map_or(0.0, |f| f.servo_delay_s);
    let _ = writeln!(
        s,
        "control design: {} at {} m/s on {} ({} model, linear stiffness, viscous damping)",
        args.method,
        runner::num(args.speed),
        args.profile.display(),
        args.model
    );
    match args.method.as_str() {
        "lqr" => {
            let q = args
                .q
                .clone()
                .unwrap_or_else(|| format!("{:?}", ca::DEFAULT_Q));
            let r = args.r.unwrap_or(ca::DEFAULT_R);
            let _ = writeln!(
                s,
                "weights: q = {q} on h, h', alpha, alpha'; r = {} on the command; observer \
                 from the encoders alpha, h, flap",
                runner::num(r)
            );
        }
        _ => {
            if let Some(g) = &d.file.rate_feedback {
                let _ = writeln!(
                    s,
                    "gains: k_alpha_dot = {} s, k_h_dot = {} rad s/m, rate filter {} Hz",
                    runner::num(g.k_alpha_dot_s),
                    runner::num(g.k_h_dot_rad_s_per_m),
                    runner::num(g.cutoff_hz)
                );
            }
        }
    }
    let _ = writeln!(
        s,
        "loop delay {:.1} ms ({:.1} ms the loop's, {:.1} ms the servo's) at {} Hz",
        d.delay_s * 1e3,
        (d.delay_s - servo) * 1e3,
        servo * 1e3,
        runner::num(d.file.sample_rate_hz)
    );
    let _ = writeln!(
        s,
        "closed-loop poles at {} m/s with the delay (upper half-plane, slowest first, none at z = 0; s = ln z / T):",
        runner::num(args.speed)
    );
    let _ = writeln!(
        s,
        "{:>10} {:>10} {:>9} {:>10} {:>9}",
        "Re z", "Im z", "|z|", "f (Hz)", "zeta"
    );
    for p in shown_poles(d) {
        let _ = writeln!(
            s,
            "{:>10.6} {:>10.6} {:>9.6} {:>10.4} {:>9.5}",
            p.z.re,
            p.z.im,
            p.z.norm(),
            p.frequency_hz,
            p.damping_ratio
        );
    }
    if let Some(f) = &d.file.feedforward {
        let _ = writeln!(
            s,
            "sniffer feed-forward: gain {:.4} rad of flap per rad of sniffer angle, behind a \
             {:.1} ms lag (the sniffer's noise within {:.0} % of the flap's rate limit)",
            f.gain,
            f.lag_s * 1e3,
            crate::session::control_analysis::FEEDFORWARD_NOISE_RATE_SHARE * 100.0
        );
    }
    let _ = writeln!(s, "{}", d.check.message);
    s
}

/// The design rehearsed on the nonlinear simulator at its speed, and, when the armed loop
/// would disarm on its saturation, the first LQR command weight (r times 10, 100, 1000) whose
/// design does not.
struct Rehearsed {
    rehearsal: Rehearsal,
    suggested_r: Option<(f64, Rehearsal)>,
}

fn rehearse_design(
    profile: &Profile,
    spec: &DesignSpec,
    design: &Design,
) -> Result<Rehearsed, CliError> {
    let fail = |e: ca::ControlAnalysisError| CliError::failure(format!("control design: {e}"));
    let rehearsal = rehearse(profile, &design.file, spec.speed_m_s).map_err(fail)?;
    let mut suggested_r = None;
    if let (true, Method::Lqr { q, r }) = (rehearsal.disarms(), &spec.method) {
        for k in [10.0, 100.0, 1000.0] {
            let s = DesignSpec {
                method: Method::Lqr { q: *q, r: r * k },
                ..spec.clone()
            };
            let Ok(d) = ca::design(profile, &s) else {
                continue;
            };
            if d.check.verdict == Verdict::Refuse {
                continue;
            }
            let h = rehearse(profile, &d.file, spec.speed_m_s).map_err(fail)?;
            if !h.disarms() && !h.tripped {
                suggested_r = Some((r * k, h));
                break;
            }
        }
    }
    Ok(Rehearsed {
        rehearsal,
        suggested_r,
    })
}

fn rehearsal_text(r: &Rehearsed) -> String {
    let mut s = r.rehearsal.describe();
    if r.rehearsal.disarms() {
        match &r.suggested_r {
            Some((w, h)) => s.push_str(&format!(
                "; --r {} keeps it to {:.2} s at a stretch ({:.2} mm after arming)",
                runner::num(*w),
                h.longest_saturation_s,
                h.plunge_after_m * 1e3
            )),
            None => s.push_str("; lower the gains or arm it in a smaller motion"),
        }
    }
    s
}

fn run_design(args: DesignArgs) -> Result<(), CliError> {
    check_out(&args.out)?;
    let profile = load_flap_profile(&args.profile)?;
    let spec = spec(&args, &profile, &args.profile.display().to_string())?;
    let design = ca::design(&profile, &spec)
        .map_err(|e| CliError::failure(format!("control design: {e}")))?;
    let refused = design.check.verdict == Verdict::Refuse;
    let rehearsed = if refused {
        None
    } else {
        Some(rehearse_design(&profile, &spec, &design)?)
    };
    if !refused {
        let text = design
            .file
            .to_toml()
            .map_err(|e| CliError::failure(format!("control design: {e}")))?;
        let header = format!(
            "# flap controller: {} designed by flutterlab at {} m/s (docs/CONTROL.md)\n# {}\n",
            args.method,
            runner::num(args.speed),
            design.check.message
        );
        write_new(&args.out, &format!("{header}{text}"))?;
    }
    if args.json {
        let mut j = design_json(&args, &profile, &design);
        if let Some(r) = &rehearsed {
            j["rehearsal"] = json!(r.rehearsal);
            j["rehearsal_disarms"] = json!(r.rehearsal.disarms());
            j["rehearsal_message"] = json!(rehearsal_text(r));
            j["suggested_r"] = json!(r.suggested_r.as_ref().map(|(w, _)| *w));
        }
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&j).expect("JSON serialises")
        ))?;
    } else {
        let mut text = design_text(&args, &profile, &design);
        if let Some(r) = &rehearsed {
            let _ = writeln!(text, "{}", rehearsal_text(r));
        }
        if !refused {
            let _ = writeln!(text, "wrote {}", args.out.display());
        }
        emit(&text)?;
    }
    if refused {
        return Err(CliError::failure(format!(
            "control design: {}; nothing written to {}",
            design.check.message,
            args.out.display()
        )));
    }
    if design.check.verdict == Verdict::Warn {
        note(&format!(
            "flutterlab: control design: {}",
            design.check.message
        ));
    }
    if let Some(r) = rehearsed.as_ref().filter(|r| r.rehearsal.disarms()) {
        note(&format!(
            "flutterlab: control design: warning: {}",
            rehearsal_text(r)
        ));
    }
    Ok(())
}

/// Runs `flutterlab control`.
pub fn run(args: ControlArgs) -> Result<(), CliError> {
    match args.command {
        ControlCommand::Design(a) => run_design(a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q_parses_and_names_the_bad_weight() {
        assert_eq!(parse_q("1,2,3,4").unwrap(), [1.0, 2.0, 3.0, 4.0]);
        let e = parse_q("1,-2,3,4").unwrap_err();
        assert!(
            e.message.contains("--q") && e.message.contains("h'"),
            "{}",
            e.message
        );
        assert_eq!(e.status, 2);
        assert!(
            parse_q("1,2,3")
                .unwrap_err()
                .message
                .contains("four weights")
        );
        assert!(
            parse_q("0,0,0,0")
                .unwrap_err()
                .message
                .contains("at least one")
        );
        assert!(parse_q("1,x,3,4").unwrap_err().message.contains("`x`"));
    }
}
