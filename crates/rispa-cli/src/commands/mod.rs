//! One module per subcommand; `run` dispatches.

mod analyze;
mod calibrate;
mod design;
mod generate;
mod info;
mod replay;
mod rig;
mod rig_tool;

use std::path::Path;

use anyhow::{bail, Result};

use crate::cli::{Cli, Command};

/// How a command that did not fail ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Exit code 0.
    Success,
    /// Another documented exit code (3 fault, 128 + signal when interrupted);
    /// the command has said why on stderr.
    Exit(u8),
}

/// Most SPAs a ring may have on the command line.
pub const MAX_SPAS: usize = 1000;

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<Outcome> {
    let done = |result: Result<()>| result.map(|()| Outcome::Success);
    match cli.command {
        Command::Generate(kind) => done(generate::run(kind)),
        Command::Info(args) => done(info::run(&args)),
        Command::Design(args) => done(design::run(&args)),
        Command::Replay(args) => replay::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Analyze(args) => analyze::run(&args),
        Command::Rig(command) => done(rig_tool::run(&command)),
    }
}

/// Refuses an output path that cannot be written, before any work is done.
pub fn check_output(path: &Path) -> Result<()> {
    if path.is_dir() {
        bail!(
            "output {} is a directory: give a file name such as run.mcap",
            path.display()
        );
    }
    let parent = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        bail!(
            "output {}: directory {} does not exist",
            path.display(),
            parent.display()
        );
    }
    Ok(())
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
