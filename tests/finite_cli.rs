//! `grainwave modes` on the command line: output shapes, timings, and bad input refused with
//! a message naming the flag and a non-zero exit (never a panic).

use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_grainwave"))
        .arg("modes")
        .args(args)
        .output()
        .expect("run grainwave");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn json_has_modes_and_timings() {
    let (code, out, err) = run(&[
        "--lattice",
        "fcc",
        "--cells",
        "2,2,1",
        "--boundary",
        "free",
        "--zeta",
        "0.05",
        "--rk",
        "1",
        "--rd",
        "0.5",
        "--target",
        "1",
        "--nev",
        "6",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert!(modes.len() >= 6);
    for m in modes {
        let w = m["omega"].as_array().unwrap();
        assert!(w[0].as_f64().unwrap().is_finite() && w[1].as_f64().unwrap() >= -1e-12);
        assert!(m["backward_error"].as_f64().unwrap() < 1e-10);
    }
    for key in ["assembly", "factorization", "iteration", "total"] {
        assert!(v["timings"][key].as_f64().unwrap() >= 0.0, "{key}");
    }
    assert_eq!(v["dof"].as_u64().unwrap(), 6 * 16);
}

/// A periodic block takes its Krylov block from the unit cell: FCC 4^3 near what0 = 1 has
/// clusters of 12 there, so the block is 13 (24 with `--block 24`, the symmetry's default),
/// `-v` says what was predicted, and the JSON timings carry the prediction's time.
#[test]
fn a_periodic_block_takes_its_block_from_the_unit_cell() {
    let base: Vec<&str> = "--lattice fcc --cells 4,4,4 --boundary periodic --zeta 0.05 --rk 1 \
                           --rd 0.5 --target 1 --nev 20 --format json"
        .split_whitespace()
        .collect();
    let (code, out, err) = run(&[&base[..], &["-v"]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("predicts clusters of up to 12 roots"), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["block_size"].as_u64(), Some(13));
    assert!(v["timings"]["cluster_hint"].as_f64().unwrap() >= 0.0);
    let n = v["modes"].as_array().unwrap().len();
    assert_eq!(n, 24);
    let (code, out, err) = run(&[&base[..], &["--block", "24"]].concat());
    assert_eq!(code, 0, "{err}");
    let w: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(w["block_size"].as_u64(), Some(24));
    assert_eq!(w["modes"].as_array().unwrap().len(), n);
}

#[test]
fn csv_rows_and_proportional_path_in_verbose() {
    let (code, out, err) = run(&[
        "--lattice",
        "sc",
        "--cells",
        "3",
        "--boundary",
        "periodic,free,free",
        "--zeta",
        "0.05",
        "--rk",
        "0.5",
        "--rd",
        "0.5",
        "--target",
        "0.7",
        "--nev",
        "4",
        "--verbose",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("proportional"), "{err}");
    assert!(err.contains("timings"), "{err}");
    let rows: Vec<&str> = out.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(rows[0], "index,re_omega,im_omega,backward_error,cluster");
    assert!(rows.len() > 4);
    for r in &rows[1..] {
        let f: Vec<&str> = r.split(',').collect();
        assert_eq!(f.len(), 5);
        assert!(f[3].parse::<f64>().unwrap() < 1e-10);
    }
}

#[test]
fn target_zero_says_it_shifted() {
    let (code, _, err) = run(&[
        "--lattice",
        "fcc",
        "--cells",
        "1",
        "--boundary",
        "free",
        "--target",
        "0",
        "--nev",
        "4",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("singular"), "{err}");
}

#[test]
fn bad_input_names_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        (&["--cells", "0,2,2", "--target", "1"], "--cells"),
        (&["--cells", "2,x,2", "--target", "1"], "--cells"),
        (&["--cells", "1", "--target", "1", "--nev", "0"], "--nev"),
        (&["--cells", "1", "--target", "1", "--nev", "1000"], "--nev"),
        (&["--cells", "1", "--target", "NaN"], "--target"),
        (&["--cells", "1", "--target", "inf"], "--target"),
        (
            &["--cells", "1", "--target", "1", "--window", "2:1"],
            "--window",
        ),
        (
            &["--cells", "1", "--target", "1", "--window", "1:1"],
            "--window",
        ),
        (&["--cells", "1", "--target", "1", "--tol", "0"], "--tol"),
        // negative numbers reach the flag's own check instead of clap's "unexpected argument"
        (&["--cells", "1", "--target", "1", "--tol", "-1"], "--tol"),
        (&["--cells", "1", "--target", "1", "--nev", "-3"], "--nev"),
        (
            &["--cells", "1", "--target", "1", "--block", "-1"],
            "--block",
        ),
        (
            &["--cells", "1", "--target", "1", "--boundary", "open"],
            "--boundary",
        ),
        (&["--cells", "1", "--target", "1", "--zeta", "-1"], "--zeta"),
        (
            &["--cells", "1", "--target", "1", "--lattice", "hcp"],
            "--lattice",
        ),
        (&["--cells", "1"], "--target"),
    ];
    for (args, flag) in cases {
        let (code, _, err) = run(args);
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?}: {err}");
    }
}

/// A target far beyond the spectrum (a frequency in Hz typed into the non-dimensional --target)
/// converged to backward errors of 1e-6 without a word; now two notes say why and how much.
#[test]
fn a_target_beyond_the_spectrum_says_so() {
    let at = |target: &str| {
        run(&[
            "--lattice",
            "fcc",
            "--cells",
            "2",
            "--zeta",
            "0.05",
            "--rk",
            "1",
            "--rd",
            "0.5",
            "--target",
            target,
            "--nev",
            "4",
        ])
    };
    let (code, out, err) = at("1e6");
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("lies beyond every root of the block"), "{err}");
    // the rows' own backward errors back the second note
    let worst = out
        .lines()
        .filter(|l| l.starts_with(|c: char| c.is_ascii_digit()))
        .map(|l| l.split(',').nth(3).unwrap().parse::<f64>().unwrap())
        .fold(0.0, f64::max);
    assert_eq!(
        err.contains("converged only to a backward error"),
        worst > 1e-8,
        "{err}"
    );
    // inside the spectrum: neither note
    let (code, _, err) = at("6");
    assert_eq!(code, 0, "{err}");
    assert!(
        !err.contains("beyond every root") && !err.contains("converged only"),
        "{err}"
    );
}
