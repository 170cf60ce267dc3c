//! Damped modes of a finite block: the QEP (lambda^2 M + lambda D + K) U = 0, lambda = j w.
//!
//! Three paths, chosen automatically ([`ModePath`]):
//! * **Dense** (small blocks, or on request): faer's dense eigensolver on the companion
//!   linearisation; every root.
//! * **Shift-invert QEP**: one sparse complex LU of Q(s) = s^2 M + s D + K at s = j w0, and
//!   block Krylov-Schur ([`crate::qep::shift_invert`]) on the linearisation
//!   A z = lambda B z, A = [[0, I], [-K, -D]], B = diag(I, M), whose shift-inverted operator
//!   (A - s B)^-1 B [u; v] = [x; u + s x], x = -Q(s)^-1 (M v + (D + s M) u), needs only solves
//!   with Q(s). Eigenvalues theta = 1 / (lambda - s).
//! * **Proportional** (D = c K, including no damping): K x = mu M x by shift-invert block
//!   Lanczos in real arithmetic on the symmetric M^1/2 (K - sigma M)^-1 M^1/2, then each mu
//!   gives the two QEP roots of lambda^2 + c mu lambda + mu = 0. Cheaper and exact.
//!
//! Every mode carries its backward error from the original sparse M, D, K. Degenerate
//! clusters are returned whole: the requested count is extended to the end of the cluster it
//! cuts, one more (guard) Ritz value must converge so that the cut is a real gap, and the
//! block size is at least the largest cluster the block's symmetry allows.

use super::strip;
use crate::error::{Error, Result};
use crate::finite::assemble::Matrices;
use crate::finite::cluster_hint::MIN_PREDICTED_BLOCK;
use crate::finite::frontal::{FrontalLu, Ordering};
use crate::qep::shift_invert::{
    block_krylov_schur, KrylovOptions, KrylovOutcome, KrylovProgress, Wanted, STALL_RESTARTS,
};
use crate::qep::{lambda_from_omega, omega_from_lambda};
use faer::linalg::solvers::Solve;
use faer::{c64, Mat, MatRef};
use num_complex::Complex64 as C64;
use rayon::prelude::*;
use std::time::Instant;

/// Which solver ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModePath {
    Dense,
    ShiftInvertQep,
    ProportionalLanczos,
}

impl std::fmt::Display for ModePath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ModePath::Dense => "dense companion linearisation (all roots)",
            ModePath::ShiftInvertQep => {
                "shift-invert block Krylov-Schur on the QEP linearisation (complex sparse LU)"
            }
            ModePath::ProportionalLanczos => {
                "proportional damping: shift-invert block Lanczos on (K, M) in real arithmetic"
            }
        })
    }
}

/// What to compute and how hard to try.
#[derive(Debug, Clone)]
pub struct ModeOptions {
    /// Target frequency what0 (real, finite).
    pub target: f64,
    /// Imaginary part of the target (a decay rate, what units; 0 for a user's target). The
    /// strip search of a window ([`crate::finite::strip`]) sets it to move its shifts up
    /// the strip, in nev mode on the QEP path.
    pub target_im: f64,
    /// Number of modes nearest the target (extended to whole clusters).
    pub nev: usize,
    /// Instead of nev: all modes with Re w in [a, b].
    pub window: Option<(f64, f64)>,
    /// How high up the strip a window's own search climbs (None: as high as the in-window
    /// roots it meets). Set from a known spectrum on large blocks, where the strip search
    /// ([`crate::finite::strip`]) reaches the roots above it.
    pub window_height: Option<f64>,
    /// Instead of nev: every root within this distance of the target (whole clusters), a
    /// guard proving the disk. The strip search's disks where no spectrum is known.
    pub disk_radius: Option<f64>,
    /// Relative Ritz residual tolerance.
    pub tol: f64,
    /// Block size (None: `expected_cluster` + 1 within [8, 48] where it is known, else
    /// `max_cluster` within [4, 24]).
    pub block: Option<usize>,
    /// Krylov subspace size (None: max(2 nev + 4 block, 12 block, 120), at least 200 for a
    /// block of up to 12).
    pub max_dim: Option<usize>,
    pub max_restarts: usize,
    /// Relative gap below which two eigenvalues belong to one cluster.
    pub cluster_tol: f64,
    /// Force the dense path.
    pub dense: bool,
    /// Never take the proportional fast path.
    pub general: bool,
    /// Proportionality factor c of D = c K, if any (from the contact law).
    pub proportional: Option<f64>,
    /// Largest degenerate cluster the block's symmetry allows (sets the default block size).
    pub max_cluster: usize,
    /// Largest cluster the iteration is expected to meet, where it is known beforehand (a
    /// periodic block: [`crate::finite::cluster_hint::expected_cluster`]); sets the default
    /// block size in place of `max_cluster`.
    pub expected_cluster: Option<usize>,
    /// Sparse factorisation of the shifted matrix.
    pub factorization: Factorization,
    /// A small block (at most [`WHOLE_SPACE_RETRY`] roots) whose restarted iteration stalls
    /// (no new converged value in [`crate::qep::shift_invert::GIVE_UP_RESTARTS`] restarts at
    /// its largest block) is repeated in the whole Krylov space rather than restarted up to
    /// `max_restarts`. True by default; false keeps every restart (for tests of the
    /// restarted iteration itself).
    pub stall_fallback: bool,
    /// Leave the exact zeros of the DOFs removed from the iteration (structural, isolated)
    /// out of the returned modes (they are still counted as found). For the internal null
    /// space solves, which need only the others: FCC 6^3 at rK 0 would otherwise return its
    /// 5,184 free-rotation zeros with a vector each (430 MB).
    pub omit_removed_zeros: bool,
    /// The block's whole spectrum, where it is known beforehand (a uniform periodic block:
    /// the unit cell's roots at its allowed wave vectors,
    /// [`crate::finite::cluster_hint::block_spectrum`]). A window uses it to place its
    /// strip search at the heavily damped roots its first search cannot reach.
    pub spectrum: Option<Spectrum>,
}

/// A predicted spectrum, shared between option copies without copying it.
#[derive(Clone)]
pub struct Spectrum(pub std::sync::Arc<Vec<C64>>);

impl std::fmt::Debug for Spectrum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Spectrum({} roots)", self.0.len())
    }
}

impl ModeOptions {
    /// The target as a complex frequency.
    pub fn target_c(&self) -> C64 {
        C64::new(self.target, self.target_im)
    }
}

/// Which sparse LU factorises Q(s) (or K - sigma M).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Factorization {
    /// Multifrontal LU over a nested dissection of the block's contact graph
    /// ([`crate::finite::frontal`]).
    #[default]
    NestedDissection,
    /// faer's sparse LU (COLAMD column ordering).
    Colamd,
}

/// Leaf size (spheres) of the nested dissection.
const ND_LEAF: usize = 24;

/// A factorised shifted matrix of either kind.
enum Factor<T: faer::traits::ComplexField> {
    Frontal(FrontalLu<T>),
    Faer(Box<faer::sparse::linalg::solvers::Lu<usize, T>>),
}

impl<T: faer::traits::ComplexField + Copy> Factor<T> {
    /// Factorises the matrix with values `val` on `mat`'s pattern.
    fn new(
        kind: Factorization,
        mat: &Matrices,
        val: Vec<T>,
        ord: &mut Option<Ordering>,
    ) -> Option<Self> {
        match kind {
            Factorization::NestedDissection => {
                let o = ord.get_or_insert_with(|| Ordering::nested_dissection(mat, ND_LEAF));
                FrontalLu::factor(o, mat, &val).ok().map(Factor::Frontal)
            }
            Factorization::Colamd => mat
                .on_pattern(val)
                .sp_lu()
                .ok()
                .map(|lu| Factor::Faer(Box::new(lu))),
        }
    }
    fn solve_in_place(&self, x: faer::MatMut<'_, T>) {
        match self {
            Factor::Frontal(f) => f.solve_in_place(x),
            Factor::Faer(f) => f.solve_in_place(x),
        }
    }
}

impl Default for ModeOptions {
    fn default() -> Self {
        Self {
            target: 1.0,
            target_im: 0.0,
            nev: 20,
            window: None,
            window_height: None,
            disk_radius: None,
            tol: 1e-10,
            block: None,
            max_dim: None,
            max_restarts: 300,
            cluster_tol: 1e-8,
            dense: false,
            general: false,
            proportional: None,
            max_cluster: 16,
            expected_cluster: None,
            factorization: Factorization::NestedDissection,
            stall_fallback: true,
            omit_removed_zeros: false,
            spectrum: None,
        }
    }
}

/// One damped mode of the block.
#[derive(Debug, Clone)]
pub struct FiniteMode {
    /// Complex frequency what (Im > 0 is decay).
    pub omega: C64,
    /// eta = ||Q(lambda) x|| / ((|lambda|^2 ||M|| + |lambda| ||D|| + ||K||) ||x||).
    pub backward_error: f64,
    /// Per sphere [u; R theta], unit 2-norm over the block.
    pub vector: Vec<[C64; 6]>,
    /// Index of its degenerate cluster (modes of one cluster share it).
    pub cluster: usize,
}

/// Seconds per phase.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Timings {
    pub factorization: f64,
    /// The whole Krylov iteration, solves included.
    pub iteration: f64,
    /// Of the iteration: applications of the shift-inverted operator (solves and products).
    pub operator: f64,
    /// Of the iteration: orthogonalisation of the Krylov basis.
    pub orthogonalization: f64,
    pub postprocess: f64,
}

/// The modes with the facts of how they were found.
#[derive(Debug, Clone)]
pub struct ModeSolution {
    /// Sorted by distance from the target.
    pub modes: Vec<FiniteMode>,
    pub path: ModePath,
    /// The shift actually used, as a frequency (perturbed when the target was singular).
    pub shift: C64,
    pub timings: Timings,
    /// Notes a user should see (perturbed shifts, cluster warnings).
    pub messages: Vec<String>,
    pub applications: usize,
    pub block_applications: usize,
    pub restarts: usize,
    pub block: usize,
    pub max_dim: usize,
}

fn check_options(mat: &Matrices, o: &ModeOptions) -> Result<()> {
    if !o.target.is_finite() {
        return Err(Error::invalid("target", o.target, "must be finite"));
    }
    if let Some((a, b)) = o.window {
        if !(a.is_finite() && b.is_finite()) || a >= b {
            return Err(Error::invalid(
                "window",
                format!("{a}:{b}"),
                "must be finite with A < B (an empty window has no modes)",
            ));
        }
    } else if o.nev == 0 || o.nev > 2 * mat.n {
        return Err(Error::invalid(
            "nev",
            o.nev,
            format!("must be between 1 and {} (2 x DOF roots)", 2 * mat.n),
        ));
    }
    if !(o.tol > 0.0 && o.tol < 1.0) {
        return Err(Error::invalid("tol", o.tol, "must be in (0, 1)"));
    }
    if o.block == Some(0) {
        return Err(Error::invalid("block", 0, "must be >= 1"));
    }
    Ok(())
}

/// Picks the final modes from roots (omega, x): nev nearest the target (whole clusters) or
/// all in the window. Returns indices in distance order with cluster ids.
fn select(roots: &[C64], o: &ModeOptions) -> Vec<(usize, usize)> {
    let w0 = o.target_c();
    let mut idx: Vec<usize> = (0..roots.len()).collect();
    let dist = |i: usize| (roots[i] - w0).norm();
    idx.sort_by(|&a, &b| dist(a).total_cmp(&dist(b)));
    let keep: Vec<usize> = match o.window {
        Some((a, b)) => {
            // a capped search returns its disk only: the strip search has the rest
            let c = C64::new(0.5 * (a + b), 0.0);
            let rim = o.window_height.map_or(f64::INFINITY, |h| {
                window_reach(a, b, o.cluster_tol, h) * (1.0 + 1e-9)
            });
            idx.into_iter()
                .filter(|&i| {
                    in_window(roots[i], a, b, o.cluster_tol) && (roots[i] - c).norm() <= rim
                })
                .collect()
        }
        None => {
            let sorted: Vec<C64> = idx.iter().map(|&i| roots[i]).collect();
            let p = match o.disk_radius {
                Some(r) => disk_count(&sorted, w0, r, o),
                None => {
                    let mut p = o.nev.min(idx.len());
                    while p < idx.len() && same_cluster(sorted[p - 1], sorted[p], w0, o) {
                        p += 1;
                    }
                    p
                }
            };
            idx.truncate(p);
            idx
        }
    };
    // cluster ids: group equal omegas (within tolerance)
    let mut out: Vec<(usize, usize)> = Vec::with_capacity(keep.len());
    let mut reps: Vec<C64> = Vec::new();
    for i in keep {
        let w = roots[i];
        let c = reps.iter().position(|r| {
            (r - w).norm() <= 10.0 * o.cluster_tol * r.norm().max(w.norm()) || both_zero(*r, w)
        });
        let c = c.unwrap_or_else(|| {
            reps.push(w);
            reps.len() - 1
        });
        out.push((i, c));
    }
    out
}

/// How many of `ws` (sorted by distance from `w0`) lie within `r` of it, extended over the
/// cluster the rim cuts.
fn disk_count(ws: &[C64], w0: C64, r: f64, o: &ModeOptions) -> usize {
    let mut p = ws.iter().take_while(|w| (**w - w0).norm() <= r).count();
    while p > 0 && p < ws.len() && same_cluster(ws[p - 1], ws[p], w0, o) {
        p += 1;
    }
    p
}

/// Two roots are one cluster when they coincide to the cluster tolerance (relative), or are
/// both w = 0 to 1e-7 (free modes at w = 0 are defective in the linearisation, so their
/// computed roots scatter by ~sqrt(eps)), or when they tie in distance from the target. An
/// absolute 1e-7 for all roots joined distinct slow overdamped roots (SC 4x1x2 at zeta 3,
/// rK 0.01, rD 3: 34 roots at 5.5556e-4j, 3e-6 apart relative) into one cluster.
pub(crate) fn same_cluster(a: C64, b: C64, w0: C64, o: &ModeOptions) -> bool {
    let (da, db) = ((a - w0).norm(), (b - w0).norm());
    (a - b).norm() <= o.cluster_tol * a.norm().max(b.norm())
        || both_zero(a, b)
        || (da - db).abs() <= o.cluster_tol * da.max(db).max(1e-300)
}

/// Size of the largest group of (numerically) equal values.
pub(crate) fn largest_cluster(ws: &[C64], o: &ModeOptions) -> usize {
    let mut reps: Vec<(C64, usize)> = Vec::new();
    for &w in ws {
        match reps.iter_mut().find(|(r, _)| {
            (r - w).norm() <= 10.0 * o.cluster_tol * r.norm().max(w.norm()) || both_zero(*r, w)
        }) {
            Some(e) => e.1 += 1,
            None => reps.push((w, 1)),
        }
    }
    reps.iter().map(|e| e.1).max().unwrap_or(0)
}

/// Absolute size below which computed roots count as w = 0 (see `same_cluster`).
pub const ZERO_ROOT_TOL: f64 = 1e-7;

/// Whether root w has Re w in the window [a, b], up to rounding: purely imaginary roots
/// (overdamped modes: Re w = 0 exactly) come back with Re w = +-1e-17, so on a window from 0
/// half of each cluster fell out (SC 1x3x1 at rK = 0, window 0:0.5: 19 of 32 roots), and
/// zero roots scatter by up to [`ZERO_ROOT_TOL`]. The edges are widened by `rel` |w|; a zero
/// root is inside when 0 is.
pub fn in_window(w: C64, a: f64, b: f64, rel: f64) -> bool {
    if w.norm() <= ZERO_ROOT_TOL {
        return a <= 0.0 && b >= 0.0;
    }
    // relative to the root, but no wider than the window's own scale: a root far up the
    // imaginary axis must not reach a window away from Re w = 0
    let slack = (rel * w.norm()).min(window_slack(a, b, rel));
    // an edge on the imaginary axis holds both members of a critically damped pair, which
    // split by about sqrt(eps) |w| in any direction (BCC 3x1x2 at zeta 0.05, rK 0.01, rD 0.5,
    // Q 2/3, window 0:0.5, general path: three pairs at w = 0.4j, the member of each with
    // Re w = -7e-9 left out and counted missing)
    let axis = AXIS_SLACK * w.norm();
    let (lo, hi) = (
        if a == 0.0 { slack.max(axis) } else { slack },
        if b == 0.0 { slack.max(axis) } else { slack },
    );
    w.re >= a - lo && w.re <= b + hi
}

/// How far from the window's centre the roots that [`in_window`] counts in can lie, when the
/// highest of them is at Im w = `im_max`: the wanted disk must reach that far.
pub(crate) fn window_reach(a: f64, b: f64, rel: f64, im_max: f64) -> f64 {
    window_half_width(a, b, rel, im_max).hypot(im_max)
}

/// Half the width of the strip [`in_window`] counts in, up to height `im_max` (its edges'
/// slack included).
pub(crate) fn window_half_width(a: f64, b: f64, rel: f64, im_max: f64) -> f64 {
    let mut edge = window_slack(a, b, rel);
    if a == 0.0 || b == 0.0 {
        edge = edge.max(AXIS_SLACK * a.abs().max(b.abs()).hypot(im_max));
    }
    0.5 * (b - a) + edge
}

/// Relative slack of a window edge on the imaginary axis (see [`in_window`]): the coalescing
/// limit of `validate` (`analysis::validate::COALESCING_TOL`).
const AXIS_SLACK: f64 = 1e-7;

/// The widest slack [`in_window`] gives an edge: the wanted disk of a window reaches that
/// far too, so that every root the selection counts in has converged. Without it a cluster on
/// the edge was cut: SC 4x2x2 at zeta 1e-6, rK 0, rD 1, window 2:2.05 has a triple root at
/// Re w = 2 - 3.6e-11 (inside by the slack), outside the wanted disk by 1.4e-9 relative; one
/// member converged anyway and was returned, two were missing.
fn window_slack(a: f64, b: f64, rel: f64) -> f64 {
    rel * a.abs().max(b.abs()).max(b - a)
}

/// Both roots are w = 0 to [`ZERO_ROOT_TOL`]: one cluster, although two of them scattered
/// on opposite sides of 0 can be further apart than the tolerance.
fn both_zero(a: C64, b: C64) -> bool {
    a.norm() <= ZERO_ROOT_TOL && b.norm() <= ZERO_ROOT_TOL
}

/// A real vector (a rigid translation) as a complex one.
fn to_complex(t: &[f64]) -> Vec<C64> {
    t.iter().map(|&v| C64::new(v, 0.0)).collect()
}

pub(crate) fn per_sphere(x: &[C64]) -> Vec<[C64; 6]> {
    let nrm = x
        .iter()
        .map(|v| v.norm_sqr())
        .sum::<f64>()
        .sqrt()
        .max(f64::MIN_POSITIVE);
    x.chunks(6)
        .map(|c| {
            let mut o = [C64::new(0.0, 0.0); 6];
            for i in 0..6 {
                o[i] = c[i] / nrm;
            }
            o
        })
        .collect()
}

/// All 2n roots by the dense companion linearisation (blocks up to a few thousand DOF).
pub fn dense_roots(mat: &Matrices) -> Result<Vec<(C64, Vec<C64>)>> {
    let (k, d) = mat.dense();
    let pairs = crate::qep::linearize::companion_eig_complex(&mat.mass, &d, &k)?;
    Ok(pairs
        .into_iter()
        .map(|(l, x)| (omega_from_lambda(l), x))
        .collect())
}

/// Rows per task of [`apply_block`].
const APPLY_ROWS: usize = 96;

/// y = A X for a real symmetric pattern matrix (values `val`) and a complex block X:
/// row-parallel over a row-major copy of X (as 2 r reals per row), so each stored entry meets
/// all columns at once; each task's rows are accumulated in a small scratch and written into Y
/// (one tall temporary less: fresh tall blocks are page faults).
fn apply_block(mat: &Matrices, val: &[f64], x: MatRef<'_, c64>) -> Mat<c64> {
    let n = mat.n;
    let r = x.ncols();
    let r2 = 2 * r;
    let mut xt = vec![0.0f64; n * r2];
    xt.par_chunks_mut(r2.max(1))
        .enumerate()
        .for_each(|(i, row)| {
            for j in 0..r {
                let v = x[(i, j)];
                row[2 * j] = v.re;
                row[2 * j + 1] = v.im;
            }
        });
    let mut y = Mat::<c64>::zeros(n, r);
    y.as_mut()
        .par_row_chunks_mut(APPLY_ROWS)
        .enumerate()
        .for_each(|(t, mut rows)| {
            let i0 = t * APPLY_ROWS;
            let mut acc = vec![0.0f64; rows.nrows() * r2];
            let p = RowsTimes {
                mat,
                val,
                xt: &xt,
                r2,
                i0,
            };
            sparse_rows_times(p, &mut acc);
            for k in 0..rows.nrows() {
                for j in 0..r {
                    rows[(k, j)] = c64::new(acc[k * r2 + 2 * j], acc[k * r2 + 2 * j + 1]);
                }
            }
        });
    y
}

/// A X for a block of rows: A's pattern `mat` with values `val`, X row-major as `r2` reals
/// per row in `xt`, rows from `i0`.
#[derive(Clone, Copy)]
struct RowsTimes<'a> {
    mat: &'a Matrices,
    val: &'a [f64],
    xt: &'a [f64],
    r2: usize,
    i0: usize,
}

/// The rows of `p` into `acc` (row-major, `r2` reals per row), with the widest vector
/// instructions the CPU has: the loop is the same, compiled for AVX-512 or AVX2 where they are
/// detected at run time (the portable build has SSE2 only, two reals per instruction).
/// Additions in the same order everywhere, so the results are identical.
fn sparse_rows_times(p: RowsTimes<'_>, acc: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (detected just above)
            return unsafe { sparse_rows_times_avx512(p, acc) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (detected just above)
            return unsafe { sparse_rows_times_avx2(p, acc) };
        }
    }
    sparse_rows_times_portable(p, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn sparse_rows_times_avx512(p: RowsTimes<'_>, acc: &mut [f64]) {
    sparse_rows_times_portable(p, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sparse_rows_times_avx2(p: RowsTimes<'_>, acc: &mut [f64]) {
    sparse_rows_times_portable(p, acc)
}

/// Reals of a row handled at once in [`sparse_rows_times_portable`]: a chunk's sums stay in
/// registers over all the row's entries (two AVX-512 registers).
const APPLY_LANES: usize = 16;

#[inline(always)]
fn sparse_rows_times_portable(p: RowsTimes<'_>, acc: &mut [f64]) {
    let RowsTimes {
        mat,
        val,
        xt,
        r2,
        i0,
    } = p;
    for (k, out) in acc.chunks_exact_mut(r2.max(1)).enumerate() {
        let i = i0 + k;
        let entries = mat.col_ptr[i]..mat.col_ptr[i + 1];
        let mut c = 0;
        while c + APPLY_LANES <= r2 {
            let mut s = [0.0f64; APPLY_LANES];
            for idx in entries.clone() {
                let a = val[idx];
                let at = mat.row_idx[idx] * r2 + c;
                let src = &xt[at..at + APPLY_LANES];
                for t in 0..APPLY_LANES {
                    s[t] += a * src[t];
                }
            }
            out[c..c + APPLY_LANES].copy_from_slice(&s);
            c += APPLY_LANES;
        }
        if c < r2 {
            let rest = &mut out[c..];
            rest.fill(0.0);
            for idx in entries {
                let a = val[idx];
                let at = mat.row_idx[idx] * r2 + c;
                for (o, v) in rest.iter_mut().zip(&xt[at..at + r2 - c]) {
                    *o += a * v;
                }
            }
        }
    }
}

/// Largest block a stagnating iteration may grow to: [`AUTO_MAX_BLOCK`] unless the user set
/// the block.
fn max_block(o: &ModeOptions, b: usize) -> usize {
    if o.block.is_some() {
        b
    } else {
        AUTO_MAX_BLOCK.max(b)
    }
}

/// The block a stagnating iteration grows to by default: twice the largest default block,
/// the order of the cubic point group (FCC 6^3 periodic at rK = 0, target 1, nev 20: error
/// after 300 restarts, 49 s, with block 24; 7.5 s with 48).
const AUTO_MAX_BLOCK: usize = 48;

/// Default block size: one more than the largest cluster expected, where it is known (within
/// [8, 48]: no cluster then fills the block, which would call for a verification restart that
/// finds the guard again from a fresh block), else the largest cluster the symmetry allows
/// (within [4, 24]; larger clusters are completed by the verification).
fn default_block(o: &ModeOptions) -> usize {
    o.block.unwrap_or(match o.expected_cluster {
        Some(c) => (c + 1).clamp(MIN_PREDICTED_BLOCK, AUTO_MAX_BLOCK),
        None => o.max_cluster.clamp(4, 24),
    })
}

/// Default subspace: max(2 want + 4 b, 12 b, 120), and at least 200 for blocks of up to 12
/// columns, whose applications each add little to the space: at 120 they restart often and
/// stagnate on dense spectra (FCC free 16^3, block 8: 4,088 columns and 71 restarts at 120,
/// 1,056 and 9 at 200; free 12^3: 728 against 480). A long cycle no longer overshoots, since
/// convergence is checked between restarts (`PEEK_RATIO` in `qep::shift_invert`): FCC
/// periodic 8^3, 10^3, 12^3 with block 24 (the benchmark) took 600, 624, 696 columns at 6 b
/// without the checks, 576, 552, 672 with them, 480, 480, 576 at 8 b and 384, 408, 504 at
/// 12 b. 12 b since session 11, whose cheaper solves and in-place restarts made the longer
/// cycle pay (alternated runs): iteration 2.18-2.36 s against 2.41-2.62 s on 8^3 (peak
/// 422-423 MB against 373-374 MB), 4.95-5.28 s against 5.22-5.84 s on 10^3 (923-931
/// against 896-901 MB), 11.4-12.1 s against 11.6-11.8 s on 12^3, neutral there (the same
/// 1,861 MB peak, the factorisation's).
fn default_max_dim(o: &ModeOptions, b: usize, want: usize) -> usize {
    o.max_dim.unwrap_or(default_subspace(b, want))
}

/// The default Krylov subspace for block `b` and `want` wanted values (see
/// `default_max_dim`); also what the scene runner's memory estimate assumes.
pub fn default_subspace(b: usize, want: usize) -> usize {
    let floor = if b <= 12 { 200 } else { 120 };
    (2 * want + 4 * b).max(12 * b).max(floor)
}

/// Relative residual of one test solve: large or non-finite means Q(s) is (nearly) singular.
/// Entry i of a pseudo-random test vector in [-0.5, 0.5) (a hash of i and `salt`): it has a
/// component along every eigenvector, so a test solve at a shift on an eigenvalue blows up.
/// A patterned vector did not (SC 3x2x2 at zeta 0, rK 2, target 4, where w = 4 is an exact
/// root: the near-singular factor passed the test and the other modes came back at backward
/// errors of 3e-4).
fn probe(i: usize, salt: u64) -> f64 {
    let mut x = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ salt.wrapping_mul(0xD6E8_FEB8_6659_FD93);
    x ^= x >> 30;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^= x >> 31;
    (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

fn solve_is_sound<T: faer::traits::ComplexField>(
    solve: impl Fn(&mut Mat<T>),
    apply: impl Fn(&Mat<T>) -> Mat<T>,
    rhs: Mat<T>,
    norm: impl Fn(&Mat<T>) -> f64,
    a_norm: f64,
) -> bool {
    let mut x = rhs.clone();
    solve(&mut x);
    let nx = norm(&x);
    if !nx.is_finite() {
        return false;
    }
    let r = apply(&x) - &rhs;
    let nb = norm(&rhs);
    norm(&r) <= 1e-8 * nb && a_norm * nx <= 1e13 * nb
}

/// Damped modes of the block near the target (or in the window).
pub fn solve_modes(
    mat: &Matrices,
    o: &ModeOptions,
    mut log: impl FnMut(&str),
) -> Result<ModeSolution> {
    check_options(mat, o)?;
    // a window's wanted set is a disk about its centre, so the shift goes there: a target
    // far from the window (BCC 4x1x2, window 0:0.05, target 5) ordered the Ritz values away
    // from the window and returned the first converged ones, 6 of its 12 roots
    let centred;
    let mut window_note = None;
    let o = match o.window {
        Some((a, b)) if o.target != 0.5 * (a + b) => {
            window_note = Some(format!(
                "with a window the shift is the window's centre, what = {}: the target {} is \
                 not used",
                0.5 * (a + b),
                o.target
            ));
            centred = ModeOptions {
                target: 0.5 * (a + b),
                ..o.clone()
            };
            &centred
        }
        _ => o,
    };
    if let Some(m) = &window_note {
        log(m);
    }
    // a known spectrum caps a large block's window search where its disk would hold too
    // many roots: the strip search reaches the ones above (see `strip`)
    let capped;
    let o = match (o.window, &o.spectrum) {
        (Some((a, b)), Some(spec))
            if !o.dense && o.window_height.is_none() && 2 * mat.n > WHOLE_SPACE_WINDOW =>
        {
            match strip::main_height(&spec.0, a, b, o.cluster_tol) {
                Some(h) => {
                    capped = ModeOptions {
                        window_height: Some(h),
                        ..o.clone()
                    };
                    &capped
                }
                None => o,
            }
        }
        _ => o,
    };
    let use_dense = o.dense;
    if use_dense {
        if mat.n > 6000 {
            return Err(Error::invalid(
                "dense",
                mat.n,
                "the dense path is for blocks up to a few thousand DOF",
            ));
        }
        let mut sol = solve_dense(mat, o)?;
        sol.messages.extend(window_note);
        return Ok(sol);
    }
    // Ritz values of a degenerate cluster agree only to about the tolerance: grouping them
    // at the fixed 1e-8 would cut clusters at a loose tolerance (FCC 4^3, tol 1e-4, nev 20:
    // 12 members of a 12-fold cluster missing), so clusters are grouped at 10 tol or wider
    let grouped;
    let o = if 10.0 * o.tol > o.cluster_tol {
        grouped = ModeOptions {
            cluster_tol: 10.0 * o.tol,
            ..o.clone()
        };
        &grouped
    } else {
        o
    };
    let mut sol = match solve_sparse(mat, o, &mut log) {
        // a small block whose restarted iteration fails (a near-tie of dozens of slow
        // overdamped roots at the wanted set's edge: FCC 3x2x1 at zeta 0.3, rK 0.3, rD 3,
        // target 1, nev 8, after 300 restarts) is solved in the whole Krylov space, where the
        // Rayleigh-Ritz step is exact
        Err(Error::Numerical(e))
            if e.contains("did not converge") && whole_space_allowed(mat, o, WHOLE_SPACE_RETRY) =>
        {
            let m = format!(
                "the restarted iteration did not converge ({e}); the block is small, so it \
                 was repeated in the whole space (subspace {})",
                2 * mat.n
            );
            solve_whole_space(mat, o, Vec::new(), m, &mut log)?
        }
        // a block too large for the automatic whole-space retry may still afford it: say
        // what it costs (FCC 4^3 at zeta 0.3, rK 0.01, rD 3, target 0.1: 0 of 26 converged
        // after 300 restarts, and `--max-dim 3072` solves it completely in 64 s)
        Err(Error::Numerical(e))
            if e.contains("did not converge") && o.max_dim.is_none_or(|d| d < 2 * mat.n) =>
        {
            let dim = 2 * mat.n;
            let gb = (dim * dim * 16) as f64 / 1e9;
            return Err(Error::Numerical(format!(
                "{e}. The whole Krylov space of this block, where the Rayleigh-Ritz step is \
                 exact, is --max-dim {dim} (its basis about {gb:.2} GB, and a dense \
                 eigenproblem of that size)"
            )));
        }
        r => r?,
    };
    // simple zeros (K U = 0 with D U != 0: rK = 0 leaves the rotations without stiffness)
    // tie with the slow overdamped roots around them, and a cluster of them as large as the
    // block was cut although the verification restart found no more (BCC 3x3x2 at zeta 1,
    // rK = 0, rD = 0.5, target 0.5: 24 of 109 returned): a small block goes to the whole space
    let simple_zeros = sol
        .modes
        .iter()
        .filter(|m| m.omega.norm() != 0.0 && m.omega.norm() <= ZERO_ROOT_TOL)
        .count();
    if simple_zeros >= sol.block.max(1)
        && sol.path == ModePath::ShiftInvertQep
        && sol.max_dim < 2 * mat.n
        && whole_space_allowed(mat, o, WHOLE_SPACE_RETRY)
    {
        let m = format!(
            "{simple_zeros} simple roots w = 0 (K U = 0, D U != 0) filled the Krylov block, so \
             their cluster may be cut; the block is small, so it was solved in the whole space \
             (subspace {})",
            2 * mat.n
        );
        sol = solve_whole_space(mat, o, Vec::new(), m, &mut log)?;
    }
    // say what the options mean for the answer, rather than leave it implicit
    sol.messages.extend(window_note);
    if let Some((a, b)) = o.window {
        // the searched disk about the window's centre reaches as high up the strip as the
        // roots it found; more heavily damped roots above it are not seen (BCC 4x2x3 at zeta
        // 0.01, rK 0.01, rD 1, Q 0.1, window 0.3:0.35: four roots at Im w = 0.886 behind 233
        // nearer ones). The damping bounds how high they can be: a small block is then solved
        // in the whole space, a larger one says so
        let reached = |sol: &ModeSolution| {
            sol.modes
                .iter()
                .map(|m| m.omega.im.abs())
                .fold(0.0, f64::max)
        };
        let dmax = mat.damping_bound();
        let bound = if a <= 0.0 && b >= 0.0 {
            dmax
        } else {
            0.5 * dmax
        };
        let short = |sol: &ModeSolution| bound > reached(sol) * (1.0 + 1e-6) + 1e-12;
        let spectrum = o.spectrum.as_ref().filter(|_| sol.max_dim < 2 * mat.n);
        if let (Some(spec), false) = (
            spectrum,
            short(&sol) && whole_space_allowed(mat, o, WHOLE_SPACE_WINDOW),
        ) {
            let covered = window_reach(a, b, o.cluster_tol, reached(&sol));
            let disks = strip::plan(&spec.0, a, b, o, covered);
            let predicted = spec
                .0
                .iter()
                .filter(|w| in_window(**w, a, b, o.cluster_tol))
                .count();
            if !disks.is_empty() {
                sol = strip::search_planned(mat, o, sol, covered, &disks, &mut log)?;
            }
            if sol.modes.len() != predicted {
                let m = format!(
                    "the unit cell at the block's allowed wave vectors puts {predicted} roots in \
                     the window; {} were found",
                    sol.modes.len()
                );
                log(&m);
                sol.messages.push(m);
            }
        } else if short(&sol)
            && sol.max_dim < 2 * mat.n
            && whole_space_allowed(mat, o, WHOLE_SPACE_WINDOW)
        {
            let m = format!(
                "the window's search reached Im w = {:.3e}, and the damping allows roots in the \
                 window up to Im w = {bound:.3e}: the block is small, so it was solved in the \
                 whole space (subspace {})",
                reached(&sol),
                2 * mat.n
            );
            let notes = std::mem::take(&mut sol.messages);
            sol = solve_whole_space(mat, o, notes, m, &mut log)?;
        } else if short(&sol) && sol.max_dim < 2 * mat.n {
            let tight = strip::height_bound(mat, a, b, bound);
            if tight > reached(&sol) * (1.0 + 1e-6) + 1e-12 {
                let covered = window_reach(a, b, o.cluster_tol, reached(&sol));
                sol = strip::search_adaptive(mat, o, sol, covered, tight, &mut log)?;
            }
        }
    }
    if o.window.is_some() {
        let m = "a window was given: every mode with Re w in it is returned, nev is not used"
            .to_string();
        log(&m);
        sol.messages.push(m);
    }
    let bound = mat.root_bound();
    if o.window.is_none() && o.target.abs() > bound {
        let m = format!(
            "the target {} lies beyond every root of the block (|w| <= {bound:.4}, a Gershgorin \
             bound): from so far away the shift-inverted operator barely separates the roots, \
             so they converge slowly and less accurately (see the backward errors); a target \
             inside [-{bound:.4}, {bound:.4}] converges better",
            o.target
        );
        log(&m);
        sol.messages.push(m);
    }
    let worst = sol
        .modes
        .iter()
        .map(|m| m.backward_error)
        .fold(0.0, f64::max);
    if worst > 1e-8 && o.tol <= 1e-6 {
        let m = format!(
            "some modes converged only to a backward error of {worst:.1e} (at tol {:.0e}): \
             their frequencies are good to about that relative size, not to the tolerance's",
            o.tol
        );
        log(&m);
        sol.messages.push(m);
    }
    if o.tol > 1e-6 {
        let m = format!(
            "tol = {:.0e} is loose: modes are accurate to about tol^2 (Hermitian) or tol (general damping), and values within {:.0e} (relative) of each other are grouped as one cluster and returned together",
            o.tol, o.cluster_tol
        );
        log(&m);
        sol.messages.push(m);
    }
    Ok(sol)
}

/// Blocks of at most this many roots solve a window in the whole space when its search may
/// have stopped short of heavily damped roots (a few seconds at most).
const WHOLE_SPACE_WINDOW: usize = 1200;

/// Blocks of at most this many roots (2 x DOF) retry a failed iteration in the whole space.
pub const WHOLE_SPACE_RETRY: usize = 2400;

/// Whether a block of 2n roots may be solved in the whole Krylov space: at most `limit` roots,
/// and no subspace size of the user's that already says otherwise.
fn whole_space_allowed(mat: &Matrices, o: &ModeOptions, limit: usize) -> bool {
    2 * mat.n <= limit && o.max_dim.is_none_or(|d| d < 2 * mat.n)
}

/// The sparse solve in the whole Krylov space (its Rayleigh-Ritz step exact), after the
/// notes of the earlier round (`notes`) and with `why` among the messages.
fn solve_whole_space(
    mat: &Matrices,
    o: &ModeOptions,
    notes: Vec<String>,
    why: String,
    log: &mut dyn FnMut(&str),
) -> Result<ModeSolution> {
    log(&why);
    let whole = ModeOptions {
        max_dim: Some(2 * mat.n),
        window_height: None,
        ..o.clone()
    };
    let mut sol = solve_sparse(mat, &whole, log)?;
    sol.messages.splice(0..0, notes.into_iter().chain([why]));
    Ok(sol)
}

/// The sparse paths: proportional (real symmetric Lanczos) where it applies, else the QEP.
fn solve_sparse(
    mat: &Matrices,
    o: &ModeOptions,
    log: &mut dyn FnMut(&str),
) -> Result<ModeSolution> {
    match o.proportional {
        Some(c) if !o.general => match solve_proportional(mat, o, c, log) {
            Err(Error::Numerical(m))
                if m == POLE && whole_space_allowed(mat, o, WHOLE_SPACE_RETRY) =>
            {
                // a small block: every mu of the real symmetric problem, each mapped to its
                // two roots exactly (FCC 2x1x1 at zeta 0.3, rK = rD = 1, target 0.2: the slow
                // roots purely imaginary and backward errors at most 1.4e-16, where the
                // general path gives Re w of 1e-15 and 4.5e-16)
                let m = format!(
                    "the wanted roots reach w = {:.4}j, the limit of the slow roots of heavily \
                     overdamped modes (w = j / c for D = c K), where no shift bounds the wanted \
                     set: the block is small, so every mu of (K, M) was computed (subspace {})",
                    1.0 / c,
                    mat.n
                );
                log(&m);
                let whole = ModeOptions {
                    max_dim: Some(mat.n),
                    ..o.clone()
                };
                let mut sol = solve_proportional(mat, &whole, c, log)?;
                sol.messages.insert(0, m);
                Ok(sol)
            }
            Err(Error::Numerical(m)) if m == POLE => {
                let mut sol = solve_qep(mat, o, log)?;
                let m = format!(
                    "the wanted roots reach w = {:.4}j, the limit of the slow roots of heavily \
                     overdamped modes (w = j / c for D = c K), which the proportional path \
                     cannot bound: the general path ran instead",
                    1.0 / c
                );
                log(&m);
                sol.messages.insert(0, m);
                Ok(sol)
            }
            r => r,
        },
        _ => solve_qep(mat, o, log),
    }
}

fn solve_dense(mat: &Matrices, o: &ModeOptions) -> Result<ModeSolution> {
    let t = Instant::now();
    let roots = dense_roots(mat)?;
    let it = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let ws: Vec<C64> = roots.iter().map(|r| r.0).collect();
    let modes = select(&ws, o)
        .into_iter()
        .map(|(i, c)| FiniteMode {
            omega: roots[i].0,
            backward_error: mat.backward_error(roots[i].0, &roots[i].1),
            vector: per_sphere(&roots[i].1),
            cluster: c,
        })
        .collect();
    Ok(ModeSolution {
        modes,
        path: ModePath::Dense,
        shift: o.target_c(),
        timings: Timings {
            factorization: 0.0,
            iteration: it,
            operator: 0.0,
            orthogonalization: 0.0,
            postprocess: t.elapsed().as_secs_f64(),
        },
        messages: vec![],
        applications: 0,
        block_applications: 0,
        restarts: 0,
        block: 0,
        max_dim: 2 * mat.n,
    })
}

/// How many leading Ritz values (sorted by decreasing |theta|) must converge, given their
/// frequencies: the wanted set, extended over its boundary cluster, plus one guard.
/// The proportional path gives up with this (caught by [`solve_modes`], which runs the
/// general path) when its wanted disk holds the pole w = j / c of mu(w).
const POLE: &str = "the wanted disk holds the overdamped limit w = j / c: general path";

/// Wanted roots above which a set counts as wide for a block of n DOF (2n roots).
fn wide_set(n: usize) -> usize {
    100.max(n / 4)
}

/// The note for a wide wanted set: restarted Krylov iterations are slow for it.
fn wide_note(n: usize, wanted: usize) -> String {
    format!(
        "the wanted set holds at least {wanted} of the block's {} roots: restarted Krylov \
         iterations are slow for so wide a set (FCC 3^3 periodic, window 0:100: 261 s); ask for \
         fewer modes or a narrower window, or on a small block use --dense, which computes every \
         root at once (4 s there) but with less accurate vectors inside degenerate clusters",
        2 * n
    )
}

/// Safety factor on the guard's gap: the guard's residual (relative to |theta|) bounds the
/// error of its distance from the shift relative to that distance, up to the condition
/// number of the eigenvalue; a quarter of the gap allows a condition number of 4. (A guard
/// inside a tight group of distinct roots has a Ritz vector that mixes them, and its
/// residual stagnates near the group's spread: 4e-4 against a gap of 2.8e-3 in the case of
/// [`guard_tol`], where a tenth of the gap was never reached.)
const GUARD_GAP_FRACTION: f64 = 0.25;

/// The guard need not converge further than this, whatever its gap: at this residual the
/// Krylov space has resolved the spectrum out to the guard.
const GUARD_TOL_MAX: f64 = 1e-3;

/// The residual the guard must reach to prove that it lies beyond the wanted radius `d_w`
/// (its Ritz value is at distance `d_g`): a fraction of the relative gap 1 - d_w / d_g.
/// Before, the guard had to converge to the tolerance like a wanted value, which inside a
/// near-tie it may never do (FCC 3x2x2, periodic, free, periodic, zeta 1, rK 0.3, rD 0.5,
/// target 4, nev 8: the guard was one of many slow overdamped roots near w = 0.3025j, 0.28 %
/// further than the zeros at the wanted radius, and 300 restarts did not converge it).
/// A guard nearer than this (relative) to the wanted radius converges fully: it may be
/// selected as a tie, and the gap it proves is below what a loose Ritz value resolves.
const GUARD_MIN_GAP: f64 = 1e-6;

fn guard_tol(d_w: f64, d_g: f64) -> f64 {
    let gap = 1.0 - d_w / d_g;
    if d_g.is_finite() && gap > GUARD_MIN_GAP {
        (GUARD_GAP_FRACTION * gap).min(GUARD_TOL_MAX)
    } else {
        0.0
    }
}

/// The iteration's progress line (every 0.5 s, at the first and the last restart) and, once,
/// the note on a wide wanted set (`roots_per_value` roots per Ritz value).
/// What progress reports remember between Krylov steps.
struct ProgressState {
    /// When the last line was logged.
    last: Instant,
    /// The wide-set note was given.
    wide: bool,
    /// The block size last reported.
    block: usize,
}

impl ProgressState {
    fn new(block: usize) -> Self {
        Self {
            last: Instant::now(),
            wide: false,
            block,
        }
    }
}

fn report_progress(
    p: &KrylovProgress,
    roots_per_value: usize,
    n: usize,
    state: &mut ProgressState,
    messages: &mut Vec<String>,
    log: &mut dyn FnMut(&str),
) {
    if p.block > state.block {
        state.block = p.block;
        let m = format!(
            "no new mode converged in {STALL_RESTARTS} restarts (a group of close clusters \
             larger than the block): block grown to {}",
            p.block
        );
        log(&m);
        messages.push(m);
    }
    if !state.wide && roots_per_value * p.wanted > wide_set(n) {
        let m = wide_note(n, roots_per_value * p.wanted);
        log(&m);
        state.wide = true;
        messages.push(m);
    }
    if state.last.elapsed().as_secs_f64() > 0.5 || p.converged >= p.wanted || p.restart == 0 {
        log(&format!(
            "restart {}: {}/{} converged, {} applications, subspace {}",
            p.restart, p.converged, p.wanted, p.applications, p.subspace
        ));
        state.last = Instant::now();
    }
}

/// Leading Ritz values (ws, nearest the target first) that must converge: the wanted set,
/// extended over the cluster it cuts, and one guard, which needs only to prove its gap
/// ([`guard_tol`]). `zeros` deflated exact roots w = 0 take part in the final selection:
/// where they and the roots nearer the target than 0 fill the wanted set, only those nearer
/// ones (and the guard) are needed.
fn required_count(ws: &[C64], o: &ModeOptions, zeros: usize) -> Wanted {
    let w0 = o.target_c();
    match o.window {
        Some((a, b)) => {
            let c = C64::new(0.5 * (a + b), 0.0);
            let im_max = ws
                .iter()
                .filter(|w| in_window(**w, a, b, o.cluster_tol))
                .map(|w| w.im.abs())
                .fold(0.0, f64::max)
                .min(o.window_height.unwrap_or(f64::INFINITY));
            let reach = window_reach(a, b, o.cluster_tol, im_max) * (1.0 + 1e-9);
            let last = ws.iter().rposition(|w| (w - c).norm() <= reach);
            match last {
                // nothing within reach: the nearest value is the guard, which only has to
                // prove the empty disk (a strict one may sit in a pack of near-ties that never
                // converges: FCC 4x4x5 at zeta 1, rK 1, rD 2.704, Q 1.858, window
                // 1.013:1.178, which holds no root, failed after 300 restarts, 80 s)
                None => Wanted {
                    count: 1,
                    guard_tol: ws.first().map_or(0.0, |g| guard_tol(reach, (g - c).norm())),
                },
                Some(l) => Wanted {
                    count: l + 2,
                    guard_tol: ws
                        .get(l + 1)
                        .map_or(0.0, |g| guard_tol(reach, (g - c).norm())),
                },
            }
        }
        None if o.disk_radius.is_some() => {
            let r = o.disk_radius.unwrap_or(0.0);
            let p = disk_count(ws, w0, r, o);
            Wanted {
                count: p + 1,
                guard_tol: ws.get(p).map_or(0.0, |g| guard_tol(r, (g - w0).norm())),
            }
        }
        None => {
            let dist = |w: &C64| (w - w0).norm();
            let mut nev = o.nev;
            // the wanted radius where the zeros complete the wanted set
            let mut zero_radius = None;
            if zeros > 0 && w0 != C64::new(0.0, 0.0) {
                let d0 = w0.norm();
                let near = ws.iter().take_while(|w| dist(w) < d0).count();
                // the nev nearest overall: the Ritz roots nearer than 0, then the zeros, then
                // the Ritz roots beyond
                nev = if near >= o.nev {
                    o.nev
                } else if near + zeros >= o.nev {
                    zero_radius = Some(d0);
                    near.max(1)
                } else {
                    o.nev - zeros
                };
            }
            let mut p = nev.min(ws.len().max(1));
            while p < ws.len() && same_cluster(ws[p - 1], ws[p], w0, o) {
                p += 1;
            }
            if let Some(d0) = zero_radius {
                // roots as far from the target as the zeros tie with them and are selected
                // (BCC 4x3x4 at zeta 3, rK 0.3, rD 0, target 0.5, nev 16: the four roots at
                // w = 1 tie with the twelve zeros; one came back, as the guard)
                while p < ws.len() && (dist(&ws[p]) - d0).abs() <= o.cluster_tol * d0 {
                    p += 1;
                }
            }
            let d_w = ws
                .get(p - 1)
                .map(dist)
                .unwrap_or(0.0)
                .max(zero_radius.unwrap_or(0.0));
            Wanted {
                count: p + 1,
                guard_tol: ws.get(p).map_or(0.0, |g| guard_tol(d_w, dist(g))),
            }
        }
    }
}

pub(crate) fn solve_qep(
    mat: &Matrices,
    o: &ModeOptions,
    log: &mut dyn FnMut(&str),
) -> Result<ModeSolution> {
    let n = mat.n;
    let mut messages = Vec::new();
    let (nm, nd, nk) = mat.norms();
    let t = Instant::now();
    let scale = o.target_c().norm().max(0.1);
    let mut w_shift = o.target_c();
    if w_shift == C64::new(0.0, 0.0) {
        // K is singular for every block with rigid-body or mechanism modes
        w_shift = C64::new(0.0, -1e-2 * scale);
        let m = format!(
            "target 0: K is singular (rigid-body modes); shifted to what = {:+e}j (below the \
             real axis, where Q is never singular)",
            w_shift.im
        );
        log(&m);
        messages.push(m);
    }
    let mut attempt = 0;
    let mut ord = None;
    let lu = loop {
        let s = lambda_from_omega(w_shift);
        let a_norm = s.norm_sqr() * nm + s.norm() * nd + nk;
        let ok = match Factor::new(o.factorization, mat, mat.pencil_values(s), &mut ord) {
            Some(lu) => {
                let rhs = Mat::<c64>::from_fn(n, 1, |i, _| c64::new(probe(i, 1), probe(i, 2)));
                let sound = solve_is_sound(
                    |x: &mut Mat<c64>| lu.solve_in_place(x.as_mut()),
                    |x: &Mat<c64>| {
                        let xs: Vec<C64> = (0..n)
                            .map(|i| C64::new(x[(i, 0)].re, x[(i, 0)].im))
                            .collect();
                        let y = mat.apply_pencil(s, &xs);
                        Mat::from_fn(n, 1, |i, _| c64::new(y[i].re, y[i].im))
                    },
                    rhs,
                    |m: &Mat<c64>| m.norm_l2(),
                    a_norm,
                );
                if sound {
                    Some(lu)
                } else {
                    None
                }
            }
            None => None,
        };
        if let Some(lu) = ok {
            break lu;
        }
        attempt += 1;
        if attempt > 4 {
            return Err(Error::Numerical(format!(
                "Q(s) stays singular near the target {}",
                o.target_c()
            )));
        }
        let new = w_shift - C64::new(0.0, 1e-3 * scale * 10f64.powi(attempt - 1));
        let m = format!(
            "Q(s) is singular at what = {:.6e}{:+.6e}j (the target is an eigenvalue); shifted to \
             {:.6e}{:+.6e}j",
            w_shift.re, w_shift.im, new.re, new.im
        );
        log(&m);
        messages.push(m);
        w_shift = new;
    };
    let s = lambda_from_omega(w_shift);
    let factorization = t.elapsed().as_secs_f64();
    log(&format!(
        "factorised Q(s), n = {n}, in {factorization:.2} s"
    ));
    // the rigid-body modes (K U = D U = 0) are defective double roots w = 0; other such
    // zero modes (mechanisms: free BCC and SC surfaces, the BCC H-point counter-rotation)
    // are found only if the first round's wanted set reaches w = 0, by the real symmetric
    // problem of K + D, and the iteration is repeated with them deflated too
    // the reduced linearisation keeps v = lambda u off the structural DOFs, so the deflated
    // vectors must vanish there (free blocks' rigid rotations and rotation-only mechanisms do
    // not: those rounds keep the full linearisation). The isolated DOFs leave the QEP
    // altogether, and K and D do not see them, so the rigid-body modes are deflated less their
    // components there (SC 2x4x2 at rK = rD = 0, zeta 1e-6, window 0:0.5, `--general`: with
    // whole rigid rotations beside mechanisms zero off those DOFs the deflated set was not
    // M-orthonormal, and every root of the window came back missing)
    let structural = mat.structural_zeros();
    let isolated = mat.isolated_dofs();
    let rigid_whole = mat.rigid_modes();
    let label = rigid_description(&rigid_whole, 0);
    let rigid = off_dofs(rigid_whole.clone(), &isolated, &mat.mass);
    // a null vector that lives on the structural DOFs alone (the BCC H-point counter-rotation
    // at kt = 0) is a simple zero of the reduced pencil, [U; 0], whose M-orthogonal
    // complement is invariant too (U^T Q(s) = s^2 U^T M), so it is deflated there and the
    // round keeps the reduced pencil (BCC 3x1x2 at zeta 1e-6, rK 0, rD 0.1, target 0.1: in
    // the full linearisation the 33 structural zeros, 1e-6 from their decay roots, came back
    // scattered by 1e-10 and the decay roots 1e-3 off)
    // null vectors of K beyond the structural DOFs (simple cubic's sliding lines, the BCC
    // zone-edge shear at kt = 0): simple zeros 1e-6 from their decay roots at zeta 1e-6,
    // nearly defective pairs in the linearisation unless removed with the structural ones.
    // Only under light damping: further apart the pairs are well conditioned, and the solve
    // would cost time (FCC 6^3 at zeta 0.05, rK 0, target 1: 1.4 s of 18.6). The null
    // vectors' decay roots are set by the translations' damping as much as the rotations'
    // (BCC 2x2x2 at zeta 1e-6, rD 3, Q 0.1: 4.8e-5 where the rotations' are 4.8e-4)
    let extra = if structural.is_empty() || !lightly_damped(mat, 0..n, 1e-3) {
        Vec::new()
    } else {
        stiffness_null(mat, o, log)?
    };
    let reduced = |null: &[Vec<f64>]| -> (Vec<Vec<f64>>, Removed<'_>) {
        let with_extra = Removed {
            simple: &structural,
            isolated: &isolated,
            extra: &extra,
        };
        let without = Removed {
            extra: &[],
            ..with_extra
        };
        for removed in [with_extra, without] {
            if let Some(clean) = fit_reduced(mat, null, &removed) {
                return (clean, removed);
            }
        }
        (null.to_vec(), Removed::default())
    };
    // one Krylov round on this factorisation with `null` deflated
    let round = |o: &ModeOptions,
                 null: &[Vec<f64>],
                 label: &str,
                 messages: &mut Vec<String>,
                 log: &mut dyn FnMut(&str)| {
        let (null, removed) = reduced(null);
        iterate_qep(mat, o, &lu, s, &null, removed, label, messages, log)
    };
    let mut round_messages = Vec::new();
    let mut r = match round(o, &rigid, &label, &mut round_messages, log) {
        Ok(r) => r,
        Err(Error::Numerical(e)) => {
            // a wanted set that ends just short of w = 0 needs its guard to converge, and a
            // defective zero cluster never gets there (FCC 2^3 at rK = rD = 0, zeta = 0,
            // --general: 96 free rotations): with the mechanisms deflated it can
            let mech = off_dofs(mechanisms(mat, o, &rigid, log)?, &isolated, &mat.mass);
            if mech.is_empty() || mech.len() > MAX_MECHANISMS {
                return Err(Error::Numerical(e));
            }
            let m = format!(
                "the iteration did not converge ({e}); {} mechanisms (K U = D U = 0 beyond the \
                 rigid-body modes, defective double roots w = 0) were found and deflated, and \
                 the iteration repeated",
                mech.len()
            );
            log(&m);
            messages.push(m);
            let mut null = rigid.clone();
            null.extend(mech.iter().cloned());
            let label = rigid_description(&rigid_whole, mech.len());
            round_messages.clear();
            let r = round(o, &null, &label, &mut round_messages, log)?;
            messages.extend(round_messages);
            return Ok(solution(r, w_shift, factorization, messages));
        }
        Err(e) => return Err(e),
    };
    if r.modes
        .iter()
        .any(|m| m.omega.norm() != 0.0 && m.omega.norm() <= 1e-5)
    {
        let mech = off_dofs(mechanisms(mat, o, &rigid, log)?, &isolated, &mat.mass);
        if !mech.is_empty() && mech.len() <= MAX_MECHANISMS {
            let label = rigid_description(&rigid_whole, mech.len());
            let m = format!(
                "the wanted modes reach w = 0, where {} mechanisms (K U = D U = 0 beyond the \
                 rigid-body modes) are defective double roots: the iteration was repeated with \
                 them deflated",
                mech.len()
            );
            log(&m);
            messages.push(m);
            let mut null = rigid.clone();
            null.extend(mech);
            let first = r;
            // the first round's notes (its deflation, its scattered zero cluster) are moot
            let kept = std::mem::take(&mut round_messages);
            let mut second = round(o, &null, &label, &mut round_messages, log);
            if let Err(Error::Numerical(e)) = &second {
                if 2 * n <= WHOLE_SPACE_RETRY && o.max_dim.is_none_or(|d| d < 2 * n) {
                    // a small block: the whole space, where Rayleigh-Ritz is exact (SC 3x2x4
                    // at zeta 3, rK 0.3, rD 1, target 1: the zeros came back scattered by 5e-7)
                    let m = format!(
                        "the iteration with the mechanisms deflated did not converge ({e}); the \
                         block is small, so it was repeated in the whole space (subspace {})",
                        2 * n
                    );
                    log(&m);
                    let whole = ModeOptions {
                        max_dim: Some(2 * n),
                        ..o.clone()
                    };
                    round_messages.clear();
                    round_messages.push(m);
                    second = round(&whole, &null, &label, &mut round_messages, log);
                }
            }
            r = match second {
                Ok(r) => r,
                Err(Error::Numerical(e)) => {
                    // e.g. strongly overdamped blocks, whose slow roots all lie about as far
                    // from the target as 0 does: keep the first round
                    let m = format!(
                        "the iteration with the mechanisms deflated did not converge ({e}); \
                         the first round's modes are returned, their zero roots scattered by \
                         about sqrt(eps)"
                    );
                    log(&m);
                    round_messages = kept;
                    round_messages.push(m);
                    messages.extend(round_messages);
                    return Ok(solution(first, w_shift, factorization, messages));
                }
                Err(e) => return Err(e),
            };
            r.iteration += first.iteration;
            r.operator += first.operator;
            r.orthogonalization += first.orthogonalization;
            r.postprocess += first.postprocess;
            r.applications += first.applications;
            r.block_applications += first.block_applications;
            r.restarts += first.restarts;
        }
    }
    messages.extend(round_messages);
    Ok(solution(r, w_shift, factorization, messages))
}

fn solution(r: Round, shift: C64, factorization: f64, messages: Vec<String>) -> ModeSolution {
    ModeSolution {
        modes: r.modes,
        path: ModePath::ShiftInvertQep,
        shift,
        timings: Timings {
            factorization,
            iteration: r.iteration,
            operator: r.operator,
            orthogonalization: r.orthogonalization,
            postprocess: r.postprocess,
        },
        messages,
        applications: r.applications,
        block_applications: r.block_applications,
        restarts: r.restarts,
        block: r.block,
        max_dim: r.max_dim,
    }
}

/// The roots w = 0 that the deflated null vector `t` stands for: two (a defective double
/// root, [t; 0] and [0; t] in the linearisation), or one where it lies in the null space of
/// K that the reduced pencil removes (its structural DOFs and `extra` vectors: the pencil
/// holds only [t; 0], and the other zero is among the removed ones).
fn null_roots(t: &[f64], removed: &Removed<'_>, mass: &[f64]) -> usize {
    if removed.simple.is_empty() && removed.extra.is_empty() {
        return 2;
    }
    if m_norm(&off_span(t, removed, mass), mass) <= 1e-10 * m_norm(t, mass) {
        1
    } else {
        2
    }
}

/// sqrt(t^T M t) for the diagonal M `mass`.
fn m_norm(t: &[f64], mass: &[f64]) -> f64 {
    t.iter()
        .zip(mass)
        .map(|(a, m)| a * a * m)
        .sum::<f64>()
        .sqrt()
}

/// `t` less its M-orthogonal projection onto span(structural unit vectors, `extra`).
fn off_span(t: &[f64], removed: &Removed<'_>, mass: &[f64]) -> Vec<f64> {
    let mut r = t.to_vec();
    for &i in removed.simple {
        r[i] = 0.0;
    }
    for z in removed.extra {
        let c: f64 = (0..t.len()).map(|i| z[i] * mass[i] * t[i]).sum();
        for (x, &a) in r.iter_mut().zip(z.iter()) {
            *x -= c * a;
        }
    }
    r
}

/// Whether some structural DOF (K e_i = 0) is damped so lightly that its simple zero and its
/// decay root, lambda = -d_ii / m_i to first order, lie within 1e-4 of the block's frequency
/// scale sqrt(max k_jj / m_j) of each other: a nearly defective pair in the full pencil.
fn light_structural(mat: &Matrices, structural: &[usize]) -> bool {
    lightly_damped(mat, structural.iter().copied(), 1e-4)
}

/// Whether some DOF of `dofs` has d_ii / m_i below `rel` times the block's frequency scale
/// sqrt(max k_jj / m_j).
fn lightly_damped(mat: &Matrices, mut dofs: impl Iterator<Item = usize>, rel: f64) -> bool {
    let scale = (0..mat.n)
        .map(|j| mat.diagonal_entry(&mat.k, j) / mat.mass[j])
        .fold(0.0, f64::max)
        .sqrt();
    dofs.any(|i| mat.diagonal_entry(&mat.d, i) / mat.mass[i] < rel * scale)
}

/// One pivot per vector of the M-orthonormal `vecs` (inside the null space of K that
/// `removed` spans) among that space's basis: the structural unit vectors (indices below
/// `removed.simple.len()`) and then the `extra` vectors. Gaussian elimination with partial
/// pivoting on the vectors' coordinates in that (M-orthonormal) basis, so the coordinates at
/// the pivots form a nonsingular matrix and the other basis vectors, projected M-orthogonally
/// off `vecs`, span the complement of `vecs` in the null space of K.
fn elimination_pivots(vecs: &[&Vec<f64>], removed: &Removed<'_>, mass: &[f64]) -> Vec<usize> {
    let coords = |t: &Vec<f64>| -> Vec<f64> {
        removed
            .simple
            .iter()
            .map(|&i| t[i] * mass[i].sqrt())
            .chain(removed.extra.iter().map(|z| {
                z.iter()
                    .zip(t)
                    .zip(mass)
                    .map(|((a, b), m)| a * b * m)
                    .sum::<f64>()
            }))
            .collect()
    };
    let mut w: Vec<Vec<f64>> = vecs.iter().map(|t| coords(t)).collect();
    let size = removed.simple.len() + removed.extra.len();
    let mut used = vec![false; size];
    let mut pivots = Vec::with_capacity(vecs.len());
    for j in 0..w.len() {
        let Some(p) = (0..size)
            .filter(|&r| !used[r])
            .max_by(|&a, &b| w[j][a].abs().total_cmp(&w[j][b].abs()))
        else {
            break;
        };
        used[p] = true;
        pivots.push(p);
        let (head, tail) = w.split_at_mut(j + 1);
        let col = &head[j];
        for other in tail {
            let f = other[p] / col[p];
            if f != 0.0 && f.is_finite() {
                for (x, &y) in other.iter_mut().zip(col) {
                    *x -= f * y;
                }
            }
        }
    }
    pivots
}

/// The null vectors `null` made fit for the reduced linearisation of [`iterate_qep`], which
/// drops the isolated DOFs and the velocities along the null space of K (`removed`): each
/// must vanish on the isolated DOFs and either lie in that null space or, where it is only
/// the structural DOFs' span, vanish on them. Rounding below 1e-10 of a vector's M-norm on
/// the side where it should vanish is cleared (the mechanisms come from an iteration), and
/// the set is M-orthonormalised again. None where a vector fits neither (without the
/// `extra` null vectors: free blocks' rigid rotations, which mix both sides): that round
/// keeps the full linearisation.
fn fit_reduced(mat: &Matrices, null: &[Vec<f64>], removed: &Removed<'_>) -> Option<Vec<Vec<f64>>> {
    let mass = &mat.mass;
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(null.len());
    let mut cleaned = false;
    for t in null {
        let small = 1e-10 * m_norm(t, mass);
        let on = |dofs: &[usize]| -> f64 {
            dofs.iter()
                .map(|&i| t[i] * t[i] * mass[i])
                .sum::<f64>()
                .sqrt()
        };
        if on(removed.isolated) > small {
            return None;
        }
        let off = off_span(t, removed, mass);
        let mut v: Vec<f64> = if m_norm(&off, mass) <= small {
            // inside the null space of K: its projection there
            t.iter().zip(&off).map(|(a, b)| a - b).collect()
        } else if removed.extra.is_empty() && on(removed.simple) <= small {
            let mut v = t.clone();
            for &i in removed.simple {
                v[i] = 0.0;
            }
            v
        } else {
            return None;
        };
        for &i in removed.isolated {
            v[i] = 0.0;
        }
        if v != *t {
            if !mat.is_null_vector(&v) {
                return None;
            }
            cleaned = true;
        }
        if cleaned {
            out.push(mat.m_orthonormalized(v, &out, 1e-6)?);
        } else {
            out.push(v);
        }
    }
    Some(out)
}

/// The span of the null vectors `vecs` (K U = D U = 0) with the DOFs `dofs` removed:
/// M-orthonormal vectors with zeros there, the ones that vanish dropped. For DOFs that neither
/// K nor D touches the unit vectors are null vectors too, so the result spans the rest of
/// the null space, and the QEP can drop those DOFs and deflate the rest.
fn off_dofs(vecs: Vec<Vec<f64>>, dofs: &[usize], mass: &[f64]) -> Vec<Vec<f64>> {
    if dofs.is_empty() {
        return vecs;
    }
    let dot = |a: &[f64], b: &[f64]| -> f64 {
        a.iter().zip(b).zip(mass).map(|((x, y), m)| x * y * m).sum()
    };
    let mut out: Vec<Vec<f64>> = Vec::new();
    for mut v in vecs {
        let n0 = dot(&v, &v).sqrt();
        for &i in dofs {
            v[i] = 0.0;
        }
        for _ in 0..2 {
            for q in &out {
                let c = dot(q, &v);
                for (x, y) in v.iter_mut().zip(q) {
                    *x -= c * y;
                }
            }
        }
        let nv = dot(&v, &v).sqrt();
        if nv > 1e-8 * n0 {
            v.iter_mut().for_each(|x| *x /= nv);
            out.push(v);
        }
    }
    out
}

/// Most mechanisms deflated (each costs a projection per Krylov vector).
const MAX_MECHANISMS: usize = 2000;

/// One Krylov round of the general path and its modes.
struct Round {
    modes: Vec<FiniteMode>,
    iteration: f64,
    operator: f64,
    orthogonalization: f64,
    postprocess: f64,
    applications: usize,
    block_applications: usize,
    restarts: usize,
    block: usize,
    max_dim: usize,
}

/// An M-orthonormal basis of the null space of K on the DOFs that K touches (zero on the
/// structural and isolated ones; the rigid translations among them): the zero cluster of the
/// real symmetric pencil (K, M), whose zero eigenvalue is semisimple, by the proportional
/// path's Lanczos, which removes the DOFs K does not touch exactly. With the structural unit
/// vectors it spans null(K). Each vector is checked in factor form.
fn stiffness_null(
    mat: &Matrices,
    o: &ModeOptions,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<Vec<f64>>> {
    let law = mat.law;
    let stiff = Matrices {
        d: vec![0.0; mat.d.len()],
        law: crate::model::ContactLaw {
            dn: 0.0,
            dt: 0.0,
            ..law
        },
        ..mat.clone()
    };
    let off: Vec<usize> = stiff.isolated_dofs();
    let mut out: Vec<Vec<f64>> = Vec::new();
    for v in zero_cluster(&stiff, o, "null space of K", log)? {
        if off.iter().any(|&i| v[i] != 0.0) || !stiff.is_null_vector(&v) {
            continue;
        }
        if let Some(v) = mat.m_orthonormalized(v, &out, 1e-6) {
            out.push(v);
        }
    }
    Ok(out)
}

/// The real vectors of the zero cluster (|w| <= 1e-10) of the real symmetric pencil
/// (`aux.k`, M) at target 0 by the proportional path, the removed DOFs' exact zeros left out.
/// The wanted set must reach past the cluster, or the iteration may stop with part of it
/// (BCC 2x3x2 at zeta 3, rK 2, rD 1, Q 0.1: three H-point counter-rotations of K + D, two
/// found with nev 2, and the third came back as a root w = 1.8e-7 - 1.1e-7j): more modes are
/// asked for until a nonzero one is among those returned. `what` prefixes its progress.
fn zero_cluster(
    aux: &Matrices,
    o: &ModeOptions,
    what: &str,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<Vec<f64>>> {
    let mut nev = 2 * aux.rigid_modes().len() + 8;
    let sol = loop {
        let so = ModeOptions {
            target: 0.0,
            window: None,
            nev: nev.min(2 * aux.n),
            proportional: Some(0.0),
            general: false,
            dense: false,
            omit_removed_zeros: true,
            // called directly, without solve_modes' whole-space retry: every restart is kept
            stall_fallback: false,
            ..o.clone()
        };
        let sol = solve_proportional(aux, &so, 0.0, &mut |m: &str| log(&format!("({what}) {m}")))?;
        if nev >= 2 * aux.n || sol.modes.iter().any(|m| m.omega.norm() > ZERO_ROOT_TOL) {
            break sol;
        }
        nev *= 2;
    };
    Ok(sol
        .modes
        .iter()
        .filter(|m| m.omega.norm() <= 1e-10)
        .map(|m| {
            m.vector
                .iter()
                .flat_map(|b| b.iter().map(|c| c.re))
                .collect()
        })
        .collect())
}

/// The null vectors of K and D beyond `rigid` (M-orthonormal, M-orthogonal to `rigid`): the
/// zero modes of the real symmetric pencil (K + D, M), whose zero eigenvalue is semisimple, so
/// the proportional path's Lanczos finds its whole cluster (and refines it to rounding), where
/// the QEP's defective double roots would scatter by sqrt(eps). Each is checked in factor form.
fn mechanisms(
    mat: &Matrices,
    o: &ModeOptions,
    rigid: &[Vec<f64>],
    log: &mut dyn FnMut(&str),
) -> Result<Vec<Vec<f64>>> {
    let law = mat.law;
    let sum = Matrices {
        k: mat.k.iter().zip(&mat.d).map(|(a, b)| a + b).collect(),
        d: vec![0.0; mat.d.len()],
        law: crate::model::ContactLaw {
            kn: law.kn + law.dn,
            kt: law.kt + law.dt,
            dn: 0.0,
            dt: 0.0,
        },
        ..mat.clone()
    };
    let mut out: Vec<Vec<f64>> = Vec::new();
    for v in zero_cluster(&sum, o, "zero modes of K + D", log)? {
        if !mat.is_null_vector(&v) {
            continue;
        }
        // M-orthonormal against the rigid modes and the ones kept; the pairs of roots of one
        // mode share a vector, whose second copy drops out here
        let basis: Vec<Vec<f64>> = rigid.iter().chain(out.iter()).cloned().collect();
        if let Some(v) = mat.m_orthonormalized(v, &basis, 1e-6) {
            out.push(v);
        }
    }
    Ok(out)
}

/// The Krylov iteration of the general path with the null vectors `null` (M-orthonormal
/// rigid-body modes and mechanisms, described by `label`) deflated and the DOFs and null
/// vectors of K of `removed` taken out of the linearisation (`null` must fit them: see
/// [`fit_reduced`]).
#[allow(clippy::too_many_arguments)]
fn iterate_qep(
    mat: &Matrices,
    o: &ModeOptions,
    lu: &Factor<c64>,
    s: C64,
    null: &[Vec<f64>],
    removed: Removed<'_>,
    label: &str,
    messages: &mut Vec<String>,
    log: &mut dyn FnMut(&str),
) -> Result<Round> {
    let n = mat.n;
    let sc = c64::new(s.re, s.im);
    let t = Instant::now();
    // in the whole space Rayleigh-Ritz is exact and the simple zeros need no removal; kept
    // there, the reduced pencil's vectors of close overdamped roots came out mixed (FCC 4x3x1
    // at zeta 3, rK 0, rD 3, window 0:0.5: 5 of 576 roots missing against 0 in the full one).
    // Not under light damping, though: each structural zero has a decay root about
    // d_ii / m_i away, and in the full pencil it is as ill-conditioned as that pair is close
    // (FCC 3x3x2 at zeta 1e-6, rK 0, rD 0.1, Q 2, target 0.5, `--general`: 432 zeros
    // scattered by 1e-10 among decay roots of 1e-6, and 432 roots counted missing)
    let whole_space =
        o.max_dim.is_some_and(|d| d >= 2 * n) && !light_structural(mat, removed.simple);
    let structural = if whole_space { &[][..] } else { removed.simple };
    let extra = if whole_space { &[][..] } else { removed.extra };
    let isolated = removed.isolated;
    let removed = Removed {
        simple: structural,
        isolated,
        extra,
    };
    // DOFs that K does not touch (rotations at kt = 0) carry exact simple roots w = 0, one
    // each; the linearisation is reduced to [u; v_a] with v = lambda u kept on the other
    // (active) DOFs only: for lambda != 0 the rows of Q(lambda) u = 0 at a structural DOF
    // divide by lambda (lambda M u + D u = 0 there), so the pencil has size n + n_a and
    // holds every other root, while those zeros (hundreds on a frictionless block, a
    // cluster no Krylov block could span) are reported exactly
    // DOFs that neither K nor D touches (rotations at kt = dt = 0) decouple from the QEP
    // altogether (lambda^2 m u = 0 there: a double root w = 0 each) and leave both u and v
    let mut kind = vec![0u8; n];
    for &i in structural {
        kind[i] = 1;
    }
    for &i in isolated {
        kind[i] = 2;
    }
    let uset: Vec<usize> = (0..n).filter(|&i| kind[i] != 2).collect();
    let act: Vec<usize> = (0..n).filter(|&i| kind[i] == 0).collect();
    let (nu, na) = (uset.len(), act.len());
    let dim = nu + na;
    if dim < 2 * n {
        log(&format!(
            "{} DOFs without stiffness (zero columns of K){} and {} without stiffness or \
             damping: {} exact roots w = 0, removed from the linearisation (size {} instead of \
             {})",
            structural.len(),
            if extra.is_empty() {
                String::new()
            } else {
                format!(" and {} more null vectors of K on the others", extra.len())
            },
            isolated.len(),
            structural.len() + extra.len() + 2 * isolated.len(),
            dim - extra.len(),
            2 * n
        ));
    }
    let singles = structural.len() + extra.len() + 2 * isolated.len();
    let null_zeros: usize = null
        .iter()
        .map(|t| null_roots(t, &removed, &mat.mass))
        .sum();
    // target 0: the rigid translations (K U = D U = 0) are exact double roots w = 0 with one
    // vector each, defective in the linearisation; their Jordan blocks near the shift keep the
    // Krylov iteration from converging. Their span [t; 0], [0; t] is an invariant subspace of
    // the linearisation with an M-orthogonal invariant complement, so the iteration runs in
    // the complement and they are reported exactly.
    // At other targets they are deflated too (a small block's wanted set can reach w = 0,
    // where the defective roots would come back scattered by sqrt(eps)), and join the Ritz
    // values in the final selection.
    let at_zero = o.target_c() == C64::new(0.0, 0.0) && o.window.is_none();
    let deflated_opts;
    let o = if (null.is_empty() && singles == 0) || !at_zero {
        o
    } else {
        if !null.is_empty() {
            let m = format!(
                "target 0: {label} (w = 0, double roots, K U = D U = 0) deflated from the \
                 iteration and reported exactly"
            );
            log(&m);
            messages.push(m);
        }
        deflated_opts = ModeOptions {
            nev: o.nev.saturating_sub(null_zeros + singles).max(1),
            // at target 0, w and -conj(w) tie in distance, so every cluster of the spectrum is
            // wanted twice over: a larger block keeps the doubled clusters below the block
            // size (FCC 4^3, nev 12: block 24 took 236 restarts, 32 took 29)
            block: o.block.or(Some((2 * default_block(o)).min(32))),
            ..o.clone()
        };
        &deflated_opts
    };
    let b = default_block(o);
    let want0 = o.nev.max(1);
    let kopts = KrylovOptions {
        block: b,
        max_block: max_block(o, b),
        max_dim: default_max_dim(o, b, want0),
        tol: o.tol,
        max_restarts: o.max_restarts,
        hermitian: false,
        real_start: false,
        // a small block that stalls is repeated in the whole space (solve_modes): FCC 3x3x2
        // at zeta 1e-6, rK 0, rD 0.1, Q 2, target 0.5, `--general` spent 35 s on 300 fruitless
        // restarts before the whole space solved it in 2.5 s
        give_up_stalled: o.stall_fallback && whole_space_allowed(mat, o, WHOLE_SPACE_RETRY),
        // (0, z) for z in the null space of K is in the operator's kernel
        rank: (!extra.is_empty()).then(|| dim - extra.len()),
        ..Default::default()
    };
    let dm: Vec<f64> = mat.mass.clone();
    let op_time = std::cell::Cell::new(0.0f64);
    let op = |x: MatRef<'_, c64>| -> Result<Mat<c64>> {
        let t_op = Instant::now();
        let bb = x.ncols();
        let u_full;
        let u = if nu == n {
            x.subrows(0, n)
        } else {
            u_full = Mat::<c64>::from_fn(n, bb, |i, j| {
                if kind[i] == 2 {
                    c64::new(0.0, 0.0)
                } else {
                    x[(uset.partition_point(|&r| r < i), j)]
                }
            });
            u_full.as_ref()
        };
        let v = x.subrows(nu, na);
        // rhs = M v + (D + s M) u on the active DOFs, s M u on the structural ones (their
        // row of the reduced pencil, lambda M u + D u = 0, times s), 0 on the isolated ones
        let mut rhs = apply_block(mat, &mat.d, u);
        rhs.as_mut()
            .par_col_iter_mut()
            .enumerate()
            .for_each(|(j, mut col)| {
                if extra.is_empty() {
                    for (a, &i) in act.iter().enumerate() {
                        col[i] += v[(a, j)] * dm[i] + sc * u[(i, j)] * dm[i];
                    }
                } else {
                    // P^T (M v + D u) + s M u, P^T = I - M Z Z^T off the null space Z of K
                    for (a, &i) in act.iter().enumerate() {
                        col[i] += v[(a, j)] * dm[i];
                    }
                    for z in extra {
                        let c: c64 = act.iter().map(|&i| col[i] * z[i]).sum();
                        for &i in &act {
                            col[i] -= c * (dm[i] * z[i]);
                        }
                    }
                    for &i in &act {
                        col[i] += sc * u[(i, j)] * dm[i];
                    }
                }
                for &i in structural {
                    col[i] = sc * u[(i, j)] * dm[i];
                }
                for &i in isolated {
                    col[i] = c64::new(0.0, 0.0);
                }
            });
        lu.solve_in_place(rhs.as_mut());
        let mut out = Mat::<c64>::zeros(dim, bb);
        out.as_mut()
            .par_col_iter_mut()
            .enumerate()
            .for_each(|(j, mut col)| {
                for (p, &i) in uset.iter().enumerate() {
                    col[p] = -rhs[(i, j)];
                }
                for (a, &i) in act.iter().enumerate() {
                    col[nu + a] = u[(i, j)] - sc * rhs[(i, j)];
                }
                // v = lambda P u stays M-orthogonal to the null space of K
                for z in extra {
                    let c: c64 = act
                        .iter()
                        .enumerate()
                        .map(|(a, &i)| col[nu + a] * (z[i] * dm[i]))
                        .sum();
                    for (a, &i) in act.iter().enumerate() {
                        col[nu + a] -= c * z[i];
                    }
                }
                // stay in the complement of the deflated null space (rounding drift); the
                // caller reduces only where these vectors vanish on the removed DOFs
                for t in null {
                    for (off, dofs) in [(0, &uset), (nu, &act)] {
                        let mut c = c64::new(0.0, 0.0);
                        for (p, &i) in dofs.iter().enumerate() {
                            c += col[off + p] * (t[i] * dm[i]);
                        }
                        for (p, &i) in dofs.iter().enumerate() {
                            col[off + p] -= c * t[i];
                        }
                    }
                }
            });
        op_time.set(op_time.get() + t_op.elapsed().as_secs_f64());
        Ok(out)
    };
    let to_omega = |th: c64| {
        let lam = s + C64::new(1.0, 0.0) / C64::new(th.re, th.im);
        omega_from_lambda(lam)
    };
    let required = |th: &[c64]| {
        let ws: Vec<C64> = th.iter().map(|&t| to_omega(t)).collect();
        required_count(&ws, o, if at_zero { 0 } else { null_zeros + singles })
    };
    let at_risk = |th: &[c64]| {
        let ws: Vec<C64> = th.iter().map(|&t| to_omega(t)).collect();
        largest_cluster(&ws, o) >= b
    };
    let mut progress = ProgressState::new(b);
    // every DOF removed (a single SC sphere at rK = 0: K = D = 0 on it): only exact zeros
    let out = if dim == 0 {
        KrylovOutcome::empty(b)
    } else {
        block_krylov_schur(dim, op, required, at_risk, &kopts, |p: &KrylovProgress| {
            report_progress(p, 1, n, &mut progress, messages, log);
        })?
    };
    let iteration = t.elapsed().as_secs_f64();
    let t = Instant::now();
    // modes: drop the guard by re-selecting
    let ws: Vec<C64> = out.values.iter().map(|&t| to_omega(t)).collect();
    let xs: Vec<Vec<C64>> = (0..ws.len())
        .map(|j| {
            let mut x = vec![C64::new(0.0, 0.0); n];
            for (p, &i) in uset.iter().enumerate() {
                let v = out.vectors[(p, j)];
                x[i] = C64::new(v.re, v.im);
            }
            x
        })
        .collect();
    // the guard Ritz value only proves the gap; select() keeps it only if it ties
    let owner: Vec<usize> = (0..ws.len()).collect();
    let modes = finish_modes(
        mat, o, null, removed, label, at_zero, &ws, &xs, &owner, messages, log,
    );
    if out.max_dim < dim {
        cluster_warning(
            &modes,
            out.block,
            out.verified,
            !null.is_empty(),
            o.expected_cluster,
            messages,
            log,
        );
    }
    Ok(Round {
        modes,
        iteration,
        operator: op_time.get(),
        orthogonalization: out.orthogonalization,
        postprocess: t.elapsed().as_secs_f64(),
        applications: out.applications,
        block_applications: out.block_applications,
        restarts: out.restarts,
        block: out.block,
        max_dim: out.max_dim,
    })
}

/// Two steps of inverse iteration, x <- (K - sigma M)^-1 M x, on the Ritz vectors whose mu
/// is below `small` (zero modes left after the rigid-body deflation: mechanisms), then
/// M-orthonormalised together. The Ritz vectors carry the tolerance's error (about 1e-10),
/// and mu from their Rayleigh quotient its square, so w = sqrt(mu) would be ~1e-10 |sigma|^1/2;
/// each step multiplies the contamination by the ratio |sigma| / |mu_j - sigma| of the other
/// modes. That is a contraction only where sigma is nearer 0 than every other mode (target 0:
/// sigma < 0 below every mu; elsewhere all other converged mu at least 10 |sigma| from
/// sigma, which covers the unconverged ones, all further from sigma): a shift near a nonzero
/// target would amplify the modes near it, so there the vectors are left as they are.
#[allow(clippy::too_many_arguments)]
fn refine_null_vectors(
    mat: &Matrices,
    lu: &Factor<f64>,
    sigma: f64,
    values: &[c64],
    mu_from: &dyn Fn(c64) -> f64,
    small: f64,
    null: &[Vec<f64>],
    xs: &mut [Vec<C64>],
) {
    let n = mat.n;
    let (idx, rest): (Vec<usize>, Vec<usize>) =
        (0..values.len()).partition(|&j| mu_from(values[j]).abs() <= small);
    let gap = rest
        .iter()
        .map(|&j| (mu_from(values[j]) - sigma).abs())
        .fold(f64::INFINITY, f64::min);
    if idx.is_empty() || !(sigma < 0.0 || gap >= 10.0 * sigma.abs()) {
        return;
    }
    let mut x = Mat::<f64>::from_fn(n, idx.len(), |i, c| xs[idx[c]][i].re);
    for _ in 0..2 {
        let mut y = Mat::<f64>::from_fn(n, idx.len(), |i, c| x[(i, c)] * mat.mass[i]);
        lu.solve_in_place(y.as_mut());
        x = y;
        // M-orthonormal, and M-orthogonal to the deflated rigid-body modes (twice)
        for c in 0..idx.len() {
            for _ in 0..2 {
                for t in null {
                    let d: f64 = (0..n).map(|i| x[(i, c)] * t[i] * mat.mass[i]).sum();
                    for i in 0..n {
                        x[(i, c)] -= d * t[i];
                    }
                }
                for p in 0..c {
                    let d: f64 = (0..n).map(|i| x[(i, c)] * x[(i, p)] * mat.mass[i]).sum();
                    for i in 0..n {
                        x[(i, c)] -= d * x[(i, p)];
                    }
                }
            }
            let nm: f64 = (0..n)
                .map(|i| x[(i, c)] * x[(i, c)] * mat.mass[i])
                .sum::<f64>()
                .sqrt();
            if nm > 0.0 && nm.is_finite() {
                for i in 0..n {
                    x[(i, c)] /= nm;
                }
            }
        }
    }
    for (c, &j) in idx.iter().enumerate() {
        if (0..n).all(|i| x[(i, c)].is_finite()) {
            xs[j] = (0..n).map(|i| C64::new(x[(i, c)], 0.0)).collect();
        }
    }
}

/// DOFs removed from the QEP linearisation (see `iterate_qep`): their zeros are exact.
#[derive(Debug, Clone, Copy, Default)]
struct Removed<'a> {
    /// K does not touch them, D does: one simple root w = 0 each (rotations at kt = 0 < dt).
    simple: &'a [usize],
    /// Neither K nor D touches them: a double root w = 0 each (rotations at kt = dt = 0).
    isolated: &'a [usize],
    /// The null space of K on the other DOFs (M-orthonormal, zero on `simple` and
    /// `isolated`): with `simple` it spans null(K), one simple root w = 0 per vector less
    /// those that D annihilates too (see [`stiffness_null`]).
    extra: &'a [Vec<f64>],
}

/// The reported modes: the selection among the Ritz roots `ws` (root i has vector
/// `xs[owner[i]]`), with the deflated rigid-body modes `null` and the isolated DOFs of
/// `removed` as exact double roots w = 0 and its structural DOFs as exact simple ones.
/// At target 0 they lead as cluster 0 (the iteration was asked for the rest); elsewhere they
/// compete with the Ritz roots in the selection (a small block's wanted set can reach w = 0).
#[allow(clippy::too_many_arguments)]
fn finish_modes(
    mat: &Matrices,
    o: &ModeOptions,
    null: &[Vec<f64>],
    removed: Removed<'_>,
    label: &str,
    at_zero: bool,
    ws: &[C64],
    xs: &[Vec<C64>],
    owner: &[usize],
    messages: &mut Vec<String>,
    log: &mut dyn FnMut(&str),
) -> Vec<FiniteMode> {
    let unit = |i: usize| -> Vec<C64> {
        let mut e = vec![C64::new(0.0, 0.0); mat.n];
        e[i] = C64::new(1.0, 0.0);
        e
    };
    // the exact zeros: two per deflated null vector and per isolated DOF (double roots), one
    // per structural DOF. A null vector on the structural DOFs alone (a rotation-only
    // mechanism at kt = 0) is a defective double root inside their span: it is reported twice,
    // and the structural zeros are the rest of that span (one unit vector per pivot DOF
    // fewer, the others projected M-orthogonally off it), so the zero cluster's vectors show
    // each root's multiplicity (the H-point of BCC 3x1x2 at rK = 0 has six zeros, three of
    // them double)
    let nd = 2 * null.len();
    let ni = nd + 2 * removed.isolated.len();
    let alone: Vec<&Vec<f64>> = null
        .iter()
        .filter(|t| null_roots(t, &removed, &mat.mass) == 1)
        .collect();
    let pivots = elimination_pivots(&alone, &removed, &mat.mass);
    // the null space of K less one basis vector per pivot: structural unit vectors (index
    // below s) and `extra` vectors
    let s_len = removed.simple.len();
    let simple: Vec<usize> = (0..s_len + removed.extra.len())
        .filter(|i| !pivots.contains(i))
        .collect();
    let zero_vector = |i: usize| -> Vec<C64> {
        if i < nd {
            to_complex(&null[i / 2])
        } else if i < ni {
            unit(removed.isolated[(i - nd) / 2])
        } else {
            let c = simple[i - ni];
            let mut e: Vec<f64> = if c < s_len {
                let mut e = vec![0.0; mat.n];
                e[removed.simple[c]] = 1.0;
                e
            } else {
                removed.extra[c - s_len].clone()
            };
            for t in &alone {
                let d: f64 = if c < s_len {
                    let k = removed.simple[c];
                    t[k] * mat.mass[k]
                } else {
                    (0..mat.n).map(|k| t[k] * mat.mass[k] * e[k]).sum()
                };
                if d != 0.0 {
                    for (x, &a) in e.iter_mut().zip(t.iter()) {
                        *x -= d * a;
                    }
                }
            }
            to_complex(&e)
        }
    };
    let nz = ni + simple.len();
    let mode = |w: C64, x: &[C64], cluster: usize| FiniteMode {
        omega: w,
        backward_error: mat.backward_error(w, x),
        vector: per_sphere(x),
        cluster,
    };
    let removed_note = |messages: &mut Vec<String>, log: &mut dyn FnMut(&str)| {
        let extra = if removed.extra.is_empty() {
            String::new()
        } else {
            format!(
                ", and {} more null vectors of K on the other DOFs (K U = 0: removed too under \
                 light damping, where each zero lies close to its decay root)",
                removed.extra.len()
            )
        };
        let m = format!(
            "{} DOFs that K does not touch (rotations at kt = 0; {} of them untouched by D \
             too, double roots) are exact roots w = 0 (K e_i = 0, one unit vector each){extra} \
             among the wanted modes: reported exactly, and removed from the linearisation",
            removed.simple.len() + removed.isolated.len(),
            removed.isolated.len()
        );
        log(&m);
        messages.push(m);
    };
    if !at_zero && nz > 0 {
        // candidates: the exact zeros, then the Ritz roots
        let mut ws_all: Vec<C64> = vec![C64::new(0.0, 0.0); nz];
        ws_all.extend(ws.iter().copied());
        let sel = select(&ws_all, o);
        if sel.iter().any(|&(i, _)| i < nd) {
            let m = format!(
                "{label} (w = 0, double roots, K U = D U = 0) are among the wanted modes: \
                 deflated from the iteration and reported exactly"
            );
            log(&m);
            messages.push(m);
        }
        if sel.iter().any(|&(i, _)| (nd..nz).contains(&i)) {
            removed_note(messages, log);
        }
        return sel
            .par_iter()
            .map(|&(i, c)| {
                if i < nz {
                    mode(ws_all[i], &zero_vector(i), c)
                } else {
                    mode(ws_all[i], &xs[owner[i - nz]], c)
                }
            })
            .collect();
    }
    let sel = select(ws, o);
    let mut modes: Vec<FiniteMode> = Vec::with_capacity(sel.len() + nz);
    if nz > nd {
        removed_note(messages, log);
    }
    // the exact zeros form cluster 0 (nearest the target 0)
    let emitted = if o.omit_removed_zeros { nd } else { nz };
    modes.extend(
        (0..emitted)
            .into_par_iter()
            .map(|i| mode(C64::new(0.0, 0.0), &zero_vector(i), 0))
            .collect::<Vec<_>>(),
    );
    // zeros the iteration found (mechanisms) join the exact ones: a zero cluster split in two
    // is not translation invariant in either part (SC 4x2x2 at zeta 0, rK 0, target 0: the
    // deflated rigid rotations are sums of line mechanisms at several k)
    let zero_ids: Vec<usize> = sel
        .iter()
        .filter(|&&(i, _)| nz > 0 && ws[i].norm() <= ZERO_ROOT_TOL)
        .map(|&(_, c)| c)
        .collect();
    let mut ids: Vec<Option<usize>> = Vec::new();
    let mut next = usize::from(nz > 0);
    let mut id_of = |c: usize| -> usize {
        if zero_ids.contains(&c) {
            return 0;
        }
        if ids.len() <= c {
            ids.resize(c + 1, None);
        }
        *ids[c].get_or_insert_with(|| {
            next += 1;
            next - 1
        })
    };
    let cluster_ids: Vec<usize> = sel.iter().map(|&(_, c)| id_of(c)).collect();
    modes.extend(
        sel.par_iter()
            .zip(&cluster_ids)
            .map(|(&(i, _), &c)| mode(ws[i], &xs[owner[i]], c))
            .collect::<Vec<_>>(),
    );
    modes
}

/// "3 rigid translations, 3 rigid rotations and 16 mechanisms" for the deflated null vectors
/// ([`Matrices::rigid_modes`], whose translations have no rotation component, then
/// `mechanisms` more).
fn rigid_description(rigid: &[Vec<f64>], mechanisms: usize) -> String {
    let nt = rigid
        .iter()
        .filter(|v| v.iter().enumerate().all(|(i, &a)| i % 6 < 3 || a == 0.0))
        .count();
    let nr = rigid.len() - nt;
    let parts: Vec<String> = [
        (nt, "rigid translation"),
        (nr, "rigid rotation"),
        (mechanisms, "mechanism"),
    ]
    .iter()
    .filter(|(c, _)| *c > 0)
    .map(|(c, w)| format!("{c} {w}{}", if *c == 1 { "" } else { "s" }))
    .collect();
    match parts.len() {
        0 => "no rigid-body modes".to_string(),
        1 => parts[0].clone(),
        k => format!("{} and {}", parts[..k - 1].join(", "), parts[k - 1]),
    }
}

/// Warns when a returned cluster is as large as the block. `deflated`: the exact zeros are the
/// deflated null vectors, complete by construction, and are not counted. `predicted`: the
/// largest cluster the unit cell predicts; a verified cluster within it is only logged.
fn cluster_warning(
    modes: &[FiniteMode],
    block: usize,
    verified: bool,
    deflated: bool,
    predicted: Option<usize>,
    messages: &mut Vec<String>,
    log: &mut dyn FnMut(&str),
) {
    let mut counts = std::collections::HashMap::new();
    for m in modes
        .iter()
        .filter(|m| !(deflated && m.omega.norm() == 0.0))
    {
        *counts.entry(m.cluster).or_insert(0usize) += 1;
    }
    if let Some((_, &c)) = counts.iter().max_by_key(|(_, &c)| c) {
        if c >= block {
            if let Some(p) = predicted.filter(|&p| verified && c <= p) {
                // as the unit cell says: a progress line, not a warning
                log(&format!(
                    "a cluster of {c} modes filled the block ({block}), as the unit cell \
                     predicts (clusters of up to {p} here); a restart from a fresh random \
                     block orthogonal to the converged modes found no further members"
                ));
                return;
            }
            let m = if verified {
                format!(
                    "a cluster of {c} modes reached the block size {block}; a restart from a \
                     fresh random block orthogonal to the converged modes found no further \
                     members (--block {} would settle it beyond doubt)",
                    2 * block
                )
            } else {
                format!(
                    "a cluster of {c} modes reached the block size {block}: it may have more \
                     members; rerun with a larger --block"
                )
            };
            log(&m);
            messages.push(m);
        }
    }
}

/// The two roots w of lambda^2 + c mu lambda + mu = 0 (lambda = j w).
fn proportional_roots(mu: f64, c: f64) -> [C64; 2] {
    // critical damping (c^2 mu = 4): a double root lambda = -c mu / 2, which the rounding of
    // mu would split by sqrt(eps) into a real pair or a complex one at random; the complex
    // pair's Re w = -1.5e-8 fell outside a window from 0 (FCC 2x2x3 at zeta 1, rK = rD = 0,
    // window 0:0.2: 4 of 8 roots at w = j missing)
    if mu > 0.0 && c > 0.0 && (c * c * mu - 4.0).abs() <= 256.0 * f64::EPSILON {
        return [omega_from_lambda(C64::new(-0.5 * c * mu, 0.0)); 2];
    }
    let b = C64::new(c * mu, 0.0);
    let disc = (b * b - 4.0 * mu).sqrt();
    // stable: avoid cancellation
    let q = if b.re >= 0.0 {
        -(b + disc) * 0.5
    } else {
        -(b - disc) * 0.5
    };
    let (l1, l2) = if q.norm() == 0.0 {
        (C64::new(0.0, 0.0), C64::new(0.0, 0.0))
    } else {
        (q, C64::new(mu, 0.0) / q)
    };
    [omega_from_lambda(l1), omega_from_lambda(l2)]
}

fn solve_proportional(
    mat: &Matrices,
    o: &ModeOptions,
    c: f64,
    log: &mut dyn FnMut(&str),
) -> Result<ModeSolution> {
    let n = mat.n;
    let mut messages = Vec::new();
    let t = Instant::now();
    let w0 = o.target;
    let centre = match o.window {
        Some((a, b)) => 0.5 * (a + b),
        None => w0,
    };
    // mu(w) = w^2 / (1 + j c w); sigma = Re mu(centre)
    let mu_of = |w: C64| w * w / (C64::new(1.0, 0.0) + C64::new(0.0, c) * w);
    let mut sigma = mu_of(C64::new(centre, 0.0)).re;
    let (nm, _, nk) = mat.norms();
    let mscale = if nk > 0.0 { nk / nm } else { 1.0 };
    if sigma == 0.0 {
        sigma = -1e-6 * mscale;
        let m = format!(
            "target 0: K is singular (rigid-body modes); shifted sigma = w^2 to {sigma:e} (K - \
             sigma M is then positive definite)"
        );
        log(&m);
        messages.push(m);
    }
    let mut attempt = 0;
    let mut ord = None;
    let lu = loop {
        let a = mat.shifted_stiffness_values(sigma);
        let a_norm = nk + sigma.abs() * nm;
        let ok = Factor::new(o.factorization, mat, a, &mut ord).filter(|lu| {
            let rhs = Mat::<f64>::from_fn(n, 1, |i, _| probe(i, 1));
            solve_is_sound(
                |x: &mut Mat<f64>| lu.solve_in_place(x.as_mut()),
                |x: &Mat<f64>| {
                    let xs: Vec<C64> = (0..n).map(|i| C64::new(x[(i, 0)], 0.0)).collect();
                    let mut y = vec![C64::new(0.0, 0.0); n];
                    mat.apply_sym(&mat.k, &xs, &mut y);
                    Mat::from_fn(n, 1, |i, _| y[i].re - sigma * mat.mass[i] * x[(i, 0)])
                },
                rhs,
                |m: &Mat<f64>| m.norm_l2(),
                a_norm,
            )
        });
        if let Some(lu) = ok {
            break lu;
        }
        attempt += 1;
        if attempt > 4 {
            return Err(Error::Numerical("K - sigma M stays singular".into()));
        }
        let new = sigma - 1e-6 * mscale * 10f64.powi(attempt) * (1.0 + sigma.abs());
        let m = format!(
            "K - sigma M is singular at sigma = {sigma:e} (the target is an eigenvalue); \
             shifted to {new:e}"
        );
        log(&m);
        messages.push(m);
        sigma = new;
    };
    let factorization = t.elapsed().as_secs_f64();
    log(&format!(
        "factorised K - sigma M (real), n = {n}, in {factorization:.2} s"
    ));
    let t = Instant::now();
    // the rigid-body modes (K U = 0, so D U = c K U = 0 too) are double roots w = 0, and
    // w = sqrt(mu) would turn the Ritz values' rounding into sqrt(eps) (FCC 2^3 free: six
    // rigid modes at +-1e-8, some imaginary): deflated from the iteration, reported exactly
    let at_zero = o.target_c() == C64::new(0.0, 0.0) && o.window.is_none();
    // DOFs that K (and so D = c K) does not touch (rotations at kt = 0) are exact double
    // roots w = 0 with a unit vector each, decoupled from K - sigma M: a null space of three
    // per sphere, more than a Krylov block spans (FCC 1x3x2 at zeta 0, rK 0, target 0: 72 of
    // them beside the 3 translations, and the zero cluster came back cut, 4 zeros missing).
    // As on the QEP path they are kept out of the iteration and reported exactly; the
    // rigid-body modes are deflated without their components there (a rigid rotation less
    // its rotations is still a null vector, since K does not see those DOFs)
    let rigid = mat.rigid_modes();
    let label = rigid_description(&rigid, 0);
    let isolated_dofs = mat.isolated_dofs();
    let isolated = &isolated_dofs[..];
    let null = off_dofs(rigid, isolated, &mat.mass);
    // the iteration runs on the other DOFs only (positions `act` of the full vectors)
    let mut is_isolated = vec![false; n];
    for &i in isolated {
        is_isolated[i] = true;
    }
    let act: Vec<usize> = (0..n).filter(|&i| !is_isolated[i]).collect();
    let na = act.len();
    // a subspace as large as the iteration's space finds every mu, whose roots then need no
    // bound on where the wanted ones can be (the overdamped limit w = j / c included)
    let whole_space = o.max_dim.is_some_and(|d| d >= na);
    let deflated_opts;
    let o = if (null.is_empty() && isolated.is_empty()) || !at_zero {
        o
    } else {
        let m = format!(
            "target 0: {label} (w = 0, double roots, K U = 0) deflated from the iteration and \
             reported exactly"
        );
        log(&m);
        messages.push(m);
        deflated_opts = ModeOptions {
            nev: o
                .nev
                .saturating_sub(2 * (null.len() + isolated.len()))
                .max(1),
            ..o.clone()
        };
        &deflated_opts
    };
    let b = default_block(o);
    let want0 = o.nev.max(1);
    let kopts = KrylovOptions {
        block: b,
        // a stagnating iteration doubles its block, as on the general path: FCC 4^3 at
        // zeta 0, rK 0.01, window 2:2.05 had 122 of 123 wanted values from restart 17 to 300
        // (an error after 8 s), and block 48 settles it in 1.7 s. (The block was fixed
        // because growing it in the nearly exhausted space of FCC 2^3 at rK = rD = 0 cost a
        // factor of 10 in backward error; that space no longer holds the free rotations.)
        max_block: max_block(o, b),
        max_dim: default_max_dim(o, b, want0),
        tol: o.tol,
        max_restarts: o.max_restarts,
        hermitian: true,
        real_start: true,
        give_up_stalled: o.stall_fallback && whole_space_allowed(mat, o, WHOLE_SPACE_RETRY),
        // the iteration's vectors live on the active DOFs; the deflated rigid-body modes stay
        // in that space as zeros of the operator (their Ritz values are no genuine ones,
        // below). Counting them out of it would make the space "whole" too early, where a
        // random replacement for a dependent vector (a cluster larger than the block) is not
        // in the operator's range: FCC 2^3 at rK = rD = zeta = 0, target 1 lost 3 of a 32-fold
        // cluster that way
        rank: Some(na),
        ..Default::default()
    };
    let sqm: Vec<f64> = mat.mass.iter().map(|m| m.sqrt()).collect();
    let op_time = std::cell::Cell::new(0.0f64);
    let pole = std::cell::Cell::new(false);
    let op = |x: MatRef<'_, c64>| -> Result<Mat<c64>> {
        if pole.get() {
            return Err(Error::Numerical(POLE.into()));
        }
        let t_op = Instant::now();
        let bb = x.ncols();
        let complex = (0..bb).any(|j| x.col(j).iter().any(|v| v.im != 0.0));
        let w = if complex { 2 * bb } else { bb };
        // P Op P, P the projector off the deflated rigid-body modes (M^1/2 t, orthonormal;
        // they vanish on the isolated DOFs): symmetric, 0 on them. Projecting the input too
        // keeps a start vector's null components, which (K - sigma M)^-1 amplifies by
        // 1 / |sigma|, from leaking rounding into the other modes (SC 1x2x1 at rK = 0,
        // target 0: w = 2 came back 1.3e-11 off)
        let deflate = |m: &mut Mat<c64>| {
            if !null.is_empty() {
                m.as_mut().par_col_iter_mut().for_each(|mut col| {
                    for t in &null {
                        let mut c = c64::new(0.0, 0.0);
                        for (p, &i) in act.iter().enumerate() {
                            c += col[p] * (t[i] * sqm[i]);
                        }
                        for (p, &i) in act.iter().enumerate() {
                            col[p] -= c * (t[i] * sqm[i]);
                        }
                    }
                });
            }
        };
        let mut xp = x.to_owned();
        deflate(&mut xp);
        // (K - sigma M) is block diagonal with the isolated DOFs: solved on the full vector
        // with zeros there, read back on the active ones
        let mut r = Mat::<f64>::zeros(n, w);
        for j in 0..w {
            for (p, &i) in act.iter().enumerate() {
                r[(i, j)] = if j < bb {
                    xp[(p, j)].re * sqm[i]
                } else {
                    xp[(p, j - bb)].im * sqm[i]
                };
            }
        }
        lu.solve_in_place(r.as_mut());
        let mut out = Mat::from_fn(na, bb, |p, j| {
            let i = act[p];
            let im = if complex { r[(i, j + bb)] } else { 0.0 };
            c64::new(r[(i, j)] * sqm[i], im * sqm[i])
        });
        deflate(&mut out);
        op_time.set(op_time.get() + t_op.elapsed().as_secs_f64());
        Ok(out)
    };
    let mu_from = |th: c64| {
        let mu = sigma + 1.0 / th.re;
        // mu = 0 (free modes) computed as a difference of two nearly equal numbers
        if mu.abs() <= 64.0 * f64::EPSILON * (sigma.abs() + (1.0 / th.re).abs()) {
            0.0
        } else {
            mu
        }
    };
    // every genuine theta = 1 / (mu - sigma) has |theta| >= 1 / (mu_max + |sigma|); far
    // smaller Ritz values belong to directions outside the operator's range (random vectors
    // that replace dependent ones in an exhausted space, SC 2x2x4 at rK = rD = zeta = 0:
    // "roots" w = +-1.7e7j in the window 0:0.2) and are no roots
    let theta_min = 0.5 / (mat.root_bound().powi(2) + sigma.abs());
    let genuine = |th: c64| th.norm() >= theta_min;
    let required = |th: &[c64]| {
        // the whole space: every value, once the subspace spans it
        if whole_space {
            return Wanted::strict(if th.len() >= na {
                th.len()
            } else {
                th.len() + 1
            });
        }
        // roots of the leading mus; the set needed is every mu whose roots can be nearer
        // than the wanted ones: |mu - sigma| <= max over the circle |w - w0| = d* of
        // |mu(w) - sigma| (maximum modulus)
        let mus: Vec<f64> = th
            .iter()
            .filter(|&&t| genuine(t))
            .map(|&t| mu_from(t))
            .collect();
        let roots: Vec<C64> = mus.iter().flat_map(|&m| proportional_roots(m, c)).collect();
        let centre_c = C64::new(centre, 0.0);
        let dstar = match o.window {
            Some((a, bw)) => {
                let im_max = roots
                    .iter()
                    .filter(|w| in_window(**w, a, bw, o.cluster_tol))
                    .map(|w| w.im.abs())
                    .fold(0.0, f64::max)
                    .min(o.window_height.unwrap_or(f64::INFINITY));
                window_reach(a, bw, o.cluster_tol, im_max)
            }
            None => {
                let mut d: Vec<f64> = roots.iter().map(|w| (w - centre_c).norm()).collect();
                d.sort_by(f64::total_cmp);
                let mut p = o.nev.min(d.len().max(1));
                // an absolute slack here only makes more Ritz values converge (unrefined
                // mechanisms scatter by ~1e-8: without it BCC 4x3x4's third H-point
                // counter-rotation was cut from the zero cluster of K + D)
                while p < d.len() && (d[p] - d[p - 1]).abs() <= o.cluster_tol * d[p] + ZERO_ROOT_TOL
                {
                    p += 1;
                }
                d.get(p - 1).copied().unwrap_or(0.0)
            }
        };
        // mu(w) = w^2 / (1 + j c w) has a pole at w = j / c, the limit of the slow overdamped
        // roots of ever larger mu: inside the disk the maximum modulus on its rim bounds
        // nothing, and the roots near the pole come from the top of the spectrum
        if c > 0.0
            && !whole_space
            && (C64::new(0.0, 1.0 / c) - centre_c).norm() <= dstar * 1.02 + 1e-12
        {
            pole.set(true);
        }
        let mut reach = 0.0f64;
        for i in 0..64 {
            let ph = std::f64::consts::TAU * i as f64 / 64.0;
            let w = centre_c + C64::from_polar(dstar * 1.02 + 1e-12, ph);
            let mu = mu_of(w);
            let v = (mu - sigma).norm();
            reach = reach.max(if v.is_finite() { v } else { f64::INFINITY });
        }
        let cnt = mus
            .iter()
            .take_while(|&&m| (m - sigma).abs() <= reach)
            .count();
        let needed_nev = o.nev.div_ceil(2).max(1);
        Wanted::strict(
            (cnt + 1)
                .max(needed_nev + 1)
                .min(th.len().max(1))
                .max(if cnt == th.len() { th.len() + 1 } else { 0 }),
        )
    };
    let at_risk = |th: &[c64]| {
        let mus: Vec<C64> = th.iter().map(|&t| C64::new(mu_from(t), 0.0)).collect();
        largest_cluster(&mus, o) >= b
    };
    let mut progress = ProgressState::new(b);
    // every DOF free (a single SC sphere at rK = 0: K = 0): every root is an exact zero, and
    // there is nothing to iterate on
    let out = if na == 0 {
        KrylovOutcome::empty(b)
    } else {
        block_krylov_schur(na, op, required, at_risk, &kopts, |p: &KrylovProgress| {
            // each wanted mu carries two roots
            report_progress(p, 2, n, &mut progress, &mut messages, log);
        })?
    };
    if pole.get() {
        return Err(Error::Numerical(POLE.into()));
    }
    let iteration = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut xs: Vec<Vec<C64>> = (0..out.values.len())
        .map(|j| {
            let mut x = vec![C64::new(0.0, 0.0); n];
            for (p, &i) in act.iter().enumerate() {
                x[i] = C64::new(out.vectors[(p, j)].re / sqm[i], 0.0);
            }
            x
        })
        .collect();
    refine_null_vectors(
        mat,
        &lu,
        sigma,
        &out.values,
        &mu_from,
        1e-6 * mscale,
        &null,
        &mut xs,
    );
    let mut ws = Vec::new();
    let mut owner = Vec::new();
    for (j, &th) in out.values.iter().enumerate() {
        if !genuine(th) {
            continue;
        }
        let mut mu = mu_from(th);
        // a small mu (a mechanism: another zero mode) carries the Ritz value's absolute error
        // of about eps |sigma|, which w = sqrt(mu) would turn into sqrt(eps); the Rayleigh
        // quotient in factor form is exact to rounding for a null vector (and second order in
        // the vector's error otherwise)
        if mu.abs() <= 1e-6 * mscale {
            let (fk, _) = mat.forms(&xs[j]);
            mu = fk / mat.mass_form(&xs[j]);
        }
        for w in proportional_roots(mu, c) {
            ws.push(w);
            owner.push(j);
        }
    }
    let modes = finish_modes(
        mat,
        o,
        &null,
        Removed {
            simple: &[],
            isolated,
            extra: &[],
        },
        &label,
        at_zero,
        &ws,
        &xs,
        &owner,
        &mut messages,
        log,
    );
    if out.max_dim < na {
        cluster_warning(
            &modes,
            out.block,
            out.verified,
            !null.is_empty(),
            o.expected_cluster,
            &mut messages,
            log,
        );
    }
    Ok(ModeSolution {
        modes,
        path: ModePath::ProportionalLanczos,
        shift: C64::new(sigma.abs().sqrt() * sigma.signum(), 0.0),
        timings: Timings {
            factorization,
            iteration,
            operator: op_time.get(),
            orthogonalization: out.orthogonalization,
            postprocess: t.elapsed().as_secs_f64(),
        },
        messages,
        applications: out.applications,
        block_applications: out.block_applications,
        restarts: out.restarts,
        block: out.block,
        max_dim: out.max_dim,
    })
}
