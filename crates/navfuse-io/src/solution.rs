//! The solution CSV: the documented columns, in this order, then extra columns.
//! Values are SI except where the column name carries another unit. A value that does not
//! exist yet (a test ratio before the first GNSS epoch) is an empty cell, never `NaN`.

use crate::csvfmt;
use crate::error::{ReadError, SkipLog};
use crate::trajectory::TrajectoryRow;
use nalgebra::Vector3;
use navfuse_core::rotation::euler_from_quat;
use navfuse_core::units::{DEG, DEG_PER_H};
use std::io::Write;
use std::path::Path;

/// Column names, in file order.
pub const COLUMNS: [&str; 34] = [
    "time_s",
    "lat_deg",
    "lon_deg",
    "height_m",
    "vel_n_mps",
    "vel_e_mps",
    "vel_d_mps",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "accel_bias_x_mps2",
    "accel_bias_y_mps2",
    "accel_bias_z_mps2",
    "gyro_bias_x_dph",
    "gyro_bias_y_dph",
    "gyro_bias_z_dph",
    "pos_std_n_m",
    "pos_std_e_m",
    "pos_std_d_m",
    "vel_std_n_mps",
    "vel_std_e_mps",
    "vel_std_d_mps",
    "roll_std_deg",
    "pitch_std_deg",
    "yaw_std_deg",
    "gnss_pos_test_ratio",
    "gnss_vel_test_ratio",
    "status",
    "accel_bias_std_x_mps2",
    "accel_bias_std_y_mps2",
    "accel_bias_std_z_mps2",
    "gyro_bias_std_x_dph",
    "gyro_bias_std_y_dph",
    "gyro_bias_std_z_dph",
];

/// Extra columns of a run that estimates calibration states (after [`COLUMNS`]). The time
/// offset is on top of the configured `[gnss] delay_s`; the odometer scale `k` means
/// measured = (1 + k) true; baro altitude = height + offset; the magnetometer heading offset
/// is on top of the declination.
pub const CAL_COLUMNS: [&str; 14] = [
    "lever_arm_x_m",
    "lever_arm_y_m",
    "lever_arm_z_m",
    "gnss_time_offset_s",
    "odo_scale",
    "baro_offset_m",
    "mag_heading_offset_deg",
    "lever_arm_std_x_m",
    "lever_arm_std_y_m",
    "lever_arm_std_z_m",
    "gnss_time_offset_std_s",
    "odo_scale_std",
    "baro_offset_std_m",
    "mag_heading_offset_std_deg",
];

/// Calibration values and their std, for [`CAL_COLUMNS`].
#[derive(Clone, Copy, Debug, Default)]
pub struct CalOut {
    pub lever_arm_m: Vector3<f64>,
    pub gnss_time_offset_s: f64,
    pub odo_scale: f64,
    pub baro_offset_m: f64,
    pub mag_heading_offset_rad: f64,
    pub lever_arm_std_m: Vector3<f64>,
    pub gnss_time_offset_std_s: f64,
    pub odo_scale_std: f64,
    pub baro_offset_std_m: f64,
    pub mag_heading_offset_std_rad: f64,
}

/// One row as the writer takes it (the filter's row, flattened to output units here).
#[derive(Clone, Copy, Debug)]
pub struct OutRow {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub v_n: Vector3<f64>,
    pub q_nb: navfuse_core::UnitQuaternion<f64>,
    pub accel_bias: Vector3<f64>,
    pub gyro_bias: Vector3<f64>,
    pub pos_std_m: Vector3<f64>,
    pub vel_std_mps: Vector3<f64>,
    pub att_std_rad: Vector3<f64>,
    pub accel_bias_std: Vector3<f64>,
    pub gyro_bias_std: Vector3<f64>,
    pub gnss_pos_test_ratio: f64,
    pub gnss_vel_test_ratio: f64,
    /// aligning / nominal / dead_reckoning / degraded.
    pub status: &'static str,
    pub cal: CalOut,
}

/// Writes solution rows with shortest round-trip float formatting (ryu).
pub struct SolutionWriter<W: Write> {
    out: W,
    line: Vec<u8>,
    fmt: ryu::Buffer,
    cal_columns: bool,
}

impl<W: Write> SolutionWriter<W> {
    pub fn new(out: W) -> std::io::Result<Self> {
        Self::with_columns(out, false)
    }

    /// The documented columns, plus [`CAL_COLUMNS`] when `calibration` is set.
    pub fn with_columns(mut out: W, calibration: bool) -> std::io::Result<Self> {
        let mut header = COLUMNS.join(",");
        if calibration {
            header.push(',');
            header.push_str(&CAL_COLUMNS.join(","));
        }
        out.write_all(header.as_bytes())?;
        out.write_all(b"\n")?;
        Ok(SolutionWriter {
            out,
            line: Vec::with_capacity(512),
            fmt: ryu::Buffer::new(),
            cal_columns: calibration,
        })
    }

    #[inline]
    fn num(&mut self, x: f64) {
        if x.is_finite() {
            // Round away float noise below the output's meaningful resolution is not done:
            // ryu prints the shortest string that reads back to the same f64.
            self.line
                .extend_from_slice(self.fmt.format_finite(x).as_bytes());
        }
        self.line.push(b',');
    }

    pub fn write(&mut self, r: &OutRow) -> std::io::Result<()> {
        self.line.clear();
        let (roll, pitch, yaw) = euler_from_quat(&r.q_nb);
        self.num(r.t_s);
        self.num(r.lat_rad / DEG);
        self.num(r.lon_rad / DEG);
        self.num(r.height_m);
        for x in r.v_n.iter() {
            self.num(*x);
        }
        for x in [roll, pitch, yaw] {
            self.num(x / DEG);
        }
        for x in r.accel_bias.iter() {
            self.num(*x);
        }
        for x in r.gyro_bias.iter() {
            self.num(*x / DEG_PER_H);
        }
        for x in r.pos_std_m.iter().chain(r.vel_std_mps.iter()) {
            self.num(*x);
        }
        for x in r.att_std_rad.iter() {
            self.num(*x / DEG);
        }
        self.num(r.gnss_pos_test_ratio);
        self.num(r.gnss_vel_test_ratio);
        self.line.extend_from_slice(r.status.as_bytes());
        self.line.push(b',');
        for x in r.accel_bias_std.iter() {
            self.num(*x);
        }
        for x in r.gyro_bias_std.iter() {
            self.num(*x / DEG_PER_H);
        }
        if self.cal_columns {
            let c = &r.cal;
            for x in c.lever_arm_m.iter() {
                self.num(*x);
            }
            self.num(c.gnss_time_offset_s);
            self.num(c.odo_scale);
            self.num(c.baro_offset_m);
            self.num(c.mag_heading_offset_rad / DEG);
            for x in c.lever_arm_std_m.iter() {
                self.num(*x);
            }
            self.num(c.gnss_time_offset_std_s);
            self.num(c.odo_scale_std);
            self.num(c.baro_offset_std_m);
            self.num(c.mag_heading_offset_std_rad / DEG);
        }
        self.line.pop();
        self.line.push(b'\n');
        self.out.write_all(&self.line)
    }

    /// Flush the destination (rows written so far reach it).
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Read a solution CSV back (for evaluate and report). Any trajectory CSV of the column
/// vocabulary reads (see [`csvfmt::read_trajectory`]).
pub fn read(path: &Path) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    csvfmt::read_trajectory(path).map(|t| (t.rows, t.skipped))
}

/// [`read`] over bytes held in memory.
pub fn read_bytes(bytes: &[u8]) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    csvfmt::read_trajectory_bytes(bytes).map(|t| (t.rows, t.skipped))
}
