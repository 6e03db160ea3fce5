//! Side-by-side table of a seed baseline, the full filter and the truth: distance travelled
//! and speed at fixed times into the common span and at its end, with errors against truth.
//!
//! All three series share one time base. Each is linearly interpolated; distances are counted
//! from the start of the span the three have in common (so series that start at different
//! times still compare distance travelled over the same interval).

use crate::error::BaselineError;
use std::fmt::Write as _;

/// One point of a distance series.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackPoint {
    pub t_s: f64,
    /// Distance travelled (m), from any origin (only differences are used).
    pub distance_m: f64,
    /// Speed (m/s) when the series has one; otherwise the table uses the slope of the
    /// distance over the segment around the time asked for.
    pub speed_mps: Option<f64>,
}

/// Times into the common span reported by [`compare_table`] (s), besides its end.
pub const COMPARE_AT_S: [f64; 1] = [60.0];

/// The table at [`COMPARE_AT_S`] and at the end of the common span.
pub fn compare_table(
    seed: &[TrackPoint],
    full: &[TrackPoint],
    truth: &[TrackPoint],
) -> Result<String, BaselineError> {
    compare_table_at(seed, full, truth, &COMPARE_AT_S)
}

/// The table at `offsets_s` seconds into the common span (those past its end are left out)
/// and at its end.
pub fn compare_table_at(
    seed: &[TrackPoint],
    full: &[TrackPoint],
    truth: &[TrackPoint],
    offsets_s: &[f64],
) -> Result<String, BaselineError> {
    let all = [("seed-kf", seed), ("full", full), ("truth", truth)];
    for (name, s) in all {
        check(name, s)?;
    }
    let t_start = all
        .iter()
        .map(|(_, s)| s[0].t_s)
        .fold(f64::NEG_INFINITY, f64::max);
    let t_end = all
        .iter()
        .map(|(_, s)| s[s.len() - 1].t_s)
        .fold(f64::INFINITY, f64::min);
    if t_end < t_start {
        return Err(BaselineError::Compare(format!(
            "the series do not overlap in time (latest start {t_start} s, earliest end {t_end} s)"
        )));
    }
    let mut at: Vec<(String, f64)> = offsets_s
        .iter()
        .filter(|&&o| o.is_finite() && o >= 0.0 && t_start + o < t_end)
        .map(|&o| (format!("{o:.1}"), t_start + o))
        .collect();
    at.push((format!("end {:.1}", t_end - t_start), t_end));

    let mut out = String::new();
    let w = &mut out;
    // Writing to a String cannot fail.
    let _ = writeln!(
        w,
        "common span: {t_start:.3} .. {t_end:.3} s ({:.1} s); distances from its start; \
         err = value - truth",
        t_end - t_start
    );
    let _ = writeln!(
        w,
        "{:<11} {:>10} {:>12} {:>12} {:>12} {:>12} {:>12}",
        "quantity", "at_s", "truth", "seed-kf", "seed-kf_err", "full", "full_err"
    );
    let cell = |v: Option<f64>| v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.3}"));
    for (label, t) in &at {
        let d = |s: &[TrackPoint]| distance(s, *t) - distance(s, t_start);
        let (dt, ds, df) = (d(truth), d(seed), d(full));
        let _ = writeln!(
            w,
            "{:<11} {:>10} {:>12.3} {:>12.3} {:>12.3} {:>12.3} {:>12.3}",
            "distance_m",
            label,
            dt,
            ds,
            ds - dt,
            df,
            df - dt
        );
        let (vt, vs, vf) = (speed(truth, *t), speed(seed, *t), speed(full, *t));
        let err = |v: Option<f64>| v.zip(vt).map(|(v, t)| v - t);
        let _ = writeln!(
            w,
            "{:<11} {:>10} {:>12} {:>12} {:>12} {:>12} {:>12}",
            "speed_mps",
            label,
            cell(vt),
            cell(vs),
            cell(err(vs)),
            cell(vf),
            cell(err(vf))
        );
    }
    Ok(out)
}

fn check(name: &str, s: &[TrackPoint]) -> Result<(), BaselineError> {
    if s.is_empty() {
        return Err(BaselineError::Compare(format!(
            "the {name} series is empty"
        )));
    }
    for (i, p) in s.iter().enumerate() {
        let finite = p.t_s.is_finite()
            && p.distance_m.is_finite()
            && p.speed_mps.is_none_or(|v| v.is_finite());
        if !finite {
            return Err(BaselineError::Compare(format!(
                "the {name} series has a non-finite value at row {i}"
            )));
        }
        if i > 0 && p.t_s < s[i - 1].t_s {
            return Err(BaselineError::Compare(format!(
                "the {name} series goes back in time at row {i} ({} s after {} s)",
                p.t_s,
                s[i - 1].t_s
            )));
        }
    }
    Ok(())
}

/// The segment `(a, b, w)` around `t` (`t` inside the series' span), `w` in `[0, 1]`.
fn segment(s: &[TrackPoint], t: f64) -> (usize, usize, f64) {
    if s.len() == 1 {
        return (0, 0, 0.0);
    }
    let b = s.partition_point(|p| p.t_s <= t).clamp(1, s.len() - 1);
    let a = b - 1;
    let span = s[b].t_s - s[a].t_s;
    let w = if span > 0.0 {
        ((t - s[a].t_s) / span).clamp(0.0, 1.0)
    } else {
        1.0
    };
    (a, b, w)
}

fn distance(s: &[TrackPoint], t: f64) -> f64 {
    let (a, b, w) = segment(s, t);
    s[a].distance_m + (s[b].distance_m - s[a].distance_m) * w
}

fn speed(s: &[TrackPoint], t: f64) -> Option<f64> {
    let (a, b, w) = segment(s, t);
    match (s[a].speed_mps, s[b].speed_mps) {
        (Some(va), Some(vb)) => Some(va + (vb - va) * w),
        _ => {
            let span = s[b].t_s - s[a].t_s;
            (span > 0.0).then(|| (s[b].distance_m - s[a].distance_m) / span)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(t0: f64, t1: f64, v: f64, step: f64, with_speed: bool) -> Vec<TrackPoint> {
        let n = ((t1 - t0) / step).round() as usize;
        (0..=n)
            .map(|k| {
                let t = t0 + k as f64 * step;
                TrackPoint {
                    t_s: t,
                    distance_m: 1000.0 + v * (t - t0),
                    speed_mps: with_speed.then_some(v),
                }
            })
            .collect()
    }

    #[test]
    fn table_rows_and_errors() {
        let truth = line(0.0, 100.0, 10.0, 0.1, true);
        let seed = line(0.0, 99.0, 9.0, 1.0, true);
        let full = line(-5.0, 120.0, 10.0, 0.5, false);
        let t = compare_table(&seed, &full, &truth).expect("table");
        let rows: Vec<Vec<&str>> = t.lines().map(|l| l.split_whitespace().collect()).collect();
        assert!(
            t.starts_with("common span: 0.000 .. 99.000 s (99.0 s)"),
            "{t}"
        );
        assert_eq!(rows.len(), 6, "{t}");
        // distance at 60 s: truth 600, seed 540 (err -60), full 600 (err 0).
        assert_eq!(
            rows[2],
            [
                "distance_m",
                "60.0",
                "600.000",
                "540.000",
                "-60.000",
                "600.000",
                "0.000"
            ],
            "{t}"
        );
        // The full series has no speed column: its slope is used.
        assert_eq!(
            rows[3],
            [
                "speed_mps",
                "60.0",
                "10.000",
                "9.000",
                "-1.000",
                "10.000",
                "0.000"
            ],
            "{t}"
        );
        assert_eq!(rows[4][0..3], ["distance_m", "end", "99.0"], "{t}");
        assert_eq!(rows[4][3], "990.000", "{t}");
        assert_eq!(rows[4][4], "891.000", "{t}");
    }

    #[test]
    fn short_span_has_only_the_end_row() {
        let a = line(0.0, 30.0, 1.0, 1.0, true);
        let t = compare_table(&a, &a, &a).expect("table");
        assert_eq!(t.lines().count(), 4, "{t}");
        assert!(!t.contains(" 60.0 "), "{t}");
    }

    #[test]
    fn disjoint_or_empty_series_are_errors() {
        let a = line(0.0, 10.0, 1.0, 1.0, true);
        let b = line(20.0, 30.0, 1.0, 1.0, true);
        assert!(compare_table(&a, &a, &b).is_err());
        assert!(compare_table(&a, &[], &a).is_err());
    }
}
