//! Benchmark of the finite-block mode solver (not a timed test).
//!
//! FCC blocks, nev = 20 near what0 = 1 at tol 1e-10 with non-proportional damping
//! (zeta = 0.05, rK = 1, rD = 0.5). Each case runs in its own process so that the peak
//! resident memory (VmHWM from /proc/self/status) is that case's.
//!
//!   cargo run --release --example bench_finite                 # the default list
//!   cargo run --release --example bench_finite -- periodic 8    # one case
//!   cargo run --release --example bench_finite -- --cases periodic:4,periodic:6,free:8
//!
//! Output: one table row per case (CSV on stdout): boundary, N, DOF, assembly, factorisation,
//! iteration (and the parts of it spent applying the operator and orthogonalising), total
//! seconds, peak MB, worst backward error, modes returned, largest cluster,
//! operator applications (columns / blocks), restarts, block size.

use grainwave::finite::{solve_modes, Block, Boundary, Matrices, ModeOptions};
use grainwave::model::{ContactLaw, Lattice, Model};
use std::time::Instant;

fn vm_hwm_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).map(|v| v.parse::<f64>().ok()))
                .flatten()
        })
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

fn run_case(boundary: Boundary, n: usize, block: Option<usize>) {
    let t0 = Instant::now();
    let l = Lattice::fcc();
    let m = Model::new(
        l.clone(),
        ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
        0.4,
    )
    .unwrap();
    let b = Block::uniform(&l, [n, n, n], boundary).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let assembly = t0.elapsed().as_secs_f64();
    let periodic = boundary == Boundary::Periodic;
    let o = ModeOptions {
        target: 1.0,
        nev: 20,
        tol: 1e-10,
        block,
        max_cluster: if periodic { 48 } else { 8 },
        proportional: m.law.proportional_factor(),
        ..Default::default()
    };
    let verbose = std::env::var_os("BENCH_VERBOSE").is_some();
    let sol = solve_modes(&mat, &o, |s| {
        if verbose {
            eprintln!("  {s}")
        }
    })
    .unwrap();
    let total = t0.elapsed().as_secs_f64();
    let worst = sol
        .modes
        .iter()
        .map(|m| m.backward_error)
        .fold(0.0, f64::max);
    let mut counts = std::collections::HashMap::new();
    for md in &sol.modes {
        *counts.entry(md.cluster).or_insert(0usize) += 1;
    }
    let largest = counts.values().copied().max().unwrap_or(0);
    println!(
        "{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.0},{:.2e},{},{},{}/{},{},{}",
        boundary,
        n,
        mat.n,
        assembly,
        sol.timings.factorization,
        sol.timings.iteration + sol.timings.postprocess,
        sol.timings.operator,
        sol.timings.orthogonalization,
        total,
        vm_hwm_mb(),
        worst,
        sol.modes.len(),
        largest,
        sol.applications,
        sol.block_applications,
        sol.restarts,
        sol.block
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let block = std::env::var("BENCH_BLOCK")
        .ok()
        .and_then(|v| v.parse().ok());
    if args.len() == 2 && !args[0].starts_with("--") {
        let bd: Boundary = args[0].parse().expect("boundary");
        let n: usize = args[1].parse().expect("N");
        run_case(bd, n, block);
        return;
    }
    let cases: Vec<(String, String)> = if args.len() == 2 && args[0] == "--cases" {
        args[1]
            .split(',')
            .map(|c| {
                let (a, b) = c.split_once(':').expect("boundary:N");
                (a.to_string(), b.to_string())
            })
            .collect()
    } else {
        [
            ("periodic", 4),
            ("periodic", 6),
            ("periodic", 8),
            ("periodic", 10),
            ("periodic", 12),
            ("free", 8),
            ("free", 12),
            ("free", 16),
        ]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
    };
    println!(
        "boundary,N,dof,assembly_s,factor_s,iteration_s,of_which_operator_s,of_which_orthogonalization_s,total_s,peak_mb,worst_backward_error,modes,largest_cluster,applications,restarts,block"
    );
    let exe = std::env::current_exe().unwrap();
    for (bd, n) in cases {
        let out = std::process::Command::new(&exe)
            .args([&bd, &n])
            .stderr(std::process::Stdio::inherit())
            .output()
            .expect("run case");
        print!("{}", String::from_utf8_lossy(&out.stdout));
        if !out.status.success() {
            println!("{bd},{n},failed");
        }
    }
}
