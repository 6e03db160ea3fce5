//! Generic CSV: IMU rates (both hold rules), GNSS and truth, columns by header name.
#![no_main]
use libfuzzer_sys::fuzz_target;
use navfuse_io::csvfmt::{self, RateHold};

fuzz_target!(|data: &[u8]| {
    let hold = if data.len() % 2 == 0 { RateHold::Forward } else { RateHold::Backward };
    if let Ok(r) = csvfmt::ImuCsvReader::from_bytes(data, hold) {
        for s in r {
            let _ = s.map(|s| s.is_finite());
        }
    }
    let _ = csvfmt::read_gnss_bytes(data);
    let _ = csvfmt::read_truth_bytes(data);
});
