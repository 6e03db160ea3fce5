//! navfuse replay: recorded inputs through the one session ([`navfuse_session`]) to the
//! solution file.
//!
//! Sources: an IMU and a GNSS file (KF-GINS text or CSV, [`replay()`]), a drone log or ROS
//! bag read whole ([`log`]), tables held in memory (the Python package, [`memory`]). Each
//! becomes one time-ordered sample stream in the span the options ask for, and the same
//! [`pipeline`] drives the session and writes the solution atomically: a run without a
//! navigation solution writes nothing and says why ([`no_solution`]). Every run returns its
//! [`Summary`].

pub mod baseline;
pub mod batch;
pub mod calibration;
pub mod compare;
mod error;
pub mod geomag;
pub mod log;
pub mod mcap;
pub mod memory;
pub mod no_solution;
mod options;
pub mod pipeline;
mod replay;
mod summary;

pub use error::{ReplayError, Result};
pub use options::ReplayOptions;
pub use replay::replay;
pub use summary::{CalibrationResult, Seen, Segment, Summary};
