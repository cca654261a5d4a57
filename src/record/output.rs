//! Output files that never replace an existing file by accident: a new file is created
//! exclusively (it must not exist); replacing one (when asked to) writes a temporary file beside
//! it and renames it over the old one only once the new one is complete. Either way a failed
//! command leaves what was there before.

use super::{RecordError, Refusal};
use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

/// Where a command writes its output file, and how it is put in place.
#[derive(Debug)]
pub struct OutputFile {
    path: PathBuf,
    /// The temporary file written instead (`.NAME.tmp-PID` beside `path`) when replacing.
    tmp: Option<PathBuf>,
    created: bool,
}

impl OutputFile {
    /// Checks that `path` can be written: its directory exists, and the file does not, unless
    /// `replace`. Nothing is created yet.
    pub fn plan(path: &Path, replace: bool) -> Result<OutputFile, RecordError> {
        let refuse = |reason: Refusal| RecordError::Refused {
            path: path.to_path_buf(),
            reason,
        };
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            return Err(refuse(Refusal::NoDirectory(dir.to_path_buf())));
        }
        if path.is_dir() {
            return Err(refuse(Refusal::IsDirectory));
        }
        let exists = std::fs::symlink_metadata(path).is_ok();
        if exists && !replace {
            return Err(refuse(Refusal::Exists));
        }
        let tmp = exists.then(|| {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            dir.join(format!(".{name}.tmp-{}", std::process::id()))
        });
        Ok(OutputFile {
            path: path.to_path_buf(),
            tmp,
            created: false,
        })
    }

    /// The file the output ends up in.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file being written (the temporary file when replacing).
    pub fn write_path(&self) -> &Path {
        self.tmp.as_deref().unwrap_or(&self.path)
    }

    /// Creates the file to write, exclusively (an error if it appeared meanwhile).
    pub fn create(&mut self) -> Result<File, RecordError> {
        let target = self.write_path().to_path_buf();
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&target)
            .map_err(|source| RecordError::Io {
                path: target.clone(),
                what: if source.kind() == std::io::ErrorKind::AlreadyExists {
                    "the file appeared while the command was starting; not replaced"
                } else {
                    "cannot create the file"
                },
                source,
            })?;
        self.created = true;
        Ok(file)
    }

    /// Puts the finished file in place (renames the temporary file over the old one).
    pub fn commit(mut self) -> Result<PathBuf, RecordError> {
        if let Some(tmp) = self.tmp.take() {
            std::fs::rename(&tmp, &self.path).map_err(|source| RecordError::Io {
                path: self.path.clone(),
                what: "cannot rename the new file into place",
                source,
            })?;
        }
        self.created = false;
        Ok(self.path.clone())
    }

    /// Removes what this command created (the old file, if any, stays as it was).
    pub fn discard(mut self) {
        self.remove();
    }

    fn remove(&mut self) {
        if self.created {
            let _ = std::fs::remove_file(self.write_path());
            self.created = false;
        }
    }
}

impl Drop for OutputFile {
    /// A command that fails before `commit` leaves only the temporary file to clean up; a new
    /// file (not replacing one) stays, as a cut recording that `recover` can repair.
    fn drop(&mut self) {
        if self.tmp.is_some() {
            self.remove();
        }
    }
}
