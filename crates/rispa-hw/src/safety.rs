//! The one place where the valve range is enforced, and where every exit path vents.
//!
//! [`SafeRig`] wraps any [`Rig`]:
//!
//! - **Range.** Every command is checked against [`ValveLimits`] (−80 … 140 kPa
//!   by default, the paper's proportional valves) *before* anything is sent: a
//!   command vector with one value out of range (or NaN, or the wrong length)
//!   is rejected whole with [`Error::OutOfRange`] /
//!   [`Error::DimensionMismatch`], no valve moves, and the rejection is logged.
//!   It rejects rather than clamps: a trajectory that leaves the range is a
//!   bug upstream (the controller in `rispa-core` clamps, visibly, before
//!   this point), and silently clamping here would hide it.
//! - **Venting.** Every way out sets all channels to 0 kPa gauge and says so
//!   in the log ([`log`] crate, and an optional listener that e.g. the replay
//!   loop turns into `/rispa/log` entries):
//!   - the normal end: call [`SafeRig::vent`] with [`VentReason::Finished`];
//!   - Ctrl-C / SIGTERM: the signal handler sets a flag, the loop calls
//!     [`SafeRig::vent`] with [`VentReason::Signal`];
//!   - an error from the hardware: `SafeRig` vents by itself
//!     ([`VentReason::Error`]) before returning the error;
//!   - a panic: the unwinding drops the `SafeRig`, whose `Drop` vents
//!     ([`VentReason::Panic`]); this needs `panic = "unwind"` (Rust's default);
//!   - any other drop ([`VentReason::Drop`]).
//!
//!   Only [`std::process::exit`] and `panic = "abort"` skip destructors: vent
//!   (or drop the rig) before calling `exit`.
//! - **Latch.** After a vent the rig refuses commands ([`Error::Vented`])
//!   until [`SafeRig::rearm`] is called, so a vented rig cannot be moved by a
//!   stray command; readings still work.

use core::fmt;

use rispa_core::units::pa_to_kpa;

use crate::error::{Error, Result};
use crate::traits::{Rig, RigReading};

/// The allowed gauge-pressure range of the valves (Pa); 0 Pa (vent) always lies inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveLimits {
    min_pa: f64,
    max_pa: f64,
}

impl ValveLimits {
    /// The paper's valve range: −80 kPa (vacuum) … +140 kPa.
    pub fn paper() -> Self {
        Self {
            min_pa: rispa_core::defaults::VALVE_MIN_PA,
            max_pa: rispa_core::defaults::VALVE_MAX_PA,
        }
    }

    /// A range from `min_pa` to `max_pa` (Pa).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] unless both are finite and `min_pa < 0 < max_pa`
    /// (venting to 0 Pa must be allowed).
    ///
    /// # Examples
    /// ```
    /// use rispa_hw::ValveLimits;
    /// let limits = ValveLimits::new(-50e3, 100e3)?;
    /// assert!(limits.check(0, 120e3).is_err());
    /// assert!(ValveLimits::new(10e3, 100e3).is_err());
    /// # Ok::<(), rispa_hw::Error>(())
    /// ```
    pub fn new(min_pa: f64, max_pa: f64) -> Result<Self> {
        if !(min_pa.is_finite() && max_pa.is_finite() && min_pa < 0.0 && max_pa > 0.0) {
            return Err(Error::InvalidSetting {
                what: "valve limits (kPa)",
                value: format!("{} … {}", pa_to_kpa(min_pa), pa_to_kpa(max_pa)),
                allowed: "finite, with min < 0 < max so that venting to 0 kPa is allowed",
            });
        }
        Ok(Self { min_pa, max_pa })
    }

    /// The lowest allowed pressure (Pa).
    pub fn min_pa(&self) -> f64 {
        self.min_pa
    }

    /// The highest allowed pressure (Pa).
    pub fn max_pa(&self) -> f64 {
        self.max_pa
    }

    /// Whether `pressure_pa` is inside the range (NaN is not).
    pub fn contains(&self, pressure_pa: f64) -> bool {
        pressure_pa >= self.min_pa && pressure_pa <= self.max_pa
    }

    /// Checks one command for `channel`.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] when `pressure_pa` is outside the range or not finite.
    pub fn check(&self, channel: usize, pressure_pa: f64) -> Result<()> {
        if self.contains(pressure_pa) {
            Ok(())
        } else {
            Err(Error::OutOfRange {
                channel,
                pressure_pa,
                min_pa: self.min_pa,
                max_pa: self.max_pa,
            })
        }
    }

    /// Checks a whole command vector, one value per channel.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for the first value outside the range.
    pub fn check_all(&self, pressures_pa: &[f64]) -> Result<()> {
        pressures_pa
            .iter()
            .enumerate()
            .try_for_each(|(channel, &p)| self.check(channel, p))
    }
}

impl Default for ValveLimits {
    /// The paper's range, [`ValveLimits::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

/// Why a rig was vented; part of the log entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VentReason {
    /// The run ended normally.
    Finished,
    /// A signal asked the program to stop (e.g. `"SIGINT"`, `"SIGTERM"`).
    Signal(String),
    /// An error ended the run (its message).
    Error(String),
    /// A panic unwound through the rig.
    Panic,
    /// The rig was dropped without an explicit vent.
    Drop,
    /// Someone asked for it (e.g. between repeats), with a note.
    Requested(String),
}

impl fmt::Display for VentReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Finished => f.write_str("normal end"),
            Self::Signal(signal) => write!(f, "interrupted by {signal}"),
            Self::Error(message) => write!(f, "error: {message}"),
            Self::Panic => f.write_str("panic"),
            Self::Drop => f.write_str("rig dropped"),
            Self::Requested(note) => write!(f, "requested: {note}"),
        }
    }
}

/// Something the safety layer did, for the log.
#[derive(Debug, Clone, PartialEq)]
pub enum SafetyEvent {
    /// All channels were commanded to 0 Pa (or that was tried and failed).
    Vented {
        /// Why.
        reason: VentReason,
        /// How many channels.
        n_channels: usize,
        /// `Some(message)` when the vent failed: valves may still hold pressure.
        error: Option<String>,
    },
    /// A command was rejected before anything was sent.
    Rejected {
        /// The error message (out of range, wrong length, vented).
        message: String,
    },
    /// The latch was released; commands are accepted again.
    Rearmed,
}

impl SafetyEvent {
    /// The log level that fits: errors for failed vents, warnings for rejections
    /// and abnormal vents, info otherwise.
    pub fn level(&self) -> log::Level {
        match self {
            Self::Vented { error: Some(_), .. } => log::Level::Error,
            Self::Vented {
                reason: VentReason::Finished | VentReason::Requested(_),
                ..
            }
            | Self::Rearmed => log::Level::Info,
            Self::Vented { .. } | Self::Rejected { .. } => log::Level::Warn,
        }
    }
}

impl fmt::Display for SafetyEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Vented {
                reason,
                n_channels,
                error: None,
            } => write!(f, "vent: all {n_channels} channels set to 0 kPa ({reason})"),
            Self::Vented {
                reason,
                n_channels,
                error: Some(error),
            } => write!(
                f,
                "vent FAILED for the {n_channels} channels ({reason}): {error}; valves may still hold pressure"
            ),
            Self::Rejected { message } => write!(f, "command rejected: {message}"),
            Self::Rearmed => f.write_str("re-armed: commands accepted again"),
        }
    }
}

/// A callback that receives every [`SafetyEvent`]; it must not panic.
pub type SafetyListener = Box<dyn FnMut(&SafetyEvent) + Send>;

/// A [`Rig`] wrapper that enforces [`ValveLimits`] and vents on every exit path.
///
/// See the [module documentation](self) for the guarantees.
///
/// # Examples
/// ```
/// use rispa_hw::{Rig, RigReading, SafeRig, ValveLimits, VentReason, Result};
///
/// struct Two { p: Vec<f64> }
/// impl Rig for Two {
///     fn n_channels(&self) -> usize { 2 }
///     fn command_all(&mut self, p: &[f64]) -> Result<()> { self.p = p.to_vec(); Ok(()) }
///     fn read_all(&mut self) -> Result<RigReading> {
///         Ok(RigReading { pressure_pa: self.p.clone(), counts: vec![None; 2] })
///     }
///     fn vent_all(&mut self) -> Result<()> { self.p = vec![0.0; 2]; Ok(()) }
/// }
///
/// let mut rig = SafeRig::new(Two { p: vec![0.0; 2] }, ValveLimits::paper());
/// rig.command_all(&[80e3, 140e3])?;
/// assert!(rig.command_all(&[80e3, 150e3]).is_err()); // rejected, nothing sent
/// assert_eq!(rig.inner().p, vec![80e3, 140e3]);
/// rig.vent(VentReason::Finished)?;
/// assert_eq!(rig.inner().p, vec![0.0, 0.0]);
/// assert!(rig.command_all(&[1e3, 1e3]).is_err()); // latched until re-armed
/// rig.rearm();
/// rig.command_all(&[1e3, 1e3])?;
/// # Ok::<(), rispa_hw::Error>(())
/// ```
pub struct SafeRig<R: Rig> {
    rig: R,
    limits: ValveLimits,
    listener: Option<SafetyListener>,
    /// `Some((reason, succeeded))` after a vent, until [`SafeRig::rearm`].
    latched: Option<(VentReason, bool)>,
}

impl<R: Rig> SafeRig<R> {
    /// Wraps `rig`; commands outside `limits` will be rejected.
    pub fn new(rig: R, limits: ValveLimits) -> Self {
        Self {
            rig,
            limits,
            listener: None,
            latched: None,
        }
    }

    /// Adds a listener that receives every [`SafetyEvent`] (in addition to the [`log`] output).
    pub fn with_listener(mut self, listener: impl FnMut(&SafetyEvent) + Send + 'static) -> Self {
        self.listener = Some(Box::new(listener));
        self
    }

    /// Replaces the listener.
    pub fn set_listener(&mut self, listener: Option<SafetyListener>) {
        self.listener = listener;
    }

    /// The enforced valve range.
    pub fn limits(&self) -> ValveLimits {
        self.limits
    }

    /// The wrapped rig, for reading (e.g. a mock rig's ground truth).
    pub fn inner(&self) -> &R {
        &self.rig
    }

    /// The wrapped rig, mutably, for operations that do not command valves
    /// (e.g. injecting a fault into a mock rig).
    ///
    /// Commands sent through this reference skip the range check; don't.
    pub fn inner_mut(&mut self) -> &mut R {
        &mut self.rig
    }

    /// Whether the rig is latched after a vent (commands refused until [`SafeRig::rearm`]).
    pub fn is_vented(&self) -> bool {
        self.latched.is_some()
    }

    /// Checks a command vector without sending it: length, range, latch.
    ///
    /// # Errors
    /// [`Error::Vented`], [`Error::DimensionMismatch`] or [`Error::OutOfRange`].
    pub fn check(&self, pressures_pa: &[f64]) -> Result<()> {
        if let Some((reason, _)) = &self.latched {
            return Err(Error::Vented {
                reason: reason.to_string(),
            });
        }
        crate::traits::check_one_per_channel(self.rig.n_channels(), pressures_pa)?;
        self.limits.check_all(pressures_pa)
    }

    /// Sets every channel to 0 Pa, logs it with `reason`, and latches.
    ///
    /// The latch holds even when the vent failed; [`Drop`] then tries again.
    ///
    /// # Errors
    /// When at least one channel could not be vented (it is also logged as an error).
    pub fn vent(&mut self, reason: VentReason) -> Result<()> {
        let result = self.rig.vent_all();
        self.latched = Some((reason.clone(), result.is_ok()));
        self.emit(SafetyEvent::Vented {
            reason,
            n_channels: self.rig.n_channels(),
            error: result.as_ref().err().map(ToString::to_string),
        });
        result
    }

    /// Releases the latch after a vent, so that commands are accepted again.
    pub fn rearm(&mut self) {
        if self.latched.take().is_some() {
            self.emit(SafetyEvent::Rearmed);
        }
    }

    fn emit(&mut self, event: SafetyEvent) {
        log::log!(event.level(), "{event}");
        if let Some(listener) = self.listener.as_mut() {
            listener(&event);
        }
    }
}

impl<R: Rig> Rig for SafeRig<R> {
    fn n_channels(&self) -> usize {
        self.rig.n_channels()
    }

    /// Checks the whole vector first, then sends it.
    ///
    /// # Errors
    /// [`Error::Vented`], [`Error::DimensionMismatch`] or [`Error::OutOfRange`]
    /// with nothing sent; or a hardware error, after which every channel has
    /// been vented and the rig is latched.
    fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()> {
        if let Err(e) = self.check(pressures_pa) {
            self.emit(SafetyEvent::Rejected {
                message: e.to_string(),
            });
            return Err(e);
        }
        self.rig.command_all(pressures_pa).inspect_err(|e| {
            // The vent result is logged and reported to the listener; the
            // command's error is the one the caller needs.
            let _ = self.vent(VentReason::Error(e.to_string()));
        })
    }

    /// Reads the rig.
    ///
    /// # Errors
    /// A hardware error, after which every channel has been vented and the rig is latched.
    fn read_all(&mut self) -> Result<RigReading> {
        self.rig.read_all().inspect_err(|e| {
            let _ = self.vent(VentReason::Error(e.to_string()));
        })
    }

    fn read_feedback(&mut self) -> Result<Vec<f64>> {
        self.rig.read_feedback().inspect_err(|e| {
            let _ = self.vent(VentReason::Error(e.to_string()));
        })
    }

    /// [`SafeRig::vent`] with [`VentReason::Requested`].
    fn vent_all(&mut self) -> Result<()> {
        self.vent(VentReason::Requested("vent_all".into()))
    }

    fn identity(&self) -> crate::traits::RigIdentity {
        self.rig.identity()
    }

    fn simulated(&self) -> bool {
        self.rig.simulated()
    }

    fn valve_dynamics(&self) -> crate::traits::ValveDynamics {
        self.rig.valve_dynamics()
    }

    fn truth(&self) -> Option<crate::traits::PlantTruth> {
        self.rig.truth()
    }

    fn take_notes(&mut self) -> Vec<String> {
        self.rig.take_notes()
    }

    fn reference_occlusion(&mut self) -> Option<Vec<f64>> {
        self.rig.reference_occlusion()
    }
}

impl<R: Rig> Drop for SafeRig<R> {
    /// Vents every channel unless the last vent succeeded and nothing moved since
    /// (the latch guarantees that); logs it either way.
    fn drop(&mut self) {
        if let Some((reason, true)) = &self.latched {
            log::debug!("rig dropped, already vented ({reason})");
            return;
        }
        let reason = if std::thread::panicking() {
            VentReason::Panic
        } else {
            VentReason::Drop
        };
        // Already logged and reported by `vent`; nothing else can be done in a drop.
        let _ = self.vent(reason);
    }
}

impl<R: Rig + fmt::Debug> fmt::Debug for SafeRig<R> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SafeRig")
            .field("rig", &self.rig)
            .field("limits", &self.limits)
            .field("latched", &self.latched)
            .finish_non_exhaustive()
    }
}
