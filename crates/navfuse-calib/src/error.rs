//! Why a recording gives no calibration.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum CalError {
    #[error("the recording has {found} IMU samples; a calibration needs at least {need}")]
    TooShort { found: usize, need: usize },
    #[error("IMU sample {index} (t = {t_s} s) is not finite (NaN or infinite value)")]
    NotFinite { index: usize, t_s: f64 },
    #[error("IMU sample {index} (t = {t_s} s) does not follow the one before it (time must increase and dt be positive)")]
    TimeOrder { index: usize, t_s: f64 },
    #[error("no static window of at least {min_pose_s} s found: the IMU moves in every window (hold each pose still, see the README's recording procedure)")]
    NoStaticWindows { min_pose_s: f64 },
    #[error("only {found} static poses found; the calibration needs at least {need} (the six faces up and down, held still)")]
    TooFewPoses { found: usize, need: usize },
    #[error("the poses are too close to each other: {distinct} orientations more than {min_sep_deg} deg apart (need {need}), smallest spread of the gravity directions {spread:.3} (need {min_spread}; six faces give 0.333)")]
    PosesTooClose {
        distinct: usize,
        need: usize,
        min_sep_deg: f64,
        spread: f64,
        min_spread: f64,
    },
    #[error("the calibration parameters are not all observable from these poses ({what})")]
    Unobservable { what: String },
    #[error("{what} must be finite (got {value})")]
    BadOption { what: &'static str, value: f64 },
}
