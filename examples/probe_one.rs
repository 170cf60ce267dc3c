use grainwave::bloch::{BlochSolver, PathChoice};
use grainwave::model::{ContactLaw, Lattice, Model};
fn main() {
    let a: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let lat = match a[0] as i32 {
        0 => Lattice::fcc(),
        1 => Lattice::bcc(),
        _ => Lattice::sc(),
    };
    let model = Model::new(
        lat,
        ContactLaw::nondimensional(a[1], a[2], a[3]).unwrap(),
        a[4],
    )
    .unwrap();
    let k = [a[5], a[6], a[7]];
    for path in [
        PathChoice::Auto,
        PathChoice::CompanionOnly,
        PathChoice::Dense,
    ] {
        let mut s = BlochSolver::new(model.clone()).unwrap();
        s.path = path;
        let p = s.solve(k, None).unwrap();
        println!("{path:?}: path {:?} verified {}", p.path, p.verified);
        for r in p.all_roots() {
            println!(
                "   {:+.15e} {:+.15e}  eta {:.1e}",
                r.omega.re, r.omega.im, r.backward_error
            );
        }
    }
}
