//! What the app and its screens share, below both: the live screen they return to, the plotted
//! point, the modal steps, typed numbers, and the narrow view of the console a screen's
//! procedure gets ([`Console`], [`Host`]) instead of the app's whole `State`. Arrows run one
//! way: `app` -> the screens (`gust`, `sweep`, `sniffer`, `wizard`) -> this module and the
//! renderers (`ui`); nothing here names the app.

use crate::model::Axis;
use crate::session::HarmonicGust;
use crate::session::source::SourceStatus;
use std::path::{Path, PathBuf};

/// What a screen's procedure, run on the event loop's side, may do to the console: say things,
/// put up a modal step, and show what changed. The app's `State` is one.
pub trait Console {
    /// The message line (and the event log).
    fn say(&mut self, text: String);
    /// The event log only.
    fn note(&mut self, text: String);
    /// Something on screen changed: the next frame draws it.
    fn changed(&mut self);
    /// The latest sample time, s.
    fn now_s(&self) -> f64;
    /// The modal steps above the screen, the top one last.
    fn modals(&mut self) -> &mut Vec<Modal>;
    /// What the source says of itself, for the header.
    fn set_source_status(&mut self, status: SourceStatus);
    /// The gust the generator was last told to make (the header shows it).
    fn gust_shown(&mut self) -> &mut Option<HarmonicGust>;
}

/// A console on which the screen `S` may be shown: its state, when it is the current screen.
pub trait Host<S>: Console {
    fn screen_mut(&mut self) -> Option<&mut S>;
}

/// The live screen's own state.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveScreen {
    /// Preset plunge kick (`k`), m.
    pub kick_plunge_m: f64,
    /// Preset pitch kick (`j`), rad.
    pub kick_pitch_rad: f64,
}

/// One plotted point: time, plunge (m), pitch (rad), and the balance and accelerometer
/// channels the identification shows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    pub t_s: f64,
    pub h_m: f64,
    pub alpha_rad: f64,
    /// Balance normal force, N (raw, not tared).
    pub fy_n: f64,
    /// Balance pitching moment, N m (raw).
    pub tz_nm: f64,
    /// Plunge accelerometer, m/s^2.
    pub accel_h: f64,
    /// Pitch accelerometer, rad/s^2.
    pub accel_a: f64,
    /// Tunnel speed from the pitot, m/s.
    pub speed_m_s: f64,
    /// Gust sniffer, V.
    pub sniffer_v: f64,
    /// The gust angle the sniffer reads, rad (its linear calibration: the profile's offset
    /// and slope; it holds within about 5 deg).
    pub gust_rad: f64,
}

/// A typed-entry or confirmation step; it sits on the modal stack and gets the keys first.
#[derive(Debug, Clone, PartialEq)]
pub enum Modal {
    /// Typed tunnel speed, m/s.
    Speed(String),
    /// Typed kick size: mm for plunge, degrees for pitch.
    Kick { axis: Axis, text: String },
    /// Marker note.
    Marker(String),
    /// Replay: a time to go to, s or m:ss.
    SeekTime(String),
    /// The gust generator: `F A` (Hz, deg) for a harmonic gust, or `off`.
    Gust(String),
    /// Quit while recording?
    ConfirmQuit,
    /// Typed plunge mass of the identification, kg; `error` says why the last one was not
    /// taken.
    Mass { text: String, error: Option<String> },
    /// Leave the identification although a step has data?
    ConfirmLeave,
    /// Leave the sweep although points are logged?
    ConfirmLeaveSweep,
    /// The gust response sweep's plan: `U FREQS AMP` (m/s, Hz, deg); `error` says why the last
    /// one was not taken.
    GustPlan { text: String, error: Option<String> },
    /// Leave the gust response sweep while it runs (its gust is stopped)?
    ConfirmLeaveGust,
    /// Arm the controller? (the preconditions shown)
    ConfirmArm,
    /// The sniffer calibration on the rig: the angle the probe's window shows, deg.
    ProbeAngle(String),
    /// The key list.
    Help,
    /// The alarm and event log, newest first.
    Log,
}

/// What a typed entry takes; the modal step it belongs to decides (see [`Modal::input`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A number: the tunnel speed, a kick, the probe's angle.
    Number,
    /// The plunge mass: a number with a decimal point or a decimal comma.
    Mass,
    /// A time to go to: seconds or `m:ss`.
    Time,
    /// The gust generator: `F A`, `off`, `1cos ...`, `step ...`.
    Gust,
    /// The gust response sweep's plan: `U FROM:TO:STEP AMP`.
    GustPlan,
    /// Free text: a marker's note.
    Note,
}

impl InputKind {
    /// Whether a typed character is taken (others are ignored as typed).
    pub fn accepts(self, c: char) -> bool {
        match self {
            InputKind::Number => c.is_ascii_digit() || matches!(c, '.' | '-' | 'e' | 'E' | '+'),
            InputKind::Mass => c.is_ascii_digit() || matches!(c, '.' | '-' | 'e' | 'E' | '+' | ','),
            InputKind::Time => c.is_ascii_digit() || matches!(c, '.' | ':'),
            InputKind::Gust => c.is_ascii_alphanumeric() || matches!(c, '.' | ' ' | ':' | ','),
            InputKind::GustPlan => {
                c.is_ascii_digit() || matches!(c, '.' | ' ' | ':' | ',' | '-' | 'e')
            }
            InputKind::Note => !c.is_control(),
        }
    }
}

/// The longest typed entry, characters.
pub const INPUT_MAX_CHARS: usize = 60;

/// A modal step's typed entry: its text and what it takes ([`InputKind`]). The text is the
/// modal's own; this edits it (at its end: the console has no cursor keys in an entry).
#[derive(Debug, PartialEq)]
pub struct TextInput<'a> {
    pub kind: InputKind,
    pub text: &'a mut String,
}

impl TextInput<'_> {
    /// Appends `c` if the kind takes it and the entry is not full; whether it was taken.
    pub fn push(&mut self, c: char) -> bool {
        let taken = self.kind.accepts(c) && self.text.chars().count() < INPUT_MAX_CHARS;
        if taken {
            self.text.push(c);
        }
        taken
    }

    /// Removes the last character.
    pub fn pop(&mut self) {
        self.text.pop();
    }
}

impl Modal {
    /// The step's typed entry; none for a confirmation, the help or the log.
    pub fn input(&mut self) -> Option<TextInput<'_>> {
        let (kind, text) = match self {
            Modal::Speed(t) | Modal::Kick { text: t, .. } | Modal::ProbeAngle(t) => {
                (InputKind::Number, t)
            }
            Modal::Mass { text, .. } => (InputKind::Mass, text),
            Modal::SeekTime(t) => (InputKind::Time, t),
            Modal::Gust(t) => (InputKind::Gust, t),
            Modal::GustPlan { text, .. } => (InputKind::GustPlan, text),
            Modal::Marker(t) => (InputKind::Note, t),
            Modal::ConfirmQuit
            | Modal::ConfirmLeave
            | Modal::ConfirmLeaveSweep
            | Modal::ConfirmLeaveGust
            | Modal::ConfirmArm
            | Modal::Help
            | Modal::Log => return None,
        };
        Some(TextInput { kind, text })
    }
}

/// Parses a typed number; the error says what was typed.
pub fn parse_number(text: &str) -> Result<f64, String> {
    let t = text.trim();
    if t.is_empty() {
        return Err("nothing typed".into());
    }
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("`{t}` is not a number")),
    }
}

/// Today's date (UTC) as `YYYYmmdd`.
pub fn today() -> String {
    let unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (y, m, d) = crate::record::civil_from_days((unix_s / 86_400) as i64);
    format!("{y:04}{m:02}{d:02}")
}

/// Writes each `(extension, text)` as `dir/<stem>.<extension>`, or with `-2`, `-3`, ... after
/// the stem when any of them exists: never over a file (each is opened with `create_new`), and
/// all of them under one name or none (what was written of a name that clashed half-way, or
/// failed, is removed). `what` names the files in the refusal once 999 names are taken.
pub fn write_new_files(
    dir: &Path,
    stem: &str,
    files: &[(&str, &str)],
    what: &str,
) -> Result<Vec<PathBuf>, String> {
    use std::io::Write as _;
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("cannot create the folder {}: {e}", dir.display()))?;
    // Ok(false): the name is taken.
    let create = |path: &Path, text: &str| -> Result<bool, String> {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
        {
            Ok(mut f) => match f.write_all(text.as_bytes()).and_then(|_| f.sync_all()) {
                Ok(()) => Ok(true),
                Err(e) => {
                    drop(f);
                    let _ = std::fs::remove_file(path);
                    Err(format!("{}: cannot write: {e}", path.display()))
                }
            },
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
            Err(e) => Err(format!("{}: cannot create: {e}", path.display())),
        }
    };
    'names: for n in 1..=999 {
        let name = if n == 1 {
            stem.to_string()
        } else {
            format!("{stem}-{n}")
        };
        let paths: Vec<PathBuf> = files
            .iter()
            .map(|(ext, _)| dir.join(format!("{name}.{ext}")))
            .collect();
        if paths.iter().any(|p| p.exists()) {
            continue;
        }
        for (i, (path, (_, text))) in paths.iter().zip(files).enumerate() {
            let made = create(path, text);
            if !matches!(made, Ok(true)) {
                for p in &paths[..i] {
                    let _ = std::fs::remove_file(p);
                }
            }
            match made {
                Ok(true) => {}
                Ok(false) => continue 'names,
                Err(e) => return Err(e),
            }
        }
        return Ok(paths);
    }
    Err(format!("{}: 999 {what} exist already", dir.display()))
}

/// Writes `svg` and `csv` beside the session's latest recording, named after it with `-kind`
/// (or in `dir` as `kind-<date>` without one), never over a file; the message line says where.
pub fn export_beside(
    acq: &crate::session::Acquisition,
    state: &mut impl Console,
    dir: &Path,
    kind: &str,
    svg: &str,
    csv: &str,
) -> Result<(String, String), String> {
    let rec = acq.recordings().last().map(PathBuf::from);
    let (dir, stem) = match &rec {
        Some(p) => (
            p.parent()
                .filter(|d| !d.as_os_str().is_empty())
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
            format!(
                "{}-{kind}",
                p.file_stem()
                    .map_or("flutterlab".into(), |s| s.to_string_lossy())
            ),
        ),
        None => (dir.to_path_buf(), format!("{kind}-{}", today())),
    };
    let what = format!("exports named {stem}");
    let result = write_new_files(&dir, &stem, &[("svg", svg), ("csv", csv)], &what).map(|p| {
        let [s, c] = [&p[0], &p[1]].map(|p| p.display().to_string());
        (s, c)
    });
    match &result {
        Ok((s, c)) => state.say(format!("exported {s} and {c}")),
        Err(e) => state.say(format!("not exported: {e}")),
    }
    result
}

/// A table of `rows` rows, the newest at the bottom, `room` of them shown: how far it may be
/// scrolled back from the newest (rows).
pub fn scroll_most(rows: usize, room: usize) -> usize {
    rows.saturating_sub(room)
}

/// The scroll position after a scroll key: `by` rows toward older rows (negative: newer;
/// `i32::MAX` the oldest, `i32::MIN` the newest), never scrolled further back than the oldest.
pub fn scrolled(scroll: usize, by: i32, rows: usize, room: usize) -> usize {
    let most = scroll_most(rows, room);
    match by {
        i32::MAX => most,
        i32::MIN => 0,
        r if r >= 0 => scroll.saturating_add(r as usize).min(most),
        r => scroll.saturating_sub(r.unsigned_abs() as usize),
    }
}

/// The rows a scrolled table shows: `(scroll, first, end)`, the scroll clamped to the rows
/// there are, and the shown rows `first..end`.
pub fn shown_rows(scroll: usize, rows: usize, room: usize) -> (usize, usize, usize) {
    let scroll = scroll.min(scroll_most(rows, room));
    let end = rows - scroll;
    (scroll, end.saturating_sub(room), end)
}

/// A table scrolled back keeps its rows as rows come (or go: a redo takes one): the scroll
/// after the table went from `old` to `new` rows. At 0 it follows the newest.
pub fn kept_scroll(scroll: usize, old: usize, new: usize) -> usize {
    if scroll > 0 {
        (scroll + new).saturating_sub(old)
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_entry_takes_what_its_kind_takes() {
        let typed = |mut m: Modal, keys: &str| {
            for c in keys.chars() {
                m.input().expect("an entry").push(c);
            }
            m
        };
        assert_eq!(
            typed(Modal::Speed(String::new()), "1a2,.5"),
            Modal::Speed("12.5".into())
        );
        assert_eq!(
            typed(
                Modal::Mass {
                    text: String::new(),
                    error: None
                },
                "10,25x"
            ),
            Modal::Mass {
                text: "10,25".into(),
                error: None
            }
        );
        assert_eq!(
            typed(Modal::SeekTime(String::new()), "1:15 s"),
            Modal::SeekTime("1:15".into())
        );
        assert_eq!(
            typed(Modal::Gust(String::new()), "2 1.5\t"),
            Modal::Gust("2 1.5".into())
        );
        assert_eq!(
            typed(
                Modal::GustPlan {
                    text: String::new(),
                    error: None
                },
                "10 2:4:0.5 1x"
            ),
            Modal::GustPlan {
                text: "10 2:4:0.5 1".into(),
                error: None
            }
        );
        assert_eq!(
            typed(Modal::Marker(String::new()), "flap €\u{7}"),
            Modal::Marker("flap €".into())
        );
        let long = typed(Modal::Marker(String::new()), &"x".repeat(70));
        assert_eq!(long, Modal::Marker("x".repeat(INPUT_MAX_CHARS)));
        let mut m = Modal::ProbeAngle("12".into());
        m.input().unwrap().pop();
        assert_eq!(m, Modal::ProbeAngle("1".into()));
        assert!(Modal::ConfirmQuit.input().is_none());
        assert!(Modal::Help.input().is_none());
    }

    #[test]
    fn a_scroll_stays_inside_the_table() {
        // 10 rows, 4 shown: 6 back at most.
        assert_eq!(scrolled(0, 3, 10, 4), 3);
        assert_eq!(scrolled(3, 5, 10, 4), 6);
        assert_eq!(scrolled(6, -2, 10, 4), 4);
        assert_eq!(scrolled(1, -5, 10, 4), 0);
        assert_eq!(scrolled(2, i32::MAX, 10, 4), 6);
        assert_eq!(scrolled(2, i32::MIN, 10, 4), 0);
        // Fewer rows than room: nothing to scroll.
        assert_eq!(scrolled(0, 3, 3, 4), 0);
        assert_eq!(shown_rows(9, 10, 4), (6, 0, 4));
        assert_eq!(shown_rows(0, 10, 4), (0, 6, 10));
        assert_eq!(shown_rows(5, 3, 4), (0, 0, 3));
        assert_eq!(kept_scroll(2, 10, 11), 3);
        assert_eq!(kept_scroll(2, 10, 9), 1);
        assert_eq!(kept_scroll(0, 10, 11), 0);
    }

    #[test]
    fn a_new_file_never_replaces_one_and_the_set_shares_its_name() {
        let dir = std::env::temp_dir().join(format!("flutterlab-shared-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let files = [("svg", "<svg/>"), ("csv", "a,b\n")];
        let first = write_new_files(&dir, "sweep", &files, "exports").unwrap();
        assert_eq!(first, vec![dir.join("sweep.svg"), dir.join("sweep.csv")]);
        // Only the CSV of the next name exists: both go to the name after it.
        std::fs::write(dir.join("sweep-2.csv"), "kept").unwrap();
        let next = write_new_files(&dir, "sweep", &files, "exports").unwrap();
        assert_eq!(next, vec![dir.join("sweep-3.svg"), dir.join("sweep-3.csv")]);
        assert_eq!(
            std::fs::read_to_string(dir.join("sweep-2.csv")).unwrap(),
            "kept"
        );
        assert!(!dir.join("sweep-2.svg").exists());
        assert_eq!(std::fs::read_to_string(&first[0]).unwrap(), "<svg/>");
        let one = write_new_files(&dir, "p", &[("toml", "x = 1")], "profiles").unwrap();
        assert_eq!(one, vec![dir.join("p.toml")]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
