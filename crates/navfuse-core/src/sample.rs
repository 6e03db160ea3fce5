//! The one sample type every source produces and the filter consumes, live or replay.
//!
//! Samples are normalised: SI units, body FRD, one time base (seconds, the source's own clock).

use nalgebra::Vector3;

/// One IMU record as increments over the interval `(t_s - dt_s, t_s]`.
///
/// Sources that deliver rates convert with [`ImuSample::from_rates`]; increments are the
/// integrated quantities strapdown algorithms want, and a rate held over `dt` is exactly an
/// increment of `rate * dt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// End of the interval (s).
    pub t_s: f64,
    /// Interval length (s).
    pub dt_s: f64,
    /// Angle increment of the body w.r.t. inertial space (rad).
    pub dtheta_b: Vector3<f64>,
    /// Specific-force velocity increment (m/s).
    pub dvel_b: Vector3<f64>,
}

impl ImuSample {
    /// Build from rates held constant over `(t_s - dt_s, t_s]`.
    pub fn from_rates(t_s: f64, dt_s: f64, omega_ib_b: Vector3<f64>, f_b: Vector3<f64>) -> Self {
        Self {
            t_s,
            dt_s,
            dtheta_b: omega_ib_b * dt_s,
            dvel_b: f_b * dt_s,
        }
    }

    /// Mean angular rate over the interval (rad/s).
    pub fn omega_ib_b(&self) -> Vector3<f64> {
        self.dtheta_b / self.dt_s
    }

    /// Mean specific force over the interval (m/s^2).
    pub fn f_b(&self) -> Vector3<f64> {
        self.dvel_b / self.dt_s
    }

    /// True when every field is finite and the interval not negative.
    pub fn is_finite(&self) -> bool {
        // x * 0 is 0 for finite x and NaN otherwise: one branch-free sum instead of eight
        // tests (this runs for every sample).
        let z = |v: &Vector3<f64>| (v.x * 0.0 + v.y * 0.0) + v.z * 0.0;
        let zero = (self.t_s * 0.0 + self.dt_s * 0.0) + (z(&self.dtheta_b) + z(&self.dvel_b));
        zero == 0.0 && self.dt_s >= 0.0
    }

    /// Split into the part up to `t` and the rest, assuming constant rates over the interval
    /// (the first-order split used at GNSS epochs that fall inside an IMU interval).
    pub fn split_at(&self, t: f64) -> (ImuSample, ImuSample) {
        let t0 = self.t_s - self.dt_s;
        let a = ((t - t0) / self.dt_s).clamp(0.0, 1.0);
        let first = ImuSample {
            t_s: t,
            dt_s: self.dt_s * a,
            dtheta_b: self.dtheta_b * a,
            dvel_b: self.dvel_b * a,
        };
        let second = ImuSample {
            t_s: self.t_s,
            dt_s: self.dt_s - first.dt_s,
            dtheta_b: self.dtheta_b - first.dtheta_b,
            dvel_b: self.dvel_b - first.dvel_b,
        };
        (first, second)
    }
}

/// Receiver fix quality, when the data carries it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GnssFix {
    /// 0 none, 1 dead reckoning, 2 2D, 3 3D, 4 GNSS+DR, 5 time only, 6 DGPS, 7 RTK float,
    /// 8 RTK fixed (the UBX/MAVLink-style scale, mapped by each source).
    pub fix_type: Option<u8>,
    pub num_sats: Option<u8>,
    pub hdop: Option<f64>,
}

/// Which NED axes a GNSS velocity measures.
///
/// A receiver that reports speed and course over ground says nothing of the vertical: its
/// epochs are [`VelAxes::Horizontal`], and the filter updates north and east only. No source
/// fills an axis it does not measure with a guess.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum VelAxes {
    /// North, east and down (UBX NAV-PVT, PX4 and ArduPilot GPS records, CSV with `vel_d`).
    #[default]
    Ned,
    /// North and east only (NMEA RMC/VTG, MAVLink GPS_RAW_INT, CSV without `vel_d`). The down
    /// components of [`GnssSample::vel_n_mps`] and [`GnssSample::vel_std_mps`] are then 0 and
    /// mean nothing: read them through [`VelAxes::measures`].
    Horizontal,
}

impl VelAxes {
    /// The number of axes measured: north and east always, down for [`VelAxes::Ned`].
    pub const fn count(self) -> usize {
        match self {
            VelAxes::Ned => 3,
            VelAxes::Horizontal => 2,
        }
    }

    /// Whether NED axis `k` (0 north, 1 east, 2 down) is measured.
    pub const fn measures(self, k: usize) -> bool {
        k < self.count()
    }
}

/// What a GNSS heading is the heading of.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HeadingOf {
    /// The antenna baseline (first antenna to second, as u-blox RELPOSNED and NMEA HDT/THS
    /// give it): its orientation in the body is configured (`[gnss.heading]`).
    #[default]
    Baseline,
    /// The body's forward (x) axis: the autopilots log the vehicle's heading with the
    /// baseline's mounting offset already removed (PX4 `heading`, ArduPilot GPS yaw, MAVLink
    /// GPS_RAW_INT `yaw`).
    Body,
}

/// A heading measured by a dual-antenna (moving-base) receiver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssHeading {
    /// Direction of the horizontal projection of the baseline (or the body x axis, see
    /// [`HeadingOf`]) from true north, clockwise (rad).
    pub heading_rad: f64,
    /// Its std (rad), when the receiver gives one.
    pub std_rad: Option<f64>,
    /// The receiver's verdict: false when it flags the heading unusable (no carrier solution,
    /// relative position or heading not valid). Such epochs are counted, never used.
    pub valid: bool,
    pub of: HeadingOf,
}

impl GnssHeading {
    /// A valid baseline heading (rad) with an optional std (rad).
    pub fn baseline(heading_rad: f64, std_rad: Option<f64>) -> Self {
        GnssHeading {
            heading_rad,
            std_rad,
            valid: true,
            of: HeadingOf::Baseline,
        }
    }

    /// True when the heading and its std (if any) are finite and the std positive.
    pub fn is_finite(&self) -> bool {
        self.heading_rad.is_finite() && self.std_rad.is_none_or(|s| s.is_finite() && s > 0.0)
    }
}

/// One GNSS epoch: antenna position, optional NED velocity, optional per-epoch std, optional
/// dual-antenna heading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssSample {
    /// Time of validity (s), in the same time base as the IMU.
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    /// Position std north, east, down (m), if the data has it.
    pub pos_std_m: Option<Vector3<f64>>,
    /// Antenna velocity in NED (m/s), if the data has it.
    pub vel_n_mps: Option<Vector3<f64>>,
    /// Velocity std north, east, down (m/s), if the data has it.
    pub vel_std_mps: Option<Vector3<f64>>,
    /// The axes `vel_n_mps` (and `vel_std_mps`) measure.
    pub vel_axes: VelAxes,
    pub fix: GnssFix,
    /// Dual-antenna heading, when the receiver measures one.
    pub heading: Option<GnssHeading>,
}

impl GnssSample {
    /// True when every present field is finite (the heading is judged on its own:
    /// [`GnssHeading::is_finite`]).
    pub fn is_finite(&self) -> bool {
        let ok = |v: &Option<Vector3<f64>>| v.is_none_or(|v| v.iter().all(|x| x.is_finite()));
        self.t_s.is_finite()
            && self.lat_rad.is_finite()
            && self.lon_rad.is_finite()
            && self.height_m.is_finite()
            && ok(&self.pos_std_m)
            && ok(&self.vel_n_mps)
            && ok(&self.vel_std_mps)
    }

    /// The velocity when all three axes are measured (`None` for a horizontal-only one).
    pub fn vel_ned_mps(&self) -> Option<Vector3<f64>> {
        self.vel_n_mps.filter(|_| self.vel_axes == VelAxes::Ned)
    }

    /// Speed (m/s) over the measured axes of the velocity, and the mean std per axis over
    /// them (with `default_std` when the epoch has none): the 3-D speed of a full velocity,
    /// the ground speed of a horizontal one.
    pub fn measured_speed(&self, default_std: &Vector3<f64>) -> Option<(f64, f64)> {
        let v = self.vel_n_mps?;
        let s = self.vel_std_mps.unwrap_or(*default_std);
        let k = self.vel_axes.count();
        let sum = |x: &Vector3<f64>| x.iter().take(k).map(|a| a * a).sum::<f64>();
        Some((sum(&v).sqrt(), (sum(&s) / k as f64).sqrt()))
    }
}

/// Magnetometer field in body FRD (tesla).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagSample {
    pub t_s: f64,
    pub field_b_t: Vector3<f64>,
}

/// Barometer: static pressure (Pa) and, when the device reports one, its altitude (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaroSample {
    pub t_s: f64,
    pub pressure_pa: Option<f64>,
    pub altitude_m: Option<f64>,
    pub temperature_k: Option<f64>,
}

/// Wheel speed: forward speed of the vehicle as the odometer measures it (m/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdoSample {
    pub t_s: f64,
    pub speed_mps: f64,
}

/// Any normalised sample. New aiding sources add a variant here.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sample {
    Imu(ImuSample),
    Gnss(GnssSample),
    Mag(MagSample),
    Baro(BaroSample),
    Odo(OdoSample),
}

impl Sample {
    pub fn t_s(&self) -> f64 {
        match self {
            Sample::Imu(s) => s.t_s,
            Sample::Gnss(s) => s.t_s,
            Sample::Mag(s) => s.t_s,
            Sample::Baro(s) => s.t_s,
            Sample::Odo(s) => s.t_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_horizontal_velocity_speaks_for_north_and_east_only() {
        let mut g = GnssSample {
            t_s: 0.0,
            lat_rad: 0.0,
            lon_rad: 0.0,
            height_m: 0.0,
            pos_std_m: None,
            vel_n_mps: Some(Vector3::new(3.0, 4.0, 0.0)),
            vel_std_mps: Some(Vector3::new(0.1, 0.1, 0.0)),
            vel_axes: VelAxes::Horizontal,
            fix: GnssFix::default(),
            heading: None,
        };
        assert_eq!(g.vel_ned_mps(), None);
        let (v, s) = g.measured_speed(&Vector3::repeat(9.0)).expect("velocity");
        assert!(
            (v - 5.0).abs() < 1e-12 && (s - 0.1).abs() < 1e-12,
            "{v} {s}"
        );
        assert!(VelAxes::Horizontal.measures(1) && !VelAxes::Horizontal.measures(2));
        g.vel_axes = VelAxes::Ned;
        g.vel_n_mps = Some(Vector3::new(2.0, 3.0, 6.0));
        g.vel_std_mps = None;
        assert_eq!(g.vel_ned_mps(), g.vel_n_mps);
        let (v, s) = g.measured_speed(&Vector3::repeat(0.2)).expect("velocity");
        assert!(
            (v - 7.0).abs() < 1e-12 && (s - 0.2).abs() < 1e-12,
            "{v} {s}"
        );
    }

    #[test]
    fn split_preserves_totals() {
        let s = ImuSample {
            t_s: 1.0,
            dt_s: 0.01,
            dtheta_b: Vector3::new(1e-3, 2e-3, 3e-3),
            dvel_b: Vector3::new(0.1, 0.2, -0.098),
        };
        let (a, b) = s.split_at(0.9925);
        assert!((a.dt_s - 0.0025).abs() < 1e-15);
        assert!((a.dt_s + b.dt_s - s.dt_s).abs() < 1e-15);
        assert!((a.dtheta_b + b.dtheta_b - s.dtheta_b).norm() < 1e-18);
        assert!((a.dvel_b + b.dvel_b - s.dvel_b).norm() < 1e-16);
        assert_eq!(a.t_s, 0.9925);
        assert_eq!(b.t_s, 1.0);
    }
}
