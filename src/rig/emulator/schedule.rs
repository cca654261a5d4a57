//! Timed actions of the emulated rig (`--schedule`).

use serde::Serialize;

/// An action of a schedule (or of the operator).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum RigAction {
    /// Tunnel speed, m/s.
    Speed(f64),
    /// Displace the plunge by this much (m) and release.
    KickPlunge(f64),
    /// Displace the pitch by this much (rad) and release.
    KickPitch(f64),
    LockPlunge(bool),
    LockPitch(bool),
    /// The operator's hand takes the plunge to this displacement (m) and holds it.
    HoldPlunge(f64),
    /// The operator's hand twists the pitch to this angle (rad) and holds it.
    HoldPitch(f64),
    /// The operator's hand lets go.
    Release,
    /// Gust angle, rad.
    Gust(f64),
    /// The PPDS (the upstream pitching vane) on or off: a harmonic gust of the set frequency
    /// and amplitude.
    PpdsGust(bool),
    /// The PPDS gust frequency, Hz.
    PpdsFrequency(f64),
    /// The PPDS gust amplitude (gust angle at the section), rad.
    PpdsAmplitude(f64),
    /// The gust sniffer's window turned: the probe's angle to the flow, rad (the sniffer
    /// reads the gust angle plus this; for its calibration).
    Probe(f64),
}

/// The PPDS gust generator after power-up: off, 1 Hz, zero amplitude.
pub const PPDS_DEFAULT_HZ: f64 = 1.0;

/// Timed actions, sorted by time.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Schedule {
    pub items: Vec<(f64, RigAction)>,
}

impl Schedule {
    /// Parses `T:key=value;T:key=value;...` (T in seconds from the emulator's start).
    /// Keys: `speed` (m/s), `kick` (plunge, m), `kick-pitch` (rad), `lock-plunge` and
    /// `lock-pitch` (`on`/`off`), `gust` (rad), `hold-plunge` (m) and `hold-pitch` (rad) (the
    /// hand takes the axis there and holds it), `release` (value `now`: the hand lets go), and
    /// the PPDS gust generator: `ppds` (`on`/`off`), `ppds-frequency` (Hz, above 0 up to 10)
    /// and `ppds-amplitude` (deg, 0 to 20), and `probe` (deg, -20 to 20: the sniffer probe's
    /// window turned to that angle to the flow, for its calibration). Example: `0:speed=11;5:kick=0.005;20:speed=13`.
    pub fn parse(text: &str) -> Result<Schedule, String> {
        let mut items = Vec::new();
        for (i, item) in text.split(';').enumerate() {
            let item = item.trim();
            if item.is_empty() {
                continue;
            }
            let at = |msg: String| format!("schedule item {} `{item}`: {msg}", i + 1);
            let (t, rest) = item
                .split_once(':')
                .ok_or_else(|| at("expected `TIME:key=value`".into()))?;
            let t: f64 = t
                .trim()
                .parse()
                .map_err(|_| at(format!("time `{}` is not a number of seconds", t.trim())))?;
            if !t.is_finite() || t < 0.0 {
                return Err(at(format!(
                    "time {t} must be a non-negative number of seconds"
                )));
            }
            let (key, value) = rest
                .split_once('=')
                .ok_or_else(|| at("expected `key=value` after the time".into()))?;
            let (key, value) = (key.trim(), value.trim());
            let num = || -> Result<f64, String> {
                let v: f64 = value
                    .parse()
                    .map_err(|_| at(format!("value `{value}` of `{key}` is not a number")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(at(format!("value of `{key}` must be finite")))
                }
            };
            let flag = || -> Result<bool, String> {
                match value {
                    "on" | "1" | "true" => Ok(true),
                    "off" | "0" | "false" => Ok(false),
                    _ => Err(at(format!("value `{value}` of `{key}` must be on or off"))),
                }
            };
            let action = match key {
                "speed" => {
                    let v = num()?;
                    if v < 0.0 {
                        return Err(at(format!("speed {v} m/s must not be negative")));
                    }
                    RigAction::Speed(v)
                }
                "kick" => RigAction::KickPlunge(num()?),
                "kick-pitch" => RigAction::KickPitch(num()?),
                "lock-plunge" => RigAction::LockPlunge(flag()?),
                "lock-pitch" => RigAction::LockPitch(flag()?),
                "gust" => RigAction::Gust(num()?),
                "hold-plunge" => RigAction::HoldPlunge(num()?),
                "hold-pitch" => RigAction::HoldPitch(num()?),
                "release" => RigAction::Release,
                "ppds" => RigAction::PpdsGust(flag()?),
                "ppds-frequency" => {
                    let v = num()?;
                    if !(v > 0.0 && v <= 10.0) {
                        return Err(at(format!(
                            "ppds-frequency {v} Hz is outside the PPDS's range (above 0, up to \
                             10 Hz)"
                        )));
                    }
                    RigAction::PpdsFrequency(v)
                }
                "ppds-amplitude" => {
                    let v = num()?;
                    if !(0.0..=20.0).contains(&v) {
                        return Err(at(format!("ppds-amplitude {v} deg is outside 0 to 20 deg")));
                    }
                    RigAction::PpdsAmplitude(v.to_radians())
                }
                "probe" => {
                    let v = num()?;
                    if !(-20.0..=20.0).contains(&v) {
                        return Err(at(format!("probe {v} deg is outside -20 to 20 deg")));
                    }
                    RigAction::Probe(v.to_radians())
                }
                other => {
                    return Err(at(format!(
                        "unknown key `{other}`; expected speed, kick, kick-pitch, lock-plunge, \
                         lock-pitch, gust, hold-plunge, hold-pitch, release, ppds, \
                         ppds-frequency, ppds-amplitude or probe"
                    )));
                }
            };
            items.push((t, action));
        }
        items.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Schedule { items })
    }
}
