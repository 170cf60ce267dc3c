//! Sweeps over many wave vectors: solved in parallel (rayon), then branches followed by
//! eigenvector continuity so that curves do not jump where branches cross or hybridise.

use crate::bloch::branches::Branch;
use crate::bloch::solve::{BlochPoint, BlochSolver};
use crate::error::Result;
use crate::model::units::khat_from_rk;
use crate::qep::cabs;
use num_complex::Complex64 as C64;
use rayon::prelude::*;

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
    pub fn sweep(&self, ks: &[[f64; 3]], direction: Option<[f64; 3]>) -> Result<Sweep> {
        let points: Vec<BlochPoint> = ks
            .par_iter()
            .map(|&k| self.solve(k, direction))
            .collect::<Result<Vec<_>>>()?;
        let mut points = points;
        follow_segments(&mut points, self.model.q);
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
}

fn m_overlap(q: f64, a: &[C64; 6], b: &[C64; 6]) -> f64 {
    let mut s = C64::new(0.0, 0.0);
    let (mut na, mut nb) = (0.0, 0.0);
    for i in 0..6 {
        let w = if i < 3 { 1.0 } else { q };
        s += a[i].conj() * b[i] * w;
        na += w * a[i].norm_sqr();
        nb += w * b[i].norm_sqr();
    }
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        s.norm_sqr() / (na * nb)
    }
}

/// Splits a list of wave vectors into straight segments (a path through symmetry points turns
/// at each point) and follows branches inside each one, starting from its end nearer Gamma, where
/// the energy classification is cleanest. Labels are not carried around corners: a sheet that
/// starts LO at Gamma may reach the next Gamma as an acoustic branch, and labelling it LO there
/// would be wrong. Corner points take the labels of the segment that ends there.
pub fn follow_segments(points: &mut [BlochPoint], q: f64) {
    let n = points.len();
    if n < 3 {
        follow_branches(points, q);
        return;
    }
    let d = |i: usize| -> [f64; 3] {
        let (a, b) = (points[i].k, points[i + 1].k);
        [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
    };
    let mut breaks = vec![0usize];
    for i in 1..n - 1 {
        let (u, v) = (d(i - 1), d(i));
        let nu = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        let nv = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if nu == 0.0 || nv == 0.0 {
            continue;
        }
        let cos = (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) / (nu * nv);
        if cos < 1.0 - 1e-9 {
            breaks.push(i);
        }
    }
    breaks.push(n - 1);
    // each segment starts from the points' own labels (a corner is shared by two segments)
    let own: Vec<Vec<crate::bloch::solve::Mode>> = points.iter().map(|p| p.modes.clone()).collect();
    for w in breaks.windows(2).rev() {
        let (a, b) = (w[0], w[1]);
        let seg = &mut points[a..=b];
        for (p, o) in seg.iter_mut().zip(&own[a..=b]) {
            p.modes = o.clone();
        }
        let norm = |k: [f64; 3]| (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt();
        if norm(seg[seg.len() - 1].k) < norm(seg[0].k) {
            seg.reverse();
            follow_branches(seg, q);
            seg.reverse();
        } else {
            follow_branches(seg, q);
        }
    }
}

/// Clusters of coincident modes at one point (both roots of the modes agree).
fn point_clusters(p: &BlochPoint) -> Vec<usize> {
    let n = p.modes.len();
    let mut cl: Vec<usize> = (0..n).collect();
    for a in 0..n {
        for b in 0..a {
            let close = |x: C64, y: C64| {
                let sc = cabs(x).max(cabs(y));
                cabs(x - y) <= 1e-9 * sc || sc == 0.0
            };
            if close(p.modes[a].root.omega, p.modes[b].root.omega)
                && close(p.modes[a].partner.omega, p.modes[b].partner.omega)
            {
                cl[a] = cl[b];
            }
        }
    }
    // canonical: each mode points at the first member of its cluster
    for a in 0..n {
        let mut r = cl[a];
        while cl[r] != r {
            r = cl[r];
        }
        cl[a] = r;
    }
    cl
}

/// Relabels the points so that labels follow the eigenvectors along the sweep.
///
/// Each of the six branches keeps a reference eigenvector, updated only at points where that
/// branch is not degenerate: at a degenerate point (a crossing, a symmetry point) the
/// eigensolver's basis of the cluster is arbitrary, so matching through it would scramble the
/// branches. Labels born inside a degenerate cluster (e.g. the acoustic triple at Gamma) are
/// provisional until the first point where the cluster has split; there the point's own
/// energy classification decides among them.
pub fn follow_branches(points: &mut [BlochPoint], q: f64) {
    let Some(first) = points.first() else { return };
    if first.modes.len() != 6 {
        return;
    }
    let cl0 = point_clusters(first);
    let mut labels: Vec<Branch> = first.modes.iter().map(|m| m.branch).collect();
    let mut refs: Vec<[C64; 6]> = first.modes.iter().map(|m| m.root.vector).collect();
    // provisional group of each slot (Some(cluster id) while it has not split)
    let mut provisional: Vec<Option<usize>> = (0..6)
        .map(|s| {
            if cl0.iter().filter(|&&c| c == cl0[s]).count() > 1 {
                Some(cl0[s])
            } else {
                None
            }
        })
        .collect();
    for i in 1..points.len() {
        let cur = &mut points[i];
        if cur.modes.len() != 6 {
            continue;
        }
        let cl = point_clusters(cur);
        let n = 6;
        // M-normalised copies: overlaps become one inner product each
        let mnorm = |v: &[C64; 6]| -> [C64; 6] {
            let s: f64 = (0..6)
                .map(|i| if i < 3 { 1.0 } else { q } * v[i].norm_sqr())
                .sum::<f64>()
                .sqrt();
            if s > 0.0 {
                v.map(|c| c / s)
            } else {
                *v
            }
        };
        let cv: Vec<[C64; 6]> = cur.modes.iter().map(|m| mnorm(&m.root.vector)).collect();
        let rv: Vec<[C64; 6]> = refs.iter().map(mnorm).collect();
        let ov = |a: &[C64; 6], b: &[C64; 6]| -> f64 {
            let mut s = C64::new(0.0, 0.0);
            for i in 0..6 {
                s += a[i].conj() * b[i] * if i < 3 { 1.0 } else { q };
            }
            s.norm_sqr()
        };
        // overlap of each slot's reference with each current cluster
        let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(36);
        for s in 0..n {
            for c in 0..n {
                if cl[c] != c {
                    continue;
                }
                let o: f64 = (0..n)
                    .filter(|&b| cl[b] == c)
                    .map(|b| m_overlap(q, &refs[s], &cur.modes[b].root.vector))
                    .sum();
                pairs.push((o, s, c));
            }
        }
        pairs.sort_by(|x, y| y.0.total_cmp(&x.0));
        let mut cap: Vec<usize> = (0..n)
            .map(|c| cl.iter().filter(|&&x| x == c).count())
            .collect();
        let mut slot_cluster = vec![usize::MAX; n];
        for (_, s, c) in pairs {
            if slot_cluster[s] != usize::MAX || cap[c] == 0 {
                continue;
            }
            slot_cluster[s] = c;
            cap[c] -= 1;
        }
        // within each current cluster, members to slots by individual overlap
        let mut member_slot = vec![usize::MAX; n];
        for c in 0..n {
            if cl[c] != c {
                continue;
            }
            let slots: Vec<usize> = (0..n).filter(|&s| slot_cluster[s] == c).collect();
            let members: Vec<usize> = (0..n).filter(|&b| cl[b] == c).collect();
            let mut sub: Vec<(f64, usize, usize)> = Vec::new();
            for &s in &slots {
                for &b in &members {
                    sub.push((ov(&rv[s], &cv[b]), s, b));
                }
            }
            sub.sort_by(|x, y| y.0.total_cmp(&x.0));
            let mut used_s = vec![false; n];
            for (_, s, b) in sub {
                if used_s[s] || member_slot[b] != usize::MAX {
                    continue;
                }
                used_s[s] = true;
                member_slot[b] = s;
            }
        }
        if member_slot.contains(&usize::MAX) {
            continue; // cannot happen with six modes; keep the point's own labels
        }
        // provisional groups that have split here: the point's own labels decide
        let mut groups: Vec<usize> = provisional.iter().flatten().copied().collect();
        groups.sort();
        groups.dedup();
        for g in groups {
            let slots: Vec<usize> = (0..n).filter(|&s| provisional[s] == Some(g)).collect();
            let members: Vec<usize> = (0..n)
                .filter(|&b| slots.contains(&member_slot[b]))
                .collect();
            // split: the group's modes no longer form one cluster
            let first_cl = members.first().map(|&b| cl[b]);
            let split =
                members.len() == slots.len() && members.iter().any(|&b| Some(cl[b]) != first_cl);
            if !split {
                continue;
            }
            let mut want: Vec<Branch> = slots.iter().map(|&s| labels[s]).collect();
            let mut have: Vec<Branch> = members.iter().map(|&b| cur.modes[b].branch).collect();
            want.sort_by_key(|b| b.order());
            have.sort_by_key(|b| b.order());
            if want == have {
                for &b in &members {
                    labels[member_slot[b]] = cur.modes[b].branch;
                }
            }
            for &s in &slots {
                provisional[s] = None;
            }
        }
        for b in 0..n {
            let s = member_slot[b];
            cur.modes[b].branch = labels[s];
        }
        for b in 0..n {
            let s = member_slot[b];
            // references move on where the branch is not degenerate, or degenerate only with
            // its own kind (a symmetric TA or TO pair): never through a mixed crossing
            let same_kind = (0..n)
                .filter(|&o| cl[o] == cl[b])
                .all(|o| cur.modes[o].branch == cur.modes[b].branch);
            if same_kind && provisional[s].is_none() {
                refs[s] = cur.modes[b].root.vector;
            }
        }
        cur.modes.sort_by(|x, y| {
            x.branch
                .order()
                .cmp(&y.branch.order())
                .then(x.root.omega.re.total_cmp(&y.root.omega.re))
        });
    }
}
