//! Small-k wave speeds, damping coefficients and the effective continuum constants of
//! Section 2 (eqs. 2-6, 2-7), per lattice and direction: closed forms beside the numerics.
//!
//!     cargo run --release --example small_k_report [ZETA RK RD]
//!
//! Speeds c = Re w / (Rk) in units of R sqrt(kn/m); damping b = Im w / (Rk)^2 in units of
//! sqrt(kn/m) R^2 ... non-dimensional (R = m = kn = 1). Continuum constants: lambda, G, bulk K in
//! units of kn/R; kappa, eta in units of sqrt(kn m)/R; density in m/R^3.

use grainwave::bloch::asymptotic::{continuum, small_k};
use grainwave::bloch::{BlochSolver, Branch};
use grainwave::model::{ContactLaw, Lattice, Model};

fn main() -> grainwave::Result<()> {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|s| s.parse().ok())
        .collect();
    let (zeta, rk, rd) = if args.len() == 3 {
        (args[0], args[1], args[2])
    } else {
        (0.05, 1.0, 0.5)
    };
    println!("zeta = {zeta}, rK = {rk}, rD = {rd}, Q = 0.4; numerics at Rk = 1e-4\n");
    println!("closed form | numerics, for the longitudinal and both transverse branches (c = speed, b = damping)");
    println!("{:<4} {:<6} {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} | {:>8} {:>8} {:>8} | {:>8} {:>8} {:>8} | {:>7} {:>7} {:>7} {:>7} {:>7}",
        "lat", "dir", "c_L", "c_T1", "c_T2", "num", "num", "num", "b_L", "b_T1", "b_T2", "num", "num", "num", "lambda", "G", "K", "kappa", "eta");
    for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let model = Model::new(lat.clone(), ContactLaw::nondimensional(zeta, rk, rd)?, 0.4)?;
        let solver = BlochSolver::new(model.clone())?;
        for (dname, d) in [
            ("[100]", [1.0, 0.0, 0.0]),
            ("[110]", [1.0, 1.0, 0.0]),
            ("[111]", [1.0, 1.0, 1.0]),
        ] {
            let Some(lim) = small_k(&model, d) else {
                continue;
            };
            let e = lim.direction;
            let h = 1e-4;
            let p = solver.solve([h * e[0], h * e[1], h * e[2]], None)?;
            // acoustic roots sorted like the closed forms: speed, then damping
            let key = |re: f64, im: f64| ((re * 1e6).round(), im);
            let mut num: Vec<(f64, f64)> = p
                .modes
                .iter()
                .filter(|m| matches!(m.branch, Branch::LA | Branch::TA))
                .map(|m| (m.root.omega.re / h, m.root.omega.im / (h * h)))
                .collect();
            num.sort_by(|a, b| key(b.0, b.1).partial_cmp(&key(a.0, a.1)).unwrap());
            let mut cf: Vec<(f64, f64)> =
                lim.acoustic.iter().map(|a| (a.speed, a.damping)).collect();
            cf.sort_by(|a, b| key(b.0, b.1).partial_cmp(&key(a.0, a.1)).unwrap());
            let c = continuum(&model, &lim).unwrap();
            println!(
                "{:<4} {:<6} {:>9.6} {:>9.6} {:>9.6} | {:>9.6} {:>9.6} {:>9.6} | {:>8.5} {:>8.5} {:>8.5} | {:>8.5} {:>8.5} {:>8.5} | {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4}",
                lat.kind().to_string(), dname, cf[0].0, cf[1].0, cf[2].0, num[0].0, num[1].0, num[2].0, cf[0].1, cf[1].1, cf[2].1, num[0].1, num[1].1, num[2].1,
                c.lambda, c.shear, c.bulk, c.kappa, c.eta
            );
        }
    }
    println!("\nOptical branches at k = 0 (Re w, Im w):");
    for lat in [Lattice::fcc(), Lattice::bcc(), Lattice::sc()] {
        let model = Model::new(lat.clone(), ContactLaw::nondimensional(zeta, rk, rd)?, 0.4)?;
        if let Some(lim) = small_k(&model, [0.0, 0.0, 1.0]) {
            let o = &lim.optical[0];
            println!(
                "  {:<4} {:.6} + {:.6} j (triple)",
                lat.kind().to_string(),
                o.omega_re,
                o.omega_im
            );
        }
    }
    Ok(())
}
