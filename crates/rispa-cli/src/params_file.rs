//! Reading the `--params` TOML file.

use std::path::Path;

use anyhow::{Context, Result};
use rispa_core::params::{ParamOverrides, RingParams};

/// The parameters for `n_spas` SPAs: defaults, overridden by `path` if given.
/// Returns the file's text too, so it can be attached to the output.
pub fn load(path: Option<&Path>, n_spas: usize, seed: u64) -> Result<(RingParams, Option<String>)> {
    let (overrides, text) = match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read parameter file {}", path.display()))?;
            let overrides = ParamOverrides::from_toml_str(&text)
                .map_err(|e| anyhow::anyhow!("parameter file {}: {e}", path.display()))?;
            (overrides, Some(text))
        }
        None => (ParamOverrides::default(), None),
    };
    let params = overrides.build(n_spas, seed).map_err(|e| match path {
        Some(path) => anyhow::anyhow!("parameter file {}: {e}", path.display()),
        None => anyhow::anyhow!("{e}"),
    })?;
    Ok((params, text))
}
