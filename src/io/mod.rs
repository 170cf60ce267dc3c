//! Input and output: tables (CSV, JSON), SVG plots, VTK mode shapes, atomic file writes.

pub mod atomic;
pub mod export;
pub mod machine;
pub mod plot;
pub mod scene;
pub mod vtk;
