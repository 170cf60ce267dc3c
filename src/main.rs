//! The `grainwave` command line: clap types -> library calls -> exit codes.

use clap::{Parser, Subcommand};

mod cli;

/// Wave physics of granular crystals: damped Bloch dispersion of sphere lattices, damped modes
/// of finite blocks, and mode shapes for ParaView (after Kruyt, J. Mech. Mater. Struct. 2012).
///
/// Units: non-dimensional unless a scene is physical. what = sqrt(m/kn) w is the frequency,
/// R k the wave vector (khat = 2Rk/pi), time factor exp(j w t): Im w > 0 is decay.
#[derive(Parser)]
#[command(
    name = "grainwave",
    version,
    propagate_version = true,
    after_help = "Examples:\n  grainwave bloch --lattice fcc --zeta 0.05 --rk 1 --rd 1 --dir 0,0,1 --khat 0.01:1:100 --plot output/fcc.svg\n  grainwave modes --lattice fcc --cells 4,4,4 --boundary periodic --zeta 0.05 --rk 1 --rd 0.5 --target 1 --nev 20\n  grainwave run examples/scenes/default.toml"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Unit-cell Bloch solver: complex frequencies w(k) of the six branches (eq. 4-7).
    Bloch(cli::bloch::Args),
    /// Damped modes of a finite block of spheres near a target frequency.
    Modes(cli::modes::Args),
    /// Validate a finite block's modes against the unit cell (Bloch projection).
    Validate(cli::validate::Args),
    /// The main job: run a scene file, writing every table, plot and VTK file it asks for.
    ///
    /// A scene (TOML) describes the model, an optional finite block and the studies; the
    /// results go to output/<scene name>/ with summary.json and report.txt (docs/scenes.md).
    Run(cli::run::Args),
    /// Write a block's M, D, K (PETSc binary, Matrix Market) for external solvers (SLEPc).
    Export(cli::export::Args),
    /// Measure the speed-accuracy trade of the solvers (tables and an SVG plot).
    Tradeoff(cli::tradeoff::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Bloch(a) => cli::bloch::run(a),
        Command::Modes(a) => cli::modes::run(a),
        Command::Validate(a) => cli::validate::run(a),
        Command::Run(a) => cli::run::run(a),
        Command::Export(a) => cli::export::run(a),
        Command::Tradeoff(a) => cli::tradeoff::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
