use grainwave::finite::{solve_modes, Block, Boundary, Matrices, ModeOptions};
use grainwave::model::{ContactLaw, Lattice, Model};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(3);
    let bs: usize = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(48);
    let l = Lattice::fcc();
    let m = Model::new(
        l.clone(),
        ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
        0.4,
    )
    .unwrap();
    let b = Block::uniform(&l, [n, n, n], Boundary::Periodic).unwrap();
    let mat = Matrices::assemble(&b, &m);
    let md: Option<usize> = args.get(3).map(|s| s.parse().unwrap());
    let o = ModeOptions {
        target: 1.0,
        nev: 20,
        block: Some(bs),
        max_dim: md,
        max_restarts: 100,
        ..Default::default()
    };
    match solve_modes(&mat, &o, |s| eprintln!("{s}")) {
        Ok(sol) => {
            for md in &sol.modes {
                println!("{:.12} {:.3e} {}", md.omega, md.backward_error, md.cluster);
            }
        }
        Err(e) => eprintln!("{e}"),
    }
}
