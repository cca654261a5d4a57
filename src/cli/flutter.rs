//! `flutterlab flutter`: p-method flutter speeds of the linearised section, per aerodynamic
//! model, with an optional V-g / V-f table.

use super::{CliError, emit, load_profile};
use crate::model::aero::MAX_LAG_STATES;
use crate::model::flutter::{self, FlutterAnalysis, SpeedRange};
use crate::model::{AeroKind, AeroModel, MomentForm, Profile};
use clap::Args;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Flutter speed and frequency by the p-method (linear stiffness, viscous damping).
#[derive(Debug, Args)]
pub struct FlutterArgs {
    /// Parameter profile (TOML) [default: profiles/nata2.toml, the built-in copy when that
    /// file is not in the working directory; with --controller profiles/nata2-flap.toml].
    #[arg(long, value_name = "PATH")]
    pub profile: Option<PathBuf>,
    /// Aerodynamic model: quasi-static, quasi-steady, unsteady, peters, section-6.2, or all.
    #[arg(long, value_name = "M", default_value = "all")]
    pub model: String,
    /// Peters inflow states N (1 to 12), for the peters model [default: 6].
    #[arg(long, value_name = "N")]
    pub lag_states: Option<usize>,
    /// Speed grid FROM:TO:STEP in profile units (default 0.1:30:0.05 m/s, or 0.01:4:0.005
    /// for nondimensional profiles).
    #[arg(long, value_name = "FROM:TO:STEP", allow_hyphen_values = true)]
    pub speeds: Option<String>,
    /// Circulatory moment: geometric (b*(1/2+a)*L) or cm-alpha (measured CM_alpha).
    #[arg(long, value_name = "FORM", default_value = "geometric")]
    pub moment: String,
    /// Also print the V-g / V-f table (frequency and damping of every oscillatory mode at
    /// every speed).
    #[arg(long)]
    pub table: bool,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
    /// A controller file (docs/CONTROL.md): the closed loop's flutter speed (its spectral
    /// radius crossing 1 over speed, the plant linearised at each speed with the controller's
    /// gains fixed), next to the open loop's; with --table the closed loop's V-g table too.
    #[arg(long, value_name = "C.toml")]
    pub controller: Option<PathBuf>,
    /// With --controller: the loop's own delay, ms (the servo's pure delay from the profile
    /// is added) [default: 1].
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub delay_ms: Option<f64>,
}

/// Parses `FROM:TO:STEP` into a checked speed range.
pub fn parse_speeds(text: &str) -> Result<SpeedRange, CliError> {
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() != 3 {
        return Err(CliError::usage(format!(
            "--speeds: expected FROM:TO:STEP (three numbers separated by colons), got `{text}`"
        )));
    }
    let mut v = [0.0; 3];
    for (slot, (name, part)) in v.iter_mut().zip(["FROM", "TO", "STEP"].iter().zip(&parts)) {
        *slot = part.trim().parse::<f64>().map_err(|_| {
            CliError::usage(format!(
                "--speeds: {name} `{part}` in `{text}` is not a number (expected FROM:TO:STEP)"
            ))
        })?;
    }
    SpeedRange::new(v[0], v[1], v[2]).map_err(|e| CliError::usage(format!("--speeds: {e}")))
}

fn parse_moment(text: &str) -> Result<MomentForm, CliError> {
    match text {
        "geometric" => Ok(MomentForm::Geometric),
        "cm-alpha" => Ok(MomentForm::CmAlpha),
        _ => Err(CliError::usage(format!(
            "--moment: unknown moment form `{text}`; expected geometric or cm-alpha"
        ))),
    }
}

fn parse_models(text: &str) -> Result<Vec<AeroKind>, CliError> {
    if text == "all" {
        return Ok(AeroKind::ALL.to_vec());
    }
    text.parse::<AeroKind>()
        .map(|k| vec![k])
        .map_err(|e| CliError::usage(format!("--model: {e}, or all")))
}

/// The checked options of one invocation.
pub(super) struct Plan {
    pub(super) models: Vec<AeroModel>,
    pub(super) range: SpeedRange,
}

pub(super) fn plan(args: &FlutterArgs, profile: &Profile) -> Result<Plan, CliError> {
    let kinds = parse_models(&args.model)?;
    let lag_states = args
        .lag_states
        .unwrap_or(crate::model::aero::DEFAULT_LAG_STATES);
    if !(1..=MAX_LAG_STATES).contains(&lag_states) {
        return Err(CliError::usage(format!(
            "--lag-states: N = {lag_states} is out of range; use 1 to {MAX_LAG_STATES}"
        )));
    }
    if args.lag_states.is_some() && !kinds.contains(&AeroKind::Peters) {
        return Err(CliError::usage(format!(
            "--lag-states sets the peters model's inflow states; --model {} has none",
            args.model
        )));
    }
    let moment = parse_moment(&args.moment)?;
    let range = match &args.speeds {
        Some(s) => parse_speeds(s)?,
        None => flutter::default_range(profile),
    };
    let models = kinds
        .into_iter()
        .map(|kind| AeroModel {
            kind,
            lag_states,
            moment,
        })
        .collect();
    Ok(Plan { models, range })
}

fn num(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!(x))
}

fn table_json(a: &FlutterAnalysis) -> Value {
    let t = &a.table;
    let rows: Vec<Value> = (0..t.speeds.len())
        .map(|i| {
            let modes: Vec<Value> = t
                .row(i)
                .map(|p| {
                    json!({
                        "mode": p.mode,
                        "structural": p.mode < t.structural,
                        "frequency_hz": p.frequency_hz,
                        "real_part": p.real_part,
                        "real_over_omega_alpha": p.real_over_omega_alpha,
                        "damping_ratio": p.damping_ratio,
                    })
                })
                .collect();
            json!({ "speed": t.speeds[i], "modes": modes })
        })
        .collect();
    Value::Array(rows)
}

pub(super) fn result_json(a: &FlutterAnalysis, with_table: bool) -> Value {
    let f = a.flutter.as_ref();
    let mut v = json!({
        "model": a.model.kind.name(),
        "lag_states": (a.model.kind == AeroKind::Peters).then_some(a.model.lag_states),
        "moment": match a.model.moment {
            MomentForm::Geometric => "geometric",
            MomentForm::CmAlpha => "cm-alpha",
        },
        "flutter_speed": num(f.map(|r| r.flutter_speed)),
        "reduced_speed": num(f.map(|r| r.reduced_speed)),
        "frequency_hz": num(f.map(|r| r.frequency_hz)),
        "frequency_ratio": num(f.map(|r| r.frequency_ratio)),
        "flutter_mode": f.map_or(Value::Null, |r| json!(r.mode)),
        "divergence_speed": num(a.divergence.map(|d| d.divergence_speed)),
        "unstable_at_start": a.unstable_at_start,
    });
    if with_table {
        v["table"] = table_json(a);
    }
    v
}

pub(super) fn fmt_opt(v: Option<f64>, width: usize, prec: usize) -> String {
    match v {
        Some(x) => format!("{x:>width$.prec$}"),
        None => format!("{:>width$}", "-"),
    }
}

fn human(
    profile: &Profile,
    range: &SpeedRange,
    results: &[FlutterAnalysis],
    table: bool,
) -> String {
    let unit = if profile.nondimensional {
        "U/(b w_a)"
    } else {
        "m/s"
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: p-method, speeds {}..{} {unit} step {} (linear stiffness, viscous damping)",
        profile.name, range.from, range.to, range.step
    );
    let w = results
        .iter()
        .map(|a| a.model.label().len())
        .max()
        .unwrap_or(0)
        .max(12);
    let _ = writeln!(
        s,
        "{:<w$} {:>10} {:>12} {:>10} {:>9} {:>10}",
        "model", "U_F", "U_F/(b w_a)", "f_F (Hz)", "W_F/w_a", "U_div",
    );
    for a in results {
        let f = a.flutter.as_ref();
        let _ = writeln!(
            s,
            "{:<w$} {} {} {} {} {}",
            a.model.label(),
            fmt_opt(f.map(|r| r.flutter_speed), 10, 3),
            fmt_opt(f.map(|r| r.reduced_speed), 12, 4),
            fmt_opt(f.map(|r| r.frequency_hz), 10, 4),
            fmt_opt(f.map(|r| r.frequency_ratio), 9, 4),
            fmt_opt(a.divergence.map(|d| d.divergence_speed), 10, 3),
        );
    }
    let _ = writeln!(
        s,
        "U_F flutter and U_div divergence speeds in {unit}; -: no crossing in the range"
    );
    for a in results.iter().filter(|a| a.unstable_at_start) {
        let _ = writeln!(
            s,
            "warning: {} is already unstable at {} {unit}; start the range lower",
            a.model.label(),
            range.from
        );
    }
    if table {
        for a in results {
            let t = &a.table;
            let _ = writeln!(
                s,
                "\nV-g / V-f table, {}: f = Im(lambda)/2pi (Hz), Re/w_a = Re(lambda)/omega_alpha \
                 (positive grows), zeta = -Re/|lambda|",
                a.model.label()
            );
            if t.structural > 0 {
                let _ = writeln!(
                    s,
                    "modes 0..{}: structural (nearest the wind-off modes); higher: aerodynamic",
                    t.structural - 1
                );
            }
            let mut head = format!("{:>10}", format!("U ({unit})"));
            for m in &t.modes {
                let _ = write!(
                    head,
                    " | {:>9} {:>10} {:>9}",
                    format!("f{m} (Hz)"),
                    format!("Re{m}/w_a"),
                    format!("zeta{m}")
                );
            }
            let _ = writeln!(s, "{head}");
            for i in 0..t.speeds.len() {
                let mut line = format!("{:>10.4}", t.speeds[i]);
                for p in t.row(i) {
                    let _ = write!(
                        line,
                        " | {:>9.4} {:>10.5} {:>9.5}",
                        p.frequency_hz, p.real_over_omega_alpha, p.damping_ratio
                    );
                }
                let _ = writeln!(s, "{line}");
            }
        }
    }
    s
}

/// Runs the subcommand.
pub fn run(args: FlutterArgs) -> Result<(), CliError> {
    if args.controller.is_some() {
        return run_controlled(args);
    }
    if args.delay_ms.is_some() {
        return Err(CliError::usage(
            "--delay-ms: applies with --controller only",
        ));
    }
    let profile = load_profile(
        args.profile
            .as_deref()
            .unwrap_or(std::path::Path::new(super::DEFAULT_PROFILE)),
    )?;
    let plan = plan(&args, &profile)?;
    let mut results = Vec::with_capacity(plan.models.len());
    for model in &plan.models {
        let a = flutter::analyze(&profile, *model, &plan.range)
            .map_err(|e| CliError::failure(format!("{}: {e}", model.label())))?;
        results.push(a);
    }
    if args.json {
        let list: Vec<Value> = results.iter().map(|a| result_json(a, args.table)).collect();
        let text = serde_json::to_string_pretty(&Value::Array(list))
            .map_err(|e| CliError::failure(format!("cannot serialise JSON: {e}")))?;
        emit(&format!("{text}\n"))
    } else {
        emit(&human(&profile, &plan.range, &results, args.table))
    }
}

/// Whether a closed loop's loss of stability is a flutter (an oscillatory pole leaves the
/// unit circle) or a divergence (a real pole through z = 1).
fn crossing_kind(pole: Option<crate::control::flutter::Pole>) -> &'static str {
    match pole {
        Some(p) if p.z.im.abs() > 1e-12 && p.frequency_hz > 1e-9 => "flutter",
        Some(p) if p.z.re > 0.0 => "divergence",
        Some(_) => "oscillation at the Nyquist frequency",
        None => "none",
    }
}

fn opt(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!(x))
}

/// `flutterlab flutter --controller C.toml`: the closed loop next to the open loop.
fn run_controlled(args: FlutterArgs) -> Result<(), CliError> {
    use crate::model::flutter;
    let path = args.controller.clone().expect("called with --controller");
    use super::control::{DEFAULT_FLAP_PROFILE, load_controller, load_flap_profile, loop_delay_s};
    use super::runner;
    use crate::session::control_analysis as ca;
    let file = load_controller(&path, "--controller")?;
    let profile_path = args
        .profile
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_FLAP_PROFILE));
    let profile = load_flap_profile(&profile_path)?;
    ca::check_file(&profile, &file)
        .map_err(|e| CliError::usage(format!("{}: --controller: {e}", path.display())))?;
    let delay = loop_delay_s(args.delay_ms)?;
    let plan = plan(&args, &profile)?;
    let speeds: Vec<f64> = plan.range.speeds().collect();
    let servo = profile.flap.as_ref().map_or(0.0, |f| f.servo_delay_s);
    let mut out = Vec::new();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: p-method, speeds {}..{} m/s step {} (linear stiffness, viscous damping)",
        profile.name, plan.range.from, plan.range.to, plan.range.step
    );
    let _ = writeln!(
        s,
        "closed loop: {} ({}, designed at {} m/s, {} Hz), loop delay {:.1} ms + servo {:.1} ms; \
         the plant linearised at each speed, the gains fixed",
        path.display(),
        file.kind.name(),
        runner::num(file.design_speed_m_s),
        runner::num(file.sample_rate_hz),
        delay * 1e3,
        servo * 1e3
    );
    let _ = writeln!(
        s,
        "{:<12} {:>10} {:>10} | {:>10} {:>10} {:<11} {:>9}",
        "model", "open U_F", "f_F (Hz)", "closed U", "f (Hz)", "kind", "change"
    );
    let mut tables = String::new();
    for model in &plan.models {
        let open = flutter::analyze(&profile, *model, &plan.range)
            .map_err(|e| CliError::failure(format!("{}: {e}", model.label())))?;
        let closed = ca::closed_loop_flutter(&profile, *model, &file, delay, &speeds)
            .map_err(|e| CliError::failure(format!("{}: closed loop: {e}", model.label())))?;
        let open_u = open.flutter.as_ref().map(|f| f.flutter_speed);
        let closed_u = closed.crossing.speed;
        let kind = crossing_kind(closed.pole);
        let change = match (open_u, closed_u) {
            (Some(o), Some(c)) if !closed.crossing.unstable_at_start => Some(100.0 * (c - o) / o),
            _ => None,
        };
        let _ = writeln!(
            s,
            "{:<12} {} {} | {} {} {:<11} {}",
            model.label(),
            fmt_opt(open_u, 10, 3),
            fmt_opt(open.flutter.as_ref().map(|f| f.frequency_hz), 10, 4),
            fmt_opt(closed_u, 10, 3),
            fmt_opt(closed.pole.map(|p| p.frequency_hz), 10, 4),
            kind,
            match change {
                Some(c) => format!("{c:>+8.1} %"),
                None => format!("{:>9}", "-"),
            }
        );
        if closed.crossing.unstable_at_start {
            let _ = writeln!(
                s,
                "warning: the closed loop is already unstable at {} m/s",
                plan.range.from
            );
        }
        let mut v = result_json(&open, args.table);
        let mut closed_json = json!({
            "stability_speed": opt(closed_u),
            "kind": kind,
            "flutter_speed": opt(closed_u.filter(|_| kind == "flutter")),
            "frequency_hz": opt(closed.pole.map(|p| p.frequency_hz)),
            "unstable_at_start": closed.crossing.unstable_at_start,
            "change_percent": opt(change),
            "delay_s": closed.delay_s,
        });
        if args.table {
            let t = &open.table;
            let start: Vec<nalgebra::Complex<f64>> = (0..t.structural)
                .map(|m| {
                    let e = t.eigenvalue(0, m);
                    if e.im < 0.0 { e.conj() } else { e }
                })
                .collect();
            let rows = ca::closed_loop_table(&profile, *model, &file, delay, &speeds, &start)
                .map_err(|e| CliError::failure(format!("{}: closed loop: {e}", model.label())))?;
            let _ = writeln!(
                tables,
                "\nV-g / V-f table, {}: open loop (p-method) | closed loop (the structural \
                 modes followed from the open loop's at {} m/s); f (Hz), zeta",
                model.label(),
                plan.range.from
            );
            let mut head = format!("{:>10}", "U (m/s)");
            for m in 0..t.structural {
                let _ = write!(
                    head,
                    " | {:>9} {:>9}",
                    format!("f{m} open"),
                    format!("zeta{m}")
                );
            }
            for m in 0..t.structural {
                let _ = write!(
                    head,
                    " | {:>9} {:>9}",
                    format!("f{m} closed"),
                    format!("zeta{m}")
                );
            }
            let _ = writeln!(tables, "{head}");
            let mut json_rows = Vec::with_capacity(rows.len());
            for (i, row) in rows.iter().enumerate() {
                let mut line = format!("{:>10.4}", t.speeds[i]);
                for p in t.row(i).take(t.structural) {
                    let _ = write!(line, " | {:>9.4} {:>9.5}", p.frequency_hz, p.damping_ratio);
                }
                let mut modes = Vec::new();
                for (m, p) in row.iter().enumerate() {
                    match p {
                        Some(p) => {
                            let _ =
                                write!(line, " | {:>9.4} {:>9.5}", p.frequency_hz, p.damping_ratio);
                            modes.push(json!({
                                "mode": m,
                                "frequency_hz": p.frequency_hz,
                                "damping_ratio": p.damping_ratio,
                                "real_part": p.s.re,
                                "modulus": p.z.norm(),
                            }));
                        }
                        None => {
                            let _ = write!(line, " | {:>9} {:>9}", "-", "-");
                            modes.push(json!({ "mode": m }));
                        }
                    }
                }
                let _ = writeln!(tables, "{line}");
                json_rows.push(json!({ "speed": t.speeds[i], "modes": modes }));
            }
            closed_json["table"] = Value::Array(json_rows);
        }
        v["closed_loop"] = closed_json;
        out.push(v);
    }
    let _ = writeln!(
        s,
        "closed U: where the closed loop's spectral radius reaches 1 (kind: flutter, an \
         oscillatory pole; divergence, a real one); -: stable over the range"
    );
    s.push_str(&tables);
    if args.json {
        let doc = json!({
            "controller": path.display().to_string(),
            "profile": profile_path.display().to_string(),
            "delay_s": delay + servo,
            "models": out,
        });
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&doc).expect("JSON serialises")
        ))
    } else {
        emit(&s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_parse_and_name_the_bad_part() {
        let r = parse_speeds("1:20:0.5").unwrap();
        assert_eq!((r.from, r.to, r.step), (1.0, 20.0, 0.5));
        let e = parse_speeds("a:b:c").unwrap_err();
        assert!(
            e.message.contains("--speeds") && e.message.contains("FROM `a`"),
            "{}",
            e.message
        );
        assert_eq!(e.status, 2);
        let e = parse_speeds("1:2").unwrap_err();
        assert!(e.message.contains("FROM:TO:STEP"), "{}", e.message);
        let e = parse_speeds("5:3:0.1").unwrap_err();
        assert!(e.message.contains("less than TO"), "{}", e.message);
        let e = parse_speeds("1:3:-0.1").unwrap_err();
        assert!(e.message.contains("STEP must be positive"), "{}", e.message);
    }

    #[test]
    fn models_and_moments_parse() {
        assert_eq!(parse_models("all").unwrap().len(), 5);
        assert_eq!(parse_models("peters").unwrap(), vec![AeroKind::Peters]);
        let e = parse_models("vortex").unwrap_err();
        assert!(
            e.message
                .starts_with("--model: unknown aerodynamic model `vortex`")
        );
        assert_eq!(parse_moment("cm-alpha").unwrap(), MomentForm::CmAlpha);
        assert!(parse_moment("x").unwrap_err().message.contains("--moment"));
    }
}
