//! What a reader returns: normalised samples plus an account of what was read and skipped.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;

use navfuse_core::{BaroSample, GnssSample, ImuSample, MagSample, OdoSample, Vector3};

/// The three log formats, told apart by content (see [`detect`](crate::detect)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LogFormat {
    /// PX4 ULog (`.ulg`): starts with `ULog\x01\x12\x35`.
    Ulog,
    /// ArduPilot DataFlash binary log (`.bin`): records start with `0xA3 0x95`.
    DataFlash,
    /// MAVLink telemetry log (`.tlog`): 8-byte big-endian microsecond Unix stamp, then one
    /// MAVLink v1 (`0xFE`) or v2 (`0xFD`) frame, repeated.
    Tlog,
    /// ROS 1 bag v2.0 (`.bag`): starts with `#ROSBAG V2.0\n`.
    RosBag1,
    /// ROS 2 bag in MCAP storage (`.mcap`): starts with `\x89MCAP0\r\n`, CDR messages.
    RosMcap,
    /// ROS 2 bag in SQLite storage (`.db3`): an SQLite database with rosbag2's `topics` and
    /// `messages` tables, CDR messages.
    RosDb3,
}

impl LogFormat {
    /// A ROS recording (its frames and conventions are converted on reading, see `ros`).
    pub fn is_ros(self) -> bool {
        matches!(
            self,
            LogFormat::RosBag1 | LogFormat::RosMcap | LogFormat::RosDb3
        )
    }

    pub fn name(self) -> &'static str {
        match self {
            LogFormat::Ulog => "PX4 ULog",
            LogFormat::DataFlash => "ArduPilot DataFlash",
            LogFormat::Tlog => "MAVLink tlog",
            LogFormat::RosBag1 => "ROS 1 bag",
            LogFormat::RosMcap => "ROS 2 bag (MCAP)",
            LogFormat::RosDb3 => "ROS 2 bag (SQLite)",
        }
    }
}

impl fmt::Display for LogFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What a height is measured from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeightRef {
    /// Above mean sea level (the geoid), as receivers and autopilots report "altitude". Differs
    /// from the WGS-84 ellipsoidal height used inside navfuse by the geoid undulation (tens of
    /// metres): convert before mixing with ellipsoidal heights.
    Msl,
    /// Above the WGS-84 ellipsoid.
    Ellipsoid,
}

/// How an IMU stream was recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImuKind {
    /// The log holds averages over each integration interval (PX4 `sensor_combined` with its
    /// `*_integral_dt`): the increments are exact.
    Integrated,
    /// The log holds rate snapshots (ArduPilot `IMU`, MAVLink `RAW_IMU`/`SCALED_IMU*`): each
    /// rate is held over the interval since the previous sample of the same instance.
    Snapshot,
}

/// One IMU as the log numbers it.
#[derive(Clone, Debug, PartialEq)]
pub struct ImuInstance {
    /// Instance number in the log (multi-id, `I` field, or the digit in `SCALED_IMU2`).
    pub id: u32,
    /// Source name, e.g. `sensor_combined[0]`, `IMU[1]`, `RAW_IMU`.
    pub name: String,
    pub kind: ImuKind,
    /// Increments over `(t_s - dt_s, t_s]`, body FRD, in file order (time-ordered within each
    /// [`Segment`]).
    pub samples: Vec<ImuSample>,
    /// 1 / median sample interval (Hz); 0 when there are fewer than two samples.
    pub nominal_rate_hz: f64,
    /// Intervals longer than [`GAP_FACTOR`] nominal periods. The sample after such a gap gets
    /// `dt_s` = one nominal period (its rate is not stretched over the gap), so
    /// `t_s - dt_s` of that sample lies after the previous sample's `t_s`.
    pub gaps: usize,
}

/// An interval longer than this many nominal periods counts as a gap in an IMU stream.
pub const GAP_FACTOR: f64 = 3.0;

/// The autopilot's own navigation solution, for comparison (not for fusion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnboardEstimate {
    /// Autopilot clock (s), same time base as the samples.
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Altitude as the log gives it: see [`LogData::onboard_height_ref`] (MSL for all three
    /// formats: ULog `vehicle_global_position.alt`, DataFlash `POS.Alt`, MAVLink
    /// `GLOBAL_POSITION_INT.alt`).
    pub height_m: f64,
    /// NED velocity (m/s), when the log has one near this epoch.
    pub vel_n_mps: Option<Vector3<f64>>,
    /// ZYX Euler angles of body FRD to NED (rad), when the log has an attitude near this epoch.
    pub roll_rad: Option<f64>,
    pub pitch_rad: Option<f64>,
    pub yaw_rad: Option<f64>,
}

/// A stretch of the log on one autopilot clock. A new segment starts where the clock goes
/// backwards and stays there (a reboot). Times of different segments overlap, so use the index
/// ranges, not `t_s`, to tell which samples belong to which boot.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub index: usize,
    /// First and last autopilot time seen in the segment (s).
    pub t_start_s: f64,
    pub t_end_s: f64,
    /// Index ranges into each [`ImuInstance::samples`], in the order of [`LogData::imu`].
    pub imu: Vec<Range<usize>>,
    /// Index ranges into [`LogData::gnss`], `mag`, `baro` and `onboard`.
    pub gnss: Range<usize>,
    pub mag: Range<usize>,
    pub baro: Range<usize>,
    pub onboard: Range<usize>,
    /// Index range into [`LogData::odo`].
    pub odo: Range<usize>,
}

impl Segment {
    pub fn duration_s(&self) -> f64 {
        (self.t_end_s - self.t_start_s).max(0.0)
    }
}

/// Why bytes, records or samples were not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SkipReason {
    /// Bytes stepped over one at a time while looking for the next valid record (corruption,
    /// garbage between records, tlog frames with a bad checksum).
    Resync,
    /// An incomplete record at the end of the file (the file was cut).
    Truncated,
    /// A well-framed record the decoder rejected (bad field layout, out-of-range enum value,
    /// a format definition that does not fit its length).
    Malformed,
    /// A MAVLink message from a system other than the autopilot the log follows.
    OtherSystem,
    /// `RAW_IMU` from an autopilot that sends raw sensor counts (not ArduPilot).
    UnscaledRawImu,
    /// Time field zero (MAVLink `GPS_RAW_INT` before the first fix).
    NoTime,
    /// Not later than the previous sample of the same stream in the same segment (a repeated
    /// GNSS epoch, an out-of-order message).
    TimeNotIncreasing,
    /// Time inconsistent with the rest of the log's clock (a corrupt or stale time stamp).
    TimeOutlier,
    /// Onboard position with lat = lon = 0 (no EKF origin yet).
    NoPosition,
    /// Non-finite or physically impossible values (corruption).
    InvalidValue,
}

impl SkipReason {
    pub fn describe(self) -> &'static str {
        match self {
            SkipReason::Resync => "bytes skipped while resynchronising",
            SkipReason::Truncated => "incomplete record at end of file",
            SkipReason::Malformed => "malformed record",
            SkipReason::OtherSystem => "message from another MAVLink system",
            SkipReason::UnscaledRawImu => "RAW_IMU in raw sensor counts",
            SkipReason::NoTime => "zero time stamp",
            SkipReason::TimeNotIncreasing => "time not increasing",
            SkipReason::TimeOutlier => "time stamp inconsistent with log clock",
            SkipReason::NoPosition => "no position (lat = lon = 0)",
            SkipReason::InvalidValue => "invalid value",
        }
    }
}

impl fmt::Display for SkipReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.describe())
    }
}

/// How much was skipped for one reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SkipCount {
    /// Records (or samples) skipped.
    pub records: u64,
    /// Bytes skipped. Sample-level reasons (time, value, source checks) skip no bytes: their
    /// records were read fine.
    pub bytes: u64,
    /// Byte offset of the first occurrence, when the reason is about bytes or records.
    pub first_offset: Option<u64>,
}

/// What the reader did with the bytes.
///
/// `bytes_total == bytes_in_records + sum of skipped[..].bytes`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadStats {
    pub bytes_total: u64,
    /// Bytes in records that framed and decoded (file header included).
    pub bytes_in_records: u64,
    /// Records that framed and decoded.
    pub records: u64,
    /// Decoded records per message type (ULog `topic[multi_id]`, DataFlash and MAVLink
    /// message names).
    pub decoded: BTreeMap<String, u64>,
    pub skipped: BTreeMap<SkipReason, SkipCount>,
    /// The file ends inside a record.
    pub truncated: bool,
}

impl ReadStats {
    pub(crate) fn new(bytes_total: usize) -> Self {
        Self {
            bytes_total: bytes_total as u64,
            ..Self::default()
        }
    }

    /// Count one good record of `len` bytes named `name`.
    pub(crate) fn record(&mut self, name: &str, len: usize) {
        self.records += 1;
        self.bytes_in_records += len as u64;
        if let Some(n) = self.decoded.get_mut(name) {
            *n += 1;
        } else {
            self.decoded.insert(name.to_string(), 1);
        }
    }

    /// Count a skip of `records` records and `bytes` bytes, first seen at `offset`.
    pub(crate) fn skip(
        &mut self,
        reason: SkipReason,
        records: u64,
        bytes: u64,
        offset: Option<u64>,
    ) {
        let e = self.skipped.entry(reason).or_default();
        e.records += records;
        e.bytes += bytes;
        if e.first_offset.is_none() {
            e.first_offset = offset;
        }
    }

    /// Count one skipped sample (no bytes lost).
    pub(crate) fn skip_sample(&mut self, reason: SkipReason) {
        self.skip(reason, 1, 0, None);
    }

    /// Total bytes skipped for any reason.
    pub fn bytes_skipped(&self) -> u64 {
        self.skipped.values().map(|c| c.bytes).sum()
    }

    /// Records or samples skipped for `reason`.
    pub fn skipped_records(&self, reason: SkipReason) -> u64 {
        self.skipped.get(&reason).map_or(0, |c| c.records)
    }
}

/// One autopilot parameter: its value when the log starts and every change during the log.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// The value in force at the start of the log (the first one recorded).
    pub value: f64,
    /// Later changes: autopilot time (s) at which each was seen, and the new value.
    pub changes: Vec<(f64, f64)>,
}

impl Param {
    /// The value in force at autopilot time `t_s`.
    pub fn at(&self, t_s: f64) -> f64 {
        self.changes
            .iter()
            .take_while(|(t, _)| *t <= t_s)
            .last()
            .map_or(self.value, |(_, v)| *v)
    }
}

/// The autopilot's parameters as the log recorded them (ULog parameter messages, DataFlash
/// `PARM`, MAVLink `PARAM_VALUE`), by name.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Params {
    values: BTreeMap<String, Param>,
}

impl Params {
    /// The value at the start of the log.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.values.get(name).map(|p| p.value)
    }

    /// The parameter with its changes.
    pub fn param(&self, name: &str) -> Option<&Param> {
        self.values.get(name)
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = (&str, &Param)> {
        self.values.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Record `name = value`, seen at autopilot time `t_s` (`None`: in the log's header,
    /// before any data). The first value seen is the start value; a header value replaces it
    /// (a header can list a parameter twice, the later wins); a value during the log that
    /// differs from the one in force is a change. Non-finite values are not parameters.
    pub(crate) fn set(&mut self, name: &str, value: f64, t_s: Option<f64>) {
        if !value.is_finite() || name.is_empty() {
            return;
        }
        match (self.values.get_mut(name), t_s) {
            (None, _) => {
                self.values.insert(
                    name.to_string(),
                    Param {
                        value,
                        changes: Vec::new(),
                    },
                );
            }
            (Some(p), None) => p.value = value,
            (Some(p), Some(t)) => {
                let now = p.changes.last().map_or(p.value, |(_, v)| *v);
                if now != value {
                    p.changes.push((t, value));
                }
            }
        }
    }
}

/// Everything read from one log.
#[derive(Clone, Debug, PartialEq)]
pub struct LogData {
    pub format: LogFormat,
    /// Every IMU the log has, kept apart.
    pub imu: Vec<ImuInstance>,
    /// Receiver fixes in file order (time-ordered within each segment), including epochs
    /// without a fix: check [`GnssSample::fix`]. One receiver: the log's primary (ULog
    /// `vehicle_gps_position`, DataFlash `GPS` instance 0, MAVLink `GPS_RAW_INT`).
    pub gnss: Vec<GnssSample>,
    /// Heights in `gnss` are MSL altitudes as the receivers report them.
    pub gnss_height_ref: HeightRef,
    /// Primary magnetometer, body FRD, tesla.
    pub mag: Vec<MagSample>,
    /// Primary barometer.
    pub baro: Vec<BaroSample>,
    /// Wheel odometry: forward speed of the vehicle (ROS `nav_msgs/Odometry`; empty for the
    /// autopilot logs).
    pub odo: Vec<OdoSample>,
    /// The autopilot's own estimate.
    pub onboard: Vec<OnboardEstimate>,
    pub onboard_height_ref: HeightRef,
    /// At least one segment when the log has any time-stamped data.
    pub segments: Vec<Segment>,
    pub stats: ReadStats,
    /// Airframe / board, e.g. `quadrotor (PX4_SITL)` or `QUAD/X (CUAVv5)`.
    pub vehicle: Option<String>,
    /// Flight software and version, e.g. `ArduCopter V4.1.1 (01d1aa1e)`.
    pub firmware: Option<String>,
    /// UTC (Unix seconds) near the start, when the log states one: the receiver's UTC time
    /// (ULog, DataFlash) or the ground station's receive stamp (tlog).
    pub utc_s: Option<f64>,
    /// The autopilot's parameters.
    pub params: Params,
    /// For ROS recordings: the topics used, the frames and the setup `/tf_static` gives.
    pub ros: Option<crate::ros::RosSetup>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_keep_the_start_value_and_each_change() {
        let mut p = Params::default();
        p.set("GPS_DELAY_MS", 220.0, None);
        p.set("GPS_DELAY_MS", 200.0, None);
        p.set("GPS_DELAY_MS", 200.0, Some(5.0));
        p.set("GPS_DELAY_MS", 150.0, Some(9.0));
        p.set("BAD", f64::NAN, None);
        let d = p.param("GPS_DELAY_MS").expect("recorded");
        assert_eq!(d.value, 200.0);
        assert_eq!(d.changes, vec![(9.0, 150.0)]);
        assert_eq!((d.at(8.0), d.at(9.0)), (200.0, 150.0));
        assert_eq!(p.get("BAD"), None);
        assert_eq!(p.len(), 1);
    }
}

impl LogData {
    /// Total time covered by the segments (s).
    pub fn duration_s(&self) -> f64 {
        self.segments.iter().map(Segment::duration_s).sum()
    }
}
