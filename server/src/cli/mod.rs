//! The `duodance` command line: one binary, one subcommand per job.

pub mod beats;
pub mod characters;
pub mod cleanup;
pub mod decode_worker;
pub mod features;
pub mod generate;
pub mod output;
pub mod serve;

use clap::{Parser, Subcommand};

/// DuoDance: music in, a two-person partner dance out.
#[derive(Debug, Parser)]
#[command(name = "duodance", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Compute the model's audio features of a file and write them as .npy.
    Features(features::Args),
    /// Track the beat of a file and print tempo and beat times as JSON.
    Beats(beats::Args),
    /// Generate a dance for a song and write it to a file.
    Generate(generate::Args),
    /// Clean a dance document's contacts (partners pushed apart, feet on the floor and locked
    /// while planted) and print the contact measures before and after.
    Cleanup(cleanup::Args),
    /// Run the HTTP service.
    Serve(serve::Args),
    /// Decode one upload from stdin in a memory-bounded process (the service runs this itself).
    #[command(hide = true)]
    DecodeWorker(decode_worker::Args),
}

/// Prints `text` and a newline on stdout. A reader that went away (`duodance beats song.mp3 | head -c 100`)
/// ends the command quietly, as Unix tools do, where `println!` would panic.
pub(crate) fn print_line(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match writeln!(stdout, "{text}").and_then(|()| stdout.flush()) {
        Err(error) if error.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        result => Ok(result?),
    }
}

impl Cli {
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            Command::Features(args) => features::run(args),
            Command::Beats(args) => beats::run(args),
            Command::Generate(args) => generate::run(args),
            Command::Cleanup(args) => cleanup::run(args),
            Command::Serve(args) => serve::run(args),
            Command::DecodeWorker(args) => decode_worker::run(args),
        }
    }
}
