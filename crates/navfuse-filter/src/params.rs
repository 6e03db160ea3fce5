//! Filter parameters in SI units. The config crate converts user units into these once.

use nalgebra::Vector3;
use navfuse_core::NavState;

/// How a bias or scale-factor state drifts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drift {
    /// First-order Gauss-Markov: steady-state `std`, correlation time `tau_s`.
    GaussMarkov { std: f64, tau_s: f64 },
    /// Random walk with the given density (units per sqrt(s)); `std` is only the initial std.
    RandomWalk { density: f64, std: f64 },
}

impl Drift {
    /// Continuous decay rate (1/s): 1/tau for Gauss-Markov, 0 for a random walk.
    #[inline]
    pub fn beta(&self) -> f64 {
        match *self {
            Drift::GaussMarkov { tau_s, .. } => 1.0 / tau_s,
            Drift::RandomWalk { .. } => 0.0,
        }
    }

    /// Continuous driving-noise power spectral density.
    #[inline]
    pub fn psd(&self) -> f64 {
        match *self {
            Drift::GaussMarkov { std, tau_s } => 2.0 * std * std / tau_s,
            Drift::RandomWalk { density, .. } => density * density,
        }
    }

    /// Initial standard deviation when the config gives none.
    #[inline]
    pub fn std(&self) -> f64 {
        match *self {
            Drift::GaussMarkov { std, .. } | Drift::RandomWalk { std, .. } => std,
        }
    }
}

/// IMU error model (per axis, the same on every axis).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuNoise {
    /// Angle random walk (rad/sqrt(s)).
    pub gyro_arw: f64,
    /// Velocity random walk (m/s/sqrt(s)).
    pub accel_vrw: f64,
    pub gyro_bias: Drift,
    pub accel_bias: Drift,
    /// Scale-factor states are carried only when both are set (21-state filter).
    pub gyro_scale: Option<Drift>,
    pub accel_scale: Option<Drift>,
}

impl ImuNoise {
    /// Error-state size this model asks for.
    pub fn state_count(&self) -> usize {
        if self.gyro_scale.is_some() || self.accel_scale.is_some() {
            crate::layout::WITH_SCALE
        } else {
            crate::layout::CORE
        }
    }
}

/// Initial state and its uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Initial {
    pub nav: NavState,
    pub gyro_bias: Vector3<f64>,
    pub accel_bias: Vector3<f64>,
    pub gyro_scale: Vector3<f64>,
    pub accel_scale: Vector3<f64>,
    pub pos_std_m: Vector3<f64>,
    pub vel_std_mps: Vector3<f64>,
    pub att_std_rad: Vector3<f64>,
    /// Bias and scale stds; `None` takes the drift model's std.
    pub gyro_bias_std: Option<Vector3<f64>>,
    pub accel_bias_std: Option<Vector3<f64>>,
    pub gyro_scale_std: Option<Vector3<f64>>,
    pub accel_scale_std: Option<Vector3<f64>>,
}

/// GNSS aiding settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssParams {
    /// IMU -> antenna lever arm in body FRD (m).
    pub lever_arm_b: Vector3<f64>,
    /// Used when an epoch carries no std (m, N E D).
    pub pos_std_m: Vector3<f64>,
    /// Used when an epoch carries velocity but no std (m/s).
    pub vel_std_mps: Vector3<f64>,
    /// Whether to use the velocity when present.
    pub use_velocity: bool,
    /// Innovation gate as a chi-square test-ratio limit (1.0 = at the threshold below).
    pub gate_probability: f64,
}

impl Default for GnssParams {
    fn default() -> Self {
        GnssParams {
            lever_arm_b: Vector3::zeros(),
            pos_std_m: Vector3::new(2.0, 2.0, 4.0),
            vel_std_mps: Vector3::new(0.1, 0.1, 0.2),
            use_velocity: true,
            gate_probability: 0.9999,
        }
    }
}
