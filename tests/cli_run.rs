//! `grainwave run SCENE.toml` as a user runs it: the files a scene asks for with the right
//! headers and units, numbers that agree with the library, skipped/reduced work reported in
//! summary.json, and bad scenes refused with the key named and nothing written.

use grainwave::bloch::{BlochSolver, Branch};
use grainwave::model::{ContactLaw, Lattice, Model};
use std::path::{Path, PathBuf};
use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_grainwave"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainwave_cli_run_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write_scene(dir: &Path, file: &str, text: &str) -> PathBuf {
    let p = dir.join(file);
    std::fs::write(&p, text).unwrap();
    p
}

fn run_scene(scene: &Path, out: &Path) -> (i32, String, String) {
    run(&[
        "run",
        scene.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
        "--quiet",
    ])
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

const TINY: &str = r#"
name = "tiny"
[model]
lattice = "sc"
[model.contact]
zeta = 0.05
rk = 0.5
rd = 0.3
[block]
cells = 2
[bloch]
direction = [0, 0, 1]
khat = [0.1, 0.5]
count = 3
[modes]
target = 1.0
nev = 6
[validate]
[vtk]
modes = 2
phase_frames = 2
[plots]
"#;

#[test]
fn tiny_scene_writes_every_file_with_units() {
    let d = scratch("tiny");
    let scene = write_scene(&d, "tiny.toml", TINY);
    let (code, out, err) = run_scene(&scene, &d.join("out"));
    assert_eq!(code, 0, "{err}");
    assert!(out.is_empty(), "--quiet prints nothing: {out}");
    let o = d.join("out/tiny");
    for f in [
        "bloch.csv",
        "bloch.json",
        "bloch.svg",
        "modes.csv",
        "modes.json",
        "modes.svg",
        "validate.csv",
        "summary.json",
        "report.txt",
        "vtk/modes.pvd",
        "vtk/mode_0000.vtp",
        "vtk/mode_0001.vtp",
        "vtk/mode_0000_phase.pvd",
    ] {
        assert!(o.join(f).is_file(), "{f} missing");
    }
    let (h, rows) = csv(&o.join("bloch.csv"));
    assert_eq!(h[..4], ["Rkx", "Rky", "Rkz", "khat"]);
    assert!(h.contains(&"Re_what".into()) && h.contains(&"Im_what".into()));
    assert_eq!(rows.len(), 3 * 6);
    let (h, rows) = csv(&o.join("modes.csv"));
    assert_eq!(
        h,
        ["index", "Re_what", "Im_what", "backward_error", "cluster"]
    );
    assert!(rows.len() >= 6);
    let s = summary(&o);
    assert_eq!(s["scene"]["name"], "tiny");
    assert!(s["key_figures"]["worst_backward_error"].as_f64().unwrap() < 1e-12);
    let mm = s["key_figures"]["worst_bloch_mismatch"].as_f64().unwrap();
    assert!(mm < 1e-8, "finite vs Bloch mismatch {mm}");
    assert_eq!(s["validate"]["pass"], true);
    assert_eq!(s["validate"]["missing_roots"], 0);
    assert_eq!(s["modes"]["block"]["cells"], serde_json::json!([2, 2, 2]));
    for t in [
        "bloch_s",
        "assembly_s",
        "factorization_s",
        "iteration_s",
        "total_s",
    ] {
        assert!(s["timings"][t].is_number(), "timing {t}");
    }
    let files: Vec<&str> = s["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(files.contains(&"vtk/mode_0001.vtp") && files.contains(&"report.txt"));
    let report = std::fs::read_to_string(o.join("report.txt")).unwrap();
    assert!(report.contains("worst backward error") && report.contains("modes.csv"));
    // validate.csv: the mismatch column agrees with the summary
    let (h, rows) = csv(&o.join("validate.csv"));
    let c = col(&h, "relative_error");
    let worst = rows
        .iter()
        .map(|r| r[c].parse::<f64>().unwrap())
        .fold(0.0, f64::max);
    assert!(worst <= mm * 1.01 + 1e-300);
    let svg = std::fs::read_to_string(o.join("bloch.svg")).unwrap();
    assert!(svg.contains("khat = 2Rk/pi") && svg.contains("Re what"));
    // no staging folders are left behind
    for e in std::fs::read_dir(&o).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.starts_with('.'), "left over {n}");
    }
}

#[test]
fn physical_bloch_only_scene_has_physical_units_and_no_block() {
    let d = scratch("phys");
    let (r, m, kn, kt) = (1e-3, 2e-5, 3e5, 2e5);
    let zeta = 0.05;
    let text = format!(
        "[model]\nlattice = \"fcc\"\n[model.particle]\nradius = {r:e}\nmass = {m:e}\n\
         [model.contact]\nkn = {kn:e}\nkt = {kt:e}\nzeta = {zeta}\nrd = 0.5\n\
         [block]\ncells = 2\n[bloch]\ndirection = [0, 0, 1]\nk_per_m = [100.0, 1000.0]\ncount = 4\n[plots]\n"
    );
    let scene = write_scene(&d, "phys.toml", &text);
    let (code, _, err) = run_scene(&scene, &d.join("out"));
    assert_eq!(code, 0, "{err}");
    let o = d.join("out/phys");
    assert!(!o.join("modes.csv").exists());
    let s = summary(&o);
    let skipped: Vec<String> = s["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["what"].as_str().unwrap().to_string())
        .collect();
    assert!(skipped.contains(&"finite block".into()), "{skipped:?}");
    assert!(s["modes"].is_null());
    assert!(s["timings"]["assembly_s"].is_null(), "no block assembled");
    let (h, rows) = csv(&o.join("bloch.csv"));
    for name in [
        "kx_per_m",
        "k_per_m",
        "f_Hz",
        "omega_rad_per_s",
        "decay_rate_per_s",
    ] {
        assert!(h.contains(&name.into()), "{name} in {h:?}");
    }
    assert!(!h.contains(&"Re_what".into()));
    // numbers: f = what sqrt(kn/m) / (2 pi), decay = Im what sqrt(kn/m), k = R k / R
    let law = ContactLaw::nondimensional(zeta, kt / kn, 0.5).unwrap();
    let solver = BlochSolver::new(Model::new(Lattice::fcc(), law, 0.4).unwrap()).unwrap();
    let (ck, cb, cf, cw, cd) = (
        col(&h, "kz_per_m"),
        col(&h, "branch"),
        col(&h, "f_Hz"),
        col(&h, "omega_rad_per_s"),
        col(&h, "decay_rate_per_s"),
    );
    let scale = (kn / m).sqrt();
    let row = rows.iter().find(|row| row[cb] == "LA").unwrap();
    let k: f64 = row[ck].parse().unwrap();
    assert!((k - 100.0).abs() < 1e-9 * 100.0, "first k {k}");
    let p = solver
        .solve([0.0, 0.0, k * r], Some([0.0, 0.0, 1.0]))
        .unwrap();
    let la = p.modes.iter().find(|m| m.branch == Branch::LA).unwrap();
    let f: f64 = row[cf].parse().unwrap();
    let w: f64 = row[cw].parse().unwrap();
    let dcy: f64 = row[cd].parse().unwrap();
    let want_w = la.root.omega.re * scale;
    assert!((w - want_w).abs() < 1e-9 * want_w, "{w} vs {want_w}");
    assert!((f - want_w / (2.0 * std::f64::consts::PI)).abs() < 1e-9 * f);
    let want_d = la.root.omega.im * scale;
    assert!((dcy - want_d).abs() < 1e-8 * want_d, "{dcy} vs {want_d}");
    let svg = std::fs::read_to_string(o.join("bloch.svg")).unwrap();
    assert!(svg.contains("[Hz]") && svg.contains("[1/m]") && svg.contains("[1/s]"));
}

#[test]
fn direction_reduces_the_block() {
    let d = scratch("reduce");
    let text =
        "[model]\nlattice = \"sc\"\n[model.contact]\nzeta = 0.02\n[block]\ncells = [3, 3, 4]\n\
                [modes]\ntarget = 1\nnev = 4\ndirection = [0, 0, 1]\n[validate]\n";
    let scene = write_scene(&d, "red.toml", text);
    let (code, _, err) = run_scene(&scene, &d.join("out"));
    assert_eq!(code, 0, "{err}");
    let s = summary(&d.join("out/red"));
    assert_eq!(s["reduced"]["from"], serde_json::json!([3, 3, 4]));
    assert_eq!(s["reduced"]["to"], serde_json::json!([1, 1, 4]));
    assert_eq!(s["modes"]["block"]["cells"], serde_json::json!([1, 1, 4]));
    assert_eq!(s["modes"]["block"]["spheres"], 4);
    assert!(s["validate"]["worst_mismatch"].as_f64().unwrap() < 1e-8);
}

#[test]
fn bad_scenes_exit_nonzero_name_the_key_and_write_nothing() {
    let d = scratch("bad");
    let out = d.join("out");
    for (text, want) in [
        ("[model]\n[model.contact]\nzetta = 0.1\n", "line 3: unknown key `zetta`"),
        ("[model]\n[model.contact]\nzeta = nan\n", "line 3: `zeta`"),
        ("[model]\n[block]\ncells = \"3\"\n", "line 3: `cells`"),
        (
            "[model]\n[model.particle]\nradius = 1e-3\nmass = 1\ndensity = 2\n[model.contact]\nkn = 1\n",
            "`mass` and `density`",
        ),
        ("[model]\n[bloch]\npath = \"G-X-Q\"\n", "`path`"),
    ] {
        let scene = write_scene(&d, "bad.toml", text);
        let (code, stdout, err) = run_scene(&scene, &out);
        assert_ne!(code, 0, "{text}");
        assert!(err.contains(want), "{err} should contain {want}");
        assert!(err.contains("bad.toml"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(stdout.is_empty());
        assert!(!out.exists(), "nothing may be written for {text}");
    }
    let (code, _, err) = run(&["run", d.join("missing.toml").to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("missing.toml"), "{err}");
}

#[test]
fn huge_block_is_refused_before_assembly_with_the_estimate() {
    let d = scratch("huge");
    let text = "[model]\nlattice = \"fcc\"\n[block]\ncells = 80\n[modes]\ntarget = 1\n";
    let scene = write_scene(&d, "huge.toml", text);
    let t = std::time::Instant::now();
    let (code, _, err) = run_scene(&scene, &d.join("out"));
    assert_ne!(code, 0);
    assert!(err.contains("refused before assembly"), "{err}");
    assert!(err.contains("GB") && err.contains("MemAvailable"), "{err}");
    assert!(t.elapsed().as_secs_f64() < 10.0, "refused quickly");
    assert!(!d.join("out").exists());
}

#[test]
fn a_failed_run_leaves_earlier_outputs_whole() {
    let d = scratch("keep");
    let out = d.join("out");
    let good =
        "name = \"keep\"\n[model]\nlattice = \"sc\"\n[bloch]\npath = \"G-X-M\"\npoints = 3\n";
    let scene = write_scene(&d, "keep.toml", good);
    assert_eq!(run_scene(&scene, &out).0, 0);
    let before = std::fs::read(out.join("keep/bloch.csv")).unwrap();
    let sum_before = std::fs::read(out.join("keep/summary.json")).unwrap();
    // same name, now with a failing study (vtk index beyond the modes found) after the bloch sweep
    let bad = "name = \"keep\"\n[model]\nlattice = \"sc\"\n[bloch]\npath = \"G-X\"\npoints = 9\n\
               [block]\ncells = 1\n[modes]\ntarget = 1\nnev = 2\n[vtk]\nmodes = [500]\n";
    write_scene(&d, "keep.toml", bad);
    let (code, _, err) = run_scene(&scene, &out);
    assert_ne!(code, 0);
    assert!(err.contains("[vtk]"), "{err}");
    assert_eq!(std::fs::read(out.join("keep/bloch.csv")).unwrap(), before);
    assert_eq!(
        std::fs::read(out.join("keep/summary.json")).unwrap(),
        sum_before
    );
    assert!(!out.join("keep/modes.csv").exists());
}

#[test]
fn check_writes_nothing_and_help_has_examples() {
    let d = scratch("check");
    let scene = write_scene(&d, "c.toml", TINY);
    let (code, out, err) = run(&[
        "run",
        scene.to_str().unwrap(),
        "--output",
        d.join("out").to_str().unwrap(),
        "--check",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["scene"], "tiny");
    assert!(!d.join("out").exists());
    let (_, help, _) = run(&["--help"]);
    assert!(help.contains("run") && help.contains("grainwave run examples/scenes/default.toml"));
    let (_, help, _) = run(&["run", "--help"]);
    assert!(
        help.contains("Examples:") && help.contains("--quiet") && help.contains("docs/scenes.md")
    );
}

#[test]
fn bundled_scenes_run() {
    let d = scratch("bundled");
    let out = d.join("out");
    for name in ["default", "glass_beads"] {
        let scene = PathBuf::from(format!("examples/scenes/{name}.toml"));
        let t = std::time::Instant::now();
        let (code, _, err) = run_scene(&scene, &out);
        assert_eq!(code, 0, "{name}: {err}");
        assert!(
            t.elapsed().as_secs_f64() < 60.0,
            "{name} takes under a minute"
        );
        let s = summary(&out.join(name));
        assert_eq!(s["validate"]["pass"], true, "{name}");
    }
    let s = summary(&out.join("default"));
    assert!(s["vtk"]["files"].as_u64().unwrap() > 4);
    let (h, _) = csv(&out.join("glass_beads/modes.csv"));
    assert!(h.contains(&"f_Hz".into()) && h.contains(&"decay_rate_per_s".into()));
}

#[test]
fn a_rerun_removes_the_files_it_no_longer_writes() {
    let d = scratch("rerun");
    let out = d.join("out");
    let scene = write_scene(&d, "tiny.toml", TINY);
    assert_eq!(run_scene(&scene, &out).0, 0);
    let o = out.join("tiny");
    assert!(o.join("vtk/modes.pvd").is_file() && o.join("modes.csv").is_file());
    std::fs::write(o.join("notes_of_mine.txt"), "keep me").unwrap();
    let bloch_only =
        "name = \"tiny\"\n[model]\nlattice = \"sc\"\n[bloch]\npath = \"G-X\"\npoints = 2\n";
    write_scene(&d, "tiny.toml", bloch_only);
    assert_eq!(run_scene(&scene, &out).0, 0);
    assert!(!o.join("modes.csv").exists() && !o.join("vtk").exists());
    assert!(!o.join("bloch.svg").exists(), "no [plots] now");
    assert!(o.join("bloch.csv").is_file());
    assert!(
        o.join("notes_of_mine.txt").is_file(),
        "unlisted files are left alone"
    );
}

#[test]
fn bloch_point_vtk_needs_no_finite_block() {
    let d = scratch("blochvtk");
    let text =
        "[model]\nlattice = \"bcc\"\n[vtk]\nbloch_points = [\"H\", \"P\"]\nbloch_cells = 2\n";
    let scene = write_scene(&d, "bv.toml", text);
    let (code, _, err) = run_scene(&scene, &d.join("out"));
    assert_eq!(code, 0, "{err}");
    let o = d.join("out/bv");
    for p in ["H", "P"] {
        assert!(o.join(format!("vtk/bloch_{p}/modes.pvd")).is_file());
        for b in 0..6 {
            assert!(o.join(format!("vtk/bloch_{p}/mode_{b:04}.vtp")).is_file());
        }
    }
    let s = summary(&o);
    assert!(s["modes"].is_null());
    assert!(s["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .any(|v| v["what"] == "finite block"));
    assert_eq!(s["vtk"]["files"], 14);
}

/// The solver's notes (here: a target of 0 shifted off the singular K, the deflated zero
/// modes) reach the report; before, `run` kept them only in summary.json, so a cluster warning
/// could go unseen.
#[test]
fn solver_notes_are_in_the_report() {
    let d = scratch("notes");
    let text = "[model]\nlattice = \"bcc\"\n[model.contact]\nzeta = 0.1\nrk = 0.5\nrd = 2\n\
                [block]\ncells = [3, 2, 2]\nboundary = [\"free\", \"periodic\", \"free\"]\n\
                [modes]\ntarget = 0\nnev = 30\n";
    let scene = write_scene(&d, "notes.toml", text);
    let (code, _, err) = run_scene(&scene, &d.join("out"));
    assert_eq!(code, 0, "{err}");
    let report = std::fs::read_to_string(d.join("out/notes/report.txt")).unwrap();
    assert!(
        report.contains("  note: target 0: K is singular"),
        "{report}"
    );
    assert!(
        report.contains("3 rigid translations, 1 rigid rotation and 7 mechanisms"),
        "{report}"
    );
    let s = summary(&d.join("out/notes"));
    let zeros = s["modes"]["messages"].as_array().unwrap().len();
    assert_eq!(report.matches("  note: ").count(), zeros);
}
