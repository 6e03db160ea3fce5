//! The KF-GINS text formats (space separated, optionally gzipped):
//! - IMU: `t gyro_dx gyro_dy gyro_dz accel_dx accel_dy accel_dz` with increments (rad, m/s)
//!   over the interval ending at `t`;
//! - GNSS: `t lat_deg lon_deg height_m std_n std_e std_d` optionally followed by
//!   `vel_n vel_e vel_d std_vn std_ve std_vd`;
//! - truth `.nav`: `week t lat_deg lon_deg height_m vn ve vd roll_deg pitch_deg yaw_deg`.
//!
//! Parsed by hand: the files are whitespace-aligned, not CSV (runs of spaces), and this is
//! the hot input path of long replays.

use crate::error::{ReadError, SkipLog};
use crate::text::{parse_fields, Lines};
use crate::trajectory::TrajectoryRow;
use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_core::{GnssSample, ImuSample, VelAxes};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

/// Streams IMU increments. The first row only fixes the start time (`dt_s = 0`).
///
/// Reading, gunzipping and parsing run on a thread of their own, ahead of the consumer by a
/// few batches (memory stays flat whatever the file size): a replay's filter and its input
/// then use one core each.
pub struct ImuReader {
    rx: Receiver<Batch>,
    recycle: SyncSender<Vec<ImuSample>>,
    batch: std::vec::IntoIter<ImuSample>,
    end: Option<End>,
    /// Lines skipped so far; complete once the iterator has returned `None`.
    pub skipped: SkipLog,
}

/// Samples per message from the reading thread, and messages in flight.
const BATCH: usize = 4096;
const IN_FLIGHT: usize = 4;

/// One message from the reading thread: samples, and how the stream ended after them.
struct Batch {
    samples: Vec<ImuSample>,
    end: Option<End>,
}

struct End {
    error: Option<ReadError>,
    skipped: SkipLog,
}

impl ImuReader {
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        Self::spawn(Lines::open_inline(path)?, path)
    }

    /// The same reader over bytes held in memory (plain or gzip); messages name `<memory>`.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ReadError> {
        Self::spawn(Lines::from_bytes(bytes), Path::new(crate::MEMORY))
    }

    fn spawn(lines: Lines, path: &Path) -> Result<Self, ReadError> {
        let mut parser = ImuParser {
            lines,
            path: path.to_path_buf(),
            prev_t: None,
            skipped: SkipLog::default(),
        };
        let (tx, rx) = sync_channel::<Batch>(IN_FLIGHT);
        let (recycle, returned) = sync_channel::<Vec<ImuSample>>(IN_FLIGHT + 2);
        std::thread::Builder::new()
            .name("imu-reader".into())
            .spawn(move || loop {
                let mut samples = returned.try_recv().unwrap_or_default();
                samples.clear();
                samples.reserve(BATCH);
                let mut end = None;
                while samples.len() < BATCH {
                    match parser.next_sample() {
                        Some(Ok(s)) => samples.push(s),
                        Some(Err(e)) => {
                            end = Some(Some(e));
                            break;
                        }
                        None => {
                            end = Some(None);
                            break;
                        }
                    }
                }
                let end = end.map(|error| End {
                    error,
                    skipped: std::mem::take(&mut parser.skipped),
                });
                let last = end.is_some();
                // A closed channel means the reader was dropped: stop reading.
                if tx.send(Batch { samples, end }).is_err() || last {
                    return;
                }
            })
            .map_err(|e| ReadError::io(path, e))?;
        Ok(ImuReader {
            rx,
            recycle,
            batch: Vec::new().into_iter(),
            end: None,
            skipped: SkipLog::default(),
        })
    }
}

impl Iterator for ImuReader {
    type Item = Result<ImuSample, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(s) = self.batch.next() {
                return Some(Ok(s));
            }
            if let Some(end) = self.end.take() {
                self.skipped = end.skipped;
                return end.error.map(Err);
            }
            let Ok(b) = self.rx.recv() else {
                return None;
            };
            let done = std::mem::replace(&mut self.batch, b.samples.into_iter());
            let _ = self.recycle.try_send(done.collect::<Vec<_>>());
            self.end = b.end;
        }
    }
}

/// The parsing proper, run on the reading thread.
struct ImuParser {
    lines: Lines,
    path: PathBuf,
    prev_t: Option<f64>,
    skipped: SkipLog,
}

impl ImuParser {
    fn next_sample(&mut self) -> Option<Result<ImuSample, ReadError>> {
        let mut v = [0.0f64; 7];
        loop {
            let (l, line) = match self.lines.next_line() {
                Ok(Some(l)) => l,
                Ok(None) => return None,
                Err(e) => return Some(Err(ReadError::io(&self.path, e))),
            };
            if line.iter().all(|b| b.is_ascii_whitespace()) || line.first() == Some(&b'#') {
                continue;
            }
            match parse_fields(line, &mut v) {
                Ok(7) => {}
                Ok(n) => {
                    let p = &self.path;
                    self.skipped
                        .push(|| format!("{}:{l}: expected 7 columns, found {n}", p.display()));
                    continue;
                }
                Err(msg) => {
                    let p = &self.path;
                    self.skipped.push(|| format!("{}:{l}: {msg}", p.display()));
                    continue;
                }
            }
            let t = v[0];
            let dt = self.prev_t.map_or(0.0, |p| t - p);
            if t.is_finite()
                && self
                    .prev_t
                    .is_none_or(|p| t > p || t < p - crate::NEW_SEGMENT_BACKSTEP_S)
            {
                self.prev_t = Some(t);
            }
            return Some(Ok(ImuSample {
                t_s: t,
                dt_s: dt,
                dtheta_b: Vector3::new(v[1], v[2], v[3]),
                dvel_b: Vector3::new(v[4], v[5], v[6]),
            }));
        }
    }
}

/// Read a whole KF-GINS GNSS file (small: one row per epoch).
pub fn read_gnss(path: &Path) -> Result<(Vec<GnssSample>, SkipLog), ReadError> {
    gnss_lines(Lines::open(path)?, path)
}

/// [`read_gnss`] over bytes held in memory.
pub fn read_gnss_bytes(bytes: &[u8]) -> Result<(Vec<GnssSample>, SkipLog), ReadError> {
    gnss_lines(Lines::from_bytes(bytes), Path::new(crate::MEMORY))
}

fn gnss_lines(mut lines: Lines, path: &Path) -> Result<(Vec<GnssSample>, SkipLog), ReadError> {
    let mut out = Vec::new();
    let mut skipped = SkipLog::default();
    let mut v = [0.0f64; 13];
    while let Some((l, line)) = lines.next_line().map_err(|e| ReadError::io(path, e))? {
        if line.iter().all(|b| b.is_ascii_whitespace()) || line.first() == Some(&b'#') {
            continue;
        }
        match parse_fields(line, &mut v) {
            Ok(n @ (7 | 13)) => {
                let vel = (n == 13).then(|| Vector3::new(v[7], v[8], v[9]));
                let vel_std = (n == 13).then(|| Vector3::new(v[10], v[11], v[12]));
                out.push(GnssSample {
                    t_s: v[0],
                    lat_rad: v[1] * DEG,
                    lon_rad: v[2] * DEG,
                    height_m: v[3],
                    pos_std_m: Some(Vector3::new(v[4], v[5], v[6])),
                    vel_n_mps: vel,
                    vel_std_mps: vel_std,
                    vel_axes: VelAxes::Ned,
                    fix: Default::default(),
                    heading: None,
                })
            }
            Ok(n) => skipped.push(|| {
                format!(
                    "{}:{l}: expected 7 or 13 columns, found {n}",
                    path.display()
                )
            }),
            Err(msg) => skipped.push(|| format!("{}:{l}: {msg}", path.display())),
        }
    }
    Ok((out, skipped))
}

/// Read a KF-GINS truth `.nav` file.
pub fn read_truth(path: &Path) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    truth_lines(Lines::open(path)?, path)
}

/// [`read_truth`] over bytes held in memory.
pub fn read_truth_bytes(bytes: &[u8]) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    truth_lines(Lines::from_bytes(bytes), Path::new(crate::MEMORY))
}

fn truth_lines(mut lines: Lines, path: &Path) -> Result<(Vec<TrajectoryRow>, SkipLog), ReadError> {
    let mut out = Vec::new();
    let mut skipped = SkipLog::default();
    let mut v = [0.0f64; 11];
    while let Some((l, line)) = lines.next_line().map_err(|e| ReadError::io(path, e))? {
        if line.iter().all(|b| b.is_ascii_whitespace()) || line.first() == Some(&b'#') {
            continue;
        }
        match parse_fields(line, &mut v) {
            Ok(11) => out.push(TrajectoryRow {
                t_s: v[1],
                lat_rad: v[2] * DEG,
                lon_rad: v[3] * DEG,
                height_m: v[4],
                vel_n_mps: Some(Vector3::new(v[5], v[6], v[7])),
                rpy_rad: Some(Vector3::new(v[8], v[9], v[10]) * DEG),
                ..TrajectoryRow::default()
            }),
            Ok(n) => {
                skipped.push(|| format!("{}:{l}: expected 11 columns, found {n}", path.display()))
            }
            Err(msg) => skipped.push(|| format!("{}:{l}: {msg}", path.display())),
        }
    }
    Ok((out, skipped))
}
