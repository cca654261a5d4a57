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
    let lead_s = match args.sniffer_lead_ms {
        None => 0.0,
        Some(ms) if ms.is_finite() && (0.0..=1000.0).contains(&ms) => ms * 1e-3,
        Some(ms) => {
            return Err(CliError::usage(format!(
                "--sniffer-lead-ms: must be between 0 and 1000 ms, got {}",
                runner::num(ms)
            )));
        }
    };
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
