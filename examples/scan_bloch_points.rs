//! The grids of `benches/scan_bloch_extremes.sh`, every point solved alone: that script's
//! sweeps start each point from its neighbours (continuation), which can hide a point that
//! the solver gets wrong on its own (a `--k` request). Prints each point that fails its
//! completeness checks and the count of roots with a backward error above 1e-13.
//!
//!     cargo run --release --example scan_bloch_points [wide|extreme]
//!     cargo run --release --example scan_bloch_points random SEED [CASES] [MAX]
//!
//! wide (default): zeta 0, 1e-8, 0.01, 0.3, 1, 3; rK and rD 0, 0.1, 1, 10; Q 0.4; five
//! directions; 100 log-spaced khat from 0.001 to 1 (144,000 points).
//! extreme: zeta 0.05-100, rK and rD 0-100, Q 0.1, 2/3, 5; three directions; 60 khat.
//! random: CASES (default 4000) laws of a random lattice, zeta log-uniform in [1e-9, MAX]
//! (0 for a tenth), rK and rD log-uniform in [1e-3, MAX] (0 for 15 % each), Q in
//! [0.05, 20]; 50 random wave vectors each, |R k| log-uniform in [1e-6, 4]. MAX defaults
//! to 100.
//!
//!     cargo run --release --example scan_bloch_points sweeps SEED [MAX]
//!
//! sweeps: 600 random laws as above, each a sweep of 50, 300 or 2,000 points along a random
//! direction (log spaced, or linear from k = 0); every continued point against the same
//! point solved alone (`root_errors`: nearest-root matching, zeros below 1e-12 and roots
//! coalescing at critical damping left out). Prints how many differ by more than 1e-12 relative and the
//! worst.

use grainwave::analysis::tradeoff::root_errors;
use grainwave::bloch::sweep::{linspace, logspace, straight_line};
use grainwave::bloch::{BlochPoint, BlochSolver, SolvePath};
use grainwave::model::{ContactLaw, Lattice, Model};
use num_complex::Complex64 as C64;
use rayon::prelude::*;

/// A fixed pseudo-random sequence in [0, 1) (64-bit LCG): reproducible scans.
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Log-uniform in [a, b] from a uniform u in [0, 1).
fn lu(u: f64, a: f64, b: f64) -> f64 {
    (a.ln() + u * (b.ln() - a.ln())).exp()
}

/// A random lattice and law (see the module doc): its name, zeta, rK, rD, Q and solver.
fn random_law(
    u: &mut impl FnMut() -> f64,
    max: f64,
) -> grainwave::Result<(&'static str, f64, f64, f64, f64, BlochSolver)> {
    let (name, lattice) = [
        ("fcc", Lattice::fcc()),
        ("bcc", Lattice::bcc()),
        ("sc", Lattice::sc()),
    ][(u() * 3.0) as usize % 3]
        .clone();
    let zeta = if u() < 0.1 { 0.0 } else { lu(u(), 1e-9, max) };
    let rk = if u() < 0.15 { 0.0 } else { lu(u(), 1e-3, max) };
    let rd = if u() < 0.15 { 0.0 } else { lu(u(), 1e-3, max) };
    let q = lu(u(), 0.05, 20.0);
    let law = ContactLaw::nondimensional(zeta, rk, rd)?;
    Ok((
        name,
        zeta,
        rk,
        rd,
        q,
        BlochSolver::new(Model::new(lattice, law, q)?)?,
    ))
}

/// The random scan: each failing point with its parameters, and the counts.
fn random(seed: u64, cases: u64, max: f64) -> grainwave::Result<()> {
    let results: Vec<(usize, usize, Vec<String>)> = (0..cases)
        .into_par_iter()
        .map(|c| {
            let mut u = uniform(seed.wrapping_mul(1_000_003).wrapping_add(c));
            let (name, zeta, rk, rd, q, solver) = random_law(&mut u, max)?;
            let (mut loose, mut failed) = (0, Vec::new());
            for _ in 0..50 {
                let d = [u() - 0.5, u() - 0.5, u() - 0.5];
                let m = lu(u(), 1e-6, 4.0) / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let k = d.map(|v| m * v);
                let p = solver.solve(k, None)?;
                tally(&p, &mut loose, &mut failed, || {
                    format!("{name} zeta {zeta:e} rK {rk:e} rD {rd:e} Q {q:e}: R k = {k:?}")
                });
            }
            Ok((50, loose, failed))
        })
        .collect::<grainwave::Result<_>>()?;
    report(&format!("random (seed {seed}, max {max})"), &results);
    Ok(())
}

/// Counts a point's roots above a backward error of 1e-13, and names it if it failed its
/// checks.
fn tally(p: &BlochPoint, loose: &mut usize, failed: &mut Vec<String>, name: impl Fn() -> String) {
    *loose += p
        .all_roots()
        .iter()
        .filter(|r| r.backward_error > 1e-13)
        .count();
    if !p.verified {
        failed.push(name());
    }
}

/// The sweeps scan: continued points against the same points solved alone.
fn sweeps(seed: u64, max: f64) -> grainwave::Result<()> {
    let results: Vec<(usize, usize, f64, String)> = (0..600u64)
        .into_par_iter()
        .map(|c| {
            let mut u = uniform(seed.wrapping_mul(7919).wrapping_add(c));
            let (name, zeta, rk, rd, q, solver) = random_law(&mut u, max)?;
            let dir = [u() - 0.5, u() - 0.5, u() - 0.5];
            let n = [50, 300, 2000][(u() * 3.0) as usize % 3];
            let khats = if u() < 0.5 {
                logspace(lu(u(), 1e-5, 0.1), lu(u(), 0.2, 2.0), n)
            } else {
                linspace(0.0, lu(u(), 0.1, 2.0), n)
            };
            let ks = straight_line(dir, &khats);
            let sweep = solver.sweep(&ks, None)?;
            let (mut continued, mut differ, mut worst, mut first) = (0, 0, 0.0f64, String::new());
            for (sp, &k) in sweep.points.iter().zip(&ks) {
                if sp.point.path != SolvePath::Continued {
                    continue;
                }
                continued += 1;
                let alone = solver.solve(k, None)?;
                if !alone.verified {
                    continue;
                }
                let roots = |p: &BlochPoint| -> Vec<C64> {
                    p.all_roots().iter().map(|r| r.omega).collect()
                };
                let e = root_errors(&roots(&sp.point), &roots(&alone)).plain;
                worst = worst.max(e);
                if e > 1e-12 {
                    differ += 1;
                    if first.is_empty() {
                        first = format!(
                            "{name} zeta {zeta:e} rK {rk:e} rD {rd:e} Q {q:e}: R k = {k:?}, {e:.1e}"
                        );
                    }
                }
            }
            Ok((continued, differ, worst, first))
        })
        .collect::<grainwave::Result<_>>()?;
    for r in results.iter().filter(|r| r.1 > 0).take(10) {
        println!("differs: {}", r.3);
    }
    let continued: usize = results.iter().map(|r| r.0).sum();
    let differ: usize = results.iter().map(|r| r.1).sum();
    let worst = results.iter().map(|r| r.2).fold(0.0, f64::max);
    println!(
        "sweeps (seed {seed}, max {max}): {continued} continued points, {differ} differ from the point solved alone by more than 1e-12, worst {worst:.1e}"
    );
    Ok(())
}

/// Prints the failing points and the counts.
fn report(grid: &str, results: &[(usize, usize, Vec<String>)]) {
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
}

fn main() -> grainwave::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let grid = args.get(1).cloned().unwrap_or_else(|| "wide".into());
    let arg = |i: usize, d: f64| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    if grid == "random" {
        return random(arg(2, 1.0) as u64, arg(3, 4000.0) as u64, arg(4, 100.0));
    }
    if grid == "sweeps" {
        return sweeps(arg(2, 1.0) as u64, arg(3, 100.0));
    }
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
            eprintln!("error: unknown grid '{other}' (wide, extreme, random or sweeps)");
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
                tally(&p, &mut loose, &mut failed, || {
                    format!("{name} zeta {zeta} rK {rk} rD {rd} Q {q} dir {dir:?}: R k = {k:?}")
                });
            }
            Ok((points, loose, failed))
        })
        .collect::<grainwave::Result<_>>()?;
    report(&grid, &results);
    Ok(())
}
