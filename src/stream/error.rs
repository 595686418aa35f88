//! Errors of the streaming layer.

use crate::heightfield::HeightfieldError;
use std::path::PathBuf;

/// Everything that can go wrong reading or writing a streamed terrain.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a TIFF this layer can stream (not tiled, more than one band of
    /// a kind it cannot pick, a corrupt header).
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The file is a TIFF of a kind no terrain is read from (several bands, colour,
    /// 1-bit samples, an unsupported compression, a rotated grid).
    #[error("{path}: {message}")]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What it is and what is supported.
        message: String,
    },
    /// One tile could not be read or decoded; the rest of the file may still be fine.
    #[error("{path}: level {level} tile ({tx}, {tz}): {message}")]
    Tile {
        /// The file (or source name).
        path: PathBuf,
        /// Level (0 = full resolution).
        level: u32,
        /// Tile column.
        tx: u32,
        /// Tile row.
        tz: u32,
        /// What went wrong.
        message: String,
    },
    /// A tile key outside the source, or a buffer of the wrong length.
    #[error("invalid request: {0}")]
    InvalidRequest(String),
    /// A parameter (tile size, spacing, size) is out of range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// From the heightfield layer (generation parameters, atomic writes).
    #[error(transparent)]
    Heightfield(#[from] HeightfieldError),
}

impl StreamError {
    /// As a [`HeightfieldError`] of the same kind, the way a whole-file load reports it
    /// (the file's path is left to [`HeightfieldError::in_file`]).
    pub fn into_heightfield_error(self) -> HeightfieldError {
        match self {
            StreamError::Io { path, source } => HeightfieldError::Io { path, source },
            StreamError::Format { message, .. } => HeightfieldError::Decode(message),
            StreamError::Unsupported { message, .. } => {
                HeightfieldError::UnsupportedFormat(message)
            }
            e @ StreamError::Tile { .. } => HeightfieldError::Decode(e.to_string()),
            StreamError::InvalidRequest(m) | StreamError::InvalidParameter(m) => {
                HeightfieldError::InvalidParameter(m)
            }
            StreamError::Heightfield(e) => e,
        }
    }
}
