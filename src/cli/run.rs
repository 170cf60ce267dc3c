//! `grainwave run SCENE.toml`: computes exactly what a scene asks for and writes it under
//! `output/<scene name>/`, with `summary.json` and `report.txt`.
//!
//! Order: parse and check the scene, plan (what runs, what is skipped, what is reduced, the
//! memory estimate), compute everything, and only then write (VTK into a staging folder that
//! replaces `vtk/` by a rename, tables atomically), so a failure writes nothing.

use crate::cli::bloch_plot;
use anyhow::{anyhow, bail, Context, Result};
use grainwave::analysis::projection::ProjectedMode;
use grainwave::analysis::validate::{project, validate_periodic, Searched, Validation};
use grainwave::bloch::{BlochSolver, Branch, Root, Sweep};
use grainwave::finite::{solve_modes, Block, Boundary, Matrices, ModeOptions, ModeSolution};
use grainwave::io::atomic::write_atomic;
use grainwave::io::plot::{Axes, Figure, Series, Style};
use grainwave::io::scene::{
    allowed_along, available_memory, estimate_memory, minimal_cells, BlochPath, MemoryEstimate,
    Scene, VtkSelection,
};
use grainwave::io::vtk::{self, ModeInfo, ModeShape, VtkOptions};
use grainwave::model::units::khat_from_rk;
use grainwave::model::{lattice_norm, Scales};
use num_complex::Complex64 as C64;
use serde_json::{json, Value};
use std::f64::consts::PI;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `grainwave run`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "A scene file (TOML) describes the model ([model], [model.particle], [model.contact]), an\noptional finite [block] and the studies to run, each optional: [bloch], [modes], [validate],\n[vtk], [plots]. Only the studies present are computed. Every key: docs/scenes.md.\n\nOutput: <DIR>/<scene name>/ (default output/<scene name>/): bloch.csv/.json/.svg,\nmodes.csv/.json/.svg, validate.csv, vtk/, summary.json, report.txt (those the scene asks for).\nPhysical scenes (a particle radius) give f_Hz, omega_rad_per_s, decay_rate_per_s, k_per_m;\nnon-dimensional ones Re_what, Im_what, khat.\n\nExamples:\n  grainwave run examples/scenes/default.toml\n  grainwave run examples/scenes/glass_beads.toml --output results\n  grainwave run my_scene.toml --check      # check the scene and print the plan, write nothing"
)]
pub struct Args {
    /// The scene file (TOML).
    #[arg(value_name = "SCENE.toml")]
    pub scene: PathBuf,
    /// Folder that receives <scene name>/.
    #[arg(long, value_name = "DIR", default_value = "output")]
    pub output: PathBuf,
    /// No progress bars and no report on stdout (the report is still written).
    #[arg(short, long)]
    pub quiet: bool,
    /// Check the scene and print the plan (studies, skips, reductions, memory), write nothing.
    #[arg(long)]
    pub check: bool,
}

/// Progress on stderr, only for a terminal and without --quiet.
struct Progress {
    on: bool,
}

impl Progress {
    fn spinner(&self, msg: String) -> Option<indicatif::ProgressBar> {
        if !self.on {
            return None;
        }
        let pb = indicatif::ProgressBar::new_spinner();
        pb.enable_steady_tick(std::time::Duration::from_millis(120));
        pb.set_message(msg);
        Some(pb)
    }
}

fn done(pb: Option<indicatif::ProgressBar>) {
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
}

/// What runs, what is skipped and what is reduced.
struct Plan {
    /// Cells of the block actually built (after reduction).
    cells: Option<[usize; 3]>,
    reduced: Option<Value>,
    skipped: Vec<Value>,
    notes: Vec<String>,
    memory: Option<MemoryEstimate>,
}

fn skip(what: &str, why: &str) -> Value {
    json!({"what": what, "why": why})
}

fn plan(scene: &Scene) -> Result<Plan> {
    let mut skipped = Vec::new();
    let mut notes = Vec::new();
    if scene.bloch.is_none() {
        skipped.push(skip("bloch sweep", "no [bloch] study"));
    }
    if scene.modes.is_none() {
        let why = if scene.block.is_some() {
            "no [modes] study: the [block] is described but no finite block is built or assembled"
        } else {
            "no [modes] study: no finite block is built or assembled"
        };
        skipped.push(skip("finite block", why));
    }
    if scene.validate.is_none() {
        skipped.push(skip("validation", "no [validate] study"));
    }
    if scene.vtk.as_ref().is_none_or(|v| v.modes.is_none()) {
        if scene.vtk.is_none() {
            skipped.push(skip("vtk", "no [vtk] study: no mode shapes are written"));
        }
        if scene.modes.is_some() {
            notes.push(
                "finite eigenvectors: the solver computes them with the eigenvalues (each mode's \
                 backward error needs its vector; the finite solver has no eigenvalues-only \
                 mode), but they are not written without [vtk]"
                    .into(),
            );
        }
    }
    match &scene.plots {
        None => skipped.push(skip("plots", "no [plots] study")),
        Some(p) => {
            if !p.bloch && scene.bloch.is_some() {
                skipped.push(skip("bloch plot", "[plots] bloch = false"));
            }
            if !p.modes && scene.modes.is_some() {
                skipped.push(skip("modes plot", "[plots] modes = false"));
            }
        }
    }
    let mut cells = None;
    let mut reduced = None;
    let mut memory = None;
    if let (Some(m), Some(b)) = (&scene.modes, &scene.block) {
        let edge = scene
            .model
            .lattice
            .cubic_cell_edge()
            .ok_or_else(|| anyhow!("[block]: finite blocks need fcc, bcc or sc"))?;
        let mut c = b.cells;
        if let Some(dir) = m.direction {
            let targets = allowed_along(b.cells, edge, dir);
            let min = minimal_cells(b.cells, edge, &targets);
            if min != b.cells {
                if b.reduce {
                    reduced = Some(json!({
                        "from": b.cells,
                        "to": min,
                        "why": format!(
                            "[modes] direction = {:?} wants only k along it; the {} allowed k of the \
                             {}x{}x{} periodic block along it are all carried by {}x{}x{} cells \
                             (k_i = 2 pi m_i / (n_i a)), whose modes are a subset of the full block's",
                            dir, targets.len(), b.cells[0], b.cells[1], b.cells[2], min[0], min[1], min[2]
                        ),
                        "wave_vectors_Rk": targets,
                    }));
                    c = min;
                } else {
                    notes.push(format!(
                        "the block could shrink to {}x{}x{} cells for [modes] direction, but [block] reduce = false",
                        min[0], min[1], min[2]
                    ));
                }
            }
        }
        // the finite solver's defaults (finite::eigs): block = max_cluster in [4, 24],
        // subspace max(2 nev + 4 block, 12 block, 120), at least 200 for a block of up to 12.
        // A fully periodic block's block comes from the unit cell (finite::cluster_hint):
        // smaller, or above 24 only where a wanted cluster has more than 24 roots (then its
        // basis is larger than estimated here, by the same factor)
        let periodic = b.boundary.contains(&Boundary::Periodic);
        let bs = max_cluster(periodic).clamp(4, 24);
        let nev = if m.window.is_some() { 20 } else { m.nev };
        let basis = grainwave::finite::eigs::default_subspace(bs, nev);
        let est = estimate_memory(&scene.model.lattice, c, b.boundary, basis, m.dense);
        if let Some(avail) = available_memory() {
            if est.bytes > avail {
                bail!(
                    "[block] cells = {:?}: the finite block ({} spheres, {} DOF, ~{} contacts) \
                     needs about {} by the estimate (K/D: 2 x 24 B x nnz {} with nnz = 36 \
                     (spheres + 2 contacts); LU: 24 B x 80 n^(4/3) = {:.3e} entries; Krylov basis: \
                     {} x 2n complex{}), more than the {} this machine has available \
                     (MemAvailable); refused before assembly. Use fewer cells.",
                    c,
                    est.spheres,
                    est.dof,
                    est.contacts,
                    human_bytes(est.bytes),
                    est.nnz,
                    est.lu_nnz,
                    basis,
                    if m.dense {
                        "; dense: 4 x (2n)^2 complex"
                    } else {
                        ""
                    },
                    human_bytes(avail)
                );
            }
        }
        memory = Some(est);
        cells = Some(c);
    } else if scene.block.is_some() {
        // described but unused; nothing to estimate
    }
    Ok(Plan {
        cells,
        reduced,
        skipped,
        notes,
        memory,
    })
}

/// Largest degenerate cluster the block's symmetry allows, as `grainwave modes` sets it: a
/// periodic axis gives stars of k (up to 48 = |O_h|), free cubes small irreps.
fn max_cluster(periodic: bool) -> usize {
    if periodic {
        48
    } else {
        8
    }
}

fn human_bytes(b: f64) -> String {
    if b >= 1e12 {
        format!("{:.1} TB", b / 1e12)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.0} kB", b / 1e3)
    }
}

/// The Bloch study's wave vectors, built by the same functions as `grainwave bloch`'s.
fn bloch_request(
    scene: &Scene,
    solver: &BlochSolver,
) -> Result<(crate::cli::bloch::Request, bool)> {
    let study = scene.bloch.as_ref().expect("bloch study");
    let req = match &study.path {
        BlochPath::Symmetry { names, points } => {
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            crate::cli::bloch::path_request(solver, &names, *points).context("[bloch] path")?
        }
        BlochPath::Line {
            direction,
            start,
            stop,
            count,
            log,
        } => {
            let khats = if *count == 1 {
                vec![*start]
            } else if *log {
                grainwave::bloch::sweep::logspace(*start, *stop, *count)
            } else {
                grainwave::bloch::sweep::linspace(*start, *stop, *count)
            };
            crate::cli::bloch::line_request(*direction, &khats)
        }
    };
    Ok((req, study.all_roots))
}

/// Physical or non-dimensional columns.
struct Units {
    scales: Option<Scales>,
}

impl Units {
    fn freq_header(&self, prefix: &str) -> String {
        match self.scales {
            Some(_) => format!("{prefix}f_Hz,{prefix}omega_rad_per_s,{prefix}decay_rate_per_s"),
            None => format!("{prefix}Re_what,{prefix}Im_what"),
        }
    }
    fn freq(&self, w: C64) -> String {
        match &self.scales {
            Some(s) => format!(
                "{:.12e},{:.12e},{:.12e}",
                s.omega(w.re) / (2.0 * PI),
                s.omega(w.re),
                s.omega(w.im)
            ),
            None => format!("{:.16e},{:.16e}", w.re, w.im),
        }
    }
    fn freq_json(&self, w: C64) -> Value {
        match &self.scales {
            Some(s) => json!({
                "f_Hz": s.omega(w.re) / (2.0 * PI),
                "omega_rad_per_s": s.omega(w.re),
                "decay_rate_per_s": s.omega(w.im),
                "what": [w.re, w.im],
            }),
            None => json!({"what": [w.re, w.im]}),
        }
    }
    fn k_header(&self, prefix: &str) -> String {
        match self.scales {
            Some(_) => format!("{prefix}kx_per_m,{prefix}ky_per_m,{prefix}kz_per_m"),
            None => format!("{prefix}Rkx,{prefix}Rky,{prefix}Rkz"),
        }
    }
    fn k(&self, k: [f64; 3]) -> String {
        match &self.scales {
            Some(s) => format!(
                "{:.12e},{:.12e},{:.12e}",
                s.wavenumber(k[0]),
                s.wavenumber(k[1]),
                s.wavenumber(k[2])
            ),
            None => format!("{:e},{:e},{:e}", k[0], k[1], k[2]),
        }
    }
}

/// Rows of a Bloch table: (point, branch, root, overdamped, role).
fn bloch_rows(sweep: &Sweep, all_roots: bool) -> Vec<(usize, Branch, Root, bool, &'static str)> {
    let mut rows = Vec::new();
    for (i, p) in sweep.points.iter().enumerate() {
        for m in &p.point.modes {
            rows.push((i, m.branch, m.root, m.overdamped, "root"));
            if all_roots {
                let role = if m.overdamped { "fast" } else { "conjugate" };
                rows.push((i, m.branch, m.partner, m.overdamped, role));
            }
        }
    }
    rows
}

fn bloch_csv_physical(sweep: &Sweep, all_roots: bool, s: &Scales) -> String {
    let u = Units { scales: Some(*s) };
    let mut out = format!(
        "{},k_per_m,khat,path_k_per_m,branch,{},backward_error,overdamped\n",
        u.k_header(""),
        u.freq_header("")
    );
    for (i, b, r, od, _) in bloch_rows(sweep, all_roots) {
        let p = &sweep.points[i];
        let kn = lattice_norm(p.point.k);
        out.push_str(&format!(
            "{},{:.12e},{:e},{:.12e},{},{},{:e},{}\n",
            u.k(p.point.k),
            s.wavenumber(kn),
            khat_from_rk(kn),
            s.wavenumber(grainwave::model::units::rk_from_khat(p.khat)),
            b.name(),
            u.freq(r.omega),
            r.backward_error,
            od
        ));
    }
    out
}

fn bloch_json_physical(
    sweep: &Sweep,
    all_roots: bool,
    solver: &BlochSolver,
    s: &Scales,
) -> Result<String> {
    let u = Units { scales: Some(*s) };
    let points: Vec<Value> = sweep
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let modes: Vec<Value> = bloch_rows(sweep, all_roots)
                .into_iter()
                .filter(|r| r.0 == i)
                .map(|(_, b, r, od, role)| {
                    let mut v = u.freq_json(r.omega);
                    v["branch"] = json!(b.name());
                    v["backward_error"] = json!(r.backward_error);
                    v["overdamped"] = json!(od);
                    v["role"] = json!(role);
                    v
                })
                .collect();
            let k = p.point.k;
            json!({
                "k_per_m": [s.wavenumber(k[0]), s.wavenumber(k[1]), s.wavenumber(k[2])],
                "Rk": k,
                "khat": khat_from_rk(lattice_norm(k)),
                "solver": p.point.path,
                "verified": p.point.verified,
                "modes": modes,
            })
        })
        .collect();
    let doc = json!({
        "units": {"k_per_m": "wave vector k [1/m]", "Rk": "R k (non-dimensional)", "f_Hz": "Re w / (2 pi) [Hz]", "omega_rad_per_s": "Re w [rad/s]", "decay_rate_per_s": "Im w [1/s] (time factor exp(j w t): > 0 is decay)", "what": "non-dimensional w sqrt(m/kn)"},
        "scales": s,
        "model": {"lattice": solver.model.lattice.kind().to_string(), "zeta": solver.model.law.zeta(), "rk": solver.model.law.rk(), "rd": solver.model.law.rd(), "q": solver.model.q},
        "points": points,
    });
    Ok(serde_json::to_string_pretty(&doc)? + "\n")
}

/// Rescales a figure in place: x by `sx`, y of panel i by `sy[i]`, and relabels.
fn rescale(fig: &mut Figure, sx: f64, sy: &[f64], xlabel: &str, ylabels: &[&str]) {
    for (i, ax) in fig.panels.iter_mut().enumerate() {
        for s in ax.series.iter_mut() {
            s.x.iter_mut().for_each(|v| *v *= sx);
            s.y.iter_mut().for_each(|v| *v *= sy[i]);
        }
        ax.xlabel = xlabel.to_string();
        ax.ylabel = ylabels[i].to_string();
    }
}

fn bloch_figure(
    sweep: &Sweep,
    solver: &BlochSolver,
    ticks: &[(usize, String)],
    s: Option<&Scales>,
) -> Figure {
    let mut fig = bloch_plot::figure(sweep, solver, ticks);
    let law = solver.model.law;
    fig.title = format!(
        "{}: zeta = {}, rK = {}, rD = {}, Q = {}",
        solver.model.lattice.kind().to_string().to_uppercase(),
        short(law.zeta()),
        short(law.rk()),
        short(law.rd()),
        short(solver.model.q)
    );
    if let Some(s) = s {
        // khat -> k [1/m]: k = pi khat / (2 R); what -> f [Hz], Im w [1/s]
        let sx = PI / (2.0 * s.length);
        let xlabel = if ticks.is_empty() {
            "k [1/m]".to_string()
        } else {
            let names: Vec<&str> = ticks.iter().map(|t| t.1.as_str()).collect();
            format!("path {} (distance in k, 1/m)", names.join("-"))
        };
        rescale(
            &mut fig,
            sx,
            &[s.omega(1.0) / (2.0 * PI), s.omega(1.0)],
            &xlabel,
            &["f = Re w / 2 pi [Hz]", "decay rate Im w [1/s]"],
        );
    }
    fig
}

fn modes_figure(
    sol: &ModeSolution,
    val: Option<&Validation>,
    title: &str,
    s: Option<&Scales>,
) -> Figure {
    let (sx, sy) = match s {
        Some(s) => (s.omega(1.0) / (2.0 * PI), s.omega(1.0)),
        None => (1.0, 1.0),
    };
    let cloud = |label: &str, ws: &[C64], color: &str, style: Style| Series {
        label: label.into(),
        x: ws.iter().map(|w| w.re * sx).collect(),
        y: ws.iter().map(|w| w.im * sy).collect(),
        style,
        color: Some(color.into()),
        alpha: None,
        label_at_end: false,
    };
    let finite: Vec<C64> = sol.modes.iter().map(|m| m.omega).collect();
    let mut series = vec![cloud("finite block", &finite, "#1f77b4", Style::Markers)];
    if let Some(v) = val {
        let matched: Vec<C64> = v
            .modes
            .iter()
            .map(|m| C64::new(m.bloch_omega[0], m.bloch_omega[1]))
            .collect();
        // open rings around the finite markers: both stay visible where they agree
        series.push(cloud(
            "matched Bloch roots",
            &matched,
            "#ff7f0e",
            Style::Rings,
        ));
        if !v.missing.is_empty() {
            let miss: Vec<C64> = v
                .missing
                .iter()
                .map(|m| C64::new(m.omega[0], m.omega[1]))
                .collect();
            series.push(cloud(
                "missing Bloch roots",
                &miss,
                "#d62728",
                Style::Markers,
            ));
        }
    }
    let (xl, yl) = match s {
        Some(_) => ("f = Re w / 2 pi [Hz]", "decay rate Im w [1/s]"),
        None => ("Re what = Re w sqrt(m/kn)", "Im what = Im w sqrt(m/kn)"),
    };
    // pad the limits: markers on the frame are hard to see
    let lim = |vals: Vec<f64>| -> Option<(f64, f64)> {
        let (lo, hi) = vals
            .into_iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            return None;
        }
        let pad = if hi > lo {
            0.08 * (hi - lo)
        } else {
            0.05 * lo.abs().max(1e-300)
        };
        Some((lo - pad, hi + pad))
    };
    let xlim = lim(series.iter().flat_map(|s| s.x.clone()).collect());
    let ylim = lim(series.iter().flat_map(|s| s.y.clone()).collect());
    let ax = Axes {
        title: "finite-block modes (complex frequencies)".into(),
        xlabel: xl.into(),
        ylabel: yl.into(),
        series,
        xlim,
        ylim,
        ..Default::default()
    };
    Figure::new(title, 1, 1, vec![ax])
}

/// Contacts that do not wrap around a periodic face (drawn as lines in VTK).
fn drawable_contacts(block: &Block) -> Vec<vtk::Contact> {
    let x = block.positions();
    block
        .contacts()
        .iter()
        .filter(|c| (0..3).all(|i| (x[c.q][i] - x[c.p][i] - 2.0 * c.n[i]).abs() < 1e-6))
        .map(|c| vtk::Contact {
            a: c.p,
            b: c.q,
            normal: c.n,
        })
        .collect()
}

/// Writes the VTK files into a staging folder, then swaps it in as `vtk/`.
fn write_vtk_dir(
    out_dir: &Path,
    groups: &[(String, Vec<ModeShape>)],
    frames: usize,
    opts: &VtkOptions,
) -> Result<(Vec<String>, u64)> {
    let pid = std::process::id();
    let staging = out_dir.join(format!(".vtk.staging{pid}"));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).with_context(|| format!("creating {}", staging.display()))?;
    let result = (|| -> Result<(Vec<String>, u64)> {
        let mut names = Vec::new();
        let mut bytes = 0;
        for (sub, shapes) in groups {
            let dir = if sub.is_empty() {
                staging.clone()
            } else {
                staging.join(sub)
            };
            std::fs::create_dir_all(&dir)?;
            let rel = |p: &Path| {
                let f = p.file_name().unwrap_or_default().to_string_lossy();
                if sub.is_empty() {
                    format!("vtk/{f}")
                } else {
                    format!("vtk/{sub}/{f}")
                }
            };
            let w = vtk::write_modes(&dir, shapes, opts)?;
            bytes += w.bytes;
            names.push(rel(&w.collection));
            names.extend(w.pieces.iter().map(|p| rel(p)));
            if frames > 0 {
                for s in shapes {
                    let w = vtk::write_phase_series(&dir, s, frames, true, opts)?;
                    bytes += w.bytes;
                    names.push(rel(&w.collection));
                    names.extend(w.pieces.iter().map(|p| rel(p)));
                }
            }
        }
        Ok((names, bytes))
    })();
    match result {
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            Err(e)
        }
        Ok(r) => {
            let target = out_dir.join("vtk");
            let old = out_dir.join(format!(".vtk.old{pid}"));
            if target.exists() {
                std::fs::rename(&target, &old)
                    .with_context(|| format!("moving the old {} aside", target.display()))?;
            }
            if let Err(e) = std::fs::rename(&staging, &target) {
                let _ = std::fs::rename(&old, &target);
                let _ = std::fs::remove_dir_all(&staging);
                return Err(e).with_context(|| format!("replacing {}", target.display()));
            }
            let _ = std::fs::remove_dir_all(&old);
            Ok(r)
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    let t_all = Instant::now();
    let scene = Scene::from_file(&a.scene).map_err(|e| anyhow!("{e}"))?;
    let progress = Progress {
        on: !a.quiet && std::io::stderr().is_terminal(),
    };
    let plan = plan(&scene)?;
    let out_dir = a.output.join(&scene.name);
    if a.check {
        let doc = json!({
            "scene": scene.name,
            "output": out_dir.display().to_string(),
            "physical": scene.is_physical(),
            "studies": studies(&scene),
            "block_cells": plan.cells,
            "reduced": plan.reduced,
            "skipped": plan.skipped,
            "notes": plan.notes,
            "memory_estimate_bytes": plan.memory.map(|m| m.bytes),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    let scales = scene.physical.map(|p| p.scales);
    let units = Units { scales };
    let solver = BlochSolver::new(scene.model.clone())?;
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut summary = json!({});
    let mut timings = serde_json::Map::new();
    let mut worst_be: f64 = 0.0;

    // ---- Bloch sweep
    if scene.bloch.is_some() {
        let t = Instant::now();
        let (req, all_roots) = bloch_request(&scene, &solver)?;
        let pb = progress.spinner(format!("Bloch sweep: {} wave vectors", req.ks.len()));
        let sweep = solver.sweep(&req.ks, req.direction)?;
        done(pb);
        let secs = t.elapsed().as_secs_f64();
        timings.insert("bloch_s".into(), json!(secs));
        let be = sweep
            .points
            .iter()
            .map(|p| p.point.max_backward_error())
            .fold(0.0, f64::max);
        worst_be = worst_be.max(be);
        let unverified = sweep.points.iter().filter(|p| !p.point.verified).count();
        let (csv, js) = match &scales {
            Some(s) => (
                bloch_csv_physical(&sweep, all_roots, s),
                bloch_json_physical(&sweep, all_roots, &solver, s)?,
            ),
            None => (
                crate::cli::bloch::to_csv(&sweep, all_roots),
                crate::cli::bloch::to_json(&sweep, all_roots, &solver)?,
            ),
        };
        files.push(("bloch.csv".into(), csv.into_bytes()));
        files.push(("bloch.json".into(), js.into_bytes()));
        if scene.plots.as_ref().is_some_and(|p| p.bloch) {
            let fig = bloch_figure(&sweep, &solver, &req.ticks, scales.as_ref());
            files.push(("bloch.svg".into(), fig.to_svg().into_bytes()));
        }
        // key points: lowest and highest Re at the path ends
        summary["bloch"] = json!({
            "wave_vectors": sweep.points.len(),
            "path": req.ticks.iter().map(|t| t.1.clone()).collect::<Vec<_>>(),
            "worst_backward_error": be,
            "unverified_points": unverified,
            "seconds": secs,
        });
    }

    // ---- finite modes
    let mut vtk_groups: Vec<(String, Vec<ModeShape>)> = Vec::new();
    let mut validation: Option<(Validation, Vec<ProjectedMode>)> = None;
    if let (Some(ms), Some(bs)) = (&scene.modes, &scene.block) {
        let cells = plan.cells.expect("planned cells");
        let t = Instant::now();
        let block = Block::new(&scene.model.lattice, cells, bs.boundary)
            .map_err(|e| anyhow!("[block]: {e}"))?;
        let mat = Matrices::assemble(&block, &scene.model);
        let assembly = t.elapsed().as_secs_f64();
        if ms.window.is_none() && ms.nev > 2 * mat.n {
            bail!(
                "[modes] nev = {} is more than the {} roots of the {}-DOF block",
                ms.nev,
                2 * mat.n,
                mat.n
            );
        }
        if ms.dense && mat.n > 6000 {
            bail!(
                "[modes] dense = true: the block has {} DOF; the dense path is for up to ~2000",
                mat.n
            );
        }
        let periodic = bs.boundary.contains(&Boundary::Periodic);
        let mut opts = ModeOptions {
            target: ms.target,
            nev: ms.nev,
            window: ms.window,
            tol: ms.tol,
            dense: ms.dense,
            proportional: scene.model.law.proportional_factor(),
            max_cluster: max_cluster(periodic),
            ..Default::default()
        };
        grainwave::finite::cluster_hint::predict(&scene.model, &block, &mut opts);
        let pb = progress.spinner(format!("{} DOF: factorising", mat.n));
        let sol = solve_modes(&mat, &opts, |s| {
            if let Some(pb) = &pb {
                pb.set_message(format!("{} DOF: {s}", mat.n));
            }
        })
        .map_err(|e| anyhow!("[modes]: {e}"))?;
        done(pb);
        let total = t.elapsed().as_secs_f64();
        timings.insert("assembly_s".into(), json!(assembly));
        timings.insert("factorization_s".into(), json!(sol.timings.factorization));
        timings.insert(
            "iteration_s".into(),
            json!(sol.timings.iteration + sol.timings.postprocess),
        );
        let be = sol
            .modes
            .iter()
            .map(|m| m.backward_error)
            .fold(0.0, f64::max);
        worst_be = worst_be.max(be);

        // validation (issue 4): modes rotated into Bloch waves, matched and counted
        if let Some(v) = &scene.validate {
            let t = Instant::now();
            let pb = progress.spinner(format!(
                "validating {} modes against the Bloch roots at the allowed k",
                sol.modes.len()
            ));
            let searched = match ms.window {
                Some((lo, hi)) => Searched::Window(lo, hi),
                None => Searched::Target(ms.target),
            };
            let val = validate_periodic(&scene.model, &block, &mat, &sol, searched)
                .map_err(|e| anyhow!("[validate]: {e}"))?;
            let projected =
                project(&scene.model, &block, &sol).map_err(|e| anyhow!("[validate]: {e}"))?;
            done(pb);
            let nk = block.allowed_wave_vectors()?.len();
            let secs = t.elapsed().as_secs_f64();
            timings.insert("validate_s".into(), json!(secs));
            let mut csv = format!(
                "index,source_mode,{},{},weight,branch,{},relative_error,backward_error\n",
                units.freq_header(""),
                units.k_header(""),
                units.freq_header("bloch_"),
            );
            for (i, m) in val.modes.iter().enumerate() {
                csv.push_str(&format!(
                    "{},{},{},{},{:.12},{},{},{:.3e},{:.3e}\n",
                    i,
                    projected.get(i).map_or(i, |p| p.source),
                    units.freq(C64::new(m.omega[0], m.omega[1])),
                    units.k(m.k),
                    m.weight,
                    m.branch.map_or("", Branch::name),
                    units.freq(C64::new(m.bloch_omega[0], m.bloch_omega[1])),
                    m.rel_error,
                    m.backward_error
                ));
            }
            files.push(("validate.csv".into(), csv.into_bytes()));
            let be_rot = val
                .modes
                .iter()
                .map(|m| m.backward_error)
                .fold(0.0, f64::max);
            worst_be = worst_be.max(be_rot);
            let missing: Vec<Value> = val
                .missing
                .iter()
                .take(20)
                .map(|r| {
                    let mut x = units.freq_json(C64::new(r.omega[0], r.omega[1]));
                    x["Rk"] = json!(r.k);
                    x["branch"] = json!(r.branch.name());
                    x
                })
                .collect();
            summary["validate"] = json!({
                "method": "grainwave::analysis::validate::validate_periodic: each degenerate cluster rotated into pure Bloch waves, each mode matched to the Bloch root at its dominant allowed k (relative error |w - w_Bloch| / |w_Bloch|), and every Bloch root inside the searched set required (multiplicities included)",
                "allowed_wave_vectors": nk,
                "worst_mismatch": val.max_rel_error,
                "lowest_weight": val.min_weight,
                "required_roots": val.required,
                "missing_roots": val.missing.len(),
                "missing": missing,
                "tol": v.tol,
                "pass": val.passes(v.tol),
                "failures": val.failures(v.tol),
                "worst_backward_error_rotated": be_rot,
                "seconds": secs,
            });
            validation = Some((val, projected));
        }

        // modes tables
        let mut csv = format!("index,{},backward_error,cluster\n", units.freq_header(""));
        for (i, m) in sol.modes.iter().enumerate() {
            csv.push_str(&format!(
                "{},{},{:.3e},{}\n",
                i,
                units.freq(m.omega),
                m.backward_error,
                m.cluster
            ));
        }
        files.push(("modes.csv".into(), csv.into_bytes()));
        let modes_json: Vec<Value> = sol
            .modes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let mut v = units.freq_json(m.omega);
                v["index"] = json!(i);
                v["backward_error"] = json!(m.backward_error);
                v["cluster"] = json!(m.cluster);
                v
            })
            .collect();
        let block_json = json!({
            "lattice": scene.model.lattice.kind().to_string(),
            "cells": cells,
            "cells_requested": bs.cells,
            "boundary": bs.boundary,
            "spheres": block.len(),
            "contacts": block.contacts().len(),
            "dof": mat.n,
            "nnz": mat.nnz(),
            "memory_estimate_bytes": plan.memory.map(|m| m.bytes),
        });
        let target_json = units.freq_json(C64::new(ms.target, 0.0));
        let doc = json!({
            "units": if scales.is_some() {
                json!({"f_Hz": "Re w / (2 pi) [Hz]", "omega_rad_per_s": "Re w [rad/s]", "decay_rate_per_s": "Im w [1/s] (> 0 is decay)", "what": "non-dimensional w sqrt(m/kn)"})
            } else {
                json!({"what": "non-dimensional w sqrt(m/kn), [Re, Im]; Im > 0 is decay"})
            },
            "block": block_json,
            "target": target_json,
            "path": sol.path,
            "shift": [sol.shift.re, sol.shift.im],
            "messages": sol.messages,
            "modes": modes_json,
        });
        files.push((
            "modes.json".into(),
            (serde_json::to_string_pretty(&doc)? + "\n").into_bytes(),
        ));
        if scene.plots.as_ref().is_some_and(|p| p.modes) {
            let title = format!(
                "{} block {}x{}x{}, {}",
                scene.model.lattice.kind().to_string().to_uppercase(),
                cells[0],
                cells[1],
                cells[2],
                if bs.fully_periodic() {
                    "periodic".to_string()
                } else {
                    bs.boundary.map(|b| b.to_string()).join(",")
                }
            );
            let fig = modes_figure(
                &sol,
                validation.as_ref().map(|v| &v.0),
                &title,
                scales.as_ref(),
            );
            files.push(("modes.svg".into(), fig.to_svg().into_bytes()));
        }
        summary["modes"] = json!({
            "block": block_json,
            "solver": sol.path.to_string(),
            "modes": sol.modes.len(),
            "worst_backward_error": be,
            "messages": sol.messages,
            "seconds": total,
        });

        // VTK shapes (computed now, written with the rest)
        if let Some(sel) = scene.vtk.as_ref().and_then(|v| v.modes.as_ref()) {
            let idx: Vec<usize> = match sel {
                VtkSelection::First(n) => (0..(*n).min(sol.modes.len())).collect(),
                VtkSelection::Indices(ix) => {
                    if let Some(bad) = ix.iter().find(|&&i| i >= sol.modes.len()) {
                        bail!(
                            "[vtk] modes: index {bad} is beyond the {} modes found (0..{})",
                            sol.modes.len(),
                            sol.modes.len().saturating_sub(1)
                        );
                    }
                    ix.clone()
                }
            };
            let contacts = drawable_contacts(&block);
            let mut shapes = Vec::new();
            for &i in &idx {
                let m = &sol.modes[i];
                // with [validate]: the rotated (pure Bloch-wave) mode i of validate.csv
                let rotated = validation
                    .as_ref()
                    .and_then(|(v, p)| Some((v.modes.get(i)?, p.get(i)?)));
                let (info, vector) = match rotated {
                    Some((c, p)) => (
                        ModeInfo {
                            omega: p.omega,
                            backward_error: c.backward_error,
                            k: Some(p.k),
                            weight: Some(p.weight),
                            branch: c.branch.map(|b| b.name().to_string()),
                            index: i,
                        },
                        &p.vector,
                    ),
                    None => (
                        ModeInfo {
                            omega: m.omega,
                            backward_error: m.backward_error,
                            k: None,
                            weight: None,
                            branch: None,
                            index: i,
                        },
                        &m.vector,
                    ),
                };
                let mut s = ModeShape::from_generalised(
                    block.positions().to_vec(),
                    block.radii(),
                    vector,
                    info,
                )?;
                s.contacts = Some(contacts.clone());
                shapes.push(s);
            }
            summary["vtk_shapes"] = json!(idx);
            vtk_groups.push((String::new(), shapes));
        }
    }

    // ---- Bloch mode shapes at named points (VTK)
    if let Some(v) = &scene.vtk {
        for name in &v.bloch_points {
            let sp = scene.model.lattice.symmetry_point(name)?;
            let p = solver.solve(sp.rk, None)?;
            let mut shapes = Vec::new();
            for (i, m) in p.modes.iter().enumerate() {
                let info = ModeInfo {
                    omega: m.root.omega,
                    backward_error: m.root.backward_error,
                    k: Some(p.k),
                    weight: Some(1.0),
                    branch: Some(m.branch.name().to_string()),
                    index: i,
                };
                shapes.push(vtk::bloch_mode_shape(
                    &scene.model.lattice,
                    p.k,
                    m.root.vector,
                    v.bloch_cells,
                    info,
                )?);
            }
            vtk_groups.push((format!("bloch_{}", sp.name), shapes));
        }
    }

    // ---- write: VTK (staged), tables, then summary and report
    let t_write = Instant::now();
    let previous = previous_files(&out_dir);
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut names: Vec<String> = files.iter().map(|f| f.0.clone()).collect();
    if let (Some(v), false) = (&scene.vtk, vtk_groups.is_empty()) {
        let opts = VtkOptions {
            encoding: v.encoding,
            contacts: v.contacts,
        };
        let count: usize = vtk_groups.iter().map(|g| g.1.len()).sum();
        let pb = progress.spinner(format!("writing VTK for {count} modes"));
        let (vtk_names, bytes) = write_vtk_dir(&out_dir, &vtk_groups, v.phase_frames, &opts)?;
        done(pb);
        let bloch_dirs: Vec<String> = vtk_groups
            .iter()
            .filter(|g| !g.0.is_empty())
            .map(|g| format!("vtk/{}/modes.pvd", g.0))
            .collect();
        summary["vtk"] = json!({
            "modes": summary["vtk_shapes"].clone(),
            "bloch_collections": bloch_dirs,
            "files": vtk_names.len(),
            "bytes": bytes,
            "collection": if v.modes.is_some() { json!("vtk/modes.pvd") } else { Value::Null },
            "units": "lengths in particle radii R, omega non-dimensional what (see docs/paraview.md)",
        });
        names.extend(vtk_names);
    }
    if let Some(o) = summary.as_object_mut() {
        o.remove("vtk_shapes");
    }
    for (name, bytes) in &files {
        write_atomic(&out_dir.join(name), bytes)?;
    }
    timings.insert("write_s".into(), json!(t_write.elapsed().as_secs_f64()));
    timings.insert("total_s".into(), json!(t_all.elapsed().as_secs_f64()));
    names.push("summary.json".into());
    names.push("report.txt".into());

    let worst_mismatch = summary["validate"]["worst_mismatch"].as_f64();
    summary["scene"] = json!({
        "name": scene.name,
        "file": a.scene.display().to_string(),
        "description": scene.description,
    });
    summary["output"] = json!(out_dir.display().to_string());
    summary["units"] = json!(if scales.is_some() {
        "physical: f_Hz, omega_rad_per_s, decay_rate_per_s (Im w), k_per_m"
    } else {
        "non-dimensional: what = w sqrt(m/kn) (Re_what, Im_what), R k, khat = 2Rk/pi"
    });
    summary["model"] = model_json(&scene);
    summary["studies"] = json!(studies(&scene));
    summary["skipped"] = json!(plan.skipped);
    summary["reduced"] = plan.reduced.clone().unwrap_or(Value::Null);
    summary["notes"] = json!(plan.notes);
    summary["key_figures"] = json!({
        "worst_backward_error": worst_be,
        "worst_bloch_mismatch": worst_mismatch,
        "total_seconds": t_all.elapsed().as_secs_f64(),
    });
    summary["timings"] = Value::Object(timings);
    summary["files"] = json!(names);
    let report = report_text(&scene, &summary, &out_dir);
    write_atomic(
        &out_dir.join("summary.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    write_atomic(&out_dir.join("report.txt"), report.as_bytes())?;
    // files an earlier run of this scene wrote (listed in its summary) that this run did not
    for f in previous.iter().filter(|f| !names.contains(f)) {
        let _ = std::fs::remove_file(out_dir.join(f));
    }
    if !names.iter().any(|n| n.starts_with("vtk/")) {
        let _ = std::fs::remove_dir(out_dir.join("vtk")); // only if now empty
    }
    if !a.quiet {
        print!("{report}");
    }
    Ok(())
}

/// The files listed in an earlier `summary.json` of this output folder (plain relative paths
/// only), so that a rerun can remove those it no longer writes.
fn previous_files(out_dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(out_dir.join("summary.json")) else {
        return Vec::new();
    };
    let Ok(v) = serde_json::from_str::<Value>(&text) else {
        return Vec::new();
    };
    v["files"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|f| f.as_str())
        .filter(|f| {
            let p = Path::new(f);
            p.is_relative()
                && p.components()
                    .all(|c| matches!(c, std::path::Component::Normal(_)))
        })
        .map(String::from)
        .collect()
}

fn model_json(scene: &Scene) -> Value {
    let m = &scene.model;
    let mut v = json!({
        "lattice": m.lattice.kind().to_string(),
        "coordination": m.lattice.coordination(),
        "q": m.q,
        "zeta": m.law.zeta(),
        "rk": m.law.rk(),
        "rd": m.law.rd(),
        "stiffness_source": scene.stiffness_source,
    });
    if let Some(p) = &scene.physical {
        v["physical"] = json!({
            "radius_m": p.radius,
            "mass_kg": p.mass,
            "density_kg_per_m3": p.density,
            "kn_N_per_m": p.kn,
            "kt_N_per_m": p.kt,
            "dn_N_s_per_m": p.dn,
            "dt_N_s_per_m": p.dt,
            "time_scale_s": p.scales.time(),
            "omega_scale_rad_per_s": p.scales.omega(1.0),
        });
        if let Some(h) = &p.hertz_mindlin {
            v["hertz_mindlin"] = json!({
                "young_Pa": h.young,
                "poisson": h.poisson,
                "pressure_Pa": h.pressure,
                "contact_force_N": h.force,
                "e_star_Pa": h.e_star,
                "g_star_Pa": h.g_star,
                "contact_radius_m": h.contact_radius,
                "kn_N_per_m": h.kn,
                "kt_N_per_m": h.kt,
                "formulas": "E* = E/(2(1-nu^2)), G* = E/(4(1+nu)(2-nu)), a = (3 F R/(8 E*))^(1/3), kn = 2 E* a, kt = 8 G* a; F = 6 p V/(2 R Z) (Johnson 1985; Mindlin 1949)",
            });
        }
    }
    v
}

fn fmt_opt(v: &Value, digits: usize) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.digits$e}"),
        None => "n/a".into(),
    }
}

fn report_text(scene: &Scene, s: &Value, out_dir: &Path) -> String {
    let mut r = String::new();
    r.push_str(&format!(
        "grainwave run: scene `{}` -> {}/\n",
        scene.name,
        out_dir.display()
    ));
    if let Some(d) = &scene.description {
        r.push_str(&format!("  {d}\n"));
    }
    let m = &s["model"];
    r.push_str(&format!(
        "model: {} (Z = {}), zeta = {}, rK = {}, rD = {}, Q = {}; units: {}\n",
        m["lattice"].as_str().unwrap_or(""),
        m["coordination"],
        fmt_g(m["zeta"].as_f64()),
        fmt_g(m["rk"].as_f64()),
        fmt_g(m["rd"].as_f64()),
        fmt_g(m["q"].as_f64()),
        if scene.is_physical() {
            "physical"
        } else {
            "non-dimensional"
        }
    ));
    if let Some(p) = &scene.physical {
        r.push_str(&format!(
            "  R = {:.4e} m, m = {:.4e} kg, kn = {:.4e} N/m, kt = {:.4e} N/m, sqrt(kn/m) = {:.4e} rad/s\n",
            p.radius,
            p.mass,
            p.kn,
            p.kt,
            p.scales.omega(1.0)
        ));
        if let Some(h) = &p.hertz_mindlin {
            r.push_str(&format!(
                "  Hertz-Mindlin: F = {:.4e} N{}, contact radius a = {:.4e} m\n",
                h.force,
                h.pressure
                    .map(|p| format!(" (from p = {p:e} Pa)"))
                    .unwrap_or_default(),
                h.contact_radius
            ));
        }
    }
    if !s["bloch"].is_null() {
        let b = &s["bloch"];
        r.push_str(&format!(
            "bloch: {} wave vectors, worst backward error {}, {:.3} s\n",
            b["wave_vectors"],
            fmt_opt(&b["worst_backward_error"], 2),
            b["seconds"].as_f64().unwrap_or(0.0)
        ));
    }
    if !s["modes"].is_null() {
        let mo = &s["modes"];
        let bl = &mo["block"];
        r.push_str(&format!(
            "modes: block {} cells ({} spheres, {} DOF), {} modes, worst backward error {}, {:.3} s\n  solver: {}\n",
            bl["cells"],
            bl["spheres"],
            bl["dof"],
            mo["modes"],
            fmt_opt(&mo["worst_backward_error"], 2),
            mo["seconds"].as_f64().unwrap_or(0.0),
            mo["solver"].as_str().unwrap_or("")
        ));
        // the solver's notes (shifted targets, deflated zero modes, cluster warnings): a
        // warning that a cluster may be incomplete must reach the reader
        for m in mo["messages"].as_array().into_iter().flatten() {
            if let Some(m) = m.as_str() {
                r.push_str(&format!("  note: {m}\n"));
            }
        }
    }
    if !s["validate"].is_null() {
        let v = &s["validate"];
        r.push_str(&format!(
            "validate: worst Bloch mismatch {} over {} allowed k, {} Bloch roots required, {} missing, lowest weight {} (tol {}): {}\n",
            fmt_opt(&v["worst_mismatch"], 2),
            v["allowed_wave_vectors"],
            v["required_roots"],
            v["missing_roots"],
            v["lowest_weight"].as_f64().map_or("n/a".into(), |w| format!("{w:.12}")),
            fmt_opt(&v["tol"], 0),
            if v["pass"].as_bool() == Some(true) {
                "pass"
            } else {
                "FAIL"
            }
        ));
        for f in v["failures"].as_array().into_iter().flatten() {
            if let Some(f) = f.as_str() {
                r.push_str(&format!(
                    "  failed: {f}
"
                ));
            }
        }
    }
    if !s["reduced"].is_null() {
        r.push_str(&format!(
            "reduced: {}\n",
            s["reduced"]["why"].as_str().unwrap_or("")
        ));
    }
    for k in s["skipped"].as_array().into_iter().flatten() {
        r.push_str(&format!(
            "skipped: {} ({})\n",
            k["what"].as_str().unwrap_or(""),
            k["why"].as_str().unwrap_or("")
        ));
    }
    for n in s["notes"].as_array().into_iter().flatten() {
        r.push_str(&format!("note: {}\n", n.as_str().unwrap_or("")));
    }
    let kf = &s["key_figures"];
    r.push_str(&format!(
        "key figures: worst backward error {}, worst Bloch mismatch {}, total {:.2} s\n",
        fmt_opt(&kf["worst_backward_error"], 2),
        fmt_opt(&kf["worst_bloch_mismatch"], 2),
        kf["total_seconds"].as_f64().unwrap_or(0.0)
    ));
    let t = &s["timings"];
    if let Some(o) = t.as_object() {
        let parts: Vec<String> = o
            .iter()
            .map(|(k, v)| {
                format!(
                    "{} {:.3}",
                    k.trim_end_matches("_s"),
                    v.as_f64().unwrap_or(0.0)
                )
            })
            .collect();
        r.push_str(&format!("timings [s]: {}\n", parts.join(", ")));
    }
    r.push_str("files:\n");
    let files: Vec<&str> = s["files"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|v| v.as_str())
        .collect();
    let vtk_count = files.iter().filter(|f| f.starts_with("vtk/")).count();
    for f in &files {
        if f.starts_with("vtk/") {
            continue;
        }
        r.push_str(&format!("  {f}{}\n", describe(f)));
    }
    if vtk_count > 0 {
        let cols: Vec<&&str> = files.iter().filter(|f| f.ends_with("/modes.pvd")).collect();
        for c in &cols {
            r.push_str(&format!(
                "  {c}  (mode shapes for ParaView, see docs/paraview.md)\n"
            ));
        }
        r.push_str(&format!(
            "  ({vtk_count} VTK files in vtk/ in all, listed in summary.json)\n"
        ));
    }
    r
}

fn fmt_g(v: Option<f64>) -> String {
    v.map(short).unwrap_or_else(|| "n/a".into())
}

/// A number in at most 4 significant digits, without trailing zeros.
fn short(x: f64) -> String {
    let s = format!("{x:.4}");
    let t = s.trim_end_matches('0').trim_end_matches('.');
    if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
        format!("{x:.3e}")
    } else {
        t.to_string()
    }
}

fn describe(f: &str) -> &'static str {
    match f {
        "bloch.csv" => "  (Bloch branches at each wave vector)",
        "bloch.json" => "  (the same, with solver details)",
        "bloch.svg" => "  (dispersion and damping plot)",
        "modes.csv" => "  (finite-block modes near the target)",
        "modes.json" => "  (the same, with block and solver details)",
        "modes.svg" => "  (finite modes in the complex plane)",
        "validate.csv" => "  (each mode as a Bloch wave: k, weight, branch, Bloch root, error)",
        "summary.json" => "  (everything above, machine-readable)",
        "report.txt" => "  (this report)",
        _ => "",
    }
}

fn studies(scene: &Scene) -> Vec<&'static str> {
    let mut s = Vec::new();
    if scene.bloch.is_some() {
        s.push("bloch");
    }
    if scene.modes.is_some() {
        s.push("modes");
    }
    if scene.validate.is_some() {
        s.push("validate");
    }
    if scene.vtk.is_some() {
        s.push("vtk");
    }
    if scene.plots.is_some() {
        s.push("plots");
    }
    s
}
