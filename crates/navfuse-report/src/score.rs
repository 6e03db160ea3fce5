//! A trajectory scored against a reference, as the README describes: the solution is linearly
//! interpolated onto each reference epoch inside its span (yaw unwrapped), position errors in
//! NED metres with the radii at the reference point, attitude errors wrapped. The per-epoch
//! error is [`crate::compare::epoch_error`], the same as the report's error series: this
//! module is the one scorer of `navfuse evaluate`, `navfuse compare` and the report's summary.

use crate::compare::{epoch_error, interpolate, unwrapped_yaw};
use crate::consistency::{self, Consistency};
use crate::{ReportError, SolutionTable};
use nalgebra::Vector3;
use navfuse_core::Window;
use navfuse_io::{TextFormat, TrajectoryRow, Vertical};
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Default, Serialize, Clone, Copy)]
pub struct RmsMax {
    pub rms: f64,
    pub max: f64,
}

/// [`rms_max`] of each axis, `None` without values.
fn per_axis(v: &[Vec<f64>; 3]) -> Option<[RmsMax; 3]> {
    (!v[0].is_empty()).then(|| [rms_max(&v[0]), rms_max(&v[1]), rms_max(&v[2])])
}

fn rms_max(v: &[f64]) -> RmsMax {
    if v.is_empty() {
        return RmsMax {
            rms: f64::NAN,
            max: f64::NAN,
        };
    }
    let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let max = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    RmsMax { rms, max }
}

#[derive(Debug, Default, Serialize, Clone)]
pub struct GapScore {
    pub start_s: f64,
    pub duration_s: f64,
    pub max_horizontal_m: f64,
    pub epochs: usize,
}

#[derive(Debug, Default, Serialize, Clone)]
pub struct Score {
    pub epochs: usize,
    pub horizontal_m: RmsMax,
    pub vertical_m: RmsMax,
    /// 3-D velocity error norm (m/s).
    pub velocity_mps: Option<RmsMax>,
    /// Roll, pitch, yaw errors (deg).
    pub roll_deg: Option<RmsMax>,
    pub pitch_deg: Option<RmsMax>,
    pub yaw_deg: Option<RmsMax>,
    /// Accelerometer-bias error per axis (m/s^2), when the reference carries the injected bias.
    pub accel_bias_mps2: Option<[RmsMax; 3]>,
    /// Gyro-bias error per axis (deg/h), likewise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gyro_bias_dph: Option<[RmsMax; 3]>,
    pub gaps: Vec<GapScore>,
    /// How the vertical was scored when not as it is: the reference's altitude is on another
    /// datum (mean offset removed), or the reference has no height (horizontal only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vertical_note: Option<&'static str>,
    /// NIS and NEES against chi-square bounds (evaluate only; see navfuse_report::consistency).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub consistency: Option<Vec<ConsistencyLine>>,
}

/// One consistency check in machine-readable form.
#[derive(Debug, Serialize, Clone)]
pub struct ConsistencyLine {
    pub quantity: &'static str,
    pub verdict: String,
    pub n: usize,
    pub n_effective: f64,
    pub dof: usize,
    pub mean_per_dof: f64,
    pub bounds_per_dof: [f64; 2],
    pub share_below_band: f64,
    pub share_above_band: f64,
    pub median_scale: f64,
}

impl ConsistencyLine {
    fn new(c: &crate::consistency::SourceCheck) -> Self {
        let k = &c.check;
        ConsistencyLine {
            quantity: c.quantity.label(),
            verdict: c.sentence(),
            n: k.n,
            n_effective: k.n_eff,
            dof: k.dof,
            mean_per_dof: k.mean_per_dof,
            bounds_per_dof: [k.bounds_per_dof.0, k.bounds_per_dof.1],
            share_below_band: k.below,
            share_above_band: k.above,
            median_scale: k.scale,
        }
    }
}

/// The gate probability of a sensor setup, or the filter's default without one.
pub fn gate_probability(config: Option<&Path>) -> Result<f64, ReportError> {
    Ok(match config {
        Some(p) => navfuse_config::load(p)?.nav.gnss.gate_probability,
        None => consistency::default_gate_probability(),
    })
}

/// Score `sol` against `truth` over reference epochs in [start, end).
pub fn score(
    sol: &[TrajectoryRow],
    truth: &[TrajectoryRow],
    start: Option<f64>,
    end: Option<f64>,
    gaps: &[Window],
) -> Score {
    score_with(sol, truth, start, end, gaps, false)
}

/// [`score`], optionally removing the mean vertical offset (for references on another height
/// datum, such as an autopilot's MSL estimate).
pub fn score_with(
    sol: &[TrajectoryRow],
    truth: &[TrajectoryRow],
    start: Option<f64>,
    end: Option<f64>,
    gaps: &[Window],
    remove_vertical_mean: bool,
) -> Score {
    let yaw_unwrapped = unwrapped_yaw(sol);
    let (mut hor, mut ver, mut vel) = (Vec::new(), Vec::new(), Vec::new());
    let (mut roll, mut pitch, mut yaw) = (Vec::new(), Vec::new(), Vec::new());
    let mut ab: [Vec<f64>; 3] = Default::default();
    let mut gb: [Vec<f64>; 3] = Default::default();
    let mut gap_scores: Vec<GapScore> = gaps
        .iter()
        .map(|g| GapScore {
            start_s: g.start,
            duration_s: g.duration,
            ..GapScore::default()
        })
        .collect();
    let mut k = 0;
    for tr in truth {
        let t = tr.t_s;
        let in_gap: Vec<usize> = gaps
            .iter()
            .enumerate()
            .filter(|(_, g)| g.contains(t))
            .map(|(i, _)| i)
            .collect();
        let scored = start.is_none_or(|s| t >= s) && end.is_none_or(|e| t < e);
        if !scored && in_gap.is_empty() {
            continue;
        }
        // The solution is bridged across any gap in its rows (an outage still has rows;
        // a missing stretch is scored on the straight line, as a user's plot would show).
        let Some(s) = interpolate(sol, &yaw_unwrapped, t, &mut k, f64::INFINITY) else {
            continue;
        };
        let d = epoch_error(&s, tr);
        let h = d.pos_ned_m.x.hypot(d.pos_ned_m.y);
        for i in in_gap {
            gap_scores[i].max_horizontal_m = gap_scores[i].max_horizontal_m.max(h);
            gap_scores[i].epochs += 1;
        }
        if !scored {
            continue;
        }
        hor.push(h);
        if d.has_vertical() {
            ver.push(d.pos_ned_m.z);
        }
        if let Some(v) = d.vel_n_mps {
            vel.push(v.norm());
        }
        if let Some(a) = d.att_deg {
            roll.push(a.x);
            pitch.push(a.y);
            yaw.push(a.z);
        }
        for (series, v) in [(&mut ab, d.accel_bias_mps2), (&mut gb, d.gyro_bias_dph)] {
            if let Some(v) = v {
                for i in 0..3 {
                    series[i].push(v[i]);
                }
            }
        }
    }
    if remove_vertical_mean && !ver.is_empty() {
        let mean = ver.iter().sum::<f64>() / ver.len() as f64;
        ver.iter_mut().for_each(|v| *v -= mean);
    }
    let opt = |v: &Vec<f64>| (!v.is_empty()).then(|| rms_max(v));
    let vertical_note = if ver.is_empty() && !hor.is_empty() {
        Some(NO_HEIGHT)
    } else if remove_vertical_mean {
        Some(OTHER_DATUM)
    } else {
        None
    };
    Score {
        epochs: hor.len(),
        horizontal_m: rms_max(&hor),
        vertical_m: rms_max(&ver),
        velocity_mps: opt(&vel),
        roll_deg: opt(&roll),
        pitch_deg: opt(&pitch),
        yaw_deg: opt(&yaw),
        accel_bias_mps2: per_axis(&ab),
        gyro_bias_dph: per_axis(&gb),
        gaps: gap_scores,
        vertical_note,
        consistency: None,
    }
}

/// [`Score::vertical_note`] of a reference without heights.
pub const NO_HEIGHT: &str = "not scored: the reference has no height (horizontal only)";
/// [`Score::vertical_note`] of a reference whose altitude is on another datum.
pub const OTHER_DATUM: &str =
    "mean offset removed: an altitude (alt_m) is on another datum (MSL or the autopilot's own)";

/// Combine scores of disjoint spans (segments): epoch-weighted RMS, overall maxima.
pub fn combine(scores: &[Score]) -> Score {
    let n: usize = scores.iter().map(|s| s.epochs).sum();
    let merge = |get: &dyn Fn(&Score) -> Option<RmsMax>| -> Option<RmsMax> {
        let parts: Vec<(usize, RmsMax)> = scores
            .iter()
            .filter_map(|s| get(s).map(|v| (s.epochs, v)))
            .collect();
        let m: usize = parts.iter().map(|p| p.0).sum();
        (m > 0).then(|| RmsMax {
            rms: (parts
                .iter()
                .map(|(k, v)| *k as f64 * v.rms * v.rms)
                .sum::<f64>()
                / m as f64)
                .sqrt(),
            max: parts.iter().fold(0.0f64, |a, (_, v)| a.max(v.max)),
        })
    };
    let nan = RmsMax {
        rms: f64::NAN,
        max: f64::NAN,
    };
    Score {
        epochs: n,
        horizontal_m: merge(&|s| Some(s.horizontal_m).filter(|_| s.epochs > 0)).unwrap_or(nan),
        vertical_m: merge(&|s| Some(s.vertical_m).filter(|_| s.epochs > 0)).unwrap_or(nan),
        velocity_mps: merge(&|s| s.velocity_mps),
        roll_deg: merge(&|s| s.roll_deg),
        pitch_deg: merge(&|s| s.pitch_deg),
        yaw_deg: merge(&|s| s.yaw_deg),
        accel_bias_mps2: None,
        gyro_bias_dph: None,
        gaps: Vec::new(),
        vertical_note: scores.iter().find_map(|s| s.vertical_note),
        consistency: None,
    }
}

/// A reference trajectory and the vertical it carries.
pub struct Reference {
    pub rows: Vec<TrajectoryRow>,
    pub vertical: Vertical,
}

/// Read a reference in either format (told apart by content when not given).
pub fn read_reference(
    path: &Path,
    format: Option<TextFormat>,
) -> Result<Vec<TrajectoryRow>, ReportError> {
    Ok(read_reference_vertical(path, format)?.rows)
}

/// [`read_reference`] with the vertical the file carries: a CSV of the column vocabulary
/// (navfuse_io::columns) may have `height_m`, an `alt_m` on another datum, or no height.
pub fn read_reference_vertical(
    path: &Path,
    format: Option<TextFormat>,
) -> Result<Reference, ReportError> {
    let format = match format {
        Some(f) => f,
        None => TextFormat::detect(path)?,
    };
    let (rows, vertical) = match format {
        TextFormat::KfGins => (navfuse_io::kfgins::read_truth(path)?.0, Vertical::Ellipsoid),
        TextFormat::Csv => {
            let t = navfuse_io::csvfmt::read_trajectory(path)?;
            (t.rows, t.vertical)
        }
    };
    if rows.is_empty() {
        return Err(ReportError::Input(format!(
            "{}: no reference rows (none with a time and a position)",
            path.display()
        )));
    }
    Ok(Reference { rows, vertical })
}

/// Whether every value a row carries is finite.
fn finite_row(r: &TrajectoryRow) -> bool {
    let v = |x: &Option<Vector3<f64>>| x.is_none_or(|x| x.iter().all(|c| c.is_finite()));
    [r.t_s, r.lat_rad, r.lon_rad, r.height_m]
        .iter()
        .all(|x| x.is_finite())
        && [
            &r.vel_n_mps,
            &r.rpy_rad,
            &r.accel_bias_mps2,
            &r.gyro_bias_radps,
            &r.pos_std_m,
            &r.vel_std_mps,
            &r.att_std_rad,
        ]
        .into_iter()
        .all(v)
}

/// What `navfuse evaluate` scores: a solution CSV against a reference.
#[derive(Clone, Debug)]
pub struct EvaluateOptions {
    pub solution: PathBuf,
    pub reference: PathBuf,
    /// Told apart by content when `None`.
    pub reference_format: Option<TextFormat>,
    /// Reference epochs scored: at or after `start_s`, before `end_s`.
    pub start_s: Option<f64>,
    pub end_s: Option<f64>,
    /// GNSS outage windows whose maximum horizontal error is reported.
    pub gnss_outage: Vec<Window>,
    /// The run's GNSS gate ([`gate_probability`]), from which the NIS is recovered.
    pub gate_probability: f64,
    /// The run's innovation log.
    pub innovations: Option<PathBuf>,
}

/// The score, the consistency verdict, and warnings about rows left out.
pub struct Evaluation {
    pub score: Score,
    pub consistency: Consistency,
    pub warnings: Vec<String>,
}

/// Score a solution CSV against a reference, with the consistency checks.
pub fn evaluate(o: &EvaluateOptions) -> Result<Evaluation, ReportError> {
    let mut warnings = Vec::new();
    // One read serves the score (its trajectory rows) and the consistency checks (the test
    // ratios and std columns): on a 56-minute drive at the IMU rate the read is most of the
    // command's time.
    let table = SolutionTable::read(&o.solution)?;
    let skipped = &table.skipped;
    if skipped.count > 0 {
        warnings.push(format!(
            "{}: {} unreadable rows skipped (first: {})",
            o.solution.display(),
            skipped.count,
            skipped.first.first().map_or("", String::as_str)
        ));
    }
    let mut sol = table.trajectory();
    // A row with a NaN would make every RMS NaN: score the finite rows, as report does
    // (in place: the rows are hundreds of megabytes at the IMU rate).
    let (rows, first_bad) = (
        sol.len(),
        sol.iter().find(|r| !finite_row(r)).map(|r| r.t_s),
    );
    sol.retain(finite_row);
    if let Some(t) = first_bad {
        warnings.push(format!(
            "{}: {} rows with non-finite values skipped (first at t = {t} s)",
            o.solution.display(),
            rows - sol.len(),
        ));
    }
    if sol.len() < 2 {
        return Err(ReportError::Input(format!(
            "{}: fewer than two solution rows",
            o.solution.display()
        )));
    }
    let reference = read_reference_vertical(&o.reference, o.reference_format)?;
    // Either side on another height datum (an onboard estimate's MSL altitude): the mean
    // vertical offset is removed.
    let other_datum = [table.vertical, reference.vertical].contains(&Vertical::OtherDatum);
    let (start, end) = (o.start_s, o.end_s);
    let mut s = score_with(
        &sol,
        &reference.rows,
        start,
        end,
        &o.gnss_outage,
        other_datum,
    );
    if s.epochs == 0 && s.gaps.iter().all(|g| g.epochs == 0) {
        return Err(ReportError::Input(
            "the solution and the reference do not overlap in time (after --start/--end)".into(),
        ));
    }
    // Scored: the rows' memory goes before the consistency checks make their own.
    drop(sol);
    let opt = consistency::Options {
        gate_probability: o.gate_probability,
        start_s: start,
        end_s: end,
    };
    let innovations = match &o.innovations {
        Some(p) => Some(navfuse_io::innovations::read(p)?.0),
        None => None,
    };
    let c = consistency::assess_with_innovations(
        &table,
        Some(&reference.rows),
        innovations.as_deref(),
        &opt,
    );
    s.consistency = Some(c.checks.iter().map(ConsistencyLine::new).collect());
    Ok(Evaluation {
        score: s,
        consistency: c,
        warnings,
    })
}

/// The consistency verdict, one check per line with its figures below.
pub fn print_consistency(c: &Consistency, out: &mut impl std::io::Write) -> std::io::Result<()> {
    writeln!(
        out,
        "consistency (NIS per aiding source, NEES against the truth):"
    )?;
    for l in c.lines() {
        writeln!(out, "  {l}")?;
    }
    Ok(())
}

/// The score in words, one quantity per line, as `navfuse evaluate` prints it.
pub fn print(s: &Score, out: &mut impl std::io::Write) -> std::io::Result<()> {
    use navfuse_io::fmt_value;
    // Significant digits: a millimetre error is not `0.0000` km, nor a 1e-5 bias `0.00`.
    let rm = |v: RmsMax, unit: &str| {
        format!(
            "rms {} {unit}, max {} {unit}",
            fmt_value(v.rms, 4),
            fmt_value(v.max, 4)
        )
    };
    writeln!(out, "epochs scored: {}", s.epochs)?;
    writeln!(out, "horizontal position: {}", rm(s.horizontal_m, "m"))?;
    match s.vertical_note {
        Some(NO_HEIGHT) => writeln!(out, "vertical position: {NO_HEIGHT}")?,
        note => {
            writeln!(out, "vertical position: {}", rm(s.vertical_m, "m"))?;
            if let Some(n) = note {
                writeln!(out, "  ({n})")?;
            }
        }
    }
    if let Some(v) = s.velocity_mps {
        writeln!(out, "velocity: {}", rm(v, "m/s"))?;
    }
    for (name, v) in [
        ("roll", s.roll_deg),
        ("pitch", s.pitch_deg),
        ("yaw", s.yaw_deg),
    ] {
        if let Some(v) = v {
            writeln!(out, "{name}: {}", rm(v, "deg"))?;
        }
    }
    if let Some(ab) = &s.accel_bias_mps2 {
        writeln!(
            out,
            "accel bias error rms: x {} y {} z {} m/s^2",
            fmt_value(ab[0].rms, 3),
            fmt_value(ab[1].rms, 3),
            fmt_value(ab[2].rms, 3)
        )?;
    }
    if let Some(gb) = &s.gyro_bias_dph {
        writeln!(
            out,
            "gyro bias error rms: x {} y {} z {} deg/h",
            fmt_value(gb[0].rms, 3),
            fmt_value(gb[1].rms, 3),
            fmt_value(gb[2].rms, 3)
        )?;
    }
    for g in &s.gaps {
        if g.epochs == 0 {
            // A maximum over nothing is not 0 m.
            writeln!(
                out,
                "gap {}:{}: no reference epoch in the window (outside the scored data)",
                g.start_s, g.duration_s
            )?;
            continue;
        }
        writeln!(
            out,
            "gap {}:{}: max horizontal {} m over {} epochs",
            g.start_s,
            g.duration_s,
            navfuse_io::fmt_value(g.max_horizontal_m, 4),
            g.epochs
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::units::{DEG, DEG_PER_H};

    fn row(t: f64, lat_deg: f64, gyro_bias_dph: f64) -> TrajectoryRow {
        TrajectoryRow {
            t_s: t,
            lat_rad: lat_deg * DEG,
            lon_rad: 10.0 * DEG,
            height_m: 5.0,
            vel_n_mps: Some(Vector3::new(1.0, 0.0, 0.0)),
            rpy_rad: Some(Vector3::new(0.0, 0.0, 0.5)),
            accel_bias_mps2: Some(Vector3::zeros()),
            gyro_bias_radps: Some(Vector3::repeat(gyro_bias_dph * DEG_PER_H)),
            ..TrajectoryRow::default()
        }
    }

    /// The scorer and the report's error series are one per-epoch error: at the reference's
    /// own epochs they give the same horizontal errors, and the gyro bias is scored too.
    #[test]
    fn score_and_error_series_agree_and_the_gyro_bias_is_scored() {
        let truth: Vec<_> = (0..5).map(|k| row(k as f64, 45.0, 0.0)).collect();
        let sol: Vec<_> = (0..5)
            .map(|k| row(k as f64, 45.0 + 1e-5 * k as f64, 2.0))
            .collect();
        let s = score(&sol, &truth, None, None, &[]);
        assert_eq!(s.epochs, 5);
        let e = crate::compare::errors(&sol, &truth);
        let max_north = e.pos_m[0].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!((s.horizontal_m.max - max_north).abs() < 1e-9, "{s:?}");
        assert!((s.horizontal_m.max - 4.0 * 1.1113).abs() < 5e-3, "{s:?}");
        let gb = s.gyro_bias_dph.expect("gyro bias scored");
        assert!(gb.iter().all(|a| (a.rms - 2.0).abs() < 1e-9), "{gb:?}");
        let mut text = Vec::new();
        print(&s, &mut text).expect("print");
        let text = String::from_utf8(text).expect("utf8");
        assert!(
            text.contains("gyro bias error rms: x 2 y 2 z 2 deg/h"),
            "{text}"
        );
    }

    /// A gap window with no reference epoch says so rather than scoring 0 m; combining two
    /// spans weights each RMS by its epochs.
    #[test]
    fn gaps_and_combined_spans() {
        let truth: Vec<_> = (0..10).map(|k| row(k as f64, 45.0, 0.0)).collect();
        let sol: Vec<_> = (0..10).map(|k| row(k as f64, 45.0 + 1e-5, 0.0)).collect();
        let gaps = [
            Window {
                start: 2.0,
                duration: 3.0,
            },
            Window {
                start: 50.0,
                duration: 1.0,
            },
        ];
        let a = score(&sol, &truth, None, Some(5.0), &gaps);
        assert_eq!((a.epochs, a.gaps[0].epochs, a.gaps[1].epochs), (5, 3, 0));
        let b = score(&sol, &truth, Some(5.0), None, &[]);
        let c = combine(&[a, b]);
        assert_eq!(c.epochs, 10);
        assert!((c.horizontal_m.rms - 1.1113).abs() < 1e-3, "{c:?}");
        assert!(c.gyro_bias_dph.is_none() && c.accel_bias_mps2.is_none());
    }

    /// A reference without heights is scored horizontally, and says so.
    #[test]
    fn a_reference_without_height_scores_horizontally() {
        let mut truth: Vec<_> = (0..3).map(|k| row(k as f64, 45.0, 0.0)).collect();
        truth.iter_mut().for_each(|r| r.height_m = f64::NAN);
        let sol: Vec<_> = (0..3).map(|k| row(k as f64, 45.0, 0.0)).collect();
        let s = score(&sol, &truth, None, None, &[]);
        assert_eq!(s.vertical_note, Some(NO_HEIGHT));
        assert!(s.horizontal_m.max < 1e-9);
    }
}
