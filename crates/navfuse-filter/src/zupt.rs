//! Zero-velocity and zero-angular-rate updates while the vehicle is stationary, with the
//! detector that decides when it is.
//!
//! The detector is a window test in the manner of SHOE / GLRT detectors (Skog et al. 2010):
//! at rest the IMU reads white noise around what the filter expects a still body to feel,
//! gravity along the estimated vertical and the Earth rate through the estimated attitude,
//! each read through the estimated biases and scale factors. Four chi-square tests over the
//! window, each at its own degrees of freedom and scaled by the configured white noise at
//! the sample rate (VRW and ARW times the square root of the rate), so the thresholds follow
//! the IMU grade:
//! - the scatter of the specific force about its window mean (vibration, changing
//!   acceleration), `3 (n - 1)` dof;
//! - the scatter of the angular rate about its window mean (turning, rocking), `3 (n - 1)`;
//! - the window-mean specific force against gravity (constant braking or accelerating,
//!   which the scatter cannot see), 3 dof, with the noise of the mean plus the filter's
//!   attitude, accelerometer-bias and scale uncertainty;
//! - the window-mean rate against the Earth rate (a slow steady turn), 3 dof, likewise.
//!
//! Steady motion at constant velocity reads like rest to any IMU: that is left to the GNSS
//! speed, the filter's own speed, and the chi-square gate of the update against the filter's
//! predicted velocity.

use crate::aiding::{gate_and_apply_holding, AidingStatus};
use crate::chi2::chi2_quantile;
use crate::eskf::Eskf;
use crate::layout::{has_scale, ATT, BA, BG, POS, SA, SG, VEL};
use crate::params::ImuNoise;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use navfuse_core::rotation::skew;
use std::collections::VecDeque;

/// Probability that each of the detector's four tests passes a window truly at rest.
pub const DETECT_PROBABILITY: f64 = 0.999;

/// Sliding-window stationarity detector on the raw IMU. [`StillDetector::at_rest`] is the
/// coarse magnitude test used for levelling; [`StillDetector::stillness`] the noise-scaled
/// test the zero-velocity update is gated on.
#[derive(Clone, Debug, Default)]
pub struct StillDetector {
    window_s: f64,
    /// Time, specific-force magnitude, specific force and angular rate (raw, body).
    samples: VecDeque<(f64, f64, Vector3<f64>, Vector3<f64>)>,
    sum_f: f64,
    sum_f2: f64,
    sum_w: Vector3<f64>,
}

/// What the filter expects the IMU to read while the body is still, and how sure it is.
#[derive(Clone, Copy, Debug)]
pub struct RestModel {
    /// White noise of one sample per axis: VRW and ARW at the sample rate (m/s^2, rad/s).
    pub accel_std: f64,
    pub gyro_std: f64,
    /// Estimated sensor errors: corrected = (raw - bias) / (1 + scale).
    pub accel_bias: Vector3<f64>,
    pub accel_scale: Vector3<f64>,
    pub gyro_bias: Vector3<f64>,
    pub gyro_scale: Vector3<f64>,
    /// Specific force and angular rate of a still body (body FRD): minus gravity and the
    /// Earth rate, through the estimated attitude.
    pub f_rest_b: Vector3<f64>,
    pub w_rest_b: Vector3<f64>,
    /// Covariance of those expectations from the filter's attitude, bias and scale errors.
    pub f_rest_cov: Matrix3<f64>,
    pub w_rest_cov: Matrix3<f64>,
}

impl RestModel {
    /// The model of a filter with IMU noise `imu` and samples `dt_s` apart.
    pub fn from_filter<const N: usize>(f: &Eskf<N>, imu: &ImuNoise, dt_s: f64) -> Self {
        let c_bn = f.nav.c_nb().transpose();
        let g_n = Vector3::new(
            0.0,
            0.0,
            navfuse_core::wgs84::normal_gravity(f.nav.lat_rad, f.nav.height_m),
        );
        let earth_n = navfuse_core::wgs84::omega_ie_n(f.nav.lat_rad);
        let f_rest_b = -(c_bn * g_n);
        let w_rest_b = c_bn * earth_n;
        // With c_nb_est = (I - [phi x]) c_nb_true the expected readings are off by
        // c_bn [g x] phi and -c_bn [w_ie x] phi; bias and scale errors (truth minus estimate)
        // add to the corrected readings directly.
        let mut ja = SMatrix::<f64, 3, N>::zeros();
        ja.fixed_view_mut::<3, 3>(0, ATT.start)
            .copy_from(&(-c_bn * skew(&g_n)));
        ja.fixed_view_mut::<3, 3>(0, BA.start)
            .copy_from(&Matrix3::identity());
        let mut jw = SMatrix::<f64, 3, N>::zeros();
        jw.fixed_view_mut::<3, 3>(0, ATT.start)
            .copy_from(&(c_bn * skew(&earth_n)));
        jw.fixed_view_mut::<3, 3>(0, BG.start)
            .copy_from(&Matrix3::identity());
        if has_scale(N) {
            ja.fixed_view_mut::<3, 3>(0, SA.start)
                .copy_from(&Matrix3::from_diagonal(&f_rest_b));
            jw.fixed_view_mut::<3, 3>(0, SG.start)
                .copy_from(&Matrix3::from_diagonal(&w_rest_b));
        }
        let rate = 1.0 / dt_s;
        RestModel {
            accel_std: imu.accel_vrw * rate.sqrt(),
            gyro_std: imu.gyro_arw * rate.sqrt(),
            accel_bias: f.accel_bias,
            accel_scale: f.accel_scale,
            gyro_bias: f.gyro_bias,
            gyro_scale: f.gyro_scale,
            f_rest_b,
            w_rest_b,
            f_rest_cov: ja * f.p * ja.transpose(),
            w_rest_cov: jw * f.p * jw.transpose(),
        }
    }
}

/// The detector's verdict on one window: each test's statistic over its threshold (at most
/// 1 passes), and what the window allows of residual motion.
#[derive(Clone, Copy, Debug)]
pub struct Stillness {
    pub accel_scatter: f64,
    pub gyro_scatter: f64,
    pub accel_mean: f64,
    pub gyro_mean: f64,
    /// Acceleration the window cannot rule out (m/s^2): the mean specific force's distance
    /// from gravity plus its std. Over the window it could have changed the velocity by this
    /// times the window length.
    pub residual_accel_mps2: f64,
    /// Mean raw angular rate over the window (rad/s).
    pub mean_rate_b: Vector3<f64>,
}

impl Stillness {
    /// The largest test ratio: at most 1 when every test passes.
    pub fn ratio(&self) -> f64 {
        self.accel_scatter
            .max(self.gyro_scatter)
            .max(self.accel_mean)
            .max(self.gyro_mean)
    }

    pub fn still(&self) -> bool {
        self.ratio() <= 1.0
    }
}

/// `y^T S^-1 y` for a 3-vector, infinite when `S` is not positive definite.
fn nis3(y: &Vector3<f64>, s: &Matrix3<f64>) -> f64 {
    match nalgebra::Cholesky::new(*s) {
        Some(c) => y.dot(&c.solve(y)),
        None => f64::INFINITY,
    }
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
        self.samples.push_back((t, fm, *f_b, *omega_b));
        self.sum_f += fm;
        self.sum_f2 += fm * fm;
        self.sum_w += omega_b;
        while let Some(&(t0, f0, _, w0)) = self.samples.front() {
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

    /// The noise-scaled rest test of the window against `m` (`None` until the window is
    /// full). Runs at the update interval, not every sample: it walks the window twice.
    pub fn stillness(&self, m: &RestModel) -> Option<Stillness> {
        if !self.full() || self.samples.len() < 3 {
            return None;
        }
        let n = self.samples.len() as f64;
        let (mut sf, mut sw) = (Vector3::zeros(), Vector3::zeros());
        for (_, _, f, w) in &self.samples {
            sf += f;
            sw += w;
        }
        let (mf, mw) = (sf / n, sw / n);
        let (mut ef, mut ew) = (0.0, 0.0);
        for (_, _, f, w) in &self.samples {
            ef += (f - mf).norm_squared();
            ew += (w - mw).norm_squared();
        }
        // A zero white noise (an error-free simulation) still needs a scale to divide by.
        let (va, vw) = (m.accel_std.max(1e-9).powi(2), m.gyro_std.max(1e-12).powi(2));
        let scatter_gate = chi2_quantile(DETECT_PROBABILITY, 3 * (self.samples.len() - 1));
        let mean_gate = chi2_quantile(DETECT_PROBABILITY, 3);
        let one = Vector3::repeat(1.0);
        let ya = (mf - m.accel_bias).component_div(&(one + m.accel_scale)) - m.f_rest_b;
        let yw = (mw - m.gyro_bias).component_div(&(one + m.gyro_scale)) - m.w_rest_b;
        let sa = m.f_rest_cov + Matrix3::identity() * (va / n);
        let sw = m.w_rest_cov + Matrix3::identity() * (vw / n);
        Some(Stillness {
            accel_scatter: ef / va / scatter_gate,
            gyro_scatter: ew / vw / scatter_gate,
            accel_mean: nis3(&ya, &sa) / mean_gate,
            gyro_mean: nis3(&yw, &sw) / mean_gate,
            residual_accel_mps2: ya.norm() + (sa.trace() / 3.0).max(0.0).sqrt(),
            mean_rate_b: mw,
        })
    }

    /// Length of the window (s).
    pub fn window_s(&self) -> f64 {
        self.window_s
    }
}

/// Zero velocity: residual is the estimated velocity itself.
///
/// Position is held (a consider state): a stop says nothing of where the vehicle is, and the
/// position-velocity correlation a long dead-reckoning stretch builds is too poor a guide to
/// act on with the update's full weight (after a two-minute MEMS outage the first update of
/// a stop moved the position 40 m the wrong way). With GNSS the position loses nothing.
pub fn update_zero_velocity<const N: usize>(
    f: &mut Eskf<N>,
    std: f64,
    gate: f64,
) -> AidingStatus<3> {
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h.fixed_view_mut::<3, 3>(0, VEL.start)
        .copy_from(&Matrix3::identity());
    let r = Matrix3::identity() * (std * std);
    gate_and_apply_holding(f, SVector::from(f.nav.v_n), &h, &r, gate, POS)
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
    // Position held as for the zero-velocity update.
    gate_and_apply_holding(f, SVector::from(y), &h, &r, gate, POS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// An IMU grade: white noise (VRW m/s/sqrt(s), ARW rad/sqrt(s)), sample rate, and what
    /// the filter is left unsure of at a stop (tilt rad, accel bias m/s^2, gyro bias rad/s).
    struct Grade {
        name: &'static str,
        vrw: f64,
        arw: f64,
        rate_hz: f64,
        tilt_std: f64,
        accel_bias_std: f64,
        gyro_bias_std: f64,
    }

    const DPH: f64 = navfuse_core::units::DEG_PER_H;
    const DEG: f64 = navfuse_core::units::DEG;

    /// Tactical (kfgins-track), MEMS (kfgins-track-mems) and consumer MEMS (gnss-ins-sim car).
    fn grades() -> [Grade; 3] {
        [
            Grade {
                name: "tactical",
                vrw: 0.03 / 60.0,
                arw: 0.003 * DEG / 60.0,
                rate_hz: 200.0,
                tilt_std: 0.003 * DEG,
                accel_bias_std: 15e-5,
                gyro_bias_std: 0.03 * DPH,
            },
            Grade {
                name: "mems",
                vrw: 0.1 / 60.0,
                arw: 0.1 * DEG / 60.0,
                rate_hz: 200.0,
                tilt_std: 0.05 * DEG,
                accel_bias_std: 0.01,
                gyro_bias_std: 10.0 * DPH,
            },
            Grade {
                name: "consumer",
                vrw: 0.05 / 60.0,
                arw: 0.75 * DEG / 60.0,
                rate_hz: 100.0,
                tilt_std: 0.1 * DEG,
                accel_bias_std: 0.02,
                gyro_bias_std: 10.0 * DPH,
            },
        ]
    }

    const G: f64 = 9.79;
    const LAT: f64 = 0.53;

    /// The filter's model of a level body at rest, with the grade's uncertainty.
    fn model(g: &Grade) -> RestModel {
        let earth = navfuse_core::wgs84::omega_ie_n(LAT);
        let tilt_var = (G * g.tilt_std).powi(2);
        RestModel {
            accel_std: g.vrw * g.rate_hz.sqrt(),
            gyro_std: g.arw * g.rate_hz.sqrt(),
            accel_bias: Vector3::zeros(),
            accel_scale: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            gyro_scale: Vector3::zeros(),
            f_rest_b: Vector3::new(0.0, 0.0, -G),
            w_rest_b: earth,
            f_rest_cov: Matrix3::from_diagonal(&Vector3::new(
                tilt_var + g.accel_bias_std.powi(2),
                tilt_var + g.accel_bias_std.powi(2),
                g.accel_bias_std.powi(2),
            )),
            w_rest_cov: Matrix3::identity() * g.gyro_bias_std.powi(2),
        }
    }

    /// Feed `secs` of a body whose true specific force and rate at time `t` are `motion(t)`,
    /// with the grade's white noise and sensor errors drawn inside the model's uncertainty,
    /// and return the fraction of full windows (one per 0.1 s) the detector calls still.
    fn still_fraction(
        g: &Grade,
        seed: u64,
        secs: f64,
        motion: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>),
    ) -> f64 {
        let mut rng = StdRng::seed_from_u64(seed);
        let n01 = Normal::new(0.0, 1.0).unwrap();
        let mut draw = |s: f64| {
            Vector3::new(
                n01.sample(&mut rng),
                n01.sample(&mut rng),
                n01.sample(&mut rng),
            ) * s
        };
        let m = model(g);
        // Sensor errors the filter has not estimated: one draw of its own uncertainty.
        let ba = draw(g.accel_bias_std);
        let bg = draw(g.gyro_bias_std);
        let tilt = draw(g.tilt_std);
        let tilt_f = Vector3::new(G * tilt.y, -G * tilt.x, 0.0);
        let dt = 1.0 / g.rate_hz;
        let mut d = StillDetector::new(1.0);
        let (mut windows, mut still) = (0, 0);
        let steps = (secs * g.rate_hz) as usize;
        for k in 1..=steps {
            let t = k as f64 * dt;
            let (f, w) = motion(t);
            let f = f + tilt_f + ba + draw(m.accel_std);
            let w = w + bg + draw(m.gyro_std);
            d.push(t, &f, &w);
            if k % (g.rate_hz as usize / 10) == 0 {
                if let Some(s) = d.stillness(&m) {
                    windows += 1;
                    still += usize::from(s.still());
                }
            }
        }
        still as f64 / windows.max(1) as f64
    }

    fn at_rest(_t: f64) -> (Vector3<f64>, Vector3<f64>) {
        (
            Vector3::new(0.0, 0.0, -G),
            navfuse_core::wgs84::omega_ie_n(LAT),
        )
    }

    #[test]
    fn true_rest_is_still_on_every_grade() {
        for (i, g) in grades().iter().enumerate() {
            for seed in 0..3 {
                let frac = still_fraction(g, 100 * i as u64 + seed, 20.0, at_rest);
                assert!(frac >= 0.97, "{} seed {seed}: {frac}", g.name);
            }
        }
    }

    /// Creeping off from rest at 2 cm/s^2 (2 cm/s after a second), then braking at
    /// 0.5 m/s^2 to a stop: on every grade no window that holds either is called still.
    #[test]
    fn creep_and_braking_are_not_still() {
        let creep = |t: f64| {
            let (f, w) = at_rest(t);
            (f + Vector3::new(0.02, 0.0, 0.0), w)
        };
        for (i, g) in grades().iter().enumerate() {
            // The mean test sees the acceleration through the model's tilt and bias
            // uncertainty: at 2 cm/s^2 only the tactical grade can tell creep from rest...
            let frac = still_fraction(g, 10 + i as u64, 10.0, creep);
            if g.name == "tactical" {
                assert!(frac == 0.0, "{}: creep still in {frac}", g.name);
            } else {
                // ... the others accept it, with a velocity std that covers the creep speed
                // a window can hide (the residual acceleration times the window).
                let m = model(g);
                let mut d = StillDetector::new(1.0);
                let dt = 1.0 / g.rate_hz;
                for k in 1..=(2.0 * g.rate_hz) as usize {
                    let (f, w) = creep(k as f64 * dt);
                    d.push(k as f64 * dt, &f, &w);
                }
                let s = d.stillness(&m).unwrap();
                assert!(
                    s.residual_accel_mps2 * d.window_s() >= 0.02,
                    "{}: residual {}",
                    g.name,
                    s.residual_accel_mps2
                );
            }
            let braking = |t: f64| {
                let (f, w) = at_rest(t);
                // Decelerating from 2.5 m/s at 0.5 m/s^2 until t = 5 s, a slight pitch-down.
                let a = if t < 5.0 { -0.5 } else { 0.0 };
                let pitch_rate = if t < 5.0 { -0.2 * DEG } else { 0.0 };
                (
                    f + Vector3::new(a, 0.0, 0.0),
                    w + Vector3::new(0.0, pitch_rate, 0.0),
                )
            };
            let frac = still_fraction(g, 20 + i as u64, 5.0, braking);
            assert!(frac == 0.0, "{}: braking still in {frac}", g.name);
        }
    }

    /// An idling engine: 0.1 m/s^2 and 0.5 deg/s of 25 Hz vibration is no rest.
    #[test]
    fn vibration_is_not_still() {
        for (i, g) in grades().iter().enumerate() {
            let vib = |t: f64| {
                let (f, w) = at_rest(t);
                let s = (2.0 * std::f64::consts::PI * 25.0 * t + 0.3).sin();
                (
                    f + Vector3::new(0.0, 0.0, 0.1 * s),
                    w + Vector3::new(0.5 * DEG * s, 0.0, 0.0),
                )
            };
            let frac = still_fraction(g, 30 + i as u64, 10.0, vib);
            assert!(frac == 0.0, "{}: vibration still in {frac}", g.name);
        }
    }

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
