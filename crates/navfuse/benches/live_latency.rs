//! Live latency benchmark (not a test: nothing is asserted).
//!
//! `navfuse run` reads 400 Hz CSV IMU lines from a pseudo-terminal and writes one JSON line per
//! IMU sample on stdout. This bench writes each line at its 400 Hz tick, notes the time the
//! write of its last byte returned, reads the solution rows from navfuse's stdout, and reports
//! the latency from that write to the row's arrival (p50/p90/p99/max) and the CPU time navfuse
//! used over the streaming period, as a share of one core (from /proc/PID/stat).
//!
//! Run: `cargo bench -p navfuse --bench live_latency` (env `LATENCY_SECONDS`, default 30).
//! `NAVFUSE_BIN` runs another navfuse executable through the same harness (to compare two
//! builds under the same load).

use navfuse_live::serialport::{SerialPort, TTYPort};
use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const RATE_HZ: f64 = 400.0;

fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the ")" of the command name: utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on Linux.
    Some(ticks / 100.0)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn main() {
    let seconds: f64 = std::env::var("LATENCY_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30.0);
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut master, slave) = TTYPort::pair().expect("pty");
    let sensor = dir.path().join("sensor.toml");
    std::fs::write(
        &sensor,
        "[imu]\ngyro_arw_deg_per_sqrt_h = 0.3\naccel_vrw_mps_per_sqrt_h = 0.1\n\
         gyro_bias_std_dph = 2.0\ngyro_bias_corr_time_s = 300.0\n\
         accel_bias_std_mps2 = 0.0002\naccel_bias_corr_time_s = 300.0\nrate_hz = 400.0\n\n\
         [initial]\nlat_deg = 45.0\nlon_deg = 7.0\nheight_m = 300.0\n\
         vel_ned_mps = [0.0, 0.0, 0.0]\nroll_deg = 0.0\npitch_deg = 0.0\nyaw_deg = 30.0\n\
         pos_std_m = [1.0, 1.0, 2.0]\nvel_std_mps = [0.1, 0.1, 0.1]\natt_std_deg = [1.0, 1.0, 3.0]\n",
    )
    .expect("sensor config");
    let live = dir.path().join("live.toml");
    std::fs::write(
        &live,
        format!(
            "[sources.imu_serial]\nport = \"{}\"\nbaud = 921600\n\n[merge]\nwindow_s = 0.05\n\n\
             [sinks]\ncsv = \"{}\"\njsonl = true\n",
            slave.name().expect("pty name"),
            dir.path().join("sol.csv").display()
        ),
    )
    .expect("live config");
    let bin =
        std::env::var_os("NAVFUSE_BIN").unwrap_or_else(|| env!("CARGO_BIN_EXE_navfuse").into());
    let mut child = Command::new(bin)
        .arg("run")
        .arg("--config")
        .arg(&sensor)
        .arg("--live")
        .arg(&live)
        .args(["--duration-s", &format!("{}", seconds + 10.0)])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("navfuse run");
    let pid = child.id();

    // Row arrivals, keyed by the sample time in microseconds.
    let arrivals: Arc<Mutex<HashMap<i64, Instant>>> = Arc::default();
    let reader = {
        let arrivals = arrivals.clone();
        let stdout = child.stdout.take().expect("stdout");
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                let now = Instant::now();
                let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) else {
                    continue;
                };
                // `t_s`: the JSON lines of a build before the solution schema (NAVFUSE_BIN).
                let t = v[navfuse_io::schema::TIME_S.name].as_f64();
                if let Some(t) = t.or_else(|| v["t_s"].as_f64()) {
                    if let Ok(mut a) = arrivals.lock() {
                        a.insert((t * 1e6).round() as i64, now);
                    }
                }
            }
        })
    };

    // Let navfuse open the pty, then stream at 400 Hz: a stationary, level IMU.
    std::thread::sleep(Duration::from_millis(1000));
    let n = (seconds * RATE_HZ) as usize;
    let mut written: Vec<(i64, Instant)> = Vec::with_capacity(n);
    let start = Instant::now();
    let cpu0 = cpu_seconds(pid).unwrap_or(f64::NAN);
    for k in 0..n {
        let t = k as f64 / RATE_HZ;
        let due = start + Duration::from_secs_f64(t);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let line = format!("{t:.6},1.0e-5,-2.0e-5,3.0e-5,0.001,-0.002,-9.806\n");
        master.write_all(line.as_bytes()).expect("pty write");
        written.push(((t * 1e6).round() as i64, Instant::now()));
    }
    let wall = start.elapsed().as_secs_f64();
    // Leave time for the last rows, then read the CPU time before stopping navfuse.
    std::thread::sleep(Duration::from_millis(300));
    let cpu1 = cpu_seconds(pid).unwrap_or(f64::NAN);
    let _ = child.kill();
    let _ = child.wait();
    let _ = reader.join();
    drop(slave);

    let arrivals = arrivals.lock().map(|a| a.clone()).unwrap_or_default();
    // The first samples include start-up (the filter's first rows); skip the first second.
    let skip = RATE_HZ as usize;
    let mut lat_us: Vec<f64> = written
        .iter()
        .skip(skip)
        .filter_map(|(t, w)| {
            arrivals
                .get(t)
                .map(|a| a.duration_since(*w).as_secs_f64() * 1e6)
        })
        .collect();
    lat_us.sort_by(f64::total_cmp);
    if lat_us.is_empty() {
        println!("no solution rows received");
        return;
    }
    let cpu_share = (cpu1 - cpu0) / wall * 100.0;
    println!(
        "live latency, {RATE_HZ} Hz IMU over a pty, {} samples ({} rows matched): p50 {:.0} us, p90 {:.0} us, p99 {:.0} us, max {:.0} us",
        written.len() - skip,
        lat_us.len(),
        percentile(&lat_us, 0.5),
        percentile(&lat_us, 0.9),
        percentile(&lat_us, 0.99),
        lat_us[lat_us.len() - 1]
    );
    println!(
        "navfuse CPU over {wall:.1} s of streaming: {:.2} s = {cpu_share:.2}% of one core (resolution 10 ms)",
        cpu1 - cpu0
    );
}
