//! A whole trajectory file in memory: the samples, the provenance and the
//! attachments, written to a path or a stream in one call.

use std::io::{Cursor, Seek, Write};
use std::path::{Path, PathBuf};

use rispa_core::trajectory::Trajectory;

use crate::error::Result;
use crate::output::Stream;
use crate::provenance::{Attachment, Provenance};
use crate::writer::{write_trajectory_into, TrajectoryWriter};

/// A trajectory with everything its file holds besides the samples: the
/// provenance and the attached inputs.
#[derive(Debug, Clone)]
pub struct TrajectoryFile {
    pub trajectory: Trajectory,
    pub provenance: Provenance,
    pub attachments: Vec<Attachment>,
}

impl TrajectoryFile {
    /// Writes the file to `path` (see [`crate::output::FileOutput`]).
    ///
    /// # Errors
    /// The writer's errors; bad input leaves no file.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<PathBuf> {
        let writer = TrajectoryWriter::create(path, self.provenance.start_time_ns)?;
        write_trajectory_into(
            writer,
            &self.trajectory,
            &self.provenance,
            &self.attachments,
        )
    }

    /// Writes the file into `stream` and hands it back.
    ///
    /// # Errors
    /// The writer's errors.
    pub fn write_to<W: Write + Seek>(&self, stream: W, name: impl Into<PathBuf>) -> Result<W> {
        let writer = TrajectoryWriter::with_output(
            Stream::new(stream, name),
            self.provenance.start_time_ns,
        )?;
        write_trajectory_into(
            writer,
            &self.trajectory,
            &self.provenance,
            &self.attachments,
        )
    }

    /// The file's bytes.
    ///
    /// # Errors
    /// The writer's errors.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        Ok(self
            .write_to(Cursor::new(Vec::new()), "<memory>")?
            .into_inner())
    }
}
