//! `navfuse report`: SVG plots and one self-contained HTML page of a solution CSV, optionally
//! against a reference and an onboard estimate, with GNSS fixes, and map tracks; `navfuse
//! track`: the map tracks alone. The work is navfuse-report's [`navfuse_report::command`];
//! this module holds the arguments and prints what was written.

use crate::cli::TruthFormat;
use anyhow::Result;
use clap::Args;
use navfuse_report::command::{self, ReportOptions, TrackOptions, Written};
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Solution CSV written by `navfuse replay`.
    pub solution: PathBuf,
    /// Reference (truth) trajectory: KF-GINS `.nav` or CSV, told apart by content.
    #[arg(long, alias = "truth", value_name = "FILE")]
    pub reference: Option<PathBuf>,
    /// Format of --reference; told apart by content when omitted.
    #[arg(long, alias = "truth-format", value_enum)]
    pub reference_format: Option<TruthFormat>,
    /// Another estimate to compare with (an autopilot's onboard EKF exported as a trajectory
    /// CSV or `.nav`), drawn in the track and the time plots.
    #[arg(long)]
    pub onboard: Option<PathBuf>,
    /// GNSS fixes to draw in the track: KF-GINS text or CSV, told apart by content.
    #[arg(long)]
    pub gnss: Option<PathBuf>,
    /// Output directory (created if missing): one SVG per figure and report.html.
    #[arg(long, alias = "out", value_name = "DIR")]
    pub out_dir: PathBuf,
    /// Also write the track as a map file (.geojson, .kml or .gpx); repeatable.
    #[arg(long, value_name = "FILE")]
    pub track: Vec<PathBuf>,
    /// The run's sensor setup, for its GNSS gate (`gnss.gate_probability`), from which the
    /// consistency verdict recovers the NIS; the filter's default gate without it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// No `wrote FILE` lines (the global `-q/--quiet`).
    #[arg(skip)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct TrackArgs {
    /// Solution CSV written by `navfuse replay`.
    pub solution: PathBuf,
    /// Track file to write (.geojson, .kml or .gpx); repeatable.
    #[arg(long, value_name = "FILE", required = true)]
    pub out: Vec<PathBuf>,
    /// No `track: FILE` lines (the global `-q/--quiet`).
    #[arg(skip)]
    pub quiet: bool,
}

/// The warnings, then the files written (unless quiet).
fn print(w: &Written, quiet: bool) {
    for m in &w.warnings {
        eprintln!("warning: {m}");
    }
    if quiet {
        return;
    }
    for p in &w.files {
        println!("wrote {}", p.display());
    }
    for t in &w.tracks {
        let (p, f, n) = (t.path.display(), t.format.name(), t.stretches);
        println!("track: {p} ({f}, {n} stretches)");
    }
}

pub fn report(args: &ReportArgs) -> Result<()> {
    let written = command::report(&ReportOptions {
        solution: args.solution.clone(),
        reference: args.reference.clone(),
        reference_format: args.reference_format.map(Into::into),
        onboard: args.onboard.clone(),
        gnss: args.gnss.clone(),
        out_dir: args.out_dir.clone(),
        tracks: args.track.clone(),
        config: args.config.clone(),
    })?;
    print(&written, args.quiet);
    Ok(())
}

pub fn track(args: &TrackArgs) -> Result<()> {
    let written = command::track(&TrackOptions {
        solution: args.solution.clone(),
        tracks: args.out.clone(),
    })?;
    print(&written, args.quiet);
    Ok(())
}
