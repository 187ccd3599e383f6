//! `rispa`: design RiSPA rings, generate LQR pressure trajectories as MCAP
//! files, replay them on a rig and analyse the recordings.
//!
//! Exit codes: 0 success; 1 the run failed (bad input files, numerical
//! failure, I/O, a full disk or a file-size limit, a rig error); 2 the command
//! line itself is wrong: anything clap or a flag's own parser rejects (a value
//! that does not parse or is out of the flag's range, flags that do not go
//! together), printed as one line; 3 a replay or calibration stopped on a
//! detected rig fault (valves vented, the recording finished), or a vent
//! whose check found a channel still holding pressure (the line names it);
//! 129 SIGHUP (the terminal or SSH session went away), 130 SIGINT (Ctrl-C),
//! 131 SIGQUIT and 143 SIGTERM, i.e. 128 + the signal number (valves vented, files finished or, for generate, removed); 141 when
//! the reader of stdout went away (a closed pipe), without a message.

mod cli;
mod commands;

use std::process::ExitCode;

use clap::error::{ContextKind, ContextValue, ErrorKind};
use clap::Parser;

/// 128 + SIGPIPE: what a shell reports for a command whose output pipe closed.
const CLOSED_OUTPUT: u8 = 141;

fn main() -> ExitCode {
    // The drivers' warnings (a mux reset, a sensor re-initialised): on
    // stderr, and in the recording of the run in progress.
    if let Err(error) = rispa_lab::logging::install() {
        eprintln!("error: cannot install the logger: {error}");
        return ExitCode::from(1);
    }
    if let Err(error) = ignore_file_size_signal() {
        eprintln!("error: {error}");
        return ExitCode::from(1);
    }
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => return usage_error(&error),
    };
    match commands::run(cli) {
        Ok(commands::Outcome::Success) => ExitCode::SUCCESS,
        Ok(commands::Outcome::Exit(code)) => ExitCode::from(code),
        Err(error) if commands::is_closed_output(&error) => ExitCode::from(CLOSED_OUTPUT),
        Err(error) if commands::is_vent_failure(&error) => {
            eprintln!("error: {}", flags(&one_line(&error)));
            ExitCode::from(3)
        }
        Err(error) if error.downcast_ref::<commands::UsageError>().is_some() => {
            eprintln!("error: {}", flags(&one_line(&error)));
            ExitCode::from(2)
        }
        Err(error) => {
            eprintln!("error: {}", flags(&one_line(&error)));
            ExitCode::from(1)
        }
    }
}

/// Under a file-size limit (`ulimit -f`) the kernel kills a writer that
/// passes it with SIGXFSZ, before it can vent or finish its file. With the
/// signal caught (by a handler that only sets a flag nobody reads) the write
/// fails with EFBIG instead, and the normal path runs as on a full disk: the
/// valves vent, what was recorded is kept, one `error:` line.
fn ignore_file_size_signal() -> std::io::Result<()> {
    let unread = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGXFSZ, unread).map(|_| ())
}

/// The error and its causes on one line, each cause once: a cause whose text
/// the line already holds (an OS error quoted by its wrapper) is left out.
fn one_line(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string().replace('\n', " ");
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// The library's field names (`` `repeats` ``) in a message as this front
/// end's flags (`--repeats`).
fn flags(message: &str) -> String {
    rispa_ops::fields::render(message, flag, " ")
}

/// The flag that sets a request's field: `-o` for the output, else the
/// field's name in kebab case.
fn flag(field: &str) -> String {
    match field {
        "output" => "-o".to_string(),
        other => format!("--{}", other.replace('_', "-")),
    }
}

/// Help and version go to stdout (exit 0); every other usage error is one
/// line on stderr with exit 2, naming the flag, the value and what is allowed.
fn usage_error(error: &clap::Error) -> ExitCode {
    if matches!(
        error.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        // Printing help can only fail on a closed stdout, which needs no message.
        let _ = error.print();
        return if error.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
            ExitCode::from(2)
        } else {
            ExitCode::SUCCESS
        };
    }
    let text = |kind: ContextKind| match error.get(kind) {
        Some(ContextValue::String(s)) => Some(s.clone()),
        Some(ContextValue::Strings(list)) if !list.is_empty() => Some(list.join(", ")),
        _ => None,
    };
    let line = match (
        error.kind(),
        text(ContextKind::InvalidArg),
        text(ContextKind::InvalidValue),
    ) {
        (ErrorKind::InvalidValue, Some(arg), Some(value)) => {
            let flag = arg.split_whitespace().next().unwrap_or(&arg).to_string();
            let what = flag.trim_start_matches('-').replace('-', " ");
            match text(ContextKind::ValidValue) {
                Some(allowed) => format!(
                    "{flag} {value} is not allowed: unknown {what} '{value}': allowed are {allowed}"
                ),
                None if value.is_empty() => {
                    format!("{flag} '' is not allowed: give a non-empty value")
                }
                None => format!("{flag} {value} is not allowed: give a valid {what}"),
            }
        }
        (ErrorKind::ValueValidation, Some(arg), Some(value)) => {
            let flag = arg.split_whitespace().next().unwrap_or(&arg).to_string();
            let why = std::error::Error::source(error)
                .map(|s| s.to_string())
                .unwrap_or_else(|| "not a valid value".into());
            format!("{flag} {value} is not allowed: {why}")
        }
        _ => error
            .to_string()
            .lines()
            .map(str::trim)
            .filter(|l| {
                !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more information")
            })
            .collect::<Vec<_>>()
            .join("; ")
            .trim_start_matches("error: ")
            .to_string(),
    };
    eprintln!("error: {line}");
    ExitCode::from(2)
}
