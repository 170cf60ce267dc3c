//! # grainwave
//!
//! Wave physics of granular crystals after N. P. Kruyt, "Micromechanical study of dispersion
//! and damping characteristics of granular materials", J. Mech. Mater. Struct. 7(4), 2012.
//!
//! Spheres of radius R and mass m touch at contacts with normal/tangential springs kn, kt and
//! dashpots dn, dt (eq. 3-6). Each sphere has the generalised displacement U = [u; R theta]
//! (eq. 3-7). A plane wave U exp(j(w t - k.x)) (eq. 1-1, 4-1) turns the equations of motion
//! into the quadratic eigenvalue problem (-w^2 M + j w Dbar(k) + Kbar(k)) U = 0 (eq. 4-7) with
//! 6x6 Hermitian Dbar, Kbar (eq. 4-5). Re w is dispersion, Im w > 0 decay.
//!
//! Conventions: time factor exp(+j w t); roots pair as (w, -conj w); non-dimensional core with
//! R = m = kn = 1, so what = sqrt(m/kn) w, wave vectors are R k, and khat = 2Rk/pi (eq. 4-12).
//!
//! Modules: [`model`] (lattice, contact law, units), [`bloch`] (unit-cell solver), [`qep`]
//! (dense QEP kernels), [`io`] (tables, plots).

// Numeric kernels index several arrays with one loop variable, as the formulas they implement
// do; `x = x * y` on faer's generic scalars (ComplexField has no `MulAssign` bound).
#![allow(clippy::needless_range_loop, clippy::assign_op_pattern)]

pub mod analysis;
pub mod bloch;
pub mod error;
mod fill;
pub mod finite;
pub mod io;
pub mod model;
pub mod qep;
mod tall;

pub use error::{Error, Result};
