//! ArduPilot DataFlash binary logs (`.bin`): records of `0xA3 0x95 type payload`, the payload
//! layout given by FMT records inside the file.
//!
//! Framing is done here so that offsets, cut tails and skipped bytes are known exactly (the
//! `ardupilot-binlog` reader hides all three and panics on a FMT whose length is below 3);
//! payloads are decoded with `ardupilot_binlog::MessageFormat::decode_fields`. A position
//! that is not a known record moves the reader on by one byte, as pymavlink does.

use std::sync::Arc;

use ardupilot_binlog::{FieldValue, MessageFormat};
use navfuse_core::{
    BaroSample, GnssFix, GnssHeading, GnssSample, HeadingOf, MagSample, Vector3, VelAxes,
};

use crate::assemble::{Collector, ImuRaw, PosRec};
use crate::convert::{fix_from_mavlink, CELSIUS_ZERO_K, DEG, DEG_E7, MILLI_GAUSS, MS, US};
use crate::types::{ImuKind, LogData, LogFormat, SkipReason};

pub(crate) const MAGIC: [u8; 2] = [0xA3, 0x95];
const FMT_TYPE: u8 = 0x80;
const FMT_LEN: u8 = 89;
const HEADER_LEN: usize = 3;
/// GPA accuracies of 655.35 m (u16 max in centimetres) mean "unknown".
const GPA_UNKNOWN_M: f64 = 655.0;

/// What we do with one message type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Fmt,
    Imu,
    Gps,
    Gpa,
    Mag,
    Baro,
    Pos,
    Ekf,
    Att,
    Msg,
    Parm,
    Other,
}

/// A message type as its FMT record defines it, with the label positions we need.
struct Fmt {
    mf: MessageFormat,
    kind: Kind,
    /// Instance from the name (`IMU2` -> 1) for formats without an instance field.
    name_instance: u32,
    /// Time field position and its scale to seconds.
    time: Option<(usize, f64)>,
    /// Field positions, by the label names in `labels_for(kind)`.
    idx: Vec<Option<usize>>,
    /// The layout fits the length (checked once, at the FMT record).
    fits: bool,
}

impl Fmt {
    fn new(mf: MessageFormat) -> Self {
        let (kind, name_instance) = classify(&mf.name);
        let find = |l: &str| mf.labels.iter().position(|x| x == l);
        let time = find("TimeUS")
            .map(|i| (i, US))
            .or_else(|| find("TimeMS").map(|i| (i, MS)));
        let idx = labels_for(kind).iter().map(|l| find(l)).collect();
        let payload = (mf.msg_len as usize).saturating_sub(HEADER_LEN);
        let fits = mf.msg_len as usize >= HEADER_LEN
            && mf.payload_size() <= payload
            && mf.decode_fields(&vec![0u8; payload]).is_ok();
        Fmt {
            mf,
            kind,
            name_instance,
            time,
            idx,
            fits,
        }
    }
}

fn classify(name: &str) -> (Kind, u32) {
    let (base, digit) = match name.char_indices().last() {
        Some((i, c)) if c.is_ascii_digit() && i > 0 => (&name[..i], c.to_digit(10).unwrap_or(1)),
        _ => (name, 1),
    };
    let inst = digit.saturating_sub(1);
    match (base, name) {
        (_, "FMT") => (Kind::Fmt, 0),
        ("IMU", _) => (Kind::Imu, inst),
        ("GPS", _) => (Kind::Gps, inst),
        ("GPA", _) => (Kind::Gpa, inst),
        ("MAG", _) => (Kind::Mag, inst),
        ("BARO", _) => (Kind::Baro, 0),
        ("BAR", _) => (Kind::Baro, inst),
        (_, "POS") => (Kind::Pos, 0),
        (_, "XKF1") | (_, "NKF1") => (Kind::Ekf, 0),
        (_, "ATT") => (Kind::Att, 0),
        (_, "MSG") => (Kind::Msg, 0),
        (_, "PARM") => (Kind::Parm, 0),
        _ => (Kind::Other, 0),
    }
}

/// Labels we read, per kind. Index constants below follow these lists.
fn labels_for(kind: Kind) -> &'static [&'static str] {
    match kind {
        Kind::Imu => &["I", "GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ"],
        Kind::Gps => &[
            "I", "Status", "NSats", "HDop", "Lat", "Lng", "Alt", "Spd", "GCrs", "VZ", "GWk", "GMS",
            "Yaw",
        ],
        Kind::Gpa => &["I", "HAcc", "VAcc", "SAcc", "YAcc"],
        Kind::Mag => &["I", "MagX", "MagY", "MagZ"],
        Kind::Baro => &["I", "Alt", "Press", "Temp"],
        Kind::Pos => &["Lat", "Lng", "Alt"],
        Kind::Ekf => &["C", "Roll", "Pitch", "Yaw", "VN", "VE", "VD"],
        Kind::Att => &["Roll", "Pitch", "Yaw"],
        Kind::Msg => &["Message"],
        Kind::Parm => &["Name", "Value"],
        Kind::Fmt | Kind::Other => &[],
    }
}

/// GPS week and time of week to Unix seconds (UTC, with the 18 s of leap seconds since 2017;
/// a second off for older logs does not matter to the date-dependent models that use it).
fn gps_to_unix_s(week: f64, tow_s: f64) -> f64 {
    const GPS_EPOCH_UNIX_S: f64 = 315_964_800.0;
    const LEAP_S: f64 = 18.0;
    GPS_EPOCH_UNIX_S + week * 604_800.0 + tow_s - LEAP_S
}

/// Bootstrap definition of FMT itself.
fn fmt_format() -> MessageFormat {
    MessageFormat {
        msg_type: FMT_TYPE,
        msg_len: FMT_LEN,
        name: "FMT".into(),
        format: "BBnNZ".into(),
        labels: Arc::from(["Type", "Length", "Name", "Format", "Labels"].map(String::from)),
    }
}

/// A FMT payload decoded into a new format, or why not.
fn parse_fmt(values: &[FieldValue]) -> Result<MessageFormat, String> {
    let int = |i: usize| values.get(i).and_then(FieldValue::as_i64);
    let text = |i: usize| values.get(i).and_then(FieldValue::as_str).unwrap_or("");
    let (Some(ty), Some(len)) = (int(0), int(1)) else {
        return Err("FMT without type or length".into());
    };
    let msg_len = u8::try_from(len).map_err(|_| format!("FMT length {len}"))?;
    if (msg_len as usize) < HEADER_LEN {
        return Err(format!("FMT length {msg_len} below the 3-byte header"));
    }
    let format = text(3).to_string();
    let mut labels: Vec<String> = text(4).split(',').map(str::to_string).collect();
    while labels.len() < format.chars().count() {
        labels.push(format!("field_{}", labels.len()));
    }
    Ok(MessageFormat {
        msg_type: u8::try_from(ty).map_err(|_| format!("FMT type {ty}"))?,
        msg_len,
        name: text(2).to_string(),
        format,
        labels: labels.into(),
    })
}

#[derive(Default)]
struct Meta {
    firmware: Option<String>,
    board: Option<String>,
    frame: Option<String>,
    saw_os_line: bool,
}

pub(crate) fn read(bytes: &[u8]) -> LogData {
    let mut col = Collector::new(LogFormat::DataFlash, bytes.len());
    let mut formats: Vec<Option<Fmt>> = (0..256).map(|_| None).collect();
    formats[FMT_TYPE as usize] = Some(Fmt::new(fmt_format()));
    let mut meta = Meta::default();
    let mut imu_streams: Vec<(u32, usize)> = Vec::new();

    let mut pos = 0usize;
    // A run of skipped bytes, and where in it a record first ran past the end of the file:
    // if no good record follows, the run's tail is a cut record.
    let mut skip_from: Option<usize> = None;
    let mut past_end_at: Option<usize> = None;
    while pos < bytes.len() {
        let rest = &bytes[pos..];
        if rest.len() < HEADER_LEN {
            // A record cut inside its header, or trailing garbage.
            skip_from.get_or_insert(pos);
            if rest[0] == MAGIC[0] && rest.get(1).is_none_or(|b| *b == MAGIC[1]) {
                past_end_at.get_or_insert(pos);
            }
            break;
        }
        let fmt = if rest[..2] == MAGIC {
            formats[rest[2] as usize].as_ref()
        } else {
            None
        };
        let Some(fmt) = fmt else {
            skip_from.get_or_insert(pos);
            pos += 1;
            continue;
        };
        let len = fmt.mf.msg_len as usize;
        if rest.len() < len {
            // Cut here, or a damaged type byte: keep looking for a good record.
            skip_from.get_or_insert(pos);
            past_end_at.get_or_insert(pos);
            pos += 1;
            continue;
        }
        if let Some(start) = skip_from.take() {
            col.stats.skip(
                SkipReason::Resync,
                0,
                (pos - start) as u64,
                Some(start as u64),
            );
            past_end_at = None;
        }
        let payload = &rest[HEADER_LEN..len];
        let values = if fmt.fits {
            fmt.mf.decode_fields(payload).ok()
        } else {
            None
        };
        let Some(values) = values else {
            col.stats
                .skip(SkipReason::Malformed, 1, len as u64, Some(pos as u64));
            pos += len;
            continue;
        };
        if fmt.kind == Kind::Fmt {
            match parse_fmt(&values) {
                Ok(mf) => {
                    col.stats.record("FMT", len);
                    let ty = mf.msg_type as usize;
                    formats[ty] = Some(Fmt::new(mf));
                }
                Err(_) => {
                    col.stats
                        .skip(SkipReason::Malformed, 1, len as u64, Some(pos as u64));
                }
            }
        } else {
            col.stats.record(&fmt.mf.name, len);
            col.begin_record();
            handle(&mut col, fmt, &values, &mut meta, &mut imu_streams);
        }
        pos += len;
    }
    if let Some(start) = skip_from {
        let end = bytes.len();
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
                    (end - cut) as u64,
                    Some(cut as u64),
                );
                col.stats.truncated = true;
            }
            None => col.stats.skip(
                SkipReason::Resync,
                0,
                (end - start) as u64,
                Some(start as u64),
            ),
        }
    }

    col.firmware = meta.firmware;
    col.vehicle = match (meta.frame, meta.board) {
        (Some(f), Some(b)) => Some(format!("{f} ({b})")),
        (Some(f), None) => Some(f),
        (None, Some(b)) => Some(b),
        (None, None) => None,
    };
    col.finish()
}

/// One decoded record of a data format, with its time and sensor instance.
struct Rec<'a> {
    fmt: &'a Fmt,
    values: &'a [FieldValue],
    t: f64,
    instance: u32,
}

impl Rec<'_> {
    /// The value of the format's `k`-th field of interest (see [`Fmt::idx`]), as a number.
    fn get(&self, k: usize) -> Option<f64> {
        self.fmt
            .idx
            .get(k)
            .copied()
            .flatten()
            .and_then(|i| self.values.get(i))
            .and_then(FieldValue::as_f64)
    }
}

/// Push one record of a data format into the collector.
fn handle(
    col: &mut Collector,
    fmt: &Fmt,
    values: &[FieldValue],
    meta: &mut Meta,
    imu_streams: &mut Vec<(u32, usize)>,
) {
    if fmt.kind == Kind::Msg {
        if let Some(text) = fmt.idx[0]
            .and_then(|i| values.get(i))
            .and_then(FieldValue::as_str)
        {
            message_text(meta, text);
        }
        return;
    }
    let Some(t) = fmt.time.and_then(|(i, scale)| {
        values
            .get(i)
            .and_then(FieldValue::as_f64)
            .map(|v| v * scale)
    }) else {
        return;
    };
    let r = Rec {
        fmt,
        values,
        t,
        instance: 0,
    };
    // Instance: the I (or C) field where the format has one, else the digit in the name.
    let instance = r
        .get(0)
        .map(|v| v.max(0.0) as u32)
        .unwrap_or(fmt.name_instance);
    let r = Rec { instance, ..r };
    let get = |k| r.get(k);
    match fmt.kind {
        Kind::Imu => imu(col, &r, imu_streams),
        Kind::Gps => gps(col, &r),
        Kind::Gpa => gpa(col, &r),
        Kind::Mag => {
            let (Some(x), Some(y), Some(z)) = (get(1), get(2), get(3)) else {
                return;
            };
            col.push_mag(
                instance,
                MagSample {
                    t_s: t,
                    field_b_t: Vector3::new(x, y, z) * MILLI_GAUSS,
                },
            );
        }
        Kind::Baro => {
            col.push_baro(
                instance,
                BaroSample {
                    t_s: t,
                    pressure_pa: get(2),
                    altitude_m: get(1),
                    temperature_k: get(3).map(|c| c + CELSIUS_ZERO_K),
                },
            );
        }
        Kind::Pos => {
            let (Some(lat), Some(lng), Some(alt)) = (get(0), get(1), get(2)) else {
                return;
            };
            col.push_pos(
                0,
                t,
                PosRec {
                    lat_rad: lat * DEG_E7,
                    lon_rad: lng * DEG_E7,
                    height_m: alt,
                    vel_n_mps: None,
                },
            );
        }
        Kind::Ekf => {
            // EKF core 0 only (C = 0, or no core field).
            if get(0).is_some_and(|c| c != 0.0) {
                return;
            }
            let rank = if fmt.mf.name == "XKF1" { 0 } else { 1 };
            if let (Some(r), Some(p), Some(y)) = (get(1), get(2), get(3)) {
                col.push_att(rank, t, [r * DEG, p * DEG, y * DEG]);
            }
            if let (Some(n), Some(e), Some(d)) = (get(4), get(5), get(6)) {
                col.push_vel(rank, t, Vector3::new(n, e, d));
            }
        }
        Kind::Att => {
            if let (Some(r), Some(p), Some(y)) = (get(0), get(1), get(2)) {
                col.push_att(2, t, [r * DEG, p * DEG, y * DEG]);
            }
        }
        Kind::Parm => {
            // All parameters at the start of the log, then one record per change.
            let name = fmt.idx[0]
                .and_then(|i| values.get(i))
                .and_then(FieldValue::as_str);
            if let (Some(name), Some(v)) = (name, get(1)) {
                col.params.set(name.trim_end_matches('\0'), v, Some(t));
            }
            col.mark(t);
        }
        Kind::Fmt | Kind::Msg | Kind::Other => {
            col.mark(t);
        }
    }
}

/// An `IMU` record, into the stream of its instance (created on its first record).
fn imu(col: &mut Collector, r: &Rec, imu_streams: &mut Vec<(u32, usize)>) {
    let get = |k| r.get(k);
    let instance = r.instance;
    let (Some(gx), Some(gy), Some(gz), Some(ax), Some(ay), Some(az)) =
        (get(1), get(2), get(3), get(4), get(5), get(6))
    else {
        return;
    };
    let s = match imu_streams.iter().find(|(i, _)| *i == instance) {
        Some(&(_, s)) => s,
        None => {
            let s = col.imu_stream(instance, &format!("IMU[{instance}]"), ImuKind::Snapshot);
            imu_streams.push((instance, s));
            s
        }
    };
    col.push_imu(
        s,
        r.t,
        ImuRaw {
            omega_ib_b: Vector3::new(gx, gy, gz),
            f_b: Vector3::new(ax, ay, az),
            dt_log_s: None,
        },
    );
}

/// A `GPS` record: a fix, with velocity from speed and course, and the receiver's GPS time.
fn gps(col: &mut Collector, r: &Rec) {
    let get = |k| r.get(k);
    if let (Some(week), Some(ms)) = (get(10), get(11)) {
        if week > 0.0 {
            col.note_utc(gps_to_unix_s(week, ms * 1e-3));
        }
    }
    let (Some(lat), Some(lng), Some(alt)) = (get(4), get(5), get(6)) else {
        return;
    };
    let vel_n_mps = match (get(7), get(8), get(9)) {
        (Some(spd), Some(crs), Some(vz)) => {
            let c = crs * DEG;
            Some(Vector3::new(spd * c.cos(), spd * c.sin(), vz))
        }
        _ => None,
    };
    col.push_gnss(
        r.instance,
        GnssSample {
            t_s: r.t,
            lat_rad: lat * DEG_E7,
            lon_rad: lng * DEG_E7,
            height_m: alt,
            pos_std_m: None,
            vel_n_mps,
            vel_std_mps: None,
            vel_axes: VelAxes::Ned,
            fix: GnssFix {
                fix_type: get(1).map(|s| fix_from_mavlink(s.clamp(0.0, 255.0) as u8)),
                num_sats: get(2).map(|n| n.clamp(0.0, 255.0) as u8),
                hdop: get(3),
            },
            // GPS yaw (deg) of a moving-baseline or dual-antenna receiver: the
            // vehicle's, the antennas' offsets already applied. ArduPilot logs 0 when
            // it has none; the GPA record's YAcc (0 then too) decides below.
            heading: get(12)
                .filter(|y| y.is_finite() && *y != 0.0)
                .map(|y| GnssHeading {
                    heading_rad: navfuse_core::wgs84::wrap_pi(y * DEG),
                    std_rad: None,
                    valid: true,
                    of: HeadingOf::Body,
                }),
        },
        false,
    );
}

/// A `GPA` record: the accuracies of the GPS record just before, same instance and time.
fn gpa(col: &mut Collector, r: &Rec) {
    let get = |k| r.get(k);
    let (h, v, s) = (get(1), get(2), get(3));
    let Some(g) = col.last_gnss_mut(r.instance) else {
        return;
    };
    if (g.t_s - r.t).abs() >= 1.0e-3 {
        return;
    }
    if let (Some(h), Some(v)) = (h, v) {
        if h < GPA_UNKNOWN_M && v < GPA_UNKNOWN_M {
            g.pos_std_m = Some(Vector3::new(h, h, v));
        }
    }
    if let (Some(s), Some(_)) = (s, g.vel_n_mps) {
        if s < GPA_UNKNOWN_M {
            g.vel_std_mps = Some(Vector3::new(s, s, s));
        }
    }
    // YAcc (deg): the yaw's accuracy, 0 when the receiver gives no yaw.
    if let Some(a) = get(4) {
        if a.is_finite() && a > 0.0 {
            if let Some(h) = &mut g.heading {
                h.std_rad = Some(a * DEG);
            }
        } else {
            g.heading = None;
        }
    }
}

/// Firmware, board and frame from the MSG lines ArduPilot writes at start:
/// `ArduCopter V4.1.1 (01d1aa1e)`, `ChibiOS: 08877972`, `CUAVv5 0025001E ...`, `Frame: QUAD/X`.
fn message_text(meta: &mut Meta, text: &str) {
    let text = text.trim();
    if meta.firmware.is_none() && text.starts_with("Ardu") && text.contains(" V") {
        meta.firmware = Some(text.to_string());
    } else if text.starts_with("ChibiOS:") || text.starts_with("NuttX:") {
        meta.saw_os_line = true;
    } else if meta.saw_os_line && meta.board.is_none() {
        meta.board = text.split_whitespace().next().map(str::to_string);
    } else if let Some(f) = text.strip_prefix("Frame: ") {
        meta.frame.get_or_insert_with(|| f.trim().to_string());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_give_kind_and_instance() {
        assert_eq!(classify("IMU"), (Kind::Imu, 0));
        assert_eq!(classify("IMU2"), (Kind::Imu, 1));
        assert_eq!(classify("GPS2"), (Kind::Gps, 1));
        assert_eq!(classify("BAR2"), (Kind::Baro, 1));
        assert_eq!(classify("XKF1"), (Kind::Ekf, 0));
        assert_eq!(classify("XKF2"), (Kind::Other, 0));
    }

    #[test]
    fn fmt_shorter_than_header_is_rejected() {
        let v = vec![
            FieldValue::Int(0x81),
            FieldValue::Int(1),
            FieldValue::String("BAD".into()),
            FieldValue::String("Q".into()),
            FieldValue::String("TimeUS".into()),
        ];
        assert!(parse_fmt(&v).is_err());
    }
}
