//! A twin with a slow, slew-limited valve (0.2 s, 100 kPa/s): the fault
//! monitor takes its valve model from the rig, so the staircase, a replay
//! and identify run without a false fault, while a real leak or stuck valve
//! on it is still caught. With the old fixed 30 ms model the same staircase
//! stops on a false "leak?".

use std::path::Path;

use rispa_analysis::identify::IdentifyOptions;
use rispa_hw::mock::ScheduledFault;
use rispa_hw::pacing::{Pacing, StopRequest};
use rispa_hw::{MockConfig, MockRig, RigSpec, SafeRig, TwinConfig, ValveDynamics, ValveLimits};
use rispa_lab::faults::FaultSettings;
use rispa_lab::replay::Passes;
use rispa_lab::staircase::{calibrate, CalibrationOptions};
use rispa_mcap::Invocation;
use rispa_ops::{Calibrate, Context, Identify, Replay, Status, Step};

/// A fresh twin draw each run (its SPAs' valve lags spread ±10 %): printed, to repeat a failure.
fn seed() -> u64 {
    static SEED: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *SEED.get_or_init(|| {
        let seed = rand::random::<u64>() % 10_000;
        eprintln!("slow-valve twin seed {seed}");
        seed
    })
}

fn slow_twin() -> TwinConfig {
    TwinConfig::from_toml_str("[valve]\ntime_constant_secs = 0.2\nslew_pa_per_s = 1e5\n").unwrap()
}

fn config(faults: &[&str]) -> MockConfig {
    let mut config = MockConfig::paper(5, seed()).with_twin(slow_twin());
    config.faults = faults
        .iter()
        .map(|f| f.parse::<ScheduledFault>().unwrap())
        .collect();
    config
}

fn short_staircase() -> CalibrationOptions {
    CalibrationOptions {
        step_pa: 20e3,
        ..CalibrationOptions::default()
    }
}

fn replay(dir: &Path, trajectory: &Path, cal: &Path, faults: &[&str]) -> Status {
    Replay {
        calibration: Some(cal.to_path_buf()),
        passes: Passes {
            repeats: 2,
            ..Passes::default()
        },
        ..Replay::new(
            trajectory.to_path_buf(),
            dir.join("run.mcap"),
            RigSpec::mock(config(faults)),
        )
    }
    .run(&mut Context::new(Invocation::library()))
    .unwrap()
    .status
}

#[test]
fn the_rig_reports_its_valve_and_the_monitor_uses_it() {
    let rig = MockRig::new(config(&[])).unwrap();
    assert_eq!(
        rispa_hw::Rig::valve_dynamics(&rig),
        ValveDynamics {
            time_constant_secs: 0.2,
            slew_pa_per_s: 1e5,
            vent_time_constant_secs: Some(0.05),
        }
    );
    // The old fixed model (30 ms, no slew) takes the slow valve for a leak.
    let mut rig = SafeRig::new(MockRig::new(config(&[])).unwrap(), ValveLimits::paper());
    let options = CalibrationOptions {
        pacing: Pacing::AsFastAsPossible,
        faults: FaultSettings {
            valve: Some(ValveDynamics::default()),
            ..FaultSettings::default()
        },
        ..short_staircase()
    };
    let run = calibrate(&mut rig, &options, &StopRequest::new(), None, None).unwrap();
    let fault = run
        .fault
        .expect("the 30 ms model should not follow a 0.2 s valve");
    assert!(fault.message.contains("leak?"), "{}", fault.message);
}

#[test]
fn a_slow_valve_calibrates_replays_and_is_identified_without_a_false_fault() {
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("cal.json");
    let calibrated = Calibrate {
        output: cal.clone(),
        rig: RigSpec::mock(config(&[])),
        options: short_staircase(),
    }
    .run(&mut Context::new(Invocation::library()))
    .unwrap();
    assert_eq!(calibrated.status, Status::Completed);
    let trajectory = crate::lab::replay::trajectory(dir.path(), 0.8, None);
    assert_eq!(
        replay(dir.path(), &trajectory, &cal, &[]),
        Status::Completed
    );
    // The recording says which valve model the monitor used.
    let recorded = rispa_mcap::read(dir.path().join("run.mcap")).unwrap();
    let faults: FaultSettings =
        serde_json::from_str(&recorded.metadata["rispa"]["fault_detection"]).unwrap();
    let rig = MockRig::new(config(&[])).unwrap();
    assert_eq!(faults.valve, Some(rispa_hw::Rig::valve_dynamics(&rig)));
    let identified = Identify {
        recordings: vec![
            calibrated.staircase_path.clone(),
            dir.path().join("run.mcap"),
        ],
        output: Some(dir.path().join("model.toml")),
        options: IdentifyOptions::default(),
    }
    .run(&mut Context::new(Invocation::library()))
    .unwrap();
    assert_eq!(identified.spas.len(), 5);

    // A leak and a stuck valve on the same twin are still caught, on their
    // SPA (5 s of rest and settle come before the trajectory). Which of the
    // two it looks like depends on when it strikes: a valve stuck while its
    // slow rise is under way falls short of the set-point as a leak does.
    for (fault, spa) in [
        ("leak:0@7.0", 0),
        ("stuck-valve:1@5.5", 1),
        ("stuck-valve:3@9.0", 3),
    ] {
        match replay(dir.path(), &trajectory, &cal, &[fault]) {
            Status::Faulted { fault: record } => {
                assert_eq!(record.channel, spa, "{fault}: {}", record.message);
                assert!(record.message.contains("leak?") || record.message.contains("stuck?"));
            }
            other => panic!("{fault}: expected a fault, got {other:?}"),
        }
    }
}
