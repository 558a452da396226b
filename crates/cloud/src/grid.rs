//! A fixed-radius neighbour search over a grid of cubic cells of side `radius`: a point's
//! neighbours within `radius` lie in its own cell or one of the 26 around it. For the dense,
//! small neighbourhoods of outlier removal and MLS this beats a KD-tree by several times; the
//! [`KdTree`](crate::kdtree::KdTree) remains for k-nearest queries.

use nalgebra::{Point3, Vector3};

/// A neighbourhood as offsets from its query point, structure of arrays (for sums in
/// [`lanes`](crate::lanes)): neighbour k is at q + (`x[k]`, `y[k]`, `z[k]`), at squared distance `d2[k]`.
#[derive(Debug, Default, Clone)]
pub struct Offsets {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    d2: Vec<f64>,
    /// Entries in use; the buffers may be longer.
    n: usize,
}

impl Offsets {
    /// Empties it, keeping the memory.
    pub fn clear(&mut self) {
        self.n = 0;
    }
    /// Makes room for `more` entries after the `n` in use.
    fn room(&mut self, more: usize) {
        let need = self.n + more;
        if self.x.len() < need {
            let len = need.max(2 * self.x.len());
            for b in [&mut self.x, &mut self.y, &mut self.z, &mut self.d2] {
                b.resize(len, 0.0);
            }
        }
    }
    /// Appends a neighbour at offset `d`, squared distance `d2`.
    #[inline]
    pub fn push(&mut self, d: &Vector3<f64>, d2: f64) {
        self.room(1);
        self.put(d, d2, true);
    }
    /// Writes entry `n` and keeps it if `keep`, without a branch (room must have been made).
    #[inline(always)]
    fn put(&mut self, d: &Vector3<f64>, d2: f64, keep: bool) {
        let k = self.n;
        if let (Some(x), Some(y), Some(z), Some(e)) = (
            self.x.get_mut(k),
            self.y.get_mut(k),
            self.z.get_mut(k),
            self.d2.get_mut(k),
        ) {
            (*x, *y, *z, *e) = (d.x, d.y, d.z, d2);
            self.n += usize::from(keep);
        }
    }
    /// Offsets along x, m.
    pub fn x(&self) -> &[f64] {
        &self.x[..self.n]
    }
    /// Offsets along y, m.
    pub fn y(&self) -> &[f64] {
        &self.y[..self.n]
    }
    /// Offsets along z, m.
    pub fn z(&self) -> &[f64] {
        &self.z[..self.n]
    }
    /// Squared distances, m².
    pub fn d2(&self) -> &[f64] {
        &self.d2[..self.n]
    }
    /// Number of neighbours.
    pub fn len(&self) -> usize {
        self.n
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}

/// Points bucketed by cell, for radius queries at one fixed radius.
pub struct CellGrid<'a> {
    points: &'a [Point3<f64>],
    radius: f64,
    /// (cell key, point index), sorted by key.
    order: Vec<(u64, u32)>,
    /// Distinct cell keys and the start of each in `order` (with a final sentinel).
    keys: Vec<u64>,
    starts: Vec<u32>,
}

const OFF: i64 = 1 << 20;

fn pack(i: i64, j: i64, k: i64) -> u64 {
    let f = |v: i64| ((v + OFF).clamp(0, (1 << 21) - 1)) as u64;
    f(i) << 42 | f(j) << 21 | f(k)
}

impl<'a> CellGrid<'a> {
    /// Buckets `points` for queries at `radius` (> 0).
    pub fn new(points: &'a [Point3<f64>], radius: f64) -> Self {
        let mut order: Vec<(u64, u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (Self::key_of(p, radius), i as u32))
            .collect();
        sort_cell_keys(&mut order);
        let mut keys = Vec::new();
        let mut starts = Vec::new();
        for (n, &(k, _)) in order.iter().enumerate() {
            if keys.last() != Some(&k) {
                keys.push(k);
                starts.push(n as u32);
            }
        }
        starts.push(order.len() as u32);
        Self {
            points,
            radius,
            order,
            keys,
            starts,
        }
    }

    fn cell(p: &Point3<f64>, r: f64) -> (i64, i64, i64) {
        (
            crate::geom::floor_i64(p.x / r),
            crate::geom::floor_i64(p.y / r),
            crate::geom::floor_i64(p.z / r),
        )
    }

    fn key_of(p: &Point3<f64>, r: f64) -> u64 {
        let (i, j, k) = Self::cell(p, r);
        pack(i, j, k)
    }

    /// Calls `f(cell's points)` for every cell within one cell of `q`'s (the candidates of a
    /// radius query).
    #[inline]
    fn visit_cells(&self, q: &Point3<f64>, mut f: impl FnMut(&[(u64, u32)])) {
        let (ci, cj, ck) = Self::cell(q, self.radius);
        for di in -1..=1 {
            for dj in -1..=1 {
                // The three cells along z are adjacent keys: one search finds the first.
                let lo = pack(ci + di, cj + dj, ck - 1);
                let hi = pack(ci + di, cj + dj, ck + 1);
                let mut c = self.keys.partition_point(|&k| k < lo);
                while c < self.keys.len() && self.keys[c] <= hi {
                    f(&self.order[self.starts[c] as usize..self.starts[c + 1] as usize]);
                    c += 1;
                }
            }
        }
    }

    /// The neighbours within the radius of `q` as offsets from it (see [`Offsets`]).
    pub fn offsets_within(&self, q: &Point3<f64>, out: &mut Offsets) {
        out.clear();
        let r2 = self.radius * self.radius;
        self.visit_cells(q, |cell| {
            out.room(cell.len());
            for &(_, idx) in cell {
                let off = self.points[idx as usize] - q;
                let d = off.norm_squared();
                out.put(&off, d, d <= r2);
            }
        });
    }

    /// Indices of all points within the grid's radius of `q` (inclusive), into `out`.
    pub fn within(&self, q: &Point3<f64>, out: &mut Vec<usize>) {
        out.clear();
        let r2 = self.radius * self.radius;
        self.visit_cells(q, |cell| {
            for &(_, idx) in cell {
                if (self.points[idx as usize] - q).norm_squared() <= r2 {
                    out.push(idx as usize);
                }
            }
        });
    }
}

impl CellGrid<'_> {
    /// Every point's neighbours within the radius (itself included), as flat lists: point i's
    /// are `flat[start[i]..start[i + 1]]`. Each pair's distance is computed once: every cell
    /// meets itself and the 13 neighbour cells after it, and a close pair goes on both lists.
    pub fn neighbour_lists(&self) -> (Vec<u32>, Vec<usize>) {
        let n = self.points.len();
        let r2 = self.radius * self.radius;
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(n * 64);
        let unpack = |k: u64| {
            let m = (1u64 << 21) - 1;
            (
                (k >> 42 & m) as i64 - OFF,
                (k >> 21 & m) as i64 - OFF,
                (k & m) as i64 - OFF,
            )
        };
        // The points in cell order, so that a cell's points are read one after another.
        let sorted: Vec<Point3<f64>> = self
            .order
            .iter()
            .map(|&(_, i)| self.points[i as usize])
            .collect();
        let span = |c: usize| self.starts[c] as usize..self.starts[c + 1] as usize;
        // One forward pointer per neighbour offset: as the cells are walked in key order, each
        // offset's target key only grows, so its cell is found without a search (one is made if
        // ever it does not grow: keys clamped far from the origin).
        let mut ptr = [0usize; FORWARD.len()];
        for c in 0..self.keys.len() {
            let own = span(c);
            for a in own.clone() {
                let (pi, i) = (sorted[a], self.order[a].1);
                let rest = a + 1..own.end;
                for (q, &(_, j)) in sorted[rest.clone()].iter().zip(&self.order[rest]) {
                    if (q - pi).norm_squared() <= r2 {
                        pairs.push((i, j));
                    }
                }
            }
            let (ci, cj, ck) = unpack(self.keys[c]);
            for (p, (di, dj, dk)) in ptr.iter_mut().zip(FORWARD) {
                let key = pack(ci + di, cj + dj, ck + dk);
                while *p < self.keys.len() && self.keys[*p] < key {
                    *p += 1;
                }
                if *p > 0 && self.keys[*p - 1] >= key {
                    *p = self.keys.partition_point(|&k| k < key);
                }
                if *p == self.keys.len() || self.keys[*p] != key {
                    continue;
                }
                let other = span(*p);
                for a in own.clone() {
                    let (pi, i) = (sorted[a], self.order[a].1);
                    for (q, &(_, j)) in sorted[other.clone()].iter().zip(&self.order[other.clone()])
                    {
                        if (q - pi).norm_squared() <= r2 {
                            pairs.push((i, j));
                        }
                    }
                }
            }
        }
        // Counting sort into the flat lists; each list starts with the point itself.
        let mut count = vec![1usize; n];
        for &(i, j) in &pairs {
            count[i as usize] += 1;
            count[j as usize] += 1;
        }
        let mut start = Vec::with_capacity(n + 1);
        let mut total = 0;
        for c in &count {
            start.push(total);
            total += c;
        }
        start.push(total);
        let mut flat = vec![0u32; total];
        let mut fill: Vec<usize> = start[..n].to_vec();
        for (i, f) in fill.iter_mut().enumerate() {
            flat[*f] = i as u32;
            *f += 1;
        }
        for &(i, j) in &pairs {
            flat[fill[i as usize]] = j;
            fill[i as usize] += 1;
            flat[fill[j as usize]] = i;
            fill[j as usize] += 1;
        }
        (flat, start)
    }
}

/// Connected components of the graph joining points within `tol` of each other (single
/// linkage, as Euclidean clustering): a label per point, the components numbered in the order of
/// their smallest index, and the number of components. For the small point sets of shape
/// analysis; segmentation's clustering has its own image-space fast path.
pub fn components(points: &[Point3<f64>], tol: f64) -> (Vec<u32>, usize) {
    let mut label = vec![u32::MAX; points.len()];
    if points.is_empty() {
        return (label, 0);
    }
    let grid = CellGrid::new(points, tol);
    let (mut next, mut stack, mut nb) = (0u32, Vec::new(), Vec::new());
    for s in 0..points.len() {
        if label[s] != u32::MAX {
            continue;
        }
        label[s] = next;
        stack.push(s);
        while let Some(i) = stack.pop() {
            grid.within(&points[i], &mut nb);
            for &j in &nb {
                if label[j] == u32::MAX {
                    label[j] = next;
                    stack.push(j);
                }
            }
        }
        next += 1;
    }
    (label, next as usize)
}

/// Sorts (cell key, point index) pairs as `sort_unstable` would (by key, then index), for keys
/// packed as three 21-bit fields (x, y, z from the high bits down: every grid in the workspace
/// packs them so). The fields' ranges in the data are small (a tabletop spans ~100 cells per
/// axis), so the keys are renumbered densely in the same order and sorted by an LSD radix sort of
/// 11-bit digits: two or three linear passes instead of n log n comparisons. Input whose keys span
/// more than 2³³ dense values falls back to `sort_unstable`.
pub fn sort_cell_keys(v: &mut Vec<(u64, u32)>) {
    const FIELD: u64 = (1 << 21) - 1;
    const DIGIT: u32 = 11;
    if v.len() < 512 {
        v.sort_unstable();
        return;
    }
    let fields = |k: u64| [k >> 42 & FIELD, k >> 21 & FIELD, k & FIELD];
    let (mut lo, mut hi) = ([FIELD; 3], [0u64; 3]);
    for &(k, _) in v.iter() {
        let f = fields(k);
        for a in 0..3 {
            lo[a] = lo[a].min(f[a]);
            hi[a] = hi[a].max(f[a]);
        }
    }
    let span = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1];
    let total = span[0] * span[1] * span[2];
    if total > 1 << 33 {
        v.sort_unstable();
        return;
    }
    // Dense rank of a key, in key order.
    let dense = |k: u64| {
        let f = fields(k);
        ((f[0] - lo[0]) * span[1] + (f[1] - lo[1])) * span[2] + (f[2] - lo[2])
    };
    let bits = 64 - (total - 1).leading_zeros();
    let passes = bits.div_ceil(DIGIT).max(1);
    // The input is in index order within equal keys only if it was in index order overall;
    // a stable sort keeps that, so sort by index first when it is not.
    if v.windows(2).any(|w| w[0].1 > w[1].1) {
        v.sort_unstable_by_key(|e| e.1);
    }
    let mut buf = vec![(0u64, 0u32); v.len()];
    let mut count = vec![0usize; 1 << DIGIT];
    for pass in 0..passes {
        let shift = pass * DIGIT;
        let digit = |k: u64| (dense(k) >> shift) as usize & ((1 << DIGIT) - 1);
        count.iter_mut().for_each(|c| *c = 0);
        for &(k, _) in v.iter() {
            count[digit(k)] += 1;
        }
        let mut sum = 0;
        for c in count.iter_mut() {
            let n = *c;
            *c = sum;
            sum += n;
        }
        for &e in v.iter() {
            let d = digit(e.0);
            buf[count[d]] = e;
            count[d] += 1;
        }
        std::mem::swap(v, &mut buf);
    }
}

/// The 13 neighbour-cell offsets after (0, 0, 0) in lexicographic order: with their mirror
/// images they are the 26 around a cell.
const FORWARD: [(i64, i64, i64); 13] = [
    (0, 0, 1),
    (0, 1, -1),
    (0, 1, 0),
    (0, 1, 1),
    (1, -1, -1),
    (1, -1, 0),
    (1, -1, 1),
    (1, 0, -1),
    (1, 0, 0),
    (1, 0, 1),
    (1, 1, -1),
    (1, 1, 0),
    (1, 1, 1),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components_join_points_within_the_tolerance() {
        let p: Vec<Point3<f64>> = [0.0, 0.009, 0.018, 0.05, 0.1, 0.109]
            .iter()
            .map(|&x| Point3::new(x, 0.0, 0.0))
            .collect();
        let (label, n) = components(&p, 0.01);
        assert_eq!(n, 3);
        assert_eq!(label, vec![0, 0, 0, 1, 2, 2]);
        assert_eq!(components(&[], 0.01), (vec![], 0));
    }
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn matches_brute_force(pts in proptest::collection::vec((-0.2f64..0.2, -0.2f64..0.2, -0.2f64..0.2), 1..300), r in 0.005f64..0.1) {
            let points: Vec<Point3<f64>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            let g = CellGrid::new(&points, r);
            let mut got = Vec::new();
            for q in points.iter().take(20) {
                g.within(q, &mut got);
                got.sort();
                let want: Vec<usize> = (0..points.len()).filter(|&i| (points[i] - q).norm_squared() <= r * r).collect();
                prop_assert_eq!(&got, &want);
                // The same neighbours as offsets, with their squared distances.
                let mut off = Offsets::default();
                g.offsets_within(q, &mut off);
                let mut as_points: Vec<(f64, f64, f64, f64)> = (0..off.len())
                    .map(|k| (q.x + off.x()[k], q.y + off.y()[k], q.z + off.z()[k], off.d2()[k]))
                    .collect();
                as_points.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
                let mut want_pts: Vec<(f64, f64, f64, f64)> = want
                    .iter()
                    .map(|&i| { let p = points[i]; (p.x, p.y, p.z, (p - q).norm_squared()) })
                    .collect();
                want_pts.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
                prop_assert_eq!(as_points.len(), want_pts.len());
                for (a, b) in as_points.iter().zip(&want_pts) {
                    prop_assert!((a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12 && (a.2 - b.2).abs() < 1e-12);
                    prop_assert_eq!(a.3, b.3);
                }
            }
        }

        #[test]
        fn cell_key_sort_matches_sort_unstable(cells in proptest::collection::vec((0u64..40, 0u64..300, 0u64..7, 0u32..5000), 0..3000),
                                              base in 0u64..((1 << 21) - 400), shuffle in any::<bool>()) {
            let pk = |x: u64, y: u64, z: u64| (x + base) << 42 | (y + base) << 21 | (z + base);
            let mut v: Vec<(u64, u32)> = cells.iter().enumerate().map(|(i, &(x, y, z, _))| (pk(x, y, z), i as u32)).collect();
            if shuffle {
                // Indices out of order too.
                for (e, &(_, _, _, j)) in v.iter_mut().zip(&cells) {
                    e.1 = j;
                }
            }
            let mut want = v.clone();
            want.sort_unstable();
            sort_cell_keys(&mut v);
            prop_assert_eq!(v, want);
        }

        #[test]
        fn neighbour_lists_match_brute_force(pts in proptest::collection::vec((-0.2f64..0.2, -0.2f64..0.2, -0.2f64..0.2), 1..300), r in 0.005f64..0.1) {
            let points: Vec<Point3<f64>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            let g = CellGrid::new(&points, r);
            let (flat, start) = g.neighbour_lists();
            prop_assert_eq!(start.len(), points.len() + 1);
            for (i, q) in points.iter().enumerate() {
                let mut got: Vec<usize> = flat[start[i]..start[i + 1]].iter().map(|&j| j as usize).collect();
                prop_assert_eq!(got[0], i);
                got.sort();
                let want: Vec<usize> = (0..points.len()).filter(|&j| (points[j] - q).norm_squared() <= r * r).collect();
                prop_assert_eq!(&got, &want);
            }
        }
    }
}
