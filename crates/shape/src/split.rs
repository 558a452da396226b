//! Touching objects (beyond the paper): a cluster that no one primitive explains but a cylinder
//! and one more primitive do.
//!
//! Euclidean clustering joins objects that touch, such as a can lying against a tin standing on
//! its rim (mOSD `test38`). When the best of the three models explains less than `max_single` of
//! a cluster, a cylinder is fitted to it (RANSAC + LM, caps as lids); the points it does not
//! explain are clustered, and the largest such cluster becomes a second object when:
//! - it and the rest each hold at least `min_part` of the points;
//! - the first cylinder explains the rest better than three planes do, by `min_margin`;
//! - a cylinder or a set of planes explains at least `min_explained` of it, and the first
//!   cylinder as much of the rest;
//! - each cylinder is seen from outside: most of its side inliers' normals point away from its
//!   axis (a bowl's or a mug's inside, seen from within, is no second object).
//!
//! A single object that fits badly (a lying bowl, a bottle with a shoulder) fails the last three
//! tests, so it stays whole: `eval primitives` is unchanged by the split.

use crate::fit::{fit_cylinder, peel_planes, planes_score, Caps, Cylinder, FitParams};
use nalgebra::{Point3, Vector3};
use primgrasp_cloud::grid::components;

/// Parameters of the touching-object split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TouchSplit {
    /// Only clusters whose best single model explains less than this are split (default 0.75).
    pub max_single: f64,
    /// Both parts hold at least this fraction of the points (default 0.2).
    pub min_part: f64,
    /// Each part's model explains at least this fraction of it (default 0.85).
    pub min_explained: f64,
    /// Connectivity of the unexplained points, m (default 0.0125, the clustering tolerance).
    pub tolerance: f64,
    /// The first cylinder must explain its part by this much more than three planes do
    /// (default 0.1), so that no box is cut along a face a wide cylinder fits.
    pub min_margin: f64,
}

impl Default for TouchSplit {
    fn default() -> Self {
        Self {
            max_single: 0.75,
            min_part: 0.2,
            min_explained: 0.85,
            tolerance: 0.0125,
            min_margin: 0.1,
        }
    }
}

/// Splits `points` (with unit normals turned toward the camera) into two touching objects, or
/// `None`. `single` is the best inlier ratio of one model over all of them; `first` the
/// cylinder already fitted to them (`Shape::cylinder_fit`), fitted here when `None`. Returns
/// index lists into `points`, each ascending: the first cylinder's part, then the other.
pub fn split_touching(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    single: f64,
    first: Option<&Cylinder>,
    fit: &FitParams,
    params: &TouchSplit,
) -> Option<[Vec<u32>; 2]> {
    let n = points.len();
    if single >= params.max_single || normals.len() != n || n < 20 {
        return None;
    }
    let need = (params.min_part * n as f64).ceil() as usize;
    let eps = fit.distance;
    let up = Vector3::z();
    let a = match first {
        Some(c) => *c,
        None => fit_cylinder(points, normals, Some(&up), fit)?.0,
    };
    let caps = Caps::of_side(points, &a, eps)?;
    let in_a: Vec<bool> = points
        .iter()
        .map(|p| caps.distance(&a, p).abs() <= eps)
        .collect();
    let rest: Vec<u32> = (0..n as u32).filter(|&k| !in_a[k as usize]).collect();
    let rest_pts: Vec<Point3<f64>> = rest.iter().map(|&k| points[k as usize]).collect();
    let b: Vec<u32> = largest_component(&rest_pts, params.tolerance)
        .into_iter()
        .map(|j| rest[j as usize])
        .collect();
    if b.len() < need || n - b.len() < need {
        return None;
    }
    let mut in_b = vec![false; n];
    for &k in &b {
        in_b[k as usize] = true;
    }
    let part_a: Vec<u32> = (0..n as u32).filter(|&k| !in_b[k as usize]).collect();
    let explained_a =
        part_a.iter().filter(|&&k| in_a[k as usize]).count() as f64 / part_a.len() as f64;
    if explained_a < params.min_explained || !from_outside(points, normals, &part_a, &a, eps) {
        return None;
    }
    // The first part is a cylinder, not a box whose faces a wide cylinder happens to fit.
    let pts_a: Vec<Point3<f64>> = part_a.iter().map(|&k| points[k as usize]).collect();
    if planes_ratio(&pts_a, fit) + params.min_margin > explained_a {
        return None;
    }
    let pts_b: Vec<Point3<f64>> = b.iter().map(|&k| points[k as usize]).collect();
    let nrm_b: Vec<Vector3<f64>> = b.iter().map(|&k| normals[k as usize]).collect();
    let idx_b: Vec<u32> = (0..b.len() as u32).collect();
    let cyl_b = fit_cylinder(&pts_b, &nrm_b, Some(&up), fit).and_then(|(c, _)| {
        let caps = Caps::of_side(&pts_b, &c, eps)?;
        let r = pts_b
            .iter()
            .filter(|p| caps.distance(&c, p).abs() <= eps)
            .count() as f64
            / b.len() as f64;
        from_outside(&pts_b, &nrm_b, &idx_b, &c, eps).then_some(r)
    });
    let explained_b = cyl_b.unwrap_or(0.0).max(planes_ratio(&pts_b, fit));
    (explained_b >= params.min_explained).then_some([part_a, b])
}

/// The fraction of `points` that up to three peeled planes explain (the box model's).
fn planes_ratio(points: &[Point3<f64>], fit: &FitParams) -> f64 {
    let planes = peel_planes(points, 0.1, (points.len() / 20).max(10), 3, fit);
    if planes.is_empty() {
        0.0
    } else {
        planes_score(points, &planes, fit.distance).inlier_ratio
    }
}

/// Most of the side inliers of `c` among `idx` have normals pointing away from its axis.
fn from_outside(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    idx: &[u32],
    c: &Cylinder,
    eps: f64,
) -> bool {
    let (mut side, mut out) = (0usize, 0usize);
    for &k in idx {
        let p = &points[k as usize];
        if c.distance(p).abs() > eps {
            continue;
        }
        side += 1;
        let foot = c.point + c.axis * c.along(p);
        if (p - foot).dot(&normals[k as usize]) > 0.0 {
            out += 1;
        }
    }
    side > 0 && out * 10 >= side * 7
}

/// The largest connected component of `points` at tolerance `tol` (the first of equal ones), as
/// ascending indices.
fn largest_component(points: &[Point3<f64>], tol: f64) -> Vec<u32> {
    let (label, n) = components(points, tol);
    let mut size = vec![0usize; n];
    for &l in &label {
        size[l as usize] += 1;
    }
    let Some(best) = (0..n).max_by_key(|&k| (size[k], std::cmp::Reverse(k))) else {
        return Vec::new();
    };
    (0..points.len() as u32)
        .filter(|&k| label[k as usize] as usize == best)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The side of a lying cylinder (axis along y at height r) facing the camera half-space
    /// x < 0, z > 0, with outward normals, on a 4 mm grid.
    fn lying(x0: f64, r: f64, len: f64) -> Vec<(Point3<f64>, Vector3<f64>)> {
        let mut v = Vec::new();
        let na = (std::f64::consts::PI * r / 0.004) as usize;
        for k in 0..=na {
            let a = std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * k as f64 / na as f64;
            let n = Vector3::new(a.cos(), 0.0, a.sin());
            if n.z < -0.2 {
                continue;
            }
            let mut y = -len / 2.0;
            while y <= len / 2.0 {
                v.push((Point3::new(x0 + r * a.cos(), y, r + r * a.sin()), n));
                y += 0.004;
            }
        }
        v
    }

    fn run(v: &[(Point3<f64>, Vector3<f64>)], single: f64) -> Option<[Vec<u32>; 2]> {
        let p: Vec<Point3<f64>> = v.iter().map(|x| x.0).collect();
        let n: Vec<Vector3<f64>> = v.iter().map(|x| x.1).collect();
        split_touching(
            &p,
            &n,
            single,
            None,
            &FitParams::default(),
            &TouchSplit::default(),
        )
    }

    #[test]
    fn a_can_against_a_tin_is_two_objects() {
        // A can (r 5 cm) lying in front of a larger lying tin (r 10 cm), touching it.
        let can = lying(-0.15, 0.05, 0.16);
        let tin = lying(0.0, 0.1, 0.1);
        let tin: Vec<_> = tin.into_iter().filter(|(p, _)| p.x > -0.1).collect();
        let mut all = can.clone();
        all.extend(tin.iter().copied());
        let [a, b] = run(&all, 0.6).expect("split");
        let can_part = if a.len() == can.len() { &a } else { &b };
        let wrong = can_part
            .iter()
            .filter(|&&k| k as usize >= can.len())
            .count();
        assert!(
            wrong * 20 < can.len(),
            "{wrong} tin points in the can's part"
        );
        assert!(a.len().abs_diff(can.len()).min(b.len().abs_diff(can.len())) * 10 < can.len());
    }

    #[test]
    fn a_well_fitted_or_single_object_is_not_split() {
        let can = lying(0.0, 0.05, 0.16);
        assert!(run(&can, 0.9).is_none(), "well explained: not tried");
        assert!(
            run(&can, 0.5).is_none(),
            "one cylinder leaves nothing to split off"
        );
    }

    #[test]
    fn a_box_is_not_cut_along_a_face() {
        // The top and two side faces of a 12 × 8 × 6 cm box, outward normals, 4 mm grid; even
        // told that one model explains it badly, no split: three planes explain any cylinder's
        // part as well.
        let mut v = Vec::new();
        let (a, b, c) = (0.12, 0.08, 0.06);
        let steps = |l: f64| (0..=(l / 0.004) as usize).map(move |i| i as f64 * 0.004);
        for x in steps(a) {
            for y in steps(b) {
                v.push((Point3::new(x, y, c), Vector3::z()));
            }
            for z in steps(c) {
                v.push((Point3::new(x, 0.0, z), -Vector3::y()));
            }
        }
        for y in steps(b) {
            for z in steps(c) {
                v.push((Point3::new(0.0, y, z), -Vector3::x()));
            }
        }
        assert!(run(&v, 0.6).is_none());
        // Without the planes' test the box would be cut.
        let p: Vec<Point3<f64>> = v.iter().map(|x| x.0).collect();
        let n: Vec<Vector3<f64>> = v.iter().map(|x| x.1).collect();
        let loose = TouchSplit {
            min_margin: -1.0,
            ..TouchSplit::default()
        };
        assert!(split_touching(&p, &n, 0.6, None, &FitParams::default(), &loose).is_some());
    }
}
