//! Errors of a trajectory against a reference, at the trajectory's own epochs (so they line
//! up with its sigma columns): the reference is interpolated linearly (yaw unwrapped) onto
//! each epoch inside its span, position errors are NED metres with the radii at the reference
//! point, angles are wrapped to +-180 deg. `navfuse evaluate` goes the other way (solution onto
//! reference epochs); both agree to interpolation error.

use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_core::wgs84::{ned_offset, wrap_pi};
use navfuse_io::TrajectoryRow;

/// Reference epochs further apart than this are not bridged (a gap in the reference).
pub const MAX_REFERENCE_GAP_S: f64 = 2.0;

/// Per-epoch errors (estimate minus reference); `NaN` where not available.
#[derive(Clone, Debug, Default)]
pub struct ErrorSeries {
    pub t_s: Vec<f64>,
    /// North, east, down position error (m).
    pub pos_m: [Vec<f64>; 3],
    /// NED velocity error (m/s).
    pub vel_mps: [Vec<f64>; 3],
    /// Roll, pitch, yaw error (deg).
    pub att_deg: [Vec<f64>; 3],
    /// Accelerometer bias error (m/s^2), when the reference carries the injected bias.
    pub accel_bias_mps2: [Vec<f64>; 3],
    /// Gyro bias error (deg/h), likewise.
    pub gyro_bias_dph: [Vec<f64>; 3],
}

impl ErrorSeries {
    /// Epochs that have a position error.
    pub fn epochs(&self) -> usize {
        self.pos_m[0].iter().filter(|x| x.is_finite()).count()
    }
}

/// `rows` interpolated at `t`, the yaw from `yaw_unwrapped` ([`unwrapped_yaw`] of `rows`);
/// `None` outside their span or across a gap longer than `max_gap_s`. `k` is a search hint.
/// Used both ways round: the reference onto an estimate's epochs (the report) and a solution
/// onto the reference's (`navfuse evaluate`).
pub fn interpolate(
    rows: &[TrajectoryRow],
    yaw_unwrapped: &[f64],
    t: f64,
    k: &mut usize,
    max_gap_s: f64,
) -> Option<TrajectoryRow> {
    let reference = rows;
    let n = reference.len();
    if n < 2 || !(t >= reference[0].t_s && t <= reference[n - 1].t_s) {
        return None;
    }
    while *k + 2 < n && reference[*k + 1].t_s < t {
        *k += 1;
    }
    while *k > 0 && reference[*k].t_s > t {
        *k -= 1;
    }
    let (a, b) = (&reference[*k], &reference[*k + 1]);
    let span = b.t_s - a.t_s;
    if span > max_gap_s {
        return None;
    }
    let w = if span > 0.0 { (t - a.t_s) / span } else { 0.0 };
    let lerp = |x: f64, y: f64| x + (y - x) * w;
    let lerp3 = |x: Option<nalgebra::Vector3<f64>>, y: Option<nalgebra::Vector3<f64>>| match (x, y)
    {
        (Some(x), Some(y)) => Some(x + (y - x) * w),
        _ => None,
    };
    let rpy = lerp3(a.rpy_rad, b.rpy_rad).map(|mut v| {
        v.z = lerp(yaw_unwrapped[*k], yaw_unwrapped[*k + 1]);
        v
    });
    Some(TrajectoryRow {
        t_s: t,
        lat_rad: lerp(a.lat_rad, b.lat_rad),
        lon_rad: a.lon_rad + wrap_pi(b.lon_rad - a.lon_rad) * w,
        height_m: lerp(a.height_m, b.height_m),
        vel_n_mps: lerp3(a.vel_n_mps, b.vel_n_mps),
        rpy_rad: rpy,
        accel_bias_mps2: lerp3(a.accel_bias_mps2, b.accel_bias_mps2),
        gyro_bias_radps: lerp3(a.gyro_bias_radps, b.gyro_bias_radps),
        ..TrajectoryRow::default()
    })
}

/// Yaw of each row, unwrapped (rad; 0 where a row has no attitude).
pub fn unwrapped_yaw(rows: &[TrajectoryRow]) -> Vec<f64> {
    let mut out = Vec::with_capacity(rows.len());
    let mut prev = f64::NAN;
    for r in rows {
        let y = r.rpy_rad.map_or(0.0, |v| v.z);
        let y = if prev.is_nan() {
            y
        } else {
            prev + wrap_pi(y - prev)
        };
        out.push(y);
        prev = y;
    }
    out
}

/// The error of one estimate row against the reference row at the same time (estimate minus
/// reference): the one per-epoch error of every scorer (the report's series, `navfuse
/// evaluate`, `compare` and the report's summary).
#[derive(Clone, Copy, Debug)]
pub struct EpochError {
    /// North, east, down position error (m); the down error is `NaN` when one side has no
    /// height (both are then put at the height known, so the horizontal is still right).
    pub pos_ned_m: Vector3<f64>,
    /// NED velocity error (m/s).
    pub vel_n_mps: Option<Vector3<f64>>,
    /// Roll, pitch, yaw error, wrapped to +-180 deg (deg).
    pub att_deg: Option<Vector3<f64>>,
    /// Accelerometer bias error (m/s^2).
    pub accel_bias_mps2: Option<Vector3<f64>>,
    /// Gyro bias error (deg/h).
    pub gyro_bias_dph: Option<Vector3<f64>>,
}

impl EpochError {
    /// Whether both sides had a height (the down error is scored).
    pub fn has_vertical(&self) -> bool {
        self.pos_ned_m.z.is_finite()
    }
}

/// [`EpochError`] of `est` against `reference` (rows at the same time).
pub fn epoch_error(est: &TrajectoryRow, reference: &TrajectoryRow) -> EpochError {
    let (s, r) = (est, reference);
    // Without a height on one side, horizontal errors only (both at the known height).
    let both = r.height_m.is_finite() && s.height_m.is_finite();
    let h = [r.height_m, s.height_m, 0.0]
        .into_iter()
        .find(|h| h.is_finite())
        .unwrap_or(0.0);
    let (hr, hs) = if both {
        (r.height_m, s.height_m)
    } else {
        (h, h)
    };
    let mut pos_ned_m = ned_offset(r.lat_rad, r.lon_rad, hr, s.lat_rad, s.lon_rad, hs);
    if !both {
        pos_ned_m.z = f64::NAN;
    }
    let diff = |a: Option<Vector3<f64>>, b: Option<Vector3<f64>>| Some(a? - b?);
    EpochError {
        pos_ned_m,
        vel_n_mps: diff(s.vel_n_mps, r.vel_n_mps),
        att_deg: diff(s.rpy_rad, r.rpy_rad).map(|d| d.map(|x| wrap_pi(x) / DEG)),
        accel_bias_mps2: diff(s.accel_bias_mps2, r.accel_bias_mps2),
        gyro_bias_dph: diff(s.gyro_bias_radps, r.gyro_bias_radps)
            .map(|d| d / navfuse_core::units::DEG_PER_H),
    }
}

/// Errors of `est` against `reference` at every epoch of `est`.
pub fn errors(est: &[TrajectoryRow], reference: &[TrajectoryRow]) -> ErrorSeries {
    let yaw = unwrapped_yaw(reference);
    let n = est.len();
    let nan3 = || [vec![f64::NAN; n], vec![f64::NAN; n], vec![f64::NAN; n]];
    let mut e = ErrorSeries {
        t_s: est.iter().map(|r| r.t_s).collect(),
        pos_m: nan3(),
        vel_mps: nan3(),
        att_deg: nan3(),
        accel_bias_mps2: nan3(),
        gyro_bias_dph: nan3(),
    };
    let mut k = 0;
    for (i, s) in est.iter().enumerate() {
        let Some(r) = interpolate(reference, &yaw, s.t_s, &mut k, MAX_REFERENCE_GAP_S) else {
            continue;
        };
        let d = epoch_error(s, &r);
        let put = |series: &mut [Vec<f64>; 3], v: Option<Vector3<f64>>| {
            if let Some(v) = v {
                for j in 0..3 {
                    series[j][i] = v[j];
                }
            }
        };
        put(&mut e.pos_m, Some(d.pos_ned_m));
        put(&mut e.vel_mps, d.vel_n_mps);
        put(&mut e.att_deg, d.att_deg);
        put(&mut e.accel_bias_mps2, d.accel_bias_mps2);
        put(&mut e.gyro_bias_dph, d.gyro_bias_dph);
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, lat_deg: f64, yaw_deg: f64) -> TrajectoryRow {
        TrajectoryRow {
            t_s: t,
            lat_rad: lat_deg * DEG,
            lon_rad: 10.0 * DEG,
            height_m: 5.0,
            vel_n_mps: Some(Vector3::new(1.0, 0.0, 0.0)),
            rpy_rad: Some(Vector3::new(0.0, 0.0, yaw_deg * DEG)),
            ..TrajectoryRow::default()
        }
    }

    #[test]
    fn errors_interpolate_and_wrap() {
        let reference = vec![
            row(0.0, 45.0, 179.0),
            row(1.0, 45.0, -179.0),
            row(5.0, 45.0, 0.0),
        ];
        // Halfway between 179 and -179 deg is 180 deg; the estimate says -180.
        let est = vec![
            row(0.5, 45.0 + 1e-5, -180.0),
            row(3.0, 45.0, 0.0),
            row(9.0, 45.0, 0.0),
        ];
        let e = errors(&est, &reference);
        assert!((e.pos_m[0][0] - 1.1113).abs() < 1e-3, "{}", e.pos_m[0][0]);
        assert!(e.att_deg[2][0].abs() < 1e-9, "{}", e.att_deg[2][0]);
        assert!(e.pos_m[0][1].is_nan(), "a 4 s reference gap is not bridged");
        assert!(e.pos_m[0][2].is_nan(), "outside the reference span");
        assert_eq!(e.epochs(), 1);
    }

    /// A reference without heights gives horizontal errors and no down error.
    #[test]
    fn no_reference_height_scores_horizontally() {
        let mut reference = vec![row(0.0, 45.0, 0.0), row(1.0, 45.0, 0.0)];
        reference.iter_mut().for_each(|r| r.height_m = f64::NAN);
        let e = errors(&[row(0.5, 45.0 + 1e-5, 0.0)], &reference);
        assert!((e.pos_m[0][0] - 1.1113).abs() < 1e-3, "{}", e.pos_m[0][0]);
        assert!(e.pos_m[2][0].is_nan());
        assert_eq!(e.epochs(), 1);
    }
}
