//! The speed-accuracy trade of the solvers, measured, and the effect of scaling the QEP.
//!
//! * [`finite_tradeoff`]: the shift-invert solver on a periodic block for a grid of
//!   tolerances and Krylov subspace sizes: time, worst backward error, true error against the
//!   Bloch solver ([`validate_periodic`]).
//! * [`bloch_tradeoff`]: the Bloch paths (automatic: proportional or general; dense with
//!   refinement; the plain companion eig) on the same wave vectors, against extended-precision
//!   reference roots.
//! * [`companion_eig_scaled`]: the companion linearisation with a choice of scaling (none,
//!   Fan-Lin-Van Dooren, tropical), for the before/after comparison of
//!   [`scaling_comparison`].

use crate::analysis::validate::{validate_periodic, Searched};
use crate::bloch::{BlochSolver, PathChoice, SolvePath};
use crate::error::{Error, Result};
use crate::finite::{solve_modes, Block, Boundary, Matrices, ModeOptions};
use crate::model::{ContactLaw, Lattice, LatticeKind, Model};
use crate::qep::omega_from_lambda;
use num_complex::Complex64 as C64;
use std::time::Instant;

/// How the companion linearisation is scaled before the dense eigensolver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scaling {
    /// lambda itself (gamma = 1).
    None,
    /// lambda = gamma mu, gamma = sqrt(||K|| / ||M||) (Fan, Lin and Van Dooren 2004): what
    /// [`crate::qep::linearize::companion_eig`] does.
    FanLinVanDooren,
    /// Tropical scaling (Gaubert and Sharify 2009): with tau = ||D|| / sqrt(||K|| ||M||) <= 1
    /// the same as Fan-Lin-Van Dooren; for tau > 1 (heavy damping) two solves, gamma+ =
    /// ||D|| / ||M|| for the n largest roots and gamma- = ||K|| / ||D|| for the n smallest.
    Tropical,
}

impl Scaling {
    pub const ALL: [Scaling; 3] = [Scaling::None, Scaling::FanLinVanDooren, Scaling::Tropical];
    pub fn name(self) -> &'static str {
        match self {
            Scaling::None => "none",
            Scaling::FanLinVanDooren => "Fan-Lin-Van Dooren",
            Scaling::Tropical => "tropical",
        }
    }
}

fn fro(a: &[Vec<f64>]) -> f64 {
    a.iter().flatten().map(|v| v * v).sum::<f64>().sqrt()
}

use crate::qep::linearize::companion_eig_gamma as companion_gamma;

/// The companion linearisation of lambda^2 M + lambda D + K (M diagonal) with the given
/// scaling; (lambda, x) pairs. Same algorithm as `companion_eig`, with the scaling a choice.
pub fn companion_eig_scaled(
    m: &[f64],
    d: &[Vec<f64>],
    k: &[Vec<f64>],
    scaling: Scaling,
) -> Result<Vec<(C64, Vec<C64>)>> {
    let n = m.len();
    let nm = m.iter().map(|v| v * v).sum::<f64>().sqrt();
    let (nd, nk) = (fro(d), fro(k));
    let flvd = if nk > 0.0 { (nk / nm).sqrt() } else { 1.0 };
    match scaling {
        Scaling::None => companion_gamma(m, d, k, 1.0),
        Scaling::FanLinVanDooren => companion_gamma(m, d, k, flvd),
        Scaling::Tropical => {
            let tau = if nk > 0.0 {
                nd / (nk * nm).sqrt()
            } else {
                f64::INFINITY
            };
            if tau <= 1.0 || nd == 0.0 || nk == 0.0 {
                return companion_gamma(m, d, k, flvd);
            }
            let mut big = companion_gamma(m, d, k, nd / nm)?;
            let mut small = companion_gamma(m, d, k, nk / nd)?;
            big.sort_by(|a, b| b.0.norm().total_cmp(&a.0.norm()));
            small.sort_by(|a, b| a.0.norm().total_cmp(&b.0.norm()));
            let mut out: Vec<_> = big.into_iter().take(n).collect();
            out.extend(small.into_iter().take(n));
            Ok(out)
        }
    }
}

/// Backward error of (lambda, x) for lambda^2 M + lambda D + K with diagonal M, Frobenius
/// norms (the definition of every backward error in grainwave).
pub fn qep_backward_error(m: &[f64], d: &[Vec<f64>], k: &[Vec<f64>], l: C64, x: &[C64]) -> f64 {
    let n = m.len();
    let mut nr = 0.0;
    for i in 0..n {
        let mut r = l * l * m[i] * x[i];
        for j in 0..n {
            r += (l * d[i][j] + k[i][j]) * x[j];
        }
        nr += r.norm_sqr();
    }
    let nm = m.iter().map(|v| v * v).sum::<f64>().sqrt();
    let nx = x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
    let a = l.norm();
    let den = (a * a * nm + a * fro(d) + fro(k)) * nx;
    if nr == 0.0 {
        0.0
    } else {
        nr.sqrt() / den
    }
}

/// Worst error of `got` against `want`, each reference root matched (largest first) to the
/// nearest unused computed root: relative |g - w| / |w|, absolute where |w| < 1e-12.
pub fn worst_root_error(got: &[C64], want: &[C64]) -> f64 {
    let e = root_errors(got, want);
    e.plain.max(e.coalescing).max(e.zero)
}

/// Worst root errors by kind (see [`root_errors`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RootErrors {
    /// Relative error of the well-conditioned non-zero roots.
    pub plain: f64,
    /// Relative error of roots that coalesce at critical damping (sqrt(eps)-conditioned).
    pub coalescing: f64,
    /// Absolute |w| of the roots computed for exact zeros (|w_ref| < 1e-12).
    pub zero: f64,
}

/// As [`worst_root_error`], split into well-conditioned, coalescing and zero roots. A root
/// coalesces when it lies near the imaginary axis (|Re w| <= 1e-4 |w|) with another reference
/// root within 1e-4 |w| (critical damping): such roots are sqrt(eps)-conditioned, the same
/// rule as tests/bloch_reference.rs.
pub fn root_errors(got: &[C64], want: &[C64]) -> RootErrors {
    let mut used = vec![false; got.len()];
    let mut order: Vec<usize> = (0..want.len()).collect();
    order.sort_by(|&a, &b| want[b].norm().total_cmp(&want[a].norm()));
    let (mut worst, mut worst_c, mut worst_z) = (0.0f64, 0.0f64, 0.0f64);
    for &i in &order {
        let w = want[i];
        let Some((j, _)) = got
            .iter()
            .enumerate()
            .filter(|(j, _)| !used[*j])
            .min_by(|a, b| (a.1 - w).norm().total_cmp(&(b.1 - w).norm()))
        else {
            return RootErrors {
                plain: f64::INFINITY,
                coalescing: f64::INFINITY,
                zero: f64::INFINITY,
            };
        };
        used[j] = true;
        if w.norm() < 1e-12 {
            worst_z = worst_z.max(got[j].norm());
            continue;
        }
        let e = (got[j] - w).norm() / w.norm();
        let coalesce = w.re.abs() <= 1e-4 * w.norm()
            && want
                .iter()
                .enumerate()
                .any(|(o, v)| o != i && (v - w).norm() <= 1e-4 * w.norm());
        if coalesce {
            worst_c = worst_c.max(e);
        } else {
            worst = worst.max(e);
        }
    }
    RootErrors {
        plain: worst,
        coalescing: worst_c,
        zero: worst_z,
    }
}

/// One extended-precision reference case (tests/reference/bloch_roots.json).
#[derive(Debug, Clone)]
pub struct ReferenceCase {
    pub lattice: LatticeKind,
    /// The law's name in the reference (nonprop, prop, undamped, light, overdamped, rk0,
    /// free_rot, soft_shear, near_critical_below, near_critical_above).
    pub law_name: String,
    pub kname: String,
    pub model: Model,
    pub k: [f64; 3],
    pub roots: Vec<C64>,
}

/// Reads the reference file written by tests/reference/bloch_mpmath.py.
pub fn load_reference(text: &str) -> Result<Vec<ReferenceCase>> {
    let bad = |r: &str| Error::Parse {
        field: "reference",
        input: "bloch_roots.json".into(),
        reason: r.into(),
    };
    let doc: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(&e.to_string()))?;
    let cases = doc["cases"].as_array().ok_or_else(|| bad("no cases"))?;
    cases
        .iter()
        .map(|c| {
            let f = |key: &str| c[key].as_f64().ok_or_else(|| bad(key));
            let lattice: LatticeKind = c["lattice"]
                .as_str()
                .ok_or_else(|| bad("lattice"))?
                .parse()?;
            let bits =
                |v: &serde_json::Value| v.as_u64().map(f64::from_bits).ok_or_else(|| bad("bits"));
            let kb = c["k_bits"].as_array().ok_or_else(|| bad("k_bits"))?;
            let k = [bits(&kb[0])?, bits(&kb[1])?, bits(&kb[2])?];
            let zeta = bits(&c["zeta_bits"])?;
            let law = ContactLaw::nondimensional(zeta, f("rk")?, f("rd")?)?;
            let model = Model::new(Lattice::new(lattice)?, law, f("q")?)?;
            let roots = c["roots"]
                .as_array()
                .ok_or_else(|| bad("roots"))?
                .iter()
                .map(|r| {
                    Ok(C64::new(
                        r[0].as_f64().ok_or_else(|| bad("root"))?,
                        r[1].as_f64().ok_or_else(|| bad("root"))?,
                    ))
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(ReferenceCase {
                lattice,
                law_name: c["law"].as_str().unwrap_or("").to_string(),
                kname: c["kname"].as_str().unwrap_or("").to_string(),
                model,
                k,
                roots,
            })
        })
        .collect()
}

/// Dense real-form matrices (M diagonal, D, K) of the Bloch QEP at a case's k.
pub fn bloch_dense(model: &Model, k: [f64; 3]) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let q = crate::bloch::matrices::BlochQep::new(model, k);
    (
        q.m.to_vec(),
        q.damping.iter().map(|r| r.to_vec()).collect(),
        q.stiffness.iter().map(|r| r.to_vec()).collect(),
    )
}

/// One row of the finite trade.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FiniteRow {
    pub tol: f64,
    /// Krylov subspace size (max_dim) asked for and used.
    pub max_dim: usize,
    pub modes: usize,
    pub seconds: f64,
    pub factorization: f64,
    pub iteration: f64,
    pub restarts: usize,
    pub applications: usize,
    pub max_backward_error: f64,
    /// Worst |w - w_Bloch| / |w_Bloch| (validate_periodic).
    pub max_true_error: f64,
    /// Bloch roots inside the searched disc that were not found.
    pub missing: usize,
    /// Error text when the run failed (then the numbers are NaN).
    pub error: Option<String>,
}

/// The finite solver on a periodic block of `cells` (FCC, the model's law), target w0,
/// nev modes, for each tolerance and subspace size.
pub fn finite_tradeoff(
    model: &Model,
    cells: usize,
    target: f64,
    nev: usize,
    tols: &[f64],
    max_dims: &[usize],
    mut log: impl FnMut(&str),
) -> Result<Vec<FiniteRow>> {
    let block = Block::uniform(&model.lattice, [cells; 3], Boundary::Periodic)?;
    let mat = Matrices::assemble(&block, model);
    let mut rows = Vec::new();
    for &md in max_dims {
        for &tol in tols {
            let mut opts = ModeOptions {
                target,
                nev,
                tol,
                max_dim: Some(md),
                proportional: None,
                general: true,
                max_cluster: 48,
                ..Default::default()
            };
            opts.expected_cluster =
                crate::finite::cluster_hint::expected_cluster(model, &block, &opts);
            let t = Instant::now();
            let sol = solve_modes(&mat, &opts, |_| {});
            let seconds = t.elapsed().as_secs_f64();
            let row = match sol {
                Ok(sol) => {
                    let v = validate_periodic(model, &block, &mat, &sol, Searched::Target(target));
                    let (true_err, missing, verr) = match v {
                        Ok(v) => (v.max_rel_error, v.missing.len(), None),
                        Err(e) => (f64::NAN, 0, Some(format!("validation: {e}"))),
                    };
                    FiniteRow {
                        tol,
                        max_dim: sol.max_dim,
                        modes: sol.modes.len(),
                        seconds,
                        factorization: sol.timings.factorization,
                        iteration: sol.timings.iteration,
                        restarts: sol.restarts,
                        applications: sol.applications,
                        max_backward_error: sol
                            .modes
                            .iter()
                            .map(|m| m.backward_error)
                            .fold(0.0, f64::max),
                        max_true_error: true_err,
                        missing,
                        error: verr,
                    }
                }
                Err(e) => FiniteRow {
                    tol,
                    max_dim: md,
                    modes: 0,
                    seconds,
                    factorization: f64::NAN,
                    iteration: f64::NAN,
                    restarts: 0,
                    applications: 0,
                    max_backward_error: f64::NAN,
                    max_true_error: f64::NAN,
                    missing: 0,
                    error: Some(e.to_string()),
                },
            };
            log(&format!(
                "finite N={cells}: tol {tol:.0e}, subspace {md}: {:.2} s, backward {:.1e}, true {:.1e}{}",
                row.seconds,
                row.max_backward_error,
                row.max_true_error,
                row.error.as_deref().map(|e| format!(" ({e})")).unwrap_or_default()
            ));
            rows.push(row);
        }
    }
    Ok(rows)
}

/// One row of the Bloch trade: one path on one group of reference cases.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BlochRow {
    /// "proportional laws" or "non-proportional laws".
    pub group: String,
    /// Auto (proportional or general, as chosen), dense (refined) or companion (plain).
    pub path: String,
    /// What the automatic path actually ran (proportional / general / dense fallback counts).
    pub ran: String,
    pub cases: usize,
    /// Microseconds per wave vector (median of the repetitions).
    pub micros_per_k: f64,
    pub max_backward_error: f64,
    /// Worst root error against the 60-digit reference over the well-conditioned roots.
    pub max_true_error: f64,
    /// Worst root error over roots that coalesce at critical damping (sqrt(eps)-conditioned;
    /// see [`root_errors`]).
    pub max_true_error_critical: f64,
    /// Worst |w| computed for an exact zero root (free modes at k = 0).
    pub max_zero_error: f64,
}

/// Times and errors of the Bloch paths on the reference cases.
pub fn bloch_tradeoff(cases: &[ReferenceCase], repeats: usize) -> Result<Vec<BlochRow>> {
    let mut rows = Vec::new();
    for (group, prop) in [
        ("proportional laws", true),
        ("non-proportional laws", false),
    ] {
        let sel: Vec<&ReferenceCase> = cases
            .iter()
            .filter(|c| c.model.law.proportional_factor().is_some() == prop)
            .collect();
        for (name, choice) in [
            ("auto", PathChoice::Auto),
            ("dense (refined)", PathChoice::Dense),
            ("companion eig (plain)", PathChoice::CompanionOnly),
        ] {
            let solvers: Vec<BlochSolver> = sel
                .iter()
                .map(|c| {
                    let mut s = BlochSolver::new(c.model.clone())?;
                    s.path = choice;
                    Ok(s)
                })
                .collect::<Result<_>>()?;
            let mut times = Vec::new();
            let mut points = Vec::new();
            for r in 0..repeats.max(1) {
                let t = Instant::now();
                let ps: Vec<_> = sel
                    .iter()
                    .zip(&solvers)
                    .map(|(c, s)| s.solve(c.k, None))
                    .collect::<Result<_>>()?;
                times.push(t.elapsed().as_secs_f64());
                if r == 0 {
                    points = ps;
                }
            }
            times.sort_by(f64::total_cmp);
            let med = times[times.len() / 2];
            let (mut be, mut te, mut tc, mut tz) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            let (mut np, mut ng, mut nd) = (0, 0, 0);
            for (c, p) in sel.iter().zip(&points) {
                be = be.max(p.max_backward_error());
                let got: Vec<C64> = p.all_roots().iter().map(|r| r.omega).collect();
                let r = root_errors(&got, &c.roots);
                te = te.max(r.plain);
                tc = tc.max(r.coalescing);
                tz = tz.max(r.zero);
                match p.path {
                    SolvePath::Proportional => np += 1,
                    SolvePath::General | SolvePath::Continued => ng += 1,
                    SolvePath::Dense => nd += 1,
                }
            }
            let ran = [("proportional", np), ("general", ng), ("dense", nd)]
                .iter()
                .filter(|(_, n)| *n > 0)
                .map(|(s, n)| format!("{s} {n}"))
                .collect::<Vec<_>>()
                .join(", ");
            rows.push(BlochRow {
                group: group.into(),
                path: name.into(),
                ran,
                cases: sel.len(),
                micros_per_k: 1e6 * med / sel.len().max(1) as f64,
                max_backward_error: be,
                max_true_error: te,
                max_true_error_critical: tc,
                max_zero_error: tz,
            });
        }
    }
    Ok(rows)
}

/// One row of the scaling comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScalingRow {
    /// Case group (law name of the reference, or a physical-units or finite-block case).
    pub group: String,
    pub cases: usize,
    pub scaling: String,
    pub max_backward_error: f64,
    pub median_backward_error: f64,
    /// Worst root error against the reference (NaN where there is none).
    pub max_true_error: f64,
}

fn summarise(group: &str, scaling: Scaling, be: &mut [f64], te: f64, cases: usize) -> ScalingRow {
    be.sort_by(f64::total_cmp);
    ScalingRow {
        group: group.into(),
        cases,
        scaling: scaling.name().into(),
        max_backward_error: be.last().copied().unwrap_or(f64::NAN),
        median_backward_error: be.get(be.len() / 2).copied().unwrap_or(f64::NAN),
        max_true_error: te,
    }
}

/// Physical units: a glass bead (R = 1e-4 m) and a boulder (R = 10 m), the Bloch QEP in SI
/// units (kn K, sqrt(kn m) D, m M at R k), so that the matrices span many decades.
pub fn physical_cases() -> Vec<(String, f64, f64)> {
    use crate::model::Scales;
    vec![
        (
            "glass bead R = 1e-4 m, kn = 1e3 N/m (SI units)".into(),
            Scales::sphere_mass(1e-4, 2500.0),
            1e3,
        ),
        (
            "boulder R = 10 m, kn = 1e12 N/m (SI units)".into(),
            Scales::sphere_mass(10.0, 2700.0),
            1e12,
        ),
    ]
}

/// Backward and true errors of the plain companion eig with each scaling: on the reference
/// cases (grouped by law), on the Bloch QEP in SI units, and on a small finite block.
pub fn scaling_comparison(cases: &[ReferenceCase]) -> Result<Vec<ScalingRow>> {
    let mut groups: Vec<String> = Vec::new();
    for c in cases {
        if !groups.contains(&c.law_name) {
            groups.push(c.law_name.clone());
        }
    }
    let mut rows = Vec::new();
    for g in &groups {
        let sel: Vec<&ReferenceCase> = cases.iter().filter(|c| &c.law_name == g).collect();
        for s in Scaling::ALL {
            let mut be = Vec::new();
            let mut te = 0.0f64;
            for c in &sel {
                let (m, d, k) = bloch_dense(&c.model, c.k);
                let pairs = companion_eig_scaled(&m, &d, &k, s)?;
                for (l, x) in &pairs {
                    be.push(qep_backward_error(&m, &d, &k, *l, x));
                }
                let got: Vec<C64> = pairs.iter().map(|p| omega_from_lambda(p.0)).collect();
                te = te.max(worst_root_error(&got, &c.roots));
            }
            rows.push(summarise(g, s, &mut be, te, sel.len()));
        }
    }
    // SI units: roots must be the non-dimensional ones times sqrt(kn / m)
    let law = ContactLaw::nondimensional(0.05, 1.0, 0.5)?;
    let model = Model::new(Lattice::fcc(), law, 0.4)?;
    let solver = BlochSolver::new(model.clone())?;
    let ks = [
        [0.3, -0.5, 0.7],
        [1e-6, 0.0, 0.0],
        [0.0, 0.0, std::f64::consts::PI],
    ];
    for (name, mass, kn) in physical_cases() {
        for s in Scaling::ALL {
            let mut be = Vec::new();
            let mut te = 0.0f64;
            for &k in &ks {
                let (m, d, kk) = bloch_dense(&model, k);
                let c = (kn * mass).sqrt();
                let mp: Vec<f64> = m.iter().map(|v| v * mass).collect();
                let dp: Vec<Vec<f64>> = d
                    .iter()
                    .map(|r| r.iter().map(|v| v * c).collect())
                    .collect();
                let kp: Vec<Vec<f64>> = kk
                    .iter()
                    .map(|r| r.iter().map(|v| v * kn).collect())
                    .collect();
                let pairs = companion_eig_scaled(&mp, &dp, &kp, s)?;
                for (l, x) in &pairs {
                    be.push(qep_backward_error(&mp, &dp, &kp, *l, x));
                }
                let w0 = (kn / mass).sqrt();
                let got: Vec<C64> = pairs.iter().map(|p| omega_from_lambda(p.0) / w0).collect();
                let want: Vec<C64> = solver
                    .solve(k, None)?
                    .all_roots()
                    .iter()
                    .map(|r| r.omega)
                    .collect();
                te = te.max(worst_root_error(&got, &want));
            }
            rows.push(summarise(&name, s, &mut be, te, ks.len()));
        }
    }
    // a finite block: periodic FCC 2x2x2 (192 DOF), dense companion eig
    for (label, law) in [
        (
            "finite FCC 2x2x2 periodic, zeta 0.05",
            ContactLaw::nondimensional(0.05, 1.0, 0.5)?,
        ),
        (
            "finite FCC 2x2x2 periodic, zeta 1",
            ContactLaw::nondimensional(1.0, 1.0, 0.5)?,
        ),
    ] {
        let model = Model::new(Lattice::fcc(), law, 0.4)?;
        let block = Block::uniform(&model.lattice, [2, 2, 2], Boundary::Periodic)?;
        let mat = Matrices::assemble(&block, &model);
        let (k, d) = mat.dense();
        for s in Scaling::ALL {
            let pairs = companion_eig_scaled(&mat.mass, &d, &k, s)?;
            let mut be: Vec<f64> = pairs
                .iter()
                .map(|(l, x)| mat.backward_error(omega_from_lambda(*l), x))
                .collect();
            rows.push(summarise(label, s, &mut be, f64::NAN, 1));
        }
    }
    Ok(rows)
}

fn e(v: f64) -> String {
    if v.is_nan() {
        "n/a".into()
    } else {
        format!("{v:.1e}")
    }
}

/// Markdown tables of the three measurements.
pub fn markdown(
    finite: &[FiniteRow],
    finite_caption: &str,
    bloch: &[BlochRow],
    scaling: &[ScalingRow],
) -> String {
    let mut s = String::new();
    if !finite.is_empty() {
        s.push_str(&format!("### Finite solver: {finite_caption}\n\n"));
        s.push_str("| tol | subspace | modes | time [s] | factorisation [s] | iteration [s] | restarts | worst backward error | worst true error vs Bloch | missing |\n|---|---|---|---|---|---|---|---|---|---|\n");
        for r in finite {
            s.push_str(&format!(
                "| {:.0e} | {} | {} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {} |\n",
                r.tol,
                r.max_dim,
                r.modes,
                r.seconds,
                r.factorization,
                r.iteration,
                r.restarts,
                e(r.max_backward_error),
                e(r.max_true_error),
                r.error.clone().unwrap_or_else(|| r.missing.to_string()),
            ));
        }
        s.push('\n');
    }
    if !bloch.is_empty() {
        s.push_str("### Bloch paths on the reference wave vectors (60-digit reference roots)\n\n");
        s.push_str("| laws | path | ran | k-points | us per k | worst backward error | worst true error | coalescing roots, worst | zero roots, worst abs |\n|---|---|---|---|---|---|---|---|---|\n");
        for r in bloch {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {:.1} | {} | {} | {} | {} |\n",
                r.group,
                r.path,
                r.ran,
                r.cases,
                r.micros_per_k,
                e(r.max_backward_error),
                e(r.max_true_error),
                if r.max_true_error_critical == 0.0 {
                    "-".into()
                } else {
                    e(r.max_true_error_critical)
                },
                e(r.max_zero_error),
            ));
        }
        s.push('\n');
    }
    if !scaling.is_empty() {
        s.push_str("### Plain companion eig: scaling before/after\n\n");
        s.push_str("| case | cases | scaling | worst backward error | median backward error | worst true error |\n|---|---|---|---|---|---|\n");
        for r in scaling {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} |\n",
                r.group,
                r.cases,
                r.scaling,
                e(r.max_backward_error),
                e(r.median_backward_error),
                e(r.max_true_error),
            ));
        }
        s.push('\n');
    }
    s
}

/// The SVG: time against true error (log-log), finite solver and Bloch paths.
pub fn figure(finite: &[FiniteRow], bloch: &[BlochRow]) -> crate::io::plot::Figure {
    use crate::io::plot::{Axes, Figure, Series, Style};
    let floor = |v: f64| v.max(1e-17);
    let mut dims: Vec<usize> = finite.iter().map(|r| r.max_dim).collect();
    dims.sort_unstable();
    dims.dedup();
    let fin: Vec<Series> = dims
        .iter()
        .map(|&d| {
            let rs: Vec<&FiniteRow> = finite
                .iter()
                .filter(|r| r.max_dim == d && r.error.is_none())
                .collect();
            Series {
                label: format!("subspace {d}"),
                x: rs.iter().map(|r| floor(r.max_true_error)).collect(),
                y: rs.iter().map(|r| r.seconds).collect(),
                style: Style::LineMarkers,
                ..Default::default()
            }
        })
        .collect();
    let mut paths: Vec<String> = bloch.iter().map(|r| r.path.clone()).collect();
    paths.dedup();
    let mut paths_u: Vec<String> = Vec::new();
    for p in paths {
        if !paths_u.contains(&p) {
            paths_u.push(p);
        }
    }
    let blo: Vec<Series> = paths_u
        .iter()
        .map(|p| {
            let rs: Vec<&BlochRow> = bloch.iter().filter(|r| &r.path == p).collect();
            Series {
                label: p.clone(),
                x: rs.iter().map(|r| floor(r.max_true_error)).collect(),
                y: rs.iter().map(|r| r.micros_per_k).collect(),
                style: Style::Markers,
                ..Default::default()
            }
        })
        .collect();
    let finite = Axes {
        title: "finite periodic FCC block (one line per subspace; tol 1e-4 .. 1e-12)".into(),
        xlabel: "worst relative error vs Bloch".into(),
        ylabel: "time [s]".into(),
        xlog: true,
        ylog: true,
        series: fin,
        ..Default::default()
    };
    let bloch = Axes {
        title: "Bloch paths on the reference k-points (both law groups)".into(),
        xlabel: "worst relative error vs 60-digit reference".into(),
        ylabel: "microseconds per k-point".into(),
        xlog: true,
        ylog: true,
        series: blo,
        ..Default::default()
    };
    // only the parts that were measured (--skip-finite / --skip-bloch leave a part empty)
    let panels: Vec<Axes> = [finite, bloch]
        .into_iter()
        .filter(|a| !a.series.is_empty())
        .collect();
    let n = panels.len().max(1);
    Figure::new("Speed against accuracy", 1, n, panels)
}
