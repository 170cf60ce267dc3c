//! Benchmark of the finite-block mode solver (not a timed test).
//!
//! FCC blocks, nev = 20 near what0 = 1 at tol 1e-10 with non-proportional damping
//! (zeta = 0.05, rK = 1, rD = 0.5). Each case runs in its own process so that the peak
//! resident memory (VmHWM from /proc/self/status) is that case's.
//!
//!   cargo run --release --example bench_finite                 # the default list
//!   cargo run --release --example bench_finite -- periodic 8    # one case
//!   cargo run --release --example bench_finite -- --cases periodic:4,periodic:6,free:8
//!   cargo run --release --example bench_finite -- --plot table.csv out.svg   # log-log plot
//!
//! Output: one table row per case (CSV on stdout): boundary, N, DOF, assembly, factorisation,
//! iteration (and the parts of it spent applying the operator and orthogonalising), total
//! seconds, peak MB, worst backward error, modes returned, largest cluster,
//! operator applications (columns / blocks), restarts, block size.

use grainwave::finite::{solve_modes, Block, Boundary, Matrices, ModeOptions};
use grainwave::model::{ContactLaw, Lattice, Model};
use std::time::Instant;

/// A memory line of /proc/self/status ("VmHWM": peak resident, "VmRSS": resident now), MB.
fn status_mb(key: &str) -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(key) && l[key.len()..].starts_with(':'))
                .and_then(|l| l.split_whitespace().nth(1).map(|v| v.parse::<f64>().ok()))
                .flatten()
        })
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

fn vm_hwm_mb() -> f64 {
    status_mb("VmHWM")
}

fn vm_rss_mb() -> f64 {
    status_mb("VmRSS")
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
        max_dim: std::env::var("BENCH_MAXDIM")
            .ok()
            .and_then(|v| v.parse().ok()),
        max_cluster: if periodic { 48 } else { 8 },
        proportional: m.law.proportional_factor(),
        ..Default::default()
    };
    let o = ModeOptions {
        expected_cluster: if std::env::var_os("BENCH_NO_HINT").is_some() {
            None
        } else {
            grainwave::finite::cluster_hint::expected_cluster(&m, &b, &o)
        },
        ..o
    };
    let verbose = std::env::var_os("BENCH_VERBOSE").is_some();
    let sol = solve_modes(&mat, &o, |s| {
        if verbose {
            eprintln!(
                "  {s} [VmHWM {:.0} MB, RSS {:.0} MB]",
                vm_hwm_mb(),
                vm_rss_mb()
            )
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

/// Least-squares slope of log y against log x.
fn exponent(x: &[f64], y: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// Time and peak memory against DOF on log-log axes, one series per boundary, with the
/// growth exponents printed and in the legend.
fn plot(table: &str, out: &str) {
    use grainwave::io::plot::{Axes, Figure, Series, Style};
    let text = std::fs::read_to_string(table).expect("read table");
    let mut rows: std::collections::BTreeMap<String, Vec<(f64, f64, f64)>> = Default::default();
    let mut head: Vec<String> = vec![];
    for line in text.lines() {
        let f: Vec<&str> = line.split(',').collect();
        if f[0] == "boundary" {
            head = f.iter().map(|s| s.to_string()).collect();
            continue;
        }
        let col = |name: &str| {
            head.iter()
                .position(|h| h == name)
                .and_then(|i| f.get(i)?.parse::<f64>().ok())
        };
        if let (Some(d), Some(t), Some(m)) = (col("dof"), col("total_s"), col("peak_mb")) {
            rows.entry(f[0].to_string()).or_default().push((d, t, m));
        }
    }
    let mut time = Axes {
        title: "time".into(),
        xlabel: "DOF".into(),
        ylabel: "seconds".into(),
        xlog: true,
        ylog: true,
        ..Default::default()
    };
    let mut mem = Axes {
        title: "peak memory".into(),
        xlabel: "DOF".into(),
        ylabel: "MB".into(),
        xlog: true,
        ylog: true,
        ..Default::default()
    };
    for (bd, r) in &rows {
        let x: Vec<f64> = r.iter().map(|v| v.0).collect();
        let t: Vec<f64> = r.iter().map(|v| v.1).collect();
        let m: Vec<f64> = r.iter().map(|v| v.2).collect();
        let (et, em) = if x.len() > 1 {
            (exponent(&x, &t), exponent(&x, &m))
        } else {
            (f64::NAN, f64::NAN)
        };
        println!("{bd}: time ~ DOF^{et:.2}, memory ~ DOF^{em:.2}");
        time.series.push(Series {
            label: format!("{bd} (DOF^{et:.2})"),
            x: x.clone(),
            y: t,
            style: Style::LineMarkers,
            ..Default::default()
        });
        mem.series.push(Series {
            label: format!("{bd} (DOF^{em:.2})"),
            x,
            y: m,
            style: Style::LineMarkers,
            ..Default::default()
        });
    }
    let fig = Figure::new(
        "grainwave modes: FCC, nev = 20 near what0 = 1",
        1,
        2,
        vec![time, mem],
    );
    grainwave::io::atomic::write_atomic(std::path::Path::new(out), fig.to_svg().as_bytes())
        .expect("write svg");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() == 3 && args[0] == "--plot" {
        plot(&args[1], &args[2]);
        return;
    }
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
    eprintln!("machine: {}", grainwave::io::machine::describe());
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
