//! From an object's points to a primitive with its parameters (paper §IV-A and the shape
//! parameters of §IV-B).
//!
//! Two classifiers, selectable:
//! - [`Classifier::Paper`]: Δ with the paper's Table I, exactly as written.
//! - [`Classifier::FitQuality`] (default): Δ proposes and fit quality decides. The sphere,
//!   cylinder and plane-peeling models are all fitted (RANSAC + LM / least squares) and the one
//!   with the lowest MSAC cost wins; when two costs are within `tie` of each other, Δ's
//!   proposal breaks the tie. This goes beyond the paper: on the synthetic test set Table I
//!   reaches at best 74 % at any neighbourhood (README, "Δ calibration").

use crate::fit::{
    finite_cylinder_score, fit_cylinder, fit_sphere, fit_upright_cylinder, peel_planes,
    planes_score, Cylinder, FitParams, PlanePatch, Score, Sphere,
};
use crate::variation::{
    delta, normals, surface_variation_at, toward, Neighbourhood, PrimitiveKind, TableOne,
    VariationParams, Weighting,
};
use nalgebra::{Point3, Vector3};
use primgrasp_cloud::geom::Moments;

/// Which classifier decides the primitive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Classifier {
    /// The paper's: Δ and Table I.
    Paper,
    /// Δ proposes, fit quality (MSAC) decides.
    FitQuality,
}

/// Shape-analysis parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeParams {
    /// σ and Δ (default: radius 30 mm, Gaussian weights, δ = 0.01, upper quartile trimmed).
    pub variation: VariationParams,
    /// Table I.
    pub table: TableOne,
    /// The classifier.
    pub classifier: Classifier,
    /// Fits.
    pub fit: FitParams,
    /// Radius of the normals for the cylinder hypothesis, m (default 0.015, segmentation's MLS
    /// radius, so `pipeline::analyse_object` reuses the normals MLS computed).
    pub normal_radius: f64,
    /// Relative MSAC margin within which Δ's proposal decides (default 0.25; on `eval primitives
    /// --runs 3`: 0.15 → 96.8 %, 0.25 → 98.1 %, 0.4 → 98.0 %).
    pub tie: f64,
    /// Plane peeling stops when fewer than this fraction remain (paper's ρ = 0.10).
    pub rho: f64,
    /// A cylinder counts as upright when its axis is within this of base z, degrees (45).
    pub upright_deg: f64,
    /// Resting-pose prior: a cylinder fit whose axis is more than `tilted_deg` from base z and
    /// more than `lying_deg` from the table plane neither stands nor lies, and is refitted
    /// upright, degrees (defaults 10 and 10: a resting cylinder fits within 10° of its pose.
    /// Measured on `eval primitives --runs 3` and the 52 real clouds: standing cylinders fit
    /// within 4.6° and 6.8° of vertical, lying ones within 5° of the table, while a bowl's
    /// curved wall fits a wide cylinder tilted 24–71° and 23–35°, and 10.8–82° over 76
    /// synthetic bowls (one, at 82°, inside the lying band, is not refitted); 25° let the fits
    /// at 24.4° and 24.8° through, whose pinch then closed 3.6 cm above the rim. Refitting a
    /// standing cylinder upright changes it little).
    pub tilted_deg: f64,
    /// See `tilted_deg`.
    pub lying_deg: f64,
    /// The least arc of its circumference a cylinder fit's inliers must cover to compete in
    /// [`Classifier::FitQuality`], degrees (default 90, a quarter turn). A camera sees about
    /// half of a whole cylinder; a fit over a shallower arc is a flat or gently curved face (a
    /// flattened bottle, a carton) that a wide circle passes through, not evidence of a
    /// cylinder (README, "Cylinder arcs").
    pub min_cylinder_arc_deg: f64,
    /// Protrusion: points farther than this outside the cylinder's surface, m (default 0.008).
    pub protrusion_band: f64,
    /// Protrusion: smallest cluster, as a fraction of the object's points (default 0.04).
    pub protrusion_min_fraction: f64,
    /// Fewest points an object needs to be analysed (default 30).
    pub min_points: usize,
    /// σ is evaluated at this many evenly spaced points to estimate Δ, a fraction (binomial
    /// error ≤ 2.5 % at 400), their neighbourhoods drawn from all points; 0 evaluates every
    /// point, as the paper (default 400).
    pub delta_sample: usize,
    /// Splits an object that no one model explains but a cylinder and another model do: two
    /// touching objects ([`crate::split`], beyond the paper; applied by the pipeline's
    /// detection); `None` keeps every segmented object whole.
    pub split_touching: Option<crate::split::TouchSplit>,
    /// Resting-pose prior for a lying cylinder: one lying on the table touches it, its axis
    /// one radius above it (`fit::fit_lying_cylinder`, applied by the pipeline's detection,
    /// which knows the table; default on).
    pub lie_on_table: bool,
}

impl Default for ShapeParams {
    fn default() -> Self {
        Self {
            variation: VariationParams {
                neighbourhood: Neighbourhood::Radius(0.03),
                weighting: Weighting::Gaussian,
                delta_threshold: 0.01,
                trim_upper_quartile: true,
            },
            table: TableOne::default(),
            classifier: Classifier::FitQuality,
            fit: FitParams::default(),
            normal_radius: 0.015,
            tie: 0.25,
            rho: 0.10,
            upright_deg: 45.0,
            tilted_deg: 10.0,
            lying_deg: 10.0,
            min_cylinder_arc_deg: 90.0,
            protrusion_band: 0.008,
            protrusion_min_fraction: 0.04,
            min_points: 30,
            delta_sample: 400,
            split_touching: Some(crate::split::TouchSplit::default()),
            lie_on_table: true,
        }
    }
}

/// A handle or other protrusion of a cylinder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protrusion {
    /// Centroid of the protrusion cluster.
    pub centroid: Point3<f64>,
    /// Unit vector across the axis, from the protrusion toward the axis (the paper's c_pr: the
    /// side grasp goes on the far side, at c_c + c_r·c_pr).
    pub away: Vector3<f64>,
    /// Points in the cluster.
    pub points: usize,
}

/// The fitted primitive.
#[derive(Debug, Clone, PartialEq)]
pub enum Primitive {
    /// A sphere.
    Sphere(Sphere),
    /// A cylinder with its visible extent.
    Cylinder {
        /// The fit (axis pointing up for an upright cylinder).
        cylinder: Cylinder,
        /// c_c: the mean of the inliers projected onto the axis (the paper's centroid).
        centroid: Point3<f64>,
        /// The middle of the inliers' extent along the axis: the visible length's ends lie
        /// `height / 2` either side of it. Not c_c where the inliers crowd one end (a bowl's
        /// wall near its rim), whose c_c + c_h/2 overshoots the top.
        middle: Point3<f64>,
        /// c_h: the extent of the inliers' projections along the axis, m.
        height: f64,
        /// Axis within `upright_deg` of base z.
        upright: bool,
        /// The largest protrusion, if any.
        protrusion: Option<Protrusion>,
    },
    /// A box, as planes.
    Box {
        /// b_c: the points' centroid (the paper's; it lies toward the faces the camera sees).
        centroid: Point3<f64>,
        /// The middle of the box: of the points' extent along v0, v1 and z, up to the top face's
        /// plane where its highest points are that plane's range noise.
        center: Point3<f64>,
        /// Minor horizontal principal axis (our reading of the paper's v0: the grasp's closing axis).
        v0: Vector3<f64>,
        /// Major horizontal principal axis (the paper's "major eigenvector" v1).
        v1: Vector3<f64>,
        /// Extents along v0, v1 and z, m.
        extents: Vector3<f64>,
        /// The peeled planes (normals turned toward the camera).
        planes: Vec<PlanePatch>,
    },
}

/// The result of shape analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// The chosen class.
    pub kind: PrimitiveKind,
    /// Δ (eq. 5).
    pub delta: f64,
    /// Table I's answer (Δ's proposal).
    pub table_one: PrimitiveKind,
    /// The fitted primitive of `kind`.
    pub primitive: Primitive,
    /// The scores of the three models (None where a model could not be fitted).
    pub scores: [Option<Score>; 3],
    /// The cylinder model's fit, whatever the class (the touching split starts from it).
    pub cylinder_fit: Option<Cylinder>,
}

/// Why an object could not be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Unclassifiable {
    /// Too few points.
    #[error("unclassifiable: {have} points, fewer than the {need} needed")]
    TooFewPoints {
        /// Points given.
        have: usize,
        /// Points needed.
        need: usize,
    },
    /// The points are (nearly) collinear.
    #[error(
        "unclassifiable: the points are collinear (spread {spread_mm:.1} mm across their line)"
    )]
    Collinear {
        /// Second principal spread, mm.
        spread_mm: f64,
    },
    /// No model could be fitted.
    #[error("unclassifiable: no {0} could be fitted to the points")]
    NoFit(&'static str),
    /// Non-finite coordinates.
    #[error("unclassifiable: {0} points have non-finite coordinates")]
    NonFinite(usize),
}

/// Analyses one object in the base frame: σ and Δ on `smoothed` (the paper's MLS output), the
/// fits on `points` (the same sampling before smoothing, whose edges MLS has not rounded; pass
/// the smoothed points twice to fit those). `camera` is the sensor position.
pub fn analyse(
    smoothed: &[Point3<f64>],
    points: &[Point3<f64>],
    camera: &Point3<f64>,
    params: &ShapeParams,
) -> Result<Shape, Unclassifiable> {
    analyse_with_normals(smoothed, points, None, camera, params)
}

/// [`analyse`], with the unit normals of `points` already known (one per point, unoriented,
/// taken at `params.normal_radius`: segmentation's MLS gives them, see
/// `primgrasp_segment::ObjectCloud::normals`), so they are not estimated again. `None`, or a
/// list of another length, estimates them.
pub fn analyse_with_normals(
    smoothed: &[Point3<f64>],
    points: &[Point3<f64>],
    normals_of_points: Option<&[Vector3<f64>]>,
    camera: &Point3<f64>,
    params: &ShapeParams,
) -> Result<Shape, Unclassifiable> {
    let bad = points
        .iter()
        .filter(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
        .count();
    if bad > 0 {
        return Err(Unclassifiable::NonFinite(bad));
    }
    if points.len() < params.min_points {
        return Err(Unclassifiable::TooFewPoints {
            have: points.len(),
            need: params.min_points,
        });
    }
    let mut m = Moments::with_origin(points[0]);
    for p in points {
        m.add(p, 1.0);
    }
    let eig = primgrasp_cloud::geom::sym3_eigen(&m.covariance());
    if eig.values[1].max(0.0).sqrt() < 0.002 {
        return Err(Unclassifiable::Collinear {
            spread_mm: eig.values[1].max(0.0).sqrt() * 1e3,
        });
    }
    let sig_pts = if smoothed.len() >= 3 {
        smoothed
    } else {
        points
    };
    let n = sig_pts.len();
    let queries: Vec<usize> = if params.delta_sample == 0 || n <= params.delta_sample {
        (0..n).collect()
    } else {
        (0..params.delta_sample)
            .map(|k| k * n / params.delta_sample)
            .collect()
    };
    let sigma = surface_variation_at(sig_pts, &queries, &params.variation);
    let d = delta(&sigma, &params.variation).unwrap_or(1.0);
    let proposal = params.table.classify(d);
    let nrm = match normals_of_points {
        Some(given) if given.len() == points.len() => given
            .iter()
            .zip(points)
            .map(|(n, p)| toward(n, p, camera))
            .collect(),
        _ => normals(points, params.normal_radius, camera),
    };
    // A sphere seen from outside is convex toward the camera: its outward radii point the way of
    // the surface normals. A bowl's inside fits a sphere too, from within; that is no sphere.
    let sphere = fit_sphere(points, &params.fit).filter(|(s, _)| {
        let outward = points
            .iter()
            .zip(&nrm)
            .filter(|(p, n)| (*p - s.center).dot(n) > 0.0)
            .count();
        outward * 2 > points.len()
    });
    // The cylinder is scored with its caps, lid planes where the points show one: a can shows
    // its top or end as well as its side.
    let cylinder = fit_cylinder(points, &nrm, Some(&Vector3::z()), &params.fit).map(|(c, _)| {
        let (sc, _, _) = finite_cylinder_score(points, &c, params.fit.distance, true);
        (c, sc)
    });
    let min_plane = (points.len() / 20).max(10);
    // At most three faces of a box face one camera.
    let planes = peel_planes(points, params.rho, min_plane, 3, &params.fit);
    let pscore = (!planes.is_empty()).then(|| planes_score(points, &planes, params.fit.distance));
    let scores = [sphere.map(|s| s.1), cylinder.map(|c| c.1), pscore];
    let kind = match params.classifier {
        Classifier::Paper => proposal,
        Classifier::FitQuality => {
            let kinds = [
                PrimitiveKind::Sphere,
                PrimitiveKind::Cylinder,
                PrimitiveKind::Box,
            ];
            let arc_ok = cylinder.as_ref().is_some_and(|(c, _)| {
                visible_arc_deg(points, c, 2.0 * params.fit.distance) >= params.min_cylinder_arc_deg
            });
            let costs: Vec<(PrimitiveKind, f64)> = kinds
                .iter()
                .zip(&scores)
                .filter(|(k, _)| **k != PrimitiveKind::Cylinder || arc_ok)
                .filter_map(|(k, s)| s.map(|s| (*k, s.msac)))
                .collect();
            let best = costs
                .iter()
                .copied()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .ok_or(Unclassifiable::NoFit("sphere, cylinder or plane"))?;
            match costs.iter().find(|c| c.0 == proposal) {
                Some(p) if p.1 <= best.1 * (1.0 + params.tie) => proposal,
                _ => best.0,
            }
        }
    };
    let up = Vector3::z();
    let primitive = match kind {
        PrimitiveKind::Sphere => {
            Primitive::Sphere(sphere.ok_or(Unclassifiable::NoFit("sphere"))?.0)
        }
        PrimitiveKind::Cylinder => {
            let (mut c, _) = cylinder.ok_or(Unclassifiable::NoFit("cylinder"))?;
            if c.axis.dot(&up) < 0.0 {
                c.axis = -c.axis;
            }
            // Resting-pose prior: a cylinder on a table stands or lies. A free fit tilted
            // between the two (a bowl's curved wall fits a wide cylinder at 55–70°) is refitted
            // upright; the class and its score stay the free fit's.
            let tilt = c.axis.angle(&up).to_degrees();
            if (params.tilted_deg..90.0 - params.lying_deg).contains(&tilt) {
                if let Some((u, _)) = fit_upright_cylinder(points, &nrm, &up, &params.fit) {
                    c = u;
                }
            }
            let eps = 2.0 * params.fit.distance;
            let inl: Vec<&Point3<f64>> = points
                .iter()
                .filter(|p| c.distance(p).abs() <= eps)
                .collect();
            let t: Vec<f64> = inl.iter().map(|p| c.along(p)).collect();
            let (lo, hi) = t.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| {
                (a.0.min(v), a.1.max(v))
            });
            let mean = t.iter().sum::<f64>() / t.len().max(1) as f64;
            let upright = c.axis.angle(&up).to_degrees() <= params.upright_deg;
            // An upright cylinder's visible extent runs from its top down to the table (z = 0
            // of the base frame is not assumed: the lowest point stands for the table).
            let (centroid, height) = (c.point + c.axis * mean, (hi - lo).max(0.0));
            let middle = c.point + c.axis * ((lo + hi) / 2.0);
            let protrusion = protrusion(points, &c, params);
            Primitive::Cylinder {
                cylinder: c,
                centroid,
                middle,
                height,
                upright,
                protrusion,
            }
        }
        PrimitiveKind::Box => {
            let mut planes = if planes.is_empty() {
                return Err(Unclassifiable::NoFit("plane"));
            } else {
                planes
            };
            for pl in &mut planes {
                if pl.plane.signed_distance(camera) < 0.0 {
                    pl.plane = pl.plane.flipped();
                }
            }
            let centroid = m.mean();
            let (v0, v1) = face_axes(points, &planes, &up)
                .unwrap_or_else(|| horizontal_axes(points, &centroid));
            let range = |ax: &Vector3<f64>| {
                points
                    .iter()
                    .map(|p| (p - centroid).dot(ax))
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
                        (a.0.min(v), a.1.max(v))
                    })
            };
            let (mut r0, mut r1, mut rz) = (range(&v0), range(&v1), range(&up));
            // A side face the camera sees ends the box at its plane, not at the farthest of its
            // noisy points (range noise at the silhouette scatters them a few millimetres out:
            // over the eval set's box views the extents came out 6 mm long at the median, 2.6
            // mm with the faces' planes).
            for (ax, r) in [(&v0, &mut r0), (&v1, &mut r1)] {
                for pl in &planes {
                    if pl.plane.normal.dot(ax).abs() < FACE_SQUARE_DEG.to_radians().cos() {
                        continue;
                    }
                    let s = (pl.centroid - centroid).dot(ax);
                    if s < (r.0 + r.1) / 2.0 {
                        r.0 = r.0.max(s);
                    } else {
                        r.1 = r.1.min(s);
                    }
                }
            }
            // The top face is the highest level plane. Range noise scatters its points a few
            // millimetres either side of it, so the highest of them stands above the box (a 5 cm
            // box seen from 1 m came out 5.4 cm tall); the plane does not. Within twice the fit
            // distance above the plane that scatter is all there is, and the plane is the top.
            let cos30 = 30f64.to_radians().cos();
            let top = planes
                .iter()
                .filter(|pl| pl.plane.normal.dot(&up).abs() >= cos30)
                .map(|pl| (pl.centroid - centroid).dot(&up))
                .fold(f64::NEG_INFINITY, f64::max);
            if top.is_finite()
                && top > rz.0
                && (0.0..=2.0 * params.fit.distance).contains(&(rz.1 - top))
            {
                rz.1 = top;
            }
            let extents = Vector3::new(r0.1 - r0.0, r1.1 - r1.0, rz.1 - rz.0);
            // The points crowd on the faces the camera sees (the top and the near sides), so
            // their mean lies up to half a side toward the camera and above the middle; the
            // box itself spans the points' extent along its axes.
            let center = centroid
                + v0 * ((r0.0 + r0.1) / 2.0)
                + v1 * ((r1.0 + r1.1) / 2.0)
                + up * ((rz.0 + rz.1) / 2.0);
            Primitive::Box {
                centroid,
                center,
                v0,
                v1,
                extents,
                planes,
            }
        }
    };
    Ok(Shape {
        kind,
        delta: d,
        table_one: proposal,
        primitive,
        scores,
        cylinder_fit: cylinder.map(|c| c.0),
    })
}

/// The arc of the cylinder's circumference its inliers (within `eps` of the surface) cover,
/// degrees: 360° less the widest empty gap between their angles about the axis.
pub fn visible_arc_deg(points: &[Point3<f64>], c: &Cylinder, eps: f64) -> f64 {
    let u = c
        .axis
        .cross(&Vector3::x())
        .try_normalize(1e-6)
        .unwrap_or_else(|| c.axis.cross(&Vector3::y()).normalize());
    let w = c.axis.cross(&u);
    let mut a: Vec<f64> = points
        .iter()
        .filter(|p| c.distance(p).abs() <= eps)
        .map(|p| {
            let d = p - c.point;
            d.dot(&w).atan2(d.dot(&u))
        })
        .collect();
    if a.len() < 2 {
        return 0.0;
    }
    a.sort_by(f64::total_cmp);
    let wrap = a[0] + std::f64::consts::TAU - a[a.len() - 1];
    let gap = a.windows(2).map(|w| w[1] - w[0]).fold(wrap, f64::max);
    (std::f64::consts::TAU - gap).to_degrees()
}

/// How far a side face's normal may lie from a box axis and still end the box along it, degrees.
pub const FACE_SQUARE_DEG: f64 = 10.0;

/// How well the side faces' yaws must agree (modulo the quarter turn) to give the box's yaw: the
/// length of their inlier-weighted mean direction at four times the angle, 1 when they agree, 0
/// when they cancel (0.5: within about ±15° of one yaw).
pub const FACE_AGREEMENT: f64 = 0.5;

/// How far from horizontal a box face's normal may lean and still give the box's yaw, degrees.
pub const FACE_AXIS_TILT_DEG: f64 = 30.0;

/// A box's horizontal axes (minor, major) from its side faces: the yaw of the fitted planes whose
/// normals lie within [`FACE_AXIS_TILT_DEG`] of horizontal, averaged modulo the quarter turn
/// (weighted by inliers), and the axis across which the points span less is the minor one. None
/// without such a face (a flat box seen from above), where the points' principal axes stand in.
///
/// Beyond the paper, which takes the principal axes of the points. Those lean toward the faces
/// the camera sees: a 13 × 9 cm box seen past its corner gave axes 5.5° off its faces (its side
/// plane 0.4°), and extents of 10.7 × 13.9 cm, so its top grasp closed askew and its close was
/// timed for an object 1.7 cm wider than it (`eval soak`, seed 5137).
fn face_axes(
    points: &[Point3<f64>],
    planes: &[PlanePatch],
    up: &Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let max_lean = FACE_AXIS_TILT_DEG.to_radians().sin();
    let (mut c4, mut s4, mut total) = (0.0, 0.0, 0.0);
    for pl in planes {
        let n = pl.plane.normal;
        if n.dot(up).abs() > max_lean {
            continue;
        }
        let phi = n.y.atan2(n.x);
        let w = pl.inliers.len() as f64;
        c4 += w * (4.0 * phi).cos();
        s4 += w * (4.0 * phi).sin();
        total += w;
    }
    // Faces that disagree (a quarter turn's worth of yaws that cancel, as planes fitted to a
    // rounded object can) say nothing about the box's yaw.
    if total == 0.0 || c4.hypot(s4) < FACE_AGREEMENT * total {
        return None;
    }
    let yaw = s4.atan2(c4) / 4.0;
    let a = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let b = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    let span = |ax: &Vector3<f64>| {
        let (lo, hi) = points
            .iter()
            .map(|p| p.coords.dot(ax))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |r, v| {
                (r.0.min(v), r.1.max(v))
            });
        hi - lo
    };
    // The major axis as `horizontal_axes` gives it: its yaw in (−90°, 90°], the minor a quarter
    // turn counter-clockwise from it.
    let major = if span(&a) >= span(&b) { a } else { b };
    let major = if major.x < 0.0 || (major.x == 0.0 && major.y < 0.0) {
        -major
    } else {
        major
    };
    Some((Vector3::new(-major.y, major.x, 0.0), major))
}

/// Minor and major principal axes of the points' horizontal spread.
fn horizontal_axes(points: &[Point3<f64>], c: &Point3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p - c;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    let yaw = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let major = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let minor = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    (minor, major)
}

/// The largest cluster of points beyond the cylinder's surface band (paper Fig. 4 right).
fn protrusion(points: &[Point3<f64>], c: &Cylinder, params: &ShapeParams) -> Option<Protrusion> {
    let out: Vec<Point3<f64>> = points
        .iter()
        .copied()
        .filter(|p| c.distance(p) > params.protrusion_band)
        .collect();
    let need = ((params.protrusion_min_fraction * points.len() as f64).ceil() as usize).max(5);
    if out.len() < need {
        return None;
    }
    let (label, n) = primgrasp_cloud::grid::components(&out, 0.015);
    let mut clusters: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, &l) in label.iter().enumerate() {
        clusters[l as usize].push(i);
    }
    let big = clusters.into_iter().max_by_key(|c| c.len())?;
    if big.len() < need {
        return None;
    }
    let cen =
        Point3::from(big.iter().map(|&i| out[i].coords).sum::<Vector3<f64>>() / big.len() as f64);
    let foot = c.point + c.axis * c.along(&cen);
    let across = foot - cen;
    let across = across - c.axis * across.dot(&c.axis);
    (across.norm() > 1e-6).then(|| Protrusion {
        centroid: cen,
        away: across.normalize(),
        points: big.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A face at yaw `deg` (its normal's), `n` inliers.
    fn face(deg: f64, n: usize) -> PlanePatch {
        let a = deg.to_radians();
        PlanePatch {
            plane: primgrasp_cloud::geom::Plane {
                normal: Vector3::new(a.cos(), a.sin(), 0.0),
                d: 0.0,
            },
            centroid: Point3::origin(),
            inliers: vec![0; n],
        }
    }

    #[test]
    fn a_boxs_axes_follow_its_side_faces_and_only_when_they_agree() {
        let up = Vector3::z();
        // A 12 × 4 cm footprint turned 20°: its long axis is the major one.
        let a = 20f64.to_radians();
        let (u, v) = (
            Vector3::new(a.cos(), a.sin(), 0.0),
            Vector3::new(-a.sin(), a.cos(), 0.0),
        );
        let pts: Vec<Point3<f64>> = (0..=12)
            .flat_map(|i| (0..=4).map(move |j| (i, j)))
            .map(|(i, j)| Point3::from(u * (i as f64 * 0.01) + v * (j as f64 * 0.01)))
            .collect();
        // Two perpendicular faces, 1° off either way, one flipped toward the camera: the yaw is
        // their weighted mean modulo the quarter turn.
        let (minor, major) = face_axes(
            &pts,
            &[face(111.0, 300), face(-1.0 + 20.0 - 180.0, 100)],
            &up,
        )
        .expect("faces agree");
        let yaw = major.y.atan2(major.x).to_degrees();
        assert!((yaw - 20.5).abs() < 0.01, "major at {yaw}°");
        assert!(major.x > 0.0 && (minor - Vector3::new(-major.y, major.x, 0.0)).norm() < 1e-12);
        // A face leaning more than 30° from vertical (a top, a slope) has no say.
        let top = PlanePatch {
            plane: primgrasp_cloud::geom::Plane {
                normal: Vector3::new(0.0, 0.6, 0.8),
                d: 0.0,
            },
            ..face(0.0, 5000)
        };
        let (_, m) = face_axes(&pts, &[face(20.0, 50), top.clone()], &up).unwrap();
        assert!((m.y.atan2(m.x).to_degrees() - 20.0).abs() < 1e-9);
        // Faces 29° apart, of equal weight (their yaws at 4× keep 0.53 of their length): still one
        // yaw; 45° apart (they cancel): none, and the principal axes stand in.
        assert!(face_axes(&pts, &[face(20.0, 100), face(49.0, 100)], &up).is_some());
        assert!(face_axes(&pts, &[face(20.0, 100), face(65.0, 100)], &up).is_none());
        assert!(face_axes(&pts, &[top], &up).is_none());
    }

    #[test]
    fn degenerate_clusters_get_a_verdict() {
        let cam = Point3::new(-0.3, 0.0, 0.75);
        let p = ShapeParams::default();
        let few: Vec<Point3<f64>> = (0..10)
            .map(|i| Point3::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        assert_eq!(
            analyse(&few, &few, &cam, &p).unwrap_err().to_string(),
            "unclassifiable: 10 points, fewer than the 30 needed"
        );
        let line: Vec<Point3<f64>> = (0..100)
            .map(|i| Point3::new(i as f64 * 0.001, 0.0, 0.0))
            .collect();
        assert!(analyse(&line, &line, &cam, &p)
            .unwrap_err()
            .to_string()
            .contains("collinear"));
        let mut nan = line.clone();
        nan[3].x = f64::NAN;
        assert_eq!(
            analyse(&nan, &nan, &cam, &p).unwrap_err(),
            Unclassifiable::NonFinite(1)
        );
        // A flat sheet is a box: a single plane.
        let sheet: Vec<Point3<f64>> = (0..400)
            .map(|i| Point3::new((i % 20) as f64 * 0.004, (i / 20) as f64 * 0.004, 0.0))
            .collect();
        let s = analyse(&sheet, &sheet, &cam, &p).unwrap();
        assert_eq!(s.kind, PrimitiveKind::Box);
    }

    /// Points on a vertical cylinder of radius `r` about (0.45, 0, ·), over `arc_deg` of its
    /// circumference centred on the camera's side (−x), 0–`h` high, 4 mm apart.
    fn arc_points(r: f64, arc_deg: f64, h: f64) -> Vec<Point3<f64>> {
        let n_a = ((arc_deg.to_radians() * r) / 0.004).ceil() as usize;
        let n_z = (h / 0.004).ceil() as usize;
        let mut out = Vec::new();
        for i in 0..=n_a {
            let a = std::f64::consts::PI + (i as f64 / n_a as f64 - 0.5) * arc_deg.to_radians();
            for k in 0..=n_z {
                out.push(Point3::new(
                    0.45 + r * a.cos(),
                    r * a.sin(),
                    k as f64 * h / n_z as f64,
                ));
            }
        }
        out
    }

    #[test]
    fn the_visible_arc_of_a_cylinders_inliers_is_measured_about_its_axis() {
        let c = Cylinder {
            point: Point3::new(0.45, 0.0, 0.0),
            axis: Vector3::z(),
            radius: 0.04,
        };
        for arc in [30.0, 90.0, 180.0, 300.0] {
            let got = visible_arc_deg(&arc_points(0.04, arc, 0.1), &c, 0.002);
            assert!((got - arc).abs() < 1.0, "{arc}: {got}");
        }
        // Points off the surface do not count.
        let off = arc_points(0.06, 180.0, 0.1);
        assert_eq!(visible_arc_deg(&off, &c, 0.002), 0.0);
    }

    #[test]
    fn a_shallow_arc_that_a_wide_cylinder_fits_is_no_cylinder_but_a_whole_side_is() {
        let cam = Point3::new(-0.3, 0.0, 0.75);
        let p = ShapeParams::default();
        // A broad, gently curved face (a flattened bottle's: 10 cm across on a 10 cm radius,
        // 60° of arc): a cylinder fits it exactly, planes within a millimetre.
        let face = arc_points(0.10, 60.0, 0.19);
        let s = analyse(&face, &face, &cam, &p).unwrap();
        assert_eq!(s.kind, PrimitiveKind::Box, "{:?}", s.scores);
        let ungated = ShapeParams {
            min_cylinder_arc_deg: 0.0,
            ..p.clone()
        };
        // The gate decides it: without it the exact cylinder fit wins.
        let s = analyse(&face, &face, &cam, &ungated).unwrap();
        assert_eq!(s.kind, PrimitiveKind::Cylinder);
        // A can's visible half is a cylinder with the gate.
        let can = arc_points(0.033, 170.0, 0.10);
        let s = analyse(&can, &can, &cam, &p).unwrap();
        assert_eq!(s.kind, PrimitiveKind::Cylinder);
    }
}
