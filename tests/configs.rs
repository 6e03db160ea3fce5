//! Every shipped config loads; invalid configs fail with the key, the line and the range.

mod common;
use common::*;

#[test]
fn every_shipped_config_loads() {
    let dir = repo().join("configs");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            // live-*.toml are `navfuse run --live` files (sources and sinks), not sensor setups.
            let live = p
                .file_name()
                .is_some_and(|f| f.to_string_lossy().starts_with("live-"));
            if live {
                if let Err(err) = navfuse_live::LiveConfig::load(&p) {
                    panic!("{}: {err}", p.display());
                }
                let out = navfuse_ok(&["config", "check", p.to_str().expect("utf-8 path")]);
                assert!(out.contains("ok"), "{out}");
            } else if let Err(err) = navfuse_config::load(&p) {
                panic!("{}: {err}", p.display());
            }
            n += 1;
        }
    }
    assert!(n >= 3, "expected the shipped configs in {}", dir.display());
}

fn check(text: &str, expect: &[&str]) {
    let dir = scratch("cfg");
    let p = dir.join("bad.toml");
    std::fs::write(&p, text).unwrap();
    let imu = dir.join("imu.csv");
    std::fs::write(
        &imu,
        "t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n0,0,0,0,0,0,-9.8\n",
    )
    .unwrap();
    let o = navfuse(&[
        "replay",
        "--config",
        p.to_str().unwrap(),
        "--imu",
        imu.to_str().unwrap(),
        "--gnss",
        imu.to_str().unwrap(),
        "--out",
        dir.join("o.csv").to_str().unwrap(),
    ]);
    assert_eq!(o.code, Some(1), "{}", o.stderr);
    for e in expect {
        assert!(o.stderr.contains(e), "expected {e:?} in: {}", o.stderr);
    }
    assert!(
        !dir.join("o.csv").exists(),
        "no output file on a config error"
    );
}

const IMU: &str = "[imu]\ngyro_arw_deg_per_sqrt_h = 0.1\naccel_vrw_mps_per_sqrt_h = 0.05\ngyro_bias_std_dph = 10\ngyro_bias_corr_time_s = 100\naccel_bias_std_mps2 = 0.01\naccel_bias_corr_time_s = 100\n";

#[test]
fn unknown_key() {
    check(
        &format!("{IMU}gyro_noise = 1\n"),
        &["unknown field `gyro_noise`", "line 8"],
    );
}

#[test]
fn negative_std() {
    check(
        &IMU.replace("gyro_bias_std_dph = 10", "gyro_bias_std_dph = -10"),
        &["bad.toml:4", "gyro_bias_std_dph", "accepted range"],
    );
}

#[test]
fn wrong_unit_type() {
    check(
        &IMU.replace("= 0.05", "= \"0.05 m/s/sqrt(h)\""),
        &["line 3", "accel_vrw_mps_per_sqrt_h"],
    );
}

#[test]
fn impossible_rate() {
    check(
        &format!("{IMU}rate_hz = 0\n"),
        &["rate_hz", "accepted range"],
    );
}

#[test]
fn lever_arm_out_of_range() {
    check(
        &format!("{IMU}[gnss]\nlever_arm_m = [0, 0, 1e6]\n"),
        &["lever_arm_m", "bad.toml:9"],
    );
}

#[test]
fn config_init_template_checks_and_documents_every_key() {
    let dir = scratch("init");
    let tmpl = navfuse_ok(&["config", "init"]);
    let p = dir.join("t.toml");
    std::fs::write(&p, &tmpl).unwrap();
    assert!(navfuse_ok(&["config", "check", p.to_str().unwrap()]).contains(": ok"));
    // Issue 25, item 10: the header says which grade the values are, and that a file
    // without [imu] gets the built-in MEMS defaults (which differ).
    let (header, body) = tmpl.split_once("\n\n").expect("a header paragraph");
    assert!(
        header.contains("tactical-grade") && header.contains("built-in consumer-MEMS defaults"),
        "{header}"
    );
    // Uncommenting every line below the header must still be a valid config: the template
    // names real keys.
    let all: String = body
        .lines()
        .map(|l| l.strip_prefix("# ").unwrap_or(l))
        .collect::<Vec<_>>()
        .join("\n");
    let q = dir.join("all.toml");
    std::fs::write(&q, all).unwrap();
    let out = navfuse_ok(&["config", "check", q.to_str().unwrap()]);
    assert!(
        out.contains("error states: 21") && out.contains("initial state: given"),
        "{out}"
    );
}

#[test]
fn config_check_reports_the_key_and_line() {
    let dir = scratch("check");
    let p = dir.join("bad.toml");
    std::fs::write(&p, format!("{IMU}[gnss]\ndelay_s = 9\n")).unwrap();
    let o = navfuse(&["config", "check", p.to_str().unwrap()]);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr.contains("bad.toml:9")
            && o.stderr.contains("delay_s")
            && o.stderr.contains("[0, 2]"),
        "{}",
        o.stderr
    );
}

/// Issue 19: keys that several sections share are reported at their own section's line,
/// however the file writes its headers and keys (the line comes from the TOML parser's
/// spans, not from searching the text for the key).
#[test]
fn a_key_shared_by_sections_is_reported_at_its_own_line() {
    let initial = "[initial]\nlat_deg = 30\nlon_deg = 114\nheight_m = 20\nroll_deg = 0\n\
                   pitch_deg = 0\nyaw_deg = 0\npos_std_m = [1, 1, 1]\n";
    // IMU has 7 lines; [initial] 8-15, [odometer] 16-17, [ gnss ] 18, its keys 19 and 20.
    let text = format!(
        "{IMU}{initial}[odometer]\nlever_arm_m = [0, 0, 0]\n[ gnss ]  # antenna\n\
         lever_arm_m = [0, 0, 0.5]\n\"pos_std_m\" = [1, 1, 0]\n"
    );
    check(
        &text,
        &[
            "bad.toml:20: `gnss.pos_std_m` = [1.0, 1.0, 0.0]",
            "[0.0001, 10000]",
        ],
    );
    let text = text.replace("[0, 0, 0.5]", "[0, 0, 500]");
    check(&text, &["bad.toml:19: `gnss.lever_arm_m`", "[-100, 100]"]);
}
