//! A trajectory row as read back from a solution or a reference (truth, onboard estimate).

use nalgebra::Vector3;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrajectoryRow {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub vel_n_mps: Option<Vector3<f64>>,
    /// Roll, pitch, yaw (rad).
    pub rpy_rad: Option<Vector3<f64>>,
    pub accel_bias_mps2: Option<Vector3<f64>>,
    pub gyro_bias_radps: Option<Vector3<f64>>,
    pub pos_std_m: Option<Vector3<f64>>,
    pub vel_std_mps: Option<Vector3<f64>>,
    pub att_std_rad: Option<Vector3<f64>>,
}
