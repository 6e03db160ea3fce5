//! The study's own table, data/gps_speed_1hz.csv: 100 s of GNSS speed at 1 Hz.

use navfuse_baseline::{read_speed_csv, run_speed_baseline, SeedKfConfig};
use std::path::PathBuf;

fn seed_csv() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/gps_speed_1hz.csv")
}

/// Trapezoid rule: sum over k of (t_k+1 - t_k) (v_k + v_k+1) / 2.
fn trapezoid(speeds: &[(f64, f64)]) -> f64 {
    speeds
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) * (w[0].1 + w[1].1) / 2.0)
        .sum()
}

#[test]
fn seed_table_reads_as_100_epochs() {
    let s = read_speed_csv(&seed_csv()).expect("reads");
    assert_eq!(s.len(), 100);
    assert_eq!(s[0], (0.0, 6.348));
    assert_eq!(s[99], (99.0, 11.4889));
}

#[test]
fn seed_speed_filter_distance_is_within_1_percent_of_the_trapezoid() {
    let speeds = read_speed_csv(&seed_csv()).expect("reads");
    let trap = trapezoid(&speeds);
    // The figure quoted for this table (1364.1 m), to 0.05 m.
    assert!((trap - 1364.1).abs() < 0.05, "trapezoid {trap}");
    let r = run_speed_baseline(&speeds, &SeedKfConfig::default()).expect("runs");
    let d = r.distance_m();
    let rel = (d - trap) / trap;
    assert!(
        rel.abs() < 0.01,
        "distance {d} m vs trapezoid {trap} m ({:.3} %)",
        rel * 100.0
    );
    assert_eq!(r.series.len(), speeds.len());
    assert_eq!(r.last().t_s, 99.0);
}

#[test]
fn seed_speed_filter_tracks_closer_with_more_process_noise() {
    // Q = q I per step: a larger q lets the speed follow the measurements (less lag), so the
    // distance gets closer to the trapezoid and the final speed to the last measurement.
    let speeds = read_speed_csv(&seed_csv()).expect("reads");
    let trap = trapezoid(&speeds);
    let run = |q: f64| {
        let cfg = SeedKfConfig {
            process_noise_var: q,
            ..SeedKfConfig::default()
        };
        run_speed_baseline(&speeds, &cfg).expect("runs")
    };
    let (lo, hi) = (run(1e-3), run(1.0));
    assert!((hi.distance_m() - trap).abs() < (lo.distance_m() - trap).abs());
    let v_last = speeds[99].1;
    assert!((hi.final_speed_mps() - v_last).abs() < (lo.final_speed_mps() - v_last).abs());
}
