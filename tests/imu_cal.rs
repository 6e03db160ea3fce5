//! Issue 22 end to end: `navfuse simulate --scenario multi-position` gives a calibration
//! recording of an uncalibrated MEMS unit, `navfuse imu-cal` turns it into an
//! `[imu.calibration]` snippet that `config check` accepts, and a car drive of the same unit
//! replayed with that snippet comes out as accurate as the same drive on the error-free
//! (calibrated) twin of the unit (horizontal RMS within 10%, two 30 s GNSS outages), and
//! visibly better than without it (at least 1.3 times). Three units.

mod common;
use common::*;
use std::path::Path;

/// Two 30 s GNSS outages, so the horizontal error shows the IMU (with GNSS throughout it is
/// the receiver's noise whatever the IMU).
const OUTAGES: [&str; 4] = ["--gnss-outage", "150:30", "--gnss-outage", "250:30"];

fn horizontal_rms(sol: &Path, truth: &Path) -> f64 {
    let mut a = vec!["--start", "60"];
    a.extend(OUTAGES);
    num(&evaluate(sol, truth, &a), &["horizontal_m", "rms"])
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn replay(config: &Path, set: &Path, out: &Path) {
    navfuse_ok(&[
        "-q",
        "replay",
        OUTAGES[0],
        OUTAGES[1],
        OUTAGES[2],
        OUTAGES[3],
        "--config",
        s(config),
        "--imu",
        s(&set.join("imu.csv")),
        "--gnss",
        s(&set.join("gnss.csv")),
        "--out",
        s(out),
    ]);
}

#[test]
fn calibration_round_trip_gives_the_error_free_accuracy() {
    for unit in 1..=3u64 {
        let d = scratch(&format!("imu-cal-{unit}"));
        let unit_s = unit.to_string();
        let seed_s = (10 + unit).to_string();
        let mp = d.join("mp");
        navfuse_ok(&[
            "-q",
            "simulate",
            "--scenario",
            "multi-position",
            "--imu-rate-hz",
            "200",
            "--unit-seed",
            &unit_s,
            "--seed",
            &unit_s,
            "--out-dir",
            s(&mp),
        ]);
        let cal = d.join("out/cal.toml");
        let out = navfuse_ok(&[
            "imu-cal",
            s(&mp.join("imu.csv")),
            "--lat-deg",
            "37.4",
            "--height-m",
            "30",
            "--accel-bias-stability-mps2",
            "2e-4",
            "--gyro-bias-stability-dph",
            "10",
            "--out-toml",
            s(&cal),
        ]);
        assert!(
            out.contains("[imu.calibration]") && out.contains("wrote"),
            "{out}"
        );
        assert!(out.contains("12 poses, 11 rotations"), "{out}");
        // The snippet alone, and the truth's, pass the checker, which echoes it.
        let check = navfuse_ok(&["config", "check", s(&cal)]);
        assert!(
            check.contains("imu calibration (raw samples, before the mounting)"),
            "{check}"
        );
        navfuse_ok(&["config", "check", s(&mp.join("imu_errors.toml"))]);

        // The same unit on a car, and its error-free twin with the same noise draws.
        let (bad, good) = (d.join("car-uncal"), d.join("car-cal"));
        for (grade, dir) in [("uncalibrated-mems", &bad), ("calibrated-mems", &good)] {
            navfuse_ok(&[
                "-q",
                "simulate",
                "--scenario",
                "car",
                "--duration-s",
                "300",
                "--imu-grade",
                grade,
                "--unit-seed",
                &unit_s,
                "--seed",
                &seed_s,
                "--out-dir",
                s(dir),
            ]);
        }
        let noise_only = std::fs::read_to_string(bad.join("config.toml")).expect("config");
        let with = |snippet: &Path, name: &str| {
            let p = d.join(name);
            let text = std::fs::read_to_string(snippet).expect("snippet");
            std::fs::write(&p, format!("{noise_only}\n{text}")).expect("write config");
            navfuse_ok(&["config", "check", s(&p)]);
            p
        };
        let (c_est, c_truth) = (
            with(&cal, "with-cal.toml"),
            with(&mp.join("imu_errors.toml"), "with-truth.toml"),
        );
        let sol = |n: &str| d.join(format!("{n}.csv"));
        replay(&good.join("config.toml"), &good, &sol("ref"));
        replay(&bad.join("config.toml"), &bad, &sol("uncal"));
        replay(&c_est, &bad, &sol("cal"));
        replay(&c_truth, &bad, &sol("truth-cal"));
        let truth = bad.join("truth.csv");
        let h_ref = horizontal_rms(&sol("ref"), &good.join("truth.csv"));
        let h_uncal = horizontal_rms(&sol("uncal"), &truth);
        let h_cal = horizontal_rms(&sol("cal"), &truth);
        let h_truth = horizontal_rms(&sol("truth-cal"), &truth);
        println!(
            "unit {unit}: horizontal rms error-free {h_ref:.4} m, uncalibrated {h_uncal:.4} m, \
             with imu-cal's calibration {h_cal:.4} m, with the true errors {h_truth:.4} m"
        );
        assert!(
            h_cal <= 1.1 * h_ref,
            "unit {unit}: calibrated {h_cal} vs error-free {h_ref}"
        );
        assert!(
            h_uncal >= 1.3 * h_cal,
            "unit {unit}: uncalibrated {h_uncal} not visibly worse than {h_cal}"
        );
        assert_no_nan(&sol("cal"));
    }
}

/// Recordings that cannot give a calibration fail with the reason, not a panic or a file.
#[test]
fn bad_recordings_are_clear_errors() {
    let d = scratch("imu-cal-bad");
    // A drive: the IMU never rests in six poses.
    navfuse_ok(&[
        "-q",
        "simulate",
        "--scenario",
        "static",
        "--duration-s",
        "60",
        "--imu-grade",
        "uncalibrated-mems",
        "--no-gnss",
        "--out-dir",
        s(&d.join("static")),
    ]);
    let cal = d.join("cal.toml");
    let o = navfuse(&[
        "imu-cal",
        s(&d.join("static/imu.csv")),
        "--lat-deg",
        "37.4",
        "--out-toml",
        s(&cal),
    ]);
    assert!(!o.ok, "{}", o.stdout);
    assert!(
        o.stderr.contains("only 1 static poses found"),
        "{}",
        o.stderr
    );
    assert!(!cal.exists());
    // A NaN in the recording names its row.
    let mp = d.join("mp");
    navfuse_ok(&[
        "-q",
        "simulate",
        "--scenario",
        "multi-position",
        "--out-dir",
        s(&mp),
    ]);
    let nan = d.join("nan.csv");
    copy_csv(&mp.join("imu.csv"), &nan, |i, c| {
        if i == 500 {
            c[4] = "nan".into();
        }
        true
    });
    let o = navfuse(&["imu-cal", s(&nan), "--lat-deg", "37.4"]);
    assert!(!o.ok);
    assert!(
        o.stderr.contains("not finite") || o.stderr.contains("nan") || o.stderr.contains("NaN"),
        "{}",
        o.stderr
    );
    // No latitude, no gravity.
    let o = navfuse(&["imu-cal", s(&mp.join("imu.csv"))]);
    assert!(!o.ok && o.stderr.contains("--lat-deg"), "{}", o.stderr);
}
