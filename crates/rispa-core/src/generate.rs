//! `generate` as a typed request: a ring, a scenario and simulation options in,
//! the model, its LQR and the closed-loop run out.
//!
//! The front ends (the CLI's `rispa generate`, Python's `rispa.generate_*`)
//! turn their arguments into a [`GenerateRequest`]; [`GenerateRequest::prepare`]
//! validates it once and designs the controller, and the resulting
//! [`Generation`] either collects the run ([`Generation::simulate`]) or
//! streams it ([`Generation::simulator`]). Files are written by `rispa-mcap`.

use serde::{Deserialize, Serialize};

use crate::control::LqrDesign;
use crate::defaults;
use crate::error::{Error, Result};
use crate::model::RingModel;
use crate::params::{ParamOverrides, RingParams};
use crate::scenario::Scenario;
use crate::simulate::{simulate, Simulation, SimulationOptions, Simulator};
use crate::static_map::StaticMap;

/// Where a ring's parameters come from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "value", rename_all = "snake_case")]
pub enum ParamsSource {
    /// The documented defaults ([`RingParams::paper`]).
    #[default]
    Defaults,
    /// Overrides of the defaults (the `--params` TOML file's shape).
    Overrides(ParamOverrides),
    /// A complete parameter set (as a `Ring` or a saved file holds it).
    Full(RingParams),
}

/// A ring to build: how many SPAs, from which parameters, with which seed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RingSpec {
    /// The SPA count the caller asked for; None lets the parameters or the
    /// scenario decide, else [`defaults::SPAS`].
    pub spas: Option<usize>,
    /// The parameters.
    pub params: ParamsSource,
    /// Seed of the fabrication spread.
    pub seed: u64,
}

/// Checks an SPA count against [`defaults::MAX_SPAS`].
///
/// # Errors
/// [`Error::InvalidParameter`] for 0 or more than the maximum.
pub fn check_spas(spas: usize) -> Result<()> {
    if spas == 0 || spas > defaults::MAX_SPAS {
        return Err(Error::invalid(
            "spas",
            spas as f64,
            format!("a ring of 1 to {} SPAs", defaults::MAX_SPAS),
        ));
    }
    Ok(())
}

impl RingSpec {
    /// A ring of `spas` SPAs with the default parameters.
    pub fn with_spas(spas: usize) -> Self {
        RingSpec {
            spas: Some(spas),
            ..RingSpec::default()
        }
    }

    /// The SPA count: the caller's, else the one complete parameters fix,
    /// else `implied` (what another argument implies, e.g. one occlusion per
    /// SPA), else [`defaults::SPAS`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a count out of range or one that
    /// disagrees with the complete parameters.
    pub fn spa_count(&self, implied: Option<usize>) -> Result<usize> {
        let fixed = match &self.params {
            ParamsSource::Full(params) => Some(params.n_spas()),
            _ => None,
        };
        let n = match (self.spas, fixed) {
            (Some(asked), Some(fixed)) if asked != fixed => {
                return Err(Error::invalid(
                    "spas",
                    asked as f64,
                    format!("{fixed}, the SPA count of the parameters given"),
                ))
            }
            (Some(asked), _) => asked,
            (None, Some(fixed)) => fixed,
            (None, None) => implied.unwrap_or(defaults::SPAS),
        };
        check_spas(n)?;
        Ok(n)
    }

    /// Builds and validates the parameters (see [`RingSpec::spa_count`]).
    ///
    /// # Errors
    /// The count's errors and the first invalid parameter, by name.
    pub fn build(&self, implied: Option<usize>) -> Result<RingParams> {
        let n = self.spa_count(implied)?;
        match &self.params {
            ParamsSource::Defaults => ParamOverrides::default().build(n, self.seed),
            ParamsSource::Overrides(overrides) => overrides.build(n, self.seed),
            ParamsSource::Full(params) => {
                params.validate()?;
                Ok(params.clone())
            }
        }
    }
}

/// Everything `generate` needs: what the ring does, on which ring, how to simulate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerateRequest {
    /// What the SPAs should do.
    pub scenario: Scenario,
    /// The ring.
    pub ring: RingSpec,
    /// The simulation's rate, duration, start and integrator.
    pub simulation: SimulationOptions,
    /// A calibrated static map per SPA, in place of the linear one (the
    /// feed-forward and the simulated plant follow it).
    #[serde(skip)]
    pub static_map: Option<StaticMap>,
}

impl GenerateRequest {
    /// A request for `scenario` on the default ring, simulated with the defaults.
    pub fn new(scenario: Scenario) -> Self {
        GenerateRequest {
            scenario,
            ring: RingSpec::default(),
            simulation: SimulationOptions::default(),
            static_map: None,
        }
    }

    /// The SPA count the scenario implies (one occlusion per SPA), if any.
    fn implied_spas(&self) -> Option<usize> {
        match &self.scenario {
            Scenario::Asymmetric { occlusions } => Some(occlusions.len()),
            Scenario::Custom { occlusions, .. } => occlusions.first().map(Vec::len),
            _ => None,
        }
    }

    /// Validates the request, builds the model and designs its LQR.
    ///
    /// # Errors
    /// The first invalid value (by name), a scenario that does not fit the
    /// ring, a calibrated map for another SPA count, the Riccati solver's
    /// errors; and, from [`Generation::simulator`], the simulation's checks.
    pub fn prepare(&self) -> Result<Generation> {
        if let (Some(asked), Some(implied)) = (self.ring.spas, self.implied_spas()) {
            if asked != implied {
                return Err(Error::invalid(
                    "spas",
                    asked as f64,
                    format!(
                        "{implied}: the scenario gives {implied} occlusions per row, one per SPA"
                    ),
                ));
            }
        }
        let params = self.ring.build(self.implied_spas())?;
        let n = params.n_spas();
        self.scenario.validate(n)?;
        let mut model = RingModel::new(params)?;
        if let Some(map) = &self.static_map {
            model = model.with_static_map(map.clone())?;
        }
        let design = LqrDesign::new(&model)?;
        Ok(Generation {
            request: self.clone(),
            model,
            design,
        })
    }
}

/// A prepared `generate`: the model and its LQR, ready to simulate.
#[derive(Debug, Clone)]
pub struct Generation {
    /// The request it came from.
    pub request: GenerateRequest,
    /// The ring's model (with the calibrated map, if one was given).
    pub model: RingModel,
    /// Its LQR.
    pub design: LqrDesign,
}

impl Generation {
    /// A simulator that yields the run sample by sample (for streaming to a file).
    ///
    /// # Errors
    /// The simulation's checks (see [`Simulator::new`]).
    pub fn simulator(&self) -> Result<Simulator<'_>> {
        Simulator::new(
            &self.model,
            &self.design,
            &self.request.scenario,
            &self.request.simulation,
        )
    }

    /// The whole run, collected.
    ///
    /// # Errors
    /// As [`Generation::simulator`], and divergence.
    pub fn simulate(&self) -> Result<Simulation> {
        simulate(
            &self.model,
            &self.design,
            &self.request.scenario,
            &self.request.simulation,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spa_count_comes_from_the_caller_the_parameters_or_the_scenario() {
        let full = RingParams::paper(3).unwrap();
        let spec = RingSpec {
            spas: None,
            params: ParamsSource::Full(full.clone()),
            seed: 0,
        };
        assert_eq!(spec.spa_count(Some(7)).unwrap(), 3);
        let clash = RingSpec {
            spas: Some(4),
            ..spec
        };
        let err = clash.spa_count(None).unwrap_err().to_string();
        assert!(
            err.contains("spas = 4") && err.contains("3, the SPA count"),
            "{err}"
        );
        assert_eq!(RingSpec::default().spa_count(Some(7)).unwrap(), 7);
        assert_eq!(RingSpec::default().spa_count(None).unwrap(), defaults::SPAS);
        assert!(RingSpec::with_spas(0).spa_count(None).is_err());
        assert!(RingSpec::with_spas(defaults::MAX_SPAS + 1)
            .spa_count(None)
            .is_err());
    }

    #[test]
    fn an_asymmetric_request_sizes_the_ring_from_its_occlusions() {
        let request = GenerateRequest::new(Scenario::Asymmetric {
            occlusions: vec![0.5, 0.6, 0.7],
        });
        let generation = request.prepare().unwrap();
        assert_eq!(generation.model.n_spas(), 3);
        let run = generation.simulate().unwrap();
        let last = run.trajectory.samples.last().unwrap();
        for (got, want) in last.occlusion.iter().zip([0.5, 0.6, 0.7]) {
            assert!((got - want).abs() < 5e-3, "{got} vs {want}");
        }
    }
}
