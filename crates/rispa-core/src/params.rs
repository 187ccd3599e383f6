//! Physical and controller parameters, their defaults and where each comes from.
//!
//! Every field is SI. The defaults reproduce the paper's behaviour (see
//! `DESIGN.md`, "Facts from the paper"): the paper's Table 1 is not available,
//! so each value below says how it was chosen.
//!
//! The static map of one SPA is linear,
//! $\varepsilon(p) = q_{rest}/R_0 + g\,p/(k R_0)$. Fitted in the minimax sense to
//! the paper's three static points (about 12 % at −80 kPa, 80 % at 80 kPa,
//! 100 % at 140 kPa), it is $\varepsilon(p) = 0.46 + p/250\,\mathrm{kPa}$,
//! which gives 14 %, 78 % and 102 %: within 2 % of each.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::defaults;
use crate::error::{ensure_finite, Error, Result};
use crate::geometry::RingGeometry;

/// The effective area of the paper's bellows: a 10 mm diameter (m²).
const BELLOWS_AREA_M2: f64 = std::f64::consts::PI * 0.005 * 0.005;
/// Occlusion per pascal of the minimax static fit (1/Pa): 0.004 per kPa.
const OCCLUSION_PER_PA: f64 = 0.004 / crate::units::PA_PER_KPA;
/// Occlusion of the fit at 0 kPa.
const REST_OCCLUSION: f64 = 0.46;
/// Open-loop time constant c/k (s); the LQR brings the dominant closed-loop
/// time constant to about 0.75 s, as the paper's "high viscosity" suggests.
const OPEN_LOOP_TIME_CONSTANT_SECS: f64 = 0.9;

/// One SPA modelled as a mass-spring-damper: $m\ddot q + c\dot q + k(q - q_{rest}) = g p$.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpaParams {
    /// Moving mass $m$ (kg): bellows tip plus the share of the soft layer it drags,
    /// about 20 g of silicone.
    pub mass_kg: f64,
    /// Viscous damping $c$ (N·s/m): $k$ times the 0.9 s open-loop time constant.
    pub damping_n_s_per_m: f64,
    /// Spring stiffness $k$ (N/m): $g$ divided by the static slope
    /// $dq/dp = R_0 \cdot 0.004/\mathrm{kPa}$.
    pub stiffness_n_per_m: f64,
    /// Effective area $g$ turning pressure into force (m²): the 10 mm bellows.
    pub area_m2: f64,
    /// Displacement at zero gauge pressure $q_{rest}$ (m): 46 % of $R_0$.
    pub rest_displacement_m: f64,
}

impl SpaParams {
    /// The default SPA for a ring of relaxed radius `lumen_radius_m`.
    pub fn paper(lumen_radius_m: f64) -> Self {
        let stiffness_n_per_m = BELLOWS_AREA_M2 / (lumen_radius_m * OCCLUSION_PER_PA);
        SpaParams {
            mass_kg: 0.02,
            damping_n_s_per_m: stiffness_n_per_m * OPEN_LOOP_TIME_CONSTANT_SECS,
            stiffness_n_per_m,
            area_m2: BELLOWS_AREA_M2,
            rest_displacement_m: REST_OCCLUSION * lumen_radius_m,
        }
    }

    /// Checks that each value is finite and physical.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] or [`Error::NotFinite`] naming `spa[i].field`.
    pub fn validate(&self, index: usize) -> Result<()> {
        let positive = [
            ("mass_kg", self.mass_kg, "kg"),
            ("damping_n_s_per_m", self.damping_n_s_per_m, "N·s/m"),
            ("stiffness_n_per_m", self.stiffness_n_per_m, "N/m"),
            ("area_m2", self.area_m2, "m²"),
        ];
        for (name, value, unit) in positive {
            let name = format!("spa[{index}].{name}");
            ensure_finite(&name, value)?;
            if value <= 0.0 {
                return Err(Error::invalid(
                    name,
                    value,
                    format!("a positive value ({unit})"),
                ));
            }
        }
        ensure_finite(
            &format!("spa[{index}].rest_displacement_m"),
            self.rest_displacement_m,
        )
    }
}

/// LQR weights by Bryson's rule: each weight is one over the square of the
/// largest acceptable value, $Q = \mathrm{diag}(1/q_s^2, 1/v_s^2)$, $R = 1/p_s^2$.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrWeights {
    /// Acceptable position error (m): 1 mm.
    pub position_scale_m: f64,
    /// Acceptable velocity error (m/s): 1 m/s, i.e. velocity barely weighted.
    pub velocity_scale_m_per_s: f64,
    /// Acceptable pressure correction (Pa): 6.6 kPa, which puts the dominant
    /// closed-loop time constant near 0.75 s (2 % settling near 3 s) and keeps
    /// the paper's steps inside the valve range.
    pub pressure_scale_pa: f64,
}

impl Default for LqrWeights {
    fn default() -> Self {
        LqrWeights {
            position_scale_m: 1e-3,
            velocity_scale_m_per_s: 1.0,
            pressure_scale_pa: 6.6e3,
        }
    }
}

impl LqrWeights {
    /// Checks that every scale is finite and positive.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] or [`Error::NotFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        for (name, value) in [
            ("controller.position_scale_m", self.position_scale_m),
            (
                "controller.velocity_scale_m_per_s",
                self.velocity_scale_m_per_s,
            ),
            ("controller.pressure_scale_pa", self.pressure_scale_pa),
        ] {
            ensure_finite(name, value)?;
            if value <= 0.0 {
                return Err(Error::invalid(name, value, "a positive scale"));
            }
        }
        Ok(())
    }
}

/// Everything that defines a ring: geometry, per-SPA parameters, valves, coupling, weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingParams {
    pub geometry: RingGeometry,
    /// One entry per SPA; they may differ (fabrication spread).
    pub spas: Vec<SpaParams>,
    /// Lowest valve pressure (Pa): −80 kPa vacuum.
    pub pressure_min_pa: f64,
    /// Highest valve pressure (Pa): +140 kPa.
    pub pressure_max_pa: f64,
    /// Spring between neighbouring SPAs through the soft layer (N/m); 0 as in the paper.
    pub coupling_stiffness_n_per_m: f64,
    /// Effective tip width of a bellows (m): 5.8 mm, the width that makes
    /// five SPAs the most that fit at 80 % occlusion, as the paper found.
    pub tip_width_m: f64,
    pub weights: LqrWeights,
}

impl RingParams {
    /// The paper's ring with `n_spas` identical SPAs.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for `n_spas == 0`.
    pub fn paper(n_spas: usize) -> Result<Self> {
        let geometry = RingGeometry::paper(n_spas);
        geometry.validate()?;
        let spa = SpaParams::paper(geometry.lumen_radius_m);
        Ok(RingParams {
            spas: vec![spa; n_spas],
            geometry,
            pressure_min_pa: defaults::VALVE_MIN_PA,
            pressure_max_pa: defaults::VALVE_MAX_PA,
            coupling_stiffness_n_per_m: 0.0,
            tip_width_m: defaults::TIP_WIDTH_M,
            weights: LqrWeights::default(),
        })
    }

    /// Number of SPAs.
    pub fn n_spas(&self) -> usize {
        self.geometry.n_spas
    }

    /// Checks every parameter.
    ///
    /// # Errors
    /// The first invalid value, by name.
    pub fn validate(&self) -> Result<()> {
        self.geometry.validate()?;
        if self.spas.len() != self.geometry.n_spas {
            return Err(Error::dimension(
                "spa parameter list",
                format!("{} SPAs", self.geometry.n_spas),
                format!("{} SPAs", self.spas.len()),
            ));
        }
        for (i, spa) in self.spas.iter().enumerate() {
            spa.validate(i)?;
        }
        ensure_finite("valve.pressure_min_pa", self.pressure_min_pa)?;
        ensure_finite("valve.pressure_max_pa", self.pressure_max_pa)?;
        if self.pressure_min_pa >= self.pressure_max_pa {
            return Err(Error::invalid(
                "valve.pressure_min_pa",
                self.pressure_min_pa,
                format!("below valve.pressure_max_pa = {}", self.pressure_max_pa),
            ));
        }
        ensure_finite(
            "coupling_stiffness_n_per_m",
            self.coupling_stiffness_n_per_m,
        )?;
        if self.coupling_stiffness_n_per_m < 0.0 {
            return Err(Error::invalid(
                "coupling_stiffness_n_per_m",
                self.coupling_stiffness_n_per_m,
                "zero or a positive stiffness (N/m)",
            ));
        }
        ensure_finite("tip_width_m", self.tip_width_m)?;
        if self.tip_width_m <= 0.0 {
            return Err(Error::invalid(
                "tip_width_m",
                self.tip_width_m,
                "a positive width (m)",
            ));
        }
        self.weights.validate()
    }

    /// Applies a relative fabrication spread to stiffness and area, seeded.
    ///
    /// Each SPA's $k$ and $g$ are multiplied by independent factors
    /// $1 + s\,u$ with $u$ uniform in −1…1.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `spread` is outside 0…0.5.
    pub fn with_spread(mut self, spread: f64, seed: u64) -> Result<Self> {
        ensure_finite("fabrication_spread", spread)?;
        if !(0.0..=0.5).contains(&spread) {
            return Err(Error::invalid(
                "fabrication_spread",
                spread,
                "a relative spread in 0..0.5",
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for spa in &mut self.spas {
            spa.stiffness_n_per_m *= 1.0 + spread * rng.random_range(-1.0..=1.0);
            spa.area_m2 *= 1.0 + spread * rng.random_range(-1.0..=1.0);
        }
        Ok(self)
    }
}

/// An index that two entries of a table of overrides give.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RepeatedIndex {
    /// The index given twice.
    pub index: usize,
    /// The entry (0-based, in file order) that gave it first.
    pub first_entry: usize,
    /// The entry that gave it again.
    pub second_entry: usize,
}

/// The first index that two entries of `indices` give, if any.
///
/// # Examples
/// ```
/// use rispa_core::params::first_repeated_index;
///
/// let repeat = first_repeated_index([2, 0, 2]).unwrap();
/// assert_eq!((repeat.index, repeat.first_entry, repeat.second_entry), (2, 0, 2));
/// assert!(first_repeated_index([0, 1, 2]).is_none());
/// ```
pub fn first_repeated_index(indices: impl IntoIterator<Item = usize>) -> Option<RepeatedIndex> {
    let mut seen = std::collections::BTreeMap::new();
    for (entry, index) in indices.into_iter().enumerate() {
        if let Some(&first_entry) = seen.get(&index) {
            return Some(RepeatedIndex {
                index,
                first_entry,
                second_entry: entry,
            });
        }
        seen.insert(index, entry);
    }
    None
}

/// The 1-based line of the `k`-th (0-based) `[[table]]` header of TOML
/// `text`; None when the entries are not written as headers (an inline array).
///
/// # Examples
/// ```
/// use rispa_core::params::table_header_line;
///
/// let text = "[[spa_override]]\nindex = 1\n\n[[spa_override]]\nindex = 1\n";
/// assert_eq!(table_header_line(text, "spa_override", 1), Some(4));
/// ```
pub fn table_header_line(text: &str, table: &str, k: usize) -> Option<usize> {
    let header = format!("[[{table}]]");
    text.lines()
        .enumerate()
        .filter(|(_, line)| {
            let line = line.trim_start();
            line.strip_prefix(&header)
                .is_some_and(|rest| rest.trim().is_empty() || rest.trim_start().starts_with('#'))
        })
        .nth(k)
        .map(|(number, _)| number + 1)
}

/// Optional overrides of any default, as read from a parameter file.
///
/// Every field is optional; `spa` applies to every SPA and `spa_override`
/// entries then change single SPAs by index.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamOverrides {
    pub ring: Option<RingOverrides>,
    pub spa: Option<SpaOverrides>,
    #[serde(default)]
    pub spa_override: Vec<IndexedSpaOverrides>,
    pub valve: Option<ValveOverrides>,
    pub controller: Option<WeightOverrides>,
    /// Relative fabrication spread of stiffness and area (0 = identical SPAs).
    pub fabrication_spread: Option<f64>,
}

/// Overrides of [`RingGeometry`] and ring-wide values.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingOverrides {
    pub lumen_radius_m: Option<f64>,
    pub frame_inner_radius_m: Option<f64>,
    pub first_angle_rad: Option<f64>,
    pub tip_width_m: Option<f64>,
    pub coupling_stiffness_n_per_m: Option<f64>,
}

/// Overrides of [`SpaParams`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpaOverrides {
    pub mass_kg: Option<f64>,
    pub damping_n_s_per_m: Option<f64>,
    pub stiffness_n_per_m: Option<f64>,
    pub area_m2: Option<f64>,
    pub rest_displacement_m: Option<f64>,
}

/// [`SpaOverrides`] for one SPA, by index.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IndexedSpaOverrides {
    pub index: usize,
    #[serde(flatten)]
    pub values: SpaOverrides,
}

/// Overrides of the valve range.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveOverrides {
    pub pressure_min_pa: Option<f64>,
    pub pressure_max_pa: Option<f64>,
}

/// Overrides of [`LqrWeights`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightOverrides {
    pub position_scale_m: Option<f64>,
    pub velocity_scale_m_per_s: Option<f64>,
    pub pressure_scale_pa: Option<f64>,
}

fn set(target: &mut f64, value: Option<f64>) {
    if let Some(value) = value {
        *target = value;
    }
}

impl SpaOverrides {
    fn apply(&self, spa: &mut SpaParams) {
        set(&mut spa.mass_kg, self.mass_kg);
        set(&mut spa.damping_n_s_per_m, self.damping_n_s_per_m);
        set(&mut spa.stiffness_n_per_m, self.stiffness_n_per_m);
        set(&mut spa.area_m2, self.area_m2);
        set(&mut spa.rest_displacement_m, self.rest_displacement_m);
    }
}

impl ParamOverrides {
    /// Parses overrides from TOML text (the `--params` file format).
    ///
    /// # Errors
    /// [`Error::Parse`] with the 1-based line of the problem and the first
    /// line of the TOML parser's message (unknown keys included).
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let overrides: Self = toml::from_str(text).map_err(|e| Error::Parse {
            line: e
                .span()
                .map(|span| text[..span.start].matches('\n').count() + 1),
            message: e
                .message()
                .lines()
                .next()
                .unwrap_or("invalid TOML")
                .to_string(),
        })?;
        overrides.check_unique_overrides(Some(text))?;
        Ok(overrides)
    }

    /// Refuses an SPA given two `[[spa_override]]` entries (the second would
    /// silently win), naming the index and, from the TOML `text`, the line.
    fn check_unique_overrides(&self, text: Option<&str>) -> Result<()> {
        let indices = self.spa_override.iter().map(|o| o.index);
        let Some(repeat) = first_repeated_index(indices) else {
            return Ok(());
        };
        let line_of = |k: usize| text.and_then(|t| table_header_line(t, "spa_override", k));
        let also = line_of(repeat.first_entry)
            .map_or(format!("entry {}", repeat.first_entry), |l| {
                format!("line {l}")
            });
        Err(Error::Parse {
            line: line_of(repeat.second_entry),
            message: format!(
                "[[spa_override]] index = {} is given twice (also at {also}): give each SPA at most one override",
                repeat.index
            ),
        })
    }

    /// Builds the paper's defaults for `n_spas` SPAs, applies these overrides and validates.
    ///
    /// A changed lumen radius rescales the default SPA (its stiffness and rest
    /// displacement follow $R_0$) before any SPA override applies.
    ///
    /// # Errors
    /// An out-of-range index or the first invalid value, by name.
    pub fn build(&self, n_spas: usize, seed: u64) -> Result<RingParams> {
        let mut params = RingParams::paper(n_spas)?;
        if let Some(ring) = &self.ring {
            set(&mut params.geometry.lumen_radius_m, ring.lumen_radius_m);
            ensure_finite("ring.lumen_radius_m", params.geometry.lumen_radius_m)?;
            if ring.lumen_radius_m.is_some() && ring.frame_inner_radius_m.is_none() {
                params.geometry.frame_inner_radius_m = params.geometry.lumen_radius_m * 1.04;
            }
            set(
                &mut params.geometry.frame_inner_radius_m,
                ring.frame_inner_radius_m,
            );
            set(&mut params.geometry.first_angle_rad, ring.first_angle_rad);
            set(&mut params.tip_width_m, ring.tip_width_m);
            set(
                &mut params.coupling_stiffness_n_per_m,
                ring.coupling_stiffness_n_per_m,
            );
            params.geometry.validate()?;
            params.spas = vec![SpaParams::paper(params.geometry.lumen_radius_m); n_spas];
        }
        if let Some(spa) = &self.spa {
            for target in &mut params.spas {
                spa.apply(target);
            }
        }
        self.check_unique_overrides(None)?;
        for entry in &self.spa_override {
            if entry.index >= n_spas {
                return Err(Error::invalid(
                    "spa_override.index",
                    entry.index as f64,
                    format!("an SPA index in 0..{}", n_spas.saturating_sub(1)),
                ));
            }
            entry.values.apply(&mut params.spas[entry.index]);
        }
        if let Some(valve) = &self.valve {
            set(&mut params.pressure_min_pa, valve.pressure_min_pa);
            set(&mut params.pressure_max_pa, valve.pressure_max_pa);
        }
        if let Some(weights) = &self.controller {
            set(
                &mut params.weights.position_scale_m,
                weights.position_scale_m,
            );
            set(
                &mut params.weights.velocity_scale_m_per_s,
                weights.velocity_scale_m_per_s,
            );
            set(
                &mut params.weights.pressure_scale_pa,
                weights.pressure_scale_pa,
            );
        }
        params.validate()?;
        match self.fabrication_spread {
            Some(spread) => params.with_spread(spread, seed),
            None => Ok(params),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        RingParams::paper(5).unwrap().validate().unwrap();
        assert!(RingParams::paper(0).is_err());
    }

    #[test]
    fn negative_mass_and_nan_are_rejected_by_name() {
        let overrides = ParamOverrides {
            spa: Some(SpaOverrides {
                mass_kg: Some(-1.0),
                ..Default::default()
            }),
            ..Default::default()
        };
        let err = overrides.build(5, 0).unwrap_err().to_string();
        assert!(err.contains("spa[0].mass_kg"), "{err}");
        let overrides = ParamOverrides {
            spa_override: vec![IndexedSpaOverrides {
                index: 3,
                values: SpaOverrides {
                    stiffness_n_per_m: Some(f64::NAN),
                    ..Default::default()
                },
            }],
            ..Default::default()
        };
        let err = overrides.build(5, 0).unwrap_err().to_string();
        assert!(err.contains("spa[3].stiffness_n_per_m"), "{err}");
    }

    #[test]
    fn spread_is_seeded_and_bounded() {
        let a = RingParams::paper(5).unwrap().with_spread(0.04, 7).unwrap();
        let b = RingParams::paper(5).unwrap().with_spread(0.04, 7).unwrap();
        assert_eq!(a, b);
        let nominal = SpaParams::paper(0.025);
        for spa in &a.spas {
            let ratio = spa.stiffness_n_per_m / nominal.stiffness_n_per_m;
            assert!((0.96..=1.04).contains(&ratio));
        }
        assert_ne!(a.spas[0], a.spas[1]);
    }
}
