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
    /// Turn-on bias uncertainty, when larger than the in-run drift (initial std).
    pub gyro_bias_initial_std: Option<f64>,
    pub accel_bias_initial_std: Option<f64>,
    /// Scale-factor states are carried only when both are set (21-state filter).
    pub gyro_scale: Option<Drift>,
    pub accel_scale: Option<Drift>,
}

impl ImuNoise {
    /// Decay rate of the gyro-bias state. A Gauss-Markov drift on top of a larger unknown
    /// turn-on bias is carried as a random walk with the drift's driving noise: decaying the
    /// state would forget the turn-on uncertainty within a correlation time and leave the
    /// filter confident in a bias it has not observed.
    pub fn gyro_bias_beta(&self) -> f64 {
        if self
            .gyro_bias_initial_std
            .is_some_and(|s| s > self.gyro_bias.std())
        {
            0.0
        } else {
            self.gyro_bias.beta()
        }
    }

    /// Decay rate of the accelerometer-bias state (see [`ImuNoise::gyro_bias_beta`]).
    pub fn accel_bias_beta(&self) -> f64 {
        if self
            .accel_bias_initial_std
            .is_some_and(|s| s > self.accel_bias.std())
        {
            0.0
        } else {
            self.accel_bias.beta()
        }
    }

    /// Initial gyro-bias std: the turn-on uncertainty when given, else the drift's std.
    pub fn gyro_bias_p0(&self) -> f64 {
        self.gyro_bias_initial_std.unwrap_or(self.gyro_bias.std())
    }

    /// Initial accelerometer-bias std: the turn-on uncertainty when given, else the drift's std.
    pub fn accel_bias_p0(&self) -> f64 {
        self.accel_bias_initial_std.unwrap_or(self.accel_bias.std())
    }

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
    /// Innovation gate: chi-square probability of the NIS threshold.
    pub gate_probability: f64,
    /// Receiver latency: a fix stamped `t` is valid at `t - delay_s` (s).
    pub delay_s: f64,
    /// Use the GNSS height (off when the barometer is the height reference).
    pub use_height: bool,
}

impl Default for GnssParams {
    fn default() -> Self {
        GnssParams {
            lever_arm_b: Vector3::zeros(),
            pos_std_m: Vector3::new(2.0, 2.0, 4.0),
            vel_std_mps: Vector3::new(0.1, 0.1, 0.2),
            use_velocity: true,
            gate_probability: 0.9999,
            delay_s: 0.0,
            use_height: true,
        }
    }
}

/// Zero-velocity update settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZuptParams {
    pub enabled: bool,
    /// Detector window (s).
    pub window_s: f64,
    /// Largest std of the specific-force magnitude over the window for "stationary" (m/s^2).
    pub accel_std_mps2: f64,
    /// Largest mean angular-rate magnitude over the window (rad/s).
    pub gyro_rate_radps: f64,
    /// Largest GNSS (and filter) speed for "stationary" (m/s).
    pub max_speed_mps: f64,
    /// Pseudo-measurement std of the zero velocity (m/s).
    pub vel_std_mps: f64,
    /// Minimum spacing of zero-velocity updates (s): they are not independent sample to sample.
    pub interval_s: f64,
    /// Residual angular rate of the vehicle at a stop (1 sigma, rad/s per axis), added to the
    /// gyro noise of the zero-rate update: a stopped car still creeps, rocks on its
    /// suspension and settles (kfgins-track's stops, the first one included, turn by 0.3 to
    /// 14 deg/h). Against a tactical gyro (0.2 deg/h noise in a 1 s window) the update would
    /// otherwise take that motion for gyro bias; against a MEMS gyro it changes nothing.
    pub rate_std_radps: f64,
    /// Gate of the zero-velocity and zero-rate updates against the filter's prediction:
    /// chi-square probability of the NIS threshold (the config defaults it to the GNSS one).
    pub gate_probability: f64,
}

impl Default for ZuptParams {
    fn default() -> Self {
        ZuptParams {
            enabled: true,
            window_s: 1.0,
            accel_std_mps2: 0.05,
            gyro_rate_radps: 0.5 * navfuse_core::units::DEG,
            max_speed_mps: 0.15,
            vel_std_mps: 0.02,
            interval_s: 0.1,
            rate_std_radps: 5.0 * navfuse_core::units::DEG_PER_H,
            gate_probability: GnssParams::default().gate_probability,
        }
    }
}

/// GNSS quality checks applied before an epoch reaches the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QualityParams {
    /// Minimum fix type (3 = 3-D fix) when the data carries one.
    pub min_fix_type: u8,
    pub min_sats: u8,
    pub max_hdop: f64,
    /// Epochs claiming a worse horizontal std than this are not used (m).
    pub max_pos_std_m: f64,
}

impl Default for QualityParams {
    fn default() -> Self {
        QualityParams {
            min_fix_type: 3,
            min_sats: 5,
            max_hdop: 5.0,
            max_pos_std_m: 50.0,
        }
    }
}

/// Fault handling thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultParams {
    /// After this long with every GNSS position rejected, reset position/velocity to GNSS (s).
    pub reset_after_s: f64,
    /// Without an accepted GNSS position for this long the status is dead reckoning (s).
    pub dead_reckoning_after_s: f64,
    /// Sensor ranges; samples at or beyond them are counted as saturated.
    pub gyro_range_radps: Option<f64>,
    pub accel_range_mps2: Option<f64>,
    /// The IMU is too slow for strapdown integration (telemetry rates): every aided row is
    /// reported degraded.
    pub low_rate_imu: bool,
}

impl Default for FaultParams {
    fn default() -> Self {
        FaultParams {
            reset_after_s: 15.0,
            dead_reckoning_after_s: 3.0,
            gyro_range_radps: None,
            accel_range_mps2: None,
            low_rate_imu: false,
        }
    }
}

/// Magnetometer heading settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagParams {
    pub enabled: bool,
    /// Magnetic declination, east of true north (rad). `None`: not given; the application
    /// fills it from a field model where it knows the place and date, else 0 is used.
    pub declination_rad: Option<f64>,
    /// Heading measurement std (rad): soft-iron and motor interference dominate.
    pub heading_std_rad: f64,
    /// Minimum spacing of heading updates (s).
    pub interval_s: f64,
    /// Innovation gate: chi-square probability of the NIS threshold (the config defaults it
    /// to the GNSS one).
    pub gate_probability: f64,
}

impl MagParams {
    /// The declination in use (rad).
    pub fn declination(&self) -> f64 {
        self.declination_rad.unwrap_or(0.0)
    }
}

impl Default for MagParams {
    fn default() -> Self {
        MagParams {
            enabled: true,
            declination_rad: None,
            heading_std_rad: 5.0 * navfuse_core::units::DEG,
            interval_s: 0.5,
            gate_probability: GnssParams::default().gate_probability,
        }
    }
}

/// Dual-antenna GNSS heading settings (`[gnss.heading]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadingParams {
    /// Use the heading where an epoch carries one (epochs without one change nothing).
    pub enabled: bool,
    /// Direction of the antenna baseline (first antenna to second) in the body frame FRD, a
    /// unit vector: `[cos a, sin a, 0]` for a baseline turned `a` right of forward.
    pub baseline_b: Vector3<f64>,
    /// Used when an epoch's heading carries no std (rad).
    pub std_rad: f64,
    /// Innovation gate: chi-square probability of the NIS threshold (1 dof; the config
    /// defaults it to the GNSS one).
    pub gate_probability: f64,
}

impl Default for HeadingParams {
    fn default() -> Self {
        HeadingParams {
            enabled: true,
            baseline_b: Vector3::x(),
            std_rad: 0.5 * navfuse_core::units::DEG,
            gate_probability: GnssParams::default().gate_probability,
        }
    }
}

/// Non-holonomic constraint settings (ground vehicles).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NhcParams {
    pub enabled: bool,
    /// Rotation from the body (IMU) frame to the vehicle frame (x forward along the wheels).
    pub q_vb: nalgebra::UnitQuaternion<f64>,
    /// Pseudo-measurement std of the lateral and vertical vehicle-frame velocity (m/s):
    /// covers skid, suspension travel and a small mounting error.
    pub lateral_std_mps: f64,
    pub vertical_std_mps: f64,
    /// Applied only above this speed (m/s) and at most this often (s).
    pub min_speed_mps: f64,
    pub interval_s: f64,
    /// Innovation gate: chi-square probability of the NIS threshold (the config defaults it
    /// to the GNSS one).
    pub gate_probability: f64,
}

impl Default for NhcParams {
    fn default() -> Self {
        NhcParams {
            enabled: false,
            q_vb: nalgebra::UnitQuaternion::identity(),
            lateral_std_mps: 0.1,
            vertical_std_mps: 0.1,
            min_speed_mps: 1.0,
            interval_s: 0.1,
            gate_probability: GnssParams::default().gate_probability,
        }
    }
}

/// Wheel-speed (odometer) aiding: the forward speed of the vehicle frame (x along the wheels,
/// the mounting rotation of [`NhcParams::q_vb`]) at the odometer's lever arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdoParams {
    pub enabled: bool,
    /// IMU -> odometer reference point (the measured wheel axle centre), body FRD (m).
    pub lever_arm_b: Vector3<f64>,
    /// Speed measurement std (m/s): quantisation and wheel slip.
    pub speed_std_mps: f64,
    /// Known scale error `k`, measured = (1 + k) true (the starting value when estimated).
    pub scale: f64,
    /// Minimum spacing of updates (s).
    pub interval_s: f64,
    /// Innovation gate: chi-square probability of the NIS threshold (the config defaults it
    /// to the GNSS one).
    pub gate_probability: f64,
}

impl Default for OdoParams {
    fn default() -> Self {
        OdoParams {
            enabled: true,
            lever_arm_b: Vector3::zeros(),
            speed_std_mps: 0.05,
            scale: 0.0,
            interval_s: 0.05,
            gate_probability: GnssParams::default().gate_probability,
        }
    }
}

/// Calibration states to estimate, each with its initial std (`None`: not estimated, the
/// configured value is used as it is). Any one enabled adds the calibration block.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CalibrationParams {
    /// GNSS antenna lever arm, starting from [`GnssParams::lever_arm_b`] (m, per axis).
    pub lever_arm_std_m: Option<f64>,
    /// GNSS time offset on top of [`GnssParams::delay_s`], starting from zero (s).
    pub time_offset_std_s: Option<f64>,
    /// Odometer scale factor, starting from [`OdoParams::scale`].
    pub odo_scale_std: Option<f64>,
    /// Barometer offset random walk (m/sqrt(s)); the state is on with barometric aiding and
    /// starts at the first baro sample.
    pub baro_offset_rw: Option<f64>,
    /// Magnetometer heading offset beyond the declination, starting from zero (rad).
    pub mag_heading_std_rad: Option<f64>,
}

impl CalibrationParams {
    pub fn enabled(&self) -> bool {
        self.lever_arm_std_m.is_some()
            || self.time_offset_std_s.is_some()
            || self.odo_scale_std.is_some()
            || self.baro_offset_rw.is_some()
            || self.mag_heading_std_rad.is_some()
    }
}

/// Barometric height aiding. The barometer's offset from the height (weather, calibration) is
/// a random-walk state, so the barometer smooths the height between GNSS epochs and holds it
/// through GNSS outages; as the height reference the GNSS height is not used at all.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaroParams {
    pub enabled: bool,
    /// Altitude noise std (m).
    pub std_m: f64,
    /// Offset random walk (m/sqrt(s)).
    pub offset_rw_mps: f64,
    /// The barometer is the height reference: GNSS heights are ignored and the offset is held
    /// at its first value.
    pub height_reference: bool,
    /// Minimum spacing of updates (s).
    pub interval_s: f64,
    /// Innovation gate: chi-square probability of the NIS threshold (the config defaults it
    /// to the GNSS one).
    pub gate_probability: f64,
}

impl Default for BaroParams {
    fn default() -> Self {
        BaroParams {
            enabled: false,
            std_m: 0.5,
            offset_rw_mps: 0.02,
            height_reference: false,
            interval_s: 0.1,
            gate_probability: GnssParams::default().gate_probability,
        }
    }
}

/// Everything the navigator needs besides the initial state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavigatorParams {
    pub imu: ImuNoise,
    pub gnss: GnssParams,
    pub heading: HeadingParams,
    pub zupt: ZuptParams,
    pub quality: QualityParams,
    pub faults: FaultParams,
    pub mag: MagParams,
    pub nhc: NhcParams,
    pub odo: OdoParams,
    pub baro: BaroParams,
    pub cal: CalibrationParams,
    /// Keep a record of every aiding update ([`crate::aiding::InnovationRecord`]) for the
    /// innovation log. Off, the update paths test this one flag and keep nothing.
    pub record_innovations: bool,
}

impl NavigatorParams {
    /// These IMU noises, every aiding section at its default, no innovation log.
    pub fn with_imu(imu: ImuNoise) -> Self {
        NavigatorParams {
            imu,
            gnss: Default::default(),
            heading: Default::default(),
            zupt: Default::default(),
            quality: Default::default(),
            faults: Default::default(),
            mag: Default::default(),
            nhc: Default::default(),
            odo: Default::default(),
            baro: Default::default(),
            cal: Default::default(),
            record_innovations: false,
        }
    }

    /// Error-state size: the IMU model's, plus the calibration block when enabled.
    pub fn state_count(&self) -> usize {
        self.imu.state_count()
            + if self.cal.enabled() {
                crate::layout::CAL_LEN
            } else {
                0
            }
    }
}
