//! Euclidean cluster extraction (PCL's `EuclideanClusterExtraction`): connected components of the
//! graph joining points closer than a tolerance, kept when their size is in range.
//!
//! Two exact methods give the same clusters:
//! - [`ClusterMethod::KdTree`], PCL's algorithm: region growing with kiddo radius queries.
//! - [`ClusterMethod::Fast`]: union-find. For an organized cloud it first joins neighbouring
//!   pixels closer than the tolerance (an image-space search, linear time). It then completes the
//!   graph over a grid of cubic cells of side tol/√3: two points in one cell are always within
//!   the tolerance, and any two points within it lie in cells at most two apart along each axis,
//!   so testing cell pairs up to that offset (with early exit, skipping pairs already joined)
//!   yields exactly the components of the ε-graph.

use nalgebra::Point3;
use primgrasp_cloud::kdtree::KdTree;

/// Which clustering algorithm to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClusterMethod {
    /// PCL's region growing over a KD-tree (the reference).
    KdTree,
    /// Image-space union (organized input) completed on a cell grid; same clusters, faster.
    Fast,
}

/// Pixel coordinates of points in an organized cloud.
#[derive(Debug, Clone, Copy)]
pub struct Organized<'a> {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Row-major pixel index of each point.
    pub pixel: &'a [u32],
}

/// Clusters `points` with tolerance `tol`; returns index lists into `points`, largest first (ties
/// by smallest member), each sorted ascending, with sizes in `[min_size, max_size]`.
pub fn euclidean_clusters(
    points: &[Point3<f64>],
    tol: f64,
    min_size: usize,
    max_size: usize,
    method: ClusterMethod,
    organized: Option<Organized<'_>>,
) -> Vec<Vec<u32>> {
    let labels = match method {
        ClusterMethod::KdTree => kdtree_labels(points, tol),
        ClusterMethod::Fast => fast_labels(points, tol, organized),
    };
    collect(&labels, min_size, max_size)
}

fn collect(labels: &[u32], min_size: usize, max_size: usize) -> Vec<Vec<u32>> {
    let n_labels = labels.iter().map(|&l| l as usize + 1).max().unwrap_or(0);
    let mut groups: Vec<Vec<u32>> = vec![Vec::new(); n_labels];
    for (i, &l) in labels.iter().enumerate() {
        groups[l as usize].push(i as u32);
    }
    let mut out: Vec<Vec<u32>> = groups
        .into_iter()
        .filter(|g| g.len() >= min_size && g.len() <= max_size)
        .collect();
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    out
}

fn kdtree_labels(points: &[Point3<f64>], tol: f64) -> Vec<u32> {
    let tree = KdTree::new(points);
    let mut label = vec![u32::MAX; points.len()];
    let mut next = 0u32;
    let mut queue = Vec::new();
    let mut nb = Vec::new();
    for seed in 0..points.len() {
        if label[seed] != u32::MAX {
            continue;
        }
        label[seed] = next;
        queue.clear();
        queue.push(seed);
        while let Some(i) = queue.pop() {
            tree.within(&points[i], tol, &mut nb);
            for &j in &nb {
                if label[j] == u32::MAX {
                    label[j] = next;
                    queue.push(j);
                }
            }
        }
        next += 1;
    }
    label
}

/// Union-find with path halving and union by index (deterministic).
pub(crate) struct Dsu(Vec<u32>);

impl Dsu {
    pub(crate) fn new(n: usize) -> Self {
        Self((0..n as u32).collect())
    }
    #[inline]
    pub(crate) fn find(&mut self, mut x: u32) -> u32 {
        while self.0[x as usize] != x {
            let p = self.0[x as usize];
            self.0[x as usize] = self.0[p as usize];
            x = p;
        }
        x
    }
    #[inline]
    pub(crate) fn union(&mut self, a: u32, b: u32) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        self.0[hi as usize] = lo;
        true
    }
}

/// A grid cell: its key, integer coordinates and the range of its points in the sorted order.
type Cell = (u64, (i64, i64, i64), usize, usize);

fn fast_labels(points: &[Point3<f64>], tol: f64, organized: Option<Organized<'_>>) -> Vec<u32> {
    let n = points.len();
    let mut dsu = Dsu::new(n);
    let tol2 = tol * tol;
    let close = |a: usize, b: usize| (points[a] - points[b]).norm_squared() <= tol2;
    // 1. Image-space neighbours.
    if let Some(o) = organized {
        if o.pixel.windows(2).all(|w| w[0] < w[1]) {
            // Pixels ascending (as segment() gives them): the right neighbour is the next entry
            // if adjacent, and the row below is found by a pointer that only moves forward,
            // so no image-sized lookup table is built (and faulted in) per frame.
            let mut below = 0usize;
            for (i, &px) in o.pixel.iter().enumerate() {
                let (r, c) = (px as usize / o.width, px as usize % o.width);
                if c + 1 < o.width && o.pixel.get(i + 1) == Some(&(px + 1)) && close(i, i + 1) {
                    dsu.union(i as u32, i as u32 + 1);
                }
                if r + 1 >= o.height {
                    continue;
                }
                let first = (px as usize + o.width).saturating_sub(usize::from(c > 0)) as u32;
                while below < o.pixel.len() && o.pixel[below] < first {
                    below += 1;
                }
                let last = (px as usize + o.width + usize::from(c + 1 < o.width)) as u32;
                let mut j = below;
                while j < o.pixel.len() && o.pixel[j] <= last {
                    if close(i, j) {
                        dsu.union(i as u32, j as u32);
                    }
                    j += 1;
                }
            }
        } else {
            let mut at = vec![u32::MAX; o.width * o.height];
            for (i, &px) in o.pixel.iter().enumerate() {
                at[px as usize] = i as u32;
            }
            for (i, &px) in o.pixel.iter().enumerate() {
                let (r, c) = (px as usize / o.width, px as usize % o.width);
                let mut try_pixel = |rr: usize, cc: usize| {
                    let j = at[rr * o.width + cc];
                    if j != u32::MAX && close(i, j as usize) {
                        dsu.union(i as u32, j);
                    }
                };
                if c + 1 < o.width {
                    try_pixel(r, c + 1);
                }
                if r + 1 < o.height {
                    try_pixel(r + 1, c);
                    if c + 1 < o.width {
                        try_pixel(r + 1, c + 1);
                    }
                    if c > 0 {
                        try_pixel(r + 1, c - 1);
                    }
                }
            }
        }
    }
    // 2. Cells of side tol/√3: members of a cell are pairwise within tol.
    let cell = tol / 3f64.sqrt();
    const OFF: i64 = 1 << 20;
    let pack = |i: i64, j: i64, k: i64| -> u64 {
        let f = |v: i64| ((v + OFF).clamp(0, (1 << 21) - 1)) as u64;
        f(i) << 42 | f(j) << 21 | f(k)
    };
    let coords = |p: &Point3<f64>| {
        (
            primgrasp_cloud::geom::floor_i64(p.x / cell),
            primgrasp_cloud::geom::floor_i64(p.y / cell),
            primgrasp_cloud::geom::floor_i64(p.z / cell),
        )
    };
    let mut order: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (a, b, c) = coords(p);
            (pack(a, b, c), i as u32)
        })
        .collect();
    primgrasp_cloud::grid::sort_cell_keys(&mut order);
    // Distinct cells: key, integer coordinates, range in `order`.
    let mut cells: Vec<Cell> = Vec::new();
    let mut s = 0;
    while s < order.len() {
        let mut e = s;
        while e < order.len() && order[e].0 == order[s].0 {
            e += 1;
        }
        for k in s + 1..e {
            dsu.union(order[s].1, order[k].1);
        }
        cells.push((order[s].0, coords(&points[order[s].1 as usize]), s, e));
        s = e;
    }
    // 3. Cell pairs up to two apart along each axis, each unordered pair once: adjacent cells
    // first (they join almost everything), then the farther ones, which are mostly skipped as
    // already joined. The cells of one (x, y) column are consecutive keys, so one binary search
    // finds a column's run.
    let gap = |d: i64| (d.abs() - 1).max(0) as f64 * cell;
    for reach in [1i64, 2] {
        // One forward pointer per column offset: as `ci` walks the sorted cells, each offset's
        // first key ≥ `lo` only moves forward, so no binary search per cell (checked, and
        // searched for if ever not: clamped keys far from the origin).
        let mut ptr = [0usize; 15];
        for ci in 0..cells.len() {
            let (_, (x, y, z), s1, e1) = cells[ci];
            let mut slot = 0;
            for dx in 0..=reach {
                for dy in -reach..=reach {
                    if dx == 0 && dy < 0 {
                        continue;
                    }
                    let lo = pack(x + dx, y + dy, z - reach);
                    let hi = pack(x + dx, y + dy, z + reach);
                    let p = &mut ptr[slot];
                    slot += 1;
                    while *p < cells.len() && cells[*p].0 < lo {
                        *p += 1;
                    }
                    if *p > 0 && cells[*p - 1].0 >= lo {
                        *p = cells.partition_point(|c| c.0 < lo);
                    }
                    let mut cj = *p;
                    while cj < cells.len() && cells[cj].0 <= hi {
                        let (_, (_, _, z2), s2, e2) = cells[cj];
                        cj += 1;
                        let dz = z2 - z;
                        // Each unordered pair once (forward half-space), and in pass 2 only the
                        // offsets pass 1 did not cover.
                        if (dx, dy) == (0, 0) && dz <= 0 {
                            continue;
                        }
                        if reach == 2 && dx.abs() <= 1 && dy.abs() <= 1 && dz.abs() <= 1 {
                            continue;
                        }
                        if gap(dx).powi(2) + gap(dy).powi(2) + gap(dz).powi(2) > tol2 {
                            continue;
                        }
                        if dsu.find(order[s1].1) == dsu.find(order[s2].1) {
                            continue;
                        }
                        'outer: for a in &order[s1..e1] {
                            for b in &order[s2..e2] {
                                if close(a.1 as usize, b.1 as usize) {
                                    dsu.union(a.1, b.1);
                                    break 'outer;
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    // Dense labels in order of first appearance.
    let mut label = vec![u32::MAX; n];
    let mut map = vec![u32::MAX; n];
    let mut next = 0;
    for (i, l) in label.iter_mut().enumerate() {
        let r = dsu.find(i as u32) as usize;
        if map[r] == u32::MAX {
            map[r] = next;
            next += 1;
        }
        *l = map[r];
    }
    label
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Both methods give identical clusters on random blobs, with and without an image layout.
        #[test]
        fn fast_equals_kdtree(pts in proptest::collection::vec((0.0f64..0.3, 0.0f64..0.3, 0.0f64..0.05), 1..400),
                              tol in 0.005f64..0.05) {
            let points: Vec<Point3<f64>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            let a = euclidean_clusters(&points, tol, 1, usize::MAX, ClusterMethod::KdTree, None);
            let b = euclidean_clusters(&points, tol, 1, usize::MAX, ClusterMethod::Fast, None);
            prop_assert_eq!(&a, &b);
            // A fake 20-wide image: pixel i holds point i.
            let pixel: Vec<u32> = (0..points.len() as u32).collect();
            let o = Organized { width: 20, height: points.len().div_ceil(20), pixel: &pixel };
            let c = euclidean_clusters(&points, tol, 1, usize::MAX, ClusterMethod::Fast, Some(o));
            prop_assert_eq!(&a, &c);
            // Sparse ascending pixels (the forward-pointer path) and descending ones (the lookup
            // table path) in a 7-wide image: still the same clusters.
            let sparse: Vec<u32> = (0..points.len() as u32).map(|i| i * 3 + i % 2).collect();
            let h = (*sparse.last().unwrap_or(&0) as usize / 7) + 1;
            let o = Organized { width: 7, height: h, pixel: &sparse };
            let d = euclidean_clusters(&points, tol, 1, usize::MAX, ClusterMethod::Fast, Some(o));
            prop_assert_eq!(&a, &d);
            let desc: Vec<u32> = sparse.iter().rev().copied().collect();
            let o = Organized { width: 7, height: h, pixel: &desc };
            let e = euclidean_clusters(&points, tol, 1, usize::MAX, ClusterMethod::Fast, Some(o));
            prop_assert_eq!(&a, &e);
        }
    }

    #[test]
    fn two_separated_blobs() {
        let mut pts = Vec::new();
        for i in 0..200 {
            let f = i as f64 * 0.001;
            pts.push(Point3::new(f % 0.02, (f * 7.0) % 0.02, 0.0));
            pts.push(Point3::new(0.1 + f % 0.02, (f * 7.0) % 0.02, 0.0));
        }
        let c = euclidean_clusters(&pts, 0.02, 100, usize::MAX, ClusterMethod::Fast, None);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].len(), 200);
        assert!(c[0].iter().all(|&i| i % 2 == 0));
    }
}
