//! MAVLink telemetry logs (`.tlog`): records of an 8-byte big-endian microsecond Unix stamp
//! (the ground station's receive time) followed by one MAVLink v1 or v2 frame.
//!
//! Framing is done here, not by the `mavlink` crate's stream reader (whose `file:` transport
//! drops the stamps): each frame is sized from its header, its checksum checked with the
//! dialect's CRC_EXTRA, and only then its payload handed to `MavMessage::parse`. A record that
//! does not check out moves the reader on by one byte. Sample times come from the autopilot's
//! own clock in the messages (`time_usec`, `time_boot_ms`), not from the receive stamps.
//! Framing and the per-message conversion to SI live in [`crate::mavmsg`], shared with the live
//! MAVLink source.

use mavlink::dialects::ardupilotmega::{
    MavMessage, HIGHRES_IMU_DATA, RAW_IMU_DATA, STATUSTEXT_DATA,
};
use mavlink::{MavlinkVersion, Message};
use navfuse_core::Vector3;

use crate::assemble::{Collector, ImuRaw, PosRec};
use crate::convert::{mav_type_name, packed_version, CM, DEG_E7, MM, MS, US};
use crate::mavmsg::{self, check_frame, msg_id, Frame, STX_V1, STX_V2, V1_HEADER, V2_HEADER};
use crate::types::{ImuKind, LogData, LogFormat, SkipReason};

const STAMP_LEN: usize = 8;

const MAV_AUTOPILOT_ARDUPILOTMEGA: u32 = 3;
const MAV_AUTOPILOT_INVALID: u32 = 8;
const MAV_AUTOPILOT_PX4: u32 = 12;
const MAV_TYPE_GCS: u32 = 6;

/// Does a tlog record start at the beginning of `bytes`? (Used by format detection.)
pub(crate) fn looks_like_tlog(bytes: &[u8]) -> bool {
    let Some(&stx) = bytes.get(STAMP_LEN) else {
        return false;
    };
    if stx != STX_V1 && stx != STX_V2 {
        return false;
    }
    if matches!(check_frame(&bytes[STAMP_LEN..]), Frame::Good { .. }) {
        return true;
    }
    // A damaged first frame: accept a plausible receive stamp (years 2000 to 2100).
    let stamp = u64::from_be_bytes([
        bytes[0], bytes[1], bytes[2], bytes[3], bytes[4], bytes[5], bytes[6], bytes[7],
    ]);
    (946_684_800_000_000..4_102_444_800_000_000).contains(&stamp)
}

/// Which autopilot the log follows.
#[derive(Default)]
struct Autopilot {
    sysid: Option<u32>,
    autopilot: Option<u32>,
    mav_type: Option<u32>,
}

pub(crate) fn read(bytes: &[u8]) -> LogData {
    let mut col = Collector::new(LogFormat::Tlog, bytes.len());
    let mut ap = Autopilot::default();
    let mut firmware_text: Option<String> = None;
    let mut frame_text: Option<String> = None;
    let mut version_number: Option<String> = None;
    let mut streams = ImuStreams::default();

    let mut pos = 0usize;
    // Start of the current run of skipped bytes, and where in it a frame first ran past the
    // end of the file (which makes the run's tail a cut record rather than garbage).
    let mut skip_from: Option<usize> = None;
    let mut past_end_at: Option<usize> = None;
    while pos < bytes.len() {
        let rest = &bytes[pos..];
        let frame = if rest.len() <= STAMP_LEN {
            Frame::PastEnd
        } else {
            check_frame(&rest[STAMP_LEN..])
        };
        match frame {
            Frame::Good { len, version } => {
                flush_skip(&mut col, &mut skip_from, &mut past_end_at, pos);
                let f = &rest[STAMP_LEN..STAMP_LEN + len];
                let record_len = STAMP_LEN + len;
                let (header, sysid) = match version {
                    MavlinkVersion::V1 => (V1_HEADER, u32::from(f[3])),
                    MavlinkVersion::V2 => (V2_HEADER, u32::from(f[5])),
                };
                let id = msg_id(f, version);
                let payload = &f[header..header + f[1] as usize];
                match MavMessage::parse(version, id, payload) {
                    Ok(msg) => {
                        let stamp_us = u64::from_be_bytes(
                            rest[..STAMP_LEN].try_into().expect("STAMP_LEN bytes"),
                        );
                        col.note_utc(stamp_us as f64 * 1e-6);
                        col.stats.record(msg.message_name(), record_len);
                        col.begin_record();
                        let ctx = Ctx {
                            sysid,
                            ap: &mut ap,
                            firmware_text: &mut firmware_text,
                            frame_text: &mut frame_text,
                            version_number: &mut version_number,
                            streams: &mut streams,
                        };
                        handle(&mut col, ctx, &msg);
                    }
                    Err(_) => {
                        // A good checksum frames the record, so move past all of it.
                        col.stats.skip(
                            SkipReason::Malformed,
                            1,
                            record_len as u64,
                            Some(pos as u64),
                        );
                    }
                }
                pos += record_len;
            }
            Frame::PastEnd => {
                skip_from.get_or_insert(pos);
                past_end_at.get_or_insert(pos);
                pos += 1;
            }
            Frame::Bad => {
                skip_from.get_or_insert(pos);
                pos += 1;
            }
        }
    }
    if let Some(start) = skip_from {
        match past_end_at {
            Some(cut) => {
                if cut > start {
                    col.stats.skip(
                        SkipReason::Resync,
                        0,
                        (cut - start) as u64,
                        Some(start as u64),
                    );
                }
                col.stats.skip(
                    SkipReason::Truncated,
                    1,
                    (bytes.len() - cut) as u64,
                    Some(cut as u64),
                );
                col.stats.truncated = true;
            }
            None => col.stats.skip(
                SkipReason::Resync,
                0,
                (bytes.len() - start) as u64,
                Some(start as u64),
            ),
        }
    }

    // Without a version in the log, at least the autopilot family from its HEARTBEAT.
    let family = ap.autopilot.map(|a| match a {
        MAV_AUTOPILOT_ARDUPILOTMEGA => "ArduPilot (version not in log)".to_string(),
        MAV_AUTOPILOT_PX4 => "PX4 (version not in log)".to_string(),
        other => format!("MAV_AUTOPILOT {other} (version not in log)"),
    });
    col.firmware = firmware_text.or(version_number).or(family);
    col.vehicle = match (ap.mav_type.map(mav_type_name), frame_text) {
        (Some(t), Some(f)) => Some(format!("{t} ({f})")),
        (Some(t), None) => Some(t),
        (None, Some(f)) => Some(f),
        (None, None) => None,
    };
    col.finish()
}

/// Count a finished run of skipped bytes that ended at a good record at `end`. A frame that
/// seemed to run past the end of the file inside that run was a false start: all of it is
/// resync garbage.
fn flush_skip(
    col: &mut Collector,
    from: &mut Option<usize>,
    past_end: &mut Option<usize>,
    end: usize,
) {
    if let Some(start) = from.take() {
        col.stats.skip(
            SkipReason::Resync,
            0,
            (end - start) as u64,
            Some(start as u64),
        );
    }
    *past_end = None;
}

#[derive(Default)]
struct ImuStreams {
    raw: Option<usize>,
    scaled: [Option<usize>; 3],
    highres: Vec<(u8, usize)>,
}

struct Ctx<'a> {
    sysid: u32,
    ap: &'a mut Autopilot,
    firmware_text: &'a mut Option<String>,
    frame_text: &'a mut Option<String>,
    version_number: &'a mut Option<String>,
    streams: &'a mut ImuStreams,
}

/// `scaled(...)` with the fields of any SCALED_IMU message.
macro_rules! scaled_fields {
    ($col:expr, $ctx:expr, $idx:expr, $m:expr) => {
        scaled(
            $col,
            $ctx.streams,
            $idx,
            $m.time_boot_ms,
            $m.xacc,
            $m.yacc,
            $m.zacc,
            $m.xgyro,
            $m.ygyro,
            $m.zgyro,
            [$m.xmag, $m.ymag, $m.zmag],
        )
    };
}

/// Push one message of the autopilot into the collector (or into what the log says about
/// the autopilot).
fn handle(col: &mut Collector, ctx: Ctx<'_>, msg: &MavMessage) {
    if let MavMessage::HEARTBEAT(hb) = msg {
        let autopilot = hb.autopilot as u32;
        let mav_type = hb.mavtype as u32;
        if ctx.ap.sysid.is_none() && autopilot != MAV_AUTOPILOT_INVALID && mav_type != MAV_TYPE_GCS
        {
            ctx.ap.sysid = Some(ctx.sysid);
            ctx.ap.autopilot = Some(autopilot);
            ctx.ap.mav_type = Some(mav_type);
        }
        return;
    }
    let sensor = matches!(
        msg,
        MavMessage::RAW_IMU(_)
            | MavMessage::SCALED_IMU(_)
            | MavMessage::SCALED_IMU2(_)
            | MavMessage::SCALED_IMU3(_)
            | MavMessage::HIGHRES_IMU(_)
            | MavMessage::GPS_RAW_INT(_)
            | MavMessage::GLOBAL_POSITION_INT(_)
            | MavMessage::ATTITUDE(_)
            | MavMessage::SCALED_PRESSURE(_)
            | MavMessage::SYSTEM_TIME(_)
            | MavMessage::STATUSTEXT(_)
            | MavMessage::AUTOPILOT_VERSION(_)
            | MavMessage::PARAM_VALUE(_)
    );
    if !sensor {
        return;
    }
    if ctx.ap.sysid.is_some_and(|s| s != ctx.sysid) {
        col.stats.skip_sample(SkipReason::OtherSystem);
        return;
    }
    match msg {
        MavMessage::RAW_IMU(m) => raw_imu(col, ctx, m),
        // The three SCALED_IMU messages have the same fields in different types.
        MavMessage::SCALED_IMU(m) => scaled_fields!(col, ctx, 0, m),
        MavMessage::SCALED_IMU2(m) => scaled_fields!(col, ctx, 1, m),
        MavMessage::SCALED_IMU3(m) => scaled_fields!(col, ctx, 2, m),
        MavMessage::HIGHRES_IMU(m) => highres_imu(col, ctx.streams, m),
        MavMessage::GPS_RAW_INT(m) => {
            if m.time_usec == 0 {
                col.stats.skip_sample(SkipReason::NoTime);
                return;
            }
            col.push_gnss(0, mavmsg::gps_raw_int(m), true);
        }
        MavMessage::GLOBAL_POSITION_INT(m) => {
            let t = f64::from(m.time_boot_ms) * MS;
            col.push_pos(
                0,
                t,
                PosRec {
                    lat_rad: f64::from(m.lat) * DEG_E7,
                    lon_rad: f64::from(m.lon) * DEG_E7,
                    height_m: f64::from(m.alt) * MM,
                    vel_n_mps: Some(Vector3::new(
                        f64::from(m.vx) * CM,
                        f64::from(m.vy) * CM,
                        f64::from(m.vz) * CM,
                    )),
                },
            );
        }
        MavMessage::ATTITUDE(m) => {
            let t = f64::from(m.time_boot_ms) * MS;
            col.push_att(
                0,
                t,
                [f64::from(m.roll), f64::from(m.pitch), f64::from(m.yaw)],
            );
        }
        MavMessage::SCALED_PRESSURE(m) => col.push_baro(0, mavmsg::scaled_pressure(m)),
        MavMessage::SYSTEM_TIME(m) if m.time_boot_ms != 0 => {
            col.mark(f64::from(m.time_boot_ms) * MS);
        }
        MavMessage::STATUSTEXT(m) => status_text(ctx, m),
        MavMessage::PARAM_VALUE(m) => {
            let name = m.param_id.to_str().unwrap_or("").trim_end_matches('\0');
            let value = param_value(ctx.ap.autopilot, m.param_value, m.param_type as u32);
            // A ground station reads the whole list when it connects (and again later): the
            // first value is the one at the start, a different later one a change.
            let t = col.last_time().unwrap_or(0.0);
            col.params.set(name, value, Some(t));
        }
        MavMessage::AUTOPILOT_VERSION(m) => {
            let name = match ctx.ap.autopilot {
                Some(MAV_AUTOPILOT_ARDUPILOTMEGA) => "ArduPilot",
                Some(MAV_AUTOPILOT_PX4) => "PX4",
                _ => "autopilot",
            };
            let v = packed_version(m.flight_sw_version);
            ctx.version_number
                .get_or_insert_with(|| format!("{name} {v}"));
        }
        _ => {}
    }
}

/// `RAW_IMU`: an IMU sample and the magnetometer, when the autopilot scales it (ArduPilot).
fn raw_imu(col: &mut Collector, ctx: Ctx<'_>, m: &RAW_IMU_DATA) {
    // ArduPilot fills RAW_IMU with scaled values (milli-g, milli-rad/s, milligauss),
    // the same as SCALED_IMU; other autopilots send raw sensor counts.
    if ctx
        .ap
        .autopilot
        .is_some_and(|a| a != MAV_AUTOPILOT_ARDUPILOTMEGA)
    {
        col.stats.skip_sample(SkipReason::UnscaledRawImu);
        return;
    }
    let t = m.time_usec as f64 * US;
    let s = *ctx
        .streams
        .raw
        .get_or_insert_with(|| col.imu_stream(0, "RAW_IMU", ImuKind::Snapshot));
    scaled_imu(
        col,
        s,
        t,
        [m.xacc, m.yacc, m.zacc],
        [m.xgyro, m.ygyro, m.zgyro],
    );
    push_mag_mgauss(col, 0, t, [m.xmag, m.ymag, m.zmag]);
}

/// `HIGHRES_IMU`: an IMU sample into the stream of its id, with the magnetometer and the
/// pressure when the message carries new ones.
fn highres_imu(col: &mut Collector, streams: &mut ImuStreams, m: &HIGHRES_IMU_DATA) {
    let t = m.time_usec as f64 * US;
    let id = m.id;
    let s = match streams.highres.iter().find(|(i, _)| *i == id) {
        Some(&(_, s)) => s,
        None => {
            let s = col.imu_stream(
                u32::from(id),
                &format!("HIGHRES_IMU[{id}]"),
                ImuKind::Snapshot,
            );
            streams.highres.push((id, s));
            s
        }
    };
    let h = mavmsg::highres_imu(m);
    col.push_imu(
        s,
        t,
        ImuRaw {
            omega_ib_b: h.omega_ib_b,
            f_b: h.f_b,
            dt_log_s: None,
        },
    );
    // Magnetometer and pressure only when `fields_updated` says this message carries
    // new ones (a sender that fills acceleration and rates leaves them zero), as the
    // live MAVLink source reads them.
    let fields = m.fields_updated.bits();
    if fields & mavmsg::HIGHRES_MAG_BITS == mavmsg::HIGHRES_MAG_BITS {
        col.push_mag(10 + u32::from(id), h.mag);
    }
    if fields & mavmsg::HIGHRES_ABS_PRESSURE_BIT != 0 {
        col.push_baro(10 + u32::from(id), h.baro);
    }
}

/// `STATUSTEXT`: the firmware's name and version, or the frame, from the start-up lines.
fn status_text(ctx: Ctx<'_>, m: &STATUSTEXT_DATA) {
    let text = m.text.to_str().unwrap_or("").trim().to_string();
    if ctx.firmware_text.is_none()
        && (text.starts_with("Ardu") || text.starts_with("PX4"))
        && text.contains(" V")
    {
        *ctx.firmware_text = Some(text);
    } else if let Some(frame) = text.strip_prefix("Frame: ") {
        ctx.frame_text
            .get_or_insert_with(|| frame.trim().to_string());
    }
}

/// A `PARAM_VALUE` as a number. ArduPilot sends every type as the float of its value; PX4
/// packs integer types byte-wise into the float's four bytes (MAVLink's `PARAM_ENCODE_BYTEWISE`).
fn param_value(autopilot: Option<u32>, raw: f32, param_type: u32) -> f64 {
    const REAL32: u32 = 9;
    const REAL64: u32 = 10;
    if autopilot != Some(MAV_AUTOPILOT_PX4) || matches!(param_type, REAL32 | REAL64) {
        return f64::from(raw);
    }
    let b = raw.to_le_bytes();
    match param_type {
        1 => f64::from(b[0]),                             // UINT8
        2 => f64::from(b[0] as i8),                       // INT8
        3 => f64::from(u16::from_le_bytes([b[0], b[1]])), // UINT16
        4 => f64::from(i16::from_le_bytes([b[0], b[1]])), // INT16
        5 => f64::from(u32::from_le_bytes(b)),            // UINT32
        _ => f64::from(i32::from_le_bytes(b)),            // INT32 (64-bit types do not fit)
    }
}

#[allow(clippy::too_many_arguments)]
fn scaled(
    col: &mut Collector,
    streams: &mut ImuStreams,
    k: usize,
    time_boot_ms: u32,
    xacc: i16,
    yacc: i16,
    zacc: i16,
    xgyro: i16,
    ygyro: i16,
    zgyro: i16,
    mag: [i16; 3],
) {
    let t = f64::from(time_boot_ms) * MS;
    let s = *streams.scaled[k].get_or_insert_with(|| {
        let name = if k == 0 {
            "SCALED_IMU".to_string()
        } else {
            format!("SCALED_IMU{}", k + 1)
        };
        col.imu_stream(k as u32, &name, ImuKind::Snapshot)
    });
    scaled_imu(col, s, t, [xacc, yacc, zacc], [xgyro, ygyro, zgyro]);
    push_mag_mgauss(col, 1 + k as u32, t, mag);
}

fn scaled_imu(col: &mut Collector, stream: usize, t: f64, acc_mg: [i16; 3], gyro_mrad: [i16; 3]) {
    let (omega_ib_b, f_b) = mavmsg::scaled_imu_rates(acc_mg, gyro_mrad);
    col.push_imu(
        stream,
        t,
        ImuRaw {
            omega_ib_b,
            f_b,
            dt_log_s: None,
        },
    );
}

fn push_mag_mgauss(col: &mut Collector, rank: u32, t: f64, mag: [i16; 3]) {
    if let Some(m) = mavmsg::mag_mgauss(t, mag) {
        col.push_mag(rank, m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A v1 HEARTBEAT frame from the 2013 tlog.
    const HB_V1: [u8; 17] = [
        0xfe, 0x09, 0x21, 0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x03, 0x51, 0x04, 0x03,
        0x28, 0x06,
    ];

    #[test]
    fn px4_integer_parameters_are_bytewise_and_ardupilot_ones_are_floats() {
        let packed = f32::from_le_bytes(110i32.to_le_bytes());
        assert_eq!(param_value(Some(MAV_AUTOPILOT_PX4), packed, 6), 110.0);
        assert_eq!(param_value(Some(MAV_AUTOPILOT_PX4), 0.25, 9), 0.25);
        assert_eq!(
            param_value(Some(MAV_AUTOPILOT_ARDUPILOTMEGA), 220.0, 4),
            220.0
        );
    }

    #[test]
    fn v1_frame_sized_and_checked() {
        match check_frame(&HB_V1) {
            Frame::Good { len, version } => {
                assert_eq!(len, 17);
                assert_eq!(version, MavlinkVersion::V1);
            }
            _ => panic!("good frame rejected"),
        }
        let mut bad = HB_V1;
        bad[10] ^= 0x40;
        assert!(matches!(check_frame(&bad), Frame::Bad));
        assert!(matches!(check_frame(&HB_V1[..10]), Frame::PastEnd));
    }

    #[test]
    fn v2_unknown_incompat_flag_rejected() {
        let f = [0xfd, 0x09, 0x02, 0, 0, 1, 1, 0, 0, 0];
        assert!(matches!(check_frame(&f), Frame::Bad));
    }
}
