//! The study's accelerometer baseline: specific force per body axis, "calibrated" by removing
//! the whole recording's mean, then one [`SeedKf3`] per axis.
//!
//! Exactly as the study, and deliberately so: the mean removes gravity and the accelerometer
//! bias together only while the attitude stays constant. Any tilt or turn leaves part of
//! gravity in the "acceleration", and the axes are integrated in the body frame as if they
//! never rotated. The result shows how far that gets, not a navigation solution.
//!
//! Memory: the mean needs the whole recording before the first filter step, so the usable
//! samples are buffered (time, interval and specific force: 40 bytes each, about 27 MB for
//! the 56-minute 200 Hz kfgins-track). The output series is decimated to
//! [`ACCEL_SERIES_INTERVAL_S`].

use crate::config::SeedKfConfig;
use crate::error::BaselineError;
use crate::kf::SeedKf3;
use crate::TrackPoint;
use nalgebra::Vector3;
use navfuse_core::ImuSample;

/// Spacing of the rows kept in [`AccelBaselineResult::series`] (s); the last sample is
/// always kept.
pub const ACCEL_SERIES_INTERVAL_S: f64 = 0.1;

/// The three per-axis filters' states at one time, body FRD axes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AccelRow {
    pub t_s: f64,
    /// Signed distance integrated along each body axis (m).
    pub dist_b_m: Vector3<f64>,
    /// Velocity along each body axis (m/s).
    pub vel_b_mps: Vector3<f64>,
    /// Filtered calibrated specific force along each body axis (m/s^2).
    pub accel_b_mps2: Vector3<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AccelBaselineResult {
    /// Start of the first used interval (s); the filters start at rest there.
    pub t0_s: f64,
    /// The mean specific force removed from every sample ("calibration"), m/s^2.
    pub calibration_f_b_mps2: Vector3<f64>,
    /// Samples fed to the filters.
    pub samples_used: usize,
    /// Samples with a zero-length interval (every reader's first row) or a non-finite field.
    pub samples_skipped: usize,
    /// Rows every [`ACCEL_SERIES_INTERVAL_S`] from `t0_s` (a row of zeros), and the last.
    pub series: Vec<AccelRow>,
}

impl AccelBaselineResult {
    /// The state after the last sample.
    pub fn last(&self) -> &AccelRow {
        // `run_accel_baseline` never returns an empty series.
        &self.series[self.series.len() - 1]
    }

    /// Final signed distance along each body axis (m).
    pub fn distance_b_m(&self) -> Vector3<f64> {
        self.last().dist_b_m
    }

    /// Final distance along body x (forward): the along-track distance (m).
    pub fn along_track_m(&self) -> f64 {
        self.last().dist_b_m.x
    }

    /// The along-track (body x) distance and velocity, for [`crate::compare_table`].
    pub fn track(&self) -> Vec<TrackPoint> {
        self.series
            .iter()
            .map(|r| TrackPoint {
                t_s: r.t_s,
                distance_m: r.dist_b_m.x,
                speed_mps: Some(r.vel_b_mps.x),
            })
            .collect()
    }
}

/// Run the accelerometer baseline over IMU increments (specific force = `dvel_b / dt_s`).
pub fn run_accel_baseline(
    samples: impl IntoIterator<Item = ImuSample>,
    cfg: &SeedKfConfig,
) -> Result<AccelBaselineResult, BaselineError> {
    // Pass 1: buffer and sum.
    let mut buf: Vec<(f64, f64, Vector3<f64>)> = Vec::new();
    let mut skipped = 0usize;
    let mut sum = Vector3::zeros();
    for s in samples {
        if !(s.is_finite() && s.dt_s > 0.0) {
            skipped += 1;
            continue;
        }
        let f_b = s.f_b();
        if !f_b.iter().all(|x| x.is_finite()) {
            skipped += 1;
            continue;
        }
        sum += f_b;
        buf.push((s.t_s, s.dt_s, f_b));
    }
    let Some(&(t_first, dt_first, _)) = buf.first() else {
        return Err(BaselineError::NoImuSamples { skipped });
    };
    let mean = sum / buf.len() as f64;

    // Pass 2: filter the calibrated specific force per axis.
    let mut kf = [cfg.seed_kf3(), cfg.seed_kf3(), cfg.seed_kf3()];
    let row = |t_s: f64, kf: &[SeedKf3; 3]| AccelRow {
        t_s,
        dist_b_m: Vector3::from_fn(|i, _| kf[i].distance_m()),
        vel_b_mps: Vector3::from_fn(|i, _| kf[i].velocity_mps()),
        accel_b_mps2: Vector3::from_fn(|i, _| kf[i].accel_mps2()),
    };
    let t0 = t_first - dt_first;
    let mut series = vec![row(t0, &kf)];
    let mut last_kept = t0;
    let n = buf.len();
    for (k, &(t_s, dt_s, f_b)) in buf.iter().enumerate() {
        let a_b = f_b - mean;
        for (i, f) in kf.iter_mut().enumerate() {
            let step = f.predict(dt_s).and_then(|()| f.update(a_b[i]));
            step.map_err(|source| BaselineError::Filter { t_s, source })?;
        }
        if t_s - last_kept >= ACCEL_SERIES_INTERVAL_S - 1e-9 || k + 1 == n {
            series.push(row(t_s, &kf));
            last_kept = t_s;
        }
    }
    Ok(AccelBaselineResult {
        t0_s: t0,
        calibration_f_b_mps2: mean,
        samples_used: n,
        samples_skipped: skipped,
        series,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn imu(t_s: f64, dt_s: f64, f_b: Vector3<f64>) -> ImuSample {
        ImuSample::from_rates(t_s, dt_s, Vector3::zeros(), f_b)
    }

    #[test]
    fn constant_specific_force_is_calibrated_away() {
        // Level and at rest: f_b = [0.03, -0.02, -9.8] (gravity + a bias) is exactly the mean.
        let f = Vector3::new(0.03, -0.02, -9.8);
        let samples = (0..=1000).map(|k| imu(k as f64 * 0.01, if k == 0 { 0.0 } else { 0.01 }, f));
        let r = run_accel_baseline(samples, &SeedKfConfig::default()).expect("runs");
        assert_eq!(r.samples_used, 1000);
        assert_eq!(r.samples_skipped, 1);
        assert!((r.calibration_f_b_mps2 - f).norm() < 1e-12);
        assert!(r.distance_b_m().norm() < 1e-9, "{}", r.distance_b_m());
        assert_eq!(r.series[0].t_s, 0.0);
        assert!((r.last().t_s - 10.0).abs() < 1e-9);
        // 0.1 s spacing: rows at 0, 0.1, ..., 10.0.
        assert_eq!(r.series.len(), 101);
    }

    #[test]
    fn forward_step_moves_forward() {
        // 5 s at rest, then 5 s at +1 m/s^2 forward. The mean (0.5) is removed, so the filter
        // sees -0.5 then +0.5: v(5) = -2.5, v(10) = 0; x(5) = -0.5 * 5^2 / 2 = -6.25,
        // x(10) = -6.25 + (-2.5 * 5 + 0.5 * 5^2 / 2) = -12.5 m. The calibration turns a
        // forward move into a backward one: the study's method, shown.
        let samples = (1..=1000).map(|k| {
            let t = k as f64 * 0.01;
            let a = if t > 5.0 + 1e-9 { 1.0 } else { 0.0 };
            imu(t, 0.01, Vector3::new(a, 0.0, -9.8))
        });
        let r = run_accel_baseline(samples, &SeedKfConfig::default()).expect("runs");
        assert!((r.calibration_f_b_mps2.x - 0.5).abs() < 1e-9);
        let last = r.last();
        assert!(last.vel_b_mps.x.abs() < 0.2, "{}", last.vel_b_mps.x);
        // The filter lags the input a little; the exact integral is -12.5 m.
        assert!((last.dist_b_m.x + 12.5).abs() < 1.0, "{}", last.dist_b_m.x);
        assert!(last.dist_b_m.yz().norm() < 1e-9);
    }

    #[test]
    fn no_usable_sample_is_an_error() {
        let e = run_accel_baseline([imu(0.0, 0.0, Vector3::zeros())], &SeedKfConfig::default())
            .expect_err("nothing to run");
        assert!(matches!(e, BaselineError::NoImuSamples { skipped: 1 }));
    }
}
