//! Issue 22's criteria on simulated multi-position recordings of an uncalibrated MEMS unit
//! (navfuse-sim `ImuErrors::uncalibrated_mems`: scale 1%, misalignment 0.5 deg, biases
//! 0.05 m/s^2 and 0.5 deg/s, gnss-ins-sim MEMS noise; 12 poses of 20 s, 3 s rotations, 200 Hz),
//! over 10 seeds (each seed its own unit and its own noise).

use nalgebra::{Matrix3, Vector3};
use navfuse_calib::{calibrate, CalError, CalOptions, Estimate};
use navfuse_core::{ImuSample, TriadErrors};
use navfuse_sim::{simulate, ImuErrors, Origin, Scenario, SimConfig, SimRun};

fn run(seed: u64, errors: ImuErrors, pose_s: f64, move_s: f64) -> SimRun {
    let mut cfg = SimConfig::new(Scenario::multi_position(pose_s, move_s));
    cfg.imu_rate_hz = 200.0;
    cfg.truth_rate_hz = 10.0;
    cfg.imu_errors = errors;
    cfg.seed = seed;
    simulate(&cfg).expect("valid simulation")
}

fn recording(seed: u64, errors: ImuErrors, pose_s: f64, move_s: f64) -> Vec<ImuSample> {
    run(seed, errors, pose_s, move_s).imu
}

/// The truth a calibration can be held to: the deterministic matrices, and as biases the
/// mean over the recording of the total bias the simulator applied (constant plus the
/// Gauss-Markov drift, which moves the gyro bias by about 2.8e-3 deg/s).
fn truth(run: &SimRun, errors: &ImuErrors) -> (TriadErrors, TriadErrors) {
    let n = run.truth.len() as f64;
    let mut a = errors.accel.deterministic();
    let mut g = errors.gyro.deterministic();
    a.bias = run
        .truth
        .iter()
        .map(|t| t.accel_bias_b)
        .sum::<Vector3<f64>>()
        / n;
    g.bias = run
        .truth
        .iter()
        .map(|t| t.gyro_bias_b)
        .sum::<Vector3<f64>>()
        / n;
    (a, g)
}

/// The site, and the bias instability a user gets from `navfuse allan` (here the simulated
/// unit's: 2e-4 m/s^2 and 10 deg/h).
fn options() -> CalOptions {
    let o = Origin::default();
    CalOptions {
        accel_bias_stability_mps2: 2e-4,
        gyro_bias_stability_radps: 10.0 * navfuse_core::units::DEG_PER_H,
        ..CalOptions::at(o.lat_rad, o.height_m)
    }
}

/// Worst |estimate - truth| and worst |estimate - truth| / std over the given elements.
fn worst(est: &[f64], truth: &[f64], std: &[f64]) -> (f64, f64) {
    let mut e_max: f64 = 0.0;
    let mut z_max: f64 = 0.0;
    for i in 0..est.len() {
        let e = (est[i] - truth[i]).abs();
        e_max = e_max.max(e);
        z_max = z_max.max(e / std[i]);
    }
    (e_max, z_max)
}

fn lower(m: &Matrix3<f64>) -> Vec<f64> {
    [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)]
        .iter()
        .map(|&(r, c)| m[(r, c)])
        .collect()
}

fn all(m: &Matrix3<f64>) -> Vec<f64> {
    m.iter().copied().collect()
}

fn v(x: &Vector3<f64>) -> Vec<f64> {
    x.iter().copied().collect()
}

struct Errs {
    accel_m: (f64, f64),
    accel_b: (f64, f64),
    gyro_b: (f64, f64),
    gyro_scale: (f64, f64),
    gyro_m: (f64, f64),
}

fn compare(e: &Estimate, ta: &TriadErrors, tg: &TriadErrors) -> Errs {
    let gs = |m: &Matrix3<f64>| v(&m.diagonal());
    Errs {
        accel_m: worst(
            &lower(&e.accel.matrix),
            &lower(&ta.matrix),
            &lower(&e.accel_std.matrix),
        ),
        accel_b: worst(&v(&e.accel.bias), &v(&ta.bias), &v(&e.accel_std.bias)),
        gyro_b: worst(&v(&e.gyro.bias), &v(&tg.bias), &v(&e.gyro_std.bias)),
        gyro_scale: worst(
            &gs(&e.gyro.matrix),
            &gs(&tg.matrix),
            &gs(&e.gyro_std.matrix),
        ),
        gyro_m: worst(
            &all(&e.gyro.matrix),
            &all(&tg.matrix),
            &all(&e.gyro_std.matrix),
        ),
    }
}

/// Every scalar estimate's error over its std.
fn zs(e: &Estimate, ta: &TriadErrors, tg: &TriadErrors) -> Vec<f64> {
    let mut z = Vec::new();
    let mut push = |est: Vec<f64>, tru: Vec<f64>, sd: Vec<f64>| {
        for i in 0..est.len() {
            z.push((est[i] - tru[i]) / sd[i]);
        }
    };
    push(
        lower(&e.accel.matrix),
        lower(&ta.matrix),
        lower(&e.accel_std.matrix),
    );
    push(v(&e.accel.bias), v(&ta.bias), v(&e.accel_std.bias));
    push(v(&e.gyro.bias), v(&tg.bias), v(&e.gyro_std.bias));
    push(
        all(&e.gyro.matrix),
        all(&tg.matrix),
        all(&e.gyro_std.matrix),
    );
    z
}

/// The issue's bounds on every seed; the stated std judged over all 210 scalar estimates
/// (21 per seed) as a consistency test: with a right std about 0.6 of them fall beyond 3 std
/// by chance, so "every one within 3" is asked as: at most 2 beyond 3, none beyond 4, and
/// the mean of z^2 in [0.5, 1.5] (chi-square of 210 dof: 0.78-1.24 at 99.9%, widened because
/// the 21 estimates of one seed are correlated).
#[test]
fn ten_seeds_recover_the_errors_within_the_issue_bounds_and_their_std() {
    let mut z_all = Vec::new();
    for seed in 1..=10u64 {
        let errors = ImuErrors::uncalibrated_mems(seed);
        let sim = run(seed, errors, 20.0, 3.0);
        let e = calibrate(&sim.imu, &options()).expect("calibration");
        assert_eq!(e.poses.len(), 12, "seed {seed}: poses");
        assert_eq!(e.links.len(), 11, "seed {seed}: rotations");
        assert!(e.gyro_matrix_estimated);
        let (ta, tg) = truth(&sim, &errors);
        let r = compare(&e, &ta, &tg);
        println!(
            "seed {seed}: accel M {:.2e} ({:.2} sd), accel bias {:.2e} m/s^2 ({:.2} sd), gyro bias {:.2e} deg/s ({:.2} sd), gyro scale {:.2e} ({:.2} sd), gyro M {:.2e} ({:.2} sd), factors {:.2?}, iterations {}",
            r.accel_m.0, r.accel_m.1, r.accel_b.0, r.accel_b.1, r.gyro_b.0.to_degrees(), r.gyro_b.1,
            r.gyro_scale.0, r.gyro_scale.1, r.gyro_m.0, r.gyro_m.1, e.variance_factors, e.iterations
        );
        assert!(
            r.accel_m.0 < 2e-4,
            "seed {seed}: accel scale/misalignment {:.2e}",
            r.accel_m.0
        );
        assert!(
            r.accel_b.0 < 2e-3,
            "seed {seed}: accel bias {:.2e}",
            r.accel_b.0
        );
        assert!(
            r.gyro_b.0 < 0.01_f64.to_radians(),
            "seed {seed}: gyro bias {:.2e}",
            r.gyro_b.0
        );
        assert!(
            r.gyro_scale.0 < 1e-3,
            "seed {seed}: gyro scale {:.2e}",
            r.gyro_scale.0
        );
        z_all.extend(zs(&e, &ta, &tg));
    }
    let n = z_all.len();
    let beyond3 = z_all.iter().filter(|z| z.abs() > 3.0).count();
    let zmax = z_all.iter().fold(0.0f64, |a, z| a.max(z.abs()));
    let mean_z2 = z_all.iter().map(|z| z * z).sum::<f64>() / n as f64;
    println!("{n} estimates: {beyond3} beyond 3 std, largest {zmax:.2} std, mean z^2 {mean_z2:.2}");
    assert_eq!(n, 210);
    assert!(beyond3 <= 2, "{beyond3} estimates beyond 3 std");
    assert!(zmax < 4.0, "an estimate {zmax:.2} std from the truth");
    assert!((0.5..=1.5).contains(&mean_z2), "mean z^2 {mean_z2:.2}");
}

/// Without noise or drift the deterministic errors come back to the solver's precision: the
/// model, the Earth rate and the gravity are those the simulator uses.
#[test]
fn noiseless_recording_recovers_the_errors_exactly() {
    let mut errors = ImuErrors::uncalibrated_mems(3);
    for t in [&mut errors.gyro, &mut errors.accel] {
        t.random_walk = Vector3::zeros();
        t.bias_drift = navfuse_sim::BiasDrift::None;
    }
    let sim = run(1, errors, 20.0, 3.0);
    let e = calibrate(&sim.imu, &options()).expect("calibration");
    let (ta, tg) = truth(&sim, &errors);
    let r = compare(&e, &ta, &tg);
    println!(
        "noiseless: accel M {:.1e}, accel bias {:.1e}, gyro bias {:.1e} rad/s, gyro M {:.1e}",
        r.accel_m.0, r.accel_b.0, r.gyro_b.0, r.gyro_m.0
    );
    assert!(
        r.accel_m.0 < 1e-6 && r.accel_b.0 < 1e-5,
        "accel {:.1e} {:.1e}",
        r.accel_m.0,
        r.accel_b.0
    );
    assert!(
        r.gyro_b.0 < 1e-7 && r.gyro_m.0 < 1e-5,
        "gyro {:.1e} {:.1e}",
        r.gyro_b.0,
        r.gyro_m.0
    );
}

/// Bad recordings: each a clear error, none a panic.
#[test]
fn too_few_poses_is_an_error() {
    let errors = ImuErrors::uncalibrated_mems(1);
    let imu = recording(1, errors, 20.0, 3.0);
    // The first five poses and most of the sixth move: 5 poses.
    let cut: Vec<ImuSample> = imu
        .into_iter()
        .filter(|s| s.t_s < 5.0 * 23.0 + 2.0)
        .collect();
    match calibrate(&cut, &options()) {
        Err(CalError::TooFewPoses { found: 5, need: 6 }) => {}
        other => panic!("expected too few poses, got {other:?}"),
    }
}

#[test]
fn motion_in_every_window_is_an_error() {
    let errors = ImuErrors::uncalibrated_mems(2);
    let mut imu = recording(2, errors, 20.0, 3.0);
    // A hand that never stops: 5 deg/s of wobble on every axis.
    for s in &mut imu {
        let w = 5f64.to_radians() * (0.7 * s.t_s).sin();
        s.dtheta_b += Vector3::new(w, -w, 0.5 * w) * s.dt_s;
    }
    let e = calibrate(&imu, &options()).expect_err("no rest");
    assert!(matches!(e, CalError::NoStaticWindows { .. }), "{e:?}");
    assert!(e.to_string().contains("moves in every window"), "{e}");
}

#[test]
fn poses_too_close_to_each_other_is_an_error() {
    // Twelve rests, each tilted a few degrees from the last: all within 15 deg of level.
    let origin = Origin::default();
    let mut b = navfuse_sim::Trajectory::builder(origin, 0.0);
    for k in 0..12 {
        if k > 0 {
            let r = if k % 2 == 0 { 4.0 } else { -4.0 };
            b = b.roll_to(r * navfuse_core::units::DEG, 2.0).wait(2.0);
        }
        b = b.wait(15.0);
    }
    let duration_s = b.cursor_s();
    let mut cfg = SimConfig::new(Scenario {
        trajectory: b.build(),
        duration_s,
    });
    cfg.imu_rate_hz = 200.0;
    cfg.imu_errors = ImuErrors::uncalibrated_mems(3);
    let imu = simulate(&cfg).expect("valid").imu;
    let e = calibrate(&imu, &options()).expect_err("degenerate poses");
    assert!(
        matches!(e, CalError::PosesTooClose { distinct: 1, .. }),
        "{e:?}"
    );
}

#[test]
fn a_nan_sample_is_an_error_naming_it() {
    let mut imu = recording(4, ImuErrors::uncalibrated_mems(4), 20.0, 3.0);
    imu[1234].dvel_b.y = f64::NAN;
    let e = calibrate(&imu, &options()).expect_err("NaN");
    assert!(
        matches!(e, CalError::NotFinite { index: 1234, .. }),
        "{e:?}"
    );
    let mut imu = recording(4, ImuErrors::uncalibrated_mems(4), 20.0, 3.0);
    imu.swap(10, 11);
    let e = calibrate(&imu, &options()).expect_err("time backwards");
    assert!(matches!(e, CalError::TimeOrder { index: 11, .. }), "{e:?}");
    assert!(matches!(
        calibrate(&imu[..50], &options()),
        Err(CalError::TooShort { found: 50, .. })
    ));
}

/// Without rotations between poses (each pose a separate recording joined end to end, as
/// when the IMU is switched off to turn it) only the gyro bias is estimated, and said.
#[test]
fn without_rotations_only_the_gyro_bias_is_estimated() {
    let errors = ImuErrors::uncalibrated_mems(5);
    let sim = run(5, errors, 20.0, 3.0);
    let e0 = calibrate(&sim.imu, &options()).expect("calibration");
    // Drop every moving sample: the poses remain, joined by time gaps.
    let kept: Vec<ImuSample> = sim
        .imu
        .iter()
        .copied()
        .filter(|s| {
            e0.poses
                .iter()
                .any(|p| s.t_s > p.t_start_s - 0.4 && s.t_s <= p.t_end_s + 0.4)
        })
        .collect();
    let e = calibrate(&kept, &options()).expect("calibration");
    assert!(!e.gyro_matrix_estimated);
    assert!(e.links.is_empty());
    assert_eq!(e.gyro.matrix, Matrix3::identity());
    let (ta, tg) = truth(&sim, &errors);
    let r = compare(&e, &ta, &tg);
    assert!(r.accel_m.0 < 2e-4, "accel {:.2e}", r.accel_m.0);
    // The bias alone, with every pose's heading free: the Earth rate's horizontal part
    // (up to 5.8e-5 rad/s) is what limits it.
    assert!(
        r.gyro_b.0 < 0.01_f64.to_radians(),
        "gyro bias {:.2e} deg/s",
        r.gyro_b.0.to_degrees()
    );
}

/// The estimate's snippet, read back by navfuse-config, is the estimate (to the 7
/// significant digits it is printed with), and so is the truth's.
#[test]
fn snippet_round_trips_through_the_config_reader() {
    let errors = ImuErrors::uncalibrated_mems(6);
    let imu = recording(6, errors, 20.0, 3.0);
    let e = calibrate(&imu, &options()).expect("calibration");
    let text = e.toml_snippet("imu.csv");
    let plan = navfuse_config::parse(&text, "cal.toml").expect("the snippet parses");
    let c = plan.imu_calibration.expect("calibration");
    for (a, b) in [(&c.accel, &e.accel), (&c.gyro, &e.gyro)] {
        assert!(
            (a.bias - b.bias).norm() <= 1e-6 * b.bias.norm(),
            "{:?} {:?}",
            a.bias,
            b.bias
        );
        assert!(
            (a.matrix - b.matrix).abs().max() <= 1e-8,
            "{} {}",
            a.matrix,
            b.matrix
        );
    }
    let (ta, tg) = (errors.accel.deterministic(), errors.gyro.deterministic());
    let text = navfuse_calib::snippet::calibration_toml(&ta, &tg, None, &["truth".into()]);
    let c = navfuse_config::parse(&text, "truth.toml")
        .expect("the truth parses")
        .imu_calibration
        .expect("calibration");
    assert!((c.accel.matrix - ta.matrix).abs().max() <= 1e-12);
    assert!((c.gyro.bias - tg.bias).norm() <= 1e-12);
}
