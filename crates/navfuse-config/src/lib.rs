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

pub mod defaults;
pub mod describe;
mod error;
mod plan;

pub use describe::describe;
pub use error::{ConfigError, Position, Spans};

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
        use defaults::imu as d;
        ImuSection {
            gyro_arw_deg_per_sqrt_h: d::GYRO_ARW_DEG_PER_SQRT_H,
            accel_vrw_mps_per_sqrt_h: d::ACCEL_VRW_MPS_PER_SQRT_H,
            gyro_bias_std_dph: d::GYRO_BIAS_STD_DPH,
            gyro_bias_corr_time_s: Some(d::GYRO_BIAS_CORR_TIME_S),
            gyro_bias_rw_dph_per_sqrt_h: None,
            accel_bias_std_mgal: None,
            accel_bias_std_mps2: Some(d::ACCEL_BIAS_STD_MPS2),
            accel_bias_corr_time_s: Some(d::ACCEL_BIAS_CORR_TIME_S),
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
    let file: ConfigFile = toml::from_str(text)
        .map_err(|e| ConfigError::syntax(path, text, &e.to_string(), e.span()))?;
    plan::plan(&file, text, path)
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
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| {
        ConfigError::syntax(path, text, &e.to_string(), e.span())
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
                at: None,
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

    /// Issue 19: keys that several sections share (`lever_arm_m`, `pos_std_m`,
    /// `vel_std_mps`, `mounting_rpy_deg`, `gate_probability`), each set validly in every
    /// section that has it, then made bad in one section at a time: the error names that
    /// section's key at its own line and column (the parser's span), however the file spells
    /// its tables (spaced headers, dotted keys, inline tables, quoted keys).
    #[test]
    fn a_key_repeated_in_several_sections_is_reported_at_its_own_section() {
        let file = |bad: &str| {
            let v = |sec: &str, good: &str, badv: &str| {
                if sec == bad {
                    badv.to_string()
                } else {
                    good.to_string()
                }
            };
            format!(
                "{MIN}mounting_rpy_deg = {}\n\
                 [initial]\nlat_deg = 30\nlon_deg = 114\nheight_m = 20\nroll_deg = 0\n\
                 pitch_deg = 0\nyaw_deg = 0\npos_std_m = {}\nvel_std_mps = {}\n\
                 [ odometer ]  # spaced header\n  lever_arm_m = {}\ngate_probability = {}\n\
                 [zupt]\nvel_std_mps = {}\ngate_probability = {}\n\
                 [nhc]\n\"mounting_rpy_deg\" = {}\ngate_probability = {}\n\
                 [gnss]\nheading = {{ gate_probability = {} }}\npos_std_m = {}\n\
                 vel_std_mps = {}\n   lever_arm_m   =   {}\n\
                 [mag]\ngate_probability = {}\n",
                v("imu", "[0, 0, 90]", "[0, 0, 400]"),
                v("initial.pos", "[1, 1, 1]", "[1, -1, 1]"),
                v("initial.vel", "[0.1, 0.1, 0.1]", "[0.1, 0.1, 1e9]"),
                v("odometer.arm", "[0, 0, 0.3]", "[0, 0, 300]"),
                v("odometer.gate", "0.99", "1.5"),
                v("zupt.vel", "0.01", "-1"),
                v("zupt.gate", "0.99", "0"),
                v("nhc.mount", "[0, 0, 0]", "[0, 500, 0]"),
                v("nhc.gate", "0.99", "2"),
                v("heading.gate", "0.99", "7"),
                v("gnss.pos", "[2, 2, 4]", "[2, 2, 0]"),
                v("gnss.vel", "[0.1, 0.1, 0.2]", "[0.1, 0.1, 1e6]"),
                v("gnss.arm", "[0.1, 0, -1]", "[0.1, 0, -101]"),
                v("mag.gate", "0.99", "1"),
            )
        };
        parse(&file(""), "all.toml").expect("every section valid");
        // MIN has 7 lines: the rest counts on from line 8.
        let cases = [
            ("imu", "imu.mounting_rpy_deg", 8, 1),
            ("initial.pos", "initial.pos_std_m", 16, 1),
            ("initial.vel", "initial.vel_std_mps", 17, 1),
            ("odometer.arm", "odometer.lever_arm_m", 19, 3),
            ("odometer.gate", "odometer.gate_probability", 20, 1),
            ("zupt.vel", "zupt.vel_std_mps", 22, 1),
            ("zupt.gate", "zupt.gate_probability", 23, 1),
            ("nhc.mount", "nhc.mounting_rpy_deg", 25, 1),
            ("nhc.gate", "nhc.gate_probability", 26, 1),
            ("heading.gate", "gnss.heading.gate_probability", 28, 13),
            ("gnss.pos", "gnss.pos_std_m", 29, 1),
            ("gnss.vel", "gnss.vel_std_mps", 30, 1),
            ("gnss.arm", "gnss.lever_arm_m", 31, 4),
            ("mag.gate", "mag.gate_probability", 33, 1),
        ];
        for (bad, key, line, column) in cases {
            let text = file(bad);
            let e = parse(&text, "all.toml").expect_err(bad);
            assert_eq!(e.key(), Some(key), "{bad}: {e}");
            assert_eq!(e.position(), Some(Position { line, column }), "{bad}: {e}");
            let msg = e.to_string();
            assert!(
                msg.starts_with(&format!("all.toml:{line}: `{key}` = ")),
                "{bad}: {msg}"
            );
            // The line named is the one that sets the bad value.
            let at = text.lines().nth(line - 1).expect("a line");
            let last = key.rsplit('.').next().expect("a key");
            assert!(at.contains(last), "{bad}: line {line} is {at:?}");
        }
    }

    /// A key the file leaves out but needs is placed at its section's header.
    #[test]
    fn a_missing_key_is_placed_at_its_section() {
        let text = format!(
            "# a car\n\n{}",
            MIN.replace("gyro_bias_corr_time_s = 100\n", "")
        );
        let e = parse(&text, "t.toml").expect_err("no drift model");
        assert_eq!(e.key(), Some("imu.gyro_bias_std_dph"));
        assert!(
            e.to_string()
                .starts_with("t.toml:6: [imu] `gyro_bias_std_dph` needs"),
            "{e}"
        );
        let e = parse(
            "[imu]\ngyro_arw_deg_per_sqrt_h = 0.1\naccel_vrw_mps_per_sqrt_h = 0.05\ngyro_bias_std_dph = 1\ngyro_bias_corr_time_s = 100\n",
            "t.toml",
        )
        .expect_err("no accel bias");
        assert!(e.to_string().starts_with("t.toml:1: [imu] needs"), "{e}");
        // Syntax errors carry the parser's position too.
        let e = parse(&format!("{MIN}gyro_arv = 3\n"), "t.toml").expect_err("unknown key");
        assert_eq!(e.position(), Some(Position { line: 8, column: 1 }), "{e}");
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
