//! Settings of the study's filters, from a small TOML file or built in code.
//!
//! ```toml
//! # every key optional; the defaults are the study's
//! process_noise_var = 1e-3      # q in Q = q * I, added once per prediction step
//! measurement_noise_var = 1.0   # R
//! initial_state_var = 1.0       # p0 in P0 = p0 * I
//! ```
//!
//! The study writes every matrix as an identity (`P0 = I`, `R = I`) and gives no noise model,
//! so its process noise is read here the same way: `Q = q * I`, per step, not scaled by `dt`
//! (a white-jerk or white-acceleration model would scale with `dt`; the study has none).
//! Consequences worth knowing: the variances mix units (m^2, (m/s)^2, (m/s^2)^2 on the
//! diagonal, all set to the same number), and the same `q` means more process noise per
//! second at a higher sample rate. One config drives both filters; `R` is in (m/s^2)^2 for
//! the accelerometer filter and (m/s)^2 for the speed filter.

use crate::kf::{SeedKf3, SpeedKf2};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::Deserialize;
use std::path::Path;

/// Default `q` of `Q = q * I`: small, so that the filters smooth (the study gives no value).
pub const DEFAULT_PROCESS_NOISE_VAR: f64 = 1e-3;
/// The study's `R = I`.
pub const DEFAULT_MEASUREMENT_NOISE_VAR: f64 = 1.0;
/// The study's `P0 = I`.
pub const DEFAULT_INITIAL_STATE_VAR: f64 = 1.0;

/// Largest variance accepted for any key (catches unit slips such as 1e12).
const MAX_VAR: f64 = 1e6;

#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SeedKfConfig {
    /// `q` of `Q = q * I`, added once per prediction step (state units squared).
    pub process_noise_var: f64,
    /// `R`: variance of the scalar measurement (measurement unit squared).
    pub measurement_noise_var: f64,
    /// `p0` of `P0 = p0 * I` (state units squared).
    pub initial_state_var: f64,
}

impl Default for SeedKfConfig {
    fn default() -> Self {
        SeedKfConfig {
            process_noise_var: DEFAULT_PROCESS_NOISE_VAR,
            measurement_noise_var: DEFAULT_MEASUREMENT_NOISE_VAR,
            initial_state_var: DEFAULT_INITIAL_STATE_VAR,
        }
    }
}

/// The one error of navfuse's config readers: file, line and column, key, message.
pub use navfuse_config::ConfigError;

impl SeedKfConfig {
    /// Load and validate a TOML file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            path: path.display().to_string(),
            source: e,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate TOML text; `path` is only used in messages.
    pub fn parse(text: &str, path: &str) -> Result<Self, ConfigError> {
        let cfg: SeedKfConfig = toml::from_str(text)
            .map_err(|e| ConfigError::syntax(path, text, &e.to_string(), e.span()))?;
        let spans = navfuse_config::Spans::parse(text);
        cfg.check(path, Some(&spans))?;
        Ok(cfg)
    }

    /// Validate values built in code or from flags (`source` names them in messages).
    pub fn validate(&self, source: &str) -> Result<(), ConfigError> {
        self.check(source, None)
    }

    /// The ranges; a message names the key at its line when `spans` (of the file) are given.
    fn check(&self, path: &str, spans: Option<&navfuse_config::Spans>) -> Result<(), ConfigError> {
        let invalid = |key: &str, value: f64, msg: &str| ConfigError::Invalid {
            path: path.to_string(),
            at: spans.and_then(|s| s.at(key)),
            key: key.to_string(),
            value: Some(value.to_string()),
            msg: msg.to_string(),
        };
        let q = self.process_noise_var;
        if !(q.is_finite() && (0.0..=MAX_VAR).contains(&q)) {
            return Err(invalid(
                "process_noise_var",
                q,
                &format!("accepted range is [0, {MAX_VAR}]"),
            ));
        }
        for (key, v) in [
            ("measurement_noise_var", self.measurement_noise_var),
            ("initial_state_var", self.initial_state_var),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= MAX_VAR) {
                return Err(invalid(
                    key,
                    v,
                    &format!("accepted range is (0, {MAX_VAR}]"),
                ));
            }
        }
        Ok(())
    }

    /// The accelerometer filter at rest at the origin: `x0 = 0`, `P0 = p0 I`, `Q = q I`, `R`.
    pub fn seed_kf3(&self) -> SeedKf3 {
        SeedKf3::new(
            Vector3::zeros(),
            Matrix3::identity() * self.initial_state_var,
            Matrix3::identity() * self.process_noise_var,
            self.measurement_noise_var,
        )
    }

    /// The speed filter at distance 0 and speed `speed0_mps`: `P0 = p0 I`, `Q = q I`, `R`.
    pub fn speed_kf2(&self, speed0_mps: f64) -> SpeedKf2 {
        SpeedKf2::new(
            Vector2::new(0.0, speed0_mps),
            Matrix2::identity() * self.initial_state_var,
            Matrix2::identity() * self.process_noise_var,
            self.measurement_noise_var,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_the_study_defaults() {
        let c = SeedKfConfig::parse("# nothing\n", "t.toml").expect("parses");
        assert_eq!(c, SeedKfConfig::default());
        assert_eq!(c.initial_state_var, 1.0);
        assert_eq!(c.measurement_noise_var, 1.0);
        assert_eq!(c.process_noise_var, 1e-3);
    }

    #[test]
    fn keys_are_read() {
        let c = SeedKfConfig::parse(
            "process_noise_var = 0.5\nmeasurement_noise_var = 2\ninitial_state_var = 3.0\n",
            "t.toml",
        )
        .expect("parses");
        assert_eq!(
            c,
            SeedKfConfig {
                process_noise_var: 0.5,
                measurement_noise_var: 2.0,
                initial_state_var: 3.0
            }
        );
    }

    #[test]
    fn unknown_key_is_rejected_with_its_line() {
        let e = SeedKfConfig::parse("process_noise_var = 0.5\nprocess_noise = 1\n", "t.toml")
            .expect_err("unknown key");
        let msg = e.to_string();
        assert!(
            msg.contains("t.toml") && msg.contains("process_noise") && msg.contains("line 2"),
            "{msg}"
        );
    }

    #[test]
    fn other_tables_are_rejected() {
        let e = SeedKfConfig::parse("[imu]\nrate_hz = 200\n", "t.toml").expect_err("table");
        assert!(e.to_string().contains("imu"), "{e}");
    }

    #[test]
    fn bad_value_names_key_and_line() {
        let e = SeedKfConfig::parse("\nmeasurement_noise_var = 0\n", "t.toml").expect_err("zero R");
        let msg = e.to_string();
        assert!(
            msg.starts_with("t.toml:2: `measurement_noise_var` = 0"),
            "{msg}"
        );
        let e = SeedKfConfig {
            process_noise_var: -1.0,
            ..SeedKfConfig::default()
        }
        .validate("flags")
        .expect_err("negative q");
        assert!(e.to_string().contains("process_noise_var"), "{e}");
    }

    #[test]
    fn wrong_type_is_a_syntax_error_with_line() {
        let e =
            SeedKfConfig::parse("\n\ninitial_state_var = \"one\"\n", "t.toml").expect_err("string");
        assert!(e.to_string().contains("line 3"), "{e}");
    }
}
