//! `rispa`: design RiSPA rings, generate LQR pressure trajectories as MCAP
//! files and inspect them.
//!
//! Exit codes: 0 success; 1 the command failed (bad input, numerical failure,
//! I/O); 2 the command line itself is wrong (clap's usage errors); 130
//! interrupted by Ctrl-C.

mod cli;
mod commands;
mod params_file;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // One line: the error and its causes, no backtrace.
            let chain: Vec<String> = error.chain().map(|cause| cause.to_string()).collect();
            eprintln!("error: {}", chain.join(": "));
            ExitCode::from(1)
        }
    }
}
