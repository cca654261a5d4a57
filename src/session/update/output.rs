//! What an update writes and says, for the command line and the console alike: the updated
//! profile's file text (read back as a profile before it is written), its default name beside
//! the sweep (`SWEEP.updated.toml`, then `-2`, `-3`, ...: never over a file), the refusal.

use super::*;
use std::path::{Path, PathBuf};

/// Most names tried beside a sweep (`STEM.updated.toml` to `STEM.updated-999.toml`).
pub const MAX_NAMES: usize = 999;

/// The `n`th name of an updated profile in `dir`: `STEM.updated.toml` (n = 1), then
/// `STEM.updated-N.toml`.
pub fn out_name(dir: &Path, stem: &str, n: usize) -> PathBuf {
    if n <= 1 {
        dir.join(format!("{stem}.updated.toml"))
    } else {
        dir.join(format!("{stem}.updated-{n}.toml"))
    }
}

/// The folder and the stem the updated profile of the sweep recorded in `sweep` is named
/// after: beside it, after its name.
pub fn beside(sweep: &Path) -> (PathBuf, String) {
    let dir = sweep
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let stem = sweep
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into());
    (dir, stem)
}

/// The first free name in `dir` after `stem` ([`out_name`]); none once [`MAX_NAMES`] are taken.
pub fn free_name(dir: &Path, stem: &str) -> Option<PathBuf> {
    (1..=MAX_NAMES)
        .map(|n| out_name(dir, stem, n))
        .find(|p| std::fs::symlink_metadata(p).is_err())
}

/// The first free name beside the recorded sweep `sweep`: `STEM.updated.toml`, then
/// `STEM.updated-2.toml`, ...
pub fn default_out(sweep: &Path) -> Option<PathBuf> {
    let (dir, stem) = beside(sweep);
    free_name(&dir, &stem)
}

/// Why an updated profile was not written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("cannot create the folder {dir}: {source}")]
    Folder { dir: String, source: std::io::Error },
    #[error("{path}: cannot create: {source}")]
    Create {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("{dir}: {max} updated profiles named after {stem} exist already")]
    NamesTaken {
        dir: String,
        stem: String,
        max: usize,
    },
    #[error("the updated profile does not read back: {0}")]
    ReadBack(String),
}

/// Writes `text` under the first free name in `dir` after `stem` ([`out_name`]), the folder
/// made if need be: never over a file (each name is opened with `create_new`, so a name taken
/// meanwhile is passed over), whole or not at all (a failed write removes what it wrote).
pub fn write_new(dir: &Path, stem: &str, text: &str) -> Result<PathBuf, OutputError> {
    use std::io::Write as _;
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Folder {
        dir: dir.display().to_string(),
        source,
    })?;
    for n in 1..=MAX_NAMES {
        let path = out_name(dir, stem, n);
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut f) => {
                return match f.write_all(text.as_bytes()).and_then(|_| f.sync_all()) {
                    Ok(()) => Ok(path),
                    Err(source) => {
                        drop(f);
                        let _ = std::fs::remove_file(&path);
                        Err(OutputError::Write {
                            path: path.display().to_string(),
                            source,
                        })
                    }
                };
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(source) => {
                return Err(OutputError::Create {
                    path: path.display().to_string(),
                    source,
                });
            }
        }
    }
    Err(OutputError::NamesTaken {
        dir: dir.display().to_string(),
        stem: stem.to_string(),
        max: MAX_NAMES,
    })
}

/// Now, UTC, as `YYYY-MM-DD HH:MM:SS UTC` (the date an updated profile is stamped with).
pub fn now_utc() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (y, m, d) = crate::record::civil_from_days((s / 86_400) as i64);
    let t = s % 86_400;
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        t / 3600,
        (t / 60) % 60,
        t % 60
    )
}

impl Update {
    /// Whether the result is kept: something fitted, nothing refused (a refusal writes no
    /// profile).
    pub fn accepted(&self) -> bool {
        self.refused.is_empty() && !self.parameters.is_empty()
    }

    /// Why no profile is written: the refusals (`KEYS: reason; ...`), or that nothing was
    /// fitted; none when the result is kept.
    pub fn refusal(&self) -> Option<String> {
        if self.accepted() {
            return None;
        }
        if self.refused.is_empty() {
            return Some("no parameter was fitted".into());
        }
        let why: Vec<String> = self
            .refused
            .iter()
            .map(|r| format!("{}: {}", r.keys.join(", "), r.reason))
            .collect();
        Some(why.join("; "))
    }
}

/// The updated profile's file ([`updated_profile`] with its provenance naming `sweep` and
/// `date`, [`profile_file_text`]), checked to read back as a profile (`shown` names it then).
pub fn profile_text(
    u: &Update,
    prior: &Profile,
    sweep: &str,
    date: &str,
    shown: &str,
) -> Result<String, OutputError> {
    let prov = provenance(u, sweep, date);
    let p = updated_profile(u, prior, &prov);
    let text = profile_file_text(&p, u, sweep, date);
    Profile::from_toml_str(&text, shown).map_err(|e| OutputError::ReadBack(e.to_string()))?;
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_new_takes_the_first_free_name_and_never_writes_over_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        assert_eq!(out_name(d, "s", 1), d.join("s.updated.toml"));
        assert_eq!(out_name(d, "s", 3), d.join("s.updated-3.toml"));
        assert_eq!(
            default_out(&d.join("s.mcap")),
            Some(d.join("s.updated.toml"))
        );
        assert_eq!(write_new(d, "s", "one").unwrap(), d.join("s.updated.toml"));
        assert_eq!(
            write_new(d, "s", "two").unwrap(),
            d.join("s.updated-2.toml")
        );
        assert_eq!(
            std::fs::read_to_string(d.join("s.updated.toml")).unwrap(),
            "one"
        );
        assert_eq!(
            default_out(&d.join("s.mcap")),
            Some(d.join("s.updated-3.toml"))
        );
        // A folder not there yet is made.
        let sub = d.join("logs");
        assert_eq!(
            write_new(&sub, "s", "x").unwrap(),
            sub.join("s.updated.toml")
        );
        assert_eq!(
            beside(Path::new("s.mcap")),
            (PathBuf::from("."), "s".to_string())
        );
    }
}
