//! A `cxx` bridge to OMPL 1.5 (Debian `libompl-dev`): RRT-Connect over a real-vector joint space
//! whose state validity and goal sampling are Rust closures. This is the only crate of the
//! workspace with `unsafe` or C++ (the `unsafe extern "C++"` block that cxx requires).
//!
//! - Joint space: `RealVectorStateSpace` with the given bounds. Continuous joints are bounded to
//!   the robot's configured range (primgrasp: [−π, π]); they are not modelled as SO(2).
//! - Validity: a Rust closure, called by OMPL for states and, through its discrete motion
//!   validator, along every edge at `resolution` (joint-space distance, rad).
//! - Goals: several goal states, or a goal-sampleable region whose samples and distance come
//!   from Rust (how CBiRRT plans to TSR sets).
//! - Outcomes are typed ([`Status`]), never a bool or a panic. No panic crosses the boundary:
//!   every callback runs under `catch_unwind`, and a panic counts as "invalid" and is reported.
//! - Determinism: every planner has its own seed ([`RrtConnect::set_seed`], default 1). Its
//!   RRT-Connect, its uniform state samplers and its path simplifier take local seeds derived
//!   from it, so the same seed and the same calls give the same path in any thread and any
//!   process, whatever other planners ran before (OMPL's own generators draw from one
//!   process-wide sequence). A time-limited solve is deterministic when it ends by finding a
//!   path; one cut off by its time limit depends on the machine's speed.
//! - `ompl::RNG::setSeed` (the process-wide sequence, [`set_seed`]) now only affects OMPL's
//!   internal generators that do not change results (the nearest-neighbour structure's pivots).
//! - OMPL is loaded when first needed: everything that calls it is a shared library (the back
//!   end, `cpp/backend.cc`) that build.rs links against OMPL and this crate embeds; the first
//!   [`RrtConnect::new`], [`set_seed`], [`seed`] or [`set_log_level`] opens it ([`load`]), and
//!   the dynamic linker then loads OMPL and Boost from the system. A binary that never plans
//!   never loads them: their symbol resolution cost about 6 ms at every process start. Where
//!   they cannot be loaded, [`load`] and [`RrtConnect::new`] say why ([`SetupError::Unavailable`]).
#![allow(unsafe_code)]
#![deny(missing_docs)]

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

// `probe_backend` is for the tests only.
#[cxx::bridge(namespace = "primgrasp_ompl")]
#[cfg_attr(not(test), allow(dead_code))]
mod ffi {
    /// OMPL's planner status.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    #[repr(u8)]
    enum Status {
        /// A path to the goal.
        Exact,
        /// A path that ends near the goal only.
        Approximate,
        /// No path within the time limit.
        Timeout,
        /// The start state is invalid.
        InvalidStart,
        /// No valid goal state.
        InvalidGoal,
        /// The goal type is not one the planner handles.
        UnrecognizedGoal,
        /// OMPL failed (an exception, or an unknown status).
        Crash,
    }

    extern "Rust" {
        type Callbacks;
        fn is_valid(self: &Callbacks, q: &[f64]) -> bool;
        fn sample_goal(self: &Callbacks, out: &mut [f64]) -> bool;
        fn goal_distance(self: &Callbacks, q: &[f64]) -> f64;
        fn ompl_log(level: i32, text: &str);
    }

    unsafe extern "C++" {
        include!("shim.h");
        type Planner;
        fn load_backend(image: &[u8]) -> Result<()>;
        fn probe_backend(image: &[u8]) -> Result<()>;
        fn new_planner(
            lower: &[f64],
            upper: &[f64],
            resolution: f64,
            callbacks: Box<Callbacks>,
        ) -> Result<UniquePtr<Planner>>;
        fn set_start(p: Pin<&mut Planner>, q: &[f64]);
        fn add_goal_state(p: Pin<&mut Planner>, q: &[f64]);
        fn set_goal_region(p: Pin<&mut Planner>, threshold: f64, max_samples: u32);
        fn set_range(p: Pin<&mut Planner>, range: f64);
        fn set_planner_seed(p: Pin<&mut Planner>, seed: u64);
        fn solve(p: Pin<&mut Planner>, seconds: f64) -> Status;
        fn simplify(p: Pin<&mut Planner>, seconds: f64) -> bool;
        fn solution(p: &Planner) -> Vec<f64>;
        fn validity_checks(p: &Planner) -> u64;
        fn set_seed(seed: u32) -> bool;
        fn get_seed() -> u32;
        fn route_log(level: i32);
    }
}

pub use ffi::Status;

type Valid = Box<dyn Fn(&[f64]) -> bool + Send>;
type Sampler = Box<dyn FnMut(&mut [f64]) -> bool + Send>;
type Distance = Box<dyn Fn(&[f64]) -> f64 + Send>;

/// The Rust side of a planner: the closures OMPL calls.
pub struct Callbacks {
    valid: Valid,
    sampler: std::sync::Mutex<Option<Sampler>>,
    distance: std::sync::Mutex<Option<Distance>>,
    panicked: AtomicBool,
}

impl Callbacks {
    fn is_valid(&self, q: &[f64]) -> bool {
        match catch_unwind(AssertUnwindSafe(|| (self.valid)(q))) {
            Ok(v) => v,
            Err(_) => {
                self.panicked.store(true, Ordering::Relaxed);
                false
            }
        }
    }
    fn sample_goal(&self, out: &mut [f64]) -> bool {
        let r = catch_unwind(AssertUnwindSafe(|| {
            let mut g = self.sampler.lock().unwrap_or_else(|e| e.into_inner());
            g.as_mut().is_some_and(|f| f(out))
        }));
        r.unwrap_or_else(|_| {
            self.panicked.store(true, Ordering::Relaxed);
            false
        })
    }
    fn goal_distance(&self, q: &[f64]) -> f64 {
        let r = catch_unwind(AssertUnwindSafe(|| {
            let g = self.distance.lock().unwrap_or_else(|e| e.into_inner());
            g.as_ref().map_or(f64::INFINITY, |f| f(q))
        }));
        r.unwrap_or_else(|_| {
            self.panicked.store(true, Ordering::Relaxed);
            f64::INFINITY
        })
    }
}

/// Log levels, as OMPL's `ompl::msg::LogLevel`.
pub mod log {
    /// Debug.
    pub const DEBUG: i32 = 0;
    /// Info.
    pub const INFO: i32 = 1;
    /// Warnings.
    pub const WARN: i32 = 2;
    /// Errors.
    pub const ERROR: i32 = 3;
    /// Nothing.
    pub const NONE: i32 = 4;
}

static VERBOSITY: AtomicI32 = AtomicI32::new(log::WARN);
static LOG_ROUTED: std::sync::Once = std::sync::Once::new();

fn ompl_log(level: i32, text: &str) {
    if level >= VERBOSITY.load(Ordering::Relaxed) {
        let tag = match level {
            0 => "debug",
            1 => "info",
            2 => "warning",
            _ => "error",
        };
        eprintln!("ompl {tag}: {text}");
    }
}

/// The back end: `cpp/backend.cc` built as a shared library against OMPL (build.rs).
static BACKEND: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/libprimgrasp_ompl.so"));

/// Loads OMPL, once per process (the first call does; later calls return its outcome). Every
/// function of this crate that reaches OMPL calls it first; call it directly to fail early, as
/// the CLI does before planning. The error says why (for example `libompl.so.16: cannot open
/// shared object file: No such file or directory`) and what to install.
pub fn load() -> Result<(), SetupError> {
    static LOADED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    LOADED
        .get_or_init(|| ffi::load_backend(BACKEND).map_err(|e| e.what().to_string()))
        .clone()
        .map_err(|why| {
            SetupError::Unavailable(format!(
                "planning needs OMPL 1.5, which could not be loaded: {why} (install Debian's \
                 libompl-dev; ./x does)"
            ))
        })
}

/// Routes OMPL's console output through ours (stderr, `ompl <level>: …`) at `level` and above.
/// Without OMPL (see [`load`]) only the level is kept.
pub fn set_log_level(level: i32) {
    VERBOSITY.store(level, Ordering::Relaxed);
    if load().is_ok() {
        ffi::route_log(level);
    }
}

/// Seeds OMPL's process-wide random generator. Returns false when a generator already existed,
/// so the seed cannot take effect any more (OMPL's own rule), or OMPL cannot be loaded ([`load`]).
pub fn set_seed(seed: u32) -> bool {
    load().is_ok() && ffi::set_seed(seed)
}

/// The seed OMPL uses (0 when OMPL cannot be loaded, [`load`]).
pub fn seed() -> u32 {
    if load().is_ok() {
        ffi::get_seed()
    } else {
        0
    }
}

/// Errors in setting a planner up.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SetupError {
    /// Bounds of different lengths, empty, non-finite, or lower ≥ upper.
    Bounds(String),
    /// A state of the wrong length or with non-finite values.
    State(String),
    /// OMPL could not be loaded ([`load`]) or could not make the planner.
    Unavailable(String),
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetupError::Bounds(m) | SetupError::State(m) | SetupError::Unavailable(m) => {
                f.write_str(m)
            }
        }
    }
}

impl std::error::Error for SetupError {}

/// The result of [`RrtConnect::solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// OMPL's status.
    pub status: Status,
    /// The path's states (empty unless Exact or Approximate).
    pub path: Vec<Vec<f64>>,
    /// State validity checks made so far by this planner.
    pub checks: u64,
    /// Whether a Rust callback panicked (its answers counted as invalid).
    pub callback_panicked: bool,
}

/// RRT-Connect over a real-vector joint space.
pub struct RrtConnect {
    inner: cxx::UniquePtr<ffi::Planner>,
    n: usize,
    /// The callbacks, owned by `inner` (C++ holds their Box for the planner's whole life).
    callbacks: *const Callbacks,
    /// Goal states added (for the invalid-goal check OMPL's RRT-Connect leaves to timeouts).
    goal_states: Vec<Vec<f64>>,
}

impl RrtConnect {
    /// A planner over the box `lower`..`upper`; `valid` says whether a state is collision-free
    /// and within limits; edges are checked every `resolution` (joint-space distance, rad).
    pub fn new(
        lower: &[f64],
        upper: &[f64],
        resolution: f64,
        valid: impl Fn(&[f64]) -> bool + Send + 'static,
    ) -> Result<Self, SetupError> {
        let n = lower.len();
        if n == 0 || n > 32 || upper.len() != n {
            return Err(SetupError::Bounds(format!(
                "joint bounds: {} lower and {} upper values (need 1..=32 of each)",
                n,
                upper.len()
            )));
        }
        for i in 0..n {
            if !(lower[i].is_finite() && upper[i].is_finite() && lower[i] < upper[i]) {
                return Err(SetupError::Bounds(format!(
                    "joint {i}: bounds [{}, {}] need finite lower < upper",
                    lower[i], upper[i]
                )));
            }
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(SetupError::Bounds(format!(
                "resolution = {resolution}: need a positive joint-space distance"
            )));
        }
        let cb = Box::new(Callbacks {
            valid: Box::new(valid),
            sampler: std::sync::Mutex::new(None),
            distance: std::sync::Mutex::new(None),
            panicked: AtomicBool::new(false),
        });
        // A Box's heap allocation does not move when the Box does.
        let callbacks: *const Callbacks = &*cb;
        load()?;
        LOG_ROUTED.call_once(|| ffi::route_log(VERBOSITY.load(Ordering::Relaxed)));
        let inner = ffi::new_planner(lower, upper, resolution, cb)
            .map_err(|e| SetupError::Unavailable(e.what().to_string()))?;
        Ok(RrtConnect {
            inner,
            n,
            callbacks,
            goal_states: Vec::new(),
        })
    }

    fn callbacks(&self) -> &Callbacks {
        // SAFETY: `callbacks` points into the Box that `inner` owns; it stays allocated and
        // unmoved until `inner` is dropped, which is after every borrow of `self` ends.
        unsafe { &*self.callbacks }
    }

    fn check(&self, what: &str, q: &[f64]) -> Result<(), SetupError> {
        if q.len() != self.n || q.iter().any(|v| !v.is_finite()) {
            return Err(SetupError::State(format!(
                "{what}: need {} finite joint values, got {q:?}",
                self.n
            )));
        }
        Ok(())
    }

    /// Sets the start state.
    pub fn set_start(&mut self, q: &[f64]) -> Result<(), SetupError> {
        self.check("start", q)?;
        ffi::set_start(self.inner.pin_mut(), q);
        Ok(())
    }

    /// Adds a goal state (the goal is then the set of goal states).
    pub fn add_goal_state(&mut self, q: &[f64]) -> Result<(), SetupError> {
        self.check("goal", q)?;
        self.goal_states.push(q.to_vec());
        ffi::add_goal_state(self.inner.pin_mut(), q);
        Ok(())
    }

    /// The goal becomes a region: `sample` writes a goal configuration (false: none found this
    /// time), `distance` measures a state's distance to the region; states within `threshold`
    /// count as reached. At most `max_samples` goal samples are drawn.
    pub fn set_goal_region(
        &mut self,
        sample: impl FnMut(&mut [f64]) -> bool + Send + 'static,
        distance: impl Fn(&[f64]) -> f64 + Send + 'static,
        threshold: f64,
        max_samples: u32,
    ) {
        let cb = self.callbacks();
        *cb.sampler.lock().unwrap_or_else(|e| e.into_inner()) = Some(Box::new(sample));
        *cb.distance.lock().unwrap_or_else(|e| e.into_inner()) = Some(Box::new(distance));
        self.goal_states.clear();
        ffi::set_goal_region(self.inner.pin_mut(), threshold, max_samples);
    }

    /// The planner's seed: every later [`solve`](Self::solve) draws its samples and shortcuts
    /// from it (and from how many solves came before on this planner).
    pub fn set_seed(&mut self, seed: u64) {
        ffi::set_planner_seed(self.inner.pin_mut(), seed);
    }

    /// RRT-Connect's range (maximum edge length, rad; 0 lets OMPL choose).
    pub fn set_range(&mut self, range: f64) {
        ffi::set_range(self.inner.pin_mut(), range);
    }

    /// Plans for at most `seconds`; with `simplify_seconds` > 0, then runs OMPL's path
    /// simplifier on the result for that long; with `f64::INFINITY`, OMPL's `simplifyMax`, which
    /// runs a fixed count of shortcut attempts to convergence, so the result (and the validity
    /// check count) does not depend on the machine's speed.
    pub fn solve(&mut self, seconds: f64, simplify_seconds: f64) -> Solution {
        // RRT-Connect skips invalid goal states and runs into its time limit; say so at once.
        if !self.goal_states.is_empty()
            && !self
                .goal_states
                .iter()
                .any(|g| self.callbacks().is_valid(g))
        {
            return Solution {
                status: Status::InvalidGoal,
                path: Vec::new(),
                checks: ffi::validity_checks(&self.inner),
                callback_panicked: self.callbacks().panicked.load(Ordering::Relaxed),
            };
        }
        let status = ffi::solve(self.inner.pin_mut(), seconds.max(0.0));
        if matches!(status, Status::Exact | Status::Approximate) && simplify_seconds > 0.0 {
            // OMPL's SimpleSetup takes a duration of 0 as simplifyMax.
            let d = if simplify_seconds.is_finite() {
                simplify_seconds
            } else {
                0.0
            };
            ffi::simplify(self.inner.pin_mut(), d);
        }
        let flat = ffi::solution(&self.inner);
        let path = flat.chunks(self.n).map(<[f64]>::to_vec).collect();
        let panicked = self.callbacks().panicked.load(Ordering::Relaxed);
        Solution {
            status,
            path,
            checks: ffi::validity_checks(&self.inner),
            callback_panicked: panicked,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-D plane with a wall at x ∈ [0.4, 0.6] except for a gap at y > 0.8.
    fn wall(q: &[f64]) -> bool {
        !(q[0] > 0.4 && q[0] < 0.6 && q[1] < 0.8)
    }

    #[test]
    fn plans_around_a_wall_and_every_edge_is_free() {
        set_log_level(log::WARN);
        let mut p = RrtConnect::new(&[0.0, 0.0], &[1.0, 1.0], 0.005, wall).unwrap();
        p.set_start(&[0.1, 0.1]).unwrap();
        p.add_goal_state(&[0.9, 0.1]).unwrap();
        let s = p.solve(2.0, 0.2);
        assert_eq!(s.status, Status::Exact);
        assert!(s.path.len() >= 3, "must go round: {:?}", s.path);
        assert_eq!(s.path[0], vec![0.1, 0.1]);
        assert_eq!(s.path.last().unwrap(), &vec![0.9, 0.1]);
        for w in s.path.windows(2) {
            for k in 0..=200 {
                let t = k as f64 / 200.0;
                let q = [
                    w[0][0] + t * (w[1][0] - w[0][0]),
                    w[0][1] + t * (w[1][1] - w[0][1]),
                ];
                // OMPL validates edges at discrete states `resolution` apart, so an edge may
                // cut a corner, but never deeper than that resolution.
                if !wall(&q) {
                    let depth = (q[0] - 0.4).min(0.6 - q[0]).min(0.8 - q[1]);
                    assert!(depth <= 0.005, "edge cuts {depth} into the wall at {q:?}");
                }
            }
        }
        assert!(s.checks > 0 && !s.callback_panicked);
    }

    #[test]
    fn typed_outcomes_for_invalid_start_and_goal() {
        let mut p = RrtConnect::new(&[0.0, 0.0], &[1.0, 1.0], 0.01, wall).unwrap();
        p.set_start(&[0.5, 0.5]).unwrap();
        p.add_goal_state(&[0.9, 0.1]).unwrap();
        assert_eq!(p.solve(0.2, 0.0).status, Status::InvalidStart);
        let mut p = RrtConnect::new(&[0.0, 0.0], &[1.0, 1.0], 0.01, wall).unwrap();
        p.set_start(&[0.1, 0.1]).unwrap();
        p.add_goal_state(&[0.5, 0.5]).unwrap();
        assert_eq!(p.solve(0.2, 0.0).status, Status::InvalidGoal);
        // Walled in completely: no path in the time limit.
        let mut p = RrtConnect::new(&[0.0, 0.0], &[1.0, 1.0], 0.01, |q: &[f64]| {
            !(q[0] > 0.4 && q[0] < 0.6)
        })
        .unwrap();
        p.set_start(&[0.1, 0.1]).unwrap();
        p.add_goal_state(&[0.9, 0.1]).unwrap();
        let s = p.solve(0.1, 0.0);
        assert!(
            matches!(s.status, Status::Timeout | Status::Approximate),
            "{:?}",
            s.status
        );
        assert!(s.status != Status::Exact);
    }

    fn plan_with_seed(seed: u64) -> Vec<Vec<f64>> {
        let mut p = RrtConnect::new(&[0.0, 0.0], &[1.0, 1.0], 0.005, wall).unwrap();
        p.set_seed(seed);
        p.set_start(&[0.1, 0.1]).unwrap();
        p.add_goal_state(&[0.9, 0.1]).unwrap();
        let s = p.solve(5.0, f64::INFINITY);
        assert_eq!(s.status, Status::Exact);
        s.path
    }

    #[test]
    fn a_planner_seed_gives_the_same_path_whatever_ran_before_and_in_any_thread() {
        let first = plan_with_seed(7);
        // Other planners draw from OMPL's process-wide sequence in between.
        let _ = plan_with_seed(8);
        let again = plan_with_seed(7);
        assert_eq!(first, again, "same seed, same calls: the same path");
        let threads: Vec<_> = (0..4)
            .map(|_| std::thread::spawn(|| plan_with_seed(7)))
            .collect();
        for t in threads {
            assert_eq!(t.join().unwrap(), first, "same seed in another thread");
        }
        // The seed is used: of several other seeds, at least one finds another path (the
        // wall's gap can be entered at any x, so the vertices differ).
        assert!(
            (10..14).any(|s| plan_with_seed(s) != first),
            "the seed has no effect"
        );
    }

    #[test]
    fn a_panicking_callback_does_not_cross_the_boundary() {
        let mut p = RrtConnect::new(&[0.0, 0.0], &[1.0, 1.0], 0.01, |q: &[f64]| {
            if q[0] > 0.5 {
                panic!("boom");
            }
            true
        })
        .unwrap();
        p.set_start(&[0.1, 0.1]).unwrap();
        p.add_goal_state(&[0.9, 0.1]).unwrap();
        let s = p.solve(0.1, 0.0);
        assert!(s.callback_panicked);
        assert_ne!(s.status, Status::Exact);
    }

    #[test]
    fn goal_region_sampled_from_rust() {
        let mut p = RrtConnect::new(&[0.0, 0.0], &[1.0, 1.0], 0.005, wall).unwrap();
        p.set_start(&[0.1, 0.1]).unwrap();
        let mut k = 0u32;
        // The goal region: the segment x = 0.9, y ∈ [0, 0.5], sampled deterministically.
        p.set_goal_region(
            move |out: &mut [f64]| {
                k += 1;
                out[0] = 0.9;
                out[1] = 0.5 * f64::from(k % 7) / 6.0;
                true
            },
            |q: &[f64]| ((q[0] - 0.9).powi(2) + (q[1] - q[1].clamp(0.0, 0.5)).powi(2)).sqrt(),
            1e-9,
            100,
        );
        let s = p.solve(2.0, 0.0);
        assert_eq!(s.status, Status::Exact);
        let end = s.path.last().unwrap();
        assert!((end[0] - 0.9).abs() < 1e-12 && end[1] <= 0.5);
    }

    #[test]
    fn the_back_end_is_checked_before_it_is_used() {
        assert!(ffi::probe_backend(BACKEND).is_ok());
        assert!(load().is_ok());
        // Not a shared library: the loader's own reason, not a crash.
        let e = ffi::probe_backend(&b"not a shared library ".repeat(50)).unwrap_err();
        assert!(e.what().contains("invalid ELF header"), "{}", e.what());
        // A shared library, but without the back end's entry point (its name changed in the
        // image's symbol table).
        let name = b"primgrasp_ompl_api";
        let mut renamed = BACKEND.to_vec();
        let at = renamed
            .windows(name.len())
            .position(|w| w == name)
            .expect("the entry point's name is in the image");
        renamed[at + name.len() - 1] = b'X';
        let e = ffi::probe_backend(&renamed).unwrap_err();
        assert_eq!(e.what(), "the OMPL back end has no primgrasp_ompl_api");
    }

    #[test]
    fn bad_setup_is_named() {
        assert!(RrtConnect::new(&[0.0], &[0.0], 0.01, |_: &[f64]| true).is_err());
        assert!(RrtConnect::new(&[0.0, 0.0], &[1.0], 0.01, |_: &[f64]| true).is_err());
        let mut p = RrtConnect::new(&[0.0, 0.0], &[1.0, 1.0], 0.01, |_: &[f64]| true).unwrap();
        let e = p.set_start(&[0.1]).unwrap_err();
        assert!(e.to_string().contains("start"));
        assert!(p.add_goal_state(&[f64::NAN, 0.0]).is_err());
    }
}
