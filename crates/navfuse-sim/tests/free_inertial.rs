//! The error-free IMU must reproduce its own truth through the navfuse-core mechanisation:
//! 600 s of free inertial navigation along a dynamic trajectory, no aiding.

use navfuse_core::strapdown::{Increment, Strapdown};
use navfuse_core::{wgs84, NavState};
use navfuse_sim::{simulate, Integration, Scenario, SimConfig, SimRun};

struct Errors {
    horiz_max_m: f64,
    horiz_end_m: f64,
    vert_max_m: f64,
    vel_max_mps: f64,
    att_max_rad: f64,
}

fn free_inertial(run: &SimRun) -> Errors {
    let mut s: NavState = run.initial_state().expect("truth");
    let mut sd = Strapdown::new();
    let mut e = Errors {
        horiz_max_m: 0.0,
        horiz_end_m: 0.0,
        vert_max_m: 0.0,
        vel_max_mps: 0.0,
        att_max_rad: 0.0,
    };
    let mut truth = run.truth.iter().skip(1).peekable();
    for imu in &run.imu {
        sd.step(
            &mut s,
            &Increment {
                dtheta_b: imu.dtheta_b,
                dvel_b: imu.dvel_b,
                dt_s: imu.dt_s,
            },
        );
        if let Some(t) = truth.next_if(|t| (t.t_s - imu.t_s).abs() < 1e-9) {
            let d = wgs84::ned_offset(
                t.lat_rad, t.lon_rad, t.height_m, s.lat_rad, s.lon_rad, s.height_m,
            );
            e.horiz_end_m = d.xy().norm();
            e.horiz_max_m = e.horiz_max_m.max(e.horiz_end_m);
            e.vert_max_m = e.vert_max_m.max(d.z.abs());
            e.vel_max_mps = e.vel_max_mps.max((s.v_n - t.v_n).norm());
            e.att_max_rad = e.att_max_rad.max(s.q_nb.angle_to(&t.q_nb()));
        }
    }
    assert!(truth.next().is_none(), "every truth row was compared");
    e
}

fn report(name: &str, e: &Errors) {
    eprintln!(
        "{name}: horizontal max {:.2e} m (end {:.2e} m), vertical max {:.2e} m, velocity max {:.2e} m/s, attitude max {:.2e} rad",
        e.horiz_max_m, e.horiz_end_m, e.vert_max_m, e.vel_max_mps, e.att_max_rad
    );
}

#[test]
fn car_600_s_free_inertial_stays_within_5_cm() {
    let run = simulate(&SimConfig::new(Scenario::car(600.0))).expect("valid config");
    assert_eq!(run.imu.len(), 60_000);
    let e = free_inertial(&run);
    report("car 600 s @ 100 Hz", &e);
    assert!(e.horiz_max_m < 0.05, "horizontal error {} m", e.horiz_max_m);
}

#[test]
fn drone_300_s_free_inertial_stays_within_5_cm() {
    let mut cfg = SimConfig::new(Scenario::drone(300.0));
    cfg.imu_rate_hz = 200.0;
    let run = simulate(&cfg).expect("valid config");
    let e = free_inertial(&run);
    report("drone 300 s @ 200 Hz", &e);
    assert!(e.horiz_max_m < 0.05, "horizontal error {} m", e.horiz_max_m);
}

/// The seeded scenarios are as exact: stops, creeping and braking (stop-and-go car) and
/// hovers with yawing on the spot (seeded drone) leave nothing the mechanisation would not
/// integrate back.
#[test]
fn seeded_scenarios_free_inertial_stay_within_5_cm() {
    for (name, sc, rate) in [
        ("stop-and-go 600 s", Scenario::stop_and_go(600.0, 83), 100.0),
        (
            "seeded drone 300 s",
            Scenario::drone_seeded(300.0, 83),
            200.0,
        ),
    ] {
        let mut cfg = SimConfig::new(sc);
        cfg.imu_rate_hz = rate;
        let e = free_inertial(&simulate(&cfg).expect("valid config"));
        report(name, &e);
        assert!(
            e.horiz_max_m < 0.05,
            "{name}: horizontal error {} m",
            e.horiz_max_m
        );
    }
}

/// What remains at 100 Hz is the mechanisation's own second-order algorithm error, not the
/// simulator's: it shrinks about fourfold when the IMU rate doubles.
#[test]
fn remaining_error_is_second_order_in_the_imu_interval() {
    let mut cfg = SimConfig::new(Scenario::car(600.0));
    let e100 = free_inertial(&simulate(&cfg).expect("valid config"));
    cfg.imu_rate_hz = 200.0;
    let e200 = free_inertial(&simulate(&cfg).expect("valid config"));
    let ratio = e100.horiz_max_m / e200.horiz_max_m;
    eprintln!("car 600 s: horizontal max 100 Hz / 200 Hz = {ratio:.2}");
    assert!((3.0..5.0).contains(&ratio), "ratio {ratio}");
}

/// The increments are converged: finer quadrature and ODE steps change them only by rounding.
#[test]
fn increments_are_converged() {
    let coarse = simulate(&SimConfig::new(Scenario::car(200.0))).expect("valid config");
    let mut cfg = SimConfig::new(Scenario::car(200.0));
    cfg.integration = Integration {
        sub_intervals: 4,
        max_ode_step_s: 1e-4,
    };
    let fine = simulate(&cfg).expect("valid config");
    for (a, b) in coarse.imu.iter().zip(&fine.imu) {
        assert!((a.dtheta_b - b.dtheta_b).norm() < 1e-15);
        assert!((a.dvel_b - b.dvel_b).norm() < 1e-13);
    }
    for (a, b) in coarse.truth.iter().zip(&fine.truth) {
        let d = wgs84::ned_offset(
            a.lat_rad, a.lon_rad, a.height_m, b.lat_rad, b.lon_rad, b.height_m,
        );
        assert!(d.norm() < 1e-7, "truth position {d}");
    }
}
