//! One navigation session, the part that replay and live share.
//!
//! ```text
//! time-ordered samples ──► IMU edge ──► segment on a clock restart ──► Engine ──► rows
//! (file merge, log        (calibration,   (finish, smooth, align      (alignment,   (held per
//!  segments, live          mounting)       again for the next)         filter)       segment when
//!  reorder window)                                                                   smoothing)
//! ```
//!
//! Sources put samples in time order (a file merge for replay, the reorder window live) and
//! hand them to [`Session::push`]; the session applies the IMU edge (navfuse-core's one raw
//! to body conversion), starts a new segment when the IMU clock steps back by more than
//! [`navfuse_io::NEW_SEGMENT_BACKSTEP_S`] (an autopilot reboot) or when told so
//! ([`Session::restart`], the live window sees every source's clock), and hands the rows out
//! through the caller's closure: at once, or with smoothing at the end of each segment after
//! the backward pass. What every segment did is kept as a [`SegmentRecord`].

use navfuse_core::{ImuEdge, Sample};
use navfuse_filter::aiding::InnovationRecord;
use navfuse_filter::{
    AlignParams, Alignment, Calibration, Engine, Event, FilterError, Initial, NavigatorParams,
    OutputRate, SolutionRow, Stats,
};

/// What a session is made from.
#[derive(Clone, Debug)]
pub struct SessionParams {
    pub nav: NavigatorParams,
    pub align: AlignParams,
    /// A known start state for the first segment (later segments align themselves).
    pub initial: Option<Initial>,
    pub rate: OutputRate,
    /// Raw IMU (and magnetometer in the same housing) to body.
    pub edge: ImuEdge,
    /// Smooth each segment on this grid (s) before its rows go out.
    pub smooth_grid_s: Option<f64>,
}

/// One stretch of one clock, closed.
#[derive(Clone, Debug)]
pub struct SegmentRecord {
    /// First and last IMU time of the segment (NaN when it had no IMU sample).
    pub t_first: f64,
    pub t_last: f64,
    pub stats: Stats,
    pub alignment: Option<Alignment>,
    /// No GNSS fix and no initial position: the rows start at an arbitrary origin.
    pub no_position: bool,
    /// Alignments made again in motion after GNSS disagreed with the attitude.
    pub realignments: Vec<Alignment>,
    pub events: Vec<Event>,
    pub innovations: Vec<InnovationRecord>,
    /// Calibration value and std at the end, when a navigator ran.
    pub calibration: Option<(Calibration, Calibration)>,
}

/// The session: see the module doc.
pub struct Session<const N: usize> {
    params: SessionParams,
    engine: Engine<N>,
    /// Rows of the open segment while smoothing.
    held: Option<Vec<SolutionRow>>,
    closed: Vec<SegmentRecord>,
    t_first: f64,
    last_imu_t: f64,
}

impl<const N: usize> Session<N> {
    pub fn new(params: SessionParams) -> Result<Self, FilterError> {
        let engine = Self::engine(&params, params.initial.as_ref())?;
        Ok(Session {
            held: params.smooth_grid_s.map(|_| Vec::new()),
            params,
            engine,
            closed: Vec::new(),
            t_first: f64::NAN,
            last_imu_t: f64::NAN,
        })
    }

    fn engine(p: &SessionParams, initial: Option<&Initial>) -> Result<Engine<N>, FilterError> {
        let mut e = Engine::<N>::new(&p.nav, p.align, initial, p.rate)?;
        if let Some(g) = p.smooth_grid_s {
            e.smooth(g);
        }
        Ok(e)
    }

    /// One sample in time order (raw, before the IMU edge); rows go to `out`.
    pub fn push(&mut self, s: Sample, out: &mut impl FnMut(&SolutionRow)) {
        let s = match s {
            Sample::Imu(m) => {
                if m.t_s < self.last_imu_t - navfuse_io::NEW_SEGMENT_BACKSTEP_S {
                    // The recording clock restarted: finish this segment, align afresh.
                    self.new_segment(out, None);
                }
                if self.t_first.is_nan() {
                    self.t_first = m.t_s;
                }
                if m.t_s.is_finite() && (self.last_imu_t.is_nan() || m.t_s >= self.last_imu_t) {
                    self.last_imu_t = m.t_s;
                }
                Sample::Imu(self.params.edge.imu(m))
            }
            Sample::Mag(mut m) => {
                m.field_b_t = self.params.edge.field(m.field_b_t);
                Sample::Mag(m)
            }
            s => s,
        };
        let Session { engine, held, .. } = self;
        engine.push(s, &mut |r| emit(held, out, r));
    }

    /// A clock restart seen by the caller (the live window watches every source's clock):
    /// the open segment ends, with `why` as its last event, and the next one aligns again.
    pub fn restart(&mut self, out: &mut impl FnMut(&SolutionRow), why: Option<String>) {
        self.new_segment(out, why);
    }

    fn new_segment(&mut self, out: &mut impl FnMut(&SolutionRow), why: Option<String>) {
        let mut rec = self.close(out);
        // The parameters made the first engine, so they make this one; were it refused, the
        // old engine goes on (it skips the new clock's samples until they pass its time).
        match Self::engine(&self.params, None) {
            Ok(e) => self.engine = e,
            Err(e) => rec.events.push(Event {
                t_s: rec.t_last,
                what: format!("no engine for the new segment: {e}"),
            }),
        }
        if let Some(what) = why {
            rec.events.push(Event {
                t_s: rec.t_last,
                what,
            });
        }
        self.closed.push(rec);
        self.t_first = f64::NAN;
        self.last_imu_t = f64::NAN;
        if self.held.is_some() {
            self.held = Some(Vec::new());
        }
    }

    /// The engine's last rows, smoothed when asked, and the open segment's record.
    fn close(&mut self, out: &mut impl FnMut(&SolutionRow)) -> SegmentRecord {
        let Session { engine, held, .. } = self;
        engine.finish(&mut |r| emit(held, out, r));
        if let Some(rows) = self.held.as_mut() {
            let sm = self.engine.smoothed();
            navfuse_filter::smoother::smooth_rows(rows, &sm);
            for r in rows.drain(..) {
                out(&r);
            }
        }
        let e = &self.engine;
        SegmentRecord {
            t_first: self.t_first,
            t_last: self.last_imu_t,
            stats: e.stats(),
            alignment: e.alignment,
            no_position: e.no_position,
            realignments: e.realignments.clone(),
            events: e.events(),
            innovations: e.innovations(),
            calibration: e.navigator().map(|n| {
                let row = n.current();
                (row.cal, row.cal_std)
            }),
        }
    }

    /// The end of the input: the last rows, then every segment's record.
    pub fn finish(mut self, out: &mut impl FnMut(&SolutionRow)) -> Vec<SegmentRecord> {
        let rec = self.close(out);
        self.closed.push(rec);
        self.closed
    }

    /// Segments closed so far.
    pub fn closed(&self) -> &[SegmentRecord] {
        &self.closed
    }

    /// Counters over every segment so far.
    pub fn stats(&self) -> Stats {
        self.closed
            .iter()
            .fold(Stats::default(), |a, s| a.merged(&s.stats))
            .merged(&self.engine.stats())
    }

    /// The open segment's engine (its alignment, its navigator).
    pub fn engine_now(&self) -> &Engine<N> {
        &self.engine
    }
}

/// A filter row as the solution writer takes it (every sink of replay and live).
pub fn out_row(r: &SolutionRow) -> navfuse_io::solution::OutRow {
    navfuse_io::solution::OutRow {
        t_s: r.t_s,
        lat_rad: r.nav.lat_rad,
        lon_rad: r.nav.lon_rad,
        height_m: r.nav.height_m,
        v_n: r.nav.v_n,
        q_nb: r.nav.q_nb,
        accel_bias: r.accel_bias,
        gyro_bias: r.gyro_bias,
        pos_std_m: r.pos_std_m,
        vel_std_mps: r.vel_std_mps,
        att_std_rad: r.att_std_rad,
        accel_bias_std: r.accel_bias_std,
        gyro_bias_std: r.gyro_bias_std,
        gnss_pos_test_ratio: r.gnss_pos_test_ratio,
        gnss_vel_test_ratio: r.gnss_vel_test_ratio,
        status: r.status.as_str(),
        cal: navfuse_io::solution::CalOut {
            lever_arm_m: r.cal.lever_arm_b,
            gnss_time_offset_s: r.cal.time_offset_s,
            odo_scale: r.cal.odo_scale,
            baro_offset_m: r.cal.baro_offset_m,
            mag_heading_offset_rad: r.cal.mag_heading_rad,
            lever_arm_std_m: r.cal_std.lever_arm_b,
            gnss_time_offset_std_s: r.cal_std.time_offset_s,
            odo_scale_std: r.cal_std.odo_scale,
            baro_offset_std_m: r.cal_std.baro_offset_m,
            mag_heading_offset_std_rad: r.cal_std.mag_heading_rad,
        },
    }
}

/// A row out, or held for the segment's smoothing.
fn emit(held: &mut Option<Vec<SolutionRow>>, out: &mut impl FnMut(&SolutionRow), r: &SolutionRow) {
    match held {
        Some(v) => v.push(*r),
        None => out(r),
    }
}
