//! Replay of inputs held in memory (the Python package, issue 21): columns named in the one
//! vocabulary of [`navfuse_io::columns`], turned into samples the way the CSV readers turn
//! rows into samples, then the very pipeline of `navfuse replay --imu --gnss`
//! (the pipeline and the no-solution check), so that the solution CSV it
//! writes is the CLI's, byte for byte, for the same values.

use crate::error::{fail, ReplayError, Result};
use crate::no_solution::{check_solution, ImuInput};
use crate::pipeline::{in_span, run_pipeline, write_innovations_if_asked, Extent};
use crate::replay::{calibration_overrides, measured_rate, ImuIter};
use crate::{ReplayOptions, Summary};
use nalgebra::Vector3;
use navfuse_config::Plan;
use navfuse_core::{GnssFix, GnssSample, ImuSample, OdoSample, Sample, VelAxes};
use navfuse_io::columns::{self, Found, Quantity};
// The CSV readers' column tables: the same names, units and order as `navfuse replay`.
use navfuse_io::csvfmt::{RateHold, RateSampler, GNSS_COLS, IMU_COLS, ODO_COLS};
use navfuse_io::{ReadError, SkipLog};
use std::borrow::Cow;
use std::path::Path;
use std::time::Instant;

/// One column of a [`Table`]: row `k` is `values[start + k * stride]`. The values are
/// borrowed from the caller's buffer where they can be (a float64 array, `stride` 1; or one
/// field of packed float64 records, `stride` the values per record, `start` the field's), so
/// that the one pass over the input is the one that makes the samples; or owned.
#[derive(Debug, Clone)]
pub struct Column<'a> {
    values: Cow<'a, [f64]>,
    start: usize,
    stride: usize,
    len: usize,
}

impl<'a> Column<'a> {
    /// Consecutive values, borrowed (`&[f64]`) or owned (`Vec<f64>`).
    pub fn new(values: impl Into<Cow<'a, [f64]>>) -> Self {
        let values = values.into();
        Column {
            len: values.len(),
            values,
            start: 0,
            stride: 1,
        }
    }

    /// Field `start` of records of `stride` values each, laid end to end in `values`; None
    /// when `start` is not within a record or `values` is not a whole number of records.
    pub fn strided(values: &'a [f64], start: usize, stride: usize) -> Option<Self> {
        (start < stride && values.len().is_multiple_of(stride)).then(|| Column {
            len: values.len() / stride,
            values: Cow::Borrowed(values),
            start,
            stride,
        })
    }

    /// The number of rows.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value of row `k` (None past the end).
    #[inline]
    pub fn get(&self, k: usize) -> Option<f64> {
        (k < self.len).then(|| self.values[self.start + k * self.stride])
    }
}

impl From<Vec<f64>> for Column<'static> {
    fn from(v: Vec<f64>) -> Self {
        Column::new(v)
    }
}

/// A table of named float columns of equal length (one input: IMU, GNSS or wheel speed).
/// `name` stands where a file name would in messages (`imu`, `gnss`, `odo`).
#[derive(Debug, Clone)]
pub struct Table<'a> {
    pub name: String,
    pub columns: Vec<(String, Column<'a>)>,
}

impl Table<'_> {
    /// Check that every column has the same length; the row count.
    fn rows(&self) -> Result<usize> {
        let n = self.columns.first().map_or(0, |(_, c)| c.len());
        if let Some((name, c)) = self.columns.iter().find(|(_, c)| c.len() != n) {
            fail!(
                Input,
                "{}: column {name} has {} rows, the first column {n}",
                self.name,
                c.len()
            );
        }
        Ok(n)
    }

    /// The value of column `i` at row `k` (rows checked by [`Table::rows`]).
    #[inline]
    fn at(&self, i: usize, k: usize) -> f64 {
        self.columns[i].1.get(k).unwrap_or(f64::NAN)
    }

    /// The quantities `qs`, found by any of their names as a CSV header would be.
    fn find(&self, qs: &[Quantity]) -> Vec<Option<Found>> {
        let names = self.columns.iter().map(|(n, _)| n.as_str());
        qs.iter().map(|q| q.find(names.clone())).collect()
    }

    /// The same message as the CSV readers' for absent columns.
    fn require(&self, found: &[Option<Found>], qs: &[Quantity], upto: usize) -> Result<()> {
        let missing: Vec<String> = (0..upto)
            .filter(|&i| found[i].is_none())
            .map(|i| qs[i].describe())
            .collect();
        if !missing.is_empty() {
            fail!(
                Input,
                "{}: missing column(s) {}",
                self.name,
                missing.join(", ")
            );
        }
        Ok(())
    }

    /// Value of a found column at row `k`, in SI (as the CSV reader scales it).
    #[inline]
    fn get(&self, f: Option<Found>, k: usize) -> Option<f64> {
        f.map(|f| self.at(f.index, k) * f.to_si)
    }

    /// Time must be a finite number on every row: a NaN time is an error here (a CSV cell
    /// cannot hold one by accident; an array can).
    fn check_time(&self, f: Option<Found>, n: usize) -> Result<()> {
        let Some(found) = f else { return Ok(()) };
        if let Some(k) = (0..n).find(|&k| !self.at(found.index, k).is_finite()) {
            fail!(
                Input,
                "{}: row {k}: {} is {} (times must be finite numbers)",
                self.name,
                found.name,
                self.at(found.index, k)
            );
        }
        Ok(())
    }
}

/// IMU rates -> increments, as the CSV reader's rows (each row holding forward): the
/// columns checked here, the samples made one by one as the replay reads them (no buffer of
/// samples beside the caller's arrays).
fn imu_rows<'t>(t: &'t Table<'_>) -> Result<(usize, impl Iterator<Item = ImuSample> + Send + 't)> {
    let n = t.rows()?;
    let f = t.find(&IMU_COLS);
    t.require(&f, &IMU_COLS, 7)?;
    t.check_time(f[0], n)?;
    let mut rates = RateSampler::new(RateHold::Forward);
    let time = f[0];
    let v3 = move |i: usize, k: usize| -> Vector3<f64> {
        Vector3::new(
            t.get(f[i], k).unwrap_or(f64::NAN),
            t.get(f[i + 1], k).unwrap_or(f64::NAN),
            t.get(f[i + 2], k).unwrap_or(f64::NAN),
        )
    };
    Ok((
        n,
        (0..n).map(move |k| rates.push(t.get(time, k).unwrap_or(f64::NAN), v3(1, k), v3(4, k))),
    ))
}

/// Every IMU sample at once.
#[cfg(test)]
fn imu_samples(t: &Table) -> Result<Vec<ImuSample>> {
    Ok(imu_rows(t)?.1.collect())
}

/// GNSS rows -> epochs, as the CSV reader's: a NaN stands for an empty cell (an absent
/// optional value; a row without position is skipped and logged).
fn gnss_samples(t: &Table) -> Result<(Vec<GnssSample>, SkipLog)> {
    let n = t.rows()?;
    let f = t.find(&GNSS_COLS);
    t.require(&f, &GNSS_COLS, 3)?;
    t.check_time(f[0], n)?;
    let height = if f[15].is_some() {
        15
    } else if f[16].is_some() {
        16
    } else {
        fail!(
            Input,
            "{}: missing column(s) {}, or {}",
            t.name,
            columns::HEIGHT.describe(),
            columns::ALT.describe()
        );
    };
    let get = |i: usize, k: usize| t.get(f[i], k).filter(|x| !x.is_nan());
    let vec3 = |i: usize, k: usize| match (get(i, k), get(i + 1, k), get(i + 2, k)) {
        (Some(a), Some(b), Some(c)) => Some(Vector3::new(a, b, c)),
        _ => None,
    };
    let horizontal = |i: usize, k: usize| match (get(i, k), get(i + 1, k)) {
        (Some(a), Some(b)) => Some(Vector3::new(a, b, 0.0)),
        _ => None,
    };
    let small = |i: usize, k: usize| {
        get(i, k)
            .filter(|x| x.is_finite() && *x >= 0.0 && *x < 256.0)
            .map(|x| x as u8)
    };
    let mut out = Vec::with_capacity(n);
    let mut skipped = SkipLog::default();
    for k in 0..n {
        let req = |i: usize| {
            get(i, k).ok_or_else(|| {
                format!(
                    "empty {}",
                    f[i].map_or(GNSS_COLS[i].canonical(), |f| f.name)
                )
            })
        };
        let row = || -> Result<GnssSample, String> {
            let (vel_n_mps, vel_std_mps, vel_axes) = match vec3(3, k) {
                Some(v) => (Some(v), vec3(9, k), VelAxes::Ned),
                None => match horizontal(3, k) {
                    Some(v) => (Some(v), horizontal(9, k), VelAxes::Horizontal),
                    None => (None, None, VelAxes::Ned),
                },
            };
            Ok(GnssSample {
                t_s: req(0)?,
                lat_rad: req(1)?,
                lon_rad: req(2)?,
                height_m: req(height)?,
                vel_n_mps,
                pos_std_m: vec3(6, k),
                vel_std_mps,
                vel_axes,
                fix: GnssFix {
                    fix_type: small(12, k),
                    num_sats: small(13, k),
                    hdop: get(14, k),
                },
                heading: navfuse_io::csvfmt::heading(get(17, k), get(18, k))?,
            })
        };
        match row() {
            Ok(g) => out.push(g),
            Err(msg) => skipped.push(|| format!("{}: row {k}: {msg}", t.name)),
        }
    }
    Ok((out, skipped))
}

/// Wheel speeds, as the CSV reader's: a row with a non-finite value is skipped and logged.
fn odo_samples(t: &Table) -> Result<(Vec<OdoSample>, SkipLog)> {
    let n = t.rows()?;
    let f = t.find(&ODO_COLS);
    t.require(&f, &ODO_COLS, 2)?;
    t.check_time(f[0], n)?;
    let mut out = Vec::with_capacity(n);
    let mut skipped = SkipLog::default();
    for k in 0..n {
        match (t.get(f[0], k), t.get(f[1], k)) {
            (Some(t_s), Some(speed_mps)) if speed_mps.is_finite() => {
                out.push(OdoSample { t_s, speed_mps })
            }
            _ => skipped.push(|| format!("{}: row {k}: non-finite speed", t.name)),
        }
    }
    Ok((out, skipped))
}

/// `navfuse replay --imu --gnss [--odo]` over tables in memory: the solution goes to
/// `args.out` (written atomically, as the CLI writes it). `args` carries the options (rate,
/// span, outages, smoothing); its file inputs are ignored.
pub fn replay(
    mut plan: Plan,
    imu: &Table,
    gnss: &Table,
    odo: Option<&Table>,
    args: &ReplayOptions,
) -> Result<Summary> {
    args.check()?;
    let wall = Instant::now();
    let (imu_n, imu_lazy) = imu_rows(imu)?;
    let (gnss_all, gskip) = gnss_samples(gnss)?;
    if gnss_all.is_empty() && gskip.count > 0 {
        fail!(
            Input,
            "{}: no GNSS epoch could be read ({} rows skipped; first: {})",
            gnss.name,
            gskip.count,
            gskip.first.first().map_or("", String::as_str)
        );
    }
    let imu_n = imu_n as u64;
    type Imu<'t> = Box<dyn Iterator<Item = Result<ImuSample, ReadError>> + Send + 't>;
    let imu_lazy = imu_lazy.map(Ok::<_, ReadError>);
    let (imu_iter, imu_hz, from): (Imu<'_>, _, _) = match (args.out_rate, plan.imu_rate_hz) {
        (None, _) => (Box::new(imu_lazy), None, ""),
        (Some(_), Some(hz)) => (Box::new(imu_lazy), Some(hz), "[imu] rate_hz in the config"),
        (Some(_), None) => {
            // `measured_rate` takes the file replay's owned iterator: the samples
            // made at once, as a file's would be read.
            let all: ImuIter = Box::new(imu_lazy.collect::<Vec<_>>().into_iter());
            let (imu, hz) = measured_rate(all);
            (imu, hz, "measured on the file's first samples")
        }
    };
    let (mut args, rate_note) = args.capped_out_rate(imu_hz, from);
    args.odo = odo.map(|t| t.name.clone().into());
    let args = &args;
    let odo = odo.map(odo_samples).transpose()?;
    if odo.is_none() {
        plan.nav.odo.enabled = false;
    }
    calibration_overrides(&mut plan, args);
    let mut span: Option<(f64, f64)> = None;
    if let (Some(f), Some(l)) = (imu_t(imu, 0), imu_t(imu, imu_n.saturating_sub(1) as usize)) {
        span = Some((f, l));
    }
    let (samples, mut summary, odo_skip) = in_span(&plan, args, imu_iter, gnss_all, odo);
    summary.notes.extend(rate_note);
    let pending = run_pipeline(
        &plan,
        samples,
        args,
        Some(args.out_file()?),
        &mut summary,
        Extent::Samples(imu_n),
    )?;
    summary.wall_s = wall.elapsed().as_secs_f64();
    summary.imu_input_span = span;
    summary.skipped.push((gnss.name.clone(), gskip));
    if let (Some(t), Some(skip)) = (&args.odo, odo_skip) {
        summary.skipped.push((t.display().to_string(), skip));
    }
    summary.skipped.push((imu.name.clone(), SkipLog::default()));
    let input = ImuInput {
        path: Path::new(&imu.name),
        format: None,
        unreadable: SkipLog::default(),
    };
    check_solution(&mut summary, args, &plan, &input)?;
    if let Some(p) = pending {
        p.commit()?;
    }
    write_innovations_if_asked(args, &summary)?;
    Ok(summary)
}

/// The IMU time of row `k` (the first and last row give the input's span before
/// `--start`/`--end`; times are checked finite).
fn imu_t(t: &Table, k: usize) -> Option<f64> {
    let f = columns::TIME.find(t.columns.iter().map(|(n, _)| n.as_str()))?;
    t.columns[f.index].1.get(k).map(|v| v * f.to_si)
}

/// The replay thread of a [`Stream`]: its summary and the solution still to commit.
type Worker = std::thread::JoinHandle<Result<(Summary, Option<navfuse_io::output::Pending>)>>;

/// A replay fed sample by sample from the caller's own loop (the Python `Navigator`): the
/// pipeline of [`replay`] runs on a thread of its own, reading the samples pushed here in
/// the order they are pushed (push each GNSS epoch before the first IMU sample at or after
/// its time, as [`Merged`] orders files). [`Stream::finish`] ends the input and returns the
/// summary, the solution committed to `args.out`.
pub struct Stream {
    tx: Option<std::sync::mpsc::SyncSender<Sample>>,
    worker: Option<Worker>,
    rates: RateSampler,
    plan: Plan,
    args: ReplayOptions,
    start: Option<f64>,
    gnss_in: usize,
    gnss_excluded: usize,
    imu_span: Option<(f64, f64)>,
    wall: Instant,
}

/// Samples in flight between the caller and the pipeline thread.
const STREAM_DEPTH: usize = 4096;

impl Stream {
    /// Start the pipeline (the options as in [`replay`]; `--out-rate` is capped at the
    /// config's `[imu] rate_hz` when it gives one).
    pub fn start(mut plan: Plan, args: &ReplayOptions) -> Result<Stream> {
        args.check()?;
        let (mut args, rate_note) =
            args.capped_out_rate(plan.imu_rate_hz, "[imu] rate_hz in the config");
        args.odo = None;
        plan.nav.odo.enabled = false;
        calibration_overrides(&mut plan, &args);
        let start = args.start.or(plan.initial.as_ref().and_then(|(t, _)| *t));
        let (tx, rx) = std::sync::mpsc::sync_channel::<Sample>(STREAM_DEPTH);
        let (p, a) = (plan.clone(), args.clone());
        let worker = std::thread::spawn(
            move || -> Result<(Summary, Option<navfuse_io::output::Pending>)> {
                let mut summary = Summary {
                    notes: rate_note.into_iter().collect(),
                    ..Summary::default()
                };
                let samples = rx.into_iter().map(Ok::<_, ReadError>);
                let pending = run_pipeline(
                    &p,
                    samples,
                    &a,
                    Some(a.out_file()?),
                    &mut summary,
                    Extent::Samples(0),
                )?;
                Ok((summary, pending))
            },
        );
        Ok(Stream {
            tx: Some(tx),
            worker: Some(worker),
            rates: RateSampler::new(RateHold::Forward),
            plan,
            args,
            start,
            gnss_in: 0,
            gnss_excluded: 0,
            imu_span: None,
            wall: Instant::now(),
        })
    }

    fn send(&mut self, s: Sample) -> Result<()> {
        if self.tx.as_ref().is_some_and(|tx| tx.send(s).is_ok()) {
            return Ok(());
        }
        // The pipeline stopped early (an error): finish tells why.
        self.tx = None;
        match self.worker.take().map(|w| w.join()) {
            Some(Ok(Err(e))) => Err(e),
            Some(Err(_)) => fail!(Internal, "the replay thread panicked"),
            _ => fail!(Options, "the stream is finished"),
        }
    }

    /// One IMU row: rates `w` (rad/s) and `f` (m/s^2) at time `t` (s), held forward as the
    /// CSV rows are.
    pub fn push_imu(&mut self, t: f64, w: Vector3<f64>, f: Vector3<f64>) -> Result<()> {
        if !t.is_finite() {
            fail!(Input, "imu: time is {t} (times must be finite numbers)");
        }
        self.imu_span = Some(self.imu_span.map_or((t, t), |(a, _)| (a, t)));
        let s = self.rates.push(t, w, f);
        let (start, end) = (self.start, self.args.end);
        if start.is_none_or(|t0| s.t_s >= t0 - 1e-9) && end.is_none_or(|t1| s.t_s <= t1) {
            // Raw: the session applies the IMU edge.
            self.send(Sample::Imu(s))?;
        }
        Ok(())
    }

    /// One GNSS epoch (SI: radians, metres).
    pub fn push_gnss(&mut self, g: GnssSample) -> Result<()> {
        if !g.t_s.is_finite() {
            fail!(
                Input,
                "gnss: time is {} (times must be finite numbers)",
                g.t_s
            );
        }
        self.gnss_in += 1;
        if self.args.keep_gnss(self.start, g.t_s) {
            self.send(Sample::Gnss(g))
        } else {
            self.gnss_excluded += 1;
            Ok(())
        }
    }

    /// End the input: the pipeline finishes (and smooths, when asked), the solution is
    /// committed, the summary returned.
    pub fn finish(mut self) -> Result<Summary> {
        self.tx = None;
        let worker = self
            .worker
            .take()
            .ok_or_else(|| ReplayError::Options("the stream is finished".into()))?;
        let (mut summary, pending) = match worker.join() {
            Ok(r) => r?,
            Err(_) => fail!(Internal, "the replay thread panicked"),
        };
        summary.wall_s = self.wall.elapsed().as_secs_f64();
        summary.gnss_in_file = self.gnss_in;
        summary.gnss_excluded = self.gnss_excluded;
        summary.imu_input_span = self.imu_span;
        let input = ImuInput {
            path: Path::new("imu"),
            format: None,
            unreadable: SkipLog::default(),
        };
        check_solution(&mut summary, &self.args, &self.plan, &input)?;
        if let Some(p) = pending {
            p.commit()?;
        }
        Ok(summary)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAMES: [&str; 7] = [
        "t_s", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z",
    ];

    /// Rows of 7 IMU values plus one unused value each (records of 8 values).
    fn records(n: usize) -> Vec<f64> {
        (0..n)
            .flat_map(|k| {
                let t = k as f64 * 0.01;
                [t, 0.01, -0.02, 0.03, 0.1, 0.2, -9.8 + t, f64::NAN]
            })
            .collect()
    }

    #[test]
    fn a_strided_column_reads_the_same_samples_as_a_contiguous_one() {
        let buf = records(50);
        let strided = Table {
            name: "imu".into(),
            columns: NAMES
                .iter()
                .enumerate()
                .map(|(i, n)| (n.to_string(), Column::strided(&buf, i, 8).expect("layout")))
                .collect(),
        };
        let owned = Table {
            name: "imu".into(),
            columns: NAMES
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    let v: Vec<f64> = buf.iter().skip(i).step_by(8).copied().collect();
                    (n.to_string(), Column::from(v))
                })
                .collect(),
        };
        assert_eq!(strided.rows().expect("rows"), 50);
        let (a, b) = (
            imu_samples(&strided).expect("strided"),
            imu_samples(&owned).expect("owned"),
        );
        assert_eq!(a.len(), 50);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.t_s.to_bits(), y.t_s.to_bits());
            assert_eq!(x.dt_s.to_bits(), y.dt_s.to_bits());
            assert_eq!(x.dtheta_b, y.dtheta_b);
            assert_eq!(x.dvel_b, y.dvel_b);
        }
        assert_eq!(strided.columns[6].1.get(49), Some(-9.8 + 0.49));
        assert_eq!(strided.columns[6].1.get(50), None);
    }

    #[test]
    fn a_layout_that_does_not_fit_is_refused() {
        let buf = records(3);
        assert!(
            Column::strided(&buf, 8, 8).is_none(),
            "start beyond a record"
        );
        assert!(Column::strided(&buf[..23], 0, 8).is_none(), "a cut record");
        assert!(
            Column::strided(&buf, 0, 0).is_none(),
            "no values per record"
        );
        let t = Table {
            name: "imu".into(),
            columns: vec![
                ("t_s".into(), Column::strided(&buf, 0, 8).expect("layout")),
                ("gyro_x".into(), Column::new(&buf[..2])),
            ],
        };
        let e = t.rows().expect_err("unequal columns");
        assert_eq!(
            e.to_string(),
            "imu: column gyro_x has 2 rows, the first column 3"
        );
    }
}
