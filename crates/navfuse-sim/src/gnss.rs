//! GNSS receiver model: antenna position (and optionally velocity) plus white noise.
//!
//! Epochs fall on IMU interval boundaries (`t = 0, 1/rate, ...`), as in gnss-ins-sim, so a
//! filter sees them exactly between two IMU samples. Noise is white, independent per epoch and
//! axis; the reported std is the simulated one, so filter consistency tests are meaningful.

use crate::SimError;
use nalgebra::{Matrix3, Vector3};
use navfuse_core::{wgs84, GnssFix, GnssSample, VelAxes};
use rand::rngs::StdRng;
use rand::Rng;
use rand_distr::StandardNormal;

/// A time window without GNSS: epochs with `start_s <= t < end_s` are dropped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outage {
    pub start_s: f64,
    pub end_s: f64,
}

/// GNSS simulation settings.
#[derive(Clone, Debug, PartialEq)]
pub struct GnssConfig {
    /// Epoch rate (Hz); must divide the IMU rate.
    pub rate_hz: f64,
    /// Position noise std north, east, down (m).
    pub pos_std_m: Vector3<f64>,
    /// Velocity noise std north, east, down (m/s); `None` simulates no velocity.
    pub vel_std_mps: Option<Vector3<f64>>,
    /// IMU -> antenna lever arm in body FRD (m).
    pub lever_arm_b: Vector3<f64>,
    /// Windows without GNSS.
    pub outages: Vec<Outage>,
}

impl GnssConfig {
    /// Position only at `rate_hz` with the given N, E, D std (m), no lever arm, no outages.
    pub fn new(rate_hz: f64, pos_std_m: Vector3<f64>) -> Self {
        GnssConfig {
            rate_hz,
            pos_std_m,
            vel_std_mps: None,
            lever_arm_b: Vector3::zeros(),
            outages: Vec::new(),
        }
    }

    /// A single-frequency standalone receiver: 1 Hz, 1.5/1.5/3 m, velocity 0.1/0.1/0.15 m/s.
    pub fn standalone() -> Self {
        GnssConfig::new(1.0, Vector3::new(1.5, 1.5, 3.0))
            .with_velocity(Vector3::new(0.1, 0.1, 0.15))
    }

    /// Also simulate NED velocity with this std (m/s).
    pub fn with_velocity(mut self, vel_std_mps: Vector3<f64>) -> Self {
        self.vel_std_mps = Some(vel_std_mps);
        self
    }

    /// Put the antenna at `lever_arm_b` (body FRD, m) from the IMU.
    pub fn with_lever_arm(mut self, lever_arm_b: Vector3<f64>) -> Self {
        self.lever_arm_b = lever_arm_b;
        self
    }

    /// Drop epochs in `[start_s, end_s)`.
    pub fn with_outage(mut self, start_s: f64, end_s: f64) -> Self {
        self.outages.push(Outage { start_s, end_s });
        self
    }

    /// True when some outage covers `t`.
    pub fn in_outage(&self, t: f64) -> bool {
        self.outages.iter().any(|o| t >= o.start_s && t < o.end_s)
    }

    pub(crate) fn validate(&self) -> Result<(), SimError> {
        let nonneg = |what, v: &Vector3<f64>| {
            for &value in v.iter() {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(SimError::Negative { what, value });
                }
            }
            Ok(())
        };
        nonneg("gnss.pos_std_m", &self.pos_std_m)?;
        if let Some(v) = &self.vel_std_mps {
            nonneg("gnss.vel_std_mps", v)?;
        }
        for &value in self.lever_arm_b.iter() {
            if !value.is_finite() {
                return Err(SimError::NotFinite {
                    what: "gnss.lever_arm_b",
                    value,
                });
            }
        }
        Ok(())
    }
}

/// Truth at one epoch, as the GNSS model needs it.
pub(crate) struct EpochTruth<'a> {
    pub t_s: f64,
    pub pos: &'a Vector3<f64>,
    pub v_n: &'a Vector3<f64>,
    pub c_nb: &'a Matrix3<f64>,
    /// Body rate relative to Earth, in body (rad/s).
    pub omega_eb_b: &'a Vector3<f64>,
}

fn normal3(rng: &mut StdRng) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

/// Move a geodetic position by a NED displacement exactly (through ECEF), so lever arms and
/// noise carry no linearisation error.
fn displace(pos: &Vector3<f64>, d_n: &Vector3<f64>) -> (f64, f64, f64) {
    if d_n.iter().all(|&x| x == 0.0) {
        return (pos.x, pos.y, pos.z);
    }
    let r_e = wgs84::lla_to_ecef(pos.x, pos.y, pos.z);
    let c_en = wgs84::c_ne(pos.x, pos.y).transpose();
    wgs84::ecef_to_lla(&(r_e + c_en * d_n))
}

/// One GNSS epoch from the truth. Always draws six normals, so the stream does not depend on
/// whether velocity is simulated.
pub(crate) fn epoch(cfg: &GnssConfig, truth: &EpochTruth<'_>, rng: &mut StdRng) -> GnssSample {
    let wp = normal3(rng);
    let wv = normal3(rng);
    let arm_n = truth.c_nb * cfg.lever_arm_b;
    let d_n = arm_n + cfg.pos_std_m.component_mul(&wp);
    let (lat, lon, h) = displace(truth.pos, &d_n);
    // Antenna velocity relative to Earth: v + c_nb (omega_eb_b x l).
    let vel = cfg.vel_std_mps.map(|std| {
        truth.v_n + truth.c_nb * truth.omega_eb_b.cross(&cfg.lever_arm_b) + std.component_mul(&wv)
    });
    GnssSample {
        t_s: truth.t_s,
        lat_rad: lat,
        lon_rad: crate::sim::wrap(lon),
        height_m: h,
        pos_std_m: Some(cfg.pos_std_m),
        vel_n_mps: vel,
        vel_std_mps: cfg.vel_std_mps,
        vel_axes: VelAxes::Ned,
        fix: GnssFix {
            fix_type: Some(3),
            num_sats: None,
            hdop: None,
        },
        heading: None,
    }
}
