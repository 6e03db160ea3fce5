//! Typed errors of the report crate, carrying the file they concern.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Read(#[from] navfuse_io::ReadError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {msg}")]
    Format { path: PathBuf, msg: String },
    /// A drawing failed (plotters reports its backend errors as text).
    #[error("plot {name}: {msg}")]
    Plot { name: String, msg: String },
    #[error("{path}: writing the {kind} track: {msg}")]
    Track {
        path: PathBuf,
        kind: &'static str,
        msg: String,
    },
    #[error(transparent)]
    Output(#[from] navfuse_io::output::OutputError),
    #[error(transparent)]
    Config(#[from] navfuse_config::ConfigError),
    /// Writing the report's files into a directory failed.
    #[error("writing the report into {}: {source}", .dir.display())]
    Writing {
        dir: PathBuf,
        #[source]
        source: Box<ReportError>,
    },
    #[error("{0}")]
    Input(String),
}

impl ReportError {
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ReportError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
