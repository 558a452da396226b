//! The one place where nalgebra (the workspace's math) meets parry3d's glam types.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};

/// nalgebra vector → parry vector.
#[inline]
pub fn vec_to_parry(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// nalgebra point → parry vector.
#[inline]
pub fn point_to_parry(p: &Point3<f64>) -> Vector {
    Vector::new(p.x, p.y, p.z)
}

/// parry vector → nalgebra vector.
#[inline]
pub fn vec_from_parry(v: &Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra isometry → parry pose.
pub fn pose_to_parry(p: &Isometry3<f64>) -> Pose {
    let q = p.rotation;
    Pose::from_parts(
        vec_to_parry(&p.translation.vector),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

/// parry pose → nalgebra isometry.
pub fn pose_from_parry(p: &Pose) -> Isometry3<f64> {
    let q = p.rotation;
    Isometry3::from_parts(
        nalgebra::Translation3::from(vec_from_parry(&p.translation)),
        nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn pose_round_trip_moves_points_alike() {
        let p = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -0.5, 1.2),
        );
        let q = pose_to_parry(&p);
        let x = Point3::new(0.4, 0.5, -0.6);
        let a = p * x;
        let b = q * point_to_parry(&x);
        assert!((vec_from_parry(&b) - a.coords).norm() < 1e-12);
        let back = pose_from_parry(&q);
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-15);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-12);
    }
}
