//! The back end shared by the three readers: they push time-stamped values in file order, and
//! [`Collector::finish`] splits the log into segments on the autopilot clock, drops samples
//! whose time is corrupt, repeated or out of order, turns IMU rates into increments and pairs
//! the onboard position with the nearest onboard velocity and attitude.

use navfuse_core::{BaroSample, GnssSample, ImuSample, MagSample, OdoSample, Vector3};

use crate::types::{
    HeightRef, ImuInstance, ImuKind, LogData, LogFormat, OnboardEstimate, Params, ReadStats,
    Segment, SkipReason, GAP_FACTOR,
};

/// A backwards step of the clock larger than this (s) starts a new segment, if the clock
/// stays on the new time line. Smaller steps are jitter between message types.
pub(crate) const BACKSTEP_TOL_S: f64 = 1.0;
/// Largest forward step (s) between consecutive clock marks on one time line; a larger one is
/// a corrupt stamp.
const MAX_FORWARD_S: f64 = 1.0e5;
/// How many following clock marks must agree before a jump is believed.
const CONFIRM_MARKS: usize = 3;
/// After a backwards step, the clock must stay on the new line this long (s) to be a reboot.
const REBOOT_PERSIST_S: f64 = 2.0;
/// A lagging time stamp (MAVLink `GPS_RAW_INT.time_usec` = time of the last fix) may trail
/// the log clock by this much (s) ...
const LAG_BEHIND_S: f64 = 10.0;
/// ... and lead it by this much (s).
const LAG_AHEAD_S: f64 = 2.0;
/// Onboard velocity and attitude are paired with an onboard position at most this far apart
/// (s). Telemetry logs send them in different streams at about 1 Hz, up to half a period apart.
pub(crate) const MATCH_TOL_S: f64 = 0.5;

/// IMU values beyond these are treated as corruption.
const MAX_RATE_RADPS: f64 = 100.0;
const MAX_SPECIFIC_FORCE_MPS2: f64 = 1000.0;
/// Magnetic fields beyond this (T) are treated as corruption (Earth's is about 5e-5 T).
const MAX_FIELD_T: f64 = 1.0e-2;
/// Wheel speeds beyond this (m/s) are treated as corruption.
const MAX_ODO_SPEED_MPS: f64 = 200.0;
/// Heights outside this range (m) are treated as corruption.
const HEIGHT_RANGE_M: (f64, f64) = (-2.0e4, 1.0e6);

#[derive(Clone, Copy, Debug)]
pub(crate) struct ImuRaw {
    pub omega_ib_b: Vector3<f64>,
    pub f_b: Vector3<f64>,
    /// Interval the values average over, when the log says (s).
    pub dt_log_s: Option<f64>,
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct PosRec {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub vel_n_mps: Option<Vector3<f64>>,
}

struct Item<T> {
    rank: u32,
    seq: u64,
    /// Clock mark made by this item; `None` for lagging stamps checked against the clock.
    mark: Option<usize>,
    t: f64,
    val: T,
}

struct ImuStream {
    id: u32,
    name: String,
    kind: ImuKind,
    items: Vec<Item<ImuRaw>>,
}

pub(crate) struct Collector {
    pub stats: ReadStats,
    pub vehicle: Option<String>,
    pub firmware: Option<String>,
    format: LogFormat,
    seq: u64,
    mark_t: Vec<f64>,
    mark_seq: Vec<u64>,
    imu: Vec<ImuStream>,
    gnss: Vec<Item<GnssSample>>,
    mag: Vec<Item<MagSample>>,
    baro: Vec<Item<BaroSample>>,
    odo: Vec<Item<OdoSample>>,
    /// What the GNSS heights pushed are measured from (MSL unless a reader says otherwise).
    pub gnss_height_ref: HeightRef,
    /// The first IMU sample of a segment only starts the clock (zero-length interval), as
    /// in the CSV reader, instead of holding over one nominal period.
    pub first_imu_starts_clock: bool,
    pub ros: Option<crate::ros::RosSetup>,
    pos: Vec<Item<PosRec>>,
    vel: Vec<Item<Vector3<f64>>>,
    att: Vec<Item<[f64; 3]>>,
    utc_s: Option<f64>,
    pub params: Params,
}

/// Unix times outside this range (years 2000 to 2100) are not a real clock.
const PLAUSIBLE_UNIX_S: std::ops::Range<f64> = 946_684_800.0..4_102_444_800.0;

impl Collector {
    /// The first plausible UTC time (Unix seconds) the log states, for date-dependent models.
    pub fn note_utc(&mut self, unix_s: f64) {
        if self.utc_s.is_none() && PLAUSIBLE_UNIX_S.contains(&unix_s) {
            self.utc_s = Some(unix_s);
        }
    }

    pub fn new(format: LogFormat, bytes_total: usize) -> Self {
        Self {
            stats: ReadStats::new(bytes_total),
            vehicle: None,
            firmware: None,
            format,
            seq: 0,
            mark_t: Vec::new(),
            mark_seq: Vec::new(),
            imu: Vec::new(),
            gnss: Vec::new(),
            mag: Vec::new(),
            baro: Vec::new(),
            odo: Vec::new(),
            gnss_height_ref: HeightRef::Msl,
            first_imu_starts_clock: false,
            ros: None,
            pos: Vec::new(),
            vel: Vec::new(),
            att: Vec::new(),
            utc_s: None,
            params: Params::default(),
        }
    }

    /// Call once per decoded record, before pushing its values.
    pub fn begin_record(&mut self) {
        self.seq += 1;
    }

    fn item<T>(&mut self, rank: u32, t: f64, val: T) -> Item<T> {
        let mark = self.mark(t);
        Item {
            rank,
            seq: self.seq,
            mark: Some(mark),
            t,
            val,
        }
    }

    /// A time stamp on the autopilot clock from a record that carries no sample.
    pub fn mark(&mut self, t: f64) -> usize {
        self.mark_t.push(t);
        self.mark_seq.push(self.seq);
        self.mark_t.len() - 1
    }

    /// The latest autopilot time seen (for records that carry none of their own).
    pub fn last_time(&self) -> Option<f64> {
        self.mark_t.iter().rev().copied().find(|t| t.is_finite())
    }

    /// Index of the IMU stream `name`, created on first use.
    pub fn imu_stream(&mut self, id: u32, name: &str, kind: ImuKind) -> usize {
        if let Some(i) = self.imu.iter().position(|s| s.name == name) {
            return i;
        }
        self.imu.push(ImuStream {
            id,
            name: name.to_string(),
            kind,
            items: Vec::new(),
        });
        self.imu.len() - 1
    }

    pub fn push_imu(&mut self, stream: usize, t: f64, raw: ImuRaw) {
        let it = self.item(0, t, raw);
        if let Some(s) = self.imu.get_mut(stream) {
            s.items.push(it);
        }
    }

    /// GNSS fix. `rank` picks the source (lowest rank present wins); `lagging` marks a stamp
    /// that may trail the clock (time of last fix) and is checked against it instead of
    /// defining it.
    pub fn push_gnss(&mut self, rank: u32, sample: GnssSample, lagging: bool) {
        let it = if lagging {
            Item {
                rank,
                seq: self.seq,
                mark: None,
                t: sample.t_s,
                val: sample,
            }
        } else {
            self.item(rank, sample.t_s, sample)
        };
        self.gnss.push(it);
    }

    /// The last GNSS fix pushed with `rank`, to add accuracies that come in a later record.
    pub fn last_gnss_mut(&mut self, rank: u32) -> Option<&mut GnssSample> {
        self.gnss
            .iter_mut()
            .rev()
            .find(|i| i.rank == rank)
            .map(|i| &mut i.val)
    }

    pub fn push_mag(&mut self, rank: u32, sample: MagSample) {
        let it = self.item(rank, sample.t_s, sample);
        self.mag.push(it);
    }

    pub fn push_baro(&mut self, rank: u32, sample: BaroSample) {
        let it = self.item(rank, sample.t_s, sample);
        self.baro.push(it);
    }

    pub fn push_odo(&mut self, sample: OdoSample) {
        let it = self.item(0, sample.t_s, sample);
        self.odo.push(it);
    }

    pub fn push_pos(&mut self, rank: u32, t: f64, pos: PosRec) {
        let it = self.item(rank, t, pos);
        self.pos.push(it);
    }

    pub fn push_vel(&mut self, rank: u32, t: f64, vel_n_mps: Vector3<f64>) {
        let it = self.item(rank, t, vel_n_mps);
        self.vel.push(it);
    }

    /// Attitude as ZYX Euler angles [roll, pitch, yaw] (rad).
    pub fn push_att(&mut self, rank: u32, t: f64, rpy: [f64; 3]) {
        let it = self.item(rank, t, rpy);
        self.att.push(it);
    }

    /// Is there an IMU stream with samples whose name passes `pred`?
    pub fn has_imu_named(&self, pred: impl Fn(&str) -> bool) -> bool {
        self.imu
            .iter()
            .any(|s| !s.items.is_empty() && pred(&s.name))
    }

    /// Drop the IMU streams whose name fails `keep` (fallback sources when a better one exists).
    pub fn retain_imu(&mut self, keep: impl Fn(&str) -> bool) {
        self.imu.retain(|s| keep(&s.name));
    }

    pub fn finish(self) -> LogData {
        let Collector {
            mut stats,
            vehicle,
            firmware,
            format,
            seq: _,
            mark_t,
            mark_seq,
            imu,
            gnss,
            mag,
            baro,
            odo,
            gnss_height_ref,
            first_imu_starts_clock,
            ros,
            pos,
            vel,
            att,
            utc_s,
            params,
        } = self;

        let mut clock = Clock::build(&mark_t, &mark_seq);
        if clock.segments.is_empty() && !gnss.is_empty() {
            // Only lagging stamps (a GNSS-only log): let them define one segment.
            let ts: Vec<f64> = gnss.iter().map(|i| i.t).filter(|t| t.is_finite()).collect();
            if let (Some(lo), Some(hi)) = (
                ts.iter().copied().reduce(f64::min),
                ts.iter().copied().reduce(f64::max),
            ) {
                clock.segments.push(SegClock {
                    start_seq: 0,
                    t_min: lo,
                    t_max: hi,
                });
                clock.trust_lagging = true;
            }
        }
        let nseg = clock.segments.len().max(1);

        // IMU instances.
        let mut imu_out = Vec::new();
        let mut imu_ranges: Vec<Vec<std::ops::Range<usize>>> = Vec::new();
        for s in imu {
            let kept = filter(s.items, &clock, &mut stats, valid_imu);
            if kept.is_empty() {
                continue;
            }
            let (inst, ranges) =
                build_imu(s.id, s.name, s.kind, kept, nseg, first_imu_starts_clock);
            imu_out.push(inst);
            imu_ranges.push(ranges);
        }

        let gnss = filter(gnss, &clock, &mut stats, valid_gnss);
        let (gnss_out, gnss_ranges) = split_values(gnss, nseg);
        let mag = filter(mag, &clock, &mut stats, valid_mag);
        let (mag_out, mag_ranges) = split_values(mag, nseg);
        let baro = filter(baro, &clock, &mut stats, valid_baro);
        let (baro_out, baro_ranges) = split_values(baro, nseg);
        let odo = filter(odo, &clock, &mut stats, |o: &OdoSample| {
            o.speed_mps.is_finite() && o.speed_mps.abs() <= MAX_ODO_SPEED_MPS
        });
        let (odo_out, odo_ranges) = split_values(odo, nseg);

        let mut pos_items = Vec::with_capacity(pos.len());
        for p in pos {
            if p.val.lat_rad == 0.0 && p.val.lon_rad == 0.0 {
                stats.skip_sample(SkipReason::NoPosition);
            } else {
                pos_items.push(p);
            }
        }
        let pos = filter(pos_items, &clock, &mut stats, valid_pos);
        let vel = filter(vel, &clock, &mut stats, |v: &Vector3<f64>| {
            v.iter().all(|x| x.is_finite())
        });
        let att = filter(att, &clock, &mut stats, |a: &[f64; 3]| {
            a.iter().all(|x| x.is_finite())
        });
        let onboard = pair_onboard(pos, vel, att);
        let (onboard_out, onboard_ranges) = split_values(onboard, nseg);

        let mut segments = Vec::new();
        for (k, sc) in clock.segments.iter().enumerate() {
            segments.push(Segment {
                index: k,
                t_start_s: sc.t_min,
                t_end_s: sc.t_max,
                imu: imu_ranges.iter().map(|r| r[k].clone()).collect(),
                gnss: gnss_ranges[k].clone(),
                mag: mag_ranges[k].clone(),
                baro: baro_ranges[k].clone(),
                onboard: onboard_ranges[k].clone(),
                odo: odo_ranges[k].clone(),
            });
        }

        LogData {
            utc_s,
            format,
            imu: imu_out,
            gnss: gnss_out,
            gnss_height_ref,
            mag: mag_out,
            baro: baro_out,
            odo: odo_out,
            ros,
            onboard: onboard_out,
            onboard_height_ref: HeightRef::Msl,
            segments,
            stats,
            vehicle,
            firmware,
            params,
        }
    }
}

fn valid_imu(r: &ImuRaw) -> bool {
    r.omega_ib_b.iter().all(|x| x.is_finite())
        && r.f_b.iter().all(|x| x.is_finite())
        && r.omega_ib_b.amax() <= MAX_RATE_RADPS
        && r.f_b.amax() <= MAX_SPECIFIC_FORCE_MPS2
}

fn valid_height(h: f64) -> bool {
    h.is_finite() && h >= HEIGHT_RANGE_M.0 && h <= HEIGHT_RANGE_M.1
}

fn valid_latlon(lat: f64, lon: f64) -> bool {
    lat.is_finite()
        && lon.is_finite()
        && lat.abs() <= std::f64::consts::FRAC_PI_2
        && lon.abs() <= std::f64::consts::PI
}

fn valid_gnss(g: &GnssSample) -> bool {
    let nonneg = |v: &Option<Vector3<f64>>| v.is_none_or(|v| v.iter().all(|x| *x >= 0.0));
    g.is_finite()
        && valid_latlon(g.lat_rad, g.lon_rad)
        && valid_height(g.height_m)
        && nonneg(&g.pos_std_m)
        && nonneg(&g.vel_std_mps)
}

fn valid_mag(m: &MagSample) -> bool {
    m.field_b_t.iter().all(|x| x.is_finite()) && m.field_b_t.amax() <= MAX_FIELD_T
}

fn valid_baro(b: &BaroSample) -> bool {
    let ok =
        |v: Option<f64>, lo: f64, hi: f64| v.is_none_or(|x| x.is_finite() && x >= lo && x <= hi);
    (b.pressure_pa.is_some() || b.altitude_m.is_some())
        && ok(b.pressure_pa, 0.0, 2.0e5)
        && ok(b.altitude_m, HEIGHT_RANGE_M.0, HEIGHT_RANGE_M.1)
        && ok(b.temperature_k, 0.0, 500.0)
}

fn valid_pos(p: &PosRec) -> bool {
    valid_latlon(p.lat_rad, p.lon_rad)
        && valid_height(p.height_m)
        && p.vel_n_mps.is_none_or(|v| v.iter().all(|x| x.is_finite()))
}

struct SegClock {
    /// Sequence number of the first record of the segment.
    start_seq: u64,
    t_min: f64,
    t_max: f64,
}

/// The log's clock after outlier rejection and reboot detection.
struct Clock {
    accepted: Vec<bool>,
    segments: Vec<SegClock>,
    /// Accepted marks as (seq, t, segment), in file order.
    good: Vec<(u64, f64, usize)>,
    trust_lagging: bool,
}

impl Clock {
    fn build(mark_t: &[f64], mark_seq: &[u64]) -> Clock {
        let n = mark_t.len();
        let mut accepted = vec![false; n];
        let mut segments: Vec<SegClock> = Vec::new();
        let mut good = Vec::new();
        let idx: Vec<usize> = (0..n).filter(|&i| mark_t[i].is_finite()).collect();
        let mut cur: Option<f64> = None;
        // Do the marks after idx[j] stay on a new, earlier time line that `t` starts, below
        // `floor` (the old line), for REBOOT_PERSIST_S of their own time (or to the end of the
        // log)? A short excursion back that rejoins the old line is not a reboot.
        let reboot = |j: usize, t: f64, floor: f64| -> bool {
            let mut c = t;
            let mut count = 0;
            for &i in &idx[j + 1..] {
                let u = mark_t[i];
                if u >= floor || u < c - BACKSTEP_TOL_S || u > c + MAX_FORWARD_S {
                    return false;
                }
                c = c.max(u);
                count += 1;
                if count >= CONFIRM_MARKS && c - t >= REBOOT_PERSIST_S {
                    return true;
                }
            }
            count >= CONFIRM_MARKS
        };
        // Do the next marks continue the time line that a forward jump to `t` starts (a gap
        // in the log), rather than fall back to the old one (a corrupt stamp)? The last marks
        // of a log cannot be judged and are believed.
        let jump = |j: usize, t: f64| -> bool {
            let rest = &idx[(j + 1).min(idx.len())..(j + 1 + CONFIRM_MARKS).min(idx.len())];
            let mut c = t;
            for &i in rest {
                let u = mark_t[i];
                if !(u >= c - BACKSTEP_TOL_S && u <= c + MAX_FORWARD_S) {
                    return false;
                }
                c = c.max(u);
            }
            true
        };
        for (j, &i) in idx.iter().enumerate() {
            let t = mark_t[i];
            let new_segment = match cur {
                None => true,
                Some(c) => {
                    if t >= c - BACKSTEP_TOL_S && t <= c + BACKSTEP_TOL_S {
                        false
                    } else if t < c - BACKSTEP_TOL_S && reboot(j, t, c - BACKSTEP_TOL_S) {
                        true
                    } else if t > c + BACKSTEP_TOL_S && t <= c + MAX_FORWARD_S && jump(j, t) {
                        false
                    } else {
                        continue; // outlier
                    }
                }
            };
            if new_segment {
                segments.push(SegClock {
                    start_seq: if segments.is_empty() { 0 } else { mark_seq[i] },
                    t_min: t,
                    t_max: t,
                });
                cur = Some(t);
            } else {
                cur = cur.map(|c| c.max(t));
            }
            accepted[i] = true;
            let k = segments.len() - 1;
            if let Some(s) = segments.last_mut() {
                s.t_min = s.t_min.min(t);
                s.t_max = s.t_max.max(t);
            }
            good.push((mark_seq[i], t, k));
        }
        Clock {
            accepted,
            segments,
            good,
            trust_lagging: false,
        }
    }

    fn segment_of(&self, seq: u64) -> usize {
        let k = self.segments.partition_point(|s| s.start_seq <= seq);
        k.saturating_sub(1)
    }

    /// Is a lagging stamp `t` from record `seq` consistent with the clock?
    fn lag_ok(&self, seq: u64, t: f64) -> bool {
        if self.trust_lagging {
            return true;
        }
        let seg = self.segment_of(seq);
        let k = self.good.partition_point(|g| g.0 <= seq);
        // The clock just before and just after this record, within its segment.
        let before = k
            .checked_sub(1)
            .map(|j| self.good[j])
            .filter(|g| g.2 == seg)
            .map(|g| g.1);
        let after = self.good.get(k).filter(|g| g.2 == seg).map(|g| g.1);
        match (before.or(after), after.or(before)) {
            (Some(lo), Some(hi)) => t >= lo - LAG_BEHIND_S && t <= hi + LAG_AHEAD_S,
            _ => false,
        }
    }
}

/// Keep the items of the best rank whose time is consistent with the clock, increasing within
/// each segment, and whose values pass `valid`. Returns (segment, t, value) in file order.
fn filter<T>(
    items: Vec<Item<T>>,
    clock: &Clock,
    stats: &mut ReadStats,
    valid: impl Fn(&T) -> bool,
) -> Vec<(usize, f64, T)> {
    let Some(best) = items.iter().map(|i| i.rank).min() else {
        return Vec::new();
    };
    let mut out: Vec<(usize, f64, T)> = Vec::with_capacity(items.len());
    let mut last: Option<(usize, f64)> = None;
    for it in items.into_iter().filter(|i| i.rank == best) {
        if !it.t.is_finite() || !valid(&it.val) {
            stats.skip_sample(SkipReason::InvalidValue);
            continue;
        }
        let on_clock = match it.mark {
            Some(m) => clock.accepted.get(m).copied().unwrap_or(false),
            None => clock.lag_ok(it.seq, it.t),
        };
        if !on_clock || clock.segments.is_empty() {
            stats.skip_sample(SkipReason::TimeOutlier);
            continue;
        }
        let seg = clock.segment_of(it.seq);
        if let Some((ls, lt)) = last {
            if ls == seg && it.t <= lt {
                // Either this sample is late, or the one before it was a spike ahead of its
                // stream: if this one fits after the one before that, drop the spike.
                let before = out.len().checked_sub(2).map(|k| (out[k].0, out[k].1));
                if before.is_some_and(|(bs, bt)| bs == seg && it.t > bt) {
                    out.pop();
                    stats.skip_sample(SkipReason::TimeOutlier);
                } else {
                    stats.skip_sample(SkipReason::TimeNotIncreasing);
                    continue;
                }
            }
        }
        last = Some((seg, it.t));
        out.push((seg, it.t, it.val));
    }
    out
}

/// Split (segment, t, value) into values and per-segment index ranges.
fn split_values<T>(
    items: Vec<(usize, f64, T)>,
    nseg: usize,
) -> (Vec<T>, Vec<std::ops::Range<usize>>) {
    let mut counts = vec![0usize; nseg];
    for (s, _, _) in &items {
        if let Some(c) = counts.get_mut(*s) {
            *c += 1;
        }
    }
    let mut ranges = Vec::with_capacity(nseg);
    let mut start = 0;
    for c in counts {
        ranges.push(start..start + c);
        start += c;
    }
    (items.into_iter().map(|(_, _, v)| v).collect(), ranges)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

fn build_imu(
    id: u32,
    name: String,
    kind: ImuKind,
    kept: Vec<(usize, f64, ImuRaw)>,
    nseg: usize,
    first_starts_clock: bool,
) -> (ImuInstance, Vec<std::ops::Range<usize>>) {
    let intervals: Vec<f64> = kept
        .windows(2)
        .filter(|w| w[0].0 == w[1].0)
        .map(|w| w[1].1 - w[0].1)
        .collect();
    let period = median(intervals);
    let nominal_rate_hz = period.map_or(0.0, |p| 1.0 / p);
    let mut gaps = 0;
    let mut samples = Vec::with_capacity(kept.len());
    let mut prev: Option<(usize, f64)> = None;
    for &(seg, t, raw) in &kept {
        let since_prev = prev.filter(|p| p.0 == seg).map(|p| t - p.1);
        let max_dt = period.map(|p| GAP_FACTOR * p);
        let gap = since_prev.zip(max_dt).is_some_and(|(d, m)| d > m);
        gaps += usize::from(gap);
        let dt = match (raw.dt_log_s, since_prev, period) {
            // The log's own integration interval (PX4 sensor_combined).
            (Some(d), _, _) if d.is_finite() && d > 0.0 && max_dt.is_none_or(|m| d <= m) => d,
            // A rate snapshot held since the previous sample, or one period after a gap.
            (_, Some(d), Some(p)) => {
                if gap {
                    p
                } else {
                    d
                }
            }
            // The first sample of a segment: it only starts the clock (ROS), or it holds over
            // one period (the autopilot logs, whose first record follows unlogged samples).
            (_, _, Some(_)) if first_starts_clock => 0.0,
            (_, _, Some(p)) => p,
            // A lone sample with no interval anywhere: there is no time scale but a unit one.
            _ => raw
                .dt_log_s
                .filter(|d| d.is_finite() && *d > 0.0)
                .unwrap_or(1.0),
        };
        samples.push(ImuSample::from_rates(t, dt, raw.omega_ib_b, raw.f_b));
        prev = Some((seg, t));
    }
    let (_, ranges) = split_values(kept, nseg);
    (
        ImuInstance {
            id,
            name,
            kind,
            samples,
            nominal_rate_hz,
            gaps,
        },
        ranges,
    )
}

/// Pair each onboard position with the nearest velocity and attitude of the same segment.
fn pair_onboard(
    pos: Vec<(usize, f64, PosRec)>,
    vel: Vec<(usize, f64, Vector3<f64>)>,
    att: Vec<(usize, f64, [f64; 3])>,
) -> Vec<(usize, f64, OnboardEstimate)> {
    let mut out = Vec::with_capacity(pos.len());
    let mut iv = 0;
    let mut ia = 0;
    for (seg, t, p) in pos {
        let v = p
            .vel_n_mps
            .or_else(|| nearest(&vel, &mut iv, seg, t).copied());
        let a = nearest(&att, &mut ia, seg, t).copied();
        out.push((
            seg,
            t,
            OnboardEstimate {
                t_s: t,
                lat_rad: p.lat_rad,
                lon_rad: p.lon_rad,
                height_m: p.height_m,
                vel_n_mps: v,
                roll_rad: a.map(|a| a[0]),
                pitch_rad: a.map(|a| a[1]),
                yaw_rad: a.map(|a| a[2]),
            },
        ));
    }
    out
}

/// Nearest item to (seg, t) within [`MATCH_TOL_S`]; `cursor` walks forward as `t` increases.
fn nearest<'a, T>(
    items: &'a [(usize, f64, T)],
    cursor: &mut usize,
    seg: usize,
    t: f64,
) -> Option<&'a T> {
    let before = |i: &(usize, f64, T)| i.0 < seg || (i.0 == seg && i.1 <= t);
    // Items are sorted by (segment, time); move the cursor to the last item at or before (seg, t).
    while *cursor + 1 < items.len() && before(&items[*cursor + 1]) {
        *cursor += 1;
    }
    let mut best: Option<(f64, &T)> = None;
    for j in [*cursor, *cursor + 1] {
        if let Some(it) = items.get(j) {
            let d = (it.1 - t).abs();
            if it.0 == seg && d <= MATCH_TOL_S && best.is_none_or(|b| d < b.0) {
                best = Some((d, &it.2));
            }
        }
    }
    best.map(|b| b.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clock(ts: &[f64]) -> Clock {
        let seqs: Vec<u64> = (1..=ts.len() as u64).collect();
        Clock::build(ts, &seqs)
    }

    #[test]
    fn reboot_starts_a_segment() {
        let c = clock(&[10.0, 11.0, 12.0, 1.0, 2.0, 3.0, 4.0]);
        assert_eq!(c.segments.len(), 2);
        assert_eq!(c.segments[1].start_seq, 4);
        assert!(c.accepted.iter().all(|a| *a));
        assert_eq!(c.segment_of(3), 0);
        assert_eq!(c.segment_of(4), 1);
    }

    #[test]
    fn single_corrupt_stamp_is_an_outlier_not_a_reboot() {
        let c = clock(&[10.0, 11.0, 1.0e9, 12.0, 13.0, 0.5, 14.0, 15.0]);
        assert_eq!(c.segments.len(), 1);
        assert_eq!(
            c.accepted,
            vec![true, true, false, true, true, false, true, true]
        );
    }

    #[test]
    fn short_excursion_back_is_not_a_reboot() {
        // The SITL glitch in ap_quadplane_sitl_tlog: 1.4 s back for half a second, then the
        // old time line again.
        let c = clock(&[
            611.5, 611.9, 610.5, 610.5, 610.8, 610.8, 611.0, 612.0, 612.5, 613.0,
        ]);
        assert_eq!(c.segments.len(), 1);
        assert_eq!(
            c.accepted,
            vec![true, true, false, false, false, false, true, true, true, true]
        );
    }

    #[test]
    fn reboot_at_end_of_log_needs_only_a_few_marks() {
        let c = clock(&[100.0, 101.0, 5.0, 5.1, 5.2, 5.3]);
        assert_eq!(c.segments.len(), 2);
    }

    #[test]
    fn corrupt_stamp_within_forward_range_makes_no_segment() {
        let mut ts: Vec<f64> = (0..40).map(|k| 100.0 + 0.1 * f64::from(k)).collect();
        ts[20] += 100.0;
        let c = clock(&ts);
        assert_eq!(c.segments.len(), 1);
        assert!(!c.accepted[20]);
        assert_eq!(c.accepted.iter().filter(|a| **a).count(), 39);
    }

    #[test]
    fn jitter_below_tolerance_stays_in_segment() {
        let c = clock(&[10.0, 10.5, 10.2, 10.9, 11.0]);
        assert_eq!(c.segments.len(), 1);
        assert!(c.accepted.iter().all(|a| *a));
    }

    #[test]
    fn nearest_respects_segment_and_tolerance() {
        let items = vec![(0usize, 1.0, 'a'), (0, 3.0, 'b'), (1, 1.05, 'c')];
        let mut cur = 0;
        assert_eq!(nearest(&items, &mut cur, 0, 1.1), Some(&'a'));
        assert_eq!(nearest(&items, &mut cur, 0, 2.0), None);
        assert_eq!(nearest(&items, &mut cur, 0, 2.9), Some(&'b'));
        // Same time, other segment: not a match.
        assert_eq!(nearest(&items, &mut cur, 1, 3.0), None);
        let mut cur = 0;
        assert_eq!(nearest(&items, &mut cur, 1, 1.0), Some(&'c'));
    }
}
