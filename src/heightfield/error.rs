use std::path::PathBuf;

/// Everything that can go wrong when making, loading or saving a heightfield.
#[derive(Debug, thiserror::Error)]
pub enum HeightfieldError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// File involved.
        path: PathBuf,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Fewer than 2 samples along an axis.
    #[error("heightfield {width}x{depth} is too small: both sizes must be at least 2")]
    TooSmall {
        /// Samples along X.
        width: u64,
        /// Samples along Z.
        depth: u64,
    },
    /// More samples than the configured limit (checked before allocating).
    #[error("heightfield {width}x{depth} has {samples} samples, more than the limit of {limit}")]
    TooLarge {
        /// Samples along X.
        width: u64,
        /// Samples along Z.
        depth: u64,
        /// `width * depth`.
        samples: u64,
        /// The configured limit.
        limit: u64,
    },
    /// The data length does not match `width × depth × bytes per sample`.
    #[error("expected {expected} bytes for the given size, found {actual}")]
    SizeMismatch {
        /// Bytes needed.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },
    /// A sample is NaN or infinite.
    #[error("sample {index} (x={x}, z={z}) is not finite")]
    NonFinite {
        /// Index in row-major order.
        index: usize,
        /// Column.
        x: u32,
        /// Row.
        z: u32,
    },
    /// The image could not be decoded (corrupt, truncated, not a PNG).
    #[error("cannot decode image: {0}")]
    Decode(String),
    /// The image decoded but its pixel format cannot be used as heights.
    #[error("unsupported pixel format: {0}")]
    UnsupportedFormat(String),
    /// A parameter (spacing, scale, ...) is out of range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// There is nothing to build heights from: every raster sample is NoData, or fewer
    /// than three distinct usable points, or all points on one line.
    #[error("no usable data: {0}")]
    NoValidData(String),
    /// An error while reading or writing the named file (the other variants, with the
    /// file they came from; [`HeightfieldError::root`] gives the inner one).
    #[error("{path}: {source}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong in it.
        #[source]
        source: Box<HeightfieldError>,
    },
    /// A line of a text point file could not be read.
    #[error("line {line}: {message}")]
    Parse {
        /// 1-based line number.
        line: u64,
        /// What is wrong with it.
        message: String,
    },
}

impl HeightfieldError {
    /// This error with the file it came from, unless it names a file already.
    pub fn in_file(self, path: &std::path::Path) -> Self {
        match self {
            e @ (HeightfieldError::Io { .. } | HeightfieldError::File { .. }) => e,
            e => HeightfieldError::File {
                path: path.to_path_buf(),
                source: Box::new(e),
            },
        }
    }

    /// The error inside any [`HeightfieldError::File`] wrapping.
    pub fn root(&self) -> &HeightfieldError {
        match self {
            HeightfieldError::File { source, .. } => source.root(),
            e => e,
        }
    }
}
