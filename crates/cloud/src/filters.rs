//! Per-cluster filters: voxel grid, radius outlier removal and moving least squares, each with
//! PCL's semantics (noted per function) so results can be compared with PCL's classes.

use crate::geom::{exp_neg, sym3_eigen};
use crate::kdtree::KdTree;
use crate::lanes::{lane_sum, lanes, LANES};
use nalgebra::{Matrix3, Point3, Vector3};

/// The result of a voxel grid: one centroid per occupied voxel, and which voxel each input point
/// fell into.
#[derive(Debug, Clone)]
pub struct VoxelGrid {
    /// Voxel centroids, ordered by voxel key (deterministic).
    pub centroids: Vec<Point3<f64>>,
    /// Points per voxel.
    pub counts: Vec<u32>,
    /// For each input point, the index of its voxel in `centroids`.
    pub voxel_of: Vec<u32>,
}

/// PCL's `VoxelGrid`: cubic cells of side `leaf` anchored at the origin, one centroid per occupied
/// cell. `leaf <= 0` keeps every point as its own voxel.
pub fn voxel_grid(points: &[Point3<f64>], leaf: f64) -> VoxelGrid {
    if leaf.is_nan() || leaf <= 0.0 {
        return VoxelGrid {
            centroids: points.to_vec(),
            counts: vec![1; points.len()],
            voxel_of: (0..points.len() as u32).collect(),
        };
    }
    let key = |p: &Point3<f64>| -> u64 {
        let f =
            |v: f64| (crate::geom::floor_i64(v / leaf) + (1 << 20)).clamp(0, (1 << 21) - 1) as u64;
        f(p.x) << 42 | f(p.y) << 21 | f(p.z)
    };
    let mut order: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (key(p), i as u32))
        .collect();
    crate::grid::sort_cell_keys(&mut order);
    let mut centroids = Vec::new();
    let mut counts = Vec::new();
    let mut voxel_of = vec![0u32; points.len()];
    let mut i = 0;
    while i < order.len() {
        let k = order[i].0;
        let mut j = i;
        let mut sum = nalgebra::Vector3::zeros();
        while j < order.len() && order[j].0 == k {
            let idx = order[j].1 as usize;
            sum += points[idx].coords;
            voxel_of[idx] = centroids.len() as u32;
            j += 1;
        }
        centroids.push(Point3::from(sum / (j - i) as f64));
        counts.push((j - i) as u32);
        i = j;
    }
    VoxelGrid {
        centroids,
        counts,
        voxel_of,
    }
}

/// PCL's `RadiusOutlierRemoval`: a point is kept when at least `min_neighbors` *other* points lie
/// within `radius`. Returns a keep flag per point.
pub fn radius_outlier_keep(
    points: &[Point3<f64>],
    tree: &KdTree,
    radius: f64,
    min_neighbors: usize,
) -> Vec<bool> {
    points
        .iter()
        .map(|p| tree.count_within(p, radius).saturating_sub(1) >= min_neighbors)
        .collect()
}

/// Moving-least-squares parameters (PCL's `MovingLeastSquares` with `SIMPLE` projection, no
/// upsampling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlsParams {
    /// Search radius, metres (PCL: `setSearchRadius`).
    pub radius: f64,
    /// Polynomial order, 0–3 (PCL: `setPolynomialOrder`, default 2).
    pub order: usize,
    /// Gaussian weight parameter h² in exp(−d²/h²), m²; PCL's default is radius².
    pub sqr_gauss: f64,
}

impl MlsParams {
    /// PCL's defaults for a radius: order 2, h² = radius².
    pub fn new(radius: f64) -> Self {
        Self {
            radius,
            order: 2,
            sqr_gauss: radius * radius,
        }
    }
}

/// Smooths each point onto a local polynomial surface, as PCL's `MovingLeastSquares` does: an
/// unweighted local plane through the neighbours' mean, then a Gaussian-weighted least-squares
/// polynomial height field over it, evaluated at the point. Points with fewer than 3 neighbours
/// are dropped (`None`), as in PCL; with fewer neighbours than coefficients the point is projected
/// onto the plane.
pub fn mls_smooth(
    points: &[Point3<f64>],
    tree: &KdTree,
    params: &MlsParams,
) -> Vec<Option<Point3<f64>>> {
    let mut nb = Vec::new();
    let mut hood = Neighbourhood::default();
    points
        .iter()
        .map(|p| {
            tree.within(p, params.radius, &mut nb);
            hood.gather(points, p, nb.iter().copied());
            hood.mls(p, params).0
        })
        .collect()
}

/// The result of [`ror_then_mls`].
#[derive(Debug, Clone, Default)]
pub struct RorMls {
    /// Whether each input point survived outlier removal.
    pub keep: Vec<bool>,
    /// The smoothed kept points (those MLS drops omitted); the kept points themselves without MLS.
    pub smoothed: Vec<Point3<f64>>,
    /// The kept point (its rank among the kept points) each of `smoothed` comes from.
    pub smoothed_from: Vec<u32>,
    /// With MLS: for each kept point, the unit normal of its MLS neighbourhood (the smallest
    /// principal axis of the unweighted covariance of the kept points within the MLS radius, as
    /// PCL's `NormalEstimation` would give at that radius), unoriented; zero where there are
    /// fewer than 3 neighbours. Empty without MLS.
    pub normals: Vec<Vector3<f64>>,
}

/// Radius outlier removal then MLS, with one radius query per point (at the larger radius) shared
/// by both. Same result as [`radius_outlier_keep`] followed by [`mls_smooth`] over the kept
/// points, plus the normals of the MLS neighbourhoods (see [`RorMls`]).
pub fn ror_then_mls(
    points: &[Point3<f64>],
    ror_radius: f64,
    ror_min_neighbors: usize,
    mls: Option<&MlsParams>,
) -> RorMls {
    let r = mls.map_or(ror_radius, |m| m.radius.max(ror_radius));
    let grid = crate::grid::CellGrid::new(points, r);
    let r2 = ror_radius * ror_radius;
    // Neighbour lists, flat: point i's are flat[start[i]..start[i + 1]], itself included.
    let (flat, start) = grid.neighbour_lists();
    let keep: Vec<bool> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let close = if ror_radius >= r {
                start[i + 1] - start[i]
            } else {
                flat[start[i]..start[i + 1]]
                    .iter()
                    .filter(|&&j| (points[j as usize] - p).norm_squared() <= r2)
                    .count()
            };
            close.saturating_sub(1) >= ror_min_neighbors
        })
        .collect();
    let Some(m) = mls else {
        let kept: Vec<Point3<f64>> = points
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p)
            .collect();
        return RorMls {
            keep,
            smoothed_from: (0..kept.len() as u32).collect(),
            smoothed: kept,
            normals: Vec::new(),
        };
    };
    let m2 = m.radius * m.radius;
    let mut hood = Neighbourhood::default();
    let mut smoothed = Vec::with_capacity(points.len());
    let mut normals = Vec::with_capacity(points.len());
    let mut smoothed_from = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        if !keep[i] {
            continue;
        }
        hood.gather(
            points,
            p,
            flat[start[i]..start[i + 1]]
                .iter()
                .map(|&j| j as usize)
                .filter(|&j| keep[j] && (m.radius >= r || (points[j] - p).norm_squared() <= m2)),
        );
        let (q, n) = hood.mls(p, m);
        if let Some(q) = q {
            smoothed_from.push(normals.len() as u32);
            smoothed.push(q);
        }
        normals.push(n);
    }
    RorMls {
        keep,
        smoothed,
        smoothed_from,
        normals,
    }
}

/// One point's MLS neighbourhood, structure of arrays: the neighbours' offsets from the query
/// point, then (during the fit) their plane coordinates and weights. Reused from point to point.
#[derive(Debug, Default)]
struct Neighbourhood {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// Plane coordinates (u, v), height along the normal and Gaussian weight per neighbour.
    pu: Vec<f64>,
    pv: Vec<f64>,
    ph: Vec<f64>,
    w: Vec<f64>,
}

impl Neighbourhood {
    /// Takes the neighbours `nb` (indices into `points`, `p` itself included) as offsets from `p`.
    fn gather(&mut self, points: &[Point3<f64>], p: &Point3<f64>, nb: impl Iterator<Item = usize>) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        for j in nb {
            let d = points[j] - p;
            self.x.push(d.x);
            self.y.push(d.y);
            self.z.push(d.z);
        }
    }

    /// MLS of the query point from the gathered neighbourhood, and the neighbourhood's unit
    /// normal (zero with fewer than 3 neighbours).
    fn mls(&mut self, p: &Point3<f64>, params: &MlsParams) -> (Option<Point3<f64>>, Vector3<f64>) {
        let k = self.x.len();
        if k < 3 {
            return (None, Vector3::zeros());
        }
        let order = params.order.min(3);
        let ncoef = (order + 1) * (order + 2) / 2;
        // Unweighted mean and covariance, from the 9 first and second moments about p.
        let mut acc = [[0.0f64; LANES]; 9];
        let add = |acc: &mut [[f64; LANES]; 9], l: usize, x: f64, y: f64, z: f64| {
            acc[0][l] += x;
            acc[1][l] += y;
            acc[2][l] += z;
            acc[3][l] += x * x;
            acc[4][l] += x * y;
            acc[5][l] += x * z;
            acc[6][l] += y * y;
            acc[7][l] += y * z;
            acc[8][l] += z * z;
        };
        let (xs, xr) = lanes(&self.x);
        let (ys, yr) = lanes(&self.y[..k]);
        let (zs, zr) = lanes(&self.z[..k]);
        for ((x, y), z) in xs.zip(ys).zip(zs) {
            for l in 0..LANES {
                add(&mut acc, l, x[l], y[l], z[l]);
            }
        }
        for (l, ((x, y), z)) in xr.iter().zip(yr).zip(zr).enumerate() {
            add(&mut acc, l, *x, *y, *z);
        }
        let s = acc.map(|a| lane_sum(&a));
        let kf = k as f64;
        let m = Vector3::new(s[0], s[1], s[2]) / kf;
        let cov = Matrix3::new(s[3], s[4], s[5], s[4], s[6], s[7], s[5], s[7], s[8]) / kf
            - m * m.transpose();
        let e = sym3_eigen(&cov);
        let n = e.vectors.column(0).into_owned();
        let u = e.vectors.column(1).into_owned();
        let v = e.vectors.column(2).into_owned();
        let mean = p + m;
        // The query point's own plane coordinates: its offset from the mean is −m.
        let (u0, v0) = (-m.dot(&u), -m.dot(&v));
        if order == 0 || k < ncoef {
            return (Some(mean + u * u0 + v * v0), n);
        }
        self.project(&m, [&u, &v, &n], 1.0 / params.sqr_gauss);
        let height = match order {
            1 => self.height_fit::<1, 3>(u0, v0),
            2 => self.height_fit::<2, 5>(u0, v0),
            _ => self.height_fit::<3, 7>(u0, v0),
        };
        (Some(mean + u * u0 + v * v0 + n * height), n)
    }

    /// Each neighbour's plane coordinates, height and weight exp(−|d|²/h²), d its offset from
    /// the mean (PCL weighs by the distance to the mean, not to the query point).
    fn project(&mut self, m: &Vector3<f64>, [u, v, n]: [&Vector3<f64>; 3], inv_h2: f64) {
        let k = self.x.len();
        for b in [&mut self.pu, &mut self.pv, &mut self.ph, &mut self.w] {
            b.clear();
            b.resize(k, 0.0);
        }
        let (x, y, z) = (&self.x[..k], &self.y[..k], &self.z[..k]);
        let (pu, pv, ph, w) = (
            &mut self.pu[..k],
            &mut self.pv[..k],
            &mut self.ph[..k],
            &mut self.w[..k],
        );
        for i in 0..k {
            let (dx, dy, dz) = (x[i] - m.x, y[i] - m.y, z[i] - m.z);
            w[i] = exp_neg((dx * dx + dy * dy + dz * dz) * inv_h2);
            pu[i] = dx * u.x + dy * u.y + dz * u.z;
            pv[i] = dx * v.x + dy * v.y + dz * v.z;
            ph[i] = dx * n.x + dy * n.y + dz * n.z;
        }
    }

    /// The Gaussian-weighted least-squares polynomial height field of order `O` over the local
    /// plane, evaluated at (u0, v0). `M` = 2·O + 1.
    ///
    /// The normal equations of the monomials u^i v^j (i + j ≤ O) hold only the weighted moments
    /// Σ w u^a v^b with a + b ≤ 2·O (15 for order 2, against 21 matrix entries), and the
    /// right-hand side Σ w h u^i v^j: those are accumulated, one pass over the neighbours, and
    /// the matrix is assembled from them. The same system as PCL's, up to rounding order.
    #[allow(clippy::needless_range_loop)] // exponent-indexed loops over fixed small arrays
    fn height_fit<const O: usize, const M: usize>(&self, u0: f64, v0: f64) -> f64 {
        let mut mo = [[[0.0f64; LANES]; M]; M];
        let mut rh = [[[0.0f64; LANES]; M]; M];
        let add = |mo: &mut [[[f64; LANES]; M]; M],
                   rh: &mut [[[f64; LANES]; M]; M],
                   l: usize,
                   x: f64,
                   y: f64,
                   h: f64,
                   w: f64| {
            let mut yp = [1.0f64; M];
            for k in 1..M {
                yp[k] = yp[k - 1] * y;
            }
            let mut wa = w;
            let mut wh = w * h;
            for a in 0..M {
                for b in 0..M - a {
                    mo[a][b][l] += wa * yp[b];
                }
                if a <= O {
                    for b in 0..=O - a {
                        rh[a][b][l] += wh * yp[b];
                    }
                }
                wa *= x;
                wh *= x;
            }
        };
        let k = self.pu.len();
        let (us, ur) = lanes(&self.pu);
        let (vs, vr) = lanes(&self.pv[..k]);
        let (hs, hr) = lanes(&self.ph[..k]);
        let (ws, wr) = lanes(&self.w[..k]);
        for (((u, v), h), w) in us.zip(vs).zip(hs).zip(ws) {
            for l in 0..LANES {
                add(&mut mo, &mut rh, l, u[l], v[l], h[l], w[l]);
            }
        }
        for (l, (((u, v), h), w)) in ur.iter().zip(vr).zip(hr).zip(wr).enumerate() {
            add(&mut mo, &mut rh, l, *u, *v, *h, *w);
        }
        // Monomials in PCL's order: i (power of u) outer, j (power of v) inner.
        let mut ex = [(0usize, 0usize); 10];
        let mut k = 0;
        for i in 0..=O {
            for j in 0..=O - i {
                ex[k] = (i, j);
                k += 1;
            }
        }
        let ncoef = k;
        let mut a = [[0.0f64; 10]; 10];
        let mut rhs = [0.0f64; 10];
        for r in 0..ncoef {
            rhs[r] = lane_sum(&rh[ex[r].0][ex[r].1]);
            for c in 0..=r {
                a[r][c] = lane_sum(&mo[ex[r].0 + ex[c].0][ex[r].1 + ex[c].1]);
            }
        }
        let mut mono = [0.0f64; 10];
        solve_spd(&mut a, &mut rhs, ncoef).map_or(0.0, |coef| {
            monomials(u0, v0, O, &mut mono);
            mono[..ncoef]
                .iter()
                .zip(&coef[..ncoef])
                .map(|(m, c)| m * c)
                .sum::<f64>()
        })
    }
}

/// Solves the symmetric positive-definite system whose lower triangle is in `a` (n ≤ 10) by an
/// in-place Cholesky factorisation on the stack; `None` when it is not positive definite.
#[allow(clippy::needless_range_loop)] // index loops are the clearest form of Cholesky
fn solve_spd(a: &mut [[f64; 10]; 10], b: &mut [f64; 10], n: usize) -> Option<[f64; 10]> {
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d.is_nan() || d <= 1e-300 {
            return None;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            let mut v = a[i][j];
            for k in 0..j {
                v -= a[i][k] * a[j][k];
            }
            a[i][j] = v / d;
        }
    }
    let mut y = [0.0; 10];
    for i in 0..n {
        let mut v = b[i];
        for k in 0..i {
            v -= a[i][k] * y[k];
        }
        y[i] = v / a[i][i];
    }
    for i in (0..n).rev() {
        let mut v = y[i];
        for k in i + 1..n {
            v -= a[k][i] * y[k];
        }
        y[i] = v / a[i][i];
    }
    Some(y)
}

/// Monomials u^i v^j with i + j ≤ order, in PCL's order (i outer, j inner).
fn monomials(u: f64, v: f64, order: usize, out: &mut [f64]) {
    let mut k = 0;
    let mut ui = 1.0;
    for i in 0..=order {
        let mut vj = 1.0;
        for _ in 0..=(order - i) {
            out[k] = ui * vj;
            k += 1;
            vj *= v;
        }
        ui *= u;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxel_grid_centroids() {
        let pts = vec![
            Point3::new(0.001, 0.001, 0.0),
            Point3::new(0.003, 0.001, 0.0),
            Point3::new(0.012, 0.0, 0.0),
        ];
        let g = voxel_grid(&pts, 0.01);
        assert_eq!(g.centroids.len(), 2);
        assert_eq!(g.voxel_of, vec![0, 0, 1]);
        assert!((g.centroids[0].x - 0.002).abs() < 1e-12);
    }

    #[test]
    fn ror_drops_isolated_points() {
        let mut pts: Vec<Point3<f64>> = (0..100)
            .map(|i| Point3::new((i % 10) as f64 * 0.002, (i / 10) as f64 * 0.002, 0.0))
            .collect();
        pts.push(Point3::new(1.0, 1.0, 1.0));
        let t = KdTree::new(&pts);
        let keep = radius_outlier_keep(&pts, &t, 0.01, 5);
        assert!(keep[..100].iter().all(|&k| k));
        assert!(!keep[100]);
    }

    #[test]
    fn mls_flattens_noise_on_a_plane_and_keeps_a_sphere() {
        // Deterministic pseudo-noise on a plane z = 0.
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let n = ((i * 7919 + j * 104729) % 1000) as f64 / 1000.0 - 0.5;
                pts.push(Point3::new(i as f64 * 0.002, j as f64 * 0.002, n * 0.002));
            }
        }
        let t = KdTree::new(&pts);
        let s = mls_smooth(&pts, &t, &MlsParams::new(0.01));
        let rms_in = (pts.iter().map(|p| p.z * p.z).sum::<f64>() / pts.len() as f64).sqrt();
        let out: Vec<Point3<f64>> = s.into_iter().flatten().collect();
        let rms_out = (out.iter().map(|p| p.z * p.z).sum::<f64>() / out.len() as f64).sqrt();
        assert!(rms_out < rms_in / 3.0, "{rms_in} -> {rms_out}");
        // A sphere of radius 5 cm: MLS must not shrink it by more than 1 mm.
        let mut sp = Vec::new();
        for i in 0..30 {
            for j in 0..30 {
                let (th, ph) = (0.3 + i as f64 * 0.03, j as f64 * 0.05);
                sp.push(Point3::new(
                    0.05 * th.sin() * ph.cos(),
                    0.05 * th.sin() * ph.sin(),
                    0.05 * th.cos(),
                ));
            }
        }
        let t = KdTree::new(&sp);
        for q in mls_smooth(&sp, &t, &MlsParams::new(0.015))
            .into_iter()
            .flatten()
        {
            assert!((q.coords.norm() - 0.05).abs() < 1e-3, "{}", q.coords.norm());
        }
    }
}
