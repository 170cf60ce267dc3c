//! Table 1 of Kruyt 2012 (FCC, small k) beside the numerics and the corrected closed form.
//!
//!     cargo run --release --example paper_table1
//!
//! The printed longitudinal damping 4 (1 + 4 rD) zeta (Rk)^2 disagrees with both the
//! numerics and the derivation in `grainwave::bloch::asymptotic`, which give 4 (1 + rD) zeta.

use grainwave::bloch::asymptotic::{table1_corrected, table1_printed};
use grainwave::bloch::{BlochSolver, Branch};
use grainwave::model::{ContactLaw, Lattice, Model};

fn main() -> grainwave::Result<()> {
    let q = 0.4;
    let rk_small = 1e-4;
    println!("Table 1 (FCC, k along [100], Rk = {rk_small:e}); columns: printed | corrected | numerics\n");
    for &(zeta, rk, rd) in &[
        (0.05, 1.0, 1.0),
        (0.025, 1.0, 1.0),
        (0.05, 0.5, 1.0),
        (0.05, 1.0, 0.5),
    ] {
        let model = Model::new(Lattice::fcc(), ContactLaw::nondimensional(zeta, rk, rd)?, q)?;
        let p = BlochSolver::new(model)?.solve([rk_small, 0.0, 0.0], None)?;
        let get = |b: Branch| p.modes.iter().find(|m| m.branch == b).unwrap().root.omega;
        let (la, ta, to) = (get(Branch::LA), get(Branch::TA), get(Branch::TO));
        let num = [
            la.re / rk_small,
            la.im / rk_small.powi(2),
            ta.re / rk_small,
            ta.im / rk_small.powi(2),
            to.re,
            to.im,
        ];
        let pr = table1_printed(zeta, rk, rd, q);
        let co = table1_corrected(zeta, rk, rd, q);
        println!("zeta = {zeta}, rK = {rk}, rD = {rd}, Q = {q}");
        let rows = [
            "Longitudinal Re w / (Rk)  ",
            "Longitudinal Im w / (Rk)^2",
            "Transverse   Re w / (Rk)  ",
            "Transverse   Im w / (Rk)^2",
            "Optical      Re w         ",
            "Optical      Im w         ",
        ];
        for (i, name) in rows.iter().enumerate() {
            let flag = if (pr[i] - num[i]).abs() > 1e-6 * num[i].abs() {
                "  <- printed value disagrees"
            } else {
                ""
            };
            println!(
                "  {name} {:>12.8} | {:>12.8} | {:>12.8}{flag}",
                pr[i], co[i], num[i]
            );
        }
        println!();
    }
    Ok(())
}
