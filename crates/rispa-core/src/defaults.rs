//! The one table of defaults: every default the CLI (clap's `default_value_t`),
//! the Python signatures and the library read.
//!
//! Values are SI; the front ends convert at the edge (kPa for pressures on the
//! command line and in Python). Each entry says where it comes from. The
//! physical parameters of an SPA (mass, stiffness, ...) are derived in
//! [`crate::params`] from the facts below; they are not user-facing flags.
//!
//! [`TABLE`] lists the user-facing ones by name, so that Python (as
//! `rispa.DEFAULTS`) and the tests can check every signature against it.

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

/// Every user-facing default by the name a front end gives it (SI units in the names).
pub const TABLE: &[(&str, Value)] = &[
    ("spas", Value::Count(SPAS as u64)),
    ("max_spas", Value::Count(MAX_SPAS as u64)),
    ("seed", Value::Count(SEED)),
    ("rate_hz", Value::Real(RATE_HZ)),
    ("step_duration_secs", Value::Real(STEP_DURATION_SECS)),
    ("frequency_cpm", Value::Real(WAVE_FREQUENCY_CPM)),
    ("cycles", Value::Real(WAVE_CYCLES)),
    ("baseline", Value::Real(WAVE_BASELINE)),
    ("design_occlusion", Value::Real(DESIGN_OCCLUSION)),
    ("valve_min_pa", Value::Real(VALVE_MIN_PA)),
    ("valve_max_pa", Value::Real(VALVE_MAX_PA)),
    ("lumen_radius_m", Value::Real(LUMEN_RADIUS_M)),
    ("tip_width_m", Value::Real(TIP_WIDTH_M)),
    ("step_pa", Value::Real(STAIRCASE_STEP_PA)),
    ("step_secs", Value::Real(STAIRCASE_STEP_SECS)),
    ("sample_at_secs", Value::Real(STAIRCASE_SAMPLE_AT_SECS)),
    ("repeats", Value::Count(REPEATS as u64)),
    ("rest_secs", Value::Real(REST_SECS)),
    ("settle_secs", Value::Real(SETTLE_SECS)),
    ("final_window_secs", Value::Real(FINAL_WINDOW_SECS)),
    ("settling_band", Value::Real(SETTLING_BAND)),
    ("horizon_secs", Value::Real(HORIZON_SECS)),
    ("terminal_weight", Value::Real(TERMINAL_WEIGHT)),
];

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
        let mut names: Vec<&str> = TABLE.iter().map(|(name, _)| *name).collect();
        names.sort_unstable();
        let before = names.len();
        names.dedup();
        assert_eq!(names.len(), before, "a name appears twice in TABLE");
        let real = |name: &str| match TABLE.iter().find(|(n, _)| *n == name) {
            Some((_, Value::Real(v))) => *v,
            other => panic!("{name}: {other:?}"),
        };
        assert_eq!(real("rate_hz"), RATE_HZ);
        assert_eq!(real("valve_min_pa"), kpa_to_pa(-80.0));
        assert_eq!(real("valve_max_pa"), kpa_to_pa(140.0));
        assert_eq!(staircase_step_kpa(), 5.0);
    }
}
