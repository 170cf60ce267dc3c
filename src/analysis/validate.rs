//! Validation of a finite block against the unit cell (issue: Bloch projection and validation).
//!
//! For a periodic block every mode, rotated into a pure Bloch wave, must be a Bloch root at
//! its k; conversely every Bloch root at an allowed k inside the searched set must have been
//! found, multiplicities included. For a free block the projection gives the specimen's
//! dispersion as a cloud (k, w, weight), boundary modes showing as low weight.

use crate::analysis::projection::{project_modes, ProjectedMode};
use crate::bloch::{BlochPoint, BlochSolver, Branch};
use crate::error::Result;
use crate::finite::assemble::Matrices;
use crate::finite::block::Block;
use crate::finite::eigs::ModeSolution;
use crate::model::Model;
use num_complex::Complex64 as C64;
use rayon::prelude::*;

/// Which part of the spectrum the finite solver was asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Searched {
    /// The modes nearest a target what (the whole disc up to the farthest mode returned).
    Target(f64),
    /// All modes with Re what in [a, b].
    Window(f64, f64),
}

/// One finite mode beside its Bloch root.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModeCheck {
    pub omega: [f64; 2],
    /// Dominant wave vector R k.
    pub k: [f64; 3],
    pub weight: f64,
    pub branch: Option<Branch>,
    pub bloch_omega: [f64; 2],
    /// |w_finite - w_Bloch| / |w_Bloch|; absolute for (nearly) free modes, |w_Bloch| <= 1e-12
    /// (exact zeros within 1e-12, as in the Bloch solver). The worse of the rotated wave's w
    /// and the solver's value it stands for (the cluster member nearest it).
    pub rel_error: f64,
    /// Backward error of the (rotated) mode on the global sparse M, D, K.
    pub backward_error: f64,
    /// Its Bloch root coalesces with its mode's other root (critical damping): both solvers
    /// resolve such a pair only to about sqrt(eps), so it passes within [`COALESCING_TOL`].
    pub coalescing: bool,
}

/// Relative accuracy that a coalescing pair of roots (critical damping: a defective double
/// root split by rounding) is held to: the sqrt(eps) limit, as in the Bloch solver's tests.
pub const COALESCING_TOL: f64 = 1e-7;

/// The two roots of a Bloch mode closer than this (relative) coalesce.
const COALESCING_GAP: f64 = 1e-6;

/// A Bloch root that the finite solver should have found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MissingRoot {
    pub k: [f64; 3],
    pub omega: [f64; 2],
    pub branch: Branch,
}

/// The verdict.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Validation {
    pub modes: Vec<ModeCheck>,
    pub max_rel_error: f64,
    pub missing: Vec<MissingRoot>,
    pub min_weight: f64,
    /// Bloch roots inside the searched set (with multiplicity).
    pub required: usize,
}

impl Validation {
    /// Worst error within `tol`, weights 1 within `tol`, nothing missing.
    pub fn passes(&self, tol: f64) -> bool {
        self.failures(tol).is_empty()
    }

    /// What fails at `tol`, one line each (empty when it passes).
    pub fn failures(&self, tol: f64) -> Vec<String> {
        let mut out = Vec::new();
        let allowed = |m: &ModeCheck| {
            if m.coalescing {
                tol.max(COALESCING_TOL)
            } else {
                tol
            }
        };
        if let Some(m) = self
            .modes
            .iter()
            .filter(|m| m.rel_error > allowed(m))
            .max_by(|a, b| a.rel_error.total_cmp(&b.rel_error))
        {
            out.push(format!(
                "a mode is {:.2e} (relative) from its Bloch root",
                m.rel_error
            ));
        }
        if !self.missing.is_empty() {
            out.push(format!(
                "{} Bloch roots inside the searched set were not found",
                self.missing.len()
            ));
        }
        if 1.0 - self.min_weight > tol.max(1e-10) {
            out.push(format!(
                "a rotated mode is a pure Bloch wave only to a weight of 1 - {:.1e}: a \
                 cluster is not translation invariant (cut), or nearly degenerate roots carry \
                 each other at about residual / gap (a smaller --tol sharpens their vectors)",
                1.0 - self.min_weight
            ));
        }
        out
    }
}

fn flat(v: &[[C64; 6]]) -> Vec<C64> {
    v.iter().flat_map(|u| u.iter().copied()).collect()
}

/// Bloch roots with their branch labels at one k, and whether each coalesces with its mode's
/// other root.
fn bloch_roots(p: &BlochPoint) -> Vec<(C64, Branch, bool)> {
    p.modes
        .iter()
        .flat_map(|m| {
            let (a, b) = (m.root.omega, m.partner.omega);
            let size = a.norm().max(b.norm());
            let close = size > 1e-12 && (a - b).norm() <= COALESCING_GAP * size;
            [(a, m.branch, close), (b, m.branch, close)]
        })
        .collect()
}

/// Projects the modes of a block (rotating clusters into Bloch waves when periodic).
pub fn project(model: &Model, block: &Block, sol: &ModeSolution) -> Result<Vec<ProjectedMode>> {
    let omegas: Vec<C64> = sol.modes.iter().map(|m| m.omega).collect();
    let vectors: Vec<Vec<[C64; 6]>> = sol.modes.iter().map(|m| m.vector.clone()).collect();
    let clusters: Vec<usize> = sol.modes.iter().map(|m| m.cluster).collect();
    let periodic = block.allowed_wave_vectors().is_ok();
    project_modes(
        &model.lattice,
        block,
        &model.mass_diagonal(),
        &omegas,
        &vectors,
        &clusters,
        periodic,
    )
}

/// Frequencies (and vectors) of the rotated Bloch waves from the QEP itself rather than from
/// their cluster's mean. Clusters are grouped at a relative tolerance, so one can hold nearly
/// degenerate roots further apart than the validation's bound: SC 4x1x3 at zeta 1e-6, rK 2,
/// rD 0.1, target 2 (a random scan, session 7) has Re w = 1.41421356237 with Im w = 1.889e-6
/// (four roots) and 2.000e-6 (two) in one cluster, and the mean put all six 5e-8 off.
/// Inside each (cluster, k) group the Bloch waves of distinct roots can be mixed as well, so
/// the group's QEP is projected (M-orthonormal basis, a companion matrix of size 2p), its p
/// roots nearest the mean give the vectors, and each w is the root of its vector's Rayleigh
/// functional (factor-form quadratic forms, which keep Im w's relative accuracy). A group is
/// left as it was where a new w falls outside twice the cluster's spread.
///
/// Returns, per projected mode, the solver's own value it stands for (the cluster member
/// nearest the new w; the mode's w where nothing changed), so that the solver's frequencies
/// are still checked against the Bloch roots, not only those of the refined vectors.
fn ritz_in_bloch_groups(
    model: &Model,
    block: &Block,
    mat: &Matrices,
    sol: &ModeSolution,
    projected: &mut [ProjectedMode],
) -> Result<Vec<C64>> {
    let mut solver_values: Vec<C64> = projected.iter().map(|pm| pm.omega).collect();
    let ks = crate::analysis::projection::wave_vector_grid(&model.lattice, block)?;
    let pos = block.positions();
    let mass6 = model.mass_diagonal();
    let mut groups: std::collections::BTreeMap<(usize, usize), Vec<usize>> = Default::default();
    for (i, pm) in projected.iter().enumerate() {
        groups.entry((pm.source, pm.k_index)).or_default().push(i);
    }
    type Refined = (Vec<usize>, Vec<RitzPair>, Vec<C64>);
    let refined: Vec<Refined> = groups
        .into_par_iter()
        .filter_map(|((source, _), idx)| {
            let cluster = sol.modes[source].cluster;
            let ws: Vec<C64> = sol
                .modes
                .iter()
                .filter(|m| m.cluster == cluster)
                .map(|m| m.omega)
                .collect();
            let mean = ws.iter().sum::<C64>() / ws.len() as f64;
            let zero = ws
                .iter()
                .all(|w| w.norm() <= crate::finite::eigs::ZERO_ROOT_TOL);
            if ws.len() < 2 || zero {
                return None;
            }
            let spread = ws.iter().map(|w| (w - mean).norm()).fold(0.0, f64::max);
            let vs: Vec<Vec<C64>> = idx.iter().map(|&i| flat(&projected[i].vector)).collect();
            let new = group_ritz(mat, &vs, mean)?;
            let bound = 2.0 * spread + 1e-12 * mean.norm();
            if new.iter().any(|(w, _)| (w - mean).norm() > bound) {
                return None;
            }
            let nearest = |w: C64| {
                ws.iter()
                    .copied()
                    .min_by(|a, b| (a - w).norm().total_cmp(&(b - w).norm()))
                    .unwrap_or(w)
            };
            let own = new.iter().map(|(w, _)| nearest(*w)).collect();
            Some((idx, new, own))
        })
        .collect();
    for (idx, new, own) in refined {
        for ((i, (w, x)), o) in idx.into_iter().zip(new).zip(own) {
            solver_values[i] = o;
            let pm = &mut projected[i];
            pm.vector = crate::finite::eigs::per_sphere(&x);
            pm.weight =
                crate::analysis::projection::spectrum(pos, &mass6, &pm.vector, &[ks[pm.k_index]])
                    [0]
                .0;
            pm.omega = w;
        }
    }
    Ok(solver_values)
}

/// A frequency w with its vector (all DOFs).
type RitzPair = (C64, Vec<C64>);

/// Rayleigh-Ritz on the QEP in the span of `vs`: the p roots nearest `near` with their vectors,
/// each w the root of its vector's Rayleigh functional (see [`ritz_in_bloch_groups`]). None
/// where the vectors are dependent or the small eigensolver fails.
fn group_ritz(mat: &Matrices, vs: &[Vec<C64>], near: C64) -> Option<Vec<RitzPair>> {
    let p = vs.len();
    let mdot = |a: &[C64], b: &[C64]| -> C64 {
        a.iter()
            .zip(b)
            .zip(&mat.mass)
            .map(|((x, y), m)| x.conj() * y * *m)
            .sum()
    };
    // M-orthonormal basis (Gram-Schmidt twice)
    let mut q: Vec<Vec<C64>> = Vec::with_capacity(p);
    for v in vs {
        let mut x = v.clone();
        let n0 = mdot(&x, &x).re.sqrt();
        for _ in 0..2 {
            for b in &q {
                let c = mdot(b, &x);
                x.iter_mut().zip(b).for_each(|(xi, bi)| *xi -= c * bi);
            }
        }
        let nx = mdot(&x, &x).re.sqrt();
        if nx.is_nan() || nx <= 1e-8 * n0 {
            return None;
        }
        x.iter_mut().for_each(|xi| *xi /= nx);
        q.push(x);
    }
    let lambda_near = crate::qep::lambda_from_omega(near);
    let roots: Vec<(C64, Vec<C64>)> = if p == 1 {
        vec![(lambda_near, q.pop()?)]
    } else {
        // projected D and K (Hermitian parts), companion [[0, I], [-K_p, -D_p]]
        let mut y = vec![C64::new(0.0, 0.0); mat.n];
        let mut proj = |val: &[f64]| -> Vec<Vec<C64>> {
            let mut g = vec![vec![C64::new(0.0, 0.0); p]; p];
            for j in 0..p {
                mat.apply_sym(val, &q[j], &mut y);
                for i in 0..p {
                    g[i][j] = q[i].iter().zip(&y).map(|(a, b)| a.conj() * b).sum();
                }
            }
            (0..p)
                .map(|i| (0..p).map(|j| (g[i][j] + g[j][i].conj()) * 0.5).collect())
                .collect()
        };
        let (dp, kp) = (proj(&mat.d), proj(&mat.k));
        let c = |z: C64| faer::c64::new(z.re, z.im);
        let comp = faer::Mat::<faer::c64>::from_fn(2 * p, 2 * p, |i, j| match (i < p, j < p) {
            (true, true) => c(C64::new(0.0, 0.0)),
            (true, false) => c(C64::new(f64::from(u8::from(j - p == i)), 0.0)),
            (false, true) => c(-kp[i - p][j]),
            (false, false) => c(-dp[i - p][j - p]),
        });
        let e = comp.eigen().ok()?;
        let mut order: Vec<usize> = (0..2 * p).collect();
        let lam = |j: usize| C64::new(e.S()[j].re, e.S()[j].im);
        order.sort_by(|&a, &b| {
            (lam(a) - lambda_near)
                .norm()
                .total_cmp(&(lam(b) - lambda_near).norm())
        });
        order
            .into_iter()
            .take(p)
            .map(|j| {
                let u = e.U();
                let mut x = vec![C64::new(0.0, 0.0); mat.n];
                for (t, b) in q.iter().enumerate() {
                    let yt = C64::new(u[(t, j)].re, u[(t, j)].im);
                    x.iter_mut().zip(b).for_each(|(xi, bi)| *xi += yt * bi);
                }
                (lam(j), x)
            })
            .collect()
    };
    roots
        .into_iter()
        .map(|(l, x)| {
            let m = mat.mass_form(&x);
            let (k, d) = mat.forms(&x);
            let (root, _) = crate::qep::small::quadratic_roots(m, d, k, l);
            (m > 0.0 && root.is_finite()).then(|| (crate::qep::omega_from_lambda(root), x))
        })
        .collect()
}

/// Validates the modes of a periodic block against the Bloch solver.
pub fn validate_periodic(
    model: &Model,
    block: &Block,
    mat: &Matrices,
    sol: &ModeSolution,
    searched: Searched,
) -> Result<Validation> {
    let ks = block.allowed_wave_vectors()?;
    let mut projected = project(model, block, sol)?;
    let solver_values = ritz_in_bloch_groups(model, block, mat, sol, &mut projected)?;
    let solver = BlochSolver::new(model.clone())?;
    let points: Vec<BlochPoint> = ks
        .par_iter()
        .map(|&k| solver.solve(k, None))
        .collect::<Result<_>>()?;
    let roots: Vec<Vec<(C64, Branch, bool)>> = points.iter().map(bloch_roots).collect();
    let mut modes = Vec::new();
    for (pm, &own) in projected.iter().zip(&solver_values) {
        let (bw, br, close) = roots[pm.k_index]
            .iter()
            .copied()
            .min_by(|a, b| (a.0 - pm.omega).norm().total_cmp(&(b.0 - pm.omega).norm()))
            .unwrap();
        // the rotated wave's w and the solver's own value it stands for, both against the root
        let err = (pm.omega - bw).norm().max((own - bw).norm());
        modes.push(ModeCheck {
            omega: [pm.omega.re, pm.omega.im],
            k: pm.k,
            weight: pm.weight,
            branch: Some(br),
            bloch_omega: [bw.re, bw.im],
            rel_error: if bw.norm() <= 1e-12 {
                err
            } else {
                err / bw.norm()
            },
            backward_error: mat.backward_error(pm.omega, &flat(&pm.vector)),
            coalescing: close,
        });
    }
    // completeness: every Bloch root inside the searched set, matched by (k, w) with multiplicity
    let inside = |w: C64| -> bool {
        match searched {
            Searched::Window(a, b) => crate::finite::eigs::in_window(w, a, b, 1e-8),
            Searched::Target(t) => {
                let r = projected
                    .iter()
                    .map(|m| (m.omega - t).norm())
                    .fold(0.0, f64::max);
                (w - t).norm() <= r * (1.0 + 1e-8) // whole clusters: the rim counts too
            }
        }
    };
    let mut used = vec![false; projected.len()];
    let mut missing = Vec::new();
    let mut required = 0;
    // a root counts as found within 1e-8 relative, or within 100 times the solution's worst
    // backward error where the solver ran at a looser tolerance (its modes are then only that
    // accurate, and this is a test of completeness; accuracy is max_rel_error's)
    let accuracy = sol
        .modes
        .iter()
        .map(|m| m.backward_error)
        .fold(0.0, f64::max);
    let rel_tol = 1e-8f64.max(100.0 * accuracy);
    for (ki, rs) in roots.iter().enumerate() {
        for &(w, b, close) in rs {
            if !inside(w) {
                continue;
            }
            required += 1;
            // exact zeros (free modes) within 1e-12, as in the Bloch solver
            let rel = if close {
                rel_tol.max(COALESCING_TOL)
            } else {
                rel_tol
            };
            let tol = rel * w.norm() + 1e-12;
            let hit = projected
                .iter()
                .enumerate()
                .position(|(j, m)| !used[j] && m.k_index == ki && (m.omega - w).norm() <= tol);
            match hit {
                Some(j) => used[j] = true,
                None => missing.push(MissingRoot {
                    k: ks[ki],
                    omega: [w.re, w.im],
                    branch: b,
                }),
            }
        }
    }
    let max_rel_error = modes.iter().map(|m| m.rel_error).fold(0.0, f64::max);
    let min_weight = modes.iter().map(|m| m.weight).fold(1.0, f64::min);
    Ok(Validation {
        modes,
        max_rel_error,
        missing,
        min_weight,
        required,
    })
}

/// One point of a free block's cloud.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CloudPoint {
    /// Dominant wave vector R k (shortest equivalent).
    pub k: [f64; 3],
    pub khat: f64,
    pub omega: [f64; 2],
    /// Standing-wave weight w(k) + w(-k) (capped at 1), w(k) = N |c(k)|^2 / |U|^2 the fraction of
    /// the norm carried by exp(-j k.X), on the grid of a block twice as large (a free block's
    /// modes are standing waves k = m pi / L, splitting their norm between k and -k).
    pub weight: f64,
    /// The mode this point describes (per sphere [u; R theta], unit 2-norm): the computed mode
    /// itself, or in a degenerate cluster the member's standing wave after the cluster's
    /// rotation.
    #[serde(skip)]
    pub vector: Vec<[C64; 6]>,
}

/// Largest cluster span that [`cloud`] rotates: the greedy rotation's cost grows as the cube
/// of the span (times the grid), so a larger one (a frictionless block's hundreds of zeros)
/// has each of its Gram-Schmidt directions described on its own, unrotated.
const CLOUD_MAX_ROTATE: usize = 24;

/// Relative difference of two weights below which they tie (their rounding is about 1e-15).
const CLOUD_TIE: f64 = 1e-9;

/// The dispersion cloud of a (free) block's modes.
///
/// A degenerate cluster's computed vectors are an arbitrary basis of its span, and the plane
/// wave a single vector projects onto best changes with that basis (FCC 4^3 free: a member of
/// the pair at w = 0.420 had weight 0.248 or 0.302 as the iteration's rounding changed). So each
/// cluster is rotated into standing waves, greedily: its first point is the vector of the span
/// with the largest weight at any k (the top eigenvector of the span's weight matrix at that k),
/// the next the same within the rest of the span, and so on; ties between equivalent k go to
/// the first in the grid. The points then depend on the span only, and a singleton's point is
/// its own dominant wave. Spans of more than `CLOUD_MAX_ROTATE` (24) directions are not rotated.
pub fn cloud(model: &Model, block: &Block, sol: &ModeSolution) -> Result<Vec<CloudPoint>> {
    use crate::analysis::projection::{fold, refined_grid};
    let ks = refined_grid(&model.lattice, block, 2)?;
    let pos = block.positions();
    // index of -k for each grid k: equal Bloch phases on a sample of sites
    let sample: Vec<[f64; 3]> = pos
        .iter()
        .step_by((pos.len() / 64).max(1))
        .copied()
        .collect();
    let phase = |k: &[f64; 3], sign: f64| -> Vec<C64> {
        sample
            .iter()
            .map(|x| C64::from_polar(1.0, sign * (k[0] * x[0] + k[1] * x[1] + k[2] * x[2])))
            .collect()
    };
    let plus: Vec<Vec<C64>> = ks.iter().map(|k| phase(k, 1.0)).collect();
    let minus: Vec<usize> = ks
        .iter()
        .map(|k| {
            let m = phase(k, -1.0);
            (0..ks.len())
                .min_by(|&a, &b| {
                    let da: f64 = plus[a]
                        .iter()
                        .zip(&m)
                        .map(|(x, y)| (x - y).norm_sqr())
                        .sum();
                    let db: f64 = plus[b]
                        .iter()
                        .zip(&m)
                        .map(|(x, y)| (x - y).norm_sqr())
                        .sum();
                    da.total_cmp(&db)
                })
                .unwrap()
        })
        .collect();
    let sqrt_mass = model.mass_diagonal().map(f64::sqrt);
    let modes = &sol.modes;
    let ids: Vec<usize> = modes.iter().map(|m| m.cluster).collect();
    let clusters = crate::analysis::projection::group_clusters(&ids);
    let bases: Vec<Vec<Vec<[C64; 6]>>> = clusters
        .iter()
        .map(|members| {
            let vectors: Vec<&[[C64; 6]]> = members.iter().map(|&j| &modes[j].vector[..]).collect();
            mass_orthonormal_basis(&vectors, &sqrt_mass)
        })
        .collect::<Result<_>>()?;
    let fields: Vec<&[[C64; 6]]> = bases.iter().flatten().map(|f| &f[..]).collect();
    let amps = amplitudes(&fields, pos, &ks);
    let mut points: Vec<Option<CloudPoint>> = vec![None; modes.len()];
    let mut first = 0;
    for (members, basis) in clusters.iter().zip(&bases) {
        let r = basis.len();
        let waves = if r <= CLOUD_MAX_ROTATE {
            standing_waves(basis, &amps, first, &sqrt_mass, &minus, pos.len())?
        } else {
            // each direction of the span on its own
            let mut each = Vec::with_capacity(r);
            for (t, b) in basis.iter().enumerate() {
                let one = std::slice::from_ref(b);
                each.extend(standing_waves(
                    one,
                    &amps,
                    first + t,
                    &sqrt_mass,
                    &minus,
                    pos.len(),
                )?);
            }
            each
        };
        first += r;
        for (t, &j) in members.iter().enumerate() {
            let StandingWave {
                k_index,
                weight,
                vector,
            } = waves[t % waves.len()].clone();
            let k = fold(&model.lattice, block.sites(), ks[k_index]);
            let kn = (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt();
            points[j] = Some(CloudPoint {
                k,
                khat: crate::model::units::khat_from_rk(kn),
                omega: [modes[j].omega.re, modes[j].omega.im],
                weight,
                vector,
            });
        }
    }
    Ok(points.into_iter().flatten().collect())
}

/// An orthonormal basis of the span of `vectors` in the mass-weighted fields sqrt(M) U, where
/// the weight's M-norm is the plain one (repeated vectors are dropped).
fn mass_orthonormal_basis(
    vectors: &[&[[C64; 6]]],
    sqrt_mass: &[f64; 6],
) -> Result<Vec<Vec<[C64; 6]>>> {
    let scaled: Vec<Vec<[C64; 6]>> = vectors
        .iter()
        .map(|v| {
            v.iter()
                .map(|u| std::array::from_fn(|t| u[t] * sqrt_mass[t]))
                .collect()
        })
        .collect();
    let refs: Vec<&[[C64; 6]]> = scaled.iter().map(|v| &v[..]).collect();
    crate::analysis::projection::span_basis(&refs)
}

/// Amplitudes c(k) = (1/N) sum_p f(p) exp(+j k.X_p) of every field at every grid k, indexed
/// [k][field]: one phase per (k, site), shared by all fields (the phases were the whole cost).
fn amplitudes(fields: &[&[[C64; 6]]], pos: &[[f64; 3]], ks: &[[f64; 3]]) -> Vec<Vec<[C64; 6]>> {
    let zero = C64::new(0.0, 0.0);
    let n = pos.len() as f64;
    ks.par_iter()
        .map(|k| {
            let ph: Vec<C64> = pos
                .iter()
                .map(|x| C64::from_polar(1.0, k[0] * x[0] + k[1] * x[1] + k[2] * x[2]))
                .collect();
            fields
                .iter()
                .map(|f| {
                    let mut c = [zero; 6];
                    for (u, p) in f.iter().zip(&ph) {
                        for t in 0..6 {
                            c[t] += u[t] * p;
                        }
                    }
                    c.map(|v| v / n)
                })
                .collect()
        })
        .collect()
}

/// One direction of a cluster's span after its rotation (see [`cloud`]).
#[derive(Clone)]
struct StandingWave {
    /// Grid index of its k.
    k_index: usize,
    /// w(k) + w(-k), capped at 1.
    weight: f64,
    /// Per sphere [u; R theta], unit 2-norm.
    vector: Vec<[C64; 6]>,
}

/// A cluster's standing waves (see [`cloud`]) from its mass-orthonormal `basis`, whose fields'
/// amplitudes are `amps[k][first..]`, in the order found.
fn standing_waves(
    basis: &[Vec<[C64; 6]>],
    amps: &[Vec<[C64; 6]>],
    first: usize,
    sqrt_mass: &[f64; 6],
    minus: &[usize],
    sites: usize,
) -> Result<Vec<StandingWave>> {
    use faer::{c64, Mat};
    // nonempty: span_basis refuses a cluster without nonzero vectors
    let r = basis.len();
    let scale = (sites as f64).sqrt();
    let nk = minus.len();
    // C Z for the amplitudes C at k and its partner -k (6 or 12 rows, scaled by sqrt N): the
    // span's weight matrix there is (C Z)^H (C Z), of which a^H (.) a is the weight of
    // sum_i (Z a)_i b_i
    let projected = |ki: usize, z: &Mat<c64>| -> Mat<c64> {
        let ks: &[usize] = if minus[ki] != ki {
            &[ki, minus[ki]]
        } else {
            &[ki]
        };
        let c = Mat::<c64>::from_fn(6 * ks.len(), r, |row, i| {
            let v = amps[ks[row / 6]][first + i][row % 6] * scale;
            c64::new(v.re, v.im)
        });
        c * z
    };
    // greedy rotation in coefficient space; z: an orthonormal basis of what is left
    let mut z = Mat::<c64>::identity(r, r);
    let mut out = Vec::with_capacity(r);
    let fail = |e| crate::error::Error::Numerical(format!("cluster rotation eigensolver: {e:?}"));
    while z.ncols() > 0 {
        let left = z.ncols();
        // the top eigenvalue is at most the trace, |C Z|_F^2: try the k of largest trace first
        let mut order: Vec<(usize, f64)> = (0..nk)
            .into_par_iter()
            .map(|ki| (ki, projected(ki, &z).squared_norm_l2()))
            .collect();
        order.sort_by(|a, b| b.1.total_cmp(&a.1));
        let mut best: Option<(usize, f64, Mat<c64>)> = None;
        for (ki, trace) in order {
            if best
                .as_ref()
                .is_some_and(|b| trace < b.1 * (1.0 - CLOUD_TIE))
            {
                break;
            }
            let cz = projected(ki, &z);
            let a = cz.adjoint() * &cz;
            let h = Mat::<c64>::from_fn(left, left, |i, j| (a[(i, j)] + a[(j, i)].conj()) * 0.5);
            let e = h.self_adjoint_eigen(faer::Side::Lower).map_err(fail)?;
            let top = (0..left)
                .max_by(|&p, &q| e.S()[p].re.total_cmp(&e.S()[q].re))
                .unwrap();
            let lam = e.S()[top].re;
            // ties (symmetry-equivalent k) go to the lowest grid index, so that the choice,
            // and with it the rest of the rotation, does not depend on rounding
            let better = best.as_ref().is_none_or(|b| {
                lam > b.1 * (1.0 + CLOUD_TIE) || (lam >= b.1 * (1.0 - CLOUD_TIE) && ki < b.0)
            });
            if better {
                // columns: the top eigenvector first, then the rest (the complement)
                let u = e.U();
                let cols: Vec<usize> = std::iter::once(top)
                    .chain((0..left).filter(|&p| p != top))
                    .collect();
                let y = Mat::<c64>::from_fn(left, left, |i, j| u[(i, cols[j])]);
                best = Some((ki, lam, y));
            }
        }
        let (ki, lam, y) = best.expect("a nonempty coefficient space has a top eigenvalue");
        let zy = &z * &y;
        let a: Vec<C64> = (0..r)
            .map(|i| C64::new(zy[(i, 0)].re, zy[(i, 0)].im))
            .collect();
        let mut v: Vec<[C64; 6]> = (0..sites)
            .map(|p| {
                std::array::from_fn(|t| {
                    basis.iter().zip(&a).map(|(b, c)| b[p][t] * c).sum::<C64>() / sqrt_mass[t]
                })
            })
            .collect();
        crate::analysis::projection::normalize_field(&mut v);
        out.push(StandingWave {
            k_index: ki,
            weight: lam.clamp(0.0, 1.0),
            vector: v,
        });
        z = zy.subcols(1, left - 1).to_owned();
    }
    Ok(out)
}
