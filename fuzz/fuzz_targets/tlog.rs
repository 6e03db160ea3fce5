//! MAVLink tlog framing (8-byte stamp + v1/v2 frame), through the format detection.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(d) = navfuse_logs::read_bytes(data) {
        // The byte account must close whatever the input.
        let s = &d.stats;
        assert_eq!(s.bytes_in_records + s.bytes_skipped(), s.bytes_total);
    }
});
