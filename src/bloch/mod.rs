//! The unit-cell Bloch solver (Section 4): Dbar(k), Kbar(k) of eq. 4-5 and the complex
//! frequencies of the QEP 4-7, with branch labels, sweeps and the small-k closed forms.

pub mod asymptotic;
pub mod branches;
pub mod matrices;
pub mod solve;
pub mod sweep;

pub use branches::Branch;
pub use solve::{BlochPoint, BlochSolver, Mode, PathChoice, Root, SolvePath};
pub use sweep::{Sweep, SweepPoint};
