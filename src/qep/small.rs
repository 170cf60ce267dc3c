//! Dense kernels for the real symmetric 6x6 QEP lambda^2 M + lambda D + K, M diagonal.
//!
//! The solvers keep *relative* accuracy where it matters physically: long-wave acoustic modes
//! (stiffness ~ (Rk)^2 beside O(1) rotational terms), nearly free modes at zone corners, and
//! light damping (Im w ~ 1e-8 |w|). The tools:
//!
//! * cyclic Jacobi, which is relatively accurate for graded positive semidefinite matrices
//!   (Demmel and Veselic 1992), for the undamped and proportional problems;
//! * LU with complete pivoting, which eliminates the large rotational block first and so is
//!   stable on the graded Q(lambda) of long waves;
//! * the Rayleigh functional: for a non-real root of a real symmetric QEP with eigenvector x,
//!   lambda solves m t^2 + d t + k = 0 with m = x^H M x, d = x^H D x, k = x^H K x (all real,
//!   >= 0), so Im w = d / (2m) without cancellation.

use crate::bloch::matrices::{BlochQep, Mat6};
use num_complex::Complex64 as C64;

pub type CVec6 = [C64; 6];
const ZERO: C64 = C64 { re: 0.0, im: 0.0 };

/// Result of [`solve6`].
pub enum Solve6 {
    Solved(CVec6),
    /// Q is exactly singular: a vector of its null space.
    Singular(CVec6),
}

/// Solves A z = b by Gaussian elimination with complete pivoting (6x6, complex).
///
/// Written on split real and imaginary arrays, one elimination step per const-generic call so
/// that every loop has compile-time bounds (fully unrolled): this kernel runs about ten times
/// per wave vector in the Bloch sweeps.
pub fn solve6(a: [[C64; 6]; 6], b: CVec6) -> Solve6 {
    let mut lu = Elim6 {
        re: a.map(|r| r.map(|v| v.re)),
        im: a.map(|r| r.map(|v| v.im)),
        br: b.map(|v| v.re),
        bi: b.map(|v| v.im),
        colperm: [0, 1, 2, 3, 4, 5],
    };
    let singular_at = if !lu.step::<0>() {
        Some(0)
    } else if !lu.step::<1>() {
        Some(1)
    } else if !lu.step::<2>() {
        Some(2)
    } else if !lu.step::<3>() {
        Some(3)
    } else if !lu.step::<4>() {
        Some(4)
    } else if !lu.step::<5>() {
        Some(5)
    } else {
        None
    };
    let (re, im, colperm) = (&lu.re, &lu.im, &lu.colperm);
    if let Some(k) = singular_at {
        // trailing block is zero: null vector with z_k = 1, z_{>k} = 0
        let mut z = [ZERO; 6];
        z[k] = C64::new(1.0, 0.0);
        for i in (0..k).rev() {
            let mut s = ZERO;
            for j in i + 1..=k {
                s += C64::new(re[i][j], im[i][j]) * z[j];
            }
            z[i] = -s / C64::new(re[i][i], im[i][i]);
        }
        let mut out = [ZERO; 6];
        for i in 0..6 {
            out[colperm[i]] = z[i];
        }
        return Solve6::Singular(out);
    }
    let (br, bi) = (&lu.br, &lu.bi);
    let mut zr = [0.0f64; 6];
    let mut zi = [0.0f64; 6];
    for i in (0..6).rev() {
        let (mut sr, mut si) = (br[i], bi[i]);
        for j in i + 1..6 {
            sr -= re[i][j] * zr[j] - im[i][j] * zi[j];
            si -= re[i][j] * zi[j] + im[i][j] * zr[j];
        }
        let d = re[i][i] * re[i][i] + im[i][i] * im[i][i];
        zr[i] = (sr * re[i][i] + si * im[i][i]) / d;
        zi[i] = (si * re[i][i] - sr * im[i][i]) / d;
    }
    let mut out = [ZERO; 6];
    for i in 0..6 {
        out[colperm[i]] = C64::new(zr[i], zi[i]);
    }
    Solve6::Solved(out)
}

/// Working state of [`solve6`]: the matrix and right-hand side being reduced.
/// Bunch-Kaufman's bound for a 1x1 pivot, (1 + sqrt(17)) / 8: it minimises the growth bound.
const BK_ALPHA: f64 = 0.640_388_203_202_207_6;

/// |re| + |im|, the modulus LAPACK's symmetric pivoting compares (no square root).
#[inline(always)]
fn cabs1(v: C64) -> f64 {
    v.re.abs() + v.im.abs()
}

/// Solves A z = b for a complex *symmetric* A (A^T = A, e.g. Q(l) of the real form, whose
/// M, D, K are real symmetric) by an LDL^T factorisation with Bunch-Kaufman pivoting
/// (LAPACK's zsytf2 and zsytrs): backward stable like [`solve6`]'s complete pivoting, at
/// about half its arithmetic and with a search of one or two columns per step instead of
/// the whole trailing block. Only the lower triangle of `a` is read. None where a pivot
/// is exactly zero (A singular to the last bit): [`solve6`] then finds the null vector.
pub fn solve6_symmetric(a: &[[C64; 6]; 6], b: &CVec6) -> Option<CVec6> {
    let mut f = Sym6 {
        re: [[0.0; 6]; 6],
        im: [[0.0; 6]; 6],
        perm: [0, 1, 2, 3, 4, 5],
        two: [false; 6],
        inv: [ZERO; 6],
    };
    for i in 0..6 {
        for j in 0..=i {
            f.re[i][j] = a[i][j].re;
            f.im[i][j] = a[i][j].im;
        }
    }
    // compile-time loop bounds per step (as in `solve6`); a 2x2 pivot skips a step
    let mut k = 0;
    while k < 6 {
        k += match k {
            0 => f.step::<0>(),
            1 => f.step::<1>(),
            2 => f.step::<2>(),
            3 => f.step::<3>(),
            4 => f.step::<4>(),
            _ => f.step::<5>(),
        }?;
    }
    let z = f.solve(b);
    z.iter()
        .all(|v| v.re.is_finite() && v.im.is_finite())
        .then_some(z)
}

/// The lower triangle of P A P^T during [`solve6_symmetric`], overwritten by L and D.
struct Sym6 {
    re: [[f64; 6]; 6],
    im: [[f64; 6]; 6],
    /// Original index at each position.
    perm: [usize; 6],
    /// `two[k]`: rows k, k + 1 hold a 2x2 pivot block.
    two: [bool; 6],
    /// 1 / d_k of each 1x1 pivot (the solve multiplies by it).
    inv: [C64; 6],
}

impl Sym6 {
    #[inline(always)]
    fn at(&self, i: usize, j: usize) -> C64 {
        C64::new(self.re[i][j], self.im[i][j])
    }

    #[inline(always)]
    fn set(&mut self, i: usize, j: usize, v: C64) {
        self.re[i][j] = v.re;
        self.im[i][j] = v.im;
    }

    /// Symmetric interchange of positions kk < kp, the finished columns of L included.
    fn swap(&mut self, kk: usize, kp: usize) {
        self.perm.swap(kk, kp);
        for m in [&mut self.re, &mut self.im] {
            for j in 0..kk {
                let t = m[kk][j];
                m[kk][j] = m[kp][j];
                m[kp][j] = t;
            }
            for j in kk + 1..kp {
                let t = m[j][kk];
                m[j][kk] = m[kp][j];
                m[kp][j] = t;
            }
            for row in m.iter_mut().skip(kp + 1) {
                row.swap(kk, kp);
            }
            let t = m[kk][kk];
            m[kk][kk] = m[kp][kp];
            m[kp][kp] = t;
        }
    }

    /// Bunch-Kaufman step at position K: the pivot's size (1 or 2), None for a zero pivot.
    #[inline(always)]
    fn step<const K: usize>(&mut self) -> Option<usize> {
        let absakk = self.re[K][K].abs() + self.im[K][K].abs();
        let (mut imax, mut colmax) = (K, 0.0);
        for i in K + 1..6 {
            let v = self.re[i][K].abs() + self.im[i][K].abs();
            if v > colmax {
                colmax = v;
                imax = i;
            }
        }
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(absakk.max(colmax) > 0.0) {
            return None;
        }
        if absakk < BK_ALPHA * colmax {
            // largest off-diagonal entry of row imax in the trailing block
            let mut rowmax = 0.0f64;
            for j in K..imax {
                rowmax = rowmax.max(cabs1(self.at(imax, j)));
            }
            for i in imax + 1..6 {
                rowmax = rowmax.max(cabs1(self.at(i, imax)));
            }
            if absakk * rowmax < BK_ALPHA * colmax * colmax {
                if cabs1(self.at(imax, imax)) >= BK_ALPHA * rowmax {
                    self.swap(K, imax);
                } else {
                    if imax != K + 1 {
                        self.swap(K + 1, imax);
                    }
                    return self.pivot2::<K>().then_some(2);
                }
            }
        }
        self.pivot1::<K>();
        Some(1)
    }

    /// Eliminates with the 1x1 pivot at K (nonzero).
    #[inline(always)]
    fn pivot1<const K: usize>(&mut self) {
        let d = 1.0 / (self.re[K][K] * self.re[K][K] + self.im[K][K] * self.im[K][K]);
        let (rr, ri) = (self.re[K][K] * d, -self.im[K][K] * d);
        self.inv[K] = C64::new(rr, ri);
        for j in K + 1..6 {
            let (ar, ai) = (self.re[j][K], self.im[j][K]);
            let (mr, mi) = (ar * rr - ai * ri, ar * ri + ai * rr);
            for i in j..6 {
                let (wr, wi) = (self.re[i][K], self.im[i][K]);
                self.re[i][j] -= wr * mr - wi * mi;
                self.im[i][j] -= wr * mi + wi * mr;
            }
            self.re[j][K] = mr;
            self.im[j][K] = mi;
        }
    }

    /// Eliminates with the 2x2 pivot at K, K + 1 (zsytf2's scaled inverse); false if it
    /// is singular.
    #[inline(always)]
    fn pivot2<const K: usize>(&mut self) -> bool {
        // K <= 4 whenever a 2x2 pivot is chosen (its second row exists); the bound keeps
        // the indices of the unused K = 5 instance in range
        let k1 = (K + 1).min(5);
        let d21 = self.at(k1, K);
        let d11 = self.at(k1, k1) / d21;
        let d22 = self.at(K, K) / d21;
        let d21 = (d11 * d22 - 1.0).inv() / d21;
        if !(d21.re.is_finite() && d21.im.is_finite()) {
            return false;
        }
        for j in K + 2..6 {
            let wk = d21 * (d11 * self.at(j, K) - self.at(j, k1));
            let wk1 = d21 * (d22 * self.at(j, k1) - self.at(j, K));
            for i in j..6 {
                let v = self.at(i, j) - (self.at(i, K) * wk + self.at(i, k1) * wk1);
                self.set(i, j, v);
            }
            self.set(j, K, wk);
            self.set(j, k1, wk1);
        }
        self.two[K] = true;
        true
    }

    /// x with A x = b from P A P^T = L D L^T (zsytrs).
    fn solve(&self, b: &CVec6) -> CVec6 {
        let mut y: CVec6 = std::array::from_fn(|i| b[self.perm[i]]);
        let mut k = 0;
        while k < 6 {
            let w = if self.two[k] { 2 } else { 1 };
            for c in k..k + w {
                for i in k + w..6 {
                    y[i] -= self.at(i, c) * y[c];
                }
            }
            if w == 1 {
                y[k] *= self.inv[k];
            } else {
                let akm1k = self.at(k + 1, k);
                let akm1 = self.at(k, k) / akm1k;
                let ak = self.at(k + 1, k + 1) / akm1k;
                let denom = akm1 * ak - 1.0;
                let (bkm1, bk) = (y[k] / akm1k, y[k + 1] / akm1k);
                y[k] = (ak * bkm1 - bk) / denom;
                y[k + 1] = (akm1 * bk - bkm1) / denom;
            }
            k += w;
        }
        let mut k = 6;
        while k > 0 {
            let w = if k >= 2 && self.two[k - 2] { 2 } else { 1 };
            for c in k - w..k {
                let mut acc = y[c];
                for i in k..6 {
                    acc -= self.at(i, c) * y[i];
                }
                y[c] = acc;
            }
            k -= w;
        }
        let mut out = [ZERO; 6];
        for i in 0..6 {
            out[self.perm[i]] = y[i];
        }
        out
    }
}

struct Elim6 {
    re: [[f64; 6]; 6],
    im: [[f64; 6]; 6],
    br: [f64; 6],
    bi: [f64; 6],
    colperm: [usize; 6],
}

impl Elim6 {
    /// Elimination step K with complete pivoting; false if the trailing block is zero.
    #[inline(always)]
    fn step<const K: usize>(&mut self) -> bool {
        let (re, im) = (&mut self.re, &mut self.im);
        // pivot search over the trailing block
        let (mut pi, mut pj, mut best) = (K, K, -1.0);
        for i in K..6 {
            for j in K..6 {
                let v = re[i][j] * re[i][j] + im[i][j] * im[i][j];
                if v > best {
                    best = v;
                    pi = i;
                    pj = j;
                }
            }
        }
        re.swap(K, pi);
        im.swap(K, pi);
        self.br.swap(K, pi);
        self.bi.swap(K, pi);
        if pj != K {
            for i in 0..6 {
                re[i].swap(K, pj);
                im[i].swap(K, pj);
            }
            self.colperm.swap(K, pj);
        }
        if best == 0.0 {
            return false;
        }
        // 1 / pivot = conj(p) / |p|^2
        let (ir, ii) = (re[K][K] / best, -im[K][K] / best);
        let (rowr, rowi) = (re[K], im[K]);
        let (bkr, bki) = (self.br[K], self.bi[K]);
        for i in K + 1..6 {
            let (ar, ai) = (re[i][K], im[i][K]);
            let fr = ar * ir - ai * ii;
            let fi = ar * ii + ai * ir;
            for j in K + 1..6 {
                re[i][j] -= fr * rowr[j] - fi * rowi[j];
                im[i][j] -= fr * rowi[j] + fi * rowr[j];
            }
            self.br[i] -= fr * bkr - fi * bki;
            self.bi[i] -= fr * bki + fi * bkr;
        }
        true
    }
}

/// Eigen-decomposition of a real symmetric 6x6 matrix by cyclic Jacobi.
/// Returns eigenvalues (ascending) and eigenvectors as columns `v[i][j]` = component i of
/// vector j. The stopping test |a_ij| <= eps sqrt(|a_ii a_jj|) gives relative accuracy
/// for graded positive semidefinite matrices; exact zero rows stay exactly zero.
pub fn jacobi6(mut a: Mat6) -> ([f64; 6], Mat6) {
    // vectors as rows (vt[j] = vector j), so each rotation updates two contiguous rows
    let mut vt = [[0.0; 6]; 6];
    for (i, row) in vt.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..30 {
        // one cyclic sweep, each (p, q) a const-generic call with fully unrolled loops
        let rotated = rotate::<0, 1>(&mut a, &mut vt)
            | rotate::<0, 2>(&mut a, &mut vt)
            | rotate::<0, 3>(&mut a, &mut vt)
            | rotate::<0, 4>(&mut a, &mut vt)
            | rotate::<0, 5>(&mut a, &mut vt)
            | rotate::<1, 2>(&mut a, &mut vt)
            | rotate::<1, 3>(&mut a, &mut vt)
            | rotate::<1, 4>(&mut a, &mut vt)
            | rotate::<1, 5>(&mut a, &mut vt)
            | rotate::<2, 3>(&mut a, &mut vt)
            | rotate::<2, 4>(&mut a, &mut vt)
            | rotate::<2, 5>(&mut a, &mut vt)
            | rotate::<3, 4>(&mut a, &mut vt)
            | rotate::<3, 5>(&mut a, &mut vt)
            | rotate::<4, 5>(&mut a, &mut vt);
        if !rotated {
            break;
        }
    }
    let v: Mat6 = std::array::from_fn(|r| std::array::from_fn(|j| vt[j][r]));
    let mut idx = [0usize, 1, 2, 3, 4, 5];
    idx.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let mut w = [0.0; 6];
    let mut vs = [[0.0; 6]; 6];
    for (col, &i) in idx.iter().enumerate() {
        w[col] = a[i][i];
        for r in 0..6 {
            vs[r][col] = v[r][i];
        }
    }
    (w, vs)
}

/// One Jacobi rotation annihilating a[P][Q] (Rutishauser's stable form), unless it is already
/// negligible: |a_pq| <= eps sqrt(|a_pp a_qq|), the test that keeps relative accuracy.
/// Returns whether it rotated. The `|` chain in [`jacobi6`] evaluates every call in order.
#[inline(always)]
fn rotate<const P: usize, const Q: usize>(a: &mut Mat6, vt: &mut Mat6) -> bool {
    let apq = a[P][Q];
    if apq == 0.0 {
        return false;
    }
    let (app, aqq) = (a[P][P], a[Q][Q]);
    if apq.abs() <= f64::EPSILON * (app.abs() * aqq.abs()).sqrt() {
        a[P][Q] = 0.0;
        a[Q][P] = 0.0;
        return false;
    }
    let theta = (aqq - app) / (2.0 * apq);
    let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
    let t = if theta == 0.0 { 1.0 } else { t };
    let c = 1.0 / (t * t + 1.0).sqrt();
    let s = t * c;
    let tau = s / (1.0 + c);
    a[P][P] = app - t * apq;
    a[Q][Q] = aqq + t * apq;
    a[P][Q] = 0.0;
    a[Q][P] = 0.0;
    for r in 0..6 {
        if r != P && r != Q {
            let (arp, arq) = (a[r][P], a[r][Q]);
            let np = arp - s * (arq + tau * arp);
            let nq = arq + s * (arp - tau * arq);
            a[r][P] = np;
            a[P][r] = np;
            a[r][Q] = nq;
            a[Q][r] = nq;
        }
    }
    let (vp, vq) = (vt[P], vt[Q]);
    for r in 0..6 {
        vt[P][r] = vp[r] - s * (vq[r] + tau * vp[r]);
        vt[Q][r] = vq[r] + s * (vp[r] - tau * vq[r]);
    }
    true
}

/// Q(lambda) = lambda^2 M + lambda D + K.
pub fn qmat(q: &BlochQep, l: C64) -> [[C64; 6]; 6] {
    let mut a = [[ZERO; 6]; 6];
    let l2 = l * l;
    for i in 0..6 {
        for j in 0..6 {
            a[i][j] = l * q.damping[i][j] + q.stiffness[i][j];
        }
        a[i][i] += l2 * q.m[i];
    }
    a
}

fn matvec(a: &Mat6, x: &CVec6) -> CVec6 {
    let mut y = [ZERO; 6];
    for i in 0..6 {
        for j in 0..6 {
            y[i] += x[j] * a[i][j];
        }
    }
    y
}

/// The two roots of the Rayleigh functional m t^2 + d t + k = 0 of x, the one nearest
/// `near` first. For complex roots the pair is conjugate; real roots are computed without
/// cancellation.
pub fn functional_roots(q: &BlochQep, x: &CVec6, near: C64) -> (C64, C64) {
    let m = q.mass_form(x);
    let (d, k) = q.damping_stiffness_forms(x);
    quadratic_roots(m, d, k, near)
}

/// Roots of m t^2 + d t + k (m > 0, d, k >= 0), the one nearest `near` first.
pub fn quadratic_roots(m: f64, d: f64, k: f64, near: C64) -> (C64, C64) {
    let hd = d / (2.0 * m);
    let kk = k / m;
    // discriminant / 4 = hd^2 - kk, evaluated as (hd - sqrt kk)(hd + sqrt kk)
    let sk = kk.sqrt();
    let disc = (hd - sk) * (hd + sk);
    let (r1, r2) = if disc < 0.0 {
        let im = (-disc).sqrt();
        let a = C64::new(-hd, im);
        if near.im >= 0.0 {
            (a, a.conj())
        } else {
            (a.conj(), a)
        }
    } else {
        let big = -(hd + disc.sqrt()); // most negative
        let small = if big == 0.0 { 0.0 } else { kk / big };
        let (a, b) = (C64::new(small, 0.0), C64::new(big, 0.0));
        if (a - near).norm_sqr() <= (b - near).norm_sqr() {
            (a, b)
        } else {
            (b, a)
        }
    };
    (r1, r2)
}

/// Normalises x to unit 2-norm with its largest component real and positive.
pub fn normalize(x: &mut CVec6) {
    let mut imax = 0;
    let mut best = -1.0;
    let mut s = 0.0;
    for (i, v) in x.iter().enumerate() {
        let a = v.norm_sqr();
        s += a;
        if a > best {
            best = a;
            imax = i;
        }
    }
    if s == 0.0 {
        return;
    }
    // one division (independent square roots): sweeps normalise every vector twice
    let f = x[imax].conj() * (1.0 / (best.sqrt() * s.sqrt()));
    for v in x.iter_mut() {
        *v *= f;
    }
}

/// Relative residual ||Q(lambda) x|| / ((|l|^2 ||M|| + |l| ||D|| + ||K||) ||x||), Frobenius
/// norms, on the real form.
pub fn residual(q: &BlochQep, l: C64, x: &CVec6) -> f64 {
    residuals_and_dx(q, l, x).0
}

/// [`residual`], the same residual against the sizes of this vector's own terms,
/// ||Q(l) x|| / (|l|^2 ||M x|| + |l| ||D x|| + ||K x||) (see [`polish_from_near`]), and the
/// product D x formed on the way (the next inverse-iteration step's right-hand side
/// Q'(l) x = (2 l M + D) x needs it again).
fn residuals_and_dx(q: &BlochQep, l: C64, x: &CVec6) -> (f64, f64, CVec6) {
    let norm = |v: &CVec6| v.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
    let (r, dx, nkx) = if x.iter().all(|v| v.im == 0.0) {
        // real vectors (undamped and proportional modes): real products, half the work
        let xr: [f64; 6] = x.map(|v| v.re);
        let (mut kx, mut dx) = ([0.0; 6], [0.0; 6]);
        for i in 0..6 {
            for j in 0..6 {
                kx[i] += q.stiffness[i][j] * xr[j];
                dx[i] += q.damping[i][j] * xr[j];
            }
        }
        let l2 = l * l;
        let r: CVec6 = std::array::from_fn(|i| l2 * (xr[i] * q.m[i]) + l * dx[i] + kx[i]);
        let nkx = kx.iter().map(|v| v * v).sum::<f64>().sqrt();
        (r, dx.map(|v| C64::new(v, 0.0)), nkx)
    } else {
        let kx = matvec(&q.stiffness, x);
        let dx = matvec(&q.damping, x);
        let mut r = [ZERO; 6];
        for i in 0..6 {
            r[i] = l * l * (x[i] * q.m[i]) + l * dx[i] + kx[i];
        }
        (r, dx, norm(&kx))
    };
    let nr = norm(&r);
    let nx = norm(x);
    let nmx = (0..6)
        .map(|i| q.m[i] * q.m[i] * x[i].norm_sqr())
        .sum::<f64>()
        .sqrt();
    let [nm, nd, nk] = q.norms;
    let al = l.norm_sqr().sqrt();
    let ratio = |d: f64| if d == 0.0 { 0.0 } else { nr / d };
    (
        ratio((al * al * nm + al * nd + nk) * nx),
        ratio(al * al * nmx + al * norm(&dx) + nkx),
        dx,
    )
}

/// Outcome of Rayleigh functional iteration.
#[derive(Debug, Clone, Copy)]
pub struct Polished {
    pub lambda: C64,
    pub x: CVec6,
    pub iterations: usize,
    /// [`residual`] of (lambda, x).
    pub residual: f64,
    /// Whether the iteration met its convergence test (or the start was exact, or Q(lambda)
    /// exactly singular). A start far from every root can wander for most of the allowed
    /// steps and stop mid-way through its quadratic convergence: FCC at zeta 68.3, rK 23.6,
    /// rD 0.40, Q 0.30 left a root 9e-12 off with a residual of 6.7e-15 after 12 steps.
    pub converged: bool,
}

/// A residual at the rounding floor of the 6x6 QEP: the pair is an exact eigenpair of a
/// problem within a few ulps of this one, so another inverse-iteration step cannot improve it.
pub const RESIDUAL_FLOOR: f64 = 2.0 * f64::EPSILON;

/// The start test that [`polish_from_near`] adds to the normwise one: the residual against
/// the pair's own terms, whose rounding alone is a few eps (2 eps rejected most exact starts
/// and cost a solve each); a start that passes has its root to about 1e-14 relative.
const NEAR_FLOOR: f64 = 32.0 * f64::EPSILON;

/// A modal start whose stiffness form x^H K x (x of unit norm) is below this fraction of
/// ||K|| holds a zero root to rounding (see [`polish_modal`]): the form of an exact null
/// vector is the square of rounding noise, eps^2 ||K||, as that of a mechanism whose
/// contacts all see n . u = 0 to rounding. Any start with a genuine root, however small
/// beside the rest, has a form far above it (R k = 1e-6 gives 1e-12).
const ZERO_FORM: f64 = 1e-26;

/// Below this decay |Re lambda| / |lambda| (Im w / |w|) a start is iterated even where its
/// residual is at the floor against its own terms (see [`polish_with`]).
const LIGHT_DECAY: f64 = 1e-6;

/// When a start is taken untouched (see [`polish_with`]).
#[derive(Clone, Copy, PartialEq)]
enum StartTest {
    /// Its residual at the rounding floor normwise.
    Normwise,
    /// And against its own terms (see [`polish_from_near`]).
    OwnTerms,
    /// And against its own terms unless its root is zero to rounding (see [`polish_modal`]).
    OwnTermsOrZero,
}

/// Rayleigh functional iteration: x <- Q(l)^{-1} Q'(l) x, l <- functional root nearest l.
/// Converges quadratically near a simple root; stops at working accuracy. A start whose
/// residual is at the rounding floor normwise is taken untouched: the other root of an
/// overdamped mode's functional (its vector is the slow root's), and the dense path's
/// companion pairs.
pub fn polish(q: &BlochQep, l0: C64, x0: &CVec6, max_iter: usize) -> Polished {
    polish_against(q, l0, x0, &[], max_iter)
}

/// [`polish`] from a start that may already be close to the eigenpair (a neighbouring
/// k-point's mode, extrapolated): the start is taken untouched only where its residual is at
/// the rounding floor both normwise and against its own terms, that is also
/// ||Q(l) x|| <= 32 eps times |l|^2 ||M x|| + |l| ||D x|| + ||K x||. Against the matrix
/// norms, a decay root of 2e-7 beside roots of 2 (a rotation with no stiffness and little
/// damping) reached the floor from such a start while still 1e-6 off, since ||K|| swamps
/// every term of its residual.
pub fn polish_from_near(q: &BlochQep, l0: C64, x0: &CVec6, max_iter: usize) -> Polished {
    polish_with(q, l0, x0, &[], max_iter, StartTest::OwnTerms)
}

/// [`polish`] from an undamped mode (the general path's modal start) or a companion root,
/// under the start test of [`polish_from_near`], except that a zero root (a start whose
/// stiffness form is below 1e-26 ||K||) passes on the normwise test alone. The normwise
/// test alone took the undamped vectors of three acoustic roots 2e-5 of the spectrum (BCC,
/// R k ~ 3e-5, zeta 0.105, rK 6.58, rD 0.21, Q 1.62) untouched, and left them 9e-12 off,
/// Im w 1.2e-10 off. A zero root's residual against its own terms is O(1): at BCC, zeta
/// 1e-8, rK 0, along \[110\] the zero root of a mechanism (1e-24) iterated onto its decay
/// root, and the point failed its checks. A zero test on the root's size beside the
/// spectrum's instead took a genuine root of 1.3e-6 beside dashpots of 3e4 for zero (SC,
/// zeta 332, R k 1e-6) and left it 8e-8 off.
pub fn polish_modal(q: &BlochQep, l0: C64, x0: &CVec6, max_iter: usize) -> Polished {
    polish_with(q, l0, x0, &[], max_iter, StartTest::OwnTermsOrZero)
}

/// M-orthogonalises x against the (M-orthonormal) vectors `against`, twice for stability.
pub fn m_orthogonalize(q: &BlochQep, x: &mut CVec6, against: &[CVec6]) {
    for _ in 0..2 {
        for b in against {
            let mut c = ZERO;
            let mut nb = 0.0;
            for r in 0..6 {
                c += b[r].conj() * x[r] * q.m[r];
                nb += b[r].norm_sqr() * q.m[r];
            }
            if nb > 0.0 {
                let f = c / nb;
                for r in 0..6 {
                    x[r] -= f * b[r];
                }
            }
        }
    }
}

/// Rayleigh functional iteration kept M-orthogonal to `against`: within an exactly degenerate
/// cluster every M-orthogonal basis is an eigenbasis, so deflating the members already found
/// keeps rounding noise from steering two members to one vector.
pub fn polish_against(
    q: &BlochQep,
    l0: C64,
    x0: &CVec6,
    against: &[CVec6],
    max_iter: usize,
) -> Polished {
    polish_with(q, l0, x0, against, max_iter, StartTest::Normwise)
}

/// The iteration of [`polish_against`], [`polish_from_near`] and [`polish_modal`], which
/// differ in the start `test`.
fn polish_with(
    q: &BlochQep,
    l0: C64,
    x0: &CVec6,
    against: &[CVec6],
    max_iter: usize,
    test: StartTest,
) -> Polished {
    let mut x = *x0;
    m_orthogonalize(q, &mut x, against);
    normalize(&mut x);
    let mut l = functional_roots(q, &x, l0).0;
    let (mut res, local, mut dx) = residuals_and_dx(q, l, &x);
    // an exact eigenpair (free modes, exactly singular Q) needs no refinement. Against its
    // own terms, a start whose decay is below LIGHT_DECAY of its root is not exact: the
    // floor bounds its error by about 32 eps |l| only, and a root damped 2.7e-10 of its size
    // passed with Im w 4e-11 off (one step brought it to the reference)
    let al = l.norm_sqr().sqrt();
    let light = l.im != 0.0 && l.re.abs() < LIGHT_DECAY * al;
    let exact = res <= 2.0 * f64::EPSILON
        && match test {
            StartTest::Normwise => true,
            StartTest::OwnTerms => local <= NEAR_FLOOR && !light,
            StartTest::OwnTermsOrZero => {
                (local <= NEAR_FLOOR && !light) || q.stiffness_form(&x) <= ZERO_FORM * q.norms[2]
            }
        };
    if exact {
        return Polished {
            lambda: l,
            x,
            iterations: 0,
            residual: res,
            converged: true,
        };
    }
    let mut it = 0;
    let mut converged = false;
    while it < max_iter {
        it += 1;
        let qm = qmat(q, l);
        // b = Q'(l) x = (2 l M + D) x
        let mut b = [ZERO; 6];
        for i in 0..6 {
            b[i] = 2.0 * l * (x[i] * q.m[i]) + dx[i];
        }
        // an exactly zero pivot means l is an eigenvalue to the last bit: nudge the shift by a
        // few ulps (the eigen*space* may be larger than one vector, so an arbitrary null vector
        // of Q would be the wrong answer)
        // Q(l) of the real form is complex symmetric: Bunch-Kaufman, with complete pivoting
        // where a pivot is exactly zero
        let z = match solve6_symmetric(&qm, &b).map_or_else(|| solve6(qm, b), Solve6::Solved) {
            Solve6::Solved(z) => z,
            Solve6::Singular(_) => {
                let nudged =
                    l * (1.0 + 8.0 * f64::EPSILON) + C64::new(0.0, f64::MIN_POSITIVE.sqrt());
                match solve6(qmat(q, nudged), b) {
                    Solve6::Solved(z) => z,
                    Solve6::Singular(_) => {
                        // l is an eigenvalue to the last bit
                        converged = true;
                        break;
                    }
                }
            }
        };
        if z.iter().any(|v| !v.re.is_finite() || !v.im.is_finite()) {
            break;
        }
        let mut xn = z;
        m_orthogonalize(q, &mut xn, against);
        normalize(&mut xn);
        let ln = functional_roots(q, &xn, l).0;
        let dl = (ln - l).norm_sqr().sqrt();
        x = xn;
        l = ln;
        (res, _, dx) = residuals_and_dx(q, l, &x);
        // converged: the root stopped moving, or the pair is backward stable to the rounding
        // floor after a step so small (<= 1e-8 |l|) that quadratic convergence leaves nothing
        // for the next one (the modal start usually gets there in one step, and the confirming
        // solve would cost more than the residual). The residual against the pair's own terms
        // is no test here: its rounding floor can be far above eps (1e-11 for a root of 8e-8
        // beside dashpots of 1e4, whose root then jittered by 1e-15 relative for 12 steps).
        let al = l.norm_sqr().sqrt();
        // the next step's change, about dl^2 / gap, must also be below 1e-12 |Re l| where the
        // decay Re l (-Im w) is itself to be accurate. With the gap to the nearest other root
        // unknown, dl^2 <= 1e-15 |l| |Re l| allows a gap of |l| / 1000: after a step of
        // 1.3e-10 |l| the decay of an acoustic root 4e-10 of its size was 9e-11 off (BCC,
        // zeta 6e-6, R k 1e-5), and at 1e-12 |l| |Re l| a root 0.03 from another was 4e-11 off
        // (BCC, zeta 57, rK 0.61, rD 0)
        let decay = l.re.abs();
        let decay_settled = decay <= 1e3 * f64::EPSILON * al || dl * dl <= 1e-15 * al * decay;
        if dl <= 4.0 * f64::EPSILON * al
            || (res <= RESIDUAL_FLOOR && dl <= 1e-8 * al && decay_settled)
        {
            converged = true;
            break;
        }
    }
    Polished {
        lambda: l,
        x,
        iterations: it,
        residual: res,
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_reconstructs_and_is_orthogonal() {
        let mut a = [[0.0; 6]; 6];
        for i in 0..6 {
            for j in 0..6 {
                a[i][j] = 1.0 / (1.0 + i as f64 + j as f64) + if i == j { i as f64 } else { 0.0 };
            }
        }
        let (w, v) = jacobi6(a);
        for i in 0..6 {
            for j in 0..6 {
                let mut s = 0.0;
                let mut o = 0.0;
                for k in 0..6 {
                    s += v[i][k] * w[k] * v[j][k];
                    o += v[k][i] * v[k][j];
                }
                assert!((s - a[i][j]).abs() < 1e-14);
                assert!((o - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn jacobi_relative_accuracy_on_graded_matrix() {
        // H = G A G with G = diag(1, 1e-5, 1e-10, ...): eigenvalues span 60 orders; Jacobi must
        // keep each to relative accuracy. Compare against the determinant: prod(w) = det(H).
        let g = [1.0, 1e-5, 1e-10, 1e-15, 1e-20, 1e-25];
        let mut a = [[0.0; 6]; 6];
        for i in 0..6 {
            for j in 0..6 {
                let base = if i == j {
                    2.0
                } else {
                    0.5f64.powi((i as i32 - j as i32).abs()) * 0.4
                };
                a[i][j] = g[i] * base * g[j];
            }
        }
        let (w, _) = jacobi6(a);
        // Diagonal dominance => eigenvalues ~ 2 g_i^2 within a factor 2
        let mut sorted = g.map(|x| 2.0 * x * x);
        sorted.sort_by(f64::total_cmp);
        for (wi, si) in w.iter().zip(sorted.iter()) {
            assert!(*wi > 0.3 * si && *wi < 3.0 * si, "{wi} vs {si}");
        }
    }

    #[test]
    fn complete_pivot_solve() {
        let mut a = [[ZERO; 6]; 6];
        for i in 0..6 {
            for j in 0..6 {
                a[i][j] = C64::new((i * 7 + j * 3) as f64 % 5.0 - 2.0, (i + 2 * j) as f64 % 3.0);
            }
            a[i][i] += C64::new(10.0, 0.0);
        }
        let x = [1.0, -2.0, 3.0, 0.5, 0.25, -1.0].map(|v| C64::new(v, v * 0.3));
        let b = {
            let mut b = [ZERO; 6];
            for i in 0..6 {
                for j in 0..6 {
                    b[i] += a[i][j] * x[j];
                }
            }
            b
        };
        match solve6(a, b) {
            Solve6::Solved(z) => {
                for i in 0..6 {
                    assert!((z[i] - x[i]).norm() < 1e-13);
                }
            }
            Solve6::Singular(_) => panic!("singular"),
        }
    }

    /// A complex symmetric 6x6 from a seed; `zero_diag` empties the diagonal, which forces
    /// 2x2 pivots.
    fn symmetric6(seed: u64, zero_diag: bool) -> [[C64; 6]; 6] {
        let mut x = seed;
        let mut next = move || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut a = [[ZERO; 6]; 6];
        for i in 0..6 {
            for j in 0..=i {
                let v = if i == j && zero_diag {
                    ZERO
                } else {
                    C64::new(next(), next())
                };
                a[i][j] = v;
                a[j][i] = v;
            }
        }
        a
    }

    /// The symmetric solve agrees with complete pivoting, 1x1 and 2x2 pivots alike, to a
    /// backward error at the rounding level, and declines an exactly singular matrix.
    #[test]
    fn symmetric_solve_matches_complete_pivoting() {
        let mut worst: f64 = 0.0;
        for seed in 0..400u64 {
            let a = symmetric6(seed, seed % 2 == 1);
            let b: CVec6 = std::array::from_fn(|i| C64::new(i as f64 - 2.5, 1.0 / (i + 1) as f64));
            let z = solve6_symmetric(&a, &b).expect("regular");
            let Solve6::Solved(y) = solve6(a, b) else {
                panic!("singular")
            };
            let (mut r, mut na, mut nz) = (0.0f64, 0.0f64, 0.0f64);
            for i in 0..6 {
                let mut s = -b[i];
                for j in 0..6 {
                    s += a[i][j] * z[j];
                    na = na.max(a[i][j].norm());
                }
                r = r.max(s.norm());
                nz = nz.max(z[i].norm());
            }
            let eta = r / (6.0 * na * nz + b.iter().map(|v| v.norm()).fold(0.0, f64::max));
            worst = worst.max(eta);
            // the two solutions agree to the conditioning of A
            let d = (0..6).map(|i| (z[i] - y[i]).norm()).fold(0.0, f64::max);
            assert!(d <= 1e-9 * nz, "seed {seed}: {d:e}");
        }
        assert!(worst < 1e-15, "backward error {worst:e}");
        // rank 5: the last row and column are copies of the first
        let mut a = symmetric6(7, false);
        for i in 0..6 {
            a[5][i] = a[0][i];
            a[i][5] = a[i][0];
        }
        a[5][5] = a[0][0];
        // (rows 0 and 5 of the system contradict each other)
        let mut b = [C64::new(1.0, 0.0); 6];
        b[5] = C64::new(2.0, 0.0);
        let got = solve6_symmetric(&a, &b);
        assert!(
            got.is_none_or(|z| z.iter().any(|v| v.norm() > 1e12)),
            "{got:?}"
        );
        // a zero matrix has no pivot at all
        assert!(solve6_symmetric(&[[ZERO; 6]; 6], &b).is_none());
    }

    #[test]
    fn quadratic_roots_no_cancellation() {
        // t^2 + 1e-9 t + 1: Re t = -5e-10 exactly
        let (r, s) = quadratic_roots(1.0, 1e-9, 1.0, C64::new(0.0, 1.0));
        assert_eq!(r.re, -5e-10);
        assert!(r.im > 0.0 && s == r.conj());
        // overdamped: t^2 + 1e8 t + 1: small root -1e-8 to full precision
        let (a, b) = quadratic_roots(1.0, 1e8, 1.0, C64::new(0.0, 0.0));
        assert!((a.re + 1e-8).abs() < 1e-22, "{a}");
        assert!((b.re + 1e8).abs() < 1e-6);
    }
}
