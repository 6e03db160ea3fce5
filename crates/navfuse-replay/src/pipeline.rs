//! The one pipeline of every replay: samples in the span, through the session, to the
//! solution file (written atomically), with a progress bar on a terminal and the innovation
//! log when asked. Files, logs and tables in memory all come here.

use crate::error::{fail, ReplayError, Result};
use crate::summary::CalibrationResult;
use crate::{ReplayOptions, Summary};
use navfuse_config::Plan;
use navfuse_core::{GnssSample, ImuSample, Sample};
use navfuse_filter::{OutputRate, SolutionRow};
use navfuse_io::output::{AtomicFile, Pending};
use navfuse_io::solution::OutRow;
use navfuse_io::solution::SolutionFileWriter;
use navfuse_io::{Merged, ReadError, SkipLog};
use navfuse_session::{Session, SessionParams};
use std::io::{BufWriter, IsTerminal};
use std::path::Path;

/// How much input a run has, for the progress bar's percentage and time left.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Extent {
    /// Input files of this many bytes, counted as they are read from this count on
    /// ([`navfuse_io::text::bytes_read`]).
    FileBytes { total: u64, from: u64 },
    /// This many IMU samples (a log read whole).
    Samples(u64),
}

impl Extent {
    /// The files' total size, counted from now.
    pub(crate) fn files(paths: &[&Path]) -> Extent {
        let total = paths
            .iter()
            .filter_map(|p| std::fs::metadata(p).ok())
            .map(|m| m.len())
            .sum();
        Extent::FileBytes {
            total,
            from: navfuse_io::text::bytes_read(),
        }
    }

    /// Fraction done after `samples` IMU samples.
    fn fraction(self, samples: u64) -> f64 {
        let f = match self {
            Extent::FileBytes { total, from } => {
                (navfuse_io::text::bytes_read().saturating_sub(from)) as f64 / total.max(1) as f64
            }
            Extent::Samples(n) => samples as f64 / n.max(1) as f64,
        };
        f.clamp(0.0, 1.0)
    }
}

/// Steps of the progress bar (per mille, for a steady percentage).
const PROGRESS_STEPS: u64 = 1000;

/// The samples a replay runs on, from the inputs as read: the IMU inside [start, end] through
/// the one edge conversion (calibration, mounting), the GNSS epochs the span and the outages
/// keep, the wheel speeds in the span, merged in time order; and the summary's GNSS counts.
/// The file replay and the in-memory one (`memory`, the Python binding) both come here.
#[allow(clippy::type_complexity)]
pub(crate) fn in_span<I: Iterator<Item = Result<ImuSample, ReadError>>>(
    plan: &Plan,
    args: &ReplayOptions,
    imu: I,
    gnss_all: Vec<GnssSample>,
    odo: Option<(Vec<navfuse_core::OdoSample>, SkipLog)>,
) -> (
    Merged<impl Iterator<Item = Result<ImuSample, ReadError>>>,
    Summary,
    Option<SkipLog>,
) {
    let start = args.start.or(plan.initial.as_ref().and_then(|(t, _)| *t));
    let end = args.end;
    let gnss_in_file = gnss_all.len();
    let gnss: Vec<GnssSample> = gnss_all
        .into_iter()
        .filter(|g| args.keep_gnss(start, g.t_s))
        .collect();
    let gnss_excluded = gnss_in_file - gnss.len();
    // Raw samples: the session applies the IMU edge.
    let imu = imu.filter(move |s| match s {
        Ok(s) => start.is_none_or(|t0| s.t_s >= t0 - 1e-9) && end.is_none_or(|t1| s.t_s <= t1),
        Err(_) => true,
    });
    let mut aiding: Vec<Sample> = gnss.into_iter().map(Sample::Gnss).collect();
    let mut odo_skip = None;
    if let Some((odo, skip)) = odo {
        aiding.extend(
            odo.into_iter()
                .filter(|o| start.is_none_or(|s| o.t_s >= s) && end.is_none_or(|e| o.t_s <= e))
                .map(Sample::Odo),
        );
        odo_skip = Some(skip);
    }
    let summary = Summary {
        gnss_in_file,
        gnss_excluded,
        ..Summary::default()
    };
    (Merged::with_aiding(imu, aiding), summary, odo_skip)
}

/// Samples -> engine -> solution file (written atomically; none when `out` is `None`) and,
/// with `keep_rows`, the rows in the summary, for any source.
pub(crate) fn run_pipeline(
    plan: &Plan,
    samples: impl Iterator<Item = Result<Sample, ReadError>>,
    args: &ReplayOptions,
    out: Option<&Path>,
    summary: &mut Summary,
    extent: Extent,
) -> Result<Option<Pending>> {
    let mut plan = plan.clone();
    plan.nav.record_innovations = args.innovations.is_some();
    let plan = &plan;
    let mut file = match out {
        Some(out) => {
            let tmp = AtomicFile::create(out)?;
            let writer = SolutionFileWriter::for_path(
                out,
                BufWriter::with_capacity(1 << 20, tmp.file()?),
                plan.nav.cal.enabled(),
            )
            .map_err(ReplayError::io("writing", out))?;
            Some((out, tmp, writer))
        }
        None => None,
    };
    let rate = args.out_rate.map_or(OutputRate::Imu, OutputRate::Hz);
    // On a terminal only: percentage, time left and the input time reached.
    let progress = (!args.quiet && std::io::stderr().is_terminal()).then(|| {
        let pb = indicatif::ProgressBar::new(PROGRESS_STEPS);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {percent:>3}%  {elapsed} elapsed, {eta} left  {msg}",
            )
            .expect("static template"),
        );
        (pb, extent)
    });
    let n = plan.nav.state_count();
    if plan.nav.cal.enabled() {
        summary.calibration = Some(CalibrationResult {
            value: navfuse_filter::Calibration::default(),
            std: navfuse_filter::Calibration::default(),
            estimated: plan.nav.cal,
            delay_s: plan.nav.gnss.delay_s,
        });
    }
    let smooth = args.smooth.then_some(args.smooth_grid_s);
    if smooth.is_some_and(|g| !(g.is_finite() && g > 0.0)) {
        fail!(
            Options,
            "--smooth-grid-s must be a positive number of seconds"
        );
    }
    let result = navfuse_filter::with_state_count!(n, N => drive::<N>(
            plan,
            rate,
            samples,
            args.start,
            file.as_mut().map(|(_, _, w)| w),
            args.keep_rows,
            summary,
            progress.as_ref(),
            smooth,
        ), _ => Err(ReplayError::Options(format!("unsupported error-state count {n}"))));
    if let Some((pb, _)) = &progress {
        pb.finish_and_clear();
    }
    result?;
    summary.states = n;
    let Some((out, tmp, writer)) = file else {
        return Ok(None);
    };
    let file = writer
        .finish()
        .and_then(|w| w.into_inner().map_err(|e| e.into_error()))
        .map_err(ReplayError::io("writing", out))?;
    Ok(Some(Pending::new(tmp, file)))
}

/// The innovation log when `--innovations` asks for it (after the solution is committed: a
/// failed run writes neither).
pub(crate) fn write_innovations_if_asked(args: &ReplayOptions, summary: &Summary) -> Result<()> {
    match &args.innovations {
        Some(path) => write_innovations(path, &summary.innovations),
        None => Ok(()),
    }
}

/// The innovation log, written atomically like the solution.
fn write_innovations(
    path: &Path,
    records: &[navfuse_filter::aiding::InnovationRecord],
) -> Result<()> {
    let tmp = AtomicFile::create(path)?;
    let mut w = navfuse_io::innovations::InnovationWriter::new(BufWriter::with_capacity(
        1 << 20,
        tmp.file()?,
    ))
    .map_err(ReplayError::io("writing", path))?;
    for r in records {
        w.write(
            r.t_s,
            r.source.as_str(),
            r.dof,
            r.nis,
            r.test_ratio,
            r.accepted,
        )
        .map_err(ReplayError::io("writing", path))?;
    }
    let file = w
        .finish()
        .and_then(|w| w.into_inner().map_err(|e| e.into_error()))
        .map_err(ReplayError::io("writing", path))?;
    Ok(tmp.commit(file)?)
}

/// Where solution rows go: the writer, counting them (smoothing, when asked, is the
/// session's: rows come here corrected).
struct Sink<'w> {
    writer: Option<&'w mut SolutionFileWriter<BufWriter<std::fs::File>>>,
    /// The rows, when they are kept.
    kept: Option<Vec<OutRow>>,
    io_err: Option<std::io::Error>,
    rows: u64,
    first_t: f64,
    last_t: f64,
}

impl Sink<'_> {
    fn row(&mut self, r: &SolutionRow) {
        self.rows += 1;
        if self.first_t.is_nan() {
            self.first_t = r.t_s;
        }
        self.last_t = r.t_s;
        let row = navfuse_session::out_row(r);
        if let Some(kept) = &mut self.kept {
            kept.push(row);
        }
        if let (Some(w), None) = (&mut self.writer, &self.io_err) {
            if let Err(e) = w.write(&row) {
                self.io_err = Some(e);
            }
        }
    }
}

/// The config's `[initial]` state holds at its `time_s` only: the run must start there.
/// `first_t` is the first IMU sample the run uses, `interval_s` the IMU interval, `start`
/// the `--start` given.
fn check_initial_time(
    time_s: f64,
    first_t: f64,
    interval_s: f64,
    start: Option<f64>,
) -> Result<()> {
    if (first_t - time_s).abs() <= interval_s * (1.0 + 1e-6) {
        return Ok(());
    }
    let (starts, from) = match start {
        Some(s) => (format!("--start {s} s"), s),
        None => (
            format!("the input's first IMU sample at {first_t} s"),
            first_t,
        ),
    };
    fail!(
        Options,
        "{starts} is {:.3} s away from the config's [initial] time_s = {time_s} s (more than one \
         IMU interval, {interval_s} s): the initial state holds at {time_s} s only. Either drop \
         the [initial] section from the config so the filter aligns itself, or start where the \
         state holds: --start {time_s} (or set [initial] time_s, and the state, to the start)",
        from - time_s
    )
}

#[allow(clippy::too_many_arguments)]
fn drive<const N: usize>(
    plan: &Plan,
    rate: OutputRate,
    samples: impl Iterator<Item = Result<Sample, ReadError>>,
    start: Option<f64>,
    writer: Option<&mut SolutionFileWriter<BufWriter<std::fs::File>>>,
    keep_rows: bool,
    summary: &mut Summary,
    progress: Option<&(indicatif::ProgressBar, Extent)>,
    smooth: Option<f64>,
) -> Result<()> {
    let mut session = Session::<N>::new(SessionParams {
        nav: plan.nav,
        align: plan.align,
        initial: plan.initial.as_ref().map(|(_, i)| *i),
        rate,
        edge: plan.imu_edge(),
        smooth_grid_s: smooth,
    })?;
    let mut sink = Sink {
        writer,
        kept: keep_rows.then(Vec::new),
        io_err: None,
        rows: 0,
        first_t: f64::NAN,
        last_t: f64::NAN,
    };
    let mut count = 0u64;
    // [initial] time_s against the first IMU sample, checked once the IMU interval is known
    // (the configured rate, else the first two samples). Nothing is written on an error.
    let mut initial_check = plan.initial.as_ref().and_then(|(t, _)| *t);
    let mut first_imu_t = f64::NAN;
    for s in samples {
        let s = s?;
        if let Sample::Imu(imu) = &s {
            if let Some(time_s) = initial_check {
                let configured = plan.imu_rate_hz.map(|hz| 1.0 / hz);
                if first_imu_t.is_nan() {
                    first_imu_t = imu.t_s;
                }
                let interval =
                    configured.or((imu.t_s > first_imu_t).then_some(imu.t_s - first_imu_t));
                if let Some(dt) = interval {
                    check_initial_time(time_s, first_imu_t, dt, start)?;
                    initial_check = None;
                }
            }
            count += 1;
            if count.is_multiple_of(16_384) {
                if let Some((pb, extent)) = progress {
                    let done = extent.fraction(count) * PROGRESS_STEPS as f64;
                    pb.set_position(done as u64);
                    pb.set_message(format!("t = {:.1} s", imu.t_s));
                }
            }
        }
        summary.seen.push(&s);
        session.push(s, &mut |r| sink.row(r));
    }
    if let Some((pb, _)) = progress {
        pb.set_position(PROGRESS_STEPS);
        if smooth.is_some() {
            // The backward pass has no input to count: say what the wait is for.
            pb.set_message("smoothing (backward pass)");
        }
    }
    for seg in session.finish(&mut |r| sink.row(r)) {
        summary.add_segment(seg);
    }
    if let Some(e) = sink.io_err {
        return Err(ReplayError::Io {
            what: "writing",
            path: "the solution".into(),
            source: e,
        });
    }
    summary.imu_read = count;
    summary.rows = sink.rows;
    summary.kept = sink.kept.unwrap_or_default();
    summary.t_first = sink.first_t;
    summary.t_last = sink.last_t;
    Ok(())
}
