//! Shift-invert block Krylov-Schur for a few eigenvalues of a linear operator of largest
//! modulus, with restarts: the engine behind the finite-block mode solvers.
//!
//! The operator is applied to whole blocks of vectors (one sparse LU solve with many right-
//! hand sides amortises the factor's memory traffic), so a block of size b captures degenerate
//! clusters of up to b members in one Krylov space. The basis V (orthonormal, block classical
//! Gram-Schmidt with reorthogonalisation) and the projected matrix H satisfy
//! Op V_k = V_k H_k + V_r H_r, with V_r the next (residual) block. Ritz pairs (theta, V_k y)
//! come from the dense eigen-decomposition of H_k; ||H_r y|| is the exact residual norm of
//! the Ritz pair, and theta is accepted when ||H_r y|| <= tol |theta|. A restart keeps the
//! orthonormalised wanted Ritz vectors V_k Z and the residual block (Krylov-Schur: span(Z) is
//! H_k-invariant, so the relation survives with H <- Z^H H_k Z, H_r <- H_r Z).
//!
//! For a Hermitian operator (the proportional-damping path) the Rayleigh-Ritz step uses the
//! Hermitian eigensolver on (H_k + H_k^H)/2: thick-restart block Lanczos with full
//! reorthogonalisation.

use crate::error::{Error, Result};
use faer::{c64, Mat, MatMut, MatRef, Par, Side};
use rayon::prelude::*;

/// Eigenpairs of a small projected matrix (Hermitian part only where `hermitian`).
fn small_eigen(g: &Mat<c64>, hermitian: bool) -> Result<(Vec<c64>, Mat<c64>)> {
    let k = g.nrows();
    let fail = |e| Error::Numerical(format!("Rayleigh-Ritz eigensolver: {e:?}"));
    if hermitian {
        let sym = Mat::<c64>::from_fn(k, k, |i, j| (g[(i, j)] + g[(j, i)].conj()) * 0.5);
        let e = sym.self_adjoint_eigen(Side::Lower).map_err(fail)?;
        let vals = (0..k).map(|i| c64::new(e.S()[i].re, 0.0)).collect();
        Ok((vals, e.U().to_owned()))
    } else {
        // on one thread: faer's parallel eigensolver is slower at these sizes (one core
        // against two, 60 against 87 ms at k = 264, 137 against 190 at 396, 856 against
        // 1,002 at 792)
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::linalg::evd::{evd_cplx, evd_scratch, ComputeEigenvectors};
        let mut u = Mat::<c64>::zeros(k, k);
        let mut vals = faer::diag::Diag::<c64>::zeros(k);
        let scratch = evd_scratch::<c64>(
            k,
            ComputeEigenvectors::No,
            ComputeEigenvectors::Yes,
            Par::Seq,
            Default::default(),
        );
        evd_cplx(
            g.as_ref(),
            vals.as_mut(),
            None,
            Some(u.as_mut()),
            Par::Seq,
            MemStack::new(&mut MemBuffer::new(scratch)),
            Default::default(),
        )
        .map_err(fail)?;
        Ok(((0..k).map(|i| vals[i]).collect(), u))
    }
}

/// Indices of `vals` by decreasing modulus.
fn by_decreasing_modulus(vals: &[c64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..vals.len()).collect();
    order.sort_by(|&a, &b| vals[b].norm().total_cmp(&vals[a].norm()));
    order
}

/// Most sweeps of [`refine_exhausted`].
const REFINE_SWEEPS: usize = 4;

/// The wanted Ritz pairs of an exhausted space (the basis spans the whole space), checked
/// and refined against the operator itself. There the Krylov relation has no residual block
/// and reports every residual as 0, while the basis carries the rounding of its nearly
/// dependent last blocks: FCC 2^3 periodic, zeta 0, target on a 12-fold eigenvalue (theta
/// 1336 beside the next at 0.35): true relative residuals 2e-9 to 2e-8 and the modes'
/// backward errors 1e-10. Each sweep applies the operator once to the wanted vectors and
/// the next few (`behind`, for a gap), Rayleigh-Ritz on the images (subspace iteration:
/// each sweep divides a wanted vector's error by theta_j / theta_next), until every wanted
/// residual meets the tolerance (the last one, a guard, its own).
fn refine_exhausted(
    op: &mut impl FnMut(MatRef<'_, c64>) -> Result<Mat<c64>>,
    x: Mat<c64>,
    behind: Mat<c64>,
    values: &[c64],
    opts: &KrylovOptions,
    wanted: &Wanted,
) -> Result<Refined> {
    let (dim, take) = (x.nrows(), x.ncols());
    let all = take + behind.ncols();
    let mut basis = Mat::<c64>::zeros(dim, all);
    basis.as_mut().subcols_mut(0, take).copy_from(&x);
    basis
        .as_mut()
        .subcols_mut(take, all - take)
        .copy_from(&behind);
    let mut vals = values.to_vec();
    let mut vecs = x;
    let mut image = op(basis.as_ref())?;
    let residual = |img: MatRef<'_, c64>, v: MatRef<'_, c64>, th: &[c64]| -> Vec<f64> {
        (0..th.len())
            .map(|j| {
                let r: f64 = (0..v.nrows())
                    .map(|i| (img[(i, j)] - th[j] * v[(i, j)]).norm_sqr())
                    .sum::<f64>()
                    .sqrt();
                r / (col_norm(v, j) * th[j].norm().max(f64::MIN_POSITIVE))
            })
            .collect()
    };
    let met = |res: &[f64]| {
        res.iter()
            .enumerate()
            .all(|(j, &r)| r <= opts.tol || (j + 1 == res.len() && r <= wanted.guard_tol))
    };
    let mut res = residual(image.as_ref(), vecs.as_ref(), &vals);
    let mut applied = all;
    for _ in 0..REFINE_SWEEPS {
        if met(&res) {
            break;
        }
        // orthonormal basis of the images, its own images, Rayleigh-Ritz
        let q = image.qr().compute_thin_Q();
        let w = op(q.as_ref())?;
        applied += all;
        let g = gram(q.as_ref(), w.as_ref());
        let (th, y) = small_eigen(&g, opts.hermitian)?;
        let order = by_decreasing_modulus(&th);
        let ysel = Mat::<c64>::from_fn(all, all, |r, c| y[(r, order[c])]);
        let mut v = mul(q.as_ref(), ysel.as_ref());
        let mut img = mul(w.as_ref(), ysel.as_ref());
        for j in 0..all {
            let nrm = col_norm(v.as_ref(), j);
            for i in 0..dim {
                v[(i, j)] /= nrm;
                img[(i, j)] /= nrm;
            }
        }
        let new_vals: Vec<c64> = order[..take].iter().map(|&i| th[i]).collect();
        let new_vecs = v.as_ref().subcols(0, take).to_owned();
        let new_res = residual(img.as_ref(), new_vecs.as_ref(), &new_vals);
        // kept only where it helps (the worst wanted residual went down)
        let worst = |r: &[f64]| r.iter().copied().fold(0.0, f64::max);
        if worst(&new_res) >= worst(&res) {
            break;
        }
        (vals, vecs, res, image) = (new_vals, new_vecs, new_res, img);
    }
    Ok(Refined {
        values: vals,
        vectors: vecs,
        residuals: res,
        applications: applied,
    })
}

/// The outcome of [`refine_exhausted`].
struct Refined {
    values: Vec<c64>,
    vectors: Mat<c64>,
    residuals: Vec<f64>,
    /// Operator applications it spent (columns).
    applications: usize,
}

/// Whether another block fits before a restart: whole blocks up to the cap, and in a
/// subspace as large as the whole space a last partial block (then the Rayleigh-Ritz step is
/// exact).
fn can_expand(k: usize, nv: usize, cap: usize, space: usize) -> bool {
    k < nv && (nv + (nv - k) <= cap || nv == space || cap == space)
}

/// Convergence is also checked between restarts, after every block of b columns, where a
/// Rayleigh-Ritz step of size k is cheap beside the block's Gram-Schmidt over vectors of
/// length dim: PEEK_RATIO k^2 <= dim b. A restart cycle adds several blocks and the
/// iteration could stop only at its end, so up to a cycle of applications overshot (FCC 10^3
/// periodic, block 24: the verification pass after a 24-fold cluster took a whole cycle of
/// 3 blocks where its first block settled it; 624 columns before, 552 now). Measured on FCC
/// 8^3: the dense eigensolver of the k x k Rayleigh-Ritz step takes about 3 ns k^3 and
/// Gram-Schmidt about 0.8 ns dim k b, so at this ratio the extra step costs at most 15 % of
/// the Gram-Schmidt of a block (and less beside its solve). Small problems, whose solves are
/// cheap, keep checking once per cycle. The rule depends on sizes and residuals only (not on
/// measured times), so a run is reproducible.
const PEEK_RATIO: usize = 25;

/// The checks between restarts start once the worst wanted residual of a Rayleigh-Ritz step
/// is within this factor of the tolerance (a few blocks from convergence at the rates seen);
/// earlier they would only add eigensolves.
const PEEK_NEAR: f64 = 1e4;

/// Within this factor of the tolerance the wanted set is checked after every block, whatever
/// the subspace's size: a block or two are all that is likely missing, and each check costs
/// less than a block. Where a cycle ends just above the tolerance is a matter of rounding:
/// FCC 8^3 periodic (the benchmark, block 24) with the restart's product computed by another
/// kernel ended its second cycle with one value at 1.4e-10 against the tolerance 1e-10, and
/// the unchecked third cycle spent 5 more blocks (504 columns in all; 408 with the checks,
/// 384 where the second cycle lands below the tolerance).
const PEEK_CLOSE: f64 = 1e2;

/// Whether every residual of the leading wanted values `res` is within `factor` of its
/// tolerance: `tol`, and for the last of `want` values (the guard) `guard_tol` where that is
/// looser (it only proves the gap behind the wanted set).
fn within(res: &[f64], want: usize, tol: f64, guard_tol: f64, factor: f64) -> bool {
    let guard = tol.max(guard_tol);
    res.iter()
        .enumerate()
        .all(|(j, &r)| r <= factor * if j + 1 == want { guard } else { tol })
}

/// Knobs of the iteration.
#[derive(Debug, Clone)]
pub struct KrylovOptions {
    /// Block size b (vectors per operator application).
    pub block: usize,
    /// Largest subspace dimension (grown automatically when the wanted set needs more).
    pub max_dim: usize,
    /// Relative Ritz residual tolerance: ||Op x - theta x|| <= tol |theta| ||x||.
    pub tol: f64,
    /// Restarts before giving up.
    pub max_restarts: usize,
    /// The operator is Hermitian (use the Hermitian Rayleigh-Ritz).
    pub hermitian: bool,
    /// Start from real random vectors (keeps a real operator's iteration real).
    pub real_start: bool,
    /// Seed of the random start block.
    pub seed: u64,
    /// Dimension of the space the operator acts on, where deflated directions are projected
    /// out of vectors of length `dim` (None: `dim`). A subspace of this size is the whole
    /// space: its Rayleigh-Ritz step is exact, and no vector is spent on the deflated part,
    /// whose zero Ritz values would map to infinite roots.
    pub rank: Option<usize>,
    /// Largest block the iteration may grow to when it stagnates (see
    /// [`block_krylov_schur`]); at most `block` means the block is fixed.
    pub max_block: usize,
    /// The caller has a cheaper way out (a small problem it repeats in the whole space): give
    /// up after [`GIVE_UP_RESTARTS`] restarts without a new converged wanted value once the
    /// block cannot grow, instead of spending all `max_restarts`, or as soon as more than
    /// half the space is wanted.
    pub give_up_stalled: bool,
}

/// Restarts without progress after which an iteration with `give_up_stalled` ends.
pub const GIVE_UP_RESTARTS: usize = 3 * STALL_RESTARTS;

/// Restarts without a new converged wanted value after which the block grows (when
/// `max_block` allows).
pub const STALL_RESTARTS: usize = 20;

impl Default for KrylovOptions {
    fn default() -> Self {
        Self {
            block: 16,
            max_dim: 96,
            tol: 1e-10,
            max_restarts: 200,
            hermitian: false,
            real_start: false,
            seed: 0x5eed_1234_abcd_0001,
            rank: None,
            max_block: 0,
            give_up_stalled: false,
        }
    }
}

/// State reported after each Rayleigh-Ritz step.
#[derive(Debug, Clone, Copy)]
pub struct KrylovProgress {
    pub restart: usize,
    /// Leading Ritz values converged.
    pub converged: usize,
    /// Leading Ritz values wanted.
    pub wanted: usize,
    /// Operator applications (columns).
    pub applications: usize,
    pub subspace: usize,
    /// Current block size (it grows when the iteration stagnates).
    pub block: usize,
}

/// Converged Ritz pairs, leading first (largest |theta|).
#[derive(Debug, Clone)]
pub struct KrylovOutcome {
    pub values: Vec<c64>,
    /// dim x values.len(), unit columns.
    pub vectors: Mat<c64>,
    /// Relative Ritz residuals ||Op x - theta x|| / |theta|.
    pub residuals: Vec<f64>,
    /// Operator applications, counted in columns and in blocks.
    pub applications: usize,
    pub block_applications: usize,
    pub restarts: usize,
    pub block: usize,
    pub max_dim: usize,
    /// Seconds spent orthogonalising new blocks (Gram-Schmidt and QR).
    pub orthogonalization: f64,
    /// Seconds spent in Rayleigh-Ritz steps and restarts.
    pub rayleigh_ritz: f64,
    /// A verification restart (fresh random block orthogonal to the converged vectors, see
    /// [`block_krylov_schur`]) ran, and the last one found no further wanted values.
    pub verified: bool,
}

impl KrylovOutcome {
    /// The outcome of an empty problem (nothing to iterate on).
    pub fn empty(block: usize) -> Self {
        Self {
            values: Vec::new(),
            vectors: Mat::zeros(0, 0),
            residuals: Vec::new(),
            applications: 0,
            block_applications: 0,
            restarts: 0,
            block,
            max_dim: 0,
            orthogonalization: 0.0,
            rayleigh_ritz: 0.0,
            verified: false,
        }
    }
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (v >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

fn random_block(dim: usize, cols: usize, rng: &mut Rng, real: bool) -> Mat<c64> {
    Mat::from_fn(dim, cols, |_, _| {
        let re = rng.next();
        let im = if real { 0.0 } else { rng.next() };
        c64::new(re, im)
    })
}

fn col_norm(a: MatRef<'_, c64>, j: usize) -> f64 {
    a.col(j)
        .iter()
        .map(|v| v.re * v.re + v.im * v.im)
        .sum::<f64>()
        .sqrt()
}

/// The norms of all columns of `a`, columns in parallel.
fn col_norms(a: MatRef<'_, c64>) -> Vec<f64> {
    (0..a.ncols())
        .into_par_iter()
        .map(|j| col_norm(a, j))
        .collect()
}

/// Rows per chunk of the tall-skinny products below.
const CHUNK: usize = 4096;

/// V^H W for tall V, W: per-chunk sequential products reduced in parallel. faer's parallel
/// product splits the small output and streams the long dimension badly for this shape
/// (measured 7x slower at 82,944 x 132 by 24). Each chunk computes (W^H V), whose narrow
/// side is the product's rows: faer's kernel then streams V's contiguous columns (75 GFlop/s
/// on one core at 24,576 x 288 by 24, against 45 for V^H W).
fn gram(v: MatRef<'_, c64>, w: MatRef<'_, c64>) -> Mat<c64> {
    let n = v.nrows();
    let parts: Vec<Mat<c64>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let r0 = c * CHUNK;
            let len = CHUNK.min(n - r0);
            let mut out = Mat::<c64>::zeros(w.ncols(), v.ncols());
            faer::linalg::matmul::matmul(
                out.as_mut(),
                faer::Accum::Replace,
                w.subrows(r0, len).adjoint(),
                v.subrows(r0, len),
                c64::new(1.0, 0.0),
                Par::Seq,
            );
            out
        })
        .collect();
    let mut acc = Mat::<c64>::zeros(w.ncols(), v.ncols());
    for p in parts {
        acc += &p;
    }
    acc.adjoint().to_owned()
}

/// W += alpha V C, row chunks in parallel (reading V in place where the CPU allows:
/// [`crate::tall`]).
fn add_mul(w: MatMut<'_, c64>, v: MatRef<'_, c64>, c: MatRef<'_, c64>, alpha: f64) {
    crate::tall::add_tall_times_small(w, v, c, alpha, faer::get_global_parallelism());
}

/// V C, row chunks in parallel.
fn mul(v: MatRef<'_, c64>, c: MatRef<'_, c64>) -> Mat<c64> {
    let mut out = Mat::<c64>::zeros(v.nrows(), c.ncols());
    add_mul(out.as_mut(), v, c, 1.0);
    out
}

/// W <- W C for a square C, in place one chunk of rows at a time (a chunk-sized scratch, not
/// a second tall block: fresh tall blocks are page faults, 2n x 24 = 32 MB per block step
/// on FCC 12^3).
fn mul_in_place(w: MatMut<'_, c64>, c: MatRef<'_, c64>) {
    debug_assert_eq!(c.nrows(), c.ncols());
    w.par_row_chunks_mut(CHUNK).for_each(|mut chunk| {
        let old = chunk.to_owned();
        faer::linalg::matmul::matmul(
            chunk.as_mut(),
            faer::Accum::Replace,
            old.as_ref(),
            c,
            c64::new(1.0, 0.0),
            Par::Seq,
        );
    });
}

/// A restart's new basis in place: V[:, ..z.ncols()] <- V[:, ..k] Z, then the `bb` residual
/// columns V[:, k..k + bb] move to just behind them. One chunk of rows at a time, so no
/// second copy of the basis is held (it was, 2n x keep entries, the peak of a large
/// subspace: FCC 8^3 at subspace 240, 472 MB before, 410 MB after).
fn compress_basis(mut v: MatMut<'_, c64>, k: usize, z: MatRef<'_, c64>, bb: usize) {
    let keep = z.ncols();
    debug_assert!(keep <= k && k + bb <= v.ncols());
    v.as_mut().par_row_chunks_mut(CHUNK).for_each(|mut chunk| {
        let mut new = Mat::<c64>::zeros(chunk.nrows(), keep);
        faer::linalg::matmul::matmul(
            new.as_mut(),
            faer::Accum::Replace,
            chunk.as_ref().subcols(0, k),
            z,
            c64::new(1.0, 0.0),
            Par::Seq,
        );
        chunk.as_mut().subcols_mut(0, keep).copy_from(&new);
        // ascending: a destination column keep + j < k + j is either below k or a
        // residual column already moved
        for j in 0..bb {
            for i in 0..chunk.nrows() {
                chunk[(i, keep + j)] = chunk[(i, k + j)];
            }
        }
    });
}

/// Largest loss of orthogonality to the basis, ||V^H w|| / ||w||, that a column may keep
/// after its first Gram-Schmidt pass without the second pass's update, as a fraction of the
/// iteration's tolerance (1e-13 at the default 1e-10: Ritz values and residuals move by
/// about that much, a thousandth of what the tolerance resolves). The loss is measured (the
/// second pass's Gram product) rather than estimated, because it compounds: a basis whose
/// loss is delta hands a new column about (delta + eps) ||w|| / ||w'||. Skipping the second
/// pass on the column test alone (keeping a tenth of the norm) let the loss grow
/// geometrically over hundreds of restarts (FCC 3x2x2 at zeta 1: orthogonality 2e-13, 6e-8,
/// 6e-2, then O(1), and no value converged); measured, it stays below the bound.
const KEEP_LOSS_OF_TOL: f64 = 1e-3;

/// The loss [`project_out`] may keep at tolerance `tol`: [`KEEP_LOSS_OF_TOL`] of it, and at
/// most 1e-10 however loose the tolerance (a basis that far from orthonormal would no longer
/// represent the operator's Krylov relation faithfully).
fn keep_loss(tol: f64) -> f64 {
    (KEEP_LOSS_OF_TOL * tol).min(1e-10)
}

/// Orthogonalises `w` (whose column norms are `before`) against `v` and returns the
/// coefficients and the updates applied (1 or 2): block classical Gram-Schmidt with a second
/// pass unless every column kept at least 1/sqrt(2) of its norm (DGKS test), whose update
/// W -= V C2 is skipped where its Gram product shows every column orthogonal to `v` within
/// `keep_loss`.
fn project_out(
    v: MatRef<'_, c64>,
    w: &mut Mat<c64>,
    before: &[f64],
    keep_loss: f64,
) -> (Mat<c64>, usize) {
    if v.ncols() == 0 {
        return (Mat::<c64>::zeros(0, w.ncols()), 0);
    }
    let mut coef = gram(v, w.as_ref());
    add_mul(w.as_mut(), v, coef.as_ref(), -1.0);
    let after = col_norms(w.as_ref());
    if after
        .iter()
        .zip(before)
        .all(|(&a, &b)| a >= std::f64::consts::FRAC_1_SQRT_2 * b)
    {
        return (coef, 1);
    }
    let c2 = gram(v, w.as_ref());
    if (0..w.ncols()).all(|j| col_norm(c2.as_ref(), j) <= keep_loss * after[j]) {
        return (coef, 1);
    }
    add_mul(w.as_mut(), v, c2.as_ref(), -1.0);
    coef += &c2;
    (coef, 2)
}

/// Upper Cholesky factor R (G = R^H R) of a small Hermitian matrix and R^-1; None unless G is
/// numerically positive definite with min R_jj / max R_jj above `rcond`.
fn small_cholesky(g: &Mat<c64>, rcond: f64) -> Option<(Mat<c64>, Mat<c64>)> {
    let n = g.nrows();
    let mut r = Mat::<c64>::zeros(n, n);
    for j in 0..n {
        for i in 0..=j {
            let mut sum = g[(i, j)];
            for p in 0..i {
                sum -= r[(p, i)].conj() * r[(p, j)];
            }
            if i == j {
                // negated so that NaN also declines
                #[allow(clippy::neg_cmp_op_on_partial_ord)]
                if !(sum.re > 0.0) || !sum.re.is_finite() {
                    return None;
                }
                r[(j, j)] = c64::new(sum.re.sqrt(), 0.0);
            } else {
                r[(i, j)] = sum / r[(i, i)].re;
            }
        }
    }
    let d: Vec<f64> = (0..n).map(|j| r[(j, j)].re).collect();
    let dmax = d.iter().copied().fold(0.0, f64::max);
    if d.iter().any(|&x| x <= rcond * dmax) {
        return None;
    }
    // R^-1 by back substitution, column by column
    let mut inv = Mat::<c64>::zeros(n, n);
    for j in 0..n {
        inv[(j, j)] = c64::new(1.0 / d[j], 0.0);
        for i in (0..j).rev() {
            let mut sum = c64::new(0.0, 0.0);
            for p in i + 1..=j {
                sum += r[(i, p)] * inv[(p, j)];
            }
            inv[(i, j)] = -sum / d[i];
        }
    }
    Some((r, inv))
}

/// Cholesky QR twice (CholQR2): two Gram products and two block products with the chunked
/// parallel kernels, in place of faer's Householder QR of the tall block (FCC 8^3 periodic:
/// 0.82 s of 1.45 s orthogonalisation went to the QR, 0.27 s with this). None when the block is too ill
/// conditioned (or dependent) for it; the caller then uses Householder QR. Used for blocks of
/// at least `CHUNK` rows, where the chunked products run in parallel (below that they are one
/// sequential chunk and Householder QR is as cheap). In place: `w` becomes Q and R is
/// returned; on None `w` is as it came (up to rounding, where the first pass is undone).
fn chol_qr2(w: &mut Mat<c64>, scale: &[f64]) -> Option<Mat<c64>> {
    let g = gram(w.as_ref(), w.as_ref());
    let (r1, i1) = small_cholesky(&g, 1e-5)?;
    if (0..w.ncols()).any(|j| r1[(j, j)].re <= 1e-10 * scale[j].max(f64::MIN_POSITIVE)) {
        return None;
    }
    mul_in_place(w.as_mut(), i1.as_ref());
    let q1 = &*w;
    let g = gram(q1.as_ref(), q1.as_ref());
    // the first pass must be orthonormal to about 1e-2 for the second to reach eps
    let nb = g.nrows();
    for j in 0..nb {
        for i in 0..nb {
            let e = if i == j {
                g[(i, j)] - c64::new(1.0, 0.0)
            } else {
                g[(i, j)]
            };
            // negated so that NaN also declines
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(e.norm() <= 1e-2) {
                mul_in_place(w.as_mut(), r1.as_ref());
                return None;
            }
        }
    }
    let Some((r2, i2)) = small_cholesky(&g, 0.5) else {
        mul_in_place(w.as_mut(), r1.as_ref());
        return None;
    };
    mul_in_place(w.as_mut(), i2.as_ref());
    Some(&r2 * &r1)
}

/// Orthonormalises the block `w` (already orthogonal to `v`): w = Q R. Columns that are
/// numerically dependent (|R_jj| <= 1e-10 of the column's size before projection, `scale`)
/// are replaced by random directions orthogonal to everything, with zero coefficients.
fn orthonormalize(
    v: MatRef<'_, c64>,
    w: Mat<c64>,
    scale: &[f64],
    rng: &mut Rng,
    real: bool,
) -> (Mat<c64>, Mat<c64>) {
    let bb = w.ncols();
    let mut w = w;
    if w.nrows() >= CHUNK {
        if let Some(r) = chol_qr2(&mut w, scale) {
            return (w, r);
        }
    }
    let qr = w.qr();
    let r = qr.thin_R().to_owned();
    let dependent = (0..bb).any(|j| r[(j, j)].norm() <= 1e-10 * scale[j].max(f64::MIN_POSITIVE));
    if !dependent {
        return (qr.compute_thin_Q(), r);
    }
    // column-by-column modified Gram-Schmidt with replacement
    let dim = w.nrows();
    let mut q = Mat::<c64>::zeros(dim, bb);
    let mut r = Mat::<c64>::zeros(bb, bb);
    for j in 0..bb {
        let mut col = w.as_mut().subcols_mut(j, 1).to_owned();
        for _ in 0..2 {
            if j > 0 {
                let qj = q.as_ref().subcols(0, j);
                let c = qj.adjoint() * &col;
                col -= qj * &c;
                for i in 0..j {
                    r[(i, j)] += c[(i, 0)];
                }
            }
        }
        let nrm = col_norm(col.as_ref(), 0);
        if nrm <= 1e-10 * scale[j].max(f64::MIN_POSITIVE) {
            // replace by a random direction orthogonal to v and q[:, ..j]
            let mut z = random_block(dim, 1, rng, real);
            for _ in 0..2 {
                if v.ncols() > 0 {
                    let c = v.adjoint() * &z;
                    z -= v * &c;
                }
                if j > 0 {
                    let qj = q.as_ref().subcols(0, j);
                    let c = qj.adjoint() * &z;
                    z -= qj * &c;
                }
            }
            let nz = col_norm(z.as_ref(), 0);
            for i in 0..dim {
                q[(i, j)] = z[(i, 0)] / nz;
            }
            r[(j, j)] = c64::new(0.0, 0.0);
        } else {
            for i in 0..dim {
                q[(i, j)] = col[(i, 0)] / nrm;
            }
            r[(j, j)] = c64::new(nrm, 0.0);
        }
    }
    (q, r)
}

/// `cols` random vectors orthonormal to `basis` (and to each other), taken inside the
/// operator's range (one application) where the space is `whole` and of lower rank.
fn fresh_block(
    basis: MatRef<'_, c64>,
    cols: usize,
    rng: &mut Rng,
    opts: &KrylovOptions,
    whole: bool,
    op: &mut impl FnMut(MatRef<'_, c64>) -> Result<Mat<c64>>,
) -> Result<Mat<c64>> {
    let mut fresh = random_block(basis.nrows(), cols, rng, opts.real_start);
    if whole {
        fresh = op(fresh.as_ref())?;
    }
    let scale = col_norms(fresh.as_ref());
    project_out(basis, &mut fresh, &scale, keep_loss(opts.tol));
    let (q, _) = orthonormalize(basis, fresh, &scale, rng, opts.real_start);
    Ok(q)
}

/// Reallocates the basis V (its first `nv` columns kept) and H (its first `nv` x `k` block
/// kept) for a subspace of `cap` columns.
fn enlarge(v: &mut Mat<c64>, h: &mut Mat<c64>, nv: usize, k: usize, cap: usize) {
    let mut v2 = crate::fill::zeros::<c64>(v.nrows(), cap);
    v2.as_mut()
        .subcols_mut(0, nv)
        .copy_from(v.as_ref().subcols(0, nv));
    let mut h2 = Mat::<c64>::zeros(cap, cap);
    h2.as_mut()
        .submatrix_mut(0, 0, nv, k)
        .copy_from(h.as_ref().submatrix(0, 0, nv, k));
    *v = v2;
    *h = h2;
}

/// How many leading Ritz values must converge, as [`block_krylov_schur`]'s `required`
/// returns it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wanted {
    /// Leading Ritz values (by decreasing |theta|) that must converge.
    pub count: usize,
    /// A looser residual tolerance the last of them may meet instead of the iteration's:
    /// a guard value that only has to prove the gap behind the wanted set needs an error
    /// bound below that gap, not full accuracy (0 where it must converge like the others).
    pub guard_tol: f64,
}

impl Wanted {
    /// `count` values, all to the iteration's tolerance.
    pub fn strict(count: usize) -> Self {
        Self {
            count,
            guard_tol: 0.0,
        }
    }
}

/// Finds the leading eigenpairs (largest |theta|) of `op` on C^dim.
///
/// `required(thetas)` receives the current Ritz values sorted by decreasing |theta| and
/// returns how many leading ones must converge (the caller extends its count to whole
/// clusters and a guard, and may let the guard converge only as far as its gap needs). It is
/// called after every Rayleigh-Ritz step.
///
/// `at_risk(values)` is asked about the converged wanted set; when it says a cluster may be
/// incomplete (typically: a cluster as large as the block), the converged vectors are locked
/// and the iteration goes on from a fresh random block orthogonal to them, so that members a
/// block Krylov space of this size cannot hold are found too. This repeats while it finds
/// new wanted values (at most 4 times).
///
/// A group of close clusters larger than the block converges a vector at a time (FCC 6^3
/// periodic at rK = 0: two 24-fold clusters 1 % apart behind the wanted set, one new value
/// every 20-40 restarts with block 24). When no new wanted value has converged for
/// [`STALL_RESTARTS`] restarts, the block doubles (up to `max_block`): random vectors,
/// orthogonalised, join the residual block with zero coefficients in the Krylov relation,
/// which therefore still holds. A run whose block grew is verified like an at-risk one: the
/// group it stagnated on can have lost a member before the growth (FCC 6^3 at rK = 0: 23 of
/// a 24-fold cluster came back).
pub fn block_krylov_schur(
    dim: usize,
    mut op: impl FnMut(MatRef<'_, c64>) -> Result<Mat<c64>>,
    mut required: impl FnMut(&[c64]) -> Wanted,
    mut at_risk: impl FnMut(&[c64]) -> bool,
    opts: &KrylovOptions,
    mut progress: impl FnMut(&KrylovProgress),
) -> Result<KrylovOutcome> {
    if dim == 0 {
        return Err(Error::invalid("dim", 0, "empty problem"));
    }
    // the dimension of the space the operator acts on: less than the vectors' length where
    // deflated directions are projected out (where the operator is zero)
    let space = opts.rank.unwrap_or(dim).clamp(1, dim);
    let mut b = opts.block.clamp(1, space);
    // the block as given: one that grew (stagnation: a group of clusters larger than it)
    // gets a verification restart, since the clusters found may have lost members to it
    let b0 = b;
    let mut cap = opts.max_dim.max(3 * b).min(space);
    let mut rng = Rng(opts.seed | 1);
    let mut v = crate::fill::zeros::<c64>(dim, cap);
    let mut h = Mat::<c64>::zeros(cap, cap);
    let mut start = random_block(dim, b, &mut rng, opts.real_start);
    // a subspace as large as the space of rank < dim must start inside it (the operator's
    // range): a random start's components along the deflated directions would take the
    // place of genuine vectors
    let whole = space < dim && cap == space;
    if whole {
        start = op(start.as_ref())?;
    }
    let scale = col_norms(start.as_ref());
    let (q0, _) = orthonormalize(
        v.as_ref().subcols(0, 0),
        start,
        &scale,
        &mut rng,
        opts.real_start,
    );
    v.as_mut().subcols_mut(0, b).copy_from(&q0);
    let mut k = 0usize; // columns with Op applied
    let mut nv = b; // columns in V
    let mut applications = 0usize;
    let mut block_applications = 0usize;
    let mut restart = 0usize;
    let mut prof = [0.0f64; 4];
    let mut verifications = 0usize;
    let mut verified_take = 0usize;
    // the most wanted values converged so far, and the restart at which that count last grew
    let mut best_converged = 0usize;
    // the last Rayleigh-Ritz step found the wanted set near convergence (see `PEEK_NEAR`)
    let mut near = false;
    // ... and within `PEEK_CLOSE` of it: one more block is likely to settle it
    let mut close = false;
    let mut last_progress = 0usize;
    loop {
        // expand
        // a subspace as large as the whole space takes a last partial block (then the
        // Rayleigh-Ritz step is exact); otherwise whole blocks up to the cap
        while can_expand(k, nv, cap, space) {
            let bb = nv - k;
            let x = v.as_ref().subcols(k, bb);
            let mut w = op(x)?;
            applications += bb;
            block_applications += 1;
            let scale = col_norms(w.as_ref());
            let vv = v.as_ref().subcols(0, nv);
            let tp = std::time::Instant::now();
            let (c, _) = project_out(vv, &mut w, &scale, keep_loss(opts.tol));
            prof[0] += tp.elapsed().as_secs_f64();
            h.as_mut().submatrix_mut(0, k, nv, bb).copy_from(&c);
            if nv == space {
                k = nv;
                break;
            }
            let add = bb.min(space - nv);
            // the last partial block of an exhausted space: the new vectors span the whole
            // complement, so every column of the block has coefficients on them (not only the
            // first `add`, whose R the QR gives)
            let full = (add < bb).then(|| w.clone());
            let w = if add < bb {
                w.as_ref().subcols(0, add).to_owned()
            } else {
                w
            };
            let tp = std::time::Instant::now();
            let (mut q, mut r) = orthonormalize(vv, w, &scale[..add], &mut rng, opts.real_start);
            if full.is_none() {
                // a column that cancelled to a tiny remainder (the Krylov space nearly
                // exhausted: a few distinct eigenvalues of high multiplicity) is normalised
                // by its small R_jj, which multiplies the projection's rounding along V by
                // scale / R_jj: one more Gram-Schmidt pass and QR restore orthogonality, with
                // W = V (c + C2 R) + Q2 (R2 R) keeping the Krylov relation exact (FCC 2^3 at
                // rK = 0: orthogonality fell to 1e-3 at the first restart and the Ritz
                // values became garbage)
                let severe = (0..add).any(|j| {
                    let d = r[(j, j)].norm();
                    d > 0.0 && d < 1e-3 * scale[j]
                });
                if severe {
                    let norms = col_norms(q.as_ref());
                    let (c2, _) = project_out(vv, &mut q, &norms, keep_loss(opts.tol));
                    let ones = vec![1.0; add];
                    let (q3, r2) = orthonormalize(vv, q, &ones, &mut rng, opts.real_start);
                    let extra = &c2 * &r;
                    let mut hc = h.as_mut().submatrix_mut(0, k, nv, bb);
                    hc += &extra;
                    r = &r2 * &r;
                    q = q3;
                }
            }
            prof[1] += tp.elapsed().as_secs_f64();
            v.as_mut().subcols_mut(nv, add).copy_from(&q);
            match full {
                Some(wf) => {
                    let c = q.adjoint() * &wf;
                    h.as_mut().submatrix_mut(nv, k, add, bb).copy_from(&c);
                }
                None => h.as_mut().submatrix_mut(nv, k, add, add).copy_from(&r),
            }
            k = nv;
            nv += add;
            if cap < space && near && (close || PEEK_RATIO * k * k <= dim * bb) {
                break;
            }
        }
        // Rayleigh-Ritz on H_k
        let tp = std::time::Instant::now();
        let hk = h.as_ref().submatrix(0, 0, k, k).to_owned();
        let hr = h.as_ref().submatrix(k, 0, nv - k, k).to_owned();
        let (vals, y) = small_eigen(&hk, opts.hermitian)?;
        let order = by_decreasing_modulus(&vals);
        let sorted: Vec<c64> = order.iter().map(|&i| vals[i]).collect();
        let mut res = vec![0.0; k];
        for (pos, &i) in order.iter().enumerate() {
            let yi = y.as_ref().subcols(i, 1);
            let ny = col_norm(yi, 0);
            let r = if nv > k {
                col_norm((&hr * yi).as_ref(), 0)
            } else {
                0.0
            };
            res[pos] = r / (ny * vals[i].norm().max(f64::MIN_POSITIVE));
        }
        prof[2] += tp.elapsed().as_secs_f64();
        let wanted = required(&sorted);
        let want = wanted.count.max(1);
        if opts.give_up_stalled && cap < space && 2 * want > space {
            // half the space or more is wanted: restarts only keep re-expanding it (FCC
            // 3x3x4 at zeta 0.3, rK 0, rD 0.1, window 0:0.2 wanted 874 of 1296 after 50
            // restarts and had not finished in 300 s); the caller's whole space is cheaper
            return Err(Error::Numerical(format!(
                "shift-invert iteration did not converge: {want} of the {space} Ritz values \
                 are wanted, too wide a set for a restarted iteration"
            )));
        }
        let worst = res[..want.min(k)].iter().copied().fold(0.0, f64::max);
        near = worst <= PEEK_NEAR * opts.tol;
        close = within(
            &res[..want.min(k)],
            want,
            opts.tol,
            wanted.guard_tol,
            PEEK_CLOSE,
        );
        let mut converged = res.iter().take_while(|&&r| r <= opts.tol).count();
        if converged + 1 == want && want <= k && res[want - 1] <= wanted.guard_tol {
            converged = want;
        }
        progress(&KrylovProgress {
            restart,
            converged,
            wanted: want,
            applications,
            subspace: k,
            block: b,
        });
        if converged.min(want) > best_converged {
            best_converged = converged.min(want);
            last_progress = restart;
        }
        let done = (converged >= want && want <= k) || nv == k;
        if done
            && nv > k
            && verifications < 4
            && (verifications == 0 || want.min(k) > verified_take)
            && ((verifications == 0 && b > b0) || at_risk(&sorted[..want.min(k)]))
        {
            // lock the converged set but the guard, continue from a fresh random block. The
            // guard must be found again from the fresh block, so the fresh Krylov space
            // resolves the spectrum out to the guard, and a missing member of a wanted
            // cluster, nearer than the guard, converges first. With the guard locked too,
            // every wanted value had converged at the first check after one fresh block
            // (SC 6x4x4 at zeta 0.94, rK 1, rD 0, Q 1.235, target 1.689, nev 18: a cluster
            // of 24 filled the block, and 4 more members of it were never found)
            verifications += 1;
            let take = want.min(k) - usize::from(want.min(k) > 1);
            verified_take = want.min(k);
            let bnew = b.min(space - take);
            if bnew > 0 && take + 2 * bnew <= cap {
                let ysel = Mat::<c64>::from_fn(k, take, |r, c| y[(r, order[c])]);
                let z = ysel.qr().compute_thin_Q();
                compress_basis(v.as_mut(), k, z.as_ref(), 0);
                let hnew = z.adjoint() * &hk * &z;
                let q = fresh_block(
                    v.as_ref().subcols(0, take),
                    bnew,
                    &mut rng,
                    opts,
                    whole,
                    &mut op,
                )?;
                v.as_mut().subcols_mut(take, bnew).copy_from(&q);
                h.fill(c64::new(0.0, 0.0));
                h.as_mut().submatrix_mut(0, 0, take, take).copy_from(&hnew);
                k = take;
                nv = take + bnew;
                restart += 1;
                continue;
            }
        }
        if done {
            let take = want.min(k);
            let vk = v.as_ref().subcols(0, k);
            let ysel = Mat::<c64>::from_fn(k, take, |r, c| y[(r, order[c])]);
            let mut x = mul(vk, ysel.as_ref());
            for j in 0..take {
                let n = col_norm(x.as_ref(), j);
                for i in 0..dim {
                    x[(i, j)] /= n;
                }
            }
            let (mut values, mut residuals) = (sorted[..take].to_vec(), res[..take].to_vec());
            if nv == k && k > take {
                // an exhausted space has no residual block, so the Krylov relation's
                // residuals read 0: its rounding is checked and corrected explicitly
                let extra = b.min(k - take);
                let ysel = Mat::<c64>::from_fn(k, extra, |r, c| y[(r, order[take + c])]);
                let behind = mul(vk, ysel.as_ref());
                let r = refine_exhausted(&mut op, x, behind, &values, opts, &wanted)?;
                (values, x, residuals) = (r.values, r.vectors, r.residuals);
                applications += r.applications;
            }
            return Ok(KrylovOutcome {
                values,
                vectors: x,
                residuals,
                applications,
                block_applications,
                restarts: restart,
                block: b,
                max_dim: cap,
                orthogonalization: prof[0] + prof[1],
                rayleigh_ritz: prof[2] + prof[3],
                verified: verifications > 0 && take <= verified_take,
            });
        }
        if can_expand(k, nv, cap, space) {
            // a check between blocks: the subspace is not full yet
            continue;
        }
        let stalled = opts.give_up_stalled
            && restart - last_progress >= GIVE_UP_RESTARTS
            && (b >= opts.max_block || nv >= space);
        if restart >= opts.max_restarts || stalled {
            return Err(Error::Numerical(format!(
                "shift-invert iteration did not converge in {} restarts ({} of {} wanted Ritz \
                 values converged, tolerance {:e}{}); raise --max-restarts, --max-dim or --tol",
                restart,
                converged,
                want,
                opts.tol,
                if stalled {
                    ", none new in the last restarts"
                } else {
                    ""
                }
            )));
        }
        restart += 1;
        if restart - last_progress >= STALL_RESTARTS && b < opts.max_block && nv < space {
            // stagnation: double the block (the new residual vectors have zero coefficients)
            let extra = (2 * b).min(opts.max_block).min(space) - b;
            let extra = extra.min(space - nv);
            let need = nv + extra;
            if need + 2 * (b + extra) > cap && cap < space {
                let new_cap = (need + 2 * (b + extra))
                    .max(want + 3 * (b + extra))
                    .min(space);
                enlarge(&mut v, &mut h, nv, k, new_cap);
                cap = new_cap;
            }
            if extra > 0 && need <= cap {
                let q = fresh_block(
                    v.as_ref().subcols(0, nv),
                    extra,
                    &mut rng,
                    opts,
                    whole,
                    &mut op,
                )?;
                v.as_mut().subcols_mut(nv, extra).copy_from(&q);
                // H rows of the new vectors stay zero: Op V_k has no component along them
                nv += extra;
                b += extra;
                last_progress = restart;
            }
        }
        let hr = h.as_ref().submatrix(k, 0, nv - k, k).to_owned();
        let bb = nv - k;
        // grow the subspace when the wanted set does not fit
        if want + 2 * b > cap && cap < space {
            let new_cap = (want + 3 * b).min(space);
            enlarge(&mut v, &mut h, nv, k, new_cap);
            cap = new_cap;
        }
        let tp = std::time::Instant::now();
        let keep = (want + b / 2)
            .max((cap - bb) / 2)
            .min(cap.saturating_sub(2 * b).max(want))
            .min(k);
        // orthonormal basis Z of the kept Ritz vectors
        let ysel = Mat::<c64>::from_fn(k, keep, |r, c| y[(r, order[c])]);
        let z = ysel.qr().compute_thin_Q();
        compress_basis(v.as_mut(), k, z.as_ref(), bb);
        let hnew = z.adjoint() * &hk * &z;
        let hrnew = &hr * &z;
        h.fill(c64::new(0.0, 0.0));
        h.as_mut().submatrix_mut(0, 0, keep, keep).copy_from(&hnew);
        h.as_mut()
            .submatrix_mut(keep, 0, bb, keep)
            .copy_from(&hrnew);
        k = keep;
        nv = keep + bb;
        prof[3] += tp.elapsed().as_secs_f64();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn orth_error(q: &Mat<c64>) -> f64 {
        let g = gram(q.as_ref(), q.as_ref());
        let mut e = 0.0f64;
        for j in 0..g.ncols() {
            for i in 0..g.nrows() {
                let d = if i == j { 1.0 } else { 0.0 };
                e = e.max((g[(i, j)] - c64::new(d, 0.0)).norm());
            }
        }
        e
    }

    /// The `want` leading eigenpairs of diag(d) at tolerance 1e-10, subspace 60.
    fn solve_diagonal(d: &[f64], block: usize, want: usize) -> KrylovOutcome {
        let op = |x: MatRef<'_, c64>| -> Result<Mat<c64>> {
            Ok(Mat::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] * d[i]))
        };
        let opts = KrylovOptions {
            block,
            max_dim: 60,
            tol: 1e-10,
            ..Default::default()
        };
        block_krylov_schur(
            d.len(),
            op,
            |_| Wanted::strict(want),
            |_| false,
            &opts,
            |_| {},
        )
        .unwrap()
    }

    #[test]
    fn a_cycle_that_ends_near_the_tolerance_is_checked_block_by_block() {
        // eigenvalues 1/(1 + i/10), 10 wanted, block 4, subspace 60: beyond k = 33 the
        // subspace is too large for checks by PEEK_RATIO, so without PEEK_CLOSE the
        // iteration runs whole cycles: 112 applications then, 92 with it
        let dim = CHUNK + 500;
        let d: Vec<f64> = (0..dim).map(|i| 1.0 / (1.0 + 0.1 * i as f64)).collect();
        let out = solve_diagonal(&d, 4, 10);
        assert!(out.applications <= 100, "{} applications", out.applications);
        for (j, v) in out.values.iter().enumerate() {
            assert!((v - c64::new(d[j], 0.0)).norm() <= 1e-9, "value {j}: {v}");
        }
        assert!(out.residuals.iter().all(|&r| r <= 1e-10));
    }

    #[test]
    fn closeness_measures_each_value_against_its_own_tolerance() {
        let tol = 1e-10;
        // all wanted values within 100 tol
        assert!(within(&[5e-9, 1e-10, 9e-9], 3, tol, 0.0, PEEK_CLOSE));
        // one beyond
        assert!(!within(&[5e-9, 2e-8, 9e-9], 3, tol, 0.0, PEEK_CLOSE));
        // a guard (the last wanted value) with a loose tolerance of its own
        assert!(within(&[5e-9, 1e-10, 1e-2], 3, tol, 1e-3, PEEK_CLOSE));
        assert!(!within(&[5e-9, 1e-10, 1e-2], 3, tol, 0.0, PEEK_CLOSE));
        // the loose tolerance is the guard's only, not the others'
        assert!(!within(&[1e-2, 1e-10, 1e-4], 3, tol, 1e-3, PEEK_CLOSE));
        // fewer values than wanted (a small subspace): the last one is not the guard
        assert!(!within(&[5e-9, 1e-6], 3, tol, 1e-3, PEEK_CLOSE));
    }

    #[test]
    fn cholesky_qr_of_a_tall_block_is_orthonormal_and_reproduces_it() {
        let mut rng = Rng(7);
        let dim = 3 * CHUNK + 17;
        let w = random_block(dim, 12, &mut rng, false);
        let scale: Vec<f64> = (0..12).map(|j| col_norm(w.as_ref(), j)).collect();
        let mut q = w.clone();
        let r = chol_qr2(&mut q, &scale).expect("well conditioned");
        assert!(orth_error(&q) <= 1e-13);
        let back = mul(q.as_ref(), r.as_ref());
        let err = (0..12)
            .map(|j| col_norm((&back - &w).as_ref(), j) / scale[j])
            .fold(0.0, f64::max);
        assert!(err <= 1e-13, "Q R - W: {err:e}");
        for i in 0..12 {
            for j in 0..i {
                assert_eq!(r[(i, j)], c64::new(0.0, 0.0));
            }
        }
    }

    #[test]
    fn chunked_in_place_product_matches_the_product() {
        let mut rng = Rng(5);
        let dim = 2 * CHUNK + 333;
        let w = random_block(dim, 9, &mut rng, false);
        let c = random_block(9, 9, &mut rng, false);
        let want = mul(w.as_ref(), c.as_ref());
        let mut got = w.clone();
        mul_in_place(got.as_mut(), c.as_ref());
        let err = (0..9)
            .map(|j| col_norm((&got - &want).as_ref(), j) / col_norm(want.as_ref(), j))
            .fold(0.0, f64::max);
        assert!(err <= 1e-15, "in place against out of place: {err:e}");
    }

    /// Gram-Schmidt against a tall orthonormal basis: one update where the columns keep
    /// most of their norms (DGKS) or where the second pass's Gram product shows them
    /// orthogonal within the bound; two where it does not, because the columns cancelled
    /// (rounding left along the basis) or because the basis itself has lost orthogonality
    /// (which the norms alone would not show). The block ends orthogonal to the basis within
    /// the bound and the coefficients reproduce it.
    #[test]
    fn gram_schmidt_updates_twice_only_where_the_measured_loss_needs_it() {
        // the default tolerance keeps 1e-13; a loose one no more than 1e-10
        assert!((keep_loss(1e-10) / 1e-13 - 1.0).abs() < 1e-12);
        assert_eq!(keep_loss(1e-2), 1e-10);
        let mut rng = Rng(5);
        let dim = CHUNK + 300;
        let keep = keep_loss(1e-10);
        let clean = random_block(dim, 40, &mut rng, false).qr().compute_thin_Q();
        // a basis with a loss of 1e-11 between two of its columns
        let mut lossy = clean.clone();
        for i in 0..dim {
            lossy[(i, 7)] += clean[(i, 3)] * 1e-11;
        }
        let c = random_block(40, 8, &mut rng, false);
        for (basis, outside, updates) in [
            (&clean, 2.0, 1),
            (&clean, 0.3, 1),
            (&clean, 1e-9, 2),
            (&lossy, 0.3, 2),
        ] {
            // each column: a part in span(basis), one of relative size `outside` outside it
            let mut r = random_block(dim, 8, &mut rng, false);
            let _ = project_out(clean.as_ref(), &mut r, &[f64::INFINITY; 8], 0.0);
            let inside = basis * &c;
            let w0 = Mat::<c64>::from_fn(dim, 8, |i, j| {
                let scale = outside * col_norm(inside.as_ref(), j) / col_norm(r.as_ref(), j);
                inside[(i, j)] + r[(i, j)] * scale
            });
            let before: Vec<f64> = (0..8).map(|j| col_norm(w0.as_ref(), j)).collect();
            let mut w = w0.clone();
            let (coef, ran) = project_out(basis.as_ref(), &mut w, &before, keep);
            assert_eq!(ran, updates, "outside {outside}");
            let left = gram(basis.as_ref(), w.as_ref());
            for j in 0..8 {
                let rel = col_norm(left.as_ref(), j) / col_norm(w.as_ref(), j);
                assert!(rel <= keep, "outside {outside}, column {j}: {rel:e}");
            }
            let back = basis * &coef + &w;
            let err = (0..8)
                .map(|j| {
                    (0..dim)
                        .map(|i| (back[(i, j)] - w0[(i, j)]).norm())
                        .fold(0.0, f64::max)
                        / before[j]
                })
                .fold(0.0, f64::max);
            assert!(err <= 1e-14, "outside {outside}: {err:e}");
        }
    }

    #[test]
    fn dependent_tall_block_falls_back_and_is_replaced() {
        let mut rng = Rng(11);
        let dim = 2 * CHUNK;
        let mut w = random_block(dim, 6, &mut rng, false);
        // column 4 = column 1 (dependent): Cholesky QR must decline
        for i in 0..dim {
            w[(i, 4)] = w[(i, 1)];
        }
        let scale: Vec<f64> = (0..6).map(|j| col_norm(w.as_ref(), j)).collect();
        let mut declined = w.clone();
        assert!(chol_qr2(&mut declined, &scale).is_none());
        assert_eq!(declined, w, "declined before changing the block");
        let v = Mat::<c64>::zeros(dim, 0);
        let (q, r) = orthonormalize(v.as_ref(), w, &scale, &mut rng, false);
        assert!(orth_error(&q) <= 1e-12);
        assert!(r[(4, 4)].norm() == 0.0);
    }

    #[test]
    fn tall_diagonal_operator_with_clusters_is_solved_completely() {
        // dim above CHUNK so the Cholesky QR path runs; eigenvalues 1/(1 + i/10) with a
        // 5-fold cluster at the top and a 3-fold one next
        let dim = CHUNK + 500;
        let d: Vec<f64> = (0..dim)
            .map(|i| {
                let k = if i < 5 {
                    0
                } else if i < 8 {
                    1
                } else {
                    i - 6
                };
                1.0 / (1.0 + k as f64 / 10.0)
            })
            .collect();
        let out = solve_diagonal(&d, 6, 9);
        assert_eq!(out.values.len(), 9);
        for (j, want) in [
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0 / 1.1,
            1.0 / 1.1,
            1.0 / 1.1,
            1.0 / 1.2,
        ]
        .iter()
        .enumerate()
        {
            assert!((out.values[j] - c64::new(*want, 0.0)).norm() <= 1e-9, "{j}");
        }
        // the 5-fold cluster: vectors in span(e_0..e_4) and independent (the whole eigenspace)
        let top = out.vectors.as_ref().subcols(0, 5).to_owned();
        for j in 0..5 {
            let off: f64 = (5..dim).map(|i| top[(i, j)].norm_sqr()).sum::<f64>().sqrt();
            assert!(off <= 1e-9, "vector {j} leaves the eigenspace by {off:e}");
        }
        assert!(small_cholesky(&gram(top.as_ref(), top.as_ref()), 1e-3).is_some());
        assert!(out.residuals.iter().all(|&r| r <= 1e-10));
    }
}
