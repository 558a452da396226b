//! Poses and frames. Poses are named `a_from_b` (`p_a = a_from_b * p_b`); on the command line and
//! in files a pose is written `x,y,z,qx,qy,qz,qw`: metres, then a quaternion in ROS order (x y z w).

use crate::CloudError;
use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// A rigid transform in f64.
pub type Pose = Isometry3<f64>;

/// How far from unit length a quaternion may be and still be normalised (with a warning).
pub const QUATERNION_TOLERANCE: f64 = 1e-3;

/// Builds a pose from a translation and a quaternion written `x y z w`. A quaternion within
/// [`QUATERNION_TOLERANCE`] of unit length is normalised and a warning returned; one further
/// off, or non-finite, is an error naming `what`.
pub fn pose_from_xyz_xyzw(
    what: &str,
    t: [f64; 3],
    q_xyzw: [f64; 4],
) -> Result<(Pose, Option<String>), CloudError> {
    const NAMES: [&str; 7] = ["x", "y", "z", "qx", "qy", "qz", "qw"];
    if let Some((i, v)) = t
        .iter()
        .chain(q_xyzw.iter())
        .enumerate()
        .find(|(_, v)| !v.is_finite())
    {
        return Err(CloudError::InvalidValue {
            what: what.into(),
            message: format!("{} = {v} is not a finite number", NAMES[i]),
        });
    }
    let q = Quaternion::new(q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]);
    let n = q.norm();
    if (n - 1.0).abs() > QUATERNION_TOLERANCE {
        return Err(CloudError::InvalidValue {
            what: what.into(),
            message: format!(
                "quaternion (x y z w) = ({}, {}, {}, {}) has norm {n:.6}, not 1 (tolerance {QUATERNION_TOLERANCE})",
                q_xyzw[0], q_xyzw[1], q_xyzw[2], q_xyzw[3]
            ),
        });
    }
    let warn =
        ((n - 1.0).abs() > 1e-9).then(|| format!("{what}: quaternion norm {n:.6} normalised to 1"));
    Ok((
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_quaternion(q),
        ),
        warn,
    ))
}

/// Parses `x,y,z,qx,qy,qz,qw` (commas or spaces) into a pose.
pub fn parse_pose(what: &str, s: &str) -> Result<(Pose, Option<String>), CloudError> {
    let v: Vec<f64> = s
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>().map_err(|_| CloudError::InvalidValue {
                what: what.into(),
                message: format!("{t:?} is not a number"),
            })
        })
        .collect::<Result<_, _>>()?;
    if v.len() != 7 {
        return Err(CloudError::InvalidValue {
            what: what.into(),
            message: format!(
                "expected 7 numbers x,y,z,qx,qy,qz,qw (metres, quaternion x y z w), got {}",
                v.len()
            ),
        });
    }
    pose_from_xyz_xyzw(what, [v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
}

/// The quaternion of a pose written `x y z w` (ROS order).
pub fn quat_xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

/// A pose as `[x, y, z, qx, qy, qz, qw]`.
pub fn pose_to_xyz_xyzw(p: &Pose) -> [f64; 7] {
    let t = p.translation.vector;
    let q = quat_xyzw(&p.rotation);
    [t.x, t.y, t.z, q[0], q[1], q[2], q[3]]
}

/// A pose as a row-major 4×4 matrix.
pub fn pose_to_matrix_rows(p: &Pose) -> [[f64; 4]; 4] {
    let m = p.to_homogeneous();
    let mut out = [[0.0; 4]; 4];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    out
}

/// Transforms f32 points into a new frame (NaN points stay NaN).
pub fn transform_points(a_from_b: &Pose, points_b: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let r = a_from_b.rotation.to_rotation_matrix();
    let m: Matrix3<f64> = *r.matrix();
    let t = a_from_b.translation.vector;
    points_b
        .iter()
        .map(|p| {
            let v = m * Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) + t;
            [v.x as f32, v.y as f32, v.z as f32]
        })
        .collect()
}

/// A point as f64.
#[inline]
pub fn p64(p: &[f32; 3]) -> Point3<f64> {
    Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_round_trip() {
        let (p, w) = parse_pose("--camera-pose", "0.1,0.2,0.3,0,0,0.6,0.8").unwrap();
        assert!(w.is_none());
        let v = pose_to_xyz_xyzw(&p);
        assert!(
            (v[5] - 0.6).abs() < 1e-12 && (v[6] - 0.8).abs() < 1e-12 && (v[0] - 0.1).abs() < 1e-12
        );
    }

    #[test]
    fn near_unit_is_normalised_with_a_warning() {
        let (_, w) = parse_pose("pose", "0,0,0,0,0,0,1.0005").unwrap();
        assert!(w.unwrap().contains("normalised"));
    }

    #[test]
    fn non_unit_is_rejected_with_its_value() {
        let e = parse_pose("--camera-pose", "0,0,0,0,0,0,2")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--camera-pose") && e.contains("norm 2.000000"),
            "{e}"
        );
        let e = parse_pose("--camera-pose", "0,0,0,0,0,1")
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected 7 numbers"), "{e}");
    }
}
