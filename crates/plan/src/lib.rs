//! From grasps to robot configurations: the collision world of a segmented scene
//! ([`scene_world`]), IK into each grasp's TSR, and a feasibility verdict with a reason for every
//! grasp candidate ([`feasible`]), and pick planning: OMPL RRT-Connect to the pre-grasp, a
//! straight approach and lift, Clarabel smoothing and dense re-validation ([`pick`](mod@pick)).
#![deny(missing_docs)]
// Joint-indexed numeric loops read better with indices.
#![allow(clippy::needless_range_loop)]

pub mod feasible;
pub mod pick;
pub mod smooth;
pub mod traj;

pub use feasible::{scene_world, Checker, FeasibilityParams, Reason, Verdict, DEFAULT_CLEARANCE_M};
pub use pick::{pick, validate, Attempt, AttemptOutcome, PickParams, Plan, PlanStage};
