//! The batch replay's summary table (issue 21): each row of `navfuse replay LOG... --out-dir
//! DIR` ([`crate::logs::BatchRow`]) as a row of [`navfuse_io::batch_table`], written to
//! `DIR/summary.csv` and `DIR/summary.parquet`. The Python fleet (`navfuse.fleet`) builds its
//! rows with [`summary_row`] too, so the two tables hold the same values.

use crate::logs::BatchRow;
use anyhow::{Context, Result};
use navfuse_io::batch_table::{self, BatchFigures, BatchSummaryRow, TABLE_STEM};
use std::path::Path;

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

/// A log's solution file must not be one of the tables (a log named `summary.*`).
pub fn refuse_table_name(solution: &Path) -> Result<()> {
    if solution.file_stem().is_some_and(|s| s == TABLE_STEM) {
        anyhow::bail!(
            "its solution {} would be overwritten by the batch summary table: rename the log \
             or replay it on its own",
            solution.display()
        );
    }
    Ok(())
}
