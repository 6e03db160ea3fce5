//! The navfuse-config TOML that matches a simulation, built as a `toml_edit` document (keys
//! as navfuse-config's `ConfigFile`, comments as decor): its `[imu]` noise model is the
//! simulated grade's (white noise and bias drift, floored for an error-free unit), its
//! `[initial]` section the truth at the first IMU row with the grade's known constant bias as
//! the bias estimate (what a factory calibration would give), and its `[gnss]` fallbacks the
//! simulated receiver's std.

use crate::dataset::{DataSetError, DataSetOptions};
use crate::{BiasDrift, GnssConfig, SensorErrors, SimConfig, SimRun, TruthRow};
use nalgebra::Vector3;
use navfuse_core::units::{DEG, DEG_PER_H, DEG_PER_SQRT_H, MPS_PER_SQRT_H};
use toml_edit::{Array, DocumentMut, Item, Table};

/// Floors for an error-free IMU, so that the filter's covariance stays well conditioned.
const GYRO_ARW_FLOOR_DEG_PER_SQRT_H: f64 = 1e-3;
const ACCEL_VRW_FLOOR_MPS_PER_SQRT_H: f64 = 1e-3;
const GYRO_BIAS_FLOOR_DPH: f64 = 1e-3;
const ACCEL_BIAS_FLOOR_MPS2: f64 = 1e-6;
/// Correlation time written when the simulated bias does not drift (s).
const NO_DRIFT_CORR_TIME_S: f64 = 3600.0;
/// Turn-on bias uncertainty of a unit whose biases the config does not know.
const UNCALIBRATED_GYRO_BIAS_STD_DPH: f64 = 2000.0;
const UNCALIBRATED_ACCEL_BIAS_STD_MPS2: f64 = 0.1;
/// Initial std written into `[initial]`: position (without GNSS; with GNSS its std), velocity
/// and attitude (roll, pitch, yaw). The initial state itself is the truth.
const INITIAL_POS_STD_M: Vector3<f64> = Vector3::new(1.0, 1.0, 1.0);
const INITIAL_VEL_STD_MPS: Vector3<f64> = Vector3::new(0.1, 0.1, 0.1);
const INITIAL_ATT_STD_DEG: Vector3<f64> = Vector3::new(0.5, 0.5, 2.0);

/// A number as the config writes it: 12 significant digits (so that unit round trips read
/// `-7.0`, not `-6.999999999999999`), never `-0.0`.
pub fn config_float(x: f64) -> f64 {
    let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    rounded + 0.0
}

fn num(x: f64) -> Item {
    toml_edit::value(config_float(x))
}

fn num3(v: &Vector3<f64>) -> Item {
    toml_edit::value(Array::from_iter(v.iter().map(|x| config_float(*x))))
}

fn config_error(msg: String) -> DataSetError {
    DataSetError::Config(msg)
}

/// The one value of a per-axis parameter; the config format has one value per sensor triad.
fn isotropic(v: &Vector3<f64>, what: &str) -> Result<f64, DataSetError> {
    if v.x == v.y && v.y == v.z {
        Ok(v.x)
    } else {
        Err(config_error(format!(
            "{what} differs between axes ({v}); the config has one value per triad"
        )))
    }
}

/// Bias drift of one triad in SI.
enum DriftKeys {
    GaussMarkov { std: f64, tau_s: f64 },
    RandomWalk { density: f64 },
    None,
}

fn drift_keys(s: &SensorErrors, what: &str) -> Result<DriftKeys, DataSetError> {
    Ok(match &s.bias_drift {
        BiasDrift::GaussMarkov { std, tau_s } => DriftKeys::GaussMarkov {
            std: isotropic(std, what)?,
            tau_s: isotropic(tau_s, what)?,
        },
        BiasDrift::RandomWalk { density } => DriftKeys::RandomWalk {
            density: isotropic(density, what)?,
        },
        BiasDrift::None => DriftKeys::None,
    })
}

/// The TOML text of the config matching the run `run` of `cfg`, made from `o`.
pub fn config_toml(
    o: &DataSetOptions,
    cfg: &SimConfig,
    run: &SimRun,
) -> Result<String, DataSetError> {
    let e = &cfg.imu_errors;
    let uncalibrated = o.grade.is_uncalibrated();
    for (s, what) in [(&e.gyro, "gyro"), (&e.accel, "accel")] {
        if !uncalibrated
            && (s.bias_turn_on_std != Vector3::zeros()
                || s.scale_factor != Vector3::zeros()
                || s.scale_factor_std != Vector3::zeros())
        {
            return Err(config_error(format!(
                "{what}: random turn-on bias and scale-factor errors have no config mapping here"
            )));
        }
    }
    let Some(t0) = run.truth.first() else {
        return Err(config_error("the simulation produced no truth rows".into()));
    };
    let first_imu_t = run.imu.first().map_or(t0.t_s, |s| s.t_s - s.dt_s);
    if (first_imu_t - t0.t_s).abs() > 1e-9 {
        return Err(config_error(format!(
            "the first truth row ({} s) is not at the first IMU row ({first_imu_t} s)",
            t0.t_s
        )));
    }
    let mut doc = DocumentMut::new();
    let mut imu = imu_table(cfg, uncalibrated)?;
    imu.decor_mut()
        .set_prefix(header_comment(o, cfg, uncalibrated));
    doc.insert("imu", Item::Table(imu));
    let initial = initial_table(cfg, t0, first_imu_t, uncalibrated);
    doc.insert("initial", Item::Table(initial));
    if let Some(g) = &cfg.gnss {
        doc.insert("gnss", Item::Table(gnss_table(g)));
    }
    Ok(doc.to_string())
}

/// The comment that opens the config: the run it matches, and what it leaves out.
fn header_comment(o: &DataSetOptions, cfg: &SimConfig, uncalibrated: bool) -> String {
    let mut lines = vec![
        format!(
            "Sensor setup matching a navfuse-sim run (`navfuse simulate`): {} trajectory of {:?} s,",
            o.scenario.name(),
            config_float(cfg.scenario.duration_s)
        ),
        format!(
            "{:?} Hz {} IMU, seed {}.",
            config_float(cfg.imu_rate_hz),
            o.grade.name(),
            cfg.seed
        ),
    ];
    if uncalibrated {
        lines.push(
            "Noise only: the unit's biases, scale factors and misalignments are not in this file"
                .into(),
        );
        lines.push(
            "(add the [imu.calibration] of `navfuse imu-cal`, or imu_errors.toml for the truth)."
                .into(),
        );
    }
    if cfg.imu_errors.is_error_free() {
        lines.push(
            "The IMU has no errors: the noise values are floors that keep the filter well conditioned."
                .into(),
        );
    }
    let mut text: String = lines.iter().map(|l| format!("# {l}\n")).collect();
    text.push('\n');
    text
}

/// Put a comment line above `key` of `t`.
fn comment_key(t: &mut Table, key: &str, comment: &str) {
    if let Some(mut k) = t.key_mut(key) {
        k.leaf_decor_mut().set_prefix(format!("# {comment}\n"));
    }
}

/// `[imu]`: the noise densities and the bias drift of the simulated unit, floored if it has
/// no errors; with the rate.
fn imu_table(cfg: &SimConfig, uncalibrated: bool) -> Result<Table, DataSetError> {
    let e = &cfg.imu_errors;
    let error_free = e.is_error_free();
    let floor = |v: f64, f: f64| if error_free { v.max(f) } else { v };
    let mut t = Table::new();
    let arw = isotropic(&e.gyro.random_walk, "gyro random walk")? / DEG_PER_SQRT_H;
    let vrw = isotropic(&e.accel.random_walk, "accel random walk")? / MPS_PER_SQRT_H;
    t["gyro_arw_deg_per_sqrt_h"] = num(floor(arw, GYRO_ARW_FLOOR_DEG_PER_SQRT_H));
    t["accel_vrw_mps_per_sqrt_h"] = num(floor(vrw, ACCEL_VRW_FLOOR_MPS_PER_SQRT_H));
    match drift_keys(&e.gyro, "gyro bias drift")? {
        DriftKeys::GaussMarkov { std, tau_s } => {
            t["gyro_bias_std_dph"] = num(floor(std / DEG_PER_H, GYRO_BIAS_FLOOR_DPH));
            t["gyro_bias_corr_time_s"] = num(tau_s);
        }
        DriftKeys::RandomWalk { density } => {
            t["gyro_bias_std_dph"] = num(GYRO_BIAS_FLOOR_DPH);
            t["gyro_bias_rw_dph_per_sqrt_h"] = num(density / (DEG_PER_H / 60.0));
        }
        DriftKeys::None => {
            t["gyro_bias_std_dph"] = num(GYRO_BIAS_FLOOR_DPH);
            t["gyro_bias_corr_time_s"] = num(NO_DRIFT_CORR_TIME_S);
        }
    }
    match drift_keys(&e.accel, "accel bias drift")? {
        DriftKeys::GaussMarkov { std, tau_s } => {
            t["accel_bias_std_mps2"] = num(floor(std, ACCEL_BIAS_FLOOR_MPS2));
            t["accel_bias_corr_time_s"] = num(tau_s);
        }
        DriftKeys::RandomWalk { density } => {
            t["accel_bias_std_mps2"] = num(ACCEL_BIAS_FLOOR_MPS2);
            t["accel_bias_rw_mps2_per_sqrt_h"] = num(density * 60.0);
        }
        DriftKeys::None => {
            t["accel_bias_std_mps2"] = num(ACCEL_BIAS_FLOOR_MPS2);
            t["accel_bias_corr_time_s"] = num(NO_DRIFT_CORR_TIME_S);
        }
    }
    comment_key(
        &mut t,
        "gyro_bias_std_dph",
        "In-run bias drift; the constant part is known (the biases in [initial]).",
    );
    if uncalibrated {
        t["gyro_bias_initial_std_dph"] = num(UNCALIBRATED_GYRO_BIAS_STD_DPH);
        t["accel_bias_initial_std_mps2"] = num(UNCALIBRATED_ACCEL_BIAS_STD_MPS2);
    }
    t["rate_hz"] = num(cfg.imu_rate_hz);
    Ok(t)
}

/// `[initial]`: the truth at the first IMU row `t0` (at `first_imu_t`) and its uncertainty.
fn initial_table(cfg: &SimConfig, t0: &TruthRow, first_imu_t: f64, uncalibrated: bool) -> Table {
    let e = &cfg.imu_errors;
    let mut t = Table::new();
    t.decor_mut().set_prefix(
        "\n# Truth at the first IMU row; biases at the simulated known constant part.\n",
    );
    t["time_s"] = num(first_imu_t);
    t["lat_deg"] = num(t0.lat_rad / DEG);
    t["lon_deg"] = num(t0.lon_rad / DEG);
    t["height_m"] = num(t0.height_m);
    t["vel_ned_mps"] = num3(&t0.v_n);
    t["roll_deg"] = num(t0.roll_rad / DEG);
    t["pitch_deg"] = num(t0.pitch_rad / DEG);
    t["yaw_deg"] = num(t0.yaw_rad / DEG);
    let pos_std = cfg.gnss.as_ref().map_or(INITIAL_POS_STD_M, |g| g.pos_std_m);
    t["pos_std_m"] = num3(&pos_std);
    t["vel_std_mps"] = num3(&INITIAL_VEL_STD_MPS);
    t["att_std_deg"] = num3(&INITIAL_ATT_STD_DEG);
    if !uncalibrated {
        t["gyro_bias_dph"] = num3(&(e.gyro.bias / DEG_PER_H));
        t["accel_bias_mps2"] = num3(&e.accel.bias);
    }
    t
}

/// `[gnss]`: the lever arm and the fallback stds of the simulated receiver.
fn gnss_table(g: &GnssConfig) -> Table {
    let mut t = Table::new();
    t.decor_mut()
        .set_prefix("\n# Epochs carry their std in gnss.csv; these are the fallbacks.\n");
    t["lever_arm_m"] = num3(&g.lever_arm_b);
    t["pos_std_m"] = num3(&g.pos_std_m);
    if let Some(v) = &g.vel_std_mps {
        t["vel_std_mps"] = num3(v);
    }
    t["use_velocity"] = toml_edit::value(g.vel_std_mps.is_some());
    t
}
