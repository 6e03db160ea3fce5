//! The study's two linear Kalman filters, pure: no I/O, no clock, no allocation.
//!
//! Both observe their last state directly (a scalar measurement, `H = e_last`), so they share
//! one small core; the public types fix the size, the transition matrix and the names.
//!
//! Equations (textbook form, as in the study):
//!
//! ```text
//! predict:  x- = F x,          P- = F P F^T + Q
//! update:   y  = z - H x-,     S  = H P- H^T + R,     K = P- H^T / S
//!           x+ = x- + K y,     P+ = (I - K H) P-      (then symmetrised)
//! ```
//!
//! `Q` is applied once per prediction step whatever `dt` is (the study's form, see
//! [`crate::config::SeedKfConfig`]).

use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

/// A filter step that cannot be carried out; the filter state is left unchanged.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum KfError {
    #[error("time step {dt_s} s is not a finite non-negative number")]
    InvalidTimeStep { dt_s: f64 },
    #[error("measurement {z} is not finite")]
    NonFiniteMeasurement { z: f64 },
    #[error("innovation variance {innovation_var} is not positive")]
    NonPositiveInnovationVariance { innovation_var: f64 },
}

/// What one update saw (the uniform innovation record of every aiding source).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Innovation {
    /// `y = z - H x-`, in the measurement's unit.
    pub innovation: f64,
    /// `S = H P- H^T + R`, in the measurement's unit squared.
    pub innovation_var: f64,
    /// Normalised innovation squared `y^2 / S` (chi-square, 1 degree of freedom).
    pub test_ratio: f64,
}

/// Shared core: `N` states, a scalar measurement of the last state.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Core<const N: usize> {
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    r_var: f64,
}

impl<const N: usize> Core<N> {
    fn predict(&mut self, f: &SMatrix<f64, N, N>) {
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + self.q;
    }

    fn update(&mut self, z: f64) -> Result<Innovation, KfError> {
        if !z.is_finite() {
            return Err(KfError::NonFiniteMeasurement { z });
        }
        let m = N - 1; // H = e_m
        let s = self.p[(m, m)] + self.r_var;
        if !(s.is_finite() && s > 0.0) {
            return Err(KfError::NonPositiveInnovationVariance { innovation_var: s });
        }
        let y = z - self.x[m];
        let ph: SVector<f64, N> = self.p.column(m).into_owned(); // P- H^T
        let k = ph / s;
        let hp = self.p.row(m).into_owned(); // H P-
        self.x += k * y;
        self.p -= k * hp;
        self.p = (self.p + self.p.transpose()) * 0.5;
        Ok(Innovation {
            innovation: y,
            innovation_var: s,
            test_ratio: y * y / s,
        })
    }
}

fn check_dt(dt_s: f64) -> Result<(), KfError> {
    if dt_s.is_finite() && dt_s >= 0.0 {
        Ok(())
    } else {
        Err(KfError::InvalidTimeStep { dt_s })
    }
}

/// The study's per-axis accelerometer filter: state `[distance, velocity, acceleration]`
/// (m, m/s, m/s^2) along one axis, constant-acceleration transition, the (calibrated)
/// measured acceleration as the observation, `H = [0, 0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeedKf3 {
    core: Core<3>,
}

impl SeedKf3 {
    /// State index of the distance (m).
    pub const DIST: usize = 0;
    /// State index of the velocity (m/s).
    pub const VEL: usize = 1;
    /// State index of the acceleration (m/s^2); the observed state.
    pub const ACC: usize = 2;

    /// A filter from an initial state and covariance, the per-step process noise `q`
    /// and the measurement variance `r_var` ((m/s^2)^2).
    pub fn new(x0: Vector3<f64>, p0: Matrix3<f64>, q: Matrix3<f64>, r_var: f64) -> Self {
        SeedKf3 {
            core: Core {
                x: x0,
                p: p0,
                q,
                r_var,
            },
        }
    }

    /// `F(dt) = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]`.
    pub fn transition(dt_s: f64) -> Matrix3<f64> {
        Matrix3::new(1.0, dt_s, 0.5 * dt_s * dt_s, 0.0, 1.0, dt_s, 0.0, 0.0, 1.0)
    }

    /// Propagate over `dt_s` seconds (`dt_s = 0` still adds `Q` once).
    pub fn predict(&mut self, dt_s: f64) -> Result<(), KfError> {
        check_dt(dt_s)?;
        self.core.predict(&Self::transition(dt_s));
        Ok(())
    }

    /// Fuse one acceleration measurement (m/s^2).
    pub fn update(&mut self, accel_mps2: f64) -> Result<Innovation, KfError> {
        self.core.update(accel_mps2)
    }

    /// `[distance_m, velocity_mps, accel_mps2]`.
    pub fn state(&self) -> &Vector3<f64> {
        &self.core.x
    }

    pub fn covariance(&self) -> &Matrix3<f64> {
        &self.core.p
    }

    pub fn process_noise(&self) -> &Matrix3<f64> {
        &self.core.q
    }

    pub fn measurement_var(&self) -> f64 {
        self.core.r_var
    }

    pub fn distance_m(&self) -> f64 {
        self.core.x[Self::DIST]
    }

    pub fn velocity_mps(&self) -> f64 {
        self.core.x[Self::VEL]
    }

    pub fn accel_mps2(&self) -> f64 {
        self.core.x[Self::ACC]
    }
}

/// The study's speed filter: state `[distance, speed]` (m, m/s), constant-speed transition,
/// the GNSS speed as the observation, `H = [0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedKf2 {
    core: Core<2>,
}

impl SpeedKf2 {
    /// State index of the distance (m).
    pub const DIST: usize = 0;
    /// State index of the speed (m/s); the observed state.
    pub const SPEED: usize = 1;

    /// A filter from an initial state and covariance, the per-step process noise `q`
    /// and the measurement variance `r_var` ((m/s)^2).
    pub fn new(x0: Vector2<f64>, p0: Matrix2<f64>, q: Matrix2<f64>, r_var: f64) -> Self {
        SpeedKf2 {
            core: Core {
                x: x0,
                p: p0,
                q,
                r_var,
            },
        }
    }

    /// `F(dt) = [[1, dt], [0, 1]]`.
    pub fn transition(dt_s: f64) -> Matrix2<f64> {
        Matrix2::new(1.0, dt_s, 0.0, 1.0)
    }

    /// Propagate over `dt_s` seconds (`dt_s = 0` still adds `Q` once).
    pub fn predict(&mut self, dt_s: f64) -> Result<(), KfError> {
        check_dt(dt_s)?;
        self.core.predict(&Self::transition(dt_s));
        Ok(())
    }

    /// Fuse one speed measurement (m/s).
    pub fn update(&mut self, speed_mps: f64) -> Result<Innovation, KfError> {
        self.core.update(speed_mps)
    }

    /// `[distance_m, speed_mps]`.
    pub fn state(&self) -> &Vector2<f64> {
        &self.core.x
    }

    pub fn covariance(&self) -> &Matrix2<f64> {
        &self.core.p
    }

    pub fn process_noise(&self) -> &Matrix2<f64> {
        &self.core.q
    }

    pub fn measurement_var(&self) -> f64 {
        self.core.r_var
    }

    pub fn distance_m(&self) -> f64 {
        self.core.x[Self::DIST]
    }

    pub fn speed_mps(&self) -> f64 {
        self.core.x[Self::SPEED]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_indices_tile_the_states() {
        assert_eq!(
            [SeedKf3::DIST, SeedKf3::VEL, SeedKf3::ACC],
            [0, 1, 2],
            "3-state layout"
        );
        assert_eq!([SpeedKf2::DIST, SpeedKf2::SPEED], [0, 1], "2-state layout");
    }

    #[test]
    fn failed_steps_leave_the_state_unchanged() {
        let mut kf = SpeedKf2::new(Vector2::zeros(), Matrix2::identity(), Matrix2::zeros(), 0.0);
        kf.core.p = Matrix2::zeros();
        let before = kf;
        assert_eq!(
            kf.update(1.0),
            Err(KfError::NonPositiveInnovationVariance {
                innovation_var: 0.0
            })
        );
        assert!(matches!(
            kf.update(f64::NAN),
            Err(KfError::NonFiniteMeasurement { .. })
        ));
        assert!(matches!(
            kf.predict(-1.0),
            Err(KfError::InvalidTimeStep { .. })
        ));
        assert!(matches!(
            kf.predict(f64::INFINITY),
            Err(KfError::InvalidTimeStep { .. })
        ));
        assert_eq!(kf, before);
    }
}
