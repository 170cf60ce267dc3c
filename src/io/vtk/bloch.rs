//! A Bloch mode drawn over a block of cubic cells: the field U(X) = U0 exp(-j k.X) of eq. 4-1
//! (time factor exp(j w t)) at the sphere centres X of Nx x Ny x Nz conventional cells.

use super::{Contact, ModeInfo, ModeShape};
use crate::error::{Error, Result};
use crate::model::{Lattice, LatticeKind};
use num_complex::Complex64;
use std::collections::HashMap;

/// Sphere positions in a conventional cubic cell, in units of the cell edge a.
fn cubic_basis(kind: LatticeKind) -> Option<&'static [[f64; 3]]> {
    match kind {
        LatticeKind::Fcc => Some(&[
            [0.0, 0.0, 0.0],
            [0.0, 0.5, 0.5],
            [0.5, 0.0, 0.5],
            [0.5, 0.5, 0.0],
        ]),
        LatticeKind::Bcc => Some(&[[0.0, 0.0, 0.0], [0.5, 0.5, 0.5]]),
        LatticeKind::Sc => Some(&[[0.0, 0.0, 0.0]]),
        LatticeKind::Custom => None,
    }
}

/// Sphere centres (units of R) of an Nx x Ny x Nz block of conventional cubic cells, x
/// fastest, then y, then z, the cell's basis innermost. Custom lattices have no cubic cell.
pub fn block_positions(lattice: &Lattice, cells: [usize; 3]) -> Result<Vec<[f64; 3]>> {
    let (a, basis) = match (lattice.cubic_cell_edge(), cubic_basis(lattice.kind())) {
        (Some(a), Some(b)) => (a, b),
        _ => {
            return Err(Error::Unsupported(format!(
                "a block of cells needs a cubic lattice (fcc, bcc, sc), not {}",
                lattice.kind()
            )))
        }
    };
    if cells.contains(&0) {
        return Err(Error::invalid(
            "cells",
            format!("{cells:?}"),
            "each count must be at least 1",
        ));
    }
    let total = cells[0]
        .checked_mul(cells[1])
        .and_then(|c| c.checked_mul(cells[2]))
        .and_then(|c| c.checked_mul(basis.len()))
        .filter(|&c| c <= i32::MAX as usize)
        .ok_or_else(|| Error::invalid("cells", format!("{cells:?}"), "block is too large"))?;
    let mut out = Vec::with_capacity(total);
    for iz in 0..cells[2] {
        for iy in 0..cells[1] {
            for ix in 0..cells[0] {
                for b in basis {
                    out.push([
                        (ix as f64 + b[0]) * a,
                        (iy as f64 + b[1]) * a,
                        (iz as f64 + b[2]) * a,
                    ]);
                }
            }
        }
    }
    Ok(out)
}

/// The contacts of spheres of radius 1 at `positions` that touch along the lattice's contact
/// normals (centre distance 2, to 1e-6), each pair once, with the normal from `a` to `b`.
///
/// Positions are hashed on a grid of spacing 1e-3 R (the block's centres lie on a lattice
/// far coarser), so the search costs one lookup per sphere and normal.
pub fn lattice_contacts(lattice: &Lattice, positions: &[[f64; 3]]) -> Vec<Contact> {
    const GRID: f64 = 1e3;
    let key = |p: [f64; 3]| -> [i64; 3] { p.map(|x| (x * GRID).round() as i64) };
    let index: HashMap<[i64; 3], usize> = positions
        .iter()
        .enumerate()
        .map(|(i, &p)| (key(p), i))
        .collect();
    let normals = lattice.pair_normals();
    let mut out = Vec::with_capacity(positions.len() * normals.len());
    for (p, x) in positions.iter().enumerate() {
        for n in &normals {
            let y = [x[0] + 2.0 * n[0], x[1] + 2.0 * n[1], x[2] + 2.0 * n[2]];
            if let Some(&q) = index.get(&key(y)) {
                let d = (0..3)
                    .map(|i| (positions[q][i] - y[i]).powi(2))
                    .sum::<f64>();
                if d.sqrt() <= 1e-6 {
                    out.push(Contact {
                        a: p,
                        b: q,
                        normal: *n,
                    });
                }
            }
        }
    }
    out
}

/// The Bloch mode with amplitude `vector` = U0 = [u; R theta] (R = 1, so theta = U0[3..6])
/// at wave vector R k = `rk`, over `cells` conventional cubic cells: at each sphere centre X,
/// u = U0[0..3] exp(-j k.X) and theta = U0[3..6] exp(-j k.X) (eq. 4-1), with the contacts
/// between touching spheres and the point scalar `bloch_phase` = arg exp(-j k.X) in (-pi, pi]
/// (colour by it to see the wave fronts). `info.k` is set to `rk`.
pub fn bloch_mode_shape(
    lattice: &Lattice,
    rk: [f64; 3],
    vector: [Complex64; 6],
    cells: [usize; 3],
    info: ModeInfo,
) -> Result<ModeShape> {
    if !rk.iter().all(|x| x.is_finite()) {
        return Err(Error::invalid("k", format!("{rk:?}"), "must be finite"));
    }
    let positions = block_positions(lattice, cells)?;
    let n = positions.len();
    let mut displacement = Vec::with_capacity(n);
    let mut rotation = Vec::with_capacity(n);
    let mut phase = Vec::with_capacity(n);
    for x in &positions {
        let kx = rk[0] * x[0] + rk[1] * x[1] + rk[2] * x[2];
        let e = Complex64::from_polar(1.0, -kx);
        displacement.push([vector[0] * e, vector[1] * e, vector[2] * e]);
        rotation.push([vector[3] * e, vector[4] * e, vector[5] * e]);
        phase.push(e.arg());
    }
    let contacts = lattice_contacts(lattice, &positions);
    let shape = ModeShape {
        radius: vec![1.0; n],
        positions,
        displacement,
        rotation,
        contacts: Some(contacts),
        point_scalars: vec![("bloch_phase".to_string(), phase)],
        info: ModeInfo {
            k: Some(rk),
            ..info
        },
    };
    shape.validate()?;
    Ok(shape)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_have_the_expected_counts_and_contacts() {
        // Interior spheres of FCC touch 12, BCC 8, SC 6; count contacts of a 3x3x3 block
        // directly by distance and compare.
        for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
            let pos = block_positions(&lat, [3, 3, 3]).unwrap();
            let per_cell = cubic_basis(lat.kind()).unwrap().len();
            assert_eq!(pos.len(), 27 * per_cell);
            let contacts = lattice_contacts(&lat, &pos);
            let mut brute = 0;
            for i in 0..pos.len() {
                for j in i + 1..pos.len() {
                    let d: f64 = (0..3).map(|c| (pos[i][c] - pos[j][c]).powi(2)).sum();
                    if (d.sqrt() - 2.0).abs() < 1e-9 {
                        brute += 1;
                    }
                    assert!(d.sqrt() > 2.0 - 1e-9, "spheres overlap");
                }
            }
            assert_eq!(contacts.len(), brute, "{}", lat.kind());
            for c in &contacts {
                let (a, b) = (pos[c.a], pos[c.b]);
                assert!((0..3).all(|i| (b[i] - a[i] - 2.0 * c.normal[i]).abs() < 1e-12));
            }
        }
    }

    #[test]
    fn custom_lattice_and_empty_block_are_errors() {
        let custom = Lattice::from_normals(vec![[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]).unwrap();
        assert!(block_positions(&custom, [1, 1, 1]).is_err());
        assert!(block_positions(&Lattice::fcc(), [1, 0, 1]).is_err());
    }
}
