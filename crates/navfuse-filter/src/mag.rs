//! Magnetometer heading aiding: the horizontal direction of the measured field, resolved with
//! the estimated attitude, must point to magnetic north (true north plus the declination).

use crate::aiding::{gate_and_apply, AidingStatus};
use crate::eskf::Eskf;
use crate::layout::{self, has_cal, ATT};
use nalgebra::{SMatrix, SVector, Vector3};
use navfuse_core::wgs84::wrap_pi;

/// Heading of magnetic north in the estimated navigation frame minus the declination (rad):
/// zero when the estimated yaw is right. `None` when the field is (nearly) vertical.
pub fn heading_residual(
    q_nb: &navfuse_core::UnitQuaternion<f64>,
    field_b: &Vector3<f64>,
    declination: f64,
) -> Option<f64> {
    let m_n = q_nb * field_b;
    let horiz = m_n.x.hypot(m_n.y);
    (horiz > 0.05 * m_n.norm()).then(|| wrap_pi(m_n.y.atan2(m_n.x) - declination))
}

/// Yaw from a body-frame field at a given roll and pitch (rad).
pub fn yaw_from_field(
    roll: f64,
    pitch: f64,
    field_b: &Vector3<f64>,
    declination: f64,
) -> Option<f64> {
    let q_level = navfuse_core::rotation::quat_from_euler(roll, pitch, 0.0);
    // With yaw 0 the residual is minus the true yaw.
    heading_residual(&q_level, field_b, declination).map(|r| wrap_pi(-r))
}

/// Heading update. With `c_nb_est = (I - [phi x]) c_nb_true` the field's horizontal direction
/// turns by `-phi_D`, so the residual observes `-phi_D`; with the calibration block it also
/// observes the heading-offset error (truth minus estimate) with a plus sign.
pub fn update_heading<const N: usize>(
    f: &mut Eskf<N>,
    field_b: &Vector3<f64>,
    declination: f64,
    std: f64,
    gate: f64,
) -> Option<AidingStatus<1>> {
    let y = heading_residual(&f.nav.q_nb, field_b, declination + f.cal.mag_heading_rad)?;
    let mut h = SMatrix::<f64, 1, N>::zeros();
    h[(0, ATT.start + 2)] = -1.0;
    if has_cal(N) {
        h[(0, layout::mag_heading(N))] = 1.0;
    }
    let r = SMatrix::<f64, 1, 1>::new(std * std);
    Some(gate_and_apply(f, SVector::<f64, 1>::new(y), &h, &r, gate))
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::rotation::quat_from_euler;
    use navfuse_core::units::DEG;

    #[test]
    fn yaw_from_field_recovers_heading() {
        // Field pointing north and down (inclination 60 deg), declination 3 deg east.
        let decl = 3.0 * DEG;
        let m_n = Vector3::new(decl.cos() * 0.5, decl.sin() * 0.5, 0.866);
        for yaw in [-170.0, -45.0, 0.0, 30.0, 120.0] {
            let q = quat_from_euler(4.0 * DEG, -7.0 * DEG, yaw * DEG);
            let m_b = q.inverse() * m_n;
            let est = yaw_from_field(4.0 * DEG, -7.0 * DEG, &m_b, decl).unwrap();
            assert!(
                (wrap_pi(est - yaw * DEG)).abs() < 1e-9,
                "{yaw}: {}",
                est / DEG
            );
            assert!(heading_residual(&q, &m_b, decl).unwrap().abs() < 1e-12);
        }
    }
}
