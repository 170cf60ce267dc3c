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
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::traits::ComplexField;
use faer::{Mat, MatMut, MatRef, Par};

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

/// One front's factor.
enum NodeNum<T: ComplexField> {
    /// No pivots (an empty separator): the children's updates pass through.
    Empty,
    /// Unpivoted LDL^T of the front's pivot columns: `l` is f x a, rows 0..a hold L11 (unit
    /// lower, D on the diagonal), rows a..f hold L21. Q(s) is complex symmetric with a
    /// positive semidefinite imaginary part (the damping), where symmetric elimination
    /// without pivoting is stable; half the flops and the storage of an LU.
    Ldl { l: Mat<T> },
    /// Partial-pivoting LU of F11 and X = F11^-1 F12 (F21 F11^-1 = X^T by symmetry): the
    /// fallback when LDL^T meets a zero pivot or large multipliers (e.g. indefinite real
    /// K - sigma M).
    Lu { lu: PartialPivLu<T>, x: Mat<T> },
}

/// The numeric factorisation.
pub struct FrontalLu<T: ComplexField> {
    ord: Ordering,
    nums: Vec<NodeNum<T>>,
    n: usize,
    stored: usize,
    lu_fronts: usize,
}

/// Error when a front's pivot block is singular.
#[derive(Debug, Clone)]
pub struct Singular;

/// Largest multiplier |L_ij| accepted from the unpivoted LDL^T before the front is redone
/// with partial pivoting (Bunch-Kaufman bounds it by 2.6; growth this size still leaves
/// ~1e-13 relative accuracy).
const LDL_GROWTH: f64 = 1e3;

/// Columns at which the recursive LDL^T switches to column-by-column elimination.
const LDL_BASE: usize = 32;

fn neg_one<T: ComplexField>() -> T {
    -T::one_impl()
}

/// In-place unpivoted LDL^T of the m x c panel `p` (m >= c; the top c x c block is the
/// diagonal block, its lower triangle used). Recursive on columns so that the work is in
/// large matrix products. Fails on a zero or non-finite pivot.
fn ldl_panel<T: ComplexField + Copy>(mut p: MatMut<'_, T>, par: Par) -> Result<(), Singular> {
    let (m, c) = (p.nrows(), p.ncols());
    if c <= LDL_BASE {
        let mut w = Mat::<T>::zeros(c, 1);
        for k in 0..c {
            if k > 0 {
                // column k -= L[k.., 0..k] (D l_k)
                for j in 0..k {
                    w[(j, 0)] = p[(j, j)] * p[(k, j)];
                }
                let (left, mut right) = p.rb_mut().split_at_col_mut(k);
                faer::linalg::matmul::matmul(
                    right.rb_mut().submatrix_mut(k, 0, m - k, 1),
                    faer::Accum::Add,
                    left.rb().submatrix(k, 0, m - k, k),
                    w.as_ref().subrows(0, k),
                    neg_one::<T>(),
                    Par::Seq,
                );
            }
            let d = p[(k, k)];
            if !T::is_finite_impl(&d) || T::abs_impl(&d) == T::Real::zero_impl() {
                return Err(Singular);
            }
            let inv = T::recip_impl(&d);
            for i in k + 1..m {
                p[(i, k)] = p[(i, k)] * inv;
            }
        }
        return Ok(());
    }
    let c1 = c / 2;
    let c2 = c - c1;
    ldl_panel(p.rb_mut().subcols_mut(0, c1), par)?;
    {
        let (left, right) = p.rb_mut().split_at_col_mut(c1);
        let w = Mat::<T>::from_fn(c2, c1, |i, j| left[(c1 + i, j)] * left[(j, j)]);
        let below = left.rb().subrows(c1, m - c1);
        let (top, bot) = right.subrows_mut(c1, m - c1).split_at_row_mut(c2);
        faer::linalg::matmul::triangular::matmul(
            top,
            BlockStructure::TriangularLower,
            faer::Accum::Add,
            below.subrows(0, c2),
            BlockStructure::Rectangular,
            w.transpose(),
            BlockStructure::Rectangular,
            neg_one::<T>(),
            par,
        );
        if m > c {
            faer::linalg::matmul::matmul(
                bot,
                faer::Accum::Add,
                below.subrows(c2, m - c),
                w.transpose(),
                neg_one::<T>(),
                par,
            );
        }
    }
    ldl_panel(p.submatrix_mut(c1, c1, m - c1, c2), par)
}

impl<T: ComplexField + Copy> FrontalLu<T> {
    /// Assembles front `i`: the f x a panel [F11; F21] (lower triangle of F11) and the
    /// b x b F22 (lower triangle), from the original entries of the own columns and the
    /// children's update matrices (extend-add). `loc` maps spheres to front positions.
    fn assemble(
        ord: &Ordering,
        i: usize,
        mat: &Matrices,
        val: &[T],
        updates: &[Option<Mat<T>>],
        loc: &[usize],
    ) -> (Mat<T>, Mat<T>) {
        let nd = &ord.nodes[i];
        let a = 6 * nd.own.len();
        let b = 6 * nd.bnd.len();
        let f = a + b;
        let mut p = Mat::<T>::zeros(f, a);
        let mut f22 = Mat::<T>::zeros(b, b);
        for (lp, &sp) in nd.own.iter().enumerate() {
            for cj in 0..6 {
                let col = 6 * sp + cj;
                let fc = 6 * lp + cj;
                let dst = p.col_as_slice_mut(fc);
                for idx in mat.col_ptr[col]..mat.col_ptr[col + 1] {
                    let r = mat.row_idx[idx];
                    let lq = loc[r / 6];
                    if lq == usize::MAX {
                        continue;
                    }
                    let fr = 6 * lq + r % 6;
                    if fr >= fc {
                        dst[fr] = val[idx];
                    }
                }
            }
        }
        for &c in &ord.nodes[i].children {
            let Some(u) = &updates[c] else { continue };
            let cb = &ord.nodes[c].bnd;
            let cm: Vec<usize> = cb.iter().map(|&v| 6 * loc[v]).collect();
            for (kj, &gj0) in cm.iter().enumerate() {
                for cjj in 0..6 {
                    let cj = 6 * kj + cjj;
                    let gj = gj0 + cjj;
                    let src = u.col_as_slice(cj);
                    let (dst, off) = if gj < a {
                        (p.col_as_slice_mut(gj), 0)
                    } else {
                        (f22.col_as_slice_mut(gj - a), a)
                    };
                    // the diagonal 6x6 block: rows from the diagonal down
                    for t in cjj..6 {
                        let v = dst[gj0 - off + t] + src[6 * kj + t];
                        dst[gj0 - off + t] = v;
                    }
                    for (ki, &gi0) in cm.iter().enumerate().skip(kj + 1) {
                        let s = &src[6 * ki..6 * ki + 6];
                        let d = &mut dst[gi0 - off..gi0 - off + 6];
                        for t in 0..6 {
                            d[t] = d[t] + s[t];
                        }
                    }
                }
            }
        }
        (p, f22)
    }

    /// Factorises the matrix with the block pattern of `mat` and values `val` (on that
    /// pattern, symmetric).
    pub fn factor(ord: &Ordering, mat: &Matrices, val: &[T]) -> Result<Self, Singular> {
        Self::factor_with(ord, mat, val, LDL_GROWTH)
    }

    /// [`Self::factor`] with the multiplier bound of the LDL^T (0: every front by LU).
    fn factor_with(
        ord: &Ordering,
        mat: &Matrices,
        val: &[T],
        growth: f64,
    ) -> Result<Self, Singular> {
        let n = mat.n;
        let ns = n / 6;
        let par = faer::get_global_parallelism();
        let mut loc = vec![usize::MAX; ns];
        let mut updates: Vec<Option<Mat<T>>> = (0..ord.nodes.len()).map(|_| None).collect();
        let mut nums = Vec::with_capacity(ord.nodes.len());
        let mut stored = 0usize;
        let mut lu_fronts = 0usize;
        for (i, nd) in ord.nodes.iter().enumerate() {
            let a = 6 * nd.own.len();
            let b = 6 * nd.bnd.len();
            for (l, &v) in nd.own.iter().chain(nd.bnd.iter()).enumerate() {
                loc[v] = l;
            }
            let (mut p, mut f22) = Self::assemble(ord, i, mat, val, &updates, &loc);
            let num = if a == 0 {
                NodeNum::Empty
            } else {
                let lim = T::Real::from_f64_impl(growth);
                let ok = growth > 0.0
                    && ldl_panel(p.as_mut(), par).is_ok()
                    && (0..a).all(|j| {
                        p.col_as_slice(j)[j + 1..]
                            .iter()
                            .all(|v| T::abs_impl(v) <= lim)
                    });
                if ok {
                    if b > 0 {
                        // F22 -= L21 D L21^T (lower triangle)
                        let w = Mat::<T>::from_fn(b, a, |r, j| p[(a + r, j)] * p[(j, j)]);
                        faer::linalg::matmul::triangular::matmul(
                            f22.as_mut(),
                            BlockStructure::TriangularLower,
                            faer::Accum::Add,
                            p.as_ref().subrows(a, b),
                            BlockStructure::Rectangular,
                            w.transpose(),
                            BlockStructure::Rectangular,
                            neg_one::<T>(),
                            par,
                        );
                    }
                    stored += p.nrows() * a - a * (a - 1) / 2;
                    NodeNum::Ldl { l: p }
                } else {
                    drop(p);
                    let (p0, f0) = Self::assemble(ord, i, mat, val, &updates, &loc);
                    f22 = f0;
                    let f11 = Mat::<T>::from_fn(
                        a,
                        a,
                        |r, c| {
                            if r >= c {
                                p0[(r, c)]
                            } else {
                                p0[(c, r)]
                            }
                        },
                    );
                    let lu = f11.partial_piv_lu();
                    drop(f11);
                    let mut x = p0.as_ref().subrows(a, b).transpose().to_owned();
                    if b > 0 {
                        lu.solve_in_place(x.as_mut());
                        faer::linalg::matmul::triangular::matmul(
                            f22.as_mut(),
                            BlockStructure::TriangularLower,
                            faer::Accum::Add,
                            p0.as_ref().subrows(a, b),
                            BlockStructure::Rectangular,
                            x.as_ref(),
                            BlockStructure::Rectangular,
                            neg_one::<T>(),
                            par,
                        );
                    }
                    lu_fronts += 1;
                    stored += a * a + a * b;
                    NodeNum::Lu { lu, x }
                }
            };
            for &c in &nd.children {
                updates[c] = None;
            }
            for &v in nd.own.iter().chain(nd.bnd.iter()) {
                loc[v] = usize::MAX;
            }
            if b > 0 {
                updates[i] = Some(f22);
            }
            nums.push(num);
        }
        Ok(Self {
            ord: ord.clone(),
            nums,
            n,
            stored,
            lu_fronts,
        })
    }

    /// Solves A X = B in place (B: n x r): forward elimination up the tree, backward
    /// substitution down it, each front's work as dense products on all r columns.
    pub fn solve_in_place(&self, mut rhs: MatMut<'_, T>) {
        let r = rhs.ncols();
        if r == 0 {
            return;
        }
        let mut work = Mat::<T>::zeros(self.n, r);
        work.copy_from(rhs.rb());
        let par = faer::get_global_parallelism();
        let amax = self
            .ord
            .nodes
            .iter()
            .map(|n| 6 * n.own.len())
            .max()
            .unwrap_or(0);
        let bmax = self
            .ord
            .nodes
            .iter()
            .map(|n| 6 * n.bnd.len())
            .max()
            .unwrap_or(0);
        let mut buf1 = vec![T::zero_impl(); amax * r];
        let mut buf2 = vec![T::zero_impl(); bmax * r];
        let gather = |w: &Mat<T>, sph: &[usize], dst: &mut [T]| {
            let len = 6 * sph.len();
            for j in 0..r {
                let col = w.col_as_slice(j);
                let d = &mut dst[j * len..(j + 1) * len];
                for (i, &s) in sph.iter().enumerate() {
                    d[6 * i..6 * i + 6].copy_from_slice(&col[6 * s..6 * s + 6]);
                }
            }
        };
        let scatter = |w: &mut Mat<T>, sph: &[usize], src: &[T], sub: bool| {
            let len = 6 * sph.len();
            for j in 0..r {
                let col = w.col_as_slice_mut(j);
                let s = &src[j * len..(j + 1) * len];
                for (i, &v) in sph.iter().enumerate() {
                    let d = &mut col[6 * v..6 * v + 6];
                    if sub {
                        for t in 0..6 {
                            d[t] = d[t] - s[6 * i + t];
                        }
                    } else {
                        d.copy_from_slice(&s[6 * i..6 * i + 6]);
                    }
                }
            }
        };
        // forward
        for (nd, num) in self.ord.nodes.iter().zip(&self.nums) {
            let (a, b) = (6 * nd.own.len(), 6 * nd.bnd.len());
            let b1 = &mut buf1[..a * r];
            let b2 = &mut buf2[..b * r];
            match num {
                NodeNum::Empty => continue,
                NodeNum::Ldl { l } => {
                    gather(&work, &nd.own, b1);
                    let mut y = MatMut::from_column_major_slice_mut(b1, a, r);
                    faer::linalg::triangular_solve::solve_unit_lower_triangular_in_place(
                        l.as_ref().subrows(0, a),
                        y.rb_mut(),
                        par,
                    );
                    if b > 0 {
                        let mut u = MatMut::from_column_major_slice_mut(b2, b, r);
                        faer::linalg::matmul::matmul(
                            u.rb_mut(),
                            faer::Accum::Replace,
                            l.as_ref().subrows(a, b),
                            y.rb(),
                            T::one_impl(),
                            par,
                        );
                        scatter(&mut work, &nd.bnd, b2, true);
                    }
                    let mut y = MatMut::from_column_major_slice_mut(&mut buf1[..a * r], a, r);
                    for k in 0..a {
                        let inv = T::recip_impl(&l[(k, k)]);
                        for j in 0..r {
                            y[(k, j)] = y[(k, j)] * inv;
                        }
                    }
                    scatter(&mut work, &nd.own, &buf1[..a * r], false);
                }
                NodeNum::Lu { lu, x } => {
                    gather(&work, &nd.own, b1);
                    if b > 0 {
                        // F21 F11^-1 b1 = X^T b1
                        let mut u = MatMut::from_column_major_slice_mut(b2, b, r);
                        faer::linalg::matmul::matmul(
                            u.rb_mut(),
                            faer::Accum::Replace,
                            x.transpose(),
                            MatRef::from_column_major_slice(b1, a, r),
                            T::one_impl(),
                            par,
                        );
                        scatter(&mut work, &nd.bnd, b2, true);
                    }
                    lu.solve_in_place(MatMut::from_column_major_slice_mut(b1, a, r));
                    scatter(&mut work, &nd.own, b1, false);
                }
            }
        }
        // backward
        for (nd, num) in self.ord.nodes.iter().zip(&self.nums).rev() {
            let (a, b) = (6 * nd.own.len(), 6 * nd.bnd.len());
            let b1 = &mut buf1[..a * r];
            let b2 = &mut buf2[..b * r];
            match num {
                NodeNum::Empty => continue,
                NodeNum::Ldl { l } => {
                    gather(&work, &nd.own, b1);
                    let mut z = MatMut::from_column_major_slice_mut(b1, a, r);
                    if b > 0 {
                        gather(&work, &nd.bnd, b2);
                        faer::linalg::matmul::matmul(
                            z.rb_mut(),
                            faer::Accum::Add,
                            l.as_ref().subrows(a, b).transpose(),
                            MatRef::from_column_major_slice(b2, b, r),
                            neg_one::<T>(),
                            par,
                        );
                    }
                    faer::linalg::triangular_solve::solve_unit_upper_triangular_in_place(
                        l.as_ref().subrows(0, a).transpose(),
                        z.rb_mut(),
                        par,
                    );
                    scatter(&mut work, &nd.own, &buf1[..a * r], false);
                }
                NodeNum::Lu { x, .. } => {
                    if b == 0 {
                        continue;
                    }
                    gather(&work, &nd.own, b1);
                    gather(&work, &nd.bnd, b2);
                    faer::linalg::matmul::matmul(
                        MatMut::from_column_major_slice_mut(b1, a, r),
                        faer::Accum::Add,
                        x.as_ref(),
                        MatRef::from_column_major_slice(b2, b, r),
                        neg_one::<T>(),
                        par,
                    );
                    scatter(&mut work, &nd.own, b1, false);
                }
            }
        }
        rhs.copy_from(&work);
    }

    /// Stored entries of the factor.
    pub fn entries(&self) -> usize {
        self.stored
    }

    /// Fronts that fell back from LDL^T to a partial-pivoting LU.
    pub fn lu_fronts(&self) -> usize {
        self.lu_fronts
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
            for (leaf, growth) in [
                (1, LDL_GROWTH),
                (8, LDL_GROWTH),
                (1000, LDL_GROWTH),
                (8, 0.0),
            ] {
                let ord = Ordering::nested_dissection(&mat, leaf);
                let lu = FrontalLu::factor_with(&ord, &mat, q.val(), growth).unwrap();
                if growth == 0.0 {
                    assert!(lu.lu_fronts() > 0);
                }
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

    #[test]
    fn frontal_solve_of_an_indefinite_real_matrix() {
        // K - sigma M inside the spectrum: real symmetric indefinite, where unpivoted
        // elimination can meet small pivots (those fronts fall back to LU)
        let l = Lattice::fcc();
        let m = Model::new(
            l.clone(),
            ContactLaw::nondimensional(0.0, 1.0, 0.5).unwrap(),
            0.4,
        )
        .unwrap();
        let b = Block::uniform(&l, [3, 3, 4], Boundary::Periodic).unwrap();
        let mat = Matrices::assemble(&b, &m);
        for sigma in [0.37, 1.21, 2.9] {
            let a = mat.shifted_stiffness(sigma);
            for (leaf, growth) in [(8, LDL_GROWTH), (8, 0.0), (1000, LDL_GROWTH)] {
                let ord = Ordering::nested_dissection(&mat, leaf);
                let lu = FrontalLu::factor_with(&ord, &mat, a.val(), growth).unwrap();
                let rhs = Mat::<f64>::from_fn(mat.n, 2, |i, j| ((i * 5 + 3 * j) % 13) as f64 - 6.0);
                let mut x = rhs.clone();
                lu.solve_in_place(x.as_mut());
                for j in 0..2 {
                    let xs: Vec<num_complex::Complex64> = (0..mat.n)
                        .map(|i| num_complex::Complex64::new(x[(i, j)], 0.0))
                        .collect();
                    let mut y = vec![num_complex::Complex64::new(0.0, 0.0); mat.n];
                    mat.apply_sym(&mat.k, &xs, &mut y);
                    let nx = x.col(j).iter().map(|v| v.abs()).fold(0.0, f64::max);
                    let err = (0..mat.n)
                        .map(|i| (y[i].re - sigma * mat.mass[i] * x[(i, j)] - rhs[(i, j)]).abs())
                        .fold(0.0, f64::max);
                    assert!(
                        err < 1e-11 * (1.0 + nx),
                        "sigma {sigma} leaf {leaf} growth {growth}: residual {err:e}, |x| {nx:e}"
                    );
                }
            }
        }
    }
}
