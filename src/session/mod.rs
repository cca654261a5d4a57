//! The session layer: one acquisition pipeline that the console (`tui`) and the command line
//! (`cli`) both drive, and the procedures that run on it.
//!
//! - [`source`]: the [`Source`] trait (samples, operator controls, status) and its
//!   implementations: the built-in simulator ([`sim_source`]), the rig link ([`link_source`]),
//!   a recording ([`replay_source`]) and a deterministic test signal.
//! - [`pipeline`]: what the samples feed besides the screen: the live analysis and the
//!   recording, behind small traits so either can be absent.
//! - [`acquisition`]: the pipeline itself: polls the source, passes samples to the analysis
//!   and the recorder, records operator controls as events, raises the source's alarms.
//! - [`clock`]: wall and virtual clocks (tests and snapshots run on virtual time).
//! - [`timeline`]: one monotonic session timeline across the rig's restarts and clock wraps.
//!
//! A procedure (a guided identification step, a sweep point) goes here as its own module: a
//! state machine that consumes the samples and operator input that [`acquisition`] hands it and
//! emits prompts, checks and results; the console shows them and the command line runs them
//! headless. Pure fits and signal processing belong in `analysis`, not here.

pub mod acquisition;
pub mod arming;
pub mod clock;
pub mod closed_loop;
pub mod control_analysis;
pub mod control_rehearsal;
pub mod csv_load;
pub mod gust_sweep;
pub mod identify;
pub mod link_source;
pub mod live_bench;
pub mod pipeline;
pub mod procedure;
pub mod range;
pub mod replay_source;
pub mod sim_source;
pub mod sniffer_cal;
pub mod source;
pub mod sweep;
pub mod timeline;
pub mod twin;
pub mod update;

pub use acquisition::Acquisition;
pub use clock::{Clock, VirtualClock, WallClock};
pub use link_source::LinkSource;
pub use pipeline::{Analyzer, RecordSink, RecorderFactory};
pub use replay_source::ReplaySource;
pub use sim_source::SimSource;
pub use source::{
    Control, ControlError, HarmonicGust, Health, Remote, Source, SourceKind, SourceStatus,
    TestSource,
};
