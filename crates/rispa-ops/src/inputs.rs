//! The input files a request names, read once: parameter files, targets
//! tables, calibrations. Each comes back with the attachment that records it
//! in the output's file.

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
    let text = std::fs::read_to_string(path)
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
    let text = std::fs::read_to_string(path)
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
