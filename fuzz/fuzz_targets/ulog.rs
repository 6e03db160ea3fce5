//! PX4 ULog: the magic is forced so that every input reaches the ULog reader.
#![no_main]
use libfuzzer_sys::fuzz_target;

const MAGIC: &[u8] = b"ULog\x01\x12\x35";

fuzz_target!(|data: &[u8]| {
    let owned;
    let bytes = if data.starts_with(MAGIC) {
        data
    } else {
        owned = [MAGIC, data].concat();
        &owned
    };
    if let Ok(d) = navfuse_logs::read_bytes(bytes) {
        let s = &d.stats;
        assert_eq!(s.bytes_in_records + s.bytes_skipped(), s.bytes_total);
    }
});
