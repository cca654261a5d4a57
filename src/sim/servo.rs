//! The flap's servo in the simulator: the profile's `[flap]` table's second-order position
//! loop, its pure delay, and its deflection and rate limits.
//!
//! The servo follows the command `u` that reached it `servo_delay_s` after it was given (a
//! command is held until the next one). Its law is the linear servo of PHYSICS.md,
//! `beta'' = omega_n^2 (u - beta) - 2 zeta omega_n beta'`, written as a rate loop,
//!
//! ```text
//! beta'' = 2 zeta omega_n (v - beta'),   v = sat_R( (omega_n / (2 zeta)) (u - beta) )
//! ```
//!
//! which is the same law while the demanded rate `v` is within the rate limit `R`, and beyond
//! it drives the rate towards `+-R` (first order, time constant `tau = 1/(2 zeta omega_n)`), so
//! the flap's rate never exceeds `R` once within it. The command is clamped to the deflection
//! limit `L` before it reaches the servo, and near the limit the demanded rate is held to
//! `k (L - beta)` towards it (`-k (L + beta)` the other way), `k = 1/(4 tau)`: the approach to
//! the limit is then critically damped, so the flap does not overshoot it (the linear servo's
//! 4.6 % overshoot at `zeta = 0.7` would). Away from the limit (`omega_n/(2 zeta) (u - beta) <
//! k (L - beta)`, e.g. any command within 45 % of `L` from centre at `zeta = 0.7`) the law is
//! the linear servo's. The law is continuous in the state (the integrator needs
//! no events); it changes only where a delayed command arrives, and the simulator stops its
//! integrator there.

use crate::model::flap::FlapProfile;
use std::collections::VecDeque;

/// Most commands waiting for their delay (a command a sample at 1 kHz for the longest delay a
/// profile may give, 0.1 s, is 100).
const MAX_QUEUED: usize = 4096;

/// The servo: its law, the command it follows and the commands still on their way.
#[derive(Debug, Clone, PartialEq)]
pub struct Servo {
    /// `omega_n^2`, `2 zeta omega_n`, `omega_n / (2 zeta)`.
    w2: f64,
    two_zeta_w: f64,
    gain: f64,
    /// `1/(4 tau)`: the demanded rate's bound per radian from the deflection limit.
    stop_gain: f64,
    delay_s: f64,
    limit_rad: f64,
    rate_rad_s: f64,
    /// The command the servo follows now (arrived, clamped), rad.
    current: f64,
    /// The last command given (before the delay, clamped), rad.
    commanded: f64,
    /// Commands given but not yet arrived: (arrival time, command), in time order.
    queue: VecDeque<(f64, f64)>,
}

impl Servo {
    /// The servo of a `[flap]` table, centred, command 0.
    pub fn new(flap: &FlapProfile) -> Servo {
        let w = flap.omega_n();
        let zeta = flap.servo_damping_ratio;
        Servo {
            w2: w * w,
            two_zeta_w: 2.0 * zeta * w,
            gain: w / (2.0 * zeta),
            stop_gain: 0.5 * zeta * w,
            delay_s: flap.servo_delay_s,
            limit_rad: flap.deflection_limit_rad,
            rate_rad_s: flap.rate_limit_rad_s,
            current: 0.0,
            commanded: 0.0,
            queue: VecDeque::new(),
        }
    }

    /// The flap's acceleration at `(beta, beta')` under the command that has arrived, rad/s^2.
    #[inline(always)]
    pub fn acceleration(&self, beta: f64, beta_d: f64) -> f64 {
        let v = (self.gain * (self.current - beta))
            .clamp(-self.rate_rad_s, self.rate_rad_s)
            .clamp(
                -self.stop_gain * (self.limit_rad + beta),
                self.stop_gain * (self.limit_rad - beta),
            );
        self.two_zeta_w * (v - beta_d)
    }

    /// The linear servo's acceleration (no rate limit), for checking: `omega_n^2 (u - beta) -
    /// 2 zeta omega_n beta'`.
    pub fn linear_acceleration(&self, beta: f64, beta_d: f64) -> f64 {
        self.w2 * (self.current - beta) - self.two_zeta_w * beta_d
    }

    /// The command clamped to the deflection limit (a non-finite one is `None`).
    pub fn clamp(&self, rad: f64) -> Option<f64> {
        rad.is_finite()
            .then(|| rad.clamp(-self.limit_rad, self.limit_rad))
    }

    /// Gives a command at `t_s` (clamped to the deflection limit); it arrives at `t_s + delay`.
    /// Returns the arrival time, or `None` when it equals the last command (nothing changes).
    /// With no delay the command arrives at once ([`Servo::arrive`] at `t_s` applies it).
    pub fn command(&mut self, t_s: f64, rad: f64) -> Option<f64> {
        self.command_arriving(t_s + self.delay_s, rad)
    }

    /// [`Servo::command`] with the arrival time given (`t_s + delay` on the caller's clock,
    /// e.g. a sample time when the delay is a whole number of samples, so that the command
    /// arrives exactly at that sample and not an ulp before or after it).
    pub fn command_arriving(&mut self, at: f64, rad: f64) -> Option<f64> {
        let rad = self.clamp(rad)?;
        if rad == self.commanded {
            return None;
        }
        self.commanded = rad;
        // Commands are given in time order; a later one given for an earlier time (a clock
        // that went back) replaces those after it.
        while self.queue.back().is_some_and(|&(t, _)| t >= at) {
            self.queue.pop_back();
        }
        if self.queue.len() == MAX_QUEUED {
            // Only reachable with a delay longer than any profile allows: the oldest arrives.
            let (_, u) = self.queue.pop_front().expect("a full queue");
            self.current = u;
        }
        self.queue.push_back((at, rad));
        Some(at)
    }

    /// Applies every command that has arrived by `t_s`; `true` if the one followed changed.
    pub fn arrive(&mut self, t_s: f64) -> bool {
        let before = self.current;
        while let Some(&(t, u)) = self.queue.front() {
            if t > t_s {
                break;
            }
            self.current = u;
            self.queue.pop_front();
        }
        self.current != before
    }

    /// When the next command on its way arrives, s.
    pub fn next_arrival(&self) -> Option<f64> {
        self.queue.front().map(|&(t, _)| t)
    }

    /// The command the servo follows now, rad.
    pub fn current(&self) -> f64 {
        self.current
    }

    /// The last command given (before the delay), rad.
    pub fn commanded(&self) -> f64 {
        self.commanded
    }

    /// The servo's delay, s.
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// The deflection limit, rad.
    pub fn limit_rad(&self) -> f64 {
        self.limit_rad
    }

    /// The rate limit, rad/s.
    pub fn rate_limit_rad_s(&self) -> f64 {
        self.rate_rad_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Profile;

    fn servo() -> Servo {
        Servo::new(Profile::nata2_flap().flap.as_ref().unwrap())
    }

    #[test]
    fn within_the_rate_limit_the_law_is_the_linear_servo() {
        let mut s = servo();
        s.command(0.0, 0.01);
        s.arrive(1.0);
        for (b, bd) in [(0.0, 0.0), (0.005, 0.1), (0.012, -0.2)] {
            let (a, l) = (s.acceleration(b, bd), s.linear_acceleration(b, bd));
            assert!((a - l).abs() <= 1e-12 * l.abs().max(1.0), "{a} against {l}");
        }
    }

    #[test]
    fn beyond_the_rate_limit_the_rate_is_driven_to_the_limit() {
        let mut s = servo();
        s.command(0.0, 0.2);
        s.arrive(1.0);
        let r = s.rate_limit_rad_s();
        // At the limit rate, far from the command: no further acceleration.
        assert_eq!(s.acceleration(0.0, r), 0.0);
        assert!(s.acceleration(0.0, 0.5 * r) > 0.0);
        assert!(s.acceleration(0.0, 1.5 * r) < 0.0);
    }

    #[test]
    fn a_command_arrives_after_the_delay_clamped_to_the_deflection_limit() {
        let mut s = servo();
        let at = s.command(0.5, 1.0).expect("a new command");
        assert_eq!(at, 0.5 + s.delay_s());
        assert!(!s.arrive(0.5) || s.delay_s() == 0.0);
        assert_eq!(s.current(), 0.0);
        assert!(s.arrive(at));
        assert_eq!(s.current(), s.limit_rad());
        assert_eq!(
            s.command(0.6, 1.0),
            None,
            "the same command again changes nothing"
        );
        assert_eq!(s.command(0.6, f64::NAN), None);
        assert_eq!(s.commanded(), s.limit_rad());
    }
}
