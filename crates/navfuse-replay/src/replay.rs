//! `navfuse replay`: sources -> time-ordered merge -> navigator -> solution CSV.

use crate::error::{fail, ReplayError, Result};
use crate::no_solution::{check_solution, ImuInput};
use crate::pipeline::{in_span, run_pipeline, write_innovations_if_asked, Extent};
use crate::{ReplayOptions, Summary};
use navfuse_config::Plan;
use navfuse_core::{GnssSample, ImuSample};
use navfuse_io::csvfmt::{self, RateHold};
use navfuse_io::output::refuse_overwrite;
use navfuse_io::{kfgins, ReadError, SkipLog, TextFormat};
use std::path::Path;
use std::time::Instant;

pub(crate) type ImuIter = Box<dyn Iterator<Item = Result<ImuSample, ReadError>> + Send>;

/// The opened inputs: the IMU stream, the GNSS epochs, the GNSS file's skipped lines, the
/// IMU file's skipped lines (filled when the stream ends) and the format they were read as.
type Inputs = (
    ImuIter,
    Vec<GnssSample>,
    SkipLog,
    std::sync::Arc<std::sync::Mutex<SkipLog>>,
    TextFormat,
);

/// Open the IMU and GNSS inputs of one format.
fn open_inputs(format: Option<TextFormat>, imu_path: &Path, gnss_path: &Path) -> Result<Inputs> {
    let format = match format {
        Some(f) => f,
        None => {
            let (fi, fg) = (
                TextFormat::detect(imu_path)?,
                TextFormat::detect(gnss_path)?,
            );
            if fi != fg {
                let (csv, other) = if fi == TextFormat::Csv {
                    (imu_path, gnss_path)
                } else {
                    (gnss_path, imu_path)
                };
                fail!(
                    Input,
                    "{} has a header row (CSV) but {} has no header row: give --format, or add the CSV header",
                    csv.display(),
                    other.display()
                );
            }
            fi
        }
    };
    let imu_skips = std::sync::Arc::new(std::sync::Mutex::new(SkipLog::default()));
    let (imu, (gnss, gskip)): (ImuIter, _) = match format {
        TextFormat::KfGins => {
            let r = kfgins::ImuReader::open(imu_path)?;
            (
                Box::new(SkipTracking::new(r, imu_skips.clone(), |r| &r.skipped)),
                kfgins::read_gnss(gnss_path)?,
            )
        }
        TextFormat::Csv => {
            let r = csvfmt::ImuCsvReader::open(imu_path, RateHold::Forward)?;
            (
                Box::new(SkipTracking::new(r, imu_skips.clone(), |r| &r.skipped)),
                csvfmt::read_gnss(gnss_path)?,
            )
        }
    };
    if gnss.is_empty() && gskip.count > 0 {
        // A file of nothing but unreadable lines is not a run without GNSS.
        fail!(
            Input,
            "{}: no GNSS epoch could be read ({} lines skipped; first: {})",
            gnss_path.display(),
            gskip.count,
            gskip.first.first().map_or("", String::as_str)
        );
    }
    Ok((imu, gnss, gskip, imu_skips, format))
}

/// Copies a reader's skip log out when the reader finishes, so the summary can report it.
struct SkipTracking<R, F> {
    inner: R,
    sink: std::sync::Arc<std::sync::Mutex<SkipLog>>,
    get: F,
}

impl<R, F: Fn(&R) -> &SkipLog> SkipTracking<R, F> {
    fn new(inner: R, sink: std::sync::Arc<std::sync::Mutex<SkipLog>>, get: F) -> Self {
        SkipTracking { inner, sink, get }
    }
}

impl<R: Iterator<Item = Result<ImuSample, ReadError>>, F: Fn(&R) -> &SkipLog> Iterator
    for SkipTracking<R, F>
{
    type Item = Result<ImuSample, ReadError>;
    fn next(&mut self) -> Option<Self::Item> {
        let item = self.inner.next();
        if item.is_none() {
            if let Ok(mut s) = self.sink.lock() {
                *s = (self.get)(&self.inner).clone();
            }
        }
        item
    }
}

/// Run a replay and write the solution; returns the summary.
pub fn replay(args: &ReplayOptions) -> Result<Summary> {
    args.check()?;
    // Without `out` no solution file is written (the rows may be kept in memory).
    let out = match (&args.out, &args.out_dir) {
        (None, Some(_)) => Some(args.out_file()?),
        _ => args.out.as_deref(),
    };
    let mut outputs: Vec<navfuse_io::output::Named> =
        out.map(|o| ("--out", o)).into_iter().collect();
    if let Some(p) = &args.innovations {
        outputs.push(("--innovations", p.as_path()));
    }
    refuse_overwrite(&args.inputs(), &outputs)?;
    if let Some(out) = out.filter(|o| crate::mcap::is_mcap(o)) {
        return replay_to_mcap(args, out);
    }
    if args.with_inputs {
        fail!(Options, "--with-inputs needs --out FILE.mcap");
    }
    match (args.logs.as_slice(), &args.imu, &args.gnss) {
        ([log], None, None) if !log.is_dir() => crate::log::replay_log(log, args, out),
        ([], Some(imu), Some(gnss)) => replay_files(args, imu, gnss),
        ([], _, _) => fail!(Options, "give a log file, or both --imu and --gnss"),
        ([_, ..], None, None) => fail!(
            Options,
            "several logs are replayed as a batch, with --out-dir"
        ),
        _ => fail!(
            Options,
            "give either a log file or --imu/--gnss files, not both"
        ),
    }
}

/// `--out FILE.mcap`: the replay's rows (the ones its CSV would hold) become the MCAP's
/// messages.
fn replay_to_mcap(args: &ReplayOptions, out: &Path) -> Result<Summary> {
    let inner = ReplayOptions {
        out: None,
        out_dir: None,
        keep_rows: true,
        with_inputs: false,
        ..args.clone()
    };
    let inputs = match (args.with_inputs, args.logs.as_slice()) {
        (false, _) => None,
        (true, [log]) => Some(log.as_path()),
        (true, _) => fail!(
            Options,
            "--with-inputs copies the topics of one ROS bag given as LOG"
        ),
    };
    if let Some(p) = inputs {
        let fmt = navfuse_logs::detect_file(p).map_err(|source| ReplayError::Log {
            path: p.to_path_buf(),
            source,
        })?;
        if !fmt.is_some_and(|f| f.is_ros()) {
            fail!(
                Options,
                "--with-inputs copies the topics of a ROS bag; {} is not one",
                p.display()
            );
        }
    }
    let mut summary = replay(&inner)?;
    let rows = std::mem::take(&mut summary.kept);
    let n = crate::mcap::write(&rows, out, inputs)?;
    summary
        .notes
        .push(format!("MCAP {}: {n} messages", out.display()));
    Ok(summary)
}

/// The KF-GINS / CSV file pair path.
fn replay_files(args: &ReplayOptions, imu_path: &Path, gnss_path: &Path) -> Result<Summary> {
    let config = args
        .config
        .as_ref()
        .ok_or_else(|| ReplayError::Options("--config is required with --imu/--gnss".into()))?;
    let mut plan = navfuse_config::load(config)?;
    let wall = Instant::now();
    let extent = Extent::files(&[imu_path, gnss_path]);
    let (imu, gnss_all, gskip, imu_skips, format) = open_inputs(args.format, imu_path, gnss_path)?;
    let (imu, imu_hz, from) = match (args.out_rate, plan.imu_rate_hz) {
        (None, _) => (imu, None, ""),
        (Some(_), Some(hz)) => (imu, Some(hz), "[imu] rate_hz in the config"),
        (Some(_), None) => {
            let (imu, hz) = measured_rate(imu);
            (imu, hz, "measured on the file's first samples")
        }
    };
    let (args, rate_note) = args.capped_out_rate(imu_hz, from);
    let args = &args;
    let odo = match &args.odo {
        Some(p) => Some(csvfmt::read_odometer(p)?),
        None => None,
    };
    if odo.is_none() {
        plan.nav.odo.enabled = false;
    }
    calibration_overrides(&mut plan, args);
    // The input's first and last IMU time before the span is applied (f64 bits, NaN: none).
    let input_span = std::sync::Arc::new([
        std::sync::atomic::AtomicU64::new(f64::NAN.to_bits()),
        std::sync::atomic::AtomicU64::new(f64::NAN.to_bits()),
    ]);
    let span_in = input_span.clone();
    let imu = imu.inspect(move |s| {
        if let Ok(s) = s {
            if s.t_s.is_finite() {
                use std::sync::atomic::Ordering::Relaxed;
                if f64::from_bits(span_in[0].load(Relaxed)).is_nan() {
                    span_in[0].store(s.t_s.to_bits(), Relaxed);
                }
                span_in[1].store(s.t_s.to_bits(), Relaxed);
            }
        }
    });
    let (samples, mut summary, odo_skip) = in_span(&plan, args, imu, gnss_all, odo);
    summary.notes.extend(rate_note);
    let pending = run_pipeline(
        &plan,
        samples,
        args,
        args.out.as_deref(),
        &mut summary,
        extent,
    )?;
    summary.wall_s = wall.elapsed().as_secs_f64();
    let [a, b] = &*input_span;
    let (a, b) = (
        f64::from_bits(a.load(std::sync::atomic::Ordering::Relaxed)),
        f64::from_bits(b.load(std::sync::atomic::Ordering::Relaxed)),
    );
    summary.imu_input_span = (a.is_finite() && b.is_finite()).then_some((a, b));
    summary
        .skipped
        .push((gnss_path.display().to_string(), gskip));
    if let (Some(p), Some(skip)) = (&args.odo, odo_skip) {
        summary.skipped.push((p.display().to_string(), skip));
    }
    let imu_log = imu_skips.lock().map(|s| s.clone()).unwrap_or_default();
    summary
        .skipped
        .push((imu_path.display().to_string(), imu_log.clone()));
    let input = ImuInput {
        path: imu_path,
        format: Some(format),
        unreadable: imu_log,
    };
    check_solution(&mut summary, args, &plan, &input)?;
    if let Some(p) = pending {
        p.commit()?;
    }
    write_innovations_if_asked(args, &summary)?;
    Ok(summary)
}

/// `calibrate`: estimate every calibration the config leaves fixed, from these initial stds
/// (the odometer scale only when wheel speeds are used).
pub(crate) fn calibration_overrides(plan: &mut Plan, args: &ReplayOptions) {
    if let Some(c) = &args.apply_calibration {
        let (n, e) = (&mut plan.nav, &c.estimated);
        if e.lever_arm_std_m.is_some() {
            n.gnss.lever_arm_b = c.value.lever_arm_b;
            n.cal.lever_arm_std_m = None;
        }
        if e.time_offset_std_s.is_some() {
            n.gnss.delay_s = c.delay_s + c.value.time_offset_s;
            n.cal.time_offset_std_s = None;
        }
        if e.odo_scale_std.is_some() {
            n.odo.scale = c.value.odo_scale;
            n.cal.odo_scale_std = None;
        }
        return;
    }
    if !args.calibrate {
        return;
    }
    let c = &mut plan.nav.cal;
    c.lever_arm_std_m
        .get_or_insert(crate::calibration::LEVER_ARM_STD_M);
    c.time_offset_std_s
        .get_or_insert(crate::calibration::TIME_OFFSET_STD_S);
    if plan.nav.odo.enabled {
        c.odo_scale_std
            .get_or_insert(crate::calibration::ODO_SCALE_STD);
    }
}

/// The IMU rate of a file: the median of its first intervals (robust to a gap or a
/// repeated stamp). Reads up to 64 samples and puts them back in front of the stream.
pub(crate) fn measured_rate(imu: ImuIter) -> (ImuIter, Option<f64>) {
    let mut imu = imu;
    let head: Vec<_> = imu.by_ref().take(64).collect();
    let t: Vec<f64> = head
        .iter()
        .filter_map(|s| s.as_ref().ok().map(|s| s.t_s))
        .collect();
    let mut dt: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    dt.sort_by(f64::total_cmp);
    let hz = dt.get(dt.len() / 2).map(|d| 1.0 / d);
    (Box::new(head.into_iter().chain(imu)), hz)
}
