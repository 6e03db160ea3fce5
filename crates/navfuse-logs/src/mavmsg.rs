//! MAVLink frames and messages shared by the tlog reader and the live MAVLink source: sizing
//! and checking a frame from its header, and converting the sensor messages to SI samples
//! (one conversion, named units from [`crate::convert`]).

use mavlink::dialects::ardupilotmega::{
    MavMessage, GPS2_RAW_DATA, GPS_RAW_INT_DATA, HIGHRES_IMU_DATA, SCALED_PRESSURE_DATA,
};
use mavlink::{calculate_crc, MavlinkVersion, Message};
use navfuse_core::{
    BaroSample, GnssFix, GnssHeading, GnssSample, HeadingOf, MagSample, Vector3, VelAxes,
};

use crate::convert::{
    fix_from_mavlink, CDEG, CDEG_C, CELSIUS_ZERO_K, CM, DEG_E7, GAUSS, HPA, MILLI_G, MILLI_GAUSS,
    MM, MRAD, MS, US,
};

pub const STX_V1: u8 = 0xFE;
pub const STX_V2: u8 = 0xFD;
/// v1: STX, len, seq, sysid, compid, msgid.
pub const V1_HEADER: usize = 6;
/// v2: STX, len, incompat, compat, seq, sysid, compid, msgid (3 bytes).
pub const V2_HEADER: usize = 10;
pub const CRC_LEN: usize = 2;
pub const SIGNATURE_LEN: usize = 13;
pub const IFLAG_SIGNED: u8 = 0x01;

/// Horizontal velocity std (m/s) assumed for `GPS_RAW_INT` when it carries no `vel_acc`
/// (MAVLink v1 and older autopilots): typical of the u-blox receivers these vehicles fly.
pub const VEL_H_ASSUMED_STD_MPS: f64 = 0.5;

/// Where a candidate frame stands.
pub enum Frame {
    /// A frame of `len` bytes (after the stamp) whose checksum is good.
    Good { len: usize, version: MavlinkVersion },
    /// The header claims more bytes than the file has.
    PastEnd,
    /// Not a frame here.
    Bad,
}

/// Size and check the frame starting at `f` (which runs to the end of the file).
pub fn check_frame(f: &[u8]) -> Frame {
    let Some(&stx) = f.first() else {
        return Frame::PastEnd;
    };
    let (header, version) = match stx {
        STX_V1 => (V1_HEADER, MavlinkVersion::V1),
        STX_V2 => (V2_HEADER, MavlinkVersion::V2),
        _ => return Frame::Bad,
    };
    let Some(&payload_len) = f.get(1) else {
        return Frame::PastEnd;
    };
    let payload_len = payload_len as usize;
    let mut len = header + payload_len + CRC_LEN;
    if version == MavlinkVersion::V2 {
        let Some(&incompat) = f.get(2) else {
            return Frame::PastEnd;
        };
        // pymavlink rejects any incompatibility flag but signing; so do we.
        if incompat & !IFLAG_SIGNED != 0 {
            return Frame::Bad;
        }
        if incompat & IFLAG_SIGNED != 0 {
            len += SIGNATURE_LEN;
        }
    }
    if f.len() < len {
        return Frame::PastEnd;
    }
    let msg_id = msg_id(f, version);
    let crc_at = header + payload_len;
    let crc = u16::from_le_bytes([f[crc_at], f[crc_at + 1]]);
    if calculate_crc(&f[1..crc_at], MavMessage::extra_crc(msg_id)) != crc {
        return Frame::Bad;
    }
    Frame::Good { len, version }
}

pub fn msg_id(f: &[u8], version: MavlinkVersion) -> u32 {
    match version {
        MavlinkVersion::V1 => u32::from(f[5]),
        MavlinkVersion::V2 => u32::from_le_bytes([f[7], f[8], f[9], 0]),
    }
}

/// (system id, component id) of a checked frame.
pub fn source_ids(f: &[u8], version: MavlinkVersion) -> (u32, u8) {
    match version {
        MavlinkVersion::V1 => (u32::from(f[3]), f[4]),
        MavlinkVersion::V2 => (u32::from(f[5]), f[6]),
    }
}

/// The payload of a checked frame.
pub fn payload(f: &[u8], version: MavlinkVersion) -> &[u8] {
    let header = match version {
        MavlinkVersion::V1 => V1_HEADER,
        MavlinkVersion::V2 => V2_HEADER,
    };
    &f[header..header + f[1] as usize]
}

/// A checked frame -> message (`None`: a message this dialect does not know, or a bad value).
pub fn parse(f: &[u8], version: MavlinkVersion) -> Option<MavMessage> {
    MavMessage::parse(version, msg_id(f, version), payload(f, version)).ok()
}

/// SCALED_IMU* / ArduPilot RAW_IMU (milli-g, milli-rad/s) -> (omega_ib_b rad/s, f_b m/s^2).
pub fn scaled_imu_rates(acc_mg: [i16; 3], gyro_mrad: [i16; 3]) -> (Vector3<f64>, Vector3<f64>) {
    let v =
        |a: [i16; 3], k: f64| Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2])) * k;
    (v(gyro_mrad, MRAD), v(acc_mg, MILLI_G))
}

/// A milligauss magnetometer triple; all zero means no magnetometer on that IMU.
pub fn mag_mgauss(t_s: f64, mag: [i16; 3]) -> Option<MagSample> {
    (mag != [0, 0, 0]).then(|| MagSample {
        t_s,
        field_b_t: Vector3::new(f64::from(mag[0]), f64::from(mag[1]), f64::from(mag[2]))
            * MILLI_GAUSS,
    })
}

/// HIGHRES_IMU in SI: time from `time_usec`, rates and specific force, field, pressure.
pub struct HighresImu {
    pub t_s: f64,
    pub omega_ib_b: Vector3<f64>,
    pub f_b: Vector3<f64>,
    pub mag: MagSample,
    pub baro: BaroSample,
}

/// HIGHRES_IMU `fields_updated` bits of the magnetometer (x, y, z).
pub const HIGHRES_MAG_BITS: u16 = 0x01C0;
/// HIGHRES_IMU `fields_updated` bit of the absolute pressure.
pub const HIGHRES_ABS_PRESSURE_BIT: u16 = 0x0200;

pub fn highres_imu(m: &HIGHRES_IMU_DATA) -> HighresImu {
    let t = m.time_usec as f64 * US;
    let f = |x: f32| f64::from(x);
    HighresImu {
        t_s: t,
        omega_ib_b: Vector3::new(f(m.xgyro), f(m.ygyro), f(m.zgyro)),
        f_b: Vector3::new(f(m.xacc), f(m.yacc), f(m.zacc)),
        mag: MagSample {
            t_s: t,
            field_b_t: Vector3::new(f(m.xmag), f(m.ymag), f(m.zmag)) * GAUSS,
        },
        baro: BaroSample {
            t_s: t,
            pressure_pa: Some(f(m.abs_pressure) * HPA),
            altitude_m: Some(f(m.pressure_alt)),
            temperature_k: Some(f(m.temperature) + CELSIUS_ZERO_K),
        },
    }
}

/// SCALED_PRESSURE -> barometer sample (time from `time_boot_ms`).
pub fn scaled_pressure(m: &SCALED_PRESSURE_DATA) -> BaroSample {
    BaroSample {
        t_s: f64::from(m.time_boot_ms) * MS,
        pressure_pa: Some(f64::from(m.press_abs) * HPA),
        altitude_m: None,
        temperature_k: Some(f64::from(m.temperature) * CDEG_C + CELSIUS_ZERO_K),
    }
}

/// 1e-5 deg (GPS_RAW_INT `hdg_acc`) in rad.
const DEG_E5: f64 = 1e-5 * navfuse_core::units::DEG;

/// The fields GPS_RAW_INT and GPS2_RAW share, in their wire units.
struct GpsFields {
    time_usec: u64,
    lat: i32,
    lon: i32,
    alt: i32,
    eph: u16,
    vel: u16,
    cog: u16,
    fix_type: u8,
    satellites_visible: u8,
    h_acc: u32,
    v_acc: u32,
    vel_acc: u32,
    /// Vehicle yaw from a dual-antenna receiver (cdeg; 0 unknown, 36000 north) and its
    /// accuracy (1e-5 deg; 0 unknown).
    yaw: u16,
    hdg_acc: u32,
}

/// The shared fields of either message (they have the same names).
macro_rules! gps_fields {
    ($m:expr) => {
        GpsFields {
            time_usec: $m.time_usec,
            lat: $m.lat,
            lon: $m.lon,
            alt: $m.alt,
            eph: $m.eph,
            vel: $m.vel,
            cog: $m.cog,
            fix_type: $m.fix_type as u8,
            satellites_visible: $m.satellites_visible,
            h_acc: $m.h_acc,
            v_acc: $m.v_acc,
            vel_acc: $m.vel_acc,
            yaw: $m.yaw,
            hdg_acc: $m.hdg_acc,
        }
    };
}

/// GPS_RAW_INT -> GNSS epoch (time from `time_usec`; `alt` taken as the height).
pub fn gps_raw_int(m: &GPS_RAW_INT_DATA) -> GnssSample {
    gps(gps_fields!(m))
}

/// GPS2_RAW (a second receiver) -> GNSS epoch, converted as GPS_RAW_INT.
pub fn gps2_raw(m: &GPS2_RAW_DATA) -> GnssSample {
    gps(gps_fields!(m))
}

/// `GPS_RAW_INT` (and `GPS2_RAW`) carry ground speed and course, no vertical velocity: the
/// epoch's velocity is horizontal-only ([`VelAxes::Horizontal`]).
fn gps(m: GpsFields) -> GnssSample {
    const UNKNOWN_U16: u16 = u16::MAX;
    let vel_n_mps = (m.vel != UNKNOWN_U16 && m.cog != UNKNOWN_U16).then(|| {
        let v = f64::from(m.vel) * CM;
        let c = f64::from(m.cog) * CDEG;
        Vector3::new(v * c.cos(), v * c.sin(), 0.0)
    });
    let vel_std_mps = vel_n_mps.map(|_| {
        let h = if m.vel_acc > 0 {
            f64::from(m.vel_acc) * MM
        } else {
            VEL_H_ASSUMED_STD_MPS
        };
        Vector3::new(h, h, 0.0)
    });
    let pos_std_m = (m.h_acc > 0 && m.v_acc > 0).then(|| {
        let h = f64::from(m.h_acc) * MM;
        Vector3::new(h, h, f64::from(m.v_acc) * MM)
    });
    GnssSample {
        t_s: m.time_usec as f64 * US,
        lat_rad: f64::from(m.lat) * DEG_E7,
        lon_rad: f64::from(m.lon) * DEG_E7,
        height_m: f64::from(m.alt) * MM,
        pos_std_m,
        vel_n_mps,
        vel_std_mps,
        vel_axes: VelAxes::Horizontal,
        fix: GnssFix {
            fix_type: Some(fix_from_mavlink(m.fix_type)),
            num_sats: (m.satellites_visible != u8::MAX).then_some(m.satellites_visible),
            // GPS_RAW_INT.eph is HDOP * 100.
            hdop: (m.eph != UNKNOWN_U16).then(|| f64::from(m.eph) / 100.0),
        },
        // The message's convention: 0 no yaw from this receiver, 36000 north, UINT16_MAX a
        // receiver set up for yaw that cannot give it now (counted as an invalid heading).
        heading: match m.yaw {
            0 => None,
            y if y <= 36000 || y == u16::MAX => Some(GnssHeading {
                heading_rad: navfuse_core::wgs84::wrap_pi(f64::from(y % u16::MAX) * CDEG),
                std_rad: (m.hdg_acc > 0).then(|| f64::from(m.hdg_acc) * DEG_E5),
                valid: y != u16::MAX,
                of: HeadingOf::Body,
            }),
            _ => None,
        },
    }
}
