//! Kruyt 2012 against its own closed forms and exact symmetries.

use grainwave::bloch::asymptotic::{continuum, small_k, table1_corrected, table1_printed};
use grainwave::bloch::{BlochSolver, Branch};
use grainwave::model::{ContactLaw, Lattice, Model};
use num_complex::Complex64 as C64;

fn solver(l: Lattice, zeta: f64, rk: f64, rd: f64) -> BlochSolver {
    BlochSolver::new(Model::new(l, ContactLaw::nondimensional(zeta, rk, rd).unwrap(), 0.4).unwrap())
        .unwrap()
}

fn branch(p: &grainwave::bloch::BlochPoint, b: Branch) -> Vec<C64> {
    p.modes
        .iter()
        .filter(|m| m.branch == b)
        .map(|m| m.root.omega)
        .collect()
}

/// Table 1 (corrected longitudinal damping) against the numerics at Rk = 1e-4 along [100]:
/// the relative deviation is O((Rk)^2), so 1e-6 is a sharp test.
#[test]
fn table1_corrected_matches_numerics_at_small_k() {
    let rk_small = 1e-4;
    for &(zeta, rk, rd) in &[
        (0.05, 1.0, 1.0),
        (0.05, 1.0, 0.5),
        (0.025, 0.5, 1.0),
        (0.01, 0.3, 0.2),
        (0.1, 2.0, 0.7),
    ] {
        let s = solver(Lattice::fcc(), zeta, rk, rd);
        let p = s.solve([rk_small, 0.0, 0.0], None).unwrap();
        let t = table1_corrected(zeta, rk, rd, 0.4);
        let la = branch(&p, Branch::LA)[0];
        let ta = branch(&p, Branch::TA);
        let lo = branch(&p, Branch::LO)[0];
        let to = branch(&p, Branch::TO);
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(
            rel(la.re / rk_small, t[0]) < 1e-6,
            "LA speed {} vs {}",
            la.re / rk_small,
            t[0]
        );
        assert!(
            rel(la.im / rk_small.powi(2), t[1]) < 1e-6,
            "LA damping {} vs {}",
            la.im / rk_small.powi(2),
            t[1]
        );
        for w in &ta {
            assert!(rel(w.re / rk_small, t[2]) < 1e-6);
            assert!(rel(w.im / rk_small.powi(2), t[3]) < 1e-6);
        }
        // the optical branches are triple at k = 0 (LO + 2 TO)
        for w in to.iter().chain([&lo]) {
            assert!(rel(w.re, t[4]) < 1e-6, "optical {} vs {}", w.re, t[4]);
            assert!(rel(w.im, t[5]) < 1e-6);
        }
    }
}

/// The printed Table 1 gives 4 (1 + 4 rD) zeta for the longitudinal damping; the derivation and
/// the numerics agree on 4 (1 + rD) zeta. With rD = 1 the printed value is 2.5 x too large.
#[test]
fn printed_table1_longitudinal_damping_is_wrong() {
    let (zeta, rk, rd) = (0.05, 1.0, 1.0);
    let s = solver(Lattice::fcc(), zeta, rk, rd);
    let p = s.solve([1e-4, 0.0, 0.0], None).unwrap();
    let got = branch(&p, Branch::LA)[0].im / 1e-8;
    let printed = table1_printed(zeta, rk, rd, 0.4)[1];
    let corrected = table1_corrected(zeta, rk, rd, 0.4)[1];
    assert!((got - corrected).abs() < 1e-6 * corrected);
    assert!(
        (printed / got - 2.5).abs() < 1e-6,
        "printed/numerics = {}",
        printed / got
    );
    // everything else in Table 1 is right
    let pr = table1_printed(zeta, rk, rd, 0.4);
    for i in [0, 2, 3, 4, 5] {
        assert_eq!(pr[i], corrected_at(i));
    }
    fn corrected_at(i: usize) -> f64 {
        table1_corrected(0.05, 1.0, 1.0, 0.4)[i]
    }
}

/// The closed-form long-wave limit (any lattice, any direction, degenerate perturbation for
/// damping) against the numerics at Rk = 1e-5.
#[test]
fn small_k_closed_forms_match_numerics_for_all_lattices_and_directions() {
    let dirs = [
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 1.0, 1.0],
        [0.3, -0.5, 0.8],
    ];
    for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        for &(zeta, rk, rd) in &[(0.05, 1.0, 0.5), (0.03, 0.4, 1.5)] {
            let s = solver(lat.clone(), zeta, rk, rd);
            for d in dirs {
                let lim = small_k(&s.model, d).unwrap();
                let e = lim.direction;
                let h = 1e-5;
                let p = s.solve([h * e[0], h * e[1], h * e[2]], None).unwrap();
                let mut ac: Vec<C64> = p
                    .modes
                    .iter()
                    .filter(|m| matches!(m.branch, Branch::LA | Branch::TA))
                    .map(|m| m.root.omega)
                    .collect();
                // speed, then damping for (nearly) degenerate speeds
                let key = |re: f64, im: f64| ((re * 1e6).round(), im);
                ac.sort_by(|a, b| {
                    key(b.re / h, b.im)
                        .partial_cmp(&key(a.re / h, a.im))
                        .unwrap()
                });
                let mut lims = lim.acoustic.clone();
                lims.sort_by(|a, b| {
                    key(b.speed, b.damping * h * h)
                        .partial_cmp(&key(a.speed, a.damping * h * h))
                        .unwrap()
                });
                for (w, a) in ac.iter().zip(&lims) {
                    assert!(
                        (w.re / h - a.speed).abs() < 1e-7 * a.speed,
                        "{:?} {d:?}: speed {} vs {}",
                        lat.kind(),
                        w.re / h,
                        a.speed
                    );
                    assert!(
                        (w.im / (h * h) - a.damping).abs() < 1e-6 * a.damping,
                        "{:?} {d:?}: damping {} vs {}",
                        lat.kind(),
                        w.im / (h * h),
                        a.damping
                    );
                }
                let q = s.solve([0.0; 3], Some(d)).unwrap();
                let mut op: Vec<C64> = q
                    .modes
                    .iter()
                    .filter(|m| matches!(m.branch, Branch::LO | Branch::TO))
                    .map(|m| m.root.omega)
                    .collect();
                op.sort_by(|a, b| a.re.total_cmp(&b.re));
                let mut lo: Vec<_> = lim.optical.clone();
                lo.sort_by(|a, b| a.omega_re.total_cmp(&b.omega_re));
                for (w, o) in op.iter().zip(&lo) {
                    assert!((w.re - o.omega_re).abs() < 1e-13 * o.omega_re.abs().max(1.0));
                    assert!((w.im - o.omega_im).abs() < 1e-13 * o.omega_im.abs().max(1.0));
                }
            }
        }
    }
}

/// The paper (Section 5) says small-k results do not depend on the direction of k. True for
/// the paper's rK = rD = 1 on FCC and BCC; false in general (cubic anisotropy ~ 1 - rK).
#[test]
fn direction_independence_holds_only_for_rk_one() {
    let dirs = [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]];
    for lat in [Lattice::fcc(), Lattice::bcc()] {
        let iso = solver(lat.clone(), 0.05, 1.0, 1.0);
        let speeds: Vec<Vec<f64>> = dirs
            .iter()
            .map(|d| {
                small_k(&iso.model, *d)
                    .unwrap()
                    .acoustic
                    .iter()
                    .map(|a| a.speed)
                    .collect()
            })
            .collect();
        for s in &speeds[1..] {
            for (a, b) in s.iter().zip(&speeds[0]) {
                assert!((a - b).abs() < 1e-12 * b, "{:?}: {a} vs {b}", lat.kind());
            }
        }
        let aniso = solver(lat.clone(), 0.05, 0.5, 1.0);
        let l100 = small_k(&aniso.model, dirs[0]).unwrap().acoustic[0].speed;
        let l111 = small_k(&aniso.model, dirs[2]).unwrap().acoustic[0].speed;
        assert!(
            (l100 - l111).abs() > 1e-3 * l100,
            "{:?}: expected anisotropy at rK = 0.5",
            lat.kind()
        );
    }
}

/// Continuum constants: for FCC with rK = 1 (isotropic), lambda = G (Cauchy relation
/// broken by rotations?) -- checked against the slopes directly: rho c_L^2 = lambda + 2G.
#[test]
fn continuum_constants_reproduce_the_slopes() {
    let s = solver(Lattice::fcc(), 0.05, 1.0, 0.5);
    let lim = small_k(&s.model, [1.0, 0.0, 0.0]).unwrap();
    let c = continuum(&s.model, &lim).unwrap();
    let cl = lim.acoustic[0].speed;
    let ct = lim.acoustic[1].speed;
    assert!((c.density * cl * cl - (c.lambda + 2.0 * c.shear)).abs() < 1e-12);
    assert!((c.density * ct * ct - c.shear).abs() < 1e-12);
    assert!((lim.acoustic[0].damping - (c.kappa + 2.0 * c.eta) / (2.0 * c.density)).abs() < 1e-12);
    assert!((lim.acoustic[1].damping - c.eta / (2.0 * c.density)).abs() < 1e-12);
    // FCC, m = 1, V = 4 sqrt 2: rho c_T^2 = 2 (1 + rK) / (4 sqrt 2)
    assert!((c.shear - 2.0 * 2.0 / (4.0 * 2f64.sqrt())).abs() < 1e-12);
}

/// Roots pair exactly as (w, -conj w), all have Im w >= 0 (passive lattice), and with
/// proportional damping (rD = rK, D = 2 zeta K) every underdamped root lies on the circle
/// |w - j/(2 zeta)| = 1/(2 zeta).
#[test]
fn pairing_passivity_and_the_proportional_circle() {
    for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let zeta = 0.07;
        let s = solver(lat.clone(), zeta, 0.6, 0.6);
        for i in 0..25 {
            let t = i as f64 * 0.13;
            let p = s.solve([0.4 * t, 0.1 * t, -0.3 * t], None).unwrap();
            let roots: Vec<C64> = p.all_roots().iter().map(|r| r.omega).collect();
            for w in &roots {
                assert!(w.im >= 0.0, "Im w < 0: {w}");
                let mirror = C64::new(-w.re, w.im);
                assert!(roots.contains(&mirror), "no partner for {w}");
                if w.re.abs() > 1e-12 {
                    let r = (w - C64::new(0.0, 1.0 / (2.0 * zeta))).norm();
                    assert!(
                        (r - 1.0 / (2.0 * zeta)).abs() < 1e-13 / (2.0 * zeta),
                        "{w} off the circle by {}",
                        r - 1.0 / (2.0 * zeta)
                    );
                }
            }
        }
    }
}

/// At k = 0 the translations are exactly free: six roots w = 0 exactly, with pure
/// translation eigenvectors; also for general damping.
#[test]
fn exact_free_translations_at_gamma() {
    for (rk, rd) in [(1.0, 1.0), (1.0, 0.5), (0.0, 0.5)] {
        let s = solver(Lattice::bcc(), 0.05, rk, rd);
        let p = s.solve([0.0; 3], Some([0.0, 0.0, 1.0])).unwrap();
        let acoustic: Vec<_> = p
            .modes
            .iter()
            .filter(|m| matches!(m.branch, Branch::LA | Branch::TA))
            .collect();
        assert_eq!(acoustic.len(), 3);
        for m in acoustic {
            assert_eq!(m.root.omega, C64::new(0.0, 0.0));
            assert_eq!(m.partner.omega, C64::new(0.0, 0.0));
            let rot: f64 = m.root.vector[3..].iter().map(|v| v.norm_sqr()).sum();
            assert_eq!(rot, 0.0);
        }
    }
}

/// Free rotations (rK = rD = 0): rotations never enter the contact law, so three modes have
/// w = 0 (twice) at every k.
#[test]
fn free_rotations_when_tangential_law_vanishes() {
    let s = solver(Lattice::fcc(), 0.05, 0.0, 0.0);
    for k in [[0.0, 0.0, 0.3], [0.7, -0.2, 1.1], [0.0, 2.2, 0.0]] {
        let p = s.solve(k, None).unwrap();
        let zeros = p
            .all_roots()
            .iter()
            .filter(|r| r.omega.norm() == 0.0)
            .count();
        assert!(zeros >= 6, "{zeros} exact zeros at {k:?}");
    }
}

/// A sweep that starts at Gamma (where the three acoustic modes are one free cluster with
/// arbitrary labels) must still label the fastest acoustic branch LA, everywhere after Gamma.
#[test]
fn sweep_from_gamma_keeps_la_above_ta() {
    use grainwave::bloch::sweep::{linspace, straight_line};
    for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let s = solver(lat.clone(), 0.05, 1.0, 0.5);
        for dir in [[0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]] {
            let sweep = s
                .sweep(&straight_line(dir, &linspace(0.0, 0.5, 60)), Some(dir))
                .unwrap();
            for p in &sweep.points[1..] {
                let la = branch(&p.point, Branch::LA)[0].re;
                for ta in branch(&p.point, Branch::TA) {
                    assert!(
                        la >= ta.re,
                        "{:?} {dir:?} khat {}: LA {la} below TA {}",
                        lat.kind(),
                        p.khat,
                        ta.re
                    );
                }
            }
        }
    }
}

/// On a path through symmetry points (G-X-W-L-G-K), labels are followed per straight segment
/// from its end nearer Gamma: at both Gamma points the acoustic labels go to w = 0 and the
/// optical ones to the optical frequency, however the sheets hybridise at the zone boundary.
#[test]
fn path_labels_are_physical_at_every_gamma() {
    let s = solver(Lattice::fcc(), 0.05, 1.0, 0.5);
    let names = ["G", "X", "W", "L", "G", "K"];
    let pts: Vec<[f64; 3]> = names
        .iter()
        .map(|n| s.model.lattice.symmetry_point(n).unwrap().rk)
        .collect();
    let mut ks = Vec::new();
    let steps = 40;
    for w in pts.windows(2) {
        let start = if ks.is_empty() { 0 } else { 1 };
        for i in start..=steps {
            let t = i as f64 / steps as f64;
            ks.push([
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
                w[0][2] + t * (w[1][2] - w[0][2]),
            ]);
        }
    }
    let sweep = s.sweep(&ks, None).unwrap();
    let mut near_gamma = 0;
    for p in &sweep.points {
        let kn = (p.point.k.iter().map(|v| v * v).sum::<f64>()).sqrt();
        if kn > 0.0 && kn < 0.3 {
            near_gamma += 1;
            for m in &p.point.modes {
                match m.branch {
                    Branch::LA | Branch::TA => assert!(
                        m.root.omega.re < 1.0,
                        "{} at |Rk| = {kn}: {}",
                        m.branch,
                        m.root.omega
                    ),
                    Branch::LO | Branch::TO => assert!(
                        m.root.omega.re > 5.0,
                        "{} at |Rk| = {kn}: {}",
                        m.branch,
                        m.root.omega
                    ),
                }
            }
        }
    }
    assert!(near_gamma >= 6, "too few points near Gamma: {near_gamma}");
}
