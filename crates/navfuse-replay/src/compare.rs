//! A log's replay against the autopilot's own estimate (`navfuse compare LOG`, and the
//! batch's `vs_onboard_m`): the rows are scored in memory, per segment (boot), after the
//! alignment, with the mean vertical offset removed.

use crate::error::{fail, Result};
use crate::log::{onboard_rows, pick_imu, read, replay_data, write_onboard};
use crate::{ReplayOptions, Summary};
use navfuse_io::solution::OutRow;
use navfuse_io::TrajectoryRow;
use navfuse_logs::LogData;
use navfuse_report::score::{combine, score_with, Score};
use std::path::PathBuf;

/// What `navfuse compare` is asked.
#[derive(Debug, Clone, Default)]
pub struct CompareOptions {
    pub log: PathBuf,
    /// Sensor setup; the autopilot's default when `None`.
    pub config: Option<PathBuf>,
    pub imu_instance: Option<u32>,
    /// Also write the replayed solution here.
    pub out: Option<PathBuf>,
    /// Write the onboard estimate in the solution CSV columns here.
    pub out_onboard: Option<PathBuf>,
}

/// The replay's summary, the agreement over all segments, and each segment's when the log
/// has several (after a reboot).
pub struct Comparison {
    pub summary: Summary,
    pub score: Score,
    pub per_segment: Vec<(usize, Score)>,
}

impl Comparison {
    /// After a reboot, each boot's agreement on its own line (nothing for one boot).
    pub fn segment_lines(&self) -> String {
        let mut text = String::new();
        if self.per_segment.len() > 1 {
            for (i, s) in &self.per_segment {
                text.push_str(&format!(
                    "segment {}: {} epochs, horizontal rms {} m, max {} m (against its own boot's estimate)\n",
                    i + 1,
                    s.epochs,
                    navfuse_io::Sig(s.horizontal_m.rms, 4),
                    navfuse_io::Sig(s.horizontal_m.max, 4)
                ));
            }
        }
        text
    }
}

/// Replay the log (10 Hz rows, or a row per sample of a slower IMU) and score it against
/// the onboard estimate. The solution is written only when `out` asks for it.
pub fn compare(o: &CompareOptions) -> Result<Comparison> {
    let mut inputs = vec![("LOG", o.log.as_path())];
    if let Some(c) = &o.config {
        inputs.push(("--config", c.as_path()));
    }
    let outputs: Vec<navfuse_io::output::Named> =
        [("--out", &o.out), ("--out-onboard", &o.out_onboard)]
            .into_iter()
            .filter_map(|(f, p)| p.as_deref().map(|p| (f, p)))
            .collect();
    navfuse_io::output::refuse_overwrite(&inputs, &outputs)?;
    if let Some(p) = o
        .out_onboard
        .as_deref()
        .filter(|p| navfuse_io::parquet_table::is_parquet_path(p))
    {
        fail!(
            Options,
            "--out-onboard {}: the onboard estimate is written as CSV (only the solution, \
             --out, can be Parquet)",
            p.display()
        );
    }
    let data = read(&o.log)?;
    // Nothing to compare with: say so before anything is replayed or written.
    if data.onboard.is_empty() {
        fail!(
            Input,
            "{}: the log holds no onboard position estimate to compare with",
            o.log.display()
        );
    }
    // The IMU's rate is 0 when unknown.
    let imu_hz = data.imu[pick_imu(&data, o.imu_instance, &o.log)?].nominal_rate_hz;
    let out_hz = if imu_hz > 0.0 { imu_hz.min(10.0) } else { 10.0 };
    let opts = ReplayOptions {
        logs: vec![o.log.clone()],
        config: o.config.clone(),
        imu_instance: o.imu_instance,
        out_rate: Some(out_hz),
        out: o.out.clone(),
        keep_rows: true,
        ..ReplayOptions::default()
    };
    let mut summary = replay_data(&o.log, &data, &opts, o.out.as_deref())?;
    let kept = std::mem::take(&mut summary.kept);
    if let Some(p) = &o.out_onboard {
        let vertical = match data.onboard_height_ref {
            navfuse_logs::HeightRef::Msl => navfuse_io::Vertical::OtherDatum,
            navfuse_logs::HeightRef::Ellipsoid => navfuse_io::Vertical::Ellipsoid,
        };
        write_onboard(&onboard_rows(&data), vertical, p)?;
    }
    let Some(per_segment) = agreement_by_segment(&data, &kept) else {
        fail!(
            Input,
            "{}: the log holds no onboard position estimate to compare with",
            o.log.display()
        );
    };
    Ok(Comparison {
        summary,
        score: combined(&per_segment),
        per_segment,
    })
}

/// Agreement of a replay's rows with the log's onboard estimate, over all segments. `None`
/// when the log has no onboard estimate.
pub fn agreement(data: &LogData, rows: &[OutRow]) -> Option<Score> {
    agreement_by_segment(data, rows).map(|per| combined(&per))
}

/// The scores of all segments as one.
fn combined(per: &[(usize, Score)]) -> Score {
    combine(&per.iter().map(|(_, s)| s.clone()).collect::<Vec<_>>())
}

/// [`agreement`] per segment (boot): `(segment index, score)`. A segment's rows are scored
/// against that segment's estimate only, since clocks overlap across reboots; over the rows
/// after alignment (all rows when the heading never became observable).
pub fn agreement_by_segment(data: &LogData, rows: &[OutRow]) -> Option<Vec<(usize, Score)>> {
    let onboard = onboard_rows(data);
    if onboard.is_empty() {
        return None;
    }
    let rows: Vec<(TrajectoryRow, &str)> = rows
        .iter()
        .map(|r| (TrajectoryRow::from_solution(r), r.status))
        .collect();
    // The rows of each segment: successive runs of increasing time.
    let mut runs = Vec::new();
    let mut k0 = 0;
    while k0 < rows.len() {
        let mut k1 = k0;
        while k1 + 1 < rows.len() && rows[k1 + 1].0.t_s > rows[k1].0.t_s {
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
        let (a, b) = (rows[run.start].0.t_s, rows[run.end - 1].0.t_s);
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
            let sol: Vec<TrajectoryRow> = rows[run.clone()]
                .iter()
                .filter(|(_, status)| !aligned_only || *status != "aligning")
                .map(|(r, _)| *r)
                .collect();
            if sol.len() >= 2 && !on.is_empty() {
                scores.push((seg.index, score_with(&sol, on, None, None, &[], true)));
            }
        }
        scores
    };
    let scores = score_runs(true);
    Some(if scores.iter().any(|(_, s)| s.epochs > 0) {
        scores
    } else {
        score_runs(false)
    })
}
