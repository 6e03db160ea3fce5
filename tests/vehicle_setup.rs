//! Issue 23: the vehicle's own setup from the log's parameters. A lever arm and a board trim
//! written into a log's parameters must change the solution exactly as the same values given
//! in TOML do, and a value in the user's TOML must win over the log's.
//!
//! The logs are edited in place of their parameter values (DataFlash `PARM`: the 16-byte name
//! then the float; ULog `P`: the `float NAME` key then the float), so nothing else changes.

mod common;

use common::{navfuse, navfuse_ok, scratch, shared_data};
use std::path::{Path, PathBuf};

/// A copy of `log` with each `(key, value)` parameter overwritten.
fn edited(log: &Path, dir: &Path, name: &str, keys: &[(&[u8], f32)]) -> PathBuf {
    let mut bytes = std::fs::read(log).expect("read log");
    for (key, value) in keys {
        let at = bytes
            .windows(key.len())
            .position(|w| w == *key)
            .unwrap_or_else(|| {
                panic!(
                    "{} has no {:?}",
                    log.display(),
                    String::from_utf8_lossy(key)
                )
            });
        let v = at + key.len();
        bytes[v..v + 4].copy_from_slice(&value.to_le_bytes());
    }
    let out = dir.join(name);
    std::fs::write(&out, bytes).expect("write edited log");
    out
}

/// DataFlash `PARM` name field: 16 bytes, zero-padded.
fn parm(name: &str) -> Vec<u8> {
    let mut k = name.as_bytes().to_vec();
    k.resize(16, 0);
    k
}

/// Replay `log` (with `config` if given) and return the solution text.
fn replay(log: &Path, config: Option<&Path>, out: &Path) -> (String, String) {
    let mut args = vec![
        "replay",
        "-q",
        "--out-rate",
        "2",
        "--out",
        out.to_str().unwrap(),
    ];
    if let Some(c) = config {
        args.extend(["--config", c.to_str().unwrap()]);
    }
    args.push(log.to_str().unwrap());
    let stdout = navfuse_ok(&args);
    (std::fs::read_to_string(out).expect("solution"), stdout)
}

/// `navfuse config from-log LOG` with `edits` (section, key, value) written over it: the
/// original log's own setup, as TOML, with some keys changed. Every key the log's parameters
/// give is then in the file, so the file alone decides them.
fn from_log_with(dir: &Path, name: &str, log: &Path, edits: &[(&str, &str, String)]) -> PathBuf {
    let mut text = navfuse_ok(&["config", "from-log", "-q", log.to_str().unwrap()]);
    for (section, key, value) in edits {
        let header = format!("[{section}]\n");
        let start = text
            .find(&header)
            .map(|h| h + header.len())
            .unwrap_or_else(|| {
                text.push_str(&format!("\n{header}"));
                text.len()
            });
        let end = text[start..]
            .find("\n[")
            .map_or(text.len(), |e| start + e + 1);
        let line = format!("{key} = {value}\n");
        let prefix = format!("{key} = ");
        match text[start..end]
            .lines()
            .position(|l| l.starts_with(&prefix))
        {
            Some(k) => {
                let mut at = start;
                for l in text[start..end].lines().take(k) {
                    at += l.len() + 1;
                }
                let len = text[at..].find('\n').map_or(text.len() - at, |n| n + 1);
                text.replace_range(at..at + len, &line);
            }
            None => text.insert_str(start, &line),
        }
    }
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write config");
    p
}

#[test]
fn ardupilot_parameters_act_as_the_same_toml_and_toml_wins() {
    let Some(data) = shared_data() else { return };
    let dir = scratch("setup-ap");
    let log = data.join("logs/ap_copter_cuavv5_a/ap_copter_cuavv5_a.bin");
    // Antenna 0.3 m ahead of the IMU, a board pitched 3 deg in the frame, and twice EKF3's
    // default gyro noise.
    let trim_y = 3.0_f32.to_radians();
    let edited_log = edited(
        &log,
        &dir,
        "edited.bin",
        &[
            (&parm("GPS_POS1_X"), 0.3),
            (&parm("AHRS_TRIM_Y"), trim_y),
            (&parm("EK3_GYRO_P_NSE"), 0.03),
        ],
    );
    let (from_params, summary) = replay(&edited_log, None, &dir.join("a.csv"));
    for key in [
        "setup gnss.lever_arm_m: from the log's parameters",
        "setup imu.mounting_rpy_deg: from the log's parameters",
        "setup imu.gyro_arw_deg_per_sqrt_h: from the log's parameters (EK3_GYRO_P_NSE = 0.03 rad/s per 12 ms step)",
    ] {
        assert!(summary.contains(key), "{key}:\n{summary}");
    }
    // The same values as TOML over the original log (its trim X stays the original's).
    let trim_x = -0.046_652_734_f32;
    let deg = 180.0 / std::f64::consts::PI;
    let arw = f64::from(0.03_f32) * 0.012_f64.sqrt() * deg * 60.0;
    let same = from_log_with(
        &dir,
        "same.toml",
        &log,
        &[
            (
                "imu",
                "mounting_rpy_deg",
                format!(
                    "[{:?}, {:?}, 0.0]",
                    f64::from(trim_x) * deg,
                    f64::from(trim_y) * deg
                ),
            ),
            ("imu", "gyro_arw_deg_per_sqrt_h", format!("{arw:?}")),
            (
                "gnss",
                "lever_arm_m",
                "[0.30000001192092896, 0.0, 0.0]".into(),
            ),
        ],
    );
    let (from_toml, summary) = replay(&log, Some(&same), &dir.join("b.csv"));
    assert!(
        summary.contains("setup imu.mounting_rpy_deg: from"),
        "{summary}"
    );
    assert!(
        from_params == from_toml,
        "parameters and TOML gave different rows"
    );
    let (original, _) = replay(&log, None, &dir.join("o.csv"));
    assert!(
        original != from_params,
        "the edited parameters changed nothing"
    );

    // TOML wins: the edited log with the original's setup as TOML gives the original's rows.
    let back = from_log_with(
        &dir,
        "back.toml",
        &log,
        &[("gnss", "lever_arm_m", "[0.0, 0.0, 0.0]".into())],
    );
    let (won, summary) = replay(&edited_log, Some(&back), &dir.join("c.csv"));
    assert!(
        summary.contains("over the log's parameters"),
        "the summary says the TOML won:\n{summary}"
    );
    assert!(won == original, "the TOML did not win over the parameters");
    let _ = std::fs::remove_dir_all(&dir);
}

/// PX4 logs its IMU already rotated by the board rotation, so the lever arm, the GNSS delay
/// and EKF2's noise come from its parameters.
#[test]
fn px4_parameters_act_as_the_same_toml_and_toml_wins() {
    let Some(data) = shared_data() else { return };
    let dir = scratch("setup-px4");
    let log = data.join("logs/px4_sitl_mission/px4_sitl_mission.ulg");
    let edited_log = edited(
        &log,
        &dir,
        "edited.ulg",
        &[
            (b"float EKF2_GPS_POS_Y", 0.3),
            (b"float EKF2_GPS_DELAY", 200.0),
            (b"float EKF2_GYR_NOISE", 0.03),
        ],
    );
    let (from_params, summary) = replay(&edited_log, None, &dir.join("a.csv"));
    for key in [
        "setup gnss.delay_s: from the log's parameters (EKF2_GPS_DELAY = 200 ms)",
        "setup imu.gyro_arw_deg_per_sqrt_h: from the log's parameters (EKF2_GYR_NOISE = 0.03 rad/s per 10 ms step)",
    ] {
        assert!(summary.contains(key), "{key}:\n{summary}");
    }
    let arw = f64::from(0.03_f32) * 0.010_f64.sqrt() * (180.0 / std::f64::consts::PI) * 60.0;
    let same = from_log_with(
        &dir,
        "same.toml",
        &log,
        &[
            (
                "gnss",
                "lever_arm_m",
                "[0.0, 0.30000001192092896, 0.0]".into(),
            ),
            ("gnss", "delay_s", "0.2".into()),
            ("imu", "gyro_arw_deg_per_sqrt_h", format!("{arw:?}")),
        ],
    );
    let (from_toml, _) = replay(&log, Some(&same), &dir.join("b.csv"));
    assert!(
        from_params == from_toml,
        "parameters and TOML gave different rows"
    );
    let back = from_log_with(
        &dir,
        "back.toml",
        &log,
        &[("gnss", "lever_arm_m", "[0.0, 0.0, 0.0]".into())],
    );
    let (won, _) = replay(&edited_log, Some(&back), &dir.join("c.csv"));
    let (original, _) = replay(&log, None, &dir.join("o.csv"));
    assert!(won == original, "the TOML did not win over the parameters");
    assert!(
        original != from_params,
        "the edited parameters changed nothing"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `config from-log` gives a file `config check` accepts, and replaying with it gives the
/// rows of replaying the log without a config.
#[test]
fn config_from_log_reproduces_the_replay() {
    let Some(data) = shared_data() else { return };
    let dir = scratch("from-log");
    for log in [
        "logs/ap_copter_cuavv5_a/ap_copter_cuavv5_a.bin",
        "logs/px4_sitl_mission/px4_sitl_mission.ulg",
        "logs/ap_copter_tlog_phoenix/ap_copter_tlog_phoenix.tlog",
    ] {
        let log = data.join(log);
        let text = navfuse_ok(&["config", "from-log", log.to_str().unwrap()]);
        let cfg = dir.join("setup.toml");
        std::fs::write(&cfg, &text).unwrap();
        let check = navfuse(&["config", "check", cfg.to_str().unwrap()]);
        assert!(check.ok, "config check refused:\n{text}\n{}", check.stderr);
        let (with, _) = replay(&log, Some(&cfg), &dir.join("a.csv"));
        let (without, _) = replay(&log, None, &dir.join("b.csv"));
        assert!(
            with == without,
            "{}: from-log setup replays differently",
            log.display()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Against EKF3 on the three DataFlash logs (vehicles on the ground, IMU logged at 25 Hz),
/// roll and pitch are within 0.5 deg RMS: the board trim from the parameters (roll was 2.75
/// / 2.93 / 3.61 deg without it), the primary IMU (the one EKF3's estimate comes from), and
/// at this snapshot rate the zero-velocity and zero-rate updates that level the attitude
/// and find the gyro bias at rest (pitch was 0.46 / 0.66 / 0.61 deg without them).
#[test]
fn dataflash_roll_and_pitch_within_half_a_degree_of_ekf3() {
    let Some(data) = shared_data() else { return };
    for name in [
        "ap_copter_cuavv5_a",
        "ap_copter_cuavv5_b",
        "ap_copter_matekh743",
    ] {
        let log = data.join(format!("logs/{name}/{name}.bin"));
        let o = navfuse_ok(&["compare", "--json", log.to_str().unwrap()]);
        let v: serde_json::Value = serde_json::from_str(&o).expect("json");
        let roll = common::num(&v, &["roll_deg", "rms"]);
        let pitch = common::num(&v, &["pitch_deg", "rms"]);
        println!("{name}: roll {roll:.3} pitch {pitch:.3} deg RMS against EKF3");
        assert!(roll <= 0.5, "{name}: roll {roll}");
        assert!(pitch <= 0.5, "{name}: pitch {pitch}");
    }
}

/// After the autopilot reboots (the bruno tlog: three boots whose clocks overlap), each
/// boot's solution is scored against that boot's estimate, and each boot's agreement is
/// stated; the epochs add up to the total.
#[test]
fn compare_scores_each_boot_against_its_own_estimate() {
    let Some(data) = shared_data() else { return };
    let log = data.join("logs/ap_copter_tlog_bruno/ap_copter_tlog_bruno.tlog");
    let out = navfuse_ok(&["compare", log.to_str().unwrap()]);
    let total = common::numbers(common::summary_line(&out, "epochs scored"))[0];
    let lines: Vec<&str> = out
        .lines()
        .filter(|l| l.contains("against its own boot's estimate"))
        .collect();
    assert_eq!(lines.len(), 3, "{out}");
    let per: Vec<Vec<f64>> = lines.iter().map(|l| common::numbers(l)).collect();
    let sum: f64 = per.iter().map(|n| n[1]).sum();
    assert_eq!(sum, total, "{out}");
    // The first two boots agree within metres; the third is stated (its 1 Hz telemetry IMU
    // after the reboot runs GNSS-dominated, and the onboard estimate there disagrees).
    for n in &per[..2] {
        assert!(n[2] < 2.0, "horizontal rms {} m in:\n{out}", n[2]);
    }
}
