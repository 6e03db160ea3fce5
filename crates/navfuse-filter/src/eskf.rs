//! The error-state extended Kalman filter: nominal state, covariance, prediction on IMU
//! increments, Joseph-form updates, closed-loop feedback and reset.

use crate::cpu::{self, Isa, Job};
use crate::layout::{self, has_cal, has_scale, ATT, BA, BG, CAL_LEN, POS, SA, SG, VEL};
use crate::model::{Decay, NoiseDensity, Transition};
use crate::params::{CalibrationParams, ImuNoise, Initial};
use nalgebra::{Cholesky, SMatrix, SVector, Vector3};
use navfuse_core::strapdown::{mechanise, Increment, LatTrig, Strapdown};
use navfuse_core::{rotation, wgs84, ImuSample, NavState};

/// Filter construction and numerical errors.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FilterError {
    #[error("the IMU model needs {wanted} error states but the filter was built with {built}")]
    StateCount { wanted: usize, built: usize },
    #[error("innovation covariance is not positive definite")]
    NotPositiveDefinite,
    #[error("initial covariance has a non-finite or negative std")]
    BadInitialStd,
}

/// The innovation of one measurement, before it is accepted or rejected.
#[derive(Clone, Copy, Debug)]
pub struct Innovation<const M: usize> {
    pub y: SVector<f64, M>,
    pub s: SMatrix<f64, M, M>,
    /// Normalised innovation squared, `y^T S^-1 y`.
    pub nis: f64,
    /// ln det S.
    pub log_det_s: f64,
}

/// The calibration quantities every filter carries: estimated when the state count has the
/// calibration block (and the config enables them), else the configured values. The same
/// shape holds their standard deviations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Calibration {
    /// IMU -> GNSS antenna, body FRD (m).
    pub lever_arm_b: Vector3<f64>,
    /// GNSS latency beyond the configured delay: a fix stamped `t` is valid at
    /// `t - delay - time_offset` (s).
    pub time_offset_s: f64,
    /// Odometer scale error `k`: measured = (1 + k) true.
    pub odo_scale: f64,
    /// Barometer offset: baro altitude = height + offset (m).
    pub baro_offset_m: f64,
    /// Magnetometer heading offset beyond the declination (rad).
    pub mag_heading_rad: f64,
}

impl Calibration {
    pub fn is_finite(&self) -> bool {
        self.lever_arm_b.iter().all(|x| x.is_finite())
            && self.time_offset_s.is_finite()
            && self.odo_scale.is_finite()
            && self.baro_offset_m.is_finite()
            && self.mag_heading_rad.is_finite()
    }
}

/// Error-state EKF over `N` error states: 15, 21 with scale factors, plus 5 with the
/// calibration block (see [`crate::layout`]).
#[derive(Clone, Debug)]
pub struct Eskf<const N: usize> {
    pub nav: NavState,
    pub gyro_bias: Vector3<f64>,
    pub accel_bias: Vector3<f64>,
    pub gyro_scale: Vector3<f64>,
    pub accel_scale: Vector3<f64>,
    pub cal: Calibration,
    pub p: SMatrix<f64, N, N>,
    /// Sum of the down components of the attitude corrections fed back so far (rad): how far
    /// the updates have turned the heading the filter started from.
    pub yaw_corrections_rad: f64,
    /// Time of the nominal state (s).
    pub t_s: f64,
    /// Last corrected body rate and specific force (for lever-arm terms and detectors).
    pub omega_ib_b: Vector3<f64>,
    pub f_b: Vector3<f64>,
    scratch: crate::model::Scratch<N>,
    /// Forward-pass recording for the smoother, when enabled.
    pub(crate) recorder: Option<Box<crate::smoother::Recorder<N>>>,
    strapdown: Strapdown,
    /// Sine and cosine of the latitude, carried from sample to sample.
    trig: LatTrig,
    noise: NoiseDensity,
    decay: Decay,
}

impl<const N: usize> Eskf<N> {
    /// A filter without calibration estimates (their block, when `N` has one, starts with
    /// zero variance: see [`Eskf::with_calibration`]).
    pub fn new(init: &Initial, imu: &ImuNoise, t_s: f64) -> Result<Self, FilterError> {
        let wanted = imu.state_count() + if has_cal(N) { CAL_LEN } else { 0 };
        if wanted != N {
            return Err(FilterError::StateCount { wanted, built: N });
        }
        let mut p = SMatrix::<f64, N, N>::zeros();
        let mut set = |r: std::ops::Range<usize>, std: Vector3<f64>| -> Result<(), FilterError> {
            for (i, s) in r.zip(std.iter()) {
                if !s.is_finite() || *s < 0.0 {
                    return Err(FilterError::BadInitialStd);
                }
                p[(i, i)] = s * s;
            }
            Ok(())
        };
        let or_drift = |v: Option<Vector3<f64>>, d: f64| v.unwrap_or(Vector3::repeat(d));
        set(POS, init.pos_std_m)?;
        set(VEL, init.vel_std_mps)?;
        set(ATT, init.att_std_rad)?;
        set(BG, or_drift(init.gyro_bias_std, imu.gyro_bias_p0()))?;
        set(BA, or_drift(init.accel_bias_std, imu.accel_bias_p0()))?;
        let (sg, sa) = (
            imu.gyro_scale.unwrap_or(imu.gyro_bias),
            imu.accel_scale.unwrap_or(imu.accel_bias),
        );
        if has_scale(N) {
            let sg_std = imu.gyro_scale.map_or(0.0, |d| d.std());
            let sa_std = imu.accel_scale.map_or(0.0, |d| d.std());
            set(SG, or_drift(init.gyro_scale_std, sg_std))?;
            set(SA, or_drift(init.accel_scale_std, sa_std))?;
        }
        let scale_psd = |d: Option<crate::params::Drift>| d.map_or(0.0, |d| d.psd());
        Ok(Eskf {
            nav: init.nav,
            gyro_bias: init.gyro_bias,
            accel_bias: init.accel_bias,
            gyro_scale: init.gyro_scale,
            accel_scale: init.accel_scale,
            cal: Calibration::default(),
            p,
            yaw_corrections_rad: 0.0,
            t_s,
            omega_ib_b: Vector3::zeros(),
            f_b: Vector3::zeros(),
            scratch: Default::default(),
            recorder: None,
            strapdown: Strapdown::new(),
            trig: LatTrig::default(),
            noise: NoiseDensity {
                vel: imu.accel_vrw * imu.accel_vrw,
                att: imu.gyro_arw * imu.gyro_arw,
                bg: imu.gyro_bias.psd(),
                ba: imu.accel_bias.psd(),
                sg: scale_psd(imu.gyro_scale),
                sa: scale_psd(imu.accel_scale),
                baro: 0.0,
            },
            decay: Decay {
                bg: imu.gyro_bias_beta(),
                ba: imu.accel_bias_beta(),
                sg: sg.beta(),
                sa: sa.beta(),
            },
        })
    }

    /// Set the calibration values and, for those `params` enables (when `N` has the block),
    /// their initial variance. Enabling one without the block is a state-count error.
    pub fn with_calibration(
        mut self,
        nominal: Calibration,
        params: &CalibrationParams,
    ) -> Result<Self, FilterError> {
        if params.enabled() != has_cal(N) {
            let wanted = N - if has_cal(N) { CAL_LEN } else { 0 }
                + if params.enabled() { CAL_LEN } else { 0 };
            return Err(FilterError::StateCount { wanted, built: N });
        }
        self.cal = nominal;
        if has_cal(N) {
            let mut set = |i: usize, s: Option<f64>| -> Result<(), FilterError> {
                let s = s.unwrap_or(0.0);
                if !s.is_finite() || s < 0.0 {
                    return Err(FilterError::BadInitialStd);
                }
                self.p[(i, i)] = s * s;
                Ok(())
            };
            for i in layout::lever_arm(N) {
                set(i, params.lever_arm_std_m)?;
            }
            set(layout::time_offset(N), params.time_offset_std_s)?;
            set(layout::odo_scale(N), params.odo_scale_std)?;
            // The barometer offset is initialised from the first baro sample
            // (see `Navigator::push_baro`), with the height's uncertainty.
            set(layout::mag_heading(N), params.mag_heading_std_rad)?;
            if let Some(q) = params.baro_offset_rw {
                if !q.is_finite() || q < 0.0 {
                    return Err(FilterError::BadInitialStd);
                }
                self.noise.baro = q * q;
            }
        }
        Ok(self)
    }

    /// Standard deviations of the calibration estimates (zero without the block).
    pub fn cal_std(&self) -> Calibration {
        if !has_cal(N) {
            return Calibration::default();
        }
        let sd = |i: usize| self.p[(i, i)].max(0.0).sqrt();
        Calibration {
            lever_arm_b: self.std3(layout::lever_arm(N)),
            time_offset_s: sd(layout::time_offset(N)),
            odo_scale: sd(layout::odo_scale(N)),
            baro_offset_m: sd(layout::baro_offset(N)),
            mag_heading_rad: sd(layout::mag_heading(N)),
        }
    }

    /// Navigation-frame acceleration over the last interval (m/s^2): specific force rotated
    /// plus gravity (Coriolis is below what the time-offset terms need).
    pub fn accel_n(&self) -> Vector3<f64> {
        let g = navfuse_core::wgs84::normal_gravity(self.nav.lat_rad, self.nav.height_m);
        self.nav.c_nb() * self.f_b + Vector3::new(0.0, 0.0, g)
    }

    /// Correct raw increments for the estimated biases and scale factors.
    #[inline]
    pub fn corrected(&self, s: &ImuSample) -> Increment {
        let dt = s.dt_s;
        // Without scale-factor estimates (15 states) the division by one is skipped; it is
        // exact, so the result is the same.
        let unscale = |x: Vector3<f64>, k: &Vector3<f64>| {
            if *k == Vector3::zeros() {
                x
            } else {
                x.component_div(&(Vector3::repeat(1.0) + k))
            }
        };
        Increment {
            dtheta_b: unscale(s.dtheta_b - self.gyro_bias * dt, &self.gyro_scale),
            dvel_b: unscale(s.dvel_b - self.accel_bias * dt, &self.accel_scale),
            dt_s: dt,
        }
    }

    /// Propagate the nominal state and covariance over one IMU interval ending at `s.t_s`.
    pub fn predict(&mut self, s: &ImuSample) {
        cpu::dispatch(Predict {
            f: self,
            s,
            check: false,
        });
    }

    /// [`Eskf::predict`], then [`Eskf::is_healthy`], in one call (the navigator's per-sample
    /// path: both run in the same instruction-set build).
    pub fn predict_and_check(&mut self, s: &ImuSample) -> bool {
        cpu::dispatch(Predict {
            f: self,
            s,
            check: true,
        })
    }

    /// [`Eskf::predict_and_check`] in the build of `isa`, for a caller that has its token:
    /// the environment, `Phi`, the mechanisation and the health check compiled for that
    /// instruction set, and its propagation kernel.
    #[inline]
    pub(crate) fn predict_and_check_on<I: Isa>(&mut self, isa: I, s: &ImuSample) -> bool {
        isa.run(Predict {
            f: self,
            s,
            check: true,
        })
    }

    #[inline(always)]
    fn predict_on<I: Isa>(&mut self, isa: I, s: &ImuSample) {
        let inc = self.corrected(s);
        let dt = inc.dt_s;
        let inv_dt = 1.0 / dt;
        self.f_b = inc.dvel_b * inv_dt;
        self.omega_ib_b = inc.dtheta_b * inv_dt;
        let mut rec = self.recorder.take();
        if let Some(r) = &mut rec {
            r.before_predict(self);
        }
        // The environment and attitude matrix at the start of the interval serve both the
        // error model and the mechanisation: evaluated once.
        let (sl, cl) = self.trig.sin_cos(self.nav.lat_rad);
        let env = navfuse_core::strapdown::Environment::from_sin_cos(
            sl,
            cl,
            self.nav.height_m,
            &self.nav.v_n,
        );
        let c_nb = self.nav.c_nb();
        let phi = Transition::at(
            &self.nav,
            &env,
            &c_nb,
            &self.f_b,
            &self.omega_ib_b,
            &self.decay,
            dt,
            layout::has_scale(N),
        );
        phi.propagate_on(isa, &mut self.p, &mut self.scratch, &self.noise, dt);
        self.strapdown.step_at(&mut self.nav, &env, &c_nb, &inc);
        self.t_s = s.t_s;
        if let Some(r) = &mut rec {
            r.after_predict(&phi, self);
        }
        self.recorder = rec;
    }

    /// The nominal state advanced over a partial interval without touching the filter (for
    /// output rows at exact epochs inside an IMU interval).
    pub fn peek(&self, s: &ImuSample) -> NavState {
        mechanise(&self.nav, self.strapdown.previous(), &self.corrected(s))
    }

    /// Forget the two-sample history (after a gap).
    pub fn restart_strapdown(&mut self) {
        self.strapdown.reset();
    }

    /// Innovation of measurement residual `y = h(x_est) - z` with Jacobian `h` and noise `r`.
    /// `None` when the innovation covariance is not positive definite.
    pub fn innovation<const M: usize>(
        &self,
        y: SVector<f64, M>,
        h: &SMatrix<f64, M, N>,
        r: &SMatrix<f64, M, M>,
    ) -> Option<Innovation<M>> {
        let s = h * self.p * h.transpose() + r;
        let chol = Cholesky::new(s)?;
        let nis = y.dot(&chol.solve(&y));
        let log_det_s = 2.0
            * chol
                .l_dirty()
                .diagonal()
                .iter()
                .map(|d| d.ln())
                .sum::<f64>();
        if !nis.is_finite() {
            return None;
        }
        Some(Innovation {
            y,
            s,
            nis,
            log_det_s,
        })
    }

    /// Apply an accepted measurement: Joseph-form covariance update, then feedback and reset
    /// (the matrix products in the build [`cpu::dispatch`] chooses; the same operations in any
    /// build, so the same results).
    pub fn apply<const M: usize>(
        &mut self,
        inn: &Innovation<M>,
        h: &SMatrix<f64, M, N>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<(), FilterError> {
        cpu::dispatch(Apply { f: self, inn, h, r })
    }

    /// [`Eskf::apply`] with the states in `held` treated as consider states (Schmidt): their
    /// gain rows are zero, so the measurement corrects the others but leaves these and their
    /// variance as they were, while the Joseph form keeps the covariance right for that gain.
    /// For pseudo-measurements that do not observe the held states themselves and would only
    /// move them through correlations they cannot vouch for.
    pub fn apply_holding<const M: usize>(
        &mut self,
        inn: &Innovation<M>,
        h: &SMatrix<f64, M, N>,
        r: &SMatrix<f64, M, M>,
        held: std::ops::Range<usize>,
    ) -> Result<(), FilterError> {
        let chol = Cholesky::new(inn.s).ok_or(FilterError::NotPositiveDefinite)?;
        // K = P H^T S^-1, computed as (S^-1 H P)^T since S and P are symmetric.
        let hp = h * self.p;
        let mut k: SMatrix<f64, N, M> = chol.solve(&hp).transpose();
        for i in held {
            k.row_mut(i).fill(0.0);
        }
        let dx = k * inn.y;
        if let Some(r) = &mut self.recorder {
            r.on_update(&self.p, &dx);
        }
        // Joseph form (I - K H) P (I - K H)^T + K R K^T, evaluated through rank-M products
        // instead of two dense N x N x N ones: A = (I - K H) P = P - K (H P), then
        // A (I - K H)^T = A - (A H^T) K^T. The same expression, about N / (4 M) of the work.
        let a = self.p - k * hp;
        let aht = a * h.transpose();
        self.p = a - aht * k.transpose() + k * r * k.transpose();
        self.p = (self.p + self.p.transpose()) * 0.5;
        self.feedback(&dx);
        Ok(())
    }

    /// Closed-loop correction of the nominal state; the error state is zero afterwards.
    fn feedback(&mut self, dx: &SVector<f64, N>) {
        self.yaw_corrections_rad += dx[ATT.start + 2];
        apply_correction::<N>(
            &mut self.nav,
            &mut self.gyro_bias,
            &mut self.accel_bias,
            &mut self.gyro_scale,
            &mut self.accel_scale,
            &mut self.cal,
            dx,
        );
    }

    /// Record the forward pass for the smoother (snapshots every `grid_s` and at every update).
    pub fn record(&mut self, grid_s: f64) {
        let mut r = Box::new(crate::smoother::Recorder::new(grid_s));
        r.close(self);
        self.recorder = Some(r);
    }

    /// The state was just set rather than propagated (a reset, a realignment): the smoother
    /// ends its current piece here and starts a new one at this epoch (see
    /// [`crate::smoother`]). Call it after changing `nav`, the biases or `p`, at `t_s`
    /// of the new state. A no-op when not recording.
    pub fn mark_discontinuity(&mut self) {
        if let Some(mut r) = self.recorder.take() {
            r.restart(self);
            self.recorder = Some(r);
        }
    }

    /// The recorded snapshots, the current epoch closed last.
    pub fn take_recording(&mut self) -> Vec<crate::smoother::Snapshot<N>> {
        let Some(mut r) = self.recorder.take() else {
            return Vec::new();
        };
        r.close(self);
        r.snapshots
    }

    /// Standard deviations of one 3-state block.
    pub fn std3(&self, r: std::ops::Range<usize>) -> Vector3<f64> {
        Vector3::new(
            self.p[(r.start, r.start)].max(0.0).sqrt(),
            self.p[(r.start + 1, r.start + 1)].max(0.0).sqrt(),
            self.p[(r.start + 2, r.start + 2)].max(0.0).sqrt(),
        )
    }

    /// Whether the state, the biases and the covariance diagonal are finite and the diagonal
    /// non-negative (a NaN anywhere in P reaches the diagonal within a few steps).
    #[inline(always)]
    pub fn is_healthy(&self) -> bool {
        // A non-finite covariance entry reaches the diagonal within a few steps (every
        // off-diagonal block is coupled to a diagonal one through the velocity and attitude
        // rows of Phi, and any update spreads it at once), so the diagonal stands for the
        // whole matrix: N checks per sample instead of N^2.
        // Branch-free, one add per value: a sum is finite exactly when every term is (short
        // of an overflow, which only terms beyond 1e306 reach: unhealthy anyway), and the
        // diagonal's sign is its minimum's (a NaN, which the minimum passes over, is in the
        // sum). This runs for every sample.
        let (n, c) = (&self.nav, &self.cal);
        let mut sum = n.lat_rad
            + n.lon_rad
            + n.height_m
            + n.v_n.sum()
            + n.q_nb.coords.sum()
            + self.gyro_bias.sum()
            + self.accel_bias.sum()
            + self.gyro_scale.sum()
            + self.accel_scale.sum()
            + c.lever_arm_b.sum()
            + c.time_offset_s
            + c.odo_scale
            + c.baro_offset_m
            + c.mag_heading_rad;
        let mut min = f64::INFINITY;
        for i in 0..N {
            let d = self.p[(i, i)];
            sum += d;
            min = if d < min { d } else { min };
        }
        // The calibration states are constants, uncoupled in Phi: a non-finite entry in
        // their columns would stay off the diagonal, so those columns are checked whole.
        if has_cal(N) {
            for c in N - CAL_LEN..N {
                sum += self.p.column(c).sum();
            }
        }
        sum.is_finite() && min >= 0.0
    }
}

/// Apply an error-state correction to a nominal state: position and velocity errors are
/// subtracted, attitude rotated by `exp(phi)` on the navigation side, sensor errors added.
pub fn apply_correction<const N: usize>(
    nav: &mut NavState,
    gyro_bias: &mut Vector3<f64>,
    accel_bias: &mut Vector3<f64>,
    gyro_scale: &mut Vector3<f64>,
    accel_scale: &mut Vector3<f64>,
    cal: &mut Calibration,
    dx: &SVector<f64, N>,
) {
    let v3 =
        |r: std::ops::Range<usize>| Vector3::new(dx[r.start], dx[r.start + 1], dx[r.start + 2]);
    let dr = v3(POS);
    let (rm, rn) = wgs84::radii(nav.lat_rad);
    let h = nav.height_m;
    nav.lat_rad -= dr.x / (rm + h);
    nav.lon_rad -= dr.y / ((rn + h) * nav.lat_rad.cos());
    nav.height_m += dr.z;
    nav.v_n -= v3(VEL);
    nav.q_nb = rotation::quat_exp(&v3(ATT)) * nav.q_nb;
    *gyro_bias += v3(BG);
    *accel_bias += v3(BA);
    if has_scale(N) {
        *gyro_scale += v3(SG);
        *accel_scale += v3(SA);
    }
    if has_cal(N) {
        cal.lever_arm_b += v3(layout::lever_arm(N));
        cal.time_offset_s += dx[layout::time_offset(N)];
        cal.odo_scale += dx[layout::odo_scale(N)];
        cal.baro_offset_m += dx[layout::baro_offset(N)];
        cal.mag_heading_rad += dx[layout::mag_heading(N)];
    }
}

/// [`Eskf::predict`] as a job for [`cpu::dispatch`] (`check`: then [`Eskf::is_healthy`]).
struct Predict<'a, const N: usize> {
    f: &'a mut Eskf<N>,
    s: &'a ImuSample,
    check: bool,
}

impl<const N: usize> Job for Predict<'_, N> {
    type Output = bool;
    #[inline(always)]
    fn run<I: Isa>(self, isa: I) -> bool {
        self.f.predict_on(isa, self.s);
        !self.check || self.f.is_healthy()
    }
}

/// [`Eskf::apply`] as a job for [`cpu::dispatch`].
struct Apply<'a, const N: usize, const M: usize> {
    f: &'a mut Eskf<N>,
    inn: &'a Innovation<M>,
    h: &'a SMatrix<f64, M, N>,
    r: &'a SMatrix<f64, M, M>,
}

impl<const N: usize, const M: usize> Job for Apply<'_, N, M> {
    type Output = Result<(), FilterError>;
    #[inline(always)]
    fn run<I: Isa>(self, _: I) -> Self::Output {
        self.f.apply_holding(self.inn, self.h, self.r, 0..0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Drift;
    use nalgebra::{Matrix3, SMatrix, Vector3};

    fn filter<const N: usize>() -> Eskf<N> {
        let gm = |std: f64| Drift::GaussMarkov { std, tau_s: 3600.0 };
        let scale = N > layout::CORE;
        let imu = ImuNoise {
            gyro_arw: 1e-4,
            accel_vrw: 1e-3,
            gyro_bias: gm(1e-5),
            accel_bias: gm(1e-3),
            gyro_bias_initial_std: None,
            accel_bias_initial_std: None,
            gyro_scale: scale.then(|| gm(1e-4)),
            accel_scale: scale.then(|| gm(1e-4)),
        };
        let init = Initial {
            nav: NavState {
                lat_rad: 0.7,
                lon_rad: 0.2,
                height_m: 100.0,
                v_n: Vector3::new(3.0, -1.0, 0.1),
                q_nb: rotation::quat_from_euler(0.02, -0.01, 1.0),
            },
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
            gyro_scale: Vector3::zeros(),
            accel_scale: Vector3::zeros(),
            pos_std_m: Vector3::repeat(1.0),
            vel_std_mps: Vector3::repeat(0.1),
            att_std_rad: Vector3::repeat(0.01),
            gyro_bias_std: None,
            accel_bias_std: None,
            gyro_scale_std: None,
            accel_scale_std: None,
        };
        let mut f = Eskf::<N>::new(&init, &imu, 0.0).expect("filter");
        // A fully coupled, well-conditioned covariance.
        let a = SMatrix::<f64, N, N>::from_fn(|r, c| ((r * 7 + c * 3) % 11) as f64 * 0.01);
        f.p = a * a.transpose() + SMatrix::<f64, N, N>::identity() * 0.1;
        f
    }

    /// The rank-M evaluation of the Joseph form equals the textbook dense one.
    fn joseph_matches_dense<const N: usize>() {
        let mut f = filter::<N>();
        let p0 = f.p;
        let h = SMatrix::<f64, 3, N>::from_fn(|r, c| {
            if c == r {
                1.0
            } else {
                ((r + 2 * c) % 5) as f64 * 0.1 - 0.2
            }
        });
        let r = Matrix3::from_diagonal(&Vector3::new(0.04, 0.09, 0.01));
        let inn = f
            .innovation(Vector3::new(0.3, -0.2, 0.1), &h, &r)
            .expect("innovation");
        let k = p0 * h.transpose() * inn.s.try_inverse().expect("S invertible");
        let ikh = SMatrix::<f64, N, N>::identity() - k * h;
        let dense = ikh * p0 * ikh.transpose() + k * r * k.transpose();
        f.apply(&inn, &h, &r).expect("apply");
        let err = (f.p - dense).amax() / dense.amax();
        assert!(err < 1e-12, "relative difference {err:e}");
        assert_eq!(f.p, f.p.transpose());
    }

    #[test]
    fn joseph_update_matches_the_dense_form_15() {
        joseph_matches_dense::<15>();
    }

    #[test]
    fn joseph_update_matches_the_dense_form_21() {
        joseph_matches_dense::<21>();
    }
}
