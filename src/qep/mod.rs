//! Quadratic eigenvalue problems lambda^2 M + lambda D + K (lambda = j w; the paper's eq. 4-7
//! reads -w^2 M + j w D + K).
//!
//! * [`small`]: kernels for the 6x6 Bloch QEP (Bunch-Kaufman LDL^T of the complex symmetric
//!   Q(l), complete-pivot LU, cyclic Jacobi, Rayleigh functional iteration) that keep relative
//!   accuracy for graded matrices.
//! * [`linearize`]: the companion linearisation solved densely by faer (the robust fallback
//!   and the baseline to beat).

pub mod linearize;
pub mod shift_invert;
pub mod small;

use num_complex::Complex64 as C64;

/// w = -j lambda.
#[inline]
pub fn omega_from_lambda(l: C64) -> C64 {
    C64::new(l.im, -l.re)
}

/// lambda = j w.
#[inline]
pub fn lambda_from_omega(w: C64) -> C64 {
    C64::new(-w.im, w.re)
}

/// |z| without hypot's overflow guard: the solvers work in non-dimensional units where
/// |w| stays far from 1e154, and this is on the hot path of every sweep.
#[inline]
pub fn cabs(z: C64) -> f64 {
    z.norm_sqr().sqrt()
}
