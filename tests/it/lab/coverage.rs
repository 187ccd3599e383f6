//! Do identify's standard errors hold? Known twins × seeds: the truth of
//! each SPA (its own draw) against the estimate, in standard errors.

use rispa_analysis::identify::IdentifyOptions;
use rispa_hw::{MockConfig, MockRig, RigSpec, TwinConfig};
use rispa_lab::replay::Passes;
use rispa_lab::staircase::CalibrationOptions;
use rispa_mcap::Invocation;
use rispa_ops::{Calibrate, Context, Identify, Replay, Step};

/// (name, twin TOML) of the twins the coverage is checked on.
pub const TWINS: &[(&str, &str)] = &[
    ("default", ""),
    (
        "far",
        "[plant]\nstiffness_scale = 1.35\narea_scale = 0.9\ndamping_scale = 1.45\n",
    ),
    (
        "soft SPA",
        "[[spa_override]]\nindex = 0\nstiffness_scale = 0.8\n",
    ),
    ("slow valve", "[valve]\ntime_constant_secs = 0.08\n"),
];

/// z = (estimate − truth) / SE for gain, rest, τ and the valve lag, per SPA, of one twin and seed.
pub fn z_scores(twin_toml: &str, seed: u64, dir: &std::path::Path) -> Vec<[f64; 4]> {
    let twin = TwinConfig::from_toml_str(twin_toml).unwrap();
    let config = MockConfig::paper(5, seed).with_twin(twin);
    let library = || Context::new(Invocation::library());
    let cal = dir.join(format!("cal-{seed}.json"));
    let staircase = Calibrate {
        output: cal.clone(),
        rig: RigSpec::mock(config.clone()),
        options: CalibrationOptions {
            step_pa: 20e3,
            direction: rispa_analysis::calibration::StaircaseDirection::Both,
            ..CalibrationOptions::default()
        },
    }
    .run(&mut library())
    .unwrap()
    .staircase_path;
    let trajectory = crate::lab::replay::trajectory(dir, 0.6, None);
    let run = dir.join(format!("run-{seed}.mcap"));
    Replay {
        calibration: Some(cal),
        passes: Passes {
            repeats: 3,
            ..Passes::default()
        },
        ..Replay::new(trajectory, run.clone(), RigSpec::mock(config.clone()))
    }
    .run(&mut library())
    .unwrap();
    let report = Identify {
        recordings: vec![staircase, run],
        output: None,
        options: IdentifyOptions::default(),
    }
    .run(&mut library())
    .unwrap();
    let truth = MockRig::new(config).unwrap();
    report
        .spas
        .iter()
        .map(|s| {
            let t = truth.spa_twin(s.spa).unwrap();
            let z =
                |e: rispa_analysis::identify::Estimate, truth: f64| (e.value - truth) / e.std_error;
            [
                z(s.static_gain_per_kpa, t.static_gain_per_pa * 1e3),
                z(s.rest_occlusion, t.rest_occlusion),
                z(s.time_constant_secs, t.time_constant_secs),
                s.valve_time_constant_secs
                    .map_or(f64::NAN, |v| z(v, t.valve_time_constant_secs)),
            ]
        })
        .collect()
}

/// Fraction of `z` within 2 and its mean, per parameter.
fn summary(z: &[[f64; 4]]) -> [(f64, f64); 4] {
    std::array::from_fn(|k| {
        let n = z.len() as f64;
        let within = z.iter().filter(|z| z[k].abs() <= 2.0).count() as f64 / n;
        (within, z.iter().map(|z| z[k]).sum::<f64>() / n)
    })
}

const NAMES: [&str; 4] = ["gain", "rest", "tau", "valve lag"];

/// On four twins × random seeds × 5 SPAs, from a staircase both ways and
/// a replay of 3 repeats: the truth of each SPA lies within 2 standard
/// errors in at least 75 % of the 120 cases of each parameter (a 95 %
/// coverage would miss that bound with probability ~1e-20, the 85 % the
/// valve lag reaches ~1e-3), in at least 60 % on each twin alone, and the
/// mean error is under one standard error (no bias the errors hide).
#[test]
fn the_standard_errors_hold_on_known_twins() {
    let dir = tempfile::tempdir().unwrap();
    let seeds: Vec<u64> = (0..6).map(|_| rand::random::<u64>() % 100_000).collect();
    eprintln!("coverage seeds {seeds:?}");
    let mut pooled: Vec<[f64; 4]> = Vec::new();
    for (name, toml) in TWINS {
        let mut twin: Vec<[f64; 4]> = Vec::new();
        for &seed in &seeds {
            twin.extend(z_scores(toml, seed, dir.path()));
        }
        for (k, (within, _)) in summary(&twin).iter().enumerate() {
            assert!(
                *within >= 0.6,
                "{name}, {}: {within} within 2 SE (seeds {seeds:?})",
                NAMES[k]
            );
        }
        pooled.extend(twin);
    }
    for (k, (within, mean)) in summary(&pooled).iter().enumerate() {
        assert!(
            *within >= 0.75,
            "{}: {within} within 2 SE (seeds {seeds:?})",
            NAMES[k]
        );
        assert!(
            mean.abs() < 1.0,
            "{}: mean error {mean} SE (seeds {seeds:?})",
            NAMES[k]
        );
    }
}

#[test]
#[ignore = "the README's table (cargo test --release --test it coverage_table -- --ignored --nocapture)"]
fn coverage_table() {
    let dir = tempfile::tempdir().unwrap();
    eprintln!("| twin | gain | rest occlusion | τ | valve lag |");
    eprintln!("|---|---|---|---|---|");
    for (name, toml) in TWINS {
        let mut all: Vec<[f64; 4]> = Vec::new();
        for seed in 0..20 {
            all.extend(z_scores(toml, seed, dir.path()));
        }
        let cells: Vec<String> = summary(&all)
            .iter()
            .map(|(within, mean)| format!("{:.0} % (mean {mean:+.1})", 100.0 * within))
            .collect();
        eprintln!("| {name} | {} |", cells.join(" | "));
    }
}
