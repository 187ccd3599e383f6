//! The command line, as clap parses it. Every flag names its unit.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "rispa",
    version,
    about = "Design, model and control ring-shaped soft pneumatic actuators (RiSPA)",
    long_about = "Design, model and control ring-shaped soft pneumatic actuators (RiSPA).\n\n\
        Occlusion is a ratio (0.8) or a percentage (80%): 0 is the relaxed lumen, 1 a closed one.\n\
        Exit codes: 0 success, 1 the command failed, 2 bad command line, 130 interrupted."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate an LQR pressure trajectory by closed-loop simulation and write it as MCAP.
    #[command(subcommand)]
    Generate(GenerateKind),
    /// Summarise a trajectory file: topics, duration, and per SPA the final
    /// occlusion, settling time and pressure range.
    Info(InfoArgs),
    /// How many SPAs fit at an occlusion, and the LQR gain and closed-loop poles of the parameters.
    Design(DesignArgs),
}

#[derive(Debug, Subcommand)]
pub enum GenerateKind {
    /// Every SPA steps to the same occlusion.
    Symmetric {
        /// Target occlusion, ratio (0.8) or percentage (80%).
        #[arg(long, allow_hyphen_values = true)]
        occlusion: String,
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Each SPA steps to its own occlusion.
    Asymmetric {
        /// Target occlusion per SPA, comma-separated ratios or percentages (1.0,0.8,0.8,0.8,0.8).
        #[arg(long, allow_hyphen_values = true)]
        occlusion: String,
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Every SPA follows a sinusoidal occlusion from --baseline up to --amplitude.
    Peristaltic {
        /// Peak occlusion of the wave, ratio or percentage.
        #[arg(long, allow_hyphen_values = true)]
        amplitude: String,
        /// Wave frequency (cycles/min); the stomach's is 3.
        #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
        frequency_cpm: f64,
        /// Number of cycles; sets the duration unless --duration-secs is given.
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        cycles: f64,
        /// Trough occlusion of the wave, ratio or percentage.
        #[arg(long, default_value = "0.2", allow_hyphen_values = true)]
        baseline: String,
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Follow targets from a CSV file: time (s), then one occlusion per SPA; linear in between.
    Custom {
        /// The CSV file: `time_secs, occlusion of SPA 0, ..., SPA n-1` per row.
        #[arg(long)]
        targets: PathBuf,
        #[command(flatten)]
        common: CommonArgs,
    },
}

#[derive(Debug, Args)]
pub struct CommonArgs {
    /// Output MCAP file.
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Duration (s); default 10 for steps, the cycles of a wave, the last row of a table.
    #[arg(long, allow_negative_numbers = true)]
    pub duration_secs: Option<f64>,
    /// Output and control rate (Hz).
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    pub rate_hz: f64,
    /// Number of SPAs in the ring.
    #[arg(long, default_value_t = 5)]
    pub spas: usize,
    /// TOML file overriding default parameters and controller weights (SI units, see README).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Seed for anything random (the fabrication spread of the parameters).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Starting occlusion of every SPA (ratio or percentage); default: fully
    /// retracted at the lowest valve pressure for steps, the reference at t = 0 otherwise.
    #[arg(long, allow_hyphen_values = true)]
    pub initial_occlusion: Option<String>,
    /// Largest internal RK4 step (s); default: chosen from the stability limit.
    #[arg(long, allow_negative_numbers = true)]
    pub max_step_secs: Option<f64>,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The trajectory file.
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct DesignArgs {
    /// Target symmetric occlusion, ratio or percentage.
    #[arg(long, default_value = "0.8", allow_hyphen_values = true)]
    pub occlusion: String,
    /// Effective tip width of a bellows (mm).
    #[arg(long, allow_negative_numbers = true)]
    pub tip_width_mm: Option<f64>,
    /// Number of SPAs for the LQR design.
    #[arg(long, default_value_t = 5)]
    pub spas: usize,
    /// TOML file overriding default parameters and controller weights.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Seed for the fabrication spread.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}
