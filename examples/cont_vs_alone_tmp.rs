use grainwave::bloch::{BlochSolver, SolvePath};
use grainwave::model::{ContactLaw, Lattice, Model};
use num_complex::Complex64 as C64;
use rayon::prelude::*;
fn worst(got: &[C64], want: &[C64]) -> f64 {
    let mut used = vec![false; got.len()];
    let mut order: Vec<usize> = (0..want.len()).collect();
    order.sort_by(|&a, &b| want[b].norm().total_cmp(&want[a].norm()));
    let mut w = 0.0f64;
    for &i in &order {
        let t = want[i];
        let (j, _) = got
            .iter()
            .enumerate()
            .filter(|(j, _)| !used[*j])
            .min_by(|a, b| (a.1 - t).norm().total_cmp(&(b.1 - t).norm()))
            .unwrap();
        used[j] = true;
        if t.norm() < 1e-12 {
            w = w.max(got[j].norm());
            continue;
        }
        let near_axis = t.re.abs() <= 1e-4 * t.norm();
        let coal = near_axis
            && want
                .iter()
                .enumerate()
                .any(|(o, v)| o != i && (v - t).norm() <= 1e-4 * t.norm());
        if coal {
            continue;
        }
        w = w.max((got[j] - t).norm() / t.norm());
    }
    w
}
fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let max: f64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100.0);
    let res: Vec<(usize, usize, f64, String)> = (0..600u64).into_par_iter().map(|c| {
        let mut x = (seed * 7919 + c).wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let mut u = move || { x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (x >> 11) as f64 / (1u64 << 53) as f64 };
        let lu = |u: f64, a: f64, b: f64| (a.ln() + u * (b.ln() - a.ln())).exp();
        let li = (u() * 3.0) as usize % 3;
        let lat = [Lattice::fcc(), Lattice::bcc(), Lattice::sc()][li].clone();
        let zeta = if u() < 0.1 { 0.0 } else { lu(u(), 1e-9, max) };
        let rk = if u() < 0.15 { 0.0 } else { lu(u(), 1e-3, max) };
        let rd = if u() < 0.15 { 0.0 } else { lu(u(), 1e-3, max) };
        let q = lu(u(), 0.05, 20.0);
        let solver = BlochSolver::new(Model::new(lat, ContactLaw::nondimensional(zeta, rk, rd).unwrap(), q).unwrap()).unwrap();
        let d = [u() - 0.5, u() - 0.5, u() - 0.5];
        let n = [50usize, 300, 2000][(u() * 3.0) as usize % 3];
        let kh = if u() < 0.5 { grainwave::bloch::sweep::logspace(lu(u(), 1e-5, 0.1), lu(u(), 0.2, 2.0), n) } else { grainwave::bloch::sweep::linspace(0.0, lu(u(), 0.1, 2.0), n) };
        let ks = grainwave::bloch::sweep::straight_line(d, &kh);
        let s = solver.sweep(&ks, None).unwrap();
        let (mut cont, mut bad, mut w) = (0, 0, 0.0f64);
        let mut msg = String::new();
        for (sp, &k) in s.points.iter().zip(&ks) {
            if sp.point.path != SolvePath::Continued { continue; }
            cont += 1;
            let a = solver.solve(k, None).unwrap();
            let e = worst(&sp.point.all_roots().iter().map(|r| r.omega).collect::<Vec<_>>(), &a.all_roots().iter().map(|r| r.omega).collect::<Vec<_>>());
            if a.verified && e > 1e-12 { bad += 1; if e > 1e-11 && msg.is_empty() { msg = format!("lat {li} zeta {zeta:e} rk {rk:e} rd {rd:e} q {q:e} k {k:?} err {e:e}\n cont {:?}\n alone {:?}", sp.point.all_roots().iter().map(|r| (r.omega, r.backward_error)).collect::<Vec<_>>(), a.all_roots().iter().map(|r| (r.omega, r.backward_error)).collect::<Vec<_>>()); } }
            if a.verified { w = w.max(e); }
        }
        (cont, bad, w, msg)
    }).collect();
    let cont: usize = res.iter().map(|r| r.0).sum();
    let bad: usize = res.iter().map(|r| r.1).sum();
    let w = res.iter().map(|r| r.2).fold(0.0, f64::max);
    for r in res.iter().filter(|r| r.1 > 0).take(8) {
        println!("{}", r.3);
    }
    println!("{cont} continued points, {bad} differ from alone by > 1e-12, worst {w:e}");
}
