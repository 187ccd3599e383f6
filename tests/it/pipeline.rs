//! The paper's pipeline in the core: model → LQR → RK4, checked against the paper's figures.

use rispa::core::analysis::{settling_time_secs, SETTLING_BAND};
use rispa::core::control::LqrDesign;
use rispa::core::model::RingModel;
use rispa::core::params::RingParams;
use rispa::core::scenario::Scenario;
use rispa::core::simulate::{simulate, Integration, Integrator, SimulationOptions};
use rispa::core::Error;

fn paper_model() -> (RingModel, LqrDesign) {
    let model = RingModel::new(RingParams::paper(5).unwrap()).unwrap();
    let design = LqrDesign::new(&model).unwrap();
    (model, design)
}

#[test]
fn symmetric_steps_settle_like_the_paper() {
    let (model, design) = paper_model();
    for target in [0.4, 0.6, 0.8] {
        let run = simulate(
            &model,
            &design,
            &Scenario::Symmetric { occlusion: target },
            &SimulationOptions::default(),
        )
        .unwrap();
        let samples = &run.trajectory.samples;
        let times: Vec<f64> = samples.iter().map(|s| s.time_secs).collect();
        for spa in 0..5 {
            let occlusion: Vec<f64> = samples.iter().map(|s| s.occlusion[spa]).collect();
            let last = *occlusion.last().unwrap();
            assert!(
                (last - target).abs() <= 0.005,
                "SPA {spa} ends at {last} for {target}"
            );
            let settle =
                settling_time_secs(&times, &occlusion, target, 0.0, SETTLING_BAND).unwrap();
            assert!(
                (2.5..=3.5).contains(&settle),
                "settling {settle} s at {target}"
            );
        }
        for s in samples {
            for &p in &s.pressure_pa {
                assert!((-80e3..=140e3).contains(&p), "pressure {p} Pa");
            }
        }
    }
}

#[test]
fn asymmetric_full_closure() {
    let (model, design) = paper_model();
    let scenario = Scenario::Asymmetric {
        occlusions: vec![1.0, 0.8, 0.8, 0.8, 0.8],
    };
    let run = simulate(&model, &design, &scenario, &SimulationOptions::default()).unwrap();
    let last = run.trajectory.samples.last().unwrap();
    assert!(last.occlusion[0] >= 0.99, "{:?}", last.occlusion);
    for &o in &last.occlusion[1..] {
        assert!((o - 0.8).abs() < 0.005, "{:?}", last.occlusion);
    }
}

#[test]
fn peristaltic_wave_tracks_period_and_peak() {
    let (model, design) = paper_model();
    let scenario = Scenario::Peristaltic {
        amplitude: 0.6,
        frequency_cpm: 3.0,
        cycles: 2.0,
        baseline: 0.2,
    };
    let run = simulate(&model, &design, &scenario, &SimulationOptions::default()).unwrap();
    let samples = &run.trajectory.samples;
    assert!((run.trajectory.duration_secs() - 40.0).abs() < 1e-9);
    let occlusion: Vec<f64> = samples.iter().map(|s| s.occlusion[0]).collect();
    // Peaks near 10 s and 30 s: period 20 s.
    let peak_time = |from: f64, to: f64| {
        samples
            .iter()
            .filter(|s| s.time_secs >= from && s.time_secs < to)
            .max_by(|a, b| a.occlusion[0].total_cmp(&b.occlusion[0]))
            .map(|s| (s.time_secs, s.occlusion[0]))
            .unwrap()
    };
    let (t1, peak1) = peak_time(0.0, 20.0);
    let (t2, peak2) = peak_time(20.0, 40.0);
    assert!(((t2 - t1) - 20.0).abs() <= 0.1, "period {}", t2 - t1);
    assert!(
        (peak1 - 0.6).abs() < 0.01 && (peak2 - 0.6).abs() < 0.01,
        "{peak1} {peak2}"
    );
    let worst = samples
        .iter()
        .map(|s| (s.occlusion[0] - s.reference_occlusion[0]).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.01, "tracking error {worst}");
    assert!(occlusion.iter().all(|o| o.is_finite()));
}

#[test]
fn unreachable_setpoint_is_refused_with_the_range() {
    let (model, design) = paper_model();
    let err = simulate(
        &model,
        &design,
        &Scenario::Symmetric { occlusion: 0.02 },
        &SimulationOptions::default(),
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, Error::InvalidScenario(_)) && text.contains("valve range"),
        "{text}"
    );
}

#[test]
fn output_rate_does_not_depend_on_the_internal_step() {
    let (model, design) = paper_model();
    let scenario = Scenario::Symmetric { occlusion: 0.6 };
    let rk4 = SimulationOptions {
        integrator: Integrator::Rk4,
        ..Default::default()
    };
    let auto = simulate(&model, &design, &scenario, &rk4).unwrap();
    let fine = simulate(
        &model,
        &design,
        &scenario,
        &SimulationOptions {
            max_step_secs: Some(1e-5),
            ..rk4.clone()
        },
    )
    .unwrap();
    assert_eq!(auto.trajectory.samples.len(), fine.trajectory.samples.len());
    let step = |run: &rispa::core::simulate::Simulation| match run.integration {
        Integration::Rk4(plan) => plan.step_secs,
        other => panic!("not RK4: {other:?}"),
    };
    assert!(step(&fine) < step(&auto));
    for (a, b) in auto.trajectory.samples.iter().zip(&fine.trajectory.samples) {
        assert_eq!(a.time_secs, b.time_secs);
        for (x, y) in a.occlusion.iter().zip(&b.occlusion) {
            assert!((x - y).abs() < 1e-9, "{x} vs {y}");
        }
    }
}

#[test]
fn bad_options_are_named() {
    let (model, design) = paper_model();
    let scenario = Scenario::Symmetric { occlusion: 0.6 };
    for (options, name) in [
        (
            SimulationOptions {
                rate_hz: 0.0,
                ..Default::default()
            },
            "rate_hz",
        ),
        (
            SimulationOptions {
                duration_secs: Some(f64::NAN),
                ..Default::default()
            },
            "duration_secs",
        ),
        (
            SimulationOptions {
                initial_occlusion: Some(vec![0.5; 3]),
                ..Default::default()
            },
            "initial occlusion",
        ),
    ] {
        let err = simulate(&model, &design, &scenario, &options)
            .unwrap_err()
            .to_string();
        assert!(err.contains(name), "{err}");
    }
}

/// The exact zero-order hold and RK4 with its checked step give the same
/// trajectory on every scenario, decoupled and coupled, to RK4's own error.
#[test]
fn exact_and_rk4_agree_on_every_scenario() {
    let scenarios = [
        Scenario::Symmetric { occlusion: 0.6 },
        Scenario::Asymmetric {
            occlusions: vec![0.85, 0.8, 0.7, 0.6, 0.5],
        },
        Scenario::Peristaltic {
            amplitude: 0.6,
            frequency_cpm: 3.0,
            cycles: 0.5,
            baseline: 0.2,
        },
        Scenario::Custom {
            times_secs: vec![0.0, 2.0, 4.0],
            occlusions: vec![vec![0.3; 5], vec![0.7; 5], vec![0.5; 5]],
        },
    ];
    let mut coupled = RingParams::paper(5).unwrap();
    coupled.coupling_stiffness_n_per_m = 200.0;
    let spread = RingParams::paper(5).unwrap().with_spread(0.05, 3).unwrap();
    for params in [RingParams::paper(5).unwrap(), coupled, spread] {
        let model = RingModel::new(params).unwrap();
        let design = LqrDesign::new(&model).unwrap();
        for scenario in &scenarios {
            let options = |integrator| SimulationOptions {
                duration_secs: Some(6.0),
                integrator,
                ..Default::default()
            };
            let exact = simulate(&model, &design, scenario, &options(Integrator::Exact)).unwrap();
            let rk4 = simulate(&model, &design, scenario, &options(Integrator::Rk4)).unwrap();
            assert!(matches!(exact.integration, Integration::Exact { .. }));
            let scale = exact
                .trajectory
                .samples
                .iter()
                .flat_map(|s| s.displacement_m.iter())
                .fold(0.0_f64, |m, v| m.max(v.abs()));
            let mut worst = 0.0_f64;
            for (a, b) in exact.trajectory.samples.iter().zip(&rk4.trajectory.samples) {
                for (x, y) in a.displacement_m.iter().zip(&b.displacement_m) {
                    worst = worst.max((x - y).abs() / scale);
                }
                assert_eq!(a.clamped, b.clamped);
            }
            assert!(
                worst < 1e-9,
                "{} on {:?}: relative difference {worst:e}",
                scenario.name(),
                model.structure()
            );
            assert_eq!(exact.trajectory.events.len(), rk4.trajectory.events.len());
        }
    }
}
