//! primgrasp: from one depth point cloud of a table scene to grasps (and, as the stack grows,
//! pick trajectories) for a Kinova MICO arm.
//!
//! This crate is the `primgrasp` binary's library half: the JSON report types that other tools
//! read ([`report`]), cloud loading with frames ([`input`]) and the benchmark runner ([`bench`]).
//! The algorithms live in the `primgrasp-*` crates.
#![deny(missing_docs)]

pub mod bench;
pub mod benchik;
pub mod benchpick;
pub mod benchrender;
pub mod eval;
pub mod evalgrasps;
pub mod input;
pub mod intentcmd;
pub mod pickcmd;
pub mod pictures;
pub mod pipeline;
pub mod progress;
pub mod report;
pub mod robotcmd;
pub mod simcmd;
