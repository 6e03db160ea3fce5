//! The live sources/sinks file (`live.toml`), kept apart from the sensor config so that file's
//! `deny_unknown_fields` schema stays as it is.
//!
//! ```toml
//! [sources.imu_serial]          # CSV lines t_s,gx,gy,gz,ax,ay,az (s, rad/s, m/s^2)
//! port = "/dev/ttyUSB0"
//! baud = 115200
//!
//! [sources.gnss_nmea]           # NMEA 0183: GGA + RMC/VTG (+ GST)
//! port = "/dev/ttyACM0"
//! baud = 9600
//! time_offset_s = 0.0           # GNSS t_s = UTC seconds of day + time_offset_s
//!
//! [sources.gnss_ubx]           # u-blox UBX NAV-PVT
//! port = "/dev/ttyACM1"
//! baud = 115200
//! time_offset_s = 0.0           # GNSS t_s = iTOW (s of GPS week) + time_offset_s
//!
//! [sources.mavlink]            # a MAVLink vehicle (IMU, GNSS, mag/baro when present)
//! connection = "udpin:14550"    # udpin/udpout/tcpin/tcpout:[HOST:]PORT or serial:PATH:BAUD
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
//! ```

use crate::LiveError;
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
    pub imu_serial: Option<PortConfig>,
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
    pub fn key(&self) -> Result<[u8; 32], String> {
        let h = self.secret_key_hex.trim();
        if h.len() != 64 || !h.is_ascii() {
            return Err("signing.secret_key_hex must be 64 hex digits (32 bytes)".into());
        }
        let mut k = [0u8; 32];
        for (i, b) in k.iter_mut().enumerate() {
            *b = u8::from_str_radix(&h[2 * i..2 * i + 2], 16).map_err(|_| {
                "signing.secret_key_hex must be 64 hex digits (32 bytes)".to_string()
            })?;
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

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PortConfig {
    pub port: String,
    pub baud: u32,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NmeaConfig {
    pub port: String,
    pub baud: u32,
    /// Added to the UTC seconds of day to give the IMU's time base (s).
    #[serde(default)]
    pub time_offset_s: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UbxConfig {
    pub port: String,
    pub baud: u32,
    /// Added to the NAV-PVT iTOW (GPS seconds of week) to give the IMU's time base (s).
    #[serde(default)]
    pub time_offset_s: f64,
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
}

impl LiveConfig {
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
            v.push(format!(
                "source imu_serial: CSV IMU lines on {} at {} baud",
                p.port, p.baud
            ));
        }
        if let Some(p) = &s.gnss_nmea {
            v.push(format!(
                "source gnss_nmea: NMEA on {} at {} baud, time offset {} s",
                p.port, p.baud, p.time_offset_s
            ));
        }
        if let Some(p) = &s.gnss_ubx {
            v.push(format!(
                "source gnss_ubx: UBX NAV-PVT on {} at {} baud, time offset {} s",
                p.port, p.baud, p.time_offset_s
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
        v.join("\n")
    }

    pub fn load(path: &Path) -> Result<Self, LiveError> {
        let text = std::fs::read_to_string(path).map_err(|e| LiveError::Read {
            path: path.display().to_string(),
            source: e,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate; `path` is used in messages.
    pub fn parse(text: &str, path: &str) -> Result<Self, LiveError> {
        let err = |msg: String| LiveError::Config {
            path: path.to_string(),
            msg,
        };
        let c: LiveConfig = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        if c.sources.imu_serial.is_none() && c.sources.mavlink.is_none() {
            return Err(err(
                "an IMU source is required: [sources.imu_serial] or [sources.mavlink]".into(),
            ));
        }
        if let Some(m) = &c.sources.mavlink {
            crate::mav_link::Address::parse(&m.connection)
                .map_err(|e| err(format!("sources.mavlink.connection: {e}")))?;
            for (k, v) in [
                ("imu_rate_hz", m.imu_rate_hz),
                ("gnss_rate_hz", m.gnss_rate_hz),
                ("max_frames_per_s", m.max_frames_per_s),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(err(format!(
                        "sources.mavlink.{k} must be a positive number"
                    )));
                }
            }
            if !(64..=65_507).contains(&m.max_datagram_bytes) {
                return Err(err(
                    "sources.mavlink.max_datagram_bytes must be in 64..=65507".into(),
                ));
            }
            if let Some(s) = &m.signing {
                s.key().map_err(|e| err(format!("sources.mavlink.{e}")))?;
            }
        }
        if let Some(m) = &c.sinks.mavlink {
            match crate::mav_link::Address::parse(&m.connection) {
                Ok(crate::mav_link::Address::UdpOut(_)) => {}
                Ok(_) => {
                    return Err(err(
                        "sinks.mavlink.connection must be udpout:HOST:PORT".into()
                    ))
                }
                Err(e) => return Err(err(format!("sinks.mavlink.connection: {e}"))),
            }
            if !(m.rate_hz.is_finite() && m.rate_hz > 0.0) {
                return Err(err(
                    "sinks.mavlink.rate_hz must be a positive number of Hz".into()
                ));
            }
        }
        if !(c.merge.window_s.is_finite() && c.merge.window_s >= 0.0) {
            return Err(err(
                "merge.window_s must be a non-negative number of seconds".into(),
            ));
        }
        if c.merge
            .idle_stop_s
            .is_some_and(|s| !(s.is_finite() && s > 0.0))
        {
            return Err(err(
                "merge.idle_stop_s must be a positive number of seconds".into(),
            ));
        }
        if c.sinks
            .out_rate_hz
            .is_some_and(|h| !(h.is_finite() && h > 0.0))
        {
            return Err(err(
                "sinks.out_rate_hz must be a positive number of Hz".into()
            ));
        }
        if c.sources
            .gnss_nmea
            .as_ref()
            .is_some_and(|g| !g.time_offset_s.is_finite())
        {
            return Err(err("sources.gnss_nmea.time_offset_s must be finite".into()));
        }
        if c.sources
            .gnss_ubx
            .as_ref()
            .is_some_and(|g| !g.time_offset_s.is_finite())
        {
            return Err(err("sources.gnss_ubx.time_offset_s must be finite".into()));
        }
        Ok(c)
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
}
