//! analysis layer
