//! The simulation loop: position integration, exact IMU increments, errors, GNSS and truth.
//!
//! For each IMU interval `(t_{k-1}, t_k]`:
//!
//! 1. split the interval at trajectory knots (so every piece has a polynomial-smooth
//!    integrand), and each piece into `sub_intervals` equal parts;
//! 2. at the 4 Gauss-Legendre nodes of every part, take position from the RK4 integration of
//!    `lat' = vN/(Rm+h)`, `lon' = vE/((Rn+h) cos lat)`, `h' = -vD` (marched through the nodes
//!    with steps no longer than `max_ode_step_s`) and evaluate exactly
//!    `omega_ib_b = omega_nb_b + c_bn (omega_ie_n + omega_en_n)` and
//!    `f_b = c_bn (a_n + (2 omega_ie_n + omega_en_n) x v_n - g_n)`, the inverses of the
//!    navfuse-core mechanisation equations;
//! 3. sum the weighted nodes into `dtheta_b` and `dvel_b`, then apply the IMU error model.
//!
//! The 4-point rule is exact for degree-7 polynomials, so the increments carry essentially only
//! rounding error.

use crate::gnss::{self, EpochTruth, GnssConfig};
use crate::imu::{ImuErrors, SensorState};
use crate::trajectory::{Kinematics, Scenario, Trajectory};
use crate::SimError;
use nalgebra::{UnitQuaternion, Vector3};
use navfuse_core::rotation::quat_from_euler;
use navfuse_core::strapdown::Environment;
use navfuse_core::{wgs84, GnssSample, ImuSample, NavState};
use rand::rngs::StdRng;
use rand::SeedableRng;

/// 4-point Gauss-Legendre nodes on [-1, 1], ascending, and their weights.
const GL_X: [f64; 4] = [
    -0.861_136_311_594_052_6,
    -0.339_981_043_584_856_3,
    0.339_981_043_584_856_3,
    0.861_136_311_594_052_6,
];
const GL_W: [f64; 4] = [
    0.347_854_845_137_453_9,
    0.652_145_154_862_546_1,
    0.652_145_154_862_546_1,
    0.347_854_845_137_453_9,
];

/// Knots closer than this to an interval end are ignored (the piece would be degenerate).
const KNOT_EPS_S: f64 = 1e-9;

/// Offset added to the seed for the GNSS stream, so IMU noise does not change when the GNSS
/// model does (and vice versa).
const GNSS_SEED_OFFSET: u64 = 0x9E37_79B9_7F4A_7C15;

/// Numerical settings of the truth computation. The defaults give increments accurate to
/// rounding; change them only to study convergence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integration {
    /// Equal parts each knot-free piece of an IMU interval is split into (>= 1).
    pub sub_intervals: u32,
    /// Longest RK4 step of the position integration (s).
    pub max_ode_step_s: f64,
}

impl Default for Integration {
    fn default() -> Self {
        Integration {
            sub_intervals: 1,
            max_ode_step_s: 1e-3,
        }
    }
}

/// Everything a simulation needs. Build with [`SimConfig::new`] and adjust the fields.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    pub scenario: Scenario,
    /// IMU sample rate (Hz).
    pub imu_rate_hz: f64,
    pub imu_errors: ImuErrors,
    /// `None`: no GNSS.
    pub gnss: Option<GnssConfig>,
    /// Truth output rate (Hz); must divide the IMU rate.
    pub truth_rate_hz: f64,
    /// Seed of every random draw: the same config and seed give bit-identical output.
    pub seed: u64,
    pub integration: Integration,
}

impl SimConfig {
    /// 100 Hz error-free IMU, no GNSS, 10 Hz truth, seed 0.
    pub fn new(scenario: Scenario) -> Self {
        SimConfig {
            scenario,
            imu_rate_hz: 100.0,
            imu_errors: ImuErrors::error_free(),
            gnss: None,
            truth_rate_hz: 10.0,
            seed: 0,
            integration: Integration::default(),
        }
    }

    fn validate(&self) -> Result<(u64, u64), SimError> {
        let pos = |what, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(SimError::NotPositive { what, value })
            }
        };
        pos("imu_rate_hz", self.imu_rate_hz)?;
        pos("truth_rate_hz", self.truth_rate_hz)?;
        pos("scenario.duration_s", self.scenario.duration_s)?;
        pos(
            "integration.max_ode_step_s",
            self.integration.max_ode_step_s,
        )?;
        if self.integration.sub_intervals == 0 {
            return Err(SimError::NoSubIntervals);
        }
        self.scenario.trajectory.validate()?;
        self.imu_errors.validate()?;
        let decimation = |what, rate_hz: f64| {
            let r = self.imu_rate_hz / rate_hz;
            let n = r.round();
            if n >= 1.0 && (r - n).abs() <= 1e-9 * n {
                Ok(n as u64)
            } else {
                Err(SimError::RateNotDivisor {
                    what,
                    rate_hz,
                    imu_rate_hz: self.imu_rate_hz,
                })
            }
        };
        let truth_dec = decimation("truth", self.truth_rate_hz)?;
        let gnss_dec = match &self.gnss {
            Some(g) => {
                pos("gnss.rate_hz", g.rate_hz)?;
                g.validate()?;
                decimation("gnss", g.rate_hz)?
            }
            None => 0,
        };
        Ok((truth_dec, gnss_dec))
    }
}

/// One truth record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthRow {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    /// Velocity relative to Earth in NED (m/s).
    pub v_n: Vector3<f64>,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// Yaw in (-pi, pi].
    pub yaw_rad: f64,
    /// Total accelerometer bias (m/s^2) held over `[t_s, t_s + dt)`, i.e. in the IMU sample
    /// whose interval starts here (the imu.csv row with this time).
    pub accel_bias_b: Vector3<f64>,
    /// Total gyro bias (rad/s), same timing as `accel_bias_b`.
    pub gyro_bias_b: Vector3<f64>,
}

impl TruthRow {
    /// Body -> NED attitude.
    pub fn q_nb(&self) -> UnitQuaternion<f64> {
        quat_from_euler(self.roll_rad, self.pitch_rad, self.yaw_rad)
    }

    /// The navigation state, e.g. to start a mechanisation exactly on the truth.
    pub fn nav_state(&self) -> NavState {
        NavState {
            lat_rad: self.lat_rad,
            lon_rad: self.lon_rad,
            height_m: self.height_m,
            v_n: self.v_n,
            q_nb: self.q_nb(),
        }
    }
}

/// Output of [`simulate`].
#[derive(Clone, Debug, PartialEq)]
pub struct SimRun {
    /// IMU increments, each over `(t_s - dt_s, t_s]`; the first ends at `1 / imu_rate_hz`.
    pub imu: Vec<ImuSample>,
    /// GNSS epochs (antenna), starting at t = 0.
    pub gnss: Vec<GnssSample>,
    /// Truth of the IMU, starting at t = 0.
    pub truth: Vec<TruthRow>,
    /// Gyro scale-factor errors actually applied (ratio), for filters that estimate them.
    pub gyro_scale_factor: Vector3<f64>,
    /// Accelerometer scale-factor errors actually applied (ratio).
    pub accel_scale_factor: Vector3<f64>,
}

impl SimRun {
    /// Truth state at t = 0.
    pub fn initial_state(&self) -> Option<NavState> {
        self.truth.first().map(TruthRow::nav_state)
    }
}

/// Wrap to (-pi, pi], leaving angles already in range bit-for-bit unchanged.
#[inline]
pub(crate) fn wrap(a: f64) -> f64 {
    if a > -std::f64::consts::PI && a <= std::f64::consts::PI {
        a
    } else {
        wgs84::wrap_pi(a)
    }
}

/// True at the first call and then every `period` calls (never when `period` is 0).
struct Every {
    period: u64,
    left: u64,
}

impl Every {
    fn new(period: u64) -> Self {
        Every { period, left: 0 }
    }

    fn tick(&mut self) -> bool {
        if self.period == 0 {
            return false;
        }
        let due = self.left == 0;
        self.left = if due { self.period } else { self.left } - 1;
        due
    }
}

/// Right-hand side of the geodetic position equations for position `p = [lat, lon, h]`.
#[inline]
fn pos_rate(p: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let (rm, rn) = wgs84::radii(p.x);
    Vector3::new(v.x / (rm + p.z), v.y / ((rn + p.z) * p.x.cos()), -v.z)
}

/// RK4 position integrator that only moves forward in time.
///
/// It integrates the displacement from the origin rather than the absolute position: adding
/// a 1e-9 rad step to a latitude of order 1 rounds by up to 1e-17 rad every step, which over
/// the ~10^6 steps of a long run adds up to tens of micrometres; a small displacement keeps
/// the rounding relative to the distance travelled.
struct Marcher<'a> {
    traj: &'a Trajectory,
    max_step: f64,
    t: f64,
    /// Origin [lat, lon, h].
    pos0: Vector3<f64>,
    /// Displacement from the origin [dlat, dlon, dh].
    dpos: Vector3<f64>,
    /// Current position `pos0 + dpos` (lon unwrapped).
    pos: Vector3<f64>,
    v: Vector3<f64>,
}

impl Marcher<'_> {
    fn advance_to(&mut self, t_end: f64) {
        let span = t_end - self.t;
        if span <= 0.0 {
            return;
        }
        let n = (span / self.max_step).ceil().max(1.0) as usize;
        let t0 = self.t;
        for i in 1..=n {
            let ta = self.t;
            let tb = if i == n {
                t_end
            } else {
                t0 + span * i as f64 / n as f64
            };
            let h = tb - ta;
            let v_mid = self.traj.velocity(ta + 0.5 * h);
            let v_b = self.traj.velocity(tb);
            let p = self.pos;
            let k1 = pos_rate(&p, &self.v);
            let k2 = pos_rate(&(p + 0.5 * h * k1), &v_mid);
            let k3 = pos_rate(&(p + 0.5 * h * k2), &v_mid);
            let k4 = pos_rate(&(p + h * k3), &v_b);
            self.dpos += h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4);
            self.pos = self.pos0 + self.dpos;
            self.t = tb;
            self.v = v_b;
        }
    }
}

/// True body rate w.r.t. inertial space and specific force, both in body.
fn imu_truth(kin: &Kinematics, pos: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let env = Environment::at(pos.x, pos.z, &kin.v_n);
    let c_bn = kin.c_nb.transpose();
    let omega_ib_b = kin.omega_nb_b + c_bn * (env.omega_ie_n + env.omega_en_n);
    let f_n = kin.a_n + (2.0 * env.omega_ie_n + env.omega_en_n).cross(&kin.v_n) - env.g_n;
    (omega_ib_b, c_bn * f_n)
}

/// Run a simulation.
pub fn simulate(cfg: &SimConfig) -> Result<SimRun, SimError> {
    let (truth_dec, gnss_dec) = cfg.validate()?;
    let traj = &cfg.scenario.trajectory;
    let knots = traj.knots();
    let n_imu = (cfg.scenario.duration_s * cfg.imu_rate_hz + 1e-9).floor() as u64;
    let time = |k: u64| k as f64 / cfg.imu_rate_hz;

    let mut imu_rng = StdRng::seed_from_u64(cfg.seed);
    let gnss_rng = StdRng::seed_from_u64(cfg.seed.wrapping_add(GNSS_SEED_OFFSET));
    let mut gyro = SensorState::new(cfg.imu_errors.gyro, &mut imu_rng);
    let mut accel = SensorState::new(cfg.imu_errors.accel, &mut imu_rng);

    let o = traj.origin;
    let mut m = Marcher {
        traj,
        max_step: cfg.integration.max_ode_step_s,
        t: 0.0,
        pos0: Vector3::new(o.lat_rad, o.lon_rad, o.height_m),
        dpos: Vector3::zeros(),
        pos: Vector3::new(o.lat_rad, o.lon_rad, o.height_m),
        v: traj.velocity(0.0),
    };

    let mut run = SimRun {
        imu: Vec::with_capacity(n_imu as usize),
        gnss: Vec::new(),
        truth: Vec::with_capacity((n_imu / truth_dec + 1) as usize),
        gyro_scale_factor: gyro.scale_factor,
        accel_scale_factor: accel.scale_factor,
    };

    let mut rec = Recorder {
        cfg,
        truth_due: Every::new(truth_dec),
        gnss_due: Every::new(gnss_dec),
        gnss_rng,
    };
    rec.record(&m, &gyro, &accel, &mut run);
    let mut knot_idx = 0;
    let mut pieces: Vec<f64> = Vec::with_capacity(8);
    for k in 1..=n_imu {
        let ta = time(k - 1);
        let tb = time(k);
        pieces.clear();
        pieces.push(ta);
        while knot_idx < knots.len() && knots[knot_idx] <= ta + KNOT_EPS_S {
            knot_idx += 1;
        }
        let mut j = knot_idx;
        while j < knots.len() && knots[j] < tb - KNOT_EPS_S {
            pieces.push(knots[j]);
            j += 1;
        }
        pieces.push(tb);

        let (dtheta, dvel) = true_increments(&mut m, &pieces, cfg.integration.sub_intervals);
        m.advance_to(tb);

        let dt = tb - ta;
        let dtheta_b = gyro.measure(&dtheta, dt, &mut imu_rng);
        let dvel_b = accel.measure(&dvel, dt, &mut imu_rng);
        run.imu.push(ImuSample {
            t_s: tb,
            dt_s: dt,
            dtheta_b,
            dvel_b,
        });
        rec.record(&m, &gyro, &accel, &mut run);
    }
    Ok(run)
}

/// The true angle and velocity increments over an IMU interval split at the trajectory's
/// knots (`pieces`: its boundaries), by Gauss-Legendre quadrature on `sub` sub-intervals of
/// each piece, the marcher carried along to each node.
fn true_increments(m: &mut Marcher<'_>, pieces: &[f64], sub: u32) -> (Vector3<f64>, Vector3<f64>) {
    let traj = m.traj;
    let mut dtheta = Vector3::zeros();
    let mut dvel = Vector3::zeros();
    for w in pieces.windows(2) {
        let len = (w[1] - w[0]) / f64::from(sub);
        for s in 0..sub {
            let a = w[0] + len * f64::from(s);
            let half = 0.5 * len;
            let mid = a + half;
            for (x, wt) in GL_X.iter().zip(GL_W) {
                let t = mid + half * x;
                m.advance_to(t);
                let kin = traj.kinematics(t);
                let (om, f) = imu_truth(&kin, &m.pos);
                dtheta += (wt * half) * om;
                dvel += (wt * half) * f;
            }
        }
    }
    (dtheta, dvel)
}

/// Truth rows and GNSS epochs at the IMU boundaries, each at its decimation.
struct Recorder<'a> {
    cfg: &'a SimConfig,
    truth_due: Every,
    gnss_due: Every,
    gnss_rng: StdRng,
}

impl Recorder<'_> {
    /// Truth and GNSS at the boundary t_k (the marcher sits exactly there), when due.
    fn record(
        &mut self,
        m: &Marcher<'_>,
        gyro: &SensorState,
        accel: &SensorState,
        run: &mut SimRun,
    ) {
        let want_truth = self.truth_due.tick();
        let want_gnss = self.gnss_due.tick();
        if !(want_truth || want_gnss) {
            return;
        }
        let kin = m.traj.kinematics(m.t);
        if want_truth {
            run.truth.push(TruthRow {
                t_s: m.t,
                lat_rad: m.pos.x,
                lon_rad: wrap(m.pos.y),
                height_m: m.pos.z,
                v_n: kin.v_n,
                roll_rad: wrap(kin.roll_rad),
                pitch_rad: kin.pitch_rad,
                yaw_rad: wrap(kin.yaw_rad),
                accel_bias_b: accel.bias(),
                gyro_bias_b: gyro.bias(),
            });
        }
        if let (true, Some(g)) = (want_gnss, &self.cfg.gnss) {
            if !g.in_outage(m.t) {
                let env = Environment::at(m.pos.x, m.pos.z, &kin.v_n);
                let omega_eb_b = kin.omega_nb_b + kin.c_nb.transpose() * env.omega_en_n;
                let truth = EpochTruth {
                    t_s: m.t,
                    pos: &m.pos,
                    v_n: &kin.v_n,
                    c_nb: &kin.c_nb,
                    omega_eb_b: &omega_eb_b,
                };
                run.gnss.push(gnss::epoch(g, &truth, &mut self.gnss_rng));
            }
        }
    }
}
