//! The live sources/sinks file (`live.toml`), kept apart from the sensor config so that file's
//! `deny_unknown_fields` schema stays as it is.
//!
//! ```toml
//! [sources.imu_serial]          # by default CSV lines t_s,gx,gy,gz,ax,ay,az (s, rad/s, m/s^2)
//! port = "/dev/ttyUSB0"
//! baud = 115200
//! protocol = "csv"              # "csv" (default) or "vectornav" ($VNIMU / $VNYMR)
//! # CSV only, each optional (the defaults give the line above):
//! separator = "comma"           # "comma", "semicolon" or "whitespace"
//! field_count = 7               # fields a line must have (default: 7 with the default
//!                               # columns, else at least enough for the columns)
//! gyro_unit = "rad/s"           # "rad/s", "deg/s", or increments per line "rad", "deg"
//! accel_unit = "m/s^2"          # "m/s^2", "g", or increments per line "m/s"
//! gyro_scale = 1.0              # raw value * scale = value in gyro_unit (counts -> unit)
//! accel_scale = 1.0
//! time_unit = "s"               # of the time field: "s", "ms" or "us"
//! [sources.imu_serial.columns]  # 0-based field of each quantity; other fields are ignored
//! time = 0                      # leave out for host time (then rate_hz is required)
//! gyro_x = 1
//! gyro_y = 2
//! gyro_z = 3
//! accel_x = 4
//! accel_y = 5
//! accel_z = 6
//! # Host time (VectorNav, or CSV without columns.time): t = reception - latency_s.
//! # rate_hz = 200.0             # the device's output rate: spaces lines read together
//! # latency_s = 0.0             # from a sample's time of validity to its line's arrival
//!
//! [sources.gnss_nmea]           # NMEA 0183: GGA + RMC/VTG (+ GST, GSA)
//! port = "/dev/ttyACM0"
//! baud = 9600
//! time_base = "device"          # "device": t_s = UTC seconds of day + time_offset_s
//! time_offset_s = 0.0           # "host": t_s = reception of the epoch's first sentence
//! # latency_s = 0.1             #         - latency_s (host time only)
//!
//! [sources.gnss_ubx]           # u-blox UBX NAV-PVT
//! port = "/dev/ttyACM1"
//! baud = 115200
//! time_base = "device"          # "device": t_s = iTOW (s of GPS week) + time_offset_s;
//! time_offset_s = 0.0           # "host": t_s = reception of the frame - latency_s
//!
//! [sources.mavlink]            # a MAVLink vehicle (IMU, GNSS, mag/baro when present)
//! connection = "udpin:14550"    # udpin/udpout/tcpin/tcpout:[HOST:]PORT, serial:PATH:BAUD,
//!                               # or tlog:PATH to play a recording back
//! # record_tlog = "session.tlog" # optional: every frame with its arrival time
//! target_system = 0             # 0 = the first autopilot heard
//! imu_rate_hz = 200.0           # requested with MAV_CMD_SET_MESSAGE_INTERVAL
//! gnss_rate_hz = 5.0
//! max_frames_per_s = 5000.0     # flood limit
//! # [sources.mavlink.signing]   # MAVLink 2 signing
//! # secret_key_hex = "..."      # 64 hex digits
//! # require = true              # reject unsigned frames
//!
//! [merge]
//! window_s = 0.2                # hold samples this long (sample time) to put them in order
//! idle_stop_s = 5.0             # optional: stop when no sample arrived for this long (wall)
//!
//! [sinks]
//! csv = "live_solution.csv"     # the solution CSV, same columns as replay
//! jsonl = false                 # one JSON line per solution row on stdout
//! out_rate_hz = 10.0            # optional: rows at this rate (default: every IMU sample)
//!
//! [sinks.mavlink]               # optional: the solution to a ground station
//! connection = "udpout:127.0.0.1:14551"
//! rate_hz = 10.0
//!
//! [sinks.foxglove]              # optional: the solution live in the Foxglove app
//! listen = "127.0.0.1:8765"     # the default, loopback; another address only if written
//! rate_hz = 10.0
//! max_clients = 4
//! ```
//!
//! Time bases: every source's samples must share one. Device time (a CSV time field, NMEA UTC
//! or UBX iTOW plus `time_offset_s`, MAVLink's boot time) and host time (see
//! [`crate::host_time`]) cannot be mixed: a host-time IMU needs its GNSS on
//! `time_base = "host"` too, and loading says so otherwise.

use crate::imu_line::{AccelUnit, CsvFormat, GyroUnit, LineTime, Separator, TimeUnit};
use crate::LiveError;
use navfuse_config::{ConfigError, Spans};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LiveConfig {
    pub sources: Sources,
    #[serde(default)]
    pub merge: MergeConfig,
    pub sinks: Sinks,
}

#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sources {
    pub imu_serial: Option<ImuSerialConfig>,
    pub gnss_nmea: Option<NmeaConfig>,
    #[serde(default)]
    pub gnss_ubx: Option<UbxConfig>,
    #[serde(default)]
    pub mavlink: Option<MavlinkConfig>,
}

/// A MAVLink vehicle: IMU, GNSS (and magnetometer/barometer) messages in, requests out.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MavlinkConfig {
    /// `udpin:[HOST:]PORT`, `udpout:HOST:PORT`, `tcpin:[HOST:]PORT`, `tcpout:HOST:PORT` or
    /// `serial:PATH:BAUD`; listening without a host binds 127.0.0.1.
    pub connection: String,
    /// The vehicle's system id; 0 = the first autopilot heard.
    #[serde(default)]
    pub target_system: u8,
    /// The autopilot's component id; 0 = any.
    #[serde(default)]
    pub target_component: u8,
    /// Our own ids in HEARTBEAT and requests (default: 254 / 191, onboard computer).
    #[serde(default = "default_own_system")]
    pub system_id: u8,
    #[serde(default = "default_own_component")]
    pub component_id: u8,
    /// Requested HIGHRES_IMU rate (Hz).
    #[serde(default = "default_imu_rate_hz")]
    pub imu_rate_hz: f64,
    /// Requested GPS_RAW_INT rate (Hz).
    #[serde(default = "default_gnss_rate_hz")]
    pub gnss_rate_hz: f64,
    /// Frames accepted per second (a one-second burst allowed); more are dropped and counted.
    #[serde(default = "default_max_frames_per_s")]
    pub max_frames_per_s: f64,
    /// Largest UDP datagram accepted (bytes); larger ones are dropped and counted.
    #[serde(default = "default_max_datagram_bytes")]
    pub max_datagram_bytes: usize,
    pub signing: Option<SigningConfig>,
    /// Write every checked frame, stamped with its arrival, to this tlog: playing it back
    /// with `connection = "tlog:PATH"` repeats the session to the row.
    pub record_tlog: Option<PathBuf>,
}

/// MAVLink 2 message signing: incoming signed frames are verified with this key, outgoing
/// frames are signed; with `require`, unsigned frames are rejected.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SigningConfig {
    /// The 32-byte secret key as 64 hex digits.
    pub secret_key_hex: String,
    #[serde(default)]
    pub require: bool,
    #[serde(default)]
    pub link_id: u8,
}

impl SigningConfig {
    /// The key bytes, or why the hex is wrong.
    pub fn key(&self) -> Result<[u8; 32], ConfigError> {
        const K: &str = "sources.mavlink.signing.secret_key_hex";
        let bad = || ConfigError::rule(K, format!("{K} must be 64 hex digits (32 bytes)"));
        let h = self.secret_key_hex.trim();
        if h.len() != 64 || !h.is_ascii() {
            return Err(bad());
        }
        let mut k = [0u8; 32];
        for (i, b) in k.iter_mut().enumerate() {
            *b = u8::from_str_radix(&h[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        Ok(k)
    }
}

fn default_own_system() -> u8 {
    254
}
fn default_own_component() -> u8 {
    191
}
fn default_imu_rate_hz() -> f64 {
    200.0
}
fn default_gnss_rate_hz() -> f64 {
    5.0
}
fn default_max_frames_per_s() -> f64 {
    5000.0
}
fn default_max_datagram_bytes() -> usize {
    2048
}

/// MAVLink out: the solution as GLOBAL_POSITION_INT and ODOMETRY (plus a 1 Hz HEARTBEAT) to a
/// ground station.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MavlinkSinkConfig {
    /// `udpout:HOST:PORT` (the ground station's address).
    pub connection: String,
    /// Messages per second (solution time).
    #[serde(default = "default_sink_rate_hz")]
    pub rate_hz: f64,
    #[serde(default = "default_sink_system")]
    pub system_id: u8,
    #[serde(default = "default_own_component")]
    pub component_id: u8,
}

fn default_sink_rate_hz() -> f64 {
    10.0
}
fn default_sink_system() -> u8 {
    1
}

/// `[sources.imu_serial]`: a serial IMU. Every key past `port` and `baud` is optional; the
/// defaults are the CSV line `t_s,gx,gy,gz,ax,ay,az` (s, rad/s, m/s^2). [`Self::decoding`]
/// checks the combination and resolves it.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImuSerialConfig {
    pub port: String,
    pub baud: u32,
    #[serde(default)]
    pub protocol: ImuProtocol,
    pub separator: Option<Separator>,
    pub columns: Option<ColumnsConfig>,
    pub field_count: Option<usize>,
    pub gyro_unit: Option<GyroUnit>,
    pub accel_unit: Option<AccelUnit>,
    pub gyro_scale: Option<f64>,
    pub accel_scale: Option<f64>,
    pub time_unit: Option<TimeUnit>,
    /// Host time only: the device's output rate (Hz).
    pub rate_hz: Option<f64>,
    /// Host time only: from a sample's time of validity to its line's arrival (s).
    pub latency_s: Option<f64>,
}

/// The line protocol of `[sources.imu_serial]`.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ImuProtocol {
    #[default]
    Csv,
    /// VectorNav ASCII `$VNIMU` / `$VNYMR` (see [`crate::vectornav`]).
    Vectornav,
}

/// `[sources.imu_serial.columns]`: the 0-based field of each quantity.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct ColumnsConfig {
    /// The device time; none: host time.
    pub time: Option<usize>,
    pub gyro_x: Option<usize>,
    pub gyro_y: Option<usize>,
    pub gyro_z: Option<usize>,
    pub accel_x: Option<usize>,
    pub accel_y: Option<usize>,
    pub accel_z: Option<usize>,
}

/// Fields a CSV line may have (a line is at most [`crate::serial::MAX_LINE`] bytes anyway).
pub const MAX_FIELDS: usize = 256;
/// Largest `latency_s` accepted (s).
pub const MAX_LATENCY_S: f64 = 10.0;

/// How `[sources.imu_serial]` is decoded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ImuDecoding {
    Csv(CsvFormat),
    VectorNav { rate_hz: f64, latency_s: f64 },
}

impl ImuDecoding {
    /// Stamped with the reception time?
    pub fn host_time(&self) -> bool {
        match self {
            ImuDecoding::Csv(f) => matches!(f.time, LineTime::Host { .. }),
            ImuDecoding::VectorNav { .. } => true,
        }
    }
}

/// A `latency_s` value, checked.
fn latency(key: &str, v: Option<f64>) -> Result<f64, ConfigError> {
    let l = v.unwrap_or(0.0);
    if !(l.is_finite() && (0.0..=MAX_LATENCY_S).contains(&l)) {
        return Err(ConfigError::rule(
            format!("{key}.latency_s"),
            format!("{key}.latency_s must be between 0 and {MAX_LATENCY_S} s"),
        ));
    }
    Ok(l)
}

/// The table `[sources.imu_serial]` the rules of [`ImuSerialConfig::decoding`] name.
const IMU_SERIAL: &str = "sources.imu_serial";

/// A rule about `sources.imu_serial.key`.
fn imu_rule(key: &str, msg: String) -> ConfigError {
    ConfigError::rule(format!("{IMU_SERIAL}.{key}"), msg)
}

impl ImuSerialConfig {
    /// The decoder settings, or why the keys do not fit together (naming the key).
    pub fn decoding(&self) -> Result<ImuDecoding, ConfigError> {
        const K: &str = IMU_SERIAL;
        if self.protocol == ImuProtocol::Vectornav {
            return self.vectornav_decoding();
        }
        let mut f = CsvFormat::default();
        let mut time_column = Some(0);
        if let Some(c) = &self.columns {
            time_column = csv_columns(c, &mut f)?;
        }
        if let Some(n) = self.field_count {
            let used = f
                .gyro_columns
                .iter()
                .chain(&f.accel_columns)
                .chain(time_column.as_ref())
                .max()
                .map_or(0, |m| m + 1);
            if !(used..=MAX_FIELDS).contains(&n) {
                return Err(imu_rule(
                    "field_count",
                    format!(
                        "{K}.field_count = {n}: the columns use {used} fields (at most \
                         {MAX_FIELDS})"
                    ),
                ));
            }
            f.field_count = Some(n);
        }
        self.csv_units(&mut f)?;
        f.time = self.line_time(time_column)?;
        Ok(ImuDecoding::Csv(f))
    }

    /// The output rate that spaces lines stamped with the host time (Hz), required then.
    fn host_rate(&self) -> Result<f64, ConfigError> {
        const K: &str = IMU_SERIAL;
        match self.rate_hz {
            Some(r) if r.is_finite() && r > 0.0 && r <= 100_000.0 => Ok(r),
            Some(_) => Err(imu_rule(
                "rate_hz",
                format!("{K}.rate_hz must be a positive number of Hz"),
            )),
            None => Err(imu_rule(
                "rate_hz",
                format!(
                    "{K}.rate_hz is required with host time (VectorNav, or no columns.time): \
                     the device's output rate, which spaces lines that arrive in one read"
                ),
            )),
        }
    }

    /// `protocol = "vectornav"`: no CSV key may be set; host time at the given rate.
    fn vectornav_decoding(&self) -> Result<ImuDecoding, ConfigError> {
        const K: &str = IMU_SERIAL;
        let csv_only = [
            ("separator", self.separator.is_some()),
            ("columns", self.columns.is_some()),
            ("field_count", self.field_count.is_some()),
            ("gyro_unit", self.gyro_unit.is_some()),
            ("accel_unit", self.accel_unit.is_some()),
            ("gyro_scale", self.gyro_scale.is_some()),
            ("accel_scale", self.accel_scale.is_some()),
            ("time_unit", self.time_unit.is_some()),
        ];
        if let Some((k, _)) = csv_only.iter().find(|(_, set)| *set) {
            return Err(imu_rule(
                k,
                format!(
                    "{K}.{k} applies to protocol = \"csv\", not \"vectornav\" (whose \
                     sentences fix the fields and units)"
                ),
            ));
        }
        Ok(ImuDecoding::VectorNav {
            rate_hz: self.host_rate()?,
            latency_s: latency(K, self.latency_s)?,
        })
    }

    /// The separator, units and scales of a CSV line into `f`: units both rates or both
    /// increments, scales positive.
    fn csv_units(&self, f: &mut CsvFormat) -> Result<(), ConfigError> {
        const K: &str = IMU_SERIAL;
        f.separator = self.separator.unwrap_or_default();
        f.gyro_unit = self.gyro_unit.unwrap_or_default();
        f.accel_unit = self.accel_unit.unwrap_or_default();
        if f.gyro_unit.is_increment() != f.accel_unit.is_increment() {
            return Err(imu_rule(
                "accel_unit",
                format!(
                    "{K}.gyro_unit and {K}.accel_unit must both be rates (\"rad/s\", \"deg/s\"; \
                 \"m/s^2\", \"g\") or both increments per line (\"rad\", \"deg\"; \"m/s\")"
                ),
            ));
        }
        for (k, v, out) in [
            ("gyro_scale", self.gyro_scale, &mut f.gyro_scale),
            ("accel_scale", self.accel_scale, &mut f.accel_scale),
        ] {
            let x = v.unwrap_or(1.0);
            if !(x.is_finite() && x > 0.0) {
                return Err(imu_rule(k, format!("{K}.{k} must be a positive number")));
            }
            *out = x;
        }
        Ok(())
    }

    /// How a CSV line is stamped: the device time in `time_column`, or (none) the host time;
    /// the keys of the other kind must not be set.
    fn line_time(&self, time_column: Option<usize>) -> Result<LineTime, ConfigError> {
        const K: &str = IMU_SERIAL;
        Ok(match time_column {
            Some(column) => {
                for (k, set) in [
                    ("rate_hz", self.rate_hz.is_some()),
                    ("latency_s", self.latency_s.is_some()),
                ] {
                    if set {
                        return Err(imu_rule(
                            k,
                            format!(
                                "{K}.{k} applies to host time; the lines carry the device time \
                                 (columns.time)"
                            ),
                        ));
                    }
                }
                LineTime::Device {
                    column,
                    unit: self.time_unit.unwrap_or_default(),
                }
            }
            None => {
                if self.time_unit.is_some() {
                    return Err(imu_rule(
                        "time_unit",
                        format!(
                            "{K}.time_unit applies to a time field (columns.time); without one \
                             the host time is used"
                        ),
                    ));
                }
                LineTime::Host {
                    rate_hz: self.host_rate()?,
                    latency_s: latency(K, self.latency_s)?,
                }
            }
        })
    }
}

/// `[sources.imu_serial.columns]` into `f`: all six axes required, indices distinct and below
/// [`MAX_FIELDS`]. Returns the time column (none: host time).
fn csv_columns(c: &ColumnsConfig, f: &mut CsvFormat) -> Result<Option<usize>, ConfigError> {
    const K: &str = IMU_SERIAL;
    let named = [
        ("gyro_x", c.gyro_x),
        ("gyro_y", c.gyro_y),
        ("gyro_z", c.gyro_z),
        ("accel_x", c.accel_x),
        ("accel_y", c.accel_y),
        ("accel_z", c.accel_z),
    ];
    let mut idx = [0usize; 6];
    for (k, (name, v)) in named.iter().enumerate() {
        idx[k] = v.ok_or_else(|| {
            imu_rule(
                &format!("columns.{name}"),
                format!("{K}.columns.{name} is required (the 0-based field of that quantity)"),
            )
        })?;
    }
    f.gyro_columns = [idx[0], idx[1], idx[2]];
    f.accel_columns = [idx[3], idx[4], idx[5]];
    let mut all: Vec<(&str, usize)> = named
        .iter()
        .zip(idx)
        .map(|((name, _), i)| (*name, i))
        .collect();
    if let Some(t) = c.time {
        all.insert(0, ("time", t));
    }
    for (k, &(a, i)) in all.iter().enumerate() {
        if i >= MAX_FIELDS {
            return Err(imu_rule(
                &format!("columns.{a}"),
                format!("{K}.columns.{a} = {i}: field indices must be below {MAX_FIELDS}"),
            ));
        }
        if let Some(&(b, _)) = all[..k].iter().find(|(_, j)| *j == i) {
            return Err(imu_rule(
                &format!("columns.{a}"),
                format!("{K}.columns: {b} and {a} both use field {i}"),
            ));
        }
    }
    f.field_count = None;
    Ok(c.time)
}

/// Where a GNSS source's epoch times come from.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TimeBase {
    /// The receiver's own time plus `time_offset_s`.
    #[default]
    Device,
    /// The reception time less `latency_s`.
    Host,
}

#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NmeaConfig {
    pub port: String,
    pub baud: u32,
    #[serde(default)]
    pub time_base: TimeBase,
    /// Device time: added to the UTC seconds of day to give the IMU's time base (s).
    #[serde(default)]
    pub time_offset_s: f64,
    /// Host time: from the epoch's time of validity to the arrival of its first sentence (s).
    pub latency_s: Option<f64>,
}

#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UbxConfig {
    pub port: String,
    pub baud: u32,
    #[serde(default)]
    pub time_base: TimeBase,
    /// Device time: added to the NAV-PVT iTOW (GPS seconds of week) to give the IMU's time
    /// base (s).
    #[serde(default)]
    pub time_offset_s: f64,
    /// Host time: from the epoch's time of validity to the arrival of its frame (s).
    pub latency_s: Option<f64>,
}

/// How a GNSS source stamps its epochs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GnssTime {
    /// Receiver time + offset (s).
    Device { time_offset_s: f64 },
    /// Reception time - latency (s).
    Host { latency_s: f64 },
}

/// Check one GNSS source's time keys; `key` is its table.
fn gnss_time(
    key: &str,
    base: TimeBase,
    time_offset_s: f64,
    latency_s: Option<f64>,
) -> Result<GnssTime, ConfigError> {
    let bad = |k: &str, msg: String| ConfigError::rule(format!("{key}.{k}"), msg);
    if !time_offset_s.is_finite() {
        return Err(bad(
            "time_offset_s",
            format!("{key}.time_offset_s must be finite"),
        ));
    }
    match base {
        TimeBase::Device => {
            if latency_s.is_some() {
                return Err(bad(
                    "latency_s",
                    format!(
                        "{key}.latency_s applies to time_base = \"host\"; with device time use \
                         time_offset_s"
                    ),
                ));
            }
            Ok(GnssTime::Device { time_offset_s })
        }
        TimeBase::Host => {
            if time_offset_s != 0.0 {
                return Err(bad(
                    "time_offset_s",
                    format!(
                        "{key}.time_offset_s applies to time_base = \"device\"; with host time \
                         use latency_s"
                    ),
                ));
            }
            Ok(GnssTime::Host {
                latency_s: latency(key, latency_s)?,
            })
        }
    }
}

impl NmeaConfig {
    pub fn time(&self) -> Result<GnssTime, ConfigError> {
        gnss_time(
            "sources.gnss_nmea",
            self.time_base,
            self.time_offset_s,
            self.latency_s,
        )
    }
}

impl UbxConfig {
    pub fn time(&self) -> Result<GnssTime, ConfigError> {
        gnss_time(
            "sources.gnss_ubx",
            self.time_base,
            self.time_offset_s,
            self.latency_s,
        )
    }
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MergeConfig {
    #[serde(default = "default_window_s")]
    pub window_s: f64,
    pub idle_stop_s: Option<f64>,
}

fn default_window_s() -> f64 {
    0.2
}

impl Default for MergeConfig {
    fn default() -> Self {
        MergeConfig {
            window_s: default_window_s(),
            idle_stop_s: None,
        }
    }
}

#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sinks {
    pub csv: PathBuf,
    #[serde(default)]
    pub jsonl: bool,
    pub out_rate_hz: Option<f64>,
    #[serde(default)]
    pub mavlink: Option<MavlinkSinkConfig>,
    /// The Foxglove WebSocket sink (see [`crate::foxglove`]).
    #[serde(default)]
    pub foxglove: Option<crate::foxglove::FoxgloveSinkConfig>,
}

impl LiveConfig {
    /// Files the run reads besides the configs (a tlog played back as the MAVLink link).
    pub fn files_read(&self) -> Vec<(&'static str, PathBuf)> {
        let tlog =
            self.sources.mavlink.as_ref().and_then(|m| {
                match crate::mav_link::Address::parse(&m.connection) {
                    Ok(crate::mav_link::Address::Tlog(p)) => Some(p),
                    _ => None,
                }
            });
        tlog.map(|p| ("[sources.mavlink] connection", p))
            .into_iter()
            .collect()
    }

    /// Files the run writes besides the solution CSV (the MAVLink recording).
    pub fn files_written(&self) -> Vec<(&'static str, PathBuf)> {
        let rec = self
            .sources
            .mavlink
            .as_ref()
            .and_then(|m| m.record_tlog.clone());
        rec.map(|p| ("[sources.mavlink] record_tlog", p))
            .into_iter()
            .collect()
    }

    /// Is this a live file (a top-level `[sources]` table) rather than a sensor setup?
    pub fn is_live_file(path: &Path) -> bool {
        std::fs::read_to_string(path)
            .ok()
            .and_then(|t| t.parse::<toml::Table>().ok())
            .is_some_and(|t| t.contains_key("sources"))
    }

    /// The resolved sources and sinks, one per line (for `navfuse config check`).
    pub fn describe(&self) -> String {
        let mut v = Vec::new();
        let s = &self.sources;
        if let Some(p) = &s.imu_serial {
            let what = match p.decoding() {
                Ok(d) => describe_imu(&d),
                Err(e) => e.message(),
            };
            v.push(format!(
                "source imu_serial: {what} on {} at {} baud",
                p.port, p.baud
            ));
        }
        if let Some(p) = &s.gnss_nmea {
            v.push(format!(
                "source gnss_nmea: NMEA on {} at {} baud, {}",
                p.port,
                p.baud,
                describe_gnss_time(p.time())
            ));
        }
        if let Some(p) = &s.gnss_ubx {
            v.push(format!(
                "source gnss_ubx: UBX NAV-PVT on {} at {} baud, {}",
                p.port,
                p.baud,
                describe_gnss_time(p.time())
            ));
        }
        if let Some(m) = &s.mavlink {
            let addr = crate::mav_link::Address::parse(&m.connection)
                .map(|a| format!("{a:?}"))
                .unwrap_or_default();
            v.push(format!(
                "source mavlink: {} ({addr}), vehicle {} component {}, ask IMU {} Hz GNSS {} Hz, \
                 at most {} frames/s and {} bytes/datagram, signing {}",
                m.connection,
                if m.target_system == 0 {
                    "first heard".to_string()
                } else {
                    m.target_system.to_string()
                },
                if m.target_component == 0 {
                    "any".to_string()
                } else {
                    m.target_component.to_string()
                },
                m.imu_rate_hz,
                m.gnss_rate_hz,
                m.max_frames_per_s,
                m.max_datagram_bytes,
                match &m.signing {
                    None => "off",
                    Some(s) if s.require => "required",
                    Some(_) => "verified when present",
                }
            ));
        }
        v.push(format!(
            "merge: window {} s{}",
            self.merge.window_s,
            self.merge.idle_stop_s.map_or(String::new(), |s| format!(
                ", stop after {s} s without data"
            ))
        ));
        v.push(format!(
            "sink csv: {} at {}{}",
            self.sinks.csv.display(),
            self.sinks
                .out_rate_hz
                .map_or("every IMU sample".to_string(), |h| format!("{h} Hz")),
            if self.sinks.jsonl {
                ", JSON lines on stdout"
            } else {
                ""
            }
        ));
        if let Some(m) = &self.sinks.mavlink {
            v.push(format!(
                "sink mavlink: GLOBAL_POSITION_INT + ODOMETRY to {} at {} Hz as system {}",
                m.connection, m.rate_hz, m.system_id
            ));
        }
        if let Some(f) = &self.sinks.foxglove {
            v.push(f.describe());
        }
        v.join("\n")
    }

    pub fn load(path: &Path) -> Result<Self, LiveError> {
        let text = std::fs::read_to_string(path).map_err(|e| LiveError::Read {
            path: path.display().to_string(),
            source: e,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate; `path` is used in messages, which name the key at its line.
    pub fn parse(text: &str, path: &str) -> Result<Self, LiveError> {
        let c: LiveConfig = toml::from_str(text)
            .map_err(|e| ConfigError::syntax(path, text, &e.to_string(), e.span()))?;
        c.validate()
            .map_err(|e| e.in_file(path, Some(&Spans::parse(text))))?;
        Ok(c)
    }

    /// Check what the schema cannot: ranges, keys that only apply together, one time base.
    /// The message names the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let c = self;
        if c.sources.imu_serial.is_none() && c.sources.mavlink.is_none() {
            return Err(ConfigError::rule(
                "sources",
                "an IMU source is required: [sources.imu_serial] or [sources.mavlink]",
            ));
        }
        check_time_bases(&c.sources)?;
        if let Some(m) = &c.sources.mavlink {
            check_mavlink_source(m)?;
        }
        if let Some(m) = &c.sinks.mavlink {
            check_mavlink_sink(m)?;
        }
        if let Some(f) = &c.sinks.foxglove {
            f.check()?;
        }
        if !(c.merge.window_s.is_finite() && c.merge.window_s >= 0.0) {
            return Err(ConfigError::rule(
                "merge.window_s",
                "merge.window_s must be a non-negative number of seconds",
            ));
        }
        if c.merge
            .idle_stop_s
            .is_some_and(|s| !(s.is_finite() && s > 0.0))
        {
            return Err(ConfigError::rule(
                "merge.idle_stop_s",
                "merge.idle_stop_s must be a positive number of seconds",
            ));
        }
        if c.sinks
            .out_rate_hz
            .is_some_and(|h| !(h.is_finite() && h > 0.0))
        {
            return Err(ConfigError::rule(
                "sinks.out_rate_hz",
                "sinks.out_rate_hz must be a positive number of Hz",
            ));
        }
        Ok(())
    }
}

/// One time base for all sources: each is stamped with the host time or with the device's, and
/// the merge orders samples by time.
fn check_time_bases(c: &Sources) -> Result<(), ConfigError> {
    // (table, host time?, why) of every source.
    let mut bases: Vec<(&str, bool, &str)> = Vec::new();
    if let Some(i) = &c.imu_serial {
        let host = i.decoding()?.host_time();
        let why = match (host, i.protocol) {
            (true, ImuProtocol::Vectornav) => "VectorNav sentences carry no time",
            (true, _) => "no columns.time",
            (false, _) => "its columns.time",
        };
        bases.push(("sources.imu_serial", host, why));
    }
    if let Some(g) = &c.gnss_nmea {
        let host = matches!(g.time()?, GnssTime::Host { .. });
        bases.push(("sources.gnss_nmea", host, "its time_base"));
    }
    if let Some(g) = &c.gnss_ubx {
        let host = matches!(g.time()?, GnssTime::Host { .. });
        bases.push(("sources.gnss_ubx", host, "its time_base"));
    }
    if c.mavlink.is_some() {
        bases.push(("sources.mavlink", false, "the vehicle's boot time"));
    }
    if let (Some(h), Some(d)) = (bases.iter().find(|b| b.1), bases.iter().find(|b| !b.1)) {
        return Err(ConfigError::rule(
            h.0,
            format!(
                "{} uses host time ({}) but {} uses device time ({}): the merge orders \
                 samples by time, so every source needs the same base (for GNSS set \
                 time_base = \"host\" and latency_s)",
                h.0, h.2, d.0, d.2
            ),
        ));
    }
    Ok(())
}

/// `[sources.mavlink]`: the connection parses, rates are positive, datagrams fit UDP, the
/// signing key (if any) reads.
fn check_mavlink_source(m: &MavlinkConfig) -> Result<(), ConfigError> {
    crate::mav_link::Address::parse(&m.connection).map_err(|e| {
        ConfigError::rule(
            "sources.mavlink.connection",
            format!("sources.mavlink.connection: {e}"),
        )
    })?;
    for (k, v) in [
        ("imu_rate_hz", m.imu_rate_hz),
        ("gnss_rate_hz", m.gnss_rate_hz),
        ("max_frames_per_s", m.max_frames_per_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ConfigError::rule(
                format!("sources.mavlink.{k}"),
                format!("sources.mavlink.{k} must be a positive number"),
            ));
        }
    }
    if !(64..=65_507).contains(&m.max_datagram_bytes) {
        return Err(ConfigError::rule(
            "sources.mavlink.max_datagram_bytes",
            "sources.mavlink.max_datagram_bytes must be in 64..=65507",
        ));
    }
    if let Some(s) = &m.signing {
        s.key()?;
    }
    Ok(())
}

/// `[sinks.mavlink]`: a `udpout:` connection and a positive rate.
fn check_mavlink_sink(m: &MavlinkSinkConfig) -> Result<(), ConfigError> {
    match crate::mav_link::Address::parse(&m.connection) {
        Ok(crate::mav_link::Address::UdpOut(_)) => {}
        Ok(_) => {
            return Err(ConfigError::rule(
                "sinks.mavlink.connection",
                "sinks.mavlink.connection must be udpout:HOST:PORT",
            ))
        }
        Err(e) => {
            return Err(ConfigError::rule(
                "sinks.mavlink.connection",
                format!("sinks.mavlink.connection: {e}"),
            ))
        }
    }
    if !(m.rate_hz.is_finite() && m.rate_hz > 0.0) {
        return Err(ConfigError::rule(
            "sinks.mavlink.rate_hz",
            "sinks.mavlink.rate_hz must be a positive number of Hz",
        ));
    }
    Ok(())
}

/// One line on how an IMU is read (for `navfuse config check`).
fn describe_imu(d: &ImuDecoding) -> String {
    match d {
        ImuDecoding::VectorNav { rate_hz, latency_s } => {
            format!("VectorNav $VNIMU/$VNYMR, host time at {rate_hz} Hz less {latency_s} s latency")
        }
        ImuDecoding::Csv(f) => {
            let cols = |c: &[usize; 3]| format!("{},{},{}", c[0], c[1], c[2]);
            let time = match f.time {
                LineTime::Device { column, unit } => {
                    format!("device time in field {column} ({})", unit.name())
                }
                LineTime::Host { rate_hz, latency_s } => {
                    format!("host time at {rate_hz} Hz less {latency_s} s latency")
                }
            };
            format!(
                "CSV lines ({}-separated, {}), {time}, gyro in fields {} ({} x {}), accel in \
                 fields {} ({} x {})",
                f.separator.name(),
                f.field_count.map_or(
                    "fields beyond the columns ignored".to_string(),
                    |n| format!("{n} fields")
                ),
                cols(&f.gyro_columns),
                f.gyro_unit.name(),
                f.gyro_scale,
                cols(&f.accel_columns),
                f.accel_unit.name(),
                f.accel_scale,
            )
        }
    }
}

fn describe_gnss_time(t: Result<GnssTime, ConfigError>) -> String {
    match t {
        Ok(GnssTime::Device { time_offset_s }) => {
            format!("device time, offset {time_offset_s} s")
        }
        Ok(GnssTime::Host { latency_s }) => format!("host time less {latency_s} s latency"),
        Err(e) => e.message(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_example_and_rejects_unknown_keys() {
        let text = "[sources.imu_serial]\nport = \"/dev/a\"\nbaud = 115200\n\
                    [sources.gnss_nmea]\nport = \"/dev/b\"\nbaud = 9600\ntime_offset_s = -5.0\n\
                    [merge]\nwindow_s = 0.2\n[sinks]\ncsv = \"x.csv\"\njsonl = true\n";
        let c = LiveConfig::parse(text, "t").expect("valid");
        assert_eq!(
            c.sources.gnss_nmea.as_ref().map(|g| g.time_offset_s),
            Some(-5.0)
        );
        assert!(c.sinks.jsonl);
        let bad = text.replace("jsonl", "json");
        assert!(LiveConfig::parse(&bad, "t").is_err());
    }

    /// The example at the top of this file, every documented key set.
    #[test]
    fn the_module_doc_example_is_a_valid_file() {
        let src = include_str!("config.rs");
        let toml: String = src
            .lines()
            .skip_while(|l| !l.starts_with("//! ```toml"))
            .skip(1)
            .take_while(|l| !l.starts_with("//! ```"))
            .map(|l| {
                l.strip_prefix("//! ")
                    .unwrap_or(l.trim_start_matches("//!"))
            })
            .collect::<Vec<_>>()
            .join("\n");
        assert!(toml.contains("[sources.imu_serial.columns]"));
        let c = LiveConfig::parse(&toml, "doc").expect("the documented example");
        let imu = c.sources.imu_serial.expect("imu");
        assert_eq!(
            imu.decoding().ok(),
            Some(ImuDecoding::Csv(CsvFormat::default())),
            "the documented values are the defaults"
        );
    }

    const SINKS: &str = "[sinks]\ncsv = \"x.csv\"\n";

    fn imu(keys: &str) -> Result<LiveConfig, String> {
        let text = format!("[sources.imu_serial]\nport = \"/dev/a\"\nbaud = 1\n{keys}\n{SINKS}");
        LiveConfig::parse(&text, "t").map_err(|e| e.to_string())
    }

    fn fails(keys: &str, expect: &[&str]) {
        let e = imu(keys).expect_err(keys);
        for x in expect {
            assert!(e.contains(x), "{keys}: expected {x:?} in {e}");
        }
    }

    #[test]
    fn csv_layout_keys_resolve_and_bad_ones_name_the_key() {
        let c = imu(
            "separator = \"whitespace\"\ngyro_unit = \"deg/s\"\naccel_unit = \"g\"\n\
                     accel_scale = 0.001\ntime_unit = \"ms\"\n\
                     [sources.imu_serial.columns]\ntime = 9\naccel_x = 0\naccel_y = 1\n\
                     accel_z = 2\ngyro_x = 5\ngyro_y = 4\ngyro_z = 3\n",
        )
        .expect("valid");
        let Ok(ImuDecoding::Csv(f)) = c.sources.imu_serial.expect("imu").decoding() else {
            panic!("not csv")
        };
        assert_eq!(f.separator, Separator::Whitespace);
        assert_eq!(f.gyro_columns, [5, 4, 3]);
        assert_eq!(f.accel_columns, [0, 1, 2]);
        assert_eq!(f.field_count, None);
        assert_eq!(
            f.time,
            LineTime::Device {
                column: 9,
                unit: TimeUnit::Ms
            }
        );
        assert_eq!(
            (f.gyro_unit, f.accel_unit),
            (GyroUnit::DegPerS, AccelUnit::G)
        );
        assert_eq!((f.gyro_scale, f.accel_scale), (1.0, 0.001));

        let cols = "[sources.imu_serial.columns]\ngyro_x = 1\ngyro_y = 2\ngyro_z = 3\n\
                    accel_x = 4\naccel_y = 5\n";
        fails(cols, &["sources.imu_serial.columns.accel_z is required"]);
        fails(
            &format!("{cols}accel_z = 2\n"),
            &["sources.imu_serial.columns: gyro_y and accel_z both use field 2"],
        );
        fails(
            &format!("{cols}accel_z = 6\ntime = 4\n"),
            &["time and accel_x both use field 4"],
        );
        fails(
            &format!("{cols}accel_z = 6\nmag_x = 7\n"),
            &["unknown field `mag_x`"],
        );
        // No time column: host time, which needs the output rate.
        fails(
            &format!("{cols}accel_z = 6\n"),
            &["sources.imu_serial.rate_hz is required"],
        );
        assert!(imu(&format!(
            "rate_hz = 100.0\nlatency_s = 0.01\n{cols}accel_z = 6\n"
        ))
        .is_ok());
        fails(
            &format!("time_unit = \"ms\"\nrate_hz = 100.0\n{cols}accel_z = 6\n"),
            &["sources.imu_serial.time_unit applies to a time field"],
        );
        fails(
            "latency_s = 0.01",
            &["sources.imu_serial.latency_s applies to host time"],
        );
        fails("field_count = 6", &["sources.imu_serial.field_count = 6"]);
        fails(
            "gyro_unit = \"rad\"",
            &["sources.imu_serial.gyro_unit and sources.imu_serial.accel_unit must both be"],
        );
        assert!(imu("gyro_unit = \"rad\"\naccel_unit = \"m/s\"").is_ok());
        fails(
            "gyro_scale = 0",
            &["sources.imu_serial.gyro_scale must be a positive"],
        );
        fails("gyro_unit = \"rpm\"", &["unknown variant `rpm`"]);
        fails("separator = \"tab\"", &["unknown variant `tab`"]);
    }

    #[test]
    fn vectornav_keys_and_one_time_base() {
        let vn = "protocol = \"vectornav\"\nrate_hz = 200.0\nlatency_s = 0.002\n";
        let c = imu(vn).expect("valid");
        assert_eq!(
            c.sources.imu_serial.expect("imu").decoding().ok(),
            Some(ImuDecoding::VectorNav {
                rate_hz: 200.0,
                latency_s: 0.002
            })
        );
        fails(
            "protocol = \"vectornav\"",
            &["sources.imu_serial.rate_hz is required"],
        );
        fails(
            &format!("{vn}gyro_unit = \"deg/s\""),
            &["sources.imu_serial.gyro_unit applies to protocol = \"csv\""],
        );
        fails("protocol = \"kvh\"", &["unknown variant `kvh`"]);
        // A host-time IMU with device-time GNSS cannot be merged.
        let nmea =
            |keys: &str| format!("{vn}[sources.gnss_nmea]\nport = \"/dev/b\"\nbaud = 9600\n{keys}");
        fails(
            &nmea(""),
            &[
                "sources.imu_serial uses host time (VectorNav sentences carry no time)",
                "sources.gnss_nmea uses device time",
                "time_base = \"host\"",
            ],
        );
        let c = imu(&nmea("time_base = \"host\"\nlatency_s = 0.1\n")).expect("host time");
        assert_eq!(
            c.sources.gnss_nmea.expect("nmea").time().ok(),
            Some(GnssTime::Host { latency_s: 0.1 })
        );
        fails(
            &nmea("time_base = \"host\"\ntime_offset_s = 3.0\n"),
            &["sources.gnss_nmea.time_offset_s applies to time_base = \"device\""],
        );
        fails(
            &nmea("time_base = \"host\"\nlatency_s = -1\n"),
            &["sources.gnss_nmea.latency_s must be between 0 and 10 s"],
        );
        // And the other way round: a device-time IMU with host-time UBX.
        fails(
            "[sources.gnss_ubx]\nport = \"/dev/b\"\nbaud = 1\ntime_base = \"host\"\n",
            &[
                "sources.gnss_ubx uses host time",
                "sources.imu_serial uses device time",
            ],
        );
        fails(
            "[sources.gnss_ubx]\nport = \"/dev/b\"\nbaud = 1\nlatency_s = 0.1\n",
            &["sources.gnss_ubx.latency_s applies to time_base = \"host\""],
        );
    }
}
