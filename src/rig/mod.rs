//! The rig link: the serial protocol (docs/PROTOCOL.md), its streaming decoder, the live link
//! with reconnection ([`RigLink`]), headless acquisition ([`acquire`]) and the rig emulator
//! that serves the protocol from the simulator.

pub mod cobs;
pub mod crc;
pub mod decoder;
pub mod emulator;
pub mod latency;
pub mod link;
pub mod protocol;
pub mod sim_device;

pub use decoder::{DecodeError, Decoder, DecoderStats, SeqTracker, SeqVerdict};
pub use latency::LatencySummary;
pub use link::{
    COMMAND_QUEUE, CalSource, FlapOut, LinkConfig, LinkCore, LinkEvent, LinkFilter, LinkStats,
    READER_RT_PRIORITY, RigError, RigLink, acquire, acquire_on, acquire_until, tunnel_speed,
};
pub use protocol::{
    Ack, AckResult, Body, ChannelInfo, Command, DeviceInfo, Frame, RawSample, RigStatus,
};
