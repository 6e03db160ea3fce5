//! Typed read errors carrying file and line, and the log of recoverable skips.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {msg}")]
    Parse {
        path: PathBuf,
        line: u64,
        msg: String,
    },
    #[error("{path}: {msg}")]
    Format { path: PathBuf, msg: String },
}

impl ReadError {
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ReadError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Recoverable problems (a malformed line, a wrong column count) are skipped and counted;
/// the first few are kept verbatim so the user can find them.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SkipLog {
    pub count: u64,
    pub first: Vec<String>,
}

impl SkipLog {
    const KEEP: usize = 5;

    pub fn push(&mut self, what: impl FnOnce() -> String) {
        self.count += 1;
        if self.first.len() < Self::KEEP {
            self.first.push(what());
        }
    }
}
