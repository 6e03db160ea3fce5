//! Issue 18, starts in motion: each shared set replayed without `[initial]` from `--start`
//! times in the middle of the drive or flight, scored from alignment + 30 s to the end
//! against the truth and against the run from rest over the same span.

mod common;
use common::*;
use std::path::{Path, PathBuf};

struct Set {
    name: &'static str,
    /// Holds the files written for the set (its config without `[initial]`).
    _dir: Option<Scratch>,
    config: PathBuf,
    format: &'static str,
    imu: PathBuf,
    gnss: PathBuf,
    truth: PathBuf,
    truth_format: &'static str,
    starts: Vec<f64>,
    /// Longest time from the start to the alignment (s).
    align_within_s: f64,
    tilt_rms_deg: f64,
    yaw_rms_deg: f64,
}

/// The config without its `[initial]` table: the filter then aligns itself.
fn without_initial(src: &Path, dst: &Path) -> PathBuf {
    let mut out = String::new();
    let mut skip = false;
    for line in std::fs::read_to_string(src).unwrap().lines() {
        let t = line.trim();
        if t.starts_with('[') {
            skip = t.starts_with("[initial");
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    std::fs::write(dst, out).unwrap();
    dst.to_path_buf()
}

struct Run {
    /// The last alignment's time (a realignment replaces an attempt GNSS disagreed with).
    aligned_s: f64,
    resets: f64,
    realigned: usize,
}

fn replay(set: &Set, start: Option<f64>, out: &Path) -> Run {
    let mut extra = vec!["--format", set.format];
    let s;
    if let Some(t) = start {
        s = format!("{t}");
        extra.extend(["--start", &s]);
    }
    let text = run_files("replay", &set.config, &set.imu, &set.gnss, out, &extra);
    let aligned_s = text
        .lines()
        .filter_map(|l| {
            l.strip_prefix("alignment done at ")
                .or_else(|| l.strip_prefix("realignment done at "))
        })
        .filter_map(|r| numbers(r).first().copied())
        .last()
        .unwrap_or_else(|| panic!("{}: never aligned:\n{text}", set.name));
    Run {
        aligned_s,
        resets: numbers(summary_line(&text, "gnss resets"))[0],
        realigned: text
            .lines()
            .filter(|l| l.starts_with("realignment done"))
            .count(),
    }
}

fn check(set: &Set) {
    let dir = scratch(set.name);
    let rest_sol = dir.join("rest.csv");
    replay(set, None, &rest_sol);
    let mut failures = Vec::new();
    println!(
        "{}: start, align s, roll/pitch/yaw rms deg, horizontal rms m, from rest m, resets, realignments",
        set.name
    );
    for &start in &set.starts {
        let sol = dir.join(format!("{start}.csv"));
        let r = replay(set, Some(start), &sol);
        let from = format!("{}", r.aligned_s + 30.0);
        let extra = ["--truth-format", set.truth_format, "--start", &from];
        let m = evaluate(&sol, &set.truth, &extra);
        let rest = evaluate(&rest_sol, &set.truth, &extra);
        let (roll, pitch, yaw) = (
            num(&m, &["roll_deg", "rms"]),
            num(&m, &["pitch_deg", "rms"]),
            num(&m, &["yaw_deg", "rms"]),
        );
        let (h, h_rest) = (
            num(&m, &["horizontal_m", "rms"]),
            num(&rest, &["horizontal_m", "rms"]),
        );
        println!(
            "  {start:>9} {:5.1} {roll:.3} {pitch:.3} {yaw:.3} {h:.3} {h_rest:.3} {} {}",
            r.aligned_s - start,
            r.resets,
            r.realigned
        );
        let mut fail = |what: String| failures.push(format!("start {start}: {what}"));
        if r.aligned_s - start > set.align_within_s {
            fail(format!(
                "aligned {:.1} s after the start",
                r.aligned_s - start
            ));
        }
        if roll.max(pitch) > set.tilt_rms_deg {
            fail(format!("roll/pitch rms {roll:.3}/{pitch:.3} deg"));
        }
        if yaw > set.yaw_rms_deg {
            fail(format!("yaw rms {yaw:.3} deg"));
        }
        // The bound, 1.5x the run from rest (or + 2 cm). A late start has had less
        // GNSS to average than the run from rest over the same span (with 5 m fixes the
        // position takes minutes to settle), so an excess within the filter's own horizontal
        // std there is accepted too, and printed.
        let std = horizontal_std(&sol, r.aligned_s + 30.0);
        if h > (1.5 * h_rest).max(h_rest + 0.02) {
            println!("    start {start}: {:.2}x the run from rest, excess {:.3} m against the filter's std {std:.3} m", h / h_rest, h - h_rest);
            if h - h_rest > std {
                fail(format!(
                    "horizontal rms {h:.3} m, from rest {h_rest:.3} m, std {std:.3} m"
                ));
            }
        }
        if r.resets > 0.0 {
            fail(format!("{} GNSS resets", r.resets));
        }
        assert_no_nan(&sol);
    }
    assert!(
        failures.is_empty(),
        "{}:\n{}",
        set.name,
        failures.join("\n")
    );
}

/// RMS of the solution's own horizontal position std from `from_s` on (m).
fn horizontal_std(sol: &Path, from_s: f64) -> f64 {
    let t = values(sol, "time_s");
    let n = values(sol, "pos_std_n_m");
    let e = values(sol, "pos_std_e_m");
    let v: Vec<f64> = (0..t.len())
        .filter(|&i| t[i] >= from_s)
        .map(|i| n[i] * n[i] + e[i] * e[i])
        .collect();
    (v.iter().sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn gnss_ins_sim(data: &Path, name: &'static str, starts: Vec<f64>, within: f64) -> Set {
    let d = data.join("gnss-ins-sim").join(name);
    let config = config(&format!("gnss-ins-sim-{}.toml", name.replace('_', "-")));
    Set {
        name,
        _dir: None,
        config,
        format: "csv",
        imu: d.join("imu.csv"),
        gnss: d.join("gnss.csv"),
        truth: d.join("truth.csv"),
        truth_format: "csv",
        starts,
        align_within_s: within,
        tilt_rms_deg: 0.5,
        yaw_rms_deg: 2.0,
    }
}

#[test]
fn car_mems_starts_in_motion() {
    let Some(data) = shared_data() else { return };
    let starts = (0..16).map(|k| 70.0 + 30.0 * k as f64).collect();
    check(&gnss_ins_sim(&data, "car_mems", starts, 60.0));
}

#[test]
fn drone_mems_starts_in_motion() {
    let Some(data) = shared_data() else { return };
    let starts = (0..10).map(|k| 40.0 + 20.0 * k as f64).collect();
    check(&gnss_ins_sim(&data, "drone_mems", starts, 30.0));
}

fn kfgins(data: &Path, folder: &'static str, config_name: &str, tactical: bool) -> Set {
    let d = data.join(folder);
    let dir = scratch(folder);
    Set {
        name: folder,
        config: without_initial(&config(config_name), &dir.join("config.toml")),
        _dir: Some(dir),
        format: "kf-gins",
        imu: d.join("IMU-synth.txt.gz"),
        gnss: d.join("GNSS-synth.txt"),
        truth: d.join("truth-synth-10hz.nav"),
        truth_format: "kf-gins",
        starts: (0..11).map(|k| 456_400.0 + 300.0 * k as f64).collect(),
        align_within_s: 60.0,
        tilt_rms_deg: if tactical { 0.1 } else { 0.5 },
        yaw_rms_deg: if tactical { 0.5 } else { 2.0 },
    }
}

#[test]
fn kfgins_track_starts_in_motion() {
    let Some(data) = shared_data() else { return };
    check(&kfgins(
        &data,
        "kfgins-track",
        "kfgins-leador-a15.toml",
        true,
    ));
}

/// The real fixed-wing flight, moving from its first second (handled, then thrown): aligned
/// in motion, every fix accepted, and the position within 2 m of the onboard estimate. The
/// estimate follows the receiver's clock, which lags the IMU by the config's `delay_s`
/// (0.25 s: configs/px4-x8-fixedwing.toml says how that was measured), so it is compared at
/// its time less that delay, heights less their mean offset (another datum). Its attitude
/// is printed, not asserted: it disagrees with this IMU's own gyro integration by up to
/// 40 deg in 3 s, while the in-motion fit of IMU to GNSS leaves 0.4 m/s residuals.
#[test]
fn px4_x8_fixedwing_starts_in_motion() {
    let Some(data) = shared_data() else { return };
    let d = data.join("real").join("px4_x8_fixedwing");
    let dir = scratch("x8");
    let reference = dir.join("onboard.csv");
    let text = std::fs::read_to_string(d.join("estimate.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    let gnss = std::fs::read_to_string(d.join("gnss.csv")).unwrap();
    let gnss_h: Vec<f64> = gnss
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let offset = mean(&rows.iter().map(|r| r[3]).collect::<Vec<_>>()) - mean(&gnss_h);
    let mut out =
        String::from("t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,roll_deg,pitch_deg,yaw_deg\n");
    for r in &rows {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r[0] - 0.25,
            r[1],
            r[2],
            r[3] - offset,
            r[4],
            r[5],
            r[6],
            r[7].to_degrees(),
            r[8].to_degrees(),
            r[9].to_degrees()
        ));
    }
    std::fs::write(&reference, out).unwrap();
    let sol = dir.join("sol.csv");
    let text = run_files(
        "replay",
        &config("px4-x8-fixedwing.toml"),
        &d.join("imu.csv.gz"),
        &d.join("gnss.csv"),
        &sol,
        &["--format", "csv"],
    );
    assert!(
        summary_line(&text, "alignment").starts_with("in motion"),
        "{text}"
    );
    let aligned = text
        .lines()
        .find_map(|l| l.strip_prefix("alignment done at "))
        .map(|r| numbers(r)[0])
        .unwrap_or_else(|| panic!("never aligned:\n{text}"));
    let pos = numbers(summary_line(&text, "gnss position"));
    let resets = numbers(summary_line(&text, "gnss resets"))[0];
    let from = format!("{aligned}");
    let m = evaluate(&sol, &reference, &["--start", &from]);
    let h = num(&m, &["horizontal_m", "rms"]);
    println!(
        "px4_x8_fixedwing: aligned at {aligned:.1} s, gnss {pos:?} used/rejected, {resets} resets; \
         against the onboard estimate: horizontal rms {h:.2} m, velocity rms {:.2} m/s, \
         roll/pitch/yaw rms {:.1}/{:.1}/{:.1} deg",
        num(&m, &["velocity_mps", "rms"]),
        num(&m, &["roll_deg", "rms"]),
        num(&m, &["pitch_deg", "rms"]),
        num(&m, &["yaw_deg", "rms"])
    );
    assert!(aligned < 30.0, "aligned at {aligned} s");
    assert_eq!(resets, 0.0, "{text}");
    assert_eq!(pos[1], 0.0, "GNSS positions rejected: {text}");
    assert!(h <= 2.0, "horizontal rms {h} m");
    assert_no_nan(&sol);
}

#[test]
fn kfgins_track_mems_starts_in_motion() {
    let Some(data) = shared_data() else { return };
    check(&kfgins(
        &data,
        "kfgins-track-mems",
        "kfgins-track-mems.toml",
        false,
    ));
}
