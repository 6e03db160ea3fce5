//! `navfuse report`: SVG plots and one self-contained HTML page of a solution CSV, optionally
//! against a reference and an onboard estimate, with GNSS fixes, and map tracks; `navfuse
//! track`: the map tracks alone. The figures, decimation and file formats live in
//! navfuse-report; this module reads the inputs, scores the solution the way `navfuse
//! evaluate` does for the summary table, and writes the files.

use crate::cli::TruthFormat;
use crate::evaluate::{read_reference_vertical, score_reference, RmsMax, Score};
use anyhow::{bail, Context, Result};
use clap::Args;
use navfuse_report::consistency;
use navfuse_report::track::{self, TrackFormat};
use navfuse_report::{verify, Report, ReportInput, SolutionTable, SummaryRow};
use std::path::{Path, PathBuf};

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

/// True when the first non-empty, non-comment line starts with a letter (a CSV header row);
/// the KF-GINS text formats start with a number.
pub fn has_header_row(path: &Path) -> Result<bool> {
    let mut lines = navfuse_io::text::Lines::open(path)?;
    while let Some((_, line)) = lines
        .next_line()
        .with_context(|| format!("reading {}", path.display()))?
    {
        let l = String::from_utf8_lossy(line);
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        return Ok(l.chars().next().is_some_and(|c| c.is_ascii_alphabetic()));
    }
    bail!("{}: the file is empty", path.display())
}

fn read_gnss(path: &Path) -> Result<Vec<navfuse_core::GnssSample>> {
    let (fixes, skipped) = if has_header_row(path)? {
        navfuse_io::csvfmt::read_gnss(path)?
    } else {
        navfuse_io::kfgins::read_gnss(path)?
    };
    if skipped.count > 0 {
        eprintln!(
            "warning: {}: {} unreadable GNSS rows skipped (first: {})",
            path.display(),
            skipped.count,
            skipped.first.first().map_or("", String::as_str)
        );
    }
    Ok(fixes)
}

fn read_solution(path: &Path) -> Result<SolutionTable> {
    let t = SolutionTable::read(path)?;
    if t.skipped.count > 0 {
        eprintln!(
            "warning: {}: {} unreadable rows skipped (first: {})",
            path.display(),
            t.skipped.count,
            t.skipped.first.first().map_or("", String::as_str)
        );
    }
    if t.len() < 2 {
        bail!("{}: fewer than two solution rows", path.display());
    }
    Ok(t)
}

fn track_formats(paths: &[PathBuf]) -> Result<Vec<(PathBuf, TrackFormat)>> {
    paths
        .iter()
        .map(|p| match TrackFormat::from_path(p) {
            Some(f) => Ok((p.clone(), f)),
            None => bail!(
                "{}: unknown track format (use .geojson, .kml or .gpx)",
                p.display()
            ),
        })
        .collect()
}

fn write_tracks(sol: &SolutionTable, tracks: &[(PathBuf, TrackFormat)], quiet: bool) -> Result<()> {
    for (p, f) in tracks {
        navfuse_io::output::create_parents(p)?;
        if let Some(d) = p.parent() {
            let d = if d.as_os_str().is_empty() {
                Path::new(".")
            } else {
                d
            };
            navfuse_io::output::watch_library_temporaries(d);
        }
        let n = track::write(sol, p, *f)?;
        if !quiet {
            println!("track: {} ({}, {n} stretches)", p.display(), f.name());
        }
    }
    Ok(())
}

/// Summary rows from a score computed as `navfuse evaluate` does.
fn score_rows(group: &str, s: &Score) -> Vec<SummaryRow> {
    let mut out = vec![SummaryRow::new(
        group,
        "epochs scored",
        format!("{}", s.epochs),
    )];
    // Significant digits: a millimetre RMS must not print as 0.0000 m.
    let rm = |v: RmsMax, unit: &str, digits: usize| {
        format!(
            "rms {} {unit}, max {} {unit}",
            navfuse_io::Sig(v.rms, digits),
            navfuse_io::Sig(v.max, digits)
        )
    };
    out.push(SummaryRow::new(
        group,
        "horizontal position",
        rm(s.horizontal_m, "m", 3),
    ));
    out.push(SummaryRow::new(
        group,
        "vertical position",
        match s.vertical_note {
            Some(crate::evaluate::NO_HEIGHT) => crate::evaluate::NO_HEIGHT.to_string(),
            Some(n) => format!("{} ({n})", rm(s.vertical_m, "m", 3)),
            None => rm(s.vertical_m, "m", 3),
        },
    ));
    if let Some(v) = s.velocity_mps {
        out.push(SummaryRow::new(group, "velocity (3-D)", rm(v, "m/s", 3)));
    }
    for (name, v) in [
        ("roll", s.roll_deg),
        ("pitch", s.pitch_deg),
        ("yaw", s.yaw_deg),
    ] {
        if let Some(v) = v {
            out.push(SummaryRow::new(group, name, rm(v, "deg", 3)));
        }
    }
    if let Some(ab) = &s.accel_bias_mps2 {
        out.push(SummaryRow::new(
            group,
            "accel bias rms (x, y, z)",
            format!(
                "{}, {}, {} m/s^2",
                navfuse_io::Sig(ab[0].rms, 3),
                navfuse_io::Sig(ab[1].rms, 3),
                navfuse_io::Sig(ab[2].rms, 3)
            ),
        ));
    }
    out
}

pub fn report(args: &ReportArgs) -> Result<()> {
    let tracks = track_formats(&args.track)?;
    let mut inputs = vec![("SOLUTION", args.solution.as_path())];
    for (flag, p) in [
        ("--reference", &args.reference),
        ("--onboard", &args.onboard),
        ("--gnss", &args.gnss),
        ("--config", &args.config),
    ] {
        if let Some(p) = p {
            inputs.push((flag, p.as_path()));
        }
    }
    let mut outputs: Vec<navfuse_io::output::Named> = args
        .track
        .iter()
        .map(|p| ("--track", p.as_path()))
        .collect();
    outputs.push(("--out-dir", &args.out_dir));
    navfuse_io::output::refuse_overwrite(&inputs, &outputs)?;
    let gate_probability = crate::evaluate::gate_probability(args.config.as_deref())?;
    let sol = read_solution(&args.solution)?;
    let reference = match &args.reference {
        Some(p) => Some(read_reference_vertical(p, args.reference_format)?),
        None => None,
    };
    let onboard = match &args.onboard {
        Some(p) => Some(read_reference_vertical(p, None)?),
        None => None,
    };
    let gnss = match &args.gnss {
        Some(p) => Some(read_gnss(p)?),
        None => None,
    };
    let rows = sol.trajectory();
    let mut extra = Vec::new();
    if let Some(r) = &reference {
        let s = score_reference(&rows, r, None, None, &[]);
        if s.epochs == 0 {
            eprintln!("warning: the solution and the reference do not overlap in time");
        } else {
            extra.extend(score_rows("error vs reference (as navfuse evaluate)", &s));
        }
        if let Some(o) = &onboard {
            let other = [r.vertical, o.vertical].contains(&navfuse_io::Vertical::OtherDatum);
            let s = crate::evaluate::score_with(&o.rows, &r.rows, None, None, &[], other);
            if s.epochs > 0 {
                extra.extend(score_rows("onboard estimate vs reference", &s));
            }
        }
    }
    let opt = consistency::Options {
        gate_probability,
        ..consistency::Options::default()
    };
    let verdict = consistency::assess(&sol, reference.as_ref().map(|r| r.rows.as_slice()), &opt);
    // The verdict before the scores in the summary table.
    let mut rows_first = verdict.summary_rows();
    rows_first.append(&mut extra);
    let extra = rows_first;
    let name = args
        .solution
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let report = Report::build(&ReportInput {
        title: format!("navfuse report: {name}"),
        solution: &sol,
        reference: reference.as_ref().map(|r| r.rows.as_slice()),
        onboard: onboard.as_ref().map(|r| r.rows.as_slice()),
        gnss: gnss.as_deref(),
        extra_summary: extra,
    })?;
    // Every figure must be well-formed and drawn before it is written.
    for f in &report.figures {
        let st = verify::svg_stats(&f.svg)
            .map_err(|e| anyhow::anyhow!("figure {} is not valid SVG: {e}", f.name))?;
        if st.strokes == 0 {
            bail!("figure {} drew nothing", f.name);
        }
    }
    // The files the report writes into --out-dir must not be inputs either.
    let dir = &args.out_dir;
    let files: Vec<PathBuf> = report
        .figures
        .iter()
        .map(|f| dir.join(format!("{}.svg", f.name)))
        .chain([dir.join(navfuse_report::report::HTML_NAME)])
        .collect();
    let outputs: Vec<navfuse_io::output::Named> =
        files.iter().map(|p| ("--out-dir", p.as_path())).collect();
    navfuse_io::output::refuse_overwrite(&inputs, &outputs)?;
    navfuse_io::output::create_out_dir(dir)?;
    navfuse_io::output::watch_library_temporaries(dir);
    let written = report
        .write(dir)
        .with_context(|| format!("writing the report into {}", dir.display()))?;
    for p in written.iter().filter(|_| !args.quiet) {
        println!("wrote {}", p.display());
    }
    write_tracks(&sol, &tracks, args.quiet)?;
    Ok(())
}

pub fn track(args: &TrackArgs) -> Result<()> {
    let tracks = track_formats(&args.out)?;
    let outputs: Vec<navfuse_io::output::Named> =
        args.out.iter().map(|p| ("--out", p.as_path())).collect();
    navfuse_io::output::refuse_overwrite(&[("SOLUTION", &args.solution)], &outputs)?;
    let sol = read_solution(&args.solution)?;
    write_tracks(&sol, &tracks, args.quiet)
}
