//! Issue 23: the vehicle's own setup from the log's parameters. A lever arm and a board trim
//! written into a log's parameters must change the solution exactly as the same values given
//! in TOML do, and a value in the user's TOML must win over the log's.
//!
//! The logs are edited in place of their parameter values (DataFlash `PARM`: the 16-byte name
//! then the float; ULog `P`: the `float NAME` key then the float), so nothing else changes.

mod common;

use common::{navfuse, navfuse_ok, repo, scratch, shared_data};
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

/// The autopilot default with `extra` lines appended to `[section]`.
fn config_with(dir: &Path, name: &str, default: &str, section: &str, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("configs").join(default)).expect("default");
    let header = format!("[{section}]\n");
    let text = if text.contains(&header) {
        text.replacen(&header, &format!("{header}{extra}\n"), 1)
    } else {
        format!("{text}\n{header}{extra}\n")
    };
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write config");
    p
}

#[test]
fn ardupilot_parameters_act_as_the_same_toml_and_toml_wins() {
    let Some(data) = shared_data() else { return };
    let dir = scratch("setup-ap");
    let log = data.join("logs/ap_copter_cuavv5_a/ap_copter_cuavv5_a.bin");
    // Antenna 0.3 m ahead of the IMU, and a board pitched 3 deg in the frame.
    let trim_y = 3.0_f32.to_radians();
    let edited_log = edited(
        &log,
        &dir,
        "edited.bin",
        &[(&parm("GPS_POS1_X"), 0.3), (&parm("AHRS_TRIM_Y"), trim_y)],
    );
    let (from_params, summary) = replay(&edited_log, None, &dir.join("a.csv"));
    assert!(
        summary.contains("setup gnss.lever_arm_m: from the log's parameters")
            && summary.contains("setup imu.mounting_rpy_deg: from the log's parameters"),
        "{summary}"
    );
    // The same values as TOML over the original log (its trim X stays from the log, whose
    // value is the original's).
    let trim_x = -0.046_652_734_f32;
    let toml = config_with(
        &dir,
        "same.toml",
        "ardupilot-default.toml",
        "imu",
        &format!(
            "mounting_rpy_deg = [{}, {}, 0.0]",
            f64::from(trim_x).to_degrees(),
            f64::from(trim_y).to_degrees()
        ),
    );
    let toml = {
        let text = std::fs::read_to_string(&toml).unwrap();
        let text = text.replacen(
            "[gnss]\n",
            "[gnss]\nlever_arm_m = [0.30000001192092896, 0.0, 0.0]\n",
            1,
        );
        std::fs::write(&toml, text).unwrap();
        toml
    };
    let (from_toml, summary) = replay(&log, Some(&toml), &dir.join("b.csv"));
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

    // TOML wins: the edited log with a TOML that sets both back gives the original's rows.
    let back = config_with(
        &dir,
        "back.toml",
        "ardupilot-default.toml",
        "imu",
        &format!(
            "mounting_rpy_deg = [{}, {}, 0.0]",
            f64::from(trim_x).to_degrees(),
            f64::from(-0.003_659_621_1_f32).to_degrees()
        ),
    );
    let text = std::fs::read_to_string(&back).unwrap();
    std::fs::write(
        &back,
        text.replacen("[gnss]\n", "[gnss]\nlever_arm_m = [0.0, 0.0, 0.0]\n", 1),
    )
    .unwrap();
    let (won, summary) = replay(&edited_log, Some(&back), &dir.join("c.csv"));
    assert!(
        summary.contains("over the log's parameters"),
        "the summary says the TOML won:\n{summary}"
    );
    let (original_back, _) = replay(&log, Some(&back), &dir.join("d.csv"));
    assert!(
        won == original_back,
        "the TOML did not win over the parameters"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// PX4 logs its IMU already rotated by the board rotation, so only the lever arm and the
/// GNSS delay come from its parameters.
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
        ],
    );
    let (from_params, summary) = replay(&edited_log, None, &dir.join("a.csv"));
    assert!(
        summary.contains("setup gnss.delay_s: from the log's parameters (EKF2_GPS_DELAY = 200 ms)"),
        "{summary}"
    );
    let same = config_with(
        &dir,
        "same.toml",
        "px4-default.toml",
        "gnss",
        "lever_arm_m = [0.0, 0.30000001192092896, 0.0]\ndelay_s = 0.2",
    );
    let (from_toml, _) = replay(&log, Some(&same), &dir.join("b.csv"));
    assert!(
        from_params == from_toml,
        "parameters and TOML gave different rows"
    );
    let back = config_with(
        &dir,
        "back.toml",
        "px4-default.toml",
        "gnss",
        "lever_arm_m = [0.0, 0.0, 0.0]\ndelay_s = 0.11",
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

/// With the board trim from the parameters, roll against EKF3 on the three DataFlash logs is
/// within 0.5 deg (2.75 / 2.93 / 3.61 deg before); pitch is stated (0.46 / 0.66 / 0.61 deg:
/// what remains is not the trim, whose pitch part is at most 1.7 deg and applied).
#[test]
fn board_trim_brings_dataflash_roll_within_half_a_degree_of_ekf3() {
    let Some(data) = shared_data() else { return };
    for (name, pitch_max) in [
        ("ap_copter_cuavv5_a", 0.55),
        ("ap_copter_cuavv5_b", 0.75),
        ("ap_copter_matekh743", 0.7),
    ] {
        let log = data.join(format!("logs/{name}/{name}.bin"));
        let o = navfuse_ok(&["compare", "--json", log.to_str().unwrap()]);
        let v: serde_json::Value = serde_json::from_str(&o).expect("json");
        let roll = common::num(&v, &["roll_deg", "rms"]);
        let pitch = common::num(&v, &["pitch_deg", "rms"]);
        println!("{name}: roll {roll:.3} pitch {pitch:.3} deg RMS against EKF3");
        assert!(roll <= 0.5, "{name}: roll {roll}");
        assert!(pitch <= pitch_max, "{name}: pitch {pitch}");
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
