//! The control screen's state (`C` from the live screen): the loaded controller, the armed
//! loop's state, the flap against its command, the saturation, the loop's timing, the last
//! disarm and the preconditions of arming. The loop itself runs in the acquisition
//! (`session::arming`), once per sample, apart from rendering; this is what the screen shows.

use crate::session::arming::{ArmingStatus, Phase, Precondition};
use std::collections::VecDeque;

/// Points of the flap trace kept (one a console tick), the oldest go first.
pub const TRACE_POINTS: usize = 3000;

/// One point of the flap trace: sample time, s; the flap read, rad (none without a reading);
/// the command, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlapPoint {
    pub t_s: f64,
    pub flap_rad: Option<f64>,
    pub command_rad: f64,
}

/// What the console knows of the loaded controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlView {
    /// The controller's file.
    pub file: String,
    /// Its limits: deflection, rad, and rate, rad/s.
    pub deflection_rad: f64,
    pub rate_rad_s: f64,
    pub status: ArmingStatus,
    pub preconditions: Vec<Precondition>,
    pub trace: VecDeque<FlapPoint>,
    /// On the rig: the link's own loop latency, from the read that completed a sample frame to
    /// the write of the flap command that answers it (`rig::LinkStats::loop_latency`).
    pub port_latency: Option<crate::rig::LatencySummary>,
    /// On the rig: whether the link's reader thread, where the loop steps, got real-time
    /// priority (`rig::LinkStats::reader_priority`).
    pub realtime: Option<bool>,
}

impl ControlView {
    pub fn new(file: &str, deflection_rad: f64, rate_rad_s: f64, status: ArmingStatus) -> Self {
        ControlView {
            file: file.to_string(),
            deflection_rad,
            rate_rad_s,
            status,
            preconditions: Vec::new(),
            trace: VecDeque::with_capacity(TRACE_POINTS),
            port_latency: None,
            realtime: None,
        }
    }

    /// The flap is driven (checking, armed or returning to centre): `D` disarms from anywhere.
    pub fn active(&self) -> bool {
        self.status.phase.active()
    }

    pub fn armed(&self) -> bool {
        matches!(self.status.phase, Phase::Armed { .. })
    }

    /// The loop's state now; a point on the trace while a reading or a command is there.
    pub fn update(&mut self, status: ArmingStatus, preconditions: Vec<Precondition>, t_s: f64) {
        let p = FlapPoint {
            t_s,
            flap_rad: status.flap_rad,
            command_rad: status.command_rad,
        };
        if self.trace.back().is_none_or(|b| b.t_s < t_s) {
            if self.trace.len() == TRACE_POINTS {
                self.trace.pop_front();
            }
            self.trace.push_back(p);
        }
        self.status = status;
        self.preconditions = preconditions;
    }
}

/// The control screen: the live screen it came from (back with Esc).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlScreen {
    pub back: super::shared::LiveScreen,
}
