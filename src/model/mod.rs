//! Pure physics: profiles, aerodynamics, structure and flutter eigenanalysis. No I/O.

pub mod aero;
pub mod eigen;
pub mod flutter;
pub mod profile;
pub mod structure;

pub use aero::{AeroKind, AeroModel, MomentForm};
pub use profile::{Profile, ProfileError};
pub use structure::{Inputs, Mode, ModelConfig, PitchStiffness, PlungeDamping, System};
