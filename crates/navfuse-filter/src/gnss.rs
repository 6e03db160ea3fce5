//! GNSS position and velocity aiding, with the antenna lever arm.
//!
//! Like every aiding module it builds residual, Jacobian and noise, forms the innovation,
//! gates it and fills one [`AidingStatus`].

use crate::aiding::{gate_and_apply, AidingStatus};
use crate::eskf::Eskf;
use crate::layout::{self, has_cal, ATT, BG, POS, VEL};
use crate::params::GnssParams;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use navfuse_core::rotation::skew;
use navfuse_core::strapdown::Environment;
use navfuse_core::GnssSample;

/// Position update: residual is the predicted antenna position minus the fix, in NED metres.
///
/// The lever arm is the filter's calibration value (estimated when the calibration block is
/// on). With a time offset `td` (the fix is `td` older than the filter's epoch) the predicted
/// antenna position is moved back along the trajectory, `r - v td + a td^2 / 2`, so the
/// residual's sensitivity to `td` is `v - a td`.
pub fn update_position<const N: usize>(
    f: &mut Eskf<N>,
    g: &GnssSample,
    p: &GnssParams,
    gate: f64,
) -> AidingStatus<3> {
    let env = Environment::at(f.nav.lat_rad, f.nav.height_m, &f.nav.v_n);
    let c_nb = f.nav.c_nb();
    let lever_n = c_nb * f.cal.lever_arm_b;
    let h = f.nav.height_m;
    let td = f.cal.time_offset_s;
    let a_n = f.accel_n();
    let y = Vector3::new(
        (f.nav.lat_rad - g.lat_rad) * (env.rm + h),
        navfuse_core::wgs84::wrap_pi(f.nav.lon_rad - g.lon_rad)
            * (env.rn + h)
            * f.nav.lat_rad.cos(),
        g.height_m - h,
    ) + lever_n
        - f.nav.v_n * td
        + a_n * (0.5 * td * td);
    let mut hm = SMatrix::<f64, 3, N>::zeros();
    hm.fixed_view_mut::<3, 3>(0, POS.start)
        .copy_from(&Matrix3::identity());
    hm.fixed_view_mut::<3, 3>(0, ATT.start)
        .copy_from(&skew(&lever_n));
    if has_cal(N) {
        // Both calibration errors are truth minus estimate.
        hm.fixed_view_mut::<3, 3>(0, layout::lever_arm(N).start)
            .copy_from(&(-c_nb));
        hm.fixed_view_mut::<3, 1>(0, layout::time_offset(N))
            .copy_from(&(f.nav.v_n - a_n * td));
    }
    let std = g.pos_std_m.unwrap_or(p.pos_std_m);
    let mut r = Matrix3::from_diagonal(&std.component_mul(&std));
    if !p.use_height {
        // Another source is the height reference: a vertical std of 10 km leaves the height
        // to it (the gate then allows a little more horizontally, as for 2 degrees of freedom
        // taken as 3).
        r[(2, 2)] = 1e8;
    }
    gate_and_apply(f, SVector::from(y), &hm, &r, gate)
}

/// Velocity update with the lever-arm rotation term `c_nb (omega_ib_b x l) - omega_in_n x (c_nb l)`.
/// Returns `None` when the epoch carries no velocity.
pub fn update_velocity<const N: usize>(
    f: &mut Eskf<N>,
    g: &GnssSample,
    p: &GnssParams,
    gate: f64,
) -> Option<AidingStatus<3>> {
    let v_gnss = g.vel_n_mps?;
    let env = Environment::at(f.nav.lat_rad, f.nav.height_m, &f.nav.v_n);
    let c_nb = f.nav.c_nb();
    let l = f.cal.lever_arm_b;
    let omega_in_n = env.omega_ie_n + env.omega_en_n;
    let lever_n = c_nb * l;
    let rot_b = c_nb * f.omega_ib_b.cross(&l);
    let a_n = f.accel_n();
    let v_ant = f.nav.v_n + rot_b - omega_in_n.cross(&lever_n) - a_n * f.cal.time_offset_s;
    let y = v_ant - v_gnss;
    let mut hm = SMatrix::<f64, 3, N>::zeros();
    hm.fixed_view_mut::<3, 3>(0, VEL.start)
        .copy_from(&Matrix3::identity());
    hm.fixed_view_mut::<3, 3>(0, ATT.start)
        .copy_from(&(skew(&rot_b) - skew(&omega_in_n) * skew(&lever_n)));
    hm.fixed_view_mut::<3, 3>(0, BG.start)
        .copy_from(&(-c_nb * skew(&l)));
    if has_cal(N) {
        hm.fixed_view_mut::<3, 3>(0, layout::lever_arm(N).start)
            .copy_from(&(skew(&omega_in_n) * c_nb - c_nb * skew(&f.omega_ib_b)));
        hm.fixed_view_mut::<3, 1>(0, layout::time_offset(N))
            .copy_from(&a_n);
    }
    let std = g.vel_std_mps.unwrap_or(p.vel_std_mps);
    let r = Matrix3::from_diagonal(&std.component_mul(&std));
    Some(gate_and_apply(f, SVector::from(y), &hm, &r, gate))
}

/// Horizontal speed over ground and its std (m/s): from the epoch's velocity when it has one,
/// else from the displacement since `prev` (its std from both fixes' position std, so a noisy
/// receiver gives an honest, large std rather than a false motion).
pub fn ground_speed(
    prev: Option<&GnssSample>,
    g: &GnssSample,
    p: &GnssParams,
) -> Option<(f64, f64)> {
    if let Some(v) = g.vel_n_mps {
        let s = g.vel_std_mps.unwrap_or(p.vel_std_mps);
        return Some((v.x.hypot(v.y), s.x.hypot(s.y) / std::f64::consts::SQRT_2));
    }
    let prev = prev?;
    let dt = g.t_s - prev.t_s;
    if !(dt > 0.0 && dt < 5.0) {
        return None;
    }
    let d = navfuse_core::wgs84::ned_offset(
        prev.lat_rad,
        prev.lon_rad,
        prev.height_m,
        g.lat_rad,
        g.lon_rad,
        g.height_m,
    );
    let s0 = prev.pos_std_m.unwrap_or(p.pos_std_m);
    let s1 = g.pos_std_m.unwrap_or(p.pos_std_m);
    let var = (s0.x * s0.x + s0.y * s0.y + s1.x * s1.x + s1.y * s1.y) / 2.0;
    Some((d.x.hypot(d.y) / dt, var.sqrt() / dt))
}
