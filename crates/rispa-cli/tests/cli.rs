//! The `rispa` binary at the process boundary: exit codes, files written, error text.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rispa(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rispa"))
        .args(args)
        .output()
        .expect("the rispa binary runs")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// Asserts a failed run (exit 1) with one error line, no panic, and no
/// output file (finished or partial).
fn assert_clean_failure(output: &Output, file: &Path, needle: &str) {
    assert_failure(output, file, needle, 1);
}

/// As [`assert_clean_failure`], for a flag's value or flags that do not go
/// together: a usage error, exit 2.
fn assert_usage_failure(output: &Output, file: &Path, needle: &str) {
    assert_failure(output, file, needle, 2);
}

fn assert_failure(output: &Output, file: &Path, needle: &str, code: i32) {
    let text = stderr(output);
    assert_eq!(
        output.status.code(),
        Some(code),
        "exit code for {needle}: {text}"
    );
    assert_eq!(text.lines().count(), 1, "one line expected: {text}");
    assert!(text.starts_with("error: "), "{text}");
    assert!(text.contains(needle), "'{needle}' not in: {text}");
    assert!(
        !text.contains("panicked") && !text.contains("RUST_BACKTRACE"),
        "{text}"
    );
    assert!(!file.exists(), "{} was left behind", file.display());
    let partial = PathBuf::from(format!("{}.partial", file.display()));
    assert!(!partial.exists(), "{} was left behind", partial.display());
}

fn out(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

#[test]
fn generate_then_info_reports_the_settled_step() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "sym80.mcap");
    let output = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "80%",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(file.exists());
    let info = rispa(&["info", file.to_str().unwrap(), "--json"]);
    assert!(info.status.success(), "{}", stderr(&info));
    let report: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let spas = report["spas"].as_array().unwrap();
    assert_eq!(spas.len(), 5);
    for spa in spas {
        let final_occlusion = spa["final_occlusion"].as_f64().unwrap();
        assert!((final_occlusion - 0.8).abs() < 0.005, "{spa}");
        let settling = spa["settling_time_secs"].as_f64().unwrap();
        assert!((2.5..=3.5).contains(&settling), "{spa}");
        assert!(spa["pressure_min_kpa"].as_f64().unwrap() >= -80.0);
        assert!(spa["pressure_max_kpa"].as_f64().unwrap() <= 140.0);
    }
    let topics = report["topics"].as_object().unwrap();
    for topic in [
        "/rispa/reference",
        "/rispa/command",
        "/rispa/state",
        "/rispa/scene",
        "/rispa/log",
    ] {
        assert!(topics.contains_key(topic), "{topic} missing: {report}");
    }
    assert_eq!(topics["/rispa/command"].as_u64(), Some(201));
    let text = rispa(&["info", file.to_str().unwrap()]);
    assert!(text.status.success());
    assert!(stdout(&text).contains("settling"), "{}", stdout(&text));
}

#[test]
fn every_scenario_generates() {
    let dir = tempfile::tempdir().unwrap();
    let targets = out(&dir, "targets.csv");
    std::fs::write(&targets, "time_secs,s0,s1,s2,s3,s4\n0,0.3,0.3,0.3,0.3,0.3\n4,0.7,0.5,0.5,0.5,0.5\n8,0.7,0.5,0.5,0.5,0.5\n").unwrap();
    let cases: Vec<Vec<String>> = vec![
        vec![
            "asymmetric".into(),
            "--occlusion".into(),
            "1.0,0.8,0.8,0.8,0.8".into(),
        ],
        vec![
            "peristaltic".into(),
            "--amplitude".into(),
            "0.6".into(),
            "--frequency-cpm".into(),
            "3".into(),
            "--cycles".into(),
            "2".into(),
        ],
        vec![
            "custom".into(),
            "--targets".into(),
            targets.display().to_string(),
        ],
    ];
    for (k, case) in cases.iter().enumerate() {
        let file = out(&dir, &format!("case{k}.mcap"));
        let mut args: Vec<&str> = vec!["generate"];
        args.extend(case.iter().map(String::as_str));
        args.extend(["-o", file.to_str().unwrap()]);
        let output = rispa(&args);
        assert!(output.status.success(), "{case:?}: {}", stderr(&output));
        assert!(file.exists());
    }
}

#[test]
fn bad_occlusions_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "bad.mcap");
    for (value, needle) in [
        ("1.5", "1.5"),
        ("-0.1", "-0.1"),
        ("abc", "abc"),
        ("NaN", "NaN"),
    ] {
        let output = rispa(&[
            "generate",
            "symmetric",
            "--occlusion",
            value,
            "-o",
            file.to_str().unwrap(),
        ]);
        assert_usage_failure(&output, &file, needle);
        assert!(
            stderr(&output).contains("--occlusion"),
            "{}",
            stderr(&output)
        );
    }
    let output = rispa(&[
        "generate",
        "asymmetric",
        "--occlusion",
        "1.0,0.8",
        "--spas",
        "5",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert_clean_failure(&output, &file, "one per SPA");
}

/// Without `--spas` the shape decides the count, as in Python
/// (`rispa.generate_asymmetric([1, .8, .8, .8])` makes 4 SPAs).
#[test]
fn an_asymmetric_shape_without_spas_has_one_spa_per_occlusion() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "four.mcap");
    let output = rispa(&[
        "generate",
        "asymmetric",
        "--occlusion",
        "1,.8,.8,.8",
        "--duration-secs",
        "1",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let info = rispa(&["info", file.to_str().unwrap(), "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(report["n_spas"], 4, "{report}");
}

#[test]
fn zero_spas_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "bad.mcap");
    let output = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.8",
        "--spas",
        "0",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert_usage_failure(&output, &file, "--spas 0 is not allowed");
}

#[test]
fn bad_parameter_files_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "bad.mcap");
    for (body, needle) in [
        ("[spa]\nmass_kg = nan\n", "spa[0].mass_kg"),
        ("[spa]\nmass_kg = -0.02\n", "spa[0].mass_kg"),
        (
            "[[spa_override]]\nindex = 2\nstiffness_n_per_m = -5.0\n",
            "spa[2].stiffness_n_per_m",
        ),
        ("[spa]\nmass = 1.0\n", "unknown field"),
        ("this is not toml", "line 1"),
    ] {
        let params = out(&dir, "params.toml");
        std::fs::write(&params, body).unwrap();
        let output = rispa(&[
            "generate",
            "symmetric",
            "--occlusion",
            "0.8",
            "--params",
            params.to_str().unwrap(),
            "-o",
            file.to_str().unwrap(),
        ]);
        assert_clean_failure(&output, &file, needle);
    }
    let output = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.8",
        "--params",
        "/nonexistent/params.toml",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert_clean_failure(&output, &file, "cannot read parameter file");
}

#[test]
fn missing_targets_and_missing_directory_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "bad.mcap");
    let missing = out(&dir, "nope.csv");
    let output = rispa(&[
        "generate",
        "custom",
        "--targets",
        missing.to_str().unwrap(),
        "-o",
        file.to_str().unwrap(),
    ]);
    assert_clean_failure(&output, &file, "cannot read targets file");
    let nowhere = dir.path().join("no-such-dir").join("x.mcap");
    let output = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.8",
        "-o",
        nowhere.to_str().unwrap(),
    ]);
    assert_clean_failure(&output, &nowhere, "does not exist");
}

#[test]
fn unreachable_occlusion_names_the_valve_range() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "bad.mcap");
    let output = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.01",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert_clean_failure(&output, &file, "valve range");
}

#[test]
fn info_rejects_foreign_and_missing_files() {
    let dir = tempfile::tempdir().unwrap();
    let junk = out(&dir, "junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let output = rispa(&["info", junk.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    assert_eq!(stderr(&output).lines().count(), 1, "{}", stderr(&output));
    let output = rispa(&["info", out(&dir, "missing.mcap").to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(1));
    assert_eq!(stderr(&output).lines().count(), 1, "{}", stderr(&output));
}

#[test]
fn design_reports_five_spas_at_eighty_percent() {
    let output = rispa(&[
        "design",
        "--occlusion",
        "0.8",
        "--tip-width-mm",
        "5.8",
        "--json",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(report["max_spas_that_fit"].as_u64(), Some(5));
    assert_eq!(
        report["closed_loop_poles_per_s"].as_array().unwrap().len(),
        10
    );
    let text = rispa(&["design", "--occlusion", "80%", "--tip-width-mm", "5.8"]);
    assert!(
        stdout(&text).contains("at most 5 SPAs"),
        "{}",
        stdout(&text)
    );
    let bad = rispa(&["design", "--tip-width-mm", "-1"]);
    assert_eq!(bad.status.code(), Some(1));
}

#[test]
fn help_names_units_and_version_works() {
    let version = rispa(&["--version"]);
    assert!(version.status.success());
    assert!(stdout(&version).starts_with("rispa "));
    let help = rispa(&["generate", "symmetric", "--help"]);
    let text = stdout(&help);
    for unit in ["(s)", "(Hz)", "ratio"] {
        assert!(text.contains(unit), "{unit} missing from help:\n{text}");
    }
    let help = rispa(&["generate", "peristaltic", "--help"]);
    assert!(stdout(&help).contains("cycles/min"));
    let help = rispa(&["design", "--help"]);
    assert!(stdout(&help).contains("(mm)"));
}

#[test]
fn the_finite_horizon_controller_arrives_at_its_horizon_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "fh.mcap");
    let output = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.6",
        "--controller",
        "finite-horizon",
        "--horizon-secs",
        "2",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let info = rispa(&["info", file.to_str().unwrap(), "--json"]);
    let report: serde_json::Value = serde_json::from_str(&stdout(&info)).unwrap();
    assert_eq!(report["controller"]["kind"], "finite_horizon", "{report}");
    assert_eq!(report["controller"]["horizon_secs"], 2.0, "{report}");
}

#[test]
fn bad_controller_options_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let file = out(&dir, "bad.mcap");
    let path = file.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["--controller", "finite-horizon", "--horizon-secs", "-2"],
            "--horizon-secs -2 is not allowed",
        ),
        (
            vec!["--controller", "finite-horizon", "--terminal-weight", "nan"],
            "--terminal-weight NaN is not allowed",
        ),
        (
            vec!["--horizon-secs", "2"],
            "finite-horizon controller only",
        ),
        (vec!["--controller", "sdre"], "needs a nonlinear map"),
        (
            vec!["--controller", "pid"],
            "allowed are lqr, finite-horizon, sdre",
        ),
    ] {
        let mut all = vec!["generate", "symmetric", "--occlusion", "0.6", "-o", path];
        all.extend(args);
        let output = rispa(&all);
        // The flags' own errors are usage errors; a controller that needs
        // what the run lacks fails the run.
        if needle.contains("nonlinear map") {
            assert_clean_failure(&output, &file, needle);
        } else {
            assert_usage_failure(&output, &file, needle);
        }
    }
}
