//! System identification on the twin: the loop of the issue, as a test.
//!
//! A twin whose static gain and time constant differ from the defaults by a
//! third and more; `identify` from its (short) calibration staircase must
//! recover each SPA's static gain and time constant within 10 %, and the
//! identified model's open-loop step errors must be at most a third of the
//! default model's.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use rispa_analysis::analysis::{analyze_file, AnalysisOptions};
use rispa_analysis::identify::{identify, IdentifyOptions};
use rispa_core::generate::{GenerateRequest, ParamsSource, RingSpec};
use rispa_core::params::ParamOverrides;
use rispa_core::scenario::Scenario;
use rispa_hw::{MockConfig, MockRig, RigSpec, TwinConfig};
use rispa_lab::replay::Passes;
use rispa_lab::staircase::CalibrationOptions;
use rispa_mcap::Invocation;
use rispa_ops::generate::{generate_file, GenerateInputs};
use rispa_ops::{Calibrate, Context, Identify, Replay, Step};

const SEED: u64 = 3;

/// Gains 0.9/1.35 = 0.67 of the defaults, time constants 1.45 times.
fn far_twin() -> TwinConfig {
    TwinConfig::from_toml_str(
        "[plant]\nstiffness_scale = 1.35\narea_scale = 0.9\ndamping_scale = 1.45\n",
    )
    .unwrap()
}

fn rig(twin: &TwinConfig) -> RigSpec {
    RigSpec::mock(MockConfig::paper(5, SEED).with_twin(twin.clone()))
}

/// The short staircase: −80 → 140 kPa in 20 kPa steps of 5 s.
fn calibrate(dir: &Path, twin: &TwinConfig) -> (PathBuf, PathBuf) {
    let output = dir.join("cal.json");
    let report = Calibrate {
        output: output.clone(),
        rig: rig(twin),
        options: CalibrationOptions {
            step_pa: 20e3,
            ..CalibrationOptions::default()
        },
    }
    .run(&mut Context::new(Invocation::library()))
    .unwrap();
    (output, report.staircase_path)
}

fn trajectory(dir: &Path, name: &str, occlusion: f64, params: ParamsSource) -> PathBuf {
    let path = dir.join(name);
    let request = GenerateRequest {
        ring: RingSpec {
            spas: Some(5),
            params,
            seed: 0,
        },
        ..GenerateRequest::new(Scenario::Symmetric { occlusion })
    };
    let inputs = GenerateInputs {
        invocation: Invocation::library(),
        attachments: Vec::new(),
    };
    generate_file(&request, &inputs, &path, &mut |_| ControlFlow::Continue(())).unwrap();
    path
}

/// The median |final error| over SPAs of an open-loop replay (the paper's table).
fn open_loop_error(dir: &Path, twin: &TwinConfig, cal: &Path, trajectory: &Path) -> f64 {
    let output = trajectory.with_extension("run.mcap");
    Replay {
        calibration: Some(cal.to_path_buf()),
        passes: Passes {
            repeats: 2,
            ..Passes::default()
        },
        ..Replay::new(trajectory.to_path_buf(), output.clone(), rig(twin))
    }
    .run(&mut Context::new(Invocation::library()))
    .unwrap();
    let _ = dir;
    analyze_file(&output, &AnalysisOptions::default())
        .unwrap()
        .median_abs_error
}

#[test]
fn identify_recovers_a_far_twin_and_its_model_cuts_the_open_loop_error() {
    let dir = tempfile::tempdir().unwrap();
    let twin = far_twin();
    let (cal, staircase) = calibrate(dir.path(), &twin);
    let model = dir.path().join("model.toml");
    let report = Identify {
        recordings: vec![staircase.clone()],
        output: Some(model.clone()),
        options: IdentifyOptions::default(),
    }
    .run(&mut Context::new(Invocation::library()))
    .unwrap();
    // The twin as drawn: the staircase's own draw of every SPA.
    let truth = MockRig::new(MockConfig::paper(5, SEED).with_twin(twin.clone())).unwrap();
    for s in &report.spas {
        let t = truth.spa_twin(s.spa).unwrap();
        let gain = s.static_gain_per_kpa.value / (t.static_gain_per_pa * 1e3);
        let tau = s.time_constant_secs.value / t.time_constant_secs;
        assert!(
            (gain - 1.0).abs() < 0.10,
            "SPA {}: gain ratio {gain}",
            s.spa
        );
        assert!(
            (tau - 1.0).abs() < 0.10,
            "SPA {}: time constant ratio {tau}",
            s.spa
        );
        let valve = s.valve_time_constant_secs.unwrap().value / t.valve_time_constant_secs;
        assert!(
            (valve - 1.0).abs() < 0.25,
            "SPA {}: valve ratio {valve}",
            s.spa
        );
        assert!(s.fit_percent > s.default_fit_percent, "{s:?}");
    }
    // The file is what generate --params takes.
    let text = std::fs::read_to_string(&model).unwrap();
    let overrides = ParamOverrides::from_toml_str(&text).unwrap();
    assert_eq!(overrides, report.params);
    for occlusion in [0.6, 0.8] {
        let default = trajectory(
            dir.path(),
            &format!("default-{occlusion}.mcap"),
            occlusion,
            ParamsSource::Defaults,
        );
        let identified = trajectory(
            dir.path(),
            &format!("identified-{occlusion}.mcap"),
            occlusion,
            ParamsSource::Overrides(overrides.clone()),
        );
        let before = open_loop_error(dir.path(), &twin, &cal, &default);
        let after = open_loop_error(dir.path(), &twin, &cal, &identified);
        assert!(
            after <= before / 3.0,
            "{occlusion}: open-loop error {after} with the identified model, {before} with the default"
        );
    }
}

#[test]
fn bad_inputs_are_refused_in_one_line_each() {
    let dir = tempfile::tempdir().unwrap();
    let twin = TwinConfig::default();
    let (_, staircase) = calibrate(dir.path(), &twin);
    let one_line = |err: &dyn std::fmt::Display, needle: &str| {
        let text = err.to_string();
        assert!(text.contains(needle), "{text}");
        assert_eq!(text.lines().count(), 1, "{text}");
    };
    // A trajectory from generate has no sensors.
    let generated = trajectory(dir.path(), "g.mcap", 0.6, ParamsSource::Defaults);
    let run = |paths: Vec<PathBuf>| {
        Identify {
            recordings: paths,
            output: None,
            options: IdentifyOptions::default(),
        }
        .run(&mut Context::new(Invocation::library()))
        .unwrap_err()
    };
    one_line(&run(vec![generated]), "no /rispa/sensors");
    // Another rig's SPA count.
    let mut three = Calibrate {
        output: dir.path().join("three.json"),
        rig: RigSpec::mock(MockConfig::paper(3, 1)),
        options: CalibrationOptions {
            step_pa: 40e3,
            ..CalibrationOptions::default()
        },
    };
    let library = || Context::new(Invocation::library());
    let three_staircase = three.run(&mut library()).unwrap().staircase_path;
    one_line(
        &run(vec![staircase.clone(), three_staircase.clone()]),
        "has 3 SPAs but",
    );
    // A staircase too short: −80, 30, 140 kPa leave two plateaus above the knee
    // (calibrate itself refuses to fit three points; its staircase is kept).
    three.options.step_pa = 110e3;
    three.output = dir.path().join("short.json");
    assert!(three.run(&mut library()).is_err());
    // The failed fit keeps its staircase under the failed name.
    let short = rispa_analysis::calibration::failed_staircase_path(&three.output);
    one_line(
        &run(vec![short]),
        "2 distinct plateaus (commands held ≥ 4 s) at or above -10 kPa; the linear static map needs at least 3",
    );
    one_line(&run(Vec::new()), "no recordings given");
    // The same recording twice, by its path or as a copy: its samples would
    // count twice and every standard error would shrink by √2.
    let copy = dir.path().join("copy.staircase.mcap");
    std::fs::copy(&staircase, &copy).unwrap();
    for (twice, needle) in [
        (staircase.clone(), "give one file twice"),
        (copy, "is the same run as"),
    ] {
        one_line(&run(vec![staircase.clone(), twice]), needle);
    }
    // Another draw of the twin (seed 4, not 3) is another rig.
    let other = Calibrate {
        output: dir.path().join("other.json"),
        rig: RigSpec::mock(MockConfig::paper(5, SEED + 1)),
        options: CalibrationOptions {
            step_pa: 40e3,
            ..CalibrationOptions::default()
        },
    }
    .run(&mut library())
    .unwrap()
    .staircase_path;
    one_line(
        &run(vec![staircase.clone(), other]),
        "was recorded on the mock rig 'mock' (seed=4) with 5 channels but",
    );
    // The output may not overwrite a recording.
    let err = Identify {
        recordings: vec![staircase.clone()],
        output: Some(staircase.clone()),
        options: IdentifyOptions::default(),
    }
    .run(&mut Context::new(Invocation::library()))
    .unwrap_err();
    one_line(&err, "is one of the recordings");
    // Bad options.
    let recording = rispa_mcap::read(&staircase).unwrap();
    let options = IdentifyOptions {
        window_secs: 9.0,
        ..IdentifyOptions::default()
    };
    one_line(
        &identify(&[recording], &options).unwrap_err(),
        "window inside the plateau",
    );
}

/// One SPA 20 % weaker reaches the centre on the staircase's top plateaus:
/// those rest on the contact, not on the spring, and leave the linear fit,
/// so its gain comes out right (with them it came out ~9 % low).
#[test]
fn plateaus_at_the_contact_leave_the_linear_fit() {
    let dir = tempfile::tempdir().unwrap();
    let twin =
        TwinConfig::from_toml_str("[[spa_override]]\nindex = 0\nstiffness_scale = 0.8\n").unwrap();
    let (_, staircase) = calibrate(dir.path(), &twin);
    let report = Identify {
        recordings: vec![staircase],
        output: None,
        options: IdentifyOptions::default(),
    }
    .run(&mut Context::new(Invocation::library()))
    .unwrap();
    let truth = MockRig::new(MockConfig::paper(5, SEED).with_twin(twin)).unwrap();
    let weak = &report.spas[0];
    let top = weak
        .nonlinear_map
        .occlusion
        .iter()
        .copied()
        .fold(0.0, f64::max);
    assert!(
        top >= rispa_analysis::identify::CONTACT_OCCLUSION,
        "never at the contact: {top}"
    );
    let gain = weak.static_gain_per_kpa;
    let true_gain = truth.spa_twin(0).unwrap().static_gain_per_pa * 1e3;
    assert!(
        (gain.value - true_gain).abs() < 0.03 * true_gain,
        "gain {gain:?} against the truth {true_gain}"
    );
}

/// The staircase run down, and both ways: the twin's hysteresis (2 kPa of
/// friction in its spring) shows as a falling branch above the rising one;
/// `both` keeps both branches' points, fits the map through their middle and
/// says how wide the loop is.
#[test]
fn a_staircase_runs_up_down_or_both_ways() {
    use rispa_analysis::calibration::StaircaseDirection;
    let dir = tempfile::tempdir().unwrap();
    let run = |direction: StaircaseDirection| {
        Calibrate {
            output: dir.path().join(format!("{direction}.json")),
            rig: rig(&TwinConfig::default()),
            options: CalibrationOptions {
                step_pa: 20e3,
                direction,
                ..CalibrationOptions::default()
            },
        }
        .run(&mut Context::new(Invocation::library()))
        .unwrap()
        .calibration
        .unwrap()
    };
    let (up, down, both) = (
        run(StaircaseDirection::Up),
        run(StaircaseDirection::Down),
        run(StaircaseDirection::Both),
    );
    // −80 … 140 kPa in 20 kPa steps: 12 levels; both ways 23 steps.
    assert_eq!(
        (up.points.len(), down.points.len(), both.points.len()),
        (12, 12, 23)
    );
    assert!(up.points.iter().all(|p| !p.falling) && down.points.iter().all(|p| p.falling));
    assert_eq!(both.points.iter().filter(|p| p.falling).count(), 11);
    assert_eq!(down.points[0].pressure_kpa, 140.0);
    assert_eq!(both.staircase.direction, StaircaseDirection::Both);
    let at_rest = |c: &rispa_analysis::calibration::Calibration| -> Vec<f64> {
        let maps = c.static_map().unwrap();
        (0..5)
            .map(|i| maps.calibrated(i).unwrap().occlusion(0.0))
            .collect()
    };
    let (up_rest, down_rest, both_rest) = (at_rest(&up), at_rest(&down), at_rest(&both));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let gap = mean(&down_rest) - mean(&up_rest);
    assert!(
        gap > 0.002,
        "falling − rising at 0 kPa: {gap} ({down_rest:?} / {up_rest:?})"
    );
    let middle = mean(&both_rest) - mean(&up_rest);
    assert!(
        middle > 0.25 * gap && middle < 0.75 * gap,
        "{middle} of {gap}"
    );
    for spa in &both.spas {
        let width = spa.hysteresis_occlusion.unwrap();
        assert!(width > gap && width < 0.1, "{width}");
    }
    assert!(up.spas.iter().all(|s| s.hysteresis_occlusion.is_none()));
    // The file keeps the direction and the branches; an old file (no
    // direction, no falling flags) still reads as up.
    let text = std::fs::read_to_string(dir.path().join("both.json")).unwrap();
    let again: rispa_analysis::calibration::Calibration = serde_json::from_str(&text).unwrap();
    assert_eq!(again, both);
    let old = std::fs::read_to_string(dir.path().join("up.json")).unwrap();
    assert!(
        !old.contains("falling") && old.contains("\"direction\": \"up\""),
        "{old}"
    );
}
