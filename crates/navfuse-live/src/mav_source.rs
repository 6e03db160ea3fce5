//! A MAVLink vehicle as a live source.
//!
//! * Link: any connection string of [`crate::mav_link`].
//! * Vehicle: the configured `target_system` (and `target_component`), or the first autopilot
//!   whose HEARTBEAT is heard (not a ground station, not `MAV_AUTOPILOT_INVALID`). Messages of
//!   other systems are counted and ignored.
//! * Out: a HEARTBEAT every second; once the vehicle is heard, MAV_CMD_SET_MESSAGE_INTERVAL for
//!   HIGHRES_IMU and GPS_RAW_INT at the configured rates, repeated each second until a
//!   COMMAND_ACK accepts it; after [`SET_INTERVAL_TRIES`] without, REQUEST_DATA_STREAM
//!   (raw sensors, extended status, position) as older autopilots want.
//! * In: HIGHRES_IMU when it comes, else SCALED_IMU / RAW_IMU (RAW_IMU only from ArduPilot, which
//!   fills it with scaled values); GPS_RAW_INT, and GPS2_RAW while no GPS_RAW_INT arrives;
//!   magnetometer and barometer when HIGHRES_IMU flags them updated, SCALED_PRESSURE. Times are
//!   the autopilot's (`time_usec`, `time_boot_ms`). The conversion to SI is the tlog reader's
//!   ([`navfuse_logs::mavmsg`]).
//! * Limits: a token bucket of `max_frames_per_s` (one second of burst) drops and counts a flood
//!   before any parsing; datagrams over `max_datagram_bytes` are dropped by the link; the frame
//!   buffer never holds more than one incomplete frame.
//! * Signing (optional): signed frames must verify with the configured key (and a fresh
//!   timestamp); unsigned ones are rejected when `require` is set. Outgoing frames are signed.
//! * Time of arrival: every decision that depends on when a frame came (the flood limit, which
//!   IMU message is fresh) uses the link's arrival stamp, never a clock read of its own. With
//!   `record_tlog`, every checked frame is written with that stamp as a tlog record, so
//!   `connection = "tlog:FILE"` on the recording replays the session to the row.

use crate::config::MavlinkConfig;
use crate::imu_line::ForwardHold;
use crate::mav_link::{Address, Every, Link};
use crate::serial::{Counters, Read};
use crate::{LiveError, Source};
// REQUEST_DATA_STREAM is deprecated in the dialect, and used here on purpose: it is the
// fallback for autopilots that do not accept SET_MESSAGE_INTERVAL.
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavMessage, MavResult, MavType, COMMAND_LONG_DATA,
};
#[allow(deprecated)]
use mavlink::dialects::ardupilotmega::{MavDataStream, REQUEST_DATA_STREAM_DATA};
use mavlink::{MavHeader, MavlinkVersion, SigningConfig, SigningData};
use navfuse_core::Sample;
use navfuse_logs::convert::{MS, US};
use navfuse_logs::mavmsg::{self, Frame, HIGHRES_ABS_PRESSURE_BIT, HIGHRES_MAG_BITS, IFLAG_SIGNED};
use std::collections::VecDeque;
use std::io::Write as _;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// SET_MESSAGE_INTERVAL attempts before falling back to REQUEST_DATA_STREAM.
pub const SET_INTERVAL_TRIES: u32 = 3;
const HEARTBEAT_EVERY: Duration = Duration::from_secs(1);
const REQUEST_EVERY: Duration = Duration::from_secs(1);
/// A message kind counts as "arriving" for this long after its last frame (us).
const FRESH_US: u64 = 2_000_000;
const MSG_HIGHRES_IMU: u32 = 105;
const MSG_GPS_RAW_INT: u32 = 24;

/// What the source did about stream requests (shared with the caller for the summary).
#[derive(Debug, Default)]
pub struct RequestStatus {
    /// SET_MESSAGE_INTERVAL commands sent.
    pub set_interval_sent: AtomicU64,
    /// ... of which a COMMAND_ACK accepted.
    pub set_interval_accepted: AtomicU64,
    /// REQUEST_DATA_STREAM messages sent (the fallback).
    pub data_stream_sent: AtomicU64,
    /// Frames from systems other than the vehicle.
    pub other_system: AtomicU64,
    /// The vehicle's system id once chosen (0 = none yet).
    pub vehicle: AtomicU64,
}

/// Per-message request state.
struct Wanted {
    msg_id: u32,
    interval_us: f32,
    accepted: bool,
}

/// The MAVLink source.
pub struct MavlinkSource {
    cfg: MavlinkConfig,
    link: Link,
    counters: Arc<Counters>,
    pub status: Arc<RequestStatus>,
    signing: Option<SigningData>,
    require_signed: bool,
    buf: Vec<u8>,
    ready: VecDeque<Sample>,
    seq: u8,
    out: Vec<u8>,
    vehicle: Option<(u32, u8)>,
    autopilot: Option<u32>,
    wanted: Vec<Wanted>,
    tries: u32,
    fallback: bool,
    heartbeat: Every,
    last_request: Option<Instant>,
    tokens: f64,
    /// Arrival stamps (Unix us, from the link) of the last refill and of the last
    /// HIGHRES_IMU and GPS_RAW_INT.
    last_refill_us: Option<u64>,
    hold: ForwardHold,
    highres_at_us: Option<u64>,
    gps1_at_us: Option<u64>,
    /// The arrival stamp of the frames being handled.
    now_us: u64,
    record: Option<Recorder>,
}

/// The session's frames as a tlog: arrival stamp (big-endian Unix us) and frame bytes. The
/// file is made at the first frame, so a run that hears nothing leaves an earlier recording of
/// the same name as it was.
struct Recorder {
    path: std::path::PathBuf,
    out: Option<std::io::BufWriter<std::fs::File>>,
    frames: u64,
    error: Option<String>,
}

impl Recorder {
    fn write(&mut self, stamp_us: u64, frame: &[u8]) {
        if self.error.is_some() {
            return;
        }
        if self.out.is_none() {
            match std::fs::File::create(&self.path) {
                Ok(f) => self.out = Some(std::io::BufWriter::new(f)),
                Err(e) => {
                    self.error = Some(e.to_string());
                    return;
                }
            }
        }
        let Some(out) = self.out.as_mut() else {
            return;
        };
        let r = out
            .write_all(&stamp_us.to_be_bytes())
            .and_then(|()| out.write_all(frame));
        match r {
            Ok(()) => self.frames += 1,
            // The navigation goes on; the summary says the recording stopped and why.
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    fn flush(&mut self) {
        if let (None, Some(out)) = (&self.error, self.out.as_mut()) {
            if let Err(e) = out.flush() {
                self.error = Some(e.to_string());
            }
        }
    }
}

impl MavlinkSource {
    pub fn open(cfg: &MavlinkConfig) -> Result<Self, LiveError> {
        let addr = Address::parse(&cfg.connection).map_err(|msg| {
            navfuse_config::ConfigError::rule(
                "sources.mavlink.connection",
                format!("sources.mavlink.connection: {msg}"),
            )
        })?;
        let counters = Arc::new(Counters::default());
        let link = Link::open(&addr, cfg.max_datagram_bytes, counters.clone()).map_err(|e| {
            LiveError::Read {
                path: cfg.connection.clone(),
                source: e,
            }
        })?;
        let (signing, require_signed) = match &cfg.signing {
            Some(s) => {
                let key = s.key()?;
                let c = SigningConfig::new(key, s.link_id, true, !s.require);
                (Some(SigningData::from_config(c)), s.require)
            }
            None => (None, false),
        };
        let record = cfg.record_tlog.as_ref().map(|path| Recorder {
            path: path.clone(),
            out: None,
            frames: 0,
            error: None,
        });
        let interval = |hz: f64| (1.0e6 / hz) as f32;
        Ok(MavlinkSource {
            wanted: vec![
                Wanted {
                    msg_id: MSG_HIGHRES_IMU,
                    interval_us: interval(cfg.imu_rate_hz),
                    accepted: false,
                },
                Wanted {
                    msg_id: MSG_GPS_RAW_INT,
                    interval_us: interval(cfg.gnss_rate_hz),
                    accepted: false,
                },
            ],
            cfg: cfg.clone(),
            link,
            counters,
            status: Arc::new(RequestStatus::default()),
            signing,
            require_signed,
            buf: Vec::with_capacity(4096),
            ready: VecDeque::new(),
            seq: 0,
            out: Vec::with_capacity(300),
            vehicle: None,
            autopilot: None,
            tries: 0,
            fallback: false,
            heartbeat: Every::new(HEARTBEAT_EVERY),
            last_request: None,
            tokens: cfg.max_frames_per_s,
            last_refill_us: None,
            hold: ForwardHold::default(),
            highres_at_us: None,
            gps1_at_us: None,
            now_us: 0,
            record,
        })
    }

    /// The link's local address (for a `udpin:...:0` in tests).
    pub fn local_addr(&self) -> Option<std::net::SocketAddr> {
        self.link.local_addr()
    }

    fn send(&mut self, msg: &MavMessage) {
        let header = MavHeader {
            system_id: u32::from(self.cfg.system_id),
            component_id: self.cfg.component_id,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        self.out.clear();
        if mavlink::write_versioned_msg_signed(
            &mut self.out,
            MavlinkVersion::V2,
            header,
            msg,
            self.signing.as_ref(),
        )
        .is_ok()
        {
            let out = std::mem::take(&mut self.out);
            self.link.send(&out);
            self.out = out;
        }
    }

    /// Heartbeat and stream requests, on the wall clock.
    #[allow(deprecated)]
    fn tick(&mut self) {
        let now = Instant::now();
        if self.heartbeat.due(now) {
            self.send(&crate::mav_link::heartbeat());
        }
        let Some((sys, comp)) = self.vehicle else {
            return;
        };
        if self.last_request.is_some_and(|t| now - t < REQUEST_EVERY) {
            return;
        }
        let pending: Vec<(u32, f32)> = self
            .wanted
            .iter()
            .filter(|w| !w.accepted)
            .map(|w| (w.msg_id, w.interval_us))
            .collect();
        if pending.is_empty() || self.fallback {
            return;
        }
        self.last_request = Some(now);
        let (target_system, target_component) = (sys as u8, comp);
        if self.tries < SET_INTERVAL_TRIES {
            self.tries += 1;
            for (id, us) in pending {
                self.status.set_interval_sent.fetch_add(1, Relaxed);
                self.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                    param1: id as f32,
                    param2: us,
                    param3: 0.0,
                    param4: 0.0,
                    param5: 0.0,
                    param6: 0.0,
                    param7: 0.0,
                    command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    target_system,
                    target_component,
                    confirmation: (self.tries - 1) as u8,
                }));
            }
        } else {
            // No COMMAND_ACK accepted it: ask the way older autopilots (and ArduPilot's
            // stream groups) understand. GPS_RAW_INT is in the extended-status group there.
            self.fallback = true;
            let imu = self.cfg.imu_rate_hz.round().clamp(1.0, 65_535.0) as u16;
            let gnss = self.cfg.gnss_rate_hz.round().clamp(1.0, 65_535.0) as u16;
            for (stream, rate) in [
                (MavDataStream::MAV_DATA_STREAM_RAW_SENSORS, imu),
                (MavDataStream::MAV_DATA_STREAM_EXTENDED_STATUS, gnss),
                (MavDataStream::MAV_DATA_STREAM_POSITION, gnss),
            ] {
                self.status.data_stream_sent.fetch_add(1, Relaxed);
                self.send(&MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
                    req_message_rate: rate,
                    target_system,
                    target_component,
                    req_stream_id: stream,
                    start_stop: 1,
                }));
            }
        }
    }

    /// The flood limit: true when this frame may pass.
    fn admit(&mut self) -> bool {
        let now = self.now_us;
        let rate = self.cfg.max_frames_per_s;
        let dt_s = self
            .last_refill_us
            .map_or(0.0, |t| now.saturating_sub(t) as f64 * 1e-6);
        self.tokens = (self.tokens + dt_s * rate).min(rate);
        self.last_refill_us = Some(now);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            self.counters.rate_dropped.fetch_add(1, Relaxed);
            false
        }
    }

    /// Signing policy for one checked frame.
    fn signature_ok(&self, f: &[u8], version: MavlinkVersion) -> bool {
        let signed = version == MavlinkVersion::V2 && f[2] & IFLAG_SIGNED != 0;
        match (&self.signing, signed) {
            (None, _) => true,
            (Some(sd), true) => {
                let mut raw = mavlink::MAVLinkV2MessageRaw::new();
                raw.as_mut_slice()[..f.len()].copy_from_slice(f);
                let ok = sd.verify_signature(&raw);
                if !ok {
                    self.counters.bad_signatures.fetch_add(1, Relaxed);
                }
                ok
            }
            (Some(_), false) => {
                if self.require_signed {
                    self.counters.unsigned_rejected.fetch_add(1, Relaxed);
                }
                !self.require_signed
            }
        }
    }

    /// Frame the buffered bytes and handle every complete frame.
    fn frames(&mut self) {
        let mut pos = 0;
        let mut junk = 0u64;
        let buf = std::mem::take(&mut self.buf);
        self.now_us = self.link.stamp_us();
        while pos < buf.len() {
            match mavmsg::check_frame(&buf[pos..]) {
                Frame::Good { len, version } => {
                    let f = &buf[pos..pos + len];
                    pos += len;
                    if let Some(r) = self.record.as_mut() {
                        r.write(self.now_us, f);
                    }
                    if !self.admit() || !self.signature_ok(f, version) {
                        continue;
                    }
                    self.counters.lines.fetch_add(1, Relaxed);
                    let ids = mavmsg::source_ids(f, version);
                    match mavmsg::parse(f, version) {
                        Some(msg) => self.handle(ids, &msg),
                        None => {
                            // A message this dialect does not know, or an out-of-range enum.
                            self.counters.bad_lines.fetch_add(1, Relaxed);
                        }
                    }
                }
                Frame::PastEnd => break,
                Frame::Bad => {
                    junk += 1;
                    pos += 1;
                }
            }
        }
        self.counters.corrupt_bytes.fetch_add(junk, Relaxed);
        let mut buf = buf;
        buf.drain(..pos);
        self.buf = buf;
    }

    fn is_vehicle(&self, (sys, comp): (u32, u8)) -> bool {
        self.vehicle
            .is_some_and(|(s, c)| s == sys && (self.cfg.target_component == 0 || c == comp))
    }

    fn push(&mut self, s: Sample) {
        self.counters.samples.fetch_add(1, Relaxed);
        self.ready.push_back(s);
    }

    fn handle(&mut self, ids: (u32, u8), msg: &MavMessage) {
        if let MavMessage::HEARTBEAT(hb) = msg {
            let autopilot = hb.autopilot as u32;
            let is_autopilot = hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
                && hb.mavtype != MavType::MAV_TYPE_GCS;
            let wanted = (self.cfg.target_system == 0
                || ids.0 == u32::from(self.cfg.target_system))
                && (self.cfg.target_component == 0 || ids.1 == self.cfg.target_component);
            if self.vehicle.is_none() && is_autopilot && wanted {
                self.vehicle = Some(ids);
                self.autopilot = Some(autopilot);
                self.status.vehicle.store(u64::from(ids.0), Relaxed);
            }
            return;
        }
        if !self.is_vehicle(ids) {
            self.status.other_system.fetch_add(1, Relaxed);
            return;
        }
        let now = self.now_us;
        match msg {
            MavMessage::COMMAND_ACK(a)
                if a.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
                    && a.result == MavResult::MAV_RESULT_ACCEPTED =>
            {
                // The ACK does not say which message: the oldest pending request is answered.
                if let Some(w) = self.wanted.iter_mut().find(|w| !w.accepted) {
                    w.accepted = true;
                    self.status.set_interval_accepted.fetch_add(1, Relaxed);
                }
            }
            MavMessage::HIGHRES_IMU(m) => {
                self.highres_at_us = Some(now);
                let h = mavmsg::highres_imu(m);
                let s = self.hold.push(h.t_s, h.omega_ib_b, h.f_b);
                self.push(Sample::Imu(s));
                let fields = m.fields_updated.bits();
                if fields & HIGHRES_MAG_BITS == HIGHRES_MAG_BITS {
                    self.push(Sample::Mag(h.mag));
                }
                if fields & HIGHRES_ABS_PRESSURE_BIT != 0 {
                    self.push(Sample::Baro(h.baro));
                }
            }
            MavMessage::SCALED_IMU(m) if self.highres_stale(now) => {
                let t = f64::from(m.time_boot_ms) * MS;
                self.scaled(t, [m.xacc, m.yacc, m.zacc], [m.xgyro, m.ygyro, m.zgyro]);
                if let Some(mag) = mavmsg::mag_mgauss(t, [m.xmag, m.ymag, m.zmag]) {
                    self.push(Sample::Mag(mag));
                }
            }
            MavMessage::RAW_IMU(m)
                if self.highres_stale(now)
                    && self.autopilot == Some(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA as u32) =>
            {
                let t = m.time_usec as f64 * US;
                self.scaled(t, [m.xacc, m.yacc, m.zacc], [m.xgyro, m.ygyro, m.zgyro]);
            }
            MavMessage::GPS_RAW_INT(m) => {
                self.gps1_at_us = Some(now);
                self.push(Sample::Gnss(mavmsg::gps_raw_int(m)));
            }
            MavMessage::GPS2_RAW(m) if stale(self.gps1_at_us, now) => {
                self.push(Sample::Gnss(mavmsg::gps2_raw(m)));
            }
            MavMessage::SCALED_PRESSURE(m) => self.push(Sample::Baro(mavmsg::scaled_pressure(m))),
            _ => {}
        }
    }

    fn highres_stale(&self, now_us: u64) -> bool {
        stale(self.highres_at_us, now_us)
    }

    fn scaled(&mut self, t: f64, acc_mg: [i16; 3], gyro_mrad: [i16; 3]) {
        let (w, f) = mavmsg::scaled_imu_rates(acc_mg, gyro_mrad);
        let s = self.hold.push(t, w, f);
        self.push(Sample::Imu(s));
    }
}

/// No frame of a kind since `FRESH_US` before `now_us` (or none at all).
fn stale(last_us: Option<u64>, now_us: u64) -> bool {
    last_us.is_none_or(|t| now_us.saturating_sub(t) > FRESH_US)
}

impl Source for MavlinkSource {
    fn name(&self) -> &str {
        "mavlink"
    }

    fn loses_unread(&self) -> bool {
        self.link.is_udp()
    }

    fn poll(&mut self) -> Result<Option<Sample>, LiveError> {
        if let Some(s) = self.ready.pop_front() {
            return Ok(Some(s));
        }
        self.tick();
        let mut buf = std::mem::take(&mut self.buf);
        let r = self.link.recv(&mut buf);
        self.buf = buf;
        match r {
            Read::Data(_) => {
                self.frames();
                if let Some(rec) = self.record.as_mut() {
                    rec.flush();
                }
            }
            Read::Closed => {
                self.counters
                    .corrupt_bytes
                    .fetch_add(self.buf.len() as u64, Relaxed);
                self.buf.clear();
            }
            Read::Nothing => {}
        }
        Ok(self.ready.pop_front())
    }

    fn ready(&mut self) -> Option<Sample> {
        self.ready.pop_front()
    }

    fn ended(&self) -> bool {
        self.link.ended() && self.ready.is_empty()
    }

    fn counters(&self) -> Arc<Counters> {
        self.counters.clone()
    }

    fn summary(&self) -> Option<String> {
        let st = &self.status;
        let vehicle = match self.vehicle {
            Some((s, c)) => format!("vehicle system {s} component {c}"),
            None => "no vehicle heard".to_string(),
        };
        let record = match &self.record {
            Some(Recorder {
                path,
                frames,
                error: None,
                ..
            }) => format!("; {frames} frames recorded to {}", path.display()),
            Some(Recorder {
                path,
                frames,
                error: Some(e),
                ..
            }) => format!(
                "; recording to {} stopped after {frames} frames: {e}",
                path.display()
            ),
            None => String::new(),
        };
        Some(format!(
            "{vehicle}; SET_MESSAGE_INTERVAL {} sent, {} accepted; REQUEST_DATA_STREAM {} sent; {} frames from other systems{record}",
            st.set_interval_sent.load(Relaxed),
            st.set_interval_accepted.load(Relaxed),
            st.data_stream_sent.load(Relaxed),
            st.other_system.load(Relaxed),
        ))
    }
}
