//! Strapdown mechanisation in the local-level NED frame with geodetic position.
//!
//! Pure functions of (state, previous increment, current increment). The velocity update
//! uses the two-sample sculling and rotation compensation of Savage (1998) with Coriolis and
//! gravity evaluated at the extrapolated mid-interval state; the attitude update uses the
//! two-sample coning correction and rotates the navigation frame by Earth plus transport rate.
//! Attitude lives in one representation only: the unit quaternion `q_nb`.

use crate::wgs84;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Navigation state: geodetic position, NED velocity, body->NED attitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavState {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub v_n: Vector3<f64>,
    pub q_nb: UnitQuaternion<f64>,
}

impl NavState {
    /// Body->NED direction cosine matrix.
    #[inline]
    pub fn c_nb(&self) -> Matrix3<f64> {
        self.q_nb.to_rotation_matrix().into_inner()
    }

    /// True when every component is finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        // x * 0 is 0 for every finite x and NaN for NaN and the infinities: one branch-free
        // sum of those instead of eleven tests.
        let q = &self.q_nb.coords;
        let v = &self.v_n;
        let zero = [
            self.lat_rad,
            self.lon_rad,
            self.height_m,
            v.x,
            v.y,
            v.z,
            q.x,
            q.y,
            q.z,
            q.w,
        ]
        .iter()
        .fold(0.0, |acc, x| acc + x * 0.0);
        zero == 0.0
    }
}

/// One IMU increment as the mechanisation sees it (already bias/scale corrected).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Increment {
    pub dtheta_b: Vector3<f64>,
    pub dvel_b: Vector3<f64>,
    pub dt_s: f64,
}

/// Environment quantities at one position and velocity, reused by the filter's error model.
#[derive(Clone, Copy, Debug)]
pub struct Environment {
    pub rm: f64,
    pub rn: f64,
    pub omega_ie_n: Vector3<f64>,
    pub omega_en_n: Vector3<f64>,
    pub g_n: Vector3<f64>,
    /// Sine and cosine of the latitude the quantities were evaluated at.
    pub sin_lat: f64,
    pub cos_lat: f64,
    /// `1 / (rm + h)`, `1 / (rn + h)` and `1 / cos lat`, for the error model too.
    pub inv_rm_h: f64,
    pub inv_rn_h: f64,
    pub sec_lat: f64,
}

impl Environment {
    /// Everything from the WGS-84 functions themselves (the reference evaluation).
    #[inline]
    pub fn at(lat: f64, h: f64, v_n: &Vector3<f64>) -> Self {
        let (rm, rn) = wgs84::radii(lat);
        let (s, c) = lat.sin_cos();
        Environment {
            rm,
            rn,
            omega_ie_n: Vector3::new(wgs84::OMEGA_IE * c, 0.0, -wgs84::OMEGA_IE * s),
            omega_en_n: Vector3::new(
                v_n.y / (rn + h),
                -v_n.x / (rm + h),
                -v_n.y * lat.tan() / (rn + h),
            ),
            g_n: Vector3::new(0.0, 0.0, wgs84::normal_gravity(lat, h)),
            sin_lat: s,
            cos_lat: c,
            inv_rm_h: 1.0 / (rm + h),
            inv_rn_h: 1.0 / (rn + h),
            sec_lat: 1.0 / c,
        }
    }

    /// The same quantities from the latitude's sine and cosine: one square root and one
    /// division shared by both radii and normal gravity, reciprocals instead of repeated
    /// divisions. Agrees with [`Environment::at`] to a few ulp.
    #[inline]
    pub fn from_sin_cos(sin_lat: f64, cos_lat: f64, h: f64, v_n: &Vector3<f64>) -> Self {
        Self::from_lat(&Lat::from_sin_cos(sin_lat, cos_lat), h, v_n)
    }

    #[inline]
    fn from_lat(l: &Lat, h: f64, v_n: &Vector3<f64>) -> Self {
        let (inv_rmh, inv_rnh) = (1.0 / (l.rm + h), 1.0 / (l.rn + h));
        Self::with_reciprocals(l, h, inv_rmh, inv_rnh, 1.0 / l.c, v_n)
    }

    /// [`Environment::from_lat`] with `1 / (rm + h)`, `1 / (rn + h)` and `1 / cos lat` given.
    #[inline]
    fn with_reciprocals(
        l: &Lat,
        h: f64,
        inv_rmh: f64,
        inv_rnh: f64,
        sec_lat: f64,
        v_n: &Vector3<f64>,
    ) -> Self {
        let tan_lat = l.s * sec_lat;
        Environment {
            rm: l.rm,
            rn: l.rn,
            omega_ie_n: Vector3::new(wgs84::OMEGA_IE * l.c, 0.0, -wgs84::OMEGA_IE * l.s),
            omega_en_n: Vector3::new(
                v_n.y * inv_rnh,
                -v_n.x * inv_rmh,
                -v_n.y * tan_lat * inv_rnh,
            ),
            g_n: Vector3::new(0.0, 0.0, l.gravity(h)),
            sin_lat: l.s,
            cos_lat: l.c,
            inv_rm_h: inv_rmh,
            inv_rn_h: inv_rnh,
            sec_lat,
        }
    }

    /// Rotation rate of the navigation frame w.r.t. inertial space, `omega_ie_n + omega_en_n`.
    #[inline]
    pub fn omega_in_n(&self) -> Vector3<f64> {
        self.omega_ie_n + self.omega_en_n
    }
}

/// Reciprocals of series denominators and constants (multiplications in the hot path).
const INV_6: f64 = 1.0 / 6.0;
const INV_12: f64 = 1.0 / 12.0;
const INV_20: f64 = 1.0 / 20.0;
const INV_30: f64 = 1.0 / 30.0;
const INV_42: f64 = 1.0 / 42.0;
const INV_56: f64 = 1.0 / 56.0;
const INV_72: f64 = 1.0 / 72.0;
const INV_A: f64 = 1.0 / wgs84::A;

/// Latitude terms shared by the radii and normal gravity: sine, cosine, `1 / w` with
/// `w = sqrt(1 - e^2 sin^2 lat)`, and both radii of curvature.
#[derive(Clone, Copy)]
struct Lat {
    s: f64,
    c: f64,
    inv_w: f64,
    rm: f64,
    rn: f64,
}

impl Lat {
    #[inline]
    fn from_sin_cos(s: f64, c: f64) -> Self {
        let inv_w = 1.0 / (1.0 - wgs84::E2 * (s * s)).sqrt();
        Lat {
            s,
            c,
            inv_w,
            rm: wgs84::A * (1.0 - wgs84::E2) * (inv_w * inv_w * inv_w),
            rn: wgs84::A * inv_w,
        }
    }

    /// [`wgs84::normal_gravity`] at this latitude and height `h`.
    #[inline]
    fn gravity(&self, h: f64) -> f64 {
        use wgs84::{A, F, GAMMA_E, GRAVITY_M, SOMIGLIANA_K};
        let s2 = self.s * self.s;
        let g0 = GAMMA_E * (1.0 + SOMIGLIANA_K * s2) * self.inv_w;
        g0 * (1.0 - 2.0 / A * (1.0 + F + GRAVITY_M - 2.0 * F * s2) * h + 3.0 / (A * A) * h * h)
    }
}

/// The latitude terms at points within one interval's travel of a reference latitude,
/// without libm calls, square roots or divisions: angle addition with the series of the
/// difference `d`, and the radii from the binomial series of `w^2 = w0^2 (1 - eps)`, with
/// `eps = e^2 (sin^2 lat - sin^2 lat0) / w0^2 = e^2 / w0^2 sin d sin(2 lat0 + d)`.
/// For |d| < 1e-6 rad (6 m of latitude) every series remainder is below 1e-18 relative;
/// farther away the terms are evaluated afresh.
#[derive(Clone, Copy)]
struct NearLat {
    lat0: f64,
    at0: Lat,
    /// `eps = d (k1 + k2 d)` to second order in `d`.
    k1: f64,
    k2: f64,
}

impl NearLat {
    #[inline]
    fn new(lat0: f64, at0: Lat) -> Self {
        let f = wgs84::E2 * (at0.inv_w * at0.inv_w);
        NearLat {
            lat0,
            at0,
            k1: f * 2.0 * at0.s * at0.c,
            k2: f * (at0.c * at0.c - at0.s * at0.s),
        }
    }

    #[inline]
    fn at(&self, lat: f64) -> Lat {
        let d = lat - self.lat0;
        if d.abs() >= 1e-6 {
            let (s, c) = lat.sin_cos();
            return Lat::from_sin_cos(s, c);
        }
        let l = &self.at0;
        let (s, c) = near_sin_cos(l.s, l.c, d);
        let eps = d * (self.k1 + self.k2 * d);
        let rn_f = eps * (0.5 + 0.375 * eps);
        Lat {
            s,
            c,
            inv_w: l.inv_w + l.inv_w * rn_f,
            rm: l.rm + l.rm * (eps * (1.5 + 1.875 * eps)),
            rn: l.rn + l.rn * rn_f,
        }
    }
}

/// Sine and cosine of `x0 + d` from those of `x0` for |d| < 1e-6: sin d = d and
/// cos d = 1 - d^2 / 2 to within d^3 / 6 < 2e-19.
#[inline]
fn near_sin_cos(s0: f64, c0: f64, d: f64) -> (f64, f64) {
    let hd2 = 0.5 * d * d;
    (s0 + (c0 * d - s0 * hd2), c0 - (s0 * d + c0 * hd2))
}

/// Sine and cosine of a latitude that moves little from one call to the next (once per IMU
/// sample): the last libm evaluation is kept and latitudes within 1e-6 rad of it (6 m) are
/// reached by angle addition, as the mechanisation does within an interval.
#[derive(Clone, Copy, Debug)]
pub struct LatTrig {
    lat0: f64,
    s0: f64,
    c0: f64,
}

impl Default for LatTrig {
    fn default() -> Self {
        // NaN: the first call evaluates afresh.
        LatTrig {
            lat0: f64::NAN,
            s0: 0.0,
            c0: 1.0,
        }
    }
}

impl LatTrig {
    #[inline]
    pub fn sin_cos(&mut self, lat: f64) -> (f64, f64) {
        let d = lat - self.lat0;
        if d.abs() < 1e-6 {
            return near_sin_cos(self.s0, self.c0, d);
        }
        let (s, c) = lat.sin_cos();
        *self = LatTrig {
            lat0: lat,
            s0: s,
            c0: c,
        };
        (s, c)
    }
}

/// `exp` of a rotation vector as a quaternion, with the series of cos(x) and sin(x)/x for
/// the small half-angles `x` of one IMU interval (remainders below 1e-20 for x < 1e-3, where
/// two terms do, and for x < 0.05 with four), else the closed form. Same function as
/// `rotation::quat_exp`, without the libm calls.
#[inline]
fn quat_exp_small(rv: &Vector3<f64>) -> Quaternion<f64> {
    let h = 0.5 * rv;
    let x2 = h.norm_squared();
    let (c, sinc) = if x2 < 1e-6 {
        (
            1.0 - 0.5 * x2 * (1.0 - x2 * INV_12),
            1.0 - x2 * INV_6 * (1.0 - x2 * INV_20),
        )
    } else if x2 < 0.05 * 0.05 {
        (
            1.0 - 0.5 * x2 * (1.0 - x2 * INV_12 * (1.0 - x2 * INV_30 * (1.0 - x2 * INV_56))),
            1.0 - x2 * INV_6 * (1.0 - x2 * INV_20 * (1.0 - x2 * INV_42 * (1.0 - x2 * INV_72))),
        )
    } else {
        let x = x2.sqrt();
        let (s, c) = x.sin_cos();
        (c, s / x)
    };
    Quaternion::new(c, h.x * sinc, h.y * sinc, h.z * sinc)
}

/// Advance `s` over one IMU interval. `prev` is the previous interval's increment (for the
/// two-sample coning/sculling terms); pass `None` for the first sample after a (re)start.
#[inline]
pub fn mechanise(s: &NavState, prev: Option<&Increment>, cur: &Increment) -> NavState {
    let (sl, cl) = s.lat_rad.sin_cos();
    let env0 = Environment::from_sin_cos(sl, cl, s.height_m, &s.v_n);
    mechanise_at(s, &env0, &s.c_nb(), prev, cur)
}

/// [`mechanise`] with the start-of-interval environment and attitude matrix supplied by the
/// caller (the filter computes both once per sample for its error model too). `env0` must be
/// the environment at `s` and `c_nb` its attitude matrix.
///
/// Inlined into its callers, so that a caller compiled for a wider instruction set (the
/// filter's AVX2 build of its prediction) compiles this for it too.
#[inline(always)]
pub fn mechanise_at(
    s: &NavState,
    env0: &Environment,
    c_nb: &Matrix3<f64>,
    prev: Option<&Increment>,
    cur: &Increment,
) -> NavState {
    let dt = cur.dt_s;
    let zero = Vector3::zeros();
    let (pdth, pdv) = prev.map_or((zero, zero), |p| (p.dtheta_b, p.dvel_b));
    let (lat, h) = (s.lat_rad, s.height_m);
    let near = NearLat::new(
        lat,
        Lat {
            s: env0.sin_lat,
            c: env0.cos_lat,
            inv_w: env0.rn * INV_A,
            rm: env0.rm,
            rn: env0.rn,
        },
    );
    let inv_rmh0 = env0.inv_rm_h;

    // Specific-force increment at the start of the interval, rotation compensation and
    // two-sample sculling included, resolved in the start-of-interval navigation frame.
    let dv_sf_b = cur.dvel_b
        + 0.5 * cur.dtheta_b.cross(&cur.dvel_b)
        + (pdth.cross(&cur.dvel_b) + pdv.cross(&cur.dtheta_b)) * INV_12;
    let dv_sf_n0 = c_nb * dv_sf_b;

    // Velocity increment with the navigation-frame rotation over the interval and Coriolis
    // and gravity at the given (mid-interval) environment and velocity.
    let dv_n = |env: &Environment, v_mid: &Vector3<f64>| {
        let zeta = env.omega_in_n() * dt;
        let dv_sf_n = dv_sf_n0 - 0.5 * zeta.cross(&dv_sf_n0);
        let dv_gcor = (env.g_n - (2.0 * env.omega_ie_n + env.omega_en_n).cross(v_mid)) * dt;
        dv_sf_n + dv_gcor
    };
    // First pass at the start-of-interval environment gives a mid-interval velocity estimate.
    let v_mid0 = s.v_n + 0.5 * dv_n(env0, &s.v_n);
    // Extrapolated mid-interval position.
    let h_mid = h - 0.5 * v_mid0.z * dt;
    let lat_mid = lat + 0.5 * v_mid0.x * dt * inv_rmh0;
    let l_mid = near.at(lat_mid);
    let inv_rmh_mid = 1.0 / (l_mid.rm + h_mid);
    let inv_rnh_mid = 1.0 / (l_mid.rn + h_mid);
    let inv_c_mid = 1.0 / l_mid.c;
    let env_mid =
        Environment::with_reciprocals(&l_mid, h_mid, inv_rmh_mid, inv_rnh_mid, inv_c_mid, &v_mid0);
    let v_new = s.v_n + dv_n(&env_mid, &v_mid0);

    // Position: trapezoidal velocity, radii at the mid-interval point the velocity update
    // used. That point lies off the midpoint of the new position by half the second pass's
    // velocity change times dt (a few nanometres at 50 Hz and 1 g), which moves the radii
    // by parts in 1e16: the same step as iterating the radii at the new midpoint,
    // without its five divisions.
    let v_avg = 0.5 * (s.v_n + v_new);
    let h_new = h - v_avg.z * dt;
    let lat_new = lat + v_avg.x * dt * inv_rmh_mid;
    let lon_new = s.lon_rad + v_avg.y * dt * inv_rnh_mid * inv_c_mid;

    // Attitude: body rotation with coning correction, navigation-frame rotation over the
    // interval at the mid-interval position and velocity.
    let rot_b = cur.dtheta_b + pdth.cross(&cur.dtheta_b) * INV_12;
    let q_body = s.q_nb.quaternion() * quat_exp_small(&rot_b);
    let omega_in_avg = Vector3::new(
        wgs84::OMEGA_IE * l_mid.c + v_avg.y * inv_rnh_mid,
        -v_avg.x * inv_rmh_mid,
        -wgs84::OMEGA_IE * l_mid.s - v_avg.y * (l_mid.s * inv_c_mid) * inv_rnh_mid,
    );
    let q = quat_exp_small(&(-omega_in_avg * dt)) * q_body;
    // |q| differs from one by rounding only: one Newton step of 1/sqrt from 1 normalises
    // it exactly (error 1.5 (|q|^2 - 1)^2).
    let n2 = q.norm_squared();
    let inv_n = if (n2 - 1.0).abs() < 1e-9 {
        1.5 - 0.5 * n2
    } else {
        1.0 / n2.sqrt()
    };
    let lon_new = if lon_new > -std::f64::consts::PI && lon_new <= std::f64::consts::PI {
        lon_new
    } else {
        wgs84::wrap_pi(lon_new)
    };

    NavState {
        lat_rad: lat_new,
        lon_rad: lon_new,
        height_m: h_new,
        v_n: v_new,
        q_nb: UnitQuaternion::new_unchecked(q * inv_n),
    }
}

/// Stateful wrapper that remembers the previous increment for the two-sample corrections.
#[derive(Clone, Debug, Default)]
pub struct Strapdown {
    prev: Option<Increment>,
}

impl Strapdown {
    pub fn new() -> Self {
        Self::default()
    }

    /// Forget the previous increment (after a time gap or restart).
    pub fn reset(&mut self) {
        self.prev = None;
    }

    /// The previous increment, if any.
    pub fn previous(&self) -> Option<&Increment> {
        self.prev.as_ref()
    }

    /// Advance the state by one increment.
    pub fn step(&mut self, s: &mut NavState, cur: &Increment) {
        *s = mechanise(s, self.prev.as_ref(), cur);
        self.prev = Some(*cur);
    }

    /// [`Strapdown::step`] with the start-of-interval environment and attitude matrix given
    /// (see [`mechanise_at`]).
    #[inline]
    pub fn step_at(
        &mut self,
        s: &mut NavState,
        env0: &Environment,
        c_nb: &Matrix3<f64>,
        cur: &Increment,
    ) {
        *s = mechanise_at(s, env0, c_nb, self.prev.as_ref(), cur);
        self.prev = Some(*cur);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::quat_from_euler;
    use crate::units::DEG;

    /// The mechanisation as first written: every environment quantity from the WGS-84
    /// functions, quaternion exponentials from nalgebra. The optimised one must agree.
    fn mechanise_reference(s: &NavState, prev: Option<&Increment>, cur: &Increment) -> NavState {
        use crate::rotation::{quat_exp, skew};
        let dt = cur.dt_s;
        let zero = Vector3::zeros();
        let (pdth, pdv) = prev.map_or((zero, zero), |p| (p.dtheta_b, p.dvel_b));
        let c_nb = s.c_nb();
        let dv_sf_b = cur.dvel_b
            + 0.5 * cur.dtheta_b.cross(&cur.dvel_b)
            + (pdth.cross(&cur.dvel_b) + pdv.cross(&cur.dtheta_b)) / 12.0;
        let env0 = Environment::at(s.lat_rad, s.height_m, &s.v_n);
        let dv_n = |env: &Environment, v_mid: &Vector3<f64>| {
            let zeta = (env.omega_ie_n + env.omega_en_n) * dt;
            let dv_sf_n = (Matrix3::identity() - 0.5 * skew(&zeta)) * (c_nb * dv_sf_b);
            let dv_gcor = (env.g_n - (2.0 * env.omega_ie_n + env.omega_en_n).cross(v_mid)) * dt;
            dv_sf_n + dv_gcor
        };
        let v_mid0 = s.v_n + 0.5 * dv_n(&env0, &s.v_n);
        let h_mid = s.height_m - 0.5 * v_mid0.z * dt;
        let lat_mid = s.lat_rad + 0.5 * v_mid0.x * dt / (env0.rm + s.height_m);
        let env_mid = Environment::at(lat_mid, h_mid, &v_mid0);
        let v_new = s.v_n + dv_n(&env_mid, &v_mid0);
        let v_avg = 0.5 * (s.v_n + v_new);
        let h_new = s.height_m - v_avg.z * dt;
        let h_avg = 0.5 * (s.height_m + h_new);
        let lat_est = s.lat_rad + v_avg.x * dt / (env0.rm + h_avg);
        let (rm_mid, _) = wgs84::radii(0.5 * (s.lat_rad + lat_est));
        let lat_new = s.lat_rad + v_avg.x * dt / (rm_mid + h_avg);
        let lat_avg = 0.5 * (s.lat_rad + lat_new);
        let (_, rn_avg) = wgs84::radii(lat_avg);
        let lon_new = s.lon_rad + v_avg.y * dt / ((rn_avg + h_avg) * lat_avg.cos());
        let rot_b = cur.dtheta_b + pdth.cross(&cur.dtheta_b) / 12.0;
        let env_att = Environment::at(lat_avg, h_avg, &v_avg);
        let zeta = (env_att.omega_ie_n + env_att.omega_en_n) * dt;
        let q_new = quat_exp(&-zeta) * s.q_nb * quat_exp(&rot_b);
        NavState {
            lat_rad: lat_new,
            lon_rad: wgs84::wrap_pi(lon_new),
            height_m: h_new,
            v_n: v_new,
            q_nb: UnitQuaternion::new_normalize(q_new.into_inner()),
        }
    }

    /// The optimised mechanisation (shared square roots, series for the small angle
    /// differences) reproduces the reference to rounding, from a slow car to a fast,
    /// tumbling vehicle with long intervals (where the series give way to libm).
    #[test]
    fn optimised_mechanisation_matches_the_reference() {
        let cases = [
            // (lat deg, h, v_n, rpy deg, dtheta, dvel, dt)
            (
                30.4,
                21.0,
                [12.0, -3.0, 0.1],
                [1.0, -2.0, 176.0],
                [1e-5, -2e-5, 3e-4],
                [0.01, 0.002, -0.049],
                0.005,
            ),
            (
                -45.0,
                1500.0,
                [-80.0, 150.0, -5.0],
                [20.0, 10.0, -60.0],
                [0.02, -0.05, 0.08],
                [0.5, -0.3, -0.2],
                0.01,
            ),
            (
                70.0,
                9000.0,
                [250.0, 10.0, 30.0],
                [-30.0, 45.0, 10.0],
                [0.3, 0.1, -0.2],
                [3.0, 1.0, -1.5],
                0.1,
            ),
            (
                0.0,
                -20.0,
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.0, 0.0, -0.098],
                0.01,
            ),
            (
                89.0,
                100.0,
                [5.0, 300.0, 0.0],
                [5.0, -5.0, 90.0],
                [1e-4, 1e-4, 1e-4],
                [0.05, 0.05, -0.1],
                0.02,
            ),
            // Just inside the series range of the latitude terms (|d| near 1e-6 rad).
            (
                -12.0,
                300.0,
                [280.0, -40.0, 3.0],
                [2.0, 1.0, 200.0],
                [2e-3, -1e-3, 4e-3],
                [0.9, 0.1, -0.2],
                0.02,
            ),
        ];
        for (lat, h, v, rpy, dth, dv, dt) in cases {
            let s = NavState {
                lat_rad: lat * DEG,
                lon_rad: 2.0,
                height_m: h,
                v_n: Vector3::from(v),
                q_nb: quat_from_euler(rpy[0] * DEG, rpy[1] * DEG, rpy[2] * DEG),
            };
            let cur = Increment {
                dtheta_b: Vector3::from(dth),
                dvel_b: Vector3::from(dv),
                dt_s: dt,
            };
            let prev = Increment {
                dtheta_b: 0.9 * cur.dtheta_b,
                dvel_b: 1.1 * cur.dvel_b,
                dt_s: dt,
            };
            for p in [None, Some(&prev)] {
                let a = mechanise(&s, p, &cur);
                let b = mechanise_reference(&s, p, &cur);
                let rel = |x: f64, y: f64, scale: f64| (x - y).abs() / scale;
                // Position changes are compared relative to the step, others to the values.
                let dlat = (b.lat_rad - s.lat_rad).abs().max(1e-300);
                assert!(
                    rel(a.lat_rad - s.lat_rad, b.lat_rad - s.lat_rad, dlat) < 1e-12,
                    "lat step"
                );
                assert!(rel(a.lat_rad, b.lat_rad, 1.0) < 1e-15, "lat");
                assert!(rel(a.lon_rad, b.lon_rad, 1.0) < 1e-15, "lon");
                assert!(
                    rel(a.height_m, b.height_m, b.height_m.abs().max(1.0)) < 1e-13,
                    "h"
                );
                let dv_n = (b.v_n - s.v_n).norm().max(1e-300);
                assert!(
                    (a.v_n - b.v_n).norm() / dv_n < 1e-12,
                    "v {} vs {}",
                    a.v_n,
                    b.v_n
                );
                assert!(a.q_nb.angle_to(&b.q_nb) < 1e-15, "q");
            }
        }
    }

    /// The cached latitude sine and cosine agree with libm along a drive north and after jumps.
    #[test]
    fn latitude_trig_cache_matches_libm() {
        let mut t = LatTrig::default();
        let mut lat = 0.6;
        for k in 0..20_000 {
            // 15 m/s north at 200 Hz, and a feedback jump now and then.
            lat += 1.2e-8 + if k % 997 == 0 { 3e-6 } else { 0.0 };
            let (s, c) = t.sin_cos(lat);
            let (s_ref, c_ref) = lat.sin_cos();
            assert!(
                (s - s_ref).abs() < 4e-16 && (c - c_ref).abs() < 4e-16,
                "{k}"
            );
        }
        let (s, c) = t.sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
    }

    /// A stationary error-free IMU at 45 deg latitude, levelled and pointing north-east,
    /// must stay put for an hour: Earth rate, gravity and the frame rotation terms agree.
    #[test]
    fn stationary_one_hour_at_45_deg_stays_put() {
        let lat = 45.0 * DEG;
        let h = 100.0;
        let q_nb = quat_from_euler(0.3 * DEG, -0.2 * DEG, 45.0 * DEG);
        let mut s = NavState {
            lat_rad: lat,
            lon_rad: 10.0 * DEG,
            height_m: h,
            v_n: Vector3::zeros(),
            q_nb,
        };
        let s0 = s;
        let dt = 0.01;
        let c_bn = q_nb.inverse();
        let omega_ib_b = c_bn * wgs84::omega_ie_n(lat);
        let f_b = c_bn * Vector3::new(0.0, 0.0, -wgs84::normal_gravity(lat, h));
        let inc = Increment {
            dtheta_b: omega_ib_b * dt,
            dvel_b: f_b * dt,
            dt_s: dt,
        };
        let mut sd = Strapdown::new();
        for _ in 0..360_000 {
            sd.step(&mut s, &inc);
        }
        let d = wgs84::ned_offset(
            s0.lat_rad,
            s0.lon_rad,
            s0.height_m,
            s.lat_rad,
            s.lon_rad,
            s.height_m,
        );
        assert!(d.xy().norm() < 1.0, "horizontal drift {} m", d.xy().norm());
        assert!(d.z.abs() < 1.0, "vertical drift {} m", d.z);
        assert!(s.v_n.norm() < 1e-3, "velocity {}", s.v_n);
        assert!(s.q_nb.angle_to(&q_nb) < 1e-6);
    }
}
