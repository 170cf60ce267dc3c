//! `grainwave validate` as a user runs it.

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
fn periodic_json_shape_and_exit_codes() {
    let base = [
        "validate",
        "--lattice",
        "bcc",
        "--cells",
        "3,3,3",
        "--boundary",
        "periodic",
        "--zeta",
        "0.05",
        "--rk",
        "1",
        "--rd",
        "0.5",
        "--target",
        "1",
        "--nev",
        "12",
    ];
    let mut args = base.to_vec();
    args.extend(["--format", "json"]);
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["max_rel_error"].as_f64().unwrap() < 1e-10);
    assert_eq!(v["missing"].as_array().unwrap().len(), 0);
    assert_eq!(v["pass"], serde_json::json!(true));
    assert_eq!(v["failures"].as_array().unwrap().len(), 0);
    let modes = v["modes"].as_array().unwrap();
    assert!(modes.len() >= 12);
    for m in modes {
        assert_eq!(m["omega"].as_array().unwrap().len(), 2);
        assert_eq!(m["k"].as_array().unwrap().len(), 3);
        assert_eq!(m["bloch_omega"].as_array().unwrap().len(), 2);
        assert!((m["weight"].as_f64().unwrap() - 1.0).abs() < 1e-10);
        assert!(m["rel_error"].as_f64().unwrap() < 1e-10);
    }
    // an impossible tolerance fails with exit status 2
    let mut strict = base.to_vec();
    strict.extend(["--max-rel-error", "1e-300"]);
    let (code, _, err) = run(&strict);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("validation failed"));
    // and says which check failed, on stderr and in the JSON
    assert!(err.contains("from its Bloch root"), "{err}");
    strict.extend(["--format", "json"]);
    let (code, out, _) = run(&strict);
    assert_eq!(code, 2);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["pass"], serde_json::json!(false));
    let failures = v["failures"].as_array().unwrap();
    assert_eq!(failures.len(), 1, "{failures:?}");
    assert!(failures[0]
        .as_str()
        .unwrap()
        .contains("from its Bloch root"));
}

#[test]
fn bad_block_flags_are_named() {
    for (args, flag) in [
        (
            vec!["validate", "--cells", "0,1,1", "--target", "1"],
            "--cells",
        ),
        (
            vec!["validate", "--boundary", "sticky", "--target", "1"],
            "--boundary",
        ),
        (
            vec![
                "validate", "--cells", "2,2,2", "--nev", "0", "--target", "1",
            ],
            "--nev",
        ),
        (
            vec!["validate", "--cells", "2,2,2", "--window", "3:1"],
            "--window",
        ),
        (vec!["validate", "--cells", "2,2,2"], "--target"),
    ] {
        let (code, _, err) = run(&args);
        assert_ne!(code, 0);
        assert!(err.contains(flag), "{args:?}: {err}");
        assert!(!err.contains("panicked"));
    }
}

/// `modes --vtk` and `validate --vtk` write one .vtp per mode and a modes.pvd listing them with
/// timestep Re what in ascending order.
#[test]
fn vtk_output_of_finite_modes() {
    let dir = std::env::temp_dir().join(format!("grainwave-vtk-{}", std::process::id()));
    for cmd in ["modes", "validate"] {
        let d = dir.join(cmd);
        let (code, _, err) = run(&[
            cmd,
            "--lattice",
            "sc",
            "--cells",
            "2,2,2",
            "--rd",
            "0.5",
            "--target",
            "1",
            "--nev",
            "4",
            "--vtk",
            d.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{cmd}: {err}");
        let pvd = std::fs::read_to_string(d.join("modes.pvd")).unwrap();
        let steps: Vec<f64> = pvd
            .split("timestep=\"")
            .skip(1)
            .map(|s| s.split('"').next().unwrap().parse().unwrap())
            .collect();
        assert!(steps.len() >= 4, "{cmd}: {} entries", steps.len());
        assert!(
            steps.windows(2).all(|w| w[0] <= w[1]),
            "{cmd}: timesteps not ascending {steps:?}"
        );
        let vtps = std::fs::read_dir(&d)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == "vtp")
            })
            .count();
        assert_eq!(vtps, steps.len());
        let one = std::fs::read(d.join("mode_0000.vtp")).unwrap();
        let head = String::from_utf8_lossy(&one[..one.len().min(4000)]).into_owned();
        for name in [
            "radius",
            "displacement_re",
            "displacement_im",
            "rotation_re",
            "rotation_im",
            "omega",
        ] {
            assert!(
                head.contains(&format!("Name=\"{name}\"")),
                "{cmd}: array {name} missing"
            );
        }
    }
}
