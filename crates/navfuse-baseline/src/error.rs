//! Errors of the baseline runs. Reading errors stay `navfuse_io::ReadError` (file and line);
//! config errors are [`crate::config::ConfigError`].

use crate::kf::KfError;

#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    #[error("no usable IMU samples ({skipped} with a zero-length interval or non-finite values)")]
    NoImuSamples { skipped: usize },
    #[error("the speed series is empty")]
    EmptySpeedSeries,
    #[error("speed series row {index}: t_s = {t_s}, speed_mps = {speed_mps}: not finite")]
    NonFiniteSpeed {
        index: usize,
        t_s: f64,
        speed_mps: f64,
    },
    #[error("speed series row {index}: t_s = {t_s} is not after the previous row's {t_prev_s}")]
    TimeNotIncreasing {
        index: usize,
        t_s: f64,
        t_prev_s: f64,
    },
    #[error("filter step at t = {t_s} s: {source}")]
    Filter {
        t_s: f64,
        #[source]
        source: KfError,
    },
    #[error("compare: {0}")]
    Compare(String),
}
