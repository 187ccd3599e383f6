//! Replay on the mock rig: the paper's experiment, open and closed loop, repeats, faults, exits.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use rispa_analysis::analysis::{analyze, Analysis, AnalysisOptions};
use rispa_analysis::calibration::Calibration;
use rispa_core::closed_loop::ClosedLoopSettings;
use rispa_core::control::LqrDesign;
use rispa_core::model::RingModel;
use rispa_core::params::RingParams;
use rispa_core::scenario::Scenario;
use rispa_core::simulate::{simulate, SimulationOptions};
use rispa_hw::pacing::{Pacing, StopRequest};
use rispa_hw::{MockConfig, MockRig, SafeRig, ValveLimits};
use rispa_lab::replay::{
    replay, ControlMode, Passes, ReplayOptions, ReplayPlan, ReplayReport, ReplayStatus,
};
use rispa_lab::staircase::{calibrate, CalibrationOptions};
use rispa_mcap::Phase;

pub const SEED: u64 = 7;

pub fn mock(seed: u64) -> SafeRig<MockRig> {
    SafeRig::new(
        MockRig::new(MockConfig::paper(5, seed)).unwrap(),
        ValveLimits::paper(),
    )
}

/// The calibration of the seed-7 mock, made once.
pub fn calibration() -> &'static Calibration {
    static CAL: OnceLock<Calibration> = OnceLock::new();
    CAL.get_or_init(|| {
        let mut rig = mock(SEED);
        let options = CalibrationOptions {
            pacing: Pacing::AsFastAsPossible,
            ..CalibrationOptions::default()
        };
        calibrate(&mut rig, &options, &StopRequest::new(), None, None)
            .unwrap()
            .calibration
            .unwrap()
    })
}

/// A symmetric step trajectory from the linear model (or with the calibrated feed-forward).
pub fn trajectory(dir: &Path, occlusion: f64, calibration: Option<&Calibration>) -> PathBuf {
    let params = RingParams::paper(5).unwrap();
    let mut model = RingModel::new(params).unwrap();
    if let Some(c) = calibration {
        model = model.with_static_map(c.static_map().unwrap()).unwrap();
    }
    let design = LqrDesign::new(&model).unwrap();
    let run = simulate(
        &model,
        &design,
        &Scenario::Symmetric { occlusion },
        &SimulationOptions::default(),
    )
    .unwrap();
    let mut metadata = BTreeMap::new();
    metadata.insert(
        "model_parameters".to_string(),
        serde_json::to_string(model.params()).unwrap(),
    );
    let path = dir.join(format!(
        "sym{occlusion}{}.mcap",
        if calibration.is_some() { "-cal" } else { "" }
    ));
    rispa_mcap::write_trajectory(
        &path,
        &run.trajectory,
        1_700_000_000_000_000_000,
        &metadata,
        &[],
    )
    .unwrap();
    path
}

pub fn fast(repeats: u32, control: ControlMode) -> ReplayOptions {
    ReplayOptions {
        passes: Passes {
            repeats,
            control,
            ..Passes::default()
        },
        pacing: Pacing::AsFastAsPossible,
        ..ReplayOptions::default()
    }
}

pub fn run(
    traj: &Path,
    out: &Path,
    calibration: Option<&Calibration>,
    options: &ReplayOptions,
) -> (ReplayReport, Analysis) {
    let mut rig = mock(SEED);
    let plan = ReplayPlan::load(traj).unwrap();
    let report = replay(
        &mut rig,
        &plan,
        calibration,
        out,
        options,
        &StopRequest::new(),
        None,
    )
    .unwrap();
    assert!(rig.is_vented());
    let recording = rispa_mcap::read(out).unwrap();
    let analysis = analyze(&recording, &AnalysisOptions::default()).unwrap();
    // The final error accumulated while recording is the file's, exactly.
    if report.status == ReplayStatus::Completed {
        assert_eq!(report.median_abs_error, Some(analysis.median_abs_error));
    }
    (report, analysis)
}

fn closed() -> ControlMode {
    ControlMode::ClosedLoop(ClosedLoopSettings::default())
}

#[test]
fn open_loop_of_the_linear_model_misses_40_but_not_60_or_80() {
    let dir = tempfile::tempdir().unwrap();
    let cal = calibration();
    for (occlusion, limit) in [(0.6, 0.02), (0.8, 0.02)] {
        let traj = trajectory(dir.path(), occlusion, None);
        let (report, a) = run(
            &traj,
            &dir.path().join("o.mcap"),
            Some(cal),
            &fast(3, ControlMode::OpenLoop),
        );
        assert_eq!(report.repeats_completed, 3);
        assert!(
            a.median_abs_error <= limit,
            "{occlusion}: {}",
            a.median_abs_error
        );
        assert!(!a.nonlinear, "{occlusion}");
    }
    let traj = trajectory(dir.path(), 0.4, None);
    let (_, a) = run(
        &traj,
        &dir.path().join("o.mcap"),
        Some(cal),
        &fast(3, ControlMode::OpenLoop),
    );
    assert!(
        a.median_abs_error > 0.04,
        "40 % should sit in the unfolding region: {}",
        a.median_abs_error
    );
    assert!(
        a.nonlinear
            && a.rows
                .iter()
                .all(|r| r.nonlinear && r.hold_pressure_kpa < -10.0)
    );
    // The truth agrees with the calibrated sensors.
    assert!((a.truth_median_abs_error.unwrap() - a.median_abs_error).abs() < 0.01);
}

#[test]
fn calibrated_feedforward_fixes_40_open_loop() {
    // On a twin whose bellows refold the same way every repeat (no repeat
    // variation, hysteresis, creep or drift): the calibrated map then holds,
    // and only the bias of the linear model is left to fix. (The default twin
    // scatters by several per cent at 40 % from repeat to repeat, as the
    // paper's rig did; no feed-forward removes that.)
    let exact = || {
        let twin = rispa_hw::TwinConfig::default().without_slow_effects();
        SafeRig::new(
            MockRig::new(MockConfig::paper(5, SEED).with_twin(twin)).unwrap(),
            ValveLimits::paper(),
        )
    };
    let options = CalibrationOptions {
        pacing: Pacing::AsFastAsPossible,
        ..CalibrationOptions::default()
    };
    let cal = calibrate(&mut exact(), &options, &StopRequest::new(), None, None)
        .unwrap()
        .calibration
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.4, Some(&cal));
    let out = dir.path().join("o.mcap");
    replay(
        &mut exact(),
        &ReplayPlan::load(&traj).unwrap(),
        Some(&cal),
        &out,
        &fast(2, ControlMode::OpenLoop),
        &StopRequest::new(),
        None,
    )
    .unwrap();
    let a = analyze(
        &rispa_mcap::read(&out).unwrap(),
        &AnalysisOptions::default(),
    )
    .unwrap();
    assert!(a.median_abs_error <= 0.01, "{}", a.median_abs_error);
}

#[test]
fn closed_loop_is_within_one_percent_at_40_60_80() {
    let dir = tempfile::tempdir().unwrap();
    let cal = calibration();
    for occlusion in [0.4, 0.6, 0.8] {
        let traj = trajectory(dir.path(), occlusion, None);
        let (report, a) = run(
            &traj,
            &dir.path().join("c.mcap"),
            Some(cal),
            &fast(3, closed()),
        );
        assert!(
            a.median_abs_error <= 0.01,
            "{occlusion}: {}",
            a.median_abs_error
        );
        assert!(a.truth_median_abs_error.unwrap() <= 0.01, "{occlusion}");
        for row in &a.rows {
            assert_eq!(
                row.measured.settled_repeats, 3,
                "{occlusion} SPA {}",
                row.spa
            );
        }
        assert!(report.faults.is_empty());
        assert_eq!(a.control.as_deref(), Some("closed_loop"));
    }
}

#[test]
fn every_message_carries_its_repeat() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.6, None);
    let out = dir.path().join("r.mcap");
    let (report, a) = run(
        &traj,
        &out,
        Some(calibration()),
        &fast(3, ControlMode::OpenLoop),
    );
    let recording = rispa_mcap::read(&out).unwrap();
    assert_eq!(recording.repeats(), vec![0, 1, 2]);
    assert_eq!(a.repeats, 3);
    assert_eq!((a.complete_repeats, a.incomplete_repeats), (3, 0));
    let ticks = recording.reference.len() / 3;
    assert_eq!(report.ticks as usize, 3 * ticks);
    // Rest and settle are recorded too, tagged by phase; the reference only in the trajectory.
    let options = fast(3, ControlMode::OpenLoop);
    let rest = (options.passes.rest_secs * 20.0).round() as usize;
    let settle = (options.passes.settle_secs * 20.0).round() as usize;
    for repeat in 0..3 {
        let count = |tags: Vec<(Option<u32>, Option<Phase>)>, phase: Phase| {
            tags.iter()
                .filter(|(r, p)| *r == Some(repeat) && *p == Some(phase))
                .count()
        };
        let command: Vec<_> = recording
            .command
            .iter()
            .map(|m| (m.data.repeat, m.data.phase))
            .collect();
        let sensors: Vec<_> = recording
            .sensors
            .iter()
            .map(|m| (m.data.repeat, m.data.phase))
            .collect();
        let truth: Vec<_> = recording
            .truth
            .iter()
            .map(|m| (m.data.repeat, m.data.phase))
            .collect();
        let reference: Vec<_> = recording
            .reference
            .iter()
            .map(|m| (m.data.repeat, m.data.phase))
            .collect();
        for (tags, name) in [(command, "command"), (sensors, "sensors"), (truth, "truth")] {
            assert_eq!(count(tags.clone(), Phase::Rest), rest, "{name} rest");
            assert_eq!(count(tags.clone(), Phase::Settle), settle, "{name} settle");
            assert_eq!(count(tags, Phase::Trajectory), ticks, "{name} trajectory");
        }
        assert_eq!(count(reference.clone(), Phase::Trajectory), ticks);
        assert_eq!(count(reference, Phase::Rest), 0);
    }
    assert!(recording.command.iter().all(|m| m.data.repeat.is_some()));
    // Open loop sends the trajectory's pressures as they are.
    let source = rispa_mcap::read(&traj).unwrap();
    let sent: Vec<&Vec<f64>> = recording
        .command
        .iter()
        .filter(|m| m.data.repeat == Some(0) && m.data.phase == Some(Phase::Trajectory))
        .map(|m| &m.data.pressure_kpa)
        .collect();
    let planned: Vec<&Vec<f64>> = source
        .command
        .iter()
        .map(|m| &m.data.pressure_kpa)
        .collect();
    assert_eq!(sent, planned);
    // Metadata and attachments say what was run.
    let meta = &recording.metadata["rispa"];
    assert_eq!(meta["repeats"], "3");
    assert!(meta["rig"].contains("seed=7"));
    assert!(recording
        .attachments
        .iter()
        .any(|a| a.name == "calibration.json"));
    let vents = recording
        .log
        .iter()
        .filter(|l| l.name == "rispa.vent")
        .count();
    assert!(vents >= 4, "a vent per rest and one at the end: {vents}");
    assert!(
        recording.log.last().unwrap().message.contains("stop")
            || recording.log.iter().any(|l| l.message.starts_with("stop:"))
    );
}

#[test]
fn a_real_time_replay_records_its_jitter() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.6, None);
    let mut plan = ReplayPlan::load(&traj).unwrap();
    plan.pressure_pa.truncate(8);
    plan.reference_occlusion.truncate(8);
    let out = dir.path().join("rt.mcap");
    let options = ReplayOptions {
        passes: Passes {
            rest_secs: 0.0,
            settle_secs: 0.1,
            ..Passes::default()
        },
        ..ReplayOptions::default()
    };
    let mut rig = mock(SEED);
    let report = replay(
        &mut rig,
        &plan,
        Some(calibration()),
        &out,
        &options,
        &StopRequest::new(),
        None,
    )
    .unwrap();
    let recording = rispa_mcap::read(&out).unwrap();
    // Every tick is timed: the settle, the trajectory, the release and the
    // vent check after it (each records one sensor message).
    assert_eq!(report.jitter.ticks as usize, recording.sensors.len());
    let run = recording
        .sensors
        .iter()
        .filter(|s| s.data.phase != Some(rispa_mcap::Phase::Release))
        .count();
    assert_eq!(run, 10);
    // The file records the report's statistics, not others.
    let recorded: rispa_hw::pacing::JitterStats =
        serde_json::from_str(&recording.metadata["rispa.timing"]["jitter"]).unwrap();
    assert_eq!(recorded, report.jitter);
    assert!(recording
        .log
        .iter()
        .any(|l| l.name == "rispa.timing" && l.message.contains("lateness")));
    // Timestamps are the actual tick times: strictly increasing.
    let times = recording.times_secs(&recording.command);
    assert!(times.windows(2).all(|w| w[1] > w[0]));
}

/// A replay's live view gets every message the file gets, as it is written:
/// the same count per topic, the release and vent check included.
#[test]
fn a_live_tee_sees_every_message_of_the_recording() {
    use std::sync::{Arc, Mutex};

    use rispa_mcap::{SharedTee, Tee, Topic};

    #[derive(Clone, Default)]
    struct Counting(Arc<Mutex<BTreeMap<String, usize>>>);
    impl Tee for Counting {
        fn message(&mut self, topic: Topic, _log_time_ns: u64, json: &[u8]) {
            assert!(serde_json::from_slice::<serde_json::Value>(json).is_ok());
            *self
                .0
                .lock()
                .unwrap()
                .entry(topic.name().to_string())
                .or_default() += 1;
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.6, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let out = dir.path().join("live.mcap");
    let counts = Counting::default();
    let options = ReplayOptions {
        live: Some(SharedTee::new(Box::new(counts.clone()))),
        ..fast(1, ControlMode::OpenLoop)
    };
    replay(
        &mut mock(SEED),
        &plan,
        None,
        &out,
        &options,
        &StopRequest::new(),
        None,
    )
    .unwrap();
    let recording = rispa_mcap::read(&out).unwrap();
    let seen = counts.0.lock().unwrap().clone();
    for (topic, count) in &recording.topic_counts {
        assert_eq!(
            seen.get(topic),
            Some(&(*count as usize)),
            "{topic}: {seen:?}"
        );
    }
    assert!(seen["/rispa/scene"] > plan.pressure_pa.len());
}
