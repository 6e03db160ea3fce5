//! navfuse file sources and sinks. Readers turn bytes into `navfuse_core` samples (SI units,
//! body FRD, the file's own time base); writers turn solution rows into files. Nothing here
//! sees a covariance.

pub mod csvfmt;
pub mod error;
pub mod kfgins;
pub mod merge;
pub mod solution;
pub mod text;
pub mod trajectory;

pub use error::{ReadError, SkipLog};
pub use merge::Merged;
pub use trajectory::TrajectoryRow;
