//! Zero-velocity and zero-angular-rate updates while the vehicle is stationary, with the
//! detector that decides when it is.

use crate::aiding::{gate_and_apply, AidingStatus};
use crate::eskf::Eskf;
use crate::layout::{has_scale, ATT, BG, SG, VEL};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use navfuse_core::rotation::skew;
use std::collections::VecDeque;

/// Sliding-window stationarity detector on the raw IMU: the specific-force magnitude must be
/// steady and the rotation rate small over the whole window.
#[derive(Clone, Debug, Default)]
pub struct StillDetector {
    window_s: f64,
    samples: VecDeque<(f64, f64, Vector3<f64>)>,
    sum_f: f64,
    sum_f2: f64,
    sum_w: Vector3<f64>,
}

impl StillDetector {
    pub fn new(window_s: f64) -> Self {
        StillDetector {
            window_s,
            ..Default::default()
        }
    }

    #[inline(always)]
    pub fn push(&mut self, t: f64, f_b: &Vector3<f64>, omega_b: &Vector3<f64>) {
        let fm = f_b.norm();
        self.samples.push_back((t, fm, *omega_b));
        self.sum_f += fm;
        self.sum_f2 += fm * fm;
        self.sum_w += omega_b;
        while let Some(&(t0, f0, w0)) = self.samples.front() {
            if t - t0 <= self.window_s {
                break;
            }
            self.samples.pop_front();
            self.sum_f -= f0;
            self.sum_f2 -= f0 * f0;
            self.sum_w -= w0;
        }
    }

    pub fn clear(&mut self) {
        *self = StillDetector::new(self.window_s);
    }

    /// Whether the window spans (most of) its length.
    #[inline(always)]
    pub fn full(&self) -> bool {
        match (self.samples.front(), self.samples.back()) {
            (Some(a), Some(b)) => b.0 - a.0 >= 0.9 * self.window_s,
            _ => false,
        }
    }

    /// Variance of the specific-force magnitude over the window ((m/s^2)^2).
    pub fn accel_var(&self) -> f64 {
        let n = self.samples.len() as f64;
        if n < 2.0 {
            return f64::INFINITY;
        }
        let mean = self.sum_f / n;
        (self.sum_f2 / n - mean * mean).max(0.0) * n / (n - 1.0)
    }

    /// Whether the window looks at rest: specific-force std and mean rate within the limits.
    /// This runs every sample, so both tests are multiplied out of their divisions:
    /// var = (n sum f^2 - (sum f)^2) / (n (n - 1)) and |mean w|^2 = |sum w|^2 / n^2.
    #[inline(always)]
    pub fn at_rest(&self, accel_std_mps2: f64, gyro_rate_radps: f64) -> bool {
        let n = self.samples.len() as f64;
        let spread = n * self.sum_f2 - self.sum_f * self.sum_f;
        n >= 2.0
            && spread <= accel_std_mps2 * accel_std_mps2 * (n * (n - 1.0))
            && self.sum_w.norm_squared() <= (gyro_rate_radps * n) * (gyro_rate_radps * n)
    }

    /// Mean raw angular rate over the window (rad/s).
    pub fn mean_rate(&self) -> Vector3<f64> {
        self.sum_w / (self.samples.len().max(1) as f64)
    }

    /// Mean specific-force magnitude over the window (m/s^2).
    pub fn mean_accel(&self) -> f64 {
        self.sum_f / (self.samples.len().max(1) as f64)
    }
}

/// Zero velocity: residual is the estimated velocity itself.
pub fn update_zero_velocity<const N: usize>(
    f: &mut Eskf<N>,
    std: f64,
    gate: f64,
) -> AidingStatus<3> {
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h.fixed_view_mut::<3, 3>(0, VEL.start)
        .copy_from(&Matrix3::identity());
    let r = Matrix3::identity() * (std * std);
    gate_and_apply(f, SVector::from(f.nav.v_n), &h, &r, gate)
}

/// Zero angular rate relative to the Earth: the corrected gyro mean over the window must equal
/// the Earth rate seen in the body frame.
///
/// The residual is the gyro-bias error, plus the scale-factor error times the Earth rate the
/// gyro sees, plus the Earth rate mis-resolved through the attitude error. On a tactical IMU
/// the scale term is a third of the bias uncertainty (300 ppm of 15 deg/h is 0.005 deg/h):
/// without its columns in `H` it would be booked as bias.
pub fn update_zero_rate<const N: usize>(
    f: &mut Eskf<N>,
    mean_raw_rate_b: &Vector3<f64>,
    std: f64,
    gate: f64,
) -> AidingStatus<3> {
    let one = Vector3::repeat(1.0);
    let corrected = (mean_raw_rate_b - f.gyro_bias).component_div(&(one + f.gyro_scale));
    let c_bn = f.nav.q_nb.inverse().to_rotation_matrix().into_inner();
    let earth_n = navfuse_core::wgs84::omega_ie_n(f.nav.lat_rad);
    let earth_b = c_bn * earth_n;
    // corrected = rate + bias error + rate * scale error; with c_bn_est = c_bn (I + [phi x])
    // the Earth rate estimate is earth_b - c_bn [earth_n x] phi.
    let y = corrected - earth_b;
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h.fixed_view_mut::<3, 3>(0, BG.start)
        .copy_from(&Matrix3::identity());
    h.fixed_view_mut::<3, 3>(0, ATT.start)
        .copy_from(&(c_bn * skew(&earth_n)));
    if has_scale(N) {
        h.fixed_view_mut::<3, 3>(0, SG.start)
            .copy_from(&Matrix3::from_diagonal(&earth_b));
    }
    let r = Matrix3::identity() * (std * std);
    gate_and_apply(f, SVector::from(y), &h, &r, gate)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The division-free test agrees with the variance and mean it stands for, on windows
    /// of steady and moving data, at and around the thresholds.
    #[test]
    fn at_rest_matches_the_variance_and_mean_rate() {
        let mut d = StillDetector::new(1.0);
        let mut x = 0.3_f64;
        let mut checked = 0;
        for k in 0..4000 {
            // A deterministic wobble: quiet stretches and busy ones.
            x = (x * 3.7 + 0.11).fract();
            let busy = (k / 500) % 2 == 1;
            let amp = if busy { 0.2 } else { 0.004 };
            let f = Vector3::new(0.01, -0.02, -9.8 + amp * (x - 0.5));
            let w = Vector3::new(0.0, 0.001 * (x - 0.5), if busy { 0.05 } else { 2e-4 });
            d.push(k as f64 * 0.01, &f, &w);
            for (accel_std, rate) in [(0.001, 1e-3), (0.003, 3e-4), (0.05, 0.06)] {
                let reference = d.accel_var() <= accel_std * accel_std
                    && d.mean_rate().norm_squared() <= rate * rate;
                assert_eq!(d.at_rest(accel_std, rate), reference, "sample {k}");
                checked += usize::from(reference);
            }
        }
        assert!(
            checked > 1000,
            "the quiet stretches count as at rest ({checked})"
        );
    }
}
