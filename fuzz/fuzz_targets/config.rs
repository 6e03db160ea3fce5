//! TOML: the sensor config (parse, validate, convert to SI) and the live sources/sinks file.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(e) = navfuse_config::parse(text, "fuzz.toml") {
        // Errors name the file they are about.
        assert!(e.to_string().contains("fuzz.toml"));
    }
    let _ = navfuse_live::LiveConfig::parse(text, "fuzz-live.toml");
});
