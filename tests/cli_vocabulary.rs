//! Issue 25, items 9 and 10: one vocabulary across commands (the same flag for the same
//! concept in every `--help`, old names still accepted), `-q/--quiet` everywhere, one policy
//! for missing output directories, `calibrate --out` only with `--apply` and no
//! non-significant estimate offered for pasting, small values printed faithfully, and a cut
//! log said in every summary.

mod common;
use common::*;
use std::path::{Path, PathBuf};

/// Every command and subcommand, as given on the command line.
const COMMANDS: &[&[&str]] = &[
    &["replay"],
    &["evaluate"],
    &["info"],
    &["compare"],
    &["config", "check"],
    &["config", "init"],
    &["baseline"],
    &["simulate"],
    &["report"],
    &["track"],
    &["allan"],
    &["calibrate"],
    &["run"],
];

fn help(cmd: &[&str]) -> String {
    let mut args = cmd.to_vec();
    args.push("--help");
    navfuse_ok(&args)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// The flags a `--help` lists (`--name`), in order.
fn flags(text: &str) -> Vec<String> {
    text.split_whitespace()
        .filter_map(|w| {
            let w = w.trim_end_matches(',');
            w.strip_prefix("--")
                .filter(|n| n.chars().next().is_some_and(|c| c.is_ascii_lowercase()))
                .map(|n| {
                    let n: String = n
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                        .collect();
                    format!("--{n}")
                })
        })
        .collect()
}

#[test]
fn issue_25_every_help_uses_the_canonical_flag_names() {
    // The old names of the shared concepts: hidden aliases, never listed.
    let old = ["--truth", "--truth-format", "--gaps"];
    for cmd in COMMANDS {
        let text = help(cmd);
        let listed = flags(&text);
        for o in old {
            assert!(
                !listed.iter().any(|f| f == o),
                "{cmd:?} --help lists the old name {o}:\n{text}"
            );
        }
        assert!(
            text.contains("-q, --quiet"),
            "{cmd:?} --help has no -q/--quiet:\n{text}"
        );
        // --out is a file, --out-dir a directory, in every command.
        for line in text.lines() {
            let l = line.trim_start();
            if l.starts_with("--out <") {
                assert!(l.starts_with("--out <FILE>"), "{cmd:?}: {line}");
            }
            if l.starts_with("--out-dir") {
                assert!(l.starts_with("--out-dir <DIR>"), "{cmd:?}: {line}");
            }
        }
    }
    // The reference trajectory, its format and the outage windows carry one name each.
    for (cmd, want) in [
        (
            "evaluate",
            &[
                "--reference <FILE>",
                "--reference-format",
                "--gnss-outage <START:DURATION>",
            ][..],
        ),
        ("report", &["--reference <FILE>", "--reference-format"][..]),
        (
            "baseline",
            &["--reference <FILE>", "--gnss-outage <START:DURATION>"][..],
        ),
        (
            "replay",
            &[
                "--gnss-outage <START:DURATION>",
                "--out <FILE>",
                "--out-dir <DIR>",
            ][..],
        ),
        (
            "calibrate",
            &["--gnss-outage <START:DURATION>", "--out <FILE>"][..],
        ),
        ("simulate", &["--out-dir <DIR>"][..]),
        ("allan", &["--out-dir <DIR>"][..]),
        ("report", &["--out-dir <DIR>"][..]),
    ] {
        let text = help(&[cmd]);
        for w in want {
            assert!(text.contains(w), "{cmd} --help has no {w}:\n{text}");
        }
    }
}

/// 30 s level and at rest with an `[initial]` state, as CSV.
struct Set {
    dir: common::Scratch,
    cfg: PathBuf,
    imu: PathBuf,
    gnss: PathBuf,
    truth: PathBuf,
}

fn set(name: &str) -> Set {
    let dir = scratch(name);
    let cfg = dir.join("c.toml");
    std::fs::write(
        &cfg,
        "[imu]\ngyro_arw_deg_per_sqrt_h = 0.3\naccel_vrw_mps_per_sqrt_h = 0.1\n\
         gyro_bias_std_dph = 10\ngyro_bias_corr_time_s = 100\naccel_bias_std_mps2 = 0.05\n\
         accel_bias_corr_time_s = 100\n[initial]\nlat_deg = 37.4\nlon_deg = -122.1\n\
         height_m = 30\nroll_deg = 0\npitch_deg = 0\nyaw_deg = 30\n",
    )
    .expect("write config");
    let mut imu = String::from("t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n");
    for k in 0..3000 {
        imu.push_str(&format!("{:.2},0,0,0,0,0,-9.79931\n", k as f64 * 0.01));
    }
    let mut gnss = String::from("t_s,lat_deg,lon_deg,height_m,std_n,std_e,std_d\n");
    let mut truth =
        String::from("t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,roll_deg,pitch_deg,yaw_deg\n");
    for k in 0..30 {
        gnss.push_str(&format!("{k}.0,37.4,-122.1,30,1,1,2\n"));
        truth.push_str(&format!("{k}.0,37.4,-122.1,30,0,0,0,0,0,30\n"));
    }
    let (imu_p, gnss_p, truth_p) = (
        dir.join("imu.csv"),
        dir.join("gnss.csv"),
        dir.join("truth.csv"),
    );
    std::fs::write(&imu_p, imu).expect("write imu");
    std::fs::write(&gnss_p, gnss).expect("write gnss");
    std::fs::write(&truth_p, truth).expect("write truth");
    Set {
        dir,
        cfg,
        imu: imu_p,
        gnss: gnss_p,
        truth: truth_p,
    }
}

fn replay_args<'a>(st: &'a Set, command: &'a str) -> Vec<&'a str> {
    vec![
        command,
        "-q",
        "--config",
        s(&st.cfg),
        "--imu",
        s(&st.imu),
        "--gnss",
        s(&st.gnss),
    ]
}

/// The old names (`evaluate --truth/--truth-format/--gaps`, `--out DIR` where a directory
/// is written) still work and give what the canonical names give.
#[test]
fn issue_25_old_flag_names_are_accepted_as_aliases() {
    let st = set("aliases");
    let sol = st.dir.join("sol.csv");
    let mut a = replay_args(&st, "replay");
    a.extend([
        "--out",
        s(&sol),
        "--out-rate",
        "10",
        "--gnss-outage",
        "10:5",
    ]);
    navfuse_ok(&a);
    let new = navfuse_ok(&[
        "evaluate",
        "--solution",
        s(&sol),
        "--reference",
        s(&st.truth),
        "--reference-format",
        "csv",
        "--gnss-outage",
        "10:5",
    ]);
    let old = navfuse_ok(&[
        "evaluate",
        "--solution",
        s(&sol),
        "--truth",
        s(&st.truth),
        "--truth-format",
        "csv",
        "--gaps",
        "10:5",
    ]);
    assert_eq!(new, old);
    assert!(new.contains("gap 10:5: max horizontal"), "{new}");
    // Directories: --out is the old name of --out-dir.
    for (flag, dir) in [("--out-dir", "r-new"), ("--out", "r-old")] {
        let d = st.dir.join(dir);
        navfuse_ok(&[
            "report",
            "-q",
            s(&sol),
            flag,
            s(&d),
            "--truth",
            s(&st.truth),
        ]);
        assert!(d.join("report.html").is_file(), "report {flag}");
    }
    // allan needs noise (a noiseless recording is a separate defect of the Allan fit).
    let noisy = st.dir.join("noisy.csv");
    let mut text = String::from("t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n");
    let mut x: u64 = 7;
    let mut draw = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1e-3
    };
    for k in 0..3000 {
        let v: Vec<f64> = (0..6).map(|_| draw()).collect();
        text.push_str(&format!(
            "{:.2},{},{},{},{},{},{}\n",
            k as f64 * 0.01,
            v[0],
            v[1],
            v[2],
            v[3],
            v[4],
            v[5] - 9.79931
        ));
    }
    std::fs::write(&noisy, text).expect("test I/O");
    for (flag, dir) in [("--out-dir", "a-new"), ("--out", "a-old")] {
        let d = st.dir.join(dir);
        navfuse_ok(&["allan", "-q", s(&noisy), flag, s(&d)]);
        assert!(d.join("imu-noise.toml").is_file(), "allan {flag}");
    }
    for (flag, dir) in [("--out-dir", "s-new"), ("--out", "s-old")] {
        let d = st.dir.join(dir);
        navfuse_ok(&[
            "simulate",
            "-q",
            "--scenario",
            "static",
            "--duration-s",
            "5",
            flag,
            s(&d),
        ]);
        assert!(d.join("imu.csv").is_file(), "simulate {flag}");
    }
}

/// `-q` is accepted by every command, before or after the command name.
#[test]
fn issue_25_quiet_on_every_command() {
    for cmd in COMMANDS {
        for at_end in [true, false] {
            let mut args: Vec<&str> = if at_end { cmd.to_vec() } else { vec!["-q"] };
            if at_end {
                args.push("-q");
            } else {
                args.extend_from_slice(cmd);
            }
            // Without its required inputs a command fails on those (exit 2 from clap, or 1),
            // never on -q.
            let o = navfuse(&args);
            assert!(
                !o.stderr.contains("unexpected argument '-q'"),
                "{args:?}: {}",
                o.stderr
            );
        }
    }
    // And it silences the `wrote FILE` lines.
    let st = set("quiet");
    let sol = st.dir.join("sol.csv");
    let mut a = replay_args(&st, "replay");
    a.extend(["--out", s(&sol), "--out-rate", "10"]);
    navfuse_ok(&a);
    let d = st.dir.join("report");
    let loud = navfuse_ok(&["report", s(&sol), "--out-dir", s(&d)]);
    assert!(loud.contains("wrote "), "{loud}");
    let quiet = navfuse_ok(&["report", "-q", s(&sol), "--out-dir", s(&d)]);
    assert!(!quiet.contains("wrote "), "{quiet}");
}

/// A missing parent directory is created by replay as by report (it was an error in replay),
/// and a failed run leaves none behind.
#[test]
fn issue_25_missing_directories_are_created_the_same_way_everywhere() {
    let st = set("dirs");
    let sol = st.dir.join("new/deeper/sol.csv");
    let mut a = replay_args(&st, "replay");
    a.extend(["--out", s(&sol), "--out-rate", "10"]);
    navfuse_ok(&a);
    assert!(sol.is_file());
    let d = st.dir.join("new2/report");
    navfuse_ok(&["report", "-q", s(&sol), "--out-dir", s(&d)]);
    assert!(d.join("report.html").is_file());
    let t = st.dir.join("new3/track.geojson");
    navfuse_ok(&["track", "-q", s(&sol), "--out", s(&t)]);
    assert!(t.is_file());
    let c = st.dir.join("new4/cal.csv");
    let mut a = replay_args(&st, "calibrate");
    a.extend(["--out", s(&c), "--apply"]);
    navfuse_ok(&a);
    assert!(c.is_file());
    // A run that fails removes the directories it made.
    let bad = st.dir.join("new5/sub/sol.csv");
    let mut a = replay_args(&st, "replay");
    a.extend(["--out", s(&bad), "--start", "1000"]);
    let o = navfuse(&a);
    assert_eq!(o.code, Some(1), "{}", o.stderr);
    assert!(
        !st.dir.join("new5").exists(),
        "a failed run left its directory"
    );
}

/// `calibrate --out` without `--apply` is an error (it used to write the first pass); without
/// `--out` calibrate writes nothing; an estimate within 2 sigma of zero is marked and left
/// out of the snippet (a lever arm smaller than its own 1-sigma was offered for pasting).
#[test]
fn issue_25_calibrate_out_only_with_apply_and_no_insignificant_snippet() {
    let st = set("calibrate");
    let out = st.dir.join("cal.csv");
    let mut a = replay_args(&st, "calibrate");
    a.extend(["--out", s(&out)]);
    let o = navfuse(&a);
    assert_eq!(o.code, Some(1), "{}\n{}", o.stdout, o.stderr);
    assert!(o.stderr.contains("--apply"), "{}", o.stderr);
    assert!(!out.exists());
    let mut a = replay_args(&st, "calibrate");
    a.push("--apply");
    let o = navfuse(&a);
    assert_eq!(o.code, Some(1), "{}", o.stderr);
    assert!(o.stderr.contains("give --out"), "{}", o.stderr);
    let before: Vec<_> = std::fs::read_dir(&st.dir)
        .expect("test I/O")
        .map(|e| e.expect("test I/O").path())
        .collect();
    // At rest the lever arm is not observable: it stays within its prior sigma of zero.
    let text = navfuse_ok(&replay_args(&st, "calibrate"));
    let after: Vec<_> = std::fs::read_dir(&st.dir)
        .expect("test I/O")
        .map(|e| e.expect("test I/O").path())
        .collect();
    assert_eq!(before, after, "calibrate without --apply wrote a file");
    let lever = summary_line(&text, "calibration");
    assert!(lever.contains("gnss lever arm"), "{text}");
    assert!(lever.contains("not significant on x, y, z"), "{lever}");
    let snippet = text
        .split("# TOML: paste into the sensor setup\n")
        .nth(1)
        .unwrap_or_else(|| panic!("no snippet in:\n{text}"));
    let v: toml::Value = toml::from_str(snippet).expect("snippet is TOML");
    assert!(v["gnss"].get("lever_arm_m").is_none(), "{snippet}");
    assert!(snippet.contains("# lever_arm_m not offered"), "{snippet}");
}

/// `config check` printed 5e-5 m/s^2 as `0.0001` and 15 mGal as `0.0002`.
#[test]
fn issue_25_config_check_prints_small_values_faithfully() {
    let dir = scratch("small-values");
    for (key, want) in [
        ("accel_bias_std_mps2 = 5e-5", "std 5e-5 m/s^2"),
        ("accel_bias_std_mgal = 15", "std 1.5e-4 m/s^2"),
    ] {
        let p = dir.join("c.toml");
        std::fs::write(
            &p,
            format!(
                "[imu]\ngyro_arw_deg_per_sqrt_h = 0.003\naccel_vrw_mps_per_sqrt_h = 0.03\n\
                 gyro_bias_std_dph = 0.027\ngyro_bias_corr_time_s = 14400\n{key}\n\
                 accel_bias_corr_time_s = 14400\n"
            ),
        )
        .expect("test I/O");
        let out = navfuse_ok(&["config", "check", s(&p)]);
        assert!(out.contains(want), "no {want:?} in:\n{out}");
        assert!(
            out.contains("gyro bias: Gauss-Markov, std 0.027 deg/h"),
            "{out}"
        );
        for rounded in ["0.0001 ", "0.0002 ", "0.0000"] {
            assert!(!out.contains(rounded), "{rounded:?} in:\n{out}");
        }
    }
}

/// A cut log is said in the summary of replay, compare and a batch replay (only `info` said
/// it).
#[test]
fn issue_25_a_cut_log_is_said_in_every_summary() {
    let Some(data) = shared_data() else { return };
    let dir = scratch("cut-log");
    let full =
        std::fs::read(data.join("logs/px4_sitl_mission/px4_sitl_mission.ulg")).expect("test I/O");
    let logs = dir.join("logs");
    std::fs::create_dir(&logs).expect("test I/O");
    let cut = logs.join("cut.ulg");
    std::fs::write(&cut, &full[..full.len() * 7 / 10]).expect("test I/O");
    let want = "the log is cut: its last record is incomplete";
    let out = navfuse_ok(&["replay", "-q", s(&cut), "--out", s(&dir.join("sol.csv"))]);
    assert!(out.contains(want), "replay:\n{out}");
    let out = navfuse_ok(&["compare", "-q", s(&cut)]);
    assert!(out.contains(want), "compare:\n{out}");
    let o = navfuse(&["compare", "-q", "--json", s(&cut)]);
    assert!(
        o.ok && o.stderr.contains(want),
        "compare --json:\n{}",
        o.stderr
    );
    let out = navfuse_ok(&["replay", "-q", s(&logs), "--out-dir", s(&dir.join("batch"))]);
    assert!(
        out.contains(&format!("warning: {}: {want}", s(&cut))),
        "batch:\n{out}"
    );
    // The whole log says nothing of the kind.
    let whole = logs.join("whole.ulg");
    std::fs::write(&whole, &full).expect("test I/O");
    let out = navfuse_ok(&["replay", "-q", s(&whole), "--out", s(&dir.join("w.csv"))]);
    assert!(!out.contains(want), "{out}");
}
