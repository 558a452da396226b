//! The robot side of primgrasp: the MICO model loaded from URDF (urdf-rs + k), its
//! configuration (`robot.toml`), forward kinematics of every link, the Jacobian, and an inverse
//! kinematics solver that meets TRAC-IK's protocol.
//!
//! `k` pins nalgebra 0.30, which is the workspace's nalgebra, so no math types are converted
//! here. The k chain is kept as the reference model: the fast kinematic tree ([`kin::Tree`])
//! is built from the same URDF joints and tested against k's FK.
#![deny(missing_docs)]

pub mod config;
pub mod error;
pub mod ik;
pub mod kin;
pub mod model;

pub use config::RobotConfig;
pub use error::{Result, RobotError};
pub use ik::{IkOptions, IkSolver, IkStatus};
pub use kin::{Arm, Tree};
pub use model::{LinkGeometry, LinkShape, Robot};
