//! The work of `navfuse report` and `navfuse track`: read the solution (and a reference, an
//! onboard estimate, GNSS fixes), score it with [`crate::score`] for the summary table, build
//! the figures, check them, and write the page, the figures and the map tracks. The binary
//! turns its arguments into [`ReportOptions`] / [`TrackOptions`] and prints the outcome.

use crate::consistency;
use crate::score::{read_reference_vertical, score_with, RmsMax, Score};
use crate::track::{self, TrackFormat};
use crate::{verify, Report, ReportError, ReportInput, SolutionTable, SummaryRow};
use navfuse_io::output::{self, Named};
use navfuse_io::TextFormat;
use std::path::{Path, PathBuf};

/// What `navfuse report` draws and where.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    pub solution: PathBuf,
    pub reference: Option<PathBuf>,
    /// Told apart by content when `None`.
    pub reference_format: Option<TextFormat>,
    pub onboard: Option<PathBuf>,
    pub gnss: Option<PathBuf>,
    pub out_dir: PathBuf,
    pub tracks: Vec<PathBuf>,
    /// The run's sensor setup, for its GNSS gate.
    pub config: Option<PathBuf>,
}

/// What `navfuse track` writes.
#[derive(Clone, Debug)]
pub struct TrackOptions {
    pub solution: PathBuf,
    pub tracks: Vec<PathBuf>,
}

/// A map track written: the file, its format and the number of stretches.
pub struct WrittenTrack {
    pub path: PathBuf,
    pub format: TrackFormat,
    pub stretches: usize,
}

/// The files a command wrote, and warnings about its inputs.
#[derive(Default)]
pub struct Written {
    pub files: Vec<PathBuf>,
    pub tracks: Vec<WrittenTrack>,
    pub warnings: Vec<String>,
}

fn skipped_warning(path: &Path, what: &str, s: &navfuse_io::SkipLog) -> Option<String> {
    (s.count > 0).then(|| {
        format!(
            "{}: {} unreadable {what}rows skipped (first: {})",
            path.display(),
            s.count,
            s.first.first().map_or("", String::as_str)
        )
    })
}

/// GNSS fixes in either text format, told apart by content.
fn read_gnss(
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Vec<navfuse_core::GnssSample>, ReportError> {
    let (fixes, skipped) = match TextFormat::detect(path)? {
        TextFormat::Csv => navfuse_io::csvfmt::read_gnss(path)?,
        TextFormat::KfGins => navfuse_io::kfgins::read_gnss(path)?,
    };
    warnings.extend(skipped_warning(path, "GNSS ", &skipped));
    Ok(fixes)
}

/// The solution table, with at least two rows.
fn read_solution(path: &Path, warnings: &mut Vec<String>) -> Result<SolutionTable, ReportError> {
    let t = SolutionTable::read(path)?;
    warnings.extend(skipped_warning(path, "", &t.skipped));
    if t.len() < 2 {
        return Err(ReportError::Input(format!(
            "{}: fewer than two solution rows",
            path.display()
        )));
    }
    Ok(t)
}

fn track_formats(paths: &[PathBuf]) -> Result<Vec<(PathBuf, TrackFormat)>, ReportError> {
    paths
        .iter()
        .map(|p| match TrackFormat::from_path(p) {
            Some(f) => Ok((p.clone(), f)),
            None => Err(ReportError::Input(format!(
                "{}: unknown track format (use .geojson, .kml or .gpx)",
                p.display()
            ))),
        })
        .collect()
}

fn write_tracks(
    sol: &SolutionTable,
    tracks: &[(PathBuf, TrackFormat)],
) -> Result<Vec<WrittenTrack>, ReportError> {
    let mut out = Vec::new();
    for (p, f) in tracks {
        output::create_parents(p)?;
        if let Some(d) = p.parent() {
            let d = if d.as_os_str().is_empty() {
                Path::new(".")
            } else {
                d
            };
            output::watch_library_temporaries(d);
        }
        let stretches = track::write(sol, p, *f)?;
        out.push(WrittenTrack {
            path: p.clone(),
            format: *f,
            stretches,
        });
    }
    Ok(out)
}

/// Summary rows from a score computed as `navfuse evaluate` does.
fn score_rows(group: &str, s: &Score) -> Vec<SummaryRow> {
    let mut out = vec![SummaryRow::new(
        group,
        "epochs scored",
        format!("{}", s.epochs),
    )];
    // Significant digits: a millimetre RMS must not print as 0.0000 m.
    let rm = |v: RmsMax, unit: &str| {
        format!(
            "rms {} {unit}, max {} {unit}",
            navfuse_io::Sig(v.rms, 3),
            navfuse_io::Sig(v.max, 3)
        )
    };
    out.push(SummaryRow::new(
        group,
        "horizontal position",
        rm(s.horizontal_m, "m"),
    ));
    out.push(SummaryRow::new(
        group,
        "vertical position",
        match s.vertical_note {
            Some(crate::score::NO_HEIGHT) => crate::score::NO_HEIGHT.to_string(),
            Some(n) => format!("{} ({n})", rm(s.vertical_m, "m")),
            None => rm(s.vertical_m, "m"),
        },
    ));
    if let Some(v) = s.velocity_mps {
        out.push(SummaryRow::new(group, "velocity (3-D)", rm(v, "m/s")));
    }
    for (name, v) in [
        ("roll", s.roll_deg),
        ("pitch", s.pitch_deg),
        ("yaw", s.yaw_deg),
    ] {
        if let Some(v) = v {
            out.push(SummaryRow::new(group, name, rm(v, "deg")));
        }
    }
    let axes = |v: &[RmsMax; 3], unit: &str| {
        let s = |i: usize| navfuse_io::Sig(v[i].rms, 3);
        format!("{}, {}, {} {unit}", s(0), s(1), s(2))
    };
    if let Some(ab) = &s.accel_bias_mps2 {
        let v = axes(ab, "m/s^2");
        out.push(SummaryRow::new(group, "accel bias rms (x, y, z)", v));
    }
    if let Some(gb) = &s.gyro_bias_dph {
        let v = axes(gb, "deg/h");
        out.push(SummaryRow::new(group, "gyro bias rms (x, y, z)", v));
    }
    out
}

/// Every input of a report with its flag.
fn report_inputs(o: &ReportOptions) -> Vec<Named<'_>> {
    let mut inputs = vec![("SOLUTION", o.solution.as_path())];
    for (flag, p) in [
        ("--reference", &o.reference),
        ("--onboard", &o.onboard),
        ("--gnss", &o.gnss),
        ("--config", &o.config),
    ] {
        if let Some(p) = p {
            inputs.push((flag, p.as_path()));
        }
    }
    inputs
}

/// The summary rows: the consistency verdict, then the scores against the reference.
fn summary_rows(
    sol: &SolutionTable,
    reference: Option<&crate::score::Reference>,
    onboard: Option<&crate::score::Reference>,
    gate_probability: f64,
    warnings: &mut Vec<String>,
) -> Vec<SummaryRow> {
    let opt = consistency::Options {
        gate_probability,
        ..consistency::Options::default()
    };
    let verdict = consistency::assess(sol, reference.map(|r| r.rows.as_slice()), &opt);
    let mut rows = verdict.summary_rows();
    let Some(r) = reference else {
        return rows;
    };
    let other = [sol.vertical, r.vertical].contains(&navfuse_io::Vertical::OtherDatum);
    let s = score_with(&sol.trajectory(), &r.rows, None, None, &[], other);
    if s.epochs == 0 {
        warnings.push("the solution and the reference do not overlap in time".into());
    } else {
        rows.extend(score_rows("error vs reference (as navfuse evaluate)", &s));
    }
    if let Some(o) = onboard {
        let other = [r.vertical, o.vertical].contains(&navfuse_io::Vertical::OtherDatum);
        let s = score_with(&o.rows, &r.rows, None, None, &[], other);
        if s.epochs > 0 {
            rows.extend(score_rows("onboard estimate vs reference", &s));
        }
    }
    rows
}

/// `navfuse report`: the figures and the page into `out_dir`, and the map tracks.
pub fn report(o: &ReportOptions) -> Result<Written, ReportError> {
    let tracks = track_formats(&o.tracks)?;
    let inputs = report_inputs(o);
    let mut outputs: Vec<Named> = o.tracks.iter().map(|p| ("--track", p.as_path())).collect();
    outputs.push(("--out-dir", &o.out_dir));
    output::refuse_overwrite(&inputs, &outputs)?;
    let gate_probability = crate::score::gate_probability(o.config.as_deref())?;
    let mut warnings = Vec::new();
    let sol = read_solution(&o.solution, &mut warnings)?;
    let read = |p: &Option<PathBuf>, f| p.as_ref().map(|p| read_reference_vertical(p, f));
    let reference = read(&o.reference, o.reference_format).transpose()?;
    let onboard = read(&o.onboard, None).transpose()?;
    let gnss = match &o.gnss {
        Some(p) => Some(read_gnss(p, &mut warnings)?),
        None => None,
    };
    let extra = summary_rows(
        &sol,
        reference.as_ref(),
        onboard.as_ref(),
        gate_probability,
        &mut warnings,
    );
    let name = o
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
            .map_err(|e| ReportError::Input(format!("figure {} is not valid SVG: {e}", f.name)))?;
        if st.strokes == 0 {
            return Err(ReportError::Input(format!(
                "figure {} drew nothing",
                f.name
            )));
        }
    }
    // The files the report writes into --out-dir must not be inputs either.
    let dir = &o.out_dir;
    let files: Vec<PathBuf> = report
        .figures
        .iter()
        .map(|f| dir.join(format!("{}.svg", f.name)))
        .chain([dir.join(crate::report::HTML_NAME)])
        .collect();
    let outputs: Vec<Named> = files.iter().map(|p| ("--out-dir", p.as_path())).collect();
    output::refuse_overwrite(&inputs, &outputs)?;
    output::create_out_dir(dir)?;
    output::watch_library_temporaries(dir);
    let files = report.write(dir).map_err(|e| ReportError::Writing {
        dir: dir.clone(),
        source: Box::new(e),
    })?;
    let tracks = write_tracks(&sol, &tracks)?;
    Ok(Written {
        files,
        tracks,
        warnings,
    })
}

/// `navfuse track`: the map tracks alone.
pub fn track(o: &TrackOptions) -> Result<Written, ReportError> {
    let tracks = track_formats(&o.tracks)?;
    let outputs: Vec<Named> = o.tracks.iter().map(|p| ("--out", p.as_path())).collect();
    output::refuse_overwrite(&[("SOLUTION", &o.solution)], &outputs)?;
    let mut warnings = Vec::new();
    let sol = read_solution(&o.solution, &mut warnings)?;
    Ok(Written {
        files: Vec::new(),
        tracks: write_tracks(&sol, &tracks)?,
        warnings,
    })
}

/// Fewer samples than this give too few octaves for any Allan fit.
pub const ALLAN_MIN_SAMPLES: usize = 64;

/// What `navfuse allan` analyses and where it writes.
#[derive(Clone, Debug)]
pub struct AllanOptions {
    /// The static IMU recording.
    pub imu: PathBuf,
    /// Told apart by content when `None`.
    pub format: Option<TextFormat>,
    /// allan.svg, allan.csv and imu-noise.toml go here (created if missing).
    pub out_dir: Option<PathBuf>,
}

/// The Allan analysis in words (the table, then the `[imu]` snippet), and the files written.
pub struct AllanOutcome {
    pub text: String,
    pub written: Written,
}

/// Write `bytes` to `path` through a temporary file.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    use std::io::Write;
    let out = output::AtomicFile::create(path)?;
    let mut f = out.file()?;
    f.write_all(bytes)
        .map_err(|e| ReportError::Input(format!("writing {}: {e}", path.display())))?;
    Ok(out.commit(f)?)
}

/// `navfuse allan`: stream the recording once, analyse it, write the files.
pub fn allan(o: &AllanOptions) -> Result<AllanOutcome, ReportError> {
    let mut rec = crate::allan::Recording::new();
    let skipped = navfuse_io::for_each_imu(&o.imu, o.format, |s| rec.push(&s))?;
    let mut warnings: Vec<String> = skipped_warning(&o.imu, "", &skipped).into_iter().collect();
    if rec.len() < ALLAN_MIN_SAMPLES {
        return Err(ReportError::Input(format!(
            "{}: {} usable samples; the Allan deviation needs at least {ALLAN_MIN_SAMPLES}",
            o.imu.display(),
            rec.len()
        )));
    }
    let a = crate::allan::analyse(&rec);
    warnings.extend(a.motion.clone());
    if a.irregular_intervals > 0 {
        warnings.push(format!(
            "{} sample intervals differ from the median by more than 1 %; the Allan \
             deviation assumes uniform sampling",
            a.irregular_intervals
        ));
    }
    let name = o
        .imu
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let snippet = a.toml_snippet(&name);
    let mut files = Vec::new();
    if let Some(dir) = &o.out_dir {
        output::create_out_dir(dir)?;
        let svg = a
            .figure(&format!("Overlapping Allan deviation: {name}"))
            .to_svg()?;
        for (file, text) in [
            ("allan.svg", svg.as_str()),
            ("allan.csv", a.csv().as_str()),
            ("imu-noise.toml", snippet.as_str()),
        ] {
            let p = dir.join(file);
            write_atomic(&p, text.as_bytes())?;
            files.push(p);
        }
    }
    Ok(AllanOutcome {
        text: format!("{}\n{snippet}", a.table()),
        written: Written {
            files,
            tracks: Vec::new(),
            warnings,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn static_imu(dir: &Path, seconds: f64) -> PathBuf {
        let mut cfg = navfuse_sim::SimConfig::new(navfuse_sim::Scenario::static_(seconds));
        cfg.imu_errors = navfuse_sim::ImuErrors::mems();
        let run = navfuse_sim::simulate(&cfg).expect("simulate");
        let mut text = Vec::new();
        navfuse_sim::write_imu_csv(&mut text, &run.imu).expect("csv");
        let path = dir.join("imu.csv");
        std::fs::write(&path, text).expect("write");
        path
    }

    #[test]
    fn an_unknown_track_format_is_refused_before_anything_is_read() {
        let o = TrackOptions {
            solution: PathBuf::from("does-not-exist.csv"),
            tracks: vec![PathBuf::from("out.txt")],
        };
        let e = track(&o).err().expect("unknown format");
        assert!(e.to_string().contains("unknown track format"), "{e}");
    }

    #[test]
    fn allan_needs_enough_samples_and_writes_its_three_files() {
        let dir = tempfile::tempdir().expect("dir");
        let short = AllanOptions {
            imu: static_imu(dir.path(), 0.3),
            format: None,
            out_dir: None,
        };
        let e = allan(&short).err().expect("too short");
        assert!(
            e.to_string()
                .contains("the Allan deviation needs at least 64"),
            "{e}"
        );
        let out = dir.path().join("allan");
        let o = AllanOptions {
            imu: static_imu(dir.path(), 60.0),
            format: Some(TextFormat::Csv),
            out_dir: Some(out.clone()),
        };
        let a = allan(&o).expect("allan");
        assert!(a.text.contains("[imu]"), "{}", a.text);
        for f in ["allan.svg", "allan.csv", "imu-noise.toml"] {
            assert!(a.written.files.contains(&out.join(f)), "{f}");
            assert!(std::fs::metadata(out.join(f)).expect(f).len() > 0, "{f}");
        }
    }
}
