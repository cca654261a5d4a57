//! gust-response --sim and --rig: the gust response sweep.

use super::*;

/// `flutterlab gust-response --sim` and `--rig PORT`: the gust response sweep on the
/// simulator or on the rig.
pub(super) fn run_sweep(args: &GustResponseArgs) -> Result<(), CliError> {
    let (profile, profile_name) = super::load_profile_named(args.sim_flags.profile.as_deref())?;
    let (profile, profile_name, rebuilt) = match &args.from {
        // The recording's profile (its sniffer, wing and semichord), where it holds one.
        Some(path) => {
            let (r, path, recorded) = from_recording(path)?;
            match recorded {
                Some(p) => {
                    let name = format!("{} (recorded)", p.name);
                    (p, name, Some((r, path)))
                }
                None => (profile, profile_name, Some((r, path))),
            }
        }
        None => (profile, profile_name, None),
    };
    let speed = match (&rebuilt, args.speed) {
        (Some(r), _) => r.0.plan.speed_m_s,
        (None, Some(u)) => u,
        (None, None) => {
            return Err(CliError::usage(
                "--speed: the tunnel speed in m/s is required",
            ));
        }
    };
    let mut setup = sweep_setup(args, &profile, speed)?;
    if let Some(r) = &rebuilt {
        setup.plan = r.0.plan.clone();
    }
    // Every output is checked before the sweep runs.
    let planned = |path: &Option<PathBuf>, flag| -> Result<_, CliError> {
        path.as_ref()
            .map(|p| super::plan_file(p, args.table.force, flag))
            .transpose()
    };
    let out_plan = planned(&args.out, "--out")?;
    let (svg_plan, csv_plan) = (
        planned(&args.svg, "--svg")?,
        planned(&args.table.csv, "--csv")?,
    );
    let start = Instant::now();
    let model = setup.model;
    let out = out_plan.zip(args.out.as_deref());
    let (points, transfer, sim_s, drive, on) = match (&args.rig, rebuilt) {
        (_, Some((r, path))) => {
            let transfer = r.plan.locked_lift.then(|| {
                gs::transfer_report(
                    &r.points,
                    r.plan.speed_m_s,
                    profile.geometry.semichord_m,
                    gust::quasi_steady_lift_per_deg(&profile),
                )
            });
            let state = match (&r.failed, r.finished) {
                (Some(why), _) => format!(", stopped: {why}"),
                (None, false) => ", not finished".to_string(),
                (None, true) => String::new(),
            };
            (
                r.points,
                transfer,
                r.t_end_s,
                r.drive,
                format!("{} (recorded, {}{state})", path.display(), r.drive.name()),
            )
        }
        (Some(port), None) => {
            let (sweep, t, drive) = sweep_on_rig(args, port, &profile, &setup.plan, out)?;
            (
                sweep.points().to_vec(),
                sweep.transfer_outcome().cloned(),
                t,
                drive,
                format!("the rig at {port} ({})", drive.name()),
            )
        }
        (None, None) => {
            let (sweep, sim_s, _) = sweep_on_sim(args, &profile, model, &setup.plan, out, None)?;
            (
                sweep.points().to_vec(),
                sweep.transfer_outcome().cloned(),
                sim_s,
                gs::Drive::Automatic,
                "the simulator".to_string(),
            )
        }
    };
    let points = &points[..];
    let plan = &setup.plan;
    let predictions = gs::model_predictions(&profile, model.aero, plan.speed_m_s, &plan.freqs_hz)
        .map_err(|e| CliError::failure(e.to_string()))?;
    let title = if args.rig.is_some() || args.from.is_some() {
        format!(
            "gust response at {} m/s on {on}, gust {} deg; prediction: {} (linearised)",
            plan.speed_m_s,
            plan.amp_rad.to_degrees(),
            model.aero.label()
        )
    } else {
        format!(
            "gust response at {} m/s on {on}: {} ({} stiffness, {} damping, {} gust lift), \
             gust {} deg",
            plan.speed_m_s,
            model.aero.label(),
            model.stiffness.name(),
            model.damping.name(),
            model.gust.name(),
            plan.amp_rad.to_degrees()
        )
    };
    if let Some(p) = svg_plan {
        let c = curves(&profile, model.aero, plan)?;
        super::write_planned(p, &gs::svg(points, &c, &title), "--svg")?;
    }
    if let Some(p) = csv_plan {
        super::write_planned(p, &gs::points_csv(points), "--csv")?;
    }
    // A response not resolved is NaN here: it takes no part in the peak.
    let nan = nalgebra::Complex::new(f64::NAN, f64::NAN);
    let measured: Vec<ResponsePoint> = points
        .iter()
        .map(|p| ResponsePoint {
            frequency_hz: p.frequency_hz,
            plunge: p.plunge().unwrap_or(nan),
            pitch: p.pitch().unwrap_or(nan),
            lift: nalgebra::Complex::new(0.0, 0.0),
            balance_fy: nalgebra::Complex::new(0.0, 0.0),
        })
        .collect();
    let still = points.iter().filter(|p| !p.plunge_resolved).count();
    if still > 0 {
        super::note(&format!(
            "flutterlab: the plunge did not move beyond its noise at {still} of {} frequencies \
             (with Coulomb friction a small gust leaves the carriage stuck): those are shown \
             below the noise, with no phase, and take no part in the peak",
            points.len()
        ));
    }
    let peak_h = peak_frequency(&measured, |p| p.plunge.norm());
    let peak_a = peak_frequency(&measured, |p| p.pitch.norm());
    let wall_s = start.elapsed().as_secs_f64();
    if args.table.json {
        let pts: Vec<Value> = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut v = serde_json::to_value(p).expect("a point serialises");
                let mut m = serde_json::Map::new();
                for (g, r) in &predictions {
                    let q = &r.points[i];
                    let (h, a, l) = (polar(q.plunge), polar(q.pitch), polar(q.lift));
                    m.insert(
                        g.name().into(),
                        json!({
                            "plunge_per_gust_m_per_rad": h.amplitude,
                            "plunge_phase_deg": h.phase_deg,
                            "pitch_per_gust_rad_per_rad": a.amplitude,
                            "pitch_phase_deg": a.phase_deg,
                            "lift_per_gust_n_per_rad": l.amplitude,
                            "lift_phase_deg": l.phase_deg,
                        }),
                    );
                }
                v["model"] = Value::Object(m);
                v
            })
            .collect();
        let left_out = |l: &[gs::LeftOut]| -> Value {
            l.iter()
                .map(|l| json!({ "frequency_hz": l.frequency_hz, "reason": l.reason }))
                .collect()
        };
        let transfer = transfer.as_ref().map(|t| match t {
            Ok(t) => json!({
                "form": "(n1 p + n0) / (p^2 + d1 p + d0), lift in N per deg of gust at 10 m/s, \
                         p the Laplace variable of s = U t / b",
                "fitted": coefficients_json(&t.fitted),
                "uncertainty": { "n1": t.uncertainty.n1, "n0": t.uncertainty.n0,
                                 "d1": t.uncertainty.d1, "d0": t.uncertainty.d0,
                                 "meaning": "one standard uncertainty of each fitted coefficient" },
                "eq87": coefficients_json(&t.eq87),
                "kussner": coefficients_json(&t.kussner),
                "points": t.points,
                "used_frequencies_hz": t.used_hz,
                "left_out": left_out(&t.left_out),
                "stable": t.stable,
                "reduced_frequency_min": t.k_min,
                "reduced_frequency_max": t.k_max,
                "relative_rms_misfit": t.relative_rms_misfit,
                "chi2_per_dof": t.chi2_per_dof,
            }),
            Err(r) => json!({
                "refused": r.refused,
                "advice": r.advice,
                "used_frequencies_hz": r.used_hz,
                "left_out": left_out(&r.left_out),
            }),
        });
        let v = json!({
            "profile": profile_name,
            "source": if args.from.is_some() {
                "recording"
            } else if args.rig.is_some() {
                "rig"
            } else {
                "sim"
            },
            "port": args.rig,
            "drive": drive,
            "model": model.aero.label(),
            "stiffness": model.stiffness.name(),
            "damping": model.damping.name(),
            "gust_model": model.gust.name(),
            "seed": if args.rig.is_some() || args.from.is_some() {
                None
            } else {
                Some(args.sim_flags.seed.unwrap_or(profile.sensors.noise_seed))
            },
            "speed_m_s": plan.speed_m_s,
            "amplitude_deg": plan.amp_rad.to_degrees(),
            "window_cycles": plan.window_cycles,
            "tolerance": plan.tolerance,
            "time_limit_s": plan.time_limit_s,
            "points": pts,
            "peak_plunge_frequency_hz": peak_h,
            "peak_pitch_frequency_hz": peak_a,
            "transfer_function": transfer,
            "sim_time_s": sim_s,
            "wall_s": wall_s,
        });
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("JSON serialises")
        ))
    } else {
        emit(&format!(
            "{title}\n{}\npeaks at {} (plunge), {} (pitch){}\n{} frequencies, \
             {sim_s:.1} s {} in {wall_s:.2} s\n",
            gs::table_text(points, &predictions, transfer.as_ref()),
            peak_text(peak_h),
            peak_text(peak_a),
            if peak_h.is_none() || peak_a.is_none() {
                " (-: no response above the noise)"
            } else {
                ""
            },
            points.len(),
            if args.rig.is_some() {
                "on the rig"
            } else {
                "simulated"
            }
        ))
    }
}

/// The gust sweep on the simulator (`--sim`), with a controller in the loop where one is
/// given: the sweep, the simulated time it took, s, and the flap's figures under the loop.
/// `out` records it.
pub(super) fn sweep_on_sim(
    args: &GustResponseArgs,
    profile: &Profile,
    model: ModelConfig,
    plan: &GustPlan,
    out: Option<(crate::record::OutputFile, &Path)>,
    closed: Option<crate::session::closed_loop::ClosedLoop>,
) -> Result<
    (
        GustSweep,
        f64,
        Option<crate::session::closed_loop::FlapFigures>,
    ),
    CliError,
> {
    let mut src = crate::session::SimSource::new(profile, model);
    if let Some(seed) = args.sim_flags.seed {
        src = src.with_seed(seed);
    }
    if let Some(c) = closed {
        src = src.with_closed_loop(c);
    }
    let rate = profile.rig.sample_rate_hz;
    // A signal ends the run loop; the recording is then finished.
    super::runner::watch_signals();
    let mut acq =
        crate::session::Acquisition::new(Box::new(src)).with_stop(super::runner::stop_reason);
    let mut target = None;
    if let Some((file, path)) = out {
        let (factory, cell) =
            super::planned_recorder(file, path, profile, "one recording per sweep");
        target = Some(cell);
        acq = acq.with_recorder(factory, true);
    }
    let mut sweep = GustSweep::new(plan.clone(), profile, rate);
    let ran = crate::session::procedure::run(&mut acq, &mut sweep, 0.0, MAX_GUST_SWEEP_S, |_| {});
    let figures = acq.flap_figures();
    let kept = super::finish_recording(&mut acq, target)?;
    let sim_s = ran.map_err(|e| {
        super::runner::stopped_exit(&e, &kept).unwrap_or_else(|| CliError::failure(e.to_string()))
    })?;
    Ok((sweep, sim_s, figures))
}
