//! Scene files: one TOML file describes a study (model, block, and the studies to run), parsed
//! once into checked, typed values; everything after works on those.
//!
//! Every table rejects unknown keys; errors name the key and, where the text allows, its line
//! (`scene.toml line 12: unknown key `zetta` in [model.contact] ...`). Values are checked after
//! parsing (finite, in range, no contradictory pairs such as `zeta` with `dn` or `mass` with
//! `density`) through the library's own constructors, so their field names come through.
//! See `docs/scenes.md` for every key with its type, unit and default.
//!
//! # Hertz-Mindlin contact stiffness (linearised)
//! Two identical elastic spheres of radius R, Young's modulus E and Poisson's ratio nu pressed
//! together by a normal force F (Johnson 1985, *Contact Mechanics*, sections 4.2 and 7.2;
//! Mindlin 1949, J. Appl. Mech. 16, 259-268):
//! - effective modulus E* = E / (2 (1 - nu^2)), effective radius R* = R / 2;
//! - shear modulus G = E / (2 (1 + nu)), effective shear modulus G* = G / (2 (2 - nu));
//! - contact radius a = (3 F R* / (4 E*))^(1/3);
//! - normal stiffness kn = dF/d(delta) = 2 E* a, tangential stiffness (no slip) kt = 8 G* a,
//!   so kt / kn = 4 G* / E* = 2 (1 - nu) / (2 - nu).
//!
//! From an isotropic confining pressure p instead of F: for a regular lattice whose contacts
//! all carry the same normal force F, the mean stress sigma_ij = (1/V) sum_c f_i^c l_j^c
//! (Christoffersen, Mehrabadi & Nemat-Nasser 1981, J. Appl. Mech. 48, 339-344), summed over
//! the Z/2 contacts per sphere with f = F n, l = 2R n and sum over all Z normals of
//! n_i n_j = (Z/3) delta_ij, gives p = Z F (2R) / (6 V), hence F = 6 p V / (2 R Z) = 3 p V / (R Z),
//! with V the volume per sphere (FCC: V = 4 sqrt(2) R^3, Z = 12, so F = sqrt(2) p R^2).

use crate::finite::Boundary;
use crate::io::vtk::Encoding;
use crate::model::{ContactLaw, Lattice, LatticeKind, Model, Scales};
use serde::Deserialize;
use std::fmt;
use std::path::Path;

// ---------------------------------------------------------------------------------------------
// Errors

/// A scene error: names the key and, where known, its line.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// The scene file as the user named it.
    pub file: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// Dotted key (`model.contact.zeta`), where known.
    pub key: Option<String>,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{} line {}: {}", self.file, l, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for SceneError {}

// ---------------------------------------------------------------------------------------------
// Raw (as written) scene: every table denies unknown keys.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    name: Option<String>,
    description: Option<String>,
    model: Option<RawModel>,
    block: Option<RawBlock>,
    bloch: Option<RawBloch>,
    modes: Option<RawModes>,
    validate: Option<RawValidate>,
    vtk: Option<RawVtk>,
    plots: Option<RawPlots>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawModel {
    lattice: Option<String>,
    normals: Option<Vec<[f64; 3]>>,
    particle: Option<RawParticle>,
    contact: Option<RawContact>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawParticle {
    radius: Option<f64>,
    mass: Option<f64>,
    density: Option<f64>,
    q: Option<f64>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawContact {
    kn: Option<f64>,
    kt: Option<f64>,
    dn: Option<f64>,
    dt: Option<f64>,
    zeta: Option<f64>,
    rk: Option<f64>,
    rd: Option<f64>,
    hertz_mindlin: Option<RawHertz>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHertz {
    young: f64,
    poisson: f64,
    force: Option<f64>,
    pressure: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBlock {
    cells: toml::Value,
    boundary: Option<toml::Value>,
    reduce: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBloch {
    path: Option<toml::Value>,
    points: Option<i64>,
    direction: Option<[f64; 3]>,
    khat: Option<[f64; 2]>,
    k_per_m: Option<[f64; 2]>,
    count: Option<i64>,
    spacing: Option<String>,
    all_roots: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModes {
    target: Option<f64>,
    target_hz: Option<f64>,
    window: Option<[f64; 2]>,
    window_hz: Option<[f64; 2]>,
    nev: Option<i64>,
    tol: Option<f64>,
    direction: Option<[f64; 3]>,
    dense: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawValidate {
    tol: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVtk {
    modes: Option<toml::Value>,
    bloch_points: Option<Vec<String>>,
    bloch_cells: Option<toml::Value>,
    contacts: Option<bool>,
    encoding: Option<String>,
    phase_frames: Option<i64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlots {
    bloch: Option<bool>,
    modes: Option<bool>,
}

// ---------------------------------------------------------------------------------------------
// Checked scene

/// Linearised Hertz-Mindlin stiffnesses of two identical spheres (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HertzMindlin {
    /// Young's modulus E (Pa).
    pub young: f64,
    /// Poisson's ratio nu.
    pub poisson: f64,
    /// Normal contact force F (N).
    pub force: f64,
    /// Confining pressure p (Pa), when F was derived from it.
    pub pressure: Option<f64>,
    /// E* = E / (2 (1 - nu^2)) (Pa).
    pub e_star: f64,
    /// G* = G / (2 (2 - nu)), G = E / (2 (1 + nu)) (Pa).
    pub g_star: f64,
    /// Contact radius a = (3 F R* / (4 E*))^(1/3), R* = R/2 (m).
    pub contact_radius: f64,
    /// kn = 2 E* a (N/m).
    pub kn: f64,
    /// kt = 8 G* a (N/m).
    pub kt: f64,
}

/// Linearised Hertz-Mindlin stiffnesses of two identical spheres of radius `radius` (m)
/// pressed by the normal force `force` (N) (Johnson 1985, ch. 4 and 7; Mindlin 1949).
pub fn hertz_mindlin(radius: f64, young: f64, poisson: f64, force: f64) -> HertzMindlin {
    let e_star = young / (2.0 * (1.0 - poisson * poisson));
    let g = young / (2.0 * (1.0 + poisson));
    let g_star = g / (2.0 * (2.0 - poisson));
    let r_star = radius / 2.0;
    let a = (3.0 * force * r_star / (4.0 * e_star)).cbrt();
    HertzMindlin {
        young,
        poisson,
        force,
        pressure: None,
        e_star,
        g_star,
        contact_radius: a,
        kn: 2.0 * e_star * a,
        kt: 8.0 * g_star * a,
    }
}

/// Mean normal contact force F (N) of a regular lattice (coordination `z`, volume per sphere
/// `volume` (m^3), sphere radius `radius` (m)) under the isotropic pressure `pressure` (Pa):
/// F = 6 p V / (2 R Z) (see the module docs for the derivation).
pub fn contact_force_from_pressure(pressure: f64, volume: f64, radius: f64, z: usize) -> f64 {
    6.0 * pressure * volume / (2.0 * radius * z as f64)
}

/// Where the stiffnesses came from.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StiffnessSource {
    /// Non-dimensional rK only (kn = 1).
    Ratio,
    /// kn, kt (or kn, rK) given.
    Given,
    /// Linearised Hertz-Mindlin.
    HertzMindlin,
}

/// The physical side of a physical scene.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Physical {
    pub scales: Scales,
    /// Particle radius R (m).
    pub radius: f64,
    /// Particle mass m (kg).
    pub mass: f64,
    /// Particle density (kg/m^3), when given.
    pub density: Option<f64>,
    /// kn, kt (N/m); dn, dt (N s/m).
    pub kn: f64,
    pub kt: f64,
    pub dn: f64,
    pub dt: f64,
    pub hertz_mindlin: Option<HertzMindlin>,
}

/// The block of a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockSpec {
    pub cells: [usize; 3],
    pub boundary: [Boundary; 3],
    /// Allow reducing a periodic block to the fewest cells carrying the wanted k.
    pub reduce: bool,
}

impl BlockSpec {
    pub fn fully_periodic(&self) -> bool {
        self.boundary.iter().all(|b| *b == Boundary::Periodic)
    }
}

/// Wave vectors of the Bloch study.
#[derive(Debug, Clone, PartialEq)]
pub enum BlochPath {
    /// A path through named symmetry points, `points` per segment.
    Symmetry { names: Vec<String>, points: usize },
    /// A straight line from Gamma along `direction` with khat from `start` to `stop`.
    Line {
        direction: [f64; 3],
        start: f64,
        stop: f64,
        count: usize,
        log: bool,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct BlochStudy {
    pub path: BlochPath,
    pub all_roots: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ModesStudy {
    /// Target what (non-dimensional).
    pub target: f64,
    /// Window of Re what (non-dimensional), instead of nev.
    pub window: Option<(f64, f64)>,
    pub nev: usize,
    pub tol: f64,
    /// Only wave vectors along this direction are wanted (lets a periodic block shrink).
    pub direction: Option<[f64; 3]>,
    pub dense: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ValidateStudy {
    /// Relative mismatch below which a mode passes.
    pub tol: f64,
}

/// Which finite modes get VTK files.
#[derive(Debug, Clone, PartialEq)]
pub enum VtkSelection {
    /// The first N modes of the table (nearest the target).
    First(usize),
    /// These indices of the modes table.
    Indices(Vec<usize>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct VtkStudy {
    /// Finite modes to draw (None without a `[modes]` study).
    pub modes: Option<VtkSelection>,
    /// Named symmetry points whose six Bloch modes are drawn on a block of `bloch_cells`.
    pub bloch_points: Vec<String>,
    pub bloch_cells: [usize; 3],
    pub contacts: bool,
    pub encoding: Encoding,
    pub phase_frames: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlotsStudy {
    pub bloch: bool,
    pub modes: bool,
}

/// A checked scene.
#[derive(Debug, Clone)]
pub struct Scene {
    pub name: String,
    pub description: Option<String>,
    pub model: Model,
    pub stiffness_source: StiffnessSource,
    /// Present for physical scenes (particle radius given).
    pub physical: Option<Physical>,
    pub block: Option<BlockSpec>,
    pub bloch: Option<BlochStudy>,
    pub modes: Option<ModesStudy>,
    pub validate: Option<ValidateStudy>,
    pub vtk: Option<VtkStudy>,
    pub plots: Option<PlotsStudy>,
}

// ---------------------------------------------------------------------------------------------
// Locating keys in the text

/// The table header of a line (`[model.contact]` -> `model.contact`), if it is one.
fn header(line: &str) -> Option<String> {
    let t = line.split('#').next().unwrap_or("").trim();
    if t.starts_with("[[") {
        return Some(t.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    }
    if t.starts_with('[') && t.ends_with(']') {
        let inner = &t[1..t.len() - 1];
        let parts: Vec<String> = inner
            .split('.')
            .map(|s| s.trim().trim_matches('"').to_string())
            .collect();
        return Some(parts.join("."));
    }
    None
}

/// The key of a `key = value` line.
fn line_key(line: &str) -> Option<String> {
    let t = line.trim();
    if t.starts_with('#') || t.starts_with('[') {
        return None;
    }
    let (k, _) = t.split_once('=')?;
    let k = k.trim().trim_matches('"');
    if k.is_empty() {
        None
    } else {
        Some(k.to_string())
    }
}

/// 1-based line of `key` in `table` ("" for the top level), following inline tables and
/// dotted keys one level up when the table has no header of its own.
fn locate(src: &str, table: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, line) in src.lines().enumerate() {
        if let Some(h) = header(line) {
            current = h;
            continue;
        }
        if let Some(k) = line_key(line) {
            let full = if current.is_empty() {
                k.clone()
            } else {
                format!("{current}.{k}")
            };
            let want = if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            };
            if full == want {
                return Some(i + 1);
            }
        }
    }
    // an inline table or dotted key: the line of the enclosing key
    let (parent, last) = match table.rsplit_once('.') {
        Some((p, l)) => (p, l),
        None if !table.is_empty() => ("", table),
        None => return None,
    };
    let in_line = locate(src, parent, last)?;
    // prefer the exact line inside a multi-line inline table
    let lines: Vec<&str> = src.lines().collect();
    for (j, l) in lines.iter().enumerate().skip(in_line - 1) {
        if j > in_line + 20 {
            break;
        }
        let pat = key.to_string();
        if let Some(pos) = l.find(&pat) {
            let rest = l[pos + pat.len()..].trim_start();
            let before = l[..pos].chars().last();
            if rest.starts_with('=') && matches!(before, None | Some(' ' | '{' | ',' | '\t')) {
                return Some(j + 1);
            }
        }
    }
    Some(in_line)
}

/// The table in force at byte offset `pos`.
fn table_at(src: &str, pos: usize) -> String {
    let mut current = String::new();
    let mut off = 0;
    for line in src.split_inclusive('\n') {
        if off > pos {
            break;
        }
        if let Some(h) = header(line) {
            current = h;
        }
        off += line.len();
    }
    current
}

fn line_of(src: &str, pos: usize) -> usize {
    src[..pos.min(src.len())].matches('\n').count() + 1
}

struct Ctx<'a> {
    file: String,
    src: &'a str,
}

impl Ctx<'_> {
    /// An error about `table`.`key`.
    fn err(&self, table: &str, key: &str, msg: impl fmt::Display) -> SceneError {
        let dotted = if table.is_empty() {
            key.to_string()
        } else {
            format!("{table}.{key}")
        };
        SceneError {
            file: self.file.clone(),
            line: locate(self.src, table, key),
            key: Some(dotted),
            message: format!("`{key}` in {}: {msg}", show_table(table)),
        }
    }

    /// A contradiction between two keys of one table.
    fn clash(&self, table: &str, a: &str, b: &str, hint: &str) -> SceneError {
        let la = locate(self.src, table, a);
        let lb = locate(self.src, table, b);
        let line = match (la, lb) {
            (Some(x), Some(y)) => Some(x.max(y)),
            (x, y) => x.or(y),
        };
        let lines = match (la, lb) {
            (Some(x), Some(y)) => format!(" (lines {x} and {y})"),
            _ => String::new(),
        };
        SceneError {
            file: self.file.clone(),
            line,
            key: Some(format!("{table}.{b}")),
            message: format!(
                "`{a}` and `{b}` in {} contradict each other{lines}: {hint}",
                show_table(table)
            ),
        }
    }

    /// Finite check.
    fn finite(&self, table: &str, key: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(table, key, format!("must be a finite number, got {v}")))
        }
    }

    fn positive(&self, table: &str, key: &str, v: f64) -> Result<f64, SceneError> {
        let v = self.finite(table, key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(table, key, format!("must be > 0, got {v}")))
        }
    }

    fn nonneg(&self, table: &str, key: &str, v: f64) -> Result<f64, SceneError> {
        let v = self.finite(table, key, v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(table, key, format!("must be >= 0, got {v}")))
        }
    }

    fn count(&self, table: &str, key: &str, v: i64, min: i64) -> Result<usize, SceneError> {
        if v < min {
            return Err(self.err(table, key, format!("must be at least {min}, got {v}")));
        }
        Ok(v as usize)
    }

    /// A library error (named field) attributed to a key of `table`.
    fn lib(&self, table: &str, e: crate::Error) -> SceneError {
        let key = match &e {
            crate::Error::InvalidParameter { field, .. } | crate::Error::Parse { field, .. } => {
                Some(field.to_string())
            }
            _ => None,
        };
        match key {
            Some(k) if locate(self.src, table, &k).is_some() => self.err(table, &k, e),
            _ => SceneError {
                file: self.file.clone(),
                line: None,
                key: key.map(|k| format!("{table}.{k}")),
                message: format!("{}: {e}", show_table(table)),
            },
        }
    }
}

fn show_table(t: &str) -> String {
    if t.is_empty() {
        "the top-level table".into()
    } else {
        format!("[{t}]")
    }
}

fn direction(ctx: &Ctx, table: &str, key: &str, d: [f64; 3]) -> Result<[f64; 3], SceneError> {
    for v in d {
        ctx.finite(table, key, v)?;
    }
    if d.iter().all(|v| *v == 0.0) {
        return Err(ctx.err(table, key, "must not be the zero vector"));
    }
    Ok(d)
}

/// Turns a toml parse or type error into a [`SceneError`] with line, table and key.
fn toml_error(file: &str, src: &str, e: toml::de::Error) -> SceneError {
    let msg = e.message().trim().to_string();
    let pos = e.span().map(|s| s.start);
    let line = pos.map(|p| line_of(src, p));
    let mut table = pos.map(|p| table_at(src, p)).unwrap_or_default();
    if let Some(p) = pos {
        let start = src[..p].rfind('\n').map_or(0, |i| i + 1);
        let end = src[p..].find('\n').map_or(src.len(), |i| p + i);
        let line = &src[start..end];
        if header(line).is_some() {
            // the error is about the table itself: it lives in its parent
            table = table
                .rsplit_once('.')
                .map(|x| x.0.to_string())
                .unwrap_or_default();
        } else if let Some(k) = line_key(line) {
            // inside an inline table `key = { ... }` on this line
            let after = line.split_once('=').map(|x| x.1.trim_start()).unwrap_or("");
            if after.starts_with('{') && p > start + line.find('{').unwrap_or(0) {
                table = if table.is_empty() {
                    k
                } else {
                    format!("{table}.{k}")
                };
            }
        }
    }
    let in_table = show_table(&table);
    if let Some(rest) = msg.strip_prefix("unknown field `") {
        let key = rest.split('`').next().unwrap_or("").to_string();
        let expected = rest
            .split_once(", expected ")
            .map(|(_, e)| format!(" (expected {e})"))
            .unwrap_or_default();
        return SceneError {
            file: file.into(),
            line,
            key: Some(if table.is_empty() {
                key.clone()
            } else {
                format!("{table}.{key}")
            }),
            message: format!("unknown key `{key}` in {in_table}{expected}"),
        };
    }
    if let Some(rest) = msg.strip_prefix("missing field `") {
        let key = rest.split('`').next().unwrap_or("").to_string();
        return SceneError {
            file: file.into(),
            line,
            key: Some(key.clone()),
            message: format!("missing key `{key}` in {in_table}"),
        };
    }
    // a type error: name the key written on that line
    let key = pos.and_then(|p| {
        let start = src[..p].rfind('\n').map_or(0, |i| i + 1);
        let end = src[p..].find('\n').map_or(src.len(), |i| p + i);
        line_key(&src[start..end])
    });
    SceneError {
        file: file.into(),
        line,
        key: key.clone(),
        message: match key {
            Some(k) => format!("`{k}` in {in_table}: {msg}"),
            None => msg,
        },
    }
}

// ---------------------------------------------------------------------------------------------
// Parsing and checking

impl Scene {
    /// Reads and checks a scene file; the scene's default name is the file stem.
    pub fn from_file(path: &Path) -> Result<Self, SceneError> {
        let file = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|e| SceneError {
            file: file.clone(),
            line: None,
            key: None,
            message: format!("cannot read the scene: {e}"),
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into());
        Self::parse(&src, &file, &stem)
    }

    /// Parses and checks scene text; `file` names it in errors, `default_name` is the name
    /// used when the scene has no `name` key.
    pub fn parse(src: &str, file: &str, default_name: &str) -> Result<Self, SceneError> {
        let raw: RawScene = toml::from_str(src).map_err(|e| toml_error(file, src, e))?;
        let ctx = Ctx {
            file: file.to_string(),
            src,
        };
        check(&ctx, raw, default_name)
    }

    /// Whether the scene gives physical units (a particle radius).
    pub fn is_physical(&self) -> bool {
        self.physical.is_some()
    }
}

fn check(ctx: &Ctx, raw: RawScene, default_name: &str) -> Result<Scene, SceneError> {
    let name = match raw.name {
        Some(n) => {
            let ok = !n.is_empty()
                && n != "."
                && n != ".."
                && n.chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
            if !ok {
                return Err(ctx.err(
                    "",
                    "name",
                    format!(
                        "{n:?} must be a folder name of letters, digits, '-', '_' or '.' (it \
                         names output/<name>/)"
                    ),
                ));
            }
            n
        }
        None => default_name.to_string(),
    };
    let Some(rm) = raw.model else {
        return Err(SceneError {
            file: ctx.file.clone(),
            line: None,
            key: Some("model".into()),
            message: "missing table [model] (at least `lattice = \"fcc\"`)".into(),
        });
    };
    // lattice
    let lattice = match (&rm.lattice, &rm.normals) {
        (Some(_), Some(_)) => {
            return Err(ctx.clash(
                "model",
                "lattice",
                "normals",
                "give a named lattice or a list of contact normals",
            ))
        }
        (Some(l), None) => {
            let kind: LatticeKind = l.parse().map_err(|_| {
                ctx.err(
                    "model",
                    "lattice",
                    format!("{l:?} is not one of fcc, bcc, sc (or give `normals`)"),
                )
            })?;
            Lattice::new(kind).map_err(|e| ctx.lib("model", e))?
        }
        (None, Some(n)) => Lattice::from_normals(n.clone())
            .map_err(|e| ctx.err("model", "normals", e.to_string()))?,
        (None, None) => Lattice::fcc(),
    };
    let part = rm.particle.unwrap_or_default();
    let con = rm.contact.unwrap_or_default();
    let tp = "model.particle";
    let tc = "model.contact";
    let q = match part.q {
        Some(q) => ctx.positive(tp, "q", q)?,
        None => 0.4,
    };
    // physical particle?
    let physical_particle = match part.radius {
        Some(r) => {
            let r = ctx.positive(tp, "radius", r)?;
            let mass = match (part.mass, part.density) {
                (Some(_), Some(_)) => {
                    return Err(ctx.clash(tp, "mass", "density", "give the mass or the density"))
                }
                (Some(m), None) => ctx.positive(tp, "mass", m)?,
                (None, Some(d)) => Scales::sphere_mass(r, ctx.positive(tp, "density", d)?),
                (None, None) => {
                    return Err(ctx.err(
                        tp,
                        "radius",
                        "a physical particle needs `mass` [kg] or `density` [kg/m^3] as well",
                    ))
                }
            };
            Some((r, mass, part.density))
        }
        None => {
            for (k, v) in [("mass", part.mass), ("density", part.density)] {
                if v.is_some() {
                    return Err(ctx.err(
                        tp,
                        k,
                        "is physical: give the particle `radius` [m] too (or leave the scene \
                         non-dimensional)",
                    ));
                }
            }
            None
        }
    };
    // contact: stiffness
    let physical_keys = [
        ("kn", con.kn.is_some()),
        ("kt", con.kt.is_some()),
        ("dn", con.dn.is_some()),
        ("dt", con.dt.is_some()),
        ("hertz_mindlin", con.hertz_mindlin.is_some()),
    ];
    if physical_particle.is_none() {
        if let Some((k, _)) = physical_keys.iter().find(|(_, s)| *s) {
            return Err(ctx.err(
                tc,
                k,
                "is a physical contact parameter: give [model.particle] `radius` [m] and `mass` \
                 or `density` (or use the non-dimensional zeta, rk, rd)",
            ));
        }
    }
    if con.kt.is_some() && con.rk.is_some() {
        return Err(ctx.clash(tc, "kt", "rk", "give kt [N/m] or the ratio rk = kt/kn"));
    }
    if con.hertz_mindlin.is_some() {
        for k in ["kn", "kt", "rk"] {
            let given = match k {
                "kn" => con.kn.is_some(),
                "kt" => con.kt.is_some(),
                _ => con.rk.is_some(),
            };
            if given {
                return Err(ctx.clash(
                    tc,
                    "hertz_mindlin",
                    k,
                    "Hertz-Mindlin gives both kn and kt; drop one",
                ));
            }
        }
    }
    if con.zeta.is_some() && con.dn.is_some() {
        return Err(ctx.clash(
            tc,
            "zeta",
            "dn",
            "give the damping as zeta, rd or as dashpots dn, dt [N s/m]",
        ));
    }
    if con.rd.is_some() && con.dt.is_some() {
        return Err(ctx.clash(
            tc,
            "rd",
            "dt",
            "give the damping as zeta, rd or as dashpots dn, dt [N s/m]",
        ));
    }
    if con.zeta.is_some() && con.dt.is_some() {
        return Err(ctx.clash(tc, "zeta", "dt", "give zeta with rd, or dn with dt"));
    }
    if con.rd.is_some() && con.dn.is_some() {
        return Err(ctx.clash(tc, "dn", "rd", "give zeta with rd, or dn with dt"));
    }
    if con.dn.is_some() != con.dt.is_some() {
        let (have, miss) = if con.dn.is_some() {
            ("dn", "dt")
        } else {
            ("dt", "dn")
        };
        return Err(ctx.err(tc, have, format!("give `{miss}` [N s/m] with it")));
    }
    for (k, v) in [
        ("kn", con.kn),
        ("kt", con.kt),
        ("dn", con.dn),
        ("dt", con.dt),
        ("zeta", con.zeta),
        ("rk", con.rk),
        ("rd", con.rd),
    ] {
        if let Some(v) = v {
            if k == "kn" {
                ctx.positive(tc, k, v)?;
            } else {
                ctx.nonneg(tc, k, v)?;
            }
        }
    }
    let (law, physical, source) = match physical_particle {
        None => {
            let law = ContactLaw::nondimensional(
                con.zeta.unwrap_or(0.05),
                con.rk.unwrap_or(1.0),
                con.rd.unwrap_or(1.0),
            )
            .map_err(|e| ctx.lib(tc, e))?;
            (law, None, StiffnessSource::Ratio)
        }
        Some((radius, mass, density)) => {
            let (kn, kt, hm, source) = if let Some(h) = &con.hertz_mindlin {
                let th = "model.contact.hertz_mindlin";
                let young = ctx.positive(th, "young", h.young)?;
                let nu = ctx.finite(th, "poisson", h.poisson)?;
                if !(nu > -1.0 && nu <= 0.5) {
                    return Err(ctx.err(th, "poisson", format!("must be in (-1, 0.5], got {nu}")));
                }
                let (force, pressure) = match (h.force, h.pressure) {
                    (Some(_), Some(_)) => {
                        return Err(ctx.clash(
                            th,
                            "force",
                            "pressure",
                            "give the contact force [N] or the confining pressure [Pa]",
                        ))
                    }
                    (Some(f), None) => (ctx.positive(th, "force", f)?, None),
                    (None, Some(p)) => {
                        let p = ctx.positive(th, "pressure", p)?;
                        let v = lattice.volume_per_sphere().ok_or_else(|| {
                            ctx.err(
                                th,
                                "pressure",
                                "needs a named lattice (fcc, bcc, sc) for the volume per sphere; \
                                 give the contact `force` [N] instead",
                            )
                        })?;
                        let vol = v * radius.powi(3);
                        (
                            contact_force_from_pressure(p, vol, radius, lattice.coordination()),
                            Some(p),
                        )
                    }
                    (None, None) => {
                        return Err(ctx.err(
                            tc,
                            "hertz_mindlin",
                            "needs `force` [N] or `pressure` [Pa]",
                        ))
                    }
                };
                let mut hm = hertz_mindlin(radius, young, nu, force);
                hm.pressure = pressure;
                (hm.kn, hm.kt, Some(hm), StiffnessSource::HertzMindlin)
            } else {
                let Some(kn) = con.kn else {
                    return Err(ctx.err(
                        tp,
                        "radius",
                        "a physical scene needs the normal stiffness: give [model.contact] `kn` \
                         [N/m] or [model.contact.hertz_mindlin]",
                    ));
                };
                let kt = match (con.kt, con.rk) {
                    (Some(kt), _) => kt,
                    (None, Some(rk)) => rk * kn,
                    (None, None) => kn,
                };
                (kn, kt, None, StiffnessSource::Given)
            };
            let (dn, dt) = match (con.dn, con.dt) {
                (Some(dn), Some(dt)) => (dn, dt),
                _ => {
                    let zeta = con.zeta.unwrap_or(0.05);
                    let rd = con.rd.unwrap_or(1.0);
                    let dn = 2.0 * zeta * (kn * mass).sqrt();
                    (dn, rd * dn)
                }
            };
            let law = ContactLaw::physical(kn, kt, dn, dt, mass).map_err(|e| ctx.lib(tc, e))?;
            let scales = Scales::new(radius, mass, kn).map_err(|e| ctx.lib(tp, e))?;
            (
                law,
                Some(Physical {
                    scales,
                    radius,
                    mass,
                    density,
                    kn,
                    kt,
                    dn,
                    dt,
                    hertz_mindlin: hm,
                }),
                source,
            )
        }
    };
    let model = Model::new(lattice, law, q).map_err(|e| ctx.lib(tp, e))?;

    // block
    let block = match raw.block {
        None => None,
        Some(b) => {
            let tb = "block";
            if model.lattice.cubic_cell_edge().is_none() {
                return Err(ctx.err(
                    tb,
                    "cells",
                    "finite blocks need a named cubic lattice (fcc, bcc, sc), not a normal list",
                ));
            }
            let bad_cells = || {
                ctx.err(
                    tb,
                    "cells",
                    "expected N or [NX, NY, NZ] with whole numbers >= 1",
                )
            };
            let cells = match &b.cells {
                toml::Value::Integer(n) => {
                    let n = ctx.count(tb, "cells", *n, 1)?;
                    [n, n, n]
                }
                toml::Value::Array(a) if a.len() == 3 => {
                    let mut c = [0usize; 3];
                    for (i, v) in a.iter().enumerate() {
                        let n = v.as_integer().ok_or_else(bad_cells)?;
                        c[i] = ctx.count(tb, "cells", n, 1)?;
                    }
                    c
                }
                _ => return Err(bad_cells()),
            };
            let bad_boundary = || {
                ctx.err(
                    tb,
                    "boundary",
                    "expected \"periodic\", \"free\" or a list of three of them (x, y, z)",
                )
            };
            let one = |v: &toml::Value| -> Result<Boundary, SceneError> {
                let s = v.as_str().ok_or_else(bad_boundary)?;
                match s {
                    "periodic" => Ok(Boundary::Periodic),
                    "free" => Ok(Boundary::Free),
                    _ => Err(ctx.err(
                        tb,
                        "boundary",
                        format!("{s:?} is not \"periodic\" or \"free\""),
                    )),
                }
            };
            let boundary = match &b.boundary {
                None => [Boundary::Periodic; 3],
                Some(toml::Value::Array(a)) if a.len() == 3 => {
                    [one(&a[0])?, one(&a[1])?, one(&a[2])?]
                }
                Some(v @ toml::Value::String(_)) => [one(v)?; 3],
                Some(_) => return Err(bad_boundary()),
            };
            Some(BlockSpec {
                cells,
                boundary,
                reduce: b.reduce.unwrap_or(true),
            })
        }
    };

    // bloch
    let bloch = match raw.bloch {
        None => None,
        Some(b) => {
            let t = "bloch";
            let line_keys = [
                ("direction", b.direction.is_some()),
                ("khat", b.khat.is_some()),
                ("k_per_m", b.k_per_m.is_some()),
                ("count", b.count.is_some()),
                ("spacing", b.spacing.is_some()),
            ];
            let path = if let Some(p) = &b.path {
                if let Some((k, _)) = line_keys.iter().find(|(_, s)| *s) {
                    return Err(ctx.clash(
                        t,
                        "path",
                        k,
                        "give a symmetry `path` (with `points`) or a straight line (`direction`, \
                         `khat` or `k_per_m`, `count`, `spacing`)",
                    ));
                }
                let names: Vec<String> = match p {
                    toml::Value::String(s) => s.split('-').map(|x| x.trim().to_string()).collect(),
                    toml::Value::Array(a) => a
                        .iter()
                        .map(|v| v.as_str().map(str::to_string))
                        .collect::<Option<Vec<_>>>()
                        .ok_or_else(|| {
                            ctx.err(t, "path", "expected \"G-X-W\" or a list of point names")
                        })?,
                    _ => {
                        return Err(ctx.err(
                            t,
                            "path",
                            "expected \"G-X-W\" or a list of point names",
                        ))
                    }
                };
                if names.len() < 2 {
                    return Err(ctx.err(
                        t,
                        "path",
                        "give at least two symmetry points, e.g. \"G-X\"",
                    ));
                }
                for n in &names {
                    model
                        .lattice
                        .symmetry_point(n)
                        .map_err(|e| ctx.err(t, "path", e.to_string()))?;
                }
                let points = match b.points {
                    Some(p) => ctx.count(t, "points", p, 1)?,
                    None => 50,
                };
                BlochPath::Symmetry { names, points }
            } else {
                if b.points.is_some() {
                    return Err(ctx.err(
                        t,
                        "points",
                        "belongs to a symmetry `path`; a straight line uses `count`",
                    ));
                }
                let dir = match b.direction {
                    Some(d) => direction(ctx, t, "direction", d)?,
                    None => [0.0, 0.0, 1.0],
                };
                let (key, range) = match (b.khat, b.k_per_m) {
                    (Some(_), Some(_)) => {
                        return Err(ctx.clash(
                            t,
                            "khat",
                            "k_per_m",
                            "give the range in khat or in 1/m",
                        ))
                    }
                    (Some(r), None) => ("khat", r),
                    (None, Some(r)) => {
                        let Some(ph) = &physical else {
                            return Err(ctx.err(
                                t,
                                "k_per_m",
                                "needs a physical scene (particle radius); use `khat`",
                            ));
                        };
                        let kh = |k: f64| crate::model::units::khat_from_rk(k * ph.radius);
                        ("k_per_m", [kh(r[0]), kh(r[1])])
                    }
                    (None, None) => {
                        return Err(SceneError {
                            file: ctx.file.clone(),
                            line: locate(ctx.src, "", "bloch").or_else(|| {
                                ctx.src
                                    .lines()
                                    .position(|l| header(l).as_deref() == Some("bloch"))
                                    .map(|i| i + 1)
                            }),
                            key: Some("bloch".into()),
                            message: "[bloch] needs a `path` (e.g. \"G-X-W-L-G-K\") or a range \
                                      `khat = [start, stop]` (or `k_per_m`)"
                                .into(),
                        })
                    }
                };
                for v in range {
                    ctx.finite(t, key, v)?;
                }
                let count = match b.count {
                    Some(c) => ctx.count(t, "count", c, 1)?,
                    None => 100,
                };
                if count > 1 && range[0] >= range[1] {
                    return Err(ctx.err(
                        t,
                        key,
                        format!("start {} must be below stop {}", range[0], range[1]),
                    ));
                }
                if range[0] < 0.0 {
                    return Err(ctx.err(t, key, "must be >= 0 (the direction gives the sign)"));
                }
                let log = match b.spacing.as_deref() {
                    None | Some("linear") => false,
                    Some("log") => {
                        if range[0] <= 0.0 {
                            return Err(ctx.err(t, key, "log spacing needs start > 0"));
                        }
                        true
                    }
                    Some(s) => {
                        return Err(ctx.err(
                            t,
                            "spacing",
                            format!("{s:?} is not \"linear\" or \"log\""),
                        ))
                    }
                };
                BlochPath::Line {
                    direction: dir,
                    start: range[0],
                    stop: range[1],
                    count,
                    log,
                }
            };
            Some(BlochStudy {
                path,
                all_roots: b.all_roots.unwrap_or(false),
            })
        }
    };

    // modes
    let modes = match raw.modes {
        None => None,
        Some(m) => {
            let t = "modes";
            if block.is_none() {
                return Err(SceneError {
                    file: ctx.file.clone(),
                    line: ctx
                        .src
                        .lines()
                        .position(|l| header(l).as_deref() == Some("modes"))
                        .map(|i| i + 1),
                    key: Some("modes".into()),
                    message: "[modes] needs a [block] (cells, boundary)".into(),
                });
            }
            let to_hat = |key: &str, f: f64| -> Result<f64, SceneError> {
                let ph = physical.as_ref().ok_or_else(|| {
                    ctx.err(
                        t,
                        key,
                        "is in Hz and needs a physical scene; use the non-dimensional key",
                    )
                })?;
                Ok(ph.scales.omega_hat(2.0 * std::f64::consts::PI * f))
            };
            let target = match (m.target, m.target_hz) {
                (Some(_), Some(_)) => {
                    return Err(ctx.clash(t, "target", "target_hz", "give one target"))
                }
                (Some(w), None) => Some(ctx.finite(t, "target", w)?),
                (None, Some(f)) => Some(to_hat("target_hz", ctx.finite(t, "target_hz", f)?)?),
                (None, None) => None,
            };
            let window = match (m.window, m.window_hz) {
                (Some(_), Some(_)) => {
                    return Err(ctx.clash(t, "window", "window_hz", "give one window"))
                }
                (Some(w), None) => Some(("window", w, [w[0], w[1]])),
                (None, Some(w)) => Some((
                    "window_hz",
                    w,
                    [to_hat("window_hz", w[0])?, to_hat("window_hz", w[1])?],
                )),
                (None, None) => None,
            };
            let window = match window {
                None => None,
                Some((key, raw, hat)) => {
                    ctx.finite(t, key, raw[0])?;
                    ctx.finite(t, key, raw[1])?;
                    if raw[0] >= raw[1] {
                        return Err(ctx.err(
                            t,
                            key,
                            format!("[{}, {}] is empty (need A < B)", raw[0], raw[1]),
                        ));
                    }
                    if m.nev.is_some() {
                        return Err(ctx.clash(t, key, "nev", "a window returns every mode in it"));
                    }
                    Some((hat[0], hat[1]))
                }
            };
            let target = match (target, window) {
                (Some(t), _) => t,
                (None, Some((a, b))) => 0.5 * (a + b),
                (None, None) => {
                    return Err(SceneError {
                        file: ctx.file.clone(),
                        line: ctx
                            .src
                            .lines()
                            .position(|l| header(l).as_deref() == Some("modes"))
                            .map(|i| i + 1),
                        key: Some("modes.target".into()),
                        message: "[modes] needs `target` (what) or `target_hz`, or a `window`"
                            .into(),
                    })
                }
            };
            let nev = match m.nev {
                Some(n) => ctx.count(t, "nev", n, 1)?,
                None => 20,
            };
            let tol = match m.tol {
                Some(v) => {
                    let v = ctx.positive(t, "tol", v)?;
                    if v >= 1.0 {
                        return Err(ctx.err(t, "tol", format!("must be in (0, 1), got {v}")));
                    }
                    v
                }
                None => 1e-10,
            };
            let dir = m
                .direction
                .map(|d| direction(ctx, t, "direction", d))
                .transpose()?;
            if dir.is_some() && !block.as_ref().is_some_and(|b| b.fully_periodic()) {
                return Err(ctx.err(
                    t,
                    "direction",
                    "selects wave vectors, which only a fully periodic [block] has",
                ));
            }
            Some(ModesStudy {
                target,
                window,
                nev,
                tol,
                direction: dir,
                dense: m.dense.unwrap_or(false),
            })
        }
    };

    let header_line = |name: &str| {
        ctx.src
            .lines()
            .position(|l| header(l).as_deref() == Some(name))
            .map(|i| i + 1)
    };
    let needs = |study: &str, what: &str| SceneError {
        file: ctx.file.clone(),
        line: header_line(study),
        key: Some(study.into()),
        message: format!("[{study}] {what}"),
    };

    // validate
    let validate = match raw.validate {
        None => None,
        Some(v) => {
            if modes.is_none() {
                return Err(needs(
                    "validate",
                    "compares finite modes with Bloch waves: it needs a [modes] study",
                ));
            }
            if !block.as_ref().is_some_and(|b| b.fully_periodic()) {
                return Err(needs(
                    "validate",
                    "needs a fully periodic [block] (boundary = \"periodic\"): only then are the \
                     finite modes Bloch waves",
                ));
            }
            let tol = match v.tol {
                Some(x) => ctx.positive("validate", "tol", x)?,
                None => 1e-9,
            };
            Some(ValidateStudy { tol })
        }
    };

    // vtk
    let vtk = match raw.vtk {
        None => None,
        Some(v) => {
            let t = "vtk";
            let bloch_points = v.bloch_points.clone().unwrap_or_default();
            for n in &bloch_points {
                if model.lattice.cubic_cell_edge().is_none() {
                    return Err(ctx.err(t, "bloch_points", "need a named lattice (fcc, bcc, sc)"));
                }
                model
                    .lattice
                    .symmetry_point(n)
                    .map_err(|e| ctx.err(t, "bloch_points", e.to_string()))?;
            }
            if v.bloch_points.is_some() && bloch_points.is_empty() {
                return Err(ctx.err(t, "bloch_points", "the list is empty"));
            }
            if modes.is_none() && bloch_points.is_empty() {
                return Err(needs(
                    "vtk",
                    "writes finite mode shapes (needs a [modes] study) or Bloch modes at \
                     `bloch_points`: give one of them",
                ));
            }
            if modes.is_none() && v.modes.is_some() {
                return Err(ctx.err(t, "modes", "selects finite modes: it needs a [modes] study"));
            }
            let bad = || ctx.err(t, "modes", "expected a count N or a list of mode indices");
            let sel = match &v.modes {
                None if modes.is_none() => None,
                None => Some(VtkSelection::First(4)),
                Some(toml::Value::Integer(n)) => {
                    Some(VtkSelection::First(ctx.count(t, "modes", *n, 1)?))
                }
                Some(toml::Value::Array(a)) => {
                    let mut idx = Vec::new();
                    for x in a {
                        let i = x.as_integer().ok_or_else(bad)?;
                        idx.push(ctx.count(t, "modes", i, 0)?);
                    }
                    if idx.is_empty() {
                        return Err(ctx.err(t, "modes", "the list is empty"));
                    }
                    Some(VtkSelection::Indices(idx))
                }
                Some(_) => return Err(bad()),
            };
            let bad_cells = || {
                ctx.err(
                    t,
                    "bloch_cells",
                    "expected N or [NX, NY, NZ] with whole numbers from 1 to 100",
                )
            };
            let cell = |v: &toml::Value| -> Result<usize, SceneError> {
                match v.as_integer() {
                    Some(n) if (1..=100).contains(&n) => Ok(n as usize),
                    _ => Err(bad_cells()),
                }
            };
            let bloch_cells = match &v.bloch_cells {
                None => [4, 4, 4],
                Some(x @ toml::Value::Integer(_)) => [cell(x)?; 3],
                Some(toml::Value::Array(a)) if a.len() == 3 => {
                    [cell(&a[0])?, cell(&a[1])?, cell(&a[2])?]
                }
                Some(_) => return Err(bad_cells()),
            };
            let encoding = match v.encoding.as_deref() {
                None => Encoding::Raw,
                Some(s) => s.parse().map_err(|_| {
                    ctx.err(t, "encoding", format!("{s:?} is not \"raw\" or \"base64\""))
                })?,
            };
            let phase_frames = match v.phase_frames {
                Some(n) => ctx.count(t, "phase_frames", n, 0)?,
                None => 0,
            };
            Some(VtkStudy {
                modes: sel,
                bloch_points,
                bloch_cells,
                contacts: v.contacts.unwrap_or(true),
                encoding,
                phase_frames,
            })
        }
    };

    // plots
    let plots = match raw.plots {
        None => None,
        Some(p) => {
            if p.bloch == Some(true) && bloch.is_none() {
                return Err(ctx.err("plots", "bloch", "needs a [bloch] study"));
            }
            if p.modes == Some(true) && modes.is_none() {
                return Err(ctx.err("plots", "modes", "needs a [modes] study"));
            }
            Some(PlotsStudy {
                bloch: p.bloch.unwrap_or(bloch.is_some()),
                modes: p.modes.unwrap_or(modes.is_some()),
            })
        }
    };

    Ok(Scene {
        name,
        description: raw.description,
        model,
        stiffness_source: source,
        physical,
        block,
        bloch,
        modes,
        validate,
        vtk,
        plots,
    })
}

// ---------------------------------------------------------------------------------------------
// Planning helpers

/// The smallest cells (n_x, n_y, n_z), each dividing the block's, whose periodic block still
/// carries every wave vector of `targets` (R k). A periodic block of N_i cells of edge a allows
/// k_i = 2 pi m_i / (N_i a); k_i is carried by n_i cells when k_i n_i a / (2 pi) is an integer,
/// so the fewest cells are n_i = N_i / gcd(N_i, m_i), combined over all targets by the least
/// common multiple. Targets that the block does not allow are ignored (they cannot be carried).
pub fn minimal_cells(cells: [usize; 3], edge: f64, targets: &[[f64; 3]]) -> [usize; 3] {
    let mut out = [1usize; 3];
    for k in targets {
        for i in 0..3 {
            let m = k[i] * cells[i] as f64 * edge / (2.0 * std::f64::consts::PI);
            let mr = m.round();
            if (m - mr).abs() > 1e-6 * m.abs().max(1.0) {
                continue;
            }
            let mi = (mr as i64).unsigned_abs() as usize % cells[i];
            let n = cells[i] / gcd(cells[i], mi);
            out[i] = lcm(out[i], n);
        }
    }
    out
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

fn lcm(a: usize, b: usize) -> usize {
    a / gcd(a, b) * b
}

/// The wave vectors k = 2 pi (i/(Nx a), j/(Ny a), l/(Nz a)) with integer i, j, l in
/// (-N/2, N/2] that are parallel to `dir` (k = 0 included).
pub fn allowed_along(cells: [usize; 3], edge: f64, dir: [f64; 3]) -> Vec<[f64; 3]> {
    let d = crate::bloch::branches::unit(dir);
    let tau = 2.0 * std::f64::consts::PI;
    let range = |n: usize| {
        let n = n as i64;
        (-(n - 1) / 2)..=(n / 2)
    };
    let mut out = Vec::new();
    for i in range(cells[0]) {
        for j in range(cells[1]) {
            for l in range(cells[2]) {
                let k = [
                    tau * i as f64 / (cells[0] as f64 * edge),
                    tau * j as f64 / (cells[1] as f64 * edge),
                    tau * l as f64 / (cells[2] as f64 * edge),
                ];
                let kn = crate::model::lattice_norm(k);
                let c = [
                    k[1] * d[2] - k[2] * d[1],
                    k[2] * d[0] - k[0] * d[2],
                    k[0] * d[1] - k[1] * d[0],
                ];
                if crate::model::lattice_norm(c) <= 1e-9 * kn.max(1.0) {
                    out.push(k);
                }
            }
        }
    }
    out
}

/// A memory estimate for a finite block, bytes, before anything is built.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MemoryEstimate {
    pub spheres: usize,
    pub contacts: usize,
    pub dof: usize,
    /// Stored entries of the shared K/D pattern: 36 (spheres + 2 contacts).
    pub nnz: usize,
    /// Estimated entries of the sparse LU factors with their workspace: 80 n^(4/3).
    pub lu_nnz: f64,
    /// Krylov basis columns (2n complex each for the QEP linearisation).
    pub basis_columns: usize,
    pub bytes: f64,
}

/// Estimates the memory of assembling and solving a block of S spheres with C contacts and
/// n = 6 S degrees of freedom, in bytes:
///
/// bytes = 8 MB + 48 nnz + 24 c_LU n^(4/3) + 32 n b (+ 64 (2n)^2 on the dense path)
///
/// - K/D pattern: nnz = 36 (S + 2 C) entries of 8-byte K, D and row index, doubled during
///   assembly (48 bytes per entry);
/// - sparse LU of the complex n x n Q(s): the fill of a 3-D graph under nested dissection
///   grows as n^(4/3) (the top separator of a cube of S spheres has ~S^(2/3) of them); the
///   constant c_LU = [`LU_FILL`] entries (16-byte value + 8-byte index) includes the
///   factorisation's workspace and is calibrated on the peak resident memory of
///   `grainwave modes` (multifrontal LU, nev 20) for periodic FCC blocks of 4^3, 6^3 and 8^3
///   cells: 52, 195 and 494 MB measured; 55, 224 and 655 MB estimated (on the safe side);
/// - Krylov basis: b columns of 2n complex numbers (b = `basis`);
/// - dense path: four (2n)^2 complex companion matrices;
/// - 8 MB for the program itself.
pub fn estimate_memory(
    lattice: &Lattice,
    cells: [usize; 3],
    boundary: [Boundary; 3],
    basis: usize,
    dense: bool,
) -> MemoryEstimate {
    let per_cell = match lattice.kind() {
        LatticeKind::Fcc => 4.0,
        LatticeKind::Bcc => 2.0,
        _ => 1.0,
    };
    let s = cells.iter().map(|&c| c as f64).product::<f64>() * per_cell;
    // contacts: Z/2 per sphere, less the cut ones on free faces (upper bound: all)
    let _ = boundary;
    let c = s * lattice.coordination() as f64 / 2.0;
    let n = 6.0 * s;
    let nnz = 36.0 * (s + 2.0 * c);
    let lu_nnz = LU_FILL * n.powf(4.0 / 3.0);
    let mut bytes = 8e6 + nnz * 24.0 * 2.0 + lu_nnz * 24.0 + basis as f64 * 2.0 * n * 16.0;
    if dense {
        bytes += 4.0 * (2.0 * n) * (2.0 * n) * 16.0;
    }
    MemoryEstimate {
        spheres: s as usize,
        contacts: c as usize,
        dof: n as usize,
        nnz: nnz as usize,
        lu_nnz,
        basis_columns: basis,
        bytes,
    }
}

/// c_LU of [`estimate_memory`]: LU entries (with workspace) per n^(4/3).
pub const LU_FILL: f64 = 80.0;

/// MemAvailable of /proc/meminfo, bytes (None where it cannot be read).
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hertz_mindlin_ratio_and_values() {
        for nu in [0.0, 0.22, 0.3, 0.5] {
            let h = hertz_mindlin(1e-4, 70e9, nu, 1e-3);
            let want = 2.0 * (1.0 - nu) / (2.0 - nu);
            assert!((h.kt / h.kn - want).abs() < 1e-14, "nu {nu}");
        }
        // kn = 2 E* a with a^3 = 3 F R* / (4 E*) = 3 F R / (8 E*): kn^3 = 3 E*^2 F R
        let h = hertz_mindlin(2e-3, 1e9, 0.25, 5.0);
        let es = 1e9 / (2.0 * (1.0 - 0.0625));
        let want = (3.0 * es * es * 5.0 * 2e-3_f64).cbrt();
        assert!((h.kn - want).abs() < 1e-12 * want);
    }

    #[test]
    fn pressure_to_force_fcc() {
        let l = Lattice::fcc();
        let r = 1e-4;
        let v = l.volume_per_sphere().unwrap() * r * r * r;
        let f = contact_force_from_pressure(1e5, v, r, 12);
        assert!((f - 2f64.sqrt() * 1e5 * r * r).abs() < 1e-15);
    }

    #[test]
    fn minimal_cells_for_001() {
        let a = 2.0;
        let ks = allowed_along([4, 4, 4], a, [0.0, 0.0, 1.0]);
        assert_eq!(ks.len(), 4);
        assert_eq!(minimal_cells([4, 4, 4], a, &ks), [1, 1, 4]);
        let ks = allowed_along([4, 6, 3], a, [1.0, 1.0, 0.0]);
        // k along [110] allowed by 4 x 6: i/4 = j/6 -> (0,0) and (1/2, 1/2)... i = 2, j = 3
        assert_eq!(minimal_cells([4, 6, 3], a, &ks), [2, 2, 1]);
        assert_eq!(minimal_cells([3, 3, 3], a, &[[0.0; 3]]), [1, 1, 1]);
    }

    #[test]
    fn locate_finds_keys() {
        let src = "name = \"x\"\n[model]\nlattice = \"fcc\"\n[model.contact]\nzeta = 0.1\n\
                   hertz_mindlin = { young = 1e9, poisson = 0.2 }\n";
        assert_eq!(locate(src, "", "name"), Some(1));
        assert_eq!(locate(src, "model", "lattice"), Some(3));
        assert_eq!(locate(src, "model.contact", "zeta"), Some(5));
        assert_eq!(locate(src, "model.contact.hertz_mindlin", "young"), Some(6));
        assert_eq!(locate(src, "model.contact", "rd"), None);
    }
}
