//! Roots of the Bloch QEP (4-7) at one wave vector, accurate to the last digits.
//!
//! Three paths, chosen automatically:
//!
//! * **proportional** (D = c K, including no damping): cyclic Jacobi on M^-1/2 K M^-1/2 gives
//!   mu_i with relative accuracy, and each mode's two roots solve lambda^2 + c mu lambda + mu = 0
//!   exactly (a scalar quadratic per mode).
//! * **general**: the undamped modes start Rayleigh functional iteration on the full QEP;
//!   the result is accepted only if it passes the completeness checks (Newton sums
//!   sum lambda = -tr(M^-1 D), sum lambda^2 = tr((M^-1 D)^2) - 2 tr(M^-1 K), residuals, and
//!   independent eigenvectors for coincident roots).
//! * **dense**: the companion linearisation (faer), each root refined on the QEP. Used when the
//!   general path fails its checks, or on request.
//!
//! Conventions: time factor exp(j w t), lambda = j w, Im w > 0 is decay. Twelve roots: an
//! underdamped mode has w and -conj(w); an overdamped mode has two roots on the positive
//! imaginary axis; a free mode (K U = D U = 0) has w = 0 twice.

use crate::bloch::branches::{classify, Branch};
use crate::bloch::matrices::{BlochQep, CMat6};
use crate::error::{Error, Result};
use crate::model::lattice::norm3;
use crate::model::Model;
use crate::qep::cabs;
use crate::qep::small::{
    functional_roots, jacobi6, normalize, polish, polish_against, polish_from_near, polish_modal,
    qmat, residual, CVec6,
};
use crate::qep::{linearize::companion_eig, omega_from_lambda};
use num_complex::Complex64 as C64;

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };

/// Which algorithm produced a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SolvePath {
    Proportional,
    General,
    /// The general path's iteration started from the neighbouring k-point's modes (sweeps).
    Continued,
    Dense,
}

impl std::fmt::Display for SolvePath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SolvePath::Proportional => {
                "proportional (6x6 symmetric eigenproblem + scalar quadratics)"
            }
            SolvePath::General => {
                "general (modal start + Rayleigh functional iteration on the QEP)"
            }
            SolvePath::Continued => {
                "continued (the neighbouring k-point's modes + Rayleigh functional iteration on the QEP)"
            }
            SolvePath::Dense => "dense (companion linearisation + refinement on the QEP)",
        })
    }
}

/// How to solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PathChoice {
    /// Proportional when D = c K, else general with dense fallback.
    #[default]
    Auto,
    /// Always the dense linearisation (with refinement).
    Dense,
    /// The plain companion eig without refinement: the baseline, for comparisons only.
    CompanionOnly,
}

/// One root w of the QEP with its eigenvector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    /// Non-dimensional complex frequency what (eq. 4-12).
    pub omega: C64,
    /// Amplitude U_a = [u; R theta] of eq. 4-6, unit 2-norm, largest entry real positive.
    pub vector: CVec6,
    /// ||Q(w) U|| / ((|w|^2 ||M|| + |w| ||Dbar|| + ||Kbar||) ||U||) on the original Hermitian
    /// matrices of eq. 4-5 (Frobenius norms).
    pub backward_error: f64,
}

/// One of the six physical modes at k: its reported root and the partner root.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    pub branch: Branch,
    /// Underdamped: the root with Re w > 0. Overdamped: the slower-decaying of its two purely
    /// imaginary roots (Re w = 0, smallest Im w). Free: w = 0.
    pub root: Root,
    /// Underdamped: -conj(w). Overdamped: the faster-decaying imaginary root.
    pub partner: Root,
    pub overdamped: bool,
}

/// Everything known at one wave vector.
#[derive(Debug, Clone)]
pub struct BlochPoint {
    /// R k.
    pub k: [f64; 3],
    /// The six modes, in branch order LA, TA, TA, LO, TO, TO.
    pub modes: Vec<Mode>,
    pub path: SolvePath,
    /// Whether the completeness checks passed (always true unless reported otherwise).
    pub verified: bool,
}

impl BlochPoint {
    /// All 12 roots, sorted by Re w then Im w.
    pub fn all_roots(&self) -> Vec<Root> {
        let mut v: Vec<Root> = self
            .modes
            .iter()
            .flat_map(|m| [m.root, m.partner])
            .collect();
        v.sort_by(|a, b| {
            a.omega
                .re
                .total_cmp(&b.omega.re)
                .then(a.omega.im.total_cmp(&b.omega.im))
        });
        v
    }

    /// Largest backward error over the twelve roots.
    pub fn max_backward_error(&self) -> f64 {
        self.modes
            .iter()
            .flat_map(|m| [m.root.backward_error, m.partner.backward_error])
            .fold(0.0, f64::max)
    }
}

/// A mode in the real form, before labels: slow root, fast/partner root.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RawMode {
    pub slow: (C64, CVec6),
    pub fast: (C64, CVec6),
    pub overdamped: bool,
    /// [`residual`] of `slow` when the solver already knows it (NaN otherwise): the checks
    /// and the reported backward error reuse it instead of recomputing.
    pub slow_residual: f64,
}

impl RawMode {
    /// The residual of the slow root, computed only if not known.
    fn slow_residual(&self, q: &BlochQep) -> f64 {
        if self.slow_residual.is_nan() {
            residual(q, self.slow.0, &self.slow.1)
        } else {
            self.slow_residual
        }
    }
}

fn conj6(x: &CVec6) -> CVec6 {
    x.map(|v| v.conj())
}

fn real6(col: impl Fn(usize) -> f64) -> CVec6 {
    std::array::from_fn(|i| C64::new(col(i), 0.0))
}

/// Builds a mode from one polished root: conjugate partner if complex, otherwise the other
/// real root of the functional, refined.
/// `res` is the residual of (l, x) (the conjugate pair has the same one).
fn mode_from_root(q: &BlochQep, l: C64, x: CVec6, res: f64) -> RawMode {
    if l.im > 0.0 {
        return RawMode {
            slow: (l, x),
            fast: (l.conj(), conj6(&x)),
            overdamped: false,
            slow_residual: res,
        };
    }
    if l.im < 0.0 {
        return RawMode {
            slow: (l.conj(), conj6(&x)),
            fast: (l, x),
            overdamped: false,
            slow_residual: res,
        };
    }
    let (_, other) = functional_roots(q, &x, l);
    let p2 = if other == l {
        None
    } else {
        Some(polish(q, other, &x, 12))
    };
    let (l2, x2) = match p2 {
        Some(p) if p.lambda.im == 0.0 && p.converged => (p.lambda, p.x),
        _ => (other, x),
    };
    let (slow, fast) = if cabs(l) <= cabs(l2) {
        ((l, x), (l2, x2))
    } else {
        ((l2, x2), (l, x))
    };
    RawMode {
        slow,
        fast,
        overdamped: true,
        slow_residual: f64::NAN,
    }
}

/// Modes of the undamped / proportional problem from Jacobi: (mu_i, x_i) with x_i M-normalised.
fn undamped_modes(q: &BlochQep) -> ([f64; 6], [CVec6; 6]) {
    let sm: [f64; 6] = q.m.map(|v| 1.0 / v.sqrt());
    let mut a = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..6 {
            a[i][j] = sm[i] * q.stiffness[i][j] * sm[j];
        }
    }
    let (mu, v) = jacobi6(a);
    let xs: [CVec6; 6] = std::array::from_fn(|j| real6(|i| sm[i] * v[i][j]));
    // eigenvalues of a PSD matrix: clamp rounding-level negatives
    (mu.map(|m| m.max(0.0)), xs)
}

fn proportional_path(q: &BlochQep, c: f64) -> Vec<RawMode> {
    let (mu, xs) = undamped_modes(q);
    let mu_max = mu.iter().fold(0.0f64, |a, &b| a.max(b));
    (0..6)
        .map(|i| {
            let x = xs[i];
            // Jacobi's eigenvalues carry an absolute error of about eps mu_max, and w ~ sqrt(mu)
            // turns it into sqrt(eps) for a zero mode (a planar lattice's out-of-plane
            // mechanism came out as w = 1.2e-8). Small ones are taken from the Rayleigh
            // quotient of the factor form instead: exact to rounding for an exact null vector,
            // and second order in the vector's error otherwise.
            let m = if mu[i] <= 1e-6 * mu_max {
                (q.stiffness_form(&x) / q.mass_form(&x)).max(0.0)
            } else {
                mu[i]
            };
            let mut x = x;
            normalize(&mut x);
            // lambda^2 + c mu lambda + mu = 0
            let (r1, r2) = crate::qep::small::quadratic_roots(1.0, c * m, m, C64::new(0.0, 1.0));
            if r1.im > 0.0 {
                RawMode {
                    slow: (r1, x),
                    fast: (r2, conj6(&x)),
                    overdamped: false,
                    slow_residual: f64::NAN,
                }
            } else {
                let (s, f) = if cabs(r1) <= cabs(r2) {
                    (r1, r2)
                } else {
                    (r2, r1)
                };
                RawMode {
                    slow: (s, x),
                    fast: (f, x),
                    overdamped: true,
                    slow_residual: f64::NAN,
                }
            }
        })
        .collect()
}

/// Degenerate perturbation theory: inside each group of (nearly) equal undamped mu, rotate
/// the undamped vectors to diagonalise the projected damping X^T D X, so each start vector
/// is already the right combination where damping splits a stiffness-degenerate cluster.
fn damping_adapted(q: &BlochQep, mu: &[f64; 6], xs: &mut [CVec6; 6]) {
    let mut i = 0;
    while i < 6 {
        let mut j = i + 1;
        while j < 6 && (mu[j] - mu[i]).abs() <= 1e-8 * mu[j].abs().max(1e-14 * mu[5].abs()) {
            j += 1;
        }
        let c = j - i;
        if c > 1 {
            // X real here (Jacobi vectors), so X^T D X is real symmetric; pad to 6x6 with
            // uncoupled huge diagonal entries (Jacobi never mixes exactly uncoupled blocks)
            let mut a = [[0.0; 6]; 6];
            for r in 0..6 {
                a[r][r] = 1e300 * (r + 1) as f64;
            }
            for a_ in 0..c {
                for b_ in 0..c {
                    let (xa, xb) = (&xs[i + a_], &xs[i + b_]);
                    let mut sum = 0.0;
                    for r in 0..6 {
                        for t in 0..6 {
                            sum += xa[r].re * q.damping[r][t] * xb[t].re;
                        }
                    }
                    a[a_][b_] = sum;
                }
            }
            let (_, v) = jacobi6(a);
            let old: Vec<CVec6> = xs[i..j].to_vec();
            for a_ in 0..c {
                let mut x = [ZERO; 6];
                for b_ in 0..c {
                    for r in 0..6 {
                        x[r] += old[b_][r] * v[b_][a_];
                    }
                }
                xs[i + a_] = x;
            }
        }
        i = j;
    }
}

/// None where a mode's iteration did not converge (the dense path takes the point).
fn general_path(q: &BlochQep) -> Option<Vec<RawMode>> {
    // full-accuracy Jacobi even for start vectors: at tiny k a start accurate only to 1e-8
    // lets the iteration settle on roots whose Im w is off by 1e-9 relative (measured on the
    // reference set)
    let (mu, mut xs) = undamped_modes(q);
    damping_adapted(q, &mu, &mut xs);
    let mut modes: Vec<RawMode> = Vec::with_capacity(6);
    for x in &xs {
        // modal guess: the root of the undamped vector's Rayleigh functional nearest j
        // (the iteration starts from it)
        let p = polish_modal(q, C64::new(0.0, 1.0), x, 12);
        if !p.converged {
            return None;
        }
        modes.push(mode_from_root(q, p.lambda, p.x, p.residual));
    }
    refine_clusters(q, &mut modes, &xs);
    refine_fast_clusters(q, &mut modes);
    snap_free_modes(q, &mut modes);
    Some(modes)
}

/// The modes of a solved point in the solver's real form: where a sweep's next point starts.
/// (Six modes, held on the heap: the solved point's own list moves in, and a sweep moves
/// seeds along without copying them.)
#[derive(Debug, Clone)]
pub(crate) struct Seed {
    k: [f64; 3],
    modes: Vec<RawMode>,
}

/// Iterations a continued mode may take before its point is solved afresh, as many as the
/// general path's: a neighbour's mode usually converges in one step, and a cap of 5 cut
/// off the few that converge slowly at a residual of 6.5e-14, with the root 2e-10 off.
const CONTINUE_ITER: usize = 12;

/// The general path started from the neighbouring point's modes instead of the undamped ones,
/// as the continuation along a sweep: each mode's vector, extrapolated linearly from
/// the two points before (`before`, when there are two), starts Rayleigh functional iteration.
/// The extrapolated start is off by O(h^2) in the step h, so one or two inverse-iteration
/// steps reach working accuracy, where the undamped start needs three to five.
///
/// None (solve afresh) unless every mode converges within [`CONTINUE_ITER`] and the set
/// passes the same completeness checks as the general path: where two branches come close,
/// their starts can converge onto one root, and the Newton sums and the independence test of
/// [`verify_to`] see the root that is missing.
fn continued_path(q: &BlochQep, near: &Seed, before: Option<&Seed>) -> Option<Vec<RawMode>> {
    let dist = |a: [f64; 3], b: [f64; 3]| norm3([a[0] - b[0], a[1] - b[1], a[2] - b[2]]);
    let h = dist(q.k, near.k);
    // extrapolate only forward along an evenly or gradually spaced line (t is the step ratio)
    let back = before.and_then(|b| {
        let t = h / dist(near.k, b.k);
        (t.is_finite() && t <= 2.0).then_some((b, t))
    });
    let start = |i: usize, root: fn(&RawMode) -> &(C64, CVec6)| {
        let x1 = root(&near.modes[i]).1;
        match back {
            Some((b, t)) => extrapolate(&root(&b.modes[i]).1, &x1, t),
            None => x1,
        }
    };
    let starts: [CVec6; 6] = std::array::from_fn(|i| start(i, |m| &m.slow));
    let mut modes = Vec::with_capacity(6);
    for (i, m) in near.modes.iter().enumerate() {
        let p = polish_from_near(q, m.slow.0, &starts[i], CONTINUE_ITER);
        let converged = p.converged && p.residual <= GENERAL_RESIDUAL; // false for NaN
        if !converged {
            return None;
        }
        if !(m.overdamped && p.lambda.im == 0.0) {
            modes.push(mode_from_root(q, p.lambda, p.x, p.residual));
            continue;
        }
        // an overdamped mode's two real roots have vectors of their own: each is continued
        // from its own (the other root of one vector's functional is no root)
        let f = polish_from_near(q, m.fast.0, &start(i, |m| &m.fast), CONTINUE_ITER);
        if !(f.converged && f.residual <= GENERAL_RESIDUAL && f.lambda.im == 0.0) {
            return None;
        }
        let (slow, fast) = if cabs(p.lambda) <= cabs(f.lambda) {
            (p, f)
        } else {
            (f, p)
        };
        modes.push(RawMode {
            slow: (slow.lambda, slow.x),
            fast: (fast.lambda, fast.x),
            overdamped: true,
            slow_residual: slow.residual,
        });
    }
    refine_clusters(q, &mut modes, &starts);
    snap_free_modes(q, &mut modes);
    verify_why(q, &modes, GENERAL_RESIDUAL)
        .is_none()
        .then_some(modes)
}

/// x1 + t (x1 - x0) with x0 first turned to x1's phase (each vector's phase is fixed by its
/// largest entry, which can move to another index between points). Unit vectors that are
/// not close (|x0^H x1| < 0.9: another branch, or a basis turned inside a cluster) give x1.
fn extrapolate(x0: &CVec6, x1: &CVec6, t: f64) -> CVec6 {
    let c: C64 = (0..6).map(|i| x0[i].conj() * x1[i]).sum();
    let a = cabs(c);
    let close = a >= 0.9; // false for NaN
    if !close {
        return *x1;
    }
    let phase = c / a;
    std::array::from_fn(|i| x1[i] + (x1[i] - x0[i] * phase) * t)
}

/// A free mode (Kbar U = Dbar U = 0) is a defective double root w = 0, which iteration and
/// the companion return as a pair +-sqrt(eps) (SC at R k = (pi/2, pi/2, pi/3): w = +-3.0e-8j,
/// one of them growing). Where both roots of a mode are that small and both factor forms of
/// its vector vanish to rounding (eps^2 times the scale for an exact null vector; 1e-26 keeps
/// every root above about 1e-13 as it is), the pair is exactly w = 0.
fn snap_free_modes(q: &BlochQep, modes: &mut [RawMode]) {
    // free_vector's size test, once for all modes (most have no tiny root)
    let tiny = 1e-6 * free_scale(q).sqrt();
    for m in modes.iter_mut() {
        let (a, b) = (cabs(m.slow.0), cabs(m.fast.0));
        if (a == 0.0 && b == 0.0) || a > tiny || b > tiny {
            continue;
        }
        if let (Some(x), Some(_)) = (
            free_vector(q, m.slow.0, &m.slow.1),
            free_vector(q, m.fast.0, &m.fast.1),
        ) {
            *m = RawMode {
                slow: (ZERO, x),
                fast: (ZERO, x),
                overdamped: false,
                slow_residual: f64::NAN,
            };
        }
    }
}

/// The free-mode vector of root `l` with vector `x`, if it is a free mode's w = 0 found as a
/// tiny root: |l| below 1e-6 of the frequency scale, and x (or its projection onto the null
/// space of K + D, which keeps at least 0.9 of it) with both factor forms zero to rounding.
/// The projection matters where the pair is only nearly defective: SC at rK = 0, zeta 3 and
/// R k = (2 pi / 3, pi / 2, pi / 2) in double precision, where the companion's vectors of
/// the pair w = +-5.1e-9 carry errors of 1e-7 (true roots 0 and 3e-14j).
fn free_vector(q: &BlochQep, l: C64, x: &CVec6) -> Option<CVec6> {
    let scale = free_scale(q);
    if scale == 0.0 || cabs(l) > 1e-6 * scale.sqrt() {
        return None;
    }
    let null = |y: &CVec6| {
        let (d, k) = q.damping_stiffness_forms(y);
        d + k <= FREE_FORM * scale * q.mass_form(y)
    };
    if null(x) {
        return Some(*x);
    }
    let sm: [f64; 6] = q.m.map(|v| 1.0 / v.sqrt());
    let a: [[f64; 6]; 6] = std::array::from_fn(|i| {
        std::array::from_fn(|j| sm[i] * (q.stiffness[i][j] + q.damping[i][j]) * sm[j])
    });
    let (mu, v) = jacobi6(a);
    let mut p = [ZERO; 6];
    for j in 0..6 {
        if mu[j] > 1e-10 * mu[5] {
            break;
        }
        // M-orthonormal y_j = M^-1/2 v_j
        let y: CVec6 = real6(|i| sm[i] * v[i][j]);
        if !null(&y) {
            continue;
        }
        let c: C64 = (0..6).map(|i| y[i] * q.m[i] * x[i]).sum();
        for i in 0..6 {
            p[i] += c * y[i];
        }
    }
    if q.mass_form(&p) < 0.81 * q.mass_form(x) || !null(&p) {
        return None;
    }
    normalize(&mut p);
    Some(p)
}

/// Factor forms (x^H (K + D) x relative to the scale and x^H M x) below which a vector is an
/// exact null vector of K and D.
const FREE_FORM: f64 = 1e-26;

/// Exactly degenerate roots (cubic symmetry) have an eigen*space*; polishing each member alone
/// lets rounding noise steer all of them to one vector. One block inverse-iteration step with
/// the cluster's root from independent starting vectors, then M-orthonormalisation, recovers
/// the whole space. Kept only if every vector is an eigenvector to working precision.
pub(crate) fn refine_clusters(q: &BlochQep, modes: &mut [RawMode], starts: &[CVec6]) {
    let n = modes.len();
    let close = |a: &RawMode, b: &RawMode| {
        let (la, lb) = (a.slow.0, b.slow.0);
        a.overdamped == b.overdamped && cabs(la - lb) <= 1e-8 * cabs(la).max(cabs(lb))
    };
    // the common case (no coincident roots) allocates nothing
    if !(0..n).any(|i| (i + 1..n).any(|j| close(&modes[i], &modes[j]))) {
        return;
    }
    for members in coincident_groups(n, |i, j| close(&modes[i], &modes[j])) {
        if cabs(modes[members[0]].slow.0) == 0.0 {
            continue;
        }
        // only collapsed clusters (dependent vectors) need the block step, or clusters with a
        // member that is no eigenvector (the dense path's second copy of a double root: the
        // companion's eigenvectors of a repeated eigenvalue can be far off)
        let collapsed = collapsed(q, &members, |j| &modes[j].slow.1);
        let inexact = members.iter().any(|&j| modes[j].slow_residual(q) > 1e-13);
        if !collapsed && !inexact {
            continue;
        }
        let mut lbar = C64::new(0.0, 0.0);
        for &j in &members {
            lbar += modes[j].slow.0;
        }
        lbar /= members.len() as f64;
        let mut new: Vec<(C64, CVec6, f64)> = Vec::new();
        let mut found: Vec<CVec6> = Vec::new();
        for (t, &j) in members.iter().enumerate() {
            let start = if starts.len() == n {
                starts[j]
            } else {
                starts[t % starts.len()]
            };
            let p = polish_against(q, modes[j].slow.0, &start, &found, 12);
            // deflated, an iteration can leave the cluster for another root (SC at zeta 100,
            // rK 0.01, rD 0, Q 0.1: a member of a double pair at 0.55 went to a real root at
            // 5.1e-3j, and the point lost a root)
            let left = cabs(p.lambda - lbar) > STAYED * cabs(lbar);
            if p.residual > 1e-13 || q.mass_form(&p.x) == 0.0 || left {
                if std::env::var_os("GRAINWAVE_DEBUG").is_some() {
                    eprintln!(
                        "cluster at {} not exact: residual {:e}, root {}",
                        modes[j].slow.0, p.residual, p.lambda
                    );
                }
                new.clear();
                break; // not an exact cluster: leave the individually polished pairs
            }
            found.push(p.x);
            new.push((p.lambda, p.x, p.residual));
        }
        if new.len() != members.len() {
            // the starts did not lead there (a start that is no eigenvector): the cluster's
            // eigenspace is the null space of Q(lbar), from its singular vectors
            match null_space_modes(q, lbar, members.len()) {
                Some(v) => new = v,
                None => continue,
            }
        }
        for (&j, (l, x, res)) in members.iter().zip(new) {
            let m = &mut modes[j];
            if m.overdamped {
                m.slow = (l, x);
                m.slow_residual = res;
            } else {
                *m = RawMode {
                    slow: (l, x),
                    fast: (l.conj(), conj6(&x)),
                    overdamped: false,
                    slow_residual: res,
                };
            }
        }
    }
}

/// The fast roots of overdamped modes that coincide (to 1e-8) with collapsed vectors (two
/// members overlapping by more than 0.5): each fast root is polished from its own mode's slow
/// vector, so an exactly degenerate cluster of decay roots (the three rotations of SC along
/// [111] at rK = 0 decay at one rate) came out with one vector twice. Their eigenspace is
/// rebuilt from the null space of Q at the cluster's root, as [`refine_clusters`] does for
/// slow roots; where that fails the modes stay as they are (and fail [`verify_why`]).
fn refine_fast_clusters(q: &BlochQep, modes: &mut [RawMode]) {
    let fast: Vec<usize> = (0..modes.len()).filter(|&i| modes[i].overdamped).collect();
    let root = |b: usize| modes[fast[b]].fast.0;
    let groups = coincident_groups(fast.len(), |a, b| {
        cabs(root(a) - root(b)) <= 1e-8 * cabs(root(a)).max(cabs(root(b)))
    });
    for members in groups {
        if !collapsed(q, &members, |b| &modes[fast[b]].fast.1) {
            continue;
        }
        let lbar =
            members.iter().map(|&b| modes[fast[b]].fast.0).sum::<C64>() / members.len() as f64;
        if let Some(v) = null_space_modes(q, lbar, members.len()) {
            for (&b, (l, x, _)) in members.iter().zip(v) {
                modes[fast[b]].fast = (C64::new(l.re, 0.0), x);
            }
        }
    }
}

/// The groups of two or more of the indices 0..n that are `close` to the group's first, each
/// index in one group (taken in order).
fn coincident_groups(n: usize, close: impl Fn(usize, usize) -> bool) -> Vec<Vec<usize>> {
    let mut done = vec![false; n];
    let mut groups = Vec::new();
    for i in 0..n {
        if done[i] {
            continue;
        }
        let members: Vec<usize> = (i..n).filter(|&j| !done[j] && close(i, j)).collect();
        for &j in &members {
            done[j] = true;
        }
        if members.len() >= 2 {
            groups.push(members);
        }
    }
    groups
}

/// Whether two members of a cluster have one vector (M-overlap above 0.5): polished one by
/// one, the members of an exactly degenerate root can all go to one vector of its eigenspace.
fn collapsed<'a>(q: &BlochQep, members: &[usize], vector: impl Fn(usize) -> &'a CVec6) -> bool {
    members.iter().enumerate().any(|(a, &i)| {
        members[a + 1..]
            .iter()
            .any(|&j| overlap(q, vector(i), vector(j)) > 0.5)
    })
}

/// Real roots that coincide (sorted by size; to [`NEAR_REAL`] relative, or all zero to the
/// companion's precision, [`ZERO_ROOT`]) with a member that is no eigenvector to working
/// precision, or with two members sharing one vector: the
/// companion's vectors of a repeated eigenvalue can be far off (rK = 0 leaves the rotations
/// without stiffness, a triple root at exactly 0 whose companion vectors had residuals of
/// 1e-10). Their eigenspace is rebuilt from the null space of Q at the cluster's root (0 for
/// the zero cluster).
/// How close (relative) real roots must be to be rebuilt as one cluster by
/// [`refine_real_clusters`]: wide enough to take in a near-degenerate cluster whose members
/// polished onto one root (BCC at zeta 68.8, rK 2.72, rD 81.8, Q 7.93: three slow roots within
/// 5e-8 of 2.4149e-4j, two of them merged, the third 1.1e-8 from them; SC at zeta 22.1, rK
/// 0.0065, rD 34.8, Q 5.61: the third 1.3e-6 from the merged pair), while the gate (a merged
/// pair or an inexact member) leaves distinct exact roots as they are.
const NEAR_REAL: f64 = 1e-5;

fn refine_real_clusters(q: &BlochQep, reals: &mut [(C64, CVec6)]) {
    let scale = reals.iter().map(|r| cabs(r.0)).fold(0.0, f64::max);
    let zero = |l: C64| cabs(l) <= ZERO_ROOT * scale;
    let mut i = 0;
    while i < reals.len() {
        let li = reals[i].0;
        let mut j = i + 1;
        while j < reals.len()
            && ((zero(li) && zero(reals[j].0))
                || cabs(reals[j].0 - li) <= NEAR_REAL * cabs(li).max(cabs(reals[j].0)))
        {
            j += 1;
        }
        let inexact = reals[i..j].iter().any(|r| residual(q, r.0, &r.1) > 1e-13);
        let collapsed =
            (i..j).any(|a| (a + 1..j).any(|b| overlap(q, &reals[a].1, &reals[b].1) > 0.5));
        if j - i >= 2 && (inexact || collapsed) {
            let l = if zero(li) {
                C64::new(0.0, 0.0)
            } else {
                reals[i..j].iter().map(|r| r.0).sum::<C64>() / (j - i) as f64
            };
            let rebuilt = null_space_modes(q, l, j - i)
                .or_else(|| (l.re != 0.0).then(|| projected_cluster_modes(q, l.re, j - i))?);
            if let Some(v) = rebuilt {
                for (r, (lv, x, _)) in reals[i..j].iter_mut().zip(v) {
                    *r = (C64::new(lv.re, 0.0), x);
                }
            }
        }
        i = j;
    }
}

/// `m` eigenpairs at a root `l` of multiplicity m: the right singular vectors of Q(l) of its
/// m smallest singular values, each polished (kept M-orthogonal to the ones before, which stays
/// inside one eigenspace). None unless every pair is exact and stayed at `l`.
fn null_space_modes(q: &BlochQep, l: C64, m: usize) -> Option<Vec<(C64, CVec6, f64)>> {
    if m == 0 || m > 6 {
        return None; // more near roots than the space has dimensions: not one eigenspace
    }
    let qm = qmat(q, l);
    let a = faer::Mat::<faer::c64>::from_fn(6, 6, |i, j| faer::c64::new(qm[i][j].re, qm[i][j].im));
    let svd = a.svd().ok()?;
    let v = svd.V();
    let mut found: Vec<CVec6> = Vec::with_capacity(m);
    let mut out = Vec::with_capacity(m);
    for c in (6 - m.min(6)..6).rev() {
        let x: CVec6 = std::array::from_fn(|i| C64::new(v[(i, c)].re, v[(i, c)].im));
        let p = polish_against(q, l, &x, &found, 6);
        let moved = cabs(p.lambda - l);
        if p.residual > 1e-13
            || (moved > STAYED * cabs(l) && !(l == C64::new(0.0, 0.0) && moved <= 1e-13))
        {
            return None;
        }
        found.push(p.x);
        out.push((p.lambda, p.x, p.residual));
    }
    Some(out)
}

/// `m` eigenpairs of a near-degenerate cluster of real roots about `l` by Rayleigh-Ritz,
/// where [`null_space_modes`] fails: its deflation keeps each vector M-orthogonal to those
/// found, but the eigenvectors of *distinct* near roots are not M-orthogonal, and it stalls
/// (SC at zeta 46.5, rK 18.6, rD 84.3, Q 5.58: three roots within 1.2e-9 of 2.36987e-3j,
/// two polished onto one). The m eigenvectors of the real symmetric Q(l) of smallest
/// |eigenvalue| span the cluster's vectors to first order; the QEP projected onto them
/// (M-orthonormal basis) is solved by its companion, and its m roots nearest `l` are lifted
/// back and polished one by one, undeflated. None unless the m pairs are exact, real,
/// pairwise independent and stayed near `l`.
fn projected_cluster_modes(q: &BlochQep, l: f64, m: usize) -> Option<Vec<(C64, CVec6, f64)>> {
    if m == 0 || m > 6 {
        return None; // more near roots than the space has dimensions: not one eigenspace
    }
    let qm = qmat(q, C64::new(l, 0.0));
    let (ev, v) = jacobi6(std::array::from_fn(|i| {
        std::array::from_fn(|j| qm[i][j].re)
    }));
    let mut idx: Vec<usize> = (0..6).collect();
    idx.sort_by(|&a, &b| ev[a].abs().total_cmp(&ev[b].abs()));
    let mut basis: Vec<[f64; 6]> = Vec::with_capacity(m);
    for &c in idx.iter().take(m) {
        let mut x: [f64; 6] = std::array::from_fn(|i| v[i][c]);
        for _ in 0..2 {
            for b in &basis {
                let p: f64 = (0..6).map(|i| b[i] * q.m[i] * x[i]).sum();
                for i in 0..6 {
                    x[i] -= p * b[i];
                }
            }
        }
        let norm = (0..6).map(|i| q.m[i] * x[i] * x[i]).sum::<f64>().sqrt();
        let independent = norm > 0.0; // false for NaN
        if !independent {
            return None;
        }
        basis.push(x.map(|v| v / norm));
    }
    let project = |a: &[[f64; 6]; 6]| -> Vec<Vec<f64>> {
        (0..m)
            .map(|r| {
                (0..m)
                    .map(|c| {
                        (0..6)
                            .map(|i| {
                                basis[r][i] * (0..6).map(|j| a[i][j] * basis[c][j]).sum::<f64>()
                            })
                            .sum()
                    })
                    .collect()
            })
            .collect()
    };
    let pairs = companion_eig(&vec![1.0; m], &project(&q.damping), &project(&q.stiffness)).ok()?;
    let mut order: Vec<usize> = (0..pairs.len()).collect();
    order.sort_by(|&a, &b| cabs(pairs[a].0 - l).total_cmp(&cabs(pairs[b].0 - l)));
    let mut out: Vec<(C64, CVec6, f64)> = Vec::with_capacity(m);
    for &p in order.iter().take(m) {
        let (lp, y) = &pairs[p];
        let x: CVec6 = std::array::from_fn(|i| (0..m).map(|r| y[r] * basis[r][i]).sum());
        let pol = polish(q, C64::new(lp.re, 0.0), &x, 12);
        let stayed = cabs(pol.lambda - l) <= STAYED * l.abs();
        let independent = out.iter().all(|o| overlap(q, &o.1, &pol.x) <= 0.5);
        if pol.residual > 1e-13 || pol.lambda.im != 0.0 || !stayed || !independent {
            return None;
        }
        out.push((pol.lambda, pol.x, pol.residual));
    }
    Some(out)
}

/// Companion roots below this fraction of the largest root are zero to its precision (its
/// absolute error is about eps times the largest root): free rotations at rK = 0 come out as
/// roots of 1e-14 at a largest root of 2.4e3. Small genuine roots of a stiff spectrum (slow
/// overdamped roots of 1e-5 beside fast ones of 1e6) stay above it.
const ZERO_ROOT: f64 = 100.0 * f64::EPSILON;

/// A companion pair whose imaginary part is below this fraction of the largest root may be a
/// real double root that rounding split, however small the pair is against that part: the
/// companion's absolute error is about eps times the largest root (FCC at zeta 100, rK 0.01,
/// rD 100, Q 5, khat 0.001: a real pair of rotation roots at lambda = -5e-7 came out as
/// -5e-7 +- 1.1e-12j beside roots of 6.4e4). Only a gate: both roots must then polish onto
/// the real axis to working precision.
const SPLIT_PAIR: f64 = 1e3 * f64::EPSILON;

/// How far (relative) a cluster's refined root may move from the cluster's mean.
const STAYED: f64 = 1e-6;

/// The exact zero roots of the QEP, from its structure: with M > 0 and K, D positive
/// semidefinite, w = 0 has algebraic multiplicity dim null K + dim (null K ∩ null D). A
/// vector of null K that D annihilates too starts a Jordan chain of two (a free mode: a
/// defective double root), the rest of null K a chain of one (a simple zero beside its
/// decay root). Returns M-orthonormal vectors of both kinds, (free, simple): null K from
/// Jacobi on M^-1/2 K M^-1/2, split by D restricted to it, with null meaning a form below
/// [`FREE_FORM`] of the scale, as in [`free_vector`].
fn structural_zeros(q: &BlochQep) -> (Vec<CVec6>, Vec<CVec6>) {
    let scale = free_scale(q);
    let null_form = FREE_FORM * scale;
    let sm: [f64; 6] = q.m.map(|v| 1.0 / v.sqrt());
    let a: [[f64; 6]; 6] =
        std::array::from_fn(|i| std::array::from_fn(|j| sm[i] * q.stiffness[i][j] * sm[j]));
    let (mu, v) = jacobi6(a);
    let null_k: Vec<[f64; 6]> = (0..6)
        .filter(|&j| mu[j] <= null_form)
        .map(|j| std::array::from_fn(|i| sm[i] * v[i][j]))
        .collect();
    let c = null_k.len();
    if c == 0 {
        return (Vec::new(), Vec::new());
    }
    // D on null K, padded with uncoupled huge entries (Jacobi never mixes them in)
    let mut b = [[0.0; 6]; 6];
    for (r, row) in b.iter_mut().enumerate().skip(c) {
        row[r] = 1e300 * (r + 1) as f64;
    }
    for x in 0..c {
        for y in 0..c {
            b[x][y] = (0..6)
                .map(|i| null_k[x][i] * (0..6).map(|t| q.damping[i][t] * null_k[y][t]).sum::<f64>())
                .sum();
        }
    }
    let (beta, w) = jacobi6(b);
    let (mut free, mut simple) = (Vec::new(), Vec::new());
    for j in 0..c {
        let z: CVec6 = real6(|i| (0..c).map(|x| null_k[x][i] * w[x][j]).sum());
        if beta[j] <= null_form {
            free.push(z);
        } else {
            simple.push(z);
        }
    }
    (free, simple)
}

/// The frequency scale of the null tests: sum_i (K_ii + D_ii) / m_i.
fn free_scale(q: &BlochQep) -> f64 {
    (0..6)
        .map(|i| (q.stiffness[i][i] + q.damping[i][i]) / q.m[i])
        .sum()
}

fn dense_path(q: &BlochQep, refine: bool) -> Result<Vec<RawMode>> {
    let d: Vec<Vec<f64>> = q.damping.iter().map(|r| r.to_vec()).collect();
    let k: Vec<Vec<f64>> = q.stiffness.iter().map(|r| r.to_vec()).collect();
    let mut pairs = companion_eig(&q.m, &d, &k)?;
    // a clearly complex root that refines onto the real axis must still be nearer to its
    // companion root than to any other: the second copy of a double complex root can converge
    // to another branch's real root (BCC [001], zeta 1: a TA pair onto a TO root 0.48 away).
    // Other moves are kept: at tiny k the companion's small roots are off by up to 1e-3
    // relative, and refinement must move them.
    let all: Vec<C64> = pairs.iter().map(|(l, _)| *l).collect();
    let rho = all.iter().map(|&l| cabs(l)).fold(0.0, f64::max);
    let stayed = |p: C64, l: C64| {
        let dist = cabs(p - l);
        !(l.im.abs() > 1e-3 * cabs(l) && p.im == 0.0)
            || all.iter().all(|&r| r == l || cabs(p - r) > dist)
    };
    // the structure's zeros, where the companion's smallest roots are that many tiny ones:
    // exactly 0 with exact vectors. The companion splits a free mode's double zero by
    // sqrt(eps) and mixes its vector with the simple zeros' (SC at R k = (0.6 pi, pi/2,
    // pi/2) in double precision, zeta 1, rK 0, rD 0.5, Q 0.582: a pair at +-4.2e-9 whose
    // vectors kept 0.6 % of their mass on the free rotation, so no test on them alone
    // could find it)
    let mut modes = Vec::new();
    let mut reals: Vec<(C64, CVec6)> = Vec::new();
    let tiny = 1e-6 * free_scale(q).sqrt();
    if refine && pairs.iter().any(|p| cabs(p.0) <= tiny) {
        let (free, simple) = structural_zeros(q);
        let z = 2 * free.len() + simple.len();
        let mut by_size: Vec<usize> = (0..pairs.len()).collect();
        by_size.sort_by(|&a, &b| cabs(pairs[a].0).total_cmp(&cabs(pairs[b].0)));
        if z > 0 && z < pairs.len() && cabs(pairs[by_size[z - 1]].0) <= tiny {
            let mut drop = vec![false; pairs.len()];
            for &i in &by_size[..z] {
                drop[i] = true;
            }
            pairs = pairs
                .into_iter()
                .zip(drop)
                .filter(|(_, d)| !d)
                .map(|(p, _)| p)
                .collect();
            for mut y in free {
                normalize(&mut y);
                modes.push(RawMode {
                    slow: (ZERO, y),
                    fast: (ZERO, y),
                    overdamped: false,
                    slow_residual: f64::NAN,
                });
            }
            for mut y in simple {
                normalize(&mut y);
                reals.push((ZERO, y));
            }
        }
    }
    // representatives: Im lambda > 0 (the conjugates follow exactly), and real roots
    for (l, x) in pairs {
        let mut x6: CVec6 = std::array::from_fn(|i| x[i]);
        normalize(&mut x6);
        let free = if refine && cabs(l) > ZERO_ROOT * rho {
            free_vector(q, l, &x6)
        } else {
            None
        };
        if let Some(y) = free {
            // a free mode's root (see free_vector): exactly 0, with the clean null vector
            if l.im >= 0.0 {
                reals.push((C64::new(0.0, 0.0), y));
                if l.im > 0.0 {
                    reals.push((C64::new(0.0, 0.0), conj6(&y)));
                }
            }
            continue;
        }
        if refine && cabs(l) <= ZERO_ROOT * rho {
            // a zero root (free rotations at rK = 0, free modes): the companion returns a
            // repeated 0 as roots of size eps rho, some of them complex; exactly 0, its
            // vectors rebuilt by refine_real_clusters where they are inexact
            if l.im >= 0.0 {
                reals.push((C64::new(0.0, 0.0), x6));
                if l.im > 0.0 {
                    reals.push((C64::new(0.0, 0.0), conj6(&x6)));
                }
            }
            continue;
        }
        if l.im < 0.0 {
            continue;
        }
        if refine && l.im > 0.0 && (l.im <= 1e-6 * cabs(l) || l.im <= SPLIT_PAIR * rho) {
            // a real double root (e.g. the TO pair of an overdamped [001] mode) that rounding
            // split into a complex pair: two real roots with the vectors x and conj(x); taken
            // for one underdamped pair, its second root would be sought as the other root of
            // one vector's functional and land on another branch's root
            let lr = C64::new(l.re, 0.0);
            let p1 = polish(q, lr, &x6, 12);
            let mut p2 = polish(q, lr, &conj6(&x6), 12);
            if cabs(p2.lambda - p1.lambda) <= 1e-8 * cabs(p1.lambda)
                && overlap(q, &p1.x, &p2.x) > 0.5
            {
                p2 = polish_against(q, lr, &conj6(&x6), &[p1.x], 12);
            }
            if p1.lambda.im == 0.0
                && p2.lambda.im == 0.0
                && p1.residual <= 1e-13
                && p2.residual <= 1e-13
                && stayed(p1.lambda, l)
                && stayed(p2.lambda, l)
            {
                reals.push((p1.lambda, p1.x));
                reals.push((p2.lambda, p2.x));
                continue;
            }
        }
        let was_complex = l.im > 0.0;
        let (l, x6) = if refine {
            let p = polish_modal(q, l, &x6, 12);
            if residual(q, p.lambda, &p.x) <= residual(q, l, &x6).max(1e-13) && stayed(p.lambda, l)
            {
                (p.lambda, p.x)
            } else {
                (l, x6)
            }
        } else {
            (l, x6)
        };
        if l.im > 0.0 || !refine {
            if l.im > 0.0 {
                modes.push(RawMode {
                    slow: (l, x6),
                    fast: (l.conj(), conj6(&x6)),
                    overdamped: false,
                    slow_residual: f64::NAN,
                });
            } else {
                reals.push((l, x6));
            }
        } else if was_complex {
            // a complex pair that refines onto the real axis: both roots of its functional
            let m = mode_from_root(q, l, x6, f64::NAN);
            reals.push(m.slow);
            reals.push(m.fast);
        } else {
            reals.push((l, x6));
        }
    }
    if refine && (modes.len() * 2 + reals.len() != 12 || !reals.len().is_multiple_of(2)) {
        // refinement merged or split roots: fall back to the unrefined linearisation
        return dense_path(q, false);
    }
    if modes.len() * 2 + reals.len() != 12 || !reals.len().is_multiple_of(2) {
        return Err(Error::Numerical(format!(
            "dense path at k = {:?}: {} complex pairs and {} real roots do not make 12 roots",
            q.k,
            modes.len(),
            reals.len()
        )));
    }
    let starts: Vec<CVec6> = modes.iter().map(|m| m.slow.1).collect();
    refine_clusters(q, &mut modes, &starts);
    reals.sort_by(|a, b| cabs(a.0).total_cmp(&cabs(b.0)));
    refine_real_clusters(q, &mut reals);
    // a free mode's two exact zeros share one vector (a defective double root): one mode
    let mut free = vec![false; reals.len()];
    for a in 0..reals.len() {
        if free[a] || reals[a].0 != ZERO {
            continue;
        }
        if let Some(b) = (a + 1..reals.len()).find(|&b| {
            !free[b] && reals[b].0 == ZERO && overlap(q, &reals[a].1, &reals[b].1) > 1.0 - 1e-4
        }) {
            free[a] = true;
            free[b] = true;
            modes.push(RawMode {
                slow: reals[a],
                fast: reals[a],
                overdamped: false,
                slow_residual: f64::NAN,
            });
        }
    }
    let reals: Vec<(C64, CVec6)> = reals
        .into_iter()
        .zip(free)
        .filter(|(_, f)| !f)
        .map(|(r, _)| r)
        .collect();
    // pair the real roots: slow half with fast half by eigenvector overlap
    let half = reals.len() / 2;
    let (slow, fast) = reals.split_at(half);
    let mut used = vec![false; half];
    for s in slow {
        let mut best = (0, -1.0);
        for (j, f) in fast.iter().enumerate() {
            if used[j] {
                continue;
            }
            let o = overlap(q, &s.1, &f.1);
            if o > best.1 {
                best = (j, o);
            }
        }
        used[best.0] = true;
        modes.push(RawMode {
            slow: *s,
            fast: fast[best.0],
            overdamped: true,
            slow_residual: f64::NAN,
        });
    }
    Ok(modes)
}

/// |x^H M y|^2 / (x^H M x y^H M y)
pub(crate) fn overlap(q: &BlochQep, x: &CVec6, y: &CVec6) -> f64 {
    let mut s = ZERO;
    for i in 0..6 {
        s += x[i].conj() * y[i] * q.m[i];
    }
    let (a, b) = (q.mass_form(x), q.mass_form(y));
    if a == 0.0 || b == 0.0 {
        0.0
    } else {
        s.norm_sqr() / (a * b)
    }
}

/// Completeness and accuracy checks of a candidate set of six modes.
/// Residual (backward error) a root may have and still pass [`verify`]: the general path is
/// held to 1e-13, the accuracy the solver promises (its iteration can stall short of it: SC,
/// zeta 3.08, rK 3, rD 0 at one oblique k left a TA root at 1.7e-12, 3e-11 off in Im w, and
/// the dense fallback gets 1.7e-16 there); the dense path's result is flagged only at 1e-11.
const GENERAL_RESIDUAL: f64 = 1e-13;
const DENSE_RESIDUAL: f64 = 1e-11;

fn verify(q: &BlochQep, modes: &[RawMode]) -> bool {
    verify_to(q, modes, DENSE_RESIDUAL)
}

fn verify_to(q: &BlochQep, modes: &[RawMode], res_tol: f64) -> bool {
    let why = verify_why(q, modes, res_tol);
    if let Some(w) = &why {
        if std::env::var_os("GRAINWAVE_DEBUG").is_some() {
            eprintln!("verify failed at k = {:?}: {w}", q.k);
        }
    }
    why.is_none()
}

fn verify_why(q: &BlochQep, modes: &[RawMode], res_tol: f64) -> Option<String> {
    if modes.len() != 6 {
        return Some(format!("{} modes", modes.len()));
    }
    let mut s1 = ZERO;
    let mut s2 = ZERO;
    let (mut a1, mut a2) = (0.0, 0.0);
    for m in modes {
        for (idx, (l, x)) in [m.slow, m.fast].into_iter().enumerate() {
            // the conjugate partner of an underdamped root has the same residual
            let res = || {
                if idx == 0 {
                    m.slow_residual(q)
                } else {
                    residual(q, l, &x)
                }
            };
            let check = idx == 0 || m.overdamped;
            if !(l.re.is_finite() && l.im.is_finite()) || (check && res() > res_tol) {
                return Some(format!("root {l} has residual {:e}", res()));
            }
            s1 += l;
            s2 += l * l;
            a1 += cabs(l);
            a2 += l.norm_sqr();
        }
    }
    let t1: f64 = -(0..6).map(|i| q.damping[i][i] / q.m[i]).sum::<f64>();
    let mut t2 = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            t2 += q.damping[i][j] * q.damping[j][i] / (q.m[i] * q.m[j]);
        }
        t2 -= 2.0 * q.stiffness[i][i] / q.m[i];
    }
    let tol = 1e-10;
    let scale1 = a1 + t1.abs() + f64::MIN_POSITIVE;
    let scale2 = a2 + t2.abs() + f64::MIN_POSITIVE;
    if cabs(s1 - t1) > tol * scale1 || cabs(s2 - t2) > tol * scale2 {
        return Some(format!("Newton sums {s1} vs {t1}, {s2} vs {t2}"));
    }
    // coincident roots must have independent vectors: the slow roots, and the fast roots of
    // overdamped modes too (SC, zeta 289, rD 152: one mode's fast root polished onto another
    // mode's slow root of 9.9e-4, and the Newton sums, dominated by roots of 1.3e7, missed the
    // lost root of 1.2e-3)
    // (a mode's own two roots may coalesce with one vector: critical damping)
    let mut roots: [(usize, C64, &CVec6); 12] = [(0, ZERO, &modes[0].slow.1); 12];
    let mut n = 0;
    for (i, m) in modes.iter().enumerate() {
        roots[n] = (i, m.slow.0, &m.slow.1);
        n += 1;
        if m.overdamped {
            roots[n] = (i, m.fast.0, &m.fast.1);
            n += 1;
        }
    }
    for a in 0..n {
        for b in a + 1..n {
            let ((ma, li, xi), (mb, lj, xj)) = (roots[a], roots[b]);
            if ma != mb
                && cabs(li - lj) <= 1e-6 * cabs(li).max(cabs(lj))
                && overlap(q, xi, xj) > 1.0 - 1e-4
            {
                return Some(format!("roots {li} and {lj} share one eigenvector"));
            }
        }
    }
    None
}

/// The Bloch solver of one model.
#[derive(Debug, Clone)]
pub struct BlochSolver {
    pub model: Model,
    pub path: PathChoice,
}

impl BlochSolver {
    pub fn new(model: Model) -> Result<Self> {
        if model.lattice.basis().len() != 1 {
            return Err(Error::Unsupported(
                "Bloch matrices for cells with several spheres (6P x 6P) are not built yet".into(),
            ));
        }
        Ok(Self {
            model,
            path: PathChoice::Auto,
        })
    }

    /// The real-form QEP at R k.
    pub fn qep(&self, rk: [f64; 3]) -> BlochQep {
        BlochQep::new(&self.model, rk)
    }

    /// Raw modes (real form) and the path that produced them; `near` and `before` are the
    /// seeds of the one or two points solved just before on a sweep (none for a lone point).
    pub(crate) fn raw_modes(
        &self,
        q: &BlochQep,
        near: Option<&Seed>,
        before: Option<&Seed>,
    ) -> Result<(Vec<RawMode>, SolvePath, bool)> {
        match self.path {
            PathChoice::CompanionOnly => Ok((dense_path(q, false)?, SolvePath::Dense, true)),
            PathChoice::Dense => {
                let m = dense_path(q, true)?;
                let ok = verify(q, &m);
                Ok((m, SolvePath::Dense, ok))
            }
            PathChoice::Auto => {
                if let Some(c) = q.law.proportional_factor() {
                    return Ok((proportional_path(q, c), SolvePath::Proportional, true));
                }
                if let Some(m) = near.and_then(|n| continued_path(q, n, before)) {
                    return Ok((m, SolvePath::Continued, true));
                }
                if let Some(m) = general_path(q).filter(|m| verify_to(q, m, GENERAL_RESIDUAL)) {
                    return Ok((m, SolvePath::General, true));
                }
                let m = dense_path(q, true)?;
                let ok = verify(q, &m);
                Ok((m, SolvePath::Dense, ok))
            }
        }
    }

    /// All modes at wave vector R k. `direction` (unit or not) names the propagation
    /// direction used for longitudinal/transverse labels when k = 0; otherwise k's own.
    pub fn solve(&self, rk: [f64; 3], direction: Option<[f64; 3]>) -> Result<BlochPoint> {
        Ok(self.solve_seeded(rk, direction, None, None)?.0)
    }

    /// [`Self::solve`] on a sweep: started from the seeds of the one or two points solved just
    /// before (`near` the nearer), and returning this point's seed for the next one (None where
    /// its checks failed: the next point then starts afresh).
    pub(crate) fn solve_seeded(
        &self,
        rk: [f64; 3],
        direction: Option<[f64; 3]>,
        near: Option<&Seed>,
        before: Option<&Seed>,
    ) -> Result<(BlochPoint, Option<Seed>)> {
        for (i, v) in rk.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::invalid(
                    "k",
                    format!("{rk:?}"),
                    format!("component {i} is not finite"),
                ));
            }
        }
        let q = self.qep(rk);
        let (raw, path, verified) = self.raw_modes(&q, near, before)?;
        let dir = label_direction(rk, direction);
        let labels = classify(&q, &raw, dir);
        let mut modes: Vec<Mode> = Vec::with_capacity(6);
        for (r, branch) in raw.iter().zip(labels) {
            let root = make_root(r.slow, r.slow_residual(&q));
            let partner = if r.overdamped {
                make_root(r.fast, residual(&q, r.fast.0, &r.fast.1))
            } else {
                // exact conjugate partner: same backward error
                Root {
                    omega: omega_from_lambda(r.fast.0),
                    vector: partner_vector(&root.vector),
                    backward_error: root.backward_error,
                }
            };
            modes.push(Mode {
                branch,
                root,
                partner,
                overdamped: r.overdamped,
            });
        }
        sort_modes(&mut modes);
        let seed = (verified && raw.len() == 6).then_some(Seed { k: rk, modes: raw });
        Ok((
            BlochPoint {
                k: rk,
                modes,
                path,
                verified,
            },
            seed,
        ))
    }
}

/// Output order: LA, TA, LO, TO, then by Re w. Modes are large (two roots with vectors), so
/// an order that already holds (most points of a followed sweep) moves none of them.
pub(crate) fn sort_modes(modes: &mut [Mode]) {
    let before = |x: &Mode, y: &Mode| {
        x.branch
            .order()
            .cmp(&y.branch.order())
            .then(x.root.omega.re.total_cmp(&y.root.omega.re))
    };
    if !modes.is_sorted_by(|x, y| before(x, y).is_le()) {
        modes.sort_by(before);
    }
}

/// Direction for longitudinal/transverse labels: k itself, else the hint, else z.
pub(crate) fn label_direction(rk: [f64; 3], hint: Option<[f64; 3]>) -> [f64; 3] {
    let nk = crate::model::lattice::norm3(rk);
    let v = if nk > 0.0 {
        rk
    } else {
        hint.unwrap_or([0.0, 0.0, 1.0])
    };
    let n = crate::model::lattice::norm3(v);
    if n > 0.0 {
        [v[0] / n, v[1] / n, v[2] / n]
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// U = T x = [x_u; j x_theta], normalised.
fn original_vector(x: &CVec6) -> CVec6 {
    let j = C64::new(0.0, 1.0);
    let mut u: CVec6 = std::array::from_fn(|i| if i < 3 { x[i] } else { j * x[i] });
    normalize(&mut u);
    u
}

/// The normalised original vector of the conjugate partner (real form conj(x)) from the
/// normalised original vector U = T x of the root: T conj(x) = S conj(U) with S = diag(I, -I),
/// and the sign keeps the largest entry (the same index: moduli are unchanged) real positive.
fn partner_vector(u: &CVec6) -> CVec6 {
    let mut imax = 0;
    let mut best = -1.0;
    for (i, v) in u.iter().enumerate() {
        if v.norm_sqr() > best {
            best = v.norm_sqr();
            imax = i;
        }
    }
    let flip = if imax < 3 { 1.0 } else { -1.0 };
    std::array::from_fn(|i| u[i].conj() * if i < 3 { flip } else { -flip })
}

/// The reported root with its backward error on the original Hermitian matrices of eq. 4-5.
///
/// The real form is the congruence T^H Kbar T with T = diag(I, jI) unitary and diagonal, and
/// U = T x: hence ||Q_herm(w) U|| = ||Q_real(lambda) x|| and the Frobenius norms agree (the
/// two forms are evaluated from the same pair terms and agree to rounding, tested). The residual is therefore evaluated on the real form, where the norms are cached.
/// `res` is [`residual`] of (l, x).
fn make_root((l, x): (C64, CVec6), res: f64) -> Root {
    Root {
        omega: omega_from_lambda(l),
        vector: original_vector(&x),
        backward_error: res,
    }
}

/// Backward error of (w, U) for -w^2 M + j w Dbar + Kbar (eq. 4-7), Frobenius norms.
pub fn hermitian_backward_error(
    m: &[f64; 6],
    kbar: &CMat6,
    dbar: &CMat6,
    w: C64,
    u: &CVec6,
) -> f64 {
    let l = C64::new(-w.im, w.re); // j w
    let mut nr = 0.0;
    for i in 0..6 {
        let mut r = l * l * m[i] * u[i];
        for j in 0..6 {
            r += (l * dbar[i][j] + kbar[i][j]) * u[j];
        }
        nr += r.norm_sqr();
    }
    let fro = |a: &CMat6| a.iter().flatten().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
    let nm = m.iter().map(|v| v * v).sum::<f64>().sqrt();
    let nu: f64 = u.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
    let den = (l.norm_sqr() * nm + cabs(l) * fro(dbar) + fro(kbar)) * nu;
    if den == 0.0 {
        0.0
    } else {
        nr.sqrt() / den
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bloch::matrices::hermitian_matrices;
    use crate::model::{ContactLaw, Lattice};

    /// SC along [111] at rK = 0: the three rotations are free (zero roots) and decay at one
    /// rate, an exactly triple decay root. Each fast root is polished from its own mode's slow
    /// vector, and two of them came out with one vector; the point must keep three independent
    /// vectors for the triple (and the session's stricter check, which fails a point whose
    /// fast roots share a vector, must pass: the general path solves it).
    #[test]
    fn triple_decay_root_keeps_independent_vectors() {
        let model = Model::new(
            Lattice::sc(),
            ContactLaw::nondimensional(1e-8, 0.0, 0.1).unwrap(),
            0.4,
        )
        .unwrap();
        let solver = BlochSolver::new(model).unwrap();
        for s in [
            0.005564652355758465,
            0.02582882823742553,
            0.05564652355758466,
        ] {
            let p = solver.solve([s, s, s], None).unwrap();
            assert!(p.verified && p.path == SolvePath::General, "{:?}", p.path);
            let fast: Vec<&Root> = p
                .modes
                .iter()
                .filter(|m| m.overdamped)
                .map(|m| &m.partner)
                .collect();
            assert_eq!(fast.len(), 3);
            for (i, a) in fast.iter().enumerate() {
                // the free rotations decay at one rate
                assert!((a.omega.im - fast[0].omega.im).abs() <= 1e-14 * a.omega.im);
                for b in &fast[i + 1..] {
                    let c: C64 = (0..6).map(|r| a.vector[r].conj() * b.vector[r]).sum();
                    assert!(
                        c.norm() < 0.5,
                        "two decay roots share a vector: {}",
                        c.norm()
                    );
                }
            }
        }
    }

    /// The partner vector built from the reported root's vector is the normalised original
    /// vector of the conjugate real-form root.
    #[test]
    fn partner_vector_is_the_normalised_conjugate_partner() {
        let x: CVec6 = [
            C64::new(0.1, 0.2),
            C64::new(-0.3, 0.05),
            C64::new(0.02, -0.01),
            C64::new(0.4, -0.7),
            C64::new(0.0, 0.3),
            C64::new(-0.2, 0.1),
        ];
        for x in [x, x.map(|v| v * C64::new(0.0, 3.0)), {
            let mut y = x;
            y[3] = C64::new(0.01, 0.0);
            y
        }] {
            let u = original_vector(&x);
            let want = original_vector(&conj6(&x));
            let got = partner_vector(&u);
            for i in 0..6 {
                assert!((got[i] - want[i]).norm() < 1e-15, "{got:?} vs {want:?}");
            }
        }
    }

    /// A cluster of more near-equal real roots than the space has dimensions (a random scan
    /// at zeta and rD up to 1e3 grouped seven) is declined, not indexed out of bounds; a
    /// genuine exact cluster is still rebuilt.
    #[test]
    fn cluster_rebuilds_decline_more_roots_than_dimensions() {
        let model = Model::new(
            Lattice::fcc(),
            ContactLaw::nondimensional(0.05, 1.0, 1.0).unwrap(),
            0.4,
        )
        .unwrap();
        let q = BlochQep::new(&model, [0.0, 0.0, 0.4]);
        for m in [0, 7, 12] {
            assert!(null_space_modes(&q, C64::new(-0.01, 0.0), m).is_none());
            assert!(projected_cluster_modes(&q, -0.01, m).is_none());
        }
        // the TA pair along [001] (proportional damping: its roots from the scalar quadratic)
        let modes = proportional_path(&q, q.law.proportional_factor().unwrap());
        let ta = modes
            .iter()
            .map(|m| m.slow.0)
            .find(|&l| {
                modes
                    .iter()
                    .filter(|n| cabs(n.slow.0 - l) <= 1e-12 * cabs(l))
                    .count()
                    == 2
            })
            .unwrap();
        let pair = null_space_modes(&q, ta, 2).unwrap();
        assert_eq!(pair.len(), 2);
        assert!(overlap(&q, &pair[0].1, &pair[1].1) < 1e-20);
        assert!(pair
            .iter()
            .all(|p| p.2 <= 1e-13 && cabs(p.0 - ta) <= 1e-12 * cabs(ta)));
    }

    /// The reported backward error (real form, cached norms) is the backward error on the
    /// original Hermitian Kbar, Dbar of eq. 4-5: checked on perturbed pairs, where it is far
    /// above rounding and the two evaluations must agree to rounding.
    #[test]
    fn real_form_backward_error_is_the_hermitian_one() {
        let model = Model::new(
            Lattice::bcc(),
            ContactLaw::nondimensional(0.07, 0.6, 0.3).unwrap(),
            0.4,
        )
        .unwrap();
        for k in [[0.3, -0.2, 0.9], [1e-4, 2e-4, -3e-4], [1.2, 0.4, 0.0]] {
            let q = BlochQep::new(&model, k);
            let (kbar, dbar) = hermitian_matrices(&model, k);
            for (i, m) in general_path(&q)
                .expect("general path converges")
                .iter()
                .enumerate()
            {
                let (l, mut x) = m.slow;
                let l = l * (1.0 + 1e-7 * (i + 1) as f64);
                x[i % 6] += C64::new(1e-6, -2e-6);
                let root = make_root((l, x), residual(&q, l, &x));
                let direct = hermitian_backward_error(&q.m, &kbar, &dbar, root.omega, &root.vector);
                assert!(direct > 1e-12);
                // the residual is a cancelling sum of O(1) terms: agreement to rounding
                // (a few eps), i.e. ~1e-10 relative at this size
                let diff = (root.backward_error - direct).abs();
                assert!(diff < 1e-15, "k {k:?}: {} vs {direct}", root.backward_error);
            }
        }
    }
}
