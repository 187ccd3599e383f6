//! The controllers of `generate`: the finite-horizon LQR reaches its set-point
//! at the horizon, the SDRE runs on a calibrated map, and bad options get one line.

use rispa::core::controller::ControllerSpec;
use rispa::core::generate::{GenerateRequest, RingSpec};
use rispa::core::scenario::Scenario;
use rispa::core::static_map::{PiecewiseMap, StaticMap};
use rispa::core::trajectory::{EventKind, Trajectory};

fn run(occlusion: f64, controller: ControllerSpec, static_map: Option<StaticMap>) -> Trajectory {
    GenerateRequest {
        ring: RingSpec::with_spas(5),
        controller,
        static_map,
        ..GenerateRequest::new(Scenario::Symmetric { occlusion })
    }
    .prepare()
    .unwrap()
    .simulate()
    .unwrap()
    .trajectory
}

/// The worst SPA's |occlusion − target| at `time_secs`.
fn error_at(trajectory: &Trajectory, target: f64, time_secs: f64) -> f64 {
    let sample = trajectory
        .samples
        .iter()
        .find(|s| (s.time_secs - time_secs).abs() < 1e-9)
        .unwrap();
    sample
        .occlusion
        .iter()
        .map(|o| (o - target).abs())
        .fold(0.0, f64::max)
}

/// A map with the bellows' unfolding: stiffer below −10 kPa, as the mock rig's.
fn unfolding_map() -> StaticMap {
    let map = PiecewiseMap::new(vec![-80e3, -10e3, 140e3], vec![0.30, 0.42, 1.02]).unwrap();
    StaticMap::Calibrated { maps: vec![map; 5] }
}

#[test]
fn the_finite_horizon_reaches_the_set_point_at_the_horizon() {
    let horizon_secs = 2.0;
    let finite = ControllerSpec::FiniteHorizon {
        horizon_secs,
        terminal_weight: rispa::core::defaults::TERMINAL_WEIGHT,
    };
    for target in [0.4, 0.6, 0.8] {
        let lqr = error_at(
            &run(target, ControllerSpec::Lqr, None),
            target,
            horizon_secs,
        );
        let trajectory = run(target, finite, None);
        let at_horizon = error_at(&trajectory, target, horizon_secs);
        assert!(at_horizon <= 0.01, "{target}: {at_horizon} at T");
        assert!(at_horizon < lqr, "{target}: {at_horizon} vs LQR {lqr}");
        // After the horizon the LQR holds it there.
        let end = trajectory.samples.last().unwrap().time_secs;
        assert!(error_at(&trajectory, target, end) <= 0.005);
        let start = &trajectory.events[0].message;
        assert!(start.contains("finite-horizon controller"), "{start}");
    }
}

#[test]
fn a_longer_horizon_arrives_later() {
    // The horizon, not a constant, decides when the ring arrives: at T = 4 s
    // the ring is still on its way at 2 s.
    let slow = run(
        0.8,
        ControllerSpec::FiniteHorizon {
            horizon_secs: 4.0,
            terminal_weight: rispa::core::defaults::TERMINAL_WEIGHT,
        },
        None,
    );
    assert!(error_at(&slow, 0.8, 2.0) > 0.01);
    assert!(error_at(&slow, 0.8, 4.0) <= 0.01);
}

#[test]
fn the_sdre_needs_a_nonlinear_map_and_runs_on_one() {
    let err = GenerateRequest {
        controller: ControllerSpec::Sdre,
        ..GenerateRequest::new(Scenario::Symmetric { occlusion: 0.4 })
    }
    .prepare()
    .unwrap_err()
    .to_string();
    assert!(err.contains("needs a nonlinear map"), "{err}");
    assert_eq!(err.lines().count(), 1);

    let trajectory = run(0.4, ControllerSpec::Sdre, Some(unfolding_map()));
    assert!(error_at(&trajectory, 0.4, 10.0) <= 0.005);
    assert!(!trajectory
        .events
        .iter()
        .any(|e| e.kind == EventKind::Fallback));
    let stop = &trajectory.events.last().unwrap().message;
    assert!(stop.contains("on 0 of 1005 SPA-ticks"), "{stop}");
}

#[test]
fn bad_controller_options_are_one_line_before_any_work() {
    for (spec, expect) in [
        (
            ControllerSpec::FiniteHorizon {
                horizon_secs: -2.0,
                terminal_weight: 1.0,
            },
            "`horizon_secs` = -2",
        ),
        (
            ControllerSpec::FiniteHorizon {
                horizon_secs: 0.01,
                terminal_weight: 1.0,
            },
            "at least one period",
        ),
        (
            ControllerSpec::FiniteHorizon {
                horizon_secs: 2.0,
                terminal_weight: f64::INFINITY,
            },
            "`terminal_weight` = inf",
        ),
    ] {
        let request = GenerateRequest {
            controller: spec,
            ..GenerateRequest::new(Scenario::Symmetric { occlusion: 0.6 })
        };
        let err = match request.prepare() {
            Err(e) => e.to_string(),
            Ok(generation) => match generation.simulator() {
                Err(e) => e.to_string(),
                Ok(_) => panic!("{spec:?} accepted"),
            },
        };
        assert!(err.contains(expect), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}
