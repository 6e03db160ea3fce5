//! navfuse simulator: analytic truth trajectories, exact IMU increments, seeded IMU and GNSS
//! error models, and writers for the generic CSV format.
//!
//! Its first job is to test the mechanisation and the filter, so the error-free IMU must be
//! *exact*, not merely plausible: an error of 1e-10 rad/s or 1e-7 m/s^2 already shows as
//! centimetres after ten minutes of free inertial navigation. Hence:
//!
//! * trajectories ([`Trajectory`]) are sums of smooth ramps with closed-form derivatives, so
//!   velocity, acceleration, attitude and body rate are exact at any instant (nothing is
//!   differentiated numerically);
//! * only geodetic position is integrated numerically, by RK4 with millisecond steps;
//! * increments are integrals of the exact rates over each IMU interval by 4-point
//!   Gauss-Legendre quadrature, split at the trajectory's knots.
//!
//! Conventions are navfuse-core's: NED navigation frame, FRD body, `q_nb` / `c_nb` take body
//! vectors into NED, SI units and radians inside, degrees only in the CSV files. Time starts at
//! 0 at the trajectory origin.
//!
//! ```
//! use navfuse_sim::{simulate, GnssConfig, ImuErrors, Scenario, SimConfig};
//! let mut cfg = SimConfig::new(Scenario::car(120.0));
//! cfg.imu_errors = ImuErrors::mems();
//! cfg.gnss = Some(GnssConfig::standalone());
//! cfg.seed = 7;
//! let run = simulate(&cfg).expect("valid config");
//! assert_eq!(run.imu.len(), 12_000);
//! assert_eq!(run.gnss.len(), 121);
//! ```

pub mod config_toml;
pub mod csv;
pub mod dataset;
mod error;
pub mod gnss;
pub mod imu;
pub mod odo;
pub mod profile;
pub mod random;
pub mod sim;
pub mod trajectory;

pub use csv::{write_gnss_csv, write_imu_csv, write_truth_csv};
pub use error::SimError;
pub use gnss::{GnssConfig, Outage};
pub use imu::{BiasDrift, ImuErrors, SensorErrors};
pub use odo::{wheel_speeds, write_odo_csv, OdoConfig};
pub use profile::{Profile, Ramp};
pub use sim::{simulate, Integration, SimConfig, SimRun, TruthRow};
pub use trajectory::{
    Kinematics, Origin, Scenario, Trajectory, TrajectoryBuilder, MULTI_POSITION_POSES_DEG,
};
