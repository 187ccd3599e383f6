//! The input parsers the fuzzers drive, and the property every one must hold:
//! whatever the bytes, it returns (no panic, no abort, no hang), and an error's
//! text — its own and each cause's — is one line, as the CLI prints it.
//!
//! Each function takes the raw bytes of one input file and runs what rispa does
//! with such a file, as far as it goes without hardware or a solver. The same
//! functions are the cargo-fuzz targets (`fuzz/fuzz_targets/*.rs`) and the
//! arbitrary-bytes property test of `cargo test` (`tests/it/arbitrary_inputs.rs`
//! includes this file), so the two check the same thing.

use std::error::Error as StdError;

use rispa_analysis::analysis::{analyze, AnalysisOptions};
use rispa_analysis::calibration::Calibration;
use rispa_core::params::ParamOverrides;
use rispa_core::scenario::Scenario;
use rispa_hw::RigConfig;
use rispa_lab::replay::ReplayPlan;
use rispa_ops::info::summarize;

/// Ring sizes the parameter and targets files are built for.
const RING_SIZES: [usize; 3] = [1, 2, 5];

/// Panics unless `error`'s text and that of every cause is one non-empty line.
pub fn assert_one_line(what: &str, error: &(dyn StdError + 'static)) {
    let mut cause = Some(error);
    while let Some(error) = cause {
        let text = error.to_string();
        assert!(
            !text.contains('\n') && !text.contains('\r'),
            "{what}: the error text spans lines: {text:?}"
        );
        assert!(!text.trim().is_empty(), "{what}: an empty error text");
        cause = error.source();
    }
}

/// Returns the value, or checks the error's text and returns None.
fn checked<T, E: StdError + 'static>(what: &str, result: Result<T, E>) -> Option<T> {
    match result {
        Ok(value) => Some(value),
        Err(error) => {
            assert_one_line(what, &error);
            None
        }
    }
}

/// A trajectory or rig recording (MCAP): read it, then what `rispa info`,
/// `rispa analyze` and `rispa replay` make of it.
pub fn mcap(bytes: &[u8]) {
    let Some(recording) = checked("read_bytes", rispa_mcap::read_bytes("fuzz.mcap", bytes)) else {
        return;
    };
    let _ = summarize(&recording);
    checked("analyze", analyze(&recording, &AnalysisOptions::default()));
    if let Some(plan) = checked(
        "ReplayPlan::from_recording",
        ReplayPlan::from_recording(&recording),
    ) {
        assert!(plan.pressure_pa.len() >= 2, "a plan of fewer than 2 ticks");
        assert!(
            plan.rate_hz.is_finite() && plan.rate_hz > 0.0,
            "a plan at {} Hz",
            plan.rate_hz
        );
    }
}

/// A calibration JSON (`--calibration`): load it, then use its maps and sensor laws.
pub fn calibration_json(bytes: &[u8]) {
    let Some(calibration) = checked(
        "Calibration::from_json_bytes",
        Calibration::from_json_bytes(bytes, "fuzz.json"),
    ) else {
        return;
    };
    let map = calibration
        .static_map()
        .expect("a calibration that validated has a static map");
    for channel in 0..calibration.rig.n_channels {
        for counts in [0.0, 1.0, 2500.0, 65535.0, -1.0, f64::NAN] {
            let _ = calibration.occlusion(channel, counts);
        }
        if let Some(piecewise) = map.calibrated(channel) {
            for occlusion in [-0.5, 0.0, 0.35, 1.0, 2.0] {
                let _ = piecewise.pressure_pa(occlusion);
                let _ = piecewise.slope_pa(occlusion);
            }
            for pressure_pa in [-1e9, -80e3, 0.0, 140e3, 1e9] {
                let _ = piecewise.occlusion(pressure_pa);
            }
            let _ = piecewise.max_slope_pa();
        }
    }
}

/// A parameter TOML (`--params`): parse it and build rings of a few sizes.
pub fn params_toml(bytes: &[u8]) {
    // The file loaders refuse text that is not UTF-8 before it reaches the parser.
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let Some(overrides) = checked(
        "ParamOverrides::from_toml_str",
        ParamOverrides::from_toml_str(text),
    ) else {
        return;
    };
    for (seed, n_spas) in RING_SIZES.into_iter().enumerate() {
        checked(
            "ParamOverrides::build",
            overrides.build(n_spas, seed as u64),
        );
    }
}

/// A rig configuration TOML (`--rig-config`): parse and validate it.
pub fn rig_toml(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    if let Some(config) = checked("RigConfig::from_toml_str", RigConfig::from_toml_str(text)) {
        config
            .validate()
            .expect("a configuration that parsed is valid");
    }
}

/// A targets CSV (`generate custom --targets`): parse it, validate it for
/// a few ring sizes, and sample the reference of the ones that pass.
pub fn targets_csv(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let Some(scenario) = checked(
        "Scenario::parse_targets_csv",
        Scenario::parse_targets_csv(text),
    ) else {
        return;
    };
    let Scenario::Custom { occlusions, .. } = &scenario else {
        panic!("a targets table parsed as a {} scenario", scenario.name());
    };
    let columns = occlusions.first().map_or(0, Vec::len);
    for n_spas in RING_SIZES.into_iter().chain([columns]) {
        if checked("Scenario::validate", scenario.validate(n_spas)).is_none() {
            continue;
        }
        let duration_secs = scenario.default_duration_secs();
        for t_secs in [
            -1.0,
            0.0,
            0.5 * duration_secs,
            duration_secs,
            duration_secs + 1.0,
        ] {
            let point = scenario.reference(t_secs, n_spas);
            assert_eq!(
                point.occlusion.len(),
                n_spas,
                "a reference of the wrong size"
            );
        }
        let _ = scenario.initial_occlusion(n_spas);
        let _ = scenario.setpoints(n_spas);
    }
}
