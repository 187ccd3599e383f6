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
use crate::controller::ControllerSpec;
use crate::defaults;
use crate::error::{Error, Result};
use crate::model::RingModel;
use crate::params::{ParamOverrides, RingParams};
use crate::scenario::Scenario;
use crate::simulate::{Simulation, SimulationOptions, Simulator};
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
            "`spas`",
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
                    "`spas`",
                    asked as f64,
                    format!(
                        "give {fixed}, the SPA count of the parameters given (or leave it out)"
                    ),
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
    /// Accept targets at which neighbouring tips overlap (see [`check_overlap`]).
    #[serde(default)]
    pub allow_overlap: bool,
    /// The controller that drives the trajectory (see [`crate::controller`]).
    #[serde(default)]
    pub controller: ControllerSpec,
}

/// Refuses a scenario whose targets make neighbouring tips overlap
/// ([`crate::geometry::first_overlap`]: both deeper than the chord
/// criterion's largest safe occlusion), at any set-point and, for a table,
/// anywhere between its rows.
///
/// # Errors
/// [`Error::InvalidScenario`], one line naming the SPAs, their occlusions,
/// the largest safe occlusion and `--allow-overlap`.
pub fn check_overlap(params: &RingParams, scenario: &Scenario) -> Result<()> {
    let n = params.n_spas();
    let (r0, width) = (params.geometry.lumen_radius_m, params.tip_width_m);
    let limit = crate::geometry::largest_safe_occlusion(r0, n, width);
    let mut candidates = scenario.setpoints(n);
    if let Scenario::Custom { occlusions, .. } = scenario {
        // Between rows each pair's shallower tip is deepest where the two cross.
        for rows in occlusions.windows(2) {
            for i in 0..n {
                let j = (i + 1) % n;
                let (di, dj) = (rows[1][i] - rows[0][i], rows[1][j] - rows[0][j]);
                if (di - dj).abs() > 1e-15 {
                    let s = (rows[0][j] - rows[0][i]) / (di - dj);
                    if s > 0.0 && s < 1.0 {
                        candidates.push(
                            (0..n)
                                .map(|k| rows[0][k] + s * (rows[1][k] - rows[0][k]))
                                .collect(),
                        );
                    }
                }
            }
        }
    }
    for occlusions in &candidates {
        if let Some((i, j)) = crate::geometry::first_overlap(r0, width, occlusions) {
            return Err(Error::InvalidScenario(format!(
                "the tips of neighbouring SPAs {i} and {j} overlap at {:.1} % and {:.1} % occlusion: {n} SPAs with {:.1} mm tips fit side by side up to {:.1} % (the chord criterion of rispa design), and at most one of two neighbours may go deeper; give at most {limit:.3} for neighbours, or `allow_overlap`",
                100.0 * occlusions[i],
                100.0 * occlusions[j],
                crate::units::m_to_mm(width),
                100.0 * limit
            )));
        }
    }
    Ok(())
}

impl GenerateRequest {
    /// A request for `scenario` on the default ring, simulated with the defaults.
    pub fn new(scenario: Scenario) -> Self {
        GenerateRequest {
            scenario,
            ring: RingSpec::default(),
            simulation: SimulationOptions::default(),
            static_map: None,
            allow_overlap: false,
            controller: ControllerSpec::Lqr,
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
                    "`spas`",
                    asked as f64,
                    format!(
                        "give {implied} (or leave it out): the scenario gives {implied} occlusions, one per SPA"
                    ),
                ));
            }
        }
        let params = self.ring.build(self.implied_spas())?;
        let n = params.n_spas();
        self.scenario.validate(n)?;
        if !self.allow_overlap {
            check_overlap(&params, &self.scenario)?;
        }
        let mut model = RingModel::new(params)?;
        if let Some(map) = &self.static_map {
            model = model.with_static_map(map.clone())?;
        }
        self.controller.validate()?;
        self.controller.check_model(&model)?;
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
        Simulator::with_controller(
            &self.model,
            &self.design,
            &self.request.controller,
            &self.request.scenario,
            &self.request.simulation,
        )
    }

    /// The whole run, collected.
    ///
    /// # Errors
    /// As [`Generation::simulator`], and divergence.
    pub fn simulate(&self) -> Result<Simulation> {
        crate::simulate::collect(self.simulator()?)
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
            err.contains("`spas` = 4") && err.contains("3, the SPA count"),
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
    fn overlapping_tips_are_refused_unless_allowed() {
        let symmetric = |occlusion: f64, spas: usize| GenerateRequest {
            ring: RingSpec::with_spas(spas),
            ..GenerateRequest::new(Scenario::Symmetric { occlusion })
        };
        let err = symmetric(1.0, 5).prepare().unwrap_err().to_string();
        assert!(
            err.contains("SPAs 0 and 1")
                && err.contains("80.3 %")
                && err.contains("`allow_overlap`"),
            "{err}"
        );
        assert_eq!(err.lines().count(), 1);
        let err = symmetric(0.8, 20).prepare().unwrap_err().to_string();
        assert!(err.contains("at most 0.258"), "{err}");
        symmetric(0.8, 5).prepare().unwrap();
        let allowed = GenerateRequest {
            allow_overlap: true,
            ..symmetric(0.8, 20)
        };
        allowed.prepare().unwrap();
        // The paper's full closure: one SPA at the centre, four at 80 %.
        GenerateRequest::new(Scenario::Asymmetric {
            occlusions: vec![1.0, 0.8, 0.8, 0.8, 0.8],
        })
        .prepare()
        .unwrap();
        // A table whose rows are safe but whose neighbours cross deep in between.
        let table = GenerateRequest::new(Scenario::Custom {
            times_secs: vec![0.0, 5.0],
            occlusions: vec![vec![1.0, 0.6, 0.5, 0.5, 0.5], vec![0.6, 1.0, 0.5, 0.5, 0.5]],
        });
        table.prepare().unwrap();
        let table = GenerateRequest::new(Scenario::Custom {
            times_secs: vec![0.0, 5.0],
            occlusions: vec![vec![1.0, 0.8, 0.5, 0.5, 0.5], vec![0.8, 1.0, 0.5, 0.5, 0.5]],
        });
        let err = table.prepare().unwrap_err().to_string();
        assert!(err.contains("90.0 % and 90.0 %"), "{err}");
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
