//! u-blox UBX as a serial port delivers it: frame search, checksum, NAV-PVT decoding.
#![no_main]
use libfuzzer_sys::fuzz_target;
use navfuse_live::{SerialSource, UbxDecoder};

fuzz_target!(|data: &[u8]| {
    // Split into two reads so that frames cut across reads are exercised too.
    let cut = data.first().map_or(0, |&b| b as usize % (data.len() + 1));
    let mut src = SerialSource::new("gnss", "/nonexistent", 115_200, UbxDecoder::new(0.0));
    src.feed(&data[..cut]);
    src.feed(&data[cut..]);
    while let Some(s) = src.take_ready() {
        assert!(s.t_s().is_finite());
    }
});
