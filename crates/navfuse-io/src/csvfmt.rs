//! The generic CSV formats, columns found by header name in the one vocabulary of
//! [`crate::columns`] (canonical names and their aliases; extra columns are ignored):
//! - `imu.csv`: time, `gyro_x, gyro_y, gyro_z` (rad/s), `accel_x, accel_y, accel_z` (m/s^2);
//!   rates, by default each row holding over `[t_k, t_k+1)` (see [`RateHold`]);
//! - `gnss.csv`: time, `lat_deg, lon_deg`, a height (`height_m`, or `alt_m`), optional NED
//!   velocity, position and velocity std, `fix_type, num_sats, hdop`; a row with north and
//!   east velocity but no down (column absent or cell empty) has a horizontal-only velocity
//!   ([`VelAxes::Horizontal`]; its down std is not read);
//! - `odo.csv`: time, `speed_mps` (wheel speed, forward);
//! - trajectories (truth, an onboard estimate, a solution): time, `lat_deg, lon_deg`,
//!   optional height (`height_m`, or `alt_m` on another datum: see [`Vertical`]), velocity,
//!   roll/pitch/yaw, accel and gyro bias, position/velocity/attitude std.
//!
//! Time may be written `time_s` (navfuse's writers) or `t_s` (the simulator, gnss-ins-sim and
//! the log exports); every alias and its unit is listed in [`crate::columns`].

use crate::columns::{self, Found, Quantity, Vertical};
use crate::error::{ReadError, SkipLog};
use crate::trajectory::{Trajectory, TrajectoryRow};
use nalgebra::Vector3;
use navfuse_core::{GnssFix, GnssHeading, GnssSample, ImuSample, OdoSample, VelAxes};
use std::path::{Path, PathBuf};

/// Which interval a rate row describes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RateHold {
    /// Row k holds over `[t_k, t_k+1)` (simulators such as gnss-ins-sim).
    #[default]
    Forward,
    /// Row k is the mean over `(t_k-1, t_k]` (autopilot logs, integrating IMUs).
    Backward,
}

/// Column lookup by quantity; values come back in SI.
struct Columns {
    idx: Vec<Option<Found>>,
    names: Vec<Quantity>,
}

impl Columns {
    fn new(headers: &csv::StringRecord, names: &[Quantity]) -> Self {
        let idx = names.iter().map(|q| q.find(headers.iter())).collect();
        Columns {
            idx,
            names: names.to_vec(),
        }
    }

    /// The first `upto` quantities must all be there.
    fn require(&self, upto: usize, path: &Path) -> Result<(), ReadError> {
        let missing: Vec<String> = (0..upto)
            .filter(|&i| self.idx[i].is_none())
            .map(|i| self.names[i].describe())
            .collect();
        if missing.is_empty() {
            Ok(())
        } else {
            Err(ReadError::Format {
                path: path.to_path_buf(),
                msg: format!("missing column(s) {}", missing.join(", ")),
            })
        }
    }

    fn has(&self, i: usize) -> bool {
        self.idx[i].is_some()
    }

    /// The name of quantity `i` as the file writes it (the canonical one when absent).
    fn name(&self, i: usize) -> &'static str {
        self.idx[i].map_or(self.names[i].canonical(), |f| f.name)
    }

    /// Value of quantity `i` in SI; `Ok(None)` when the column is absent or the cell empty.
    fn get(&self, rec: &csv::ByteRecord, i: usize) -> Result<Option<f64>, String> {
        let Some(found) = self.idx[i] else {
            return Ok(None);
        };
        let c = found.index;
        let Some(cell) = rec.get(c) else {
            return Err(format!("row has no column {}", c + 1));
        };
        let s = std::str::from_utf8(cell)
            .map_err(|_| "not UTF-8".to_string())?
            .trim();
        if s.is_empty() {
            return Ok(None);
        }
        s.parse::<f64>()
            .map(|x| Some(x * found.to_si))
            .map_err(|_| format!("column {} is not a number: {s:?}", c + 1))
    }

    /// Value of quantity `i`, which must be in the row.
    fn req(&self, rec: &csv::ByteRecord, i: usize) -> Result<f64, String> {
        self.get(rec, i)?
            .ok_or_else(|| format!("empty {}", self.name(i)))
    }

    fn vec3(&self, rec: &csv::ByteRecord, i: usize) -> Result<Option<Vector3<f64>>, String> {
        match (
            self.get(rec, i)?,
            self.get(rec, i + 1)?,
            self.get(rec, i + 2)?,
        ) {
            (Some(a), Some(b), Some(c)) => Ok(Some(Vector3::new(a, b, c))),
            _ => Ok(None),
        }
    }
}

type CsvReader = csv::Reader<Box<dyn std::io::BufRead + Send>>;

/// Where a CSV comes from: a file (plain or gzip) or bytes in memory.
#[derive(Clone, Copy)]
enum Input<'a> {
    File(&'a Path),
    Bytes(&'a [u8]),
}

impl Input<'_> {
    fn path(&self) -> &Path {
        match self {
            Input::File(p) => p,
            Input::Bytes(_) => Path::new(crate::MEMORY),
        }
    }
}

fn open_csv(input: Input) -> Result<(CsvReader, csv::StringRecord), ReadError> {
    let path = input.path();
    let inner: Box<dyn std::io::BufRead + Send> = match input {
        Input::File(p) => crate::text::open(p)?,
        Input::Bytes(b) => Box::new(std::io::BufReader::new(crate::text::from_bytes(b))),
    };
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(inner);
    let headers = rdr
        .headers()
        .map_err(|e| ReadError::Format {
            path: path.to_path_buf(),
            msg: format!("cannot read the header row: {e}"),
        })?
        .clone();
    Ok((rdr, headers))
}

/// The columns of `imu.csv`, in the order the readers index them (also the Python binding's).
pub const IMU_COLS: [Quantity; 7] = [
    columns::TIME,
    columns::GYRO[0],
    columns::GYRO[1],
    columns::GYRO[2],
    columns::ACCEL[0],
    columns::ACCEL[1],
    columns::ACCEL[2],
];

/// Snapshot rates -> increments under a [`RateHold`] rule. The first sample only fixes the
/// start time; a time that does not advance gives a zero-length sample (so the navigator sees
/// and counts the fault), and one far back (a clock restart) starts afresh. Shared by the CSV
/// file reader and the live IMU sources.
#[derive(Debug, Default)]
pub struct RateSampler {
    hold: RateHold,
    prev: Option<(f64, Vector3<f64>, Vector3<f64>)>,
}

impl RateSampler {
    pub fn new(hold: RateHold) -> Self {
        RateSampler { hold, prev: None }
    }

    /// The sample ending at `t`, for rates `w` (rad/s) and `f` (m/s^2) measured at `t`.
    pub fn push(&mut self, t: f64, w: Vector3<f64>, f: Vector3<f64>) -> ImuSample {
        let Some((t0, w0, f0)) = self.prev else {
            self.prev = Some((t, w, f));
            return ImuSample {
                t_s: t,
                dt_s: 0.0,
                dtheta_b: Vector3::zeros(),
                dvel_b: Vector3::zeros(),
            };
        };
        // Negated so that a NaN time is a time fault too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(t > t0) {
            if t < t0 - crate::NEW_SEGMENT_BACKSTEP_S {
                // A clock restart: this row starts a new segment.
                self.prev = Some((t, w, f));
            }
            return ImuSample {
                t_s: t,
                dt_s: 0.0,
                dtheta_b: w * 0.0,
                dvel_b: f * 0.0,
            };
        }
        self.prev = Some((t, w, f));
        let (w, f) = match self.hold {
            RateHold::Forward => (w0, f0),
            RateHold::Backward => (w, f),
        };
        ImuSample::from_rates(t, t - t0, w, f)
    }
}

/// Streams IMU rows from a CSV as increments. The first sample only fixes the start time.
pub struct ImuCsvReader {
    rdr: CsvReader,
    cols: Columns,
    path: PathBuf,
    rates: RateSampler,
    rec: csv::ByteRecord,
    pub skipped: SkipLog,
}

impl ImuCsvReader {
    pub fn open(path: &Path, hold: RateHold) -> Result<Self, ReadError> {
        Self::from_input(Input::File(path), hold)
    }

    /// The same reader over bytes held in memory (plain or gzip).
    pub fn from_bytes(bytes: &[u8], hold: RateHold) -> Result<Self, ReadError> {
        Self::from_input(Input::Bytes(bytes), hold)
    }

    fn from_input(input: Input, hold: RateHold) -> Result<Self, ReadError> {
        let path = input.path();
        let (rdr, headers) = open_csv(input)?;
        let cols = Columns::new(&headers, &IMU_COLS);
        cols.require(7, path)?;
        Ok(ImuCsvReader {
            rdr,
            cols,
            path: path.to_path_buf(),
            rates: RateSampler::new(hold),
            rec: csv::ByteRecord::new(),
            skipped: SkipLog::default(),
        })
    }

    fn parse(&self) -> Result<(f64, Vector3<f64>, Vector3<f64>), String> {
        let t = self.cols.req(&self.rec, 0)?;
        let w = self.cols.vec3(&self.rec, 1)?.ok_or("empty gyro cell")?;
        let f = self.cols.vec3(&self.rec, 4)?.ok_or("empty accel cell")?;
        Ok((t, w, f))
    }
}

impl Iterator for ImuCsvReader {
    type Item = Result<ImuSample, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.rdr.read_byte_record(&mut self.rec) {
                Ok(true) => {}
                Ok(false) => return None,
                Err(e) => {
                    let line = e.position().map_or(0, |p| p.line());
                    return Some(Err(ReadError::Parse {
                        path: self.path.clone(),
                        line,
                        msg: e.to_string(),
                    }));
                }
            }
            let line = self.rec.position().map_or(0, |p| p.line());
            let (t, w, f) = match self.parse() {
                Ok(v) => v,
                Err(msg) => {
                    let p = &self.path;
                    self.skipped
                        .push(|| format!("{}:{line}: {msg}", p.display()));
                    continue;
                }
            };
            return Some(Ok(self.rates.push(t, w, f)));
        }
    }
}

/// Parse every record of `rdr` with `row`: a broken CSV structure is an error naming the line,
/// a row that does not parse is skipped and logged with its line.
fn for_each_record<T, R: std::io::Read>(
    path: &Path,
    rdr: &mut csv::Reader<R>,
    mut row: impl FnMut(&csv::ByteRecord) -> Result<T, String>,
) -> Result<(Vec<T>, SkipLog), ReadError> {
    let mut out = Vec::new();
    let mut skipped = SkipLog::default();
    let mut rec = csv::ByteRecord::new();
    loop {
        match rdr.read_byte_record(&mut rec) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => {
                let line = e.position().map_or(0, |p| p.line());
                return Err(ReadError::Parse {
                    path: path.to_path_buf(),
                    line,
                    msg: e.to_string(),
                });
            }
        }
        let line = rec.position().map_or(0, |p| p.line());
        match row(&rec) {
            Ok(r) => out.push(r),
            Err(msg) => skipped.push(|| format!("{}:{line}: {msg}", path.display())),
        }
    }
    Ok((out, skipped))
}

/// The columns of `odo.csv`, in the order the reader indexes them.
pub const ODO_COLS: [Quantity; 2] = [columns::TIME, columns::SPEED];

/// Read a whole wheel-speed CSV. Rows with a non-finite value are skipped and counted.
pub fn read_odometer(path: &Path) -> Result<(Vec<OdoSample>, SkipLog), ReadError> {
    odometer(Input::File(path))
}

/// [`read_odometer`] over bytes held in memory.
pub fn read_odometer_bytes(bytes: &[u8]) -> Result<(Vec<OdoSample>, SkipLog), ReadError> {
    odometer(Input::Bytes(bytes))
}

fn odometer(input: Input) -> Result<(Vec<OdoSample>, SkipLog), ReadError> {
    let path = input.path();
    let (mut rdr, headers) = open_csv(input)?;
    let cols = Columns::new(&headers, &ODO_COLS);
    cols.require(2, path)?;
    for_each_record(path, &mut rdr, |rec| -> Result<OdoSample, String> {
        let req = |i| {
            cols.req(rec, i).and_then(|v: f64| {
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(format!("non-finite {}", cols.name(i)))
                }
            })
        };
        Ok(OdoSample {
            t_s: req(0)?,
            speed_mps: req(1)?,
        })
    })
}

/// The columns of `gnss.csv`, in the order the reader indexes them.
pub const GNSS_COLS: [Quantity; 19] = [
    columns::TIME,
    columns::LAT,
    columns::LON,
    columns::VEL[0],
    columns::VEL[1],
    columns::VEL[2],
    columns::POS_STD[0],
    columns::POS_STD[1],
    columns::POS_STD[2],
    columns::VEL_STD[0],
    columns::VEL_STD[1],
    columns::VEL_STD[2],
    columns::FIX_TYPE,
    columns::NUM_SATS,
    columns::HDOP,
    columns::HEIGHT,
    columns::ALT,
    columns::HEADING,
    columns::HEADING_STD,
];

/// Read a whole GNSS CSV.
pub fn read_gnss(path: &Path) -> Result<(Vec<GnssSample>, SkipLog), ReadError> {
    gnss(Input::File(path))
}

/// [`read_gnss`] over bytes held in memory.
pub fn read_gnss_bytes(bytes: &[u8]) -> Result<(Vec<GnssSample>, SkipLog), ReadError> {
    gnss(Input::Bytes(bytes))
}

fn gnss(input: Input) -> Result<(Vec<GnssSample>, SkipLog), ReadError> {
    let path = input.path();
    let (mut rdr, headers) = open_csv(input)?;
    let cols = Columns::new(&headers, &GNSS_COLS);
    cols.require(3, path)?;
    // A fix needs a height: the ellipsoidal one, else the altitude the receiver gives.
    let height = if cols.has(15) {
        15
    } else if cols.has(16) {
        16
    } else {
        return Err(ReadError::Format {
            path: path.to_path_buf(),
            msg: format!(
                "missing column(s) {}, or {}",
                columns::HEIGHT.describe(),
                columns::ALT.describe()
            ),
        });
    };
    for_each_record(path, &mut rdr, |rec| -> Result<GnssSample, String> {
        let small = |i| {
            cols.get(rec, i).map(|v| {
                v.filter(|x| x.is_finite() && *x >= 0.0 && *x < 256.0)
                    .map(|x| x as u8)
            })
        };
        // North and east without down: a horizontal-only velocity, nothing made up for down.
        let horizontal = |i| -> Result<Option<Vector3<f64>>, String> {
            Ok(match (cols.get(rec, i)?, cols.get(rec, i + 1)?) {
                (Some(n), Some(e)) => Some(Vector3::new(n, e, 0.0)),
                _ => None,
            })
        };
        let (vel_n_mps, vel_std_mps, vel_axes) = match cols.vec3(rec, 3)? {
            Some(v) => (Some(v), cols.vec3(rec, 9)?, VelAxes::Ned),
            None => match horizontal(3)? {
                Some(v) => (Some(v), horizontal(9)?, VelAxes::Horizontal),
                None => (None, None, VelAxes::Ned),
            },
        };
        Ok(GnssSample {
            t_s: cols.req(rec, 0)?,
            lat_rad: cols.req(rec, 1)?,
            lon_rad: cols.req(rec, 2)?,
            height_m: cols.req(rec, height)?,
            vel_n_mps,
            pos_std_m: cols.vec3(rec, 6)?,
            vel_std_mps,
            vel_axes,
            fix: GnssFix {
                fix_type: small(12)?,
                num_sats: small(13)?,
                hdop: cols.get(rec, 14)?,
            },
            heading: heading(cols.get(rec, 17)?, cols.get(rec, 18)?)?,
        })
    })
}

/// The dual-antenna heading of a `gnss.csv` row: an empty cell (or `nan`) is an epoch
/// without one; a std needs a heading and must be positive. (Also the Python binding's
/// reading of the same columns.)
pub fn heading(h: Option<f64>, std: Option<f64>) -> Result<Option<GnssHeading>, String> {
    let h = h.filter(|x| !x.is_nan());
    let std = std.filter(|x| !x.is_nan());
    match (h, std) {
        (None, None) => Ok(None),
        (None, Some(_)) => Err(format!(
            "{} without {}",
            columns::HEADING_STD.canonical(),
            columns::HEADING.canonical()
        )),
        (Some(h), _) if !h.is_finite() => {
            Err(format!("non-finite {}", columns::HEADING.canonical()))
        }
        (Some(_), Some(s)) if !(s.is_finite() && s > 0.0) => Err(format!(
            "{} must be positive, got {s}",
            columns::HEADING_STD.canonical()
        )),
        (Some(h), s) => Ok(Some(GnssHeading::baseline(
            navfuse_core::wgs84::wrap_pi(h),
            s,
        ))),
    }
}

/// The quantities of a trajectory CSV, in the order [`trajectory`] reads them.
const TRAJECTORY_COLS: [Quantity; 26] = [
    columns::TIME,
    columns::LAT,
    columns::LON,
    columns::VEL[0],
    columns::VEL[1],
    columns::VEL[2],
    columns::RPY[0],
    columns::RPY[1],
    columns::RPY[2],
    columns::ACCEL_BIAS[0],
    columns::ACCEL_BIAS[1],
    columns::ACCEL_BIAS[2],
    columns::GYRO_BIAS[0],
    columns::GYRO_BIAS[1],
    columns::GYRO_BIAS[2],
    columns::POS_STD[0],
    columns::POS_STD[1],
    columns::POS_STD[2],
    columns::VEL_STD[0],
    columns::VEL_STD[1],
    columns::VEL_STD[2],
    columns::ATT_STD[0],
    columns::ATT_STD[1],
    columns::ATT_STD[2],
    columns::HEIGHT,
    columns::ALT,
];

/// Read a reference trajectory CSV (truth or an exported onboard estimate).
pub fn read_truth(path: &Path) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    read_trajectory(path).map(|t| (t.rows, t.skipped))
}

/// [`read_truth`] over bytes held in memory.
pub fn read_truth_bytes(bytes: &[u8]) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    read_trajectory_bytes(bytes).map(|t| (t.rows, t.skipped))
}

/// Read any trajectory CSV: a solution, a truth, an onboard estimate, in any of the
/// vocabulary's names. Time, latitude and longitude are required; a row without them is
/// skipped. The height is optional (`NaN` where absent): [`Trajectory::vertical`] says which
/// one the file has.
pub fn read_trajectory(path: &Path) -> Result<Trajectory, ReadError> {
    trajectory(Input::File(path))
}

/// [`read_trajectory`] over bytes held in memory.
pub fn read_trajectory_bytes(bytes: &[u8]) -> Result<Trajectory, ReadError> {
    trajectory(Input::Bytes(bytes))
}

fn trajectory(input: Input) -> Result<Trajectory, ReadError> {
    let path = input.path();
    let (mut rdr, headers) = open_csv(input)?;
    let cols = Columns::new(&headers, &TRAJECTORY_COLS);
    cols.require(3, path)?;
    let (vertical, height) = if cols.has(24) {
        (Vertical::Ellipsoid, Some(24))
    } else if cols.has(25) {
        (Vertical::OtherDatum, Some(25))
    } else {
        (Vertical::None, None)
    };
    let (rows, skipped) =
        for_each_record(path, &mut rdr, |rec| -> Result<TrajectoryRow, String> {
            Ok(TrajectoryRow {
                t_s: cols.req(rec, 0)?,
                lat_rad: cols.req(rec, 1)?,
                lon_rad: cols.req(rec, 2)?,
                height_m: match height {
                    Some(i) => cols.get(rec, i)?.unwrap_or(f64::NAN),
                    None => f64::NAN,
                },
                vel_n_mps: cols.vec3(rec, 3)?,
                rpy_rad: cols.vec3(rec, 6)?,
                accel_bias_mps2: cols.vec3(rec, 9)?,
                gyro_bias_radps: cols.vec3(rec, 12)?,
                pos_std_m: cols.vec3(rec, 15)?,
                vel_std_mps: cols.vec3(rec, 18)?,
                att_std_rad: cols.vec3(rec, 21)?,
            })
        })?;
    Ok(Trajectory {
        rows,
        skipped,
        vertical,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::units::{DEG, DEG_PER_H};

    /// The header of the shipped onboard estimates (PX4 / ArduPilot exports): `t_s`, `alt_m`,
    /// `vn_mps`, attitude in radians; rows before the first fix have no position.
    #[test]
    fn reads_an_onboard_estimate_export() {
        let text = b"t_s,lat_deg,lon_deg,alt_m,vn_mps,ve_mps,vd_mps,roll_rad,pitch_rad,yaw_rad\n\
                     0.5,,,,0.1,0.2,0.3,0.01,0.02,0.03\n\
                     1.0,47.5,8.5,423.5,1,2,3,0.1,0.2,-1.4\n";
        let t = read_trajectory_bytes(text).expect("reads");
        assert_eq!(t.vertical, Vertical::OtherDatum);
        assert_eq!(t.rows.len(), 1);
        assert_eq!(t.skipped.count, 1, "the row without a position");
        let r = &t.rows[0];
        assert_eq!((r.t_s, r.height_m), (1.0, 423.5));
        assert!((r.lat_rad - 47.5 * DEG).abs() < 1e-15);
        assert_eq!(r.vel_n_mps, Some(Vector3::new(1.0, 2.0, 3.0)));
        assert_eq!(r.rpy_rad, Some(Vector3::new(0.1, 0.2, -1.4)));
    }

    /// A reference without any height reads, for horizontal-only scoring.
    #[test]
    fn a_reference_without_height_reads() {
        let t = read_trajectory_bytes(b"time_s,lat_deg,lon_deg\n0,1,2\n1,1,2\n").expect("reads");
        assert_eq!(t.vertical, Vertical::None);
        assert_eq!(t.rows.len(), 2);
        assert!(t.rows[0].height_m.is_nan());
        // An empty height cell is no height for that row only.
        let t =
            read_trajectory_bytes(b"t_s,lat_deg,lon_deg,alt_m\n0,1,2,\n1,1,2,5\n").expect("reads");
        assert_eq!(t.rows.len(), 2);
        assert!(t.rows[0].height_m.is_nan());
        assert_eq!(t.rows[1].height_m, 5.0);
        let e = read_trajectory_bytes(b"t_s,lat_deg\n0,1\n").expect_err("no longitude");
        assert!(
            e.to_string().contains("missing column(s) lon_deg (or lon)"),
            "{e}"
        );
    }

    /// The simulator's truth (gnss-ins-sim names, gyro bias in rad/s) and the solution's
    /// columns (deg/h) give the same rows.
    #[test]
    fn simulator_and_solution_names_agree() {
        let sim = b"t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,roll_deg,pitch_deg,yaw_deg,\
accel_bias_x,accel_bias_y,accel_bias_z,gyro_bias_x,gyro_bias_y,gyro_bias_z\n\
1,30,114,20,1,2,3,4,5,6,0.1,0.2,0.3,0.0001,0.0002,0.0003\n";
        let b = [0.0001, 0.0002, 0.0003].map(|x| x / DEG_PER_H);
        let sol = format!(
            "time_s,lat_deg,lon_deg,height_m,vel_n_mps,vel_e_mps,vel_d_mps,roll_deg,pitch_deg,\
yaw_deg,accel_bias_x_mps2,accel_bias_y_mps2,accel_bias_z_mps2,gyro_bias_x_dph,gyro_bias_y_dph,\
gyro_bias_z_dph\n1,30,114,20,1,2,3,4,5,6,0.1,0.2,0.3,{},{},{}\n",
            b[0], b[1], b[2]
        );
        let a = read_trajectory_bytes(sim).expect("sim").rows[0];
        let s = read_trajectory_bytes(sol.as_bytes()).expect("sol").rows[0];
        let (ga, gs) = (a.gyro_bias_radps.expect("a"), s.gyro_bias_radps.expect("s"));
        assert!((ga - gs).norm() < 1e-15, "{ga} {gs}");
        assert_eq!(a.rpy_rad, s.rpy_rad);
        assert_eq!(a.vel_n_mps, s.vel_n_mps);
        assert_eq!(a.accel_bias_mps2, s.accel_bias_mps2);
    }

    /// The log exports' GNSS and IMU names.
    #[test]
    fn reads_log_export_gnss_and_imu() {
        let gps = b"t_s,lat_deg,lon_deg,alt_m,vn_mps,ve_mps,vd_mps,fix_type,hdop,eph_m,nsat\n\
                    86.7,-15.84,-47.92,1029.8,1.0,0,-2.4,3,0.9,,8\n";
        let (g, skipped) = read_gnss_bytes(gps).expect("gnss");
        assert_eq!(skipped.count, 0);
        assert_eq!(g[0].height_m, 1029.8);
        assert_eq!(g[0].vel_n_mps, Some(Vector3::new(1.0, 0.0, -2.4)));
        assert_eq!((g[0].fix.fix_type, g[0].fix.num_sats), (Some(3), Some(8)));
        let imu = b"t_s,gx_rads,gy_rads,gz_rads,ax_mps2,ay_mps2,az_mps2\n\
                    0,0,0,0.1,0,0,-9.8\n0.01,0,0,0.1,0,0,-9.8\n";
        let s: Vec<ImuSample> = ImuCsvReader::from_bytes(imu, RateHold::Forward)
            .expect("imu")
            .collect::<Result<_, _>>()
            .expect("rows");
        assert_eq!(s.len(), 2);
        assert!((s[1].dtheta_b.z - 0.001).abs() < 1e-12);
        let e = read_gnss_bytes(b"t_s,lat_deg,lon_deg\n0,1,2\n").expect_err("no height");
        assert!(e.to_string().contains("height_m"), "{e}");
    }

    /// What the trajectory writer writes, every trajectory reader reads back.
    #[test]
    fn written_trajectories_read_back() {
        let rows: Vec<TrajectoryRow> = (0..3)
            .map(|k| TrajectoryRow {
                t_s: 1.7e9 + k as f64 * 0.1,
                lat_rad: 47.0 * DEG,
                lon_rad: 8.0 * DEG,
                height_m: 400.0 + k as f64,
                vel_n_mps: (k > 0).then(|| Vector3::new(1.0, 2.0, 3.0)),
                rpy_rad: Some(Vector3::new(0.1, -0.2, 3.0)),
                ..TrajectoryRow::default()
            })
            .collect();
        for v in [Vertical::Ellipsoid, Vertical::OtherDatum, Vertical::None] {
            let mut buf = Vec::new();
            crate::trajectory::write_csv(&mut buf, &rows, v).expect("write");
            let t = read_trajectory_bytes(&buf).expect("read");
            assert_eq!(t.vertical, v);
            assert_eq!(t.rows.len(), 3);
            for (a, b) in rows.iter().zip(&t.rows) {
                assert_eq!(a.t_s, b.t_s);
                assert!((a.lat_rad - b.lat_rad).abs() < 1e-15);
                assert_eq!(a.vel_n_mps, b.vel_n_mps);
                let (ra, rb) = (a.rpy_rad.expect("a"), b.rpy_rad.expect("b"));
                assert!((ra - rb).norm() < 1e-15);
                if v == Vertical::None {
                    assert!(b.height_m.is_nan());
                } else {
                    assert_eq!(a.height_m, b.height_m);
                }
            }
        }
    }

    /// Issue 25, item 11: a row without `vel_d` measures north and east only; it is not read
    /// as a down velocity of 0.
    #[test]
    fn issue_25_gnss_rows_without_vel_d_are_horizontal_only() {
        let text = "t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,std_vn,std_ve,std_vd\n\
                    0,37,-122,10,1,2,-0.5,0.1,0.1,0.2\n\
                    1,37,-122,10,1,2,,0.1,0.1,\n\
                    2,37,-122,10,,,,,,\n";
        let (g, skipped) = read_gnss_bytes(text.as_bytes()).expect("gnss");
        assert_eq!(skipped.count, 0);
        assert_eq!(g[0].vel_axes, VelAxes::Ned);
        assert_eq!(g[0].vel_ned_mps(), Some(Vector3::new(1.0, 2.0, -0.5)));
        assert_eq!(g[1].vel_axes, VelAxes::Horizontal);
        assert_eq!(g[1].vel_ned_mps(), None);
        assert_eq!(g[1].vel_n_mps.map(|v| (v.x, v.y)), Some((1.0, 2.0)));
        assert_eq!(g[1].vel_std_mps.map(|v| (v.x, v.y)), Some((0.1, 0.1)));
        assert_eq!(g[2].vel_n_mps, None);
        // Without the column at all.
        let text = "t_s,lat_deg,lon_deg,height_m,vel_n,vel_e\n0,37,-122,10,3,4\n";
        let (g, _) = read_gnss_bytes(text.as_bytes()).expect("gnss");
        assert_eq!(g[0].vel_axes, VelAxes::Horizontal);
    }

    /// Issue 24: `heading_deg` / `heading_std_deg` (or in radians) give the epoch a
    /// dual-antenna heading; an empty cell or `nan` is an epoch without one; a std without a
    /// heading, or not positive, skips the row with its line.
    #[test]
    fn issue_24_gnss_heading_columns() {
        let text = "t_s,lat_deg,lon_deg,height_m,heading_deg,heading_std_deg\n\
                    0,37,-122,10,359.5,0.3\n\
                    1,37,-122,10,90,\n\
                    2,37,-122,10,,\n\
                    3,37,-122,10,nan,nan\n\
                    4,37,-122,10,,0.3\n\
                    5,37,-122,10,10,-1\n";
        let (g, skipped) = read_gnss_bytes(text.as_bytes()).expect("gnss");
        assert_eq!(g.len(), 4);
        let h0 = g[0].heading.expect("heading");
        assert!(
            (h0.heading_rad - (-0.5 * DEG)).abs() < 1e-12,
            "wrapped: {}",
            h0.heading_rad
        );
        assert!((h0.std_rad.expect("std") - 0.3 * DEG).abs() < 1e-15);
        assert!(h0.valid && h0.of == navfuse_core::HeadingOf::Baseline);
        let h1 = g[1].heading.expect("heading");
        assert!((h1.heading_rad - 90.0 * DEG).abs() < 1e-12 && h1.std_rad.is_none());
        assert_eq!(g[2].heading, None);
        assert_eq!(g[3].heading, None);
        assert_eq!(skipped.count, 2);
        assert!(
            skipped.first[0].contains(":6:")
                && skipped.first[0].contains("heading_std_deg without heading_deg"),
            "{:?}",
            skipped.first
        );
        assert!(
            skipped.first[1].contains(":7:") && skipped.first[1].contains("must be positive"),
            "{:?}",
            skipped.first
        );
        let text = "t_s,lat_deg,lon_deg,height_m,heading_rad\n0,37,-122,10,1.5\n";
        let (g, _) = read_gnss_bytes(text.as_bytes()).expect("gnss");
        assert!((g[0].heading.expect("heading").heading_rad - 1.5).abs() < 1e-15);
    }
}
