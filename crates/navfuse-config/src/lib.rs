//! TOML sensor setups. Keys carry their units; unknown keys are errors; every value is
//! converted to SI exactly once, here, into `navfuse_filter` parameters.
//!
//! Errors name the key, its line and the accepted range.

use nalgebra::{UnitQuaternion, Vector3};
use navfuse_core::rotation::quat_from_euler;
use navfuse_core::units::{DEG, DEG_PER_H, DEG_PER_SQRT_H, MGAL, MPS_PER_SQRT_H, PPM};
use navfuse_core::{ImuCalibration, ImuEdge, NavState, TriadErrors};
use navfuse_filter::{
    AlignParams, BaroParams, CalibrationParams, Drift, FaultParams, GnssParams, HeadingParams,
    ImuNoise, Initial, MagParams, NavigatorParams, NhcParams, OdoParams, QualityParams, ZuptParams,
};
use serde::Deserialize;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {msg}")]
    Syntax { path: String, msg: String },
    #[error("{path}:{line}: `{key}` = {value}: {msg}")]
    Invalid {
        path: String,
        line: usize,
        key: String,
        value: String,
        msg: String,
    },
    #[error("{path}: {msg}")]
    Missing { path: String, msg: String },
}

/// The file as written. Every section and key is optional unless stated.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    #[serde(default)]
    pub imu: ImuSection,
    pub initial: Option<InitialSection>,
    #[serde(default)]
    pub gnss: GnssSection,
    #[serde(default)]
    pub zupt: ZuptSection,
    #[serde(default)]
    pub align: AlignSection,
    #[serde(default)]
    pub mag: MagSection,
    #[serde(default)]
    pub nhc: NhcSection,
    #[serde(default)]
    pub odometer: OdometerSection,
    #[serde(default)]
    pub calibration: CalibrationSection,
    #[serde(default)]
    pub baro: BaroSection,
}

/// Barometric height aiding (inputs that carry a barometer: drone logs).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaroSection {
    pub enabled: Option<bool>,
    pub std_m: Option<f64>,
    /// Offset random walk.
    pub offset_rw_m_per_sqrt_s: Option<f64>,
    /// Use the barometer, not the GNSS, for height.
    pub height_reference: Option<bool>,
    /// Chi-square gate probability of this source's innovations, (0, 1); the GNSS one when
    /// absent.
    pub gate_probability: Option<f64>,
}

/// Wheel-speed aiding (needs an odometer input; the vehicle frame is `[nhc] mounting_rpy_deg`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdometerSection {
    pub enabled: Option<bool>,
    /// IMU -> odometer reference point (wheel axle centre), body FRD.
    pub lever_arm_m: Option<[f64; 3]>,
    pub speed_std_mps: Option<f64>,
    /// Known scale error: measured = (1 + scale) true.
    pub scale: Option<f64>,
    /// Chi-square gate probability of this source's innovations, (0, 1); the GNSS one when
    /// absent.
    pub gate_probability: Option<f64>,
}

/// Calibration states estimated from the data, each switched on by its flag.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSection {
    /// GNSS antenna lever arm, starting from `[gnss] lever_arm_m`.
    pub lever_arm: Option<bool>,
    pub lever_arm_std_m: Option<f64>,
    /// GNSS time offset on top of `[gnss] delay_s`.
    pub time_offset: Option<bool>,
    pub time_offset_std_s: Option<f64>,
    /// Odometer scale factor, starting from `[odometer] scale`.
    pub odo_scale: Option<bool>,
    pub odo_scale_std: Option<f64>,
    /// Magnetometer heading offset beyond the declination.
    pub mag_heading: Option<bool>,
    pub mag_heading_std_deg: Option<f64>,
}

/// Non-holonomic constraint (ground vehicles).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NhcSection {
    pub enabled: Option<bool>,
    /// Body (IMU) to vehicle frame rotation, ZYX Euler.
    pub mounting_rpy_deg: Option<[f64; 3]>,
    pub lateral_std_mps: Option<f64>,
    pub vertical_std_mps: Option<f64>,
    pub min_speed_mps: Option<f64>,
    /// Chi-square gate probability of this source's innovations, (0, 1); the GNSS one when
    /// absent.
    pub gate_probability: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MagSection {
    pub enabled: Option<bool>,
    /// East of true north.
    pub declination_deg: Option<f64>,
    pub heading_std_deg: Option<f64>,
    /// Chi-square gate probability of this source's innovations, (0, 1); the GNSS one when
    /// absent.
    pub gate_probability: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZuptSection {
    pub enabled: Option<bool>,
    pub window_s: Option<f64>,
    pub accel_std_mps2: Option<f64>,
    pub gyro_rate_dps: Option<f64>,
    pub max_speed_mps: Option<f64>,
    pub vel_std_mps: Option<f64>,
    pub rate_std_dph: Option<f64>,
    /// Chi-square gate probability of the zero-velocity and zero-rate updates against the
    /// filter's prediction, (0, 1); the GNSS one when absent.
    pub gate_probability: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlignSection {
    pub min_static_s: Option<f64>,
    pub gyrocompass_max_yaw_std_deg: Option<f64>,
    pub yaw_hypotheses: Option<usize>,
    pub max_bank_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(try_from = "ImuSectionRaw")]
pub struct ImuSection {
    pub gyro_arw_deg_per_sqrt_h: f64,
    pub accel_vrw_mps_per_sqrt_h: f64,
    pub gyro_bias_std_dph: f64,
    /// Gauss-Markov correlation time; absent means a random walk (then the `_rw_` key is needed).
    pub gyro_bias_corr_time_s: Option<f64>,
    pub gyro_bias_rw_dph_per_sqrt_h: Option<f64>,
    pub accel_bias_std_mgal: Option<f64>,
    pub accel_bias_std_mps2: Option<f64>,
    pub accel_bias_corr_time_s: Option<f64>,
    pub accel_bias_rw_mps2_per_sqrt_h: Option<f64>,
    /// Turn-on bias uncertainty (initial std) when it exceeds the in-run drift.
    pub gyro_bias_initial_std_dph: Option<f64>,
    pub accel_bias_initial_std_mps2: Option<f64>,
    /// Sensor full-scale ranges, for saturation detection.
    pub gyro_range_dps: Option<f64>,
    pub accel_range_mps2: Option<f64>,
    /// Scale-factor states (21-state filter) when both stds are given.
    pub gyro_scale_std_ppm: Option<f64>,
    pub gyro_scale_corr_time_s: Option<f64>,
    pub accel_scale_std_ppm: Option<f64>,
    pub accel_scale_corr_time_s: Option<f64>,
    /// Nominal sample rate, used only to sanity-check the data.
    pub rate_hz: Option<f64>,
    /// Rotation from the sensor frame to the body frame, ZYX Euler (roll, pitch, yaw).
    pub mounting_rpy_deg: Option<[f64; 3]>,
    /// Deterministic sensor errors, from `navfuse imu-cal`.
    pub calibration: Option<ImuCalibrationSection>,
}

/// `[imu.calibration]`: what `navfuse imu-cal` measured, applied to every raw sample before
/// the mounting rotation (navfuse-core's model: `raw = M true + bias`, `M = I +
/// diag(scale) + misalignment`). Every key defaults to no error.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImuCalibrationSection {
    pub accel_bias_mps2: Option<[f64; 3]>,
    pub accel_scale_ppm: Option<[f64; 3]>,
    /// Off-diagonal cross-axis terms (row: sensor axis, column: body axis), diagonal 0.
    pub accel_misalignment_deg: Option<[[f64; 3]; 3]>,
    pub gyro_bias_dph: Option<[f64; 3]>,
    pub gyro_scale_ppm: Option<[f64; 3]>,
    pub gyro_misalignment_deg: Option<[[f64; 3]; 3]>,
}

/// `[imu]` as written: the noise keys are required unless the table holds nothing but
/// `[imu.calibration]` (the snippet `navfuse imu-cal` writes, checked on its own).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ImuSectionRaw {
    pub gyro_arw_deg_per_sqrt_h: Option<f64>,
    pub accel_vrw_mps_per_sqrt_h: Option<f64>,
    pub gyro_bias_std_dph: Option<f64>,
    /// Gauss-Markov correlation time; absent means a random walk (then the `_rw_` key is needed).
    pub gyro_bias_corr_time_s: Option<f64>,
    pub gyro_bias_rw_dph_per_sqrt_h: Option<f64>,
    pub accel_bias_std_mgal: Option<f64>,
    pub accel_bias_std_mps2: Option<f64>,
    pub accel_bias_corr_time_s: Option<f64>,
    pub accel_bias_rw_mps2_per_sqrt_h: Option<f64>,
    /// Turn-on bias uncertainty (initial std) when it exceeds the in-run drift.
    pub gyro_bias_initial_std_dph: Option<f64>,
    pub accel_bias_initial_std_mps2: Option<f64>,
    /// Sensor full-scale ranges, for saturation detection.
    pub gyro_range_dps: Option<f64>,
    pub accel_range_mps2: Option<f64>,
    /// Scale-factor states (21-state filter) when both stds are given.
    pub gyro_scale_std_ppm: Option<f64>,
    pub gyro_scale_corr_time_s: Option<f64>,
    pub accel_scale_std_ppm: Option<f64>,
    pub accel_scale_corr_time_s: Option<f64>,
    /// Nominal sample rate, used only to sanity-check the data.
    pub rate_hz: Option<f64>,
    /// Rotation from the sensor frame to the body frame, ZYX Euler (roll, pitch, yaw).
    pub mounting_rpy_deg: Option<[f64; 3]>,
    calibration: Option<ImuCalibrationSection>,
}

impl TryFrom<ImuSectionRaw> for ImuSection {
    type Error = String;

    fn try_from(r: ImuSectionRaw) -> Result<Self, String> {
        let only_calibration = r.gyro_arw_deg_per_sqrt_h.is_none()
            && r.accel_vrw_mps_per_sqrt_h.is_none()
            && r.gyro_bias_std_dph.is_none()
            && r.gyro_bias_corr_time_s.is_none()
            && r.gyro_bias_rw_dph_per_sqrt_h.is_none()
            && r.accel_bias_std_mgal.is_none()
            && r.accel_bias_std_mps2.is_none()
            && r.accel_bias_corr_time_s.is_none()
            && r.accel_bias_rw_mps2_per_sqrt_h.is_none()
            && r.gyro_bias_initial_std_dph.is_none()
            && r.accel_bias_initial_std_mps2.is_none()
            && r.gyro_range_dps.is_none()
            && r.accel_range_mps2.is_none()
            && r.gyro_scale_std_ppm.is_none()
            && r.gyro_scale_corr_time_s.is_none()
            && r.accel_scale_std_ppm.is_none()
            && r.accel_scale_corr_time_s.is_none()
            && r.rate_hz.is_none()
            && r.mounting_rpy_deg.is_none();
        if only_calibration {
            return Ok(ImuSection {
                calibration: r.calibration,
                ..ImuSection::default()
            });
        }
        let need = |v: Option<f64>, key: &str| v.ok_or_else(|| format!("missing field `{key}`"));
        Ok(ImuSection {
            gyro_arw_deg_per_sqrt_h: need(r.gyro_arw_deg_per_sqrt_h, "gyro_arw_deg_per_sqrt_h")?,
            accel_vrw_mps_per_sqrt_h: need(r.accel_vrw_mps_per_sqrt_h, "accel_vrw_mps_per_sqrt_h")?,
            gyro_bias_std_dph: need(r.gyro_bias_std_dph, "gyro_bias_std_dph")?,
            gyro_bias_corr_time_s: r.gyro_bias_corr_time_s,
            gyro_bias_rw_dph_per_sqrt_h: r.gyro_bias_rw_dph_per_sqrt_h,
            accel_bias_std_mgal: r.accel_bias_std_mgal,
            accel_bias_std_mps2: r.accel_bias_std_mps2,
            accel_bias_corr_time_s: r.accel_bias_corr_time_s,
            accel_bias_rw_mps2_per_sqrt_h: r.accel_bias_rw_mps2_per_sqrt_h,
            gyro_bias_initial_std_dph: r.gyro_bias_initial_std_dph,
            accel_bias_initial_std_mps2: r.accel_bias_initial_std_mps2,
            gyro_range_dps: r.gyro_range_dps,
            accel_range_mps2: r.accel_range_mps2,
            gyro_scale_std_ppm: r.gyro_scale_std_ppm,
            gyro_scale_corr_time_s: r.gyro_scale_corr_time_s,
            accel_scale_std_ppm: r.accel_scale_std_ppm,
            accel_scale_corr_time_s: r.accel_scale_corr_time_s,
            rate_hz: r.rate_hz,
            mounting_rpy_deg: r.mounting_rpy_deg,
            calibration: r.calibration,
        })
    }
}

impl Default for ImuSection {
    /// A consumer MEMS unit, for when a config gives no `[imu]` section.
    fn default() -> Self {
        ImuSection {
            gyro_arw_deg_per_sqrt_h: 0.3,
            accel_vrw_mps_per_sqrt_h: 0.1,
            gyro_bias_std_dph: 10.0,
            gyro_bias_corr_time_s: Some(100.0),
            gyro_bias_rw_dph_per_sqrt_h: None,
            accel_bias_std_mgal: None,
            accel_bias_std_mps2: Some(0.05),
            accel_bias_corr_time_s: Some(100.0),
            accel_bias_rw_mps2_per_sqrt_h: None,
            gyro_bias_initial_std_dph: None,
            accel_bias_initial_std_mps2: None,
            gyro_range_dps: None,
            accel_range_mps2: None,
            gyro_scale_std_ppm: None,
            gyro_scale_corr_time_s: None,
            accel_scale_std_ppm: None,
            accel_scale_corr_time_s: None,
            rate_hz: None,
            mounting_rpy_deg: None,
            calibration: None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// Time the state applies at; the replay starts here unless `--start` says otherwise.
    pub time_s: Option<f64>,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    #[serde(default)]
    pub vel_ned_mps: [f64; 3],
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub yaw_deg: f64,
    pub pos_std_m: Option<[f64; 3]>,
    pub vel_std_mps: Option<[f64; 3]>,
    pub att_std_deg: Option<[f64; 3]>,
    pub gyro_bias_dph: Option<[f64; 3]>,
    pub accel_bias_mps2: Option<[f64; 3]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssSection {
    /// IMU -> antenna, body FRD.
    pub lever_arm_m: Option<[f64; 3]>,
    /// Fallback std when an epoch has none (N, E, D).
    pub pos_std_m: Option<[f64; 3]>,
    pub vel_std_mps: Option<[f64; 3]>,
    pub use_velocity: Option<bool>,
    /// Chi-square gate probability for innovations, (0.5, 1).
    pub gate_probability: Option<f64>,
    /// Receiver latency: fixes are valid this long before their timestamp.
    pub delay_s: Option<f64>,
    pub min_fix_type: Option<u8>,
    pub min_sats: Option<u8>,
    pub max_hdop: Option<f64>,
    pub max_pos_std_m: Option<f64>,
    /// Reset to GNSS after this long with every fix rejected.
    pub reset_after_s: Option<f64>,
    /// `[gnss.heading]`: the dual-antenna heading.
    #[serde(default)]
    pub heading: HeadingSection,
}

/// `[gnss.heading]`: a dual-antenna (moving-base) receiver's heading. Used wherever an epoch
/// carries one unless `enabled = false`; data without a heading is unaffected.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingSection {
    pub enabled: Option<bool>,
    /// The baseline (first antenna to second) turned this far right of the body's forward
    /// axis, level in the body. 0 when neither this nor the antenna positions are given.
    pub baseline_yaw_deg: Option<f64>,
    /// The two antenna positions in the body frame FRD (m): the heading is that of the vector
    /// from `antenna1_m` (u-blox: the moving base) to `antenna2_m` (the rover).
    pub antenna1_m: Option<[f64; 3]>,
    pub antenna2_m: Option<[f64; 3]>,
    /// Std used when an epoch's heading carries none.
    pub heading_std_deg: Option<f64>,
    /// Chi-square gate probability of the heading innovations, (0, 1); the GNSS one when
    /// absent.
    pub gate_probability: Option<f64>,
}

/// Everything the replay needs from a config, in SI.
#[derive(Clone, Debug)]
pub struct Plan {
    pub nav: NavigatorParams,
    pub align: AlignParams,
    /// Sensor -> body rotation applied to every IMU sample.
    pub mounting: Option<UnitQuaternion<f64>>,
    /// `[imu.calibration]`, applied to every raw IMU sample before the mounting.
    pub imu_calibration: Option<ImuCalibration>,
    pub initial: Option<(Option<f64>, Initial)>,
    pub imu_rate_hz: Option<f64>,
}

impl Plan {
    /// The one raw-sample-to-body conversion (calibration, then mounting) that replay, log
    /// replay and live apply to every sample.
    pub fn imu_edge(&self) -> ImuEdge {
        ImuEdge {
            calibration: self.imu_calibration,
            q_bs: self.mounting,
        }
    }
}

/// Load, parse and validate a config file.
pub fn load(path: &Path) -> Result<Plan, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
        path: path.display().to_string(),
        source: e,
    })?;
    parse(&text, &path.display().to_string())
}

/// Parse and validate config text; `path` is used in messages.
pub fn parse(text: &str, path: &str) -> Result<Plan, ConfigError> {
    let file: ConfigFile = toml::from_str(text).map_err(|e| ConfigError::Syntax {
        path: path.to_string(),
        msg: e.to_string().trim_end().to_string(),
    })?;
    Validator {
        text,
        path,
        section: std::cell::Cell::new(""),
    }
    .plan(&file)
}

/// A key given from outside the file, e.g. by the vehicle's own parameters in a log.
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    pub section: String,
    pub key: String,
    pub value: LayerValue,
    /// Where it came from, e.g. `EKF2_GPS_DELAY = 110 ms`.
    pub from: String,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LayerValue {
    Scalar(f64),
    Vec3([f64; 3]),
}

/// Which value a layered key took, and from where.
#[derive(Clone, Debug, PartialEq)]
pub struct Origin {
    /// `section.key`.
    pub key: String,
    pub from: String,
}

/// Keys that set the same value as `section.key` in other units (a section may give only
/// one of them), so a layered value replaces, or yields to, any of them.
fn other_spellings(section: &str, key: &str) -> &'static [&'static str] {
    match (section, key) {
        ("imu", "accel_bias_std_mps2") => &["accel_bias_std_mgal"],
        ("imu", "accel_bias_std_mgal") => &["accel_bias_std_mps2"],
        _ => &[],
    }
}

/// `text` merged with `layer`: where the file sets a key and `file_wins`, the file's value
/// stays; otherwise the layer's value is written in (with a comment naming where it came
/// from). The file's own comments, order and layout are kept (toml_edit), so the result is
/// a config a user can read and edit. Also returns, per layered key, the value's origin.
pub fn layered_text(
    text: &str,
    path: &str,
    layer: &[Layer],
    file_wins: bool,
) -> Result<(String, Vec<Origin>), ConfigError> {
    let mut doc: toml_edit::DocumentMut =
        text.parse()
            .map_err(|e: toml_edit::TomlError| ConfigError::Syntax {
                path: path.to_string(),
                msg: e.to_string().trim_end().to_string(),
            })?;
    let mut origins = Vec::new();
    for l in layer {
        let key = format!("{}.{}", l.section, l.key);
        let section = doc
            .entry(&l.section)
            .or_insert_with(toml_edit::table)
            .as_table_like_mut()
            .ok_or_else(|| ConfigError::Syntax {
                path: path.to_string(),
                msg: format!("`{}` is not a section", l.section),
            })?;
        let spellings = other_spellings(&l.section, &l.key);
        let in_file = |s: &dyn toml_edit::TableLike| {
            s.contains_key(&l.key) || spellings.iter().any(|k| s.contains_key(k))
        };
        if file_wins && in_file(&*section) {
            origins.push(Origin {
                key,
                from: path.to_string(),
            });
            continue;
        }
        let mut value = match l.value {
            LayerValue::Scalar(x) => toml_edit::Value::from(x),
            LayerValue::Vec3(v) => toml_edit::Value::Array(v.iter().copied().collect()),
        };
        value.decor_mut().set_suffix(format!("  # from {}", l.from));
        for k in spellings {
            section.remove(k);
        }
        section.insert(&l.key, toml_edit::Item::Value(value));
        origins.push(Origin {
            key,
            from: l.from.clone(),
        });
    }
    Ok((doc.to_string(), origins))
}

/// [`parse`] of `text` with `layer` merged in as [`layered_text`] does. The file is checked
/// on its own first, so that its errors name its own lines.
pub fn parse_layered(
    text: &str,
    path: &str,
    layer: &[Layer],
    file_wins: bool,
) -> Result<(Plan, Vec<Origin>), ConfigError> {
    let plan = parse(text, path)?;
    if layer.is_empty() {
        return Ok((plan, Vec::new()));
    }
    let (merged, origins) = layered_text(text, path, layer, file_wins)?;
    let plan = parse(&merged, &format!("{path} with the log's parameters"))?;
    Ok((plan, origins))
}

struct Validator<'a> {
    text: &'a str,
    path: &'a str,
    /// The section being validated: several sections share key names (`lever_arm_m`,
    /// `mounting_rpy_deg`, `pos_std_m`), so a message names the line inside this one.
    section: std::cell::Cell<&'static str>,
}

impl Validator<'_> {
    /// Line (1-based) where `key` is assigned, for messages.
    fn line_of(&self, key: &str) -> usize {
        self.text
            .lines()
            .position(|l| {
                let l = l.trim_start();
                l.starts_with(key) && l[key.len()..].trim_start().starts_with('=')
            })
            .map_or(0, |i| i + 1)
    }

    /// From here on, messages are about keys of `[section]`.
    fn enter(&self, section: &'static str) {
        self.section.set(section);
    }

    fn invalid(&self, key: &str, value: impl std::fmt::Debug, msg: &str) -> ConfigError {
        let line = match self.section.get() {
            "" => self.line_of(key),
            s => match self.line_in(s, key) {
                0 => self.line_of(key),
                l => l,
            },
        };
        ConfigError::Invalid {
            path: self.path.to_string(),
            line,
            key: key.to_string(),
            value: format!("{value:?}"),
            msg: msg.to_string(),
        }
    }

    /// Line (1-based) where `key` is assigned inside `[section]`, for messages about keys
    /// that several sections share.
    fn line_in(&self, section: &str, key: &str) -> usize {
        let header = format!("[{section}]");
        let mut inside = false;
        for (i, l) in self.text.lines().enumerate() {
            let l = l.trim_start();
            if l.starts_with('[') {
                inside = l.trim_end().starts_with(&header);
            } else if inside && l.starts_with(key) && l[key.len()..].trim_start().starts_with('=') {
                return i + 1;
            }
        }
        0
    }

    /// A source's gate probability: inside (0, 1), else the GNSS gate's.
    fn gate_probability(
        &self,
        section: &str,
        v: Option<f64>,
        gnss: f64,
    ) -> Result<f64, ConfigError> {
        match v {
            None => Ok(gnss),
            Some(p) if p.is_finite() && p > 0.0 && p < 1.0 => Ok(p),
            Some(p) => Err(ConfigError::Invalid {
                path: self.path.to_string(),
                line: self.line_in(section, "gate_probability"),
                key: format!("{section}.gate_probability"),
                value: format!("{p:?}"),
                msg: "accepted range is (0, 1)".to_string(),
            }),
        }
    }

    /// A finite value inside `[lo, hi]`.
    fn range(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ConfigError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(v)
        } else {
            Err(self.invalid(key, v, &format!("accepted range is [{lo}, {hi}]")))
        }
    }

    fn positive(&self, key: &str, v: f64, hi: f64) -> Result<f64, ConfigError> {
        if v.is_finite() && v > 0.0 && v <= hi {
            Ok(v)
        } else {
            Err(self.invalid(key, v, &format!("accepted range is (0, {hi}]")))
        }
    }

    fn vec3(&self, key: &str, v: [f64; 3], lo: f64, hi: f64) -> Result<Vector3<f64>, ConfigError> {
        for x in v {
            if !(x.is_finite() && x >= lo && x <= hi) {
                return Err(self.invalid(key, v, &format!("each element must be in [{lo}, {hi}]")));
            }
        }
        Ok(Vector3::from(v))
    }

    /// A drift model from its std, optional correlation time and optional random-walk density.
    #[allow(clippy::too_many_arguments)]
    fn drift(
        &self,
        std_key: &str,
        std: f64,
        tau_key: &str,
        tau: Option<f64>,
        rw_key: &str,
        rw: Option<f64>,
        rw_scale: f64,
    ) -> Result<Drift, ConfigError> {
        match (tau, rw) {
            (Some(_), Some(v)) => Err(self.invalid(rw_key, v, &format!("give either `{tau_key}` (Gauss-Markov) or `{rw_key}` (random walk), not both"))),
            (Some(t), None) => Ok(Drift::GaussMarkov { std, tau_s: self.positive(tau_key, t, 1e9)? }),
            (None, Some(v)) => Ok(Drift::RandomWalk { density: self.range(rw_key, v, 0.0, 1e6)? * rw_scale, std }),
            (None, None) => Err(ConfigError::Missing {
                path: self.path.to_string(),
                msg: format!("`{std_key}` needs `{tau_key}` (Gauss-Markov correlation time, s) or `{rw_key}` (random walk)"),
            }),
        }
    }

    fn plan(&self, f: &ConfigFile) -> Result<Plan, ConfigError> {
        let i = &f.imu;
        self.enter("imu");
        let arw = self.range(
            "gyro_arw_deg_per_sqrt_h",
            i.gyro_arw_deg_per_sqrt_h,
            0.0,
            100.0,
        )? * DEG_PER_SQRT_H;
        let vrw = self.range(
            "accel_vrw_mps_per_sqrt_h",
            i.accel_vrw_mps_per_sqrt_h,
            0.0,
            100.0,
        )? * MPS_PER_SQRT_H;
        let bg_std = self.range("gyro_bias_std_dph", i.gyro_bias_std_dph, 0.0, 1e5)? * DEG_PER_H;
        let gyro_bias = self.drift(
            "gyro_bias_std_dph",
            bg_std,
            "gyro_bias_corr_time_s",
            i.gyro_bias_corr_time_s,
            "gyro_bias_rw_dph_per_sqrt_h",
            i.gyro_bias_rw_dph_per_sqrt_h,
            DEG_PER_H / 60.0,
        )?;
        let ba_std = match (i.accel_bias_std_mgal, i.accel_bias_std_mps2) {
            (Some(m), None) => self.range("accel_bias_std_mgal", m, 0.0, 1e6)? * MGAL,
            (None, Some(v)) => self.range("accel_bias_std_mps2", v, 0.0, 10.0)?,
            (Some(m), Some(_)) => {
                return Err(self.invalid(
                    "accel_bias_std_mgal",
                    m,
                    "give either `accel_bias_std_mgal` or `accel_bias_std_mps2`, not both",
                ))
            }
            (None, None) => {
                return Err(ConfigError::Missing {
                    path: self.path.to_string(),
                    msg: "[imu] needs `accel_bias_std_mgal` or `accel_bias_std_mps2`".into(),
                })
            }
        };
        let accel_bias = self.drift(
            "accel_bias_std_mps2",
            ba_std,
            "accel_bias_corr_time_s",
            i.accel_bias_corr_time_s,
            "accel_bias_rw_mps2_per_sqrt_h",
            i.accel_bias_rw_mps2_per_sqrt_h,
            1.0 / 60.0,
        )?;
        let scale = |std_key: &str,
                     std: Option<f64>,
                     tau_key: &str,
                     tau: Option<f64>|
         -> Result<Option<Drift>, ConfigError> {
            let Some(s) = std else { return Ok(None) };
            let s = self.range(std_key, s, 0.0, 1e5)? * PPM;
            let tau = self.positive(tau_key, tau.unwrap_or(1e9), 1e12)?;
            Ok(Some(Drift::GaussMarkov { std: s, tau_s: tau }))
        };
        let gyro_scale = scale(
            "gyro_scale_std_ppm",
            i.gyro_scale_std_ppm,
            "gyro_scale_corr_time_s",
            i.gyro_scale_corr_time_s,
        )?;
        let accel_scale = scale(
            "accel_scale_std_ppm",
            i.accel_scale_std_ppm,
            "accel_scale_corr_time_s",
            i.accel_scale_corr_time_s,
        )?;
        // The 21-state filter carries both scale blocks; one given alone gets a zero-std twin.
        let (gyro_scale, accel_scale) = match (gyro_scale, accel_scale) {
            (Some(g), None) => (
                Some(g),
                Some(Drift::GaussMarkov {
                    std: 0.0,
                    tau_s: 1e9,
                }),
            ),
            (None, Some(a)) => (
                Some(Drift::GaussMarkov {
                    std: 0.0,
                    tau_s: 1e9,
                }),
                Some(a),
            ),
            other => other,
        };
        let imu_rate_hz = i
            .rate_hz
            .map(|r| self.positive("rate_hz", r, 100_000.0))
            .transpose()?;
        let mounting = i
            .mounting_rpy_deg
            .map(|v| self.vec3("mounting_rpy_deg", v, -360.0, 360.0))
            .transpose()?
            .map(|v| quat_from_euler(v.x * DEG, v.y * DEG, v.z * DEG));
        let imu_calibration = i
            .calibration
            .as_ref()
            .map(|c| self.imu_calibration(c))
            .transpose()?;

        let initial = f.initial.as_ref().map(|s| self.initial(s)).transpose()?;

        let g = &f.gnss;
        self.enter("gnss");
        let mut gnss = GnssParams::default();
        if let Some(l) = g.lever_arm_m {
            gnss.lever_arm_b = self.vec3("lever_arm_m", l, -100.0, 100.0)?;
        }
        if let Some(s) = g.pos_std_m {
            gnss.pos_std_m = self.vec3("pos_std_m", s, 1e-4, 1e4)?;
        }
        if let Some(s) = g.vel_std_mps {
            gnss.vel_std_mps = self.vec3("vel_std_mps", s, 1e-4, 1e3)?;
        }
        if let Some(u) = g.use_velocity {
            gnss.use_velocity = u;
        }
        if let Some(p) = g.gate_probability {
            if !(p > 0.5 && p < 1.0) {
                return Err(self.invalid("gate_probability", p, "accepted range is (0.5, 1)"));
            }
            gnss.gate_probability = p;
        }
        if let Some(d) = g.delay_s {
            gnss.delay_s = self.range("delay_s", d, 0.0, 2.0)?;
        }
        let mut quality = QualityParams::default();
        if let Some(v) = g.min_fix_type {
            quality.min_fix_type = v;
        }
        if let Some(v) = g.min_sats {
            quality.min_sats = v;
        }
        if let Some(v) = g.max_hdop {
            quality.max_hdop = self.positive("max_hdop", v, 100.0)?;
        }
        if let Some(v) = g.max_pos_std_m {
            quality.max_pos_std_m = self.positive("max_pos_std_m", v, 1e6)?;
        }
        let mut faults = FaultParams::default();
        if let Some(v) = g.reset_after_s {
            faults.reset_after_s = self.positive("reset_after_s", v, 1e6)?;
        }
        faults.gyro_range_radps = i
            .gyro_range_dps
            .map(|v| self.positive("gyro_range_dps", v, 1e5))
            .transpose()?
            .map(|v| v * DEG);
        faults.accel_range_mps2 = i
            .accel_range_mps2
            .map(|v| self.positive("accel_range_mps2", v, 1e5))
            .transpose()?;

        let z = &f.zupt;
        self.enter("zupt");
        let mut zupt = ZuptParams::default();
        if let Some(v) = z.enabled {
            zupt.enabled = v;
        }
        if let Some(v) = z.window_s {
            zupt.window_s = self.positive("window_s", v, 60.0)?;
        }
        if let Some(v) = z.accel_std_mps2 {
            zupt.accel_std_mps2 = self.positive("accel_std_mps2", v, 10.0)?;
        }
        if let Some(v) = z.gyro_rate_dps {
            zupt.gyro_rate_radps = self.positive("gyro_rate_dps", v, 100.0)? * DEG;
        }
        if let Some(v) = z.max_speed_mps {
            zupt.max_speed_mps = self.positive("max_speed_mps", v, 10.0)?;
        }
        if let Some(v) = z.vel_std_mps {
            zupt.vel_std_mps = self.positive("vel_std_mps", v, 10.0)?;
        }
        if let Some(v) = z.rate_std_dph {
            zupt.rate_std_radps = self.range("rate_std_dph", v, 0.0, 3600.0)? * DEG_PER_H;
        }
        zupt.gate_probability =
            self.gate_probability("zupt", z.gate_probability, gnss.gate_probability)?;

        let a = &f.align;
        self.enter("align");
        let mut align = AlignParams::default();
        if let Some(v) = a.min_static_s {
            align.min_static_s = self.positive("min_static_s", v, 3600.0)?;
        }
        if let Some(v) = a.gyrocompass_max_yaw_std_deg {
            align.gyrocompass_max_yaw_std_rad =
                self.range("gyrocompass_max_yaw_std_deg", v, 0.0, 180.0)? * DEG;
        }
        if let Some(v) = a.yaw_hypotheses {
            if !(1..=72).contains(&v) {
                return Err(self.invalid("yaw_hypotheses", v, "accepted range is [1, 72]"));
            }
            align.hypotheses = v;
        }
        if let Some(v) = a.max_bank_s {
            align.max_bank_s = self.positive("max_bank_s", v, 1e5)?;
        }

        let gyro_bias_initial_std = i
            .gyro_bias_initial_std_dph
            .map(|v| self.range("gyro_bias_initial_std_dph", v, 0.0, 1e5))
            .transpose()?
            .map(|v| v * DEG_PER_H);
        let accel_bias_initial_std = i
            .accel_bias_initial_std_mps2
            .map(|v| self.range("accel_bias_initial_std_mps2", v, 0.0, 10.0))
            .transpose()?;
        let imu = ImuNoise {
            gyro_arw: arw,
            accel_vrw: vrw,
            gyro_bias,
            accel_bias,
            gyro_bias_initial_std,
            accel_bias_initial_std,
            gyro_scale,
            accel_scale,
        };
        let c = &f.nhc;
        self.enter("nhc");
        let mut nhc = NhcParams::default();
        if let Some(v) = c.enabled {
            nhc.enabled = v;
        }
        if let Some(v) = c.mounting_rpy_deg {
            let v = self.vec3("mounting_rpy_deg", v, -360.0, 360.0)?;
            nhc.q_vb = quat_from_euler(v.x * DEG, v.y * DEG, v.z * DEG);
        }
        if let Some(v) = c.lateral_std_mps {
            nhc.lateral_std_mps = self.positive("lateral_std_mps", v, 10.0)?;
        }
        if let Some(v) = c.vertical_std_mps {
            nhc.vertical_std_mps = self.positive("vertical_std_mps", v, 10.0)?;
        }
        if let Some(v) = c.min_speed_mps {
            nhc.min_speed_mps = self.range("min_speed_mps", v, 0.0, 100.0)?;
        }
        nhc.gate_probability =
            self.gate_probability("nhc", c.gate_probability, gnss.gate_probability)?;
        let heading = self.heading(&g.heading, gnss.gate_probability)?;
        let m = &f.mag;
        self.enter("mag");
        let mut mag = MagParams::default();
        if let Some(v) = m.enabled {
            mag.enabled = v;
        }
        if let Some(v) = m.declination_deg {
            mag.declination_rad = Some(self.range("declination_deg", v, -180.0, 180.0)? * DEG);
        }
        if let Some(v) = m.heading_std_deg {
            mag.heading_std_rad = self.positive("heading_std_deg", v, 180.0)? * DEG;
        }
        mag.gate_probability =
            self.gate_probability("mag", m.gate_probability, gnss.gate_probability)?;
        let o = &f.odometer;
        self.enter("odometer");
        let mut odo = OdoParams::default();
        if let Some(v) = o.enabled {
            odo.enabled = v;
        }
        if let Some(v) = o.lever_arm_m {
            odo.lever_arm_b = self.vec3("lever_arm_m", v, -100.0, 100.0)?;
        }
        if let Some(v) = o.speed_std_mps {
            odo.speed_std_mps = self.positive("speed_std_mps", v, 10.0)?;
        }
        if let Some(v) = o.scale {
            odo.scale = self.range("scale", v, -0.5, 0.5)?;
        }
        odo.gate_probability =
            self.gate_probability("odometer", o.gate_probability, gnss.gate_probability)?;
        let c = &f.calibration;
        self.enter("calibration");
        let flag = |on: Option<bool>, std: Option<f64>, key: &str, default: f64, hi: f64| {
            let std = std.map(|v| self.positive(key, v, hi)).transpose()?;
            Ok::<_, ConfigError>(on.unwrap_or(false).then(|| std.unwrap_or(default)))
        };
        let cal = CalibrationParams {
            lever_arm_std_m: flag(c.lever_arm, c.lever_arm_std_m, "lever_arm_std_m", 0.5, 10.0)?,
            time_offset_std_s: flag(
                c.time_offset,
                c.time_offset_std_s,
                "time_offset_std_s",
                0.1,
                2.0,
            )?,
            odo_scale_std: flag(c.odo_scale, c.odo_scale_std, "odo_scale_std", 0.05, 0.5)?,
            mag_heading_std_rad: flag(
                c.mag_heading,
                c.mag_heading_std_deg,
                "mag_heading_std_deg",
                10.0,
                180.0,
            )?
            .map(|d| d * DEG),
            baro_offset_rw: None,
        };
        let mut cal = cal;
        let b = &f.baro;
        self.enter("baro");
        let mut baro = BaroParams::default();
        if let Some(v) = b.enabled {
            baro.enabled = v;
        }
        if let Some(v) = b.std_m {
            baro.std_m = self.positive("std_m", v, 100.0)?;
        }
        if let Some(v) = b.offset_rw_m_per_sqrt_s {
            baro.offset_rw_mps = self.range("offset_rw_m_per_sqrt_s", v, 0.0, 10.0)?;
        }
        if let Some(v) = b.height_reference {
            baro.height_reference = v;
        }
        baro.gate_probability =
            self.gate_probability("baro", b.gate_probability, gnss.gate_probability)?;
        let mut gnss = gnss;
        if baro.enabled {
            // As the height reference the offset cannot be observed: hold it.
            cal.baro_offset_rw = Some(if baro.height_reference {
                0.0
            } else {
                baro.offset_rw_mps
            });
            gnss.use_height = !baro.height_reference;
        }
        Ok(Plan {
            nav: NavigatorParams {
                odo,
                baro,
                cal,
                nhc,
                mag,
                imu,
                gnss,
                heading,
                zupt,
                quality,
                faults,
                record_innovations: false,
            },
            align,
            mounting,
            imu_calibration,
            initial,
            imu_rate_hz,
        })
    }

    /// `[gnss.heading]`: the baseline's direction from its yaw or from the two antennas
    /// (one or the other), the fallback std and the gate.
    fn heading(&self, h: &HeadingSection, gnss_gate: f64) -> Result<HeadingParams, ConfigError> {
        self.enter("gnss.heading");
        let mut p = HeadingParams::default();
        if let Some(v) = h.enabled {
            p.enabled = v;
        }
        match (h.baseline_yaw_deg, h.antenna1_m, h.antenna2_m) {
            (Some(y), None, None) => {
                let a = self.range("baseline_yaw_deg", y, -360.0, 360.0)? * DEG;
                p.baseline_b = Vector3::new(a.cos(), a.sin(), 0.0);
            }
            (Some(y), _, _) => {
                return Err(self.invalid(
                    "baseline_yaw_deg",
                    y,
                    "give either `baseline_yaw_deg` or `antenna1_m` and `antenna2_m`, not both",
                ))
            }
            (None, Some(a1), Some(a2)) => {
                let a1 = self.vec3("antenna1_m", a1, -100.0, 100.0)?;
                let a2 = self.vec3("antenna2_m", a2, -100.0, 100.0)?;
                let b = a2 - a1;
                // The heading of a baseline within about 6 deg of the vertical means nothing.
                if b.norm() < 0.05 || b.x.hypot(b.y) < 0.1 * b.norm() {
                    return Err(self.invalid(
                        "antenna2_m",
                        [a2.x, a2.y, a2.z],
                        "the antennas must be at least 5 cm apart and the baseline between them not vertical",
                    ));
                }
                p.baseline_b = b.normalize();
            }
            (None, Some(a), None) | (None, None, Some(a)) => {
                let key = if h.antenna1_m.is_some() {
                    "antenna1_m"
                } else {
                    "antenna2_m"
                };
                return Err(self.invalid(key, a, "give both `antenna1_m` and `antenna2_m`"));
            }
            (None, None, None) => {}
        }
        if let Some(v) = h.heading_std_deg {
            p.std_rad = self.positive("heading_std_deg", v, 180.0)? * DEG;
        }
        p.gate_probability =
            self.gate_probability("gnss.heading", h.gate_probability, gnss_gate)?;
        Ok(p)
    }

    /// `[imu.calibration]` in SI, checked: biases and scale factors of a sensor that works
    /// (at most 10 m/s^2, 36,000 deg/h = 10 deg/s, 20%), misalignments small angles (at most
    /// 10 deg) with a zero diagonal. Within those bounds `M` is diagonally dominant, so it
    /// always has an inverse.
    fn imu_calibration(&self, c: &ImuCalibrationSection) -> Result<ImuCalibration, ConfigError> {
        self.enter("imu.calibration");
        let zero = [0.0; 3];
        let triad = |bias_key: &str,
                     bias: Option<[f64; 3]>,
                     bias_max: f64,
                     bias_unit: f64,
                     scale_key: &str,
                     scale: Option<[f64; 3]>,
                     mis_key: &str,
                     mis: Option<[[f64; 3]; 3]>|
         -> Result<TriadErrors, ConfigError> {
            let b = self.vec3(bias_key, bias.unwrap_or(zero), -bias_max, bias_max)? * bias_unit;
            let s = self.vec3(scale_key, scale.unwrap_or(zero), -200_000.0, 200_000.0)? * PPM;
            let mut m = nalgebra::Matrix3::zeros();
            for (r, row) in mis.unwrap_or([zero; 3]).iter().enumerate() {
                for (col, &v) in row.iter().enumerate() {
                    if r == col && v != 0.0 {
                        return Err(self.invalid(
                            mis_key,
                            v,
                            "the diagonal must be 0 (the scale factors are the diagonal)",
                        ));
                    }
                    m[(r, col)] = self.range(mis_key, v, -10.0, 10.0)? * DEG;
                }
            }
            Ok(TriadErrors::from_parts(b, s, m))
        };
        let accel = triad(
            "accel_bias_mps2",
            c.accel_bias_mps2,
            10.0,
            1.0,
            "accel_scale_ppm",
            c.accel_scale_ppm,
            "accel_misalignment_deg",
            c.accel_misalignment_deg,
        )?;
        let gyro = triad(
            "gyro_bias_dph",
            c.gyro_bias_dph,
            36_000.0,
            DEG_PER_H,
            "gyro_scale_ppm",
            c.gyro_scale_ppm,
            "gyro_misalignment_deg",
            c.gyro_misalignment_deg,
        )?;
        ImuCalibration::new(accel, gyro).ok_or_else(|| {
            self.invalid(
                "accel_misalignment_deg",
                "",
                "the sensor matrix has no inverse",
            )
        })
    }

    fn initial(&self, s: &InitialSection) -> Result<(Option<f64>, Initial), ConfigError> {
        self.enter("initial");
        let lat = self.range("lat_deg", s.lat_deg, -90.0, 90.0)? * DEG;
        let lon = self.range("lon_deg", s.lon_deg, -180.0, 360.0)? * DEG;
        let h = self.range("height_m", s.height_m, -12_000.0, 1e6)?;
        let v = self.vec3("vel_ned_mps", s.vel_ned_mps, -1e4, 1e4)?;
        let roll = self.range("roll_deg", s.roll_deg, -180.0, 180.0)? * DEG;
        let pitch = self.range("pitch_deg", s.pitch_deg, -90.0, 90.0)? * DEG;
        let yaw = self.range("yaw_deg", s.yaw_deg, -360.0, 360.0)? * DEG;
        let std3 = |key: &str,
                    v: Option<[f64; 3]>,
                    default: [f64; 3],
                    scale: f64|
         -> Result<Vector3<f64>, ConfigError> {
            Ok(self.vec3(key, v.unwrap_or(default), 0.0, 1e7)? * scale)
        };
        let t = s
            .time_s
            .map(|t| self.range("time_s", t, -1e12, 1e12))
            .transpose()?;
        Ok((
            t,
            Initial {
                nav: NavState {
                    lat_rad: lat,
                    lon_rad: navfuse_core::wgs84::wrap_pi(lon),
                    height_m: h,
                    v_n: v,
                    q_nb: quat_from_euler(roll, pitch, yaw),
                },
                gyro_bias: s.gyro_bias_dph.map_or(Ok(Vector3::zeros()), |b| {
                    self.vec3("gyro_bias_dph", b, -1e5, 1e5)
                        .map(|v| v * DEG_PER_H)
                })?,
                accel_bias: s.accel_bias_mps2.map_or(Ok(Vector3::zeros()), |b| {
                    self.vec3("accel_bias_mps2", b, -10.0, 10.0)
                })?,
                gyro_scale: Vector3::zeros(),
                accel_scale: Vector3::zeros(),
                pos_std_m: std3("pos_std_m", s.pos_std_m, [1.0, 1.0, 1.0], 1.0)?,
                vel_std_mps: std3("vel_std_mps", s.vel_std_mps, [0.1, 0.1, 0.1], 1.0)?,
                att_std_rad: std3("att_std_deg", s.att_std_deg, [1.0, 1.0, 5.0], DEG)?,
                gyro_bias_std: None,
                accel_bias_std: None,
                gyro_scale_std: None,
                accel_scale_std: None,
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = "[imu]\ngyro_arw_deg_per_sqrt_h = 0.1\naccel_vrw_mps_per_sqrt_h = 0.05\ngyro_bias_std_dph = 10\ngyro_bias_corr_time_s = 100\naccel_bias_std_mps2 = 0.01\naccel_bias_corr_time_s = 100\n";

    /// `[imu.calibration]` on its own (the snippet `navfuse imu-cal` writes) is a valid
    /// config with the default noise, in SI once loaded.
    #[test]
    fn imu_calibration_snippet_alone_is_accepted_in_si() {
        let text = "[imu.calibration]\naccel_bias_mps2 = [0.05, -0.05, 0.0]\naccel_scale_ppm = [10000.0, 0.0, -5000.0]\naccel_misalignment_deg = [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, -0.5, 0.0]]\ngyro_bias_dph = [1800.0, 0.0, 0.0]\n";
        let p = parse(text, "cal.toml").expect("snippet");
        let c = p.imu_calibration.expect("calibration");
        assert!((c.accel.bias - Vector3::new(0.05, -0.05, 0.0)).norm() < 1e-15);
        assert!((c.accel.matrix[(0, 0)] - 1.01).abs() < 1e-15);
        assert!((c.accel.matrix[(2, 2)] - 0.995).abs() < 1e-15);
        assert!((c.accel.matrix[(1, 0)] - 0.5 * DEG).abs() < 1e-15);
        assert!((c.gyro.bias.x - 0.5 * DEG).abs() < 1e-15);
        assert_eq!(c.gyro.matrix, nalgebra::Matrix3::identity());
        let default = parse("", "empty.toml").expect("empty");
        assert_eq!(p.nav.imu.gyro_arw, default.nav.imu.gyro_arw);
        assert!(default.imu_calibration.is_none());
        // With the noise keys it is the same calibration.
        let both = parse(&format!("{MIN}\n{text}"), "both.toml").expect("both");
        assert_eq!(both.imu_calibration, Some(c));
        assert_eq!(p.imu_edge().calibration, Some(c));
    }

    #[test]
    fn imu_calibration_errors_name_the_key_and_line() {
        let e = parse(
            "[imu.calibration]\naccel_bias = [0.0, 0.0, 0.0]\n",
            "c.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unknown field `accel_bias`"), "{e}");
        let e = parse(
            "[imu.calibration]\ngyro_misalignment_deg = [[0.1, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\n",
            "c.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("c.toml:2:") && e.contains("diagonal must be 0"),
            "{e}"
        );
        let e = parse(&format!("{MIN}[gnss]\npos_std_m = [1.0, 1.0, 1.0]\n[imu.calibration]\naccel_scale_ppm = [300000.0, 0.0, 0.0]\n"), "c.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("c.toml:11:") && e.contains("accel_scale_ppm"),
            "{e}"
        );
        let e = parse(
            "[imu.calibration]\ngyro_bias_dph = [1.0, nan, 0.0]\n",
            "c.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("gyro_bias_dph"), "{e}");
        // Any other [imu] key still needs the noise keys.
        let e = parse("[imu]\nrate_hz = 100\n[imu.calibration]\n", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing field `gyro_arw_deg_per_sqrt_h`"), "{e}");
    }

    #[test]
    fn a_key_several_sections_share_is_reported_at_its_own_line() {
        // `lever_arm_m` of the odometer comes first; the bad one is the GNSS antenna's.
        let text = "[odometer]\nlever_arm_m = [0.0, 0.0, 0.0]\n\n[gnss]\nlever_arm_m = [500.0, 0.0, 0.0]\n";
        let e = parse(text, "car.toml").unwrap_err().to_string();
        assert!(e.starts_with("car.toml:5:"), "{e}");
    }

    #[test]
    fn layers_fill_what_the_file_leaves_and_the_file_wins() {
        let text = "# my car\n[gnss]\ndelay_s = 0.05 # measured\n";
        let layer = [
            Layer {
                section: "gnss".into(),
                key: "delay_s".into(),
                value: LayerValue::Scalar(0.11),
                from: "EKF2_GPS_DELAY = 110 ms".into(),
            },
            Layer {
                section: "gnss".into(),
                key: "lever_arm_m".into(),
                value: LayerValue::Vec3([0.0, 0.3, 0.0]),
                from: "EKF2_GPS_POS_*".into(),
            },
        ];
        let (plan, origins) = parse_layered(text, "car.toml", &layer, true).unwrap();
        assert_eq!(plan.nav.gnss.delay_s, 0.05);
        assert_eq!(plan.nav.gnss.lever_arm_b, Vector3::new(0.0, 0.3, 0.0));
        assert_eq!(origins[0].from, "car.toml");
        assert_eq!(origins[1].from, "EKF2_GPS_POS_*");
        let (plan, _) = parse_layered(text, "car.toml", &layer, false).unwrap();
        assert_eq!(plan.nav.gnss.delay_s, 0.11);
        let (merged, _) = layered_text(text, "car.toml", &layer, false).unwrap();
        assert!(merged.contains("# my car") && merged.contains("# from EKF2_GPS_DELAY"));
        // The file's own errors name its own lines.
        let bad = "[gnss]\n\ndelay_s = 9.0\n";
        let e = parse_layered(bad, "bad.toml", &layer, true).unwrap_err();
        assert!(e.to_string().starts_with("bad.toml:3:"), "{e}");
    }

    /// A layered value given in other units than the file's spelling of the same setting
    /// (the log's `accel_bias_std_mps2` against a file's `accel_bias_std_mgal`) yields to
    /// the file when the file wins and replaces it otherwise: never both in one section.
    #[test]
    fn a_layer_and_the_file_never_give_one_setting_twice() {
        let text = MIN.replace("accel_bias_std_mps2", "accel_bias_std_mgal");
        assert!(
            text.contains("accel_bias_std_mgal"),
            "the fixture spells it in m/s^2"
        );
        let layer = [Layer {
            section: "imu".into(),
            key: "accel_bias_std_mps2".into(),
            value: LayerValue::Scalar(0.004),
            from: "EK3_ABIAS_P_NSE".into(),
        }];
        let (kept, origins) = parse_layered(&text, "m.toml", &layer, true).unwrap();
        assert_eq!(origins[0].from, "m.toml");
        let (replaced, _) = parse_layered(&text, "m.toml", &layer, false).unwrap();
        let std = |p: &Plan| match p.nav.imu.accel_bias {
            navfuse_filter::params::Drift::GaussMarkov { std, .. } => std,
            navfuse_filter::params::Drift::RandomWalk { std, .. } => std,
        };
        assert_eq!(std(&replaced), 0.004);
        // The file's 0.01 mGal (1e-7 m/s^2).
        assert!((std(&kept) - 1e-7).abs() < 1e-12, "{}", std(&kept));
    }

    #[test]
    fn minimal_config_parses_to_si() {
        let p = parse(MIN, "t.toml").unwrap();
        assert!((p.nav.imu.gyro_arw - 0.1 * DEG / 60.0).abs() < 1e-15);
        assert_eq!(p.nav.imu.state_count(), 15);
        assert!(p.initial.is_none());
    }

    #[test]
    fn gnss_heading_section_gives_the_baseline_in_the_body() {
        // Absent: on, forward baseline, the GNSS gate.
        let p = parse(MIN, "t.toml").expect("valid").nav.heading;
        assert!(p.enabled && p.baseline_b == Vector3::x());
        assert_eq!(p.gate_probability, GnssParams::default().gate_probability);
        let text = format!("{MIN}[gnss]\ngate_probability = 0.99\n[gnss.heading]\nbaseline_yaw_deg = 90\nheading_std_deg = 0.3\n");
        let p = parse(&text, "t.toml").expect("valid").nav.heading;
        assert!(
            (p.baseline_b - Vector3::y()).norm() < 1e-12,
            "{}",
            p.baseline_b
        );
        assert!((p.std_rad - 0.3 * DEG).abs() < 1e-15);
        assert_eq!(p.gate_probability, 0.99);
        let text = format!("{MIN}[gnss.heading]\nantenna1_m = [0.5, -0.5, -0.2]\nantenna2_m = [0.5, 0.5, -0.2]\ngate_probability = 0.999\nenabled = false\n");
        let p = parse(&text, "t.toml").expect("valid").nav.heading;
        assert!((p.baseline_b - Vector3::y()).norm() < 1e-12 && !p.enabled);
        assert_eq!(p.gate_probability, 0.999);
    }

    #[test]
    fn gnss_heading_errors_name_their_key_and_line() {
        // MIN has 7 lines; [gnss] is line 8, its key 9, [gnss.heading] 10.
        let cases = [
            ("baseline_yaw = 90\n", "baseline_yaw", 11),
            ("heading_std_deg = -1\n", "heading_std_deg", 11),
            ("enabled = true\nbaseline_yaw_deg = 10\nantenna1_m = [0, 0, 0]\nantenna2_m = [1, 0, 0]\n", "baseline_yaw_deg", 12),
            ("antenna1_m = [0, 0, 0]\n", "antenna1_m", 11),
            ("antenna1_m = [0, 0, 0]\nantenna2_m = [0, 0, -1]\n", "antenna2_m", 12),
            ("gate_probability = 1.5\n", "gnss.heading.gate_probability", 11),
        ];
        for (body, key, line) in cases {
            let text = format!("{MIN}[gnss]\ngate_probability = 0.99\n[gnss.heading]\n{body}");
            let e = parse(&text, "t.toml").expect_err("invalid").to_string();
            assert!(e.contains(key), "{body}: {e}");
            assert!(
                e.contains(&format!("t.toml:{line}:")) || e.contains(&format!("line {line}")),
                "{body}: {e}"
            );
        }
    }

    #[test]
    fn unknown_key_names_key_and_line() {
        let e = parse(&format!("{MIN}gyro_arv = 3\n"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("gyro_arv") && e.contains("line 8"), "{e}");
    }

    #[test]
    fn negative_std_names_key_line_and_range() {
        let text = MIN.replace("gyro_bias_std_dph = 10", "gyro_bias_std_dph = -1");
        let e = parse(&text, "t.toml").unwrap_err().to_string();
        assert!(
            e.contains("t.toml:4") && e.contains("gyro_bias_std_dph") && e.contains("range"),
            "{e}"
        );
    }

    #[test]
    fn wrong_type_is_a_syntax_error_with_line() {
        let text = MIN.replace("= 0.05", "= \"fast\"");
        let e = parse(&text, "t.toml").unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
    }

    #[test]
    fn gate_probabilities_default_to_the_gnss_one_and_are_checked() {
        let p = parse(&format!("{MIN}[gnss]\ngate_probability = 0.99\n"), "t.toml").unwrap();
        let n = &p.nav;
        for g in [
            n.zupt.gate_probability,
            n.nhc.gate_probability,
            n.odo.gate_probability,
            n.mag.gate_probability,
            n.baro.gate_probability,
        ] {
            assert_eq!(g, 0.99);
        }
        let text = format!("{MIN}[zupt]\ngate_probability = 0.999\n[nhc]\ngate_probability = 0.9\n[odometer]\ngate_probability = 0.95\n[mag]\ngate_probability = 0.5\n[baro]\ngate_probability = 0.99\n");
        let n = parse(&text, "t.toml").unwrap().nav;
        assert_eq!(
            [
                n.zupt.gate_probability,
                n.nhc.gate_probability,
                n.odo.gate_probability,
                n.mag.gate_probability,
                n.baro.gate_probability
            ],
            [0.999, 0.9, 0.95, 0.5, 0.99]
        );
        for bad in ["0", "1", "1.5", "-0.1", "nan"] {
            let text =
                format!("{MIN}[gnss]\ngate_probability = 0.99\n[nhc]\ngate_probability = {bad}\n");
            let e = parse(&text, "t.toml").unwrap_err().to_string();
            // MIN has 7 lines, then [gnss] (8), its key (9), [nhc] (10), the bad key (11).
            assert!(
                e.contains("t.toml:11")
                    && e.contains("nhc.gate_probability")
                    && e.contains("(0, 1)"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn bias_model_must_be_chosen() {
        let text = MIN.replace("gyro_bias_corr_time_s = 100\n", "");
        let e = parse(&text, "t.toml").unwrap_err().to_string();
        assert!(
            e.contains("gyro_bias_corr_time_s") && e.contains("gyro_bias_rw_dph_per_sqrt_h"),
            "{e}"
        );
    }
}

#[cfg(test)]
mod fuzz {
    use super::*;
    use proptest::prelude::*;

    const VALID: &str = include_str!("../../../configs/kfgins-leador-a15.toml");

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

        /// Mutated configs give an error or a plan, never a panic; an error names the file.
        #[test]
        fn mutated_configs_never_panic(flips in proptest::collection::vec((any::<usize>(), 32u8..127), 0..8), cut in any::<usize>()) {
            let mut b = VALID.as_bytes().to_vec();
            for &(i, v) in &flips {
                let n = b.len();
                b[i % n] = v;
            }
            b.truncate(cut % (b.len() + 1));
            let text = String::from_utf8_lossy(&b);
            if let Err(e) = parse(&text, "fuzz.toml") {
                prop_assert!(e.to_string().contains("fuzz.toml"));
            }
        }
    }
}
