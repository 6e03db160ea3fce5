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
