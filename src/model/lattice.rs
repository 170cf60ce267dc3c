//! Lattice geometry: the contact normals of a sphere (Section 4, Figure 2), the cubic cell and the
//! named symmetry points of the first Brillouin zone.
//!
//! Lengths are in units of the particle radius R; wave vectors in units of 1/R (i.e. the value
//! stored is R k). The type carries a basis (sphere positions in the primitive cell) so that
//! multi-sphere cells (HCP, diamond: 6P x 6P Bloch matrices) can be added; the Bloch matrices
//! are built today for the one-sphere (Bravais) lattices FCC, BCC, SC and custom normal lists.

use crate::error::{Error, Result};
use std::f64::consts::PI;
use std::fmt;

/// The lattices grainwave knows by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LatticeKind {
    /// Face-centred cubic, coordination number Z = 12.
    Fcc,
    /// Body-centred cubic, Z = 8.
    Bcc,
    /// Simple cubic, Z = 6.
    Sc,
    /// A user's list of contact normals.
    Custom,
}

impl fmt::Display for LatticeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LatticeKind::Fcc => "fcc",
            LatticeKind::Bcc => "bcc",
            LatticeKind::Sc => "sc",
            LatticeKind::Custom => "custom",
        })
    }
}

impl std::str::FromStr for LatticeKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "fcc" => Ok(LatticeKind::Fcc),
            "bcc" => Ok(LatticeKind::Bcc),
            "sc" => Ok(LatticeKind::Sc),
            _ => Err(Error::invalid("lattice", s, "expected one of fcc, bcc, sc")),
        }
    }
}

/// A named point of the first Brillouin zone, as R k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SymmetryPoint {
    pub name: &'static str,
    pub rk: [f64; 3],
}

/// A lattice of equal spheres of radius R = 1 in contact.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    kind: LatticeKind,
    /// Unit contact normals n^c of one sphere, closed under n -> -n.
    normals: Vec<[f64; 3]>,
    /// Sphere positions in the primitive cell (units of R). One entry for Bravais lattices.
    basis: Vec<[f64; 3]>,
    /// One normal of each +n/-n pair (derived from `normals`, cached: the Bloch matrices use
    /// it at every wave vector).
    pairs: Vec<[f64; 3]>,
}

/// Tolerance for "unit length" and "n and -n both present" in user normal lists.
const NORMAL_TOL: f64 = 1e-9;

impl Lattice {
    /// The lattice of a known kind (not `Custom`).
    pub fn new(kind: LatticeKind) -> Result<Self> {
        match kind {
            LatticeKind::Fcc => Ok(Self::fcc()),
            LatticeKind::Bcc => Ok(Self::bcc()),
            LatticeKind::Sc => Ok(Self::sc()),
            LatticeKind::Custom => Err(Error::invalid(
                "lattice",
                "custom",
                "a custom lattice needs a list of normals (use Lattice::from_normals)",
            )),
        }
    }

    /// FCC: the 12 normals (+-1, +-1, 0)/sqrt(2) and permutations.
    pub fn fcc() -> Self {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let mut normals = Vec::with_capacity(12);
        for &(a, b) in &[(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            normals.push([a * h, b * h, 0.0]);
            normals.push([a * h, 0.0, b * h]);
            normals.push([0.0, a * h, b * h]);
        }
        Self::with_pairs(LatticeKind::Fcc, normals)
    }

    /// BCC: the 8 normals (+-1, +-1, +-1)/sqrt(3).
    pub fn bcc() -> Self {
        let t = 1.0 / 3f64.sqrt();
        let mut normals = Vec::with_capacity(8);
        for &a in &[1.0, -1.0] {
            for &b in &[1.0, -1.0] {
                for &c in &[1.0, -1.0] {
                    normals.push([a * t, b * t, c * t]);
                }
            }
        }
        Self::with_pairs(LatticeKind::Bcc, normals)
    }

    /// Simple cubic: the 6 normals +-e_x, +-e_y, +-e_z.
    pub fn sc() -> Self {
        let mut normals = Vec::with_capacity(6);
        for i in 0..3 {
            for &s in &[1.0, -1.0] {
                let mut n = [0.0; 3];
                n[i] = s;
                normals.push(n);
            }
        }
        Self::with_pairs(LatticeKind::Sc, normals)
    }

    /// A user's list of contact normals. Each must be a unit vector (to 1e-9) and the list must
    /// be closed under n -> -n, so that the Bloch matrices are Hermitian (Section 4). The
    /// normals are renormalised to unit length exactly.
    pub fn from_normals(normals: Vec<[f64; 3]>) -> Result<Self> {
        if normals.is_empty() {
            return Err(Error::InvalidNormals("the list is empty".into()));
        }
        let mut unit = Vec::with_capacity(normals.len());
        for (i, n) in normals.iter().enumerate() {
            if n.iter().any(|v| !v.is_finite()) {
                return Err(Error::InvalidNormals(format!(
                    "normal {} {:?} is not finite",
                    i + 1,
                    n
                )));
            }
            let len = norm3(*n);
            if len == 0.0 {
                return Err(Error::InvalidNormals(format!(
                    "normal {} is the zero vector",
                    i + 1
                )));
            }
            if (len - 1.0).abs() > NORMAL_TOL {
                return Err(Error::InvalidNormals(format!(
                    "normal {} {:?} has length {len}, not 1",
                    i + 1,
                    n
                )));
            }
            unit.push([n[0] / len, n[1] / len, n[2] / len]);
        }
        for (i, n) in unit.iter().enumerate() {
            let found = unit
                .iter()
                .any(|m| (0..3).all(|j| (m[j] + n[j]).abs() <= NORMAL_TOL));
            if !found {
                return Err(Error::InvalidNormals(format!(
                    "normal {} {:?} has no opposite -n in the list (contacts come in pairs)",
                    i + 1,
                    n
                )));
            }
            if unit[..i]
                .iter()
                .any(|m| (0..3).all(|j| (m[j] - n[j]).abs() <= NORMAL_TOL))
            {
                return Err(Error::InvalidNormals(format!(
                    "normal {} {:?} is listed twice",
                    i + 1,
                    n
                )));
            }
        }
        Ok(Self::with_pairs(LatticeKind::Custom, unit))
    }

    /// Reads normals from a text file: one normal per line as three numbers separated by
    /// spaces or commas; blank lines and text after `#` are ignored.
    pub fn from_normals_file(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut normals = Vec::new();
        for (lineno, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let parts: Vec<&str> = line
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .collect();
            let bad = |reason: &str| Error::Parse {
                field: "normals",
                input: format!("{}:{}: {line}", path.display(), lineno + 1),
                reason: reason.into(),
            };
            if parts.len() != 3 {
                return Err(bad("expected three numbers x y z"));
            }
            let mut n = [0.0; 3];
            for (j, p) in parts.iter().enumerate() {
                n[j] = p.parse().map_err(|_| bad("not a number"))?;
            }
            normals.push(n);
        }
        Self::from_normals(normals).map_err(|e| match e {
            Error::InvalidNormals(msg) => {
                Error::InvalidNormals(format!("{}: {msg}", path.display()))
            }
            other => other,
        })
    }

    pub fn kind(&self) -> LatticeKind {
        self.kind
    }

    /// All contact normals (Z of them).
    pub fn normals(&self) -> &[[f64; 3]] {
        &self.normals
    }

    /// Coordination number Z.
    pub fn coordination(&self) -> usize {
        self.normals.len()
    }

    /// Spheres per primitive cell.
    pub fn basis(&self) -> &[[f64; 3]] {
        &self.basis
    }

    /// One representative of each +n/-n pair: the one whose first non-zero component is
    /// positive. The Bloch matrices are sums over these pairs (Hermitian by construction).
    pub fn pair_normals(&self) -> Vec<[f64; 3]> {
        self.pairs.clone()
    }

    /// [`Lattice::pair_normals`] without the copy (the Bloch matrices' hot path).
    pub fn pair_normal_slice(&self) -> &[[f64; 3]] {
        &self.pairs
    }

    fn with_pairs(kind: LatticeKind, normals: Vec<[f64; 3]>) -> Self {
        let pairs = normals
            .iter()
            .copied()
            .filter(|n| {
                let first = n
                    .iter()
                    .copied()
                    .find(|v| v.abs() > NORMAL_TOL)
                    .unwrap_or(0.0);
                first > 0.0
            })
            .collect();
        Self {
            kind,
            normals,
            basis: vec![[0.0; 3]],
            pairs,
        }
    }

    /// Edge a of the conventional cubic cell in units of R (nearest neighbours touch: 2R).
    pub fn cubic_cell_edge(&self) -> Option<f64> {
        match self.kind {
            LatticeKind::Fcc => Some(2.0 * 2f64.sqrt()),
            LatticeKind::Bcc => Some(4.0 / 3f64.sqrt()),
            LatticeKind::Sc => Some(2.0),
            LatticeKind::Custom => None,
        }
    }

    /// Volume per sphere in units of R^3 (for densities and continuum constants).
    pub fn volume_per_sphere(&self) -> Option<f64> {
        let a = self.cubic_cell_edge()?;
        let per_cell = match self.kind {
            LatticeKind::Fcc => 4.0,
            LatticeKind::Bcc => 2.0,
            LatticeKind::Sc => 1.0,
            LatticeKind::Custom => return None,
        };
        Some(a * a * a / per_cell)
    }

    /// Named symmetry points of the first Brillouin zone (R k), Gamma first.
    pub fn symmetry_points(&self) -> Vec<SymmetryPoint> {
        let Some(a) = self.cubic_cell_edge() else {
            return vec![SymmetryPoint {
                name: "G",
                rk: [0.0; 3],
            }];
        };
        let g = 2.0 * PI / a;
        let p = |name, x: f64, y: f64, z: f64| SymmetryPoint {
            name,
            rk: [g * x, g * y, g * z],
        };
        let mut pts = vec![p("G", 0.0, 0.0, 0.0)];
        match self.kind {
            LatticeKind::Fcc => pts.extend([
                p("X", 0.0, 1.0, 0.0),
                p("W", 0.5, 1.0, 0.0),
                p("L", 0.5, 0.5, 0.5),
                p("K", 0.75, 0.75, 0.0),
                p("U", 0.25, 1.0, 0.25),
            ]),
            LatticeKind::Bcc => pts.extend([
                p("H", 0.0, 1.0, 0.0),
                p("N", 0.5, 0.5, 0.0),
                p("P", 0.5, 0.5, 0.5),
            ]),
            LatticeKind::Sc => pts.extend([
                p("X", 0.0, 0.5, 0.0),
                p("M", 0.5, 0.5, 0.0),
                p("R", 0.5, 0.5, 0.5),
            ]),
            LatticeKind::Custom => {}
        }
        pts
    }

    /// Looks up a symmetry point by name (case-insensitive; "Gamma" and "G" are the same).
    pub fn symmetry_point(&self, name: &str) -> Result<SymmetryPoint> {
        let key = if name.eq_ignore_ascii_case("gamma") {
            "G"
        } else {
            name
        };
        self.symmetry_points()
            .into_iter()
            .find(|p| p.name.eq_ignore_ascii_case(key))
            .ok_or_else(|| {
                let known: Vec<_> = self.symmetry_points().iter().map(|p| p.name).collect();
                Error::invalid(
                    "symmetry point",
                    name,
                    format!("the {} lattice has {}", self.kind, known.join(", ")),
                )
            })
    }
}

pub(crate) fn norm3(v: [f64; 3]) -> f64 {
    // hypot-style scaling keeps this exact for tiny and huge vectors
    let m = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let s: f64 = v.iter().map(|x| (x / m) * (x / m)).sum();
    m * s.sqrt()
}

pub(crate) fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordination_numbers_and_pairs() {
        assert_eq!(Lattice::fcc().coordination(), 12);
        assert_eq!(Lattice::bcc().coordination(), 8);
        assert_eq!(Lattice::sc().coordination(), 6);
        for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
            assert_eq!(l.pair_normals().len() * 2, l.coordination());
            // isotropic fabric: sum n n = Z/3 I
            let z = l.coordination() as f64;
            for i in 0..3 {
                for j in 0..3 {
                    let s: f64 = l.normals().iter().map(|n| n[i] * n[j]).sum();
                    let want = if i == j { z / 3.0 } else { 0.0 };
                    assert!(
                        (s - want).abs() < 1e-14,
                        "{:?} fabric {i}{j} = {s}",
                        l.kind()
                    );
                }
            }
        }
    }

    #[test]
    fn neighbours_are_lattice_vectors_at_contact_distance() {
        // 2R n must be a lattice vector of the cubic cell's Bravais lattice.
        for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
            let a = l.cubic_cell_edge().unwrap();
            for n in l.normals() {
                let v: Vec<f64> = n.iter().map(|x| 2.0 * x / a).collect();
                let halfs: Vec<f64> = v.iter().map(|x| (2.0 * x).round()).collect();
                for (x, h) in v.iter().zip(&halfs) {
                    assert!((2.0 * x - h).abs() < 1e-14);
                }
            }
        }
    }

    #[test]
    fn bad_normal_lists_are_refused() {
        assert!(Lattice::from_normals(vec![]).is_err());
        assert!(Lattice::from_normals(vec![[1.0, 0.0, 0.0]]).is_err()); // no -n
        assert!(Lattice::from_normals(vec![[2.0, 0.0, 0.0], [-2.0, 0.0, 0.0]]).is_err());
        assert!(Lattice::from_normals(vec![[0.0; 3], [0.0; 3]]).is_err());
        assert!(Lattice::from_normals(vec![[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0]]).is_err());
        let ok = Lattice::from_normals(Lattice::sc().normals().to_vec()).unwrap();
        assert_eq!(ok.coordination(), 6);
    }
}
