//! `rispa`: design RiSPA rings, generate LQR pressure trajectories as MCAP
//! files and inspect them.
//!
//! Exit codes: 0 success; 1 the command failed (bad input, numerical failure,
//! I/O, a rig error); 2 the command line itself is wrong (clap's usage
//! errors); 3 a replay stopped on a detected rig fault (valves vented, the
//! recording finished); 130 interrupted by SIGINT (Ctrl-C) and 143 by
//! SIGTERM, i.e. 128 + the signal number (valves vented, files finished).

mod cli;
mod commands;
mod params_file;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match commands::run(cli) {
        Ok(commands::Outcome::Success) => ExitCode::SUCCESS,
        Ok(commands::Outcome::Exit(code)) => ExitCode::from(code),
        Err(error) => {
            // One line: the error and its causes, no backtrace.
            let chain: Vec<String> = error.chain().map(|cause| cause.to_string()).collect();
            eprintln!("error: {}", chain.join(": "));
            ExitCode::from(1)
        }
    }
}
