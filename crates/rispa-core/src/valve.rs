//! A proportional valve as a first-order lag with a slew limit,
//! $\dot p = \mathrm{clamp}((p^\ast - p)/\tau, -S, S)$, solved exactly over
//! a step of a held set-point $p^\ast$: the pressure first moves at the slew
//! rate $S$ while the gap exceeds $S\tau$, then decays exponentially.

/// The pressure (Pa) `dt_secs` after `pressure_pa`, with the set-point held
/// at `set_point_pa`, time constant `tau_secs` and slew limit
/// `slew_pa_per_s` (0 or less: none).
pub fn slewed_lag(
    pressure_pa: f64,
    set_point_pa: f64,
    tau_secs: f64,
    slew_pa_per_s: f64,
    dt_secs: f64,
) -> f64 {
    let gap = set_point_pa - pressure_pa;
    if tau_secs <= 0.0 {
        return set_point_pa;
    }
    let linear_gap = slew_pa_per_s * tau_secs;
    if slew_pa_per_s <= 0.0 || gap.abs() <= linear_gap {
        return set_point_pa - gap * (-dt_secs / tau_secs).exp();
    }
    // At the slew rate until the gap is down to S·τ, then the lag.
    let slewing_secs = (gap.abs() - linear_gap) / slew_pa_per_s;
    if slewing_secs >= dt_secs {
        return pressure_pa + gap.signum() * slew_pa_per_s * dt_secs;
    }
    set_point_pa - gap.signum() * linear_gap * (-(dt_secs - slewing_secs) / tau_secs).exp()
}

#[cfg(test)]
mod tests {
    use super::slewed_lag;

    /// Many small steps of the same law (lag, then clamp) converge to the exact step.
    fn fine(p0: f64, target: f64, tau: f64, slew: f64, dt: f64) -> f64 {
        let n = 20_000;
        let h = dt / f64::from(n);
        let mut p = p0;
        for _ in 0..n {
            let next = target + (p - target) * (-h / tau).exp();
            p += (next - p).clamp(-slew * h, slew * h);
        }
        p
    }

    #[test]
    fn the_exact_step_matches_the_limit_of_small_steps() {
        for (p0, target, tau, slew, dt) in [
            (0.0, 140e3, 0.03, 2e6, 0.05),
            (0.0, 20e3, 0.03, 2e6, 0.05),
            (100e3, -80e3, 0.2, 1e5, 0.05),
            (100e3, -80e3, 0.2, 1e5, 3.0),
            (10e3, 12e3, 0.2, 1e5, 0.05),
            (0.0, 50e3, 0.1, 0.0, 0.05),
        ] {
            let exact = slewed_lag(p0, target, tau, slew, dt);
            let steps = if slew > 0.0 {
                fine(p0, target, tau, slew, dt)
            } else {
                target + (p0 - target) * (-dt / tau).exp()
            };
            assert!(
                (exact - steps).abs() < 1e-3 * (target - p0).abs().max(1.0),
                "{p0} → {target}: {exact} vs {steps}"
            );
        }
        // No time constant: at once.
        assert_eq!(slewed_lag(1.0, 5.0, 0.0, 0.0, 0.05), 5.0);
    }
}
