//! Primitive fits (paper §IV-B): a RANSAC hypothesis, then refinement: least squares for a
//! plane, Levenberg–Marquardt on geometric distance for a sphere and a cylinder. Every fit is
//! deterministic by seed and scored by MSAC (the mean of min(d², ε²)), which the fit-quality
//! classifier compares across models.

use nalgebra::{Point3, SMatrix, SVector, Vector3};
use primgrasp_cloud::geom::{any_perpendicular, Plane};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Fit parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitParams {
    /// Inlier distance ε, m (PCL reference: 0.005).
    pub distance: f64,
    /// Most RANSAC hypotheses; fewer are drawn once PCL's stopping rule (p = `probability` of
    /// having drawn one all-inlier sample, at the best inlier ratio so far) is met.
    pub iterations: usize,
    /// RANSAC's confidence (PCL: 0.99; 0.9999 here: on `eval primitives --runs 3`, 0.99 gives
    /// 96.5 % and 0.9999 gives 97.5 %, the sphere and cylinder fits needing the extra draws).
    pub probability: f64,
    /// Hypotheses are scored on at most this many points (the final score uses all).
    pub score_sample: usize,
    /// Largest sphere or cylinder radius accepted, m (PCL reference: 0.15).
    pub max_radius: f64,
    /// Seed.
    pub seed: u64,
}

impl Default for FitParams {
    fn default() -> Self {
        Self {
            distance: 0.004,
            iterations: 300,
            probability: 0.9999,
            score_sample: 1000,
            max_radius: 0.15,
            seed: 7,
        }
    }
}

/// A fitted sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre s_c.
    pub center: Point3<f64>,
    /// Radius s_r.
    pub radius: f64,
}

/// A fitted cylinder (infinite; `extent` gives its visible length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// A point on the axis, c_p.
    pub point: Point3<f64>,
    /// Unit axis, c_a.
    pub axis: Vector3<f64>,
    /// Radius, c_r.
    pub radius: f64,
}

/// A fit's quality over the points it was fitted to.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Score {
    /// Fraction of points within ε.
    pub inlier_ratio: f64,
    /// RMS distance of the inliers, m.
    pub rms: f64,
    /// MSAC cost: mean of min(d², ε²), m².
    pub msac: f64,
}

/// RANSAC bookkeeping: a fixed scoring subsample and PCL's adaptive iteration count.
struct Ransac {
    sample: Vec<usize>,
    needed: f64,
    min_iterations: usize,
}

impl Ransac {
    fn new(n: usize, params: &FitParams, rng: &mut Pcg64) -> Self {
        let sample = if n <= params.score_sample {
            (0..n).collect()
        } else {
            (0..params.score_sample)
                .map(|_| rng.random_range(0..n))
                .collect()
        };
        Self {
            sample,
            needed: params.iterations as f64,
            min_iterations: 20,
        }
    }
    /// Updates the iteration count from a new best inlier ratio `w` for a model of `m` points.
    fn improved(&mut self, w: f64, m: i32, params: &FitParams) {
        let miss = (1.0 - w.powi(m)).clamp(f64::EPSILON, 1.0 - f64::EPSILON);
        self.needed = ((1.0 - params.probability).ln() / miss.ln()).min(params.iterations as f64);
    }
    fn done(&self, it: usize) -> bool {
        it >= self.min_iterations && it as f64 >= self.needed
    }
}

fn score(dist: impl Iterator<Item = f64>, eps: f64) -> Score {
    let Some((s, _)) = score_within(dist, eps, f64::INFINITY) else {
        unreachable!("no sum exceeds an infinite bound")
    };
    s
}

/// [`score`], and the sum of min(d², ε²) it divides, unless that sum exceeds `bound` part way:
/// then `None`, as soon as it does. A RANSAC hypothesis whose partial sum already exceeds the
/// best one's cannot beat it (the terms are non-negative, so the sum only grows), and stops
/// there; one that is scored in full gets exactly [`score`]'s figures.
fn score_within(dist: impl Iterator<Item = f64>, eps: f64, bound: f64) -> Option<(Score, f64)> {
    let (mut n, mut k, mut s2, mut m) = (0usize, 0usize, 0.0, 0.0);
    for d in dist {
        n += 1;
        let d2 = d * d;
        if d.abs() <= eps {
            k += 1;
            s2 += d2;
        }
        m += d2.min(eps * eps);
        if m > bound {
            return None;
        }
    }
    if n == 0 {
        return Some((
            Score {
                inlier_ratio: 0.0,
                rms: f64::INFINITY,
                msac: f64::INFINITY,
            },
            m,
        ));
    }
    Some((
        Score {
            inlier_ratio: k as f64 / n as f64,
            rms: if k > 0 {
                (s2 / k as f64).sqrt()
            } else {
                f64::INFINITY
            },
            msac: m / n as f64,
        },
        m,
    ))
}

/// A RANSAC cylinder hypothesis's [`finite_cylinder_score`] without lids, over the scoring
/// sample, bounded as [`score_within`]: each point's radial distance and position along the
/// axis are computed once, into `scratch`, for both the side's extent and the distances
/// ([`capped_distance`], as the full score's, so the same figures).
fn hypothesis_cylinder_score(
    sample: &[Point3<f64>],
    c: &Cylinder,
    eps: f64,
    bound: f64,
    scratch: &mut Vec<(f64, f64)>,
) -> Option<(Score, f64)> {
    scratch.clear();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in sample {
        let d = c.distance(p);
        let t = c.along(p);
        if d.abs() <= eps {
            lo = lo.min(t);
            hi = hi.max(t);
        }
        scratch.push((d, t));
    }
    if lo > hi {
        return score_within(std::iter::empty(), eps, bound);
    }
    score_within(
        sample
            .iter()
            .zip(scratch.iter())
            .map(|(p, &(d, t))| capped_distance(c, lo, hi, [None, None], p, d, t)),
        eps,
        bound,
    )
}

impl Sphere {
    /// Signed distance of `p` from the surface.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        (p - self.center).norm() - self.radius
    }
    /// The sphere through four points, if they are not coplanar.
    pub fn from_four(p: [&Point3<f64>; 4]) -> Option<Self> {
        // |x|² + D x + E y + F z + G = 0, linear in (D, E, F, G).
        let mut a = SMatrix::<f64, 4, 4>::zeros();
        let mut b = SVector::<f64, 4>::zeros();
        for (i, q) in p.iter().enumerate() {
            a[(i, 0)] = q.x;
            a[(i, 1)] = q.y;
            a[(i, 2)] = q.z;
            a[(i, 3)] = 1.0;
            b[i] = -q.coords.norm_squared();
        }
        let s = a.lu().solve(&b)?;
        let c = Point3::new(-s[0] / 2.0, -s[1] / 2.0, -s[2] / 2.0);
        let r2 = c.coords.norm_squared() - s[3];
        (r2 > 0.0 && r2.is_finite()).then(|| Sphere {
            center: c,
            radius: r2.sqrt(),
        })
    }
}

impl Cylinder {
    /// Radial distance of `p` from the axis minus the radius.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        let v = p - self.point;
        (v - self.axis * v.dot(&self.axis)).norm() - self.radius
    }
    /// Position of `p` along the axis.
    pub fn along(&self, p: &Point3<f64>) -> f64 {
        (p - self.point).dot(&self.axis)
    }
    /// The cylinder with axis `axis` (unit) whose circle passes through the three points'
    /// projections onto the plane across the axis.
    pub fn from_three_across(
        a: &Point3<f64>,
        b: &Point3<f64>,
        c: &Point3<f64>,
        axis: &Vector3<f64>,
    ) -> Option<Self> {
        let u = any_perpendicular(axis);
        let v = axis.cross(&u);
        let q = |p: &Point3<f64>| (p.coords.dot(&u), p.coords.dot(&v));
        let ((ax, ay), (bx, by), (cx, cy)) = (q(a), q(b), q(c));
        let d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by));
        if d.abs() < 1e-12 {
            return None;
        }
        let (a2, b2, c2) = (ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy);
        let ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d;
        let uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d;
        let r = ((ax - ux).powi(2) + (ay - uy).powi(2)).sqrt();
        let centre = u * ux + v * uy + axis * a.coords.dot(axis);
        Some(Cylinder {
            point: Point3::from(centre),
            axis: *axis,
            radius: r,
        })
    }

    /// The cylinder through two points with their surface normals (PCL's hypothesis): the axis
    /// is n1 × n2, the centre where the two normal lines meet in the plane across the axis.
    pub fn from_two(
        p1: &Point3<f64>,
        n1: &Vector3<f64>,
        p2: &Point3<f64>,
        n2: &Vector3<f64>,
    ) -> Option<Self> {
        let a = n1.cross(n2);
        let l = a.norm();
        if l < 1e-3 {
            return None;
        }
        let a = a / l;
        // In the plane across the axis: p1 + t n1' = p2 + s n2' (n' = n projected).
        let u = any_perpendicular(&a);
        let v = a.cross(&u);
        let to2 = |x: &Vector3<f64>| nalgebra::Vector2::new(x.dot(&u), x.dot(&v));
        let (q1, q2, m1, m2) = (to2(&p1.coords), to2(&p2.coords), to2(n1), to2(n2));
        let det = m1.x * -m2.y - m1.y * -m2.x;
        if det.abs() < 1e-9 {
            return None;
        }
        let d = q2 - q1;
        let t = (d.x * -m2.y - d.y * -m2.x) / det;
        let c2 = q1 + m1 * t;
        let r = (q1 - c2).norm();
        let centre = u * c2.x + v * c2.y + a * p1.coords.dot(&a);
        Some(Cylinder {
            point: Point3::from(centre),
            axis: a,
            radius: r,
        })
    }
}

/// Sphere by RANSAC (four points) then Levenberg–Marquardt on its inliers.
pub fn fit_sphere(points: &[Point3<f64>], params: &FitParams) -> Option<(Sphere, Score)> {
    if points.len() < 4 {
        return None;
    }
    let mut rng = Pcg64::seed_from_u64(params.seed);
    let n = points.len();
    let mut best: Option<(Sphere, f64)> = None;
    let mut rs = Ransac::new(n, params, &mut rng);
    let sample: Vec<Point3<f64>> = rs.sample.iter().map(|&k| points[k]).collect();
    // The best hypothesis's sum of min(d², ε²), which a later one must stay under.
    let mut bound = f64::INFINITY;
    for it in 0..params.iterations {
        if rs.done(it) {
            break;
        }
        let i: [usize; 4] = [
            rng.random_range(0..n),
            rng.random_range(0..n),
            rng.random_range(0..n),
            rng.random_range(0..n),
        ];
        let Some(s) =
            Sphere::from_four([&points[i[0]], &points[i[1]], &points[i[2]], &points[i[3]]])
        else {
            continue;
        };
        if s.radius > params.max_radius {
            continue;
        }
        let Some((sc, sum)) =
            score_within(sample.iter().map(|p| s.distance(p)), params.distance, bound)
        else {
            continue;
        };
        if best.is_none_or(|b| sc.msac < b.1) {
            best = Some((s, sc.msac));
            bound = sum;
            rs.improved(sc.inlier_ratio, 4, params);
        }
    }
    let (mut s, _) = best?;
    // LM over (cx, cy, cz, r) on the points within 3ε.
    let inl: Vec<&Point3<f64>> = points
        .iter()
        .filter(|p| s.distance(p).abs() <= 3.0 * params.distance)
        .collect();
    let mut x = SVector::<f64, 4>::new(s.center.x, s.center.y, s.center.z, s.radius);
    lm(&mut x, 30, |x, jtj, jtr| {
        let c = Vector3::new(x[0], x[1], x[2]);
        let mut cost = 0.0;
        for p in &inl {
            let d = p.coords - c;
            let l = d.norm().max(1e-12);
            let r = l - x[3];
            let j = SVector::<f64, 4>::new(-d.x / l, -d.y / l, -d.z / l, -1.0);
            *jtj += j * j.transpose();
            *jtr += j * r;
            cost += r * r;
        }
        cost
    });
    s = Sphere {
        center: Point3::new(x[0], x[1], x[2]),
        radius: x[3].abs(),
    };
    let sc = score(points.iter().map(|p| s.distance(p)), params.distance);
    Some((s, sc))
}

/// Cylinder by RANSAC then Levenberg–Marquardt on its inliers. Hypotheses come from two
/// points with their normals (PCL's), and, when `up` is given, every other one from three
/// points' circle across `up` (an upright cylinder, the common case on a table, whose side
/// may show only a thin band under a wide flat top).
pub fn fit_cylinder(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    up: Option<&Vector3<f64>>,
    params: &FitParams,
) -> Option<(Cylinder, Score)> {
    if points.len() < 6 || normals.len() != points.len() {
        return None;
    }
    let mut rng = Pcg64::seed_from_u64(params.seed ^ 0x9e37);
    let n = points.len();
    let mut best: Option<(Cylinder, f64)> = None;
    let mut rs = Ransac::new(n, params, &mut rng);
    // Candidates for an upright side: points whose normal is within 30° of horizontal.
    let side: Vec<usize> = match up {
        Some(u) => (0..n)
            .filter(|&k| normals[k].dot(u).abs() < 0.5 && normals[k].norm() > 0.5)
            .collect(),
        None => Vec::new(),
    };
    let sample: Vec<Point3<f64>> = rs.sample.iter().map(|&k| points[k]).collect();
    // The best hypothesis's sum of min(d², ε²), which a later one must stay under.
    let mut bound = f64::INFINITY;
    let mut scratch = Vec::with_capacity(sample.len());
    for it in 0..params.iterations {
        if rs.done(it) {
            break;
        }
        let (i, j) = (rng.random_range(0..n), rng.random_range(0..n));
        let hyp = match up {
            Some(u) if it % 2 == 1 && side.len() >= 3 => {
                let m = side.len();
                let (a, b, c) = (
                    side[rng.random_range(0..m)],
                    side[rng.random_range(0..m)],
                    side[rng.random_range(0..m)],
                );
                Cylinder::from_three_across(&points[a], &points[b], &points[c], u)
            }
            _ => Cylinder::from_two(&points[i], &normals[i], &points[j], &normals[j]),
        };
        let Some(c) = hyp else {
            continue;
        };
        if c.radius > params.max_radius || c.radius < 0.003 {
            continue;
        }
        // Ranked as a finite cylinder, caps included: a wide, short can shows mostly its top.
        let Some((sc, sum)) =
            hypothesis_cylinder_score(&sample, &c, params.distance, bound, &mut scratch)
        else {
            continue;
        };
        if best.is_none_or(|b| sc.msac < b.1) {
            best = Some((c, sc.msac));
            bound = sum;
            rs.improved(sc.inlier_ratio, 2, params);
        }
    }
    let (c, _) = best?;
    let c = refine_cylinder(points, &c, params);
    let sc = score(points.iter().map(|p| c.distance(p)), params.distance);
    Some((c, sc))
}

/// An upright cylinder (axis `up`) by RANSAC: circles through three points whose normals are
/// within 30° of horizontal ([`Cylinder::from_three_across`]), ranked as finite cylinders with
/// their caps; then a least-squares circle (Kåsa's) through the inliers' projections. The
/// resting-pose prior of [`crate::classify`]: a cylinder standing on a table is upright.
pub fn fit_upright_cylinder(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    up: &Vector3<f64>,
    params: &FitParams,
) -> Option<(Cylinder, Score)> {
    if points.len() < 6 || normals.len() != points.len() {
        return None;
    }
    let up = up.try_normalize(1e-12)?;
    let mut rng = Pcg64::seed_from_u64(params.seed ^ 0x5eed_u64);
    let side: Vec<usize> = (0..points.len())
        .filter(|&k| normals[k].dot(&up).abs() < 0.5 && normals[k].norm() > 0.5)
        .collect();
    if side.len() < 3 {
        return None;
    }
    let mut rs = Ransac::new(points.len(), params, &mut rng);
    let sample: Vec<Point3<f64>> = rs.sample.iter().map(|&k| points[k]).collect();
    // The best hypothesis's sum of min(d², ε²), which a later one must stay under.
    let mut bound = f64::INFINITY;
    let mut scratch = Vec::with_capacity(sample.len());
    let mut best: Option<(Cylinder, f64)> = None;
    let m = side.len();
    for it in 0..params.iterations {
        if rs.done(it) {
            break;
        }
        let [a, b, c] = [0; 3].map(|_| points[side[rng.random_range(0..m)]]);
        let Some(cyl) = Cylinder::from_three_across(&a, &b, &c, &up) else {
            continue;
        };
        if cyl.radius > params.max_radius || cyl.radius < 0.003 {
            continue;
        }
        let Some((sc, sum)) =
            hypothesis_cylinder_score(&sample, &cyl, params.distance, bound, &mut scratch)
        else {
            continue;
        };
        if best.is_none_or(|b| sc.msac < b.1) {
            best = Some((cyl, sc.msac));
            bound = sum;
            rs.improved(sc.inlier_ratio, 3, params);
        }
    }
    let (mut c, _) = best?;
    // Kåsa: x² + y² = 2 a x + 2 b y + k over the inliers' projections across the axis.
    let u = any_perpendicular(&up);
    let v = up.cross(&u);
    let inl: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| c.distance(p).abs() <= 1.5 * params.distance)
        .map(|p| (p.coords.dot(&u), p.coords.dot(&v)))
        .collect();
    if inl.len() >= 6 {
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut atb = Vector3::<f64>::zeros();
        for &(x, y) in &inl {
            let row = Vector3::new(2.0 * x, 2.0 * y, 1.0);
            ata += row * row.transpose();
            atb += row * (x * x + y * y);
        }
        if let Some(sol) = ata.lu().solve(&atb) {
            let r2 = sol.z + sol.x * sol.x + sol.y * sol.y;
            if r2 > 0.0 && r2.sqrt() <= params.max_radius {
                let along = c.point.coords.dot(&up);
                c = Cylinder {
                    point: Point3::from(u * sol.x + v * sol.y + up * along),
                    axis: up,
                    radius: r2.sqrt(),
                };
            }
        }
    }
    let sc = score(points.iter().map(|p| c.distance(p)), params.distance);
    Some((c, sc))
}

/// The cylinder lying on `plane` that best fits `points` near `free` (a free fit of a cylinder
/// lying on it): its axis is `free`'s levelled parallel to the plane, and it touches the plane,
/// so that its axis stands one radius above it. Two parameters are left, the axis's offset
/// across and the radius, fitted by Gauss–Newton on the geometric distance of the points within
/// `band` of the current cylinder (the band taken again each step), from `free`'s offset and a
/// radius halfway between `free`'s and its axis's height. The resting-pose prior of a lying
/// cylinder: a can on its side shows its upper half, and a free fit to that arc can come out
/// narrow and high (the axis 3.8 cm over the table, the radius 2.6 cm, on a 3.3 cm can). `None`
/// when the axis is along the plane's normal, fewer than 6 points or half `free`'s lie in the
/// band, or the radius leaves (0, 2 × `free`'s].
pub fn fit_lying_cylinder(
    points: &[Point3<f64>],
    free: &Cylinder,
    plane: &Plane,
    band: f64,
) -> Option<Cylinder> {
    // The plane's normal toward the cylinder.
    let (n, d) = if plane.signed_distance(&free.point) >= 0.0 {
        (plane.normal, plane.d)
    } else {
        (-plane.normal, -plane.d)
    };
    let axis = (free.axis - n * free.axis.dot(&n)).try_normalize(1e-6)?;
    let across = axis.cross(&n);
    let height = |p: &Point3<f64>| n.dot(&p.coords) + d;
    let foot = free.point - n * height(&free.point);
    // Each point across the axis: (offset across, height over the plane).
    let section: Vec<(f64, f64)> = points
        .iter()
        .map(|p| ((p - foot).dot(&across), height(p)))
        .collect();
    let near = |sc: f64, r: f64| {
        section
            .iter()
            .filter(move |&&(s, h)| (((s - sc).powi(2) + (h - r).powi(2)).sqrt() - r).abs() <= band)
    };
    let free_count = points
        .iter()
        .filter(|p| free.distance(p).abs() <= band)
        .count();
    let (mut sc, mut r) = (0.0, 0.5 * (free.radius + height(&free.point)));
    for _ in 0..30 {
        // Residual f = √((s − sc)² + (h − r)²) − r; ∂f/∂sc = −(s − sc)/ρ, ∂f/∂r = −(h − r)/ρ − 1.
        let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(s, h) in near(sc, r) {
            let rho = ((s - sc).powi(2) + (h - r).powi(2)).sqrt().max(1e-12);
            let (js, jr) = (-(s - sc) / rho, -(h - r) / rho - 1.0);
            let f = rho - r;
            a11 += js * js;
            a12 += js * jr;
            a22 += jr * jr;
            b1 -= js * f;
            b2 -= jr * f;
        }
        let det = a11 * a22 - a12 * a12;
        if det.abs() < 1e-18 {
            return None;
        }
        let (ds, dr) = ((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det);
        sc += ds;
        r += dr;
        if !(r > 0.0 && r <= 2.0 * free.radius) {
            return None;
        }
        if ds.abs().max(dr.abs()) < 1e-7 {
            break;
        }
    }
    let count = near(sc, r).count();
    (count >= 6 && 2 * count >= free_count).then(|| Cylinder {
        point: foot + across * sc + n * r,
        axis,
        radius: r,
    })
}

/// Levenberg–Marquardt on the geometric distance of the points within 3ε of `c`, over
/// (point, axis, radius); the axis is renormalised and the point moved to the foot of the
/// points' centroid after each step (the two gauge freedoms).
pub fn refine_cylinder(points: &[Point3<f64>], c: &Cylinder, params: &FitParams) -> Cylinder {
    let inl: Vec<&Point3<f64>> = points
        .iter()
        .filter(|p| c.distance(p).abs() <= 1.5 * params.distance)
        .collect();
    if inl.len() < 6 {
        return *c;
    }
    let mut x = SVector::<f64, 7>::from_column_slice(&[
        c.point.x, c.point.y, c.point.z, c.axis.x, c.axis.y, c.axis.z, c.radius,
    ]);
    lm(&mut x, 30, |x, jtj, jtr| {
        let p0 = Vector3::new(x[0], x[1], x[2]);
        let d = Vector3::new(x[3], x[4], x[5]).normalize();
        let mut cost = 0.0;
        for p in &inl {
            let v = p.coords - p0;
            let t = v.dot(&d);
            let w = v - d * t;
            let l = w.norm().max(1e-12);
            let r = l - x[6];
            let g = w / l;
            let dd = -g * t;
            let j =
                SVector::<f64, 7>::from_column_slice(&[-g.x, -g.y, -g.z, dd.x, dd.y, dd.z, -1.0]);
            *jtj += j * j.transpose();
            *jtr += j * r;
            cost += r * r;
        }
        cost
    });
    let axis = Vector3::new(x[3], x[4], x[5]).normalize();
    let p0 = Vector3::new(x[0], x[1], x[2]);
    let mean = inl.iter().map(|p| p.coords).sum::<Vector3<f64>>() / inl.len() as f64;
    let foot = p0 + axis * (mean - p0).dot(&axis);
    Cylinder {
        point: Point3::from(foot),
        axis,
        radius: x[6].abs(),
    }
}

/// A small dense Levenberg–Marquardt: `eval(x, JᵀJ, Jᵀr)` accumulates the normal equations and
/// returns the cost Σr²; steps that lower the cost are taken and λ shrinks, others grow λ.
fn lm<const N: usize>(
    x: &mut SVector<f64, N>,
    iters: usize,
    mut eval: impl FnMut(&SVector<f64, N>, &mut SMatrix<f64, N, N>, &mut SVector<f64, N>) -> f64,
) {
    let mut lambda = 1e-3;
    let (mut jtj, mut jtr) = (SMatrix::<f64, N, N>::zeros(), SVector::<f64, N>::zeros());
    let mut cost = eval(x, &mut jtj, &mut jtr);
    for _ in 0..iters {
        let mut a = jtj;
        for i in 0..N {
            a[(i, i)] += lambda * (jtj[(i, i)] + 1e-12);
        }
        let Some(step) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
            break;
        };
        let cand = *x + step;
        let (mut j2, mut r2) = (SMatrix::<f64, N, N>::zeros(), SVector::<f64, N>::zeros());
        let c2 = eval(&cand, &mut j2, &mut r2);
        if c2 < cost {
            let done = (cost - c2) < 1e-12 * cost.max(1e-30);
            *x = cand;
            cost = c2;
            jtj = j2;
            jtr = r2;
            lambda = (lambda * 0.3).max(1e-9);
            if done {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e8 {
                break;
            }
        }
    }
}

/// A plane of a box decomposition.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanePatch {
    /// The plane (normal toward the camera side is not guaranteed).
    pub plane: Plane,
    /// Centroid p_c of its inliers.
    pub centroid: Point3<f64>,
    /// Indices of its inliers in the input.
    pub inliers: Vec<u32>,
}

/// Peels planes off by RANSAC + least squares until fewer than `rho` of the points remain (paper:
/// ρ = 10 %) or a plane would take fewer than `min_points`, at most `max_planes` planes.
pub fn peel_planes(
    points: &[Point3<f64>],
    rho: f64,
    min_points: usize,
    max_planes: usize,
    params: &FitParams,
) -> Vec<PlanePatch> {
    let mut rng = Pcg64::seed_from_u64(params.seed ^ 0x51ab);
    let mut left: Vec<u32> = (0..points.len() as u32).collect();
    let stop = (rho * points.len() as f64).ceil() as usize;
    let mut out = Vec::new();
    while left.len() > stop.max(3) && out.len() < max_planes {
        let n = left.len();
        let mut best: Option<(Plane, usize)> = None;
        let mut rs = Ransac::new(n, params, &mut rng);
        // The scoring sample's points, contiguous: each hypothesis streams through them.
        let sample: Vec<Point3<f64>> = rs
            .sample
            .iter()
            .map(|&j| points[left[j] as usize])
            .collect();
        for it in 0..params.iterations {
            if rs.done(it) {
                break;
            }
            let (a, b, c) = (
                left[rng.random_range(0..n)],
                left[rng.random_range(0..n)],
                left[rng.random_range(0..n)],
            );
            let Some(pl) = Plane::from_points(
                &points[a as usize],
                &points[b as usize],
                &points[c as usize],
            ) else {
                continue;
            };
            // Counted until even every point left could not beat the best count.
            let need = best.as_ref().map_or(0, |b| b.1 + 1);
            let k = primgrasp_cloud::geom::count_reaching(&sample, need, |p| {
                pl.signed_distance(p).abs() <= params.distance
            });
            if best.as_ref().is_none_or(|b| k > b.1) {
                rs.improved(k as f64 / rs.sample.len() as f64, 3, params);
                best = Some((pl, k));
            }
        }
        let Some((mut pl, _)) = best else { break };
        let mut inl: Vec<u32> = left
            .iter()
            .copied()
            .filter(|&i| pl.signed_distance(&points[i as usize]).abs() <= params.distance)
            .collect();
        if let Some((refit, _)) = Plane::fit(inl.iter().map(|&i| &points[i as usize])) {
            let again: Vec<u32> = left
                .iter()
                .copied()
                .filter(|&i| refit.signed_distance(&points[i as usize]).abs() <= params.distance)
                .collect();
            if again.len() >= inl.len() {
                pl = refit;
                inl = again;
            }
        }
        if inl.len() < min_points {
            break;
        }
        // Faces of a box meet at right angles: a plane that is neither perpendicular nor
        // parallel (within 15°) to those found is not a face.
        let (sin15, cos15) = (15f64.to_radians().sin(), 15f64.to_radians().cos());
        if out.iter().any(|q: &PlanePatch| {
            let c = q.plane.normal.dot(&pl.normal).abs();
            c > sin15 && c < cos15
        }) {
            break;
        }
        // `inl` is a subsequence of `left` (both ascending): one merge removes it.
        let mut next = inl.iter().peekable();
        left.retain(|i| {
            if next.peek() == Some(&i) {
                next.next();
                false
            } else {
                true
            }
        });
        let centroid = Point3::from(
            inl.iter()
                .map(|&i| points[i as usize].coords)
                .sum::<Vector3<f64>>()
                / inl.len() as f64,
        );
        out.push(PlanePatch {
            plane: pl,
            centroid,
            inliers: inl,
        });
    }
    out
}

/// The distance from `p` to the surface of the finite cylinder `c` whose axial extent is
/// [`lo`, `hi`] (side and both caps).
pub fn finite_cylinder_distance(c: &Cylinder, lo: f64, hi: f64, p: &Point3<f64>) -> f64 {
    lidded_cylinder_distance(c, lo, hi, [None, None], p)
}

/// [`finite_cylinder_distance`], with either cap replaced by a lid plane where one is given.
fn lidded_cylinder_distance(
    c: &Cylinder,
    lo: f64,
    hi: f64,
    lids: [Option<Plane>; 2],
    p: &Point3<f64>,
) -> f64 {
    capped_distance(c, lo, hi, lids, p, c.distance(p), c.along(p))
}

/// [`lidded_cylinder_distance`] of `p` from its radial distance `d` ([`Cylinder::distance`])
/// and position `t` along the axis ([`Cylinder::along`]), given: a RANSAC hypothesis computes
/// them once for both its passes.
fn capped_distance(
    c: &Cylinder,
    lo: f64,
    hi: f64,
    lids: [Option<Plane>; 2],
    p: &Point3<f64>,
    d: f64,
    t: f64,
) -> f64 {
    let radial = d + c.radius;
    let side = if t >= lo && t <= hi {
        (radial - c.radius).abs()
    } else {
        f64::INFINITY
    };
    let cap = |z: f64, lid: Option<Plane>| {
        let off = lid.map_or(t - z, |l| l.signed_distance(p)).abs();
        if radial <= c.radius {
            off
        } else {
            // Not `hypot`: libm's is several times slower, and its guard against overflow is
            // of no use at tabletop distances.
            let e = radial - c.radius;
            (off * off + e * e).sqrt()
        }
    };
    side.min(cap(lo, lids[0])).min(cap(hi, lids[1]))
}

/// MSAC score of a cylinder with its caps: the caps sit at the extremes of the side inliers'
/// projections onto the axis. With `lids`, each cap is instead the plane fitted to the points
/// inside the radius within 2ε of that extreme ([`lid_plane`]) where there is one.
pub fn finite_cylinder_score(
    points: &[Point3<f64>],
    c: &Cylinder,
    eps: f64,
    lids: bool,
) -> (Score, f64, f64) {
    let Some((lo, hi)) = side_extent(points, c, eps) else {
        return (score(std::iter::empty(), eps), 0.0, 0.0);
    };
    let caps = Caps::new(points, c, lo, hi, eps, lids);
    (
        score(points.iter().map(|p| caps.distance(c, p)), eps),
        lo,
        hi,
    )
}

/// The extent along the axis of `c`'s side inliers (within `eps` of its surface); `None`
/// without any.
fn side_extent(points: &[Point3<f64>], c: &Cylinder, eps: f64) -> Option<(f64, f64)> {
    let (lo, hi) = points
        .iter()
        .filter(|p| c.distance(p).abs() <= eps)
        .map(|p| c.along(p))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
            (a.0.min(v), a.1.max(v))
        });
    (lo <= hi).then_some((lo, hi))
}

/// A finite cylinder's caps: its axial extent and the lid planes where there are lids.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Caps {
    /// Lower end along the axis.
    pub lo: f64,
    /// Upper end along the axis.
    pub hi: f64,
    /// The lid planes at `lo` and `hi` ([`lid_plane`]), where found.
    pub lids: [Option<Plane>; 2],
}

impl Caps {
    /// The caps at [`lo`, `hi`], with lid planes searched for when `lids`.
    pub fn new(
        points: &[Point3<f64>],
        c: &Cylinder,
        lo: f64,
        hi: f64,
        eps: f64,
        lids: bool,
    ) -> Self {
        let lids = if lids {
            [lid_plane(points, c, lo, eps), lid_plane(points, c, hi, eps)]
        } else {
            [None, None]
        };
        Self { lo, hi, lids }
    }
    /// The caps at the extremes of `c`'s side inliers (within `eps`), with lids; `None` without
    /// side inliers.
    pub fn of_side(points: &[Point3<f64>], c: &Cylinder, eps: f64) -> Option<Self> {
        side_extent(points, c, eps).map(|(lo, hi)| Self::new(points, c, lo, hi, eps, true))
    }
    /// The distance of `p` from the surface of `c` closed by these caps.
    pub fn distance(&self, c: &Cylinder, p: &Point3<f64>) -> f64 {
        lidded_cylinder_distance(c, self.lo, self.hi, self.lids, p)
    }
}

/// A lid: the least-squares plane of the points inside the cylinder's radius within 2ε of `end`
/// along the axis, refitted to those within ε of it, when at least 10 points are there, their
/// spread across the first plane is at most ε/2 and the normal is within 10° of the axis; `None`
/// otherwise. A real lid is not a cap at the side's last inlier: a can's lid is recessed
/// a few millimetres below its rim, an embossed tin's sits a degree or two off square to the
/// axis fitted to its side, and either puts a wide lid's far half outside ε of a square cap.
pub fn lid_plane(points: &[Point3<f64>], c: &Cylinder, end: f64, eps: f64) -> Option<Plane> {
    let near: Vec<&Point3<f64>> = points
        .iter()
        .filter(|p| c.distance(p) <= 0.0 && (c.along(p) - end).abs() <= 2.0 * eps)
        .collect();
    if near.len() < 10 {
        return None;
    }
    let (plane, e) = Plane::fit(near.iter().copied())?;
    // Flat: the points' spread across their plane is within ε/2 (a lid, not a rounded top).
    if e.values[0].max(0.0).sqrt() > 0.5 * eps {
        return None;
    }
    // Refitted to the points within ε of it, leaving out the side's and the rim's.
    let plane = Plane::fit(
        near.into_iter()
            .filter(|p| plane.signed_distance(p).abs() <= eps),
    )
    .map_or(plane, |f| f.0);
    (plane.normal.dot(&c.axis).abs() >= 10f64.to_radians().cos()).then_some(plane)
}

/// MSAC score of a plane decomposition: each point's distance to its nearest plane.
pub fn planes_score(points: &[Point3<f64>], planes: &[PlanePatch], eps: f64) -> Score {
    score(
        points.iter().map(|p| {
            planes
                .iter()
                .map(|pl| pl.plane.signed_distance(p).abs())
                .fold(f64::INFINITY, f64::min)
        }),
        eps,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    /// The points a camera above and in front sees of a can of radius `r` lying along
    /// `axis_dir` (horizontal) on the plane z = `table_z`: its upper arc, from the table on the
    /// camera's side over the top and 30° down the far side, and one end's disc; 1 mm noise.
    fn lying_can(rng: &mut Pcg64, r: f64, len: f64, yaw: f64, table_z: f64) -> Vec<Point3<f64>> {
        let axis = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let across = Vector3::z().cross(&axis);
        let centre = Point3::new(0.5, 0.2, table_z + r);
        let mut pts = Vec::new();
        for i in 0..=40 {
            // From straight down-and-out on the near side (−90°) over the top (90°) to 30°
            // past it.
            let a = (-80.0 + 200.0 * i as f64 / 40.0f64).to_radians();
            for j in 0..=20 {
                let t = len * (j as f64 / 20.0 - 0.5);
                let rr = r + noisy(rng, 0.001);
                pts.push(
                    centre + axis * t - across * (rr * a.cos()) + Vector3::z() * (rr * a.sin()),
                );
            }
        }
        for i in 0..10 {
            for j in 0..10 {
                let (u, v) = (r * (i as f64 / 4.5 - 1.0), r * (j as f64 / 4.5 - 1.0));
                if u * u + v * v < r * r {
                    pts.push(centre + axis * (len / 2.0) + across * u + Vector3::z() * v);
                }
            }
        }
        pts
    }

    #[test]
    fn a_lying_cylinder_is_refitted_touching_its_plane() {
        let mut rng = Pcg64::seed_from_u64(3);
        let (r, table_z) = (0.033, -0.05);
        let plane = Plane {
            normal: Vector3::z(),
            d: -table_z,
        };
        for yaw in [0.0f64, 45.0, 90.0, -30.0] {
            let pts = lying_can(&mut rng, r, 0.10, yaw.to_radians(), table_z);
            // A free fit as soak seed 25's: 7 mm narrow, its axis 5 mm high and tilted 4°.
            let tilt = 4f64.to_radians();
            let free = Cylinder {
                point: Point3::new(0.5, 0.2, table_z + r + 0.005),
                axis: Vector3::new(
                    yaw.to_radians().cos() * tilt.cos(),
                    yaw.to_radians().sin() * tilt.cos(),
                    tilt.sin(),
                ),
                radius: r - 0.007,
            };
            let c = fit_lying_cylinder(&pts, &free, &plane, 0.008).expect("a fit");
            assert!(
                (c.radius - r).abs() < 0.001,
                "yaw {yaw}: radius {:.4}",
                c.radius
            );
            assert!(c.axis.z.abs() < 1e-12, "yaw {yaw}: axis {:?}", c.axis);
            // It touches the plane: its axis one radius above it.
            assert!((plane.signed_distance(&c.point) - c.radius).abs() < 1e-12);
            let true_axis_point = Point3::new(0.5, 0.2, table_z + r);
            assert!(
                c.distance(&true_axis_point) + c.radius < 0.001,
                "yaw {yaw}: axis off"
            );
            // The plane's normal given the other way gives the same cylinder.
            let flipped = Plane {
                normal: -plane.normal,
                d: -plane.d,
            };
            let c2 = fit_lying_cylinder(&pts, &free, &flipped, 0.008).unwrap();
            assert!((c2.radius - c.radius).abs() < 1e-12);
        }
        // An axis along the plane's normal lies on no plane.
        let standing = Cylinder {
            point: Point3::new(0.5, 0.2, 0.0),
            axis: Vector3::z(),
            radius: r,
        };
        assert!(fit_lying_cylinder(
            &lying_can(&mut rng, r, 0.1, 0.0, table_z),
            &standing,
            &plane,
            0.008
        )
        .is_none());
    }

    fn noisy(rng: &mut Pcg64, sd: f64) -> f64 {
        Normal::new(0.0, sd).unwrap().sample(rng)
    }

    #[test]
    fn sphere_under_kinect_like_noise() {
        let mut rng = Pcg64::seed_from_u64(3);
        let (c, r) = (Point3::new(0.4, 0.1, 0.05), 0.04);
        // The half facing a camera at (−0.3, 0, 0.75), noise 1.5 mm along the view ray.
        let cam = Point3::new(-0.3, 0.0, 0.75);
        let mut pts = Vec::new();
        while pts.len() < 1500 {
            let d = Vector3::new(
                noisy(&mut rng, 1.0),
                noisy(&mut rng, 1.0),
                noisy(&mut rng, 1.0),
            )
            .normalize();
            let p = c + d * r;
            if d.dot(&(cam - p).normalize()) > 0.2 {
                pts.push(p + (cam - p).normalize() * noisy(&mut rng, 0.0015));
            }
        }
        let (s, sc) = fit_sphere(&pts, &FitParams::default()).unwrap();
        assert!((s.radius - r).abs() < 0.003, "radius {}", s.radius);
        assert!((s.center - c).norm() < 0.004, "centre {}", s.center);
        assert!(sc.inlier_ratio > 0.9);
    }

    #[test]
    fn cylinder_under_kinect_like_noise() {
        let mut rng = Pcg64::seed_from_u64(4);
        let axis = Vector3::new(0.2, 0.1, 1.0).normalize();
        let (c0, r) = (Point3::new(0.45, 0.0, 0.06), 0.035);
        let u = any_perpendicular(&axis);
        let v = axis.cross(&u);
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for _ in 0..2000 {
            let th: f64 = rng.random_range(-1.8..1.8) + std::f64::consts::PI; // the half facing −x
            let h: f64 = rng.random_range(-0.05..0.05);
            let radial = u * th.cos() + v * th.sin();
            let p = c0 + axis * h + radial * (r + noisy(&mut rng, 0.0015));
            pts.push(p);
            nrm.push(
                (radial
                    + Vector3::new(
                        noisy(&mut rng, 0.05),
                        noisy(&mut rng, 0.05),
                        noisy(&mut rng, 0.05),
                    ))
                .normalize(),
            );
        }
        let (c, sc) = fit_cylinder(&pts, &nrm, None, &FitParams::default()).unwrap();
        assert!((c.radius - r).abs() < 0.003, "radius {}", c.radius);
        let ang = c.axis.angle(&axis).min(c.axis.angle(&-axis)).to_degrees();
        assert!(ang < 3.0, "axis {ang}°");
        // c0 lies on the true axis: its distance to the fitted axis line (the signed surface
        // distance plus the fitted radius) is the axis offset, within 3 mm.
        let offset = c.distance(&c0) + c.radius;
        assert!(offset.abs() < 0.003, "axis offset {offset}");
        assert!(sc.inlier_ratio > 0.8, "{sc:?}");
    }

    #[test]
    fn peels_the_three_visible_faces_of_a_box() {
        let mut pts = Vec::new();
        let mut rng = Pcg64::seed_from_u64(5);
        for _ in 0..900 {
            let (a, b): (f64, f64) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            pts.push(Point3::new(a * 0.05, b * 0.03, 0.1)); // top
            pts.push(Point3::new(-0.05, a * 0.03, 0.05 + b * 0.05)); // front
            pts.push(Point3::new(a * 0.05, -0.03, 0.05 + b * 0.05)); // side
        }
        let planes = peel_planes(&pts, 0.1, 30, 6, &FitParams::default());
        assert_eq!(planes.len(), 3);
        let sc = planes_score(&pts, &planes, 0.004);
        assert!(sc.inlier_ratio > 0.99);
    }

    /// A cookie tin as learn44's: r 0.1 m, its side to a 3 mm rim at 0.07 m, the lid recessed
    /// 5 mm below the rim and tilted `tilt_deg` about y; the half toward −x, noise 1 mm.
    fn tin(tilt_deg: f64, rng: &mut Pcg64) -> Vec<Point3<f64>> {
        let r = 0.1;
        let mut pts = Vec::new();
        for k in 0..=80 {
            let a = std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * k as f64 / 80.0;
            for i in 0..=14 {
                let z = 0.07 * i as f64 / 14.0;
                let rr = r + noisy(rng, 0.001);
                pts.push(Point3::new(rr * a.cos(), rr * a.sin(), z));
            }
        }
        let slope = tilt_deg.to_radians().tan();
        for i in -25..=25 {
            for j in -25..=25 {
                let (x, y) = (i as f64 * 0.004, j as f64 * 0.004);
                let rad = x.hypot(y);
                if rad > r {
                    continue;
                }
                let z = if rad > r - 0.003 {
                    0.07
                } else {
                    0.065 + slope * x
                };
                pts.push(Point3::new(x, y, z + noisy(rng, 0.001)));
            }
        }
        pts
    }

    #[test]
    fn a_recessed_or_tilted_lid_is_the_cylinder_s_cap() {
        let mut rng = Pcg64::seed_from_u64(5);
        let c = Cylinder {
            point: Point3::origin(),
            axis: Vector3::z(),
            radius: 0.1,
        };
        for tilt in [0.0, 2.0] {
            let pts = tin(tilt, &mut rng);
            let (square, _, hi) = finite_cylinder_score(&pts, &c, 0.004, false);
            let (lidded, _, _) = finite_cylinder_score(&pts, &c, 0.004, true);
            // The square cap sits on the rim, 5 mm above most of the lid.
            assert!((hi - 0.07).abs() < 0.004, "rim at {hi}");
            assert!(square.inlier_ratio < 0.5, "{tilt}°: {square:?}");
            assert!(lidded.inlier_ratio > 0.95, "{tilt}°: {lidded:?}");
            let lid = lid_plane(&pts, &c, hi, 0.004).unwrap();
            let want = Vector3::new(-tilt.to_radians().sin(), 0.0, tilt.to_radians().cos());
            let off = lid.normal.dot(&want).abs().min(1.0).acos().to_degrees();
            assert!(
                off < 1.0,
                "{tilt}°: lid normal {} is {off:.2}° off",
                lid.normal.transpose()
            );
        }
    }

    #[test]
    fn a_rounded_top_gets_no_lid() {
        // The top of a ball (r 4 cm) above a cylinder through its equator: the points near the
        // side's upper end are curved, not flat, and keep the square cap.
        let mut rng = Pcg64::seed_from_u64(6);
        let c = Cylinder {
            point: Point3::origin(),
            axis: Vector3::z(),
            radius: 0.04,
        };
        let mut pts = Vec::new();
        for k in 0..4000 {
            let z = rng.random_range(-0.04..0.04f64);
            let a = k as f64 * 2.399;
            let rr = (0.04f64 * 0.04 - z * z).sqrt() + noisy(&mut rng, 0.001);
            pts.push(Point3::new(rr * a.cos(), rr * a.sin(), z));
        }
        let (_, _, hi) = finite_cylinder_score(&pts, &c, 0.004, false);
        assert!(lid_plane(&pts, &c, hi, 0.004).is_none());
    }

    proptest::proptest! {
        /// The RANSAC loops' cylinder scorer gives exactly [`finite_cylinder_score`]'s figures
        /// (no lids), and stops, with `None`, exactly when that score's sum exceeds the bound:
        /// the best hypothesis is the one a full scoring of every hypothesis would pick.
        #[test]
        fn the_bounded_hypothesis_score_is_the_full_score(
            seed in 0u64..1000,
            radius in 0.01f64..0.1,
            tilt in 0.0f64..1.5,
            bound_share in 0.0f64..1.5,
        ) {
            let mut rng = Pcg64::seed_from_u64(seed);
            let axis = Vector3::new(tilt.sin(), 0.0, tilt.cos());
            let c = Cylinder { point: Point3::new(0.4, 0.1, 0.0), axis, radius };
            // Points on and off a cylinder near `c`, a cap's worth beyond its ends.
            let pts: Vec<Point3<f64>> = (0..300)
                .map(|_| {
                    let a = rng.random_range(0.0..std::f64::consts::TAU);
                    let r = radius * rng.random_range(0.0..1.3);
                    let z = rng.random_range(-0.08..0.08);
                    Point3::new(0.4 + r * a.cos(), 0.1 + r * a.sin(), z)
                })
                .collect();
            let eps = 0.004;
            let (full, _, _) = finite_cylinder_score(&pts, &c, eps, false);
            let mut scratch = Vec::new();
            let (got, sum) =
                hypothesis_cylinder_score(&pts, &c, eps, f64::INFINITY, &mut scratch).unwrap();
            proptest::prop_assert_eq!(got, full);
            proptest::prop_assert_eq!(sum / pts.len() as f64, full.msac);
            let bound = sum * bound_share;
            let bounded = hypothesis_cylinder_score(&pts, &c, eps, bound, &mut scratch);
            proptest::prop_assert_eq!(bounded.is_some(), sum <= bound);
            if let Some((b, _)) = bounded {
                proptest::prop_assert_eq!(b, full);
            }
        }
    }
}
