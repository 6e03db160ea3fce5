//! Rotation helpers on top of nalgebra: Euler ZYX, rotation vectors, skew matrices.
//!
//! Attitude is kept as a unit quaternion `q_nb` (body -> NED). DCMs are derived on demand.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Skew-symmetric (cross-product) matrix: `skew(a) * b == a.cross(&b)`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// `q_nb` from ZYX Euler angles (roll, pitch, yaw in rad).
#[inline]
pub fn quat_from_euler(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    // nalgebra builds Rz(yaw) * Ry(pitch) * Rx(roll), which is c_nb for ZYX angles.
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

/// ZYX Euler angles (roll, pitch, yaw in rad) of `q_nb`; yaw in (-pi, pi].
#[inline]
pub fn euler_from_quat(q_nb: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    q_nb.euler_angles()
}

/// Exponential map: rotation vector (rad) to quaternion. Exact for any angle.
#[inline]
pub fn quat_exp(rv: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*rv)
}

/// Logarithm map: quaternion to rotation vector (rad) with angle in [0, pi].
#[inline]
pub fn quat_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::DEG;
    use proptest::prelude::*;

    #[test]
    fn euler_known_answer() {
        // Yaw 90 deg: body forward points east.
        let q = quat_from_euler(0.0, 0.0, 90.0 * DEG);
        let v = q * Vector3::x();
        assert!((v - Vector3::y()).norm() < 1e-12);
        // Pitch up 90 deg: body forward points up (-down).
        let q = quat_from_euler(0.0, 90.0 * DEG, 0.0);
        assert!((q * Vector3::x() + Vector3::z()).norm() < 1e-12);
        // Roll right 90 deg: body right points down.
        let q = quat_from_euler(90.0 * DEG, 0.0, 0.0);
        assert!((q * Vector3::y() - Vector3::z()).norm() < 1e-12);
    }

    proptest! {
        #[test]
        fn euler_round_trip(r in -179.0f64..179.0, p in -89.0f64..89.0, y in -179.0f64..179.0) {
            let q = quat_from_euler(r * DEG, p * DEG, y * DEG);
            let (r2, p2, y2) = euler_from_quat(&q);
            prop_assert!((r2 - r * DEG).abs() < 1e-9);
            prop_assert!((p2 - p * DEG).abs() < 1e-9);
            prop_assert!((y2 - y * DEG).abs() < 1e-9);
        }

        #[test]
        fn exp_log_round_trip(x in -1.5f64..1.5, y in -1.5f64..1.5, z in -1.5f64..1.5) {
            let rv = Vector3::new(x, y, z);
            prop_assert!((quat_log(&quat_exp(&rv)) - rv).norm() < 1e-12);
        }

        #[test]
        fn skew_is_cross(a in proptest::array::uniform3(-10.0f64..10.0), b in proptest::array::uniform3(-10.0f64..10.0)) {
            let a = Vector3::from(a);
            let b = Vector3::from(b);
            prop_assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-12);
        }

        #[test]
        fn quat_and_dcm_agree(r in -3.0f64..3.0, p in -1.5f64..1.5, y in -3.0f64..3.0, v in proptest::array::uniform3(-5.0f64..5.0)) {
            let q = quat_from_euler(r, p, y);
            let c = q.to_rotation_matrix().into_inner();
            let v = Vector3::from(v);
            prop_assert!((q * v - c * v).norm() < 1e-12);
            // ZYX composition
            let c2 = quat_exp(&(Vector3::z() * y)) * quat_exp(&(Vector3::y() * p)) * quat_exp(&(Vector3::x() * r));
            prop_assert!(q.angle_to(&c2) < 1e-12);
        }
    }
}
