//! The real symmetric Bloch matrices grainwave solves at one wave vector, as JSON, for
//! independent checks (`tests/reference/scan_against_mpmath.py` solves them in extended
//! precision: a root that misses the reference but holds the exact roots of these matrices
//! is limited by their rounding to double, not by the solver).
//!
//!     cargo run --release --example bloch_point_matrices -- LATTICE ZETA RK RD Q KX KY KZ
//!
//! Prints `{"m": [6], "stiffness": [6][6], "damping": [6][6], "roots": [[re, im]; 12]}`:
//! lambda^2 M + lambda D + K with lambda = j w, the rotations scaled by j (the real form of
//! eq. 4-5, a unitary congruence of the Hermitian matrices, so the roots are the same), and
//! the twelve roots w that `grainwave bloch --all-roots` reports.

use anyhow::{bail, Context, Result};
use grainwave::bloch::BlochSolver;
use grainwave::model::{ContactLaw, Lattice, LatticeKind, Model};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 8 {
        bail!("usage: bloch_point_matrices LATTICE ZETA RK RD Q KX KY KZ");
    }
    let kind: LatticeKind = args[0].parse().context("LATTICE")?;
    let num = |i: usize, name: &str| -> Result<f64> {
        args[i]
            .parse()
            .with_context(|| format!("{name}: {:?}", args[i]))
    };
    let law = ContactLaw::nondimensional(num(1, "ZETA")?, num(2, "RK")?, num(3, "RD")?)?;
    let model = Model::new(Lattice::new(kind)?, law, num(4, "Q")?)?;
    let k = [num(5, "KX")?, num(6, "KY")?, num(7, "KZ")?];
    let solver = BlochSolver::new(model)?;
    let q = solver.qep(k);
    let point = solver.solve(k, None)?;
    let roots: Vec<[f64; 2]> = point
        .all_roots()
        .iter()
        .map(|r| [r.omega.re, r.omega.im])
        .collect();
    let json = serde_json::json!({
        "m": q.m,
        "stiffness": q.stiffness,
        "damping": q.damping,
        "roots": roots,
    });
    println!("{json}");
    Ok(())
}
