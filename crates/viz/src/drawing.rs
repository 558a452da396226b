//! What to draw, in the robot base frame (REP-103: x forward, y left, z up; metres), and the
//! builders that turn the pipeline's results into it.

use crate::palette;
use crate::raster::Rgb;
use nalgebra::{Isometry3, Point3, Vector3};
use primgrasp_cloud::Cloud;
use primgrasp_grasp::{Grasp, Gripper};
use primgrasp_robot::{LinkGeometry, Robot};
use primgrasp_segment::TableScene;
use primgrasp_shape::classify::{Primitive, Shape};

/// An overlay line.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// From.
    pub a: Point3<f64>,
    /// To.
    pub b: Point3<f64>,
    /// Colour.
    pub color: Rgb,
    /// Width, px.
    pub width: i64,
}

/// A solid triangle; shaded by its normal at render time.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangle {
    /// Corners.
    pub p: [Point3<f64>; 3],
    /// Base colour.
    pub color: Rgb,
}

/// A text label anchored at a point.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// Anchor, base frame.
    pub at: Point3<f64>,
    /// ASCII text.
    pub text: String,
    /// Colour.
    pub color: Rgb,
    /// Drawn in the oblique view too (object names); else only in the top view.
    pub both_views: bool,
}

/// The robot's links as triangles in their link frames, and link poses per animation frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Animation {
    /// (link index, triangles in the link frame).
    pub parts: Vec<(usize, Vec<[Point3<f64>; 3]>)>,
    /// Link poses (base frame) per frame, indexed by link.
    pub frames: Vec<Vec<Isometry3<f64>>>,
    /// Time between frames, s.
    pub dt: f64,
    /// Tool position per frame.
    pub tool: Vec<Point3<f64>>,
    /// Colours of the parts whose index is here (the others are drawn in the robot's colour):
    /// (index into `parts`, colour). Simulated objects use it.
    pub part_colors: Vec<(usize, Rgb)>,
}

/// Everything to draw.
#[derive(Debug, Clone, Default)]
pub struct Drawing {
    /// Title, top left.
    pub title: String,
    /// Points and colours.
    pub points: Vec<(Point3<f64>, Rgb)>,
    /// Solids.
    pub triangles: Vec<Triangle>,
    /// Overlay lines.
    pub lines: Vec<Line>,
    /// Labels.
    pub labels: Vec<Label>,
    /// Legend entries.
    pub legend: Vec<(Rgb, String)>,
    /// The region the views frame (the table, the objects, the robot); the rest is clipped.
    pub focus: Option<(Point3<f64>, Point3<f64>)>,
    /// The camera's position, for the oblique view's direction.
    pub camera: Option<Point3<f64>>,
    /// For the HTML view: the robot moving along the plan.
    pub animation: Option<Animation>,
}

impl Drawing {
    /// An empty drawing with a title.
    pub fn new(title: impl Into<String>) -> Self {
        Drawing {
            title: title.into(),
            ..Default::default()
        }
    }

    /// Grows the focus region to hold `p`.
    pub fn focus_on(&mut self, p: &Point3<f64>) {
        if !p.coords.iter().all(|v| v.is_finite()) {
            return;
        }
        self.focus = Some(match self.focus {
            None => (*p, *p),
            Some((lo, hi)) => (lo.inf(p), hi.sup(p)),
        });
    }

    /// Adds a legend entry once.
    pub fn legend_entry(&mut self, color: Rgb, text: impl Into<String>) {
        let text = text.into();
        if !self.legend.iter().any(|(c, t)| *c == color && *t == text) {
            self.legend.push((color, text));
        }
    }

    /// A line.
    pub fn line(&mut self, a: Point3<f64>, b: Point3<f64>, color: Rgb, width: i64) {
        self.lines.push(Line { a, b, color, width });
    }

    /// The cloud coloured by role: table inliers, each object, removed outliers, the rest.
    /// The table and the objects set the focus.
    pub fn add_scene(&mut self, cloud: &Cloud, scene: &TableScene) {
        let n = cloud.points.len();
        // Role per point: 0 other, 1 table, 2 outlier, 3 + k object k.
        let mut role = vec![0u32; n];
        for &i in &scene.plane_inliers {
            if let Some(r) = role.get_mut(i as usize) {
                *r = 1;
            }
        }
        for (k, o) in scene.objects.iter().enumerate() {
            for &i in &o.indices {
                if let Some(r) = role.get_mut(i as usize) {
                    *r = 3 + k as u32;
                }
            }
        }
        for &i in &scene.removed_outliers {
            if let Some(r) = role.get_mut(i as usize) {
                *r = 2;
            }
        }
        let t = &scene.base_from_camera;
        // The views frame the objects (with a margin); the table only when there are none.
        let frame_role = |r: u32| {
            if scene.objects.is_empty() {
                r == 1
            } else {
                r >= 3
            }
        };
        for (p, r) in cloud.points.iter().zip(&role) {
            if !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            let q = t * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let c = match r {
                0 => palette::OTHER,
                1 => palette::TABLE,
                2 => palette::OUTLIER,
                k => palette::object(*k as usize - 3),
            };
            if frame_role(*r) {
                self.focus_on(&q);
            }
            self.points.push((q, c));
        }
        self.camera = Some(Point3::from(t.translation.vector));
        self.legend_entry(palette::TABLE, "table (plane inliers)");
        if !scene.removed_outliers.is_empty() {
            self.legend_entry(palette::OUTLIER, "removed outliers");
        }
        for (k, o) in scene.objects.iter().enumerate() {
            let top = o.bounds.base_from_box * Point3::new(0.0, 0.0, o.bounds.half_extents.z);
            self.labels.push(Label {
                at: top + Vector3::new(0.0, 0.0, 0.02),
                text: format!("object {}", o.id),
                color: palette::shade_dark(palette::object(k)),
                both_views: true,
            });
        }
        if let Some((lo, hi)) = self.focus {
            let m = Vector3::new(0.12, 0.12, 0.05);
            self.focus = Some((lo - m, hi + m));
        }
        self.add_axes(&Isometry3::identity(), 0.1);
    }

    /// REP-103 axes at `pose`: x red, y green, z blue, `len` m.
    pub fn add_axes(&mut self, pose: &Isometry3<f64>, len: f64) {
        let o = pose * Point3::origin();
        for (axis, c) in [
            (Vector3::x(), [220, 0, 0]),
            (Vector3::y(), [0, 170, 0]),
            (Vector3::z(), [0, 0, 220]),
        ] {
            self.line(o, o + pose.rotation * axis * len, c, 2);
        }
    }

    /// The fitted primitive of object `k` (its colour, darker) as a wireframe.
    pub fn add_primitive(&mut self, k: usize, object_id: usize, shape: &Shape) {
        let c = palette::shade_dark(palette::object(k));
        match &shape.primitive {
            Primitive::Sphere(s) => {
                for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
                    self.circle(&s.center, &axis, s.radius, c);
                }
            }
            Primitive::Cylinder {
                cylinder,
                middle,
                height,
                ..
            } => {
                let a = cylinder.axis.normalize();
                let lo = middle - a * (height / 2.0);
                let hi = middle + a * (height / 2.0);
                self.circle(&lo, &a, cylinder.radius, c);
                self.circle(&hi, &a, cylinder.radius, c);
                let (u, v) = perpendiculars(&a);
                for k in 0..8 {
                    let th = k as f64 * std::f64::consts::FRAC_PI_4;
                    let off = (u * th.cos() + v * th.sin()) * cylinder.radius;
                    self.line(lo + off, hi + off, c, 1);
                }
            }
            Primitive::Box {
                center,
                v0,
                v1,
                extents,
                ..
            } => {
                let z = Vector3::z();
                let h = [
                    v0 * extents.x / 2.0,
                    v1 * extents.y / 2.0,
                    z * extents.z / 2.0,
                ];
                let corner = |i: usize| {
                    let s = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
                    center + h[0] * s(0) + h[1] * s(1) + h[2] * s(2)
                };
                for i in 0..8usize {
                    for b in 0..3 {
                        let j = i | 1 << b;
                        if j != i {
                            self.line(corner(i), corner(j), c, 1);
                        }
                    }
                }
            }
        }
        self.legend_entry(
            palette::shade_dark(palette::object(k)),
            format!("object {object_id}: {}", shape.kind.name()),
        );
    }

    fn circle(&mut self, center: &Point3<f64>, axis: &Vector3<f64>, r: f64, c: Rgb) {
        let (u, v) = perpendiculars(axis);
        let n = 32;
        let at = |k: usize| {
            let th = k as f64 / n as f64 * std::f64::consts::TAU;
            center + (u * th.cos() + v * th.sin()) * r
        };
        for k in 0..n {
            self.line(at(k), at(k + 1), c, 1);
        }
    }

    /// A two-finger gripper glyph at the grasp's tool pose: the palm across the closing axis
    /// (x) at the opening Ω, the fingers along the approach (z) to g'_p, and the wrist behind.
    /// `label`, if any, is written next to it in the top view.
    pub fn add_grasp(&mut self, g: &Grasp, gripper: &Gripper, color: Rgb, label: Option<String>) {
        let segs = grasp_glyph(g, gripper);
        for (a, b) in segs {
            self.line(a, b, color, 3);
        }
        self.focus_on(&segs[3].1);
        if let Some(text) = label {
            self.labels.push(Label {
                at: segs[2].1,
                text,
                color: palette::shade_dark(color),
                both_views: false,
            });
        }
    }

    /// The robot at configuration `q` as its collision shapes, tinted `color`.
    pub fn add_robot(&mut self, robot: &Robot, q: &[f64], color: Rgb) {
        let mut poses = Vec::new();
        robot.tree.link_poses(q, &mut poses);
        for (link, tris) in robot_parts(robot) {
            let Some(pose) = poses.get(link) else {
                continue;
            };
            for t in tris {
                let p = t.map(|v| pose * v);
                for v in &p {
                    self.focus_on(v);
                }
                self.triangles.push(Triangle { p, color });
            }
        }
    }

    /// A polyline (the tool path), with dots at the marked samples.
    pub fn add_path(&mut self, pts: &[Point3<f64>], color: Rgb, marks: &[(usize, Rgb)]) {
        for w in pts.windows(2) {
            self.line(w[0], w[1], color, 2);
        }
        for &(i, c) in marks {
            if let Some(p) = pts.get(i) {
                for d in [Vector3::x(), Vector3::y(), Vector3::z()] {
                    self.line(p - d * 0.008, p + d * 0.008, c, 3);
                }
            }
        }
    }
}

/// The glyph's segments, base frame: the palm (across the closing axis x, Ω wide), the two
/// fingers (along the approach z to where the fingertips close, g'_p's depth:
/// [`Gripper::tip_depth`], shorter for wide grasps), and the wrist (6 cm back).
pub fn grasp_glyph(g: &Grasp, gripper: &Gripper) -> [(Point3<f64>, Point3<f64>); 4] {
    let t = &g.base_from_tool;
    let half = gripper.opening / 2.0;
    let palm = -gripper.palm_depth.min(gripper.pad_depth) * 0.5;
    let tip = gripper.tip_depth(g.width);
    let p = |x: f64, z: f64| t * Point3::new(x, 0.0, z);
    [
        (p(-half, palm), p(half, palm)),
        (p(-half, palm), p(-half, tip)),
        (p(half, palm), p(half, tip)),
        (p(0.0, palm), p(0.0, palm - 0.06)),
    ]
}

/// Two unit vectors perpendicular to `a` and to each other.
pub fn perpendiculars(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = a.normalize();
    let h = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = a.cross(&h).normalize();
    (u, a.cross(&u))
}

/// Each shape-carrying link's triangles in the link frame.
pub fn robot_parts(robot: &Robot) -> Vec<(usize, Vec<[Point3<f64>; 3]>)> {
    let mut out: Vec<(usize, Vec<[Point3<f64>; 3]>)> = Vec::new();
    for s in &robot.shapes {
        let local = mesh(&s.geometry);
        let tris: Vec<[Point3<f64>; 3]> = local.iter().map(|t| t.map(|v| s.origin * v)).collect();
        match out.iter_mut().find(|(l, _)| *l == s.link) {
            Some((_, v)) => v.extend(tris),
            None => out.push((s.link, tris)),
        }
    }
    out
}

/// Triangles of a link primitive in its own frame (cylinders and capsules along z).
pub fn mesh(g: &LinkGeometry) -> Vec<[Point3<f64>; 3]> {
    let mut t = Vec::new();
    match *g {
        LinkGeometry::Cuboid { half } => {
            let c = |i: usize| {
                let s = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
                Point3::new(half.x * s(0), half.y * s(1), half.z * s(2))
            };
            for [a, b, d, e] in [
                [0, 2, 6, 4],
                [1, 5, 7, 3],
                [0, 4, 5, 1],
                [2, 3, 7, 6],
                [0, 1, 3, 2],
                [4, 6, 7, 5],
            ] {
                t.push([c(a), c(b), c(d)]);
                t.push([c(a), c(d), c(e)]);
            }
        }
        LinkGeometry::Cylinder {
            radius,
            half_length,
        } => tube(&mut t, radius, -half_length, half_length, true),
        LinkGeometry::Capsule {
            radius,
            half_length,
        } => {
            tube(&mut t, radius, -half_length, half_length, false);
            ball(&mut t, radius, Point3::new(0.0, 0.0, half_length));
            ball(&mut t, radius, Point3::new(0.0, 0.0, -half_length));
        }
        LinkGeometry::Sphere { radius } => ball(&mut t, radius, Point3::origin()),
    }
    t
}

const SEGMENTS: usize = 16;

fn tube(t: &mut Vec<[Point3<f64>; 3]>, r: f64, z0: f64, z1: f64, caps: bool) {
    let at = |k: usize, z: f64| {
        let th = k as f64 / SEGMENTS as f64 * std::f64::consts::TAU;
        Point3::new(r * th.cos(), r * th.sin(), z)
    };
    for k in 0..SEGMENTS {
        t.push([at(k, z0), at(k + 1, z0), at(k + 1, z1)]);
        t.push([at(k, z0), at(k + 1, z1), at(k, z1)]);
        if caps {
            t.push([Point3::new(0.0, 0.0, z0), at(k + 1, z0), at(k, z0)]);
            t.push([Point3::new(0.0, 0.0, z1), at(k, z1), at(k + 1, z1)]);
        }
    }
}

fn ball(t: &mut Vec<[Point3<f64>; 3]>, r: f64, c: Point3<f64>) {
    let rings = 8;
    let at = |i: usize, k: usize| {
        let phi = i as f64 / rings as f64 * std::f64::consts::PI;
        let th = k as f64 / SEGMENTS as f64 * std::f64::consts::TAU;
        c + Vector3::new(phi.sin() * th.cos(), phi.sin() * th.sin(), phi.cos()) * r
    };
    for i in 0..rings {
        for k in 0..SEGMENTS {
            t.push([at(i, k), at(i + 1, k), at(i + 1, k + 1)]);
            t.push([at(i, k), at(i + 1, k + 1), at(i, k + 1)]);
        }
    }
}
