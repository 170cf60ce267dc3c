//! `grainwave tradeoff`: the measured speed-accuracy trade of the solvers (a report).

use anyhow::{bail, Context, Result};
use grainwave::analysis::tradeoff::{
    bloch_tradeoff, figure, finite_tradeoff, load_reference, markdown, scaling_comparison,
};
use grainwave::model::{ContactLaw, Lattice, Model};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `grainwave tradeoff`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Writes tradeoff.md (tables), tradeoff.json (all numbers) and tradeoff.svg (time against true\nerror, log-log) into --out-dir. The finite part runs the shift-invert QEP solver on a periodic FCC\nblock (zeta 0.05, rK 1, rD 0.5) for each tolerance and subspace size and validates every run\nagainst the Bloch solver; the Bloch part times the paths on the 218 wave vectors of the\nextended-precision reference; the scaling part compares the plain companion eig with and\nwithout Fan-Lin-Van Dooren and tropical scaling.\n\nExamples:\n  grainwave tradeoff --cells 6 --out-dir output/tradeoff\n  grainwave tradeoff --cells 8 --tols 1e-4,1e-8,1e-12 --max-dims 288 --skip-bloch"
)]
pub struct Args {
    /// Cells N of the N x N x N periodic FCC block.
    #[arg(long, default_value_t = 6)]
    pub cells: usize,
    /// Tolerances of the finite solver, comma-separated.
    #[arg(long, default_value = "1e-4,1e-6,1e-8,1e-10,1e-12")]
    pub tols: String,
    /// Krylov subspace sizes (max_dim; the block size is 48), comma-separated.
    #[arg(long, default_value = "192,288,480")]
    pub max_dims: String,
    /// Target what of the finite solver.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub target: f64,
    /// Modes of the finite solver.
    #[arg(long, default_value_t = 20)]
    pub nev: usize,
    /// The extended-precision Bloch reference.
    #[arg(long, default_value = "tests/reference/bloch_roots.json")]
    pub reference: PathBuf,
    /// Timing repetitions of the Bloch paths (median).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Leave out the finite solver.
    #[arg(long)]
    pub skip_finite: bool,
    /// Leave out the Bloch paths and the scaling comparison.
    #[arg(long)]
    pub skip_bloch: bool,
    /// Folder for tradeoff.md, tradeoff.json, tradeoff.svg.
    #[arg(long, default_value = "output/tradeoff")]
    pub out_dir: PathBuf,
}

fn parse_list<T: std::str::FromStr>(flag: &str, s: &str) -> Result<Vec<T>> {
    s.split(',')
        .map(str::trim)
        .map(|p| {
            p.parse::<T>()
                .map_err(|_| anyhow::anyhow!("{flag}: {p:?} is not a valid number"))
        })
        .collect()
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("{cpu}, {threads} threads available")
}

pub fn run(a: Args) -> Result<()> {
    let tols: Vec<f64> = parse_list("--tols", &a.tols)?;
    if tols.is_empty() || tols.iter().any(|t| !(*t > 0.0 && *t < 1.0)) {
        bail!("--tols: every tolerance must be in (0, 1)");
    }
    let dims: Vec<usize> = parse_list("--max-dims", &a.max_dims)?;
    if dims.iter().any(|&d| d < 2) {
        bail!("--max-dims: every subspace size must be at least 2");
    }
    if a.cells == 0 {
        bail!("--cells: must be at least 1");
    }
    if a.nev == 0 {
        bail!("--nev: must be at least 1");
    }
    let t_all = Instant::now();
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5)?;
    let model = Model::new(Lattice::fcc(), law, 0.4)?;
    let finite = if a.skip_finite {
        vec![]
    } else {
        finite_tradeoff(&model, a.cells, a.target, a.nev, &tols, &dims, |s| {
            eprintln!("{s}")
        })?
    };
    let (bloch, scaling) = if a.skip_bloch {
        (vec![], vec![])
    } else {
        let text = std::fs::read_to_string(&a.reference)
            .with_context(|| format!("--reference: cannot read {}", a.reference.display()))?;
        let cases = load_reference(&text)?;
        let b = bloch_tradeoff(&cases, a.repeats)?;
        eprintln!("bloch paths: {} rows", b.len());
        let s = scaling_comparison(&cases)?;
        eprintln!("scaling: {} rows", s.len());
        (b, s)
    };
    let n = a.cells;
    let caption = format!(
        "periodic FCC {n}x{n}x{n} ({} DOF), zeta 0.05, rK 1, rD 0.5, target {}, nev {}, block 48",
        24 * n * n * n,
        a.target,
        a.nev
    );
    let mut md = format!(
        "Machine: {}; grainwave {}; total {:.1} s.\n\n",
        machine(),
        env!("CARGO_PKG_VERSION"),
        t_all.elapsed().as_secs_f64()
    );
    md.push_str(&markdown(&finite, &caption, &bloch, &scaling));
    let json = serde_json::json!({
        "machine": machine(),
        "finite_caption": caption,
        "finite": finite,
        "bloch": bloch,
        "scaling": scaling,
    });
    let dir = &a.out_dir;
    grainwave::io::atomic::write_atomic(&dir.join("tradeoff.md"), md.as_bytes())?;
    grainwave::io::atomic::write_atomic(
        &dir.join("tradeoff.json"),
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    grainwave::io::atomic::write_atomic(
        &dir.join("tradeoff.svg"),
        figure(&finite, &bloch).to_svg().as_bytes(),
    )?;
    print!("{md}");
    eprintln!(
        "wrote {}/tradeoff.md, tradeoff.json, tradeoff.svg",
        dir.display()
    );
    Ok(())
}
