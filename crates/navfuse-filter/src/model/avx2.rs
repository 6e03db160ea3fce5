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
//!   is no mirror pass, and `Qd` is added on the way.
//!
//! The result is exactly symmetric: each pair `(i, j)`, `(j, i)` is the same arithmetic on
//! the same operands.

// Chunk loops index several arrays (accumulators, offsets) by the same chunk number.
#![allow(clippy::needless_range_loop)]

use super::{chunk_at, NoiseDensity, Transition, MAX_CHUNKS};
use crate::layout::{has_scale, ATT, BA, BG, POS, SA, SG, VEL};
use nalgebra::Matrix3;
use std::arch::x86_64::*;

type V = __m256d;

/// Rows of the position, velocity and attitude blocks: the part of `P` that `Phi` mixes.
const NAV: usize = ATT.end;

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
/// entry; `w` is scratch for the rows POS, VEL, ATT of `Phi P`.
#[target_feature(enable = "avx2,fma")]
pub(super) fn propagate<const N: usize>(
    t: &Transition,
    p: &mut [[f64; N]; N],
    w: &mut [[f64; N]; N],
    q: &NoiseDensity,
    dt: f64,
) {
    // The chunk layout below: chunks 0 and 1 lie in the navigation rows, chunk 2 (rows
    // 8..12) straddles their end, the rest below it.
    const _: () = assert!(POS.start == 0 && VEL.start == 3 && NAV == 9 && BG.start == 9);
    assert!((BA.end..=4 * MAX_CHUNKS).contains(&N) && chunk_at(2, N) == 8);
    let nc = N.div_ceil(4);
    let scale = has_scale(N);
    let (r0, v0, a0, g0, b0) = (POS.start, VEL.start, ATT.start, BG.start, BA.start);

    // Diagonal factors of the bias, scale and calibration rows. Stored first, read as
    // chunks in stage 2, when these scalar stores have long retired.
    let d = t.row_factors::<N>();
    // Qd by columns: the navigation columns whole (their lower triangles are read), the rest
    // diagonal.
    let mut qn = [[0.0; N]; NAV];
    let mut qdiag = [0.0; N];
    t.process_noise_lower::<N>(q, dt, &mut |row, col, x| {
        if col < NAV {
            qn[col][row] += x;
        } else {
            qdiag[row] += x;
        }
    });

    // Stage 1: rows POS, VEL, ATT of W = Phi P (P's columns are its rows).
    let z = _mm256_setzero_pd();
    let all = [true; 3];
    for m in 0..3 {
        let mut y = [z; MAX_CHUNKS];
        // I + f_rr dt: no (north, east) entry, no down row beyond the diagonal.
        let rr = [
            [true, false, true],
            [true, true, true],
            [false, false, true],
        ];
        block_row(&mut y, p, &t.rr, rr[m], m, r0);
        axpy(&mut y, t.rv, &p[v0 + m]);
        for c in 0..nc {
            store(&mut w[r0 + m], chunk_at(c, N), y[c]);
        }
    }
    for m in 0..3 {
        let mut y = [z; MAX_CHUNKS];
        // f_vr has no longitude column; the skew block no diagonal.
        block_row(&mut y, p, &t.vr, [true, false, true], m, r0);
        block_row(&mut y, p, &t.vv, all, m, v0);
        block_row(&mut y, p, &t.vphi, [m != 0, m != 1, m != 2], m, a0);
        block_row(&mut y, p, &t.vba, all, m, b0);
        if scale {
            block_row(&mut y, p, &t.vsa, all, m, SA.start);
        }
        for c in 0..nc {
            store(&mut w[v0 + m], chunk_at(c, N), y[c]);
        }
    }
    for m in 0..3 {
        let mut y = [z; MAX_CHUNKS];
        let phir = [
            [true, false, true],
            [false, false, true],
            [true, false, true],
        ];
        let phiv = [
            [false, true, false],
            [true, false, false],
            [false, true, false],
        ];
        block_row(&mut y, p, &t.phir, phir[m], m, r0);
        block_row(&mut y, p, &t.phiv, phiv[m], m, v0);
        block_row(&mut y, p, &t.phiphi, all, m, a0);
        block_row(&mut y, p, &t.phibg, all, m, g0);
        if scale {
            block_row(&mut y, p, &t.phisg, all, m, SG.start);
        }
        for c in 0..nc {
            store(&mut w[a0 + m], chunk_at(c, N), y[c]);
        }
    }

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
    let rv = [
        _mm256_setr_pd(t.rv, 0.0, 0.0, 0.0),
        _mm256_setr_pd(0.0, t.rv, 0.0, 0.0),
        _mm256_setr_pd(0.0, 0.0, t.rv, 0.0),
    ];
    // lo[c][i]: row i of column c, Qd included, for the blocks at and below c's (rows 9..12
    // scratch). Its loads come after all nine columns are stored, so they forward even where
    // they span two of these overlapping stores.
    let mut lo = [[0.0; 12]; NAV];
    for (c, lc) in lo.iter_mut().enumerate() {
        let wc = &w[c];
        // Two accumulators per block (navigation columns of W, bias columns of W), summed at
        // the end: the chains of dependent multiply-adds are half as long.
        let (mut r, mut v, mut a) = (z, z, z);
        let (mut v2, mut a2) = (z, z);
        let fma = |x: f64, col: V, acc: V| _mm256_fmadd_pd(_mm256_set1_pd(x), col, acc);
        for k in 0..3 {
            let x = wc[r0 + k];
            if c < v0 {
                r = fma(x, rr[k], r);
            }
            if k != 1 {
                if c < a0 {
                    v = fma(x, vr[k], v);
                }
                a = fma(x, phir[k], a);
            }
        }
        let mut r2 = z;
        for k in 0..3 {
            let x = wc[v0 + k];
            if c < v0 {
                r2 = fma(x, rv[k], r2);
            }
            if c < a0 {
                v2 = fma(x, vv[k], v2);
            }
            if k != 2 {
                a2 = fma(x, phiv[k], a2);
            }
        }
        for k in 0..3 {
            let x = wc[a0 + k];
            if c < a0 {
                v = fma(x, vphi[k], v);
            }
            a = fma(x, phiphi[k], a);
        }
        for k in 0..3 {
            a2 = fma(wc[g0 + k], phibg[k], a2);
            if c < a0 {
                v2 = fma(wc[b0 + k], vba[k], v2);
            }
            if scale {
                a = fma(wc[SG.start + k], phisg[k], a);
                if c < a0 {
                    v = fma(wc[SA.start + k], vsa[k], v);
                }
            }
        }
        let qc = &qn[c];
        let sum = |x: V, y: V, at: usize| _mm256_add_pd(_mm256_add_pd(x, y), load(qc, at));
        store(lc, r0, sum(r, r2, r0));
        store(lc, v0, sum(v, v2, v0));
        store(lc, a0, sum(a, a2, a0));
    }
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
    for c in 0..NAV {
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
    }
    // Columns from BG on, in the order the chunks hold them: the navigation rows are the
    // transposes of the entries just formed (4x4 register transposes of chunk `ch` of
    // columns 0..4 and 4..8; row 8 by the same fused multiply-add as its mirror), the rest
    // d_i d_j P_ij.
    let lane = _mm256_setr_epi64x(0, 1, 2, 3);
    let mut next = g0;
    for ch in 2..nc {
        let o = chunk_at(ch, N);
        let t0 = transpose4([below(0, ch), below(1, ch), below(2, ch), below(3, ch)]);
        let t1 = transpose4([below(4, ch), below(5, ch), below(6, ch), below(7, ch)]);
        for l in 0..4 {
            let j = o + l;
            // Row 8 is a navigation row; overlapping chunks hold some columns twice.
            if j < next {
                continue;
            }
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
            store(out, 0, t0[l]);
            store(out, 4, t1[l]);
            let djv = _mm256_set1_pd(dj);
            // Qd's diagonal entry goes into every chunk that holds row j (chunks overlap at
            // the end), in registers: a scalar add after the vector store would wait on a
            // store that cannot forward to it.
            let qj = _mm256_set1_pd(qdiag[j]);
            let scaled = |k: usize| {
                let o = chunk_at(k, N);
                let hit = _mm256_castsi256_pd(_mm256_cmpeq_epi64(
                    lane,
                    _mm256_set1_epi64x(j as i64 - o as i64),
                ));
                let x = _mm256_mul_pd(_mm256_mul_pd(djv, load(&d, o)), old[k]);
                _mm256_add_pd(x, _mm256_and_pd(hit, qj))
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
    }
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
