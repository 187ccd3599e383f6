//! `rispa replay`, `calibrate` and `analyze` at the process boundary, on the mock rig.

// A test spells out its cases in full: the function-length lint is for the library.
#![allow(clippy::too_many_lines)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn rispa(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rispa"))
        .args(args)
        .output()
        .expect("the rispa binary runs")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// A finished test directory with a calibration (seed 3) and trajectories.
struct Lab {
    dir: tempfile::TempDir,
}

impl Lab {
    fn new() -> Self {
        let lab = Self {
            dir: tempfile::tempdir().unwrap(),
        };
        let out = rispa(&[
            "calibrate",
            "--rig",
            "mock",
            "--seed",
            "3",
            "--speed",
            "max",
            "-o",
            s(&lab.path("cal.json")),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        lab
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn generate(&self, occlusion: &str, name: &str, extra: &[&str]) -> PathBuf {
        let path = self.path(name);
        let mut args = vec![
            "generate",
            "symmetric",
            "--occlusion",
            occlusion,
            "-o",
            s(&path),
        ];
        args.extend_from_slice(extra);
        let out = rispa(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        path
    }
}

fn analyze_json(file: &Path) -> serde_json::Value {
    let out = rispa(&["analyze", s(file), "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn calibrate_generate_replay_analyze() {
    let lab = Lab::new();
    let cal = lab.path("cal.json");
    assert!(lab.path("cal.staircase.mcap").exists());
    let text = std::fs::read_to_string(&cal).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["format"], "rispa.calibration");
    assert_eq!(json["rig"]["instance"], "seed=3");
    assert_eq!(json["points"].as_array().unwrap().len(), 45);
    // Generate with the calibrated feed-forward, replay open loop twice.
    let traj = lab.generate("0.4", "c40.mcap", &["--calibration", s(&cal)]);
    let meta = rispa_mcap::read(&traj).unwrap();
    assert!(meta
        .attachments
        .iter()
        .any(|a| a.name == "calibration.json"));
    let run = lab.path("run.mcap");
    let out = rispa(&[
        "replay",
        s(&traj),
        "--rig",
        "mock",
        "--seed",
        "3",
        "--speed",
        "max",
        "--repeats",
        "2",
        "--calibration",
        s(&cal),
        "-o",
        s(&run),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("wrote"), "{}", stderr(&out));
    let analysis = analyze_json(&run);
    assert_eq!(analysis["repeats"], 2);
    // The twin refolds its bellows from repeat to repeat: at 40 % (where they
    // unfold) the repeats scatter by several per cent, as the paper's did
    // (8 %), so one calibration holds the median within a few per cent, not 1 %.
    assert!(
        analysis["median_abs_error"].as_f64().unwrap() <= 0.05,
        "{analysis}"
    );
    assert_eq!(analysis["nonlinear"], true);
    // The table itself names the region.
    let table = rispa(&["analyze", s(&run)]);
    let table = String::from_utf8_lossy(&table.stdout);
    assert!(
        table.contains("NONLINEAR") && table.contains("median |error|"),
        "{table}"
    );
    // Closed loop on the linear model's trajectory.
    let lin = lab.generate("0.6", "s60.mcap", &[]);
    let closed = lab.path("closed.mcap");
    let out = rispa(&[
        "replay",
        s(&lin),
        "--rig",
        "mock",
        "--seed",
        "3",
        "--speed",
        "max",
        "--repeats",
        "2",
        "--closed-loop",
        "--calibration",
        s(&cal),
        "-o",
        s(&closed),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let analysis = analyze_json(&closed);
    assert!(
        analysis["median_abs_error"].as_f64().unwrap() <= 0.01,
        "{analysis}"
    );
    assert_eq!(analysis["control"], "closed_loop");
}

/// Asserts a failure with one error line, no panic, and no output file (finished or partial).
fn assert_clean_failure(output: &Output, file: &Path, needle: &str) {
    let text = stderr(output);
    assert_eq!(
        output.status.code(),
        Some(1),
        "exit code for {needle}: {text}"
    );
    assert_eq!(text.lines().count(), 1, "one line expected: {text}");
    assert!(text.starts_with("error: "), "{text}");
    assert!(text.contains(needle), "'{needle}' not in: {text}");
    assert!(!text.contains("panicked"), "{text}");
    assert!(!file.exists(), "{} was left behind", file.display());
    assert!(!PathBuf::from(format!("{}.partial", file.display())).exists());
}

/// As [`assert_clean_failure`], for clap's command-line errors: exit 2.
fn assert_usage_failure(output: &Output, file: &Path, needle: &str) {
    let text = stderr(output);
    assert_eq!(
        output.status.code(),
        Some(2),
        "exit code for {needle}: {text}"
    );
    assert_eq!(text.lines().count(), 1, "one line expected: {text}");
    assert!(
        text.starts_with("error: ") && text.contains(needle),
        "{text}"
    );
    assert!(!file.exists(), "{} was left behind", file.display());
}

#[test]
fn bad_inputs_fail_in_one_line_before_anything_moves() {
    let lab = Lab::new();
    let cal = lab.path("cal.json");
    let traj = lab.generate("0.6", "s60.mcap", &[]);
    let out = lab.path("bad.mcap");
    let replay = |extra: &[&str], input: &Path| {
        let mut args = vec!["replay", s(input), "-o", s(&out), "--speed", "max"];
        args.extend_from_slice(extra);
        rispa(&args)
    };
    // Closed choices are clap value enums: a bad one is a command-line error (exit 2), one line.
    assert_usage_failure(
        &replay(&["--rig", "robot"], &traj),
        &out,
        "unknown rig 'robot': allowed are mock",
    );
    #[cfg(not(feature = "linux"))]
    assert_clean_failure(
        &rispa(&[
            "replay",
            s(&traj),
            "-o",
            s(&out),
            "--rig",
            "i2c",
            "--rig-config",
            "rig.toml",
        ]),
        &out,
        "the linux feature",
    );
    assert_usage_failure(
        &replay(&["--rig", "i2c", "--rig-config", "rig.toml"], &traj),
        &out,
        "--speed max is allowed on the mock rig only",
    );
    assert_clean_failure(
        &replay(&["--rig", "mock", "--spas", "4"], &traj),
        &out,
        "has 5 SPAs but the mock rig",
    );
    assert_clean_failure(
        &replay(
            &["--rig", "mock", "--seed", "4", "--calibration", s(&cal)],
            &traj,
        ),
        &out,
        "the calibration is for the mock rig 'mock' (seed=3)",
    );
    assert_clean_failure(
        &replay(&["--rig", "mock", "--closed-loop"], &traj),
        &out,
        "closed loop needs a calibration",
    );
    assert_usage_failure(
        &replay(&["--rig", "mock", "--fault", "melt:1@2"], &traj),
        &out,
        "KIND:CHANNEL@SECS",
    );
    assert_usage_failure(
        &rispa(&[
            "replay",
            s(&traj),
            "-o",
            s(&out),
            "--rig",
            "mock",
            "--speed",
            "3",
        ]),
        &out,
        "--speed 3 is not allowed",
    );
}

#[test]
fn bad_files_fail_in_one_line_before_anything_moves() {
    let lab = Lab::new();
    let cal = lab.path("cal.json");
    let traj = lab.generate("0.6", "s60.mcap", &[]);
    let out = lab.path("bad.mcap");
    let replay = |extra: &[&str], input: &Path| {
        let mut args = vec!["replay", s(input), "-o", s(&out), "--speed", "max"];
        args.extend_from_slice(extra);
        rispa(&args)
    };
    // Truncated, foreign and out-of-range trajectories.
    let bytes = std::fs::read(&traj).unwrap();
    let cut = lab.path("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert_clean_failure(&replay(&["--rig", "mock"], &cut), &out, "truncated");
    let foreign = lab.path("notes.mcap");
    std::fs::write(&foreign, "just some text").unwrap();
    assert_clean_failure(
        &replay(&["--rig", "mock"], &foreign),
        &out,
        "not an MCAP file",
    );
    let over = lab.path("over.mcap");
    let mut writer = rispa_mcap::TrajectoryWriter::create(&over, 0).unwrap();
    for k in 0..10 {
        let p = if k == 6 { -95.0 } else { 10.0 };
        writer
            .write_command(
                k as f64 * 0.05,
                &rispa_mcap::Command {
                    pressure_kpa: vec![p; 5],
                    repeat: None,
                    phase: None,
                },
            )
            .unwrap();
    }
    writer.finish().unwrap();
    assert_clean_failure(
        &replay(&["--rig", "mock"], &over),
        &out,
        "-95.0 kPa, outside the valve range",
    );
    // A calibration file that is not one.
    assert_clean_failure(
        &replay(&["--rig", "mock", "--calibration", s(&traj)], &traj),
        &out,
        "calibration file",
    );
    // Calibrate and generate refuse bad input too.
    let cal_out = lab.path("other.json");
    assert_usage_failure(
        &rispa(&["calibrate", "--rig", "nope", "-o", s(&cal_out)]),
        &cal_out,
        "unknown rig 'nope'",
    );
    let gen_out = lab.path("gen.mcap");
    assert_clean_failure(
        &rispa(&[
            "generate",
            "symmetric",
            "--occlusion",
            "0.6",
            "--spas",
            "4",
            "--calibration",
            s(&cal),
            "-o",
            s(&gen_out),
        ]),
        &gen_out,
        "the ring has 4 SPAs",
    );
    assert_clean_failure(
        &rispa(&["analyze", s(&foreign)]),
        &lab.path("none"),
        "not an MCAP file",
    );
}

#[test]
fn a_detected_fault_exits_3_with_the_recording_kept() {
    let lab = Lab::new();
    let traj = lab.generate("0.8", "s80.mcap", &[]);
    let run = lab.path("fault.mcap");
    let out = rispa(&[
        "replay",
        s(&traj),
        "--rig",
        "mock",
        "--seed",
        "3",
        "--speed",
        "max",
        "--calibration",
        s(&lab.path("cal.json")),
        "--fault",
        "leak:0@7.0",
        "-o",
        s(&run),
    ]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(stderr(&out).contains("leak"), "{}", stderr(&out));
    let recording = rispa_mcap::read(&run).unwrap();
    assert!(recording.log.iter().any(|l| l.name == "rispa.fault.spa0"));
    assert!(recording.log.iter().any(|l| l.name == "rispa.vent"));
}

/// A delay in `[low_ms, high_ms)` from the clock: each run signals at a
/// different point (rest, settle, trajectory), printed so a failure can be
/// replayed.
fn random_delay(low_ms: u64, high_ms: u64) -> Duration {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let ms = low_ms + u64::from(nanos) % (high_ms - low_ms);
    eprintln!("signalling after {ms} ms");
    Duration::from_millis(ms)
}

/// Starts `rispa ARGS -o OUT` (a real-time rig run), signals it `after`
/// its file exists, and returns its output.
fn interrupt(args: &[&str], out: &Path, signal: &str, after: Duration) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_rispa"))
        .args(args)
        .args(["-o", s(out)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    let started = |dir: &Path| {
        std::fs::read_dir(dir).unwrap().any(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".partial")
        })
    };
    let dir = out.parent().unwrap();
    while !started(dir) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(started(dir), "the run never started");
    std::thread::sleep(after);
    let status = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    child.wait_with_output().unwrap()
}

/// What every stop must leave: the exit code 128 + the signal, a finished
/// recording whose last vent names the signal, the vent check passed and
/// recorded (phase `release`), and the stop line.
fn assert_stopped_by(output: &Output, recording: &Path, signal: &str, code: i32) {
    let text = stderr(output);
    assert_eq!(output.status.code(), Some(code), "{signal}: {text}");
    assert!(text.contains(&format!("interrupted by {signal}")), "{text}");
    assert!(!text.contains("vent FAILED"), "{text}");
    let recording = rispa_mcap::read(recording).unwrap();
    let vent = recording
        .log
        .iter()
        .rev()
        .find(|l| l.name == "rispa.vent")
        .unwrap();
    assert!(vent.message.contains(signal), "{}", vent.message);
    assert!(
        recording
            .log
            .iter()
            .any(|l| l.name == "rispa.safety" && l.message.starts_with("vent check: every channel")),
        "{signal}: no vent check in the log"
    );
    assert!(recording.log.iter().any(|l| l
        .message
        .starts_with(&format!("stop: interrupted by {signal}"))));
    let released = recording
        .sensors
        .iter()
        .filter(|m| m.data.phase == Some(rispa_mcap::Phase::Release))
        .count();
    assert!(released > 0, "{signal}: the vent check was not recorded");
}

#[test]
fn every_stop_signal_at_a_random_time_vents_checks_and_exits_128_plus_it() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("s60.mcap");
    let out = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.6",
        "-o",
        s(&traj),
    ]);
    assert!(out.status.success());
    // SIGHUP is what an SSH session that drops sends; SIGQUIT is Ctrl-\.
    for (signal, name, code) in [
        ("-HUP", "SIGHUP", 129),
        ("-INT", "SIGINT", 130),
        ("-QUIT", "SIGQUIT", 131),
        ("-TERM", "SIGTERM", 143),
    ] {
        let run_dir = tempfile::tempdir_in(dir.path()).unwrap();
        let run = run_dir.path().join("rt.mcap");
        let args = [
            "replay",
            s(&traj),
            "--rig",
            "mock",
            "--speed",
            "1",
            "--repeats",
            "3",
            "--rest-secs",
            "1",
            "--settle-secs",
            "1",
        ];
        let output = interrupt(&args, &run, signal, random_delay(100, 6000));
        assert_stopped_by(&output, &run, name, code);
    }
}

#[test]
fn a_signal_during_calibration_vents_checks_and_keeps_the_staircase() {
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("c.json");
    let args = ["calibrate", "--rig", "mock", "--speed", "1"];
    let output = interrupt(&args, &cal, "-HUP", random_delay(100, 3000));
    assert!(!cal.exists(), "a calibration from half a staircase");
    assert_stopped_by(
        &output,
        &dir.path().join("c.failed.staircase.mcap"),
        "SIGHUP",
        129,
    );
}

#[test]
fn a_dac_that_stops_answering_fails_the_vent_in_one_line_naming_its_channel() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("s80.mcap");
    assert!(rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.8",
        "-o",
        s(&traj)
    ])
    .status
    .success());
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../rispa-hw/rig.example.toml");
    let run = dir.path().join("nack.mcap");
    // The DAC of channel 2 (mux 0x70 port 2, 0x62) stops answering in the
    // trajectory, holding its last code: the vent cannot reach it.
    let at = 5.5 + random_delay(0, 9000).as_secs_f64();
    let fault = format!("nack:0x70.2/0x62@{at:.2}");
    let out = rispa(&[
        "replay",
        s(&traj),
        "--rig",
        "i2c-sim",
        "--rig-config",
        config,
        "--speed",
        "max",
        "--fault",
        &fault,
        "-o",
        s(&run),
    ]);
    let text = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{fault}: {text}");
    // One error line, the last; the drivers' records before it are warnings.
    let errors: Vec<&str> = text.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{text}");
    assert!(
        text.lines()
            .all(|l| l.starts_with("error:") || l.starts_with("warning:")),
        "{text}"
    );
    let text = text.lines().last().unwrap();
    assert!(text.starts_with("error: vent FAILED: SPA 2 at "), "{text}");
    assert!(
        !text.contains("SPA 0") && !text.contains("SPA 4 at"),
        "{text}"
    );
    assert!(!text.contains("vented and"), "{text}");
    // The recording is finished and says the same.
    let recording = rispa_mcap::read(&run).unwrap();
    assert!(recording
        .log
        .iter()
        .any(|l| l.name == "rispa.safety" && l.message.starts_with("vent FAILED: SPA 2")));
}

#[test]
fn the_twin_template_and_identify_at_the_process_boundary() {
    let dir = tempfile::tempdir().unwrap();
    // The template parses back as a twin: run the mock on it.
    let template = rispa(&["rig", "template", "mock"]);
    assert!(template.status.success(), "{}", stderr(&template));
    let text = String::from_utf8_lossy(&template.stdout).into_owned();
    assert!(text.contains("[plant]") && text.contains("knee_pressure_std_pa"));
    let twin = dir.path().join("twin.toml");
    std::fs::write(
        &twin,
        text.replace("stiffness_scale = 1.0", "stiffness_scale = 1.3"),
    )
    .unwrap();
    let cal = dir.path().join("cal.json");
    let calibrate = |twin: &Path| {
        rispa(&[
            "calibrate",
            "--rig",
            "mock",
            "--rig-config",
            s(twin),
            "--speed",
            "max",
            "--step-kpa",
            "20",
            "-o",
            s(&cal),
        ])
    };
    let out = calibrate(&twin);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("twin="), "{}", stderr(&out));
    // A bad key: one line naming it and its line, exit 1.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[plant]\nstifness_scale = 2\n").unwrap();
    let out = calibrate(&bad);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(
        err.contains("stifness_scale") && err.contains("line 2"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    // identify the staircase: a parameter file generate takes.
    let model = dir.path().join("model.toml");
    let staircase = dir.path().join("cal.staircase.mcap");
    let out = rispa(&["identify", s(&staircase), "-o", s(&model)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let table = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        table.contains("static gain") && table.contains("fixed: mass_kg"),
        "{table}"
    );
    let json = rispa(&["identify", s(&staircase), "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let gain = report["spas"][0]["static_gain_per_kpa"]["value"]
        .as_f64()
        .unwrap();
    assert!((gain / (0.004 / 1.3) - 1.0).abs() < 0.15, "{gain}");
    let traj = dir.path().join("t.mcap");
    let out = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.6",
        "--params",
        s(&model),
        "-o",
        s(&traj),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    // identify refuses a trajectory (no sensors) in one line.
    let out = rispa(&["identify", s(&traj)]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("no /rispa/sensors"),
        "{}",
        stderr(&out)
    );
}

/// The overlap guard: one line naming the largest safe occlusion; --allow-overlap lets it through.
#[test]
fn the_overlap_guard_at_the_process_boundary() {
    let dir = tempfile::tempdir().unwrap();
    let closed = dir.path().join("c.mcap");
    let out = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "1.0",
        "-o",
        s(&closed),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("up to 80.3 %") && !closed.exists(),
        "{}",
        stderr(&out)
    );
    let out = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.8",
        "--spas",
        "20",
        "-o",
        s(&closed),
    ]);
    assert!(stderr(&out).contains("at most 0.258"), "{}", stderr(&out));
    let out = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.8",
        "--spas",
        "20",
        "--allow-overlap",
        "-o",
        s(&closed),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = rispa(&[
        "generate",
        "asymmetric",
        "--occlusion",
        "1.0,0.8,0.8,0.8,0.8",
        "-o",
        s(&closed),
    ]);
    assert!(
        out.status.success(),
        "the paper's full closure: {}",
        stderr(&out)
    );
}

#[test]
fn a_faulty_rig_calibrates_to_exit_3_and_no_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("c.json");
    let out = rispa(&[
        "calibrate",
        "--rig",
        "mock",
        "--speed",
        "max",
        "--fault",
        "stuck-valve:0@10",
        "-o",
        s(&cal),
    ]);
    let text = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{text}");
    assert!(
        text.contains("channel 0") || text.contains("SPA 0"),
        "{text}"
    );
    assert!(!cal.exists(), "a calibration was written from a faulty rig");
    // The staircase up to the fault is kept, under its failed name, and says what happened.
    let staircase = rispa_mcap::read(dir.path().join("c.failed.staircase.mcap")).unwrap();
    assert!(staircase.log.iter().any(|l| l.name == "rispa.vent"));
    assert!(staircase.log.iter().any(|l| l.message.contains("fault")));
}

#[test]
fn staircase_bounds_and_fault_times_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("c.json");
    let calibrate = |extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            "--rig",
            "mock",
            "--speed",
            "max",
            "-o",
            s(&cal),
        ];
        args.extend_from_slice(extra);
        rispa(&args)
    };
    // The staircase's bounds are the request's (exit 1); a fault that does
    // not parse is the command line's (exit 2).
    for (extra, needle, usage) in [
        (&["--step-secs", "1e9"][..], "at most 600 s", false),
        (&["--step-secs", "0.01"][..], "two periods", false),
        (
            &["--step-kpa", "0.001"][..],
            "steps; give between 2 and 10000",
            false,
        ),
        (
            &["--step-secs", "500", "--step-kpa", "1"][..],
            "24 h",
            false,
        ),
        (&["--fault", "leak:0@-1"][..], "fault time", true),
        (&["--fault", "leak:0@nan"][..], "fault time", true),
        (&["--fault", "leak:x@1"][..], "fault channel", true),
    ] {
        if usage {
            assert_usage_failure(&calibrate(extra), &cal, needle);
        } else {
            assert_clean_failure(&calibrate(extra), &cal, needle);
        }
        for name in [
            "c.staircase.mcap",
            "c.failed.staircase.mcap",
            "c.running.staircase.mcap",
        ] {
            assert!(!dir.path().join(name).exists(), "{name}: {extra:?}");
        }
    }
}

#[test]
fn recover_restores_a_cut_recording() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("t.mcap");
    let out = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.6",
        "-o",
        s(&traj),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let bytes = std::fs::read(&traj).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let info = rispa(&["info", s(&cut)]);
    assert_eq!(info.status.code(), Some(1));
    assert!(stderr(&info).contains("rispa recover"), "{}", stderr(&info));
    let fixed = dir.path().join("fixed.mcap");
    let out = rispa(&["recover", s(&cut), "-o", s(&fixed), "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["was_complete"], false);
    let whole = rispa_mcap::read(&traj).unwrap();
    let recovered = rispa_mcap::read(&fixed).unwrap();
    let restored = report["messages"].as_u64().unwrap();
    let total: u64 = whole.topic_counts.values().sum();
    assert!(restored > 0 && restored < total, "{restored} of {total}");
    assert_eq!(recovered.metadata, whole.metadata);
    // A whole file recovers to itself; junk is refused in one line with no output.
    let again = dir.path().join("again.mcap");
    let out = rispa(&["recover", s(&traj), "-o", s(&again), "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["was_complete"], true);
    assert_eq!(report["messages"].as_u64().unwrap(), total);
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap").unwrap();
    let none = dir.path().join("none.mcap");
    assert_clean_failure(
        &rispa(&["recover", s(&junk), "-o", s(&none)]),
        &none,
        "junk.mcap",
    );
}

#[test]
fn a_mock_rig_without_spas_takes_the_trajectorys_count_and_with_spas_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("three.mcap");
    let out = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.6",
        "--spas",
        "3",
        // Longer than analyze's final window (1 s), which must leave out the start.
        "--duration-secs",
        "2",
        "-o",
        s(&traj),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let run = dir.path().join("run.mcap");
    let replay = |extra: &[&str]| {
        let mut args = vec!["replay", s(&traj), "-o", s(&run), "--rig", "mock"];
        args.extend_from_slice(&["--speed", "max", "--rest-secs", "0", "--settle-secs", "0"]);
        args.extend_from_slice(extra);
        rispa(&args)
    };
    let out = replay(&[]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(analyze_json(&run)["n_spas"], 3);
    let out = replay(&["--spas", "5"]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("has 3 SPAs but the mock rig"),
        "{}",
        stderr(&out)
    );
}

/// A free TCP port on the loopback (bound, read and released: another
/// process could take it in between, which would fail the test loudly).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `replay --live` serves the run while it records: a Foxglove WebSocket
/// client (protocol v1) gets the server's info and every topic advertised,
/// subscribes to the scene and the sensors, and receives both as the file
/// gets them; the run ends as it would without a viewer.
#[test]
fn a_foxglove_client_receives_the_live_scene_during_a_replay() {
    use tungstenite::client::IntoClientRequest;
    use tungstenite::http::HeaderValue;
    use tungstenite::Message;

    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("s60.mcap");
    assert!(rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.6",
        "--duration-secs",
        "4",
        "-o",
        s(&traj),
    ])
    .status
    .success());
    let run = dir.path().join("live.mcap");
    let addr = format!("127.0.0.1:{}", free_port());
    let child = Command::new(env!("CARGO_BIN_EXE_rispa"))
        .args([
            "replay",
            s(&traj),
            "--rig",
            "mock",
            "--speed",
            "1",
            "--rest-secs",
            "0.5",
            "--settle-secs",
            "0.5",
            "--live",
            &addr,
            "-o",
            s(&run),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let stream = loop {
        match std::net::TcpStream::connect(&addr) {
            Ok(stream) => break stream,
            Err(e) if Instant::now() < deadline => {
                let _ = e;
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("the live view never answered on {addr}: {e}"),
        }
    };
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static("foxglove.websocket.v1"),
    );
    let (mut socket, _) = tungstenite::client(request, stream).expect("the WebSocket handshake");
    let mut text = || loop {
        match socket.read().expect("a message from the live view") {
            Message::Text(t) => return serde_json::from_str::<serde_json::Value>(&t).unwrap(),
            Message::Ping(_) | Message::Pong(_) => {}
            other => panic!("expected a JSON op, got {other:?}"),
        }
    };
    assert_eq!(text()["op"], "serverInfo");
    let advertise = text();
    assert_eq!(advertise["op"], "advertise");
    let channel = |topic: &str| {
        advertise["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("{topic} not advertised: {advertise}"))["id"]
            .clone()
    };
    let (scene, sensors) = (channel("/rispa/scene"), channel("/rispa/sensors"));
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 1, "channelId": scene}, {"id": 2, "channelId": sensors}],
    });
    socket.send(Message::text(subscribe.to_string())).unwrap();
    let mut seen = [0usize; 3];
    while seen[1] == 0 || seen[2] < 2 {
        match socket.read().expect("live messages while the replay runs") {
            Message::Binary(frame) => {
                assert_eq!(frame[0], 0x01, "a message-data frame");
                let id = u32::from_le_bytes(frame[1..5].try_into().unwrap()) as usize;
                let body: serde_json::Value = serde_json::from_slice(&frame[13..]).unwrap();
                if id == 2 {
                    assert_eq!(body["pressure_kpa"].as_array().unwrap().len(), 5, "{body}");
                } else {
                    assert!(body.get("entities").is_some(), "a scene update: {body}");
                }
                seen[id] += 1;
            }
            Message::Text(_) | Message::Ping(_) | Message::Pong(_) => {}
            other => panic!("unexpected {other:?}"),
        }
    }
    drop(socket);
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(
        stderr(&output).contains(&format!("live view: ws://{addr}")),
        "{}",
        stderr(&output)
    );
    assert!(rispa_mcap::read(&run).unwrap().sensors.len() > 80);
}

#[test]
fn a_live_address_that_is_taken_is_one_line_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("s60.mcap");
    assert!(rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.6",
        "-o",
        s(&traj)
    ])
    .status
    .success());
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let run = dir.path().join("never.mcap");
    let out = rispa(&[
        "replay",
        s(&traj),
        "--rig",
        "mock",
        "--live",
        &addr,
        "-o",
        s(&run),
    ]);
    let text = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    let errors: Vec<&str> = text.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{text}");
    assert!(
        errors[0].contains(&addr) && errors[0].contains("live view"),
        "{text}"
    );
    assert!(!run.exists() && !dir.path().join("never.mcap.partial").exists());
}

#[test]
fn rig_check_fails_with_exit_1_when_a_tick_does_not_fit_its_period() {
    let dir = tempfile::tempdir().unwrap();
    let example = include_str!("../../rispa-hw/rig.example.toml");
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let fast = write("rig.toml", example);
    let slow = write(
        "rig8.toml",
        &example.replace("data_rate_sps = 860", "data_rate_sps = 8"),
    );
    let check = |config: &Path, extra: &[&str]| {
        let mut args = vec!["rig", "check", "--sim", "--rig-config", s(config)];
        args.extend(extra);
        rispa(&args)
    };
    // At 860 samples/s a tick fits the default 20 Hz.
    let out = check(&fast, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let table = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(table.contains("at 20 Hz, budget 50.00 ms: fits"), "{table}");
    // At 8 samples/s five conversions of 125 ms each do not fit 50 ms: exit 1,
    // the table says so with the tick's time, and stderr is one line.
    let out = check(&slow, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let table = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(table.contains("budget 50.00 ms: does NOT fit"), "{table}");
    let all = stderr(&out);
    // One error line; the start's warnings (this example's DAC mux has no
    // reset line) come before it as warnings.
    assert!(
        all.lines()
            .all(|l| l.starts_with("error:") || l.starts_with("warning:")),
        "{all}"
    );
    let err: String = all.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(
        all.lines().filter(|l| l.starts_with("error:")).count(),
        1,
        "{all}"
    );
    assert!(
        err.starts_with("error: rig check: a tick")
            && err.contains("more than its 50.0 ms budget at 20 Hz"),
        "{err}"
    );
    // A second per tick is enough for it.
    let out = check(&slow, &["--rate-hz", "1"]);
    assert!(out.status.success(), "{}", stderr(&out));
    // A rate out of range: one line naming the flag, exit 1.
    let out = check(&fast, &["--rate-hz", "0"]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(
        err.starts_with("error: --rate-hz 0 is not allowed"),
        "{err}"
    );
    // A sensor that never gets ready fails the check, naming its channel.
    let out = check(&fast, &["--fault", "never-ready:0x70.3/0x13@0"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("channel 3 range sensor"),
        "{}",
        stderr(&out)
    );
}
