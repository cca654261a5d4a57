//! The live console (ratatui): state and actions ([`app`]), one keymap ([`keymap`]), pure
//! rendering ([`ui`]), the event loop and its headless twin ([`event_loop`]), sources
//! ([`source`]), clocks ([`clock`]) and terminal setup ([`term`]).

pub mod adapters;
pub mod app;
pub mod clock;
pub mod event_loop;
pub mod keymap;
pub mod pipeline;
pub mod replay_source;
pub mod rig_source;
pub mod sim_source;
pub mod source;
pub mod term;
pub mod ui;

pub use app::{Action, Config, State, update};
pub use event_loop::{App, ConsoleBackend, Headless, Step, run};
pub use source::{Source, SourceKind, TestSource};
