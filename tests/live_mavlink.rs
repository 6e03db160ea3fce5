//! `navfuse run` against an independent MAVLink implementation: pymavlink (installed from PyPI
//! into a venv under the cargo target dir) plays the drone_mems set as an autopilot over UDP on
//! 127.0.0.1, 20x faster than real time. The live solution must meet the drone_mems accuracy of
//! tests/gnss_ins_sim.rs, and the player must have seen navfuse's SET_MESSAGE_INTERVAL requests.
//! Bounded in time; the run stops by itself when the stream ends.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Wait for a child at most `limit`; kill it past that.
fn wait_bounded(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let end = Instant::now() + limit;
    loop {
        match child.try_wait() {
            Ok(Some(s)) => return Some(s),
            Ok(None) if Instant::now() < end => std::thread::sleep(Duration::from_millis(50)),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
        }
    }
}

/// A venv with pymavlink (made once per target dir), or why not.
fn pymavlink_python() -> Result<PathBuf, String> {
    python_venv("pymavlink-venv", "pymavlink", &["pymavlink"])
}

/// A free loopback UDP port.
fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("free port")
        .port()
}

/// A live file at `path`: the MAVLink source on `connection` asking 200 Hz IMU and 5 Hz GNSS
/// (`extra`: more lines of that table), the reorder window, the CSV sink at 10 Hz.
fn mavlink_live(
    path: &Path,
    connection: &str,
    max_frames_per_s: f64,
    window_s: f64,
    extra: &str,
    csv: &Path,
) {
    std::fs::write(
        path,
        format!(
            "[sources.mavlink]\nconnection = \"{connection}\"\nimu_rate_hz = 200.0\n\
             gnss_rate_hz = 5.0\nmax_frames_per_s = {max_frames_per_s:?}\n{extra}\n\
             [merge]\nwindow_s = {window_s:?}\n\n[sinks]\ncsv = \"{}\"\nout_rate_hz = 10.0\n",
            csv.display()
        ),
    )
    .expect("live toml");
}

/// `navfuse run --config CFG --live LIVE ARGS...`, output piped.
fn spawn_run(cfg: &Path, live: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_navfuse"))
        .arg("run")
        .arg("--config")
        .arg(cfg)
        .arg("--live")
        .arg(live)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("navfuse run")
}

#[test]
fn pymavlink_drone_mems_over_udp_meets_the_offline_accuracy() {
    let Some(data) = shared_data() else { return };
    let set = data.join("gnss-ins-sim/drone_mems");
    let python = match pymavlink_python() {
        Ok(p) => p,
        Err(why) => {
            println!("skipped: {why}");
            return;
        }
    };
    let dir = scratch("pymavlink");
    let port = free_port();
    let sol = dir.join("sol.csv");
    let live = dir.join("live.toml");
    // 20x real time: 4000 frames/s plus heartbeats.
    let udp = format!("udpin:127.0.0.1:{port}");
    mavlink_live(&live, &udp, 20000.0, 0.2, "", &sol);
    let cfg = config("gnss-ins-sim-drone-mems.toml");
    let mut run = spawn_run(&cfg, &live, &["--idle-stop-s", "3", "--duration-s", "120"]);
    // Let it bind before the player starts.
    std::thread::sleep(Duration::from_millis(500));
    let script = repo().join("tests/scripts/stream_mavlink.py");
    let player = Command::new(&python)
        .arg(&script)
        .arg("--data")
        .arg(&set)
        .args([
            "--port",
            &port.to_string(),
            "--speed",
            "20",
            "--max-wall-s",
            "60",
        ])
        .output()
        .expect("player");
    let status = wait_bounded(&mut run, Duration::from_secs(60));
    let out = run.wait_with_output().expect("navfuse output");
    let summary = String::from_utf8_lossy(&out.stdout);
    println!("{summary}");
    assert!(
        player.status.success(),
        "player: {}",
        String::from_utf8_lossy(&player.stderr)
    );
    assert!(
        status.is_some_and(|s| s.success()),
        "navfuse run: {status:?} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(
        String::from_utf8_lossy(&player.stdout)
            .lines()
            .last()
            .expect("player report"),
    )
    .expect("player JSON");
    println!("player: {report}");
    let intervals = report["set_message_interval"]
        .as_array()
        .expect("intervals")
        .clone();
    let asked = |id: f64, us: f64| {
        intervals
            .iter()
            .any(|p| p[0].as_f64() == Some(id) && p[1].as_f64() == Some(us))
    };
    assert!(asked(105.0, 5000.0), "HIGHRES_IMU at 200 Hz: {intervals:?}");
    assert!(asked(24.0, 200_000.0), "GPS_RAW_INT at 5 Hz: {intervals:?}");
    assert_eq!(num(&report, &["sent", "HIGHRES_IMU"]), 57_500.0);
    // The link stays read while the filter is busy: when the reader itself ran the core, the
    // alignment's replay of its buffer left the socket unread and 400-440 datagrams (an IMU
    // gap of 1.5-2.2 s) were lost at this rate in a debug build.
    let received: f64 = summary
        .lines()
        .find_map(|l| l.strip_prefix("imu samples: "))
        .and_then(|n| n.trim().parse().ok())
        .expect("imu samples line");
    assert!(
        received >= 57_300.0,
        "{received} of 57500 IMU samples: {summary}"
    );
    // And navfuse took the player's COMMAND_ACKs: no fallback was needed.
    assert!(
        summary.contains("SET_MESSAGE_INTERVAL 2 sent, 2 accepted; REQUEST_DATA_STREAM 0 sent"),
        "{summary}"
    );

    // The accuracy asserted for the offline replay in tests/gnss_ins_sim.rs.
    let s = evaluate(&sol, &set.join("truth.csv"), &["--start", "60"]);
    let h = num(&s, &["horizontal_m", "rms"]);
    let last = evaluate(&sol, &set.join("truth.csv"), &["--start", "200"]);
    let ab: Vec<f64> = (0..3)
        .map(|i| num(&last, &["accel_bias_mps2", &i.to_string(), "rms"]))
        .collect();
    println!(
        "pymavlink drone_mems live: horizontal rms {h:.3} m, accel-bias error after 200 s {ab:?}"
    );
    assert!(h <= 0.40, "horizontal rms {h}");
    assert!(ab.iter().all(|x| *x <= 2e-3), "{ab:?}");
    assert_no_nan(&sol);
}

/// Issue 19: the autopilot reboots 100 s into the flight (its clock starts again at 0.5 s while
/// the vehicle flies on). The live session closes the first segment, starts a second one that
/// aligns again in flight and navigates on. The bytes the session received, played back as its
/// link (`connection = "tlog:FILE"`), give the live solution to the row: replay and live
/// differ only in the link.
#[test]
fn an_autopilot_reboot_mid_stream_starts_a_new_segment_as_the_replay_does() {
    let Some(data) = shared_data() else { return };
    let set = data.join("gnss-ins-sim/drone_mems");
    let python = match pymavlink_python() {
        Ok(p) => p,
        Err(why) => {
            println!("skipped: {why}");
            return;
        }
    };
    let dir = scratch("pymavlink-reboot");
    let port = free_port();
    let sol = dir.join("live.csv");
    let tlog = dir.join("stream.tlog");
    let recorded = dir.join("received.tlog");
    let live = dir.join("live.toml");
    // A wide reorder window and no frame limit: nothing of the stream may be dropped, or the
    // two runs would see different samples.
    let udp = format!("udpin:127.0.0.1:{port}");
    let record = format!("record_tlog = \"{}\"\n", recorded.display());
    mavlink_live(&live, &udp, 100000.0, 0.5, &record, &sol);
    let cfg = config("gnss-ins-sim-drone-mems.toml");
    let mut run = spawn_run(&cfg, &live, &["--idle-stop-s", "3", "--duration-s", "120"]);
    std::thread::sleep(Duration::from_millis(500));
    let player = Command::new(&python)
        .arg(repo().join("tests/scripts/stream_mavlink.py"))
        .arg("--data")
        .arg(&set)
        .args(["--port", &port.to_string(), "--speed", "5"])
        .args(["--max-wall-s", "60", "--reboot-at-s", "100", "--tlog"])
        .arg(&tlog)
        .output()
        .expect("player");
    let status = wait_bounded(&mut run, Duration::from_secs(90));
    let out = run.wait_with_output().expect("navfuse output");
    let summary = String::from_utf8_lossy(&out.stdout).to_string();
    println!("{summary}");
    assert!(
        player.status.success(),
        "player: {}",
        String::from_utf8_lossy(&player.stderr)
    );
    assert!(
        status.is_some_and(|s| s.success()),
        "navfuse run: {status:?} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        summary.contains("segments: 2 (the recording clock restarted)"),
        "{summary}"
    );
    assert!(
        !summary.contains("arrived too late"),
        "the live run dropped samples: {summary}"
    );
    assert_no_nan(&sol);

    // Both segments navigate: rows of the second clock, aligned, and the first boot as
    // accurate as the offline replay's bound (tests/gnss_ins_sim.rs) over its own span.
    let text = std::fs::read_to_string(&sol).expect("live solution");
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let restart = rows
        .windows(2)
        .position(|p| p[1][0].parse::<f64>().unwrap() < p[0][0].parse::<f64>().unwrap() - 10.0)
        .expect("the solution restarts its time");
    let second = &rows[restart + 1..];
    let status_col = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "status")
        .expect("status column");
    let nav = second
        .iter()
        .filter(|r| r[status_col] == "nominal" || r[status_col] == "degraded")
        .count();
    println!(
        "live: {} rows before the reboot, {} after ({nav} navigating)",
        restart + 1,
        second.len()
    );
    assert!(
        nav as f64 >= 0.8 * second.len() as f64,
        "{nav} of {}",
        second.len()
    );
    // The first boot's rows alone (the second clock's times overlap them).
    let first_boot = dir.join("first.csv");
    let keep: Vec<&str> = text.lines().take(restart + 2).collect();
    std::fs::write(&first_boot, keep.join("\n") + "\n").expect("first boot rows");
    let first = evaluate(
        &first_boot,
        &set.join("truth.csv"),
        &["--start", "60", "--end", "100"],
    );
    let h = num(&first, &["horizontal_m", "rms"]);
    println!("first boot 60-100 s: horizontal rms {h:.3} m");
    assert!(h <= 0.40, "horizontal rms {h}");

    // The second boot's rows on the data's clock (the reboot set it to 0.5 s at 100 s): the
    // session aligned again in flight and navigates as well as the first boot did.
    let second_boot = dir.join("second.csv");
    let mut lines = vec![text.lines().next().unwrap().to_string()];
    for r in second {
        let mut r: Vec<String> = r.iter().map(|x| x.to_string()).collect();
        r[0] = (r[0].parse::<f64>().unwrap() + 99.5).to_string();
        lines.push(r.join(","));
    }
    std::fs::write(&second_boot, lines.join("\n") + "\n").expect("second boot rows");
    let second_score = evaluate(&second_boot, &set.join("truth.csv"), &["--start", "160"]);
    let h2 = num(&second_score, &["horizontal_m", "rms"]);
    println!("second boot from 60 s after the reboot: horizontal rms {h2:.3} m");
    assert!(h2 <= 0.40, "second boot horizontal rms {h2}");

    // The session's own recording played back as the link gives the live run's solution to
    // the row. (Not the sender's tlog: UDP on a loaded host loses a few dozen of its 59,000
    // datagrams, and a frame that never arrived changes the solution from there on.)
    assert!(
        summary.contains("frames recorded to"),
        "no recording: {summary}"
    );
    let live_text = std::fs::read_to_string(&sol).expect("live solution");
    {
        let (name, file) = ("recording", &recorded);
        let again = dir.join(format!("again-{}.csv", name.len()));
        let play = dir.join(format!("play-{}.toml", name.len()));
        let link = format!("tlog:{}", file.display());
        mavlink_live(&play, &link, 100000.0, 0.5, "", &again);
        let out = spawn_run(&cfg, &play, &["--duration-s", "120"])
            .wait_with_output()
            .expect("navfuse run on the tlog");
        let played = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(
            out.status.success(),
            "{name}: {played} {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            played.contains("live run ended: all sources ended"),
            "{played}"
        );
        assert!(
            played.contains("segments: 2 (the recording clock restarted)"),
            "{played}"
        );
        let again_text = std::fs::read_to_string(&again).expect("played-back solution");
        let (a, b): (Vec<&str>, Vec<&str>) =
            (live_text.lines().collect(), again_text.lines().collect());
        let first_diff = a.iter().zip(&b).position(|(x, y)| x != y);
        assert!(
            a.len() == b.len() && first_diff.is_none(),
            "{name}: {} live rows, {} played back; first difference at line {first_diff:?}",
            a.len(),
            b.len()
        );
        println!(
            "{name} played back: {} rows, identical to the live run",
            a.len() - 1
        );
    }

    // The same bytes through the log reader (`navfuse replay`, which picks the primary IMU
    // and reads the log's parameters with the whole file in view) replay into two segments.
    let replayed = dir.join("replay.csv");
    let replay_summary = navfuse_ok(&[
        "replay",
        "-q",
        "--config",
        cfg.to_str().unwrap(),
        "--out-rate",
        "10",
        "--out",
        replayed.to_str().unwrap(),
        tlog.to_str().unwrap(),
    ]);
    assert!(
        replay_summary.contains("segments: 2 (the recording clock restarted)"),
        "{replay_summary}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
