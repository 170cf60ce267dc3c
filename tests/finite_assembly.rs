//! Block geometry and global M, D, K: symmetry, semidefiniteness, zero-energy modes derived
//! per lattice and boundary, rigid motions, and the reduction to the unit cell's Kbar(k),
//! Dbar(k) for Bloch waves at the periodic block's allowed wave vectors.

use faer::{Mat, Side};
use grainwave::bloch::matrices::hermitian_matrices;
use grainwave::finite::{Block, Boundary, Matrices};
use grainwave::model::{ContactLaw, Lattice, Model};
use num_complex::Complex64 as C64;

fn model(l: Lattice, rk: f64) -> Model {
    Model::new(l, ContactLaw::nondimensional(0.05, rk, 0.5).unwrap(), 0.4).unwrap()
}

/// Eigenvalues of the dense K (ascending).
fn k_eigs(mat: &Matrices) -> Vec<f64> {
    let (k, _) = mat.dense();
    let a = Mat::<f64>::from_fn(mat.n, mat.n, |i, j| k[i][j]);
    a.self_adjoint_eigenvalues(Side::Lower).unwrap()
}

/// Number of zero eigenvalues of K, with a clean gap asserted.
fn zero_modes(block: &Block, m: &Model) -> usize {
    let mat = Matrices::assemble(block, m);
    let ev = k_eigs(&mat);
    let top = ev.last().copied().unwrap();
    let zeros = ev.iter().filter(|v| v.abs() < 1e-11 * top).count();
    assert!(ev[0] > -1e-11 * top, "K not PSD: {}", ev[0]);
    if zeros < ev.len() {
        assert!(
            ev[zeros] > 1e-6 * top,
            "no clean gap after {zeros} zero modes: {}",
            ev[zeros]
        );
    }
    zeros
}

#[test]
fn contact_counts_and_positions() {
    // periodic: every sphere has Z contacts, Z/2 counted per sphere
    for (l, z) in [
        (Lattice::fcc(), 12),
        (Lattice::bcc(), 8),
        (Lattice::sc(), 6),
    ] {
        let b = Block::uniform(&l, [3, 2, 4], Boundary::Periodic).unwrap();
        assert_eq!(b.contacts().len(), b.len() * z / 2);
        let per = [4, 2, 1][[12, 8, 6].iter().position(|&v| v == z).unwrap()];
        assert_eq!(b.len(), 24 * per);
        // each contact joins spheres at distance 2 (modulo the periods)
        let lens = b.lengths();
        for c in b.contacts() {
            let (xp, xq) = (b.positions()[c.p], b.positions()[c.q]);
            for i in 0..3 {
                let d = (xp[i] + 2.0 * c.n[i] - xq[i]) / lens[i];
                assert!((d - d.round()).abs() < 1e-12);
            }
        }
    }
    // free simple cubic 2x3x4: contacts = sum over axes of (N_i - 1) N_j N_k
    let b = Block::uniform(&Lattice::sc(), [2, 3, 4], Boundary::Free).unwrap();
    assert_eq!(b.contacts().len(), 12 + 2 * 2 * 4 + 3 * 2 * 3);
    for c in b.contacts() {
        let (xp, xq) = (b.positions()[c.p], b.positions()[c.q]);
        for i in 0..3 {
            assert!((xp[i] + 2.0 * c.n[i] - xq[i]).abs() < 1e-12);
        }
    }
    assert!(Block::uniform(&Lattice::fcc(), [0, 1, 1], Boundary::Free).is_err());
}

#[test]
fn k_and_d_symmetric_psd() {
    for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let m = model(l.clone(), 0.7);
        for bd in [Boundary::Periodic, Boundary::Free] {
            let b = Block::uniform(&l, [2, 2, 2], bd).unwrap();
            let mat = Matrices::assemble(&b, &m);
            let (k, d) = mat.dense();
            for i in 0..mat.n {
                for j in 0..mat.n {
                    assert_eq!(k[i][j], k[j][i]);
                    assert_eq!(d[i][j], d[j][i]);
                }
            }
            let ev = k_eigs(&mat);
            assert!(ev[0] > -1e-12 * ev[ev.len() - 1]);
            let a = Mat::<f64>::from_fn(mat.n, mat.n, |i, j| d[i][j]);
            let ed = a.self_adjoint_eigenvalues(Side::Lower).unwrap();
            assert!(ed[0] > -1e-12 * ed[ed.len() - 1]);
        }
    }
}

#[test]
fn rigid_motions_are_free() {
    let m = model(Lattice::fcc(), 0.8);
    let b = Block::uniform(&Lattice::fcc(), [2, 3, 2], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let w = [0.3, -0.7, 0.5];
    let x: Vec<C64> = b
        .positions()
        .iter()
        .flat_map(|p| {
            let u = [
                w[1] * p[2] - w[2] * p[1],
                w[2] * p[0] - w[0] * p[2],
                w[0] * p[1] - w[1] * p[0],
            ];
            [u[0], u[1], u[2], w[0], w[1], w[2]].map(|v| C64::new(v, 0.0))
        })
        .collect();
    let mut y = vec![C64::new(0.0, 0.0); mat.n];
    mat.apply_sym(&mat.k, &x, &mut y);
    let ny: f64 = y.iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(ny < 1e-13, "K (rigid rotation) = {ny}");
    mat.apply_sym(&mat.d, &x, &mut y);
    assert!(y.iter().map(|v| v.norm()).fold(0.0, f64::max) < 1e-13);
}

/// Zero modes of K = sum over the allowed k of dim null Kbar(k) (Bloch decomposition).
/// Derived (see the module docs of the finite block tests):
/// * FCC: null Kbar(k) = 3 at k = 0 (translations), else 0.
/// * BCC: 3 at Gamma, 3 at H = (2 pi/a)(0,1,0) (the two simple cubic sublattices counter-
///   rotate: all c = cos(k.n) = 0); H is allowed for every N (j = N < 2N).
/// * SC: 3 at Gamma; at k with two components pi/2 (e.g. (pi/2, pi/2, kz)) one spin mode about
///   the third axis (checkerboard gears in each layer; spins about contact normals are free);
///   three at R = (pi/2, pi/2, pi/2). pi/2 is allowed iff that axis has an even N.
#[test]
fn zero_modes_periodic() {
    let fcc = Lattice::fcc();
    assert_eq!(
        zero_modes(
            &Block::uniform(&fcc, [2, 2, 2], Boundary::Periodic).unwrap(),
            &model(fcc.clone(), 0.7)
        ),
        3
    );
    assert_eq!(
        zero_modes(
            &Block::uniform(&fcc, [1, 2, 3], Boundary::Periodic).unwrap(),
            &model(fcc.clone(), 0.7)
        ),
        3
    );
    let bcc = Lattice::bcc();
    for cells in [[2, 2, 2], [3, 2, 1], [3, 3, 3]] {
        let b = Block::uniform(&bcc, cells, Boundary::Periodic).unwrap();
        assert_eq!(zero_modes(&b, &model(bcc.clone(), 0.7)), 6, "bcc {cells:?}");
    }
    let sc = Lattice::sc();
    let predict = |n: [usize; 3]| {
        let even = n.map(|v| v % 2 == 0);
        let mut z = 3;
        if even.iter().all(|&e| e) {
            z += 3; // R
        }
        // lines along axis i: the other two even; count k_i != pi/2
        for i in 0..3 {
            let (a, b) = ((i + 1) % 3, (i + 2) % 3);
            if even[a] && even[b] {
                z += n[i] - usize::from(even[i]);
            }
        }
        z
    };
    for cells in [[2, 2, 2], [4, 2, 2], [3, 3, 3], [2, 2, 3], [4, 4, 2]] {
        let b = Block::uniform(&sc, cells, Boundary::Periodic).unwrap();
        assert_eq!(
            zero_modes(&b, &model(sc.clone(), 0.7)),
            predict(cells),
            "sc {cells:?}"
        );
    }
}

/// Free blocks. FCC: exactly the 6 rigid-body modes. SC (each N_i >= 2): 6 rigid modes plus
/// N_x + N_y + N_z layer gear modes (u = 0, theta_z = (-1)^(x+y) f(z): each z layer is a
/// checkerboard of gears; spins about the z contacts between layers cost nothing).
#[test]
fn zero_modes_free() {
    let fcc = Lattice::fcc();
    for cells in [[1, 1, 1], [2, 2, 2], [2, 1, 3]] {
        let b = Block::uniform(&fcc, cells, Boundary::Free).unwrap();
        assert_eq!(zero_modes(&b, &model(fcc.clone(), 0.7)), 6, "fcc {cells:?}");
    }
    let sc = Lattice::sc();
    for cells in [[2, 2, 2], [2, 3, 4], [3, 3, 3]] {
        let b = Block::uniform(&sc, cells, Boundary::Free).unwrap();
        let want = 6 + cells.iter().sum::<usize>();
        assert_eq!(
            zero_modes(&b, &model(sc.clone(), 0.7)),
            want,
            "sc {cells:?}"
        );
    }
}

/// Free BCC (each N_i >= 2): 6 rigid modes, 3 sublattice gear modes (theta_A = -theta_B,
/// u = 0), 3 rolling modes per sphere with one contact (u = n x theta), 1 per sphere with two
/// contacts (theta along n1 - n2, u = n1 x theta), and one more collective surface mechanism
/// (found numerically, not derived): 10 + 3 n1 + n2.
#[test]
fn zero_modes_free_bcc() {
    let bcc = Lattice::bcc();
    for cells in [[2, 2, 2], [2, 3, 4], [3, 3, 3]] {
        let b = Block::uniform(&bcc, cells, Boundary::Free).unwrap();
        let mut deg = vec![0usize; b.len()];
        for c in b.contacts() {
            deg[c.p] += 1;
            deg[c.q] += 1;
        }
        let n1 = deg.iter().filter(|&&d| d == 1).count();
        let n2 = deg.iter().filter(|&&d| d == 2).count();
        assert_eq!(n1, 2);
        let z = zero_modes(&b, &model(bcc.clone(), 0.7));
        assert_eq!(z, 10 + 3 * n1 + n2, "bcc free {cells:?}");
    }
}

#[test]
fn bloch_reduction_at_allowed_k() {
    for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let m = model(l.clone(), 0.7);
        let b = Block::uniform(&l, [2, 3, 2], Boundary::Periodic).unwrap();
        let mat = Matrices::assemble(&b, &m);
        let ks = b.allowed_wave_vectors().unwrap();
        assert_eq!(ks.len(), b.len(), "{:?}", l.kind());
        let u0 = [
            C64::new(0.3, -0.1),
            C64::new(-0.2, 0.5),
            C64::new(0.9, 0.0),
            C64::new(0.1, 0.1),
            C64::new(-0.4, 0.2),
            C64::new(0.05, -0.7),
        ];
        for rk in ks.iter().step_by(3) {
            let (kbar, dbar) = hermitian_matrices(&m, *rk);
            let phase: Vec<C64> = b
                .positions()
                .iter()
                .map(|x| C64::from_polar(1.0, -(rk[0] * x[0] + rk[1] * x[1] + rk[2] * x[2])))
                .collect();
            let x: Vec<C64> = (0..mat.n).map(|i| u0[i % 6] * phase[i / 6]).collect();
            let mut y = vec![C64::new(0.0, 0.0); mat.n];
            for (vals, bar) in [(&mat.k, &kbar), (&mat.d, &dbar)] {
                mat.apply_sym(vals, &x, &mut y);
                for p in 0..b.len() {
                    for i in 0..6 {
                        let want: C64 = (0..6).map(|j| bar[i][j] * u0[j]).sum::<C64>() * phase[p];
                        assert!(
                            (y[6 * p + i] - want).norm() < 1e-12,
                            "{:?} k={rk:?} p={p} i={i}: {} vs {}",
                            l.kind(),
                            y[6 * p + i],
                            want
                        );
                    }
                }
            }
        }
    }
}

/// The factor forms (sum over contacts of Delta^T S Delta, Delta^T Dc Delta) are the quadratic
/// forms of the assembled K and D, for every lattice and boundary.
#[test]
fn factor_forms_are_the_quadratic_forms_of_k_and_d() {
    let mut seed = 0x1234_5678_9abc_def1u64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        for b in [Boundary::Periodic, Boundary::Free] {
            let block = Block::new(&l, [2, 3, 2], [b, Boundary::Free, b]).unwrap();
            let mat = Matrices::assemble(&block, &model(l.clone(), 0.7));
            let x: Vec<C64> = (0..mat.n).map(|_| C64::new(rnd(), rnd())).collect();
            let mut kx = vec![C64::new(0.0, 0.0); mat.n];
            let mut dx = vec![C64::new(0.0, 0.0); mat.n];
            mat.apply_sym(&mat.k, &x, &mut kx);
            mat.apply_sym(&mat.d, &x, &mut dx);
            let q = |y: &[C64]| -> f64 { x.iter().zip(y).map(|(a, b)| (a.conj() * b).re).sum() };
            let (fk, fd) = mat.forms(&x);
            assert!((fk - q(&kx)).abs() <= 1e-12 * fk, "{fk} {}", q(&kx));
            assert!((fd - q(&dx)).abs() <= 1e-12 * fd, "{fd} {}", q(&dx));
            let mx: f64 = x.iter().zip(&mat.mass).map(|(a, m)| a.norm_sqr() * m).sum();
            assert_eq!(mat.mass_form(&x), mx);
        }
    }
}

/// The rigid-body modes: M-orthonormal, annihilated by K and D to rounding, and as many as
/// the boundaries allow (a rotation about an axis survives only if both other axes are free).
#[test]
fn rigid_modes_are_exact_null_vectors_of_k_and_d() {
    use Boundary::{Free as F, Periodic as P};
    for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        for (bd, count) in [
            ([F, F, F], 6),
            ([P, P, P], 3),
            ([F, F, P], 4),
            ([P, F, F], 4),
            ([P, P, F], 3),
        ] {
            let block = Block::new(&l, [2, 2, 3], bd).unwrap();
            let mat = Matrices::assemble(&block, &model(l.clone(), 0.7));
            let modes = mat.rigid_modes();
            assert_eq!(modes.len(), count, "{:?} {bd:?}", l.kind());
            let (_, nd, nk) = mat.norms();
            for (a, t) in modes.iter().enumerate() {
                for (b, s) in modes.iter().enumerate() {
                    let dot: f64 = (0..mat.n).map(|i| t[i] * s[i] * mat.mass[i]).sum();
                    let want = if a == b { 1.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-14, "{dot}");
                }
                let x: Vec<C64> = t.iter().map(|&v| C64::new(v, 0.0)).collect();
                let mut kx = vec![C64::new(0.0, 0.0); mat.n];
                let mut dx = vec![C64::new(0.0, 0.0); mat.n];
                mat.apply_sym(&mat.k, &x, &mut kx);
                mat.apply_sym(&mat.d, &x, &mut dx);
                let nx: f64 = t.iter().map(|v| v * v).sum::<f64>().sqrt();
                let nr = |y: &[C64]| y.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
                assert!(nr(&kx) <= 1e-14 * nk * nx, "{:e}", nr(&kx) / (nk * nx));
                assert!(nr(&dx) <= 1e-14 * nd * nx, "{:e}", nr(&dx) / (nd * nx));
            }
        }
    }
}

/// The Gershgorin bound on |w| holds for every root of the dense spectrum (every lattice,
/// periodic and free, general damping, and an overdamped law whose fast roots are the largest).
#[test]
fn root_bound_holds_for_every_dense_root() {
    for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        for (zeta, rd) in [(0.05, 0.5), (3.0, 2.0)] {
            for b in [Boundary::Periodic, Boundary::Free] {
                let law = ContactLaw::nondimensional(zeta, 0.7, rd).unwrap();
                let model = Model::new(l.clone(), law, 0.4).unwrap();
                let block = Block::uniform(&model.lattice, [2, 1, 2], b).unwrap();
                let mat = Matrices::assemble(&block, &model);
                let top = grainwave::finite::eigs::dense_roots(&mat)
                    .unwrap()
                    .iter()
                    .map(|(w, _)| w.norm())
                    .fold(0.0, f64::max);
                let bound = mat.root_bound();
                assert!(
                    top <= bound,
                    "{:?} {b:?} zeta {zeta}: {top} > {bound}",
                    l.kind()
                );
                // and it is not vacuous: within a factor of 4 of the top root
                assert!(
                    bound <= 4.0 * top,
                    "{:?} {b:?} zeta {zeta}: {bound} vs {top}",
                    l.kind()
                );
            }
        }
    }
}

/// The Lanczos estimate of the top of M^-1/2 A M^-1/2 (A = D, K) lies above the dense
/// eigenvalue and within 2 % of it, and never above Gershgorin (every lattice, periodic and
/// free, two laws).
#[test]
fn top_eigenvalue_is_tight_from_above() {
    for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        for (zeta, rk, rd) in [(0.05, 1.0, 0.5), (3.0, 0.3, 2.0)] {
            for b in [Boundary::Periodic, Boundary::Free] {
                let law = ContactLaw::nondimensional(zeta, rk, rd).unwrap();
                let model = Model::new(l.clone(), law, 0.4).unwrap();
                let block = Block::uniform(&model.lattice, [3, 2, 3], b).unwrap();
                let mat = Matrices::assemble(&block, &model);
                let (k, d) = mat.dense();
                for (name, a, val) in [("K", &k, &mat.k), ("D", &d, &mat.d)] {
                    let n = mat.n;
                    let s = |i: usize| 1.0 / mat.mass[i].sqrt();
                    let m = Mat::<f64>::from_fn(n, n, |i, j| s(i) * a[i][j] * s(j));
                    let e = m.self_adjoint_eigen(Side::Lower).unwrap();
                    let exact = (0..n).map(|i| e.S()[i]).fold(f64::MIN, f64::max);
                    let est = mat.top_eigenvalue(val);
                    let what = format!("{:?} {b:?} zeta {zeta} {name}", l.kind());
                    assert!(est >= exact, "{what}: {est} below {exact}");
                    assert!(est <= 1.02 * exact, "{what}: {est} against {exact}");
                }
            }
        }
    }
}
