//! The navigator drives the filter from a time-ordered stream of samples: it predicts on IMU
//! intervals, splits an interval at each GNSS epoch so the update lands at its exact time, and
//! emits solution rows at IMU rate or at exact output epochs.

use crate::aiding::{AidingStatus, Rejection};
use crate::chi2::chi2_quantile;
use crate::eskf::{Eskf, FilterError};
use crate::gnss;
use crate::layout::{ATT, POS, VEL};
use crate::params::{GnssParams, ImuNoise, Initial};
use nalgebra::Vector3;
use navfuse_core::{GnssSample, ImuSample, NavState};
use std::collections::VecDeque;

/// One output row of the solution.
#[derive(Clone, Copy, Debug)]
pub struct SolutionRow {
    pub t_s: f64,
    pub nav: NavState,
    pub accel_bias: Vector3<f64>,
    pub gyro_bias: Vector3<f64>,
    pub gyro_scale: Vector3<f64>,
    pub accel_scale: Vector3<f64>,
    pub pos_std_m: Vector3<f64>,
    pub vel_std_mps: Vector3<f64>,
    /// Attitude-error std about N, E, D (rad): roll/pitch/yaw std for small tilts.
    pub att_std_rad: Vector3<f64>,
    pub gnss_pos_test_ratio: f64,
    pub gnss_vel_test_ratio: f64,
}

/// Counters reported in the closing summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub imu_samples: u64,
    pub imu_nonfinite: u64,
    pub imu_out_of_order: u64,
    pub imu_gaps: u64,
    pub gnss_epochs: u64,
    pub gnss_pos_used: u64,
    pub gnss_pos_rejected: u64,
    pub gnss_vel_used: u64,
    pub gnss_vel_rejected: u64,
    pub gnss_bad: u64,
    pub gnss_stale: u64,
    pub numerical_rejections: u64,
}

/// Output schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OutputRate {
    /// A row after every IMU sample.
    Imu,
    /// Rows at exact multiples of `1 / hz` seconds.
    Hz(f64),
}

/// A GNSS epoch older than this when the IMU reaches it is dropped as stale (s).
const MAX_GNSS_AGE_S: f64 = 1.0;
/// A gap in the IMU stream longer than this many nominal periods is coasted and counted.
const GAP_PERIODS: f64 = 2.5;
/// Gaps longer than this are not coasted: the strapdown restarts at the new sample (s).
const MAX_COAST_S: f64 = 10.0;

/// Generic over the error-state size `N` (15 or 21).
pub struct Navigator<const N: usize> {
    pub eskf: Eskf<N>,
    gnss: GnssParams,
    gate3: f64,
    pending: VecDeque<GnssSample>,
    rate: OutputRate,
    next_out_t: f64,
    started: bool,
    nominal_dt: f64,
    pub stats: Stats,
    last_pos_ratio: f64,
    last_vel_ratio: f64,
}

impl<const N: usize> Navigator<N> {
    /// `init` applies at the time of the first IMU sample pushed.
    pub fn new(
        init: &Initial,
        imu: &ImuNoise,
        gnss: GnssParams,
        rate: OutputRate,
    ) -> Result<Self, FilterError> {
        Ok(Navigator {
            eskf: Eskf::new(init, imu, f64::NAN)?,
            gate3: chi2_quantile(gnss.gate_probability, 3),
            gnss,
            pending: VecDeque::new(),
            rate,
            next_out_t: f64::NAN,
            started: false,
            nominal_dt: f64::NAN,
            stats: Stats::default(),
            last_pos_ratio: f64::NAN,
            last_vel_ratio: f64::NAN,
        })
    }

    /// Queue a GNSS epoch; it is applied when the IMU reaches its time.
    pub fn push_gnss(&mut self, g: GnssSample) {
        self.stats.gnss_epochs += 1;
        if !g.is_finite() || g.lat_rad.abs() > std::f64::consts::FRAC_PI_2 {
            self.stats.gnss_bad += 1;
            return;
        }
        if let Some(last) = self.pending.back() {
            if g.t_s <= last.t_s {
                self.stats.gnss_bad += 1;
                return;
            }
        }
        self.pending.push_back(g);
    }

    /// Process one IMU sample; `emit` receives every solution row it produces.
    pub fn push_imu(&mut self, s: ImuSample, emit: &mut impl FnMut(&SolutionRow)) {
        if !s.is_finite() {
            self.stats.imu_nonfinite += 1;
            return;
        }
        if !self.started {
            self.start(s.t_s, s.dt_s);
            emit_if_due(self, s.t_s, emit);
            return;
        }
        let t_prev = self.eskf.t_s;
        if s.t_s <= t_prev {
            self.stats.imu_out_of_order += 1;
            return;
        }
        self.stats.imu_samples += 1;
        let span = s.t_s - t_prev;
        let mut s = s;
        if span > GAP_PERIODS * self.nominal_dt.max(s.dt_s) {
            self.stats.imu_gaps += 1;
            let hole = span - s.dt_s;
            if hole > MAX_COAST_S || hole <= 0.0 {
                self.eskf.restart_strapdown();
                self.eskf.t_s = s.t_s - s.dt_s;
                self.drop_stale();
            } else {
                self.coast(s.t_s - s.dt_s, emit);
            }
        } else {
            // Increments are defined over (t_prev, t]: trust the timestamps over a stored dt.
            s.dt_s = span;
            self.nominal_dt = 0.99 * self.nominal_dt + 0.01 * span;
        }
        self.advance(s, emit);
    }

    fn start(&mut self, t: f64, dt: f64) {
        self.started = true;
        self.eskf.t_s = t;
        self.nominal_dt = dt;
        self.next_out_t = match self.rate {
            OutputRate::Imu => f64::NAN,
            OutputRate::Hz(hz) => (t * hz).ceil() / hz,
        };
        self.drop_stale();
    }

    /// Hold the last corrected rates over a hole in the IMU stream, in nominal steps.
    fn coast(&mut self, until: f64, emit: &mut impl FnMut(&SolutionRow)) {
        let (omega, f) = (self.eskf.omega_ib_b, self.eskf.f_b);
        let dt = self.nominal_dt;
        // Raw increments that correct back to the held rates.
        let one = Vector3::repeat(1.0);
        let raw_w = omega.component_mul(&(one + self.eskf.gyro_scale)) + self.eskf.gyro_bias;
        let raw_f = f.component_mul(&(one + self.eskf.accel_scale)) + self.eskf.accel_bias;
        while self.eskf.t_s + 1e-9 < until {
            let t = (self.eskf.t_s + dt).min(until);
            let h = t - self.eskf.t_s;
            self.advance(ImuSample::from_rates(t, h, raw_w, raw_f), emit);
        }
    }

    /// Predict over `s`, splitting at GNSS epochs inside it, emitting rows on schedule.
    fn advance(&mut self, mut s: ImuSample, emit: &mut impl FnMut(&SolutionRow)) {
        loop {
            let t0 = s.t_s - s.dt_s;
            match self.pending.front().copied() {
                Some(g) if g.t_s <= s.t_s => {
                    self.pending.pop_front();
                    if g.t_s > t0 + 1e-9 && g.t_s < s.t_s - 1e-9 {
                        let (a, b) = s.split_at(g.t_s);
                        self.predict_piece(&a, emit);
                        self.update_gnss(&g);
                        emit_if_due(self, a.t_s, emit);
                        s = b;
                        continue;
                    }
                    if g.t_s >= s.t_s - 1e-9 {
                        self.predict_piece(&s, emit);
                        self.update_gnss(&g);
                        emit_if_due(self, s.t_s, emit);
                        return;
                    }
                    // Older than this interval: the update is late.
                    if t0 - g.t_s > MAX_GNSS_AGE_S {
                        self.stats.gnss_stale += 1;
                    } else {
                        self.update_gnss(&g);
                    }
                    continue;
                }
                _ => {
                    self.predict_piece(&s, emit);
                    emit_if_due(self, s.t_s, emit);
                    return;
                }
            }
        }
    }

    fn predict_piece(&mut self, s: &ImuSample, emit: &mut impl FnMut(&SolutionRow)) {
        if let OutputRate::Hz(hz) = self.rate {
            // Rows strictly inside the interval: the nominal state advanced to the epoch.
            while self.next_out_t < s.t_s - 1e-9 {
                let (part, _) = s.split_at(self.next_out_t);
                let nav = self.eskf.peek(&part);
                let row = self.row(self.next_out_t, nav);
                emit(&row);
                self.next_out_t = ((self.next_out_t * hz).round() + 1.0) / hz;
            }
        }
        self.eskf.predict(s);
        if !self.eskf.is_healthy() {
            // Never let NaN reach the output: fall back to the last finite covariance diagonal.
            self.stats.numerical_rejections += 1;
        }
    }

    fn update_gnss(&mut self, g: &GnssSample) {
        let pos = gnss::update_position(&mut self.eskf, g, &self.gnss, self.gate3);
        self.count_pos(&pos);
        if self.gnss.use_velocity {
            if let Some(vel) = gnss::update_velocity(&mut self.eskf, g, &self.gnss, self.gate3) {
                self.last_vel_ratio = vel.test_ratio;
                match vel.rejected {
                    None => self.stats.gnss_vel_used += 1,
                    Some(Rejection::Numerical) => {
                        self.stats.gnss_vel_rejected += 1;
                        self.stats.numerical_rejections += 1;
                    }
                    Some(_) => self.stats.gnss_vel_rejected += 1,
                }
            }
        }
    }

    fn count_pos(&mut self, pos: &AidingStatus<3>) {
        self.last_pos_ratio = pos.test_ratio;
        match pos.rejected {
            None => self.stats.gnss_pos_used += 1,
            Some(Rejection::Numerical) => {
                self.stats.gnss_pos_rejected += 1;
                self.stats.numerical_rejections += 1;
            }
            Some(_) => self.stats.gnss_pos_rejected += 1,
        }
    }

    /// Drop queued GNSS epochs that are already too old for the current time.
    fn drop_stale(&mut self) {
        while let Some(g) = self.pending.front() {
            if self.eskf.t_s - g.t_s > MAX_GNSS_AGE_S {
                self.pending.pop_front();
                self.stats.gnss_stale += 1;
            } else {
                break;
            }
        }
    }

    fn row(&self, t_s: f64, nav: NavState) -> SolutionRow {
        let f = &self.eskf;
        SolutionRow {
            t_s,
            nav,
            accel_bias: f.accel_bias,
            gyro_bias: f.gyro_bias,
            gyro_scale: f.gyro_scale,
            accel_scale: f.accel_scale,
            pos_std_m: f.std3(POS),
            vel_std_mps: f.std3(VEL),
            att_std_rad: f.std3(ATT),
            gnss_pos_test_ratio: self.last_pos_ratio,
            gnss_vel_test_ratio: self.last_vel_ratio,
        }
    }

    /// The current solution row.
    pub fn current(&self) -> SolutionRow {
        self.row(self.eskf.t_s, self.eskf.nav)
    }
}

/// Emit the row at `t` if the schedule wants one there.
fn emit_if_due<const N: usize>(
    nav: &mut Navigator<N>,
    t: f64,
    emit: &mut impl FnMut(&SolutionRow),
) {
    match nav.rate {
        OutputRate::Imu => {
            let row = nav.current();
            emit(&row);
        }
        OutputRate::Hz(hz) => {
            if (nav.next_out_t - t).abs() <= 1e-9 {
                let row = nav.current();
                emit(&row);
                nav.next_out_t = ((nav.next_out_t * hz).round() + 1.0) / hz;
            }
        }
    }
}
