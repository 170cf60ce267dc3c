//! `grainwave bloch`: the unit-cell solver on the command line.

use crate::cli::common::{emit, parse_range, parse_vec3, Format, ModelArgs};
use anyhow::{bail, Context, Result};
use grainwave::bloch::sweep::{linspace, logspace, straight_line};
use grainwave::bloch::{BlochSolver, Branch, PathChoice, SolvePath, Sweep};
use grainwave::model::units::khat_from_rk;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `grainwave bloch`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Wave vectors: give one of\n  --k KX,KY,KZ                 one wave vector R k (units of 1/R)\n  --dir X,Y,Z --khat A         one point at khat = 2Rk/pi along a direction\n  --dir X,Y,Z --khat A:B:N     a sweep of N points (add --log for log spacing; a negative\n                               khat runs along -dir: -1:1:201 crosses Gamma)\n  --path G-X-W-L-G-K           a path through named symmetry points (--points per segment)\n--dir defaults to 0,0,1 (the [001] direction of the paper's figures).\n\nExamples:\n  grainwave bloch --lattice fcc --zeta 0.05 --rk 1 --rd 1 --k 0,0,0.3\n  grainwave bloch --lattice bcc --zeta 0.05 --rk 1 --rd 0.5 --khat 0.01:1:200 --log --plot output/bcc.svg\n  grainwave bloch --lattice fcc --path G-X-W-L-G-K --format json --out output/fcc_path.json\n  grainwave bloch --lattice sc --k 1.5707963267948966,1.5707963267948966,0 --all-roots"
)]
pub struct Args {
    #[command(flatten)]
    pub model: ModelArgs,
    /// One wave vector R k = KX,KY,KZ (units of 1/R).
    #[arg(long, value_name = "KX,KY,KZ", allow_hyphen_values = true, conflicts_with_all = ["khat", "path"])]
    pub k: Option<String>,
    /// Propagation direction for --khat (need not be unit length).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub dir: Option<String>,
    /// khat = 2Rk/pi (eq. 4-12): one value A, or a sweep START:STOP:COUNT.
    #[arg(
        long,
        value_name = "A|START:STOP:COUNT",
        conflicts_with = "path",
        allow_hyphen_values = true
    )]
    pub khat: Option<String>,
    /// Logarithmic spacing for a --khat sweep (START > 0).
    #[arg(long, requires = "khat")]
    pub log: bool,
    /// Path through named symmetry points, e.g. G-X-W-L-G-K (FCC), G-H-N-G-P-H (BCC), G-X-M-G-R (SC).
    #[arg(long, value_name = "P1-P2-...")]
    pub path: Option<String>,
    /// Points per path segment.
    #[arg(
        long,
        default_value_t = 50,
        requires = "path",
        allow_negative_numbers = true
    )]
    pub points: usize,
    /// List all 12 roots of the QEP instead of the six branches.
    #[arg(long)]
    pub all_roots: bool,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Write the table here instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Draw Re what (linear) above Im what (log-log) against khat, as SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Write the modes at the (single) wave vector as VTK files for ParaView into DIR:
    /// mode_NNNN.vtp per mode over a small block of cells, with the Bloch phase, plus modes.pvd.
    #[arg(long, value_name = "DIR")]
    pub vtk: Option<PathBuf>,
    /// Cubic cells of the block drawn by --vtk.
    #[arg(
        long,
        value_name = "NX,NY,NZ",
        default_value = "4,4,4",
        requires = "vtk"
    )]
    pub vtk_cells: String,
    /// With --vtk: also write a phase series of N frames per mode (travelling wave; use Warp By
    /// Vector + Play in ParaView).
    #[arg(long, value_name = "N", requires = "vtk")]
    pub vtk_phase: Option<usize>,
    /// With --vtk-phase: include the decay exp(-Im w t) over the period.
    #[arg(long, requires = "vtk_phase")]
    pub vtk_decay: bool,
    /// Always use the dense companion linearisation (refined), not the fast paths.
    #[arg(long)]
    pub dense: bool,
    /// Say which solver path ran, with timings, on stderr.
    #[arg(short, long)]
    pub verbose: bool,
}

/// The wave vectors a user asked for, with the label direction.
pub struct Request {
    pub ks: Vec<[f64; 3]>,
    pub direction: Option<[f64; 3]>,
    /// Path tick positions (khat distance, name) when a symmetry path was asked for.
    pub ticks: Vec<(usize, String)>,
}

pub fn request(a: &Args, solver: &BlochSolver) -> Result<Request> {
    if let Some(k) = &a.k {
        let k = parse_vec3("--k", k)?;
        let dir = a.dir.as_deref().map(parse_dir).transpose()?;
        return Ok(Request {
            ks: vec![k],
            direction: dir,
            ticks: vec![],
        });
    }
    if let Some(p) = &a.path {
        if a.points == 0 {
            bail!("--points must be at least 1");
        }
        let names: Vec<&str> = p.split('-').map(str::trim).collect();
        return path_request(solver, &names, a.points).map_err(|e| anyhow::anyhow!("--path: {e}"));
    }
    let dir = match &a.dir {
        Some(d) => parse_dir(d)?,
        None => [0.0, 0.0, 1.0],
    };
    let Some(kh) = &a.khat else {
        bail!("give a wave vector: --k KX,KY,KZ, or --khat A or START:STOP:COUNT (with --dir), or --path");
    };
    let khats = if kh.contains(':') {
        let (s, e, n) = parse_range("--khat", kh)?;
        if a.log {
            if s <= 0.0 {
                bail!("--log needs START > 0 in --khat, got {s}");
            }
            logspace(s, e, n)
        } else {
            linspace(s, e, n)
        }
    } else {
        let v: f64 = kh
            .parse()
            .with_context(|| format!("--khat: {kh:?} is not a number"))?;
        if !v.is_finite() {
            bail!("--khat must be finite, got {kh}");
        }
        vec![v]
    };
    Ok(line_request(dir, &khats))
}

/// Wave vectors along a path through named symmetry points, `points` per segment.
pub fn path_request(solver: &BlochSolver, names: &[&str], points: usize) -> Result<Request> {
    if names.len() < 2 {
        bail!("give at least two symmetry points separated by '-', e.g. G-X");
    }
    if points == 0 {
        bail!("points per segment must be at least 1");
    }
    let pts = names
        .iter()
        .map(|n| solver.model.lattice.symmetry_point(n))
        .collect::<grainwave::Result<Vec<_>>>()?;
    let mut ks = Vec::new();
    let mut ticks = vec![(0usize, pts[0].name.to_string())];
    for w in pts.windows(2) {
        let (a0, b0) = (w[0].rk, w[1].rk);
        let start = if ks.is_empty() { 0 } else { 1 };
        for i in start..=points {
            let t = i as f64 / points as f64;
            ks.push([
                a0[0] + t * (b0[0] - a0[0]),
                a0[1] + t * (b0[1] - a0[1]),
                a0[2] + t * (b0[2] - a0[2]),
            ]);
        }
        ticks.push((ks.len() - 1, w[1].name.to_string()));
    }
    Ok(Request {
        ks,
        direction: None,
        ticks,
    })
}

/// Wave vectors R k = (pi khat / 2) dir for each khat.
pub fn line_request(dir: [f64; 3], khats: &[f64]) -> Request {
    Request {
        ks: straight_line(dir, khats),
        direction: Some(dir),
        ticks: vec![],
    }
}

fn parse_dir(s: &str) -> Result<[f64; 3]> {
    let d = parse_vec3("--dir", s)?;
    if d.iter().all(|v| *v == 0.0) {
        bail!("--dir must not be the zero vector");
    }
    Ok(d)
}

pub fn run(a: Args) -> Result<()> {
    let model = a.model.model()?;
    let mut solver = BlochSolver::new(model)?;
    if a.dense {
        solver.path = PathChoice::Dense;
    }
    let req = request(&a, &solver)?;
    let t0 = Instant::now();
    let sweep = solver.sweep(&req.ks, req.direction)?;
    let elapsed = t0.elapsed().as_secs_f64();
    if a.verbose {
        report_paths(&sweep, elapsed);
    }
    let unverified = sweep.points.iter().filter(|p| !p.point.verified).count();
    if unverified > 0 {
        eprintln!("warning: {unverified} point(s) did not pass the completeness checks; see their backward errors");
    }
    let text = match a.format {
        Format::Csv => to_csv(&sweep, a.all_roots),
        Format::Json => to_json(&sweep, a.all_roots, &solver)?,
    };
    if let Some(dir) = &a.vtk {
        write_vtk(&a, &sweep, &solver, dir)?;
    }
    if let Some(p) = &a.plot {
        let fig = crate::cli::bloch_plot::figure(&sweep, &solver, &req.ticks);
        grainwave::io::atomic::write_atomic(p, fig.to_svg().as_bytes())?;
        if a.verbose {
            eprintln!("plot written to {}", p.display());
        }
    }
    emit(a.out.as_ref(), &text)
}

fn report_paths(sweep: &Sweep, elapsed: f64) {
    let mut counts = [0usize; 4];
    for p in &sweep.points {
        counts[match p.point.path {
            SolvePath::Proportional => 0,
            SolvePath::General => 1,
            SolvePath::Continued => 2,
            SolvePath::Dense => 3,
        }] += 1;
    }
    let n = sweep.points.len();
    eprintln!(
        "solved {n} k-point(s) in {elapsed:.3} s ({:.0} points/s)",
        n as f64 / elapsed.max(1e-12)
    );
    for (c, path) in counts.iter().zip([
        SolvePath::Proportional,
        SolvePath::General,
        SolvePath::Continued,
        SolvePath::Dense,
    ]) {
        if *c > 0 {
            eprintln!("  path {path}: {c} point(s)");
        }
    }
    let worst = sweep
        .points
        .iter()
        .map(|p| p.point.max_backward_error())
        .fold(0.0, f64::max);
    eprintln!("  worst backward error {worst:.2e}");
}

fn branch_name(b: Branch) -> &'static str {
    b.name()
}

pub fn to_csv(sweep: &Sweep, all_roots: bool) -> String {
    let mut s = String::from("Rkx,Rky,Rkz,khat,branch,Re_what,Im_what,backward_error,overdamped\n");
    for p in &sweep.points {
        let k = p.point.k;
        let kh = khat_from_rk(grainwave::model::lattice_norm(k));
        let mut line = |b: &str, w: num_complex::Complex64, e: f64, od: bool| {
            s.push_str(&format!(
                "{:e},{:e},{:e},{:e},{},{:e},{:e},{:e},{}\n",
                k[0], k[1], k[2], kh, b, w.re, w.im, e, od
            ));
        };
        if all_roots {
            let mut roots: Vec<(Branch, grainwave::bloch::Root, bool)> = p
                .point
                .modes
                .iter()
                .flat_map(|m| {
                    [
                        (m.branch, m.root, m.overdamped),
                        (m.branch, m.partner, m.overdamped),
                    ]
                })
                .collect();
            roots.sort_by(|a, b| {
                a.1.omega
                    .re
                    .total_cmp(&b.1.omega.re)
                    .then(a.1.omega.im.total_cmp(&b.1.omega.im))
            });
            for (b, r, od) in roots {
                line(branch_name(b), r.omega, r.backward_error, od);
            }
        } else {
            for m in &p.point.modes {
                line(
                    branch_name(m.branch),
                    m.root.omega,
                    m.root.backward_error,
                    m.overdamped,
                );
            }
        }
    }
    s
}

pub fn to_json(sweep: &Sweep, all_roots: bool, solver: &BlochSolver) -> Result<String> {
    use serde_json::json;
    let points: Vec<_> = sweep
        .points
        .iter()
        .map(|p| {
            let k = p.point.k;
            let modes: Vec<_> = if all_roots {
                p.point
                    .modes
                    .iter()
                    .flat_map(|m| {
                        [(m, m.root, "root"), (m, m.partner, if m.overdamped { "fast" } else { "conjugate" })]
                    })
                    .map(|(m, r, role)| json!({"branch": m.branch.name(), "omega": [r.omega.re, r.omega.im], "backward_error": r.backward_error, "overdamped": m.overdamped, "role": role}))
                    .collect()
            } else {
                p.point
                    .modes
                    .iter()
                    .map(|m| {
                        let mut v = json!({"branch": m.branch.name(), "omega": [m.root.omega.re, m.root.omega.im], "backward_error": m.root.backward_error, "overdamped": m.overdamped});
                        if m.overdamped {
                            v["omega_fast"] = json!([m.partner.omega.re, m.partner.omega.im]);
                        }
                        v
                    })
                    .collect()
            };
            json!({"k": k, "khat": khat_from_rk(grainwave::model::lattice_norm(k)), "path_khat": p.khat, "solver": p.point.path, "verified": p.point.verified, "modes": modes})
        })
        .collect();
    let law = solver.model.law;
    let doc = json!({
        "units": {"k": "R k (1/R)", "khat": "2Rk/pi", "omega": "what = sqrt(m/kn) w; Im > 0 is decay"},
        "model": {"lattice": solver.model.lattice.kind().to_string(), "zeta": law.zeta(), "rk": law.rk(), "rd": law.rd(), "q": solver.model.q},
        "points": points,
    });
    Ok(serde_json::to_string_pretty(&doc)? + "\n")
}

fn write_vtk(a: &Args, sweep: &Sweep, solver: &BlochSolver, dir: &std::path::Path) -> Result<()> {
    use grainwave::io::vtk::{
        bloch_mode_shape, write_modes, write_phase_series, ModeInfo, VtkOptions,
    };
    if sweep.points.len() != 1 {
        bail!("--vtk writes the modes of one wave vector: give --k or a single --khat value, not a sweep of {}", sweep.points.len());
    }
    let c = parse_vec3("--vtk-cells", &a.vtk_cells)?;
    let mut cells = [0usize; 3];
    for i in 0..3 {
        if c[i] < 1.0 || c[i].fract() != 0.0 || c[i] > 1000.0 {
            bail!(
                "--vtk-cells: each count must be a whole number from 1 to 1000, got {}",
                a.vtk_cells
            );
        }
        cells[i] = c[i] as usize;
    }
    if let Some(0) = a.vtk_phase {
        bail!("--vtk-phase needs at least 1 frame");
    }
    let p = &sweep.points[0].point;
    let roots: Vec<(grainwave::bloch::Branch, grainwave::bloch::Root)> = if a.all_roots {
        p.modes
            .iter()
            .flat_map(|m| [(m.branch, m.root), (m.branch, m.partner)])
            .collect()
    } else {
        p.modes.iter().map(|m| (m.branch, m.root)).collect()
    };
    let mut shapes = Vec::new();
    for (i, (b, r)) in roots.iter().enumerate() {
        let info = ModeInfo {
            omega: r.omega,
            backward_error: r.backward_error,
            k: Some(p.k),
            weight: Some(1.0),
            branch: Some(b.name().to_string()),
            index: i,
        };
        shapes.push(bloch_mode_shape(
            &solver.model.lattice,
            p.k,
            r.vector,
            cells,
            info,
        )?);
    }
    let opts = VtkOptions::default();
    let files = write_modes(dir, &shapes, &opts)?;
    let mut written = files.pieces.len() + 1;
    if let Some(frames) = a.vtk_phase {
        for s in &shapes {
            written += write_phase_series(dir, s, frames, a.vtk_decay, &opts)?
                .pieces
                .len()
                + 1;
        }
    }
    if a.verbose {
        eprintln!(
            "VTK: {written} file(s) in {} (open {} in ParaView)",
            dir.display(),
            files.collection.display()
        );
    }
    Ok(())
}
