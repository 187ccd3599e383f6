//! A trajectory from arrays in the file's own units (what `write_trajectory`
//! and `Trajectory.from_arrays` take in Python).
//!
//! The caller gives the sample times, the reference occlusion and the
//! pressures; the state is given too (occlusion or displacement, optionally
//! velocity) or simulated: the linear model's open-loop response to the
//! pressures held between samples (exact zero-order hold,
//! [`rispa_core::simulate::open_loop`]), from rest at the first reference.
//! Every array is checked with a message that names it, its index and what
//! is allowed.

use rispa_core::generate::RingSpec;
use rispa_core::model::RingModel;
use rispa_core::scenario::check_occlusion;
use rispa_core::simulate::open_loop;
use rispa_core::trajectory::{
    central_differences, median_rate_hz, Event, EventKind, Sample, Trajectory,
};
use rispa_core::units::{kpa_to_pa, mm_to_m, pa_to_kpa, NANOS_PER_SEC};
use serde_json::json;

use rispa_mcap::error::{Error, Result};
use rispa_mcap::provenance::{Attachment, Invocation, Provenance};
use rispa_mcap::TrajectoryFile;

/// Rows of per-SPA values, one row per sample.
pub type Rows = Vec<Vec<f64>>;

/// A trajectory as arrays (edge units); see the [module docs](self).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrajectoryArrays {
    /// Strictly increasing sample times since the start (s), N of them.
    pub time_secs: Vec<f64>,
    /// Desired occlusion ratio per SPA (0…1), N × n.
    pub reference_occlusion: Rows,
    /// Pressure command per SPA (kPa), N × n, inside the valve range.
    pub pressure_kpa: Rows,
    /// Occlusion ratio per SPA, N × n (the state, if given).
    pub occlusion: Option<Rows>,
    /// Radial inward displacement per SPA (mm), N × n (the state, if given).
    pub displacement_mm: Option<Rows>,
    /// Radial inward velocity (mm/s), N × n.
    pub velocity_mm_s: Option<Rows>,
    /// Desired displacement (mm), N × n; default `reference_occlusion · R0`.
    pub reference_displacement_mm: Option<Rows>,
    /// Clamp flags, N × n; default none.
    pub clamped: Option<Vec<Vec<bool>>>,
    /// Events; default a start and a stop.
    pub events: Option<Vec<Event>>,
    /// Nominal output rate (Hz); default the inverse median interval.
    pub rate_hz: Option<f64>,
}

fn input(what: String, why: impl Into<String>) -> Error {
    Error::InvalidInput {
        what,
        why: why.into(),
    }
}

/// Whether `time_secs` is a time a file can hold.
fn time_fits(time_secs: f64) -> bool {
    time_secs.is_finite() && time_secs >= 0.0 && time_secs * NANOS_PER_SEC < u64::MAX as f64
}

/// Checks that `rows` is N × n and finite.
fn check_rows(name: &str, rows: &Rows, big_n: usize, n: usize) -> Result<()> {
    if rows.len() != big_n || rows.iter().any(|r| r.len() != n) {
        let got = match rows.iter().find(|r| r.len() != n) {
            Some(r) if rows.len() == big_n => format!("a row of {} values", r.len()),
            _ => format!("{} rows", rows.len()),
        };
        return Err(input(
            name.to_string(),
            format!(
                "expected shape ({big_n}, {n}) (one row per sample, one column per SPA), got {got}"
            ),
        ));
    }
    for (k, row) in rows.iter().enumerate() {
        for (i, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(input(format!("{name}[{k}, {i}] = {v}"), "a finite number"));
            }
        }
    }
    Ok(())
}

impl TrajectoryArrays {
    /// Checks the arrays against the ring `spec` and builds the trajectory file.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the array (and index) that is wrong;
    /// the ring's errors; the open-loop simulation's.
    pub fn build(&self, spec: &RingSpec, invocation: Invocation) -> Result<TrajectoryFile> {
        self.check_times()?;
        let big_n = self.time_secs.len();
        let n = self.check_reference()?;
        let params = spec.build(Some(n))?;
        if params.n_spas() != n {
            return Err(input(
                "params".into(),
                format!(
                    "it describes {} SPAs, reference_occlusion has {n} columns",
                    params.n_spas()
                ),
            ));
        }
        let model = RingModel::new(params)?;
        let r0 = model.params().geometry.lumen_radius_m;
        let pressure_pa = self.check_pressures(&model, n)?;
        self.check_optional_shapes(big_n, n)?;
        let (displacement_m, velocity_m_per_s, state_source) =
            self.state(&model, &pressure_pa, r0)?;
        let samples = (0..big_n)
            .map(|k| self.sample(k, n, r0, &pressure_pa, &displacement_m, &velocity_m_per_s))
            .collect();
        let events = self.events_for(n, big_n)?;
        let rate_hz = match self.rate_hz {
            Some(rate) if rate.is_finite() && rate > 0.0 => rate,
            Some(rate) => {
                return Err(input(format!("rate_hz = {rate}"), "a positive rate (Hz)"));
            }
            None => median_rate_hz(&self.time_secs),
        };
        let mut provenance = Provenance::new("arrays", invocation, n);
        provenance.parameters = Some(model.params().clone());
        provenance.controller =
            Some(json!({ "kind": "external", "note": "pressures given by the caller" }));
        provenance.scenario = Some(json!({ "kind": "arrays", "state": state_source }));
        provenance.seed = Some(spec.seed);
        provenance.rate_hz = Some(rate_hz);
        let trajectory = Trajectory {
            lumen_radius_m: r0,
            spa_angles_rad: model.params().geometry.spa_angles_rad(),
            rate_hz,
            samples,
            events,
        };
        let mut attachments: Vec<Attachment> = Vec::new();
        if let rispa_core::generate::ParamsSource::Overrides(overrides) = &spec.params {
            attachments.push(Attachment::json("params.json", overrides)?);
        }
        Ok(TrajectoryFile {
            trajectory,
            provenance,
            attachments,
        })
    }

    /// Times: non-empty, each one a file can hold, strictly increasing.
    fn check_times(&self) -> Result<()> {
        let times = &self.time_secs;
        if times.is_empty() {
            return Err(input(
                "time_secs".into(),
                "a non-empty 1-D array of times (s)",
            ));
        }
        for (k, &t) in times.iter().enumerate() {
            if !time_fits(t) {
                return Err(input(
                    format!("time_secs[{k}] = {t}"),
                    "a finite time >= 0 s",
                ));
            }
            if k > 0 && t <= times[k - 1] {
                return Err(input(
                    format!("time_secs[{k}] = {t}"),
                    format!("times must increase (the previous is {})", times[k - 1]),
                ));
            }
        }
        Ok(())
    }

    /// The reference: one row per time, occlusions in 0…1; returns n.
    fn check_reference(&self) -> Result<usize> {
        let big_n = self.time_secs.len();
        let n = self.reference_occlusion.first().map(Vec::len).unwrap_or(0);
        if self.reference_occlusion.len() != big_n || n == 0 {
            return Err(input(
                "reference_occlusion".into(),
                format!("expected shape ({big_n}, n): one row per sample in time_secs, one column per SPA"),
            ));
        }
        check_rows("reference_occlusion", &self.reference_occlusion, big_n, n)?;
        for (k, row) in self.reference_occlusion.iter().enumerate() {
            for (i, &o) in row.iter().enumerate() {
                check_occlusion(&format!("reference_occlusion[{k}, {i}]"), o)?;
            }
        }
        Ok(n)
    }

    /// The pressures, inside the ring's valve range, in Pa.
    fn check_pressures(&self, model: &RingModel, n: usize) -> Result<Rows> {
        let big_n = self.time_secs.len();
        let (low_kpa, high_kpa) = (
            pa_to_kpa(model.params().pressure_min_pa),
            pa_to_kpa(model.params().pressure_max_pa),
        );
        check_rows("pressure_kpa", &self.pressure_kpa, big_n, n)?;
        let slack_kpa = 1e-9 * (high_kpa - low_kpa);
        for (k, row) in self.pressure_kpa.iter().enumerate() {
            for (i, &p) in row.iter().enumerate() {
                if p < low_kpa - slack_kpa || p > high_kpa + slack_kpa {
                    return Err(input(
                        format!("pressure_kpa[{k}, {i}] = {p}"),
                        format!("a pressure inside the ring's valve range {low_kpa}..{high_kpa} kPa (params valve.pressure_min_pa / pressure_max_pa)"),
                    ));
                }
            }
        }
        Ok(self
            .pressure_kpa
            .iter()
            .map(|row| row.iter().map(|&p| kpa_to_pa(p)).collect())
            .collect())
    }

    /// The optional arrays, each N × n when given.
    fn check_optional_shapes(&self, big_n: usize, n: usize) -> Result<()> {
        for (name, rows) in [
            ("occlusion", &self.occlusion),
            ("displacement_mm", &self.displacement_mm),
            ("velocity_mm_s", &self.velocity_mm_s),
            ("reference_displacement_mm", &self.reference_displacement_mm),
        ] {
            if let Some(rows) = rows {
                check_rows(name, rows, big_n, n)?;
            }
        }
        if let Some(clamped) = &self.clamped {
            if clamped.len() != big_n || clamped.iter().any(|r| r.len() != n) {
                return Err(input(
                    "clamped".into(),
                    format!(
                        "expected shape ({big_n}, {n}) (one row per sample, one column per SPA)"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Sample `k` from the arrays (SI).
    fn sample(
        &self,
        k: usize,
        n: usize,
        r0: f64,
        pressure_pa: &Rows,
        displacement_m: &Rows,
        velocity_m_per_s: &Rows,
    ) -> Sample {
        Sample {
            time_secs: self.time_secs[k],
            reference_occlusion: self.reference_occlusion[k].clone(),
            reference_displacement_m: match &self.reference_displacement_mm {
                Some(d) => d[k].iter().map(|&v| mm_to_m(v)).collect(),
                None => self.reference_occlusion[k].iter().map(|o| o * r0).collect(),
            },
            pressure_pa: pressure_pa[k].clone(),
            clamped: match &self.clamped {
                Some(c) => c[k].clone(),
                None => vec![false; n],
            },
            occlusion: match &self.occlusion {
                Some(o) => o[k].clone(),
                None => displacement_m[k].iter().map(|q| q / r0).collect(),
            },
            displacement_m: displacement_m[k].clone(),
            velocity_m_per_s: velocity_m_per_s[k].clone(),
        }
    }

    /// Displacement (m) and velocity (m/s) per sample: given, derived or simulated.
    fn state(
        &self,
        model: &RingModel,
        pressure_pa: &Rows,
        r0: f64,
    ) -> Result<(Rows, Rows, &'static str)> {
        let to_si = |rows: &Rows| -> Rows {
            // mm → m and mm/s → m/s are the same factor.
            rows.iter()
                .map(|row| row.iter().map(|&v| mm_to_m(v)).collect())
                .collect()
        };
        let n = model.n_spas();
        let big_n = self.time_secs.len();
        let given: Option<Rows> = match (&self.displacement_mm, &self.occlusion) {
            (Some(d), _) => Some(to_si(d)),
            (None, Some(o)) => Some(
                o.iter()
                    .map(|row| row.iter().map(|v| v * r0).collect())
                    .collect(),
            ),
            (None, None) => None,
        };
        if let Some(displacement_m) = given {
            let velocity_m_per_s = match &self.velocity_mm_s {
                Some(v) => to_si(v),
                None => {
                    let columns: Vec<Vec<f64>> = (0..n)
                        .map(|i| {
                            let column: Vec<f64> = displacement_m.iter().map(|r| r[i]).collect();
                            central_differences(&self.time_secs, &column)
                        })
                        .collect();
                    (0..big_n)
                        .map(|k| (0..n).map(|i| columns[i][k]).collect())
                        .collect()
                }
            };
            return Ok((displacement_m, velocity_m_per_s, "given"));
        }
        let start: Vec<f64> = self.reference_occlusion[0].iter().map(|o| o * r0).collect();
        let states = open_loop(model, &self.time_secs, pressure_pa, &start)?;
        let velocity_m_per_s = match &self.velocity_mm_s {
            Some(v) => to_si(v),
            None => states.iter().map(|(_, v)| v.clone()).collect(),
        };
        Ok((
            states.into_iter().map(|(q, _)| q).collect(),
            velocity_m_per_s,
            "simulated: open-loop response of the model to pressure_kpa (zero-order hold), from rest at the first reference",
        ))
    }

    /// The events given (checked), or a start and a stop.
    fn events_for(&self, n: usize, big_n: usize) -> Result<Vec<Event>> {
        let times = &self.time_secs;
        match &self.events {
            Some(events) => {
                for (index, event) in events.iter().enumerate() {
                    if !time_fits(event.time_secs) {
                        return Err(input(
                            format!("events[{index}].time_secs = {}", event.time_secs),
                            "a time >= 0 s",
                        ));
                    }
                    if let Some(spa) = event.spa {
                        if spa >= n {
                            return Err(input(
                                format!("events[{index}].spa = {spa}"),
                                format!("an SPA index in 0..{}", n - 1),
                            ));
                        }
                    }
                }
                Ok(events.clone())
            }
            None => Ok(vec![
                Event {
                    time_secs: times[0],
                    kind: EventKind::Start,
                    spa: None,
                    message: format!("start: {big_n} samples written from arrays, {n} SPAs"),
                },
                Event {
                    time_secs: times[big_n - 1],
                    kind: EventKind::Stop,
                    spa: None,
                    message: format!("stop: {big_n} samples"),
                },
            ]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arrays(n: usize, big_n: usize) -> TrajectoryArrays {
        TrajectoryArrays {
            time_secs: (0..big_n).map(|k| k as f64 * 0.05).collect(),
            reference_occlusion: vec![vec![0.5; n]; big_n],
            pressure_kpa: vec![vec![10.0; n]; big_n],
            ..TrajectoryArrays::default()
        }
    }

    #[test]
    fn the_open_loop_state_settles_on_the_static_map() {
        let file = arrays(3, 200)
            .build(&RingSpec::default(), Invocation::library())
            .unwrap();
        let last = file.trajectory.samples.last().unwrap();
        // 10 kPa holds 0.46 + 10/250 = 0.50 on the default static map.
        assert!(
            (last.occlusion[0] - 0.5).abs() < 1e-3,
            "{}",
            last.occlusion[0]
        );
        assert_eq!(file.trajectory.events.len(), 2);
    }

    #[test]
    fn bad_arrays_are_named_with_their_index() {
        let spec = RingSpec::default();
        let mut bad = arrays(2, 4);
        bad.pressure_kpa[2][1] = 150.0;
        let err = bad
            .build(&spec, Invocation::library())
            .unwrap_err()
            .to_string();
        assert!(err.contains("pressure_kpa[2, 1] = 150"), "{err}");
        let mut bad = arrays(2, 4);
        bad.time_secs[2] = 0.01;
        let err = bad
            .build(&spec, Invocation::library())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("time_secs[2]") && err.contains("increase"),
            "{err}"
        );
        let mut bad = arrays(2, 4);
        bad.occlusion = Some(vec![vec![0.1; 3]; 4]);
        let err = bad
            .build(&spec, Invocation::library())
            .unwrap_err()
            .to_string();
        assert!(err.contains("occlusion") && err.contains("(4, 2)"), "{err}");
    }
}
