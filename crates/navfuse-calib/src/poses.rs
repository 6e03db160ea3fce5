//! Static poses of a multi-position recording, found with the filter's own still detector
//! ([`navfuse_filter::zupt::StillDetector`], the one levelling and the zero-velocity update
//! use), in two passes:
//!
//! 1. coarse limits (specific-force magnitude std, mean rate), which a gyro bias of a few
//!    deg/s still passes, give rough rests; their pooled scatter is the sensor's white noise
//!    and their mean rate the gyro bias;
//! 2. the detector again on the bias-removed rate, with limits scaled by that noise, so the
//!    slow start and end of a rotation fall outside the rests; `trim_s` more is cut off each
//!    end and rests shorter than `min_pose_s` are dropped.

use crate::error::CalError;
use nalgebra::Vector3;
use navfuse_core::ImuSample;
use navfuse_filter::zupt::StillDetector;
use std::ops::Range;

/// Limits of the pose detection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetectOptions {
    /// Detector window (s).
    pub window_s: f64,
    /// First pass: largest std of the specific-force magnitude over a window (m/s^2).
    pub coarse_accel_std_mps2: f64,
    /// First pass: largest mean rate over a window (rad/s); above any plausible gyro bias.
    pub coarse_rate_radps: f64,
    /// Cut off each end of a rest (s).
    pub trim_s: f64,
    /// Shortest pose kept (s).
    pub min_pose_s: f64,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            window_s: 1.0,
            coarse_accel_std_mps2: 0.1,
            coarse_rate_radps: 3.0_f64.to_radians(),
            trim_s: 0.5,
            min_pose_s: 5.0,
        }
    }
}

/// One static pose: its samples and their statistics (raw sensor axes).
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// Indices into the recording.
    pub range: Range<usize>,
    pub t_start_s: f64,
    pub t_end_s: f64,
    /// Mean raw specific force (m/s^2) and angular rate (rad/s).
    pub f_mean: Vector3<f64>,
    pub w_mean: Vector3<f64>,
    /// Sums of squared deviations from those means, per axis.
    pub f_ss: Vector3<f64>,
    pub w_ss: Vector3<f64>,
}

impl Pose {
    pub fn samples(&self) -> usize {
        self.range.len()
    }

    fn from_range(s: &[ImuSample], range: Range<usize>) -> Pose {
        let n = range.len() as f64;
        let (mut sf, mut sw) = (Vector3::zeros(), Vector3::zeros());
        for x in &s[range.clone()] {
            sf += x.f_b();
            sw += x.omega_ib_b();
        }
        let (f_mean, w_mean) = (sf / n, sw / n);
        let (mut f_ss, mut w_ss) = (Vector3::zeros(), Vector3::zeros());
        for x in &s[range.clone()] {
            f_ss += (x.f_b() - f_mean).map(|v| v * v);
            w_ss += (x.omega_ib_b() - w_mean).map(|v| v * v);
        }
        Pose {
            t_start_s: s[range.start].t_s - s[range.start].dt_s,
            t_end_s: s[range.end - 1].t_s,
            range,
            f_mean,
            w_mean,
            f_ss,
            w_ss,
        }
    }
}

/// Pooled per-sample white noise of a set of poses: (accel m/s^2, gyro rad/s) per axis.
pub fn pooled_noise(poses: &[Pose]) -> (Vector3<f64>, Vector3<f64>) {
    let dof: f64 = poses.iter().map(|p| p.samples() as f64 - 1.0).sum();
    let (mut f, mut w) = (Vector3::zeros(), Vector3::zeros());
    for p in poses {
        f += p.f_ss;
        w += p.w_ss;
    }
    let d = dof.max(1.0);
    ((f / d).map(f64::sqrt), (w / d).map(f64::sqrt))
}

/// Runs of samples the detector calls at rest with these limits, on the rate less `bias`.
fn rests(
    s: &[ImuSample],
    window_s: f64,
    accel_std: f64,
    rate: f64,
    bias: &Vector3<f64>,
) -> Vec<Range<usize>> {
    let mut det = StillDetector::new(window_s);
    let mut out: Vec<Range<usize>> = Vec::new();
    let mut first = 0usize; // first sample inside the detector's window
    for (k, x) in s.iter().enumerate() {
        det.push(x.t_s, &x.f_b(), &(x.omega_ib_b() - bias));
        while s[first].t_s < x.t_s - window_s {
            first += 1;
        }
        if det.full() && det.at_rest(accel_std, rate) {
            // The window [first, k] is at rest: extend the last run when the windows share
            // samples (not across a gap in time), or start one.
            match out.last_mut() {
                Some(r) if r.end > first => r.end = k + 1,
                _ => out.push(first..k + 1),
            }
        }
    }
    out
}

/// Cut `trim_s` off both ends; keep what lasts `min_s`.
fn trimmed(s: &[ImuSample], runs: Vec<Range<usize>>, trim_s: f64, min_s: f64) -> Vec<Range<usize>> {
    runs.into_iter()
        .filter_map(|r| {
            let t0 = s[r.start].t_s + trim_s;
            let t1 = s[r.end - 1].t_s - trim_s;
            let a = r.start + s[r.clone()].partition_point(|x| x.t_s < t0);
            let b = r.start + s[r.clone()].partition_point(|x| x.t_s <= t1);
            (b > a + 2 && s[b - 1].t_s - s[a].t_s + s[a].dt_s >= min_s).then_some(a..b)
        })
        .collect()
}

/// The static poses of a recording, in time order (see the module docs).
pub fn detect(s: &[ImuSample], o: &DetectOptions) -> Result<Vec<Pose>, CalError> {
    let coarse = trimmed(
        s,
        rests(
            s,
            o.window_s,
            o.coarse_accel_std_mps2,
            o.coarse_rate_radps,
            &Vector3::zeros(),
        ),
        o.trim_s,
        o.min_pose_s,
    );
    if coarse.is_empty() {
        return Err(CalError::NoStaticWindows {
            min_pose_s: o.min_pose_s,
        });
    }
    let rough: Vec<Pose> = coarse.into_iter().map(|r| Pose::from_range(s, r)).collect();
    let n_all: f64 = rough.iter().map(|p| p.samples() as f64).sum();
    let bias = rough
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.w_mean * p.samples() as f64)
        / n_all;
    let (sa, sg) = pooled_noise(&rough);
    let rate_hz = 1.0 / median_dt(s);
    let n_win = (o.window_s * rate_hz).max(1.0);
    // At rest the window-mean rate less the bias is the Earth rate (7.3e-5 rad/s), the bias's
    // change from pose to pose, and white noise: 5 sigma of the window mean, plus 2e-4 rad/s.
    // The magnitude's std at rest is the accelerometer noise: twice its largest axis.
    let accel_limit = (2.0 * sa.max()).clamp(1e-4, o.coarse_accel_std_mps2);
    let rate_limit = (5.0 * sg.max() / n_win.sqrt() + 2e-4).min(o.coarse_rate_radps);
    let fine = trimmed(
        s,
        rests(s, o.window_s, accel_limit, rate_limit, &bias),
        o.trim_s,
        o.min_pose_s,
    );
    if fine.is_empty() {
        return Err(CalError::NoStaticWindows {
            min_pose_s: o.min_pose_s,
        });
    }
    Ok(fine.into_iter().map(|r| Pose::from_range(s, r)).collect())
}

/// Median sample interval (s).
pub(crate) fn median_dt(s: &[ImuSample]) -> f64 {
    let mut d: Vec<f64> = s.iter().map(|x| x.dt_s).collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}
