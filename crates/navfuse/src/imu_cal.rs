//! `navfuse imu-cal`: multi-position calibration of a raw IMU recording into an
//! `[imu.calibration]` snippet. Parses, reads the samples, calls navfuse-calib, prints; the
//! math, the pose detection and the snippet's text are the library's.

use crate::cli::InputFormat;
use crate::report::has_header_row;
use anyhow::{bail, Context, Result};
use clap::Args;
use navfuse_calib::{calibrate, CalOptions};
use navfuse_core::units::{DEG, DEG_PER_H};
use navfuse_core::ImuSample;
use navfuse_io::csvfmt::{ImuCsvReader, RateHold};
use navfuse_io::kfgins;
use navfuse_io::output::AtomicFile;
use std::io::Write;
use std::path::{Path, PathBuf};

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

fn read(path: &Path, format: InputFormat) -> Result<Vec<ImuSample>> {
    let mut out = Vec::new();
    let skipped = match format {
        InputFormat::KfGins => {
            let mut r = kfgins::ImuReader::open(path)?;
            for s in r.by_ref() {
                out.push(s?);
            }
            r.skipped
        }
        InputFormat::Csv => {
            let mut r = ImuCsvReader::open(path, RateHold::Forward)?;
            for s in r.by_ref() {
                out.push(s?);
            }
            r.skipped
        }
    };
    if skipped.count > 0 {
        eprintln!(
            "warning: {}: {} unreadable rows skipped (first: {})",
            path.display(),
            skipped.count,
            skipped.first.first().map_or("", String::as_str)
        );
    }
    Ok(out)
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
    let format = match args.format {
        Some(f) => f,
        None if has_header_row(&args.recording)? => InputFormat::Csv,
        None => InputFormat::KfGins,
    };
    if let Some(p) = &args.out_toml {
        navfuse_io::output::refuse_overwrite(
            &[("RECORDING", &args.recording)],
            &[("--out-toml", p)],
        )?;
    }
    let samples = read(&args.recording, format)?;
    let mut opts = CalOptions::at(args.lat_deg * DEG, args.height_m);
    opts.accel_bias_stability_mps2 = args.accel_bias_stability_mps2;
    opts.gyro_bias_stability_radps = args.gyro_bias_stability_dph * DEG_PER_H;
    opts.detect.min_pose_s = args.min_pose_s;
    let est = calibrate(&samples, &opts)
        .with_context(|| format!("{}: no calibration", args.recording.display()))?;
    let name = args
        .recording
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let snippet = est.toml_snippet(&name);
    // The file first: a closed stdout (`| head`) must not lose it.
    if let Some(p) = &args.out_toml {
        navfuse_io::output::create_parents(p)?;
        let out = AtomicFile::create(p)?;
        let mut f = out.file()?;
        f.write_all(snippet.as_bytes())
            .with_context(|| format!("writing {}", p.display()))?;
        out.commit(f)?;
    }
    let mut out = std::io::stdout().lock();
    write!(out, "{}\n{snippet}", est.report())?;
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
