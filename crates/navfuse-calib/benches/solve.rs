//! Calibration benchmarks: `cargo bench -p navfuse-calib`. Figures are reported, never asserted.
//!
//! - `lm_step_*`: one damped Gauss-Newton step, `[J; sqrt(lambda) D] dx = [-r; 0]` by
//!   Householder QR, with faer (what the library uses) and nalgebra's dynamic QR, at the
//!   shape of a 12-pose recording (6 rows per pose + 3 per rotation = 105 rows, 21 + 36 = 57
//!   unknowns) and at the shapes one row per sample would give (10,000 and 100,000 rows);
//! - `calibrate_10_min`: the whole library call on a 10-minute 200 Hz recording (12 poses of
//!   47 s, 3 s rotations), pose detection included.

use nalgebra::DMatrix;
use navfuse_calib::solve::{damped_step, damped_step_nalgebra};
use navfuse_calib::{calibrate, CalOptions};
use navfuse_sim::{simulate, ImuErrors, Origin, Scenario, SimConfig};
use std::sync::OnceLock;

fn main() {
    divan::main();
}

/// A well-conditioned pseudo-random matrix (a fixed linear congruential stream, so both
/// libraries factor the same numbers).
fn jacobian(rows: usize, cols: usize) -> (DMatrix<f64>, Vec<f64>) {
    let mut x: u64 = 0x1234_5678;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let j = DMatrix::from_fn(rows, cols, |_, _| next());
    let r = (0..rows).map(|_| next()).collect();
    (j, r)
}

const SHAPES: [usize; 3] = [105, 10_000, 100_000];

#[divan::bench(args = SHAPES, sample_count = 20)]
fn lm_step_faer(b: divan::Bencher, rows: usize) {
    let (j, r) = jacobian(rows, 57);
    let jf = faer::Mat::<f64>::from_fn(rows, 57, |i, c| j[(i, c)]);
    b.bench(|| damped_step(divan::black_box(jf.as_ref()), &r, 1e-3));
}

#[divan::bench(args = SHAPES, sample_count = 20)]
fn lm_step_nalgebra(b: divan::Bencher, rows: usize) {
    let (j, r) = jacobian(rows, 57);
    b.bench(|| damped_step_nalgebra(divan::black_box(&j), &r, 1e-3));
}

fn ten_minutes() -> &'static Vec<navfuse_core::ImuSample> {
    static IMU: OnceLock<Vec<navfuse_core::ImuSample>> = OnceLock::new();
    IMU.get_or_init(|| {
        let mut cfg = SimConfig::new(Scenario::multi_position(47.0, 3.0));
        cfg.imu_rate_hz = 200.0;
        cfg.imu_errors = ImuErrors::uncalibrated_mems(1);
        simulate(&cfg).expect("valid").imu
    })
}

#[divan::bench(sample_count = 5)]
fn calibrate_10_min(b: divan::Bencher) {
    let imu = ten_minutes();
    let o = Origin::default();
    let opts = CalOptions::at(o.lat_rad, o.height_m);
    b.bench(|| calibrate(divan::black_box(imu), &opts).expect("calibration"));
}
