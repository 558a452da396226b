use std::fmt;
use std::path::PathBuf;

/// Where in a file a parse error was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// A 1-based line of a text header or ascii body.
    Line(usize),
    /// A byte offset from the start of the file.
    Byte(usize),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(n) => write!(f, "line {n}"),
            Location::Byte(n) => write!(f, "byte {n}"),
        }
    }
}

/// A malformed input found by a reader that works on bytes (no file name yet).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{location}: {message}")]
pub struct ParseError {
    /// Where the problem is.
    pub location: Location,
    /// What is wrong, in one sentence.
    pub message: String,
}

impl ParseError {
    pub(crate) fn line(line: usize, message: impl Into<String>) -> Self {
        Self {
            location: Location::Line(line),
            message: message.into(),
        }
    }
    pub(crate) fn byte(byte: usize, message: impl Into<String>) -> Self {
        Self {
            location: Location::Byte(byte),
            message: message.into(),
        }
    }
}

/// Errors of the cloud crate. Each names the file, field or value at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CloudError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file was read but is malformed.
    #[error("{}: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Where and what.
        source: ParseError,
    },
    /// A ROS recording could not be read, or lacks the message asked for.
    #[error("{}: {source}", path.display())]
    Recording {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: crate::recording::RecordingError,
    },
    /// The file's extension names no format this crate reads.
    #[error("{}: unknown cloud format (expected .pcd, .ply, .png, or a ROS recording: .mcap, .bag, .db3 or a ROS 2 bag folder)", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// A value given by the caller is out of its domain.
    #[error("invalid {what}: {message}")]
    InvalidValue {
        /// The parameter or field.
        what: String,
        /// Why it is rejected.
        message: String,
    },
    /// The depth image could not be decoded.
    #[error("{}: {message}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
}
