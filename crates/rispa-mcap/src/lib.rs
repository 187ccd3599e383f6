//! The rispa trajectory file format: MCAP topics, JSON schemas, writer and reader.
//!
//! A trajectory file is an [MCAP](https://mcap.dev) file with JSON messages
//! and `jsonschema` schemas, chunked, zstd-compressed, with all indexes and a
//! summary. Foxglove opens it as is; the Python `mcap` package reads it.
//!
//! | topic | schema | Rust type |
//! | --- | --- | --- |
//! | `/rispa/reference` | `rispa.Reference` | [`Stamped`]`<`[`Reference`]`>` |
//! | `/rispa/command` | `rispa.Command` | [`Stamped`]`<`[`Command`]`>` |
//! | `/rispa/state` | `rispa.State` | [`Stamped`]`<`[`State`]`>` |
//! | `/rispa/truth` | `rispa.State` | [`Stamped`]`<`[`State`]`>` (mock rig ground truth) |
//! | `/rispa/sensors` | `rispa.Sensors` | [`Stamped`]`<`[`Sensors`]`>` |
//! | `/rispa/scene` | `foxglove.SceneUpdate` | [`foxglove::SceneUpdate`], see [`scene`] |
//! | `/rispa/log` | `foxglove.Log` | [`foxglove::Log`] |
//!
//! **Time.** Each message's MCAP `log_time` and `publish_time` are the same
//! instant in nanoseconds since the Unix epoch, and its JSON `timestamp
//! {sec, nsec}` says it again. The writer takes times in seconds since the
//! file's start time (stored as `start_time_ns` in the `rispa` metadata record)
//! and keeps all topics in non-decreasing log time.
//!
//! **Units.** Field names carry their units: `displacement_mm`,
//! `velocity_mm_s`, `pressure_kpa`; `occlusion` is a ratio, 0 (relaxed) to 1
//! (tip at the centre). Every array holds one value per SPA and has the same
//! length `n` throughout the file. The Foxglove scene is in metres. Rig
//! recordings add `repeat` (0-based) to every rispa message.
//!
//! **Metadata and attachments.** The `rispa` record holds what the caller puts
//! there (tool version, model parameters, controller weights and gain,
//! scenario, seed) plus `start_time_ns` and `format_version`; `rispa.ring`
//! holds the ring geometry. The input configuration is attached.
//!
//! **Robustness.** A [`TrajectoryWriter`] fills `<path>.partial` and renames
//! it when finished — by [`TrajectoryWriter::finish`] or, on an early stop, by
//! `Drop`. [`read`] rejects foreign, truncated or corrupt files with a
//! one-line [`Error`].
//!
//! **Live view.** [`TrajectoryWriter::set_tee`] sends every message written
//! also to a [`Tee`], with the same bytes and log time (the `rispa-live`
//! crate serves them to Foxglove over its WebSocket protocol).
//!
//! **Log events.** [`write_trajectory`] turns each trajectory event into a
//! `/rispa/log` line named `rispa.<kind>` (`rispa.<kind>.spa<i>` when it
//! concerns one SPA): start, stop and vent at `INFO`, clamp at `WARNING`,
//! fault at `ERROR`.
//!
//! # Examples
//! ```
//! use std::collections::BTreeMap;
//! use rispa_core::trajectory::{Sample, Trajectory};
//! use rispa_mcap::write_trajectory;
//!
//! let n = 2;
//! let samples = (0..3)
//!     .map(|k| Sample {
//!         time_secs: k as f64 * 0.05,
//!         reference_occlusion: vec![0.4; n],
//!         reference_displacement_m: vec![0.01; n],
//!         pressure_pa: vec![20_000.0; n],
//!         clamped: vec![false; n],
//!         displacement_m: vec![0.002 * k as f64; n],
//!         velocity_m_per_s: vec![0.04; n],
//!         occlusion: vec![0.08 * k as f64; n],
//!     })
//!     .collect();
//! let trajectory = Trajectory {
//!     lumen_radius_m: 0.025,
//!     spa_angles_rad: vec![0.0, std::f64::consts::PI],
//!     rate_hz: 20.0,
//!     samples,
//!     events: vec![],
//! };
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("sym40.mcap");
//! write_trajectory(&path, &trajectory, 1_700_000_000_000_000_000, &BTreeMap::new(), &[])?;
//! let recording = rispa_mcap::read(&path)?;
//! assert_eq!(recording.command[2].data.pressure_kpa, vec![20.0, 20.0]);
//! assert_eq!(recording.scene_count, 3);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod copies;
pub mod error;
pub mod file;
pub mod foxglove;
pub mod input;
mod lengths;
pub mod messages;
pub mod output;
pub mod provenance;
pub mod reader;
pub mod recover;
pub mod scene;
pub mod schema;
pub mod tee;
pub mod writer;

/// The `mcap` crate this one writes and reads with, for callers that need raw records.
pub use mcap;

pub use error::{Error, Result};
pub use file::TrajectoryFile;
pub use foxglove::{Log, LogLevel, SceneUpdate};
pub use messages::{
    Command, Phase, Reference, Sensors, Stamped, State, StateTopic, Timestamp, Topic,
};
pub use output::{FileOutput, Output, Stream};
pub use provenance::{Attachment, Interface, Invocation, Provenance};
pub use reader::{read, read_bytes, RecordedAttachment, Recording};
pub use recover::{recover, RecoveryReport};
pub use scene::{rig_scene, ring_scene, RingGeometry};
pub use schema::schema_bytes;
pub use tee::Tee;
pub use writer::{
    event_log_level, event_log_name, parse_event_log_name, write_trajectory, TrajectoryWriter,
    MESSAGE_ENCODING, RING_METADATA, RISPA_METADATA, SCHEMA_ENCODING,
};
