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
//! [merge]
//! window_s = 0.2                # hold samples this long (sample time) to put them in order
//! idle_stop_s = 5.0             # optional: stop when no sample arrived for this long (wall)
//!
//! [sinks]
//! csv = "live_solution.csv"     # the solution CSV, same columns as replay
//! jsonl = false                 # one JSON line per solution row on stdout
//! out_rate_hz = 10.0            # optional: rows at this rate (default: every IMU sample)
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
}

impl LiveConfig {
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
        if c.sources.imu_serial.is_none() {
            return Err(err("[sources.imu_serial] is required".into()));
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
