//! The command line, as clap parses it. Every flag names its unit; every
//! default comes from `rispa_core::defaults`.

use std::path::PathBuf;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};
use rispa_analysis::calibration::StaircaseDirection;
use rispa_analysis::identify::InputSignal;
use rispa_core::choice::Choice;
use rispa_core::controller::ControllerKind;
use rispa_core::defaults;
use rispa_core::simulate::Integrator;
use rispa_figures::FigureKind;
use rispa_hw::pacing::{OverrunPolicy, Pacing};
use rispa_hw::RigKind;
use rispa_ops::inputs::ParamsInput;
use rispa_ops::rig::Template;

/// clap's parser of a closed choice: its names, their help and aliases from
/// the choice's one table, parsed by the choice itself.
fn choice<T: Choice + Clone + Send + Sync>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(T::VARIANTS.iter().map(|&(variant, name, help)| {
        let aliases = T::ALIASES
            .iter()
            .filter(move |(_, v)| *v == variant)
            .map(|(alias, _)| *alias);
        PossibleValue::new(name).help(help).aliases(aliases)
    }))
    .try_map(|text| T::parse(&text))
}

/// clap's parser of an SPA count: a whole number the core's
/// [`rispa_core::generate::check_spas`] allows, refused by clap (exit 2) like
/// any other bad value.
fn spa_count(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(spas) if rispa_core::generate::check_spas(spas).is_ok() => Ok(spas),
        _ => Err(format!(
            "give a whole number of SPAs from 1 to {}",
            defaults::MAX_SPAS
        )),
    }
}

#[derive(Debug, Parser)]
#[command(
    name = "rispa",
    version,
    about = "Design, model and control ring-shaped soft pneumatic actuators (RiSPA)",
    long_about = "Design, model and control ring-shaped soft pneumatic actuators (RiSPA).\n\n\
        Occlusion is a ratio (0.8) or a percentage (80%): 0 is the relaxed lumen, 1 a closed one.\n\
        Exit codes: 0 success, 1 the run failed, 2 bad command line (a flag or its value), 3 a replay or calibration \
        stopped on a detected rig fault (vented, recording kept) or a vent that did not bring every channel down \
        (the line names them), 129 SIGHUP (the terminal went away), 130 SIGINT, 131 SIGQUIT, 143 SIGTERM."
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
    /// Replay a trajectory's pressures on a rig (open loop, as the paper did) or
    /// track its reference from the sensors (--closed-loop), repeated, recorded as MCAP.
    Replay(ReplayArgs),
    /// Run the calibration staircase (-80 → 140 kPa in 5 kPa steps of 5 s, sampled
    /// at 4.9 s) and fit pressure → occlusion per SPA and counts → occlusion per sensor.
    Calibrate(CalibrateArgs),
    /// The paper's tables from a rig recording: per SPA the median and standard deviation
    /// over repeats of the final occlusion, the error, the settling time, the tracking error.
    Analyze(AnalyzeArgs),
    /// The real rig's set-up: check every device, or prepare the DACs' power-up output;
    /// print the mock twin's template.
    #[command(subcommand)]
    Rig(RigCommand),
    /// Draw a figure of trajectories, recordings or a calibration as SVG or PNG (the
    /// kind follows the first file unless --kind says).
    Plot(PlotArgs),
    /// One self-contained HTML page: the tables next to the paper's numbers, every figure,
    /// the provenance of each file.
    Report(ReportArgs),
    /// Write a Foxglove layout: the ring in the 3D panel, occlusion and pressure per SPA.
    Layout(LayoutArgs),
    /// Fit the model to rig recordings (a calibration staircase, replays): per SPA the
    /// static map, the time constant and the valve lag with standard errors, the
    /// prediction fit on held-out repeats; write a parameter file for generate --params.
    Identify(IdentifyArgs),
    /// Restore a recording cut short (SIGKILL, power loss, a full disk): every complete
    /// chunk of BROKEN (NAME.mcap.partial or a cut NAME.mcap) into a new, finished file.
    Recover(RecoverArgs),
}

/// `rispa recover`
#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The cut recording (a `.partial` left by a killed run, or a file without its end).
    pub broken: PathBuf,
    /// The file to write (a new MCAP with summary and indexes).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Figure size and PNG resolution, shared by plot and report.
#[derive(Debug, Args)]
pub struct FigureSizeArgs {
    /// Figure width (px); default: the kind's (480 for one panel, 960 for a grid).
    #[arg(long)]
    pub width_px: Option<u32>,
    /// Figure height (px); default: the kind's.
    #[arg(long)]
    pub height_px: Option<u32>,
    /// PNG pixels per figure pixel.
    #[arg(long, default_value_t = rispa_figures::DEFAULT_PNG_SCALE, allow_negative_numbers = true)]
    pub png_scale: f64,
}

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The files: trajectories (rispa generate), recordings (rispa replay), a calibration
    /// (cal.json or cal.staircase.mcap); a recording's trajectory adds its simulation.
    pub files: Vec<PathBuf>,
    /// Output image: .svg or .png (by the extension).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// The figure; default: trajectory, recording or calibration, from the first file.
    #[arg(long, value_parser = choice::<FigureKind>())]
    pub kind: Option<FigureKind>,
    /// Shape figures: times (s from the start) to draw the ring at, comma-separated.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub at_secs: Vec<f64>,
    /// Design figures: effective tip widths (mm), comma-separated; default: the ring's.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub tip_width_mm: Vec<f64>,
    #[command(flatten)]
    pub size: FigureSizeArgs,
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Directories (their .mcap and .json files) and files.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output page (.html).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub size: FigureSizeArgs,
}

#[derive(Debug, Args)]
pub struct LayoutArgs {
    /// Output layout (.json), for Foxglove's Layouts → Import from file.
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// SPAs to plot.
    #[arg(long, default_value_t = defaults::SPAS, value_parser = spa_count)]
    pub spas: usize,
}

/// `rispa identify`
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// Recordings (MCAP) of one rig: its calibration staircase (NAME.staircase.mcap) and replays.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// The parameter file to write (TOML, the --params shape).
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// What drives the model: the command sent (through the identified valve lag) or the
    /// valve feedback.
    #[arg(long, value_parser = choice::<InputSignal>(), default_value_t = InputSignal::Command)]
    pub input: InputSignal,
    /// A command held at least this long is a plateau of the static map (s).
    #[arg(long, default_value_t = defaults::IDENTIFY_PLATEAU_SECS, allow_negative_numbers = true)]
    pub plateau_secs: f64,
    /// The linear static map is fitted to plateaus at or above this pressure (kPa): the knee.
    #[arg(long, default_value_t = defaults::identify_linear_min_kpa(), allow_negative_numbers = true)]
    pub linear_min_kpa: f64,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `rispa rig ...`
#[derive(Debug, Subcommand)]
pub enum RigCommand {
    /// Probe every device (address, ID registers, mux port), read every input and
    /// range sensor, vent every channel, time whole control ticks (every read and
    /// write) at --rate-hz; print a table; exit 1 on any mismatch, a sensor that does
    /// not read, or a tick longer than its period.
    Check(RigCheckArgs),
    /// Program every MCP4725's EEPROM with its vent code (polling RDY), so the
    /// valves power up vented; DACs that already hold it are left alone.
    Prepare(RigToolArgs),
    /// Print a rig configuration template: `mock` prints the twin TOML of --rig mock
    /// --rig-config, every key with its default, unit and source.
    Template {
        /// Which template.
        #[arg(value_parser = choice::<Template>())]
        kind: Template,
    },
}

/// `rispa rig check`: the rig, and the rate its ticks must fit.
#[derive(Debug, Args)]
pub struct RigCheckArgs {
    #[command(flatten)]
    pub rig: RigToolArgs,
    /// The control rate the rig will run at (Hz): one tick (every sensor and input
    /// read, every DAC written) must fit its period, 1 / rate.
    #[arg(long, default_value_t = defaults::RATE_HZ, allow_negative_numbers = true)]
    pub rate_hz: f64,
}

/// The rig of `rispa rig check` / `prepare`.
#[derive(Debug, Args)]
pub struct RigToolArgs {
    /// Rig configuration TOML (buses, mux ports, addresses, topologies, valve range in kPa).
    #[arg(long)]
    pub rig_config: PathBuf,
    /// Run on the simulated bus (the configuration's chips as register-level simulators).
    #[arg(long)]
    pub sim: bool,
    /// Simulated bus only: a bus fault, e.g. nack:0x70.2/0x62@1.5*3, missing:0x4a,
    /// wrong-id:0x70.1/0x13, unprepared:all (see rispa_hw::sim_bus); repeatable.
    #[arg(long = "fault", value_name = "FAULT")]
    pub faults: Vec<String>,
    /// Simulated bus only: seed of the simulated plant.
    #[arg(long, default_value_t = defaults::SEED)]
    pub seed: u64,
    /// Start even when a DAC's EEPROM does not hold its vent code.
    #[arg(long)]
    pub allow_unprepared_dac: bool,
}

/// The controller and its options, shared by generate and replay --closed-loop.
#[derive(Debug, Args)]
pub struct ControllerArgs {
    /// The feedback law [default: lqr].
    #[arg(long, value_parser = choice::<ControllerKind>())]
    pub controller: Option<ControllerKind>,
    /// Finite-horizon controller: the horizon T (s), from the start of the trajectory
    /// (of each repeat in a replay) [default: 2].
    #[arg(long, allow_negative_numbers = true)]
    pub horizon_secs: Option<f64>,
    /// Finite-horizon controller: the terminal cost is this times the state weight Q
    /// [default: 100].
    #[arg(long, allow_negative_numbers = true)]
    pub terminal_weight: Option<f64>,
}

/// Which rig, shared by replay and calibrate.
#[derive(Debug, Args)]
pub struct RigArgs {
    /// The rig: `mock` (a simulated ring), `i2c` (real valves and sensors; needs
    /// --rig-config and rispa built with the `linux` feature) or `i2c-sim` (the real
    /// drivers on a register-level simulated bus of --rig-config, on the mock's plant).
    #[arg(long, value_parser = choice::<RigKind>())]
    pub rig: RigKind,
    /// Rig configuration TOML for `--rig i2c` / `i2c-sim` (buses, mux ports, addresses,
    /// topologies, valve range in kPa); for `--rig mock` the twin TOML (plant, valves,
    /// sensors: `rispa rig template mock` prints every key).
    #[arg(long)]
    pub rig_config: Option<PathBuf>,
    /// `--rig i2c` / `i2c-sim`: start even when a DAC's EEPROM does not hold its vent code.
    #[arg(long)]
    pub allow_unprepared_dac: bool,
    /// Mock rig: seed of its fabrication spread and noise (a calibration belongs to one seed).
    #[arg(long, default_value_t = defaults::SEED)]
    pub seed: u64,
    /// Mock rig: number of channels (SPAs) [default: replay, the trajectory's; else 5].
    #[arg(long, value_parser = spa_count)]
    pub spas: Option<usize>,
    /// Mock rig and i2c-sim: inject a fault, KIND:CHANNEL@SECS with KIND sensor-dropout,
    /// stuck-valve or leak and SECS the simulated time (s, rests and settling included);
    /// i2c-sim also takes bus faults (nack:0x70.2/0x62@1.5*3, ...); repeatable.
    #[arg(long = "fault", value_name = "KIND:CHANNEL@SECS")]
    pub faults: Vec<String>,
    /// `1` for real time (deadlines every period), `max` for as fast as possible (mock rig only).
    #[arg(long, value_parser = choice::<Pacing>(), default_value = "1")]
    pub speed: Pacing,
    /// Run the loop with real-time scheduling (Linux): SCHED_FIFO at priority 80 and all
    /// memory locked; needs CAP_SYS_NICE and CAP_IPC_LOCK (root, or rtprio/memlock limits),
    /// and fails in one line before any valve moves without them.
    #[arg(long)]
    pub realtime: bool,
    /// SCHED_FIFO priority (1-99) instead of 80; implies --realtime.
    #[arg(long, value_name = "PRIORITY")]
    pub realtime_priority: Option<i32>,
    /// Pin the loop to this CPU (e.g. one kept free with isolcpus=); implies --realtime.
    #[arg(long, value_name = "CPU")]
    pub realtime_cpu: Option<usize>,
    /// A tick that starts more than half a period late: `skip` runs it, skips the deadlines
    /// already past (their samples are not sent) and logs the gap; `stop` ends the run as a
    /// fault (exit 3).
    #[arg(long, value_parser = choice::<OverrunPolicy>(), default_value = "skip")]
    pub overrun: OverrunPolicy,
    /// Serve the run live while recording it, over the Foxglove WebSocket protocol, at
    /// ADDR (default 127.0.0.1:8765; 0.0.0.0:8765 for other machines): the same topics as
    /// the file, as they are written.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub live: Option<std::net::SocketAddr>,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The trajectory file (from rispa generate); its /rispa/command pressures (kPa) are replayed.
    pub trajectory: PathBuf,
    #[command(flatten)]
    pub rig: RigArgs,
    /// Output recording (MCAP).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Passes through the trajectory, each from the same start (vent, rest, settle).
    #[arg(long, default_value_t = defaults::REPEATS)]
    pub repeats: u32,
    /// Track the trajectory's reference from the calibrated sensors with an online LQR
    /// (integral action, Kalman observer) instead of replaying its pressures.
    #[arg(long)]
    pub closed_loop: bool,
    #[command(flatten)]
    pub controller: ControllerArgs,
    /// Calibration JSON of this rig (from rispa calibrate): counts → occlusion, and the
    /// pressure → occlusion maps for the start pressure and the closed loop's feed-forward.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Vented rest before each repeat (s).
    #[arg(long, default_value_t = defaults::REST_SECS, allow_negative_numbers = true)]
    pub rest_secs: f64,
    /// Hold at the trajectory's start pressure before each repeat (s).
    #[arg(long, default_value_t = defaults::SETTLE_SECS, allow_negative_numbers = true)]
    pub settle_secs: f64,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// Output calibration JSON; the staircase recording goes next to it (NAME.staircase.mcap).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Step height of the staircase (kPa); the valve range holds 2 … 10 000 steps.
    #[arg(long, default_value_t = defaults::staircase_step_kpa(), allow_negative_numbers = true)]
    pub step_kpa: f64,
    /// Duration of each step (s): at least two loop periods, at most 600 s, and 24 h for the whole staircase.
    #[arg(long, default_value_t = defaults::STAIRCASE_STEP_SECS, allow_negative_numbers = true)]
    pub step_secs: f64,
    /// Sample time inside each step (s): in its second half (the SPA has settled), before it ends.
    #[arg(long, default_value_t = defaults::STAIRCASE_SAMPLE_AT_SECS, allow_negative_numbers = true)]
    pub sample_at_secs: f64,
    /// Which way the staircase runs: up (the paper's), down (the branch trajectories approach
    /// their holds on), or both (the map through the middle of the hysteresis, and its width).
    #[arg(long, value_parser = choice::<StaircaseDirection>(), default_value_t = StaircaseDirection::Up)]
    pub direction: StaircaseDirection,
}

#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// The rig recording (from rispa replay), or a trajectory (from rispa generate).
    pub file: PathBuf,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Window at the end of each repeat averaged into the final occlusion (s).
    #[arg(long, default_value_t = defaults::FINAL_WINDOW_SECS, allow_negative_numbers = true)]
    pub final_window_secs: f64,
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
        #[arg(long, default_value_t = defaults::WAVE_FREQUENCY_CPM, allow_negative_numbers = true)]
        frequency_cpm: f64,
        /// Number of cycles; sets the duration unless --duration-secs is given.
        #[arg(long, default_value_t = defaults::WAVE_CYCLES, allow_negative_numbers = true)]
        cycles: f64,
        /// Trough occlusion of the wave, ratio or percentage.
        #[arg(long, default_value_t = defaults::WAVE_BASELINE.to_string(), allow_hyphen_values = true)]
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

impl GenerateKind {
    /// The flags every scenario shares.
    pub fn common(&self) -> &CommonArgs {
        match self {
            GenerateKind::Symmetric { common, .. }
            | GenerateKind::Asymmetric { common, .. }
            | GenerateKind::Peristaltic { common, .. }
            | GenerateKind::Custom { common, .. } => common,
        }
    }
}

/// The ring a model is built for: `generate` and `design` share these.
#[derive(Debug, Args)]
pub struct RingArgs {
    /// Number of SPAs in the ring [default: the parameter file's; for generate, the
    /// scenario's (one occlusion per SPA); else 5].
    #[arg(long, value_parser = spa_count)]
    pub spas: Option<usize>,
    /// TOML file overriding default parameters and controller weights (SI units, see README).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Seed for anything random (the fabrication spread of the parameters).
    #[arg(long, default_value_t = defaults::SEED)]
    pub seed: u64,
}

impl RingArgs {
    /// The parameters these flags name: the file, or the paper's defaults.
    pub fn params_input(&self) -> ParamsInput {
        self.params
            .clone()
            .map_or(ParamsInput::Defaults, ParamsInput::File)
    }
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
    #[arg(long, default_value_t = defaults::RATE_HZ, allow_negative_numbers = true)]
    pub rate_hz: f64,
    #[command(flatten)]
    pub ring: RingArgs,
    /// Starting occlusion of every SPA (ratio or percentage); default: fully
    /// retracted at the lowest valve pressure for steps, the reference at t = 0 otherwise.
    #[arg(long, allow_hyphen_values = true)]
    pub initial_occlusion: Option<String>,
    /// How the plant advances between control ticks: exact (zero-order hold) for the
    /// linear model, rk4 for a calibrated one (auto), or either on request.
    #[arg(long, value_parser = choice::<Integrator>(), default_value_t = Integrator::Auto)]
    pub integrator: Integrator,
    /// Largest internal RK4 step (s); default: chosen from the stability limit.
    #[arg(long, allow_negative_numbers = true)]
    pub max_step_secs: Option<f64>,
    /// Calibration JSON (from rispa calibrate): its per-SPA pressure → occlusion maps
    /// replace the linear static map in the feed-forward and the simulated plant.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Accept targets at which neighbouring tips overlap (both deeper than the largest
    /// occlusion at which the ring's tips fit, the chord criterion of `rispa design`).
    #[arg(long)]
    pub allow_overlap: bool,
    #[command(flatten)]
    pub controller: ControllerArgs,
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
    #[arg(long, default_value_t = defaults::DESIGN_OCCLUSION.to_string(), allow_hyphen_values = true)]
    pub occlusion: String,
    /// Effective tip width of a bellows (mm).
    #[arg(long, allow_negative_numbers = true)]
    pub tip_width_mm: Option<f64>,
    #[command(flatten)]
    pub ring: RingArgs,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}
