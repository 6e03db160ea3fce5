//! Self-starting: initial alignment when the config gives no attitude, then the navigator.
//!
//! * At rest: roll and pitch from the mean specific force, the gyro bias from the mean rate,
//!   and yaw by gyrocompassing when the gyro noise and bias make it meaningful.
//! * In motion (no rest before the vehicle moves): the attitude from the specific force
//!   against the GNSS-observed change of velocity over a window ([`crate::inmotion`]); tilt
//!   always, yaw too when the vehicle accelerated or turned enough.
//! * Otherwise yaw comes from a bank of full filters started at evenly spaced headings and
//!   weighted by the likelihood of their GNSS innovations (the idea of the autopilots' yaw
//!   estimators); once one dominates with a small heading std, the winner is re-run from the
//!   start of the buffered data so that every row comes from one filter.
//! * With a dual-antenna GNSS heading ([`crate::heading`]) yaw needs none of that: the first
//!   valid heading gives it at once, at rest (after `min_static_s` of levelling) or moving
//!   (levelled on the last window, the filter refining the tilt), and no bank is started; a
//!   bank already running stops at the first valid heading.
//! * After an alignment, and after every reset to GNSS, the GNSS innovations are watched: an
//!   attitude they disagree with is aligned again in motion (status `realigning` meanwhile),
//!   since a reset fixes position and velocity but not attitude.

use crate::inmotion::MotionAlign;
use crate::navigator::{Event, Navigator, OutputRate, SolutionRow, Stats};
use crate::params::{Initial, NavigatorParams};
use crate::zupt::StillDetector;
use crate::FilterError;
use nalgebra::Vector3;
use navfuse_core::rotation::{euler_from_quat, quat_from_euler};
use navfuse_core::units::DEG;
use navfuse_core::{wgs84, GnssSample, NavState, Sample, VelAxes};

/// Alignment settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlignParams {
    /// Shortest rest that counts as a static alignment (s).
    pub min_static_s: f64,
    /// Align at the latest after this long at rest (s).
    pub max_static_s: f64,
    /// Gyrocompass only when its predicted yaw std is below this (rad).
    pub gyrocompass_max_yaw_std_rad: f64,
    /// Number of yaw hypotheses in the bank.
    pub hypotheses: usize,
    /// Collapse the bank when one member holds this much weight...
    pub collapse_weight: f64,
    /// ...and its yaw std is below this (rad).
    pub collapse_yaw_std_rad: f64,
    /// Collapse on the best member after this long in the bank whatever the weights (s).
    pub max_bank_s: f64,
    /// Most samples buffered while aligning.
    pub max_buffer: usize,
    /// Align again in motion when GNSS keeps disagreeing with the attitude. Off for IMUs at
    /// telemetry rates, whose attitude no alignment can improve on: the realignment needs the
    /// IMU integrated between fixes, and the navigator carrying the output meanwhile coasts.
    pub realign_in_motion: bool,
}

impl Default for AlignParams {
    fn default() -> Self {
        AlignParams {
            min_static_s: 5.0,
            max_static_s: 300.0,
            gyrocompass_max_yaw_std_rad: 2.0 * DEG,
            hypotheses: 12,
            collapse_weight: 0.99,
            collapse_yaw_std_rad: 2.0 * DEG,
            max_bank_s: 300.0,
            max_buffer: 4_000_000,
            realign_in_motion: true,
        }
    }
}

/// How the initial attitude was found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AlignMethod {
    /// From the config.
    Given,
    /// Levelling plus gyrocompassing at rest.
    Gyrocompass { static_s: f64 },
    /// Levelling (at rest, or from the first second if never at rest) plus the yaw bank.
    YawBank { static_s: f64, hypotheses: usize },
    /// Levelling plus the magnetometer heading.
    Magnetometer { static_s: f64 },
    /// Attitude in motion from the specific force and the GNSS velocity change over a window.
    InMotion { window_s: f64 },
    /// Tilt in motion as above, yaw from the bank of hypotheses.
    InMotionBank { window_s: f64, hypotheses: usize },
    /// Levelling (over a rest of `static_s`, or the last window in motion when 0) plus the
    /// dual-antenna GNSS heading.
    GnssHeading { static_s: f64 },
}

/// The alignment result, for the summary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alignment {
    pub method: AlignMethod,
    /// When the attitude was decided (s).
    pub t_s: f64,
    /// Attitude and its std at that time (rad).
    pub rpy_rad: Vector3<f64>,
    pub att_std_rad: Vector3<f64>,
}

/// The span of the current rest.
#[derive(Clone, Copy, Debug, Default)]
struct RestMean {
    t_start: f64,
    t_end: f64,
    n: usize,
    /// Sums of the raw specific force and rate over the rest, and when the window was last
    /// compared with their means.
    sum_f: Vector3<f64>,
    sum_w: Vector3<f64>,
    checked_t: f64,
}

impl RestMean {
    fn duration(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.t_end - self.t_start
        }
    }
}

enum Phase<const N: usize> {
    Collect,
    Bank(Vec<(Initial, Navigator<N>)>, f64),
    Run(Box<Navigator<N>>),
}

/// Alignment, then navigation: what a replay or a live run drives.
pub struct Engine<const N: usize> {
    params: NavigatorParams,
    align: AlignParams,
    rate: OutputRate,
    phase: Phase<N>,
    buffer: Vec<Sample>,
    first_fix: Option<GnssSample>,
    still: StillDetector,
    rest: RestMean,
    last_window: (Vector3<f64>, Vector3<f64>, usize),
    moving_since: Option<f64>,
    last_fix: Option<GnssSample>,
    /// Latest magnetometer field (body, T) and the sum over the rest.
    mag_last: Option<Vector3<f64>>,
    mag_rest: (Vector3<f64>, usize),
    /// The latest GNSS epoch with a valid dual-antenna heading (when the heading is enabled).
    heading_fix: Option<GnssSample>,
    /// True when the log had no GNSS fix at all and the start position is arbitrary.
    pub no_position: bool,
    smooth_grid_s: Option<f64>,
    pub alignment: Option<Alignment>,
    /// The levelling a yaw bank started from (its members differ in yaw only).
    bank_decision: Option<Decision>,
    /// The in-motion alignment's window, and whether the first GNSS speed showed motion
    /// (then what the IMU called a rest was a steady cruise).
    motion: MotionAlign,
    first_speed_moving: Option<bool>,
    /// Watches the GNSS innovations after an alignment or a reset.
    monitor: Option<Monitor>,
    /// While realigning: the navigator that keeps the output going meanwhile.
    retiring: Option<Box<Navigator<N>>>,
    /// Navigators replaced by a realignment: their counters up to it, events and smoothing.
    retired: Vec<Retired<N>>,
    /// Alignments after the first one (each a realignment), and rows up to this time written.
    pub realignments: Vec<Alignment>,
    emitted_until: f64,
    resets_seen: u64,
    /// Samples before this time are not replayed into the navigator (its first fix).
    start_s: f64,
}

/// A navigator replaced by a realignment.
struct Retired<const N: usize> {
    stats: Stats,
    events: Vec<Event>,
    innovations: Vec<crate::aiding::InnovationRecord>,
    smoothed: Vec<crate::smoother::Smoothed<N>>,
    until_s: f64,
}

impl Monitor {
    fn new(since_s: f64, checks: u64, resets: u64) -> Self {
        Monitor {
            since_s,
            checks,
            resets,
            seen: 0,
            rejected: 0,
            nis_sum: 0.0,
        }
    }
}

/// GNSS position checks counted after an alignment or a reset, once the vehicle moves (an
/// attitude error shows in the innovations only then).
#[derive(Clone, Copy, Debug)]
struct Monitor {
    since_s: f64,
    checks: u64,
    resets: u64,
    seen: u32,
    rejected: u32,
    nis_sum: f64,
}

impl<const N: usize> Engine<N> {
    /// With an initial state the filter runs at once; without one it aligns first.
    pub fn new(
        params: &NavigatorParams,
        align: AlignParams,
        initial: Option<&Initial>,
        rate: OutputRate,
    ) -> Result<Self, FilterError> {
        let mut e = Engine {
            params: *params,
            align,
            rate,
            phase: Phase::Collect,
            buffer: Vec::new(),
            first_fix: None,
            still: StillDetector::new(params.zupt.window_s),
            rest: RestMean::default(),
            last_window: (Vector3::zeros(), Vector3::zeros(), 0),
            moving_since: None,
            last_fix: None,
            mag_last: None,
            mag_rest: (Vector3::zeros(), 0),
            heading_fix: None,
            no_position: false,
            smooth_grid_s: None,
            alignment: None,
            bank_decision: None,
            motion: MotionAlign::new(),
            first_speed_moving: None,
            monitor: None,
            retiring: None,
            retired: Vec::new(),
            realignments: Vec::new(),
            emitted_until: f64::NEG_INFINITY,
            resets_seen: 0,
            start_s: f64::NEG_INFINITY,
        };
        if let Some(init) = initial {
            let nav = Navigator::new(init, params, rate)?;
            let (r, p, y) = euler_from_quat(&init.nav.q_nb);
            e.alignment = Some(Alignment {
                method: AlignMethod::Given,
                t_s: f64::NAN,
                rpy_rad: Vector3::new(r, p, y),
                att_std_rad: init.att_std_rad,
            });
            e.phase = Phase::Run(Box::new(nav));
        } else {
            // Validate the state count now rather than at the end of alignment.
            Eskf::<N>::check(params)?;
        }
        Ok(e)
    }

    /// Feed one sample in time order.
    pub fn push(&mut self, s: Sample, emit: &mut impl FnMut(&SolutionRow)) {
        let until = &mut self.emitted_until;
        let mut out = |r: &SolutionRow| {
            if r.t_s > *until {
                *until = r.t_s;
                emit(r);
            }
        };
        match &mut self.phase {
            Phase::Run(nav) => {
                feed(nav, s, &mut out);
                if self.monitor.is_some() || nav.stats.gnss_resets != self.resets_seen {
                    self.watch(s.t_s());
                }
            }
            Phase::Collect => {
                if let Some(old) = &mut self.retiring {
                    feed(old, s, &mut out);
                }
                self.buffer.push(s);
                self.observe(&s);
                if let Some(decision) = self.decide(s.t_s(), matches!(s, Sample::Gnss(_))) {
                    self.begin(decision, emit);
                }
            }
            Phase::Bank(members, t0) => {
                if let Some(old) = &mut self.retiring {
                    feed(old, s, &mut out);
                }
                self.buffer.push(s);
                let t0 = *t0;
                for (_, nav) in members.iter_mut() {
                    feed(nav, s, &mut |_| {});
                }
                if let Sample::Gnss(g) = s {
                    if self.usable_heading(&g) {
                        // A heading tells the yaw the bank is looking for: stop it.
                        self.heading_fix = Some(g);
                        if let Some(d) = self.bank_decision.take() {
                            if let Some(d) = self.with_heading(d, &g) {
                                self.begin(d, emit);
                                return;
                            }
                        }
                    }
                }
                if matches!(s, Sample::Gnss(_)) || self.buffer.len() >= self.align.max_buffer {
                    if let Some(best) = self.bank_winner(s.t_s() - t0) {
                        self.collapse(best, s.t_s(), emit);
                    }
                }
            }
        }
    }

    /// After an alignment or a GNSS reset: are the GNSS innovations consistent with the
    /// attitude? Persistent rejection or a mean NIS far above its dof means the attitude is
    /// wrong (resets fix position and velocity, not attitude): align again, in motion.
    fn watch(&mut self, t: f64) {
        if !self.align.realign_in_motion {
            return;
        }
        let Phase::Run(nav) = &self.phase else { return };
        let (checks, ratio) = nav.position_checks();
        let resets = nav.stats.gnss_resets;
        let Some(m) = &mut self.monitor else {
            // Not watching: start on a reset (while realignments are left).
            if resets != self.resets_seen && self.realignments.len() < MAX_REALIGNMENTS {
                self.monitor = Some(Monitor::new(t, checks, resets));
            }
            self.resets_seen = resets;
            return;
        };
        if resets > m.resets {
            // Reset while watching: the alignment (or the last reset) did not hold.
            self.realign(t);
            return;
        }
        if checks == m.checks {
            return;
        }
        m.checks = checks;
        if nav.eskf.nav.v_n.norm() < MONITOR_MIN_SPEED_MPS {
            return;
        }
        m.seen += 1;
        if ratio > 1.0 {
            m.rejected += 1;
        }
        m.nis_sum += ratio * nav.gate3();
        // Rejections beyond chance: no need to wait for the window (nor for a reset).
        if m.rejected > MONITOR_MAX_REJECTED
            && f64::from(m.rejected) > MONITOR_MAX_REJECTED_SHARE * f64::from(m.seen)
        {
            self.realign(t);
            return;
        }
        if m.seen < MONITOR_EPOCHS || t - m.since_s < MONITOR_S {
            return;
        }
        let mean = m.nis_sum / (3.0 * f64::from(m.seen));
        if mean > MONITOR_MAX_NIS_PER_DOF {
            self.realign(t);
        } else {
            self.monitor = None;
        }
    }

    /// Start aligning again; the current navigator carries the output (status `realigning`)
    /// until the new alignment is decided, then the new one takes over.
    fn realign(&mut self, t: f64) {
        self.monitor = None;
        let Phase::Run(mut nav) = std::mem::replace(&mut self.phase, Phase::Collect) else {
            return;
        };
        nav.realigning = true;
        nav.event(t, || {
            format!("GNSS inconsistent with the attitude at {t:.3} s: aligning again in motion")
        });
        self.retired.push(Retired {
            stats: nav.stats,
            events: Vec::new(),
            innovations: Vec::new(),
            smoothed: Vec::new(),
            until_s: f64::NAN,
        });
        self.retiring = Some(nav);
        self.buffer.clear();
        self.first_fix = None;
        self.still.clear();
        self.rest = RestMean::default();
        self.last_window = (Vector3::zeros(), Vector3::zeros(), 0);
        self.moving_since = None;
        self.last_fix = None;
        self.mag_rest = (Vector3::zeros(), 0);
        self.heading_fix = None;
        self.bank_decision = None;
        self.motion = MotionAlign::new();
        self.first_speed_moving = None;
        self.resets_seen = 0;
        // A placeholder until decided, so that the summary counts the attempt.
        self.realignments.push(Alignment {
            method: AlignMethod::InMotion { window_s: 0.0 },
            t_s: f64::NAN,
            rpy_rad: Vector3::repeat(f64::NAN),
            att_std_rad: Vector3::repeat(f64::NAN),
        });
    }

    /// The alignment being decided: the first one, or the latest realignment.
    fn set_alignment(&mut self, a: Alignment) {
        match self.realignments.last_mut() {
            Some(r) => *r = a,
            None => self.alignment = Some(a),
        }
    }

    fn alignment_mut(&mut self) -> Option<&mut Alignment> {
        match self.realignments.last_mut() {
            Some(r) => Some(r),
            None => self.alignment.as_mut(),
        }
    }

    /// End of stream: flush the delayed horizon; a bank still undecided runs on its best member.
    pub fn finish(&mut self, emit: &mut impl FnMut(&SolutionRow)) {
        if let Some(mut old) = self.retiring.take() {
            // The stream ended before a realignment was decided: the old navigator finishes.
            old.realigning = false;
            self.retired.pop();
            self.realignments.pop();
            self.buffer.clear();
            self.phase = Phase::Run(old);
        }
        if let Phase::Bank(members, _) = &self.phase {
            if !members.is_empty() {
                let best = best_member(members).0;
                let t = self.buffer.last().map_or(f64::NAN, |s| s.t_s());
                self.collapse(best, t, emit);
            }
        }
        if let Phase::Collect = self.phase {
            if self.first_fix.is_none() {
                // No GNSS fix in the whole stream: navigate from an arbitrary origin so that
                // attitude, velocity and biases are still estimated (a bench log).
                if let Some(t0) = self
                    .buffer
                    .iter()
                    .find(|s| matches!(s, Sample::Imu(_)))
                    .map(|s| s.t_s())
                {
                    self.no_position = true;
                    self.first_fix = Some(GnssSample {
                        t_s: t0,
                        lat_rad: 0.0,
                        lon_rad: 0.0,
                        height_m: 0.0,
                        pos_std_m: Some(Vector3::repeat(1.0e4)),
                        vel_n_mps: None,
                        vel_std_mps: None,
                        vel_axes: VelAxes::Ned,
                        fix: Default::default(),
                        heading: None,
                    });
                }
            }
            if self.first_fix.is_some() {
                let t = self.buffer.last().map_or(f64::NAN, |s| s.t_s());
                let mut d = self.level_decision(t);
                if d.yaw.is_none() && self.no_position {
                    // Nothing can tell the heading: start at north with an honest std.
                    d.yaw = Some(0.0);
                    d.yaw_std = std::f64::consts::PI;
                }
                self.begin(d, emit);
            }
        }
        if let Phase::Run(nav) = &mut self.phase {
            let until = self.emitted_until;
            nav.finish(&mut |r| {
                if r.t_s > until {
                    emit(r)
                }
            });
        }
    }

    /// Record the run for smoothing (snapshots `grid_s` apart).
    pub fn smooth(&mut self, grid_s: f64) {
        self.smooth_grid_s = Some(grid_s);
        if let Phase::Run(nav) = &mut self.phase {
            nav.smooth(grid_s);
        }
    }

    /// Smoothed corrections of the run (call after [`Engine::finish`]): each navigator's own
    /// over the rows it wrote, each a piece of its own (a realignment is a discontinuity).
    pub fn smoothed(&mut self) -> Vec<crate::smoother::Smoothed<N>> {
        let mut out = Vec::new();
        let mut from = f64::NEG_INFINITY;
        let append = |out: &mut Vec<crate::smoother::Smoothed<N>>,
                      pieces: Vec<crate::smoother::Smoothed<N>>,
                      until: f64,
                      from: &mut f64| {
            let first = out.len();
            out.extend(
                pieces
                    .into_iter()
                    .filter(|x| x.t_s > *from && x.t_s <= until),
            );
            if let Some(x) = out.get_mut(first) {
                x.starts_piece = true;
            }
            *from = until;
        };
        for r in &mut self.retired {
            append(
                &mut out,
                std::mem::take(&mut r.smoothed),
                r.until_s,
                &mut from,
            );
        }
        if let Phase::Run(nav) = &mut self.phase {
            append(&mut out, nav.smoothed(), f64::INFINITY, &mut from);
        }
        out
    }

    /// The running navigator, once there is one.
    pub fn navigator(&self) -> Option<&Navigator<N>> {
        match &self.phase {
            Phase::Run(n) => Some(n),
            _ => None,
        }
    }

    /// Counters of the whole run: every navigator's, up to where the next took over.
    pub fn stats(&self) -> Stats {
        let now = self.navigator().map(|n| n.stats).unwrap_or_default();
        self.retired.iter().fold(now, |a, r| a.merged(&r.stats))
    }

    /// The aiding updates recorded (see `record_innovations`): each navigator's over the
    /// time it carried the output.
    pub fn innovations(&self) -> Vec<crate::aiding::InnovationRecord> {
        let mut out = Vec::new();
        let mut from = f64::NEG_INFINITY;
        for r in &self.retired {
            out.extend(
                r.innovations
                    .iter()
                    .filter(|x| x.t_s > from && x.t_s <= r.until_s)
                    .copied(),
            );
            from = r.until_s;
        }
        if let Some(n) = self.navigator() {
            out.extend(n.innovations().iter().filter(|x| x.t_s > from).copied());
        }
        out
    }

    pub fn events(&self) -> Vec<Event> {
        let mut out: Vec<Event> = self.retired.iter().flat_map(|r| r.events.clone()).collect();
        if let Some(old) = &self.retiring {
            out.extend(old.events.iter().cloned());
        }
        if let Some(n) = self.navigator() {
            out.extend(n.events.iter().cloned());
        }
        out
    }

    /// True while no navigator has started (no usable GNSS fix yet, or still deciding).
    pub fn is_aligning(&self) -> bool {
        !matches!(self.phase, Phase::Run(_))
    }

    fn observe(&mut self, s: &Sample) {
        match s {
            Sample::Imu(imu) if imu.is_finite() && imu.dt_s > 0.0 => {
                let f = imu.dvel_b / imu.dt_s;
                let w = imu.dtheta_b / imu.dt_s;
                self.still.push(imu.t_s, &f, &w);
                let (sf, sw, n) = &mut self.last_window;
                *sf += f;
                *sw += w;
                *n += 1;
                if *n > 200 {
                    *sf *= 200.0 / *n as f64;
                    *sw *= 200.0 / *n as f64;
                    *n = 200;
                }
                self.motion.imu(imu);
                if !self.still.full() {
                    return;
                }
                let z = &self.params.zupt;
                let at_rest = self.still.at_rest(z.accel_std_mps2, z.gyro_rate_radps);
                if at_rest && self.moving_since.is_none() {
                    if self.rest.n == 0 {
                        self.rest.t_start = imu.t_s;
                    }
                    self.rest.t_end = imu.t_s;
                    self.rest.n += 1;
                    self.rest.sum_f += f;
                    self.rest.sum_w += w;
                    if self.pulls_away(imu.t_s, imu.dt_s) {
                        self.moving_since = Some(imu.t_s);
                    }
                } else if !at_rest && self.moving_since.is_none() {
                    self.moving_since = Some(imu.t_s);
                }
            }
            Sample::Mag(m) if m.field_b_t.iter().all(|x| x.is_finite()) => {
                self.mag_last = Some(m.field_b_t);
                if self.rest.n > 0 && self.moving_since.is_none() {
                    self.mag_rest.0 += m.field_b_t;
                    self.mag_rest.1 += 1;
                }
            }
            Sample::Gnss(g) if g.is_finite() => {
                if self.first_fix.is_none() {
                    self.first_fix = Some(*g);
                }
                let mut valid = *g;
                valid.t_s -= self.params.gnss.delay_s;
                self.motion.gnss(&valid);
                // Moving when the ground speed is significantly above a walking pace.
                let speed = crate::gnss::ground_speed(self.last_fix.as_ref(), g, &self.params.gnss);
                let moving = speed.is_some_and(|(v, sd)| v - 3.0 * sd > 0.1);
                if speed.is_some() && self.first_speed_moving.is_none() {
                    self.first_speed_moving = Some(moving);
                    if moving {
                        // Moving at the first speed GNSS could measure: the IMU's steady
                        // window was a smooth cruise, not a rest.
                        self.rest = RestMean::default();
                        self.mag_rest = (Vector3::zeros(), 0);
                    }
                }
                if moving && self.moving_since.is_none() {
                    self.moving_since = Some(g.t_s);
                }
                if self.usable_heading(g) {
                    self.heading_fix = Some(*g);
                }
                self.last_fix = Some(*g);
            }
            _ => {}
        }
    }

    /// Whether the window has left the rest: its mean specific force or rate is off the
    /// rest's own mean by far more than the IMU noise allows. A gentle pull-away or a creep
    /// tilts the specific force long before it changes its magnitude (which is all the
    /// coarse still test sees), and levelling on it would tilt the attitude by the
    /// acceleration over g.
    fn pulls_away(&mut self, t: f64, dt: f64) -> bool {
        let w = self.still.window_s();
        if t - self.rest.checked_t < REST_CHECK_S || t - self.rest.t_start < 2.0 * w {
            return false;
        }
        self.rest.checked_t = t;
        let n = self.rest.n as f64;
        let imu = &self.params.imu;
        let rate = 1.0 / dt;
        let (va, vw) = (imu.accel_vrw.powi(2) * rate, imu.gyro_arw.powi(2) * rate);
        let m = crate::zupt::RestModel {
            accel_std: va.sqrt(),
            gyro_std: vw.sqrt(),
            accel_bias: Vector3::zeros(),
            accel_scale: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            gyro_scale: Vector3::zeros(),
            f_rest_b: self.rest.sum_f / n,
            w_rest_b: self.rest.sum_w / n,
            f_rest_cov: nalgebra::Matrix3::identity() * (va / n),
            w_rest_cov: nalgebra::Matrix3::identity() * (vw / n),
        };
        self.still
            .stillness(&m)
            .is_some_and(|st| st.accel_mean.max(st.gyro_mean) > REST_LEFT_RATIO)
    }

    /// Whether a GNSS epoch carries a heading the alignment may use.
    fn usable_heading(&self, g: &GnssSample) -> bool {
        self.params.heading.enabled && g.heading.is_some_and(|h| h.valid && h.is_finite())
    }

    /// `d` with its yaw from the heading of `fix` at `d`'s tilt, starting at `fix` when the
    /// vehicle may have turned since the levelling's own start; `None` when the heading says
    /// nothing at that tilt (a baseline seen end-on).
    fn with_heading(&self, mut d: Decision, fix: &GnssSample) -> Option<Decision> {
        let h = fix.heading?;
        let u_b = crate::heading::direction_b(&h, &self.params.heading);
        let yaw = crate::heading::yaw_from_heading(d.roll, d.pitch, &u_b, h.heading_rad)?;
        let std = h.std_rad.unwrap_or(self.params.heading.std_rad);
        // The heading's own std, and its share of the tilt (a tilted baseline's heading
        // moves with roll and pitch by up to its elevation's sine times the tilt error).
        let elev = u_b.z.abs().min(1.0);
        d.yaw = Some(yaw);
        d.yaw_std = std.hypot(elev * d.tilt_std).max(0.05 * DEG);
        d.by_mag = false;
        d.by_heading = true;
        if self.moving_since.is_some_and(|m| fix.t_s > m) || d.motion.is_some() {
            d.start = Some(*fix);
            d.motion = None;
        }
        Some(d)
    }

    /// Decide whether enough is known to start, and how.
    fn decide(&self, t: f64, new_epoch: bool) -> Option<Decision> {
        self.first_fix?;
        let rest = self.rest.duration();
        let full = self.buffer.len() >= self.align.max_buffer;
        if let Some(fix) = self.heading_fix.filter(|_| new_epoch) {
            // Yaw from the heading: at rest once levelled, moving as soon as the detector's
            // window of specific force is there to level on.
            let levelled = rest >= self.align.min_static_s || self.still.full();
            if (self.moving_since.is_some() || rest >= self.align.min_static_s || full) && levelled
            {
                let d = self.level_decision(t);
                if let Some(d) = self.with_heading(d, &fix) {
                    return Some(d);
                }
            }
        }
        if self.moving_since.is_some() && rest < self.align.min_static_s && !full {
            // Moving without a rest to level on: the in-motion alignment, at GNSS epochs.
            return if new_epoch {
                self.motion_decision(t)
            } else {
                None
            };
        }
        if !(self.moving_since.is_some() || rest >= self.align.max_static_s || full) {
            return None;
        }
        Some(self.level_decision(t))
    }

    /// The in-motion alignment once its window says enough: the whole attitude when yaw is
    /// well determined, else the tilt with the yaw bank; `None` while it waits.
    fn motion_decision(&self, t: f64) -> Option<Decision> {
        // The gyro bias is unknown in motion: the window may turn b0 by at most a degree.
        let bg = self.params.imu.gyro_bias_p0().max(1e-9);
        let window_s = (MOTION_MAX_TURN_RAD / bg).clamp(MOTION_SHORTEST_S, MOTION_WINDOW_S);
        let w = self.motion.window_s();
        if w < window_s {
            return None;
        }
        let Some(fix) = self.motion.solve(MOTION_MIN_PAIRS) else {
            // Too few usable fixes (gaps): level on the last window at the limit.
            return (w >= MOTION_MAX_S).then(|| self.level_decision(t));
        };
        let g = wgs84::normal_gravity(fix_lat(&self.first_fix), 0.0);
        // Tilt: the fit's uncertainty, and no better than the turn-on accelerometer bias
        // allows (the bias is inside alpha, as in levelling).
        let tilt_std = fix
            .att_std_rad
            .x
            .max(fix.att_std_rad.y)
            .max(self.params.imu.accel_bias_p0() / g)
            .max(MOTION_MIN_TILT_STD);
        let yaw_std = fix.att_std_rad.z.max(MOTION_MIN_YAW_STD);
        // Yaw unobserved so far (a steady course): the bank takes it from here, as it can
        // resolve it as soon as the vehicle turns or changes speed.
        let yaw_known = yaw_std <= MOTION_MAX_YAW_STD;
        let (roll, pitch, yaw) = euler_from_quat(&fix.q_nb);
        Some(Decision {
            t,
            roll,
            pitch,
            yaw: yaw_known.then_some(yaw),
            tilt_std,
            yaw_std: if yaw_known { yaw_std } else { f64::NAN },
            mean_rate: None,
            static_s: 0.0,
            by_mag: false,
            by_heading: false,
            start: None,
            motion: Some((fix.window_s, fix.v_n, fix.vel_std_mps, fix.origin)),
        })
    }

    fn level_decision(&self, t: f64) -> Decision {
        // The detector sees motion only once it shows in a whole window, and a vehicle that
        // eases away moves before that: the rest ends a margin before motion was detected.
        let trim = 2.0 * self.params.zupt.window_s + 1.0;
        let end = self
            .moving_since
            .map_or(self.rest.t_end, |m| (m - trim).min(self.rest.t_end));
        let (mut sum_f, mut sum_w, mut n) = (Vector3::zeros(), Vector3::zeros(), 0usize);
        if self.rest.n > 0 {
            for s in &self.buffer {
                if let Sample::Imu(i) = s {
                    if i.t_s >= self.rest.t_start && i.t_s <= end && i.is_finite() && i.dt_s > 0.0 {
                        sum_f += i.dvel_b / i.dt_s;
                        sum_w += i.dtheta_b / i.dt_s;
                        n += 1;
                    }
                }
            }
        }
        let rest = if n > 0 { end - self.rest.t_start } else { 0.0 };
        let (f, w, static_s) = if rest >= self.align.min_static_s {
            (sum_f / n as f64, Some(sum_w / n as f64), rest)
        } else {
            let (sf, _, n) = self.last_window;
            (sf / (n.max(1) as f64), None, 0.0)
        };
        // Levelling: the specific force at rest points up in the body frame.
        let roll = (-f.y).atan2(-f.z);
        let pitch = f.x.atan2(f.y.hypot(f.z));
        let g = f.norm().max(1.0);
        let ba_std = self.params.imu.accel_bias_p0();
        let tilt_std = if static_s > 0.0 {
            (ba_std / g).max(0.01 * DEG)
        } else {
            5.0 * DEG
        };
        let mut d = Decision {
            t,
            roll,
            pitch,
            yaw: None,
            tilt_std,
            yaw_std: f64::NAN,
            mean_rate: w,
            static_s,
            by_mag: false,
            by_heading: false,
            start: None,
            motion: None,
        };
        if let Some(w) = w {
            // Gyrocompass: the levelled horizontal rate points north.
            let q_level = quat_from_euler(roll, pitch, 0.0);
            let w_h = q_level * w;
            let lat = self.first_fix.map_or(0.0, |g| g.lat_rad);
            let horiz = wgs84::OMEGA_IE * lat.cos();
            let bg = self.params.imu.gyro_bias_p0();
            let arw = self.params.imu.gyro_arw;
            let yaw_std = (bg * bg + arw * arw / static_s).sqrt() / horiz.max(1e-12);
            if yaw_std <= self.align.gyrocompass_max_yaw_std_rad {
                d.yaw = Some((-w_h.y).atan2(w_h.x));
                d.yaw_std = yaw_std;
            }
        }
        if d.yaw.is_none() && self.params.mag.enabled {
            let field = if self.mag_rest.1 > 0 {
                Some(self.mag_rest.0 / self.mag_rest.1 as f64)
            } else {
                self.mag_last
            };
            if let Some(yaw) = field.and_then(|m| {
                crate::mag::yaw_from_field(roll, pitch, &m, self.params.mag.declination())
            }) {
                d.yaw = Some(yaw);
                d.yaw_std = self.params.mag.heading_std_rad;
                d.by_mag = true;
            }
        }
        d
    }

    fn initial_for(&self, d: &Decision, yaw: f64, yaw_std: f64) -> Initial {
        let fix = d
            .motion
            .map(|m| m.3)
            .or(d.start)
            .or(self.first_fix)
            .expect("decided only with a fix");
        let q_nb = quat_from_euler(d.roll, d.pitch, yaw);
        let lever_n = q_nb * self.params.gnss.lever_arm_b;
        let (rm, rn) = wgs84::radii(fix.lat_rad);
        let nav = NavState {
            lat_rad: fix.lat_rad - lever_n.x / (rm + fix.height_m),
            lon_rad: fix.lon_rad - lever_n.y / ((rn + fix.height_m) * fix.lat_rad.cos()),
            height_m: fix.height_m + lever_n.z,
            v_n: fix.vel_n_mps.unwrap_or_else(Vector3::zeros),
            q_nb,
        };
        // (A start at a later fix is in motion, whatever rest came before.)
        let at_rest = d.static_s > 0.0 && d.start.is_none();
        // A velocity not measured: about 0 at rest, anything a vehicle does otherwise.
        let unknown_std = if at_rest { 0.1 } else { 3.0 };
        let mut vel_std = match (fix.vel_n_mps, fix.vel_std_mps) {
            (Some(_), Some(s)) => s,
            (Some(_), None) => self.params.gnss.vel_std_mps,
            (None, _) => Vector3::repeat(unknown_std),
        };
        let mut nav = nav;
        if let Some((_, v, std, _)) = d.motion {
            // The in-motion fit's start velocity (from positions when GNSS has no velocity).
            nav.v_n = v;
            vel_std = std;
        }
        if fix.vel_n_mps.is_some() && !fix.vel_axes.measures(2) {
            // A horizontal-only velocity says nothing of the vertical one (taken as 0).
            vel_std.z = vel_std.z.max(unknown_std);
        }
        // Gyro bias from the mean rate at rest, less the Earth rate seen at this attitude.
        let gyro_bias = d.mean_rate.map_or(Vector3::zeros(), |w| {
            w - q_nb.inverse() * wgs84::omega_ie_n(fix.lat_rad)
        });
        let bg_std = self.params.imu.gyro_bias_p0();
        let gyro_bias_std = d.mean_rate.map(|_| {
            let arw = self.params.imu.gyro_arw;
            // Uncertain by the noise over the rest and, when yaw is unknown, the horizontal Earth rate.
            let earth = if yaw_std.is_finite() {
                wgs84::OMEGA_IE * yaw_std.min(1.0)
            } else {
                wgs84::OMEGA_IE
            };
            Vector3::repeat(
                (arw * arw / d.static_s + earth * earth)
                    .sqrt()
                    .min(bg_std.max(1e-9))
                    .max(1e-9),
            )
        });
        Initial {
            nav,
            gyro_bias,
            accel_bias: Vector3::zeros(),
            gyro_scale: Vector3::zeros(),
            accel_scale: Vector3::zeros(),
            pos_std_m: fix.pos_std_m.unwrap_or(self.params.gnss.pos_std_m),
            vel_std_mps: vel_std,
            att_std_rad: Vector3::new(d.tilt_std, d.tilt_std, yaw_std),
            gyro_bias_std,
            accel_bias_std: None,
            gyro_scale_std: None,
            accel_scale_std: None,
        }
    }

    fn begin(&mut self, d: Decision, emit: &mut impl FnMut(&SolutionRow)) {
        // The navigator starts at the fix its initial state comes from.
        self.start_s = d
            .motion
            .map(|m| m.3.t_s)
            .or(d.start.map(|g| g.t_s))
            .or(self.first_fix.map(|g| g.t_s))
            .unwrap_or(f64::NEG_INFINITY);
        if let Some(yaw) = d.yaw {
            let init = self.initial_for(&d, yaw, d.yaw_std);
            let method = if let Some((window_s, ..)) = d.motion {
                AlignMethod::InMotion { window_s }
            } else if d.by_heading {
                AlignMethod::GnssHeading {
                    static_s: d.static_s,
                }
            } else if d.by_mag {
                AlignMethod::Magnetometer {
                    static_s: d.static_s,
                }
            } else {
                AlignMethod::Gyrocompass {
                    static_s: d.static_s,
                }
            };
            // An attitude from a mean over a rest holds during that rest: rows are aligned from
            // the moment the rest was long enough, not only from when motion began.
            let aligned_at = if d.static_s > 0.0 && d.start.is_none() {
                d.t.min(self.rest.t_start + self.align.min_static_s)
            } else {
                d.t
            };
            self.set_alignment(Alignment {
                method,
                t_s: aligned_at,
                rpy_rad: Vector3::new(d.roll, d.pitch, yaw),
                att_std_rad: init.att_std_rad,
            });
            self.run_from_buffer(&init, aligned_at, emit);
            return;
        }
        let k = self.align.hypotheses.max(1);
        let spacing = 2.0 * std::f64::consts::PI / k as f64;
        let mut members = Vec::with_capacity(k);
        for i in 0..k {
            let yaw = wgs84::wrap_pi(i as f64 * spacing);
            let init = self.initial_for(&d, yaw, 0.5 * spacing);
            let Ok(mut nav) = Navigator::new(&init, &self.params, OutputRate::Hz(1.0)) else {
                return;
            };
            nav.gating = false;
            for s in &self.buffer {
                feed(&mut nav, *s, &mut |_| {});
            }
            members.push((init, nav));
        }
        let method = match d.motion {
            Some((window_s, ..)) => AlignMethod::InMotionBank {
                window_s,
                hypotheses: k,
            },
            None => AlignMethod::YawBank {
                static_s: d.static_s,
                hypotheses: k,
            },
        };
        self.set_alignment(Alignment {
            method,
            t_s: f64::NAN,
            rpy_rad: Vector3::new(d.roll, d.pitch, f64::NAN),
            att_std_rad: Vector3::new(d.tilt_std, d.tilt_std, 0.5 * spacing),
        });
        let t0 = self.moving_since.unwrap_or(d.t);
        self.phase = Phase::Bank(members, t0);
        self.bank_decision = Some(d);
    }

    fn bank_winner(&self, elapsed: f64) -> Option<usize> {
        let Phase::Bank(members, _) = &self.phase else {
            return None;
        };
        let (best, weight) = best_member(members);
        let yaw_std = members[best].1.eskf.std3(crate::layout::ATT).z;
        // (Not on the claimed std alone: the monitor then judges the innovations that follow.)
        let decided =
            weight >= self.align.collapse_weight && yaw_std <= self.align.collapse_yaw_std_rad;
        (decided || elapsed >= self.align.max_bank_s || self.buffer.len() >= self.align.max_buffer)
            .then_some(best)
    }

    fn collapse(&mut self, best: usize, t: f64, emit: &mut impl FnMut(&SolutionRow)) {
        let Phase::Bank(members, _) = &self.phase else {
            return;
        };
        let mut init = members[best].0;
        let nav = &members[best].1;
        let (r, p, y) = euler_from_quat(&nav.eskf.nav.q_nb);
        let att_std = nav.eskf.std3(crate::layout::ATT);
        let yaw_corrections = nav.eskf.yaw_corrections_rad;
        if let Some(a) = self.alignment_mut() {
            a.t_s = t;
            a.rpy_rad = Vector3::new(r, p, y);
            a.att_std_rad = att_std;
        }
        // The member started up to half a spacing off in yaw, far outside the small-angle
        // error model: the heading its updates converged to also mis-rotated the tilt and
        // the accelerometer bias it learnt on the way. Replay from the start at the heading
        // the updates found (the member's start turned by their sum), uncertain by the
        // member's yaw std now and the gyro-bias drift over the bank.
        if let Some(d) = self.bank_decision.take() {
            let (_, _, yaw0) = euler_from_quat(&init.nav.q_nb);
            let yaw = wgs84::wrap_pi(yaw0 + yaw_corrections);
            let drift = self.params.imu.gyro_bias_p0() * (t - d.t).max(0.0);
            init = self.initial_for(&d, yaw, att_std.z.hypot(drift));
        }
        self.run_from_buffer(&init, t, emit);
    }

    /// Start the one navigator at the beginning of the buffered data and replay it.
    fn run_from_buffer(
        &mut self,
        init: &Initial,
        aligned_at: f64,
        emit: &mut impl FnMut(&SolutionRow),
    ) {
        let Ok(mut nav) = Navigator::new(init, &self.params, self.rate) else {
            return;
        };
        nav.aligned_at = aligned_at;
        if let Some(g) = self.smooth_grid_s {
            nav.smooth(g);
        }
        if let Some(mut old) = self.retiring.take() {
            // A realignment decided: the old navigator's output ends here.
            if let Some(r) = self.retired.last_mut() {
                r.events = std::mem::take(&mut old.events);
                r.innovations = old.innovations().to_vec();
                r.smoothed = old.smoothed();
                r.until_s = self.emitted_until;
            }
        }
        let t0 = self.start_s;
        // Rows the old navigator already wrote (while realigning) are not written again.
        let mut until = self.emitted_until;
        let mut out = |r: &SolutionRow| {
            if r.t_s > until {
                until = r.t_s;
                emit(r);
            }
        };
        for s in std::mem::take(&mut self.buffer) {
            if s.t_s() < t0 {
                continue;
            }
            feed(&mut nav, s, &mut out);
        }
        self.emitted_until = until;
        if self
            .alignment
            .is_some_and(|a| a.method != AlignMethod::Given)
            && self.realignments.len() < MAX_REALIGNMENTS
        {
            self.monitor = Some(Monitor::new(
                nav.eskf.t_s,
                nav.position_checks().0,
                nav.stats.gnss_resets,
            ));
        }
        self.resets_seen = nav.stats.gnss_resets;
        self.phase = Phase::Run(Box::new(nav));
    }
}

/// The member with the highest likelihood, and the normalised weight of the members that
/// agree with it. Members started at neighbouring headings converge to the same one and then
/// share the likelihood: the weight of that heading is their sum, not the best one's share.
fn best_member<const N: usize>(members: &[(Initial, Navigator<N>)]) -> (usize, f64) {
    let ll: Vec<f64> = members
        .iter()
        .map(|(_, n)| {
            if n.eskf.is_healthy() {
                n.log_likelihood
            } else {
                f64::NEG_INFINITY
            }
        })
        .collect();
    let max = ll.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let best = ll.iter().position(|&l| l == max).unwrap_or(0);
    let yaw = |n: &Navigator<N>| euler_from_quat(&n.eskf.nav.q_nb).2;
    let (yaw_best, std_best) = (
        yaw(&members[best].1),
        members[best].1.eskf.std3(crate::layout::ATT).z,
    );
    let (mut sum, mut agree) = (0.0, 0.0);
    for ((_, n), l) in members.iter().zip(&ll) {
        let w = (l - max).exp();
        sum += w;
        let tol = 3.0 * std_best.hypot(n.eskf.std3(crate::layout::ATT).z);
        if w > 0.0 && wgs84::wrap_pi(yaw(n) - yaw_best).abs() <= tol {
            agree += w;
        }
    }
    (best, agree / sum.max(1.0))
}

fn feed<const N: usize>(nav: &mut Navigator<N>, s: Sample, emit: &mut impl FnMut(&SolutionRow)) {
    match s {
        Sample::Imu(i) => nav.push_imu(i, emit),
        Sample::Gnss(g) => nav.push_gnss(g),
        Sample::Mag(m) => nav.push_mag(m),
        Sample::Baro(b) => nav.push_baro(b),
        Sample::Odo(o) => nav.push_odo(o),
    }
}

#[derive(Clone, Copy, Debug)]
struct Decision {
    t: f64,
    roll: f64,
    pitch: f64,
    yaw: Option<f64>,
    tilt_std: f64,
    yaw_std: f64,
    mean_rate: Option<Vector3<f64>>,
    static_s: f64,
    by_mag: bool,
    /// Yaw from a dual-antenna heading.
    by_heading: bool,
    /// The fix the navigator starts at, when not the first one (a heading epoch in motion).
    start: Option<GnssSample>,
    /// In motion: the window (s), the start velocity and its std, and the window's first fix
    /// (where the navigator starts: a hole in the IMU stream restarts the window).
    motion: Option<(f64, Vector3<f64>, Vector3<f64>, GnssSample)>,
}

/// The rest is compared with its own mean every `REST_CHECK_S`; a window whose mean is off
/// it by `REST_LEFT_RATIO` times the detector's 99.9% gate (an 8 sigma departure, so that
/// hours of rest give no false alarm) has left it.
const REST_CHECK_S: f64 = 0.25;
const REST_LEFT_RATIO: f64 = 4.0;

/// The alignment monitor: the position checks it judges are made while faster than
/// `MONITOR_MIN_SPEED_MPS`, at least `MONITOR_EPOCHS` of them over at least `MONITOR_S` (a
/// reset fixes position at once; a wrong attitude takes a while to pull it away again). More
/// than `MONITOR_MAX_REJECTED` rejected, and more than `MONITOR_MAX_REJECTED_SHARE` of those
/// seen, realigns at once; at the end of the window a mean NIS per dof above
/// `MONITOR_MAX_NIS_PER_DOF` does (the chi-square 99.9% bound of the mean over 30 dof is 1.9:
/// this allows receivers whose std is optimistic by up to three times, which are common, and
/// catches an attitude that pulls the solution away from every fix). At most
/// `MAX_REALIGNMENTS` a run.
const MONITOR_EPOCHS: u32 = 10;
const MONITOR_S: f64 = 20.0;
const MONITOR_MIN_SPEED_MPS: f64 = 1.0;
const MONITOR_MAX_REJECTED: u32 = 5;
const MONITOR_MAX_REJECTED_SHARE: f64 = 0.5;
const MONITOR_MAX_NIS_PER_DOF: f64 = 10.0;
const MAX_REALIGNMENTS: usize = 3;

/// In-motion alignment: the window (shorter when the unknown gyro bias would turn the body
/// frame by more than `MOTION_MAX_TURN_RAD` over it, down to `MOTION_SHORTEST_S`), fewest
/// vector pairs, the longest wait for them, the yaw std below which its yaw is used (else the
/// bank), and the smallest stds it claims.
const MOTION_WINDOW_S: f64 = 10.0;
const MOTION_SHORTEST_S: f64 = 3.0;
const MOTION_MIN_PAIRS: usize = 5;
const MOTION_MAX_S: f64 = 30.0;
const MOTION_MAX_TURN_RAD: f64 = 1.0 * DEG;
const MOTION_MAX_YAW_STD: f64 = 5.0 * DEG;
const MOTION_MIN_TILT_STD: f64 = 0.05 * DEG;
const MOTION_MIN_YAW_STD: f64 = 0.2 * DEG;

fn fix_lat(f: &Option<GnssSample>) -> f64 {
    f.map_or(0.0, |g| g.lat_rad)
}

use crate::eskf::Eskf;

impl<const N: usize> Eskf<N> {
    /// Check that the IMU model asks for `N` states.
    pub fn check(params: &NavigatorParams) -> Result<(), FilterError> {
        let wanted = params.state_count();
        if wanted != N {
            return Err(FilterError::StateCount { wanted, built: N });
        }
        Ok(())
    }
}
