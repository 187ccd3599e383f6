//! Inputs are never outputs, a failed calibration keeps the last good pair,
//! and no special file blocks a step (issue 26, items 1 to 3), through the
//! ops requests both front ends build.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use rispa::core::scenario::Scenario;
use rispa::hw::pacing::{StopRequest, SIGINT};
use rispa::hw::{MockConfig, RigSpec};
use rispa::lab::replay::Passes;
use rispa::lab::staircase::CalibrationOptions;
use rispa::mcap::provenance::Invocation;
use rispa::ops::inputs::ParamsInput;
use rispa::ops::{
    Calibrate, Context, Destination, Generate, Identify, Replay, ScenarioInput, Status, Step,
};

/// Runs `f` on its own thread and fails if it takes longer than `secs` (a
/// hang fails the test instead of hanging it).
fn within<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (send, receive) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = send.send(f());
    });
    receive
        .recv_timeout(Duration::from_secs(secs))
        .expect("the step blocked")
}

fn context() -> Context<'static> {
    Context::new(Invocation::library())
}

fn mkfifo(path: &Path) {
    let made = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(made.success());
}

/// A symbolic and a hard link to `input`, beside it.
fn links(dir: &Path, input: &Path, name: &str) -> [PathBuf; 2] {
    let soft = dir.join(format!("soft-{name}"));
    std::os::unix::fs::symlink(input, &soft).unwrap();
    let hard = dir.join(format!("hard-{name}"));
    std::fs::hard_link(input, &hard).unwrap();
    [soft, hard]
}

const TARGETS: &str = "time_secs,spa0,spa1\n0,0.2,0.2\n1,0.5,0.4\n";

fn targets_request(targets: &Path, output: &Path) -> Generate {
    let mut request = Generate::new(
        Scenario::Symmetric { occlusion: 0.5 },
        Destination::File(output.to_path_buf()),
    );
    request.scenario = ScenarioInput::Targets(targets.to_path_buf());
    request.simulation.duration_secs = Some(1.0);
    request
}

/// Fast staircase options (12 steps of 1 s).
fn quick_staircase() -> CalibrationOptions {
    CalibrationOptions {
        pressure_min_pa: -80e3,
        pressure_max_pa: 140e3,
        step_pa: 20e3,
        step_secs: 1.0,
        sample_at_secs: 0.9,
        rate_hz: 40.0,
        ..CalibrationOptions::default()
    }
}

fn calibrate_request(output: &Path, faults: &str) -> Calibrate {
    let mut mock = MockConfig::paper(2, 9);
    mock.faults = faults
        .split(',')
        .filter(|f| !f.is_empty())
        .map(|f| f.parse().unwrap())
        .collect();
    Calibrate {
        output: output.to_path_buf(),
        rig: RigSpec::mock(mock),
        options: quick_staircase(),
    }
}

fn refused_naming(error: impl std::fmt::Display, output: &Path, input: &Path) {
    let text = error.to_string();
    assert!(!text.contains('\n'), "{text}");
    assert!(text.contains(&output.display().to_string()), "{text}");
    assert!(text.contains(&input.display().to_string()), "{text}");
    assert!(text.contains("another name"), "{text}");
}

#[test]
fn generate_refuses_to_write_over_its_targets_params_or_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let targets = dir.path().join("t.csv");
    std::fs::write(&targets, TARGETS).unwrap();
    // The very path, and both kinds of link.
    let mut outputs = vec![targets.clone()];
    outputs.extend(links(dir.path(), &targets, "t.csv"));
    for output in &outputs {
        let err = targets_request(&targets, output)
            .run(&mut context())
            .unwrap_err();
        refused_naming(err, output, &targets);
        assert_eq!(std::fs::read_to_string(&targets).unwrap(), TARGETS);
    }
    let params = dir.path().join("p.toml");
    std::fs::write(&params, "[lqr]\n").unwrap();
    for output in links(dir.path(), &params, "p.toml") {
        let mut request = targets_request(&targets, &output);
        request.scenario = ScenarioInput::Given(Scenario::Symmetric { occlusion: 0.5 });
        request.params = ParamsInput::File(params.clone());
        refused_naming(request.run(&mut context()).unwrap_err(), &output, &params);
        assert_eq!(std::fs::read_to_string(&params).unwrap(), "[lqr]\n");
    }
    // A good calibration, then generate pointed at it.
    let calibration = dir.path().join("cal.json");
    calibrate_request(&calibration, "")
        .run(&mut context())
        .unwrap();
    let before = std::fs::read(&calibration).unwrap();
    for output in links(dir.path(), &calibration, "cal.json") {
        let mut request = targets_request(&targets, &output);
        request.calibration = Some(calibration.clone());
        refused_naming(
            request.run(&mut context()).unwrap_err(),
            &output,
            &calibration,
        );
        assert_eq!(std::fs::read(&calibration).unwrap(), before);
    }
    // The output's temporary as an input is refused as well.
    let partial = dir.path().join("x.mcap.partial");
    std::fs::write(&partial, TARGETS).unwrap();
    let err = targets_request(&partial, &dir.path().join("x.mcap"))
        .run(&mut context())
        .unwrap_err();
    assert!(err.to_string().contains("its temporary"), "{err}");
    // A different file is fine.
    let fine = dir.path().join("fine.mcap");
    targets_request(&targets, &fine)
        .run(&mut context())
        .unwrap();
    assert!(fine.is_file());
}

#[test]
fn replay_calibrate_and_identify_refuse_their_inputs_as_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let targets = dir.path().join("t.csv");
    std::fs::write(&targets, TARGETS).unwrap();
    let trajectory = dir.path().join("traj.mcap");
    targets_request(&targets, &trajectory)
        .run(&mut context())
        .unwrap();
    let calibration = dir.path().join("cal.json");
    calibrate_request(&calibration, "")
        .run(&mut context())
        .unwrap();
    let twin = dir.path().join("twin.toml");
    std::fs::write(&twin, "# a twin\n").unwrap();
    let replay = |output: &Path| {
        let mut request = Replay::new(
            trajectory.clone(),
            output.to_path_buf(),
            RigSpec::mock(MockConfig::paper(2, 9)),
        );
        request.calibration = Some(calibration.clone());
        request.rig.config_path = Some(twin.clone());
        request.passes = Passes::default();
        request
            .run(&mut context())
            .map(|_| ())
            .map_err(|e| e.to_string())
    };
    for input in [&trajectory, &calibration, &twin] {
        let before = std::fs::read(input).unwrap();
        for output in links(
            dir.path(),
            input,
            &format!("r-{}", input.file_name().unwrap().to_string_lossy()),
        ) {
            refused_naming(replay(&output).unwrap_err(), &output, input);
            assert_eq!(&std::fs::read(input).unwrap(), &before);
        }
    }
    // calibrate: the JSON or its staircase at the rig configuration.
    let before = std::fs::read(&twin).unwrap();
    let [soft, hard] = links(dir.path(), &twin, "c.json");
    for output in [&soft, &hard] {
        let mut request = calibrate_request(output, "");
        request.rig.config_path = Some(twin.clone());
        refused_naming(request.run(&mut context()).unwrap_err(), output, &twin);
    }
    let staircase_link = dir.path().join("c2.staircase.mcap");
    std::os::unix::fs::symlink(&twin, &staircase_link).unwrap();
    let mut request = calibrate_request(&dir.path().join("c2.json"), "");
    request.rig.config_path = Some(twin.clone());
    let err = request.run(&mut context()).unwrap_err();
    assert!(err.to_string().contains("its staircase"), "{err}");
    assert_eq!(std::fs::read(&twin).unwrap(), before);
    // identify: a parameter file over one of its recordings.
    let recording = dir.path().join("cal.staircase.mcap");
    let before = std::fs::read(&recording).unwrap();
    for output in links(dir.path(), &recording, "id.toml") {
        let request = Identify {
            recordings: vec![recording.clone()],
            output: Some(output.clone()),
            options: Default::default(),
        };
        refused_naming(
            request.run(&mut context()).unwrap_err(),
            &output,
            &recording,
        );
        assert_eq!(std::fs::read(&recording).unwrap(), before);
    }
}

/// The files of a directory and their bytes.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn a_faulted_or_interrupted_calibration_keeps_the_last_good_pair() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("cm.json");
    let good = calibrate_request(&output, "").run(&mut context()).unwrap();
    assert_eq!(good.staircase_path, dir.path().join("cm.staircase.mcap"));
    let pair = snapshot(dir.path());
    assert_eq!(
        pair.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
        ["cm.json", "cm.staircase.mcap"]
    );
    let failed = dir.path().join("cm.failed.staircase.mcap");
    // A leak 3 s in.
    let report = calibrate_request(&output, "leak:0@3")
        .run(&mut context())
        .unwrap();
    assert!(matches!(report.status, Status::Faulted { .. }));
    assert_eq!(report.staircase_path, failed);
    assert!(report.path.is_none());
    let after = snapshot(dir.path());
    assert_eq!(
        after.len(),
        3,
        "{:?}",
        after.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    assert_eq!(&after[1], &pair[0]);
    assert_eq!(&after[2], &pair[1]);
    let kept = rispa::mcap::read(&failed).unwrap();
    assert!(!kept.sensors.is_empty());
    // Stopped by a signal before the first tick ends.
    std::fs::remove_file(&failed).unwrap();
    let stop = StopRequest::new();
    stop.request(SIGINT);
    let report = calibrate_request(&output, "")
        .run(&mut context().with_stop(stop))
        .unwrap();
    assert_eq!(report.status, Status::Interrupted { signal: SIGINT });
    assert_eq!(report.staircase_path, failed);
    let after = snapshot(dir.path());
    assert_eq!(&after[1], &pair[0]);
    assert_eq!(&after[2], &pair[1]);
    // A good run again replaces the pair and leaves the failed staircase alone.
    let failed_bytes = std::fs::read(&failed).unwrap();
    let good = calibrate_request(&output, "").run(&mut context()).unwrap();
    assert_eq!(good.path.as_deref(), Some(output.as_path()));
    assert_eq!(std::fs::read(&failed).unwrap(), failed_bytes);
    let text = std::fs::read_to_string(&output).unwrap();
    assert!(text.contains("\"cm.staircase.mcap\""), "{text}");
    assert!(!dir.path().join("cm.running.staircase.mcap").exists());
}

#[test]
fn fifos_and_devices_are_refused_as_inputs_and_as_temporaries_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    within(60, move || {
        let fifo = root.join("f.csv");
        mkfifo(&fifo);
        let out = root.join("out.mcap");
        let err = targets_request(&fifo, &out)
            .run(&mut context())
            .unwrap_err();
        assert!(
            err.to_string().contains("a FIFO, not a regular file"),
            "{err}"
        );
        let mut request = targets_request(&fifo, &out);
        request.scenario = ScenarioInput::Given(Scenario::Symmetric { occlusion: 0.5 });
        request.params = ParamsInput::File("/dev/zero".into());
        let err = request.run(&mut context()).unwrap_err();
        assert!(err.to_string().contains("a character device"), "{err}");
        request.params = ParamsInput::Defaults;
        request.calibration = Some(fifo.clone());
        let err = request.run(&mut context()).unwrap_err();
        assert!(err.to_string().contains("a FIFO"), "{err}");
        // replay: the trajectory, the calibration, the rig configuration.
        let replay = |trajectory: &Path, calibration: Option<&Path>, config: Option<&Path>| {
            let mut request = Replay::new(
                trajectory.to_path_buf(),
                root.join("rec.mcap"),
                RigSpec::mock(MockConfig::paper(2, 9)),
            );
            request.calibration = calibration.map(Path::to_path_buf);
            request.rig.config_path = config.map(Path::to_path_buf);
            request.run(&mut context()).unwrap_err().to_string()
        };
        assert!(replay(&fifo, None, None).contains("a FIFO"));
        assert!(replay(Path::new("/dev/zero"), None, None).contains("a character device"));
        let trajectory = root.join("traj.mcap");
        let mut request = targets_request(&root.join("none.csv"), &trajectory);
        request.scenario = ScenarioInput::Given(Scenario::Symmetric { occlusion: 0.5 });
        request.simulation.duration_secs = Some(0.5);
        request.run(&mut context()).unwrap();
        assert!(replay(&trajectory, Some(&fifo), None).contains("a FIFO"));
        assert!(replay(&trajectory, None, Some(&fifo)).contains("a FIFO"));
        let mut request = calibrate_request(&root.join("c.json"), "");
        request.rig.config_path = Some(fifo.clone());
        let err = request.run(&mut context()).unwrap_err();
        assert!(err.to_string().contains("a FIFO"), "{err}");
        // A FIFO at the output's temporary: refused in one line, nothing written.
        mkfifo(&root.join("p3.mcap.partial"));
        let mut request = targets_request(&root.join("none.csv"), &root.join("p3.mcap"));
        request.scenario = ScenarioInput::Given(Scenario::Symmetric { occlusion: 0.5 });
        let err = request.run(&mut context()).unwrap_err().to_string();
        assert!(err.contains("is not a regular file"), "{err}");
        assert!(!root.join("p3.mcap").exists());
        mkfifo(&root.join("c3.staircase.mcap.partial"));
        let err = calibrate_request(&root.join("c3.json"), "")
            .run(&mut context())
            .unwrap_err()
            .to_string();
        assert!(err.contains("is not a regular file"), "{err}");
        assert!(!root.join("c3.json").exists());
    });
}
