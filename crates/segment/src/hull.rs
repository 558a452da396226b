//! 2-D convex hull and containment, for PCL's polygonal prism (`ExtractPolygonalPrismData`).

/// Convex hull of 2-D points, counter-clockwise, without collinear points (quickhull: each
/// level keeps only the points outside the edges found so far, so a large table's inliers cost
/// a few linear passes).
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if points.len() < 3 {
        let mut v = points.to_vec();
        v.dedup();
        return v;
    }
    let key = |p: &[f64; 2]| (p[0], p[1]);
    let cmp = |a: &[f64; 2], b: &[f64; 2]| {
        key(a)
            .partial_cmp(&key(b))
            .unwrap_or(std::cmp::Ordering::Equal)
    };
    let a = *points.iter().min_by(|x, y| cmp(x, y)).unwrap_or(&points[0]);
    let b = *points.iter().max_by(|x, y| cmp(x, y)).unwrap_or(&points[0]);
    if a == b {
        return vec![a];
    }
    let (mut below, mut above) = (Vec::new(), Vec::new());
    for p in points {
        let c = cross(&a, &b, p);
        if c < 0.0 {
            below.push(*p);
        } else if c > 0.0 {
            above.push(*p);
        }
    }
    let mut hull = vec![a];
    side(&a, &b, below, &mut hull);
    hull.push(b);
    side(&b, &a, above, &mut hull);
    hull
}

/// Appends the hull vertices strictly between `a` and `b` of points right of a→b, in order.
fn side(a: &[f64; 2], b: &[f64; 2], pts: Vec<[f64; 2]>, hull: &mut Vec<[f64; 2]>) {
    let Some(c) = pts
        .iter()
        .copied()
        .min_by(|p, q| cross(a, b, p).total_cmp(&cross(a, b, q)))
    else {
        return;
    };
    let left: Vec<[f64; 2]> = pts
        .iter()
        .copied()
        .filter(|p| cross(a, &c, p) < 0.0)
        .collect();
    let right: Vec<[f64; 2]> = pts.into_iter().filter(|p| cross(&c, b, p) < 0.0).collect();
    side(a, &c, left, hull);
    hull.push(c);
    side(&c, b, right, hull);
}

fn cross(o: &[f64; 2], a: &[f64; 2], b: &[f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Whether `p` is inside or on the counter-clockwise convex polygon `hull`: a binary search for
/// the fan triangle from `hull[0]` that could hold `p`, then that triangle's outer edge, so
/// O(log n) instead of testing every edge.
pub fn contains(hull: &[[f64; 2]], p: &[f64; 2]) -> bool {
    let n = hull.len();
    if n < 3 {
        return false;
    }
    let o = &hull[0];
    // Outside the fan's wedge.
    if cross(o, &hull[1], p) < 0.0 || cross(o, &hull[n - 1], p) > 0.0 {
        return false;
    }
    // The last fan ray o→hull[i] (1 ≤ i ≤ n − 2) with p on or left of it.
    let (mut lo, mut hi) = (1, n - 1);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if cross(o, &hull[mid], p) >= 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    cross(&hull[lo], &hull[lo + 1], p) >= 0.0
}

/// [`contains`] by testing every edge: the reference it is checked against.
#[cfg(test)]
fn contains_every_edge(hull: &[[f64; 2]], p: &[f64; 2]) -> bool {
    hull.len() >= 3
        && (0..hull.len()).all(|i| cross(&hull[i], &hull[(i + 1) % hull.len()], p) >= 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn hull_contains_all_points_and_is_convex(pts in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 3..300)) {
            let p: Vec<[f64; 2]> = pts.iter().map(|&(x, y)| [x, y]).collect();
            let h = convex_hull(&p);
            if h.len() >= 3 {
                for q in &p {
                    // Allow rounding on the boundary.
                    let worst = (0..h.len()).map(|i| cross(&h[i], &h[(i + 1) % h.len()], q)).fold(f64::INFINITY, f64::min);
                    prop_assert!(worst >= -1e-12);
                }
                for i in 0..h.len() {
                    prop_assert!(cross(&h[i], &h[(i + 1) % h.len()], &h[(i + 2) % h.len()]) > 0.0);
                }
            }
        }
    }

    proptest! {
        #[test]
        fn fan_search_matches_every_edge(pts in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 3..200),
                                         queries in proptest::collection::vec((-1.2f64..1.2, -1.2f64..1.2), 1..200)) {
            let p: Vec<[f64; 2]> = pts.iter().map(|&(x, y)| [x, y]).collect();
            let h = convex_hull(&p);
            for &(x, y) in &queries {
                prop_assert_eq!(contains(&h, &[x, y]), contains_every_edge(&h, &[x, y]));
            }
            // The vertices' mean is strictly inside.
            if h.len() >= 3 {
                let c = h.iter().fold([0.0, 0.0], |c, v| [c[0] + v[0], c[1] + v[1]]);
                let c = [c[0] / h.len() as f64, c[1] / h.len() as f64];
                prop_assert!(contains(&h, &c));
            }
        }
    }

    #[test]
    fn square() {
        let mut p = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        for i in 0..100 {
            p.push([0.01 * (i % 10) as f64 + 0.3, 0.05 * (i / 10) as f64 + 0.2]);
        }
        let h = convex_hull(&p);
        assert_eq!(h.len(), 4);
        assert!(contains(&h, &[0.5, 0.5]) && !contains(&h, &[1.5, 0.5]));
    }
}
