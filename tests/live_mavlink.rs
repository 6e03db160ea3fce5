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
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("pymavlink-venv");
    let python = venv.join("bin/python");
    let has = |p: &Path| {
        Command::new(p)
            .args(["-c", "import pymavlink"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if has(&python) {
        return Ok(python);
    }
    let status = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .map_err(|e| format!("python3 not found ({e})"))?;
    if !status.success() {
        return Err("python3 -m venv failed (python3-venv missing?)".into());
    }
    let mut pip = Command::new(venv.join("bin/pip"))
        .args([
            "install",
            "--disable-pip-version-check",
            "--quiet",
            "pymavlink",
        ])
        .spawn()
        .map_err(|e| format!("pip: {e}"))?;
    match wait_bounded(&mut pip, Duration::from_secs(300)) {
        Some(s) if s.success() && has(&python) => Ok(python),
        _ => Err("pip could not install pymavlink from PyPI".into()),
    }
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
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("free port")
        .port();
    let sol = dir.join("sol.csv");
    let live = dir.join("live.toml");
    std::fs::write(
        &live,
        format!(
            "[sources.mavlink]\nconnection = \"udpin:127.0.0.1:{port}\"\nimu_rate_hz = 200.0\n\
             gnss_rate_hz = 5.0\n# 20x real time: 4000 frames/s plus heartbeats\n\
             max_frames_per_s = 20000.0\n\n[merge]\nwindow_s = 0.2\n\n\
             [sinks]\ncsv = \"{}\"\nout_rate_hz = 10.0\n",
            sol.display()
        ),
    )
    .expect("live toml");
    let mut run = Command::new(env!("CARGO_BIN_EXE_navfuse"))
        .arg("run")
        .arg("--config")
        .arg(config("gnss-ins-sim-drone-mems.toml"))
        .arg("--live")
        .arg(&live)
        .args(["--idle-stop-s", "3", "--duration-s", "120"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("navfuse run");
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
