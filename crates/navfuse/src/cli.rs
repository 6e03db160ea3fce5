//! Command-line interface (clap). Raw arguments become validated options in each command.
//!
//! One vocabulary across commands (issue 25, item 10). The same concept has the same flag
//! in every command's `--help`; older names stay accepted as hidden aliases so that scripts
//! keep working:
//!
//! | concept | flag | hidden aliases |
//! |---|---|---|
//! | reference (truth) trajectory | `--reference FILE` | `--truth` |
//! | its format | `--reference-format kf-gins\|csv` | `--truth-format` |
//! | GNSS outage windows (dropped by replay, scored by evaluate) | `--gnss-outage START:DURATION` (repeatable) | `--gaps` |
//! | the one file a command writes | `--out FILE` | |
//! | the directory a command writes several files into | `--out-dir DIR` | `--out` |
//! | no progress bar, no `wrote FILE` lines | `-q`/`--quiet` (every command) | |
//! | sensor setup | `--config FILE` | |
//! | input format of IMU/GNSS files | `--format kf-gins\|csv` | |
//! | time span | `--start T`, `--end T` (s, the input's time base) | |
//!
//! `--gnss-outage` keeps the name most scripts used: the windows that `evaluate` scores are
//! the outages that `replay` made. A missing parent directory of any output, or a missing
//! `--out-dir`, is created, the same way in every command (`navfuse_io::output::create_parents`).

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "navfuse",
    version,
    about = "GPS/INS fusion: strapdown + error-state EKF with drifting bias states"
)]
pub struct Cli {
    /// No progress bar and no `wrote FILE` lines (results, warnings and errors still print).
    #[arg(long, short, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Replay recorded IMU and GNSS files through the filter and write the solution CSV.
    Replay(ReplayArgs),
    /// Score a solution CSV against a reference trajectory.
    Evaluate(EvaluateArgs),
    /// Describe a drone log: format, vehicle, messages and rates, IMUs, GNSS, segments.
    Info(InfoArgs),
    /// Replay a drone log and compare with the autopilot's own estimate.
    Compare(CompareArgs),
    /// Check a sensor setup, or write an annotated template.
    #[command(subcommand)]
    Config(ConfigCommand),
    /// Run the founding study's 1-D Kalman filter baselines (seed-kf) on speed, IMU or GNSS data.
    Baseline(crate::baseline::BaselineArgs),
    /// Simulate a seeded IMU/GNSS/truth data set with a matching sensor config.
    Simulate(crate::simulate::SimulateArgs),
    /// Plot a solution CSV (SVG figures and one HTML page), optionally against a reference.
    Report(crate::report::ReportArgs),
    /// Write a solution's track as GeoJSON, KML or GPX.
    Track(crate::report::TrackArgs),
    /// Allan deviation of a static IMU recording and the [imu] noise keys it gives.
    Allan(crate::allan::AllanArgs),
    /// Multi-position IMU calibration (biases, scale factors, misalignment) of a raw
    /// recording into an [imu.calibration] snippet.
    ImuCal(crate::imu_cal::ImuCalArgs),
    /// Estimate the GNSS lever arm, GNSS latency and odometer scale from a replay (same
    /// inputs as `replay`) and print them with a TOML snippet.
    Calibrate(crate::calibrate::CalibrateArgs),
    /// Run live: serial IMU and GNSS sources through the filter to the solution CSV.
    Run(crate::live::RunArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum InputFormat {
    /// KF-GINS text: IMU increments + GNSS position file (.gz accepted).
    KfGins,
    /// Generic CSV with named columns (imu.csv / gnss.csv).
    Csv,
}

impl From<InputFormat> for navfuse_io::TextFormat {
    fn from(f: InputFormat) -> Self {
        match f {
            InputFormat::KfGins => navfuse_io::TextFormat::KfGins,
            InputFormat::Csv => navfuse_io::TextFormat::Csv,
        }
    }
}

pub use navfuse_core::Window;

/// Which topic of a ROS bag is which sensor; chosen by message type when omitted.
#[derive(Debug, Args, Clone, Default, PartialEq, Eq)]
pub struct TopicArgs {
    /// ROS bag: the sensor_msgs/Imu topic.
    #[arg(long, value_name = "TOPIC")]
    pub imu_topic: Option<String>,
    /// ROS bag: the sensor_msgs/NavSatFix topic.
    #[arg(long, value_name = "TOPIC")]
    pub gnss_topic: Option<String>,
    /// ROS bag: the GNSS velocity topic (geometry_msgs/TwistWithCovarianceStamped or
    /// TwistStamped, ENU).
    #[arg(long, value_name = "TOPIC")]
    pub gnss_vel_topic: Option<String>,
    /// ROS bag: the wheel odometry topic (nav_msgs/Odometry); its forward speed aids.
    #[arg(long, value_name = "TOPIC")]
    pub odom_topic: Option<String>,
    /// ROS bag: the sensor_msgs/MagneticField topic.
    #[arg(long, value_name = "TOPIC")]
    pub mag_topic: Option<String>,
}

impl TopicArgs {
    pub fn read_options(&self) -> navfuse_logs::ReadOptions {
        navfuse_logs::ReadOptions {
            topics: navfuse_logs::RosTopics {
                imu: self.imu_topic.clone(),
                gnss: self.gnss_topic.clone(),
                gnss_vel: self.gnss_vel_topic.clone(),
                odom: self.odom_topic.clone(),
                mag: self.mag_topic.clone(),
            },
        }
    }
}

#[derive(Debug, Args, Clone)]
pub struct ReplayArgs {
    /// A drone log (PX4 ULog, ArduPilot DataFlash .bin, MAVLink .tlog) or a ROS bag (ROS 1
    /// .bag, ROS 2 .mcap or .db3), detected by content.
    #[arg(value_name = "LOG")]
    pub logs: Vec<PathBuf>,
    /// Sensor setup (TOML); for logs, the PX4 or ArduPilot default when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// IMU file (with --gnss, instead of a log).
    #[arg(long)]
    pub imu: Option<PathBuf>,
    /// GNSS file.
    #[arg(long)]
    pub gnss: Option<PathBuf>,
    /// Wheel-speed CSV (`t_s, speed_mps`), with --imu/--gnss; used when `[odometer]` is on.
    #[arg(long)]
    pub odo: Option<PathBuf>,
    /// Input format of --imu/--gnss; guessed from the file contents when omitted.
    #[arg(long, value_enum)]
    pub format: Option<InputFormat>,
    /// Which IMU of a log (its instance number); the fastest one when omitted (the lowest instance among equally fast ones: the primary).
    #[arg(long)]
    pub imu_instance: Option<u32>,
    #[command(flatten)]
    pub topics: TopicArgs,
    /// Solution CSV to write; a name ending in `.parquet` writes the same columns and
    /// values as Parquet (for pandas, pyarrow, DuckDB; `evaluate` and `report` read it too);
    /// one ending in `.mcap` writes the solution as MCAP for Foxglove and ROS 2
    /// (foxglove.LocationFix, FrameTransform, PoseInFrame, a status message,
    /// nav_msgs/Odometry, sensor_msgs/NavSatFix).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// With `--out FILE.mcap` and a ROS bag: copy every input topic into the MCAP too.
    #[arg(long)]
    pub with_inputs: bool,
    /// With several logs (or a directory of logs): write each solution to DIR/NAME.csv.
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Output rate (Hz); rows at every IMU sample when omitted.
    #[arg(long)]
    pub out_rate: Option<f64>,
    /// Start time in the input's time base (default: the config's initial time, else the first sample).
    #[arg(long)]
    pub start: Option<f64>,
    /// End time in the input's time base.
    #[arg(long)]
    pub end: Option<f64>,
    /// Drop GNSS epochs in [START, START+DURATION); repeatable.
    #[arg(long = "gnss-outage", value_name = "START:DURATION")]
    pub gnss_outage: Vec<Window>,
    /// Also write the innovation log here: one row per aiding update (time_s, source, dof,
    /// nis, test_ratio, accepted).
    #[arg(long, value_name = "FILE")]
    pub innovations: Option<PathBuf>,
    /// No progress bar (the global `-q/--quiet`).
    #[arg(skip)]
    pub quiet: bool,
    /// Run a backward Rauch-Tung-Striebel pass and write the smoothed solution.
    #[arg(long)]
    pub smooth: bool,
    /// Spacing of the stored forward-pass snapshots for --smooth (s); measurement epochs are
    /// always stored.
    #[arg(long, default_value_t = 1.0)]
    pub smooth_grid_s: f64,
}

impl ReplayArgs {
    /// The replay these flags ask for.
    pub fn options(&self) -> navfuse_replay::ReplayOptions {
        navfuse_replay::ReplayOptions {
            logs: self.logs.clone(),
            config: self.config.clone(),
            imu: self.imu.clone(),
            gnss: self.gnss.clone(),
            odo: self.odo.clone(),
            format: self.format.map(Into::into),
            imu_instance: self.imu_instance,
            read: self.topics.read_options(),
            out: self.out.clone(),
            keep_rows: false,
            with_inputs: self.with_inputs,
            out_dir: self.out_dir.clone(),
            out_rate: self.out_rate,
            start: self.start,
            end: self.end,
            gnss_outage: self.gnss_outage.clone(),
            innovations: self.innovations.clone(),
            quiet: self.quiet,
            smooth: self.smooth,
            smooth_grid_s: self.smooth_grid_s,
            calibrate: false,
            apply_calibration: None,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TruthFormat {
    /// KF-GINS `.nav` truth.
    KfGins,
    /// CSV with named columns (truth.csv).
    Csv,
}

impl From<TruthFormat> for navfuse_io::TextFormat {
    fn from(f: TruthFormat) -> Self {
        match f {
            TruthFormat::KfGins => navfuse_io::TextFormat::KfGins,
            TruthFormat::Csv => navfuse_io::TextFormat::Csv,
        }
    }
}

#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Solution CSV written by `navfuse replay`.
    #[arg(long)]
    pub solution: PathBuf,
    /// Reference (truth) trajectory: KF-GINS `.nav` or CSV, told apart by content.
    #[arg(long, alias = "truth", value_name = "FILE")]
    pub reference: PathBuf,
    /// Format of --reference; told apart by content when omitted.
    #[arg(long, alias = "truth-format", value_enum)]
    pub reference_format: Option<TruthFormat>,
    /// Score only reference epochs at or after this time.
    #[arg(long)]
    pub start: Option<f64>,
    /// Score only reference epochs before this time.
    #[arg(long)]
    pub end: Option<f64>,
    /// Report the maximum horizontal error inside each GNSS outage window (the windows given
    /// to `replay --gnss-outage`); repeatable.
    #[arg(long = "gnss-outage", alias = "gaps", value_name = "START:DURATION")]
    pub gnss_outage: Vec<Window>,
    /// The run's sensor setup, for its GNSS gate (`gnss.gate_probability`), from which the
    /// consistency check recovers the NIS; the filter's default gate without it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The run's innovation log (`replay --innovations`): judge every aiding source in it,
    /// GNSS included, from one NIS per update.
    #[arg(long, value_name = "FILE")]
    pub innovations: Option<PathBuf>,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The log.
    pub log: PathBuf,
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The log.
    pub log: PathBuf,
    /// Sensor setup; the PX4 or ArduPilot default when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Which IMU (instance number); the fastest one when omitted (the lowest instance among equally fast ones: the primary).
    #[arg(long)]
    pub imu_instance: Option<u32>,
    /// Also write the replayed solution here.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write the onboard estimate in the solution CSV columns.
    #[arg(long, value_name = "FILE")]
    pub out_onboard: Option<PathBuf>,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

impl CompareArgs {
    pub fn options(&self) -> navfuse_replay::compare::CompareOptions {
        navfuse_replay::compare::CompareOptions {
            log: self.log.clone(),
            config: self.config.clone(),
            imu_instance: self.imu_instance,
            out: self.out.clone(),
            out_onboard: self.out_onboard.clone(),
        }
    }
}

#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Validate a config: every error names the key, its line and the accepted range. A file
    /// with a [sources] table is checked as a `navfuse run --live` file.
    Check { file: PathBuf },
    /// Print an annotated template with every key (redirect it to a file).
    Init,
    /// Print the sensor setup a drone log's parameters give (board trim, lever arm, GNSS
    /// delay) over its autopilot's default, as a TOML file to edit (redirect it to a file).
    FromLog { log: PathBuf },
}
