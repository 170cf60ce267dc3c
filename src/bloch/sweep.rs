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
        follow_branches(&mut points, self.model.q);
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

/// Relabels each point's modes so that labels follow the eigenvectors from the previous point.
/// Coincident roots are treated as one subspace (their summed overlap), so the arbitrary basis
/// of a degenerate cluster cannot scramble labels.
pub fn follow_branches(points: &mut [BlochPoint], q: f64) {
    for i in 1..points.len() {
        let (before, after) = points.split_at_mut(i);
        let prev = &before[i - 1];
        let cur = &mut after[0];
        if prev.modes.len() != 6 || cur.modes.len() != 6 {
            continue;
        }
        // clusters of the current point
        let n = cur.modes.len();
        let mut cl: Vec<usize> = (0..n).collect();
        for a in 0..n {
            for b in 0..a {
                let (x, y) = (cur.modes[a].root.omega, cur.modes[b].root.omega);
                let sc = cabs(x).max(cabs(y));
                if cabs(x - y) <= 1e-9 * sc || sc == 0.0 {
                    cl[a] = cl[b];
                }
            }
        }
        // overlap of each previous mode with each current cluster
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (a, pm) in prev.modes.iter().enumerate() {
            for c in 0..n {
                if cl[c] != c {
                    continue;
                }
                let o: f64 = (0..n)
                    .filter(|&b| cl[b] == c)
                    .map(|b| m_overlap(q, &pm.root.vector, &cur.modes[b].root.vector))
                    .sum();
                pairs.push((o, a, c));
            }
        }
        pairs.sort_by(|x, y| y.0.total_cmp(&x.0));
        let mut cap: Vec<usize> = (0..n)
            .map(|c| cl.iter().filter(|&&x| x == c).count())
            .collect();
        let mut taken = vec![false; n];
        // matched: previous mode a -> current cluster c
        let mut matched: Vec<(usize, usize)> = Vec::new();
        for (_, a, c) in pairs {
            if taken[a] || cap[c] == 0 {
                continue;
            }
            taken[a] = true;
            cap[c] -= 1;
            matched.push((a, c));
        }
        // clusters of the previous point: inside a degenerate cluster the eigenvectors (and so
        // the labels carried by continuity) are arbitrary; the current point's own labels decide
        // there when they use the same labels
        let mut pcl: Vec<usize> = (0..n).collect();
        for a in 0..n {
            for b in 0..a {
                let (x, y) = (prev.modes[a].root.omega, prev.modes[b].root.omega);
                let (xp, yp) = (prev.modes[a].partner.omega, prev.modes[b].partner.omega);
                let sc = cabs(x).max(cabs(y));
                if (cabs(x - y) <= 1e-9 * sc || sc == 0.0)
                    && cabs(xp - yp) <= 1e-9 * cabs(xp).max(cabs(yp)).max(f64::MIN_POSITIVE)
                {
                    pcl[a] = pcl[b];
                }
            }
        }
        let own: Vec<Branch> = cur.modes.iter().map(|m| m.branch).collect();
        let mut new_labels: Vec<Vec<Branch>> = vec![Vec::new(); n];
        for (a, c) in &matched {
            new_labels[*c].push(prev.modes[*a].branch);
        }
        let mut assigned: Vec<Option<Branch>> = vec![None; n];
        for c in 0..n {
            let members: Vec<usize> = (0..n).filter(|&b| cl[b] == c).collect();
            let mut labels = std::mem::take(&mut new_labels[c]);
            labels.sort_by_key(|b| b.order());
            for (b, l) in members.into_iter().zip(labels) {
                assigned[b] = Some(l);
            }
        }
        for p in 0..n {
            if pcl[p] != p {
                continue;
            }
            let group: Vec<usize> = (0..n).filter(|&a| pcl[a] == pcl[p]).collect();
            if group.len() < 2 {
                continue;
            }
            // current modes that descend from this previous cluster (through their clusters)
            let cl_ref = &cl;
            let targets: Vec<usize> = matched
                .iter()
                .filter(|(a, _)| group.contains(a))
                .flat_map(|(_, c)| (0..n).filter(move |&b| cl_ref[b] == *c))
                .collect::<std::collections::BTreeSet<usize>>()
                .into_iter()
                .collect();
            let mut want: Vec<Branch> = targets.iter().filter_map(|&b| assigned[b]).collect();
            let mut have: Vec<Branch> = targets.iter().map(|&b| own[b]).collect();
            want.sort_by_key(|b| b.order());
            have.sort_by_key(|b| b.order());
            if want == have {
                for &b in &targets {
                    assigned[b] = Some(own[b]);
                }
            }
        }
        for (b, l) in assigned.into_iter().enumerate() {
            if let Some(l) = l {
                cur.modes[b].branch = l;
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
