//! A summary of a log: what it holds, at what rates, and what was wrong with it.

use std::collections::BTreeMap;
use std::fmt;

use crate::types::{ImuKind, LogData, LogFormat, SkipCount, SkipReason};

/// `navfuse info`'s lines for a ROS recording.
fn ros_lines(r: &crate::ros::RosSetup) -> Vec<String> {
    let mut v: Vec<String> = r
        .topics
        .iter()
        .map(|t| {
            format!(
                "{} {} ({} messages){}",
                t.topic,
                t.type_name,
                t.messages,
                t.used_as.map_or(String::new(), |u| format!(": {u}"))
            )
        })
        .collect();
    v.push(format!(
        "frames: base {}, IMU {}, GNSS {}",
        r.base_frame,
        r.imu_frame.as_deref().unwrap_or("-"),
        r.gnss_frame.as_deref().unwrap_or("-")
    ));
    for (key, val) in [
        ("[imu] mounting_rpy_deg", &r.imu_mounting_rpy_deg),
        ("[gnss] lever_arm_m", &r.gnss_lever_arm_m),
        ("[odometer] lever_arm_m", &r.odo_lever_arm_m),
    ] {
        if let Some(t) = val {
            let [a, b, c] = t.value;
            v.push(format!(
                "setup {key} = [{a:.6}, {b:.6}, {c:.6}] (from {}; a --config key wins)",
                t.from
            ));
        }
    }
    v.extend(r.notes.iter().cloned());
    v
}

/// IMUs slower than this (Hz) are too slow for strapdown integration; [`info`] warns.
pub const MIN_STRAPDOWN_RATE_HZ: f64 = 50.0;

/// The same bound for ROS recordings (Hz). These come from ground robots, whose turn rates
/// stay well under a rad/s and whose IMUs are read at 20 to 100 Hz: strapdown integration at
/// 20 Hz loses little there, unlike 1 Hz autopilot telemetry, which the 50 Hz bound is for.
pub const MIN_STRAPDOWN_RATE_ROS_HZ: f64 = 20.0;

/// The strapdown rate bound for a log of `format`.
pub fn min_strapdown_rate_hz(format: LogFormat) -> f64 {
    if format.is_ros() {
        MIN_STRAPDOWN_RATE_ROS_HZ
    } else {
        MIN_STRAPDOWN_RATE_HZ
    }
}

/// Summary of a [`LogData`], from [`info`]. `Display` prints it for people.
#[derive(Clone, Debug, PartialEq)]
pub struct LogInfo {
    pub format: LogFormat,
    pub vehicle: Option<String>,
    pub firmware: Option<String>,
    pub bytes: u64,
    /// Sum of the segment durations (s).
    pub duration_s: f64,
    /// (index, start, end) of each segment (s).
    pub segments: Vec<(usize, f64, f64)>,
    /// Decoded records per message type, with the mean rate over `duration_s`.
    pub messages: Vec<MessageRate>,
    pub imu: Vec<ImuInfo>,
    pub gnss: GnssInfo,
    pub mag_samples: usize,
    pub baro_samples: usize,
    pub onboard_samples: usize,
    pub skipped: Vec<(SkipReason, SkipCount)>,
    pub truncated: bool,
    /// Things a user of this log should know (low IMU rate, damage, reboots).
    pub warnings: Vec<String>,
    /// How many parameters the log carries, and the autopilot whose names they use.
    pub params: usize,
    pub autopilot: Option<crate::setup::Autopilot>,
    /// The parameters navfuse reads (present in the log): name, start value, changes.
    pub used_params: Vec<(String, f64, usize)>,
    /// The setup they give: `section.key = value (from ...)`.
    pub setup: Vec<String>,
    /// Wheel odometry samples (ROS `nav_msgs/Odometry`).
    pub odo_samples: usize,
    /// For a ROS recording: one line per topic (type, messages, what it is used as), then the
    /// setup `/tf_static` gives and the reader's notes.
    pub ros: Vec<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct MessageRate {
    pub name: String,
    pub count: u64,
    pub rate_hz: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ImuInfo {
    pub name: String,
    pub kind: ImuKind,
    pub samples: usize,
    pub nominal_rate_hz: f64,
    pub gaps: usize,
    /// Largest interval between consecutive samples of a segment (s).
    pub max_interval_s: f64,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct GnssInfo {
    pub samples: usize,
    pub rate_hz: f64,
    /// Epochs per fix type (the scale of `navfuse_core::GnssFix::fix_type`; `None` = not given).
    pub fix_types: BTreeMap<Option<u8>, usize>,
    /// Epochs with at least a 3D fix.
    pub fix_3d: usize,
    pub sats_min: Option<u8>,
    pub sats_max: Option<u8>,
    pub hdop_median: Option<f64>,
    pub with_pos_std: usize,
    pub with_velocity: usize,
}

/// Summarise `log`.
pub fn info(log: &LogData) -> LogInfo {
    let duration_s = log.duration_s();
    let messages = log
        .stats
        .decoded
        .iter()
        .map(|(name, &count)| MessageRate {
            name: name.clone(),
            count,
            rate_hz: mean_rate_hz(count as usize, duration_s),
        })
        .collect();
    let imu = imu_info(log);
    let warnings = warnings(log, &imu);
    LogInfo {
        format: log.format,
        vehicle: log.vehicle.clone(),
        firmware: log.firmware.clone(),
        bytes: log.stats.bytes_total,
        duration_s,
        segments: log
            .segments
            .iter()
            .map(|s| (s.index, s.t_start_s, s.t_end_s))
            .collect(),
        messages,
        imu,
        gnss: gnss_info(log, duration_s),
        mag_samples: log.mag.len(),
        baro_samples: log.baro.len(),
        onboard_samples: log.onboard.len(),
        skipped: log.stats.skipped.iter().map(|(r, c)| (*r, *c)).collect(),
        truncated: log.stats.truncated,
        warnings,
        params: log.params.len(),
        autopilot: crate::setup::Autopilot::of(&log.params),
        used_params: used_params(log),
        odo_samples: log.odo.len(),
        ros: log.ros.as_ref().map(ros_lines).unwrap_or_default(),
        setup: setup_lines(log),
    }
}

/// `n` events over `duration_s` as a mean rate (Hz), 0 for an empty log.
fn mean_rate_hz(n: usize, duration_s: f64) -> f64 {
    if duration_s > 0.0 {
        n as f64 / duration_s
    } else {
        0.0
    }
}

/// Each IMU's samples, rates and gaps, with its largest interval within a segment.
fn imu_info(log: &LogData) -> Vec<ImuInfo> {
    log.imu
        .iter()
        .enumerate()
        .map(|(k, inst)| {
            let mut max_interval_s: f64 = 0.0;
            for seg in &log.segments {
                if let Some(s) = seg.imu.get(k).and_then(|r| inst.samples.get(r.clone())) {
                    for w in s.windows(2) {
                        max_interval_s = max_interval_s.max(w[1].t_s - w[0].t_s);
                    }
                }
            }
            ImuInfo {
                name: inst.name.clone(),
                kind: inst.kind,
                samples: inst.samples.len(),
                nominal_rate_hz: inst.nominal_rate_hz,
                gaps: inst.gaps,
                max_interval_s,
            }
        })
        .collect()
}

/// The GNSS epochs: rate, fix types, satellites, median HDOP, what they carry.
fn gnss_info(log: &LogData, duration_s: f64) -> GnssInfo {
    let mut gnss = GnssInfo {
        samples: log.gnss.len(),
        rate_hz: mean_rate_hz(log.gnss.len(), duration_s),
        ..GnssInfo::default()
    };
    let mut hdops = Vec::new();
    for g in &log.gnss {
        *gnss.fix_types.entry(g.fix.fix_type).or_default() += 1;
        if g.fix.fix_type.is_some_and(|f| f >= 3) {
            gnss.fix_3d += 1;
        }
        if let Some(n) = g.fix.num_sats {
            gnss.sats_min = Some(gnss.sats_min.map_or(n, |m| m.min(n)));
            gnss.sats_max = Some(gnss.sats_max.map_or(n, |m| m.max(n)));
        }
        if let Some(h) = g.fix.hdop.filter(|h| h.is_finite()) {
            hdops.push(h);
        }
        gnss.with_pos_std += usize::from(g.pos_std_m.is_some());
        gnss.with_velocity += usize::from(g.vel_n_mps.is_some());
    }
    hdops.sort_by(f64::total_cmp);
    gnss.hdop_median = hdops.get(hdops.len() / 2).copied();
    gnss
}

/// What a user of the log should know: slow IMUs, no IMU, reboots, damage.
fn warnings(log: &LogData, imu: &[ImuInfo]) -> Vec<String> {
    let mut warnings = Vec::new();
    for i in imu {
        let min_rate = min_strapdown_rate_hz(log.format);
        if i.nominal_rate_hz < min_rate {
            warnings.push(format!(
                "IMU {} runs at {:.1} Hz: too slow for strapdown integration (needs >= {} Hz); \
                 a solution from this log is GNSS-dominated",
                i.name, i.nominal_rate_hz, min_rate
            ));
        }
    }
    if log.imu.is_empty() {
        warnings.push("no IMU data".to_string());
    }
    if log.segments.len() > 1 {
        warnings.push(format!(
            "{} segments: the autopilot clock restarts (reboots); times overlap between segments",
            log.segments.len()
        ));
    }
    if log.stats.truncated {
        warnings.push("the file is cut: its last record is incomplete".to_string());
    }
    let lost = log.stats.bytes_skipped();
    if lost > 0 {
        warnings.push(format!("{lost} bytes could not be decoded"));
    }
    warnings
}

/// The parameters navfuse reads that the log has: name, start value, number of changes.
fn used_params(log: &LogData) -> Vec<(String, f64, usize)> {
    crate::setup::Autopilot::of(&log.params)
        .map(|a| {
            crate::setup::used_params(a)
                .iter()
                .filter_map(|n| {
                    log.params
                        .param(n)
                        .map(|p| (n.to_string(), p.value, p.changes.len()))
                })
                .collect()
        })
        .unwrap_or_default()
}

/// The setup the parameters give, one `[section] key = value (from ...)` line each, then
/// the parameters not used and why.
fn setup_lines(log: &LogData) -> Vec<String> {
    let s = crate::setup::from_params(&log.params);
    s.values
        .iter()
        .map(|v| {
            let value = match v.value {
                crate::setup::SetupNumber::Scalar(x) => navfuse_io::fmt_value(x, 4),
                crate::setup::SetupNumber::Vec3(v) => navfuse_io::fmt_values(&v, 4),
            };
            format!("[{}] {} = {value} (from {})", v.section, v.key, v.from)
        })
        .chain(
            s.notes
                .iter()
                .map(|n| format!("{} = {}: not used, {}", n.param, n.value as f32, n.why)),
        )
        .collect()
}

impl fmt::Display for LogInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let opt = |s: &Option<String>| s.clone().unwrap_or_else(|| "unknown".to_string());
        writeln!(f, "format:    {}", self.format)?;
        writeln!(f, "vehicle:   {}", opt(&self.vehicle))?;
        writeln!(f, "firmware:  {}", opt(&self.firmware))?;
        writeln!(f, "size:      {} bytes", self.bytes)?;
        writeln!(
            f,
            "duration:  {:.1} s in {} segment(s)",
            self.duration_s,
            self.segments.len()
        )?;
        for (i, a, b) in &self.segments {
            writeln!(f, "  segment {i}: t = {a:.3} .. {b:.3} s ({:.1} s)", b - a)?;
        }
        writeln!(f, "imu:")?;
        for i in &self.imu {
            writeln!(
                f,
                "  {:<28} {:>7} samples  {:>7.2} Hz  {:?}  gaps {}  max interval {:.3} s",
                i.name, i.samples, i.nominal_rate_hz, i.kind, i.gaps, i.max_interval_s
            )?;
        }
        let g = &self.gnss;
        writeln!(
            f,
            "gnss:      {} epochs ({:.2} Hz), {} with a 3D fix, {} with position std, {} with velocity",
            g.samples, g.rate_hz, g.fix_3d, g.with_pos_std, g.with_velocity
        )?;
        let fixes: Vec<String> = g
            .fix_types
            .iter()
            .map(|(k, n)| match k {
                Some(k) => format!("{k}: {n}"),
                None => format!("?: {n}"),
            })
            .collect();
        writeln!(f, "  fix types {{{}}}", fixes.join(", "))?;
        if let (Some(a), Some(b)) = (g.sats_min, g.sats_max) {
            writeln!(f, "  satellites {a}..{b}")?;
        }
        if let Some(h) = g.hdop_median {
            writeln!(f, "  median hdop {h:.2}")?;
        }
        writeln!(f, "mag:       {} samples", self.mag_samples)?;
        writeln!(f, "baro:      {} samples", self.baro_samples)?;
        writeln!(f, "onboard:   {} estimates", self.onboard_samples)?;
        writeln!(f, "messages:")?;
        for m in &self.messages {
            writeln!(f, "  {:<36} {:>8}  {:>8.2} Hz", m.name, m.count, m.rate_hz)?;
        }
        if !self.skipped.is_empty() {
            writeln!(f, "skipped:")?;
            for (r, c) in &self.skipped {
                write!(f, "  {r}: {} records, {} bytes", c.records, c.bytes)?;
                match c.first_offset {
                    Some(o) => writeln!(f, " (first at byte {o})")?,
                    None => writeln!(f)?,
                }
            }
        }
        match self.autopilot {
            Some(a) => writeln!(f, "parameters: {} ({} names)", self.params, a.name())?,
            None => writeln!(f, "parameters: {}", self.params)?,
        }
        for (n, v, changes) in &self.used_params {
            // Parameters are 32-bit floats: printed as such.
            write!(f, "  {n:<18} {}", *v as f32)?;
            match changes {
                0 => writeln!(f)?,
                k => writeln!(f, "  (changed {k} times during the log)")?,
            }
        }
        if self.odo_samples > 0 {
            writeln!(f, "odometry:  {} samples", self.odo_samples)?;
        }
        if !self.ros.is_empty() {
            writeln!(f, "ROS:")?;
            for l in &self.ros {
                writeln!(f, "  {l}")?;
            }
        }
        if !self.setup.is_empty() {
            writeln!(
                f,
                "setup from the parameters (under a --config, over the default):"
            )?;
            for s in &self.setup {
                writeln!(f, "  {s}")?;
            }
        }
        for w in &self.warnings {
            writeln!(f, "warning: {w}")?;
        }
        Ok(())
    }
}
