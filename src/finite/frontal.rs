//! A multifrontal sparse LU of the block's matrices (Q(s) = s^2 M + s D + K, or K - sigma M),
//! ordered by a nested dissection of the block's own contact graph.
//!
//! faer's sparse LU orders columns with COLAMD and bounds the factor by the pattern of
//! A^T A; on these 3-D contact graphs that fills badly (an FCC 8^3 periodic block: 10 s, 1.9 GB).
//! The matrices here have a symmetric pattern of 6x6 sphere blocks, so the factorisation works
//! on spheres: recursive coordinate bisection of the sphere graph (the separator is the layer
//! of one half that touches the other, which for a periodic axis includes the wrap-around
//! layer), fronts assembled from the 6x6 blocks and the children's update matrices
//! (extend-add), and a dense LU with partial pivoting inside each front's pivot block
//! (F11 = P L U; X = F11^-1 F12; update F22 - F21 X). The matrices are symmetric (complex
//! symmetric for Q(s)), so the update is computed as its lower triangle only and the factor
//! keeps X alone (F21 F11^-1 = X^T): half the off-diagonal storage of an LU. Solves with many
//! right-hand sides run as dense matrix products per front.

use crate::finite::assemble::Matrices;
use faer::linalg::matmul::triangular::BlockStructure;
use faer::linalg::solvers::{PartialPivLu, Solve};
use faer::traits::ComplexField;
use faer::{Mat, MatMut};

/// Nested-dissection tree over spheres.
#[derive(Debug, Clone)]
pub struct Ordering {
    /// Tree nodes in postorder (children before parents); each holds its own spheres.
    nodes: Vec<NodeSym>,
}

#[derive(Debug, Clone)]
struct NodeSym {
    own: Vec<usize>,
    children: Vec<usize>,
    /// Later spheres coupled to this node's subtree (sorted by elimination position).
    bnd: Vec<usize>,
}

fn nd_recurse(
    verts: Vec<usize>,
    adj: &[Vec<usize>],
    coords: &[[i64; 3]],
    leaf: usize,
    mark: &mut [u32],
    stamp: &mut u32,
    nodes: &mut Vec<NodeSym>,
) -> usize {
    if verts.len() <= leaf {
        nodes.push(NodeSym {
            own: verts,
            children: vec![],
            bnd: vec![],
        });
        return nodes.len() - 1;
    }
    // axis of largest extent
    let mut best = (0usize, -1i64);
    for ax in 0..3 {
        let (mut lo, mut hi) = (i64::MAX, i64::MIN);
        for &v in &verts {
            lo = lo.min(coords[v][ax]);
            hi = hi.max(coords[v][ax]);
        }
        if hi - lo > best.1 {
            best = (ax, hi - lo);
        }
    }
    let ax = best.0;
    let mut sorted = verts;
    sorted.sort_by_key(|&v| (coords[v][ax], v));
    let mid = coords[sorted[sorted.len() / 2]][ax];
    // A: coordinate < mid, B: >= mid
    *stamp += 2;
    let (ma, mb) = (*stamp - 1, *stamp);
    let mut a = Vec::new();
    let mut b = Vec::new();
    for &v in &sorted {
        if coords[v][ax] < mid {
            mark[v] = ma;
            a.push(v);
        } else {
            mark[v] = mb;
            b.push(v);
        }
    }
    if a.is_empty() || b.is_empty() {
        nodes.push(NodeSym {
            own: sorted,
            children: vec![],
            bnd: vec![],
        });
        return nodes.len() - 1;
    }
    // separator: the side's vertices adjacent to the other side (take the smaller)
    let touch = |side: &[usize], other: u32| -> Vec<usize> {
        side.iter()
            .copied()
            .filter(|&v| adj[v].iter().any(|&u| mark[u] == other))
            .collect()
    };
    let sa = touch(&a, mb);
    let sb = touch(&b, ma);
    let (sep, a, b) = if sa.len() <= sb.len() {
        let s: std::collections::HashSet<usize> = sa.iter().copied().collect();
        (sa, a.into_iter().filter(|v| !s.contains(v)).collect(), b)
    } else {
        let s: std::collections::HashSet<usize> = sb.iter().copied().collect();
        (
            sb,
            a,
            b.into_iter().filter(|v| !s.contains(v)).collect::<Vec<_>>(),
        )
    };
    let mut children = Vec::new();
    for part in [a, b] {
        if !part.is_empty() {
            children.push(nd_recurse(part, adj, coords, leaf, mark, stamp, nodes));
        }
    }
    nodes.push(NodeSym {
        own: sep,
        children,
        bnd: vec![],
    });
    nodes.len() - 1
}

impl Ordering {
    /// Nested dissection of the block's sphere graph with leaves of at most `leaf` spheres.
    pub fn nested_dissection(mat: &Matrices, leaf: usize) -> Self {
        let ns = mat.n / 6;
        let adj: Vec<Vec<usize>> = (0..ns)
            .map(|p| mat.sphere_neighbours(p).filter(|&q| q != p).collect())
            .collect();
        let mut nodes = Vec::new();
        let mut mark = vec![0u32; ns];
        let mut stamp = 0u32;
        nd_recurse(
            (0..ns).collect(),
            &adj,
            &mat.sites,
            leaf.max(1),
            &mut mark,
            &mut stamp,
            &mut nodes,
        );
        // elimination positions (postorder = push order)
        let mut pos = vec![0usize; ns];
        let mut p = 0;
        for nd in &nodes {
            for &v in &nd.own {
                pos[v] = p;
                p += 1;
            }
        }
        // boundaries bottom-up
        for i in 0..nodes.len() {
            let last = nodes[i].own.iter().map(|&v| pos[v]).max();
            let mut set: Vec<usize> = Vec::new();
            for &v in &nodes[i].own {
                set.extend(adj[v].iter().copied());
            }
            for &c in &nodes[i].children.clone() {
                set.extend(nodes[c].bnd.iter().copied());
            }
            let cut = last.unwrap_or_else(|| {
                // empty separator: everything after the children
                nodes[i]
                    .children
                    .iter()
                    .flat_map(|&c| nodes[c].own.iter().map(|&v| pos[v]))
                    .max()
                    .unwrap_or(0)
            });
            set.retain(|&u| pos[u] > cut);
            set.sort_unstable_by_key(|&u| pos[u]);
            set.dedup();
            nodes[i].bnd = set;
        }
        Self { nodes }
    }

    /// Predicted real floating-point operations of a complex factorisation.
    pub fn flops(&self) -> f64 {
        self.nodes
            .iter()
            .map(|n| {
                let (a, b) = (6.0 * n.own.len() as f64, 6.0 * n.bnd.len() as f64);
                8.0 * (2.0 * a * a * a / 3.0 + 2.0 * a * a * b + a * b * b)
            })
            .sum()
    }

    /// (own, boundary) sizes in spheres of the fronts, postorder.
    pub fn front_sizes(&self) -> Vec<(usize, usize)> {
        self.nodes
            .iter()
            .map(|n| (n.own.len(), n.bnd.len()))
            .collect()
    }

    /// Predicted factor entries (for reports).
    pub fn factor_entries(&self) -> usize {
        self.nodes
            .iter()
            .map(|n| {
                let (a, b) = (6 * n.own.len(), 6 * n.bnd.len());
                a * a + a * b
            })
            .sum()
    }
}

struct NodeNum<T: ComplexField> {
    lu: Option<PartialPivLu<T>>,
    /// X = F11^-1 F12. The matrix is symmetric (complex symmetric, not Hermitian), so
    /// F21 F11^-1 = X^T and F21 need not be kept.
    x: Mat<T>,
}

/// The numeric factorisation.
pub struct FrontalLu<T: ComplexField> {
    ord: Ordering,
    nums: Vec<NodeNum<T>>,
    n: usize,
}

/// Error when a front's pivot block is singular.
#[derive(Debug, Clone)]
pub struct Singular;

impl<T: ComplexField + Copy> FrontalLu<T> {
    /// Factorises the matrix with the block pattern of `mat` and values `val` (on that
    /// pattern, symmetric).
    pub fn factor(ord: &Ordering, mat: &Matrices, val: &[T]) -> Result<Self, Singular> {
        let n = mat.n;
        let ns = n / 6;
        // local index map, reset per node
        let mut loc = vec![usize::MAX; ns];
        let mut updates: Vec<Option<Mat<T>>> = (0..ord.nodes.len()).map(|_| None).collect();
        let mut nums = Vec::with_capacity(ord.nodes.len());
        for (i, nd) in ord.nodes.iter().enumerate() {
            let no = nd.own.len();
            let f = 6 * (no + nd.bnd.len());
            for (l, &v) in nd.own.iter().chain(nd.bnd.iter()).enumerate() {
                loc[v] = l;
            }
            let mut fm = Mat::<T>::zeros(f, f);
            // original entries: columns of own spheres (all rows inside the front), and the
            // mirrored rows (own rows, bnd columns)
            for (lp, &p) in nd.own.iter().enumerate() {
                for cj in 0..6 {
                    let col = 6 * p + cj;
                    for idx in mat.col_ptr[col]..mat.col_ptr[col + 1] {
                        let r = mat.row_idx[idx];
                        let q = r / 6;
                        let lq = loc[q];
                        if lq == usize::MAX {
                            continue;
                        }
                        let (fr, fc) = (6 * lq + r % 6, 6 * lp + cj);
                        fm[(fr, fc)] = val[idx];
                        if lq >= no {
                            fm[(fc, fr)] = val[idx];
                        }
                    }
                }
            }
            // extend-add of the children's updates
            for &c in &nd.children {
                if let Some(u) = updates[c].take() {
                    let cb = &ord.nodes[c].bnd;
                    let map: Vec<usize> = cb
                        .iter()
                        .flat_map(|&v| (0..6).map(move |k| (v, k)))
                        .map(|(v, k)| 6 * loc[v] + k)
                        .collect();
                    // the update is symmetric and only its lower triangle was computed
                    for (cj, &gj) in map.iter().enumerate() {
                        let ucol = u.col_as_slice(cj);
                        for (ci, &gi) in map.iter().enumerate().skip(cj) {
                            let uv = ucol[ci];
                            let v = fm[(gi, gj)] + uv;
                            fm[(gi, gj)] = v;
                            if ci != cj {
                                let v = fm[(gj, gi)] + uv;
                                fm[(gj, gi)] = v;
                            }
                        }
                    }
                }
            }
            for &v in nd.own.iter().chain(nd.bnd.iter()) {
                loc[v] = usize::MAX;
            }
            let a = 6 * no;
            let b = f - a;
            if a == 0 {
                updates[i] = Some(fm);
                nums.push(NodeNum {
                    lu: None,
                    x: Mat::zeros(0, b),
                });
                continue;
            }
            let f11 = fm.as_ref().submatrix(0, 0, a, a);
            let lu = f11.partial_piv_lu();
            // a zero or non-finite pivot makes the solve blow up: checked by the caller
            let mut x = fm.as_ref().submatrix(0, a, a, b).to_owned();
            if b > 0 {
                lu.solve_in_place(x.as_mut());
            }
            if b > 0 {
                // U = F22 - F21 X, lower triangle only (U is symmetric)
                let mut u = fm.as_ref().submatrix(a, a, b, b).to_owned();
                faer::linalg::matmul::triangular::matmul(
                    u.as_mut(),
                    BlockStructure::TriangularLower,
                    faer::Accum::Add,
                    fm.as_ref().submatrix(a, 0, b, a),
                    BlockStructure::Rectangular,
                    x.as_ref(),
                    BlockStructure::Rectangular,
                    -T::one_impl(),
                    faer::get_global_parallelism(),
                );
                updates[i] = Some(u);
            }
            drop(fm);
            nums.push(NodeNum { lu: Some(lu), x });
        }
        Ok(Self {
            ord: ord.clone(),
            nums,
            n,
        })
    }

    /// Solves A X = B in place (B: n x r).
    pub fn solve_in_place(&self, mut rhs: MatMut<'_, T>) {
        let r = rhs.ncols();
        let n = self.n;
        // row-major work copy: sphere v's 6 rows for all columns are contiguous
        let mut w: Vec<T> = Vec::with_capacity(n * r);
        for i in 0..n {
            for j in 0..r {
                w.push(rhs[(i, j)]);
            }
        }
        let gather = |v: &[usize], w: &[T]| -> Mat<T> {
            let mut m = Mat::<T>::zeros(6 * v.len(), r);
            for (i, &s) in v.iter().enumerate() {
                let src = &w[6 * s * r..6 * s * r + 6 * r];
                for k in 0..6 {
                    for j in 0..r {
                        m[(6 * i + k, j)] = src[k * r + j];
                    }
                }
            }
            m
        };
        // forward
        for (nd, num) in self.ord.nodes.iter().zip(&self.nums) {
            let Some(lu) = &num.lu else { continue };
            let b1 = gather(&nd.own, &w);
            let mut z = b1.clone();
            lu.solve_in_place(z.as_mut());
            for (i, &v) in nd.own.iter().enumerate() {
                let dst = &mut w[6 * v * r..6 * v * r + 6 * r];
                for k in 0..6 {
                    for j in 0..r {
                        dst[k * r + j] = z[(6 * i + k, j)];
                    }
                }
            }
            if !nd.bnd.is_empty() {
                // F21 F11^-1 b1 = X^T b1
                let upd = num.x.transpose() * &b1;
                for (i, &v) in nd.bnd.iter().enumerate() {
                    let dst = &mut w[6 * v * r..6 * v * r + 6 * r];
                    for k in 0..6 {
                        for j in 0..r {
                            dst[k * r + j] = dst[k * r + j] - upd[(6 * i + k, j)];
                        }
                    }
                }
            }
        }
        // backward
        for (nd, num) in self.ord.nodes.iter().zip(&self.nums).rev() {
            if num.lu.is_none() || nd.bnd.is_empty() {
                continue;
            }
            let xb = gather(&nd.bnd, &w);
            let corr = &num.x * &xb;
            for (i, &v) in nd.own.iter().enumerate() {
                let dst = &mut w[6 * v * r..6 * v * r + 6 * r];
                for k in 0..6 {
                    for j in 0..r {
                        dst[k * r + j] = dst[k * r + j] - corr[(6 * i + k, j)];
                    }
                }
            }
        }
        for i in 0..n {
            for j in 0..r {
                rhs[(i, j)] = w[i * r + j];
            }
        }
    }

    /// Stored entries of the factor.
    pub fn entries(&self) -> usize {
        self.ord.factor_entries()
    }

    pub fn dim(&self) -> usize {
        self.n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::finite::{Block, Boundary};
    use crate::model::{ContactLaw, Lattice, Model};
    use faer::c64;

    #[test]
    fn frontal_solve_matches_the_matrix() {
        for (l, bd) in [
            (Lattice::fcc(), Boundary::Periodic),
            (Lattice::bcc(), Boundary::Free),
            (Lattice::sc(), Boundary::Periodic),
        ] {
            let m = Model::new(
                l.clone(),
                ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
                0.4,
            )
            .unwrap();
            let b = Block::uniform(&l, [3, 4, 2], bd).unwrap();
            let mat = Matrices::assemble(&b, &m);
            let s = num_complex::Complex64::new(0.01, 1.1);
            let q = mat.pencil(s);
            for leaf in [1, 8, 1000] {
                let ord = Ordering::nested_dissection(&mat, leaf);
                let lu = FrontalLu::factor(&ord, &mat, q.val()).unwrap();
                let rhs = Mat::<c64>::from_fn(mat.n, 3, |i, j| {
                    c64::new(((i * 7 + j) % 11) as f64 - 5.0, ((i + 3 * j) % 5) as f64)
                });
                let mut x = rhs.clone();
                lu.solve_in_place(x.as_mut());
                for j in 0..3 {
                    let xs: Vec<num_complex::Complex64> = (0..mat.n)
                        .map(|i| num_complex::Complex64::new(x[(i, j)].re, x[(i, j)].im))
                        .collect();
                    let y = mat.apply_pencil(s, &xs);
                    let err: f64 = (0..mat.n)
                        .map(|i| {
                            (y[i] - num_complex::Complex64::new(rhs[(i, j)].re, rhs[(i, j)].im))
                                .norm()
                        })
                        .fold(0.0, f64::max);
                    assert!(err < 1e-10, "{:?} leaf {leaf}: residual {err:e}", l.kind());
                }
            }
        }
    }
}
