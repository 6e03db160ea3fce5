//! `navfuse imu-cal`: multi-position calibration of a raw IMU recording into an
//! `[imu.calibration]` snippet. Checks the arguments, calls navfuse-calib (reading, the math,
//! the pose detection, the snippet and its file are the library's), prints.

use crate::cli::InputFormat;
use anyhow::{bail, Result};
use clap::Args;
use navfuse_calib::recording::calibrate_file;
use navfuse_calib::CalOptions;
use navfuse_core::units::{DEG, DEG_PER_H};
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct ImuCalArgs {
    /// Raw IMU recording: at least six still poses (the faces up and down) with rotations
    /// between them (see the README's recording procedure).
    pub recording: PathBuf,
    /// Input format; told apart by content when omitted.
    #[arg(long, value_enum)]
    pub format: Option<InputFormat>,
    /// Latitude of the recording (deg): local gravity and the Earth rate.
    #[arg(long, allow_negative_numbers = true)]
    pub lat_deg: f64,
    /// Height above the ellipsoid (m).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub height_m: f64,
    /// Accelerometer bias instability (m/s^2): `[imu] accel_bias_std_mps2` from `navfuse allan`;
    /// widens each pose's std by how far the bias wanders between poses.
    #[arg(long, default_value_t = 0.0)]
    pub accel_bias_stability_mps2: f64,
    /// Gyro bias instability (deg/h): `[imu] gyro_bias_std_dph` from `navfuse allan`.
    #[arg(long, default_value_t = 0.0)]
    pub gyro_bias_stability_dph: f64,
    /// Shortest still pose kept (s).
    #[arg(long, default_value_t = 5.0)]
    pub min_pose_s: f64,
    /// Write the `[imu.calibration]` snippet here (parent directories created).
    #[arg(long, value_name = "FILE")]
    pub out_toml: Option<PathBuf>,
    /// No `wrote FILE` line (the global `-q/--quiet`).
    #[arg(skip)]
    pub quiet: bool,
}

pub fn imu_cal(args: &ImuCalArgs) -> Result<()> {
    if !(args.lat_deg.is_finite() && args.lat_deg.abs() <= 90.0) {
        bail!(
            "--lat-deg must be a latitude in [-90, 90], got {}",
            args.lat_deg
        );
    }
    if !(args.min_pose_s.is_finite() && args.min_pose_s >= 1.0) {
        bail!("--min-pose-s must be at least 1 s, got {}", args.min_pose_s);
    }
    let mut opts = CalOptions::at(args.lat_deg * DEG, args.height_m);
    opts.accel_bias_stability_mps2 = args.accel_bias_stability_mps2;
    opts.gyro_bias_stability_radps = args.gyro_bias_stability_dph * DEG_PER_H;
    opts.detect.min_pose_s = args.min_pose_s;
    let c = calibrate_file(
        &args.recording,
        args.format.map(Into::into),
        &opts,
        args.out_toml.as_deref(),
    )?;
    for w in &c.warnings {
        eprintln!("warning: {w}");
    }
    // The file is written first: a closed stdout (`| head`) must not lose it.
    let mut out = std::io::stdout().lock();
    write!(out, "{}\n{}", c.estimate.report(), c.snippet)?;
    if args.accel_bias_stability_mps2 == 0.0 || args.gyro_bias_stability_dph == 0.0 {
        // Without them the std hold white noise and the rests' own scatter, not how far the
        // biases wander between poses: on a MEMS unit they come out too small.
        writeln!(
            out,
            "note: the std assume biases that do not wander between poses; give \
             --accel-bias-stability-mps2 and --gyro-bias-stability-dph (the [imu] keys \
             `navfuse allan` prints) for std that cover the drift"
        )?;
    }
    if let (Some(p), false) = (&args.out_toml, args.quiet) {
        writeln!(out, "wrote {}", p.display())?;
    }
    Ok(())
}
