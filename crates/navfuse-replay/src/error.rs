//! One error type for every replay: what went wrong, with the file or option it concerns.
//! The messages are whole sentences that name the flag or file, as the command line shows
//! them.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The options contradict each other or a value is out of range.
    #[error("{0}")]
    Options(String),
    /// The inputs cannot be used as given (formats that disagree, a file without one
    /// readable record, a log without what the run needs).
    #[error("{0}")]
    Input(String),
    /// The run went through but produced no navigation solution; nothing was written.
    #[error("{0}")]
    NoSolution(String),
    /// A worker of the run failed (a thread that panicked): a bug, never the input's fault.
    #[error("{0}")]
    Internal(String),
    #[error(transparent)]
    Read(#[from] navfuse_io::ReadError),
    /// A drone log or ROS bag that could not be read.
    #[error("reading {}: {source}", .path.display())]
    Log {
        path: PathBuf,
        #[source]
        source: navfuse_logs::LogError,
    },
    #[error(transparent)]
    Config(#[from] navfuse_config::ConfigError),
    #[error(transparent)]
    Output(#[from] navfuse_io::output::OutputError),
    #[error(transparent)]
    Filter(#[from] navfuse_filter::FilterError),
    /// The MCAP writer failed.
    #[error("{}: {source}", .path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: navfuse_logs::ros::out::McapOutError,
    },
    /// A seed filter of the baseline failed on an input.
    #[error("{what}: {source}")]
    Baseline {
        what: String,
        #[source]
        source: navfuse_baseline::BaselineError,
    },
    /// The full filter's replay behind the baseline comparison failed.
    #[error("full filter ({}): {source}", .config.display())]
    FullFilter {
        config: PathBuf,
        #[source]
        source: Box<ReplayError>,
    },
    #[error(transparent)]
    Report(#[from] navfuse_report::ReportError),
    /// The batch summary table could not be written.
    #[error("writing the batch summary table in {}: {source}", .dir.display())]
    BatchTable {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Writing an output failed.
    #[error("{what} {}: {source}", .path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl ReplayError {
    /// An I/O failure on `path` while `what` ("writing", "reading").
    pub(crate) fn io<'a>(
        what: &'static str,
        path: &'a std::path::Path,
    ) -> impl FnOnce(std::io::Error) -> Self + 'a {
        move |source| ReplayError::Io {
            what,
            path: path.to_path_buf(),
            source,
        }
    }
}

pub type Result<T, E = ReplayError> = std::result::Result<T, E>;

/// `return Err(ReplayError::$kind(format!(...)))`.
macro_rules! fail {
    ($kind:ident, $($fmt:tt)+) => {
        return Err($crate::error::ReplayError::$kind(format!($($fmt)+)))
    };
}
pub(crate) use fail;
