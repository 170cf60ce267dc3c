//! An independent check of the modal analysis by the equations of motion themselves:
//! M u'' + D u' + K u = 0 integrated in time (classical Runge-Kutta, 4th order, on the
//! first-order system y = [u; v]) from the real part of a computed mode, and the complex
//! frequency read back from the time series.
//!
//! The start y0 = [Re U; Re(lambda U)] lies in the invariant subspace of the pair (lambda,
//! conj lambda), and RK4 maps it onto itself with the amplification z = R(lambda h),
//! R(x) = 1 + x + x^2/2 + x^3/6 + x^4/24. Any scalar projection s_n of the trajectory therefore
//! obeys s_{n+1} = (z + conj z) s_n - |z|^2 s_{n-1}; a least-squares fit of that recurrence gives
//! z, and lambda_h = ln(z)/h. RK4 promises lambda_h = lambda (1 + O((lambda h)^4)):
//! ln R(x) = x - x^5/120 + O(x^6).

use crate::finite::assemble::Matrices;
use num_complex::Complex64 as C64;

/// y' = A y for y = [u; v]: u' = v, v' = -M^-1 (K u + D v).
fn rhs(mat: &Matrices, u: &[C64], v: &[C64], du: &mut [C64], dv: &mut [C64], tmp: &mut [C64]) {
    du.copy_from_slice(v);
    mat.apply_sym(&mat.k, u, dv);
    mat.apply_sym(&mat.d, v, tmp);
    for i in 0..mat.n {
        dv[i] = -(dv[i] + tmp[i]) / mat.mass[i];
    }
}

/// Result of [`recover_frequency`].
#[derive(Debug, Clone, Copy)]
pub struct TimeDomainFit {
    /// what recovered from the time series.
    pub omega: C64,
    /// The frequency the RK4 scheme itself predicts for the exact mode: -j ln(R(lambda h)) / h.
    pub omega_scheme: C64,
    pub steps: usize,
    pub h: f64,
}

/// Integrates from the real part of mode (omega, x) for `periods` periods with `steps_per_period`
/// RK4 steps and fits the complex frequency.
pub fn recover_frequency(
    mat: &Matrices,
    omega: C64,
    x: &[C64],
    periods: f64,
    steps_per_period: usize,
) -> TimeDomainFit {
    let lambda = C64::new(-omega.im, omega.re);
    let period = 2.0 * std::f64::consts::PI / omega.re.abs().max(omega.im.abs()).max(1e-300);
    let h = period / steps_per_period as f64;
    let steps = (periods * steps_per_period as f64).ceil() as usize;
    let n = mat.n;
    // real start: u0 = Re x, v0 = Re(lambda x); carry as complex with zero imaginary part
    let mut u: Vec<C64> = x.iter().map(|v| C64::new(v.re, 0.0)).collect();
    let mut v: Vec<C64> = x.iter().map(|c| C64::new((lambda * c).re, 0.0)).collect();
    let probe: Vec<f64> = x.iter().map(|c| c.re + 0.37 * c.im).collect();
    let signal = |u: &[C64]| -> f64 {
        u.iter()
            .zip(&probe)
            .zip(&mat.mass)
            .map(|((a, p), m)| a.re * p * m)
            .sum()
    };
    let mut s = vec![signal(&u)];
    let zero = vec![C64::new(0.0, 0.0); n];
    let (mut k1u, mut k1v, mut k2u, mut k2v, mut k3u, mut k3v, mut k4u, mut k4v, mut tmp) = (
        zero.clone(),
        zero.clone(),
        zero.clone(),
        zero.clone(),
        zero.clone(),
        zero.clone(),
        zero.clone(),
        zero.clone(),
        zero.clone(),
    );
    let mut ut = zero.clone();
    let mut vt = zero;
    for _ in 0..steps {
        rhs(mat, &u, &v, &mut k1u, &mut k1v, &mut tmp);
        for i in 0..n {
            ut[i] = u[i] + 0.5 * h * k1u[i];
            vt[i] = v[i] + 0.5 * h * k1v[i];
        }
        rhs(mat, &ut, &vt, &mut k2u, &mut k2v, &mut tmp);
        for i in 0..n {
            ut[i] = u[i] + 0.5 * h * k2u[i];
            vt[i] = v[i] + 0.5 * h * k2v[i];
        }
        rhs(mat, &ut, &vt, &mut k3u, &mut k3v, &mut tmp);
        for i in 0..n {
            ut[i] = u[i] + h * k3u[i];
            vt[i] = v[i] + h * k3v[i];
        }
        rhs(mat, &ut, &vt, &mut k4u, &mut k4v, &mut tmp);
        for i in 0..n {
            u[i] += h / 6.0 * (k1u[i] + 2.0 * k2u[i] + 2.0 * k3u[i] + k4u[i]);
            v[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        s.push(signal(&u));
    }
    // least squares for s_{n+1} = alpha s_n + beta s_{n-1}; normalise growth/decay per sample
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 1..s.len() - 1 {
        let (p, q, r) = (s[i], s[i - 1], s[i + 1]);
        a11 += p * p;
        a12 += p * q;
        a22 += q * q;
        b1 += p * r;
        b2 += q * r;
    }
    let det = a11 * a22 - a12 * a12;
    let alpha = (b1 * a22 - b2 * a12) / det;
    let beta = (a11 * b2 - a12 * b1) / det;
    // z^2 - alpha z - beta = 0; pick the root with Im z > 0 (Re w > 0)
    let disc = C64::new(alpha * alpha + 4.0 * beta, 0.0).sqrt();
    let z1 = (C64::new(alpha, 0.0) + disc) / 2.0;
    let z2 = (C64::new(alpha, 0.0) - disc) / 2.0;
    let z = if z1.im.abs() >= z2.im.abs() && z1.im >= 0.0 {
        z1
    } else if z2.im >= 0.0 {
        z2
    } else {
        z1.conj()
    };
    let lam = z.ln() / h;
    let x_ = lambda * h;
    let r = C64::new(1.0, 0.0) + x_ + x_ * x_ / 2.0 + x_ * x_ * x_ / 6.0 + x_ * x_ * x_ * x_ / 24.0;
    let lam_scheme = r.ln() / h;
    let w = |l: C64| C64::new(l.im, -l.re);
    TimeDomainFit {
        omega: w(lam),
        omega_scheme: w(lam_scheme),
        steps,
        h,
    }
}
