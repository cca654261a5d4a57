//! Where the emulator serves: a pseudo-terminal behind a symlink, or a real serial port.

use super::EmulatorError;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the emulator serves.
pub(super) enum Endpoint {
    Pty { link: PathBuf },
    Port { path: String, baud: u32 },
}

pub(super) struct Conn {
    pub(super) port: Box<dyn serialport::SerialPort>,
    /// For a pty: the emulator's own handle on the slave, so the master never sees a hang-up
    /// between readers.
    _slave: Option<serialport::TTYPort>,
}

fn set_nonblocking(fd: i32) -> std::io::Result<()> {
    // SAFETY: fcntl on a descriptor this process owns, with valid flag arguments.
    unsafe {
        let flags = libc::fcntl(fd, libc::F_GETFL);
        if flags < 0 || libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK) < 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

pub(super) fn open_pty(link: &Path) -> Result<Conn, EmulatorError> {
    let (master, slave) =
        serialport::TTYPort::pair().map_err(|e| EmulatorError::Pty(e.to_string()))?;
    let slave_name = serialport::SerialPort::name(&slave)
        .ok_or_else(|| EmulatorError::Pty("the pseudo-terminal has no slave name".into()))?;
    set_nonblocking(master.as_raw_fd()).map_err(|e| EmulatorError::Pty(e.to_string()))?;
    let mut master = master;
    serialport::SerialPort::set_timeout(&mut master, Duration::ZERO)
        .map_err(|e| EmulatorError::Pty(e.to_string()))?;
    // Point the symlink at the new slave atomically (create beside it, rename over it).
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(&slave_name, &tmp).map_err(|e| EmulatorError::Io {
        path: tmp.display().to_string(),
        what: "create a symlink",
        message: e.to_string(),
    })?;
    std::fs::rename(&tmp, link).map_err(|e| EmulatorError::Io {
        path: link.display().to_string(),
        what: "rename the symlink into place",
        message: e.to_string(),
    })?;
    Ok(Conn {
        port: Box::new(master),
        _slave: Some(slave),
    })
}

pub(super) fn open_serial(path: &str, baud: u32) -> Result<Conn, EmulatorError> {
    let port = serialport::new(path, baud)
        .timeout(Duration::ZERO)
        .open()
        .map_err(|e| EmulatorError::Io {
            path: path.to_string(),
            what: "open the serial port",
            message: e.to_string(),
        })?;
    Ok(Conn { port, _slave: None })
}

/// The default symlink of a pty emulator: `/tmp/flutterlab-emu-<pid>`.
pub fn default_link_path() -> PathBuf {
    std::env::temp_dir().join(format!("flutterlab-emu-{}", std::process::id()))
}

/// An I/O error that only means "nothing now, try again" on a non-blocking or timed port.
pub(super) fn retry_later(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::Interrupted
    )
}

impl Endpoint {
    /// Opens (or, after a disconnect, re-creates) the connection.
    pub(super) fn open(&self) -> Result<Conn, EmulatorError> {
        match self {
            Endpoint::Pty { link } => open_pty(link),
            Endpoint::Port { path, baud } => open_serial(path, *baud),
        }
    }

    /// The path a reader opens: the pty symlink, or the serial port.
    pub(super) fn path(&self) -> PathBuf {
        match self {
            Endpoint::Pty { link } => link.clone(),
            Endpoint::Port { path, .. } => PathBuf::from(path),
        }
    }
}
