//! What a replay did: counts of every input and aid, the alignment, segments, notes and
//! warnings; printed as the closing summary of `navfuse replay`.

use navfuse_core::units::DEG;
use navfuse_core::{GnssSample, Sample};
use navfuse_filter::{AlignMethod, Alignment, Event, Stats};
use navfuse_io::SkipLog;
use navfuse_session::SegmentRecord;
use std::io::Write;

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
    /// The solution rows, when [`ReplayOptions::keep_rows`](crate::ReplayOptions::keep_rows)
    /// asked for them.
    pub kept: Vec<navfuse_io::solution::OutRow>,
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
    pub(crate) fn push(&mut self, s: &Sample) {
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
    pub(crate) fn add_segment(&mut self, seg: SegmentRecord) {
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
            crate::calibration::print_estimates(c, out)?;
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
