//! The two degrees of freedom of the wing, named once for every layer.

use serde::{Deserialize, Serialize};

/// A degree of freedom of the wing: plunge `h` (m, down positive) or pitch `alpha` (rad, nose
/// up positive).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    Plunge,
    Pitch,
}

impl Axis {
    pub const BOTH: [Axis; 2] = [Axis::Plunge, Axis::Pitch];

    /// Lower-case name, as in files and on screen.
    pub fn name(self) -> &'static str {
        match self {
            Axis::Plunge => "plunge",
            Axis::Pitch => "pitch",
        }
    }
}
