//! Seeded IMU error models applied to exact increments.
//!
//! Per axis, over an interval of length `dt` with true increment `x`:
//!
//! ```text
//! measured = (1 + scale_factor) * x + misalignment * x + bias(t_start) * dt
//!            + random_walk * sqrt(dt) * w
//! bias(t)  = fixed + turn_on + drift(t)
//! ```
//!
//! with `w` standard normal and `misalignment` a 3x3 matrix with zero diagonal (element
//! (i, j): how much of axis j the axis-i sensor reads), as in navfuse-core's calibration
//! model `raw = M true + bias`. The bias is held over each interval (zero-order hold) and the
//! drift is propagated with its exact discrete-time form, so statistics do not depend on the
//! IMU rate.

use crate::SimError;
use nalgebra::{Matrix3, Vector3};
use navfuse_core::units::{DEG, DEG_PER_H, DEG_PER_SQRT_H, MILLI_G, MPS_PER_SQRT_H};
use navfuse_core::TriadErrors;
use rand::rngs::StdRng;
use rand::Rng;
use rand_distr::StandardNormal;

/// Time-varying part of a bias.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BiasDrift {
    None,
    /// First-order Gauss-Markov per axis: stationary std `std` (rad/s or m/s^2) and
    /// correlation time `tau_s`. Starts from its stationary distribution, so the bias std is
    /// the same at every time (what a filter's initial covariance assumes).
    GaussMarkov {
        std: Vector3<f64>,
        tau_s: Vector3<f64>,
    },
    /// Random walk per axis: after `t` seconds the drift std is `density * sqrt(t)`
    /// (rad/s/sqrt(s) or m/s^2/sqrt(s)). Starts at zero.
    RandomWalk {
        density: Vector3<f64>,
    },
}

/// Error model of one sensor triad (gyro: rad, rad/s; accel: m/s, m/s^2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorErrors {
    /// White-noise density: angle random walk (rad/sqrt(s)) or velocity random walk
    /// (m/s/sqrt(s)). The increment noise std is `random_walk * sqrt(dt)`.
    pub random_walk: Vector3<f64>,
    /// Known constant bias (rad/s or m/s^2).
    pub bias: Vector3<f64>,
    /// Std of a constant bias drawn once per run, added to `bias`.
    pub bias_turn_on_std: Vector3<f64>,
    /// Time-varying bias.
    pub bias_drift: BiasDrift,
    /// Known scale-factor error as a ratio (1e-6 per ppm).
    pub scale_factor: Vector3<f64>,
    /// Std of a scale-factor error (ratio) drawn once per run, added to `scale_factor`.
    pub scale_factor_std: Vector3<f64>,
    /// Cross-axis coupling (zero diagonal, small angles in rad); see the module docs.
    pub misalignment: Matrix3<f64>,
}

impl SensorErrors {
    /// A perfect sensor.
    pub fn none() -> Self {
        SensorErrors {
            random_walk: Vector3::zeros(),
            bias: Vector3::zeros(),
            bias_turn_on_std: Vector3::zeros(),
            bias_drift: BiasDrift::None,
            scale_factor: Vector3::zeros(),
            scale_factor_std: Vector3::zeros(),
            misalignment: Matrix3::zeros(),
        }
    }

    /// The deterministic part as navfuse-core's calibration model: known constant bias,
    /// `M = I + diag(scale_factor) + misalignment` (turn-on draws and drift not included).
    pub fn deterministic(&self) -> TriadErrors {
        TriadErrors::from_parts(self.bias, self.scale_factor, self.misalignment)
    }

    /// True when the sensor adds no error at all.
    pub fn is_error_free(&self) -> bool {
        *self == Self::none()
    }

    fn validate(&self, what: &'static str) -> Result<(), SimError> {
        let nonneg = |v: &Vector3<f64>| {
            for &value in v.iter() {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(SimError::Negative { what, value });
                }
            }
            Ok(())
        };
        let finite = |v: &Vector3<f64>| {
            for &value in v.iter() {
                if !value.is_finite() {
                    return Err(SimError::NotFinite { what, value });
                }
            }
            Ok(())
        };
        nonneg(&self.random_walk)?;
        nonneg(&self.bias_turn_on_std)?;
        nonneg(&self.scale_factor_std)?;
        finite(&self.bias)?;
        finite(&self.scale_factor)?;
        for &value in self.misalignment.iter() {
            if !value.is_finite() {
                return Err(SimError::NotFinite { what, value });
            }
        }
        match &self.bias_drift {
            BiasDrift::None => {}
            BiasDrift::GaussMarkov { std, tau_s } => {
                nonneg(std)?;
                for &value in tau_s.iter() {
                    if !(value.is_finite() && value > 0.0) {
                        return Err(SimError::NotPositive { what, value });
                    }
                }
            }
            BiasDrift::RandomWalk { density } => nonneg(density)?,
        }
        Ok(())
    }
}

/// Error models of the gyro and accelerometer triads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuErrors {
    pub gyro: SensorErrors,
    pub accel: SensorErrors,
}

impl ImuErrors {
    /// Exact increments: for testing the mechanisation itself.
    pub fn error_free() -> Self {
        ImuErrors {
            gyro: SensorErrors::none(),
            accel: SensorErrors::none(),
        }
    }

    /// A consumer MEMS IMU: ARW 0.3 deg/sqrt(h), gyro bias [10, -7, 5] deg/h plus Gauss-Markov
    /// drift (2 deg/h, 300 s); VRW 0.1 m/s/sqrt(h), accel bias [0.05, -0.04, 0.08] m/s^2 plus
    /// Gauss-Markov drift (2e-4 m/s^2, 300 s). No scale-factor error, so a 15-state filter's
    /// model is complete.
    pub fn mems() -> Self {
        ImuErrors {
            gyro: SensorErrors {
                random_walk: Vector3::repeat(0.3 * DEG_PER_SQRT_H),
                bias: Vector3::new(10.0, -7.0, 5.0) * DEG_PER_H,
                bias_drift: BiasDrift::GaussMarkov {
                    std: Vector3::repeat(2.0 * DEG_PER_H),
                    tau_s: Vector3::repeat(300.0),
                },
                ..SensorErrors::none()
            },
            accel: SensorErrors {
                random_walk: Vector3::repeat(0.1 * MPS_PER_SQRT_H),
                bias: Vector3::new(0.05, -0.04, 0.08),
                bias_drift: BiasDrift::GaussMarkov {
                    std: Vector3::repeat(2e-4),
                    tau_s: Vector3::repeat(300.0),
                },
                ..SensorErrors::none()
            },
        }
    }

    /// A tactical-grade IMU: ARW 0.05 deg/sqrt(h), gyro bias [1, -0.8, 0.6] deg/h plus
    /// Gauss-Markov drift (0.1 deg/h, 1 h); VRW 0.03 m/s/sqrt(h), accel bias
    /// [1, -0.8, 0.6] mg plus Gauss-Markov drift (0.05 mg, 1 h). No scale-factor error.
    pub fn tactical() -> Self {
        ImuErrors {
            gyro: SensorErrors {
                random_walk: Vector3::repeat(0.05 * DEG_PER_SQRT_H),
                bias: Vector3::new(1.0, -0.8, 0.6) * DEG_PER_H,
                bias_drift: BiasDrift::GaussMarkov {
                    std: Vector3::repeat(0.1 * DEG_PER_H),
                    tau_s: Vector3::repeat(3600.0),
                },
                ..SensorErrors::none()
            },
            accel: SensorErrors {
                random_walk: Vector3::repeat(0.03 * MPS_PER_SQRT_H),
                bias: Vector3::new(1.0, -0.8, 0.6) * MILLI_G,
                bias_drift: BiasDrift::GaussMarkov {
                    std: Vector3::repeat(0.05 * MILLI_G),
                    tau_s: Vector3::repeat(3600.0),
                },
                ..SensorErrors::none()
            },
        }
    }

    /// The MEMS noise of the gnss-ins-sim low-accuracy set (ARW 0.75 deg/sqrt(h), bias
    /// instability 10 deg/h Gauss-Markov 100 s; VRW 0.05 m/s/sqrt(h), 2e-4 m/s^2 Gauss-Markov
    /// 100 s) on a unit that was never calibrated: per axis a scale-factor error of 1%, axis
    /// misalignments of 0.5 deg (accelerometer: the three below the diagonal, the axes the
    /// triad's own frame leaves free; gyro: all six), biases of 0.05 m/s^2 and 0.5 deg/s,
    /// each with a sign drawn from `unit_seed` (one seed, one physical unit).
    pub fn uncalibrated_mems(unit_seed: u64) -> Self {
        use rand::SeedableRng;
        let mut rng = StdRng::seed_from_u64(unit_seed ^ 0x5EED_CA1B_0000_0000);
        let mut sign = || if rng.gen::<bool>() { 1.0 } else { -1.0 };
        let mut v3 = |x: f64| Vector3::new(x * sign(), x * sign(), x * sign());
        let (ab, gb) = (v3(0.05), v3(0.5 * DEG));
        let (asf, gsf) = (v3(0.01), v3(0.01));
        let m = 0.5 * DEG;
        let mut sign = || if rng.gen::<bool>() { m } else { -m };
        let mut am = Matrix3::zeros();
        for (r, c) in [(1, 0), (2, 0), (2, 1)] {
            am[(r, c)] = sign();
        }
        let mut gm = Matrix3::zeros();
        for r in 0..3 {
            for c in 0..3 {
                if r != c {
                    gm[(r, c)] = sign();
                }
            }
        }
        ImuErrors {
            gyro: SensorErrors {
                random_walk: Vector3::repeat(0.75 * DEG_PER_SQRT_H),
                bias: gb,
                bias_drift: BiasDrift::GaussMarkov {
                    std: Vector3::repeat(10.0 * DEG_PER_H),
                    tau_s: Vector3::repeat(100.0),
                },
                scale_factor: gsf,
                misalignment: gm,
                ..SensorErrors::none()
            },
            accel: SensorErrors {
                random_walk: Vector3::repeat(0.05 * MPS_PER_SQRT_H),
                bias: ab,
                bias_drift: BiasDrift::GaussMarkov {
                    std: Vector3::repeat(2e-4),
                    tau_s: Vector3::repeat(100.0),
                },
                scale_factor: asf,
                misalignment: am,
                ..SensorErrors::none()
            },
        }
    }

    /// The same noise as [`ImuErrors::uncalibrated_mems`] without the deterministic errors:
    /// what that unit reads once perfectly calibrated.
    pub fn calibrated_mems() -> Self {
        let mut e = Self::uncalibrated_mems(0);
        for t in [&mut e.gyro, &mut e.accel] {
            t.bias = Vector3::zeros();
            t.scale_factor = Vector3::zeros();
            t.misalignment = Matrix3::zeros();
        }
        e
    }

    /// True when neither triad adds any error.
    pub fn is_error_free(&self) -> bool {
        self.gyro.is_error_free() && self.accel.is_error_free()
    }

    pub(crate) fn validate(&self) -> Result<(), SimError> {
        self.gyro.validate("imu_errors.gyro")?;
        self.accel.validate("imu_errors.accel")
    }
}

fn normal3(rng: &mut StdRng) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

/// Running error state of one triad during a simulation.
#[derive(Clone, Debug)]
pub(crate) struct SensorState {
    model: SensorErrors,
    bias_const: Vector3<f64>,
    drift: Vector3<f64>,
    pub(crate) scale_factor: Vector3<f64>,
}

impl SensorState {
    /// Draw the per-run constants. Always draws the same count of numbers whatever the model,
    /// so the random stream of later terms does not depend on which terms are switched on.
    pub(crate) fn new(model: SensorErrors, rng: &mut StdRng) -> Self {
        let turn_on = normal3(rng);
        let sf = normal3(rng);
        let drift0 = normal3(rng);
        let drift = match &model.bias_drift {
            BiasDrift::GaussMarkov { std, .. } => std.component_mul(&drift0),
            BiasDrift::None | BiasDrift::RandomWalk { .. } => Vector3::zeros(),
        };
        SensorState {
            model,
            bias_const: model.bias + model.bias_turn_on_std.component_mul(&turn_on),
            drift,
            scale_factor: model.scale_factor + model.scale_factor_std.component_mul(&sf),
        }
    }

    /// Bias held over the next interval (rad/s or m/s^2).
    pub(crate) fn bias(&self) -> Vector3<f64> {
        self.bias_const + self.drift
    }

    /// Corrupt one true increment over `dt` and advance the drift to the interval's end.
    pub(crate) fn measure(
        &mut self,
        truth: &Vector3<f64>,
        dt: f64,
        rng: &mut StdRng,
    ) -> Vector3<f64> {
        let w = normal3(rng);
        let wd = normal3(rng);
        let mut out = truth
            + truth.component_mul(&self.scale_factor)
            + self.bias() * dt
            + self.model.random_walk.component_mul(&w) * dt.sqrt();
        if self.model.misalignment != Matrix3::zeros() {
            out += self.model.misalignment * truth;
        }
        match &self.model.bias_drift {
            BiasDrift::None => {}
            BiasDrift::GaussMarkov { std, tau_s } => {
                for i in 0..3 {
                    let phi = (-dt / tau_s[i]).exp();
                    self.drift[i] = phi * self.drift[i] + std[i] * (1.0 - phi * phi).sqrt() * wd[i];
                }
            }
            BiasDrift::RandomWalk { density } => {
                self.drift += density.component_mul(&wd) * dt.sqrt();
            }
        }
        out
    }
}
