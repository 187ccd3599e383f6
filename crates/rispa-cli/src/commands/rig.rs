//! What `replay` and `calibrate` share: opening the rig, signals, the progress bar.

use std::io::IsTerminal;

use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rispa_hw::mock::ScheduledFault;
use rispa_hw::pacing::{Pacing, StopRequest, SIGINT, SIGTERM};
use rispa_hw::{MockConfig, MockRig, Rig, SafeRig, ValveLimits};

use crate::cli::RigArgs;

/// A rig chosen at run time.
pub type AnyRig = SafeRig<Box<dyn Rig + Send>>;

/// Opens the rig named by `--rig`, driven at `period_secs` (the mock's simulated time per read).
///
/// Checks the flags first: an unknown rig, `--rig-config` or `--fault` where they do not
/// apply, and `--speed max` on hardware are refused before anything is opened.
pub fn open(args: &RigArgs, period_secs: f64) -> Result<(AnyRig, Pacing)> {
    let pacing = Pacing::from_speed(&args.speed)?;
    match args.rig.as_str() {
        "mock" => {
            if args.rig_config.is_some() || args.allow_unprepared_dac {
                bail!("--rig-config and --allow-unprepared-dac are for --rig i2c and i2c-sim; the mock rig takes --seed, --spas and --fault");
            }
            super::check_spas(args.spas)?;
            let mut config = MockConfig::paper(args.spas, args.seed);
            config.period_secs = period_secs;
            config.faults = args
                .faults
                .iter()
                .map(|text| text.parse::<ScheduledFault>().map_err(|e| anyhow::anyhow!("--fault {text}: {e}")))
                .collect::<Result<_>>()?;
            let rig = MockRig::new(config)?;
            let boxed: Box<dyn Rig + Send> = Box::new(rig);
            Ok((SafeRig::new(boxed, ValveLimits::paper()), pacing))
        }
        "i2c" => {
            if !args.faults.is_empty() {
                bail!("--fault injects faults into the mock rig only; a real rig has its own");
            }
            pacing.check_rig(false)?;
            let Some(path) = &args.rig_config else {
                bail!("--rig i2c needs --rig-config rig.toml (buses, mux ports, addresses, valve range)");
            };
            open_i2c(path, &start_options(args))
        }
        "i2c-sim" => {
            let Some(path) = &args.rig_config else {
                bail!("--rig i2c-sim needs --rig-config rig.toml (the rig to simulate)");
            };
            open_sim(args, path, period_secs, pacing)
        }
        other => bail!(
            "unknown rig '{other}': allowed are mock (a simulated ring), i2c (real valves and sensors, with --rig-config FILE) and i2c-sim (the real drivers on a simulated bus, with --rig-config FILE)"
        ),
    }
}

fn start_options(args: &RigArgs) -> rispa_hw::StartOptions {
    rispa_hw::StartOptions {
        allow_unprepared_eeprom: args.allow_unprepared_dac,
        ..rispa_hw::StartOptions::default()
    }
}

/// Splits `--fault` texts into plant faults and bus faults.
pub fn sim_faults(
    texts: &[String],
) -> Result<(Vec<ScheduledFault>, Vec<rispa_hw::sim_bus::SimFault>)> {
    let (mut plant, mut bus) = (Vec::new(), Vec::new());
    for text in texts {
        match text
            .parse::<rispa_hw::sim_bus::AnyFault>()
            .map_err(|e| anyhow::anyhow!("--fault {text}: {e}"))?
        {
            rispa_hw::sim_bus::AnyFault::Plant(f) => plant.push(f),
            rispa_hw::sim_bus::AnyFault::Bus(f) => bus.push(f),
        }
    }
    Ok((plant, bus))
}

fn open_sim(
    args: &RigArgs,
    path: &std::path::Path,
    period_secs: f64,
    pacing: Pacing,
) -> Result<(AnyRig, Pacing)> {
    use anyhow::Context;
    let config = rispa_hw::RigConfig::from_toml_file(path)?;
    let limits = config.valve_limits()?;
    let (plant, bus) = sim_faults(&args.faults)?;
    let mut mock = MockConfig::paper(config.n_channels(), args.seed);
    mock.period_secs = period_secs;
    mock.faults = plant;
    let sim = rispa_hw::sim_bus::SimOptions {
        faults: bus,
        ..rispa_hw::sim_bus::SimOptions::default()
    };
    let (rig, _) = rispa_hw::sim_bus::SimRig::open(&config, mock, &sim, &start_options(args))
        .with_context(|| format!("cannot open the simulated rig of {}", path.display()))?;
    let boxed: Box<dyn Rig + Send> = Box::new(rig);
    Ok((SafeRig::new(boxed, limits), pacing))
}

#[cfg(feature = "linux")]
fn open_i2c(path: &std::path::Path, start: &rispa_hw::StartOptions) -> Result<(AnyRig, Pacing)> {
    use anyhow::Context;
    let config = rispa_hw::RigConfig::from_toml_file(path)?;
    let limits = config.valve_limits()?;
    let rig = rispa_hw::linux::open_rig(&config, start)
        .with_context(|| format!("cannot open the rig of {}", path.display()))?;
    let boxed: Box<dyn Rig + Send> = Box::new(rig);
    Ok((SafeRig::new(boxed, limits), Pacing::RealTime))
}

#[cfg(not(feature = "linux"))]
fn open_i2c(_path: &std::path::Path, _start: &rispa_hw::StartOptions) -> Result<(AnyRig, Pacing)> {
    bail!("--rig i2c needs rispa built with the `linux` feature (cargo install --path crates/rispa-cli --features linux); this build has the mock rig only")
}

/// A stop request that SIGINT (Ctrl-C) and SIGTERM set; the loops check it every tick.
pub fn stop_on_signals() -> Result<StopRequest> {
    let stop = StopRequest::new();
    for signal in [SIGINT, SIGTERM] {
        // The signal number is stored, so the loop can say which one came.
        signal_hook::flag::register_usize(signal, stop.as_arc(), signal as usize)
            .map_err(|e| anyhow::anyhow!("cannot install the handler for signal {signal}: {e}"))?;
    }
    Ok(stop)
}

/// A progress bar on stderr when it is a terminal, hidden otherwise.
pub fn progress_bar(total: u64, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    let style = ProgressStyle::with_template(
        "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} ticks ({eta} left)",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style.progress_chars("=> "));
    bar.set_message(what.to_string());
    bar
}
