//! navfuse filter: the error-state EKF and its aiding modules. It sees normalised samples
//! (`navfuse_core::Sample`), never bytes, and knows nothing of files or clocks.
//!
//! Error-state convention (Shin 2005, as in KF-GINS): position and velocity errors are
//! estimate minus truth in NED; the attitude error `phi` satisfies
//! `c_nb_est = (I - [phi x]) c_nb_true`; bias and scale-factor errors are truth minus
//! estimate. Feedback therefore subtracts position/velocity, rotates attitude by `exp(phi)`
//! on the navigation side, and adds to the sensor-error estimates.

pub mod aiding;
pub mod align;
pub mod baro;
pub mod chi2;
pub mod cpu;
pub mod eskf;
pub mod gnss;
pub mod heading;
pub mod inmotion;
pub mod layout;
pub mod mag;
pub mod model;
pub mod navigator;
pub mod nhc;
pub mod odo;
pub mod params;
pub mod smoother;
pub mod zupt;

pub use align::{AlignMethod, AlignParams, Alignment, Engine};
pub use eskf::{Calibration, Eskf, FilterError};
pub use navigator::{Event, Navigator, OutputRate, SolutionRow, Stats, Status};
pub use params::{
    BaroParams, CalibrationParams, Drift, FaultParams, GnssParams, HeadingParams, ImuNoise,
    Initial, MagParams, NavigatorParams, NhcParams, OdoParams, QualityParams, ZuptParams,
};
