//! Side-by-side table of seed baselines, the full filter and the truth: distance travelled
//! and speed at fixed times into the common span and at its end, with errors against truth.
//!
//! All series share one time base. Each is linearly interpolated; distances are counted from
//! the start of the span they all have in common (so series that start at different times
//! still compare distance travelled over the same interval).

use crate::error::BaselineError;
use navfuse_core::wgs84;
use navfuse_io::TrajectoryRow;
use std::f64::consts::PI;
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

/// The table at [`COMPARE_AT_S`] and at the end of the common span: one value and one error
/// column per named method, in the order given (names are column headers: no spaces).
pub fn compare_table(
    methods: &[(&str, &[TrackPoint])],
    truth: &[TrackPoint],
) -> Result<String, BaselineError> {
    compare_table_at(methods, truth, &COMPARE_AT_S)
}

/// The table at `offsets_s` seconds into the common span (those past its end are left out)
/// and at its end.
pub fn compare_table_at(
    methods: &[(&str, &[TrackPoint])],
    truth: &[TrackPoint],
    offsets_s: &[f64],
) -> Result<String, BaselineError> {
    if methods.is_empty() {
        return Err(BaselineError::Compare(
            "no method to compare with the truth".to_string(),
        ));
    }
    for (name, _) in methods {
        if name.is_empty() || name.contains(char::is_whitespace) || *name == "truth" {
            return Err(BaselineError::Compare(format!(
                "method name {name:?} cannot be a column header (empty, spaces or \"truth\")"
            )));
        }
    }
    let all: Vec<(&str, &[TrackPoint])> = std::iter::once(("truth", truth))
        .chain(methods.iter().copied())
        .collect();
    for &(name, s) in &all {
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

    // Columns: quantity, at_s, truth, then value and error per method.
    let mut headers: Vec<String> = vec!["truth".to_string()];
    for (name, _) in methods {
        headers.push(name.to_string());
        headers.push(format!("{name}_err"));
    }
    let widths: Vec<usize> = headers.iter().map(|h| h.len().max(12)).collect();

    let mut out = String::new();
    let w = &mut out;
    // Writing to a String cannot fail.
    let _ = writeln!(
        w,
        "common span: {t_start:.3} .. {t_end:.3} s ({:.1} s); distances from its start; \
         err = value - truth",
        t_end - t_start
    );
    let _ = write!(w, "{:<11} {:>10}", "quantity", "at_s");
    for (h, &wd) in headers.iter().zip(&widths) {
        let _ = write!(w, " {h:>wd$}");
    }
    let _ = writeln!(w);
    let cell = |v: Option<f64>| v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.3}"));
    let mut row = |quantity: &str, label: &str, truth: Option<f64>, values: &[Option<f64>]| {
        let _ = write!(
            w,
            "{quantity:<11} {label:>10} {:>wd$}",
            cell(truth),
            wd = widths[0]
        );
        for (k, &v) in values.iter().enumerate() {
            let err = v.zip(truth).map(|(v, t)| v - t);
            let (wv, we) = (widths[1 + 2 * k], widths[2 + 2 * k]);
            let _ = write!(w, " {:>wv$} {:>we$}", cell(v), cell(err));
        }
        let _ = writeln!(w);
    };
    for (label, t) in &at {
        let d = |s: &[TrackPoint]| distance(s, *t) - distance(s, t_start);
        let ds: Vec<Option<f64>> = methods.iter().map(|(_, s)| Some(d(s))).collect();
        row("distance_m", label, Some(d(truth)), &ds);
        let vs: Vec<Option<f64>> = methods.iter().map(|(_, s)| speed(s, *t)).collect();
        row("speed_mps", label, speed(truth, *t), &vs);
    }
    Ok(out)
}

/// Along-track distance of a trajectory: the cumulative horizontal distance between
/// consecutive positions (each step's north and east offsets with the radii of curvature at
/// its mid-point), with the horizontal speed `hypot(v_north, v_east)` where the row has a
/// velocity. Rows with a non-finite position are left out.
pub fn trajectory_track(rows: &[TrajectoryRow]) -> Vec<TrackPoint> {
    let mut out: Vec<TrackPoint> = Vec::with_capacity(rows.len());
    let mut prev: Option<&TrajectoryRow> = None;
    let mut dist = 0.0;
    for r in rows {
        if !(r.t_s.is_finite() && r.lat_rad.is_finite() && r.lon_rad.is_finite()) {
            continue;
        }
        let h = if r.height_m.is_finite() {
            r.height_m
        } else {
            0.0
        };
        if let Some(p) = prev {
            let ph = if p.height_m.is_finite() {
                p.height_m
            } else {
                0.0
            };
            let lat = 0.5 * (p.lat_rad + r.lat_rad);
            let hm = 0.5 * (ph + h);
            let (rm, rn) = wgs84::radii(lat);
            let d_north = (r.lat_rad - p.lat_rad) * (rm + hm);
            // Across the antimeridian the step is the short way round.
            let d_lon = (r.lon_rad - p.lon_rad + PI).rem_euclid(2.0 * PI) - PI;
            let d_east = d_lon * (rn + hm) * lat.cos();
            // With velocity, integrate the speed (trapezoid): summing position steps would also
            // sum the position noise of a vehicle at rest.
            dist += match (p.vel_n_mps, r.vel_n_mps) {
                (Some(a), Some(b)) if a.iter().chain(b.iter()).all(|x| x.is_finite()) => {
                    0.5 * (a.x.hypot(a.y) + b.x.hypot(b.y)) * (r.t_s - p.t_s)
                }
                _ => d_north.hypot(d_east),
            };
        }
        out.push(TrackPoint {
            t_s: r.t_s,
            distance_m: dist,
            speed_mps: r
                .vel_n_mps
                .map(|v| v.x.hypot(v.y))
                .filter(|v| v.is_finite()),
        });
        prev = Some(r);
    }
    out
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
    use nalgebra::Vector3;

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
        let t = compare_table(&[("seed-kf", &seed), ("full", &full)], &truth).expect("table");
        let rows: Vec<Vec<&str>> = t.lines().map(|l| l.split_whitespace().collect()).collect();
        assert!(
            t.starts_with("common span: 0.000 .. 99.000 s (99.0 s)"),
            "{t}"
        );
        assert_eq!(rows.len(), 6, "{t}");
        assert_eq!(
            rows[1],
            [
                "quantity",
                "at_s",
                "truth",
                "seed-kf",
                "seed-kf_err",
                "full",
                "full_err"
            ],
            "{t}"
        );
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
    fn columns_follow_the_methods_and_stay_aligned() {
        let truth = line(0.0, 100.0, 10.0, 1.0, true);
        let a = line(0.0, 100.0, 11.0, 1.0, true);
        let b = line(0.0, 100.0, 9.0, 1.0, true);
        let c = line(0.0, 100.0, 10.0, 1.0, false);
        let t = compare_table(
            &[("seed-accel", &a), ("seed-speed", &b), ("full", &c)],
            &truth,
        )
        .expect("table");
        let lines: Vec<&str> = t.lines().collect();
        let header: Vec<&str> = lines[1].split_whitespace().collect();
        assert_eq!(
            header,
            [
                "quantity",
                "at_s",
                "truth",
                "seed-accel",
                "seed-accel_err",
                "seed-speed",
                "seed-speed_err",
                "full",
                "full_err"
            ],
            "{t}"
        );
        // Every row right-aligns under the header.
        assert!(lines[1..].iter().all(|l| l.len() == lines[1].len()), "{t}");
        let end: Vec<&str> = lines[4].split_whitespace().collect();
        assert_eq!(
            end[3..],
            ["1000.000", "1100.000", "100.000", "900.000", "-100.000", "1000.000", "0.000"],
            "{t}"
        );
    }

    #[test]
    fn short_span_has_only_the_end_row() {
        let a = line(0.0, 30.0, 1.0, 1.0, true);
        let t = compare_table(&[("seed-kf", &a), ("full", &a)], &a).expect("table");
        assert_eq!(t.lines().count(), 4, "{t}");
        assert!(!t.contains(" 60.0 "), "{t}");
    }

    #[test]
    fn disjoint_or_empty_series_and_bad_names_are_errors() {
        let a = line(0.0, 10.0, 1.0, 1.0, true);
        let b = line(20.0, 30.0, 1.0, 1.0, true);
        assert!(compare_table(&[("seed-kf", &a), ("full", &a)], &b).is_err());
        assert!(compare_table(&[("seed-kf", &a), ("full", &[])], &a).is_err());
        assert!(compare_table(&[], &a).is_err());
        assert!(compare_table(&[("seed kf", &a)], &a).is_err());
        assert!(compare_table(&[("truth", &a)], &a).is_err());
    }

    fn row(t_s: f64, lat_deg: f64, lon_deg: f64, vel: Option<Vector3<f64>>) -> TrajectoryRow {
        TrajectoryRow {
            t_s,
            lat_rad: lat_deg.to_radians(),
            lon_rad: lon_deg.to_radians(),
            height_m: 0.0,
            vel_n_mps: vel,
            ..TrajectoryRow::default()
        }
    }

    #[test]
    fn trajectory_track_integrates_speed_when_there_is_velocity() {
        // Positions jitter at rest, the velocity says 0 then 5 m/s: the distance follows the speed.
        let rows = [
            row(0.0, 45.0, 10.0, Some(Vector3::zeros())),
            row(1.0, 45.00001, 10.0, Some(Vector3::zeros())),
            row(2.0, 45.0, 10.0, Some(Vector3::new(3.0, 4.0, 1.0))),
            row(3.0, 45.0, 10.0, Some(Vector3::new(3.0, 4.0, 1.0))),
        ];
        let t = trajectory_track(&rows);
        assert_eq!(t[1].distance_m, 0.0);
        assert!((t[2].distance_m - 2.5).abs() < 1e-12, "{t:?}");
        assert!((t[3].distance_m - 7.5).abs() < 1e-12, "{t:?}");
    }

    #[test]
    fn trajectory_track_counts_north_and_east_steps() {
        // 0.001 deg of latitude at 45 deg: rm * 1e-3 deg; then 0.001 deg of longitude:
        // rn cos(45 deg) * 1e-3 deg; then back north (distance only grows).
        let (rm, rn) = wgs84::radii(45.0_f64.to_radians());
        let step = 1e-3_f64.to_radians();
        let rows = [
            row(0.0, 45.0, 10.0, None),
            row(1.0, 45.001, 10.0, None),
            row(2.0, 45.001, 10.001, None),
            row(3.0, 45.0, 10.001, None),
        ];
        let t = trajectory_track(&rows);
        assert_eq!(t.len(), 4);
        assert_eq!(t[0].distance_m, 0.0);
        assert!((t[1].distance_m - rm * step).abs() < 1e-3, "{t:?}");
        let east = rn * 45.001_f64.to_radians().cos() * step;
        assert!(
            (t[2].distance_m - t[1].distance_m - east).abs() < 1e-3,
            "{t:?}"
        );
        assert!(
            (t[3].distance_m - 2.0 * rm * step - east).abs() < 1e-2,
            "{t:?}"
        );
        assert_eq!(t[0].speed_mps, None);
    }

    #[test]
    fn trajectory_track_crosses_the_antimeridian_the_short_way() {
        let rows = [
            row(0.0, 0.0, 179.9995, None),
            row(1.0, 0.0, -179.9995, None),
        ];
        let t = trajectory_track(&rows);
        let (_, rn) = wgs84::radii(0.0);
        assert!(
            (t[1].distance_m - rn * 1e-3_f64.to_radians()).abs() < 1e-3,
            "{t:?}"
        );
    }

    #[test]
    fn trajectory_track_skips_non_finite_rows() {
        let rows = [
            row(0.0, 45.0, 10.0, None),
            row(1.0, f64::NAN, 10.0, None),
            row(2.0, 45.0, 10.0, None),
        ];
        let t = trajectory_track(&rows);
        assert_eq!(t.len(), 2);
        assert_eq!(t[1].distance_m, 0.0);
    }
}
