//! The solution CSV as `evaluate` and `report` read it back.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = navfuse_io::solution::read_bytes(data);
});
