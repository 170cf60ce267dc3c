//! Long-wave (small k) limits of the Bloch QEP, derived in closed form, beside Table 1.
//!
//! Expanding the pair form of eq. 4-5 for Rk -> 0 with unit direction e = k/|k|:
//!
//! ```text
//!   Kbar_uu = (Rk)^2 A,   A_ij = 4 sum_pairs (n.e)^2 [kn n_i n_j + kt (d_ij - n_i n_j)]
//!   Kbar_ut = (Rk) B,     B = 4 kt sum_pairs (n.e) N^x            (real form)
//!   Kbar_tt = C0,         C0 = 4 kt sum_pairs (I - n n)
//! ```
//!
//! The rotations follow the translations (theta = -C0^-1 B u Rk), so the acoustic waves see the
//! Schur complement K_ac = A - B^T C0^-1 B: w^2 = mu (Rk)^2 for each eigenpair (mu, e) of K_ac.
//! Their damping follows from first-order perturbation with the same vector:
//! Im w = (Rk)^2 e^T D_ac e / 2, D_ac the same construction with dn, dt (eq. 2-6, 2-7).
//! The optical modes at k = 0 solve Q lambda^2 + (e^T D0 e) lambda + e^T C0 e = 0.
//!
//! For FCC along <100> this gives Table 1 except its longitudinal damping: the derivation
//! (and the numerics) give Im w = 4 (1 + rD) zeta (Rk)^2, the paper prints 4 (1 + 4 rD).

use crate::model::{ContactLaw, Lattice, Model};
use faer::Mat;

/// One acoustic branch in the long-wave limit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AcousticLimit {
    /// Re w / (Rk): wave speed in units of R sqrt(kn/m).
    pub speed: f64,
    /// Im w / (Rk)^2.
    pub damping: f64,
    /// |e . k| of the polarisation (1: longitudinal, 0: transverse).
    pub longitudinal: f64,
}

/// One optical branch at k = 0.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OpticalLimit {
    pub omega_re: f64,
    pub omega_im: f64,
}

/// The small-k limit of all six branches along a direction.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SmallK {
    pub direction: [f64; 3],
    /// Sorted by speed: the fastest is the (quasi-)longitudinal one.
    pub acoustic: Vec<AcousticLimit>,
    pub optical: Vec<OpticalLimit>,
}

/// Effective continuum constants of Section 2 (eq. 2-6, 2-7), non-dimensional: moduli in units
/// of kn/R, viscosities in units of sqrt(kn m)/R, density in m/R^3.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Continuum {
    pub density: f64,
    pub lambda: f64,
    pub shear: f64,
    pub bulk: f64,
    pub kappa: f64,
    pub eta: f64,
}

type M3 = [[f64; 3]; 3];

fn mat3_mul(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                c[i][j] += a[i][k] * b[k][j];
            }
        }
    }
    c
}

fn transpose(a: &M3) -> M3 {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = a[j][i];
        }
    }
    t
}

fn blocks(lattice: &Lattice, e: [f64; 3], a: f64, b: f64) -> (M3, M3, M3) {
    let mut am = [[0.0; 3]; 3];
    let mut bm = [[0.0; 3]; 3];
    let mut c0 = [[0.0; 3]; 3];
    for &n in lattice.pair_normal_slice() {
        let ne = n[0] * e[0] + n[1] * e[1] + n[2] * e[2];
        let nx = crate::bloch::matrices::cross_matrix(n);
        for i in 0..3 {
            for j in 0..3 {
                let nn = n[i] * n[j];
                let id = if i == j { 1.0 } else { 0.0 };
                am[i][j] += 4.0 * ne * ne * (a * nn + b * (id - nn));
                bm[i][j] += 4.0 * b * ne * nx[i][j];
                c0[i][j] += 4.0 * b * (id - nn);
            }
        }
    }
    (am, bm, c0)
}

fn sym_eig3(a: &M3) -> (Vec<f64>, Vec<[f64; 3]>) {
    let m = Mat::<f64>::from_fn(3, 3, |i, j| 0.5 * (a[i][j] + a[j][i]));
    let e = m
        .self_adjoint_eigen(faer::Side::Lower)
        .expect("3x3 symmetric eigen");
    let vals: Vec<f64> = (0..3).map(|i| e.S().column_vector()[i]).collect();
    let vecs: Vec<[f64; 3]> = (0..3)
        .map(|j| [e.U()[(0, j)], e.U()[(1, j)], e.U()[(2, j)]])
        .collect();
    (vals, vecs)
}

fn inv3(a: &M3) -> Option<M3> {
    let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    if det == 0.0 {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let (r0, r1) = ((j + 1) % 3, (j + 2) % 3);
            let (c0, c1) = ((i + 1) % 3, (i + 2) % 3);
            inv[i][j] = (a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0]) / det;
        }
    }
    Some(inv)
}

/// Long-wave limits along `dir` from the closed forms above.
/// Returns `None` when the rotational stiffness C0 is singular (kt = 0: rotations are free or
/// purely viscous and do not follow the translations).
pub fn small_k(model: &Model, dir: [f64; 3]) -> Option<SmallK> {
    let e = crate::bloch::branches::unit(dir);
    let law: ContactLaw = model.law;
    let (ak, bk, ck) = blocks(&model.lattice, e, law.kn, law.kt);
    let (ad, bd, cd) = blocks(&model.lattice, e, law.dn, law.dt);
    let cinv = inv3(&ck)?;
    // Theta = -C0^-1 B  (rotation per unit translation, per Rk)
    let theta = {
        let t = mat3_mul(&cinv, &bk);
        t.map(|r| r.map(|v| -v))
    };
    // K_ac = A + B_ut Theta, with the real form's upper-right block -B: A - B Theta? derive:
    // rows u: A u + (-B) theta = (A - B Theta) u.
    let bt = mat3_mul(&bk, &theta);
    let mut kac = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            kac[i][j] = ak[i][j] - bt[i][j];
        }
    }
    // D_ac = A_D + Theta^T B_D + B_D^T Theta + Theta^T C_D Theta   (x = [u; Theta u])
    let tt = transpose(&theta);
    let t1 = mat3_mul(&tt, &bd);
    let t2 = mat3_mul(&transpose(&bd), &theta);
    let t3 = mat3_mul(&mat3_mul(&tt, &cd), &theta);
    let mut dac = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            dac[i][j] = ad[i][j] + t1[i][j] + t2[i][j] + t3[i][j];
        }
    }
    let (vals, vecs) = sym_eig3(&kac);
    // degenerate pairs: diagonalise D_ac inside the K_ac eigenspace
    let mut acoustic = Vec::new();
    let mut i = 0;
    while i < 3 {
        let mut j = i + 1;
        while j < 3 && (vals[j] - vals[i]).abs() <= 1e-12 * vals[2].abs().max(1e-300) {
            j += 1;
        }
        let basis: Vec<[f64; 3]> = vecs[i..j].to_vec();
        let c = basis.len();
        let mut dsub = [[0.0; 3]; 3];
        for a in 0..c {
            for b in 0..c {
                let mut s = 0.0;
                for p in 0..3 {
                    for r in 0..3 {
                        s += basis[a][p] * dac[p][r] * basis[b][r];
                    }
                }
                dsub[a][b] = s;
            }
        }
        let big = 1e6 * (1.0 + dsub.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())));
        for a in c..3 {
            dsub[a][a] = big * (a + 1) as f64; // uncoupled padding, sorted last
        }
        let (dv, dvec) = sym_eig3(&dsub);
        for a in 0..c {
            let mut pol = [0.0; 3];
            for b in 0..c {
                for p in 0..3 {
                    pol[p] += dvec[a][b] * basis[b][p];
                }
            }
            let lon = (pol[0] * e[0] + pol[1] * e[1] + pol[2] * e[2]).abs();
            acoustic.push(AcousticLimit {
                speed: vals[i].max(0.0).sqrt(),
                damping: dv[a] / 2.0,
                longitudinal: lon,
            });
        }
        i = j;
    }
    acoustic.sort_by(|a, b| b.speed.total_cmp(&a.speed));
    // optical at k = 0: C0 and D0 share eigenvectors when they are isotropic; use C0's
    let (cv, cvec) = sym_eig3(&ck);
    let optical = cv
        .iter()
        .zip(cvec.iter())
        .map(|(&kk, v)| {
            let mut d = 0.0;
            for p in 0..3 {
                for r in 0..3 {
                    d += v[p] * cd[p][r] * v[r];
                }
            }
            let (l, _) = crate::qep::small::quadratic_roots(
                model.q,
                d,
                kk,
                num_complex::Complex64::new(0.0, 1.0),
            );
            OpticalLimit {
                omega_re: l.im,
                omega_im: -l.re,
            }
        })
        .collect();
    Some(SmallK {
        direction: e,
        acoustic,
        optical,
    })
}

/// Section 2's continuum constants from the long-wave limit along `dir`
/// (rho c_L^2 = lambda + 2G, rho c_T^2 = G; Im w_L = (kappa + 2 eta) k^2 / 2 rho,
/// Im w_T = eta k^2 / 2 rho). Uses the fastest branch as longitudinal and the mean of the two
/// others as transverse.
pub fn continuum(model: &Model, limit: &SmallK) -> Option<Continuum> {
    let v = model.lattice.volume_per_sphere()?;
    let rho = 1.0 / v;
    let l = limit.acoustic.first()?;
    let t: Vec<_> = limit.acoustic.iter().skip(1).collect();
    let ct2 = t.iter().map(|a| a.speed * a.speed).sum::<f64>() / t.len() as f64;
    let bt = t.iter().map(|a| a.damping).sum::<f64>() / t.len() as f64;
    let shear = rho * ct2;
    let lambda = rho * l.speed * l.speed - 2.0 * shear;
    let eta = 2.0 * rho * bt;
    let kappa = 2.0 * rho * l.damping - 2.0 * eta;
    Some(Continuum {
        density: rho,
        lambda,
        shear,
        bulk: lambda + 2.0 * shear / 3.0,
        kappa,
        eta,
    })
}

/// Table 1 of the paper as printed (FCC, small k, along <100>):
/// (Re w_L/(Rk), Im w_L/(Rk)^2, Re w_T/(Rk), Im w_T/(Rk)^2, Re w_O, Im w_O).
pub fn table1_printed(zeta: f64, rk: f64, rd: f64, q: f64) -> [f64; 6] {
    [
        2.0 * (1.0 + rk).sqrt(),
        4.0 * (1.0 + 4.0 * rd) * zeta,
        2f64.sqrt() * (1.0 + rk).sqrt(),
        2.0 * (1.0 + rd) * zeta,
        4.0 / q * (q * rk - 16.0 * rd * rd * zeta * zeta).sqrt(),
        16.0 * rd * zeta / q,
    ]
}

/// Table 1 corrected by the derivation above: the longitudinal damping is 4 (1 + rD) zeta.
pub fn table1_corrected(zeta: f64, rk: f64, rd: f64, q: f64) -> [f64; 6] {
    let mut t = table1_printed(zeta, rk, rd, q);
    t[1] = 4.0 * (1.0 + rd) * zeta;
    t
}
