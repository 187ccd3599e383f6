//! The error type of `rispa-mcap`.

use std::path::PathBuf;

/// Everything that can go wrong while writing or reading a trajectory file.
///
/// Each variant carries what the caller needs to act on it; the `Display`
/// text is one line that names the file (where there is one) and the cause.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An input file (parameters, targets) that does not parse or is not valid.
    #[error("{what} {}: {source}", path.display())]
    InputFile {
        /// What the file is: `parameter file`, `targets file`.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        #[source]
        source: rispa_core::Error,
    },
    /// An error of the core (the model, the solvers, a scenario).
    #[error(transparent)]
    Core(#[from] rispa_core::Error),
    /// A value could not be written as JSON (metadata, an attachment).
    #[error("cannot write {what} as JSON: {source}")]
    Serialize {
        /// What was being written.
        what: String,
        /// What the JSON library said.
        #[source]
        source: serde_json::Error,
    },
    /// The operating system refused an operation on a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library failed (while writing, or on a record it could not use).
    #[error("{}: {}", path.display(), chain(source))]
    Mcap {
        /// The file concerned.
        path: PathBuf,
        /// What the MCAP library said.
        #[source]
        source: mcap::McapError,
    },
    /// A message could not be encoded or decoded as JSON.
    #[error("{}: bad JSON on {}: {source}", path.display(), one_line(topic))]
    Json {
        /// The file concerned.
        path: PathBuf,
        /// The topic of the message.
        topic: String,
        /// What the JSON library said.
        #[source]
        source: serde_json::Error,
    },
    /// A well-formed file that is not a rispa trajectory (foreign topics or schemas).
    #[error("{} is not a rispa trajectory: {}", path.display(), one_line(why))]
    NotRispa {
        /// The file concerned.
        path: PathBuf,
        /// Why not, in a few words.
        why: String,
    },
    /// A file that starts like an MCAP file but is cut short or damaged.
    #[error("{} is truncated or corrupt: {}; `rispa recover {} -o FIXED.mcap` restores its complete chunks", path.display(), one_line(why), path.display())]
    Truncated {
        /// The file concerned.
        path: PathBuf,
        /// What was found wrong.
        why: String,
    },
    /// A broken file that holds nothing [`crate::recover()`] can restore.
    #[error("{}: nothing to recover: {why}", path.display())]
    Unrecoverable {
        /// The file.
        path: PathBuf,
        /// Why not.
        why: String,
    },
    /// A file whose chunks claim to decompress to more than rispa decompresses
    /// (see [`crate::recover::MAX_INFLATION`]): damaged, or a decompression bomb.
    #[error("{}: {}", path.display(), one_line(why))]
    Oversized {
        /// The file concerned.
        path: PathBuf,
        /// What it claims and what is allowed.
        why: String,
    },
    /// An array had a different length than the others (the SPA count `n`).
    #[error("{what}: expected {expected} values, got {got}")]
    DimensionMismatch {
        /// Which field, on which topic.
        what: String,
        /// The length every array of the file must have.
        expected: usize,
        /// The length that was given.
        got: usize,
    },
    /// A value was NaN or infinite (JSON cannot hold it).
    #[error("{what}[{index}] must be finite, got {value}")]
    NotFinite {
        /// Which field, on which topic.
        what: String,
        /// The position in the array.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A message time was NaN, infinite, negative or past the year 2554.
    #[error("time {time_secs} s is not allowed: it must be finite, >= 0 and fit in u64 nanoseconds since the epoch")]
    InvalidTime {
        /// The time given, since the start of the file (s).
        time_secs: f64,
    },
    /// A message came earlier than one already written: log times must not decrease.
    #[error("{topic} at {time_ns} ns goes back in time: the last message was at {last_ns} ns")]
    TimeWentBack {
        /// The topic of the rejected message.
        topic: String,
        /// Its log time (ns since the Unix epoch).
        time_ns: u64,
        /// The log time of the last message written (ns since the Unix epoch).
        last_ns: u64,
    },
    /// A metadata record of this name was already written.
    #[error("metadata record {name:?} was already written")]
    DuplicateMetadata {
        /// The record name.
        name: String,
    },
    /// Some input was not usable (an empty ring, a non-positive radius, ...).
    #[error("{what} is not allowed: {why}")]
    InvalidInput {
        /// The input concerned.
        what: String,
        /// What is allowed.
        why: String,
    },
}

/// `text` with its control characters escaped (`\n`, `\r`, `\u{1b}`):
/// the names a file holds (topics, schemas, metadata keys) go into one-line
/// errors, and a damaged or hostile file can hold any bytes in them.
pub(crate) fn one_line(text: &str) -> std::borrow::Cow<'_, str> {
    if !text.chars().any(char::is_control) {
        return std::borrow::Cow::Borrowed(text);
    }
    let mut escaped = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if c.is_control() {
            escaped.extend(c.escape_debug());
        } else {
            escaped.push(c);
        }
    }
    std::borrow::Cow::Owned(escaped)
}

/// One line from an error and its sources: "outer: inner: innermost".
///
/// A source whose text spans several lines (binrw's parse errors print a
/// backtrace) ends the chain, so that the result stays one line.
pub(crate) fn chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string().replace('\n', " ");
    let mut source = error.source();
    while let Some(inner) = source {
        let inner_text = inner.to_string();
        if inner_text.contains('\n') {
            break;
        }
        text.push_str(": ");
        text.push_str(&inner_text);
        source = inner.source();
    }
    text
}

/// The result type of `rispa-mcap`.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An [`Error::Io`] for `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    /// An [`Error::Io`] for `path` whose text says what was being done, e.g.
    /// "cannot read parameter file: No such file or directory" (the kind is kept).
    pub fn io_doing(path: impl Into<PathBuf>, doing: &str, source: std::io::Error) -> Self {
        let text = rispa_core::error::os_text(&source);
        Self::Io {
            path: path.into(),
            source: std::io::Error::new(source.kind(), format!("{doing}: {text}")),
        }
    }

    /// An [`Error::Mcap`] for `path`.
    pub(crate) fn mcap(path: impl Into<PathBuf>, source: mcap::McapError) -> Self {
        Self::Mcap {
            path: path.into(),
            source,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_from_a_file_stay_on_one_line() {
        let error = Error::Truncated {
            path: "f.mcap".into(),
            why: "channel /a\nb\r\u{1b}[2J refers to schema 5".into(),
        };
        let text = error.to_string();
        assert!(!text.contains(['\n', '\r', '\u{1b}']), "{text:?}");
        assert!(text.contains(r"channel /a\nb\r\u{1b}[2J refers"), "{text}");
        // Text without control characters is left as it is, unicode included.
        assert_eq!(one_line("Okklusion ε → 0,6"), "Okklusion ε → 0,6");
    }
}
