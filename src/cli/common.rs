//! Flags and parsers shared by the subcommands.

use anyhow::{bail, Context, Result};
use grainwave::model::{ContactLaw, Lattice, LatticeKind, Model};
use std::path::PathBuf;

/// The lattice and contact law, non-dimensional (eq. 4-11).
#[derive(clap::Args, Debug, Clone)]
pub struct ModelArgs {
    /// Lattice: fcc, bcc or sc.
    #[arg(long, value_name = "fcc|bcc|sc", conflicts_with = "normals")]
    pub lattice: Option<String>,
    /// A file of contact normals instead of a named lattice: one "x y z" per line, closed
    /// under n -> -n ('#' starts a comment).
    #[arg(long, value_name = "FILE")]
    pub normals: Option<PathBuf>,
    /// Damping factor zeta = dn / (2 sqrt(kn m)) (eq. 4-11), >= 0.
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    pub zeta: f64,
    /// Stiffness ratio rK = kt / kn, >= 0.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub rk: f64,
    /// Damping ratio rD = dt / dn, >= 0.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub rd: f64,
    /// Moment-of-inertia factor Q of I = Q m R^2 (eq. 3-3): 0.4 solid, 2/3 hollow sphere.
    #[arg(long, default_value_t = 0.4, allow_negative_numbers = true)]
    pub q: f64,
}

impl ModelArgs {
    pub fn lattice(&self) -> Result<Lattice> {
        match (&self.lattice, &self.normals) {
            (_, Some(path)) => Ok(Lattice::from_normals_file(path)?),
            (Some(name), None) => {
                let kind: LatticeKind = name
                    .parse()
                    .map_err(|e| anyhow::anyhow!("--lattice: {e}"))?;
                Ok(Lattice::new(kind)?)
            }
            (None, None) => Ok(Lattice::fcc()),
        }
    }

    pub fn model(&self) -> Result<Model> {
        let law = ContactLaw::nondimensional(self.zeta, self.rk, self.rd).map_err(flagify)?;
        Model::new(self.lattice()?, law, self.q).map_err(flagify)
    }
}

/// Rewrites "invalid value for `zeta`" as "invalid value for `--zeta`" for CLI users.
pub fn flagify(e: grainwave::Error) -> anyhow::Error {
    let msg = e.to_string();
    for f in ["zeta", "rk", "rd", "q", "kn", "kt", "dn", "dt"] {
        let from = format!("`{f}`");
        if msg.contains(&from) {
            return anyhow::anyhow!(msg.replacen(&from, &format!("`--{f}`"), 1));
        }
    }
    anyhow::anyhow!(msg)
}

/// Parses "X,Y,Z" as three finite numbers.
pub fn parse_vec3(flag: &str, s: &str) -> Result<[f64; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("{flag}: expected three comma-separated numbers X,Y,Z, got {s:?}");
    }
    let mut v = [0.0; 3];
    for (i, p) in parts.iter().enumerate() {
        v[i] = p
            .parse::<f64>()
            .with_context(|| format!("{flag}: {p:?} is not a number"))?;
        if !v[i].is_finite() {
            bail!("{flag}: component {} is not finite ({p})", i + 1);
        }
    }
    Ok(v)
}

/// Parses "START:STOP:COUNT" (COUNT >= 1; START < STOP unless COUNT = 1).
pub fn parse_range(flag: &str, s: &str) -> Result<(f64, f64, usize)> {
    let parts: Vec<&str> = s.split(':').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("{flag}: expected START:STOP:COUNT, got {s:?}");
    }
    let a: f64 = parts[0]
        .parse()
        .with_context(|| format!("{flag}: START {:?} is not a number", parts[0]))?;
    let b: f64 = parts[1]
        .parse()
        .with_context(|| format!("{flag}: STOP {:?} is not a number", parts[1]))?;
    let n: usize = parts[2]
        .parse()
        .with_context(|| format!("{flag}: COUNT {:?} is not a whole number", parts[2]))?;
    if !a.is_finite() || !b.is_finite() {
        bail!("{flag}: START and STOP must be finite, got {s:?}");
    }
    if n == 0 {
        bail!("{flag}: COUNT must be at least 1");
    }
    if n > 1 && a >= b {
        bail!("{flag}: START must be below STOP, got {s:?}");
    }
    Ok((a, b, n))
}

/// Output format of tables.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Format {
    #[default]
    Csv,
    Json,
}

/// Writes text to a file atomically, or to stdout.
pub fn emit(out: Option<&PathBuf>, text: &str) -> Result<()> {
    match out {
        Some(p) => grainwave::io::atomic::write_atomic(p, text.as_bytes())?,
        None => {
            use std::io::Write;
            let mut so = std::io::stdout().lock();
            so.write_all(text.as_bytes())?;
        }
    }
    Ok(())
}
