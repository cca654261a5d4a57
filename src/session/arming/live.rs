//! The armed loop shared between whoever steps it and the console that watches it: stepped
//! by the acquisition on each poll (the simulator, where time is the console's), or by the
//! rig link's reader thread on each sample as it arrives ([`super::super::Source::attach_loop`]),
//! apart from the console's rendering and polling. The console takes the lock only to read the
//! status, arm, disarm and take the `/control` records.

use super::{Arming, DisarmCause, LinkHealth, StepInput};
use crate::session::closed_loop::Measuring;
use crate::sim::Sample;
use std::sync::{Arc, Mutex, MutexGuard};

/// The controller and what it reads the channels with.
pub struct LiveLoop {
    pub arming: Arming,
    pub cal: Measuring,
}

/// The armed loop, shared.
#[derive(Clone)]
pub struct SharedLoop(Arc<Mutex<LiveLoop>>);

impl SharedLoop {
    pub fn new(arming: Arming, cal: Measuring) -> SharedLoop {
        SharedLoop(Arc::new(Mutex::new(LiveLoop { arming, cal })))
    }

    /// The loop; one left poisoned by a thread that panicked holding it is taken as it is
    /// (its state machine is never left half-stepped by a panic in the console).
    pub fn lock(&self) -> MutexGuard<'_, LiveLoop> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl LiveLoop {
    /// One sample: the command, if any, goes out through `send` at once (its refusal is the
    /// source refusing it, a disarm); then the step's latency, `elapsed_s()` since the
    /// sample's arrival, is counted against the deadline.
    pub fn step(
        &mut self,
        s: &Sample,
        link: &LinkHealth,
        send: impl FnOnce(f64) -> Result<(), String>,
        elapsed_s: impl FnOnce() -> f64,
    ) {
        let input = StepInput {
            t_s: s.t_s,
            measured: self.cal.measured(s),
            flap_rad: crate::session::acquisition::flap_reading(s),
            link: link.clone(),
        };
        if let Some(c) = self.arming.step(&input)
            && let Err(e) = send(c)
        {
            self.arming.refused(e);
        }
        self.arming.record_timing(elapsed_s());
    }

    /// The link went down (the reader saw it): an armed loop disarms at once.
    pub fn link_lost(&mut self, reason: &str) {
        self.arming.disarm(DisarmCause::LinkLost {
            detail: reason.to_string(),
        });
    }
}
