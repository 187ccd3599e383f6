//! `rispa rig check`, `rispa rig prepare` and `rispa rig template`: arguments in, the library's report out.

use anyhow::{bail, Result};
use rispa_hw::rig_check::{check_rig, prepare_rig, RigCheckRequest};
use rispa_hw::sim_bus::{SimBackend, SimOptions, SimWorld};
use rispa_hw::{MockConfig, RigConfig, StartOptions};

use crate::cli::{RigCommand, RigToolArgs, TemplateArg};

fn sim_backend(args: &RigToolArgs, config: &RigConfig) -> Result<SimBackend> {
    let (plant, bus) = super::rig::faults(&args.faults)?;
    let mut mock = MockConfig::paper(config.n_channels(), args.seed);
    mock.faults = plant;
    let options = SimOptions {
        faults: bus,
        ..SimOptions::default()
    };
    Ok(SimBackend::new(SimWorld::new(config, mock, &options)?))
}

pub fn run(command: &RigCommand) -> Result<()> {
    let args = match command {
        RigCommand::Check(args) | RigCommand::Prepare(args) => args,
        RigCommand::Template {
            kind: TemplateArg::Mock,
        } => return super::print(&rispa_hw::twin::twin_template()),
    };
    if !args.sim && !args.faults.is_empty() {
        bail!("--fault is for the simulated bus (--sim); a real rig has its own");
    }
    let config = RigConfig::from_toml_file(&args.rig_config)?;
    match command {
        RigCommand::Check(_) => {
            let request = RigCheckRequest {
                start: StartOptions {
                    allow_unprepared_eeprom: args.allow_unprepared_dac,
                    ..StartOptions::default()
                },
                ..RigCheckRequest::new(config.clone())
            };
            let report = if args.sim {
                check_rig(&request, &mut sim_backend(args, &config)?)?
            } else {
                check_real(&request)?
            };
            super::print(&format!("{report}\n"))?;
            if !report.ok() {
                bail!("rig check: {}", report.problems.join("; "));
            }
        }
        RigCommand::Prepare(_) => {
            let report = if args.sim {
                prepare_rig(&config, &mut sim_backend(args, &config)?)?
            } else {
                prepare_real(&config)?
            };
            super::print(&format!("{report}\n"))?;
        }
        RigCommand::Template { .. } => {}
    }
    Ok(())
}

#[cfg(feature = "linux")]
fn check_real(request: &RigCheckRequest) -> Result<rispa_hw::rig_check::RigCheckReport> {
    use anyhow::Context as _;
    check_rig(request, &mut rispa_hw::linux::LinuxBackend::new()).context("rig check")
}

#[cfg(feature = "linux")]
fn prepare_real(config: &RigConfig) -> Result<rispa_hw::rig_check::PrepareReport> {
    use anyhow::Context as _;
    prepare_rig(config, &mut rispa_hw::linux::LinuxBackend::new()).context("rig prepare")
}

#[cfg(not(feature = "linux"))]
fn check_real(_request: &RigCheckRequest) -> Result<rispa_hw::rig_check::RigCheckReport> {
    bail!(
        "the real bus needs rispa built with the `linux` feature; give --sim for the simulated one"
    )
}

#[cfg(not(feature = "linux"))]
fn prepare_real(_config: &RigConfig) -> Result<rispa_hw::rig_check::PrepareReport> {
    bail!(
        "the real bus needs rispa built with the `linux` feature; give --sim for the simulated one"
    )
}
