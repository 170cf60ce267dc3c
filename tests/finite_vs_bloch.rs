//! Finite blocks against the unit cell: every periodic mode is a Bloch root at its k (within
//! 1e-10), every Bloch root inside the searched set is found with its multiplicity, projection
//! weights are 1 after the cluster rotation; a free block's long waves land near the Bloch
//! curves; and the modes obey the equations of motion in time (RK4).

use grainwave::analysis::time_domain::recover_frequency;
use grainwave::analysis::validate::{cloud, validate_periodic, Searched, Validation};
use grainwave::bloch::BlochSolver;
use grainwave::finite::assemble::Matrices;
use grainwave::finite::block::{Block, Boundary};
use grainwave::finite::eigs::{solve_modes, ModeOptions};
use grainwave::model::{ContactLaw, Lattice, Model};
use num_complex::Complex64 as C64;

fn model(l: Lattice) -> Model {
    // non-proportional damping: the general QEP path
    Model::new(l, ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(), 0.4).unwrap()
}

fn check_periodic(l: Lattice, n: usize, target: f64, nev: usize) {
    let m = model(l);
    let block = Block::uniform(&m.lattice, [n, n, n], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &m);
    let opts = ModeOptions {
        target,
        nev,
        max_cluster: 48,
        ..Default::default()
    };
    let sol = solve_modes(&mat, &opts, |_| {}).unwrap();
    let v = validate_periodic(&m, &block, &mat, &sol, Searched::Target(target)).unwrap();
    let name = format!("{:?} {n}^3 target {target}", m.lattice.kind());
    assert!(v.modes.len() >= nev, "{name}: {} modes", v.modes.len());
    assert_near_bloch(&name, &v);
    assert!(
        v.missing.is_empty(),
        "{name}: missing Bloch roots {:?}",
        v.missing
    );
    assert!(v.required > 0);
    for c in &v.modes {
        assert!(
            (1.0 - c.weight).abs() <= 1e-10,
            "{name}: weight {} at k {:?}",
            c.weight,
            c.k
        );
        // the rotated modes are combinations of modes converged to tol = 1e-10
        assert!(
            c.backward_error < 1e-10,
            "{name}: rotated mode backward error {:e}",
            c.backward_error
        );
    }
}

#[test]
fn periodic_fcc_acoustic_and_optical_targets() {
    check_periodic(Lattice::fcc(), 3, 1.0, 20);
    check_periodic(Lattice::fcc(), 3, 6.0, 20);
    // reaches down to the free translations (w = 0, double roots sharing vectors)
    check_periodic(Lattice::fcc(), 3, 1.0, 30);
}

#[test]
fn periodic_bcc_acoustic_and_optical_targets() {
    check_periodic(Lattice::bcc(), 3, 1.0, 20);
    check_periodic(Lattice::bcc(), 4, 5.0, 24);
}

/// Long waves of a free FCC block: modes dominated by one standing plane wave (weight >= 0.32)
/// at small k lie near the unit cell's acoustic branches (within 20%: the surfaces perturb
/// them), while surface-dominated modes show as low weight. The weights are those of each
/// cluster's rotation into standing waves, so they do not depend on the basis the iteration
/// returned: the long waves below khat 0.3 carry 0.33-0.46, and the surface pair at w = 0.420
/// at most 0.303 (khat 0.25, 46% from every branch; unrotated, one of its members showed
/// 0.248 or 0.302 as the Gram-Schmidt's rounding changed).
#[test]
fn free_block_long_waves_land_near_bloch_curves() {
    let m = model(Lattice::fcc());
    let block = Block::uniform(&m.lattice, [4, 4, 4], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&block, &m);
    let opts = ModeOptions {
        target: 0.5,
        nev: 40,
        ..Default::default()
    };
    let sol = solve_modes(&mat, &opts, |_| {}).unwrap();
    let pts = cloud(&m, &block, &sol).unwrap();
    let solver = BlochSolver::new(m.clone()).unwrap();
    let mut checked = 0;
    // a 4^3 block is mostly surface: its longest standing waves (Rk = 0.28) carry weight 0.33-0.46
    // in one +-k pair; a 6^3 block's reach 0.49 and land within 1% of the LA branch (README)
    for p in pts
        .iter()
        .filter(|p| p.weight >= 0.32 && p.khat > 0.0 && p.khat < 0.3)
    {
        let b = solver.solve(p.k, None).unwrap();
        let nearest = b
            .modes
            .iter()
            .map(|mm| (mm.root.omega.re - p.omega[0]).abs() / mm.root.omega.re)
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest < 0.2,
            "mode w = {:?} at k {:?} (weight {}) is {:.0}% from every branch",
            p.omega,
            p.k,
            p.weight,
            100.0 * nearest
        );
        checked += 1;
    }
    assert!(
        checked >= 2,
        "only {checked} long-wave modes with weight >= 0.32"
    );
    // surface-dominated modes show as low weight
    assert!(pts.iter().filter(|p| p.weight < 0.2).count() >= 10);
}

/// A free block's cloud depends on each cluster's span, not on the basis the solver returned:
/// mixing the members of every cluster by a unitary leaves each cluster's weights and wave
/// vectors as they were (per-mode weights, before the clusters were rotated, moved by up to
/// 0.072 on this block).
#[test]
fn free_block_cloud_is_independent_of_the_cluster_basis() {
    let m = model(Lattice::fcc());
    let block = Block::uniform(&m.lattice, [3, 3, 3], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&block, &m);
    let opts = ModeOptions {
        target: 0.8,
        nev: 24,
        ..Default::default()
    };
    let sol = solve_modes(&mat, &opts, |_| {}).unwrap();
    let before = cloud(&m, &block, &sol).unwrap();
    let mut mixed = sol.clone();
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    for (i, md) in sol.modes.iter().enumerate() {
        match clusters
            .iter_mut()
            .find(|c| sol.modes[c[0]].cluster == md.cluster)
        {
            Some(c) => c.push(i),
            None => clusters.push(vec![i]),
        }
    }
    assert!(
        clusters.iter().filter(|c| c.len() >= 2).count() >= 3,
        "too few degenerate clusters to test: {clusters:?}"
    );
    for c in &clusters {
        // U_ab = exp(2 pi j a b / n + 0.3 j b) / sqrt(n): a DFT with phases, unitary
        let n = c.len();
        for (a, &i) in c.iter().enumerate() {
            let mut v = vec![[C64::new(0.0, 0.0); 6]; sol.modes[i].vector.len()];
            for (b, &j) in c.iter().enumerate() {
                let u = C64::from_polar(
                    1.0 / (n as f64).sqrt(),
                    std::f64::consts::TAU * (a * b) as f64 / n as f64 + 0.3 * b as f64,
                );
                for (x, y) in v.iter_mut().zip(&sol.modes[j].vector) {
                    for t in 0..6 {
                        x[t] += u * y[t];
                    }
                }
            }
            mixed.modes[i].vector = v;
        }
    }
    let after = cloud(&m, &block, &mixed).unwrap();
    let mut moved = 0.0f64;
    for c in &clusters {
        let sorted = |pts: &[grainwave::analysis::validate::CloudPoint]| {
            let mut w: Vec<(f64, f64)> = c.iter().map(|&i| (pts[i].weight, pts[i].khat)).collect();
            w.sort_by(|x, y| x.0.total_cmp(&y.0));
            w
        };
        for (x, y) in sorted(&before).iter().zip(&sorted(&after)) {
            assert!(
                (x.0 - y.0).abs() < 1e-9 && (x.1 - y.1).abs() < 1e-9,
                "cluster {c:?}: (weight, khat) {x:?} before, {y:?} after mixing"
            );
            moved = moved.max((x.0 - y.0).abs());
        }
    }
    eprintln!("largest change of a weight under mixing: {moved:.1e}");
}

/// A frictionless free block (rK = rD = 0) has a zero cluster of hundreds of roots (free
/// rotations, a double root each): its span is too large to rotate and is described direction
/// by direction, so every mode still gets its point. Rotating it as a whole took 19 s on this
/// block (0.2 s now) and more than 300 s and 4.5 GB on FCC 3^3 through `validate` (1 s now).
#[test]
fn free_block_cloud_describes_a_huge_zero_cluster_direction_by_direction() {
    let law = ContactLaw::nondimensional(0.05, 0.0, 0.0).unwrap();
    let m = Model::new(Lattice::fcc(), law, 0.4).unwrap();
    let block = Block::uniform(&m.lattice, [2, 2, 2], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&block, &m);
    let opts = ModeOptions {
        target: 0.0,
        nev: 220,
        ..Default::default()
    };
    let sol = solve_modes(&mat, &opts, |_| {}).unwrap();
    let zero_cluster = sol
        .modes
        .iter()
        .filter(|md| md.cluster == sol.modes[0].cluster)
        .count();
    assert!(zero_cluster > 48, "zero cluster of {zero_cluster} only");
    let pts = cloud(&m, &block, &sol).unwrap();
    assert_eq!(pts.len(), sol.modes.len());
    assert!(pts.iter().all(|p| (0.0..=1.0).contains(&p.weight)));
}

/// RK4 on M u'' + D u' + K u = 0 from Re of a computed mode gives back the modal w to the
/// scheme's own accuracy, with 4th-order convergence.
#[test]
fn time_integration_recovers_the_modal_frequency() {
    let m = model(Lattice::fcc());
    let block = Block::uniform(&m.lattice, [2, 2, 2], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &m);
    for target in [1.5, 5.5] {
        let sol = solve_modes(
            &mat,
            &ModeOptions {
                target,
                nev: 1,
                ..Default::default()
            },
            |_| {},
        )
        .unwrap();
        let mode = &sol.modes[0];
        let x: Vec<C64> = mode.vector.iter().flat_map(|u| u.iter().copied()).collect();
        let coarse = recover_frequency(&mat, mode.omega, &x, 3.0, 100);
        let fine = recover_frequency(&mat, mode.omega, &x, 3.0, 200);
        for f in [&coarse, &fine] {
            // the fit recovers exactly what the scheme does to this mode
            assert!(
                (f.omega - f.omega_scheme).norm() <= 1e-9 * mode.omega.norm(),
                "fit {} vs scheme {}",
                f.omega,
                f.omega_scheme
            );
        }
        let e1 = (coarse.omega - mode.omega).norm();
        let e2 = (fine.omega - mode.omega).norm();
        let lh = mode.omega.norm() * coarse.h;
        assert!(
            e1 <= 2.0 * lh.powi(4) / 120.0 * mode.omega.norm(),
            "error {e1:e} beyond the RK4 bound"
        );
        assert!(
            e1 / e2 > 12.0 && e1 / e2 < 20.0,
            "order: error ratio {} for h/2 (expect 16)",
            e1 / e2
        );
    }
}

/// What the options imply is said, not left implicit: a window overrides nev, and a loose
/// tolerance does not guarantee whole clusters.
#[test]
fn solver_says_what_its_options_mean() {
    let m = model(Lattice::sc());
    let block = Block::uniform(&m.lattice, [3, 3, 3], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &m);
    let w = solve_modes(
        &mat,
        &ModeOptions {
            target: 1.0,
            window: Some((0.5, 1.5)),
            ..Default::default()
        },
        |_| {},
    )
    .unwrap();
    assert!(
        w.messages.iter().any(|s| s.contains("nev is not used")),
        "{:?}",
        w.messages
    );
    assert!(w
        .modes
        .iter()
        .all(|md| md.omega.re >= 0.5 && md.omega.re <= 1.5));
    let loose = solve_modes(
        &mat,
        &ModeOptions {
            target: 1.0,
            nev: 6,
            tol: 1e-4,
            ..Default::default()
        },
        |_| {},
    )
    .unwrap();
    assert!(
        loose.messages.iter().any(|s| s.contains("loose")),
        "{:?}",
        loose.messages
    );
    let tight = solve_modes(
        &mat,
        &ModeOptions {
            target: 1.0,
            nev: 6,
            tol: 1e-10,
            ..Default::default()
        },
        |_| {},
    )
    .unwrap();
    assert!(!tight.messages.iter().any(|s| s.contains("loose")));
}

/// One validation case: lattice, cells, (zeta, rK, rD, Q), target, nev or window, general.
#[derive(Clone)]
struct Case {
    lattice: Lattice,
    cells: [usize; 3],
    law: (f64, f64, f64, f64),
    target: f64,
    nev: usize,
    window: Option<(f64, f64)>,
    general: bool,
}

impl Case {
    /// A periodic block, law (zeta, rK, rD, Q), nev 20 near `target` on the automatic path.
    fn new(lattice: Lattice, cells: [usize; 3], law: (f64, f64, f64, f64), target: f64) -> Self {
        Self {
            lattice,
            cells,
            law,
            target,
            nev: 20,
            window: None,
            general: false,
        }
    }

    fn nev(self, nev: usize) -> Self {
        Self { nev, ..self }
    }

    fn window(self, a: f64, b: f64) -> Self {
        Self {
            window: Some((a, b)),
            ..self
        }
    }

    fn general(self, general: bool) -> Self {
        Self { general, ..self }
    }

    /// The solver's options for this case on `model`'s contact law.
    fn options(&self, model: &Model) -> ModeOptions {
        ModeOptions {
            target: self.target,
            nev: self.nev,
            window: self.window,
            general: self.general,
            proportional: model.law.proportional_factor(),
            max_cluster: 48,
            ..Default::default()
        }
    }
}

/// Every mode within 1e-10 relative of its Bloch root, with a floor of 1e-14 absolute (about
/// 50 eps on this spectrum's scale of order 1) for the tiny decay roots of nearly
/// frictionless rotations: FCC 2x1x4 at zeta 1e-6, rK = 0 puts one at w = 1.86e-5 j, returned
/// at a backward error of 4e-16 and 1.9e-15 off its Bloch root (1e-10 relative).
fn assert_near_bloch(name: &str, v: &Validation) {
    for mc in &v.modes {
        let err = (mc.omega[0] - mc.bloch_omega[0]).hypot(mc.omega[1] - mc.bloch_omega[1]);
        let size = mc.bloch_omega[0].hypot(mc.bloch_omega[1]);
        // a critically damped pair is resolved only to sqrt(eps), by either solver
        let rel = if mc.coalescing {
            grainwave::analysis::validate::COALESCING_TOL
        } else {
            1e-10
        };
        assert!(
            err <= rel * size + 1e-14,
            "{name}: |w - w_Bloch| = {err:e} at |w_Bloch| = {size:e} (relative {:e})",
            mc.rel_error
        );
    }
}

/// The case validates, with `count` modes returned and as many Bloch roots required.
fn assert_complete(c: &Case, count: usize) {
    assert_eq!(validate_case(c), (count, count));
}

/// The model, periodic block and matrices of `lattice` with law (zeta, rK, rD, Q).
fn periodic_block(
    lattice: &Lattice,
    cells: [usize; 3],
    (zeta, rk, rd, q): (f64, f64, f64, f64),
) -> (Model, Block, Matrices) {
    let m = Model::new(
        lattice.clone(),
        ContactLaw::nondimensional(zeta, rk, rd).unwrap(),
        q,
    )
    .unwrap();
    let block = Block::uniform(&m.lattice, cells, Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &m);
    (m, block, mat)
}

fn validate_case(c: &Case) -> (usize, usize) {
    let (m, block, mat) = periodic_block(&c.lattice, c.cells, c.law);
    let opts = c.options(&m);
    let sol = solve_modes(&mat, &opts, |_| {}).unwrap();
    let searched = match c.window {
        Some((a, b)) => Searched::Window(a, b),
        None => Searched::Target(c.target),
    };
    let v = validate_periodic(&m, &block, &mat, &sol, searched).unwrap();
    let name = format!(
        "{:?} {:?} law {:?} target {} nev {} window {:?}",
        m.lattice.kind(),
        c.cells,
        c.law,
        c.target,
        c.nev,
        c.window
    );
    assert_near_bloch(&name, &v);
    assert!(v.missing.is_empty(), "{name}: missing {:?}", v.missing);
    for mc in &v.modes {
        assert!(
            (1.0 - mc.weight).abs() <= 1e-8,
            "{name}: weight {}",
            mc.weight
        );
    }
    (v.modes.len(), v.required)
}

/// Cases a random scan of `grainwave validate` found failing (session 5): a window's shift
/// at a target far from it, windows from 0 (purely imaginary overdamped roots with Re w =
/// +-1e-17 on the edge), and zero clusters that mix defective double roots with simple zeros
/// (rK = 0), whose Bloch rotation miscounted the roots per k.
#[test]
fn windows_and_mixed_zero_clusters_validate_completely() {
    let cases = [
        // target 5, window 0:0.05: 6 of the 12 roots came back (the BCC H-point mechanisms
        // were missed)
        Case::new(Lattice::bcc(), [4, 1, 2], (0.3, 1.0, 0.1, 2.0 / 3.0), 5.0).window(0.0, 0.05),
        // 19 of 32: half of each overdamped cluster and the simple zeros fell off the edge
        Case::new(Lattice::sc(), [1, 3, 1], (0.05, 0.0, 1.0, 0.4), 0.25).window(0.0, 0.5),
        // the zero cluster (translations and H-point rotations double, k = 0 rotations
        // simple) put 12 roots at k = 0 and 3 at H where the unit cell has 9 and 6
        Case::new(Lattice::bcc(), [1, 1, 1], (1.0, 0.0, 0.5, 2.0 / 3.0), 1.0)
            .nev(4)
            .general(true),
        Case::new(Lattice::bcc(), [2, 1, 2], (0.05, 0.0, 0.1, 2.0), 0.5).nev(16),
        // a root on the window's edge
        Case::new(Lattice::fcc(), [3, 1, 4], (0.0, 0.01, 0.0, 0.1), 1.25).window(1.0, 1.5),
    ];
    let got: Vec<(usize, usize)> = cases.iter().map(validate_case).collect();
    // modes returned and Bloch roots required (the dense spectra agree)
    assert_eq!(got[0], (12, 12));
    assert_eq!(got[1], (32, 32));
    assert_eq!(got[2], (15, 15));
    assert_eq!(got[3].0, got[3].1);
    assert_eq!(got[4], (51, 51));
}

/// Heavily overdamped small blocks whose restarted iteration failed (a near-tie of dozens of
/// slow overdamped roots at the wanted set's edge) are solved in the whole Krylov space: FCC
/// 3x2x1 ended in an error after 300 restarts, SC 3x2x4 returned its mechanisms' zeros
/// scattered by 5e-7.
#[test]
fn small_overdamped_blocks_fall_back_to_the_whole_space() {
    let cases = [
        Case::new(Lattice::fcc(), [3, 2, 1], (0.3, 0.3, 3.0, 2.0 / 3.0), 1.0).nev(8),
        Case::new(Lattice::sc(), [3, 2, 4], (3.0, 0.3, 1.0, 0.4), 1.0).nev(8),
    ];
    let got: Vec<(usize, usize)> = cases.iter().map(validate_case).collect();
    assert_eq!(got, vec![(9, 9), (12, 12)]);
}

/// More scan cases (session 5, second round): the proportional path in the whole space of a
/// tiny block returned the deflated rigid modes' zero Ritz values as roots w = +-2.3e8j, and a
/// window's rounding slack of 1e-8 |w| let them into the window 2:2.2; distinct slow
/// overdamped roots (5.5556e-4j, 3e-6 apart) were grouped into one 34-fold cluster by an
/// absolute 1e-7, so the Bloch projection gave them their mean; a window from 0 over heavily
/// overdamped roots.
#[test]
fn whole_space_junk_slow_root_clusters_and_overdamped_windows_validate() {
    let cases = [
        Case::new(Lattice::sc(), [1, 2, 1], (0.0, 0.0, 0.1, 0.4), 2.1).window(2.0, 2.2),
        Case::new(Lattice::sc(), [4, 1, 2], (3.0, 0.01, 3.0, 2.0 / 3.0), 0.0)
            .nev(1)
            .general(true),
        Case::new(Lattice::fcc(), [1, 1, 3], (3.0, 0.01, 0.5, 2.0 / 3.0), 0.25).window(0.0, 0.5),
    ];
    let got: Vec<(usize, usize)> = cases.iter().map(validate_case).collect();
    assert_eq!(got, vec![(1, 1), (15, 15), (144, 144)]);
    // rK = 0: a cluster of simple zeros (K U = 0, D U != 0) as large as the block was cut
    // (24 of its 109 members) although the verification restart found no more
    let zeros = validate_case(
        &Case::new(Lattice::bcc(), [3, 3, 2], (1.0, 0.0, 0.5, 2.0 / 3.0), 0.5).nev(16),
    );
    assert_eq!(zeros, (121, 121));
    // a window whose four roots sit at Im w = 0.886, behind 233 nearer roots: none came back
    let high = validate_case(
        &Case::new(Lattice::bcc(), [4, 2, 3], (0.01, 0.01, 1.0, 0.1), 0.325).window(0.3, 0.35),
    );
    assert_eq!(high, (4, 4));
}

/// rK = rD = zeta = 0 on SC: every rotation and whole lines of translations are free, the
/// Krylov space exhausts itself, and the random vectors that replace dependent ones (outside
/// the operator's range) came back as roots w = +-1.7e7j in the window 0:0.2. Genuine Ritz
/// values are bounded below by 1 / (mu_max + |sigma|). The zero cluster (136 roots) was cut
/// too, until the free rotations were taken out of the iteration and reported exactly
/// (session 8): the 17 line mechanisms left fit in one block, and the set is complete.
#[test]
fn an_exhausted_space_returns_no_roots_from_outside_the_operators_range() {
    let (m, block, mat) = periodic_block(&Lattice::sc(), [2, 2, 4], (0.0, 0.0, 0.0, 0.4));
    let opts = ModeOptions {
        target: 0.1,
        window: Some((0.0, 0.2)),
        proportional: m.law.proportional_factor(),
        max_cluster: 48,
        ..Default::default()
    };
    let sol = solve_modes(&mat, &opts, |_| {}).unwrap();
    let bound = mat.root_bound();
    for md in &sol.modes {
        assert!(md.omega.norm() <= bound, "root {} beyond {bound}", md.omega);
        assert!(
            md.backward_error <= 1e-12,
            "{}: {:e}",
            md.omega,
            md.backward_error
        );
    }
    let v = validate_periodic(&m, &block, &mat, &sol, Searched::Window(0.0, 0.2)).unwrap();
    assert!(v.max_rel_error <= 1e-12, "{:e}", v.max_rel_error);
    assert!(v.missing.is_empty(), "missing {:?}", v.missing);
    assert_eq!((v.modes.len(), v.required), (136, 136));
    assert!(!sol
        .messages
        .iter()
        .any(|t| t.contains("it may have more members")));
}

/// Roots exactly as far from the target as the deflated zeros tie with them and are
/// selected with them, so their whole cluster must converge. BCC 4x3x4 at zeta 3, rK 0.3,
/// rD 0, target 0.5, nev 16 (a random scan, session 6): four roots nearer than 0, the twelve
/// zeros at distance 0.5, and four roots at w = 1, also at 0.5; one of those came back (as
/// the iteration's guard) and three were missing.
#[test]
fn roots_tying_with_the_deflated_zeros_come_back_whole() {
    assert_complete(
        &Case::new(Lattice::bcc(), [4, 3, 4], (3.0, 0.3, 0.0, 0.4), 0.5).nev(16),
        20,
    );
}

/// A group of close clusters larger than the block: FCC 6^3 periodic at rK = 0 has two
/// 24-fold clusters 1 % apart behind the twelve roots nearest w = 1, and with block 24 one new
/// value converged every 20-40 restarts (an error after 300 restarts, 49 s). A stagnating
/// iteration now doubles its block (to 48) and converges; the set validates completely.
#[test]
fn a_stagnating_iteration_grows_its_block_and_converges() {
    let law = ContactLaw::nondimensional(0.05, 0.0, 0.5).unwrap();
    let m = Model::new(Lattice::fcc(), law, 0.4).unwrap();
    let block = Block::uniform(&m.lattice, [6, 6, 6], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&block, &m);
    // the subspace of sessions 7-10 (8 blocks of 24), where block 24 stagnated
    let opts = ModeOptions {
        target: 1.0,
        nev: 20,
        proportional: m.law.proportional_factor(),
        max_cluster: 48,
        max_dim: Some(192),
        ..Default::default()
    };
    let sol = solve_modes(&mat, &opts, |_| {}).unwrap();
    assert_eq!(sol.block, 48);
    assert!(
        sol.messages.iter().any(|m| m.contains("block grown to 48")),
        "{:?}",
        sol.messages
    );
    assert_eq!(sol.modes.len(), 36);
    let v = validate_periodic(&m, &block, &mat, &sol, Searched::Target(1.0)).unwrap();
    assert!(v.missing.is_empty(), "missing {:?}", v.missing);
    assert!(v.max_rel_error <= 1e-12, "{}", v.max_rel_error);
}

/// A cluster larger than the block: 28 roots at one w (block 24). The verification restart
/// locked the guard with the wanted set, so the first check after one fresh block found every
/// wanted value converged, and the 4 members the full block had left out were never found
/// (a random scan of larger blocks, session 15: 32 of 36 roots). The guard is now found
/// again from the fresh block, and the missing members, nearer than it, converge first.
#[test]
fn a_verification_restart_finds_the_members_a_full_block_left_out() {
    let c = Case::new(Lattice::sc(), [6, 4, 4], (0.942, 1.0, 0.0, 1.235), 1.689)
        .nev(18)
        .general(true);
    assert_complete(&c, 36);
}

/// Vectors of a cluster carry its nearly degenerate neighbours at residual / gap (1e-5 here),
/// which the rotation into Bloch waves must not take for a Bloch wave of its own. SC 2x4x3 at
/// zeta 1e-6, rK 2, rD 0.5, Q 2, target 2, nev 30: TO and LA roots at kz = +-pi/3 lie 1.3e-6
/// apart (relative); a third amplitude at +pi/3 took the place of one at -pi/3 (a random scan,
/// session 6), which validation then counted missing.
#[test]
fn contamination_from_a_nearly_degenerate_cluster_is_no_bloch_wave() {
    assert_complete(
        &Case::new(Lattice::sc(), [2, 4, 3], (1e-6, 2.0, 0.5, 2.0), 2.0).nev(30),
        30,
    );
}

/// A cluster grouped at the relative tolerance can hold nearly degenerate roots that differ by
/// more than the validation's bound: SC 4x1x3 at zeta 1e-6, rK 2, rD 0.1, `--general`,
/// target 2 (a random scan, session 7) has six roots at Re w = 1.41421356237 in one cluster,
/// four with Im w = 1.889e-6 and two with 2.000e-6. Each rotated Bloch wave got the cluster's
/// mean, 5.2e-8 off both, and 6 roots were counted missing; from the QEP within each
/// (cluster, k) group they match the Bloch roots to rounding.
#[test]
fn nearly_degenerate_roots_in_one_cluster_keep_their_own_frequencies() {
    assert_complete(
        &Case::new(Lattice::sc(), [4, 1, 3], (1e-6, 2.0, 0.1, 0.4), 2.0).general(true),
        21,
    );
}

/// The same on a heavily damped, nearly frictionless block: FCC 1x3x3 at zeta 0.05, rK 0.01,
/// rD 3, Q 0.1, `--general`, target 0.1 (a random scan, session 6: off by 9.05e-9 with the
/// cluster's mean, against validate's 1e-9).
#[test]
fn slow_overdamped_roots_in_one_cluster_keep_their_own_frequencies() {
    assert_complete(
        &Case::new(Lattice::fcc(), [1, 3, 3], (0.05, 0.01, 3.0, 0.1), 0.1).general(true),
        25,
    );
}

/// Frictionless blocks (rK = 0) have three free rotations per sphere: exact double roots
/// w = 0 with a unit vector each, a null space larger than a Krylov block spans. The
/// proportional path now keeps them out of its Lanczos iteration and reports them exactly
/// (the general path did already), the rigid-body modes are deflated without their parts on
/// those DOFs (on SC a rigid rotation is null too, and its rotation part is one of them),
/// and zeros the iteration finds (line mechanisms) join the exact ones in one cluster.
/// Before (random scans, sessions 6 and 7): FCC 1x3x2 at zeta 0, target 0: 4 zeros missing;
/// SC 4x2x2 at zeta 0: 10 missing; SC 2x4x2 at zeta 1e-6, rD 0, window 0:0.5: 12 missing on
/// the proportional path and 90 with `--general`.
#[test]
fn free_rotations_leave_the_iteration_and_zero_clusters_come_back_whole() {
    let undamped = (0.0, 0.0, 0.0, 0.4);
    let window = Case::new(Lattice::sc(), [2, 4, 2], (1e-6, 0.0, 0.0, 0.4), 0.1).window(0.0, 0.5);
    for (case, count) in [
        (Case::new(Lattice::fcc(), [1, 3, 2], undamped, 0.0), 158),
        (Case::new(Lattice::sc(), [4, 2, 2], undamped, 0.0), 136),
        (window.clone(), 136),
        (window.general(true), 136),
    ] {
        assert_eq!(
            validate_case(&case),
            (count, count),
            "{:?} general {}",
            case.cells,
            case.general
        );
    }
}

/// A window's selection widens its edges by a relative 1e-8; the wanted disk of the iteration
/// must reach as far, or a cluster on the edge is cut. SC 4x2x2 at zeta 1e-6, rK 0, rD 1,
/// window 2:2.05: a triple root at Re w = 2 - 3.6e-11 lay inside the selection but outside the
/// wanted disk; one member converged anyway and was returned, two were missing.
#[test]
fn a_cluster_on_a_window_edge_comes_back_whole() {
    assert_complete(
        &Case::new(Lattice::sc(), [4, 2, 2], (1e-6, 0.0, 1.0, 0.4), 2.0).window(2.0, 2.05),
        20,
    );
}

/// Critical damping: FCC 2x2x3 at zeta 1, rK = rD = 0 (D = 2 K) has modes with mu = 1, whose
/// roots lambda^2 + 2 lambda + 1 = 0 coalesce at w = j. The proportional path split them by
/// the rounding of mu into complex pairs with Re w = +-1.5e-8, and a window from 0 cut the
/// negative halves (4 of 8 missing); it now returns the double root, and validate holds
/// coalescing pairs to the sqrt(eps) limit (both solvers resolve them only that far). The
/// window also holds the slow overdamped roots crowding w = j / c, solved on this small block
/// by computing every mu.
#[test]
fn critically_damped_pairs_on_a_window_edge_validate() {
    assert_complete(
        &Case::new(Lattice::fcc(), [2, 2, 3], (1.0, 0.0, 0.0, 0.4), 1.0).window(0.0, 0.2),
        576,
    );
}

/// A stagnating Lanczos iteration doubles its block, as the general path's does: FCC 4^3,
/// undamped, rK 0.01, Q 2/3, window 2:2.05 (a random scan, session 8) had 122 of its 123
/// wanted values from restart 17 on and ended in an error after 300 restarts.
#[test]
fn a_stagnating_lanczos_iteration_grows_its_block() {
    assert_complete(
        &Case::new(Lattice::fcc(), [4, 4, 4], (0.0, 0.01, 0.0, 2.0 / 3.0), 2.0).window(2.0, 2.05),
        122,
    );
}

/// A block with nothing to iterate on: a single SC sphere at rK = 0 has K = D = 0 on every
/// DOF (its contacts are with its own images), so all 12 roots are exact zeros. Once the
/// free DOFs left the iterations, both paths ended in "invalid value for `dim`: 0" (a first
/// version of this session's change).
#[test]
fn a_block_of_free_dofs_only_is_all_exact_zeros() {
    for general in [false, true] {
        assert_eq!(
            validate_case(
                &Case::new(Lattice::sc(), [1, 1, 1], (0.0, 0.0, 0.5, 0.4), 3.0)
                    .nev(4)
                    .general(general)
            ),
            (12, 12),
            "general {general}"
        );
    }
}

/// The zero solve of K + D that finds the mechanisms must reach past the zero cluster: BCC
/// 2x3x2 at zeta 3, rK 2, rD 1, Q 0.1, target 5, nev 1 (a random scan, session 8) has three
/// H-point counter-rotations; asked for 2 modes, the solve stopped with two of them, and the
/// third came back from the QEP as a root w = 1.6e-7 - 1.1e-7j. All 12 zeros are exact now.
#[test]
fn every_mechanism_of_a_zero_cluster_is_deflated() {
    assert_complete(
        &Case::new(Lattice::bcc(), [2, 3, 2], (3.0, 2.0, 1.0, 0.1), 5.0).nev(1),
        12,
    );
}

/// A start vector's components along the deflated rigid-body modes are amplified by
/// 1 / |sigma| in (K - sigma M)^-1; unprojected, their rounding leaks into the other modes.
/// SC 1x2x1 at zeta 0, rK 0, target 0: two spheres whose only contacts join them along y, so
/// the one genuine mode is w = 2 (u_y opposite); with the operator's input not projected
/// (a version of this session's change) it came back 1.3e-11 off.
#[test]
fn deflated_directions_do_not_leak_into_the_other_modes() {
    let (m, _, mat) = periodic_block(&Lattice::sc(), [1, 2, 1], (0.0, 0.0, 0.0, 0.4));
    let opts = ModeOptions {
        target: 0.0,
        nev: 4,
        proportional: m.law.proportional_factor(),
        ..Default::default()
    };
    let sol = solve_modes(&mat, &opts, |_| {}).unwrap();
    let nonzero: Vec<_> = sol
        .modes
        .iter()
        .filter(|md| md.omega.norm() > 1e-8)
        .collect();
    assert_eq!(nonzero.len(), 2);
    for md in nonzero {
        assert!(
            (md.omega.re.abs() - 2.0).abs() <= 4.0 * f64::EPSILON && md.omega.im == 0.0,
            "{}",
            md.omega
        );
    }
}

/// Nearly undamped and frictionless (zeta 1e-6, rK 0, rD 0.5): 96 rotations without stiffness
/// are exact simple zeros, and the rotations' decay roots (w ~ 1e-5 j) sit next to them. FCC
/// 2x1x4, target 0.1, nev 1 (a random scan, session 6): 174 of the 181 roots of the zero group
/// were missing (found 5e-5 off); with the zeros removed from the linearisation the set
/// validates completely.
#[test]
fn decay_roots_beside_structural_zeros_validate_completely() {
    assert_complete(
        &Case::new(Lattice::fcc(), [2, 1, 4], (1e-6, 0.0, 0.5, 0.4), 0.1).nev(1),
        181,
    );
    // the whole space (a window over every root of a heavily overdamped block) keeps the
    // simple zeros in the pencil: removed there, 5 of 576 roots came back with mixed vectors
    assert_complete(
        &Case::new(Lattice::fcc(), [4, 3, 1], (3.0, 0.0, 3.0, 0.4), 5.0).window(0.0, 0.5),
        576,
    );
}

/// Free rotations (kt = dt = 0) on the general path: K and D do not touch the rotation DOFs,
/// which decouple from the QEP (lambda^2 m u = 0 there) as exact double roots w = 0. FCC
/// 3x4x1 at zeta 0.05, Q 2/3, `--general`, window 0:0.05 (a random scan, session 6): all 294
/// roots were counted missing (the 288 zeros scattered, 14 s); with those DOFs removed from the
/// linearisation and reported exactly, complete in under a second.
#[test]
fn free_rotations_on_the_general_path_are_exact_double_zeros() {
    assert_complete(
        &Case::new(Lattice::fcc(), [3, 4, 1], (0.05, 0.0, 0.0, 2.0 / 3.0), 0.1)
            .window(0.0, 0.05)
            .general(true),
        294,
    );
}

/// Rotation-only mechanisms at kt = 0 keep the reduced pencil (session 9). BCC 3x1x2 at
/// zeta 1e-6, rK 0, rD 0.1: the H-point counter-rotations (K U = D U = 0) live on the
/// structural rotation DOFs alone, which made the mechanism round fall back to the full
/// linearisation, where the 33 structural zeros (1e-6 from their decay roots) scattered by
/// 1e-10: at target 0.1 the decay roots came back 1.7e-3 off and 66 of 78 roots were counted
/// missing; at target 0, 33 of 45. Deflated as [U; 0] in the reduced pencil and reported twice
/// (the structural zeros then span the rest), both sets are complete.
#[test]
fn rotation_only_mechanisms_are_deflated_in_the_reduced_pencil() {
    let case = Case::new(Lattice::bcc(), [3, 1, 2], (1e-6, 0.0, 0.1, 0.4), 0.1);
    assert_complete(&case, 78);
    assert_complete(
        &Case {
            target: 0.0,
            ..case
        },
        51,
    );
}

/// A whole-space run under light damping keeps the structural zeros out of the pencil
/// (session 9). FCC 2x1x2 at zeta 1e-6, rK 0, rD 0.1, Q 2, window 0:0.5, `--general`: in the
/// full linearisation each structural zero and its decay root 1e-6 away form a nearly
/// defective pair; the zeros scattered, a decay root came back 8.5e-4 off and 96 of 102
/// roots were counted missing.
#[test]
fn a_whole_space_run_under_light_damping_keeps_the_reduced_pencil() {
    assert_complete(
        &Case::new(Lattice::fcc(), [2, 1, 2], (1e-6, 0.0, 0.1, 2.0), 0.5)
            .window(0.0, 0.5)
            .general(true),
        102,
    );
}

/// A window edge on the imaginary axis holds both members of a critically damped pair on the
/// general path (session 9). BCC 3x1x2 at zeta 0.05, rK 0.01, rD 0.5, Q 2/3, window 0:0.5:
/// three TO pairs at k = 0 are critically damped (w = 0.4j, double); the QEP solver splits
/// each by about sqrt(eps) |w|, one member at Re w = -7e-9, which fell out of the window:
/// 3 of 48 roots were counted missing.
#[test]
fn critically_damped_pairs_on_the_general_path_stay_in_a_window_from_zero() {
    assert_complete(
        &Case::new(Lattice::bcc(), [3, 1, 2], (0.05, 0.01, 0.5, 2.0 / 3.0), 1.0).window(0.0, 0.5),
        48,
    );
}

/// A wanted set of more than half the space goes to the whole space at once on a small block
/// (session 9). FCC 2x2x3 at zeta 0.3, rK 0, rD 0.1, window 0:0.2 holds 294 roots, most of
/// them purely imaginary overdamped ones: the restarted iteration re-expanded its subspace
/// for 4.2 s (FCC 3x3x4, the same law and window: more than 300 s) before the whole space
/// solved it; now it hands over as soon as the set is that wide (2.1 s; 3x3x4: 32 s).
#[test]
fn a_wanted_set_of_half_the_space_goes_to_the_whole_space_at_once() {
    let case = Case::new(Lattice::fcc(), [2, 2, 3], (0.3, 0.0, 0.1, 0.4), 0.1).window(0.0, 0.2);
    let (m, _, mat) = periodic_block(&case.lattice, case.cells, case.law);
    let sol = solve_modes(&mat, &case.options(&m), |_| {}).unwrap();
    assert!(
        sol.messages
            .iter()
            .any(|m| m.contains("too wide a set") && m.contains("whole space")),
        "{:?}",
        sol.messages
    );
    assert_complete(&case, 294);
}

/// A block too large for the automatic whole-space retry says what the whole space would
/// cost when its restarted iteration fails (session 9): FCC 4^3 at zeta 0.3, rK 0.01, rD 3,
/// target 0.1 converges none of its 26 wanted roots in 300 restarts, and `--max-dim 3072`
/// solves it completely in 64 s. (Two restarts here, for the test's time.)
#[test]
fn a_failed_iteration_names_the_whole_space_it_could_use() {
    let case = Case::new(Lattice::fcc(), [4, 4, 4], (0.3, 0.01, 3.0, 0.4), 0.1);
    let (m, _, mat) = periodic_block(&case.lattice, case.cells, case.law);
    let opts = ModeOptions {
        max_restarts: 2,
        ..case.options(&m)
    };
    let err = solve_modes(&mat, &opts, |_| {}).unwrap_err().to_string();
    assert!(err.contains("did not converge in 2 restarts"), "{err}");
    assert!(err.contains("--max-dim 3072"), "{err}");
}

/// The whole null space of K leaves the linearisation at kt = 0, not only its coordinate
/// directions (session 9). With normal springs only, simple cubic blocks have sliding lines
/// (K U = 0 for a whole line of spheres sliding along its own axis past its neighbours) and
/// BCC blocks zone-edge shear modes, each a simple zero 1e-6 from its decay root at zeta 1e-6:
/// nearly defective pairs that scattered by 1e-10. SC 2x4x3 at zeta 1e-6, rK 0, rD 0.1,
/// target 0.1: 137 of 196 roots missing, 8.3e-3 off; BCC 2x2x2 at rD 3, Q 0.1, target 0.5,
/// nev 16 (scan seed 903): 57 of 69 missing before this session, 4 after the structural
/// mechanism fix. With the null space of K found on the DOFs K touches (the zero cluster of
/// (K, M)) and removed with the structural ones, both are complete.
#[test]
fn the_null_space_of_k_leaves_the_linearisation_with_the_structural_zeros() {
    assert_complete(
        &Case::new(Lattice::sc(), [2, 4, 3], (1e-6, 0.0, 0.1, 0.4), 0.1),
        196,
    );
    assert_complete(
        &Case::new(Lattice::bcc(), [2, 2, 2], (1e-6, 0.0, 3.0, 0.1), 0.5).nev(16),
        69,
    );
}
