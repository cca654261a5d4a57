//! gust-response --predict --controller: the closed loop's linear gust response (feedback
//! and sniffer feed-forward, `session::control_analysis::gust_prediction`) next to the open
//! loop's, and a 1-cos gust's peak plunge both ways.

use super::*;
use crate::cli::control::{DEFAULT_FLAP_PROFILE, load_controller, load_flap_profile, loop_delay_s};
use crate::session::control_analysis::{self as ca, GustPrediction};

fn db(ratio: f64) -> f64 {
    20.0 * ratio.log10()
}

fn prediction_json(g: &GustPrediction, amp_rad: f64) -> Value {
    let (open, closed) = g.peak_plunge();
    let points: Vec<Value> = g
        .open
        .iter()
        .zip(&g.closed)
        .map(|(o, c)| {
            json!({
                "frequency_hz": o.frequency_hz,
                "open_plunge_m_per_rad": o.plunge.norm(),
                "closed_plunge_m_per_rad": c.plunge.norm(),
                "open_pitch_rad_per_rad": o.pitch.norm(),
                "closed_pitch_rad_per_rad": c.pitch.norm(),
                "closed_flap_rad_per_rad": c.flap.norm(),
                "open_plunge_amplitude_m": o.plunge.norm() * amp_rad,
                "closed_plunge_amplitude_m": c.plunge.norm() * amp_rad,
                "closed_flap_amplitude_rad": c.flap.norm() * amp_rad,
            })
        })
        .collect();
    let ratio = (closed > 0.0).then(|| open / closed);
    json!({
        "gust_model": g.gust.name(),
        "open_stable": g.open_rho < 1.0,
        "closed_stable": g.closed_rho < 1.0,
        "open_spectral_radius": g.open_rho,
        "closed_spectral_radius": g.closed_rho,
        "peak_plunge_open_m_per_rad": open,
        "peak_plunge_closed_m_per_rad": closed,
        "peak_reduction_factor": ratio,
        "peak_reduction_db": ratio.map(db),
        "one_cos": {
            "length_s": g.one_cos_length_s,
            "amplitude_deg": amp_rad.to_degrees(),
            "open_peak_plunge_m": g.one_cos_open_peak_m * amp_rad,
            "closed_peak_plunge_m": g.one_cos_closed_peak_m * amp_rad,
            "reduction_percent": (g.one_cos_open_peak_m > 0.0)
                .then(|| 100.0 * (1.0 - g.one_cos_closed_peak_m / g.one_cos_open_peak_m)),
            "closed_peak_flap_rad": g.one_cos_closed_flap_peak_rad * amp_rad,
        },
        "points": points,
    })
}

/// `--sniffer-lead-ms` checked, in s (0 where not given).
fn sniffer_lead_s(args: &GustResponseArgs) -> Result<f64, CliError> {
    match args.sniffer_lead_ms {
        None => Ok(0.0),
        Some(ms) if ms.is_finite() && (0.0..=1000.0).contains(&ms) => Ok(ms * 1e-3),
        Some(ms) => Err(CliError::usage(format!(
            "--sniffer-lead-ms: must be between 0 and 1000 ms, got {}",
            runner::num(ms)
        ))),
    }
}

/// Refuses the flags that apply with `--controller` only.
pub(super) fn refuse_controller_flags(args: &GustResponseArgs) -> Result<(), CliError> {
    for (set, flag) in [
        (args.delay_ms.is_some(), "--delay-ms"),
        (args.sniffer_lead_ms.is_some(), "--sniffer-lead-ms"),
        (args.one_cos_s.is_some(), "--one-cos-s"),
    ] {
        if set {
            return Err(CliError::usage(format!(
                "{flag}: applies with --controller only"
            )));
        }
    }
    Ok(())
}

/// Runs `gust-response --predict --controller C.toml`.
pub fn predict_controlled(args: &GustResponseArgs, controller: &Path) -> Result<(), CliError> {
    if args.method != "linear" {
        return Err(CliError::usage(
            "--method: with --controller the prediction is linear (the discrete closed loop); \
             --method simulation is not available with it",
        ));
    }
    let file = load_controller(controller, "--controller")?;
    let profile_path = args
        .sim_flags
        .profile
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_FLAP_PROFILE));
    let profile = load_flap_profile(&profile_path)?;
    ca::check_file(&profile, &file)
        .map_err(|e| CliError::usage(format!("{}: --controller: {e}", controller.display())))?;
    let plan = response_plan(args, &profile)?;
    let delay = loop_delay_s(args.delay_ms)?;
    let lead_s = sniffer_lead_s(args)?;
    if let Some(l) = args.one_cos_s
        && !(l.is_finite() && l > 0.0 && l <= 60.0)
    {
        return Err(CliError::usage(format!(
            "--one-cos-s: the 1-cos gust's length must be > 0 and at most 60 s, got {}",
            runner::num(l)
        )));
    }
    let aero = plan.models[0].aero;
    let mut preds = Vec::with_capacity(plan.models.len());
    for m in &plan.models {
        preds.push(
            ca::gust_prediction(
                &profile,
                aero,
                m.gust,
                &file,
                plan.speed,
                &plan.freqs_hz,
                delay,
                lead_s,
                args.one_cos_s,
            )
            .map_err(|e| CliError::failure(format!("gust model {}: {e}", m.gust.name())))?,
        );
    }
    let limit = file.limits.deflection_rad;
    let amp = plan.amp_rad;
    if args.table.json {
        let v = json!({
            "profile": profile_path.display().to_string(),
            "controller": controller.display().to_string(),
            "model": aero.label(),
            "method": "linear",
            "speed_m_s": plan.speed,
            "amplitude_deg": amp.to_degrees(),
            "delay_s": preds.first().map_or(delay, |p| p.delay_s),
            "sniffer_lead_s": lead_s,
            "models": preds.iter().map(|g| prediction_json(g, amp)).collect::<Vec<_>>(),
        });
        return emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("JSON serialises")
        ));
    }
    use crate::report::table::{Column, Table};
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} | linear stiffness, viscous damping | U = {} m/s | gust amplitude {} deg | closed \
         loop: {} ({}), loop delay {:.1} ms with the servo's, sniffer lead {} ms",
        aero.label(),
        plan.speed,
        amp.to_degrees(),
        controller.display(),
        file.kind.name(),
        preds.first().map_or(delay, |p| p.delay_s) * 1e3,
        runner::num(lead_s * 1e3)
    );
    for g in &preds {
        let (open, closed) = g.peak_plunge();
        let _ = writeln!(s, "\ngust model {}:", g.gust);
        if g.open_rho >= 1.0 || g.closed_rho >= 1.0 {
            let _ = writeln!(
                s,
                "warning: the {} loop is unstable here (spectral radius {:.5}): no steady response",
                if g.closed_rho >= 1.0 {
                    "closed"
                } else {
                    "open"
                },
                g.open_rho.max(g.closed_rho)
            );
        }
        let mut tab = Table::new(vec![
            Column::right(7),
            Column::right(11).gap(2),
            Column::right(11),
            Column::right(8),
            Column::right(10).gap(2),
            Column::right(10),
            Column::right(9).gap(2),
        ]);
        tab.row(&[
            "f Hz",
            "open h mm",
            "closed h mm",
            "dB",
            "open a deg",
            "closed a",
            "flap deg",
        ]);
        let mut saturates = false;
        for (o, c) in g.open.iter().zip(&g.closed) {
            let (ho, hc) = (o.plunge.norm(), c.plunge.norm());
            saturates |= c.flap.norm() * amp > limit;
            tab.row(&[
                format!("{:.3}", o.frequency_hz),
                format!("{:.4}", ho * amp * 1e3),
                format!("{:.4}", hc * amp * 1e3),
                if ho > 0.0 && hc > 0.0 {
                    format!("{:+.1}", db(hc / ho))
                } else {
                    "-".into()
                },
                format!("{:.4}", (o.pitch.norm() * amp).to_degrees()),
                format!("{:.4}", (c.pitch.norm() * amp).to_degrees()),
                format!("{:.4}", (c.flap.norm() * amp).to_degrees()),
            ]);
        }
        s.push_str(&tab.render());
        if closed > 0.0 {
            let _ = writeln!(
                s,
                "peak plunge: open {:.4} mm, closed {:.4} mm: {:.2}x lower ({:.1} dB)",
                open * amp * 1e3,
                closed * amp * 1e3,
                open / closed,
                db(open / closed)
            );
        }
        let _ = writeln!(
            s,
            "1-cos gust of {:.3} s, {} deg: peak plunge open {:.4} mm, closed {:.4} mm ({:.1} % \
             lower), peak flap {:.3} deg",
            g.one_cos_length_s,
            amp.to_degrees(),
            g.one_cos_open_peak_m * amp * 1e3,
            g.one_cos_closed_peak_m * amp * 1e3,
            if g.one_cos_open_peak_m > 0.0 {
                100.0 * (1.0 - g.one_cos_closed_peak_m / g.one_cos_open_peak_m)
            } else {
                0.0
            },
            (g.one_cos_closed_flap_peak_rad * amp).to_degrees()
        );
        if saturates || g.one_cos_closed_flap_peak_rad * amp > limit {
            let _ = writeln!(
                s,
                "warning: the flap would pass its {:.1} deg limit at this amplitude: the linear \
                 prediction does not hold there",
                limit.to_degrees()
            );
        }
    }
    emit(&s)
}

/// One frequency of `gust-response --sim --controller`: the simulator's measured plunge per
/// gust angle open and closed loop, and the linear prediction of both.
struct SimPair {
    frequency_hz: f64,
    open: MeasuredPlunge,
    closed: MeasuredPlunge,
    predicted_open_m_per_rad: f64,
    predicted_closed_m_per_rad: f64,
}

/// A measured plunge per gust angle, m/rad: resolved, or below its floor (then the floor is
/// an upper bound on it).
#[derive(Clone, Copy)]
struct MeasuredPlunge {
    value: f64,
    resolved: bool,
    floor: f64,
}

impl MeasuredPlunge {
    fn of(p: &gs::GustPoint) -> MeasuredPlunge {
        MeasuredPlunge {
            value: p.plunge_per_gust_m_per_rad,
            resolved: p.plunge_resolved,
            floor: p.plunge_floor_m_per_rad,
        }
    }
    /// The value, or the floor where it is not resolved (an upper bound).
    fn bound(&self) -> f64 {
        if self.resolved {
            self.value
        } else {
            self.floor.max(self.value)
        }
    }
    fn json(&self) -> Value {
        json!({
            "plunge_per_gust_m_per_rad": self.value,
            "resolved": self.resolved,
            "floor_m_per_rad": self.floor,
        })
    }
}

/// Runs `gust-response --sim --controller C.toml`: the gust sweep on the simulator twice on
/// the same plan and noise seed, the flap held at centre and then the controller armed from
/// the start, with the linear closed-loop prediction beside each frequency; the measured peak
/// plunge's reduction against the predicted one, and what the flap did.
pub fn sim_controlled(args: &GustResponseArgs, controller: &Path) -> Result<(), CliError> {
    for (set, flag) in [
        (args.svg.is_some(), "--svg"),
        (args.table.csv.is_some(), "--csv"),
        (args.one_cos_s.is_some(), "--one-cos-s"),
    ] {
        if set {
            return Err(CliError::usage(format!(
                "{flag}: not with --sim --controller (its table and --json give both loops; \
                 the 1-cos gust is --predict's)"
            )));
        }
    }
    let profile_path = args
        .sim_flags
        .profile
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_FLAP_PROFILE));
    let profile = load_flap_profile(&profile_path)?;
    let file = crate::cli::control::controller_for(controller, "--controller", &profile)?;
    let Some(speed) = args.speed else {
        return Err(CliError::usage(
            "--speed: the tunnel speed in m/s is required",
        ));
    };
    let delay = loop_delay_s(args.delay_ms)?;
    let lead_s = sniffer_lead_s(args)?;
    let mut setup = sweep_setup(args, &profile, speed)?;
    // The locked wing's gust lift is the open loop's: with the flap moving it is not the
    // wing's alone.
    setup.plan.locked_lift = false;
    let model = setup.model;
    let out_plan = args
        .out
        .as_ref()
        .map(|p| super::plan_file(p, args.table.force, "--out"))
        .transpose()?;
    let pred = ca::gust_prediction(
        &profile,
        model.aero,
        model.gust,
        &file,
        speed,
        &setup.plan.freqs_hz,
        delay,
        lead_s,
        None,
    )
    .map_err(|e| CliError::failure(format!("{}: {e}", controller.display())))?;
    if pred.closed_rho >= 1.0 {
        return Err(CliError::failure(format!(
            "{}: the closed loop is unstable at {speed} m/s (spectral radius {:.5}): it has no \
             steady gust response to measure",
            controller.display(),
            pred.closed_rho
        )));
    }
    let start = Instant::now();
    let (open, open_s, _) = sweep_on_sim(args, &profile, model, &setup.plan, None, None)?;
    let lp = file
        .build_loop()
        .map_err(|e| CliError::usage(format!("{}: --controller: {e}", controller.display())))?;
    let closed_loop = crate::session::closed_loop::ClosedLoop::new(
        lp,
        crate::session::closed_loop::Measuring::from_profile(&profile),
        0.0,
        1.0 / profile.rig.sample_rate_hz,
    );
    let out = out_plan.zip(args.out.as_deref());
    let (closed, closed_s, figures) =
        sweep_on_sim(args, &profile, model, &setup.plan, out, Some(closed_loop))?;
    let wall_s = start.elapsed().as_secs_f64();
    let figures = figures.unwrap_or_default();
    let pairs: Vec<SimPair> = open
        .points()
        .iter()
        .zip(closed.points())
        .zip(pred.open.iter().zip(&pred.closed))
        .map(|((o, c), (po, pc))| SimPair {
            frequency_hz: o.frequency_hz,
            open: MeasuredPlunge::of(o),
            closed: MeasuredPlunge::of(c),
            predicted_open_m_per_rad: po.plunge.norm(),
            predicted_closed_m_per_rad: pc.plunge.norm(),
        })
        .collect();
    if pairs.len() != setup.plan.freqs_hz.len() {
        return Err(CliError::failure(format!(
            "the sweeps measured {} and {} of the {} frequencies: no comparison",
            open.points().len(),
            closed.points().len(),
            setup.plan.freqs_hz.len()
        )));
    }
    let open_peak = pairs
        .iter()
        .filter(|p| p.open.resolved)
        .map(|p| p.open.value)
        .fold(f64::NAN, f64::max);
    if !open_peak.is_finite() {
        return Err(CliError::failure(
            "the open loop's plunge was not resolved at any frequency (a larger --amp-deg?): \
             no reduction to measure",
        ));
    }
    // The closed loop's peak: where a point is below its floor, the floor bounds it, and the
    // reduction is then a lower bound.
    let closed_peak = pairs.iter().map(|p| p.closed.bound()).fold(0.0, f64::max);
    let closed_bounded = pairs
        .iter()
        .any(|p| !p.closed.resolved && p.closed.bound() >= closed_peak);
    let measured_factor = (closed_peak > 0.0).then(|| open_peak / closed_peak);
    let (p_open, p_closed) = pred.peak_plunge();
    let predicted_factor = (p_closed > 0.0).then(|| p_open / p_closed);
    let amp = setup.plan.amp_rad;
    if args.table.json {
        let points: Vec<Value> = pairs
            .iter()
            .map(|p| {
                json!({
                    "frequency_hz": p.frequency_hz,
                    "open": p.open.json(),
                    "closed": p.closed.json(),
                    "predicted_open_plunge_m_per_rad": p.predicted_open_m_per_rad,
                    "predicted_closed_plunge_m_per_rad": p.predicted_closed_m_per_rad,
                })
            })
            .collect();
        let v = json!({
            "profile": profile_path.display().to_string(),
            "controller": controller.display().to_string(),
            "source": "sim",
            "model": model.aero.label(),
            "stiffness": model.stiffness.name(),
            "damping": model.damping.name(),
            "gust_model": model.gust.name(),
            "seed": args.sim_flags.seed.unwrap_or(profile.sensors.noise_seed),
            "speed_m_s": speed,
            "amplitude_deg": amp.to_degrees(),
            "delay_s": pred.delay_s,
            "sniffer_lead_s": lead_s,
            "points": points,
            "peak_plunge_open_m_per_rad": open_peak,
            "peak_plunge_closed_m_per_rad": closed_peak,
            "peak_closed_is_upper_bound": closed_bounded,
            "peak_reduction_factor": measured_factor,
            "peak_reduction_db": measured_factor.map(db),
            "predicted_peak_reduction_factor": predicted_factor,
            "flap_max_rad": figures.flap_max_rad,
            "flap_rate_max_rad_s": figures.flap_rate_max_rad_s,
            "saturated_s": figures.saturated_s,
            "sim_time_s": open_s + closed_s,
            "wall_s": wall_s,
        });
        return emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("JSON serialises")
        ));
    }
    use crate::report::table::{Column, Table};
    let mut s = String::new();
    let _ = writeln!(
        s,
        "gust response at {speed} m/s on the simulator: {} ({} stiffness, {} damping, {} gust \
         lift), gust {} deg; closed loop: {} ({}) armed from the start, open loop: the flap \
         at centre",
        model.aero.label(),
        model.stiffness.name(),
        model.damping.name(),
        model.gust.name(),
        amp.to_degrees(),
        controller.display(),
        file.kind.name(),
    );
    let mut tab = Table::new(vec![
        Column::right(7),
        Column::right(10).gap(2),
        Column::right(10),
        Column::right(10).gap(2),
        Column::right(10),
    ]);
    tab.row(&["f Hz", "open h mm", "closed h", "pred open", "pred closed"]);
    let mm = |m: &MeasuredPlunge| {
        if m.resolved {
            format!("{:.4}", m.value * amp * 1e3)
        } else {
            format!("<{:.4}", m.bound() * amp * 1e3)
        }
    };
    for p in &pairs {
        tab.row(&[
            format!("{:.3}", p.frequency_hz),
            mm(&p.open),
            mm(&p.closed),
            format!("{:.4}", p.predicted_open_m_per_rad * amp * 1e3),
            format!("{:.4}", p.predicted_closed_m_per_rad * amp * 1e3),
        ]);
    }
    s.push_str(&tab.render());
    match measured_factor {
        Some(f) => {
            let _ = writeln!(
                s,
                "peak plunge measured: open {:.4} mm, closed {}{:.4} mm: {}{:.2}x lower \
                 ({}{:.1} dB); predicted {}",
                open_peak * amp * 1e3,
                if closed_bounded { "below " } else { "" },
                closed_peak * amp * 1e3,
                if closed_bounded { "at least " } else { "" },
                f,
                if closed_bounded { "at least " } else { "" },
                db(f),
                predicted_factor.map_or("-".to_string(), |f| format!("{f:.2}x"))
            );
        }
        None => {
            let _ = writeln!(s, "the closed loop's plunge is zero: no ratio");
        }
    }
    let _ = writeln!(
        s,
        "flap: largest {:.2} deg (limit {:.1}), rate {:.1} deg/s (limit {:.1}), saturated {:.3} \
         s | simulated {:.1} s in {:.1} s",
        figures.flap_max_rad.to_degrees(),
        file.limits.deflection_rad.to_degrees(),
        figures.flap_rate_max_rad_s.to_degrees(),
        file.limits.rate_rad_s.to_degrees(),
        figures.saturated_s,
        open_s + closed_s,
        wall_s
    );
    emit(&s)
}
