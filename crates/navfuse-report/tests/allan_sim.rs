//! Allan analysis of a simulated 2-hour static IMU recording (navfuse-sim, 100 Hz, 720 k
//! samples) with known white noise and bias random walk on every axis.
//!
//! The random walks are strong (the white and random-walk lines cross near 5 s): the rate
//! random walk is read from clusters much longer than the crossover, and two hours hold only
//! T / tau of those, so a weak random walk could not be tested to +-15 % on one recording
//! (over seeds 0-5 this setup stays within 8 % for the gyro and 11 % for the accelerometer).

use nalgebra::Vector3;
use navfuse_core::units::{DEG_PER_H, DEG_PER_SQRT_H, MPS_PER_SQRT_H};
use navfuse_report::allan;
use navfuse_sim::{simulate, BiasDrift, ImuErrors, Scenario, SensorErrors, SimConfig};

const GYRO_ARW_DEG_PER_SQRT_H: f64 = 0.15;
const GYRO_RRW_DPH_PER_SQRT_H: f64 = 200.0;
const ACCEL_VRW_MPS_PER_SQRT_H: f64 = 0.05;
const ACCEL_RW_MPS2_PER_SQRT_S: f64 = 3e-4;

fn within(what: &str, got: f64, want: f64, tol: f64) {
    let r = got / want - 1.0;
    println!(
        "{what}: {got:.4e} vs truth {want:.4e} ({:+.1} %)",
        100.0 * r
    );
    assert!(
        r.abs() <= tol,
        "{what}: {got} vs {want} ({:+.1} %)",
        100.0 * r
    );
}

#[test]
fn allan_recovers_arw_vrw_and_rate_random_walk_of_a_two_hour_static_recording() {
    let arw = GYRO_ARW_DEG_PER_SQRT_H * DEG_PER_SQRT_H; // rad/sqrt(s)
    let rrw = GYRO_RRW_DPH_PER_SQRT_H * DEG_PER_H / 60.0; // rad/s/sqrt(s)
    let vrw = ACCEL_VRW_MPS_PER_SQRT_H * MPS_PER_SQRT_H; // m/s/sqrt(s)
    let arw_accel = ACCEL_RW_MPS2_PER_SQRT_S; // m/s^2/sqrt(s)
    let mut cfg = SimConfig::new(Scenario::static_(7200.0));
    cfg.imu_rate_hz = 100.0;
    cfg.seed = 11;
    cfg.imu_errors = ImuErrors {
        gyro: SensorErrors {
            random_walk: Vector3::repeat(arw),
            bias: Vector3::new(3.0, -2.0, 1.0) * DEG_PER_H,
            bias_drift: BiasDrift::RandomWalk {
                density: Vector3::repeat(rrw),
            },
            ..SensorErrors::none()
        },
        accel: SensorErrors {
            random_walk: Vector3::repeat(vrw),
            bias: Vector3::new(0.02, -0.01, 0.03),
            bias_drift: BiasDrift::RandomWalk {
                density: Vector3::repeat(arw_accel),
            },
            ..SensorErrors::none()
        },
    };
    let run = simulate(&cfg).expect("valid simulation");
    assert_eq!(run.imu.len(), 720_000);
    let mut rec = allan::Recording::new();
    for s in &run.imu {
        rec.push(s);
    }
    let t = std::time::Instant::now();
    let a = allan::analyse(&rec);
    println!(
        "allan on {} samples: {:.3} s",
        a.samples,
        t.elapsed().as_secs_f64()
    );
    print!("{}", a.table());
    assert_eq!(a.samples, 720_000);
    assert!((a.tau0_s - 0.01).abs() < 1e-12);
    assert_eq!(a.irregular_intervals, 0);
    assert_eq!(a.motion, None, "a static recording");
    // Octave clusters from 0.01 s to a quarter of the recording.
    assert_eq!(a.gyro[0].curve.tau_s.len(), 18);
    for k in 0..3 {
        let (g, f) = (&a.gyro[k].fit, &a.accel[k].fit);
        within(&format!("gyro {k} ARW"), g.white, arw, 0.15);
        within(&format!("accel {k} VRW"), f.white, vrw, 0.15);
        within(
            &format!("gyro {k} rate random walk"),
            g.random_walk,
            rrw,
            0.15,
        );
        within(
            &format!("accel {k} random walk"),
            f.random_walk,
            arw_accel,
            0.15,
        );
        // No flicker floor here: the minimum is where the two lines cross,
        // adev_min = N sqrt(2 / tau_c) with tau_c = sqrt(3) N / K.
        for (fit, n, kk, what) in [(g, arw, rrw, "gyro"), (f, vrw, arw_accel, "accel")] {
            let tau_c = 3f64.sqrt() * n / kk;
            within(
                &format!("{what} {k} Allan minimum"),
                fit.bias_instability * allan::FLICKER_FLOOR,
                n * (2.0 / tau_c).sqrt(),
                0.15,
            );
        }
    }
    // The snippet is a valid config, and carries the largest axis' ARW.
    let snippet = a.toml_snippet("sim.csv");
    println!("{snippet}");
    navfuse_config::parse(&snippet, "snippet").expect("the [imu] snippet is a valid config");
    let line = snippet
        .lines()
        .find(|l| l.starts_with("gyro_arw_deg_per_sqrt_h"))
        .expect("ARW key");
    let v: f64 = line
        .split('=')
        .nth(1)
        .and_then(|s| s.split('#').next())
        .and_then(|s| s.trim().parse().ok())
        .expect("a number");
    within(
        "snippet ARW (deg/sqrt(h))",
        v,
        GYRO_ARW_DEG_PER_SQRT_H,
        0.15,
    );
    for key in [
        "gyro_arw_deg_per_sqrt_h",
        "accel_vrw_mps_per_sqrt_h",
        "gyro_bias_std_dph",
        "gyro_bias_corr_time_s",
        "accel_bias_std_mps2",
        "accel_bias_corr_time_s",
    ] {
        assert!(
            snippet.lines().any(|l| l.starts_with(&format!("{key} = "))),
            "{key} missing:\n{snippet}"
        );
    }
    // The plot draws.
    let svg = a.figure("Allan deviation").to_svg().expect("svg");
    assert!(svg.contains("<polyline") || svg.contains("<path"));
}
