//! Solution writer benchmarks: `cargo bench -p navfuse-io`. Figures are reported, never
//! asserted. A replay at the IMU rate spends most of its time here (one CSV row per IMU
//! sample), so a change to the schema or the writers is measured with this.

use nalgebra::{UnitQuaternion, Vector3};
use navfuse_io::solution::{CalOut, JsonLineWriter, OutRow, SolutionWriter};

fn main() {
    divan::main();
}

const ROWS: usize = 10_000;

/// Rows of a plausible run: values with many digits, most test ratios absent.
fn rows() -> Vec<OutRow> {
    (0..ROWS)
        .map(|i| {
            let f = i as f64 * 1.0e-3 + 0.123456789;
            let v = Vector3::new(f, -f * 0.37, f * 1.3e-5);
            OutRow {
                t_s: 456300.0 + f,
                lat_rad: 0.53 + f * 1e-7,
                lon_rad: 1.99 - f * 1e-7,
                height_m: 20.0 + f,
                v_n: v,
                q_nb: UnitQuaternion::from_euler_angles(0.01 * f, -0.02, 2.9 - f * 1e-3),
                accel_bias: v * 1e-4,
                gyro_bias: v * 1e-6,
                pos_std_m: v + Vector3::repeat(0.1),
                vel_std_mps: v * 1e-2,
                att_std_rad: v * 1e-5,
                accel_bias_std: v * 1e-5,
                gyro_bias_std: v * 1e-7,
                gnss_pos_test_ratio: if i % 200 == 0 { f } else { f64::NAN },
                gnss_vel_test_ratio: f64::NAN,
                status: "nominal",
                cal: CalOut::default(),
            }
        })
        .collect()
}

/// 10,000 CSV rows formatted (to `io::sink`: the formatting alone; divide by 10,000 for a row).
#[divan::bench(args = [false, true])]
fn csv_rows(b: divan::Bencher, calibration: bool) {
    let rows = rows();
    b.bench_local(|| {
        let mut w = SolutionWriter::with_columns(std::io::sink(), calibration).expect("header");
        for r in &rows {
            w.write(divan::black_box(r)).expect("write");
        }
        w.finish().expect("finish")
    });
}

/// 10,000 JSON lines formatted into a reused buffer.
#[divan::bench(args = [false, true])]
fn json_lines(b: divan::Bencher, calibration: bool) {
    let rows = rows();
    let mut out = Vec::with_capacity(ROWS * 2048);
    b.bench_local(|| {
        out.clear();
        let mut w = JsonLineWriter::new(calibration);
        for r in &rows {
            w.write(divan::black_box(r), &mut out);
        }
        out.len()
    });
}
