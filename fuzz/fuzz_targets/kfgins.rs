//! KF-GINS text: IMU increments, GNSS and truth `.nav`, plain or gzip.
#![no_main]
use libfuzzer_sys::fuzz_target;
use navfuse_io::kfgins;

fuzz_target!(|data: &[u8]| {
    if let Ok(r) = kfgins::ImuReader::from_bytes(data) {
        for s in r {
            let _ = s.map(|s| s.is_finite());
        }
    }
    let _ = kfgins::read_gnss_bytes(data);
    let _ = kfgins::read_truth_bytes(data);
});
