//! Subcommands of the binary, one file each.

pub mod bloch;
pub mod bloch_plot;
pub mod common;
pub mod export;
pub mod finite_vtk;
pub mod modes;
pub mod run;
pub mod tradeoff;
pub mod validate;
