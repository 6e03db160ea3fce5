//! The smoother's pieces at the navigator level (issue 18, item 5): a discontinuity marked
//! from outside (a realignment) and a navigator replacing another both split the recording,
//! and nothing of a later piece reaches an earlier one.

use nalgebra::{UnitQuaternion, Vector3};
use navfuse_core::{wgs84, GnssSample, ImuSample, NavState, VelAxes};
use navfuse_filter::smoother::Smoothed;
use navfuse_filter::{Drift, ImuNoise, Initial, Navigator, NavigatorParams, OutputRate};

const LAT: f64 = 0.5;
const DT: f64 = 0.01;

fn params() -> NavigatorParams {
    let gm = |std: f64| Drift::GaussMarkov { std, tau_s: 300.0 };
    let mut p = NavigatorParams::with_imu(ImuNoise {
        gyro_arw: 1e-4,
        accel_vrw: 1e-3,
        gyro_bias: gm(1e-5),
        accel_bias: gm(1e-3),
        gyro_bias_initial_std: None,
        accel_bias_initial_std: None,
        gyro_scale: None,
        accel_scale: None,
    });
    p.zupt.enabled = false;
    p
}

/// At rest, level, facing north; 2 m off in north so the updates have work to do.
fn initial() -> Initial {
    Initial {
        nav: NavState {
            lat_rad: LAT + 2.0 / 6.4e6,
            lon_rad: 0.0,
            height_m: 0.0,
            v_n: Vector3::zeros(),
            q_nb: UnitQuaternion::identity(),
        },
        gyro_bias: Vector3::zeros(),
        accel_bias: Vector3::zeros(),
        gyro_scale: Vector3::zeros(),
        accel_scale: Vector3::zeros(),
        pos_std_m: Vector3::repeat(3.0),
        vel_std_mps: Vector3::repeat(0.1),
        att_std_rad: Vector3::repeat(0.01),
        gyro_bias_std: None,
        accel_bias_std: None,
        gyro_scale_std: None,
        accel_scale_std: None,
    }
}

/// Feed the stationary IMU (and a fix every second) over `[t0, t1]`.
fn feed(nav: &mut Navigator<15>, t0: f64, t1: f64) {
    let w = wgs84::omega_ie_n(LAT);
    let f = Vector3::new(0.0, 0.0, -wgs84::normal_gravity(LAT, 0.0));
    let (k0, k1) = ((t0 / DT).round() as i64, (t1 / DT).round() as i64);
    for k in k0..=k1 {
        let t = k as f64 * DT;
        if k % 100 == 0 {
            nav.push_gnss(GnssSample {
                t_s: t,
                lat_rad: LAT,
                lon_rad: 0.0,
                height_m: 0.0,
                pos_std_m: Some(Vector3::new(1.0, 1.0, 2.0)),
                vel_n_mps: None,
                vel_std_mps: None,
                vel_axes: VelAxes::Ned,
                fix: Default::default(),
                heading: None,
            });
        }
        nav.push_imu(ImuSample::from_rates(t, DT, w, f), &mut |_| {});
    }
}

fn navigator() -> Navigator<15> {
    let mut nav =
        Navigator::<15>::new(&initial(), &params(), OutputRate::Imu).expect("15-state model");
    nav.smooth(1.0);
    nav
}

fn piece_starts(sm: &[Smoothed<15>]) -> Vec<f64> {
    sm.iter()
        .filter(|s| s.starts_piece)
        .map(|s| (s.t_s * 1e3).round() / 1e3)
        .collect()
}

#[test]
fn a_marked_discontinuity_splits_the_backward_pass() {
    let mut nav = navigator();
    feed(&mut nav, 0.0, 5.0);
    nav.mark_discontinuity();
    feed(&mut nav, 5.01, 10.0);
    let sm = nav.smoothed();
    assert_eq!(piece_starts(&sm), vec![0.0, 5.0]);
    let k = sm
        .iter()
        .rposition(|s| s.starts_piece)
        .expect("a piece start");
    assert_eq!(sm[k - 1].dx.norm(), 0.0, "the earlier piece ends afresh");
    assert!(sm[0].dx.norm() > 0.0, "the earlier piece is smoothed");
    assert!(sm.windows(2).all(|w| w[0].t_s <= w[1].t_s));
}
