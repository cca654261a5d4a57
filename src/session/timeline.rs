//! One session timeline, whatever the rig's clock does. A rig that restarts (its clock back at
//! zero) or whose time counter wraps starts a new epoch of device time; each epoch is mapped
//! onto the session timeline after the last sample before it, so time on screen and in a
//! recording never goes backwards: right after it, or, when the driver says how long the link
//! was silent before the new epoch's first sample ([`Timeline::map_after_pause`]), that much
//! later. The outage then shows as the gap it was (the traces break, the analysis restarts on
//! the new epoch's data instead of joining it to the old). The driver records each epoch change
//! as an event with both clocks.

/// A change of link epoch: the device's clock jumped back (or did not advance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochChange {
    /// The new epoch's number (the first is 0).
    pub epoch: u64,
    /// Device time of the first sample of the new epoch, s.
    pub device_t_s: f64,
    /// Session time it is mapped to, s.
    pub session_t_s: f64,
    /// Device time of the last sample before it, s.
    pub previous_device_t_s: f64,
    /// Session time left out between the last sample before it and it, s (the link's silence
    /// before the new epoch; zero when not known).
    pub pause_s: f64,
    /// Why the driver began a new epoch whatever the device's clock did (the rig restarted,
    /// the link reconnected), if it did.
    pub reason: Option<&'static str>,
    /// The rig restarted: its own clock at the last sample before and at this one, s
    /// ([`Timeline::rig_restarted_next`]; the link has already continued the times).
    pub rig_clock: Option<(f64, f64)>,
}

impl EpochChange {
    /// The text recorded for it.
    pub fn describe(&self) -> String {
        let mut s = if let Some((before, after)) = self.rig_clock {
            format!(
                "rig restarted (its sample counter back at 0): link epoch {}, the rig's clock \
                 went from {before:.3} s back to {after:.3} s; that sample is session time \
                 {:.3} s",
                self.epoch, self.session_t_s
            )
        } else if let Some(why) = self.reason
            && self.device_t_s > self.previous_device_t_s
        {
            format!(
                "link epoch {} ({why}): device time {:.3} s after {:.3} s; that sample is \
                 session time {:.3} s",
                self.epoch, self.device_t_s, self.previous_device_t_s, self.session_t_s
            )
        } else {
            format!(
                "link epoch {}: the rig's clock went from {:.3} s back to {:.3} s; that sample \
                 is session time {:.3} s",
                self.epoch, self.previous_device_t_s, self.device_t_s, self.session_t_s
            )
        };
        if self.pause_s > 0.0 {
            s.push_str(&format!(
                " (the link was silent {:.3} s before it: left as a gap)",
                self.pause_s
            ));
        }
        s
    }
}

/// Maps device sample times onto a monotonic session timeline.
#[derive(Debug, Clone)]
pub struct Timeline {
    period_s: f64,
    offset_s: f64,
    last_device_s: Option<f64>,
    last_session_s: Option<f64>,
    epoch: u64,
    /// The next sample begins a new epoch ([`Timeline::restart_next`]).
    restart_next: Option<&'static str>,
    /// The rig's clocks of a restart ([`Timeline::rig_restarted_next`]).
    restart_clock: Option<(f64, f64)>,
}

impl Timeline {
    /// A timeline for samples `period_s` apart.
    pub fn new(period_s: f64) -> Timeline {
        Timeline {
            period_s,
            offset_s: 0.0,
            last_device_s: None,
            last_session_s: None,
            epoch: 0,
            restart_next: None,
            restart_clock: None,
        }
    }

    /// The session time of a sample at device time `device_t_s`, and the epoch change it
    /// starts, if it does (device time not after the previous sample's).
    pub fn map(&mut self, device_t_s: f64) -> (f64, Option<EpochChange>) {
        self.map_after_pause(device_t_s, 0.0)
    }

    /// [`Timeline::map`] for a sample that arrived `pause_s` seconds (wall time) after the one
    /// before it: if it starts a new epoch, the epoch begins that much after the last sample
    /// (at least one period), so the session timeline keeps the outage.
    pub fn map_after_pause(&mut self, device_t_s: f64, pause_s: f64) -> (f64, Option<EpochChange>) {
        let mut change = None;
        let forced = self.restart_next.take();
        let rig_clock = self.restart_clock.take();
        if let (Some(prev_dev), Some(prev_ses)) = (self.last_device_s, self.last_session_s)
            && (device_t_s <= prev_dev || forced.is_some())
        {
            self.epoch += 1;
            let pause = if pause_s.is_finite() {
                pause_s.max(0.0)
            } else {
                0.0
            };
            // A clock that went on (a reconnect to the same device) keeps its own gap; the
            // link's silence is the least the outage lasted.
            let advanced = (device_t_s - prev_dev).max(0.0);
            let session = prev_ses + self.period_s.max(pause).max(advanced);
            self.offset_s = session - device_t_s;
            change = Some(EpochChange {
                epoch: self.epoch,
                device_t_s,
                session_t_s: session,
                previous_device_t_s: prev_dev,
                pause_s: session - prev_ses - self.period_s,
                reason: forced,
                rig_clock,
            });
        }
        let t = device_t_s + self.offset_s;
        self.last_device_s = Some(device_t_s);
        self.last_session_s = Some(t);
        (t, change)
    }

    /// The device restarted (its sample counter went back) or the link reconnected, though
    /// the times may go on (the link continues them): the next sample begins a new epoch all
    /// the same, for the reason given.
    pub fn restart_next(&mut self, why: &'static str) {
        self.restart_next = Some(why);
        self.restart_clock = None;
    }

    /// The rig restarted (the link saw its counter start again): the next sample begins a new
    /// epoch, noted as a restart with the rig's own clock before (`previous_device_t_s`) and
    /// after (`device_t_s`), s.
    pub fn rig_restarted_next(&mut self, previous_device_t_s: f64, device_t_s: f64) {
        self.restart_next = Some("the rig restarted");
        self.restart_clock = Some((previous_device_t_s, device_t_s));
    }

    /// Session time of the latest sample mapped.
    pub fn last_session_s(&self) -> Option<f64> {
        self.last_session_s
    }

    /// Epochs so far after the first.
    pub fn epochs(&self) -> u64 {
        self.epoch
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_restarted_clock_continues_the_timeline_and_says_so() {
        let mut tl = Timeline::new(1e-3);
        for k in 0..=1000 {
            let (t, c) = tl.map(k as f64 * 1e-3);
            assert!(c.is_none());
            assert_eq!(t, k as f64 * 1e-3);
        }
        // The rig restarts: its clock is back at 0.
        let (t, c) = tl.map(0.0);
        let c = c.expect("an epoch change");
        assert!((t - 1.001).abs() < 1e-12);
        assert_eq!(c.epoch, 1);
        assert_eq!(c.previous_device_t_s, 1.0);
        assert!(c.describe().contains("back to 0.000 s"));
        let (t2, c2) = tl.map(0.5);
        assert!(c2.is_none());
        assert!((t2 - 1.501).abs() < 1e-12);
        // A wrapped counter (device time smaller again) is one more epoch; time goes on.
        let (t3, c3) = tl.map(0.001);
        assert_eq!(c3.unwrap().epoch, 2);
        assert!(t3 > t2);
        assert_eq!(tl.epochs(), 2);
    }

    #[test]
    fn an_outage_before_a_restart_stays_on_the_timeline() {
        let mut tl = Timeline::new(1e-3);
        for k in 0..=1000 {
            // in stream: the pause between samples changes nothing
            let (t, c) = tl.map_after_pause(k as f64 * 1e-3, 0.7);
            assert!(c.is_none());
            assert_eq!(t, k as f64 * 1e-3);
        }
        // 2.5 s of silence, then the rig's clock from zero: the epoch starts 2.5 s later
        let (t, c) = tl.map_after_pause(0.0, 2.5);
        let c = c.unwrap();
        assert!((t - 3.5).abs() < 1e-12, "{t}");
        assert!((c.pause_s - 2.499).abs() < 1e-12, "{}", c.pause_s);
        assert!(c.describe().contains("2.499 s"), "{}", c.describe());
        // a short pause (less than a period) or a bad one: right after the last sample
        let (t2, _) = tl.map_after_pause(0.0, f64::NAN);
        assert!((t2 - 3.501).abs() < 1e-12, "{t2}");
    }
}
