//! The one keymap: keys to [`Action`]s. The footer and the help overlay are generated from it.

use super::app::{Action, Modal, ScreenKind, State};
use crate::model::Axis;
use crate::session::source::SourceKind;
use crate::session::sweep::Input as SweepInput;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

/// A key as the keymap names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    Char(char),
    Up,
    Down,
    Left,
    Right,
    PageUp,
    PageDown,
    Home,
    End,
    Enter,
    Esc,
    Backspace,
    Space,
    CtrlC,
}

impl Key {
    pub fn label(self) -> String {
        match self {
            Key::Char(c) => c.to_string(),
            Key::Up => "Up".into(),
            Key::Down => "Down".into(),
            Key::Left => "Left".into(),
            Key::Right => "Right".into(),
            Key::PageUp => "PgUp".into(),
            Key::PageDown => "PgDn".into(),
            Key::Home => "Home".into(),
            Key::End => "End".into(),
            Key::Enter => "Enter".into(),
            Key::Esc => "Esc".into(),
            Key::Backspace => "Bksp".into(),
            Key::Space => "Space".into(),
            Key::CtrlC => "Ctrl-C".into(),
        }
    }

    /// The keymap's name for a terminal key event (None for releases and unmapped keys).
    pub fn from_event(ev: &KeyEvent) -> Option<Key> {
        if ev.kind == KeyEventKind::Release {
            return None;
        }
        Some(match ev.code {
            KeyCode::Char('c') if ev.modifiers.contains(KeyModifiers::CONTROL) => Key::CtrlC,
            KeyCode::Char(' ') => Key::Space,
            KeyCode::Char(c) => Key::Char(c),
            KeyCode::Up => Key::Up,
            KeyCode::Down => Key::Down,
            KeyCode::Left => Key::Left,
            KeyCode::Right => Key::Right,
            KeyCode::PageUp => Key::PageUp,
            KeyCode::PageDown => Key::PageDown,
            KeyCode::Home => Key::Home,
            KeyCode::End => Key::End,
            KeyCode::Enter => Key::Enter,
            KeyCode::Esc => Key::Esc,
            KeyCode::Backspace => Key::Backspace,
            _ => return None,
        })
    }
}

/// Where a binding applies: on a screen, in a mode of the source, or everywhere. Modal steps
/// (typed entries, confirmations, the help) take the keys before any of these
/// ([`action_for`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Context {
    /// On one screen, whatever the source.
    Screen(ScreenKind),
    /// On the live screen where the console works the tunnel and the wing (the simulator; on
    /// the rig they are worked at the tunnel and by hand).
    Controls,
    /// On the live screen where the console kicks the wing: the simulator, and the rig link
    /// (the device kicks where its status says a kicker is fitted; where not, the key says
    /// why, and the footer does not offer it).
    Kicks,
    /// Where the traces fill the screen: the live and the replay screens.
    Traces,
    /// The identification wizard: at a step or at its summary.
    Wizard,
    /// The wizard's steps on the simulator: the operator's hand and the locks are keys (on the
    /// rig the operator moves and locks the wing by hand).
    Hand,
    /// The sweep screen on the rig (guided): the operator logs and stops points by hand.
    SweepRig,
    /// Everywhere but the sweep on the rig (where `x` stops the run).
    NotSweepRig,
    /// The sniffer calibration on the simulator: the probe is a key.
    SnifferSim,
    /// With a controller loaded (`--controller`) only: the control screen's key (from the
    /// live screen) and the disarm (everywhere); [`active_bindings`] adds them.
    WithController,
    Any,
}

/// One binding: keys, the action, the help text, and its footer text (keys and a word) if it
/// is a main key.
#[derive(Debug, Clone)]
pub struct Binding {
    pub keys: &'static [Key],
    pub action: Action,
    pub help: &'static str,
    pub context: Context,
    pub footer: Option<&'static str>,
}

macro_rules! ctx {
    (Live) => {
        Context::Screen(ScreenKind::Live)
    };
    (Replay) => {
        Context::Screen(ScreenKind::Replay)
    };
    (Controls) => {
        Context::Controls
    };
    (Kicks) => {
        Context::Kicks
    };
    (Traces) => {
        Context::Traces
    };
    (Identify) => {
        Context::Screen(ScreenKind::Identify)
    };
    (Summary) => {
        Context::Screen(ScreenKind::IdentifySummary)
    };
    (Wizard) => {
        Context::Wizard
    };
    (Hand) => {
        Context::Hand
    };
    (Sweep) => {
        Context::Screen(ScreenKind::Sweep)
    };
    (Gust) => {
        Context::Screen(ScreenKind::Gust)
    };
    (SweepRig) => {
        Context::SweepRig
    };
    (NotSweepRig) => {
        Context::NotSweepRig
    };
    (Sniffer) => {
        Context::Screen(ScreenKind::Sniffer)
    };
    (SnifferSim) => {
        Context::SnifferSim
    };
    (WithController) => {
        Context::WithController
    };
    (Control) => {
        Context::Screen(ScreenKind::Control)
    };
    (Any) => {
        Context::Any
    };
}

macro_rules! b {
    ($keys:expr, $action:expr, $ctx:ident, $help:literal) => {
        Binding {
            keys: $keys,
            action: $action,
            help: $help,
            context: ctx!($ctx),
            footer: None,
        }
    };
    ($keys:expr, $action:expr, $ctx:ident, $help:literal, $footer:literal) => {
        Binding {
            keys: $keys,
            action: $action,
            help: $help,
            context: ctx!($ctx),
            footer: Some($footer),
        }
    };
}

/// Rows a page key moves the sweep's table.
pub const SWEEP_PAGE: i32 = 10;

/// Every binding, in help order (the footer shows the first that fit).
pub fn bindings() -> Vec<Binding> {
    use Key::*;
    vec![
        b!(
            &[Char('l')],
            Action::SweepInput(SweepInput::LogNow),
            SweepRig,
            "log the point now",
            "l log"
        ),
        b!(
            &[Char('x')],
            Action::SweepInput(SweepInput::Stop),
            SweepRig,
            "stop the run: diverged",
            "x stop"
        ),
        b!(
            &[Char('a')],
            Action::AcknowledgeAlarms,
            SweepRig,
            "acknowledge the alarms"
        ),
        b!(
            &[Char('s')],
            Action::SweepInput(SweepInput::Skip),
            Sweep,
            "skip the point",
            "s skip"
        ),
        b!(
            &[Char('r')],
            Action::SweepInput(SweepInput::Redo),
            Sweep,
            "redo the last point",
            "r redo"
        ),
        b!(
            &[Char('p')],
            Action::SweepPause,
            Sweep,
            "pause / resume the sweep",
            "p pause"
        ),
        b!(
            &[Char('e')],
            Action::SweepExport,
            Sweep,
            "export SVG and CSV beside the recording",
            "e export"
        ),
        b!(
            &[Char('t')],
            Action::SweepToggleAxis,
            Sweep,
            "plunge / pitch diagram",
            "t pitch"
        ),
        b!(
            &[Char('u')],
            Action::SweepUpdate,
            Sweep,
            "update the model from the points",
            "u update"
        ),
        b!(
            &[Char('M')],
            Action::SweepMonteCarlo,
            Sweep,
            "model band by Monte Carlo (200 draws)"
        ),
        b!(
            &[Up],
            Action::SweepScroll(1),
            Sweep,
            "table: one point back"
        ),
        b!(
            &[Down],
            Action::SweepScroll(-1),
            Sweep,
            "table: one point on"
        ),
        b!(
            &[PageUp],
            Action::SweepScroll(SWEEP_PAGE),
            Sweep,
            "table: a page back"
        ),
        b!(
            &[PageDown],
            Action::SweepScroll(-SWEEP_PAGE),
            Sweep,
            "table: a page on"
        ),
        b!(
            &[Home],
            Action::SweepScroll(i32::MAX),
            Sweep,
            "table: the first point"
        ),
        b!(
            &[End],
            Action::SweepScroll(i32::MIN),
            Sweep,
            "table: newest (follows)"
        ),
        b!(
            &[Esc],
            Action::SweepLeave,
            Sweep,
            "leave (asks if points)",
            "Esc back"
        ),
        b!(
            &[Enter],
            Action::GustConfirm,
            Gust,
            "done: what the sweep asked (guided)"
        ),
        b!(
            &[Char('e')],
            Action::GustExport,
            Gust,
            "export SVG and CSV beside the recording",
            "e export"
        ),
        b!(
            &[Char('t')],
            Action::GustToggleAxis,
            Gust,
            "plunge / pitch response",
            "t pitch"
        ),
        b!(&[Up], Action::GustScroll(1), Gust, "table: one point back"),
        b!(&[Down], Action::GustScroll(-1), Gust, "table: one point on"),
        b!(
            &[PageUp],
            Action::GustScroll(SWEEP_PAGE),
            Gust,
            "table: a page back"
        ),
        b!(
            &[PageDown],
            Action::GustScroll(-SWEEP_PAGE),
            Gust,
            "table: a page on"
        ),
        b!(
            &[Home],
            Action::GustScroll(i32::MAX),
            Gust,
            "table: the first point"
        ),
        b!(
            &[End],
            Action::GustScroll(i32::MIN),
            Gust,
            "table: newest (follows)"
        ),
        b!(
            &[Esc],
            Action::GustLeave,
            Gust,
            "leave, gust off (asks if running)",
            "Esc back"
        ),
        b!(
            &[Enter],
            Action::SnifferEnter,
            Sniffer,
            "confirm: speed / probe set as asked",
            "Enter ok"
        ),
        b!(
            &[Esc],
            Action::SnifferLeave,
            Sniffer,
            "back to the live screen",
            "Esc back"
        ),
        b!(
            &[Char(']')],
            Action::ProbeStep(1),
            SnifferSim,
            "probe +1 deg (by hand)",
            "]/[ probe"
        ),
        b!(
            &[Char('[')],
            Action::ProbeStep(-1),
            SnifferSim,
            "probe -1 deg (by hand)"
        ),
        b!(
            &[Char('a')],
            Action::SnifferAuto,
            SnifferSim,
            "probe: by the calibration / by hand",
            "a auto"
        ),
        b!(
            &[Char('t')],
            Action::SnifferAngleEntry,
            Sniffer,
            "type the probe's angle (deg)",
            "t angle"
        ),
        b!(
            &[Char('s')],
            Action::SnifferSkip,
            Sniffer,
            "skip this angle",
            "s skip"
        ),
        b!(
            &[Char('w')],
            Action::SnifferWrite,
            Sniffer,
            "write the calibrated profile",
            "w write"
        ),
        b!(
            &[Enter],
            Action::IdentifyEnter,
            Identify,
            "accept / fit now / mass",
            "Enter ok"
        ),
        b!(
            &[Char('r')],
            Action::IdentifyRedo,
            Identify,
            "redo the step",
            "r redo"
        ),
        b!(
            &[Char('s')],
            Action::IdentifySkip,
            Identify,
            "skip the step",
            "s skip"
        ),
        b!(
            &[Char('w')],
            Action::WriteProfile,
            Summary,
            "write the new profile",
            "w write"
        ),
        b!(
            &[Esc],
            Action::IdentifyLeave,
            Wizard,
            "leave (asks if data)",
            "Esc back"
        ),
        b!(
            &[Char(']')],
            Action::HandStep(1),
            Hand,
            "hand: +1 mm/+0.01 rad",
            "]/[ hold"
        ),
        b!(
            &[Char('[')],
            Action::HandStep(-1),
            Hand,
            "hand: -1 mm/-0.01 rad"
        ),
        b!(
            &[Space],
            Action::HandRelease,
            Hand,
            "hand: let go",
            "Space let go"
        ),
        b!(
            &[Char('l')],
            Action::ToggleLock(Axis::Plunge),
            Hand,
            "lock / release plunge"
        ),
        b!(
            &[Char('L')],
            Action::ToggleLock(Axis::Pitch),
            Hand,
            "lock / release pitch"
        ),
        b!(
            &[Char('a')],
            Action::Rehearse,
            Hand,
            "rehearse this step",
            "a auto"
        ),
        b!(
            &[Up],
            Action::SpeedStep(0.1),
            Controls,
            "tunnel speed +0.1 m/s",
            "Up/Dn speed"
        ),
        b!(
            &[Down],
            Action::SpeedStep(-0.1),
            Controls,
            "tunnel speed -0.1 m/s"
        ),
        b!(
            &[PageUp],
            Action::SpeedStep(1.0),
            Controls,
            "tunnel speed +1 m/s"
        ),
        b!(
            &[PageDown],
            Action::SpeedStep(-1.0),
            Controls,
            "tunnel speed -1 m/s"
        ),
        b!(
            &[Char('s')],
            Action::SpeedEntry,
            Controls,
            "type a tunnel speed",
            "s set U"
        ),
        b!(
            &[Char('0')],
            Action::SpeedZero,
            Controls,
            "tunnel speed to 0 m/s"
        ),
        b!(
            &[Char('k')],
            Action::Kick(Axis::Plunge),
            Kicks,
            "plunge kick (preset size)",
            "k/j kick"
        ),
        b!(
            &[Char('K')],
            Action::KickEntry(Axis::Plunge),
            Kicks,
            "plunge kick, typed (mm)"
        ),
        b!(
            &[Char('j')],
            Action::Kick(Axis::Pitch),
            Kicks,
            "pitch kick (preset size)"
        ),
        b!(
            &[Char('J')],
            Action::KickEntry(Axis::Pitch),
            Kicks,
            "pitch kick, typed (deg)"
        ),
        b!(
            &[Char('l')],
            Action::ToggleLock(Axis::Plunge),
            Controls,
            "lock / release plunge"
        ),
        b!(
            &[Char('L')],
            Action::ToggleLock(Axis::Pitch),
            Controls,
            "lock / release pitch"
        ),
        b!(
            &[Char('m')],
            Action::NextModel,
            Controls,
            "next aerodynamic model"
        ),
        b!(
            &[Char('r')],
            Action::ToggleRecording,
            Live,
            "start / stop recording",
            "r rec"
        ),
        b!(
            &[Space],
            Action::PlayPause,
            Replay,
            "play / pause",
            "Space play"
        ),
        b!(
            &[Char('>')],
            Action::ReplayFaster,
            Replay,
            "faster playback (to 8x)",
            "</> rate"
        ),
        b!(
            &[Char('<')],
            Action::ReplaySlower,
            Replay,
            "slower playback (to 0.25x)"
        ),
        b!(
            &[Right],
            Action::SeekBy(5.0),
            Replay,
            "seek forward 5 s",
            "Left/Right seek"
        ),
        b!(&[Left], Action::SeekBy(-5.0), Replay, "seek back 5 s"),
        b!(
            &[Char(']')],
            Action::SeekMark(1),
            Replay,
            "next event or marker",
            "[/] event"
        ),
        b!(
            &[Char('[')],
            Action::SeekMark(-1),
            Replay,
            "previous event or marker"
        ),
        b!(
            &[Char('g')],
            Action::GustEntry,
            Live,
            "gust: F A (Hz, deg) or off"
        ),
        b!(
            &[Char('g')],
            Action::SeekEntry,
            Replay,
            "go to a typed time (s, m:ss)",
            "g go to"
        ),
        b!(
            &[PageDown],
            Action::SeekPage(1),
            Replay,
            "seek a page (window) on"
        ),
        b!(&[PageUp], Action::SeekPage(-1), Replay, "seek a page back"),
        b!(&[Home], Action::SeekStart, Replay, "back to the start"),
        b!(&[End], Action::SeekEnd, Replay, "to the end"),
        b!(
            &[Char('f')],
            Action::ToggleFreeze,
            Any,
            "freeze / unfreeze display",
            "f freeze"
        ),
        b!(
            &[Char('n')],
            Action::MarkerEntry,
            Live,
            "drop a marker with a note",
            "n marker"
        ),
        b!(
            &[Char('+'), Char('=')],
            Action::ZoomIn,
            Any,
            "shorter window (2 s min)",
            "+/- zoom"
        ),
        b!(
            &[Char('-')],
            Action::ZoomOut,
            Any,
            "longer window (60 s max)"
        ),
        b!(
            &[Char('a')],
            Action::ToggleAutoscale,
            Traces,
            "autoscale / fixed scale"
        ),
        b!(
            &[Char('c')],
            Action::NextChannel,
            Traces,
            "second chart: next channel"
        ),
        b!(
            &[Left],
            Action::CursorStep(-1),
            Live,
            "frozen: Left/Right cursor"
        ),
        // (Right and `.` are in the help with Left and `,`: a blank help is not listed)
        b!(&[Right], Action::CursorStep(1), Live, ""),
        b!(
            &[Char(',')],
            Action::Pan(-0.5),
            Live,
            "frozen: ,/. pan back/on"
        ),
        b!(&[Char('.')], Action::Pan(0.5), Live, ""),
        b!(
            &[Char('p')],
            Action::TogglePhase,
            Traces,
            "traces / phase portrait",
            "p phase"
        ),
        b!(
            &[Char('x')],
            Action::AcknowledgeAlarms,
            NotSweepRig,
            "acknowledge the alarms",
            "x ack"
        ),
        b!(
            &[Char('h')],
            Action::ShowLog,
            Any,
            "alarm and event log",
            "h log"
        ),
        b!(
            &[Char('i')],
            Action::OpenIdentify,
            Live,
            "identification wizard",
            "i identify"
        ),
        b!(
            &[Char('i')],
            Action::OpenIdentify,
            Replay,
            "identify: live only"
        ),
        b!(
            &[Char('b')],
            Action::OpenSweep,
            Live,
            "bifurcation sweep",
            "b sweep"
        ),
        b!(&[Char('b')], Action::OpenSweep, Replay, "sweep: live only"),
        b!(
            &[Char('G')],
            Action::OpenGust,
            Live,
            "gust response sweep",
            "G gust sweep"
        ),
        b!(
            &[Char('G')],
            Action::OpenGust,
            Replay,
            "gust sweep: live only"
        ),
        b!(
            &[Char('S')],
            Action::OpenSniffer,
            Live,
            "gust sniffer calibration"
        ),
        b!(
            &[Char('S')],
            Action::OpenSniffer,
            Replay,
            "sniffer calibration: live only"
        ),
        b!(
            &[Char('w')],
            Action::ToggleTwin,
            Traces,
            "twin: model beside the source"
        ),
        b!(
            &[Char('C')],
            Action::OpenControl,
            WithController,
            "control screen (controller)"
        ),
        b!(
            &[Char('A')],
            Action::ArmRequest,
            Control,
            "arm (asks, shows the checks)",
            "A arm"
        ),
        b!(
            &[Esc],
            Action::ControlLeave,
            Control,
            "back to the live screen",
            "Esc back"
        ),
        b!(
            &[Char('D')],
            Action::Disarm,
            WithController,
            "DISARM, from every screen",
            "D DISARM"
        ),
        b!(&[Char('?')], Action::ToggleHelp, Any, "this help", "? help"),
        b!(
            &[Char('q')],
            Action::Quit,
            Any,
            "quit (asks if recording)",
            "q quit"
        ),
        b!(&[CtrlC], Action::ForceQuit, Any, "quit at once"),
    ]
}

fn applies(ctx: Context, screen: ScreenKind, kind: SourceKind) -> bool {
    match ctx {
        Context::Any => true,
        Context::Screen(s) => s == screen,
        Context::Controls => screen == ScreenKind::Live && kind == SourceKind::Sim,
        Context::Kicks => {
            screen == ScreenKind::Live && matches!(kind, SourceKind::Sim | SourceKind::Rig)
        }
        Context::Traces => matches!(screen, ScreenKind::Live | ScreenKind::Replay),
        Context::Wizard => matches!(screen, ScreenKind::Identify | ScreenKind::IdentifySummary),
        Context::Hand => screen == ScreenKind::Identify && kind == SourceKind::Sim,
        Context::SweepRig => screen == ScreenKind::Sweep && kind == SourceKind::Rig,
        Context::NotSweepRig => !(screen == ScreenKind::Sweep && kind == SourceKind::Rig),
        Context::SnifferSim => screen == ScreenKind::Sniffer && kind == SourceKind::Sim,
        Context::WithController => false,
    }
}

/// The bindings that apply on a screen with a kind of source.
pub fn bindings_for(screen: ScreenKind, kind: SourceKind) -> Vec<Binding> {
    bindings()
        .into_iter()
        .filter(|b| applies(b.context, screen, kind))
        .collect()
}

/// The bindings that apply now (the footer and the help show these). On a rig whose device
/// has no kicker the kick keys stay (they say why not) but the footer does not offer them.
pub fn active_bindings(state: &State) -> Vec<Binding> {
    let mut v = bindings_for(state.screen.kind(), state.source.kind);
    // The control screen and the disarm key come with a controller (`--controller`), before
    // the help's key (the footer offers `D DISARM`).
    if state.control.is_some() {
        let screen = state.screen.kind();
        let with: Vec<Binding> = bindings()
            .into_iter()
            .filter(|b| b.context == Context::WithController)
            .filter(|b| b.action != Action::OpenControl || screen == ScreenKind::Live)
            .collect();
        let at = v
            .iter()
            .position(|b| b.action == Action::ToggleHelp)
            .unwrap_or(v.len());
        v.splice(at..at, with);
    }
    // Once the sweep has ended (finished, or paused with points) the footer offers the model
    // update in place of skip (and of pause once finished); before, the update's key only
    // says when it works.
    if let Some(w) = state.sweep() {
        let ended = super::sweep::ended(&w.view);
        let finished = w.view.phase == crate::session::sweep::Phase::Finished;
        for b in v.iter_mut() {
            let hide = match b.action {
                Action::SweepUpdate => !ended,
                Action::SweepInput(SweepInput::Skip) => ended,
                Action::SweepPause => finished,
                _ => false,
            };
            if hide {
                b.footer = None;
            }
        }
    }
    if state.source.kind == SourceKind::Rig && !state.remote.kick {
        for b in v.iter_mut().filter(|b| b.context == Context::Kicks) {
            b.footer = None;
        }
    }
    v
}

/// The action for a key in the current state: modal steps get the keys first.
pub fn action_for(state: &State, key: Key) -> Option<Action> {
    // While the flap is driven, D disarms above any modal step (a typed entry too).
    if key == Key::Char('D') && state.control.as_ref().is_some_and(|c| c.active()) {
        return Some(Action::Disarm);
    }
    if let Some(modal) = state.modal() {
        return match (modal, key) {
            (_, Key::CtrlC) => Some(Action::ForceQuit),
            (Modal::Help | Modal::Log, _) => Some(Action::Cancel),
            (_, Key::Enter) => Some(Action::Submit),
            (_, Key::Esc) => Some(Action::Cancel),
            (_, Key::Backspace) => Some(Action::Backspace),
            (_, Key::Space) => Some(Action::Input(' ')),
            (_, Key::Char(c)) => Some(Action::Input(c)),
            (Modal::ConfirmQuit, _) => Some(Action::Cancel),
            _ => None,
        };
    }
    active_bindings(state)
        .into_iter()
        .find(|b| b.keys.contains(&key))
        .map(|b| b.action)
}

/// The action for a terminal key event.
pub fn action_for_event(state: &State, ev: &KeyEvent) -> Option<Action> {
    Key::from_event(ev).and_then(|k| action_for(state, k))
}

/// `key1/key2` for a binding.
pub fn keys_label(b: &Binding) -> String {
    b.keys
        .iter()
        .map(|k| k.label())
        .collect::<Vec<_>>()
        .join("/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_key_is_bound_twice_in_one_context() {
        for (screen, kind) in [
            (ScreenKind::Live, SourceKind::Sim),
            (ScreenKind::Live, SourceKind::Rig),
            (ScreenKind::Replay, SourceKind::Replay),
            (ScreenKind::Identify, SourceKind::Sim),
            (ScreenKind::Identify, SourceKind::Rig),
            (ScreenKind::IdentifySummary, SourceKind::Sim),
            (ScreenKind::IdentifySummary, SourceKind::Rig),
            (ScreenKind::Sweep, SourceKind::Sim),
            (ScreenKind::Sweep, SourceKind::Rig),
            (ScreenKind::Gust, SourceKind::Sim),
            (ScreenKind::Gust, SourceKind::Rig),
            (ScreenKind::Sniffer, SourceKind::Sim),
            (ScreenKind::Sniffer, SourceKind::Rig),
            (ScreenKind::Control, SourceKind::Sim),
            (ScreenKind::Control, SourceKind::Rig),
        ] {
            let mut seen = Vec::new();
            // With a controller the control screen's key and the disarm join every screen.
            let with = bindings()
                .into_iter()
                .filter(|b| b.context == Context::WithController);
            for b in bindings_for(screen, kind).into_iter().chain(with) {
                for k in b.keys {
                    assert!(!seen.contains(k), "{k:?} bound twice for {kind:?}");
                    seen.push(*k);
                }
            }
        }
    }

    #[test]
    fn the_rig_screen_offers_no_simulator_controls() {
        let rig = bindings_for(ScreenKind::Live, SourceKind::Rig);
        for a in [
            Action::SpeedEntry,
            Action::ToggleLock(Axis::Pitch),
            Action::NextModel,
        ] {
            assert!(
                rig.iter().all(|b| b.action != a),
                "{a:?} offered on the rig"
            );
            assert!(
                bindings_for(ScreenKind::Live, SourceKind::Sim)
                    .iter()
                    .any(|b| b.action == a),
                "{a:?} missing on the simulator"
            );
        }
        assert!(rig.iter().any(|b| b.action == Action::ToggleRecording));
        // Kicks are keys on the rig too: the device kicks where it has a kicker, and says why
        // not where it has none (issue 21).
        for a in [
            Action::Kick(Axis::Plunge),
            Action::Kick(Axis::Pitch),
            Action::KickEntry(Axis::Plunge),
            Action::KickEntry(Axis::Pitch),
        ] {
            assert!(rig.iter().any(|b| b.action == a), "{a:?} not on the rig");
        }
        let replay = bindings_for(ScreenKind::Replay, SourceKind::Replay);
        assert!(
            replay
                .iter()
                .all(|b| b.action != Action::Kick(Axis::Plunge))
        );
    }

    #[test]
    fn the_wizard_offers_the_hand_on_the_simulator_only() {
        let hand = [
            Action::HandStep(1),
            Action::HandStep(-1),
            Action::HandRelease,
            Action::Rehearse,
            Action::ToggleLock(Axis::Plunge),
            Action::ToggleLock(Axis::Pitch),
        ];
        let sim = bindings_for(ScreenKind::Identify, SourceKind::Sim);
        let rig = bindings_for(ScreenKind::Identify, SourceKind::Rig);
        for a in &hand {
            assert!(
                sim.iter().any(|b| b.action == *a),
                "{a:?} missing on the sim"
            );
            assert!(
                rig.iter().all(|b| b.action != *a),
                "{a:?} offered on the rig"
            );
        }
        for a in [
            Action::IdentifyEnter,
            Action::IdentifyRedo,
            Action::IdentifySkip,
            Action::IdentifyLeave,
        ] {
            assert!(
                rig.iter().any(|b| b.action == a),
                "{a:?} missing on the rig"
            );
        }
        // The live screen's keys that mean something else here are not offered.
        for a in [
            Action::ToggleAutoscale,
            Action::TogglePhase,
            Action::SpeedEntry,
        ] {
            assert!(sim.iter().all(|b| b.action != a), "{a:?} on the wizard");
        }
        let summary = bindings_for(ScreenKind::IdentifySummary, SourceKind::Sim);
        assert!(summary.iter().any(|b| b.action == Action::WriteProfile));
        assert!(summary.iter().all(|b| b.action != Action::HandRelease));
        assert!(sim.iter().all(|b| b.action != Action::WriteProfile));
    }

    #[test]
    fn the_sweep_logs_and_stops_by_hand_on_the_rig_only() {
        let sim = bindings_for(ScreenKind::Sweep, SourceKind::Sim);
        let rig = bindings_for(ScreenKind::Sweep, SourceKind::Rig);
        for a in [
            Action::SweepInput(SweepInput::LogNow),
            Action::SweepInput(SweepInput::Stop),
        ] {
            assert!(
                rig.iter().any(|b| b.action == a),
                "{a:?} missing on the rig"
            );
            assert!(
                sim.iter().all(|b| b.action != a),
                "{a:?} offered on the sim"
            );
        }
        for a in [
            Action::SweepInput(SweepInput::Skip),
            Action::SweepInput(SweepInput::Redo),
            Action::SweepPause,
            Action::SweepExport,
            Action::SweepToggleAxis,
            Action::SweepLeave,
            Action::AcknowledgeAlarms,
        ] {
            assert!(
                sim.iter().any(|b| b.action == a),
                "{a:?} missing on the sim"
            );
            assert!(
                rig.iter().any(|b| b.action == a),
                "{a:?} missing on the rig"
            );
        }
        // x stops the run on the rig; the alarms are acknowledged with a there.
        let x = rig
            .iter()
            .find(|b| b.keys.contains(&Key::Char('x')))
            .unwrap();
        assert_eq!(x.action, Action::SweepInput(SweepInput::Stop));
        assert!(
            bindings_for(ScreenKind::Live, SourceKind::Sim)
                .iter()
                .any(|b| b.action == Action::OpenSweep)
        );
    }

    #[test]
    fn the_sniffer_calibration_turns_the_probe_by_key_on_the_simulator_only() {
        let sim = bindings_for(ScreenKind::Sniffer, SourceKind::Sim);
        let rig = bindings_for(ScreenKind::Sniffer, SourceKind::Rig);
        for a in [
            Action::ProbeStep(1),
            Action::ProbeStep(-1),
            Action::SnifferAuto,
        ] {
            assert!(
                sim.iter().any(|b| b.action == a),
                "{a:?} missing on the sim"
            );
            assert!(
                rig.iter().all(|b| b.action != a),
                "{a:?} offered on the rig"
            );
        }
        for a in [
            Action::SnifferEnter,
            Action::SnifferAngleEntry,
            Action::SnifferSkip,
            Action::SnifferWrite,
            Action::SnifferLeave,
        ] {
            assert!(
                rig.iter().any(|b| b.action == a),
                "{a:?} missing on the rig"
            );
            assert!(
                sim.iter().any(|b| b.action == a),
                "{a:?} missing on the sim"
            );
        }
        let live = bindings_for(ScreenKind::Live, SourceKind::Rig);
        let s = live
            .iter()
            .find(|b| b.keys.contains(&Key::Char('S')))
            .unwrap();
        assert_eq!(s.action, Action::OpenSniffer);
        // the live screen's keys that mean something else here are not offered
        assert!(sim.iter().all(|b| b.action != Action::SpeedEntry));
        assert!(sim.iter().all(|b| b.action != Action::ToggleAutoscale));
    }
}
