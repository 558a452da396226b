//! The robot crate's one error type: every variant names the file, item or value at fault.

use std::path::PathBuf;

/// Errors from loading the robot model and configuration, and from kinematic queries.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The URDF is not valid XML or not a valid URDF document.
    #[error("{path}: malformed URDF: {msg}")]
    Urdf {
        /// The file.
        path: PathBuf,
        /// What urdf-rs or the checks here found.
        msg: String,
    },
    /// A link named by the configuration is not in the URDF.
    #[error("{path}: {field} = {name:?} is not a link of the URDF (links: {available})")]
    MissingLink {
        /// The config file.
        path: PathBuf,
        /// The config field (`robot.tip_link`, …).
        field: String,
        /// The link asked for.
        name: String,
        /// The URDF's links, comma separated.
        available: String,
    },
    /// A joint named by the configuration is not in the URDF, or not a moving joint.
    #[error("{path}: {field}: {name:?} {why}")]
    UnknownJoint {
        /// The config file.
        path: PathBuf,
        /// The config field.
        field: String,
        /// The joint named.
        name: String,
        /// Why it does not fit.
        why: String,
    },
    /// The robot configuration TOML is malformed.
    #[error("{path}: {msg}")]
    Config {
        /// The config file.
        path: PathBuf,
        /// What is wrong, with the TOML location when known.
        msg: String,
    },
    /// A value given to a kinematic query is out of its domain.
    #[error("{what}: {msg}")]
    Value {
        /// The value (`pose`, `q[2]`, …).
        what: String,
        /// What is wrong.
        msg: String,
    },
}

/// Result with [`RobotError`].
pub type Result<T> = std::result::Result<T, RobotError>;
