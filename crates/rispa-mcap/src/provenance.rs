//! Where a file came from: one typed record for every writer, and the files attached.
//!
//! [`Provenance`] becomes the `rispa` metadata record of a file
//! ([`Provenance::to_record`]): the tool and its version, the command that
//! made the file, the interface (CLI, Python, library) and its command line,
//! the start time, the ring's parameters, the controller, the scenario, the
//! seed and the rate, plus what only that command knows (`details`).
//! Serialization never fails silently: a value that cannot be written is an
//! [`Error::Json`]-style error, never an empty string.

use std::collections::BTreeMap;

use rispa_core::defaults::OCCLUSION_METRIC;
use rispa_core::params::RingParams;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The tool's name in every file.
pub const TOOL: &str = "rispa";
/// The tool's version in every file.
pub const TOOL_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Which front end made a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interface {
    /// The `rispa` command line.
    Cli,
    /// The `rispa` Python module.
    Python,
    /// A Rust program calling the libraries.
    Library,
}

impl Interface {
    /// `cli`, `python` or `library`.
    pub fn name(self) -> &'static str {
        match self {
            Interface::Cli => "cli",
            Interface::Python => "python",
            Interface::Library => "library",
        }
    }
}

/// Who asked: the interface and, for the CLI, the command line.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Invocation {
    pub interface: Interface,
    /// The command line as typed (CLI) or the call (Python), if known.
    pub command_line: Option<String>,
}

impl Invocation {
    /// The CLI with this process's arguments.
    pub fn cli() -> Self {
        Invocation {
            interface: Interface::Cli,
            command_line: Some(std::env::args().collect::<Vec<_>>().join(" ")),
        }
    }

    /// Python, with the call named.
    pub fn python(call: impl Into<String>) -> Self {
        Invocation {
            interface: Interface::Python,
            command_line: Some(call.into()),
        }
    }

    /// A Rust program.
    pub fn library() -> Self {
        Invocation {
            interface: Interface::Library,
            command_line: None,
        }
    }
}

/// A file to attach to an output: name, media type, bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attachment {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

impl Attachment {
    /// An attachment of `data`.
    pub fn new(name: impl Into<String>, media_type: impl Into<String>, data: Vec<u8>) -> Self {
        Attachment {
            name: name.into(),
            media_type: media_type.into(),
            data,
        }
    }

    /// A JSON attachment of `value`, pretty-printed.
    ///
    /// # Errors
    /// [`Error::Serialize`] when the value cannot be written as JSON.
    pub fn json(name: impl Into<String>, value: &impl Serialize) -> Result<Self> {
        let name = name.into();
        let data = serde_json::to_vec_pretty(value).map_err(|source| Error::Serialize {
            what: format!("attachment {name}"),
            source,
        })?;
        Ok(Attachment::new(name, "application/json", data))
    }
}

/// The `rispa` metadata record of a file, typed (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    /// What made the file: `generate`, `replay`, `calibrate`, `arrays`, ...
    pub command: String,
    pub invocation: Invocation,
    /// Time zero of the file's messages (ns since the Unix epoch).
    pub start_time_ns: u64,
    /// SPAs in the ring.
    pub n_spas: usize,
    /// The ring's parameters, SI.
    pub parameters: Option<RingParams>,
    /// The controller: `{"kind": "lqr", ...}` and its weights, gain and checks.
    pub controller: Option<serde_json::Value>,
    /// The scenario.
    pub scenario: Option<serde_json::Value>,
    /// Seed of anything random.
    pub seed: Option<u64>,
    /// Message rate (Hz).
    pub rate_hz: Option<f64>,
    /// Keys only this command writes, as text (JSON for structured values).
    pub details: BTreeMap<String, String>,
}

/// The record keys that only the writer sets.
pub const RESERVED_KEYS: [&str; 3] = ["start_time_ns", "format_version", "tool"];

/// Now, in nanoseconds since the Unix epoch (0 if the clock is before it).
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// `value` as JSON text, or an error naming `what`.
///
/// # Errors
/// [`Error::Serialize`].
pub fn json_text(what: &str, value: &impl Serialize) -> Result<String> {
    serde_json::to_string(value).map_err(|source| Error::Serialize {
        what: what.to_string(),
        source,
    })
}

impl Provenance {
    /// A record for `command`, started now, with nothing else known yet.
    pub fn new(command: impl Into<String>, invocation: Invocation, n_spas: usize) -> Self {
        Provenance {
            command: command.into(),
            invocation,
            start_time_ns: now_ns(),
            n_spas,
            parameters: None,
            controller: None,
            scenario: None,
            seed: None,
            rate_hz: None,
            details: BTreeMap::new(),
        }
    }

    /// Adds a detail whose value is JSON.
    ///
    /// # Errors
    /// [`Error::Serialize`].
    pub fn detail_json(&mut self, key: &str, value: &impl Serialize) -> Result<()> {
        let text = json_text(key, value)?;
        self.details.insert(key.to_string(), text);
        Ok(())
    }

    /// Adds a detail as text.
    pub fn detail(&mut self, key: &str, value: impl ToString) {
        self.details.insert(key.to_string(), value.to_string());
    }

    /// The provenance a file's `rispa` record holds (the inverse of
    /// [`Provenance::to_record`]): keys it does not know become details.
    pub fn from_record(record: &BTreeMap<String, String>) -> Self {
        let get = |key: &str| record.get(key).cloned();
        let json = |key: &str| {
            record
                .get(key)
                .and_then(|text| serde_json::from_str::<serde_json::Value>(text).ok())
        };
        let interface = match record.get("interface").map(String::as_str) {
            Some("cli") => Interface::Cli,
            Some("python") => Interface::Python,
            _ => Interface::Library,
        };
        let known = [
            "tool",
            "tool_version",
            "format_version",
            "command",
            "interface",
            "command_line",
            "start_time_ns",
            "n_spas",
            "occlusion_metric",
            "model_parameters",
            "controller",
            "scenario",
            "seed",
            "rate_hz",
        ];
        Provenance {
            command: get("command").unwrap_or_else(|| "unknown".into()),
            invocation: Invocation {
                interface,
                command_line: get("command_line"),
            },
            start_time_ns: get("start_time_ns")
                .and_then(|t| t.parse().ok())
                .unwrap_or(0),
            n_spas: get("n_spas").and_then(|t| t.parse().ok()).unwrap_or(0),
            parameters: record
                .get("model_parameters")
                .and_then(|text| serde_json::from_str(text).ok()),
            controller: json("controller"),
            scenario: json("scenario"),
            seed: get("seed").and_then(|t| t.parse().ok()),
            rate_hz: get("rate_hz").and_then(|t| t.parse().ok()),
            details: record
                .iter()
                .filter(|(key, _)| !known.contains(&key.as_str()))
                .map(|(key, value)| (key.clone(), value.clone()))
                .collect(),
        }
    }

    /// The record as the file stores it: every value text.
    ///
    /// # Errors
    /// [`Error::Serialize`] for a value that cannot be written as JSON;
    /// [`Error::InvalidInput`] for a detail that would replace a reserved key.
    pub fn to_record(&self) -> Result<BTreeMap<String, String>> {
        let mut record = BTreeMap::new();
        for (key, value) in &self.details {
            if RESERVED_KEYS.contains(&key.as_str()) {
                return Err(Error::InvalidInput {
                    what: format!("metadata key {key:?}"),
                    why: "it is reserved: rispa writes it itself".into(),
                });
            }
            record.insert(key.clone(), value.clone());
        }
        record.insert("tool".into(), TOOL.into());
        record.insert("tool_version".into(), TOOL_VERSION.into());
        record.insert("command".into(), self.command.clone());
        record.insert(
            "interface".into(),
            self.invocation.interface.name().to_string(),
        );
        if let Some(line) = &self.invocation.command_line {
            record.insert("command_line".into(), line.clone());
        }
        record.insert("start_time_ns".into(), self.start_time_ns.to_string());
        record.insert("n_spas".into(), self.n_spas.to_string());
        record.insert("occlusion_metric".into(), OCCLUSION_METRIC.into());
        if let Some(parameters) = &self.parameters {
            record.insert(
                "model_parameters".into(),
                json_text("model_parameters", parameters)?,
            );
        }
        if let Some(controller) = &self.controller {
            record.insert("controller".into(), json_text("controller", controller)?);
        }
        if let Some(scenario) = &self.scenario {
            record.insert("scenario".into(), json_text("scenario", scenario)?);
        }
        if let Some(seed) = self.seed {
            record.insert("seed".into(), seed.to_string());
        }
        if let Some(rate_hz) = self.rate_hz {
            record.insert("rate_hz".into(), rate_hz.to_string());
        }
        Ok(record)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_record_holds_every_field_and_refuses_reserved_details() {
        let mut provenance = Provenance::new("generate", Invocation::python("rispa.x()"), 5);
        provenance.seed = Some(3);
        provenance.rate_hz = Some(20.0);
        provenance.scenario = Some(serde_json::json!({"kind": "symmetric"}));
        provenance.detail("integrator", "exact");
        let record = provenance.to_record().unwrap();
        assert_eq!(record["tool"], "rispa");
        assert_eq!(record["interface"], "python");
        assert_eq!(record["command_line"], "rispa.x()");
        assert_eq!(record["seed"], "3");
        assert_eq!(record["integrator"], "exact");
        assert_eq!(record["scenario"], r#"{"kind":"symmetric"}"#);
        provenance.detail("tool", "other");
        assert!(provenance.to_record().is_err());
    }

    #[test]
    fn a_record_round_trips() {
        let mut provenance = Provenance::new("replay", Invocation::cli(), 4);
        provenance.seed = Some(9);
        provenance.controller = Some(serde_json::json!({"kind": "lqr", "gain": [[1.0]]}));
        provenance.detail("repeats", 10);
        let record = provenance.to_record().unwrap();
        let back = Provenance::from_record(&record);
        assert_eq!(back, provenance);
        assert_eq!(back.to_record().unwrap(), record);
    }

    #[test]
    fn a_value_json_cannot_hold_is_an_error_not_an_empty_string() {
        let mut provenance = Provenance::new("generate", Invocation::library(), 1);
        let err = provenance.detail_json("bad", &f64::NAN);
        // serde_json writes NaN as null rather than failing; a map with a
        // non-string key is what it refuses.
        assert!(err.is_ok());
        let bad: BTreeMap<Vec<u8>, u8> = BTreeMap::from([(vec![1], 1)]);
        let err = provenance.detail_json("map", &bad).unwrap_err().to_string();
        assert!(err.contains("map"), "{err}");
    }
}
