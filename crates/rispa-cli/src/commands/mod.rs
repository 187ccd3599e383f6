//! One module per subcommand; `run` dispatches. Each command turns its
//! arguments into the library's request, runs it, and prints the report.

mod analyze;
mod calibrate;
mod design;
mod generate;
mod identify;
mod info;
mod layout;
mod plot;
mod recover;
mod replay;
mod report;
mod rig;
mod rig_tool;

use std::io::Write;

use anyhow::Result;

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

/// A value that a flag's own parser refused, or flags that do not go
/// together: the command line is wrong, so `main` exits 2 as for clap's
/// usage errors. The text is one line (without `error: `).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// `error` (from a flag's own parser) as a [`UsageError`].
pub fn usage(error: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(UsageError(error.to_string()))
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<Outcome> {
    match cli.command {
        Command::Generate(kind) => generate::run(kind),
        Command::Info(args) => info::run(&args).map(|()| Outcome::Success),
        Command::Design(args) => design::run(&args).map(|()| Outcome::Success),
        Command::Replay(args) => replay::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Analyze(args) => analyze::run(&args).map(|()| Outcome::Success),
        Command::Rig(command) => rig_tool::run(&command).map(|()| Outcome::Success),
        Command::Plot(args) => plot::run(&args).map(|()| Outcome::Success),
        Command::Report(args) => report::run(&args).map(|()| Outcome::Success),
        Command::Layout(args) => layout::run(&args).map(|()| Outcome::Success),
        Command::Identify(args) => identify::run(&args).map(|()| Outcome::Success),
        Command::Recover(args) => recover::run(&args).map(|()| Outcome::Success),
    }
}

/// Writes `text` to stdout; a closed stdout becomes an error that `main`
/// ends quietly on (see [`is_closed_output`]).
pub fn print(text: &str) -> Result<()> {
    let mut stdout = std::io::stdout().lock();
    stdout.write_all(text.as_bytes())?;
    stdout.flush()?;
    Ok(())
}

/// Whether `error` is stdout closing under us (`rispa info f | head -1`).
pub fn is_closed_output(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Whether `error` is a vent whose check found a channel still holding
/// pressure (exit 3, as a rig fault).
pub fn is_vent_failure(error: &anyhow::Error) -> bool {
    let vent = |e: &rispa_lab::Error| matches!(e, rispa_lab::Error::VentFailed { .. });
    error.chain().any(|cause| {
        cause.downcast_ref::<rispa_lab::Error>().is_some_and(vent)
            || matches!(
                cause.downcast_ref::<rispa_ops::Error>(),
                Some(rispa_ops::Error::Lab(e)) if vent(e)
            )
    })
}

/// The controller the flags name (`--controller`, `--horizon-secs`,
/// `--terminal-weight`); None when no flag is given.
pub fn controller_spec(
    args: &crate::cli::ControllerArgs,
) -> Result<Option<rispa_core::controller::ControllerSpec>> {
    rispa_core::controller::ControllerSpec::from_kind_options(
        args.controller,
        args.horizon_secs,
        args.terminal_weight,
    )
    .and_then(|spec| {
        spec.as_ref()
            .map_or(Ok(()), |s| s.validate())
            .map(|()| spec)
    })
    .map_err(usage)
}

/// Parses an occlusion flag, naming the flag in the error.
pub fn occlusion_flag(flag: &str, text: &str) -> Result<f64> {
    rispa_core::scenario::parse_occlusion(text).map_err(|_| {
        usage(format!(
            "--{flag} {text} is not allowed: {}",
            rispa_core::scenario::OCCLUSION_TEXT_ALLOWED
        ))
    })
}

/// A ratio as a percentage with `decimals` decimals, for tables.
pub fn percent(ratio: f64, decimals: usize) -> String {
    format!("{:.*} %", decimals, ratio * 100.0)
}
