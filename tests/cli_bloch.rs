//! `grainwave bloch` as a user runs it: JSON shape, CSV, and bad input -> clear error naming
//! the flag, non-zero exit, no panic, nothing written.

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

#[test]
fn json_shape_is_the_documented_one() {
    let (code, out, err) = run(&[
        "bloch",
        "--lattice",
        "fcc",
        "--zeta",
        "0.05",
        "--rk",
        "1",
        "--rd",
        "0.5",
        "--dir",
        "0,0,1",
        "--khat",
        "0.1:0.5:3",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 3);
    for p in points {
        assert_eq!(p["k"].as_array().unwrap().len(), 3);
        let kh = p["khat"].as_f64().unwrap();
        let kz = p["k"][2].as_f64().unwrap();
        assert!((kh - 2.0 * kz / std::f64::consts::PI).abs() < 1e-15);
        let modes = p["modes"].as_array().unwrap();
        assert_eq!(modes.len(), 6);
        let mut names: Vec<&str> = modes
            .iter()
            .map(|m| m["branch"].as_str().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["LA", "LO", "TA", "TA", "TO", "TO"]);
        for m in modes {
            let w = m["omega"].as_array().unwrap();
            assert!(w[0].as_f64().unwrap() > 0.0 && w[1].as_f64().unwrap() > 0.0);
            assert!(m["backward_error"].as_f64().unwrap() < 1e-14);
        }
    }
    let (_, out, _) = run(&[
        "bloch",
        "--lattice",
        "bcc",
        "--k",
        "0.1,0.2,0.3",
        "--all-roots",
        "--format",
        "json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["points"][0]["modes"].as_array().unwrap().len(), 12);
}

#[test]
fn csv_has_header_and_one_row_per_branch() {
    let (code, out, err) = run(&["bloch", "--lattice", "sc", "--k", "0.3,0,0", "-v"]);
    assert_eq!(code, 0);
    let lines: Vec<&str> = out.lines().collect();
    assert!(lines[0].starts_with("Rkx,Rky,Rkz,khat,branch,Re_what,Im_what,backward_error"));
    assert_eq!(lines.len(), 7);
    assert!(
        err.contains("path proportional"),
        "verbose output names the path: {err}"
    );
}

/// A sweep through Gamma: a negative khat runs along -dir, and w(-k) = w(k) (the lattice is
/// centrosymmetric), so the first and the last points carry the same frequencies.
#[test]
fn khat_sweep_through_gamma_is_symmetric() {
    let (code, out, err) = run(&[
        "bloch",
        "--lattice",
        "fcc",
        "--dir",
        "1,0,0",
        "--khat",
        "-1:1:5",
    ]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<Vec<f64>> = out
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| [0, 5, 6].contains(i))
                .map(|(_, v)| v.parse().unwrap())
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 5 * 6);
    let half_pi = std::f64::consts::FRAC_PI_2;
    assert!((rows[0][0] + half_pi).abs() < 1e-15, "Rkx {}", rows[0][0]);
    assert!((rows[24][0] - half_pi).abs() < 1e-15, "Rkx {}", rows[24][0]);
    for b in 0..6 {
        let (first, last) = (&rows[b], &rows[24 + b]);
        for c in 1..3 {
            assert!(
                (first[c] - last[c]).abs() <= 1e-13 * first[c].abs().max(1e-300),
                "branch row {b}: {first:?} vs {last:?}"
            );
        }
    }
}

#[test]
fn bad_input_names_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        (&["bloch", "--lattice", "hcp", "--k", "0,0,1"], "--lattice"),
        (&["bloch", "--rk", "-1", "--k", "0,0,1"], "--rk"),
        (&["bloch", "--zeta", "-0.1", "--k", "0,0,1"], "--zeta"),
        (&["bloch", "--zeta", "NaN", "--k", "0,0,1"], "--zeta"),
        (&["bloch", "--q", "0", "--k", "0,0,1"], "--q"),
        (&["bloch", "--dir", "0,0,0", "--khat", "0.5"], "--dir"),
        (&["bloch", "--khat", "1:0:10"], "--khat"),
        (&["bloch", "--khat", "0:1"], "--khat"),
        (&["bloch", "--khat", "0:1:0"], "--khat"),
        (&["bloch", "--k", "1,2"], "--k"),
        (&["bloch", "--k", "1,inf,2"], "--k"),
        (&["bloch", "--khat", "0:1:5", "--log"], "--log"),
        (&["bloch", "--khat", "-1:1:5", "--log"], "--log"),
        (&["bloch", "--path", "G-X", "--points", "-2"], "--points"),
        (&["bloch", "--path", "G-Q", "--lattice", "fcc"], "--path"),
        (
            &[
                "bloch",
                "--normals",
                "/nonexistent/normals.txt",
                "--k",
                "0,0,1",
            ],
            "normals",
        ),
    ];
    for (args, flag) in cases {
        let (code, _, err) = run(args);
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(
            err.contains(flag),
            "{args:?}: error does not name {flag}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

#[test]
fn custom_normals_file_and_bad_one() {
    let dir = std::env::temp_dir().join(format!("grainwave-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("sc.txt");
    std::fs::write(
        &good,
        "# simple cubic\n1 0 0\n-1 0 0\n0,1,0\n0 -1 0\n0 0 1\n0 0 -1\n",
    )
    .unwrap();
    let (code, custom, err) = run(&[
        "bloch",
        "--normals",
        good.to_str().unwrap(),
        "--k",
        "0.2,0.1,0.4",
    ]);
    assert_eq!(code, 0, "{err}");
    let (_, sc, _) = run(&["bloch", "--lattice", "sc", "--k", "0.2,0.1,0.4"]);
    assert_eq!(
        custom, sc,
        "custom SC normals must reproduce the built-in lattice"
    );
    let bad = dir.join("bad.txt");
    std::fs::write(&bad, "1 0 0\n0 1 0\n").unwrap();
    let (code, _, err) = run(&["bloch", "--normals", bad.to_str().unwrap(), "--k", "0,0,1"]);
    assert_ne!(code, 0);
    assert!(err.contains("opposite"), "{err}");
    let out = dir.join("never.csv");
    let (code, _, _) = run(&[
        "bloch",
        "--zeta",
        "-1",
        "--k",
        "0,0,1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(!out.exists(), "nothing is written on bad input");
}
