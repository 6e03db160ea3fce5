//! Non-holonomic constraint for ground vehicles: a wheeled vehicle does not slide sideways or
//! leave the road, so its velocity in the vehicle frame has (nearly) zero lateral and vertical
//! components. Applied while moving; a stationary vehicle gets zero-velocity updates instead.

use crate::aiding::{gate_and_apply, AidingStatus};
use crate::eskf::Eskf;
use crate::layout::{ATT, VEL};
use nalgebra::{Matrix2x3, SMatrix, SVector, UnitQuaternion, Vector2};
use navfuse_core::rotation::skew;

/// Residual and Jacobian of the vehicle-frame lateral and vertical velocity.
///
/// `v_b = c_bn v_n`; with `c_nb_est = (I - [phi x]) c_nb_true` the estimate is
/// `c_bn (v + dv) - c_bn [v x] phi` to first order.
pub fn update<const N: usize>(
    f: &mut Eskf<N>,
    q_vb: &UnitQuaternion<f64>,
    lateral_std: f64,
    vertical_std: f64,
    gate: f64,
) -> AidingStatus<2> {
    let c_vn = (q_vb * f.nav.q_nb.inverse())
        .to_rotation_matrix()
        .into_inner();
    let v_v = c_vn * f.nav.v_n;
    let rows = c_vn.fixed_rows::<2>(1).into_owned();
    let h_att: Matrix2x3<f64> = -rows * skew(&f.nav.v_n);
    let mut h = SMatrix::<f64, 2, N>::zeros();
    h.fixed_view_mut::<2, 3>(0, VEL.start).copy_from(&rows);
    h.fixed_view_mut::<2, 3>(0, ATT.start).copy_from(&h_att);
    let r = SMatrix::<f64, 2, 2>::from_diagonal(&Vector2::new(
        lateral_std * lateral_std,
        vertical_std * vertical_std,
    ));
    gate_and_apply(f, SVector::<f64, 2>::new(v_v.y, v_v.z), &h, &r, gate)
}
