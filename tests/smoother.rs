//! The smoother across discontinuities (issue 18, item 5): over every 60 s window, the
//! smoothed maximum horizontal error is at most the forward maximum + 0.1 m or + 10 %,
//! whichever is larger, also on runs where the forward filter reset its state.

mod common;
use common::*;
use std::path::Path;

/// `--gaps` arguments for 60 s windows from `t0` to `t1`.
fn windows(t0: f64, t1: f64) -> Vec<String> {
    let mut v = Vec::new();
    let mut t = t0;
    while t < t1 {
        v.push("--gaps".to_string());
        v.push(format!("{t}:60"));
        t += 60.0;
    }
    v
}

/// Forward and smoothed run of the same inputs; asserts the windowed criterion and returns
/// the forward summary.
fn forward_vs_smoothed(
    dir: &Path,
    cfg: &Path,
    imu: &Path,
    gnss: &Path,
    truth: &Path,
    extra: &[&str],
    span: (f64, f64),
) -> String {
    let gaps = windows(span.0, span.1);
    let gaps: Vec<&str> = gaps.iter().map(String::as_str).collect();
    let (fwd, sm) = (dir.join("forward.csv"), dir.join("smoothed.csv"));
    let summary = run_files("replay", cfg, imu, gnss, &fwd, extra);
    let mut with_smooth = extra.to_vec();
    with_smooth.push("--smooth");
    run_files("replay", cfg, imu, gnss, &sm, &with_smooth);
    let (f, s) = (evaluate(&fwd, truth, &gaps), evaluate(&sm, truth, &gaps));
    let n = f["gaps"].as_array().expect("gaps").len();
    let mut failed = Vec::new();
    for i in 0..n {
        let k = i.to_string();
        let Some(a) = f["gaps"][i]["max_horizontal_m"].as_f64() else {
            continue;
        };
        let b = num(&s, &["gaps", &k, "max_horizontal_m"]);
        let t = num(&f, &["gaps", &k, "start_s"]);
        let bound = a + (0.1f64).max(0.1 * a);
        println!("window {t:.0} s: forward max {a:.3} m, smoothed max {b:.3} m");
        if b > bound {
            failed.push(format!("{t:.0} s: smoothed {b:.3} m > {bound:.3} m"));
        }
    }
    assert!(
        failed.is_empty(),
        "smoothed worse than forward in {failed:?}"
    );
    summary
}

/// The project's simulated car with a 50 m jump in GNSS for 20 s, then a 60 s outage: the
/// filter resets to the jumped fixes before the outage and back to the true ones after it.
/// Smoothed across those resets, the outage window was 80 m off where the forward pass had
/// 53 m.
#[test]
fn issue_18_smoothing_across_gnss_resets_is_never_worse_than_forward() {
    let dir = scratch("smooth-reset");
    let sim = dir.join("sim");
    navfuse_ok(&[
        "simulate",
        "--scenario",
        "car",
        "--duration-s",
        "600",
        "--seed",
        "7",
        "--out",
        sim.to_str().expect("UTF-8 path"),
    ]);
    let gnss = dir.join("gnss-jump.csv");
    copy_csv(&sim.join("gnss.csv"), &gnss, |_, c| {
        let t: f64 = c[0].parse().expect("time");
        if (200.0..220.0).contains(&t) {
            let lat: f64 = c[1].parse().expect("latitude");
            c[1] = format!("{:.12}", lat + 50.0 / 111_000.0);
        }
        true
    });
    let out = forward_vs_smoothed(
        &dir,
        &sim.join("config.toml"),
        &sim.join("imu.csv"),
        &gnss,
        &sim.join("truth.csv"),
        &["--gnss-outage", "220:60"],
        (0.0, 600.0),
    );
    let resets = numbers(summary_line(&out, "gnss resets"))[0];
    assert!(resets >= 1.0, "the jump must force a reset:\n{out}");
}

/// kfgins-track-mems (MEMS IMU along the real drive, 1 m GNSS) with the two 120 s outages,
/// given the initial state of the data README: every 60 s window of the run.
#[test]
fn issue_18_smoothing_kfgins_track_mems_outages_never_worse_than_forward() {
    let Some(data) = shared_data() else { return };
    let d = data.join("kfgins-track-mems");
    let dir = scratch("smooth-mems");
    let cfg = dir.join("mems.toml");
    std::fs::write(&cfg, KFGINS_TRACK_MEMS).expect("write config");
    let out = forward_vs_smoothed(
        &dir,
        &cfg,
        &d.join("IMU-synth.txt.gz"),
        &d.join("GNSS-synth.txt"),
        &d.join("truth-synth-10hz.nav"),
        &[
            "--format",
            "kf-gins",
            "--gnss-outage",
            "457200:120",
            "--gnss-outage",
            "458800:120",
        ],
        (456300.0, 459660.0),
    );
    println!("gnss resets: {}", summary_line(&out, "gnss resets"));
}

/// The IMU model and initial state of the kfgins-track-mems README section.
const KFGINS_TRACK_MEMS: &str = r#"
[imu]
gyro_arw_deg_per_sqrt_h = 0.1
accel_vrw_mps_per_sqrt_h = 0.1
gyro_bias_std_dph = 50
gyro_bias_corr_time_s = 3600
accel_bias_std_mgal = 1000
accel_bias_corr_time_s = 3600
gyro_scale_std_ppm = 1000
gyro_scale_corr_time_s = 3600
accel_scale_std_ppm = 1000
accel_scale_corr_time_s = 3600
rate_hz = 200

[initial]
time_s = 456300.0
lat_deg = 30.4447858349
lon_deg = 114.4718661070
height_m = 21.0969
vel_ned_mps = [-0.00028, 0.00095, 0.00002]
roll_deg = 0.85421502
pitch_deg = -2.03480295
yaw_deg = 175.93570773
pos_std_m = [0.005, 0.004, 0.008]
vel_std_mps = [0.003, 0.004, 0.004]
att_std_deg = [0.1, 0.1, 0.5]

[gnss]
lever_arm_m = [0.136, -0.301, -0.184]
"#;
