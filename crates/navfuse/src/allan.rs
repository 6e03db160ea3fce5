//! `navfuse allan`: overlapping Allan deviation of a static IMU recording per axis, the
//! noise coefficients (ARW, VRW, bias instability, rate random walk) and the `[imu]` config
//! keys they give. The work is navfuse-report's [`navfuse_report::command::allan`] (the math
//! in [`navfuse_report::allan`]); this module holds the arguments and prints.

use crate::cli::InputFormat;
use anyhow::Result;
use clap::Args;
use navfuse_report::command::{self, AllanOptions};
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct AllanArgs {
    /// IMU recording of a unit at rest (hours of it for the bias terms).
    pub imu: PathBuf,
    /// Input format; told apart by content when omitted.
    #[arg(long, value_enum)]
    pub format: Option<InputFormat>,
    /// Write allan.svg, allan.csv and imu-noise.toml into this directory (created if missing).
    #[arg(long, alias = "out", value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// No `wrote FILE` lines (the global `-q/--quiet`).
    #[arg(skip)]
    pub quiet: bool,
}

pub fn allan(args: &AllanArgs) -> Result<()> {
    let outcome = command::allan(&AllanOptions {
        imu: args.imu.clone(),
        format: args.format.map(Into::into),
        out_dir: args.out_dir.clone(),
    })?;
    for w in &outcome.written.warnings {
        eprintln!("warning: {w}");
    }
    // The files are written first: a closed stdout (`| head`) must not lose them.
    let mut out = std::io::stdout().lock();
    write!(out, "{}", outcome.text)?;
    for p in outcome.written.files.iter().filter(|_| !args.quiet) {
        writeln!(out, "wrote {}", p.display())?;
    }
    Ok(())
}
