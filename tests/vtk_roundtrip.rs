//! Mode files read back by independent readers: vtkio's XML reader (base64 appended data)
//! and a minimal reader written here from the VTK file-format description (raw appended data
//! and field data, which vtkio does not read), checking values, not only that files exist.

use grainwave::io::vtk::{
    bloch_mode_shape, contact_relative_displacement, mode_timesteps, phase_frame_factors,
    relative_displacement_magnitudes, write_mode_vtp, write_modes, write_phase_series, Contact,
    Encoding, ModeInfo, ModeShape, VtkOptions,
};
use grainwave::model::Lattice;
use num_complex::Complex64 as C64;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use vtkio::model::{Attribute, DataSet, Piece, VertexNumbers};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainwave_vtk_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn c(re: f64, im: f64) -> C64 {
    C64::new(re, im)
}

fn info(index: usize, w: C64) -> ModeInfo {
    ModeInfo {
        omega: w,
        backward_error: 3.5e-15,
        k: None,
        weight: Some(0.875),
        branch: Some("TA".into()),
        index,
    }
}

const U0: [C64; 6] = [
    C64::new(0.3, 0.1),
    C64::new(-0.2, 0.4),
    C64::new(0.05, -0.6),
    C64::new(0.1, 0.0),
    C64::new(0.0, -0.25),
    C64::new(0.15, 0.2),
];
const RK: [f64; 3] = [0.3, -0.2, 0.45];

fn sample(index: usize, w: C64) -> ModeShape {
    bloch_mode_shape(&Lattice::fcc(), RK, U0, [2, 2, 2], info(index, w)).unwrap()
}

// ---------------------------------------------------------------- vtkio reader

struct Read {
    points: Vec<f64>,
    point: HashMap<String, (u32, Vec<f64>)>,
    cell: HashMap<String, (u32, Vec<f64>)>,
    verts: (Vec<u64>, Vec<u64>),
    lines: (Vec<u64>, Vec<u64>),
}

fn attrs(list: Vec<Attribute>) -> HashMap<String, (u32, Vec<f64>)> {
    let mut out = HashMap::new();
    for a in list {
        if let Attribute::DataArray(d) = a {
            let ncomp = d.elem.num_comp();
            out.insert(d.name.clone(), (ncomp, d.data.cast_into::<f64>().unwrap()));
        }
    }
    out
}

fn topo(v: Option<VertexNumbers>) -> (Vec<u64>, Vec<u64>) {
    match v {
        Some(VertexNumbers::XML {
            connectivity,
            offsets,
        }) => (connectivity, offsets),
        Some(other) => panic!("unexpected legacy topology {other:?}"),
        None => (vec![], vec![]),
    }
}

fn read_vtkio(path: &Path) -> Read {
    let vtk =
        vtkio::Vtk::import(path).unwrap_or_else(|e| panic!("vtkio cannot read {path:?}: {e}"));
    let DataSet::PolyData { pieces, .. } = vtk.data else {
        panic!("not PolyData")
    };
    assert_eq!(pieces.len(), 1);
    let Piece::Inline(p) = pieces.into_iter().next().unwrap() else {
        panic!("piece not inline")
    };
    let p = *p;
    Read {
        points: p.points.cast_into::<f64>().unwrap(),
        point: attrs(p.data.point),
        cell: attrs(p.data.cell),
        verts: topo(p.verts),
        lines: topo(p.lines),
    }
}

// ------------------------------------------------- minimal reader of our own

/// Values of one array as found in the file.
#[derive(Debug, Clone, PartialEq)]
enum Vals {
    F64(Vec<f64>),
    I64(Vec<i64>),
    Str(Vec<String>),
}

impl Vals {
    fn f64(&self) -> Vec<f64> {
        match self {
            Vals::F64(v) => v.clone(),
            Vals::I64(v) => v.iter().map(|&x| x as f64).collect(),
            Vals::Str(_) => panic!("string array"),
        }
    }
}

fn attr<'a>(tag: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!(" {key}=\"");
    let i = tag.find(&pat)? + pat.len();
    let j = tag[i..].find('"')? + i;
    Some(&tag[i..j])
}

/// Reads every array (field, point, cell, points, topology) of a `.vtp` with appended raw or
/// base64 data, keyed by "Section/Name" (e.g. "PointData/radius", "Lines/offsets").
fn read_own(path: &Path) -> (String, HashMap<String, (usize, Vals)>) {
    use base64::Engine;
    let bytes = std::fs::read(path).unwrap();
    let marker = b"<AppendedData encoding=\"";
    let at = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("appended data");
    let head = String::from_utf8(bytes[..at].to_vec()).unwrap();
    let enc_end = at
        + marker.len()
        + bytes[at + marker.len()..]
            .iter()
            .position(|&b| b == b'"')
            .unwrap();
    let encoding = String::from_utf8(bytes[at + marker.len()..enc_end].to_vec()).unwrap();
    let underscore = enc_end + bytes[enc_end..].iter().position(|&b| b == b'_').unwrap();
    let data = &bytes[underscore + 1..];
    assert!(head.contains("header_type=\"UInt64\""));
    assert!(head.contains("byte_order=\"LittleEndian\""));
    assert!(!head.contains("compressor"), "no compressor is claimed");

    let mut out = HashMap::new();
    let mut section = String::new();
    for raw in head.split('<').skip(1) {
        let tag = raw.trim_end();
        let name = tag.split([' ', '>', '/']).next().unwrap();
        if !(name == "DataArray" || name == "Array") {
            if !name.is_empty() && !tag.starts_with('/') && !tag.starts_with('?') {
                section = name.to_string();
            }
            continue;
        }
        assert_eq!(attr(tag, "format"), Some("appended"));
        let offset: usize = attr(tag, "offset").unwrap().parse().unwrap();
        let ncomp: usize = attr(tag, "NumberOfComponents").map_or(1, |s| s.parse().unwrap());
        let ty = attr(tag, "type").unwrap();
        let key = format!("{section}/{}", attr(tag, "Name").unwrap());
        let payload: Vec<u8> = match encoding.as_str() {
            "raw" => {
                let n = u64::from_le_bytes(data[offset..offset + 8].try_into().unwrap()) as usize;
                data[offset + 8..offset + 8 + n].to_vec()
            }
            "base64" => {
                let end = offset
                    + data[offset..]
                        .iter()
                        .position(|&b| {
                            !(b.is_ascii_alphanumeric() || b == b'+' || b == b'/' || b == b'=')
                        })
                        .unwrap();
                // Our writer puts arrays back to back; each ends at its own padding or at the
                // next array's offset, so decode the first 12 chars for the length first.
                let first = base64::engine::general_purpose::STANDARD
                    .decode(&data[offset..offset + 12])
                    .unwrap();
                let n = u64::from_le_bytes(first[..8].try_into().unwrap()) as usize;
                let chars = (8 + n).div_ceil(3) * 4;
                assert!(offset + chars <= end);
                let all = base64::engine::general_purpose::STANDARD
                    .decode(&data[offset..offset + chars])
                    .unwrap();
                all[8..8 + n].to_vec()
            }
            other => panic!("unknown encoding {other}"),
        };
        let vals = match ty {
            "Float64" => Vals::F64(
                payload
                    .chunks_exact(8)
                    .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
                    .collect(),
            ),
            "Int64" => Vals::I64(
                payload
                    .chunks_exact(8)
                    .map(|b| i64::from_le_bytes(b.try_into().unwrap()))
                    .collect(),
            ),
            "String" => {
                assert_eq!(name, "Array");
                assert_eq!(payload.last(), Some(&0));
                Vals::Str(
                    payload[..payload.len() - 1]
                        .split(|&b| b == 0)
                        .map(|s| String::from_utf8(s.to_vec()).unwrap())
                        .collect(),
                )
            }
            other => panic!("unexpected type {other}"),
        };
        if let Some(nt) = attr(tag, "NumberOfTuples") {
            let nt: usize = nt.parse().unwrap();
            let len = match &vals {
                Vals::Str(s) => s.len(),
                Vals::F64(v) => v.len() / ncomp,
                Vals::I64(v) => v.len() / ncomp,
            };
            assert_eq!(len, nt, "{key}");
        }
        out.insert(key, (ncomp, vals));
    }
    (head, out)
}

// ---------------------------------------------------------------- checks

fn flat(v: &[[C64; 3]], f: impl Fn(C64) -> f64) -> Vec<f64> {
    v.iter().flat_map(|x| x.iter().map(|&z| f(z))).collect()
}

/// Eq. 3-4 recomputed from arrays read back: Delta = u_p - u_q - n x (R theta_p + R theta_q),
/// with n from the point coordinates (X_q - X_p) / 2.
fn delta_from_arrays(
    pts: &[f64],
    ure: &[f64],
    uim: &[f64],
    tre: &[f64],
    tim: &[f64],
    p: usize,
    q: usize,
) -> f64 {
    let n: Vec<f64> = (0..3)
        .map(|i| (pts[3 * q + i] - pts[3 * p + i]) / 2.0)
        .collect();
    let u = |a: &[f64], b: &[f64], s: usize, i: usize| C64::new(a[3 * s + i], b[3 * s + i]);
    let s: Vec<C64> = (0..3)
        .map(|i| u(tre, tim, p, i) + u(tre, tim, q, i))
        .collect();
    let nxs = [
        s[2] * n[1] - s[1] * n[2],
        s[0] * n[2] - s[2] * n[0],
        s[1] * n[0] - s[0] * n[1],
    ];
    (0..3)
        .map(|i| (u(ure, uim, p, i) - u(ure, uim, q, i) - nxs[i]).norm_sqr())
        .sum::<f64>()
        .sqrt()
}

fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + y.abs()),
            "{what}[{i}]: {x} vs {y}"
        );
    }
}

#[test]
fn base64_mode_reads_back_in_vtkio_with_the_same_values() {
    let dir = tmpdir("b64");
    let mode = sample(3, c(1.25, 0.01));
    let opts = VtkOptions {
        encoding: Encoding::Base64,
        ..Default::default()
    };
    let path = dir.join("m.vtp");
    let size = write_mode_vtp(&path, &mode, &opts).unwrap();
    assert_eq!(size, std::fs::metadata(&path).unwrap().len());
    let r = read_vtkio(&path);
    let n = mode.len();
    assert_eq!(n, 32);
    let pts: Vec<f64> = mode.positions.iter().flatten().copied().collect();
    assert_eq!(r.points, pts);
    assert_eq!(r.point["radius"], (1, vec![1.0; n]));
    assert_eq!(
        r.point["displacement"],
        (3, flat(&mode.displacement, |z| z.re))
    );
    assert_eq!(
        r.point["displacement_re"],
        (3, flat(&mode.displacement, |z| z.re))
    );
    assert_eq!(
        r.point["displacement_im"],
        (3, flat(&mode.displacement, |z| z.im))
    );
    assert_eq!(r.point["rotation_re"], (3, flat(&mode.rotation, |z| z.re)));
    assert_eq!(r.point["rotation_im"], (3, flat(&mode.rotation, |z| z.im)));
    // One vertex per sphere.
    assert_eq!(r.verts.0, (0..n as u64).collect::<Vec<_>>());
    assert_eq!(r.verts.1, (1..=n as u64).collect::<Vec<_>>());
    // Lines: the contacts; cell data NaN on vertices, |Delta| on lines.
    let contacts = mode.contacts.as_ref().unwrap();
    assert!(!contacts.is_empty());
    assert_eq!(r.lines.1.len(), contacts.len());
    let (nc, rel) = &r.cell["relative_displacement"];
    assert_eq!(*nc, 1);
    assert_eq!(rel.len(), n + contacts.len());
    assert!(rel[..n].iter().all(|x| x.is_nan()));
    let (_, ure) = &r.point["displacement_re"];
    let (_, uim) = &r.point["displacement_im"];
    let (_, tre) = &r.point["rotation_re"];
    let (_, tim) = &r.point["rotation_im"];
    for (l, ct) in contacts.iter().enumerate() {
        let (p, q) = (r.lines.0[2 * l] as usize, r.lines.0[2 * l + 1] as usize);
        assert_eq!((p, q), (ct.a, ct.b));
        let want = delta_from_arrays(&r.points, ure, uim, tre, tim, p, q);
        assert!(
            (rel[n + l] - want).abs() < 1e-12,
            "contact {l}: {} vs {want}",
            rel[n + l]
        );
    }
    // A travelling wave strains the packing: the relative displacements are not all zero.
    assert!(rel[n..].iter().any(|&x| x > 1e-3));
}

#[test]
fn raw_and_base64_files_hold_identical_arrays_and_field_data() {
    let dir = tmpdir("raw");
    let mode = sample(7, c(0.8, 0.02));
    let mut files = Vec::new();
    for enc in [Encoding::Raw, Encoding::Base64] {
        let p = dir.join(format!("{enc:?}.vtp"));
        write_mode_vtp(
            &p,
            &mode,
            &VtkOptions {
                encoding: enc,
                contacts: true,
            },
        )
        .unwrap();
        files.push(read_own(&p));
    }
    // Bitwise equal (Debug form, so that the NaNs of the vertex cells compare equal too).
    let sorted = |m: &HashMap<String, (usize, Vals)>| {
        format!(
            "{:?}",
            m.iter().collect::<std::collections::BTreeMap<_, _>>()
        )
    };
    assert_eq!(sorted(&files[0].1), sorted(&files[1].1));
    let (head, a) = &files[0];
    assert!(head.contains("<PointData Scalars=\"radius\" Vectors=\"displacement\">"));
    assert_eq!(a["FieldData/omega"], (2, Vals::F64(vec![0.8, 0.02])));
    assert_eq!(a["FieldData/backward_error"], (1, Vals::F64(vec![3.5e-15])));
    assert_eq!(a["FieldData/mode_index"], (1, Vals::I64(vec![7])));
    assert_eq!(a["FieldData/k"], (3, Vals::F64(RK.to_vec())));
    assert_eq!(a["FieldData/weight"], (1, Vals::F64(vec![0.875])));
    assert_eq!(a["FieldData/branch"], (1, Vals::Str(vec!["TA".into()])));
    let n = mode.len();
    assert_eq!(
        a["PointData/displacement"].1.f64(),
        flat(&mode.displacement, |z| z.re)
    );
    assert_eq!(
        a["PointData/rotation_im"].1.f64(),
        flat(&mode.rotation, |z| z.im)
    );
    let amp: Vec<f64> = mode
        .displacement
        .iter()
        .map(|u| u.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt())
        .collect();
    assert_close(&a["PointData/amplitude"].1.f64(), &amp, 1e-15, "amplitude");
    assert_eq!(a["Verts/offsets"].1.f64().len(), n);
    let rel = a["CellData/relative_displacement"].1.f64();
    assert_close(
        &rel[n..],
        &relative_displacement_magnitudes(&mode),
        1e-15,
        "rel",
    );
    // Points are the sphere centres; bloch_phase is arg exp(-j k.X).
    let pts = a["Points/Points"].1.f64();
    let ph = a["PointData/bloch_phase"].1.f64();
    for i in 0..n {
        let kx: f64 = (0..3).map(|j| RK[j] * pts[3 * i + j]).sum();
        let e = C64::from_polar(1.0, -kx);
        assert!((C64::from_polar(1.0, ph[i]) - e).norm() < 1e-12);
    }
}

#[test]
fn bloch_block_is_u0_exp_minus_jkx_and_bloch_periodic() {
    for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let m = bloch_mode_shape(&lat, RK, U0, [3, 2, 2], info(0, c(1.0, 0.0))).unwrap();
        let a = lat.cubic_cell_edge().unwrap();
        let per_cell = m.len() / 12;
        assert_eq!(m.len() % 12, 0);
        assert_eq!(m.info.k, Some(RK));
        for (i, x) in m.positions.iter().enumerate() {
            let e = C64::from_polar(1.0, -(RK[0] * x[0] + RK[1] * x[1] + RK[2] * x[2]));
            for j in 0..3 {
                assert!((m.displacement[i][j] - U0[j] * e).norm() < 1e-14);
                assert!((m.rotation[i][j] - U0[3 + j] * e).norm() < 1e-14);
            }
        }
        // The sphere one cell along x (x fastest in the block order) carries the Bloch factor.
        let shift = C64::from_polar(1.0, -RK[0] * a);
        for i in 0..per_cell {
            let j = i + per_cell;
            assert!((m.positions[j][0] - m.positions[i][0] - a).abs() < 1e-12);
            for d in 0..3 {
                assert!((m.displacement[j][d] - m.displacement[i][d] * shift).norm() < 1e-14);
            }
        }
        // Contacts are at distance 2 along the normal; interior spheres have Z of them.
        let cs = m.contacts.as_ref().unwrap();
        let mut count = vec![0usize; m.len()];
        for ct in cs {
            let d: f64 = (0..3)
                .map(|j| (m.positions[ct.b][j] - m.positions[ct.a][j]).powi(2))
                .sum();
            assert!((d.sqrt() - 2.0).abs() < 1e-12);
            count[ct.a] += 1;
            count[ct.b] += 1;
        }
        assert!(count.iter().all(|&z| z <= lat.coordination()));
        assert!(count.contains(&lat.coordination()) || lat.kind().to_string() != "fcc");
    }
}

#[test]
fn relative_displacement_follows_eq_3_4_by_hand() {
    // Two unit spheres along x. u_p = (0, 1, 0), u_q = 0, theta_p = theta_q = (0, 0, 0.5j):
    // n x (R theta_p + R theta_q) = e_x x (0, 0, j) = (0, -j, 0), so Delta = (0, 1 + j, 0).
    let mode = ModeShape {
        positions: vec![[0.0; 3], [2.0, 0.0, 0.0]],
        radius: vec![1.0, 1.0],
        displacement: vec![[c(0., 0.), c(1., 0.), c(0., 0.)], [c(0., 0.); 3]],
        rotation: vec![[c(0., 0.), c(0., 0.), c(0., 0.5)]; 2],
        contacts: Some(vec![Contact {
            a: 0,
            b: 1,
            normal: [1.0, 0.0, 0.0],
        }]),
        point_scalars: vec![],
        info: info(0, c(1.0, 0.0)),
    };
    let d = contact_relative_displacement(&mode, &mode.contacts.as_ref().unwrap()[0]);
    assert_eq!(d, [c(0., 0.), c(1., 1.), c(0., 0.)]);
    assert!((relative_displacement_magnitudes(&mode)[0] - 2f64.sqrt()).abs() < 1e-15);
    // A rigid translation strains nothing.
    let mut rigid = mode.clone();
    rigid.displacement = vec![[c(0.3, 0.1), c(-0.2, 0.0), c(0.0, 1.0)]; 2];
    rigid.rotation = vec![[c(0., 0.); 3]; 2];
    assert!(relative_displacement_magnitudes(&rigid)[0] < 1e-15);
    // So does a rigid rotation theta: u = theta x X, equal rotations.
    let th = [c(0.1, 0.0), c(0.0, 0.2), c(-0.3, 0.1)];
    let cross = |x: [f64; 3]| {
        [
            th[1] * x[2] - th[2] * x[1],
            th[2] * x[0] - th[0] * x[2],
            th[0] * x[1] - th[1] * x[0],
        ]
    };
    let mut rot = mode.clone();
    rot.displacement = rot.positions.iter().map(|&x| cross(x)).collect();
    rot.rotation = vec![th; 2];
    assert!(relative_displacement_magnitudes(&rot)[0] < 1e-15);
}

fn read_pvd(path: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains("type=\"Collection\""));
    text.split("<DataSet")
        .skip(1)
        .map(|t| {
            (
                attr(t, "timestep").unwrap().parse().unwrap(),
                attr(t, "file").unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn modes_pvd_is_ordered_by_re_omega_with_distinct_timesteps() {
    let dir = tmpdir("pvd");
    // Out of order, with a degenerate pair (Re w equal) and a rigid-body mode.
    let ws = [
        c(2.0, 0.1),
        c(0.5, 0.0),
        c(1.0, 0.02),
        c(1.0, 0.03),
        c(0.0, 0.0),
    ];
    let modes: Vec<ModeShape> = ws.iter().enumerate().map(|(i, &w)| sample(i, w)).collect();
    let opts = VtkOptions {
        encoding: Encoding::Base64,
        ..Default::default()
    };
    let w = write_modes(&dir, &modes, &opts).unwrap();
    assert_eq!(w.collection, dir.join("modes.pvd"));
    assert_eq!(w.pieces.len(), 5);
    let entries = read_pvd(&w.collection);
    let files: Vec<&str> = entries.iter().map(|e| e.1.as_str()).collect();
    assert_eq!(
        files,
        [
            "mode_0004.vtp",
            "mode_0001.vtp",
            "mode_0002.vtp",
            "mode_0003.vtp",
            "mode_0000.vtp"
        ]
    );
    let ts: Vec<f64> = entries.iter().map(|e| e.0).collect();
    assert!(ts.windows(2).all(|p| p[1] > p[0]), "{ts:?}");
    assert_eq!(ts[0], 0.0);
    assert_eq!(ts[1], 0.5);
    assert_eq!(ts[2], 1.0);
    assert!(ts[3] > 1.0 && ts[3] < 1.0 + 1e-6);
    assert_eq!(ts[4], 2.0);
    assert_eq!(
        mode_timesteps(&modes)
            .iter()
            .map(|x| x.1)
            .collect::<Vec<_>>(),
        ts
    );
    let mut total = std::fs::metadata(&w.collection).unwrap().len();
    for (_, f) in &entries {
        let p = dir.join(f);
        total += std::fs::metadata(&p).unwrap().len();
        let r = read_vtkio(&p);
        assert_eq!(r.points.len(), 3 * modes[0].len());
    }
    assert_eq!(total, w.bytes);
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
    // Writing again overwrites in place.
    write_modes(&dir, &modes[..2], &opts).unwrap();
    assert_eq!(read_pvd(&w.collection).len(), 2);
}

#[test]
fn phase_series_frames_are_the_real_motion_over_one_period() {
    let dir = tmpdir("phase");
    let w = c(1.5, 0.06);
    let mode = sample(2, w);
    for with_decay in [false, true] {
        let out = write_phase_series(&dir, &mode, 8, with_decay, &VtkOptions::default()).unwrap();
        assert_eq!(out.collection, dir.join("mode_0002_phase.pvd"));
        let entries = read_pvd(&out.collection);
        assert_eq!(entries.len(), 8);
        for (f, (t, file)) in entries.iter().enumerate() {
            assert_eq!(*t, f as f64 / 8.0);
            assert_eq!(file, &format!("mode_0002_phase_{f:04}.vtp"));
            let (_, a) = read_own(&dir.join(file));
            let decay = if with_decay {
                (-2.0 * PI * t * w.im / w.re).exp()
            } else {
                1.0
            };
            let e = C64::from_polar(decay, 2.0 * PI * t);
            let want: Vec<f64> = flat(&mode.displacement, |z| (z * e).re);
            assert_close(&a["PointData/displacement"].1.f64(), &want, 1e-14, "disp");
            let want_rot: Vec<f64> = flat(&mode.rotation, |z| (z * e).re);
            assert_close(&a["PointData/rotation"].1.f64(), &want_rot, 1e-14, "rot");
            assert_close(
                &a["FieldData/decay_factor"].1.f64(),
                &[decay],
                1e-15,
                "decay",
            );
            assert_eq!(a["FieldData/phase_time"].1.f64(), vec![*t]);
            if f == 2 && !with_decay {
                // A quarter period: Re[U j] = -Im U.
                assert_close(
                    &want,
                    &flat(&mode.displacement, |z| -z.im),
                    1e-14,
                    "quarter",
                );
            }
            // Instantaneous contact strain |Re(Delta e)|, never above |Delta| * decay.
            let n = mode.len();
            let rel = a["CellData/relative_displacement"].1.f64();
            for (l, full) in relative_displacement_magnitudes(&mode).iter().enumerate() {
                assert!(rel[n + l] <= full * decay + 1e-14);
            }
        }
    }
    // Negative Re w turns backwards; an overdamped mode with decay spans one e-folding time.
    let (phi, d) = phase_frame_factors(c(-2.0, 0.0), 0.25, true);
    assert!((phi + PI / 2.0).abs() < 1e-15 && d == 1.0);
    let (phi, d) = phase_frame_factors(c(0.0, 0.7), 0.5, true);
    assert!(phi == 0.0 && (d - (-0.5f64).exp()).abs() < 1e-15);
    assert!(write_phase_series(&dir, &mode, 0, false, &VtkOptions::default()).is_err());
}

#[test]
fn contacts_can_be_left_out() {
    let dir = tmpdir("nocontacts");
    let mode = sample(0, c(1.0, 0.0));
    let p = dir.join("m.vtp");
    let opts = VtkOptions {
        encoding: Encoding::Base64,
        contacts: false,
    };
    write_mode_vtp(&p, &mode, &opts).unwrap();
    let r = read_vtkio(&p);
    assert!(r.lines.1.is_empty());
    assert!(r.cell.is_empty());
    assert_eq!(r.verts.1.len(), mode.len());
}

#[test]
fn malformed_shapes_are_errors_and_write_nothing() {
    let dir = tmpdir("bad");
    let good = sample(0, c(1.0, 0.0));
    let p = dir.join("bad.vtp");
    let mut m = good.clone();
    m.radius.pop();
    assert!(write_mode_vtp(&p, &m, &VtkOptions::default()).is_err());
    let mut m = good.clone();
    m.contacts.as_mut().unwrap()[0].b = 10_000;
    assert!(write_mode_vtp(&p, &m, &VtkOptions::default()).is_err());
    let mut m = good.clone();
    m.displacement[3][1] = c(f64::NAN, 0.0);
    assert!(write_mode_vtp(&p, &m, &VtkOptions::default()).is_err());
    let mut m = good.clone();
    m.point_scalars
        .push(("radius".into(), vec![0.0; good.len()]));
    assert!(write_mode_vtp(&p, &m, &VtkOptions::default()).is_err());
    assert!(!p.exists());
    // Two modes with one index would share a file.
    assert!(write_modes(&dir, &[good.clone(), good], &VtkOptions::default()).is_err());
    // A generalised vector [u; R theta] with R = 2 gives theta = (R theta) / 2.
    let g = [[
        c(1., 0.),
        c(0., 1.),
        c(0., 0.),
        c(2., 0.),
        c(0., 4.),
        c(-2., 2.),
    ]];
    let s = ModeShape::from_generalised(vec![[0.0; 3]], vec![2.0], &g, info(0, c(1., 0.))).unwrap();
    assert_eq!(s.rotation[0], [c(1., 0.), c(0., 2.), c(-1., 1.)]);
    assert!(ModeShape::from_generalised(vec![[0.0; 3]], vec![], &g, info(0, c(1., 0.))).is_err());
}

#[test]
fn larger_blocks_of_every_lattice_round_trip_in_vtkio() {
    let dir = tmpdir("larger");
    for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let mode = bloch_mode_shape(&lat, RK, U0, [6, 5, 4], info(1, c(0.7, 0.01))).unwrap();
        let p = dir.join(format!("{}.vtp", lat.kind()));
        let opts = VtkOptions {
            encoding: Encoding::Base64,
            ..Default::default()
        };
        write_mode_vtp(&p, &mode, &opts).unwrap();
        let r = read_vtkio(&p);
        let pts: Vec<f64> = mode.positions.iter().flatten().copied().collect();
        assert_eq!(r.points, pts);
        assert_eq!(
            r.point["displacement_im"].1,
            flat(&mode.displacement, |z| z.im)
        );
        let nc = mode.contacts.as_ref().unwrap().len();
        assert_eq!(r.lines.1.len(), nc);
        let rel = &r.cell["relative_displacement"].1;
        assert_eq!(
            &rel[mode.len()..],
            &relative_displacement_magnitudes(&mode)[..]
        );
    }
}
