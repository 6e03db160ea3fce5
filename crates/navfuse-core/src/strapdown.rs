//! Strapdown mechanisation in the local-level NED frame with geodetic position.
//!
//! Pure functions of (state, previous increment, current increment). The velocity update
//! uses the two-sample sculling and rotation compensation of Savage (1998) with Coriolis and
//! gravity evaluated at the extrapolated mid-interval state; the attitude update uses the
//! two-sample coning correction and rotates the navigation frame by Earth plus transport rate.
//! Attitude lives in one representation only: the unit quaternion `q_nb`.

use crate::rotation::{quat_exp, skew};
use crate::wgs84;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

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
    pub fn is_finite(&self) -> bool {
        self.lat_rad.is_finite()
            && self.lon_rad.is_finite()
            && self.height_m.is_finite()
            && self.v_n.iter().all(|x| x.is_finite())
            && self.q_nb.coords.iter().all(|x| x.is_finite())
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
}

impl Environment {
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
        }
    }
}

/// Advance `s` over one IMU interval. `prev` is the previous interval's increment (for the
/// two-sample coning/sculling terms); pass `None` for the first sample after a (re)start.
pub fn mechanise(s: &NavState, prev: Option<&Increment>, cur: &Increment) -> NavState {
    let dt = cur.dt_s;
    let zero = Vector3::zeros();
    let (pdth, pdv) = prev.map_or((zero, zero), |p| (p.dtheta_b, p.dvel_b));
    let c_nb = s.c_nb();

    // Specific-force increment in the body frame at the start of the interval:
    // rotation compensation + two-sample sculling.
    let dv_sf_b = cur.dvel_b
        + 0.5 * cur.dtheta_b.cross(&cur.dvel_b)
        + (pdth.cross(&cur.dvel_b) + pdv.cross(&cur.dtheta_b)) / 12.0;

    // First pass at the start-of-interval environment gives a mid-interval velocity estimate.
    let env0 = Environment::at(s.lat_rad, s.height_m, &s.v_n);
    let dv_n = |env: &Environment, v_mid: &Vector3<f64>| {
        let zeta = (env.omega_ie_n + env.omega_en_n) * dt;
        let dv_sf_n = (Matrix3::identity() - 0.5 * skew(&zeta)) * (c_nb * dv_sf_b);
        let dv_gcor = (env.g_n - (2.0 * env.omega_ie_n + env.omega_en_n).cross(v_mid)) * dt;
        dv_sf_n + dv_gcor
    };
    let v_mid0 = s.v_n + 0.5 * dv_n(&env0, &s.v_n);
    // Extrapolated mid-interval position.
    let h_mid = s.height_m - 0.5 * v_mid0.z * dt;
    let lat_mid = s.lat_rad + 0.5 * v_mid0.x * dt / (env0.rm + s.height_m);
    let env_mid = Environment::at(lat_mid, h_mid, &v_mid0);
    let v_new = s.v_n + dv_n(&env_mid, &v_mid0);

    // Position: trapezoidal velocity, radii at the mid-interval latitude and height.
    let v_avg = 0.5 * (s.v_n + v_new);
    let h_new = s.height_m - v_avg.z * dt;
    let h_avg = 0.5 * (s.height_m + h_new);
    let lat_est = s.lat_rad + v_avg.x * dt / (env0.rm + h_avg);
    let (rm_mid, _) = wgs84::radii(0.5 * (s.lat_rad + lat_est));
    let lat_new = s.lat_rad + v_avg.x * dt / (rm_mid + h_avg);
    let lat_avg = 0.5 * (s.lat_rad + lat_new);
    let (_, rn_avg) = wgs84::radii(lat_avg);
    let lon_new = s.lon_rad + v_avg.y * dt / ((rn_avg + h_avg) * lat_avg.cos());

    // Attitude: body rotation with coning correction, navigation-frame rotation at mid-interval.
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::quat_from_euler;
    use crate::units::DEG;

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
