//! Live operation: serial sources -> normalised samples -> bounded reorder window -> the same
//! [`navfuse_filter::Engine`] replay drives -> the same solution CSV, flushed as it runs.
//!
//! Data flow (one thread per source; the filter runs on the thread that read the sample):
//!
//! ```text
//! port bytes -> lines -> decoder (ImuLineDecoder / VectorNavDecoder / NmeaDecoder), or frames
//!      (UbxDecoder) -> Sample
//!      -> (one lock) ReorderWindow (time order) -> Engine -> JSON lines, SolutionWriter
//! ```
//!
//! A MAVLink vehicle ([`MavlinkSource`], over UDP, TCP or serial) is one more source; the
//! solution can also go out as MAVLink to a ground station ([`MavlinkSink`]), and live to the
//! Foxglove app over its WebSocket protocol ([`FoxgloveSink`]).
//!
//! Every source implements [`Source`]; a port that closes is reopened with backoff, bytes that
//! do not decode are skipped and counted in the source's [`Counters`].
//!
//! Time base: every source's samples share one, checked when the config is loaded.
//!
//! * Device time: the IMU line protocol sends its own time field; NMEA carries only UTC time of
//!   day, so a GNSS epoch's time is the seconds of day of its GGA/RMC time plus the configured
//!   `time_offset_s` (see [`nmea::NmeaDecoder`]); set it to `imu_t_s - utc_seconds_of_day`.
//! * Host time ([`host_time`]): for devices without a time of their own (VectorNav ASCII, a CSV
//!   IMU without a time field) a sample's time is its reception on the monotonic clock, since
//!   one process-wide epoch, less the source's `latency_s`; GNSS then uses
//!   `time_base = "host"` too.

pub mod config;
pub mod foxglove;
pub mod host_time;
pub mod imu_line;
pub mod mav_link;
pub mod mav_sink;
pub mod mav_source;
pub mod merge;
pub mod nmea;
pub mod pipeline;
pub mod serial;
pub mod ubx;
pub mod vectornav;

pub use config::LiveConfig;
pub use foxglove::FoxgloveSink;
pub use imu_line::ImuLineDecoder;
pub use mav_sink::{HeightDatum, MavlinkSink};
pub use mav_source::MavlinkSource;
pub use merge::ReorderWindow;
pub use navfuse_session::SegmentRecord;
pub use nmea::NmeaDecoder;
pub use pipeline::{run, Bounds, LiveReport, SourceReport};
pub use serial::{Counters, LineDecoder, Lines, RxTime, SerialSource, StreamDecoder};
pub use ubx::UbxDecoder;
pub use vectornav::VectorNavDecoder;

pub use serialport;

use navfuse_core::Sample;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Errors of live operation.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("{path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    /// A live file, or a setting of a source or sink, that is not accepted (the one config
    /// error: file, line, key, message).
    #[error(transparent)]
    Config(#[from] navfuse_config::ConfigError),
    #[error(transparent)]
    Filter(#[from] navfuse_filter::FilterError),
    #[error("writing {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("unsupported error-state count {0}")]
    States(usize),
    #[error("installing the Ctrl-C handler: {0}")]
    Signal(String),
}

/// A producer of normalised samples. `poll` waits a short while (the port timeout) and returns
/// `Ok(None)` when nothing is ready, so the caller can check for a stop request.
pub trait Source: Send {
    /// Name for messages and the summary.
    fn name(&self) -> &str;
    /// The next sample, if one is ready.
    fn poll(&mut self) -> Result<Option<Sample>, LiveError>;
    /// A sample already decoded from what the last `poll` read, without waiting or reading
    /// (so the samples of one read go through the filter together).
    fn ready(&mut self) -> Option<Sample> {
        None
    }
    /// The source has given everything it ever will (a played-back recording at its end; a
    /// port never ends, it may only go quiet).
    fn ended(&self) -> bool {
        false
    }
    /// Whether what arrives while the source goes unread is lost: a UDP socket (no flow
    /// control, a fixed buffer of a few hundred datagrams). Such a source's thread hands its
    /// samples to the calling thread, which runs the filter, and goes back to its port; any
    /// other runs the filter itself when it is free (one thread wake less per sample: serial
    /// ports and TCP hold or push back what comes while the filter is busy).
    fn loses_unread(&self) -> bool {
        false
    }
    /// The source's running counters (shared with the thread that reads them).
    fn counters(&self) -> Arc<Counters>;
    /// A line for the closing summary beyond the counters, if the source has one.
    fn summary(&self) -> Option<String> {
        None
    }
}

/// A stop flag set by Ctrl-C (SIGINT/SIGTERM). Call once per process.
pub fn stop_on_ctrl_c() -> Result<Arc<AtomicBool>, LiveError> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::SeqCst))
        .map_err(|e| LiveError::Signal(e.to_string()))?;
    Ok(stop)
}
