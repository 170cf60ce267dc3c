use grainwave::bloch::matrices::BlochQep;
use grainwave::model::*;
use grainwave::qep::small::*;
use num_complex::Complex64 as C64;
fn main() {
    let m = Model::new(
        Lattice::fcc(),
        ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
        0.4,
    )
    .unwrap();
    let q = BlochQep::new(&m, [0.0, 0.0, 0.15728593295045146]);
    for i in 0..6 {
        println!("{:?}", q.stiffness[i].map(|v| format!("{v:.3e}")));
    }
    // jacobi vectors
    let sm = q.m.map(|v| 1.0 / v.sqrt());
    let mut a = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..6 {
            a[i][j] = sm[i] * q.stiffness[i][j] * sm[j];
        }
    }
    let (mu, v) = jacobi6(a);
    println!("mu {:?}", mu);
    let lbar = C64::new(-0.0036940249208704617, 0.313999589441386);
    let shift = lbar + C64::new(0.6, 0.8) * (1e-8 * lbar.norm());
    let qm = qmat(&q, shift);
    for j in 0..2 {
        let x: [C64; 6] = std::array::from_fn(|i| C64::new(sm[i] * v[i][j], 0.0));
        let mut z = match solve6(qm, x) {
            Solve6::Solved(z) | Solve6::Singular(z) => z,
        };
        normalize(&mut z);
        let l = functional_roots(&q, &z, lbar).0;
        println!(
            "step1 start {j}: res {:e} l {l} z {:?}",
            residual(&q, l, &z),
            z.map(|c| format!("{:.2e}", c))
        );
        let mut z2 = match solve6(qm, z) {
            Solve6::Solved(z) | Solve6::Singular(z) => z,
        };
        normalize(&mut z2);
        let l2 = functional_roots(&q, &z2, lbar).0;
        println!("step2 start {j}: res {:e} l {l2}", residual(&q, l2, &z2));
    }
    {
        let x0: [C64; 6] = std::array::from_fn(|i| C64::new(sm[i] * v[i][0], 0.0));
        let x1: [C64; 6] = std::array::from_fn(|i| C64::new(sm[i] * v[i][1], 0.0));
        let p0 = polish(&q, lbar, &x0, 12);
        println!(
            "p0 {} res {:e} x {:?}",
            p0.lambda,
            residual(&q, p0.lambda, &p0.x),
            p0.x.map(|c| format!("{:.3e}", c))
        );
        let p1 = polish_against(&q, lbar, &x1, &[p0.x], 12);
        println!(
            "p1 {} res {:e} it {} x {:?}",
            p1.lambda,
            residual(&q, p1.lambda, &p1.x),
            p1.iterations,
            p1.x.map(|c| format!("{:.3e}", c))
        );
        println!("x1 start {:?}", x1.map(|c| format!("{:.3e}", c.re)));
    }
    for j in 0..6 {
        let x: [C64; 6] = std::array::from_fn(|i| C64::new(sm[i] * v[i][j], 0.0));
        let (l, _) = functional_roots(&q, &x, C64::new(0.0, 1.0));
        let p = polish(&q, l, &x, 12);
        println!(
            "mode {j}: guess {l} polished {} it {} res {:e} x {:?}",
            p.lambda,
            p.iterations,
            residual(&q, p.lambda, &p.x),
            p.x.map(|c| format!("{:.2e}", c.norm()))
        );
    }
}
#[allow(dead_code)]
fn unused() {}
