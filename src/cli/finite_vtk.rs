//! VTK output of finite-block modes (`modes --vtk`, `validate --vtk`).

use anyhow::Result;
use grainwave::finite::block::Block;
use grainwave::io::vtk::{
    write_modes, write_phase_series, Contact, ModeInfo, ModeShape, VtkOptions,
};
use num_complex::Complex64 as C64;

/// Flags shared by the commands that write finite modes.
#[derive(clap::Args, Debug, Clone)]
pub struct VtkArgs {
    /// Write each mode as DIR/mode_NNNN.vtp (PolyData: one vertex per sphere, contacts as lines)
    /// and DIR/modes.pvd (timestep = Re what) for ParaView's Animate Modes.
    #[arg(long, value_name = "DIR")]
    pub vtk: Option<std::path::PathBuf>,
    /// With --vtk: also a phase series of N frames per mode (Warp By Vector + Play).
    #[arg(long, value_name = "N", requires = "vtk")]
    pub vtk_phase: Option<usize>,
    /// With --vtk-phase: include the decay exp(-Im w t) over the period.
    #[arg(long, requires = "vtk_phase")]
    pub vtk_decay: bool,
    /// Base64 instead of raw appended binary data.
    #[arg(long, requires = "vtk")]
    pub vtk_base64: bool,
}

/// One mode to draw, with what is known about it.
pub struct DrawnMode<'a> {
    pub omega: C64,
    pub backward_error: f64,
    pub vector: &'a [[C64; 6]],
    pub k: Option<[f64; 3]>,
    pub weight: Option<f64>,
    pub branch: Option<String>,
}

/// Contacts that do not wrap around a periodic boundary (a wrapped one would be drawn as a line
/// across the whole block).
fn drawn_contacts(block: &Block) -> Vec<Contact> {
    let x = block.positions();
    block
        .contacts()
        .iter()
        .filter(|c| {
            let d: f64 = (0..3)
                .map(|i| x[c.q][i] - x[c.p][i] - 2.0 * c.n[i])
                .map(|v| v * v)
                .sum();
            c.p != c.q && d.sqrt() < 1e-6
        })
        .map(|c| Contact {
            a: c.p,
            b: c.q,
            normal: c.n,
        })
        .collect()
}

/// Writes the modes (and optional phase series); returns the number of files.
pub fn write(args: &VtkArgs, block: &Block, modes: &[DrawnMode]) -> Result<usize> {
    let Some(dir) = &args.vtk else { return Ok(0) };
    if let Some(0) = args.vtk_phase {
        anyhow::bail!("--vtk-phase needs at least 1 frame");
    }
    let opts = VtkOptions {
        encoding: if args.vtk_base64 {
            grainwave::io::vtk::Encoding::Base64
        } else {
            grainwave::io::vtk::Encoding::Raw
        },
        contacts: true,
    };
    let contacts = drawn_contacts(block);
    let mut shapes = Vec::with_capacity(modes.len());
    for (i, m) in modes.iter().enumerate() {
        let info = ModeInfo {
            omega: m.omega,
            backward_error: m.backward_error,
            k: m.k,
            weight: m.weight,
            branch: m.branch.clone(),
            index: i,
        };
        let mut s =
            ModeShape::from_generalised(block.positions().to_vec(), block.radii(), m.vector, info)?;
        s.contacts = Some(contacts.clone());
        shapes.push(s);
    }
    let files = write_modes(dir, &shapes, &opts)?;
    let mut count = files.pieces.len() + 1;
    if let Some(frames) = args.vtk_phase {
        for s in &shapes {
            count += write_phase_series(dir, s, frames, args.vtk_decay, &opts)?
                .pieces
                .len()
                + 1;
        }
    }
    eprintln!(
        "VTK: {count} file(s) in {} (open {} in ParaView; see docs/paraview.md)",
        dir.display(),
        files.collection.display()
    );
    Ok(count)
}
