//! Error-state dynamics of the phi-angle model in NED (Shin 2005; Groves 2013 ch. 14) and its
//! block-sparse discrete propagation.
//!
//! The transition `Phi = I + F dt` is identity plus a handful of 3x3 blocks, so `Phi P Phi^T`
//! is computed as two block-sparse left multiplications (`Phi (Phi P)^T`, valid since P is
//! symmetric) instead of dense N x N products.

use crate::layout::{has_scale, ATT, BA, BG, POS, SA, SG, VEL};
use nalgebra::{Matrix3, SMatrix, Vector3};
use navfuse_core::rotation::skew;
use navfuse_core::strapdown::Environment;
use navfuse_core::NavState;

/// The nonzero 3x3 blocks of `Phi = I + F dt` (identity included in the diagonal blocks).
#[derive(Clone, Copy, Debug)]
pub struct Transition {
    pub rr: Matrix3<f64>,
    pub rv: f64,
    pub vr: Matrix3<f64>,
    pub vv: Matrix3<f64>,
    pub vphi: Matrix3<f64>,
    pub vba: Matrix3<f64>,
    pub vsa: Matrix3<f64>,
    pub phir: Matrix3<f64>,
    pub phiv: Matrix3<f64>,
    pub phiphi: Matrix3<f64>,
    pub phibg: Matrix3<f64>,
    pub phisg: Matrix3<f64>,
    /// Diagonal factors of the bias and scale blocks: 1 - beta dt.
    pub d_bg: f64,
    pub d_ba: f64,
    pub d_sg: f64,
    pub d_sa: f64,
}

/// Continuous-time noise densities of the driven blocks (isotropic per block).
#[derive(Clone, Copy, Debug)]
pub struct NoiseDensity {
    pub vel: f64,
    pub att: f64,
    pub bg: f64,
    pub ba: f64,
    pub sg: f64,
    pub sa: f64,
}

/// Decay rates (1/s) of the bias and scale-factor blocks.
#[derive(Clone, Copy, Debug)]
pub struct Decay {
    pub bg: f64,
    pub ba: f64,
    pub sg: f64,
    pub sa: f64,
}

impl Transition {
    /// Build `Phi` at state `s` for specific force `f_b` and rate `omega_ib_b` over `dt`.
    pub fn new(
        s: &NavState,
        f_b: &Vector3<f64>,
        omega_ib_b: &Vector3<f64>,
        decay: &Decay,
        dt: f64,
    ) -> Self {
        let env = Environment::at(s.lat_rad, s.height_m, &s.v_n);
        let (lat, h) = (s.lat_rad, s.height_m);
        let (vn, ve, vd) = (s.v_n.x, s.v_n.y, s.v_n.z);
        let rmh = env.rm + h;
        let rnh = env.rn + h;
        let (sl, cl) = lat.sin_cos();
        let tl = sl / cl;
        let sec2 = 1.0 / (cl * cl);
        let we = navfuse_core::wgs84::OMEGA_IE;
        let g = env.g_n.z;
        let c_nb = s.c_nb();
        let f_n = c_nb * f_b;
        let omega_in_n = env.omega_ie_n + env.omega_en_n;
        let i3 = Matrix3::identity();

        let f_rr = Matrix3::new(
            -vd / rmh,
            0.0,
            vn / rmh, //
            ve * tl / rnh,
            -(vd + vn * tl) / rnh,
            ve / rnh, //
            0.0,
            0.0,
            0.0,
        );
        let f_vr = Matrix3::new(
            -2.0 * ve * we * cl / rmh - ve * ve * sec2 / (rmh * rnh),
            0.0,
            vn * vd / (rmh * rmh) - ve * ve * tl / (rnh * rnh),
            2.0 * we * (vn * cl - vd * sl) / rmh + vn * ve * sec2 / (rmh * rnh),
            0.0,
            (ve * vd + vn * ve * tl) / (rnh * rnh),
            2.0 * we * ve * sl / rmh,
            0.0,
            -ve * ve / (rnh * rnh) - vn * vn / (rmh * rmh)
                + 2.0 * g / ((env.rm * env.rn).sqrt() + h),
        );
        let f_vv = Matrix3::new(
            vd / rmh,
            -2.0 * (we * sl + ve * tl / rnh),
            vn / rmh,
            2.0 * we * sl + ve * tl / rnh,
            (vd + vn * tl) / rnh,
            2.0 * we * cl + ve / rnh,
            -2.0 * vn / rmh,
            -2.0 * (we * cl + ve / rnh),
            0.0,
        );
        let f_phir = Matrix3::new(
            -we * sl / rmh,
            0.0,
            ve / (rnh * rnh),
            0.0,
            0.0,
            -vn / (rmh * rmh),
            -we * cl / rmh - ve * sec2 / (rmh * rnh),
            0.0,
            -ve * tl / (rnh * rnh),
        );
        let f_phiv = Matrix3::new(
            0.0,
            1.0 / rnh,
            0.0, //
            -1.0 / rmh,
            0.0,
            0.0, //
            0.0,
            -tl / rnh,
            0.0,
        );
        Transition {
            rr: i3 + f_rr * dt,
            rv: dt,
            vr: f_vr * dt,
            vv: i3 + f_vv * dt,
            vphi: skew(&f_n) * dt,
            vba: c_nb * dt,
            vsa: c_nb * Matrix3::from_diagonal(f_b) * dt,
            phir: f_phir * dt,
            phiv: f_phiv * dt,
            phiphi: i3 - skew(&omega_in_n) * dt,
            phibg: -c_nb * dt,
            phisg: -c_nb * Matrix3::from_diagonal(omega_ib_b) * dt,
            d_bg: 1.0 - decay.bg * dt,
            d_ba: 1.0 - decay.ba * dt,
            d_sg: 1.0 - decay.sg * dt,
            d_sa: 1.0 - decay.sa * dt,
        }
    }

    /// `out = Phi * x` exploiting the block structure.
    pub fn mul_left<const N: usize>(&self, x: &SMatrix<f64, N, N>, out: &mut SMatrix<f64, N, N>) {
        let row = |r: std::ops::Range<usize>| x.fixed_rows::<3>(r.start);
        let (xr, xv, xa, xbg, xba) = (row(POS), row(VEL), row(ATT), row(BG), row(BA));
        out.fixed_rows_mut::<3>(POS.start)
            .copy_from(&(self.rr * xr + xv * self.rv));
        let mut v = self.vr * xr + self.vv * xv + self.vphi * xa + self.vba * xba;
        let mut a = self.phir * xr + self.phiv * xv + self.phiphi * xa + self.phibg * xbg;
        if has_scale(N) {
            v += self.vsa * row(SA);
            a += self.phisg * row(SG);
        }
        out.fixed_rows_mut::<3>(VEL.start).copy_from(&v);
        out.fixed_rows_mut::<3>(ATT.start).copy_from(&a);
        out.fixed_rows_mut::<3>(BG.start)
            .copy_from(&(xbg * self.d_bg));
        out.fixed_rows_mut::<3>(BA.start)
            .copy_from(&(xba * self.d_ba));
        if has_scale(N) {
            out.fixed_rows_mut::<3>(SG.start)
                .copy_from(&(row(SG) * self.d_sg));
            out.fixed_rows_mut::<3>(SA.start)
                .copy_from(&(row(SA) * self.d_sa));
        }
    }

    /// Dense `Phi`, for tests and diagnostics.
    pub fn dense<const N: usize>(&self) -> SMatrix<f64, N, N> {
        let mut out = SMatrix::<f64, N, N>::zeros();
        self.mul_left(&SMatrix::<f64, N, N>::identity(), &mut out);
        out
    }

    /// `P <- Phi P Phi^T + Qd`, symmetrised. `scratch` avoids a stack temporary per call.
    pub fn propagate<const N: usize>(
        &self,
        p: &mut SMatrix<f64, N, N>,
        scratch: &mut SMatrix<f64, N, N>,
        q: &NoiseDensity,
        dt: f64,
    ) {
        self.mul_left(p, scratch); // Phi P
        scratch.transpose_mut(); // P Phi^T
        self.mul_left(scratch, p); // Phi P Phi^T
        self.add_process_noise(p, q, dt);
        // Symmetrise: average the two triangles.
        for c in 0..N {
            for r in 0..c {
                let m = 0.5 * (p[(r, c)] + p[(c, r)]);
                p[(r, c)] = m;
                p[(c, r)] = m;
            }
        }
    }

    /// Adds `Qd = (Q + (E Q + Q E^T) / 2) dt`, with `E = Phi - I` and `Q = G Qc G^T`
    /// block-diagonal. This is the trapezoidal integral of `Phi(t) Q Phi(t)^T` over the step,
    /// correct to second order in dt.
    fn add_process_noise<const N: usize>(
        &self,
        p: &mut SMatrix<f64, N, N>,
        q: &NoiseDensity,
        dt: f64,
    ) {
        let i3 = Matrix3::identity();
        let half = 0.5 * dt;
        let mut add =
            |ri: &std::ops::Range<usize>, ci: &std::ops::Range<usize>, m: Matrix3<f64>| {
                let mut blk = p.fixed_view_mut::<3, 3>(ri.start, ci.start);
                blk += m;
                if ri != ci {
                    let mut blk_t = p.fixed_view_mut::<3, 3>(ci.start, ri.start);
                    blk_t += m.transpose();
                }
            };
        // Diagonal blocks: Q dt + (E_ii Q_i + Q_i E_ii^T) dt / 2.
        let sym = |m: Matrix3<f64>| m + m.transpose();
        add(
            &VEL,
            &VEL,
            i3 * (q.vel * dt) + sym(self.vv - i3) * (q.vel * half),
        );
        add(
            &ATT,
            &ATT,
            i3 * (q.att * dt) + sym(self.phiphi - i3) * (q.att * half),
        );
        add(
            &BG,
            &BG,
            i3 * (q.bg * (dt + 2.0 * (self.d_bg - 1.0) * half)),
        );
        add(
            &BA,
            &BA,
            i3 * (q.ba * (dt + 2.0 * (self.d_ba - 1.0) * half)),
        );
        // Position has no direct noise; keep the second-order term of Phi Q Phi^T so that the
        // position/velocity block of Qd stays positive definite.
        add(&POS, &POS, i3 * (self.rv * self.rv * q.vel * half));
        // Off-diagonal blocks (i, j): (E_ij Q_j + Q_i E_ji^T) dt / 2.
        add(&POS, &VEL, i3 * (self.rv * q.vel * half));
        add(
            &VEL,
            &ATT,
            self.vphi * (q.att * half) + self.phiv.transpose() * (q.vel * half),
        );
        add(&VEL, &BA, self.vba * (q.ba * half));
        add(&ATT, &BG, self.phibg * (q.bg * half));
        if has_scale(N) {
            add(
                &SG,
                &SG,
                i3 * (q.sg * (dt + 2.0 * (self.d_sg - 1.0) * half)),
            );
            add(
                &SA,
                &SA,
                i3 * (q.sa * (dt + 2.0 * (self.d_sa - 1.0) * half)),
            );
            add(&VEL, &SA, self.vsa * (q.sa * half));
            add(&ATT, &SG, self.phisg * (q.sg * half));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::rotation::quat_from_euler;

    fn sample_state() -> NavState {
        NavState {
            lat_rad: 0.53,
            lon_rad: 2.0,
            height_m: 120.0,
            v_n: Vector3::new(12.0, -7.0, 0.4),
            q_nb: quat_from_euler(0.1, -0.05, 2.5),
        }
    }

    fn check<const N: usize>() {
        let decay = Decay {
            bg: 1e-4,
            ba: 2e-4,
            sg: 1e-4,
            sa: 1e-4,
        };
        let t = Transition::new(
            &sample_state(),
            &Vector3::new(0.3, -0.2, -9.7),
            &Vector3::new(0.01, 0.02, -0.3),
            &decay,
            0.005,
        );
        let phi = t.dense::<N>();
        // A symmetric positive-definite P with full coupling.
        let a = SMatrix::<f64, N, N>::from_fn(|r, c| {
            ((r * 7 + c * 3) % 11) as f64 * 0.01 + if r == c { 1.0 } else { 0.0 }
        });
        let p0 = a * a.transpose();
        let mut p = p0;
        let mut scratch = SMatrix::<f64, N, N>::zeros();
        let q = NoiseDensity {
            vel: 0.0,
            att: 0.0,
            bg: 0.0,
            ba: 0.0,
            sg: 0.0,
            sa: 0.0,
        };
        t.propagate(&mut p, &mut scratch, &q, 0.005);
        let dense = phi * p0 * phi.transpose();
        assert!(
            (p - dense).norm() < 1e-12 * dense.norm(),
            "block-sparse != dense"
        );
    }

    #[test]
    fn block_sparse_matches_dense_15() {
        check::<15>();
    }

    #[test]
    fn block_sparse_matches_dense_21() {
        check::<21>();
    }

    #[test]
    fn process_noise_is_symmetric_and_positive() {
        let decay = Decay {
            bg: 1e-4,
            ba: 1e-4,
            sg: 1e-4,
            sa: 1e-4,
        };
        let t = Transition::new(
            &sample_state(),
            &Vector3::new(0.0, 0.0, -9.8),
            &Vector3::zeros(),
            &decay,
            0.01,
        );
        let mut p = SMatrix::<f64, 21, 21>::zeros();
        let mut s = p;
        let q = NoiseDensity {
            vel: 1e-4,
            att: 1e-8,
            bg: 1e-12,
            ba: 1e-8,
            sg: 1e-12,
            sa: 1e-12,
        };
        t.propagate(&mut p, &mut s, &q, 0.01);
        assert!((p - p.transpose()).norm() == 0.0);
        let eig = p.symmetric_eigenvalues();
        assert!(eig.iter().all(|&e| e > -1e-20), "{eig}");
    }
}
