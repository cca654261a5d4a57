//! gust-response --predict: the model's response to harmonic gusts.

use super::*;

/// One gust lift model's response.
#[derive(Debug, Clone)]
pub struct ModelResponse {
    pub model: ModelConfig,
    pub points: Vec<ResponsePoint>,
    /// The simulated points' extra data (simulation only).
    pub simulated: Option<Vec<SimulatedPoint>>,
    /// The linearised model's stability and slowest decay rate, 1/s.
    pub stable: bool,
    pub slowest_decay_per_s: f64,
}

/// Computes the response of every model of the plan.
pub fn respond(profile: &Profile, plan: &ResponsePlan) -> Result<Vec<ModelResponse>, CliError> {
    let fail = |e: gust::GustResponseError| CliError::failure(e.to_string());
    plan.models
        .iter()
        .map(|&model| {
            let lin_sys = System::new(
                profile,
                ModelConfig::linear(model.aero).with_gust(model.gust),
            );
            let lin: LinearResponse = gust::linear_response(
                &lin_sys,
                plan.speed,
                if plan.method == Method::Linear {
                    &plan.freqs_hz
                } else {
                    &[]
                },
            )
            .map_err(fail)?;
            let (points, simulated) = match plan.method {
                Method::Linear => (lin.points, None),
                Method::Simulation => {
                    let sim_plan = SimPlan {
                        amplitude_rad: plan.amp_rad,
                        settle_s: plan.settle_s,
                        cycles: plan.cycles,
                    };
                    let pts = gust::simulated_response(
                        profile,
                        model,
                        plan.speed,
                        &plan.freqs_hz,
                        &sim_plan,
                    )
                    .map_err(fail)?;
                    (pts.iter().map(|p| p.response).collect(), Some(pts))
                }
            };
            Ok(ModelResponse {
                model,
                points,
                simulated,
                stable: lin.stable,
                slowest_decay_per_s: lin.slowest_decay_per_s,
            })
        })
        .collect()
}

/// Which responses of a point have a phase: all of the linear model's; a simulated one's
/// where the simulated sensors resolve it ([`gust::resolved_by_sensors`]).
fn point_resolved(
    profile: &Profile,
    amp_rad: f64,
    p: &ResponsePoint,
    sim: Option<&SimulatedPoint>,
) -> [bool; 4] {
    match sim {
        Some(_) => gust::resolved_by_sensors(profile, amp_rad, p),
        None => [true; 4],
    }
}

/// The phase where the response is resolved, else none.
fn phase_if(z: nalgebra::Complex<f64>, resolved: bool) -> Option<f64> {
    resolved.then(|| polar(z).phase_deg)
}

fn point_json(
    p: &ResponsePoint,
    amp_rad: f64,
    sim: Option<&SimulatedPoint>,
    resolved: [bool; 4],
) -> Value {
    let (h, a, l, f) = (
        polar(p.plunge),
        polar(p.pitch),
        polar(p.lift),
        polar(p.balance_fy),
    );
    let mut v = json!({
        "frequency_hz": p.frequency_hz,
        "plunge_m_per_rad": h.amplitude,
        "plunge_phase_deg": phase_if(p.plunge, resolved[0]),
        "pitch_rad_per_rad": a.amplitude,
        "pitch_phase_deg": phase_if(p.pitch, resolved[1]),
        "lift_n_per_rad": l.amplitude,
        "lift_phase_deg": phase_if(p.lift, resolved[2]),
        "balance_fy_n_per_rad": f.amplitude,
        "balance_fy_phase_deg": phase_if(p.balance_fy, resolved[3]),
        "plunge_amplitude_m": h.amplitude * amp_rad,
        "pitch_amplitude_rad": a.amplitude * amp_rad,
        "lift_amplitude_n": l.amplitude * amp_rad,
    });
    if let Some(s) = sim {
        let o = v.as_object_mut().expect("an object");
        o.insert("plunge_half_p2p_m".into(), json!(s.plunge_half_p2p_m));
        o.insert("pitch_half_p2p_rad".into(), json!(s.pitch_half_p2p_rad));
        o.insert("plunge_mean_m".into(), json!(s.plunge_mean_m));
        o.insert("pitch_mean_rad".into(), json!(s.pitch_mean_rad));
        o.insert("settle_s".into(), json!(s.settle_s));
        o.insert("fit_s".into(), json!(s.fit_s));
        for (k, name) in ["plunge", "pitch", "lift", "balance_fy"].iter().enumerate() {
            o.insert(format!("{name}_resolved"), json!(resolved[k]));
        }
    }
    v
}

/// Runs `flutterlab gust-response`.
pub fn run_response(args: GustResponseArgs) -> Result<(), CliError> {
    if args.drive.is_some() && args.rig.is_none() {
        return Err(CliError::usage(
            "--drive: for --rig only (the simulator's gust sweep is automatic)",
        ));
    }
    if args.rig.is_some() && args.sim_flags.seed.is_some() {
        return Err(CliError::usage("--seed: applies to --sim only"));
    }
    if args.sim || args.rig.is_some() || args.from.is_some() {
        match &args.controller {
            Some(c) if args.sim && args.rig.is_none() && args.from.is_none() => {
                return sim_controlled(&args, c);
            }
            Some(_) => {
                return Err(CliError::usage(
                    "--controller: with --predict or --sim (on the rig a controller is armed \
                     in the console: console --controller C.toml)",
                ));
            }
            None => {}
        }
        refuse_controller_flags(&args)?;
        return run_sweep(&args);
    }
    if !args.predict {
        return Err(CliError::usage(
            "gust-response: say what to run: --predict (the model alone), --sim (the sweep on \
             the simulator) or --rig PORT (the sweep on the rig)",
        ));
    }
    for (set, flag) in [
        (args.svg.is_some(), "--svg"),
        (args.table.csv.is_some(), "--csv"),
        (args.out.is_some(), "--out"),
        (args.sim_flags.seed.is_some(), "--seed"),
        (args.no_locked_lift, "--no-locked-lift"),
    ] {
        if set {
            return Err(CliError::usage(format!("{flag}: applies to --sim only")));
        }
    }
    if let Some(c) = &args.controller {
        return predict_controlled(&args, c);
    }
    refuse_controller_flags(&args)?;
    let (profile, profile_name) = super::load_profile_named(args.sim_flags.profile.as_deref())?;
    let plan = response_plan(&args, &profile)?;
    let start = Instant::now();
    let responses = respond(&profile, &plan)?;
    let wall_s = start.elapsed().as_secs_f64();
    let method = match plan.method {
        Method::Linear => "linear",
        Method::Simulation => "simulation",
    };
    let first = plan.models[0];
    if args.table.json {
        let models: Vec<Value> = responses
            .iter()
            .map(|r| {
                let points: Vec<Value> = r
                    .points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let sim = r.simulated.as_ref().map(|s| &s[i]);
                        let res = point_resolved(&profile, plan.amp_rad, p, sim);
                        point_json(p, plan.amp_rad, sim, res)
                    })
                    .collect();
                let (peak_h, peak_a) = peaks(&profile, plan.amp_rad, r);
                json!({
                    "gust_model": r.model.gust.name(),
                    "linear_stable": r.stable,
                    "slowest_decay_per_s": r.slowest_decay_per_s,
                    "peak_plunge_frequency_hz": peak_h,
                    "peak_pitch_frequency_hz": peak_a,
                    "points": points,
                })
            })
            .collect();
        let v = json!({
            "profile": profile_name,
            "model": first.aero.label(),
            "stiffness": first.stiffness.name(),
            "damping": first.damping.name(),
            "method": method,
            "speed_m_s": plan.speed,
            "amplitude_deg": plan.amp_rad.to_degrees(),
            "models": models,
            "wall_s": wall_s,
        });
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("JSON serialises")
        ))
    } else {
        use crate::report::table::{Column, Table};
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} | {} stiffness, {} damping | U = {} m/s | gust amplitude {} deg | {method}",
            first.aero.label(),
            first.stiffness,
            first.damping,
            plan.speed,
            plan.amp_rad.to_degrees()
        );
        for r in &responses {
            let (peak_h, peak_a) = peaks(&profile, plan.amp_rad, r);
            let _ = writeln!(
                s,
                "\ngust model {}: peaks at {} (plunge), {} (pitch){}",
                r.model.gust,
                peak_text(peak_h),
                peak_text(peak_a),
                match (r.stable, peak_h.is_some() && peak_a.is_some()) {
                    (false, _) => " (the linearised model is unstable here: no steady response)",
                    (true, false) => " (-: no response)",
                    (true, true) => "",
                }
            );
            let mut tab = Table::new(vec![
                Column::right(7),
                Column::right(10).gap(2),
                Column::right(7),
                Column::right(10).gap(2),
                Column::right(7),
                Column::right(9).gap(2),
                Column::right(7),
            ]);
            tab.row(&[
                "f Hz",
                "plunge mm",
                "deg",
                "pitch deg",
                "deg",
                "lift N",
                "deg",
            ]);
            let mut unresolved = false;
            for (i, p) in r.points.iter().enumerate() {
                let (h, a, l) = (polar(p.plunge), polar(p.pitch), polar(p.lift));
                let res = point_resolved(
                    &profile,
                    plan.amp_rad,
                    p,
                    r.simulated.as_ref().map(|s| &s[i]),
                );
                unresolved |= res[..3].contains(&false);
                let ph =
                    |z, ok| phase_if(z, ok).map_or_else(|| "-".to_string(), |d| format!("{d:.1}"));
                tab.row(&[
                    format!("{:.3}", p.frequency_hz),
                    format!("{:.4}", h.amplitude * plan.amp_rad * 1e3),
                    ph(p.plunge, res[0]),
                    format!("{:.4}", (a.amplitude * plan.amp_rad).to_degrees()),
                    ph(p.pitch, res[1]),
                    format!("{:.4}", l.amplitude * plan.amp_rad),
                    ph(p.lift, res[2]),
                ]);
            }
            s.push_str(&tab.render());
            if unresolved {
                let _ = writeln!(
                    s,
                    "(deg -: a response below half a count of the simulated sensor has no phase)"
                );
            }
        }
        let _ = writeln!(s, "\n{} frequencies in {wall_s:.3} s", plan.freqs_hz.len());
        emit(&s)
    }
}

/// The peak frequencies of plunge and pitch over the responses that have a phase.
fn peaks(profile: &Profile, amp_rad: f64, r: &ModelResponse) -> (Option<f64>, Option<f64>) {
    let res: Vec<[bool; 4]> = r
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| point_resolved(profile, amp_rad, p, r.simulated.as_ref().map(|s| &s[i])))
        .collect();
    // A response without a phase takes no part in the peak (NaN to peak_frequency).
    let nan = nalgebra::Complex::new(f64::NAN, 0.0);
    let masked: Vec<ResponsePoint> = r
        .points
        .iter()
        .zip(&res)
        .map(|(p, ok)| ResponsePoint {
            plunge: if ok[0] { p.plunge } else { nan },
            pitch: if ok[1] { p.pitch } else { nan },
            ..*p
        })
        .collect();
    (
        peak_frequency(&masked, |p| p.plunge.norm()),
        peak_frequency(&masked, |p| p.pitch.norm()),
    )
}
