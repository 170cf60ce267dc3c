//! Modes of finite blocks: dense roots equal the union of Bloch roots at the allowed wave
//! vectors (multiplicities included); the sparse shift-invert paths agree with the dense path
//! and return whole degenerate clusters; proportional damping takes the real symmetric path;
//! singular shifts work; bad input is refused.

use grainwave::bloch::BlochSolver;
use grainwave::finite::eigs::dense_roots;
use grainwave::finite::{solve_modes, Block, Boundary, Matrices, ModeOptions, ModePath};
use grainwave::model::{ContactLaw, Lattice, Model};
use num_complex::Complex64 as C64;

fn model(l: Lattice, zeta: f64, rk: f64, rd: f64) -> Model {
    Model::new(l, ContactLaw::nondimensional(zeta, rk, rd).unwrap(), 0.4).unwrap()
}

/// Greedy matching of two multisets of complex numbers; returns the worst distance.
fn match_sets(mut a: Vec<C64>, b: &[C64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    for &w in b {
        let (i, d) = a
            .iter()
            .enumerate()
            .map(|(i, v)| (i, (v - w).norm()))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        worst = worst.max(d / w.norm().max(1.0));
        a.swap_remove(i);
    }
    worst
}

fn bloch_union(block: &Block, m: &Model) -> Vec<C64> {
    let solver = BlochSolver::new(m.clone()).unwrap();
    block
        .allowed_wave_vectors()
        .unwrap()
        .into_iter()
        .flat_map(|k| {
            solver
                .solve(k, None)
                .unwrap()
                .all_roots()
                .into_iter()
                .map(|r| r.omega)
        })
        .collect()
}

#[test]
fn dense_roots_are_the_bloch_roots_of_the_allowed_k() {
    for (l, cells) in [
        (Lattice::fcc(), [2, 2, 2]),
        (Lattice::bcc(), [2, 3, 2]),
        (Lattice::sc(), [3, 3, 2]),
    ] {
        let m = model(l.clone(), 0.05, 0.8, 0.5);
        let b = Block::uniform(&l, cells, Boundary::Periodic).unwrap();
        let mat = Matrices::assemble(&b, &m);
        let dense: Vec<C64> = dense_roots(&mat)
            .unwrap()
            .into_iter()
            .map(|r| r.0)
            .collect();
        let bloch = bloch_union(&b, &m);
        // zero roots (free modes) are defective in the linearisation: compare them by count
        let small = |v: &C64| v.norm() < 1e-6;
        let nz_d = dense.iter().filter(|v| small(v)).count();
        let nz_b = bloch.iter().filter(|v| v.norm() < 1e-10).count();
        assert_eq!(nz_d, nz_b, "{:?} zero roots", l.kind());
        let dense_nz: Vec<C64> = dense.into_iter().filter(|v| !small(v)).collect();
        let bloch_nz: Vec<C64> = bloch.into_iter().filter(|v| v.norm() >= 1e-10).collect();
        let worst = match_sets(dense_nz, &bloch_nz);
        assert!(
            worst < 1e-10,
            "{:?}: worst root mismatch {worst:e}",
            l.kind()
        );
    }
}

fn opts(target: f64, nev: usize) -> ModeOptions {
    ModeOptions {
        target,
        nev,
        ..Default::default()
    }
}

/// The reference answer from a complete root list: nev nearest, extended over the boundary
/// cluster.
fn nearest_with_clusters(roots: &[C64], target: f64, nev: usize) -> Vec<C64> {
    let w0 = C64::new(target, 0.0);
    let mut r = roots.to_vec();
    r.sort_by(|a, b| (a - w0).norm().total_cmp(&(b - w0).norm()));
    let mut p = nev;
    while p < r.len() && ((r[p] - w0).norm() - (r[p - 1] - w0).norm()).abs() < 1e-8 {
        p += 1;
    }
    r.truncate(p);
    r
}

#[test]
fn sparse_qep_matches_dense_on_a_free_block() {
    let l = Lattice::fcc();
    let m = model(l.clone(), 0.05, 1.0, 0.5);
    let b = Block::uniform(&l, [2, 2, 2], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let dense: Vec<C64> = dense_roots(&mat)
        .unwrap()
        .into_iter()
        .map(|r| r.0)
        .collect();
    let want = nearest_with_clusters(&dense, 1.0, 20);
    let sol = solve_modes(&mat, &opts(1.0, 20), |_| {}).unwrap();
    assert_eq!(sol.path, ModePath::ShiftInvertQep);
    let got: Vec<C64> = sol.modes.iter().map(|m| m.omega).collect();
    assert_eq!(got.len(), want.len(), "got {got:?}\nwant {want:?}");
    assert!(match_sets(got, &want) < 1e-9);
    for md in &sol.modes {
        assert!(md.backward_error < 1e-10, "eta = {:e}", md.backward_error);
        assert_eq!(md.vector.len(), b.len());
    }
}

#[test]
fn periodic_block_clusters_are_complete() {
    // FCC 3x3x3 periodic: 108 spheres, allowed k stars give clusters of up to 48 modes
    let l = Lattice::fcc();
    let m = model(l.clone(), 0.05, 1.0, 0.5);
    let b = Block::uniform(&l, [3, 3, 3], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let bloch = bloch_union(&b, &m);
    // block 4 is smaller than the clusters: the verification pass must complete them
    for (target, nev, block) in [(1.0, 20, None), (2.3, 10, None), (2.3, 10, Some(4))] {
        let want = nearest_with_clusters(&bloch, target, nev);
        let sol = solve_modes(
            &mat,
            &ModeOptions {
                max_cluster: 48,
                block,
                ..opts(target, nev)
            },
            |_| {},
        )
        .unwrap();
        let got: Vec<C64> = sol.modes.iter().map(|m| m.omega).collect();
        assert!(want.len() > nev, "the test must cut through a cluster");
        assert_eq!(got.len(), want.len(), "target {target}");
        assert!(match_sets(got, &want) < 1e-9);
        let worst = sol
            .modes
            .iter()
            .map(|m| m.backward_error)
            .fold(0.0, f64::max);
        assert!(worst < 1e-10, "eta {worst:e}");
        if block == Some(4) {
            // the clusters fill the block: the message says that the verification ran
            assert!(
                sol.messages
                    .iter()
                    .any(|m| m.contains("reached the block size 4")
                        && m.contains("found no further members")),
                "{:?}",
                sol.messages
            );
        }
    }
}

#[test]
fn proportional_damping_takes_the_real_path_and_agrees() {
    let l = Lattice::bcc();
    // rd = rk makes dt kn = dn kt: D = 2 zeta K
    let m = model(l.clone(), 0.05, 0.6, 0.6);
    let c = m.law.proportional_factor().expect("proportional");
    let b = Block::uniform(&l, [2, 2, 2], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let mut o = opts(1.2, 12);
    o.proportional = Some(c);
    let fast = solve_modes(&mat, &o, |_| {}).unwrap();
    assert_eq!(fast.path, ModePath::ProportionalLanczos);
    o.general = true;
    let gen = solve_modes(&mat, &o, |_| {}).unwrap();
    assert_eq!(gen.path, ModePath::ShiftInvertQep);
    let dense: Vec<C64> = dense_roots(&mat)
        .unwrap()
        .into_iter()
        .map(|r| r.0)
        .collect();
    let want = nearest_with_clusters(&dense, 1.2, 12);
    for sol in [&fast, &gen] {
        let got: Vec<C64> = sol.modes.iter().map(|m| m.omega).collect();
        assert_eq!(got.len(), want.len(), "{:?}", sol.path);
        assert!(match_sets(got, &want) < 1e-9, "{:?}", sol.path);
        for md in &sol.modes {
            assert!(
                md.backward_error < 1e-10,
                "{:?} eta {:e}",
                sol.path,
                md.backward_error
            );
        }
    }
}

#[test]
fn singular_shifts_are_handled() {
    let l = Lattice::fcc();
    // target 0 on a free block: K singular (6 rigid modes, 12 zero roots)
    let m = model(l.clone(), 0.05, 1.0, 0.5);
    let b = Block::uniform(&l, [2, 2, 2], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let sol = solve_modes(&mat, &opts(0.0, 12), |_| {}).unwrap();
    assert!(sol.messages.iter().any(|s| s.contains("singular")));
    let zeros = sol.modes.iter().filter(|m| m.omega.norm() < 1e-6).count();
    assert_eq!(zeros, 12);
    for md in &sol.modes {
        assert!(md.backward_error < 1e-10);
    }
    // the same through the proportional path (no damping)
    let m0 = model(l.clone(), 0.0, 1.0, 0.5);
    let mat0 = Matrices::assemble(&b, &m0);
    let mut o = opts(0.0, 12);
    o.proportional = m0.law.proportional_factor();
    let sol = solve_modes(&mat0, &o, |_| {}).unwrap();
    assert_eq!(sol.path, ModePath::ProportionalLanczos);
    assert!(sol.messages.iter().any(|s| s.contains("singular")));
    assert_eq!(
        sol.modes.iter().filter(|m| m.omega.norm() < 1e-6).count(),
        12
    );
    // a target exactly at an (undamped, real) eigenvalue, both paths
    let dense: Vec<C64> = dense_roots(&mat0)
        .unwrap()
        .into_iter()
        .map(|r| r.0)
        .collect();
    let mut pos: Vec<f64> = dense.iter().filter(|w| w.re > 0.5).map(|w| w.re).collect();
    pos.sort_by(f64::total_cmp);
    let w_exact = pos[0];
    for general in [false, true] {
        let mut o = opts(w_exact, 4);
        o.proportional = m0.law.proportional_factor();
        o.general = general;
        let sol = solve_modes(&mat0, &o, |_| {}).unwrap();
        let best = sol
            .modes
            .iter()
            .map(|m| (m.omega - w_exact).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(best < 1e-9, "general={general}: nearest {best:e}");
        assert!(sol.modes.iter().all(|m| m.backward_error < 1e-10));
    }
}

#[test]
fn window_returns_all_modes_in_it() {
    let l = Lattice::sc();
    let m = model(l.clone(), 0.05, 0.5, 0.3);
    let b = Block::uniform(&l, [3, 2, 2], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let dense: Vec<C64> = dense_roots(&mat)
        .unwrap()
        .into_iter()
        .map(|r| r.0)
        .collect();
    let (a, bw) = (0.9, 1.3);
    let want: Vec<C64> = dense
        .iter()
        .copied()
        .filter(|w| w.re >= a && w.re <= bw)
        .collect();
    assert!(want.len() > 5);
    let o = ModeOptions {
        window: Some((a, bw)),
        target: 1.1,
        ..Default::default()
    };
    let sol = solve_modes(&mat, &o, |_| {}).unwrap();
    let got: Vec<C64> = sol.modes.iter().map(|m| m.omega).collect();
    assert_eq!(got.len(), want.len());
    assert!(match_sets(got, &want) < 1e-9);
}

#[test]
fn bad_input_is_refused() {
    let l = Lattice::fcc();
    let m = model(l.clone(), 0.05, 1.0, 0.5);
    let b = Block::uniform(&l, [1, 1, 1], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let err = |o: ModeOptions| solve_modes(&mat, &o, |_| {}).unwrap_err().to_string();
    assert!(err(opts(1.0, 0)).contains("nev"));
    assert!(err(opts(1.0, 49)).contains("nev"));
    assert!(err(opts(f64::NAN, 4)).contains("target"));
    let mut o = opts(1.0, 4);
    o.window = Some((1.0, 1.0));
    assert!(err(o).contains("window"));
    let mut o = opts(1.0, 4);
    o.tol = 0.0;
    assert!(err(o).contains("tol"));
}

/// A block so small that the Krylov space is the whole space (SC 3x1x1 free: 3 spheres,
/// 18 DOF, 12 mechanisms): the iteration used to stop one partial block short of the full
/// space and gave up after 300 restarts; now it takes the last partial block and the
/// Rayleigh-Ritz step is exact. Both paths agree with the dense linearisation.
#[test]
fn a_block_smaller_than_the_subspace_converges_exactly() {
    let l = Lattice::sc();
    let b = Block::uniform(&l, [3, 1, 1], Boundary::Free).unwrap();
    for (rd, path) in [
        (1.0, ModePath::ProportionalLanczos),
        (0.5, ModePath::ShiftInvertQep),
    ] {
        let m = model(l.clone(), 0.05, 1.0, rd);
        let mat = Matrices::assemble(&b, &m);
        let mut o = opts(2.0, 4);
        o.proportional = m.law.proportional_factor();
        let sol = solve_modes(&mat, &o, |_| {}).unwrap();
        assert_eq!(sol.path, path);
        let dense: Vec<C64> = dense_roots(&mat).unwrap().iter().map(|r| r.0).collect();
        let want = nearest_with_clusters(&dense, 2.0, 4);
        let got: Vec<C64> = sol.modes.iter().map(|m| m.omega).collect();
        assert_eq!(got.len(), want.len(), "rD {rd}: {got:?} vs {want:?}");
        assert!(match_sets(got, &want) < 1e-12, "rD {rd}");
    }
}

/// faer 0.24.4's real Schur form did not return on the companion matrix of this block (BCC
/// 3x2x2, free, periodic, free, rK = rD = zeta = 0: ran for minutes at 288 x 288); the finite
/// dense path uses the complex eigensolver, 0.07 s. Run on a thread so that a hang fails the
/// test instead of stalling the suite.
#[test]
fn the_dense_path_returns_on_a_companion_the_real_schur_form_stalls_on() {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let law = ContactLaw::nondimensional(0.0, 0.0, 0.0).unwrap();
        let model = Model::new(Lattice::bcc(), law, 0.4).unwrap();
        let block = Block::new(
            &model.lattice,
            [3, 2, 2],
            [Boundary::Free, Boundary::Periodic, Boundary::Free],
        )
        .unwrap();
        let mat = Matrices::assemble(&block, &model);
        let roots = dense_roots(&mat).unwrap();
        let worst = roots
            .iter()
            .map(|(w, x)| mat.backward_error(*w, x))
            .fold(0.0, f64::max);
        let _ = tx.send((roots.len(), mat.n, worst));
    });
    let (count, n, worst) = rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("the dense eigensolver did not return within 60 s");
    assert_eq!(count, 2 * n);
    assert!(worst <= 1e-10, "{worst:e}");
}
