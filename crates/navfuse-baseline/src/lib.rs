//! Baselines from the project's founding study, kept to show what the full GPS/INS filter
//! buys: two linear 1-D Kalman filters, reproduced as the study wrote them.
//!
//! * [`SeedKf3`], per body axis: state `[distance, velocity, acceleration]`,
//!   `F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]`, the measured acceleration observed
//!   (`H = [0, 0, 1]`). [`run_accel_baseline`] feeds it IMU specific force with the
//!   recording's mean removed ("calibration": gravity and bias go only while the attitude is
//!   constant; that limit is the point of the baseline).
//! * [`SpeedKf2`]: state `[distance, speed]`, `F = [[1, dt], [0, 1]]`, GNSS speed observed
//!   (`H = [0, 1]`). [`run_speed_baseline`] turns a speed series into distance travelled.
//!
//! Defaults as in the study: `P0 = I`, `R = I`; the process noise is `Q = q * I` per step
//! with `q = 1e-3` (see [`SeedKfConfig`] for why and what that implies).
//!
//! Nothing here reads attitude, position or gravity: body axes and one time base only.

pub mod accel;
pub mod compare;
pub mod config;
pub mod error;
pub mod kf;
pub mod speed;

pub use accel::{run_accel_baseline, AccelBaselineResult, AccelRow, ACCEL_SERIES_INTERVAL_S};
pub use compare::{compare_table, compare_table_at, trajectory_track, TrackPoint, COMPARE_AT_S};
pub use config::{ConfigError, SeedKfConfig};
pub use error::BaselineError;
pub use kf::{Innovation, KfError, SeedKf3, SpeedKf2};
pub use speed::{
    gnss_speed_series, read_speed_csv, run_speed_baseline, SpeedBaselineResult, SpeedRow,
};
