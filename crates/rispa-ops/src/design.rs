//! `design`: how many SPAs fit, and the ring's LQR, for a parameter file.

use rispa_core::design::{DesignReport, DesignRequest};
use rispa_core::generate::RingSpec;

use crate::context::{Context, Step};
use crate::error::Result;
use crate::inputs::ParamsInput;

/// `design` as a front end asks for it.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The symmetric occlusion to check the fit at.
    pub occlusion: f64,
    /// Effective tip width (m); None uses the ring's own.
    pub tip_width_m: Option<f64>,
    /// The SPA count, if the caller gives one; else the parameters' or the default.
    pub spas: Option<usize>,
    /// Where the parameters come from.
    pub params: ParamsInput,
    /// Seed of the fabrication spread.
    pub seed: u64,
}

impl Step for Design {
    type Report = DesignReport;

    fn run(&self, _context: &mut Context<'_>) -> Result<DesignReport> {
        let (params, _) = self.params.resolve()?;
        Ok(DesignRequest {
            occlusion: self.occlusion,
            tip_width_m: self.tip_width_m,
            ring: RingSpec {
                spas: self.spas,
                params,
                seed: self.seed,
            },
        }
        .run()?)
    }
}
