//! Branch labels LA, TA, LO, TO (Section 4B) from the eigenvectors.
//!
//! Each mode's M-weighted energy splits into four parts: longitudinal translation |k.u|^2,
//! transverse translation, longitudinal rotation Q |k.theta|^2 and transverse rotation. The
//! six modes get the labels LA, TA, TA, LO, TO, TO that maximise the total matching energy
//! (an optimal assignment over the 180 distinct labellings), so every point carries exactly
//! the paper's six branches even where branches hybridise.
//!
//! Degeneracy-safe: for a cluster of coincident roots the eigenvectors are an arbitrary basis
//! of the cluster's subspace, so each member is scored with the cluster's mean energy split
//! (a basis-invariant trace). Coincident roots therefore never get labels that depend on the
//! eigensolver's arbitrary basis.

use crate::bloch::matrices::BlochQep;
use crate::bloch::solve::RawMode;
use crate::model::lattice::dot3;
use crate::qep::cabs;
use num_complex::Complex64 as C64;

/// The four branch families.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Branch {
    LA,
    TA,
    LO,
    TO,
}

impl Branch {
    pub const ALL: [Branch; 4] = [Branch::LA, Branch::TA, Branch::LO, Branch::TO];

    /// Output order LA, TA, LO, TO.
    pub fn order(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Branch::LA => "LA",
            Branch::TA => "TA",
            Branch::LO => "LO",
            Branch::TO => "TO",
        }
    }

    /// How many of the six modes carry this label.
    pub fn multiplicity(self) -> usize {
        match self {
            Branch::LA | Branch::LO => 1,
            Branch::TA | Branch::TO => 2,
        }
    }
}

impl std::fmt::Display for Branch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Energy fractions [LA, TA, LO, TO] of a real-form vector x (sums to 1).
pub fn energy_split(q: &BlochQep, x: &[C64; 6], dir: [f64; 3]) -> [f64; 4] {
    let (mut tu, mut tt) = (0.0, 0.0);
    let mut lu = C64::new(0.0, 0.0);
    let mut lt = C64::new(0.0, 0.0);
    for i in 0..3 {
        tu += q.m[i] * x[i].norm_sqr();
        tt += q.m[i + 3] * x[i + 3].norm_sqr();
        lu += x[i] * dir[i];
        lt += x[i + 3] * dir[i];
    }
    let la = q.m[0] * lu.norm_sqr();
    let lo = q.m[3] * lt.norm_sqr();
    let total = tu + tt;
    if total == 0.0 {
        return [0.25; 4];
    }
    [
        la / total,
        (tu - la).max(0.0) / total,
        lo / total,
        (tt - lo).max(0.0) / total,
    ]
}

/// Groups of indices whose reported roots coincide (relative 1e-9, or both exactly zero).
pub(crate) fn clusters(modes: &[RawMode]) -> Vec<Vec<usize>> {
    let n = modes.len();
    let mut group: Vec<usize> = (0..n).collect();
    for i in 0..n {
        for j in 0..i {
            // a cluster shares both roots of its modes (a static rotation and a free
            // translation both have a root at 0, but not the same partner)
            let close = |a: C64, b: C64| {
                let scale = cabs(a).max(cabs(b));
                cabs(a - b) <= 1e-9 * scale || scale == 0.0
            };
            if close(modes[i].slow.0, modes[j].slow.0) && close(modes[i].fast.0, modes[j].fast.0) {
                let (gi, gj) = (group[i], group[j]);
                for g in group.iter_mut() {
                    if *g == gi {
                        *g = gj;
                    }
                }
            }
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    for i in 0..n {
        if let Some(c) = out.iter_mut().find(|c| group[c[0]] == group[i]) {
            c.push(i);
        } else {
            out.push(vec![i]);
        }
    }
    out
}

/// Cluster-averaged energy splits of the six modes.
pub(crate) fn scores(q: &BlochQep, modes: &[RawMode], dir: [f64; 3]) -> Vec<[f64; 4]> {
    let raw: Vec<[f64; 4]> = modes
        .iter()
        .map(|m| energy_split(q, &m.slow.1, dir))
        .collect();
    let mut out = raw.clone();
    for c in clusters(modes) {
        if c.len() > 1 {
            let mut mean = [0.0; 4];
            for &i in &c {
                for t in 0..4 {
                    mean[t] += raw[i][t] / c.len() as f64;
                }
            }
            for &i in &c {
                out[i] = mean;
            }
        }
    }
    out
}

/// Labels maximising the total score, with multiplicities LA 1, TA 2, LO 1, TO 2
/// (exhaustive over the 180 distinct labellings; no allocation in the search).
pub fn assign(scores: &[[f64; 4]]) -> Vec<Branch> {
    if scores.len() != 6 {
        // not six modes (never for valid input): label each by its largest part
        return scores
            .iter()
            .map(|s| {
                let t = (0..4).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(0);
                Branch::ALL[t]
            })
            .collect();
    }
    // choose the three acoustic modes (20 ways); inside each triple the LA (and among the
    // others the LO) is the one with the largest L - T excess: exact, no search below that
    let mut best = (f64::NEG_INFINITY, [Branch::TO; 6]);
    for a in 0..6 {
        for b in a + 1..6 {
            for c in b + 1..6 {
                let acoustic = [a, b, c];
                let mut total = 0.0;
                let mut labels = [Branch::TO; 6];
                let (mut la, mut la_gain) = (a, f64::NEG_INFINITY);
                let (mut lo, mut lo_gain) = (0, f64::NEG_INFINITY);
                for i in 0..6 {
                    let s = &scores[i];
                    if acoustic.contains(&i) {
                        total += s[1];
                        labels[i] = Branch::TA;
                        if s[0] - s[1] > la_gain {
                            la_gain = s[0] - s[1];
                            la = i;
                        }
                    } else {
                        total += s[3];
                        if s[2] - s[3] > lo_gain {
                            lo_gain = s[2] - s[3];
                            lo = i;
                        }
                    }
                }
                total += la_gain + lo_gain;
                labels[la] = Branch::LA;
                labels[lo] = Branch::LO;
                if total > best.0 {
                    best = (total, labels);
                }
            }
        }
    }
    best.1.to_vec()
}

/// Branch labels of the six modes at one k.
pub(crate) fn classify(q: &BlochQep, modes: &[RawMode], dir: [f64; 3]) -> Vec<Branch> {
    assign(&scores(q, modes, dir))
}

/// Unit vector along `v` (or z for the zero vector).
pub fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = dot3(v, v).sqrt();
    if n > 0.0 {
        [v[0] / n, v[1] / n, v[2] / n]
    } else {
        [0.0, 0.0, 1.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignment_respects_multiplicities() {
        // all modes look like TA: still exactly LA, TA, TA, LO, TO, TO
        let s = vec![[0.1, 0.9, 0.0, 0.0]; 6];
        let mut labels = assign(&s);
        labels.sort_by_key(|b| b.order());
        assert_eq!(
            labels,
            vec![
                Branch::LA,
                Branch::TA,
                Branch::TA,
                Branch::LO,
                Branch::TO,
                Branch::TO
            ]
        );
    }

    #[test]
    fn assignment_picks_the_obvious() {
        let s = vec![
            [0.0, 0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 0.0],
        ];
        assert_eq!(
            assign(&s),
            vec![
                Branch::TO,
                Branch::LA,
                Branch::TA,
                Branch::LO,
                Branch::TO,
                Branch::TA
            ]
        );
    }
}
