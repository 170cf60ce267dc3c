//! `grainwave export`: files written by the CLI, read back by an independent reader, compared
//! entry by entry (bit-equal) with the assembled M, D, K.

use grainwave::finite::{Block, Boundary, Matrices};
use grainwave::io::export::{read_matrix, Csr, PetscScalar};
use grainwave::model::{ContactLaw, Lattice, Model};
use std::path::{Path, PathBuf};
use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_grainwave"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainwave-export-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Dense (i, j) of the assembly, summing duplicate pattern entries.
fn assembled(mat: &Matrices, which: usize) -> Vec<Vec<f64>> {
    let n = mat.n;
    match which {
        0 => (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if i == j { mat.mass[i] } else { 0.0 })
                    .collect()
            })
            .collect(),
        _ => {
            let (k, d) = mat.dense();
            if which == 1 {
                d
            } else {
                k
            }
        }
    }
}

fn assert_equal(got: &Csr, want: &[Vec<f64>], what: &str) {
    let n = want.len();
    assert_eq!((got.rows, got.cols), (n, n), "{what}: size");
    let mut nonzero = 0;
    for (i, row) in want.iter().enumerate() {
        for (j, &w) in row.iter().enumerate() {
            let g = got.get(i, j);
            assert_eq!(g.to_bits(), w.to_bits(), "{what}[{i},{j}]: {g:e} vs {w:e}");
            if w != 0.0 {
                nonzero += 1;
            }
        }
    }
    // every stored entry is a nonzero or the diagonal
    assert!(
        got.nnz() >= nonzero && got.nnz() <= nonzero + n,
        "{what}: nnz"
    );
}

fn block_matrices(lat: Lattice, cells: [usize; 3], b: [Boundary; 3], law: ContactLaw) -> Matrices {
    let model = Model::new(lat.clone(), law, 0.4).unwrap();
    let block = Block::new(&lat, cells, b).unwrap();
    Matrices::assemble(&block, &model)
}

fn check_dir(dir: &Path, mat: &Matrices, ext: &str, scalar: PetscScalar) {
    for (w, name) in ["M", "D", "K"].iter().enumerate() {
        let a = read_matrix(&dir.join(format!("{name}.{ext}")), scalar).unwrap();
        assert_equal(&a, &assembled(mat, w), &format!("{name}.{ext}"));
    }
}

#[test]
fn cli_export_reads_back_exactly_in_both_formats() {
    let dir = tmp("both");
    let d = dir.to_str().unwrap();
    let (code, _, err) = run(&[
        "export",
        "--lattice",
        "fcc",
        "--cells",
        "2,2,1",
        "--boundary",
        "periodic,periodic,free",
        "--zeta",
        "0.05",
        "--rk",
        "0.7",
        "--rd",
        "0.3",
        "--format",
        "petsc,mtx",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    let law = ContactLaw::nondimensional(0.05, 0.7, 0.3).unwrap();
    let mat = block_matrices(
        Lattice::fcc(),
        [2, 2, 1],
        [Boundary::Periodic, Boundary::Periodic, Boundary::Free],
        law,
    );
    check_dir(&dir, &mat, "petsc", PetscScalar::Real);
    check_dir(&dir, &mat, "mtx", PetscScalar::Real);
    // the symmetric matrices use symmetric Matrix Market storage
    let k = std::fs::read_to_string(dir.join("K.mtx")).unwrap();
    assert!(k.starts_with("%%MatrixMarket matrix coordinate real symmetric"));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("block.json")).unwrap()).unwrap();
    assert_eq!(meta["dof"].as_u64().unwrap() as usize, mat.n);
    assert_eq!(meta["lattice"], "fcc");
    assert_eq!(meta["cells"], serde_json::json!([2, 2, 1]));
    assert_eq!(meta["petsc_scalar"], "real");
    assert!(meta["convention"]
        .as_str()
        .unwrap()
        .contains("lambda = j w"));
    assert!((meta["law"]["zeta"].as_f64().unwrap() - 0.05).abs() < 1e-15);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn complex_petsc_files_hold_zero_imaginary_parts() {
    let dir = tmp("complex");
    let d = dir.to_str().unwrap();
    let (code, _, err) = run(&[
        "export",
        "--lattice",
        "bcc",
        "--cells",
        "2",
        "--boundary",
        "free",
        "--format",
        "petsc",
        "--petsc-scalar",
        "complex",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    let law = ContactLaw::nondimensional(0.05, 1.0, 1.0).unwrap();
    let mat = block_matrices(Lattice::bcc(), [2, 2, 2], [Boundary::Free; 3], law);
    check_dir(&dir, &mat, "petsc", PetscScalar::Complex);
    // 16 + 4 rows + 4 nnz + 16 nnz bytes
    let k = read_matrix(&dir.join("K.petsc"), PetscScalar::Complex).unwrap();
    let len = std::fs::metadata(dir.join("K.petsc")).unwrap().len() as usize;
    assert_eq!(len, 16 + 4 * k.rows + 20 * k.nnz());
    // read as real, the size does not match: refused, not misread
    let e = read_matrix(&dir.join("K.petsc"), PetscScalar::Real)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bytes, expected"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_export_flags_are_named() {
    let dir = tmp("bad");
    let d = dir.to_str().unwrap();
    for (args, flag) in [
        (vec!["export", "--format", "hdf5", "--out", d], "--format"),
        (
            vec!["export", "--petsc-scalar", "quaternion", "--out", d],
            "--petsc-scalar",
        ),
        (vec!["export", "--cells", "0,1,1", "--out", d], "--cells"),
        (
            vec!["export", "--boundary", "sticky", "--out", d],
            "--boundary",
        ),
        (vec!["export", "--zeta", "-1", "--out", d], "--zeta"),
        (vec!["export", "--cells", "2"], "--out"),
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?}: {err}");
    }
    assert!(!dir.exists(), "a refused export must not write anything");
}
