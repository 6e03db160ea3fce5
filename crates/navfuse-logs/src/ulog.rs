//! PX4 ULog (`.ulg`): a 16-byte header, then records of `u16 size, u8 type, payload`.
//!
//! Framing is done here and each complete record is handed to `px4_ulog`'s `LogParser`, which
//! decodes formats, subscriptions and data. Doing the framing ourselves gives exact offsets,
//! tells a cut tail from corruption, and lets the reader resynchronise after a bad record
//! (the crate alone stops at the first one). Records that would make the crate panic (an
//! `A` or `P` record too short for its fields) are rejected before it sees them, and the
//! crate is run under `catch_unwind` as a last guard.

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};
use std::panic::{catch_unwind, AssertUnwindSafe};

use nalgebra::Quaternion;
use navfuse_core::rotation::euler_from_quat;
use navfuse_core::{
    BaroSample, GnssFix, GnssHeading, GnssSample, HeadingOf, MagSample, UnitQuaternion, Vector3,
    VelAxes,
};
use px4_ulog::stream_parser::model::{
    DataMessage, FlattenedFieldType, FlattenedFormat, InfoMessage, LogStage, ParameterMessage,
};
use px4_ulog::stream_parser::LogParser;

use crate::assemble::{Collector, ImuRaw, PosRec};
use crate::convert::{
    fix_from_px4, mav_type_name, packed_version, CELSIUS_ZERO_K, DEG, DEG_E7, GAUSS, MM, US,
};
use crate::error::LogError;
use crate::types::{ImuKind, LogData, LogFormat, SkipReason};

pub(crate) const MAGIC: [u8; 7] = [0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35];
const HEADER_LEN: usize = 16;
const RECORD_HEADER_LEN: usize = 3;
const SYNC_MAGIC: [u8; 8] = [0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12];
/// PX4's `CONSTANTS_RADIUS_OF_EARTH`, used by its local <-> global map projection.
const PX4_EARTH_RADIUS_M: f64 = 6_371_000.0;
/// `sensor_gyro` is paired with the latest `sensor_accel` of the same instance at most this
/// much older (s).
const ACCEL_PAIR_TOL_S: f64 = 1.0;

/// Field types as px4_ulog flattens them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    Bool,
    Char,
}

impl Ty {
    fn of(t: &FlattenedFieldType) -> Ty {
        match t {
            FlattenedFieldType::Int8 => Ty::I8,
            FlattenedFieldType::UInt8 => Ty::U8,
            FlattenedFieldType::Int16 => Ty::I16,
            FlattenedFieldType::UInt16 => Ty::U16,
            FlattenedFieldType::Int32 => Ty::I32,
            FlattenedFieldType::UInt32 => Ty::U32,
            FlattenedFieldType::Int64 => Ty::I64,
            FlattenedFieldType::UInt64 => Ty::U64,
            FlattenedFieldType::Float => Ty::F32,
            FlattenedFieldType::Double => Ty::F64,
            FlattenedFieldType::Bool => Ty::Bool,
            FlattenedFieldType::Char => Ty::Char,
        }
    }

    fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 | Ty::Bool | Ty::Char => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::I64 | Ty::U64 | Ty::F64 => 8,
        }
    }
}

/// A field's place in a data message (offsets count the 2 msg_id bytes, as px4_ulog's do).
#[derive(Clone, Copy, Debug)]
struct F {
    off: usize,
    ty: Ty,
}

impl F {
    fn get(self, data: &[u8]) -> Option<f64> {
        let b = data.get(self.off..self.off + self.ty.size())?;
        let a = |n: usize| -> [u8; 8] {
            let mut x = [0u8; 8];
            x[..n].copy_from_slice(&b[..n]);
            x
        };
        Some(match self.ty {
            Ty::I8 => f64::from(b[0] as i8),
            Ty::U8 | Ty::Char => f64::from(b[0]),
            Ty::Bool => f64::from(u8::from(b[0] != 0)),
            Ty::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Ty::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Ty::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Ty::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Ty::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Ty::I64 => i64::from_le_bytes(a(8)) as f64,
            Ty::U64 => u64::from_le_bytes(a(8)) as f64,
            Ty::F64 => f64::from_le_bytes(a(8)),
        })
    }

    fn flag(self, data: &[u8]) -> Option<bool> {
        self.get(data).map(|v| v != 0.0)
    }
}

fn field(fmt: &FlattenedFormat, name: &str) -> Option<F> {
    fmt.fields
        .iter()
        .find(|f| f.flattened_field_name == name)
        .map(|f| F {
            off: f.offset as usize,
            ty: Ty::of(&f.field_type),
        })
}

fn fields3(fmt: &FlattenedFormat, names: [&str; 3]) -> Option<[F; 3]> {
    Some([
        field(fmt, names[0])?,
        field(fmt, names[1])?,
        field(fmt, names[2])?,
    ])
}

fn array3(fmt: &FlattenedFormat, name: &str) -> Option<[F; 3]> {
    fields3(
        fmt,
        [
            &format!("{name}[0]"),
            &format!("{name}[1]"),
            &format!("{name}[2]"),
        ],
    )
}

fn vec3(data: &[u8], f: [F; 3]) -> Option<Vector3<f64>> {
    Some(Vector3::new(
        f[0].get(data)?,
        f[1].get(data)?,
        f[2].get(data)?,
    ))
}

/// A position field and its scale to the unit we want (deg or m).
#[derive(Clone, Copy)]
struct Scaled {
    f: F,
    scale: f64,
}

impl Scaled {
    fn get(self, data: &[u8]) -> Option<f64> {
        self.f.get(data).map(|v| v * self.scale)
    }
}

/// lat/lon: int32 1e-7 deg (`lat`) or float64 deg (`latitude_deg`), as PX4 versions log them.
/// Returns the scale to radians.
fn latlon(fmt: &FlattenedFormat, int_name: &str, float_name: &str) -> Option<Scaled> {
    if let Some(f) = field(fmt, float_name) {
        return Some(Scaled { f, scale: DEG });
    }
    let f = field(fmt, int_name)?;
    let scale = if matches!(f.ty, Ty::F32 | Ty::F64) {
        DEG
    } else {
        DEG_E7
    };
    Some(Scaled { f, scale })
}

/// Decoders for the topics we read, resolved once per subscription.
#[derive(Clone, Copy)]
enum Topic {
    Combined(Combined),
    Accel {
        ts: F,
        xyz: [F; 3],
    },
    Gyro {
        ts: F,
        xyz: [F; 3],
    },
    Gps(Gps),
    Mag {
        rank: u32,
        ts: F,
        xyz: [F; 3],
    },
    Baro {
        rank: u32,
        ts: F,
        pressure: Option<F>,
        alt: Option<F>,
        temp: Option<F>,
    },
    GlobalPos {
        ts: F,
        lat: Scaled,
        lon: Scaled,
        alt: F,
        vel: Option<[F; 3]>,
    },
    LocalPos(LocalPos),
    Attitude {
        ts: F,
        q: [F; 4],
    },
}

/// `sensor_combined`: the averaged IMU, and on old logs the magnetometer and barometer.
#[derive(Clone, Copy)]
struct Combined {
    ts: F,
    gyro: [F; 3],
    gyro_dt: Option<Scaled>,
    acc: [F; 3],
    mag: Option<[F; 3]>,
    baro_alt: Option<F>,
    baro_temp: Option<F>,
}

impl Combined {
    fn of(fmt: &FlattenedFormat, ts: F) -> Option<Combined> {
        Some(Combined {
            ts,
            gyro: array3(fmt, "gyro_rad")?,
            gyro_dt: field(fmt, "gyro_integral_dt").map(|f| Scaled {
                f,
                // uint32 microseconds; float seconds in logs before 2017.
                scale: if matches!(f.ty, Ty::F32 | Ty::F64) {
                    1.0
                } else {
                    US
                },
            }),
            acc: array3(fmt, "accelerometer_m_s2")?,
            mag: array3(fmt, "magnetometer_ga"),
            baro_alt: field(fmt, "baro_alt_meter"),
            baro_temp: field(fmt, "baro_temp_celcius"),
        })
    }
}

/// `vehicle_gps_position` / `sensor_gps`: a receiver's fix.
#[derive(Clone, Copy)]
struct Gps {
    rank: u32,
    ts: F,
    lat: Scaled,
    lon: Scaled,
    alt: Scaled,
    eph: Option<F>,
    epv: Option<F>,
    vel: Option<[F; 3]>,
    vel_valid: Option<F>,
    speed_std: Option<F>,
    fix: Option<F>,
    sats: Option<F>,
    hdop: Option<F>,
    /// Receiver UTC (us since the Unix epoch), 0 before the receiver knows it.
    utc_us: Option<F>,
    /// Dual-antenna heading of the body (rad, NaN when none) and its accuracy (rad).
    heading: Option<F>,
    heading_acc: Option<F>,
}

impl Gps {
    fn of(fmt: &FlattenedFormat, ts: F, rank: u32) -> Option<Gps> {
        Some(Gps {
            rank,
            ts,
            lat: latlon(fmt, "lat", "latitude_deg")?,
            lon: latlon(fmt, "lon", "longitude_deg")?,
            alt: match field(fmt, "altitude_msl_m") {
                Some(f) => Scaled { f, scale: 1.0 },
                None => {
                    let f = field(fmt, "alt")?;
                    let scale = if matches!(f.ty, Ty::F32 | Ty::F64) {
                        1.0
                    } else {
                        MM
                    };
                    Scaled { f, scale }
                }
            },
            eph: field(fmt, "eph"),
            epv: field(fmt, "epv"),
            vel: fields3(fmt, ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"]),
            vel_valid: field(fmt, "vel_ned_valid"),
            // Despite its name, s_variance_m_s is PX4's speed accuracy (a std, m/s).
            speed_std: field(fmt, "s_variance_m_s"),
            fix: field(fmt, "fix_type"),
            sats: field(fmt, "satellites_used"),
            hdop: field(fmt, "hdop"),
            utc_us: field(fmt, "time_utc_usec"),
            // PX4's `heading` is the vehicle's (the driver has taken `heading_offset`, the
            // baseline's yaw in the body, off it already); NaN without a dual-antenna fix.
            heading: field(fmt, "heading"),
            heading_acc: field(fmt, "heading_accuracy"),
        })
    }
}

/// `vehicle_local_position`: the estimator's NED velocity and local position.
#[derive(Clone, Copy)]
struct LocalPos {
    ts: F,
    v: [F; 3],
    v_valid: Option<[F; 2]>,
    xyz: [F; 3],
    global: Option<[F; 2]>,
    ref_lat: F,
    ref_lon: F,
    ref_alt: F,
}

impl LocalPos {
    fn of(fmt: &FlattenedFormat, ts: F) -> Option<LocalPos> {
        Some(LocalPos {
            ts,
            v: fields3(fmt, ["vx", "vy", "vz"])?,
            v_valid: field(fmt, "v_xy_valid")
                .zip(field(fmt, "v_z_valid"))
                .map(|(a, b)| [a, b]),
            xyz: fields3(fmt, ["x", "y", "z"])?,
            global: field(fmt, "xy_global")
                .zip(field(fmt, "z_global"))
                .map(|(a, b)| [a, b]),
            ref_lat: field(fmt, "ref_lat")?,
            ref_lon: field(fmt, "ref_lon")?,
            ref_alt: field(fmt, "ref_alt")?,
        })
    }
}

/// The decoder of a topic navfuse reads (`None` for the others, or when a field is missing).
fn topic(fmt: &FlattenedFormat, multi: u8) -> Option<Topic> {
    let ts = field(fmt, "timestamp")?;
    let rank = |primary: u32| {
        if multi == 0 {
            primary
        } else {
            10 * (primary + 1) + u32::from(multi)
        }
    };
    Some(match fmt.message_name() {
        "sensor_combined" => Topic::Combined(Combined::of(fmt, ts)?),
        "sensor_accel" => Topic::Accel {
            ts,
            xyz: fields3(fmt, ["x", "y", "z"])?,
        },
        "sensor_gyro" => Topic::Gyro {
            ts,
            xyz: fields3(fmt, ["x", "y", "z"])?,
        },
        name @ ("vehicle_gps_position" | "sensor_gps") => Topic::Gps(Gps::of(
            fmt,
            ts,
            rank(if name == "vehicle_gps_position" { 0 } else { 1 }),
        )?),
        "vehicle_magnetometer" => Topic::Mag {
            rank: rank(0),
            ts,
            xyz: array3(fmt, "magnetometer_ga")?,
        },
        "sensor_mag" => Topic::Mag {
            rank: rank(1),
            ts,
            xyz: fields3(fmt, ["x", "y", "z"])?,
        },
        "vehicle_air_data" => Topic::Baro {
            rank: rank(0),
            ts,
            pressure: field(fmt, "baro_pressure_pa"),
            alt: field(fmt, "baro_alt_meter"),
            temp: field(fmt, "baro_temp_celcius"),
        },
        "sensor_baro" => Topic::Baro {
            rank: rank(1),
            ts,
            pressure: field(fmt, "pressure"),
            alt: None,
            temp: field(fmt, "temperature"),
        },
        "vehicle_global_position" if multi == 0 => Topic::GlobalPos {
            ts,
            lat: latlon(fmt, "lat", "latitude_deg")?,
            lon: latlon(fmt, "lon", "longitude_deg")?,
            alt: field(fmt, "alt")?,
            vel: fields3(fmt, ["vel_n", "vel_e", "vel_d"]),
        },
        "vehicle_local_position" if multi == 0 => Topic::LocalPos(LocalPos::of(fmt, ts)?),
        "vehicle_attitude" if multi == 0 => Topic::Attitude {
            ts,
            q: [
                field(fmt, "q[0]")?,
                field(fmt, "q[1]")?,
                field(fmt, "q[2]")?,
                field(fmt, "q[3]")?,
            ],
        },
        _ => return None,
    })
}

/// PX4's azimuthal equidistant projection from a local NED position to lat/lon (rad).
fn px4_reproject(lat0: f64, lon0: f64, x: f64, y: f64) -> (f64, f64) {
    let xr = x / PX4_EARTH_RADIUS_M;
    let yr = y / PX4_EARTH_RADIUS_M;
    let c = xr.hypot(yr);
    if c == 0.0 {
        return (lat0, lon0);
    }
    let (sin_c, cos_c) = c.sin_cos();
    let (sin_lat0, cos_lat0) = lat0.sin_cos();
    let lat = (cos_c * sin_lat0 + xr * sin_c * cos_lat0 / c)
        .clamp(-1.0, 1.0)
        .asin();
    let lon = lon0 + (yr * sin_c).atan2(c * cos_lat0 * cos_c - xr * sin_lat0 * sin_c);
    (lat, lon)
}

/// State the parser callbacks write into.
struct Sink {
    col: Collector,
    topics: HashMap<u16, Option<(String, Topic)>>,
    /// Data sizes seen per msg_id, for resync plausibility.
    sizes: HashMap<u16, usize>,
    info: HashMap<String, Vec<u8>>,
    mav_type: Option<i32>,
    streams: HashMap<String, usize>,
    last_accel: HashMap<u8, (f64, Vector3<f64>)>,
    /// Time of the latest data record read: a parameter change in the data section carries no
    /// time of its own.
    last_t_s: Option<f64>,
}

impl Sink {
    fn stream(&mut self, name: String, id: u32, kind: ImuKind) -> usize {
        if let Some(&s) = self.streams.get(&name) {
            return s;
        }
        let s = self.col.imu_stream(id, &name, kind);
        self.streams.insert(name, s);
        s
    }

    /// One data record: counted by topic, then decoded into samples if navfuse reads its
    /// topic.
    fn on_data(&mut self, m: &DataMessage) {
        let multi = m.multi_id.value();
        let Some(t) = self.subscription(m, multi) else {
            return;
        };
        let d = m.data;
        let Some(time) = ts_of(&t).get(d).map(|v| v * US) else {
            return;
        };
        if time.is_finite() {
            self.last_t_s = Some(time);
        }
        self.col.begin_record();
        match t {
            Topic::Combined(c) => self.on_combined(&c, d, time, multi),
            Topic::Accel { xyz, .. } => {
                if let Some(a) = vec3(d, xyz) {
                    self.last_accel.insert(multi, (time, a));
                }
                self.col.mark(time);
            }
            Topic::Gyro { xyz, .. } => self.on_gyro(xyz, d, time, multi),
            Topic::Gps(g) => self.on_gps(&g, d, time),
            Topic::Mag { rank, xyz, .. } => {
                if let Some(m) = vec3(d, xyz) {
                    self.col.push_mag(
                        rank,
                        MagSample {
                            t_s: time,
                            field_b_t: m * GAUSS,
                        },
                    );
                }
            }
            Topic::Baro {
                rank,
                pressure,
                alt,
                temp,
                ..
            } => {
                self.col.push_baro(
                    rank,
                    BaroSample {
                        t_s: time,
                        pressure_pa: pressure.and_then(|f| f.get(d)),
                        altitude_m: alt.and_then(|f| f.get(d)),
                        temperature_k: temp.and_then(|f| f.get(d)).map(|c| c + CELSIUS_ZERO_K),
                    },
                );
            }
            Topic::GlobalPos {
                lat, lon, alt, vel, ..
            } => {
                let (Some(lat), Some(lon), Some(alt)) = (lat.get(d), lon.get(d), alt.get(d)) else {
                    return;
                };
                self.col.push_pos(
                    0,
                    time,
                    PosRec {
                        lat_rad: lat,
                        lon_rad: lon,
                        height_m: alt,
                        vel_n_mps: vel.and_then(|v| vec3(d, v)),
                    },
                );
            }
            Topic::LocalPos(l) => self.on_local_pos(&l, d, time),
            Topic::Attitude { q, .. } => self.on_attitude(q, d, time),
        }
    }

    /// The decoder of a data record's subscription (resolved on its first record), after
    /// counting the record by topic; `None` for a topic navfuse does not read.
    fn subscription(&mut self, m: &DataMessage, multi: u8) -> Option<Topic> {
        let entry = self.topics.entry(m.msg_id).or_insert_with(|| {
            let fmt = m.flattened_format;
            let name = format!("{}[{}]", fmt.message_name(), multi);
            Some((name, topic(fmt, multi)?))
        });
        self.sizes.insert(m.msg_id, m.data.len());
        let name = match entry {
            Some((name, _)) => name.clone(),
            None => format!("{}[{}]", m.flattened_format.message_name(), multi),
        };
        // The record itself was counted by the framing loop; count it by topic here.
        *self.col.stats.decoded.entry(name).or_default() += 1;
        match self.topics.get(&m.msg_id) {
            Some(Some((_, t))) => Some(*t),
            _ => None,
        }
    }

    /// `sensor_combined`: an IMU sample, with the magnetometer and barometer of old logs.
    fn on_combined(&mut self, c: &Combined, d: &[u8], time: f64, multi: u8) {
        let (Some(w), Some(f)) = (vec3(d, c.gyro), vec3(d, c.acc)) else {
            return;
        };
        // gyro_rad and accelerometer_m_s2 are averages over integration intervals
        // ending at `timestamp` (accelerometer_timestamp_relative is 0 in every log
        // here). The accelerometer's interval can differ from the gyro's by a few
        // hundred microseconds (px4_fmuv5_roboto); both increments are taken over the
        // gyro's interval, so that the samples tile time without gaps or overlaps.
        let dt = c.gyro_dt.and_then(|s| s.get(d)).filter(|x| *x > 0.0);
        let mag = c.mag.and_then(|m| vec3(d, m));
        let baro = c.baro_alt.and_then(|f| f.get(d));
        let temp = c.baro_temp.and_then(|f| f.get(d));
        let s = self.stream(
            format!("sensor_combined[{multi}]"),
            u32::from(multi),
            ImuKind::Integrated,
        );
        self.col.push_imu(
            s,
            time,
            ImuRaw {
                omega_ib_b: w,
                f_b: f,
                dt_log_s: dt,
            },
        );
        if let Some(mag) = mag {
            self.col.push_mag(
                2,
                MagSample {
                    t_s: time,
                    field_b_t: mag * GAUSS,
                },
            );
        }
        if let Some(alt) = baro {
            self.col.push_baro(
                2,
                BaroSample {
                    t_s: time,
                    pressure_pa: None,
                    altitude_m: Some(alt),
                    temperature_k: temp.map(|c| c + CELSIUS_ZERO_K),
                },
            );
        }
    }

    /// `sensor_gyro`: an IMU sample when the same instance's `sensor_accel` is recent enough.
    fn on_gyro(&mut self, xyz: [F; 3], d: &[u8], time: f64, multi: u8) {
        let Some(w) = vec3(d, xyz) else { return };
        let accel = self
            .last_accel
            .get(&multi)
            .filter(|(ta, _)| (time - ta).abs() <= ACCEL_PAIR_TOL_S)
            .map(|(_, a)| *a);
        match accel {
            Some(f) => {
                let s = self.stream(
                    format!("sensor_gyro+sensor_accel[{multi}]"),
                    u32::from(multi),
                    ImuKind::Snapshot,
                );
                self.col.push_imu(
                    s,
                    time,
                    ImuRaw {
                        omega_ib_b: w,
                        f_b: f,
                        dt_log_s: None,
                    },
                );
            }
            None => {
                self.col.mark(time);
            }
        }
    }

    /// A receiver's fix (and its receiver UTC, for the log's date).
    fn on_gps(&mut self, g: &Gps, d: &[u8], time: f64) {
        if let Some(us) = g.utc_us.and_then(|f| f.get(d)) {
            self.col.note_utc(us * 1e-6);
        }
        let (Some(lat), Some(lon), Some(alt)) = (g.lat.get(d), g.lon.get(d), g.alt.get(d)) else {
            return;
        };
        let vel_ok = g.vel_valid.and_then(|f| f.flag(d)).unwrap_or(true);
        let vel_n_mps = g.vel.filter(|_| vel_ok).and_then(|v| vec3(d, v));
        let pos_std_m = match (g.eph.and_then(|f| f.get(d)), g.epv.and_then(|f| f.get(d))) {
            (Some(h), Some(v)) => Some(Vector3::new(h, h, v)),
            _ => None,
        };
        let vel_std_mps = vel_n_mps
            .and(g.speed_std.and_then(|f| f.get(d)))
            .map(|s| Vector3::new(s, s, s));
        self.col.push_gnss(
            g.rank,
            GnssSample {
                t_s: time,
                lat_rad: lat,
                lon_rad: lon,
                height_m: alt,
                pos_std_m,
                vel_n_mps,
                vel_std_mps,
                vel_axes: VelAxes::Ned,
                fix: GnssFix {
                    fix_type: g
                        .fix
                        .and_then(|f| f.get(d))
                        .map(|v| fix_from_px4(v.clamp(0.0, 255.0) as u8)),
                    num_sats: g
                        .sats
                        .and_then(|f| f.get(d))
                        .map(|v| v.clamp(0.0, 255.0) as u8),
                    hdop: g.hdop.and_then(|f| f.get(d)),
                },
                heading: g
                    .heading
                    .and_then(|f| f.get(d))
                    .filter(|h| h.is_finite())
                    .map(|h| GnssHeading {
                        heading_rad: navfuse_core::wgs84::wrap_pi(h),
                        std_rad: g
                            .heading_acc
                            .and_then(|f| f.get(d))
                            .filter(|a| a.is_finite() && *a > 0.0),
                        valid: true,
                        of: HeadingOf::Body,
                    }),
            },
            false,
        );
    }

    /// `vehicle_local_position`: the estimator's velocity, and its position reprojected
    /// to lat/lon when it has a global reference.
    fn on_local_pos(&mut self, l: &LocalPos, d: &[u8], time: f64) {
        let v_ok = l
            .v_valid
            .is_none_or(|[a, b]| a.flag(d) == Some(true) && b.flag(d) == Some(true));
        let vel = vec3(d, l.v).filter(|_| v_ok);
        if let Some(vel) = vel {
            self.col.push_vel(0, time, vel);
        }
        let global_ok = l
            .global
            .is_some_and(|[a, b]| a.flag(d) == Some(true) && b.flag(d) == Some(true));
        let refs = (
            l.ref_lat.get(d),
            l.ref_lon.get(d),
            l.ref_alt.get(d),
            vec3(d, l.xyz),
        );
        if let (true, (Some(la), Some(lo), Some(h0), Some(p))) = (global_ok, refs) {
            let (lat, lon) = px4_reproject(la * DEG, lo * DEG, p.x, p.y);
            self.col.push_pos(
                1,
                time,
                PosRec {
                    lat_rad: lat,
                    lon_rad: lon,
                    height_m: h0 - p.z,
                    vel_n_mps: vel,
                },
            );
        } else if vel.is_none() {
            self.col.mark(time);
        }
    }

    /// `vehicle_attitude`: the estimator's attitude (a quaternion far from unit is skipped).
    fn on_attitude(&mut self, q: [F; 4], d: &[u8], time: f64) {
        let (Some(w), Some(x), Some(y), Some(z)) =
            (q[0].get(d), q[1].get(d), q[2].get(d), q[3].get(d))
        else {
            return;
        };
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if n.is_finite() && n > 0.5 && n < 1.5 {
            let (r, p, y) = euler_from_quat(&UnitQuaternion::from_quaternion(q));
            self.col.push_att(0, time, [r, p, y]);
        } else {
            self.col.stats.skip_sample(SkipReason::InvalidValue);
        }
    }
    fn on_info(&mut self, m: &InfoMessage) {
        if matches!(m.key, "sys_name" | "ver_hw" | "ver_sw" | "ver_sw_release") {
            self.info.insert(m.key.to_string(), m.value.to_vec());
        }
    }

    fn on_param(&mut self, p: &ParameterMessage) {
        if let ParameterMessage::Int32("MAV_TYPE", v, _) = p {
            self.mav_type.get_or_insert(*v);
        }
        let (name, value, stage) = match p {
            ParameterMessage::Float(n, v, s) => (*n, f64::from(*v), s),
            ParameterMessage::Int32(n, v, s) => (*n, f64::from(*v), s),
        };
        let t = match stage {
            LogStage::Definitions => None,
            LogStage::Data => Some(self.last_t_s.unwrap_or(0.0)),
        };
        self.col.params.set(name, value, t);
    }
}

fn ts_of(t: &Topic) -> F {
    match t {
        Topic::Combined(Combined { ts, .. })
        | Topic::Accel { ts, .. }
        | Topic::Gyro { ts, .. }
        | Topic::Gps(Gps { ts, .. })
        | Topic::Mag { ts, .. }
        | Topic::Baro { ts, .. }
        | Topic::GlobalPos { ts, .. }
        | Topic::LocalPos(LocalPos { ts, .. })
        | Topic::Attitude { ts, .. } => *ts,
    }
}

const KNOWN_TYPES: &[u8] = b"FIMPQBARDLCSO";

/// Framing-level check of the record at `p` (before `end`): could it be a real record? Returns
/// the end of the record.
fn plausible(
    bytes: &[u8],
    p: usize,
    end: usize,
    registered: &HashSet<u16>,
    pending: Option<u16>,
    sizes: &HashMap<u16, usize>,
) -> Option<usize> {
    let h = bytes
        .get(p..p + RECORD_HEADER_LEN)
        .filter(|_| p + RECORD_HEADER_LEN <= end)?;
    let size = u16::from_le_bytes([h[0], h[1]]) as usize;
    let ty = h[2];
    let body = bytes.get(p + RECORD_HEADER_LEN..(p + RECORD_HEADER_LEN + size).min(end))?;
    let ok = match ty {
        b'D' => {
            size >= 2 && body.len() >= 2 && {
                let id = u16::from_le_bytes([body[0], body[1]]);
                (registered.contains(&id) || pending == Some(id))
                    && sizes.get(&id).is_none_or(|s| *s == size)
            }
        }
        b'S' => size == SYNC_MAGIC.len() && body == SYNC_MAGIC,
        b'O' | b'R' => size == 2,
        b'L' => size >= 9,
        b'C' => size >= 11,
        b'A' => size >= 4,
        b'I' => size >= 1,
        b'M' => size >= 2,
        b'P' => size >= 5,
        b'Q' => size >= 6,
        b'F' => {
            // A format starts "name:type field;": look at its head only (bounded work).
            let head = &body[..body.len().min(64)];
            size >= 3
                && head.iter().all(|b| b.is_ascii_graphic() || *b == b' ')
                && head.contains(&b':')
        }
        _ => false,
    };
    ok.then_some(p + RECORD_HEADER_LEN + size)
}

/// Would px4_ulog panic on this record? (Known cases in 0.6: it indexes `A` and `P` payloads
/// without checking their length.)
fn would_panic(ty: u8, body: &[u8]) -> bool {
    match ty {
        b'A' => body.len() < 3,
        b'P' => body.is_empty() || 1 + body[0] as usize > body.len(),
        _ => false,
    }
}

pub(crate) fn read(bytes: &[u8]) -> Result<LogData, LogError> {
    let sink = RefCell::new(Sink {
        col: Collector::new(LogFormat::Ulog, bytes.len()),
        topics: HashMap::new(),
        sizes: HashMap::new(),
        info: HashMap::new(),
        mav_type: None,
        streams: HashMap::new(),
        last_accel: HashMap::new(),
        last_t_s: None,
    });
    {
        let mut on_data = |m: &DataMessage| sink.borrow_mut().on_data(m);
        let mut on_info = |m: &InfoMessage| sink.borrow_mut().on_info(m);
        let mut on_param = |m: &ParameterMessage| sink.borrow_mut().on_param(m);
        let mut parser = LogParser::default();
        parser.set_data_message_callback(&mut on_data);
        parser.set_info_message_callback(&mut on_info);
        parser.set_parameter_message_callback(&mut on_param);
        let mut framer = Framer {
            bytes,
            parser,
            registered: HashSet::new(),
            good_formats: HashMap::new(),
            format_work: HashMap::new(),
            subscribed_fields: 0,
        };
        framer.good_formats = vet_formats(bytes);
        framer.format_work = framer.good_formats.values().cloned().collect();
        framer.run(&sink)?;
    }
    let mut sink = sink.into_inner();
    if sink.col.has_imu_named(|n| n.starts_with("sensor_combined")) {
        sink.col.retain_imu(|n| n.starts_with("sensor_combined"));
    }
    let text = |k: &str| {
        sink.info.get(k).map(|v| {
            let end = v.iter().position(|b| *b == 0).unwrap_or(v.len());
            String::from_utf8_lossy(&v[..end]).trim().to_string()
        })
    };
    let sys = text("sys_name").unwrap_or_else(|| "PX4".to_string());
    let hash = text("ver_sw").map(|h| h.chars().take(8).collect::<String>());
    let release = sink
        .info
        .get("ver_sw_release")
        .filter(|v| v.len() == 4)
        .map(|v| u32::from_le_bytes([v[0], v[1], v[2], v[3]]))
        .filter(|r| *r != 0)
        .map(packed_version);
    sink.col.firmware = match (release, hash) {
        (Some(r), Some(h)) => Some(format!("{sys} {r} ({h})")),
        (Some(r), None) => Some(format!("{sys} {r}")),
        (None, Some(h)) => Some(format!("{sys} ({h})")),
        (None, None) => None,
    };
    let hw = text("ver_hw");
    sink.col.vehicle = match (sink.mav_type.map(|t| mav_type_name(t.max(0) as u32)), hw) {
        (Some(t), Some(h)) => Some(format!("{t} ({h})")),
        (Some(t), None) => Some(t),
        (None, h) => h,
    };
    Ok(sink.col.finish())
}

/// Primitive ULog field types and their sizes.
fn primitive_size(t: &str) -> Option<usize> {
    Some(match t {
        "int8_t" | "uint8_t" | "bool" | "char" => 1,
        "int16_t" | "uint16_t" => 2,
        "int32_t" | "uint32_t" | "float" => 4,
        "int64_t" | "uint64_t" | "double" => 8,
        _ => return None,
    })
}

/// A format's fields as (type, array count, field name).
type FormatFields = Vec<(String, usize, String)>;

/// One format definition as px4_ulog parses it: its name and fields, or `None` if the crate
/// would reject the string.
fn parse_format(body: &[u8]) -> Option<(String, FormatFields)> {
    let text = std::str::from_utf8(body).ok()?;
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() != 2 || parts[0].is_empty() {
        return None;
    }
    let mut fields = Vec::new();
    let mut names = HashSet::new();
    for tn in parts[1].split(';').filter(|s| !s.is_empty()) {
        let sp: Vec<&str> = tn.split(' ').collect();
        if sp.len() != 2 || sp.iter().any(|e| e.is_empty()) || !names.insert(sp[1]) {
            return None;
        }
        let tp: Vec<&str> = sp[0].split('[').collect();
        let (base, count) = match tp.as_slice() {
            [base] => (*base, 1),
            [base, n] => {
                let n = n.strip_suffix(']')?.parse::<i16>().ok()?;
                (*base, usize::try_from(n).unwrap_or(0))
            }
            _ => return None,
        };
        fields.push((base.to_string(), count, sp[1].to_string()));
    }
    Some((parts[0].to_string(), fields))
}

/// Most work (fields plus nested instances) a format may take to flatten. Real PX4 topics
/// take at most a few thousand; nested arrays of empty structs could take billions.
const MAX_FLATTEN_WORK: usize = 1_000_000;
/// Largest data message px4_ulog can describe (its offsets are u16, msg_id included).
const MAX_DATA_SIZE: usize = u16::MAX as usize;

/// Most flattening work all formats together may take.
const MAX_TOTAL_FLATTEN_WORK: usize = 10_000_000;
/// Most flattened fields all subscriptions together may hold. px4_ulog keeps a copy of the
/// flattened format (with its field names, twice) per subscription, so a few thousand
/// subscriptions to one huge format would take gigabytes; real logs hold a few ten thousand.
const MAX_SUBSCRIBED_FIELDS: usize = 500_000;

/// The format records of the definitions section that px4_ulog can flatten, by offset, with
/// their names and flattening work. The crate flattens all formats together when the data
/// section starts and gives up on the whole log if any one is bad (an undefined nested type,
/// a cycle, an overflowing size), so one damaged definition would lose every topic; and
/// nested arrays of empty structs would take it billions of steps.
fn vet_formats(bytes: &[u8]) -> HashMap<usize, (String, usize)> {
    let mut defs: Vec<(usize, Option<(String, FormatFields)>)> = Vec::new();
    let mut p = HEADER_LEN;
    while p + RECORD_HEADER_LEN <= bytes.len() {
        let size = u16::from_le_bytes([bytes[p], bytes[p + 1]]) as usize;
        let ty = bytes[p + 2];
        let end = p + RECORD_HEADER_LEN + size;
        if end > bytes.len() || !b"FIMPQB".contains(&ty) {
            break;
        }
        if ty == b'F' {
            defs.push((p, parse_format(&bytes[p + RECORD_HEADER_LEN..end])));
        }
        p = end;
    }
    let mut by_name: HashMap<&str, &FormatFields> = HashMap::new();
    let mut drop = HashSet::new();
    for (off, d) in &defs {
        match d {
            // The crate rejects a second definition of a name; the first one stands.
            Some((name, fields)) if !by_name.contains_key(name.as_str()) => {
                by_name.insert(name, fields);
            }
            _ => {
                drop.insert(*off);
            }
        }
    }
    // (size, work) of each format, None if it cannot be flattened.
    fn cost<'a>(
        name: &'a str,
        by_name: &HashMap<&'a str, &'a FormatFields>,
        memo: &mut HashMap<&'a str, Option<(usize, usize)>>,
        stack: &mut Vec<&'a str>,
    ) -> Option<(usize, usize)> {
        if let Some(c) = memo.get(name) {
            return *c;
        }
        if stack.contains(&name) {
            return None; // circular reference
        }
        let fields = by_name.get(name)?;
        stack.push(name);
        let mut size = 0usize;
        let mut work = 0usize;
        let mut ok = true;
        for (base, count, _) in fields.iter() {
            let (s, w) = match primitive_size(base) {
                Some(s) => (s, 1),
                None => match cost(base, by_name, memo, stack) {
                    Some((s, w)) => (s, w + 1),
                    None => {
                        ok = false;
                        break;
                    }
                },
            };
            size = size.saturating_add(s.saturating_mul(*count));
            work = work.saturating_add(w.saturating_mul(*count).max(1));
        }
        stack.pop();
        let c =
            (ok && size + 2 <= MAX_DATA_SIZE && work <= MAX_FLATTEN_WORK).then_some((size, work));
        memo.insert(name, c);
        c
    }
    let mut memo = HashMap::new();
    let mut keep = HashMap::new();
    let mut total = 0usize;
    for (off, d) in &defs {
        let Some((name, _)) = d else { continue };
        if drop.contains(off) {
            continue;
        }
        if let Some((_, work)) = cost(name, &by_name, &mut memo, &mut Vec::new()) {
            if total + work <= MAX_TOTAL_FLATTEN_WORK {
                total += work;
                keep.insert(*off, (name.clone(), work));
            }
        }
    }
    keep
}

/// Count the bytes `[from, to)` as skipped (nothing if the run is empty).
fn skip_bytes(sink: &RefCell<Sink>, reason: SkipReason, records: u64, from: usize, to: usize) {
    if to > from {
        sink.borrow_mut()
            .col
            .stats
            .skip(reason, records, (to - from) as u64, Some(from as u64));
    }
}

struct Framer<'b, 'c> {
    bytes: &'b [u8],
    parser: LogParser<'c>,
    registered: HashSet<u16>,
    /// Format records px4_ulog can flatten (see [`vet_formats`]), by offset.
    good_formats: HashMap<usize, (String, usize)>,
    /// Flattening work per format name, and what the subscriptions so far hold.
    format_work: HashMap<String, usize>,
    subscribed_fields: usize,
}

enum Fed {
    Ok,
    Rejected(String),
    Panicked,
}

impl Framer<'_, '_> {
    fn feed(&mut self, rec: &[u8]) -> Fed {
        match catch_unwind(AssertUnwindSafe(|| self.parser.consume_bytes(rec))) {
            Ok(Ok(())) => Fed::Ok,
            Ok(Err(e)) => Fed::Rejected(e.description),
            Err(_) => Fed::Panicked,
        }
    }

    fn run(&mut self, sink: &RefCell<Sink>) -> Result<(), LogError> {
        let bytes = self.bytes;
        let len = bytes.len();
        if len < HEADER_LEN {
            let mut s = sink.borrow_mut();
            s.col.stats.truncated = true;
            s.col
                .stats
                .skip(SkipReason::Truncated, 1, len as u64, Some(0));
            return Ok(());
        }
        match self.feed(&bytes[..HEADER_LEN]) {
            Fed::Ok => sink.borrow_mut().col.stats.bytes_in_records += HEADER_LEN as u64,
            Fed::Rejected(m) => return Err(LogError::malformed(LogFormat::Ulog, 0, m)),
            Fed::Panicked => {
                return Err(LogError::malformed(LogFormat::Ulog, 0, "header rejected"))
            }
        }
        // Appended-data offsets become known once the FlagBits record has been parsed.
        let mut sections: Vec<usize> = Vec::new();
        let mut pos = HEADER_LEN;
        let mut end = len;
        let mut checked_flags = false;
        let mut section = 0;
        loop {
            let stop = self.walk(sink, &mut pos, &mut end, &mut checked_flags, &mut sections)?;
            if stop {
                break;
            }
            // Next appended section, if any.
            if section >= sections.len() {
                break;
            }
            let start = sections[section];
            section += 1;
            end = sections.get(section).copied().unwrap_or(len);
            if start > pos {
                sink.borrow_mut().col.stats.skip(
                    SkipReason::Resync,
                    0,
                    (start - pos) as u64,
                    Some(pos as u64),
                );
            }
            pos = start.max(pos);
        }
        if pos < len {
            // Walk stopped early (decoder gave up): the rest is unread.
            let mut s = sink.borrow_mut();
            s.col.stats.skip(
                SkipReason::Malformed,
                0,
                (len - pos) as u64,
                Some(pos as u64),
            );
        }
        Ok(())
    }

    /// Walk records in `[pos, end)`. Returns `true` to stop reading altogether.
    fn walk(
        &mut self,
        sink: &RefCell<Sink>,
        pos: &mut usize,
        end: &mut usize,
        checked_flags: &mut bool,
        sections: &mut Vec<usize>,
    ) -> Result<bool, LogError> {
        let bytes = self.bytes;
        let len = bytes.len();
        // A run of skipped bytes, and where in it a record first claimed to run past the end
        // of the file: if no good record follows, the run's tail is a cut record.
        let mut skip_from: Option<usize> = None;
        let mut past_end_at: Option<usize> = None;
        while *pos < *end {
            let p = *pos;
            if *end - p < RECORD_HEADER_LEN {
                if skip_from.is_none() {
                    // A header cut short (or a section's odd tail).
                    skip_from = Some(p);
                    if *end == len {
                        past_end_at = Some(p);
                    }
                }
                *pos = *end;
                break;
            }
            let size = u16::from_le_bytes([bytes[p], bytes[p + 1]]) as usize;
            let ty = bytes[p + 2];
            let total = RECORD_HEADER_LEN + size;
            let resyncing = skip_from.is_some();
            if !KNOWN_TYPES.contains(&ty) || (resyncing && !self.chain_ok(sink, p, *end)) {
                skip_from.get_or_insert(p);
                *pos += 1;
                continue;
            }
            if p + total > *end {
                // Cut here, or a damaged size field: keep looking for a good record.
                skip_from.get_or_insert(p);
                if *end == len {
                    past_end_at.get_or_insert(p);
                }
                *pos += 1;
                continue;
            }
            if let Some(from) = skip_from.take() {
                skip_bytes(sink, SkipReason::Resync, 0, from, p);
                past_end_at = None;
            }
            let rec = &bytes[p..p + total];
            match self.feed_checked(p, rec) {
                Fed::Ok => {
                    if ty == b'A' {
                        self.registered.insert(u16::from_le_bytes([rec[4], rec[5]]));
                    }
                    let mut s = sink.borrow_mut();
                    s.col.stats.records += 1;
                    s.col.stats.bytes_in_records += total as u64;
                    *pos += total;
                }
                Fed::Panicked => {
                    skip_bytes(sink, SkipReason::Malformed, 1, p, p + total);
                    *pos += total;
                    return Ok(true);
                }
                Fed::Rejected(message) => {
                    *pos = self.rejected(sink, p, rec, *end, &message, &mut skip_from)?;
                }
            }
            if !*checked_flags && self.parser.header_complete() {
                *checked_flags = true;
                *sections = self.appended_sections(*pos);
                if let Some(first) = sections.first() {
                    *end = *first;
                }
            }
        }
        if let Some(from) = skip_from {
            match past_end_at {
                Some(cut) => {
                    skip_bytes(sink, SkipReason::Resync, 0, from, cut);
                    skip_bytes(sink, SkipReason::Truncated, 1, cut, *end);
                    sink.borrow_mut().col.stats.truncated = true;
                }
                None => skip_bytes(sink, SkipReason::Resync, 0, from, *end),
            }
        }
        Ok(false)
    }

    /// Hand the complete record at `p` to px4_ulog, unless it is one the crate would panic
    /// on, a format it cannot flatten, or a subscription over the field budget.
    fn feed_checked(&mut self, p: usize, rec: &[u8]) -> Fed {
        let ty = rec[2];
        let body = &rec[RECORD_HEADER_LEN..];
        if would_panic(ty, body) {
            Fed::Rejected(format!(
                "'{}' record of {} bytes is too short",
                ty as char,
                body.len()
            ))
        } else if ty == b'F' && !self.parser.in_data() && !self.good_formats.contains_key(&p) {
            Fed::Rejected("format definition that cannot be flattened".to_string())
        } else if ty == b'A' && !self.subscription_fits(body) {
            Fed::Rejected("subscriptions exceed the field budget".to_string())
        } else {
            self.feed(rec)
        }
    }

    /// A record px4_ulog rejected at `p` (before `end`): an error if the definitions are
    /// unusable, else the record is skipped, and the position to go on from is returned.
    fn rejected(
        &mut self,
        sink: &RefCell<Sink>,
        p: usize,
        rec: &[u8],
        end: usize,
        message: &str,
        skip_from: &mut Option<usize>,
    ) -> Result<usize, LogError> {
        let ty = rec[2];
        let total = rec.len();
        let defining = !self.parser.in_data();
        if defining && matches!(ty, b'A' | b'L' | b'C' | b'O' | b'S' | b'R' | b'D') {
            // The definitions do not flatten (or data came before them): nothing
            // after this point can be decoded.
            return Err(LogError::malformed(
                LogFormat::Ulog,
                p as u64,
                format!("definitions section unusable: {message}"),
            ));
        }
        if p + total >= end || self.chain_ok(sink, p + total, end) {
            // Framing holds: drop just this record.
            skip_bytes(sink, SkipReason::Malformed, 1, p, p + total);
            Ok(p + total)
        } else {
            // Its size field may be bad too: look for the next real record from
            // the byte after this one's start.
            sink.borrow_mut()
                .col
                .stats
                .skip(SkipReason::Malformed, 1, 0, Some(p as u64));
            *skip_from = Some(p);
            Ok(p + 1)
        }
    }

    /// The appended-data sections after `pos`, in order, once the FlagBits record is parsed.
    fn appended_sections(&self, pos: usize) -> Vec<usize> {
        let len = self.bytes.len();
        let mut offs: Vec<usize> = self
            .parser
            .appended_offsets()
            .iter()
            .map(|o| *o as usize)
            .filter(|o| *o > pos && *o < len)
            .collect();
        offs.sort_unstable();
        offs.dedup();
        offs
    }

    /// Count a subscription's fields against [`MAX_SUBSCRIBED_FIELDS`]; `false` if over.
    fn subscription_fits(&mut self, body: &[u8]) -> bool {
        let name = body
            .get(3..)
            .map(String::from_utf8_lossy)
            .unwrap_or_default();
        let work = self.format_work.get(name.as_ref()).copied().unwrap_or(0);
        if self.subscribed_fields + work > MAX_SUBSCRIBED_FIELDS {
            return false;
        }
        self.subscribed_fields += work;
        true
    }

    /// Two records in a row that look real, starting at `p`. (A subscription followed by the
    /// first data of the id it subscribes counts.)
    fn chain_ok(&self, sink: &RefCell<Sink>, p: usize, end: usize) -> bool {
        let s = sink.borrow();
        let b = self.bytes;
        match plausible(b, p, end, &self.registered, None, &s.sizes) {
            Some(next) if next >= end => true,
            Some(next) => {
                let pending = (b.get(p + 2) == Some(&b'A'))
                    .then(|| {
                        b.get(p + 4..p + 6)
                            .map(|x| u16::from_le_bytes([x[0], x[1]]))
                    })
                    .flatten();
                plausible(b, next, end, &self.registered, pending, &s.sizes).is_some()
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproject_round_trip_scale() {
        let lat0 = 47.0 * DEG;
        let (lat, lon) = px4_reproject(lat0, 8.0 * DEG, 1000.0, 0.0);
        assert!((lat - lat0 - 1000.0 / PX4_EARTH_RADIUS_M).abs() < 1e-9);
        assert!((lon - 8.0 * DEG).abs() < 1e-12);
    }

    fn def(text: &str) -> Vec<u8> {
        let mut r = (text.len() as u16).to_le_bytes().to_vec();
        r.push(b'F');
        r.extend_from_slice(text.as_bytes());
        r
    }

    #[test]
    fn formats_that_cannot_flatten_are_dropped_alone() {
        let mut b = vec![0u8; HEADER_LEN];
        let good = b.len();
        b.extend(def("good:uint64_t timestamp;float x"));
        let undefined = b.len();
        b.extend(def("bad:uint64_t timestamp;missing_t y"));
        let cycle_a = b.len();
        b.extend(def("cyc_a:cyc_b b"));
        let cycle_b = b.len();
        b.extend(def("cyc_b:cyc_a a"));
        let nested = b.len();
        b.extend(def("outer:uint64_t timestamp;good[2] g"));
        let empty = b.len();
        b.extend(def("empty:"));
        let bomb1 = b.len();
        b.extend(def("bomb1:empty[30000] e"));
        let bomb2 = b.len();
        b.extend(def("bomb2:bomb1[30000] e"));
        let huge = b.len();
        b.extend(def("huge:double[9000] d"));
        let dup = b.len();
        b.extend(def("good:uint8_t other"));
        let keep = vet_formats(&b);
        for off in [undefined, cycle_a, cycle_b, bomb2, huge, dup] {
            assert!(!keep.contains_key(&off), "{off} kept");
        }
        for off in [good, nested, empty, bomb1] {
            assert!(keep.contains_key(&off), "{off} dropped");
        }
        assert_eq!(keep[&good], ("good".to_string(), 2));
    }

    #[test]
    fn short_records_that_would_panic_are_caught() {
        assert!(would_panic(b'A', &[0, 1]));
        assert!(!would_panic(b'A', &[0, 1, 0, b'x']));
        assert!(would_panic(b'P', &[]));
        assert!(would_panic(b'P', &[10, b'a']));
    }
}
