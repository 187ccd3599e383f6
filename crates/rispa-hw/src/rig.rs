//! Which rig a command runs on, chosen at run time: the request's rig part.
//!
//! [`RigSpec`] names the rig (the mock with its configuration, or a real
//! I2C rig from a configuration file) and the pacing; [`RigSpec::open`]
//! checks the combination before anything is opened and returns it inside
//! the [`SafeRig`], which enforces the valve range and vents on every exit.

use rispa_core::choice::Choice;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::i2c_rig::StartOptions;
use crate::mock::{MockConfig, MockRig};
use crate::pacing::{OverrunPolicy, Pacing};
use crate::realtime::RealtimeOptions;
use crate::safety::{SafeRig, ValveLimits};
use crate::sim_bus::{SimFault, SimOptions, SimRig};
use crate::traits::Rig;

/// A rig chosen at run time, behind the safety layer.
pub type AnyRig = SafeRig<Box<dyn Rig + Send>>;

/// The kinds of rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RigKind {
    /// The simulated ring ([`MockRig`]).
    Mock,
    /// Real valves and sensors over Linux I2C (needs the `linux` feature).
    I2c,
    /// The real drivers on a register-level simulated bus of the rig
    /// configuration, on the mock's plant ([`crate::sim_bus`]).
    I2cSim,
}

impl rispa_core::choice::Choice for RigKind {
    const WHAT: &'static str = "rig";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
        (RigKind::Mock, "mock", "a simulated ring"),
        (
            RigKind::I2c,
            "i2c",
            "real valves and sensors (needs --rig-config and the `linux` feature)",
        ),
        (
            RigKind::I2cSim,
            "i2c-sim",
            "the real drivers on a register-level simulated bus of --rig-config, on the mock's plant",
        ),
    ];
}

rispa_core::choice_traits!(RigKind);

/// Which rig, how configured, how paced.
#[derive(Debug, Clone, PartialEq)]
pub struct RigSpec {
    pub kind: RigKind,
    /// The mock's configuration (its SPA count, seed, plant faults); its
    /// period is set by [`RigSpec::open`]. The simulated bus runs this plant
    /// too (with the configuration's channel count).
    pub mock: MockConfig,
    /// The rig configuration TOML of a real or simulated I2C rig, or the
    /// twin TOML of the mock ([`crate::twin::TwinConfig`], which replaces `mock.twin`).
    pub config_path: Option<PathBuf>,
    /// Real time or as fast as possible.
    pub pacing: Pacing,
    /// How an I2C rig starts (EEPROM check, self-test).
    pub start: StartOptions,
    /// Faults of the simulated bus.
    pub bus_faults: Vec<SimFault>,
    /// Real-time scheduling for the loop's thread ([`crate::realtime`]).
    pub realtime: RealtimeOptions,
    /// What a late tick does (real time only).
    pub overrun: OverrunPolicy,
}

impl RigSpec {
    /// The mock rig of `config`, as fast as possible.
    pub fn mock(config: MockConfig) -> Self {
        RigSpec {
            kind: RigKind::Mock,
            mock: config,
            config_path: None,
            pacing: Pacing::AsFastAsPossible,
            start: StartOptions::default(),
            bus_faults: Vec::new(),
            realtime: RealtimeOptions::default(),
            overrun: OverrunPolicy::Skip,
        }
    }

    /// Checks the combination of settings before anything is opened.
    ///
    /// # Errors
    /// [`Error::Options`] for a configuration file given to the mock, faults
    /// or `--speed max` given to a real rig, or a real rig without a
    /// configuration, real-time scheduling without real-time pacing or at a
    /// priority outside 1 … 99; the mock's own checks.
    pub fn validate(&self) -> Result<()> {
        self.realtime.check()?;
        if self.realtime.is_requested() && self.pacing != Pacing::RealTime {
            return Err(Error::Options {
                message: "`realtime` needs a loop paced in real time (`speed` = 1)".into(),
            });
        }
        match self.kind {
            RigKind::Mock => {
                if self.start.allow_unprepared_eeprom {
                    return Err(Error::Options {
                        message: "`allow_unprepared_dac` is for `rig` = i2c and i2c-sim; the mock rig takes `rig_config` = twin.toml, `seed`, `spas` and `fault`".into(),
                    });
                }
                if !self.bus_faults.is_empty() {
                    return Err(Error::Options {
                        message: "bus faults are for `rig` = i2c-sim; the mock rig takes sensor-dropout, stuck-valve and leak".into(),
                    });
                }
                self.mock_config()?.validate()
            }
            RigKind::I2cSim => {
                if self.config_path.is_none() {
                    return Err(Error::Options {
                        message:
                            "`rig` = i2c-sim needs `rig_config` = rig.toml (the rig to simulate)"
                                .into(),
                    });
                }
                Ok(())
            }
            RigKind::I2c => {
                if !self.mock.faults.is_empty() || !self.bus_faults.is_empty() {
                    return Err(Error::Options {
                        message:
                            "`fault` injects faults into the mock rig only; a real rig has its own"
                                .into(),
                    });
                }
                self.pacing.check_rig(false)?;
                if self.config_path.is_none() {
                    return Err(Error::Options {
                        message: "`rig` = i2c needs `rig_config` = rig.toml (buses, mux ports, addresses, valve range)".into(),
                    });
                }
                Ok(())
            }
        }
    }

    /// Opens the rig, driven at `period_secs` (the mock's simulated time per read).
    ///
    /// # Errors
    /// [`RigSpec::validate`]'s errors, and those of opening the rig.
    pub fn open(&self, period_secs: f64) -> Result<AnyRig> {
        self.validate()?;
        match self.kind {
            RigKind::Mock => {
                let mut config = self.mock_config()?;
                config.period_secs = period_secs;
                let rig: Box<dyn Rig + Send> = Box::new(MockRig::new(config)?);
                Ok(SafeRig::new(rig, ValveLimits::paper()))
            }
            RigKind::I2c => self.open_i2c(),
            RigKind::I2cSim => self.open_sim(period_secs),
        }
    }

    /// The mock's configuration, with the twin of `config_path` when one is given.
    ///
    /// # Errors
    /// The twin file's errors ([`MockConfig::load_twin`]).
    pub fn mock_config(&self) -> Result<MockConfig> {
        match (&self.kind, &self.config_path) {
            (RigKind::Mock, Some(path)) => self.mock.clone().load_twin(path),
            _ => Ok(self.mock.clone()),
        }
    }

    /// The configuration file of an I2C rig.
    fn config(&self) -> Result<crate::RigConfig> {
        let path = self.config_path.as_ref().ok_or_else(|| Error::Options {
            message: "an I2C rig needs `rig_config` = rig.toml".into(),
        })?;
        crate::RigConfig::from_toml_file(path)
    }

    fn open_sim(&self, period_secs: f64) -> Result<AnyRig> {
        let config = self.config()?;
        let limits = config.valve_limits()?;
        let mut mock = self.mock.clone();
        mock.n_spas = config.n_channels();
        mock.period_secs = period_secs;
        // Paced in real time, the bus takes real time: conversions too slow
        // for the period make the loop late, as on the real rig.
        let options = SimOptions {
            faults: self.bus_faults.clone(),
            real_time: self.pacing == Pacing::RealTime,
            ..SimOptions::default()
        };
        let (rig, _) = SimRig::open(&config, mock, &options, &self.start)?;
        let rig: Box<dyn Rig + Send> = Box::new(rig);
        Ok(SafeRig::new(rig, limits))
    }

    #[cfg(feature = "linux")]
    fn open_i2c(&self) -> Result<AnyRig> {
        let config = self.config()?;
        let limits = config.valve_limits()?;
        let rig: Box<dyn Rig + Send> = Box::new(crate::linux::open_rig(&config, &self.start)?);
        Ok(SafeRig::new(rig, limits))
    }

    #[cfg(not(feature = "linux"))]
    fn open_i2c(&self) -> Result<AnyRig> {
        Err(Error::Options {
            message: "`rig` = i2c needs rispa built with the linux feature (cargo install --path crates/rispa-cli --features linux); this build has the mock rig only".into(),
        })
    }

    /// The keys a recording's provenance gets from the rig.
    pub fn describe(&self) -> Vec<(&'static str, String)> {
        let mut keys = vec![("rig_kind", self.kind.name().to_string())];
        if self.kind != RigKind::I2c {
            keys.push(("seed", self.mock.seed.to_string()));
            let faults: Vec<String> = self
                .mock
                .faults
                .iter()
                .map(|f| f.to_string())
                .chain(self.bus_faults.iter().map(|f| f.to_string()))
                .collect();
            if !faults.is_empty() {
                keys.push(("injected_faults", faults.join(",")));
            }
        }
        if let Some(path) = &self.config_path {
            keys.push(("rig_config", path.display().to_string()));
        }
        keys
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rig_choice_has_a_sound_table() {
        rispa_core::choice::check_table::<RigKind>().unwrap();
    }

    fn refusal(spec: &RigSpec) -> String {
        match spec.open(0.05) {
            Ok(_) => panic!("{spec:?} opened"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn impossible_combinations_are_refused_before_opening() {
        let mut spec = RigSpec::mock(MockConfig::paper(5, 0));
        spec.start.allow_unprepared_eeprom = true;
        assert!(refusal(&spec).contains("`allow_unprepared_dac` is for"));
        let mut spec = RigSpec::mock(MockConfig::paper(5, 0));
        spec.config_path = Some("no-such-twin.toml".into());
        assert!(refusal(&spec).contains("no-such-twin.toml"));
        let mut spec = RigSpec::mock(MockConfig::paper(5, 0));
        spec.kind = RigKind::I2c;
        spec.config_path = Some("rig.toml".into());
        let err = refusal(&spec);
        assert!(err.contains("`speed` = max"), "{err}");
        spec.pacing = Pacing::RealTime;
        spec.config_path = None;
        assert!(refusal(&spec).contains("needs `rig_config`"));
        spec.kind = RigKind::I2cSim;
        assert!(refusal(&spec).contains("i2c-sim needs `rig_config`"));
        let rig = RigSpec::mock(MockConfig::paper(3, 1)).open(0.05).unwrap();
        assert_eq!(rig.n_channels(), 3);
    }
}
