//! The extremes suite: every case correct to its stated tolerance or refused with a clear
//! reason, never silently wrong.
//!
//! * Bloch solver at zeta = 0, 1e-8, critical +- 1e-8, 1; rK = 0; rK = rD = 0; k = 0, 1e-6 and
//!   the zone corners (FCC X L W K, BCC H N P, SC X M R): the 218 cases of
//!   tests/reference/bloch_roots.json (60 digits). tests/bloch_reference.rs holds the full
//!   per-root checks; here the suite checks that the reference still covers every extreme,
//!   and that no automatic solve is unverified or off its tolerance.
//! * Physical unit scales from 1e-9 to 1e9 (glass bead R = 1e-4 m beside a boulder R = 10 m,
//!   kn from 1e-3 to 1e12 N/m).
//! * Finite blocks: a target exactly at an eigenvalue, a target of 0, nev larger than the modes
//!   in a window (and larger than the block has).
//! * The scaling of the companion linearisation, before and after.

use grainwave::analysis::tradeoff::{
    bloch_dense, companion_eig_scaled, load_reference, qep_backward_error, root_errors,
    worst_root_error, ReferenceCase, Scaling,
};
use grainwave::analysis::validate::{validate_periodic, Searched};
use grainwave::bloch::matrices::hermitian_matrices;
use grainwave::bloch::solve::hermitian_backward_error;
use grainwave::bloch::{BlochSolver, PathChoice};
use grainwave::finite::{
    eigs::dense_roots, solve_modes, Block, Boundary, Matrices, ModeOptions, ModePath, ModeSolution,
};
use grainwave::model::{ContactLaw, Lattice, LatticeKind, Model, Scales};
use grainwave::qep::omega_from_lambda;
use num_complex::Complex64 as C64;

fn reference() -> Vec<ReferenceCase> {
    load_reference(include_str!("reference/bloch_roots.json")).unwrap()
}

// ---------------------------------------------------------------- Bloch extremes

#[test]
fn reference_covers_every_bloch_extreme() {
    let cases = reference();
    let has_law = |f: &dyn Fn(&ContactLaw) -> bool| cases.iter().any(|c| f(&c.model.law));
    let zc = 1.0 / (2.0 * 10f64.sqrt()); // critical zeta of the FCC Gamma optical mode, rK = rD = 1
    assert!(has_law(&|l| l.zeta() == 0.0), "zeta = 0");
    assert!(has_law(&|l| l.zeta() == 1e-8), "zeta = 1e-8");
    assert!(has_law(&|l| l.zeta() == 1.0), "zeta = 1");
    assert!(
        has_law(&|l| (l.zeta() - (zc + 1e-8)).abs() < 1e-12),
        "critical + 1e-8"
    );
    assert!(
        has_law(&|l| (l.zeta() - (zc - 1e-8)).abs() < 1e-12),
        "critical - 1e-8"
    );
    assert!(has_law(&|l| l.rk() == 0.0 && l.rd() > 0.0), "rK = 0");
    assert!(has_law(&|l| l.rk() == 0.0 && l.rd() == 0.0), "rK = rD = 0");
    for (lat, names) in [
        (LatticeKind::Fcc, vec!["gamma", "tiny", "X", "L", "W", "K"]),
        (LatticeKind::Bcc, vec!["gamma", "tiny", "H", "N", "P"]),
        (LatticeKind::Sc, vec!["gamma", "tiny", "X", "M", "R"]),
    ] {
        for n in names {
            assert!(
                cases.iter().any(|c| c.lattice == lat && c.kname == n),
                "{lat} {n} missing from the reference"
            );
        }
    }
    // k = 1e-6 exactly
    assert!(cases
        .iter()
        .any(|c| c.kname == "tiny" && c.k.contains(&1e-6)));
}

/// Auto path on all 218 cases: verified, rounding-level backward error, roots within the
/// stated tolerance (1e-13 relative; 1e-7 where two roots coalesce at critical damping, the
/// sqrt(eps) limit; 2e-13 at zeta = 1 as in tests/bloch_reference.rs).
#[test]
fn bloch_extremes_are_verified_and_within_tolerance() {
    let mut bad = Vec::new();
    for c in reference() {
        let s = BlochSolver::new(c.model.clone()).unwrap();
        let p = s.solve(c.k, None).unwrap();
        let got: Vec<C64> = p.all_roots().iter().map(|r| r.omega).collect();
        let errs = root_errors(&got, &c.roots);
        let (plain, coalescing) = (errs.plain, errs.coalescing);
        let tol = if c.law_name.starts_with("near_critical") {
            1e-7
        } else if c.law_name == "overdamped" {
            2e-13
        } else {
            1e-13
        };
        // exact zeros within 1e-12 absolute
        if !p.verified
            || plain > tol
            || coalescing > 1e-7
            || errs.zero > 1e-12
            || p.max_backward_error() > 1e-14
        {
            bad.push(format!(
                "{} {} {}: verified {}, error {plain:.1e} (tol {tol:.0e}), coalescing roots {coalescing:.1e} (tol 1e-7), backward {:.1e}",
                c.lattice,
                c.law_name,
                c.kname,
                p.verified,
                p.max_backward_error()
            ));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The dense path on request is weaker at the extremes (tests/bloch_reference.rs); where it is
/// off by more than 1e-6 its completeness checks must say so (verified = false).
#[test]
fn dense_path_flags_its_own_failures() {
    let mut silent = Vec::new();
    let mut flagged = 0;
    for c in reference() {
        let mut s = BlochSolver::new(c.model.clone()).unwrap();
        s.path = PathChoice::Dense;
        let p = s.solve(c.k, None).unwrap();
        let got: Vec<C64> = p.all_roots().iter().map(|r| r.omega).collect();
        let e = root_errors(&got, &c.roots);
        if e.plain > 1e-6 || e.zero > 1e-6 {
            if p.verified {
                silent.push(format!("{} {} {}: {e:?}", c.lattice, c.law_name, c.kname));
            } else {
                flagged += 1;
            }
        }
    }
    assert!(silent.is_empty(), "unflagged: {}", silent.join("\n"));
    eprintln!("dense path: {flagged} cases off by > 1e-6, all flagged unverified");
}

/// Strong non-proportional damping, where branches are overdamped over part of the zone, and
/// rK = 0 (rotations without stiffness: a triple root at exactly 0); the [001] and [111] axes
/// keep exact TA and TO pairs. The dense fallback now splits rounding-split real double roots,
/// keeps refined roots at their own companion root, snaps zero roots to 0 and rebuilds
/// inexact or collapsed cluster members from the null space of Q. Before, a scan of 144,000
/// points over lattices, zeta 0-3, rK and rD 0-10 and five directions had 294 points failing
/// their checks and this test failed on 73 of its first 6,000 points. Every point must pass its
/// completeness checks, every root be backward stable, and the 12 roots must satisfy the
/// trace identity of the QEP (an independent check).
#[test]
fn overdamped_sweeps_pass_their_completeness_checks() {
    let mut bad = Vec::new();
    for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let laws = [
            (0.5, 1.0, 0.5),
            (1.0, 1.0, 0.5),
            (2.0, 1.0, 0.5),
            (5.0, 1.0, 0.5),
            (20.0, 1.0, 0.5),
            // rK = 0: rotations without stiffness (a triple root at exactly 0), and small rK
            // with strong tangential damping (a slow double rotational root)
            (0.3, 0.0, 10.0),
            (1.0, 0.0, 10.0),
            (3.0, 0.0, 1.0),
            (3.0, 0.0, 10.0),
            (1.0, 0.1, 10.0),
            (3.0, 0.1, 10.0),
        ];
        for (zeta, rk, rd) in laws {
            let model = Model::new(
                lat.clone(),
                ContactLaw::nondimensional(zeta, rk, rd).unwrap(),
                0.4,
            )
            .unwrap();
            let solver = BlochSolver::new(model.clone()).unwrap();
            for dir in [
                [0.0, 0.0, 1.0],
                [1.0, 1.0, 1.0],
                [0.3, -0.5, 0.8],
                [0.1, 0.2, 0.97],
            ] {
                let khats = grainwave::bloch::sweep::logspace(0.01, 1.0, 200);
                let ks = grainwave::bloch::sweep::straight_line(dir, &khats);
                let sweep = solver.sweep(&ks, Some(dir)).unwrap();
                for sp in &sweep.points {
                    let p = &sp.point;
                    let roots = p.all_roots();
                    let worst = roots.iter().map(|r| r.backward_error).fold(0.0, f64::max);
                    // sum of the 12 roots lambda = j w is -trace(M^-1 D) (real form: D real)
                    let (_, dbar) = hermitian_matrices(&model, p.k);
                    let m = [1.0, 1.0, 1.0, model.q, model.q, model.q];
                    let trace: f64 = (0..6).map(|i| dbar[i][i].re / m[i]).sum();
                    let sum: C64 = roots.iter().map(|r| C64::new(0.0, 1.0) * r.omega).sum();
                    let scale: f64 = roots.iter().map(|r| r.omega.norm()).sum();
                    if !p.verified || worst > 1e-13 || (sum + trace).norm() > 1e-11 * scale {
                        bad.push(format!(
                            "{:?} zeta {zeta} rK {rk} rD {rd} k {:?}: verified {}, eta {worst:e}, trace {:e}",
                            lat.kind(),
                            p.k,
                            p.verified,
                            (sum + trace).norm()
                        ));
                    }
                }
            }
        }
    }
    assert!(bad.is_empty(), "{} points:\n{}", bad.len(), bad.join("\n"));
}

/// A zero-energy mechanism away from k = 0: a planar square list of normals has an
/// out-of-plane mode (z translation with rotations) of exactly zero frequency at in-plane k.
/// The proportional path took w = sqrt(mu) of Jacobi's mu (error eps ||K||) and reported
/// 1.2e-8; the general path, the dense path and now the proportional one put it below 1e-12.
#[test]
fn a_mechanism_at_nonzero_k_is_an_exact_zero_on_every_path() {
    let planar = Lattice::from_normals(vec![
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
    ])
    .unwrap();
    let k = [0.3, 0.2, 0.0];
    for (rd, path) in [
        (1.0, PathChoice::Auto),
        (0.5, PathChoice::Auto),
        (0.5, PathChoice::Dense),
    ] {
        let model = Model::new(
            planar.clone(),
            ContactLaw::nondimensional(0.05, 1.0, rd).unwrap(),
            0.4,
        )
        .unwrap();
        let mut s = BlochSolver::new(model).unwrap();
        s.path = path;
        let p = s.solve(k, None).unwrap();
        let roots = p.all_roots();
        let zeros = roots.iter().filter(|r| r.omega.norm() <= 1e-12).count();
        assert!(
            zeros >= 2,
            "rD {rd} {:?}: {:?}",
            p.path,
            roots.iter().map(|r| r.omega).collect::<Vec<_>>()
        );
        // the others are ordinary roots, far from zero
        assert!(roots
            .iter()
            .all(|r| r.omega.norm() <= 1e-12 || r.omega.norm() > 1e-3));
    }
}

/// SC on its zone-edge line kx = ky = pi/2 (R k) has a free mode at every kz. With heavy
/// tangential damping the general path fails its checks there and the dense path ran: its
/// refinement gave up and the free mode came back as w = +-3.0e-8j (one root growing).
#[test]
fn a_free_mode_on_the_simple_cubic_zone_edge_is_exact_under_heavy_damping() {
    let h = std::f64::consts::FRAC_PI_2;
    for (zeta, rk, rd, kz) in [
        (0.3, 1.0, 3.0, std::f64::consts::FRAC_PI_3),
        (0.3, 1.0, 3.0, 0.7),
        (1.0, 0.5, 2.0, 1.1),
        (0.05, 1.0, 0.5, 0.4),
    ] {
        let model = Model::new(
            Lattice::sc(),
            ContactLaw::nondimensional(zeta, rk, rd).unwrap(),
            0.1,
        )
        .unwrap();
        for path in [PathChoice::Auto, PathChoice::Dense] {
            let mut s = BlochSolver::new(model.clone()).unwrap();
            s.path = path;
            let p = s.solve([h, h, kz], None).unwrap();
            let roots = p.all_roots();
            let name = format!("zeta {zeta} rK {rk} rD {rd} kz {kz} {path:?}");
            assert!(p.verified, "{name}: unverified");
            let zeros = roots.iter().filter(|r| r.omega.norm() <= 1e-12).count();
            assert_eq!(
                zeros,
                2,
                "{name}: {:?}",
                roots.iter().map(|r| r.omega).collect::<Vec<_>>()
            );
            // nothing grows, and the rest is far from zero
            assert!(roots.iter().all(|r| r.omega.im >= -1e-12), "{name}");
            assert!(roots
                .iter()
                .all(|r| r.omega.norm() <= 1e-12 || r.omega.norm() > 1e-3));
            assert!(p.max_backward_error() <= 1e-14, "{name}");
        }
    }
    // nearly defective: at rK = 0 the free rotation's damping vanishes only to rounding at
    // this k (true roots 0 and 3e-14j); the companion's vectors carried errors of 1e-7 and
    // the pair came back as w = +-5.1e-9
    let model = Model::new(
        Lattice::sc(),
        ContactLaw::nondimensional(3.0, 0.0, 0.5).unwrap(),
        2.0,
    )
    .unwrap();
    let k = [2.0 * std::f64::consts::PI / 3.0, h, h];
    for path in [PathChoice::Auto, PathChoice::Dense] {
        let mut s = BlochSolver::new(model.clone()).unwrap();
        s.path = path;
        let p = s.solve(k, None).unwrap();
        assert!(p.verified, "{path:?}");
        for r in p.all_roots() {
            assert!(
                r.omega.norm() <= 1e-12 || r.omega.norm() > 1e-3,
                "{path:?}: root {}",
                r.omega
            );
        }
    }
}

/// The free rotation about x on the simple cubic zone edge ky = kz = pi/2 at rK = 0, where
/// null K (the three rotations) and null D meet: 4 exact zeros (one free mode, a defective
/// double root, and two simple zeros beside decay roots). The companion split the double
/// root into +-4.2e-9 and mixed its vector with the simple zeros' (0.6 % of its mass left
/// on the free rotation), so the point failed its checks with backward errors of 1.7e-9
/// and the finite block SC 5x4x4 counted a Bloch root missing (a random scan, session 15).
/// The zeros are now counted from the structure, dim null K + dim (null K ∩ null D).
#[test]
fn structural_zeros_on_the_simple_cubic_zone_edge_are_exact() {
    let h = std::f64::consts::FRAC_PI_2;
    for (zeta, q) in [(1.0, 0.582), (0.3, 2.0), (3.0, 0.1)] {
        let model = Model::new(
            Lattice::sc(),
            ContactLaw::nondimensional(zeta, 0.0, 0.5).unwrap(),
            q,
        )
        .unwrap();
        for kx in [0.3, 1.0, 0.6 * std::f64::consts::PI, 2.5] {
            for path in [PathChoice::Auto, PathChoice::Dense] {
                let mut s = BlochSolver::new(model.clone()).unwrap();
                s.path = path;
                let p = s.solve([kx, h, h], None).unwrap();
                let name = format!("zeta {zeta} Q {q} kx {kx} {path:?}");
                assert!(p.verified, "{name}: unverified");
                let roots = p.all_roots();
                let zeros = roots.iter().filter(|r| r.omega.norm() == 0.0).count();
                assert_eq!(
                    zeros,
                    4,
                    "{name}: {:?}",
                    roots.iter().map(|r| r.omega).collect::<Vec<_>>()
                );
                assert!(
                    roots
                        .iter()
                        .all(|r| r.omega.norm() == 0.0 || r.omega.norm() > 1e-3),
                    "{name}"
                );
                assert!(
                    p.max_backward_error() <= 1e-14,
                    "{name}: {:e}",
                    p.max_backward_error()
                );
                // the free mode: both of its roots zero, on the rotation about x alone
                let free: Vec<_> = p
                    .modes
                    .iter()
                    .filter(|m| m.root.omega.norm() == 0.0 && m.partner.omega.norm() == 0.0)
                    .collect();
                assert_eq!(free.len(), 1, "{name}");
                let u = free[0].root.vector;
                assert!((u[3].norm() - 1.0).abs() <= 1e-12, "{name}: {u:?}");
            }
        }
    }
}

// ---------------------------------------------------------------- physical unit scales

/// (label, radius [m], mass [kg]): 1e-9 to 1e9 around a glass bead and a boulder.
fn particles() -> Vec<(&'static str, f64, f64)> {
    vec![
        ("nano", 1e-9, 1e-9),
        ("glass bead", 1e-4, Scales::sphere_mass(1e-4, 2500.0)),
        ("unit", 1.0, 1.0),
        ("boulder", 10.0, Scales::sphere_mass(10.0, 2700.0)),
        ("giga", 1e3, 1e9),
    ]
}

#[test]
fn physical_scales_give_the_same_nondimensional_roots_and_scale_exactly() {
    let (zeta, rk, rd) = (0.05, 0.7, 0.4);
    let reference_law = ContactLaw::nondimensional(zeta, rk, rd).unwrap();
    let ks = [
        [0.3, -0.5, 0.7],
        [0.0, 0.0, 1e-6],
        [0.0, 0.0, 0.0],
        Lattice::fcc()
            .symmetry_points()
            .iter()
            .find(|p| p.name == "X")
            .unwrap()
            .rk,
    ];
    let want_solver =
        BlochSolver::new(Model::new(Lattice::fcc(), reference_law, 0.4).unwrap()).unwrap();
    let mut checked = 0;
    for (label, radius, mass) in particles() {
        for kn in [1e-9, 1e-3, 1.0, 1e3, 1e6, 1e9, 1e12] {
            let dn = 2.0 * zeta * (kn * mass).sqrt();
            let law = ContactLaw::physical(kn, rk * kn, dn, rd * dn, mass).unwrap();
            let model = Model::new(Lattice::fcc(), law, 0.4).unwrap();
            let solver = BlochSolver::new(model.clone()).unwrap();
            let scales = Scales::new(radius, mass, kn).unwrap();
            let w_unit = (kn / mass).sqrt();
            for &k in &ks {
                let got = solver.solve(k, None).unwrap();
                let want = want_solver.solve(k, None).unwrap();
                let g: Vec<C64> = got.all_roots().iter().map(|r| r.omega).collect();
                let w: Vec<C64> = want.all_roots().iter().map(|r| r.omega).collect();
                // identical non-dimensional roots (zeros: |w| < 1e-12 absolute)
                let e = worst_root_error(&g, &w);
                assert!(e <= 1e-14, "{label} kn={kn:e} k={k:?}: {e:e}");
                // physical roots: w = what sqrt(kn/m), checked on the QEP in SI units:
                // -w^2 m M + j w sqrt(kn m) Dbar + kn Kbar, with U = [u; R theta]
                let (kbar, dbar) = hermitian_matrices(&model, k);
                let c = (kn * mass).sqrt();
                let kp = kbar.map(|r| r.map(|v| v * kn));
                let dp = dbar.map(|r| r.map(|v| v * c));
                let mp = model.mass_diagonal().map(|v| v * mass);
                for r in got.all_roots() {
                    let wp = C64::new(scales.omega(r.omega.re), scales.omega(r.omega.im));
                    let rel =
                        (wp - r.omega * w_unit).norm() / (r.omega * w_unit).norm().max(1e-300);
                    assert!(rel <= 4.0 * f64::EPSILON, "{label}: scale {rel:e}");
                    let be = hermitian_backward_error(&mp, &kp, &dp, wp, &r.vector);
                    assert!(
                        be <= 1e-14,
                        "{label} kn={kn:e} k={k:?}: SI backward error {be:e} at w = {wp}"
                    );
                }
                // wave vector: k [1/m] = (R k) / R
                let kphys = scales.wavenumber(k[0]);
                assert!((kphys * radius - k[0]).abs() <= 2.0 * f64::EPSILON * k[0].abs());
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 5 * 7 * 4);
    // the scales themselves: 1e-9 .. 1e9 decades apart, same time scale formula
    let bead = Scales::new(1e-4, Scales::sphere_mass(1e-4, 2500.0), 1e3).unwrap();
    let boulder = Scales::new(10.0, Scales::sphere_mass(10.0, 2700.0), 1e12).unwrap();
    assert!(bead.mass < 1.1e-8 && boulder.mass > 1.1e7);
    assert!((bead.time() - (bead.mass / 1e3).sqrt()).abs() <= 1e-16 * bead.time());
}

#[test]
fn nonphysical_scales_are_refused_by_name() {
    for (r, m, k, name) in [
        (0.0, 1.0, 1.0, "radius"),
        (1.0, -1.0, 1.0, "mass"),
        (1.0, 1.0, f64::INFINITY, "kn"),
    ] {
        let e = Scales::new(r, m, k).unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
    }
    let e = ContactLaw::physical(1.0, 1.0, 1.0, 1.0, 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("mass"), "{e}");
    let e = ContactLaw::physical(f64::NAN, 1.0, 1.0, 1.0, 1.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("kn"), "{e}");
}

// ---------------------------------------------------------------- finite blocks

fn periodic(law: ContactLaw, n: usize) -> (Model, Block, Matrices) {
    let model = Model::new(Lattice::fcc(), law, 0.4).unwrap();
    let block = Block::uniform(&model.lattice, [n; 3], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &model);
    (model, block, mat)
}

/// The matrices of a 3x2x2 block with per-axis boundaries (Q = 0.4).
fn mixed_block(lattice: Lattice, law: ContactLaw, boundary: [Boundary; 3]) -> Matrices {
    let model = Model::new(lattice, law, 0.4).unwrap();
    let block = Block::new(&model.lattice, [3, 2, 2], boundary).unwrap();
    Matrices::assemble(&block, &model)
}

fn options(target: f64, nev: usize, law: &ContactLaw, general: bool) -> ModeOptions {
    ModeOptions {
        target,
        nev,
        proportional: law.proportional_factor(),
        general,
        max_cluster: 48,
        ..Default::default()
    }
}

/// Every Bloch root at the block's allowed wave vectors, with multiplicity.
fn bloch_roots_of_block(model: &Model, block: &Block) -> Vec<C64> {
    let s = BlochSolver::new(model.clone()).unwrap();
    block
        .allowed_wave_vectors()
        .unwrap()
        .iter()
        .flat_map(|&k| {
            s.solve(k, None)
                .unwrap()
                .all_roots()
                .iter()
                .map(|r| r.omega)
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn target_exactly_at_an_eigenvalue_is_perturbed_and_modes_come_back() {
    // undamped: the roots are real, so a real target can be exactly one of them
    let law = ContactLaw::nondimensional(0.0, 1.0, 0.5).unwrap();
    let (model, block, mat) = periodic(law, 2);
    let roots = bloch_roots_of_block(&model, &block);
    // an optical root at a zone-boundary wave vector of the block (Re w > 0, away from 0)
    let w0 = roots
        .iter()
        .filter(|w| w.re > 2.0)
        .map(|w| w.re)
        .fold(f64::INFINITY, f64::min);
    assert!(w0.is_finite() && w0 > 2.0);
    // also with a subspace as large as the whole space, whose Krylov relation reports zero
    // residuals: there the 12-fold cluster at the target came back with true residuals of
    // 1e-8 and backward errors of 1e-10 until the exhausted space's pairs were checked
    // against the operator and refined
    for (general, whole) in [(false, false), (true, false), (false, true), (true, true)] {
        let o = ModeOptions {
            max_dim: whole.then_some(2 * mat.n),
            ..options(w0, 12, &law, general)
        };
        let sol = solve_modes(&mat, &o, |_| {}).unwrap();
        let want_path = if general {
            ModePath::ShiftInvertQep
        } else {
            ModePath::ProportionalLanczos
        };
        assert_eq!(sol.path, want_path);
        assert!(
            sol.messages
                .iter()
                .any(|m| m.contains("singular") && m.contains("the target is an eigenvalue")),
            "general={general}: no message that the shift was perturbed: {:?}",
            sol.messages
        );
        assert!(sol.shift != C64::new(w0, 0.0), "the shift was not moved");
        // the eigenvalue at the target itself is found, to 1e-12
        let best = sol
            .modes
            .iter()
            .map(|m| (m.omega - w0).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(best <= 1e-12 * w0, "general={general}: nearest {best:e}");
        assert!(sol.modes.len() >= 12);
        let v = validate_periodic(&model, &block, &mat, &sol, Searched::Target(w0)).unwrap();
        assert!(
            v.max_rel_error <= 1e-10 && v.missing.is_empty(),
            "general={general}: error {:e}, missing {}",
            v.max_rel_error,
            v.missing.len()
        );
        for m in &sol.modes {
            assert!(
                m.backward_error <= 1e-13,
                "general={general}, whole={whole}: backward {:e} at {:?}",
                m.backward_error,
                m.omega
            );
        }
    }
}

#[test]
fn target_zero_finds_the_rigid_body_modes_with_a_message() {
    for (law, general) in [
        (ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(), true),
        (ContactLaw::nondimensional(0.05, 1.0, 1.0).unwrap(), false),
    ] {
        let (model, block, mat) = periodic(law, 2);
        let sol = solve_modes(&mat, &options(0.0, 12, &law, general), |_| {}).unwrap();
        assert!(
            sol.messages
                .iter()
                .any(|m| m.contains("target 0") && m.contains("rigid-body")),
            "{:?}",
            sol.messages
        );
        // three rigid translations of the periodic block, each a double root w = 0
        let zeros = sol.modes.iter().filter(|m| m.omega.norm() < 1e-6).count();
        assert_eq!(zeros, 6, "{:?}", sol.path);
        // the whole set, the defective zero cluster included (its double roots share vectors,
        // which the cluster rotation repeats), validates against the Bloch roots
        validates_at_target_zero(&model, &block, &mat, &sol);
        let roots = bloch_roots_of_block(&model, &block);
        let mut nonzero = 0;
        for m in sol.modes.iter().filter(|m| m.omega.norm() >= 1e-6) {
            let near = roots
                .iter()
                .map(|w| (w - m.omega).norm() / w.norm())
                .fold(f64::INFINITY, f64::min);
            // never silently wrong: the reported backward error accounts for the true error
            // (modes far from the singular shift converge to ~1e-9 at tol 1e-10, and say so)
            assert!(
                near <= 100.0 * m.backward_error + 1e-12 && m.backward_error <= 1e-8,
                "{:?}: {} off by {near:e}, backward error {:e}",
                sol.path,
                m.omega,
                m.backward_error
            );
            nonzero += 1;
        }
        assert!(nonzero >= 6, "{:?}: {nonzero}", sol.path);
        // the rigid-body modes (defective double roots) within the solver tolerance 1e-10
        for m in sol.modes.iter().filter(|m| m.omega.norm() < 1e-6) {
            assert!(m.backward_error <= 1e-10, "backward {:e}", m.backward_error);
        }
    }
}

/// A small periodic block whose wanted set at target 1 reaches w = 0 (FCC 1x1x3: 12 spheres):
/// the rigid translations' defective double roots came back scattered to +-5e-8 (and counted
/// as missing); they are deflated at every target now and reported exactly.
#[test]
fn rigid_translations_are_exact_when_a_nonzero_target_reaches_them() {
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap();
    let model = Model::new(Lattice::fcc(), law, 0.4).unwrap();
    let block = Block::uniform(&model.lattice, [1, 1, 3], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &model);
    let sol = solve_modes(&mat, &options(1.0, 6, &law, true), |_| {}).unwrap();
    let zeros: Vec<&C64> = sol
        .modes
        .iter()
        .map(|m| &m.omega)
        .filter(|w| w.norm() < 1e-3)
        .collect();
    assert_eq!(
        zeros.len(),
        6,
        "{:?}",
        sol.modes.iter().map(|m| m.omega).collect::<Vec<_>>()
    );
    assert!(zeros.iter().all(|w| w.norm() == 0.0), "{zeros:?}");
    assert!(
        sol.messages
            .iter()
            .any(|m| m.contains("rigid translations")),
        "{:?}",
        sol.messages
    );
    let v = validate_periodic(&model, &block, &mat, &sol, Searched::Target(1.0)).unwrap();
    assert!(v.missing.is_empty(), "{:?}", v.missing);
    assert!(v.max_rel_error <= 1e-12, "{}", v.max_rel_error);
}

#[test]
fn nev_beyond_the_modes_in_a_window_returns_exactly_the_window() {
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap();
    let (model, block, mat) = periodic(law, 2);
    let roots = bloch_roots_of_block(&model, &block);
    // the window spans the two lowest distinct positive Re w of the block's Bloch roots
    let mut re: Vec<f64> = roots.iter().map(|w| w.re).filter(|&r| r > 1e-6).collect();
    re.sort_by(f64::total_cmp);
    re.dedup_by(|x, y| (*x - *y).abs() <= 1e-9 * y.abs());
    assert!(re.len() >= 3);
    let (a, b) = (re[0] * (1.0 - 1e-6), 0.5 * (re[1] + re[2]));
    let inside = roots.iter().filter(|w| w.re >= a && w.re <= b).count();
    assert!(inside > 0 && inside < 100, "{inside}");
    // with a window, nev does not cut: asking for every root of the block (2 n) returns the
    // window's modes and nothing else
    let mut o = options(0.5 * (a + b), 2 * mat.n, &law, true);
    o.window = Some((a, b));
    let sol = solve_modes(&mat, &o, |_| {}).unwrap();
    assert_eq!(sol.modes.len(), inside);
    assert!(sol.modes.iter().all(|m| m.omega.re >= a && m.omega.re <= b));
    let v = validate_periodic(&model, &block, &mat, &sol, Searched::Window(a, b)).unwrap();
    assert!(
        v.passes(1e-10),
        "{:e} missing {}",
        v.max_rel_error,
        v.missing.len()
    );
    assert_eq!(v.required, inside);
    // without a window, more modes than the block has is refused, naming nev
    let e = solve_modes(&mat, &options(1.0, 2 * mat.n + 1, &law, true), |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("`nev`") && e.contains("2 x DOF"), "{e}");
    // all 2 n on the dense path: every root of the block, each a Bloch root
    let mut o = options(1.0, 2 * mat.n, &law, true);
    o.dense = true;
    let sol = solve_modes(&mat, &o, |_| {}).unwrap();
    assert_eq!(sol.modes.len(), 2 * mat.n);
    let got: Vec<C64> = sol.modes.iter().map(|m| m.omega).collect();
    // zero roots of the defective free modes scatter by ~sqrt(eps)
    let e = worst_root_error(&got, &roots);
    assert!(e <= 1e-7, "dense vs Bloch {e:e}");
}

// ---------------------------------------------------------------- scaling

#[test]
fn fan_lin_van_dooren_variant_reproduces_the_library_companion_eig() {
    let law = ContactLaw::nondimensional(0.05, 0.7, 0.4).unwrap();
    let model = Model::new(Lattice::bcc(), law, 0.4).unwrap();
    let (m, d, k) = bloch_dense(&model, [0.3, -0.2, 0.9]);
    let a = grainwave::qep::linearize::companion_eig(&m, &d, &k).unwrap();
    let b = companion_eig_scaled(&m, &d, &k, Scaling::FanLinVanDooren).unwrap();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x.0 - y.0).norm() <= 1e-15 * x.0.norm().max(1.0));
    }
}

/// In SI units (a glass bead, kn / m ~ 1e11) the unscaled companion eig loses the QEP's
/// backward stability; Fan-Lin-Van Dooren and tropical scaling restore it. In the solvers'
/// non-dimensional units the scaling is already near 1 and changes little.
#[test]
fn scaling_restores_backward_stability_in_si_units() {
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap();
    let model = Model::new(Lattice::fcc(), law, 0.4).unwrap();
    let (m, d, k) = bloch_dense(&model, [0.3, -0.5, 0.7]);
    let mass = Scales::sphere_mass(1e-4, 2500.0);
    let kn = 1e3;
    let c = (kn * mass).sqrt();
    let mp: Vec<f64> = m.iter().map(|v| v * mass).collect();
    let dp: Vec<Vec<f64>> = d
        .iter()
        .map(|r| r.iter().map(|v| v * c).collect())
        .collect();
    let kp: Vec<Vec<f64>> = k
        .iter()
        .map(|r| r.iter().map(|v| v * kn).collect())
        .collect();
    let worst = |s: Scaling| {
        companion_eig_scaled(&mp, &dp, &kp, s)
            .unwrap()
            .iter()
            .map(|(l, x)| qep_backward_error(&mp, &dp, &kp, *l, x))
            .fold(0.0, f64::max)
    };
    let (none, flvd, trop) = (
        worst(Scaling::None),
        worst(Scaling::FanLinVanDooren),
        worst(Scaling::Tropical),
    );
    assert!(flvd <= 1e-14 && trop <= 1e-14, "{flvd:e} {trop:e}");
    assert!(none > 100.0 * flvd, "unscaled {none:e} vs scaled {flvd:e}");
    // and the scaled roots are the non-dimensional ones times sqrt(kn / m)
    let want: Vec<C64> = BlochSolver::new(model.clone())
        .unwrap()
        .solve([0.3, -0.5, 0.7], None)
        .unwrap()
        .all_roots()
        .iter()
        .map(|r| r.omega)
        .collect();
    let got: Vec<C64> = companion_eig_scaled(&mp, &dp, &kp, Scaling::FanLinVanDooren)
        .unwrap()
        .iter()
        .map(|p| omega_from_lambda(p.0) / (kn / mass).sqrt())
        .collect();
    let e = worst_root_error(&got, &want);
    assert!(e <= 1e-10, "SI roots vs non-dimensional {e:e}");
    // the refined dense path of the Bloch solver reaches rounding level either way
    let mut dense = BlochSolver::new(model).unwrap();
    dense.path = PathChoice::Dense;
    assert!(
        dense
            .solve([0.3, -0.5, 0.7], None)
            .unwrap()
            .max_backward_error()
            <= 1e-15
    );
}

// ---------------------------------------------------------------- the trade, measured

#[test]
fn tradeoff_rows_measure_what_they_claim() {
    use grainwave::analysis::tradeoff::{bloch_tradeoff, figure, finite_tradeoff, markdown};
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap();
    let model = Model::new(Lattice::fcc(), law, 0.4).unwrap();
    // target among the optical modes (away from the defective zero cluster)
    let fin = finite_tradeoff(&model, 2, 6.0, 6, &[1e-4, 1e-10], &[96], |_| {}).unwrap();
    assert_eq!(fin.len(), 2);
    let tight = &fin[1];
    assert!(tight.error.is_none(), "{:?}", tight.error);
    assert!(
        tight.max_backward_error <= 1e-10,
        "{:e}",
        tight.max_backward_error
    );
    assert!(tight.max_true_error <= 1e-10, "{:e}", tight.max_true_error);
    assert_eq!(tight.missing, 0);
    assert!(fin[0].max_backward_error >= tight.max_backward_error);
    let bloch = bloch_tradeoff(&reference(), 1).unwrap();
    assert_eq!(bloch.len(), 6);
    for r in &bloch {
        assert!(r.micros_per_k > 0.0);
        match r.path.as_str() {
            "auto" => assert!(r.max_true_error <= 3e-13, "{r:?}"),
            "companion eig (plain)" => assert!(r.max_true_error > 1e-8, "{r:?}"),
            _ => {}
        }
    }
    let md = markdown(&fin, "test", &bloch, &[]);
    assert_eq!(md.matches("| auto |").count(), 2);
    assert!(figure(&fin, &bloch).to_svg().contains("<svg"));
}

#[test]
fn tradeoff_cli_writes_its_report_and_names_bad_flags() {
    use std::process::Command;
    let dir = std::env::temp_dir().join(format!("grainwave-tradeoff-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_grainwave"))
        .args(["tradeoff", "--skip-finite", "--repeats", "1", "--out-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.join("tradeoff.md")).unwrap();
    assert!(md.starts_with("Machine: "));
    assert!(md.contains("Fan-Lin-Van Dooren"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("tradeoff.json")).unwrap()).unwrap();
    assert_eq!(json["bloch"].as_array().unwrap().len(), 6);
    assert!(std::fs::read_to_string(dir.join("tradeoff.svg"))
        .unwrap()
        .contains("<svg"));
    let _ = std::fs::remove_dir_all(&dir);
    for (args, flag) in [
        (vec!["tradeoff", "--tols", "2"], "--tols"),
        (vec!["tradeoff", "--max-dims", "x"], "--max-dims"),
        (vec!["tradeoff", "--cells", "0"], "--cells"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_grainwave"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?}: {err}");
    }
}

/// Target 0 with general damping on a block whose rigid translations used to stall the
/// iteration (FCC 4^3: 300 restarts, 30 of 31 wanted values, then an error): the translations
/// are deflated and reported as exact double roots w = 0, and the rest of the set is complete
/// against the Bloch roots.
#[test]
fn target_zero_general_damping_deflates_the_rigid_translations() {
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap();
    let (model, block, mat) = periodic(law, 4);
    let sol = solve_modes(&mat, &options(0.0, 12, &law, true), |_| {}).unwrap();
    assert!(
        sol.messages
            .iter()
            .any(|m| m.contains("3 rigid translations")),
        "{:?}",
        sol.messages
    );
    let zeros: Vec<_> = sol.modes.iter().filter(|m| m.omega.norm() == 0.0).collect();
    assert_eq!(zeros.len(), 6);
    for z in &zeros {
        assert!(z.backward_error <= 1e-15, "{}", z.backward_error);
    }
    assert!(sol.restarts < 150, "{} restarts", sol.restarts);
    let worst_be = validates_at_target_zero(&model, &block, &mat, &sol);
    assert!(worst_be <= 1e-11, "{worst_be}");
}

/// The set found at target 0 validates against the Bloch roots: nothing missing, and every
/// error within what the modes' own backward errors allow. Returns the worst backward error.
fn validates_at_target_zero(
    model: &Model,
    block: &Block,
    mat: &Matrices,
    sol: &ModeSolution,
) -> f64 {
    let v = validate_periodic(model, block, mat, sol, Searched::Target(0.0)).unwrap();
    assert!(v.missing.is_empty(), "{:?}", v.missing);
    let worst_be = sol
        .modes
        .iter()
        .map(|m| m.backward_error)
        .fold(0.0, f64::max);
    assert!(
        v.max_rel_error <= 100.0 * worst_be + 1e-12,
        "{} vs backward error {}",
        v.max_rel_error,
        worst_be
    );
    worst_be
}

/// The modes near w = 0 are all exact zeros, as many as the dense spectrum has near 0, and
/// every other mode is on a dense root (1e-9) with a backward error of at most `eta`.
/// Returns the number of zeros.
fn zeros_exact_and_rest_on_dense(
    mat: &Matrices,
    sol: &ModeSolution,
    eta: f64,
    case: &str,
) -> usize {
    let dense = dense_roots(mat).unwrap();
    let dense_zeros = dense.iter().filter(|(w, _)| w.norm() < 1e-4).count();
    let zeros: Vec<C64> = sol
        .modes
        .iter()
        .map(|m| m.omega)
        .filter(|w| w.norm() < 1e-4)
        .collect();
    assert_eq!(zeros.len(), dense_zeros, "{case}: {zeros:?}");
    assert!(zeros.iter().all(|w| w.norm() == 0.0), "{case}: {zeros:?}");
    for m in &sol.modes {
        assert!(
            m.backward_error <= eta,
            "{case}: {} {:e}",
            m.omega,
            m.backward_error
        );
        if m.omega.norm() > 0.0 {
            let near = dense
                .iter()
                .map(|(w, _)| (w - m.omega).norm() / m.omega.norm())
                .fold(f64::INFINITY, f64::min);
            assert!(near <= 1e-9, "{case}: {} off by {near:e}", m.omega);
        }
    }
    zeros.len()
}

/// Free blocks: the three rigid rotations are, like the translations, defective double roots
/// w = 0 (K U = D U = 0). Before they were deflated they came back scattered to +-1e-8 on
/// both paths (on the proportional one some as imaginary pairs, from a negative rounded mu),
/// and the general path's other modes converged to backward errors of 3e-10 only. Now: exact
/// zeros, as many as the dense spectrum has near 0, and the rest on the dense roots.
#[test]
fn free_block_rigid_rotations_are_exact_zeros_on_both_paths() {
    for (law, general, nev) in [
        (
            ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
            true,
            16,
        ),
        (
            ContactLaw::nondimensional(0.0, 1.0, 1.0).unwrap(),
            false,
            14,
        ),
    ] {
        let model = Model::new(Lattice::fcc(), law, 0.4).unwrap();
        let block = Block::uniform(&model.lattice, [2, 2, 2], Boundary::Free).unwrap();
        let mat = Matrices::assemble(&block, &model);
        assert_eq!(mat.rigid_modes().len(), 6);
        let sol = solve_modes(&mat, &options(0.0, nev, &law, general), |_| {}).unwrap();
        assert!(
            sol.messages
                .iter()
                .any(|m| m.contains("3 rigid translations and 3 rigid rotations")),
            "{:?}",
            sol.messages
        );
        // the other modes converge to the tolerance 1e-10 of the Ritz residual (backward
        // errors about 1e-12); before the guard only had to prove its gap they were
        // overconverged to 4e-13
        let zeros = zeros_exact_and_rest_on_dense(&mat, &sol, 1e-11, &format!("{:?}", sol.path));
        assert_eq!(zeros, 12);
    }
}

/// The free simple cubic block's surface mechanisms (6 + Nx + Ny + Nz zero modes, six of them
/// rigid) on the proportional path: the rigid ones deflated, the mechanisms from inverse
/// iteration and the factor-form Rayleigh quotient, so every zero comes out at rounding level
/// (it was sqrt(eps) ~ 1e-8, from w = sqrt(mu)).
#[test]
fn free_simple_cubic_mechanisms_are_zeros_to_rounding() {
    let law = ContactLaw::nondimensional(0.0, 1.0, 1.0).unwrap();
    let model = Model::new(Lattice::sc(), law, 0.4).unwrap();
    let block = Block::uniform(&model.lattice, [2, 2, 2], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&block, &model);
    let sol = solve_modes(&mat, &options(0.0, 24, &law, false), |_| {}).unwrap();
    let small: Vec<C64> = sol
        .modes
        .iter()
        .map(|m| m.omega)
        .filter(|w| w.norm() < 1e-4)
        .collect();
    assert_eq!(small.len(), 2 * (6 + 6), "{small:?}");
    assert!(small.iter().all(|w| w.norm() <= 1e-14), "{small:?}");
    let exact = small.iter().filter(|w| w.norm() == 0.0).count();
    assert_eq!(exact, 12, "the six rigid-body modes, deflated");
}

/// General damping: mechanisms (free BCC and SC surfaces, the periodic BCC block's H-point
/// counter-rotations) are defective double roots w = 0 like the rigid-body modes. When the
/// wanted set reaches w = 0 they are found from the real pencil (K + D, M) and the iteration is
/// repeated with them deflated: every zero exact, and as many as the dense spectrum has. Before,
/// they came back scattered to 1e-8..1e-7 (free BCC 3^3 at zeta = 1, target 0.2, nev 6: six
/// of its 56 zero roots, all scattered, the cluster cut).
#[test]
fn mechanisms_with_general_damping_are_deflated_when_the_wanted_set_reaches_zero() {
    for (lat, cells, boundary, zeta, target, nev) in [
        (Lattice::bcc(), 2, Boundary::Free, 0.05, 0.0, 40),
        (Lattice::bcc(), 2, Boundary::Periodic, 0.05, 0.0, 16),
        (Lattice::sc(), 2, Boundary::Free, 0.05, 0.0, 30),
        (Lattice::bcc(), 3, Boundary::Free, 1.0, 0.2, 6),
    ] {
        let law = ContactLaw::nondimensional(zeta, 1.0, 0.5).unwrap();
        let model = Model::new(lat, law, 0.4).unwrap();
        let block = Block::uniform(&model.lattice, [cells; 3], boundary).unwrap();
        let mat = Matrices::assemble(&block, &model);
        let case = format!(
            "{:?} {cells} {boundary:?} zeta {zeta} target {target}",
            model.lattice.kind()
        );
        let sol = solve_modes(&mat, &options(target, nev, &law, true), |_| {})
            .unwrap_or_else(|e| panic!("{case}: {e}"));
        assert!(
            sol.messages.iter().any(|m| m.contains("mechanisms")),
            "{case}: {:?}",
            sol.messages
        );
        zeros_exact_and_rest_on_dense(&mat, &sol, 1e-11, &case);
        assert!(
            !sol.messages
                .iter()
                .any(|m| m.contains("may have more members")),
            "{case}: {:?}",
            sol.messages
        );
    }
}

/// Zero tangential stiffness and damping (rK = rD = 0, zeta = 0): every rotation is free (96
/// zero modes on FCC 2^3) and the translations form flat bands (a 32-fold cluster at
/// w = sqrt 2), so the block Krylov space is nearly exhausted after a few steps. The new
/// blocks then cancel to rounding noise; normalised without another Gram-Schmidt pass they
/// lost orthogonality (1e-3 after the first restart) and, at --max-dim 150, the proportional
/// path returned twelve wrong roots with backward errors of 1e-2 and no warning. With --general
/// the defective zero cluster kept the guard from converging (an error after 300 restarts);
/// the 96 rotations are now found as mechanisms and deflated, and the iteration repeated.
#[test]
fn a_nearly_exhausted_krylov_space_stays_orthonormal_at_zero_tangential_stiffness() {
    let law = ContactLaw::nondimensional(0.0, 0.0, 0.0).unwrap();
    let model = Model::new(Lattice::fcc(), law, 0.4).unwrap();
    let block = Block::uniform(&model.lattice, [2, 2, 2], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &model);
    // the proportional path iterates on the 96 translations only (the free rotations are
    // reported exactly), where 120 to 170 are the whole space and 90 is nearly exhausted
    for (general, max_dim) in [
        (false, 150),
        (false, 120),
        (false, 170),
        (false, 90),
        (true, 150),
    ] {
        let o = ModeOptions {
            max_dim: Some(max_dim),
            ..options(1.0, 12, &law, general)
        };
        let sol = solve_modes(&mat, &o, |_| {}).unwrap();
        let case = format!("general {general}, max_dim {max_dim}");
        assert_eq!(sol.modes.len(), 32, "{case}");
        // the defect guarded against gave backward errors of 1e-2. At the default tol 1e-10
        // these nearly exhausted spaces settle anywhere from 1e-15 to 3e-12 as the rounding
        // of the solves changes (measured over sessions 10-11 with solves of equal accuracy:
        // max_dim 90 from 9.3e-13 to 2.3e-12; general at 150, 816-912 applications, from
        // 7.2e-15 to 2.9e-12, Re w then 5.7e-12 off)
        let bound = 1e-11;
        for m in &sol.modes {
            assert!(
                m.backward_error <= bound,
                "{case}: {} {:e}",
                m.omega,
                m.backward_error
            );
            assert!(
                (m.omega.re - 2f64.sqrt()).abs() <= bound,
                "{case}: {}",
                m.omega
            );
        }
        let v = validate_periodic(&model, &block, &mat, &sol, Searched::Target(1.0)).unwrap();
        assert!(v.missing.is_empty(), "{case}: {:?}", v.missing);
        assert!(v.max_rel_error <= bound, "{case}: {}", v.max_rel_error);
    }
}

/// At a loose tolerance the Ritz values of a degenerate cluster agree only to about the
/// tolerance, so grouping them at the fixed relative 1e-8 cut the cluster: FCC 4^3 at tol 1e-4,
/// nev 20 returned 20 modes, 8 of a 12-fold cluster missing. Clusters are grouped at 10 tol
/// now, and the whole set (two 12-fold clusters) comes back.
#[test]
fn loose_tolerance_still_returns_whole_clusters() {
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap();
    let (model, block, mat) = periodic(law, 4);
    let o = ModeOptions {
        tol: 1e-4,
        block: Some(48),
        max_dim: Some(192),
        ..options(1.0, 20, &law, true)
    };
    let sol = solve_modes(&mat, &o, |_| {}).unwrap();
    assert_eq!(sol.modes.len(), 24);
    let exact = bloch_roots_of_block(&model, &block);
    let w0 = C64::new(1.0, 0.0);
    let mut d: Vec<f64> = exact.iter().map(|w| (w - w0).norm()).collect();
    d.sort_by(f64::total_cmp);
    // the 24 nearest Bloch roots are the two 12-fold clusters, and the next is further away
    assert!(d[23] < 0.999 * d[24], "{} {}", d[23], d[24]);
    for m in &sol.modes {
        assert!((m.omega - w0).norm() <= d[23] * (1.0 + 1e-5), "{}", m.omega);
        let near = exact
            .iter()
            .map(|w| (w - m.omega).norm() / w.norm())
            .fold(f64::INFINITY, f64::min);
        assert!(near <= 1e-5, "{} off by {near:e}", m.omega);
    }
}

/// A window over most of the spectrum is slow for restarted Krylov iterations (FCC 3^3,
/// window 0:100: 261 s); the solver says so as soon as the wanted set turns out wide, and
/// still returns every root in the window, exactly.
#[test]
fn a_wide_window_is_complete_and_says_it_is_slow() {
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap();
    let (model, block, mat) = periodic(law, 2);
    let o = ModeOptions {
        window: Some((0.0, 100.0)),
        ..options(1.0, 20, &law, true)
    };
    let sol = solve_modes(&mat, &o, |_| {}).unwrap();
    assert!(
        sol.messages.iter().any(|m| m.contains("--dense")),
        "{:?}",
        sol.messages
    );
    // every root with Re w >= 0: (384 - 6) / 2 underdamped ones and the six exact zeros
    assert_eq!(sol.modes.len(), 195);
    assert_eq!(
        sol.modes.iter().filter(|m| m.omega.norm() == 0.0).count(),
        6
    );
    let v = validate_periodic(&model, &block, &mat, &sol, Searched::Window(0.0, 100.0)).unwrap();
    assert!(v.missing.is_empty(), "{}", v.missing.len());
    assert!(v.max_rel_error <= 1e-10, "{}", v.max_rel_error);
}

/// The general path's iteration can stall short of full accuracy: SC at zeta 3.08, rK 3,
/// rD 0, along an oblique direction, left a TA root with backward error 1.7e-12 and Im w off
/// by 3e-11 (relative), which the completeness check (residuals up to 1e-11) let through.
/// The general path is now held to 1e-13 and otherwise falls back to the dense path.
#[test]
fn a_stalled_general_root_falls_back_to_full_accuracy() {
    let law = ContactLaw::nondimensional(3.07698, 3.0, 0.0).unwrap();
    let model = Model::new(Lattice::sc(), law, 0.4).unwrap();
    let solver = BlochSolver::new(model.clone()).unwrap();
    let dir = [2.3105, -1.9198, 1.3484];
    let ks = grainwave::bloch::sweep::straight_line(
        dir,
        &grainwave::bloch::sweep::logspace(1e-4, 1.0, 40),
    );
    let sweep = solver.sweep(&ks, Some(dir)).unwrap();
    let mut dense = BlochSolver::new(model).unwrap();
    dense.path = PathChoice::Dense;
    for p in &sweep.points {
        assert!(p.point.verified);
        let eta = p.point.max_backward_error();
        assert!(eta <= 1e-13, "k = {:?}: backward error {eta:e}", p.point.k);
        // and the roots of size O(1) agree with the dense path's (its small roots at tiny k
        // carry the companion's absolute error, eps |w_max|, so they are no reference)
        let d = dense.solve(p.point.k, Some(dir)).unwrap().all_roots();
        for r in p.point.all_roots().iter().filter(|r| r.omega.norm() >= 0.1) {
            let near = d
                .iter()
                .map(|s| (s.omega - r.omega).norm() / r.omega.norm().max(1e-300))
                .fold(f64::INFINITY, f64::min);
            assert!(
                near <= 1e-12,
                "k = {:?}: {} off by {near:e}",
                p.point.k,
                r.omega
            );
        }
    }
}

/// Proportional damping, heavily overdamped optical modes: the slow roots of ever larger mu
/// crowd towards w = j / c (the pole of mu(w) = w^2 / (1 + j c w)), so a wanted disk around the
/// target that holds the pole holds roots from the top of the spectrum, which the proportional
/// path's bound (the maximum of |mu(w) - sigma| on the rim) missed: FCC 2x1x1 at zeta 0.3,
/// rK = rD = 1, target 0.2, nev 16 returned 1 of the 9 roots at 1.80j-1.87j. With a note, a
/// small block now computes every mu (each mapped to its roots exactly) and a larger one runs
/// the general path; both sets match the dense spectrum's nearest roots.
#[test]
fn a_wanted_disk_holding_the_overdamped_limit_is_solved_completely() {
    let law = ContactLaw::nondimensional(0.3, 1.0, 1.0).unwrap();
    let model = Model::new(Lattice::fcc(), law, 0.4).unwrap();
    let block = Block::uniform(&model.lattice, [2, 1, 1], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &model);
    let sol = solve_modes(&mat, &options(0.2, 16, &law, false), |_| {}).unwrap();
    // a block this small: every mu of (K, M), each mapped to its two roots exactly
    assert_eq!(sol.path, ModePath::ProportionalLanczos);
    assert!(
        sol.messages.iter().any(|m| m.contains("j / c")),
        "{:?}",
        sol.messages
    );
    // (the general path, which larger blocks take there, is what this test checked before)
    let general = solve_modes(&mat, &options(0.2, 16, &law, true), |_| {}).unwrap();
    assert_eq!(general.path, ModePath::ShiftInvertQep);
    let w0 = C64::new(0.2, 0.0);
    let mut dense: Vec<C64> = dense_roots(&mat).unwrap().iter().map(|r| r.0).collect();
    dense.sort_by(|a, b| (a - w0).norm().total_cmp(&(b - w0).norm()));
    for (sol, bound) in [(&sol, 1e-9), (&general, 1e-6)] {
        let n = sol.modes.len();
        assert_eq!(n, 19, "the 16 nearest and the rest of the cluster they cut");
        // every returned root is one of the n nearest dense roots, the next is further away
        for m in &sol.modes {
            let near = dense[..n]
                .iter()
                .map(|w| (w - m.omega).norm())
                .fold(f64::INFINITY, f64::min);
            // (the dense defective zeros scatter by sqrt(eps); the sparse paths' are exact)
            let bound = if m.omega.norm() == 0.0 { 1e-7 } else { bound };
            assert!(near <= bound, "{:?}: {} off by {near:e}", sol.path, m.omega);
        }
        assert!((dense[n] - w0).norm() > (dense[n - 1] - w0).norm() * (1.0 + 1e-6));
    }
}

/// The guard Ritz value behind the wanted set only has to prove its gap. FCC 3x2x2
/// (periodic, free, periodic) at zeta 1, rK 0.3, rD 0.5, target 4, nev 8: the wanted set is
/// two roots at distance 3.687 and the six zeros at distance 4; the guard is one of many slow
/// overdamped roots at distance 4.011, which did not converge to the tolerance in 300
/// restarts (the block was then solved in the whole space). Now it is accepted once its
/// residual is below a tenth of its relative gap, and the set is the dense spectrum's: in the
/// restarted iteration itself (184 restarts, `stall_fallback` off), and by default, where the
/// stalled iteration hands over to the whole space after 80 restarts (session 9: 10 s
/// instead of 21 s).
#[test]
fn a_guard_in_a_near_tie_needs_only_to_prove_its_gap() {
    let law = ContactLaw::nondimensional(1.0, 0.3, 0.5).unwrap();
    let mat = mixed_block(
        Lattice::fcc(),
        law,
        [Boundary::Periodic, Boundary::Free, Boundary::Periodic],
    );
    // the subspace of sessions 7-10 (8 blocks), where this guard stalled; the default of 12
    // blocks converges without stalling
    let subspace = Some(192);
    let restarted = ModeOptions {
        stall_fallback: false,
        max_dim: subspace,
        ..options(4.0, 8, &law, false)
    };
    let sol = solve_modes(&mat, &restarted, |_| {}).unwrap();
    assert!(
        !sol.messages.iter().any(|m| m.contains("whole space")),
        "{:?}",
        sol.messages
    );
    assert!(sol.restarts < 300, "{} restarts", sol.restarts);
    let fallback = solve_modes(
        &mat,
        &ModeOptions {
            max_dim: subspace,
            ..options(4.0, 8, &law, false)
        },
        |_| {},
    )
    .unwrap();
    assert!(
        fallback.messages.iter().any(|m| m.contains("whole space")),
        "{:?}",
        fallback.messages
    );
    // and the default subspace gets the same set
    let default = solve_modes(&mat, &options(4.0, 8, &law, false), |_| {}).unwrap();
    let dense = dense_roots(&mat).unwrap();
    let mut d: Vec<f64> = dense
        .iter()
        .filter(|(w, _)| w.norm() >= 1e-4)
        .map(|(w, _)| (w - C64::new(4.0, 0.0)).norm())
        .collect();
    d.sort_by(f64::total_cmp);
    assert!(d[1] - d[0] <= 1e-9 * d[0] && d[2] > 4.0, "{:?}", &d[..3]);
    for sol in [&sol, &fallback, &default] {
        assert_eq!(sol.modes.len(), 8);
        let zeros = zeros_exact_and_rest_on_dense(&mat, sol, 1e-11, "near-tie guard");
        assert_eq!(zeros, 6);
        // the two others are the dense spectrum's nearest non-zero roots
        for m in sol.modes.iter().filter(|m| m.omega.norm() > 0.0) {
            let dm = (m.omega - C64::new(4.0, 0.0)).norm();
            assert!((dm - d[0]).abs() <= 1e-9 * d[0], "{dm} vs {}", d[0]);
        }
    }
}

/// Zero tangential stiffness with tangential damping (kt = 0 < dt): K does not touch the
/// rotations, so every rotation unit vector is an exact simple root w = 0 (768 on FCC 4^3, a
/// cluster no Krylov block spans). They are reported exactly and removed from the
/// linearisation, which keeps v = lambda u on the other DOFs only (size 2304 instead of 3072).
/// Before: `--target 0 --nev 1 --general` ended in an error after 300 restarts (23 s), and a
/// target of 0.3 likewise (10 s). Now the zero cluster is complete against the Bloch roots at
/// the block's wave vectors, every other root is on one, and each zero is exact.
#[test]
fn rotations_without_stiffness_are_exact_simple_zeros_removed_from_the_linearisation() {
    let law = ContactLaw::nondimensional(0.05, 0.0, 0.1).unwrap();
    let (model, block, mat) = periodic(law, 4);
    assert_eq!(mat.structural_zeros().len(), 768);
    let bloch = bloch_roots_of_block(&model, &block);
    let bloch_zeros = bloch.iter().filter(|w| w.norm() <= 1e-12).count();
    for (target, nev) in [(0.0, 1), (0.3, 20)] {
        let sol = solve_modes(&mat, &options(target, nev, &law, true), |_| {}).unwrap();
        assert!(
            sol.messages
                .iter()
                .any(|m| m.contains("768 DOFs that K does not touch")),
            "{:?}",
            sol.messages
        );
        let zeros: Vec<_> = sol.modes.iter().filter(|m| m.omega.norm() < 1e-6).collect();
        assert_eq!(zeros.len(), bloch_zeros, "target {target}");
        for z in &zeros {
            assert_eq!(z.omega.norm(), 0.0);
            assert!(z.backward_error <= 1e-15, "{}", z.backward_error);
        }
        for m in sol.modes.iter().filter(|m| m.omega.norm() >= 1e-6) {
            let near = bloch
                .iter()
                .map(|w| (w - m.omega).norm() / m.omega.norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                near <= 1e-10,
                "target {target}: {} off by {near:e}",
                m.omega
            );
            assert!(m.backward_error <= 1e-11, "{:e}", m.backward_error);
        }
    }
}

/// A target exactly on a root of the proportional path: SC 3x2x2 (free, periodic, periodic)
/// at zeta 0, rK 2, target 4, where w = 4 is an exact root and K - 16 M singular. The test
/// solve used a patterned right-hand side without a component along that mode, so the
/// near-singular factor passed and the other modes came back at backward errors of 3e-4 (a
/// random scan against the dense path, session 6). A pseudo-random test vector catches it, the
/// shift is moved, and every mode is on the dense spectrum.
#[test]
fn a_target_on_a_root_of_the_proportional_path_is_detected() {
    let law = ContactLaw::nondimensional(0.0, 2.0, 1.0).unwrap();
    let mat = mixed_block(
        Lattice::sc(),
        law,
        [Boundary::Free, Boundary::Periodic, Boundary::Periodic],
    );
    let sol = solve_modes(&mat, &options(4.0, 4, &law, false), |_| {}).unwrap();
    assert!(
        sol.messages.iter().any(|m| m.contains("is singular")),
        "{:?}",
        sol.messages
    );
    let dense = dense_roots(&mat).unwrap();
    for m in &sol.modes {
        assert!(
            m.backward_error <= 1e-13,
            "{} {:e}",
            m.omega,
            m.backward_error
        );
        let near = dense
            .iter()
            .map(|(w, _)| (w - m.omega).norm() / m.omega.norm())
            .fold(f64::INFINITY, f64::min);
        assert!(near <= 1e-12, "{} off by {near:e}", m.omega);
    }
}
