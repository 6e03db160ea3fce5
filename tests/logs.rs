//! Issue 4 acceptance: every drone log in ../shared/data/logs replays, and the replay agrees
//! with the autopilot's own estimate.

mod common;
use common::*;
use std::path::{Path, PathBuf};

fn logs(data: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(data.join("logs"))
        .unwrap()
        .filter_map(|e| {
            let d = e.ok()?.path();
            std::fs::read_dir(&d)
                .ok()?
                .filter_map(|f| f.ok().map(|f| f.path()))
                .find(|p| {
                    p.extension()
                        .is_some_and(|x| x == "ulg" || x == "bin" || x == "tlog")
                })
        })
        .collect();
    v.sort();
    v
}

#[test]
fn every_log_replays_without_nan() {
    let Some(data) = shared_data() else { return };
    let dir = scratch("logs");
    let all = logs(&data);
    assert!(all.len() >= 6, "{all:?}");
    for log in all {
        let out = dir.join("sol.csv");
        let o = navfuse(&[
            "replay",
            "-q",
            log.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--out-rate",
            "10",
        ]);
        assert!(
            o.ok,
            "{}: exit {:?}\n{}{}",
            log.display(),
            o.code,
            o.stdout,
            o.stderr
        );
        assert!(!o.stderr.contains("panicked"));
        assert_no_nan(&out);
        println!(
            "{}: {}",
            log.file_name().unwrap().to_string_lossy(),
            summary_line(&o.stdout, "solution rows")
        );
    }
}

/// `navfuse replay -q LOG --out OUT --out-rate 10 EXTRA...`, which must succeed; its stdout.
fn replay_log(log: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "replay",
        "-q",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--out-rate",
        "10",
    ];
    args.extend_from_slice(extra);
    navfuse_ok(&args)
}

fn compare(log: &Path) -> serde_json::Value {
    let out = navfuse_ok(&["compare", "--json", log.to_str().unwrap()]);
    serde_json::from_str(&out).expect("compare --json prints JSON")
}

#[test]
fn px4_sitl_mission_agrees_with_ekf2() {
    let Some(data) = shared_data() else { return };
    let s = compare(&data.join("logs/px4_sitl_mission/px4_sitl_mission.ulg"));
    let (h, v) = (
        num(&s, &["horizontal_m", "rms"]),
        num(&s, &["vertical_m", "rms"]),
    );
    let (r, p, y) = (
        num(&s, &["roll_deg", "rms"]),
        num(&s, &["pitch_deg", "rms"]),
        num(&s, &["yaw_deg", "rms"]),
    );
    println!("px4_sitl_mission vs EKF2: horizontal {h:.3} m, vertical {v:.3} m, roll {r:.2} pitch {p:.2} yaw {y:.2} deg");
    assert!(h <= 0.05, "horizontal {h}");
    assert!(v <= 0.3, "vertical {v}");
    // Yaw agrees only because the declination comes from the World Magnetic Model (the
    // default config gives none): the summary must say so.
    assert!(r <= 0.5 && p <= 0.5 && y <= 0.5, "attitude {r} {p} {y}");
    let dir = scratch("px4-wmm");
    let sol = dir.join("sol.csv");
    let out = replay_log(
        &data.join("logs/px4_sitl_mission/px4_sitl_mission.ulg"),
        &sol,
        &[],
    );
    assert!(
        out.contains("magnetic declination 3.4") && out.contains("World Magnetic Model"),
        "{out}"
    );
}

#[test]
fn dataflash_logs_agree_with_ekf3() {
    let Some(data) = shared_data() else { return };
    for name in [
        "ap_copter_cuavv5_a",
        "ap_copter_cuavv5_b",
        "ap_copter_matekh743",
    ] {
        let s = compare(&data.join(format!("logs/{name}/{name}.bin")));
        let h = num(&s, &["horizontal_m", "rms"]);
        println!("{name} vs EKF3: horizontal {h:.3} m");
        assert!(h <= 1.5, "{name}: horizontal {h}");
    }
}

#[test]
fn quadplane_telemetry_runs_degraded_and_follows_gnss() {
    let Some(data) = shared_data() else { return };
    let log = data.join("logs/ap_quadplane_sitl_tlog/ap_quadplane_sitl_tlog.tlog");
    let dir = scratch("quadplane");
    let out = dir.join("sol.csv");
    let o = replay_log(&log, &out, &[]);
    assert!(
        o.contains("too slow for strapdown") && o.contains("degraded"),
        "{o}"
    );
    let status = std::fs::read_to_string(&out).unwrap();
    assert!(
        status.lines().skip(1).any(|l| l.contains(",degraded,")),
        "rows report degraded"
    );
    let s = compare(&log);
    let h = num(&s, &["horizontal_m", "rms"]);
    println!("quadplane vs GLOBAL_POSITION_INT: horizontal {h:.2} m");
    assert!(h <= 5.0, "horizontal {h}");
}

/// The phoenix tlog (1 Hz telemetry IMU with gaps of up to 18 s): when GNSS disagrees after
/// a coasted gap, the filter resets to it within 3 s instead of 15 and does not realign on
/// telemetry samples, and the reset zeroes the vertical velocity GPS_RAW_INT does not
/// measure. It used to dead-reckon away: 113 m horizontal RMS against the second boot's
/// estimate, heights 42 km below ground, vertical speeds of 600 m/s.
#[test]
fn telemetry_tlog_follows_gnss_through_its_gaps() {
    let Some(data) = shared_data() else { return };
    let log = data.join("logs/ap_copter_tlog_phoenix/ap_copter_tlog_phoenix.tlog");
    let s = compare(&log);
    let (h, v) = (
        num(&s, &["horizontal_m", "rms"]),
        num(&s, &["vertical_m", "rms"]),
    );
    println!("phoenix vs the onboard estimate: horizontal {h:.2} m, vertical {v:.2} m RMS");
    assert!(h <= 10.0, "horizontal {h}");
    assert!(v <= 20.0, "vertical {v}");
    let dir = scratch("phoenix");
    let out = dir.join("sol.csv");
    replay_log(&log, &out, &[]);
    let heights = values(&out, "height_m");
    let speeds = values(&out, "vel_d_mps");
    let low = heights.iter().copied().fold(f64::INFINITY, f64::min);
    let fast = speeds.iter().map(|x| x.abs()).fold(0.0, f64::max);
    println!("lowest height {low:.0} m, fastest vertical speed {fast:.0} m/s (site at 90 m)");
    assert!(low > -200.0 && fast < 100.0, "{low} m, {fast} m/s");
}

#[test]
fn info_describes_a_log() {
    let Some(data) = shared_data() else { return };
    let out = navfuse_ok(&[
        "info",
        data.join("logs/ap_copter_tlog_bruno/ap_copter_tlog_bruno.tlog")
            .to_str()
            .unwrap(),
    ]);
    println!("{out}");
    assert!(out.contains("MAVLink tlog"), "{out}");
    assert!(out.to_lowercase().contains("segment"), "{out}");
}

#[test]
fn batch_replays_a_directory_in_parallel() {
    let Some(data) = shared_data() else { return };
    let dir = scratch("batch");
    let out = navfuse_ok(&[
        "replay",
        data.join("logs").to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--out-rate",
        "10",
    ]);
    println!("{out}");
    let rows: Vec<&str> = out.lines().skip(1).collect();
    assert!(
        rows.len() >= 6 && rows.iter().all(|l| !l.contains("error")),
        "{out}"
    );
    for l in logs(&data) {
        let name = l.file_stem().unwrap().to_string_lossy().into_owned();
        assert!(
            dir.join(format!("{name}.csv")).is_file(),
            "{name}.csv written"
        );
    }
}

/// Barometric aiding on px4_sitl_mission: the barometer is used, its offset estimated, and it
/// holds the height through a 15 s GNSS outage better than the inertial solution alone
/// (scored against EKF2, which keeps its own barometer and GNSS).
#[test]
fn px4_barometer_holds_height_through_a_gnss_outage() {
    let Some(data) = shared_data() else { return };
    let log = data.join("logs/px4_sitl_mission/px4_sitl_mission.ulg");
    let dir = scratch("px4-baro");
    let base = std::fs::read_to_string(repo().join("configs/px4-default.toml")).unwrap();
    let with_baro = dir.join("baro.toml");
    std::fs::write(&with_baro, format!("{base}\n[baro]\nenabled = true\n")).unwrap();
    let onboard = dir.join("onboard.csv");
    navfuse_ok(&[
        "compare",
        log.to_str().unwrap(),
        "--out-onboard",
        onboard.to_str().unwrap(),
    ]);
    // The onboard export has the solution columns; the reference reader wants `t_s`.
    let reference = dir.join("reference.csv");
    let text = std::fs::read_to_string(&onboard).unwrap();
    std::fs::write(&reference, text.replacen("time_s", "t_s", 1)).unwrap();
    let (t0, dur) = (1_710_773_362.0, 15.0);
    let outage = format!("{t0}:{dur}");
    let run = |cfg: &Path, name: &str| {
        let sol = dir.join(name);
        let out = replay_log(
            &log,
            &sol,
            &["--config", cfg.to_str().unwrap(), "--gnss-outage", &outage],
        );
        let s = evaluate(
            &sol,
            &reference,
            &["--start", &t0.to_string(), "--end", &(t0 + dur).to_string()],
        );
        (num(&s, &["vertical_m", "max"]), out, sol)
    };
    let (without, _, _) = run(&repo().join("configs/px4-default.toml"), "inertial.csv");
    let (with, out, sol) = run(&with_baro, "baro.csv");
    println!("px4_sitl_mission, 15 s GNSS outage: max vertical difference to EKF2 {with:.3} m with the barometer, {without:.3} m without");
    let used = numbers(summary_line(&out, "barometric height"));
    assert!(used[0] >= 100.0 && used[1] == 0.0, "{out}");
    assert!(
        summary_line(&out, "calibration").contains("barometer offset"),
        "{out}"
    );
    assert!(with < 0.7 * without, "with {with}, without {without}");
    assert!(last_value(&sol, "baro_offset_std_m") > 0.0);
    assert_no_nan(&sol);
}
