//! The live console (ratatui): screens, state and actions ([`app`]), one keymap with contexts
//! per screen and mode ([`keymap`]), pure rendering ([`ui`]), the event loop and its headless
//! twin ([`event_loop`]) and terminal setup ([`term`]). Where the samples come from and where
//! they go is the session layer's (`crate::session`); the console only shows it. The
//! identification wizard ([`wizard`]) runs the session layer's procedure on the console's
//! samples and shows it as one screen per step.
//!
//! A new screen is a [`app::Screen`] variant with its own state, a keymap context
//! ([`keymap::Context::Screen`]) and a `ui` module that draws it. Imports run one way: `app`
//! -> the screens ([`gust`], [`sweep`], [`sniffer`], [`wizard`]) -> [`shared`] (what both
//! use, and the narrow [`shared::Host`] view of the console a screen's procedure gets instead of
//! the app's `State`) and the renderers; `tests/tui_layers.rs` fails on a circle.

pub mod app;
pub mod control;
pub mod event_loop;
pub mod gust;
pub mod keymap;
pub mod shared;
pub mod sniffer;
pub mod sweep;
pub mod term;
pub mod ui;
pub mod wizard;

pub use app::{Action, Config, Screen, State, update};
pub use event_loop::{App, ConsoleBackend, Headless, Step, run};
