//! The sensor setup an autopilot's parameters describe, as values for navfuse's TOML keys.
//!
//! One mapping per autopilot, with units and frames spelled out. What the logged samples have
//! already been through matters: both autopilots log the IMU after rotating it by the board
//! orientation (ArduPilot `AHRS_ORIENTATION`, PX4 `SENS_BOARD_ROT` and `SENS_BOARD_*_OFF`),
//! so those are reported but not applied again. ArduPilot's board trim is applied later, in
//! its attitude estimator, and is therefore a mounting rotation for navfuse.

use crate::types::Params;

/// Which autopilot's parameter names a log carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autopilot {
    ArduPilot,
    Px4,
}

impl Autopilot {
    /// Told from the parameter names themselves, which works for all three formats (a tlog
    /// can come from either autopilot).
    pub fn of(params: &Params) -> Option<Autopilot> {
        if params.get("AHRS_ORIENTATION").is_some() || params.get("AHRS_TRIM_X").is_some() {
            Some(Autopilot::ArduPilot)
        } else if params.get("SENS_BOARD_ROT").is_some() || params.get("EKF2_GPS_DELAY").is_some() {
            Some(Autopilot::Px4)
        } else {
            None
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Autopilot::ArduPilot => "ArduPilot",
            Autopilot::Px4 => "PX4",
        }
    }
}

/// A value for one TOML key.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetupNumber {
    Scalar(f64),
    Vec3([f64; 3]),
}

/// One key of the sensor setup found in the parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct SetupValue {
    /// TOML section and key, e.g. `gnss` / `delay_s`.
    pub section: &'static str,
    pub key: &'static str,
    pub value: SetupNumber,
    /// The parameters it came from, e.g. `EKF2_GPS_DELAY = 110 ms`.
    pub from: String,
}

/// A parameter the mapping reads but does not turn into a key, with the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct SetupNote {
    pub param: String,
    pub value: f64,
    pub why: &'static str,
}

/// What the parameters give.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogSetup {
    pub values: Vec<SetupValue>,
    pub notes: Vec<SetupNote>,
}

impl LogSetup {
    pub fn get(&self, section: &str, key: &str) -> Option<&SetupValue> {
        self.values
            .iter()
            .find(|v| v.section == section && v.key == key)
    }
}

/// The parameter names the mappings read (for `navfuse info`).
pub fn used_params(a: Autopilot) -> &'static [&'static str] {
    match a {
        Autopilot::ArduPilot => &[
            "AHRS_ORIENTATION",
            "AHRS_TRIM_X",
            "AHRS_TRIM_Y",
            "AHRS_TRIM_Z",
            "INS_POS1_X",
            "INS_POS1_Y",
            "INS_POS1_Z",
            "GPS_POS1_X",
            "GPS_POS1_Y",
            "GPS_POS1_Z",
            "GPS_DELAY_MS",
            "GPS1_DELAY_MS",
            "AHRS_EKF_TYPE",
            "EK3_GYRO_P_NSE",
            "EK3_ACC_P_NSE",
            "EK3_GBIAS_P_NSE",
            "EK3_ABIAS_P_NSE",
            "EK3_POSNE_M_NSE",
            "EK3_VELNE_M_NSE",
            "EK3_VELD_M_NSE",
            "EK2_GYRO_P_NSE",
            "EK2_ACC_P_NSE",
            "EK2_GBIAS_P_NSE",
            "EK2_ABIAS_P_NSE",
            "EK2_POSNE_M_NSE",
            "EK2_VELNE_M_NSE",
            "EK2_VELD_M_NSE",
        ],
        Autopilot::Px4 => &[
            "SENS_BOARD_ROT",
            "SENS_BOARD_X_OFF",
            "SENS_BOARD_Y_OFF",
            "SENS_BOARD_Z_OFF",
            "EKF2_IMU_POS_X",
            "EKF2_IMU_POS_Y",
            "EKF2_IMU_POS_Z",
            "EKF2_GPS_POS_X",
            "EKF2_GPS_POS_Y",
            "EKF2_GPS_POS_Z",
            "EKF2_GPS_DELAY",
            "EKF2_PREDICT_US",
            "EKF2_GYR_NOISE",
            "EKF2_ACC_NOISE",
            "EKF2_GYR_B_NOISE",
            "EKF2_ACC_B_NOISE",
            "EKF2_GPS_P_NOISE",
            "EKF2_GPS_V_NOISE",
        ],
    }
}

/// The setup the parameters describe (empty when the log has no parameters of a known
/// autopilot).
pub fn from_params(params: &Params) -> LogSetup {
    let mut out = LogSetup::default();
    let Some(a) = Autopilot::of(params) else {
        return out;
    };
    match a {
        Autopilot::ArduPilot => ardupilot(params, &mut out),
        Autopilot::Px4 => px4(params, &mut out),
    }
    out
}

/// `[x, y, z]` of three parameters, when at least one is present (a missing one is 0, the
/// autopilots' default).
fn triple(p: &Params, names: [&str; 3]) -> Option<[f64; 3]> {
    let v = names.map(|n| p.get(n));
    v.iter()
        .any(Option::is_some)
        .then(|| v.map(|x| x.unwrap_or(0.0)))
}

/// The IMU-to-antenna lever arm from two positions in the body frame (both autopilots give
/// FRD metres from the vehicle's body origin); `None` when both are zero or absent.
fn lever_arm(p: &Params, out: &mut LogSetup, imu: [&'static str; 3], gnss: [&'static str; 3]) {
    let Some(g) = triple(p, gnss) else {
        return;
    };
    let i = triple(p, imu).unwrap_or([0.0; 3]);
    let l = [g[0] - i[0], g[1] - i[1], g[2] - i[2]];
    if l.iter().all(|x| *x == 0.0) {
        return;
    }
    out.values.push(SetupValue {
        section: "gnss",
        key: "lever_arm_m",
        value: SetupNumber::Vec3(l),
        from: format!(
            "{}..{} minus {}..{} (m, body FRD)",
            gnss[0],
            gnss[2].rsplit('_').next().unwrap_or(""),
            imu[0],
            imu[2].rsplit('_').next().unwrap_or("")
        ),
    });
}

fn ardupilot(p: &Params, out: &mut LogSetup) {
    const DEG: f64 = 180.0 / std::f64::consts::PI;
    // AHRS_TRIM_X/Y/Z (rad): the rotation from the autopilot board to the vehicle body that
    // the attitude estimator applies; the logged IMU is in the board frame.
    if let Some(t) = triple(p, ["AHRS_TRIM_X", "AHRS_TRIM_Y", "AHRS_TRIM_Z"]) {
        if t.iter().any(|x| *x != 0.0) {
            out.values.push(SetupValue {
                section: "imu",
                key: "mounting_rpy_deg",
                value: SetupNumber::Vec3(t.map(|x| x * DEG)),
                from: format!(
                    "AHRS_TRIM_X/Y/Z = {:.4}, {:.4}, {:.4} rad",
                    t[0], t[1], t[2]
                ),
            });
        }
    }
    note_applied(
        p,
        out,
        &["AHRS_ORIENTATION"],
        "already applied to the logged IMU",
    );
    // INS_POS1_* and GPS_POS1_* (m): the primary IMU's and antenna's positions.
    lever_arm(
        p,
        out,
        ["INS_POS1_X", "INS_POS1_Y", "INS_POS1_Z"],
        ["GPS_POS1_X", "GPS_POS1_Y", "GPS_POS1_Z"],
    );
    // GPS_DELAY_MS (GPS1_DELAY_MS from 4.5): the receiver's lag in ms; 0 means "the driver's
    // own default for the receiver type", which the log does not say.
    let delay = ["GPS1_DELAY_MS", "GPS_DELAY_MS"]
        .into_iter()
        .find_map(|n| p.get(n).map(|v| (n, v)));
    match delay {
        Some((n, ms)) if ms > 0.0 => push_delay(out, n, ms),
        Some((n, ms)) => out.notes.push(SetupNote {
            param: n.into(),
            value: ms,
            why: "0 means the GNSS driver's own lag, which the log does not state",
        }),
        None => {}
    }
    // EKF3 (or the older EKF2 when AHRS_EKF_TYPE says so) runs its prediction every 12 ms
    // (EKF2: 10 ms) whatever the IMU rate: its noise parameters are per-step standard
    // deviations at that step.
    let (prefix, step_s) = match p.get("AHRS_EKF_TYPE") {
        Some(2.0) => ("EK2_", 0.010),
        _ => ("EK3_", 0.012),
    };
    let name = |n: &str| format!("{prefix}{n}");
    ekf_noise(
        p,
        out,
        EkfNoiseNames {
            gyro: &name("GYRO_P_NSE"),
            accel: &name("ACC_P_NSE"),
            gyro_bias: &name("GBIAS_P_NSE"),
            accel_bias: &name("ABIAS_P_NSE"),
            pos: &name("POSNE_M_NSE"),
            vel: &name("VELNE_M_NSE"),
            vel_d: Some(&name("VELD_M_NSE")),
        },
        step_s,
    );
}

/// The parameter names of one EKF's noise settings.
struct EkfNoiseNames<'a> {
    /// Rate and specific-force noise (rad/s, m/s^2 per prediction step).
    gyro: &'a str,
    accel: &'a str,
    /// Bias random walks (rad/s^2, m/s^3: their rate of change per step).
    gyro_bias: &'a str,
    accel_bias: &'a str,
    /// GNSS position and velocity noise (m, m/s): what the EKF uses when the receiver
    /// reports a smaller accuracy or none.
    pos: &'a str,
    vel: &'a str,
    vel_d: Option<&'a str>,
}

/// Correlation time of navfuse's Gauss-Markov biases in the autopilot configs (s), at which
/// an EKF's bias random walk is turned into a bias std.
const BIAS_CORR_TIME_S: f64 = 300.0;

/// The EKF's noise parameters as navfuse's `[imu]` and `[gnss]` keys.
///
/// Both EKFs add `(n * dt)^2` to the variance of each delta angle / delta velocity per
/// prediction step of `dt`, which is white noise of density `n * sqrt(dt)`: that is the
/// ARW / VRW. Their bias noise adds `(n * dt)^2` to the rate bias per step, a random walk of
/// density `q = n * sqrt(dt)`; a Gauss-Markov bias of correlation time `tau` with the same
/// driving noise has std `q * sqrt(tau / 2)`. The GNSS values are floors the EKF puts under
/// the receiver's accuracy, and its noise when the receiver reports none: navfuse's
/// fallback std, with the vertical position at 1.5 times the horizontal as PX4 does.
fn ekf_noise(p: &Params, out: &mut LogSetup, n: EkfNoiseNames, step_s: f64) {
    const DEG: f64 = 180.0 / std::f64::consts::PI;
    let sqrt_dt = step_s.sqrt();
    // Autopilot parameters are float32: shown as such (0.015, not 0.014999999664723873).
    let mut push = |section: &'static str, key: &'static str, value: SetupNumber, from: String| {
        out.values.push(SetupValue {
            section,
            key,
            value,
            from,
        })
    };
    let step_ms = step_s * 1000.0;
    if let Some(g) = p.get(n.gyro).filter(|v| *v > 0.0) {
        push(
            "imu",
            "gyro_arw_deg_per_sqrt_h",
            SetupNumber::Scalar(g * sqrt_dt * DEG * 60.0),
            format!("{} = {} rad/s per {step_ms} ms step", n.gyro, g as f32),
        );
    }
    if let Some(a) = p.get(n.accel).filter(|v| *v > 0.0) {
        push(
            "imu",
            "accel_vrw_mps_per_sqrt_h",
            SetupNumber::Scalar(a * sqrt_dt * 60.0),
            format!("{} = {} m/s^2 per {step_ms} ms step", n.accel, a as f32),
        );
    }
    let gm = (BIAS_CORR_TIME_S / 2.0).sqrt();
    if let Some(g) = p.get(n.gyro_bias).filter(|v| *v > 0.0) {
        push(
            "imu",
            "gyro_bias_std_dph",
            SetupNumber::Scalar(g * sqrt_dt * gm * DEG * 3600.0),
            format!(
                "{} = {} rad/s^2 per {step_ms} ms step, as a {BIAS_CORR_TIME_S} s Gauss-Markov",
                n.gyro_bias, g as f32
            ),
        );
    }
    if let Some(a) = p.get(n.accel_bias).filter(|v| *v > 0.0) {
        push(
            "imu",
            "accel_bias_std_mps2",
            SetupNumber::Scalar(a * sqrt_dt * gm),
            format!(
                "{} = {} m/s^3 per {step_ms} ms step, as a {BIAS_CORR_TIME_S} s Gauss-Markov",
                n.accel_bias, a as f32
            ),
        );
    }
    if let Some(m) = p.get(n.pos).filter(|v| *v > 0.0) {
        push(
            "gnss",
            "pos_std_m",
            SetupNumber::Vec3([m, m, 1.5 * m]),
            format!("{} = {} m", n.pos, m as f32),
        );
    }
    if let Some(v) = p.get(n.vel).filter(|v| *v > 0.0) {
        let vd = n.vel_d.and_then(|d| p.get(d)).filter(|v| *v > 0.0);
        push(
            "gnss",
            "vel_std_mps",
            SetupNumber::Vec3([v, v, vd.unwrap_or(v)]),
            match (n.vel_d, vd) {
                (Some(d), Some(x)) => {
                    format!("{} = {} m/s, {d} = {} m/s", n.vel, v as f32, x as f32)
                }
                _ => format!("{} = {} m/s", n.vel, v as f32),
            },
        );
    }
}

/// The receiver's lag `ms` from parameter `name` as `[gnss] delay_s`.
fn push_delay(out: &mut LogSetup, name: &str, ms: f64) {
    out.values.push(SetupValue {
        section: "gnss",
        key: "delay_s",
        value: SetupNumber::Scalar(ms / 1000.0),
        from: format!("{name} = {ms} ms"),
    });
}

/// A note for each of `names` that is non-zero (zero is no rotation: nothing to say).
fn note_applied(p: &Params, out: &mut LogSetup, names: &[&str], why: &'static str) {
    for n in names {
        if let Some(v) = p.get(n).filter(|v| *v != 0.0) {
            out.notes.push(SetupNote {
                param: (*n).into(),
                value: v,
                why,
            });
        }
    }
}

fn px4(p: &Params, out: &mut LogSetup) {
    note_applied(
        p,
        out,
        &[
            "SENS_BOARD_ROT",
            "SENS_BOARD_X_OFF",
            "SENS_BOARD_Y_OFF",
            "SENS_BOARD_Z_OFF",
        ],
        "already applied to the logged IMU (sensor_combined is in the body frame)",
    );
    // EKF2_IMU_POS_* and EKF2_GPS_POS_* (m): IMU and antenna positions.
    lever_arm(
        p,
        out,
        ["EKF2_IMU_POS_X", "EKF2_IMU_POS_Y", "EKF2_IMU_POS_Z"],
        ["EKF2_GPS_POS_X", "EKF2_GPS_POS_Y", "EKF2_GPS_POS_Z"],
    );
    // EKF2_GPS_DELAY (ms): the receiver's lag the EKF compensates.
    if let Some(ms) = p.get("EKF2_GPS_DELAY").filter(|ms| *ms > 0.0) {
        push_delay(out, "EKF2_GPS_DELAY", ms);
    }
    // EKF2 predicts every EKF2_PREDICT_US (10 ms; the parameter is gone from recent
    // releases, which fix that period).
    let step_s = p
        .get("EKF2_PREDICT_US")
        .filter(|us| *us > 0.0)
        .map_or(0.010, |us| us * 1e-6);
    ekf_noise(
        p,
        out,
        EkfNoiseNames {
            gyro: "EKF2_GYR_NOISE",
            accel: "EKF2_ACC_NOISE",
            gyro_bias: "EKF2_GYR_B_NOISE",
            accel_bias: "EKF2_ACC_B_NOISE",
            pos: "EKF2_GPS_P_NOISE",
            vel: "EKF2_GPS_V_NOISE",
            vel_d: None,
        },
        step_s,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(v: &[(&str, f64)]) -> Params {
        let mut p = Params::default();
        for (n, x) in v {
            p.set(n, *x, None);
        }
        p
    }

    #[test]
    fn ardupilot_trim_lever_arm_and_delay() {
        let p = params(&[
            ("AHRS_ORIENTATION", 0.0),
            ("AHRS_TRIM_X", -0.0466),
            ("INS_POS1_X", 0.05),
            ("GPS_POS1_X", 0.35),
            ("GPS_POS1_Z", -0.1),
            ("GPS_DELAY_MS", 120.0),
        ]);
        let s = from_params(&p);
        let SetupNumber::Vec3(m) = s.get("imu", "mounting_rpy_deg").unwrap().value else {
            panic!("mounting is a vector")
        };
        assert!((m[0] + 2.670).abs() < 1e-3 && m[1] == 0.0 && m[2] == 0.0);
        let SetupNumber::Vec3(l) = s.get("gnss", "lever_arm_m").unwrap().value else {
            panic!("lever arm is a vector")
        };
        assert!((l[0] - 0.30).abs() < 1e-12 && l[1] == 0.0 && l[2] == -0.1);
        assert_eq!(
            s.get("gnss", "delay_s").unwrap().value,
            SetupNumber::Scalar(0.12)
        );
        assert!(s.notes.is_empty(), "a zero orientation is not worth a note");
        let r = from_params(&params(&[("AHRS_ORIENTATION", 2.0)]));
        assert_eq!(r.notes.len(), 1, "orientation noted, not applied");
    }

    /// The EKF noise parameters as densities at the EKF's step: EKF2's defaults (0.015 rad/s,
    /// 0.35 m/s^2 at 10 ms) are 5.16 deg/sqrt(h) and 2.1 m/s/sqrt(h); EKF3 steps every 12 ms,
    /// and AHRS_EKF_TYPE = 2 selects the older EKF2's names and 10 ms.
    #[test]
    fn ekf_noise_parameters_become_densities_at_the_ekf_step() {
        let scalar = |s: &LogSetup, sec: &str, key: &str| match s.get(sec, key).unwrap().value {
            SetupNumber::Scalar(x) => x,
            SetupNumber::Vec3(_) => panic!("{key} is a scalar"),
        };
        let px4 = from_params(&params(&[
            ("SENS_BOARD_ROT", 0.0),
            ("EKF2_GYR_NOISE", 0.015),
            ("EKF2_ACC_NOISE", 0.35),
            ("EKF2_GYR_B_NOISE", 0.001),
            ("EKF2_GPS_P_NOISE", 0.5),
            ("EKF2_GPS_V_NOISE", 0.3),
        ]));
        assert!((scalar(&px4, "imu", "gyro_arw_deg_per_sqrt_h") - 5.1566).abs() < 1e-3);
        assert!((scalar(&px4, "imu", "accel_vrw_mps_per_sqrt_h") - 2.1).abs() < 1e-9);
        // 1e-3 rad/s^2 at 10 ms is a random walk of 1e-4 rad/s/sqrt(s): 252.6 deg/h as the
        // std of a 300 s Gauss-Markov driven by the same noise.
        assert!((scalar(&px4, "imu", "gyro_bias_std_dph") - 252.62).abs() < 0.01);
        assert!(
            px4.get("imu", "accel_bias_std_mps2").is_none(),
            "not in the log"
        );
        assert_eq!(
            px4.get("gnss", "pos_std_m").unwrap().value,
            SetupNumber::Vec3([0.5, 0.5, 0.75])
        );
        assert_eq!(
            px4.get("gnss", "vel_std_mps").unwrap().value,
            SetupNumber::Vec3([0.3, 0.3, 0.3])
        );
        let ek3 = from_params(&params(&[
            ("AHRS_ORIENTATION", 0.0),
            ("AHRS_EKF_TYPE", 3.0),
            ("EK3_GYRO_P_NSE", 0.015),
            ("EK3_VELNE_M_NSE", 0.3),
            ("EK3_VELD_M_NSE", 0.5),
            ("EK2_GYRO_P_NSE", 0.03),
        ]));
        let arw = scalar(&ek3, "imu", "gyro_arw_deg_per_sqrt_h");
        assert!(
            (arw - 0.015 * 0.012_f64.sqrt() * 180.0 / std::f64::consts::PI * 60.0).abs() < 1e-12
        );
        assert!(ek3
            .get("imu", "gyro_arw_deg_per_sqrt_h")
            .unwrap()
            .from
            .starts_with("EK3_GYRO_P_NSE = 0.015 "));
        assert_eq!(
            ek3.get("gnss", "vel_std_mps").unwrap().value,
            SetupNumber::Vec3([0.3, 0.3, 0.5])
        );
        let ek2 = from_params(&params(&[
            ("AHRS_ORIENTATION", 0.0),
            ("AHRS_EKF_TYPE", 2.0),
            ("EK3_GYRO_P_NSE", 0.015),
            ("EK2_GYRO_P_NSE", 0.03),
        ]));
        let arw2 = scalar(&ek2, "imu", "gyro_arw_deg_per_sqrt_h");
        assert!(
            (arw2 - 0.03 * 0.010_f64.sqrt() * 180.0 / std::f64::consts::PI * 60.0).abs() < 1e-12
        );
        let zero = from_params(&params(&[("AHRS_TRIM_X", 0.0), ("EK3_GYRO_P_NSE", 0.0)]));
        assert!(
            zero.values.is_empty(),
            "a zero noise is no setting: {zero:?}"
        );
    }

    #[test]
    fn px4_delay_and_lever_arm_and_zero_delay_not_taken() {
        let p = params(&[
            ("SENS_BOARD_ROT", 0.0),
            ("EKF2_GPS_DELAY", 110.0),
            ("EKF2_GPS_POS_Y", 0.3),
        ]);
        let s = from_params(&p);
        assert_eq!(
            s.get("gnss", "delay_s").unwrap().value,
            SetupNumber::Scalar(0.11)
        );
        assert_eq!(
            s.get("gnss", "lever_arm_m").unwrap().value,
            SetupNumber::Vec3([0.0, 0.3, 0.0])
        );
        let a = from_params(&params(&[("AHRS_TRIM_X", 0.0), ("GPS_DELAY_MS", 0.0)]));
        assert!(a.values.is_empty(), "{a:?}");
        assert!(from_params(&Params::default()).values.is_empty());
    }
}
