//! Configuration errors. A simulation either runs exactly as configured or refuses to start;
//! it never silently adjusts a rate or clamps a parameter.

/// Why a simulation configuration was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A rate, duration, correlation time or step that must be finite and positive was not.
    #[error("{what} must be finite and positive, got {value}")]
    NotPositive { what: &'static str, value: f64 },
    /// A standard deviation or similar magnitude that must be finite and non-negative was not.
    #[error("{what} must be finite and non-negative, got {value}")]
    Negative { what: &'static str, value: f64 },
    /// A parameter that must be finite was not.
    #[error("{what} must be finite, got {value}")]
    NotFinite { what: &'static str, value: f64 },
    /// Truth and GNSS epochs are placed on IMU interval boundaries, so their rates must divide
    /// the IMU rate exactly.
    #[error("{what} rate {rate_hz} Hz must divide the IMU rate {imu_rate_hz} Hz")]
    RateNotDivisor {
        what: &'static str,
        rate_hz: f64,
        imu_rate_hz: f64,
    },
    /// The sub-interval count of the quadrature must be at least one.
    #[error("integration.sub_intervals must be at least 1")]
    NoSubIntervals,
}
