//! Size and speed of the VTK mode writer, and a small demo set for ParaView.
//!
//! `cargo run --release --example bench_vtk` writes a 100,800-sphere FCC block (30 x 30 x 28
//! cells) with random-phase complex displacements and rotations and its ~590,000 contacts,
//! three times per encoding, and prints the median time and the file size (`--out DIR` keeps
//! the files there).
//!
//! `cargo run --release --example bench_vtk -- --demo DIR` instead writes small demo sets
//! that `tests/paraview_check.py` opens in ParaView: `DIR/raw/modes.pvd` (three Bloch modes
//! of an FCC block, raw appended data), `DIR/base64/modes.pvd` (the same, base64) and
//! `DIR/phase/mode_0002_phase.pvd` (a damped travelling mode, 24 frames with decay) and
//! `DIR/degenerate/modes.pvd` (the same shapes with a repeated Re w and a w = 0 mode).

use grainwave::io::vtk::{
    bloch_mode_shape, write_mode_vtp, write_modes, write_phase_series, Encoding, ModeInfo,
    ModeShape, VtkOptions, DEFAULT_PHASE_FRAMES,
};
use grainwave::model::Lattice;
use num_complex::Complex64 as C64;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn c(re: f64, im: f64) -> C64 {
    C64::new(re, im)
}

/// A demo mode: index, R k, U0 = [u; R theta], omega, branch.
type DemoSpec = (usize, [f64; 3], [C64; 6], C64, &'static str);

/// The demo modes: a longitudinal and a transverse wave along x and a damped mixed one.
fn demo_modes() -> Vec<ModeShape> {
    let lat = Lattice::fcc();
    let z = c(0.0, 0.0);
    let specs: [DemoSpec; 3] = [
        (
            0,
            [0.35, 0.0, 0.0],
            [c(0.25, 0.0), z, z, z, z, z],
            c(0.42, 0.004),
            "LA",
        ),
        (
            1,
            [0.35, 0.0, 0.0],
            [z, c(0.2, 0.05), z, z, z, c(0.1, 0.0)],
            c(0.3, 0.002),
            "TA",
        ),
        (
            2,
            [0.25, 0.25, 0.0],
            [
                c(0.15, 0.05),
                c(-0.1, 0.12),
                c(0.08, 0.0),
                c(0.05, 0.0),
                z,
                c(0.0, -0.1),
            ],
            c(1.1, 0.06),
            "LO",
        ),
    ];
    specs
        .iter()
        .map(|&(index, rk, u0, omega, branch)| {
            let info = ModeInfo {
                omega,
                backward_error: 1e-15,
                k: None,
                weight: Some(1.0),
                branch: Some(branch.into()),
                index,
            };
            bloch_mode_shape(&lat, rk, u0, [4, 4, 3], info).expect("demo mode")
        })
        .collect()
}

fn demo(dir: &Path) {
    let modes = demo_modes();
    for (sub, encoding) in [("raw", Encoding::Raw), ("base64", Encoding::Base64)] {
        let opts = VtkOptions {
            encoding,
            ..Default::default()
        };
        let w = write_modes(&dir.join(sub), &modes, &opts).expect("write modes");
        println!(
            "{} ({} files, {} bytes)",
            w.collection.display(),
            w.pieces.len(),
            w.bytes
        );
    }
    // Degenerate modes (equal Re w, as a TA pair) and a rigid-body mode (w = 0): modes.pvd
    // must keep them apart so that Animate Modes can select each.
    let mut degenerate = modes.clone();
    degenerate[0].info.omega = C64::new(0.0, 0.0);
    degenerate[1].info.omega = C64::new(0.5, 0.001);
    degenerate[2].info.omega = C64::new(0.5, 0.002);
    let w = write_modes(&dir.join("degenerate"), &degenerate, &VtkOptions::default())
        .expect("write degenerate modes");
    println!(
        "{} ({} files, {} bytes)",
        w.collection.display(),
        w.pieces.len(),
        w.bytes
    );
    let w = write_phase_series(
        &dir.join("phase"),
        &modes[2],
        DEFAULT_PHASE_FRAMES,
        true,
        &VtkOptions::default(),
    )
    .expect("write phase series");
    println!(
        "{} ({} frames, {} bytes)",
        w.collection.display(),
        w.pieces.len(),
        w.bytes
    );
}

/// A small deterministic generator (SplitMix64), so that the benchmark needs no crates.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn complex(&mut self) -> C64 {
        C64::from_polar(self.next(), 2.0 * std::f64::consts::PI * self.next())
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench(keep: Option<&Path>) {
    let t0 = Instant::now();
    let info = ModeInfo {
        omega: c(1.234, 0.01),
        backward_error: 1e-14,
        branch: Some("TO".into()),
        ..Default::default()
    };
    let z = c(0.0, 0.0);
    let mut mode = bloch_mode_shape(
        &Lattice::fcc(),
        [0.1, 0.2, 0.3],
        [c(1.0, 0.0), z, z, z, z, z],
        [30, 30, 28],
        info,
    )
    .expect("block");
    let mut rng = Rng(42);
    for u in mode.displacement.iter_mut().chain(mode.rotation.iter_mut()) {
        *u = [rng.complex(), rng.complex(), rng.complex()];
    }
    let n = mode.len();
    let nc = mode.contacts.as_ref().map_or(0, Vec::len);
    println!(
        "FCC block: {n} spheres, {nc} contacts (built in {:.3} s)",
        t0.elapsed().as_secs_f64()
    );
    let dir: PathBuf = match keep {
        Some(d) => d.to_path_buf(),
        None => std::env::temp_dir().join(format!("grainwave_bench_vtk_{}", std::process::id())),
    };
    println!("{:<28} {:>12} {:>10}", "variant", "size (MB)", "time (s)");
    for (label, encoding, contacts) in [
        ("raw, with contacts", Encoding::Raw, true),
        ("raw, no contacts", Encoding::Raw, false),
        ("base64, with contacts", Encoding::Base64, true),
    ] {
        let opts = VtkOptions { encoding, contacts };
        let path = dir.join(format!("mode_{}.vtp", label.replace([',', ' '], "_")));
        let mut times = Vec::new();
        let mut size = 0;
        for _ in 0..3 {
            let t = Instant::now();
            size = write_mode_vtp(&path, &mode, &opts).expect("write");
            times.push(t.elapsed().as_secs_f64());
        }
        println!(
            "{label:<28} {:>12.1} {:>10.3}",
            size as f64 / 1e6,
            median(times)
        );
    }
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.iter().position(|a| a == "--demo") {
        Some(i) => {
            let dir = args.get(i + 1).expect("--demo needs a folder");
            demo(Path::new(dir));
        }
        None => {
            let keep = args
                .iter()
                .position(|a| a == "--out")
                .map(|i| Path::new(args.get(i + 1).expect("--out needs a folder")).to_path_buf());
            bench(keep.as_deref())
        }
    }
}
