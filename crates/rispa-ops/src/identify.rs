//! `identify`: recordings of a rig in, its model's parameters (and a parameter file) out.

use std::path::PathBuf;

use rispa_analysis::identify::{identify, IdentifyOptions, IdentifyReport};

use crate::context::{Context, Step};
use crate::error::{Error, Result};
use crate::inputs::{refuse_outputs_over_inputs, InputFile, OutputFile};

/// `identify` as a front end asks for it: recordings in, a report (and a parameter file) out.
#[derive(Debug, Clone, PartialEq)]
pub struct Identify {
    /// The recordings (MCAP).
    pub recordings: Vec<PathBuf>,
    /// The parameter file to write, if any.
    pub output: Option<PathBuf>,
    /// What drives the model, the plateaus, the knee.
    pub options: IdentifyOptions,
}

impl Step for Identify {
    type Report = IdentifyReport;

    /// Reads the recordings, identifies, writes the parameter file; an
    /// output that is one of the recordings is refused first.
    fn run(&self, _context: &mut Context<'_>) -> Result<IdentifyReport> {
        refuse_repeated_recordings(&self.recordings)?;
        if let Some(output) = &self.output {
            let inputs: Vec<InputFile<'_>> = self
                .recordings
                .iter()
                .map(|path| InputFile {
                    what: "one of the recordings",
                    path,
                })
                .collect();
            refuse_outputs_over_inputs(output, &[OutputFile::output(output)], &inputs)?;
        }
        let recordings = self
            .recordings
            .iter()
            .map(rispa_mcap::read)
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let mut report = identify(&recordings, &self.options)?;
        if let Some(output) = &self.output {
            report.save(output)?;
        }
        Ok(report)
    }
}

/// Refuses a recording given twice (by identity: the same path, a link, or
/// the same file under another name): its data would count twice and every
/// standard error would shrink by about √2.
fn refuse_repeated_recordings(recordings: &[PathBuf]) -> Result<()> {
    for (k, later) in recordings.iter().enumerate() {
        if let Some(earlier) = recordings[..k]
            .iter()
            .find(|earlier| rispa_mcap::output::same_file(earlier, later))
        {
            return Err(Error::Options(format!(
                "the recordings give one file twice ({} and {}): give each recording once, or its data counts twice and every standard error shrinks by √2",
                earlier.display(),
                later.display()
            )));
        }
    }
    Ok(())
}
