//! navfuse file sources and sinks. Readers turn bytes into `navfuse_core` samples (SI units,
//! body FRD, the file's own time base); writers turn solution rows into files. Nothing here
//! sees a covariance.

pub mod batch_table;
pub mod columns;
pub mod csvfmt;
pub mod error;
pub mod format;
pub mod innovations;
pub mod kfgins;
pub mod merge;
pub mod numfmt;
pub mod output;
pub mod parquet_table;
pub mod schema;
pub mod solution;
pub mod text;
pub mod trajectory;

pub use error::{ReadError, SkipLog};
pub use format::{for_each_imu, TextFormat};

/// Time stepping back by more than this is a restart of the recording clock (an autopilot
/// reboot): readers restart their interval bookkeeping and the replay starts a new segment.
/// Smaller steps back are glitches: those samples are skipped and counted.
pub const NEW_SEGMENT_BACKSTEP_S: f64 = 10.0;
pub use merge::Merged;
pub use numfmt::{fmt_sig, fmt_value, fmt_values, Sig};

/// The name errors give to input read from memory (the `*_bytes` / `from_bytes` readers).
pub const MEMORY: &str = "<memory>";
pub use columns::Vertical;
pub use trajectory::{Trajectory, TrajectoryRow};
