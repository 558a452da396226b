//! primgrasp: from one depth point cloud of a table scene to grasps (and, as the stack grows,
//! pick trajectories) for a Kinova MICO arm.
//!
//! This crate is the `primgrasp` binary's library half: the JSON report types that other tools
//! read ([`report`]), cloud loading with frames ([`input`]) and the benchmark runner ([`bench`](mod@bench)).
//! The algorithms live in the `primgrasp-*` crates.
#![deny(missing_docs)]

pub mod bench;
pub mod benchik;
pub mod benchpick;
pub mod benchrender;
pub mod eval;
pub mod evalgrasps;
pub mod evalsegment;
pub mod input;
pub mod intentcmd;
pub mod pickcmd;
pub mod pictures;
pub mod pipeline;
pub mod process;
pub mod progress;
pub mod report;
pub mod robotcmd;
pub mod simcmd;
pub mod soak;
pub mod validate;

/// The one sentence the CLI prints after `error:` (and the Python package raises): the error
/// and each cause it does not already contain, joined by `: `.
pub fn error_sentence(e: &anyhow::Error) -> String {
    let mut s = e.to_string();
    for c in e.chain().skip(1) {
        let t = c.to_string();
        if !s.contains(&t) {
            s += ": ";
            s += &t;
        }
    }
    s
}

/// Whether an error comes from the file system (a file that cannot be read or written), as
/// opposed to bad content or bad values: the Python package raises `FileError` (an `OSError`)
/// for these and `InputError` (a `ValueError`) for the others.
pub fn is_io_error(e: &anyhow::Error) -> bool {
    e.chain()
        .any(|c| c.downcast_ref::<std::io::Error>().is_some())
}

/// Whether an error is the planner's own: OMPL could not be loaded or could not make a planner
/// (the Python package raises `PlanningError`, a `RuntimeError`, for these).
pub fn is_planner_error(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<primgrasp_ompl_sys::SetupError>(),
            Some(primgrasp_ompl_sys::SetupError::Unavailable(_))
        )
    })
}
