//! Error-state dynamics of the phi-angle model in NED (Shin 2005; Groves 2013 ch. 14) and its
//! block-sparse discrete propagation.
//!
//! The transition `Phi = I + F dt` is identity plus a handful of 3x3 blocks, several of them
//! sparse themselves. [`Transition::propagate`] therefore never forms a dense product:
//! 1. `W = Phi P` is needed only in the nine rows of position, velocity and attitude (the
//!    bias and scale rows of `Phi` are scaled identities). Each such row is a short sum of
//!    scaled rows of `P`, and since `P` is symmetric its rows are its columns, contiguous in
//!    memory: every term is one vectorised multiply-add over `N` numbers. Only the entries of
//!    the blocks that the model can make nonzero take part (`f_rr` has 5 of 9, `f_vr` 6,
//!    `f_phir` 5, `f_phiv` 3, the skew blocks 6).
//! 2. `Phi P Phi^T = W Phi^T`: column `i` of the result is `sum_k W[i][k] Phi[:, k]`, formed
//!    for the lower triangle only, three columns at a time, one 4-lane chunk per 3-row block
//!    of `Phi[:, k]` and only for the blocks where that column can be nonzero; the rows from
//!    the gyro bias down are the bias rows of `W`, scaled.
//! 3. The bias/scale block is `d_i d_j P_ij`; `Qd` is added to the lower triangle, which is
//!    then mirrored, so the result is exactly symmetric.
//!
//! On x86-64 with AVX2 and FMA the kernel of [`avx2`] runs instead, chosen by the instruction
//! set token of [`crate::cpu`] (which alone asks the CPU): the same algorithm in explicit
//! 256-bit intrinsics with fused multiply-adds, arranged so that the new `P` leaves in whole
//! vector stores (no mirror pass; see there). Its results differ from the portable kernel's
//! by rounding, within 1e-12 per step (see the tests). Both kernels skip the entries that the
//! sparsity table ([`Pattern`]) marks zero.

use crate::cpu::{self, Isa, Job};
use crate::layout::{self, has_cal, has_scale, ATT, BA, BG, CAL_LEN, POS, SA, SG, VEL};
use nalgebra::{Matrix3, SMatrix, Vector3};
use navfuse_core::strapdown::Environment;
use navfuse_core::NavState;

/// The Gaussian mean radius `sqrt(rm rn)` is `b / a^2 rn^2` (both radii are powers of the same
/// `1 / w`): no square root per step.
const GAUSS_K: f64 = navfuse_core::wgs84::B / (navfuse_core::wgs84::A * navfuse_core::wgs84::A);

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
    /// Barometer-offset random walk (m^2/s), with the calibration block.
    pub baro: f64,
}

/// Decay rates (1/s) of the bias and scale-factor blocks.
#[derive(Clone, Copy, Debug)]
pub struct Decay {
    pub bg: f64,
    pub ba: f64,
    pub sg: f64,
    pub sa: f64,
}

/// Rows of the position, velocity and attitude blocks: the part of `P` that `Phi` mixes.
const NAV: usize = layout::ATT.end;

/// Working memory of [`Transition::propagate`], kept by its caller from one call to the next.
/// The kernels write every entry they read before reading it, so nothing is cleared per call
/// (clearing these tables took a few percent of each propagation).
#[derive(Clone, Debug)]
pub struct Scratch<const N: usize> {
    /// Rows POS, VEL, ATT of `Phi P`.
    w: [[f64; N]; NAV],
    /// AVX2 kernel: the navigation block of the result by columns (lower triangle, rows
    /// 9..12 spare), `Qd`'s navigation columns, and the rest of `Qd`'s diagonal.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    lo: [[f64; 12]; NAV],
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    qn: [[f64; N]; NAV],
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    qdiag: [f64; N],
}

impl<const N: usize> Default for Scratch<N> {
    fn default() -> Self {
        Scratch {
            w: [[0.0; N]; NAV],
            lo: [[0.0; 12]; NAV],
            qn: [[0.0; N]; NAV],
            qdiag: [0.0; N],
        }
    }
}

impl Transition {
    /// Build `Phi` at state `s` for specific force `f_b` and rate `omega_ib_b` over `dt`.
    #[inline]
    pub fn new(
        s: &NavState,
        f_b: &Vector3<f64>,
        omega_ib_b: &Vector3<f64>,
        decay: &Decay,
        dt: f64,
    ) -> Self {
        let (sl, cl) = s.lat_rad.sin_cos();
        let env = Environment::from_sin_cos(sl, cl, s.height_m, &s.v_n);
        Self::at(s, &env, &s.c_nb(), f_b, omega_ib_b, decay, dt, true)
    }

    /// [`Transition::new`] with the environment at `s` and its attitude matrix given (the
    /// filter computes both once per sample and shares them with the mechanisation).
    /// `scale`: whether the scale-factor blocks are wanted (21 states and more); without,
    /// `vsa` and `phisg` are left zero, which is what a filter without those states reads
    /// (it reads nothing there). Always inlined: the filter's AVX2 build of its prediction
    /// compiles it for that instruction set.
    ///
    /// Long on purpose (issue 19's exception for table-like code): it is the table of the
    /// nonzero entries of `I + F dt`, one 3x3 block after another, each entry a formula of
    /// Shin's error model; split up, the blocks would only be scattered over functions that
    /// each share all of the terms computed at the top.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn at(
        s: &NavState,
        env: &Environment,
        c_nb: &Matrix3<f64>,
        f_b: &Vector3<f64>,
        omega_ib_b: &Vector3<f64>,
        decay: &Decay,
        dt: f64,
        scale: bool,
    ) -> Self {
        let h = s.height_m;
        let (vn, ve, vd) = (s.v_n.x, s.v_n.y, s.v_n.z);
        // Reciprocals once; every block below multiplies.
        let (irm, irn) = (env.inv_rm_h, env.inv_rn_h);
        let (sl, cl) = (env.sin_lat, env.cos_lat);
        let sec = env.sec_lat;
        let tl = sl * sec;
        let sec2 = sec * sec;
        let (irm2, irn2, irmn) = (irm * irm, irn * irn, irm * irn);
        let we = navfuse_core::wgs84::OMEGA_IE;
        let g = env.g_n.z;
        let f_n = c_nb * f_b;
        let w = env.omega_ie_n + env.omega_en_n;
        // The blocks of `I + F dt` entry by entry: the entries of F (Shin 2005, with the
        // Gaussian radius in the gravity term) times dt, the structural zeros written as
        // zeros rather than multiplied out. The same products as forming F and scaling it.
        let rr = Matrix3::new(
            1.0 + (-vd * irm) * dt,
            0.0,
            (vn * irm) * dt,
            (ve * tl * irn) * dt,
            1.0 + (-(vd + vn * tl) * irn) * dt,
            (ve * irn) * dt,
            0.0,
            0.0,
            1.0,
        );
        let vr = Matrix3::new(
            (-2.0 * ve * we * cl * irm - ve * ve * sec2 * irmn) * dt,
            0.0,
            (vn * vd * irm2 - ve * ve * tl * irn2) * dt,
            (2.0 * we * (vn * cl - vd * sl) * irm + vn * ve * sec2 * irmn) * dt,
            0.0,
            ((ve * vd + vn * ve * tl) * irn2) * dt,
            (2.0 * we * ve * sl * irm) * dt,
            0.0,
            (-ve * ve * irn2 - vn * vn * irm2 + 2.0 * g / (GAUSS_K * env.rn * env.rn + h)) * dt,
        );
        let vv = Matrix3::new(
            1.0 + (vd * irm) * dt,
            (-2.0 * (we * sl + ve * tl * irn)) * dt,
            (vn * irm) * dt,
            (2.0 * we * sl + ve * tl * irn) * dt,
            1.0 + ((vd + vn * tl) * irn) * dt,
            (2.0 * we * cl + ve * irn) * dt,
            (-2.0 * vn * irm) * dt,
            (-2.0 * (we * cl + ve * irn)) * dt,
            1.0,
        );
        let phir = Matrix3::new(
            (-we * sl * irm) * dt,
            0.0,
            (ve * irn2) * dt,
            0.0,
            0.0,
            (-vn * irm2) * dt,
            (-we * cl * irm - ve * sec2 * irmn) * dt,
            0.0,
            (-ve * tl * irn2) * dt,
        );
        let phiv = Matrix3::new(
            0.0,
            irn * dt,
            0.0, //
            -irm * dt,
            0.0,
            0.0, //
            0.0,
            (-tl * irn) * dt,
            0.0,
        );
        let vphi = Matrix3::new(
            0.0,
            -f_n.z * dt,
            f_n.y * dt,
            f_n.z * dt,
            0.0,
            -f_n.x * dt,
            -f_n.y * dt,
            f_n.x * dt,
            0.0,
        );
        // I - [omega_in_n x] dt.
        let phiphi = Matrix3::new(
            1.0,
            w.z * dt,
            -(w.y * dt),
            -(w.z * dt),
            1.0,
            w.x * dt,
            w.y * dt,
            -(w.x * dt),
            1.0,
        );
        let c_nb_dt = c_nb * dt;
        // C dt diag(x), column by column.
        let scaled = |m: &Matrix3<f64>, x: &Vector3<f64>| {
            Matrix3::from_columns(&[m.column(0) * x.x, m.column(1) * x.y, m.column(2) * x.z])
        };
        let (vsa, phisg) = if scale {
            (scaled(&c_nb_dt, f_b), scaled(&-c_nb_dt, omega_ib_b))
        } else {
            (Matrix3::zeros(), Matrix3::zeros())
        };
        Transition {
            rr,
            rv: dt,
            vr,
            vv,
            vphi,
            vba: c_nb_dt,
            vsa,
            phir,
            phiv,
            phiphi,
            phibg: -c_nb_dt,
            phisg,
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
        if has_cal(N) {
            for i in N - CAL_LEN..N {
                out.set_row(i, &x.row(i));
            }
        }
    }

    /// Dense `Phi`, for tests and diagnostics.
    pub fn dense<const N: usize>(&self) -> SMatrix<f64, N, N> {
        let mut out = SMatrix::<f64, N, N>::zeros();
        self.mul_left(&SMatrix::<f64, N, N>::identity(), &mut out);
        out
    }

    /// `P <- Phi P Phi^T + Qd`, exactly symmetric, without allocation; `P` must be
    /// symmetric. `scratch` is working memory kept by the caller (see [`Scratch`]). In the
    /// build [`cpu::dispatch`] chooses.
    pub fn propagate<const N: usize>(
        &self,
        p: &mut SMatrix<f64, N, N>,
        scratch: &mut Scratch<N>,
        q: &NoiseDensity,
        dt: f64,
    ) {
        struct Propagate<'a, const N: usize> {
            t: &'a Transition,
            p: &'a mut SMatrix<f64, N, N>,
            scratch: &'a mut Scratch<N>,
            q: &'a NoiseDensity,
            dt: f64,
        }
        impl<const N: usize> Job for Propagate<'_, N> {
            type Output = ();
            #[inline(always)]
            fn run<I: Isa>(self, isa: I) {
                self.t
                    .propagate_on(isa, self.p, self.scratch, self.q, self.dt);
            }
        }
        cpu::dispatch(Propagate {
            t: self,
            p,
            scratch,
            q,
            dt,
        });
    }

    /// [`Transition::propagate`] with the kernel of instruction set `isa`: the AVX2+FMA
    /// kernel of [`avx2`] for that token (it fuses multiply-adds), the portable kernel of
    /// this module otherwise.
    #[inline(always)]
    pub fn propagate_on<I: Isa, const N: usize>(
        &self,
        isa: I,
        p: &mut SMatrix<f64, N, N>,
        scratch: &mut Scratch<N>,
        q: &NoiseDensity,
        dt: f64,
    ) {
        #[cfg(target_arch = "x86_64")]
        if let Some(avx2) = isa.avx2_fma() {
            avx2::propagate(avx2, self, &mut p.data.0, scratch, q, dt);
            return;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = isa;
        propagate_kernel::<N>(self, &mut p.data.0, &mut scratch.w, q, dt);
    }

    /// Adds `Qd = (Q + (E Q + Q E^T) / 2) dt` to the lower triangle of `p` (stored by
    /// columns, `p[col][row]`), with `E = Phi - I` and `Q = G Qc G^T` block-diagonal. This is
    /// the trapezoidal integral of `Phi(t) Q Phi(t)^T` over the step, correct to second order
    /// in dt. Diagonal blocks are added whole (their upper halves are mirrored over later).
    #[inline(always)]
    fn add_process_noise_lower<const N: usize>(
        &self,
        p: &mut [[f64; N]; N],
        q: &NoiseDensity,
        dt: f64,
    ) {
        self.process_noise_lower::<N>(q, dt, &mut |row, col, x| p[col][row] += x);
    }

    /// The entries of `Qd` (see [`Transition::add_process_noise_lower`]) on and below the
    /// diagonal, handed to `add(row, col, value)`; the diagonal blocks of position, velocity
    /// and attitude whole (both halves). Below the attitude block only diagonal entries.
    #[inline(always)]
    fn process_noise_lower<const N: usize>(
        &self,
        q: &NoiseDensity,
        dt: f64,
        add: &mut impl FnMut(usize, usize, f64),
    ) {
        let i3 = Matrix3::identity();
        let half = 0.5 * dt;
        let sym = |m: Matrix3<f64>| m + m.transpose();
        // Diagonal blocks: Q dt + (E_ii Q_i + Q_i E_ii^T) dt / 2. Position has no direct
        // noise; keep the second-order term of Phi Q Phi^T so that the position/velocity
        // block of Qd stays positive definite.
        add_diagonal(add, &POS, self.rv * self.rv * q.vel * half);
        add_block_lower(
            add,
            &VEL,
            &VEL,
            &(i3 * (q.vel * dt) + sym(self.vv - i3) * (q.vel * half)),
        );
        add_block_lower(
            add,
            &ATT,
            &ATT,
            &(i3 * (q.att * dt) + sym(self.phiphi - i3) * (q.att * half)),
        );
        add_diagonal(add, &BG, q.bg * (dt + 2.0 * (self.d_bg - 1.0) * half));
        add_diagonal(add, &BA, q.ba * (dt + 2.0 * (self.d_ba - 1.0) * half));
        // Off-diagonal blocks (i, j), i < j: (E_ij Q_j + Q_i E_ji^T) dt / 2.
        add_block_lower(add, &POS, &VEL, &(i3 * (self.rv * q.vel * half)));
        add_block_lower(
            add,
            &VEL,
            &ATT,
            &(self.vphi * (q.att * half) + self.phiv.transpose() * (q.vel * half)),
        );
        add_block_lower(add, &VEL, &BA, &(self.vba * (q.ba * half)));
        add_block_lower(add, &ATT, &BG, &(self.phibg * (q.bg * half)));
        if has_scale(N) {
            add_diagonal(add, &SG, q.sg * (dt + 2.0 * (self.d_sg - 1.0) * half));
            add_diagonal(add, &SA, q.sa * (dt + 2.0 * (self.d_sa - 1.0) * half));
            add_block_lower(add, &VEL, &SA, &(self.vsa * (q.sa * half)));
            add_block_lower(add, &ATT, &SG, &(self.phisg * (q.sg * half)));
        }
        if has_cal(N) {
            let b = layout::baro_offset(N);
            add(b, b, q.baro * dt);
        }
    }
}

impl Transition {
    /// Diagonal factor of each row of `Phi` from the gyro bias down (1 - beta dt; 1 for the
    /// calibration states, random constants), 1 for the rows above (unused).
    #[inline(always)]
    fn row_factors<const N: usize>(&self) -> [f64; N] {
        let mut d = [1.0; N];
        let cal0 = if has_cal(N) { N - CAL_LEN } else { N };
        // An index loop: in the AVX2 kernel the iterator adaptors were left as calls.
        #[allow(clippy::needless_range_loop)]
        for i in BG.start..cal0 {
            d[i] = if BA.contains(&i) {
                self.d_ba
            } else if SG.contains(&i) {
                self.d_sg
            } else if SA.contains(&i) {
                self.d_sa
            } else {
                self.d_bg
            };
        }
        d
    }
}

/// `add(i, i, x)` along the block `r`.
#[inline(always)]
fn add_diagonal(add: &mut impl FnMut(usize, usize, f64), r: &std::ops::Range<usize>, x: f64) {
    for i in r.clone() {
        add(i, i, x);
    }
}

/// Block `(ri, ci)` of a symmetric update is `m` and `(ci, ri)` is `m^T`: hand over whichever
/// of the two lies on or below the diagonal, as `add(row, col, value)`.
#[inline(always)]
fn add_block_lower(
    add: &mut impl FnMut(usize, usize, f64),
    ri: &std::ops::Range<usize>,
    ci: &std::ops::Range<usize>,
    m: &Matrix3<f64>,
) {
    for a in 0..3 {
        for b in 0..3 {
            if ri.start >= ci.start {
                add(ri.start + a, ci.start + b, m[(a, b)]);
            } else {
                add(ci.start + b, ri.start + a, m[(a, b)]);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2;

/// Four lanes of a row or column, handled as one value so that every operation below is
/// one vector instruction (the compiler maps `[f64; 4]` element-wise code onto AVX2).
#[derive(Clone, Copy)]
struct V4([f64; 4]);

impl V4 {
    const ZERO: V4 = V4([0.0; 4]);

    #[inline(always)]
    fn load(x: &[f64], at: usize) -> V4 {
        let x = &x[at..at + 4];
        V4([x[0], x[1], x[2], x[3]])
    }

    #[inline(always)]
    fn store(self, y: &mut [f64], at: usize) {
        y[at..at + 4].copy_from_slice(&self.0);
    }

    /// `self + a x`.
    #[inline(always)]
    fn mul_add(self, a: f64, x: V4) -> V4 {
        V4([
            a * x.0[0] + self.0[0],
            a * x.0[1] + self.0[1],
            a * x.0[2] + self.0[2],
            a * x.0[3] + self.0[3],
        ])
    }
}

/// Largest state count the kernel handles (seven chunks of four lanes: 28 states).
const MAX_CHUNKS: usize = 7;

/// Start of chunk `c` of a length-`n` row: multiples of four, the last one moved back so that
/// it ends at `n` (it overlaps its neighbour, which computes the shared lanes identically).
#[inline(always)]
const fn chunk_at(c: usize, n: usize) -> usize {
    if 4 * c + 4 <= n {
        4 * c
    } else {
        n - 4
    }
}

/// One row of `W = Phi P` being summed from scaled rows of `P`, vectorised along the row.
struct RowSum<const N: usize>([V4; MAX_CHUNKS]);

impl<const N: usize> RowSum<N> {
    #[inline(always)]
    fn new() -> Self {
        RowSum([V4::ZERO; MAX_CHUNKS])
    }

    /// `self += a x`.
    #[inline(always)]
    fn add(&mut self, a: f64, x: &[f64; N]) {
        for c in 0..N.div_ceil(4) {
            self.0[c] = self.0[c].mul_add(a, V4::load(x, chunk_at(c, N)));
        }
    }

    /// `self += sum_c blk[m][c] P[col0 + c]` over the pattern's nonzeros of row `m`.
    #[inline(always)]
    fn block_row(
        &mut self,
        p: &[[f64; N]; N],
        blk: &Matrix3<f64>,
        pat: &Pattern,
        m: usize,
        col0: usize,
    ) {
        for c in 0..3 {
            if pat[m][c] {
                self.add(blk[(m, c)], &p[col0 + c]);
            }
        }
    }

    #[inline(always)]
    fn store(&self, out: &mut [f64; N]) {
        for c in 0..N.div_ceil(4) {
            self.0[c].store(out, chunk_at(c, N));
        }
    }
}

/// Which entries of a 3x3 block of `Phi` the error model can make nonzero (row, column).
///
/// The sparsity of `Phi` is declared here once, for [`Transition::at`]'s blocks, and both
/// kernels take it from here: the portable kernel's rows of `Phi P` and the AVX2 kernel's
/// rows and columns (const-evaluated there, so that its code has no branch on it). A unit
/// test checks over random states that `Transition::at` is zero exactly where this says so.
type Pattern = [[bool; 3]; 3];
/// `vv`, `phiphi`, `vba`, `phibg`, `vsa`, `phisg`: every entry can be nonzero.
const DENSE: Pattern = [[true; 3]; 3];
/// `rr = I + f_rr dt`: `f_rr` has only north and east rows, and no (north, east) entry.
const RR: Pattern = [
    [true, false, true],
    [true, true, true],
    [false, false, true],
];
/// `vr = f_vr dt`: the longitude column is zero.
const VR: Pattern = [
    [true, false, true],
    [true, false, true],
    [true, false, true],
];
/// `vphi = [f_n x] dt`, skew-symmetric: no diagonal.
const SKEW: Pattern = [
    [false, true, true],
    [true, false, true],
    [true, true, false],
];
/// `phir = f_phir dt`: no longitude column, no east row beyond its height entry.
const PHIR: Pattern = [
    [true, false, true],
    [false, false, true],
    [true, false, true],
];
/// `phiv = f_phiv dt`: north and down from the east velocity, east from the north one.
const PHIV: Pattern = [
    [false, true, false],
    [true, false, false],
    [false, true, false],
];

/// Whether column `k` of a block of pattern `p` can be nonzero.
const fn column_used(p: &Pattern, k: usize) -> bool {
    p[0][k] || p[1][k] || p[2][k]
}

/// The columns of a block of pattern `p` that can be nonzero.
const fn columns_used(p: &Pattern) -> [bool; 3] {
    [column_used(p, 0), column_used(p, 1), column_used(p, 2)]
}

/// The columns of `Phi` in its position, velocity and attitude rows, one 4-lane chunk per
/// 3-row block (lanes 0..4 position, 4..8 velocity, 8..12 attitude, the fourth lane of each
/// zero). Zero where the model has no coupling: the columns of POS and VEL reach all three
/// blocks, of ATT the velocity and attitude rows, of BA and SA the velocity rows, of BG and
/// SG the attitude rows.
type PhiColumns<const N: usize> = [[V4; 3]; N];

/// Fill `phi` (all zero on entry) with the columns of `Phi` (see [`PhiColumns`]).
#[inline(always)]
fn phi_columns<const N: usize>(t: &Transition, phi: &mut PhiColumns<N>) {
    // Whole chunks at a time, so that the loads in stage 2 forward from these stores.
    let mut put = |col0: usize, blk: usize, m: &Matrix3<f64>| {
        for c in 0..3 {
            phi[col0 + c][blk] = V4([m[(0, c)], m[(1, c)], m[(2, c)], 0.0]);
        }
    };
    put(POS.start, 0, &t.rr);
    put(POS.start, 1, &t.vr);
    put(POS.start, 2, &t.phir);
    put(VEL.start, 0, &(Matrix3::identity() * t.rv));
    put(VEL.start, 1, &t.vv);
    put(VEL.start, 2, &t.phiv);
    put(ATT.start, 1, &t.vphi);
    put(ATT.start, 2, &t.phiphi);
    put(BG.start, 2, &t.phibg);
    put(BA.start, 1, &t.vba);
    if has_scale(N) {
        put(SG.start, 2, &t.phisg);
        put(SA.start, 1, &t.vsa);
    }
}

/// `acc[j] += w[j] x` for the three output columns of a block.
#[inline(always)]
fn mul_add3(acc: &mut [V4; 3], w: [f64; 3], x: &V4) {
    acc[0] = acc[0].mul_add(w[0], *x);
    acc[1] = acc[1].mul_add(w[1], *x);
    acc[2] = acc[2].mul_add(w[2], *x);
}

/// Stage 2 for the three columns `blk..blk + 3` of `Phi P Phi^T = W Phi^T` (`W` holds rows
/// of `Phi P`): column `c` is `sum_k W[c][k] Phi[:, k]`. Only the 3-row blocks from `FROM`
/// (0 position, 1 velocity, 2 attitude) down are formed (the lower triangle; what lies above
/// the diagonal inside them is mirrored over later). The rows from BG down are the bias rows
/// of `W`, scaled by their diagonal factors `d`.
#[inline(always)]
fn stage2_block<const N: usize, const FROM: usize>(
    p: &mut [[f64; N]; N],
    w: &[[f64; N]; NAV],
    phi: &PhiColumns<N>,
    d: &[f64; N],
    blk: usize,
) {
    let (w0, w1, w2) = (&w[blk], &w[blk + 1], &w[blk + 2]);
    let wk = |k: usize| [w0[k], w1[k], w2[k]];
    let x = |k: usize, b: usize| phi[k][b];
    // Rows of the position, velocity and attitude blocks of the three output columns.
    let (mut acc_r, mut acc_v, mut acc_a) = ([V4::ZERO; 3], [V4::ZERO; 3], [V4::ZERO; 3]);
    for c in 0..3 {
        let (r, v, a) = (POS.start + c, VEL.start + c, ATT.start + c);
        let (g, ba) = (BG.start + c, BA.start + c);
        if FROM == 0 {
            mul_add3(&mut acc_r, wk(r), &x(r, 0));
            mul_add3(&mut acc_r, wk(v), &x(v, 0));
        }
        if FROM <= 1 {
            mul_add3(&mut acc_v, wk(r), &x(r, 1));
            mul_add3(&mut acc_v, wk(v), &x(v, 1));
            mul_add3(&mut acc_v, wk(a), &x(a, 1));
            mul_add3(&mut acc_v, wk(ba), &x(ba, 1));
            if has_scale(N) {
                mul_add3(&mut acc_v, wk(SA.start + c), &x(SA.start + c, 1));
            }
        }
        mul_add3(&mut acc_a, wk(r), &x(r, 2));
        mul_add3(&mut acc_a, wk(v), &x(v, 2));
        mul_add3(&mut acc_a, wk(a), &x(a, 2));
        mul_add3(&mut acc_a, wk(g), &x(g, 2));
        if has_scale(N) {
            mul_add3(&mut acc_a, wk(SG.start + c), &x(SG.start + c, 2));
        }
    }
    for (j, rows) in [w0, w1, w2].into_iter().enumerate() {
        let col = &mut p[blk + j];
        // Rows 0..9 from the three block chunks (lanes 0..3 of each), re-packed so that the
        // stores do not overlap.
        let (r, v, a) = (acc_r[j].0, acc_v[j].0, acc_a[j].0);
        if FROM == 0 {
            V4([r[0], r[1], r[2], v[0]]).store(col, POS.start);
        }
        if FROM <= 1 {
            V4([v[1], v[2], a[0], a[1]]).store(col, VEL.start + 1);
            if FROM == 1 {
                col[VEL.start] = v[0];
            }
        } else {
            col[ATT.start] = a[0];
            col[ATT.start + 1] = a[1];
        }
        col[ATT.start + 2] = a[2];
        for i in BG.start..N {
            col[i] = rows[i] * d[i];
        }
    }
}

/// The propagation proper, on the column arrays of `P` (`p[col][row]`) and of the scratch.
#[inline(always)]
fn propagate_kernel<const N: usize>(
    t: &Transition,
    p: &mut [[f64; N]; N],
    w: &mut [[f64; N]; NAV],
    q: &NoiseDensity,
    dt: f64,
) {
    // The chunk layouts below rely on the blocks following each other in this order.
    const _: () = assert!(
        POS.start == 0
            && POS.end == VEL.start
            && VEL.end == ATT.start
            && ATT.end == BG.start
            && BG.end == BA.start
            && BA.end == SG.start
            && SG.end == SA.start
    );
    assert!((BA.end..=4 * MAX_CHUNKS).contains(&N));
    let scale = has_scale(N);
    let (r0, v0, a0, g0, b0) = (POS.start, VEL.start, ATT.start, BG.start, BA.start);

    // Stage 1: rows POS, VEL, ATT of W = Phi P into w[0..9] (P's columns are its rows).
    for m in 0..3 {
        let mut y = RowSum::<N>::new();
        y.block_row(p, &t.rr, &RR, m, r0);
        y.add(t.rv, &p[v0 + m]);
        y.store(&mut w[r0 + m]);
    }
    for m in 0..3 {
        let mut y = RowSum::<N>::new();
        y.block_row(p, &t.vr, &VR, m, r0);
        y.block_row(p, &t.vv, &DENSE, m, v0);
        y.block_row(p, &t.vphi, &SKEW, m, a0);
        y.block_row(p, &t.vba, &DENSE, m, b0);
        if scale {
            y.block_row(p, &t.vsa, &DENSE, m, SA.start);
        }
        y.store(&mut w[v0 + m]);
    }
    for m in 0..3 {
        let mut y = RowSum::<N>::new();
        y.block_row(p, &t.phir, &PHIR, m, r0);
        y.block_row(p, &t.phiv, &PHIV, m, v0);
        y.block_row(p, &t.phiphi, &DENSE, m, a0);
        y.block_row(p, &t.phibg, &DENSE, m, g0);
        if scale {
            y.block_row(p, &t.phisg, &DENSE, m, SG.start);
        }
        y.store(&mut w[a0 + m]);
    }

    let mut phi = [[V4::ZERO; 3]; N];
    phi_columns::<N>(t, &mut phi);
    let d = t.row_factors::<N>();

    // Stage 2: columns 0..9 of Phi P Phi^T, three at a time, lower triangle.
    stage2_block::<N, 0>(p, w, &phi, &d, r0);
    stage2_block::<N, 1>(p, w, &phi, &d, v0);
    stage2_block::<N, 2>(p, w, &phi, &d, a0);
    // Bias and scale block: d_i d_j P_ij (whole block, symmetric by construction).
    for c in g0..N {
        for i in g0..N {
            p[c][i] *= d[c] * d[i];
        }
    }

    t.add_process_noise_lower(p, q, dt);

    // Mirror the lower triangle onto the upper one.
    for c in 1..N {
        let (left, right) = p.split_at_mut(c);
        for (i, src) in left.iter().enumerate() {
            right[0][i] = src[c];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::rotation::quat_from_euler;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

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
        let mut scratch = Scratch::<N>::default();
        let q = NoiseDensity {
            vel: 0.0,
            att: 0.0,
            bg: 0.0,
            ba: 0.0,
            sg: 0.0,
            sa: 0.0,
            baro: 0.0,
        };
        t.propagate(&mut p, &mut scratch, &q, 0.005);
        let dense = phi * p0 * phi.transpose();
        assert!(
            (p - dense).norm() < 1e-12 * dense.norm(),
            "block-sparse != dense"
        );
        // The portable build of the kernel (no FMA) too, whatever this CPU has.
        let mut p2 = p0;
        t.propagate_on(cpu::Portable, &mut p2, &mut scratch, &q, 0.005);
        assert!(
            (p2 - dense).norm() < 1e-12 * dense.norm(),
            "portable kernel != dense"
        );
        // With process noise: the dense product plus Qd assembled block by block as the
        // model defines it (an independent, dense re-statement).
        let q = NoiseDensity {
            vel: 1e-4,
            att: 1e-8,
            bg: 1e-12,
            ba: 1e-8,
            sg: 1e-12,
            sa: 1e-12,
            baro: 1e-4,
        };
        let expect = dense + reference_qd::<N>(&t, &q, 0.005);
        let mut p3 = p0;
        t.propagate(&mut p3, &mut scratch, &q, 0.005);
        assert!(
            (p3 - expect).norm() < 1e-12 * expect.norm(),
            "with Qd: block-sparse != dense"
        );
        assert_eq!(p3, p3.transpose());
    }

    /// `Qd = (Q + (E Q + Q E^T) / 2) dt` written out densely: `E = Phi - I`, `Q` diagonal
    /// with the noise densities of the driven blocks, plus the second-order position term.
    fn reference_qd<const N: usize>(
        t: &Transition,
        q: &NoiseDensity,
        dt: f64,
    ) -> SMatrix<f64, N, N> {
        let e = t.dense::<N>() - SMatrix::<f64, N, N>::identity();
        let mut qc = SMatrix::<f64, N, N>::zeros();
        let mut set = |r: std::ops::Range<usize>, x: f64| {
            for i in r {
                qc[(i, i)] = x;
            }
        };
        set(VEL, q.vel);
        set(ATT, q.att);
        set(BG, q.bg);
        set(BA, q.ba);
        if has_scale(N) {
            set(SG, q.sg);
            set(SA, q.sa);
        }
        if has_cal(N) {
            let b = layout::baro_offset(N);
            set(b..b + 1, q.baro);
        }
        let mut qd = (qc + (e * qc + qc * e.transpose()) * 0.5) * dt;
        // Only the blocks the model keeps: drop the products it does not (E Q for blocks of
        // E outside the listed couplings are zero anyway), and add the position term.
        for i in POS {
            qd[(i, i)] += t.rv * t.rv * q.vel * 0.5 * dt;
        }
        qd
    }

    /// A random navigation state, specific force, rate and interval: anywhere on Earth short
    /// of the poles, moving in any direction, in any attitude.
    fn random_step(rng: &mut StdRng) -> (NavState, Vector3<f64>, Vector3<f64>, f64) {
        let mut u = |a: f64, b: f64| rng.gen_range(a..b);
        let s = NavState {
            lat_rad: u(-1.45, 1.45),
            lon_rad: u(-3.1, 3.1),
            height_m: u(-400.0, 9000.0),
            v_n: Vector3::new(u(-80.0, 80.0), u(-80.0, 80.0), u(-10.0, 10.0)),
            q_nb: quat_from_euler(u(-1.5, 1.5), u(-1.5, 1.5), u(-3.1, 3.1)),
        };
        let f_b = Vector3::new(u(-20.0, 20.0), u(-20.0, 20.0), u(-30.0, 10.0));
        let omega_ib_b = Vector3::new(u(-3.0, 3.0), u(-3.0, 3.0), u(-3.0, 3.0));
        (s, f_b, omega_ib_b, u(0.001, 0.05))
    }

    /// The sparsity table that both kernels skip by is the model's: over random states,
    /// `Transition::at` is exactly zero wherever the table says zero, and every entry the
    /// table keeps is nonzero in some draw (a table looser than the model would only cost
    /// speed, but would no longer describe it).
    #[test]
    fn the_sparsity_table_is_the_models() {
        let decay = Decay {
            bg: 1e-4,
            ba: 2e-4,
            sg: 3e-4,
            sa: 4e-4,
        };
        let mut rng = StdRng::seed_from_u64(19);
        let mut seen = [[[false; 3]; 3]; 11];
        for _ in 0..2000 {
            let (s, f_b, w_b, dt) = random_step(&mut rng);
            let t = Transition::new(&s, &f_b, &w_b, &decay, dt);
            let blocks: [(&str, &Matrix3<f64>, &Pattern); 11] = [
                ("rr", &t.rr, &RR),
                ("vr", &t.vr, &VR),
                ("vv", &t.vv, &DENSE),
                ("vphi", &t.vphi, &SKEW),
                ("vba", &t.vba, &DENSE),
                ("vsa", &t.vsa, &DENSE),
                ("phir", &t.phir, &PHIR),
                ("phiv", &t.phiv, &PHIV),
                ("phiphi", &t.phiphi, &DENSE),
                ("phibg", &t.phibg, &DENSE),
                ("phisg", &t.phisg, &DENSE),
            ];
            for (b, (name, m, pat)) in blocks.iter().enumerate() {
                for r in 0..3 {
                    for c in 0..3 {
                        let x = m[(r, c)];
                        assert!(
                            pat[r][c] || x == 0.0,
                            "{name}[({r}, {c})] = {x:e} where the table says zero"
                        );
                        seen[b][r][c] |= x != 0.0;
                    }
                }
            }
        }
        let pats = [
            RR, VR, DENSE, SKEW, DENSE, DENSE, PHIR, PHIV, DENSE, DENSE, DENSE,
        ];
        for (b, pat) in pats.iter().enumerate() {
            assert_eq!(&seen[b], pat, "block {b}: entries kept but never nonzero");
        }
    }

    /// The AVX2+FMA kernel and the portable one compute the same expression, one with fused
    /// multiply-adds: over a long random sequence of steps, each step from the same `P`
    /// differs by rounding only. Measured (seed 19; 15, 21 and 28 states): at most 8.3e-16 of
    /// the scale `sqrt(P_ii P_jj)` of each entry per step, and two runs side by side for
    /// 20,000 steps end 4e-14 apart; the bound asserted, and stated in the README, is 1e-12
    /// per step. Skipped where the CPU has no AVX2 and FMA.
    #[test]
    fn portable_and_avx2_kernels_agree_to_rounding() {
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(avx2) = cpu::Avx2Fma::cpu_has() {
                let (step, run) = compare_kernels::<15>(avx2);
                eprintln!("15 states: per step {step:.2e}, after 20000 steps {run:.2e}");
                let (step, run) = compare_kernels::<21>(avx2);
                eprintln!("21 states: per step {step:.2e}, after 20000 steps {run:.2e}");
                let (step, run) = compare_kernels::<28>(avx2);
                eprintln!("28 states: per step {step:.2e}, after 20000 steps {run:.2e}");
                return;
            }
        }
        eprintln!("no AVX2 and FMA here: nothing to compare");
    }

    /// Largest difference between the kernels over 20,000 random steps, each entry scaled by
    /// `sqrt(P_ii P_jj)`: from the same `P` each step (per step), and between two runs
    /// side by side (at the end). Asserts the per-step bound, 1e-12.
    #[cfg(target_arch = "x86_64")]
    fn compare_kernels<const N: usize>(avx2: cpu::Avx2Fma) -> (f64, f64) {
        let decay = Decay {
            bg: 1e-4,
            ba: 2e-4,
            sg: 3e-4,
            sa: 4e-4,
        };
        let q = NoiseDensity {
            vel: 1e-6,
            att: 1e-12,
            bg: 1e-16,
            ba: 1e-12,
            sg: 1e-14,
            sa: 1e-14,
            baro: 1e-4,
        };
        let mut p0 = SMatrix::<f64, N, N>::zeros();
        let init = |i: usize| match i {
            0..=2 => 1.0,
            3..=5 => 1e-2,
            6..=8 => 1e-4,
            9..=11 => 1e-10,
            12..=14 => 1e-6,
            _ => 1e-8,
        };
        for i in 0..N {
            p0[(i, i)] = init(i);
        }
        let scaled_diff = |a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, N>| {
            let mut worst = 0.0_f64;
            for r in 0..N {
                for c in 0..N {
                    let scale = (b[(r, r)] * b[(c, c)]).sqrt();
                    if scale > 0.0 {
                        worst = worst.max((a[(r, c)] - b[(r, c)]).abs() / scale);
                    }
                }
            }
            worst
        };
        let mut rng = StdRng::seed_from_u64(19);
        let (mut pa, mut pp) = (p0, p0);
        let (mut sa, mut sp) = (Scratch::<N>::default(), Scratch::<N>::default());
        let mut per_step = 0.0_f64;
        for _ in 0..20_000 {
            let (s, f_b, w_b, _) = random_step(&mut rng);
            let t = Transition::new(&s, &f_b, &w_b, &decay, 0.005);
            let mut from_same = pa;
            t.propagate_on(cpu::Portable, &mut from_same, &mut sp, &q, 0.005);
            t.propagate_on(avx2, &mut pa, &mut sa, &q, 0.005);
            per_step = per_step.max(scaled_diff(&pa, &from_same));
            t.propagate_on(cpu::Portable, &mut pp, &mut sp, &q, 0.005);
        }
        assert!(per_step < 1e-12, "{N} states: {per_step:e} per step");
        (per_step, scaled_diff(&pa, &pp))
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
    fn block_sparse_matches_dense_with_calibration() {
        check::<22>();
        check::<28>();
    }

    /// `Eskf::is_healthy` checks only the diagonal (and the calibration columns, which Phi
    /// does not couple): a non-finite entry anywhere else in `P` must reach the diagonal
    /// within a few steps of the propagation alone (updates spread it at once).
    #[test]
    fn a_nan_anywhere_reaches_the_diagonal_within_three_steps() {
        fn check<const N: usize>() {
            let decay = Decay {
                bg: 1e-4,
                ba: 1e-4,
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
            let q = NoiseDensity {
                vel: 1e-4,
                att: 1e-8,
                bg: 1e-12,
                ba: 1e-8,
                sg: 1e-12,
                sa: 1e-12,
                baro: 1e-4,
            };
            for r in 0..N {
                for c in 0..=r {
                    let mut p = SMatrix::<f64, N, N>::identity() * 1e-4;
                    p[(r, c)] = f64::NAN;
                    p[(c, r)] = f64::NAN;
                    let mut s = Scratch::<N>::default();
                    for _ in 0..3 {
                        t.propagate(&mut p, &mut s, &q, 0.005);
                    }
                    let in_cal = |i: usize| has_cal(N) && i >= N - CAL_LEN;
                    assert!(
                        p.diagonal().iter().any(|d| d.is_nan()) || in_cal(r) || in_cal(c),
                        "NaN at ({r}, {c}) stayed off the diagonal"
                    );
                }
            }
        }
        check::<15>();
        check::<21>();
        check::<28>();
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
        let mut s = Scratch::default();
        let q = NoiseDensity {
            vel: 1e-4,
            att: 1e-8,
            bg: 1e-12,
            ba: 1e-8,
            sg: 1e-12,
            sa: 1e-12,
            baro: 1e-4,
        };
        t.propagate(&mut p, &mut s, &q, 0.01);
        assert!((p - p.transpose()).norm() == 0.0);
        let eig = p.symmetric_eigenvalues();
        assert!(eig.iter().all(|&e| e > -1e-20), "{eig}");
    }
}
