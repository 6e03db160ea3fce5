//! ArduPilot DataFlash `.bin`: a record header is forced so every input reaches the reader.
#![no_main]
use libfuzzer_sys::fuzz_target;

const HEAD: &[u8] = &[0xA3, 0x95];

fuzz_target!(|data: &[u8]| {
    let owned;
    let bytes = if data.starts_with(HEAD) {
        data
    } else {
        owned = [HEAD, data].concat();
        &owned
    };
    if let Ok(d) = navfuse_logs::read_bytes(bytes) {
        let s = &d.stats;
        assert_eq!(s.bytes_in_records + s.bytes_skipped(), s.bytes_total);
    }
});
