//! `navfuse baseline` end to end: the binary on the study's speed table, and `--compare` (seed
//! accel and seed speed filters vs the full filter vs truth) on the gnss-ins-sim car_mems set
//! when the shared data is present.

use std::path::Path;
use std::process::Command;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data");
const SEED_SPEED_CSV: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/gps_speed_1hz.csv");
const CAR_MEMS_CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/gnss-ins-sim-car-mems.toml"
);

/// Run the binary with `TMPDIR` set to `tmp`; the run must succeed. Returns stdout.
fn navfuse(args: &[&str], tmp: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_navfuse"))
        .args(args)
        .env("TMPDIR", tmp)
        .output()
        .expect("runs the binary");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "navfuse {args:?} failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The car_mems directory, or `None` (printing why) when the shared data is absent.
fn car_mems() -> Option<String> {
    if !Path::new(DATA).is_dir() {
        // `.ci/run` sets NAVFUSE_REQUIRE_DATA: CI fails rather than skips without the data.
        assert!(
            std::env::var_os("NAVFUSE_REQUIRE_DATA").is_none() && std::env::var_os("CI").is_none(),
            "../shared/data not found, and CI must not skip the tests that need it"
        );
        println!("skipped: ../shared/data not found");
        return None;
    }
    Some(format!("{DATA}/gnss-ins-sim/car_mems"))
}

/// `navfuse baseline --compare` on car_mems; the temporary solution must be cleaned up.
fn compare_car_mems(dir: &str, extra: &[&str]) -> String {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (imu, gnss, truth) = (
        format!("{dir}/imu.csv"),
        format!("{dir}/gnss.csv"),
        format!("{dir}/truth.csv"),
    );
    let mut args = vec![
        "baseline",
        "--compare",
        "--config",
        CAR_MEMS_CONFIG,
        "--imu",
        &imu,
        "--gnss",
        &gnss,
        "--truth",
        &truth,
    ];
    args.extend_from_slice(extra);
    let text = navfuse(&args, tmp.path());
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .expect("read tmp")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert!(left.is_empty(), "temporary files left behind: {left:?}");
    text
}

/// Value of `column` in the row of `quantity` at `at` ("60.0" or "end"). The at_s cell of
/// the end row is two words ("end 643.0"), so cells are matched to the header from the right.
fn cell(table: &str, quantity: &str, at: &str, column: &str) -> f64 {
    let lines: Vec<Vec<&str>> = table
        .lines()
        .map(|l| l.split_whitespace().collect())
        .collect();
    let header = lines
        .iter()
        .find(|l| l.first() == Some(&"quantity"))
        .unwrap_or_else(|| panic!("no header row:\n{table}"));
    let from_right = header.len()
        - header
            .iter()
            .position(|h| *h == column)
            .unwrap_or_else(|| panic!("no column {column}:\n{table}"));
    let row = lines
        .iter()
        .find(|l| l.len() >= 2 && l[0] == quantity && l[1] == at)
        .unwrap_or_else(|| panic!("no {quantity} row at {at}:\n{table}"));
    row[row.len() - from_right]
        .parse()
        .unwrap_or_else(|e| panic!("{column} of {quantity} at {at}: {e}\n{table}"))
}

#[test]
fn seed_kf_speed_table_distance_is_within_1_percent_of_1364_1() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = navfuse(
        &["baseline", "--method", "seed-kf", "--speed", SEED_SPEED_CSV],
        tmp.path(),
    );
    let d: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("distance_m: "))
        .unwrap_or_else(|| panic!("no distance_m line:\n{text}"))
        .trim()
        .parse()
        .expect("a number");
    assert!((d / 1364.1 - 1.0).abs() < 0.01, "distance_m {d}:\n{text}");
}

#[test]
fn compare_car_mems_full_filter_end_distance_within_1_percent_seed_accel_far_off() {
    let Some(dir) = car_mems() else { return };
    let text = compare_car_mems(&dir, &[]);
    println!("{text}");
    for quantity in ["distance_m", "speed_mps"] {
        for at in ["60.0", "end"] {
            for column in ["truth", "seed-accel_err", "seed-speed_err", "full_err"] {
                cell(&text, quantity, at, column);
            }
        }
    }
    assert!(text.contains("gnss_outages: none"), "{text}");
    let truth = cell(&text, "distance_m", "end", "truth");
    let full = cell(&text, "distance_m", "end", "full_err");
    let accel = cell(&text, "distance_m", "end", "seed-accel_err");
    let speed = cell(&text, "distance_m", "end", "seed-speed_err");
    // Measured: truth 6504.3 m over 643 s; full filter +30.5 m (0.47 %, of which 21.1 m
    // accrue while it aligns at rest for the first 60 s), seed accel +2243.4 m (34 %),
    // seed speed +7.8 m.
    assert!(
        (truth - 6504.3).abs() < 1.0,
        "truth distance {truth}:\n{text}"
    );
    assert!(
        full.abs() < 0.01 * truth,
        "full filter error {full}:\n{text}"
    );
    assert!(
        accel.abs() > 0.1 * truth && accel.abs() > 10.0 * full.abs(),
        "seed accel error {accel}:\n{text}"
    );
    assert!(
        speed.abs() < 0.01 * truth,
        "seed speed error {speed}:\n{text}"
    );
}

#[test]
fn compare_car_mems_with_gnss_outage_seed_speed_predicts_through_full_filter_coasts() {
    let Some(dir) = car_mems() else { return };
    let text = compare_car_mems(&dir, &["--gnss-outage", "200:30"]);
    println!("{text}");
    assert!(
        text.contains("gnss_outages: 200:30 (30 speed epochs removed"),
        "{text}"
    );
    let truth = cell(&text, "distance_m", "end", "truth");
    let full = cell(&text, "distance_m", "end", "full_err");
    let accel = cell(&text, "distance_m", "end", "seed-accel_err");
    let speed = cell(&text, "distance_m", "end", "seed-speed_err");
    // Measured: full filter +29.8 m (0.46 %); seed speed +252.4 m (7.8 m without the
    // outage: it holds its lagging speed through the 30 s); seed accel unchanged, +2243.4 m.
    assert!(
        full.abs() < 0.01 * truth,
        "full filter error {full}:\n{text}"
    );
    assert!(speed > 100.0, "seed speed error {speed}:\n{text}");
    assert!(
        accel.abs() > 10.0 * full.abs(),
        "seed accel error {accel}:\n{text}"
    );
}
