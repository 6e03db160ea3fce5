//! Bad input gets a clear error naming the file and line, or a counted skip; never a panic,
//! never NaN in the output, never a half-written output file.

mod common;
use common::*;
use std::path::Path;

const CFG: &str = "[imu]\ngyro_arw_deg_per_sqrt_h = 0.3\naccel_vrw_mps_per_sqrt_h = 0.1\ngyro_bias_std_dph = 10\ngyro_bias_corr_time_s = 100\naccel_bias_std_mps2 = 0.05\naccel_bias_corr_time_s = 100\n[initial]\nlat_deg = 37.4\nlon_deg = -122.1\nheight_m = 30\nroll_deg = 0\npitch_deg = 0\nyaw_deg = 30\n";

/// A short level, stationary CSV set written by hand.
fn write_set(
    dir: &Path,
    imu_extra: &[&str],
) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, CFG).unwrap();
    let mut imu = String::from("t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n");
    for k in 0..500 {
        imu.push_str(&format!("{:.2},0,0,0,0,0,-9.79931\n", k as f64 * 0.01));
        if k == 250 {
            for l in imu_extra {
                imu.push_str(l);
                imu.push('\n');
            }
        }
    }
    let imu_p = dir.join("imu.csv");
    std::fs::write(&imu_p, imu).unwrap();
    let mut gnss = String::from("t_s,lat_deg,lon_deg,height_m,std_n,std_e,std_d\n");
    for k in 0..5 {
        gnss.push_str(&format!("{k}.0,37.4,-122.1,30,1,1,2\n"));
    }
    let gnss_p = dir.join("gnss.csv");
    std::fs::write(&gnss_p, gnss).unwrap();
    (cfg, imu_p, gnss_p)
}

fn run(dir: &Path, cfg: &Path, imu: &Path, gnss: &Path) -> Output {
    navfuse(&[
        "replay",
        "-q",
        "--config",
        cfg.to_str().unwrap(),
        "--imu",
        imu.to_str().unwrap(),
        "--gnss",
        gnss.to_str().unwrap(),
        "--out",
        dir.join("sol.csv").to_str().unwrap(),
    ])
}

#[test]
fn malformed_lines_are_skipped_counted_and_located() {
    let dir = scratch("malformed");
    let (c, i, g) = write_set(
        &dir,
        &[
            "2.505,abc,0,0,0,0,-9.8",
            "2.506,0,0",
            "2.507,nan,0,0,0,0,-9.8",
        ],
    );
    let o = run(&dir, &c, &i, &g);
    assert!(o.ok, "{}", o.stderr);
    assert!(o.stdout.contains("skipped lines in"), "{}", o.stdout);
    assert!(
        o.stdout.contains("imu.csv:253: column 2 is not a number"),
        "{}",
        o.stdout
    );
    assert!(o.stdout.contains("imu.csv:254"), "{}", o.stdout);
    assert!(
        summary_line(&o.stdout, "imu faults").starts_with("1 non-finite"),
        "{}",
        o.stdout
    );
    assert_no_nan(&dir.join("sol.csv"));
}

#[test]
fn time_going_back_is_counted() {
    let dir = scratch("backwards");
    let (c, i, g) = write_set(&dir, &["1.0,0,0,0,0,0,-9.79931", "2.50,0,0,0,0,0,-9.79931"]);
    let o = run(&dir, &c, &i, &g);
    assert!(o.ok, "{}", o.stderr);
    assert!(
        o.stdout.contains("warning: IMU time went back from 2.5"),
        "{}",
        o.stdout
    );
    assert_no_nan(&dir.join("sol.csv"));
}

#[test]
fn missing_file_is_a_clear_error() {
    let dir = scratch("missing");
    let (c, _, g) = write_set(&dir, &[]);
    let o = run(&dir, &c, &dir.join("nope.csv"), &g);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr.contains("nope.csv") && o.stderr.contains("No such file"),
        "{}",
        o.stderr
    );
    assert!(!dir.join("sol.csv").exists());
}

#[test]
fn missing_column_names_the_column() {
    let dir = scratch("column");
    let (c, _, g) = write_set(&dir, &[]);
    let imu = dir.join("bad.csv");
    std::fs::write(
        &imu,
        "t_s,gyro_x,gyro_y,accel_x,accel_y,accel_z\n0,0,0,0,0,-9.8\n",
    )
    .unwrap();
    let o = run(&dir, &c, &imu, &g);
    assert_eq!(o.code, Some(1));
    assert!(
        o.stderr.contains("missing column(s) gyro_z"),
        "{}",
        o.stderr
    );
}

#[test]
fn garbage_file_never_panics() {
    let dir = scratch("garbage");
    let (c, _, g) = write_set(&dir, &[]);
    let imu = dir.join("garbage.bin");
    let bytes: Vec<u8> = (0..20_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    std::fs::write(&imu, bytes).unwrap();
    let o = run(&dir, &c, &imu, &g);
    assert!(o.code == Some(1) || o.ok, "exit {:?}: {}", o.code, o.stderr);
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    if o.ok {
        assert_no_nan(&dir.join("sol.csv"));
    }
}

#[test]
fn truncated_gzip_is_an_error_and_leaves_no_output() {
    let dir = scratch("gz");
    let (c, i, g) = write_set(&dir, &[]);
    let raw = std::fs::read(&i).unwrap();
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    std::io::Write::write_all(&mut enc, &raw).unwrap();
    let gz = enc.finish().unwrap();
    let cut = dir.join("imu.csv.gz");
    std::fs::write(&cut, &gz[..gz.len() / 2]).unwrap();
    let o = run(&dir, &c, &cut, &g);
    assert_eq!(o.code, Some(1), "{}\n{}", o.stdout, o.stderr);
    assert!(o.stderr.contains("imu.csv.gz"), "{}", o.stderr);
    assert!(!dir.join("sol.csv").exists(), "no half-written output");
}

/// Issue 18, item 6: `--start` away from `[initial] time_s` is an error naming both times and
/// the two ways out, and writes nothing; within one IMU interval it runs.
#[test]
fn issue_18_start_away_from_initial_time_is_an_error() {
    let dir = scratch("start-initial");
    let (c, i, g) = write_set(&dir, &[]);
    let cfg = dir.join("timed.toml");
    std::fs::write(&cfg, format!("{CFG}time_s = 0.0\n")).expect("write config");
    let out = dir.join("sol.csv");
    let replay = |start: &str| {
        navfuse(&[
            "replay",
            "-q",
            "--config",
            cfg.to_str().expect("UTF-8 path"),
            "--imu",
            i.to_str().expect("UTF-8 path"),
            "--gnss",
            g.to_str().expect("UTF-8 path"),
            "--out",
            out.to_str().expect("UTF-8 path"),
            "--start",
            start,
        ])
    };
    let o = replay("2");
    assert!(!o.ok, "--start 2 with time_s = 0 must fail:\n{}", o.stdout);
    for want in [
        "--start 2 s",
        "[initial] time_s = 0 s",
        "drop the [initial] section",
        "--start 0",
    ] {
        assert!(o.stderr.contains(want), "no {want:?} in:\n{}", o.stderr);
    }
    let left: Vec<_> = std::fs::read_dir(&dir)
        .expect("scratch dir")
        .map(|e| {
            e.expect("dir entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .filter(|n| n.contains("sol.csv"))
        .collect();
    assert!(left.is_empty(), "output left behind: {left:?}");
    // Within one IMU interval (10 ms) of time_s, and at it: runs.
    for start in ["0", "0.01"] {
        let o = replay(start);
        assert!(o.ok, "--start {start}: {}", o.stderr);
    }
    // Without time_s the state applies at the first sample used, as before.
    let o = run(&dir, &c, &i, &g);
    assert!(o.ok, "{}", o.stderr);
    // Live, a recorded time means nothing: refused before any source is opened.
    let live = dir.join("no-such-live.toml");
    let o = navfuse(&[
        "run",
        "--config",
        cfg.to_str().expect("UTF-8 path"),
        "--live",
        live.to_str().expect("UTF-8 path"),
    ]);
    assert!(!o.ok);
    assert!(
        o.stderr.contains("[initial] time_s = 0 s") && o.stderr.contains("drop the [initial]"),
        "{}",
        o.stderr
    );
}
