//! A step's fitted result: the values, the lines the console shows and the fit's plot.

use super::*;

/// A step's fitted result.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "step", rename_all = "snake_case")]
pub enum StepResult {
    PlungeInertia(InertiaFit),
    PitchInertia(InertiaFit),
    PlungeStatic(PlungeStaticFit),
    PitchStatic(PitchStaticFit),
    PitchDecay(PitchDecayFit),
    PlungeDecay(PlungeDecayFit),
    PlungeMass { m_h: Estimate },
}

/// One identified quantity: its profile key, value, uncertainty and how it was found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identified {
    pub key: &'static str,
    pub value: Value,
    pub uncertainty: Value,
    pub step: &'static str,
    pub method: &'static str,
    /// The joint covariance (1 sd) of the terms of a value fitted as a vector (the cam's
    /// k1..k4), for the written profile's `[covariance]`; not in the JSON of the values.
    #[serde(skip)]
    pub covariance: Option<Vec<Vec<f64>>>,
}

impl Identified {
    fn scalar(key: &'static str, e: Estimate, step: Step, method: &'static str) -> Identified {
        Identified {
            key,
            value: json!(e.value),
            uncertainty: json!(e.uncertainty),
            step: step.key(),
            method,
            covariance: None,
        }
    }

    /// The value as a number (the first term for the cam).
    pub fn number(&self) -> f64 {
        match &self.value {
            Value::Array(v) => v.first().and_then(Value::as_f64).unwrap_or(f64::NAN),
            v => v.as_f64().unwrap_or(f64::NAN),
        }
    }
}

impl StepResult {
    pub fn step(&self) -> Step {
        match self {
            StepResult::PlungeInertia(_) => Step::PlungeInertia,
            StepResult::PitchInertia(_) => Step::PitchInertia,
            StepResult::PlungeStatic(_) => Step::PlungeStatic,
            StepResult::PitchStatic(_) => Step::PitchStatic,
            StepResult::PitchDecay(_) => Step::PitchDecay,
            StepResult::PlungeDecay(_) => Step::PlungeDecay,
            StepResult::PlungeMass { .. } => Step::PlungeMass,
        }
    }

    /// The profile values this step identifies.
    pub fn values(&self) -> Vec<Identified> {
        let s = self.step();
        match self {
            StepResult::PlungeInertia(f) => {
                let mut v = vec![Identified::scalar(
                    "inertia.m_w_kg",
                    f.inertia,
                    s,
                    "slope of F_y against hdd (encoder, kernel differentiator)",
                )];
                if let Some(x) = f.x_w {
                    v.push(Identified::scalar(
                        "inertia.x_w_m",
                        x,
                        s,
                        "T_z against F_y, both through hdd",
                    ));
                }
                v
            }
            StepResult::PitchInertia(f) => vec![Identified::scalar(
                "inertia.i_w_kg_m2",
                f.inertia,
                s,
                "slope of T_z against add (encoder, kernel differentiator)",
            )],
            StepResult::PlungeStatic(f) => vec![Identified::scalar(
                "stiffness.k_h_n_m",
                f.k_h,
                s,
                "F_y = k_h*h + friction*direction + offset over the holds",
            )],
            StepResult::PitchStatic(f) => vec![
                Identified::scalar(
                    "stiffness.k_a_lin_nm_rad",
                    f.k_a_lin,
                    s,
                    "linear fit of T_z over the holds within 0.05 rad",
                ),
                Identified {
                    key: "stiffness.cam_nm",
                    value: json!(f.cam.map(|e| e.value)),
                    uncertainty: json!(f.cam.map(|e| e.uncertainty)),
                    step: s.key(),
                    method: "fourth-order fit of T_z against alpha over the holds",
                    covariance: Some(f.cam_cov.iter().map(|r| r.to_vec()).collect()),
                },
            ],
            StepResult::PitchDecay(f) => vec![
                Identified::scalar(
                    "damping.zeta_a",
                    f.zeta_a,
                    s,
                    "envelope decay rate, zeta_a = c_a/(2 sqrt(I_a k_a_lin))",
                ),
                Identified::scalar(
                    "inertia.i_a_kg_m2",
                    f.i_a,
                    s,
                    "k_eq(A)/omega^2 per half cycle, k_eq from the static cam fit",
                ),
            ],
            StepResult::PlungeDecay(f) => vec![
                Identified::scalar(
                    "damping.coulomb_f_d_n",
                    f.f_d,
                    s,
                    "F_d = k_h*dy/4, dy the drop per cycle of the half-cycle amplitudes",
                ),
                Identified::scalar(
                    "damping.zeta_h",
                    f.zeta_h,
                    s,
                    "viscous reading: envelope decay rate over the natural frequency",
                ),
            ],
            StepResult::PlungeMass { m_h } => vec![Identified::scalar(
                "inertia.m_h_kg",
                *m_h,
                s,
                "weighed, typed in",
            )],
        }
    }

    /// What the step used, for the JSON report and the recording.
    pub fn used(&self) -> Value {
        match self {
            StepResult::PlungeInertia(f) | StepResult::PitchInertia(f) => json!({
                "releases": f.motions, "free_motion_s": f.free_s,
                "residual": f.resid, "residual_fraction": f.resid_frac,
                "accelerometer_crosscheck": f.accel_crosscheck,
                "acceleration": "encoder, kernel differentiator",
                "window_half_width_s": fit::DIFF_HALF_WIDTH_S,
            }),
            StepResult::PlungeStatic(f) => json!({
                "holds": f.holds, "friction_from_loop_n": f.f_d_loop,
                "k_h_plain_regression_n_m": f.k_h_plain, "residual_n": f.resid_n,
                "offset_n": f.offset_n,
            }),
            StepResult::PitchStatic(f) => json!({
                "holds": f.holds, "residual_nm": f.resid_nm, "offset_nm": f.offset_nm,
            }),
            StepResult::PitchDecay(f) => json!({
                "releases": f.releases, "half_cycles": f.half_cycles,
                "decay_rate_per_s": f.decay_rate, "small_amplitude_rad": f.small_amplitude_rad,
                "small_amplitude_frequency_hz": f.small_freq_hz,
                "i_a_from_small_peaks": f.i_a_small_peaks,
            }),
            StepResult::PlungeDecay(f) => json!({
                "releases": f.releases, "half_cycles": f.half_cycles, "dy_m": f.dy_m,
                "f_d_range_over_peaks_n": [f.f_d_range_n.0, f.f_d_range_n.1],
                "frequency_hz": f.freq_hz, "m_h_from_frequency_kg": f.m_h_from_frequency,
                "decay_law": f.law,
            }),
            StepResult::PlungeMass { .. } => json!({ "typed": true }),
        }
    }

    /// Lines for the result screen: each value with its uncertainty, and the fit's quality.
    pub fn lines(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .values()
            .iter()
            .filter(|v| v.key != "stiffness.cam_nm")
            .map(|v| {
                let pm = format_pm(v.number(), v.uncertainty.as_f64().unwrap_or(f64::NAN));
                match v.key {
                    "inertia.i_a_kg_m2" => format!(
                        "{} = {pm} (taken: amplitude-corrected with the cam)",
                        short_name(v.key)
                    ),
                    _ => format!("{} = {pm}", short_name(v.key)),
                }
            })
            .collect();
        match self {
            StepResult::PlungeInertia(f) | StepResult::PitchInertia(f) => {
                out.push(format!(
                    "{} release{}, {:.1} s of free motion; residual {:.1} % of the load",
                    f.motions,
                    if f.motions == 1 { "" } else { "s" },
                    f.free_s,
                    f.resid_frac * 100.0
                ));
                if let Some(a) = f.accel_crosscheck {
                    out.push(format!(
                        "accelerometer cross-check: {}",
                        crate::model::profile::approx(a)
                    ));
                }
            }
            StepResult::PlungeStatic(f) => {
                out.push(format!(
                    "{} holds; friction in the loop {} N; plain fit {:.1} N/m",
                    f.holds.len(),
                    format_pm(f.f_d_loop.value, f.f_d_loop.uncertainty),
                    f.k_h_plain
                ));
                out.push(format!("residual {:.3} N", f.resid_n));
            }
            StepResult::PitchStatic(f) => {
                let c = f.cam.map(|e| e.value);
                out.push(format!(
                    "cam k1..k4 = {:.2}, {:.1}, {:.1}, {:.0}",
                    c[0], c[1], c[2], c[3]
                ));
                out.push(format!(
                    "{} holds; residual {:.4} N m",
                    f.holds.len(),
                    f.resid_nm
                ));
            }
            StepResult::PitchDecay(f) => {
                out.push(format!(
                    "{} half cycles from {} release{}; {:.3} Hz at {:.3} rad",
                    f.half_cycles.len(),
                    f.releases,
                    if f.releases == 1 { "" } else { "s" },
                    f.small_freq_hz,
                    f.small_amplitude_rad
                ));
                out.push(format!(
                    "cross-check, not taken: k_a_lin/omega^2 at the small peaks gives {:.4} kg m^2",
                    f.i_a_small_peaks
                ));
            }
            StepResult::PlungeDecay(f) => {
                out.push(format!(
                    "dy {:.2} mm per cycle; F_d over peak pairs {:.2}-{:.2} N",
                    f.dy_m * 1e3,
                    f.f_d_range_n.0,
                    f.f_d_range_n.1
                ));
                out.push(format!(
                    "{:.3} Hz, so m_h = {:.2} kg with k_h; decay law: {}",
                    f.freq_hz, f.m_h_from_frequency, f.law
                ));
            }
            StepResult::PlungeMass { .. } => {}
        }
        out
    }

    /// The fit drawn against its data: measured points and the fitted curve, with axis labels.
    pub fn plot(&self) -> Plot {
        match self {
            StepResult::PlungeInertia(f) | StepResult::PitchInertia(f) => {
                let (x_label, y_label) = if matches!(self, StepResult::PlungeInertia(_)) {
                    ("hdd [m/s^2]", "F_y [N]")
                } else {
                    ("add [rad/s^2]", "T_z [N m]")
                };
                let (lo, hi) = range(f.points.iter().map(|p| p.0));
                let off = mean(f.points.iter().map(|p| p.1 + f.inertia.value * p.0));
                Plot {
                    x_label,
                    y_label,
                    points: f.points.clone(),
                    curve: vec![
                        (lo, off - f.inertia.value * lo),
                        (hi, off - f.inertia.value * hi),
                    ],
                }
            }
            StepResult::PlungeStatic(f) => {
                let (lo, hi) = range(f.holds.iter().map(|h| h.x));
                Plot {
                    x_label: "h [mm]",
                    y_label: "F_y [N]",
                    points: f.holds.iter().map(|h| (h.x * 1e3, h.load)).collect(),
                    curve: vec![
                        (lo * 1e3, f.offset_n + f.k_h.value * lo),
                        (hi * 1e3, f.offset_n + f.k_h.value * hi),
                    ],
                }
            }
            StepResult::PitchStatic(f) => {
                let (lo, hi) = range(f.holds.iter().map(|h| h.x));
                let cam = f.cam_values();
                Plot {
                    x_label: "alpha [rad]",
                    y_label: "T_z [N m]",
                    points: f.holds.iter().map(|h| (h.x, h.load)).collect(),
                    curve: (0..=40)
                        .map(|i| {
                            let a = lo + (hi - lo) * i as f64 / 40.0;
                            (a, f.offset_nm + fit::cam_moment(&cam, a))
                        })
                        .collect(),
                }
            }
            StepResult::PitchDecay(f) => decay_plot(&f.half_cycles, "amplitude [mrad]", |c| {
                (-f.decay_rate.value * c).exp()
            }),
            StepResult::PlungeDecay(f) => {
                decay_plot(&f.half_cycles, "amplitude [mm]", |_| f64::NAN)
            }
            StepResult::PlungeMass { .. } => Plot::default(),
        }
    }
}

fn decay_plot(hc: &[fit::HalfCycle], y_label: &'static str, _env: impl Fn(f64) -> f64) -> Plot {
    let t0 = hc.first().map_or(0.0, |c| c.t_s);
    Plot {
        x_label: "t [s]",
        y_label,
        points: hc.iter().map(|c| (c.t_s - t0, c.amplitude * 1e3)).collect(),
        curve: Vec::new(),
    }
}

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
        (l.min(x), h.max(x))
    })
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

/// Data and a fitted curve for the result screen.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plot {
    pub x_label: &'static str,
    pub y_label: &'static str,
    pub points: Vec<(f64, f64)>,
    pub curve: Vec<(f64, f64)>,
}

/// Short symbol of a profile key for the screen.
pub fn short_name(key: &str) -> &'static str {
    match key {
        "inertia.m_w_kg" => "m_w [kg]",
        "inertia.x_w_m" => "x_w [m]",
        "inertia.i_w_kg_m2" => "I_w [kg m^2]",
        "inertia.i_a_kg_m2" => "I_a [kg m^2]",
        "inertia.m_h_kg" => "m_h [kg]",
        "stiffness.k_h_n_m" => "k_h [N/m]",
        "stiffness.k_a_lin_nm_rad" => "k_a_lin [N m/rad]",
        "stiffness.cam_nm" => "cam k1..k4",
        "damping.zeta_a" => "zeta_a",
        "damping.zeta_h" => "zeta_h",
        "damping.coulomb_f_d_n" => "F_d [N]",
        _ => "?",
    }
}
