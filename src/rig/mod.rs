//! rig layer
