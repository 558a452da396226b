//! Point clouds for primgrasp.
//!
//! A [`Cloud`] is an organized (`height > 1`) or unorganized set of `f32` points in some sensor
//! frame, with NaN marking missing points so that pixel `(row, col)` of an organized cloud stays at
//! index `row * width + col`. Optional per-point `rgba` and `label` fields travel with it.
//!
//! Readers: [`pcd`] (PCD v0.7, ascii / binary / binary_compressed), [`ply`] (ascii and binary
//! PLY, vertex x y z) and [`depth`] (16-bit depth PNG + pinhole intrinsics). Every reader returns
//! a [`CloudError`] naming the file, the line or byte offset and what is wrong; none panics.
//!
//! Processing: [`kdtree`] (a thin wrapper over kiddo), [`filters`] (voxel grid, radius outlier
//! removal, moving least squares) and [`frames`] (poses written `x,y,z,qx,qy,qz,qw`).
//!
//! ```
//! use primgrasp_cloud::{pcd, Cloud};
//! let cloud = Cloud::from_points(vec![[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [f32::NAN; 3]]);
//! let bytes = pcd::write_pcd_bytes(&cloud, pcd::DataFormat::BinaryCompressed);
//! let back = pcd::read_pcd_bytes(&bytes).unwrap();
//! assert_eq!(back.len(), 3);
//! assert_eq!(back.finite_count(), 2);
//! ```
#![deny(missing_docs)]

pub mod bag;
pub mod depth;
mod error;
pub mod filters;
pub mod frames;
pub mod geom;
pub mod grid;
pub mod io;
pub mod kdtree;
pub mod lanes;
mod lzf;
pub mod pcd;
pub mod ply;
pub mod recording;
pub mod ros;
pub mod rosbag2;
pub mod textpos;
pub mod tf;

pub use error::{CloudError, Location, ParseError};

/// The pose of the sensor that took a cloud, as PCD's `VIEWPOINT` gives it: a translation and a
/// quaternion written `w x y z` (PCD's order, not ROS's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewpoint {
    /// Translation tx ty tz, metres.
    pub translation: [f64; 3],
    /// Rotation as `w x y z` (PCD order).
    pub rotation_wxyz: [f64; 4],
}

impl Default for Viewpoint {
    fn default() -> Self {
        Self {
            translation: [0.0; 3],
            rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
        }
    }
}

/// A point cloud: `width × height` points (`height == 1` for an unorganized cloud).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cloud {
    /// Points per row.
    pub width: usize,
    /// Rows; 1 for an unorganized cloud.
    pub height: usize,
    /// Row-major points, metres; NaN coordinates mark a missing point.
    pub points: Vec<[f32; 3]>,
    /// Packed colour `0xAARRGGBB` per point (PCL's `rgb`/`rgba`), when the file had it.
    pub rgba: Option<Vec<u32>>,
    /// Per-point label (PCL's `label` field), when the file had it.
    pub label: Option<Vec<u32>>,
    /// The sensor pose the file recorded.
    pub viewpoint: Viewpoint,
}

impl Cloud {
    /// An unorganized cloud of these points.
    pub fn from_points(points: Vec<[f32; 3]>) -> Self {
        Self {
            width: points.len(),
            height: 1,
            points,
            ..Self::default()
        }
    }

    /// Number of points, NaN ones included.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud has no points at all.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Whether the cloud is organized (an image of points).
    pub fn is_organized(&self) -> bool {
        self.height > 1
    }

    /// Number of points whose three coordinates are finite.
    pub fn finite_count(&self) -> usize {
        self.points.iter().filter(|p| is_finite(p)).count()
    }

    /// Indices of the finite points, in order.
    pub fn finite_indices(&self) -> Vec<u32> {
        (0..self.points.len() as u32)
            .filter(|&i| is_finite(&self.points[i as usize]))
            .collect()
    }

    /// Keeps the `keep` labelled objects with the most finite points and makes the other
    /// objects' points missing (NaN, as a sensor's invalid pixels), for timing one real scene
    /// with fewer objects. `object_of` maps a label to its object (mOSD's: label ÷ 10 for labels
    /// ≥ 20), `None` for the table and background. Ties go to the lower object. Returns the
    /// objects kept, most points first, and the points removed; an error sentence when the
    /// cloud has no labels or fewer than `keep` objects.
    pub fn keep_largest_objects(
        &mut self,
        keep: usize,
        object_of: impl Fn(u32) -> Option<u32>,
    ) -> Result<(Vec<u32>, usize), String> {
        let Some(labels) = &self.label else {
            return Err("no label field to find its objects by".into());
        };
        let mut count: std::collections::BTreeMap<u32, usize> = Default::default();
        for (p, &l) in self.points.iter().zip(labels) {
            if let (Some(k), true) = (object_of(l), is_finite(p)) {
                *count.entry(k).or_default() += 1;
            }
        }
        if count.len() < keep {
            return Err(format!(
                "{} labelled objects, fewer than the {keep} to keep",
                count.len()
            ));
        }
        let mut by_size: Vec<(u32, usize)> = count.into_iter().collect();
        by_size.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        let kept: Vec<u32> = by_size[..keep].iter().map(|&(k, _)| k).collect();
        let mut removed = 0;
        for (p, &l) in self.points.iter_mut().zip(labels) {
            if object_of(l).is_some_and(|k| !kept.contains(&k)) && is_finite(p) {
                *p = [f32::NAN; 3];
                removed += 1;
            }
        }
        Ok((kept, removed))
    }
}

/// Whether all three coordinates of `p` are finite.
#[inline]
pub fn is_finite(p: &[f32; 3]) -> bool {
    p[0].is_finite() && p[1].is_finite() && p[2].is_finite()
}

#[cfg(test)]
mod keep_tests {
    use super::*;

    #[test]
    fn the_largest_objects_are_kept_and_the_others_made_missing() {
        // mOSD labels: 1 the table (points 0 and 6), 20-29 object 2 (3 points), 30 object 3
        // (1 point), 40-41 object 4 (2 points, one already missing).
        let label = vec![1, 20, 21, 25, 30, 40, 1, 41];
        let mut points = vec![[0.1f32, 0.2, 1.0]; 8];
        points[7] = [f32::NAN; 3];
        let mosd = |l: u32| (l >= 20).then_some(l / 10);
        let cloud = Cloud {
            width: 4,
            height: 2,
            points,
            label: Some(label),
            ..Cloud::default()
        };
        let mut c = cloud.clone();
        assert_eq!(c.keep_largest_objects(1, mosd), Ok((vec![2], 2)));
        let missing: Vec<bool> = c.points.iter().map(|p| !is_finite(p)).collect();
        assert_eq!(
            missing,
            [false, false, false, false, true, true, false, true]
        );
        // Object 3 and object 4 have one finite point each: the tie goes to 3.
        let mut c = cloud.clone();
        assert_eq!(c.keep_largest_objects(2, mosd), Ok((vec![2, 3], 1)));
        assert!(!is_finite(&c.points[5]) && is_finite(&c.points[4]));
        let mut c = cloud.clone();
        assert_eq!(
            c.keep_largest_objects(4, mosd),
            Err("3 labelled objects, fewer than the 4 to keep".into())
        );
        let mut unlabelled = Cloud::from_points(vec![[0.0, 0.0, 1.0]]);
        assert!(unlabelled.keep_largest_objects(1, mosd).is_err());
    }
}
