//! Export of a block's global M, D, K for external eigensolvers (SLEPc, MATLAB, SciPy):
//! Matrix Market coordinate files and PETSc binary matrices, with a `block.json` that says
//! what the numbers mean.
//!
//! * Matrix Market: `M.mtx`, `D.mtx`, `K.mtx`, `%%MatrixMarket matrix coordinate real
//!   symmetric` (lower triangle, 1-based) when the matrix is exactly symmetric, else `general`;
//!   values with 18 significant digits (`{:.17e}`), which round-trip every f64 exactly.
//! * PETSc binary (`M.petsc`, `D.petsc`, `K.petsc`), the format of `MatView` on a binary
//!   viewer and of `MatLoad`: big-endian int32 header `[1211216 (MAT_FILE_CLASSID), rows,
//!   cols, nnz]`, int32 row lengths, int32 column indices (row-major, sorted in each row),
//!   then the values as big-endian float64 (or, for a PETSc built with complex scalars, pairs
//!   re, im of float64). 32-bit indices, PETSc's default build (Debian's included).
//!
//! Entries that are exactly zero are dropped except on the diagonal (kept so that shifted
//! combinations K - s M always find their diagonal allocated). Rows and columns are the
//! block's DOF: 6 per sphere, `[u_x, u_y, u_z, R theta_x, R theta_y, R theta_z]`, in the
//! block's sphere order. Units are the solvers' non-dimensional ones (R = m = kn = 1).

use crate::error::{Error, Result};
use crate::finite::assemble::Matrices;
use crate::io::atomic::write_atomic;
use std::path::{Path, PathBuf};

/// PETSc's MAT_FILE_CLASSID.
pub const MAT_FILE_CLASSID: i32 = 1211216;

/// Which files to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ExportFormat {
    /// PETSc binary `*.petsc`.
    Petsc,
    /// Matrix Market `*.mtx`.
    Mtx,
}

/// Scalar type of the PETSc build that will load the binary files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PetscScalar {
    /// `--with-scalar-type=real` (8 bytes per value).
    #[default]
    Real,
    /// `--with-scalar-type=complex` (16 bytes per value, imaginary parts 0).
    Complex,
}

/// A real sparse matrix in compressed sparse row form (sorted column indices per row).
#[derive(Debug, Clone, PartialEq)]
pub struct Csr {
    pub rows: usize,
    pub cols: usize,
    pub row_ptr: Vec<usize>,
    pub col_idx: Vec<usize>,
    pub val: Vec<f64>,
}

impl Csr {
    /// Stored entries.
    pub fn nnz(&self) -> usize {
        self.col_idx.len()
    }

    /// The entry (i, j), 0 where not stored.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        match self.col_idx[r.clone()].binary_search(&j) {
            Ok(p) => self.val[r.start + p],
            Err(_) => 0.0,
        }
    }

    /// Whether A = A^T exactly (same pattern, bit-equal values).
    pub fn is_symmetric(&self) -> bool {
        if self.rows != self.cols {
            return false;
        }
        (0..self.rows).all(|i| {
            (self.row_ptr[i]..self.row_ptr[i + 1]).all(|p| {
                let j = self.col_idx[p];
                let r = self.row_ptr[j]..self.row_ptr[j + 1];
                match self.col_idx[r.clone()].binary_search(&i) {
                    Ok(q) => self.val[r.start + q].to_bits() == self.val[p].to_bits(),
                    Err(_) => false,
                }
            })
        })
    }

    /// From (row, col, value) triplets; duplicates are summed, order is free.
    pub fn from_triplets(rows: usize, cols: usize, mut t: Vec<(usize, usize, f64)>) -> Self {
        t.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut row_ptr = vec![0usize; rows + 1];
        let mut col_idx = Vec::with_capacity(t.len());
        let mut val: Vec<f64> = Vec::with_capacity(t.len());
        let mut last: Option<(usize, usize)> = None;
        for (i, j, v) in t {
            if last == Some((i, j)) {
                *val.last_mut().unwrap() += v;
                continue;
            }
            last = Some((i, j));
            row_ptr[i + 1] += 1;
            col_idx.push(j);
            val.push(v);
        }
        for i in 0..rows {
            row_ptr[i + 1] += row_ptr[i];
        }
        Self {
            rows,
            cols,
            row_ptr,
            col_idx,
            val,
        }
    }
}

/// Drops exact zeros off the diagonal, converting the assembly's CSC (values `v` on the
/// shared pattern) to CSR.
fn csr_from_pattern(mat: &Matrices, v: &[f64]) -> Csr {
    let n = mat.n;
    let mut t = Vec::with_capacity(v.len());
    for j in 0..n {
        for idx in mat.col_ptr[j]..mat.col_ptr[j + 1] {
            let i = mat.row_idx[idx];
            if v[idx] != 0.0 || i == j {
                t.push((i, j, v[idx]));
            }
        }
    }
    Csr::from_triplets(n, n, t)
}

/// M (diagonal), D and K of the block as CSR.
pub fn matrices_csr(mat: &Matrices) -> [Csr; 3] {
    let n = mat.n;
    let m = Csr {
        rows: n,
        cols: n,
        row_ptr: (0..=n).collect(),
        col_idx: (0..n).collect(),
        val: mat.mass.clone(),
    };
    [
        m,
        csr_from_pattern(mat, &mat.d),
        csr_from_pattern(mat, &mat.k),
    ]
}

/// Matrix Market text of a matrix (symmetric storage when exactly symmetric).
pub fn to_mtx(a: &Csr, comment: &str) -> String {
    let sym = a.is_symmetric();
    let mut entries = Vec::with_capacity(a.nnz());
    for i in 0..a.rows {
        for p in a.row_ptr[i]..a.row_ptr[i + 1] {
            let j = a.col_idx[p];
            if !sym || j <= i {
                entries.push((i, j, a.val[p]));
            }
        }
    }
    let mut s = String::with_capacity(48 * entries.len() + 256);
    s.push_str(&format!(
        "%%MatrixMarket matrix coordinate real {}\n",
        if sym { "symmetric" } else { "general" }
    ));
    for line in comment.lines() {
        s.push_str(&format!("% {line}\n"));
    }
    s.push_str(&format!("{} {} {}\n", a.rows, a.cols, entries.len()));
    use std::fmt::Write;
    for (i, j, v) in entries {
        let _ = writeln!(s, "{} {} {:.17e}", i + 1, j + 1, v);
    }
    s
}

fn parse_err(input: &str, reason: impl Into<String>) -> Error {
    Error::Parse {
        field: "matrix",
        input: input.chars().take(80).collect(),
        reason: reason.into(),
    }
}

/// Reads Matrix Market coordinate real (general or symmetric) text.
pub fn parse_mtx(text: &str) -> Result<Csr> {
    let mut lines = text.lines();
    let header = lines.next().ok_or_else(|| parse_err("", "empty file"))?;
    let h: Vec<String> = header
        .split_whitespace()
        .map(|w| w.to_ascii_lowercase())
        .collect();
    if h.len() != 5 || h[0] != "%%matrixmarket" || h[1] != "matrix" || h[2] != "coordinate" {
        return Err(parse_err(header, "not a Matrix Market coordinate header"));
    }
    if h[3] != "real" && h[3] != "integer" {
        return Err(parse_err(header, "only real or integer fields are read"));
    }
    let sym = match h[4].as_str() {
        "general" => false,
        "symmetric" => true,
        _ => {
            return Err(parse_err(
                header,
                "only general or symmetric storage is read",
            ))
        }
    };
    let mut body = lines.filter(|l| !l.trim_start().starts_with('%') && !l.trim().is_empty());
    let size = body
        .next()
        .ok_or_else(|| parse_err(header, "no size line"))?;
    let sz: Vec<usize> = size
        .split_whitespace()
        .map(|w| w.parse::<usize>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| parse_err(size, e.to_string()))?;
    if sz.len() != 3 {
        return Err(parse_err(size, "expected `rows cols entries`"));
    }
    let (rows, cols, nnz) = (sz[0], sz[1], sz[2]);
    let mut t = Vec::with_capacity(if sym { 2 * nnz } else { nnz });
    let mut count = 0;
    for line in body {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() != 3 {
            return Err(parse_err(line, "expected `row col value`"));
        }
        let i: usize = w[0].parse().map_err(|_| parse_err(line, "bad row"))?;
        let j: usize = w[1].parse().map_err(|_| parse_err(line, "bad column"))?;
        let v: f64 = w[2].parse().map_err(|_| parse_err(line, "bad value"))?;
        if i == 0 || j == 0 || i > rows || j > cols {
            return Err(parse_err(line, "index out of range (1-based)"));
        }
        if sym && j > i {
            return Err(parse_err(
                line,
                "symmetric storage holds the lower triangle",
            ));
        }
        t.push((i - 1, j - 1, v));
        if sym && i != j {
            t.push((j - 1, i - 1, v));
        }
        count += 1;
    }
    if count != nnz {
        return Err(parse_err(
            size,
            format!("the size line says {nnz} entries, the file has {count}"),
        ));
    }
    Ok(Csr::from_triplets(rows, cols, t))
}

/// PETSc binary bytes of a matrix (AIJ, row-major, big-endian, 32-bit indices).
pub fn to_petsc(a: &Csr, scalar: PetscScalar) -> Result<Vec<u8>> {
    let too_big = |what: &'static str, v: usize| {
        Error::invalid(
            "cells",
            v,
            format!("{what} exceeds PETSc's 32-bit indices; use the Matrix Market export"),
        )
    };
    let i32_of = |what: &'static str, v: usize| i32::try_from(v).map_err(|_| too_big(what, v));
    let vsize = match scalar {
        PetscScalar::Real => 8,
        PetscScalar::Complex => 16,
    };
    let mut out = Vec::with_capacity(16 + 4 * a.rows + (4 + vsize) * a.nnz());
    for h in [
        MAT_FILE_CLASSID,
        i32_of("rows", a.rows)?,
        i32_of("cols", a.cols)?,
        i32_of("nnz", a.nnz())?,
    ] {
        out.extend_from_slice(&h.to_be_bytes());
    }
    for i in 0..a.rows {
        let len = a.row_ptr[i + 1] - a.row_ptr[i];
        out.extend_from_slice(&(len as i32).to_be_bytes());
    }
    for &j in &a.col_idx {
        out.extend_from_slice(&(j as i32).to_be_bytes());
    }
    for &v in &a.val {
        out.extend_from_slice(&v.to_be_bytes());
        if scalar == PetscScalar::Complex {
            out.extend_from_slice(&0f64.to_be_bytes());
        }
    }
    Ok(out)
}

/// Reads a PETSc binary matrix (the first object of the file). Complex files must have zero
/// imaginary parts (these matrices are real).
pub fn parse_petsc(bytes: &[u8], scalar: PetscScalar) -> Result<Csr> {
    let err = |r: String| parse_err("PETSc binary", r);
    let mut pos = 0usize;
    let int = |pos: &mut usize| -> Result<i32> {
        let b = bytes
            .get(*pos..*pos + 4)
            .ok_or_else(|| err(format!("truncated at byte {pos}")))?;
        *pos += 4;
        Ok(i32::from_be_bytes(b.try_into().unwrap()))
    };
    let id = int(&mut pos)?;
    if id != MAT_FILE_CLASSID {
        return Err(err(format!(
            "class id {id}, expected MAT_FILE_CLASSID {MAT_FILE_CLASSID}"
        )));
    }
    let rows = int(&mut pos)?;
    let cols = int(&mut pos)?;
    let nnz = int(&mut pos)?;
    if rows < 0 || cols < 0 || nnz < 0 {
        return Err(err(format!(
            "negative sizes {rows} x {cols}, nnz {nnz} (a dense or 64-bit file?)"
        )));
    }
    let (rows, cols, nnz) = (rows as usize, cols as usize, nnz as usize);
    let vsize = match scalar {
        PetscScalar::Real => 8,
        PetscScalar::Complex => 16,
    };
    let want = 16 + 4 * rows + 4 * nnz + vsize * nnz;
    if bytes.len() != want {
        return Err(err(format!(
            "{} bytes, expected {want} for a {rows} x {cols} matrix with {nnz} entries",
            bytes.len()
        )));
    }
    let mut row_ptr = Vec::with_capacity(rows + 1);
    row_ptr.push(0usize);
    for _ in 0..rows {
        let l = int(&mut pos)?;
        if l < 0 {
            return Err(err("negative row length".into()));
        }
        row_ptr.push(row_ptr.last().unwrap() + l as usize);
    }
    if row_ptr[rows] != nnz {
        return Err(err(format!(
            "row lengths add up to {}, header says {nnz}",
            row_ptr[rows]
        )));
    }
    let mut col_idx = Vec::with_capacity(nnz);
    for _ in 0..nnz {
        let j = int(&mut pos)?;
        if j < 0 || j as usize >= cols {
            return Err(err(format!("column index {j} out of range")));
        }
        col_idx.push(j as usize);
    }
    let mut val = Vec::with_capacity(nnz);
    for _ in 0..nnz {
        let v = f64::from_be_bytes(bytes[pos..pos + 8].try_into().unwrap());
        pos += 8;
        if scalar == PetscScalar::Complex {
            let im = f64::from_be_bytes(bytes[pos..pos + 8].try_into().unwrap());
            pos += 8;
            if im != 0.0 {
                return Err(err(format!("imaginary part {im}: these matrices are real")));
            }
        }
        val.push(v);
    }
    Ok(Csr {
        rows,
        cols,
        row_ptr,
        col_idx,
        val,
    })
}

/// What the export wrote.
#[derive(Debug, Clone)]
pub struct Exported {
    pub files: Vec<PathBuf>,
    pub nnz: [usize; 3],
}

/// Names of the three matrices, in the order of [`matrices_csr`].
pub const NAMES: [&str; 3] = ["M", "D", "K"];

/// Writes M, D, K of the block in the given formats to `dir` (created if needed), each file
/// atomically, plus `block.json` with `meta` (the caller's description of the block) merged
/// with the facts of the export.
pub fn export(
    mat: &Matrices,
    dir: &Path,
    formats: &[ExportFormat],
    scalar: PetscScalar,
    meta: serde_json::Value,
) -> Result<Exported> {
    if formats.is_empty() {
        return Err(Error::invalid("format", "none", "name at least one format"));
    }
    let mats = matrices_csr(mat);
    let mut files = Vec::new();
    for f in formats {
        for (a, name) in mats.iter().zip(NAMES) {
            let (path, bytes) = match f {
                ExportFormat::Mtx => (
                    dir.join(format!("{name}.mtx")),
                    to_mtx(
                        a,
                        &format!(
                            "grainwave: {name} of the QEP (lambda^2 M + lambda D + K) U = 0, \
                             lambda = j w; see block.json"
                        ),
                    )
                    .into_bytes(),
                ),
                ExportFormat::Petsc => (dir.join(format!("{name}.petsc")), to_petsc(a, scalar)?),
            };
            write_atomic(&path, &bytes)?;
            files.push(path);
        }
    }
    let nnz = [mats[0].nnz(), mats[1].nnz(), mats[2].nnz()];
    let mut doc = serde_json::json!({
        "generator": format!("grainwave {}", env!("CARGO_PKG_VERSION")),
        "dof": mat.n,
        "dof_order": "6 per sphere: u_x, u_y, u_z, R theta_x, R theta_y, R theta_z",
        "units": "non-dimensional: R = m = kn = 1; w_phys = w sqrt(kn/m)",
        "convention": "(lambda^2 M + lambda D + K) U = 0 with lambda = j w, so w = -j lambda; time factor exp(j w t); Im w > 0 is decay",
        "pep_coefficients": ["K", "D", "M"],
        "formats": formats,
        "petsc_scalar": scalar,
        "nnz": {"M": nnz[0], "D": nnz[1], "K": nnz[2]},
        "symmetric": {"M": mats[0].is_symmetric(), "D": mats[1].is_symmetric(), "K": mats[2].is_symmetric()},
        "files": files.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect::<Vec<_>>(),
    });
    if let (Some(d), serde_json::Value::Object(m)) = (doc.as_object_mut(), meta) {
        for (k, v) in m {
            d.insert(k, v);
        }
    }
    let json = dir.join("block.json");
    write_atomic(
        &json,
        (serde_json::to_string_pretty(&doc).map_err(|e| Error::Numerical(e.to_string()))? + "\n")
            .as_bytes(),
    )?;
    files.push(json);
    Ok(Exported { files, nnz })
}

/// Reads one exported matrix back (`*.mtx` or `*.petsc` by extension).
pub fn read_matrix(path: &Path, scalar: PetscScalar) -> Result<Csr> {
    let io = |source| Error::Io {
        path: path.display().to_string(),
        source,
    };
    match path.extension().and_then(|e| e.to_str()) {
        Some("mtx") => parse_mtx(&std::fs::read_to_string(path).map_err(io)?),
        Some("petsc") => parse_petsc(&std::fs::read(path).map_err(io)?, scalar),
        _ => Err(Error::invalid(
            "format",
            path.display(),
            "expected a .mtx or .petsc file",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Csr {
        Csr::from_triplets(
            3,
            3,
            vec![
                (0, 0, 2.0),
                (1, 0, -1.0 / 3.0),
                (0, 1, -1.0 / 3.0),
                (2, 2, 1e-300),
                (2, 1, 7e200),
                (1, 2, 7e200),
            ],
        )
    }

    #[test]
    fn mtx_round_trip_is_exact() {
        let a = sample();
        assert!(a.is_symmetric());
        let t = to_mtx(&a, "x");
        assert!(t.starts_with("%%MatrixMarket matrix coordinate real symmetric\n"));
        assert_eq!(parse_mtx(&t).unwrap(), a);
        let mut g = a.clone();
        g.val[1] = 5.0; // (0,1) != (1,0)
        assert!(!g.is_symmetric());
        let t = to_mtx(&g, "");
        assert!(t.contains("general"));
        assert_eq!(parse_mtx(&t).unwrap(), g);
    }

    #[test]
    fn petsc_round_trip_and_header() {
        let a = sample();
        for s in [PetscScalar::Real, PetscScalar::Complex] {
            let b = to_petsc(&a, s).unwrap();
            assert_eq!(&b[0..4], &1211216i32.to_be_bytes());
            assert_eq!(&b[4..8], &3i32.to_be_bytes());
            assert_eq!(&b[12..16], &(a.nnz() as i32).to_be_bytes());
            assert_eq!(parse_petsc(&b, s).unwrap(), a);
            let cut = parse_petsc(&b[..b.len() - 1], s).unwrap_err().to_string();
            assert!(cut.contains("bytes, expected"), "{cut}");
        }
    }
}
