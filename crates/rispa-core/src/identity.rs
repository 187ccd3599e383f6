//! Who a rig is, as rigs report it and calibrations and recordings record it.
//!
//! Plain data with no I/O: the rigs (`rispa-hw`) say who they are, the
//! calibration (`rispa-analysis`) and every recording (`rispa-lab`) carry it.

/// Who a rig is: what kind, which one, how many channels.
///
/// Calibrations and recordings carry it, so that a calibration made on one
/// rig is refused on another.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RigIdentity {
    /// The kind of rig: `mock`, `i2c`, or `unknown`.
    pub kind: String,
    /// The rig's name (the rig configuration's `name`; `mock` for the mock rig).
    pub name: String,
    /// Number of channels (SPAs).
    pub n_channels: usize,
    /// What tells two rigs of the same kind and name apart: the mock's seed
    /// (`seed=7`), which fixes its SPAs and sensors; empty for a real rig,
    /// whose configuration name is its identity.
    pub instance: String,
}

impl RigIdentity {
    /// An identity for a rig that does not say who it is.
    pub fn unknown(n_channels: usize) -> Self {
        Self {
            kind: "unknown".into(),
            name: "unknown".into(),
            n_channels,
            instance: String::new(),
        }
    }
}

impl core::fmt::Display for RigIdentity {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} rig '{}'", self.kind, self.name)?;
        if !self.instance.is_empty() {
            write!(f, " ({})", self.instance)?;
        }
        write!(f, " with {} channels", self.n_channels)
    }
}
