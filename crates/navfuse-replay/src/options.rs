//! What a replay is asked to do: the inputs, the span, the outputs. The command line fills it
//! from its flags (the messages name those flags), the Python package from its arguments.

use crate::error::{ReplayError, Result};
use crate::summary::CalibrationResult;
use navfuse_core::Window;
use navfuse_io::output::Named;
use navfuse_io::TextFormat;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Drone logs or ROS bags (format detected by content); one, or several for a batch.
    pub logs: Vec<PathBuf>,
    /// Sensor setup (TOML); for logs, the autopilot's default when `None`.
    pub config: Option<PathBuf>,
    pub imu: Option<PathBuf>,
    pub gnss: Option<PathBuf>,
    /// Wheel-speed CSV, used when `[odometer]` is on.
    pub odo: Option<PathBuf>,
    /// Format of `imu`/`gnss`; guessed from their contents when `None`.
    pub format: Option<TextFormat>,
    /// Which IMU of a log (its instance number); the fastest (the primary among equals) when
    /// `None`.
    pub imu_instance: Option<u32>,
    /// ROS topics, chosen by message type when not given.
    pub read: navfuse_logs::ReadOptions,
    /// The solution file (CSV, or Parquet or MCAP by its extension); none written when `None` (for the
    /// commands that score the rows in memory, with `keep_rows`).
    pub out: Option<PathBuf>,
    /// Keep the solution rows in the summary ([`Summary::kept`](crate::Summary::kept)).
    pub keep_rows: bool,
    /// With an MCAP output and a ROS bag: copy the input topics too.
    pub with_inputs: bool,
    /// A batch's output directory (each solution DIR/NAME.csv).
    pub out_dir: Option<PathBuf>,
    /// Output rate (Hz); a row per IMU sample when `None`.
    pub out_rate: Option<f64>,
    /// Span in the input's time base (s); the start defaults to the config's initial time.
    pub start: Option<f64>,
    pub end: Option<f64>,
    /// GNSS epochs dropped in these windows.
    pub gnss_outage: Vec<Window>,
    /// The innovation log to write.
    pub innovations: Option<PathBuf>,
    /// No progress bar.
    pub quiet: bool,
    /// Backward smoothing pass, with snapshots this far apart (s; measurement epochs always).
    pub smooth: bool,
    pub smooth_grid_s: f64,
    /// Estimate the calibration states the config leaves fixed.
    pub calibrate: bool,
    /// Hold the calibration at these estimates (the second pass of `calibrate --apply`).
    pub apply_calibration: Option<CalibrationResult>,
}

impl Default for ReplayOptions {
    /// No inputs, no outputs, no progress bar, every option at its default.
    fn default() -> Self {
        ReplayOptions {
            logs: Vec::new(),
            config: None,
            imu: None,
            gnss: None,
            odo: None,
            format: None,
            imu_instance: None,
            read: navfuse_logs::ReadOptions::default(),
            out: None,
            keep_rows: false,
            with_inputs: false,
            out_dir: None,
            out_rate: None,
            start: None,
            end: None,
            gnss_outage: Vec::new(),
            innovations: None,
            quiet: true,
            smooth: false,
            smooth_grid_s: 1.0,
            calibrate: false,
            apply_calibration: None,
        }
    }
}

impl ReplayOptions {
    /// Every option at its default, the solution to `out`.
    pub fn quiet_to(out: PathBuf) -> Self {
        ReplayOptions {
            out: Some(out),
            ..ReplayOptions::default()
        }
    }

    /// Every file the replay reads, with its flag: an output must be none of them.
    pub fn inputs(&self) -> Vec<Named<'_>> {
        let mut v: Vec<Named<'_>> = self.logs.iter().map(|p| ("LOG", p.as_path())).collect();
        for (flag, p) in [
            ("--config", &self.config),
            ("--imu", &self.imu),
            ("--gnss", &self.gnss),
            ("--odo", &self.odo),
        ] {
            if let Some(p) = p {
                v.push((flag, p.as_path()));
            }
        }
        v
    }

    /// The checks of the options every replay makes before it opens a file.
    pub(crate) fn check(&self) -> Result<()> {
        if let Some(hz) = self.out_rate {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(ReplayError::Options(format!(
                    "--out-rate must be a positive number of Hz, got {hz}"
                )));
            }
        }
        if let Some(p) = self
            .innovations
            .as_deref()
            .filter(|p| navfuse_io::parquet_table::is_parquet_path(p))
        {
            return Err(ReplayError::Options(format!(
                "--innovations {}: the innovation log is CSV (only the solution, --out, can \
                 be Parquet)",
                p.display()
            )));
        }
        if let (Some(s), Some(e)) = (self.start, self.end) {
            // NaN compares as no order: an empty span too.
            if s.partial_cmp(&e) != Some(std::cmp::Ordering::Less) {
                return Err(ReplayError::Options(format!(
                    "--start {s} is not before --end {e}: the time span is empty"
                )));
            }
        }
        Ok(())
    }

    /// The solution file of a single replay, which a replay from the command line must have.
    pub fn out_file(&self) -> Result<&Path> {
        match (&self.out, &self.out_dir) {
            (Some(p), _) => Ok(p),
            (None, Some(_)) => Err(ReplayError::Options(
                "--out-dir is for several logs (or a directory of logs); give --out FILE.csv \
                 for the solution of one replay"
                    .into(),
            )),
            (None, None) => Err(ReplayError::Options(
                "give --out FILE.csv: the solution to write".into(),
            )),
        }
    }

    /// The output directory of a batch replay: `out_dir`, or `out` as scripts gave it
    /// before `--out-dir` existed.
    pub fn batch_dir(&self) -> Result<&Path> {
        match (&self.out_dir, &self.out) {
            (Some(d), _) => Ok(d),
            (None, Some(d)) => Ok(d),
            (None, None) => Err(ReplayError::Options(
                "give --out-dir DIR: each log's solution goes to DIR/NAME.csv".into(),
            )),
        }
    }

    /// These options with `--out-rate` capped at the IMU rate `imu_hz` (found as `from`
    /// says; when it is not known, as given), and when capped the summary's warning. A clamp
    /// rather than an error: one `--out-rate` serves a batch of logs whose IMUs differ
    /// (telemetry logs carry 1-4 Hz), and rows between IMU samples carry nothing of their
    /// own (the prediction advanced to the epoch), while an unbounded rate once filled a disk
    /// (issue 25). 1% above the rate passes, for clock jitter.
    pub(crate) fn capped_out_rate(
        &self,
        imu_hz: Option<f64>,
        from: &str,
    ) -> (ReplayOptions, Option<String>) {
        let mut capped = self.clone();
        let note = match (self.out_rate, imu_hz) {
            (Some(hz), Some(imu_hz)) if imu_hz > 0.0 && hz > imu_hz * 1.01 => {
                capped.out_rate = Some(imu_hz);
                Some(format!(
                    "warning: --out-rate {hz} Hz is above the IMU rate ({from}): rows at the \
                     IMU rate, {imu_hz:.3} Hz"
                ))
            }
            _ => None,
        };
        (capped, note)
    }

    /// Whether a GNSS epoch at `t` survives the span (from `start`) and the outages.
    pub(crate) fn keep_gnss(&self, start: Option<f64>, t: f64) -> bool {
        start.is_none_or(|s| t >= s)
            && self.end.is_none_or(|e| t <= e)
            && !self.gnss_outage.iter().any(|w| w.contains(t))
    }
}
