//! Rauch-Tung-Striebel smoothing of the error state over a recorded forward pass.
//!
//! The forward filter stores a snapshot at every measurement time and on a regular grid
//! (default 1 s): the nominal state after the updates, the covariance before and after them,
//! the summed correction the updates applied, and the transition accumulated since the last
//! snapshot. That keeps memory at a few kB per snapshot (about 75 MB for an hour at 1 s with
//! 21 states) whatever the IMU rate, and the backward pass is exact at the snapshots. Rows in
//! between take the smoothed correction interpolated linearly: it varies slowly.
//!
//! With closed-loop feedback the forward error state is zero after every update, so the
//! backward recursion runs on corrections relative to the forward nominal:
//! `d_k = C_k (d_{k+1} + u_{k+1})`, `C_k = P_k+ Phi^T (P_{k+1}-)^-1`, where `u_{k+1}` is the
//! correction the updates at `k+1` applied (the nominal moved from `x-` to `x+` by it).

use crate::eskf::{apply_correction, Eskf};
use crate::layout::{ATT, BA, BG, POS, VEL};
use crate::model::Transition;
use crate::navigator::SolutionRow;
use nalgebra::{Cholesky, SMatrix, SVector, Vector3};
use navfuse_core::NavState;

/// One stored epoch of the forward pass.
#[derive(Clone, Debug)]
pub struct Snapshot<const N: usize> {
    pub t_s: f64,
    pub nav: NavState,
    p_minus: SMatrix<f64, N, N>,
    p_plus: SMatrix<f64, N, N>,
    /// Correction applied by the updates at this epoch (error-state coordinates).
    dx: SVector<f64, N>,
    /// Transition from the previous snapshot to this one.
    phi: SMatrix<f64, N, N>,
}

/// Records the forward pass for the backward one.
#[derive(Clone, Debug)]
pub struct Recorder<const N: usize> {
    grid_s: f64,
    next_t: f64,
    phi: SMatrix<f64, N, N>,
    p_minus: Option<SMatrix<f64, N, N>>,
    dx: SVector<f64, N>,
    pending: bool,
    pub snapshots: Vec<Snapshot<N>>,
}

impl<const N: usize> Recorder<N> {
    pub fn new(grid_s: f64) -> Self {
        Recorder {
            grid_s,
            next_t: f64::NEG_INFINITY,
            phi: SMatrix::identity(),
            p_minus: None,
            dx: SVector::zeros(),
            pending: false,
            snapshots: Vec::new(),
        }
    }

    /// Store the current epoch and start accumulating afresh.
    pub(crate) fn close(&mut self, f: &Eskf<N>) {
        self.snapshots.push(Snapshot {
            t_s: f.t_s,
            nav: f.nav,
            p_minus: self.p_minus.take().unwrap_or(f.p),
            p_plus: f.p,
            dx: self.dx,
            phi: self.phi,
        });
        self.phi = SMatrix::identity();
        self.dx = SVector::zeros();
        self.pending = false;
        self.next_t = ((f.t_s / self.grid_s).floor() + 1.0) * self.grid_s;
    }

    pub(crate) fn before_predict(&mut self, f: &Eskf<N>) {
        if self.pending {
            self.close(f);
        }
    }

    pub(crate) fn after_predict(&mut self, phi: &Transition, f: &Eskf<N>) {
        let acc = self.phi;
        phi.mul_left(&acc, &mut self.phi);
        if f.t_s >= self.next_t {
            self.close(f);
        }
    }

    pub(crate) fn on_update(&mut self, p_before: &SMatrix<f64, N, N>, dx: &SVector<f64, N>) {
        if self.p_minus.is_none() {
            self.p_minus = Some(*p_before);
        }
        self.dx += dx;
        self.pending = true;
    }
}

/// The smoothed correction and covariance diagonal at one snapshot.
#[derive(Clone, Copy, Debug)]
pub struct Smoothed<const N: usize> {
    pub t_s: f64,
    pub dx: SVector<f64, N>,
    pub p_diag: SVector<f64, N>,
}

/// The backward pass.
pub fn rts<const N: usize>(snaps: &[Snapshot<N>]) -> Vec<Smoothed<N>> {
    let Some(last) = snaps.last() else {
        return Vec::new();
    };
    let mut out = vec![
        Smoothed {
            t_s: 0.0,
            dx: SVector::zeros(),
            p_diag: SVector::zeros()
        };
        snaps.len()
    ];
    let mut d = SVector::<f64, N>::zeros();
    let mut ps = last.p_plus;
    out[snaps.len() - 1] = Smoothed {
        t_s: last.t_s,
        dx: d,
        p_diag: ps.diagonal(),
    };
    for k in (0..snaps.len() - 1).rev() {
        let (a, b) = (&snaps[k], &snaps[k + 1]);
        // C = P_k+ Phi^T (P_{k+1}-)^-1 = ((P_{k+1}-)^-1 Phi P_k+)^T.
        // States the run does not estimate (a calibration left off) have zero rows and
        // columns: a unit diagonal there makes the matrix invertible without touching the
        // rest, and their rows of C come out zero, as they must.
        let mut p_minus = b.p_minus;
        for i in 0..N {
            if p_minus[(i, i)] == 0.0 {
                p_minus[(i, i)] = 1.0;
            }
        }
        let c = match Cholesky::new(p_minus) {
            Some(ch) => ch.solve(&(b.phi * a.p_plus)).transpose(),
            None => SMatrix::zeros(),
        };
        d = c * (d + b.dx);
        ps = a.p_plus + c * (ps - b.p_minus) * c.transpose();
        ps = (ps + ps.transpose()) * 0.5;
        out[k] = Smoothed {
            t_s: a.t_s,
            dx: d,
            p_diag: ps.diagonal(),
        };
    }
    out
}

/// Apply the smoothed corrections to forward rows (sorted by time, one segment).
pub fn smooth_rows<const N: usize>(rows: &mut [SolutionRow], sm: &[Smoothed<N>]) {
    if sm.is_empty() {
        return;
    }
    let mut k = 0;
    for r in rows.iter_mut() {
        // The last snapshot at or before the row: at an update epoch that is the one after
        // the update, which is what a row emitted there shows.
        while k + 1 < sm.len() && sm[k + 1].t_s <= r.t_s {
            k += 1;
        }
        let (dx, pd) = if k + 1 < sm.len() && r.t_s >= sm[k].t_s {
            let (a, b) = (&sm[k], &sm[k + 1]);
            let w = if b.t_s > a.t_s {
                ((r.t_s - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (
                a.dx + (b.dx - a.dx) * w,
                a.p_diag + (b.p_diag - a.p_diag) * w,
            )
        } else {
            let s = if r.t_s < sm[0].t_s {
                &sm[0]
            } else {
                &sm[sm.len() - 1]
            };
            (s.dx, s.p_diag)
        };
        apply_correction::<N>(
            &mut r.nav,
            &mut r.gyro_bias,
            &mut r.accel_bias,
            &mut r.gyro_scale,
            &mut r.accel_scale,
            &mut r.cal,
            &dx,
        );
        let std = |range: std::ops::Range<usize>| {
            Vector3::new(
                pd[range.start].max(0.0).sqrt(),
                pd[range.start + 1].max(0.0).sqrt(),
                pd[range.start + 2].max(0.0).sqrt(),
            )
        };
        r.pos_std_m = std(POS);
        r.vel_std_mps = std(VEL);
        r.att_std_rad = std(ATT);
        r.accel_bias_std = std(BA);
        r.gyro_bias_std = std(BG);
        if crate::layout::has_cal(N) {
            let sd = |i: usize| pd[i].max(0.0).sqrt();
            r.cal_std = crate::eskf::Calibration {
                lever_arm_b: std(crate::layout::lever_arm(N)),
                time_offset_s: sd(crate::layout::time_offset(N)),
                odo_scale: sd(crate::layout::odo_scale(N)),
                baro_offset_m: sd(crate::layout::baro_offset(N)),
                mag_heading_rad: sd(crate::layout::mag_heading(N)),
            };
        }
    }
}
