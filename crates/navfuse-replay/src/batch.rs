//! The batch replay of many logs (`navfuse replay LOG... --out-dir DIR`, issue 21): every
//! log in parallel, each solution in DIR, and the summary table of one row per log
//! ([`navfuse_io::batch_table`], `DIR/summary.csv` and `DIR/summary.parquet`). The Python
//! fleet (`navfuse.fleet`) builds its rows with [`summary_row`] too, so the two tables hold
//! the same values. A log that fails is a row with its error, never a lost batch.

use crate::compare::agreement;
use crate::error::{fail, ReplayError, Result};
use crate::log::{read, replay_data};
use crate::{ReplayOptions, Summary};
use navfuse_io::batch_table::{self, BatchFigures, BatchSummaryRow, TABLE_STEM};
use navfuse_report::score::Score;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// One row of the batch table.
pub struct BatchRow {
    pub log: String,
    /// The solution file it was given (written when `result` is Ok).
    pub solution: std::path::PathBuf,
    pub result: Result<(Summary, Option<Score>)>,
}

/// `navfuse replay LOG... --out-dir DIR`: every log (or every log in a directory) in
/// parallel, each solution written to DIR/<name>.csv (DIR/<name>-2.csv ... for a name taken,
/// see [`solution_files`]).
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
        fail!(Input, "no logs found in {:?}", args.logs);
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
    let outs = solution_files(dir, &files);
    let rows = files
        .par_iter()
        .zip(outs)
        .map(|(f, out)| {
            let row = replay_one(f, out, "--out-dir", args);
            if let Some(pb) = &bar {
                pb.inc(1);
            }
            row
        })
        .collect();
    if let Some(pb) = &bar {
        pb.finish_and_clear();
    }
    Ok(rows)
}

/// One log of a batch: replayed to its solution file `out` (CSV, or Parquet when its name
/// ends in `.parquet`), scored against the log's onboard estimate. `out_flag` names the option
/// `out` came from in the refusal to write over an input. A failure is the row's result.
pub fn replay_one(f: &Path, out: PathBuf, out_flag: &str, args: &ReplayOptions) -> BatchRow {
    let result = (|| {
        let mut inputs = vec![("LOG", f)];
        if let Some(c) = &args.config {
            inputs.push(("--config", c.as_path()));
        }
        navfuse_io::output::refuse_overwrite(&inputs, &[(out_flag, &out)])?;
        let data = read(f)?;
        let a = ReplayOptions {
            quiet: true,
            keep_rows: true,
            ..args.clone()
        };
        let mut summary = replay_data(f, &data, &a, Some(&out))?;
        let score = agreement(&data, &std::mem::take(&mut summary.kept));
        Ok((summary, score))
    })();
    BatchRow {
        log: f.display().to_string(),
        solution: out,
        result,
    }
}

/// Log files (by content) below `dir`, sorted.
fn collect_logs(dir: &Path, out: &mut Vec<std::path::PathBuf>) -> Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(ReplayError::io("reading", dir))?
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
            Err(e) => writeln!(out, "{:<48} error: {e}", r.log)?,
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

/// A batch row as a table row: the figures the CLI prints (duration, IMU samples, GNSS used
/// and rejected, agreement with the onboard estimate) plus the resets and the warnings, or
/// the error as the CLI prints it.
pub fn summary_row(r: &BatchRow) -> BatchSummaryRow {
    BatchSummaryRow {
        log: r.log.clone(),
        result: match &r.result {
            Ok((s, score)) => Ok(BatchFigures {
                duration_s: s.t_last - s.t_first,
                imu_samples: s.stats.imu_samples,
                gnss_used: s.stats.gnss_pos_used,
                gnss_rejected: s.stats.gnss_pos_rejected,
                gnss_resets: s.stats.gnss_resets,
                covariance_resets: s.stats.covariance_resets,
                vs_onboard_m: score.as_ref().map(|c| c.horizontal_m.rms),
                // The column is the warnings: no `warning: ` prefix (as the printed table).
                warnings: s
                    .trouble()
                    .into_iter()
                    .map(|w| {
                        w.strip_prefix("warning: ")
                            .map_or(w.clone(), str::to_string)
                    })
                    .collect(),
                solution: r.solution.display().to_string(),
            }),
            Err(e) => Err(e.to_string()),
        },
    }
}

/// `DIR/summary.csv` and `DIR/summary.parquet`, one row per log, in the batch's order.
pub fn write_tables(dir: &Path, rows: &[BatchRow]) -> Result<()> {
    let table: Vec<BatchSummaryRow> = rows.iter().map(summary_row).collect();
    batch_table::write_tables(dir, &table).map_err(|source| ReplayError::BatchTable {
        dir: dir.to_path_buf(),
        source,
    })
}

/// Each log's solution file in `dir`: `NAME.csv` after the log's file stem, or `NAME-2.csv`,
/// `NAME-3.csv`, ... when an earlier log of the batch took that name (the same log given twice,
/// or two folders' `log.ulg`) or it is the summary table's, so that no solution is written
/// over by another or by the table.
pub fn solution_files(dir: &Path, logs: &[PathBuf]) -> Vec<PathBuf> {
    let mut taken: HashSet<String> = [format!("{TABLE_STEM}.csv")].into();
    logs.iter()
        .map(|f| {
            let stem = f
                .file_stem()
                .map_or_else(|| "log".into(), |s| s.to_string_lossy().into_owned());
            let mut name = format!("{stem}.csv");
            let mut k = 2;
            while taken.contains(&name) {
                name = format!("{stem}-{k}.csv");
                k += 1;
            }
            taken.insert(name.clone());
            dir.join(name)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solution_files_are_distinct_and_never_the_table() {
        let logs: Vec<PathBuf> = ["a/x.ulg", "b/x.ulg", "x-2.bin", "summary.tlog", "y"]
            .iter()
            .map(PathBuf::from)
            .collect();
        let got = solution_files(Path::new("out"), &logs);
        let names: Vec<_> = got
            .iter()
            .map(|p| p.strip_prefix("out").expect("in out").display().to_string())
            .collect();
        assert_eq!(
            names,
            ["x.csv", "x-2.csv", "x-2-2.csv", "summary-2.csv", "y.csv"]
        );
    }
}
