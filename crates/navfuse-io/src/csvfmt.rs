//! The generic CSV formats, columns found by header name (extra columns are ignored):
//! - `imu.csv`: `t_s, gyro_x, gyro_y, gyro_z` (rad/s), `accel_x, accel_y, accel_z` (m/s^2);
//!   rates, by default each row holding over `[t_k, t_k+1)` (see [`RateHold`]);
//! - `gnss.csv`: `t_s, lat_deg, lon_deg, height_m`, optional `vel_n, vel_e, vel_d` (m/s),
//!   `std_n, std_e, std_d` (m), `std_vn, std_ve, std_vd` (m/s), `fix_type, num_sats, hdop`;
//!   a row with `vel_n, vel_e` but no `vel_d` (column absent or cell empty) has a
//!   horizontal-only velocity ([`VelAxes::Horizontal`]; its `std_vd` is not read);
//! - `odo.csv`: `t_s, speed_mps` (wheel speed, forward);
//! - `truth.csv` / reference: `t_s, lat_deg, lon_deg, height_m`, optional velocity,
//!   `roll_deg, pitch_deg, yaw_deg`, `accel_bias_x..z` (m/s^2), `gyro_bias_x..z` (rad/s).

use crate::error::{ReadError, SkipLog};
use crate::trajectory::TrajectoryRow;
use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_core::{GnssFix, GnssSample, ImuSample, OdoSample, VelAxes};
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

/// Column lookup by header name.
struct Columns {
    idx: Vec<Option<usize>>,
}

impl Columns {
    fn new(headers: &csv::StringRecord, names: &[&str]) -> Self {
        let idx = names
            .iter()
            .map(|n| {
                headers
                    .iter()
                    .position(|h| h.trim().eq_ignore_ascii_case(n))
            })
            .collect();
        Columns { idx }
    }

    fn require(&self, names: &[&str], upto: usize, path: &Path) -> Result<(), ReadError> {
        let missing: Vec<&str> = (0..upto)
            .filter(|&i| self.idx[i].is_none())
            .map(|i| names[i])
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

    /// Value of column `i`; `Ok(None)` when the column is absent or the cell empty.
    fn get(&self, rec: &csv::ByteRecord, i: usize) -> Result<Option<f64>, String> {
        let Some(c) = self.idx[i] else {
            return Ok(None);
        };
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
            .map(Some)
            .map_err(|_| format!("column {} is not a number: {s:?}", c + 1))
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

const IMU_COLS: [&str; 7] = [
    "t_s", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z",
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
        cols.require(&IMU_COLS, 7, path)?;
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
        let t = self.cols.get(&self.rec, 0)?.ok_or("empty t_s")?;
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

const ODO_COLS: [&str; 2] = ["t_s", "speed_mps"];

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
    cols.require(&ODO_COLS, 2, path)?;
    for_each_record(path, &mut rdr, |rec| -> Result<OdoSample, String> {
        let req = |i| {
            cols.get(rec, i)
                .and_then(|v| v.ok_or_else(|| format!("empty {}", ODO_COLS[i])))
                .and_then(|v: f64| {
                    if v.is_finite() {
                        Ok(v)
                    } else {
                        Err(format!("non-finite {}", ODO_COLS[i]))
                    }
                })
        };
        Ok(OdoSample {
            t_s: req(0)?,
            speed_mps: req(1)?,
        })
    })
}

const GNSS_COLS: [&str; 16] = [
    "t_s", "lat_deg", "lon_deg", "height_m", "vel_n", "vel_e", "vel_d", "std_n", "std_e", "std_d",
    "std_vn", "std_ve", "std_vd", "fix_type", "num_sats", "hdop",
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
    cols.require(&GNSS_COLS, 4, path)?;
    for_each_record(path, &mut rdr, |rec| -> Result<GnssSample, String> {
        let req = |i| {
            cols.get(rec, i)
                .and_then(|v| v.ok_or_else(|| format!("empty {}", GNSS_COLS[i])))
        };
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
        let (vel_n_mps, vel_std_mps, vel_axes) = match cols.vec3(rec, 4)? {
            Some(v) => (Some(v), cols.vec3(rec, 10)?, VelAxes::Ned),
            None => match horizontal(4)? {
                Some(v) => (Some(v), horizontal(10)?, VelAxes::Horizontal),
                None => (None, None, VelAxes::Ned),
            },
        };
        Ok(GnssSample {
            t_s: req(0)?,
            lat_rad: req(1)? * DEG,
            lon_rad: req(2)? * DEG,
            height_m: req(3)?,
            vel_n_mps,
            pos_std_m: cols.vec3(rec, 7)?,
            vel_std_mps,
            vel_axes,
            fix: GnssFix {
                fix_type: small(13)?,
                num_sats: small(14)?,
                hdop: cols.get(rec, 15)?,
            },
        })
    })
}

/// Column names of a trajectory CSV, by role, with the scale of each block to SI.
pub struct TrajectorySchema {
    /// t, lat_deg, lon_deg, height; then triples: velocity, roll/pitch/yaw (deg), accel bias,
    /// gyro bias, position std, velocity std, attitude std (deg).
    pub names: [&'static str; 25],
    /// Multiplier taking the gyro-bias columns to rad/s.
    pub gyro_bias_to_si: f64,
}

/// The reference / truth CSV schema (as in the gnss-ins-sim sets).
pub const TRUTH_SCHEMA: TrajectorySchema = TrajectorySchema {
    names: [
        "t_s",
        "lat_deg",
        "lon_deg",
        "height_m",
        "vel_n",
        "vel_e",
        "vel_d",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "accel_bias_x",
        "accel_bias_y",
        "accel_bias_z",
        "gyro_bias_x",
        "gyro_bias_y",
        "gyro_bias_z",
        "std_n",
        "std_e",
        "std_d",
        "std_vn",
        "std_ve",
        "std_vd",
        "roll_std_deg",
        "pitch_std_deg",
        "yaw_std_deg",
    ],
    gyro_bias_to_si: 1.0,
};

/// Read a reference trajectory CSV (truth or an exported onboard estimate).
pub fn read_truth(path: &Path) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    read_trajectory(path, &TRUTH_SCHEMA)
}

/// [`read_truth`] over bytes held in memory.
pub fn read_truth_bytes(bytes: &[u8]) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    read_trajectory_bytes(bytes, &TRUTH_SCHEMA)
}

/// Read any trajectory CSV described by `schema`; only the first four columns are required.
pub fn read_trajectory(
    path: &Path,
    schema: &TrajectorySchema,
) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    trajectory(Input::File(path), schema)
}

/// [`read_trajectory`] over bytes held in memory.
pub fn read_trajectory_bytes(
    bytes: &[u8],
    schema: &TrajectorySchema,
) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    trajectory(Input::Bytes(bytes), schema)
}

fn trajectory(
    input: Input,
    schema: &TrajectorySchema,
) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    let names = &schema.names;
    let path = input.path();
    let (mut rdr, headers) = open_csv(input)?;
    let cols = Columns::new(&headers, names);
    cols.require(names, 4, path)?;
    for_each_record(path, &mut rdr, |rec| -> Result<TrajectoryRow, String> {
        let req = |i| {
            cols.get(rec, i)
                .and_then(|v| v.ok_or_else(|| format!("empty {}", names[i])))
        };
        Ok(TrajectoryRow {
            t_s: req(0)?,
            lat_rad: req(1)? * DEG,
            lon_rad: req(2)? * DEG,
            height_m: req(3)?,
            vel_n_mps: cols.vec3(rec, 4)?,
            rpy_rad: cols.vec3(rec, 7)?.map(|v| v * DEG),
            accel_bias_mps2: cols.vec3(rec, 10)?,
            gyro_bias_radps: cols.vec3(rec, 13)?.map(|v| v * schema.gyro_bias_to_si),
            pos_std_m: cols.vec3(rec, 16)?,
            vel_std_mps: cols.vec3(rec, 19)?,
            att_std_rad: cols.vec3(rec, 22)?.map(|v| v * DEG),
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
