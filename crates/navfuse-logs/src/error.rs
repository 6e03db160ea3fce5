//! Typed errors. Every error says which file (when there is one), where in it (byte offset,
//! when known) and what went wrong.

use std::fmt;
use std::path::PathBuf;

use crate::types::LogFormat;

/// An error that stopped a log from being read at all.
///
/// Damage that leaves usable data behind (a cut tail, corrupt bytes in the middle) is not an
/// error: the reader returns what it could decode and reports the damage in
/// [`ReadStats`](crate::ReadStats).
#[derive(Debug, thiserror::Error)]
#[error("{}{}: {kind}", FileLabel(.file), OffsetLabel(.offset))]
pub struct LogError {
    /// The file, for errors from [`read_log`](crate::read_log) and
    /// [`detect_file`](crate::detect_file); `None` for in-memory input.
    pub file: Option<PathBuf>,
    /// Byte offset of the problem inside the file, when it has one.
    pub offset: Option<u64>,
    pub kind: LogErrorKind,
}

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum LogErrorKind {
    #[error("cannot read: {0}")]
    Io(std::io::Error),
    #[error("file is {size} bytes, more than the {limit}-byte limit")]
    TooLarge { size: u64, limit: u64 },
    #[error(
        "not a PX4 ULog, ArduPilot DataFlash, MAVLink tlog or ROS bag file (first bytes: {head})"
    )]
    UnknownFormat { head: String },
    /// A topic asked for (`--imu-topic` ...) that the recording does not have, or of the
    /// wrong message type.
    #[error("{0}")]
    Topic(String),
    #[error("{format}: {message}")]
    Malformed { format: LogFormat, message: String },
}

impl LogError {
    pub(crate) fn new(kind: LogErrorKind) -> Self {
        Self {
            file: None,
            offset: None,
            kind,
        }
    }

    pub(crate) fn malformed(format: LogFormat, offset: u64, message: impl Into<String>) -> Self {
        Self {
            file: None,
            offset: Some(offset),
            kind: LogErrorKind::Malformed {
                format,
                message: message.into(),
            },
        }
    }

    pub(crate) fn with_file(mut self, path: impl Into<PathBuf>) -> Self {
        self.file = Some(path.into());
        self
    }
}

struct FileLabel<'a>(&'a Option<PathBuf>);

impl fmt::Display for FileLabel<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(p) => write!(f, "{}", p.display()),
            None => f.write_str("<in-memory log>"),
        }
    }
}

struct OffsetLabel<'a>(&'a Option<u64>);

impl fmt::Display for OffsetLabel<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(o) => write!(f, " at byte {o}"),
            None => Ok(()),
        }
    }
}
