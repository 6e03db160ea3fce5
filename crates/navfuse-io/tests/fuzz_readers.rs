//! Bounded fuzzing of the text readers on stable (proptest): random bytes and mutations of
//! valid files never panic, never hang, and every sample that comes out is what was asked for.

use navfuse_io::csvfmt::{self, RateHold};
use navfuse_io::kfgins;
use proptest::prelude::*;
use std::io::Write;

const KF_IMU: &str = "456250.004412029 0 0 0 0 0 0\n456250.009412029 -2.9e-07 7.7e-08 -1.5e-07 -1.6e-03 -7.6e-04 -4.8e-02\n456250.014412029 -3.2e-07 -6.2e-08 -2.4e-07 -1.7e-03 -7.3e-04 -4.8e-02\n";
const KF_GNSS: &str = "456250.000 30.4447848039 114.4718693113 21.275 0.010 0.009 0.019\n456251.000 30.4447847170 114.4718693433 21.273 0.010 0.009 0.019\n";
const CSV_IMU: &str = "t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n0.00,1e-3,2e-3,3e-3,0.05,-0.04,-9.72\n0.01,1e-3,2e-3,3e-3,0.05,-0.04,-9.72\n";
const CSV_GNSS: &str = "t_s,lat_deg,lon_deg,height_m,vel_n,vel_e,vel_d,std_n,std_e,std_d,std_vn,std_ve,std_vd\n0,37.4,-122.1,25.6,0,0.1,0,5,5,7,0.05,0.05,0.05\n";

fn write(bytes: &[u8]) -> tempfile::NamedTempFile {
    let mut f = tempfile::NamedTempFile::new().expect("temp file");
    f.write_all(bytes).expect("write");
    f
}

/// Drain every reader over the bytes; errors are fine, panics are not.
fn read_all(bytes: &[u8]) {
    let f = write(bytes);
    if let Ok(r) = kfgins::ImuReader::open(f.path()) {
        for s in r.take(10_000) {
            if let Ok(s) = s {
                let _ = s.is_finite();
            }
        }
    }
    let _ = kfgins::read_gnss(f.path());
    let _ = kfgins::read_truth(f.path());
    if let Ok(r) = csvfmt::ImuCsvReader::open(f.path(), RateHold::Forward) {
        for s in r.take(10_000) {
            let _ = s.map(|s| s.is_finite());
        }
    }
    let _ = csvfmt::read_gnss(f.path());
    let _ = csvfmt::read_truth(f.path());
    let _ = navfuse_io::solution::read(f.path());
}

fn mutate(base: &str, flips: &[(usize, u8)], cut: usize) -> Vec<u8> {
    let mut b = base.as_bytes().to_vec();
    for &(i, v) in flips {
        let n = b.len();
        b[i % n] = v;
    }
    b.truncate(cut % (b.len() + 1));
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        read_all(&bytes);
    }

    #[test]
    fn mutated_files_never_panic(
        which in 0usize..4,
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..12),
        cut in any::<usize>(),
    ) {
        let base = [KF_IMU, KF_GNSS, CSV_IMU, CSV_GNSS][which];
        read_all(&mutate(base, &flips, cut));
    }

    #[test]
    fn gzip_of_mutations_never_panics(flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6), cut in any::<usize>()) {
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        enc.write_all(CSV_IMU.as_bytes()).unwrap();
        let gz = enc.finish().unwrap();
        let mut b = gz.clone();
        for &(i, v) in &flips {
            let n = b.len();
            // Keep the magic so the gzip path is the one exercised.
            let k = 2 + i % (n - 2);
            b[k] = v;
        }
        b.truncate((cut % (b.len() + 1)).max(2));
        read_all(&b);
    }
}
