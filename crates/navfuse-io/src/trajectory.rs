//! A trajectory row as read back from a solution or a reference (truth, onboard estimate),
//! and the writer of a bare trajectory (an onboard estimate) in the solution's columns.

use crate::columns::Vertical;
use crate::SkipLog;
use nalgebra::Vector3;
use navfuse_core::units::DEG;
use std::io::Write;

/// A whole trajectory file as read.
#[derive(Clone, Debug)]
pub struct Trajectory {
    pub rows: Vec<TrajectoryRow>,
    /// Rows that could not be read (no time or position, a cell that is not a number).
    pub skipped: SkipLog,
    /// Which vertical the file carries; `height_m` of the rows is `NaN` without one.
    pub vertical: Vertical,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrajectoryRow {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Height (m) in the file's [`Vertical`]; `NaN` when the file or the row has none.
    pub height_m: f64,
    pub vel_n_mps: Option<Vector3<f64>>,
    /// Roll, pitch, yaw (rad).
    pub rpy_rad: Option<Vector3<f64>>,
    pub accel_bias_mps2: Option<Vector3<f64>>,
    pub gyro_bias_radps: Option<Vector3<f64>>,
    pub pos_std_m: Option<Vector3<f64>>,
    pub vel_std_mps: Option<Vector3<f64>>,
    pub att_std_rad: Option<Vector3<f64>>,
}

impl TrajectoryRow {
    /// A solution row as the trajectory readers read it back from the solution CSV: a vector
    /// with a non-finite element is absent, as its empty cells are. Lets a command score a
    /// replay's rows in memory instead of through a file.
    pub fn from_solution(r: &crate::solution::OutRow) -> Self {
        let (roll, pitch, yaw) = navfuse_core::rotation::euler_from_quat(&r.q_nb);
        let finite = |v: Vector3<f64>| v.iter().all(|x| x.is_finite()).then_some(v);
        TrajectoryRow {
            t_s: r.t_s,
            lat_rad: r.lat_rad,
            lon_rad: r.lon_rad,
            height_m: r.height_m,
            vel_n_mps: finite(r.v_n),
            rpy_rad: finite(Vector3::new(roll, pitch, yaw)),
            accel_bias_mps2: finite(r.accel_bias),
            gyro_bias_radps: finite(r.gyro_bias),
            pos_std_m: finite(r.pos_std_m),
            vel_std_mps: finite(r.vel_std_mps),
            att_std_rad: finite(r.att_std_rad),
        }
    }
}

/// Write `rows` as a trajectory CSV in the solution's column names (the first ten of
/// [`crate::solution::COLUMNS`]): `time_s, lat_deg, lon_deg`, the height as `height_m`, or as
/// `alt_m` when it is on [`Vertical::OtherDatum`] (no height column for [`Vertical::None`]),
/// NED velocity and roll/pitch/yaw in degrees. Unknown values are empty cells. Every
/// trajectory reader takes the file back.
pub fn write_csv(
    mut out: impl Write,
    rows: &[TrajectoryRow],
    vertical: Vertical,
) -> std::io::Result<()> {
    let cols = crate::solution::COLUMNS;
    let mut header: Vec<&str> = cols[..3].to_vec();
    match vertical {
        Vertical::Ellipsoid => header.push(crate::columns::HEIGHT.canonical()),
        Vertical::OtherDatum => header.push(crate::columns::ALT.canonical()),
        Vertical::None => {}
    }
    header.extend(&cols[4..10]);
    writeln!(out, "{}", header.join(","))?;
    let mut fmt = ryu::Buffer::new();
    let mut line = String::with_capacity(160);
    for r in rows {
        line.clear();
        let mut num = |x: f64, line: &mut String| {
            if x.is_finite() {
                line.push_str(fmt.format_finite(x));
            }
            line.push(',');
        };
        num(r.t_s, &mut line);
        num(r.lat_rad / DEG, &mut line);
        num(r.lon_rad / DEG, &mut line);
        if vertical != Vertical::None {
            num(r.height_m, &mut line);
        }
        for k in 0..3 {
            num(r.vel_n_mps.map_or(f64::NAN, |v| v[k]), &mut line);
        }
        for k in 0..3 {
            num(r.rpy_rad.map_or(f64::NAN, |a| a[k] / DEG), &mut line);
        }
        line.pop();
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    out.flush()
}
