use grainwave::analysis::validate::cloud;
use grainwave::finite::assemble::Matrices;
use grainwave::finite::block::{Block, Boundary};
use grainwave::finite::eigs::{solve_modes, ModeOptions};
use grainwave::model::{ContactLaw, Lattice, Model};
fn main() {
    let m = Model::new(
        Lattice::fcc(),
        ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
        0.4,
    )
    .unwrap();
    let block = Block::uniform(&m.lattice, [6, 6, 6], Boundary::Free).unwrap();
    let mat = Matrices::assemble(&block, &m);
    let sol = solve_modes(
        &mat,
        &ModeOptions {
            target: 0.4,
            nev: 30,
            ..Default::default()
        },
        |_| {},
    )
    .unwrap();
    let mut pts = cloud(&m, &block, &sol).unwrap();
    pts.sort_by(|a, b| a.omega[0].total_cmp(&b.omega[0]));
    for p in pts.iter().take(40) {
        println!(
            "w {:.4} khat {:.3} weight {:.3} k {:?}",
            p.omega[0],
            p.khat,
            p.weight,
            p.k.map(|v| (v * 100.0).round() / 100.0)
        );
    }
}
