//! The solution schema: every output column once, in file order, with its name (the unit in the
//! name), its unit, a one-line meaning and how to get its value from a solution row.
//!
//! The solution CSV ([`crate::solution::SolutionWriter`]) writes these columns in this order;
//! the JSON lines of `navfuse run` use the same names as keys with the same values; the
//! report's table reader and the MAVLink sink find their columns here; the README's column
//! table is checked against this table (`crates/navfuse-io/tests/readme_columns.rs`).
//!
//! Values are SI except where the name carries another unit (`_deg`, `_dph`). A value that does
//! not exist (a test ratio before the first GNSS epoch, anything non-finite) has no cell:
//! an empty CSV cell, a JSON `null`, never `NaN`.

use crate::solution::OutRow;
use navfuse_core::rotation::euler_from_quat;
use navfuse_core::units::{DEG, DEG_PER_H};

/// A solution row as the accessors read it: the row and what more than one column derives
/// from it (the Euler angles, computed once per row rather than once per angle column).
#[derive(Clone, Copy, Debug)]
pub struct RowView<'a> {
    pub out: &'a OutRow,
    /// ZYX Euler angles of body FRD to NED (rad): roll, pitch, yaw.
    pub rpy_rad: [f64; 3],
}

impl<'a> RowView<'a> {
    #[inline]
    pub fn new(out: &'a OutRow) -> Self {
        let (roll, pitch, yaw) = euler_from_quat(&out.q_nb);
        RowView {
            out,
            rpy_rad: [roll, pitch, yaw],
        }
    }
}

/// How a column's value comes out of a row.
#[derive(Clone, Copy)]
pub enum Get {
    /// A number in the column's unit; a non-finite one means "no value".
    Num(fn(&RowView<'_>) -> f64),
    /// A word (the `status` column).
    Text(fn(&RowView<'_>) -> &'static str),
}

/// One cell of a row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Num(f64),
    Text(&'static str),
    /// No value: an empty CSV cell, a JSON `null`.
    Empty,
}

/// One output column.
#[derive(Clone, Copy)]
pub struct Column {
    /// The header name (CSV) and key (JSON lines).
    pub name: &'static str,
    /// The unit of the values ("1" for a dimensionless number, "" for text).
    pub unit: &'static str,
    /// What the column holds, in one line (the README's column table).
    pub doc: &'static str,
    pub get: Get,
}

impl std::fmt::Debug for Column {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Column")
            .field("name", &self.name)
            .field("unit", &self.unit)
            .finish_non_exhaustive()
    }
}

impl Column {
    /// The column's cell of a row (a non-finite number is [`Value::Empty`]).
    #[inline]
    pub fn value(&self, v: &RowView<'_>) -> Value {
        match self.get {
            Get::Num(f) => {
                let x = f(v);
                if x.is_finite() {
                    Value::Num(x)
                } else {
                    Value::Empty
                }
            }
            Get::Text(f) => Value::Text(f(v)),
        }
    }

    /// The column's number, when it is a number column and the row has a value.
    #[inline]
    pub fn num(&self, v: &RowView<'_>) -> Option<f64> {
        match self.get {
            Get::Num(f) => Some(f(v)).filter(|x| x.is_finite()),
            Get::Text(_) => None,
        }
    }
}

const fn num(
    name: &'static str,
    unit: &'static str,
    doc: &'static str,
    get: fn(&RowView<'_>) -> f64,
) -> Column {
    Column {
        name,
        unit,
        doc,
        get: Get::Num(get),
    }
}

pub const TIME_S: Column = num(
    "time_s",
    "s",
    "time of the solution, in the input's time base",
    |v| v.out.t_s,
);
pub const LAT_DEG: Column = num(
    "lat_deg",
    "deg",
    "IMU position: geodetic latitude (WGS-84)",
    |v| v.out.lat_rad / DEG,
);
pub const LON_DEG: Column = num("lon_deg", "deg", "IMU position: longitude (WGS-84)", |v| {
    v.out.lon_rad / DEG
});
pub const HEIGHT_M: Column = num(
    "height_m",
    "m",
    "IMU position: height above the ellipsoid (or the GNSS source's datum)",
    |v| v.out.height_m,
);
pub const VEL_N_MPS: Column = num("vel_n_mps", "m/s", "velocity, north", |v| v.out.v_n.x);
pub const VEL_E_MPS: Column = num("vel_e_mps", "m/s", "velocity, east", |v| v.out.v_n.y);
pub const VEL_D_MPS: Column = num("vel_d_mps", "m/s", "velocity, down", |v| v.out.v_n.z);
pub const ROLL_DEG: Column = num(
    "roll_deg",
    "deg",
    "roll: ZYX Euler angle of body FRD to NED",
    |v| v.rpy_rad[0] / DEG,
);
pub const PITCH_DEG: Column = num(
    "pitch_deg",
    "deg",
    "pitch: ZYX Euler angle of body FRD to NED",
    |v| v.rpy_rad[1] / DEG,
);
pub const YAW_DEG: Column = num(
    "yaw_deg",
    "deg",
    "yaw (heading): ZYX Euler angle of body FRD to NED",
    |v| v.rpy_rad[2] / DEG,
);
pub const ACCEL_BIAS_X_MPS2: Column = num(
    "accel_bias_x_mps2",
    "m/s^2",
    "estimated accelerometer bias, body x",
    |v| v.out.accel_bias.x,
);
pub const ACCEL_BIAS_Y_MPS2: Column = num(
    "accel_bias_y_mps2",
    "m/s^2",
    "estimated accelerometer bias, body y",
    |v| v.out.accel_bias.y,
);
pub const ACCEL_BIAS_Z_MPS2: Column = num(
    "accel_bias_z_mps2",
    "m/s^2",
    "estimated accelerometer bias, body z",
    |v| v.out.accel_bias.z,
);
pub const GYRO_BIAS_X_DPH: Column = num(
    "gyro_bias_x_dph",
    "deg/h",
    "estimated gyro bias, body x",
    |v| v.out.gyro_bias.x / DEG_PER_H,
);
pub const GYRO_BIAS_Y_DPH: Column = num(
    "gyro_bias_y_dph",
    "deg/h",
    "estimated gyro bias, body y",
    |v| v.out.gyro_bias.y / DEG_PER_H,
);
pub const GYRO_BIAS_Z_DPH: Column = num(
    "gyro_bias_z_dph",
    "deg/h",
    "estimated gyro bias, body z",
    |v| v.out.gyro_bias.z / DEG_PER_H,
);
pub const POS_STD_N_M: Column = num("pos_std_n_m", "m", "position 1-sigma, north", |v| {
    v.out.pos_std_m.x
});
pub const POS_STD_E_M: Column = num("pos_std_e_m", "m", "position 1-sigma, east", |v| {
    v.out.pos_std_m.y
});
pub const POS_STD_D_M: Column = num("pos_std_d_m", "m", "position 1-sigma, down", |v| {
    v.out.pos_std_m.z
});
pub const VEL_STD_N_MPS: Column = num("vel_std_n_mps", "m/s", "velocity 1-sigma, north", |v| {
    v.out.vel_std_mps.x
});
pub const VEL_STD_E_MPS: Column = num("vel_std_e_mps", "m/s", "velocity 1-sigma, east", |v| {
    v.out.vel_std_mps.y
});
pub const VEL_STD_D_MPS: Column = num("vel_std_d_mps", "m/s", "velocity 1-sigma, down", |v| {
    v.out.vel_std_mps.z
});
pub const ROLL_STD_DEG: Column = num(
    "roll_std_deg",
    "deg",
    "attitude-error 1-sigma about north",
    |v| v.out.att_std_rad.x / DEG,
);
pub const PITCH_STD_DEG: Column = num(
    "pitch_std_deg",
    "deg",
    "attitude-error 1-sigma about east",
    |v| v.out.att_std_rad.y / DEG,
);
pub const YAW_STD_DEG: Column = num(
    "yaw_std_deg",
    "deg",
    "attitude-error 1-sigma about down",
    |v| v.out.att_std_rad.z / DEG,
);
pub const GNSS_POS_TEST_RATIO: Column = num(
    "gnss_pos_test_ratio",
    "1",
    "last GNSS position innovation NIS over the gate threshold (> 1 rejected)",
    |v| v.out.gnss_pos_test_ratio,
);
pub const GNSS_VEL_TEST_RATIO: Column = num(
    "gnss_vel_test_ratio",
    "1",
    "last GNSS velocity innovation NIS over the gate threshold (> 1 rejected)",
    |v| v.out.gnss_vel_test_ratio,
);
/// Every value of the `status` column (the enum of the Foxglove/ROS status schema); the
/// report's reader and the filter's names are checked against it (navfuse-report's tests).
pub const STATUS_VALUES: [&str; 5] = [
    "aligning",
    "realigning",
    "nominal",
    "dead_reckoning",
    "degraded",
];
pub const STATUS: Column = Column {
    name: "status",
    unit: "",
    doc: "`aligning`, `realigning` (GNSS disagreed with the attitude: aligning again), \
          `nominal`, `dead_reckoning` (no accepted GNSS for 3 s) or `degraded` (saturated \
          IMU, yaw std > 5 deg)",
    get: Get::Text(|v| v.out.status),
};
pub const ACCEL_BIAS_STD_X_MPS2: Column = num(
    "accel_bias_std_x_mps2",
    "m/s^2",
    "accelerometer-bias 1-sigma, body x",
    |v| v.out.accel_bias_std.x,
);
pub const ACCEL_BIAS_STD_Y_MPS2: Column = num(
    "accel_bias_std_y_mps2",
    "m/s^2",
    "accelerometer-bias 1-sigma, body y",
    |v| v.out.accel_bias_std.y,
);
pub const ACCEL_BIAS_STD_Z_MPS2: Column = num(
    "accel_bias_std_z_mps2",
    "m/s^2",
    "accelerometer-bias 1-sigma, body z",
    |v| v.out.accel_bias_std.z,
);
pub const GYRO_BIAS_STD_X_DPH: Column = num(
    "gyro_bias_std_x_dph",
    "deg/h",
    "gyro-bias 1-sigma, body x",
    |v| v.out.gyro_bias_std.x / DEG_PER_H,
);
pub const GYRO_BIAS_STD_Y_DPH: Column = num(
    "gyro_bias_std_y_dph",
    "deg/h",
    "gyro-bias 1-sigma, body y",
    |v| v.out.gyro_bias_std.y / DEG_PER_H,
);
pub const GYRO_BIAS_STD_Z_DPH: Column = num(
    "gyro_bias_std_z_dph",
    "deg/h",
    "gyro-bias 1-sigma, body z",
    |v| v.out.gyro_bias_std.z / DEG_PER_H,
);

/// The columns of every solution, in file order.
pub const SOLUTION: [Column; 34] = [
    TIME_S,
    LAT_DEG,
    LON_DEG,
    HEIGHT_M,
    VEL_N_MPS,
    VEL_E_MPS,
    VEL_D_MPS,
    ROLL_DEG,
    PITCH_DEG,
    YAW_DEG,
    ACCEL_BIAS_X_MPS2,
    ACCEL_BIAS_Y_MPS2,
    ACCEL_BIAS_Z_MPS2,
    GYRO_BIAS_X_DPH,
    GYRO_BIAS_Y_DPH,
    GYRO_BIAS_Z_DPH,
    POS_STD_N_M,
    POS_STD_E_M,
    POS_STD_D_M,
    VEL_STD_N_MPS,
    VEL_STD_E_MPS,
    VEL_STD_D_MPS,
    ROLL_STD_DEG,
    PITCH_STD_DEG,
    YAW_STD_DEG,
    GNSS_POS_TEST_RATIO,
    GNSS_VEL_TEST_RATIO,
    STATUS,
    ACCEL_BIAS_STD_X_MPS2,
    ACCEL_BIAS_STD_Y_MPS2,
    ACCEL_BIAS_STD_Z_MPS2,
    GYRO_BIAS_STD_X_DPH,
    GYRO_BIAS_STD_Y_DPH,
    GYRO_BIAS_STD_Z_DPH,
];

pub const LEVER_ARM_X_M: Column = num(
    "lever_arm_x_m",
    "m",
    "estimated GNSS antenna lever arm, body FRD x",
    |v| v.out.cal.lever_arm_m.x,
);
pub const LEVER_ARM_Y_M: Column = num(
    "lever_arm_y_m",
    "m",
    "estimated GNSS antenna lever arm, body FRD y",
    |v| v.out.cal.lever_arm_m.y,
);
pub const LEVER_ARM_Z_M: Column = num(
    "lever_arm_z_m",
    "m",
    "estimated GNSS antenna lever arm, body FRD z",
    |v| v.out.cal.lever_arm_m.z,
);
pub const GNSS_TIME_OFFSET_S: Column = num(
    "gnss_time_offset_s",
    "s",
    "estimated GNSS time offset, on top of `[gnss] delay_s`",
    |v| v.out.cal.gnss_time_offset_s,
);
pub const ODO_SCALE: Column = num(
    "odo_scale",
    "1",
    "estimated odometer scale k: measured = (1 + k) true",
    |v| v.out.cal.odo_scale,
);
pub const BARO_OFFSET_M: Column = num(
    "baro_offset_m",
    "m",
    "estimated baro offset: baro altitude = height + offset",
    |v| v.out.cal.baro_offset_m,
);
pub const MAG_HEADING_OFFSET_DEG: Column = num(
    "mag_heading_offset_deg",
    "deg",
    "estimated magnetometer heading offset, on top of the declination",
    |v| v.out.cal.mag_heading_offset_rad / DEG,
);
pub const LEVER_ARM_STD_X_M: Column =
    num("lever_arm_std_x_m", "m", "lever-arm 1-sigma, body x", |v| {
        v.out.cal.lever_arm_std_m.x
    });
pub const LEVER_ARM_STD_Y_M: Column =
    num("lever_arm_std_y_m", "m", "lever-arm 1-sigma, body y", |v| {
        v.out.cal.lever_arm_std_m.y
    });
pub const LEVER_ARM_STD_Z_M: Column =
    num("lever_arm_std_z_m", "m", "lever-arm 1-sigma, body z", |v| {
        v.out.cal.lever_arm_std_m.z
    });
pub const GNSS_TIME_OFFSET_STD_S: Column = num(
    "gnss_time_offset_std_s",
    "s",
    "GNSS time offset 1-sigma",
    |v| v.out.cal.gnss_time_offset_std_s,
);
pub const ODO_SCALE_STD: Column = num("odo_scale_std", "1", "odometer scale 1-sigma", |v| {
    v.out.cal.odo_scale_std
});
pub const BARO_OFFSET_STD_M: Column = num("baro_offset_std_m", "m", "baro offset 1-sigma", |v| {
    v.out.cal.baro_offset_std_m
});
pub const MAG_HEADING_OFFSET_STD_DEG: Column = num(
    "mag_heading_offset_std_deg",
    "deg",
    "magnetometer heading offset 1-sigma",
    |v| v.out.cal.mag_heading_offset_std_rad / DEG,
);

/// The columns that follow [`SOLUTION`] in a run that estimates calibration states (or aids
/// with a barometer), in file order.
pub const CALIBRATION: [Column; 14] = [
    LEVER_ARM_X_M,
    LEVER_ARM_Y_M,
    LEVER_ARM_Z_M,
    GNSS_TIME_OFFSET_S,
    ODO_SCALE,
    BARO_OFFSET_M,
    MAG_HEADING_OFFSET_DEG,
    LEVER_ARM_STD_X_M,
    LEVER_ARM_STD_Y_M,
    LEVER_ARM_STD_Z_M,
    GNSS_TIME_OFFSET_STD_S,
    ODO_SCALE_STD,
    BARO_OFFSET_STD_M,
    MAG_HEADING_OFFSET_STD_DEG,
];

/// The names of `cols`, in order (a `const` list for the re-exports in [`crate::solution`]).
const fn names<const K: usize>(cols: &[Column; K]) -> [&'static str; K] {
    let mut out = [""; K];
    let mut i = 0;
    while i < K {
        out[i] = cols[i].name;
        i += 1;
    }
    out
}

/// [`SOLUTION`]'s names.
pub const SOLUTION_NAMES: [&str; 34] = names(&SOLUTION);
/// [`CALIBRATION`]'s names.
pub const CALIBRATION_NAMES: [&str; 14] = names(&CALIBRATION);

/// The columns of a solution file: [`SOLUTION`], then [`CALIBRATION`] when `calibration`.
pub fn columns(calibration: bool) -> impl Iterator<Item = &'static Column> {
    let cal: &'static [Column] = if calibration { &CALIBRATION } else { &[] };
    SOLUTION.iter().chain(cal)
}

/// A column by its name (of [`SOLUTION`] or [`CALIBRATION`]).
pub fn by_name(name: &str) -> Option<&'static Column> {
    columns(true).find(|c| c.name == name)
}

/// The unit suffix a column name ends with for each unit (`STYLE.md`: units in the names at
/// the edges). Dimensionless and text columns carry none.
pub fn name_suffix(unit: &str) -> Option<&'static str> {
    Some(match unit {
        "s" => "_s",
        "deg" => "_deg",
        "m" => "_m",
        "m/s" => "_mps",
        "m/s^2" => "_mps2",
        "deg/h" => "_dph",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solution::CalOut;
    use nalgebra::{UnitQuaternion, Vector3};

    fn row() -> OutRow {
        let v = |a: f64| Vector3::new(a, a + 1.0, a + 2.0);
        OutRow {
            t_s: 100.5,
            lat_rad: 40.25 * DEG,
            lon_rad: 114.0 * DEG,
            height_m: 250.0,
            v_n: v(1.0),
            q_nb: UnitQuaternion::from_euler_angles(0.1, -0.2, 2.9),
            accel_bias: v(4.0),
            gyro_bias: v(7.0) * DEG_PER_H,
            pos_std_m: v(10.0),
            vel_std_mps: v(13.0),
            att_std_rad: v(16.0) * DEG,
            accel_bias_std: v(19.0),
            gyro_bias_std: v(22.0) * DEG_PER_H,
            gnss_pos_test_ratio: f64::NAN,
            gnss_vel_test_ratio: 0.5,
            status: "nominal",
            cal: CalOut {
                lever_arm_m: v(25.0),
                gnss_time_offset_s: 28.0,
                odo_scale: 29.0,
                baro_offset_m: 30.0,
                mag_heading_offset_rad: 31.0 * DEG,
                lever_arm_std_m: v(32.0),
                gnss_time_offset_std_s: 35.0,
                odo_scale_std: 36.0,
                baro_offset_std_m: 37.0,
                mag_heading_offset_std_rad: 38.0 * DEG,
            },
        }
    }

    #[test]
    fn names_are_unique_and_carry_their_unit() {
        let all: Vec<&Column> = columns(true).collect();
        assert_eq!(all.len(), 48);
        for (i, c) in all.iter().enumerate() {
            assert!(
                all[..i].iter().all(|d| d.name != c.name),
                "{} twice",
                c.name
            );
            assert!(!c.doc.is_empty(), "{} has no doc", c.name);
            match name_suffix(c.unit) {
                Some(s) => assert!(c.name.ends_with(s), "{} is in {}", c.name, c.unit),
                None => assert!(
                    matches!(c.unit, "1" | ""),
                    "{}: unit {:?} without a suffix",
                    c.name,
                    c.unit
                ),
            }
            assert_eq!(
                matches!(c.get, Get::Text(_)),
                c.unit.is_empty(),
                "{}",
                c.name
            );
        }
        assert_eq!(SOLUTION_NAMES[27], "status");
        assert_eq!(
            by_name("mag_heading_offset_std_deg").map(|c| c.unit),
            Some("deg")
        );
        assert!(by_name("t_s").is_none());
    }

    /// The readers' vocabulary ([`crate::columns`]) converts a column of the schema's name
    /// with the schema's unit: what the writer writes reads back in SI.
    #[test]
    fn units_agree_with_the_readers_vocabulary() {
        let mut known = 0;
        for c in columns(true) {
            if let Some(q) = crate::columns::by_canonical(c.name) {
                let to_si = match c.unit {
                    "deg" => DEG,
                    "deg/h" => DEG_PER_H,
                    _ => 1.0,
                };
                assert_eq!(q.canonical_to_si(), to_si, "{}", c.name);
                known += 1;
            }
        }
        assert!(known >= 10, "{known}");
    }

    /// Every column reads its own field of the row, in its unit: the test row holds distinct
    /// values, so two columns reading the same field (or the wrong unit) would show.
    #[test]
    fn each_column_reads_its_own_field() {
        let r = row();
        let v = RowView::new(&r);
        let mut seen = Vec::new();
        for c in columns(true) {
            match c.value(&v) {
                Value::Num(x) => {
                    assert!(
                        !seen.iter().any(|y: &f64| (y - x).abs() < 1e-9),
                        "{} repeats {x}",
                        c.name
                    );
                    seen.push(x);
                }
                Value::Text(t) => assert_eq!(t, "nominal"),
                Value::Empty => assert_eq!(c.name, "gnss_pos_test_ratio"),
            }
        }
        let close = |c: &Column, x: f64| {
            let got = c.num(&v).expect(c.name);
            assert!((got - x).abs() < 1e-9, "{}: {got} != {x}", c.name);
        };
        close(&LAT_DEG, 40.25);
        close(&ROLL_DEG, 0.1 / DEG);
        close(&YAW_DEG, 2.9 / DEG);
        close(&GYRO_BIAS_Z_DPH, 9.0);
        close(&YAW_STD_DEG, 18.0);
        close(&GYRO_BIAS_STD_X_DPH, 22.0);
        close(&MAG_HEADING_OFFSET_DEG, 31.0);
        close(&MAG_HEADING_OFFSET_STD_DEG, 38.0);
        assert_eq!(STATUS.num(&v), None);
        assert_eq!(GNSS_POS_TEST_RATIO.num(&v), None);
    }
}
