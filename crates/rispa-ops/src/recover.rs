//! `recover`: every complete chunk of a cut recording into a new, finished file.

use std::path::PathBuf;

use rispa_mcap::recover::{recover, RecoveryReport};

use crate::context::{Context, Step};
use crate::error::Result;

/// `recover` as a front end asks for it: the cut file and the new one.
#[derive(Debug, Clone, PartialEq)]
pub struct Recover {
    /// The cut recording (a `.partial` left by a killed run, or a file without its end).
    pub broken: PathBuf,
    /// The file to write.
    pub output: PathBuf,
}

impl Step for Recover {
    type Report = RecoveryReport;

    fn run(&self, _context: &mut Context<'_>) -> Result<RecoveryReport> {
        crate::inputs::refuse_special_input(&self.broken, "the recording to recover")?;
        Ok(recover(&self.broken, &self.output)?)
    }
}
