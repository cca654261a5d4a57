//! One session timeline, whatever the rig's clock does. A rig that restarts (its clock back at
//! zero) or whose time counter wraps starts a new epoch of device time; each epoch is mapped
//! onto the session timeline right after the last sample before it, so time on screen and in
//! a recording never goes backwards. The driver records each epoch change as an event with
//! both clocks.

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
}

impl EpochChange {
    /// The text recorded for it.
    pub fn describe(&self) -> String {
        format!(
            "link epoch {}: the rig's clock went from {:.3} s back to {:.3} s; that sample is \
             session time {:.3} s",
            self.epoch, self.previous_device_t_s, self.device_t_s, self.session_t_s
        )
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
        }
    }

    /// The session time of a sample at device time `device_t_s`, and the epoch change it
    /// starts, if it does (device time not after the previous sample's).
    pub fn map(&mut self, device_t_s: f64) -> (f64, Option<EpochChange>) {
        let mut change = None;
        if let (Some(prev_dev), Some(prev_ses)) = (self.last_device_s, self.last_session_s)
            && device_t_s <= prev_dev
        {
            self.epoch += 1;
            let session = prev_ses + self.period_s;
            self.offset_s = session - device_t_s;
            change = Some(EpochChange {
                epoch: self.epoch,
                device_t_s,
                session_t_s: session,
                previous_device_t_s: prev_dev,
            });
        }
        let t = device_t_s + self.offset_s;
        self.last_device_s = Some(device_t_s);
        self.last_session_s = Some(t);
        (t, change)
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
}
