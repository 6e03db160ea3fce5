//! `navfuse allan`: overlapping Allan deviation of a static IMU recording per axis, the
//! noise coefficients (ARW, VRW, bias instability, rate random walk) and the `[imu]` config
//! keys they give. The file is streamed once into per-axis increment vectors; the analysis is
//! navfuse-report's [`navfuse_report::allan`].

use crate::cli::InputFormat;
use crate::report::has_header_row;
use anyhow::{bail, Context, Result};
use clap::Args;
use navfuse_core::ImuSample;
use navfuse_io::csvfmt::{ImuCsvReader, RateHold};
use navfuse_io::output::AtomicFile;
use navfuse_io::{kfgins, ReadError};
use navfuse_report::allan::{self, Recording};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Fewer samples than this give too few octaves for any fit.
const MIN_SAMPLES: usize = 64;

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

fn stream(path: &Path, format: InputFormat) -> Result<Recording> {
    let mut rec = Recording::new();
    let mut add = |s: Result<ImuSample, ReadError>| -> Result<()> {
        rec.push(&s?);
        Ok(())
    };
    let skipped = match format {
        InputFormat::KfGins => {
            let mut r = kfgins::ImuReader::open(path)?;
            for s in r.by_ref() {
                add(s)?;
            }
            r.skipped
        }
        InputFormat::Csv => {
            let mut r = ImuCsvReader::open(path, RateHold::Forward)?;
            for s in r.by_ref() {
                add(s)?;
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
    Ok(rec)
}

pub fn allan(args: &AllanArgs) -> Result<()> {
    let format = match args.format {
        Some(f) => f,
        None if has_header_row(&args.imu)? => InputFormat::Csv,
        None => InputFormat::KfGins,
    };
    let rec = stream(&args.imu, format)?;
    if rec.len() < MIN_SAMPLES {
        bail!(
            "{}: {} usable samples; the Allan deviation needs at least {MIN_SAMPLES}",
            args.imu.display(),
            rec.len()
        );
    }
    let a = allan::analyse(&rec);
    if let Some(m) = &a.motion {
        eprintln!("warning: {m}");
    }
    if a.irregular_intervals > 0 {
        eprintln!(
            "warning: {} sample intervals differ from the median by more than 1 %; the Allan \
             deviation assumes uniform sampling",
            a.irregular_intervals
        );
    }
    let name = args
        .imu
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let snippet = a.toml_snippet(&name);
    // Files first: a closed stdout (`| head`) must not lose them.
    let mut written = Vec::new();
    if let Some(dir) = &args.out_dir {
        navfuse_io::output::create_out_dir(dir)?;
        let fig = a.figure(&format!("Overlapping Allan deviation: {name}"));
        let svg = fig.to_svg()?;
        for (file, text) in [
            ("allan.svg", svg.as_str()),
            ("allan.csv", a.csv().as_str()),
            ("imu-noise.toml", snippet.as_str()),
        ] {
            let p = dir.join(file);
            let out = AtomicFile::create(&p)?;
            let mut f = out.file()?;
            f.write_all(text.as_bytes())
                .with_context(|| format!("writing {}", p.display()))?;
            out.commit(f)?;
            written.push(p);
        }
    }
    let mut out = std::io::stdout().lock();
    write!(out, "{}\n{snippet}", a.table())?;
    for p in written.iter().filter(|_| !args.quiet) {
        writeln!(out, "wrote {}", p.display())?;
    }
    Ok(())
}
