//! Touching objects (beyond the paper): a cluster split at the concave creases between locally
//! convex surfaces, the idea of PCL's LCCP (Stein, Schoeler, Papon, Wörgötter, *Object
//! Partitioning using Local Convexity*, CVPR 2014), on the cluster's voxels instead of
//! supervoxels.
//!
//! Two objects that touch meet in a crease that turns inward: a can standing against a box's
//! face, two boxes side by side, a box in front of a taller one. Between two neighbouring voxels
//! p₁, p₂ with normals n₁, n₂ oriented toward the sensor, the surface is convex where
//! (n₁ − n₂)·(p₁ − p₂) > 0 and concave where it is negative. The steps:
//! 1. **Local normals**: each voxel's is the least principal axis of its neighbours within
//!    `radius` (MLS's 15 mm normals bend across a crease and hide it). The radius grows with the
//!    cluster's noise (the median spread s of the voxels about their local planes, which grows
//!    with range): a plane fitted over r to points spread by s tilts by about 2s/r, kept under
//!    half the crease angle, so noise alone makes no crease.
//! 2. **Seams**: a voxel on an edge that is concave with normals more than `crease_deg` apart.
//!    The other voxels are joined along their edges into components; each seam voxel then joins
//!    the component of its nearest non-seam neighbour, so one noisy edge across a crease does
//!    not join the two sides.
//! 3. **Guards**, each merging a part back into the neighbour it shares most edges with: a part
//!    under `min_fraction` of the cluster (noise, a mug's handle root); one spanning less than
//!    `min_height` along the table normal (a can's recessed lid); a hollow's inside (a cup's, a
//!    bowl's: most of its bent edges concave); and two parts between which fewer than
//!    `min_crease_share` of the edges turn inward (no real crease).
//! 4. **Colour**, where the cloud has it and the depth is ambiguous ([`ColourCrease`]): a concave
//!    edge shallower than `crease_deg` is still a seam when the colour changes across it by
//!    more than ΔE, and an edge with that colour change counts with the concave ones in the
//!    last guard (two objects that touch nearly flush meet in a crease whose edges are only
//!    about half concave at the voxels' scale; noise scatters neither concave turns nor colour
//!    changes along a line).
//!
//! The defaults were chosen by leave-one-scene-out cross-validation over the 45 mOSD learn
//! scans (`crates/primgrasp/examples/concave_cv.rs`; the README gives the tables); the guards'
//! thresholds are the majority rules and the stack split's 2 cm, not fitted. The colour
//! creases' two thresholds: the middle of the settings that tie on the learn scans under
//! leave-one-scene-out (`examples/colour_cv.rs`; shallower or lower ones over-split there).

use nalgebra::{Point3, Vector3};
use primgrasp_cloud::geom::{sym3_eigen, Moments};
use primgrasp_cloud::grid::CellGrid;

/// Parameters of the concave-crease split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConcaveSplit {
    /// Voxels within this distance are neighbours, and each voxel's normal is the least
    /// principal axis of its neighbours, m.
    pub radius: f64,
    /// A concave edge is a crease when its normals are more than this apart, degrees.
    pub crease_deg: f64,
    /// Each part must hold at least this fraction of the cluster's voxels.
    pub min_fraction: f64,
    /// Each part must span at least this along the table normal, m: a can's recessed lid or a
    /// box's inset panel is a thin part and stays with its object.
    pub min_height: f64,
    /// Each part must be at least this wide across, in the table plane (its narrower horizontal
    /// extent), m: a mug's handle is a thin part and stays with its mug.
    pub min_width: f64,
    /// A part whose bent edges (normals more than 5° apart) are more often concave than this
    /// fraction is a hollow's inside (a cup's or a bowl's), not an object, and stays with its
    /// object.
    pub max_concave_fraction: f64,
    /// Two parts stay apart only when at least this share of the edges between them is concave.
    pub min_crease_share: f64,
    /// Colour creases where the depth is ambiguous (`None`: depth alone): a concave edge whose
    /// normals differ by less than `crease_deg` is still a crease when the colour changes
    /// across it. Used only when the cloud has colour.
    pub colour: Option<ColourCrease>,
}

/// A shallow concave edge with a colour change across it is a crease ([`ConcaveSplit::colour`]):
/// two objects that touch nearly flush (a box whose front stands a little proud of its
/// neighbour's) meet in a crease too shallow for depth alone, and they mostly differ in colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourCrease {
    /// Such an edge's normals must still differ by more than this, degrees (a flat printed face
    /// is never a crease, whatever its colours).
    pub crease_deg: f64,
    /// The colour difference across the edge, CIE76 ΔE in L*a*b* with lightness at half weight
    /// (shading changes lightness between an object's faces).
    pub delta_e: f64,
}

impl Default for ColourCrease {
    fn default() -> Self {
        Self {
            crease_deg: 12.0,
            delta_e: 30.0,
        }
    }
}

/// CIE L*a*b* (D65) of a packed `0xAARRGGBB` sRGB colour.
pub fn lab(rgba: u32) -> [f32; 3] {
    // The sRGB transfer function's 256 values, computed once (three `powf` a voxel before).
    static LINEAR: std::sync::OnceLock<[f64; 256]> = std::sync::OnceLock::new();
    let table = LINEAR.get_or_init(|| {
        std::array::from_fn(|c| {
            let v = c as f64 / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        })
    });
    let lin = |c: u32| table[(c & 0xFF) as usize];
    let (r, g, b) = (lin(rgba >> 16), lin(rgba >> 8), lin(rgba));
    let x = (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.95047;
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    let z = (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.08883;
    let f = |t: f64| {
        if t > 216.0 / 24389.0 {
            t.cbrt()
        } else {
            (24389.0 / 27.0 * t + 16.0) / 116.0
        }
    };
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [
        (116.0 * fy - 16.0) as f32,
        (500.0 * (fx - fy)) as f32,
        (200.0 * (fy - fz)) as f32,
    ]
}

/// The colour difference [`ColourCrease::delta_e`] measures: CIE76 with lightness at half weight.
pub fn colour_difference(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    let d = [
        0.5 * (a[0] - b[0]) as f64,
        (a[1] - b[1]) as f64,
        (a[2] - b[2]) as f64,
    ];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

impl Default for ConcaveSplit {
    fn default() -> Self {
        Self {
            radius: 0.0075,
            crease_deg: 25.0,
            min_fraction: 0.08,
            min_height: 0.02,
            min_width: 0.025,
            max_concave_fraction: 0.5,
            min_crease_share: 0.5,
            colour: Some(ColourCrease::default()),
        }
    }
}

/// cos 5°: edges bent more than this count in a part's concave fraction.
const COS_BENT: f64 = 0.996_194_698_091_745_5;

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

/// Splits `points` (voxel centroids) at concave creases as seen from `viewpoint` (the sensor,
/// same frame). Returns index lists into `points`, each ascending, largest first; one list of
/// all the points when nothing splits.
///
/// The normals are local: each voxel's is the least principal axis of its neighbours within
/// `radius`, oriented toward the sensor (MLS's normals, over 15 mm, bend across a crease and
/// hide it). A voxel on a crease edge is a **seam** voxel; the other voxels are joined along
/// their edges into components, and each seam voxel then joins the component of its nearest
/// non-seam neighbour (breadth-first over the edges), so one noisy edge across a crease does not
/// join the two sides.
///
/// `colours` (each voxel's L*a*b*, [`lab`]), when given, add the colour creases of
/// [`ConcaveSplit::colour`].
pub fn split_concave(
    points: &[Point3<f64>],
    colours: Option<&[[f32; 3]]>,
    viewpoint: &Point3<f64>,
    up: &Vector3<f64>,
    params: &ConcaveSplit,
) -> Vec<Vec<u32>> {
    let n = points.len();
    let all: Vec<u32> = (0..n as u32).collect();
    if n < 10 {
        return vec![all];
    }
    let cos_crease = params.crease_deg.to_radians().cos();
    // The median spread of the voxels about their local planes at the base radius, from every
    // 8th voxel: the sensor's noise as seen at this cluster's range.
    let mut near = Vec::new();
    let base = CellGrid::new(points, params.radius);
    let mut spread: Vec<f64> = (0..n)
        .step_by(8)
        .filter_map(|i| {
            base.within(&points[i], &mut near);
            (near.len() >= 5).then(|| {
                let mut m = Moments::with_origin(points[i]);
                for &j in &near {
                    m.add(&points[j], 1.0);
                }
                sym3_eigen(&m.covariance()).values[0].max(0.0).sqrt()
            })
        })
        .collect();
    spread.sort_by(f64::total_cmp);
    let s = spread.get(spread.len() / 2).copied().unwrap_or(0.0);
    // A plane fitted over radius r to points with spread s tilts by about 2s/r: keep that under
    // half the crease angle, so that noise alone (which grows with range) makes no crease.
    let radius =
        (4.0 * s / params.crease_deg.to_radians()).clamp(params.radius, 4.0 * params.radius);
    // Neighbours (each pair's distance computed once) and local normals at that radius.
    let (flat, start) = CellGrid::new(points, radius).neighbour_lists();
    // Voxel i's neighbours but itself: its list after its first entry, itself.
    let adj = |i: usize| &flat[start[i] + 1..start[i + 1]];
    let mut normals = vec![Vector3::zeros(); n];
    for i in 0..n {
        let near = &flat[start[i]..start[i + 1]];
        let mut m = Moments::with_origin(points[i]);
        for &j in near {
            m.add(&points[j as usize], 1.0);
        }
        if near.len() >= 5 {
            let v: Vector3<f64> = sym3_eigen(&m.covariance()).vectors.column(0).into();
            normals[i] = if v.dot(&(viewpoint - points[i])) < 0.0 {
                -v
            } else {
                v
            };
        }
    }
    let colour = match (colours, &params.colour) {
        (Some(c), Some(cc)) if c.len() == n => {
            Some((c, cc.crease_deg.to_radians().cos(), cc.delta_e))
        }
        _ => None,
    };
    let mut seam = vec![false; n];
    for i in 0..n {
        for &j in adj(i) {
            let j = j as usize;
            let (ni, nj) = (normals[i], normals[j]);
            if j <= i || ni.norm_squared() == 0.0 || nj.norm_squared() == 0.0 {
                continue;
            }
            if (ni - nj).dot(&(points[i] - points[j])) >= 0.0 {
                continue;
            }
            let cos = ni.dot(&nj);
            let by_colour = colour.is_some_and(|(c, cos_colour, de)| {
                cos < cos_colour && colour_difference(&c[i], &c[j]) > de
            });
            if cos < cos_crease || by_colour {
                seam[i] = true;
                seam[j] = true;
            }
        }
    }

    let mut parent: Vec<u32> = all.clone();
    for i in 0..n {
        if seam[i] {
            continue;
        }
        for &j in adj(i) {
            if !seam[j as usize] {
                let (a, b) = (find(&mut parent, i as u32), find(&mut parent, j));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
    }
    const NONE: u32 = u32::MAX;
    let mut comp: Vec<u32> = (0..n as u32)
        .map(|i| {
            if seam[i as usize] {
                NONE
            } else {
                find(&mut parent, i)
            }
        })
        .collect();
    // Seam voxels take the component of the nearest non-seam voxel, breadth-first.
    let mut frontier: Vec<u32> = (0..n as u32)
        .filter(|&i| comp[i as usize] != NONE)
        .collect();
    while !frontier.is_empty() {
        let mut next = Vec::new();
        for &i in &frontier {
            for &j in adj(i as usize) {
                if comp[j as usize] == NONE {
                    comp[j as usize] = comp[i as usize];
                    next.push(j);
                }
            }
        }
        frontier = next;
    }
    // Seam voxels with no path to a non-seam one: one component of their own.
    for c in comp.iter_mut() {
        if *c == NONE {
            *c = n as u32;
        }
    }
    // Components under the minimum merge into the neighbour they share most edges with: first
    // by size alone, in sweeps (noise leaves many small components), then by the shape tests.
    let min = ((params.min_fraction * n as f64).ceil() as usize).max(1);
    loop {
        let mut members = std::collections::BTreeMap::<u32, Vec<u32>>::new();
        for (i, &c) in comp.iter().enumerate() {
            members.entry(c).or_default().push(i as u32);
        }
        if members.len() <= 1 {
            return vec![all];
        }
        let mut small: Vec<(usize, u32)> = members
            .iter()
            .filter(|(_, m)| m.len() < min)
            .map(|(&c, m)| (m.len(), c))
            .collect();
        if small.is_empty() {
            break;
        }
        small.sort_unstable();
        let mut merged_into = std::collections::BTreeMap::<u32, u32>::new();
        for &(_, c) in &small {
            let mut links = std::collections::BTreeMap::<u32, usize>::new();
            for &i in &members[&c] {
                for &j in adj(i as usize) {
                    let mut d = comp[j as usize];
                    while let Some(&t) = merged_into.get(&d) {
                        d = t;
                    }
                    if d != c {
                        *links.entry(d).or_default() += 1;
                    }
                }
            }
            let into = match links
                .iter()
                .max_by_key(|(&d, &k)| (k, std::cmp::Reverse(d)))
            {
                Some((&d, _)) => d,
                // Not linked to the rest by any edge: the largest component takes it.
                None => members
                    .iter()
                    .filter(|(&d, _)| d != c)
                    .max_by_key(|(&d, m)| (m.len(), std::cmp::Reverse(d)))
                    .map_or(c, |(&d, _)| d),
            };
            // Follow earlier merges of this sweep, so that no two components merge into each
            // other (a cycle; found by the property test on scattered points).
            let mut into = into;
            while let Some(&t) = merged_into.get(&into) {
                into = t;
            }
            if into != c {
                merged_into.insert(c, into);
            }
        }
        for x in comp.iter_mut() {
            while let Some(&t) = merged_into.get(x) {
                *x = t;
            }
        }
    }
    // Then the thin parts and the hollows, one at a time (a few components are left).
    loop {
        let mut size = std::collections::BTreeMap::<u32, usize>::new();
        let mut span = std::collections::BTreeMap::<u32, (f64, f64)>::new();
        for (i, &c) in comp.iter().enumerate() {
            *size.entry(c).or_default() += 1;
            let h = up.dot(&points[i].coords);
            let e = span.entry(c).or_insert((h, h));
            *e = (e.0.min(h), e.1.max(h));
        }
        if size.len() <= 1 {
            return vec![all];
        }
        // Per component, its bent internal edges: (concave, all).
        let mut bent = std::collections::BTreeMap::<u32, (usize, usize)>::new();
        for i in 0..n {
            for &j in adj(i) {
                let j = j as usize;
                let (ni, nj) = (normals[i], normals[j]);
                if j <= i
                    || comp[i] != comp[j]
                    || ni.norm_squared() == 0.0
                    || nj.norm_squared() == 0.0
                {
                    continue;
                }
                if ni.dot(&nj) < COS_BENT {
                    let e = bent.entry(comp[i]).or_default();
                    e.1 += 1;
                    if (ni - nj).dot(&(points[i] - points[j])) < 0.0 {
                        e.0 += 1;
                    }
                }
            }
        }
        let hollow = |c: &u32| {
            bent.get(c).is_some_and(|&(cc, all)| {
                all > 0 && cc as f64 > params.max_concave_fraction * all as f64
            })
        };
        // The narrower horizontal extent: the smaller principal spread of the part's points
        // projected on the table, as a width (4σ covers a uniform slab's width within 15 %).
        let narrow = |c: &u32| {
            let mut m = Moments::with_origin(points[0]);
            for (i, &k) in comp.iter().enumerate() {
                if k == *c {
                    m.add(
                        &Point3::from(points[i].coords - up * up.dot(&points[i].coords)),
                        1.0,
                    );
                }
            }
            let e = sym3_eigen(&m.covariance());
            // values ascending; the smallest is ~0 (the projection's normal), then the width.
            4.0 * e.values[1].max(0.0).sqrt() < params.min_width
        };
        let thin = |c: &u32| span[c].1 - span[c].0 < params.min_height || hollow(c) || narrow(c);
        let Some((&small, _)) = size
            .iter()
            .filter(|(c, &s)| s < min || thin(c))
            .min_by_key(|(&c, &s)| (s, c))
        else {
            break;
        };
        let mut links = std::collections::BTreeMap::<u32, usize>::new();
        for i in 0..n {
            if comp[i] != small {
                continue;
            }
            for &j in adj(i) {
                let c = comp[j as usize];
                if c != small {
                    *links.entry(c).or_default() += 1;
                }
            }
        }
        // Not linked to the rest by any edge: the largest component takes it.
        let into = match links
            .iter()
            .max_by_key(|(&c, &k)| (k, std::cmp::Reverse(c)))
        {
            Some((&c, _)) => c,
            None => *size
                .iter()
                .filter(|(&c, _)| c != small)
                .max_by_key(|(&c, &s)| (s, std::cmp::Reverse(c)))
                .map(|(c, _)| c)
                .unwrap_or(&small),
        };
        for c in comp.iter_mut() {
            if *c == small {
                *c = into;
            }
        }
    }
    // Two parts stay apart only where the edges between them mostly turn inward: a real crease.
    // Noise at range (the Kinect's depth error grows with the square of the distance) scatters
    // creases at random, whose boundaries are as often convex as concave.
    loop {
        let mut across = std::collections::BTreeMap::<(u32, u32), (usize, usize)>::new();
        for i in 0..n {
            for &j in adj(i) {
                let j = j as usize;
                let (a, b) = (comp[i], comp[j]);
                let (ni, nj) = (normals[i], normals[j]);
                if j <= i || a == b || ni.norm_squared() == 0.0 || nj.norm_squared() == 0.0 {
                    continue;
                }
                let e = across.entry((a.min(b), a.max(b))).or_default();
                e.1 += 1;
                // A colour change across the edge is evidence of a boundary as a concave turn
                // is: noise scatters neither along a line.
                if (ni - nj).dot(&(points[i] - points[j])) < 0.0
                    || colour.is_some_and(|(c, _, de)| colour_difference(&c[i], &c[j]) > de)
                {
                    e.0 += 1;
                }
            }
        }
        let weak = across
            .iter()
            .filter(|(_, &(cc, all))| (cc as f64) < params.min_crease_share * all as f64)
            .min_by(|x, y| {
                let f = |&(cc, all): &(usize, usize)| cc as f64 / all as f64;
                f(x.1).total_cmp(&f(y.1)).then(x.0.cmp(y.0))
            })
            .map(|(&k, _)| k);
        let Some((a, b)) = weak else { break };
        for c in comp.iter_mut() {
            if *c == b {
                *c = a;
            }
        }
    }
    let mut parts: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    for (i, &c) in comp.iter().enumerate() {
        parts.entry(c).or_default().push(i as u32);
    }
    let mut out: Vec<Vec<u32>> = parts.into_values().collect();
    out.sort_by_key(|p| (std::cmp::Reverse(p.len()), p[0]));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a 5 mm grid over the visible faces of an axis-aligned box, with exact normals.
    fn box_faces(
        min: [f64; 3],
        max: [f64; 3],
        faces: &[(usize, bool)],
    ) -> Vec<(Point3<f64>, Vector3<f64>)> {
        let mut out = Vec::new();
        let step = 0.005;
        for &(axis, high) in faces {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let nu = ((max[u] - min[u]) / step).round() as usize;
            let nv = ((max[v] - min[v]) / step).round() as usize;
            for a in 0..=nu {
                for b in 0..=nv {
                    let mut p = [0.0; 3];
                    p[axis] = if high { max[axis] } else { min[axis] };
                    p[u] = min[u] + a as f64 * step;
                    p[v] = min[v] + b as f64 * step;
                    let mut m = Vector3::zeros();
                    m[axis] = if high { 1.0 } else { -1.0 };
                    out.push((Point3::from(p), m));
                }
            }
        }
        out
    }

    fn split(pts: &[(Point3<f64>, Vector3<f64>)], eye: [f64; 3]) -> Vec<Vec<u32>> {
        let p: Vec<_> = pts.iter().map(|x| x.0).collect();
        split_concave(
            &p,
            None,
            &Point3::from(eye),
            &Vector3::z(),
            &ConcaveSplit::default(),
        )
    }

    #[test]
    fn a_single_box_stays_whole() {
        // Seen from -x, above: its front (-x), top (+z) and left (+y) faces, convex edges only.
        let b = box_faces(
            [0.4, -0.05, 0.0],
            [0.48, 0.05, 0.15],
            &[(0, false), (2, true), (1, true)],
        );
        assert_eq!(split(&b, [-0.3, 0.1, 0.8]).len(), 1);
    }

    #[test]
    fn a_box_in_front_of_a_taller_box_splits_at_the_concave_crease() {
        // The front box's top meets the back box's front face in a concave crease.
        let mut pts = box_faces(
            [0.40, -0.05, 0.0],
            [0.45, 0.05, 0.08],
            &[(0, false), (2, true)],
        );
        let front = pts.len();
        let back = box_faces(
            [0.45, -0.05, 0.085],
            [0.52, 0.05, 0.20],
            &[(0, false), (2, true)],
        );
        pts.extend(back);
        let parts = split(&pts, [-0.3, 0.0, 0.8]);
        assert_eq!(
            parts.len(),
            2,
            "{:?}",
            parts.iter().map(Vec::len).collect::<Vec<_>>()
        );
        // Each part is one box, up to the shared crease row.
        let in_front = |p: &Vec<u32>| p.iter().filter(|&&i| (i as usize) < front).count();
        let (a, b) = (in_front(&parts[0]), in_front(&parts[1]));
        assert!(
            a.min(b) <= 25 && a.max(b) >= front - 25,
            "{a} {b} of {front}"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Whatever the points (random blobs, any viewpoint), the parts partition them: every
        /// index exactly once, each part ascending, the largest first.
        #[test]
        fn the_parts_partition_the_points(
            pts in proptest::collection::vec((-0.1f64..0.1, -0.1f64..0.1, 0.0f64..0.2), 0..400),
            eye in (-1.0f64..1.0, -1.0f64..1.0, 0.3f64..1.5),
        ) {
            let p: Vec<Point3<f64>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            let parts = split_concave(
                &p,
                None,
                &Point3::new(eye.0, eye.1, eye.2),
                &Vector3::z(),
                &ConcaveSplit::default(),
            );
            let mut seen = vec![false; p.len()];
            for part in &parts {
                proptest::prop_assert!(part.windows(2).all(|w| w[0] < w[1]));
                for &i in part {
                    proptest::prop_assert!(!seen[i as usize]);
                    seen[i as usize] = true;
                }
            }
            proptest::prop_assert!(seen.iter().all(|&s| s));
            proptest::prop_assert!(parts.windows(2).all(|w| w[0].len() >= w[1].len()));
        }
    }
}
