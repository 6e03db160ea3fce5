//! The propagation kernel for x86-64 with AVX2 and FMA, in explicit 256-bit intrinsics.
//!
//! Same algorithm as the portable kernel of the parent module, arranged for this instruction
//! set: the element-wise `[f64; 4]` code of the portable kernel compiled to about as many
//! scalar moves as vector operations, and its scalar stores (the mirror of the lower
//! triangle, the bias rows) were read back by the next step's vector loads, which cannot
//! forward from several smaller stores. Here
//! - the blocks of `Phi` are loaded straight from the transition with masked loads (lane 3
//!   zero), not copied into a table first;
//! - every column of the new `P` is assembled in registers and leaves in whole 4-lane stores:
//!   the part above the diagonal is taken from the lower triangle while assembling, so there
//!   is no mirror pass, and `Qd` is added on the way;
//! - each row of `Phi P` and each navigation column of the result is its own instantiation
//!   (const generics, or a macro with a literal index), so that its sparsity pattern, taken
//!   from the parent module's table, is a constant when compiling rather than a table tested
//!   at run time;
//! - tables written before they are read live in the caller's [`Scratch`], not cleared per
//!   call.
//!
//! Its cost is counted in executed instructions (valgrind's callgrind on the
//! `propagation_only_*` benches, the inclusive cost of `kernel` per call), which this host's
//! timing noise does not move: 1390 per call at 15 states, 2117 at 21, 2420 at 28; the
//! dispatch around it (`crate::cpu::run_avx2_fma`) adds 7.
//!
//! The result is exactly symmetric: each pair `(i, j)`, `(j, i)` is the same arithmetic on
//! the same operands. It differs from the portable kernel's by rounding only (this one fuses
//! multiply-adds): within 1e-12 per step (measured, under 1e-15), see the parent module's tests.
//!
//! The kernel is entered through [`propagate`], which takes the [`Avx2Fma`] token: the only
//! `unsafe` here that is not a memory access.

// Chunk loops index several arrays (accumulators, offsets) by the same chunk number.
#![allow(clippy::needless_range_loop)]

use super::{chunk_at, columns_used, NoiseDensity, Scratch, Transition, MAX_CHUNKS, NAV};
use super::{DENSE, PHIR, PHIV, RR, SKEW, VR};
use crate::cpu::Avx2Fma;
use crate::layout::{has_scale, ATT, BA, BG, POS, SA, SG, VEL};
use nalgebra::Matrix3;
use std::arch::x86_64::*;
use std::sync::atomic::{compiler_fence, Ordering};

type V = __m256d;

/// Four entries of `x` from `at`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn load<const N: usize>(x: &[f64; N], at: usize) -> V {
    let s = &x[at..at + 4];
    // SAFETY: `s` is four initialised, contiguous f64 (bounds checked by the slice).
    unsafe { _mm256_loadu_pd(s.as_ptr()) }
}

/// Four entries of `x` from `at`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn store<const N: usize>(x: &mut [f64; N], at: usize, v: V) {
    let s = &mut x[at..at + 4];
    // SAFETY: as in `load`, for writing.
    unsafe { _mm256_storeu_pd(s.as_mut_ptr(), v) }
}

/// The three columns of a 3x3 block, lanes 0..3 = rows, lane 3 zero.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn columns(m: &Matrix3<f64>) -> [V; 3] {
    let s = m.as_slice();
    let mask = _mm256_setr_epi64x(-1, -1, -1, 0);
    // SAFETY: each masked load reads the three entries of one column of `m` (column-major,
    // contiguous); the masked-off fourth lane is not accessed.
    let col = |c: usize| unsafe { _mm256_maskload_pd(s[3 * c..3 * c + 3].as_ptr(), mask) };
    [col(0), col(1), col(2)]
}

/// `acc += a x`, chunk by chunk along a column of length `N`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn axpy<const N: usize>(acc: &mut [V; MAX_CHUNKS], a: f64, x: &[f64; N]) {
    let a = _mm256_set1_pd(a);
    for (c, acc) in acc.iter_mut().enumerate().take(N.div_ceil(4)) {
        *acc = _mm256_fmadd_pd(a, load(x, chunk_at(c, N)), *acc);
    }
}

/// `acc += sum_c blk[m][c] P[col0 + c]` over the columns `c` where `use_col[c]`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn block_row<const N: usize>(
    acc: &mut [V; MAX_CHUNKS],
    p: &[[f64; N]; N],
    blk: &Matrix3<f64>,
    use_col: [bool; 3],
    m: usize,
    col0: usize,
) {
    for (c, used) in use_col.into_iter().enumerate() {
        if used {
            axpy(acc, blk[(m, c)], &p[col0 + c]);
        }
    }
}

/// `P <- Phi P Phi^T + Qd` on the column arrays of `P` (`p[col][row]`), `P` symmetric on
/// entry, on a CPU that has AVX2 and FMA, as the token proves.
#[inline(always)]
pub(super) fn propagate<const N: usize>(
    _: Avx2Fma,
    t: &Transition,
    p: &mut [[f64; N]; N],
    sc: &mut Scratch<N>,
    q: &NoiseDensity,
    dt: f64,
) {
    // SAFETY: calling a `#[target_feature]` function requires that the CPU has those
    // features. An `Avx2Fma` exists only where `crate::cpu` has detected AVX2 and FMA.
    unsafe { kernel(t, p, sc, q, dt) }
}

/// [`propagate`] proper; `sc` holds the working tables (see [`Scratch`]).
///
/// Long on purpose (issue 19's exception for unrolled kernels): one instruction schedule.
/// Its stages hand each other values in registers and in scratch stores placed so that the
/// next loads forward from them (see the comments below), and its macro expansions (one per
/// column or chunk, with literal indices) make each sparsity pattern a compile-time constant.
/// Split into functions, the pieces would all have to be inlined back into it to keep that.
#[target_feature(enable = "avx2,fma")]
fn kernel<const N: usize>(
    t: &Transition,
    p: &mut [[f64; N]; N],
    sc: &mut Scratch<N>,
    q: &NoiseDensity,
    dt: f64,
) {
    // The chunk layout below: chunks 0 and 1 lie in the navigation rows, chunk 2 (rows
    // 8..12) straddles their end, the rest below it.
    const _: () = assert!(POS.start == 0 && VEL.start == 3 && NAV == 9 && BG.start == 9);
    assert!((BA.end..=4 * MAX_CHUNKS).contains(&N) && chunk_at(2, N) == 8);
    let nc = N.div_ceil(4);
    let scale = has_scale(N);
    let (r0, v0, a0, g0) = (POS.start, VEL.start, ATT.start, BG.start);

    // Diagonal factors of the bias, scale and calibration rows. Stored first, read as
    // chunks in stage 2, when these scalar stores have long retired.
    let d = t.row_factors::<N>();
    // Qd by columns: the navigation columns whole (their lower triangles are read), the rest
    // diagonal.
    // Each entry is handed over once, and the same entries every call: assigned into the
    // scratch, whose other entries stay zero from its creation (no clearing per call).
    let (qn, qdiag) = (&mut sc.qn, &mut sc.qdiag);
    t.process_noise_lower::<N>(q, dt, &mut |row, col, x| {
        if col < NAV {
            qn[col][row] = x;
        } else {
            qdiag[row] = x;
        }
    });
    let (qn, qdiag) = (&sc.qn, &sc.qdiag);
    let w = &mut sc.w;

    // Stage 1: rows POS, VEL, ATT of W = Phi P (P's columns are its rows), one function per
    // row so that each row's sparsity pattern is a constant.
    pos_row::<N, 0>(t, p, &mut w[r0]);
    pos_row::<N, 1>(t, p, &mut w[r0 + 1]);
    pos_row::<N, 2>(t, p, &mut w[r0 + 2]);
    vel_row::<N, 0>(t, p, &mut w[v0]);
    vel_row::<N, 1>(t, p, &mut w[v0 + 1]);
    vel_row::<N, 2>(t, p, &mut w[v0 + 2]);
    att_row::<N, 0>(t, p, &mut w[a0]);
    att_row::<N, 1>(t, p, &mut w[a0 + 1]);
    att_row::<N, 2>(t, p, &mut w[a0 + 2]);

    let z = _mm256_setzero_pd();
    // Stage 2: the navigation rows of Phi P Phi^T = W Phi^T, column c = sum_k W[c][k]
    // Phi[:, k], as three 3-row blocks (position, velocity, attitude; lane 3 unused), formed
    // only from the block that holds the diagonal down. Columns of Phi that the model keeps
    // zero (f_vr and f_phir in longitude, f_phiv in down) are skipped.
    let (rr, vr, phir) = (columns(&t.rr), columns(&t.vr), columns(&t.phir));
    let (vv, phiv) = (columns(&t.vv), columns(&t.phiv));
    let (vphi, phiphi) = (columns(&t.vphi), columns(&t.phiphi));
    let (phibg, vba) = (columns(&t.phibg), columns(&t.vba));
    let (phisg, vsa) = if scale {
        (columns(&t.phisg), columns(&t.vsa))
    } else {
        ([z; 3], [z; 3])
    };
    // As products with unit vectors: a blend into zero compiles to a register `vmovq`,
    // which valgrind (used to count this kernel's instructions) cannot decode.
    let rvb = _mm256_set1_pd(t.rv);
    let rv = [
        _mm256_mul_pd(rvb, _mm256_setr_pd(1.0, 0.0, 0.0, 0.0)),
        _mm256_mul_pd(rvb, _mm256_setr_pd(0.0, 1.0, 0.0, 0.0)),
        _mm256_mul_pd(rvb, _mm256_setr_pd(0.0, 0.0, 1.0, 0.0)),
    ];
    // lo[c][i]: row i of column c, Qd included, for the blocks at and below c's (rows 9..12
    // scratch). Its loads come after all nine columns are stored, so they forward even where
    // they span two of these overlapping stores.
    let cols = PhiColumns {
        rr,
        vr,
        phir,
        vv,
        phiv,
        vphi,
        phiphi,
        phibg,
        vba,
        phisg,
        vsa,
        rv,
    };
    let lo = &mut sc.lo;
    nav_column::<N, 0>(&cols, &w[0], &qn[0], &mut lo[0]);
    nav_column::<N, 1>(&cols, &w[1], &qn[1], &mut lo[1]);
    nav_column::<N, 2>(&cols, &w[2], &qn[2], &mut lo[2]);
    nav_column::<N, 3>(&cols, &w[3], &qn[3], &mut lo[3]);
    nav_column::<N, 4>(&cols, &w[4], &qn[4], &mut lo[4]);
    nav_column::<N, 5>(&cols, &w[5], &qn[5], &mut lo[5]);
    nav_column::<N, 6>(&cols, &w[6], &qn[6], &mut lo[6]);
    nav_column::<N, 7>(&cols, &w[7], &qn[7], &mut lo[7]);
    nav_column::<N, 8>(&cols, &w[8], &qn[8], &mut lo[8]);
    // Entry (i, c) of the navigation block, from its lower triangle.
    let nav = |i: usize, c: usize| if i >= c { lo[c][i] } else { lo[i][c] };

    // Columns 0..9: navigation rows from the block above, the rows below from the bias rows
    // of W scaled (Phi P Phi^T there is d_i (Phi P)[c][i]) plus Qd. `below` is evaluated
    // again for the bias columns' navigation rows, their transposes: the same fused
    // multiply-add on the same operands, so the same numbers, and no table to clear.
    let below = |c: usize, ch: usize| {
        let o = chunk_at(ch, N);
        _mm256_fmadd_pd(load(&d, o), load(&w[c], o), load(&qn[c], o))
    };
    // One expansion per column (a literal `c`): which triangle each entry comes from is then
    // known at compile time, and the entries are loaded from fixed places.
    macro_rules! nav_columns {
        ($($c:literal)*) => {$({
            let c = $c;
            let out = &mut p[c];
            store(
                out,
                0,
                _mm256_setr_pd(nav(0, c), nav(1, c), nav(2, c), nav(3, c)),
            );
            store(
                out,
                4,
                _mm256_setr_pd(nav(4, c), nav(5, c), nav(6, c), nav(7, c)),
            );
            store(
                out,
                8,
                _mm256_blend_pd::<0b0001>(below(c, 2), _mm256_set1_pd(nav(8, c))),
            );
            for ch in 3..nc {
                store(out, chunk_at(ch, N), below(c, ch));
            }
        })*};
    }
    nav_columns!(0 1 2 3 4 5 6 7 8);
    // Columns from BG on, in the order the chunks hold them: the navigation rows are the
    // transposes of the entries just formed (4x4 register transposes of chunk `ch` of
    // columns 0..4 and 4..8; row 8 by the same fused multiply-add as its mirror), the rest
    // d_i d_j P_ij.
    let mut next = g0;
    // One expansion per lane `l` of a chunk starting at row `o` (literals, so that `t0[l]`
    // and `t1[l]` stay in registers and which chunks hold row j is known when compiling).
    macro_rules! bias_columns {
        ($o:ident, $t0:ident, $t1:ident; $($l:literal)*) => {$({
            let l = $l;
            let j = $o + l;
            // Row 8 is a navigation row; overlapping chunks hold some columns twice.
            if j >= next {
                next = j + 1;
                let old: [V; MAX_CHUNKS] = std::array::from_fn(|k| {
                    if k < nc {
                        load(&p[j], chunk_at(k, N))
                    } else {
                        z
                    }
                });
                let dj = d[j];
                let out = &mut p[j];
                store(out, 0, $t0[l]);
                store(out, 4, $t1[l]);
                let djv = _mm256_set1_pd(dj);
                // Qd's diagonal entry goes into every chunk that holds row j (chunks overlap
                // at the end), in registers: a scalar add after the vector store would wait
                // on a store that cannot forward to it.
                let qj = _mm256_set1_pd(qdiag[j]);
                let scaled = |k: usize| {
                    let o = chunk_at(k, N);
                    let x = _mm256_mul_pd(_mm256_mul_pd(djv, load(&d, o)), old[k]);
                    if (o..o + 4).contains(&j) {
                        let lane = _mm256_setr_epi64x(0, 1, 2, 3);
                        let hit = _mm256_castsi256_pd(_mm256_cmpeq_epi64(
                            lane,
                            _mm256_set1_epi64x(j as i64 - o as i64),
                        ));
                        _mm256_add_pd(x, _mm256_and_pd(hit, qj))
                    } else {
                        x
                    }
                };
                let row8 = dj.mul_add(w[8][j], qn[8][j]);
                store(
                    out,
                    8,
                    _mm256_blend_pd::<0b0001>(scaled(2), _mm256_set1_pd(row8)),
                );
                for k in 3..nc {
                    store(out, chunk_at(k, N), scaled(k));
                }
            }
        })*};
    }
    // One expansion per chunk from the one that holds row 9 (rows 8..12) down.
    macro_rules! bias_chunks {
        ($($ch:literal)*) => {$({
            let ch = $ch;
            if ch < nc {
                let o = chunk_at(ch, N);
                let t0 = transpose4([below(0, ch), below(1, ch), below(2, ch), below(3, ch)]);
                let t1 = transpose4([below(4, ch), below(5, ch), below(6, ch), below(7, ch)]);
                bias_columns!(o, t0, t1; 0 1 2 3);
            }
        })*};
    }
    const _: () = assert!(MAX_CHUNKS == 7);
    bias_chunks!(2 3 4 5 6);
    // The last expansion's update of `next` is not read.
    let _ = next;
}

/// Row `M` of the position block of `W = Phi P` (the patterns are the parent's table's rows,
/// constants here).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn pos_row<const N: usize, const M: usize>(t: &Transition, p: &[[f64; N]; N], out: &mut [f64; N]) {
    let mut y = [_mm256_setzero_pd(); MAX_CHUNKS];
    block_row(&mut y, p, &t.rr, const { RR[M] }, M, POS.start);
    axpy(&mut y, t.rv, &p[VEL.start + M]);
    store_row(out, &y);
}

/// Row `M` of the velocity block.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn vel_row<const N: usize, const M: usize>(t: &Transition, p: &[[f64; N]; N], out: &mut [f64; N]) {
    let mut y = [_mm256_setzero_pd(); MAX_CHUNKS];
    let all = const { DENSE[M] };
    block_row(&mut y, p, &t.vr, const { VR[M] }, M, POS.start);
    block_row(&mut y, p, &t.vv, all, M, VEL.start);
    block_row(&mut y, p, &t.vphi, const { SKEW[M] }, M, ATT.start);
    block_row(&mut y, p, &t.vba, all, M, BA.start);
    if has_scale(N) {
        block_row(&mut y, p, &t.vsa, all, M, SA.start);
    }
    store_row(out, &y);
}

/// Row `M` of the attitude block.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn att_row<const N: usize, const M: usize>(t: &Transition, p: &[[f64; N]; N], out: &mut [f64; N]) {
    let mut y = [_mm256_setzero_pd(); MAX_CHUNKS];
    let all = const { DENSE[M] };
    block_row(&mut y, p, &t.phir, const { PHIR[M] }, M, POS.start);
    block_row(&mut y, p, &t.phiv, const { PHIV[M] }, M, VEL.start);
    block_row(&mut y, p, &t.phiphi, all, M, ATT.start);
    block_row(&mut y, p, &t.phibg, all, M, BG.start);
    if has_scale(N) {
        block_row(&mut y, p, &t.phisg, all, M, SG.start);
    }
    store_row(out, &y);
}

/// Store a row of `W` chunk by chunk.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn store_row<const N: usize>(out: &mut [f64; N], y: &[V; MAX_CHUNKS]) {
    for c in 0..N.div_ceil(4) {
        store(out, chunk_at(c, N), y[c]);
    }
    // A barrier for the compiler only: the next row loads its rows of P again instead of
    // keeping them from this one (spilled to the stack, each would cost a store).
    compiler_fence(Ordering::SeqCst);
}

/// The blocks of `Phi` by columns (lane 3 zero), for stage 2.
struct PhiColumns {
    rr: [V; 3],
    vr: [V; 3],
    phir: [V; 3],
    vv: [V; 3],
    phiv: [V; 3],
    vphi: [V; 3],
    phiphi: [V; 3],
    phibg: [V; 3],
    vba: [V; 3],
    phisg: [V; 3],
    vsa: [V; 3],
    /// The position/velocity block's diagonal `dt`, as three unit columns.
    rv: [V; 3],
}

/// Column `C` of the navigation rows of `W Phi^T` (`sum_k W[C][k] Phi[:, k]`), from the block
/// that holds the diagonal down, as three 3-row blocks (lane 3 unused) into `lc`, `Qd` added.
/// Columns of `Phi`'s blocks that the parent's table keeps zero (`f_vr` and `f_phir` in
/// longitude, `f_phiv` in down) are skipped.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn nav_column<const N: usize, const C: usize>(
    f: &PhiColumns,
    wc: &[f64; N],
    qc: &[f64; N],
    lc: &mut [f64; 12],
) {
    let z = _mm256_setzero_pd();
    let (r0, v0, a0, g0, b0) = (POS.start, VEL.start, ATT.start, BG.start, BA.start);
    // Two accumulators per block (navigation columns of W, bias columns of W), summed at the
    // end: the chains of dependent multiply-adds are half as long.
    let (mut r, mut v, mut a) = (z, z, z);
    let (mut v2, mut a2) = (z, z);
    let fma = |x: f64, col: V, acc: V| _mm256_fmadd_pd(_mm256_set1_pd(x), col, acc);
    // Constants from the table; indexed by the unrolled `k`, they leave no branch.
    let vr_cols = const { columns_used(&VR) };
    let phir_cols = const { columns_used(&PHIR) };
    let phiv_cols = const { columns_used(&PHIV) };
    for k in 0..3 {
        let x = wc[r0 + k];
        if C < v0 {
            r = fma(x, f.rr[k], r);
        }
        if C < a0 && vr_cols[k] {
            v = fma(x, f.vr[k], v);
        }
        if phir_cols[k] {
            a = fma(x, f.phir[k], a);
        }
    }
    let mut r2 = z;
    for k in 0..3 {
        let x = wc[v0 + k];
        if C < v0 {
            r2 = fma(x, f.rv[k], r2);
        }
        if C < a0 {
            v2 = fma(x, f.vv[k], v2);
        }
        if phiv_cols[k] {
            a2 = fma(x, f.phiv[k], a2);
        }
    }
    for k in 0..3 {
        let x = wc[a0 + k];
        if C < a0 {
            v = fma(x, f.vphi[k], v);
        }
        a = fma(x, f.phiphi[k], a);
    }
    for k in 0..3 {
        a2 = fma(wc[g0 + k], f.phibg[k], a2);
        if C < a0 {
            v2 = fma(wc[b0 + k], f.vba[k], v2);
        }
        if has_scale(N) {
            a = fma(wc[SG.start + k], f.phisg[k], a);
            if C < a0 {
                v = fma(wc[SA.start + k], f.vsa[k], v);
            }
        }
    }
    let sum = |x: V, y: V, at: usize| _mm256_add_pd(_mm256_add_pd(x, y), load(qc, at));
    // Blocks above the diagonal one are not formed; their entries come from the mirror.
    if C < v0 {
        store(lc, r0, sum(r, r2, r0));
    }
    if C < a0 {
        store(lc, v0, sum(v, v2, v0));
    }
    store(lc, a0, sum(a, a2, a0));
}

/// Transpose of a 4x4 block held as four column vectors: lane `l` of result `i` is lane `i`
/// of input `l`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn transpose4(c: [V; 4]) -> [V; 4] {
    let lo01 = _mm256_unpacklo_pd(c[0], c[1]);
    let hi01 = _mm256_unpackhi_pd(c[0], c[1]);
    let lo23 = _mm256_unpacklo_pd(c[2], c[3]);
    let hi23 = _mm256_unpackhi_pd(c[2], c[3]);
    [
        _mm256_permute2f128_pd::<0x20>(lo01, lo23),
        _mm256_permute2f128_pd::<0x20>(hi01, hi23),
        _mm256_permute2f128_pd::<0x31>(lo01, lo23),
        _mm256_permute2f128_pd::<0x31>(hi01, hi23),
    ]
}
