//! Issue 25, item 4: the commands read each other's files. Every CSV one command writes is
//! fed to every command that reads that kind of file:
//!
//! | kind | written by | read by |
//! |---|---|---|
//! | trajectory (solution, truth, onboard estimate) | `replay --out`, `compare --out`, `compare --out-onboard`, `simulate` (truth.csv), the shipped `estimate.csv` | `evaluate --solution`, `evaluate --truth`, `report SOLUTION`, `report --reference`, `report --onboard`, `track` |
//! | GNSS | `simulate` (gnss.csv), the shipped `gps.csv` | `replay --gnss`, `report --gnss`, `baseline --gnss` |
//! | IMU | `simulate` (imu.csv), the shipped `imu.csv` | `replay --imu`, `baseline --imu` |
//! | wheel speed | `simulate` (odo.csv) | `replay --odo` |
//! | innovation log | `replay --innovations` | `evaluate --innovations` |
//!
//! Spans are short (a 40 s simulation, `--end` on the shipped exports) to keep this fast.

mod common;

use common::{config, navfuse_ok, scratch, shared_data};
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// `evaluate --json` of `solution` against `truth`; both must be read and overlap.
fn evaluate(solution: &Path, truth: &Path) -> serde_json::Value {
    let out = navfuse_ok(&[
        "evaluate",
        "--json",
        "--solution",
        s(solution),
        "--truth",
        s(truth),
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).expect("evaluate --json prints JSON");
    assert!(
        v["epochs"].as_u64().is_some_and(|n| n > 0),
        "{} against {}: nothing scored\n{out}",
        solution.display(),
        truth.display()
    );
    assert!(
        v["horizontal_m"]["rms"]
            .as_f64()
            .is_some_and(f64::is_finite),
        "{} against {}: {out}",
        solution.display(),
        truth.display()
    );
    v
}

/// Every trajectory file of one time base in every trajectory role: each as the solution of
/// `evaluate`, `report` and `track`, and as `evaluate --truth`, `report --reference` and
/// `report --onboard` of the next ones.
fn every_trajectory_role(files: &[PathBuf], gnss: &Path, dir: &Path) {
    let n = files.len();
    for (i, sol) in files.iter().enumerate() {
        let reference = &files[(i + 1) % n];
        let onboard = &files[(i + n - 1) % n];
        evaluate(sol, reference);
        let out = dir.join(format!("report-{i}"));
        navfuse_ok(&[
            "report",
            s(sol),
            "--reference",
            s(reference),
            "--onboard",
            s(onboard),
            "--gnss",
            s(gnss),
            "--out",
            s(&out),
        ]);
        let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
        assert!(
            html.contains("error vs reference"),
            "{}: the report did not score against {}",
            sol.display(),
            reference.display()
        );
        navfuse_ok(&[
            "track",
            s(sol),
            "--out",
            s(&dir.join(format!("track-{i}.geojson"))),
        ]);
    }
}

/// A 40 s simulation with an odometer (scale error 1 %) in `dir/sim`.
fn simulate(dir: &Path) -> PathBuf {
    let sim = dir.join("sim");
    navfuse_ok(&[
        "simulate",
        "--duration-s",
        "40",
        "--odo-scale",
        "0.01",
        "--out",
        s(&sim),
    ]);
    sim
}

/// `replay` of the simulation in `sim` (IMU, GNSS, odometer) with `config` to `out`, plus
/// `extra` arguments.
fn replay_sim(sim: &Path, config: &Path, out: &Path, extra: &[&str]) -> common::Output {
    let (imu, gnss, odo) = (
        sim.join("imu.csv"),
        sim.join("gnss.csv"),
        sim.join("odo.csv"),
    );
    let mut args = vec![
        "replay",
        "--quiet",
        "--config",
        s(config),
        "--imu",
        s(&imu),
        "--gnss",
        s(&gnss),
        "--odo",
        s(&odo),
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    common::navfuse(&args)
}

#[test]
fn issue_25_simulated_files_and_their_solution_are_read_by_every_reader() {
    let dir = scratch("roundtrip-sim");
    let sim = simulate(&dir);
    let (imu, gnss, truth) = (
        sim.join("imu.csv"),
        sim.join("gnss.csv"),
        sim.join("truth.csv"),
    );
    let sol = dir.join("sol.csv");
    let inn = dir.join("innovations.csv");
    let o = replay_sim(
        &sim,
        &sim.join("config.toml"),
        &sol,
        &["--innovations", s(&inn)],
    );
    assert!(o.ok, "{}", o.stderr);
    navfuse_ok(&[
        "evaluate",
        "--solution",
        s(&sol),
        "--truth",
        s(&truth),
        "--innovations",
        s(&inn),
    ]);
    navfuse_ok(&["baseline", "--imu", s(&imu)]);
    navfuse_ok(&["baseline", "--gnss", s(&gnss)]);
    every_trajectory_role(&[sol, truth], &gnss, &dir);
}

/// `replay --out FILE.parquet` writes the CSV's table as Parquet: every reader takes it as the
/// CSV (the same score to the last digit), in every trajectory role.
#[test]
fn a_parquet_solution_reads_as_its_csv_everywhere() {
    let dir = scratch("roundtrip-parquet");
    let sim = simulate(&dir);
    let (gnss, truth) = (sim.join("gnss.csv"), sim.join("truth.csv"));
    // The odometer scale estimated: the solution has the calibration columns too (all 48).
    let config = dir.join("cal.toml");
    let text = std::fs::read_to_string(sim.join("config.toml")).expect("config");
    assert!(!text.contains("[calibration]"), "{text}");
    std::fs::write(&config, text + "\n[calibration]\nodo_scale = true\n").expect("write");
    let replay = |out: &Path, extra: &[&str]| replay_sim(&sim, &config, out, extra);
    let (csv, parquet) = (dir.join("sol.csv"), dir.join("sol.parquet"));
    for out in [&csv, &parquet] {
        let o = replay(out, &[]);
        assert!(o.ok, "{}", o.stderr);
    }
    let bytes = std::fs::read(&parquet).expect("the Parquet solution");
    assert!(bytes.starts_with(b"PAR1") && bytes.ends_with(b"PAR1"));
    let header = std::fs::read_to_string(&csv).expect("csv");
    let header = header.lines().next().expect("a header");
    assert!(header.ends_with("mag_heading_offset_std_deg"), "{header}");
    // The other CSV outputs refuse a Parquet name instead of writing CSV under it.
    let inn = dir.join("innovations.parquet");
    let o = replay(&dir.join("sol2.csv"), &["--innovations", s(&inn)]);
    assert!(
        !o.ok && o.stderr.contains("the innovation log is CSV"),
        "{}",
        o.stderr
    );
    assert!(!inn.exists() && !dir.join("sol2.csv").exists());
    assert_eq!(evaluate(&parquet, &truth), evaluate(&csv, &truth));
    assert_eq!(evaluate(&truth, &parquet), evaluate(&truth, &csv));
    every_trajectory_role(&[parquet, truth], &gnss, &dir);
}

#[test]
fn issue_25_compare_outputs_and_shipped_exports_are_read_by_every_reader() {
    let Some(data) = shared_data() else { return };
    let d = data.join("logs/px4_sitl_mission");
    let dir = scratch("roundtrip-log");
    let (csol, onboard) = (dir.join("compare.csv"), dir.join("onboard.csv"));
    navfuse_ok(&[
        "compare",
        s(&d.join("px4_sitl_mission.ulg")),
        "--out",
        s(&csol),
        "--out-onboard",
        s(&onboard),
    ]);
    // The onboard altitude is above MSL: written as alt_m, scored with the mean removed.
    let header = std::fs::read_to_string(&onboard).expect("onboard");
    assert!(
        header.starts_with("time_s,lat_deg,lon_deg,alt_m,"),
        "{}",
        header.lines().next().unwrap_or("")
    );
    // Either way round: the solution's own alt_m counts as the reference's does.
    for (sol, reference) in [(&csol, &onboard), (&onboard, &csol)] {
        let v = evaluate(sol, reference);
        assert!(
            v["vertical_note"]
                .as_str()
                .is_some_and(|n| n.contains("mean offset removed")),
            "{}: {v}",
            sol.display()
        );
    }
    // The autopilot's own exports: estimate.csv (t_s, alt_m, vn_mps, roll_rad...), gps.csv
    // (alt_m, nsat) and imu.csv (gx_rads, ax_mps2) in the same time base as the log.
    let estimate = d.join("estimate.csv");
    let (gps, imu) = (d.join("gps.csv"), d.join("imu.csv"));
    let esol = dir.join("exports.csv");
    navfuse_ok(&[
        "replay",
        "--quiet",
        "--config",
        s(&config("px4-default.toml")),
        "--format",
        "csv",
        "--imu",
        s(&imu),
        "--gnss",
        s(&gps),
        "--end",
        "1710773370",
        "--out",
        s(&esol),
    ]);
    navfuse_ok(&["baseline", "--imu", s(&imu)]);
    navfuse_ok(&["baseline", "--gnss", s(&gps)]);
    // The report scores as evaluate does: the export's alt_m against a solution's height_m
    // is on another datum (it was scored as an ellipsoidal height, tens of metres off).
    let out = dir.join("report-alt");
    navfuse_ok(&[
        "report",
        s(&estimate),
        "--reference",
        s(&esol),
        "--out",
        s(&out),
    ]);
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(
        html.contains("mean offset removed"),
        "the report took alt_m for a height"
    );
    every_trajectory_role(&[csol, onboard, estimate, esol], &gps, &dir);
}
