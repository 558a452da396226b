//! From grasps to robot configurations: the collision world of a segmented scene
//! ([`scene_world`]), IK into each grasp's TSR, and a feasibility verdict with a reason for every
//! grasp candidate ([`feasible`]).
#![deny(missing_docs)]

pub mod feasible;

pub use feasible::{scene_world, Checker, FeasibilityParams, Reason, Verdict};
