//! `navfuse replay`: sources -> time-ordered merge -> navigator -> solution CSV.

use crate::cli::{InputFormat, ReplayArgs, Window};
use anyhow::{bail, Context, Result};
use navfuse_config::Plan;
use navfuse_core::units::DEG;
use navfuse_core::{GnssSample, ImuSample, Sample};
use navfuse_filter::{AlignMethod, Alignment, Event, OutputRate, SolutionRow, Stats};
use navfuse_io::csvfmt::{self, RateHold};
use navfuse_io::output::{refuse_overwrite, AtomicFile, Pending};
use navfuse_io::solution::SolutionWriter;
use navfuse_io::{kfgins, Merged, ReadError, SkipLog};
use navfuse_session::{SegmentRecord, Session, SessionParams};
use std::io::{BufWriter, IsTerminal, Write};
use std::path::Path;
use std::time::Instant;

/// What a replay did, for the closing summary.
#[derive(Debug, Default)]
pub struct Summary {
    pub stats: Stats,
    /// IMU samples read from the input in the selected span (the filter's count starts at
    /// alignment).
    pub imu_read: u64,
    pub rows: u64,
    pub gnss_in_file: usize,
    pub gnss_excluded: usize,
    pub skipped: Vec<(String, SkipLog)>,
    pub wall_s: f64,
    pub t_first: f64,
    pub t_last: f64,
    pub states: usize,
    pub alignment: Option<Alignment>,
    /// Alignments made again in motion after GNSS disagreed with the attitude.
    pub realignments: Vec<Alignment>,
    pub events: Vec<Event>,
    pub segments: Vec<Segment>,
    /// Lines about the source (log format, IMU chosen, degraded mode).
    pub notes: Vec<String>,
    /// Final calibration values and std, when any is estimated (last segment).
    pub calibration: Option<CalibrationResult>,
    /// Every aiding update of the run, when the innovation log was asked for.
    pub innovations: Vec<navfuse_filter::aiding::InnovationRecord>,
    /// First and last IMU time in the input before `--start`/`--end` (to say why a span is
    /// empty).
    pub imu_input_span: Option<(f64, f64)>,
    /// What the alignment had to work with, to say why it never completed.
    pub seen: Seen,
    /// Partial trouble with the input (a cut log, undecodable bytes), one warning each.
    pub trouble: Vec<String>,
}

/// What the stream offered the alignment: GNSS epochs, the fastest GNSS ground speed, the
/// first fix's latitude, magnetometer samples.
#[derive(Debug, Clone, Copy)]
pub struct Seen {
    pub gnss: u64,
    pub max_speed_mps: f64,
    pub lat_rad: Option<f64>,
    pub mag: u64,
    last_fix: Option<GnssSample>,
}

impl Default for Seen {
    fn default() -> Self {
        Seen {
            gnss: 0,
            max_speed_mps: f64::NAN,
            lat_rad: None,
            mag: 0,
            last_fix: None,
        }
    }
}

impl Seen {
    fn push(&mut self, s: &Sample) {
        match s {
            Sample::Gnss(g) if g.is_finite() => {
                self.gnss += 1;
                self.lat_rad.get_or_insert(g.lat_rad);
                let speed = match (g.vel_n_mps, &self.last_fix) {
                    (Some(v), _) => Some(v.x.hypot(v.y)),
                    (None, Some(p)) if g.t_s > p.t_s => {
                        let (rm, rn) = navfuse_core::wgs84::radii(p.lat_rad);
                        let dn = (g.lat_rad - p.lat_rad) * (rm + p.height_m);
                        let de = navfuse_core::wgs84::wrap_pi(g.lon_rad - p.lon_rad)
                            * (rn + p.height_m)
                            * p.lat_rad.cos();
                        Some(dn.hypot(de) / (g.t_s - p.t_s))
                    }
                    _ => None,
                };
                if let Some(v) = speed.filter(|v| v.is_finite()) {
                    self.max_speed_mps = if self.max_speed_mps.is_nan() {
                        v
                    } else {
                        self.max_speed_mps.max(v)
                    };
                }
                self.last_fix = Some(*g);
            }
            Sample::Mag(_) => self.mag += 1,
            _ => {}
        }
    }
}

/// The calibration a run ended with.
#[derive(Debug, Clone, Copy)]
pub struct CalibrationResult {
    pub value: navfuse_filter::Calibration,
    pub std: navfuse_filter::Calibration,
    /// What was estimated (the rest stayed at the configured values).
    pub estimated: navfuse_filter::CalibrationParams,
    /// The configured `[gnss] delay_s` the time offset adds to (s).
    pub delay_s: f64,
}

/// One stretch of monotonic time (a new one starts when the recording clock restarts).
#[derive(Debug, Default, Clone)]
pub struct Segment {
    pub t_first: f64,
    pub t_last: f64,
    pub stats: Stats,
    pub alignment: Option<Alignment>,
    /// No GNSS fix and no `[initial]` position: the rows start at an arbitrary origin
    /// (latitude 0, longitude 0, height 0).
    pub no_position: bool,
}

impl Summary {
    /// Fold a closed segment of the session into the summary.
    fn add_segment(&mut self, seg: SegmentRecord) {
        if seg.t_first.is_finite() {
            self.segments.push(Segment {
                t_first: seg.t_first,
                t_last: seg.t_last,
                stats: seg.stats,
                alignment: seg.alignment,
                no_position: seg.no_position,
            });
        }
        self.realignments.extend(seg.realignments);
        if self.alignment.is_none() {
            self.alignment = seg.alignment;
        }
        self.events.extend(seg.events);
        self.innovations.extend(seg.innovations);
        self.stats = self.stats.merged(&seg.stats);
        if let (Some(c), Some((value, std))) = (&mut self.calibration, seg.calibration) {
            c.value = value;
            c.std = std;
        }
    }

    /// The run's partial trouble, one `warning: ...` line each: a cut log, undecodable bytes,
    /// unreadable lines of an input file (for summaries that are not printed whole, such as
    /// the batch table).
    pub fn trouble(&self) -> Vec<String> {
        let mut v = self.trouble.clone();
        for (file, log) in &self.skipped {
            if log.count > 0 {
                v.push(format!(
                    "warning: {file}: {} lines could not be read and were skipped (first: {})",
                    log.count,
                    log.first.first().map_or("", String::as_str)
                ));
            }
        }
        v
    }

    /// The summary: notes and trouble, the alignment, the time span, what each input and aid
    /// contributed, skipped lines and segments, warnings, rows and speed.
    pub fn print(&self, out: &mut impl Write) -> std::io::Result<()> {
        for n in &self.notes {
            writeln!(out, "{n}")?;
        }
        for t in &self.trouble {
            writeln!(out, "{t}")?;
        }
        writeln!(out, "error states: {}", self.states)?;
        self.print_alignment(out)?;
        self.print_time_span(out)?;
        self.print_counts(out)?;
        self.print_skipped_and_segments(out)?;
        for e in &self.events {
            writeln!(out, "warning: {}", e.what)?;
        }
        writeln!(out, "solution rows: {}", self.rows)?;
        let rate = self.stats.imu_samples as f64 / self.wall_s.max(1e-9);
        writeln!(
            out,
            "wall time: {:.3} s ({:.0} samples/s)",
            self.wall_s, rate
        )
    }

    /// The alignment: how, when and the attitude it found; then the realignments.
    fn print_alignment(&self, out: &mut impl Write) -> std::io::Result<()> {
        if let Some(a) = &self.alignment {
            let (r, p, y) = (a.rpy_rad.x / DEG, a.rpy_rad.y / DEG, a.rpy_rad.z / DEG);
            let std = a.att_std_rad / DEG;
            let method = align_method(&a.method);
            writeln!(out, "alignment: {method}")?;
            if a.t_s.is_finite() {
                use navfuse_io::fmt_value;
                writeln!(
                    out,
                    "alignment done at {:.3} s: roll {r:.3} pitch {p:.3} yaw {y:.3} deg, std {} {} {} deg",
                    a.t_s,
                    fmt_value(std.x, 3),
                    fmt_value(std.y, 3),
                    fmt_value(std.z, 3)
                )?;
            }
        }
        if !self.realignments.is_empty() {
            writeln!(
                out,
                "realignments: {} (GNSS disagreed with the attitude)",
                self.realignments.len()
            )?;
        }
        for a in &self.realignments {
            let (r, p, y) = (a.rpy_rad.x / DEG, a.rpy_rad.y / DEG, a.rpy_rad.z / DEG);
            writeln!(
                out,
                "realignment done at {:.3} s: roll {r:.3} pitch {p:.3} yaw {y:.3} deg",
                a.t_s
            )?;
        }
        Ok(())
    }

    /// The span of sample time the solution rows cover.
    fn print_time_span(&self, out: &mut impl Write) -> std::io::Result<()> {
        if self.segments.len() > 1 {
            // The clocks of the segments overlap: one span from the first row to the last
            // would mean nothing. Each segment's span is listed below.
            let total: f64 = self
                .segments
                .iter()
                .filter(|g| g.t_last.is_finite() && g.t_first.is_finite())
                .map(|g| (g.t_last - g.t_first).max(0.0))
                .sum();
            writeln!(
                out,
                "time span: {:.1} s in {} segments (listed below)",
                total,
                self.segments.len()
            )?;
        } else if self.t_first.is_finite() && self.t_last.is_finite() {
            writeln!(
                out,
                "time span: {:.3} .. {:.3} s ({:.1} s)",
                self.t_first,
                self.t_last,
                self.t_last - self.t_first
            )?;
        } else {
            writeln!(out, "time span: none (no solution row)")?;
        }
        Ok(())
    }

    /// What each input and aid contributed: samples, faults, updates used and rejected,
    /// the calibration estimates.
    fn print_counts(&self, out: &mut impl Write) -> std::io::Result<()> {
        let s = &self.stats;
        writeln!(out, "imu samples: {}", s.imu_samples)?;
        writeln!(
            out,
            "imu faults: {} non-finite, {} duplicate, {} backwards, {} gaps coasted, {} saturated",
            s.imu_nonfinite, s.imu_duplicates, s.imu_backwards, s.imu_gaps, s.imu_saturated
        )?;
        writeln!(
            out,
            "gnss epochs: {} in file, {} excluded by --gnss-outage/--start/--end, {} bad, {} failed quality checks, {} stale",
            self.gnss_in_file, self.gnss_excluded, s.gnss_bad, s.gnss_quality, s.gnss_stale
        )?;
        writeln!(
            out,
            "gnss position: {} used, {} rejected",
            s.gnss_pos_used, s.gnss_pos_rejected
        )?;
        writeln!(
            out,
            "gnss velocity: {} used, {} rejected",
            s.gnss_vel_used, s.gnss_vel_rejected
        )?;
        writeln!(out, "gnss resets: {}", s.gnss_resets)?;
        writeln!(
            out,
            "zero-velocity updates: {} used, {} rejected",
            s.zupt_used, s.zupt_rejected
        )?;
        writeln!(
            out,
            "zero-rate updates: {} used, {} rejected",
            s.zaru_used, s.zaru_rejected
        )?;
        if s.nhc_used + s.nhc_rejected > 0 {
            writeln!(
                out,
                "non-holonomic constraint: {} used, {} rejected",
                s.nhc_used, s.nhc_rejected
            )?;
        }
        if s.odo_used + s.odo_rejected > 0 {
            writeln!(
                out,
                "wheel speed: {} used, {} rejected",
                s.odo_used, s.odo_rejected
            )?;
        }
        if s.baro_used + s.baro_rejected > 0 {
            writeln!(
                out,
                "barometric height: {} used, {} rejected",
                s.baro_used, s.baro_rejected
            )?;
        }
        if let Some(c) = &self.calibration {
            crate::calibrate::print_estimates(c, out)?;
        }
        if s.mag_used + s.mag_rejected > 0 {
            writeln!(
                out,
                "magnetometer heading: {} used, {} rejected",
                s.mag_used, s.mag_rejected
            )?;
        }
        if s.heading_used + s.heading_rejected + s.heading_invalid > 0 {
            writeln!(
                out,
                "gnss heading: {} used, {} rejected, {} flagged invalid",
                s.heading_used, s.heading_rejected, s.heading_invalid
            )?;
        }
        if s.covariance_resets > 0 || s.numerical_rejections > 0 {
            writeln!(
                out,
                "numerical: {} covariance resets, {} rejected updates",
                s.covariance_resets, s.numerical_rejections
            )?;
        }
        Ok(())
    }

    /// The lines skipped in each input file, and the segments if the clock restarted.
    fn print_skipped_and_segments(&self, out: &mut impl Write) -> std::io::Result<()> {
        for (file, log) in &self.skipped {
            if log.count > 0 {
                writeln!(out, "skipped lines in {file}: {}", log.count)?;
                for l in &log.first {
                    writeln!(out, "  {l}")?;
                }
            }
        }
        if self.segments.len() > 1 {
            writeln!(
                out,
                "segments: {} (the recording clock restarted)",
                self.segments.len()
            )?;
            for (i, g) in self.segments.iter().enumerate() {
                writeln!(
                    out,
                    "  segment {}: {:.3} .. {:.3} s, {} imu samples, {} gnss used",
                    i + 1,
                    g.t_first,
                    g.t_last,
                    g.stats.imu_samples,
                    g.stats.gnss_pos_used
                )?;
            }
        }
        Ok(())
    }
}

/// How the alignment was done, as the summary says it.
fn align_method(m: &AlignMethod) -> String {
    match *m {
        AlignMethod::Given => "initial attitude from the config".to_string(),
        AlignMethod::Gyrocompass { static_s } => {
            format!("static levelling and gyrocompass over {static_s:.1} s")
        }
        AlignMethod::Magnetometer { static_s } => {
            format!("levelling ({static_s:.1} s at rest) and magnetometer heading")
        }
        AlignMethod::YawBank {
            static_s,
            hypotheses,
        } => {
            format!("levelling ({static_s:.1} s at rest) and a bank of {hypotheses} yaw hypotheses on GNSS")
        }
        AlignMethod::InMotion { window_s } => {
            format!("in motion, attitude from specific force against GNSS velocity change over {window_s:.1} s")
        }
        AlignMethod::InMotionBank {
            window_s,
            hypotheses,
        } => {
            format!("in motion, tilt from specific force against GNSS velocity change over {window_s:.1} s, yaw from a bank of {hypotheses} hypotheses on GNSS")
        }
        AlignMethod::GnssHeading { static_s } if static_s > 0.0 => {
            format!("levelling ({static_s:.1} s at rest) and the dual-antenna GNSS heading")
        }
        AlignMethod::GnssHeading { .. } => {
            "in motion, levelling on the last window and the dual-antenna GNSS heading".to_string()
        }
    }
}

/// Guess a file's format: CSV files start with a header row of names, KF-GINS text with a number.
pub(crate) fn detect_format(imu: &Path) -> Result<InputFormat> {
    let mut lines = navfuse_io::text::Lines::open(imu)?;
    while let Some((_, line)) = lines
        .next_line()
        .with_context(|| format!("reading {}", imu.display()))?
    {
        let l = String::from_utf8_lossy(line);
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        return Ok(
            if l.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) {
                InputFormat::Csv
            } else {
                InputFormat::KfGins
            },
        );
    }
    bail!("{}: the file is empty", imu.display())
}

pub(crate) type ImuIter = Box<dyn Iterator<Item = Result<ImuSample, ReadError>> + Send>;

/// The opened inputs: the IMU stream, the GNSS epochs, the GNSS file's skipped lines, the
/// IMU file's skipped lines (filled when the stream ends) and the format they were read as.
type Inputs = (
    ImuIter,
    Vec<GnssSample>,
    SkipLog,
    std::sync::Arc<std::sync::Mutex<SkipLog>>,
    InputFormat,
);

/// Open the IMU and GNSS inputs of one format.
fn open_inputs(format: Option<InputFormat>, imu_path: &Path, gnss_path: &Path) -> Result<Inputs> {
    let format = match format {
        Some(f) => f,
        None => {
            let (fi, fg) = (detect_format(imu_path)?, detect_format(gnss_path)?);
            if fi != fg {
                let (csv, other) = if fi == InputFormat::Csv {
                    (imu_path, gnss_path)
                } else {
                    (gnss_path, imu_path)
                };
                bail!(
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
        InputFormat::KfGins => {
            let r = kfgins::ImuReader::open(imu_path)?;
            (
                Box::new(SkipTracking::new(r, imu_skips.clone(), |r| &r.skipped)),
                kfgins::read_gnss(gnss_path)?,
            )
        }
        InputFormat::Csv => {
            let r = csvfmt::ImuCsvReader::open(imu_path, RateHold::Forward)?;
            (
                Box::new(SkipTracking::new(r, imu_skips.clone(), |r| &r.skipped)),
                csvfmt::read_gnss(gnss_path)?,
            )
        }
    };
    if gnss.is_empty() && gskip.count > 0 {
        // A file of nothing but unreadable lines is not a run without GNSS.
        bail!(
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
pub fn replay(args: &ReplayArgs) -> Result<Summary> {
    if let Some(hz) = args.out_rate {
        if !(hz.is_finite() && hz > 0.0) {
            bail!("--out-rate must be a positive number of Hz, got {hz}");
        }
    }
    if let (Some(s), Some(e)) = (args.start, args.end) {
        // NaN compares as no order: an empty span too.
        if s.partial_cmp(&e) != Some(std::cmp::Ordering::Less) {
            bail!("--start {s} is not before --end {e}: the time span is empty");
        }
    }
    let out = args.out_file()?;
    let mut outputs = vec![("--out", out)];
    if let Some(p) = &args.innovations {
        outputs.push(("--innovations", p.as_path()));
    }
    refuse_overwrite(&args.inputs(), &outputs)?;
    if crate::ros_out::is_mcap(out) {
        return replay_to_mcap(args, out);
    }
    if args.with_inputs {
        bail!("--with-inputs needs --out FILE.mcap");
    }
    match (args.logs.as_slice(), &args.imu, &args.gnss) {
        ([log], None, None) if !log.is_dir() => crate::logs::replay_log(log, args, out),
        ([], Some(imu), Some(gnss)) => replay_files(args, imu, gnss),
        ([], _, _) => bail!("give a log file, or both --imu and --gnss"),
        ([_, ..], None, None) => bail!("several logs are replayed as a batch, with --out-dir"),
        _ => bail!("give either a log file or --imu/--gnss files, not both"),
    }
}

/// `--out FILE.mcap`: the replay's solution CSV, written next to the MCAP and removed
/// after, becomes the MCAP's messages.
fn replay_to_mcap(args: &ReplayArgs, out: &Path) -> Result<Summary> {
    let name = out
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let csv = out.with_file_name(format!(".{name}.{}.csv", std::process::id()));
    struct Remove<'a>(&'a Path);
    impl Drop for Remove<'_> {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(self.0);
        }
    }
    let _guard = Remove(&csv);
    let inner = ReplayArgs {
        out: Some(csv.clone()),
        with_inputs: false,
        ..args.clone()
    };
    let inputs = match (args.with_inputs, args.logs.as_slice()) {
        (false, _) => None,
        (true, [log]) => Some(log.as_path()),
        (true, _) => bail!("--with-inputs copies the topics of one ROS bag given as LOG"),
    };
    if let Some(p) = inputs {
        let fmt = navfuse_logs::detect_file(p)?;
        if !fmt.is_some_and(|f| f.is_ros()) {
            bail!(
                "--with-inputs copies the topics of a ROS bag; {} is not one",
                p.display()
            );
        }
    }
    let mut summary = replay(&inner)?;
    let n = crate::ros_out::write(&csv, out, inputs)?;
    summary
        .notes
        .push(format!("MCAP {}: {n} messages", out.display()));
    Ok(summary)
}

/// The KF-GINS / CSV file pair path.
fn replay_files(args: &ReplayArgs, imu_path: &Path, gnss_path: &Path) -> Result<Summary> {
    let config = args
        .config
        .as_ref()
        .context("--config is required with --imu/--gnss")?;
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
    let (out_rate, rate_note) = imu_hz.map_or((args.out_rate, None), |hz| {
        cap_out_rate(args.out_rate, hz, from)
    });
    let args = &ReplayArgs {
        out_rate,
        ..args.clone()
    };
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
    let pending = run_pipeline(&plan, samples, args, args.out_file()?, &mut summary, extent)?;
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
    pending.commit()?;
    write_innovations_if_asked(args, &summary)?;
    Ok(summary)
}

/// `calibrate`: estimate every calibration the config leaves fixed, from these initial stds
/// (the odometer scale only when wheel speeds are used).
pub(crate) fn calibration_overrides(plan: &mut Plan, args: &ReplayArgs) {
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
        .get_or_insert(crate::calibrate::LEVER_ARM_STD_M);
    c.time_offset_std_s
        .get_or_insert(crate::calibrate::TIME_OFFSET_STD_S);
    if plan.nav.odo.enabled {
        c.odo_scale_std
            .get_or_insert(crate::calibrate::ODO_SCALE_STD);
    }
}

/// Whether a GNSS epoch survives --start/--end/--gnss-outage.
pub(crate) fn keep_gnss(args: &ReplayArgs, start: Option<f64>, t: f64) -> bool {
    start.is_none_or(|s| t >= s)
        && args.end.is_none_or(|e| t <= e)
        && !args.gnss_outage.iter().any(|w: &Window| w.contains(t))
}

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
    args: &ReplayArgs,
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
        .filter(|g| keep_gnss(args, start, g.t_s))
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

/// Samples -> engine -> solution file (written atomically), for any source.
pub(crate) fn run_pipeline(
    plan: &Plan,
    samples: impl Iterator<Item = Result<Sample, ReadError>>,
    args: &ReplayArgs,
    out: &Path,
    summary: &mut Summary,
    extent: Extent,
) -> Result<Pending> {
    let mut plan = plan.clone();
    plan.nav.record_innovations = args.innovations.is_some();
    let plan = &plan;
    let tmp = AtomicFile::create(out)?;
    let mut writer = SolutionWriter::with_columns(
        BufWriter::with_capacity(1 << 20, tmp.file()?),
        plan.nav.cal.enabled(),
    )
    .with_context(|| format!("writing {}", out.display()))?;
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
        bail!("--smooth-grid-s must be a positive number of seconds");
    }
    let result = navfuse_filter::with_state_count!(n, N => drive::<N>(
            plan,
            rate,
            samples,
            args.start,
            &mut writer,
            summary,
            progress.as_ref(),
            smooth,
        ), _ => Err(anyhow::anyhow!("unsupported error-state count {n}")));
    if let Some((pb, _)) = &progress {
        pb.finish_and_clear();
    }
    result?;
    let file = writer
        .finish()
        .and_then(|w| w.into_inner().map_err(|e| e.into_error()))
        .with_context(|| format!("writing {}", out.display()))?;
    summary.states = n;
    Ok(Pending::new(tmp, file))
}

/// The IMU input of a run, for the reason a run has no solution.
pub(crate) struct ImuInput<'a> {
    pub path: &'a Path,
    /// The format it was read as (files; `None` for a drone log).
    pub format: Option<InputFormat>,
    /// Its lines that could not be read.
    pub unreadable: SkipLog,
}

fn format_name(f: InputFormat) -> &'static str {
    match f {
        InputFormat::KfGins => "kf-gins",
        InputFormat::Csv => "csv",
    }
}

/// A run that produced no navigation solution is an error saying why, in one sentence of its
/// own for each cause (issue 25, item 8): no IMU sample in the span, a wrong `--format`, a
/// malformed file, an empty file, no GNSS fix, an alignment that never completed (and why).
/// Its output is never committed. A run where only some segments lack a position says so in
/// its notes.
pub(crate) fn check_solution(
    summary: &mut Summary,
    args: &ReplayArgs,
    plan: &Plan,
    imu: &ImuInput,
) -> Result<()> {
    if summary.imu_read == 0 {
        bail!("{}", no_imu_reason(summary, args, imu));
    }
    // No fix at all in an input without GNSS (a bench recording) still estimates attitude,
    // velocity and biases, and says in the notes that the position is arbitrary; with GNSS in
    // the input but none used, the run means nothing.
    let lost = summary.segments.iter().filter(|g| g.no_position).count();
    if lost > 0 && lost == summary.segments.len() && summary.gnss_in_file > 0 {
        bail!(
            "no GNSS fix was used ({} epochs in the file, {} excluded by --gnss-outage/--start/--end) \
             and the config has no [initial] position: nothing places the solution on Earth",
            summary.gnss_in_file,
            summary.gnss_excluded
        );
    }
    for (i, g) in summary.segments.iter().enumerate() {
        if g.no_position {
            summary.notes.push(format!(
                "warning: segment {} ({:.3} .. {:.3} s) had no GNSS fix: its rows start at an \
                 arbitrary origin (latitude 0, longitude 0, height 0)",
                i + 1,
                g.t_first,
                g.t_last
            ));
        }
    }
    if summary.rows == 0 || summary.stats.imu_samples == 0 {
        bail!("{}", alignment_reason(summary, plan, imu.path));
    }
    Ok(())
}

/// Why no IMU sample reached the filter: an empty span, a file read in the wrong format, a
/// malformed file, or a file without data lines.
fn no_imu_reason(summary: &Summary, args: &ReplayArgs, imu: &ImuInput) -> String {
    let path = imu.path.display();
    let bad = &imu.unreadable;
    if let Some((t0, t1)) = summary.imu_input_span {
        let span = format!(
            "--start {} .. --end {}",
            args.start.map_or("-".into(), |s| s.to_string()),
            args.end.map_or("-".into(), |e| e.to_string())
        );
        return format!(
            "{path}: no IMU sample in the selected time span ({span}): the input's IMU samples \
             cover {t0:.3} .. {t1:.3} s"
        );
    }
    if bad.count > 0 {
        let first = bad.first.first().map_or("", String::as_str);
        let looks = detect_format(imu.path).ok();
        if let (Some(used), Some(looks)) = (imu.format, looks) {
            if used != looks {
                let why = match looks {
                    InputFormat::Csv => "it starts with a header row",
                    InputFormat::KfGins => "it has no header row",
                };
                return format!(
                    "{path}: read as {}, none of its {} lines is an IMU record, but {why} as {} \
                     files do: wrong format? give --format {}",
                    format_name(used),
                    bad.count,
                    format_name(looks),
                    format_name(looks)
                );
            }
        }
        return format!(
            "{path}: the file is malformed: none of its {} lines could be read as an IMU \
             sample (first: {first})",
            bad.count
        );
    }
    format!("{path}: the input holds no IMU sample")
}

/// A GNSS ground speed above which the track shows the heading (m/s), for the message.
const MOVING_MPS: f64 = 0.5;

/// Why the alignment never completed: what it needed and what the data lacked.
fn alignment_reason(summary: &Summary, plan: &Plan, imu: &Path) -> String {
    use navfuse_io::fmt_value;
    let (t0, t1) = (
        summary.segments.first().map_or(f64::NAN, |g| g.t_first),
        summary.segments.last().map_or(f64::NAN, |g| g.t_last),
    );
    let seen = &summary.seen;
    let need_s = plan.align.min_static_s;
    let mut why = Vec::new();
    let length = t1 - t0;
    if length.is_nan() || length < need_s {
        why.push(format!(
            "the IMU data lasts {} s, shorter than the {} s at rest that levelling needs",
            fmt_value(length.max(0.0), 3),
            fmt_value(need_s, 3)
        ));
    } else {
        // Gyrocompassing over the whole span, the best case: can the gyros see north?
        let imu_p = &plan.nav.imu;
        let bg = imu_p.gyro_bias_p0();
        let horiz = navfuse_core::wgs84::OMEGA_IE * seen.lat_rad.unwrap_or(0.0).cos();
        let yaw_std =
            (bg * bg + imu_p.gyro_arw * imu_p.gyro_arw / length).sqrt() / horiz.max(1e-12);
        if yaw_std > plan.align.gyrocompass_max_yaw_std_rad {
            why.push(format!(
                "the gyros are too noisy to find north at rest (gyrocompass yaw std {} deg, \
                 limit {} deg)",
                fmt_value(yaw_std / DEG, 3),
                fmt_value(plan.align.gyrocompass_max_yaw_std_rad / DEG, 3)
            ));
        }
    }
    if seen.mag == 0 || !plan.nav.mag.enabled {
        why.push("no magnetometer heading".to_string());
    }
    if seen.gnss == 0 {
        why.push("no GNSS fix in the span to find the heading by".to_string());
    } else if seen.max_speed_mps.is_nan() || seen.max_speed_mps < MOVING_MPS {
        why.push(format!(
            "GNSS never showed the vehicle moving (fastest {} m/s), so no heading could be \
             told from its track",
            if seen.max_speed_mps.is_nan() {
                "unknown".to_string()
            } else {
                fmt_value(seen.max_speed_mps, 2)
            }
        ));
    } else {
        why.push(format!(
            "the motion (GNSS up to {} m/s) never settled the heading",
            fmt_value(seen.max_speed_mps, 2)
        ));
    }
    format!(
        "{}: alignment never completed over the {} IMU samples read ({t0:.3} .. {t1:.3} s, \
         {} GNSS epochs in the span): {}; so there is no solution. Give an [initial] state, or \
         start with a rest of at least {} s, then move faster than walking pace for GNSS to \
         show the heading",
        imu.display(),
        summary.imu_read,
        summary.gnss_in_file - summary.gnss_excluded,
        why.join(", "),
        fmt_value(need_s, 3)
    )
}

/// The innovation log when `--innovations` asks for it (after the solution is committed: a
/// failed run writes neither).
pub(crate) fn write_innovations_if_asked(args: &ReplayArgs, summary: &Summary) -> Result<()> {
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
    .with_context(|| format!("writing {}", path.display()))?;
    for r in records {
        w.write(
            r.t_s,
            r.source.as_str(),
            r.dof,
            r.nis,
            r.test_ratio,
            r.accepted,
        )
        .with_context(|| format!("writing {}", path.display()))?;
    }
    let file = w
        .finish()
        .and_then(|w| w.into_inner().map_err(|e| e.into_error()))
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(tmp.commit(file)?)
}

/// Where solution rows go: the writer, counting them (smoothing, when asked, is the
/// session's: rows come here corrected).
struct Sink<'w> {
    writer: &'w mut SolutionWriter<BufWriter<std::fs::File>>,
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
        if self.io_err.is_none() {
            if let Err(e) = self.writer.write(&navfuse_session::out_row(r)) {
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
    bail!(
        "{starts} is {:.3} s away from the config's [initial] time_s = {time_s} s (more than one \
         IMU interval, {interval_s} s): the initial state holds at {time_s} s only. Either drop \
         the [initial] section from the config so the filter aligns itself, or start where the \
         state holds: --start {time_s} (or set [initial] time_s, and the state, to the start)",
        from - time_s
    )
}

/// `--out-rate` capped at the IMU rate (`imu_hz`, found as `from` says): the rate to use and,
/// when capped, a warning for the summary. A clamp rather than an error: one `--out-rate`
/// serves a batch of logs whose IMUs differ (telemetry logs carry 1-4 Hz), and rows between
/// IMU samples carry nothing of their own (the prediction advanced to the epoch), while an
/// unbounded rate once filled a disk (issue 25). 1% above the rate passes, for clock jitter.
pub(crate) fn cap_out_rate(
    out_hz: Option<f64>,
    imu_hz: f64,
    from: &str,
) -> (Option<f64>, Option<String>) {
    match out_hz {
        Some(hz) if imu_hz > 0.0 && hz > imu_hz * 1.01 => (
            Some(imu_hz),
            Some(format!(
                "warning: --out-rate {hz} Hz is above the IMU rate ({from}): rows at the IMU \
                 rate, {imu_hz:.3} Hz"
            )),
        ),
        _ => (out_hz, None),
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

#[allow(clippy::too_many_arguments)]
fn drive<const N: usize>(
    plan: &Plan,
    rate: OutputRate,
    samples: impl Iterator<Item = Result<Sample, ReadError>>,
    start: Option<f64>,
    writer: &mut SolutionWriter<BufWriter<std::fs::File>>,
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
        return Err(e).context("writing the solution");
    }
    summary.imu_read = count;
    summary.rows = sink.rows;
    summary.t_first = sink.first_t;
    summary.t_last = sink.last_t;
    Ok(())
}
