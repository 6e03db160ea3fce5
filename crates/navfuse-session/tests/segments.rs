//! The session's segments and smoothing on a vehicle at rest whose clock restarts (an
//! autopilot reboot), and its IMU edge against a rotated sensor.

use nalgebra::{UnitQuaternion, Vector3};
use navfuse_core::{wgs84, GnssHeading, GnssSample, ImuEdge, ImuSample, NavState, Sample, VelAxes};
use navfuse_filter::{
    AlignMethod, AlignParams, Drift, ImuNoise, Initial, NavigatorParams, OutputRate, SolutionRow,
};
use navfuse_session::{Session, SessionParams};

const LAT: f64 = 0.5;
const DT: f64 = 0.01;

fn params(smooth: Option<f64>, q_bs: Option<UnitQuaternion<f64>>) -> SessionParams {
    let gm = |std: f64| Drift::GaussMarkov { std, tau_s: 300.0 };
    let nav = NavigatorParams::with_imu(ImuNoise {
        gyro_arw: 1e-4,
        accel_vrw: 1e-3,
        gyro_bias: gm(1e-5),
        accel_bias: gm(1e-3),
        gyro_bias_initial_std: None,
        accel_bias_initial_std: None,
        gyro_scale: None,
        accel_scale: None,
    });
    let initial = Initial {
        nav: NavState {
            lat_rad: LAT,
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
    };
    SessionParams {
        nav,
        align: AlignParams::default(),
        initial: Some(initial),
        rate: OutputRate::Hz(1.0),
        edge: ImuEdge {
            calibration: None,
            q_bs,
        },
        smooth_grid_s: smooth,
    }
}

/// At rest, level, facing north, over `[t0, t1]` on the sender's clock: IMU samples (in the
/// sensor frame `q_bs` maps to the body) and a fix every second.
fn at_rest(t0: f64, t1: f64, q_bs: UnitQuaternion<f64>) -> Vec<Sample> {
    let w = q_bs.inverse() * wgs84::omega_ie_n(LAT);
    let f = q_bs.inverse() * Vector3::new(0.0, 0.0, -wgs84::normal_gravity(LAT, 0.0));
    let mut v = Vec::new();
    let (k0, k1) = ((t0 / DT).round() as i64, (t1 / DT).round() as i64);
    for k in k0..=k1 {
        let t = k as f64 * DT;
        if k % 100 == 0 {
            v.push(Sample::Gnss(GnssSample {
                t_s: t,
                lat_rad: LAT,
                lon_rad: 0.0,
                height_m: 0.0,
                pos_std_m: Some(Vector3::new(1.0, 1.0, 2.0)),
                vel_n_mps: Some(Vector3::zeros()),
                vel_std_mps: Some(Vector3::repeat(0.05)),
                vel_axes: VelAxes::Ned,
                fix: Default::default(),
                // A dual-antenna heading (north): the second segment aligns at rest.
                heading: Some(GnssHeading::baseline(0.0, Some(0.005))),
            }));
        }
        v.push(Sample::Imu(ImuSample::from_rates(t, DT, w, f)));
    }
    v
}

fn run(p: SessionParams, samples: Vec<Sample>) -> (Vec<SolutionRow>, Vec<usize>, Session<15>) {
    let mut s = Session::<15>::new(p).expect("15 states");
    let mut rows = Vec::new();
    // Rows out after each sample: shows when they leave the session.
    let mut out_after = Vec::new();
    for x in samples {
        s.push(x, &mut |r| rows.push(*r));
        out_after.push(rows.len());
    }
    (rows, out_after, s)
}

#[test]
fn a_clock_restart_closes_the_segment_and_the_next_aligns_again() {
    let q = UnitQuaternion::identity();
    let mut samples = at_rest(0.0, 40.0, q);
    samples.extend(at_rest(0.5, 60.0, q));
    let (mut rows, _, s) = run(params(None, None), samples);
    assert_eq!(s.closed().len(), 1, "one segment closed at the restart");
    let segs = s.finish(&mut |r| rows.push(*r));
    assert_eq!(segs.len(), 2);
    assert_eq!((segs[0].t_first, segs[0].t_last), (0.0, 40.0));
    assert_eq!(segs[1].t_first, 0.5);
    assert!((segs[1].t_last - 60.0).abs() < 1e-9);
    // The first segment starts from the given state; the second aligns itself at rest.
    assert_eq!(
        segs[0].alignment.map(|a| a.method),
        Some(AlignMethod::Given)
    );
    let second = segs[1].alignment.expect("the second segment aligned");
    assert_ne!(second.method, AlignMethod::Given);
    // Rows: the first clock's, then the second's, each in time order; none NaN.
    let back = rows
        .windows(2)
        .position(|w| w[1].t_s < w[0].t_s - 10.0)
        .expect("the rows restart their time");
    assert!(rows[..=back].windows(2).all(|w| w[1].t_s >= w[0].t_s));
    assert!(rows[back + 1..].windows(2).all(|w| w[1].t_s >= w[0].t_s));
    assert!(rows[back].t_s >= 39.0 && rows[back + 1].t_s < 61.0);
    for r in &rows {
        let d_m = (r.nav.lat_rad - LAT) * 6.37e6;
        assert!(d_m.is_finite() && d_m.abs() < 1.0, "{} s: {d_m} m", r.t_s);
    }
}

#[test]
fn smoothing_holds_each_segments_rows_until_it_closes() {
    let q = UnitQuaternion::identity();
    let first = at_rest(0.0, 30.0, q);
    let n_first = first.len();
    let mut samples = first;
    samples.extend(at_rest(0.5, 30.0, q));
    let (rows_plain, _, plain) = run(params(None, None), samples.clone());
    let (mut rows, out_after, s) = run(params(Some(1.0), None), samples);
    // Nothing leaves the session before the restart; the first segment's rows leave at it.
    assert_eq!(
        out_after[n_first - 1],
        0,
        "rows left before their segment closed"
    );
    let at_restart = out_after[n_first];
    assert!(at_restart >= 30, "{at_restart} rows at the restart");
    assert_eq!(*out_after.last().expect("samples"), at_restart);
    let _ = s.finish(&mut |r| rows.push(*r));
    let mut rows_plain = rows_plain;
    let _ = plain.finish(&mut |r| rows_plain.push(*r));
    assert_eq!(rows.len(), rows_plain.len(), "smoothing keeps every row");
}

#[test]
fn the_imu_edge_turns_a_rotated_sensor_into_the_body() {
    // The sensor is mounted turned 90 deg in yaw and upside down; told so, the session
    // navigates as with a body-aligned sensor.
    let q_bs =
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.5 * std::f64::consts::PI);
    let ident = UnitQuaternion::identity();
    let (aligned, _, a) = run(params(None, None), at_rest(0.0, 30.0, ident));
    let (mounted, _, m) = run(params(None, Some(q_bs)), at_rest(0.0, 30.0, q_bs));
    let (unmounted, _, u) = run(params(None, None), at_rest(0.0, 30.0, q_bs));
    let (_, _, _) = (
        a.finish(&mut |_| {}),
        m.finish(&mut |_| {}),
        u.finish(&mut |_| {}),
    );
    assert_eq!(aligned.len(), mounted.len());
    let turn = |x: &SolutionRow, y: &SolutionRow| x.nav.q_nb.angle_to(&y.nav.q_nb);
    for (x, y) in aligned.iter().zip(&mounted) {
        assert!((x.nav.lat_rad - y.nav.lat_rad).abs() * 6.37e6 < 1e-6);
        assert!((x.nav.height_m - y.nav.height_m).abs() < 1e-6);
        assert!(turn(x, y) < 1e-9, "{} s: {} rad", x.t_s, turn(x, y));
    }
    // Without its mounting the same sensor's solution turns away from the body's.
    let worst = aligned
        .iter()
        .zip(&unmounted)
        .map(|(x, y)| turn(x, y))
        .fold(0.0, f64::max);
    assert!(
        worst > 1.0_f64.to_radians(),
        "an upside-down sensor without its mounting gave the body's attitude ({worst} rad)"
    );
}
