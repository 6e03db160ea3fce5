//! Dual-antenna GNSS heading aiding: the direction of the antenna baseline, resolved with the
//! estimated attitude, must point where the receiver says.
//!
//! A moving-base receiver measures the heading of the baseline between its two antennas (the
//! horizontal projection of the vector from the first to the second, from true north,
//! clockwise), moving or not, to a few tenths of a degree. The baseline's direction in the
//! body is configured (`[gnss.heading]`): with `u_b` that unit vector and
//! `u_n = c_nb u_b`, the predicted heading is `atan2(u_n.y, u_n.x)`. Logs of autopilots carry
//! the vehicle's heading instead (the mounting offset already removed): then `u_b` is the
//! body's forward axis ([`HeadingOf::Body`]).
//!
//! Like every aiding module: pure residual (predicted minus measured, wrapped to
//! (-pi, pi] so that 359 deg against 1 deg is a 2 deg residual), Jacobian, noise, one
//! gate-and-apply; an epoch the receiver flags invalid, or a baseline seen end-on, is a
//! rejected measurement, never an update.

use crate::aiding::{gate_and_apply, AidingStatus, Rejection};
use crate::eskf::Eskf;
use crate::layout::ATT;
use crate::params::HeadingParams;
use nalgebra::{RowVector3, SMatrix, SVector, UnitQuaternion, Vector3};
use navfuse_core::rotation::{quat_from_euler, skew};
use navfuse_core::wgs84::wrap_pi;
use navfuse_core::{GnssHeading, HeadingOf};

/// Below this horizontal share of the baseline (sine of its elevation from the vertical) its
/// heading means nothing: a baseline within about 6 deg of the vertical.
const MIN_HORIZONTAL: f64 = 0.1;

/// The body-frame direction the heading `h` is the heading of.
pub fn direction_b(h: &GnssHeading, p: &HeadingParams) -> Vector3<f64> {
    match h.of {
        HeadingOf::Baseline => p.baseline_b,
        HeadingOf::Body => Vector3::x(),
    }
}

/// Heading (rad) of the horizontal projection of `u_b` at attitude `q_nb`, with the
/// navigation-frame direction; `None` when the direction is (nearly) vertical.
pub fn heading_of(q_nb: &UnitQuaternion<f64>, u_b: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
    let u_n = q_nb * u_b.normalize();
    (u_n.x.hypot(u_n.y) > MIN_HORIZONTAL).then(|| (u_n.y.atan2(u_n.x), u_n))
}

/// Predicted minus measured heading, wrapped to (-pi, pi] (rad).
pub fn residual(q_nb: &UnitQuaternion<f64>, u_b: &Vector3<f64>, measured_rad: f64) -> Option<f64> {
    heading_of(q_nb, u_b).map(|(h, _)| wrap_pi(h - measured_rad))
}

/// The yaw (rad) that puts the heading of `u_b` at `measured_rad` with the given roll and
/// pitch. Turning the body about the navigation vertical turns every horizontal projection
/// by the same angle, so the yaw is exact at any tilt: the measured heading less the heading
/// of `u_b` at yaw zero.
pub fn yaw_from_heading(
    roll: f64,
    pitch: f64,
    u_b: &Vector3<f64>,
    measured_rad: f64,
) -> Option<f64> {
    let q_level = quat_from_euler(roll, pitch, 0.0);
    heading_of(&q_level, u_b).map(|(h0, _)| wrap_pi(measured_rad - h0))
}

/// Jacobian of the heading of `u_n` with respect to the attitude error. With
/// `c_nb_est = (I - [phi x]) c_nb_true`, `u_n_est = u_n + [u_n x] phi`, and
/// `d atan2(y, x) = (x dy - y dx) / (x^2 + y^2)`; for a level forward baseline this is
/// `-1` on the down axis, as for the magnetometer.
pub fn jacobian_att(u_n: &Vector3<f64>) -> RowVector3<f64> {
    let h2 = u_n.x * u_n.x + u_n.y * u_n.y;
    RowVector3::new(-u_n.y / h2, u_n.x / h2, 0.0) * skew(u_n)
}

/// Heading update at the current state. `gate` is the chi-square threshold at 1 dof
/// (infinite disables it). An epoch flagged invalid is [`Rejection::Excluded`], a
/// non-finite one or a vertical baseline [`Rejection::BadSample`].
pub fn update<const N: usize>(
    f: &mut Eskf<N>,
    h: &GnssHeading,
    p: &HeadingParams,
    gate: f64,
) -> AidingStatus<1> {
    let nan = SVector::<f64, 1>::new(f64::NAN);
    if !h.valid {
        return AidingStatus::rejected(Rejection::Excluded, nan);
    }
    if !h.is_finite() {
        return AidingStatus::rejected(Rejection::BadSample, nan);
    }
    let Some((pred, u_n)) = heading_of(&f.nav.q_nb, &direction_b(h, p)) else {
        return AidingStatus::rejected(Rejection::BadSample, nan);
    };
    let y = wrap_pi(pred - h.heading_rad);
    let mut hm = SMatrix::<f64, 1, N>::zeros();
    hm.fixed_view_mut::<1, 3>(0, ATT.start)
        .copy_from(&jacobian_att(&u_n));
    let std = h.std_rad.unwrap_or(p.std_rad);
    let r = SMatrix::<f64, 1, 1>::new(std * std);
    gate_and_apply(f, SVector::<f64, 1>::new(y), &hm, &r, gate)
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::units::DEG;

    fn baseline(yaw_deg: f64, elev_deg: f64) -> Vector3<f64> {
        let (a, e) = (yaw_deg * DEG, elev_deg * DEG);
        Vector3::new(a.cos() * e.cos(), a.sin() * e.cos(), -e.sin())
    }

    #[test]
    fn the_yaw_from_a_heading_puts_the_baseline_there_at_any_tilt() {
        for (roll, pitch) in [(0.0, 0.0), (12.0, -8.0), (-30.0, 25.0)] {
            for b in [0.0, 90.0, -135.0, 180.0] {
                let u_b = baseline(b, 10.0);
                for yaw in [-179.0, -60.0, 0.0, 45.0, 179.5] {
                    let q = quat_from_euler(roll * DEG, pitch * DEG, yaw * DEG);
                    let (meas, _) = heading_of(&q, &u_b).expect("horizontal");
                    let y =
                        yaw_from_heading(roll * DEG, pitch * DEG, &u_b, meas).expect("horizontal");
                    assert!(
                        wrap_pi(y - yaw * DEG).abs() < 1e-12,
                        "{roll} {pitch} {b} {yaw}"
                    );
                    assert!(residual(&q, &u_b, meas).expect("horizontal").abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn the_residual_wraps_across_north() {
        let q = quat_from_euler(0.0, 0.0, 179.0 * DEG);
        let y = residual(&q, &Vector3::x(), -179.0 * DEG).expect("horizontal");
        assert!((y - (-2.0 * DEG)).abs() < 1e-12, "{}", y / DEG);
        let q = quat_from_euler(0.0, 0.0, 1.0 * DEG);
        let y = residual(&q, &Vector3::x(), 359.0 * DEG).expect("horizontal");
        assert!((y - 2.0 * DEG).abs() < 1e-12, "{}", y / DEG);
    }

    /// The analytic Jacobian against a numerical one: perturb the true attitude by phi and
    /// watch the predicted heading move.
    #[test]
    fn the_jacobian_matches_finite_differences() {
        let q_true = quat_from_euler(15.0 * DEG, -20.0 * DEG, 70.0 * DEG);
        for u_b in [Vector3::x(), baseline(90.0, 0.0), baseline(-40.0, 25.0)] {
            let (_, u_n) = heading_of(&q_true, &u_b).expect("horizontal");
            let jac = jacobian_att(&u_n);
            for k in 0..3 {
                let mut phi = Vector3::zeros();
                phi[k] = 1e-6;
                // c_nb_est = (I - [phi x]) c_nb_true = exp(-phi) c_nb_true to first order.
                let q_est = UnitQuaternion::from_scaled_axis(-phi) * q_true;
                let num = (heading_of(&q_est, &u_b).expect("horizontal").0
                    - heading_of(&q_true, &u_b).expect("horizontal").0)
                    / 1e-6;
                assert!(
                    (num - jac[k]).abs() < 1e-5,
                    "{u_b:?} axis {k}: {num} vs {}",
                    jac[k]
                );
            }
        }
        // A level forward baseline: -1 on the down axis, as the magnetometer's.
        let j = jacobian_att(&Vector3::new(0.6, 0.8, 0.0));
        assert!((j - RowVector3::new(0.0, 0.0, -1.0)).norm() < 1e-12, "{j}");
    }

    #[test]
    fn a_vertical_baseline_has_no_heading() {
        let q = quat_from_euler(0.0, 0.0, 0.3);
        assert!(heading_of(&q, &Vector3::z()).is_none());
        assert!(yaw_from_heading(0.0, 0.0, &Vector3::new(0.01, 0.0, 1.0), 0.2).is_none());
    }
}
