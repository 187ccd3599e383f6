//! One module per subcommand; `run` dispatches.

mod design;
mod generate;
mod info;

use anyhow::{bail, Result};

use crate::cli::{Cli, Command};

/// Most SPAs a ring may have on the command line.
pub const MAX_SPAS: usize = 1000;

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Generate(kind) => generate::run(kind),
        Command::Info(args) => info::run(&args),
        Command::Design(args) => design::run(&args),
    }
}

/// Checks `--spas`.
pub fn check_spas(spas: usize) -> Result<()> {
    if spas == 0 || spas > MAX_SPAS {
        bail!("--spas {spas} is not allowed: a ring has 1 to {MAX_SPAS} SPAs");
    }
    Ok(())
}

/// Parses an occlusion flag, naming the flag in the error.
pub fn occlusion_flag(flag: &str, text: &str) -> Result<f64> {
    rispa_core::scenario::parse_occlusion(text).map_err(|e| anyhow::anyhow!("--{flag} {text}: {e}"))
}
