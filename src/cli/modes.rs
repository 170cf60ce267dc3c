//! `grainwave modes`: damped modes of a finite block.

use crate::cli::common::{emit, flagify, Format, ModelArgs};
use anyhow::{bail, Context, Result};
use grainwave::finite::cluster_hint::predict;
use grainwave::finite::{solve_modes, Block, Boundary, Matrices, ModeOptions, ModeSolution};
use grainwave::model::LatticeKind;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// The block and which of its modes to find: shared by `modes` and `validate`.
#[derive(clap::Args, Debug, Clone)]
pub struct BlockSearch {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Cubic cells per axis: NX,NY,NZ (each >= 1), or one N for N,N,N.
    #[arg(long, value_name = "NX,NY,NZ", default_value = "4,4,4")]
    pub cells: String,
    /// Boundary: periodic or free, for all axes or per axis (e.g. periodic,periodic,free).
    #[arg(long, value_name = "periodic|free", default_value = "periodic")]
    pub boundary: String,
    /// Target frequency what0: the modes nearest it are returned.
    #[arg(long, value_name = "W0", allow_negative_numbers = true)]
    pub target: Option<f64>,
    /// Number of modes nearest the target (extended to whole degenerate clusters).
    #[arg(long, default_value_t = 20, allow_negative_numbers = true)]
    pub nev: usize,
    /// Instead of --nev: every mode with Re what in [A, B].
    #[arg(long, value_name = "A:B", allow_hyphen_values = true)]
    pub window: Option<String>,
    /// Relative residual tolerance of the iteration.
    #[arg(long, default_value_t = 1e-10, allow_negative_numbers = true)]
    pub tol: f64,
    /// Krylov block size. Default: on a fully periodic block at a target other than 0, one
    /// more than the largest cluster the unit cell predicts among the wanted roots (within
    /// 8..48); otherwise 24 with a periodic axis, 8 for free blocks. Clusters as large as
    /// the block trigger a verification pass that completes them.
    #[arg(long, allow_negative_numbers = true)]
    pub block: Option<usize>,
    /// Krylov subspace size (default: max(2 nev + 4 block, 12 block, 120), at least 200 for a block of up to 12).
    #[arg(long, allow_negative_numbers = true)]
    pub max_dim: Option<usize>,
    /// Restarts before giving up.
    #[arg(long, default_value_t = 300, allow_negative_numbers = true)]
    pub max_restarts: usize,
    /// Use the dense linearisation (all roots; blocks up to ~2000 DOF).
    #[arg(long)]
    pub dense: bool,
    /// Never take the proportional-damping fast path.
    #[arg(long)]
    pub general: bool,
}

/// A block assembled and its solver options checked, ready for [`solve_modes`].
pub struct Prepared {
    pub model: grainwave::model::Model,
    pub block: Block,
    pub mat: Matrices,
    pub opts: ModeOptions,
    pub window: Option<(f64, f64)>,
    pub target: f64,
    /// Assembly time [s].
    pub assembly: f64,
    /// Time of the unit-cell prediction of the largest cluster (periodic blocks) [s].
    pub cluster_hint: f64,
}

impl BlockSearch {
    /// Checks every flag (naming it on error), builds the block and its matrices.
    pub fn prepare(&self) -> Result<Prepared> {
        let a = self;
        if a.model.normals.is_some() {
            bail!("--normals: finite blocks need a cubic lattice; use --lattice fcc|bcc|sc");
        }
        let model = a.model.model()?;
        let cells = parse_cells(&a.cells)?;
        let boundary = parse_boundary(&a.boundary)?;
        let window = a.window.as_deref().map(parse_window).transpose()?;
        let target = match (a.target, window) {
            (Some(t), _) => t,
            (None, Some((lo, hi))) => 0.5 * (lo + hi),
            (None, None) => bail!("--target: give the target frequency W0 (or a --window A:B)"),
        };
        if !target.is_finite() {
            bail!("--target: must be a finite number, got {target}");
        }
        if a.nev == 0 {
            bail!("--nev: must be at least 1");
        }
        if !(a.tol > 0.0 && a.tol < 1.0) {
            bail!("--tol: must be in (0, 1), got {}", a.tol);
        }
        if a.block == Some(0) {
            bail!("--block: must be at least 1");
        }
        if let Some(m) = a.max_dim {
            if m < 2 {
                bail!("--max-dim: must be at least 2");
            }
        }
        let t = Instant::now();
        let block = Block::new(&model.lattice, cells, boundary)
            .map_err(|e| anyhow::anyhow!("--cells: {e}"))?;
        let mat = Matrices::assemble(&block, &model);
        let assembly = t.elapsed().as_secs_f64();
        if window.is_none() && a.nev > 2 * mat.n {
            bail!(
                "--nev: {} is more than the {} roots of a {}-DOF block",
                a.nev,
                2 * mat.n,
                mat.n
            );
        }
        if a.dense && mat.n > 6000 {
            bail!(
                "--dense: the block has {} DOF; the dense path is for up to ~2000",
                mat.n
            );
        }
        let periodic = boundary.contains(&Boundary::Periodic);
        let cubic = matches!(
            model.lattice.kind(),
            LatticeKind::Fcc | LatticeKind::Bcc | LatticeKind::Sc
        );
        let mut opts = ModeOptions {
            target,
            nev: a.nev,
            window,
            tol: a.tol,
            block: a.block,
            max_dim: a.max_dim,
            max_restarts: a.max_restarts,
            dense: a.dense,
            general: a.general,
            proportional: model.law.proportional_factor(),
            // a periodic axis: stars of k (up to 48 = |O_h|); free cubes: small irreps
            max_cluster: if periodic && cubic { 48 } else { 8 },
            ..Default::default()
        };
        let t = Instant::now();
        predict(&model, &block, &mut opts);
        let cluster_hint = t.elapsed().as_secs_f64();
        Ok(Prepared {
            model,
            block,
            mat,
            opts,
            window,
            target,
            assembly,
            cluster_hint,
        })
    }
}

/// Arguments of `grainwave modes`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "The block is NX x NY x NZ cubic cells (FCC: 4 spheres per cell, BCC: 2, SC: 1), 6 DOF per\nsphere. Modes are the complex frequencies what (Im > 0 is decay) nearest --target, whole\ndegenerate clusters included (so more than --nev may come back), or all with Re what in --window.\n\nExamples:\n  grainwave modes --lattice fcc --cells 4,4,4 --boundary periodic --zeta 0.05 --rk 1 --rd 0.5 --target 1 --nev 20\n  grainwave modes --lattice sc --cells 6,6,6 --boundary free --target 0.8 --window 0.7:0.9 --format json\n  grainwave modes --lattice bcc --cells 3,3,3 --boundary periodic,free,free --target 0 --nev 12 --verbose"
)]
pub struct Args {
    #[command(flatten)]
    pub search: BlockSearch,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Write the table here instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Say which solver path ran, with progress and timings, on stderr.
    #[arg(short, long)]
    pub verbose: bool,
    #[command(flatten)]
    pub vtk: crate::cli::finite_vtk::VtkArgs,
}

pub(crate) fn parse_cells(s: &str) -> Result<[usize; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let parse = |p: &str| -> Result<usize> {
        p.parse::<usize>()
            .with_context(|| format!("--cells: {p:?} is not a whole number"))
    };
    let c = match parts.len() {
        1 => {
            let n = parse(parts[0])?;
            [n, n, n]
        }
        3 => [parse(parts[0])?, parse(parts[1])?, parse(parts[2])?],
        _ => bail!("--cells: expected NX,NY,NZ or N, got {s:?}"),
    };
    if c.contains(&0) {
        bail!("--cells: every axis needs at least one cell, got {s:?}");
    }
    Ok(c)
}

pub(crate) fn parse_boundary(s: &str) -> Result<[Boundary; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let one = |p: &str| -> Result<Boundary> {
        p.parse::<Boundary>()
            .map_err(|_| anyhow::anyhow!("--boundary: {p:?} is not periodic or free"))
    };
    Ok(match parts.len() {
        1 => [one(parts[0])?; 3],
        3 => [one(parts[0])?, one(parts[1])?, one(parts[2])?],
        _ => bail!("--boundary: expected periodic, free, or one per axis X,Y,Z; got {s:?}"),
    })
}

pub(crate) fn parse_window(s: &str) -> Result<(f64, f64)> {
    let Some((a, b)) = s.split_once(':') else {
        bail!("--window: expected A:B, got {s:?}");
    };
    let a: f64 = a
        .trim()
        .parse()
        .with_context(|| format!("--window: A {a:?} is not a number"))?;
    let b: f64 = b
        .trim()
        .parse()
        .with_context(|| format!("--window: B {b:?} is not a number"))?;
    if !a.is_finite() || !b.is_finite() {
        bail!("--window: A and B must be finite, got {s:?}");
    }
    if a >= b {
        bail!("--window: the window {s:?} is empty (need A < B)");
    }
    Ok((a, b))
}

pub fn run(a: Args) -> Result<()> {
    let t_all = Instant::now();
    let Prepared {
        model,
        block,
        mat,
        opts,
        assembly,
        cluster_hint,
        ..
    } = a.search.prepare()?;
    let (cells, boundary) = (block.cells(), block.boundary());
    let verbose = a.verbose;
    if verbose {
        eprintln!(
            "block: {} {}x{}x{} cells, boundary {}, {} spheres, {} contacts, {} DOF, nnz(K) = {}; assembled in {:.3} s",
            model.lattice.kind(),
            cells[0],
            cells[1],
            cells[2],
            boundary.map(|b| b.to_string()).join(","),
            block.len(),
            block.contacts().len(),
            mat.n,
            mat.nnz(),
            assembly
        );
        if let Some(c) = opts.expected_cluster {
            eprintln!(
                "the unit cell at the block's {} wave vectors predicts clusters of up to {c} roots \
                 near the target (the default block size follows it), in {cluster_hint:.3} s",
                block.len()
            );
        }
        if let (Some(spec), Some((a, b))) = (&opts.spectrum, opts.window) {
            let inside: Vec<_> = spec
                .0
                .iter()
                .filter(|w| grainwave::finite::eigs::in_window(**w, a, b, opts.cluster_tol))
                .collect();
            eprintln!(
                "the unit cell at the block's {} wave vectors gives its spectrum: {} roots in the \
                 window, up to Im w = {:.4e}, in {cluster_hint:.3} s",
                block.len(),
                inside.len(),
                inside.iter().map(|w| w.im).fold(0.0, f64::max)
            );
        }
    }
    let bar = if std::io::stderr().is_terminal() && !verbose {
        let pb = indicatif::ProgressBar::new_spinner();
        pb.enable_steady_tick(std::time::Duration::from_millis(120));
        pb.set_message(format!("{} DOF: factorising", mat.n));
        Some(pb)
    } else {
        None
    };
    let sol = solve_modes(&mat, &opts, |s| {
        if let Some(pb) = &bar {
            pb.set_message(s.to_string());
        } else if verbose {
            eprintln!("{s}");
        }
    })
    .map_err(flag_error)?;
    if let Some(pb) = bar {
        pb.finish_and_clear();
    }
    for m in &sol.messages {
        if !verbose {
            eprintln!("note: {m}");
        }
    }
    let total = t_all.elapsed().as_secs_f64();
    if verbose {
        eprintln!(
            "path: {}; block size {}, subspace {}, {} operator applications ({} blocks), {} restarts",
            sol.path, sol.block, sol.max_dim, sol.applications, sol.block_applications, sol.restarts
        );
        eprintln!(
            "timings: assembly {:.3} s, factorisation {:.3} s, iteration {:.3} s, total {:.3} s",
            assembly, sol.timings.factorization, sol.timings.iteration, total
        );
    }
    let text = match a.format {
        Format::Csv => to_csv(&sol, assembly, cluster_hint, total),
        Format::Json => to_json(&sol, &block, assembly, cluster_hint, total)?,
    };
    let drawn: Vec<_> = sol
        .modes
        .iter()
        .map(|m| crate::cli::finite_vtk::DrawnMode {
            omega: m.omega,
            backward_error: m.backward_error,
            vector: &m.vector,
            k: None,
            weight: None,
            branch: None,
        })
        .collect();
    crate::cli::finite_vtk::write(&a.vtk, &block, &drawn)?;
    emit(a.out.as_ref(), &text)
}

fn flag_error(e: grainwave::Error) -> anyhow::Error {
    let msg = e.to_string();
    for f in [
        "target", "nev", "window", "tol", "block", "dense", "cells", "boundary",
    ] {
        let from = format!("`{f}`");
        if msg.contains(&from) {
            return anyhow::anyhow!(msg.replacen(&from, &format!("`--{f}`"), 1));
        }
    }
    flagify(e)
}

fn to_csv(sol: &ModeSolution, assembly: f64, cluster_hint: f64, total: f64) -> String {
    let mut s = format!(
        "# path: {}\n# timings_s: assembly={:.6} cluster_hint={:.6} factorization={:.6} iteration={:.6} total={:.6}\n",
        sol.path,
        assembly,
        cluster_hint,
        sol.timings.factorization,
        sol.timings.iteration + sol.timings.postprocess,
        total
    );
    s.push_str("index,re_omega,im_omega,backward_error,cluster\n");
    for (i, m) in sol.modes.iter().enumerate() {
        s.push_str(&format!(
            "{},{:.16e},{:.16e},{:.3e},{}\n",
            i, m.omega.re, m.omega.im, m.backward_error, m.cluster
        ));
    }
    s
}

fn to_json(
    sol: &ModeSolution,
    block: &Block,
    assembly: f64,
    cluster_hint: f64,
    total: f64,
) -> Result<String> {
    use serde_json::json;
    let modes: Vec<_> = sol
        .modes
        .iter()
        .enumerate()
        .map(|(i, m)| {
            json!({"index": i, "omega": [m.omega.re, m.omega.im], "backward_error": m.backward_error, "cluster": m.cluster})
        })
        .collect();
    let doc = json!({
        "modes": modes,
        "timings": {
            "assembly": assembly,
            "cluster_hint": cluster_hint,
            "factorization": sol.timings.factorization,
            "iteration": sol.timings.iteration + sol.timings.postprocess,
            "total": total,
        },
        "path": format!("{:?}", sol.path),
        "shift": [sol.shift.re, sol.shift.im],
        "dof": block.dof(),
        "spheres": block.len(),
        "contacts": block.contacts().len(),
        "block_size": sol.block,
        "applications": sol.applications,
        "restarts": sol.restarts,
        "messages": sol.messages,
    });
    Ok(serde_json::to_string_pretty(&doc)? + "\n")
}
