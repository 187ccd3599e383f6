//! What the check after a vent found ([`VentCheck`]): the data a failed
//! vent's error carries, apart from the watch that makes it
//! ([`crate::release`]).

use serde::{Deserialize, Serialize};

use rispa_core::units::pa_to_kpa;

/// What the check after a vent found (the default: nothing checked, so not vented).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VentCheck {
    /// Every channel read within the tolerance of 0 kPa for the persistence.
    pub vented: bool,
    /// The channels that did not (empty when `vented`).
    pub not_vented: Vec<usize>,
    /// The last feedback of every channel (Pa); empty if none was read.
    pub last_pressure_pa: Vec<f64>,
    /// How long the check read the feedback (s).
    pub check_secs: f64,
    /// Why the vent command itself failed, if it did.
    pub vent_error: Option<String>,
    /// Why the feedback could not be read, if it could not.
    pub read_error: Option<String>,
}

impl VentCheck {
    /// The one line a front end prints for a failed vent; `None` when it vented.
    pub fn failure(&self) -> Option<String> {
        if self.vented {
            return None;
        }
        let mut line = if self.not_vented.is_empty() {
            "vent NOT VERIFIED: the valve feedback could not be read".to_string()
        } else {
            let channels: Vec<String> = self
                .not_vented
                .iter()
                .map(|&c| match self.last_pressure_pa.get(c) {
                    Some(&p) => format!("SPA {c} at {:.1} kPa", pa_to_kpa(p)),
                    None => format!("SPA {c}"),
                })
                .collect();
            format!(
                "vent FAILED: {} {:.2} s after the vent",
                channels.join(", "),
                self.check_secs
            )
        };
        if let Some(e) = &self.vent_error {
            line.push_str(&format!(" (the vent command failed: {e})"));
        }
        if let Some(e) = &self.read_error {
            line.push_str(&format!(" (reading the feedback failed: {e})"));
        }
        line.push_str("; valves may still hold pressure: cut the supply and check by gauge");
        Some(line)
    }
}
