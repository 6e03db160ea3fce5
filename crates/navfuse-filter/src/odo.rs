//! Wheel-speed (odometer) aiding: the measured forward speed of the vehicle frame at the
//! odometer's reference point, with an optional scale-factor state.

use crate::aiding::{gate_and_apply, AidingStatus};
use crate::eskf::Eskf;
use crate::layout::{self, has_cal, ATT, VEL};
use nalgebra::{SMatrix, SVector, UnitQuaternion, Vector3};
use navfuse_core::rotation::skew;

/// Residual `(1 + k) u_x - z`, with `u = c_vb (c_bn v_n + omega_ib_b x l)` the vehicle-frame
/// velocity of the odometer point and `k` the scale error (measured = (1 + k) true).
///
/// Jacobians: velocity `(1 + k) c_vn[0]`, attitude `-(1 + k) c_vn[0] [v x]` (as in the
/// non-holonomic constraint), scale `-u_x` (the scale error is truth minus estimate). The
/// lever-arm term's dependence on the gyro bias is left out: it is the bias times an arm of
/// about a metre, far below the speed noise.
pub fn update_speed<const N: usize>(
    f: &mut Eskf<N>,
    q_vb: &UnitQuaternion<f64>,
    lever_arm_b: &Vector3<f64>,
    speed_mps: f64,
    std_mps: f64,
    gate: f64,
) -> AidingStatus<1> {
    let c_vb = q_vb.to_rotation_matrix().into_inner();
    let c_bn = f.nav.c_nb().transpose();
    let u = c_vb * (c_bn * f.nav.v_n + f.omega_ib_b.cross(lever_arm_b));
    let c_vn = c_vb * c_bn;
    let row = c_vn.row(0).into_owned();
    let k1 = 1.0 + f.cal.odo_scale;
    let mut h = SMatrix::<f64, 1, N>::zeros();
    h.fixed_view_mut::<1, 3>(0, VEL.start)
        .copy_from(&(row * k1));
    h.fixed_view_mut::<1, 3>(0, ATT.start)
        .copy_from(&(-row * skew(&f.nav.v_n) * k1));
    if has_cal(N) {
        h[(0, layout::odo_scale(N))] = -u.x;
    }
    let r = SMatrix::<f64, 1, 1>::new(std_mps * std_mps);
    gate_and_apply(
        f,
        SVector::<f64, 1>::new(k1 * u.x - speed_mps),
        &h,
        &r,
        gate,
    )
}
