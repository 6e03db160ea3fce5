//! The live file's errors are the one config error (navfuse_config::ConfigError): the
//! section-qualified key, and the line of that key in this file (from the TOML parser's
//! spans), also where several tables share a key name.

use navfuse_config::{ConfigError, Position};
use navfuse_live::{LiveConfig, LiveError};

fn error(text: &str) -> ConfigError {
    match LiveConfig::parse(text, "live.toml") {
        Err(LiveError::Config(e)) => e,
        Err(e) => panic!("not a config error: {e}"),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

/// `rate_hz` and `connection` are keys of several tables here: the error is at the bad one.
const TEXT: &str = "\
[sources.mavlink]
connection = \"udpin:14550\"
imu_rate_hz = 200.0

[merge]
window_s = 0.2

[sinks]
csv = \"x.csv\"

[sinks.mavlink]
connection = \"udpout:127.0.0.1:14551\"
rate_hz = 10.0
";

#[test]
fn a_bad_value_is_reported_at_its_own_table_and_line() {
    LiveConfig::parse(TEXT, "live.toml").expect("valid");
    let cases = [
        (
            "rate_hz = 10.0",
            "rate_hz = -1.0",
            "sinks.mavlink.rate_hz",
            13,
        ),
        (
            "connection = \"udpout:127.0.0.1:14551\"",
            "connection = \"udpin:14551\"",
            "sinks.mavlink.connection",
            12,
        ),
        (
            "connection = \"udpin:14550\"",
            "connection = \"bogus\"",
            "sources.mavlink.connection",
            2,
        ),
        (
            "imu_rate_hz = 200.0",
            "imu_rate_hz = 0.0",
            "sources.mavlink.imu_rate_hz",
            3,
        ),
        ("window_s = 0.2", "window_s = -1", "merge.window_s", 6),
    ];
    for (good, bad, key, line) in cases {
        let text = TEXT.replace(good, bad);
        let e = error(&text);
        assert_eq!(e.key(), Some(key), "{e}");
        assert_eq!(e.position().map(|p| p.line), Some(line), "{e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!("live.toml:{line}: ")) && msg.contains(key),
            "{msg}"
        );
    }
}

#[test]
fn a_key_the_file_leaves_out_is_placed_at_its_table() {
    // The columns table lacks accel_z: the error points at the table's header (line 4).
    let text = "[sources.imu_serial]\nport = \"/dev/a\"\nbaud = 1\n\
                [sources.imu_serial.columns]\ngyro_x = 1\ngyro_y = 2\ngyro_z = 3\n\
                accel_x = 4\naccel_y = 5\n[sinks]\ncsv = \"x.csv\"\n";
    let e = error(text);
    assert_eq!(e.key(), Some("sources.imu_serial.columns.accel_z"));
    assert_eq!(e.position(), Some(Position { line: 4, column: 1 }));
    assert!(
        e.to_string()
            .starts_with("live.toml:4: sources.imu_serial.columns.accel_z is required"),
        "{e}"
    );
    // Two sources on different time bases: at the host-time one's table.
    let text = "[sources.imu_serial]\nport = \"/dev/a\"\nbaud = 1\nprotocol = \"vectornav\"\n\
                rate_hz = 200.0\n[sources.gnss_nmea]\nport = \"/dev/b\"\nbaud = 9600\n\
                [sinks]\ncsv = \"x.csv\"\n";
    let e = error(text);
    assert_eq!(e.key(), Some("sources.imu_serial"));
    assert_eq!(e.position().map(|p| p.line), Some(1), "{e}");
}

#[test]
fn schema_errors_carry_the_parser_position() {
    let e = error(&TEXT.replace("window_s = 0.2", "window_s = 0.2\nwindow = 1"));
    assert!(matches!(e, ConfigError::Syntax { .. }), "{e:?}");
    assert_eq!(e.position(), Some(Position { line: 7, column: 1 }), "{e}");
    assert!(e.to_string().contains("unknown field `window`"), "{e}");
}

/// A config built in code has no file: the message is the rule alone, and the live session
/// names it `live config`.
#[test]
fn values_built_in_code_name_the_key_without_a_line() {
    let mut c = LiveConfig::parse(TEXT, "live.toml").expect("valid");
    c.merge.window_s = f64::NAN;
    let e = c.validate().expect_err("NaN window");
    assert_eq!(e.position(), None);
    assert_eq!(
        e.to_string(),
        "merge.window_s must be a non-negative number of seconds"
    );
    let e = e.in_file("live config", None);
    assert_eq!(
        e.to_string(),
        "live config: merge.window_s must be a non-negative number of seconds"
    );
}
