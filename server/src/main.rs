//! Thin entry point: parse the command line, run it, and report a failure on one line.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    match duodance::cli::Cli::parse().run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // The error and its causes, `: `-joined. Returned from `main`, anyhow would print its
            // Debug form, with a stack backtrace whenever RUST_BACKTRACE is set.
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
