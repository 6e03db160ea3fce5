//! The batch replay's summary table (issue 21): each row of `navfuse replay LOG... --out-dir
//! DIR` ([`crate::logs::BatchRow`]) as a row of [`navfuse_io::batch_table`], written to
//! `DIR/summary.csv` and `DIR/summary.parquet`. The Python fleet (`navfuse.fleet`) builds its
//! rows with [`summary_row`] too, so the two tables hold the same values.

use crate::logs::BatchRow;
use anyhow::{Context, Result};
use navfuse_io::batch_table::{self, BatchFigures, BatchSummaryRow, TABLE_STEM};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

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
            Err(e) => Err(format!("{e:#}")),
        },
    }
}

/// `DIR/summary.csv` and `DIR/summary.parquet`, one row per log, in the batch's order.
pub fn write_tables(dir: &Path, rows: &[BatchRow]) -> Result<()> {
    let table: Vec<BatchSummaryRow> = rows.iter().map(summary_row).collect();
    batch_table::write_tables(dir, &table)
        .with_context(|| format!("writing the batch summary table in {}", dir.display()))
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
