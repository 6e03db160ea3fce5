//! GNSS model: epochs, outages, lever arm, velocity and noise statistics.

use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_core::wgs84;
use navfuse_sim::{simulate, GnssConfig, Origin, Scenario, SimConfig, Trajectory};

#[test]
fn epochs_follow_the_rate_and_skip_outages() {
    let mut cfg = SimConfig::new(Scenario::car(100.0));
    cfg.gnss = Some(GnssConfig::new(5.0, Vector3::repeat(1.0)).with_outage(20.0, 30.0));
    let run = simulate(&cfg).expect("valid");
    assert_eq!(run.gnss.len(), 501 - 50);
    assert!(run.gnss.iter().all(|g| !(20.0..30.0).contains(&g.t_s)));
    assert!(run.gnss.iter().any(|g| g.t_s == 30.0));
    assert!(run.gnss.windows(2).all(|w| w[1].t_s > w[0].t_s));
    assert!(run
        .gnss
        .iter()
        .all(|g| g.vel_n_mps.is_none() && g.vel_std_mps.is_none()));
    assert!(run
        .gnss
        .iter()
        .all(|g| g.pos_std_m == Some(Vector3::repeat(1.0))));
}

#[test]
fn lever_arm_places_the_antenna_on_the_body() {
    let origin = Origin::from_deg(30.0, 114.0, 20.0);
    let scenario = Scenario {
        trajectory: Trajectory::stationary(origin, 0.0, 0.0, 90.0 * DEG),
        duration_s: 2.0,
    };
    let mut cfg = SimConfig::new(scenario);
    cfg.gnss = Some(
        GnssConfig::new(1.0, Vector3::zeros())
            .with_velocity(Vector3::zeros())
            .with_lever_arm(Vector3::new(1.0, 0.5, -2.0)),
    );
    let run = simulate(&cfg).expect("valid");
    let g = run.gnss[1];
    let d = wgs84::ned_offset(
        origin.lat_rad,
        origin.lon_rad,
        origin.height_m,
        g.lat_rad,
        g.lon_rad,
        g.height_m,
    );
    // Heading east: forward is east, right is south, down is down.
    assert!(
        (d - Vector3::new(-0.5, 1.0, -2.0)).norm() < 1e-6,
        "offset {d}"
    );
    // At rest on the rotating Earth the antenna does not move relative to Earth.
    assert!(g.vel_n_mps.expect("velocity").norm() < 1e-15);
}

/// With noise off, the reported antenna velocity is the rate of change of the reported antenna
/// position, lever-arm rotation included.
#[test]
fn antenna_velocity_is_the_derivative_of_antenna_position() {
    let mut cfg = SimConfig::new(Scenario::drone(120.0));
    let arm = Vector3::new(0.3, -0.4, -1.0);
    cfg.gnss = Some(
        GnssConfig::new(100.0, Vector3::zeros())
            .with_velocity(Vector3::zeros())
            .with_lever_arm(arm),
    );
    let run = simulate(&cfg).expect("valid");
    let mut worst: f64 = 0.0;
    let mut max_arm_effect: f64 = 0.0;
    for (i, w) in run.gnss.windows(3).enumerate() {
        let (a, b, c) = (&w[0], &w[1], &w[2]);
        let d = wgs84::ned_offset(
            a.lat_rad, a.lon_rad, a.height_m, c.lat_rad, c.lon_rad, c.height_m,
        );
        let fd = d / (c.t_s - a.t_s);
        let v = b.vel_n_mps.expect("velocity");
        worst = worst.max((fd - v).norm());
        // Truth (of the IMU) is at 10 Hz: every tenth epoch coincides with a truth row.
        if (i + 1) % 10 == 0 {
            let t = &run.truth[(i + 1) / 10];
            assert!((t.t_s - b.t_s).abs() < 1e-12);
            max_arm_effect = max_arm_effect.max((v - t.v_n).norm());
        }
    }
    eprintln!("antenna velocity vs finite difference {worst:.2e} m/s; lever-arm effect up to {max_arm_effect:.2} m/s");
    assert!(
        worst < 2e-4,
        "antenna velocity vs finite difference: {worst} m/s"
    );
    assert!(
        max_arm_effect > 0.1,
        "the lever arm matters in this test: {max_arm_effect}"
    );
}

#[test]
fn position_and_velocity_noise_have_the_configured_std() {
    let std_p = Vector3::new(1.5, 2.0, 3.0);
    let std_v = Vector3::new(0.1, 0.2, 0.3);
    let mut cfg = SimConfig::new(Scenario::static_(4000.0));
    cfg.imu_rate_hz = 10.0;
    cfg.truth_rate_hz = 10.0;
    cfg.integration.max_ode_step_s = 1.0;
    cfg.gnss = Some(GnssConfig::new(10.0, std_p).with_velocity(std_v));
    cfg.seed = 2;
    let run = simulate(&cfg).expect("valid");
    let o = cfg.scenario.trajectory.origin;
    let n = run.gnss.len() as f64;
    let mut var_p = Vector3::zeros();
    let mut var_v = Vector3::zeros();
    for g in &run.gnss {
        let d = wgs84::ned_offset(
            o.lat_rad, o.lon_rad, o.height_m, g.lat_rad, g.lon_rad, g.height_m,
        );
        var_p += d.component_mul(&d) / n;
        let v = g.vel_n_mps.expect("velocity");
        var_v += v.component_mul(&v) / n;
    }
    for i in 0..3 {
        assert!(
            (var_p[i].sqrt() / std_p[i] - 1.0).abs() < 0.03,
            "pos axis {i}: {}",
            var_p[i].sqrt()
        );
        assert!(
            (var_v[i].sqrt() / std_v[i] - 1.0).abs() < 0.03,
            "vel axis {i}: {}",
            var_v[i].sqrt()
        );
    }
}
