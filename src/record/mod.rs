//! record layer
