//! The `buoyant` command line: parses flags with clap and calls the library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Make 3D models float the way you ask, then cut them from plywood on a GRBL laser.
#[derive(Parser)]
#[command(name = "buoyant", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {}
}
