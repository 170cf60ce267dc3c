//! A multifrontal sparse factorisation of the block's matrices (Q(s) = s^2 M + s D + K, or
//! K - sigma M), ordered by a nested dissection of the block's own contact graph.
//!
//! faer's sparse LU orders columns with COLAMD and bounds the factor by the pattern of
//! A^T A; on these 3-D contact graphs that fills badly (an FCC 8^3 periodic block: 10 s, 1.9 GB).
//! The matrices here have a symmetric pattern of 6x6 sphere blocks, so the factorisation works
//! on spheres: recursive coordinate bisection of the sphere graph (the separator is the layer
//! of one half that touches the other, which for a periodic axis includes the wrap-around
//! layer), fronts assembled from the 6x6 blocks and the children's update matrices
//! (extend-add, lower triangles only: the matrices are symmetric, complex symmetric for Q(s)).
//! Each front's pivot columns [F11; F21] get an unpivoted LDL^T (recursive on columns, so
//! the work is in large products) and F22 the update F22 - L21 D L21^T: half the flops and
//! storage of an LU. Q(s)'s imaginary part s D is positive semidefinite, where symmetric
//! elimination without pivoting is stable; a front that meets a zero pivot or a multiplier
//! above `LDL_GROWTH` (an indefinite real K - sigma M can) is redone with partial-pivoting
//! LU of F11 and X = F11^-1 F12. Solves with many right-hand sides run as dense products per
//! front, sibling subtrees in parallel.

use crate::finite::assemble::Matrices;
use crate::finite::pool::{Dense, Pool};
use faer::linalg::matmul::triangular::BlockStructure;
use faer::linalg::solvers::{PartialPivLu, Solve};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::traits::ComplexField;
use faer::{Mat, MatMut, MatRef, Par};
use rayon::prelude::*;

/// Nested-dissection tree over spheres.
#[derive(Debug, Clone)]
pub struct Ordering {
    /// Tree nodes in postorder (children before parents); each holds its own spheres.
    nodes: Vec<NodeSym>,
    /// Elimination position of each sphere.
    pos: Vec<usize>,
}

#[derive(Debug, Clone)]
struct NodeSym {
    own: Vec<usize>,
    children: Vec<usize>,
    /// Later spheres coupled to this node's subtree (sorted by elimination position).
    bnd: Vec<usize>,
    /// The subtree's spheres are the positions lo..start + own.len(), its own ones from
    /// start (postorder makes every subtree a contiguous range).
    lo: usize,
    start: usize,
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
            lo: 0,
            start: 0,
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
            lo: 0,
            start: 0,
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
        lo: 0,
        start: 0,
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
        for i in 0..nodes.len() {
            nodes[i].start = p;
            nodes[i].lo = nodes[i]
                .children
                .iter()
                .map(|&c| nodes[c].lo)
                .min()
                .unwrap_or(p);
            for &v in &nodes[i].own {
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
        Self { nodes, pos }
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

    /// Entries of the factorisation's working storage at its peak without reuse (factor
    /// columns so far, live update matrices, a front's scaled panel), walking the tree in
    /// postorder: the pool's budget, so that reuse never raises the peak.
    fn peak_working_entries(&self) -> usize {
        let (mut held, mut peak) = (0usize, 0usize);
        for nd in &self.nodes {
            let (a, b) = (6 * nd.own.len(), 6 * nd.bnd.len());
            held += (a + b) * a + b * b;
            peak = peak.max(held + b * UPDATE_PANEL.min(a));
            for &c in &nd.children {
                let bc = 6 * self.nodes[c].bnd.len();
                held -= bc * bc;
            }
        }
        peak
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
    /// For each node, the positions of its boundary spheres in its parent's front
    /// (own, then boundary).
    cmap: Vec<Vec<usize>>,
    /// Nodes without a parent.
    roots: Vec<usize>,
    /// Sphere at each elimination position.
    inv_pos: Vec<usize>,
    n: usize,
    stored: usize,
    lu_fronts: usize,
    parallel_splits: usize,
}

/// Error when a front's pivot block is singular.
#[derive(Debug, Clone)]
pub struct Singular;

/// Largest multiplier |L_ij| accepted from the unpivoted LDL^T before the front is redone
/// with partial pivoting (Bunch-Kaufman bounds it by 2.6; growth this size still leaves
/// ~1e-13 relative accuracy).
const LDL_GROWTH: f64 = 1e3;

/// Solve work (entries of a subtree's slice) above which sibling subtrees run in parallel.
const PAR_SOLVE_MIN: usize = 1 << 14;

/// Columns at which the recursive LDL^T switches to column-by-column elimination.
const LDL_BASE: usize = 32;

fn neg_one<T: ComplexField>() -> T {
    -T::one_impl()
}

/// Columns of the factor per product in the forward substitution. Each product reads a
/// panel of `l` (f x 16) as faer's left operand; one product over all of L21 walks hundreds
/// of its columns at once, more streams than the prefetchers follow (cold, on the top front
/// of FCC 8^3: 9.7-11.9 ms against 6.3 ms in panels; the whole 24-column solve 12 % faster,
/// FINITE.md, "Session 11"). Panels of 12 to 32 columns measured alike.
const FORWARD_PANEL: usize = 16;

/// Forward substitution with the unit lower trapezoid `l` = [L11; L21] (f x a) on the
/// stacked rows `yd` = [y; d] (f x r): y <- L11^-1 y, d <- d - L21 y, in column panels.
fn lower_unit_forward<T: ComplexField + Copy>(l: MatRef<'_, T>, mut yd: MatMut<'_, T>, par: Par) {
    let (f, a) = (l.nrows(), l.ncols());
    let mut s = 0;
    while s < a {
        let e = (s + FORWARD_PANEL).min(a);
        let (top, below) = yd.rb_mut().split_at_row_mut(e);
        let mut panel = top.subrows_mut(s, e - s);
        faer::linalg::triangular_solve::solve_unit_lower_triangular_in_place(
            l.submatrix(s, s, e - s, e - s),
            panel.rb_mut(),
            Par::Seq,
        );
        if e < f {
            faer::linalg::matmul::matmul(
                below,
                faer::Accum::Add,
                l.submatrix(e, s, f - e, e - s),
                panel.rb(),
                neg_one::<T>(),
                par,
            );
        }
        s = e;
    }
}

/// Rows of a diagonal block in the blocked backward substitution: each block's triangle is
/// solved in cache, the rows below it by one product.
const SOLVE_PANEL: usize = 64;

/// Backward substitution with the transpose of the unit lower trapezoid `l` = [L11; L21]
/// (f x a) on the stacked rows `zx` = [z; x2] (f x r, row-major): z <- L11^-T (z - L21^T x2).
/// Each panel's product reads its columns of `l` as faer's right operand (contiguous
/// columns, streamed), on the transposed views of the rows (r x rows, column-major).
fn unit_lower_transpose_backward<T: ComplexField + Copy>(
    l: MatRef<'_, T>,
    zx: &mut [T],
    r: usize,
    par: Par,
) {
    let (f, a) = (l.nrows(), l.ncols());
    let mut e = a;
    while e > 0 {
        let s = e.saturating_sub(SOLVE_PANEL);
        if e < f {
            let (top, below) = zx.split_at_mut(e * r);
            let c = MatMut::from_column_major_slice_mut(&mut top[s * r..], r, e - s);
            let x = MatRef::from_column_major_slice(below, r, f - e);
            faer::linalg::matmul::matmul(
                c,
                faer::Accum::Add,
                x,
                l.submatrix(e, s, f - e, e - s),
                neg_one::<T>(),
                par,
            );
        }
        faer::linalg::triangular_solve::solve_unit_upper_triangular_in_place(
            l.submatrix(s, s, e - s, e - s).transpose(),
            MatMut::from_row_major_slice_mut(&mut zx[s * r..e * r], e - s, r),
            Par::Seq,
        );
        e = s;
    }
}

/// The front's update F22 -= L R, lower triangle only (F22 is symmetric).
fn subtract_lower<T: ComplexField>(
    f22: MatMut<'_, T>,
    l: MatRef<'_, T>,
    r: MatRef<'_, T>,
    par: Par,
) {
    faer::linalg::matmul::triangular::matmul(
        f22,
        BlockStructure::TriangularLower,
        faer::Accum::Add,
        l,
        BlockStructure::Rectangular,
        r,
        BlockStructure::Rectangular,
        neg_one::<T>(),
        par,
    );
}

/// Columns of L21 per product of [`subtract_ldl_update`].
const UPDATE_PANEL: usize = 256;

/// F22 -= L21 D L21^T (lower triangle) for the factored f x a panel `l` = [L11; L21] (D on
/// L11's diagonal), in column panels of L21 so that the scaled copy W = L21 D stays small:
/// whole, it was b x a, fresh pages each time (92 MB for a top front of FCC 10^3 periodic).
fn subtract_ldl_update<T: ComplexField + Copy + Send>(
    mut f22: MatMut<'_, T>,
    l: MatRef<'_, T>,
    a: usize,
    pool: &Pool<T>,
    par: Par,
) {
    let b = l.nrows() - a;
    let mut wbuf = pool.scratch(b, UPDATE_PANEL.min(a));
    let mut w = wbuf.as_mut();
    for j0 in (0..a).step_by(UPDATE_PANEL) {
        let jw = UPDATE_PANEL.min(a - j0);
        let l21 = l.submatrix(a, j0, b, jw);
        for j in 0..jw {
            let d = l[(j0 + j, j0 + j)];
            for r in 0..b {
                w[(r, j)] = l21[(r, j)] * d;
            }
        }
        subtract_lower(f22.rb_mut(), l21, w.rb().subcols(0, jw).transpose(), par);
    }
    pool.recycle(wbuf);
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

/// What every front's factorisation reads.
struct FactorContext<'a, T> {
    ord: &'a Ordering,
    mat: &'a Matrices,
    val: &'a [T],
    growth: f64,
    /// Storage of consumed update matrices, for the next ones.
    pool: Pool<T>,
}

/// The factored fronts of a subtree and its update of the boundary.
struct SubtreeFactor<T: ComplexField> {
    /// (node, factor) in postorder.
    nums: Vec<(usize, NodeNum<T>)>,
    /// The root's update matrix F22 - L21 D L21^T (lower triangle), None without boundary.
    update: Option<Dense<T>>,
    stored: usize,
    lu_fronts: usize,
    /// Nodes whose two child subtrees were factorised in parallel.
    parallel_splits: usize,
}

/// Update-matrix entries (b^2 of each child) up to which sibling subtrees are factorised in
/// parallel, one per thread with sequential products inside: the small fronts low in the
/// tree gain nothing from faer's parallel products, which the fronts above keep. The bound
/// keeps the two subtrees' extra working memory small (2^21 entries: 32 MB complex).
const PAR_FACTOR_MAX_UPDATE: usize = 1 << 20;

/// Hands the allocator's free memory back to the system. A subtree factorised on another
/// thread frees its fronts and update matrices into that thread's arena (glibc), where the
/// fronts above, on this thread, cannot reuse them: FCC 8^3 periodic kept 40-50 MB more after
/// the factorisation and peaked at up to 450 MB against 404 MB sequentially.
fn release_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim has no preconditions; it only returns memory the allocator holds
    // free (no live allocation is touched).
    unsafe {
        libc::malloc_trim(0);
    }
}

/// Predicted flops below which a subtree is not worth a parallel task.
const PAR_FACTOR_MIN_FLOPS: f64 = 1e7;

impl<T: ComplexField + Copy + Send + Sync> FactorContext<'_, T> {
    /// Real flops of factorising the subtree of node `i` (as [`Ordering::flops`]).
    fn subtree_flops(&self, i: usize) -> f64 {
        let nd = &self.ord.nodes[i];
        let (a, b) = (6.0 * nd.own.len() as f64, 6.0 * nd.bnd.len() as f64);
        let own = 8.0 * (2.0 * a * a * a / 3.0 + 2.0 * a * a * b + a * b * b);
        own + nd
            .children
            .iter()
            .map(|&c| self.subtree_flops(c))
            .sum::<f64>()
    }

    /// Factorises the subtree of node `i`: its children's subtrees (in parallel where both
    /// are mid-sized, see [`PAR_FACTOR_MAX_UPDATE`]), then its own front. `loc` is scratch
    /// (all usize::MAX on entry and exit).
    fn subtree(&self, i: usize, loc: &mut [usize], par: Par) -> Result<SubtreeFactor<T>, Singular> {
        let nd = &self.ord.nodes[i];
        let ch = &nd.children;
        let parallel = ch.len() == 2
            && matches!(par, Par::Rayon(_))
            && ch.iter().all(|&c| {
                let b = 6 * self.ord.nodes[c].bnd.len();
                b * b <= PAR_FACTOR_MAX_UPDATE && self.subtree_flops(c) >= PAR_FACTOR_MIN_FLOPS
            });
        let kids: Vec<SubtreeFactor<T>> = if parallel {
            let mut loc2 = vec![usize::MAX; loc.len()];
            let (x, y) = rayon::join(
                || self.subtree(ch[0], loc, Par::Seq),
                || self.subtree(ch[1], &mut loc2, Par::Seq),
            );
            release_free_memory();
            vec![x?, y?]
        } else {
            ch.iter()
                .map(|&c| self.subtree(c, loc, par))
                .collect::<Result<_, _>>()?
        };
        let mut nums = Vec::new();
        let mut updates = Vec::with_capacity(kids.len());
        let (mut stored, mut lu_fronts) = (0usize, 0usize);
        let mut parallel_splits = usize::from(parallel);
        for (&c, k) in ch.iter().zip(kids) {
            nums.extend(k.nums);
            stored += k.stored;
            lu_fronts += k.lu_fronts;
            parallel_splits += k.parallel_splits;
            if let Some(u) = k.update {
                updates.push((c, u));
            }
        }
        for (l, &v) in nd.own.iter().chain(nd.bnd.iter()).enumerate() {
            loc[v] = l;
        }
        let front = self.front(i, &updates, loc, par);
        for &v in nd.own.iter().chain(nd.bnd.iter()) {
            loc[v] = usize::MAX;
        }
        for (_, u) in updates {
            self.pool.recycle(u);
        }
        let (num, update, st, lu) = front?;
        nums.push((i, num));
        Ok(SubtreeFactor {
            nums,
            update,
            stored: stored + st,
            lu_fronts: lu_fronts + usize::from(lu),
            parallel_splits,
        })
    }

    /// Assembles and factorises front `i` from its children's `updates`: its factor, its
    /// update matrix, the stored entries, and whether it fell back to LU.
    #[allow(clippy::type_complexity)]
    fn front(
        &self,
        i: usize,
        updates: &[(usize, Dense<T>)],
        loc: &[usize],
        par: Par,
    ) -> Result<(NodeNum<T>, Option<Dense<T>>, usize, bool), Singular> {
        let (ord, mat, val, growth, pool) = (self.ord, self.mat, self.val, self.growth, &self.pool);
        let nd = &ord.nodes[i];
        let a = 6 * nd.own.len();
        let b = 6 * nd.bnd.len();
        let (mut p, mut f22) = FrontalLu::assemble(ord, i, mat, val, updates, loc, pool, par);
        if a == 0 {
            return Ok((NodeNum::Empty, (b > 0).then_some(f22), 0, false));
        }
        // |L_ij|^2 against the squared bound: no square root per factor entry (NaN fails)
        let lim2 = T::Real::from_f64_impl(growth * growth);
        let ok = growth > 0.0
            && ldl_panel(p.as_mut(), par).is_ok()
            && (0..a).all(|j| {
                p.col_as_slice(j)[j + 1..]
                    .iter()
                    .all(|v| T::abs2_impl(v) <= lim2)
            });
        let (num, stored, lu) = if ok {
            if b > 0 {
                subtract_ldl_update(f22.as_mut(), p.as_ref(), a, pool, par);
            }
            let stored = p.nrows() * a - a * (a - 1) / 2;
            (NodeNum::Ldl { l: p }, stored, false)
        } else {
            // the second assembly reserves the pivot columns again, and the dropped ones
            // stay reserved (the LU keeps as many entries): the pool's accounting runs high
            // by one front's columns per fallback, which only makes it free buffers sooner
            drop(p);
            pool.recycle(f22);
            let (p0, f0) = FrontalLu::assemble(ord, i, mat, val, updates, loc, pool, par);
            f22 = f0;
            let f11 = Mat::<T>::from_fn(a, a, |r, c| if r >= c { p0[(r, c)] } else { p0[(c, r)] });
            let lu = f11.partial_piv_lu();
            drop(f11);
            let mut x = p0.as_ref().subrows(a, b).transpose().to_owned();
            if b > 0 {
                lu.solve_in_place(x.as_mut());
                subtract_lower(f22.as_mut(), p0.as_ref().subrows(a, b), x.as_ref(), par);
            }
            (NodeNum::Lu { lu, x }, a * a + a * b, true)
        };
        Ok((num, (b > 0).then_some(f22), stored, lu))
    }
}

impl<T: ComplexField + Copy + Send + Sync> FrontalLu<T> {
    /// Assembles front `i`: the f x a panel [F11; F21] (lower triangle of F11) and the
    /// b x b F22 (lower triangle), from the original entries of the own columns and the
    /// children's update matrices (extend-add). `loc` maps spheres to front positions. Unless
    /// `par` is sequential, a large front is zeroed and extend-added by all threads.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        ord: &Ordering,
        i: usize,
        mat: &Matrices,
        val: &[T],
        updates: &[(usize, Dense<T>)],
        loc: &[usize],
        pool: &Pool<T>,
        par: Par,
    ) -> (Mat<T>, Dense<T>) {
        let nd = &ord.nodes[i];
        let a = 6 * nd.own.len();
        let b = 6 * nd.bnd.len();
        let f = a + b;
        // the pivot columns become the factor (kept: fresh, exact storage); F22 is consumed
        // by the parent
        pool.reserve(f * a);
        // a large front on all threads (unless this subtree runs beside its sibling)
        let parallel = !matches!(par, Par::Seq) && f * f >= crate::fill::PAR_FILL_MIN;
        let mut p = if parallel {
            crate::fill::zeros::<T>(f, a)
        } else {
            Mat::<T>::zeros(f, a)
        };
        let mut f22 = pool.lower_zeros(b);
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
        // extend-add: column cj = 6 kj + cjj of a child's update matrix goes to the front's
        // column gj = cm[kj] + cjj, from its diagonal down (rows from `off` of dst)
        let add_column =
            |dst: &mut [T], off: usize, src: &[T], cm: &[usize], kj: usize, cjj: usize| {
                let gj0 = cm[kj];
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
            };
        for (c, u) in updates {
            let cb = &ord.nodes[*c].bnd;
            let cm: Vec<usize> = cb.iter().map(|&v| 6 * loc[v]).collect();
            if parallel {
                // each child column has its own front column: all of them at once (the top
                // fronts' assembly ran on one thread, 5-8 ms each on FCC 8^3)
                let mut from = vec![usize::MAX; f];
                for (kj, &gj0) in cm.iter().enumerate() {
                    for cjj in 0..6 {
                        from[gj0 + cjj] = 6 * kj + cjj;
                    }
                }
                let p_cols = p.as_mut().col_iter_mut().map(|c| {
                    (
                        c.try_as_col_major_mut()
                            .expect("a front's columns are contiguous")
                            .as_slice_mut(),
                        0,
                    )
                });
                let f22_cols = f22.cols_mut().map(|c| (c, a));
                let mut dests: Vec<(&mut [T], usize)> = p_cols.chain(f22_cols).collect();
                dests
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(16)
                    .for_each(|(gj, (dst, off))| {
                        let cj = from[gj];
                        if cj != usize::MAX {
                            add_column(dst, *off, u.col(cj), &cm, cj / 6, cj % 6);
                        }
                    });
            } else {
                for (kj, &gj0) in cm.iter().enumerate() {
                    for cjj in 0..6 {
                        let cj = 6 * kj + cjj;
                        let gj = gj0 + cjj;
                        let (dst, off) = if gj < a {
                            (p.col_as_slice_mut(gj), 0)
                        } else {
                            (f22.col_mut(gj - a), a)
                        };
                        add_column(dst, off, u.col(cj), &cm, kj, cjj);
                    }
                }
            }
        }
        (p, f22)
    }

    /// Factorises the matrix with the block pattern of `mat` and values `val` (on that
    /// pattern, symmetric).
    pub fn factor(ord: &Ordering, mat: &Matrices, val: &[T]) -> Result<Self, Singular> {
        Self::factor_with(ord, mat, val, LDL_GROWTH, faer::get_global_parallelism())
    }

    /// [`Self::factor`] with the multiplier bound of the LDL^T (0: every front by LU) and
    /// the parallelism (sequential: no subtree runs in parallel either).
    fn factor_with(
        ord: &Ordering,
        mat: &Matrices,
        val: &[T],
        growth: f64,
        par: Par,
    ) -> Result<Self, Singular> {
        let n = mat.n;
        let ns = n / 6;
        let mut loc = vec![usize::MAX; ns];
        let ctx = FactorContext {
            ord,
            mat,
            val,
            growth,
            pool: Pool::new(
                ord.peak_working_entries() * std::mem::size_of::<T>(),
                T::zero_impl(),
            ),
        };
        let mut slots: Vec<Option<NodeNum<T>>> = (0..ord.nodes.len()).map(|_| None).collect();
        let (mut stored, mut lu_fronts, mut parallel_splits) = (0usize, 0usize, 0usize);
        let mut has_parent = vec![false; ord.nodes.len()];
        for nd in &ord.nodes {
            for &c in &nd.children {
                has_parent[c] = true;
            }
        }
        for root in (0..ord.nodes.len()).filter(|&i| !has_parent[i]) {
            let out = ctx.subtree(root, &mut loc, par)?;
            for (i, num) in out.nums {
                slots[i] = Some(num);
            }
            stored += out.stored;
            lu_fronts += out.lu_fronts;
            parallel_splits += out.parallel_splits;
        }
        let nums: Vec<NodeNum<T>> = slots
            .into_iter()
            .map(|x| x.unwrap_or(NodeNum::Empty))
            .collect();
        let mut cmap = vec![Vec::new(); ord.nodes.len()];
        for nd in &ord.nodes {
            for (l, &v) in nd.own.iter().chain(nd.bnd.iter()).enumerate() {
                loc[v] = l;
            }
            for &c in &nd.children {
                cmap[c] = ord.nodes[c].bnd.iter().map(|&v| loc[v]).collect();
            }
            for &v in nd.own.iter().chain(nd.bnd.iter()) {
                loc[v] = usize::MAX;
            }
        }
        let roots = (0..ord.nodes.len()).filter(|&i| !has_parent[i]).collect();
        let mut inv_pos = vec![0usize; ns];
        for (v, &p) in ord.pos.iter().enumerate() {
            inv_pos[p] = v;
        }
        Ok(Self {
            ord: ord.clone(),
            nums,
            cmap,
            roots,
            inv_pos,
            n,
            stored,
            lu_fronts,
            parallel_splits,
        })
    }

    /// Solves A X = B in place (B: n x r). The right-hand sides are permuted into
    /// elimination order, row-major, so that every subtree owns a contiguous slice: forward
    /// elimination passes each front's update of its boundary to the parent (as the
    /// factorisation does), backward substitution passes the boundary's solution down, and
    /// sibling subtrees run in parallel (coarse tasks, which keep both cores busy and degrade
    /// gracefully when another process holds one; the per-front products run sequentially).
    /// Both substitutions stack a front's rows over its boundary's (f x r) and are bound by
    /// reading the factor: the forward one, whose products contract over the factor's
    /// columns, in panels of `FORWARD_PANEL` columns; the backward one (row-major) with
    /// the factor as the right operand of faer's products, column by contiguous column
    /// (20 % faster than with its transpose as the left operand).
    pub fn solve_in_place(&self, rhs: MatMut<'_, T>) {
        let r = rhs.ncols();
        let n = self.n;
        if r == 0 || n == 0 {
            return;
        }
        let pos = &self.ord.pos;
        let par = faer::get_global_parallelism();
        // the right-hand sides in elimination order, row-major per sphere: written once by
        // the gather (no zeros first: their first touch was a third of the gather's time)
        let mut w = Vec::with_capacity(n * r);
        w.spare_capacity_mut()[..n * r]
            .par_chunks_mut(6 * r)
            .enumerate()
            .for_each(|(p, chunk)| {
                let v = self.inv_pos[p];
                for k in 0..6 {
                    for j in 0..r {
                        chunk[k * r + j].write(rhs[(6 * v + k, j)]);
                    }
                }
            });
        // SAFETY: the chunks of 6 r partition the n r entries (n is 6 per sphere) and the
        // gather wrote every entry of every chunk (k < 6, j < r)
        unsafe { w.set_len(n * r) };
        for &root in &self.roots {
            let nd = &self.ord.nodes[root];
            let (lo, end) = (nd.lo, nd.start + nd.own.len());
            let sl = &mut w[6 * lo * r..6 * end * r];
            self.forward(root, sl, r, par);
            self.backward(root, sl, Vec::new(), r, par);
        }
        let wr = &w;
        rhs.par_col_iter_mut().enumerate().for_each(|(j, mut col)| {
            for v in 0..n / 6 {
                let at = 6 * pos[v] * r + j;
                for k in 0..6 {
                    col[6 * v + k] = wr[at + k * r];
                }
            }
        });
    }

    /// Splits a subtree's slice into its children's slices (in order) and its own rows.
    fn split_children<'a>(
        &self,
        i: usize,
        w: &'a mut [T],
        r: usize,
    ) -> (Vec<&'a mut [T]>, &'a mut [T]) {
        let nd = &self.ord.nodes[i];
        let mut rest = w;
        let mut at = nd.lo;
        let mut parts = Vec::with_capacity(nd.children.len());
        for &c in &nd.children {
            let cn = &self.ord.nodes[c];
            debug_assert_eq!(cn.lo, at);
            let end = cn.start + cn.own.len();
            let (head, tail) = rest.split_at_mut(6 * (end - at) * r);
            parts.push(head);
            rest = tail;
            at = end;
        }
        (parts, rest)
    }

    /// Runs `f` on every child with its slice, siblings in parallel when large (then each
    /// sequential inside; otherwise they inherit `par`).
    fn for_children<'a, A: Send, R: Send>(
        &self,
        i: usize,
        parts: Vec<&'a mut [T]>,
        args: Vec<A>,
        par: Par,
        f: &(dyn Fn(usize, &'a mut [T], A, Par) -> R + Sync),
    ) -> Vec<R>
    where
        T: Send + Sync,
    {
        let ch = &self.ord.nodes[i].children;
        let big = parts.iter().map(|p| p.len()).sum::<usize>() >= PAR_SOLVE_MIN;
        if ch.len() == 2 && big {
            let mut it = parts.into_iter().zip(args);
            let (p0, a0) = it.next().unwrap_or_else(|| unreachable!());
            let (p1, a1) = it.next().unwrap_or_else(|| unreachable!());
            let (x, y) = rayon::join(|| f(ch[0], p0, a0, Par::Seq), || f(ch[1], p1, a1, Par::Seq));
            vec![x, y]
        } else {
            ch.iter()
                .zip(parts.into_iter().zip(args))
                .map(|(&c, (p, a))| f(c, p, a, par))
                .collect()
        }
    }

    /// Forward elimination of subtree `i` (its slice `w`); returns the update of its
    /// boundary rows (b x r, column-major), to be added there.
    fn forward(&self, i: usize, w: &mut [T], r: usize, par: Par) -> Mat<T> {
        let nd = &self.ord.nodes[i];
        let (a, b) = (6 * nd.own.len(), 6 * nd.bnd.len());
        let f = a + b;
        let (parts, own) = self.split_children(i, w, r);
        let nargs = parts.len();
        let deltas = self.for_children(i, parts, vec![(); nargs], par, &|c, p, (), q| {
            self.forward(c, p, r, q)
        });
        // [own rows; boundary update] (column-major), with the children's updates (a child's
        // boundary sphere at front position li owns rows 6 li..6 li + 6)
        let mut yd = Mat::<T>::from_fn(f, r, |k, j| {
            if k < a {
                own[k * r + j]
            } else {
                T::zero_impl()
            }
        });
        for (&c, dc) in nd.children.iter().zip(&deltas) {
            for j in 0..r {
                let (src, dst) = (dc.col_as_slice(j), yd.col_as_slice_mut(j));
                for (k, &li) in self.cmap[c].iter().enumerate() {
                    for t in 0..6 {
                        dst[6 * li + t] = dst[6 * li + t] + src[6 * k + t];
                    }
                }
            }
        }
        drop(deltas);
        match &self.nums[i] {
            NodeNum::Empty => {}
            NodeNum::Ldl { l } => {
                lower_unit_forward(l.as_ref(), yd.as_mut(), par);
                for k in 0..a {
                    let inv = T::recip_impl(&l[(k, k)]);
                    for j in 0..r {
                        yd[(k, j)] = yd[(k, j)] * inv;
                    }
                }
            }
            NodeNum::Lu { lu, x } => {
                let (mut y, delta) = yd.as_mut().split_at_row_mut(a);
                if b > 0 {
                    // F21 F11^-1 b1 = X^T b1
                    faer::linalg::matmul::matmul(
                        delta,
                        faer::Accum::Add,
                        x.transpose(),
                        y.rb(),
                        neg_one::<T>(),
                        par,
                    );
                }
                lu.solve_in_place(y.rb_mut());
            }
        }
        for k in 0..a {
            for j in 0..r {
                own[k * r + j] = yd[(k, j)];
            }
        }
        if a == 0 {
            yd
        } else {
            yd.subrows(a, b).to_owned()
        }
    }

    /// Backward substitution of subtree `i` given the solution `x2` at its boundary rows
    /// (b x r, row-major).
    fn backward(&self, i: usize, w: &mut [T], x2: Vec<T>, r: usize, par: Par) {
        let nd = &self.ord.nodes[i];
        let (a, b) = (6 * nd.own.len(), 6 * nd.bnd.len());
        let (parts, own) = self.split_children(i, w, r);
        // [own rows; boundary solution]
        let mut zx = Vec::with_capacity((a + b) * r);
        zx.extend_from_slice(own);
        zx.extend_from_slice(&x2);
        drop(x2);
        match &self.nums[i] {
            NodeNum::Empty => {}
            NodeNum::Ldl { l } => unit_lower_transpose_backward(l.as_ref(), &mut zx, r, par),
            NodeNum::Lu { x, .. } => {
                if b > 0 {
                    // z -= X x2, on the transposed views of the rows as the LDL^T path
                    let (z, x2) = zx.split_at_mut(a * r);
                    faer::linalg::matmul::matmul(
                        MatMut::from_column_major_slice_mut(z, r, a),
                        faer::Accum::Add,
                        MatRef::from_column_major_slice(x2, r, b),
                        x.transpose(),
                        neg_one::<T>(),
                        par,
                    );
                }
            }
        }
        own.copy_from_slice(&zx[..a * r]);
        let args: Vec<Vec<T>> = nd
            .children
            .iter()
            .map(|&c| {
                let m = &self.cmap[c];
                let mut xc = Vec::with_capacity(6 * m.len() * r);
                for &li in m {
                    xc.extend_from_slice(&zx[6 * li * r..6 * (li + 1) * r]);
                }
                xc
            })
            .collect();
        drop(zx);
        self.for_children(i, parts, args, par, &|c, p, xc, q| {
            self.backward(c, p, xc, r, q)
        });
    }

    /// Stored entries of the factor.
    pub fn entries(&self) -> usize {
        self.stored
    }

    /// Nodes whose two child subtrees were factorised in parallel.
    pub fn parallel_splits(&self) -> usize {
        self.parallel_splits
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
            let mat = block_matrices(&l, 0.05, [3, 4, 2], bd);
            let s = num_complex::Complex64::new(0.01, 1.1);
            let q = mat.pencil(s);
            for (leaf, growth) in [
                (1, LDL_GROWTH),
                (8, LDL_GROWTH),
                (1000, LDL_GROWTH),
                (8, 0.0),
            ] {
                let ord = Ordering::nested_dissection(&mat, leaf);
                let lu = FrontalLu::factor_with(
                    &ord,
                    &mat,
                    q.val(),
                    growth,
                    faer::get_global_parallelism(),
                )
                .unwrap();
                if growth == 0.0 {
                    assert!(lu.lu_fronts() > 0);
                }
                let rhs = test_rhs(mat.n, 3);
                let mut x = rhs.clone();
                lu.solve_in_place(x.as_mut());
                let err = max_residual(&mat, s, &x, &rhs);
                assert!(err < 1e-10, "{:?} leaf {leaf}: residual {err:e}", l.kind());
            }
        }
    }

    /// Sibling subtrees factorised in parallel (each with sequential products) give the
    /// same solve as the sequential factorisation, and a residual at rounding level.
    #[test]
    fn subtree_parallel_factorisation_matches_the_sequential_one() {
        let mat = block_matrices(&Lattice::fcc(), 0.05, [6, 6, 6], Boundary::Periodic);
        let s = num_complex::Complex64::new(0.0, 1.0);
        let val = mat.pencil_values(s);
        let ord = Ordering::nested_dissection(&mat, 24);
        let two = Par::rayon(2);
        let seq = FrontalLu::factor_with(&ord, &mat, &val, LDL_GROWTH, Par::Seq).unwrap();
        let parl = FrontalLu::factor_with(&ord, &mat, &val, LDL_GROWTH, two).unwrap();
        assert_eq!(seq.parallel_splits(), 0);
        assert!(parl.parallel_splits() > 0, "no subtree ran in parallel");
        assert_eq!(seq.entries(), parl.entries());
        let rhs = test_rhs(mat.n, 2);
        let (mut x, mut y) = (rhs.clone(), rhs.clone());
        seq.solve_in_place(x.as_mut());
        parl.solve_in_place(y.as_mut());
        let scale = x.norm_l2();
        assert!((&x - &y).norm_l2() <= 1e-13 * scale);
        let err = max_residual(&mat, s, &y, &rhs);
        assert!(err < 1e-10, "residual {err:e}");
    }

    /// M, D, K of a uniform block at damping `zeta` (rK 1, rD 0.5, Q 0.4).
    fn block_matrices(l: &Lattice, zeta: f64, cells: [usize; 3], bd: Boundary) -> Matrices {
        let law = ContactLaw::nondimensional(zeta, 1.0, 0.5).unwrap();
        let m = Model::new(l.clone(), law, 0.4).unwrap();
        let b = Block::uniform(l, cells, bd).unwrap();
        Matrices::assemble(&b, &m)
    }

    /// A patterned complex right-hand side, n x cols.
    fn test_rhs(n: usize, cols: usize) -> Mat<c64> {
        Mat::<c64>::from_fn(n, cols, |i, j| {
            c64::new(((i * 7 + j) % 11) as f64 - 5.0, ((i + 3 * j) % 5) as f64)
        })
    }

    /// max |Q(s) x - rhs| over the entries of every column.
    fn max_residual(
        mat: &Matrices,
        s: num_complex::Complex64,
        x: &Mat<c64>,
        rhs: &Mat<c64>,
    ) -> f64 {
        (0..x.ncols())
            .map(|j| {
                let xs: Vec<num_complex::Complex64> = (0..mat.n)
                    .map(|i| num_complex::Complex64::new(x[(i, j)].re, x[(i, j)].im))
                    .collect();
                let y = mat.apply_pencil(s, &xs);
                (0..mat.n)
                    .map(|i| {
                        (y[i] - num_complex::Complex64::new(rhs[(i, j)].re, rhs[(i, j)].im)).norm()
                    })
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn frontal_solve_of_an_indefinite_real_matrix() {
        // K - sigma M inside the spectrum: real symmetric indefinite, where unpivoted
        // elimination can meet small pivots (those fronts fall back to LU)
        let mat = block_matrices(&Lattice::fcc(), 0.0, [3, 3, 4], Boundary::Periodic);
        for sigma in [0.37, 1.21, 2.9] {
            let a = mat.shifted_stiffness(sigma);
            for (leaf, growth) in [(8, LDL_GROWTH), (8, 0.0), (1000, LDL_GROWTH)] {
                let ord = Ordering::nested_dissection(&mat, leaf);
                let lu = FrontalLu::factor_with(
                    &ord,
                    &mat,
                    a.val(),
                    growth,
                    faer::get_global_parallelism(),
                )
                .unwrap();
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
