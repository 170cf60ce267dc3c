use grainwave::finite::frontal::{FrontalLu, Ordering};
use grainwave::finite::{Block, Boundary, Matrices};
use grainwave::model::{ContactLaw, Lattice, Model};
use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args[1].parse().unwrap();
    let bd: Boundary = args[2].parse().unwrap();
    let leaf: usize = args[3].parse().unwrap();
    let l = Lattice::fcc();
    let m = Model::new(
        l.clone(),
        ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
        0.4,
    )
    .unwrap();
    let b = Block::uniform(&l, [n, n, n], bd).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let t = Instant::now();
    let ord = Ordering::nested_dissection(&mat, leaf);
    let tord = t.elapsed().as_secs_f64();
    let mut fs = ord.front_sizes();
    let fl = |&(a, b): &(usize, usize)| {
        let (a, b) = (6.0 * a as f64, 6.0 * b as f64);
        8.0 * (a * a * a / 3.0 + a * a * b + a * b * b)
    };
    fs.sort_by(|x, y| fl(y).total_cmp(&fl(x)));
    for f in fs.iter().take(12) {
        eprintln!("own {} bnd {} flops {:.2}G", f.0, f.1, fl(f) / 1e9);
    }
    let q = mat.pencil(num_complex::Complex64::new(0.0, 1.0));
    let t = Instant::now();
    let lu = FrontalLu::factor(&ord, &mat, q.val()).unwrap();
    let tf = t.elapsed().as_secs_f64();
    let rhs = faer::Mat::<faer::c64>::from_fn(mat.n, 48, |i, j| {
        faer::c64::new((i % 7) as f64, (j % 3) as f64)
    });
    let mut x = rhs.clone();
    let t = Instant::now();
    lu.solve_in_place(x.as_mut());
    let ts = t.elapsed().as_secs_f64();
    let mut x1 = rhs.subcols(0, 1).to_owned();
    let t = Instant::now();
    lu.solve_in_place(x1.as_mut());
    let ts1 = t.elapsed().as_secs_f64();
    println!("N={n} {bd} leaf={leaf}: dof {} order {tord:.3}s factor {tf:.3}s entries {:.1}M flops {:.2}G solve48 {ts:.3}s solve1 {ts1:.4}s", mat.n, lu.entries() as f64 / 1e6, ord.flops() / 1e9);
}
