//! Synthetic Kinect-like tabletop scans with ground truth.
//!
//! A [`SceneSpec`] (TOML) places spheres, upright and lying cylinders, boxes, mugs and meshes on
//! a table in the robot base frame (REP-103: x forward, y left, z up; the table top is z = 0,
//! where the robot stands). [`render`] ray-casts a pinhole depth camera (640×480, fx = fy = 525,
//! cx = 319.5, cy = 239.5 by default) with parry3d and applies the Kinect v1 noise model:
//! - axial noise σ(z) = 0.0012 + 0.0019·(z − 0.4)² m (Nguyen, Izadi & Lovell 2012);
//! - disparity quantization to 1/8 pixel with a 7.5 cm baseline;
//! - dropout where the ray meets the surface at more than `grazing_deg` (default 80°) from its
//!   normal, and at random with probability `dropout`.
//!
//! The default camera stands behind and above the robot, as in the paper: 1.5 m above the ground
//! with the table top at 0.75 m, i.e. 0.75 m above the base, looking at the workspace.
//!
//! The output is an organized cloud in the camera's optical frame (x right, y down, z forward)
//! with a `label` per point (0 none, 1 table, 2 floor, 10·(k + 2) object k, as in mOSD) and a
//! [`GroundTruth`] with every pose, size and visible-surface centroid. Everything is
//! deterministic by seed.
//!
//! ```
//! let spec = primgrasp_synth::SceneSpec::builtin("default").unwrap();
//! let scan = primgrasp_synth::render(&spec, 7).unwrap();
//! assert_eq!((scan.cloud.width, scan.cloud.height), (640, 480));
//! assert_eq!(scan.truth.objects.len(), 3);
//! ```
#![deny(missing_docs)]

pub mod mesh;
pub mod solid;

use mesh::Mesh;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, TriMesh};
use primgrasp_cloud::frames::{pose_to_xyz_xyzw, Pose};
use primgrasp_cloud::Cloud;
use primgrasp_world::convert::{point_to_parry, pose_to_parry, vec_from_parry, vec_to_parry};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Errors of scene loading and rendering.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SynthError {
    /// The scene file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The scene file is not valid TOML for a scene.
    #[error("{path}: {message}")]
    Toml {
        /// The file.
        path: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A field has an invalid value.
    #[error("{field}: {message}")]
    Invalid {
        /// The field, e.g. `objects[2].radius`.
        field: String,
        /// Why.
        message: String,
    },
    /// A mesh could not be loaded.
    #[error(transparent)]
    Mesh(#[from] mesh::MeshError),
    /// An unknown built-in scene name.
    #[error("unknown built-in scene {0:?} (known: {known})", known = BUILTIN_NAMES.join(", "))]
    UnknownBuiltin(String),
}

/// Camera settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Optical centre in the base frame, m.
    pub position: [f64; 3],
    /// Point the optical axis passes through, base frame, m.
    pub look_at: [f64; 3],
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Focal lengths and principal point, pixels.
    pub fx: f64,
    /// See `fx`.
    pub fy: f64,
    /// See `fx`.
    pub cx: f64,
    /// See `fx`.
    pub cy: f64,
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self {
            position: [-0.30, 0.0, 0.75],
            look_at: [0.45, 0.0, 0.0],
            width: 640,
            height: 480,
            fx: 525.0,
            fy: 525.0,
            cx: 319.5,
            cy: 239.5,
        }
    }
}

impl CameraSpec {
    /// The camera pose in the base frame (optical frame: z along the view, x right, y down).
    pub fn base_from_camera(&self) -> Pose {
        let pos = Vector3::from(self.position);
        let z = (Vector3::from(self.look_at) - pos).normalize();
        let up = Vector3::z();
        let x = {
            let c = z.cross(&up);
            if c.norm() < 1e-6 {
                Vector3::y() * -1.0
            } else {
                c.normalize()
            }
        };
        let y = z.cross(&x);
        Isometry3::from_parts(
            Translation3::from(pos),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                Matrix3::from_columns(&[x, y, z]),
            )),
        )
    }
}

/// The table: a slab whose top is at `top_z`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TableSpec {
    /// Centre of the top face in x and y, m.
    pub center: [f64; 2],
    /// Length (x) and width (y), m.
    pub size: [f64; 2],
    /// Slab thickness, m.
    pub thickness: f64,
    /// Height of the top in the base frame, m.
    pub top_z: f64,
    /// Height of the floor in the base frame, m (the table top is 0.75 m above it).
    pub floor_z: f64,
}

impl Default for TableSpec {
    fn default() -> Self {
        Self {
            center: [0.45, 0.0],
            size: [1.0, 1.4],
            thickness: 0.04,
            top_z: 0.0,
            floor_z: -0.75,
        }
    }
}

/// Sensor noise.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    /// Apply the Kinect v1 axial noise and disparity quantization.
    pub kinect: bool,
    /// Random dropout probability per pixel.
    pub dropout: f64,
    /// Drop returns whose incidence angle exceeds this, degrees.
    pub grazing_deg: f64,
}

impl Default for NoiseSpec {
    fn default() -> Self {
        Self {
            kinect: true,
            dropout: 0.01,
            grazing_deg: 80.0,
        }
    }
}

/// One object on the table. Its position is the centre of its footprint on the table, its yaw
/// turns it about base z.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ObjectSpec {
    /// A sphere resting on the table.
    Sphere {
        /// [x, y] on the table, m.
        position: [f64; 2],
        /// Height of its footprint above the table top, m (default 0; more stands it on
        /// another object of the scene).
        #[serde(default)]
        elevation: f64,
        /// Mass, kg (default: the kind's household density × the solid's volume; see
        /// [`ObjectSpec::default_density`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        mass: Option<f64>,
        /// Colour, sRGB 0-255 (default: the scene's palette by object index, [`PALETTE`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rgb: Option<[u8; 3]>,
        /// Radius, m.
        radius: f64,
    },
    /// A cylinder, upright or lying (axis along its yaw direction).
    Cylinder {
        /// [x, y] on the table, m.
        position: [f64; 2],
        /// Height of its footprint above the table top, m (default 0; more stands it on
        /// another object of the scene).
        #[serde(default)]
        elevation: f64,
        /// Mass, kg (default: the kind's household density × the solid's volume; see
        /// [`ObjectSpec::default_density`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        mass: Option<f64>,
        /// Colour, sRGB 0-255 (default: the scene's palette by object index, [`PALETTE`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rgb: Option<[u8; 3]>,
        /// Radius, m.
        radius: f64,
        /// Height (length along the axis), m.
        height: f64,
        /// Lying on its side.
        #[serde(default)]
        lying: bool,
        /// Yaw, degrees.
        #[serde(default)]
        yaw_deg: f64,
    },
    /// A box standing on its bottom face.
    Box {
        /// [x, y] on the table, m.
        position: [f64; 2],
        /// Height of its footprint above the table top, m (default 0; more stands it on
        /// another object of the scene).
        #[serde(default)]
        elevation: f64,
        /// Mass, kg (default: the kind's household density × the solid's volume; see
        /// [`ObjectSpec::default_density`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        mass: Option<f64>,
        /// Colour, sRGB 0-255 (default: the scene's palette by object index, [`PALETTE`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rgb: Option<[u8; 3]>,
        /// Size along its x, y, z, m.
        size: [f64; 3],
        /// Yaw, degrees.
        #[serde(default)]
        yaw_deg: f64,
    },
    /// A mug: a cylindrical shell with a closed bottom and, by default, a handle on its +x side.
    Mug {
        /// [x, y] on the table, m.
        position: [f64; 2],
        /// Height of its footprint above the table top, m (default 0; more stands it on
        /// another object of the scene).
        #[serde(default)]
        elevation: f64,
        /// Mass, kg (default: the kind's household density × the solid's volume; see
        /// [`ObjectSpec::default_density`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        mass: Option<f64>,
        /// Colour, sRGB 0-255 (default: the scene's palette by object index, [`PALETTE`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rgb: Option<[u8; 3]>,
        /// Outer radius of the body, m.
        radius: f64,
        /// Height, m.
        height: f64,
        /// With a handle.
        #[serde(default = "yes")]
        handle: bool,
        /// Yaw, degrees (0: handle toward +x).
        #[serde(default)]
        yaw_deg: f64,
    },
    /// A bowl: a spherical-cap shell, open at the top (a cylinder for the paper's Table V).
    Bowl {
        /// [x, y] on the table, m.
        position: [f64; 2],
        /// Height of its footprint above the table top, m (default 0; more stands it on
        /// another object of the scene).
        #[serde(default)]
        elevation: f64,
        /// Mass, kg (default: the kind's household density × the solid's volume; see
        /// [`ObjectSpec::default_density`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        mass: Option<f64>,
        /// Colour, sRGB 0-255 (default: the scene's palette by object index, [`PALETTE`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rgb: Option<[u8; 3]>,
        /// Rim radius, m.
        radius: f64,
        /// Height, m.
        height: f64,
    },
    /// A mesh file (OBJ or STL, metres, +z up), re-centred on its footprint and set on the table.
    Mesh {
        /// [x, y] on the table, m.
        position: [f64; 2],
        /// Height of its footprint above the table top, m (default 0; more stands it on
        /// another object of the scene).
        #[serde(default)]
        elevation: f64,
        /// Mass, kg (default: the kind's household density × the solid's volume; see
        /// [`ObjectSpec::default_density`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        mass: Option<f64>,
        /// Colour, sRGB 0-255 (default: the scene's palette by object index, [`PALETTE`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rgb: Option<[u8; 3]>,
        /// Path, relative to the scene file.
        path: PathBuf,
        /// Uniform scale.
        #[serde(default = "one")]
        scale: f64,
        /// Yaw, degrees.
        #[serde(default)]
        yaw_deg: f64,
        /// Primitive class for ground truth: sphere, cylinder or box.
        class: String,
    },
}

impl ObjectSpec {
    /// Height of the object's footprint above the table top, m.
    pub fn elevation(&self) -> f64 {
        match self {
            Self::Sphere { elevation, .. }
            | Self::Cylinder { elevation, .. }
            | Self::Box { elevation, .. }
            | Self::Mug { elevation, .. }
            | Self::Bowl { elevation, .. }
            | Self::Mesh { elevation, .. } => *elevation,
        }
    }

    /// The colour given in the scene file, sRGB.
    pub fn rgb(&self) -> Option<[u8; 3]> {
        match self {
            Self::Sphere { rgb, .. }
            | Self::Cylinder { rgb, .. }
            | Self::Box { rgb, .. }
            | Self::Mug { rgb, .. }
            | Self::Bowl { rgb, .. }
            | Self::Mesh { rgb, .. } => *rgb,
        }
    }

    /// The mass given in the scene file, kg.
    pub fn mass(&self) -> Option<f64> {
        match self {
            Self::Sphere { mass, .. }
            | Self::Cylinder { mass, .. }
            | Self::Box { mass, .. }
            | Self::Mug { mass, .. }
            | Self::Bowl { mass, .. }
            | Self::Mesh { mass, .. } => *mass,
        }
    }
}

fn yes() -> bool {
    true
}
fn one() -> f64 {
    1.0
}

/// A synthetic scene.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SceneSpec {
    /// The camera.
    pub camera: CameraSpec,
    /// The table.
    pub table: TableSpec,
    /// Sensor noise.
    pub noise: NoiseSpec,
    /// The objects.
    pub objects: Vec<ObjectSpec>,
    /// Folder that relative mesh paths are resolved against (set when loading a file).
    #[serde(skip)]
    pub base_dir: PathBuf,
}

/// Names of the built-in scenes.
pub const BUILTIN_NAMES: &[&str] = &["default", "mug", "primitives"];

impl SceneSpec {
    /// A built-in scene: `default` (a ball, an upright can and a box), `mug` (a mug with its
    /// handle away from the robot), `primitives` (one of each, a lying can included).
    pub fn builtin(name: &str) -> Result<Self, SynthError> {
        let objects = match name {
            "default" => vec![
                ObjectSpec::Sphere {
                    position: [0.42, 0.18],
                    elevation: 0.0,
                    mass: None,
                    rgb: None,
                    radius: 0.035,
                },
                ObjectSpec::Cylinder {
                    position: [0.45, 0.0],
                    elevation: 0.0,
                    mass: None,
                    rgb: None,
                    radius: 0.033,
                    height: 0.12,
                    lying: false,
                    yaw_deg: 0.0,
                },
                ObjectSpec::Box {
                    position: [0.40, -0.20],
                    elevation: 0.0,
                    mass: None,
                    rgb: None,
                    size: [0.06, 0.16, 0.20],
                    yaw_deg: 20.0,
                },
            ],
            "mug" => vec![ObjectSpec::Mug {
                position: [0.45, 0.0],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.04,
                height: 0.10,
                handle: true,
                yaw_deg: 60.0,
            }],
            "primitives" => vec![
                ObjectSpec::Sphere {
                    position: [0.40, 0.22],
                    elevation: 0.0,
                    mass: None,
                    rgb: None,
                    radius: 0.04,
                },
                ObjectSpec::Cylinder {
                    position: [0.50, 0.08],
                    elevation: 0.0,
                    mass: None,
                    rgb: None,
                    radius: 0.035,
                    height: 0.13,
                    lying: false,
                    yaw_deg: 0.0,
                },
                ObjectSpec::Cylinder {
                    position: [0.38, -0.06],
                    elevation: 0.0,
                    mass: None,
                    rgb: None,
                    radius: 0.03,
                    height: 0.14,
                    lying: true,
                    yaw_deg: 70.0,
                },
                ObjectSpec::Box {
                    position: [0.50, -0.22],
                    elevation: 0.0,
                    mass: None,
                    rgb: None,
                    size: [0.05, 0.12, 0.18],
                    yaw_deg: -30.0,
                },
            ],
            other => return Err(SynthError::UnknownBuiltin(other.into())),
        };
        Ok(Self {
            objects,
            ..Self::default()
        })
    }

    /// Parses a scene from TOML text; `base_dir` resolves relative mesh paths.
    pub fn from_toml(text: &str, origin: &str, base_dir: &Path) -> Result<Self, SynthError> {
        let mut s: SceneSpec = toml::from_str(text).map_err(|e| SynthError::Toml {
            path: origin.into(),
            message: primgrasp_cloud::textpos::at_span(text, e.span(), e.message()),
        })?;
        s.base_dir = base_dir.to_path_buf();
        // Name the file in front of the field.
        s.validate().map_err(|e| match e {
            SynthError::Invalid { field, message } => SynthError::Invalid {
                field: format!("{origin}: {field}"),
                message,
            },
            e => e,
        })?;
        Ok(s)
    }

    /// Reads a scene file.
    pub fn read(path: &Path) -> Result<Self, SynthError> {
        let text = std::fs::read_to_string(path).map_err(|source| SynthError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(
            &text,
            &path.display().to_string(),
            path.parent().unwrap_or(Path::new(".")),
        )
    }

    /// Checks every field's domain.
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |field: String, message: &str| {
            Err(SynthError::Invalid {
                field,
                message: message.into(),
            })
        };
        let c = &self.camera;
        if c.width == 0 || c.height == 0 || c.width * c.height > 16_000_000 {
            return bad(
                "camera.width/height".into(),
                "must be 1..=16 million pixels in all",
            );
        }
        if !(c.fx > 0.0 && c.fy > 0.0) {
            return bad("camera.fx/fy".into(), "must be positive");
        }
        if (Vector3::from(c.look_at) - Vector3::from(c.position)).norm() < 1e-6 {
            return bad("camera.look_at".into(), "must differ from camera.position");
        }
        if !(self.noise.dropout >= 0.0 && self.noise.dropout < 1.0) {
            return bad("noise.dropout".into(), "must be in [0, 1)");
        }
        for (i, o) in self.objects.iter().enumerate() {
            let pos = |v: f64, name: &str| -> Result<(), SynthError> {
                if v.is_finite() && v > 0.0 && v < 5.0 {
                    Ok(())
                } else {
                    Err(SynthError::Invalid {
                        field: format!("objects[{i}].{name}"),
                        message: format!("{v} is not a size in metres (0, 5)"),
                    })
                }
            };
            let e = o.elevation();
            if !(e.is_finite() && (0.0..5.0).contains(&e)) {
                return bad(
                    format!("objects[{i}].elevation"),
                    "must be a height in metres in [0, 5)",
                );
            }
            if let Some(m) = o.mass() {
                if !(m.is_finite() && m > 0.0 && m < 100.0) {
                    return bad(
                        format!("objects[{i}].mass"),
                        &format!("{m} is not a mass in kg (0, 100)"),
                    );
                }
            }
            match o {
                ObjectSpec::Sphere { radius, .. } => pos(*radius, "radius")?,
                ObjectSpec::Cylinder { radius, height, .. }
                | ObjectSpec::Mug { radius, height, .. }
                | ObjectSpec::Bowl { radius, height, .. } => {
                    pos(*radius, "radius")?;
                    pos(*height, "height")?;
                }
                ObjectSpec::Box { size, .. } => {
                    for (k, s) in size.iter().enumerate() {
                        pos(*s, &format!("size[{k}]"))?;
                    }
                }
                ObjectSpec::Mesh { scale, class, .. } => {
                    pos(*scale, "scale")?;
                    if !matches!(class.as_str(), "sphere" | "cylinder" | "box") {
                        return bad(
                            format!("objects[{i}].class"),
                            "must be sphere, cylinder or box",
                        );
                    }
                }
            }
        }
        Ok(())
    }
}

/// Ground truth of one object.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ObjectTruth {
    /// Index in the scene's object list.
    pub id: usize,
    /// Its `label` value in the cloud.
    pub label: u32,
    /// The primitive class: sphere, cylinder or box.
    pub primitive: String,
    /// What it is: sphere, cylinder, box, mug or mesh.
    pub kind: String,
    /// Pose of the object frame (centre; z along a cylinder's axis) in the base frame,
    /// `[x, y, z, qx, qy, qz, qw]`.
    pub base_from_object: [f64; 7],
    /// Radius (sphere, cylinder, mug), m.
    pub radius: Option<f64>,
    /// Height / length along the axis (cylinder, mug), m.
    pub height: Option<f64>,
    /// Full size along the object axes (box, mesh bounds), m.
    pub size: Option<[f64; 3]>,
    /// Whether a cylinder lies on its side.
    pub lying: bool,
    /// Direction of a mug's handle from its axis, base frame.
    pub handle_direction: Option<[f64; 3]>,
    /// Pixels that see the object (after dropout).
    pub visible_points: usize,
    /// Centroid of the noise-free visible surface points, base frame, m.
    pub visible_centroid: [f64; 3],
}

/// Ground truth of a scan.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct GroundTruth {
    /// Camera pose in the base frame, `[x, y, z, qx, qy, qz, qw]`.
    pub base_from_camera: [f64; 7],
    /// Intrinsics `[fx, fy, cx, cy]`.
    pub intrinsics: [f64; 4],
    /// The table plane in the base frame: normal and offset (n·p + d = 0).
    pub table_normal: [f64; 3],
    /// See `table_normal`.
    pub table_offset: f64,
    /// Seed used.
    pub seed: u64,
    /// The objects.
    pub objects: Vec<ObjectTruth>,
}

/// A rendered scan.
#[derive(Debug, Clone)]
pub struct Scan {
    /// The organized cloud in the camera frame, with labels.
    pub cloud: Cloud,
    /// Ground truth.
    pub truth: GroundTruth,
    /// The camera pose.
    pub base_from_camera: Pose,
}

enum Geom {
    Ball(Ball),
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Mesh(Box<TriMesh>),
}

impl Geom {
    fn cast(
        &self,
        pose: &parry3d_f64::math::Pose,
        ray: &Ray,
        max: f64,
    ) -> Option<parry3d_f64::query::RayIntersection> {
        match self {
            Geom::Ball(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            Geom::Cuboid(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            Geom::Cylinder(s) => s.cast_ray_and_get_normal(pose, ray, max, true),
            Geom::Mesh(s) => s.cast_ray_and_get_normal(pose, ray, max, false),
        }
    }
}

struct Body {
    geom: Geom,
    pose: parry3d_f64::math::Pose,
    label: u32,
}

/// The colours objects get when the scene file gives none, by object index (sRGB): ten
/// distinct household hues, so that neighbouring objects differ as they mostly do on a real
/// table (an object's `rgb` overrides it; give two objects one colour to test depth alone).
pub const PALETTE: [[u8; 3]; 10] = [
    [200, 40, 40],
    [40, 90, 190],
    [230, 190, 40],
    [40, 150, 70],
    [235, 235, 225],
    [130, 60, 150],
    [230, 120, 30],
    [60, 170, 180],
    [120, 80, 40],
    [60, 60, 60],
];
/// The table's colour (a light wood), sRGB.
pub const TABLE_RGB: [u8; 3] = [176, 132, 88];
/// The floor's colour, sRGB.
pub const FLOOR_RGB: [u8; 3] = [110, 110, 115];
/// The colour sensor's noise, sRGB units (σ per channel).
const COLOUR_NOISE: f64 = 2.0;

/// Baseline × focal length of the Kinect v1, for disparity (m·px): 0.075 m × 525 px.
const KINECT_BF: f64 = 0.075 * 525.0;

/// Renders a scene. `seed` drives the noise and dropout.
pub fn render(spec: &SceneSpec, seed: u64) -> Result<Scan, SynthError> {
    spec.validate()?;
    let base_from_camera = spec.camera.base_from_camera();
    let t = &spec.table;
    let mut bodies = vec![
        Body {
            geom: Geom::Cuboid(Cuboid::new(vec_to_parry(&Vector3::new(
                t.size[0] / 2.0,
                t.size[1] / 2.0,
                t.thickness / 2.0,
            )))),
            pose: pose_to_parry(&Isometry3::translation(
                t.center[0],
                t.center[1],
                t.top_z - t.thickness / 2.0,
            )),
            label: 1,
        },
        Body {
            geom: Geom::Cuboid(Cuboid::new(vec_to_parry(&Vector3::new(10.0, 10.0, 0.05)))),
            pose: pose_to_parry(&Isometry3::translation(0.0, 0.0, t.floor_z - 0.05)),
            label: 2,
        },
    ];
    let mut truths = Vec::new();
    for (i, o) in spec.objects.iter().enumerate() {
        let label = 10 * (i as u32 + 2);
        let (geom, pose, mut truth) = build_object(o, spec, i, label)?;
        truth.label = label;
        bodies.push(Body {
            geom,
            pose: pose_to_parry(&pose),
            label,
        });
        truths.push(truth);
    }
    let c = &spec.camera;
    let mut rng = Pcg64::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).map_err(|e| SynthError::Invalid {
        field: "noise".into(),
        message: e.to_string(),
    })?;
    let cos_graze = spec.noise.grazing_deg.to_radians().cos();
    let origin = point_to_parry(&Point3::from(base_from_camera.translation.vector));
    let mut points = Vec::with_capacity(c.width * c.height);
    let mut labels = Vec::with_capacity(c.width * c.height);
    let mut rgba = Vec::with_capacity(c.width * c.height);
    // The colour noise has its own stream, so the depth noise is the same with or without it.
    let mut colour_rng = Pcg64::seed_from_u64(seed ^ 0xC010_5EED);
    let colours: Vec<[u8; 3]> = spec
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| o.rgb().unwrap_or(PALETTE[i % PALETTE.len()]))
        .collect();
    let shade = |base: [u8; 3], cos_inc: f64, rng: &mut Pcg64| -> u32 {
        // Lambertian with ambient light, and the sensor's noise.
        let k = 0.55 + 0.45 * cos_inc;
        let ch = |v: u8, rng: &mut Pcg64| -> u32 {
            let n: f64 = unit.sample(rng);
            (v as f64 * k + COLOUR_NOISE * n).round().clamp(0.0, 255.0) as u32
        };
        let (r, g, b) = (ch(base[0], rng), ch(base[1], rng), ch(base[2], rng));
        0xFF00_0000 | r << 16 | g << 8 | b
    };
    let mut sums = vec![(Vector3::zeros(), 0usize); truths.len()];
    for r in 0..c.height {
        for col in 0..c.width {
            let d_cam = Vector3::new((col as f64 - c.cx) / c.fx, (r as f64 - c.cy) / c.fy, 1.0);
            let d_base = base_from_camera.rotation * d_cam;
            let ray = Ray::new(origin, vec_to_parry(&d_base.normalize()));
            let mut best: Option<(f64, Vector3<f64>, u32)> = None;
            for b in &bodies {
                let max = best.as_ref().map_or(20.0, |x| x.0);
                if let Some(hit) = b.geom.cast(&b.pose, &ray, max) {
                    if best.as_ref().is_none_or(|x| hit.time_of_impact < x.0) {
                        best = Some((hit.time_of_impact, vec_from_parry(&hit.normal), b.label));
                    }
                }
            }
            // Draw every random number for every pixel, so noise does not shift with the scene.
            let (u_drop, n_axial): (f64, f64) = (rng.random(), unit.sample(&mut rng));
            let Some((toi, normal, label)) = best else {
                points.push([f32::NAN; 3]);
                labels.push(0);
                rgba.push(0);
                continue;
            };
            let dir = d_base.normalize();
            let cos_inc = normal.dot(&-dir).abs();
            if u_drop < spec.noise.dropout || cos_inc < cos_graze {
                points.push([f32::NAN; 3]);
                labels.push(0);
                rgba.push(0);
                continue;
            }
            let z_true = toi / d_base.norm(); // optical depth: d_cam has z = 1
            if label >= 20 {
                let k = (label / 10 - 2) as usize;
                sums[k].0 += (base_from_camera.translation.vector + dir * toi).into_owned();
                sums[k].1 += 1;
            }
            let z = if spec.noise.kinect {
                let sigma = 0.0012 + 0.0019 * (z_true - 0.4).powi(2);
                let zn = (z_true + sigma * n_axial).max(0.05);
                let disparity = (KINECT_BF / zn * 8.0).round() / 8.0;
                KINECT_BF / disparity.max(1e-6)
            } else {
                z_true
            };
            let p = d_cam * z;
            points.push([p.x as f32, p.y as f32, p.z as f32]);
            labels.push(label);
            let base = match label {
                1 => TABLE_RGB,
                l if l >= 20 => colours[(l / 10 - 2) as usize],
                _ => FLOOR_RGB,
            };
            rgba.push(shade(base, cos_inc, &mut colour_rng));
        }
    }
    for (k, tr) in truths.iter_mut().enumerate() {
        tr.visible_points = sums[k].1;
        let c = if sums[k].1 > 0 {
            sums[k].0 / sums[k].1 as f64
        } else {
            Vector3::zeros()
        };
        tr.visible_centroid = [c.x, c.y, c.z];
    }
    let cloud = Cloud {
        width: c.width,
        height: c.height,
        points,
        rgba: Some(rgba),
        label: Some(labels),
        ..Cloud::default()
    };
    let truth = GroundTruth {
        base_from_camera: pose_to_xyz_xyzw(&base_from_camera),
        intrinsics: [c.fx, c.fy, c.cx, c.cy],
        table_normal: [0.0, 0.0, 1.0],
        table_offset: -t.top_z,
        seed,
        objects: truths,
    };
    Ok(Scan {
        cloud,
        truth,
        base_from_camera,
    })
}

/// An object's footprint on the table: an oriented rectangle in the table plane that holds
/// everything of the object (a round object's is the square about its circle; a mug's reaches
/// over its handle on every side, whichever way the handle points).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Centre [x, y], m.
    pub center: [f64; 2],
    /// Half extents along the rectangle's own axes, m.
    pub half: [f64; 2],
    /// The rectangle's first axis from base x, rad.
    pub yaw_rad: f64,
}

impl Footprint {
    fn axes(&self) -> [[f64; 2]; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [[c, s], [-s, c]]
    }

    /// Whether the two rectangles come closer than `gap` (a separating-axis test on the four
    /// axes, each rectangle grown by `gap` / 2).
    pub fn overlaps(&self, other: &Footprint, gap: f64) -> bool {
        let d = [
            other.center[0] - self.center[0],
            other.center[1] - self.center[1],
        ];
        let (a, b) = (self.axes(), other.axes());
        let dot = |u: [f64; 2], v: [f64; 2]| u[0] * v[0] + u[1] * v[1];
        let reach = |f: &Footprint, ax: [[f64; 2]; 2], n: [f64; 2]| {
            (f.half[0] + gap / 2.0) * dot(ax[0], n).abs()
                + (f.half[1] + gap / 2.0) * dot(ax[1], n).abs()
        };
        a.iter()
            .chain(b.iter())
            .all(|&n| dot(d, n).abs() <= reach(self, a, n) + reach(other, b, n))
    }
}

impl ObjectSpec {
    /// The object's [`Footprint`]; a mesh is read (from `base_dir` when its path is relative)
    /// for its bounds, as [`render`] places it.
    pub fn footprint(&self, base_dir: &Path) -> Result<Footprint, SynthError> {
        let square = |position: &[f64; 2], r: f64| Footprint {
            center: *position,
            half: [r, r],
            yaw_rad: 0.0,
        };
        Ok(match self {
            ObjectSpec::Sphere {
                position, radius, ..
            }
            | ObjectSpec::Bowl {
                position, radius, ..
            } => square(position, *radius),
            ObjectSpec::Cylinder {
                position,
                radius,
                height,
                lying,
                yaw_deg,
                ..
            } => {
                if *lying {
                    Footprint {
                        center: *position,
                        half: [height / 2.0, *radius],
                        yaw_rad: yaw_deg.to_radians(),
                    }
                } else {
                    square(position, *radius)
                }
            }
            ObjectSpec::Mug {
                position,
                radius,
                height,
                handle,
                ..
            } => {
                // The handle reaches 0.3 h past the wall (`mesh::mug`: a half torus of major
                // radius 0.3 h); 0.39 h, its major plus its tube radius, leaves a margin.
                let reach = if *handle { 0.39 * height } else { 0.0 };
                square(position, radius + reach)
            }
            ObjectSpec::Box {
                position,
                size,
                yaw_deg,
                ..
            } => Footprint {
                center: *position,
                half: [size[0] / 2.0, size[1] / 2.0],
                yaw_rad: yaw_deg.to_radians(),
            },
            ObjectSpec::Mesh {
                position,
                path,
                scale,
                yaw_deg,
                ..
            } => {
                let full = if path.is_absolute() {
                    path.clone()
                } else {
                    base_dir.join(path)
                };
                let (lo, hi) = Mesh::read(&full)?.bounds();
                Footprint {
                    center: *position,
                    half: [(hi.x - lo.x) * scale / 2.0, (hi.y - lo.y) * scale / 2.0],
                    yaw_rad: yaw_deg.to_radians(),
                }
            }
        })
    }
}

fn yaw(deg: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians())
}

fn truth(id: usize, primitive: &str, kind: &str, pose: &Pose) -> ObjectTruth {
    ObjectTruth {
        id,
        label: 0,
        primitive: primitive.into(),
        kind: kind.into(),
        base_from_object: pose_to_xyz_xyzw(pose),
        radius: None,
        height: None,
        size: None,
        lying: false,
        handle_direction: None,
        visible_points: 0,
        visible_centroid: [0.0; 3],
    }
}

fn build_object(
    o: &ObjectSpec,
    spec: &SceneSpec,
    id: usize,
    _label: u32,
) -> Result<(Geom, Pose, ObjectTruth), SynthError> {
    let top = spec.table.top_z + o.elevation();
    // parry's cylinder axis is its local y: rotate it onto the object frame's z.
    let y_to_z = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
    Ok(match o {
        ObjectSpec::Sphere {
            position, radius, ..
        } => {
            let pose = Isometry3::translation(position[0], position[1], top + radius);
            let mut t = truth(id, "sphere", "sphere", &pose);
            t.radius = Some(*radius);
            (Geom::Ball(Ball::new(*radius)), pose, t)
        }
        ObjectSpec::Cylinder {
            position,
            radius,
            height,
            lying,
            yaw_deg,
            ..
        } => {
            let (rot, z) = if *lying {
                // Axis horizontal, along the yaw direction: object z → base (cos yaw, sin yaw, 0).
                (
                    yaw(*yaw_deg)
                        * UnitQuaternion::from_axis_angle(
                            &Vector3::y_axis(),
                            std::f64::consts::FRAC_PI_2,
                        ),
                    top + radius,
                )
            } else {
                (yaw(*yaw_deg), top + height / 2.0)
            };
            let pose = Isometry3::from_parts(Translation3::new(position[0], position[1], z), rot);
            let mut t = truth(id, "cylinder", "cylinder", &pose);
            t.radius = Some(*radius);
            t.height = Some(*height);
            t.lying = *lying;
            let geom_pose = Isometry3::from_parts(pose.translation, pose.rotation * y_to_z);
            return Ok((
                Geom::Cylinder(Cylinder::new(height / 2.0, *radius)),
                geom_pose,
                t,
            ));
        }
        ObjectSpec::Box {
            position,
            size,
            yaw_deg,
            ..
        } => {
            let pose = Isometry3::from_parts(
                Translation3::new(position[0], position[1], top + size[2] / 2.0),
                yaw(*yaw_deg),
            );
            let mut t = truth(id, "box", "box", &pose);
            t.size = Some(*size);
            (
                Geom::Cuboid(Cuboid::new(vec_to_parry(&(Vector3::from(*size) / 2.0)))),
                pose,
                t,
            )
        }
        ObjectSpec::Mug {
            position,
            radius,
            height,
            handle,
            yaw_deg,
            ..
        } => {
            let m = mesh::mug(*radius, *height, solid::mug_wall(*radius), *handle);
            let pose_foot = Isometry3::from_parts(
                Translation3::new(position[0], position[1], top),
                yaw(*yaw_deg),
            );
            let centre = Isometry3::from_parts(
                Translation3::new(position[0], position[1], top + height / 2.0),
                yaw(*yaw_deg),
            );
            let mut t = truth(id, "cylinder", "mug", &centre);
            t.radius = Some(*radius);
            t.height = Some(*height);
            if *handle {
                let d = yaw(*yaw_deg) * Vector3::x();
                t.handle_direction = Some([d.x, d.y, d.z]);
            }
            (trimesh(&m, "mug")?, pose_foot, t)
        }
        ObjectSpec::Bowl {
            position,
            radius,
            height,
            ..
        } => {
            let m = mesh::bowl(*radius, *height, solid::bowl_wall(*radius));
            let foot = Isometry3::translation(position[0], position[1], top);
            let centre = Isometry3::translation(position[0], position[1], top + height / 2.0);
            let mut t = truth(id, "cylinder", "bowl", &centre);
            t.radius = Some(*radius);
            t.height = Some(*height);
            (trimesh(&m, "bowl")?, foot, t)
        }
        ObjectSpec::Mesh {
            position,
            path,
            scale,
            yaw_deg,
            class,
            ..
        } => {
            let full = if path.is_absolute() {
                path.clone()
            } else {
                spec.base_dir.join(path)
            };
            let mut m = Mesh::read(&full)?;
            for v in &mut m.vertices {
                *v *= *scale;
            }
            let (lo, hi) = m.bounds();
            let shift = Vector3::new(-(lo.x + hi.x) / 2.0, -(lo.y + hi.y) / 2.0, -lo.z);
            for v in &mut m.vertices {
                *v += shift;
            }
            let size = hi - lo;
            let pose_foot = Isometry3::from_parts(
                Translation3::new(position[0], position[1], top),
                yaw(*yaw_deg),
            );
            let centre = Isometry3::from_parts(
                Translation3::new(position[0], position[1], top + size.z / 2.0),
                yaw(*yaw_deg),
            );
            let mut t = truth(id, class, "mesh", &centre);
            t.size = Some([size.x, size.y, size.z]);
            if class != "box" {
                t.radius = Some(size.x.min(size.y) / 2.0);
                t.height = Some(size.z);
            }
            (trimesh(&m, &full.display().to_string())?, pose_foot, t)
        }
    })
}

fn trimesh(m: &Mesh, name: &str) -> Result<Geom, SynthError> {
    let v = m.vertices.iter().map(point_to_parry).collect();
    TriMesh::new(v, m.triangles.clone())
        .map(|t| Geom::Mesh(Box::new(t)))
        .map_err(|e| SynthError::Invalid {
            field: format!("mesh {name}"),
            message: format!("{e:?}"),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn footprints_overlap_where_the_rectangles_meet() {
        let at = |x: f64, y: f64, hx: f64, hy: f64, deg: f64| Footprint {
            center: [x, y],
            half: [hx, hy],
            yaw_rad: deg.to_radians(),
        };
        // Two 10 cm squares: 10 cm between centres touch, 10.5 cm leave 5 mm.
        let a = at(0.0, 0.0, 0.05, 0.05, 0.0);
        assert!(a.overlaps(&at(0.10, 0.0, 0.05, 0.05, 0.0), 0.0));
        assert!(!a.overlaps(&at(0.105, 0.0, 0.05, 0.05, 0.0), 0.0));
        assert!(a.overlaps(&at(0.105, 0.0, 0.05, 0.05, 0.0), 0.01));
        // Turned 45°, the second square reaches 7.07 cm from its centre along x.
        assert!(a.overlaps(&at(0.12, 0.0, 0.05, 0.05, 45.0), 0.0));
        assert!(!a.overlaps(&at(0.125, 0.0, 0.05, 0.05, 45.0), 0.0));
        // Diagonal neighbours: corner to corner, separated only along the diagonal axis.
        assert!(!a.overlaps(&at(0.2, 0.2, 0.05, 0.05, 0.0), 0.0));
        // A lying 19 cm can along x, and a ball 15 cm from its centre beside its end.
        let can = ObjectSpec::Cylinder {
            position: [0.6, -0.13],
            elevation: 0.0,
            mass: None,
            rgb: None,
            radius: 0.03,
            height: 0.19,
            lying: true,
            yaw_deg: 0.0,
        }
        .footprint(Path::new("."))
        .unwrap();
        let ball = ObjectSpec::Sphere {
            position: [0.46, -0.17],
            elevation: 0.0,
            mass: None,
            rgb: None,
            radius: 0.037,
        }
        .footprint(Path::new("."))
        .unwrap();
        assert_eq!(can.half, [0.095, 0.03]);
        assert!(can.overlaps(&ball, 0.01));
        // Symmetric.
        assert!(ball.overlaps(&can, 0.01));
        // The same can turned 90°: its end is 3 cm from its centre along x.
        let turned = Footprint {
            yaw_rad: std::f64::consts::FRAC_PI_2,
            ..can
        };
        assert!(!turned.overlaps(&ball, 0.01));
    }

    #[test]
    fn deterministic_by_seed() {
        let spec = SceneSpec::builtin("default").unwrap();
        let a = render(&spec, 3).unwrap();
        let b = render(&spec, 3).unwrap();
        let c = render(&spec, 4).unwrap();
        assert!(a
            .cloud
            .points
            .iter()
            .zip(&b.cloud.points)
            .all(|(p, q)| p == q || (p[0].is_nan() && q[0].is_nan())));
        assert_eq!(a.truth, b.truth);
        assert_ne!(
            a.cloud.points.iter().filter(|p| p[0].is_finite()).count(),
            0
        );
        assert!(a
            .cloud
            .points
            .iter()
            .zip(&c.cloud.points)
            .any(|(p, q)| p[0].is_finite() && q[0].is_finite() && p != q));
    }

    #[test]
    fn noise_free_table_points_lie_on_the_table() {
        let mut spec = SceneSpec::builtin("default").unwrap();
        spec.noise = NoiseSpec {
            kinect: false,
            dropout: 0.0,
            grazing_deg: 89.9,
        };
        let s = render(&spec, 0).unwrap();
        let labels = s.cloud.label.as_ref().unwrap();
        let mut n = 0;
        for (p, &l) in s.cloud.points.iter().zip(labels) {
            if l == 1 {
                let b = s.base_from_camera * primgrasp_cloud::frames::p64(p);
                assert!(b.z.abs() < 1e-5, "{b}");
                n += 1;
            }
        }
        assert!(n > 50_000, "{n} table points");
        for o in &s.truth.objects {
            assert!(o.visible_points > 300, "{o:?}");
        }
    }

    #[test]
    fn kinect_noise_matches_its_model() {
        // A wall 1 m in front of the camera, seen head-on: the depth spread is σ(1.0) ≈ 1.88 mm
        // plus quantization (step z²/(8·bf) ≈ 3.2 mm, i.e. ±0.9 mm rms).
        let mut spec = SceneSpec::default();
        spec.camera.position = [0.0, 0.0, 1.0];
        spec.camera.look_at = [0.0, 0.0, 0.0];
        spec.table.size = [5.0, 5.0];
        spec.table.center = [0.0, 0.0];
        spec.noise.dropout = 0.0;
        let s = render(&spec, 1).unwrap();
        let z: Vec<f64> = s
            .cloud
            .points
            .iter()
            .filter(|p| p[2].is_finite())
            .map(|p| p[2] as f64)
            .collect();
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / z.len() as f64).sqrt();
        let want = (0.00188f64.powi(2) + 0.0032f64.powi(2) / 12.0).sqrt();
        assert!((mean - 1.0).abs() < 0.002, "{mean}");
        assert!((sd - want).abs() < 0.0004, "sd {sd} vs {want}");
    }

    #[test]
    fn bad_fields_are_named() {
        let e = SceneSpec::from_toml(
            "[[objects]]\nkind = \"sphere\"\nposition = [0.4, 0]\nradius = -1\n",
            "s.toml",
            Path::new("."),
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.toml: objects[0].radius: -1 is not a size in metres (0, 5)"
        );
        let e = SceneSpec::from_toml(
            "[[objects]]\nkind = \"sphere\"\nposition = [0.4, 0]\nradius = 0.03\nelevation = -0.1\n",
            "s.toml",
            Path::new("."),
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.toml: objects[0].elevation: must be a height in metres in [0, 5)"
        );
        let e = SceneSpec::from_toml("[[objects]]\nkind = \"cone\"\n", "s.toml", Path::new("."))
            .unwrap_err();
        assert!(e.to_string().starts_with("s.toml: "), "{e}");
    }
}
