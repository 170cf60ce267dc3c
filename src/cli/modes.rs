//! `grainwave modes`: damped modes of a finite block.

/// Arguments of `grainwave modes`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`grainwave modes` is not available yet")
}
