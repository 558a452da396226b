//! The camera's pose from a recording's transforms: `tf2_msgs/TFMessage` on `/tf_static` and
//! `/tf` (ROS 1 and ROS 2 serializations), and the lookup of one frame in another through them.
//!
//! Every `geometry_msgs/TransformStamped` gives `parent_from_child` (`header.frame_id` ←
//! `child_frame_id`, REP-103: translation in metres, quaternion x y z w). `/tf_static` edges
//! hold at every time; a `/tf` edge is interpolated between its samples either side of the time
//! asked for, as tf2 does (a camera on a moving wrist: the arm's pose when the cloud was taken),
//! and held at its first or last sample outside them. [`TfTree::lookup`] walks the
//! tree from one frame to the other, up and down, as tf2's `lookupTransform` does.

use crate::error::ParseError;
use crate::ros::{reader, Encoding, Header, Writer};
use nalgebra::Isometry3;
#[cfg(test)]
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use std::collections::{BTreeMap, BTreeSet, VecDeque};

/// One `geometry_msgs/TransformStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformStamped {
    /// Its header: the stamp and the parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// parent_from_child.
    pub transform: Isometry3<f64>,
}

/// Decodes a `tf2_msgs/TFMessage`. A non-finite value, or a quaternion that is not unit
/// (within [`crate::frames::QUATERNION_TOLERANCE`]), is an error naming the transform; a
/// near-unit one is normalised, as `--camera-pose` is.
pub fn decode_tf_message(
    data: &[u8],
    encoding: Encoding,
) -> Result<Vec<TransformStamped>, ParseError> {
    let mut r = reader(data, encoding)?;
    let n = r.u32("transforms")? as usize;
    // Each transform takes at least 60 bytes: no count past what the message can hold.
    if n > data.len() / 60 {
        return Err(ParseError::byte(
            0,
            format!(
                "`transforms` claims {n} transforms, more than the message's {} bytes hold",
                data.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let header = r.header(&format!("transforms[{k}].header"))?;
        let child_frame_id = r.string(&format!("transforms[{k}].child_frame_id"))?;
        let mut v = [0.0; 7];
        for (i, name) in ["x", "y", "z"].iter().enumerate() {
            v[i] = r.f64(&format!("transforms[{k}].transform.translation.{name}"))?;
        }
        for (i, name) in ["x", "y", "z", "w"].iter().enumerate() {
            v[3 + i] = r.f64(&format!("transforms[{k}].transform.rotation.{name}"))?;
        }
        // The same checks and normalisation as a pose given on the command line.
        let what = format!("transforms[{k}] ({} ← {child_frame_id})", header.frame_id);
        let (transform, _) =
            crate::frames::pose_from_xyz_xyzw(&what, [v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
                .map_err(|e| ParseError::byte(0, e.to_string()))?;
        out.push(TransformStamped {
            header,
            child_frame_id,
            transform,
        });
    }
    Ok(out)
}

/// Encodes a `tf2_msgs/TFMessage` (little-endian): for tests, fuzz seeds and examples.
pub fn encode_tf_message(transforms: &[TransformStamped], encoding: Encoding) -> Vec<u8> {
    let mut w = Writer::new(encoding);
    w.u32(transforms.len() as u32);
    for t in transforms {
        w.header(&t.header);
        w.string(&t.child_frame_id);
        let p = t.transform.translation.vector;
        let q = t.transform.rotation.quaternion();
        for v in [p.x, p.y, p.z, q.i, q.j, q.k, q.w] {
            w.f64(v);
        }
    }
    w.out
}

/// An edge's transforms: one (static) or samples in time (`/tf`).
#[derive(Debug, Clone, PartialEq)]
enum Edge {
    Static(Isometry3<f64>),
    Samples(Vec<(i128, Isometry3<f64>)>),
}

/// The frames of a recording's `/tf_static` and `/tf`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TfTree {
    /// (parent, child) → parent_from_child.
    edges: BTreeMap<(String, String), Edge>,
}

/// Why a frame cannot be looked up.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum TfError {
    /// The recording has no transforms at all.
    #[error("the recording has no /tf or /tf_static transforms")]
    Empty,
    /// No chain of transforms joins the two frames.
    #[error("no /tf or /tf_static chain from {target} to {source_frame} (the recording's frames: {frames})")]
    NotConnected {
        /// The frame the pose is wanted in.
        target: String,
        /// The frame whose pose is wanted.
        source_frame: String,
        /// The frames the recording has, with their parents.
        frames: String,
    },
}

impl TfTree {
    /// Adds the transforms of one message (`is_static`: from `/tf_static`). A later static
    /// transform of an edge replaces an earlier one, as tf2 does.
    pub fn add(&mut self, transforms: &[TransformStamped], is_static: bool) {
        for t in transforms {
            let key = (
                strip_slash(&t.header.frame_id).to_string(),
                strip_slash(&t.child_frame_id).to_string(),
            );
            if is_static {
                self.edges.insert(key, Edge::Static(t.transform));
                continue;
            }
            let e = self
                .edges
                .entry(key)
                .or_insert_with(|| Edge::Samples(Vec::new()));
            if let Edge::Samples(v) = e {
                v.push((t.header.stamp_ns(), t.transform));
            }
        }
    }

    /// Whether no transform was added.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// `target_from_source` at `stamp_ns`: the chain of edges between the two frames (each taken
    /// as static, or interpolated between its samples either side of the stamp, else at the
    /// nearer end), and the largest time between the stamp and the nearest sample used, ns (0
    /// when every edge is static).
    pub fn lookup(
        &self,
        target: &str,
        source: &str,
        stamp_ns: i128,
    ) -> Result<(Isometry3<f64>, i128), TfError> {
        let (target, source) = (strip_slash(target), strip_slash(source));
        if self.edges.is_empty() {
            return Err(TfError::Empty);
        }
        if target == source {
            return Ok((Isometry3::identity(), 0));
        }
        // Breadth-first from the target over the edges both ways: `from[f]` = (previous frame,
        // prev_from_f).
        let mut from: BTreeMap<&str, (&str, Isometry3<f64>, i128)> = BTreeMap::new();
        let mut queue = VecDeque::from([target]);
        let mut seen = BTreeSet::from([target]);
        while let Some(f) = queue.pop_front() {
            if f == source {
                break;
            }
            for ((p, c), e) in &self.edges {
                let (next, f_from_next) = if p == f {
                    (c.as_str(), edge_at(e, stamp_ns))
                } else if c == f {
                    let (iso, dt) = edge_at(e, stamp_ns);
                    (p.as_str(), (iso.inverse(), dt))
                } else {
                    continue;
                };
                if seen.insert(next) {
                    from.insert(next, (f, f_from_next.0, f_from_next.1));
                    queue.push_back(next);
                }
            }
        }
        if !from.contains_key(source) {
            let frames: Vec<String> = self
                .edges
                .keys()
                .map(|(p, c)| format!("{c} (parent {p})"))
                .collect();
            return Err(TfError::NotConnected {
                target: target.to_string(),
                source_frame: source.to_string(),
                frames: frames.join(", "),
            });
        }
        let (mut pose, mut worst) = (Isometry3::identity(), 0i128);
        let mut f = source;
        while f != target {
            let (prev, prev_from_f, dt) = from[f];
            pose = prev_from_f * pose;
            worst = worst.max(dt);
            f = prev;
        }
        Ok((pose, worst))
    }
}

/// tf2 drops a leading '/' (ROS 1's tf allowed one).
fn strip_slash(f: &str) -> &str {
    f.strip_prefix('/').unwrap_or(f)
}

/// An edge at `stamp_ns`, and the time from it to the nearest sample used, ns. Between two
/// samples the transform is interpolated as tf2 interpolates (translation linearly, rotation by
/// slerp); before the first sample or after the last it is that sample's (tf2 would refuse to
/// extrapolate; the caller warns when the gap is large).
fn edge_at(e: &Edge, stamp_ns: i128) -> (Isometry3<f64>, i128) {
    let Edge::Samples(v) = e else {
        let Edge::Static(iso) = e else { unreachable!() };
        return (*iso, 0);
    };
    // Samples in time order (a recording's /tf is, but messages may interleave).
    let after = v
        .iter()
        .filter(|(t, _)| *t >= stamp_ns)
        .min_by_key(|(t, _)| *t);
    let before = v
        .iter()
        .filter(|(t, _)| *t <= stamp_ns)
        .max_by_key(|(t, _)| *t);
    match (before, after) {
        (Some((t0, a)), Some((t1, b))) if t1 > t0 => {
            let w = (stamp_ns - t0) as f64 / (t1 - t0) as f64;
            let translation = a.translation.vector.lerp(&b.translation.vector, w);
            // The shorter way round (q and −q are one rotation); slerp of near-equal rotations
            // is their lerp.
            let rotation = a
                .rotation
                .try_slerp(&b.rotation, w, 1e-9)
                .unwrap_or(a.rotation);
            (
                Isometry3::from_parts(translation.into(), rotation),
                (stamp_ns - t0).min(t1 - stamp_ns),
            )
        }
        (Some((t, iso)), _) | (None, Some((t, iso))) => (*iso, (t - stamp_ns).abs()),
        (None, None) => (Isometry3::identity(), 0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn t(parent: &str, child: &str, stamp: i128, iso: Isometry3<f64>) -> TransformStamped {
        TransformStamped {
            header: Header::at(stamp, parent),
            child_frame_id: child.into(),
            transform: iso,
        }
    }

    fn iso(x: f64, y: f64, z: f64, axis: Vector3<f64>, angle: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle),
        )
    }

    #[test]
    fn both_serializations_round_trip() {
        let msg = [
            t(
                "root",
                "camera_link",
                5_000_000_123,
                iso(0.1, -0.2, 0.7, Vector3::new(1.0, 2.0, 3.0), 0.4),
            ),
            t(
                "camera_link",
                "camera_depth_optical_frame",
                0,
                iso(0.0, 0.015, 0.0, Vector3::z(), -1.2),
            ),
        ];
        for e in [Encoding::Cdr, Encoding::Ros1] {
            let b = encode_tf_message(&msg, e);
            let got = decode_tf_message(&b, e).unwrap();
            assert_eq!(got.len(), 2);
            for (a, b) in got.iter().zip(&msg) {
                assert_eq!(a.header, b.header, "{e:?}");
                assert_eq!(a.child_frame_id, b.child_frame_id);
                assert!(
                    (a.transform.to_homogeneous() - b.transform.to_homogeneous()).norm() < 1e-15
                );
            }
            // Cut anywhere: an error naming the field, never a panic.
            for n in 0..b.len() {
                assert!(decode_tf_message(&b[..n], e).is_err(), "{e:?} cut at {n}");
            }
        }
    }

    #[test]
    fn a_chain_up_and_down_composes_as_the_product_of_its_edges() {
        // root → base_link → camera_link → optical, and root → table: optical in table.
        let a = iso(0.2, 0.0, 0.1, Vector3::z(), 0.3);
        let b = iso(0.0, 0.3, 0.6, Vector3::new(0.0, 1.0, 0.2), 0.9);
        let c = iso(0.0, 0.0, 0.0, Vector3::new(1.0, -1.0, 1.0), 2.1);
        let d = iso(0.5, 0.5, -0.7, Vector3::x(), 0.2);
        let mut tree = TfTree::default();
        tree.add(
            &[t("/root", "base_link", 0, a), t("root", "table", 0, d)],
            true,
        );
        tree.add(&[t("base_link", "camera_link", 0, b)], true);
        tree.add(&[t("camera_link", "optical", 0, c)], true);
        let (got, dt) = tree.lookup("table", "optical", 0).unwrap();
        let want = d.inverse() * a * b * c;
        assert!((got.to_homogeneous() - want.to_homogeneous()).norm() < 1e-12);
        assert_eq!(dt, 0);
        let (back, _) = tree.lookup("optical", "table", 0).unwrap();
        assert!((back.to_homogeneous() - want.inverse().to_homogeneous()).norm() < 1e-12);
        let (same, _) = tree.lookup("root", "/root", 0).unwrap();
        assert_eq!(same, Isometry3::identity());
        let e = tree.lookup("root", "imu", 0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no /tf or /tf_static chain from root to imu (the recording's frames: camera_link (parent base_link), optical (parent camera_link), base_link (parent root), table (parent root))"
        );
        assert_eq!(
            TfTree::default().lookup("a", "b", 0).unwrap_err(),
            TfError::Empty
        );
    }

    #[test]
    fn a_moving_edge_is_interpolated_between_the_samples_either_side_of_the_stamp() {
        let mut tree = TfTree::default();
        tree.add(
            &[t(
                "camera_link",
                "optical",
                0,
                iso(0.0, 0.0, 0.0, Vector3::z(), 1.0),
            )],
            true,
        );
        // A wrist moving 1 m and turning 0.1 rad about z every 100 ms, its samples added out of
        // order; every other quaternion stored negated (the same rotation).
        for k in [3, 0, 1, 2, 4, 5, 6, 7, 8, 9] {
            let s = 1_000_000_000 + k * 100_000_000;
            let mut e = iso(k as f64, 0.0, 0.0, Vector3::z(), 0.1 * k as f64);
            if k % 2 == 1 {
                let q = e.rotation.into_inner();
                e.rotation = UnitQuaternion::new_unchecked(-q);
            }
            tree.add(&[t("root", "camera_link", s, e)], false);
        }
        let (p, dt) = tree.lookup("root", "optical", 1_420_000_000).unwrap();
        let want = iso(4.2, 0.0, 0.0, Vector3::z(), 0.42 + 1.0);
        assert!(
            (p.translation.vector - want.translation.vector).norm() < 1e-9,
            "{p}"
        );
        assert!(p.rotation.angle_to(&want.rotation) < 1e-9, "{p}");
        // The nearest sample used is 20 ms away.
        assert_eq!(dt, 20_000_000);
        // On a sample: that sample.
        let (p, dt) = tree.lookup("root", "optical", 1_300_000_000).unwrap();
        assert!((p.translation.x - 3.0).abs() < 1e-12 && dt == 0, "{p}");
        // Before the first sample: the first, and how far it is.
        let (p, dt) = tree.lookup("root", "optical", 0).unwrap();
        assert!(p.translation.x.abs() < 1e-12);
        assert_eq!(dt, 1_000_000_000);
        // After the last: the last.
        let (p, dt) = tree.lookup("root", "optical", 2_000_000_000).unwrap();
        assert!((p.translation.x - 9.0).abs() < 1e-12);
        assert_eq!(dt, 100_000_000);
    }

    #[test]
    fn a_bad_quaternion_or_count_is_named() {
        let mut m = t("root", "cam", 0, Isometry3::identity());
        m.transform.rotation = UnitQuaternion::new_unchecked(Quaternion::new(2.0, 0.0, 0.0, 0.0));
        let b = encode_tf_message(&[m], Encoding::Ros1);
        let e = decode_tf_message(&b, Encoding::Ros1).unwrap_err();
        assert!(
            e.to_string().contains("transforms[0] (root ← cam): quaternion (x y z w) = (0, 0, 0, 2) has norm 2.000000, not 1"),
            "{e}"
        );
        let mut b = encode_tf_message(&[], Encoding::Ros1);
        b[..4].copy_from_slice(&1000u32.to_le_bytes());
        let e = decode_tf_message(&b, Encoding::Ros1).unwrap_err();
        assert!(e.to_string().contains("claims 1000 transforms"), "{e}");
    }
}
