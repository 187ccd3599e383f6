//! Unit conversions between the SI core and the edges (mm, kPa, percent, ns).
//!
//! Every conversion factor of the project lives here; a bare `1000.0` anywhere
//! else is a smell.

/// Millimetres in one metre.
pub const MM_PER_M: f64 = 1000.0;
/// Pascals in one kilopascal.
pub const PA_PER_KPA: f64 = 1000.0;
/// Nanoseconds in one second.
pub const NANOS_PER_SEC: f64 = 1e9;
/// Seconds in one minute.
pub const SECS_PER_MIN: f64 = 60.0;
/// Percent in one ratio (occlusion 0.8 is 80 %).
pub const PERCENT_PER_RATIO: f64 = 100.0;

/// Metres to millimetres.
pub fn m_to_mm(length_m: f64) -> f64 {
    length_m * MM_PER_M
}

/// Millimetres to metres.
pub fn mm_to_m(length_mm: f64) -> f64 {
    length_mm / MM_PER_M
}

/// Pascals to kilopascals.
pub fn pa_to_kpa(pressure_pa: f64) -> f64 {
    pressure_pa / PA_PER_KPA
}

/// Kilopascals to pascals.
pub fn kpa_to_pa(pressure_kpa: f64) -> f64 {
    pressure_kpa * PA_PER_KPA
}

/// Seconds to whole nanoseconds (rounded to the nearest nanosecond).
pub fn secs_to_nanos(time_secs: f64) -> u64 {
    (time_secs * NANOS_PER_SEC).round().max(0.0) as u64
}

/// Nanoseconds to seconds.
pub fn nanos_to_secs(time_ns: u64) -> f64 {
    time_ns as f64 / NANOS_PER_SEC
}

/// Cycles per minute to hertz.
pub fn cpm_to_hz(frequency_cpm: f64) -> f64 {
    frequency_cpm / SECS_PER_MIN
}

/// A ratio (occlusion 0 … 1) as a percentage, for figures and tables.
pub fn ratio_to_percent(ratio: f64) -> f64 {
    ratio * PERCENT_PER_RATIO
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        assert_eq!(mm_to_m(m_to_mm(0.025)), 0.025);
        assert_eq!(pa_to_kpa(kpa_to_pa(140.0)), 140.0);
        assert_eq!(secs_to_nanos(1.5), 1_500_000_000);
        assert_eq!(nanos_to_secs(2_000_000_000), 2.0);
        assert_eq!(cpm_to_hz(3.0), 0.05);
        assert_eq!(ratio_to_percent(0.8), 80.0);
    }
}
