//! Parameter profiles: the rig's identified parameters, geometry, sensors and safety limits.
//!
//! Profiles are TOML documents (see `profiles/nata2.toml`). Units are part of every key name.
//! Parsing is pure: [`Profile::from_toml_str`] takes the text and a name to report errors
//! against; reading the file is the caller's business (the model layer does no I/O).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// A parameter profile, one TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Short human name shown in the console header.
    pub name: String,
    /// Free text: where the numbers come from.
    #[serde(default)]
    pub description: String,
    /// `true` for nondimensional profiles (b = rho = omega_alpha = 1).
    #[serde(default)]
    pub nondimensional: bool,
    pub air: Air,
    pub geometry: Geometry,
    pub inertia: Inertia,
    pub stiffness: Stiffness,
    pub damping: Damping,
    pub aero: Aero,
    pub rig: Rig,
    pub sensors: Sensors,
    pub limits: Limits,
    /// One-sigma-like spread (+/-) of identified values, keyed by `section.key`, in the units
    /// of that key.
    #[serde(default)]
    pub uncertainty: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Air {
    /// Air density, kg/m^3.
    pub rho_kg_m3: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Semichord b, m.
    pub semichord_m: f64,
    /// Span s, m.
    pub span_m: f64,
    /// Pitch-axis position a, semichords aft of mid-chord (quarter chord: -0.5).
    pub pitch_axis_a: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Inertia {
    /// Wing mass m_w, kg (the part in front of the balance).
    pub m_w_kg: f64,
    /// Wing moment of inertia about the pitch axis I_w, kg m^2.
    pub i_w_kg_m2: f64,
    /// Wing c.g. offset aft of the pitch axis x_w, m.
    pub x_w_m: f64,
    /// Total plunging mass m_h, kg (wing, cam, carriage).
    pub m_h_kg: f64,
    /// Total pitch inertia I_a, kg m^2 (wing and cam).
    pub i_a_kg_m2: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stiffness {
    /// Plunge stiffness k_h, N/m.
    pub k_h_n_m: f64,
    /// Linearised pitch stiffness k_a_lin, N m/rad.
    pub k_a_lin_nm_rad: f64,
    /// Cam polynomial k1..k4: F_ka = k1*a + k2*a^2 + k3*a^3 + k4*a^4, N m for a in rad.
    pub cam_nm: [f64; 4],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    /// Pitch damping ratio zeta_a (viscous, on I_a and k_a_lin), 0 <= zeta < 1.
    pub zeta_a: f64,
    /// Plunge damping ratio zeta_h (viscous case), 0 <= zeta < 1.
    pub zeta_h: f64,
    /// Coulomb friction force F_d of the plunge bearings, N (Coulomb case).
    pub coulomb_f_d_n: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aero {
    /// Lift-curve slope CL_alpha, 1/rad.
    pub cl_alpha_per_rad: f64,
    /// Moment-curve slope CM_alpha about the pitch axis, 1/rad (the CM_alpha moment variant).
    pub cm_alpha_per_rad: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// Data-acquisition sample rate, Hz (1 to 2000).
    pub sample_rate_hz: f64,
}

/// Sensor characteristics: resolution (one count) and noise (standard deviation) per channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// Plunge encoder resolution, m per count.
    pub plunge_encoder_m_per_count: f64,
    /// Pitch encoder resolution, rad per count.
    pub pitch_encoder_rad_per_count: f64,
    /// Balance normal force F_y: N per count and noise, N.
    pub balance_fy_n_per_count: f64,
    pub balance_fy_noise_n: f64,
    /// Balance pitching moment T_z: N m per count and noise, N m.
    pub balance_tz_nm_per_count: f64,
    pub balance_tz_noise_nm: f64,
    /// Accelerometers (plunge, m/s^2; pitch, rad/s^2): per count and noise.
    pub accel_h_m_s2_per_count: f64,
    pub accel_h_noise_m_s2: f64,
    pub accel_a_rad_s2_per_count: f64,
    pub accel_a_noise_rad_s2: f64,
    /// Pitot dynamic pressure: Pa per count and noise, Pa.
    pub pitot_pa_per_count: f64,
    pub pitot_noise_pa: f64,
    /// Gust sniffer: volts per count, volts per rad of flow angle, offset volts, noise volts.
    pub sniffer_v_per_count: f64,
    pub sniffer_v_per_rad: f64,
    pub sniffer_offset_v: f64,
    pub sniffer_noise_v: f64,
    /// Seed of the noise generator (runs with the same seed are identical).
    pub noise_seed: u64,
}

/// Safety limits: the console alarms, and a run counts as diverged, beyond these.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Plunge amplitude alarm, m.
    pub plunge_alarm_m: f64,
    /// Pitch amplitude alarm, rad.
    pub pitch_alarm_rad: f64,
}

/// Where an error was found in a profile.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    pub line: usize,
    pub column: usize,
}

/// A profile that could not be read, with the file, position and key at fault.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileError {
    pub file: String,
    pub location: Option<Location>,
    /// Dotted key path, e.g. `inertia.m_w_kg`, when known.
    pub key: Option<String>,
    pub message: String,
}

impl fmt::Display for ProfileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(loc) = &self.location {
            write!(f, ":{}:{}", loc.line, loc.column)?;
        }
        if let Some(key) = &self.key {
            write!(f, ": key `{key}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ProfileError {}

/// Line and column (1-based) of a byte offset.
fn line_col(text: &str, offset: usize) -> Location {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    Location { line, column }
}

/// Finds the position of `section.key` (or a top-level `key`) in the text by scanning table
/// headers; good for the flat profile layout.
fn find_key(text: &str, path: &str) -> Option<Location> {
    let (section, key) = match path.rsplit_once('.') {
        Some((s, k)) if !path.starts_with("uncertainty.") => (s, k),
        _ => match path.strip_prefix("uncertainty.") {
            Some(k) => ("uncertainty", k),
            None => ("", path),
        },
    };
    let mut current = String::new();
    let mut offset = 0usize;
    for raw in text.split_inclusive('\n') {
        let line = raw.trim();
        if line.starts_with('[') {
            current = line
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string();
        } else if current == section {
            let name = line
                .split('=')
                .next()
                .unwrap_or("")
                .trim()
                .trim_matches('"');
            if line.contains('=') && name == key {
                let col = raw.find(|c: char| !c.is_whitespace()).unwrap_or(0);
                return Some(line_col(text, offset + col));
            }
        }
        offset += raw.len();
    }
    None
}

/// Extracts the field name from serde messages like "unknown field `foo`".
fn backticked(msg: &str) -> Option<&str> {
    let start = msg.find('`')? + 1;
    let len = msg[start..].find('`')?;
    Some(&msg[start..start + len])
}

/// The parameters that may carry an uncertainty, as `section.key`.
pub const UNCERTAIN_KEYS: &[&str] = &[
    "inertia.m_w_kg",
    "inertia.i_w_kg_m2",
    "inertia.x_w_m",
    "inertia.m_h_kg",
    "inertia.i_a_kg_m2",
    "stiffness.k_h_n_m",
    "stiffness.k_a_lin_nm_rad",
    "damping.zeta_a",
    "damping.zeta_h",
    "damping.coulomb_f_d_n",
    "aero.cl_alpha_per_rad",
    "aero.cm_alpha_per_rad",
];

/// Highest sample rate the simulator and the rig link serve, Hz.
pub const MAX_SAMPLE_RATE_HZ: f64 = 2000.0;

impl Profile {
    /// Parses and checks a profile. `file` names the source in error messages.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Profile, ProfileError> {
        let profile: Profile = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            let location = e.span().map(|s| line_col(text, s.start));
            let key = backticked(&msg).map(str::to_string);
            ProfileError {
                file: file.to_string(),
                location,
                key,
                message: msg,
            }
        })?;
        profile.validate().map_err(|(key, message)| ProfileError {
            file: file.to_string(),
            location: find_key(text, &key),
            key: Some(key),
            message,
        })?;
        Ok(profile)
    }

    /// Serialises the profile as TOML (e.g. the result of an identification).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("profile serialises")
    }

    /// Physical checks; returns the key at fault and what is wrong.
    pub fn validate(&self) -> Result<(), (String, String)> {
        fn err(key: &str, msg: impl Into<String>) -> Result<(), (String, String)> {
            Err((key.to_string(), msg.into()))
        }
        let finite = [
            ("air.rho_kg_m3", self.air.rho_kg_m3),
            ("geometry.semichord_m", self.geometry.semichord_m),
            ("geometry.span_m", self.geometry.span_m),
            ("geometry.pitch_axis_a", self.geometry.pitch_axis_a),
            ("inertia.m_w_kg", self.inertia.m_w_kg),
            ("inertia.i_w_kg_m2", self.inertia.i_w_kg_m2),
            ("inertia.x_w_m", self.inertia.x_w_m),
            ("inertia.m_h_kg", self.inertia.m_h_kg),
            ("inertia.i_a_kg_m2", self.inertia.i_a_kg_m2),
            ("stiffness.k_h_n_m", self.stiffness.k_h_n_m),
            ("stiffness.k_a_lin_nm_rad", self.stiffness.k_a_lin_nm_rad),
            ("damping.zeta_a", self.damping.zeta_a),
            ("damping.zeta_h", self.damping.zeta_h),
            ("damping.coulomb_f_d_n", self.damping.coulomb_f_d_n),
            ("aero.cl_alpha_per_rad", self.aero.cl_alpha_per_rad),
            ("aero.cm_alpha_per_rad", self.aero.cm_alpha_per_rad),
            ("rig.sample_rate_hz", self.rig.sample_rate_hz),
            ("limits.plunge_alarm_m", self.limits.plunge_alarm_m),
            ("limits.pitch_alarm_rad", self.limits.pitch_alarm_rad),
        ];
        for (key, v) in finite {
            if !v.is_finite() {
                return err(key, format!("must be a finite number, got {v}"));
            }
        }
        for (i, k) in self.stiffness.cam_nm.iter().enumerate() {
            if !k.is_finite() {
                return err("stiffness.cam_nm", format!("k{} must be finite", i + 1));
            }
        }
        let positive = [
            ("air.rho_kg_m3", self.air.rho_kg_m3, "air density"),
            (
                "geometry.semichord_m",
                self.geometry.semichord_m,
                "a semichord",
            ),
            ("geometry.span_m", self.geometry.span_m, "a span"),
            ("inertia.m_w_kg", self.inertia.m_w_kg, "a mass"),
            (
                "inertia.i_w_kg_m2",
                self.inertia.i_w_kg_m2,
                "a moment of inertia",
            ),
            ("inertia.m_h_kg", self.inertia.m_h_kg, "a mass"),
            (
                "inertia.i_a_kg_m2",
                self.inertia.i_a_kg_m2,
                "a moment of inertia",
            ),
            ("stiffness.k_h_n_m", self.stiffness.k_h_n_m, "a stiffness"),
            (
                "stiffness.k_a_lin_nm_rad",
                self.stiffness.k_a_lin_nm_rad,
                "a stiffness",
            ),
            (
                "limits.plunge_alarm_m",
                self.limits.plunge_alarm_m,
                "a limit",
            ),
            (
                "limits.pitch_alarm_rad",
                self.limits.pitch_alarm_rad,
                "a limit",
            ),
        ];
        for (key, v, what) in positive {
            if v <= 0.0 {
                return err(key, format!("must be positive ({what}), got {v}"));
            }
        }
        if !(-1.0..=1.0).contains(&self.geometry.pitch_axis_a) {
            return err(
                "geometry.pitch_axis_a",
                format!(
                    "must lie on the chord, between -1 (leading edge) and 1 (trailing edge), got {}",
                    self.geometry.pitch_axis_a
                ),
            );
        }
        if self.inertia.m_w_kg > self.inertia.m_h_kg {
            return err(
                "inertia.m_w_kg",
                format!(
                    "the wing mass {} kg exceeds the whole plunging mass m_h_kg {} kg",
                    self.inertia.m_w_kg, self.inertia.m_h_kg
                ),
            );
        }
        if self.inertia.i_w_kg_m2 > self.inertia.i_a_kg_m2 {
            return err(
                "inertia.i_w_kg_m2",
                format!(
                    "the wing inertia {} exceeds the whole pitch inertia i_a_kg_m2 {}",
                    self.inertia.i_w_kg_m2, self.inertia.i_a_kg_m2
                ),
            );
        }
        let s = self.inertia.m_w_kg * self.inertia.x_w_m;
        if s * s >= self.inertia.m_h_kg * self.inertia.i_a_kg_m2 {
            return err(
                "inertia.x_w_m",
                "the coupling m_w*x_w is so large that the mass matrix is not positive definite",
            );
        }
        for (key, z) in [
            ("damping.zeta_a", self.damping.zeta_a),
            ("damping.zeta_h", self.damping.zeta_h),
        ] {
            if !(0.0..1.0).contains(&z) {
                return err(
                    key,
                    format!("a damping ratio must satisfy 0 <= zeta < 1, got {z}"),
                );
            }
        }
        if self.damping.coulomb_f_d_n < 0.0 {
            return err(
                "damping.coulomb_f_d_n",
                format!(
                    "a friction force cannot be negative, got {}",
                    self.damping.coulomb_f_d_n
                ),
            );
        }
        if self.stiffness.cam_nm[0] <= 0.0 {
            return err(
                "stiffness.cam_nm",
                format!(
                    "the linear cam term k1 must be positive, got {}",
                    self.stiffness.cam_nm[0]
                ),
            );
        }
        let rate = self.rig.sample_rate_hz;
        if !(1.0..=MAX_SAMPLE_RATE_HZ).contains(&rate) {
            return err(
                "rig.sample_rate_hz",
                format!("must be between 1 and {MAX_SAMPLE_RATE_HZ} Hz, got {rate}"),
            );
        }
        let fastest = self
            .uncoupled_frequencies_hz()
            .1
            .max(self.uncoupled_frequencies_hz().0);
        if rate < 10.0 * fastest {
            return err(
                "rig.sample_rate_hz",
                format!(
                    "{rate} Hz is too slow for a structure with a {fastest:.2} Hz mode: \
                     use at least ten samples per period ({:.0} Hz)",
                    10.0 * fastest
                ),
            );
        }
        let se = &self.sensors;
        let resolutions = [
            (
                "sensors.plunge_encoder_m_per_count",
                se.plunge_encoder_m_per_count,
            ),
            (
                "sensors.pitch_encoder_rad_per_count",
                se.pitch_encoder_rad_per_count,
            ),
            ("sensors.balance_fy_n_per_count", se.balance_fy_n_per_count),
            (
                "sensors.balance_tz_nm_per_count",
                se.balance_tz_nm_per_count,
            ),
            ("sensors.accel_h_m_s2_per_count", se.accel_h_m_s2_per_count),
            (
                "sensors.accel_a_rad_s2_per_count",
                se.accel_a_rad_s2_per_count,
            ),
            ("sensors.pitot_pa_per_count", se.pitot_pa_per_count),
            ("sensors.sniffer_v_per_count", se.sniffer_v_per_count),
            ("sensors.sniffer_v_per_rad", se.sniffer_v_per_rad),
        ];
        for (key, v) in resolutions {
            if !(v.is_finite() && v != 0.0) {
                return err(
                    key,
                    format!("a scale factor must be finite and non-zero, got {v}"),
                );
            }
        }
        let noises = [
            ("sensors.balance_fy_noise_n", se.balance_fy_noise_n),
            ("sensors.balance_tz_noise_nm", se.balance_tz_noise_nm),
            ("sensors.accel_h_noise_m_s2", se.accel_h_noise_m_s2),
            ("sensors.accel_a_noise_rad_s2", se.accel_a_noise_rad_s2),
            ("sensors.pitot_noise_pa", se.pitot_noise_pa),
            ("sensors.sniffer_noise_v", se.sniffer_noise_v),
            ("sensors.sniffer_offset_v", se.sniffer_offset_v),
        ];
        for (key, v) in noises {
            if !v.is_finite() || (v < 0.0 && !key.ends_with("offset_v")) {
                return err(
                    key,
                    format!("must be a finite, non-negative number, got {v}"),
                );
            }
        }
        for (key, v) in &self.uncertainty {
            let full = format!("uncertainty.{key}");
            if !UNCERTAIN_KEYS.contains(&key.as_str()) {
                return err(
                    &full,
                    format!(
                        "names no parameter that can carry an uncertainty; use one of {}",
                        UNCERTAIN_KEYS.join(", ")
                    ),
                );
            }
            if !(v.is_finite() && *v >= 0.0) {
                return err(
                    &full,
                    format!("an uncertainty must be finite and non-negative, got {v}"),
                );
            }
        }
        Ok(())
    }

    /// Uncoupled plunge and pitch natural frequencies, Hz: sqrt(k_h/m_h), sqrt(k_a_lin/I_a).
    pub fn uncoupled_frequencies_hz(&self) -> (f64, f64) {
        let tau = std::f64::consts::TAU;
        (
            (self.stiffness.k_h_n_m / self.inertia.m_h_kg).sqrt() / tau,
            (self.stiffness.k_a_lin_nm_rad / self.inertia.i_a_kg_m2).sqrt() / tau,
        )
    }

    /// Pitch natural frequency omega_alpha = sqrt(k_a_lin/I_a), rad/s.
    pub fn omega_alpha(&self) -> f64 {
        (self.stiffness.k_a_lin_nm_rad / self.inertia.i_a_kg_m2).sqrt()
    }

    /// The uncertainty of a parameter (`section.key`), zero when none is given.
    pub fn spread(&self, key: &str) -> f64 {
        self.uncertainty.get(key).copied().unwrap_or(0.0)
    }

    /// The default profile (`profiles/nata2.toml`), compiled in.
    pub fn nata2() -> Profile {
        Profile::from_toml_str(NATA2_TOML, "profiles/nata2.toml").expect("built-in profile")
    }

    /// The Hodges typical section (`profiles/hodges.toml`), compiled in.
    pub fn hodges() -> Profile {
        Profile::from_toml_str(HODGES_TOML, "profiles/hodges.toml").expect("built-in profile")
    }
}

/// Text of `profiles/nata2.toml`.
pub const NATA2_TOML: &str = include_str!("../../profiles/nata2.toml");
/// Text of `profiles/hodges.toml`.
pub const HODGES_TOML: &str = include_str!("../../profiles/hodges.toml");
