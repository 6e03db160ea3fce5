//! The deterministic IMU errors a multi-position calibration finds, and the one conversion
//! from raw sensor increments to the body frame that every input path applies.
//!
//! Model of each triad (accelerometer: m/s^2, gyro: rad/s), raw reading from the true value:
//!
//! ```text
//! raw = M * true + bias,    M = I + diag(scale_factor) + misalignment
//! ```
//!
//! `misalignment` has a zero diagonal; its off-diagonal element (i, j) is how much of axis j
//! the axis-i sensor reads (small angle, rad). The body frame is the one the accelerometer
//! triad defines: x along the x accelerometer, y in the plane of the x and y accelerometers,
//! so the accelerometer's `M` is lower triangular (gravity alone cannot see a rotation of the
//! whole triad; that is the mounting rotation's job). The gyro's `M` is full: its axes are
//! found relative to that frame.

use crate::sample::ImuSample;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// One triad's error model `raw = M true + bias` (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriadErrors {
    pub bias: Vector3<f64>,
    /// `M = I + diag(scale) + misalignment`.
    pub matrix: Matrix3<f64>,
}

impl TriadErrors {
    /// No error: `M = I`, zero bias.
    pub fn none() -> Self {
        TriadErrors {
            bias: Vector3::zeros(),
            matrix: Matrix3::identity(),
        }
    }

    /// Scale-factor errors (ratio): the diagonal of `M` less one.
    pub fn scale_factor(&self) -> Vector3<f64> {
        self.matrix.diagonal() - Vector3::repeat(1.0)
    }

    /// The off-diagonal part of `M` (rad).
    pub fn misalignment(&self) -> Matrix3<f64> {
        let mut m = self.matrix;
        m.fill_diagonal(0.0);
        m
    }

    /// From scale factors and a misalignment matrix (its diagonal is ignored).
    pub fn from_parts(bias: Vector3<f64>, scale: Vector3<f64>, misalignment: Matrix3<f64>) -> Self {
        let mut matrix = misalignment;
        for i in 0..3 {
            matrix[(i, i)] = 1.0 + scale[i];
        }
        TriadErrors { bias, matrix }
    }
}

/// A calibration of both triads, with the inverses the correction needs computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuCalibration {
    pub accel: TriadErrors,
    pub gyro: TriadErrors,
    accel_inv: Matrix3<f64>,
    gyro_inv: Matrix3<f64>,
}

impl ImuCalibration {
    /// `None` when either matrix is not invertible.
    pub fn new(accel: TriadErrors, gyro: TriadErrors) -> Option<Self> {
        Some(ImuCalibration {
            accel_inv: accel.matrix.try_inverse()?,
            gyro_inv: gyro.matrix.try_inverse()?,
            accel,
            gyro,
        })
    }

    /// The true increments from raw ones: `M^-1 (raw - bias dt)` per triad.
    #[inline]
    pub fn correct(&self, s: &ImuSample) -> ImuSample {
        ImuSample {
            t_s: s.t_s,
            dt_s: s.dt_s,
            dtheta_b: self.gyro_inv * (s.dtheta_b - self.gyro.bias * s.dt_s),
            dvel_b: self.accel_inv * (s.dvel_b - self.accel.bias * s.dt_s),
        }
    }
}

/// What turns a raw IMU sample into a body-frame one: the calibration first (it is defined
/// in the sensor's own axes), then the mounting rotation `q_bs` (sensor to body). Replay,
/// log replay and live all call [`ImuEdge::imu`] and [`ImuEdge::field`]; there is no other
/// place where a sample is converted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuEdge {
    pub calibration: Option<ImuCalibration>,
    pub q_bs: Option<UnitQuaternion<f64>>,
}

impl ImuEdge {
    #[inline]
    pub fn imu(&self, s: ImuSample) -> ImuSample {
        let mut s = match &self.calibration {
            Some(c) => c.correct(&s),
            None => s,
        };
        if let Some(q_bs) = self.q_bs {
            s.dtheta_b = q_bs * s.dtheta_b;
            s.dvel_b = q_bs * s.dvel_b;
        }
        s
    }

    /// A vector measured in the IMU housing's axes (a magnetometer's field): the mounting
    /// rotation only.
    #[inline]
    pub fn field(&self, v: Vector3<f64>) -> Vector3<f64> {
        match self.q_bs {
            Some(q) => q * v,
            None => v,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correction_inverts_the_model() {
        let accel = TriadErrors::from_parts(
            Vector3::new(0.05, -0.03, 0.02),
            Vector3::new(0.01, -0.008, 0.012),
            Matrix3::new(0.0, 0.0, 0.0, 0.004, 0.0, 0.0, -0.003, 0.006, 0.0),
        );
        let gyro = TriadErrors::from_parts(
            Vector3::new(0.008, -0.004, 0.002),
            Vector3::new(-0.01, 0.005, 0.009),
            Matrix3::new(0.0, 0.002, -0.004, 0.003, 0.0, 0.005, -0.006, 0.001, 0.0),
        );
        let cal = ImuCalibration::new(accel, gyro).expect("invertible");
        let (w, f, dt) = (
            Vector3::new(0.3, -0.2, 0.1),
            Vector3::new(1.0, -2.0, -9.8),
            0.005,
        );
        let raw = ImuSample {
            t_s: 1.0,
            dt_s: dt,
            dtheta_b: (gyro.matrix * w + gyro.bias) * dt,
            dvel_b: (accel.matrix * f + accel.bias) * dt,
        };
        let c = cal.correct(&raw);
        assert!((c.omega_ib_b() - w).norm() < 1e-12);
        assert!((c.f_b() - f).norm() < 1e-12);
        assert!((accel.scale_factor() - Vector3::new(0.01, -0.008, 0.012)).norm() < 1e-15);
        assert_eq!(accel.misalignment()[(1, 0)], 0.004);
    }

    #[test]
    fn edge_without_calibration_is_the_mounting_alone() {
        let q = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
        let s = ImuSample::from_rates(0.0, 0.01, Vector3::new(0.1, 0.2, 0.3), Vector3::z() * -9.8);
        let e = ImuEdge {
            calibration: None,
            q_bs: Some(q),
        };
        let out = e.imu(s);
        assert_eq!(out.dtheta_b, q * s.dtheta_b);
        assert_eq!(out.dvel_b, q * s.dvel_b);
        assert_eq!(ImuEdge::default().imu(s), s);
    }
}
