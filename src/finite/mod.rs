//! Finite blocks of spheres: positions and contacts, global sparse M, D, K, and their damped
//! modes near a target frequency (shift-invert iteration on the QEP).
