//! The exact solids of a scene's objects, for physics: the same shapes and poses the synthetic
//! camera ray-casts, with masses.
//!
//! Spheres, boxes and cylinders are exact primitives. Mugs and bowls are compounds of convex
//! pieces that follow their shells (wall wedges, the floor, handle segments; the bowl's cap in
//! rings), because a shell's convex hull would fill its cavity. Mesh objects are handed on as
//! triangle meshes, for a convex decomposition by the caller.

use crate::{build_object, Geom, ObjectSpec, ObjectTruth, SceneSpec, SynthError};
use nalgebra::{Isometry3, Point3, Vector3};
use primgrasp_world::convert::vec_from_parry;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// One object's solid, in its body frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Solid {
    /// A ball about the body origin.
    Ball {
        /// m.
        radius: f64,
    },
    /// A box about the body origin.
    Cuboid {
        /// Half extents, m.
        half: Vector3<f64>,
    },
    /// A cylinder about the body origin, its axis along the body's **y** (parry's convention).
    Cylinder {
        /// m.
        radius: f64,
        /// m.
        half_height: f64,
    },
    /// Convex pieces, each the convex hull of its points (body frame).
    Convex(Vec<Vec<Point3<f64>>>),
    /// A closed triangle mesh (body frame), to be decomposed into convex parts.
    Mesh {
        /// Vertices, m.
        vertices: Vec<Point3<f64>>,
        /// Triangles.
        triangles: Vec<[u32; 3]>,
    },
}

/// A scene object ready for physics.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSolid {
    /// The solid.
    pub solid: Solid,
    /// Its body frame in the base frame.
    pub base_from_body: Isometry3<f64>,
    /// The scene file's mass, kg, if given.
    pub mass: Option<f64>,
    /// The density used when no mass is given, kg/m³ ([`ObjectSpec::default_density`]).
    pub density: f64,
    /// The object's ground truth (as `synth --truth` writes it, without the visibility counts).
    pub truth: ObjectTruth,
}

impl ObjectSpec {
    /// Household densities, kg/m³, for objects without a `mass`: sphere 400 (a tennis ball,
    /// 0.058 kg at r = 33 mm, is 385), cylinder 1000 (a full soup can: 0.35 kg at r = 33 mm,
    /// h = 0.10 m), box 150 (a cereal box: 0.40 kg at 0.19 × 0.07 × 0.27 m), mug and bowl 2000
    /// (ceramic, over the shell's own volume); meshes by their class.
    pub fn default_density(&self) -> f64 {
        let by_class = |c: &str| match c {
            "sphere" => 400.0,
            "cylinder" => 1000.0,
            _ => 150.0,
        };
        match self {
            ObjectSpec::Sphere { .. } => by_class("sphere"),
            ObjectSpec::Cylinder { .. } => by_class("cylinder"),
            ObjectSpec::Box { .. } => by_class("box"),
            ObjectSpec::Mug { .. } | ObjectSpec::Bowl { .. } => 2000.0,
            ObjectSpec::Mesh { class, .. } => by_class(class),
        }
    }
}

/// The solids of every object of `spec`, in scene order.
pub fn solids(spec: &SceneSpec) -> Result<Vec<ObjectSolid>, SynthError> {
    spec.validate()?;
    let mut out = Vec::with_capacity(spec.objects.len());
    for (i, o) in spec.objects.iter().enumerate() {
        let label = 10 * (i as u32 + 2);
        let (geom, pose, mut truth) = build_object(o, spec, i, label)?;
        truth.label = label;
        let solid = match (o, geom) {
            (_, Geom::Ball(b)) => Solid::Ball { radius: b.radius },
            (_, Geom::Cuboid(c)) => Solid::Cuboid {
                half: vec_from_parry(&c.half_extents),
            },
            (_, Geom::Cylinder(c)) => Solid::Cylinder {
                radius: c.radius,
                half_height: c.half_height,
            },
            (
                ObjectSpec::Mug {
                    radius,
                    height,
                    handle,
                    ..
                },
                _,
            ) => Solid::Convex(mug_pieces(*radius, *height, mug_wall(*radius), *handle)),
            (ObjectSpec::Bowl { radius, height, .. }, _) => {
                Solid::Convex(bowl_pieces(*radius, *height, bowl_wall(*radius)))
            }
            (_, Geom::Mesh(m)) => Solid::Mesh {
                vertices: m
                    .vertices()
                    .iter()
                    .map(|v| Point3::from(vec_from_parry(v)))
                    .collect(),
                triangles: m.indices().to_vec(),
            },
        };
        out.push(ObjectSolid {
            solid,
            base_from_body: pose,
            mass: o.mass(),
            density: o.default_density(),
            truth,
        });
    }
    Ok(out)
}

/// The mug's wall, as the synthetic camera sees it (`mesh::mug`).
pub(crate) fn mug_wall(r: f64) -> f64 {
    (r * 0.1).max(0.003)
}

/// The bowl's wall, as the synthetic camera sees it (`mesh::bowl`).
pub(crate) fn bowl_wall(r: f64) -> f64 {
    (r * 0.05).max(0.003)
}

const SEGMENTS: usize = 24;

fn ring_point(rad: f64, i: usize, z: f64) -> Point3<f64> {
    let a = i as f64 / SEGMENTS as f64 * TAU;
    Point3::new(rad * a.cos(), rad * a.sin(), z)
}

/// A mug of `mesh::mug`'s shape (standing on z = 0 about z, handle on +x) as convex pieces:
/// 24 wall wedges, the floor, and 8 handle segments.
pub fn mug_pieces(r: f64, h: f64, wall: f64, handle: bool) -> Vec<Vec<Point3<f64>>> {
    let bottom = wall.min(h / 4.0);
    let mut pieces = Vec::new();
    for i in 0..SEGMENTS {
        let mut p = Vec::with_capacity(8);
        for k in [i, i + 1] {
            p.push(ring_point(r, k, 0.0));
            p.push(ring_point(r, k, h));
            p.push(ring_point(r - wall, k, bottom));
            p.push(ring_point(r - wall, k, h));
        }
        pieces.push(p);
    }
    let mut floor = Vec::with_capacity(2 * SEGMENTS);
    for i in 0..SEGMENTS {
        floor.push(ring_point(r - wall, i, 0.0));
        floor.push(ring_point(r - wall, i, bottom));
    }
    pieces.push(floor);
    if handle {
        let (big, small) = (0.3 * h, (0.09 * h).max(0.006));
        let (nu, nv) = (8, 8);
        let ring = |u: f64| -> Vec<Point3<f64>> {
            (0..nv)
                .map(|j| {
                    let v = j as f64 / nv as f64 * TAU;
                    let rr = big + small * v.cos();
                    Point3::new(
                        r - small + rr * u.cos(),
                        small * v.sin(),
                        h / 2.0 + rr * u.sin(),
                    )
                })
                .collect()
        };
        for i in 0..nu {
            let u0 = -FRAC_PI_2 + PI * i as f64 / nu as f64;
            let u1 = -FRAC_PI_2 + PI * (i + 1) as f64 / nu as f64;
            let mut p = ring(u0);
            p.extend(ring(u1));
            pieces.push(p);
        }
    }
    pieces
}

/// A bowl of `mesh::bowl`'s shape (a spherical-cap shell on z = 0, open at the top) as convex
/// pieces: 6 rings of 24 shell patches.
pub fn bowl_pieces(r: f64, h: f64, wall: f64) -> Vec<Vec<Point3<f64>>> {
    let big = (r * r + h * h) / (2.0 * h);
    let start = (1.0 - h / big).clamp(-1.0, 1.0).acos();
    let rings = 6;
    let at = |radius: f64, k: usize, i: usize| -> Point3<f64> {
        let a = start * k as f64 / rings as f64;
        let (rr, z) = (radius * a.sin(), big - radius * a.cos());
        let mut p = ring_point(rr, i, z.max(0.0));
        p.z = z.max(0.0);
        p
    };
    let mut pieces = Vec::new();
    for k in 0..rings {
        for i in 0..SEGMENTS {
            let mut p = Vec::with_capacity(8);
            for (kk, ii) in [(k, i), (k, i + 1), (k + 1, i), (k + 1, i + 1)] {
                p.push(at(big, kk, ii));
                p.push(at(big - wall, kk, ii));
            }
            pieces.push(p);
        }
    }
    pieces
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(text: &str) -> SceneSpec {
        SceneSpec::from_toml(text, "t.toml", std::path::Path::new(".")).unwrap()
    }

    #[test]
    fn primitives_are_exact_and_placed_like_the_camera_sees_them() {
        let s = scene(
            "[[objects]]\nkind = \"cylinder\"\nposition = [0.4, 0.1]\nradius = 0.03\nheight = 0.1\n\
             [[objects]]\nkind = \"box\"\nposition = [0.5, -0.1]\nsize = [0.1, 0.05, 0.2]\nyaw_deg = 30\nmass = 0.4\n",
        );
        let v = solids(&s).unwrap();
        assert_eq!(
            v[0].solid,
            Solid::Cylinder {
                radius: 0.03,
                half_height: 0.05
            }
        );
        // The body's y (the cylinder's axis) is up, its centre at mid-height.
        let axis = v[0].base_from_body.rotation * Vector3::y();
        assert!((axis - Vector3::z()).norm() < 1e-12, "{axis}");
        assert!(
            (v[0].base_from_body.translation.vector - Vector3::new(0.4, 0.1, 0.05)).norm() < 1e-12
        );
        assert_eq!(v[0].mass, None);
        assert_eq!(v[0].density, 1000.0);
        assert_eq!(v[1].mass, Some(0.4));
        match v[1].solid {
            Solid::Cuboid { half } => {
                assert!((half - Vector3::new(0.05, 0.025, 0.1)).norm() < 1e-12)
            }
            ref s => panic!("{s:?}"),
        }
    }

    #[test]
    fn mug_pieces_stay_in_the_shell() {
        let (r, h) = (0.04, 0.1);
        let w = mug_wall(r);
        let pieces = mug_pieces(r, h, w, false);
        assert_eq!(pieces.len(), SEGMENTS + 1);
        for p in pieces.iter().take(SEGMENTS) {
            for q in p {
                let rad = q.x.hypot(q.y);
                assert!(rad <= r + 1e-12 && rad >= r - w - 1e-12, "{q}");
                assert!((0.0..=h + 1e-12).contains(&q.z));
            }
        }
        // The cavity stays open: no wall piece reaches the axis.
        assert!(pieces[..SEGMENTS]
            .iter()
            .all(|p| p.iter().all(|q| q.x.hypot(q.y) > r - w - 1e-9)));
    }

    #[test]
    fn a_bad_mass_is_named() {
        let e = SceneSpec::from_toml(
            "[[objects]]\nkind = \"sphere\"\nposition = [0.4, 0]\nradius = 0.03\nmass = 0\n",
            "s.toml",
            std::path::Path::new("."),
        )
        .and_then(|s| solids(&s))
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.toml: objects[0].mass: 0 is not a mass in kg (0, 100)"
        );
    }
}
