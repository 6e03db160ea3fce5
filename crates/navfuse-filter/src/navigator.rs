//! The navigator drives one filter from a time-ordered stream of samples: it predicts on IMU
//! intervals, splits an interval at each GNSS epoch so the update lands at its exact time of
//! validity, applies zero-velocity updates when stationary, checks and gates every
//! measurement, handles time faults, and emits solution rows at IMU rate or at exact epochs.
//!
//! Receiver latency is handled with a delayed horizon: IMU samples wait `delay_s` in a small
//! queue before they reach the filter, so a fix stamped `t` (valid at `t - delay_s`) is
//! always in the filter's future when it arrives.

use crate::aiding::{AidingStatus, InnovationRecord, Rejection, Source};
use crate::chi2::chi2_quantile;
use crate::cpu::{Isa, Job};
use crate::eskf::{Calibration, Eskf, FilterError};
use crate::gnss;
use crate::layout::{ATT, BA, BG, POS, VEL};
use crate::params::{Initial, NavigatorParams};
use crate::zupt::{self, RestModel, StillDetector};
use nalgebra::Vector3;
use navfuse_core::{wgs84, GnssSample, ImuSample, NavState, OdoSample};
use std::collections::VecDeque;

/// What the solution can be trusted for, per row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The initial attitude is still being determined.
    Aligning,
    /// GNSS disagreed with the attitude: aligning again, the output still inertial-aided.
    Realigning,
    /// Aided and healthy.
    Nominal,
    /// No accepted GNSS for a while: inertial only.
    DeadReckoning,
    /// Aided, but something limits it (saturated IMU, poor heading, low IMU rate).
    Degraded,
}

impl Status {
    /// Every status, in declaration order.
    pub const ALL: [Status; 5] = [
        Status::Aligning,
        Status::Realigning,
        Status::Nominal,
        Status::DeadReckoning,
        Status::Degraded,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Aligning => "aligning",
            Status::Realigning => "realigning",
            Status::Nominal => "nominal",
            Status::DeadReckoning => "dead_reckoning",
            Status::Degraded => "degraded",
        }
    }
}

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
    pub accel_bias_std: Vector3<f64>,
    pub gyro_bias_std: Vector3<f64>,
    /// Body angular rate relative to the navigation frame (rad/s, body FRD): the corrected
    /// gyro of the last sample less the Earth and transport rates.
    pub rate_b_radps: Vector3<f64>,
    /// Calibration values (estimated or configured) and their std (zero when not estimated).
    pub cal: Calibration,
    pub cal_std: Calibration,
    pub gnss_pos_test_ratio: f64,
    pub gnss_vel_test_ratio: f64,
    pub status: Status,
}

/// Counters reported in the closing summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub imu_samples: u64,
    pub imu_nonfinite: u64,
    pub imu_duplicates: u64,
    pub imu_backwards: u64,
    pub imu_gaps: u64,
    pub imu_saturated: u64,
    pub gnss_epochs: u64,
    pub gnss_pos_used: u64,
    pub gnss_pos_rejected: u64,
    pub gnss_vel_used: u64,
    pub gnss_vel_rejected: u64,
    pub gnss_bad: u64,
    pub gnss_quality: u64,
    pub gnss_stale: u64,
    pub gnss_resets: u64,
    pub zupt_used: u64,
    pub zupt_rejected: u64,
    pub zaru_used: u64,
    pub zaru_rejected: u64,
    pub numerical_rejections: u64,
    pub covariance_resets: u64,
    pub mag_used: u64,
    pub mag_rejected: u64,
    pub nhc_used: u64,
    pub nhc_rejected: u64,
    pub odo_used: u64,
    pub odo_rejected: u64,
    pub baro_used: u64,
    pub baro_rejected: u64,
    /// Dual-antenna heading: used, rejected by the gate (or numerically), and flagged
    /// unusable by the receiver or malformed (never reaching the gate).
    pub heading_used: u64,
    pub heading_rejected: u64,
    pub heading_invalid: u64,
}

impl Stats {
    /// Counter-wise sum (for totals over segments).
    pub fn merged(&self, o: &Stats) -> Stats {
        Stats {
            imu_samples: self.imu_samples + o.imu_samples,
            imu_nonfinite: self.imu_nonfinite + o.imu_nonfinite,
            imu_duplicates: self.imu_duplicates + o.imu_duplicates,
            imu_backwards: self.imu_backwards + o.imu_backwards,
            imu_gaps: self.imu_gaps + o.imu_gaps,
            imu_saturated: self.imu_saturated + o.imu_saturated,
            gnss_epochs: self.gnss_epochs + o.gnss_epochs,
            gnss_pos_used: self.gnss_pos_used + o.gnss_pos_used,
            gnss_pos_rejected: self.gnss_pos_rejected + o.gnss_pos_rejected,
            gnss_vel_used: self.gnss_vel_used + o.gnss_vel_used,
            gnss_vel_rejected: self.gnss_vel_rejected + o.gnss_vel_rejected,
            gnss_bad: self.gnss_bad + o.gnss_bad,
            gnss_quality: self.gnss_quality + o.gnss_quality,
            gnss_stale: self.gnss_stale + o.gnss_stale,
            gnss_resets: self.gnss_resets + o.gnss_resets,
            zupt_used: self.zupt_used + o.zupt_used,
            zupt_rejected: self.zupt_rejected + o.zupt_rejected,
            zaru_used: self.zaru_used + o.zaru_used,
            zaru_rejected: self.zaru_rejected + o.zaru_rejected,
            numerical_rejections: self.numerical_rejections + o.numerical_rejections,
            covariance_resets: self.covariance_resets + o.covariance_resets,
            mag_used: self.mag_used + o.mag_used,
            mag_rejected: self.mag_rejected + o.mag_rejected,
            nhc_used: self.nhc_used + o.nhc_used,
            nhc_rejected: self.nhc_rejected + o.nhc_rejected,
            odo_used: self.odo_used + o.odo_used,
            odo_rejected: self.odo_rejected + o.odo_rejected,
            baro_used: self.baro_used + o.baro_used,
            baro_rejected: self.baro_rejected + o.baro_rejected,
            heading_used: self.heading_used + o.heading_used,
            heading_rejected: self.heading_rejected + o.heading_rejected,
            heading_invalid: self.heading_invalid + o.heading_invalid,
        }
    }
}

/// A fault or notable event, with its time, for the summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    pub t_s: f64,
    pub what: String,
}

/// Output schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OutputRate {
    /// A row after every IMU sample.
    Imu,
    /// Rows at exact multiples of `1 / hz` seconds.
    Hz(f64),
}

/// Vertical velocity std after a reset to a GNSS fix without vertical velocity (m/s).
const RESET_VERTICAL_SPEED_STD_MPS: f64 = 2.0;
/// A GNSS epoch older than this when the IMU reaches it is dropped as stale (s).
const MAX_GNSS_AGE_S: f64 = 1.0;
/// A gap in the IMU stream longer than this many nominal periods is coasted and counted.
const GAP_PERIODS: f64 = 2.5;
/// Gaps longer than this are not coasted: the strapdown restarts at the new sample (s).
const MAX_COAST_S: f64 = 10.0;
/// Events kept verbatim (the counters keep counting past this).
const MAX_EVENTS: usize = 200;
/// Heading std above which an aided solution is reported degraded (rad).
const DEGRADED_YAW_STD: f64 = 5.0 * navfuse_core::units::DEG;

/// Odometer samples waiting for the filter to reach their time; beyond this many the oldest
/// go (a stream without IMU must not grow memory).
const MAX_PENDING_ODO: usize = 256;

/// The calibration values a run starts from: the configured lever arm and odometer scale,
/// no time offset beyond the configured delay.
fn nominal_calibration(p: &NavigatorParams) -> Calibration {
    Calibration {
        lever_arm_b: p.gnss.lever_arm_b,
        time_offset_s: 0.0,
        odo_scale: p.odo.scale,
        ..Calibration::default()
    }
}

/// Chi-square NIS thresholds of each source, from its gate probability and dimension.
#[derive(Clone, Copy, Debug)]
struct Gates {
    /// GNSS position and full (3-D) velocity.
    gnss: f64,
    /// GNSS horizontal-only velocity (2 dof).
    gnss_horizontal: f64,
    zupt: f64,
    /// Without a GNSS speed, the filter's speed passes as still up to this many of its
    /// per-axis velocity std (beyond `max_speed_mps`): the 3-D error norm of a consistent
    /// filter at rest stays inside with the detector's probability.
    still_speed_sigmas: f64,
    nhc: f64,
    odo: f64,
    mag: f64,
    baro: f64,
    heading: f64,
}

impl Gates {
    fn new(p: &NavigatorParams) -> Self {
        Gates {
            gnss: chi2_quantile(p.gnss.gate_probability, 3),
            gnss_horizontal: chi2_quantile(p.gnss.gate_probability, 2),
            zupt: chi2_quantile(p.zupt.gate_probability, 3),
            still_speed_sigmas: chi2_quantile(zupt::DETECT_PROBABILITY, 3).sqrt(),
            nhc: chi2_quantile(p.nhc.gate_probability, 2),
            odo: chi2_quantile(p.odo.gate_probability, 1),
            mag: chi2_quantile(p.mag.gate_probability, 1),
            baro: chi2_quantile(p.baro.gate_probability, 1),
            heading: chi2_quantile(p.heading.gate_probability, 1),
        }
    }
}

/// Generic over the error-state size `N` (see [`crate::layout`]).
pub struct Navigator<const N: usize> {
    pub eskf: Eskf<N>,
    params: NavigatorParams,
    init: Initial,
    gates: Gates,
    delayed: VecDeque<ImuSample>,
    pending: VecDeque<GnssSample>,
    pending_odo: VecDeque<OdoSample>,
    last_odo_t: f64,
    last_baro_t: f64,
    baro_ready: bool,
    rate: OutputRate,
    next_out_t: f64,
    started: bool,
    nominal_dt: f64,
    last_t: f64,
    out_of_order: bool,
    still: StillDetector,
    last_zupt_t: f64,
    last_zaru_t: f64,
    last_mag_t: f64,
    last_nhc_t: f64,
    /// Time, ground speed and its std of the latest GNSS epoch.
    gnss_speed: Option<(f64, f64, f64)>,
    /// Whether `gnss_speed` comes from a measured velocity (else from successive fixes).
    gnss_measured_speed: bool,
    last_gnss: Option<GnssSample>,
    last_pos_accept_t: f64,
    saturated_until: f64,
    last_good: Option<(f64, NavState)>,
    /// Rows before this time report `aligning` (set by the alignment stage).
    pub aligned_at: f64,
    /// Gate and reset measurements (off inside a yaw-hypothesis bank, where every member must
    /// see every measurement for its likelihood).
    pub gating: bool,
    /// Rows report `realigning` (set by the alignment stage while it aligns again).
    pub realigning: bool,
    /// Sum of GNSS innovation log-likelihoods (yaw-hypothesis weights).
    pub log_likelihood: f64,
    /// Record the forward pass for the smoother, with snapshots this far apart (s).
    smooth_grid_s: Option<f64>,
    pub stats: Stats,
    pub events: Vec<Event>,
    last_pos_ratio: f64,
    last_vel_ratio: f64,
    /// Every aiding update since the run started, when `record_innovations` is set.
    innovations: Vec<InnovationRecord>,
}

impl<const N: usize> Navigator<N> {
    /// `init` applies at the time of the first IMU sample pushed.
    pub fn new(
        init: &Initial,
        params: &NavigatorParams,
        rate: OutputRate,
    ) -> Result<Self, FilterError> {
        Ok(Navigator {
            eskf: Eskf::new(init, &params.imu, f64::NAN)?
                .with_calibration(nominal_calibration(params), &params.cal)?,
            gates: Gates::new(params),
            params: *params,
            init: *init,
            delayed: VecDeque::new(),
            pending: VecDeque::new(),
            pending_odo: VecDeque::new(),
            last_odo_t: f64::NEG_INFINITY,
            last_baro_t: f64::NEG_INFINITY,
            baro_ready: false,
            rate,
            next_out_t: f64::NAN,
            started: false,
            nominal_dt: f64::NAN,
            last_t: f64::NAN,
            out_of_order: false,
            still: StillDetector::new(params.zupt.window_s),
            last_zupt_t: f64::NEG_INFINITY,
            last_zaru_t: f64::NEG_INFINITY,
            last_mag_t: f64::NEG_INFINITY,
            last_nhc_t: f64::NEG_INFINITY,
            gnss_speed: None,
            gnss_measured_speed: false,
            last_gnss: None,
            last_pos_accept_t: f64::NAN,
            saturated_until: f64::NEG_INFINITY,
            last_good: None,
            aligned_at: f64::NEG_INFINITY,
            gating: true,
            realigning: false,
            log_likelihood: 0.0,
            smooth_grid_s: None,
            stats: Stats::default(),
            events: Vec::new(),
            last_pos_ratio: f64::NAN,
            last_vel_ratio: f64::NAN,
            innovations: Vec::new(),
        })
    }

    /// GNSS position checks so far (used and rejected) and the latest one's test ratio.
    pub fn position_checks(&self) -> (u64, f64) {
        (
            self.stats.gnss_pos_used + self.stats.gnss_pos_rejected,
            self.last_pos_ratio,
        )
    }

    /// The GNSS position gate (chi-square, 3 dof).
    pub fn gate3(&self) -> f64 {
        self.gates.gnss
    }

    /// The aiding updates recorded so far (empty unless `record_innovations` is set).
    pub fn innovations(&self) -> &[InnovationRecord] {
        &self.innovations
    }

    /// A source's gate, or none inside a yaw-hypothesis bank.
    #[inline]
    fn gate(&self, threshold: f64) -> f64 {
        if self.gating {
            threshold
        } else {
            f64::INFINITY
        }
    }

    /// Keep the record of one update (never for a yaw-hypothesis member: only the navigator
    /// that runs logs).
    #[inline]
    fn record<const M: usize>(&mut self, t_s: f64, source: Source, st: &AidingStatus<M>) {
        self.keep(InnovationRecord::new(t_s, source, st));
    }

    #[inline]
    fn keep(&mut self, record: InnovationRecord) {
        if self.params.record_innovations && self.gating {
            self.innovations.push(record);
        }
    }

    pub(crate) fn event(&mut self, t_s: f64, what: impl FnOnce() -> String) {
        if self.events.len() < MAX_EVENTS {
            self.events.push(Event { t_s, what: what() });
        }
    }

    /// Magnetometer sample: a heading update at the current state (rate-limited).
    pub fn push_mag(&mut self, m: navfuse_core::MagSample) {
        let p = self.params.mag;
        if !p.enabled
            || !self.started
            || !m.field_b_t.iter().all(|x| x.is_finite())
            || m.t_s - self.last_mag_t < p.interval_s
        {
            return;
        }
        self.last_mag_t = m.t_s;
        let gate = self.gate(self.gates.mag);
        if let Some(st) = crate::mag::update_heading(
            &mut self.eskf,
            &m.field_b_t,
            p.declination(),
            p.heading_std_rad,
            gate,
        ) {
            self.record(m.t_s, Source::Mag, &st);
            if st.accepted() {
                self.stats.mag_used += 1;
            } else {
                self.stats.mag_rejected += 1;
            }
        }
    }

    /// Barometer sample: a height update at the current state (rate-limited). The first one
    /// starts the offset state.
    pub fn push_baro(&mut self, b: navfuse_core::BaroSample) {
        let p = self.params.baro;
        if !p.enabled || !self.started {
            return;
        }
        let Some(alt) = crate::baro::altitude_m(&b) else {
            self.stats.baro_rejected += 1;
            return;
        };
        if !self.baro_ready {
            crate::baro::init_offset(&mut self.eskf, alt, p.std_m);
            self.baro_ready = true;
            self.last_baro_t = b.t_s;
            return;
        }
        if b.t_s - self.last_baro_t < p.interval_s {
            return;
        }
        self.last_baro_t = b.t_s;
        let gate = self.gate(self.gates.baro);
        let st = crate::baro::update_height(&mut self.eskf, alt, p.std_m, gate);
        self.record(b.t_s, Source::Baro, &st);
        if st.accepted() {
            self.stats.baro_used += 1;
        } else {
            self.stats.baro_rejected += 1;
        }
    }

    /// Queue a wheel-speed sample; it is applied when the filter reaches its time.
    pub fn push_odo(&mut self, o: OdoSample) {
        if !self.params.odo.enabled {
            return;
        }
        if !(o.t_s.is_finite() && o.speed_mps.is_finite()) {
            self.stats.odo_rejected += 1;
            return;
        }
        if self.pending_odo.len() >= MAX_PENDING_ODO {
            self.pending_odo.pop_front();
            self.stats.odo_rejected += 1;
        }
        self.pending_odo.push_back(o);
    }

    /// Queue a GNSS epoch; it is applied when the filter reaches its time of validity.
    pub fn push_gnss(&mut self, g: GnssSample) {
        self.stats.gnss_epochs += 1;
        if !g.is_finite() || g.lat_rad.abs() > std::f64::consts::FRAC_PI_2 {
            self.stats.gnss_bad += 1;
            return;
        }
        let q = &self.params.quality;
        let f = &g.fix;
        let poor = f.fix_type.is_some_and(|x| x < q.min_fix_type)
            || f.num_sats.is_some_and(|x| x < q.min_sats)
            || f.hdop.is_some_and(|x| x > q.max_hdop)
            || g.pos_std_m
                .is_some_and(|s| s.x.hypot(s.y) > q.max_pos_std_m || s.iter().any(|v| *v <= 0.0));
        if poor {
            self.stats.gnss_quality += 1;
            return;
        }
        let mut g = g;
        g.t_s -= self.params.gnss.delay_s;
        if let Some(last) = self.pending.back() {
            if g.t_s <= last.t_s {
                self.stats.gnss_bad += 1;
                return;
            }
        }
        if let Some((v, sd)) = g.measured_speed(&self.params.gnss.vel_std_mps) {
            // A measured velocity: its 3-D speed (a drone descending vertically is not at rest).
            // A ground speed alone cannot vouch for a stop (a drone climbing straight up has
            // none): the filter's own speed must agree, as for speeds from successive fixes.
            self.gnss_speed = Some((g.t_s, v, sd));
            self.gnss_measured_speed = g.vel_axes.measures(2);
        } else if let Some((v, sd)) =
            gnss::ground_speed(self.last_gnss.as_ref(), &g, &self.params.gnss)
        {
            self.gnss_speed = Some((g.t_s, v, sd));
            self.gnss_measured_speed = false;
        }
        self.last_gnss = Some(g);
        self.pending.push_back(g);
    }

    /// Process one IMU sample; `emit` receives every solution row it produces.
    pub fn push_imu(&mut self, s: ImuSample, emit: &mut impl FnMut(&SolutionRow)) {
        if !s.is_finite() {
            self.stats.imu_nonfinite += 1;
            return;
        }
        let delay = self.params.gnss.delay_s;
        if delay <= 0.0 {
            self.process_imu(s, emit);
            return;
        }
        self.delayed.push_back(s);
        while let Some(front) = self.delayed.front() {
            if front.t_s > s.t_s - delay {
                break;
            }
            let f = self.delayed.pop_front().expect("front exists");
            self.process_imu(f, emit);
        }
    }

    /// Drain the delayed horizon at the end of the stream.
    pub fn finish(&mut self, emit: &mut impl FnMut(&SolutionRow)) {
        while let Some(s) = self.delayed.pop_front() {
            self.process_imu(s, emit);
        }
    }

    /// The per-sample path (checks, still detector, prediction, constraint updates) in the
    /// build [`crate::cpu::dispatch`] chooses, the functions it calls on every sample inlined
    /// into it; the token goes down to the prediction and its kernel.
    fn process_imu(&mut self, s: ImuSample, emit: &mut impl FnMut(&SolutionRow)) {
        struct ProcessImu<'a, const N: usize, F> {
            nav: &'a mut Navigator<N>,
            s: ImuSample,
            emit: &'a mut F,
        }
        impl<const N: usize, F: FnMut(&SolutionRow)> Job for ProcessImu<'_, N, F> {
            type Output = ();
            #[inline(always)]
            fn run<I: Isa>(self, isa: I) {
                self.nav.process_imu_on(isa, self.s, self.emit);
            }
        }
        crate::cpu::dispatch(ProcessImu { nav: self, s, emit });
    }

    #[inline(always)]
    fn process_imu_on<I: Isa>(
        &mut self,
        isa: I,
        s: ImuSample,
        emit: &mut impl FnMut(&SolutionRow),
    ) {
        if !self.started {
            self.start(s.t_s, s.dt_s);
            self.emit_if_due(s.t_s, emit);
            return;
        }
        let t_prev = self.last_t;
        if s.t_s <= t_prev {
            // One warning per run of out-of-order samples, not one per sample.
            let first = !self.out_of_order;
            self.out_of_order = true;
            if s.t_s == t_prev {
                self.stats.imu_duplicates += 1;
                if first {
                    self.event(s.t_s, || {
                        format!(
                            "duplicate IMU timestamp {:.6} s: duplicates are skipped",
                            s.t_s
                        )
                    });
                }
            } else {
                self.stats.imu_backwards += 1;
                if first {
                    self.event(s.t_s, || {
                        format!("IMU time went back from {t_prev:.6} to {:.6} s: samples are skipped until time passes {t_prev:.6} s", s.t_s)
                    });
                }
            }
            return;
        }
        self.out_of_order = false;
        self.stats.imu_samples += 1;
        self.last_t = s.t_s;
        let span = s.t_s - t_prev;
        let mut s = s;
        if self.nominal_dt.is_nan() {
            self.nominal_dt = span;
        }
        if span > GAP_PERIODS * self.nominal_dt {
            self.stats.imu_gaps += 1;
            let hole = span - self.nominal_dt;
            s.dt_s = self.nominal_dt.min(span);
            if hole > MAX_COAST_S {
                self.event(t_prev, || format!("IMU gap of {span:.3} s after {t_prev:.6} s: too long to coast, strapdown restarted"));
                self.eskf.restart_strapdown();
                self.eskf.t_s = s.t_s - s.dt_s;
                self.eskf.mark_discontinuity();
                self.drop_stale();
            } else {
                self.event(t_prev, || {
                    format!("IMU gap of {span:.3} s after {t_prev:.6} s: coasted on the last rates")
                });
                self.coast(isa, s.t_s - s.dt_s, emit);
            }
            self.still.clear();
        } else {
            // Increments are defined over (t_prev, t]: trust the timestamps over a stored dt.
            s.dt_s = span;
            self.nominal_dt = 0.99 * self.nominal_dt + 0.01 * span;
        }
        let inv_dt = 1.0 / s.dt_s;
        let (f_raw, w_raw) = (s.dvel_b * inv_dt, s.dtheta_b * inv_dt);
        self.check_saturation(s.t_s, &w_raw, &f_raw);
        self.still.push(s.t_s, &f_raw, &w_raw);
        self.advance(isa, s, emit);
    }

    /// Raw rate `w` (rad/s) and specific force `a` (m/s^2) of the sample ending at `t`.
    #[inline(always)]
    fn check_saturation(&mut self, t: f64, w: &Vector3<f64>, a: &Vector3<f64>) {
        let f = &self.params.faults;
        let sat = f.gyro_range_radps.is_some_and(|r| w.amax() >= r)
            || f.accel_range_mps2.is_some_and(|r| a.amax() >= r);
        if sat {
            self.stats.imu_saturated += 1;
            if self.stats.imu_saturated == 1 {
                self.event(t, || {
                    format!("IMU at its range limit at {t:.3} s (saturation): solution degraded")
                });
            }
            self.saturated_until = t + 1.0;
        }
    }

    /// Record this run for [`Navigator::smoothed`], with snapshots `grid_s` apart.
    pub fn smooth(&mut self, grid_s: f64) {
        self.smooth_grid_s = Some(grid_s);
    }

    /// The state was set from outside the filter: smooth what came before and what follows as
    /// separate pieces. Call after setting the state, at its epoch. The navigator's own resets
    /// (to GNSS, after divergence, after a long IMU gap) call it; a realignment starts a new
    /// navigator, whose pieces `Engine::smoothed` keeps apart.
    pub fn mark_discontinuity(&mut self) {
        self.eskf.mark_discontinuity();
    }

    /// The smoothed corrections of the recorded run (empty when not recording), each piece
    /// on its own.
    pub fn smoothed(&mut self) -> Vec<crate::smoother::Smoothed<N>> {
        crate::smoother::rts(&self.eskf.take_recording())
    }

    fn start(&mut self, t: f64, dt: f64) {
        self.started = true;
        self.eskf.t_s = t;
        if let Some(g) = self.smooth_grid_s {
            self.eskf.record(g);
        }
        self.last_t = t;
        self.last_pos_accept_t = t;
        self.nominal_dt = if dt > 0.0 { dt } else { f64::NAN };
        self.next_out_t = match self.rate {
            OutputRate::Imu => f64::NAN,
            OutputRate::Hz(hz) => (t * hz).ceil() / hz,
        };
        self.drop_stale();
    }

    /// Hold the last corrected rates over a hole in the IMU stream, in nominal steps.
    fn coast<I: Isa>(&mut self, isa: I, until: f64, emit: &mut impl FnMut(&SolutionRow)) {
        let (omega, f) = (self.eskf.omega_ib_b, self.eskf.f_b);
        let dt = self.nominal_dt;
        // Raw rates that correct back to the held rates.
        let one = Vector3::repeat(1.0);
        let raw_w = omega.component_mul(&(one + self.eskf.gyro_scale)) + self.eskf.gyro_bias;
        let raw_f = f.component_mul(&(one + self.eskf.accel_scale)) + self.eskf.accel_bias;
        while self.eskf.t_s + 1e-9 < until {
            let t = (self.eskf.t_s + dt).min(until);
            let h = t - self.eskf.t_s;
            self.advance(isa, ImuSample::from_rates(t, h, raw_w, raw_f), emit);
        }
    }

    /// Predict over `s`, splitting at GNSS epochs inside it, emitting rows on schedule.
    #[inline(always)]
    fn advance<I: Isa>(&mut self, isa: I, mut s: ImuSample, emit: &mut impl FnMut(&SolutionRow)) {
        loop {
            let t0 = s.t_s - s.dt_s;
            match self.pending.front().copied() {
                Some(g) if g.t_s <= s.t_s => {
                    self.pending.pop_front();
                    if g.t_s > t0 + 1e-9 && g.t_s < s.t_s - 1e-9 {
                        let (a, b) = s.split_at(g.t_s);
                        self.predict_piece(isa, &a, emit);
                        self.update_gnss(&g);
                        self.emit_if_due(a.t_s, emit);
                        s = b;
                        continue;
                    }
                    if g.t_s >= s.t_s - 1e-9 {
                        self.predict_piece(isa, &s, emit);
                        self.update_gnss(&g);
                        self.after_predict(s.t_s);
                        self.emit_if_due(s.t_s, emit);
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
                    self.predict_piece(isa, &s, emit);
                    self.after_predict(s.t_s);
                    self.emit_if_due(s.t_s, emit);
                    return;
                }
            }
        }
    }

    fn predict_piece<I: Isa>(
        &mut self,
        isa: I,
        s: &ImuSample,
        emit: &mut impl FnMut(&SolutionRow),
    ) {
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
        if !self.eskf.predict_and_check_on(isa, s) {
            self.recover(s.t_s);
        }
    }

    /// Stationary and constraint updates after a full IMU interval.
    #[inline(always)]
    fn after_predict(&mut self, t: f64) {
        if !self.pending_odo.is_empty() {
            self.update_odo(t);
        }
        // Every sample comes through here: test the switches before copying any parameters.
        if self.params.nhc.enabled
            && t - self.last_nhc_t >= self.params.nhc.interval_s
            && self.eskf.nav.v_n.norm() > self.params.nhc.min_speed_mps
        {
            let c = self.params.nhc;
            self.last_nhc_t = t;
            let gate = self.gate(self.gates.nhc);
            let st = crate::nhc::update(
                &mut self.eskf,
                &c.q_vb,
                c.lateral_std_mps,
                c.vertical_std_mps,
                gate,
            );
            self.record(t, Source::Nhc, &st);
            if st.accepted() {
                self.stats.nhc_used += 1;
            } else {
                self.stats.nhc_rejected += 1;
            }
        }
        if self.params.zupt.enabled && t - self.last_zupt_t >= self.params.zupt.interval_s {
            self.update_stationary(t);
        }
    }

    /// Zero-velocity and zero-rate updates when the detector finds the window still: the
    /// velocity std grows with the motion the window cannot rule out, and both updates are
    /// gated against the filter's prediction (even inside a yaw bank: a false stop is no
    /// hypothesis to weigh).
    fn update_stationary(&mut self, t: f64) {
        let Some(still) = self.stationary(t) else {
            return;
        };
        let z = self.params.zupt;
        // The detector walks its window: run it once per interval whatever it finds.
        self.last_zupt_t = t;
        if !still.still() {
            return;
        }
        let std = z
            .vel_std_mps
            .hypot(still.residual_accel_mps2 * self.still.window_s());
        let v = zupt::update_zero_velocity(&mut self.eskf, std, self.gates.zupt);
        self.record(t, Source::Zupt, &v);
        if !v.accepted() {
            self.stats.zupt_rejected += 1;
            return;
        }
        self.stats.zupt_used += 1;
        // The zero-rate update uses the window mean, so windows must not overlap or the same
        // gyro noise is counted several times (an overconfident gyro bias).
        if t - self.last_zaru_t >= z.window_s {
            self.last_zaru_t = t;
            // Gyro noise of the window mean and the vehicle's own residual turning.
            let std = (self.params.imu.gyro_arw / z.window_s.sqrt()).hypot(z.rate_std_radps);
            let w =
                zupt::update_zero_rate(&mut self.eskf, &still.mean_rate_b, std, self.gates.zupt);
            self.record(t, Source::Zaru, &w);
            if w.accepted() {
                self.stats.zaru_used += 1;
            } else {
                self.stats.zaru_rejected += 1;
            }
        }
    }

    /// Wheel-speed samples up to `t`, at the current state (at most one IMU interval late),
    /// at most one per `interval_s`.
    fn update_odo(&mut self, t: f64) {
        let o = self.params.odo;
        while let Some(s) = self.pending_odo.front().copied() {
            if s.t_s > t + 1e-9 {
                break;
            }
            self.pending_odo.pop_front();
            if t - s.t_s > 0.5 || s.t_s - self.last_odo_t < o.interval_s {
                continue;
            }
            self.last_odo_t = s.t_s;
            let gate = self.gate(self.gates.odo);
            let st = crate::odo::update_speed(
                &mut self.eskf,
                &self.params.nhc.q_vb,
                &o.lever_arm_b,
                s.speed_mps,
                o.speed_std_mps,
                gate,
            );
            self.record(t, Source::Odo, &st);
            if st.accepted() {
                self.stats.odo_used += 1;
            } else {
                self.stats.odo_rejected += 1;
            }
        }
    }

    /// The detector's verdict on the window, when GNSS and filter speed are both small and
    /// the window passes the coarse limits (`None` otherwise: the detector did not run).
    fn stationary(&self, t: f64) -> Option<zupt::Stillness> {
        let z = &self.params.zupt;
        // A recent GNSS speed vouches for the stop. Without one (an outage, or data without
        // GNSS velocity) the IMU detector and the filter's own speed must both agree: a car
        // parked through an outage keeps its zero-velocity updates, a vehicle cruising at a
        // steady speed does not get them. The filter's speed is taken with its uncertainty:
        // deep in an outage a stopped car's velocity may be off by metres per second, and the
        // stop is what brings it back (the update's gate against the predicted velocity still
        // has the last word). The allowance is the 3-D velocity error's chi-square bound, not
        // two sigma: a velocity error norm of a consistent filter exceeds 2 sigma in 26 % of
        // stops (chi-square, 3 dof), and a missed stop deep in an outage costs metres.
        // A fresh measured GNSS velocity at rest is believed over the filter's own speed: a
        // filter that has drifted into a false motion (an IMU that did not feel a landing)
        // is exactly what the update must correct; the gate still guards it.
        let speed = self.eskf.nav.v_n.norm();
        let slow = match self.gnss_speed {
            Some((tg, v, sd)) if self.gnss_measured_speed && t - tg <= 0.5 => {
                v < z.max_speed_mps + 2.0 * sd
            }
            Some((tg, v, sd)) if t - tg <= 2.0 => {
                v < z.max_speed_mps + 2.0 * sd && speed < 2.0 * z.max_speed_mps
            }
            _ => {
                let p = &self.eskf.p;
                let (i, j, k) = (VEL.start, VEL.start + 1, VEL.start + 2);
                let vel_std = ((p[(i, i)] + p[(j, j)] + p[(k, k)]) / 3.0).max(0.0).sqrt();
                speed < z.max_speed_mps + self.gates.still_speed_sigmas * vel_std
            }
        };
        // The speeds first: they are cheaper than the window tests and rule out most samples
        // of a moving vehicle.
        if !(slow && self.still.full() && self.still.at_rest(z.accel_std_mps2, z.gyro_rate_radps)) {
            return None;
        }
        let model = RestModel::from_filter(&self.eskf, &self.params.imu, self.nominal_dt);
        self.still.stillness(&model)
    }

    /// Non-finite state or covariance: restore the last good state and a fresh covariance.
    fn recover(&mut self, t: f64) {
        self.stats.covariance_resets += 1;
        self.event(t, || {
            format!("filter diverged at {t:.3} s: state and covariance reset")
        });
        let nominal = if self.eskf.cal.is_finite() {
            self.eskf.cal
        } else {
            nominal_calibration(&self.params)
        };
        let fresh = Eskf::<N>::new(&self.init, &self.params.imu, t)
            .and_then(|f| f.with_calibration(nominal, &self.params.cal))
            .expect("state count and stds checked at construction");
        self.eskf.cal = nominal;
        if let Some((_, nav)) = self.last_good {
            self.eskf.nav = nav;
        } else {
            self.eskf.nav = self.init.nav;
        }
        if !self
            .eskf
            .gyro_bias
            .iter()
            .chain(self.eskf.accel_bias.iter())
            .all(|x| x.is_finite())
        {
            self.eskf.gyro_bias = self.init.gyro_bias;
            self.eskf.accel_bias = self.init.accel_bias;
        }
        if !self
            .eskf
            .gyro_scale
            .iter()
            .chain(self.eskf.accel_scale.iter())
            .all(|x| x.is_finite())
        {
            self.eskf.gyro_scale = self.init.gyro_scale;
            self.eskf.accel_scale = self.init.accel_scale;
        }
        self.eskf.p = fresh.p;
        self.eskf.restart_strapdown();
        self.eskf.mark_discontinuity();
    }

    fn update_gnss(&mut self, g: &GnssSample) {
        let t = g.t_s;
        let gate = self.gate(self.gates.gnss);
        let pos = gnss::update_position(&mut self.eskf, g, &self.params.gnss, gate);
        self.record(t, Source::GnssPos, &pos);
        self.log_likelihood += pos.log_likelihood().max(-1e6);
        self.count_pos(&pos);
        if pos.accepted() {
            self.last_pos_accept_t = t;
            self.last_good = Some((t, self.eskf.nav));
        } else if self.gating
            && !self.realigning
            && t - self.last_pos_accept_t > self.params.faults.reset_after_s
        {
            // (While realigning the attitude is known wrong: a new alignment, not a reset.)
            self.reset_to_gnss(g);
            return;
        }
        if self.params.gnss.use_velocity {
            let (gate3, gate2) = (gate, self.gate(self.gates.gnss_horizontal));
            let gate = |dof: usize| if dof == 2 { gate2 } else { gate3 };
            if let Some(vel) = gnss::update_velocity(&mut self.eskf, g, &self.params.gnss, gate) {
                self.keep(vel.record(t));
                self.log_likelihood += vel.log_likelihood().max(-1e6);
                self.last_vel_ratio = vel.test_ratio();
                match vel.rejected() {
                    None => self.stats.gnss_vel_used += 1,
                    Some(Rejection::Numerical) => {
                        self.stats.gnss_vel_rejected += 1;
                        self.stats.numerical_rejections += 1;
                    }
                    Some(_) => self.stats.gnss_vel_rejected += 1,
                }
            }
        }
        if let Some(h) = g.heading.filter(|_| self.params.heading.enabled) {
            self.update_heading(t, &h);
        }
    }

    /// Dual-antenna heading of a GNSS epoch, at the epoch's time of validity.
    fn update_heading(&mut self, t: f64, h: &navfuse_core::GnssHeading) {
        let gate = self.gate(self.gates.heading);
        let st = crate::heading::update(&mut self.eskf, h, &self.params.heading, gate);
        match st.rejected {
            None => self.stats.heading_used += 1,
            Some(Rejection::Excluded | Rejection::BadSample) => {
                // Never reached the gate: counted, not logged as an innovation.
                self.stats.heading_invalid += 1;
                return;
            }
            Some(Rejection::Numerical) => {
                self.stats.heading_rejected += 1;
                self.stats.numerical_rejections += 1;
            }
            Some(Rejection::Gate) => self.stats.heading_rejected += 1,
        }
        self.log_likelihood += st.log_likelihood().max(-1e6);
        self.record(t, Source::GnssHeading, &st);
    }

    /// Persistent rejection: trust the receiver again, as PX4 and ArduPilot do.
    fn reset_to_gnss(&mut self, g: &GnssSample) {
        self.stats.gnss_resets += 1;
        let since = self.last_pos_accept_t;
        self.event(g.t_s, || {
            format!(
                "GNSS rejected since {since:.3} s: position/velocity reset to GNSS at {:.3} s",
                g.t_s
            )
        });
        let f = &mut self.eskf;
        let lever_n = f.nav.c_nb() * f.cal.lever_arm_b;
        let (rm, rn) = wgs84::radii(g.lat_rad);
        f.nav.lat_rad = g.lat_rad - lever_n.x / (rm + g.height_m);
        f.nav.lon_rad = g.lon_rad - lever_n.y / ((rn + g.height_m) * g.lat_rad.cos());
        f.nav.height_m = g.height_m + lever_n.z;
        let pos_std = g.pos_std_m.unwrap_or(self.params.gnss.pos_std_m);
        let mut reset = |r: std::ops::Range<usize>, std: Vector3<f64>| {
            for (k, i) in r.enumerate() {
                for j in 0..N {
                    f.p[(i, j)] = 0.0;
                    f.p[(j, i)] = 0.0;
                }
                f.p[(i, i)] = std[k] * std[k];
            }
        };
        reset(POS, pos_std);
        if let Some(v) = g.vel_n_mps {
            let k = g.vel_axes.count();
            f.nav.v_n.rows_mut(0, k).copy_from(&v.rows(0, k));
            reset(
                VEL.start..VEL.start + k,
                g.vel_std_mps.unwrap_or(self.params.gnss.vel_std_mps),
            );
            if k < 3 {
                // A horizontal-only velocity does not measure the vertical, but the filter
                // that lost GNSS is the one whose vertical velocity diverged with the rest (a
                // telemetry-rate IMU integrates tens of m/s in seconds): zero, with the std
                // of a vehicle's vertical speed; the heights that follow correct it.
                f.nav.v_n.z = 0.0;
                reset(
                    VEL.start + 2..VEL.start + 3,
                    Vector3::repeat(RESET_VERTICAL_SPEED_STD_MPS),
                );
            }
        }
        f.restart_strapdown();
        f.mark_discontinuity();
        self.last_pos_accept_t = g.t_s;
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

    fn status(&self, t: f64) -> Status {
        if t < self.aligned_at {
            Status::Aligning
        } else if self.realigning {
            Status::Realigning
        } else if t - self.last_pos_accept_t > self.params.faults.dead_reckoning_after_s {
            Status::DeadReckoning
        } else if self.params.faults.low_rate_imu
            || t < self.saturated_until
            || self.eskf.std3(ATT).z > DEGRADED_YAW_STD
        {
            Status::Degraded
        } else {
            Status::Nominal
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
            accel_bias_std: f.std3(BA),
            gyro_bias_std: f.std3(BG),
            rate_b_radps: f.omega_ib_b
                - nav.q_nb.inverse()
                    * navfuse_core::strapdown::Environment::at(nav.lat_rad, nav.height_m, &nav.v_n)
                        .omega_in_n(),
            cal: f.cal,
            cal_std: f.cal_std(),
            gnss_pos_test_ratio: self.last_pos_ratio,
            gnss_vel_test_ratio: self.last_vel_ratio,
            status: self.status(t_s),
        }
    }

    /// The current solution row.
    pub fn current(&self) -> SolutionRow {
        self.row(self.eskf.t_s, self.eskf.nav)
    }

    /// Emit the row at `t` if the schedule wants one there.
    #[inline(always)]
    fn emit_if_due(&mut self, t: f64, emit: &mut impl FnMut(&SolutionRow)) {
        match self.rate {
            OutputRate::Imu => emit(&self.current()),
            OutputRate::Hz(hz) => {
                if (self.next_out_t - t).abs() <= 1e-9 {
                    emit(&self.current());
                    self.next_out_t = ((self.next_out_t * hz).round() + 1.0) / hz;
                }
            }
        }
    }
}
