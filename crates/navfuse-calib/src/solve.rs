//! The least-squares problem and its Levenberg-Marquardt solution.
//!
//! Unknowns (layout declared once below): accelerometer bias and lower-triangular matrix
//! (9), gyro bias (3), gyro matrix (9, only with rotations between poses), and the attitude
//! `q_nb` of every pose (3 each, a left rotation-vector perturbation in NED).
//!
//! Residuals, each divided by its std:
//! - per pose, the mean raw specific force less `b_a + M_a c_bn f_n` with `f_n = (0, 0, -g)`
//!   from the normal gravity model (3);
//! - per pose, the mean raw rate less `b_g + M_g c_bn omega_ie_n` (3);
//! - per rotation between consecutive poses, `log(q_nb,k+1^-1 exp(-omega_ie_n T) q_nb,k dq)`
//!   with `dq` the product of `exp(M_g^-1 (dtheta - b_g dt))` over the samples between the two
//!   rests and `T` their total time: the pose the corrected gyro predicts against the pose
//!   gravity and the Earth rate say (3). The Earth-rate factor is exact: NED turns about a
//!   fixed axis relative to inertial space.
//!
//! Window means carry all the information the samples of a rest hold about these unknowns
//! (the sum of squares over a window is its mean's times n plus a scatter that no unknown
//! changes), so the stacked Jacobian has one row per mean, not one per sample.
//!
//! Weights: the white noise per sample comes from the pooled scatter within the rests (std of
//! a mean: sigma / sqrt(n); of an integrated rotation: sigma dt sqrt(n)), plus the bias
//! instability given by the caller (a pose's mean sees the bias of its own 20 s, not the
//! recording's mean; `navfuse allan` measures it). What white noise does
//! not explain (bias drift from pose to pose, a hand that trembles) is measured afterwards by
//! a variance factor per residual group (chi-square over its redundancy, the redundancy from
//! the leverages of the QR's thin Q): a group whose factor exceeds one is re-weighted and the
//! problem solved again, so the stated std covers what the residuals show.

use crate::error::CalError;
use crate::poses::{pooled_noise, Pose};
use faer::prelude::*;
use nalgebra::{DMatrix, Matrix3, UnitQuaternion, Vector3};
use navfuse_core::ImuSample;
use std::ops::Range;

/// Parameter layout (global indices; the gyro matrix block may be inactive).
pub const BA: Range<usize> = 0..3;
pub const MA: Range<usize> = 3..9;
pub const BG: Range<usize> = 9..12;
pub const MG: Range<usize> = 12..21;
/// First pose attitude; pose k uses `POSE0 + 3k ..+3`.
pub const POSE0: usize = 21;
/// Elements of the lower-triangular accelerometer matrix, in the order of `MA`.
pub const MA_ELEMENTS: [(usize, usize); 6] = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)];

/// Residual groups for the variance factors.
const G_ACCEL: usize = 0;
const G_GYRO: usize = 1;
const G_LINK: usize = 2;

/// A rotation between two consecutive poses.
#[derive(Clone, Debug)]
pub struct Link {
    pub from: usize,
    /// Samples integrated (from the end of pose `from` to the start of pose `from + 1`).
    pub range: Range<usize>,
    pub duration_s: f64,
}

/// What the solver works on.
pub struct Problem<'a> {
    pub samples: &'a [ImuSample],
    pub poses: &'a [Pose],
    pub links: Vec<Link>,
    pub gravity_mps2: f64,
    pub omega_ie_n: Vector3<f64>,
    pub estimate_gyro_matrix: bool,
    /// Per-sample white noise per axis (accel m/s^2, gyro rad/s).
    pub accel_std: Vector3<f64>,
    pub gyro_std: Vector3<f64>,
    pub dt_s: f64,
    /// Bias instability (std of the bias's wander, accel m/s^2, gyro rad/s): added to the
    /// variance of every pose's mean, as the bias a pose sees is not the recording's mean.
    pub accel_bias_stability: f64,
    pub gyro_bias_stability: f64,
}

/// A point in parameter space.
#[derive(Clone, Debug)]
pub struct Params {
    pub ba: Vector3<f64>,
    pub ma: Matrix3<f64>,
    pub bg: Vector3<f64>,
    pub mg: Matrix3<f64>,
    pub q_nb: Vec<UnitQuaternion<f64>>,
}

impl Params {
    /// Move by `dx` (global layout).
    fn retract(&self, dx: &[f64]) -> Params {
        let mut p = self.clone();
        for i in 0..3 {
            p.ba[i] += dx[BA.start + i];
            p.bg[i] += dx[BG.start + i];
        }
        for (j, &(r, c)) in MA_ELEMENTS.iter().enumerate() {
            p.ma[(r, c)] += dx[MA.start + j];
        }
        for j in 0..9 {
            p.mg[(j / 3, j % 3)] += dx[MG.start + j];
        }
        for (k, q) in p.q_nb.iter_mut().enumerate() {
            let i = POSE0 + 3 * k;
            let d = Vector3::new(dx[i], dx[i + 1], dx[i + 2]);
            *q = UnitQuaternion::from_scaled_axis(d) * *q;
        }
        p
    }
}

/// Rotation over a link from the gyro alone: the product of `exp(M_g^-1 (dtheta - b_g dt))`
/// with the two-sample coning term (as navfuse-core's strapdown: `+ dtheta_prev x dtheta / 12`).
pub fn link_delta(
    s: &[ImuSample],
    bg: &Vector3<f64>,
    mg_inv: &Matrix3<f64>,
) -> UnitQuaternion<f64> {
    let mut q = UnitQuaternion::identity();
    let mut prev: Option<Vector3<f64>> = None;
    for x in s {
        let d = mg_inv * (x.dtheta_b - bg * x.dt_s);
        let rot = match prev {
            Some(p) => d + p.cross(&d) / 12.0,
            None => d,
        };
        q *= UnitQuaternion::from_scaled_axis(rot);
        prev = Some(d);
    }
    q.renormalize();
    q
}

impl Problem<'_> {
    pub fn n_params(&self) -> usize {
        POSE0 + 3 * self.poses.len()
    }

    /// Global indices of the unknowns being solved for.
    fn active(&self) -> Vec<usize> {
        (0..self.n_params())
            .filter(|i| self.estimate_gyro_matrix || !MG.contains(i))
            .collect()
    }

    fn n_residuals(&self) -> usize {
        6 * self.poses.len() + 3 * self.links.len()
    }

    /// Group of each residual row.
    fn groups(&self) -> Vec<usize> {
        let mut g = Vec::with_capacity(self.n_residuals());
        for _ in self.poses {
            g.extend([G_ACCEL; 3]);
            g.extend([G_GYRO; 3]);
        }
        for _ in &self.links {
            g.extend([G_LINK; 3]);
        }
        g
    }

    /// Each row's std from white noise alone.
    fn white_std(&self) -> Vec<f64> {
        let mut s = Vec::with_capacity(self.n_residuals());
        // A noiseless simulation still needs a scale to divide by.
        let a = self.accel_std.map(|v| v.max(1e-7));
        let w = self.gyro_std.map(|v| v.max(1e-9));
        let (da, dg) = (self.accel_bias_stability, self.gyro_bias_stability);
        for p in self.poses {
            let n = p.samples() as f64;
            s.extend((0..3).map(|i| (a[i] * a[i] / n + da * da).sqrt()));
            s.extend((0..3).map(|i| (w[i] * w[i] / n + dg * dg).sqrt()));
        }
        for l in &self.links {
            let n = l.range.len() as f64;
            let t = l.duration_s;
            s.extend((0..3).map(|i| ((w[i] * self.dt_s).powi(2) * n + (dg * t).powi(2)).sqrt()));
        }
        s
    }

    fn deltas(&self, p: &Params) -> Option<Vec<UnitQuaternion<f64>>> {
        let inv = p.mg.try_inverse()?;
        Some(
            self.links
                .iter()
                .map(|l| link_delta(&self.samples[l.range.clone()], &p.bg, &inv))
                .collect(),
        )
    }

    /// Unweighted residuals at `p` with the link rotations `dq`.
    fn residuals_with(&self, p: &Params, dq: &[UnitQuaternion<f64>]) -> Vec<f64> {
        let mut r = Vec::with_capacity(self.n_residuals());
        let f_n = Vector3::new(0.0, 0.0, -self.gravity_mps2);
        for (k, pose) in self.poses.iter().enumerate() {
            let c_bn = p.q_nb[k].inverse();
            let ea = pose.f_mean - p.ba - p.ma * (c_bn * f_n);
            let eg = pose.w_mean - p.bg - p.mg * (c_bn * self.omega_ie_n);
            r.extend(ea.iter());
            r.extend(eg.iter());
        }
        for (l, d) in self.links.iter().zip(dq) {
            let earth = UnitQuaternion::from_scaled_axis(-self.omega_ie_n * l.duration_s);
            let pred = earth * p.q_nb[l.from] * d;
            let e = (p.q_nb[l.from + 1].inverse() * pred).scaled_axis();
            r.extend(e.iter());
        }
        r
    }

    pub fn residuals(&self, p: &Params) -> Option<Vec<f64>> {
        Some(self.residuals_with(p, &self.deltas(p)?))
    }
}

/// The weighted Jacobian (rows: residuals, columns: active unknowns) by central
/// differences; the link rotations are integrated again only for the gyro columns.
fn jacobian(pr: &Problem, p: &Params, w: &[f64], active: &[usize]) -> Option<Mat<f64>> {
    let base = pr.deltas(p)?;
    let n = pr.n_params();
    let mut j = Mat::<f64>::zeros(pr.n_residuals(), active.len());
    let mut dx = vec![0.0; n];
    for (c, &i) in active.iter().enumerate() {
        let h = if BA.contains(&i) || BG.contains(&i) {
            1e-6
        } else {
            1e-7
        };
        let eval = |dx: &[f64]| -> Option<Vec<f64>> {
            let q = p.retract(dx);
            if BG.contains(&i) || MG.contains(&i) {
                pr.residuals(&q)
            } else {
                Some(pr.residuals_with(&q, &base))
            }
        };
        dx[i] = h;
        let rp = eval(&dx)?;
        dx[i] = -h;
        let rm = eval(&dx)?;
        dx[i] = 0.0;
        for r in 0..rp.len() {
            j[(r, c)] = (rp[r] - rm[r]) / (2.0 * h) / w[r];
        }
    }
    Some(j)
}

fn cost(r: &[f64], w: &[f64]) -> f64 {
    r.iter().zip(w).map(|(r, w)| (r / w).powi(2)).sum()
}

/// The damped Gauss-Newton step: least squares of `[J; sqrt(lambda) D] dx = [-r; 0]` with
/// `D` the column norms of `J` (Marquardt's scaling), by faer's Householder QR.
///
/// Why faer here and not nalgebra (which the filter uses for its fixed-size matrices): this is
/// a dynamic, tall problem (rows = 6 per pose + 3 per rotation + the damping rows, columns =
/// 18-21 + 3 per pose) that grows with the recording, and faer's blocked Householder QR with
/// its least-squares solve is the faster dense-dynamic kernel here. `benches/solve.rs` times
/// this step against nalgebra's dynamic QR (release, this 2-core machine, shared, medians):
/// 105 x 57 (12 poses) 93 us vs 187 us; 10,000 x 57 19 ms vs 28 ms; 100,000 x 57 161 ms vs
/// 523 ms. A `DMatrix` QR would do the job at 12 poses; faer keeps it cheap should the rows
/// grow (one row per sample, or many more poses).
pub fn damped_step(j: MatRef<'_, f64>, r_w: &[f64], lambda: f64) -> Vec<f64> {
    let (m, n) = (j.nrows(), j.ncols());
    let mut a = Mat::<f64>::zeros(m + n, n);
    a.as_mut().submatrix_mut(0, 0, m, n).copy_from(j);
    for c in 0..n {
        let d = j.col(c).norm_l2().max(1e-300);
        a[(m + c, c)] = lambda.sqrt() * d;
    }
    let mut b = Mat::<f64>::zeros(m + n, 1);
    for (i, v) in r_w.iter().enumerate() {
        b[(i, 0)] = -v;
    }
    let x = a.qr().solve_lstsq(&b);
    (0..n).map(|i| x[(i, 0)]).collect()
}

/// The same step with nalgebra's dynamic QR, for the benchmark (and a test that both agree).
pub fn damped_step_nalgebra(j: &DMatrix<f64>, r_w: &[f64], lambda: f64) -> Vec<f64> {
    let (m, n) = j.shape();
    let mut a = DMatrix::<f64>::zeros(m + n, n);
    a.view_mut((0, 0), (m, n)).copy_from(j);
    for c in 0..n {
        a[(m + c, c)] = lambda.sqrt() * j.column(c).norm().max(1e-300);
    }
    let mut b = nalgebra::DVector::<f64>::zeros(m + n);
    for (i, v) in r_w.iter().enumerate() {
        b[i] = -v;
    }
    let qr = a.qr();
    let qtb = qr.q().transpose() * b;
    let x = qr
        .r()
        .solve_upper_triangular(&qtb.rows(0, n).into_owned())
        .unwrap_or_else(|| nalgebra::DVector::from_element(n, f64::NAN));
    x.iter().copied().collect()
}

/// Outcome of [`solve`].
pub struct Solution {
    pub params: Params,
    /// Covariance of the active unknowns (global indices in `active`).
    pub cov: DMatrix<f64>,
    pub active: Vec<usize>,
    /// Unweighted residuals at the solution.
    pub residuals: Vec<f64>,
    /// Std of each residual row used in the end (white noise times the group's factor).
    pub residual_std: Vec<f64>,
    /// Variance factor per group: accel rests, gyro rests, rotations.
    pub variance_factors: [f64; 3],
    pub iterations: usize,
}

fn lm(
    pr: &Problem,
    mut p: Params,
    w: &[f64],
    active: &[usize],
    iters: &mut usize,
) -> Result<Params, CalError> {
    let n = pr.n_params();
    let bad = || CalError::Unobservable {
        what: "a gyro matrix became singular".into(),
    };
    let mut r = pr.residuals(&p).ok_or_else(bad)?;
    let mut c = cost(&r, w);
    let mut lambda = 1e-4;
    for _ in 0..100 {
        *iters += 1;
        let j = jacobian(pr, &p, w, active).ok_or_else(bad)?;
        let rw: Vec<f64> = r.iter().zip(w).map(|(r, w)| r / w).collect();
        let mut improved = false;
        for _ in 0..20 {
            let step = damped_step(j.as_ref(), &rw, lambda);
            if step.iter().any(|v| !v.is_finite()) {
                lambda *= 10.0;
                continue;
            }
            let mut dx = vec![0.0; n];
            for (s, &i) in step.iter().zip(active) {
                dx[i] = *s;
            }
            let q = p.retract(&dx);
            if let Some(rq) = pr.residuals(&q) {
                let cq = cost(&rq, w);
                if cq.is_finite() && cq <= c {
                    let done = c - cq <= 1e-12 * c + 1e-20;
                    p = q;
                    r = rq;
                    c = cq;
                    lambda = (lambda / 3.0).max(1e-12);
                    improved = true;
                    if done {
                        return Ok(p);
                    }
                    break;
                }
            }
            lambda *= 4.0;
        }
        if !improved {
            // No step lowers the cost: at the minimum to rounding.
            return Ok(p);
        }
    }
    Ok(p)
}

/// Solve from `p0`, with the variance-factor re-weighting described in the module docs.
pub fn solve(pr: &Problem, p0: Params) -> Result<Solution, CalError> {
    let active = pr.active();
    let groups = pr.groups();
    let white = pr.white_std();
    let mut factors = [1.0f64; 3];
    let mut p = p0;
    let mut iterations = 0;
    let m = pr.n_residuals();
    if m <= active.len() {
        return Err(CalError::Unobservable {
            what: format!("{m} residuals for {} unknowns", active.len()),
        });
    }
    const ROUNDS: usize = 8;
    for round in 0..ROUNDS {
        let w: Vec<f64> = white
            .iter()
            .zip(&groups)
            .map(|(s, g)| s * factors[*g].sqrt())
            .collect();
        p = lm(pr, p, &w, &active, &mut iterations)?;
        let r = pr.residuals(&p).ok_or(CalError::Unobservable {
            what: "a gyro matrix became singular".into(),
        })?;
        let j = jacobian(pr, &p, &w, &active).ok_or(CalError::Unobservable {
            what: "a gyro matrix became singular".into(),
        })?;
        let qr = j.qr();
        let rr = qr.thin_R();
        let n = active.len();
        let dmax = (0..n).map(|i| rr[(i, i)].abs()).fold(0.0, f64::max);
        // Negated so that a NaN on the diagonal counts as unobservable too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let weak = (0..n).find(|&i| !(rr[(i, i)].abs() > 1e-10 * dmax));
        if let Some(i) = weak {
            return Err(CalError::Unobservable {
                what: format!("unknown {} ({})", active[i], name(active[i])),
            });
        }
        let q = qr.compute_thin_Q();
        // Leverages and each group's redundancy and chi-square.
        let (mut chi2, mut red) = ([0.0f64; 3], [0.0f64; 3]);
        for i in 0..m {
            let h: f64 = (0..n).map(|c| q[(i, c)].powi(2)).sum();
            chi2[groups[i]] += (r[i] / w[i]).powi(2);
            red[groups[i]] += 1.0 - h;
        }
        let mut changed = false;
        for g in 0..3 {
            if red[g] > 0.5 {
                let f = (factors[g] * chi2[g] / red[g]).max(1.0);
                if (f / factors[g] - 1.0).abs() > 0.02 {
                    changed = true;
                }
                factors[g] = f;
            }
        }
        // Groups with little redundancy make the factors wander a little: after the last round
        // the covariance is taken as it stands.
        if !changed || round + 1 == ROUNDS {
            let mut rn = DMatrix::<f64>::zeros(n, n);
            for i in 0..n {
                for c in i..n {
                    rn[(i, c)] = rr[(i, c)];
                }
            }
            let rinv = rn.solve_upper_triangular(&DMatrix::identity(n, n)).ok_or(
                CalError::Unobservable {
                    what: "the normal matrix is singular".into(),
                },
            )?;
            let cov = &rinv * rinv.transpose();
            return Ok(Solution {
                params: p,
                cov,
                active,
                residuals: r,
                residual_std: w,
                variance_factors: factors,
                iterations,
            });
        }
    }
    unreachable!("the last round returns")
}

/// What unknown `i` of the layout is.
pub fn name(i: usize) -> String {
    let axis = ["x", "y", "z"];
    if BA.contains(&i) {
        format!("accel bias {}", axis[i - BA.start])
    } else if MA.contains(&i) {
        let (r, c) = MA_ELEMENTS[i - MA.start];
        format!("accel matrix ({r}, {c})")
    } else if BG.contains(&i) {
        format!("gyro bias {}", axis[i - BG.start])
    } else if MG.contains(&i) {
        let j = i - MG.start;
        format!("gyro matrix ({}, {})", j / 3, j % 3)
    } else {
        let k = (i - POSE0) / 3;
        format!("attitude of pose {}", k + 1)
    }
}

/// Pooled noise of the poses (re-exported for the caller's report).
pub fn noise(poses: &[Pose]) -> (Vector3<f64>, Vector3<f64>) {
    pooled_noise(poses)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// faer's step and nalgebra's agree (the benchmark compares like with like).
    #[test]
    fn faer_and_nalgebra_steps_agree() {
        let (m, n) = (105, 57);
        let j = DMatrix::from_fn(m, n, |i, c| {
            ((i * 31 + c * 17) % 23) as f64 - 11.0 + if i == c { 40.0 } else { 0.0 }
        });
        let r: Vec<f64> = (0..m).map(|i| (i as f64 * 0.37).sin()).collect();
        let jf = Mat::<f64>::from_fn(m, n, |i, c| j[(i, c)]);
        for lambda in [0.0, 1e-3, 10.0] {
            let a = damped_step(jf.as_ref(), &r, lambda);
            let b = damped_step_nalgebra(&j, &r, lambda);
            let scale = b.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for (x, y) in a.iter().zip(&b) {
                assert!(
                    (x - y).abs() <= 1e-10 * scale,
                    "lambda {lambda}: {x} vs {y}"
                );
            }
        }
    }
}
