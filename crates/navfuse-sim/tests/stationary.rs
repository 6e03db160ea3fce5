//! GIVEN an error-free IMU at rest at 45 deg latitude with a tilted attitude,
//! THEN it senses exactly gravity and Earth rate, rotated into the body.

use nalgebra::Vector3;
use navfuse_core::units::DEG;
use navfuse_core::wgs84;
use navfuse_sim::{simulate, Origin, Scenario, SimConfig, Trajectory};

#[test]
fn stationary_imu_senses_gravity_and_earth_rate() {
    let origin = Origin::from_deg(45.0, 10.0, 100.0);
    let (roll, pitch, yaw) = (2.0 * DEG, -3.0 * DEG, 135.0 * DEG);
    let scenario = Scenario {
        trajectory: Trajectory::stationary(origin, roll, pitch, yaw),
        duration_s: 60.0,
    };
    let run = simulate(&SimConfig::new(scenario)).expect("valid config");
    assert_eq!(run.imu.len(), 6000);
    assert!((run.imu[0].t_s - 0.01).abs() < 1e-15 && (run.imu[0].dt_s - 0.01).abs() < 1e-15);

    let g = wgs84::normal_gravity(origin.lat_rad, origin.height_m);
    let c_bn = run.truth[0].q_nb().inverse();
    let f_expected = c_bn * Vector3::new(0.0, 0.0, -g);
    let w_expected = c_bn * wgs84::omega_ie_n(origin.lat_rad);
    for s in &run.imu {
        assert!((s.f_b() - f_expected).norm() < 1e-12, "f_b {}", s.f_b());
        assert!((s.omega_ib_b() - w_expected).norm() < 1e-18);
        assert!((s.f_b().norm() - g).abs() < 1e-12);
        assert!((s.omega_ib_b().norm() - wgs84::OMEGA_IE).abs() < 1e-18);
    }
    // Level and unrotated, the body reads [0, 0, -g] and the north/down components of Earth rate.
    let level = simulate(&SimConfig::new(Scenario::static_(1.0).at(origin))).expect("valid");
    let s = level.imu[0];
    assert!((s.f_b() - Vector3::new(0.0, 0.0, -g)).norm() < 1e-12);
    let w = wgs84::OMEGA_IE * std::f64::consts::FRAC_1_SQRT_2;
    assert!((s.omega_ib_b() - Vector3::new(w, 0.0, -w)).norm() < 1e-18);
    // The truth does not move.
    for t in &run.truth {
        assert_eq!(
            (t.lat_rad, t.lon_rad, t.height_m),
            (origin.lat_rad, origin.lon_rad, origin.height_m)
        );
        assert_eq!(t.v_n, Vector3::zeros());
    }
}
