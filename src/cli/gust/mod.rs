//! Gusts on the command line: the `--gust SPEC` and `--gust-model M` options of `simulate`,
//! `record --sim` and `emulate` (with the reading of recorded gust histories from CSV), and
//! `flutterlab gust-response --predict`, the model's response to harmonic gusts, and
//! `flutterlab gust-response --sim`, the gust response sweep measured on the simulator
//! (`session::gust_sweep`).

use super::predict::parse_grid;
use super::{CliError, emit};
use crate::analysis::gust::{
    self, LinearResponse, ResponsePoint, SimPlan, SimulatedPoint, peak_frequency, polar,
};
use crate::model::gust::{Gust, GustError, GustHistory, GustLength, GustModel, MAX_GUST_RAD};
use crate::model::{
    AeroKind, AeroModel, ModelConfig, PitchStiffness, PlungeDamping, Profile, System,
};
use crate::session::gust_sweep::{self as gs, GustPlan, GustSweep};
use clap::Args;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

// What the parts take from the command line's other modules.
use super::{
    finish_recording, load_profile_named, note, plan_file, planned_recorder, runner, write_planned,
};

mod control;
mod plan;
mod response;
mod rig;
mod setup;
mod spec;
mod sweep;

pub use control::*;
pub use plan::*;
pub use response::*;
pub use rig::*;
pub use setup::*;
pub use spec::*;
use sweep::*;
