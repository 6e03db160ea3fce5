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
//!
//! The recursion only holds while the forward state evolves by `Phi` and the updates. Where
//! it is set by other means (a position/velocity reset to GNSS, a covariance reset after
//! divergence, a strapdown restart after a long IMU gap, a realignment) the recording is
//! split into pieces ([`Recorder::restart`], reached through
//! [`crate::Navigator::mark_discontinuity`]) and each piece is smoothed on its own: its
//! backward pass starts afresh at its last snapshot, so no correction leaks across the jump
//! (before the split, an outage after a reset was smoothed to hundreds of metres where the
//! forward pass had tens).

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
    /// Transition from the previous snapshot to this one (unused at a piece start).
    phi: SMatrix<f64, N, N>,
    /// The first snapshot of a piece: the state was set here, not propagated from the
    /// snapshot before.
    pub starts_piece: bool,
}

impl<const N: usize> Snapshot<N> {
    fn is_finite(&self) -> bool {
        self.p_plus.iter().all(|x| x.is_finite())
            && self.p_minus.iter().all(|x| x.is_finite())
            && self.dx.iter().all(|x| x.is_finite())
            && self.phi.iter().all(|x| x.is_finite())
    }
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
    /// The next snapshot closed starts a piece.
    new_piece: bool,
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
            new_piece: true,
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
            starts_piece: self.new_piece,
        });
        self.new_piece = false;
        self.phi = SMatrix::identity();
        self.dx = SVector::zeros();
        self.pending = false;
        self.next_t = ((f.t_s / self.grid_s).floor() + 1.0) * self.grid_s;
    }

    /// The state of `f` was just set, not propagated: end the current piece at its last
    /// stored snapshot and start a new one at `f`'s epoch. What was accumulated since that
    /// snapshot (at most one grid step of prediction) is dropped: the old piece's rows after
    /// it keep their forward values. Trailing snapshots that are not finite (a divergence
    /// caught one step late) are dropped too.
    pub(crate) fn restart(&mut self, f: &Eskf<N>) {
        while self.snapshots.last().is_some_and(|s| !s.is_finite()) {
            self.snapshots.pop();
        }
        self.phi = SMatrix::identity();
        self.dx = SVector::zeros();
        self.p_minus = None;
        self.pending = false;
        self.new_piece = true;
        self.close(f);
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
    /// The first epoch of a piece: rows before it are not interpolated towards it.
    pub starts_piece: bool,
}

/// The backward pass, piece by piece: at the last snapshot of each piece it starts afresh
/// (zero correction, the forward covariance).
pub fn rts<const N: usize>(snaps: &[Snapshot<N>]) -> Vec<Smoothed<N>> {
    let Some(last) = snaps.last() else {
        return Vec::new();
    };
    let mut out = vec![
        Smoothed {
            t_s: 0.0,
            dx: SVector::zeros(),
            p_diag: SVector::zeros(),
            starts_piece: false,
        };
        snaps.len()
    ];
    let mut d = SVector::<f64, N>::zeros();
    let mut ps = last.p_plus;
    out[snaps.len() - 1] = Smoothed {
        t_s: last.t_s,
        dx: d,
        p_diag: ps.diagonal(),
        starts_piece: last.starts_piece,
    };
    for k in (0..snaps.len() - 1).rev() {
        let (a, b) = (&snaps[k], &snaps[k + 1]);
        if b.starts_piece {
            // `a` ends the piece before: nothing later informs it.
            d = SVector::zeros();
            ps = a.p_plus;
        } else {
            // C = P_k+ Phi^T (P_{k+1}-)^-1 = ((P_{k+1}-)^-1 Phi P_k+)^T.
            // States the run does not estimate (a calibration left off) have zero rows and
            // columns: a unit diagonal there makes the matrix invertible without touching
            // the rest, and their rows of C come out zero, as they must.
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
        }
        out[k] = Smoothed {
            t_s: a.t_s,
            dx: d,
            p_diag: ps.diagonal(),
            starts_piece: a.starts_piece,
        };
    }
    out
}

/// Apply the smoothed corrections to forward rows (sorted by time, one segment). A row at
/// the epoch of a piece start belongs to the new piece (it is emitted after the state was
/// set).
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
        // Between the end of one piece and the start of the next the row holds the earlier
        // piece's nominal: it takes that piece's last correction, not a blend with the next.
        let (dx, pd) = if k + 1 < sm.len() && r.t_s >= sm[k].t_s && !sm[k + 1].starts_piece {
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
            // Before the first snapshot, after the last, or at the end of a piece.
            (sm[k].dx, sm[k].p_diag)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn nav() -> NavState {
        NavState {
            lat_rad: 0.5,
            lon_rad: 0.0,
            height_m: 0.0,
            v_n: Vector3::zeros(),
            q_nb: nalgebra::UnitQuaternion::identity(),
        }
    }

    /// A 15-state recording of `n` snapshots 1 s apart from `t0`, with coupled covariances,
    /// a transition with cross terms and a correction at every epoch.
    fn piece(t0: f64, n: usize, seed: usize) -> Vec<Snapshot<15>> {
        (0..n)
            .map(|k| {
                let v = |r: usize, c: usize| ((r * 7 + c * 3 + k * 5 + seed) % 11) as f64 * 0.01;
                let a = SMatrix::<f64, 15, 15>::from_fn(v);
                let p_plus = a * a.transpose() + SMatrix::identity() * 0.1;
                Snapshot {
                    t_s: t0 + k as f64,
                    nav: nav(),
                    p_minus: p_plus * 1.5,
                    p_plus,
                    dx: SVector::from_fn(|i, _| ((i + k + seed) % 5) as f64 * 0.1 - 0.2),
                    phi: SMatrix::identity() + SMatrix::from_fn(|r, c| v(c, r) * 0.1),
                    starts_piece: k == 0,
                }
            })
            .collect()
    }

    /// Each piece is smoothed as if it were the whole recording: nothing of the later piece
    /// reaches the earlier one, and the earlier piece ends at zero correction.
    #[test]
    fn pieces_are_smoothed_on_their_own() {
        let (a, b) = (piece(0.0, 6, 1), piece(5.0, 4, 2));
        let both: Vec<_> = a.iter().chain(b.iter()).cloned().collect();
        let (sa, sb, s) = (rts(&a), rts(&b), rts(&both));
        assert_eq!(s.len(), a.len() + b.len());
        for (x, y) in sa.iter().chain(sb.iter()).zip(s.iter()) {
            assert_eq!(x.t_s, y.t_s);
            assert_eq!(x.dx, y.dx);
            assert_eq!(x.p_diag, y.p_diag);
        }
        assert_eq!(s[a.len() - 1].dx, SVector::<f64, 15>::zeros());
        assert!(s[0].dx.norm() > 0.0, "the earlier piece is still smoothed");
        // Without the split the later piece's corrections would reach the earlier one.
        let mut joined = both.clone();
        joined[a.len()].starts_piece = false;
        assert_ne!(rts(&joined)[a.len() - 1].dx, SVector::<f64, 15>::zeros());
    }

    /// Rows between the end of one piece and the start of the next take the earlier piece's
    /// last correction; a row at the piece start takes the new piece's.
    #[test]
    fn rows_are_not_interpolated_across_a_piece_start() {
        let at = |t_s: f64, x: f64, starts_piece: bool| Smoothed::<15> {
            t_s,
            dx: SVector::from_fn(|i, _| if i == POS.start { x } else { 0.0 }),
            p_diag: SVector::repeat(1.0),
            starts_piece,
        };
        let sm = [
            at(0.0, 2.0, true),
            at(1.0, 0.0, false),
            at(3.0, 10.0, true),
            at(4.0, 0.0, false),
        ];
        let row = |t_s: f64| SolutionRow {
            t_s,
            nav: nav(),
            accel_bias: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            gyro_scale: Vector3::zeros(),
            accel_scale: Vector3::zeros(),
            pos_std_m: Vector3::zeros(),
            vel_std_mps: Vector3::zeros(),
            att_std_rad: Vector3::zeros(),
            accel_bias_std: Vector3::zeros(),
            gyro_bias_std: Vector3::zeros(),
            rate_b_radps: Vector3::zeros(),
            cal: Default::default(),
            cal_std: Default::default(),
            gnss_pos_test_ratio: f64::NAN,
            gnss_vel_test_ratio: f64::NAN,
            status: crate::navigator::Status::Nominal,
        };
        let mut rows: Vec<_> = [0.5, 2.0, 3.0, 3.5].into_iter().map(row).collect();
        smooth_rows(&mut rows, &sm);
        // North correction in metres, from the latitude shift.
        let (rm, _) = navfuse_core::wgs84::radii(0.5);
        let north: Vec<f64> = rows
            .iter()
            .map(|r| ((0.5 - r.nav.lat_rad) * rm * 1e3).round() / 1e3)
            .collect();
        assert_eq!(north, vec![1.0, 0.0, 10.0, 5.0]);
    }
}
