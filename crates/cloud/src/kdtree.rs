//! A KD-tree over f64 points: a thin wrapper over kiddo's immutable tree, with allocation-free
//! radius and k-nearest queries into caller-owned buffers.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;
use std::num::NonZeroUsize;

/// A static KD-tree; item `i` is the `i`-th point it was built from.
pub struct KdTree {
    tree: Option<ImmutableKdTree<f64, 3>>,
    len: usize,
}

impl KdTree {
    /// Builds the tree.
    pub fn new(points: &[Point3<f64>]) -> Self {
        let data: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        Self::from_arrays(&data)
    }

    /// Builds the tree from arrays.
    pub fn from_arrays(data: &[[f64; 3]]) -> Self {
        let tree = if data.is_empty() {
            None
        } else {
            ImmutableKdTree::new_from_slice(data).ok()
        };
        Self {
            tree,
            len: data.len(),
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the tree is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Indices of all points within `radius` of `q` (inclusive), in no particular order, into `out`.
    pub fn within(&self, q: &Point3<f64>, radius: f64, out: &mut Vec<usize>) {
        out.clear();
        if let Some(t) = &self.tree {
            let r = t
                .query(&[q.x, q.y, q.z])
                .within::<SquaredEuclidean<f64>>(radius * radius)
                .unsorted()
                .execute();
            out.extend(r.into_iter().map(|x| x.item as usize));
        }
    }

    /// Number of points within `radius` of `q` (inclusive).
    pub fn count_within(&self, q: &Point3<f64>, radius: f64) -> usize {
        match &self.tree {
            Some(t) => t
                .query(&[q.x, q.y, q.z])
                .within::<SquaredEuclidean<f64>>(radius * radius)
                .unsorted()
                .execute()
                .len(),
            None => 0,
        }
    }

    /// The nearest point to `q`, as (index, squared distance); `None` when the tree is empty.
    pub fn nearest_one(&self, q: &Point3<f64>) -> Option<(usize, f64)> {
        let t = self.tree.as_ref()?;
        let r = t
            .query(&[q.x, q.y, q.z])
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        Some((r.item as usize, r.distance))
    }

    /// The `k` nearest points to `q`, nearest first, as (index, squared distance), into `out`.
    pub fn nearest_n(&self, q: &Point3<f64>, k: usize, out: &mut Vec<(usize, f64)>) {
        out.clear();
        let (Some(t), Some(k)) = (&self.tree, NonZeroUsize::new(k)) else {
            return;
        };
        let r = t
            .query(&[q.x, q.y, q.z])
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .execute();
        out.extend(r.into_iter().map(|x| (x.item as usize, x.distance)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_and_knn_match_brute_force() {
        let pts: Vec<Point3<f64>> = (0..500)
            .map(|i| {
                let f = i as f64;
                Point3::new((f * 0.37).sin(), (f * 0.11).cos(), (f * 0.07).sin() * 0.5)
            })
            .collect();
        let t = KdTree::new(&pts);
        let q = Point3::new(0.1, 0.2, 0.0);
        let mut got = Vec::new();
        t.within(&q, 0.3, &mut got);
        got.sort();
        let want: Vec<usize> = (0..pts.len())
            .filter(|&i| (pts[i] - q).norm() <= 0.3)
            .collect();
        assert_eq!(got, want);
        let mut nn = Vec::new();
        t.nearest_n(&q, 5, &mut nn);
        let mut d: Vec<f64> = pts.iter().map(|p| (p - q).norm_squared()).collect();
        d.sort_by(|a, b| a.total_cmp(b));
        for (k, (_, dist)) in nn.iter().enumerate() {
            assert!((dist - d[k]).abs() < 1e-12);
        }
        // The nearest one: the nearest point, at its squared distance.
        for q in [q, Point3::new(-0.7, 0.9, 0.3), pts[17]] {
            let (i, dist) = t.nearest_one(&q).unwrap();
            let best = pts
                .iter()
                .map(|p| (p - q).norm_squared())
                .fold(f64::INFINITY, f64::min);
            assert_eq!(dist, best);
            assert_eq!((pts[i] - q).norm_squared(), best);
        }
        assert_eq!(KdTree::new(&[]).nearest_one(&q), None);
    }
}
