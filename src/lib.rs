//! flutterlab: a terminal console for nonlinear aeroelastic wind-tunnel testing on the NATA II
//! pitch-plunge rig.
//!
//! Layers, arrows pointing down only:
//! - `cli`, `tui` (top)
//! - `rig` (protocol, serial, emulator), `record` (MCAP), `analysis` (LCO, identification)
//! - `sim` (integrator, rig emulation, sensors), `model` (pure physics, no I/O)

pub mod analysis;
pub mod cli;
pub mod model;
pub mod record;
pub mod rig;
pub mod sim;
pub mod tui;
