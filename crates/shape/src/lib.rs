//! Shape primitives (Jain & Argall 2016, §IV-A and the fits of §IV-B).
#![deny(missing_docs)]

pub mod classify;
pub mod fit;
pub mod split;
pub mod variation;
