//! `grainwave export`: a block's M, D, K as PETSc binary or Matrix Market files.

use crate::cli::common::ModelArgs;
use crate::cli::modes::{parse_boundary, parse_cells};
use anyhow::{bail, Result};
use grainwave::finite::{Block, Matrices};
use grainwave::io::export::{export, ExportFormat, PetscScalar};
use std::path::PathBuf;

/// Arguments of `grainwave export` (the block flags are those of `grainwave modes`).
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Writes M.petsc, D.petsc, K.petsc (PETSc binary, MatLoad-able) and/or M.mtx, D.mtx, K.mtx\n(Matrix Market), plus block.json, into DIR. The QEP is (lambda^2 M + lambda D + K) U = 0 with\nlambda = j w (w = -j lambda), non-dimensional (R = m = kn = 1). examples/slepc_pep.py solves it with\nSLEPc's PEP solver under MPI.\n\nExamples:\n  grainwave export --lattice fcc --cells 6 --boundary periodic --zeta 0.05 --rk 1 --rd 0.5 --format petsc --petsc-scalar complex --out output/fcc6\n  mpirun -np 2 /usr/bin/python3 examples/slepc_pep.py output/fcc6 --target 1 --nev 20\n  grainwave export --lattice sc --cells 10,10,10 --boundary free --format mtx,petsc --out output/sc10"
)]
pub struct Args {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Cubic cells per axis: NX,NY,NZ (each >= 1), or one N for N,N,N.
    #[arg(long, value_name = "NX,NY,NZ", default_value = "4,4,4")]
    pub cells: String,
    /// Boundary: periodic or free, for all axes or per axis (e.g. periodic,periodic,free).
    #[arg(long, value_name = "periodic|free", default_value = "periodic")]
    pub boundary: String,
    /// File formats: petsc, mtx, or both (petsc,mtx).
    #[arg(long, value_name = "petsc|mtx", default_value = "petsc")]
    pub format: String,
    /// Scalar type of the PETSc build that loads the binary files (complex: 16-byte values).
    #[arg(long, value_name = "real|complex", default_value = "real")]
    pub petsc_scalar: String,
    /// Folder to write into (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

pub(crate) fn parse_formats(s: &str) -> Result<Vec<ExportFormat>> {
    let mut v = Vec::new();
    for p in s.split(',').map(str::trim) {
        let f = match p.to_ascii_lowercase().as_str() {
            "petsc" => ExportFormat::Petsc,
            "mtx" | "matrixmarket" | "matrix-market" => ExportFormat::Mtx,
            _ => bail!("--format: {p:?} is not petsc or mtx"),
        };
        if !v.contains(&f) {
            v.push(f);
        }
    }
    Ok(v)
}

pub fn run(a: Args) -> Result<()> {
    if a.model.normals.is_some() {
        bail!("--normals: finite blocks need a cubic lattice; use --lattice fcc|bcc|sc");
    }
    let Some(dir) = a.out.clone() else {
        bail!("--out: give the folder DIR to write the matrices into");
    };
    if dir.is_file() {
        bail!("--out: {} is a file; give a folder", dir.display());
    }
    let formats = parse_formats(&a.format)?;
    let scalar = match a.petsc_scalar.to_ascii_lowercase().as_str() {
        "real" => PetscScalar::Real,
        "complex" => PetscScalar::Complex,
        other => bail!("--petsc-scalar: {other:?} is not real or complex"),
    };
    let model = a.model.model()?;
    let cells = parse_cells(&a.cells)?;
    let boundary = parse_boundary(&a.boundary)?;
    let block =
        Block::new(&model.lattice, cells, boundary).map_err(|e| anyhow::anyhow!("--cells: {e}"))?;
    let mat = Matrices::assemble(&block, &model);
    let law = model.law;
    let meta = serde_json::json!({
        "lattice": model.lattice.kind().to_string(),
        "cells": cells,
        "boundary": boundary.map(|b| b.to_string()),
        "spheres": block.len(),
        "contacts": block.contacts().len(),
        "law": {"kn": law.kn, "kt": law.kt, "dn": law.dn, "dt": law.dt,
                "zeta": law.zeta(), "rk": law.rk(), "rd": law.rd()},
        "q": model.q,
        "proportional_damping": law.proportional_factor(),
    });
    let out = export(&mat, &dir, &formats, scalar, meta).map_err(|e| {
        let m = e.to_string();
        if m.contains("`cells`") {
            anyhow::anyhow!(m.replacen("`cells`", "`--cells`", 1))
        } else {
            anyhow::anyhow!(m)
        }
    })?;
    eprintln!(
        "{} DOF, nnz M {} D {} K {}; wrote {}",
        mat.n,
        out.nnz[0],
        out.nnz[1],
        out.nnz[2],
        out.files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
