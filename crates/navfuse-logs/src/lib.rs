//! Drone logs into navfuse samples: PX4 ULog, ArduPilot DataFlash `.bin` and MAVLink `.tlog`,
//! and ROS recordings: ROS 1 `.bag`, ROS 2 `.mcap` and `.db3` (the [`ros`] module, which also
//! writes the solution as MCAP for Foxglove and ROS 2).
//!
//! [`read_log`] tells the format from the file's content ([`detect`]), decodes it and returns a
//! [`LogData`]: every IMU instance as [`ImuSample`](navfuse_core::ImuSample) increments, the
//! primary GNSS receiver, magnetometer and barometer, the autopilot's own estimate for
//! comparison, the boots the log spans ([`Segment`]s), and an account of everything it read and
//! skipped ([`ReadStats`]). [`info`] summarises a log.
//!
//! # Conventions
//!
//! * Units are SI and angles radians, converted once on reading (see the `convert` module).
//! * Vectors are body FRD (IMU, magnetometer) or NED (velocities). PX4 and ArduPilot both log
//!   their IMU already rotated into the FRD body frame (level and at rest the accelerometer
//!   reads `z = -g`), so no rotation is applied; the tests check this on every log.
//! * Time `t_s` is the autopilot's own clock in seconds: ULog `timestamp` (us), DataFlash
//!   `TimeUS`, MAVLink `time_usec` / `time_boot_ms`. It matches the `t_s` of the CSV exports
//!   made with pyulog / pymavlink. The ground station's receive stamps in a tlog are not used.
//! * Heights are what the logs give: MSL altitudes ([`HeightRef::Msl`]), not WGS-84
//!   ellipsoidal heights.
//!
//! # Time, reboots and bad stamps
//!
//! Samples stay in file order. The reader follows the log's clock across all time-stamped
//! records: a step back of more than a second that stays on the new time line for two seconds
//! starts a new [`Segment`] (a reboot; times of different segments overlap, so use the
//! segment's index ranges). A stamp that leaves the time line and does not stay (a corrupt
//! stamp, a late message) is dropped, as is a sample not later than the previous one of its
//! stream, so that every stream is strictly increasing within a segment. `GPS_RAW_INT`
//! stamps are the time of the last fix: they are checked against the clock, not used to
//! build it. IMU rates become increments over the interval since the previous sample, or one
//! nominal period after a gap of more than [`GAP_FACTOR`] periods.
//!
//! # Damaged input
//!
//! Readers never panic, and memory stays proportional to the input: records are at most
//! 64 KiB in ULog, 255 bytes in DataFlash and 280 bytes in MAVLink, and px4-ulog's per
//! subscription copies of a format are held to a field budget. A cut file gives its valid
//! prefix with [`ReadStats::truncated`] set; corrupt bytes are stepped over and counted in
//! [`ReadStats::skipped`]; values outside physical ranges are dropped as
//! [`SkipReason::InvalidValue`]. Only input with no usable structure (an unknown format, ULog
//! definitions that cannot be used) is a [`LogError`].
//!
//! # What the crates do and what is done here
//!
//! Payload decoding is the format crates' (`px4-ulog`, `ardupilot-binlog`, `mavlink`). Record
//! framing is done here for all three formats, so that byte offsets, cut tails and skipped
//! bytes are known exactly and reading resynchronises after corruption: a tlog frame must have
//! a good checksum; a DataFlash record a known FMT type; a ULog record after a bad one must be
//! followed by another plausible record. Two crate defects are worked around:
//! ardupilot-binlog 0.2 panics on a FMT whose length is below 3 (such FMTs are rejected here),
//! and px4-ulog 0.6 panics on short `A` and `P` records (rejected before it sees them; it also
//! runs under `catch_unwind`). px4-ulog gives up on a whole log when one format definition
//! cannot be flattened; definitions are vetted first so that only the damaged topic is lost.

mod assemble;
pub mod convert;
mod dataflash;
mod error;
mod info;
pub mod mavmsg;
pub mod ros;
pub mod setup;
mod tlog;
mod types;
mod ulog;

use std::io::Read;
use std::path::Path;

pub use error::{LogError, LogErrorKind};
pub use info::{info, min_strapdown_rate_hz, GnssInfo, ImuInfo, LogInfo, MessageRate};
pub use mavmsg::VEL_H_ASSUMED_STD_MPS;
pub use ros::{RosSetup, RosTopics};
pub use types::{
    HeightRef, ImuInstance, ImuKind, LogData, LogFormat, OnboardEstimate, Param, Params, ReadStats,
    Segment, SkipCount, SkipReason, GAP_FACTOR,
};

/// Files larger than this are refused rather than read into memory.
pub const MAX_LOG_BYTES: u64 = 4 << 30;

/// How many leading bytes [`detect`] looks at.
pub const DETECT_BYTES: usize = 512;

/// The format of a log from its first bytes (at least 9 for a tlog), or `None`.
///
/// * ULog: the magic `ULog\x01\x12\x35`.
/// * DataFlash: a record header `0xA3 0x95`.
/// * tlog: an 8-byte big-endian stamp followed by `0xFE` or `0xFD`, with the first frame's
///   checksum good or the stamp a plausible Unix time (years 2000 to 2100).
pub fn detect(bytes: &[u8]) -> Option<LogFormat> {
    if bytes.starts_with(&ulog::MAGIC) {
        Some(LogFormat::Ulog)
    } else if bytes.starts_with(&dataflash::MAGIC) {
        Some(LogFormat::DataFlash)
    } else if bytes.starts_with(ros::bag1::MAGIC) {
        Some(LogFormat::RosBag1)
    } else if bytes.starts_with(ros::mcap2::MAGIC) {
        Some(LogFormat::RosMcap)
    } else if bytes.starts_with(ros::db3::MAGIC) {
        Some(LogFormat::RosDb3)
    } else if tlog::looks_like_tlog(bytes) {
        Some(LogFormat::Tlog)
    } else {
        None
    }
}

/// The format of the log file at `path`, from its first [`DETECT_BYTES`] bytes.
pub fn detect_file(path: impl AsRef<Path>) -> Result<Option<LogFormat>, LogError> {
    let path = path.as_ref();
    let io = |e| LogError::new(LogErrorKind::Io(e)).with_file(path);
    let mut head = Vec::with_capacity(DETECT_BYTES);
    std::fs::File::open(path)
        .map_err(io)?
        .take(DETECT_BYTES as u64)
        .read_to_end(&mut head)
        .map_err(io)?;
    Ok(detect(&head))
}

/// Read the log file at `path`, whatever its extension.
pub fn read_log(path: impl AsRef<Path>) -> Result<LogData, LogError> {
    read_log_with(path, &ReadOptions::default())
}

/// What a reader may be told. Only ROS recordings have choices (which topic is which
/// sensor); the autopilot logs ignore them.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    pub topics: RosTopics,
}

/// [`read_log`] with options.
pub fn read_log_with(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<LogData, LogError> {
    let path = path.as_ref();
    let io = |e| LogError::new(LogErrorKind::Io(e)).with_file(path);
    let size = std::fs::metadata(path).map_err(io)?.len();
    if size > MAX_LOG_BYTES {
        return Err(LogError::new(LogErrorKind::TooLarge {
            size,
            limit: MAX_LOG_BYTES,
        })
        .with_file(path));
    }
    let bytes = std::fs::read(path).map_err(io)?;
    read_bytes_with(&bytes, opts).map_err(|e| e.with_file(path))
}

/// Read a log held in memory.
pub fn read_bytes(bytes: &[u8]) -> Result<LogData, LogError> {
    read_bytes_with(bytes, &ReadOptions::default())
}

/// [`read_bytes`] with options.
pub fn read_bytes_with(bytes: &[u8], opts: &ReadOptions) -> Result<LogData, LogError> {
    match detect(bytes) {
        Some(LogFormat::RosBag1) => {
            let (c, ids) = ros::bag1::read(bytes);
            ros::assemble(c, &ids, &opts.topics)
        }
        Some(LogFormat::RosMcap) => {
            let (c, ids) = ros::mcap2::read(bytes);
            ros::assemble(c, &ids, &opts.topics)
        }
        Some(LogFormat::RosDb3) => {
            let (c, ids) = ros::db3::read(bytes)?;
            ros::assemble(c, &ids, &opts.topics)
        }
        Some(LogFormat::Ulog) => ulog::read(bytes),
        Some(LogFormat::DataFlash) => Ok(dataflash::read(bytes)),
        Some(LogFormat::Tlog) => Ok(tlog::read(bytes)),
        None => {
            let head: Vec<String> = bytes.iter().take(12).map(|b| format!("{b:02x}")).collect();
            let mut e = LogError::new(LogErrorKind::UnknownFormat {
                head: if head.is_empty() {
                    "none, the file is empty".to_string()
                } else {
                    head.join(" ")
                },
            });
            e.offset = Some(0);
            Err(e)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_by_content() {
        assert_eq!(detect(b"ULog\x01\x12\x35\x01rest"), Some(LogFormat::Ulog));
        assert_eq!(detect(&[0xA3, 0x95, 0x80]), Some(LogFormat::DataFlash));
        let mut tlog = vec![0x00, 0x05, 0xd2, 0x2c, 0x3f, 0xd4, 0x15, 0x20];
        tlog.extend_from_slice(&[0xfd, 0x09, 0, 0, 0x2b, 0x0a, 0x01, 0, 0, 0]);
        assert_eq!(detect(&tlog), Some(LogFormat::Tlog));
        assert_eq!(detect(b"hello world, not a log"), None);
        assert_eq!(detect(&[]), None);
    }

    #[test]
    fn unknown_format_is_an_error_with_context() {
        let e = read_bytes(b"garbage!garbage!").err();
        let msg = e.map(|e| e.to_string()).unwrap_or_default();
        assert!(msg.contains("at byte 0"), "{msg}");
        assert!(msg.contains("67 61 72"), "{msg}");
    }
}
