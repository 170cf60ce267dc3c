//! The 6x6 Bloch matrices Kbar(k), Dbar(k) of eq. 4-5, in two forms.
//!
//! **Pair form.** Each contact n has a partner -n with the same S, D, the opposite N^x and
//! xi(-n) = conj xi(n). Summing the two terms of eq. 4-5 with phi = 2R k.n, s = sin(phi/2),
//! c = cos(phi/2) gives, per pair (using S N^x = N^x S = kt N^x and N^x S N^x = kt (nn - I)):
//!
//! ```text
//!   Kbar_pair = [ 4 s^2 S            2j sin(phi) kt N^x ]
//!               [ 2j sin(phi) kt N^x  4 c^2 kt (I - nn)  ]
//! ```
//!
//! which is Hermitian by construction and has no 1 - cos(phi) cancellation at small k.
//!
//! **Real form.** With T = diag(I, jI) (U = T x), T^H Kbar T = 4 sum_pairs G^T S G, where
//! G = [s I, -c N^x] is real: the QEP becomes real symmetric with positive semidefinite
//! stiffness and damping (Kbar = Dbar = 0 directions are the free modes). Roots then come in
//! exact conjugate pairs lambda, conj(lambda), i.e. w and -conj(w).
//!
//! Quadratic forms x^H K x are evaluated from the factor, sum |G x|^2_S, so they keep full
//! relative accuracy for the tiny stiffnesses of long waves and near-free modes.

use crate::model::lattice::dot3;
use crate::model::{ContactLaw, Model};
use num_complex::Complex64 as C64;

/// A real 6x6 matrix, row-major.
pub type Mat6 = [[f64; 6]; 6];
/// A complex 6x6 matrix, row-major.
pub type CMat6 = [[C64; 6]; 6];

/// One +n/-n contact pair at a wave vector: the data of its real factor G = [s I, -c N^x].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairTerm {
    pub n: [f64; 3],
    /// sin(phi/2), phi = 2 R k.n
    pub s: f64,
    /// cos(phi/2)
    pub c: f64,
}

/// The real symmetric Bloch QEP lambda^2 M + lambda D + K (lambda = j w) at one wave vector.
#[derive(Debug, Clone, PartialEq)]
pub struct BlochQep {
    /// Wave vector R k.
    pub k: [f64; 3],
    /// Diagonal of M: [1, 1, 1, Q, Q, Q] (eq. 3-7, m = 1).
    pub m: [f64; 6],
    pub stiffness: Mat6,
    pub damping: Mat6,
    pub pairs: Vec<PairTerm>,
    pub law: ContactLaw,
    /// Frobenius norms ||M||, ||D||, ||K|| (for backward errors).
    pub norms: [f64; 3],
}

/// The matrix N^x with N^x v = n x v (eq. 3-9).
#[inline]
pub fn cross_matrix(n: [f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]]
}

/// Adds 4 G^T (a nn + b (I - nn)) G for G = [s I, -c N^x] (the real form of one pair) to K
/// with (a, b) = (kn, kt) and to D with (dn, dt), upper triangle only (see [`mirror_upper`]):
///
/// ```text
///   [ s^2 S          -s c b N^x    ]      S = a nn + b (I - nn)
///   [ s c b N^x       c^2 b (I - nn) ]    (N^x)^T = -N^x, so the lower-left block is the
/// ```                                      transpose of the upper-right one
fn add_pair_real(k: &mut Mat6, d: &mut Mat6, p: &PairTerm, law: &ContactLaw) {
    let n = p.n;
    let nx = cross_matrix(n);
    let (ss, sc, cc) = (4.0 * p.s * p.s, 4.0 * p.s * p.c, 4.0 * p.c * p.c);
    for (out, a, b) in [(k, law.kn, law.kt), (d, law.dn, law.dt)] {
        let (sa, sb, scb, ccb) = (ss * a, ss * b, sc * b, cc * b);
        for i in 0..3 {
            for j in i..3 {
                let nn = n[i] * n[j];
                let t = if i == j { 1.0 - nn } else { -nn };
                out[i][j] += sa * nn + sb * t;
                out[i + 3][j + 3] += ccb * t;
            }
            for j in 0..3 {
                out[i][j + 3] -= scb * nx[i][j];
            }
        }
    }
}

/// Fills the lower triangle of a symmetric matrix from its upper triangle.
fn mirror_upper(a: &mut Mat6) {
    for i in 0..6 {
        for j in 0..i {
            a[i][j] = a[j][i];
        }
    }
}

impl BlochQep {
    /// Builds the real-form matrices at wave vector `rk` (R k) for a one-sphere lattice.
    pub fn new(model: &Model, rk: [f64; 3]) -> Self {
        let law = model.law;
        let pairs: Vec<PairTerm> = model
            .lattice
            .pair_normal_slice()
            .iter()
            .map(|&n| {
                // phi/2 = R k . n  (phi = 2 R k . n, eq. 4-2)
                let half = dot3(rk, n);
                let (s, c) = half.sin_cos();
                PairTerm { n, s, c }
            })
            .collect();
        let mut stiffness = [[0.0; 6]; 6];
        let mut damping = [[0.0; 6]; 6];
        for p in &pairs {
            add_pair_real(&mut stiffness, &mut damping, p, &law);
        }
        mirror_upper(&mut stiffness);
        mirror_upper(&mut damping);
        let fro = |a: &Mat6| a.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
        let m = model.mass_diagonal();
        let norms = [
            m.iter().map(|v| v * v).sum::<f64>().sqrt(),
            fro(&damping),
            fro(&stiffness),
        ];
        Self {
            k: rk,
            m,
            stiffness,
            damping,
            pairs,
            law,
            norms,
        }
    }

    /// (x^H D x, x^H K x) in one pass over the pairs (they share G x).
    pub fn damping_stiffness_forms(&self, x: &[C64; 6]) -> (f64, f64) {
        let law = self.law;
        let (mut sd, mut sk) = (0.0, 0.0);
        for p in &self.pairs {
            let (gn, tang) = Self::pair_parts(p, x);
            sd += law.dn * gn + law.dt * tang;
            sk += law.kn * gn + law.kt * tang;
        }
        (4.0 * sd, 4.0 * sk)
    }

    /// |n . G x|^2 and |G x - n (n . G x)|^2 for one pair.
    ///
    /// n . G x = s n . u exactly (the rotation's part, c n . (n x theta), is zero), so taken
    /// without the rotation: evaluated, that part is rounding noise of eps |theta|, which gave
    /// a rotation with no tangential stiffness (rK = 0) a stiffness form of kn eps^2 instead
    /// of 0. Its decay root of 5e-11 moved by that over the damping form, 1e-12 relative
    /// (BCC, zeta 4e-9, rD 2.8e-3), and its zero root became 5e-23.
    #[inline]
    fn pair_parts(p: &PairTerm, x: &[C64; 6]) -> (f64, f64) {
        let n = p.n;
        let t = [x[3], x[4], x[5]];
        let nxt = [
            t[2] * n[1] - t[1] * n[2],
            t[0] * n[2] - t[2] * n[0],
            t[1] * n[0] - t[0] * n[1],
        ];
        let g = [
            x[0] * p.s - nxt[0] * p.c,
            x[1] * p.s - nxt[1] * p.c,
            x[2] * p.s - nxt[2] * p.c,
        ];
        let gn = (x[0] * n[0] + x[1] * n[1] + x[2] * n[2]) * p.s;
        let mut tang = 0.0;
        for i in 0..3 {
            tang += (g[i] - gn * n[i]).norm_sqr();
        }
        (gn.norm_sqr(), tang)
    }

    /// x^H K x from the factor (>= 0, full relative accuracy).
    pub fn stiffness_form(&self, x: &[C64; 6]) -> f64 {
        self.form(x, self.law.kn, self.law.kt)
    }

    /// x^H D x from the factor.
    pub fn damping_form(&self, x: &[C64; 6]) -> f64 {
        self.form(x, self.law.dn, self.law.dt)
    }

    /// x^H M x.
    pub fn mass_form(&self, x: &[C64; 6]) -> f64 {
        (0..6).map(|i| self.m[i] * x[i].norm_sqr()).sum()
    }

    /// 4 sum_pairs [a |n . g|^2 + b |g - n (n . g)|^2] with g = G x = s x_u - c n x x_theta.
    fn form(&self, x: &[C64; 6], a: f64, b: f64) -> f64 {
        if a == 0.0 && b == 0.0 {
            return 0.0;
        }
        let mut sum = 0.0;
        for p in &self.pairs {
            let (gn, tang) = Self::pair_parts(p, x);
            sum += a * gn + b * tang;
        }
        4.0 * sum
    }

    /// Whether every pair has exactly s = 0 (k = 0 or an equivalent lattice vector): the
    /// translations are then exactly free.
    pub fn is_gamma(&self) -> bool {
        self.pairs.iter().all(|p| p.s == 0.0)
    }
}

/// The original Hermitian Kbar, Dbar of eq. 4-5 (pair form, complex), for backward errors and
/// cross-checks. Returns (Kbar, Dbar).
pub fn hermitian_matrices(model: &Model, rk: [f64; 3]) -> (CMat6, CMat6) {
    let law = model.law;
    let zero = C64::new(0.0, 0.0);
    let mut kbar = [[zero; 6]; 6];
    let mut dbar = [[zero; 6]; 6];
    for &n in model.lattice.pair_normal_slice() {
        let half = dot3(rk, n);
        let (s, c) = half.sin_cos();
        let sin_phi = 2.0 * s * c;
        let nx = cross_matrix(n);
        for (out, a, b) in [(&mut kbar, law.kn, law.kt), (&mut dbar, law.dn, law.dt)] {
            for i in 0..3 {
                for j in 0..3 {
                    let nn = n[i] * n[j];
                    let id = if i == j { 1.0 } else { 0.0 };
                    out[i][j] += C64::new(4.0 * s * s * (a * nn + b * (id - nn)), 0.0);
                    out[i][j + 3] += C64::new(0.0, 2.0 * sin_phi * b * nx[i][j]);
                    out[i + 3][j] += C64::new(0.0, 2.0 * sin_phi * b * nx[i][j]);
                    out[i + 3][j + 3] += C64::new(4.0 * c * c * b * (id - nn), 0.0);
                }
            }
        }
    }
    (kbar, dbar)
}

/// Eq. 4-5 evaluated literally, term by term over all Z contacts with xi = exp(-j 2R k.n):
/// an independent check of [`hermitian_matrices`] (it cancels badly at small k; tests only).
pub fn literal_matrices(model: &Model, rk: [f64; 3]) -> (CMat6, CMat6) {
    let law = model.law;
    let zero = C64::new(0.0, 0.0);
    let mut kbar = [[zero; 6]; 6];
    let mut dbar = [[zero; 6]; 6];
    for &n in model.lattice.normals() {
        let xi = C64::from_polar(1.0, -2.0 * dot3(rk, n));
        let nx = cross_matrix(n);
        let one = C64::new(1.0, 0.0);
        for (out, a, b) in [(&mut kbar, law.kn, law.kt), (&mut dbar, law.dn, law.dt)] {
            // S = (a - b) nn + b I
            let s = |i: usize, j: usize| (a - b) * n[i] * n[j] + if i == j { b } else { 0.0 };
            // left = [I; N^x] (6x3), right = [(1 - xi) I, -(1 + xi) N^x] (3x6)
            let left = |r: usize, i: usize| -> f64 {
                if r < 3 {
                    if r == i {
                        1.0
                    } else {
                        0.0
                    }
                } else {
                    nx[r - 3][i]
                }
            };
            let right = |i: usize, col: usize| -> C64 {
                if col < 3 {
                    if i == col {
                        one - xi
                    } else {
                        zero
                    }
                } else {
                    -(one + xi) * nx[i][col - 3]
                }
            };
            for r in 0..6 {
                for col in 0..6 {
                    let mut acc = zero;
                    for i in 0..3 {
                        for j in 0..3 {
                            acc += right(j, col) * (left(r, i) * s(i, j));
                        }
                    }
                    out[r][col] += acc;
                }
            }
        }
    }
    (kbar, dbar)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Lattice;

    fn model(l: Lattice) -> Model {
        Model::new(l, ContactLaw::nondimensional(0.05, 0.7, 0.4).unwrap(), 0.4).unwrap()
    }

    #[test]
    fn pair_form_equals_literal_eq_4_5() {
        for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
            let m = model(l);
            let k = [0.31, -0.77, 1.13];
            let (k1, d1) = hermitian_matrices(&m, k);
            let (k2, d2) = literal_matrices(&m, k);
            for i in 0..6 {
                for j in 0..6 {
                    assert!((k1[i][j] - k2[i][j]).norm() < 1e-14, "K {i}{j}");
                    assert!((d1[i][j] - d2[i][j]).norm() < 1e-14, "D {i}{j}");
                    // Hermitian, exactly
                    assert_eq!(k1[i][j], k1[j][i].conj());
                    assert_eq!(d1[i][j], d1[j][i].conj());
                }
            }
        }
    }

    #[test]
    fn real_form_is_t_congruence_of_hermitian_form() {
        let m = model(Lattice::fcc());
        let k = [0.4, 0.9, -0.2];
        let q = BlochQep::new(&m, k);
        let (kbar, dbar) = hermitian_matrices(&m, k);
        let t = |i: usize| {
            if i < 3 {
                C64::new(1.0, 0.0)
            } else {
                C64::new(0.0, 1.0)
            }
        };
        for i in 0..6 {
            for j in 0..6 {
                let kk = t(i).conj() * kbar[i][j] * t(j);
                let dd = t(i).conj() * dbar[i][j] * t(j);
                assert!((kk - C64::new(q.stiffness[i][j], 0.0)).norm() < 1e-15);
                assert!((dd - C64::new(q.damping[i][j], 0.0)).norm() < 1e-15);
                assert_eq!(q.stiffness[i][j], q.stiffness[j][i]);
            }
        }
    }

    #[test]
    fn factor_form_equals_matrix_form() {
        let m = model(Lattice::bcc());
        let q = BlochQep::new(&m, [0.3, 0.2, 1.7]);
        let x = [
            C64::new(0.3, -0.1),
            C64::new(-0.2, 0.5),
            C64::new(0.9, 0.0),
            C64::new(0.1, 0.1),
            C64::new(-0.4, 0.2),
            C64::new(0.05, -0.7),
        ];
        let direct = |a: &Mat6| -> f64 {
            let mut s = C64::new(0.0, 0.0);
            for i in 0..6 {
                for j in 0..6 {
                    s += x[i].conj() * a[i][j] * x[j];
                }
            }
            s.re
        };
        assert!((q.stiffness_form(&x) - direct(&q.stiffness)).abs() < 1e-14);
        assert!((q.damping_form(&x) - direct(&q.damping)).abs() < 1e-14);
    }

    /// Without tangential stiffness (rK = 0) a rotation stores no energy: its stiffness form
    /// is exactly 0, as in the matrix (whose rotation block is kt c^2 (I - n n^T)), and its
    /// damping form is the matrix one to rounding. Evaluated through n . (n x theta), the
    /// form was kn eps^2, which moved the rotations' decay roots by 1e-12 relative.
    #[test]
    fn rotation_without_tangential_stiffness_has_zero_stiffness_form() {
        let law = ContactLaw::nondimensional(4.07e-9, 0.0, 2.8e-3).unwrap();
        for lattice in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
            let m = Model::new(lattice, law, 4.71).unwrap();
            let q = BlochQep::new(&m, [0.00755, 0.0276, 0.0190]);
            let x = [
                C64::new(0.0, 0.0),
                C64::new(0.0, 0.0),
                C64::new(0.0, 0.0),
                C64::new(-0.0975603221996584, 0.0),
                C64::new(0.7198642052302068, 0.1),
                C64::new(-0.6872244972063944, -0.3),
            ];
            assert_eq!(q.stiffness_form(&x), 0.0);
            let mut direct = 0.0;
            for i in 3..6 {
                for j in 3..6 {
                    direct += (x[i].conj() * q.damping[i][j] * x[j]).re;
                }
            }
            let form = q.damping_form(&x);
            assert!(
                (form - direct).abs() <= 4.0 * f64::EPSILON * direct,
                "{form} vs {direct}"
            );
        }
    }
}
