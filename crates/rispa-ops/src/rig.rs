//! `rig check`, `rig prepare` and `rig template`: the real rig's set-up, on
//! its bus or on the simulated one, and the mock twin's template.

use std::path::PathBuf;

use rispa_hw::mock::ScheduledFault;
use rispa_hw::rig_check::{check_rig, prepare_rig, PrepareReport, RigCheckReport, RigCheckRequest};
use rispa_hw::sim_bus::{AnyFault, SimBackend, SimFault, SimOptions, SimWorld};
use rispa_hw::{MockConfig, RigConfig, StartOptions};

use crate::context::{Context, Step};
use crate::error::{Error, Result};

/// Splits fault texts (`KIND:CHANNEL@SECS` for the plant, `nack:…` and the
/// like for the bus) into plant faults and bus faults.
///
/// # Errors
/// [`Error::Options`] naming the text that is neither.
pub fn parse_faults(texts: &[String]) -> Result<(Vec<ScheduledFault>, Vec<SimFault>)> {
    let (mut plant, mut bus) = (Vec::new(), Vec::new());
    for text in texts {
        let fault = text.parse::<AnyFault>().map_err(|e| {
            // The parser's text names the fault already (`fault = TEXT is …`).
            let why = e.to_string();
            Error::Options(match why.strip_prefix("fault = ") {
                Some(rest) => format!("`fault` = {rest}"),
                None => format!("`fault` = {text}: {why}"),
            })
        })?;
        match fault {
            AnyFault::Plant(f) => plant.push(f),
            AnyFault::Bus(f) => bus.push(f),
        }
    }
    Ok((plant, bus))
}

/// Which bus a rig tool runs on.
#[derive(Debug, Clone, PartialEq)]
pub enum RigBus {
    /// The real `/dev/i2c-N` buses (the `linux` feature).
    Real,
    /// The configuration's chips as register-level simulators on the mock's plant.
    Simulated {
        /// Bus and plant faults to inject.
        faults: Vec<String>,
        /// Seed of the simulated plant.
        seed: u64,
    },
}

impl RigBus {
    /// The bus a front end's switches name: simulated (with `faults` to
    /// inject and the plant's `seed`) or the real one.
    ///
    /// # Errors
    /// [`Error::Options`] for faults on the real bus: they can only be injected
    /// into the simulated one.
    pub fn from_switches(simulated: bool, faults: Vec<String>, seed: u64) -> Result<Self> {
        if simulated {
            return Ok(Self::Simulated { faults, seed });
        }
        if !faults.is_empty() {
            return Err(Error::Options(
                "`fault` is for the simulated bus (`sim`); a real rig has its own".into(),
            ));
        }
        Ok(Self::Real)
    }
}

/// `rig check` as a front end asks for it.
#[derive(Debug, Clone, PartialEq)]
pub struct RigCheck {
    /// The rig configuration (TOML).
    pub rig_config: PathBuf,
    /// The bus to check on.
    pub bus: RigBus,
    /// Start even when a DAC's EEPROM does not hold its vent code.
    pub allow_unprepared_dac: bool,
    /// The control rate a tick must fit (Hz), as the runs on the rig will use it.
    pub rate_hz: f64,
}

/// `rig prepare` as a front end asks for it.
#[derive(Debug, Clone, PartialEq)]
pub struct RigPrepare {
    /// The rig configuration (TOML).
    pub rig_config: PathBuf,
    /// The bus to prepare on.
    pub bus: RigBus,
}

/// The configuration, and the simulated backend if the bus is simulated.
fn open(rig_config: &PathBuf, bus: &RigBus) -> Result<(RigConfig, Option<SimBackend>)> {
    crate::inputs::refuse_special_input(rig_config, "rig configuration")?;
    let config = RigConfig::from_toml_file(rig_config)?;
    let backend = match bus {
        RigBus::Real => None,
        RigBus::Simulated { faults, seed } => {
            let (plant, bus_faults) = parse_faults(faults)?;
            let mut mock = MockConfig::paper(config.n_channels(), *seed);
            mock.faults = plant;
            let options = SimOptions {
                faults: bus_faults,
                ..SimOptions::default()
            };
            Some(SimBackend::new(SimWorld::new(&config, mock, &options)?))
        }
    };
    Ok((config, backend))
}

impl Step for RigCheck {
    type Report = RigCheckReport;

    /// Probes every device, vents, reads every input and sensor and times
    /// whole control ticks at `rate_hz`; the report lists every mismatch,
    /// a tick that does not fit its period among them (see [`RigCheckReport::ok`]).
    fn run(&self, _context: &mut Context<'_>) -> Result<RigCheckReport> {
        let (config, backend) = open(&self.rig_config, &self.bus)?;
        let request = RigCheckRequest {
            start: StartOptions {
                allow_unprepared_eeprom: self.allow_unprepared_dac,
                ..StartOptions::default()
            },
            rate_hz: self.rate_hz,
            ..RigCheckRequest::new(config)
        };
        Ok(match backend {
            Some(mut sim) => check_rig(&request, &mut sim)?,
            None => check_real(&request)?,
        })
    }
}

impl Step for RigPrepare {
    type Report = PrepareReport;

    /// Stores every DAC's vent code as its power-up output (leaving right ones alone).
    fn run(&self, _context: &mut Context<'_>) -> Result<PrepareReport> {
        let (config, backend) = open(&self.rig_config, &self.bus)?;
        Ok(match backend {
            Some(mut sim) => prepare_rig(&config, &mut sim)?,
            None => prepare_real(&config)?,
        })
    }
}

/// The templates `rig template` prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Template {
    /// The mock rig's twin (plant, valves, sensors, reference).
    Mock,
}

impl rispa_core::choice::Choice for Template {
    const WHAT: &'static str = "template";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[(
        Template::Mock,
        "mock",
        "the mock rig's twin (plant, valves, sensors, reference)",
    )];
}

rispa_core::choice_traits!(Template);

/// `rig template` as a front end asks for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RigTemplate {
    /// Which template.
    pub kind: Template,
}

impl Step for RigTemplate {
    type Report = String;

    /// The template's text: every key with its default, unit and source.
    fn run(&self, _context: &mut Context<'_>) -> Result<String> {
        Ok(match self.kind {
            Template::Mock => rispa_hw::twin::twin_template(),
        })
    }
}

#[cfg(feature = "linux")]
fn check_real(request: &RigCheckRequest) -> Result<RigCheckReport> {
    Ok(check_rig(
        request,
        &mut rispa_hw::linux::LinuxBackend::new(),
    )?)
}

#[cfg(feature = "linux")]
fn prepare_real(config: &RigConfig) -> Result<PrepareReport> {
    Ok(prepare_rig(
        config,
        &mut rispa_hw::linux::LinuxBackend::new(),
    )?)
}

#[cfg(not(feature = "linux"))]
fn check_real(_request: &RigCheckRequest) -> Result<RigCheckReport> {
    Err(no_real_bus())
}

#[cfg(not(feature = "linux"))]
fn prepare_real(_config: &RigConfig) -> Result<PrepareReport> {
    Err(no_real_bus())
}

#[cfg(not(feature = "linux"))]
fn no_real_bus() -> Error {
    Error::Options(
        "the real bus needs rispa built with the linux feature; give `sim` for the simulated one"
            .into(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_are_refused_on_the_real_bus_and_kept_on_the_simulated_one() {
        let faults = vec!["missing:0x4a".to_string()];
        let err = RigBus::from_switches(false, faults.clone(), 3).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("`fault` is for the simulated bus"),
            "{err}"
        );
        assert_eq!(
            RigBus::from_switches(false, vec![], 3).unwrap(),
            RigBus::Real
        );
        assert_eq!(
            RigBus::from_switches(true, faults.clone(), 3).unwrap(),
            RigBus::Simulated { faults, seed: 3 }
        );
    }

    #[test]
    fn the_template_choice_has_a_sound_table() {
        rispa_core::choice::check_table::<Template>().unwrap();
    }

    #[test]
    fn faults_split_into_plant_and_bus_and_a_bad_one_is_named() {
        let texts = ["leak:0@7.0".to_string(), "missing:0x4a".to_string()];
        let (plant, bus) = parse_faults(&texts).unwrap();
        assert_eq!((plant.len(), bus.len()), (1, 1));
        let err = parse_faults(&["melt:0@1".to_string()])
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("`fault` = melt:0@1 is not supported: "),
            "{err}"
        );
    }
}
