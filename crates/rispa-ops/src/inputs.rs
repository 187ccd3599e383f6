//! The input files a request names, read once: parameter files, targets
//! tables, calibrations. Each comes back with the attachment that records it
//! in the output's file.
//!
//! Every input is read through [`rispa_mcap::input`] (regular files only,
//! opened without blocking), and [`refuse_outputs_over_inputs`] is the one
//! check that no output of a step, nor a file it derives (its temporary, a
//! calibration's staircase), is one of the step's inputs.

use std::path::{Path, PathBuf};

use rispa_analysis::calibration::Calibration;
use rispa_core::generate::ParamsSource;
use rispa_core::params::{ParamOverrides, RingParams};
use rispa_core::scenario::Scenario;
use rispa_mcap::error::{Error, Result};
use rispa_mcap::provenance::Attachment;

/// Where a ring's parameters come from, as a front end names them.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum ParamsInput {
    /// The documented defaults.
    #[default]
    Defaults,
    /// A parameter file (`--params`, TOML).
    File(PathBuf),
    /// Overrides of the defaults already in hand (a Python dict), with the
    /// attachment that records them.
    Overrides(ParamOverrides, Attachment),
    /// A complete parameter set (a Python `Ring`), with the attachment that
    /// recorded it, if any.
    Full(RingParams, Option<Attachment>),
}

impl ParamsInput {
    /// The parameters for the core, and the attachment that records them.
    ///
    /// # Errors
    /// A parameter file's errors ([`load_params`]).
    pub fn resolve(&self) -> Result<(ParamsSource, Option<Attachment>)> {
        Ok(match self {
            ParamsInput::Defaults => (ParamsSource::Defaults, None),
            ParamsInput::File(path) => {
                let (overrides, file) = load_params(path)?;
                (ParamsSource::Overrides(overrides), Some(file))
            }
            ParamsInput::Overrides(overrides, file) => (
                ParamsSource::Overrides(overrides.clone()),
                Some(file.clone()),
            ),
            ParamsInput::Full(params, file) => (ParamsSource::Full(params.clone()), file.clone()),
        })
    }
}

/// Reads a parameter file (`--params`, TOML): the overrides, and the file to attach.
///
/// # Errors
/// [`Error::Io`] if it cannot be read, [`Error::InputFile`] naming the
/// file and line if it does not parse.
pub fn load_params(path: &Path) -> Result<(ParamOverrides, Attachment)> {
    let text = rispa_mcap::input::read_to_string(path)
        .map_err(|e| Error::io_doing(path, "cannot read parameter file", e))?;
    let bad = |source| Error::InputFile {
        what: "parameter file",
        path: path.to_path_buf(),
        source,
    };
    let overrides = ParamOverrides::from_toml_str(&text).map_err(bad)?;
    // Every value is checked now, so that its error names the file; an SPA
    // index is checked against the ring's count when the ring is built.
    let probe_spas = overrides
        .spa_override
        .iter()
        .map(|o| o.index + 1)
        .max()
        .unwrap_or(1);
    overrides.build(probe_spas, 0).map_err(bad)?;
    Ok((
        overrides,
        Attachment::new(
            file_name(path, "params.toml"),
            "application/toml",
            text.into_bytes(),
        ),
    ))
}

/// Reads a targets table (CSV: `time_secs`, then one occlusion per SPA): the
/// custom scenario, and the file to attach.
///
/// # Errors
/// [`Error::Io`] if it cannot be read, [`Error::InputFile`] naming the
/// file, row and column if it does not parse or its rows differ in length.
pub fn load_targets(path: &Path) -> Result<(Scenario, Attachment)> {
    let text = rispa_mcap::input::read_to_string(path)
        .map_err(|e| Error::io_doing(path, "cannot read targets file", e))?;
    let bad = |source| Error::InputFile {
        what: "targets file",
        path: path.to_path_buf(),
        source,
    };
    let scenario = Scenario::parse_targets_csv(&text).map_err(bad)?;
    if let Scenario::Custom { occlusions, .. } = &scenario {
        let n = occlusions.first().map_or(0, Vec::len);
        scenario.validate(n).map_err(bad)?;
    }
    Ok((
        scenario,
        Attachment::new(
            file_name(path, "targets.csv"),
            "text/csv",
            text.into_bytes(),
        ),
    ))
}

/// The file name of `path`, or `fallback`.
fn file_name(path: &Path, fallback: &str) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| fallback.into())
}

/// Reads a calibration file, and the attachment that records it.
///
/// # Errors
/// The calibration's errors ([`Calibration::load`]).
pub fn load_calibration(path: &Path) -> rispa_analysis::Result<(Calibration, Attachment)> {
    let calibration = Calibration::load(path)?;
    let file = Attachment::json("calibration.json", &calibration)?;
    Ok((calibration, file))
}

/// A file a step reads: how messages name it, and its path.
#[derive(Debug, Clone, Copy)]
pub struct InputFile<'a> {
    /// The input in words: "the parameter file", "the trajectory".
    pub what: &'a str,
    /// Its path.
    pub path: &'a Path,
}

/// A file a step writes: how messages name it, and its path.
#[derive(Debug, Clone)]
pub struct OutputFile {
    /// The file in words, relative to the request's `output`: empty for the
    /// output itself, else e.g. "its staircase".
    pub what: String,
    /// Its path.
    pub path: PathBuf,
}

impl OutputFile {
    /// The request's `output` itself.
    pub fn output(path: &Path) -> Self {
        OutputFile {
            what: String::new(),
            path: path.to_path_buf(),
        }
    }

    /// A file the output derives, described as `what` ("its staircase").
    pub fn derived(what: &str, path: &Path) -> Self {
        OutputFile {
            what: what.into(),
            path: path.to_path_buf(),
        }
    }
}

/// Refuses a step whose `output` (given as `output`), or a file it derives
/// (`outputs`, each with the temporary it is written to), is one of its
/// `inputs`: the same path, or the same file through a symbolic or a hard
/// link ([`rispa_mcap::output::same_file`]).
///
/// # Errors
/// [`crate::Error::Options`] naming the output and the input, in one line.
pub fn refuse_outputs_over_inputs(
    output: &Path,
    outputs: &[OutputFile],
    inputs: &[InputFile<'_>],
) -> crate::Result<()> {
    for written in outputs {
        let temporary = rispa_mcap::output::temporary_for(&written.path);
        let mut candidates = vec![(written.what.clone(), written.path.clone())];
        if let Some(temporary) = temporary {
            let what = if written.what.is_empty() {
                "its temporary".to_string()
            } else {
                format!("{}'s temporary", written.what)
            };
            candidates.push((what, temporary));
        }
        for (what, path) in &candidates {
            for input in inputs {
                if rispa_mcap::output::same_file(path, input.path) {
                    let which = if what.is_empty() {
                        String::new()
                    } else {
                        format!(": {what} {}", path.display())
                    };
                    return Err(crate::Error::Options(format!(
                        "`output` = {}{which} is {} {} (the same file, by name or through a link): give the output another name",
                        output.display(),
                        input.what,
                        input.path.display()
                    )));
                }
            }
        }
    }
    Ok(())
}

/// Refuses, before a lower crate opens it, an input at `path` that is not a
/// regular file (a FIFO would block, a device never end); `what` names it
/// ("rig configuration"). Any other problem is left to the reader to report.
///
/// # Errors
/// [`Error::Io`] saying what the file is.
pub fn refuse_special_input(path: &Path, what: &str) -> Result<()> {
    match rispa_mcap::input::check(path) {
        Err(e) if e.kind() == std::io::ErrorKind::InvalidInput => {
            Err(Error::io_doing(path, &format!("cannot read {what}"), e))
        }
        _ => Ok(()),
    }
}
