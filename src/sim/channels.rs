//! The rig's measurement channels and the [`Sample`] that the rig (or its simulator) reports
//! once per sample period. Shared by the sensor model, the rig link, the recorder and the console.
//!
//! Balance convention (fixed here for all of flutterlab): `F_y` and `T_z` are the load the
//! wing applies to the balance (the mount), in the rig's axes: `F_y` positive down (the `h`
//! direction), `T_z` positive nose up (the `alpha` direction). Wind off and hands off,
//! `F_y = -m_w*(hdd + x_w*add)` and `T_z = -(I_w*add + m_w*x_w*hdd)`; held still against the
//! springs by a hand, `F_y = k_h*h` and `T_z = F_ka(alpha)`, plus in plunge, with Coulomb
//! friction, the friction the hold keeps from its last motion: `+F_d` for a hold reached moving
//! down, `-F_d` moving up (see `sim::rig`).

use crate::model::Profile;
use serde::{Deserialize, Serialize};

/// Number of measurement channels.
pub const N_CHANNELS: usize = 9;

/// Number of channels recordings and devices had before the flap encoder ([`Channel::Flap`]):
/// a recording of that layout still opens, its flap channel read as 0.
pub const N_CHANNELS_BEFORE_FLAP: usize = 8;

/// Index of each channel in [`Sample::values`] and [`Sample::counts`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(usize)]
pub enum Channel {
    /// Plunge encoder, m (down positive).
    Plunge = 0,
    /// Pitch encoder, rad (nose up positive).
    Pitch = 1,
    /// Balance normal force F_y, N.
    BalanceFy = 2,
    /// Balance pitching moment T_z, N m.
    BalanceTz = 3,
    /// Plunge accelerometer, m/s^2.
    AccelH = 4,
    /// Pitch (angular) accelerometer, rad/s^2.
    AccelA = 5,
    /// Pitot dynamic pressure, Pa.
    Pitot = 6,
    /// Gust sniffer, V.
    Sniffer = 7,
    /// Trailing-edge flap encoder, rad (trailing edge down positive; 0 on a wing without a
    /// flap).
    Flap = 8,
}

impl Channel {
    pub const ALL: [Channel; N_CHANNELS] = [
        Channel::Plunge,
        Channel::Pitch,
        Channel::BalanceFy,
        Channel::BalanceTz,
        Channel::AccelH,
        Channel::AccelA,
        Channel::Pitot,
        Channel::Sniffer,
        Channel::Flap,
    ];

    /// Channel name as used in recordings, CSV headers and the rig's device-info frame.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Plunge => "plunge",
            Channel::Pitch => "pitch",
            Channel::BalanceFy => "balance_fy",
            Channel::BalanceTz => "balance_tz",
            Channel::AccelH => "accel_h",
            Channel::AccelA => "accel_a",
            Channel::Pitot => "pitot",
            Channel::Sniffer => "sniffer",
            Channel::Flap => "flap",
        }
    }

    /// Engineering unit.
    pub fn unit(self) -> &'static str {
        match self {
            Channel::Plunge => "m",
            Channel::Pitch => "rad",
            Channel::BalanceFy => "N",
            Channel::BalanceTz => "N m",
            Channel::AccelH => "m/s^2",
            Channel::AccelA => "rad/s^2",
            Channel::Pitot => "Pa",
            Channel::Sniffer => "V",
            Channel::Flap => "rad",
        }
    }
}

/// A measurement channel as a device describes it or a recording stores it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChannelInfo {
    pub name: String,
    pub unit: String,
    /// Engineering units per count.
    pub scale: f64,
    /// Engineering value at zero counts.
    pub offset: f64,
}

/// Scale of the flap channel on a wing without a flap, rad per count (the channel reads 0; a
/// scale is still needed to turn counts into values): 4096 counts a revolution.
pub const FLAP_ENCODER_DEFAULT_RAD_PER_COUNT: f64 = std::f64::consts::TAU / 4096.0;

/// Linear calibration of every channel: `value = offset + scale * counts`. Read from a
/// recording made before the flap channel (8 entries each), the flap's is added (scale
/// [`FLAP_ENCODER_DEFAULT_RAD_PER_COUNT`], offset 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CalibrationIn")]
pub struct Calibration {
    pub scale: [f64; N_CHANNELS],
    pub offset: [f64; N_CHANNELS],
}

/// A calibration as stored: 9 channels, or 8 before the flap channel.
#[derive(Deserialize)]
struct CalibrationIn {
    scale: Vec<f64>,
    offset: Vec<f64>,
}

impl TryFrom<CalibrationIn> for Calibration {
    type Error = String;
    fn try_from(c: CalibrationIn) -> Result<Calibration, String> {
        Ok(Calibration {
            scale: pad_channels("scale", &c.scale, FLAP_ENCODER_DEFAULT_RAD_PER_COUNT)?,
            offset: pad_channels("offset", &c.offset, 0.0)?,
        })
    }
}

/// A per-channel array as stored: all [`N_CHANNELS`], or the [`N_CHANNELS_BEFORE_FLAP`] of a
/// recording made before the flap channel, `flap` then added for it.
pub fn pad_channels<T: Copy>(what: &str, v: &[T], flap: T) -> Result<[T; N_CHANNELS], String> {
    match v.len() {
        N_CHANNELS => Ok(std::array::from_fn(|i| v[i])),
        N_CHANNELS_BEFORE_FLAP => Ok(std::array::from_fn(|i| v.get(i).copied().unwrap_or(flap))),
        n => Err(format!(
            "the calibration's {what} has {n} entries, expected {N_CHANNELS} (or              {N_CHANNELS_BEFORE_FLAP} before the flap channel)"
        )),
    }
}

impl Calibration {
    /// The calibration the profile's sensor section describes.
    pub fn from_profile(p: &Profile) -> Calibration {
        let s = &p.sensors;
        let mut offset = [0.0; N_CHANNELS];
        offset[Channel::Sniffer as usize] = s.sniffer_offset_v;
        Calibration {
            scale: [
                s.plunge_encoder_m_per_count,
                s.pitch_encoder_rad_per_count,
                s.balance_fy_n_per_count,
                s.balance_tz_nm_per_count,
                s.accel_h_m_s2_per_count,
                s.accel_a_rad_s2_per_count,
                s.pitot_pa_per_count,
                s.sniffer_v_per_count,
                p.flap
                    .as_ref()
                    .map_or(FLAP_ENCODER_DEFAULT_RAD_PER_COUNT, |f| {
                        f.encoder_rad_per_count
                    }),
            ],
            offset,
        }
    }

    /// Engineering value of a count on a channel.
    #[inline]
    pub fn value(&self, ch: usize, counts: i32) -> f64 {
        self.offset[ch] + self.scale[ch] * counts as f64
    }

    /// Nearest count for an engineering value (saturating at the i32 range).
    #[inline]
    pub fn counts(&self, ch: usize, value: f64) -> i32 {
        let c = round_half_away((value - self.offset[ch]) / self.scale[ch]);
        c.clamp(i32::MIN as f64, i32::MAX as f64) as i32
    }

    /// Engineering values of a set of counts.
    pub fn values(&self, counts: &[i32; N_CHANNELS]) -> [f64; N_CHANNELS] {
        std::array::from_fn(|i| self.value(i, counts[i]))
    }
}

/// `x.round()` (half way rounds away from zero), without the library call `f64::round` is on
/// baseline x86-64: the conversion to an integer truncates in one instruction, and the
/// fraction `x - trunc(x)` is exact. The one difference: a negative value that rounds to zero
/// gives `+0.0` (equal to `-0.0`, and the same count).
#[inline]
pub fn round_half_away(x: f64) -> f64 {
    // 2^52: from here on every f64 is an integer (and NaN falls through unchanged)
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x;
    }
    let t = x as i64 as f64;
    let d = x - t;
    // without branches: the fractions are noise, a branch on them is mispredicted half the time
    let up = f64::from(u8::from(d >= 0.5));
    let down = f64::from(u8::from(d <= -0.5));
    t + up - down
}

/// Tunnel speed from the pitot's dynamic pressure, m/s (zero for non-positive pressure).
#[inline]
pub fn speed_from_pitot(q_pa: f64, rho: f64) -> f64 {
    if q_pa > 0.0 {
        (2.0 * q_pa / rho).sqrt()
    } else {
        0.0
    }
}

/// One sample as the rig reports it: a time stamp and raw counts on every channel, with the
/// engineering values the calibration gives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Sample time since the start of acquisition, s.
    pub t_s: f64,
    /// Raw counts, indexed by [`Channel`].
    pub counts: [i32; N_CHANNELS],
    /// Engineering values, indexed by [`Channel`] (units of [`Channel::unit`]).
    pub values: [f64; N_CHANNELS],
}

impl Sample {
    pub fn get(&self, ch: Channel) -> f64 {
        self.values[ch as usize]
    }

    pub fn from_counts(t_s: f64, counts: [i32; N_CHANNELS], cal: &Calibration) -> Sample {
        Sample {
            t_s,
            counts,
            values: cal.values(&counts),
        }
    }
}

/// The exact state of the simulated rig at a sample time: what the sensors measure.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Simulation time, s.
    pub t_s: f64,
    /// Plunge h, m (down positive), and its rate, m/s.
    pub h_m: f64,
    pub hd_m_s: f64,
    /// Pitch alpha, rad (nose up positive), and its rate, rad/s.
    pub alpha_rad: f64,
    pub ad_rad_s: f64,
    /// Accelerations, m/s^2 and rad/s^2.
    pub hdd_m_s2: f64,
    pub add_rad_s2: f64,
    /// Balance loads (see the module doc for the convention), N and N m.
    pub fy_n: f64,
    pub tz_nm: f64,
    /// Tunnel speed, m/s, and gust angle, rad.
    pub speed_m_s: f64,
    pub gust_rad: f64,
    /// Hand loads on the wing: force down positive, N; moment nose up positive, N m.
    pub hand_force_n: f64,
    pub hand_moment_nm: f64,
    /// Axis locks engaged, and whether the plunge bearings are sticking.
    pub plunge_locked: bool,
    pub pitch_locked: bool,
    pub sticking: bool,
    /// Trailing-edge flap angle, rad (trailing edge down positive), and its rate, rad/s; zero
    /// on a wing without a flap.
    #[serde(default)]
    pub flap_rad: f64,
    #[serde(default)]
    pub flap_rate_rad_s: f64,
    /// The flap command in force (the last given, before the servo's delay), rad.
    #[serde(default)]
    pub flap_cmd_rad: f64,
}
