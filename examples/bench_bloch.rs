//! Bloch sweep throughput: k-points per second with eigenvectors, backward errors and branch
//! labels (continuity-followed), for general and proportional damping.
//!
//!     cargo run --release --example bench_bloch [POINTS] [REPEATS] [CASE]
//!
//! Prints the machine, its thread count and the median of REPEATS runs (default 1e5 points, 5
//! runs). CASE (a substring, e.g. `proportional`) runs only the matching cases. Compare with `python3 benches/numpy_companion.py` (batched numpy eig).

use grainwave::bloch::sweep::{logspace, straight_line};
use grainwave::bloch::{BlochSolver, PathChoice};
use grainwave::model::{ContactLaw, Lattice, Model};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> grainwave::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let only: Option<&str> = args.get(3).map(String::as_str);
    println!("machine: {}", grainwave::io::machine::describe());
    println!("threads: {}", rayon::current_num_threads());
    println!(
        "{:<34} {:>10} {:>14} {:>12}",
        "case", "points", "points/s", "worst eta"
    );
    for (name, lat, zeta, rk, rd, dir, path) in [
        (
            "FCC general (zeta .05, rD .5)",
            Lattice::fcc(),
            0.05,
            1.0,
            0.5,
            [0.0, 0.0, 1.0],
            PathChoice::Auto,
        ),
        (
            "FCC general, oblique k",
            Lattice::fcc(),
            0.05,
            1.0,
            0.5,
            [0.3, -0.5, 0.8],
            PathChoice::Auto,
        ),
        (
            "FCC proportional (rD = rK)",
            Lattice::fcc(),
            0.05,
            1.0,
            1.0,
            [0.0, 0.0, 1.0],
            PathChoice::Auto,
        ),
        (
            "BCC general (zeta .05, rD .5)",
            Lattice::bcc(),
            0.05,
            1.0,
            0.5,
            [0.0, 0.0, 1.0],
            PathChoice::Auto,
        ),
        (
            "FCC dense companion + refine",
            Lattice::fcc(),
            0.05,
            1.0,
            0.5,
            [0.0, 0.0, 1.0],
            PathChoice::Dense,
        ),
    ] {
        if only.is_some_and(|o| !name.contains(o)) {
            continue;
        }
        let model = Model::new(lat, ContactLaw::nondimensional(zeta, rk, rd)?, 0.4)?;
        let mut solver = BlochSolver::new(model)?;
        solver.path = path;
        let count = if path == PathChoice::Dense { n / 10 } else { n };
        let ks = straight_line(dir, &logspace(1e-3, 1.0, count));
        let mut rates = Vec::new();
        let mut worst = 0.0f64;
        for _ in 0..reps {
            let t = Instant::now();
            let sweep = solver.sweep(&ks, Some(dir))?;
            let dt = t.elapsed().as_secs_f64();
            rates.push(count as f64 / dt);
            worst = sweep
                .points
                .iter()
                .map(|p| p.point.max_backward_error())
                .fold(worst, f64::max);
        }
        println!(
            "{name:<34} {count:>10} {:>14.0} {worst:>12.1e}",
            median(rates)
        );
    }
    Ok(())
}
