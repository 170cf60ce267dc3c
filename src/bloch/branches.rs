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

/// Cluster id of each of the six modes (the first member's index) for reported roots that
/// coincide (relative 1e-9, or both exactly zero).
pub(crate) fn cluster_ids(modes: &[RawMode; 6]) -> [usize; 6] {
    let mut group = [0, 1, 2, 3, 4, 5];
    for i in 0..6 {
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
    group
}

/// Cluster-averaged energy splits of the six modes.
pub(crate) fn scores(q: &BlochQep, modes: &[RawMode; 6], dir: [f64; 3]) -> [[f64; 4]; 6] {
    let raw: [[f64; 4]; 6] = std::array::from_fn(|i| energy_split(q, &modes[i].slow.1, dir));
    let group = cluster_ids(modes);
    let mut out = raw;
    for i in 0..6 {
        let members = group.iter().filter(|&&g| g == group[i]).count();
        if members > 1 {
            let mut mean = [0.0; 4];
            for (j, r) in raw.iter().enumerate() {
                if group[j] == group[i] {
                    for t in 0..4 {
                        mean[t] += r[t] / members as f64;
                    }
                }
            }
            out[i] = mean;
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
    // others the LO) is the one with the largest L - T excess: exact, no search below that.
    // total = sum_all TO + sum_acoustic (TA - TO) + max LA excess + max LO excess
    let to_all: f64 = scores.iter().map(|s| s[3]).sum();
    let gain_a: [f64; 6] = std::array::from_fn(|i| scores[i][1] - scores[i][3]);
    let la_x: [f64; 6] = std::array::from_fn(|i| scores[i][0] - scores[i][1]);
    let lo_x: [f64; 6] = std::array::from_fn(|i| scores[i][2] - scores[i][3]);
    let mut best = (f64::NEG_INFINITY, [0usize; 3], 0usize, 0usize);
    for a in 0..6 {
        for b in a + 1..6 {
            for c in b + 1..6 {
                let acoustic = [a, b, c];
                // first maximum wins ties, as in a scan in index order
                let mut la = a;
                for &i in &[b, c] {
                    if la_x[i] > la_x[la] {
                        la = i;
                    }
                }
                let mut lo = usize::MAX;
                for i in 0..6 {
                    if i != a && i != b && i != c && (lo == usize::MAX || lo_x[i] > lo_x[lo]) {
                        lo = i;
                    }
                }
                let total = to_all + gain_a[a] + gain_a[b] + gain_a[c] + la_x[la] + lo_x[lo];
                if total > best.0 {
                    best = (total, acoustic, la, lo);
                }
            }
        }
    }
    let (_, acoustic, la, lo) = best;
    let mut labels = [Branch::TO; 6];
    for i in acoustic {
        labels[i] = Branch::TA;
    }
    labels[la] = Branch::LA;
    labels[lo] = Branch::LO;
    labels.to_vec()
}

/// Branch labels of the six modes at one k.
pub(crate) fn classify(q: &BlochQep, modes: &[RawMode], dir: [f64; 3]) -> Vec<Branch> {
    match <&[RawMode; 6]>::try_from(modes) {
        Ok(six) => assign(&scores(q, six, dir)),
        // never for a solved point (always six modes): each by its largest part
        Err(_) => assign(
            &modes
                .iter()
                .map(|m| energy_split(q, &m.slow.1, dir))
                .collect::<Vec<_>>(),
        ),
    }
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
