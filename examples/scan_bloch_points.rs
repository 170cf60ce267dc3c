//! The grids of `benches/scan_bloch_extremes.sh`, every point solved alone: that script's
//! sweeps start each point from its neighbours (continuation), which can hide a point that
//! the solver gets wrong on its own (a `--k` request). Prints each point that fails its
//! completeness checks and the count of roots with a backward error above 1e-13.
//!
//!     cargo run --release --example scan_bloch_points [wide|extreme]
//!
//! wide (default): zeta 0, 1e-8, 0.01, 0.3, 1, 3; rK and rD 0, 0.1, 1, 10; Q 0.4; five
//! directions; 100 log-spaced khat from 0.001 to 1 (144,000 points).
//! extreme: zeta 0.05-100, rK and rD 0-100, Q 0.1, 2/3, 5; three directions; 60 khat.

use grainwave::bloch::sweep::{logspace, straight_line};
use grainwave::bloch::BlochSolver;
use grainwave::model::{ContactLaw, Lattice, Model};
use rayon::prelude::*;

fn main() -> grainwave::Result<()> {
    let grid = std::env::args().nth(1).unwrap_or_else(|| "wide".into());
    type Grid = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<[f64; 3]>, usize);
    let (zetas, ratios, qs, dirs, n): Grid = match grid.as_str() {
        "wide" => (
            vec![0.0, 1e-8, 0.01, 0.3, 1.0, 3.0],
            vec![0.0, 0.1, 1.0, 10.0],
            vec![0.4],
            vec![
                [0.0, 0.0, 1.0],
                [0.3, -0.5, 0.8],
                [1.0, 1.0, 0.0],
                [1.0, 1.0, 1.0],
                [0.1, 0.2, 0.97],
            ],
            100,
        ),
        "extreme" => (
            vec![0.05, 1.0, 10.0, 100.0],
            vec![0.0, 0.01, 100.0],
            vec![0.1, 2.0 / 3.0, 5.0],
            vec![[0.0, 0.0, 1.0], [0.3, -0.5, 0.8], [1.0, 1.0, 1.0]],
            60,
        ),
        other => {
            eprintln!("error: unknown grid '{other}' (wide or extreme)");
            std::process::exit(2);
        }
    };
    let mut cases = Vec::new();
    for (name, lattice) in [
        ("fcc", Lattice::fcc()),
        ("bcc", Lattice::bcc()),
        ("sc", Lattice::sc()),
    ] {
        for &zeta in &zetas {
            for &rk in &ratios {
                for &rd in &ratios {
                    for &q in &qs {
                        for &dir in &dirs {
                            let law = ContactLaw::nondimensional(zeta, rk, rd)?;
                            let model = Model::new(lattice.clone(), law, q)?;
                            cases.push((name, zeta, rk, rd, q, dir, model));
                        }
                    }
                }
            }
        }
    }
    let khats = logspace(0.001, 1.0, n);
    let results: Vec<(usize, usize, Vec<String>)> = cases
        .par_iter()
        .map(|(name, zeta, rk, rd, q, dir, model)| {
            let solver = BlochSolver::new(model.clone())?;
            let (mut loose, mut points, mut failed) = (0, 0, Vec::new());
            for k in straight_line(*dir, &khats) {
                let p = solver.solve(k, None)?;
                points += 1;
                loose += p
                    .all_roots()
                    .iter()
                    .filter(|r| r.backward_error > 1e-13)
                    .count();
                if !p.verified {
                    failed.push(format!(
                        "{name} zeta {zeta} rK {rk} rD {rd} Q {q} dir {dir:?}: R k = {k:?}"
                    ));
                }
            }
            Ok((points, loose, failed))
        })
        .collect::<grainwave::Result<_>>()?;
    let points: usize = results.iter().map(|r| r.0).sum();
    let loose: usize = results.iter().map(|r| r.1).sum();
    let failed: Vec<&String> = results.iter().flat_map(|r| &r.2).collect();
    for f in &failed {
        println!("failing its checks: {f}");
    }
    println!(
        "{grid} grid, points solved alone: {points} points, {} failing their checks, {loose} roots with backward error > 1e-13",
        failed.len()
    );
    Ok(())
}
