//! One convention for exit codes, walked over every command's flags: 2 for
//! anything clap or a flag's own parser rejects, 1 for a run that fails;
//! either way stderr is exactly one `error:` line.

use std::path::Path;
use std::process::{Command, Output};

fn rispa(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rispa"))
        .args(args)
        .output()
        .expect("the rispa binary runs")
}

/// Runs `args` and checks the exit code and the one `error:` line (which
/// must hold `needle`); returns the line.
fn refused(args: &[&str], code: i32, needle: &str) -> String {
    let output = rispa(args);
    let text = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(code), "{args:?}: {text}");
    assert_eq!(
        text.lines().count(),
        1,
        "{args:?}: one line expected: {text}"
    );
    assert!(text.starts_with("error: "), "{args:?}: {text}");
    assert!(text.contains(needle), "{args:?}: '{needle}' not in: {text}");
    for bad in ["panicked", "RUST_BACKTRACE", "allowed are \n", "0000000000"] {
        assert!(!text.contains(bad), "{args:?}: {text}");
    }
    text
}

/// A command line, a flag of it, and values its parser rejects.
type Walk = Vec<(Vec<String>, &'static str, Vec<&'static str>)>;

fn base(parts: &[&str]) -> Vec<String> {
    parts.iter().map(|s| s.to_string()).collect()
}

/// Every command, a valid command line, and its flags with values their
/// parsers reject: (flag, bad values).
fn flag_walk(dir: &Path) -> Walk {
    let mut walk = generation_walk(dir);
    walk.extend(rig_walk(dir));
    walk.extend(file_walk(dir));
    walk
}

/// `generate` (each kind) and `design`.
fn generation_walk(dir: &Path) -> Walk {
    let out = |name: &str| dir.join(name).display().to_string();
    let generate = |kind: &str, scenario: &[&str]| {
        let mut args = base(&["generate", kind]);
        args.extend(base(scenario));
        args.extend(["-o".to_string(), out("g.mcap")]);
        args
    };
    let ring_flags = [
        ("--duration-secs", vec!["nope", ""]),
        ("--rate-hz", vec!["nope", "1e1e1"]),
        ("--spas", vec!["nope", "0", "-1", "10001", "2.5"]),
        ("--seed", vec!["nope", "-1"]),
        ("--initial-occlusion", vec!["nope", "2", "-10%"]),
        ("--integrator", vec!["nope"]),
        ("--max-step-secs", vec!["nope"]),
        ("--controller", vec!["nope"]),
        ("--horizon-secs", vec!["nope"]),
        ("--terminal-weight", vec!["nope", "1e300", "-1"]),
        ("-o", vec![""]),
    ];
    let mut walk = Vec::new();
    let symmetric = generate("symmetric", &["--occlusion", "0.5"]);
    for (flag, values) in ring_flags {
        walk.push((symmetric.clone(), flag, values));
    }
    walk.push((symmetric.clone(), "--occlusion", vec!["nope", "1.5", ""]));
    let asymmetric = generate("asymmetric", &["--occlusion", "0.5,0.5,0.5,0.5,0.5"]);
    walk.push((asymmetric, "--occlusion", vec!["0.5,nope", "0.5,,0.5"]));
    let peristaltic = generate("peristaltic", &["--amplitude", "0.6"]);
    for (flag, values) in [
        ("--amplitude", vec!["nope"]),
        ("--frequency-cpm", vec!["nope"]),
        ("--cycles", vec!["nope"]),
        ("--baseline", vec!["nope", "7"]),
    ] {
        walk.push((peristaltic.clone(), flag, values));
    }
    walk.push((generate("custom", &[]), "--targets", vec![""]));
    let design = base(&["design"]);
    for (flag, values) in [
        ("--occlusion", vec!["nope", "-0.5"]),
        ("--tip-width-mm", vec!["nope"]),
        ("--spas", vec!["0", "nope"]),
        ("--seed", vec!["nope"]),
    ] {
        walk.push((design.clone(), flag, values));
    }
    walk
}

/// The commands that run a rig: `replay`, `calibrate`, `rig check`.
fn rig_walk(dir: &Path) -> Walk {
    let out = |name: &str| dir.join(name).display().to_string();
    let file = out("missing.mcap");
    let mut walk = Vec::new();
    let replay = base(&["replay", &file, "--rig", "mock", "-o", &out("r.mcap")]);
    for (flag, values) in [
        ("--rig", vec!["nope", ""]),
        ("--seed", vec!["nope"]),
        ("--spas", vec!["0", "-1"]),
        (
            "--fault",
            vec!["nope", "leak", "leak:x@1", "leak:9@1", "nack:0x70"],
        ),
        ("--speed", vec!["nope", "0"]),
        ("--realtime-priority", vec!["nope", "0", "100"]),
        ("--realtime-cpu", vec!["nope", "-1"]),
        ("--overrun", vec!["nope", ""]),
        ("--live", vec!["nope", "300.1.1.1:1"]),
        ("--repeats", vec!["nope", "-1"]),
        ("--rest-secs", vec!["nope"]),
        ("--settle-secs", vec!["nope"]),
        ("--controller", vec!["nope"]),
        ("--terminal-weight", vec!["1e300"]),
        ("-o", vec![""]),
    ] {
        walk.push((replay.clone(), flag, values));
    }
    let calibrate = base(&["calibrate", "--rig", "mock", "-o", &out("c.json")]);
    for (flag, values) in [
        ("--rig", vec!["nope"]),
        ("--step-kpa", vec!["nope"]),
        ("--step-secs", vec!["nope"]),
        ("--sample-at-secs", vec!["nope"]),
        ("--fault", vec!["stuck-valve", "sensor-dropout:-1@0"]),
        ("--spas", vec!["0"]),
        ("-o", vec![""]),
    ] {
        walk.push((calibrate.clone(), flag, values));
    }
    let check = base(&["rig", "check", "--rig-config", &file, "--sim"]);
    for (flag, values) in [
        ("--rig-config", vec![""]),
        ("--seed", vec!["nope"]),
        ("--rate-hz", vec!["nope"]),
    ] {
        walk.push((check.clone(), flag, values));
    }
    walk
}

/// The commands that read and write files: `analyze`, `plot`, `report`,
/// `layout`, `identify`, `recover`.
fn file_walk(dir: &Path) -> Walk {
    let out = |name: &str| dir.join(name).display().to_string();
    let file = out("missing.mcap");
    let mut walk = Vec::new();
    walk.push((
        base(&["analyze", &file]),
        "--final-window-secs",
        vec!["nope"],
    ));
    let plot = base(&["plot", &file, "-o", &out("p.svg")]);
    for (flag, values) in [
        ("--kind", vec!["nope"]),
        ("--at-secs", vec!["nope", "1,nope"]),
        ("--tip-width-mm", vec!["nope"]),
        ("--width-px", vec!["nope", "-1"]),
        ("--height-px", vec!["nope"]),
        ("--png-scale", vec!["nope"]),
        ("-o", vec![""]),
    ] {
        walk.push((plot.clone(), flag, values));
    }
    walk.push((
        base(&["report", &file, "-o", &out("r.html")]),
        "--width-px",
        vec!["nope"],
    ));
    let layout = base(&["layout", "-o", &out("l.json")]);
    walk.push((layout.clone(), "--spas", vec!["0", "nope"]));
    walk.push((layout, "-o", vec![""]));
    let identify = base(&["identify", &file]);
    for (flag, values) in [
        ("--input", vec!["nope"]),
        ("--plateau-secs", vec!["nope"]),
        ("--linear-min-kpa", vec!["nope"]),
        ("-o", vec![""]),
    ] {
        walk.push((identify.clone(), flag, values));
    }
    walk.push((base(&["recover", &file]), "-o", vec![""]));
    walk
}

#[test]
fn every_flag_given_a_bad_value_exits_2_with_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let walk = flag_walk(dir.path());
    // Every command with a flag that takes a value is in the walk (`info`
    // takes only --json, `help` only names).
    let help = String::from_utf8(rispa(&["--help"]).stdout).unwrap();
    let commands = help
        .lines()
        .skip_while(|line| !line.starts_with("Commands:"))
        .skip(1)
        .take_while(|line| line.starts_with("  "))
        .filter_map(|line| line.split_whitespace().next());
    for command in commands.filter(|c| !["info", "help"].contains(c)) {
        assert!(
            walk.iter().any(|(base, _, _)| base[0] == command),
            "{command} is not walked"
        );
    }
    for (base, flag, values) in walk {
        for value in values {
            let mut args: Vec<&str> = base.iter().map(String::as_str).collect();
            // The good value of the flag, if the command line has one, gives way to the bad.
            if let Some(at) = args.iter().position(|a| *a == flag) {
                args.remove(at + 1);
                args.remove(at);
            }
            args.push(flag);
            args.push(value);
            refused(&args, 2, "");
        }
    }
}

#[test]
fn the_issues_cases_have_their_codes_and_messages() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.mcap").display().to_string();
    let layout = |spas: &'static str| vec!["layout", "--spas", spas, "-o", out.as_str()];
    // --spas 0 and --spas -1 are the same kind of mistake.
    let zero = refused(&layout("0"), 2, "--spas 0 is not allowed");
    assert!(zero.contains("1 to 10000"), "{zero}");
    refused(&layout("-1"), 2, "-1");
    // A malformed fault, a real rig without its configuration.
    let calibrate = ["calibrate", "--rig", "mock", "-o", &out];
    let fault = refused(
        &[&calibrate[..], &["--fault", "leak"]].concat(),
        2,
        "--fault leak",
    );
    assert!(!fault.contains("`"), "{fault}");
    for rig in ["i2c", "i2c-sim"] {
        let line = refused(&["calibrate", "--rig", rig, "-o", &out], 2, "--rig-config");
        assert!(line.contains(&format!("--rig {rig}")), "{line}");
    }
    // An empty output names what is wanted instead of an empty list.
    let empty = refused(&["layout", "-o", ""], 2, "'' is not allowed");
    assert!(!empty.contains("allowed are"), "{empty}");
    // Numbers stay short; field names are the flags.
    let weight = refused(
        &[
            "generate",
            "symmetric",
            "--occlusion",
            "0.5",
            "--controller",
            "finite-horizon",
            "--terminal-weight",
            "1e300",
            "-o",
            &out,
        ],
        2,
        "--terminal-weight 1e300 is not allowed: a weight from 0 to 1e6",
    );
    assert!(!weight.contains("terminal_weight"), "{weight}");
    let rate = refused(
        &[
            "generate",
            "symmetric",
            "--occlusion",
            "0.5",
            "--rate-hz",
            "1e308",
            "-o",
            &out,
        ],
        1,
        "--rate-hz 1e308 is not allowed",
    );
    assert!(!rate.contains("rate_hz"), "{rate}");
}

#[test]
fn run_dependent_bounds_fail_the_run_with_exit_1_and_say_the_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).display().to_string();
    let generated = rispa(&[
        "generate",
        "symmetric",
        "--occlusion",
        "0.5",
        "--duration-secs",
        "3",
        "-o",
        &p("t.mcap"),
    ]);
    assert!(
        generated.status.success(),
        "{}",
        String::from_utf8_lossy(&generated.stderr)
    );
    for window in ["1e308", "3", "1e-308"] {
        let line = refused(
            &["analyze", &p("t.mcap"), "--final-window-secs", window],
            1,
            "--final-window-secs",
        );
        assert!(
            line.contains("shorter than a repeat's trajectory (3 s)"),
            "{line}"
        );
    }
    let line = refused(
        &[
            "calibrate",
            "--rig",
            "mock",
            "--speed",
            "max",
            "--sample-at-secs",
            "1e-308",
            "-o",
            &p("c.json"),
        ],
        1,
        "--sample-at-secs 1e-308 is not allowed: give a time from 2.5 s to under 5 s",
    );
    assert!(!Path::new(&p("c.json")).exists(), "{line}");
    let twice = refused(
        &["identify", &p("t.mcap"), &p("t.mcap")],
        1,
        "give one file twice",
    );
    assert!(twice.contains("√2"), "{twice}");
}
