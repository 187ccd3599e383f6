//! Every way a valve-moving run ends is watched: stuck valves and leaks
//! injected at random times — in a rest, a settle, a trajectory, the last
//! repeat's last ticks, the calibration's last step — are all caught, and a
//! vent that cannot reach a channel ends the run with that channel named.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use rispa_hw::config::RigConfig;
use rispa_hw::pacing::{Pacing, StopRequest};
use rispa_hw::sim_bus::{SimFault, SimOptions, SimRig};
use rispa_hw::{MockConfig, Rig, SafeRig, StartOptions};
use rispa_lab::replay::{replay, ControlMode, ReplayPlan, ReplayStatus};
use rispa_lab::staircase::{calibrate, CalibrationOptions};
use rispa_mcap::Phase;

use crate::lab::faults::faulty;
use crate::lab::replay::{calibration, fast, trajectory, SEED};

/// A fresh draw of fault times each run: printed, to repeat a failure.
fn rng() -> ChaCha8Rng {
    let seed = rand::random::<u64>() % 100_000;
    eprintln!("fault-time seed {seed}");
    ChaCha8Rng::seed_from_u64(seed)
}

/// Two repeats of a 10 s step (each 2 s rest, 3 s settle, the trajectory):
/// a stuck valve or a leak injected anywhere from the first rest to the
/// last trajectory tick is caught, the last repeat and its last ticks
/// included (the release after the run watches them).
#[test]
fn stuck_valves_and_leaks_at_random_times_are_all_caught() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.8, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let repeat_secs = 2.0 + 3.0 + plan.duration_secs();
    let end_secs = 2.0 * repeat_secs;
    let mut rng = rng();
    // The last quarter second of the run always gets a draw of each kind.
    let mut times: Vec<f64> = (0..10).map(|_| rng.random_range(0.0..end_secs)).collect();
    times.push(end_secs - rng.random_range(0.0..0.25));
    for (k, &at_secs) in times.iter().enumerate() {
        for kind in ["stuck-valve", "leak"] {
            let channel = rng.random_range(0..5);
            let fault = format!("{kind}:{channel}@{at_secs:.3}");
            let out = dir.path().join(format!("f{k}-{kind}.mcap"));
            let mut rig = faulty(&fault);
            let report = replay(
                &mut rig,
                &plan,
                Some(calibration()),
                &out,
                &fast(2, ControlMode::OpenLoop),
                &StopRequest::new(),
                None,
            )
            .unwrap_or_else(|e| panic!("{fault}: {e}"));
            let ReplayStatus::Faulted(record) = &report.status else {
                panic!("{fault}: not caught ({:?})", report.status);
            };
            assert_eq!(record.channel, channel, "{fault}: {}", record.message);
            assert!(
                record.time_secs >= at_secs - 0.05,
                "{fault}: caught before it happened"
            );
            assert!(report.vent.vented, "{fault}: {:?}", report.vent);
            assert!(rig.is_vented());
        }
    }
}

/// A valve that sticks at the pressure it holds in the trajectory is caught
/// in the release at the end of that repeat, before the rest's vent (whose
/// dump path empties even a stuck valve) could hide it.
#[test]
fn a_valve_stuck_at_its_hold_pressure_is_caught_in_its_own_repeat() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.8, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let out = dir.path().join("stuck.mcap");
    let mut rig = faulty("stuck-valve:1@7.0");
    let report = replay(
        &mut rig,
        &plan,
        Some(calibration()),
        &out,
        &fast(2, ControlMode::OpenLoop),
        &StopRequest::new(),
        None,
    )
    .unwrap();
    let ReplayStatus::Faulted(record) = &report.status else {
        panic!("not caught: {:?}", report.status);
    };
    assert_eq!(
        (record.channel, record.repeat),
        (1, 0),
        "{}",
        record.message
    );
    assert!(record.message.contains("stuck?"), "{}", record.message);
    // Caught after the trajectory (5 … 15 s), in its release.
    assert!(
        record.time_secs > 15.0 && record.time_secs < 17.0,
        "{}",
        record.message
    );
}

/// A leak in the calibration's last step (the sample comes at 4.9 s of it,
/// the staircase ends at 5 s) is still caught: the release holds the last
/// level for the fault monitor's persistence before it lets go.
#[test]
fn a_leak_in_the_last_calibration_step_is_caught() {
    let options = CalibrationOptions {
        pacing: Pacing::AsFastAsPossible,
        ..CalibrationOptions::default()
    };
    let steps = options.steps_pa().unwrap().len() as f64;
    let end_secs = steps * options.step_secs;
    let mut rng = rng();
    // One draw in the last 0.3 s (after the last sample: what the release's
    // hold is for), one anywhere in the last step.
    for latest in [0.3, options.step_secs] {
        let at_secs = end_secs - rng.random_range(0.0..latest);
        let channel = rng.random_range(0..5);
        let fault = format!("leak:{channel}@{at_secs:.3}");
        let mut rig = faulty(&fault);
        let run = calibrate(&mut rig, &options, &StopRequest::new(), None, None).unwrap();
        let found = run.fault.unwrap_or_else(|| panic!("{fault}: not caught"));
        assert_eq!(found.channel, channel, "{fault}: {}", found.message);
        assert!(run.calibration.is_none(), "{fault}: calibrated anyway");
        assert!(run.vent.vented, "{fault}");
    }
}

/// A DAC that stops answering holds its last code, so the vent cannot
/// reach its channel: the check names that channel (and only it), the run
/// ends with the vent failure, and the recording keeps the check.
#[test]
fn a_vent_that_cannot_reach_a_channel_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.8, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let config = RigConfig::from_toml_str(RigConfig::EXAMPLE_TOML).unwrap();
    let mut rng = rng();
    // In the trajectory (5 … 15 s), where channel 2 holds pressure.
    let at_secs = rng.random_range(5.5..14.5);
    let sim = SimOptions {
        faults: vec![format!("nack:0x70.2/0x62@{at_secs:.2}")
            .parse::<SimFault>()
            .unwrap()],
        ..SimOptions::default()
    };
    let (rig, _) = SimRig::open(
        &config,
        MockConfig::paper(5, SEED),
        &sim,
        &StartOptions::default(),
    )
    .unwrap();
    let limits = config.valve_limits().unwrap();
    let mut rig = SafeRig::new(rig, limits);
    let out = dir.path().join("nack.mcap");
    let err = replay(
        &mut rig,
        &plan,
        None,
        &out,
        &fast(1, ControlMode::OpenLoop),
        &StopRequest::new(),
        None,
    )
    .unwrap_err();
    let rispa_lab::Error::VentFailed { check, .. } = &err else {
        panic!("at {at_secs:.2} s: {err}");
    };
    assert_eq!(check.not_vented, vec![2], "{err}");
    assert!(check.last_pressure_pa[2].abs() > 10e3, "{check:?}");
    let text = err.to_string();
    assert!(text.starts_with("vent FAILED: SPA 2 at"), "{text}");
    assert!(text.contains(&out.display().to_string()), "{text}");
    let recording = rispa_mcap::read(&out).unwrap();
    let checked = recording
        .sensors
        .iter()
        .filter(|m| m.data.phase == Some(Phase::Release))
        .count();
    assert!(checked > 0);
    assert!(recording
        .log
        .iter()
        .any(|l| l.name == "rispa.safety" && l.message.starts_with("vent FAILED: SPA 2")));
    assert_eq!(rig.n_channels(), 5);
}
