//! Plane-wave spectra of finite modes (issue: Bloch projection).
//!
//! A mode U_p (6 DOF per sphere p at X_p) is expanded in Bloch waves exp(-j k.X) over the wave
//! vectors a block of its size supports (for a periodic block exactly its allowed k, which form
//! an orthogonal basis on the sites; for a free block the same grid). The amplitude at k is
//! c(k) = (1/N) sum_p U_p exp(+j k.X_p); its spectral weight is the M-weighted share of the
//! mode's norm, w(k) = N |c(k)|_M^2 / sum_p |U_p|_M^2, so that the weights sum to 1 (Parseval)
//! and a pure Bloch wave has weight 1 at its k.
//!
//! Degenerate clusters come out of an eigensolver as arbitrary mixtures of Bloch waves (k and -k
//! always share w). Within each cluster the basis is rotated into pure Bloch waves: the
//! projection of the cluster onto each k is mapped back into the cluster's span (least squares
//! on the cluster vectors), so every rotated vector is still a combination of computed modes,
//! and its weight at its k measures how translation-invariant the computed cluster is.

use crate::error::{Error, Result};
use crate::finite::block::{Block, Boundary};
use crate::model::Lattice;
use num_complex::Complex64 as C64;

/// The plane-wave grid of a block: the allowed wave vectors of its periodic twin.
pub fn wave_vector_grid(lattice: &Lattice, block: &Block) -> Result<Vec<[f64; 3]>> {
    refined_grid(lattice, block, 1)
}

/// The grid of a periodic block `refine` times larger per axis: `refine` = 2 resolves the
/// standing waves k = m pi / L of a free block (on a refined grid the plane waves are no longer
/// orthogonal on the sites, so weights must be normalised by their sum).
pub fn refined_grid(lattice: &Lattice, block: &Block, refine: usize) -> Result<Vec<[f64; 3]>> {
    let c = block.cells();
    let twin = Block::uniform(
        lattice,
        [c[0] * refine, c[1] * refine, c[2] * refine],
        Boundary::Periodic,
    )?;
    twin.allowed_wave_vectors()
}

/// Spectrum of one field: (weight, amplitude c(k)) per grid wave vector.
pub fn spectrum(
    positions: &[[f64; 3]],
    mass: &[f64; 6],
    field: &[[C64; 6]],
    ks: &[[f64; 3]],
) -> Vec<(f64, [C64; 6])> {
    let n = positions.len() as f64;
    let total: f64 = field
        .iter()
        .map(|u| (0..6).map(|i| mass[i] * u[i].norm_sqr()).sum::<f64>())
        .sum();
    ks.iter()
        .map(|k| {
            let mut c = [C64::new(0.0, 0.0); 6];
            for (x, u) in positions.iter().zip(field) {
                let ph = C64::from_polar(1.0, k[0] * x[0] + k[1] * x[1] + k[2] * x[2]);
                for i in 0..6 {
                    c[i] += u[i] * ph;
                }
            }
            for v in c.iter_mut() {
                *v /= n;
            }
            let w = if total > 0.0 {
                n * (0..6).map(|i| mass[i] * c[i].norm_sqr()).sum::<f64>() / total
            } else {
                0.0
            };
            (w, c)
        })
        .collect()
}

/// The dominant plane wave of a field: (index into `ks`, weight).
pub fn dominant(spec: &[(f64, [C64; 6])]) -> (usize, f64) {
    spec.iter().enumerate().fold(
        (0, -1.0),
        |best, (i, (w, _))| if *w > best.1 { (i, *w) } else { best },
    )
}

/// A mode after cluster rotation, with its plane-wave description.
#[derive(Debug, Clone)]
pub struct ProjectedMode {
    pub omega: C64,
    /// Per sphere [u; R theta], unit 2-norm.
    pub vector: Vec<[C64; 6]>,
    /// Dominant wave vector R k (folded to the shortest equivalent for display).
    pub k: [f64; 3],
    /// Its index in the grid.
    pub k_index: usize,
    /// Spectral weight at k (1 for a pure Bloch wave).
    pub weight: f64,
    /// The original mode's index, or the first member of its cluster.
    pub source: usize,
}

fn bloch_field(positions: &[[f64; 3]], k: [f64; 3], amp: &[C64; 6]) -> Vec<[C64; 6]> {
    positions
        .iter()
        .map(|x| {
            let ph = C64::from_polar(1.0, -(k[0] * x[0] + k[1] * x[1] + k[2] * x[2]));
            amp.map(|a| a * ph)
        })
        .collect()
}

fn dot(a: &[[C64; 6]], b: &[[C64; 6]]) -> C64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (0..6).map(|i| x[i].conj() * y[i]).sum::<C64>())
        .sum()
}

pub(crate) fn normalize_field(v: &mut [[C64; 6]]) {
    let n = dot(v, v).re.sqrt();
    if n > 0.0 {
        for u in v.iter_mut() {
            for c in u.iter_mut() {
                *c /= n;
            }
        }
    }
}

/// An orthonormal basis of the span of the cluster vectors: Gram-Schmidt (twice) that drops
/// dependent vectors (a defective zero cluster repeats its eigenvectors), so rank-deficient
/// clusters need no singular solve. Built once per cluster: rebuilding it for every Bloch
/// wave made `validate` cubic in the cluster size (the 774 zeros of FCC 4^3 at rK = 0 took
/// more than 300 s).
pub(crate) fn span_basis(vs: &[&[[C64; 6]]]) -> Result<Vec<Vec<[C64; 6]>>> {
    let mut basis: Vec<Vec<[C64; 6]>> = Vec::new();
    for v in vs {
        let mut q: Vec<[C64; 6]> = v.to_vec();
        let n0 = dot(&q, &q).re.sqrt();
        for _ in 0..2 {
            for b in &basis {
                let c = dot(b, &q);
                for (x, y) in q.iter_mut().zip(b) {
                    for i in 0..6 {
                        x[i] -= c * y[i];
                    }
                }
            }
        }
        let n = dot(&q, &q).re.sqrt();
        if n > 1e-8 * n0 && n.is_finite() {
            for x in q.iter_mut() {
                for c in x.iter_mut() {
                    *c /= n;
                }
            }
            basis.push(q);
        }
    }
    if basis.is_empty() {
        return Err(Error::Numerical("cluster has no nonzero vectors".into()));
    }
    Ok(basis)
}

/// Orthogonal projection of `target` onto the span of an orthonormal `basis`.
fn into_span(basis: &[Vec<[C64; 6]>], target: &[[C64; 6]]) -> Vec<[C64; 6]> {
    let mut out = vec![[C64::new(0.0, 0.0); 6]; target.len()];
    for b in basis {
        let c = dot(b, target);
        for (o, y) in out.iter_mut().zip(b) {
            for i in 0..6 {
                o[i] += c * y[i];
            }
        }
    }
    out
}

/// Shortest representative of k modulo the reciprocal lattice of `lattice` (cubic cell edge a):
/// the candidates k + (2 pi / a)(h, k, l), |h|,|k|,|l| <= 2, that leave exp(-j k.X) unchanged on
/// every site (site coordinates in units of a/2).
pub fn fold(lattice: &Lattice, sites: &[[i64; 3]], k: [f64; 3]) -> [f64; 3] {
    let Some(a) = lattice.cubic_cell_edge() else {
        return k;
    };
    let g = std::f64::consts::PI / a * 2.0;
    let mut best = k;
    let mut best_n = k.iter().map(|v| v * v).sum::<f64>();
    for h in -2i64..=2 {
        for kk in -2i64..=2 {
            for l in -2i64..=2 {
                // G . X = 2 pi (h sx + k sy + l sz) / 2 must be a multiple of 2 pi on all sites
                let ok = sites
                    .iter()
                    .all(|s| (h * s[0] + kk * s[1] + l * s[2]).rem_euclid(2) == 0);
                if !ok {
                    continue;
                }
                let c = [
                    k[0] + g * h as f64,
                    k[1] + g * kk as f64,
                    k[2] + g * l as f64,
                ];
                let n = c.iter().map(|v| v * v).sum::<f64>();
                if n < best_n - 1e-12 {
                    best = c;
                    best_n = n;
                }
            }
        }
    }
    best
}

/// What the rotation of a cluster needs of the block.
#[derive(Clone, Copy)]
struct Ctx<'a> {
    lattice: &'a Lattice,
    sites: &'a [[i64; 3]],
    pos: &'a [[f64; 3]],
    mass: &'a [f64; 6],
}

/// Splits a zero cluster into the first copies of its repeated vectors (a defective double
/// root is reported twice with one vector) and the members that are not repeated.
fn split_repeated(members: &[usize], vectors: &[Vec<[C64; 6]>]) -> (Vec<usize>, Vec<usize>) {
    let mut partner = vec![None; members.len()];
    for b in 0..members.len() {
        for a in 0..b {
            if partner[a].is_some() || partner[b].is_some() {
                continue;
            }
            let (va, vb) = (&vectors[members[a]], &vectors[members[b]]);
            let cos = dot(va, vb).norm() / (dot(va, va).re * dot(vb, vb).re).sqrt();
            if cos >= 1.0 - 1e-6 {
                partner[a] = Some(b);
                partner[b] = Some(a);
            }
        }
    }
    let mut firsts = Vec::new();
    let mut singles = Vec::new();
    for (i, p) in partner.iter().enumerate() {
        match p {
            Some(q) if *q > i => firsts.push(members[i]),
            Some(_) => {}
            None => singles.push(members[i]),
        }
    }
    (firsts, singles)
}

/// Relative size below which a member's amplitude at k adds no new Bloch wave.
const AMPLITUDE_RANK: f64 = 1e-3;

/// Rotates the span of the `members` into pure Bloch waves: the total weight per k, then as
/// many Bloch waves per k as the members carry. Returns the rotated modes and whether there
/// are as many as members.
fn rotate_cluster(
    ctx: Ctx<'_>,
    omegas: &[C64],
    vectors: &[Vec<[C64; 6]>],
    members: &[usize],
    ks: &[[f64; 3]],
) -> Result<(Vec<ProjectedMode>, bool)> {
    let Ctx {
        lattice,
        sites,
        pos,
        mass,
    } = ctx;
    let c = members.len();
    let mut out = Vec::new();
    if c == 0 {
        return Ok((out, true));
    }
    let specs: Vec<Vec<(f64, [C64; 6])>> = members
        .iter()
        .map(|&j| spectrum(pos, mass, &vectors[j], ks))
        .collect();
    let mut per_k: Vec<(usize, f64)> = (0..ks.len())
        .map(|ki| (ki, specs.iter().map(|s| s[ki].0).sum::<f64>()))
        .collect();
    per_k.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mean_omega = members.iter().map(|&j| omegas[j]).sum::<C64>() / c as f64;
    let vs: Vec<&[[C64; 6]]> = members.iter().map(|&j| vectors[j].as_slice()).collect();
    let basis = span_basis(&vs)?;
    for (ki, wsum) in per_k {
        if out.len() == c || wsum < 1e-6 {
            break;
        }
        // orthonormal amplitudes at this k (M-weighted Gram-Schmidt on the members' c(k))
        let mut amps: Vec<[C64; 6]> = Vec::new();
        let scale = specs
            .iter()
            .map(|s| s[ki].1.iter().map(|v| v.norm_sqr()).sum::<f64>())
            .fold(0.0, f64::max)
            .sqrt();
        for s in &specs {
            let mut a = s[ki].1;
            for _ in 0..2 {
                for b in &amps {
                    let proj: C64 = (0..6).map(|t| b[t].conj() * a[t] * mass[t]).sum();
                    for t in 0..6 {
                        a[t] -= proj * b[t];
                    }
                }
            }
            let nrm = (0..6)
                .map(|t| mass[t] * a[t].norm_sqr())
                .sum::<f64>()
                .sqrt();
            // a direction carried at 1e-5 is contamination from a nearly degenerate cluster
            // (vectors are accurate to residual / gap: SC 2x4x3 at zeta 1e-6, rK 2, rD 0.5,
            // Q 2: TO and LA roots at kz = +-pi/3 apart by 1.3e-6 relative; a third
            // amplitude at +pi/3 took the place of one at -pi/3, which was then missing)
            if nrm > AMPLITUDE_RANK * scale && amps.len() < 6 {
                amps.push(a.map(|v| v / nrm));
            }
        }
        for amp in amps {
            if out.len() == c {
                break;
            }
            let wave = bloch_field(pos, ks[ki], &amp);
            let mut v = into_span(&basis, &wave);
            normalize_field(&mut v);
            let spec = spectrum(pos, mass, &v, ks);
            out.push(ProjectedMode {
                omega: mean_omega,
                vector: v,
                k: fold(lattice, sites, ks[ki]),
                k_index: ki,
                weight: spec[ki].0,
                source: members[0],
            });
        }
    }
    let ok = out.len() == c;
    Ok((out, ok))
}

/// The modes of each cluster (by cluster id), clusters in order of their first member.
pub(crate) fn group_clusters(ids: &[usize]) -> Vec<Vec<usize>> {
    let mut done = vec![false; ids.len()];
    let mut out = Vec::new();
    for i in 0..ids.len() {
        if done[i] {
            continue;
        }
        let members: Vec<usize> = (i..ids.len())
            .filter(|&j| !done[j] && ids[j] == ids[i])
            .collect();
        for &j in &members {
            done[j] = true;
        }
        out.push(members);
    }
    out
}

/// Projects modes (grouped into clusters) onto the plane-wave grid. With `rotate`, each cluster
/// of more than one mode is rotated into pure Bloch waves (periodic blocks).
pub fn project_modes(
    lattice: &Lattice,
    block: &Block,
    mass: &[f64; 6],
    omegas: &[C64],
    vectors: &[Vec<[C64; 6]>],
    clusters: &[usize],
    rotate: bool,
) -> Result<Vec<ProjectedMode>> {
    let ks = wave_vector_grid(lattice, block)?;
    let pos = block.positions();
    let sites = block.sites();
    let ctx = Ctx {
        lattice,
        sites,
        pos,
        mass,
    };
    let mut out = Vec::new();
    for members in group_clusters(clusters) {
        if !rotate || members.len() == 1 {
            for &j in &members {
                let (ki, w) = dominant(&spectrum(pos, mass, &vectors[j], &ks));
                out.push(ProjectedMode {
                    omega: omegas[j],
                    vector: vectors[j].clone(),
                    k: fold(lattice, sites, ks[ki]),
                    k_index: ki,
                    weight: w,
                    source: j,
                });
            }
            continue;
        }
        let zero = members
            .iter()
            .all(|&j| omegas[j].norm() <= crate::finite::eigs::ZERO_ROOT_TOL);
        // a zero cluster mixes defective double roots (K U = D U = 0: rigid translations,
        // mechanisms), reported twice with one vector, and simple zeros (K U = 0 only, at
        // rK = 0): each part spans a translation-invariant space of its own, so each is
        // rotated apart and the double roots count twice at their k (SC 1x3x1 at rK = 0:
        // rotating them together put 8 and 5 zeros at +-k where the unit cell has 5 and 5)
        // Critically damped roots are defective double roots too (one vector for two roots:
        // the proportional path maps lambda^2 + 2 lambda + 1 = 0 to both, FCC 2x2x3 at
        // zeta 1, rK = rD = 0 has them at w = j), so every cluster is split the same way
        let (firsts, singles) = split_repeated(&members, vectors);
        if !firsts.is_empty() {
            let (doubles, ok) = rotate_cluster(ctx, omegas, vectors, &firsts, &ks)?;
            let (simple, ok2) = rotate_cluster(ctx, omegas, vectors, &singles, &ks)?;
            if ok && ok2 {
                for m in doubles {
                    out.push(m.clone());
                    out.push(m);
                }
                out.extend(simple);
                continue;
            }
        }
        let c = members.len();
        let (mut found, _) = rotate_cluster(ctx, omegas, vectors, &members, &ks)?;
        // free modes (w = 0: Kbar U = Dbar U = 0) are double roots sharing one vector each
        // (a Jordan chain of the linearisation): repeat the vectors for the second copies
        let base = found.len();
        if base > 0 && base < c && zero {
            for t in 0..c - base {
                let again = found[t % base].clone();
                found.push(again);
            }
        }
        if found.len() < c {
            let mean_omega = members.iter().map(|&j| omegas[j]).sum::<C64>() / c as f64;
            return Err(Error::Numerical(format!(
                "cluster of {c} modes near w = {mean_omega} spans only {} Bloch waves",
                found.len()
            )));
        }
        out.extend(found);
    }
    Ok(out)
}
