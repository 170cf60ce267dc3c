//! W += alpha V C for a tall complex V (column-major) and a narrow C: the update of block
//! Gram-Schmidt. faer's product packs the tall left operand before its kernels use it a
//! few times (24 columns of C: six times), which ran at about half the speed of the Gram
//! product V^H W of the same size on the benchmarks' VM (24,576 x 264 by 24, both threads:
//! 75 against 145 GFlop/s). Where the CPU has AVX-512 the kernel below reads V in place
//! instead, eight rows (two 512-bit registers of interleaved complex numbers) at a time,
//! against 6 columns of C as broadcasts: 97-110 GFlop/s on that shape (a 4-row, 12-column
//! tile: 92-102); elsewhere faer's product runs.

use faer::{c64, MatMut, MatRef, Par};
use rayon::prelude::*;

/// Rows per parallel task: at most 512, and at least 8 tasks where rows allow (down to 64
/// rows per task), so that a panel of a few hundred rows still feeds every thread.
fn task_rows(n: usize) -> usize {
    (n / 8).clamp(64, 512).next_multiple_of(4)
}

/// Columns of C per pass of the kernel (8 rows by 6 columns: 24 accumulator registers of
/// the 32).
#[cfg(target_arch = "x86_64")]
const TILE: usize = 6;

/// W += alpha V C with W (n x r), V (n x k), C (k x r); rows in parallel unless `par` is
/// `Par::Seq`.
pub fn add_tall_times_small(
    w: MatMut<'_, c64>,
    v: MatRef<'_, c64>,
    c: MatRef<'_, c64>,
    alpha: f64,
    par: Par,
) {
    #[cfg(target_arch = "x86_64")]
    let simd = std::arch::is_x86_feature_detected!("avx512f");
    #[cfg(not(target_arch = "x86_64"))]
    let simd = false;
    add_with(w, v, c, alpha, par, simd);
}

/// [`add_tall_times_small`], through the AVX-512 kernel where `simd` allows it and the CPU
/// and the layout do.
fn add_with(
    w: MatMut<'_, c64>,
    v: MatRef<'_, c64>,
    c: MatRef<'_, c64>,
    alpha: f64,
    par: Par,
    simd: bool,
) {
    debug_assert_eq!(w.nrows(), v.nrows());
    debug_assert_eq!(v.ncols(), c.nrows());
    debug_assert_eq!(w.ncols(), c.ncols());
    if w.nrows() == 0 || w.ncols() == 0 || v.ncols() == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    let packed = (simd
        && std::arch::is_x86_feature_detected!("avx512f")
        && v.row_stride() == 1
        && w.row_stride() == 1
        && v.col_stride() >= 0
        && w.col_stride() >= 0)
        .then(|| Packed::new(c, alpha));
    #[cfg(not(target_arch = "x86_64"))]
    let _ = simd;
    let rows_times = |wc: MatMut<'_, c64>, vc: MatRef<'_, c64>| {
        #[cfg(target_arch = "x86_64")]
        if let Some(packed) = &packed {
            // SAFETY: the CPU has AVX-512F, and both operands have unit row stride and
            // non-negative column strides (checked where `packed` was made)
            unsafe { avx512::add_rows(wc, vc, packed) };
            return;
        }
        faer::linalg::matmul::matmul(wc, faer::Accum::Add, vc, c, c64::new(alpha, 0.0), Par::Seq);
    };
    if par == Par::Seq {
        rows_times(w, v);
    } else {
        let rows = task_rows(w.nrows());
        w.par_row_chunks_mut(rows)
            .zip(v.par_row_chunks(rows))
            .for_each(|(wc, vc)| rows_times(wc, vc));
    }
}

/// alpha C split into real and imaginary parts, per tile of [`TILE`] columns and row by row
/// (the kernel broadcasts one row of a tile per step).
#[cfg(target_arch = "x86_64")]
struct Packed {
    k: usize,
    r: usize,
    /// Tile t, row p, column j of the tile: re at `2 (t k TILE + p TILE + j)`, im after it.
    data: Vec<f64>,
}

#[cfg(target_arch = "x86_64")]
impl Packed {
    fn new(c: MatRef<'_, c64>, alpha: f64) -> Self {
        let (k, r) = (c.nrows(), c.ncols());
        let tiles = r.div_ceil(TILE);
        let mut data = vec![0.0; 2 * tiles * k * TILE];
        for t in 0..tiles {
            for p in 0..k {
                for j in 0..TILE.min(r - t * TILE) {
                    let z = c[(p, t * TILE + j)];
                    let at = 2 * (t * k * TILE + p * TILE + j);
                    data[at] = alpha * z.re;
                    data[at + 1] = alpha * z.im;
                }
            }
        }
        Self { k, r, data }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{Packed, TILE};
    use faer::{c64, MatMut, MatRef};
    use std::arch::x86_64::*;

    /// Rows per pass over all of V's columns (W's share: 256 x 24 complex = 96 KB).
    const CHUNK: usize = 256;

    /// Columns of V per pass down the rows.
    const KB: usize = 16;

    /// W += V C (C as packed) for one chunk of rows; four rows per register, two registers
    /// per step where eight rows remain, the rest (n mod 4) in scalar arithmetic.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn add_rows(mut w: MatMut<'_, c64>, v: MatRef<'_, c64>, c: &Packed) {
        let n = w.nrows();
        let (k, r) = (c.k, c.r);
        let vp = v.as_ptr() as *const f64;
        let wp = w.as_mut().as_ptr_mut() as *mut f64;
        // strides in reals
        let ldv = 2 * v.col_stride() as usize;
        let ldw = 2 * w.col_stride() as usize;
        let full = n / 4 * 4;
        let tiles = r.div_ceil(TILE);
        // rows in chunks of CHUNK, whose rows of W stay in cache over all of V's columns;
        // those in blocks of KB: KB sequential streams down the chunk's rows
        let mut i0 = 0;
        while i0 < full {
            let i1 = (i0 + CHUNK).min(full);
            let mut p0 = 0;
            while p0 < k {
                let kb = KB.min(k - p0);
                let mut i = i0;
                while i < i1 {
                    // eight rows (two registers) where they remain, else four
                    let two = i + 8 <= i1;
                    // the tiles of a row group in turn: the later ones read V's lines from L1
                    for t in 0..tiles {
                        let width = TILE.min(r - t * TILE);
                        let b = c.data.as_ptr().add(2 * (t * k * TILE + p0 * TILE));
                        let (vi, wi) = (vp.add(2 * i + p0 * ldv), wp.add(t * TILE * ldw + 2 * i));
                        // SAFETY (all below): rows i..i + 4 (or 8) <= n of columns
                        // p0..p0 + kb <= k of V and < r of W, within their allocations
                        macro_rules! go {
                            ($($w:literal)*) => {
                                match (two, width) {
                                    $((true, $w) => tile::<2, $w>(vi, ldv, kb, b, wi, ldw),
                                      (false, $w) => tile::<1, $w>(vi, ldv, kb, b, wi, ldw),)*
                                    _ => unreachable!(),
                                }
                            };
                        }
                        go!(1 2 3 4 5 6);
                    }
                    i += if two { 8 } else { 4 };
                }
                p0 += kb;
            }
            i0 = i1;
        }
        for t in 0..tiles {
            let width = TILE.min(r - t * TILE);
            let b = c.data.as_ptr().add(2 * t * k * TILE);
            let wt = wp.add(t * TILE * ldw);
            for i in full..n {
                for j in 0..width {
                    let (mut re, mut im) = (0.0, 0.0);
                    for p in 0..k {
                        let x = *vp.add(2 * i + p * ldv);
                        let y = *vp.add(2 * i + 1 + p * ldv);
                        let cr = *b.add(2 * (p * TILE + j));
                        let ci = *b.add(2 * (p * TILE + j) + 1);
                        re += x * cr - y * ci;
                        im += x * ci + y * cr;
                    }
                    *wt.add(2 * i + j * ldw) += re;
                    *wt.add(2 * i + 1 + j * ldw) += im;
                }
            }
        }
    }

    /// 4 R rows (interleaved re, im: R registers) of W's tile of N columns += the same rows
    /// of V times the tile of C: per row of C, R loads of V and 4 R N fused products.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn tile<const R: usize, const N: usize>(
        v: *const f64,
        ldv: usize,
        k: usize,
        b: *const f64,
        w: *mut f64,
        ldw: usize,
    ) {
        // W's rows start the sums with C's real parts; those with its imaginary parts are
        // swapped and added with alternating signs at the end
        let mut re = [[_mm512_setzero_pd(); N]; R];
        let mut im = [[_mm512_setzero_pd(); N]; R];
        for (q, row) in re.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = _mm512_loadu_pd(w.add(j * ldw + 8 * q));
            }
        }
        for p in 0..k {
            let mut a = [_mm512_setzero_pd(); R];
            for (q, x) in a.iter_mut().enumerate() {
                *x = _mm512_loadu_pd(v.add(p * ldv + 8 * q));
            }
            let bp = b.add(2 * p * TILE);
            for j in 0..N {
                let br = _mm512_set1_pd(*bp.add(2 * j));
                let bi = _mm512_set1_pd(*bp.add(2 * j + 1));
                for q in 0..R {
                    re[q][j] = _mm512_fmadd_pd(a[q], br, re[q][j]);
                    im[q][j] = _mm512_fmadd_pd(a[q], bi, im[q][j]);
                }
            }
        }
        let one = _mm512_set1_pd(1.0);
        for q in 0..R {
            for j in 0..N {
                // re = (a_re c_re, a_im c_re) summed, im = (a_re c_im, a_im c_im) summed: the
                // product is re + (-a_im c_im, a_re c_im), im's halves swapped once here
                let swapped = _mm512_permute_pd::<0x55>(im[q][j]);
                _mm512_storeu_pd(
                    w.add(j * ldw + 8 * q),
                    _mm512_fmaddsub_pd(re[q][j], one, swapped),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    fn entry(i: usize, j: usize, salt: usize) -> c64 {
        let h = (i * 7919 + j * 104_729 + salt * 1_299_709) % 1_000_003;
        c64::new(
            h as f64 / 1_000_003.0 - 0.5,
            ((h * 31) % 997) as f64 / 997.0 - 0.5,
        )
    }

    #[test]
    fn tall_update_matches_the_dense_product() {
        // rows not a multiple of 4 or of the task size, tiles of 12 and a partial one
        for &(n, k, r) in &[
            (1, 1, 1),
            (7, 3, 5),
            (1030, 37, 24),
            (2051, 264, 13),
            (600, 5, 30),
        ] {
            let v = Mat::<c64>::from_fn(n, k, |i, j| entry(i, j, 1));
            let c = Mat::<c64>::from_fn(k, r, |i, j| entry(i, j, 2));
            let w0 = Mat::<c64>::from_fn(n, r, |i, j| entry(i, j, 3));
            let mut w = w0.clone();
            add_tall_times_small(w.as_mut(), v.as_ref(), c.as_ref(), -0.75, Par::rayon(2));
            let mut seq = w0.clone();
            add_tall_times_small(seq.as_mut(), v.as_ref(), c.as_ref(), -0.75, Par::Seq);
            assert!(seq == w, "sequential and parallel differ");
            let want = &w0 - &(&v * &c) * 0.75;
            let scale = (k as f64).sqrt();
            // the portable path (faer's product) agrees too
            let mut portable = w0.clone();
            add_with(
                portable.as_mut(),
                v.as_ref(),
                c.as_ref(),
                -0.75,
                Par::rayon(2),
                false,
            );
            let gap = (0..r)
                .flat_map(|j| (0..n).map(move |i| (i, j)))
                .map(|(i, j)| (portable[(i, j)] - want[(i, j)]).norm())
                .fold(0.0f64, f64::max);
            assert!(gap / scale < 1e-15, "portable path: {gap:e}");
            let mut worst = 0.0f64;
            for j in 0..r {
                for i in 0..n {
                    worst = worst.max((w[(i, j)] - want[(i, j)]).norm() / scale);
                }
            }
            assert!(worst < 1e-15, "n {n} k {k} r {r}: error {worst:e}");
        }
    }

    #[test]
    fn tall_update_of_reversed_columns_takes_the_portable_path() {
        // a negative column stride: faer's product, the same result
        let (n, k, r) = (203, 9, 7);
        let v = Mat::<c64>::from_fn(n, k, |i, j| entry(i, j, 7));
        let c = Mat::<c64>::from_fn(k, r, |i, j| entry(i, j, 8));
        let mut w = Mat::<c64>::zeros(n, r);
        add_tall_times_small(
            w.as_mut(),
            v.as_ref().reverse_cols(),
            c.as_ref().reverse_rows(),
            1.0,
            Par::rayon(2),
        );
        let want = &v * &c;
        for j in 0..r {
            for i in 0..n {
                assert!((w[(i, j)] - want[(i, j)]).norm() < 1e-14, "({i}, {j})");
            }
        }
    }

    #[test]
    fn tall_update_of_a_strided_view() {
        // W and V as column blocks of wider matrices (column stride above the rows)
        let (n, k, r) = (301, 20, 24);
        let big_v = Mat::<c64>::from_fn(n, k + 3, |i, j| entry(i, j, 4));
        let big_w = Mat::<c64>::from_fn(n, r + 2, |i, j| entry(i, j, 5));
        let c = Mat::<c64>::from_fn(k, r, |i, j| entry(i, j, 6));
        let mut w = big_w.clone();
        add_tall_times_small(
            w.as_mut().subcols_mut(1, r),
            big_v.as_ref().subcols(2, k),
            c.as_ref(),
            1.0,
            Par::rayon(2),
        );
        let want = big_w.as_ref().subcols(1, r) + big_v.as_ref().subcols(2, k) * &c;
        for j in 0..r + 2 {
            for i in 0..n {
                let expect = if (1..=r).contains(&j) {
                    want[(i, j - 1)]
                } else {
                    big_w[(i, j)]
                };
                assert!((w[(i, j)] - expect).norm() < 1e-14, "({i}, {j})");
            }
        }
    }
}
