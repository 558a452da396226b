//! `robot.toml`: which URDF, which joints are planned, the tool link, named configurations,
//! acceleration limits and the self-collision pairs that are never checked.

use crate::error::{Result, RobotError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The whole robot configuration file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// The `[robot]` table.
    pub robot: RobotSection,
    /// `[gripper]`: read by `primgrasp-grasp`'s `Gripper`; kept here as a raw table.
    #[serde(default)]
    pub gripper: Option<toml::Table>,
    /// `[named]`: configurations by name, in `robot.joints` order, radians.
    #[serde(default)]
    pub named: BTreeMap<String, Vec<f64>>,
    /// `[acceleration_limits]`: rad/s² per planning joint.
    #[serde(default)]
    pub acceleration_limits: BTreeMap<String, f64>,
    /// `[self_collision]`.
    #[serde(default)]
    pub self_collision: SelfCollision,
    /// `[sim]`: what the physics simulation needs beyond the URDF.
    #[serde(default)]
    pub sim: SimSection,
    /// Where the file was read from (not in the TOML).
    #[serde(skip)]
    pub path: PathBuf,
}

/// `[robot]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// The URDF, relative to the config file's folder.
    pub urdf: PathBuf,
    /// The base frame every pose is expressed in.
    pub base_link: String,
    /// The tool frame IK solves for (MICO: `m1n6s200_end_effector`, z = approach, x = closing).
    pub tip_link: String,
    /// The planning joints, base to tip.
    pub joints: Vec<String>,
    /// Bounds used for continuous joints in sampling and IK, rad (default [−π, π]).
    #[serde(default = "default_continuous")]
    pub continuous_bounds: [f64; 2],
    /// Positions of the other moving joints (the fingers) while planning, rad.
    #[serde(default)]
    pub held: BTreeMap<String, f64>,
}

fn default_continuous() -> [f64; 2] {
    [-std::f64::consts::PI, std::f64::consts::PI]
}

/// `[self_collision]`: link pairs that are never checked against each other.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelfCollision {
    /// How the list was made.
    #[serde(default)]
    pub generated_by: String,
    /// `[link_a, link_b, reason]`, reason ∈ adjacent | never | always | default.
    #[serde(default)]
    pub disabled: Vec<[String; 3]>,
}

/// `[sim]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Convex collision hulls (OBJ, metres, link frame) by link name, relative to the config
    /// file's folder. Links without one keep their URDF collision shapes.
    #[serde(default)]
    pub hulls: BTreeMap<String, PathBuf>,
}

impl RobotConfig {
    /// Reads `path`, or `path/robot.toml` when `path` is a folder.
    pub fn read(path: &Path) -> Result<Self> {
        if !path.exists() {
            return Err(RobotError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "no such folder or file (give a robot folder holding robot.toml, or a robot.toml)",
                ),
            });
        }
        let file = if path.is_dir() {
            path.join("robot.toml")
        } else {
            path.to_path_buf()
        };
        let text = std::fs::read_to_string(&file).map_err(|source| RobotError::Io {
            path: file.clone(),
            source,
        })?;
        Self::parse(&text, &file)
    }

    /// Parses the TOML text of a file at `path` (used for messages and to resolve `urdf`).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let mut c: RobotConfig = toml::from_str(text).map_err(|e| RobotError::Config {
            path: path.to_path_buf(),
            msg: primgrasp_cloud::textpos::at_span(text, e.span(), e.message()),
        })?;
        c.path = path.to_path_buf();
        let [lo, hi] = c.robot.continuous_bounds;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(RobotError::Config {
                path: c.path.clone(),
                msg: format!("robot.continuous_bounds = [{lo}, {hi}]: need finite lower < upper"),
            });
        }
        if c.robot.joints.is_empty() {
            return Err(RobotError::Config {
                path: c.path.clone(),
                msg: "robot.joints is empty: list the planning joints, base to tip".into(),
            });
        }
        for (name, q) in &c.named {
            if q.len() != c.robot.joints.len() || q.iter().any(|v| !v.is_finite()) {
                return Err(RobotError::Config {
                    path: c.path.clone(),
                    msg: format!(
                        "named.{name}: need {} finite joint values (robot.joints order), got {q:?}",
                        c.robot.joints.len()
                    ),
                });
            }
        }
        for (name, a) in &c.acceleration_limits {
            if !(a.is_finite() && *a > 0.0) {
                return Err(RobotError::Config {
                    path: c.path.clone(),
                    msg: format!("acceleration_limits.{name} = {a}: need a positive rad/s²"),
                });
            }
        }
        Ok(c)
    }

    /// The URDF's path, resolved against the config file's folder.
    pub fn urdf_path(&self) -> PathBuf {
        match self.path.parent() {
            Some(dir) if self.robot.urdf.is_relative() => dir.join(&self.robot.urdf),
            _ => self.robot.urdf.clone(),
        }
    }
}
