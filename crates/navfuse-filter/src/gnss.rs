//! GNSS position and velocity aiding, with the antenna lever arm.
//!
//! Like every aiding module it builds residual, Jacobian and noise, forms the innovation,
//! gates it and fills one [`AidingStatus`]. A velocity update uses the axes the epoch measures
//! and no other ([`VelAxes`]): speed and course over ground make a 2-row update of north and
//! east, gated and counted with 2 degrees of freedom.

use crate::aiding::{gate_and_apply, AidingStatus, InnovationRecord, Rejection, Source};
use crate::eskf::Eskf;
use crate::layout::{self, has_cal, ATT, BG, POS, VEL};
use crate::params::GnssParams;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use navfuse_core::rotation::skew;
use navfuse_core::strapdown::Environment;
use navfuse_core::{GnssSample, VelAxes};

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

/// The record of a velocity update: 3 rows for a full NED velocity, 2 (north, east) for a
/// horizontal-only one.
#[derive(Clone, Copy, Debug)]
pub enum VelocityStatus {
    Ned(AidingStatus<3>),
    Horizontal(AidingStatus<2>),
}

impl VelocityStatus {
    /// Degrees of freedom of the update (its row count).
    pub fn dof(&self) -> usize {
        match self {
            VelocityStatus::Ned(_) => 3,
            VelocityStatus::Horizontal(_) => 2,
        }
    }

    pub fn rejected(&self) -> Option<Rejection> {
        match self {
            VelocityStatus::Ned(s) => s.rejected,
            VelocityStatus::Horizontal(s) => s.rejected,
        }
    }

    pub fn accepted(&self) -> bool {
        self.rejected().is_none()
    }

    /// NIS over the gate threshold of the update's degrees of freedom.
    pub fn test_ratio(&self) -> f64 {
        match self {
            VelocityStatus::Ned(s) => s.test_ratio,
            VelocityStatus::Horizontal(s) => s.test_ratio,
        }
    }

    pub fn nis(&self) -> f64 {
        match self {
            VelocityStatus::Ned(s) => s.nis,
            VelocityStatus::Horizontal(s) => s.nis,
        }
    }

    pub fn log_likelihood(&self) -> f64 {
        match self {
            VelocityStatus::Ned(s) => s.log_likelihood(),
            VelocityStatus::Horizontal(s) => s.log_likelihood(),
        }
    }

    /// The innovation log's record (its `dof` the update's row count).
    pub fn record(&self, t_s: f64) -> InnovationRecord {
        match self {
            VelocityStatus::Ned(s) => InnovationRecord::new(t_s, Source::GnssVel, s),
            VelocityStatus::Horizontal(s) => InnovationRecord::new(t_s, Source::GnssVel, s),
        }
    }
}

/// Velocity update with the lever-arm rotation term `c_nb (omega_ib_b x l) - omega_in_n x (c_nb l)`,
/// over the axes the epoch measures. `gate(dof)` is the chi-square threshold for `dof` degrees
/// of freedom (infinite disables the gate). Returns `None` when the epoch carries no velocity.
pub fn update_velocity<const N: usize>(
    f: &mut Eskf<N>,
    g: &GnssSample,
    p: &GnssParams,
    gate: impl Fn(usize) -> f64,
) -> Option<VelocityStatus> {
    let (y, hm, r) = velocity_rows(f, g, p)?;
    Some(match g.vel_axes {
        VelAxes::Ned => VelocityStatus::Ned(gate_and_apply(f, y, &hm, &r, gate(3))),
        VelAxes::Horizontal => {
            let (y, hm, r) = select_rows([0, 1], &y, &hm, &r);
            VelocityStatus::Horizontal(gate_and_apply(f, y, &hm, &r, gate(2)))
        }
    })
}

/// Residual (predicted antenna velocity minus the measured one), Jacobian and noise of all
/// three NED axes; the caller keeps the rows the epoch measures.
fn velocity_rows<const N: usize>(
    f: &Eskf<N>,
    g: &GnssSample,
    p: &GnssParams,
) -> Option<(Vector3<f64>, SMatrix<f64, 3, N>, Matrix3<f64>)> {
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
    Some((y, hm, r))
}

/// The measurement rows `rows` of a 3-row residual, Jacobian and noise.
fn select_rows<const N: usize, const M: usize>(
    rows: [usize; M],
    y: &Vector3<f64>,
    hm: &SMatrix<f64, 3, N>,
    r: &Matrix3<f64>,
) -> (SVector<f64, M>, SMatrix<f64, M, N>, SMatrix<f64, M, M>) {
    (
        SVector::from_fn(|i, _| y[rows[i]]),
        SMatrix::from_fn(|i, j| hm[(rows[i], j)]),
        SMatrix::from_fn(|i, j| r[(rows[i], rows[j])]),
    )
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chi2::chi2_quantile;
    use crate::params::{Drift, ImuNoise, Initial};
    use navfuse_core::{rotation, GnssFix, NavState};

    /// A 15-state filter at a climb (down velocity -1.2 m/s), with a diagonal covariance: no
    /// correlation through which an update of north and east could move the vertical.
    fn climbing_filter() -> Eskf<15> {
        let gm = |std: f64| Drift::GaussMarkov { std, tau_s: 3600.0 };
        let imu = ImuNoise {
            gyro_arw: 1e-4,
            accel_vrw: 1e-3,
            gyro_bias: gm(1e-5),
            accel_bias: gm(1e-3),
            gyro_bias_initial_std: None,
            accel_bias_initial_std: None,
            gyro_scale: None,
            accel_scale: None,
        };
        let init = Initial {
            nav: NavState {
                lat_rad: 0.65,
                lon_rad: -2.1,
                height_m: 30.0,
                v_n: Vector3::new(10.0, 2.0, -1.2),
                q_nb: rotation::quat_from_euler(0.0, 0.07, 0.2),
            },
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
            gyro_scale: Vector3::zeros(),
            accel_scale: Vector3::zeros(),
            pos_std_m: Vector3::repeat(1.0),
            vel_std_mps: Vector3::repeat(0.05),
            att_std_rad: Vector3::repeat(0.01),
            gyro_bias_std: None,
            accel_bias_std: None,
            gyro_scale_std: None,
            accel_scale_std: None,
        };
        Eskf::<15>::new(&init, &imu, 0.0).expect("filter")
    }

    /// Speed and course over ground of the climbing car, 3 cm/s off in north and east.
    fn ground_velocity(axes: VelAxes) -> GnssSample {
        GnssSample {
            t_s: 0.0,
            lat_rad: 0.65,
            lon_rad: -2.1,
            height_m: 30.0,
            pos_std_m: None,
            vel_n_mps: Some(Vector3::new(10.03, 2.03, 0.0)),
            vel_std_mps: None,
            vel_axes: axes,
            fix: GnssFix::default(),
            heading: None,
        }
    }

    /// Issue 25, item 11: a horizontal-only velocity is a 2-dof update of north and east. It
    /// leaves the vertical velocity and its variance alone and is gated at 2 dof; read as a
    /// 3-D velocity with a down component of 0 (what the NMEA decoder used to send), the same
    /// epoch pulls the climb towards 0 or, at a 5 cm/s std, fails the gate altogether.
    #[test]
    fn issue_25_a_horizontal_velocity_updates_north_and_east_only() {
        let p = GnssParams {
            vel_std_mps: Vector3::repeat(0.05),
            ..GnssParams::default()
        };
        let gate = |dof: usize| chi2_quantile(p.gate_probability, dof);
        let mut f = climbing_filter();
        let (vd, var_vd) = (f.nav.v_n.z, f.p[(VEL.start + 2, VEL.start + 2)]);
        let asked = std::cell::Cell::new(0);
        let st = update_velocity(&mut f, &ground_velocity(VelAxes::Horizontal), &p, |dof| {
            asked.set(dof);
            gate(dof)
        })
        .expect("velocity");
        assert!(matches!(st, VelocityStatus::Horizontal(_)));
        assert_eq!((st.dof(), asked.get()), (2, 2));
        assert!(st.accepted(), "{st:?}");
        assert_eq!(st.record(1.0).dof, 2);
        assert_eq!(st.record(1.0).source, Source::GnssVel);
        assert!((st.test_ratio() - st.nis() / gate(2)).abs() < 1e-12);
        // North and east moved towards the measurement, the vertical not at all.
        assert!(f.nav.v_n.x > 10.01 && f.nav.v_n.y > 2.01, "{:?}", f.nav.v_n);
        assert_eq!(f.nav.v_n.z, vd);
        assert_eq!(f.p[(VEL.start + 2, VEL.start + 2)], var_vd);
        assert!(f.p[(VEL.start, VEL.start)] < 0.05 * 0.05);

        // The same numbers as a 3-D velocity: down 0 against a 1.2 m/s climb.
        let mut f = climbing_filter();
        let st =
            update_velocity(&mut f, &ground_velocity(VelAxes::Ned), &p, gate).expect("velocity");
        assert_eq!(st.dof(), 3);
        assert_eq!(st.rejected(), Some(Rejection::Gate), "{st:?}");
        let mut f = climbing_filter();
        let st = update_velocity(&mut f, &ground_velocity(VelAxes::Ned), &p, |_| {
            f64::INFINITY
        })
        .expect("velocity");
        assert!(st.accepted());
        assert!(f.nav.v_n.z > vd + 0.3, "pulled towards 0: {}", f.nav.v_n.z);
    }

    /// A full velocity is still the 3-row update, with the down row.
    #[test]
    fn a_ned_velocity_updates_all_three_axes() {
        let p = GnssParams::default();
        let mut f = climbing_filter();
        let mut g = ground_velocity(VelAxes::Ned);
        g.vel_n_mps = Some(Vector3::new(10.03, 2.03, -1.17));
        g.vel_std_mps = Some(Vector3::repeat(0.05));
        let vd = f.nav.v_n.z;
        let st =
            update_velocity(&mut f, &g, &p, |dof| chi2_quantile(0.9999, dof)).expect("velocity");
        assert!(matches!(st, VelocityStatus::Ned(_)) && st.accepted());
        assert_eq!(st.record(0.0).dof, 3);
        assert!(f.nav.v_n.z > vd + 0.01);
    }
}
