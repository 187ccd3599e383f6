//! Results keep their meaning: a dropped-out SPA stays in the analysis, a
//! recording given twice is refused, windows, sample times and weights are
//! bounded by the run, a repeated override is refused with its line.

use rispa_analysis::analysis::{analyze, AnalysisOptions};
use rispa_core::controller::{ControllerKind, ControllerSpec, TERMINAL_WEIGHT_MAX};
use rispa_core::params::ParamOverrides;
use rispa_hw::mock::ScheduledFault;
use rispa_hw::pacing::StopRequest;
use rispa_hw::{MockConfig, MockRig, SafeRig, TwinConfig, ValveLimits};
use rispa_lab::replay::{replay, ControlMode, ReplayPlan};
use rispa_lab::staircase::CalibrationOptions;
use rispa_mcap::Invocation;
use rispa_ops::{Context, Identify, Step};

use crate::lab::replay::{calibration, fast, trajectory, SEED};

/// A two-repeat open-loop replay on the seed-7 mock whose SPA 3 sensor
/// drops out from the start.
fn dropped_out_recording(dir: &std::path::Path) -> rispa_mcap::Recording {
    let traj = trajectory(dir, 0.7, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let mut config = MockConfig::paper(5, SEED);
    config.faults = vec!["sensor-dropout:3@0".parse::<ScheduledFault>().unwrap()];
    let mut rig = SafeRig::new(MockRig::new(config).unwrap(), ValveLimits::paper());
    let out = dir.join("dropout.mcap");
    replay(
        &mut rig,
        &plan,
        Some(calibration()),
        &out,
        &fast(2, ControlMode::OpenLoop),
        &StopRequest::new(),
        None,
    )
    .unwrap();
    rispa_mcap::read(&out).unwrap()
}

#[test]
fn a_dropped_out_spa_is_listed_and_the_summary_says_over_how_many() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dropped_out_recording(dir.path());
    let analysis = analyze(&recording, &AnalysisOptions::default()).unwrap();
    assert_eq!(analysis.n_spas, 5);
    assert_eq!(analysis.dropped_out_spas, vec![3]);
    assert_eq!(analysis.summary_spas, 4);
    let spas: Vec<usize> = analysis.rows.iter().map(|r| r.spa).collect();
    assert_eq!(spas, vec![0, 1, 2, 4]);
    let json = serde_json::to_value(&analysis).unwrap();
    assert_eq!(json["dropped_out_spas"], serde_json::json!([3]));
    assert_eq!(json["summary_spas"], 4);
}

#[test]
fn the_final_window_is_bounded_by_a_tick_and_the_repeat() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dropped_out_recording(dir.path());
    for window_secs in [1e308, 1e9, 10.0, 1e-308, 1e-4] {
        let options = AnalysisOptions {
            final_window_secs: window_secs,
            ..AnalysisOptions::default()
        };
        let message = analyze(&recording, &options).unwrap_err().to_string();
        assert!(
            message.starts_with("`final_window_secs` = ")
                && message.contains("shorter than a repeat's trajectory (")
                && !message.contains("00000000"),
            "{window_secs}: {message}"
        );
    }
    let inside = AnalysisOptions {
        final_window_secs: 2.0,
        ..AnalysisOptions::default()
    };
    assert!(analyze(&recording, &inside).is_ok());
}

#[test]
fn identify_refuses_a_recording_given_twice_by_any_name() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dropped_out_recording(dir.path());
    let path = recording.path.clone();
    let link = dir.path().join("link.mcap");
    std::os::unix::fs::symlink(&path, &link).unwrap();
    let hard = dir.path().join("hard.mcap");
    std::fs::hard_link(&path, &hard).unwrap();
    let dotted = dir.path().join(".").join("dropout.mcap");
    for twice in [path.clone(), link, hard, dotted] {
        let request = Identify {
            recordings: vec![path.clone(), twice.clone()],
            output: None,
            options: Default::default(),
        };
        let message = request
            .run(&mut Context::new(Invocation::cli()))
            .unwrap_err()
            .to_string();
        assert!(
            message.starts_with("the recordings give one file twice"),
            "{}: {message}",
            twice.display()
        );
        assert_eq!(message.lines().count(), 1);
    }
}

#[test]
fn the_sample_time_lies_in_the_second_half_of_the_step() {
    for (sample_at_secs, accepted) in [
        (1e-308, false),
        (0.001, false),
        (2.49, false),
        (2.5, true),
        (4.9, true),
        (5.0, false),
    ] {
        let options = CalibrationOptions {
            sample_at_secs,
            ..CalibrationOptions::default()
        };
        let result = options.levels_pa();
        assert_eq!(result.is_ok(), accepted, "{sample_at_secs}: {result:?}");
        if let Err(error) = result {
            assert!(!error.to_string().contains("00000000"), "{error}");
        }
    }
}

#[test]
fn the_terminal_weight_is_bounded_and_the_bound_is_said() {
    let spec = |weight: f64| {
        ControllerSpec::from_kind_options(Some(ControllerKind::FiniteHorizon), None, Some(weight))
            .and_then(|s| s.unwrap().validate())
    };
    assert!(spec(TERMINAL_WEIGHT_MAX).is_ok());
    assert!(spec(0.0).is_ok());
    for weight in [
        1e300,
        TERMINAL_WEIGHT_MAX * 1.5,
        -1.0,
        f64::NAN,
        f64::INFINITY,
    ] {
        let message = spec(weight).unwrap_err().to_string();
        assert!(
            message.starts_with("`terminal_weight` = ") && message.contains("from 0 to 1e6"),
            "{weight}: {message}"
        );
        assert!(!message.contains("00000000"), "{message}");
    }
}

#[test]
fn a_repeated_spa_override_is_refused_with_its_index_and_line() {
    let text = "[spa]\nmass_kg = 0.01\n\n[[spa_override]]\nindex = 2\narea_m2 = 1e-4\n\n[[spa_override]]\nindex = 1\n\n[[spa_override]]  # again\nindex = 2\nmass_kg = 0.02\n";
    let message = ParamOverrides::from_toml_str(text).unwrap_err().to_string();
    assert_eq!(
        message,
        "line 11: [[spa_override]] index = 2 is given twice (also at line 4): give each SPA at most one override"
    );
    // Built from a dict (Python), without a text: the entries are named.
    let mut overrides = ParamOverrides::from_toml_str("[[spa_override]]\nindex = 0\n").unwrap();
    overrides
        .spa_override
        .push(overrides.spa_override[0].clone());
    let message = overrides.build(5, 0).unwrap_err().to_string();
    assert!(
        message.contains("index = 0 is given twice (also at entry 0)"),
        "{message}"
    );
}

#[test]
fn a_repeated_twin_override_is_refused_with_its_index_and_line() {
    let text = "[[spa_override]]\nindex = 1\nstiffness_scale = 1.1\n[[spa_override]]\nindex = 1\nstiffness_scale = 0.9\n";
    let message = TwinConfig::from_toml_str(text).unwrap_err().to_string();
    assert!(
        message.contains("line 4: [[spa_override]] index = 1 is given twice (also at line 1)"),
        "{message}"
    );
    let sensors = "[[sensor_override]]\nindex = 0\nexponent = 1.5\n[[sensor_override]]\nindex = 0\nexponent = 2.0\n";
    let message = TwinConfig::from_toml_str(sensors).unwrap_err().to_string();
    assert!(
        message.contains("[[sensor_override]] index = 0 is given twice"),
        "{message}"
    );
}
