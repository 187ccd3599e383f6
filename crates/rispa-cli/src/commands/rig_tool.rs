//! `rispa rig check`, `rispa rig prepare` and `rispa rig template`: arguments
//! → a `rispa_ops` rig step → the report as text.

use anyhow::{bail, Result};
use rispa_mcap::Invocation;
use rispa_ops::{Context, RigBus, RigCheck, RigPrepare, RigTemplate, Step};

use crate::cli::{RigCommand, RigToolArgs};

/// The bus the flags name.
fn bus(args: &RigToolArgs) -> Result<RigBus> {
    Ok(RigBus::from_switches(
        args.sim,
        args.faults.clone(),
        args.seed,
    )?)
}

pub fn run(command: &RigCommand) -> Result<()> {
    let mut context = Context::new(Invocation::cli());
    match command {
        RigCommand::Template { kind } => {
            super::print(&RigTemplate { kind: *kind }.run(&mut context)?)
        }
        RigCommand::Check(args) => {
            let report = RigCheck {
                rig_config: args.rig.rig_config.clone(),
                bus: bus(&args.rig)?,
                allow_unprepared_dac: args.rig.allow_unprepared_dac,
                rate_hz: args.rate_hz,
            }
            .run(&mut context)?;
            super::print(&format!("{report}\n"))?;
            if !report.ok() {
                bail!("rig check: {}", report.problems.join("; "));
            }
            Ok(())
        }
        RigCommand::Prepare(args) => {
            let report = RigPrepare {
                rig_config: args.rig_config.clone(),
                bus: bus(args)?,
            }
            .run(&mut context)?;
            super::print(&format!("{report}\n"))
        }
    }
}
