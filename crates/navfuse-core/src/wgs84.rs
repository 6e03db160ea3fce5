//! WGS-84 ellipsoid, radii of curvature, normal gravity, Earth and transport rate,
//! geodetic <-> ECEF conversion.

use nalgebra::{Matrix3, Vector3};

/// Semi-major axis (m).
pub const A: f64 = 6_378_137.0;
/// Flattening.
pub const F: f64 = 1.0 / 298.257_223_563;
/// Semi-minor axis (m).
pub const B: f64 = A * (1.0 - F);
/// First eccentricity squared.
pub const E2: f64 = F * (2.0 - F);
/// Earth rotation rate (rad/s).
pub const OMEGA_IE: f64 = 7.292_115e-5;
/// Geocentric gravitational constant (m^3/s^2).
pub const GM: f64 = 3.986_004_418e14;
/// Normal gravity at the equator (m/s^2).
pub const GAMMA_E: f64 = 9.780_325_335_9;
/// Normal gravity at the pole (m/s^2).
pub const GAMMA_P: f64 = 9.832_184_937_8;
/// Somigliana's constant k = (b gamma_p) / (a gamma_e) - 1.
pub const SOMIGLIANA_K: f64 = B * GAMMA_P / (A * GAMMA_E) - 1.0;
/// m = omega^2 a^2 b / GM, used in the height correction of normal gravity.
pub const GRAVITY_M: f64 = OMEGA_IE * OMEGA_IE * A * A * B / GM;

/// Meridian (north-south) and prime-vertical (east-west) radii of curvature at `lat` (rad).
#[inline]
pub fn radii(lat: f64) -> (f64, f64) {
    let s = lat.sin();
    let w2 = 1.0 - E2 * s * s;
    let w = w2.sqrt();
    let rn = A / w;
    let rm = A * (1.0 - E2) / (w2 * w);
    (rm, rn)
}

/// Normal gravity magnitude (m/s^2) at geodetic latitude `lat` (rad) and ellipsoidal height `h` (m):
/// Somigliana's closed formula on the ellipsoid, with the second-order height correction
/// (NIMA TR8350.2, eq. 4-3).
#[inline]
pub fn normal_gravity(lat: f64, h: f64) -> f64 {
    let s2 = lat.sin().powi(2);
    let g0 = GAMMA_E * (1.0 + SOMIGLIANA_K * s2) / (1.0 - E2 * s2).sqrt();
    g0 * (1.0 - 2.0 / A * (1.0 + F + GRAVITY_M - 2.0 * F * s2) * h + 3.0 / (A * A) * h * h)
}

/// Earth rotation rate resolved in NED.
#[inline]
pub fn omega_ie_n(lat: f64) -> Vector3<f64> {
    Vector3::new(OMEGA_IE * lat.cos(), 0.0, -OMEGA_IE * lat.sin())
}

/// Transport rate (rotation of NED relative to ECEF) resolved in NED.
#[inline]
pub fn omega_en_n(lat: f64, h: f64, v_n: &Vector3<f64>) -> Vector3<f64> {
    let (rm, rn) = radii(lat);
    Vector3::new(
        v_n.y / (rn + h),
        -v_n.x / (rm + h),
        -v_n.y * lat.tan() / (rn + h),
    )
}

/// Geodetic (lat, lon in rad, h in m) to ECEF (m).
pub fn lla_to_ecef(lat: f64, lon: f64, h: f64) -> Vector3<f64> {
    let (_, rn) = radii(lat);
    let (sl, cl) = lat.sin_cos();
    let (so, co) = lon.sin_cos();
    Vector3::new(
        (rn + h) * cl * co,
        (rn + h) * cl * so,
        (rn * (1.0 - E2) + h) * sl,
    )
}

/// ECEF (m) to geodetic (lat, lon in rad, h in m). Iterates the latitude to convergence;
/// valid everywhere except within metres of the Earth's centre.
pub fn ecef_to_lla(r_e: &Vector3<f64>) -> (f64, f64, f64) {
    let p = r_e.x.hypot(r_e.y);
    let lon = r_e.y.atan2(r_e.x);
    // Start from Bowring's parametric-latitude estimate, then Newton-like fixed point.
    let mut lat = r_e.z.atan2(p * (1.0 - E2));
    for _ in 0..10 {
        let rn = radii(lat).1;
        let h = height_at(r_e.z, p, lat, rn);
        let new_lat = r_e.z.atan2(p * (1.0 - E2 * rn / (rn + h)));
        let done = (new_lat - lat).abs() < 1e-15;
        lat = new_lat;
        if done {
            break;
        }
    }
    // The height at the final latitude, not the one before its last step: near a pole
    // dh/dlat is about R tan(lat), so even a 1e-15 rad step moves it by micrometres.
    (lat, lon, height_at(r_e.z, p, lat, radii(lat).1))
}

/// Height above the ellipsoid of the point at distance `p` from the polar axis and `z` above
/// the equator plane, along the normal at geodetic latitude `lat` (prime-vertical radius
/// `rn` there): `p cos + z sin - a^2/R_N`, well conditioned at every latitude (the
/// `p / cos - R_N` form loses digits near the poles).
fn height_at(z: f64, p: f64, lat: f64, rn: f64) -> f64 {
    let (s, c) = lat.sin_cos();
    p * c + z * s - A * A / rn
}

/// Rotation taking ECEF vectors into NED at (lat, lon): `v_n = c_ne * v_e`.
pub fn c_ne(lat: f64, lon: f64) -> Matrix3<f64> {
    let (sl, cl) = lat.sin_cos();
    let (so, co) = lon.sin_cos();
    Matrix3::new(
        -sl * co,
        -sl * so,
        cl, //
        -so,
        co,
        0.0, //
        -cl * co,
        -cl * so,
        -sl,
    )
}

/// Small NED displacement (m) of `(lat, lon, h)` relative to `(lat0, lon0, h0)`, using the
/// radii at the reference. Exact to well under a millimetre over kilometres of separation for
/// the error magnitudes we score.
#[inline]
pub fn ned_offset(lat0: f64, lon0: f64, h0: f64, lat: f64, lon: f64, h: f64) -> Vector3<f64> {
    let (rm, rn) = radii(lat0);
    Vector3::new(
        (lat - lat0) * (rm + h0),
        wrap_pi(lon - lon0) * (rn + h0) * lat0.cos(),
        -(h - h0),
    )
}

/// Wrap an angle to (-pi, pi].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::PI;
    let mut x = (a + PI).rem_euclid(2.0 * PI) - PI;
    if x <= -PI {
        x += 2.0 * PI;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::DEG;
    use proptest::prelude::*;

    #[test]
    fn normal_gravity_known_answers() {
        // WGS-84 (NIMA TR8350.2 table): equator 9.7803253359, pole 9.8321849378.
        assert!((normal_gravity(0.0, 0.0) - 9.780_325_335_9).abs() < 1e-9);
        assert!((normal_gravity(90.0 * DEG, 0.0) - 9.832_184_937_8).abs() < 1e-9);
        // Northern and southern hemispheres are symmetric.
        assert_eq!(
            normal_gravity(30.0 * DEG, 10.0),
            normal_gravity(-30.0 * DEG, 10.0)
        );
        // Free-air gradient about -3.086e-6 s^-2 near the surface.
        let grad = (normal_gravity(45.0 * DEG, 100.0) - normal_gravity(45.0 * DEG, 0.0)) / 100.0;
        assert!((grad + 3.086e-6).abs() < 0.01e-6, "gradient {grad}");
    }

    #[test]
    fn radii_known_answers() {
        let (rm, rn) = radii(0.0);
        assert!((rn - A).abs() < 1e-6);
        assert!((rm - 6_335_439.327).abs() < 1e-3);
        let (rm, rn) = radii(90.0 * DEG);
        // At the pole both radii equal a^2 / b.
        assert!((rm - A * A / B).abs() < 1e-3 && (rn - A * A / B).abs() < 1e-3);
        assert!((A * A / B - 6_399_593.626).abs() < 1e-3);
    }

    #[test]
    fn ecef_known_answer() {
        let r = lla_to_ecef(0.0, 0.0, 0.0);
        assert!((r - Vector3::new(A, 0.0, 0.0)).norm() < 1e-9);
        let r = lla_to_ecef(90.0 * DEG, 0.0, 0.0);
        assert!((r.z - B).abs() < 1e-6 && r.x.abs() < 1e-6);
    }

    /// Near a pole the height once came from the latitude before the last iteration: 1.2 um
    /// off at this point (a proptest draw in CI).
    #[test]
    fn height_near_a_pole_round_trips() {
        for (lat, h) in [(-89.69488087498858, -470.85309823816164), (89.9, 50_000.0)] {
            let (lat2, _, h2) = ecef_to_lla(&lla_to_ecef(lat * DEG, 0.0, h));
            assert!((h2 - h).abs() < 1e-8, "{lat}: {h2} vs {h}");
            assert!((lat2 - lat * DEG).abs() < 1e-12);
        }
    }

    #[test]
    fn c_ne_is_orthonormal_and_points_down() {
        let c = c_ne(30.0 * DEG, 114.0 * DEG);
        assert!((c * c.transpose() - Matrix3::identity()).norm() < 1e-12);
        let r = lla_to_ecef(30.0 * DEG, 114.0 * DEG, 0.0);
        let down = c * (-r.normalize());
        // Down is close to the geocentric direction (within the ~0.17 deg deflection at 30 deg).
        assert!(down.z > 0.9999);
    }

    proptest! {
        #[test]
        fn lla_ecef_round_trip(lat in -89.9f64..89.9, lon in -180.0f64..180.0, h in -1000.0f64..50_000.0) {
            let r = lla_to_ecef(lat * DEG, lon * DEG, h);
            let (lat2, lon2, h2) = ecef_to_lla(&r);
            prop_assert!((lat2 - lat * DEG).abs() < 1e-12);
            prop_assert!(wrap_pi(lon2 - lon * DEG).abs() < 1e-12);
            prop_assert!((h2 - h).abs() < 1e-6);
        }

        #[test]
        fn wrap_is_in_range(a in -100.0f64..100.0) {
            let w = wrap_pi(a);
            prop_assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            prop_assert!(((a - w) / (2.0 * std::f64::consts::PI)).fract().abs() < 1e-9
                || ((a - w) / (2.0 * std::f64::consts::PI)).fract().abs() > 1.0 - 1e-9);
        }
    }
}
