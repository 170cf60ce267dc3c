//! The physical model: lattice geometry, contact law and particle, in the non-dimensional
//! units of the solvers (R = m = kn = 1, eq. 4-11, 4-12), with physical units converted in
//! [`units`] only.

pub mod contact;
pub mod lattice;
pub mod units;

pub use contact::{ContactLaw, Model};
pub use lattice::{Lattice, LatticeKind};
pub use units::Scales;

/// Euclidean length of a 3-vector, safe for tiny and huge components.
pub fn lattice_norm(v: [f64; 3]) -> f64 {
    lattice::norm3(v)
}
