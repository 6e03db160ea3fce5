//! `navfuse compare LOG` and the batch replay of many logs: replays through
//! [`navfuse_replay::log`], scored against the log's onboard estimate.

use crate::evaluate::{self, Score};
use anyhow::{bail, Context, Result};
use navfuse_io::TrajectoryRow;
use navfuse_logs::LogData;
use navfuse_replay::log::{onboard_rows, pick_imu, read, replay_data, write_onboard};
use navfuse_replay::{ReplayOptions, Summary};
use std::path::Path;

/// `navfuse compare LOG`: replay, then score against the onboard estimate after alignment,
/// per segment, with the mean vertical offset removed (MSL heights on both sides, but the
/// autopilot's height reference differs from ours by an offset).
pub fn compare(args: &crate::cli::CompareArgs) -> Result<(Summary, Score, String)> {
    let mut inputs = vec![("LOG", args.log.as_path())];
    if let Some(c) = &args.config {
        inputs.push(("--config", c.as_path()));
    }
    let outputs: Vec<navfuse_io::output::Named> =
        [("--out", &args.out), ("--out-onboard", &args.out_onboard)]
            .into_iter()
            .filter_map(|(f, p)| p.as_deref().map(|p| (f, p)))
            .collect();
    navfuse_io::output::refuse_overwrite(&inputs, &outputs)?;
    let data = read(&args.log)?;
    // Nothing to compare with: say so before anything is replayed or written.
    if data.onboard.is_empty() {
        bail!(
            "{}: the log holds no onboard position estimate to compare with",
            args.log.display()
        );
    }
    let tmp = std::env::temp_dir().join(format!("navfuse-compare-{}.csv", std::process::id()));
    let out = args.out.clone().unwrap_or_else(|| tmp.clone());
    // 10 Hz rows, or a row per sample of a slower IMU (its rate is 0 when unknown).
    let imu_hz = data.imu[pick_imu(&data, args.imu_instance, &args.log)?].nominal_rate_hz;
    let out_hz = if imu_hz > 0.0 { imu_hz.min(10.0) } else { 10.0 };
    let rargs = ReplayOptions {
        logs: vec![args.log.clone()],
        config: args.config.clone(),
        imu_instance: args.imu_instance,
        out_rate: Some(out_hz),
        ..ReplayOptions::quiet_to(out.clone())
    };
    let summary = replay_data(&args.log, &data, &rargs, &out);
    let per_segment = summary
        .as_ref()
        .ok()
        .map(|_| agreement_by_segment(&data, &out));
    // After a reboot, each boot's agreement on its own line.
    let mut text = String::new();
    if let Some(Ok(Some(per))) = &per_segment {
        if per.len() > 1 {
            for (i, s) in per {
                text.push_str(&format!(
                    "segment {}: {} epochs, horizontal rms {} m, max {} m (against its own boot's estimate)\n",
                    i + 1,
                    s.epochs,
                    navfuse_io::Sig(s.horizontal_m.rms, 4),
                    navfuse_io::Sig(s.horizontal_m.max, 4)
                ));
            }
        }
    }
    let score = per_segment.map(|r| r.map(|o| o.map(combined)));
    if args.out.is_none() {
        let _ = std::fs::remove_file(&tmp);
    }
    let summary = summary?;
    if let Some(p) = &args.out_onboard {
        let vertical = match data.onboard_height_ref {
            navfuse_logs::HeightRef::Msl => navfuse_io::Vertical::OtherDatum,
            navfuse_logs::HeightRef::Ellipsoid => navfuse_io::Vertical::Ellipsoid,
        };
        write_onboard(&onboard_rows(&data), vertical, p)?;
    }
    let Some(score) = score.transpose()?.flatten() else {
        bail!(
            "{}: the log holds no onboard position estimate to compare with",
            args.log.display()
        );
    };
    Ok((summary, score, text))
}

/// Agreement of a replayed solution with the log's onboard estimate, segment by segment
/// (times overlap across reboots), over the rows after alignment (all rows when the heading
/// never became observable). `None` when the log has no onboard estimate.
pub fn agreement(data: &LogData, solution: &Path) -> Result<Option<Score>> {
    Ok(agreement_by_segment(data, solution)?.map(combined))
}

/// The scores of all segments as one.
fn combined(per: Vec<(usize, Score)>) -> Score {
    evaluate::combine(&per.into_iter().map(|(_, s)| s).collect::<Vec<_>>())
}

/// [`agreement`] per segment (boot): `(segment index, score)`. A segment's solution rows
/// are scored against that segment's estimate only, since clocks overlap across reboots.
pub fn agreement_by_segment(
    data: &LogData,
    solution: &Path,
) -> Result<Option<Vec<(usize, Score)>>> {
    let onboard = onboard_rows(data);
    if onboard.is_empty() {
        return Ok(None);
    }
    let (sol, _) = navfuse_io::solution::read(solution)?;
    let status = read_status(solution)?;
    // Solution rows of each segment: successive runs of increasing time.
    let mut runs = Vec::new();
    let mut k0 = 0;
    while k0 < sol.len() {
        let mut k1 = k0;
        while k1 + 1 < sol.len() && sol[k1 + 1].t_s > sol[k1].t_s {
            k1 += 1;
        }
        runs.push(k0..k1 + 1);
        k0 = k1 + 1;
    }
    // Runs and segments are both in log order, but a segment may have no rows (no
    // alignment there): pair each run with the next segment whose time span holds it.
    const SLACK_S: f64 = 1.0;
    let mut paired = Vec::new();
    let mut segs = data.segments.iter();
    for run in &runs {
        let (a, b) = (sol[run.start].t_s, sol[run.end - 1].t_s);
        if let Some(seg) = segs
            .by_ref()
            .find(|s| a >= s.t_start_s - SLACK_S && b <= s.t_end_s + SLACK_S)
        {
            paired.push((seg, run.clone()));
        }
    }
    let score_runs = |aligned_only: bool| {
        let mut scores = Vec::new();
        for (seg, run) in &paired {
            let on = &onboard[seg.onboard.clone()];
            let rows: Vec<TrajectoryRow> = run
                .clone()
                .filter(|&k| !aligned_only || status[k] != "aligning")
                .map(|k| sol[k])
                .collect();
            if rows.len() >= 2 && !on.is_empty() {
                scores.push((
                    seg.index,
                    evaluate::score_with(&rows, on, None, None, &[], true),
                ));
            }
        }
        scores
    };
    let scores = score_runs(true);
    Ok(Some(if scores.iter().any(|(_, s)| s.epochs > 0) {
        scores
    } else {
        score_runs(false)
    }))
}

/// One row of the batch table.
pub struct BatchRow {
    pub log: String,
    /// The solution file it was given (written when `result` is Ok).
    pub solution: std::path::PathBuf,
    pub result: Result<(Summary, Option<Score>)>,
}

/// `navfuse replay LOG... --out-dir DIR`: every log (or every log in a directory) in
/// parallel, each solution written to DIR/<name>.csv (DIR/<name>-2.csv ... for a name taken,
/// see [`crate::batch::solution_files`]).
pub fn batch(args: &ReplayOptions) -> Result<Vec<BatchRow>> {
    use rayon::prelude::*;
    let mut files = Vec::new();
    for p in &args.logs {
        if p.is_dir() {
            collect_logs(p, &mut files)?;
        } else {
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        bail!("no logs found in {:?}", args.logs);
    }
    let dir = args.batch_dir()?;
    navfuse_io::output::create_out_dir(dir)?;
    // On a terminal: logs done out of all, and time left (each log's own bar is off).
    let bar = (!args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let pb = indicatif::ProgressBar::new(files.len() as u64);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} logs  {elapsed} elapsed, {eta} left",
            )
            .expect("static template"),
        );
        pb
    });
    let outs = crate::batch::solution_files(dir, &files);
    let rows = files
        .par_iter()
        .zip(outs)
        .map(|(f, out)| {
            let result = (|| {
                let mut inputs = vec![("LOG", f.as_path())];
                if let Some(c) = &args.config {
                    inputs.push(("--config", c.as_path()));
                }
                navfuse_io::output::refuse_overwrite(&inputs, &[("--out-dir", &out)])?;
                let data = read(f)?;
                let mut a = args.clone();
                a.quiet = true;
                let summary = replay_data(f, &data, &a, &out)?;
                let score = agreement(&data, &out)?;
                Ok((summary, score))
            })();
            if let Some(pb) = &bar {
                pb.inc(1);
            }
            BatchRow {
                log: f.display().to_string(),
                solution: out,
                result,
            }
        })
        .collect();
    if let Some(pb) = &bar {
        pb.finish_and_clear();
    }
    Ok(rows)
}

/// Log files (by content) below `dir`, sorted.
fn collect_logs(dir: &Path, out: &mut Vec<std::path::PathBuf>) -> Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect_logs(&p, out)?;
        } else if navfuse_logs::detect_file(&p).ok().flatten().is_some() {
            out.push(p);
        }
    }
    Ok(())
}

/// The batch summary table.
pub fn print_batch(rows: &[BatchRow], out: &mut impl std::io::Write) -> std::io::Result<()> {
    writeln!(
        out,
        "{:<48} {:>9} {:>9} {:>11} {:>12} {:>14}",
        "log", "duration_s", "imu", "gnss_used", "gnss_reject", "vs_onboard_m"
    )?;
    for r in rows {
        match &r.result {
            Ok((s, score)) => {
                let agree = score
                    .as_ref()
                    .map_or("-".to_string(), |c| format!("{:.3}", c.horizontal_m.rms));
                writeln!(
                    out,
                    "{:<48} {:>9.1} {:>9} {:>11} {:>12} {:>14}",
                    r.log,
                    s.t_last - s.t_first,
                    s.stats.imu_samples,
                    s.stats.gnss_pos_used,
                    s.stats.gnss_pos_rejected,
                    agree
                )?;
            }
            Err(e) => writeln!(out, "{:<48} error: {e:#}", r.log)?,
        }
    }
    // A cut log or skipped bytes: said below the table, per log.
    for r in rows {
        if let Ok((s, _)) = &r.result {
            for w in s.trouble() {
                let w = w.strip_prefix("warning: ").unwrap_or(&w);
                writeln!(out, "warning: {}: {w}", r.log)?;
            }
        }
    }
    Ok(())
}

/// The `status` column of a solution file.
fn read_status(path: &Path) -> Result<Vec<String>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let col = header
        .split(',')
        .position(|h| h == "status")
        .context("solution has no status column")?;
    Ok(lines
        .map(|l| l.split(',').nth(col).unwrap_or_default().to_string())
        .collect())
}
