//! The companion linearisation of lambda^2 M + lambda D + K (cf. eq. 4-9, 4-10), solved by
//! faer's dense non-symmetric eigensolver. Scaled by gamma = sqrt(||K|| / ||M||)
//! (Fan, Lin and Van Dooren 2004) so that the pencil is balanced. Backward stable for the
//! linearisation, not for the QEP's small or lightly damped roots: the Bloch solver uses it
//! for starting values and as the baseline, then refines the roots on the QEP itself.

use crate::error::{Error, Result};
use faer::Mat;
use num_complex::Complex64 as C64;

/// All 2n eigenpairs (lambda, x) of a real QEP with diagonal M (x: the top half of the
/// linearisation's eigenvector).
pub fn companion_eig(m: &[f64], d: &[Vec<f64>], k: &[Vec<f64>]) -> Result<Vec<(C64, Vec<C64>)>> {
    companion_eig_with(m, d, k, fan_lin_van_dooren(m, k), false)
}

/// [`companion_eig`] by faer's complex eigensolver, for large blocks: faer 0.24.4's real
/// Schur form does not return on some of these companions (its 2x2 block swaps: the BCC 3x2x2
/// block with free, periodic, free axes at rK = rD = zeta = 0 ran for minutes at 288 x 288),
/// where the complex one takes 0.07 s. The price: conjugate pairs and real roots are no
/// longer exact, which the Bloch solver's dense path relies on (it keeps the real solver).
pub fn companion_eig_complex(
    m: &[f64],
    d: &[Vec<f64>],
    k: &[Vec<f64>],
) -> Result<Vec<(C64, Vec<C64>)>> {
    companion_eig_with(m, d, k, fan_lin_van_dooren(m, k), true)
}

/// gamma = sqrt(||K|| / ||M||) (Frobenius): the scaling of Fan, Lin and Van Dooren (2004).
fn fan_lin_van_dooren(m: &[f64], k: &[Vec<f64>]) -> f64 {
    let nm = m.iter().map(|v| v * v).sum::<f64>().sqrt();
    let nk = k.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
    if nk > 0.0 {
        (nk / nm).sqrt()
    } else {
        1.0
    }
}

/// All 2n eigenpairs (lambda, x) of the companion linearisation scaled by lambda = gamma mu
/// (gamma = 1: unscaled; the scaling studies of `analysis::tradeoff` use other gammas).
pub fn companion_eig_gamma(
    m: &[f64],
    d: &[Vec<f64>],
    k: &[Vec<f64>],
    gamma: f64,
) -> Result<Vec<(C64, Vec<C64>)>> {
    companion_eig_with(m, d, k, gamma, false)
}

fn companion_eig_with(
    m: &[f64],
    d: &[Vec<f64>],
    k: &[Vec<f64>],
    gamma: f64,
    complex_solver: bool,
) -> Result<Vec<(C64, Vec<C64>)>> {
    let n = m.len();
    // mu [x; mu x] = [[0, I], [-M^-1 K / gamma^2, -M^-1 D / gamma]] [x; mu x]
    let entry = |i: usize, j: usize| -> f64 {
        if i < n {
            if j == i + n {
                1.0
            } else {
                0.0
            }
        } else {
            let r = i - n;
            if j < n {
                -k[r][j] / (m[r] * gamma * gamma)
            } else {
                -d[r][j - n] / (m[r] * gamma)
            }
        }
    };
    let eig = if complex_solver {
        Mat::<faer::c64>::from_fn(2 * n, 2 * n, |i, j| faer::c64::new(entry(i, j), 0.0)).eigen()
    } else {
        Mat::<f64>::from_fn(2 * n, 2 * n, entry).eigen()
    }
    .map_err(|e| Error::Numerical(format!("dense eigensolver: {e:?}")))?;
    let s = eig.S();
    let u = eig.U();
    let mut out = Vec::with_capacity(2 * n);
    for j in 0..2 * n {
        let mu = s.column_vector()[j];
        let mu = C64::new(mu.re, mu.im);
        // the top half is x; where it is tiny (huge roots) use the bottom half / mu
        let top: Vec<C64> = (0..n)
            .map(|i| C64::new(u[(i, j)].re, u[(i, j)].im))
            .collect();
        let nt: f64 = top.iter().map(|v| v.norm_sqr()).sum();
        let x = if nt < 1e-20 && mu.norm() > 0.0 {
            (0..n)
                .map(|i| C64::new(u[(i + n, j)].re, u[(i + n, j)].im) / mu)
                .collect()
        } else {
            top
        };
        out.push((mu * gamma, x));
    }
    Ok(out)
}
