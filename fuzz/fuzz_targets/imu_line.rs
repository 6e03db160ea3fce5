//! The serial CSV-line IMU protocol (`t_s,gx,gy,gz,ax,ay,az` per line).
#![no_main]
use libfuzzer_sys::fuzz_target;
use navfuse_live::{ImuLineDecoder, Lines, SerialSource};

fuzz_target!(|data: &[u8]| {
    let cut = data.first().map_or(0, |&b| b as usize % (data.len() + 1));
    let mut src = SerialSource::new("imu", "/nonexistent", 115_200, Lines::new(ImuLineDecoder::new()));
    src.feed(&data[..cut]);
    src.feed(&data[cut..]);
    while src.take_ready().is_some() {}
});
