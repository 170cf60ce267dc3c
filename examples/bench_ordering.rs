//! Fill-reducing orderings for Q(s) = s^2 M + s D + K of FCC blocks (s = j, zeta = 0.05,
//! rK = 1, rD = 0.5): faer's sparse LU (COLAMD, the only ordering it offers) against the
//! multifrontal LU over the block's geometric nested dissection (grainwave::finite::frontal).
//! Times the factorisation (with its CPU seconds, kernel seconds and peak memory: first
//! touches of fresh pages are kernel time) and solves with 1 and 24 right-hand sides.
//!
//!   cargo run --release --example bench_ordering -- periodic 6 [--colamd] [--leaf 24] [--solves K] [--columns R]
//!
//! `--solves K` repeats the 24-column solve K times and reports the median (`--columns R`:
//! R columns instead of 24).

use faer::linalg::solvers::Solve;
use faer::{c64, Mat};
use grainwave::finite::frontal::{FrontalLu, Ordering};
use grainwave::finite::{Block, Boundary, Matrices};
use grainwave::model::{ContactLaw, Lattice, Model};
use std::time::Instant;

/// (user + system, system) CPU seconds of this process so far (/proc/self/stat).
fn cpu_seconds() -> (f64, f64) {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<f64> = stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .map(|f| f.parse().unwrap_or(f64::NAN))
        .collect();
    let tick = 100.0; // USER_HZ on Linux
    match (fields.get(11), fields.get(12)) {
        (Some(u), Some(s)) => ((u + s) / tick, s / tick),
        _ => (f64::NAN, f64::NAN),
    }
}

/// Peak resident memory so far, MB (VmHWM).
fn peak_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .map_or(f64::NAN, |kb: f64| kb / 1024.0)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bd: Boundary = args.first().map_or("periodic", |s| s).parse().unwrap();
    let n: usize = args.get(1).map_or(6, |s| s.parse().unwrap());
    let colamd = args.iter().any(|a| a == "--colamd");
    // the solver's leaf size (grainwave::finite::eigs, ND_LEAF) unless given
    let leaf: usize = args
        .iter()
        .position(|a| a == "--leaf")
        .and_then(|i| args.get(i + 1))
        .map_or(24, |s| s.parse().expect("--leaf N"));
    let l = Lattice::fcc();
    let m = Model::new(
        l.clone(),
        ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
        0.4,
    )
    .unwrap();
    let b = Block::uniform(&l, [n, n, n], bd).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let q = mat.pencil(num_complex::Complex64::new(0.0, 1.0));
    let rhs =
        |r: usize| Mat::<c64>::from_fn(mat.n, r, |i, j| c64::new((i % 7) as f64, (j % 3) as f64));
    let (c0, s0) = cpu_seconds();
    let t = Instant::now();
    let ord = Ordering::nested_dissection(&mat, leaf);
    let lu = FrontalLu::factor(&ord, &mat, q.val()).unwrap();
    let tf = t.elapsed().as_secs_f64();
    let (c1, s1) = cpu_seconds();
    let peak = peak_mb();
    let mut x1 = rhs(1);
    let t = Instant::now();
    lu.solve_in_place(x1.as_mut());
    let ts1 = t.elapsed().as_secs_f64();
    let solves: usize = args
        .iter()
        .position(|a| a == "--solves")
        .and_then(|i| args.get(i + 1))
        .map_or(1, |s| s.parse().expect("--solves K"));
    let cols: usize = args
        .iter()
        .position(|a| a == "--columns")
        .and_then(|i| args.get(i + 1))
        .map_or(24, |s| s.parse().expect("--columns R"));
    let mut times: Vec<f64> = (0..solves.max(1))
        .map(|_| {
            let mut x24 = rhs(cols);
            let t = Instant::now();
            lu.solve_in_place(x24.as_mut());
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let ts24 = times[times.len() / 2];
    if solves > 1 {
        println!(
            "{cols}-column solves: fastest {:.4} s, median {ts24:.4} s, of {solves}",
            times[0]
        );
    }
    println!(
        "{bd} N={n} dof={}: nested dissection (leaf {leaf}) + multifrontal: factor {tf:.3} s (CPU {:.2} s, of which kernel {:.2} s; peak {peak:.0} MB; {:.1} M entries, {:.0} GFlop, {} LU fronts), solve 1 rhs {ts1:.4} s, 24 rhs {ts24:.3} s",
        mat.n,
        c1 - c0,
        s1 - s0,
        lu.entries() as f64 / 1e6,
        ord.flops() / 1e9,
        lu.lu_fronts()
    );
    if colamd {
        let t = Instant::now();
        let lu = q.sp_lu().unwrap();
        let tf = t.elapsed().as_secs_f64();
        let mut x1 = rhs(1);
        let t = Instant::now();
        lu.solve_in_place(x1.as_mut());
        let ts1 = t.elapsed().as_secs_f64();
        let mut x24 = rhs(24);
        let t = Instant::now();
        lu.solve_in_place(x24.as_mut());
        let ts24 = t.elapsed().as_secs_f64();
        println!("{bd} N={n} dof={}: faer sparse LU (COLAMD): factor {tf:.3} s, solve 1 rhs {ts1:.4} s, 24 rhs {ts24:.3} s", mat.n);
    }
}
