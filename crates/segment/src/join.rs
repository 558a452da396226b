//! One object seen in two pieces (beyond the paper): the parts are joined back.
//!
//! Euclidean clusters are connected surfaces, but one object is often seen as two disjoint
//! pieces, and mOSD's labels (like a person) count it once:
//! 1. **Past an occluder**: a box or can behind a nearer object shows on both sides of it. The
//!    two parts are joined when, along the image rows (or columns) that see both, the pixels
//!    between their facing edges are nearer the sensor than both edges (something stands in
//!    front; missing pixels count neither way), the facing edges are equally far ahead along
//!    the sensor's levelled view (one surface runs on behind the occluder), and their tops are
//!    level. An object lying diagonally in the image crosses each row and column once, so few
//!    of them see both its parts: the lines parallel to the line between the two parts' pixel
//!    centroids are searched too ([`JoinParts::along_parts`]), the gap filled the same way, and
//!    the parts one object when either the smaller lies on the larger's principal axis in the
//!    table plane (a rod) or their depths, fitted along each line, meet across the gap (a face).
//! 2. **A container's two walls**: from above the rim, a bowl or a pot shows the outside of its
//!    near wall and, through its opening, the inside of its far wall; the rim's ends, seen edge
//!    on, drop out and leave the two apart. They are joined when their tops are level, one
//!    circle in the table plane runs through both (within `circle_tol`, RMS), its centre lies
//!    between them, and each wall alone bends about that centre (its middle farther from it
//!    than the chord between its ends): the far wall's inside is concave toward the sensor,
//!    where another object's front would be convex.
//!
//! Both tests need a level top (`top_tol`): two objects of one height side by side behind an
//! occluder are the case they cannot tell apart, and the README counts it.

use nalgebra::{Point3, Vector3};
use primgrasp_cloud::geom::Plane;
use primgrasp_cloud::Cloud;

/// Parameters of the join.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JoinParts {
    /// The two parts' tops (their highest voxels above the table) differ by at most this, m.
    pub top_tol: f64,
    /// Past an occluder: the facing edges lie at most this apart along the sensor's view
    /// levelled into the table plane (median over the image lines that see both parts), m: one
    /// surface runs on behind the occluder.
    pub edge_tol: f64,
    /// Past an occluder: at least this share of the known pixels between the edges is nearer
    /// the sensor than both edges by `front_margin`.
    pub min_front_share: f64,
    /// Past an occluder: how much nearer a pixel between the edges must be, m.
    pub front_margin: f64,
    /// Past an occluder: at least this many image lines see both parts with a gap between.
    pub min_lines: usize,
    /// Past an occluder: also look along the image lines parallel to the line between the two
    /// parts' pixel centroids, for two parts on one axis in the table plane (`axis_tol`) or
    /// whose depths meet across the gap (`edge_tol`). A rod lying diagonally in the image
    /// crosses each row and column once, so those see both its parts on a line or two at most.
    pub along_parts: bool,
    /// Past an occluder, along the parts: the smaller part's centroid lies at most this far
    /// from the larger part's principal axis in the table plane, m.
    pub axis_tol: f64,
    /// A container's walls: the RMS distance of both parts' voxels from one circle, m.
    pub circle_tol: f64,
    /// A container's walls: the circle is fitted to the voxels this far under the higher top, m.
    pub rim_band: f64,
    /// A container's walls: each wall's bulge away from the circle's centre (the middle third
    /// of its arc against the chord between its ends) is within this fraction of what the
    /// circle's own arc between the same angles bulges.
    pub bend_tol: f64,
    /// A container's walls: the largest radius of that circle, m.
    pub max_radius: f64,
}

impl Default for JoinParts {
    fn default() -> Self {
        Self {
            top_tol: 0.01,
            edge_tol: 0.03,
            min_front_share: 0.8,
            front_margin: 0.02,
            min_lines: 5,
            along_parts: true,
            axis_tol: 0.02,
            circle_tol: 0.008,
            rim_band: 0.02,
            bend_tol: 0.3,
            max_radius: 0.15,
        }
    }
}

/// What the join needs of one part.
pub struct Part<'a> {
    /// Its input point indices (pixels of an organized cloud), ascending.
    pub indices: &'a [u32],
    /// Its voxels, base frame.
    pub voxels: &'a [Point3<f64>],
}

/// Why two parts were joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JoinKind {
    /// The two sides of an object seen past a nearer one.
    Occluded,
    /// A container's near outer wall and far inner wall.
    Container,
}

/// One join made: the two parts' positions in the input, and why.
pub type Join = (usize, usize, JoinKind);

/// The groups of parts that are one object (each group ascending; every part in exactly one
/// group, singletons included), and each join made as (a, b, kind).
pub fn join_parts(
    parts: &[Part<'_>],
    cloud: &Cloud,
    plane: &Plane,
    plane_camera: &Plane,
    p: &JoinParts,
) -> (Vec<Vec<usize>>, Vec<Join>) {
    let n = parts.len();
    let tops: Vec<f64> = parts
        .iter()
        .map(|q| {
            q.voxels
                .iter()
                .map(|v| plane.signed_distance(v))
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    // The sensor's optical axis (camera z) levelled into the table plane, camera frame.
    let forward = {
        let z = Vector3::z();
        let f = z - plane_camera.normal * z.dot(&plane_camera.normal);
        f.try_normalize(1e-9).unwrap_or(z)
    };
    let spans: Vec<Spans> = parts.iter().map(|q| Spans::of(q.indices, cloud)).collect();
    // Each part's pixels for the lines along two parts, gathered when a pair first needs them.
    let mut pixels: Vec<Option<Pixels>> = (0..n).map(|_| None).collect();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut joins = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            if !(tops[a] - tops[b]).abs().le(&p.top_tol) {
                continue;
            }
            let mut along = || {
                for k in [a, b] {
                    if pixels[k].is_none() {
                        pixels[k] = Some(Pixels::of(&parts[k], cloud));
                    }
                }
                let (Some(pa), Some(pb)) = (&pixels[a], &pixels[b]) else {
                    return false;
                };
                occluded_along((&parts[a], pa), (&parts[b], pb), cloud, plane, p)
            };
            let kind = if cloud.is_organized()
                && (occluded(&spans[a], &spans[b], cloud, &forward, p)
                    || (p.along_parts && along()))
            {
                Some(JoinKind::Occluded)
            } else if container(&parts[a], &parts[b], plane, p) {
                Some(JoinKind::Container)
            } else {
                None
            };
            if let Some(kind) = kind {
                joins.push((a, b, kind));
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut slot = vec![usize::MAX; n];
    for i in 0..n {
        let r = find(&mut parent, i);
        if slot[r] == usize::MAX {
            slot[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[slot[r]].push(i);
    }
    (groups, joins)
}

/// A part's extent along each image row and column: (first, last) pixel, or None.
struct Spans {
    rows: Vec<Option<(usize, usize)>>,
    cols: Vec<Option<(usize, usize)>>,
}

impl Spans {
    fn of(indices: &[u32], cloud: &Cloud) -> Self {
        if !cloud.is_organized() {
            return Self {
                rows: Vec::new(),
                cols: Vec::new(),
            };
        }
        let (w, h) = (cloud.width, cloud.height);
        let mut rows = vec![None; h];
        let mut cols = vec![None; w];
        let grow = |s: &mut Option<(usize, usize)>, v: usize| {
            *s = Some(s.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))));
        };
        for &i in indices {
            let (r, c) = (i as usize / w, i as usize % w);
            if r < h {
                grow(&mut rows[r], c);
                grow(&mut cols[c], r);
            }
        }
        Self { rows, cols }
    }
}

fn range(cloud: &Cloud, i: usize) -> Option<f64> {
    let p = cloud.points.get(i)?;
    primgrasp_cloud::is_finite(p)
        .then(|| ((p[0] as f64).powi(2) + (p[1] as f64).powi(2) + (p[2] as f64).powi(2)).sqrt())
}

/// Whether the gap between two parts, along the image rows or columns that see both, is filled
/// by something nearer than both facing edges, which lie at one range.
fn occluded(a: &Spans, b: &Spans, cloud: &Cloud, forward: &Vector3<f64>, p: &JoinParts) -> bool {
    let w = cloud.width;
    // Rows: pixel (line, k) = line * w + k; columns: (k, line) = k * w + line.
    [(&a.rows, &b.rows, false), (&a.cols, &b.cols, true)]
        .into_iter()
        .any(|(sa, sb, by_cols)| {
            let at = |line: usize, k: usize| if by_cols { k * w + line } else { line * w + k };
            let ahead = |i: usize| {
                let q = cloud.points[i];
                q[0] as f64 * forward.x + q[1] as f64 * forward.y + q[2] as f64 * forward.z
            };
            // The lines with a gap between the parts: (line, lo, hi, nearer than).
            let mut gaps = Vec::new();
            let mut edge_diffs = Vec::new();
            for (line, (x, y)) in sa.iter().zip(sb).enumerate() {
                let (Some(x), Some(y)) = (x, y) else {
                    continue;
                };
                // The facing edges, one at each end of the gap.
                let (lo, hi) = if x.1 < y.0 {
                    (x.1, y.0)
                } else if y.1 < x.0 {
                    (y.1, x.0)
                } else {
                    continue;
                };
                if hi <= lo + 1 {
                    continue;
                }
                let (Some(r0), Some(r1)) = (range(cloud, at(line, lo)), range(cloud, at(line, hi)))
                else {
                    continue;
                };
                edge_diffs.push((ahead(at(line, lo)) - ahead(at(line, hi))).abs());
                gaps.push((line, lo, hi, r0.min(r1) - p.front_margin));
            }
            if gaps.len() < p.min_lines {
                return false;
            }
            edge_diffs.sort_by(f64::total_cmp);
            if edge_diffs[edge_diffs.len() / 2] > p.edge_tol {
                return false;
            }
            let all: usize = gaps.iter().map(|g| g.2 - g.1 - 1).sum();
            let between = gaps
                .iter()
                .map(|&(line, lo, hi, near)| ((lo + 1..hi).map(move |k| at(line, k)), near));
            filled_in_front(between, all, cloud, p.min_front_share)
        })
}

/// Whether at least `share` of the known pixels between two parts are nearer than their facing
/// edges: `gaps` gives each line's pixels between them and the range a pixel must be under,
/// `all` how many pixels they are in all. Stops as soon as too many are not (known ≤ all, so
/// more than (1 − share) · all of them decides it).
fn filled_in_front<I: Iterator<Item = usize>>(
    gaps: impl Iterator<Item = (I, f64)>,
    all: usize,
    cloud: &Cloud,
    share: f64,
) -> bool {
    let most_behind = (1.0 - share) * all as f64;
    let (mut known, mut behind) = (0usize, 0usize);
    for (pixels, near) in gaps {
        for i in pixels {
            if let Some(r) = range(cloud, i) {
                known += 1;
                if r >= near {
                    behind += 1;
                    if behind as f64 > most_behind {
                        return false;
                    }
                }
            }
        }
    }
    known > 0 && (known - behind) as f64 >= share * known as f64
}

/// A part's pixels for [`occluded_along`], gathered once: image column and row, inverse depth
/// and index of each one with a finite point in front of the camera, and their mean position.
struct Pixels {
    at: Vec<([f64; 2], f64, u32)>,
    centroid: [f64; 2],
    /// The part's voxels' mean, base frame.
    mean: Point3<f64>,
}

impl Pixels {
    fn of(part: &Part<'_>, cloud: &Cloud) -> Self {
        let (w, indices) = (cloud.width, part.indices);
        let at: Vec<([f64; 2], f64, u32)> = indices
            .iter()
            .filter_map(|&i| {
                let z = cloud.points.get(i as usize)?[2] as f64;
                (range(cloud, i as usize).is_some() && z > 0.0).then(|| {
                    let (c, r) = (i as usize % w, i as usize / w);
                    ([c as f64, r as f64], 1.0 / z, i)
                })
            })
            .collect();
        let m = at.len().max(1) as f64;
        let centroid = at.iter().fold([0.0, 0.0], |c, (q, _, _)| {
            [c[0] + q[0] / m, c[1] + q[1] / m]
        });
        let n = part.voxels.len().max(1) as f64;
        let mean = Point3::from(part.voxels.iter().map(|v| v.coords).sum::<Vector3<f64>>() / n);
        Self { at, centroid, mean }
    }
}

/// The farthest apart two parts' voxel means may lie for [`occluded_along`], m: one object seen
/// in two pieces along its length is no longer than this (a cereal box is 30 cm).
const ALONG_MAX_SPAN: f64 = 0.4;

/// The line between two parts must turn at least this far from the image's rows and columns
/// for [`occluded_along`] to look along it, degrees: nearer, the rows (or columns) that cross a
/// thin object see both its parts on enough lines themselves.
const ALONG_MIN_TURN_DEG: f64 = 10.0;

/// One part's pixels on one image line of [`occluded_along`]: its first and last pixel along
/// the line (position, index), and the sums of the straight-line fit of inverse depth against
/// position over its pixels there (a plane's inverse depth is affine in the image coordinates
/// of a pinhole camera).
#[derive(Clone, Copy)]
struct Stretch {
    first: (f64, usize),
    last: (f64, usize),
    n: usize,
    s: f64,
    ss: f64,
    q: f64,
    sq: f64,
}

impl Stretch {
    fn add(slot: &mut Option<Self>, at: f64, i: usize, inv: f64) {
        let st = slot.get_or_insert(Self {
            first: (at, i),
            last: (at, i),
            n: 0,
            s: 0.0,
            ss: 0.0,
            q: 0.0,
            sq: 0.0,
        });
        if at < st.first.0 {
            st.first = (at, i);
        }
        if at > st.last.0 {
            st.last = (at, i);
        }
        st.n += 1;
        st.s += at;
        st.ss += at * at;
        st.q += inv;
        st.sq += at * inv;
    }
    /// The fitted depth at position `at`, m; `None` with fewer than [`ALONG_FIT_PIXELS`] pixels,
    /// without spread along the line, or where the fit runs behind the camera.
    fn depth_at(&self, at: f64) -> Option<f64> {
        let n = self.n as f64;
        let den = n * self.ss - self.s * self.s;
        if self.n < ALONG_FIT_PIXELS || den <= 1e-9 * n * n {
            return None;
        }
        let slope = (n * self.sq - self.s * self.q) / den;
        let inv = (self.q - slope * self.s) / n + slope * at;
        (inv > 0.0).then(|| 1.0 / inv)
    }
}

/// Fewest pixels of each part on a line of [`occluded_along`] for the fit of its depths.
const ALONG_FIT_PIXELS: usize = 5;

/// Fewest pixels of each part on a line of [`occluded_along`].
const ALONG_MIN_PIXELS: usize = 3;

/// Least elongation (the ratio of the principal spreads in the table plane) of the longer part
/// in [`occluded_along`]: the axis it runs on along must be defined.
const ALONG_MIN_ELONGATION: f64 = 1.5;

/// [`occluded`] along the image lines parallel to the line from `a`'s pixel centroid to `b`'s,
/// for an object lying diagonally in the image, which each image row and column crosses once
/// (that line turned at least [`ALONG_MIN_TURN_DEG`] from both, the parts' voxel means at most
/// [`ALONG_MAX_SPAN`] apart).
///
/// Lines are one pixel apart, each part's stretch on a line its pixels nearest it. A line
/// counts when `a`'s stretch ends before `b`'s begins, with a gap between; the gap's known
/// pixels must be nearer than both facing edges, as in [`occluded`]. One object runs on behind
/// the occluder when either the other part's centroid lies within `axis_tol` of the principal
/// axis, in the table plane, of the part with more voxels, elongated there ([`on_one_axis`]: a
/// rod), or the two stretches' depths, each fitted along its line, meet at the gap's middle
/// within `edge_tol` (median over the lines: a face). The facing edges' depths are no test
/// here: a rod lying obliquely to the view runs deeper behind the occluder, and a rod's or a
/// box's end, seen with its end face, bends its fit, so the rod needs the axis.
fn occluded_along(
    (a, pa): (&Part<'_>, &Pixels),
    (b, pb): (&Part<'_>, &Pixels),
    cloud: &Cloud,
    plane: &Plane,
    p: &JoinParts,
) -> bool {
    let (w, h) = (cloud.width, cloud.height);
    if pa.at.is_empty() || pb.at.is_empty() || (pa.mean - pb.mean).norm() > ALONG_MAX_SPAN {
        return false;
    }
    let (ca, cb) = (pa.centroid, pb.centroid);
    let (dx, dy) = (cb[0] - ca[0], cb[1] - ca[1]);
    let len = dx.hypot(dy);
    let turn = dy.abs().atan2(dx.abs()).to_degrees();
    if len < 2.0 || turn.min(90.0 - turn) < ALONG_MIN_TURN_DEG {
        return false;
    }
    let (d, e) = ([dx / len, dy / len], [-dy / len, dx / len]);
    let coords = |q: &[f64; 2]| {
        let (x, y) = (q[0] - ca[0], q[1] - ca[1]);
        (x * d[0] + y * d[1], x * e[0] + y * e[1])
    };
    // Lines by their offset across, rounded: a's and b's stretches on each.
    let across = |px: &Pixels| {
        px.at
            .iter()
            .map(|(q, _, _)| coords(q).1.round() as i64)
            .fold((i64::MAX, i64::MIN), |(l, u), t| (l.min(t), u.max(t)))
    };
    let ((la, ua), (lb, ub)) = (across(pa), across(pb));
    let (lo, hi) = (la.max(lb), ua.min(ub));
    if lo > hi {
        return false;
    }
    let lines = (hi - lo + 1) as usize;
    let stretches = |px: &Pixels| {
        let mut out: Vec<Option<Stretch>> = vec![None; lines];
        for (q, inv, i) in &px.at {
            let (s, t) = coords(q);
            let t = t.round() as i64;
            if (lo..=hi).contains(&t) {
                Stretch::add(&mut out[(t - lo) as usize], s, *i as usize, *inv);
            }
        }
        out
    };
    let (sa, sb) = (stretches(pa), stretches(pb));
    // The lines with a gap between the parts: (offset across, from, to, nearer than).
    let mut gaps = Vec::new();
    let mut meet = Vec::new();
    for (k, (x, y)) in sa.iter().zip(&sb).enumerate() {
        let (Some(x), Some(y)) = (x, y) else {
            continue;
        };
        if x.n < ALONG_MIN_PIXELS || y.n < ALONG_MIN_PIXELS || y.first.0 < x.last.0 + 2.0 {
            continue;
        }
        let (Some(r0), Some(r1)) = (range(cloud, x.last.1), range(cloud, y.first.1)) else {
            continue;
        };
        let mid = (x.last.0 + y.first.0) / 2.0;
        if let (Some(da), Some(db)) = (x.depth_at(mid), y.depth_at(mid)) {
            meet.push((da - db).abs());
        }
        gaps.push((
            lo + k as i64,
            x.last.0,
            y.first.0,
            r0.min(r1) - p.front_margin,
        ));
    }
    meet.sort_by(f64::total_cmp);
    if gaps.len() < p.min_lines {
        return false;
    }
    // One object runs on behind the occluder: on one axis, or one surface whose depths meet.
    let meets = meet.len() >= p.min_lines && meet[meet.len() / 2] <= p.edge_tol;
    if !(meets || on_one_axis(a, b, plane, p.axis_tol)) {
        return false;
    }
    // The pixels between, one per pixel step along the line: positions from + 1, from + 2, …
    // short of `to` by more than half a pixel.
    let pixel = |t: i64, s: f64| {
        let (x, y) = (
            ca[0] + s * d[0] + t as f64 * e[0],
            ca[1] + s * d[1] + t as f64 * e[1],
        );
        let (c, r) = (x.round(), y.round());
        (c >= 0.0 && r >= 0.0 && (c as usize) < w && (r as usize) < h)
            .then(|| r as usize * w + c as usize)
    };
    let steps = |from: f64, to: f64| ((to - 0.5 - (from + 1.0)).ceil().max(0.0)) as usize;
    let all: usize = gaps.iter().map(|g| steps(g.1, g.2)).sum();
    let between = gaps.iter().map(|&(t, from, to, near)| {
        let line = (0..steps(from, to)).filter_map(move |k| pixel(t, from + 1.0 + k as f64));
        (line, near)
    });
    filled_in_front(between, all, cloud, p.min_front_share)
}

/// Whether the part with more voxels is elongated in the table plane (principal spreads at
/// least [`ALONG_MIN_ELONGATION`] apart) and the other part's centroid lies within `tol` of its
/// principal axis there.
fn on_one_axis(a: &Part<'_>, b: &Part<'_>, plane: &Plane, tol: f64) -> bool {
    let (long, other) = if a.voxels.len() >= b.voxels.len() {
        (a, b)
    } else {
        (b, a)
    };
    if long.voxels.len() < 3 || other.voxels.is_empty() {
        return false;
    }
    let n = plane.normal;
    let u = primgrasp_cloud::geom::any_perpendicular(&n);
    let v = n.cross(&u);
    let flat = |q: &Point3<f64>| [q.coords.dot(&u), q.coords.dot(&v)];
    let mean = |q: &[Point3<f64>]| {
        let m = q.len() as f64;
        q.iter()
            .map(flat)
            .fold([0.0, 0.0], |s, f| [s[0] + f[0] / m, s[1] + f[1] / m])
    };
    let (m, c) = (mean(long.voxels), mean(other.voxels));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for q in long.voxels {
        let f = flat(q);
        let (x, y) = (f[0] - m[0], f[1] - m[1]);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    // The 2 × 2 covariance's eigenvalues and major axis.
    let (tr, det) = (sxx + syy, sxx * syy - sxy * sxy);
    let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
    let (l1, l2) = (tr / 2.0 + disc, (tr / 2.0 - disc).max(0.0));
    if l1 < ALONG_MIN_ELONGATION * ALONG_MIN_ELONGATION * l2 {
        return false;
    }
    let axis = if sxy.abs() > 1e-15 {
        let (x, y) = (l1 - syy, sxy);
        let l = x.hypot(y);
        [x / l, y / l]
    } else if sxx >= syy {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    let (dx, dy) = (c[0] - m[0], c[1] - m[1]);
    (dx * axis[1] - dy * axis[0]).abs() <= tol
}

/// Whether two parts are a container's near outer and far inner wall: one circle in the table
/// plane through their rims, its centre between them, each bending about it.
fn container(a: &Part<'_>, b: &Part<'_>, plane: &Plane, p: &JoinParts) -> bool {
    let n = plane.normal;
    let u = primgrasp_cloud::geom::any_perpendicular(&n);
    let v = n.cross(&u);
    let flat = |q: &Point3<f64>| [q.coords.dot(&u), q.coords.dot(&v)];
    // The rim band: a bowl's walls slope, but its rim is one circle.
    let top = a
        .voxels
        .iter()
        .chain(b.voxels)
        .map(|x| plane.signed_distance(x))
        .fold(f64::NEG_INFINITY, f64::max);
    let rim = |x: &&Point3<f64>| plane.signed_distance(x) >= top - p.rim_band;
    let all: Vec<[f64; 2]> = a
        .voxels
        .iter()
        .chain(b.voxels)
        .filter(rim)
        .map(flat)
        .collect();
    let Some((c, r)) = fit_circle(&all) else {
        return false;
    };
    if !(r > 0.0 && r <= p.max_radius) {
        return false;
    }
    let dist = |q: &[f64; 2]| ((q[0] - c[0]).hypot(q[1] - c[1]) - r).powi(2);
    let rms = (all.iter().map(dist).sum::<f64>() / all.len() as f64).sqrt();
    if rms > p.circle_tol {
        return false;
    }
    // Each wall on its own bends about that circle's centre (two short arcs of different
    // circles, or of an oval, fit one circle too; a second can's front bends about its own).
    for q in [a, b] {
        let own: Vec<[f64; 2]> = q.voxels.iter().filter(rim).map(flat).collect();
        match bend_about(&own, c, r) {
            Some(b) if (b - 1.0).abs() <= p.bend_tol => {}
            _ => return false,
        }
    }
    // The centre between them: the parts on opposite sides of it.
    let mean = |q: &Part<'_>| {
        let m = q.voxels.len().max(1) as f64;
        q.voxels.iter().map(flat).fold([0.0, 0.0], |s, f| {
            [s[0] + (f[0] - c[0]) / m, s[1] + (f[1] - c[1]) / m]
        })
    };
    let (da, db) = (mean(a), mean(b));
    da[0] * db[0] + da[1] * db[1] < 0.0
}

/// How much the 2-D points `q`, an arc seen of some wall, bulge away from `c`, as a fraction of
/// what an arc of the circle about `c` of radius `r` between the same angles would: the middle
/// third of the arc (by angle about `c`) against the chord between its first and last tenths.
/// An arc of that circle gives 1; an arc of a tighter circle more (a wall of another object, or
/// of an oval, that the joint circle happens to run through), a flatter one less, and one
/// bending the other way, as a second object's front does about its own centre, a negative
/// figure. None when the arc is too short to tell. No free circle is fitted to the one wall: on
/// a wall of a third of a pot's rim, in Kinect noise, that fit's centre wanders 3-20 % of the
/// radius (the learn split's pots), where this ratio stays within 12 % of 1.
fn bend_about(q: &[[f64; 2]], c: [f64; 2], r: f64) -> Option<f64> {
    if q.len() < 10 {
        return None;
    }
    // Angles about c, measured from the points' mean direction (no wrap within a wall).
    let (mx, my) = q
        .iter()
        .fold((0.0, 0.0), |s, p| (s.0 + p[0] - c[0], s.1 + p[1] - c[1]));
    let base = my.atan2(mx);
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    let polar: Vec<(f64, f64, [f64; 2])> = q
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            (wrap(dy.atan2(dx) - base), dx.hypot(dy), *p)
        })
        .collect();
    let (lo, hi) = polar
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x.0), h.max(x.0))
        });
    let span = hi - lo;
    let part = |from: f64, to: f64| -> Vec<&(f64, f64, [f64; 2])> {
        polar
            .iter()
            .filter(|x| x.0 >= lo + from * span && x.0 <= lo + to * span)
            .collect()
    };
    let (first, middle, last) = (part(0.0, 0.1), part(1.0 / 3.0, 2.0 / 3.0), part(0.9, 1.0));
    if span <= 0.0 || first.is_empty() || middle.is_empty() || last.is_empty() {
        return None;
    }
    let mean_point = |v: &[&(f64, f64, [f64; 2])]| {
        let n = v.len() as f64;
        v.iter()
            .fold([0.0, 0.0], |s, x| [s[0] + x.2[0] / n, s[1] + x.2[1] / n])
    };
    let (e0, e1) = (mean_point(&first), mean_point(&last));
    let chord = ((e0[0] + e1[0]) / 2.0 - c[0]).hypot((e0[1] + e1[1]) / 2.0 - c[1]);
    let r_mid = middle.iter().map(|x| x.1).sum::<f64>() / middle.len() as f64;
    let between = wrap((e1[1] - c[1]).atan2(e1[0] - c[0]) - (e0[1] - c[1]).atan2(e0[0] - c[0]));
    let want = r * (1.0 - (between / 2.0).cos());
    (want > 0.0).then(|| (r_mid - chord) / want)
}

/// The least-squares (Kåsa) circle through 2-D points: (centre, radius).
fn fit_circle(q: &[[f64; 2]]) -> Option<([f64; 2], f64)> {
    if q.len() < 3 {
        return None;
    }
    // Centred for conditioning: x² + y² + D x + E y + F = 0.
    let m = q.len() as f64;
    let (mx, my) = (
        q.iter().map(|p| p[0]).sum::<f64>() / m,
        q.iter().map(|p| p[1]).sum::<f64>() / m,
    );
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for p in q {
        let (x, y) = (p[0] - mx, p[1] - my);
        let row = nalgebra::Vector3::new(x, y, 1.0);
        ata += row * row.transpose();
        atb += row * (-(x * x + y * y));
    }
    let s = ata.lu().solve(&atb)?;
    let (cx, cy) = (-s[0] / 2.0, -s[1] / 2.0);
    let r2 = cx * cx + cy * cy - s[2];
    (r2 > 0.0).then(|| ([cx + mx, cy + my], r2.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level() -> Plane {
        Plane {
            normal: Vector3::z(),
            d: 0.0,
        }
    }

    /// A bowl's rim of radius `r` about (0.6, 0), voxels 0–`h` m up: the near wall's outside
    /// (the 100° of arc facing the eye at −x) and the far wall's inside; or, for `inside` false,
    /// in place of the far wall the front of a second such bowl 1 cm behind the first.
    fn walls(r: f64, h: f64, inside: bool) -> [Vec<Point3<f64>>; 2] {
        let arc = |cx: f64, from: f64, to: f64| {
            let mut v = Vec::new();
            for k in 0..=30 {
                let t = (from + (to - from) * k as f64 / 30.0).to_radians();
                for j in 0..=6 {
                    v.push(Point3::new(
                        cx + r * t.cos(),
                        r * t.sin(),
                        h * j as f64 / 6.0,
                    ));
                }
            }
            v
        };
        let far = if inside {
            arc(0.6, -50.0, 50.0)
        } else {
            arc(0.6 + 2.0 * r + 0.01, 130.0, 230.0)
        };
        [arc(0.6, 130.0, 230.0), far]
    }

    fn parts(w: &[Vec<Point3<f64>>; 2]) -> [Part<'_>; 2] {
        [0, 1].map(|k| Part {
            indices: &[],
            voxels: &w[k],
        })
    }

    #[test]
    fn a_bowls_near_outer_and_far_inner_wall_are_one_object() {
        let p = JoinParts::default();
        let cloud = Cloud::from_points(Vec::new());
        let w = walls(0.08, 0.06, true);
        let (groups, joins) = join_parts(&parts(&w), &cloud, &level(), &level(), &p);
        assert_eq!(groups, vec![vec![0, 1]]);
        assert_eq!(joins, vec![(0, 1, JoinKind::Container)]);
        // A second bowl's front behind the first (convex toward the sensor) stays apart.
        let w = walls(0.08, 0.06, false);
        let (groups, _) = join_parts(&parts(&w), &cloud, &level(), &level(), &p);
        assert_eq!(groups.len(), 2);
        // As do the walls when one is lifted 2 cm (tops not level) or moved off the circle.
        let mut w = walls(0.08, 0.06, true);
        w[1].iter_mut().for_each(|v| v.z += 0.02);
        assert_eq!(
            join_parts(&parts(&w), &cloud, &level(), &level(), &p)
                .0
                .len(),
            2
        );
        let mut w = walls(0.08, 0.06, true);
        w[1].iter_mut().for_each(|v| v.x += 0.08);
        assert_eq!(
            join_parts(&parts(&w), &cloud, &level(), &level(), &p)
                .0
                .len(),
            2
        );
    }

    /// An organized 60 × 20 cloud looking along camera z at a wall 1 m away; columns 5-19 and
    /// 40-54 are the two parts at `ranges`, and columns 20-39 are at `gap` (nearer: an occluder).
    fn occluded_scene(ranges: [f32; 2], gap: f32) -> (Cloud, [Vec<u32>; 2]) {
        let (w, h) = (60usize, 20usize);
        let mut points = Vec::with_capacity(w * h);
        let mut idx = [Vec::new(), Vec::new()];
        for r in 0..h {
            for c in 0..w {
                let z = match c {
                    5..=19 => ranges[0],
                    20..=39 => gap,
                    40..=54 => ranges[1],
                    _ => 1.0,
                };
                let (x, y) = ((c as f32 - 30.0) * 0.002 * z, (r as f32 - 10.0) * 0.002 * z);
                points.push([x, y, z]);
                match c {
                    5..=19 => idx[0].push((r * w + c) as u32),
                    40..=54 => idx[1].push((r * w + c) as u32),
                    _ => {}
                }
            }
        }
        let cloud = Cloud {
            width: w,
            height: h,
            points,
            ..Cloud::default()
        };
        (cloud, idx)
    }

    #[test]
    fn the_two_sides_of_an_object_past_a_nearer_one_are_one_object() {
        // The camera looks level (its y axis down): the table normal is −y in its frame.
        let plane_camera = Plane {
            normal: -Vector3::y(),
            d: 0.5,
        };
        let top = [Point3::new(0.5, -0.1, 0.1), Point3::new(0.5, 0.1, 0.1)];
        let p = JoinParts::default();
        let run = |ranges: [f32; 2], gap: f32, tops: [f64; 2]| {
            let (cloud, idx) = occluded_scene(ranges, gap);
            let vox = [
                vec![top[0] + Vector3::z() * (tops[0] - 0.1)],
                vec![top[1] + Vector3::z() * (tops[1] - 0.1)],
            ];
            let parts = [0, 1].map(|k| Part {
                indices: &idx[k],
                voxels: &vox[k],
            });
            join_parts(&parts, &cloud, &level(), &plane_camera, &p)
        };
        let (groups, joins) = run([1.0, 1.0], 0.8, [0.1, 0.1]);
        assert_eq!(groups, vec![vec![0, 1]]);
        assert_eq!(joins, vec![(0, 1, JoinKind::Occluded)]);
        // The table seen between them (farther, not nearer): two objects.
        assert_eq!(run([1.0, 1.0], 1.3, [0.1, 0.1]).0.len(), 2);
        // One part 10 cm behind the other: no surface runs on between them.
        assert_eq!(run([1.0, 1.1], 0.8, [0.1, 0.1]).0.len(), 2);
        // Tops 3 cm apart: two objects.
        assert_eq!(run([1.0, 1.0], 0.8, [0.1, 0.13]).0.len(), 2);
    }

    #[test]
    fn a_walls_bend_is_its_bulge_against_the_circles() {
        let arc = |cx: f64, r: f64, from: f64, to: f64| -> Vec<[f64; 2]> {
            (0..=60)
                .map(|k| {
                    let t = (from + (to - from) * k as f64 / 60.0).to_radians();
                    [cx + r * t.cos(), r * t.sin()]
                })
                .collect()
        };
        // An arc of the circle itself: 1, whatever its span.
        for span in [40.0, 100.0, 170.0] {
            let b = bend_about(
                &arc(0.6, 0.08, 180.0 - span / 2.0, 180.0 + span / 2.0),
                [0.6, 0.0],
                0.08,
            )
            .unwrap();
            assert!((b - 1.0).abs() < 0.02, "{span}: {b}");
        }
        // The walls of the test above moved 8 cm apart: each a 100° arc of 8 cm, which one
        // 11.6 cm circle fits within 3.2 mm RMS; each bulges a third more than that circle's arc.
        let near = arc(0.6, 0.08, 130.0, 230.0);
        let b = bend_about(&near, [0.64, 0.0], 0.1165).unwrap();
        assert!(b > 1.3, "{b}");
        // A front bending about its own centre beyond it, and a straight wall.
        let b = bend_about(&arc(0.8, 0.08, 130.0, 230.0), [0.6, 0.0], 0.12).unwrap();
        assert!(b < 0.0, "{b}");
        let straight: Vec<[f64; 2]> = (0..=60).map(|k| [0.52, -0.06 + 0.002 * k as f64]).collect();
        let b = bend_about(&straight, [0.6, 0.0], 0.08).unwrap();
        assert!(b.abs() < 0.05, "{b}");
        assert_eq!(bend_about(&near[..5], [0.6, 0.0], 0.08), None);
    }

    #[test]
    fn the_kasa_circle_recovers_a_known_circle_from_two_opposite_arcs() {
        let (c, r) = ([0.4, -0.1], 0.09);
        let q: Vec<[f64; 2]> = (0..40)
            .map(|k| {
                // Two arcs of 120° each, 60° gaps between.
                let t = if k < 20 {
                    -60.0 + 6.0 * k as f64
                } else {
                    120.0 + 6.0 * (k - 20) as f64
                };
                let t = f64::to_radians(t);
                [c[0] + r * t.cos(), c[1] + r * t.sin()]
            })
            .collect();
        let (fc, fr) = fit_circle(&q).unwrap();
        assert!(
            (fc[0] - c[0]).abs() < 1e-9 && (fc[1] - c[1]).abs() < 1e-9,
            "{fc:?}"
        );
        assert!((fr - r).abs() < 1e-9, "{fr}");
    }

    /// Voxels of a lying rod's visible half (radius `r`, along `dir` in the table plane) from
    /// `from` to `to` m along it, centred at `c`, on a 5 mm grid.
    fn rod(c: [f64; 2], dir: f64, r: f64, from: f64, to: f64) -> Vec<Point3<f64>> {
        let (dx, dy) = (dir.cos(), dir.sin());
        let mut v = Vec::new();
        let mut t = from;
        while t <= to {
            for k in 0..=8 {
                let a = std::f64::consts::PI * k as f64 / 8.0;
                let (across, up) = (r * a.cos(), r + r * a.sin());
                v.push(Point3::new(
                    c[0] + t * dx - across * dy,
                    c[1] + t * dy + across * dx,
                    up,
                ));
            }
            t += 0.005;
        }
        v
    }

    #[test]
    fn two_pieces_of_one_rod_lie_on_one_axis_and_two_cans_do_not() {
        let diag = 45f64.to_radians();
        // The near end (4 cm) and far stretch (10 cm) of a rod lying at 45°, 8 cm hidden.
        let near = rod([0.5, 0.0], diag, 0.02, -0.11, -0.07);
        let far = rod([0.5, 0.0], diag, 0.02, 0.01, 0.11);
        fn part(v: &[Point3<f64>]) -> Part<'_> {
            Part {
                indices: &[],
                voxels: v,
            }
        }
        assert!(on_one_axis(&part(&near), &part(&far), &level(), 0.02));
        assert!(on_one_axis(&part(&far), &part(&near), &level(), 0.02));
        // The same near end 3 cm to the side of the far stretch's axis: not one rod.
        let beside: Vec<Point3<f64>> = near
            .iter()
            .map(|p| p + Vector3::new(-0.03 * diag.sin(), 0.03 * diag.cos(), 0.0))
            .collect();
        assert!(!on_one_axis(&part(&beside), &part(&far), &level(), 0.02));
        // Two short stubs of a thicker rod, each wider than long: their axes run across the
        // line between them.
        let a = rod([0.5, 0.0], diag, 0.03, -0.1, -0.08);
        let b = rod([0.5, 0.0], diag, 0.03, 0.08, 0.1);
        assert!(!on_one_axis(&part(&a), &part(&b), &level(), 0.02));
    }
}
