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
//! 2. `Phi P Phi^T = W Phi^T`: column `i` of the result is `sum_k W[i][k] Phi[:, k]`, again a
//!    vectorised multiply-add per nonzero column of `Phi` over the twelve rows it can touch,
//!    for the lower triangle only; the remaining rows are the bias rows of `W`, scaled.
//! 3. The bias/scale block is `d_i d_j P_ij`; `Qd` is added to the lower triangle, which is
//!    then mirrored, so the result is exactly symmetric.
//!
//! On x86-64 with AVX2 and FMA (detected at run time) the same kernel is compiled a second
//! time with those features and fused multiply-adds.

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
        let (sl, cl) = s.lat_rad.sin_cos();
        let env = Environment::from_sin_cos(sl, cl, s.height_m, &s.v_n);
        Self::at(s, &env, &s.c_nb(), f_b, omega_ib_b, decay, dt)
    }

    /// [`Transition::new`] with the environment at `s` and its attitude matrix given (the
    /// filter computes both once per sample and shares them with the mechanisation).
    pub fn at(
        s: &NavState,
        env: &Environment,
        c_nb: &Matrix3<f64>,
        f_b: &Vector3<f64>,
        omega_ib_b: &Vector3<f64>,
        decay: &Decay,
        dt: f64,
    ) -> Self {
        let h = s.height_m;
        let (vn, ve, vd) = (s.v_n.x, s.v_n.y, s.v_n.z);
        // Reciprocals once; every block below multiplies.
        let irm = 1.0 / (env.rm + h);
        let irn = 1.0 / (env.rn + h);
        let (sl, cl) = (env.sin_lat, env.cos_lat);
        let sec = 1.0 / cl;
        let tl = sl * sec;
        let sec2 = sec * sec;
        let (irm2, irn2, irmn) = (irm * irm, irn * irn, irm * irn);
        let we = navfuse_core::wgs84::OMEGA_IE;
        let g = env.g_n.z;
        let f_n = c_nb * f_b;
        let omega_in_n = env.omega_ie_n + env.omega_en_n;
        let i3 = Matrix3::identity();

        let f_rr = Matrix3::new(
            -vd * irm,
            0.0,
            vn * irm, //
            ve * tl * irn,
            -(vd + vn * tl) * irn,
            ve * irn, //
            0.0,
            0.0,
            0.0,
        );
        let f_vr = Matrix3::new(
            -2.0 * ve * we * cl * irm - ve * ve * sec2 * irmn,
            0.0,
            vn * vd * irm2 - ve * ve * tl * irn2,
            2.0 * we * (vn * cl - vd * sl) * irm + vn * ve * sec2 * irmn,
            0.0,
            (ve * vd + vn * ve * tl) * irn2,
            2.0 * we * ve * sl * irm,
            0.0,
            -ve * ve * irn2 - vn * vn * irm2 + 2.0 * g / ((env.rm * env.rn).sqrt() + h),
        );
        let f_vv = Matrix3::new(
            vd * irm,
            -2.0 * (we * sl + ve * tl * irn),
            vn * irm,
            2.0 * we * sl + ve * tl * irn,
            (vd + vn * tl) * irn,
            2.0 * we * cl + ve * irn,
            -2.0 * vn * irm,
            -2.0 * (we * cl + ve * irn),
            0.0,
        );
        let f_phir = Matrix3::new(
            -we * sl * irm,
            0.0,
            ve * irn2,
            0.0,
            0.0,
            -vn * irm2,
            -we * cl * irm - ve * sec2 * irmn,
            0.0,
            -ve * tl * irn2,
        );
        let f_phiv = Matrix3::new(
            0.0,
            irn,
            0.0, //
            -irm,
            0.0,
            0.0, //
            0.0,
            -tl * irn,
            0.0,
        );
        let c_nb_dt = c_nb * dt;
        Transition {
            rr: i3 + f_rr * dt,
            rv: dt,
            vr: f_vr * dt,
            vv: i3 + f_vv * dt,
            vphi: skew(&f_n) * dt,
            vba: c_nb_dt,
            vsa: c_nb_dt * Matrix3::from_diagonal(f_b),
            phir: f_phir * dt,
            phiv: f_phiv * dt,
            phiphi: i3 - skew(&omega_in_n) * dt,
            phibg: -c_nb_dt,
            phisg: -c_nb_dt * Matrix3::from_diagonal(omega_ib_b),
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

    /// `P <- Phi P Phi^T + Qd`, exactly symmetric, without allocation. `scratch` holds the
    /// nine rows of `Phi P` (it avoids a stack temporary per call); `P` must be symmetric.
    pub fn propagate<const N: usize>(
        &self,
        p: &mut SMatrix<f64, N, N>,
        scratch: &mut SMatrix<f64, N, N>,
        q: &NoiseDensity,
        dt: f64,
    ) {
        #[cfg(target_arch = "x86_64")]
        if fma_available() {
            // SAFETY: the one precondition of calling a `#[target_feature]` function is that
            // the CPU has those features; `fma_available` has just checked AVX2 and FMA at
            // run time.
            #[allow(unsafe_code)]
            unsafe {
                propagate_avx2_fma(self, &mut p.data.0, &mut scratch.data.0, q, dt)
            };
            return;
        }
        propagate_kernel::<N, Unfused>(self, &mut p.data.0, &mut scratch.data.0, q, dt);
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
        let i3 = Matrix3::identity();
        let half = 0.5 * dt;
        // Block (ri, ci) of Qd is `m`; (ci, ri) is its transpose. Only the block on or below
        // the diagonal is written.
        let mut add =
            |ri: &std::ops::Range<usize>, ci: &std::ops::Range<usize>, m: Matrix3<f64>| {
                for a in 0..3 {
                    for b in 0..3 {
                        if ri.start >= ci.start {
                            p[ci.start + b][ri.start + a] += m[(a, b)];
                        } else {
                            p[ri.start + a][ci.start + b] += m[(a, b)];
                        }
                    }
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

/// Whether the AVX2+FMA build of the propagation kernel can run here (checked once; the
/// standard library caches the CPUID answer).
#[cfg(target_arch = "x86_64")]
#[inline]
fn fma_available() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn propagate_avx2_fma<const N: usize>(
    t: &Transition,
    p: &mut [[f64; N]; N],
    w: &mut [[f64; N]; N],
    q: &NoiseDensity,
    dt: f64,
) {
    propagate_kernel::<N, Fused>(t, p, w, q, dt);
}

/// `a * b + c`, fused into one rounding where the CPU has FMA, two operations elsewhere (the
/// portable `mul_add` would be a libm call there).
trait MulAdd {
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

struct Fused;
struct Unfused;

impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

impl MulAdd for Unfused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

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
    fn mul_add<M: MulAdd>(self, a: f64, x: V4) -> V4 {
        V4([
            M::mul_add(a, x.0[0], self.0[0]),
            M::mul_add(a, x.0[1], self.0[1]),
            M::mul_add(a, x.0[2], self.0[2]),
            M::mul_add(a, x.0[3], self.0[3]),
        ])
    }
}

/// Largest state count the kernel handles (six chunks of four lanes).
const MAX_CHUNKS: usize = 6;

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

/// One row of `W = Phi P`: `sum_t a_t P[k_t]` over up to 16 terms, vectorised along the row.
struct Terms {
    a: [f64; 16],
    k: [usize; 16],
    n: usize,
}

impl Terms {
    #[inline(always)]
    fn new() -> Self {
        Terms {
            a: [0.0; 16],
            k: [0; 16],
            n: 0,
        }
    }

    /// Add row `m` of block `blk` (columns `col0..col0 + 3`) over the pattern's nonzeros.
    #[inline(always)]
    fn block_row(&mut self, blk: &Matrix3<f64>, pat: &Pattern, m: usize, col0: usize) {
        for c in 0..3 {
            if pat[m][c] {
                self.push(blk[(m, c)], col0 + c);
            }
        }
    }

    #[inline(always)]
    fn push(&mut self, a: f64, k: usize) {
        self.a[self.n] = a;
        self.k[self.n] = k;
        self.n += 1;
    }

    /// `out = sum_t a_t p[k_t]`.
    #[inline(always)]
    fn eval<const N: usize, M: MulAdd>(&self, p: &[[f64; N]; N], out: &mut [f64; N]) {
        let chunks = N.div_ceil(4);
        let mut acc = [V4::ZERO; MAX_CHUNKS];
        for t in 0..self.n {
            let (a, col) = (self.a[t], &p[self.k[t]]);
            for (c, acc) in acc.iter_mut().enumerate().take(chunks) {
                *acc = acc.mul_add::<M>(a, V4::load(col, chunk_at(c, N)));
            }
        }
        for (c, acc) in acc.iter().enumerate().take(chunks) {
            acc.store(out, chunk_at(c, N));
        }
    }
}

/// Rows touched by the nonzero columns of `Phi` in the position, velocity, attitude and
/// gyro-bias rows: the output lanes of stage 2 (three chunks).
const LANES: usize = BG.end;

/// Which entries of a 3x3 block of `Phi` the error model can make nonzero (row, column).
type Pattern = [[bool; 3]; 3];
const DENSE: Pattern = [[true; 3]; 3];
/// `I + f_rr dt`: `f_rr` has only north and east rows, and no (north, east) entry.
const RR: Pattern = [
    [true, false, true],
    [true, true, true],
    [false, false, true],
];
/// `f_vr`: the longitude column is zero.
const VR: Pattern = [
    [true, false, true],
    [true, false, true],
    [true, false, true],
];
/// Skew-symmetric blocks: no diagonal.
const SKEW: Pattern = [
    [false, true, true],
    [true, false, true],
    [true, true, false],
];
const PHIR: Pattern = [
    [true, false, true],
    [false, false, true],
    [true, false, true],
];
const PHIV: Pattern = [
    [false, true, false],
    [true, false, false],
    [false, true, false],
];

/// `acc[j] += w[j][k] phi_col[k]` in lane chunks `c0..c1`, for the three output columns of
/// one block, over the columns `ks` of `Phi` (whose nonzeros lie in those chunks).
#[inline(always)]
fn accumulate<const N: usize, M: MulAdd>(
    acc: &mut [[V4; 3]; 3],
    w: &[[f64; N]],
    phi_col: &[[f64; LANES]; N],
    ks: std::ops::Range<usize>,
    c0: usize,
    c1: usize,
) {
    for k in ks {
        let col = &phi_col[k];
        for j in 0..3 {
            let a = w[j][k];
            for c in c0..c1 {
                acc[j][c] = acc[j][c].mul_add::<M>(a, V4::load(col, 4 * c));
            }
        }
    }
}

/// The propagation proper, on the column arrays of `P` (`p[col][row]`) and of the scratch.
#[inline(always)]
fn propagate_kernel<const N: usize, M: MulAdd>(
    t: &Transition,
    p: &mut [[f64; N]; N],
    w: &mut [[f64; N]; N],
    q: &NoiseDensity,
    dt: f64,
) {
    assert!((LANES..=4 * MAX_CHUNKS).contains(&N));
    let scale = has_scale(N);
    let (r0, v0, a0, g0, b0) = (POS.start, VEL.start, ATT.start, BG.start, BA.start);

    // Stage 1: rows POS, VEL, ATT of W = Phi P into w[0..9] (P's columns are its rows).
    for m in 0..3 {
        let mut terms = Terms::new();
        terms.block_row(&t.rr, &RR, m, r0);
        terms.push(t.rv, v0 + m);
        terms.eval::<N, M>(p, &mut w[r0 + m]);
    }
    for m in 0..3 {
        let mut terms = Terms::new();
        terms.block_row(&t.vr, &VR, m, r0);
        terms.block_row(&t.vv, &DENSE, m, v0);
        terms.block_row(&t.vphi, &SKEW, m, a0);
        terms.block_row(&t.vba, &DENSE, m, b0);
        if scale {
            terms.block_row(&t.vsa, &DENSE, m, SA.start);
        }
        terms.eval::<N, M>(p, &mut w[v0 + m]);
    }
    for m in 0..3 {
        let mut terms = Terms::new();
        terms.block_row(&t.phir, &PHIR, m, r0);
        terms.block_row(&t.phiv, &PHIV, m, v0);
        terms.block_row(&t.phiphi, &DENSE, m, a0);
        terms.block_row(&t.phibg, &DENSE, m, g0);
        if scale {
            terms.block_row(&t.phisg, &DENSE, m, SG.start);
        }
        terms.eval::<N, M>(p, &mut w[a0 + m]);
    }

    // The columns of Phi restricted to its first LANES rows (zero elsewhere).
    let mut phi_col = [[0.0; LANES]; N];
    for c in 0..3 {
        for m in 0..3 {
            phi_col[r0 + c][r0 + m] = t.rr[(m, c)];
            phi_col[r0 + c][v0 + m] = t.vr[(m, c)];
            phi_col[r0 + c][a0 + m] = t.phir[(m, c)];
            phi_col[v0 + c][v0 + m] = t.vv[(m, c)];
            phi_col[v0 + c][a0 + m] = t.phiv[(m, c)];
            phi_col[a0 + c][v0 + m] = t.vphi[(m, c)];
            phi_col[a0 + c][a0 + m] = t.phiphi[(m, c)];
            phi_col[g0 + c][a0 + m] = t.phibg[(m, c)];
            phi_col[b0 + c][v0 + m] = t.vba[(m, c)];
            if scale {
                phi_col[SG.start + c][a0 + m] = t.phisg[(m, c)];
                phi_col[SA.start + c][v0 + m] = t.vsa[(m, c)];
            }
        }
        phi_col[v0 + c][r0 + c] = t.rv;
        phi_col[g0 + c][g0 + c] = t.d_bg;
    }
    // Diagonal factor of the bias and scale rows.
    let mut d = [0.0; N];
    for (i, d) in d.iter_mut().enumerate().skip(g0) {
        *d = if BA.contains(&i) {
            t.d_ba
        } else if SG.contains(&i) {
            t.d_sg
        } else if SA.contains(&i) {
            t.d_sa
        } else {
            t.d_bg
        };
    }

    // Stage 2: columns 0..9 of Phi P Phi^T = W Phi^T, three at a time, on and below the
    // diagonal from lane chunk `lo` on (whole chunks; the upper lanes are mirrored over).
    // Columns of POS, VEL, ATT of Phi reach rows 0..9 (chunks 0..3); of BG rows 6..12
    // (chunks 1..3); of BA and SA rows 3..6 (chunks 0..2); of SG rows 6..9 (chunks 1..3).
    for (blk, lo) in [(r0, 0), (v0, 0), (a0, 1)] {
        let rows = &w[blk..blk + 3];
        let mut acc = [[V4::ZERO; 3]; 3];
        accumulate::<N, M>(&mut acc, rows, &phi_col, r0..a0 + 3, lo, 3);
        accumulate::<N, M>(&mut acc, rows, &phi_col, BG, lo.max(1), 3);
        accumulate::<N, M>(&mut acc, rows, &phi_col, BA, lo, 2);
        if scale {
            accumulate::<N, M>(&mut acc, rows, &phi_col, SG, lo.max(1), 3);
            accumulate::<N, M>(&mut acc, rows, &phi_col, SA, lo, 2);
        }
        for j in 0..3 {
            let col = &mut p[blk + j];
            for (c, acc) in acc[j].iter().enumerate().skip(lo) {
                acc.store(col, 4 * c);
            }
            for i in LANES..N {
                col[i] = rows[j][i] * d[i];
            }
        }
    }
    // Bias and scale block: d_i d_j P_ij (whole block, symmetric by construction).
    for c in g0..N {
        for i in g0..N {
            p[c][i] *= d[c] * d[i];
        }
    }

    t.add_process_noise_lower(p, q, dt);

    // Mirror the lower triangle onto the upper one.
    for c in 1..N {
        for i in 0..c {
            p[c][i] = p[i][c];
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
