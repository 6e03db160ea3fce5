//! Unit conversions from the log formats to SI, named once.

pub use navfuse_core::units::{DEG, MILLI_G};

/// microseconds -> s
pub const US: f64 = 1.0e-6;
/// milliseconds -> s
pub const MS: f64 = 1.0e-3;
/// 1e-7 degree (integer lat/lon) -> rad
pub const DEG_E7: f64 = 1.0e-7 * DEG;
/// centidegrees -> rad
pub const CDEG: f64 = 0.01 * DEG;
/// milliradians -> rad
pub const MRAD: f64 = 1.0e-3;
/// millimetres -> m (also mm/s -> m/s)
pub const MM: f64 = 1.0e-3;
/// centimetres -> m (also cm/s -> m/s)
pub const CM: f64 = 1.0e-2;
/// gauss -> tesla
pub const GAUSS: f64 = 1.0e-4;
/// milligauss -> tesla
pub const MILLI_GAUSS: f64 = 1.0e-7;
/// hectopascal (millibar) -> Pa
pub const HPA: f64 = 100.0;
/// degrees Celsius -> kelvin (offset)
pub const CELSIUS_ZERO_K: f64 = 273.15;
/// centidegrees Celsius -> degrees Celsius
pub const CDEG_C: f64 = 0.01;

/// Map a MAVLink `GPS_FIX_TYPE` (also ArduPilot's `GPS.Status`) to the scale of
/// [`navfuse_core::GnssFix::fix_type`].
pub fn fix_from_mavlink(v: u8) -> u8 {
    match v {
        0 | 1 => 0, // no GPS, no fix
        2 => 2,
        3 => 3,
        4 => 6, // DGPS
        5 => 7, // RTK float
        6 => 8, // RTK fixed
        7 => 3, // static fixed position: a 3D fix
        8 => 6, // PPP: corrected, like DGPS
        _ => 0,
    }
}

/// Map PX4's `fix_type` (0-1 none, 2 2D, 3 3D, 4 RTCM code differential, 5 RTK float,
/// 6 RTK fixed, 8 extrapolated) to the scale of [`navfuse_core::GnssFix::fix_type`].
pub fn fix_from_px4(v: u8) -> u8 {
    match v {
        8 => 1, // extrapolated = dead reckoning
        _ => fix_from_mavlink(v.min(6)),
    }
}

/// A version packed as 0xAABBCCTT (major, minor, patch, type), as PX4's `ver_sw_release` and
/// MAVLink's `AUTOPILOT_VERSION.flight_sw_version` are: type 255 release, 192+ rc, 128+ beta,
/// 64+ alpha, else development.
pub fn packed_version(v: u32) -> String {
    let (maj, min, pat, ty) = (v >> 24, (v >> 16) & 0xff, (v >> 8) & 0xff, v & 0xff);
    let suffix = match ty {
        255 => "",
        192..=254 => "-rc",
        128..=191 => "-beta",
        64..=127 => "-alpha",
        _ => "-dev",
    };
    format!("v{maj}.{min}.{pat}{suffix}")
}

/// Readable name of a MAVLink `MAV_TYPE` (also PX4's `MAV_TYPE` parameter).
pub fn mav_type_name(t: u32) -> String {
    let s = match t {
        1 => "fixed wing",
        2 => "quadrotor",
        3 => "coaxial helicopter",
        4 => "helicopter",
        10 => "ground rover",
        11 => "surface boat",
        12 => "submarine",
        13 => "hexarotor",
        14 => "octorotor",
        15 => "tricopter",
        19 => "VTOL tailsitter duo",
        20 => "VTOL tailsitter quad",
        21 => "VTOL tiltrotor",
        22 => "VTOL fixed rotor",
        29 => "dodecarotor",
        35 => "decarotor",
        _ => return format!("MAV_TYPE {t}"),
    };
    s.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_string() {
        assert_eq!(packed_version(0x010F_0000), "v1.15.0-dev");
        assert_eq!(packed_version(0x010C_03FF), "v1.12.3");
    }

    #[test]
    fn fix_scales() {
        assert_eq!(fix_from_mavlink(1), 0);
        assert_eq!(fix_from_mavlink(3), 3);
        assert_eq!(fix_from_mavlink(6), 8);
        assert_eq!(fix_from_px4(8), 1);
        assert_eq!(fix_from_px4(5), 7);
    }
}
