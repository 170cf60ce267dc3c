//! `grainwave validate`: a finite block's modes against the unit-cell solver.

use crate::cli::common::{emit, parse_vec3, Format};
use crate::cli::modes::Prepared;
use anyhow::{bail, Result};
use grainwave::analysis::validate::{cloud, validate_periodic, Searched};
use grainwave::bloch::sweep::{linspace, straight_line};
use grainwave::bloch::{BlochSolver, Branch};
use grainwave::finite::block::Boundary;
use grainwave::finite::eigs::solve_modes;
use grainwave::io::plot::{Axes, Figure, Series, Style};
use std::path::PathBuf;

/// Arguments of `grainwave validate` (the block flags are those of `grainwave modes`).
#[derive(clap::Args, Debug)]
#[command(
    after_help = "A periodic block: each mode is rotated (within its degenerate cluster) into a pure Bloch wave,\nmatched to the Bloch root at its dominant k, and every Bloch root at an allowed k inside the searched\nset must have been found (multiplicities included). Exit status 2 when the worst relative error\nexceeds --max-rel-error or a root is missing.\nA free block: the modes' plane-wave cloud (k, w, weight), optionally plotted beside the Bloch curves.\n\nExamples:\n  grainwave validate --lattice fcc --cells 3,3,3 --boundary periodic --zeta 0.05 --rk 1 --rd 0.5 --target 1 --nev 20\n  grainwave validate --lattice fcc --cells 4,4,4 --boundary free --target 0.5 --nev 40 --plot output/free_cloud.svg"
)]
pub struct Args {
    #[command(flatten)]
    pub search: crate::cli::modes::BlockSearch,
    /// Largest acceptable |w_finite - w_Bloch| / |w_Bloch| (periodic blocks).
    #[arg(long, default_value_t = 1e-9, allow_negative_numbers = true)]
    pub max_rel_error: f64,
    /// Draw the modes (markers, opacity = weight) beside the Bloch curves along --dir, as SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Direction of the Bloch curves in --plot.
    #[arg(
        long,
        value_name = "X,Y,Z",
        default_value = "0,0,1",
        allow_hyphen_values = true
    )]
    pub dir: String,
    #[command(flatten)]
    pub vtk: crate::cli::finite_vtk::VtkArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Write the table here instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Progress and details on stderr.
    #[arg(short, long)]
    pub verbose: bool,
}

pub fn run(a: Args) -> Result<()> {
    // negated so that NaN is refused too
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(a.max_rel_error > 0.0) {
        bail!("--max-rel-error: must be > 0, got {}", a.max_rel_error);
    }
    let dir = parse_vec3("--dir", &a.dir)?;
    if dir.iter().all(|v| *v == 0.0) {
        bail!("--dir must not be the zero vector");
    }
    let Prepared {
        model,
        block,
        mat,
        opts,
        window,
        target,
        ..
    } = a.search.prepare()?;
    let periodic = block.boundary().iter().all(|b| *b == Boundary::Periodic);
    let verbose = a.verbose;
    let sol = solve_modes(&mat, &opts, |s| {
        if verbose {
            eprintln!("{s}");
        }
    })
    .map_err(crate::cli::common::flagify)?;
    for m in &sol.messages {
        eprintln!("note: {m}");
    }
    let solver = BlochSolver::new(model.clone())?;
    if periodic {
        let searched = match window {
            Some((lo, hi)) => Searched::Window(lo, hi),
            None => Searched::Target(target),
        };
        let v = validate_periodic(&model, &block, &mat, &sol, searched)?;
        if a.vtk.vtk.is_some() {
            // the rotated (pure Bloch) modes, with their k, weight and branch
            let projected = grainwave::analysis::validate::project(&model, &block, &sol)?;
            let drawn: Vec<_> = projected
                .iter()
                .zip(&v.modes)
                .map(|(p, c)| crate::cli::finite_vtk::DrawnMode {
                    omega: p.omega,
                    backward_error: c.backward_error,
                    vector: &p.vector,
                    k: Some(p.k),
                    weight: Some(p.weight),
                    branch: c.branch.map(|b| b.name().to_string()),
                })
                .collect();
            crate::cli::finite_vtk::write(&a.vtk, &block, &drawn)?;
        }
        let text = match a.format {
            Format::Json => {
                let mut doc = serde_json::to_value(&v)?;
                // keep the documented shape: branch as its name
                if let Some(ms) = doc["modes"].as_array_mut() {
                    for (m, c) in ms.iter_mut().zip(&v.modes) {
                        m["branch"] = serde_json::json!(c.branch.map(|b| b.name()));
                    }
                }
                // the verdict at --max-rel-error, and what failed (empty when it passes)
                let failures = v.failures(a.max_rel_error);
                doc["pass"] = serde_json::json!(failures.is_empty());
                doc["failures"] = serde_json::json!(failures);
                serde_json::to_string_pretty(&doc)? + "\n"
            }
            Format::Csv => {
                let mut s = String::from("index,Re_what,Im_what,Rkx,Rky,Rkz,weight,branch,Re_what_bloch,Im_what_bloch,rel_error,backward_error\n");
                for (i, m) in v.modes.iter().enumerate() {
                    s.push_str(&format!(
                        "{i},{:.16e},{:.16e},{:e},{:e},{:e},{:.12},{},{:.16e},{:.16e},{:.3e},{:.3e}\n",
                        m.omega[0], m.omega[1], m.k[0], m.k[1], m.k[2], m.weight, m.branch.map_or("", Branch::name), m.bloch_omega[0], m.bloch_omega[1], m.rel_error, m.backward_error
                    ));
                }
                s
            }
        };
        if let Some(p) = &a.plot {
            let pts: Vec<(f64, f64, f64)> = v
                .modes
                .iter()
                .map(|m| (khat(m.k), m.omega[0], m.weight))
                .collect();
            write_plot(p, &solver, dir, &pts, "periodic block")?;
        }
        emit(a.out.as_ref(), &text)?;
        eprintln!(
            "validation: {} modes, worst |w - w_Bloch|/|w_Bloch| = {:.2e}, lowest weight {:.12}, {} Bloch roots required, {} missing",
            v.modes.len(),
            v.max_rel_error,
            v.min_weight,
            v.required,
            v.missing.len()
        );
        let coalescing = v
            .modes
            .iter()
            .filter(|m| m.coalescing && m.rel_error > a.max_rel_error)
            .count();
        if coalescing > 0 {
            eprintln!(
                "note: {coalescing} modes belong to critically damped pairs (coalescing roots), \
                 which both solvers resolve only to sqrt(eps): they are held to {:.0e}",
                a.max_rel_error
                    .max(grainwave::analysis::validate::COALESCING_TOL)
            );
        }
        let failures = v.failures(a.max_rel_error);
        if !failures.is_empty() {
            eprintln!(
                "error: validation failed (tolerance {:.1e}): {}",
                a.max_rel_error,
                failures.join("; ")
            );
            std::process::exit(2);
        }
        Ok(())
    } else {
        let pts = cloud(&model, &block, &sol)?;
        let drawn: Vec<_> = sol
            .modes
            .iter()
            .zip(&pts)
            .map(|(m, p)| crate::cli::finite_vtk::DrawnMode {
                omega: m.omega,
                backward_error: m.backward_error,
                // in a cluster, the standing wave the point describes
                vector: &p.vector,
                k: Some(p.k),
                weight: Some(p.weight),
                branch: None,
            })
            .collect();
        crate::cli::finite_vtk::write(&a.vtk, &block, &drawn)?;
        let text = match a.format {
            Format::Json => {
                serde_json::to_string_pretty(&serde_json::json!({
                    "modes": pts.iter().map(|p| serde_json::json!({"omega": p.omega, "k": p.k, "khat": p.khat, "weight": p.weight})).collect::<Vec<_>>(),
                    "boundary": "free (weights: standing waves, k and -k together)",
                }))? + "\n"
            }
            Format::Csv => {
                let mut s = String::from("index,Re_what,Im_what,Rkx,Rky,Rkz,khat,weight\n");
                for (i, p) in pts.iter().enumerate() {
                    s.push_str(&format!(
                        "{i},{:.16e},{:.16e},{:e},{:e},{:e},{:.6},{:.6}\n",
                        p.omega[0], p.omega[1], p.k[0], p.k[1], p.k[2], p.khat, p.weight
                    ));
                }
                s
            }
        };
        if let Some(p) = &a.plot {
            let cl: Vec<(f64, f64, f64)> =
                pts.iter().map(|p| (p.khat, p.omega[0], p.weight)).collect();
            write_plot(p, &solver, dir, &cl, "free block")?;
        }
        emit(a.out.as_ref(), &text)?;
        eprintln!("free block: {} modes projected; weights are standing-wave fractions (low = surface-dominated)", pts.len());
        Ok(())
    }
}

fn khat(k: [f64; 3]) -> f64 {
    grainwave::model::units::khat_from_rk((k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt())
}

/// Bloch curves (Re w) along `dir` with the modes as markers (opacity = weight).
fn write_plot(
    path: &std::path::Path,
    solver: &BlochSolver,
    dir: [f64; 3],
    pts: &[(f64, f64, f64)],
    what: &str,
) -> Result<()> {
    let kmax = pts.iter().map(|p| p.0).fold(0.5, f64::max) * 1.05;
    let khats = linspace(0.0, kmax, 200);
    let sweep = solver.sweep(&straight_line(dir, &khats), Some(dir))?;
    let mut series = Vec::new();
    for (b, occ) in [
        (Branch::LA, 0),
        (Branch::TA, 0),
        (Branch::TA, 1),
        (Branch::LO, 0),
        (Branch::TO, 0),
        (Branch::TO, 1),
    ] {
        let y: Vec<f64> = sweep
            .points
            .iter()
            .map(|p| {
                p.point
                    .modes
                    .iter()
                    .filter(|m| m.branch == b)
                    .nth(occ)
                    .map_or(f64::NAN, |m| m.root.omega.re)
            })
            .collect();
        let color = match b {
            Branch::LA => "#0072B2",
            Branch::TA => "#D55E00",
            Branch::LO => "#009E73",
            Branch::TO => "#CC79A7",
        };
        series.push(Series {
            label: if occ == 0 {
                format!("Bloch {}", b.name())
            } else {
                String::new()
            },
            x: khats.clone(),
            y,
            style: if occ == 1 { Style::Dashed } else { Style::Line },
            color: Some(color.into()),
            ..Default::default()
        });
    }
    series.push(Series {
        label: format!("{what} modes (opacity = weight)"),
        x: pts.iter().map(|p| p.0).collect(),
        y: pts.iter().map(|p| p.1).collect(),
        style: Style::Markers,
        color: Some("#000000".into()),
        alpha: Some(pts.iter().map(|p| p.2.clamp(0.05, 1.0)).collect()),
        label_at_end: false,
    });
    let d = grainwave::bloch::branches::unit(dir);
    let axes = Axes {
        title: format!(
            "finite modes vs Bloch curves along [{:.2} {:.2} {:.2}]",
            d[0], d[1], d[2]
        ),
        xlabel: "khat = 2R|k|/pi of the dominant plane wave".into(),
        ylabel: "Re what = Re w sqrt(m/kn)".into(),
        series,
        ..Default::default()
    };
    let fig = Figure::new(
        format!("{what}: spectral decomposition of the modes"),
        1,
        1,
        vec![axes],
    );
    grainwave::io::atomic::write_atomic(path, fig.to_svg().as_bytes())?;
    Ok(())
}
