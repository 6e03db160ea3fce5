//! Issue 25: never destroy or fake a user's result. An output that is an input (by path, by
//! symlink or by hard link) is refused before anything is written; a run that produces no
//! navigation solution exits non-zero with the reason and leaves no output file (nor a
//! temporary one).

mod common;
use common::*;
use std::path::{Path, PathBuf};

const IMU_CFG: &str = "[imu]\ngyro_arw_deg_per_sqrt_h = 0.3\naccel_vrw_mps_per_sqrt_h = 0.1\ngyro_bias_std_dph = 10\ngyro_bias_corr_time_s = 100\naccel_bias_std_mps2 = 0.05\naccel_bias_corr_time_s = 100\n";
const INITIAL: &str = "[initial]\nlat_deg = 37.4\nlon_deg = -122.1\nheight_m = 30\nroll_deg = 0\npitch_deg = 0\nyaw_deg = 30\n";

struct Set {
    dir: Scratch,
    cfg: PathBuf,
    imu: PathBuf,
    gnss: PathBuf,
}

/// 5 s level and at rest, as CSV; the config with `[initial]` when `initial`.
fn set(name: &str, initial: bool) -> Set {
    let dir = scratch(name);
    let cfg = dir.join("c.toml");
    let text = if initial {
        format!("{IMU_CFG}{INITIAL}")
    } else {
        IMU_CFG.to_string()
    };
    std::fs::write(&cfg, text).expect("write config");
    let mut imu = String::from("t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n");
    for k in 0..500 {
        imu.push_str(&format!("{:.2},0,0,0,0,0,-9.79931\n", k as f64 * 0.01));
    }
    let imu_p = dir.join("imu.csv");
    std::fs::write(&imu_p, imu).expect("write imu");
    let mut gnss = String::from("t_s,lat_deg,lon_deg,height_m,std_n,std_e,std_d\n");
    for k in 0..5 {
        gnss.push_str(&format!("{k}.0,37.4,-122.1,30,1,1,2\n"));
    }
    let gnss_p = dir.join("gnss.csv");
    std::fs::write(&gnss_p, gnss).expect("write gnss");
    Set {
        dir,
        cfg,
        imu: imu_p,
        gnss: gnss_p,
    }
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// `navfuse COMMAND --config --imu --gnss --out OUT EXTRA...`
fn replay_to(command: &str, st: &Set, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        command,
        "-q",
        "--config",
        s(&st.cfg),
        "--imu",
        s(&st.imu),
        "--gnss",
        s(&st.gnss),
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    navfuse(&args)
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("scratch dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Every file of `dir` with its bytes, to show that nothing changed.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    listing(dir)
        .into_iter()
        .map(|n| {
            let b = std::fs::read(dir.join(&n)).unwrap_or_default();
            (n, b)
        })
        .collect()
}

fn assert_refused(o: &Output, want: &[&str]) {
    assert_eq!(
        o.code,
        Some(1),
        "stdout:\n{}\nstderr:\n{}",
        o.stdout,
        o.stderr
    );
    for w in want {
        assert!(o.stderr.contains(w), "no {w:?} in:\n{}", o.stderr);
    }
}

#[cfg(unix)]
#[test]
fn issue_25_replay_out_equal_to_an_input_is_refused() {
    let st = set("out-is-input", true);
    let odo = st.dir.join("odo.csv");
    std::fs::write(&odo, "t_s,speed_mps\n0,0\n1,0\n").expect("write odo");
    // The input itself, a symlink to it, a hard link to it, and a path through `..`.
    std::os::unix::fs::symlink(&st.gnss, st.dir.join("gnss-link.csv")).expect("symlink");
    std::fs::hard_link(&st.cfg, st.dir.join("cfg-hard.toml")).expect("hard link");
    std::fs::create_dir(st.dir.join("sub")).expect("mkdir");
    let before = snapshot(&st.dir);
    let cases: [(PathBuf, &str); 5] = [
        (st.imu.clone(), "--imu"),
        (st.dir.join("gnss-link.csv"), "--gnss"),
        (st.dir.join("cfg-hard.toml"), "--config"),
        (st.dir.join("sub/../imu.csv"), "--imu"),
        (odo.clone(), "--odo"),
    ];
    for (out, flag) in &cases {
        let o = replay_to("replay", &st, out, &["--odo", s(&odo)]);
        assert_refused(&o, &["refusing to overwrite an input", flag]);
        assert_eq!(
            snapshot(&st.dir),
            before,
            "--out {}: files changed",
            out.display()
        );
    }
    // calibrate reads the same inputs (its --out is the --apply pass's solution).
    let o = replay_to("calibrate", &st, &st.imu, &["--apply"]);
    assert_refused(&o, &["refusing to overwrite an input", "--imu"]);
    assert_eq!(snapshot(&st.dir), before);
    // A drone log given as LOG is an input too (refused before the log is read).
    let log = st.dir.join("flight.ulg");
    std::fs::write(&log, b"not really a log").expect("write log");
    let before = snapshot(&st.dir);
    let o = navfuse(&["replay", "-q", s(&log), "--out", s(&log)]);
    assert_refused(&o, &["refusing to overwrite an input", "LOG"]);
    assert_eq!(snapshot(&st.dir), before);
    // A different file is fine.
    let o = replay_to("replay", &st, &st.dir.join("sol.csv"), &[]);
    assert!(o.ok, "{}", o.stderr);
}

#[cfg(unix)]
#[test]
fn issue_25_compare_report_and_track_outputs_equal_to_an_input_are_refused() {
    let dir = scratch("compare-out");
    let log = dir.join("flight.ulg");
    std::fs::write(&log, b"not really a log").expect("write log");
    std::fs::hard_link(&log, dir.join("hard.csv")).expect("hard link");
    let sol = dir.join("sol.csv");
    std::fs::write(&sol, "t_s,lat_deg,lon_deg,height_m\n0,37.4,-122.1,30\n").expect("write");
    std::os::unix::fs::symlink(&sol, dir.join("sol.geojson")).expect("symlink");
    let before = snapshot(&dir);
    let o = navfuse(&["compare", s(&log), "--out", s(&dir.join("hard.csv"))]);
    assert_refused(&o, &["--out", "refusing to overwrite an input"]);
    let o = navfuse(&["compare", s(&log), "--out-onboard", s(&log)]);
    assert_refused(&o, &["--out-onboard", "refusing to overwrite an input"]);
    let same = dir.join("x.csv");
    let o = navfuse(&[
        "compare",
        s(&log),
        "--out",
        s(&same),
        "--out-onboard",
        s(&same),
    ]);
    assert_refused(&o, &["are the same file"]);
    // The onboard estimate is CSV: a Parquet name is refused before the log is read.
    let o = navfuse(&[
        "compare",
        s(&log),
        "--out-onboard",
        s(&dir.join("onboard.parquet")),
    ]);
    assert_refused(&o, &["--out-onboard", "written as CSV"]);
    let o = navfuse(&["track", s(&sol), "--out", s(&dir.join("sol.geojson"))]);
    assert_refused(&o, &["refusing to overwrite an input", "SOLUTION"]);
    let o = navfuse(&[
        "report",
        s(&sol),
        "--out",
        s(&dir.join("r")),
        "--track",
        s(&dir.join("sol.geojson")),
    ]);
    assert_refused(&o, &["refusing to overwrite an input", "--track"]);
    assert_eq!(snapshot(&dir), before, "nothing written, nothing changed");
}

/// A failed run leaves neither the output nor its temporary file.
fn assert_nothing_left(dir: &Path) {
    let left: Vec<_> = listing(dir)
        .into_iter()
        .filter(|n| n.contains("sol.csv"))
        .collect();
    assert!(left.is_empty(), "output left behind: {left:?}");
}

#[test]
fn issue_25_all_gnss_excluded_without_initial_fails() {
    let st = set("no-fix", false);
    let out = st.dir.join("sol.csv");
    let o = replay_to("replay", &st, &out, &["--gnss-outage", "0:100"]);
    assert_refused(&o, &["no GNSS fix", "no [initial] position"]);
    assert_nothing_left(&st.dir);
}

#[test]
fn issue_25_alignment_never_completed_fails() {
    // 5 s at rest without [initial] is shorter than the static alignment needs.
    let st = set("no-align", false);
    let out = st.dir.join("sol.csv");
    let o = replay_to("replay", &st, &out, &[]);
    assert_refused(
        &o,
        &[
            "alignment never completed",
            "500 IMU samples",
            "the IMU data lasts 4.99 s, shorter than the 5 s at rest that levelling needs",
            "GNSS never showed the vehicle moving (fastest 0 m/s)",
        ],
    );
    assert_nothing_left(&st.dir);
}

/// Issue 25, item 8: "no usable IMU samples in the selected time span" was the message for an
/// unaligned run, a malformed file and a wrong format alike. Each cause has its own sentence,
/// and no sentence serves two causes.
#[test]
fn issue_25_each_no_solution_cause_has_its_own_message() {
    let header = "t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n";
    let rest = |seconds: usize| -> String {
        let mut t = String::from(header);
        for k in 0..seconds * 100 {
            t.push_str(&format!("{:.2},0,0,0,0,0,-9.79931\n", k as f64 * 0.01));
        }
        t
    };
    let mut garbage = String::from(header);
    for k in 0..50 {
        garbage.push_str(&format!("{k}.0,x,0,0,0,0,-9.8\n"));
    }
    // With a temperature column, no line of this CSV has the KF-GINS layout.
    let mut temp = String::from("t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,temp_c\n");
    for k in 0..500 {
        temp.push_str(&format!("{:.2},0,0,0,0,0,-9.79931,20\n", k as f64 * 0.01));
    }
    let mut tab = String::new();
    for k in 0..50 {
        tab.push_str(&format!("{:.2} 0 0 0 0 0 -0.098\n", k as f64 * 0.01));
    }
    // (case, IMU text, extra flags, with [initial], the sentence of its own)
    let cases: [(&str, String, &[&str], bool, &str); 6] = [
        (
            "span",
            rest(5),
            &["--start", "200"],
            true,
            "no IMU sample in the selected time span",
        ),
        (
            "format",
            temp,
            &["--format", "kf-gins"],
            true,
            "none of its 501 lines is an IMU record, but it starts with a header row as csv \
             files do: wrong format? give --format csv",
        ),
        ("format-other-way", tab, &["--format", "csv"], true, ""),
        (
            "malformed",
            garbage,
            &[],
            true,
            "the file is malformed: none of its 50 lines could be read as an IMU sample (first: ",
        ),
        (
            "empty",
            header.to_string(),
            &[],
            true,
            "the input holds no IMU sample",
        ),
        (
            "no-north",
            rest(30),
            &[],
            false,
            "the gyros are too noisy to find north at rest (gyrocompass yaw std",
        ),
    ];
    let own: Vec<&str> = cases
        .iter()
        .map(|c| c.4)
        .filter(|w| !w.is_empty())
        .collect();
    for (name, imu, extra, initial, want) in &cases {
        let st = set(&format!("cause-{name}"), *initial);
        std::fs::write(&st.imu, imu).expect("write imu");
        let out = st.dir.join("sol.csv");
        let o = replay_to("replay", &st, &out, extra);
        assert_eq!(o.code, Some(1), "{name}: {}\n{}", o.stdout, o.stderr);
        assert_nothing_left(&st.dir);
        if want.is_empty() {
            // A KF-GINS file read as CSV fails on its header, naming the file: not one of the
            // no-solution sentences.
            assert!(o.stderr.contains("imu.csv"), "{name}: {}", o.stderr);
            continue;
        }
        assert!(
            o.stderr.contains(want),
            "{name}: no {want:?} in:\n{}",
            o.stderr
        );
        for other in own.iter().filter(|w| *w != want) {
            assert!(
                !o.stderr.contains(other),
                "{name}: another cause's sentence {other:?} in:\n{}",
                o.stderr
            );
        }
        assert!(!o.stderr.contains("no usable IMU sample"), "{}", o.stderr);
    }
}

#[test]
fn issue_25_empty_time_span_fails_and_writes_nothing() {
    let st = set("span", true);
    let out = st.dir.join("sol.csv");
    let o = replay_to("replay", &st, &out, &["--start", "200", "--end", "100"]);
    assert_refused(&o, &["--start 200 is not before --end 100"]);
    assert_nothing_left(&st.dir);
    let o = replay_to("replay", &st, &out, &["--start", "200"]);
    assert_refused(
        &o,
        &[
            "no IMU sample in the selected time span (--start 200 .. --end -)",
            "the input's IMU samples cover 0.000 .. 4.990 s",
        ],
    );
    assert_nothing_left(&st.dir);
}

#[test]
fn issue_25_wrong_format_fails_and_writes_nothing() {
    // A CSV set with a temperature column, read as KF-GINS text: no line is an IMU record.
    let st = set("format", true);
    let mut text = String::from("t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,temp_c\n");
    for k in 0..500 {
        text.push_str(&format!("{:.2},0,0,0,0,0,-9.79931,20\n", k as f64 * 0.01));
    }
    std::fs::write(&st.imu, text).expect("write imu");
    let out = st.dir.join("sol.csv");
    let o = replay_to("replay", &st, &out, &["--format", "kf-gins"]);
    assert_refused(
        &o,
        &[
            "read as kf-gins, none of its 501 lines is an IMU record",
            "header row",
            "give --format csv",
        ],
    );
    assert_nothing_left(&st.dir);
    // Read as what it is, it runs.
    let o = replay_to("replay", &st, &out, &["--format", "csv"]);
    assert!(o.ok, "{}", o.stderr);
}

#[test]
fn issue_25_garbage_kfgins_gnss_is_an_error() {
    let dir = scratch("garbage-gnss");
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, format!("{IMU_CFG}{INITIAL}")).expect("write config");
    let imu = dir.join("imu.txt");
    let mut text = String::new();
    for k in 0..500 {
        text.push_str(&format!("{:.2} 0 0 0 0 0 -0.0979931\n", k as f64 * 0.01));
    }
    std::fs::write(&imu, text).expect("write imu");
    let gnss = dir.join("gnss.txt");
    let garbage: String = (0..70).map(|k| format!("{k} xx {}\n", k * 3)).collect();
    std::fs::write(&gnss, garbage).expect("write gnss");
    let out = dir.join("sol.csv");
    let o = navfuse(&[
        "replay",
        "-q",
        "--config",
        s(&cfg),
        "--imu",
        s(&imu),
        "--gnss",
        s(&gnss),
        "--out",
        s(&out),
    ]);
    assert_refused(
        &o,
        &[
            "gnss.txt",
            "no GNSS epoch could be read",
            "70 lines skipped",
        ],
    );
    assert_nothing_left(&dir);
}

#[test]
fn issue_25_out_rate_is_capped_at_the_imu_rate() {
    let st = set("out-rate", true);
    let out = st.dir.join("sol.csv");
    let o = replay_to("replay", &st, &out, &["--out-rate", "1e9"]);
    assert!(o.ok, "{}", o.stderr);
    assert!(
        o.stdout.contains(
            "warning: --out-rate 1000000000 Hz is above the IMU rate (measured on the file's \
             first samples): rows at the IMU rate, 100.000 Hz"
        ),
        "{}",
        o.stdout
    );
    let rows: f64 = summary_line(&o.stdout, "solution rows")
        .parse()
        .expect("a count");
    assert!(rows <= 500.0, "{rows} rows from 500 IMU samples");
    // At the IMU rate: no warning.
    let o = replay_to("replay", &st, &out, &["--out-rate", "100"]);
    assert!(
        o.ok && !o.stdout.contains("warning: --out-rate"),
        "{}",
        o.stdout
    );
}

/// A replay interrupted by SIGINT or SIGTERM (its IMU input a pipe that never ends) exits
/// 130 and leaves neither the solution nor its `.sol.csv.PID.tmp`.
#[cfg(unix)]
#[test]
fn issue_25_interrupted_replay_leaves_no_temporary_file() {
    use std::io::Write;
    use std::time::{Duration, Instant};
    for signal in ["INT", "TERM"] {
        let st = set(&format!("signal-{signal}"), true);
        let fifo = st.dir.join("imu-pipe.csv");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("mkfifo");
        assert!(made.success());
        // Held open for reading and writing, the pipe never ends and never refuses a write.
        // It starts with a comment line (the input's first bytes are read once on their own
        // to look for gzip).
        let mut pipe = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&fifo)
            .expect("open pipe");
        let mut text = String::from("#\nt_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n");
        for k in 0..300 {
            text.push_str(&format!("{:.2},0,0,0,0,0,-9.79931\n", k as f64 * 0.01));
        }
        pipe.write_all(text.as_bytes()).expect("write pipe");
        pipe.flush().expect("flush pipe");
        let out = st.dir.join("sol.csv");
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_navfuse"))
            .args([
                "replay",
                "-q",
                "--format",
                "csv",
                "--config",
                s(&st.cfg),
                "--imu",
                s(&fifo),
                "--gnss",
                s(&st.gnss),
                "--out",
                s(&out),
            ])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn navfuse");
        let tmp = format!(".sol.csv.{}.tmp", child.id());
        let deadline = Instant::now() + Duration::from_secs(20);
        while !st.dir.join(&tmp).exists() {
            assert!(Instant::now() < deadline, "no {tmp} appeared");
            std::thread::sleep(Duration::from_millis(20));
        }
        // Let the replay reach the end of what was written and wait on the pipe.
        std::thread::sleep(Duration::from_millis(300));
        let killed = std::process::Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(child.id().to_string())
            .status()
            .expect("kill");
        assert!(killed.success());
        let o = child.wait_with_output().expect("wait navfuse");
        drop(pipe);
        assert_eq!(
            o.status.code(),
            Some(130),
            "SIG{signal}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_nothing_left(&st.dir);
    }
}

/// `run` with serial ports that do not exist: exit 1 naming each port and the OS error, and
/// no NaN in the status lines or the summary.
#[test]
fn issue_25_live_run_without_a_solution_fails_naming_the_port() {
    let st = set("live-missing", false);
    let live = st.dir.join("live.toml");
    let imu_port = st.dir.join("no-such-imu-port");
    let gnss_port = st.dir.join("no-such-gnss-port");
    std::fs::write(
        &live,
        format!(
            "[sources.imu_serial]\nport = {:?}\nbaud = 115200\n\n[sources.gnss_nmea]\nport = {:?}\nbaud = 9600\n\n[sinks]\ncsv = {:?}\n",
            s(&imu_port),
            s(&gnss_port),
            s(&st.dir.join("live.csv"))
        ),
    )
    .expect("write live config");
    // The solution of an earlier run under the same name must survive a run that has none.
    let earlier = "time_s,lat_deg\n1.0,47.0\n";
    std::fs::write(st.dir.join("live.csv"), earlier).expect("write earlier solution");
    let o = navfuse(&[
        "run",
        "--config",
        s(&st.cfg),
        "--live",
        s(&live),
        "--duration-s",
        "1.5",
    ]);
    assert_eq!(
        o.code,
        Some(1),
        "stdout:\n{}\nstderr:\n{}",
        o.stdout,
        o.stderr
    );
    for want in [
        "produced no navigation solution",
        "no-such-imu-port",
        "no-such-gnss-port",
        "No such file",
    ] {
        assert!(o.stderr.contains(want), "no {want:?} in:\n{}", o.stderr);
    }
    for text in [&o.stdout, &o.stderr] {
        assert!(!text.contains("NaN"), "NaN printed:\n{text}");
    }
    let after = std::fs::read_to_string(st.dir.join("live.csv")).expect("earlier solution");
    assert_eq!(
        after, earlier,
        "a run without a solution replaced the earlier file"
    );
}

/// Issue 19: a MAVLink recording played back as the link ends the run by itself; a recording
/// that would overwrite the tlog being played is refused before anything is written; a tlog
/// without a single frame is a run without a solution (exit 1), not a hang.
#[test]
fn live_tlog_playback_refuses_to_record_onto_itself_and_ends_by_itself() {
    let st = set("live-tlog", false);
    let tlog = st.dir.join("flight.tlog");
    std::fs::write(&tlog, b"not a telemetry log at all, only text\n").expect("write tlog");
    let live = |record: &Path| {
        let p = st.dir.join("play.toml");
        std::fs::write(
            &p,
            format!(
                "[sources.mavlink]\nconnection = \"tlog:{}\"\nrecord_tlog = {:?}\n\n[sinks]\ncsv = {:?}\n",
                s(&tlog),
                s(record),
                s(&st.dir.join("live.csv"))
            ),
        )
        .expect("write live config");
        p
    };
    let before = snapshot(&st.dir);
    let p = live(&tlog);
    let o = navfuse(&["run", "--config", s(&st.cfg), "--live", s(&p)]);
    assert_refused(&o, &["record_tlog", "refusing to overwrite an input"]);
    let mut after = snapshot(&st.dir);
    after.retain(|(n, _)| n != "play.toml");
    let mut before = before;
    before.retain(|(n, _)| n != "play.toml");
    assert_eq!(before, after, "a refused run changed a file");

    let p = live(&st.dir.join("again.tlog"));
    let o = navfuse(&[
        "run",
        "--config",
        s(&st.cfg),
        "--live",
        s(&p),
        "--duration-s",
        "60",
    ]);
    assert_eq!(
        o.code,
        Some(1),
        "stdout:\n{}\nstderr:\n{}",
        o.stdout,
        o.stderr
    );
    assert!(o.stdout.contains("all sources ended"), "{}", o.stdout);
    assert!(
        o.stderr.contains("produced no navigation solution"),
        "{}",
        o.stderr
    );
    assert!(
        !st.dir.join("again.tlog").exists(),
        "an empty recording was made"
    );
    assert!(
        !st.dir.join("live.csv").exists(),
        "a solution file without rows"
    );
}

/// `evaluate` of a solution with a NaN row scores the finite rows and says how many it
/// skipped, instead of printing `rms NaN m`.
#[test]
fn issue_25_evaluate_skips_non_finite_rows() {
    let st = set("evaluate-nan", true);
    let sol = st.dir.join("sol.csv");
    let o = replay_to("replay", &st, &sol, &["--out-rate", "10"]);
    assert!(o.ok, "{}", o.stderr);
    let nan = st.dir.join("nan.csv");
    copy_csv(&sol, &nan, |i, cells| {
        if i == 10 {
            cells[1] = "NaN".into();
        }
        true
    });
    let truth = st.dir.join("truth.csv");
    let mut text =
        String::from("t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,roll_deg,pitch_deg,yaw_deg\n");
    for k in 0..50 {
        text.push_str(&format!(
            "{:.1},37.4,-122.1,30,0,0,0,0,0,30\n",
            k as f64 * 0.1
        ));
    }
    std::fs::write(&truth, text).expect("write truth");
    let o = navfuse(&["evaluate", "--solution", s(&nan), "--truth", s(&truth)]);
    assert!(o.ok, "{}", o.stderr);
    assert!(o.stdout.contains("rms"), "{}", o.stdout);
    assert!(!o.stdout.contains("NaN"), "NaN printed:\n{}", o.stdout);
    // A row without a finite position is the reader's to skip (as report's is), and named.
    assert!(
        o.stderr.contains("1 unreadable rows skipped")
            && o.stderr.contains("lat_deg is not finite"),
        "{}",
        o.stderr
    );
    // A gap outside the data has no maximum (before: `max horizontal 0.0000 m over 0 epochs`).
    let o = navfuse(&[
        "evaluate",
        "--solution",
        s(&sol),
        "--truth",
        s(&truth),
        "--gaps",
        "100:10",
        "--gaps",
        "1:2",
    ]);
    assert!(o.ok, "{}", o.stderr);
    assert!(
        o.stdout
            .contains("gap 100:10: no reference epoch in the window (outside the scored data)"),
        "{}",
        o.stdout
    );
    assert!(o.stdout.contains("gap 1:2: max horizontal"), "{}", o.stdout);
    assert!(!o.stdout.contains("over 0 epochs"), "{}", o.stdout);
    // A cut solution of three rows: no innovations to judge, and no `mean/dof NaN` either.
    let cut = st.dir.join("cut.csv");
    copy_csv(&sol, &cut, |i, _| i < 3);
    let o = navfuse(&["evaluate", "--solution", s(&cut), "--truth", s(&truth)]);
    assert!(o.ok, "{}", o.stderr);
    assert!(o.stdout.contains("too few"), "{}", o.stdout);
    assert!(!o.stdout.contains("NaN"), "NaN printed:\n{}", o.stdout);
}
