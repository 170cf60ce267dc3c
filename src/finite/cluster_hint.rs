//! The largest degenerate cluster a periodic block's iteration will meet, predicted from the
//! unit cell before any solve.
//!
//! A uniform periodic block's modes are exactly the Bloch waves at its allowed wave vectors,
//! so the unit-cell solver gives its spectrum, multiplicities included, for a few
//! microseconds per wave vector. The Krylov iteration's best block is one column more than
//! the largest cluster it must resolve. Smaller, a cluster is found one part at a time; as
//! large, the cluster fills the block and a verification restart must find the guard again
//! from a fresh block; larger, each block application adds columns the wanted set does not
//! need. With the default block of 24 (for stars of k of up to 48 members), FCC periodic
//! blocks near what0 = 1 (nev 20) spent 384 columns on 8^3 (largest cluster 16; a block of
//! 17 spent 323), 624 on 10^3 (24, which fills the block; 25 spent 400), and 504 on 12^3
//! (12; 13 spent 325).
//!
//! The prediction only sizes the block: completeness is still proved by the iteration's own
//! guard, and a cluster that fills the block is still verified, whatever the prediction says.

use super::eigs::{
    default_subspace, largest_cluster, same_cluster, ModeOptions, Spectrum, ZERO_ROOT_TOL,
};
use super::Block;
use crate::bloch::BlochSolver;
use crate::model::Model;
use num_complex::Complex64 as C64;
use rayon::prelude::*;

/// The smallest block a prediction sets: below 8 columns a block adds too little to the
/// space per application (the default for free blocks, whose clusters have at most 3
/// members, is 8 as well).
pub const MIN_PREDICTED_BLOCK: usize = 8;

/// Linearisations up to this many default subspaces keep the symmetry's block (see
/// [`expected_cluster`]).
pub const SMALL_SPACE: usize = 8;

/// The largest cluster among the roots the iteration for `o` must converge (the nev nearest
/// the target with their cut clusters completed, and the guard's cluster beyond them), from
/// the unit cell at the block's allowed wave vectors. Roots at w = 0 are left out: the
/// solver removes or deflates them and reports them exactly.
///
/// None (the symmetry's default block stays) for a block with a free axis (no Bloch waves),
/// if a unit-cell solve fails, and where a larger block is what converges:
/// * a window: its wanted set can be most of a small space;
/// * target 0, where w and -conj(w) tie in distance, so each cluster is wanted twice over
///   (FCC 3x1x4 at zeta 2.8, rK 1, rD 2.1, nev 13: block 16 stalled for 60 restarts and
///   fell back to the whole space, 3.3 s, where the default 32 took 0.8 s);
/// * a linearisation of at most [`SMALL_SPACE`] default subspaces, where the default
///   block's subspace reaches a large part of the space (BCC 1x3x4 at zeta 1, rK 2.7,
///   rD 0, window 0.81:0.97: block 24 spans the whole space, 8 restarts and gives up).
pub fn expected_cluster(model: &Model, block: &Block, o: &ModeOptions) -> Option<usize> {
    let space = 2 * 6 * block.len();
    let default = default_subspace(o.max_cluster.clamp(4, 24), o.nev);
    if o.window.is_some() || o.target == 0.0 || space <= SMALL_SPACE * default {
        return None;
    }
    let roots = block_spectrum(model, block)?;
    Some(cluster_to_resolve(&roots, o))
}

/// Sets what the unit cell predicts for the solve `o` on `block`: a window gets the block's
/// spectrum (where the strip search looks, [`crate::finite::strip`]), a target without a
/// block size of the user's gets [`expected_cluster`]. Nothing for the dense path.
pub fn predict(model: &Model, block: &Block, o: &mut ModeOptions) {
    if o.dense {
        return;
    }
    if o.window.is_some() {
        o.spectrum = block_spectrum(model, block).map(|v| Spectrum(std::sync::Arc::new(v)));
    } else if o.block.is_none() {
        o.expected_cluster = expected_cluster(model, block, o);
    }
}

/// The whole spectrum of a periodic block (every axis periodic): the unit cell's twelve
/// roots at each of its allowed wave vectors, 2 x DOF roots with their multiplicities. None
/// for a block with a free axis, or if a unit-cell solve fails.
pub fn block_spectrum(model: &Model, block: &Block) -> Option<Vec<C64>> {
    let ks = block.allowed_wave_vectors().ok()?;
    let solver = BlochSolver::new(model.clone()).ok()?;
    let per_k: Vec<Vec<C64>> = ks
        .par_iter()
        .map(|&k| {
            solver
                .solve(k, None)
                .map(|p| p.all_roots().iter().map(|r| r.omega).collect())
        })
        .collect::<crate::Result<_>>()
        .ok()?;
    Some(per_k.into_iter().flatten().collect())
}

/// The largest cluster among `roots` that the iteration for the `o.nev` roots nearest
/// `o.target` resolves (see [`expected_cluster`]); 0 when only zeros are wanted.
pub fn cluster_to_resolve(roots: &[C64], o: &ModeOptions) -> usize {
    // as solve_modes: clusters group at 10 tol or wider
    let opts = ModeOptions {
        cluster_tol: o.cluster_tol.max(10.0 * o.tol),
        ..o.clone()
    };
    let w0 = C64::new(o.target, 0.0);
    let mut sorted = roots.to_vec();
    sorted.sort_by(|a, b| (a - w0).norm().total_cmp(&(b - w0).norm()));
    if sorted.is_empty() {
        return 0;
    }
    // the nev nearest, whole clusters, then the guard and its cluster
    let extend = |p: &mut usize| {
        while *p < sorted.len() && same_cluster(sorted[*p - 1], sorted[*p], w0, &opts) {
            *p += 1;
        }
    };
    let mut p = o.nev.clamp(1, sorted.len());
    extend(&mut p);
    if p < sorted.len() {
        p += 1;
        extend(&mut p);
    }
    let nonzero: Vec<C64> = sorted[..p]
        .iter()
        .copied()
        .filter(|w| w.norm() > ZERO_ROOT_TOL)
        .collect();
    largest_cluster(&nonzero, &opts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::finite::Boundary;
    use crate::model::{ContactLaw, Lattice};

    fn opts(target: f64, nev: usize) -> ModeOptions {
        ModeOptions {
            target,
            nev,
            ..Default::default()
        }
    }

    #[test]
    fn wanted_clusters_and_the_guard_cluster_count() {
        let c = |re: f64| C64::new(re, 0.01);
        // distances from 1: a triple at 0.1, a pair at 0.2, a 5-fold cluster at 0.3
        let mut roots = vec![c(1.1), c(1.1), c(1.1), c(0.8), c(0.8)];
        roots.extend([c(1.3); 5]);
        roots.push(c(2.0));
        // nev 2 cuts the triple: completed to 3; the guard is the pair
        assert_eq!(cluster_to_resolve(&roots, &opts(1.0, 2)), 3);
        // nev 4 cuts the pair; the guard is the 5-fold cluster
        assert_eq!(cluster_to_resolve(&roots, &opts(1.0, 4)), 5);
        // a target at the pair: the guard beyond it is the triple
        assert_eq!(cluster_to_resolve(&roots, &opts(0.8, 2)), 3);
        // zeros are not counted, however many
        let zeros = vec![C64::new(0.0, 0.0); 12];
        assert_eq!(cluster_to_resolve(&zeros, &opts(0.0, 4)), 0);
    }

    /// FCC 4^3 periodic, the benchmark's law: the unit cell's prediction is the largest
    /// cluster the finite solver actually returns (12, found whole by the iteration).
    #[test]
    fn the_prediction_is_the_cluster_the_block_returns() {
        let (l, law) = (
            Lattice::fcc(),
            ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
        );
        let m = Model::new(l.clone(), law, 0.4).unwrap();
        let b = Block::uniform(&l, [4, 4, 4], Boundary::Periodic).unwrap();
        let o = ModeOptions {
            max_cluster: 48,
            ..opts(1.0, 20)
        };
        let predicted = expected_cluster(&m, &b, &o).unwrap();
        let mat = crate::finite::Matrices::assemble(&b, &m);
        let sol = crate::finite::solve_modes(&mat, &o, |_| {}).unwrap();
        let ws: Vec<C64> = sol.modes.iter().map(|md| md.omega).collect();
        assert_eq!(predicted, largest_cluster(&ws, &o));
        assert_eq!(predicted, 12);
        // the block it sets (13 instead of 24) returns the same modes
        let hinted = ModeOptions {
            expected_cluster: Some(predicted),
            ..o.clone()
        };
        let sol2 = crate::finite::solve_modes(&mat, &hinted, |_| {}).unwrap();
        assert_eq!((sol.block, sol2.block), (24, 13));
        assert_eq!(sol2.modes.len(), sol.modes.len());
        let mut plain: Vec<C64> = ws.clone();
        let mut hinted_ws: Vec<C64> = sol2.modes.iter().map(|md| md.omega).collect();
        for v in [&mut plain, &mut hinted_ws] {
            v.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
        }
        for (x, y) in plain.iter().zip(&hinted_ws) {
            assert!((x - y).norm() <= 1e-9 * x.norm(), "{x} against {y}");
        }
        assert!(sol2.modes.iter().all(|md| md.backward_error < 1e-12));
        // no prediction: a free axis (no Bloch waves), a window, target 0, a small space
        let f = Block::uniform(&l, [4, 4, 4], Boundary::Free).unwrap();
        assert_eq!(expected_cluster(&m, &f, &o), None);
        let window = ModeOptions {
            window: Some((0.9, 1.1)),
            ..o.clone()
        };
        assert_eq!(expected_cluster(&m, &b, &window), None);
        assert_eq!(
            expected_cluster(
                &m,
                &b,
                &ModeOptions {
                    target: 0.0,
                    ..o.clone()
                }
            ),
            None
        );
        let small = Block::uniform(&l, [3, 3, 3], Boundary::Periodic).unwrap();
        assert_eq!(expected_cluster(&m, &small, &o), None);
    }
}
