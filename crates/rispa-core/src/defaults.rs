//! The one table of defaults: every default the CLI (clap's `default_value_t`),
//! the Python signatures and the library read.
//!
//! Values are SI; the front ends convert at the edge (kPa for pressures on the
//! command line and in Python). Each entry says where it comes from. The
//! physical parameters of an SPA (mass, stiffness, ...) are derived in
//! [`crate::params`] from the facts below; they are not user-facing flags.
//!
//! [`TABLE`] lists the user-facing ones keyed by step and parameter
//! (`generate.rate_hz`, `replay.repeats`: the key python-control's
//! `config.defaults` uses), so that Python (as `rispa.DEFAULTS`) and the
//! tests can check every signature and flag against it.

/// SPAs in a ring: the paper's five, 72° apart.
pub const SPAS: usize = 5;
/// Most SPAs a ring may have: every command checks it before any allocation.
pub const MAX_SPAS: usize = 10_000;
/// Seed of anything random (fabrication spread, the mock rig's noise).
pub const SEED: u64 = 0;
/// Output and control rate (Hz): the paper logged at 20 Hz.
pub const RATE_HZ: f64 = 20.0;
/// Duration of a step scenario (s): the paper's steps settle in about 3 s.
pub const STEP_DURATION_SECS: f64 = 10.0;
/// Frequency of the peristaltic wave (cycles/min): the stomach's 3 cycles/min.
pub const WAVE_FREQUENCY_CPM: f64 = 3.0;
/// Cycles of the peristaltic wave.
pub const WAVE_CYCLES: f64 = 1.0;
/// Trough of the peristaltic wave (occlusion ratio): just above what the
/// valve's vacuum holds (about 14 %), so the trough is tracked without clamping.
pub const WAVE_BASELINE: f64 = 0.2;
/// Symmetric occlusion that `design` asks about: the paper's 80 %.
pub const DESIGN_OCCLUSION: f64 = 0.8;

/// Lowest valve pressure (Pa): −80 kPa, the paper's vacuum.
pub const VALVE_MIN_PA: f64 = -80_000.0;
/// Highest valve pressure (Pa): +140 kPa, the paper's full-closure pressure.
pub const VALVE_MAX_PA: f64 = 140_000.0;

/// Relaxed lumen radius R0 (m): the paper's 50 mm soft layer.
pub const LUMEN_RADIUS_M: f64 = 0.025;
/// Inner radius of the rigid frame (m): the paper's 52 mm frame.
pub const FRAME_INNER_RADIUS_M: f64 = 0.026;
/// Effective tip width of a bellows (m): 5.8 mm makes five SPAs the most
/// that fit at 80 % occlusion, as the paper found.
pub const TIP_WIDTH_M: f64 = 0.0058;

/// Height of one step of the calibration staircase (Pa): the paper's 5 kPa.
pub const STAIRCASE_STEP_PA: f64 = 5_000.0;
/// Duration of one step of the calibration staircase (s): the paper's 5 s.
pub const STAIRCASE_STEP_SECS: f64 = 5.0;
/// When each staircase step is sampled (s after it starts): the paper's 4.9 s.
pub const STAIRCASE_SAMPLE_AT_SECS: f64 = 4.9;

/// Passes of a replay through its trajectory (the paper repeated 10 times; one by default).
pub const REPEATS: u32 = 1;
/// Vented rest before each repeat (s): the ring relaxes.
pub const REST_SECS: f64 = 2.0;
/// Hold at the trajectory's start pressure before each repeat (s).
pub const SETTLE_SECS: f64 = 3.0;

/// Window at the end of a repeat averaged into its final occlusion (s).
pub const FINAL_WINDOW_SECS: f64 = 1.0;
/// The band, as a fraction of the step size, that defines settling (2 %).
pub const SETTLING_BAND: f64 = 0.02;

/// `identify`: a command held at least this long is a plateau of the static map (s).
pub const IDENTIFY_PLATEAU_SECS: f64 = 4.0;
/// `identify`: the window at the end of a plateau averaged into its point (s).
pub const IDENTIFY_WINDOW_SECS: f64 = 1.0;
/// `identify`: the linear map is fitted to plateaus at or above this pressure
/// (Pa): the paper's −10 kPa knee, where the bellows' unfolding region ends.
pub const IDENTIFY_LINEAR_MIN_PA: f64 = -10_000.0;
/// `identify`: fewest linear-region plateaus the linear map needs.
pub const IDENTIFY_MIN_LINEAR_PLATEAUS: usize = 3;

/// The finite-horizon controller's horizon $T$ (s), from the start of the trajectory.
pub const HORIZON_SECS: f64 = 2.0;
/// The finite-horizon controller's terminal weight $w$: the cost of the error
/// at $T$ is $w$ times $Q$, the cost of one second of it on the way.
pub const TERMINAL_WEIGHT: f64 = 100.0;

/// The valve time constant of a rig that does not say (s): a proportional
/// valve into a few cm³, the twin's 30 ms. The fault monitor compares the
/// valve feedback with this lag unless the rig (its TOML's `[valve]`, the
/// twin's `[valve]`) gives its own.
pub const VALVE_TIME_CONSTANT_SECS: f64 = 0.03;
/// `replay`: how far the valve feedback may leave that model (Pa), plus
/// [`FAULT_TOLERANCE_FRACTION`] of the set-point.
pub const FAULT_TOLERANCE_PA: f64 = 3_000.0;
/// `replay`: the part of the set-point added to [`FAULT_TOLERANCE_PA`].
pub const FAULT_TOLERANCE_FRACTION: f64 = 0.05;
/// `replay`: how long a disagreement must last to be a fault (s): 5 ticks at 20 Hz.
pub const FAULT_PERSIST_SECS: f64 = 0.25;
/// Closed loop: how far sensors and the calibrated map may disagree (occlusion).
pub const CONSISTENCY_TOLERANCE: f64 = 0.10;
/// Closed loop: for how long (s).
pub const CONSISTENCY_HOLD_SECS: f64 = 2.0;
/// Closed loop: with the valve feedback steady within this (Pa).
pub const CONSISTENCY_STEADY_PA: f64 = 3_000.0;
/// Closed loop: the scale of the integral state (m·s) in Bryson's rule.
pub const CLOSED_LOOP_INTEGRAL_SCALE_M_S: f64 = 0.5e-3;
/// Closed loop: the sensor noise the observer assumes (m): about 0.4 % occlusion.
pub const CLOSED_LOOP_MEASUREMENT_NOISE_M: f64 = 1e-4;
/// Closed loop: the input (pressure) disturbance the observer assumes (Pa).
pub const CLOSED_LOOP_PRESSURE_DISTURBANCE_PA: f64 = 5_000.0;
/// Closed loop: the integral runs within this distance of the target (m): 2 % occlusion.
pub const CLOSED_LOOP_INTEGRAL_BAND_M: f64 = 0.5e-3;
/// `analyze`: targets below this occlusion are flagged as in the bellows'
/// nonlinear (unfolding) region: the paper's 35 %.
pub const NONLINEAR_OCCLUSION: f64 = 0.35;
/// `analyze`: hold pressures below this are flagged as nonlinear (Pa): the paper's −10 kPa.
pub const NONLINEAR_PRESSURE_PA: f64 = -10_000.0;
/// `plot`, `report`: PNG pixels per figure pixel.
pub const PNG_SCALE: f64 = 2.0;

/// What every output means by "occlusion".
pub const OCCLUSION_METRIC: &str = "radial: q / R0 per SPA";

/// A default's value, as [`TABLE`] lists it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// A count.
    Count(u64),
    /// A real number (SI unless the name says otherwise).
    Real(f64),
}

/// One user-facing default: the step it belongs to, the parameter, the value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// The step (`generate`, `replay`, …) or the part (`ring`, `valve`, `mock`).
    pub step: &'static str,
    /// The parameter's name, its unit in the name (SI).
    pub parameter: &'static str,
    /// The value.
    pub value: Value,
}

const fn real(step: &'static str, parameter: &'static str, value: f64) -> Entry {
    Entry {
        step,
        parameter,
        value: Value::Real(value),
    }
}

const fn count(step: &'static str, parameter: &'static str, value: u64) -> Entry {
    Entry {
        step,
        parameter,
        value: Value::Count(value),
    }
}

/// Every user-facing default, keyed by step and parameter (SI units in the names).
pub const TABLE: &[Entry] = &[
    count("ring", "spas", SPAS as u64),
    count("ring", "max_spas", MAX_SPAS as u64),
    count("ring", "seed", SEED),
    real("ring", "lumen_radius_m", LUMEN_RADIUS_M),
    real("ring", "frame_inner_radius_m", FRAME_INNER_RADIUS_M),
    real("ring", "tip_width_m", TIP_WIDTH_M),
    real("valve", "min_pa", VALVE_MIN_PA),
    real("valve", "max_pa", VALVE_MAX_PA),
    count("generate", "spas", SPAS as u64),
    count("generate", "seed", SEED),
    real("generate", "rate_hz", RATE_HZ),
    real("generate", "step_duration_secs", STEP_DURATION_SECS),
    real("generate", "frequency_cpm", WAVE_FREQUENCY_CPM),
    real("generate", "cycles", WAVE_CYCLES),
    real("generate", "baseline", WAVE_BASELINE),
    real("generate", "horizon_secs", HORIZON_SECS),
    real("generate", "terminal_weight", TERMINAL_WEIGHT),
    real("design", "occlusion", DESIGN_OCCLUSION),
    count("design", "spas", SPAS as u64),
    count("design", "seed", SEED),
    count("mock", "spas", SPAS as u64),
    count("mock", "seed", SEED),
    real("calibrate", "step_pa", STAIRCASE_STEP_PA),
    real("calibrate", "step_secs", STAIRCASE_STEP_SECS),
    real("calibrate", "sample_at_secs", STAIRCASE_SAMPLE_AT_SECS),
    real("calibrate", "rate_hz", RATE_HZ),
    count("calibrate", "seed", SEED),
    count("replay", "repeats", REPEATS as u64),
    real("replay", "rest_secs", REST_SECS),
    real("replay", "settle_secs", SETTLE_SECS),
    count("replay", "seed", SEED),
    real("replay", "horizon_secs", HORIZON_SECS),
    real("replay", "terminal_weight", TERMINAL_WEIGHT),
    real("rig", "valve_time_constant_secs", VALVE_TIME_CONSTANT_SECS),
    real("replay", "fault_tolerance_pa", FAULT_TOLERANCE_PA),
    real(
        "replay",
        "fault_tolerance_fraction",
        FAULT_TOLERANCE_FRACTION,
    ),
    real("replay", "fault_persist_secs", FAULT_PERSIST_SECS),
    real(
        "closed_loop",
        "integral_scale_m_s",
        CLOSED_LOOP_INTEGRAL_SCALE_M_S,
    ),
    real(
        "closed_loop",
        "measurement_noise_m",
        CLOSED_LOOP_MEASUREMENT_NOISE_M,
    ),
    real(
        "closed_loop",
        "pressure_disturbance_pa",
        CLOSED_LOOP_PRESSURE_DISTURBANCE_PA,
    ),
    real(
        "closed_loop",
        "integral_band_m",
        CLOSED_LOOP_INTEGRAL_BAND_M,
    ),
    real(
        "closed_loop",
        "consistency_tolerance",
        CONSISTENCY_TOLERANCE,
    ),
    real(
        "closed_loop",
        "consistency_hold_secs",
        CONSISTENCY_HOLD_SECS,
    ),
    real(
        "closed_loop",
        "consistency_steady_pa",
        CONSISTENCY_STEADY_PA,
    ),
    real("analyze", "final_window_secs", FINAL_WINDOW_SECS),
    real("analyze", "settling_band", SETTLING_BAND),
    real("analyze", "nonlinear_occlusion", NONLINEAR_OCCLUSION),
    real("analyze", "nonlinear_pressure_pa", NONLINEAR_PRESSURE_PA),
    real("identify", "plateau_secs", IDENTIFY_PLATEAU_SECS),
    real("identify", "window_secs", IDENTIFY_WINDOW_SECS),
    real("identify", "linear_min_pa", IDENTIFY_LINEAR_MIN_PA),
    count(
        "identify",
        "min_linear_plateaus",
        IDENTIFY_MIN_LINEAR_PLATEAUS as u64,
    ),
    real("plot", "png_scale", PNG_SCALE),
];

/// The default of `step`'s `parameter`, if the table has one.
pub fn get(step: &str, parameter: &str) -> Option<Value> {
    TABLE
        .iter()
        .find(|e| e.step == step && e.parameter == parameter)
        .map(|e| e.value)
}

/// The valve range as (lowest, highest) pressure (Pa).
pub fn valve_range_pa() -> (f64, f64) {
    (VALVE_MIN_PA, VALVE_MAX_PA)
}

/// `identify`'s knee in kPa, for the front ends' flags.
pub fn identify_linear_min_kpa() -> f64 {
    crate::units::pa_to_kpa(IDENTIFY_LINEAR_MIN_PA)
}

/// The staircase step in kPa, for the front ends' flags.
pub fn staircase_step_kpa() -> f64 {
    crate::units::pa_to_kpa(STAIRCASE_STEP_PA)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::kpa_to_pa;

    #[test]
    fn the_table_names_each_default_once_and_agrees_with_the_constants() {
        let mut keys: Vec<(&str, &str)> = TABLE.iter().map(|e| (e.step, e.parameter)).collect();
        keys.sort_unstable();
        let before = keys.len();
        keys.dedup();
        assert_eq!(keys.len(), before, "a key appears twice in TABLE");
        let real = |step: &str, parameter: &str| match get(step, parameter) {
            Some(Value::Real(v)) => v,
            other => panic!("{step}.{parameter}: {other:?}"),
        };
        assert_eq!(real("generate", "rate_hz"), RATE_HZ);
        assert_eq!(real("valve", "min_pa"), kpa_to_pa(-80.0));
        assert_eq!(real("valve", "max_pa"), kpa_to_pa(140.0));
        assert_eq!(get("replay", "repeats"), Some(Value::Count(1)));
        assert_eq!(get("replay", "nothing"), None);
        assert_eq!(staircase_step_kpa(), 5.0);
    }
}
