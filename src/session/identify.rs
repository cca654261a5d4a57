//! The guided wind-off identification: a procedure that walks the operator through the
//! maneuvers of the dissertation's section 4.2, checks each one as it is done, fits it with
//! `analysis::identify` and ends in a new parameter profile with uncertainties.
//!
//! [`Identification`] is a state machine fed with samples ([`Identification::push`]) and the
//! operator's inputs ([`Identification::input`]). Each [`Step`] goes through [`Phase`]s:
//! its preconditions checked live (tunnel off, the right axis locked, the wing at rest), a
//! tare of the balance (2 s at rest; the offsets are removed from the step's data), collecting
//! (holds and releases found in the data as they happen, with the progress and what is still
//! missing), then the result (value, uncertainty, the fit's data) to accept or redo, or a refusal
//! with its reason. It emits JSON messages for the recording's `/identify` topic
//! ([`Identification::take_messages`]). The console shows it, `flutterlab identify` runs it
//! headless with [`Rehearsal`] as the operator's hand on the simulator, and the same fits run
//! offline on CSV files or a recording ([`fit_step`]).

use crate::analysis::identify::{
    self as fit, Detection, Estimate, FitError, InertiaFit, PitchDecayFit, PitchStaticFit,
    PlungeDecayFit, PlungeStaticFit, Record,
};
use crate::analysis::uncertain::format_pm;
use crate::model::profile::UNCERTAINTY_COVERAGE_K;
use crate::model::{Axis, Profile};
use crate::sim::{Channel, Sample};
use serde::Serialize;
use serde_json::{Value, json};
use std::collections::VecDeque;

/// The tunnel counts as off below this dynamic pressure, Pa (about 1.8 m/s).
pub const PITOT_OFF_PA: f64 = 2.0;
/// Length of the tare, s.
pub const TARE_S: f64 = 2.0;
/// The wing is at rest when both axes stayed within their bands this long, s.
pub const REST_S: f64 = 1.0;
/// At most this many consecutive lost samples are bridged in a step's data (20 ms at 1 kHz).
pub const MAX_BRIDGED_SAMPLES: usize = 20;
/// A typed plunge mass further than this (relative) from what step 6's frequency gives with
/// k_h (k_h/omega_h^2) is refused: a mistyped number, not a weighing.
pub const MASS_CROSSCHECK_REFUSE: f64 = 0.2;
/// ... and further than this is taken with a warning, in the result.
pub const MASS_CROSSCHECK_WARN: f64 = 0.05;
/// The data are looked at again this often while collecting, s.
const EVALUATE_EVERY_S: f64 = 0.5;

/// A maneuver of the identification, in the order the wizard takes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Step {
    PlungeInertia,
    PitchInertia,
    PlungeStatic,
    PitchStatic,
    PitchDecay,
    PlungeDecay,
    PlungeMass,
}

impl Step {
    pub const ALL: [Step; 7] = [
        Step::PlungeInertia,
        Step::PitchInertia,
        Step::PlungeStatic,
        Step::PitchStatic,
        Step::PitchDecay,
        Step::PlungeDecay,
        Step::PlungeMass,
    ];

    /// 1-based position in the wizard.
    pub fn number(self) -> usize {
        Step::ALL.iter().position(|&s| s == self).unwrap_or(0) + 1
    }

    /// Name in files, JSON and the recording.
    pub fn key(self) -> &'static str {
        match self {
            Step::PlungeInertia => "plunge_inertia",
            Step::PitchInertia => "pitch_inertia",
            Step::PlungeStatic => "plunge_static",
            Step::PitchStatic => "pitch_static",
            Step::PitchDecay => "pitch_decay",
            Step::PlungeDecay => "plunge_decay",
            Step::PlungeMass => "plunge_mass",
        }
    }

    pub fn from_key(key: &str) -> Option<Step> {
        Step::ALL.into_iter().find(|s| s.key() == key)
    }

    pub fn title(self) -> &'static str {
        match self {
            Step::PlungeInertia => "Plunge inertia: wing mass m_w and c.g. x_w",
            Step::PitchInertia => "Pitch inertia: wing inertia I_w",
            Step::PlungeStatic => "Static plunge stiffness k_h",
            Step::PitchStatic => "Static pitch stiffness: cam k1..k4 and k_a_lin",
            Step::PitchDecay => "Pitch free decay: zeta_a and I_a",
            Step::PlungeDecay => "Plunge free decay: Coulomb F_d and zeta_h",
            Step::PlungeMass => "Plunge mass m_h (weighed)",
        }
    }

    /// The axis the step moves (the other one is locked); none for the typed mass.
    pub fn moving(self) -> Option<Axis> {
        match self {
            Step::PlungeInertia | Step::PlungeStatic | Step::PlungeDecay => Some(Axis::Plunge),
            Step::PitchInertia | Step::PitchStatic | Step::PitchDecay => Some(Axis::Pitch),
            Step::PlungeMass => None,
        }
    }

    /// What to do, in plain words with target sizes.
    pub fn instructions(self) -> &'static [&'static str] {
        match self {
            Step::PlungeInertia => &[
                "Lock pitch, free plunge.",
                "Push the wing down about 10-15 mm, hold it still a moment, and let go;",
                "let it ring down. Do it two or three times, up and down.",
            ],
            Step::PitchInertia => &[
                "Lock plunge, free pitch.",
                "Twist the wing nose up about 0.1-0.15 rad (6-9 deg), hold it, let go;",
                "let it ring down. Twice, one nose down.",
            ],
            Step::PlungeStatic => &[
                "Lock pitch, free plunge.",
                "Push the wing to 3, 6, 9, 12 mm down, holding each still for 1.5 s,",
                "then back up through 8, 4 mm to 3, 6, 9, 12 mm up and back. Then let go.",
            ],
            Step::PitchStatic => &[
                "Lock plunge, free pitch.",
                "Twist and hold, 1.5 s each, at 0.01 to 0.05 rad by 0.01,",
                "then 0.1 to 0.3 rad by 0.05, nose up, then the same nose down. Let go.",
            ],
            Step::PitchDecay => &[
                "Lock plunge, free pitch.",
                "Twist to 0.03-0.05 rad (2-3 deg, no more: the cam stiffens), hold, let go;",
                "let it ring down. Twice, one nose down.",
            ],
            Step::PlungeDecay => &[
                "Lock pitch, free plunge.",
                "Push the wing down 12-20 mm, hold it still, let go; let it stop.",
                "Twice, one upwards.",
            ],
            Step::PlungeMass => &[
                "Weigh the plunging assembly (wing, cam and carriage) on a scale",
                "and type its mass in kg.",
            ],
        }
    }

    /// The CSV file of the step for `flutterlab identify --csv`.
    pub fn csv_file(self) -> Option<&'static str> {
        match self {
            Step::PlungeMass => None,
            s => Some(match s {
                Step::PlungeInertia => "plunge_inertia.csv",
                Step::PitchInertia => "pitch_inertia.csv",
                Step::PlungeStatic => "plunge_static.csv",
                Step::PitchStatic => "pitch_static.csv",
                Step::PitchDecay => "pitch_decay.csv",
                _ => "plunge_decay.csv",
            }),
        }
    }
}

/// The releases a dynamic step asks for: from `asked.0` to `asked.1` (m or rad, as the
/// instructions say), one each way, and the largest excursion it takes, `max`: a release or
/// a swing beyond refuses the step (a wing that reached its stop, a cam that stiffened).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReleaseRange {
    pub asked: (f64, f64),
    pub max: f64,
    /// Releases needed, at least one each way.
    pub count: usize,
}

impl ReleaseRange {
    /// The range as the instructions and the refusals write it.
    pub fn describe(&self, axis: Axis) -> String {
        match axis {
            Axis::Plunge => format!("{:.0}-{:.0} mm", self.asked.0 * 1e3, self.asked.1 * 1e3),
            Axis::Pitch => format!("{}-{} rad", self.asked.0, self.asked.1),
        }
    }

    /// A release counts once it is at least half the smallest size asked.
    fn counts(&self, from: f64) -> bool {
        from.abs() >= 0.5 * self.asked.0
    }
}

impl Step {
    /// The releases the step asks for (`None` for the static steps and the mass).
    pub fn release_range(self) -> Option<ReleaseRange> {
        let r = |lo, hi, max| {
            Some(ReleaseRange {
                asked: (lo, hi),
                max,
                count: 2,
            })
        };
        match self {
            Step::PlungeInertia => r(10e-3, 15e-3, 25e-3),
            Step::PitchInertia => r(0.1, 0.15, 0.2),
            Step::PitchDecay => r(
                fit::PITCH_DECAY_RELEASE_RAD.0,
                fit::PITCH_DECAY_RELEASE_RAD.1,
                fit::PITCH_DECAY_RELEASE_MAX_RAD,
            ),
            Step::PlungeDecay => r(12e-3, 20e-3, 30e-3),
            _ => None,
        }
    }

    /// The two directions of the step's axis as the instructions name them (+x first).
    pub fn directions(self) -> (&'static str, &'static str) {
        match self.moving() {
            Some(Axis::Pitch) => ("nose up", "nose down"),
            _ => ("down", "up"),
        }
    }
}

/// What a step takes from another one that has no result here: the profile's values, which
/// the step's result says (not only a warning line).
pub fn dependency_note(step: Step, ctx: &FitContext<'_>) -> Option<String> {
    match step {
        Step::PitchDecay if ctx.pitch_static.is_none() => Some(
            "no static pitch result (step 4): I_a and zeta_a use the profile's cam and k_a_lin, \
             and their uncertainties leave out the cam's"
                .into(),
        ),
        Step::PlungeDecay if ctx.plunge_static.is_none() => Some(
            "no static plunge result (step 3): F_d and m_h from the frequency use the profile's \
             k_h"
            .into(),
        ),
        _ => None,
    }
}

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
}

impl Identified {
    fn scalar(key: &'static str, e: Estimate, step: Step, method: &'static str) -> Identified {
        Identified {
            key,
            value: json!(e.value),
            uncertainty: json!(e.uncertainty),
            step: step.key(),
            method,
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

/// What the fits need besides a step's data: the detection bands and the results (or the
/// profile's values) of the steps a fit depends on.
#[derive(Debug, Clone)]
pub struct FitContext<'a> {
    pub det: Detection,
    pub profile: &'a Profile,
    pub plunge_static: Option<&'a PlungeStaticFit>,
    pub pitch_static: Option<&'a PitchStaticFit>,
}

/// Fits one step's record. A step that depends on another (the decays on the static
/// stiffnesses) uses that step's result, or the profile's values with a warning.
pub fn fit_step(
    step: Step,
    rec: &Record,
    ctx: &FitContext<'_>,
    warnings: &mut Vec<String>,
) -> Result<StepResult, FitError> {
    Ok(match step {
        Step::PlungeInertia => StepResult::PlungeInertia(fit::plunge_inertia(rec, &ctx.det)?),
        Step::PitchInertia => StepResult::PitchInertia(fit::pitch_inertia(rec, &ctx.det)?),
        Step::PlungeStatic => StepResult::PlungeStatic(fit::plunge_static(rec, &ctx.det)?),
        Step::PitchStatic => StepResult::PitchStatic(fit::pitch_static(rec, &ctx.det)?),
        Step::PitchDecay => {
            let from_profile;
            let stiffness = match ctx.pitch_static {
                Some(s) => s,
                None => {
                    warnings.push(format!(
                        "pitch decay: {}",
                        dependency_note(step, ctx).unwrap_or_default()
                    ));
                    from_profile = profile_pitch_static(ctx.profile);
                    &from_profile
                }
            };
            StepResult::PitchDecay(fit::pitch_decay(rec, &ctx.det, stiffness)?)
        }
        Step::PlungeDecay => {
            let k_h = match ctx.plunge_static {
                Some(s) => s.k_h,
                None => {
                    warnings.push(format!(
                        "plunge decay: {}",
                        dependency_note(step, ctx).unwrap_or_default()
                    ));
                    Estimate::new(
                        ctx.profile.stiffness.k_h_n_m,
                        ctx.profile.standard_uncertainty("stiffness.k_h_n_m"),
                    )
                }
            };
            let f = fit::plunge_decay(rec, &ctx.det, k_h)?;
            warnings.push(match f.law {
                "coulomb" => "plunge decay: the peaks fall linearly (Coulomb friction); zeta_h is \
                              their viscous reading and depends on the amplitudes used"
                    .into(),
                _ => "plunge decay: the peaks fall exponentially (viscous damping); F_d is their \
                      Coulomb reading and depends on the amplitudes used"
                    .to_string(),
            });
            StepResult::PlungeDecay(f)
        }
        Step::PlungeMass => {
            return Err(FitError::Missing(
                "the plunge mass is typed in, not fitted".into(),
            ));
        }
    })
}

/// The profile's pitch stiffness as a static fit (no holds), for a decay without its static
/// step.
fn profile_pitch_static(p: &Profile) -> PitchStaticFit {
    let cam = p.stiffness.cam_nm;
    PitchStaticFit {
        cam: [0, 1, 2, 3].map(|i| Estimate::new(cam[i], 0.0)),
        cam_cov: [[0.0; 4]; 4],
        k_a_lin: Estimate::new(
            p.stiffness.k_a_lin_nm_rad,
            p.standard_uncertainty("stiffness.k_a_lin_nm_rad"),
        ),
        offset_nm: 0.0,
        resid_nm: 0.0,
        holds: Vec::new(),
    }
}

/// Whether the fit of a step is complete (enough maneuvers for a result the operator should
/// see), beyond the fit's own minimum.
fn complete(r: &StepResult) -> bool {
    match r {
        StepResult::PlungeInertia(f) => f.motions >= 2 && f.free_s >= 2.0,
        StepResult::PitchInertia(f) => f.free_s >= 3.0,
        StepResult::PlungeStatic(f) => f.holds.len() >= 10,
        StepResult::PitchStatic(f) => f.holds.len() >= 16,
        StepResult::PitchDecay(f) => f.releases >= 2,
        StepResult::PlungeDecay(f) => f.releases >= 2,
        StepResult::PlungeMass { .. } => true,
    }
}

/// Whether an error means "not enough yet" (keep collecting) rather than a bad maneuver.
fn still_missing(e: &FitError) -> bool {
    matches!(e, FitError::TooShort(_) | FitError::Missing(_))
}

/// What the source knows about the locks (`None`: not sensed, as on a rig without lock
/// switches; the data then show whether the locked axis moved).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Conditions {
    pub plunge_locked: Option<bool>,
    pub pitch_locked: Option<bool>,
}

impl Conditions {
    fn locked(&self, axis: Axis) -> Option<bool> {
        match axis {
            Axis::Plunge => self.plunge_locked,
            Axis::Pitch => self.pitch_locked,
        }
    }
}

/// One precondition, as the screen lists it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    pub what: String,
    pub ok: bool,
}

/// Where a step is.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Waiting for the preconditions.
    Checking,
    /// Taring the balance since `since_s`.
    Taring { since_s: f64 },
    /// Recording the maneuvers.
    Collecting,
    /// Waiting for the plunge mass to be typed.
    Typing,
    /// The step's result, to accept or redo.
    Result,
    /// The maneuver was refused; redo.
    Refused { reason: String },
    /// Every step done: the summary.
    Summary,
}

/// The operator's inputs to the procedure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// Accept the result and go on.
    Accept,
    /// Throw the step's data away and do it again.
    Redo,
    /// Fit what has been collected now.
    FitNow,
    /// Leave the step out (its values stay the profile's).
    Skip,
    /// The weighed plunge mass, kg, and the scale's standard uncertainty.
    Mass { kg: f64, uncertainty_kg: f64 },
}

/// Why an input was not taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    #[error("{input} does nothing now: {reason}")]
    NotNow {
        input: &'static str,
        reason: &'static str,
    },
    #[error("plunge mass {kg} kg refused: {reason}")]
    BadMass { kg: f64, reason: String },
}

/// The guided identification.
pub struct Identification {
    det: Detection,
    profile: Profile,
    step: usize,
    phase: Phase,
    results: Vec<Option<StepResult>>,
    accepted: Vec<bool>,
    /// Sample time span of each step's data.
    windows: Vec<Option<(f64, f64)>>,
    rec: Record,
    tare: [f64; 2],
    tare_sum: [f64; 2],
    tare_n: usize,
    /// The last [`REST_S`] of both axes, for the rest check.
    recent: VecDeque<(f64, f64)>,
    recent_len: usize,
    pitot_pa: f64,
    cond: Conditions,
    checks: Vec<Check>,
    progress: Vec<String>,
    last_eval_t: f64,
    seen_holds: usize,
    seen_releases: usize,
    warnings: Vec<String>,
    /// What each step's result took from the profile instead of another step.
    notes: Vec<Option<String>>,
    messages: Vec<Value>,
    t_s: f64,
    dt_s: f64,
    /// Samples lost on the link and bridged in the current step's data.
    bridged: u64,
}

impl Identification {
    /// A new session against `profile` (the current values, for comparisons, and the encoder
    /// resolutions for the detection bands), at `sample_rate_hz`.
    pub fn new(profile: &Profile, sample_rate_hz: f64) -> Identification {
        let det = Detection::for_encoders(
            profile.sensors.plunge_encoder_m_per_count,
            profile.sensors.pitch_encoder_rad_per_count,
        );
        let n = Step::ALL.len();
        let recent_len = (REST_S * sample_rate_hz).round().max(2.0) as usize;
        let mut id = Identification {
            det,
            profile: profile.clone(),
            step: 0,
            phase: Phase::Checking,
            results: vec![None; n],
            accepted: vec![false; n],
            windows: vec![None; n],
            rec: Record::default(),
            tare: [0.0; 2],
            tare_sum: [0.0; 2],
            tare_n: 0,
            recent: VecDeque::with_capacity(recent_len + 1),
            recent_len,
            pitot_pa: 0.0,
            cond: Conditions::default(),
            checks: Vec::new(),
            progress: Vec::new(),
            last_eval_t: 0.0,
            seen_holds: 0,
            seen_releases: 0,
            warnings: Vec::new(),
            notes: vec![None; n],
            messages: Vec::new(),
            t_s: 0.0,
            dt_s: 1.0 / sample_rate_hz,
            bridged: 0,
        };
        id.warnings.extend(k_a_lin_warning(profile));
        id.enter_step();
        id
    }

    pub fn step(&self) -> Step {
        Step::ALL[self.step]
    }

    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    pub fn checks(&self) -> &[Check] {
        &self.checks
    }

    /// What has been captured and what is still missing.
    pub fn progress(&self) -> &[String] {
        &self.progress
    }

    pub fn result(&self, step: Step) -> Option<&StepResult> {
        self.results[step.number() - 1].as_ref()
    }

    /// What the step's result took from the profile instead of another step's result.
    pub fn note(&self, step: Step) -> Option<&str> {
        self.notes[step.number() - 1].as_deref()
    }

    /// The result screen's lines: what the result took from the profile first, then the
    /// values and the fit's quality.
    pub fn result_lines(&self, step: Step) -> Vec<String> {
        let mut out: Vec<String> = self
            .note(step)
            .map(|n| format!("NOTE: {n}"))
            .into_iter()
            .collect();
        if let Some(r) = self.result(step) {
            out.extend(r.lines());
        }
        out
    }

    pub fn accepted(&self, step: Step) -> bool {
        self.accepted[step.number() - 1]
    }

    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    pub fn detection(&self) -> &Detection {
        &self.det
    }

    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// The tare offsets of the current step (F_y, N; T_z, N m).
    pub fn tare(&self) -> [f64; 2] {
        self.tare
    }

    /// Seconds of data in the current step.
    pub fn collected_s(&self) -> f64 {
        self.rec.duration_s()
    }

    /// The sample time span of each step's data.
    pub fn window(&self, step: Step) -> Option<(f64, f64)> {
        self.windows[step.number() - 1]
    }

    /// The messages for the recording's `/identify` topic since the last call.
    pub fn take_messages(&mut self) -> Vec<Value> {
        std::mem::take(&mut self.messages)
    }

    /// Both axes steady over the last [`REST_S`].
    pub fn at_rest(&self) -> bool {
        if self.recent.len() < self.recent_len {
            return false;
        }
        let (h, a) = self.recent.iter().fold(
            (
                [f64::INFINITY, f64::NEG_INFINITY],
                [f64::INFINITY, f64::NEG_INFINITY],
            ),
            |(h, a), &(x, y)| ([h[0].min(x), h[1].max(x)], [a[0].min(y), a[1].max(y)]),
        );
        h[1] - h[0] <= self.det.plunge_band_m && a[1] - a[0] <= self.det.pitch_band_rad
    }

    fn say(&mut self, kind: &str, mut body: Value) {
        if let Value::Object(m) = &mut body {
            m.insert("kind".into(), json!(kind));
            m.insert("step".into(), json!(self.step().key()));
            m.insert("t_s".into(), json!(self.t_s));
        }
        self.messages.push(body);
    }

    fn enter_step(&mut self) {
        self.rec = Record::default();
        self.bridged = 0;
        self.progress.clear();
        self.seen_holds = 0;
        self.seen_releases = 0;
        self.phase = if self.step() == Step::PlungeMass {
            Phase::Typing
        } else {
            Phase::Checking
        };
        self.say("step_started", json!({ "title": self.step().title() }));
    }

    /// The preconditions of the current step now.
    fn evaluate_checks(&mut self) -> bool {
        let mut checks = Vec::new();
        let q = self.pitot_pa;
        checks.push(Check {
            what: if q < PITOT_OFF_PA {
                "tunnel off".to_string()
            } else {
                format!("tunnel on: pitot reads {q:.1} Pa; switch the tunnel off")
            },
            ok: q < PITOT_OFF_PA,
        });
        if let Some(moving) = self.step().moving() {
            let locked = match moving {
                Axis::Plunge => Axis::Pitch,
                Axis::Pitch => Axis::Plunge,
            };
            for (axis, want) in [(locked, true), (moving, false)] {
                let what = match (self.cond.locked(axis), want) {
                    (Some(true), true) => format!("{} locked", axis.name()),
                    (Some(false), false) => format!("{} free", axis.name()),
                    (Some(false), true) => {
                        format!("{} lock not engaged: lock {}", axis.name(), axis.name())
                    }
                    (Some(true), false) => {
                        format!(
                            "{} is locked: release the {} lock",
                            axis.name(),
                            axis.name()
                        )
                    }
                    (None, true) => format!("{} lock (not sensed: engage it)", axis.name()),
                    (None, false) => format!("{} free (not sensed: release its lock)", axis.name()),
                };
                let ok = self.cond.locked(axis).is_none_or(|l| l == want);
                checks.push(Check { what, ok });
            }
        }
        let rest = self.at_rest();
        checks.push(Check {
            what: if rest {
                "wing at rest".into()
            } else {
                "wing moving: let it come to rest".into()
            },
            ok: rest,
        });
        let ok = checks.iter().all(|c| c.ok);
        self.checks = checks;
        ok
    }

    /// Takes one sample with what the source knows about the locks.
    pub fn push(&mut self, s: &Sample, cond: Conditions) {
        self.t_s = s.t_s;
        self.cond = cond;
        let h = s.get(Channel::Plunge);
        let a = s.get(Channel::Pitch);
        self.pitot_pa = s.get(Channel::Pitot);
        self.recent.push_back((h, a));
        while self.recent.len() > self.recent_len {
            self.recent.pop_front();
        }
        let fy = s.get(Channel::BalanceFy);
        let tz = s.get(Channel::BalanceTz);
        match self.phase.clone() {
            Phase::Checking => {
                if self.evaluate_checks() {
                    self.phase = Phase::Taring { since_s: s.t_s };
                    self.tare_sum = [0.0; 2];
                    self.tare_n = 0;
                }
            }
            Phase::Taring { since_s } => {
                if !self.evaluate_checks() {
                    self.phase = Phase::Checking;
                    return;
                }
                self.tare_sum[0] += fy;
                self.tare_sum[1] += tz;
                self.tare_n += 1;
                if s.t_s - since_s >= TARE_S {
                    let n = self.tare_n as f64;
                    self.tare = [self.tare_sum[0] / n, self.tare_sum[1] / n];
                    self.say(
                        "tare",
                        json!({ "fy_n": self.tare[0], "tz_nm": self.tare[1], "duration_s": TARE_S }),
                    );
                    self.rec = Record {
                        t0_s: s.t_s + self.dt_s,
                        dt_s: self.dt_s,
                        ..Record::default()
                    };
                    self.last_eval_t = s.t_s;
                    self.phase = Phase::Collecting;
                    self.progress = vec!["recording: do the maneuver".into()];
                }
            }
            Phase::Collecting => {
                let acc = Some((s.get(Channel::AccelH), s.get(Channel::AccelA)));
                let (fy, tz) = (fy - self.tare[0], tz - self.tare[1]);
                // The fits need a constant sample period: samples lost on the link are
                // bridged by straight lines when few (a short gap barely bends a slow
                // motion), and a long gap refuses the maneuver.
                let expected = self.rec.t0_s + self.rec.len() as f64 * self.dt_s;
                let missing = ((s.t_s - expected) / self.dt_s).round();
                if missing >= 1.0 && !self.rec.is_empty() {
                    if missing > MAX_BRIDGED_SAMPLES as f64 {
                        self.refuse(format!(
                            "link gap: {missing} samples ({:.3} s) lost during the maneuver; \
                             do it again",
                            missing * self.dt_s
                        ));
                        return;
                    }
                    let n = self.rec.len() - 1;
                    let last = (
                        self.rec.h_m[n],
                        self.rec.alpha_rad[n],
                        self.rec.fy_n[n],
                        self.rec.tz_nm[n],
                    );
                    let last_acc = self
                        .rec
                        .acc_h
                        .as_ref()
                        .zip(self.rec.acc_a.as_ref())
                        .map(|(x, y)| (x[n], y[n]));
                    let m = missing as usize;
                    for k in 1..=m {
                        let f = k as f64 / (m + 1) as f64;
                        let lerp = |x0: f64, x1: f64| x0 + f * (x1 - x0);
                        self.rec.push(
                            lerp(last.0, h),
                            lerp(last.1, a),
                            lerp(last.2, fy),
                            lerp(last.3, tz),
                            last_acc
                                .zip(acc)
                                .map(|(p, q)| (lerp(p.0, q.0), lerp(p.1, q.1))),
                        );
                    }
                    self.bridged += m as u64;
                }
                self.rec.push(h, a, fy, tz, acc);
                if self.pitot_pa >= PITOT_OFF_PA {
                    self.refuse(format!(
                        "tunnel on: pitot reads {:.1} Pa during a wind-off maneuver",
                        self.pitot_pa
                    ));
                    return;
                }
                if let Some(moving) = self.step().moving() {
                    let locked = match moving {
                        Axis::Plunge => Axis::Pitch,
                        Axis::Pitch => Axis::Plunge,
                    };
                    if self.cond.locked(locked) == Some(false) {
                        self.refuse(format!(
                            "the {} lock was released during the step",
                            locked.name()
                        ));
                        return;
                    }
                }
                if s.t_s - self.last_eval_t >= EVALUATE_EVERY_S {
                    self.last_eval_t = s.t_s;
                    self.evaluate(false);
                }
            }
            Phase::Typing | Phase::Result | Phase::Refused { .. } | Phase::Summary => {}
        }
    }

    /// An alarm from the source (the simulated rig tripped at a stop): a step taring or
    /// recording is refused with it (its data end at a stop, not in a free motion).
    pub fn alarm(&mut self, message: &str) {
        if !matches!(self.phase, Phase::Taring { .. } | Phase::Collecting) {
            return;
        }
        let asked = match (self.step().release_range(), self.step().moving()) {
            (Some(rr), Some(axis)) => format!(" (this step asks {})", rr.describe(axis)),
            _ => String::new(),
        };
        self.refuse(format!(
            "the rig tripped during the step: {message}; do it again within the sizes the \
             instructions give{asked}"
        ));
    }

    fn refuse(&mut self, reason: String) {
        self.say("refused", json!({ "reason": reason }));
        self.phase = Phase::Refused { reason };
    }

    fn context(&self) -> FitContext<'_> {
        FitContext {
            det: self.det,
            profile: &self.profile,
            plunge_static: match &self.results[Step::PlungeStatic.number() - 1] {
                Some(StepResult::PlungeStatic(f)) => Some(f),
                _ => None,
            },
            pitch_static: match &self.results[Step::PitchStatic.number() - 1] {
                Some(StepResult::PitchStatic(f)) => Some(f),
                _ => None,
            },
        }
    }

    /// Looks at the data so far: new holds and releases, the progress, and the result once the
    /// step is complete and the wing at rest (`now`: the operator asked for the fit).
    fn evaluate(&mut self, now: bool) {
        let step = self.step();
        let Some(axis) = step.moving() else { return };
        // What the operator has done so far.
        let min_x = match axis {
            Axis::Plunge => fit::PLUNGE_HOLD_MIN_M,
            Axis::Pitch => fit::PITCH_HOLD_MIN_RAD,
        };
        let mut progress_note = None;
        let holds = fit::holds(&self.rec, axis, &self.det, min_x);
        let motions = fit::free_motions(&self.rec, axis, &self.det);
        let statik = matches!(step, Step::PlungeStatic | Step::PitchStatic);
        if statik {
            for h in &holds[self.seen_holds.min(holds.len())..] {
                let msg = json!({ "axis": axis, "x": h.x, "load": h.load, "dir": h.dir,
                                  "t_start_s": h.t_start_s, "t_end_s": h.t_end_s });
                self.say("hold", msg);
            }
            self.seen_holds = holds.len();
        }
        for m in &motions[self.seen_releases.min(motions.len())..] {
            let msg = json!({ "axis": axis, "from": m.extrema[0].v,
                              "t_release_s": self.rec.t(m.start), "extrema": m.extrema.len() });
            self.say("release", msg);
        }
        self.seen_releases = motions.len();
        if self.bridged > 0 {
            progress_note = Some(format!(
                "{} samples lost on the link, bridged (at most {MAX_BRIDGED_SAMPLES} in a row)",
                self.bridged
            ));
        }
        // A release (or a swing) beyond what the step takes refuses it at once.
        let range = step.release_range();
        if let Some(rr) = range {
            let (unit, scale) = match axis {
                Axis::Plunge => ("mm", 1e3),
                Axis::Pitch => ("rad", 1.0),
            };
            let widest = motions
                .iter()
                .flat_map(|m| m.extrema.iter().map(|e| e.v))
                .fold(0.0f64, |w, v| if v.abs() > w.abs() { v } else { w });
            let from = motions
                .iter()
                .map(|m| m.extrema[0].v)
                .fold(0.0f64, |w, v| if v.abs() > w.abs() { v } else { w });
            if widest.abs() > rr.max {
                let what = if from.abs() >= widest.abs() {
                    format!("released from {:.3} {unit}", from * scale)
                } else {
                    format!("the wing swung to {:.3} {unit}", widest * scale)
                };
                self.refuse(format!(
                    "too large: {what}, beyond the {} {unit} this step takes; {} {} and let go",
                    crate::model::profile::approx(rr.max * scale),
                    match axis {
                        Axis::Plunge => "push it to",
                        Axis::Pitch => "twist it to",
                    },
                    rr.describe(axis)
                ));
                return;
            }
        }
        let mut warnings = Vec::new();
        let ctx = self.context();
        let note = dependency_note(step, &ctx);
        let fitted = fit_step(step, &self.rec, &ctx, &mut warnings);
        // Done means the operator let go: at rest, and for a static step back near zero (a
        // hold is steady too).
        let near_zero = self.recent.back().is_some_and(|&(h, a)| match axis {
            Axis::Plunge => h.abs() < min_x,
            Axis::Pitch => a.abs() < min_x,
        });
        let rest = self.at_rest() && (!statik || near_zero);
        let (unit, scale) = match axis {
            Axis::Plunge => ("mm", 1e3),
            Axis::Pitch => ("rad", 1.0),
        };
        let mut progress = if statik {
            vec![format!(
                "holds captured: {} ({} reached moving {}, {} moving {})",
                holds.len(),
                holds.iter().filter(|h| h.dir > 0.0).count(),
                if axis == Axis::Plunge {
                    "down"
                } else {
                    "nose up"
                },
                holds.iter().filter(|h| h.dir < 0.0).count(),
                if axis == Axis::Plunge {
                    "up"
                } else {
                    "nose down"
                },
            )]
        } else {
            vec![format!(
                "releases: {}{}",
                motions.len(),
                motions
                    .iter()
                    .map(|m| format!(" from {:.3} {unit}", m.extrema[0].v * scale))
                    .collect::<String>()
            )]
        };
        // The releases still to do (the instructions ask for some each way).
        let mut to_do = Vec::new();
        if let Some(rr) = range {
            let (pos, neg) = step.directions();
            let counted: Vec<f64> = motions
                .iter()
                .map(|m| m.extrema[0].v)
                .filter(|&v| rr.counts(v))
                .collect();
            let ups = counted.iter().filter(|v| **v > 0.0).count();
            let downs = counted.len() - ups;
            if ups == 0 {
                to_do.push(format!("a release {pos} ({})", rr.describe(axis)));
            }
            if downs == 0 {
                to_do.push(format!("a release {neg} ({})", rr.describe(axis)));
            }
            if to_do.is_empty() && counted.len() < rr.count {
                to_do.push(format!("one more release ({})", rr.describe(axis)));
            }
        }
        let releases_done = to_do.is_empty();
        let waiting = |rest: bool| -> String {
            match (to_do.is_empty(), rest) {
                (true, _) => "all releases done: waiting for the wing to come to rest, then \
                              the fit"
                    .into(),
                (false, false) => format!(
                    "let the wing ring down and come to rest, then {}",
                    to_do.join(", then ")
                ),
                (false, true) => format!("still to do: {}", to_do.join(", then ")),
            }
        };
        // Nothing to judge yet: no hold for a static step, no release for the others (a wing
        // held still before its release is not a maneuver yet).
        let nothing_done = if statik {
            holds.is_empty()
        } else {
            motions.is_empty()
        };
        match fitted {
            Ok(r) => {
                let done = complete(&r) && releases_done;
                if (done && rest) || now {
                    self.warnings.extend(warnings);
                    self.notes[step.number() - 1] = note;
                    self.finish_step(r);
                    return;
                }
                progress.push(if done {
                    waiting(rest)
                } else if !releases_done {
                    format!("{}; Enter fits what there is now", waiting(self.at_rest()))
                } else {
                    "enough for a fit (Enter fits now); more maneuvers give a better one".into()
                });
            }
            Err(_) if !statik && motions.is_empty() && !now => {
                // Nothing released yet: where the wing is, and what to do.
                let x = self.recent.back().map_or(0.0, |&(h, a)| match axis {
                    Axis::Plunge => h,
                    Axis::Pitch => a,
                });
                progress.push(format!(
                    "no release yet; the wing is at {}: {}",
                    match axis {
                        Axis::Plunge => format!("{:.1} mm", x * 1e3),
                        Axis::Pitch => format!("{x:.3} rad"),
                    },
                    waiting(true).trim_start_matches("still to do: ")
                ));
            }
            Err(e) if still_missing(&e) || nothing_done => {
                if now {
                    self.refuse(e.to_string());
                    return;
                }
                progress.push(format!("still {e}"));
                if !statik && !releases_done {
                    progress.push(waiting(self.at_rest()));
                }
            }
            Err(e) => {
                // A bad maneuver: judged once the wing has settled (mid-motion data are
                // partial), except a release too large, which is known at once.
                if rest || now || matches!(e, FitError::TooLarge(_)) {
                    self.refuse(e.to_string());
                    return;
                }
                progress.push(format!("so far {e}"));
            }
        }
        progress.extend(progress_note);
        self.progress = progress;
    }

    fn finish_step(&mut self, r: StepResult) {
        let step = self.step();
        let i = step.number() - 1;
        let window = (self.rec.t0_s, self.rec.t0_s + self.rec.duration_s());
        if step != Step::PlungeMass {
            self.windows[i] = Some(window);
        }
        let values: Vec<Value> = r
            .values()
            .iter()
            .map(|v| json!({ "key": v.key, "value": v.value, "uncertainty": v.uncertainty, "method": v.method }))
            .collect();
        self.say(
            "result",
            json!({ "values": values, "used": r.used(), "t_start_s": window.0, "t_end_s": window.1,
                    "tare": { "fy_n": self.tare[0], "tz_nm": self.tare[1] },
                    "bridged_samples": self.bridged,
                    "note": self.notes[i] }),
        );
        self.results[i] = Some(r);
        self.phase = Phase::Result;
    }

    fn next_step(&mut self) {
        if self.step + 1 >= Step::ALL.len() {
            self.phase = Phase::Summary;
            self.say("summary", json!({ "identified": self.identified() }));
        } else {
            self.step += 1;
            self.enter_step();
        }
    }

    /// Applies an operator input.
    pub fn input(&mut self, input: Input) -> Result<(), InputError> {
        match (input, self.phase.clone()) {
            (Input::Accept, Phase::Result) => {
                self.accepted[self.step] = true;
                self.say("accepted", json!({}));
                self.next_step();
            }
            (Input::Accept, _) => {
                return Err(InputError::NotNow {
                    input: "accept",
                    reason: "there is no result to accept",
                });
            }
            (Input::Redo, Phase::Summary) => {
                return Err(InputError::NotNow {
                    input: "redo",
                    reason: "the session is finished",
                });
            }
            (Input::Redo, _) => {
                self.results[self.step] = None;
                self.notes[self.step] = None;
                self.accepted[self.step] = false;
                self.say("redo", json!({}));
                self.enter_step();
            }
            (Input::FitNow, Phase::Collecting) => self.evaluate(true),
            (Input::FitNow, _) => {
                return Err(InputError::NotNow {
                    input: "fit now",
                    reason: "the step is not recording",
                });
            }
            (Input::Skip, Phase::Summary) => {
                return Err(InputError::NotNow {
                    input: "skip",
                    reason: "the session is finished",
                });
            }
            (Input::Skip, _) => {
                self.results[self.step] = None;
                self.notes[self.step] = None;
                self.accepted[self.step] = false;
                self.say("skipped", json!({}));
                self.warnings.push(format!(
                    "{} skipped: its values stay the profile's",
                    self.step().key()
                ));
                self.next_step();
            }
            (Input::Mass { kg, uncertainty_kg }, Phase::Typing) => {
                if !(kg.is_finite() && kg > 0.0 && kg < 1000.0) {
                    return Err(InputError::BadMass {
                        kg,
                        reason: "a mass must be a positive number of kg below 1000".into(),
                    });
                }
                let m_w = self
                    .identified_value("inertia.m_w_kg")
                    .unwrap_or(self.profile.inertia.m_w_kg);
                if kg <= m_w {
                    return Err(InputError::BadMass {
                        kg,
                        reason: format!("the plunging mass includes the wing ({m_w:.3} kg)"),
                    });
                }
                // Cross-check with what step 6 measured: k_h / omega_h^2.
                let i = Step::PlungeMass.number() - 1;
                self.notes[i] = None;
                if let Some(StepResult::PlungeDecay(f)) =
                    &self.results[Step::PlungeDecay.number() - 1]
                {
                    let m_f = f.m_h_from_frequency;
                    let off = (kg - m_f) / m_f;
                    if m_f.is_finite() && m_f > 0.0 && off.abs() > MASS_CROSSCHECK_WARN {
                        let said = format!(
                            "step 6 gave m_h = {m_f:.2} kg from its frequency with k_h \
                             (k_h/omega_h^2); {kg} kg is {:+.0} % off",
                            off * 100.0
                        );
                        if off.abs() > MASS_CROSSCHECK_REFUSE {
                            return Err(InputError::BadMass {
                                kg,
                                reason: format!(
                                    "{said}, more than the {:.0} % a weighing can be off: \
                                     check the scale and the decimal separator",
                                    MASS_CROSSCHECK_REFUSE * 100.0
                                ),
                            });
                        }
                        let w = format!(
                            "{said}, more than {:.0} %: check the scale (and what the \
                             carriage carried on it)",
                            MASS_CROSSCHECK_WARN * 100.0
                        );
                        self.warnings.push(format!("plunge mass: {w}"));
                        self.notes[i] = Some(w);
                    }
                }
                let m = Estimate::new(kg, uncertainty_kg.max(0.0));
                self.finish_step(StepResult::PlungeMass { m_h: m });
            }
            (Input::Mass { .. }, _) => {
                return Err(InputError::NotNow {
                    input: "a typed mass",
                    reason: "the plunge mass step is not open",
                });
            }
        }
        Ok(())
    }

    fn identified_value(&self, key: &str) -> Option<f64> {
        self.results
            .iter()
            .flatten()
            .flat_map(|r| r.values())
            .find(|v| v.key == key)
            .map(|v| v.number())
    }

    /// Every accepted value.
    pub fn identified(&self) -> Vec<Identified> {
        self.results
            .iter()
            .zip(&self.accepted)
            .filter(|(_, a)| **a)
            .flat_map(|(r, _)| r.iter().flat_map(|r| r.values()))
            .collect()
    }

    /// The accepted results.
    pub fn accepted_results(&self) -> Vec<&StepResult> {
        self.results
            .iter()
            .zip(&self.accepted)
            .filter(|(_, a)| **a)
            .filter_map(|(r, _)| r.as_ref())
            .collect()
    }
}

/// The current profile with the identified values, their uncertainties in `[uncertainty]` (as
/// that table holds them: expanded, `UNCERTAINTY_COVERAGE_K` times the 1-sd values the fits
/// give) and where each came from in `[provenance]`.
pub fn identified_profile(
    base: &Profile,
    values: &[Identified],
    name: &str,
    provenance: impl Fn(&Identified) -> String,
) -> Profile {
    let mut p = base.clone();
    p.name = name.to_string();
    p.description = format!(
        "Identified by flutterlab from wind-off maneuvers; values not identified are {}'s.",
        base.name
    );
    for v in values {
        let x = v.number();
        let u = v.uncertainty.as_f64().unwrap_or(0.0);
        match v.key {
            "inertia.m_w_kg" => p.inertia.m_w_kg = x,
            "inertia.x_w_m" => p.inertia.x_w_m = x,
            "inertia.i_w_kg_m2" => p.inertia.i_w_kg_m2 = x,
            "inertia.i_a_kg_m2" => p.inertia.i_a_kg_m2 = x,
            "inertia.m_h_kg" => p.inertia.m_h_kg = x,
            "stiffness.k_h_n_m" => p.stiffness.k_h_n_m = x,
            "stiffness.k_a_lin_nm_rad" => p.stiffness.k_a_lin_nm_rad = x,
            "damping.zeta_a" => p.damping.zeta_a = x,
            "damping.zeta_h" => p.damping.zeta_h = x,
            "damping.coulomb_f_d_n" => p.damping.coulomb_f_d_n = x,
            "stiffness.cam_nm" => {
                if let (Value::Array(c), Value::Array(cu)) = (&v.value, &v.uncertainty) {
                    for i in 0..4 {
                        p.stiffness.cam_nm[i] = c[i].as_f64().unwrap_or(f64::NAN);
                        p.uncertainty.insert(
                            format!("stiffness.cam_nm[{i}]"),
                            UNCERTAINTY_COVERAGE_K * cu[i].as_f64().unwrap_or(0.0),
                        );
                    }
                }
            }
            _ => continue,
        }
        if v.key != "stiffness.cam_nm" {
            p.uncertainty
                .insert(v.key.to_string(), UNCERTAINTY_COVERAGE_K * u);
        }
        p.provenance.insert(v.key.to_string(), provenance(v));
    }
    p
}

/// A simulated operator for rehearsals and for `flutterlab identify --sim`: does what each
/// step asks (locks, displacements, holds, releases, the weighing) through the source's
/// controls, and accepts results.
pub struct Rehearsal {
    step: Option<Step>,
    script: VecDeque<Act>,
    wait_until: f64,
    /// The mass the scale shows, kg.
    pub scale_kg: f64,
    /// Accept each result (headless); the console leaves that to the operator.
    pub auto_accept: bool,
}

/// What a rehearsal does next.
#[derive(Debug, Clone, PartialEq)]
pub enum RehearsalAction {
    Control(crate::session::Control),
    Input(Input),
}

#[derive(Debug, Clone, PartialEq)]
enum Act {
    Hold(Axis, f64),
    Release,
    Wait(f64),
    WaitRest,
}

impl Rehearsal {
    /// An operator whose scale shows `scale_kg` for the plunge mass.
    pub fn new(scale_kg: f64) -> Rehearsal {
        Rehearsal {
            step: None,
            script: VecDeque::new(),
            wait_until: 0.0,
            scale_kg,
            auto_accept: true,
        }
    }

    /// The hand's maneuvers for a step.
    fn script(step: Step) -> VecDeque<Act> {
        use Act::*;
        let hold_s = crate::sim::HAND_MOVE_S + 1.4;
        let mut v = Vec::new();
        let release_from = |v: &mut Vec<Act>, axis, x| {
            v.extend([Hold(axis, x), Wait(hold_s), Release, Wait(0.2), WaitRest]);
        };
        match step {
            Step::PlungeInertia => {
                for x in [12e-3, -12e-3, 15e-3] {
                    release_from(&mut v, Axis::Plunge, x);
                }
            }
            Step::PitchInertia => {
                for x in [0.12, -0.1] {
                    release_from(&mut v, Axis::Pitch, x);
                }
            }
            Step::PlungeStatic => {
                for mm in [
                    3.0, 6.0, 9.0, 12.0, 8.0, 4.0, -3.0, -6.0, -9.0, -12.0, -8.0, -4.0,
                ] {
                    v.extend([Hold(Axis::Plunge, mm * 1e-3), Wait(hold_s)]);
                }
                v.extend([Release, Wait(0.2), WaitRest]);
            }
            Step::PitchStatic => {
                for sign in [1.0, -1.0] {
                    for a in [0.01, 0.02, 0.03, 0.04, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3] {
                        v.extend([Hold(Axis::Pitch, sign * a), Wait(hold_s)]);
                    }
                }
                v.extend([Release, Wait(0.2), WaitRest]);
            }
            Step::PitchDecay => {
                for x in [0.05, -0.045] {
                    release_from(&mut v, Axis::Pitch, x);
                }
            }
            Step::PlungeDecay => {
                for x in [18e-3, -15e-3] {
                    release_from(&mut v, Axis::Plunge, x);
                }
            }
            Step::PlungeMass => {}
        }
        v.into()
    }

    /// What to do at sample time `t_s` given where the procedure is and what the source says
    /// about the locks.
    pub fn next(
        &mut self,
        id: &Identification,
        cond: Conditions,
        t_s: f64,
    ) -> Option<RehearsalAction> {
        use crate::session::Control;
        let step = id.step();
        match id.phase() {
            Phase::Checking | Phase::Taring { .. } => {
                if let Some(moving) = step.moving() {
                    let locked = match moving {
                        Axis::Plunge => Axis::Pitch,
                        Axis::Pitch => Axis::Plunge,
                    };
                    for (axis, want) in [(locked, true), (moving, false)] {
                        let is = match axis {
                            Axis::Plunge => cond.plunge_locked,
                            Axis::Pitch => cond.pitch_locked,
                        };
                        if is.is_some_and(|l| l != want) {
                            return Some(RehearsalAction::Control(Control::Lock {
                                axis,
                                locked: want,
                            }));
                        }
                    }
                }
                self.step = None;
                None
            }
            Phase::Collecting => {
                if self.step != Some(step) {
                    self.step = Some(step);
                    self.script = Rehearsal::script(step);
                    self.wait_until = t_s;
                }
                if t_s < self.wait_until {
                    return None;
                }
                loop {
                    match self.script.front()? {
                        Act::Wait(s) => {
                            self.wait_until = t_s + s;
                            self.script.pop_front();
                            return None;
                        }
                        Act::WaitRest => {
                            if !id.at_rest() {
                                return None;
                            }
                            self.script.pop_front();
                        }
                        Act::Hold(axis, x) => {
                            let c = Control::Hold {
                                axis: *axis,
                                target: *x,
                            };
                            self.script.pop_front();
                            return Some(RehearsalAction::Control(c));
                        }
                        Act::Release => {
                            self.script.pop_front();
                            return Some(RehearsalAction::Control(Control::Release));
                        }
                    }
                }
            }
            Phase::Typing => Some(RehearsalAction::Input(Input::Mass {
                kg: (self.scale_kg * 100.0).round() / 100.0,
                uncertainty_kg: 0.005,
            })),
            Phase::Result if self.auto_accept => {
                self.step = None;
                Some(RehearsalAction::Input(Input::Accept))
            }
            Phase::Result | Phase::Refused { .. } | Phase::Summary => None,
        }
    }

    /// Whether the current step's maneuvers are all done.
    pub fn finished_step(&self) -> bool {
        self.step.is_some() && self.script.is_empty()
    }
}

/// A CSV file of one maneuver (`t_s,h_m,alpha_rad,fy_n,tz_nm`, a header line, SI units, a
/// constant sample rate) as a [`Record`]. Errors name the file, the line and the column.
pub fn record_from_csv(text: &str, file: &str) -> Result<Record, String> {
    const COLUMNS: [&str; 5] = ["t_s", "h_m", "alpha_rad", "fy_n", "tz_nm"];
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or_else(|| {
        format!(
            "{file}: empty file, expected the header line {}",
            COLUMNS.join(",")
        )
    })?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut col = [0usize; 5];
    for (i, want) in COLUMNS.iter().enumerate() {
        col[i] = names.iter().position(|n| n == want).ok_or_else(|| {
            format!(
                "{file}:1: missing column `{want}` (header has {}); expected {}",
                names.join(","),
                COLUMNS.join(",")
            )
        })?;
    }
    let mut rec = Record::default();
    let mut times = Vec::new();
    for (n, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut v = [0.0; 5];
        for (i, c) in col.iter().enumerate() {
            let f = fields.get(*c).ok_or_else(|| {
                format!(
                    "{file}:{}: {} fields, column `{}` missing",
                    n + 1,
                    fields.len(),
                    COLUMNS[i]
                )
            })?;
            v[i] = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{file}:{}: column `{}`: `{f}` is not a finite number",
                        n + 1,
                        COLUMNS[i]
                    )
                })?;
        }
        times.push((n + 1, v[0]));
        rec.push(v[1], v[2], v[3], v[4], None);
    }
    if times.len() < 3 {
        return Err(format!("{file}: {} data lines, far too few", times.len()));
    }
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1].1 - w[0].1).collect();
    steps.sort_by(f64::total_cmp);
    let dt = steps[steps.len() / 2];
    if dt.is_nan() || dt <= 0.0 {
        return Err(format!("{file}: time does not increase"));
    }
    for w in times.windows(2) {
        let d = w[1].1 - w[0].1;
        if (d - dt).abs() > 0.01 * dt {
            return Err(format!(
                "{file}:{}: the sample rate is not constant: t_s steps by {d} s here, {dt} s elsewhere",
                w[1].0
            ));
        }
    }
    rec.t0_s = times[0].1;
    rec.dt_s = dt;
    Ok(rec)
}

/// What the source knows about the locks: the simulator knows them; a rig link and a replay do
/// not sense them here (the data show whether the locked axis moved).
pub fn conditions(status: &crate::session::SourceStatus) -> Conditions {
    match status.kind {
        crate::session::SourceKind::Sim => Conditions {
            plunge_locked: Some(status.plunge_locked),
            pitch_locked: Some(status.pitch_locked),
        },
        _ => Conditions::default(),
    }
}

/// After the acquisition was polled (and each new sample pushed into `id`): the procedure's
/// messages go to the recording, and the rehearsal, if any, does its next action. The console
/// and `flutterlab identify` both call this, so they behave alike.
pub fn service(
    acq: &mut crate::session::Acquisition,
    id: &mut Identification,
    hand: Option<&mut Rehearsal>,
    t_s: f64,
) -> Result<(), String> {
    for m in id.take_messages() {
        acq.record_procedure(crate::record::IDENTIFY_TOPIC, &m);
    }
    let Some(hand) = hand else { return Ok(()) };
    let cond = conditions(&acq.status());
    // A few actions at once at most (a lock, then the next move), so the data show each.
    for _ in 0..3 {
        match hand.next(id, cond, t_s) {
            None => break,
            Some(RehearsalAction::Control(c)) => {
                acq.apply(c.clone())
                    .map_err(|e| format!("the rehearsal's {} was refused: {e}", c.name()))?;
                if matches!(c, crate::session::Control::Lock { .. }) {
                    break;
                }
            }
            Some(RehearsalAction::Input(i)) => {
                id.input(i).map_err(|e| e.to_string())?;
                break;
            }
        }
    }
    for m in id.take_messages() {
        acq.record_procedure(crate::record::IDENTIFY_TOPIC, &m);
    }
    Ok(())
}

/// Runs a whole session on a simulator source with the rehearsal's hand (`scale_kg` on the
/// scale), accepting every result and redoing a refused maneuver up to twice; `on_sample` sees
/// every sample. The headless `flutterlab identify --sim` and the tests run this.
pub fn rehearse(
    acq: &mut crate::session::Acquisition,
    current: &Profile,
    scale_kg: f64,
    max_s: f64,
) -> Result<Identification, String> {
    let mut session = Identification::new(current, acq.sample_rate_hz());
    let mut hand = Rehearsal::new(scale_kg);
    let mut redos = 0;
    let mut t = 0.0;
    let chunk = 0.01;
    let mut samples = Vec::new();
    while *session.phase() != Phase::Summary {
        if let Some(why) = acq.stop_requested() {
            return Err(why);
        }
        t += chunk;
        if t > max_s {
            return Err(format!(
                "the rehearsed session did not finish in {max_s} s (at step {}, {})",
                session.step().number(),
                session.step().key()
            ));
        }
        samples.clear();
        acq.poll(t, |s| samples.push(*s));
        let cond = conditions(&acq.status());
        for s in &samples {
            session.push(s, cond);
        }
        for n in acq.take_notices() {
            if let crate::session::acquisition::Notice::Alarm { message, .. } = n {
                session.alarm(&message);
            }
        }
        if let Phase::Refused { reason } = session.phase().clone() {
            redos += 1;
            if redos > 2 {
                return Err(format!(
                    "step {} ({}) refused {redos} times, last: {reason}",
                    session.step().number(),
                    session.step().key()
                ));
            }
            tracing::warn!(step = session.step().key(), %reason, "refused; redoing");
            session.input(Input::Redo).map_err(|e| e.to_string())?;
        }
        service(acq, &mut session, Some(&mut hand), t)?;
    }
    Ok(session)
}

/// The warning that the current profile's `k_a_lin` is not its cam's linearisation over
/// [`fit::K_A_LIN_RANGE_RAD`] (Table 3's is not): the identified one follows the holds. The
/// console, `identify --sim`, `--from` and `--csv` all give it.
pub fn k_a_lin_warning(profile: &Profile) -> Option<String> {
    let cam_lin = fit::cam_linearised(&profile.stiffness.cam_nm, fit::K_A_LIN_RANGE_RAD);
    let k = profile.stiffness.k_a_lin_nm_rad;
    (profile.stiffness.cam_nm[0] > 0.0 && ((k - cam_lin) / cam_lin).abs() > 0.05).then(|| {
        format!(
            "the current profile's k_a_lin ({k:.3} N m/rad) is not its cam's linearisation \
             over {} rad ({cam_lin:.3}): the identified k_a_lin follows the holds, and zeta_a \
             (c_a = 2 zeta_a sqrt(I_a k_a_lin)) and the linear flutter speed move with it",
            fit::K_A_LIN_RANGE_RAD
        )
    })
}

/// A record's sample rate may differ from the profile's `rig.sample_rate_hz` by this factor
/// either way (another acquisition system); beyond it the time column is taken for a unit
/// slip and the step refused. Beyond [`RATE_WARN_FACTOR`] it is said.
pub const RATE_REFUSE_FACTOR: f64 = 10.0;
/// See [`RATE_REFUSE_FACTOR`].
pub const RATE_WARN_FACTOR: f64 = 1.5;

/// The record's sample rate against the profile's: `Err` (refused) beyond
/// [`RATE_REFUSE_FACTOR`], a warning beyond [`RATE_WARN_FACTOR`].
pub fn check_sample_rate(rec: &Record, profile: &Profile) -> Result<Option<String>, String> {
    let rate = 1.0 / rec.dt_s;
    let want = profile.rig.sample_rate_hz;
    let q = rate / want;
    let num = crate::model::profile::approx;
    if !q.is_finite() || !(1.0 / RATE_REFUSE_FACTOR..=RATE_REFUSE_FACTOR).contains(&q) {
        let slip = [(1e-3, "t_s looks like ms"), (1e-6, "t_s looks like us")]
            .into_iter()
            .find(|(f, _)| (q / f).ln().abs() < 2f64.ln())
            .map_or(String::new(), |(_, s)| format!(": {s}"));
        return Err(format!(
            "t_s steps by {} s ({} Hz), {} times the sample rate of the profile's rig ({} Hz, \
             rig.sample_rate_hz){slip}; give t_s in seconds, or identify against a profile \
             with the acquisition's sample rate",
            num(rec.dt_s),
            num(rate),
            num(q),
            num(want)
        ));
    }
    Ok(
        (!(1.0 / RATE_WARN_FACTOR..=RATE_WARN_FACTOR).contains(&q)).then(|| {
            format!(
                "sampled at {} Hz, the profile's rig at {} Hz (rig.sample_rate_hz): the fits use \
                 the data's own rate",
                num(rate),
                num(want)
            )
        }),
    )
}

/// How far an identified value may lie from the current profile's (a factor either way)
/// before it is refused as a unit or scale slip of a channel.
pub const PLAUSIBLE_FACTOR: f64 = 10.0;

/// The unit slips named when a value is off: the channel (index in `[F_y, T_z, h, alpha]`),
/// what it looks like, and the factor a reading in that unit is of the SI one.
const SLIPS: [(usize, &str, f64); 6] = [
    (0, "F_y looks like kN", 1e-3),
    (1, "T_z looks like kN m", 1e-3),
    (1, "T_z looks like N mm", 1e3),
    (2, "h looks like mm", 1e3),
    (3, "alpha looks like mrad", 1e3),
    (3, "alpha looks like degrees", 180.0 / std::f64::consts::PI),
];

/// How an identified value scales with each channel `[F_y, T_z, h, alpha]` (its exponent), and
/// its value in the profile; `None` for the values not checked against the profile (the typed
/// mass, the damping ratios, which are checked on their own).
fn channel_exponents(key: &str) -> Option<[i32; 4]> {
    Some(match key {
        "inertia.m_w_kg" | "stiffness.k_h_n_m" => [1, 0, -1, 0],
        "inertia.x_w_m" => [-1, 1, 0, 0],
        "inertia.i_w_kg_m2"
        | "inertia.i_a_kg_m2"
        | "stiffness.k_a_lin_nm_rad"
        | "stiffness.cam_nm" => [0, 1, 0, -1],
        "damping.coulomb_f_d_n" => [1, 0, 0, 0],
        _ => return None,
    })
}

/// The channels named for a key, as in a file's header.
fn channels_of(exp: &[i32; 4]) -> String {
    let names = ["F_y", "T_z", "h", "alpha"];
    let v: Vec<&str> = (0..4).filter(|&i| exp[i] != 0).map(|i| names[i]).collect();
    v.join(" and ")
}

/// Why a step's identified values are not to be believed, beyond its fit's own checks: a value
/// or uncertainty not finite, a damping ratio outside 0..1, a value more than
/// [`PLAUSIBLE_FACTOR`] from the current profile's (with the unit slip it looks like), a
/// c.g. off the chord.
pub fn implausible(r: &StepResult, current: &Profile) -> Option<String> {
    let base = crate::model::Params::from_profile(current);
    let num = crate::model::profile::approx;
    for v in r.values() {
        let us: Vec<f64> = match &v.uncertainty {
            Value::Array(a) => a.iter().map(|u| u.as_f64().unwrap_or(f64::NAN)).collect(),
            u => vec![u.as_f64().unwrap_or(f64::NAN)],
        };
        let xs: Vec<f64> = match &v.value {
            Value::Array(a) => a.iter().map(|u| u.as_f64().unwrap_or(f64::NAN)).collect(),
            u => vec![u.as_f64().unwrap_or(f64::NAN)],
        };
        if let Some(i) = (0..xs.len()).find(|&i| !(xs[i].is_finite() && us[i].is_finite())) {
            return Some(format!(
                "{} = {} +- {}: not a finite number",
                short_name(v.key),
                xs[i],
                us[i]
            ));
        }
        let x = xs[0];
        if v.key.starts_with("damping.zeta") && !(0.0..1.0).contains(&x) {
            return Some(format!(
                "{} = {}: a free decay's damping ratio lies between 0 and 1",
                short_name(v.key),
                num(x)
            ));
        }
        if v.key == "inertia.x_w_m" && x.abs() > 2.0 * current.geometry.semichord_m {
            let exp = channel_exponents(v.key).unwrap_or_default();
            return Some(format!(
                "{} = {}: the wing's c.g. lies off its chord ({} m){}",
                short_name(v.key),
                num(x),
                num(2.0 * current.geometry.semichord_m),
                slip_hint(x / current.inertia.x_w_m, &exp)
            ));
        }
        let Some(exp) = channel_exponents(v.key) else {
            continue;
        };
        let cur = if v.key == "stiffness.cam_nm" {
            current.stiffness.cam_nm[0]
        } else {
            crate::model::Param::from_key(v.key).map_or(f64::NAN, |k| base[k])
        };
        if v.key == "inertia.x_w_m" || !(cur.is_finite() && cur > 0.0) {
            continue;
        }
        let q = x / cur;
        if !(1.0 / PLAUSIBLE_FACTOR..=PLAUSIBLE_FACTOR).contains(&q) {
            return Some(format!(
                "{} = {} is {} times the current profile's {} (more than {PLAUSIBLE_FACTOR}x \
                 off){}",
                short_name(v.key),
                num(x),
                num(q),
                num(cur),
                slip_hint(q, &exp)
            ));
        }
    }
    None
}

/// The unit slips that would make a value `q` times what it should be, or the channels to
/// check.
fn slip_hint(q: f64, exp: &[i32; 4]) -> String {
    let hits: Vec<&str> = SLIPS
        .iter()
        .filter(|(ch, _, f)| {
            let e = exp[*ch];
            e != 0 && (q / f.powi(e)).ln().abs() < 2f64.ln()
        })
        .map(|(_, s, _)| *s)
        .collect();
    if hits.is_empty() {
        format!(
            ": check the units and scale of {} (SI: N, N m, m, rad); if the rig really changed \
             that much, identify against a profile closer to it (--profile)",
            channels_of(exp)
        )
    } else {
        format!(
            ": {} (the data must be in N, N m, m, rad)",
            hits.join(", or ")
        )
    }
}

/// The plunging mass the plunge decay's frequency implies (`k_h/omega^2`) may differ from the
/// profile's `m_h` by this fraction before the two are called inconsistent.
pub const M_H_FREQUENCY_TOLERANCE: f64 = 0.15;

/// Why an identified profile must not be written: what its own loader would refuse
/// ([`Profile::validate`]), and results of different steps that contradict each other (the
/// plunge decay's frequency against `k_h` and `m_h`). Empty when it may be written.
pub fn profile_refusals(written: &Profile, results: &[&StepResult]) -> Vec<String> {
    let num = crate::model::profile::approx;
    let mut out = Vec::new();
    if let Err((key, msg)) = written.validate() {
        let typed = results
            .iter()
            .any(|r| matches!(r, StepResult::PlungeMass { .. }));
        let hint = if key.starts_with("inertia.m_") && typed {
            " (check the typed plunge mass: the whole plunging assembly, wing, cam and carriage)"
        } else {
            ""
        };
        out.push(format!(
            "the identified profile would be refused on loading: {key}: {msg}{hint}"
        ));
    }
    let m_h = written.inertia.m_h_kg;
    for r in results {
        if let StepResult::PlungeDecay(f) = r {
            let m = f.m_h_from_frequency;
            if !(m.is_finite() && ((m - m_h) / m_h).abs() <= M_H_FREQUENCY_TOLERANCE) {
                out.push(format!(
                    "the steps disagree: the plunge decay rings at {} Hz, which with k_h = {} N/m \
                     means a plunging mass of {} kg, but m_h = {} kg (more than {} % apart): a \
                     channel's unit differs between the steps (F_y or h in plunge_static, or t_s), \
                     or the typed mass is wrong",
                    num(f.freq_hz),
                    num(written.stiffness.k_h_n_m),
                    num(m),
                    num(m_h),
                    M_H_FREQUENCY_TOLERANCE * 100.0
                ));
            }
        }
    }
    out
}

/// The steps of the procedure that neither gave a result nor an error.
pub fn missing_steps(off: &Offline) -> Vec<Step> {
    Step::ALL
        .into_iter()
        .filter(|s| {
            !off.results.iter().any(|r| r.step() == *s) && !off.errors.iter().any(|(e, _)| e == s)
        })
        .collect()
}

/// The steps' data fitted offline (CSV files, a recording): results in step order, and the
/// steps that could not give their values with the reason.
#[derive(Debug, Clone, Default)]
pub struct Offline {
    pub results: Vec<StepResult>,
    pub errors: Vec<(Step, String)>,
    pub warnings: Vec<String>,
}

/// Fits each step's record in the wizard's order (the static steps before the decays that use
/// them); a step that fails is reported and the others still fit.
pub fn fit_offline(
    records: Vec<(Step, Record)>,
    mass: Option<Estimate>,
    profile: &Profile,
) -> Offline {
    let det = Detection::for_encoders(
        profile.sensors.plunge_encoder_m_per_count,
        profile.sensors.pitch_encoder_rad_per_count,
    );
    let mut out = Offline::default();
    out.warnings.extend(k_a_lin_warning(profile));
    let mut plunge_static = None;
    let mut pitch_static = None;
    let mut records = records;
    records.sort_by_key(|(s, _)| s.number());
    for (step, rec) in &records {
        match check_sample_rate(rec, profile) {
            Ok(w) => out
                .warnings
                .extend(w.map(|w| format!("{}: {w}", step.key()))),
            Err(e) => {
                out.errors.push((*step, e));
                continue;
            }
        }
        let ctx = FitContext {
            det,
            profile,
            plunge_static: plunge_static.as_ref(),
            pitch_static: pitch_static.as_ref(),
        };
        match fit_step(*step, rec, &ctx, &mut out.warnings) {
            Ok(r) => {
                if let Some(why) = implausible(&r, profile) {
                    out.errors.push((*step, format!("implausible: {why}")));
                    continue;
                }
                match &r {
                    StepResult::PlungeStatic(f) => plunge_static = Some(f.clone()),
                    StepResult::PitchStatic(f) => pitch_static = Some(f.clone()),
                    _ => {}
                }
                out.results.push(r);
            }
            Err(e) => out.errors.push((*step, e.to_string())),
        }
    }
    if let Some(m) = mass {
        out.results.push(StepResult::PlungeMass { m_h: m });
    }
    out.results.sort_by_key(|r| r.step().number());
    out
}

/// Each step's record.
pub type StepRecords = Vec<(Step, Record)>;

/// The accepted steps of a recorded identification session: each step's data window and tare
/// from its last accepted result on `/identify`, cut from the recording's samples, and the
/// typed plunge mass.
pub fn recorded_session(
    rec: &crate::record::Recording,
) -> Result<(StepRecords, Option<Estimate>), String> {
    let msgs = rec.procedure(crate::record::IDENTIFY_TOPIC);
    if msgs.is_empty() {
        return Err(format!(
            "{}: no {} messages: not a recorded identification session",
            rec.path().display(),
            crate::record::IDENTIFY_TOPIC
        ));
    }
    struct Win {
        t0: f64,
        t1: f64,
        tare: [f64; 2],
    }
    let mut last_result: std::collections::HashMap<Step, (Option<Win>, Option<Estimate>)> =
        Default::default();
    let mut accepted: Vec<(Step, Option<Win>, Option<Estimate>)> = Vec::new();
    for (i, m) in msgs.iter().enumerate() {
        let kind = m.get("kind").and_then(Value::as_str).unwrap_or("");
        let step = m
            .get("step")
            .and_then(Value::as_str)
            .and_then(Step::from_key);
        let Some(step) = step else {
            return Err(format!(
                "{}: {} message #{i} names no step ({m})",
                rec.path().display(),
                crate::record::IDENTIFY_TOPIC
            ));
        };
        match kind {
            "result" => {
                let num = |v: Option<&Value>| v.and_then(Value::as_f64);
                let win = match (num(m.get("t_start_s")), num(m.get("t_end_s"))) {
                    (Some(t0), Some(t1)) => Some(Win {
                        t0,
                        t1,
                        tare: [
                            num(m.pointer("/tare/fy_n")).unwrap_or(0.0),
                            num(m.pointer("/tare/tz_nm")).unwrap_or(0.0),
                        ],
                    }),
                    _ => None,
                };
                let mass = (step == Step::PlungeMass)
                    .then(|| {
                        let v = m.pointer("/values/0")?;
                        Some(Estimate::new(
                            v.get("value")?.as_f64()?,
                            v.get("uncertainty")?.as_f64()?,
                        ))
                    })
                    .flatten();
                last_result.insert(step, (win, mass));
            }
            "accepted" => {
                if let Some((w, m)) = last_result.remove(&step) {
                    accepted.retain(|(s, _, _)| *s != step);
                    accepted.push((step, w, m));
                }
            }
            _ => {}
        }
    }
    let samples = rec.read_samples().map_err(|e| e.to_string())?;
    let info = rec.info();
    let rate = info
        .nominal_sample_rate_hz
        .or(info.sample_rate_hz)
        .ok_or_else(|| format!("{}: no sample rate", rec.path().display()))?;
    let dt = 1.0 / rate;
    let mut out = Vec::new();
    let mut mass = None;
    for (step, win, m) in accepted {
        if step == Step::PlungeMass {
            mass = m;
            continue;
        }
        let Some(w) = win else { continue };
        let mut r = Record {
            t0_s: w.t0,
            dt_s: dt,
            ..Record::default()
        };
        for s in samples
            .iter()
            .filter(|s| s.t_s >= w.t0 - 0.5 * dt && s.t_s < w.t1 - 0.5 * dt)
        {
            r.push(
                s.get(Channel::Plunge),
                s.get(Channel::Pitch),
                s.get(Channel::BalanceFy) - w.tare[0],
                s.get(Channel::BalanceTz) - w.tare[1],
                Some((s.get(Channel::AccelH), s.get(Channel::AccelA))),
            );
        }
        out.push((step, r));
    }
    Ok((out, mass))
}

/// The JSON report of `flutterlab identify`: `parameters` keyed by profile key, `steps` with
/// what each used (or why it failed), `warnings`.
pub fn report_json(
    results: &[&StepResult],
    errors: &[(Step, String)],
    warnings: &[String],
) -> Value {
    let mut params = serde_json::Map::new();
    let mut steps = serde_json::Map::new();
    for r in results {
        for v in r.values() {
            params.insert(
                v.key.to_string(),
                json!({ "value": v.value, "uncertainty": v.uncertainty, "step": v.step, "method": v.method }),
            );
        }
        steps.insert(r.step().key().to_string(), r.used());
    }
    for (s, e) in errors {
        steps.insert(s.key().to_string(), json!({ "error": e }));
    }
    json!({ "parameters": params, "steps": steps, "warnings": warnings })
}

/// One row of the summary: an identified value against the current profile.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    pub key: String,
    pub value: f64,
    pub uncertainty: f64,
    pub current: f64,
}

impl SummaryRow {
    pub fn change_pct(&self) -> f64 {
        100.0 * (self.value - self.current) / self.current
    }
}

/// The identified values against `current` (the cam term by term).
pub fn summary_rows(values: &[Identified], current: &Profile) -> Vec<SummaryRow> {
    let mut rows = Vec::new();
    for v in values {
        if v.key == "stiffness.cam_nm" {
            if let (Value::Array(c), Value::Array(u)) = (&v.value, &v.uncertainty) {
                for i in 0..4 {
                    rows.push(SummaryRow {
                        key: format!("stiffness.cam_nm[{i}]"),
                        value: c[i].as_f64().unwrap_or(f64::NAN),
                        uncertainty: u[i].as_f64().unwrap_or(f64::NAN),
                        current: current.stiffness.cam_nm[i],
                    });
                }
            }
            continue;
        }
        let p = crate::model::Params::from_profile(current);
        let cur = crate::model::Param::from_key(v.key).map_or(f64::NAN, |k| p[k]);
        rows.push(SummaryRow {
            key: v.key.to_string(),
            value: v.number(),
            uncertainty: v.uncertainty.as_f64().unwrap_or(f64::NAN),
            current: cur,
        });
    }
    rows
}

/// The linear flutter speed (p-method, section-6.2 model) of a profile, m/s.
pub fn flutter_speed(p: &Profile) -> Option<f64> {
    let aero = crate::model::AeroModel::new(crate::model::AeroKind::Section62);
    crate::model::flutter::analyze(p, aero, &crate::model::flutter::default_range(p))
        .ok()?
        .flutter
        .map(|f| f.flutter_speed)
}
