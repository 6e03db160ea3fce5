//! Writers for the generic CSV format (the gnss-ins-sim layout, degrees at the edge).
//!
//! * `imu.csv`: `t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z`, rates in rad/s and m/s^2.
//!   A row at time `t` holds over `[t, t + dt)`: the increment ending at `t_k` is written at
//!   its interval start `t_{k-1}` as `increment / dt` (the gnss-ins-sim convention), so a
//!   reader rebuilds the increments exactly.
//! * `gnss.csv`: `t_s,lat_deg,lon_deg,height_m[,vel_n,vel_e,vel_d],std_n,std_e,std_d[,std_vn,std_ve,std_vd]`;
//!   the velocity columns appear only when every epoch has a velocity.
//! * `truth.csv`: `t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,roll_deg,pitch_deg,yaw_deg,`
//!   `accel_bias_x,accel_bias_y,accel_bias_z,gyro_bias_x,gyro_bias_y,gyro_bias_z`.
//!
//! Times carry 9 decimals, latitude and longitude 12 (about 0.1 um), rates 12 significant
//! digits: enough that writing and reading back does not limit mechanisation tests.

use crate::sim::{SimRun, TruthRow};
use navfuse_core::units::DEG;
use navfuse_core::{GnssSample, ImuSample};
use std::io::{self, Write};
use std::path::Path;

/// Header of `imu.csv`.
pub const IMU_HEADER: &str = "t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z";
/// Header of `gnss.csv` with velocity.
pub const GNSS_HEADER: &str =
    "t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,std_n,std_e,std_d,std_vn,std_ve,std_vd";
/// Header of `gnss.csv` without velocity.
pub const GNSS_HEADER_NO_VEL: &str = "t_s,lat_deg,lon_deg,height_m,std_n,std_e,std_d";
/// Header of `truth.csv`.
pub const TRUTH_HEADER: &str = "t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,roll_deg,pitch_deg,yaw_deg,accel_bias_x,accel_bias_y,accel_bias_z,gyro_bias_x,gyro_bias_y,gyro_bias_z";

/// Write `imu.csv` (see the module docs for the timing convention).
pub fn write_imu_csv(w: &mut impl Write, imu: &[ImuSample]) -> io::Result<()> {
    writeln!(w, "{IMU_HEADER}")?;
    for s in imu {
        let g = s.omega_ib_b();
        let f = s.f_b();
        writeln!(
            w,
            "{:.9},{:.11e},{:.11e},{:.11e},{:.11e},{:.11e},{:.11e}",
            s.t_s - s.dt_s,
            g.x,
            g.y,
            g.z,
            f.x,
            f.y,
            f.z
        )?;
    }
    Ok(())
}

/// Write `gnss.csv`. A missing std is written as `nan`.
pub fn write_gnss_csv(w: &mut impl Write, gnss: &[GnssSample]) -> io::Result<()> {
    let with_vel = !gnss.is_empty() && gnss.iter().all(|g| g.vel_n_mps.is_some());
    writeln!(
        w,
        "{}",
        if with_vel {
            GNSS_HEADER
        } else {
            GNSS_HEADER_NO_VEL
        }
    )?;
    let nan3 = nalgebra::Vector3::repeat(f64::NAN);
    for g in gnss {
        write!(
            w,
            "{:.9},{:.12},{:.12},{:.6}",
            g.t_s,
            g.lat_rad / DEG,
            g.lon_rad / DEG,
            g.height_m
        )?;
        // An axis the velocity does not measure is left empty (read back as not measured).
        let down = |x: f64, precise: bool| match (g.vel_axes.measures(2), precise) {
            (false, _) => String::new(),
            (true, true) => format!("{x:.6}"),
            (true, false) => format!("{x}"),
        };
        if let (true, Some(v)) = (with_vel, g.vel_n_mps) {
            write!(w, ",{:.6},{:.6},{}", v.x, v.y, down(v.z, true))?;
        }
        let p = g.pos_std_m.unwrap_or(nan3);
        write!(w, ",{},{},{}", p.x, p.y, p.z)?;
        if with_vel {
            let v = g.vel_std_mps.unwrap_or(nan3);
            write!(w, ",{},{},{}", v.x, v.y, down(v.z, false))?;
        }
        writeln!(w)?;
    }
    Ok(())
}

/// Write `truth.csv`.
pub fn write_truth_csv(w: &mut impl Write, truth: &[TruthRow]) -> io::Result<()> {
    writeln!(w, "{TRUTH_HEADER}")?;
    for r in truth {
        writeln!(
            w,
            "{:.9},{:.12},{:.12},{:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}",
            r.t_s,
            r.lat_rad / DEG,
            r.lon_rad / DEG,
            r.height_m,
            r.v_n.x,
            r.v_n.y,
            r.v_n.z,
            r.roll_rad / DEG,
            r.pitch_rad / DEG,
            r.yaw_rad / DEG,
            r.accel_bias_b.x,
            r.accel_bias_b.y,
            r.accel_bias_b.z,
            r.gyro_bias_b.x,
            r.gyro_bias_b.y,
            r.gyro_bias_b.z
        )?;
    }
    Ok(())
}

impl SimRun {
    /// Write `imu.csv`, `gnss.csv` (only when there are GNSS epochs) and `truth.csv` into
    /// `dir`, which must exist.
    pub fn write_csv_dir(&self, dir: &Path) -> io::Result<()> {
        let open = |name: &str| -> io::Result<io::BufWriter<std::fs::File>> {
            Ok(io::BufWriter::new(std::fs::File::create(dir.join(name))?))
        };
        let mut w = open("imu.csv")?;
        write_imu_csv(&mut w, &self.imu)?;
        w.flush()?;
        if !self.gnss.is_empty() {
            let mut w = open("gnss.csv")?;
            write_gnss_csv(&mut w, &self.gnss)?;
            w.flush()?;
        }
        let mut w = open("truth.csv")?;
        write_truth_csv(&mut w, &self.truth)?;
        w.flush()
    }
}
