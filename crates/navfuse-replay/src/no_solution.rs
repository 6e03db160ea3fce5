//! A run that produced no navigation solution is an error saying why (issue 25, item 8).

use crate::error::{fail, Result};
use crate::{ReplayOptions, Summary};
use navfuse_config::Plan;
use navfuse_core::units::DEG;
use navfuse_io::{SkipLog, TextFormat};
use std::path::Path;

/// The IMU input of a run, for the reason a run has no solution.
pub(crate) struct ImuInput<'a> {
    pub path: &'a Path,
    /// The format it was read as (files; `None` for a drone log).
    pub format: Option<TextFormat>,
    /// Its lines that could not be read.
    pub unreadable: SkipLog,
}

/// A run that produced no navigation solution is an error saying why, in one sentence of its
/// own for each cause (issue 25, item 8): no IMU sample in the span, a wrong `--format`, a
/// malformed file, an empty file, no GNSS fix, an alignment that never completed (and why).
/// Its output is never committed. A run where only some segments lack a position says so in
/// its notes.
pub(crate) fn check_solution(
    summary: &mut Summary,
    args: &ReplayOptions,
    plan: &Plan,
    imu: &ImuInput,
) -> Result<()> {
    if summary.imu_read == 0 {
        fail!(NoSolution, "{}", no_imu_reason(summary, args, imu));
    }
    // No fix at all in an input without GNSS (a bench recording) still estimates attitude,
    // velocity and biases, and says in the notes that the position is arbitrary; with GNSS in
    // the input but none used, the run means nothing.
    let lost = summary.segments.iter().filter(|g| g.no_position).count();
    if lost > 0 && lost == summary.segments.len() && summary.gnss_in_file > 0 {
        fail!(
            NoSolution,
            "no GNSS fix was used ({} epochs in the file, {} excluded by --gnss-outage/--start/--end) \
             and the config has no [initial] position: nothing places the solution on Earth",
            summary.gnss_in_file,
            summary.gnss_excluded
        );
    }
    for (i, g) in summary.segments.iter().enumerate() {
        if g.no_position {
            summary.notes.push(format!(
                "warning: segment {} ({:.3} .. {:.3} s) had no GNSS fix: its rows start at an \
                 arbitrary origin (latitude 0, longitude 0, height 0)",
                i + 1,
                g.t_first,
                g.t_last
            ));
        }
    }
    if summary.rows == 0 || summary.stats.imu_samples == 0 {
        fail!(NoSolution, "{}", alignment_reason(summary, plan, imu.path));
    }
    Ok(())
}

/// Why no IMU sample reached the filter: an empty span, a file read in the wrong format, a
/// malformed file, or a file without data lines.
fn no_imu_reason(summary: &Summary, args: &ReplayOptions, imu: &ImuInput) -> String {
    let path = imu.path.display();
    let bad = &imu.unreadable;
    if let Some((t0, t1)) = summary.imu_input_span {
        let span = format!(
            "--start {} .. --end {}",
            args.start.map_or("-".into(), |s| s.to_string()),
            args.end.map_or("-".into(), |e| e.to_string())
        );
        return format!(
            "{path}: no IMU sample in the selected time span ({span}): the input's IMU samples \
             cover {t0:.3} .. {t1:.3} s"
        );
    }
    if bad.count > 0 {
        let first = bad.first.first().map_or("", String::as_str);
        let looks = TextFormat::detect(imu.path).ok();
        if let (Some(used), Some(looks)) = (imu.format, looks) {
            if used != looks {
                let why = match looks {
                    TextFormat::Csv => "it starts with a header row",
                    TextFormat::KfGins => "it has no header row",
                };
                return format!(
                    "{path}: read as {}, none of its {} lines is an IMU record, but {why} as {} \
                     files do: wrong format? give --format {}",
                    used.name(),
                    bad.count,
                    looks.name(),
                    looks.name()
                );
            }
        }
        return format!(
            "{path}: the file is malformed: none of its {} lines could be read as an IMU \
             sample (first: {first})",
            bad.count
        );
    }
    format!("{path}: the input holds no IMU sample")
}

/// A GNSS ground speed above which the track shows the heading (m/s), for the message.
const MOVING_MPS: f64 = 0.5;

/// Why the alignment never completed: what it needed and what the data lacked.
fn alignment_reason(summary: &Summary, plan: &Plan, imu: &Path) -> String {
    use navfuse_io::fmt_value;
    let (t0, t1) = (
        summary.segments.first().map_or(f64::NAN, |g| g.t_first),
        summary.segments.last().map_or(f64::NAN, |g| g.t_last),
    );
    let seen = &summary.seen;
    let need_s = plan.align.min_static_s;
    let mut why = Vec::new();
    let length = t1 - t0;
    if length.is_nan() || length < need_s {
        why.push(format!(
            "the IMU data lasts {} s, shorter than the {} s at rest that levelling needs",
            fmt_value(length.max(0.0), 3),
            fmt_value(need_s, 3)
        ));
    } else {
        // Gyrocompassing over the whole span, the best case: can the gyros see north?
        let imu_p = &plan.nav.imu;
        let bg = imu_p.gyro_bias_p0();
        let horiz = navfuse_core::wgs84::OMEGA_IE * seen.lat_rad.unwrap_or(0.0).cos();
        let yaw_std =
            (bg * bg + imu_p.gyro_arw * imu_p.gyro_arw / length).sqrt() / horiz.max(1e-12);
        if yaw_std > plan.align.gyrocompass_max_yaw_std_rad {
            why.push(format!(
                "the gyros are too noisy to find north at rest (gyrocompass yaw std {} deg, \
                 limit {} deg)",
                fmt_value(yaw_std / DEG, 3),
                fmt_value(plan.align.gyrocompass_max_yaw_std_rad / DEG, 3)
            ));
        }
    }
    if seen.mag == 0 || !plan.nav.mag.enabled {
        why.push("no magnetometer heading".to_string());
    }
    if seen.gnss == 0 {
        why.push("no GNSS fix in the span to find the heading by".to_string());
    } else if seen.max_speed_mps.is_nan() || seen.max_speed_mps < MOVING_MPS {
        why.push(format!(
            "GNSS never showed the vehicle moving (fastest {} m/s), so no heading could be \
             told from its track",
            if seen.max_speed_mps.is_nan() {
                "unknown".to_string()
            } else {
                fmt_value(seen.max_speed_mps, 2)
            }
        ));
    } else {
        why.push(format!(
            "the motion (GNSS up to {} m/s) never settled the heading",
            fmt_value(seen.max_speed_mps, 2)
        ));
    }
    format!(
        "{}: alignment never completed over the {} IMU samples read ({t0:.3} .. {t1:.3} s, \
         {} GNSS epochs in the span): {}; so there is no solution. Give an [initial] state, or \
         start with a rest of at least {} s, then move faster than walking pace for GNSS to \
         show the heading",
        imu.display(),
        summary.imu_read,
        summary.gnss_in_file - summary.gnss_excluded,
        why.join(", "),
        fmt_value(need_s, 3)
    )
}
