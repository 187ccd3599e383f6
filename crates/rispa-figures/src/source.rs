//! What a file given to `rispa plot` or `rispa report` is, and what it says about itself.

use rispa_core::choice::Choice;
use std::path::{Path, PathBuf};

use rispa_core::params::RingParams;
use rispa_core::scenario::Scenario;
use rispa_core::units::ratio_to_percent;
use rispa_mcap::provenance::Provenance;
use rispa_mcap::{Recording, RISPA_METADATA};

use crate::error::{Error, Result};
use crate::FigureKind;
use rispa_analysis::calibration::Calibration;

/// A file's contents, by what made it.
#[derive(Debug, Clone)]
pub(crate) enum Content {
    /// A trajectory from `rispa generate` (or the Python writers): no repeats, no sensors.
    Trajectory(Recording),
    /// A rig recording from `rispa replay`: repeats, sensors, truth on the mock.
    Rig(Recording),
    /// The 20 Hz staircase of `rispa calibrate`, with the calibration it attached.
    Staircase {
        recording: Recording,
        calibration: Option<Calibration>,
    },
    /// A calibration JSON, with its staircase recording when it lies next to it.
    Calibration {
        calibration: Calibration,
        staircase: Option<Recording>,
    },
}

/// One input file, read and classified.
#[derive(Debug, Clone)]
pub(crate) struct Source {
    pub path: PathBuf,
    pub content: Content,
}

/// The calibration a staircase recording attaches, if it does.
fn attached_calibration(recording: &Recording) -> Option<Calibration> {
    recording
        .attachments
        .iter()
        .find(|a| a.name == "calibration.json")
        .and_then(|a| serde_json::from_slice(&a.data).ok())
}

impl Source {
    /// Reads `path`: a `.json` is a calibration, anything else a rispa MCAP file.
    ///
    /// # Errors
    /// The reader's errors (missing, truncated or foreign files) and
    /// [`Calibration::load`]'s, each naming the file.
    pub(crate) fn load(path: &Path) -> Result<Self> {
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        let content = if is_json {
            let calibration = Calibration::load(path)?;
            let staircase = calibration
                .staircase
                .recording
                .as_ref()
                .map(|name| path.with_file_name(name))
                .filter(|p| p.is_file())
                .and_then(|p| rispa_mcap::read(p).ok());
            Content::Calibration {
                calibration,
                staircase,
            }
        } else {
            let recording = rispa_mcap::read(path)?;
            let command = recording
                .metadata
                .get(RISPA_METADATA)
                .and_then(|m| m.get("command"))
                .map(String::as_str);
            if command == Some("calibrate") {
                let calibration = attached_calibration(&recording);
                Content::Staircase {
                    recording,
                    calibration,
                }
            } else if !recording.repeats().is_empty() || !recording.sensors.is_empty() {
                Content::Rig(recording)
            } else {
                Content::Trajectory(recording)
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            content,
        })
    }

    /// The file name, as figures and the report show it.
    pub(crate) fn name(&self) -> String {
        self.path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.path.display().to_string())
    }

    /// The MCAP recording of the file (the staircase of a calibration).
    pub(crate) fn recording(&self) -> Option<&Recording> {
        match &self.content {
            Content::Trajectory(r) | Content::Rig(r) => Some(r),
            Content::Staircase { recording, .. } => Some(recording),
            Content::Calibration { staircase, .. } => staircase.as_ref(),
        }
    }

    /// The calibration of the file, if it is or holds one.
    pub(crate) fn calibration(&self) -> Option<&Calibration> {
        match &self.content {
            Content::Staircase { calibration, .. } => calibration.as_ref(),
            Content::Calibration { calibration, .. } => Some(calibration),
            _ => None,
        }
    }

    /// The `rispa` metadata record as a typed provenance.
    pub(crate) fn provenance(&self) -> Option<Provenance> {
        self.recording()
            .and_then(|r| r.metadata.get(RISPA_METADATA))
            .map(Provenance::from_record)
    }

    /// A provenance detail (`rig`, `repeats`, `source_trajectory`, ...).
    pub(crate) fn detail(&self, key: &str) -> Option<String> {
        self.recording()
            .and_then(|r| r.metadata.get(RISPA_METADATA))
            .and_then(|m| m.get(key))
            .cloned()
    }

    /// The scenario: the file's own, or for a rig recording its trajectory's.
    pub(crate) fn scenario(&self) -> Option<Scenario> {
        let provenance = self.provenance()?;
        match provenance.scenario {
            Some(value) => serde_json::from_value(value).ok(),
            None => self
                .detail("source_scenario")
                .and_then(|text| serde_json::from_str(&text).ok()),
        }
    }

    /// The model parameters the file was made with, if it says.
    pub(crate) fn parameters(&self) -> Option<RingParams> {
        self.provenance().and_then(|p| p.parameters)
    }

    /// `open_loop` / `closed_loop` for a rig recording.
    pub(crate) fn control(&self) -> Option<String> {
        self.detail("control")
            .and_then(|c| serde_json::from_str::<serde_json::Value>(&c).ok())
            .and_then(|v| v.get("kind").and_then(|k| k.as_str()).map(str::to_string))
    }

    /// The figure drawn when no kind is asked for.
    pub(crate) fn default_kind(&self) -> FigureKind {
        match self.content {
            Content::Trajectory(_) => FigureKind::Trajectory,
            Content::Rig(_) => FigureKind::Recording,
            Content::Staircase { .. } | Content::Calibration { .. } => FigureKind::Calibration,
        }
    }

    /// Whether the file has data for a figure of `kind`, and if not, why.
    pub(crate) fn check(&self, kind: FigureKind) -> Result<()> {
        let why = match (kind, &self.content) {
            (FigureKind::Design, _) => None,
            (FigureKind::Trajectory | FigureKind::Shape, Content::Trajectory(r)) => {
                r.state.is_empty().then_some("it has no /rispa/state messages")
            }
            (FigureKind::Trajectory | FigureKind::Shape, Content::Rig(r)) => {
                r.sensors.is_empty().then_some("it has no /rispa/sensors messages")
            }
            (FigureKind::Recording, Content::Rig(r)) => (r.sensors.is_empty()
                || r.reference.is_empty())
            .then_some("it needs /rispa/sensors and /rispa/reference messages"),
            (FigureKind::Calibration, Content::Staircase { calibration, .. }) => {
                calibration.is_none().then_some(
                    "the staircase ended before a calibration was fitted (no calibration.json attached)",
                )
            }
            (FigureKind::Calibration, Content::Calibration { .. }) => None,
            (FigureKind::Recording, _) => Some(
                "it is not a rig recording (rispa replay writes those: repeats, sensors, truth)",
            ),
            (FigureKind::Calibration, _) => {
                Some("it is not a calibration (a cal.json or cal.staircase.mcap from rispa calibrate)")
            }
            (FigureKind::Trajectory | FigureKind::Shape, _) => Some(
                "it is a calibration, not a trajectory or recording (use --kind calibration)",
            ),
        };
        match why {
            None => Ok(()),
            Some(why) => Err(Error::NoFigureData {
                path: self.path.clone(),
                kind: kind.name(),
                why: why.into(),
            }),
        }
    }

    /// One line saying what the file is: what made it, the scenario, the rig.
    pub(crate) fn describe(&self) -> String {
        let scenario = self.scenario().map(|s| describe_scenario(&s));
        match &self.content {
            Content::Trajectory(_) => {
                let map = self
                    .detail("static_map")
                    .map(|m| {
                        if m.starts_with("calibrated") {
                            ", calibrated feed-forward"
                        } else {
                            ", linear model"
                        }
                    })
                    .unwrap_or("");
                format!(
                    "trajectory: {}{map}",
                    scenario.unwrap_or_else(|| "unknown scenario".into())
                )
            }
            Content::Rig(r) => {
                let control = match self.control().as_deref() {
                    Some("closed_loop") => "closed loop",
                    Some("open_loop") => "open loop",
                    _ => "replay",
                };
                let repeats = r.repeats().len().max(1);
                format!(
                    "{control} on the {}: {}, {repeats} repeat{}",
                    self.rig_name(),
                    scenario.unwrap_or_else(|| "unknown scenario".into()),
                    if repeats == 1 { "" } else { "s" }
                )
            }
            Content::Staircase { .. } => {
                format!("calibration staircase on the {}", self.rig_name())
            }
            Content::Calibration { calibration, .. } => {
                let s = &calibration.staircase;
                let tick = crate::chart::tick;
                format!(
                    "calibration of the {}: {} … {} kPa in {} kPa steps of {} s",
                    identity_name(&calibration.rig),
                    tick(s.pressure_min_kpa),
                    tick(s.pressure_max_kpa),
                    tick(s.step_kpa),
                    tick(s.step_secs)
                )
            }
        }
    }

    /// The rig, as `mock rig (seed=7)`.
    pub(crate) fn rig_name(&self) -> String {
        self.detail("rig")
            .and_then(|r| serde_json::from_str::<rispa_core::identity::RigIdentity>(&r).ok())
            .map(|r| identity_name(&r))
            .unwrap_or_else(|| "rig".into())
    }
}

/// A rig as `mock rig (seed=7)` or `i2c rig 'bench-2'`.
fn identity_name(rig: &rispa_core::identity::RigIdentity) -> String {
    let named = if rig.name == rig.kind {
        format!("{} rig", rig.kind)
    } else {
        format!("{} rig '{}'", rig.kind, rig.name)
    };
    if rig.instance.is_empty() {
        named
    } else {
        format!("{named} ({})", rig.instance)
    }
}

/// Whether two calibrations are the same fit (the JSON names its staircase
/// recording, the copy attached to that recording cannot).
pub(crate) fn same_calibration(a: &Calibration, b: &Calibration) -> bool {
    let unnamed = |c: &Calibration| {
        let mut c = c.clone();
        c.staircase.recording = None;
        c
    };
    unnamed(a) == unnamed(b)
}

/// A percentage for titles: `40 %`, `12.5 %`.
pub(crate) fn pct(ratio: f64) -> String {
    format!("{} %", crate::chart::tick(ratio_to_percent(ratio)))
}

/// A scenario in words: `symmetric 40 %`, `peristaltic 20 → 60 % at 3 cycles/min`.
pub(crate) fn describe_scenario(scenario: &Scenario) -> String {
    match scenario {
        Scenario::Symmetric { occlusion } => format!("symmetric {}", pct(*occlusion)),
        Scenario::Asymmetric { occlusions } => format!(
            "asymmetric {} %",
            occlusions
                .iter()
                .map(|o| crate::chart::tick(ratio_to_percent(*o)))
                .collect::<Vec<_>>()
                .join("/")
        ),
        Scenario::Peristaltic {
            amplitude,
            frequency_cpm,
            cycles,
            baseline,
        } => format!(
            "peristaltic {} → {} at {} cycles/min, {} cycle{}",
            pct(*baseline),
            pct(*amplitude),
            crate::chart::tick(*frequency_cpm),
            crate::chart::tick(*cycles),
            if (*cycles - 1.0).abs() < 1e-9 {
                ""
            } else {
                "s"
            }
        ),
        Scenario::Custom { times_secs, .. } => {
            format!("custom targets ({} rows)", times_secs.len())
        }
    }
}
