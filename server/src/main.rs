//! Thin entry point: parse the command line and run it.

use clap::Parser;

fn main() -> anyhow::Result<()> {
    duodance::cli::Cli::parse().run()
}
