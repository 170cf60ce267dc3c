//! Sweeps over many wave vectors: solved in parallel (rayon), then branches followed by
//! eigenvector continuity so that curves do not jump where branches cross or hybridise. On a
//! straight sweep the (sequential) following of each chunk runs beside the next chunk's
//! solve.

use crate::bloch::branches::Branch;
use crate::bloch::solve::{BlochPoint, BlochSolver, Seed};
use crate::error::Result;
use crate::model::units::khat_from_rk;
use num_complex::Complex64 as C64;
use rayon::prelude::*;
use std::ops::Range;

/// One sweep point: its abscissa (khat or path distance) and its solution.
#[derive(Debug, Clone)]
pub struct SweepPoint {
    /// khat = 2R|k|/pi for straight sweeps; cumulative khat along a path for paths.
    pub khat: f64,
    pub point: BlochPoint,
}

/// A solved sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub points: Vec<SweepPoint>,
}

/// Wave vectors R k = (pi khat / 2) dir for each khat (dir normalised).
pub fn straight_line(dir: [f64; 3], khats: &[f64]) -> Vec<[f64; 3]> {
    let d = crate::bloch::branches::unit(dir);
    khats
        .iter()
        .map(|&kh| {
            let rk = crate::model::units::rk_from_khat(kh);
            [rk * d[0], rk * d[1], rk * d[2]]
        })
        .collect()
}

/// `count` values evenly spaced from `start` to `stop` inclusive.
pub fn linspace(start: f64, stop: f64, count: usize) -> Vec<f64> {
    match count {
        0 => vec![],
        1 => vec![start],
        _ => (0..count)
            .map(|i| start + (stop - start) * i as f64 / (count - 1) as f64)
            .collect(),
    }
}

/// `count` values spaced logarithmically from `start` to `stop` (both > 0).
pub fn logspace(start: f64, stop: f64, count: usize) -> Vec<f64> {
    let (a, b) = (start.ln(), stop.ln());
    linspace(a, b, count).into_iter().map(f64::exp).collect()
}

impl BlochSolver {
    /// Solves at every R k (in parallel) and follows branches along the list.
    /// `direction` is the label direction for k = 0 points.
    ///
    /// A single straight segment (a `--khat` sweep) is solved in chunks in the order its
    /// branches are followed, each chunk's (sequential) following overlapped with the
    /// next chunk's solve; a path with corners is solved first and followed after.
    pub fn sweep(&self, ks: &[[f64; 3]], direction: Option<[f64; 3]>) -> Result<Sweep> {
        let breaks = segment_breaks(ks);
        let points = if breaks.len() <= 2 {
            self.solve_and_follow(ks, direction)?
        } else {
            // each segment in runs of its own: continuation does not turn corners
            let mut runs = Vec::new();
            for (i, w) in breaks.windows(2).enumerate() {
                let end = if i + 2 == breaks.len() {
                    w[1] + 1
                } else {
                    w[1]
                };
                runs.extend(split_runs(w[0]..end));
            }
            let mut points = self.solve_runs(&runs, |j| ks[j], direction)?;
            follow_in_segments(&mut points, &breaks, self.model.q);
            points
        };
        let mut s = 0.0;
        let mut prev: Option<[f64; 3]> = None;
        let out = points
            .into_iter()
            .map(|p| {
                // abscissa: |k| for straight lines through Gamma, path length otherwise
                s = match prev {
                    None => khat_from_rk(crate::model::lattice::norm3(p.k)),
                    Some(q) => {
                        s + khat_from_rk(crate::model::lattice::norm3([
                            p.k[0] - q[0],
                            p.k[1] - q[1],
                            p.k[2] - q[2],
                        ]))
                    }
                };
                prev = Some(p.k);
                SweepPoint { khat: s, point: p }
            })
            .collect();
        Ok(Sweep { points: out })
    }

    /// One straight segment: solved in chunks ([`pipeline_chunks`]) from its end nearer
    /// Gamma, each chunk's branch following run beside the next chunk's solve (the
    /// following is sequential: on two threads it was 0.8-0.9 us of each point's 1.7 us
    /// with proportional damping). The labels are those of [`follow_branches`] on the
    /// whole list.
    fn solve_and_follow(
        &self,
        ks: &[[f64; 3]],
        direction: Option<[f64; 3]>,
    ) -> Result<Vec<BlochPoint>> {
        let n = ks.len();
        let reversed = n >= 3 && norm(ks[n - 1]) < norm(ks[0]);
        let at = |j: usize| if reversed { ks[n - 1 - j] } else { ks[j] };
        let bounds = pipeline_chunks(n);
        let solve_chunk = |c: usize| -> Result<Vec<BlochPoint>> {
            self.solve_runs(&split_runs(bounds[c].clone()), at, direction)
        };
        let chunks = bounds.len();
        let mut out: Vec<BlochPoint> = Vec::with_capacity(n);
        let mut follower: Option<BranchFollower> = None;
        let mut current = if chunks > 0 {
            solve_chunk(0)?
        } else {
            Vec::new()
        };
        let q = self.model.q;
        // the first point of the sweep starts the follower with its own labels
        let follow = |mut pts: Vec<BlochPoint>, f: &mut Option<BranchFollower>| {
            let from = match (&*f, pts.first()) {
                (None, Some(first)) => {
                    *f = Some(BranchFollower::new(first, q));
                    1
                }
                _ => 0,
            };
            if let Some(f) = f {
                f.feed(&mut pts[from..]);
            }
            pts
        };
        for c in 0..chunks {
            let (followed, next) = if c + 1 < chunks {
                let (a, b) = rayon::join(|| follow(current, &mut follower), || solve_chunk(c + 1));
                (a, Some(b?))
            } else {
                (follow(current, &mut follower), None)
            };
            out.extend(followed);
            current = next.unwrap_or_default();
        }
        if reversed {
            out.reverse();
        }
        Ok(out)
    }

    /// Solves the points `at(j)` of each run in parallel over the runs; inside a run in order,
    /// each point started from the one or two before it (continuation). Returns the points in
    /// the order of the runs.
    fn solve_runs(
        &self,
        runs: &[Range<usize>],
        at: impl Fn(usize) -> [f64; 3] + Sync,
        direction: Option<[f64; 3]>,
    ) -> Result<Vec<BlochPoint>> {
        let parts = runs
            .par_iter()
            .map(|r| {
                let mut out = Vec::with_capacity(r.len());
                let (mut near, mut before): (Option<Seed>, Option<Seed>) = (None, None);
                for j in r.clone() {
                    let (p, seed) =
                        self.solve_seeded(at(j), direction, near.as_ref(), before.as_ref())?;
                    // a point whose checks failed starts the next one afresh
                    before = if seed.is_some() { near } else { None };
                    near = seed;
                    out.push(p);
                }
                Ok(out)
            })
            .collect::<Result<Vec<Vec<BlochPoint>>>>()?;
        // moved, not cloned (`concat` would clone every point's modes)
        let mut out = Vec::with_capacity(parts.iter().map(Vec::len).sum());
        for p in parts {
            out.extend(p);
        }
        Ok(out)
    }
}

/// Points of one continuation run (see [`BlochSolver::solve_runs`]): each run starts with a
/// full solve, so runs are long enough to make that rare and short enough that a chunk holds
/// runs for every thread. Fixed, so that results do not depend on the number of threads.
const RUN: usize = 256;

/// `range` cut into runs of [`RUN`] points.
fn split_runs(range: Range<usize>) -> Vec<Range<usize>> {
    range
        .clone()
        .step_by(RUN)
        .map(|a| a..(a + RUN).min(range.end))
        .collect()
}

/// Points per chunk of [`BlochSolver::solve_and_follow`] at both ends of the sweep: a few
/// ms of work, so that the pipeline fills at once and the last chunk's following (not
/// overlapped) is short.
const PIPELINE_CHUNK: usize = 2048;

/// Points per chunk in between: each chunk's solve ends with threads idle for up to one
/// continuation run, which long chunks make rare.
const PIPELINE_CHUNK_LONG: usize = 4 * PIPELINE_CHUNK;

/// The chunks of a sweep of `n` points: [`PIPELINE_CHUNK`] first and last,
/// [`PIPELINE_CHUNK_LONG`] between.
fn pipeline_chunks(n: usize) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut a = 0;
    while a < n {
        let rest = n - a;
        let len = if a == 0 || rest <= PIPELINE_CHUNK {
            PIPELINE_CHUNK.min(rest)
        } else if rest > PIPELINE_CHUNK_LONG + PIPELINE_CHUNK {
            PIPELINE_CHUNK_LONG
        } else {
            // the one before the last: it leaves PIPELINE_CHUNK
            rest - PIPELINE_CHUNK
        };
        out.push(a..a + len);
        a += len;
    }
    out
}

fn norm(k: [f64; 3]) -> f64 {
    (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt()
}

/// Splits a list of wave vectors into straight segments (a path through symmetry points turns
/// at each point; a straight line through Gamma is split there) and follows branches inside
/// each one, starting from its end nearer Gamma, where
/// the energy classification is cleanest. Labels are not carried around corners: a sheet that
/// starts LO at Gamma may reach the next Gamma as an acoustic branch, and labelling it LO there
/// would be wrong. Corner points take the labels of the segment that ends there.
pub fn follow_segments(points: &mut [BlochPoint], q: f64) {
    let ks: Vec<[f64; 3]> = points.iter().map(|p| p.k).collect();
    let breaks = segment_breaks(&ks);
    follow_in_segments(points, &breaks, q);
}

/// Where [`follow_segments`] splits a list of wave vectors: the first and last index and
/// every corner and every pass through Gamma in between (a list shorter than 3 is one
/// segment, `[0, n - 1]`; an empty one has none).
fn segment_breaks(ks: &[[f64; 3]]) -> Vec<usize> {
    let n = ks.len();
    if n < 3 {
        return (0..n.min(2)).map(|i| i * (n - 1)).collect();
    }
    let d = |i: usize| -> [f64; 3] {
        let (a, b) = (ks[i], ks[i + 1]);
        [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
    };
    let mut breaks = vec![0usize];
    for i in 1..n - 1 {
        let (u, v) = (d(i - 1), d(i));
        let (nu, nv) = (norm(u), norm(v));
        if nu == 0.0 || nv == 0.0 {
            continue;
        }
        let cos = (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) / (nu * nv);
        if cos < 1.0 - 1e-9 {
            breaks.push(i);
        }
    }
    // a straight line through Gamma is two segments, each followed outward from its point
    // nearest Gamma: followed across Gamma in one pass, the TA and TO labels of an FCC [100]
    // sweep from -X to X came out swapped on the far side
    for i in 1..n - 1 {
        let (a, b, c) = (ks[i - 1], ks[i], ks[i + 1]);
        let (na, nb, nc) = (norm(a), norm(b), norm(c));
        let cross = [
            a[1] * c[2] - a[2] * c[1],
            a[2] * c[0] - a[0] * c[2],
            a[0] * c[1] - a[1] * c[0],
        ];
        let through_gamma =
            (a[0] * c[0] + a[1] * c[1] + a[2] * c[2]) < 0.0 && norm(cross) <= 1e-9 * na * nc;
        if nb < na && nb <= nc && through_gamma && !breaks.contains(&i) {
            breaks.push(i);
        }
    }
    breaks.sort_unstable();
    breaks.push(n - 1);
    breaks
}

/// [`follow_segments`] with the breaks of [`segment_breaks`].
fn follow_in_segments(points: &mut [BlochPoint], breaks: &[usize], q: f64) {
    if points.len() < 3 {
        follow_branches(points, q);
        return;
    }
    if breaks.len() == 2 {
        orient_and_follow(points, q);
        return;
    }
    // each segment starts from the points' own labels (a corner is shared by two segments)
    let own: Vec<Vec<crate::bloch::solve::Mode>> = points.iter().map(|p| p.modes.clone()).collect();
    for w in breaks.windows(2).rev() {
        let (a, b) = (w[0], w[1]);
        let seg = &mut points[a..=b];
        for (p, o) in seg.iter_mut().zip(&own[a..=b]) {
            p.modes.clone_from(o);
        }
        orient_and_follow(seg, q);
    }
}

/// Follows one straight segment from its end nearer Gamma.
fn orient_and_follow(seg: &mut [BlochPoint], q: f64) {
    if norm(seg[seg.len() - 1].k) < norm(seg[0].k) {
        seg.reverse();
        follow_branches(seg, q);
        seg.reverse();
    } else {
        follow_branches(seg, q);
    }
}

/// Clusters of coincident modes at one point (both roots of the modes agree): each mode's
/// entry is the first member of its cluster.
fn point_clusters(p: &BlochPoint) -> [usize; 6] {
    let mut cl = [0, 1, 2, 3, 4, 5];
    // |x - y| <= 1e-9 max(|x|, |y|), squared (no square roots: every point of a sweep)
    let close = |x: C64, y: C64| {
        let sc = x.norm_sqr().max(y.norm_sqr());
        (x - y).norm_sqr() <= 1e-18 * sc || sc == 0.0
    };
    for a in 0..6 {
        for b in 0..a {
            if close(p.modes[a].root.omega, p.modes[b].root.omega)
                && close(p.modes[a].partner.omega, p.modes[b].partner.omega)
            {
                cl[a] = cl[b];
            }
        }
    }
    for a in 0..6 {
        let mut r = cl[a];
        while cl[r] != r {
            r = cl[r];
        }
        cl[a] = r;
    }
    cl
}

/// Greedy matching in descending score order (ties: first candidate wins), the candidates
/// being (score, slot, target) triples; `take` accepts or rejects a candidate given the state,
/// and the scan ends after `need` acceptances. Equivalent to a stable sort followed by a scan,
/// without the sort.
fn greedy<const N: usize>(
    cands: &[(f64, usize, usize); N],
    len: usize,
    need: usize,
    mut take: impl FnMut(usize, usize) -> bool,
) {
    let mut used = [false; N];
    let mut taken = 0;
    while taken < need {
        let mut best: Option<usize> = None;
        for i in 0..len {
            if !used[i] && best.is_none_or(|b| cands[i].0 > cands[b].0) {
                best = Some(i);
            }
        }
        let Some(b) = best else { return };
        used[b] = true;
        // candidates that are rejected now stay rejected (the state only fills up)
        if take(cands[b].1, cands[b].2) {
            taken += 1;
        }
    }
}

/// Relabels the points so that labels follow the eigenvectors along the sweep.
///
/// Each of the six branches keeps a reference eigenvector, updated only at points where that
/// branch is not degenerate: at a degenerate point (a crossing, a symmetry point) the
/// eigensolver's basis of the cluster is arbitrary, so matching through it would scramble the
/// branches. Labels born inside a degenerate cluster (e.g. the acoustic triple at Gamma) are
/// provisional until the first point where the cluster has split; there the point's own
/// energy classification decides among them. Allocation-free: sweeps run it on every point.
pub fn follow_branches(points: &mut [BlochPoint], q: f64) {
    if let Some((first, rest)) = points.split_first_mut() {
        BranchFollower::new(first, q).feed(rest);
    }
}

/// The state of [`follow_branches`] between points, so that a sweep can hand it the points
/// chunk by chunk as they are solved.
struct BranchFollower {
    /// M = diag(1, 1, 1, q, q, q).
    w: [f64; 6],
    /// False where the first point has no six modes: nothing is followed.
    active: bool,
    labels: [Branch; 6],
    refs: [[C64; 6]; 6],
    /// where each reference came from: Some(b) = mode b (in solver order) of the previous
    /// point, whose overlaps with the current point were precomputed in parallel
    ref_src: [Option<usize>; 6],
    /// provisional group of each slot (Some(cluster id) while it has not split)
    provisional: [Option<usize>; 6],
    /// The M-normalised vectors of the last point fed that had six modes.
    prev_cv: [[C64; 6]; 6],
}

impl BranchFollower {
    /// Starts from the first point's own labels.
    fn new(first: &BlochPoint, q: f64) -> Self {
        const N: usize = 6;
        let w = [1.0, 1.0, 1.0, q, q, q];
        let active = first.modes.len() == N;
        if !active {
            return Self {
                w,
                active,
                labels: [Branch::LA; N],
                refs: [[C64::new(0.0, 0.0); 6]; N],
                ref_src: [None; N],
                provisional: [None; N],
                prev_cv: [[C64::new(0.0, 0.0); 6]; N],
            };
        }
        let cl0 = point_clusters(first);
        let refs: [[C64; 6]; N] =
            std::array::from_fn(|s| m_normalised(&first.modes[s].root.vector, &w));
        Self {
            w,
            active,
            labels: std::array::from_fn(|s| first.modes[s].branch),
            refs,
            ref_src: std::array::from_fn(Some),
            provisional: std::array::from_fn(|s| {
                (cl0.iter().filter(|&&c| c == cl0[s]).count() > 1).then_some(cl0[s])
            }),
            prev_cv: refs,
        }
    }

    /// Relabels `points`, the ones that follow those fed so far.
    fn feed(&mut self, points: &mut [BlochPoint]) {
        const N: usize = 6;
        if !self.active {
            return;
        }
        let w = self.w;
        // the per-point work that does not depend on the labels runs in parallel, in chunks
        const CHUNK: usize = 4096;
        let mut start = 0;
        while start < points.len() {
            let end = (start + CHUNK).min(points.len());
            let prep: Vec<Option<Prep>> = points[start..end]
                .par_iter()
                .map(|p| (p.modes.len() == N).then(|| Prep::new(p, &w)))
                .collect();
            let prev_cv = &self.prev_cv;
            let ovp: Vec<[[f64; N]; N]> = (0..end - start)
                .into_par_iter()
                .map(|j| {
                    let before = if j == 0 {
                        Some(prev_cv)
                    } else {
                        prep[j - 1].as_ref().map(|p| &p.cv)
                    };
                    match (before, &prep[j]) {
                        (Some(a), Some(b)) => overlaps(a, &b.cv, &w),
                        _ => [[f64::NAN; N]; N],
                    }
                })
                .collect();
            if let Some(Some(last)) = prep.last() {
                self.prev_cv = last.cv;
            }
            for (j, cur) in points[start..end].iter_mut().enumerate() {
                let Some(pp) = &prep[j] else {
                    self.ref_src = [None; N];
                    continue;
                };
                let (cl, cv) = (pp.cl, pp.cv);
                // |<ref_s, cur_b>_M|^2 for every slot and mode: precomputed where the
                // reference is the previous point's vector
                let mut ov = [[0.0; N]; N];
                for s in 0..N {
                    ov[s] = match self.ref_src[s] {
                        Some(a) if !ovp[j][a][0].is_nan() => ovp[j][a],
                        _ => overlaps(&[self.refs[s]; 1], &cv, &w)[0],
                    };
                }
                if !follow_one(
                    cur,
                    &cl,
                    &cv,
                    &ov,
                    &mut self.labels,
                    &mut self.refs,
                    &mut self.ref_src,
                    &mut self.provisional,
                ) {
                    self.ref_src = [None; N];
                }
            }
            start = end;
        }
    }
}

/// M-normalised copy of a vector (M = diag(w)): overlaps become one inner product each.
fn m_normalised(v: &[C64; 6], w: &[f64; 6]) -> [C64; 6] {
    let s: f64 = (0..6).map(|i| w[i] * v[i].norm_sqr()).sum::<f64>().sqrt();
    if s > 0.0 {
        let inv = 1.0 / s;
        v.map(|c| c * inv)
    } else {
        *v
    }
}

/// |<a_s, b_t>_M|^2 for M-normalised vectors.
fn overlaps<const R: usize>(a: &[[C64; 6]; R], b: &[[C64; 6]; 6], w: &[f64; 6]) -> [[f64; 6]; R] {
    let mut ov = [[0.0; 6]; R];
    for s in 0..R {
        let wa: [C64; 6] = std::array::from_fn(|i| a[s][i].conj() * w[i]);
        for t in 0..6 {
            let (mut re, mut im) = (0.0, 0.0);
            for i in 0..6 {
                let (x, y) = (wa[i], b[t][i]);
                re += x.re * y.re - x.im * y.im;
                im += x.re * y.im + x.im * y.re;
            }
            ov[s][t] = re * re + im * im;
        }
    }
    ov
}

/// Label-independent data of one point: its clusters and M-normalised vectors.
struct Prep {
    cl: [usize; 6],
    cv: [[C64; 6]; 6],
}

impl Prep {
    fn new(p: &BlochPoint, w: &[f64; 6]) -> Self {
        Prep {
            cl: point_clusters(p),
            cv: std::array::from_fn(|b| m_normalised(&p.modes[b].root.vector, w)),
        }
    }
}

/// One step of [`follow_branches`]: matches the current point's modes to the slots, relabels
/// and reorders them, and moves the references on. Returns false (point left with its own
/// labels, references untouched) if no complete matching exists.
#[allow(clippy::too_many_arguments)]
fn follow_one(
    cur: &mut BlochPoint,
    cl: &[usize; 6],
    cv: &[[C64; 6]; 6],
    ov: &[[f64; 6]; 6],
    labels: &mut [Branch; 6],
    refs: &mut [[C64; 6]; 6],
    ref_src: &mut [Option<usize>; 6],
    provisional: &mut [Option<usize>; 6],
) -> bool {
    const N: usize = 6;
    if cl == &[0, 1, 2, 3, 4, 5] && provisional.iter().all(Option::is_none) {
        if let Some(member_slot) = mutual_best(ov) {
            // no degeneracy anywhere: the greedy matching below would find exactly this
            for b in 0..N {
                let s = member_slot[b];
                cur.modes[b].branch = labels[s];
                refs[s] = cv[b];
                ref_src[s] = Some(b);
            }
            sort_by_branch(cur);
            return true;
        }
    }
    {
        // overlap of each slot's reference with each current cluster (sum over members)
        let mut o = [[0.0; N]; N];
        for s in 0..N {
            for b in 0..N {
                o[s][cl[b]] += ov[s][b];
            }
        }
        let mut cap = [0usize; N];
        for &c in cl {
            cap[c] += 1;
        }
        let slot_cluster = match top_choices(&o, cl, &cap) {
            Some(sc) => sc,
            None => {
                let mut cands = [(0.0, 0, 0); N * N];
                let mut len = 0;
                for s in 0..N {
                    for c in 0..N {
                        if cl[c] == c {
                            cands[len] = (o[s][c], s, c);
                            len += 1;
                        }
                    }
                }
                let mut slot_cluster = [usize::MAX; N];
                greedy(&cands, len, N, |s, c| {
                    if slot_cluster[s] != usize::MAX || cap[c] == 0 {
                        return false;
                    }
                    slot_cluster[s] = c;
                    cap[c] -= 1;
                    true
                });
                slot_cluster
            }
        };
        // within each current cluster, members to slots by individual overlap
        let mut member_slot = [usize::MAX; N];
        let mut n_slots_of = [0usize; N];
        for &c in &slot_cluster {
            if c < N {
                n_slots_of[c] += 1;
            }
        }
        let mut sub = [(0.0, 0, 0); N * N];
        for c in 0..N {
            if cl[c] != c {
                continue;
            }
            let n_slots = n_slots_of[c];
            if n_slots == 1 && cl.iter().filter(|&&x| x == c).count() == 1 {
                // a single mode and a single slot: nothing to match
                if let Some(s) = (0..N).find(|&s| slot_cluster[s] == c) {
                    member_slot[c] = s;
                }
                continue;
            }
            let mut len = 0;
            for s in (0..N).filter(|&s| slot_cluster[s] == c) {
                for b in (0..N).filter(|&b| cl[b] == c) {
                    sub[len] = (ov[s][b], s, b);
                    len += 1;
                }
            }
            let mut used_s = [false; N];
            greedy(&sub, len, n_slots, |s, b| {
                if used_s[s] || member_slot[b] != usize::MAX {
                    return false;
                }
                used_s[s] = true;
                member_slot[b] = s;
                true
            });
        }
        if member_slot.contains(&usize::MAX) {
            return false; // cannot happen with six modes; keep the point's own labels
        }
        // provisional groups that have split here: the point's own labels decide
        let any_provisional = provisional.iter().any(Option::is_some);
        for g in (0..N).filter(|_| any_provisional) {
            if !provisional.contains(&Some(g)) {
                continue;
            }
            let group: [bool; N] = std::array::from_fn(|s| provisional[s] == Some(g));
            let in_group = |s: usize| group[s];
            let n_slots = (0..N).filter(|&s| in_group(s)).count();
            let members = || (0..N).filter(|&b| in_group(member_slot[b]));
            // split: the group's modes no longer form one cluster
            let first_cl = members().next().map(|b| cl[b]);
            let split = members().count() == n_slots && members().any(|b| Some(cl[b]) != first_cl);
            if !split {
                continue;
            }
            let mut want = [0usize; 4];
            let mut have = [0usize; 4];
            for s in (0..N).filter(|&s| in_group(s)) {
                want[labels[s].order()] += 1;
            }
            for b in members() {
                have[cur.modes[b].branch.order()] += 1;
            }
            if want == have {
                for b in members() {
                    labels[member_slot[b]] = cur.modes[b].branch;
                }
            }
            for s in 0..N {
                if in_group(s) {
                    provisional[s] = None;
                }
            }
        }
        for b in 0..N {
            cur.modes[b].branch = labels[member_slot[b]];
        }
        for b in 0..N {
            let s = member_slot[b];
            // references move on where the branch is not degenerate, or degenerate only with
            // its own kind (a symmetric TA or TO pair): never through a mixed crossing
            let same_kind = (0..N)
                .filter(|&o| cl[o] == cl[b])
                .all(|o| cur.modes[o].branch == cur.modes[b].branch);
            if same_kind && provisional[s].is_none() {
                refs[s] = cv[b];
                ref_src[s] = Some(b);
            } else {
                ref_src[s] = None;
            }
        }
        sort_by_branch(cur);
    }
    true
}

/// Each slot's strictly best cluster, when every cluster is chosen by exactly as many slots as
/// it has members: the greedy capacity-constrained matching in descending order then gives
/// exactly this (no slot's better choice is ever full). None otherwise.
fn top_choices(o: &[[f64; 6]; 6], cl: &[usize; 6], cap: &[usize; 6]) -> Option<[usize; 6]> {
    let mut demand = [0usize; 6];
    let mut choice = [0usize; 6];
    for s in 0..6 {
        let mut best: Option<usize> = None;
        let mut strict = true;
        for c in (0..6).filter(|&c| cl[c] == c) {
            match best {
                Some(b) if o[s][c] == o[s][b] => strict = false,
                Some(b) if o[s][c] < o[s][b] => {}
                _ => {
                    best = Some(c);
                    strict = true;
                }
            }
        }
        let b = best?;
        if !strict {
            return None;
        }
        choice[s] = b;
        demand[b] += 1;
    }
    (demand == *cap).then_some(choice)
}

/// Output order: LA, TA, LO, TO, then by Re w.
fn sort_by_branch(p: &mut BlochPoint) {
    crate::bloch::solve::sort_modes(&mut p.modes);
}

/// The matching slot -> mode when every slot's strictly largest overlap is a distinct mode
/// whose own strictly largest overlap is that slot (then a greedy matching in descending order
/// picks exactly these pairs); None otherwise. Returns the slot of each mode.
fn mutual_best(ov: &[[f64; 6]; 6]) -> Option<[usize; 6]> {
    let mut member_slot = [usize::MAX; 6];
    for s in 0..6 {
        let mut b = 0;
        for t in 1..6 {
            if ov[s][t] > ov[s][b] {
                b = t;
            }
        }
        // strict in the row and in the column, and not taken
        let strict_row = (0..6).all(|t| t == b || ov[s][t] < ov[s][b]);
        let strict_col = (0..6).all(|r| r == s || ov[r][b] < ov[s][b]);
        if !strict_row || !strict_col || member_slot[b] != usize::MAX {
            return None;
        }
        member_slot[b] = s;
    }
    Some(member_slot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qep::cabs;

    /// The pipelined sweep of a straight segment (solved in chunks of continuation runs,
    /// followed beside the next chunk's solve) labels and orders every point as following
    /// the whole list of points solved alone
    /// does, outward and inward, across several chunks and through BCC's crossings along
    /// [110] (where following reorders the modes of about a sixth of the points).
    #[test]
    fn pipelined_sweep_labels_as_the_whole_list() {
        let law = crate::model::ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap();
        let model = crate::model::Model::new(crate::model::Lattice::bcc(), law, 0.4).unwrap();
        let solver = BlochSolver::new(model).unwrap();
        let dir = [1.0, 1.0, 0.0];
        let n = 2 * PIPELINE_CHUNK + 77;
        let out = straight_line(dir, &linspace(1e-3, 2.0, n));
        let inward: Vec<[f64; 3]> = out.iter().rev().copied().collect();
        for ks in [out, inward] {
            let swept = solver.sweep(&ks, Some(dir)).unwrap();
            let mut whole: Vec<BlochPoint> = ks
                .iter()
                .map(|&k| solver.solve(k, Some(dir)).unwrap())
                .collect();
            follow_segments(&mut whole, solver.model.q);
            assert_eq!(swept.points.len(), n);
            let mut relabelled = 0;
            for (p, w) in swept.points.iter().zip(&whole) {
                assert_eq!(p.point.k, w.k);
                // the sweep's points are continued from their neighbours, the list's solved
                // alone: the same roots to rounding, and the same labels
                for (a, b) in p.point.modes.iter().zip(&w.modes) {
                    assert_eq!(a.branch, b.branch);
                    assert!(cabs(a.root.omega - b.root.omega) <= 1e-14 * cabs(b.root.omega));
                }
                let own = solver.solve(w.k, Some(dir)).unwrap();
                relabelled += usize::from(
                    own.modes
                        .iter()
                        .zip(&w.modes)
                        .any(|(a, b)| a.root.omega != b.root.omega),
                );
            }
            // the following changed something: the test is not comparing own labels only
            assert!(relabelled > 0);
        }
    }

    /// The chunks cover the sweep in order, short at both ends.
    #[test]
    fn pipeline_chunks_cover_the_sweep_short_at_both_ends() {
        for n in [0, 1, 2047, 2048, 2049, 10_240, 10_241, 12_289, 100_000] {
            let c = pipeline_chunks(n);
            assert_eq!(c.iter().map(|r| r.len()).sum::<usize>(), n);
            for w in c.windows(2) {
                assert_eq!(w[0].end, w[1].start);
            }
            assert!(c
                .iter()
                .all(|r| !r.is_empty() && r.len() <= PIPELINE_CHUNK_LONG));
            if n > 0 {
                assert_eq!(c[0].len(), PIPELINE_CHUNK.min(n));
                assert!(c[c.len() - 1].len() <= PIPELINE_CHUNK);
            }
        }
        assert_eq!(
            pipeline_chunks(100_000).len(),
            2 + (100_000usize - 2 * 2048).div_ceil(8192)
        );
    }

    /// A fixed pseudo-random sequence in [0, 1) (64-bit LCG): reproducible test tables.
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Greedy matching in descending order on a 6x6 score table (the reference).
    fn greedy_reference(ov: &[[f64; 6]; 6]) -> [usize; 6] {
        let mut c: Vec<(f64, usize, usize)> = Vec::new();
        for s in 0..6 {
            for b in 0..6 {
                c.push((ov[s][b], s, b));
            }
        }
        c.sort_by(|x, y| y.0.total_cmp(&x.0));
        let (mut used_s, mut slot) = ([false; 6], [usize::MAX; 6]);
        for (_, s, b) in c {
            if !used_s[s] && slot[b] == usize::MAX {
                used_s[s] = true;
                slot[b] = s;
            }
        }
        slot
    }

    #[test]
    fn mutual_best_agrees_with_greedy_or_declines() {
        // a fixed pseudo-random family of tables: near-permutation ones (accepted) and mixed
        // ones (declined or equal to the greedy answer)
        let mut rnd = uniform(12345);
        let (mut accepted, mut declined) = (0, 0);
        for case in 0..2000 {
            let perm = [
                (case % 6),
                (case + 2) % 6,
                (case + 4) % 6,
                (case + 1) % 6,
                (case + 3) % 6,
                (case + 5) % 6,
            ];
            let mix = if case % 2 == 0 { 0.2 } else { 1.0 };
            let mut ov = [[0.0; 6]; 6];
            for s in 0..6 {
                for b in 0..6 {
                    ov[s][b] = mix * rnd() + if b == perm[s] { 1.0 - mix } else { 0.0 };
                }
            }
            match mutual_best(&ov) {
                Some(m) => {
                    accepted += 1;
                    assert_eq!(m, greedy_reference(&ov), "case {case}");
                }
                None => declined += 1,
            }
        }
        assert!(accepted > 900 && declined > 100, "{accepted} / {declined}");
        // ties decline
        let mut ov = [[0.0; 6]; 6];
        for s in 0..6 {
            ov[s][s] = 1.0;
        }
        ov[0][1] = 1.0;
        assert!(mutual_best(&ov).is_none());
    }

    #[test]
    fn top_choices_agree_with_the_capacity_greedy_or_decline() {
        let mut rnd = uniform(99);
        let structures: [[usize; 6]; 4] = [
            [0, 1, 1, 3, 4, 4],
            [0, 0, 0, 3, 4, 5],
            [0, 1, 2, 3, 4, 5],
            [0, 1, 1, 3, 3, 5],
        ];
        let (mut accepted, mut declined) = (0, 0);
        for case in 0..4000 {
            let cl = structures[case % 4];
            let mut cap = [0usize; 6];
            for &c in &cl {
                cap[c] += 1;
            }
            let bias = if case % 3 == 0 { 0.0 } else { 2.0 };
            let mut o = [[0.0; 6]; 6];
            for s in 0..6 {
                for c in 0..6 {
                    if cl[c] == c {
                        o[s][c] = rnd() + if cl[s] == c { bias } else { 0.0 };
                    }
                }
            }
            // reference: stable sort, then scan with capacities
            let mut cands = Vec::new();
            for s in 0..6 {
                for c in 0..6 {
                    if cl[c] == c {
                        cands.push((o[s][c], s, c));
                    }
                }
            }
            cands.sort_by(|x, y| y.0.total_cmp(&x.0));
            let (mut left, mut want) = (cap, [usize::MAX; 6]);
            for (_, s, c) in cands {
                if want[s] == usize::MAX && left[c] > 0 {
                    want[s] = c;
                    left[c] -= 1;
                }
            }
            match top_choices(&o, &cl, &cap) {
                Some(got) => {
                    accepted += 1;
                    assert_eq!(got, want, "case {case}");
                }
                None => declined += 1,
            }
        }
        assert!(accepted > 1000 && declined > 500, "{accepted} / {declined}");
    }
}
