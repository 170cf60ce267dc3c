//! Finite blocks of spheres: positions and contacts, global sparse M, D, K, and their damped
//! modes near a target frequency (shift-invert iteration on the QEP).
//!
//! * [`block`]: Nx x Ny x Nz cubic cells of FCC, BCC or SC, periodic or free per axis.
//! * [`assemble`]: global sparse M (diagonal), D, K (one 6x6 block pattern per contact).
//! * [`cluster_hint`]: a periodic block's largest cluster near the target, from the unit
//!   cell (it sizes the Krylov block).
//! * [`eigs`]: the modes: dense linearisation for small blocks, shift-invert block
//!   Krylov-Schur on the QEP linearisation, or shift-invert Lanczos on (K, M) when the damping
//!   is proportional.

pub mod assemble;
pub mod block;
pub mod cluster_hint;

pub use assemble::Matrices;
pub use block::{Block, Boundary, Contact};
pub mod eigs;
pub mod frontal;
mod pool;
pub mod strip;

pub use eigs::{
    solve_modes, Factorization, FiniteMode, ModeOptions, ModePath, ModeSolution, Timings,
};
