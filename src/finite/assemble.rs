//! Global sparse M, D, K of a block (eqs. 3-4 to 3-8), 6 DOF per sphere (U = [u; R theta]).
//!
//! Contact c between p and q with unit normal n (p -> q) has the relative displacement
//! Delta = u_p - u_q - N^x (R theta_p + R theta_q) = G_p U_p + G_q U_q with
//! G_p = [I, -N^x], G_q = [-I, -N^x] (3x6). Its force on p is f = -S Delta - Dc dDelta/dt with
//! S = kn nn + kt (I - nn), Dc = dn nn + dt (I - nn) (eq. 3-6), and the generalised forces are
//! F_p = G_p^T f, F_q = G_q^T f. Each contact therefore adds G^T S G to K and G^T Dc G to D
//! (G = [G_p, G_q]): symmetric positive semidefinite by construction. M is diagonal,
//! m [1, 1, 1, Q, Q, Q] per sphere.
//!
//! K and D share one pattern (the sphere adjacency, self included), stored once as CSC with
//! sorted row indices; assembly touches each contact once (time linear in the contacts).

use crate::bloch::matrices::cross_matrix;
use crate::finite::block::Block;
use crate::model::Model;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use num_complex::Complex64 as C64;
use rayon::prelude::*;

type B6 = [[f64; 6]; 6];

/// The global matrices of a block.
#[derive(Debug, Clone)]
pub struct Matrices {
    /// Degrees of freedom (6 per sphere).
    pub n: usize,
    /// Diagonal of M.
    pub mass: Vec<f64>,
    /// CSC column pointers of the shared K/D pattern (n + 1 entries).
    pub col_ptr: Vec<usize>,
    /// CSC row indices (sorted within each column).
    pub row_idx: Vec<usize>,
    /// Values of K on the pattern.
    pub k: Vec<f64>,
    /// Values of D on the pattern.
    pub d: Vec<f64>,
    /// Integer site coordinates of the spheres (units of a/2), for geometric orderings.
    pub sites: Vec<[i64; 3]>,
    /// Sphere centres (units of R), for the rigid rotations of [`Matrices::rigid_modes`].
    pub positions: Vec<[f64; 3]>,
    /// The contacts (p, q, unit normal p -> q), for the factor forms [`Matrices::forms`].
    pub contacts: Vec<(usize, usize, [f64; 3])>,
    /// The contact law (non-dimensional), for the factor forms.
    pub law: crate::model::ContactLaw,
}

/// Adds a G_a^T S G_b block: G = [e I, -N^x] with e = +1 (p side) or -1 (q side).
fn contact_block(out: &mut B6, ea: f64, eb: f64, n: [f64; 3], a: f64, b: f64) {
    let nx = cross_matrix(n);
    // S = (a - b) nn + b I ; S N^x = b N^x ; (N^x)^T S N^x = b (I - nn); N^x^T = -N^x
    for i in 0..3 {
        for j in 0..3 {
            let nn = n[i] * n[j];
            let id = if i == j { 1.0 } else { 0.0 };
            let s = (a - b) * nn + b * id;
            // uu: ea eb S
            out[i][j] += ea * eb * s;
            // u-theta: G_a^T: rows u -> ea I ; cols theta of G_b: -N^x => ea * (S * -N^x) = -ea b N^x
            out[i][j + 3] += -ea * b * nx[i][j];
            // theta-u: (-N^x)^T S (eb I) = N^x S eb = eb b N^x
            out[i + 3][j] += eb * b * nx[i][j];
            // theta-theta: (N^x)^T S N^x = b (I - nn)
            out[i + 3][j + 3] += b * (id - nn);
        }
    }
}

impl Matrices {
    /// Assembles M, D, K of the block for the model's contact law and Q.
    pub fn assemble(block: &Block, model: &Model) -> Self {
        let ns = block.len();
        let law = model.law;
        // adjacency: self first, then neighbours; sorted later
        let mut adj: Vec<Vec<usize>> = (0..ns).map(|p| vec![p]).collect();
        for c in block.contacts() {
            if !adj[c.p].contains(&c.q) {
                adj[c.p].push(c.q);
            }
            if !adj[c.q].contains(&c.p) {
                adj[c.q].push(c.p);
            }
        }
        for a in adj.iter_mut() {
            a.sort_unstable();
        }
        let mut kb: Vec<Vec<B6>> = adj.iter().map(|a| vec![[[0.0; 6]; 6]; a.len()]).collect();
        let mut db = kb.clone();
        let slot = |adj: &Vec<Vec<usize>>, p: usize, q: usize| adj[p].binary_search(&q).unwrap();
        for c in block.contacts() {
            let (p, q, n) = (c.p, c.q, c.n);
            for (ea, ra) in [(1.0, p), (-1.0, q)] {
                for (eb, rb) in [(1.0, p), (-1.0, q)] {
                    // block (ra, rb): rows of sphere ra, cols of sphere rb; stored in column
                    // sphere rb's list at row sphere ra
                    let s = slot(&adj, rb, ra);
                    contact_block(&mut kb[rb][s], ea, eb, n, law.kn, law.kt);
                    contact_block(&mut db[rb][s], ea, eb, n, law.dn, law.dt);
                }
            }
        }
        let n = 6 * ns;
        let nnz: usize = adj.iter().map(|a| 36 * a.len()).sum();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(nnz);
        let mut k = Vec::with_capacity(nnz);
        let mut d = Vec::with_capacity(nnz);
        col_ptr.push(0);
        for p in 0..ns {
            for cj in 0..6 {
                for (s, &q) in adj[p].iter().enumerate() {
                    for ri in 0..6 {
                        row_idx.push(6 * q + ri);
                        // kb[p][s] holds block (row sphere q, col sphere p)
                        k.push(kb[p][s][ri][cj]);
                        d.push(db[p][s][ri][cj]);
                    }
                }
                col_ptr.push(row_idx.len());
            }
        }
        let md = model.mass_diagonal();
        let mass = (0..n).map(|i| md[i % 6]).collect();
        Self {
            n,
            mass,
            col_ptr,
            row_idx,
            k,
            d,
            sites: block.sites().to_vec(),
            positions: block.positions().to_vec(),
            contacts: block.contacts().iter().map(|c| (c.p, c.q, c.n)).collect(),
            law,
        }
    }

    /// (x^H K x, x^H D x) in factor form: the sum over contacts of Delta^H S Delta and
    /// Delta^H Dc Delta, with Delta = u_p - u_q - n x (R theta_p + R theta_q) the contact's
    /// relative displacement. Both are >= 0, and for an exact null vector (a rigid-body mode,
    /// a mechanism) they are of the order of (eps |x|)^2, where x^H (K x) would be of the
    /// order of eps |x|^2: a zero mode's w = sqrt(x^H K x / x^H M x) comes out at rounding
    /// level instead of sqrt(eps).
    pub fn forms(&self, x: &[C64]) -> (f64, f64) {
        let law = self.law;
        self.contacts
            .par_iter()
            .map(|&(p, q, n)| {
                let (up, uq) = (&x[6 * p..6 * p + 6], &x[6 * q..6 * q + 6]);
                let th = [up[3] + uq[3], up[4] + uq[4], up[5] + uq[5]];
                // n x th
                let nxt = [
                    th[2] * n[1] - th[1] * n[2],
                    th[0] * n[2] - th[2] * n[0],
                    th[1] * n[0] - th[0] * n[1],
                ];
                let dl: [C64; 3] = std::array::from_fn(|i| up[i] - uq[i] - nxt[i]);
                let dn = dl[0] * n[0] + dl[1] * n[1] + dl[2] * n[2];
                let tang: f64 = (0..3).map(|i| (dl[i] - dn * n[i]).norm_sqr()).sum();
                let norm = dn.norm_sqr();
                (law.kn * norm + law.kt * tang, law.dn * norm + law.dt * tang)
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    /// An upper bound on |w| over every root of the QEP: for an eigenvector x, lambda solves
    /// lambda^2 + d lambda + k = 0 with d, k the Rayleigh quotients of D and K in the M inner
    /// product, so |lambda| <= d + sqrt(k), and Gershgorin bounds both by the largest row sum
    /// of |M^-1/2 A M^-1/2|.
    pub fn root_bound(&self) -> f64 {
        self.scaled_row_bound(&self.d) + self.scaled_row_bound(&self.k).sqrt()
    }

    /// Gershgorin bound on the largest eigenvalue of M^-1/2 D M^-1/2: every root has
    /// Im w <= this bound, and an underdamped one (w = (j d +- sqrt(4 m k - d^2)) / 2m with
    /// the Rayleigh quotients m, d, k of its vector) Im w = d / 2m <= half of it.
    pub fn damping_bound(&self) -> f64 {
        self.scaled_row_bound(&self.d)
    }

    /// The smallest c with D <= c K as quadratic forms: each contact's damping and stiffness
    /// act on the same normal and tangential relative displacements (see [`Self::forms`]), so
    /// c = max(dn / kn, dt / kt). None where a dashpot has no spring beside it (kt = 0 < dt).
    pub fn damping_over_stiffness(&self) -> Option<f64> {
        let ratio = |d: f64, k: f64| {
            if d == 0.0 {
                Some(0.0)
            } else if k > 0.0 {
                Some(d / k)
            } else {
                None
            }
        };
        Some(ratio(self.law.dn, self.law.kn)?.max(ratio(self.law.dt, self.law.kt)?))
    }

    /// The largest eigenvalue of M^-1/2 A M^-1/2 (A = D or K: `val` on the shared pattern)
    /// from above, tighter than Gershgorin: Lanczos with full reorthogonalisation from a
    /// fixed pseudo-random start, its largest Ritz value plus that Ritz pair's residual
    /// (some eigenvalue lies within the residual of it, and Lanczos finds the top of the
    /// spectrum first), times 1.01, and never above the Gershgorin bound. (On FCC 8^3 at
    /// zeta 0.05, rD 0.5 the damping's is 2.0, against 3.4 from Gershgorin.)
    pub fn top_eigenvalue(&self, val: &[f64]) -> f64 {
        let n = self.n;
        let gershgorin = self.scaled_row_bound(val);
        if n == 0 || gershgorin == 0.0 {
            return gershgorin;
        }
        let s: Vec<f64> = self.mass.iter().map(|m| 1.0 / m.sqrt()).collect();
        let apply = |x: &[f64]| -> Vec<f64> {
            (0..n)
                .into_par_iter()
                .map(|i| {
                    let mut acc = 0.0;
                    for idx in self.col_ptr[i]..self.col_ptr[i + 1] {
                        let r = self.row_idx[idx];
                        acc += val[idx] * s[r] * x[r];
                    }
                    acc * s[i]
                })
                .collect()
        };
        let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
        let steps = 80.min(n);
        let mut q: Vec<Vec<f64>> = Vec::with_capacity(steps + 1);
        let mut v: Vec<f64> = (0..n)
            .map(|i| {
                // a fixed hash in [-0.5, 0.5): reproducible, with every eigenvector in it
                let h = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11;
                h as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let nv = dot(&v, &v).sqrt();
        v.iter_mut().for_each(|x| *x /= nv);
        q.push(v);
        let (mut alpha, mut beta) = (Vec::new(), Vec::new());
        for j in 0..steps {
            let mut w = apply(&q[j]);
            alpha.push(dot(&q[j], &w));
            // full reorthogonalisation, twice
            for _ in 0..2 {
                for qi in &q {
                    let c = dot(qi, &w);
                    w.iter_mut().zip(qi).for_each(|(a, b)| *a -= c * b);
                }
            }
            let b = dot(&w, &w).sqrt();
            beta.push(b);
            if b <= 1e-12 * gershgorin {
                break;
            }
            w.iter_mut().for_each(|x| *x /= b);
            q.push(w);
        }
        let m = alpha.len();
        let t = faer::Mat::<f64>::from_fn(m, m, |i, j| {
            if i == j {
                alpha[i]
            } else if i == j + 1 {
                beta[j]
            } else if j == i + 1 {
                beta[i]
            } else {
                0.0
            }
        });
        let Ok(e) = t.self_adjoint_eigen(faer::Side::Lower) else {
            return gershgorin;
        };
        let top = (0..m)
            .max_by(|&a, &b| e.S()[a].total_cmp(&e.S()[b]))
            .unwrap_or(0);
        let residual = beta[m - 1] * e.U()[(m - 1, top)].abs();
        ((e.S()[top] + residual) * 1.01).min(gershgorin)
    }

    /// Largest absolute row sum of M^-1/2 A M^-1/2 for A with the values `val` on the shared
    /// pattern (a Gershgorin bound on its spectral radius).
    fn scaled_row_bound(&self, val: &[f64]) -> f64 {
        (0..self.n)
            .map(|j| {
                (self.col_ptr[j]..self.col_ptr[j + 1])
                    .map(|idx| {
                        val[idx].abs() / (self.mass[j] * self.mass[self.row_idx[idx]]).sqrt()
                    })
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
    }

    /// Whether K and D annihilate v to rounding: its factor forms below 1e-20 of the largest
    /// contact coefficient times |v|^2 (an exact null vector gives about (eps |v|)^2, the
    /// softest real mode of a large block about 1e-5 |v|^2).
    pub fn is_null_vector(&self, v: &[f64]) -> bool {
        let law = self.law;
        let stiff = law.kn.max(law.kt).max(law.dn).max(law.dt);
        let size: f64 = v.iter().map(|a| a * a).sum();
        let x: Vec<C64> = v.iter().map(|&a| C64::new(a, 0.0)).collect();
        let (fk, fd) = self.forms(&x);
        size > 0.0 && fk + fd <= 1e-20 * stiff * size
    }

    /// v made M-orthogonal to the M-orthonormal `basis` (Gram-Schmidt, twice) and M-normalised;
    /// None if less than `keep` of its 2-norm (in units of sqrt(min M)) remains: v was
    /// (numerically) in the span of the basis.
    pub fn m_orthonormalized(
        &self,
        mut v: Vec<f64>,
        basis: &[Vec<f64>],
        keep: f64,
    ) -> Option<Vec<f64>> {
        let size = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        for _ in 0..2 {
            for t in basis {
                let dot: f64 = (0..self.n).map(|i| v[i] * t[i] * self.mass[i]).sum();
                for i in 0..self.n {
                    v[i] -= dot * t[i];
                }
            }
        }
        let nm: f64 = (0..self.n)
            .map(|i| v[i] * v[i] * self.mass[i])
            .sum::<f64>()
            .sqrt();
        let mn = self
            .mass
            .iter()
            .fold(f64::INFINITY, |a, &b| a.min(b))
            .sqrt();
        (nm > keep * size * mn).then(|| v.iter().map(|a| a / nm).collect())
    }

    /// x^H M x.
    pub fn mass_form(&self, x: &[C64]) -> f64 {
        x.iter()
            .zip(&self.mass)
            .map(|(v, m)| v.norm_sqr() * m)
            .sum()
    }

    /// Degrees of freedom that K does not touch but D does (their column of K is exactly
    /// zero, of D not: every rotation when kt = 0 < dt). Each unit vector e_i is then an exact
    /// root w = 0 of the QEP (Q(0) e_i = K e_i = 0), simple since D e_i != 0; a frictionless,
    /// damped block has three per sphere. (Where D does not touch them either they are
    /// defective double roots, mechanisms, deflated elsewhere.)
    pub fn structural_zeros(&self) -> Vec<usize> {
        (0..self.n)
            .filter(|&c| {
                let r = self.col_ptr[c]..self.col_ptr[c + 1];
                self.k[r.clone()].iter().all(|&v| v == 0.0) && self.d[r].iter().any(|&v| v != 0.0)
            })
            .collect()
    }

    /// Entry (i, i) of the pattern's values `val` (K or D), 0 where the pattern has none.
    pub fn diagonal_entry(&self, val: &[f64], i: usize) -> f64 {
        let r = self.col_ptr[i]..self.col_ptr[i + 1];
        match self.row_idx[r.clone()].binary_search(&i) {
            Ok(p) => val[r.start + p],
            Err(_) => 0.0,
        }
    }

    /// Degrees of freedom that neither K nor D touches (both columns exactly zero: every
    /// rotation when kt = dt = 0). Such a DOF decouples from the QEP, whose row there is
    /// lambda^2 m_i u_i = 0: a defective double root w = 0 with the unit vector e_i.
    pub fn isolated_dofs(&self) -> Vec<usize> {
        (0..self.n)
            .filter(|&c| {
                let r = self.col_ptr[c]..self.col_ptr[c + 1];
                self.k[r.clone()].iter().all(|&v| v == 0.0) && self.d[r].iter().all(|&v| v == 0.0)
            })
            .collect()
    }

    /// The rigid-body modes that K and D annihilate exactly: the three translations (u = e_d
    /// on every sphere) and the three rotations about the centroid (u_p = e x (x_p - c),
    /// R theta_p = e), each kept only if its factor forms vanish to rounding (a periodic axis
    /// admits no rotation that moves along it), M-orthonormalised. Their span is in the null
    /// space of K and D, so each is a defective double root w = 0 of the QEP, which the
    /// Krylov iterations deflate and report exactly.
    pub fn rigid_modes(&self) -> Vec<Vec<f64>> {
        let ns = self.n / 6;
        if ns == 0 {
            return Vec::new();
        }
        let mut c = [0.0; 3];
        for x in &self.positions {
            for i in 0..3 {
                c[i] += x[i] / ns as f64;
            }
        }
        let mut cands: Vec<Vec<f64>> = Vec::with_capacity(6);
        for d in 0..3 {
            cands.push(
                (0..self.n)
                    .map(|i| if i % 6 == d { 1.0 } else { 0.0 })
                    .collect(),
            );
        }
        for d in 0..3 {
            let mut e = [0.0; 3];
            e[d] = 1.0;
            let mut v = vec![0.0; self.n];
            for (p, x) in self.positions.iter().enumerate() {
                let r = [x[0] - c[0], x[1] - c[1], x[2] - c[2]];
                let u = [
                    e[1] * r[2] - e[2] * r[1],
                    e[2] * r[0] - e[0] * r[2],
                    e[0] * r[1] - e[1] * r[0],
                ];
                v[6 * p..6 * p + 3].copy_from_slice(&u);
                v[6 * p + 3..6 * p + 6].copy_from_slice(&e);
            }
            cands.push(v);
        }
        let mut out: Vec<Vec<f64>> = Vec::new();
        for v in cands.into_iter().filter(|v| self.is_null_vector(v)) {
            if let Some(v) = self.m_orthonormalized(v, &out, 1e-8) {
                out.push(v);
            }
        }
        out
    }

    /// Neighbour spheres of sphere p (itself included), from the pattern.
    pub fn sphere_neighbours(&self, p: usize) -> impl Iterator<Item = usize> + '_ {
        let col = 6 * p;
        self.row_idx[self.col_ptr[col]..self.col_ptr[col + 1]]
            .iter()
            .step_by(6)
            .map(|r| r / 6)
    }

    /// Stored entries of the K/D pattern.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    fn symbolic(&self) -> SymbolicSparseColMat<usize> {
        SymbolicSparseColMat::new_checked(
            self.n,
            self.n,
            self.col_ptr.clone(),
            None,
            self.row_idx.clone(),
        )
    }

    /// K as a faer sparse matrix.
    pub fn stiffness(&self) -> SparseColMat<usize, f64> {
        SparseColMat::new(self.symbolic(), self.k.clone())
    }

    /// D as a faer sparse matrix.
    pub fn damping(&self) -> SparseColMat<usize, f64> {
        SparseColMat::new(self.symbolic(), self.d.clone())
    }

    /// Values of a K + b D + c M on the pattern (the diagonal is always stored).
    fn combine<T: Copy + Send + Sync>(
        &self,
        f: impl Fn(f64, f64, Option<f64>) -> T + Sync,
    ) -> Vec<T> {
        (0..self.n)
            .into_par_iter()
            .flat_map_iter(|j| {
                let r = self.col_ptr[j]..self.col_ptr[j + 1];
                let f = &f;
                r.map(move |idx| {
                    let i = self.row_idx[idx];
                    f(
                        self.k[idx],
                        self.d[idx],
                        if i == j { Some(self.mass[j]) } else { None },
                    )
                })
            })
            .collect()
    }

    /// Q(s) = s^2 M + s D + K (complex) on the shared pattern.
    pub fn pencil(&self, s: C64) -> SparseColMat<usize, faer::c64> {
        self.on_pattern(self.pencil_values(s))
    }

    /// The values of [`Matrices::pencil`] alone, in the order of the shared pattern (what a
    /// factorisation over that pattern needs: a faer matrix would copy the row indices, 8
    /// bytes per entry, 90 MB on the FCC 10^3 block, alive through the factorisation).
    pub fn pencil_values(&self, s: C64) -> Vec<faer::c64> {
        let s2 = s * s;
        self.combine(|k, d, m| {
            let v = C64::new(k, 0.0) + s * d + s2 * m.unwrap_or(0.0);
            faer::c64::new(v.re, v.im)
        })
    }

    /// K - sigma M (real) on the shared pattern.
    pub fn shifted_stiffness(&self, sigma: f64) -> SparseColMat<usize, f64> {
        self.on_pattern(self.shifted_stiffness_values(sigma))
    }

    /// The values of [`Matrices::shifted_stiffness`] alone (see [`Matrices::pencil_values`]).
    pub fn shifted_stiffness_values(&self, sigma: f64) -> Vec<f64> {
        self.combine(|k, _, m| k - sigma * m.unwrap_or(0.0))
    }

    /// A faer matrix of the shared pattern with the given values.
    pub fn on_pattern<T: Copy>(&self, val: Vec<T>) -> SparseColMat<usize, T> {
        assert_eq!(val.len(), self.nnz(), "one value per stored entry");
        SparseColMat::new(self.symbolic(), val)
    }

    /// y = A x for the symmetric pattern matrix with values `val` (row i = column i).
    pub fn apply_sym(&self, val: &[f64], x: &[C64], y: &mut [C64]) {
        y.par_iter_mut().enumerate().for_each(|(i, yi)| {
            let mut acc = C64::new(0.0, 0.0);
            for idx in self.col_ptr[i]..self.col_ptr[i + 1] {
                acc += x[self.row_idx[idx]] * val[idx];
            }
            *yi = acc;
        });
    }

    /// Q(lambda) x = lambda^2 M x + lambda D x + K x.
    pub fn apply_pencil(&self, lambda: C64, x: &[C64]) -> Vec<C64> {
        let l2 = lambda * lambda;
        let mut out = vec![C64::new(0.0, 0.0); self.n];
        out.par_iter_mut().enumerate().for_each(|(i, yi)| {
            let mut acc = x[i] * (l2 * self.mass[i]);
            for idx in self.col_ptr[i]..self.col_ptr[i + 1] {
                let xv = x[self.row_idx[idx]];
                acc += xv * (lambda * self.d[idx]) + xv * self.k[idx];
            }
            *yi = acc;
        });
        out
    }

    /// Frobenius norms (||M||, ||D||, ||K||) for backward errors.
    pub fn norms(&self) -> (f64, f64, f64) {
        let f = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        (f(&self.mass), f(&self.d), f(&self.k))
    }

    /// Backward error of an approximate eigenpair (w, x) of the QEP, lambda = j w:
    /// eta = ||Q(lambda) x|| / ((|lambda|^2 ||M|| + |lambda| ||D|| + ||K||) ||x||).
    pub fn backward_error(&self, omega: C64, x: &[C64]) -> f64 {
        let lambda = crate::qep::lambda_from_omega(omega);
        let r = self.apply_pencil(lambda, x);
        let (nm, nd, nk) = self.norms();
        let nr = r.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
        let nx = x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
        let a = lambda.norm();
        let den = (a * a * nm + a * nd + nk) * nx;
        if nr == 0.0 {
            0.0
        } else {
            nr / den
        }
    }

    /// Dense copies (K, D) row-major, for small blocks (tests, dense path).
    pub fn dense(&self) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let mut k = vec![vec![0.0; self.n]; self.n];
        let mut d = vec![vec![0.0; self.n]; self.n];
        for j in 0..self.n {
            for idx in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[idx];
                k[i][j] += self.k[idx];
                d[i][j] += self.d[idx];
            }
        }
        (k, d)
    }
}
