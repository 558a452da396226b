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

/// Whether `p` is inside or on the counter-clockwise convex polygon `hull`.
pub fn contains(hull: &[[f64; 2]], p: &[f64; 2]) -> bool {
    let (Some(first), Some(last)) = (hull.first(), hull.last()) else {
        return false;
    };
    // Every edge, the closing one first (it rejects as often as any), without an index modulo.
    hull.len() >= 3
        && cross(last, first, p) >= 0.0
        && hull.windows(2).all(|w| cross(&w[0], &w[1], p) >= 0.0)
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
