//! VTK output of mode shapes for ParaView: one PolyData `.vtp` per mode (a vertex per
//! sphere, optional contact lines), `.pvd` collections for ParaView's Animate Modes filter,
//! and phase series (frames over one period) for damped and travelling waves.
//!
//! # What a mode file holds
//! Point data, per sphere:
//! - `radius`;
//! - `displacement` (3): Re u, the mode at phase 0, marked as the active Vectors, which is
//!   what Animate Modes and Warp By Vector move the points by;
//! - `displacement_re`, `displacement_im` (3): the complex displacement u;
//! - `rotation_re`, `rotation_im` (3): the complex rotation vector theta itself (not R theta);
//! - `amplitude`: sqrt(|u_x|^2 + |u_y|^2 + |u_z|^2), constant over a cycle, good to colour by;
//! - any extra scalars of the [`ModeShape`] (e.g. `bloch_phase` of a Bloch block).
//!
//! Cells: one vertex per sphere, then (optionally) one line per contact. Cell data
//! `relative_displacement` is |Delta| of eq. 3-4 on each contact line and NaN on the vertex
//! cells (VTK numbers vertex cells first, so every cell array covers them too).
//!
//! Field data: `omega` (2: Re, Im of the non-dimensional what), `backward_error`,
//! `mode_index`, and where known `k` (3, R k), `weight`, `branch` (a String array).
//!
//! # Time convention
//! Modes are U exp(j w t) (eq. 4-1); with Im w > 0 they decay. Animate Modes shows
//! Re(U) cos(2 pi t), a standing picture that cannot show travelling or decaying waves; the
//! phase series of [`write_phase_series`] shows Re[U exp(j 2 pi t)] exp(-Im w T t), the true
//! motion over one period T = 2 pi / |Re w|.

mod bloch;
mod xml;

pub use bloch::{bloch_mode_shape, block_positions, lattice_contacts};
pub use xml::{write_pvd, Encoding, PvdEntry};

use crate::error::{Error, Result};
use num_complex::Complex64;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use xml::{topology, Array, PolyData};

/// The default number of frames of a phase series.
pub const DEFAULT_PHASE_FRAMES: usize = 24;

/// A contact between spheres `a` and `b`, with the unit normal from a to b
/// (X_b = X_a + (R_a + R_b) n).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub a: usize,
    pub b: usize,
    pub normal: [f64; 3],
}

/// What is known about a mode besides its shape; written as field data.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModeInfo {
    /// Non-dimensional complex frequency what (time factor exp(j w t); Im w > 0 decays).
    pub omega: Complex64,
    /// Backward error of the eigenpair.
    pub backward_error: f64,
    /// Dominant wave vector R k, where known.
    pub k: Option<[f64; 3]>,
    /// Weight of the dominant k (spectral weight in [0, 1]), where known.
    pub weight: Option<f64>,
    /// Branch name (LA, TA, LO, TO, ...), where known.
    pub branch: Option<String>,
    /// Index of the mode; names its files (`mode_0007.vtp`).
    pub index: usize,
}

/// A mode shape: sphere positions, radii and complex displacements and rotations.
/// Independent of the solvers, so finite-block and Bloch modes share one writer.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModeShape {
    /// Sphere centres (units of R).
    pub positions: Vec<[f64; 3]>,
    /// Sphere radii (units of R; 1 for the lattices of grainwave).
    pub radius: Vec<f64>,
    /// Complex displacement u of each sphere.
    pub displacement: Vec<[Complex64; 3]>,
    /// Complex rotation vector theta of each sphere (not R theta).
    pub rotation: Vec<[Complex64; 3]>,
    /// Contacts, if the writer should draw them.
    pub contacts: Option<Vec<Contact>>,
    /// Extra point scalars (name, one value per sphere), e.g. the Bloch phase.
    pub point_scalars: Vec<(String, Vec<f64>)>,
    pub info: ModeInfo,
}

/// Array names the writer uses itself; extra scalars may not take them.
const RESERVED: [&str; 9] = [
    "radius",
    "displacement",
    "displacement_re",
    "displacement_im",
    "rotation_re",
    "rotation_im",
    "rotation",
    "amplitude",
    "relative_displacement",
];

impl ModeShape {
    /// A mode shape from generalised displacements U = [u; R theta] per sphere (the unknowns
    /// of eq. 3-7), dividing the rotational part by each sphere's radius.
    pub fn from_generalised(
        positions: Vec<[f64; 3]>,
        radius: Vec<f64>,
        generalised: &[[Complex64; 6]],
        info: ModeInfo,
    ) -> Result<Self> {
        if generalised.len() != positions.len() || radius.len() != positions.len() {
            return Err(Error::invalid(
                "mode shape",
                format!(
                    "{} positions, {} radii, {} vectors",
                    positions.len(),
                    radius.len(),
                    generalised.len()
                ),
                "needs one radius and one vector per sphere",
            ));
        }
        let displacement = generalised.iter().map(|u| [u[0], u[1], u[2]]).collect();
        let rotation = generalised
            .iter()
            .zip(&radius)
            .map(|(u, &r)| [u[3] / r, u[4] / r, u[5] / r])
            .collect();
        let shape = Self {
            positions,
            radius,
            displacement,
            rotation,
            contacts: None,
            point_scalars: Vec::new(),
            info,
        };
        shape.validate()?;
        Ok(shape)
    }

    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are no spheres.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Checks that the arrays agree in length, values are finite, radii positive, contacts
    /// name existing spheres and extra scalars have fresh names. The writers call it, so a
    /// malformed shape is an error rather than a file ParaView rejects or misreads.
    pub fn validate(&self) -> Result<()> {
        let n = self.positions.len();
        let bad = |what: &str, reason: String| Err(Error::invalid("mode shape", what, reason));
        if self.radius.len() != n || self.displacement.len() != n || self.rotation.len() != n {
            return bad(
                "lengths",
                format!(
                    "{n} positions but {} radii, {} displacements, {} rotations",
                    self.radius.len(),
                    self.displacement.len(),
                    self.rotation.len()
                ),
            );
        }
        if let Some(i) = self.positions.iter().position(|p| !finite3(p)) {
            return bad("positions", format!("sphere {i} has a non-finite position"));
        }
        if let Some(i) = self
            .radius
            .iter()
            .position(|r| !(r.is_finite() && *r > 0.0))
        {
            return bad(
                "radius",
                format!("sphere {i} has radius {}", self.radius[i]),
            );
        }
        let cfinite = |v: &[Complex64; 3]| v.iter().all(|z| z.re.is_finite() && z.im.is_finite());
        if let Some(i) = self.displacement.iter().position(|v| !cfinite(v)) {
            return bad("displacement", format!("sphere {i} is not finite"));
        }
        if let Some(i) = self.rotation.iter().position(|v| !cfinite(v)) {
            return bad("rotation", format!("sphere {i} is not finite"));
        }
        if let Some(cs) = &self.contacts {
            for (c, ct) in cs.iter().enumerate() {
                if ct.a >= n || ct.b >= n || ct.a == ct.b || !finite3(&ct.normal) {
                    return bad(
                        "contacts",
                        format!(
                            "contact {c} ({} -> {}) is invalid for {n} spheres",
                            ct.a, ct.b
                        ),
                    );
                }
            }
        }
        for (i, (name, values)) in self.point_scalars.iter().enumerate() {
            if name.is_empty()
                || RESERVED.contains(&name.as_str())
                || self.point_scalars[..i].iter().any(|(m, _)| m == name)
            {
                return bad(
                    "point scalars",
                    format!("name {name:?} is empty, reserved or repeated"),
                );
            }
            if values.len() != n {
                return bad(
                    "point scalars",
                    format!("{name:?} has {} values for {n} spheres", values.len()),
                );
            }
        }
        let w = self.info.omega;
        if !(w.re.is_finite() && w.im.is_finite()) {
            return bad("omega", format!("{w} is not finite"));
        }
        if let Some(b) = &self.info.branch {
            if b.contains('\0') {
                return bad("branch", "contains a NUL character".into());
            }
        }
        Ok(())
    }
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The relative displacement of eq. 3-4 at contact p -> q with unit normal n:
/// Delta = u_p - u_q - n x (R_p theta_p + R_q theta_q).
pub fn contact_relative_displacement(mode: &ModeShape, contact: &Contact) -> [Complex64; 3] {
    let (p, q, n) = (contact.a, contact.b, contact.normal);
    let s: [Complex64; 3] = std::array::from_fn(|i| {
        mode.rotation[p][i] * mode.radius[p] + mode.rotation[q][i] * mode.radius[q]
    });
    let nxs = [
        s[2] * n[1] - s[1] * n[2],
        s[0] * n[2] - s[2] * n[0],
        s[1] * n[0] - s[0] * n[1],
    ];
    std::array::from_fn(|i| mode.displacement[p][i] - mode.displacement[q][i] - nxs[i])
}

/// |Delta| = sqrt(|D_x|^2 + |D_y|^2 + |D_z|^2) for every contact (empty without contacts).
pub fn relative_displacement_magnitudes(mode: &ModeShape) -> Vec<f64> {
    mode.contacts
        .as_deref()
        .unwrap_or(&[])
        .iter()
        .map(|c| cnorm3(&contact_relative_displacement(mode, c)))
        .collect()
}

fn cnorm3(v: &[Complex64; 3]) -> f64 {
    v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt()
}

/// Options of the VTK writers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VtkOptions {
    /// Encoding of the appended binary data.
    pub encoding: Encoding,
    /// Draw the contacts (when the mode has them) as line cells.
    pub contacts: bool,
}

impl Default for VtkOptions {
    fn default() -> Self {
        Self {
            encoding: Encoding::Raw,
            contacts: true,
        }
    }
}

/// The files one call wrote: the pieces (`.vtp`) and the collection (`.pvd`) that lists them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WrittenFiles {
    pub collection: PathBuf,
    pub pieces: Vec<PathBuf>,
    /// Total bytes written, collection included.
    pub bytes: u64,
}

/// Flattens complex 3-vectors' real or imaginary parts (scaled).
fn flat(v: &[[Complex64; 3]], f: impl Fn(Complex64) -> f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(3 * v.len());
    for x in v {
        out.extend(x.iter().map(|&z| f(z)));
    }
    out
}

fn field_data(info: &ModeInfo) -> Vec<Array> {
    let mut f = vec![
        Array::f64("omega", 2, vec![info.omega.re, info.omega.im]),
        Array::f64("backward_error", 1, vec![info.backward_error]),
        Array::i64("mode_index", 1, vec![info.index as i64]),
    ];
    if let Some(k) = info.k {
        f.push(Array::f64("k", 3, k.to_vec()));
    }
    if let Some(w) = info.weight {
        f.push(Array::f64("weight", 1, vec![w]));
    }
    if let Some(b) = &info.branch {
        f.push(Array::strings("branch", vec![b.clone()]));
    }
    f
}

/// The PolyData of a mode with the real displacement `disp` and rotation `rot` (both
/// already at the wanted phase) and per-contact cell values `contact_values`.
fn build_polydata(
    mode: &ModeShape,
    opts: &VtkOptions,
    disp: Vec<f64>,
    complex: bool,
    rot: Option<Vec<f64>>,
    contact_values: impl Fn(&Contact) -> f64,
    mut extra_field: Vec<Array>,
) -> PolyData {
    let n = mode.len();
    let mut points = Vec::with_capacity(3 * n);
    for p in &mode.positions {
        points.extend_from_slice(p);
    }
    let mut point_data = vec![
        Array::f64("radius", 1, mode.radius.clone()),
        Array::f64("displacement", 3, disp),
    ];
    if complex {
        point_data.push(Array::f64(
            "displacement_re",
            3,
            flat(&mode.displacement, |z| z.re),
        ));
        point_data.push(Array::f64(
            "displacement_im",
            3,
            flat(&mode.displacement, |z| z.im),
        ));
        point_data.push(Array::f64("rotation_re", 3, flat(&mode.rotation, |z| z.re)));
        point_data.push(Array::f64("rotation_im", 3, flat(&mode.rotation, |z| z.im)));
    }
    if let Some(rot) = rot {
        point_data.push(Array::f64("rotation", 3, rot));
    }
    point_data.push(Array::f64(
        "amplitude",
        1,
        mode.displacement.iter().map(cnorm3).collect(),
    ));
    for (name, values) in &mode.point_scalars {
        point_data.push(Array::f64(name, 1, values.clone()));
    }

    let verts = topology((0..n as i64).collect(), (1..=n as i64).collect());
    let contacts = if opts.contacts {
        mode.contacts.as_deref().unwrap_or(&[])
    } else {
        &[]
    };
    let mut conn = Vec::with_capacity(2 * contacts.len());
    for c in contacts {
        conn.push(c.a as i64);
        conn.push(c.b as i64);
    }
    let lines = topology(conn, (1..=contacts.len() as i64).map(|i| 2 * i).collect());
    let mut cell_data = Vec::new();
    let mut active_cell_scalars = None;
    if !contacts.is_empty() {
        let mut v = vec![f64::NAN; n];
        v.extend(contacts.iter().map(contact_values));
        cell_data.push(Array::f64("relative_displacement", 1, v));
        active_cell_scalars = Some("relative_displacement".to_string());
    }
    let mut fd = field_data(&mode.info);
    fd.append(&mut extra_field);
    PolyData {
        field_data: fd,
        points: Array::f64("Points", 3, points),
        point_data,
        active_scalars: Some("radius".into()),
        active_vectors: Some("displacement".into()),
        verts,
        lines,
        cell_data,
        active_cell_scalars,
    }
}

/// Writes one mode as a `.vtp` file (atomically); returns the size in bytes.
pub fn write_mode_vtp(path: &Path, mode: &ModeShape, opts: &VtkOptions) -> Result<u64> {
    mode.validate()?;
    let pd = build_polydata(
        mode,
        opts,
        flat(&mode.displacement, |z| z.re),
        true,
        None,
        |c| cnorm3(&contact_relative_displacement(mode, c)),
        Vec::new(),
    );
    pd.write(path, opts.encoding)
}

/// The file name of a mode: `mode_0007.vtp`.
pub fn mode_file_name(index: usize) -> String {
    format!("mode_{index:04}.vtp")
}

/// Timesteps for the `.pvd` of modes: Re w of each in ascending order, each nudged just above
/// its predecessor where Re w repeat (degenerate or rigid-body modes), because ParaView shows
/// one dataset per distinct time value and Animate Modes selects modes by time step. Returns
/// (position in `modes`, timestep) in time order.
pub fn mode_timesteps(modes: &[ModeShape]) -> Vec<(usize, f64)> {
    let mut order: Vec<usize> = (0..modes.len()).collect();
    order.sort_by(|&a, &b| {
        modes[a]
            .info
            .omega
            .re
            .total_cmp(&modes[b].info.omega.re)
            .then(modes[a].info.index.cmp(&modes[b].info.index))
    });
    let mut out: Vec<(usize, f64)> = Vec::with_capacity(order.len());
    for i in order {
        let mut t = modes[i].info.omega.re;
        if let Some(&(_, prev)) = out.last() {
            let min_step = 1e-9 * prev.abs().max(1e-3);
            if t < prev + min_step {
                t = prev + min_step;
            }
        }
        out.push((i, t));
    }
    out
}

/// Writes every mode as `mode_NNNN.vtp` (NNNN = its `info.index`) into `dir`, and
/// `modes.pvd` listing them with timestep Re what in ascending order, so that ParaView's
/// Animate Modes steps through them.
pub fn write_modes(dir: &Path, modes: &[ModeShape], opts: &VtkOptions) -> Result<WrittenFiles> {
    for (i, m) in modes.iter().enumerate() {
        m.validate()?;
        if modes[..i].iter().any(|o| o.info.index == m.info.index) {
            return Err(Error::invalid(
                "mode index",
                m.info.index,
                "two modes share an index (and would share a file)",
            ));
        }
    }
    let mut written = WrittenFiles::default();
    let mut entries = Vec::with_capacity(modes.len());
    for (i, t) in mode_timesteps(modes) {
        let name = mode_file_name(modes[i].info.index);
        let path = dir.join(&name);
        written.bytes += write_mode_vtp(&path, &modes[i], opts)?;
        written.pieces.push(path);
        entries.push(PvdEntry {
            timestep: t,
            file: name,
        });
    }
    written.collection = dir.join("modes.pvd");
    write_pvd(&written.collection, &entries)?;
    written.bytes += file_len(&written.collection);
    Ok(written)
}

fn file_len(p: &Path) -> u64 {
    std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)
}

/// The phase and amplitude factor of frame time `t` (in periods) of a phase series:
/// returns (phase angle phi, decay factor) so that the frame is Re[U exp(j phi)] * decay.
///
/// With T = 2 pi / |Re w| one period, the motion U exp(j w t') at t' = t T is
/// U exp(j sign(Re w) 2 pi t) exp(-2 pi t Im w / |Re w|). An overdamped mode (Re w = 0)
/// has no period: without decay its frames turn the phase through one cycle (the shape of
/// the complex vector); with decay they span one e-folding time 1/Im w, phase fixed.
pub fn phase_frame_factors(omega: Complex64, t: f64, with_decay: bool) -> (f64, f64) {
    let re = omega.re;
    if re != 0.0 {
        let phi = re.signum() * 2.0 * PI * t;
        let decay = if with_decay {
            (-2.0 * PI * t * omega.im / re.abs()).exp()
        } else {
            1.0
        };
        (phi, decay)
    } else if with_decay && omega.im != 0.0 {
        (0.0, (-t * omega.im.signum()).exp())
    } else {
        (2.0 * PI * t, 1.0)
    }
}

/// Writes a phase series of one mode into `dir`: `frames` files
/// `mode_NNNN_phase_FFFF.vtp` of the real motion Re[U exp(j 2 pi t)] (times the decay over
/// the period when `with_decay`) at t = f / frames in [0, 1), and `mode_NNNN_phase.pvd` with
/// those t as timesteps. In ParaView, Warp By Vector (by `displacement`) and Play show the
/// wave travel and decay, which Animate Modes cannot. Contacts carry the instantaneous
/// |Re Delta(t)|.
pub fn write_phase_series(
    dir: &Path,
    mode: &ModeShape,
    frames: usize,
    with_decay: bool,
    opts: &VtkOptions,
) -> Result<WrittenFiles> {
    mode.validate()?;
    if frames == 0 {
        return Err(Error::invalid(
            "frames",
            frames,
            "a phase series needs at least one frame",
        ));
    }
    let stem = format!("mode_{:04}_phase", mode.info.index);
    let mut written = WrittenFiles::default();
    let mut entries = Vec::with_capacity(frames);
    for f in 0..frames {
        let t = f as f64 / frames as f64;
        let (phi, decay) = phase_frame_factors(mode.info.omega, t, with_decay);
        let e = Complex64::from_polar(decay, phi);
        let disp = flat(&mode.displacement, |z| (z * e).re);
        let rot = flat(&mode.rotation, |z| (z * e).re);
        let extra = vec![
            Array::f64("phase_time", 1, vec![t]),
            Array::f64("decay_factor", 1, vec![decay]),
        ];
        let pd = build_polydata(
            mode,
            opts,
            disp,
            false,
            Some(rot),
            |c| {
                let d = contact_relative_displacement(mode, c);
                d.iter().map(|z| (z * e).re.powi(2)).sum::<f64>().sqrt()
            },
            extra,
        );
        let name = format!("{stem}_{f:04}.vtp");
        let path = dir.join(&name);
        written.bytes += pd.write(&path, opts.encoding)?;
        written.pieces.push(path);
        entries.push(PvdEntry {
            timestep: t,
            file: name,
        });
    }
    written.collection = dir.join(format!("{stem}.pvd"));
    write_pvd(&written.collection, &entries)?;
    written.bytes += file_len(&written.collection);
    Ok(written)
}
