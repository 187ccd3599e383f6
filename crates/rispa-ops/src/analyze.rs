//! `analyze`: the paper's tables of a rig recording (or a trajectory).

use std::path::PathBuf;

use rispa_analysis::analysis::{analyze_file, Analysis, AnalysisOptions};

use crate::context::{Context, Step};
use crate::error::Result;

/// `analyze` as a front end asks for it: one file and the options.
#[derive(Debug, Clone, PartialEq)]
pub struct Analyze {
    /// The recording (or trajectory).
    pub path: PathBuf,
    /// The final window, the settling band.
    pub options: AnalysisOptions,
}

impl Step for Analyze {
    type Report = Analysis;

    fn run(&self, _context: &mut Context<'_>) -> Result<Analysis> {
        Ok(analyze_file(&self.path, &self.options)?)
    }
}
