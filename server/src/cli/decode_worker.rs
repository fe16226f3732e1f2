//! `duodance decode-worker`: the child process the service decodes each upload in
//! (`duodance_audio::isolated`). Reads the upload on stdin, answers on stdout; not for people.

use duodance_audio::{isolated, DecodeLimits};

/// The subcommand's name, as the service spawns it.
pub const COMMAND: &str = "decode-worker";

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Longest audio accepted, seconds.
    #[arg(long)]
    pub max_duration_s: f32,
    /// Shortest audio accepted, seconds.
    #[arg(long)]
    pub min_duration_s: f32,
    /// This process's address-space limit (`RLIMIT_AS`), bytes.
    #[arg(long)]
    pub address_space_bytes: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let limits = DecodeLimits { max_duration_s: args.max_duration_s, min_duration_s: args.min_duration_s };
    isolated::serve_child(
        &mut std::io::stdin().lock(),
        &mut std::io::stdout().lock(),
        &limits,
        args.address_space_bytes,
    )?;
    Ok(())
}
