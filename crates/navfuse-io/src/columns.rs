//! The one column vocabulary of every CSV navfuse reads: each quantity has a canonical name
//! (what navfuse's own writers use; the solution CSV's names where it has the quantity) and
//! the aliases other writers use, each with its unit. Readers find a quantity by any of its
//! names, case-insensitively; where a file has more than one, the first in the list wins.
//!
//! | quantity | canonical | aliases (unit when it differs) |
//! |---|---|---|
//! | time (s) | `time_s` | `t_s` (navfuse simulate, gnss-ins-sim, the log exports), `time` |
//! | latitude, longitude (deg) | `lat_deg`, `lon_deg` | `lat`, `lon` |
//! | ellipsoidal height (m) | `height_m` | `h_m`, `height` |
//! | altitude on another datum (m) | `alt_m` | `alt_msl_m` (see [`Vertical`]) |
//! | NED velocity (m/s) | `vel_n_mps`.. | `vel_n`.. (simulate), `vn_mps`.. (log exports), `vn`.. |
//! | roll, pitch, yaw (deg) | `roll_deg`.. | `roll_rad`.. (rad: the log exports) |
//! | accel bias (m/s^2) | `accel_bias_x_mps2`.. | `accel_bias_x`.. |
//! | gyro bias (deg/h) | `gyro_bias_x_dph`.. | `gyro_bias_x`.., `gyro_bias_x_radps`.. (rad/s: simulate, gnss-ins-sim) |
//! | position std N/E/D (m) | `pos_std_n_m`.. | `std_n`.. |
//! | velocity std N/E/D (m/s) | `vel_std_n_mps`.. | `std_vn`.. |
//! | attitude std (deg) | `roll_std_deg`.. | `roll_std_rad`.. (rad) |
//! | gyro rate (rad/s) | `gyro_x`.. | `gyro_x_radps`.., `gx_rads`.. (log exports) |
//! | specific force (m/s^2) | `accel_x`.. | `accel_x_mps2`.., `ax_mps2`.. (log exports) |
//! | wheel speed (m/s) | `speed_mps` | |
//! | GNSS fix type, satellites, HDOP | `fix_type`, `num_sats`, `hdop` | `nsat` |
//! | dual-antenna heading of the baseline and its std (deg) | `heading_deg`, `heading_std_deg` | `heading_rad`, `heading_std_rad` (rad) |
//!
//! The simulator keeps the gnss-ins-sim names (`t_s`, `vel_n`, `std_n`, rad/s gyro bias) so
//! its files stay readable by that tool's users; they are aliases here, not a second format.

/// One accepted column name and what one unit of it is in SI (rad, m, s, rad/s, m/s^2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Name {
    pub name: &'static str,
    pub to_si: f64,
}

/// A quantity and every name it goes by; the first is the canonical one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantity {
    pub names: &'static [Name],
}

/// A column found in a header: its index and the factor taking its values to SI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Found {
    pub index: usize,
    pub to_si: f64,
    pub name: &'static str,
}

impl Quantity {
    /// The canonical name (what navfuse writes).
    pub fn canonical(&self) -> &'static str {
        self.names[0].name
    }

    /// The canonical unit in SI.
    pub fn canonical_to_si(&self) -> f64 {
        self.names[0].to_si
    }

    /// The first of this quantity's names that `headers` holds.
    pub fn find<'h>(&self, headers: impl IntoIterator<Item = &'h str> + Clone) -> Option<Found> {
        self.names.iter().find_map(|n| {
            headers
                .clone()
                .into_iter()
                .position(|h| h.trim().eq_ignore_ascii_case(n.name))
                .map(|index| Found {
                    index,
                    to_si: n.to_si,
                    name: n.name,
                })
        })
    }

    /// Every accepted name, for error messages: `time_s (or t_s, time)`.
    pub fn describe(&self) -> String {
        let rest: Vec<&str> = self.names[1..].iter().map(|n| n.name).collect();
        if rest.is_empty() {
            self.canonical().to_string()
        } else {
            format!("{} (or {})", self.canonical(), rest.join(", "))
        }
    }
}

/// Which vertical a trajectory file carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Vertical {
    /// `height_m`: height above the WGS-84 ellipsoid, scored as it is.
    Ellipsoid,
    /// `alt_m`: an altitude on another datum (MSL, or an autopilot's own reference, as in the
    /// onboard estimates): scoring removes the mean vertical offset first.
    OtherDatum,
    /// No height column: horizontal-only scoring.
    None,
}

use navfuse_core::units::{DEG, DEG_PER_H};

const fn n(name: &'static str, to_si: f64) -> Name {
    Name { name, to_si }
}

macro_rules! quantity {
    ($($name:expr => $si:expr),+ $(,)?) => {
        Quantity { names: &[$(n($name, $si)),+] }
    };
}

pub const TIME: Quantity = quantity!("time_s" => 1.0, "t_s" => 1.0, "time" => 1.0);
pub const LAT: Quantity = quantity!("lat_deg" => DEG, "lat" => DEG);
pub const LON: Quantity = quantity!("lon_deg" => DEG, "lon" => DEG);
pub const HEIGHT: Quantity = quantity!("height_m" => 1.0, "h_m" => 1.0, "height" => 1.0);
pub const ALT: Quantity = quantity!("alt_m" => 1.0, "alt_msl_m" => 1.0);
pub const VEL: [Quantity; 3] = [
    quantity!("vel_n_mps" => 1.0, "vel_n" => 1.0, "vn_mps" => 1.0, "vn" => 1.0),
    quantity!("vel_e_mps" => 1.0, "vel_e" => 1.0, "ve_mps" => 1.0, "ve" => 1.0),
    quantity!("vel_d_mps" => 1.0, "vel_d" => 1.0, "vd_mps" => 1.0, "vd" => 1.0),
];
pub const RPY: [Quantity; 3] = [
    quantity!("roll_deg" => DEG, "roll_rad" => 1.0),
    quantity!("pitch_deg" => DEG, "pitch_rad" => 1.0),
    quantity!("yaw_deg" => DEG, "yaw_rad" => 1.0),
];
pub const ACCEL_BIAS: [Quantity; 3] = [
    quantity!("accel_bias_x_mps2" => 1.0, "accel_bias_x" => 1.0),
    quantity!("accel_bias_y_mps2" => 1.0, "accel_bias_y" => 1.0),
    quantity!("accel_bias_z_mps2" => 1.0, "accel_bias_z" => 1.0),
];
pub const GYRO_BIAS: [Quantity; 3] = [
    quantity!("gyro_bias_x_dph" => DEG_PER_H, "gyro_bias_x" => 1.0, "gyro_bias_x_radps" => 1.0),
    quantity!("gyro_bias_y_dph" => DEG_PER_H, "gyro_bias_y" => 1.0, "gyro_bias_y_radps" => 1.0),
    quantity!("gyro_bias_z_dph" => DEG_PER_H, "gyro_bias_z" => 1.0, "gyro_bias_z_radps" => 1.0),
];
pub const POS_STD: [Quantity; 3] = [
    quantity!("pos_std_n_m" => 1.0, "std_n" => 1.0),
    quantity!("pos_std_e_m" => 1.0, "std_e" => 1.0),
    quantity!("pos_std_d_m" => 1.0, "std_d" => 1.0),
];
pub const VEL_STD: [Quantity; 3] = [
    quantity!("vel_std_n_mps" => 1.0, "std_vn" => 1.0),
    quantity!("vel_std_e_mps" => 1.0, "std_ve" => 1.0),
    quantity!("vel_std_d_mps" => 1.0, "std_vd" => 1.0),
];
pub const ATT_STD: [Quantity; 3] = [
    quantity!("roll_std_deg" => DEG, "roll_std_rad" => 1.0),
    quantity!("pitch_std_deg" => DEG, "pitch_std_rad" => 1.0),
    quantity!("yaw_std_deg" => DEG, "yaw_std_rad" => 1.0),
];
pub const GYRO: [Quantity; 3] = [
    quantity!("gyro_x" => 1.0, "gyro_x_radps" => 1.0, "gx_rads" => 1.0),
    quantity!("gyro_y" => 1.0, "gyro_y_radps" => 1.0, "gy_rads" => 1.0),
    quantity!("gyro_z" => 1.0, "gyro_z_radps" => 1.0, "gz_rads" => 1.0),
];
pub const ACCEL: [Quantity; 3] = [
    quantity!("accel_x" => 1.0, "accel_x_mps2" => 1.0, "ax_mps2" => 1.0),
    quantity!("accel_y" => 1.0, "accel_y_mps2" => 1.0, "ay_mps2" => 1.0),
    quantity!("accel_z" => 1.0, "accel_z_mps2" => 1.0, "az_mps2" => 1.0),
];
pub const SPEED: Quantity = quantity!("speed_mps" => 1.0);
pub const FIX_TYPE: Quantity = quantity!("fix_type" => 1.0);
pub const NUM_SATS: Quantity = quantity!("num_sats" => 1.0, "nsat" => 1.0);
pub const HDOP: Quantity = quantity!("hdop" => 1.0);
/// Dual-antenna heading (of the antenna baseline, from true north, clockwise) in `gnss.csv`.
pub const HEADING: Quantity = quantity!("heading_deg" => DEG, "heading_rad" => 1.0);
pub const HEADING_STD: Quantity = quantity!("heading_std_deg" => DEG, "heading_std_rad" => 1.0);

/// The vocabulary entry whose canonical name is `canonical`, if there is one (columns such
/// as `status` or the test ratios have no aliases and no entry).
pub fn by_canonical(canonical: &str) -> Option<Quantity> {
    let singles = [
        TIME,
        LAT,
        LON,
        HEIGHT,
        ALT,
        SPEED,
        FIX_TYPE,
        NUM_SATS,
        HDOP,
        HEADING,
        HEADING_STD,
    ];
    let triples = [
        VEL, RPY, ACCEL_BIAS, GYRO_BIAS, POS_STD, VEL_STD, ATT_STD, GYRO, ACCEL,
    ];
    singles
        .into_iter()
        .chain(triples.into_iter().flatten())
        .find(|q| q.canonical() == canonical)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliases_are_found_with_their_unit() {
        let h = ["t_s", "lat_deg", "lon_deg", "alt_m", "vn_mps", "roll_rad"];
        assert_eq!(TIME.find(h).map(|f| f.index), Some(0));
        assert_eq!(HEIGHT.find(h), None);
        assert_eq!(ALT.find(h).map(|f| f.index), Some(3));
        assert_eq!(VEL[0].find(h).map(|f| f.index), Some(4));
        let roll = RPY[0].find(h).expect("roll_rad");
        assert_eq!((roll.index, roll.to_si, roll.name), (5, 1.0, "roll_rad"));
        assert_eq!(RPY[0].find(["ROLL_DEG"]).map(|f| f.to_si), Some(DEG));
        // The canonical name wins over an alias in the same header.
        assert_eq!(TIME.find(["t_s", "time_s"]).map(|f| f.index), Some(1));
        assert_eq!(TIME.describe(), "time_s (or t_s, time)");
        assert_eq!(SPEED.describe(), "speed_mps");
    }

    /// Every solution column with a quantity is that quantity's canonical name, and no name
    /// belongs to two quantities.
    #[test]
    fn the_vocabulary_is_consistent() {
        for c in crate::solution::COLUMNS {
            if let Some(q) = by_canonical(c) {
                assert_eq!(q.canonical(), c);
            }
        }
        for c in [
            "time_s",
            "lat_deg",
            "height_m",
            "vel_n_mps",
            "gyro_bias_z_dph",
        ] {
            assert!(by_canonical(c).is_some(), "{c}");
        }
        let mut all: Vec<&str> = Vec::new();
        let singles = [
            TIME,
            LAT,
            LON,
            HEIGHT,
            ALT,
            SPEED,
            FIX_TYPE,
            NUM_SATS,
            HDOP,
            HEADING,
            HEADING_STD,
        ];
        let triples = [
            VEL, RPY, ACCEL_BIAS, GYRO_BIAS, POS_STD, VEL_STD, ATT_STD, GYRO, ACCEL,
        ];
        for q in singles.into_iter().chain(triples.into_iter().flatten()) {
            all.extend(q.names.iter().map(|n| n.name));
        }
        let mut sorted = all.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), all.len(), "a name used twice");
    }
}
