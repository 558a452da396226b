//! Stacked objects (beyond the paper): a cluster that is one object standing on another.
//!
//! Euclidean clustering, the paper's method, joins objects that touch, so a can standing on a
//! tin is one cluster. The lower object's top is then a level patch at a height h above the
//! table, and the upper object stands on it: remove the up-facing points within `band` of h,
//! and the cluster falls apart (at the same clustering tolerance) into a part lying wholly above
//! h that rises at least `min_rise` above it (the upper object) and the rest (the lower object's
//! sides, its top, and anything else standing on the table beside it). A split is made only
//! then, only when both parts hold at least `min_fraction` of the cluster, and only when the
//! lower object stands `min_rise` tall and shows a side below the patch. So a mug's inside
//! (whose walls cross h), a bowl's inside bottom (its walls all above it, nothing below it), a
//! pot's knob (too small) or an embossed lid (too low) are never split off. The parts are
//! searched again, for stacks of three.
//!
//! On the mOSD scenes this separates the Pringles can standing on the tin in `test31`
//! (`tests/integration/detection.rs`); stacks whose upper object is flush with the lower one's
//! edge, or that touch a third object across h, stay one cluster.

use crate::cluster::{euclidean_clusters, ClusterMethod};
use nalgebra::{Point3, Vector3};
use primgrasp_cloud::geom::Plane;

/// Parameters of the stacked-object split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StackSplit {
    /// A point faces up when its normal is within this of the table normal, degrees (default 45:
    /// MLS's 15 mm normals bend within 15 mm of an edge, so the voxels of a narrow ledge are not
    /// level to 15°; mOSD objects matched with IoU ≥ 0.5 at 15°, 35° and 45°: 33, 34, 35 of 39).
    pub up_deg: f64,
    /// Half thickness of the support patch about its height, m (default 0.006: the Kinect's
    /// depth step at 1 m is ~3 mm, and the voxels are 5 mm).
    pub band: f64,
    /// The upper part must rise at least this far above the patch, m (default 0.02).
    pub min_rise: f64,
    /// Both parts must hold at least this fraction of the cluster's points (default 0.1).
    pub min_fraction: f64,
    /// A support patch holds at least this fraction of the cluster's points (default 0.02).
    pub min_patch_fraction: f64,
    /// A support patch is level: the median angle of its points' normals from the table
    /// normal is at most this, degrees. A sloped top (a box leaning on another, a wedge) has
    /// up-facing points at every height and no level patch, and is not sliced into layers.
    pub level_deg: f64,
}

impl Default for StackSplit {
    fn default() -> Self {
        Self {
            up_deg: 45.0,
            band: 0.006,
            min_rise: 0.02,
            min_fraction: 0.1,
            min_patch_fraction: 0.02,
            level_deg: 20.0,
        }
    }
}

/// Splits a cluster's `points` (with their unit normals, unoriented, zero where unknown) into
/// stacked objects standing on the `table`; `tol` is the clustering tolerance. Returns index
/// lists into `points`, each ascending, lowest object first; one list of all the points when
/// nothing is stacked.
pub fn split_stacked(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    table: &Plane,
    tol: f64,
    params: &StackSplit,
) -> Vec<Vec<u32>> {
    let all: Vec<u32> = (0..points.len() as u32).collect();
    if normals.len() != points.len() {
        return vec![all];
    }
    let mut out = Vec::new();
    let mut todo = vec![(all, 0usize)];
    while let Some((part, depth)) = todo.pop() {
        match (depth < 3).then(|| split_once(points, normals, table, tol, params, &part)) {
            Some(Some(parts)) => {
                // Searched again: the lowest first, so it ends up first.
                todo.extend(parts.into_iter().rev().map(|p| (p, depth + 1)));
            }
            _ => out.push(part),
        }
    }
    out
}

/// One split of `part` at the lowest support height that allows it: the lower part first.
fn split_once(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    table: &Plane,
    tol: f64,
    params: &StackSplit,
    part: &[u32],
) -> Option<Vec<Vec<u32>>> {
    let n = part.len();
    let need = (params.min_fraction * n as f64).ceil().max(1.0) as usize;
    let cos_up = params.up_deg.to_radians().cos();
    let height: Vec<f64> = part
        .iter()
        .map(|&i| table.signed_distance(&points[i as usize]))
        .collect();
    let up: Vec<bool> = part
        .iter()
        .map(|&i| normals[i as usize].dot(&table.normal).abs() >= cos_up)
        .collect();
    // Candidate heights: the mean height of the up-facing points in each `band`-wide bin that
    // holds a patch's worth of them, lowest first.
    let mut bins: Vec<(i64, f64, usize)> = Vec::new();
    let mut ups: Vec<(i64, f64)> = height
        .iter()
        .zip(&up)
        .filter(|(_, u)| **u)
        .map(|(h, _)| ((h / params.band).floor() as i64, *h))
        .collect();
    ups.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    for (b, h) in ups {
        match bins.last_mut() {
            Some(last) if last.0 == b => {
                last.1 += h;
                last.2 += 1;
            }
            _ => bins.push((b, h, 1)),
        }
    }
    let min_patch = ((params.min_patch_fraction * n as f64).ceil() as usize).max(10);
    for &(_, sum, count) in &bins {
        if count < min_patch {
            continue;
        }
        let h = sum / count as f64;
        // The patch is level (a sloped top crosses every height bin).
        let mut tilts: Vec<f64> = (0..n)
            .filter(|&k| up[k] && (height[k] - h).abs() <= params.band)
            .map(|k| {
                normals[part[k] as usize]
                    .dot(&table.normal)
                    .abs()
                    .min(1.0)
                    .acos()
            })
            .collect();
        if tilts.is_empty() {
            continue;
        }
        tilts.sort_by(f64::total_cmp);
        if tilts[tilts.len() / 2] > params.level_deg.to_radians() {
            continue;
        }
        // The lower object stands at least `min_rise` tall, and something rises above it.
        if h < params.min_rise
            || height.iter().filter(|&&z| z >= h + params.min_rise).count() < need
        {
            continue;
        }
        let rest: Vec<usize> = (0..n)
            .filter(|&k| !(up[k] && (height[k] - h).abs() <= params.band))
            .collect();
        let rest_pts: Vec<Point3<f64>> = rest.iter().map(|&k| points[part[k] as usize]).collect();
        let comps = euclidean_clusters(&rest_pts, tol, 1, usize::MAX, ClusterMethod::Fast, None);
        let mut upper: Vec<Vec<u32>> = Vec::new();
        let mut in_upper = vec![false; n];
        for c in &comps {
            if c.len() < need {
                continue;
            }
            let (lo, hi) = c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &j| {
                let z = height[rest[j as usize]];
                (a.0.min(z), a.1.max(z))
            });
            if lo >= h - 2.0 * params.band && hi >= h + params.min_rise {
                let mut ks: Vec<u32> = c.iter().map(|&j| part[rest[j as usize]]).collect();
                ks.sort_unstable();
                for &j in c {
                    in_upper[rest[j as usize]] = true;
                }
                upper.push(ks);
            }
        }
        if upper.is_empty() {
            continue;
        }
        let lower: Vec<u32> = (0..n).filter(|&k| !in_upper[k]).map(|k| part[k]).collect();
        // The lower object shows below its top (a side), not only the patch: a bowl's inside
        // bottom, with the walls all above it, is no lower object.
        let below = (0..n)
            .filter(|&k| !in_upper[k] && height[k] < h - 2.0 * params.band)
            .count();
        if lower.len() < need || below < min_patch {
            continue;
        }
        let mut parts = vec![lower];
        parts.extend(upper);
        return Some(parts);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The visible surface (top and the side toward −x) of an upright cylinder of radius `r`
    /// from height `z0` to `z1`, with its normals, on a 4 mm grid.
    fn can(c: [f64; 2], r: f64, z0: f64, z1: f64) -> Vec<(Point3<f64>, Vector3<f64>)> {
        let mut v = Vec::new();
        let step = 0.004;
        let na = (std::f64::consts::PI * r / step) as usize;
        for k in 0..=na {
            let a = std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * k as f64 / na as f64;
            let mut z = z0;
            while z <= z1 {
                let n = Vector3::new(a.cos(), a.sin(), 0.0);
                v.push((Point3::new(c[0] + r * a.cos(), c[1] + r * a.sin(), z), n));
                z += step;
            }
        }
        let mut x = -r;
        while x <= r {
            let mut y = -r;
            while y <= r {
                if x * x + y * y <= r * r {
                    v.push((Point3::new(c[0] + x, c[1] + y, z1), Vector3::z()));
                }
                y += step;
            }
            x += step;
        }
        v
    }

    fn split(v: &[(Point3<f64>, Vector3<f64>)]) -> Vec<Vec<u32>> {
        let p: Vec<Point3<f64>> = v.iter().map(|x| x.0).collect();
        let n: Vec<Vector3<f64>> = v.iter().map(|x| x.1).collect();
        let table = Plane {
            normal: Vector3::z(),
            d: 0.0,
        };
        split_stacked(&p, &n, &table, 0.0125, &StackSplit::default())
    }

    #[test]
    fn a_can_on_a_tin_is_two_objects() {
        // The tin (r 10 cm, 7 cm tall) and the can on it (r 3.7 cm, 0.07–0.3 m), its lid hidden
        // under the can removed.
        let tin: Vec<_> = can([0.0, 0.0], 0.1, 0.01, 0.07)
            .into_iter()
            .filter(|(p, _)| p.z < 0.069 || p.coords.xy().norm() > 0.037)
            .collect();
        let top = can([0.0, 0.0], 0.037, 0.072, 0.3);
        let mut all = tin.clone();
        all.extend(top.iter().copied());
        let parts = split(&all);
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0], (0..tin.len() as u32).collect::<Vec<_>>());
        assert_eq!(parts[1].len(), top.len());
    }

    #[test]
    fn single_objects_are_not_split() {
        // A can; a tin with a knob on its lid; and two cans side by side of different heights.
        assert_eq!(split(&can([0.0, 0.0], 0.04, 0.01, 0.2)).len(), 1);
        let mut knob = can([0.0, 0.0], 0.1, 0.01, 0.07);
        knob.extend(can([0.0, 0.0], 0.01, 0.072, 0.1));
        assert_eq!(split(&knob).len(), 1);
        let mut pair = can([0.0, 0.0], 0.05, 0.01, 0.08);
        pair.extend(can([0.0, 0.1], 0.05, 0.01, 0.25));
        assert_eq!(split(&pair).len(), 1);
    }

    #[test]
    fn a_sloped_top_is_not_sliced_into_layers() {
        // A box leaning back: its front face 1-4 cm up, and its top rising 30° away from it
        // over 15 cm (mOSD learn26). Every 6 mm band of the slope has up-facing points above
        // and below it, as a stack's support patch has; only the patch's tilt tells them apart.
        let (s, c) = 30f64.to_radians().sin_cos();
        let mut v = Vec::new();
        let step = 0.004;
        let mut y = -0.07;
        while y <= 0.07 {
            let mut z = 0.01;
            while z < 0.04 {
                v.push((Point3::new(0.0, y, z), -Vector3::x()));
                z += step;
            }
            let mut x = 0.0;
            while x <= 0.15 {
                v.push((
                    Point3::new(x, y, 0.04 + x * s / c),
                    Vector3::new(-s, 0.0, c),
                ));
                x += step;
            }
            y += step;
        }
        assert_eq!(split(&v).len(), 1);
        // Without the level test (any up-facing band a patch) the slope is cut in layers.
        let p: Vec<Point3<f64>> = v.iter().map(|x| x.0).collect();
        let n: Vec<Vector3<f64>> = v.iter().map(|x| x.1).collect();
        let table = Plane {
            normal: Vector3::z(),
            d: 0.0,
        };
        let any = StackSplit {
            level_deg: 90.0,
            ..StackSplit::default()
        };
        assert!(split_stacked(&p, &n, &table, 0.0125, &any).len() > 1);
    }

    #[test]
    fn missing_normals_leave_the_cluster_whole() {
        let p = vec![Point3::origin(); 5];
        let table = Plane {
            normal: Vector3::z(),
            d: 0.0,
        };
        assert_eq!(
            split_stacked(&p, &[], &table, 0.01, &StackSplit::default()),
            vec![vec![0, 1, 2, 3, 4]]
        );
    }
}
