//! Parameter profiles: the rig's identified parameters, geometry, sensors and safety limits.
//!
//! Profiles are TOML documents (see `profiles/nata2.toml`). Units are part of every key name.
//! Parsing is pure: [`Profile::from_toml_str`] takes the text and a name to report errors
//! against; reading the file is the caller's business (the model layer does no I/O).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// Terms of the cam polynomial `F_ka = k1*a + k2*a^2 + k3*a^3 + k4*a^4`.
pub const CAM_TERMS: usize = 4;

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
    /// The trailing-edge flap, when the wing has one (`[flap]`; absent: no flap).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flap: Option<FlapProfile>,
    /// Expanded uncertainties (+/- U) of identified values, keyed by `section.key`, in the
    /// units of that key: `U = k u` with `u` the standard uncertainty (1 sd) and the coverage
    /// factor `k` = [`UNCERTAINTY_COVERAGE_K`] (2: about 95 % for a normal error). The
    /// prediction bands (`analysis::predict`) go to the value - U and + U; an identification
    /// writes `k` times its 1-sd values here; [`Profile::standard_uncertainty`] gives `u`.
    #[serde(default)]
    pub uncertainty: BTreeMap<String, f64>,
    /// Where identified values came from (an identification's recording, step and times), keyed
    /// like `[uncertainty]`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub provenance: BTreeMap<String, String>,
    /// The joint covariance (1 sd, not expanded) of parameters fitted together, e.g. the cam
    /// terms of the static pitch fit (`[covariance]`; absent: the `[uncertainty]` entries are
    /// independent). The Monte Carlo prediction (`analysis::monte_carlo`) draws these keys
    /// together from it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<Covariance>,
}

/// `[covariance]`: `keys` (dotted `[uncertainty]` keys) and the symmetric positive
/// semi-definite `matrix` of their 1-sd covariance, in the keys' units (row and column `i`
/// are `keys[i]`). Each key's variance is its `[uncertainty]` entry over
/// [`UNCERTAINTY_COVERAGE_K`], squared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Covariance {
    pub keys: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
}

/// Relative tolerance of the checks of a `[covariance]`: its symmetry and semi-definiteness
/// (on the correlation matrix) and the agreement of its variances with `[uncertainty]`.
pub const COVARIANCE_TOLERANCE: f64 = 1e-9;

impl Covariance {
    /// The lower-triangular `L` with `L L^T = matrix` (Cholesky, on the correlation matrix, so
    /// that keys of very different scales meet the same tolerance). A zero variance gives a
    /// zero row (a semi-definite matrix is allowed). `Err(problem)` names the row and column
    /// when the matrix is not square, not finite, not symmetric or not positive
    /// semi-definite.
    pub fn cholesky(&self) -> Result<Vec<Vec<f64>>, String> {
        let n = self.keys.len();
        let m = &self.matrix;
        if m.len() != n {
            return Err(format!(
                "{} rows for {n} keys: the matrix is n x n for n keys",
                m.len()
            ));
        }
        for (i, row) in m.iter().enumerate() {
            if row.len() != n {
                return Err(format!(
                    "row {} has {} entries for {n} keys",
                    i + 1,
                    row.len()
                ));
            }
            if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                return Err(format!(
                    "entry ({}, {}) is not a finite number",
                    i + 1,
                    j + 1
                ));
            }
            if row[i] < 0.0 {
                return Err(format!(
                    "the variance of {} (entry ({}, {})) is negative, {}",
                    self.keys[i],
                    i + 1,
                    i + 1,
                    num(row[i])
                ));
            }
        }
        let sd: Vec<f64> = (0..n).map(|i| m[i][i].sqrt()).collect();
        let corr = |i: usize, j: usize| {
            if sd[i] > 0.0 && sd[j] > 0.0 {
                m[i][j] / (sd[i] * sd[j])
            } else {
                m[i][j]
            }
        };
        for i in 0..n {
            for j in 0..i {
                let (a, b) = (m[i][j], m[j][i]);
                if (a - b).abs() > COVARIANCE_TOLERANCE * (sd[i] * sd[j]).max(a.abs().max(b.abs()))
                {
                    return Err(format!(
                        "not symmetric: entry ({}, {}) is {} and ({}, {}) is {}",
                        i + 1,
                        j + 1,
                        num(a),
                        j + 1,
                        i + 1,
                        num(b)
                    ));
                }
                if (sd[i] == 0.0 || sd[j] == 0.0) && a != 0.0 {
                    return Err(format!(
                        "not positive semi-definite: entry ({}, {}) is {} where a variance is 0",
                        i + 1,
                        j + 1,
                        num(a)
                    ));
                }
            }
        }
        // Cholesky of the correlation matrix R = D^-1/2 C D^-1/2.
        let mut l = vec![vec![0.0; n]; n];
        for j in 0..n {
            if sd[j] == 0.0 {
                continue;
            }
            let d = corr(j, j) - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
            if d < -COVARIANCE_TOLERANCE {
                return Err(format!(
                    "not positive semi-definite: {} is more than fully explained by the keys \
                     before it (pivot {} of the correlation matrix at row {}); a correlation \
                     beyond +/-1 or an inconsistent set",
                    self.keys[j],
                    num(d),
                    j + 1
                ));
            }
            if d <= COVARIANCE_TOLERANCE {
                // Fully correlated with the keys before it: its column below must agree.
                for i in j + 1..n {
                    let r = corr(i, j) - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
                    if r.abs() > COVARIANCE_TOLERANCE.sqrt() {
                        return Err(format!(
                            "not positive semi-definite: {} is fully correlated with the keys \
                             before it, but entry ({}, {}) does not follow",
                            self.keys[j],
                            i + 1,
                            j + 1
                        ));
                    }
                }
                continue;
            }
            let djj = d.sqrt();
            l[j][j] = djj;
            for i in j + 1..n {
                l[i][j] = (corr(i, j) - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / djj;
            }
        }
        // Back to the covariance's scale: L_C = D^1/2 L_R.
        for (i, row) in l.iter_mut().enumerate() {
            for v in row.iter_mut() {
                *v *= sd[i];
            }
        }
        Ok(l)
    }

    /// The checks against the profile's `[uncertainty]`: each key one that can carry an
    /// uncertainty, named once, with its `[uncertainty]` entry `k` times its standard
    /// deviation; the matrix as [`Covariance::cholesky`] needs it.
    fn validate(&self, uncertainty: &BTreeMap<String, f64>) -> Result<(), ProfileInvalid> {
        let bad = |field: &str, problem: String| {
            Err(ProfileInvalid {
                field: field.to_string(),
                problem,
            })
        };
        if self.keys.is_empty() {
            return bad(
                "covariance.keys",
                "no keys: name the parameters the matrix is of".into(),
            );
        }
        for (i, key) in self.keys.iter().enumerate() {
            if !UNCERTAIN_KEYS.contains(&key.as_str()) {
                return bad(
                    "covariance.keys",
                    format!(
                        "{key:?} names no parameter that can carry an uncertainty; use one of {}",
                        UNCERTAIN_KEYS.join(", ")
                    ),
                );
            }
            if self.keys[..i].contains(key) {
                return bad("covariance.keys", format!("{key:?} is named twice"));
            }
        }
        if let Err(problem) = self.cholesky() {
            return bad("covariance.matrix", problem);
        }
        for (i, key) in self.keys.iter().enumerate() {
            let u = UNCERTAINTY_COVERAGE_K * self.matrix[i][i].sqrt();
            let given = uncertainty.get(key).copied();
            if given.is_none_or(|g| (g - u).abs() > COVARIANCE_TOLERANCE.sqrt() * u.max(g)) {
                return bad(
                    &format!("uncertainty.{key}"),
                    format!(
                        "the [covariance] variance of {key} ({}) gives +/- U = {} (k = {}); \
                         [uncertainty] says {}",
                        num(self.matrix[i][i]),
                        num(u),
                        UNCERTAINTY_COVERAGE_K,
                        given.map_or("nothing".to_string(), num)
                    ),
                );
            }
        }
        Ok(())
    }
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
    #[serde(deserialize_with = "four_cam_terms")]
    pub cam_nm: [f64; CAM_TERMS],
}

/// Reads exactly four cam terms: serde's `[f64; 4]` takes the first four of a longer array and
/// drops the rest without a word.
fn four_cam_terms<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; CAM_TERMS], D::Error> {
    let terms = Vec::<f64>::deserialize(d)?;
    <[f64; CAM_TERMS]>::try_from(terms).map_err(|terms| {
        serde::de::Error::invalid_length(
            terms.len(),
            &"an array of the four cam terms k1..k4 (write 0.0 for an unused one)",
        )
    })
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

/// Safety limits: the console alarms, and a run counts as diverged, beyond these; and the
/// tunnel's speed range, the one place every command takes its speed limits from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Plunge amplitude alarm, m.
    pub plunge_alarm_m: f64,
    /// Pitch amplitude alarm, rad.
    pub pitch_alarm_rad: f64,
    /// Lowest tunnel speed a command accepts, m/s (profile units for nondimensional
    /// profiles); default 0.
    #[serde(default = "default_tunnel_speed_min")]
    pub tunnel_speed_min_m_s: f64,
    /// Highest tunnel speed a command accepts, m/s; default 50.
    #[serde(default = "default_tunnel_speed_max")]
    pub tunnel_speed_max_m_s: f64,
}

fn default_tunnel_speed_min() -> f64 {
    0.0
}

fn default_tunnel_speed_max() -> f64 {
    50.0
}

impl Limits {
    /// Checks a tunnel speed against the profile's range; the error names `what` (e.g. the
    /// command-line argument) and the range's keys.
    pub fn check_speed(&self, what: &str, u_m_s: f64) -> Result<(), String> {
        let (lo, hi) = (self.tunnel_speed_min_m_s, self.tunnel_speed_max_m_s);
        if u_m_s.is_finite() && (lo..=hi).contains(&u_m_s) {
            Ok(())
        } else {
            Err(format!(
                "{what}: {} m/s is outside the tunnel's range, {} to {} m/s \
                 (limits.tunnel_speed_min_m_s, limits.tunnel_speed_max_m_s in the profile)",
                num(u_m_s),
                num(lo),
                num(hi)
            ))
        }
    }
}

/// A computed number for a message, to four significant digits (`0.002654`, `-0.2327`,
/// `4.971e148`).
pub fn approx(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() || a == 0.0 || !(1e-4..1e7).contains(&a) {
        return num(v);
    }
    let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A number for a message: as written for ordinary magnitudes, in exponent form with at most
/// four significant digits for very large or very small ones (`1e300`, `4.971e148`; never
/// 300 digits).
pub fn num(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() || a == 0.0 || (1e-4..1e7).contains(&a) {
        return format!("{v}");
    }
    // `{:.3e}` always writes a point and three decimals: `1.500e-7`, trimmed to `1.5e-7`.
    let s = format!("{v:.3e}");
    match s.split_once('e') {
        Some((m, e)) => format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.')),
        None => s,
    }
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

/// Largest flap deflection limit a profile may give, rad (30 deg): beyond it thin-airfoil
/// theory, on which every flap term rests, is no guide.
pub const MAX_DEFLECTION_LIMIT_RAD: f64 = std::f64::consts::FRAC_PI_6;
/// Largest servo delay a profile may give, s.
pub const MAX_SERVO_DELAY_S: f64 = 0.1;

/// The profile's `[flap]` table: where the hinge is, how the servo moves the flap, its limits
/// and its encoder. Absent: the wing has no flap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlapProfile {
    /// Hinge position `c`, semichords aft of mid-chord, -1 < c < 1 (the flap's chord is
    /// `(1 - c)/2` of the wing's; 0.6 is a 20 % flap).
    pub hinge_c: f64,
    /// Servo natural frequency `f_n`, Hz (`omega_n = 2 pi f_n`; the -3 dB bandwidth for a
    /// damping ratio of 1/sqrt 2). At most half the sample rate.
    pub servo_bandwidth_hz: f64,
    /// Servo damping ratio `zeta`, 0 < zeta <= 10.
    pub servo_damping_ratio: f64,
    /// Pure delay between the command and the servo's response, s (0 to 0.1).
    pub servo_delay_s: f64,
    /// Largest deflection either way, rad (at most 30 deg).
    pub deflection_limit_rad: f64,
    /// Largest flap rate either way, rad/s.
    pub rate_limit_rad_s: f64,
    /// Flap encoder resolution, rad per count.
    pub encoder_rad_per_count: f64,
}

impl FlapProfile {
    /// Physical checks; returns the dotted key at fault (`flap.hinge_c`) and what is wrong.
    /// `sample_rate_hz` is the rig's (`rig.sample_rate_hz`).
    pub fn validate(&self, sample_rate_hz: f64) -> Result<(), ProfileInvalid> {
        let err = |key: &str, msg: String| {
            Err(ProfileInvalid {
                field: format!("flap.{key}"),
                problem: msg,
            })
        };
        let values = [
            ("hinge_c", self.hinge_c),
            ("servo_bandwidth_hz", self.servo_bandwidth_hz),
            ("servo_damping_ratio", self.servo_damping_ratio),
            ("servo_delay_s", self.servo_delay_s),
            ("deflection_limit_rad", self.deflection_limit_rad),
            ("rate_limit_rad_s", self.rate_limit_rad_s),
            ("encoder_rad_per_count", self.encoder_rad_per_count),
        ];
        for (key, v) in values {
            if !v.is_finite() {
                return err(key, format!("must be a finite number, got {v}"));
            }
        }
        if !(self.hinge_c > -1.0 && self.hinge_c < 1.0) {
            return err(
                "hinge_c",
                format!(
                    "the hinge must lie on the chord, strictly between -1 (leading edge: the \
                     whole wing) and 1 (trailing edge: no flap), in semichords aft of \
                     mid-chord, got {}",
                    num(self.hinge_c)
                ),
            );
        }
        let nyquist = sample_rate_hz / 2.0;
        if !(self.servo_bandwidth_hz > 0.0 && self.servo_bandwidth_hz <= nyquist) {
            return err(
                "servo_bandwidth_hz",
                format!(
                    "must be positive and at most half the sample rate ({} Hz, \
                     rig.sample_rate_hz / 2), got {}",
                    num(nyquist),
                    num(self.servo_bandwidth_hz)
                ),
            );
        }
        if !(self.servo_damping_ratio > 0.0 && self.servo_damping_ratio <= 10.0) {
            return err(
                "servo_damping_ratio",
                format!(
                    "must satisfy 0 < zeta <= 10 (an undamped servo never settles), got {}",
                    num(self.servo_damping_ratio)
                ),
            );
        }
        if !(0.0..=MAX_SERVO_DELAY_S).contains(&self.servo_delay_s) {
            return err(
                "servo_delay_s",
                format!(
                    "must be between 0 and {MAX_SERVO_DELAY_S} s, got {}",
                    num(self.servo_delay_s)
                ),
            );
        }
        if !(self.deflection_limit_rad > 0.0
            && self.deflection_limit_rad <= MAX_DEFLECTION_LIMIT_RAD)
        {
            return err(
                "deflection_limit_rad",
                format!(
                    "must be positive and at most {} rad (30 deg: the thin-airfoil flap terms \
                     hold for small deflections only), got {}",
                    num(MAX_DEFLECTION_LIMIT_RAD),
                    num(self.deflection_limit_rad)
                ),
            );
        }
        for (key, v, what) in [
            ("rate_limit_rad_s", self.rate_limit_rad_s, "a rate limit"),
            (
                "encoder_rad_per_count",
                self.encoder_rad_per_count,
                "a resolution",
            ),
        ] {
            if v <= 0.0 {
                return err(key, format!("must be positive ({what}), got {}", num(v)));
            }
        }
        Ok(())
    }

    /// Servo natural frequency `omega_n`, rad/s.
    pub fn omega_n(&self) -> f64 {
        std::f64::consts::TAU * self.servo_bandwidth_hz
    }

    /// The flap's chord as a fraction of the wing's, `(1 - c)/2`.
    pub fn chord_fraction(&self) -> f64 {
        (1.0 - self.hinge_c) / 2.0
    }

    /// The servo's flap acceleration for a (delayed) command `cmd`:
    /// `beta'' = omega_n^2 (cmd - beta) - 2 zeta omega_n beta'`.
    pub fn servo_acceleration(&self, cmd: f64, beta: f64, beta_d: f64) -> f64 {
        let w = self.omega_n();
        w * w * (cmd - beta) - 2.0 * self.servo_damping_ratio * w * beta_d
    }
}

/// What [`Profile::validate`] found physically wrong: the dotted key at fault (`field`, e.g.
/// `inertia.m_w_kg`) and the problem. [`ProfileInvalid::located`] adds the file and line where
/// the caller has the text.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {problem}")]
pub struct ProfileInvalid {
    pub field: String,
    pub problem: String,
}

impl ProfileInvalid {
    /// The error in `file`, at the line of its key in `text` (the profile's TOML).
    pub fn located(self, text: &str, file: &str) -> ProfileError {
        key_error(text, file, self.field, self.problem)
    }
}

/// Line and column (1-based) of a byte offset.
fn line_col(text: &str, offset: usize) -> Location {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    Location { line, column }
}

/// A dotted key as written (`a.b`, `"inertia.m_w_kg"`): its parts, unquoted, each with the
/// byte range it occupies in the text.
type KeyParts = Vec<(String, std::ops::Range<usize>)>;

/// Parses a (possibly dotted, possibly quoted) TOML key at the start of `s`, which begins at
/// byte `base` of the text; returns the parts and the rest of `s` after the key.
fn parse_key(s: &str, base: usize) -> Option<(KeyParts, &str)> {
    let mut parts = Vec::new();
    let mut rest = s;
    loop {
        let trimmed = rest.trim_start();
        let start = base + (s.len() - trimmed.len());
        let (name, len) = match trimmed.chars().next()? {
            q @ ('"' | '\'') => {
                let mut escaped = false;
                let close = trimmed[1..].find(|c: char| {
                    let end = c == q && !escaped;
                    escaped = q == '"' && c == '\\' && !escaped;
                    end
                })?;
                (trimmed[1..1 + close].to_string(), close + 2)
            }
            _ => {
                let len = trimmed
                    .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
                    .unwrap_or(trimmed.len());
                if len == 0 {
                    return None;
                }
                (trimmed[..len].to_string(), len)
            }
        };
        parts.push((name, start..start + len));
        rest = trimmed[len..].trim_start();
        match rest.strip_prefix('.') {
            Some(after) => rest = after,
            None => return Some((parts, rest)),
        }
    }
}

/// What a line of a profile holds, as far as keys go.
enum LineKind {
    /// A table header `[a.b]` or `[[a.b]]`, with the table's key.
    Header(KeyParts),
    /// `key = value`: the key (relative to the table) and the byte offset of the `=`.
    KeyValue(KeyParts, usize),
    /// Anything else: blank, comment, the continuation of a multi-line value, or broken.
    Other,
}

/// One line of a profile: where it starts, its text, the table it sits in (the last header
/// above it, empty for the top level) and what it holds.
struct Line<'a> {
    offset: usize,
    raw: &'a str,
    table: Vec<String>,
    kind: LineKind,
}

/// Splits a profile into lines, tracking the table each sits in by scanning the headers.
/// Line-based, so good for profiles as written (a key or header starts its line); a multi-line
/// string whose lines look like headers would confuse it.
fn lines(text: &str) -> impl Iterator<Item = Line<'_>> {
    let mut table = Vec::new();
    let mut offset = 0usize;
    text.split_inclusive('\n').map(move |raw| {
        let start = offset;
        offset += raw.len();
        let indent = raw.len() - raw.trim_start().len();
        let body = &raw[indent..];
        let kind = if let Some(inner) = body.strip_prefix('[') {
            let (inner, skip, close) = match inner.strip_prefix('[') {
                Some(i) => (i, 2, "]]"),
                None => (inner, 1, "]"),
            };
            match parse_key(inner, start + indent + skip) {
                Some((parts, rest)) if rest.starts_with(close) => {
                    table = parts.iter().map(|(n, _)| n.clone()).collect();
                    LineKind::Header(parts)
                }
                _ => LineKind::Other,
            }
        } else {
            match parse_key(body, start + indent) {
                // `rest` is a suffix of `raw`, so this is where the `=` sits.
                Some((parts, rest)) if rest.starts_with('=') => {
                    LineKind::KeyValue(parts, start + raw.len() - rest.len())
                }
                _ => LineKind::Other,
            }
        };
        Line {
            offset: start,
            raw,
            table: table.clone(),
            kind,
        }
    })
}

/// Joins key parts (possibly quoted, e.g. the `"section.key"` names in `[uncertainty]`) into
/// one dotted name.
fn dotted<S: AsRef<str>>(parts: &[S]) -> String {
    parts
        .iter()
        .map(AsRef::as_ref)
        .collect::<Vec<_>>()
        .join(".")
}

/// What sits at a byte offset of a profile, found from the line holding it.
struct KeyAt {
    /// Dotted path, in parts, of the key or table at the offset.
    path: Vec<String>,
    /// `true` when the offset is on the key (or header) itself; `false` when it is in the
    /// key's value (which may be an inline table or an array).
    on_key: bool,
}

/// The key at byte `offset`: on a header, the table (up to the part the offset falls in); on a
/// `key = value` line, the key within its table (in an inline table's value, the key the table
/// is bound to); on a continuation line of a multi-line value (an array split over lines), the
/// key that value belongs to when `continuation` is set.
fn key_at(text: &str, offset: usize, continuation: bool) -> Option<KeyAt> {
    let mut last_key: Option<Vec<String>> = None;
    for line in lines(text) {
        let end = line.offset + line.raw.len();
        let here = offset < end || end == text.len();
        // The parts up to and including the one the offset falls in (all of them when the
        // offset is on a dot, a bracket or the blanks around them).
        let upto = |parts: &KeyParts| -> Vec<String> {
            let n = parts
                .iter()
                .position(|(_, r)| r.contains(&offset))
                .map_or(parts.len(), |i| i + 1);
            parts[..n].iter().map(|(p, _)| p.clone()).collect()
        };
        match &line.kind {
            LineKind::Header(parts) => {
                last_key = None;
                if here {
                    return Some(KeyAt {
                        path: upto(parts),
                        on_key: true,
                    });
                }
            }
            LineKind::KeyValue(parts, eq) => {
                let mut full = line.table.clone();
                if here && offset < *eq {
                    full.extend(upto(parts));
                    return Some(KeyAt {
                        path: full,
                        on_key: true,
                    });
                }
                full.extend(parts.iter().map(|(p, _)| p.clone()));
                if here {
                    return Some(KeyAt {
                        path: full,
                        on_key: false,
                    });
                }
                last_key = Some(full);
            }
            LineKind::Other if here => {
                return continuation
                    .then_some(last_key)
                    .flatten()
                    .map(|path| KeyAt {
                        path,
                        on_key: false,
                    });
            }
            LineKind::Other => {}
        }
    }
    None
}

/// Finds the position of a dotted key (`section.key`, a top-level `key`, or
/// `uncertainty.section.key` for the quoted names in `[uncertainty]`): the start of its line.
fn find_key(text: &str, path: &str) -> Option<Location> {
    lines(text).find_map(|line| {
        let LineKind::KeyValue(parts, _) = &line.kind else {
            return None;
        };
        let mut full = line.table.clone();
        full.extend(parts.iter().map(|(p, _)| p.clone()));
        (dotted(&full) == path).then(|| {
            let col = line.raw.len() - line.raw.trim_start().len();
            line_col(text, line.offset + col)
        })
    })
}

/// The field named by serde's "unknown field `foo`" and "missing field `foo`" messages, and
/// whether it is missing. Other messages quote values in backticks, never keys.
fn serde_field(msg: &str) -> Option<(&str, bool)> {
    let (rest, missing) = match msg.strip_prefix("unknown field `") {
        Some(rest) => (rest, false),
        None => (msg.strip_prefix("missing field `")?, true),
    };
    Some((&rest[..rest.find('`')?], missing))
}

/// The dotted key a TOML error is about, from its span.
///
/// Syntax errors name the key on the line at fault when the line starts with one, and no key
/// otherwise. Unknown and missing fields are named with the table they are in (a missing
/// field's span is the table lacking it: its header, its key, or the top of the file for the
/// top level). Any other error (wrong type, wrong length, bad value) is about the value at the
/// span, named by its key.
fn error_key(text: &str, span: std::ops::Range<usize>, msg: &str, syntax: bool) -> Option<String> {
    if syntax {
        return key_at(text, span.start, false).map(|at| dotted(&at.path));
    }
    let path = match serde_field(msg) {
        Some((field, true)) => {
            // The top-level table's span is empty, at the start.
            let mut table = if span == (0..0) {
                Vec::new()
            } else {
                key_at(text, span.start, true).map_or_else(Vec::new, |at| at.path)
            };
            table.push(field.to_string());
            table
        }
        Some((field, false)) => match key_at(text, span.start, true) {
            Some(at) if at.on_key => at.path,
            Some(mut at) => {
                at.path.push(field.to_string());
                at.path
            }
            None => vec![field.to_string()],
        },
        None => key_at(text, span.start, true)?.path,
    };
    Some(dotted(&path))
}

/// Any TOML document of flutterlab (a profile, a sweep plan) read into `T`; an error names the
/// file, the line and column, and the dotted key at fault, as for a profile.
pub fn from_toml_located<T: serde::de::DeserializeOwned>(
    text: &str,
    file: &str,
) -> Result<T, ProfileError> {
    toml::from_str(text).map_err(|e| {
        let msg = e.message().to_string();
        let location = e.span().map(|s| line_col(text, s.start));
        // Syntax errors come from the parser; anything it accepts failed on the schema.
        let syntax = toml::de::DeTable::parse(text).is_err();
        let key = e.span().and_then(|s| error_key(text, s, &msg, syntax));
        ProfileError {
            file: file.to_string(),
            location,
            key,
            message: msg,
        }
    })
}

/// An error about the dotted `key` of a TOML document (`section.key`), located at its line.
pub fn key_error(text: &str, file: &str, key: String, message: String) -> ProfileError {
    ProfileError {
        file: file.to_string(),
        location: find_key(text, &key),
        key: Some(key),
        message,
    }
}

/// The coverage factor of a profile's `[uncertainty]` table: each entry is `k` standard
/// uncertainties (`k = 2`, about 95 % coverage for a normal error).
pub const UNCERTAINTY_COVERAGE_K: f64 = 2.0;

/// The parameters that may carry an uncertainty, as `section.key`.
pub const UNCERTAIN_KEYS: &[&str] = &[
    "inertia.m_w_kg",
    "inertia.i_w_kg_m2",
    "inertia.x_w_m",
    "inertia.m_h_kg",
    "inertia.i_a_kg_m2",
    "stiffness.k_h_n_m",
    "stiffness.k_a_lin_nm_rad",
    "stiffness.cam_nm[0]",
    "stiffness.cam_nm[1]",
    "stiffness.cam_nm[2]",
    "stiffness.cam_nm[3]",
    "damping.zeta_a",
    "damping.zeta_h",
    "damping.coulomb_f_d_n",
    "aero.cl_alpha_per_rad",
    "aero.cm_alpha_per_rad",
    "sensors.sniffer_v_per_rad",
    "sensors.sniffer_offset_v",
];

/// Highest sample rate the simulator and the rig link serve, Hz.
pub const MAX_SAMPLE_RATE_HZ: f64 = 2000.0;

impl Profile {
    /// Parses and checks a profile. `file` names the source in error messages.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Profile, ProfileError> {
        let profile: Profile = from_toml_located(text, file)?;
        profile.validate().map_err(|e| e.located(text, file))?;
        Ok(profile)
    }

    /// Serialises the profile as TOML (e.g. the result of an identification).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("profile serialises")
    }

    /// Physical checks; the refusal names the key at fault and what is wrong.
    pub fn validate(&self) -> Result<(), ProfileInvalid> {
        fn err(key: &str, msg: impl Into<String>) -> Result<(), ProfileInvalid> {
            Err(ProfileInvalid {
                field: key.to_string(),
                problem: msg.into(),
            })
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
            (
                "limits.tunnel_speed_min_m_s",
                self.limits.tunnel_speed_min_m_s,
            ),
            (
                "limits.tunnel_speed_max_m_s",
                self.limits.tunnel_speed_max_m_s,
            ),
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
                return err(key, format!("must be positive ({what}), got {}", num(v)));
            }
        }
        if !(-1.0..=1.0).contains(&self.geometry.pitch_axis_a) {
            return err(
                "geometry.pitch_axis_a",
                format!(
                    "must lie on the chord, between -1 (leading edge) and 1 (trailing edge), got {}",
                    num(self.geometry.pitch_axis_a)
                ),
            );
        }
        if self.inertia.m_w_kg > self.inertia.m_h_kg {
            return err(
                "inertia.m_w_kg",
                format!(
                    "the wing mass {} kg exceeds the whole plunging mass m_h_kg {} kg",
                    num(self.inertia.m_w_kg),
                    num(self.inertia.m_h_kg)
                ),
            );
        }
        if self.inertia.i_w_kg_m2 > self.inertia.i_a_kg_m2 {
            return err(
                "inertia.i_w_kg_m2",
                format!(
                    "the wing inertia {} exceeds the whole pitch inertia i_a_kg_m2 {}",
                    num(self.inertia.i_w_kg_m2),
                    num(self.inertia.i_a_kg_m2)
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
                    format!("a damping ratio must satisfy 0 <= zeta < 1, got {}", num(z)),
                );
            }
        }
        if self.damping.coulomb_f_d_n < 0.0 {
            return err(
                "damping.coulomb_f_d_n",
                format!(
                    "a friction force cannot be negative, got {}",
                    num(self.damping.coulomb_f_d_n)
                ),
            );
        }
        if self.stiffness.cam_nm[0] <= 0.0 {
            return err(
                "stiffness.cam_nm",
                format!(
                    "the linear cam term k1 must be positive, got {}",
                    num(self.stiffness.cam_nm[0])
                ),
            );
        }
        if let Some(a) = self.cam_pushes_at() {
            return err(
                "stiffness.cam_nm",
                format!(
                    "the cam must restore the wing over the pitch alarm range (+-{} rad, \
                     limits.pitch_alarm_rad), but at {} rad its moment is {} N m, pushing the \
                     wing away from zero",
                    num(self.limits.pitch_alarm_rad),
                    approx(a),
                    approx(self.cam_moment(a))
                ),
            );
        }
        let (lo, hi) = (
            self.limits.tunnel_speed_min_m_s,
            self.limits.tunnel_speed_max_m_s,
        );
        if lo < 0.0 {
            return err(
                "limits.tunnel_speed_min_m_s",
                format!("a tunnel speed cannot be negative, got {}", num(lo)),
            );
        }
        if hi <= lo {
            return err(
                "limits.tunnel_speed_max_m_s",
                format!(
                    "must be above limits.tunnel_speed_min_m_s ({} m/s), got {}",
                    num(lo),
                    num(hi)
                ),
            );
        }
        let rate = self.rig.sample_rate_hz;
        if !(1.0..=MAX_SAMPLE_RATE_HZ).contains(&rate) {
            return err(
                "rig.sample_rate_hz",
                format!(
                    "must be between 1 and {MAX_SAMPLE_RATE_HZ} Hz, got {}",
                    num(rate)
                ),
            );
        }
        // A mode no sample rate can follow is the structure's fault, not the rate's.
        let (f_h, f_a) = self.uncoupled_frequencies_hz();
        let fastest_followed = MAX_SAMPLE_RATE_HZ / 10.0;
        for (key, f, mode, k, inertia) in [
            (
                "stiffness.k_h_n_m",
                f_h,
                "plunge",
                self.stiffness.k_h_n_m,
                format!("inertia.m_h_kg = {} kg", num(self.inertia.m_h_kg)),
            ),
            (
                "stiffness.k_a_lin_nm_rad",
                f_a,
                "pitch",
                self.stiffness.k_a_lin_nm_rad,
                format!("inertia.i_a_kg_m2 = {} kg m^2", num(self.inertia.i_a_kg_m2)),
            ),
        ] {
            if f.is_nan() || f > fastest_followed {
                return err(
                    key,
                    format!(
                        "{} with {inertia} puts the {mode} mode at {} Hz, faster than the \
                         {MAX_SAMPLE_RATE_HZ} Hz the rig samples at most can follow (ten \
                         samples a period: at most {fastest_followed} Hz)",
                        num(k),
                        approx(f)
                    ),
                );
            }
        }
        let fastest = f_h.max(f_a);
        if rate < 10.0 * fastest {
            return err(
                "rig.sample_rate_hz",
                format!(
                    "{} Hz is too slow for a structure with a {fastest:.2} Hz mode: \
                     use at least ten samples per period ({:.0} Hz)",
                    num(rate),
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
                    format!("a scale factor must be finite and non-zero, got {}", num(v)),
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
                    format!("must be a finite, non-negative number, got {}", num(v)),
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
                    format!(
                        "an uncertainty must be finite and non-negative, got {}",
                        num(*v)
                    ),
                );
            }
        }
        if let Some(flap) = &self.flap {
            flap.validate(rate)?;
        }
        if let Some(c) = &self.covariance {
            c.validate(&self.uncertainty)?;
        }
        for key in self.provenance.keys() {
            if !UNCERTAIN_KEYS.contains(&key.as_str()) && key != "stiffness.cam_nm" {
                return err(
                    &format!("provenance.{key}"),
                    format!(
                        "names no identified parameter; use one of {}",
                        UNCERTAIN_KEYS.join(", ")
                    ),
                );
            }
        }
        Ok(())
    }

    /// The cam's moment F_ka(alpha) = k1*a + k2*a^2 + k3*a^3 + k4*a^4, N m.
    fn cam_moment(&self, a: f64) -> f64 {
        let [k1, k2, k3, k4] = self.stiffness.cam_nm;
        a * (k1 + a * (k2 + a * (k3 + a * k4)))
    }

    /// The first pitch angle within the alarm range (checked every 0.1 mrad out from zero,
    /// both ways) where the cam's moment does not have the sign of the angle, if any.
    fn cam_pushes_at(&self) -> Option<f64> {
        const STEP: f64 = 1e-4;
        let range = self.limits.pitch_alarm_rad;
        let n = (range / STEP).ceil().min(1e6) as u64;
        (1..=n).find_map(|i| {
            let a = (i as f64 * STEP).min(range);
            [a, -a]
                .into_iter()
                .find(|&a| (a * self.cam_moment(a)).is_nan() || a * self.cam_moment(a) <= 0.0)
        })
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

    /// The expanded uncertainty (+/- U, the `[uncertainty]` entry) of a parameter
    /// (`section.key`), zero when none is given.
    pub fn spread(&self, key: &str) -> f64 {
        self.uncertainty.get(key).copied().unwrap_or(0.0)
    }

    /// The standard uncertainty (1 sd) of a parameter: its `[uncertainty]` entry over the
    /// coverage factor [`UNCERTAINTY_COVERAGE_K`].
    pub fn standard_uncertainty(&self, key: &str) -> f64 {
        self.spread(key) / UNCERTAINTY_COVERAGE_K
    }

    /// The default profile (`profiles/nata2.toml`), compiled in.
    pub fn nata2() -> Profile {
        Profile::from_toml_str(NATA2_TOML, "profiles/nata2.toml").expect("built-in profile")
    }

    /// The default profile with the trailing-edge flap (`profiles/nata2-flap.toml`), compiled
    /// in.
    pub fn nata2_flap() -> Profile {
        Profile::from_toml_str(NATA2_FLAP_TOML, "profiles/nata2-flap.toml")
            .expect("built-in profile")
    }

    /// The Hodges typical section (`profiles/hodges.toml`), compiled in.
    pub fn hodges() -> Profile {
        Profile::from_toml_str(HODGES_TOML, "profiles/hodges.toml").expect("built-in profile")
    }
}

/// Text of `profiles/nata2.toml`.
pub const NATA2_TOML: &str = include_str!("../../profiles/nata2.toml");
/// Text of `profiles/nata2-flap.toml`.
pub const NATA2_FLAP_TOML: &str = include_str!("../../profiles/nata2-flap.toml");
/// Text of `profiles/hodges.toml`.
pub const HODGES_TOML: &str = include_str!("../../profiles/hodges.toml");
