//! IMU error models: seeded determinism and the statistics each term promises.

use nalgebra::Vector3;
use navfuse_core::units::{DEG_PER_H, DEG_PER_SQRT_H, MPS_PER_SQRT_H, PPM};
use navfuse_core::ImuSample;
use navfuse_sim::{
    simulate, BiasDrift, GnssConfig, ImuErrors, Integration, Scenario, SensorErrors, SimConfig,
    SimError, SimRun,
};

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

/// Static config whose position integration uses coarse steps: the truth is at rest, so the
/// step length does not matter and the long statistics runs stay fast.
fn static_cfg(duration_s: f64, imu_rate_hz: f64) -> SimConfig {
    let mut cfg = SimConfig::new(Scenario::static_(duration_s));
    cfg.imu_rate_hz = imu_rate_hz;
    cfg.truth_rate_hz = imu_rate_hz;
    cfg.integration = Integration {
        max_ode_step_s: 1.0,
        ..Integration::default()
    };
    cfg
}

fn errors(noisy: &[ImuSample], clean: &[ImuSample]) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    noisy
        .iter()
        .zip(clean)
        .map(|(a, b)| (a.dtheta_b - b.dtheta_b, a.dvel_b - b.dvel_b))
        .unzip()
}

fn mems_run(seed: u64) -> SimRun {
    let mut cfg = SimConfig::new(Scenario::car(90.0));
    cfg.imu_errors = ImuErrors::mems();
    cfg.gnss = Some(GnssConfig::standalone());
    cfg.seed = seed;
    simulate(&cfg).expect("valid config")
}

#[test]
fn same_seed_same_output_different_seed_different_output() {
    let a = mems_run(42);
    let b = mems_run(42);
    assert_eq!(a, b);
    let c = mems_run(43);
    assert_eq!(a.imu.len(), c.imu.len());
    assert!(a
        .imu
        .iter()
        .zip(&c.imu)
        .all(|(x, y)| x.dtheta_b != y.dtheta_b));
    assert!(a
        .gnss
        .iter()
        .zip(&c.gnss)
        .all(|(x, y)| x.lat_rad != y.lat_rad));
    assert_ne!(a.truth[5].gyro_bias_b, c.truth[5].gyro_bias_b);
    // The truth trajectory itself does not depend on the seed.
    assert!(a
        .truth
        .iter()
        .zip(&c.truth)
        .all(|(x, y)| x.lat_rad == y.lat_rad));
}

#[test]
fn gnss_model_does_not_change_imu_noise() {
    let mut cfg = SimConfig::new(Scenario::car(30.0));
    cfg.imu_errors = ImuErrors::mems();
    cfg.seed = 9;
    let without = simulate(&cfg).expect("valid");
    cfg.gnss = Some(GnssConfig::new(5.0, Vector3::repeat(2.0)));
    let with = simulate(&cfg).expect("valid");
    assert_eq!(without.imu, with.imu);
    assert_eq!(with.gnss.len(), 151);
}

#[test]
fn white_noise_has_the_configured_std() {
    let dt: f64 = 0.01;
    let arw = 0.3 * DEG_PER_SQRT_H;
    let vrw = 0.1 * MPS_PER_SQRT_H;
    let clean = simulate(&static_cfg(300.0, 100.0)).expect("valid");
    let mut cfg = static_cfg(300.0, 100.0);
    cfg.imu_errors.gyro.random_walk = Vector3::repeat(arw);
    cfg.imu_errors.accel.random_walk = Vector3::repeat(vrw);
    cfg.seed = 1;
    let noisy = simulate(&cfg).expect("valid");
    let (eg, ea) = errors(&noisy.imu, &clean.imu);
    for axis in 0..3 {
        let (m, s) = mean_std(&eg.iter().map(|e| e[axis]).collect::<Vec<_>>());
        let want = arw * dt.sqrt();
        assert!(
            (s / want - 1.0).abs() < 0.05,
            "gyro axis {axis}: std {s} vs {want}"
        );
        assert!(m.abs() < 5.0 * want / (eg.len() as f64).sqrt());
        let (m, s) = mean_std(&ea.iter().map(|e| e[axis]).collect::<Vec<_>>());
        let want = vrw * dt.sqrt();
        assert!(
            (s / want - 1.0).abs() < 0.05,
            "accel axis {axis}: std {s} vs {want}"
        );
        assert!(m.abs() < 5.0 * want / (ea.len() as f64).sqrt());
    }
    // Axes are independent.
    let xy: f64 = eg.iter().map(|e| e.x * e.y).sum::<f64>() / eg.len() as f64;
    assert!(xy.abs() < 0.05 * (arw * arw * dt));
}

#[test]
fn gauss_markov_bias_has_the_configured_std_and_correlation() {
    let tau = 2.0;
    let sigma_g = 10.0 * DEG_PER_H;
    let sigma_a = 2e-3;
    let mut cfg = static_cfg(4000.0, 10.0);
    cfg.imu_errors.gyro.bias_drift = BiasDrift::GaussMarkov {
        std: Vector3::repeat(sigma_g),
        tau_s: Vector3::repeat(tau),
    };
    cfg.imu_errors.accel.bias_drift = BiasDrift::GaussMarkov {
        std: Vector3::repeat(sigma_a),
        tau_s: Vector3::repeat(tau),
    };
    cfg.seed = 3;
    let run = simulate(&cfg).expect("valid");
    let lag = (tau * cfg.truth_rate_hz) as usize;
    for axis in 0..3 {
        for (sigma, series) in [
            (
                sigma_g,
                run.truth
                    .iter()
                    .map(|t| t.gyro_bias_b[axis])
                    .collect::<Vec<_>>(),
            ),
            (
                sigma_a,
                run.truth
                    .iter()
                    .map(|t| t.accel_bias_b[axis])
                    .collect::<Vec<_>>(),
            ),
        ] {
            let (m, s) = mean_std(&series);
            assert!(
                (s / sigma - 1.0).abs() < 0.1,
                "axis {axis}: std {s} vs {sigma}"
            );
            assert!(m.abs() < 0.15 * sigma, "axis {axis}: mean {m}");
            // Correlation at one correlation time is 1/e.
            let n = series.len() - lag;
            let c = (0..n)
                .map(|i| (series[i] - m) * (series[i + lag] - m))
                .sum::<f64>()
                / (n as f64 * s * s);
            assert!(
                (c - (-1.0f64).exp()).abs() < 0.08,
                "axis {axis}: rho(tau) {c}"
            );
        }
    }
}

#[test]
fn bias_in_truth_is_the_bias_in_the_increments() {
    // Random-walk drift, constant and turn-on bias: the increment error over [t, t + dt) is
    // exactly the truth bias at t times dt.
    let mut cfg = static_cfg(50.0, 100.0);
    cfg.imu_errors.gyro = SensorErrors {
        bias: Vector3::new(1.0, 2.0, 3.0) * DEG_PER_H,
        bias_turn_on_std: Vector3::repeat(5.0 * DEG_PER_H),
        bias_drift: BiasDrift::RandomWalk {
            density: Vector3::repeat(1e-5),
        },
        ..SensorErrors::none()
    };
    cfg.imu_errors.accel = SensorErrors {
        bias: Vector3::new(0.1, -0.2, 0.3),
        ..SensorErrors::none()
    };
    cfg.seed = 11;
    let clean = simulate(&static_cfg(50.0, 100.0)).expect("valid");
    let run = simulate(&cfg).expect("valid");
    let (eg, ea) = errors(&run.imu, &clean.imu);
    for (k, s) in run.imu.iter().enumerate() {
        let t = &run.truth[k];
        assert!((t.t_s - (s.t_s - s.dt_s)).abs() < 1e-12);
        assert!((eg[k] - t.gyro_bias_b * s.dt_s).norm() < 1e-17);
        assert!((ea[k] - Vector3::new(0.1, -0.2, 0.3) * s.dt_s).norm() < 1e-15);
    }
    // The random walk grows like density * sqrt(t): check its step std.
    let steps: Vec<f64> = run
        .truth
        .windows(2)
        .flat_map(|w| {
            (w[1].gyro_bias_b - w[0].gyro_bias_b)
                .iter()
                .copied()
                .collect::<Vec<_>>()
        })
        .collect();
    let (_, s) = mean_std(&steps);
    assert!(
        (s / (1e-5 * 0.1) - 1.0).abs() < 0.05,
        "random-walk step std {s}"
    );
}

#[test]
fn scale_factor_multiplies_the_true_increment() {
    let mut cfg = SimConfig::new(Scenario::car(100.0));
    cfg.imu_errors.gyro.scale_factor = Vector3::new(100.0, -200.0, 300.0) * PPM;
    cfg.imu_errors.accel.scale_factor_std = Vector3::repeat(1000.0 * PPM);
    cfg.seed = 5;
    let clean = simulate(&SimConfig::new(Scenario::car(100.0))).expect("valid");
    let run = simulate(&cfg).expect("valid");
    assert_eq!(
        run.gyro_scale_factor,
        Vector3::new(100.0, -200.0, 300.0) * PPM
    );
    let sf_a = run.accel_scale_factor;
    assert!(sf_a.iter().all(|x| x.abs() > 0.0 && x.abs() < 5e-3));
    for (a, b) in run.imu.iter().zip(&clean.imu) {
        let want_g = b.dtheta_b + b.dtheta_b.component_mul(&run.gyro_scale_factor);
        assert!((a.dtheta_b - want_g).norm() < 1e-18);
        let want_a = b.dvel_b + b.dvel_b.component_mul(&sf_a);
        assert!((a.dvel_b - want_a).norm() < 1e-15);
    }
}

#[test]
fn presets_are_valid_and_error_free_is_exact() {
    assert!(ImuErrors::error_free().is_error_free());
    assert!(!ImuErrors::mems().is_error_free());
    for errors in [ImuErrors::mems(), ImuErrors::tactical()] {
        let mut cfg = static_cfg(1.0, 100.0);
        cfg.imu_errors = errors;
        assert!(simulate(&cfg).is_ok());
    }
}

#[test]
fn invalid_configs_are_rejected() {
    let mut cfg = SimConfig::new(Scenario::static_(10.0));
    cfg.truth_rate_hz = 30.0;
    assert!(matches!(
        simulate(&cfg),
        Err(SimError::RateNotDivisor { what: "truth", .. })
    ));
    let mut cfg = SimConfig::new(Scenario::static_(10.0));
    cfg.gnss = Some(GnssConfig::new(3.0, Vector3::repeat(1.0)));
    assert!(matches!(
        simulate(&cfg),
        Err(SimError::RateNotDivisor { what: "gnss", .. })
    ));
    let mut cfg = SimConfig::new(Scenario::static_(10.0));
    cfg.imu_errors.gyro.random_walk.x = -1.0;
    assert!(matches!(simulate(&cfg), Err(SimError::Negative { .. })));
    let mut cfg = SimConfig::new(Scenario::static_(10.0));
    cfg.imu_errors.accel.bias_drift = BiasDrift::GaussMarkov {
        std: Vector3::repeat(1.0),
        tau_s: Vector3::zeros(),
    };
    assert!(matches!(simulate(&cfg), Err(SimError::NotPositive { .. })));
    let mut cfg = SimConfig::new(Scenario::static_(10.0));
    cfg.imu_rate_hz = f64::NAN;
    assert!(matches!(
        simulate(&cfg),
        Err(SimError::NotPositive {
            what: "imu_rate_hz",
            ..
        })
    ));
    let mut cfg = SimConfig::new(Scenario::static_(10.0));
    cfg.scenario.trajectory.speed = cfg.scenario.trajectory.speed.clone().ramp(1.0, 0.0, 2.0);
    assert!(simulate(&cfg).is_err());
}
