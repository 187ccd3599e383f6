//! Faults, stops, panics and bad input during replay: each ends vented, logged, with a readable file.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use rispa_analysis::analysis::{analyze_file, AnalysisOptions};
use rispa_hw::mock::ScheduledFault;
use rispa_hw::pacing::{Pacing, StopRequest, SIGINT};
use rispa_hw::{MockConfig, MockRig, Result, Rig, RigIdentity, RigReading, SafeRig, ValveLimits};
use rispa_lab::replay::{replay, ControlMode, Passes, ReplayOptions, ReplayPlan, ReplayStatus};
use rispa_mcap::{Command, TrajectoryWriter};

use crate::lab::replay::{calibration, fast, trajectory, SEED};

pub(crate) fn faulty(fault: &str) -> SafeRig<MockRig> {
    let mut config = MockConfig::paper(5, SEED);
    config.faults = vec![fault.parse::<ScheduledFault>().unwrap()];
    SafeRig::new(MockRig::new(config).unwrap(), ValveLimits::paper())
}

fn logs(path: &std::path::Path) -> Vec<rispa_mcap::Log> {
    rispa_mcap::read(path).unwrap().log
}

#[test]
fn valve_faults_are_detected_vented_and_stop_the_replay() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.8, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    // Faults at simulated time: 5 s of rest and settle come before the trajectory.
    for (fault, word) in [("leak:0@7.0", "leak"), ("stuck-valve:1@5.5", "stuck")] {
        let out = dir.path().join("f.mcap");
        let mut rig = faulty(fault);
        let report = replay(
            &mut rig,
            &plan,
            Some(calibration()),
            &out,
            &fast(3, ControlMode::OpenLoop),
            &StopRequest::new(),
            None,
        )
        .unwrap();
        let ReplayStatus::Faulted(record) = &report.status else {
            panic!("{fault}: expected a fault, got {:?}", report.status);
        };
        assert!(record.message.contains(word), "{}", record.message);
        assert_eq!(report.repeats_completed, 0);
        assert!(rig.is_vented());
        let log = logs(&out);
        let fault_at = log
            .iter()
            .position(|l| l.name.starts_with("rispa.fault") && l.message.contains(word))
            .unwrap();
        assert!(
            log[fault_at..]
                .iter()
                .any(|l| l.name == "rispa.vent" && l.message.contains("fault")),
            "{fault}"
        );
        assert!(log.iter().any(|l| l.message.starts_with("stop: fault")));
    }
}

#[test]
fn a_sensor_dropout_is_logged_and_closed_loop_falls_back() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.6, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let out = dir.path().join("d.mcap");
    let mut rig = faulty("sensor-dropout:2@8.0");
    let options = fast(1, ControlMode::ClosedLoop(Default::default()));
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
    assert_eq!(report.status, ReplayStatus::Completed);
    assert_eq!(report.faults.len(), 1);
    assert_eq!(report.faults[0].channel, 2);
    let recording = rispa_mcap::read(&out).unwrap();
    assert!(recording
        .log
        .iter()
        .any(|l| l.name == "rispa.fault.spa2" && l.message.contains("falls back to feed-forward")));
    let last = recording.sensors.last().unwrap();
    assert!(!last.data.valid.as_deref().unwrap()[2]);
    assert!(recording
        .log
        .iter()
        .any(|l| l.name == "rispa.vent" && l.message.contains("normal end")));
    // Feed-forward plus the frozen integral still holds the SPA near its target.
    let truth = recording
        .truth
        .iter()
        .rfind(|t| t.data.phase == Some(rispa_mcap::Phase::Trajectory))
        .unwrap();
    assert!(
        (truth.data.occlusion[2] - 0.6).abs() < 0.02,
        "{}",
        truth.data.occlusion[2]
    );
}

#[test]
fn the_final_error_of_a_run_with_a_dropout_is_its_recordings() {
    // SPA 2 stops answering during the first repeat's trajectory (it starts
    // at 5 s): its final window ends early there, and the later repeats have
    // no valid measurement of it.
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.6, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let out = dir.path().join("d.mcap");
    let mut rig = faulty("sensor-dropout:2@8.0");
    let report = replay(
        &mut rig,
        &plan,
        Some(calibration()),
        &out,
        &fast(3, ControlMode::OpenLoop),
        &StopRequest::new(),
        None,
    )
    .unwrap();
    assert_eq!(report.status, ReplayStatus::Completed);
    let a = analyze_file(&out, &AnalysisOptions::default()).unwrap();
    assert_eq!(a.repeats, 3);
    assert_eq!(
        a.rows[2].measured.final_occlusion.len(),
        1,
        "{:?}",
        a.rows[2]
    );
    assert_eq!(
        a.rows[1].measured.final_occlusion.len(),
        3,
        "{:?}",
        a.rows[1]
    );
    assert_eq!(report.median_abs_error, Some(a.median_abs_error));
}

#[test]
fn a_stop_request_vents_and_finishes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.6, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let out = dir.path().join("s.mcap");
    let mut rig = crate::lab::replay::mock(SEED);
    let stop = StopRequest::new();
    let stopper = stop.clone();
    let mut progress = move |p: rispa_lab::replay::ReplayProgress| {
        if p.done == 150 {
            stopper.request(SIGINT);
        }
    };
    let report = replay(
        &mut rig,
        &plan,
        Some(calibration()),
        &out,
        &fast(2, ControlMode::OpenLoop),
        &stop,
        Some(&mut progress),
    )
    .unwrap();
    assert_eq!(report.status, ReplayStatus::Interrupted { signal: SIGINT });
    assert!(rig.is_vented());
    assert_eq!(report.median_abs_error, None);
    let recording = rispa_mcap::read(&out).unwrap();
    assert!(!recording.command.is_empty());
    let vent = recording
        .log
        .iter()
        .rev()
        .find(|l| l.name == "rispa.vent")
        .unwrap();
    assert!(vent.message.contains("SIGINT"), "{}", vent.message);
}

/// A mock rig that counts commands, can panic on a read, and can pretend to be hardware.
struct Probe {
    inner: MockRig,
    commands: Arc<AtomicUsize>,
    panic_on_read: Option<usize>,
    reads: usize,
    hardware: bool,
}

impl Rig for Probe {
    fn n_channels(&self) -> usize {
        self.inner.n_channels()
    }
    fn command_all(&mut self, p: &[f64]) -> Result<()> {
        self.commands.fetch_add(1, Ordering::SeqCst);
        self.inner.command_all(p)
    }
    fn read_all(&mut self) -> Result<RigReading> {
        self.reads += 1;
        if Some(self.reads) == self.panic_on_read {
            panic!("probe: simulated bug in the loop");
        }
        self.inner.read_all()
    }
    fn vent_all(&mut self) -> Result<()> {
        self.inner.vent_all()
    }
    fn identity(&self) -> RigIdentity {
        self.inner.identity()
    }
    fn simulated(&self) -> bool {
        !self.hardware
    }
    fn truth(&self) -> Option<rispa_hw::PlantTruth> {
        self.inner.truth()
    }
}

fn probe(n: usize, seed: u64) -> (SafeRig<Probe>, Arc<AtomicUsize>) {
    let commands = Arc::new(AtomicUsize::new(0));
    let rig = Probe {
        inner: MockRig::new(MockConfig::paper(n, seed)).unwrap(),
        commands: Arc::clone(&commands),
        panic_on_read: None,
        reads: 0,
        hardware: false,
    };
    (SafeRig::new(rig, ValveLimits::paper()), commands)
}

#[test]
fn a_panic_in_the_loop_vents_logs_and_finishes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let plan = ReplayPlan::load(trajectory(dir.path(), 0.6, None)).unwrap();
    let out = dir.path().join("p.mcap");
    let (mut rig, _) = probe(5, SEED);
    rig.inner_mut().panic_on_read = Some(120);
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        replay(
            &mut rig,
            &plan,
            Some(calibration()),
            &out,
            &fast(1, ControlMode::OpenLoop),
            &StopRequest::new(),
            None,
        )
    }));
    assert!(result.is_err(), "the panic is re-raised");
    assert!(rig.is_vented());
    let recording = rispa_mcap::read(&out).unwrap();
    assert!(recording
        .log
        .iter()
        .any(|l| l.name == "rispa.vent" && l.message.contains("panic")));
    assert!(!recording.sensors.is_empty());
}

#[test]
fn bad_input_is_refused_before_any_valve_moves_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.6, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let out = dir.path().join("bad.mcap");
    let check = |rig: &mut SafeRig<Probe>,
                 commands: &AtomicUsize,
                 plan: &ReplayPlan,
                 cal,
                 options: &ReplayOptions,
                 needle: &str| {
        let err = replay(rig, plan, cal, &out, options, &StopRequest::new(), None)
            .unwrap_err()
            .to_string();
        assert!(err.contains(needle), "'{needle}' not in: {err}");
        assert!(!err.contains('\n'));
        assert_eq!(
            commands.load(Ordering::SeqCst),
            0,
            "a valve moved for: {err}"
        );
        assert!(
            !out.exists() && !dir.path().join("bad.mcap.partial").exists(),
            "{err}"
        );
    };
    // Another SPA count.
    let (mut rig, commands) = probe(4, SEED);
    check(
        &mut rig,
        &commands,
        &plan,
        None,
        &fast(1, ControlMode::OpenLoop),
        "has 5 SPAs but the mock rig",
    );
    // Pressures outside the valve range.
    let bad = dir.path().join("over.mcap");
    let mut writer = TrajectoryWriter::create(&bad, 0).unwrap();
    for k in 0..5 {
        let p = if k == 3 { 150.0 } else { 20.0 };
        writer
            .write_command(
                k as f64 * 0.05,
                &Command {
                    pressure_kpa: vec![p; 5],
                    repeat: None,
                    phase: None,
                },
            )
            .unwrap();
    }
    writer.finish().unwrap();
    let (mut rig, commands) = probe(5, SEED);
    let over = ReplayPlan::load(&bad).unwrap();
    check(
        &mut rig,
        &commands,
        &over,
        None,
        &fast(1, ControlMode::OpenLoop),
        "150.0 kPa, outside the valve range -80 … 140 kPa",
    );
    // A calibration of another rig.
    let (mut rig, commands) = probe(5, SEED + 1);
    check(
        &mut rig,
        &commands,
        &plan,
        Some(calibration()),
        &fast(1, ControlMode::OpenLoop),
        "the calibration is for the mock rig 'mock' (seed=7)",
    );
    // Closed loop without a calibration.
    let (mut rig, commands) = probe(5, SEED);
    check(
        &mut rig,
        &commands,
        &plan,
        None,
        &fast(1, ControlMode::ClosedLoop(Default::default())),
        "closed loop needs a calibration",
    );
    // As fast as possible on hardware.
    let (mut rig, commands) = probe(5, SEED);
    rig.inner_mut().hardware = true;
    check(
        &mut rig,
        &commands,
        &plan,
        None,
        &fast(1, ControlMode::OpenLoop),
        "`speed` = max is allowed on the mock rig only",
    );
    // Zero repeats.
    let (mut rig, commands) = probe(5, SEED);
    check(
        &mut rig,
        &commands,
        &plan,
        None,
        &ReplayOptions {
            passes: Passes {
                repeats: 0,
                ..Passes::default()
            },
            pacing: Pacing::AsFastAsPossible,
            ..ReplayOptions::default()
        },
        "`repeats` = 0 is not allowed: give 1 … 10000",
    );
    // Truncated and foreign files are refused by the reader.
    let bytes = std::fs::read(&traj).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert!(ReplayPlan::load(&cut)
        .unwrap_err()
        .to_string()
        .contains("truncated"));
    let foreign = dir.path().join("foreign.mcap");
    std::fs::write(&foreign, b"not an mcap file at all").unwrap();
    assert!(ReplayPlan::load(&foreign)
        .unwrap_err()
        .to_string()
        .contains("not an MCAP file"));
    // A rig recording is not a trajectory.
    let recorded = dir.path().join("rec.mcap");
    crate::lab::replay::run(&traj, &recorded, None, &fast(1, ControlMode::OpenLoop));
    assert!(ReplayPlan::load(&recorded)
        .unwrap_err()
        .to_string()
        .contains("rig recording"));
}
