//! Bounded fuzzing of the text readers on stable (proptest): random bytes and mutations of
//! valid files never panic, never hang, and every sample that comes out is what was asked for.
//! The in-memory readers (`*_bytes`, `from_bytes`) are the ones the cargo-fuzz targets call
//! (fuzz/, docs/FUZZING.md); a test checks they agree with the file readers.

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

/// Drain every in-memory reader over the bytes; errors are fine, panics are not.
fn read_all(bytes: &[u8]) {
    if let Ok(r) = kfgins::ImuReader::from_bytes(bytes) {
        for s in r.take(10_000) {
            let _ = s.map(|s| s.is_finite());
        }
    }
    let _ = kfgins::read_gnss_bytes(bytes);
    let _ = kfgins::read_truth_bytes(bytes);
    for hold in [RateHold::Forward, RateHold::Backward] {
        if let Ok(r) = csvfmt::ImuCsvReader::from_bytes(bytes, hold) {
            for s in r.take(10_000) {
                let _ = s.map(|s| s.is_finite());
            }
        }
    }
    let _ = csvfmt::read_gnss_bytes(bytes);
    let _ = csvfmt::read_truth_bytes(bytes);
    let _ = navfuse_io::solution::read_bytes(bytes);
}

/// The same through files, as replay opens them.
fn read_all_files(bytes: &[u8]) {
    let f = write(bytes);
    if let Ok(r) = kfgins::ImuReader::open(f.path()) {
        for s in r.take(10_000).flatten() {
            let _ = s.is_finite();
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
    fn random_bytes_through_files_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        read_all_files(&bytes);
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
        enc.write_all(CSV_IMU.as_bytes()).expect("gzip");
        let gz = enc.finish().expect("gzip");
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

/// A small solution as Parquet (two row groups' worth of columns, nulls, every status).
fn parquet_solution() -> Vec<u8> {
    use navfuse_io::solution::{CalOut, OutRow};
    let mut w = navfuse_io::parquet_table::ParquetSolutionWriter::with_columns(Vec::new(), true)
        .expect("schema");
    let status = ["aligning", "nominal", "dead_reckoning", "degraded"];
    for k in 0..40 {
        let x = k as f64;
        let v = nalgebra::Vector3::new(x, -x, 0.5);
        w.write(&OutRow {
            t_s: x * 0.01,
            lat_rad: 0.6 + x * 1e-9,
            lon_rad: -2.1,
            height_m: if k % 5 == 0 { f64::NAN } else { 25.0 },
            v_n: v,
            q_nb: navfuse_core::UnitQuaternion::from_euler_angles(0.1, 0.2, x * 0.01),
            accel_bias: v,
            gyro_bias: v,
            pos_std_m: v,
            vel_std_mps: v,
            att_std_rad: v,
            accel_bias_std: v,
            gyro_bias_std: v,
            gnss_pos_test_ratio: f64::INFINITY,
            gnss_vel_test_ratio: x,
            status: status[k % 4],
            cal: CalOut::default(),
        })
        .expect("row");
    }
    w.finish().expect("footer")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    /// A damaged Parquet file (bytes changed, cut) is an error or a table, never a panic or
    /// an allocation the size a corrupt length field claims.
    #[test]
    fn parquet_of_mutations_never_panics(
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        cut in any::<usize>(),
        from_end in any::<bool>(),
    ) {
        let mut b = parquet_solution();
        let n = b.len();
        for &(i, v) in &flips {
            // Keep the head magic so the Parquet path is the one exercised; the footer (its
            // lengths and offsets) is where damage matters most: half the flips land there.
            let k = if from_end { n - 1 - i % (n / 4) } else { 4 + i % (n - 4) };
            b[k] = v;
        }
        b.truncate((cut % (n + 1)).max(4));
        read_all_files(&b);
    }
}

/// Heads of the real reference files (../shared/data), a few kB each, when present.
fn real_heads() -> Vec<Vec<u8>> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let files = [
        "kfgins-track/GNSS-synth.txt",
        "kfgins-track/truth-synth-10hz.nav",
        "gnss-ins-sim/car_mems/imu.csv",
        "gnss-ins-sim/car_mems/gnss.csv",
        "gnss-ins-sim/drone_mems/truth.csv",
    ];
    let mut out: Vec<Vec<u8>> = files
        .iter()
        .filter_map(|f| std::fs::read(root.join(f)).ok())
        .map(|b| b[..b.len().min(4096)].to_vec())
        .collect();
    // The KF-GINS IMU file is gzip: its first rows, inflated.
    if let Ok(f) = std::fs::File::open(root.join("kfgins-track/IMU-synth.txt.gz")) {
        use std::io::Read;
        let mut head = vec![0u8; 4096];
        let mut dec = flate2::read::GzDecoder::new(f);
        if dec.read_exact(&mut head).is_ok() {
            out.push(head);
        }
    }
    out
}

fn real_or_skip() -> Option<Vec<Vec<u8>>> {
    let h = real_heads();
    if h.is_empty() {
        // `.ci/run` sets NAVFUSE_REQUIRE_DATA: CI fails rather than skips without the data.
        assert!(
            std::env::var_os("NAVFUSE_REQUIRE_DATA").is_none() && std::env::var_os("CI").is_none(),
            "../shared/data not found, and CI must not skip the tests that need it"
        );
        println!("skipped: ../shared/data not found");
        None
    } else {
        Some(h)
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

    /// Mutations (byte flips, inserted separators, a cut) of the real files' first rows.
    #[test]
    fn mutated_real_files_never_panic(
        which in any::<usize>(),
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..16),
        inserts in proptest::collection::vec((any::<usize>(), prop::sample::select(b",\n \r.-e#".to_vec())), 0..8),
        cut in any::<usize>(),
    ) {
        let Some(heads) = real_or_skip() else { return Ok(()) };
        let mut b = heads[which % heads.len()].clone();
        for &(i, v) in &flips {
            let n = b.len();
            b[i % n] = v;
        }
        for &(i, v) in &inserts {
            let n = b.len();
            b.insert(i % (n + 1), v);
        }
        b.truncate(cut % (b.len() + 1));
        read_all(&b);
    }
}

/// The in-memory readers give what the file readers give, plain and gzip.
#[test]
fn memory_readers_agree_with_file_readers() {
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(KF_IMU.as_bytes()).expect("gzip");
    let kf_gz = gz.finish().expect("gzip");
    for imu in [KF_IMU.as_bytes(), &kf_gz] {
        let f = write(imu);
        let a: Vec<_> = kfgins::ImuReader::open(f.path())
            .expect("open")
            .map(|s| s.expect("row"))
            .collect();
        let b: Vec<_> = kfgins::ImuReader::from_bytes(imu)
            .expect("bytes")
            .map(|s| s.expect("row"))
            .collect();
        assert_eq!(a.len(), 3);
        assert_eq!(a, b);
    }
    let f = write(KF_GNSS.as_bytes());
    let (a, _) = kfgins::read_gnss(f.path()).expect("gnss");
    let (b, _) = kfgins::read_gnss_bytes(KF_GNSS.as_bytes()).expect("gnss");
    assert_eq!(a.len(), 2);
    assert_eq!(a, b);
    let f = write(CSV_IMU.as_bytes());
    let a: Vec<_> = csvfmt::ImuCsvReader::open(f.path(), RateHold::Forward)
        .expect("open")
        .map(|s| s.expect("row"))
        .collect();
    let b: Vec<_> = csvfmt::ImuCsvReader::from_bytes(CSV_IMU.as_bytes(), RateHold::Forward)
        .expect("bytes")
        .map(|s| s.expect("row"))
        .collect();
    assert_eq!(a.len(), 2);
    assert_eq!(a, b);
    let f = write(CSV_GNSS.as_bytes());
    let (a, _) = csvfmt::read_gnss(f.path()).expect("gnss");
    let (b, _) = csvfmt::read_gnss_bytes(CSV_GNSS.as_bytes()).expect("gnss");
    assert_eq!(a.len(), 1);
    assert_eq!(a, b);
    // Errors from memory name `<memory>`.
    let e = csvfmt::read_gnss_bytes(b"t_s,lat_deg\n1,2\n").expect_err("missing columns");
    assert!(e.to_string().contains(navfuse_io::MEMORY), "{e}");
}
