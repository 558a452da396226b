//! The robot's link shapes for physics: convex hulls of the link meshes (`robot.toml`
//! `[sim] hulls`, OBJ files), or the URDF's collision primitives where a link has none.

use crate::SimError;
use nalgebra::Point3;
use parry3d_f64::shape::SharedShape;
use primgrasp_robot::Robot;
use primgrasp_world::convert::point_to_parry;
use std::collections::BTreeMap;
use std::path::Path;

/// The built-in MICO's hulls (`robots/mico/hulls`, BSD-3 from Kinova's meshes), for a robot
/// loaded with `Robot::builtin_mico`: file name and contents.
pub const BUILTIN_MICO_HULLS: &[(&str, &str)] = &[
    (
        "hulls/base.obj",
        include_str!("../../../robots/mico/hulls/base.obj"),
    ),
    (
        "hulls/shoulder.obj",
        include_str!("../../../robots/mico/hulls/shoulder.obj"),
    ),
    (
        "hulls/arm_mico.obj",
        include_str!("../../../robots/mico/hulls/arm_mico.obj"),
    ),
    (
        "hulls/forearm_mico.obj",
        include_str!("../../../robots/mico/hulls/forearm_mico.obj"),
    ),
    (
        "hulls/wrist.obj",
        include_str!("../../../robots/mico/hulls/wrist.obj"),
    ),
    (
        "hulls/hand_2finger.obj",
        include_str!("../../../robots/mico/hulls/hand_2finger.obj"),
    ),
    (
        "hulls/finger_proximal.obj",
        include_str!("../../../robots/mico/hulls/finger_proximal.obj"),
    ),
    (
        "hulls/finger_distal.obj",
        include_str!("../../../robots/mico/hulls/finger_distal.obj"),
    ),
];

/// Convex hulls per link (link frame), by tree link index.
#[derive(Clone, Default)]
pub struct LinkHulls {
    /// Link index → the hull's vertices.
    pub by_link: BTreeMap<usize, Vec<Point3<f64>>>,
    /// Link index → the hull, built once.
    pub(crate) shapes: BTreeMap<usize, SharedShape>,
}

impl std::fmt::Debug for LinkHulls {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkHulls")
            .field("links", &self.by_link.keys().collect::<Vec<_>>())
            .finish()
    }
}

impl LinkHulls {
    /// No hulls: every link keeps its URDF collision primitives.
    pub fn none() -> Self {
        Self::default()
    }

    /// The hulls `robot.toml` names, read relative to its folder (for the built-in robot, from
    /// [`BUILTIN_MICO_HULLS`]).
    pub fn load(robot: &Robot) -> Result<Self, SimError> {
        let cfg = &robot.config;
        let dir = cfg.path.parent().map(Path::to_path_buf).unwrap_or_default();
        let builtin = cfg.path.starts_with("<built-in>");
        let mut by_link = BTreeMap::new();
        for (link, rel) in &cfg.sim.hulls {
            let Some(index) = robot.tree.index(link) else {
                return Err(SimError::Hull {
                    path: cfg.path.clone(),
                    why: format!("sim.hulls: {link} is not a link of the URDF"),
                });
            };
            let path = dir.join(rel);
            let text = if builtin {
                BUILTIN_MICO_HULLS
                    .iter()
                    .find(|(n, _)| Path::new(n) == rel.as_path())
                    .map(|(_, t)| t.to_string())
                    .ok_or_else(|| SimError::Hull {
                        path: path.clone(),
                        why: "not among the built-in hulls".into(),
                    })?
            } else {
                std::fs::read_to_string(&path).map_err(|e| SimError::Hull {
                    path: path.clone(),
                    why: format!("cannot read the hull: {e}"),
                })?
            };
            by_link.insert(index, parse_vertices(&text, &path)?);
        }
        let mut shapes = BTreeMap::new();
        for (&i, v) in &by_link {
            let pts: Vec<_> = v.iter().map(point_to_parry).collect();
            let hull = SharedShape::convex_hull(&pts).ok_or_else(|| SimError::Hull {
                path: cfg.path.clone(),
                why: format!(
                    "sim.hulls: the hull of {} is degenerate",
                    robot.tree.links[i].name
                ),
            })?;
            shapes.insert(i, hull);
        }
        Ok(LinkHulls { by_link, shapes })
    }
}

impl LinkHulls {
    /// The hull of link `link` as triangles in its frame, if it has one.
    pub fn triangles(&self, link: usize) -> Option<Vec<[Point3<f64>; 3]>> {
        self.shapes.get(&link).map(crate::triangles)
    }
}

/// The `v` lines of an OBJ file (a convex hull needs nothing else).
fn parse_vertices(text: &str, path: &Path) -> Result<Vec<Point3<f64>>, SimError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        if it.next() != Some("v") {
            continue;
        }
        let xyz: Vec<f64> = it.take(3).filter_map(|s| s.parse().ok()).collect();
        if xyz.len() != 3 || xyz.iter().any(|x| !x.is_finite()) {
            return Err(SimError::Hull {
                path: path.to_path_buf(),
                why: format!("line {}: a vertex needs three numbers", i + 1),
            });
        }
        out.push(Point3::new(xyz[0], xyz[1], xyz[2]));
    }
    if out.len() < 4 {
        return Err(SimError::Hull {
            path: path.to_path_buf(),
            why: format!("{} vertices: a hull needs at least 4", out.len()),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_hulls_load_for_every_link_named() {
        let robot = Robot::builtin_mico().unwrap();
        let h = LinkHulls::load(&robot).unwrap();
        assert_eq!(h.by_link.len(), robot.config.sim.hulls.len());
        assert!(h.by_link.len() >= 11, "{}", h.by_link.len());
        // The hand hull spans the mesh's bounding box of MICO_KINEMATICS.md §1.4 (z −120.4…0 mm).
        let hand = robot.tree.index("m1n6s200_link_6").unwrap();
        let z: Vec<f64> = h.by_link[&hand].iter().map(|p| p.z).collect();
        let lo = z.iter().cloned().fold(f64::MAX, f64::min);
        let hi = z.iter().cloned().fold(f64::MIN, f64::max);
        assert!(
            (lo + 0.1204).abs() < 0.0005 && hi.abs() < 0.0005,
            "{lo} {hi}"
        );
    }

    #[test]
    fn a_bad_vertex_line_is_named() {
        let e = parse_vertices("v 1 2\n", Path::new("h.obj")).unwrap_err();
        assert_eq!(e.to_string(), "h.obj: line 1: a vertex needs three numbers");
    }
}
