//! navfuse math core: frames, WGS-84 geodesy, normal gravity, rotations and the strapdown
//! mechanisation. This crate knows nothing of files, clocks or threads.
//!
//! # Conventions (written once, here)
//!
//! * Frame letters: `i` inertial, `e` ECEF, `n` local-level NED (north, east, down),
//!   `b` body FRD (forward, right, down), `s` sensor.
//! * A vector carries its frame as a suffix: `v_n` is a velocity resolved in NED, `f_b` the
//!   specific force in body, `omega_ib_b` the body rate relative to inertial space in body.
//! * **Rotations read target-from-source**: `q_nb` / `c_nb` take a body vector into NED,
//!   `v_n = q_nb * v_b`. Euler angles are ZYX (yaw, then pitch, then roll) of `c_nb`.
//! * SI units and radians everywhere inside. Degrees, deg/h, mGal and friends exist only at
//!   the edges (config files, file formats, output columns), converted with the constants in
//!   [`units`].
//! * Positions are geodetic latitude and longitude (rad) and height above the WGS-84
//!   ellipsoid (m). Position errors are small NED displacements in metres.
//! * Gyro samples measure `omega_ib_b` (Earth rate included); accelerometers measure specific
//!   force (level at rest: `f_b = [0, 0, -g]`).

pub mod calibration;
pub mod rotation;
pub mod sample;
pub mod strapdown;
pub mod units;
pub mod wgs84;
pub mod window;

pub use calibration::{ImuCalibration, ImuEdge, TriadErrors};
pub use nalgebra::{Matrix3, UnitQuaternion, Vector3};
pub use sample::{
    BaroSample, GnssFix, GnssHeading, GnssSample, HeadingOf, ImuSample, MagSample, OdoSample,
    Sample, VelAxes,
};
pub use strapdown::{NavState, Strapdown};
pub use window::Window;
