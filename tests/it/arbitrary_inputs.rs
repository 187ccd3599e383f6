//! Arbitrary bytes into every input parser: random bytes and random mutations
//! of real files, each through what rispa does with such a file (the fuzz
//! targets' functions, `fuzz/src/lib.rs`): no panic, and every error one line.
//!
//! The real files are made here, by the library, so they follow its formats:
//! a trajectory (2 SPAs, 0.2 s), a replay of it on the mock and a short mock
//! calibration with its staircase recording, the example rig configurations,
//! the README's parameter file and a targets table. The fuzzers
//! (`scripts/fuzz.sh`) run the same functions for millions of inputs.

#[path = "../../fuzz/src/lib.rs"]
mod parsers;

use std::path::Path;
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rispa::analysis::calibration::Calibration;
use rispa::core::generate::{GenerateRequest, ParamsSource, RingSpec};
use rispa::core::params::ParamOverrides;
use rispa::core::scenario::Scenario;
use rispa::core::simulate::SimulationOptions;
use rispa::hw::pacing::{Pacing, StopRequest};
use rispa::hw::{MockConfig, RigConfig, RigSpec};
use rispa::lab::replay::{Passes, ReplayPlan};
use rispa::lab::staircase::CalibrationOptions;
use rispa::mcap::Invocation;
use rispa::ops::generate::{generate_trajectory, GenerateInputs};
use rispa::ops::{Calibrate, Context, Replay, Step};

/// A targets table with a header, a percentage, a comment and a blank line.
const TARGETS_CSV: &str = "time_secs,spa0,spa1\n0,0.2,0.2\n0.1,50%,0.4\n# hold\n\n0.2,0.8,80%\n";

/// The real input files, one list per parser.
struct Seeds {
    mcap: Vec<Vec<u8>>,
    calibration_json: Vec<Vec<u8>>,
    params_toml: Vec<Vec<u8>>,
    rig_toml: Vec<Vec<u8>>,
    targets_csv: Vec<Vec<u8>>,
}

/// The README's parameter file: its first TOML block.
fn readme_params() -> String {
    let readme = include_str!("../../README.md");
    let start = readme
        .find("```toml\n")
        .expect("the README shows a parameter file")
        + "```toml\n".len();
    let length = readme[start..]
        .find("```")
        .expect("the README's TOML block ends");
    readme[start..start + length].to_string()
}

fn make_seeds() -> Seeds {
    let dir = tempfile::tempdir().unwrap();
    let stop = StopRequest::new();
    let mock = MockConfig::paper(2, 3);

    let mut request = GenerateRequest::new(Scenario::Symmetric { occlusion: 0.6 });
    request.ring = RingSpec {
        spas: Some(2),
        ..RingSpec::default()
    };
    request.simulation = SimulationOptions {
        duration_secs: Some(0.2),
        ..SimulationOptions::default()
    };
    let inputs = GenerateInputs {
        invocation: Invocation::library(),
        attachments: Vec::new(),
    };
    let trajectory_path = dir.path().join("sym.mcap");
    generate_trajectory(&request, &inputs)
        .unwrap()
        .write(&trajectory_path)
        .unwrap();

    let params = readme_params();
    let mut custom = GenerateRequest::new(Scenario::parse_targets_csv(TARGETS_CSV).unwrap());
    custom.ring = RingSpec {
        params: ParamsSource::Overrides(ParamOverrides::from_toml_str(&params).unwrap()),
        ..RingSpec::default()
    };
    let custom_bytes = generate_trajectory(&custom, &inputs)
        .unwrap()
        .to_bytes()
        .unwrap();

    let recording_path = dir.path().join("run.mcap");
    Replay {
        passes: Passes {
            rest_secs: 0.1,
            settle_secs: 0.1,
            ..Passes::default()
        },
        ..Replay::new(
            trajectory_path.clone(),
            recording_path.clone(),
            RigSpec {
                pacing: Pacing::AsFastAsPossible,
                ..RigSpec::mock(mock.clone())
            },
        )
    }
    .run(&mut Context::new(Invocation::library()).with_stop(stop.clone()))
    .unwrap();

    let calibration_path = dir.path().join("cal.json");
    let report = Calibrate {
        output: calibration_path.clone(),
        rig: RigSpec::mock(mock),
        options: CalibrationOptions {
            step_pa: 55e3,
            step_secs: 0.5,
            sample_at_secs: 0.4,
            ..CalibrationOptions::default()
        },
    }
    .run(&mut Context::new(Invocation::library()).with_stop(stop))
    .unwrap();

    let read = |path: &Path| std::fs::read(path).unwrap();
    Seeds {
        mcap: vec![
            read(&trajectory_path),
            custom_bytes,
            read(&recording_path),
            read(&report.staircase_path),
        ],
        calibration_json: vec![read(&calibration_path)],
        params_toml: vec![
            params.into_bytes(),
            b"fabrication_spread = 0.0\n[spa]\nmass_kg = 0.03\n".to_vec(),
        ],
        rig_toml: vec![
            include_bytes!("../../crates/rispa-hw/rig.example.toml").to_vec(),
            include_bytes!("../../crates/rispa-hw/rig.dual.example.toml").to_vec(),
        ],
        targets_csv: vec![
            TARGETS_CSV.as_bytes().to_vec(),
            b"0,0.1\n1.5,0.9\n".to_vec(),
        ],
    }
}

fn seeds() -> &'static Seeds {
    static SEEDS: OnceLock<Seeds> = OnceLock::new();
    SEEDS.get_or_init(make_seeds)
}

/// Bytes and text that parsers trip over: separators, quotes, brackets,
/// signs, huge and non-finite numbers, a multi-byte character, NUL.
const SPLICES: &[&[u8]] = &[
    b"\n",
    b"\r\n",
    b"\"",
    b"'",
    b",",
    b"[",
    b"]",
    b"{",
    b"}",
    b"=",
    b":",
    b"#",
    b"%",
    b"-",
    b"0",
    b"-1",
    b"1e309",
    b"-1e309",
    b"nan",
    b"inf",
    b"-0.0",
    b"18446744073709551616",
    b"4294967295",
    b"1e-320",
    b"null",
    b"true",
    b"[[spa_override]]\nindex = 99\n",
    "\u{2028}µ".as_bytes(),
    b"\0",
    b"\xff\xfe",
];

/// One edit of a byte string; positions and lengths are taken modulo its size.
#[derive(Debug, Clone)]
enum Edit {
    /// Overwrite one byte.
    Set(usize, u8),
    /// Flip one bit.
    Flip(usize, u8),
    /// Insert one of [`SPLICES`].
    Splice(usize, usize),
    /// Remove a run of bytes.
    Remove(usize, usize),
    /// Copy a run of bytes elsewhere.
    Copy(usize, usize, usize),
    /// Cut the end off.
    Truncate(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Edit::Set(at, byte)),
        (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Edit::Flip(at, bit)),
        (any::<usize>(), 0..SPLICES.len()).prop_map(|(at, which)| Edit::Splice(at, which)),
        (any::<usize>(), 1usize..64).prop_map(|(at, length)| Edit::Remove(at, length)),
        (any::<usize>(), any::<usize>(), 1usize..64)
            .prop_map(|(from, to, length)| Edit::Copy(from, to, length)),
        any::<usize>().prop_map(Edit::Truncate),
    ]
}

fn apply(bytes: &mut Vec<u8>, edit: &Edit) {
    let at = |i: usize, len: usize| if len == 0 { 0 } else { i % len };
    match *edit {
        Edit::Set(i, byte) if !bytes.is_empty() => {
            let i = at(i, bytes.len());
            bytes[i] = byte;
        }
        Edit::Flip(i, bit) if !bytes.is_empty() => {
            let i = at(i, bytes.len());
            bytes[i] ^= 1 << bit;
        }
        Edit::Splice(i, which) => {
            let i = at(i, bytes.len() + 1);
            bytes.splice(i..i, SPLICES[which].iter().copied());
        }
        Edit::Remove(i, length) if !bytes.is_empty() => {
            let i = at(i, bytes.len());
            bytes.drain(i..(i + length).min(bytes.len()));
        }
        Edit::Copy(from, to, length) if !bytes.is_empty() => {
            let from = at(from, bytes.len());
            let run = bytes[from..(from + length).min(bytes.len())].to_vec();
            let to = at(to, bytes.len() + 1);
            bytes.splice(to..to, run);
        }
        Edit::Truncate(i) => bytes.truncate(at(i, bytes.len() + 1)),
        _ => {}
    }
}

/// Runs `parser` on `bytes` and turns a panic into a test failure that shows the input.
fn survives(parser: fn(&[u8]), bytes: &[u8]) -> Result<(), TestCaseError> {
    // The panic message is printed by the hook; the failure names the input.
    std::panic::catch_unwind(|| parser(bytes)).map_err(|_| {
        TestCaseError::fail(format!(
            "panicked on {} bytes: {:?}",
            bytes.len(),
            String::from_utf8_lossy(&bytes[..bytes.len().min(2000)])
        ))
    })
}

/// A seed of `list` with a few random edits.
fn mutated(list: &[Vec<u8>], pick: usize, edits: &[Edit]) -> Vec<u8> {
    let mut bytes = list[pick % list.len()].clone();
    for e in edits {
        apply(&mut bytes, e);
    }
    bytes
}

#[test]
fn the_seeds_are_accepted() {
    let seeds = seeds();
    for (k, bytes) in seeds.mcap.iter().enumerate() {
        let recording = rispa::mcap::read_bytes("seed.mcap", bytes)
            .unwrap_or_else(|e| panic!("MCAP seed {k}: {e}"));
        // The first two are trajectories (the last two are rig recordings).
        if k < 2 {
            ReplayPlan::from_recording(&recording).unwrap();
        }
    }
    Calibration::from_json_bytes(&seeds.calibration_json[0], "seed.json").unwrap();
    for bytes in &seeds.params_toml {
        let text = std::str::from_utf8(bytes).unwrap();
        ParamOverrides::from_toml_str(text)
            .unwrap()
            .build(5, 0)
            .unwrap();
    }
    for bytes in &seeds.rig_toml {
        RigConfig::from_toml_str(std::str::from_utf8(bytes).unwrap()).unwrap();
    }
    for bytes in &seeds.targets_csv {
        let scenario = Scenario::parse_targets_csv(std::str::from_utf8(bytes).unwrap()).unwrap();
        let Scenario::Custom { occlusions, .. } = &scenario else {
            panic!("a targets table that is not a custom scenario");
        };
        scenario.validate(occlusions[0].len()).unwrap();
    }
}

#[test]
fn the_one_line_check_catches_a_second_line() {
    let error = std::io::Error::other("first line\nsecond line");
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        parsers::assert_one_line("test", &error);
    }));
    assert!(caught.is_err(), "a two-line error passed the check");
    parsers::assert_one_line("test", &std::io::Error::other("one line"));
}

proptest! {
    // A random seed on every run (the cases differ from run to run); a
    // failure prints the input and proptest keeps its seed for the rerun.
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        survives(parsers::mcap, &bytes)?;
        survives(parsers::calibration_json, &bytes)?;
        survives(parsers::params_toml, &bytes)?;
        survives(parsers::rig_toml, &bytes)?;
        survives(parsers::targets_csv, &bytes)?;
    }

    #[test]
    fn random_text(text in "[ -~\n\t]{0,400}") {
        let bytes = text.as_bytes();
        survives(parsers::calibration_json, bytes)?;
        survives(parsers::params_toml, bytes)?;
        survives(parsers::rig_toml, bytes)?;
        survives(parsers::targets_csv, bytes)?;
    }

    #[test]
    fn mutated_mcap(pick in any::<usize>(), edits in prop::collection::vec(edit(), 1..6)) {
        survives(parsers::mcap, &mutated(&seeds().mcap, pick, &edits))?;
    }

    #[test]
    fn mutated_calibration_json(pick in any::<usize>(), edits in prop::collection::vec(edit(), 1..6)) {
        survives(parsers::calibration_json, &mutated(&seeds().calibration_json, pick, &edits))?;
    }

    #[test]
    fn mutated_params_toml(pick in any::<usize>(), edits in prop::collection::vec(edit(), 1..6)) {
        survives(parsers::params_toml, &mutated(&seeds().params_toml, pick, &edits))?;
    }

    #[test]
    fn mutated_rig_toml(pick in any::<usize>(), edits in prop::collection::vec(edit(), 1..6)) {
        survives(parsers::rig_toml, &mutated(&seeds().rig_toml, pick, &edits))?;
    }

    #[test]
    fn mutated_targets_csv(pick in any::<usize>(), edits in prop::collection::vec(edit(), 1..6)) {
        survives(parsers::targets_csv, &mutated(&seeds().targets_csv, pick, &edits))?;
    }
}

/// The inputs the fuzzers found that once failed, replayed on every run
/// (`tests/data/fuzz/`): a metadata string claiming 4 GiB inside an MCAP
/// chunk made the `mcap` crate abort on the allocation; a carriage return in
/// a targets field split the error over two lines.
#[test]
fn the_fuzzers_findings_stay_fixed() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz");
    let mut replayed = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let bytes = std::fs::read(&path).unwrap();
        match path.extension().and_then(|e| e.to_str()) {
            Some("mcap") => {
                parsers::mcap(&bytes);
                let error = rispa::mcap::read_bytes(&path, &bytes)
                    .unwrap_err()
                    .to_string();
                assert!(error.contains("is truncated or corrupt"), "{error}");
                assert!(!error.contains(['\n', '\r']), "{error:?}");
            }
            Some("csv") => parsers::targets_csv(&bytes),
            _ => continue,
        }
        replayed += 1;
    }
    assert_eq!(replayed, 7);
}
