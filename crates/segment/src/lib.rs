//! Tabletop segmentation (Jain & Argall 2016, §III): from one cloud to the support plane and the
//! objects on it.
//!
//! Stages, each with PCL-like defaults ([`SegmentParams`]):
//! 1. a depth cut in the camera frame (0.4–1.6 m);
//! 2. the support plane by RANSAC ([`plane`]), refined by least squares. With a camera pose the
//!    plane must be within `max_tilt_deg` of level in the base frame, and a level plane with no
//!    objects above it (a shelf top, a box lid) is set aside for the next one down;
//! 3. the points above the plane, inside the convex hull of its inliers, in a height band
//!    (PCL's polygonal prism, [`hull`]);
//! 4. Euclidean clusters ([`cluster`]);
//! 5. per cluster: a voxel grid, radius outlier removal and MLS smoothing (order 2);
//! 6. beyond the paper: a cluster that is one object standing on another is split ([`stack`]),
//!    and one of touching objects at the concave creases between them ([`concave`]); then the
//!    parts that are one object seen in two pieces are joined ([`join`]).
//!
//! Without a camera pose, a gravity-aligned base frame is estimated from the plane
//! ([`estimate_base_from_camera`]). Everything in the result is in that base frame.
//!
//! ```
//! use primgrasp_segment::{segment, SegmentParams};
//! use primgrasp_cloud::Cloud;
//! // A 1 m × 1 m floor 1 m below a camera looking straight down, and a 6 cm cube on it.
//! let mut pts = Vec::new();
//! for i in 0..200 { for j in 0..200 {
//!     let (x, y) = (i as f32 * 0.005 - 0.5, j as f32 * 0.005 - 0.5);
//!     let inside = x.abs() < 0.03 && y.abs() < 0.03;
//!     pts.push([x, y, if inside { 0.94 } else { 1.0 }]);
//! } }
//! let cloud = Cloud { width: 200, height: 200, points: pts, ..Cloud::default() };
//! let scene = segment(&cloud, None, &SegmentParams::default()).unwrap();
//! assert_eq!(scene.objects.len(), 1);
//! assert!((scene.objects[0].centroid.z - 0.06).abs() < 0.005); // 6 cm above the table
//! ```
#![deny(missing_docs)]

pub mod cluster;
pub mod concave;
pub mod hull;
pub mod join;
pub mod plane;
pub mod stack;

use cluster::{euclidean_clusters, ClusterMethod, Organized};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use plane::{ransac_plane, RansacParams};
use primgrasp_cloud::filters::{ror_then_mls, voxel_grid, MlsParams};
use primgrasp_cloud::frames::Pose;
use primgrasp_cloud::geom::Plane;
use primgrasp_cloud::{is_finite, Cloud};
use rayon::prelude::*;
use std::time::Instant;

/// Segmentation errors: each says what was looked for and what was found.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SegmentError {
    /// The cloud has no finite point in the depth range.
    #[error("no points to segment: {finite} finite points, none with camera depth in [{min}, {max}] m (set the depth range, or check the cloud's units are metres)")]
    NoPoints {
        /// Finite points in the cloud.
        finite: usize,
        /// Depth range minimum, m.
        min: f64,
        /// Depth range maximum, m.
        max: f64,
    },
    /// No plane with enough inliers (and level enough, with a camera pose).
    #[error("no support plane: {detail}")]
    NoPlane {
        /// What was tried.
        detail: String,
    },
    /// A plane was found but nothing stands on it.
    #[error("no objects on the support plane: {detail}")]
    NoObjects {
        /// The counts at each stage.
        detail: String,
    },
    /// A parameter is out of range.
    #[error("invalid parameter {name} = {value}: {why}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        why: &'static str,
    },
}

/// Segmentation parameters. Defaults follow PCL's tutorials and the PCL reference pipeline
/// (`--plane-dist 0.01`, `--cluster-tol 0.02`, `--min-cluster 100`, `--ror-radius 0.01`,
/// `--ror-min 5`, MLS order 2) except where noted.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentParams {
    /// Keep points whose camera-frame z is at least this, m (default 0.4, the Kinect's near limit).
    pub depth_min: f64,
    /// Keep points whose camera-frame z is at most this, m (default 1.6).
    pub depth_max: f64,
    /// Support-plane RANSAC.
    pub ransac: RansacParams,
    /// Fewest inliers a support plane may have (default 1000).
    pub min_plane_inliers: usize,
    /// With a camera pose: greatest angle between the plane normal and base z, degrees (default 15).
    pub max_tilt_deg: f64,
    /// How many level planes to try, top first by size, before giving up (default 3).
    pub max_planes: usize,
    /// Prism band: lowest height above the plane, m (default 0.01, as the PCL reference).
    pub height_min: f64,
    /// Prism band: greatest height above the plane, m (default 0.5).
    pub height_max: f64,
    /// Euclidean cluster tolerance, m (default 0.0125; PCL's tutorial uses 0.02: see the README
    /// for the measurement on the mOSD labels behind the change).
    pub cluster_tolerance: f64,
    /// Smallest cluster, points (default 100).
    pub min_cluster_size: usize,
    /// Largest cluster, points (default unlimited).
    pub max_cluster_size: usize,
    /// Clustering algorithm (default `Fast`; `KdTree` is PCL's, same clusters).
    pub cluster_method: ClusterMethod,
    /// Voxel leaf for the per-cluster filters, m (default 0.005; 0 runs ROR and MLS on every
    /// point as PCL does). See the README for the measurement behind it.
    pub voxel_leaf: f64,
    /// Radius outlier removal radius, m (default 0.01).
    pub ror_radius: f64,
    /// Radius outlier removal: fewest other points within the radius (default 5).
    pub ror_min_neighbors: usize,
    /// MLS smoothing; `None` skips it.
    pub mls: Option<MlsParams>,
    /// Splits a cluster that is one object standing on another ([`stack`], beyond the paper;
    /// needs the MLS normals, so it is skipped without MLS); `None` keeps the paper's clusters.
    pub split_stacked: Option<stack::StackSplit>,
    /// Splits a cluster (each part of a stack) of touching objects at the concave creases
    /// between them ([`concave`], LCCP's idea on the voxels, beyond the paper); `None` keeps the
    /// clusters whole.
    pub split_concave: Option<concave::ConcaveSplit>,
    /// Joins the parts that are one object seen in two pieces: past a nearer object, or a
    /// container's near outer and far inner wall ([`join`], beyond the paper); `None` keeps
    /// every part apart.
    pub join_parts: Option<join::JoinParts>,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self {
            depth_min: 0.4,
            depth_max: 1.6,
            ransac: RansacParams::default(),
            min_plane_inliers: 1000,
            max_tilt_deg: 15.0,
            max_planes: 3,
            height_min: 0.01,
            height_max: 0.5,
            cluster_tolerance: 0.0125,
            min_cluster_size: 100,
            max_cluster_size: usize::MAX,
            cluster_method: ClusterMethod::Fast,
            voxel_leaf: 0.005,
            ror_radius: 0.01,
            ror_min_neighbors: 5,
            mls: Some(MlsParams::new(0.015)),
            split_stacked: Some(stack::StackSplit::default()),
            split_concave: Some(concave::ConcaveSplit::default()),
            join_parts: Some(join::JoinParts::default()),
        }
    }
}

impl SegmentParams {
    fn validate(&self) -> Result<(), SegmentError> {
        let pos = |name, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SegmentError::InvalidParameter {
                    name,
                    value: v,
                    why: "must be a positive number of metres",
                })
            }
        };
        pos("plane distance", self.ransac.distance)?;
        pos("cluster tolerance", self.cluster_tolerance)?;
        pos("ROR radius", self.ror_radius)?;
        if let Some(m) = &self.mls {
            pos("MLS radius", m.radius)?;
        }
        if self.depth_min.is_nan() || self.depth_max.is_nan() || self.depth_min > self.depth_max {
            return Err(SegmentError::InvalidParameter {
                name: "depth min",
                value: self.depth_min,
                why: "must not exceed depth max",
            });
        }
        if self.height_min.is_nan()
            || self.height_max.is_nan()
            || self.height_min >= self.height_max
        {
            return Err(SegmentError::InvalidParameter {
                name: "height min",
                value: self.height_min,
                why: "must be below height max",
            });
        }
        if self.voxel_leaf.is_nan() || self.voxel_leaf < 0.0 {
            return Err(SegmentError::InvalidParameter {
                name: "voxel leaf",
                value: self.voxel_leaf,
                why: "must be ≥ 0 (0 = off)",
            });
        }
        if let Some(c) = &self.split_concave {
            pos("concave radius", c.radius)?;
            let bad = |name, value, why| Err(SegmentError::InvalidParameter { name, value, why });
            if !(c.crease_deg > 0.0 && c.crease_deg < 180.0) {
                return bad(
                    "concave crease",
                    c.crease_deg,
                    "must be an angle in (0, 180) degrees",
                );
            }
            for (name, v) in [
                ("concave min fraction", c.min_fraction),
                ("concave max concave fraction", c.max_concave_fraction),
                ("concave min crease share", c.min_crease_share),
            ] {
                if !(0.0..=1.0).contains(&v) {
                    return bad(name, v, "must be a fraction in [0, 1]");
                }
            }
            if !(c.min_height.is_finite() && c.min_height >= 0.0) {
                return bad("concave min height", c.min_height, "must be ≥ 0 m");
            }
            if !(c.min_width.is_finite() && c.min_width >= 0.0) {
                return bad("concave min width", c.min_width, "must be ≥ 0 m");
            }
        }
        Ok(())
    }
}

/// An oriented box, upright: rotated about base z only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UprightBox {
    /// Pose of the box centre; its z axis is base z.
    pub base_from_box: Pose,
    /// Half extents along the box axes, m.
    pub half_extents: Vector3<f64>,
}

/// One object on the table.
#[derive(Debug, Clone)]
pub struct ObjectCloud {
    /// 0-based id, most points first.
    pub id: usize,
    /// Row-major indices into the input cloud of the cluster's points that survived outlier
    /// removal, ascending.
    pub indices: Vec<u32>,
    /// The raw cluster points at `indices`, base frame.
    pub raw_points: Vec<Point3<f64>>,
    /// The filtered and smoothed points (voxel grid, ROR, MLS), base frame.
    pub points: Vec<Point3<f64>>,
    /// The voxel centroids that survived outlier removal, before MLS, base frame: the same
    /// sampling as `points` without the smoothing, whose edges stay sharp.
    pub voxels: Vec<Point3<f64>>,
    /// With MLS: the unit normal at each of `voxels`, from its MLS neighbourhood (the kept voxels
    /// within the MLS radius), unoriented, zero where that has fewer than 3 points; shape
    /// analysis takes them instead of a second neighbour search when its normal radius is the
    /// MLS radius. Empty without MLS.
    pub normals: Vec<Vector3<f64>>,
    /// The radius `normals` were taken at, m (0 without MLS).
    pub normal_radius: f64,
    /// Centroid of `raw_points`, base frame.
    pub centroid: Point3<f64>,
    /// Upright bounding box of `raw_points`, from the table up.
    pub bounds: UprightBox,
}

/// Wall time of each stage, ms.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// Depth cut.
    pub prepare: f64,
    /// Support plane RANSAC and refit.
    pub plane: f64,
    /// Prism extraction.
    pub prism: f64,
    /// Euclidean clustering.
    pub clustering: f64,
    /// Voxel grid, radius outlier removal and MLS, all clusters.
    pub filtering: f64,
    /// Everything.
    pub total: f64,
}

/// The result of segmentation. Everything is in the base frame.
#[derive(Debug, Clone)]
pub struct TableScene {
    /// The camera's pose in the base frame: given, or estimated from the plane.
    pub base_from_camera: Pose,
    /// Whether `base_from_camera` was estimated.
    pub frame_estimated: bool,
    /// The support plane, base frame, normal up.
    pub plane: Plane,
    /// The support plane in the camera frame, normal toward the camera.
    pub plane_camera: Plane,
    /// Input indices of the plane inliers.
    pub plane_inliers: Vec<u32>,
    /// The objects, largest first.
    pub objects: Vec<ObjectCloud>,
    /// Input indices of object-cluster points removed as outliers.
    pub removed_outliers: Vec<u32>,
    /// Stage timings.
    pub timings: Timings,
}

/// The gravity-aligned frame the issue defines, from a support plane in the camera frame
/// (normal toward the camera): z is the plane normal, x the camera's viewing direction projected
/// onto the plane, and the origin the camera's foot point on the plane.
pub fn estimate_base_from_camera(plane_camera: &Plane) -> Pose {
    let z = plane_camera.normal;
    let view = Vector3::z();
    let mut x = view - z * view.dot(&z);
    if x.norm() < 1e-6 {
        // Looking straight down the normal: take the camera's "down" image axis.
        x = Vector3::y() - z * z.y;
    }
    let x = x.normalize();
    let y = z.cross(&x);
    // Foot point of the camera centre (the origin) on the plane.
    let origin = -z * plane_camera.d;
    let camera_from_base = Isometry3::from_parts(
        Translation3::from(origin),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[x, y, z]),
        )),
    );
    camera_from_base.inverse()
}

/// The per-frame buffers of [`segment_with`], kept between frames of a stream so that each
/// frame reuses their memory instead of having the allocator return ~10 MB to the kernel and
/// fault it back in (about 3 ms per 640×480 frame on the project's VM). Holding one costs its
/// size (about 10 MB for a 640×480 frame) while it lives; the results do not depend on it.
#[derive(Debug, Default)]
pub struct SegmentWorkspace {
    cand: Vec<u32>,
    pool: Vec<u32>,
}

/// Segments a cloud (in the camera frame) into a support plane and objects.
///
/// `base_from_camera` is the camera's pose in the robot base frame (REP-103, z up); `None`
/// estimates a frame from the plane. For a stream of frames, [`segment_with`] and one
/// [`SegmentWorkspace`] give the same results faster.
pub fn segment(
    cloud: &Cloud,
    base_from_camera: Option<&Pose>,
    params: &SegmentParams,
) -> Result<TableScene, SegmentError> {
    segment_with(
        &mut SegmentWorkspace::default(),
        cloud,
        base_from_camera,
        params,
    )
}

/// [`segment`], reusing `ws`'s buffers (see [`SegmentWorkspace`]).
pub fn segment_with(
    ws: &mut SegmentWorkspace,
    cloud: &Cloud,
    base_from_camera: Option<&Pose>,
    params: &SegmentParams,
) -> Result<TableScene, SegmentError> {
    params.validate()?;
    let t0 = Instant::now();
    let mut timings = Timings::default();
    // 1. Depth cut, in the camera frame.
    let mut cand = std::mem::take(&mut ws.cand);
    cand.clear();
    cand.extend((0..cloud.points.len() as u32).filter(|&i| {
        let p = &cloud.points[i as usize];
        is_finite(p) && (p[2] as f64) >= params.depth_min && (p[2] as f64) <= params.depth_max
    }));
    if cand.len() < 3 {
        return Err(SegmentError::NoPoints {
            finite: cloud.finite_count(),
            min: params.depth_min,
            max: params.depth_max,
        });
    }
    // The input's f32 points are read in place, widened to f64 where used (exactly).
    let at = |i: u32| primgrasp_cloud::frames::p64(&cloud.points[i as usize]);
    timings.prepare = ms(t0);
    // 2. Support plane, in the camera frame; level and below the objects when the pose is known.
    let t = Instant::now();
    let up_camera: Option<Vector3<f64>> =
        base_from_camera.map(|p| p.rotation.inverse() * Vector3::z());
    let cos_tilt = params.max_tilt_deg.to_radians().cos();
    let level = |n: &Vector3<f64>| up_camera.is_none_or(|u| n.dot(&u) >= cos_tilt);
    let mut pool = std::mem::take(&mut ws.pool);
    pool.clear();
    pool.extend_from_slice(&cand);
    // The candidates in the height band above a plane, kept for the prism.
    let mut band = Vec::new();
    let band_of = |pl: &Plane, band: &mut Vec<u32>| {
        band.clear();
        band.extend(cand.iter().copied().filter(|&i| {
            let h = pl.signed_distance(&at(i));
            h >= params.height_min && h <= params.height_max
        }));
    };
    let mut tried = Vec::new();
    let mut chosen = None;
    // The first (largest) acceptable plane, kept in case no plane has objects on it: then the
    // answer is "no objects on the table", not "no table".
    let mut first = None;
    for attempt in 0..params.max_planes.max(1) {
        let mut rp = params.ransac;
        rp.seed = rp.seed.wrapping_add(attempt as u64);
        let Some(fit) = ransac_plane(&cloud.points, &pool, &rp, level) else {
            break;
        };
        if fit.inliers.len() < params.min_plane_inliers {
            tried.push(format!(
                "best plane has {} inliers, fewer than {}",
                fit.inliers.len(),
                params.min_plane_inliers
            ));
            break;
        }
        // Orient: toward the camera (the origin of the camera frame), or up with a pose.
        let mut pl = fit.plane;
        let toward = match up_camera {
            Some(u) => pl.normal.dot(&u) >= 0.0,
            None => pl.d >= 0.0,
        };
        if !toward {
            pl = pl.flipped();
        }
        band_of(&pl, &mut band);
        let above = band.len();
        if above >= params.min_cluster_size {
            chosen = Some((pl, fit));
            break;
        }
        tried.push(format!(
            "a plane with {} inliers had only {above} points above it",
            fit.inliers.len()
        ));
        let inl: std::collections::HashSet<u32> = fit.inliers.iter().copied().collect();
        pool.retain(|i| !inl.contains(i));
        if first.is_none() {
            first = Some((pl, fit));
        }
    }
    let chosen = match chosen {
        Some(c) => Some(c),
        None => first.inspect(|(pl, _)| band_of(pl, &mut band)),
    };
    let Some((plane_camera, fit)) = chosen else {
        let mut detail = format!("{} candidate points", cand.len());
        if up_camera.is_some() {
            detail += &format!(
                ", planes tilted more than {}° from base z ignored",
                params.max_tilt_deg
            );
        }
        for s in tried {
            detail += "; ";
            detail += &s;
        }
        return Err(SegmentError::NoPlane { detail });
    };
    let (base_from_camera, frame_estimated) = match base_from_camera {
        Some(p) => (*p, false),
        None => (estimate_base_from_camera(&plane_camera), true),
    };
    let plane = transform_plane(&base_from_camera, &plane_camera);
    timings.plane = ms(t);
    // 3. Prism: above the plane, inside the hull of its inliers, in the band.
    let t = Instant::now();
    let u = primgrasp_cloud::geom::any_perpendicular(&plane_camera.normal);
    let v = plane_camera.normal.cross(&u);
    let proj = |p: &Point3<f64>| [p.coords.dot(&u), p.coords.dot(&v)];
    // An image row of an organized cloud sees a straight line on the plane, so the hull of every
    // row's first and last inlier is the hull of all inliers, up to the sensor noise within the
    // inlier band: ~2 points per row instead of ~10⁵.
    let hull_pts: Vec<[f64; 2]> = if cloud.is_organized() {
        let mut ends: Vec<(u32, u32)> = vec![(u32::MAX, 0); cloud.height];
        for &i in &fit.inliers {
            let r = i as usize / cloud.width;
            ends[r].0 = ends[r].0.min(i);
            ends[r].1 = ends[r].1.max(i);
        }
        ends.iter()
            .filter(|e| e.0 != u32::MAX)
            .flat_map(|e| [e.0, e.1])
            .map(|i| proj(&at(i)))
            .collect()
    } else {
        fit.inliers.iter().map(|&i| proj(&at(i))).collect()
    };
    let hull = hull::convex_hull(&hull_pts);
    let prism: Vec<u32> = band
        .into_iter()
        .filter(|&i| hull::contains(&hull, &proj(&at(i))))
        .collect();
    timings.prism = ms(t);
    // 4. Clusters (in the camera frame: distances are frame-independent).
    let t = Instant::now();
    let prism_pts: Vec<Point3<f64>> = prism.iter().map(|&i| at(i)).collect();
    let organized = cloud.is_organized().then_some(Organized {
        width: cloud.width,
        height: cloud.height,
        pixel: &prism,
    });
    let clusters = euclidean_clusters(
        &prism_pts,
        params.cluster_tolerance,
        params.min_cluster_size,
        params.max_cluster_size,
        params.cluster_method,
        organized,
    );
    timings.clustering = ms(t);
    // 5. Per-cluster filters, in the base frame.
    let t = Instant::now();
    // Each cluster on its own (in parallel; the objects keep the clusters' order, so the
    // result does not depend on the number of threads).
    let per_cluster = |members: &Vec<u32>| -> (Vec<ObjectCloud>, Vec<u32>) {
        let mut objects = Vec::new();
        let mut removed_outliers = Vec::new();
        let raw: Vec<Point3<f64>> = members
            .iter()
            .map(|&k| base_from_camera * prism_pts[k as usize])
            .collect();
        let grid = voxel_grid(&raw, params.voxel_leaf);
        let primgrasp_cloud::filters::RorMls {
            keep,
            smoothed: mut points,
            smoothed_from,
            mut normals,
        } = ror_then_mls(
            &grid.centroids,
            params.ror_radius,
            params.ror_min_neighbors,
            params.mls.as_ref(),
        );
        let mut voxels: Vec<Point3<f64>> = grid
            .centroids
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p)
            .collect();
        // Each kept voxel's object: one per cluster, or its part when the cluster is a stack.
        let parts = match &params.split_stacked {
            Some(sp) => {
                stack::split_stacked(&voxels, &normals, &plane, params.cluster_tolerance, sp)
            }
            None => vec![(0..voxels.len() as u32).collect()],
        };
        // Then each part at its concave creases, seen from the sensor.
        let parts = match &params.split_concave {
            Some(cp) => {
                let eye = Point3::from(base_from_camera.translation.vector);
                // Each kept voxel's mean colour, when the cloud has colour and colour creases
                // are on.
                let colours: Option<Vec<[f32; 3]>> = match (&cloud.rgba, &cp.colour) {
                    (Some(rgba), Some(_)) => {
                        let mut sum = vec![[0u32; 4]; keep.len()];
                        for (m, &k) in members.iter().enumerate() {
                            let c = rgba[prism[k as usize] as usize];
                            let s = &mut sum[grid.voxel_of[m] as usize];
                            s[0] += (c >> 16) & 0xFF;
                            s[1] += (c >> 8) & 0xFF;
                            s[2] += c & 0xFF;
                            s[3] += 1;
                        }
                        Some(
                            sum.iter()
                                .zip(&keep)
                                .filter(|(_, k)| **k)
                                .map(|(s, _)| {
                                    let n = s[3].max(1);
                                    let avg = |v: u32| (v + n / 2) / n;
                                    concave::lab(avg(s[0]) << 16 | avg(s[1]) << 8 | avg(s[2]))
                                })
                                .collect(),
                        )
                    }
                    _ => None,
                };
                parts
                    .into_iter()
                    .flat_map(|part| {
                        let pv: Vec<Point3<f64>> =
                            part.iter().map(|&i| voxels[i as usize]).collect();
                        let pc: Option<Vec<[f32; 3]>> = colours
                            .as_ref()
                            .map(|c| part.iter().map(|&i| c[i as usize]).collect());
                        concave::split_concave(&pv, pc.as_deref(), &eye, &plane.normal, cp)
                            .into_iter()
                            .map(|sub| {
                                let mut v: Vec<u32> =
                                    sub.iter().map(|&k| part[k as usize]).collect();
                                v.sort_unstable();
                                v
                            })
                            .collect::<Vec<_>>()
                    })
                    .collect()
            }
            _ => parts,
        };
        let mut part_of_kept = vec![0u32; voxels.len()];
        for (k, part) in parts.iter().enumerate() {
            for &i in part {
                part_of_kept[i as usize] = k as u32;
            }
        }
        // Grid voxel → its part, u32::MAX where outlier removal dropped it.
        let mut part_of_voxel = vec![u32::MAX; keep.len()];
        let mut kept = 0;
        for (v, &k) in keep.iter().enumerate() {
            if k {
                part_of_voxel[v] = part_of_kept[kept];
                kept += 1;
            }
        }
        let whole = parts.len() == 1;
        let mut indices = vec![Vec::new(); parts.len()];
        let mut raw_points = vec![Vec::new(); parts.len()];
        for (m, &k) in members.iter().enumerate() {
            let input = prism[k as usize];
            match part_of_voxel[grid.voxel_of[m] as usize] {
                u32::MAX => removed_outliers.push(input),
                part => {
                    indices[part as usize].push(input);
                    raw_points[part as usize].push(raw[m]);
                }
            }
        }
        for (k, ((part, indices), raw_points)) in
            parts.iter().zip(indices).zip(raw_points).enumerate()
        {
            if indices.len() < params.min_cluster_size || part.len() < 3 {
                removed_outliers.extend_from_slice(&indices);
                continue;
            }
            // One part (no stack): the cluster's own lists, moved; else the part's, copied.
            let (part_points, part_voxels, part_normals) = if whole {
                (
                    std::mem::take(&mut points),
                    std::mem::take(&mut voxels),
                    std::mem::take(&mut normals),
                )
            } else {
                (
                    points
                        .iter()
                        .zip(&smoothed_from)
                        .filter(|(_, &v)| part_of_kept[v as usize] == k as u32)
                        .map(|(p, _)| *p)
                        .collect(),
                    part.iter().map(|&i| voxels[i as usize]).collect(),
                    if normals.len() == voxels.len() {
                        part.iter().map(|&i| normals[i as usize]).collect()
                    } else {
                        Vec::new()
                    },
                )
            };
            // Keep indices and raw points sorted by input index.
            let mut order: Vec<usize> = (0..indices.len()).collect();
            order.sort_by_key(|&k| indices[k]);
            let indices: Vec<u32> = order.iter().map(|&k| indices[k]).collect();
            let raw_points: Vec<Point3<f64>> = order.iter().map(|&k| raw_points[k]).collect();
            let centroid = Point3::from(
                raw_points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / raw_points.len() as f64,
            );
            let bounds = upright_box(&raw_points, &plane);
            objects.push(ObjectCloud {
                id: objects.len(),
                indices,
                raw_points,
                points: part_points,
                voxels: part_voxels,
                normals: part_normals,
                normal_radius: params.mls.map_or(0.0, |m| m.radius),
                centroid,
                bounds,
            });
        }
        (objects, removed_outliers)
    };
    // On one thread, or with fewer than three clusters, on the calling thread: handing a frame's
    // clusters to pool workers and back (their caches on other cores) costs more than it saves
    // there (`bench detect --threads 2`: 2-object frames 5-10 % slower in parallel).
    let per: Vec<(Vec<ObjectCloud>, Vec<u32>)> = if in_parallel(clusters.len()) {
        clusters.par_iter().map(per_cluster).collect()
    } else {
        clusters.iter().map(per_cluster).collect()
    };
    let mut objects: Vec<ObjectCloud> = Vec::new();
    let mut removed_outliers = Vec::new();
    for (objs, removed) in per {
        for mut o in objs {
            o.id = objects.len();
            objects.push(o);
        }
        removed_outliers.extend(removed);
    }
    // One object seen in two pieces, joined.
    if let (Some(jp), true) = (&params.join_parts, objects.len() >= 2) {
        let views: Vec<join::Part<'_>> = objects
            .iter()
            .map(|o| join::Part {
                indices: &o.indices,
                voxels: &o.voxels,
            })
            .collect();
        let (groups, _) = join::join_parts(&views, cloud, &plane, &plane_camera, jp);
        if groups.len() < objects.len() {
            let mut slots: Vec<Option<ObjectCloud>> = objects.into_iter().map(Some).collect();
            objects = groups
                .iter()
                .map(|g| merge(g.iter().filter_map(|&k| slots[k].take()).collect(), &plane))
                .collect();
        }
    }
    // Largest first (a stack's parts are smaller than their cluster).
    objects.sort_by_key(|o| std::cmp::Reverse(o.indices.len()));
    for (id, o) in objects.iter_mut().enumerate() {
        o.id = id;
    }
    removed_outliers.sort_unstable();
    timings.filtering = ms(t);
    timings.total = ms(t0);
    if objects.is_empty() {
        return Err(SegmentError::NoObjects {
            detail: format!(
                "plane with {} inliers; {} points {}–{} m above it inside its hull; {} clusters of ≥ {} points within {} m",
                fit.inliers.len(),
                prism.len(),
                params.height_min,
                params.height_max,
                clusters.len(),
                params.min_cluster_size,
                params.cluster_tolerance
            ),
        });
    }
    let plane_inliers = fit.inliers;
    *ws = SegmentWorkspace { cand, pool };
    Ok(TableScene {
        base_from_camera,
        frame_estimated,
        plane,
        plane_camera,
        plane_inliers,
        objects,
        removed_outliers,
        timings,
    })
}

/// The fewest clusters (or objects, in detection) that are filtered and analysed in parallel.
pub const PARALLEL_MIN: usize = 3;

/// Whether `items` clusters or objects are worth one task each: more than one thread in the
/// pool and at least [`PARALLEL_MIN`] of them.
pub fn in_parallel(items: usize) -> bool {
    rayon::current_num_threads() > 1 && items >= PARALLEL_MIN
}

/// One object of several parts: their points together, sorted by input index.
fn merge(mut parts: Vec<ObjectCloud>, plane: &Plane) -> ObjectCloud {
    if parts.len() == 1 {
        if let Some(o) = parts.pop() {
            return o;
        }
    }
    let with_normals = parts.iter().all(|o| o.normals.len() == o.voxels.len());
    let mut pairs: Vec<(u32, Point3<f64>)> = parts
        .iter()
        .flat_map(|o| o.indices.iter().copied().zip(o.raw_points.iter().copied()))
        .collect();
    pairs.sort_unstable_by_key(|x| x.0);
    let (indices, raw_points): (Vec<u32>, Vec<Point3<f64>>) = pairs.into_iter().unzip();
    let centroid = Point3::from(
        raw_points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / raw_points.len() as f64,
    );
    let bounds = upright_box(&raw_points, plane);
    ObjectCloud {
        id: parts.first().map_or(0, |o| o.id),
        indices,
        raw_points,
        points: parts
            .iter()
            .flat_map(|o| o.points.iter().copied())
            .collect(),
        voxels: parts
            .iter()
            .flat_map(|o| o.voxels.iter().copied())
            .collect(),
        normals: if with_normals {
            parts
                .iter()
                .flat_map(|o| o.normals.iter().copied())
                .collect()
        } else {
            Vec::new()
        },
        normal_radius: parts.first().map_or(0.0, |o| o.normal_radius),
        centroid,
        bounds,
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Expresses a plane given in frame B in frame A.
pub fn transform_plane(a_from_b: &Pose, plane_b: &Plane) -> Plane {
    let n = a_from_b.rotation * plane_b.normal;
    let p0 = a_from_b * Point3::from(-plane_b.normal * plane_b.d);
    Plane {
        normal: n,
        d: -n.dot(&p0.coords),
    }
}

/// The upright box of `points`: yaw from the 2-D principal axes of their projection on the
/// plane, from the plane up to the highest point.
pub fn upright_box(points: &[Point3<f64>], plane: &Plane) -> UprightBox {
    let n = points.len().max(1) as f64;
    let c = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p.coords - c;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    let yaw = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (ax, ay) = (
        Vector3::new(yaw.cos(), yaw.sin(), 0.0),
        Vector3::new(-yaw.sin(), yaw.cos(), 0.0),
    );
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for p in points {
        let d = p.coords - c;
        let q = Vector3::new(d.dot(&ax), d.dot(&ay), plane.signed_distance(p));
        lo = lo.inf(&q);
        hi = hi.sup(&q);
    }
    lo.z = 0.0_f64.min(hi.z);
    let mid = (lo + hi) / 2.0;
    // Centre: back in base coordinates; its height is measured from the plane.
    let foot = Point3::from(c) - plane.normal * plane.signed_distance(&Point3::from(c));
    let centre = foot + ax * mid.x + ay * mid.y + plane.normal * mid.z;
    UprightBox {
        base_from_box: Isometry3::from_parts(
            Translation3::from(centre.coords),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        ),
        half_extents: (hi - lo) / 2.0,
    }
}
