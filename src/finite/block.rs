//! Finite blocks of Nx x Ny x Nz cubic cells: sphere positions and the contact list.
//!
//! Sites live on an integer grid in units of half the cubic cell edge a/2, so that every
//! neighbour offset 2R n is an integer vector: FCC (+-1, +-1, 0) and permutations, BCC
//! (+-1, +-1, +-1), simple cubic (+-2, 0, 0) and permutations. A periodic axis wraps the grid
//! (contacts through the face join the sphere to its image); a free axis drops the contacts
//! that leave the block.

use crate::error::{Error, Result};
use crate::model::{Lattice, LatticeKind};

/// Boundary condition of one axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Boundary {
    /// Contacts wrap around: the block is one period of an infinite crystal.
    Periodic,
    /// Contacts that leave the block are dropped: a free surface.
    Free,
}

impl std::str::FromStr for Boundary {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "periodic" | "p" => Ok(Boundary::Periodic),
            "free" | "f" => Ok(Boundary::Free),
            _ => Err(Error::invalid("boundary", s, "expected periodic or free")),
        }
    }
}

impl std::fmt::Display for Boundary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Boundary::Periodic => "periodic",
            Boundary::Free => "free",
        })
    }
}

/// One contact between spheres `p` and `q` with unit normal `n` pointing from p to q
/// (X_q = X_p + 2R n, with X_q the periodic image nearest along n). `p == q` is possible for
/// a periodic axis of one simple cubic cell (a sphere touching its own image).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Contact {
    pub p: usize,
    pub q: usize,
    pub n: [f64; 3],
}

/// A finite block of spheres (radius R = 1) with its contacts.
#[derive(Debug, Clone)]
pub struct Block {
    kind: LatticeKind,
    cells: [usize; 3],
    boundary: [Boundary; 3],
    edge: f64,
    positions: Vec<[f64; 3]>,
    /// Integer site coordinates in units of a/2.
    sites: Vec<[i64; 3]>,
    contacts: Vec<Contact>,
}

/// Basis of the cubic cell in units of a/2.
fn cubic_basis(kind: LatticeKind) -> &'static [[i64; 3]] {
    match kind {
        LatticeKind::Fcc => &[[0, 0, 0], [0, 1, 1], [1, 0, 1], [1, 1, 0]],
        LatticeKind::Bcc => &[[0, 0, 0], [1, 1, 1]],
        _ => &[[0, 0, 0]],
    }
}

impl Block {
    /// A block of `cells` cubic cells of the lattice with one boundary condition per axis.
    pub fn new(lattice: &Lattice, cells: [usize; 3], boundary: [Boundary; 3]) -> Result<Self> {
        let kind = lattice.kind();
        let edge = lattice.cubic_cell_edge().ok_or_else(|| {
            Error::Unsupported("finite blocks need a cubic lattice (fcc, bcc or sc)".into())
        })?;
        for (i, &c) in cells.iter().enumerate() {
            if c == 0 {
                return Err(Error::invalid(
                    "cells",
                    format!("{:?}", cells),
                    format!(
                        "axis {} has zero cells; each must be >= 1",
                        ["x", "y", "z"][i]
                    ),
                ));
            }
        }
        let total = cells[0]
            .checked_mul(cells[1])
            .and_then(|v| v.checked_mul(cells[2]))
            .and_then(|v| v.checked_mul(cubic_basis(kind).len()))
            .filter(|&v| v <= 50_000_000)
            .ok_or_else(|| Error::invalid("cells", format!("{:?}", cells), "block too large"))?;
        let basis = cubic_basis(kind);
        let half = edge / 2.0;
        // grid extent in half-edge units
        let ext = [2 * cells[0], 2 * cells[1], 2 * cells[2]];
        let mut index = vec![usize::MAX; ext[0] * ext[1] * ext[2]];
        let lin = |h: [i64; 3]| (h[0] as usize * ext[1] + h[1] as usize) * ext[2] + h[2] as usize;
        let mut sites = Vec::with_capacity(total);
        for cx in 0..cells[0] as i64 {
            for cy in 0..cells[1] as i64 {
                for cz in 0..cells[2] as i64 {
                    for b in basis {
                        let h = [2 * cx + b[0], 2 * cy + b[1], 2 * cz + b[2]];
                        index[lin(h)] = sites.len();
                        sites.push(h);
                    }
                }
            }
        }
        let positions: Vec<[f64; 3]> = sites
            .iter()
            .map(|h| [h[0] as f64 * half, h[1] as f64 * half, h[2] as f64 * half])
            .collect();
        // neighbour offsets for the pair normals: 2 n / (a/2)
        let pairs: Vec<([f64; 3], [i64; 3])> = lattice
            .pair_normals()
            .into_iter()
            .map(|n| {
                let off = [
                    (2.0 * n[0] / half).round() as i64,
                    (2.0 * n[1] / half).round() as i64,
                    (2.0 * n[2] / half).round() as i64,
                ];
                (n, off)
            })
            .collect();
        let mut contacts = Vec::with_capacity(total * pairs.len());
        for (p, h) in sites.iter().enumerate() {
            'pairs: for &(n, off) in &pairs {
                let mut g = [0i64; 3];
                for i in 0..3 {
                    let mut v = h[i] + off[i];
                    let e = ext[i] as i64;
                    if v < 0 || v >= e {
                        match boundary[i] {
                            Boundary::Free => continue 'pairs,
                            Boundary::Periodic => v = v.rem_euclid(e),
                        }
                    }
                    g[i] = v;
                }
                let q = index[lin(g)];
                debug_assert!(q != usize::MAX, "neighbour must be a site");
                contacts.push(Contact { p, q, n });
            }
        }
        Ok(Self {
            kind,
            cells,
            boundary,
            edge,
            positions,
            sites,
            contacts,
        })
    }

    /// The same boundary on all three axes.
    pub fn uniform(lattice: &Lattice, cells: [usize; 3], boundary: Boundary) -> Result<Self> {
        Self::new(lattice, cells, [boundary; 3])
    }

    pub fn kind(&self) -> LatticeKind {
        self.kind
    }
    pub fn cells(&self) -> [usize; 3] {
        self.cells
    }
    pub fn boundary(&self) -> [Boundary; 3] {
        self.boundary
    }
    /// Cubic cell edge a (units of R).
    pub fn cell_edge(&self) -> f64 {
        self.edge
    }
    /// Block side lengths N_i a (the periods of a periodic block).
    pub fn lengths(&self) -> [f64; 3] {
        [
            self.cells[0] as f64 * self.edge,
            self.cells[1] as f64 * self.edge,
            self.cells[2] as f64 * self.edge,
        ]
    }
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
    /// Degrees of freedom, 6 per sphere.
    pub fn dof(&self) -> usize {
        6 * self.positions.len()
    }
    /// Sphere centres X_p (units of R; the block starts at the origin).
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }
    /// Sphere radii (all R = 1 in the non-dimensional units).
    pub fn radii(&self) -> Vec<f64> {
        vec![1.0; self.positions.len()]
    }
    /// Integer site coordinates in units of a/2.
    pub fn sites(&self) -> &[[i64; 3]] {
        &self.sites
    }
    /// All contacts, each once.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// The wave vectors R k allowed by the periods of a fully periodic block:
    /// k = 2 pi (i/(Nx a), j/(Ny a), l/(Nz a)), 0 <= i < Nx etc., reduced to one
    /// representative per distinct Bloch wave (k modulo the reciprocal lattice). Their count is
    /// the number of spheres. Errors when an axis is free.
    pub fn allowed_wave_vectors(&self) -> Result<Vec<[f64; 3]>> {
        if self.boundary.iter().any(|b| *b != Boundary::Periodic) {
            return Err(Error::invalid(
                "boundary",
                "free",
                "allowed wave vectors exist only for a fully periodic block",
            ));
        }
        // exp(-j k.X) on the sites, X = (a/2) h: k.X = 2 pi (i hx/(2 Nx) + j hy/(2 Ny) + ...),
        // so only i mod 2 Nx matters. The phase is linear in h, hence fixed by its values on
        // the generators of the site lattice (cell shifts: i mod Nx; basis sites): that tuple
        // is the key that removes the repeats.
        let n = self.cells;
        let basis = cubic_basis(self.kind);
        let mut seen = std::collections::HashSet::new();
        let mut out = Vec::new();
        for i in 0..2 * n[0] {
            for j in 0..2 * n[1] {
                for l in 0..2 * n[2] {
                    let key: Vec<i64> = {
                        let mut key = vec![(i % n[0]) as i64, (j % n[1]) as i64, (l % n[2]) as i64];
                        // phase of basis site b, in units of 1/(2 Nx Ny Nz) after scaling
                        let den = 2 * n[0] * n[1] * n[2];
                        for b in basis {
                            let num = i as i64 * b[0] * (n[1] * n[2]) as i64
                                + j as i64 * b[1] * (n[0] * n[2]) as i64
                                + l as i64 * b[2] * (n[0] * n[1]) as i64;
                            key.push(num.rem_euclid(den as i64));
                        }
                        key
                    };
                    if seen.insert(key) {
                        let a = self.edge;
                        let tau = 2.0 * std::f64::consts::PI;
                        out.push([
                            tau * i as f64 / (n[0] as f64 * a),
                            tau * j as f64 / (n[1] as f64 * a),
                            tau * l as f64 / (n[2] as f64 * a),
                        ]);
                    }
                }
            }
        }
        Ok(out)
    }
}
