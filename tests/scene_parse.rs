//! Scene files: every key parses into checked values; bad scenes give errors that name the key
//! and its line; Hertz-Mindlin formulas.

use grainwave::finite::Boundary;
use grainwave::io::scene::{
    contact_force_from_pressure, hertz_mindlin, BlochPath, Scene, SceneError, StiffnessSource,
    VtkSelection,
};
use grainwave::io::vtk::Encoding;
use grainwave::model::{ContactLaw, Lattice, LatticeKind, Scales};

fn parse(src: &str) -> Result<Scene, SceneError> {
    Scene::parse(src, "scene.toml", "stem")
}

fn err(src: &str) -> SceneError {
    match parse(src) {
        Ok(_) => panic!("scene should be refused:\n{src}"),
        Err(e) => e,
    }
}

/// Asserts the error's text names `key` and, if given, the line.
fn assert_err(src: &str, key: &str, line: Option<usize>) -> String {
    let e = err(src);
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("`{key}`")),
        "{msg} should name `{key}`"
    );
    if let Some(l) = line {
        assert_eq!(e.line, Some(l), "{msg}");
        assert!(msg.starts_with(&format!("scene.toml line {l}: ")), "{msg}");
    }
    msg
}

const FULL: &str = r#"
name = "full"
description = "every key"

[model]
lattice = "bcc"

[model.particle]
q = 0.5

[model.contact]
zeta = 0.1
rk = 0.7
rd = 0.3

[block]
cells = [2, 3, 4]
boundary = ["periodic", "periodic", "periodic"]
reduce = false

[bloch]
direction = [1, 1, 0]
khat = [0.1, 0.9]
count = 7
spacing = "log"
all_roots = true

[modes]
target = 0.8
nev = 9
tol = 1e-9
direction = [0, 0, 1]
dense = true

[validate]
tol = 1e-5

[vtk]
modes = [0, 2]
bloch_points = ["H", "N"]
bloch_cells = [2, 2, 3]
contacts = false
encoding = "base64"
phase_frames = 6

[plots]
bloch = false
modes = true
"#;

#[test]
fn every_key_parses() {
    let s = parse(FULL).unwrap();
    assert_eq!(s.name, "full");
    assert_eq!(s.description.as_deref(), Some("every key"));
    assert_eq!(s.model.lattice.kind(), LatticeKind::Bcc);
    assert_eq!(s.model.q, 0.5);
    assert_eq!(
        s.model.law,
        ContactLaw::nondimensional(0.1, 0.7, 0.3).unwrap()
    );
    assert!(s.physical.is_none());
    assert_eq!(s.stiffness_source, StiffnessSource::Ratio);
    let b = s.block.unwrap();
    assert_eq!(b.cells, [2, 3, 4]);
    assert_eq!(b.boundary, [Boundary::Periodic; 3]);
    assert!(!b.reduce);
    let bl = s.bloch.unwrap();
    assert!(bl.all_roots);
    assert_eq!(
        bl.path,
        BlochPath::Line {
            direction: [1.0, 1.0, 0.0],
            start: 0.1,
            stop: 0.9,
            count: 7,
            log: true
        }
    );
    let m = s.modes.unwrap();
    assert_eq!(
        (m.target, m.nev, m.tol, m.direction, m.dense, m.window),
        (0.8, 9, 1e-9, Some([0.0, 0.0, 1.0]), true, None)
    );
    assert_eq!(s.validate.unwrap().tol, 1e-5);
    let v = s.vtk.unwrap();
    assert_eq!(v.modes, Some(VtkSelection::Indices(vec![0, 2])));
    assert_eq!(v.bloch_points, vec!["H".to_string(), "N".to_string()]);
    assert_eq!(v.bloch_cells, [2, 2, 3]);
    assert!(!v.contacts);
    assert_eq!(v.encoding, Encoding::Base64);
    assert_eq!(v.phase_frames, 6);
    let p = s.plots.unwrap();
    assert!(!p.bloch && p.modes);
}

#[test]
fn defaults_and_name_from_stem() {
    let s = parse("[model]\nlattice = \"sc\"\n").unwrap();
    assert_eq!(s.name, "stem");
    assert_eq!(s.model.q, 0.4);
    assert_eq!(
        s.model.law,
        ContactLaw::nondimensional(0.05, 1.0, 1.0).unwrap()
    );
    assert!(s.block.is_none() && s.bloch.is_none() && s.modes.is_none());
    // path as a list, default points; cells as one number, boundary per axis
    let s = parse(
        "[model]\nlattice = \"fcc\"\n[block]\ncells = 2\nboundary = [\"periodic\", \"free\", \"free\"]\n\
         [bloch]\npath = [\"G\", \"X\", \"W\"]\n[modes]\nwindow = [0.5, 1.5]\n[plots]\n[vtk]\n",
    )
    .unwrap();
    let b = s.block.unwrap();
    assert_eq!(b.cells, [2, 2, 2]);
    assert_eq!(
        b.boundary,
        [Boundary::Periodic, Boundary::Free, Boundary::Free]
    );
    assert!(b.reduce);
    assert_eq!(
        s.bloch.unwrap().path,
        BlochPath::Symmetry {
            names: vec!["G".into(), "X".into(), "W".into()],
            points: 50
        }
    );
    let m = s.modes.unwrap();
    assert_eq!(m.window, Some((0.5, 1.5)));
    assert_eq!(m.target, 1.0);
    let p = s.plots.unwrap();
    assert!(p.bloch && p.modes);
    assert_eq!(s.vtk.unwrap().modes, Some(VtkSelection::First(4)));
}

#[test]
fn custom_normals() {
    let s = parse(
        "[model]\nnormals = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]\n",
    )
    .unwrap();
    assert_eq!(s.model.lattice.kind(), LatticeKind::Custom);
    assert_eq!(s.model.lattice.coordination(), 6);
    assert_err("[model]\nnormals = [[1, 0, 0]]\n", "normals", Some(2));
}

#[test]
fn physical_dashpots() {
    let (r, m, kn) = (2e-3, 3e-5, 4e6);
    let src = format!(
        "[model]\nlattice = \"fcc\"\n[model.particle]\nradius = {r:e}\nmass = {m:e}\n\
         [model.contact]\nkn = {kn:e}\nkt = 2e6\ndn = 0.5\ndt = 0.25\n[bloch]\ndirection = [0, 0, 1]\n\
         k_per_m = [10.0, 100.0]\ncount = 3\n[modes]\ntarget_hz = 1000.0\nwindow_hz = [500.0, 2000.0]\n[block]\ncells = 2\n"
    );
    // target with window is fine; nev with window is not
    let s = parse(&src).unwrap();
    let p = s.physical.unwrap();
    assert_eq!(p.scales, Scales::new(r, m, kn).unwrap());
    assert_eq!(
        s.model.law,
        ContactLaw::physical(kn, 2e6, 0.5, 0.25, m).unwrap()
    );
    assert_eq!(s.stiffness_source, StiffnessSource::Given);
    let w_hat = p.scales.omega_hat(2.0 * std::f64::consts::PI * 1000.0);
    let md = s.modes.unwrap();
    assert!((md.target - w_hat).abs() < 1e-15 * w_hat);
    let (a, b) = md.window.unwrap();
    assert!((a - w_hat / 2.0).abs() < 1e-14 && (b - 2.0 * w_hat).abs() < 1e-14);
    match s.bloch.unwrap().path {
        BlochPath::Line { start, stop, .. } => {
            let kh = |k: f64| 2.0 * k * r / std::f64::consts::PI;
            assert!((start - kh(10.0)).abs() < 1e-15 && (stop - kh(100.0)).abs() < 1e-15);
        }
        other => panic!("{other:?}"),
    }
    // density instead of mass, zeta/rd with kn, rk
    let s = parse(
        "[model]\n[model.particle]\nradius = 1e-3\ndensity = 2000\n[model.contact]\nkn = 1e5\nrk = 0.5\nzeta = 0.1\nrd = 0.2\n",
    )
    .unwrap();
    let p = s.physical.unwrap();
    assert!((p.mass - Scales::sphere_mass(1e-3, 2000.0)).abs() < 1e-20);
    assert_eq!(p.kt, 0.5e5);
    assert!((s.model.law.zeta() - 0.1).abs() < 1e-15);
    assert!((s.model.law.rd() - 0.2).abs() < 1e-14);
    assert!((p.dn - 0.2 * (1e5 * p.mass).sqrt()).abs() < 1e-15);
}

#[test]
fn hertz_mindlin_formulas() {
    // kt/kn = 4 G*/E* = 2 (1 - nu)/(2 - nu)
    for nu in [-0.5, 0.0, 0.22, 0.3, 0.49] {
        let h = hertz_mindlin(1e-4, 70e9, nu, 1e-3);
        assert!((h.kt / h.kn - 2.0 * (1.0 - nu) / (2.0 - nu)).abs() < 1e-14);
        assert!((h.kt / h.kn - 4.0 * h.g_star / h.e_star).abs() < 1e-14);
        assert!((h.kn - 2.0 * h.e_star * h.contact_radius).abs() < 1e-9 * h.kn);
    }
    // a^3 = 3 F R* / (4 E*), R* = R/2
    let (r, e, nu, f) = (1e-4, 70e9, 0.22, 1e-3);
    let h = hertz_mindlin(r, e, nu, f);
    let es = e / (2.0 * (1.0 - nu * nu));
    assert!((h.e_star - es).abs() < 1e-6 * es);
    let g = e / (2.0 * (1.0 + nu));
    assert!((h.g_star - g / (2.0 * (2.0 - nu))).abs() < 1e-6 * g);
    let a3 = 3.0 * f * (r / 2.0) / (4.0 * es);
    assert!((h.contact_radius.powi(3) - a3).abs() < 1e-12 * a3);
    // kn grows as F^(1/3)
    let h8 = hertz_mindlin(r, e, nu, 8.0 * f);
    assert!((h8.kn / h.kn - 2.0).abs() < 1e-12);
    // pressure -> force: p = Z F 2R / (6 V)
    for l in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let v = l.volume_per_sphere().unwrap() * r * r * r;
        let z = l.coordination();
        let f = contact_force_from_pressure(1e5, v, r, z);
        let p = z as f64 * f * 2.0 * r / (6.0 * v);
        assert!((p - 1e5).abs() < 1e-9);
    }
}

#[test]
fn glass_beads_scene() {
    let s = Scene::from_file(std::path::Path::new("examples/scenes/glass_beads.toml")).unwrap();
    let p = s.physical.unwrap();
    let h = p.hertz_mindlin.unwrap();
    let r = 1e-4;
    assert!((h.force - 2f64.sqrt() * 1e5 * r * r).abs() < 1e-15);
    let want = hertz_mindlin(r, 70e9, 0.22, h.force);
    assert_eq!((p.kn, p.kt), (want.kn, want.kt));
    assert!((p.mass - Scales::sphere_mass(r, 2500.0)).abs() < 1e-22);
    assert!((s.model.law.rk() - 2.0 * 0.78 / 1.78).abs() < 1e-14);
    assert_eq!(s.stiffness_source, StiffnessSource::HertzMindlin);
    // the default scene parses too
    let d = Scene::from_file(std::path::Path::new("examples/scenes/default.toml")).unwrap();
    assert_eq!(d.name, "default");
    assert!(d.bloch.is_some() && d.modes.is_some() && d.validate.is_some());
    assert!(d.vtk.is_some() && d.plots.is_some() && !d.is_physical());
}

#[test]
fn unknown_keys_name_key_table_and_line() {
    let m = assert_err(
        "[model]\nlattice = \"fcc\"\n\n[model.contact]\nzetta = 0.1\n",
        "zetta",
        Some(5),
    );
    assert!(
        m.contains("unknown key") && m.contains("[model.contact]"),
        "{m}"
    );
    let m = assert_err("colour = 1\n[model]\n", "colour", Some(1));
    assert!(m.contains("top-level"), "{m}");
    let m = assert_err("[model]\n[modes]\ntarget = 1\nnevv = 3\n", "nevv", Some(4));
    assert!(m.contains("[modes]"), "{m}");
    let m = assert_err(
        "[model]\n[model.particle]\nradius = 1e-3\ndensity = 1\n[model.contact]\n\
         hertz_mindlin = { young = 1e9, poison = 0.2, force = 1 }\n",
        "poison",
        Some(6),
    );
    assert!(m.contains("[model.contact.hertz_mindlin]"), "{m}");
    assert_err(
        "[model]\n[unknown_table]\nx = 1\n",
        "unknown_table",
        Some(2),
    );
}

#[test]
fn wrong_types_name_key_and_line() {
    assert_err("[model]\n[model.particle]\nq = \"0.4\"\n", "q", Some(3));
    assert_err("[model]\n[block]\ncells = \"3\"\n", "cells", Some(3));
    assert_err("[model]\n[block]\ncells = [1, 2]\n", "cells", Some(3));
    assert_err("[model]\nlattice = 3\n", "lattice", Some(2));
    assert_err("[model]\nlattice = \"hcp\"\n", "lattice", Some(2));
    assert_err("[model]\n[modes]\ntarget = 1\nnev = 2.5\n", "nev", Some(4));
    assert_err("[model]\n[bloch]\npath = 7\n", "path", Some(3));
    assert_err(
        "[model]\n[block]\ncells = 2\nboundary = \"open\"\n",
        "boundary",
        Some(4),
    );
}

#[test]
fn non_finite_and_out_of_range_values() {
    assert_err("[model]\n[model.contact]\nzeta = nan\n", "zeta", Some(3));
    assert_err("[model]\n[model.contact]\nrk = inf\n", "rk", Some(3));
    assert_err("[model]\n[model.contact]\nzeta = -0.1\n", "zeta", Some(3));
    assert_err("[model]\n[model.particle]\nq = 0\n", "q", Some(3));
    assert_err(
        "[model]\n[model.particle]\nradius = -1\nmass = 1\n[model.contact]\nkn = 1\n",
        "radius",
        Some(3),
    );
    assert_err("[model]\n[block]\ncells = [2, 0, 2]\n", "cells", Some(3));
    assert_err(
        "[model]\n[bloch]\ndirection = [0, 0, 0]\nkhat = [0, 1]\n",
        "direction",
        Some(3),
    );
    assert_err("[model]\n[bloch]\nkhat = [1, 0.5]\n", "khat", Some(3));
    assert_err(
        "[model]\n[bloch]\nkhat = [0, 1]\nspacing = \"log\"\n",
        "khat",
        Some(3),
    );
    assert_err(
        "[model]\n[bloch]\npath = \"G-X\"\npoints = 0\n",
        "points",
        Some(4),
    );
    assert_err(
        "[model]\n[block]\ncells = 1\n[modes]\ntarget = 1\ntol = 2\n",
        "tol",
        Some(6),
    );
    assert_err(
        "[model]\n[block]\ncells = 1\n[modes]\nwindow = [2, 1]\n",
        "window",
        Some(5),
    );
    assert_err(
        "[model]\n[model.particle]\nradius = 1e-3\ndensity = 1\n[model.contact.hertz_mindlin]\n\
         young = 1e9\npoisson = 0.7\nforce = 1\n",
        "poisson",
        Some(7),
    );
    assert_err(
        "[model]\n[model.particle]\nradius = 1e-3\ndensity = 1\n[model.contact.hertz_mindlin]\n\
         young = 1e9\npoisson = 0.2\nforce = -1\n",
        "force",
        Some(8),
    );
    assert_err("name = \"../x\"\n[model]\n", "name", Some(1));
}

#[test]
fn contradictions_name_both_keys() {
    let both = |src: &str, a: &str, b: &str| {
        let m = err(src).to_string();
        assert!(
            m.contains(&format!("`{a}`"))
                && m.contains(&format!("`{b}`"))
                && m.contains("contradict"),
            "{m}"
        );
        assert!(m.starts_with("scene.toml line "), "{m}");
    };
    let phys = "[model.particle]\nradius = 1e-3\nmass = 1e-6\n";
    both(
        &format!("[model]\n{phys}[model.contact]\nkn = 1e5\nzeta = 0.1\ndn = 1\ndt = 1\n"),
        "zeta",
        "dn",
    );
    both(
        &format!("[model]\n{phys}[model.contact]\nkn = 1e5\nrd = 0.1\ndn = 1\ndt = 1\n"),
        "rd",
        "dt",
    );
    both(
        "[model]\n[model.particle]\nradius = 1e-3\nmass = 1e-6\ndensity = 2500\n",
        "mass",
        "density",
    );
    both(
        &format!("[model]\n{phys}[model.contact]\nkn = 1e5\nkt = 1e5\nrk = 1\n"),
        "kt",
        "rk",
    );
    both(
        &format!(
            "[model]\n{phys}[model.contact]\nrk = 1\n[model.contact.hertz_mindlin]\nyoung = 1e9\npoisson = 0.2\nforce = 1\n"
        ),
        "hertz_mindlin",
        "rk",
    );
    both(
        &format!(
            "[model]\n{phys}[model.contact.hertz_mindlin]\nyoung = 1e9\npoisson = 0.2\nforce = 1\npressure = 1e5\n"
        ),
        "force",
        "pressure",
    );
    both(
        "[model]\nlattice = \"fcc\"\nnormals = [[1, 0, 0], [-1, 0, 0]]\n",
        "lattice",
        "normals",
    );
    both(
        "[model]\n[bloch]\npath = \"G-X\"\nkhat = [0, 1]\n",
        "path",
        "khat",
    );
    both(
        &format!("[model]\n{phys}[model.contact]\nkn = 1\n[block]\ncells = 1\n[modes]\ntarget = 1\ntarget_hz = 5\n"),
        "target",
        "target_hz",
    );
    both(
        "[model]\n[block]\ncells = 1\n[modes]\nwindow = [0, 1]\nnev = 4\n",
        "window",
        "nev",
    );
}

#[test]
fn missing_requirements_are_named() {
    // physical keys in a non-dimensional scene
    assert_err("[model]\n[model.contact]\nkn = 1e5\n", "kn", Some(3));
    assert_err("[model]\n[model.particle]\nmass = 1e-3\n", "mass", Some(3));
    // physical particle without a stiffness
    assert_err(
        "[model]\n[model.particle]\nradius = 1e-3\nmass = 1e-6\n",
        "radius",
        Some(3),
    );
    assert_err(
        "[model]\n[model.particle]\nradius = 1e-3\n",
        "radius",
        Some(3),
    );
    // studies that need others
    let m = err("[model]\n[modes]\ntarget = 1\n").to_string();
    assert!(m.contains("[modes]") && m.contains("[block]"), "{m}");
    let m = err("[model]\n[block]\ncells = 1\n[vtk]\n").to_string();
    assert!(m.contains("[vtk]") && m.contains("[modes]"), "{m}");
    assert_err(
        "[model]\n[vtk]\nbloch_points = [\"X\"]\nmodes = 2\n",
        "modes",
        Some(4),
    );
    assert_err(
        "[model]\n[vtk]\nbloch_points = [\"Q\"]\n",
        "bloch_points",
        Some(3),
    );
    assert_err(
        "[model]\n[vtk]\nbloch_points = [\"X\"]\nbloch_cells = 0\n",
        "bloch_cells",
        Some(4),
    );
    let s = parse("[model]\n[vtk]\nbloch_points = [\"X\", \"L\"]\n").unwrap();
    let v = s.vtk.unwrap();
    assert_eq!((v.modes, v.bloch_cells), (None, [4, 4, 4]));
    let m =
        err("[model]\n[block]\ncells = 1\nboundary = \"free\"\n[modes]\ntarget = 1\n[validate]\n")
            .to_string();
    assert!(m.contains("[validate]") && m.contains("periodic"), "{m}");
    assert_err("[model]\n[plots]\nbloch = true\n", "bloch", Some(3));
    assert_err(
        "[model]\n[bloch]\ndirection = [0, 0, 1]\nk_per_m = [1, 2]\n",
        "k_per_m",
        Some(4),
    );
    let m = err("[model]\n[bloch]\n").to_string();
    assert!(m.contains("path") && m.contains("khat"), "{m}");
    assert_err(
        "[model]\nnormals = [[1, 0, 0], [-1, 0, 0]]\n[block]\ncells = 1\n",
        "cells",
        Some(4),
    );
    assert_err(
        "[model]\n[model.particle]\nradius = 1e-3\nmass = 1\n[model.contact]\nkn = 1\ndn = 1\n",
        "dn",
        Some(7),
    );
}

#[test]
fn every_toml_example_in_the_docs_parses() {
    let doc = std::fs::read_to_string("docs/scenes.md").unwrap();
    let mut n = 0;
    for (i, block) in doc.split("```toml\n").skip(1).enumerate() {
        let src = block.split("```").next().unwrap();
        Scene::parse(src, &format!("docs/scenes.md example {}", i + 1), "doc")
            .unwrap_or_else(|e| panic!("{e}\n{src}"));
        n += 1;
    }
    assert!(n >= 3, "{n} examples");
}
