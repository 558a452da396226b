//! primgrasp's integration tests: one binary, one module per area. Tests that need the real
//! clouds in `../shared` skip, saying so, when that folder is absent.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod bad_input;
mod cli;
mod common;
mod detection;
mod feasibility;
mod intent;
mod pick;
mod pictures;
mod real_clouds;
mod recording;
mod segment_eval;
mod simulate;
mod synthetic;
mod validate;
