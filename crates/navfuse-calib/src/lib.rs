//! Multi-position IMU calibration: from one recording in which the IMU rests in several
//! orientations, with rotations between them, the deterministic sensor errors of
//! [`navfuse_core::calibration`]:
//!
//! - accelerometer bias, scale factors and non-orthogonality: the 9-parameter model (bias 3,
//!   lower-triangular `M_a` 6). Nine, not twelve: at rest an accelerometer sees only gravity,
//!   whose magnitude is known and whose direction in the body is what each pose changes, so
//!   a rotation of the whole triad (the other three of a full `M_a`) changes no reading. The
//!   body frame is therefore the triad's own (x along the x accelerometer, y in the x-y
//!   accelerometer plane); turning it into the vehicle's is the mounting rotation's job;
//! - gyro bias (3), from the rests, with the Earth rate through each pose's attitude;
//! - with rotations between poses, the full gyro matrix `M_g` (scale factors and
//!   misalignment relative to the accelerometer frame, 9), by integrating the corrected gyro
//!   from one rest to the next against the attitudes gravity gives the poses (the method of
//!   Tedaldi, Pretto and Menegatti, ICRA 2014, solved jointly here with the poses' attitudes
//!   and the Earth rate).
//!
//! Local gravity and the Earth rate come from navfuse-core's WGS-84 model at the given
//! latitude and height. The static windows come from the filter's still detector
//! ([`poses`]), the solution from Levenberg-Marquardt on faer's dense QR ([`solve`]).
//! No I/O in the solver: samples in, an [`Estimate`] out; [`recording`] reads a recording
//! file and writes the snippet (the work of `navfuse imu-cal`).

pub mod error;
pub mod poses;
pub mod recording;
pub mod snippet;
pub mod solve;

pub use error::CalError;
pub use poses::{DetectOptions, Pose};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use navfuse_core::{wgs84, ImuSample, TriadErrors};
use solve::{Link, Params, Problem, BA, BG, MA, MA_ELEMENTS, MG};

/// The fewest static poses accepted.
pub const MIN_POSES: usize = 6;
/// Poses closer than this (angle between their gravity directions) count as one orientation.
pub const MIN_SEPARATION_DEG: f64 = 15.0;
/// Smallest eigenvalue of the mean of `u u^T` over the poses' gravity directions `u`: 1/3
/// for the six faces, 0 when every pose leaves one body axis horizontal.
pub const MIN_SPREAD: f64 = 0.08;
/// A rotation between poses shorter than this is not integrated (a nudge, or a gap).
const MIN_LINK_DEG: f64 = 10.0;

/// Where the recording was made and how to find its poses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalOptions {
    pub lat_rad: f64,
    pub height_m: f64,
    pub detect: DetectOptions,
    /// Estimate the gyro matrix when the recording rotates between poses (otherwise only the
    /// gyro bias).
    pub gyro_matrix: bool,
    /// Bias instability of the unit (accel m/s^2, gyro rad/s; 0 when unknown): how far the
    /// bias wanders from pose to pose, in the std of every pose's mean. The `[imu]`
    /// `accel_bias_std_mps2` / `gyro_bias_std_dph` that `navfuse allan` gives.
    pub accel_bias_stability_mps2: f64,
    pub gyro_bias_stability_radps: f64,
}

impl CalOptions {
    pub fn at(lat_rad: f64, height_m: f64) -> Self {
        CalOptions {
            lat_rad,
            height_m,
            detect: DetectOptions::default(),
            gyro_matrix: true,
            accel_bias_stability_mps2: 0.0,
            gyro_bias_stability_radps: 0.0,
        }
    }
}

/// Std of a triad's estimate: of the bias and of every element of `M` (0 where not
/// estimated).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriadStd {
    pub bias: Vector3<f64>,
    pub matrix: Matrix3<f64>,
}

/// One pose of the report.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseReport {
    pub t_start_s: f64,
    pub t_end_s: f64,
    pub samples: usize,
    /// Estimated attitude (rad): which way the IMU rested.
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// Residuals of the mean specific force (m/s^2) and rate (rad/s), and each over its std.
    pub accel_residual_mps2: Vector3<f64>,
    pub gyro_residual_radps: Vector3<f64>,
    pub accel_normalised: f64,
    pub gyro_normalised: f64,
}

/// One rotation between poses.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkReport {
    /// Index of the pose it starts from (into [`Estimate::poses`]).
    pub from: usize,
    pub duration_s: f64,
    /// Angle turned (rad).
    pub angle_rad: f64,
    /// Mismatch of the integrated rotation against the next pose (rad, body axes).
    pub residual_rad: Vector3<f64>,
    pub normalised: f64,
}

/// The calibration and how well the recording supports it.
#[derive(Clone, Debug)]
pub struct Estimate {
    pub accel: TriadErrors,
    pub gyro: TriadErrors,
    pub accel_std: TriadStd,
    pub gyro_std: TriadStd,
    /// False when the recording had too little rotation between poses: the gyro matrix is
    /// then the identity and only the gyro bias is estimated.
    pub gyro_matrix_estimated: bool,
    pub poses: Vec<PoseReport>,
    pub links: Vec<LinkReport>,
    /// Per-sample white noise seen in the rests (accel m/s^2, gyro rad/s).
    pub accel_noise_std: Vector3<f64>,
    pub gyro_noise_std: Vector3<f64>,
    /// Variance factors of the accel rests, gyro rests and rotations (1: white noise explains
    /// the residuals).
    pub variance_factors: [f64; 3],
    pub gravity_mps2: f64,
    pub iterations: usize,
}

/// Check the samples: enough of them, finite, time increasing. `offset`: index of `s[0]` in
/// the caller's recording, for messages.
fn validate(s: &[ImuSample], offset: usize) -> Result<(), CalError> {
    const NEED: usize = 100;
    if s.len() < NEED {
        return Err(CalError::TooShort {
            found: s.len(),
            need: NEED,
        });
    }
    for (i, x) in s.iter().enumerate() {
        if !(x.t_s.is_finite()
            && x.dt_s.is_finite()
            && x.dtheta_b.iter().all(|v| v.is_finite())
            && x.dvel_b.iter().all(|v| v.is_finite()))
        {
            return Err(CalError::NotFinite {
                index: offset + i,
                t_s: x.t_s,
            });
        }
        if x.dt_s <= 0.0 || (i > 0 && x.t_s <= s[i - 1].t_s) {
            return Err(CalError::TimeOrder {
                index: offset + i,
                t_s: x.t_s,
            });
        }
    }
    Ok(())
}

/// Roll and pitch of a body whose accelerometer reads `f` at rest, yaw `yaw`.
fn level(f: &Vector3<f64>, yaw: f64) -> UnitQuaternion<f64> {
    let roll = (-f.y).atan2(-f.z);
    let pitch = f.x.atan2((f.y * f.y + f.z * f.z).sqrt());
    navfuse_core::rotation::quat_from_euler(roll, pitch, yaw)
}

/// Refuse pose sets that cannot determine the accelerometer model.
fn check_geometry(poses: &[Pose]) -> Result<(), CalError> {
    if poses.len() < MIN_POSES {
        return Err(CalError::TooFewPoses {
            found: poses.len(),
            need: MIN_POSES,
        });
    }
    let dirs: Vec<Vector3<f64>> = poses.iter().map(|p| p.f_mean.normalize()).collect();
    let mut distinct: Vec<Vector3<f64>> = Vec::new();
    for d in &dirs {
        if distinct
            .iter()
            .all(|e| e.dot(d).clamp(-1.0, 1.0).acos() > MIN_SEPARATION_DEG.to_radians())
        {
            distinct.push(*d);
        }
    }
    let s = dirs
        .iter()
        .fold(Matrix3::zeros(), |a, d| a + d * d.transpose())
        / dirs.len() as f64;
    let spread = s.symmetric_eigenvalues().min();
    if distinct.len() < MIN_POSES || spread < MIN_SPREAD {
        return Err(CalError::PosesTooClose {
            distinct: distinct.len(),
            need: MIN_POSES,
            min_sep_deg: MIN_SEPARATION_DEG,
            spread,
            min_spread: MIN_SPREAD,
        });
    }
    Ok(())
}

/// Calibrate from a recording of raw IMU samples (sensor axes, before any mounting).
pub fn calibrate(samples: &[ImuSample], o: &CalOptions) -> Result<Estimate, CalError> {
    check_options(o)?;
    // A reader's first sample has no interval yet (dt 0, no increment): skip such a start.
    let skip = samples.iter().take_while(|x| x.dt_s == 0.0).count();
    let samples = &samples[skip..];
    validate(samples, skip)?;
    let poses = poses::detect(samples, &o.detect)?;
    check_geometry(&poses)?;
    let dt = poses::median_dt(samples);
    let (accel_std, gyro_std) = poses::pooled_noise(&poses);
    let n_all: f64 = poses.iter().map(|p| p.samples() as f64).sum();
    let bg0 = poses
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.w_mean * p.samples() as f64)
        / n_all;

    let (mut links, mut angles) = find_links(samples, &poses, dt, bg0);
    let total_deg: f64 = angles.iter().sum::<f64>().to_degrees();
    let rotating = angles
        .iter()
        .filter(|a| a.to_degrees() >= MIN_LINK_DEG)
        .count();
    let estimate_gyro_matrix = o.gyro_matrix && rotating >= 5 && total_deg >= 360.0;
    if !estimate_gyro_matrix {
        // Without the gyro matrix a link still ties the poses' attitudes together, but its
        // residual would carry the unmodelled scale error: keep only the rests.
        links.clear();
        angles.clear();
    }

    let gravity = wgs84::normal_gravity(o.lat_rad, o.height_m);
    let omega_ie_n = wgs84::omega_ie_n(o.lat_rad);
    let p0 = Params {
        ba: Vector3::zeros(),
        ma: Matrix3::identity(),
        bg: bg0,
        mg: Matrix3::identity(),
        q_nb: initial_attitudes(samples, &poses, &links, bg0, omega_ie_n),
    };
    let pr = Problem {
        samples,
        poses: &poses,
        links,
        gravity_mps2: gravity,
        omega_ie_n,
        estimate_gyro_matrix,
        accel_std,
        gyro_std,
        dt_s: dt,
        accel_bias_stability: o.accel_bias_stability_mps2,
        gyro_bias_stability: o.gyro_bias_stability_radps,
    };
    let sol = solve::solve(&pr, p0)?;
    let (accel_std_est, gyro_std_est) = triad_stds(&pr, &sol);
    let p = &sol.params;
    Ok(Estimate {
        accel: TriadErrors {
            bias: p.ba,
            matrix: p.ma,
        },
        gyro: TriadErrors {
            bias: p.bg,
            matrix: p.mg,
        },
        accel_std: accel_std_est,
        gyro_std: gyro_std_est,
        gyro_matrix_estimated: estimate_gyro_matrix,
        poses: pose_reports(&poses, &sol),
        links: link_reports(&pr, &angles, &sol),
        accel_noise_std: accel_std,
        gyro_noise_std: gyro_std,
        variance_factors: sol.variance_factors,
        gravity_mps2: gravity,
        iterations: sol.iterations,
    })
}

/// Refuse a non-finite latitude or height, or a bias stability that is not a finite
/// non-negative number.
fn check_options(o: &CalOptions) -> Result<(), CalError> {
    for (what, value) in [
        ("latitude", o.lat_rad),
        ("height", o.height_m),
        ("accel bias stability", o.accel_bias_stability_mps2),
        ("gyro bias stability", o.gyro_bias_stability_radps),
    ] {
        if !value.is_finite() || (what.contains("stability") && value < 0.0) {
            return Err(CalError::BadOption { what, value });
        }
    }
    Ok(())
}

/// The rotation the gyro measures over `samples`, with the bias `bg` taken off.
fn integrate_gyro(samples: &[ImuSample], bg: Vector3<f64>) -> UnitQuaternion<f64> {
    samples.iter().fold(UnitQuaternion::identity(), |q, x| {
        q * UnitQuaternion::from_scaled_axis(x.dtheta_b - bg * x.dt_s)
    })
}

/// Rotations between consecutive poses over an unbroken stretch of samples, with the angle
/// each turns (gyro bias `bg0` taken off).
fn find_links(
    samples: &[ImuSample],
    poses: &[Pose],
    dt: f64,
    bg0: Vector3<f64>,
) -> (Vec<Link>, Vec<f64>) {
    let mut links = Vec::new();
    let mut angles = Vec::new();
    for (k, w) in poses.windows(2).enumerate() {
        let range = w[0].range.end..w[1].range.start;
        let seg = &samples[w[0].range.end - 1..w[1].range.start + 1];
        let unbroken = seg
            .windows(2)
            .all(|p| (p[1].t_s - p[0].t_s - p[1].dt_s).abs() <= 0.5 * dt);
        if !unbroken || range.is_empty() {
            continue;
        }
        let d = integrate_gyro(&samples[range.clone()], bg0);
        let duration_s: f64 = samples[range.clone()].iter().map(|x| x.dt_s).sum();
        links.push(Link {
            from: k,
            range,
            duration_s,
        });
        angles.push(d.angle());
    }
    (links, angles)
}

/// The poses' starting attitudes: no sensor error but the rests' mean rate as gyro bias;
/// pose 1 levelled at yaw 0, each later pose carried from the one before through the gyro
/// where a link joins them.
fn initial_attitudes(
    samples: &[ImuSample],
    poses: &[Pose],
    links: &[Link],
    bg0: Vector3<f64>,
    omega_ie_n: Vector3<f64>,
) -> Vec<UnitQuaternion<f64>> {
    let mut q_nb: Vec<UnitQuaternion<f64>> = Vec::with_capacity(poses.len());
    for (k, p) in poses.iter().enumerate() {
        let q = match links.iter().find(|l| l.from + 1 == k) {
            Some(l) => {
                let d = integrate_gyro(&samples[l.range.clone()], bg0);
                UnitQuaternion::from_scaled_axis(-omega_ie_n * l.duration_s) * q_nb[k - 1] * d
            }
            None => level(&p.f_mean, 0.0),
        };
        q_nb.push(q);
    }
    q_nb
}

/// Std of every unknown of the two triads, from the covariance of the active ones (0 where
/// not estimated).
fn triad_stds(pr: &Problem, sol: &solve::Solution) -> (TriadStd, TriadStd) {
    let mut var = vec![0.0; pr.n_params()];
    for (a, &i) in sol.active.iter().enumerate() {
        var[i] = sol.cov[(a, a)].max(0.0);
    }
    let sd = |i: usize| var[i].sqrt();
    let mut accel_std_m = Matrix3::zeros();
    for (j, &(r, c)) in MA_ELEMENTS.iter().enumerate() {
        accel_std_m[(r, c)] = sd(MA.start + j);
    }
    let mut gyro_std_m = Matrix3::zeros();
    if pr.estimate_gyro_matrix {
        for j in 0..9 {
            gyro_std_m[(j / 3, j % 3)] = sd(MG.start + j);
        }
    }
    (
        TriadStd {
            bias: Vector3::new(sd(BA.start), sd(BA.start + 1), sd(BA.start + 2)),
            matrix: accel_std_m,
        },
        TriadStd {
            bias: Vector3::new(sd(BG.start), sd(BG.start + 1), sd(BG.start + 2)),
            matrix: gyro_std_m,
        },
    )
}

/// Each pose's estimated attitude and residuals (the solution's first `6 * poses` rows).
fn pose_reports(poses: &[Pose], sol: &solve::Solution) -> Vec<PoseReport> {
    let p = &sol.params;
    let mut pose_reports = Vec::with_capacity(poses.len());
    for (k, pose) in poses.iter().enumerate() {
        let (roll, pitch, yaw) = navfuse_core::rotation::euler_from_quat(&p.q_nb[k]);
        let ra = Vector3::from_iterator(sol.residuals[6 * k..6 * k + 3].iter().copied());
        let rg = Vector3::from_iterator(sol.residuals[6 * k + 3..6 * k + 6].iter().copied());
        let norm = |r: &Vector3<f64>, off: usize| {
            ((0..3)
                .map(|i| (r[i] / sol.residual_std[6 * k + off + i]).powi(2))
                .sum::<f64>()
                / 3.0)
                .sqrt()
        };
        pose_reports.push(PoseReport {
            t_start_s: pose.t_start_s,
            t_end_s: pose.t_end_s,
            samples: pose.samples(),
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
            accel_normalised: norm(&ra, 0),
            gyro_normalised: norm(&rg, 3),
            accel_residual_mps2: ra,
            gyro_residual_radps: rg,
        });
    }
    pose_reports
}

/// Each rotation's residual against the next pose (the rows after the poses').
fn link_reports(pr: &Problem, angles: &[f64], sol: &solve::Solution) -> Vec<LinkReport> {
    let base = 6 * pr.poses.len();
    pr.links
        .iter()
        .zip(angles)
        .enumerate()
        .map(|(i, (l, a))| {
            let o = base + 3 * i;
            let r = Vector3::from_iterator(sol.residuals[o..o + 3].iter().copied());
            LinkReport {
                from: l.from,
                duration_s: l.duration_s,
                angle_rad: *a,
                normalised: ((0..3)
                    .map(|j| (r[j] / sol.residual_std[o + j]).powi(2))
                    .sum::<f64>()
                    / 3.0)
                    .sqrt(),
                residual_rad: r,
            }
        })
        .collect()
}
