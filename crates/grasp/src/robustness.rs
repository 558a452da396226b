//! Grasp robustness (beyond the paper): the friction a two-finger grasp needs to hold its
//! primitive against gravity and against the squeeze of the fingers' own faces.
//!
//! Top and side grasps ([`finger_contacts`]): each finger's inner face ([`Gripper::inner_face`],
//! a polyline in the closing plane) turns about its knuckle until it first meets the primitive's
//! section in that plane. There the contact normal nᵢ (into the object) and the normal force
//! Nᵢ = τ / lever follow from the geometry (the stronger finger eased until the two push equally
//! along the closing axis, where the fingers give and the object settles); the friction forces fᵢ,
//! each in its contact's tangent plane, that balance Σ Nᵢ nᵢ + m g with the least total are
//! solved for, and
//!
//! μ_required = maxᵢ |fᵢ| / Nᵢ.
//!
//! A face that splays outward (the MICO's below about 1 rad) tilts the normals toward the
//! fingertips and squeezes the object out of the hand, which this counts. A finger that meets
//! the primitive fully open, or closes past it, gives μ = ∞.
//!
//! Pinch grasps close on a wall the primitive does not model; they keep the flat-pad estimate
//! ([`flat_pad_mu`]): pads square to the closing axis over [`PAD_LENGTH`] back from the
//! fingertips, where the surface normals make angles θᵢ with the closing axis, and
//! μ = maxᵢ (F sin θᵢ + m g / 2) / (F cos θᵢ) with the grip force F ([`Gripper::grip_force`]).
//! A pinch holds its object from one side, so the weight also turns it about the pads: the
//! moment m g d (d the centre of mass's lever across the closing axis) must be carried by the
//! pads' pressure shifting along the wall they overlap, at most F_tip · L for the overlap L from
//! the rim to the fingertips, where the nearly closed fingers press with their torque over the
//! knuckle's distance to the overlap's middle. Past that no friction holds the object level: it
//! swings down about the pads and slips out (a 16 cm, 0.3 kg bowl pinched 1.5 cm under its rim
//! with 13 N per finger, traced in the simulator; pinched with the pads' whole 3 cm, it holds),
//! and the grasp gives μ = ∞ ([`pinch_moment`]).
//!
//! The mass is the primitive's volume at [`DENSITY`].

use crate::{Grasp, Gripper};
use nalgebra::{Point3, Vector3};
use primgrasp_shape::classify::{Primitive, Shape};

/// How far the pads reach back from the fingertips along the approach, m (the MICO's distal
/// phalanx is 44 mm long, sheet §4; its inner face is flat over about 30 mm of it).
pub const PAD_LENGTH: f64 = 0.03;
/// The density used for a primitive's mass, kg/m³ (between a full can's 1000 and a cereal
/// box's 150).
pub const DENSITY: f64 = 500.0;
/// Standard gravity, m/s².
pub const G: f64 = 9.81;

impl Gripper {
    /// The grip force each pad presses with, N: the finger torque over the lever from the
    /// knuckle to the pads' centre (0.6 of the finger length).
    pub fn grip_force(&self) -> f64 {
        self.finger_torque / (0.6 * self.finger_length).max(1e-3)
    }
}

/// The friction coefficient `grasp` needs to hold `shape` (f64::INFINITY: it cannot).
///
/// Top and side grasps use the fingers' real faces ([`finger_contacts`]); pinch grasps, which
/// close on a wall the primitive does not model, use flat pads square to the closing axis
/// ([`flat_pad_mu`]).
pub fn mu_required(grasp: &Grasp, shape: &Shape, gripper: &Gripper) -> f64 {
    if grasp.kind == crate::GraspKind::Pinch {
        if pinch_moment(grasp, shape, gripper).is_some_and(|m| m.needed > m.capacity) {
            return f64::INFINITY;
        }
        return flat_pad_mu(grasp, shape, gripper);
    }
    match contacts_and_volume(grasp, shape, gripper) {
        Some((c, volume)) => contact_mu(&c, grasp, volume, &mass_centre(&shape.primitive), gripper),
        None => f64::INFINITY,
    }
}

/// The primitive's centre of mass (uniform density): a sphere's centre, the middle of a
/// cylinder's visible length, a box's middle.
fn mass_centre(p: &Primitive) -> Point3<f64> {
    match p {
        Primitive::Sphere(s) => s.center,
        Primitive::Cylinder { middle, .. } => *middle,
        Primitive::Box { center, .. } => *center,
    }
}

/// The flat-pad estimate: pads square to the closing axis over [`PAD_LENGTH`] back from the
/// fingertips, touching where the primitive's surface is most nearly square to them.
pub fn flat_pad_mu(grasp: &Grasp, shape: &Shape, gripper: &Gripper) -> f64 {
    let pose = grasp.base_from_tool;
    let x = pose.rotation * Vector3::x();
    let z = pose.rotation * Vector3::z();
    let f = gripper.grip_force();
    (0..=6)
        .map(|k| {
            let c = grasp.g_p_prime - z * (PAD_LENGTH * k as f64 / 6.0);
            line_mu(&shape.primitive, &c, &x, f)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The moment a pinch grasp's pads must carry against the weight, and the most they can.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinchMoment {
    /// m g times the centre of mass's lever, about the tool's y axis (square to the closing
    /// axis and the approach), N·m; the mass at [`DENSITY`].
    pub needed: f64,
    /// F_tip · L: the pads' overlap with the wall along the approach (from the primitive's top
    /// to the fingertips, at most [`PAD_LENGTH`]) times the force a nearly closed finger presses
    /// there with, its torque over the knuckle's distance to the overlap's middle, N·m.
    pub capacity: f64,
}

/// The moment about the pads of a pinch grasp on a cylinder (a cup's or bowl's wall): None for
/// other primitives. A two-finger pinch holds its object from one side; the object stays level
/// only while the pads' pressure, shifting along the overlap L, carries m g d.
pub fn pinch_moment(grasp: &Grasp, shape: &Shape, gripper: &Gripper) -> Option<PinchMoment> {
    let Primitive::Cylinder {
        cylinder,
        middle,
        height,
        ..
    } = &shape.primitive
    else {
        return None;
    };
    let rot = grasp.base_from_tool.rotation;
    let (y, up) = (rot * Vector3::y(), -(rot * Vector3::z()));
    let a = cylinder.axis.normalize();
    let r = cylinder.radius;
    let cos = a.dot(&up).abs().min(1.0);
    let top = middle.coords.dot(&up) + cos * height / 2.0 + r * (1.0 - cos * cos).sqrt();
    let overlap = (top - grasp.g_p_prime.coords.dot(&up)).clamp(0.0, PAD_LENGTH);
    let weight = Vector3::new(
        0.0,
        0.0,
        -DENSITY * std::f64::consts::PI * r * r * height * G,
    );
    let needed = (middle - grasp.g_p_prime).cross(&weight).dot(&y).abs();
    let tip_force = gripper.finger_torque / (gripper.finger_length - overlap / 2.0).max(1e-3);
    Some(PinchMoment {
        needed,
        capacity: tip_force * overlap,
    })
}

/// Where one finger first touches the primitive as it closes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerContact {
    /// The finger joint angle at the touch, rad.
    pub angle: f64,
    /// The contact point, base frame.
    pub point: Point3<f64>,
    /// The contact normal pointing into the object, base frame (unit); where the pressed finger
    /// also bears on a second point of a box ([`PAD_PRESS`]), the direction of the two normal
    /// forces' resultant.
    pub normal: Vector3<f64>,
    /// The normal force the finger presses with at its torque limit, N (with a second contact,
    /// the resultant's magnitude).
    pub force: f64,
    /// The normal's tilt from the closing axis toward the fingertips, rad: positive when the
    /// finger pushes the object out of the hand.
    pub tilt: f64,
    /// The contact patch's length in the closing plane (the face within [`PAD_SINK`] of the
    /// object), m; across it the patch is the finger's width.
    pub length: f64,
    /// The middle of that patch, base frame (the contact point where the patch is shorter than
    /// the sampling step).
    pub middle: Point3<f64>,
}

/// The two fingers' contacts for `grasp` on `shape`, from the fingers' inner faces
/// ([`Gripper::inner_face`]) turned about their knuckles until each first meets the primitive's
/// section in the closing plane (the tool frame's x–z plane). None when a finger already
/// overlaps the primitive fully open (the hand cannot get there) or closes past it.
pub fn finger_contacts(
    grasp: &Grasp,
    shape: &Shape,
    gripper: &Gripper,
) -> Option<[FingerContact; 2]> {
    contacts_and_volume(grasp, shape, gripper).map(|(c, _)| c)
}

fn contacts_and_volume(
    grasp: &Grasp,
    shape: &Shape,
    gripper: &Gripper,
) -> Option<([FingerContact; 2], f64)> {
    let pose = grasp.base_from_tool;
    let x = pose.rotation * Vector3::x();
    let z = pose.rotation * Vector3::z();
    let origin = Point3::from(pose.translation.vector);
    let (section, volume) = section(&shape.primitive, grasp, &origin, &x, &z)?;
    // A second, pressed contact only on a box: its section is the box's outline (flat faces
    // meeting at an edge, as the real box's), so what the finger presses a millimetre or two
    // past its touch is the same face. A cylinder stands for cans, cups and rings whose rims
    // are rolled, flared or hollow: on the YCB mug and the Tape ring the simulator's fingers
    // bear only on the rim where the solid cylinder has a wall below it.
    let pressed = matches!(shape.primitive, Primitive::Box { .. });
    let mut out = [None, None];
    for (k, side) in [1.0, -1.0].into_iter().enumerate() {
        let c = finger_touch(&section, gripper, side, pressed)?;
        // Normal force from the torque: τ = N · |r × n| about the knuckle.
        let arm = |p: [f64; 2], n: [f64; 2]| knuckle_arm(gripper, side, p, n).max(1e-3);
        // Pressed in, the finger bears on each contact as far as it sinks there (PAD_PRESS at
        // the touch, the rest of the gap at a second contact): N_i = κ w_i, with κ from the
        // torque, Σ N_i |r_i × n_i| = τ. The two act as one contact along their resultant.
        let (p2, n2, force) = match c.second {
            Some((sink, sp, sn)) => {
                let (w1, w2) = (PAD_PRESS, sink);
                let kappa =
                    gripper.finger_torque / (w1 * arm(c.point, c.normal) + w2 * arm(sp, sn));
                let v = [
                    kappa * (w1 * c.normal[0] + w2 * sn[0]),
                    kappa * (w1 * c.normal[1] + w2 * sn[1]),
                ];
                let f = v[0].hypot(v[1]);
                let w = w2 / (w1 + w2);
                (
                    [
                        c.point[0] + w * (sp[0] - c.point[0]),
                        c.point[1] + w * (sp[1] - c.point[1]),
                    ],
                    [v[0] / f, v[1] / f],
                    f,
                )
            }
            None => (
                c.point,
                c.normal,
                gripper.finger_torque / arm(c.point, c.normal),
            ),
        };
        let point = origin + x * p2[0] + z * p2[1];
        let normal = (x * n2[0] + z * n2[1]).normalize();
        let tilt = n2[1].atan2(n2[0].abs());
        out[k] = Some(FingerContact {
            angle: c.angle,
            point,
            normal,
            force,
            tilt,
            length: c.length,
            middle: if c.middle[0].is_finite() {
                origin + x * c.middle[0] + z * c.middle[1]
            } else {
                point
            },
        });
    }
    Some(([out[0]?, out[1]?], volume))
}

/// The friction the two contacts need to carry the primitive's weight and the squeeze of tilted
/// normals: the friction forces fᵢ (in each contact's tangent plane) that balance
/// Σ Nᵢ nᵢ + m g with the least total; the normal forces Nᵢ are the fingers' torque-limited
/// forces, the stronger one eased until the two push equally along the closing axis.
///
/// Two contacts leave the object free to turn about the line through them. An object whose
/// centre of mass hangs below that line settles tilted; the weight's moment M about the line
/// that is left once it has turned [`SETTLE_TILT_DEG`] (all of it where the centre of mass lies
/// level with the line, beside it: a lying can grasped off its middle) is carried by the pads'
/// torsional friction alone: at most μ Nᵢ ρᵢ about each normal, ρᵢ the mean lever of the
/// patch, evenly pressed (the finger's width by [`FingerContact::length`]; w / 4 for a line
/// across the pad). Shared so that both pads use the same fraction
/// s = |M| / Σ ρᵢ Nᵢ |nᵢ · ê| of their limit, and combined with the force
/// on the pad's limit ellipse: μ = maxᵢ √((|fᵢ| / Nᵢ)² + s²).
fn contact_mu(
    c: &[FingerContact; 2],
    grasp: &Grasp,
    volume: f64,
    com: &Point3<f64>,
    gripper: &Gripper,
) -> f64 {
    let x = grasp.base_from_tool.rotation * Vector3::x();
    let y = grasp.base_from_tool.rotation * Vector3::y();
    let weight = Vector3::new(0.0, 0.0, -DENSITY * volume * G);
    // The fingers give along the closing axis, so the object settles where their pushes along
    // it balance: the weaker finger presses at its torque limit and the stronger one only as
    // hard. Two torque limits seldom give equal forces, and unbalanced, parallel faces could
    // not be held by friction at all, whose forces lie in the faces; so friction balances the
    // rest across the closing axis, and the fingers' give along it.
    let along = |k: usize| c[k].normal.dot(&x).abs().max(1e-9);
    let push = (c[0].force * along(0)).min(c[1].force * along(1));
    let n = [push / along(0), push / along(1)];
    let r = c[0].normal * n[0] + c[1].normal * n[1] + weight;
    let t = |n: &Vector3<f64>| y.cross(n).normalize();
    // The balance in the plane across the closing axis (tool y and z): the least-norm
    // friction forces, f = Bᵀ (B Bᵀ)⁻¹ b.
    let z = x.cross(&y);
    let cols = [t(&c[0].normal), y, t(&c[1].normal), y];
    let b_mat = nalgebra::Matrix2x4::from_fn(|i, j| if i == 0 { y } else { z }.dot(&cols[j]));
    let rhs = nalgebra::Vector2::new(-y.dot(&r), -z.dot(&r));
    let Some(inv) = (b_mat * b_mat.transpose()).try_inverse() else {
        return f64::INFINITY;
    };
    let f = b_mat.transpose() * (inv * rhs);
    if (b_mat * f - rhs).norm() > 1e-6 * (1.0 + rhs.norm()) {
        return f64::INFINITY;
    }
    let m0 = (f[0] * f[0] + f[1] * f[1]).sqrt() / n[0];
    let m1 = (f[2] * f[2] + f[3] * f[3]).sqrt() / n[1];
    let Some(line) = (c[1].middle - c[0].middle).try_normalize(1e-9) else {
        return m0.max(m1);
    };
    // The weight across the line, and the centre of mass's lever in the plane square to it:
    // `below` the line along that weight, `beside` it across. Turned by θ, the object's weight
    // has the moment m g (beside cos θ − below sin θ) about the line: one hung below it settles
    // where that is nil, tilted; the pads need carry only what is left at SETTLE_TILT_DEG.
    let across = weight - line * weight.dot(&line);
    let Some(down) = across.try_normalize(1e-9) else {
        return m0.max(m1);
    };
    let lever = com - c[0].middle;
    let lever = lever - line * lever.dot(&line);
    let below = lever.dot(&down);
    let beside = (lever - down * below).norm();
    let (sin, cos) = SETTLE_TILT_DEG.to_radians().sin_cos();
    let moment = across.norm() * (beside * cos - below * sin).max(0.0);
    let rho = |k: usize| torsion_lever(gripper.finger_width, c[k].length);
    let capacity =
        rho(0) * n[0] * c[0].normal.dot(&line).abs() + rho(1) * n[1] * c[1].normal.dot(&line).abs();
    if moment > 0.0 && capacity <= 0.0 {
        return f64::INFINITY;
    }
    let s = if moment > 0.0 { moment / capacity } else { 0.0 };
    m0.hypot(s).max(m1.hypot(s))
}

/// How far a held object may turn in the hand about the line through its two contacts, degrees:
/// the simulator's tipped threshold (`primgrasp_sim::judge::TIPPED_DEG`).
pub const SETTLE_TILT_DEG: f64 = 20.0;

/// The section of the primitive by the closing plane (through `origin`, spanned by the unit
/// vectors `x` and `z`), as a convex polygon of [x, z] points in that frame in order of angle
/// about an interior point; and the primitive's volume. None when the plane misses it within
/// the fingers' reach.
fn section(
    p: &Primitive,
    grasp: &Grasp,
    origin: &Point3<f64>,
    x: &Vector3<f64>,
    z: &Vector3<f64>,
) -> Option<(Vec<[f64; 2]>, f64)> {
    // An interior point: the middle of the first closing line, from the fingertips back toward
    // the palm, that crosses the primitive by at least [`GRAZE`]. (One that only grazes it,
    // fingertips closing just at a can's far side, leaves that point on the boundary, and the
    // rays along the tangent miss.)
    let (c0, volume) = (0..=20).find_map(|k| {
        let c = grasp.g_p_prime - z * (0.005 * k as f64);
        crossing_t(p, &c, x)
            .filter(|h| h.t_out - h.t_in >= GRAZE)
            .map(|h| (c + x * ((h.t_in + h.t_out) / 2.0), h.volume))
    })?;
    let mut poly = Vec::with_capacity(SECTION_RAYS);
    for k in 0..SECTION_RAYS {
        let a = std::f64::consts::TAU * k as f64 / SECTION_RAYS as f64;
        let d = x * a.cos() + z * a.sin();
        let h = crossing_t(p, &c0, &d)?;
        let q = c0 + d * h.t_out.max(0.0);
        poly.push([(q - origin).dot(x), (q - origin).dot(z)]);
    }
    Some((poly, volume))
}

/// The shortest chord of a closing line through a section that [`section`] takes for the
/// section's interior, m.
const GRAZE: f64 = 1e-4;

/// Rays cast to trace a section (every 2°).
const SECTION_RAYS: usize = 180;

/// One finger's first touch in the closing plane, in the tool frame's [x, z].
struct Touch {
    angle: f64,
    point: [f64; 2],
    normal: [f64; 2],
    /// How much of the face lies within [`PAD_SINK`] of the section at the touch, m, and the
    /// middle of that part.
    length: f64,
    middle: [f64; 2],
    /// A second contact, pressed [`PAD_PRESS`] in at the touch ([`second_contact`]): its
    /// penetration, point and normal.
    second: Option<(f64, [f64; 2], [f64; 2])>,
}

/// How far a finger stalled at its torque limit sinks into what it grips, m: the simulator's
/// fingers sink 1.5-2.1 mm into a gripped box at the MICO's 1 N·m (its contact stiffness; a
/// rubber-faced pad as much). A feature of the face that the touch leaves nearer the object
/// than this presses on it too.
pub const PAD_PRESS: f64 = 0.002;

/// How far a second contact's normal must turn from the first's to count as another contact,
/// degrees (nearer, it is the same contact's patch running on along the face).
pub const SECOND_CONTACT_DEG: f64 = 10.0;

/// The +x finger (`side` = 1) or its mirror (−1): its inner face at joint angle `q`.
pub(crate) fn face_at(g: &Gripper, side: f64, q: f64) -> [[f64; 2]; 8] {
    turned(g, &g.inner_face, side, q)
}

/// A polyline of the finger given at `inner_face_angle` (its face, or one phalanx's), turned to
/// joint angle `q`, on the `side` finger.
fn turned<const N: usize>(g: &Gripper, face: &[[f64; 2]; N], side: f64, q: f64) -> [[f64; 2]; N] {
    let (s, c) = (q - g.inner_face_angle).sin_cos();
    let (kx, kz) = (g.knuckle[0], g.knuckle[1]);
    face.map(|[px, pz]| {
        // Closing turns the fingertip toward the closing axis: about the knuckle, by q.
        let (rx, rz) = (px - kx, pz - kz);
        let (qx, qz) = (rx * c - rz * s, rx * s + rz * c);
        [side * (kx + qx), kz + qz]
    })
}

/// The unit normal of the segment `a`–`b`, turned toward `centroid`: into the object for an
/// edge of its section, and from the finger into the object for a segment of the face.
fn toward(a: [f64; 2], b: [f64; 2], centroid: [f64; 2]) -> [f64; 2] {
    let n = [-(b[1] - a[1]), b[0] - a[0]];
    let len = (n[0] * n[0] + n[1] * n[1]).sqrt().max(1e-12);
    let n = [n[0] / len, n[1] / len];
    if (centroid[0] - a[0]) * n[0] + (centroid[1] - a[1]) * n[1] < 0.0 {
        [-n[0], -n[1]]
    } else {
        n
    }
}

/// |r × n| for the point `p` of the `side` finger and the normal `n`, r from the knuckle: the
/// lever of a normal force about the finger joint, and how fast `p` closes along `n` per radian.
fn knuckle_arm(g: &Gripper, side: f64, p: [f64; 2], n: [f64; 2]) -> f64 {
    let r = [p[0] - side * g.knuckle[0], p[1] - g.knuckle[1]];
    (r[0] * n[1] - r[1] * n[0]).abs()
}

/// The finger's first touch on the convex polygon `poly` as it closes from 0 to its closed
/// limit (1.35 rad, where the MICO's fingertips meet); None when it overlaps at 0 or never
/// touches.
fn finger_touch(poly: &[[f64; 2]], g: &Gripper, side: f64, pressed: bool) -> Option<Touch> {
    const CLOSED: f64 = 1.35;
    let hull = Hull::of(poly);
    let every: Vec<u32> = (0..poly.len() as u32).collect();
    if overlaps_within(poly, &hull, &face_at(g, side, 0.0), &every) {
        return None;
    }
    let step = 0.01;
    // The first grid angle at which the face overlaps. Closing turns every face point about the
    // knuckle, so a point r from it moves no farther than `r · Δq`: from an angle at which the
    // face is clear of the section, no grid angle within [`clearance_angle`] can overlap, and the
    // scan skips them (the same angle as testing every grid step, at a fraction of the tests).
    let radius = g
        .inner_face
        .map(|[px, pz]| (px - g.knuckle[0]).hypot(pz - g.knuckle[1]));
    let reach = radius.iter().copied().fold(0.0, f64::max).max(1e-9);
    let rates = segment_rates(&radius);
    let last = (CLOSED / step).ceil() as usize;
    let mut k = 1;
    let mut hi = loop {
        if k > last {
            return None;
        }
        let q = k as f64 * step;
        let face = face_at(g, side, q);
        if overlaps_within(poly, &hull, &face, &every) {
            break q;
        }
        let clear = (clearance_angle(poly, &hull, &face, &rates) / step).floor();
        k += if clear.is_finite() && clear >= 1.0 {
            clear as usize
        } else {
            1
        };
    };
    let mut lo = hi - step;
    // Within [lo, hi] no face point moves farther than `reach · step` from where it is at lo,
    // so a face segment there can cross only the section's edges whose boxes meet the face's box
    // at lo grown by that much: the bisection tests those alone (the same answers).
    let near = {
        let (flo, fhi) = bounds(&face_at(g, side, lo));
        let m = reach * step * 1.01 + 1e-12;
        let n = poly.len();
        (0..n as u32)
            .filter(|&i| {
                let (a, b) = (poly[i as usize], poly[(i as usize + 1) % n]);
                a[0].max(b[0]) >= flo[0] - m
                    && a[0].min(b[0]) <= fhi[0] + m
                    && a[1].max(b[1]) >= flo[1] - m
                    && a[1].min(b[1]) <= fhi[1] + m
            })
            .collect::<Vec<u32>>()
    };
    let hits = |q: f64| overlaps_within(poly, &hull, &face_at(g, side, q), &near);
    for _ in 0..30 {
        let mid = (lo + hi) / 2.0;
        if hits(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let face = face_at(g, side, lo);
    let (length, middle) = contact_patch(poly, &face);
    let centroid = hull.centre;
    // The closest pair of features: an object vertex against a face segment (the face's
    // normal), or a face vertex against an object edge (the edge's normal).
    let mut best = (f64::INFINITY, [0.0, 0.0], [0.0, 0.0]);
    for w in face.windows(2) {
        let (a, b) = (w[0], w[1]);
        let n = toward(a, b, centroid);
        for p in poly {
            // The root only for a candidate: d² < best² wherever d < best.
            let (d2, foot) = point_segment_sq(*p, a, b);
            if d2 > best.0 * best.0 {
                continue;
            }
            let d = d2.sqrt();
            if d < best.0 {
                best = (d, [(p[0] + foot[0]) / 2.0, (p[1] + foot[1]) / 2.0], n);
            }
        }
    }
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let n = toward(a, b, centroid);
        for p in &face {
            let (d2, foot) = point_segment_sq(*p, a, b);
            if d2 > best.0 * best.0 {
                continue;
            }
            let d = d2.sqrt();
            if d < best.0 - 1e-9 {
                best = (d, [(p[0] + foot[0]) / 2.0, (p[1] + foot[1]) / 2.0], n);
            }
        }
    }
    let second = if pressed {
        let rate1 = knuckle_arm(g, side, best.1, best.2);
        second_contact(poly, g, side, lo, centroid, best.1, best.2, rate1)
    } else {
        None
    };
    Some(Touch {
        angle: hi,
        point: best.1,
        normal: best.2,
        length,
        middle,
        second,
    })
}

/// The finger's second contact: the vertex of one phalanx's face ([`Gripper::phalanges`], at
/// joint angle `q`) that the finger, turned on until it sinks [`PAD_PRESS`] at its touch (at
/// `first_point`, normal `first`, closing on the object at `rate1` m/rad), presses deepest into
/// an edge of the section `poly`; on the other phalanx than the touch's (a convex link meets a
/// convex object in one patch, with one normal), and with the edge's normal more than
/// [`SECOND_CONTACT_DEG`] from the touch's. Its sink then, point and normal. A splayed finger
/// pressed on a box's top edge with its proximal phalanx also presses the upper end of its
/// distal phalanx on the box's side, just below the edge (traced in the simulator).
///
/// The mirror pair, an object vertex pressed into the other phalanx's face, is left out: in
/// `eval grasps --runs 3` it changed 33 of 558 views and held 536 where this holds 539.
#[allow(clippy::too_many_arguments)]
fn second_contact(
    poly: &[[f64; 2]],
    g: &Gripper,
    side: f64,
    q: f64,
    centroid: [f64; 2],
    first_point: [f64; 2],
    first: [f64; 2],
    rate1: f64,
) -> Option<(f64, [f64; 2], [f64; 2])> {
    const DQ: f64 = 1e-4;
    let links = g.phalanges.map(|f| turned(g, &f, side, q));
    let near = |f: &[[f64; 2]; 7]| {
        f.windows(2)
            .map(|w| point_segment_sq(first_point, w[0], w[1]).0)
            .fold(f64::INFINITY, f64::min)
    };
    // The touch is on the phalanx whose face passes nearer its point; search the other.
    let other_link = if near(&links[0]) <= near(&links[1]) {
        1
    } else {
        0
    };
    let face = links[other_link];
    let ahead = turned(g, &g.phalanges[other_link], side, q + DQ);
    let turn = PAD_PRESS / rate1.max(1e-9);
    let cos_max = SECOND_CONTACT_DEG.to_radians().cos();
    let other = |n: [f64; 2]| n[0] * first[0] + n[1] * first[1] < cos_max;
    let mut best: Option<(f64, [f64; 2], [f64; 2])> = None;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let n = toward(a, b, centroid);
        if !other(n) {
            continue;
        }
        for (p, p1) in face.iter().zip(&ahead) {
            let (d2, f) = point_segment_sq(*p, a, b);
            // How fast the vertex moves into the object, along the edge's inward normal n.
            let rate = ((p1[0] - p[0]) * n[0] + (p1[1] - p[1]) * n[1]) / DQ;
            let (gap, sink) = (d2.sqrt(), rate * turn - d2.sqrt());
            // Its point on the object must lie more than PAD_SINK from the touch's: a corner
            // of the object in the crease between the phalanges bears on both through itself,
            // as one contact.
            let apart = (f[0] - first_point[0]).hypot(f[1] - first_point[1]) > PAD_SINK;
            if apart && gap <= PAD_PRESS && sink > 0.0 && best.is_none_or(|b| sink > b.0) {
                best = Some((sink, [(p[0] + f[0]) / 2.0, (p[1] + f[1]) / 2.0], n));
            }
        }
    }
    best
}

/// How far a pressed pad sinks into what it grips, m: the contact patch is the part of the
/// face within this of the object (the simulator's fingers sink about 1 mm at its contact
/// stiffness; a rubber-faced pad as much).
pub const PAD_SINK: f64 = 0.001;

/// The length of the polyline `face` within [`PAD_SINK`] of the closed polygon `poly`'s
/// boundary, and the middle of that part (the touch's nearest point where none is that near):
/// a flat face on a flat side touches along the whole overlap, a face on an edge or a curve over
/// a few millimetres.
fn contact_patch(poly: &[[f64; 2]], face: &[[f64; 2]]) -> (f64, [f64; 2]) {
    const STEP: f64 = 0.0005;
    let (mut length, mut sum) = (0.0, [0.0, 0.0]);
    let mut edges: Vec<([f64; 2], [f64; 2])> = Vec::new();
    for w in face.windows(2) {
        let (a, b) = (w[0], w[1]);
        // Only the section's edges that come within PAD_SINK of this segment's bounding box
        // can be within it of a point on the segment.
        let lo = [a[0].min(b[0]), a[1].min(b[1])];
        let hi = [a[0].max(b[0]), a[1].max(b[1])];
        edges.clear();
        edges.extend(
            (0..poly.len())
                .map(|i| (poly[i], poly[(i + 1) % poly.len()]))
                .filter(|(a, b)| {
                    a[0].max(b[0]) >= lo[0] - PAD_SINK
                        && a[0].min(b[0]) <= hi[0] + PAD_SINK
                        && a[1].max(b[1]) >= lo[1] - PAD_SINK
                        && a[1].min(b[1]) <= hi[1] + PAD_SINK
                }),
        );
        if edges.is_empty() {
            continue;
        }
        let near = |p: [f64; 2]| {
            edges
                .iter()
                .any(|(a, b)| point_segment(p, *a, *b).0 <= PAD_SINK)
        };
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (len / STEP).ceil().max(1.0) as usize;
        for k in 0..n {
            let t = (k as f64 + 0.5) / n as f64;
            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            if near(p) {
                let dl = len / n as f64;
                length += dl;
                sum = [sum[0] + p[0] * dl, sum[1] + p[1] * dl];
            }
        }
    }
    if length > 0.0 {
        (length, [sum[0] / length, sum[1] / length])
    } else {
        (0.0, [f64::NAN, f64::NAN])
    }
}

/// The mean distance from the middle of an evenly pressed `a` × `b` rectangle to its points:
/// the lever of the most torque its friction resists, per unit of μ N. With d = √(a² + b²),
/// d / 6 + a² / (12 b) · ln((b + d) / a) + b² / (12 a) · ln((a + d) / b); a / 4 for a line.
pub fn torsion_lever(a: f64, b: f64) -> f64 {
    let (a, b) = (a.max(b), a.min(b));
    if a <= 0.0 {
        return 0.0;
    }
    if b <= 1e-12 * a {
        return a / 4.0;
    }
    let d = a.hypot(b);
    d / 6.0 + a * a / (12.0 * b) * ((b + d) / a).ln() + b * b / (12.0 * a) * ((a + d) / b).ln()
}

/// The distance from `p` to the segment `a`–`b`, and the nearest point.
fn point_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, [f64; 2]) {
    let (d2, f) = point_segment_sq(p, a, b);
    (d2.sqrt(), f)
}

/// The squared distance from `p` to the segment `a`–`b`, and the nearest point (the square
/// root is monotone, so the nearest of many needs one root, not one each).
fn point_segment_sq(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, [f64; 2]) {
    let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dz * dz;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dz) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let f = [a[0] + t * dx, a[1] + t * dz];
    ((p[0] - f[0]).powi(2) + (p[1] - f[1]).powi(2), f)
}

/// How fast, m/rad, the points of each segment of a finger face move as it turns (its farther
/// end's distance from the knuckle, `radius`: along a segment the distance from a point is
/// greatest at an end), and each vertex's as an end of either segment beside it.
fn segment_rates(radius: &[f64; 8]) -> ([f64; 7], [f64; 8]) {
    let seg: [f64; 7] = std::array::from_fn(|s| radius[s].max(radius[s + 1]).max(1e-9));
    let vertex: [f64; 8] = std::array::from_fn(|j| seg[j.saturating_sub(1)].max(seg[j.min(6)]));
    (seg, vertex)
}

/// The least angle, rad, through which the finger face `face` (clear of the convex polygon
/// `poly`) must turn about the knuckle before it can meet it: for each face segment, its distance
/// to the polygon over the fastest its points move ([`segment_rates`]). A segment's distance is
/// the least of a polygon vertex's to it and of its ends' to the polygon's edges, so the least
/// over those pairs, each over its rate, is the bound. It is at least the face's distance from
/// the polygon over the fastest point's rate, the bound the scan took before (2026-12-25), and
/// larger wherever the nearest part of the face is nearer the knuckle than the fingertip.
///
/// A pair is measured only where the distance between their bounding boxes, which no pair
/// inside them can beat, over the rate, is below the least angle found so far. Both loops start
/// at the section's vertex in the face's direction from the section's centre, so that the least
/// found so far is small from the first pairs on.
fn clearance_angle(
    poly: &[[f64; 2]],
    hull: &Hull,
    face: &[[f64; 2]; 8],
    (seg_rate, vertex_rate): &([f64; 7], [f64; 8]),
) -> f64 {
    let (flo, fhi) = bounds(face);
    let n = poly.len();
    let first = hull.vertex_toward([(flo[0] + fhi[0]) / 2.0, (flo[1] + fhi[1]) / 2.0], n);
    let order = || (first..n).chain(0..first);
    // The squared distance between the boxes [alo, ahi] and [blo, bhi].
    let gap = |alo: [f64; 2], ahi: [f64; 2], blo: [f64; 2], bhi: [f64; 2]| {
        let dx = (blo[0] - ahi[0]).max(alo[0] - bhi[0]).max(0.0);
        let dz = (blo[1] - ahi[1]).max(alo[1] - bhi[1]).max(0.0);
        dx * dx + dz * dz
    };
    let inv2 = |r: f64| 1.0 / (r * r);
    let seg_inv2 = seg_rate.map(inv2);
    let vertex_inv2 = vertex_rate.map(inv2);
    // The fastest segment's: a lower bound of every pair's over the face's whole box.
    let fastest = seg_inv2.iter().copied().fold(f64::INFINITY, f64::min);
    let boxes: [([f64; 2], [f64; 2]); 7] = std::array::from_fn(|s| {
        let (a, b) = (face[s], face[s + 1]);
        (
            [a[0].min(b[0]), a[1].min(b[1])],
            [a[0].max(b[0]), a[1].max(b[1])],
        )
    });
    // The least squared angle found so far.
    let mut best = f64::INFINITY;
    for i in order() {
        let p = poly[i];
        if gap(p, p, flo, fhi) * fastest >= best {
            continue;
        }
        for (s, (lo, hi)) in boxes.iter().enumerate() {
            if gap(p, p, *lo, *hi) * seg_inv2[s] >= best {
                continue;
            }
            best = best.min(point_segment_sq(p, face[s], face[s + 1]).0 * seg_inv2[s]);
        }
    }
    for i in order() {
        let (a, b) = (poly[i], poly[if i + 1 == n { 0 } else { i + 1 }]);
        let lo = [a[0].min(b[0]), a[1].min(b[1])];
        let hi = [a[0].max(b[0]), a[1].max(b[1])];
        if gap(lo, hi, flo, fhi) * fastest >= best {
            continue;
        }
        for (j, p) in face.iter().enumerate() {
            if gap(lo, hi, *p, *p) * vertex_inv2[j] >= best {
                continue;
            }
            best = best.min(point_segment_sq(*p, a, b).0 * vertex_inv2[j]);
        }
    }
    best.sqrt()
}

/// Whether the polyline `face` meets the convex polygon `poly` (a vertex inside, or two edges
/// crossing).
#[cfg(test)]
fn overlaps(poly: &[[f64; 2]], face: &[[f64; 2]]) -> bool {
    let every: Vec<u32> = (0..poly.len() as u32).collect();
    overlaps_within(poly, &Hull::of(poly), face, &every)
}

/// The bounding box of `points`: (min, max) corners.
fn bounds(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    points.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

/// What [`overlaps_within`] needs of a convex polygon besides its vertices: its bounding box,
/// and an interior point to find the edge a face point lies beyond.
struct Hull {
    lo: [f64; 2],
    hi: [f64; 2],
    centre: [f64; 2],
}

impl Hull {
    /// The index of the vertex (of `n`, traced in order of angle from the start at +x) in the
    /// direction of `p` from the centre.
    fn vertex_toward(&self, p: [f64; 2], n: usize) -> usize {
        let turn = (p[1] - self.centre[1]).atan2(p[0] - self.centre[0]);
        ((turn.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU * n as f64) as usize)
            .min(n.saturating_sub(1))
    }

    fn of(poly: &[[f64; 2]]) -> Hull {
        let (lo, hi) = bounds(poly);
        let n = poly.len().max(1) as f64;
        let sum = poly
            .iter()
            .fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]]);
        Hull {
            lo,
            hi,
            centre: [sum[0] / n, sum[1] / n],
        }
    }
}

/// [`overlaps`] with the polygon's [`Hull`] given: a face point outside its box is not inside
/// the polygon, and a face segment whose box misses it crosses no edge. A point inside the box
/// is inside the polygon when no edge has it on the other side from the rest (the edges are
/// tried from the one in its direction from the centre, where an outside point's are: the
/// polygon's vertices run in order of angle, as [`section`] traces them). Crossings are sought
/// only with the edges `edges` (edge i runs from vertex i to the next): all of them, or those
/// that can meet the face at all.
fn overlaps_within(poly: &[[f64; 2]], hull: &Hull, face: &[[f64; 2]], edges: &[u32]) -> bool {
    let (lo, hi) = (&hull.lo, &hull.hi);
    let in_box = |p: &[f64; 2]| p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1];
    let n = poly.len();
    let inside = |p: [f64; 2]| {
        let first = hull.vertex_toward(p, n);
        let mut sign = 0.0;
        for j in 0..n {
            let i = (first + j) % n;
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let c = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
            if c.abs() < 1e-15 {
                continue;
            }
            if sign == 0.0 {
                sign = c.signum();
            } else if c.signum() != sign {
                return false;
            }
        }
        true
    };
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Two segments cross only where their bounding boxes overlap: the face segments that reach
    // the polygon's box, each with its box, and an edge tried against them only where its box
    // meets the union of theirs (any crossing is found: the same answer as every pair).
    let segs: Vec<(usize, [f64; 4])> = face
        .windows(2)
        .enumerate()
        .filter_map(|(k, w)| {
            let (x0, x1) = (w[0][0].min(w[1][0]), w[0][0].max(w[1][0]));
            let (z0, z1) = (w[0][1].min(w[1][1]), w[0][1].max(w[1][1]));
            (!(x1 < lo[0] || x0 > hi[0] || z1 < lo[1] || z0 > hi[1]))
                .then_some((k, [x0, x1, z0, z1]))
        })
        .collect();
    let Some(all) = segs.iter().map(|s| s.1).reduce(|a, b| {
        [
            a[0].min(b[0]),
            a[1].max(b[1]),
            a[2].min(b[2]),
            a[3].max(b[3]),
        ]
    }) else {
        return false;
    };
    for &i in edges {
        let i = i as usize;
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let (ex0, ex1) = (a[0].min(b[0]), a[0].max(b[0]));
        let (ez0, ez1) = (a[1].min(b[1]), a[1].max(b[1]));
        if ex1 < all[0] || ex0 > all[1] || ez1 < all[2] || ez0 > all[3] {
            continue;
        }
        for &(k, [x0, x1, z0, z1]) in &segs {
            if ex1 < x0 || ex0 > x1 || ez1 < z0 || ez0 > z1 {
                continue;
            }
            let (p, q) = (face[k], face[k + 1]);
            let (d1, d2) = (cross(a, b, p), cross(a, b, q));
            let (d3, d4) = (cross(p, q, a), cross(p, q, b));
            if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
                return true;
            }
        }
    }
    // A face point inside (its segment reaches the box, so `segs` is not empty): tried after
    // the crossings, which the few edges near the face decide, since it runs over every edge
    // of the polygon for a point that is inside.
    face.iter().any(|p| in_box(p) && inside(*p))
}

/// μ_required for the closing line `c + t x` with grip force `f`.
fn line_mu(p: &Primitive, c: &Point3<f64>, x: &Vector3<f64>, f: f64) -> f64 {
    let Some((n1, n2, volume)) = crossing(p, c, x) else {
        return f64::INFINITY;
    };
    let weight = DENSITY * volume * G;
    let mut worst: f64 = 0.0;
    for n in [n1, n2] {
        let cos = n.dot(x).abs().min(1.0);
        if cos < 10f64.to_radians().sin() {
            return f64::INFINITY;
        }
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        worst = worst.max((f * sin + weight / 2.0) / (f * cos));
    }
    worst
}

/// The surface normals where the line `c + t x` enters and leaves the primitive, and its
/// volume; None when the line misses it.
fn crossing(
    p: &Primitive,
    c: &Point3<f64>,
    x: &Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    crossing_t(p, c, x).map(|h| (h.n_in, h.n_out, h.volume))
}

/// Where a line crosses a primitive.
struct Hit {
    t_in: f64,
    n_in: Vector3<f64>,
    t_out: f64,
    n_out: Vector3<f64>,
    volume: f64,
}

/// The line `c + t x` (x a unit vector) through the primitive: the parameters and outward
/// normals where it enters and leaves, and the primitive's volume.
fn crossing_t(p: &Primitive, c: &Point3<f64>, x: &Vector3<f64>) -> Option<Hit> {
    match p {
        Primitive::Sphere(s) => {
            let d = c - s.center;
            let b = d.dot(x);
            let disc = b * b - (d.norm_squared() - s.radius * s.radius);
            if disc <= 0.0 {
                return None;
            }
            let r = disc.sqrt();
            let (t1, t2) = (-b - r, -b + r);
            let (p1, p2) = (c + x * t1, c + x * t2);
            Some(Hit {
                t_in: t1,
                n_in: (p1 - s.center).normalize(),
                t_out: t2,
                n_out: (p2 - s.center).normalize(),
                volume: 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3),
            })
        }
        Primitive::Cylinder {
            cylinder,
            middle,
            height,
            ..
        } => {
            let a = cylinder.axis.normalize();
            let r = cylinder.radius;
            let v = std::f64::consts::PI * r * r * height;
            // In the axis frame: radial components of the start and direction (the visible
            // length spans `height / 2` either side of its middle).
            let d = c - middle;
            let (d_ax, x_ax) = (d.dot(&a), x.dot(&a));
            let (d_r, x_r) = (d - a * d_ax, x - a * x_ax);
            let half = height / 2.0;
            let mut hits: Vec<(f64, Vector3<f64>)> = Vec::new();
            let qa = x_r.norm_squared();
            if qa > 1e-12 {
                let qb = d_r.dot(&x_r);
                let disc = qb * qb - qa * (d_r.norm_squared() - r * r);
                if disc > 0.0 {
                    for t in [(-qb - disc.sqrt()) / qa, (-qb + disc.sqrt()) / qa] {
                        let along = d_ax + t * x_ax;
                        if along.abs() <= half {
                            hits.push((t, (d_r + x_r * t).normalize()));
                        }
                    }
                }
            }
            if x_ax.abs() > 1e-9 {
                for (cap, n) in [(half, a), (-half, -a)] {
                    let t = (cap - d_ax) / x_ax;
                    if (d_r + x_r * t).norm() <= r {
                        hits.push((t, n));
                    }
                }
            }
            hits.sort_by(|p, q| p.0.total_cmp(&q.0));
            match (hits.first(), hits.last()) {
                (Some(a), Some(b)) if hits.len() >= 2 => Some(Hit {
                    t_in: a.0,
                    n_in: a.1,
                    t_out: b.0,
                    n_out: b.1,
                    volume: v,
                }),
                _ => None,
            }
        }
        Primitive::Box {
            center,
            v0,
            v1,
            extents,
            ..
        } => {
            let axes = [*v0, *v1, Vector3::z()];
            let half = extents / 2.0;
            let d = c - center;
            let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
            let (mut n_in, mut n_out) = (Vector3::zeros(), Vector3::zeros());
            for (k, ax) in axes.iter().enumerate() {
                let (o, dir) = (d.dot(ax), x.dot(ax));
                if dir.abs() < 1e-12 {
                    if o.abs() > half[k] {
                        return None;
                    }
                    continue;
                }
                let (mut t0, mut t1) = ((-half[k] - o) / dir, (half[k] - o) / dir);
                let (mut n0, mut n1) = (-*ax, *ax);
                if t0 > t1 {
                    std::mem::swap(&mut t0, &mut t1);
                    std::mem::swap(&mut n0, &mut n1);
                }
                if t0 > t_in {
                    t_in = t0;
                    n_in = n0;
                }
                if t1 < t_out {
                    t_out = t1;
                    n_out = n1;
                }
            }
            (t_in < t_out).then_some(Hit {
                t_in,
                n_in,
                t_out,
                n_out,
                volume: extents.x * extents.y * extents.z,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{grasps, DepthRule};
    use primgrasp_shape::fit::Cylinder;
    use primgrasp_shape::variation::PrimitiveKind;

    pub(super) fn cylinder(upright: bool, r: f64, h: f64) -> Shape {
        let (axis, c) = if upright {
            (Vector3::z(), Point3::new(0.45, 0.0, h / 2.0))
        } else {
            (Vector3::y(), Point3::new(0.45, 0.0, r))
        };
        Shape {
            kind: PrimitiveKind::Cylinder,
            delta: 0.0,
            table_one: PrimitiveKind::Cylinder,
            primitive: Primitive::Cylinder {
                cylinder: Cylinder {
                    point: c,
                    axis,
                    radius: r,
                },
                centroid: c,
                middle: c,
                height: h,
                upright,
                protrusion: None,
            },
            scores: [None; 3],
            cylinder_fit: None,
        }
    }

    proptest::proptest! {
        /// The scan that skips the angles a face's clearance rules out finds the same touch as
        /// testing every 0.01 rad step: the MICO's fingers on a section (a 2°-ray polygon of an
        /// ellipse, as `section` traces one) of any size and place in front of the palm.
        #[test]
        fn the_skipping_scan_finds_the_touch_every_step_finds(
            cx in -0.06f64..0.06,
            cz in -0.02f64..0.12,
            a in 0.003f64..0.08,
            b in 0.003f64..0.08,
            turn in 0.0f64..std::f64::consts::PI,
        ) {
            let g = Gripper::MICO;
            let (s, c) = turn.sin_cos();
            let poly: Vec<[f64; 2]> = (0..SECTION_RAYS)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / SECTION_RAYS as f64;
                    let (u, v) = (a * t.cos(), b * t.sin());
                    [cx + c * u - s * v, cz + s * u + c * v]
                })
                .collect();
            for side in [1.0, -1.0] {
                let every = if overlaps(&poly, &face_at(&g, side, 0.0)) {
                    None
                } else {
                    (1..=135).map(|k| k as f64 * 0.01).find(|&q| overlaps(&poly, &face_at(&g, side, q)))
                };
                let touch = finger_touch(&poly, &g, side, false).map(|t| t.angle);
                match (every, touch) {
                    (None, None) => {}
                    (Some(q), Some(t)) => {
                        proptest::prop_assert!(t > q - 0.01 && t <= q, "{t} not in ({}, {q}]", q - 0.01);
                        // The bisection, which tests only the edges near the face, ends where
                        // one that tests every edge does.
                        let (mut lo, mut hi) = (q - 0.01, q);
                        for _ in 0..30 {
                            let mid = (lo + hi) / 2.0;
                            if overlaps(&poly, &face_at(&g, side, mid)) {
                                hi = mid;
                            } else {
                                lo = mid;
                            }
                        }
                        proptest::prop_assert!(t.to_bits() == hi.to_bits(), "{t} vs {hi}");
                    }
                    (e, t) => proptest::prop_assert!(false, "every step {e:?}, skipping {t:?}"),
                }
            }
        }
    }

    /// The plain forms of the pruned geometry, as it was first written: every edge, every pair.
    fn overlaps_plain(poly: &[[f64; 2]], face: &[[f64; 2]]) -> bool {
        let inside = |p: [f64; 2]| {
            let mut sign = 0.0;
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                let c = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
                if c.abs() < 1e-15 {
                    continue;
                }
                if sign == 0.0 {
                    sign = c.signum();
                } else if c.signum() != sign {
                    return false;
                }
            }
            true
        };
        if face.iter().any(|p| inside(*p)) {
            return true;
        }
        let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
            (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        };
        face.windows(2).any(|w| {
            (0..poly.len()).any(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                let (d1, d2) = (cross(a, b, w[0]), cross(a, b, w[1]));
                let (d3, d4) = (cross(w[0], w[1], a), cross(w[0], w[1], b));
                d1 * d2 < 0.0 && d3 * d4 < 0.0
            })
        })
    }

    fn separation_plain(poly: &[[f64; 2]], face: &[[f64; 2]]) -> f64 {
        let mut best = f64::INFINITY;
        for w in face.windows(2) {
            for p in poly {
                best = best.min(point_segment(*p, w[0], w[1]).0);
            }
        }
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            for p in face {
                best = best.min(point_segment(*p, a, b).0);
            }
        }
        best
    }

    /// [`clearance_angle`] as first written: each face segment's distance to the polygon, over
    /// the speed of its farther end from the knuckle, the least of those.
    fn clearance_plain(poly: &[[f64; 2]], face: &[[f64; 2]; 8], radius: &[f64; 8]) -> f64 {
        let mut best = f64::INFINITY;
        for s in 0..7 {
            let rate = radius[s].max(radius[s + 1]).max(1e-9);
            let mut d2 = f64::INFINITY;
            for p in poly {
                d2 = d2.min(point_segment_sq(*p, face[s], face[s + 1]).0);
            }
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                for p in [face[s], face[s + 1]] {
                    d2 = d2.min(point_segment_sq(p, a, b).0);
                }
            }
            best = best.min(d2 * (1.0 / (rate * rate)));
        }
        best.sqrt()
    }

    fn contact_patch_plain(poly: &[[f64; 2]], face: &[[f64; 2]]) -> (f64, [f64; 2]) {
        const STEP: f64 = 0.0005;
        let near = |p: [f64; 2]| {
            (0..poly.len())
                .any(|i| point_segment(p, poly[i], poly[(i + 1) % poly.len()]).0 <= PAD_SINK)
        };
        let (mut length, mut sum) = (0.0, [0.0, 0.0]);
        for w in face.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let n = (len / STEP).ceil().max(1.0) as usize;
            for k in 0..n {
                let t = (k as f64 + 0.5) / n as f64;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                if near(p) {
                    let dl = len / n as f64;
                    length += dl;
                    sum = [sum[0] + p[0] * dl, sum[1] + p[1] * dl];
                }
            }
        }
        if length > 0.0 {
            (length, [sum[0] / length, sum[1] / length])
        } else {
            (0.0, [f64::NAN, f64::NAN])
        }
    }

    proptest::proptest! {
        /// The pruned overlap, clearance and contact-patch tests give exactly what testing
        /// every edge and every pair gives: a finger at any angle against a section of any
        /// size, shape and place (a 2°-ray polygon of an ellipse, as `section` traces one).
        #[test]
        fn the_pruned_geometry_equals_the_plain_one(
            cx in -0.06f64..0.06,
            cz in -0.02f64..0.12,
            a in 0.003f64..0.08,
            b in 0.003f64..0.08,
            turn in 0.0f64..std::f64::consts::PI,
            q in 0.0f64..1.35,
        ) {
            let g = Gripper::MICO;
            let (s, c) = turn.sin_cos();
            let poly: Vec<[f64; 2]> = (0..SECTION_RAYS)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / SECTION_RAYS as f64;
                    let (u, v) = (a * t.cos(), b * t.sin());
                    [cx + c * u - s * v, cz + s * u + c * v]
                })
                .collect();
            for side in [1.0, -1.0] {
                let face = face_at(&g, side, q);
                proptest::prop_assert_eq!(overlaps(&poly, &face), overlaps_plain(&poly, &face));
                if !overlaps_plain(&poly, &face) {
                    let radius = g.inner_face.map(|[px, pz]| (px - g.knuckle[0]).hypot(pz - g.knuckle[1]));
                    let rates = segment_rates(&radius);
                    let (clear, plain) = (clearance_angle(&poly, &Hull::of(&poly), &face, &rates), clearance_plain(&poly, &face, &radius));
                    proptest::prop_assert!(clear.to_bits() == plain.to_bits(), "{} vs {}", clear, plain);
                    // Never less than the bound the scan took before: the face's distance over
                    // its fastest point's rate.
                    let reach = radius.iter().copied().fold(0.0, f64::max);
                    let before = separation_plain(&poly, &face) / reach;
                    proptest::prop_assert!(clear >= before * (1.0 - 1e-12), "{} < {}", clear, before);
                }
                let (l, m) = contact_patch(&poly, &face);
                let (lp, mp) = contact_patch_plain(&poly, &face);
                proptest::prop_assert!(l.to_bits() == lp.to_bits(), "{} vs {}", l, lp);
                proptest::prop_assert!(
                    m.iter().zip(&mp).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{:?} vs {:?}", m, mp
                );
            }
        }
    }

    /// A gripper whose fingers are straight lines from the knuckle, tilted `phi0` outward at
    /// q = 0 (the analytic case).
    fn straight(phi0: f64) -> Gripper {
        let (kx, kz) = (0.03, -0.045);
        let mut face = [[0.0; 2]; 8];
        for (j, p) in face.iter_mut().enumerate() {
            let s = 0.088 * j as f64 / 7.0;
            *p = [kx + s * phi0.sin(), kz + s * phi0.cos()];
        }
        Gripper {
            knuckle: [kx, kz],
            inner_face: face,
            inner_face_angle: 0.0,
            ..Gripper::MICO
        }
    }

    #[test]
    fn straight_fingers_touch_a_lying_cylinder_where_the_analytic_tangent_is() {
        let phi0 = 40f64.to_radians();
        let g = straight(phi0);
        for r in [0.02, 0.03, 0.045] {
            let s = cylinder(false, r, 0.16);
            let x = grasps(&s, &g)
                .into_iter()
                .find(|x| x.label == "top-lateral")
                .unwrap();
            let c = finger_contacts(&x, &s, &g).unwrap();
            // The axis in the tool frame, and the line through the knuckle at φ = φ0 − q that
            // passes r from it: 0.03 cos φ + (z_c + 0.045) sin φ = r.
            let axis = x.base_from_tool.inverse() * Point3::new(0.45, 0.0, r);
            assert!(axis.x.abs() < 1e-9, "{axis}");
            let dist = |phi: f64| 0.03 * phi.cos() + (axis.z + 0.045) * phi.sin();
            let (mut lo, mut hi) = (-1.0f64, phi0);
            for _ in 0..60 {
                let mid = (lo + hi) / 2.0;
                if dist(mid) > r {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let phi = (lo + hi) / 2.0;
            for k in &c {
                assert!(
                    (k.angle - (phi0 - phi)).abs() < 2e-3,
                    "r {r}: q {} vs {}",
                    k.angle,
                    phi0 - phi
                );
                assert!(
                    (k.tilt - phi).abs() < 1.5f64.to_radians(),
                    "r {r}: tilt {} vs {}",
                    k.tilt.to_degrees(),
                    phi.to_degrees()
                );
                // The normal force: τ over the distance from the knuckle to the tangent point.
                let arm = ((axis.z + 0.045) * phi.cos() - 0.03 * phi.sin()).abs();
                assert!(
                    (k.force - g.finger_torque / arm).abs() < 0.03 * k.force,
                    "r {r}: {} vs {}",
                    k.force,
                    g.finger_torque / arm
                );
                let local = x.base_from_tool.inverse() * k.point;
                let from_axis = ((local.x - axis.x).powi(2) + (local.z - axis.z).powi(2)).sqrt();
                assert!(
                    (from_axis - r).abs() < 5e-4,
                    "r {r}: contact {from_axis} from the axis"
                );
            }
            let (a, b) = (
                x.base_from_tool.inverse() * c[0].point,
                x.base_from_tool.inverse() * c[1].point,
            );
            assert!(
                (a.x + b.x).abs() < 1e-6 && (a.z - b.z).abs() < 1e-6,
                "mirror images: {a} {b}"
            );
            // Gravity along the approach: μ = tan φ + m g / (2 N cos φ).
            let m = DENSITY * std::f64::consts::PI * r * r * 0.16;
            let n = c[0].force.min(c[1].force);
            // (A negative φ squeezes it toward the palm; friction holds it there as well.)
            let want = (phi.tan() + m * G / (2.0 * n * phi.cos())).abs();
            assert!(
                (x.mu_required - want).abs() < 0.03 * want + 0.01,
                "r {r}: μ {} vs {want}",
                x.mu_required
            );
        }
    }

    #[test]
    fn a_side_grasp_carries_the_squeeze_and_the_weight_at_right_angles() {
        let phi0 = 40f64.to_radians();
        let g = straight(phi0);
        let s = cylinder(true, 0.04, 0.12);
        let x = grasps(&s, &g)
            .into_iter()
            .find(|x| x.label == "side")
            .unwrap();
        let c = finger_contacts(&x, &s, &g).unwrap();
        let phi = c[0].tilt;
        let m = DENSITY * std::f64::consts::PI * 0.04f64.powi(2) * 0.12;
        let n = c[0].force;
        // Gravity across the closing plane: μ = √(tan² φ + (m g / 2N)²).
        let want = (phi.tan().powi(2) + (m * G / (2.0 * n)).powi(2)).sqrt();
        assert!(
            (x.mu_required - want).abs() < 0.02 * want,
            "{} vs {want}",
            x.mu_required
        );
    }

    #[test]
    fn wider_objects_need_more_friction_on_the_micos_fingers() {
        // The MICO's fingers splay out below 0.92 rad: the wider the object, the more the pads
        // squeeze it out of the hand.
        let g = Gripper::MICO;
        let mu: Vec<f64> = [0.02, 0.03, 0.04, 0.05]
            .iter()
            .map(|&r| {
                let s = cylinder(false, r, 0.16);
                let x = grasps(&s, &g)
                    .into_iter()
                    .find(|x| x.label == "top-lateral")
                    .unwrap();
                x.mu_required
            })
            .collect();
        assert!(mu.windows(2).all(|w| w[0] < w[1]), "{mu:?}");
        assert!(mu[0] < 0.2 && mu[3] > 0.45, "{mu:?}");
    }

    #[test]
    fn a_rim_pinch_holds_only_while_the_pads_carry_the_weights_moment() {
        // A pinch holds a wide cup or bowl from one side: its weight, a radius r across the
        // closing axis, turns it about the pads, which the pads' pressure along their overlap
        // with the wall carries up to F L.
        let g = Gripper::MICO;
        let pinch = |r: f64, h: f64| {
            let s = cylinder(true, r, h);
            let x = grasps(&s, &g)
                .into_iter()
                .find(|x| x.label == "pinch-rim")
                .unwrap();
            (pinch_moment(&x, &s, &g).unwrap(), mu_required(&x, &s, &g))
        };
        for (r, h) in [(0.065, 0.03), (0.08, 0.035), (0.08, 0.06)] {
            let (m, _) = pinch(r, h);
            let weight = DENSITY * std::f64::consts::PI * r * r * h * G;
            // The rim nearest the robot: the lever is the radius.
            assert!((m.needed - weight * r).abs() < 1e-3 * m.needed, "{m:?}");
            // The fingertips the pads' 3 cm under the rim, or 1 cm above the bottom, pressing
            // with τ over the knuckle's distance to the overlap's middle (7.3 cm: 13.7 N).
            let l = crate::PINCH_DEPTH.min(h - crate::TABLE_CLEARANCE);
            let want = g.finger_torque / (g.finger_length - l / 2.0) * l;
            assert!((m.capacity - want).abs() < 1e-9, "{m:?} vs {want}");
        }
        // A 13 cm dish, its wall seen 3 cm deep (0.2 kg at the module's density): 0.13 N·m
        // against 0.26 over the 2 cm the table leaves.
        let (m, mu) = pinch(0.065, 0.03);
        assert!(
            m.needed < m.capacity && mu.is_finite() && mu < 0.3,
            "{m:?} {mu}"
        );
        // A 16 cm bowl, its wall seen 3.5 cm deep (0.35 kg): 0.28 N·m against 0.33 over 2.5 cm.
        let (m, mu) = pinch(0.08, 0.035);
        assert!(m.needed < m.capacity && mu.is_finite(), "{m:?} {mu}");
        // The same bowl seen 6 cm deep (0.6 kg): 0.47 N·m against 0.41 with the whole pad on
        // the wall; it swings down about the pads.
        let (m, mu) = pinch(0.08, 0.06);
        assert!(m.needed > m.capacity && mu == f64::INFINITY, "{m:?} {mu}");
    }

    #[test]
    fn a_finger_that_hits_the_object_fully_open_cannot_hold() {
        let g = Gripper::MICO;
        // 13 cm across: wider than the fingers open.
        let s = cylinder(false, 0.059, 0.16);
        let mut x = grasps(&s, &g)
            .into_iter()
            .find(|x| x.label == "top-lateral")
            .unwrap();
        x.base_from_tool.translation.vector.z -= 0.06;
        x.g_p_prime.z -= 0.06;
        assert!(finger_contacts(&x, &s, &g).is_none());
        assert_eq!(mu_required(&x, &s, &g), f64::INFINITY);
    }

    #[test]
    fn the_papers_shallow_lying_grasp_needs_more_friction_than_the_deep_one() {
        let s = cylinder(false, 0.045, 0.16);
        let deep = Gripper::MICO;
        let paper = Gripper {
            depth_rule: DepthRule::Paper,
            ..Gripper::MICO
        };
        let at = |g: &Gripper| {
            let x = grasps(&s, g)
                .into_iter()
                .find(|x| x.label == "top-lateral")
                .unwrap();
            flat_pad_mu(&x, &s, g)
        };
        // The paper's fingertips stop 1.5 cm above the axis of a 4.5 cm cylinder.
        assert!(
            at(&paper) > at(&deep) + 0.25,
            "{} vs {}",
            at(&paper),
            at(&deep)
        );
        // The paper's pads end 1.5 cm above the axis: the nearest they meet the surface is at
        // θ = asin(1.5 / 4.5) = 19.5°, tan θ = 0.35.
        assert!(at(&paper) > 0.35, "{}", at(&paper));
    }

    /// A 5 × 20 × 10 cm box standing at (0.45, 0): its top face the one patch.
    fn upright_box() -> Shape {
        let c = Point3::new(0.45, 0.0, 0.05);
        let top = Point3::new(0.45, 0.0, 0.10);
        Shape {
            kind: PrimitiveKind::Box,
            delta: 0.0,
            table_one: PrimitiveKind::Box,
            primitive: Primitive::Box {
                centroid: c,
                center: c,
                v0: Vector3::x(),
                v1: Vector3::y(),
                extents: Vector3::new(0.05, 0.20, 0.10),
                planes: vec![primgrasp_shape::fit::PlanePatch {
                    plane: primgrasp_cloud::geom::Plane {
                        normal: Vector3::z(),
                        d: -top.z,
                    },
                    centroid: top,
                    inliers: Vec::new(),
                }],
            },
            scores: [None; 3],
            cylinder_fit: None,
        }
    }

    #[test]
    fn parallel_faces_off_centre_hold_by_friction_against_the_weight_alone() {
        // Two square pads on a box's parallel faces: the fingers give along the closing axis,
        // so only the weight loads friction, μ = m g / (2 N), however far off centre the hand
        // closes (each finger's torque-limited force differs with its angle; unbalanced, no
        // friction in the faces could hold it).
        let g = Gripper::MICO;
        let s = upright_box();
        let centred = grasps(&s, &g)
            .into_iter()
            .find(|x| x.label == "top")
            .unwrap();
        for off in [0.0, 0.0005, -0.001, 0.002, -0.004] {
            let mut x = centred.clone();
            x.base_from_tool.translation.vector.x += off;
            x.g_p_prime.x += off;
            let c = finger_contacts(&x, &s, &g).unwrap();
            if off != 0.0 {
                assert!((c[0].force - c[1].force).abs() > 1e-3, "{off}: {c:?}");
            }
            // Off centre one finger meets the top edge, its face a little tilted: the squeeze
            // adds tan(tilt) at most.
            let n = c[0].force.min(c[1].force);
            let weight = DENSITY * 0.05 * 0.20 * 0.10 * G / (2.0 * n);
            let squeeze = c.iter().map(|k| k.tilt.abs().tan()).fold(0.0, f64::max);
            let mu = mu_required(&x, &s, &g);
            assert!(
                mu >= weight * 0.999 && mu <= weight + squeeze + 1e-6,
                "{off}: μ {mu} vs {weight} + {squeeze} ({c:?})"
            );
        }
    }

    #[test]
    fn a_closing_line_above_the_object_cannot_hold() {
        let g = Gripper::MICO;
        let s = cylinder(true, 0.033, 0.10);
        let mut top = grasps(&s, &g)
            .into_iter()
            .find(|x| x.label == "top")
            .unwrap();
        top.g_p_prime.z += 0.05;
        assert_eq!(flat_pad_mu(&top, &s, &g), f64::INFINITY);
        top.base_from_tool.translation.vector.z += 0.1;
        assert_eq!(mu_required(&top, &s, &g), f64::INFINITY);
    }

    #[test]
    fn the_torsion_lever_is_a_rectangles_mean_distance_from_its_middle() {
        // A square's is 0.3826 of its side; a line's a quarter of its length.
        assert!((torsion_lever(0.02, 0.02) / 0.02 - 0.382_597_8).abs() < 1e-6);
        assert!((torsion_lever(0.023, 0.0) - 0.023 / 4.0).abs() < 1e-15);
        assert!((torsion_lever(0.023, 1e-7) - 0.023 / 4.0).abs() < 1e-7);
        // The closed form against a midpoint sum over a 23 × 28 mm pad, either way round.
        let (a, b, k) = (0.023, 0.028, 400);
        let mut sum = 0.0;
        for i in 0..k {
            for j in 0..k {
                let x = a * ((i as f64 + 0.5) / k as f64 - 0.5);
                let y = b * ((j as f64 + 0.5) / k as f64 - 0.5);
                sum += x.hypot(y);
            }
        }
        let want = sum / (k * k) as f64;
        assert!((torsion_lever(a, b) - want).abs() < 1e-7, "{want}");
        assert!((torsion_lever(b, a) - want).abs() < 1e-7);
    }

    #[test]
    fn a_grasp_beside_the_centre_of_mass_needs_the_pads_torsion() {
        // Straight fingers whose faces come square to the 5 cm box's sides (knuckles 2.5 cm off
        // the closing axis): each pad lies flush from the box's top edge to its fingertip.
        let phi0 = 30f64.to_radians();
        let (kx, kz) = (0.025, -0.045);
        let mut face = [[0.0; 2]; 8];
        for (j, p) in face.iter_mut().enumerate() {
            let s = 0.088 * j as f64 / 7.0;
            *p = [kx + s * phi0.sin(), kz + s * phi0.cos()];
        }
        let g = Gripper {
            knuckle: [kx, kz],
            inner_face: face,
            inner_face_angle: 0.0,
            ..Gripper::MICO
        };
        let s = upright_box();
        let centred = grasps(&s, &g)
            .into_iter()
            .find(|x| x.label == "top")
            .unwrap();
        let y = centred.base_from_tool.rotation * Vector3::y();
        let weight = DENSITY * 0.05 * 0.20 * 0.10 * G;
        let mut last = 0.0;
        for d in [0.0, 0.005, 0.02, 0.04, 0.06] {
            let mut x = centred.clone();
            x.base_from_tool.translation.vector += y * d;
            x.g_p_prime += y * d;
            let c = finger_contacts(&x, &s, &g).unwrap();
            // Flush: the pad from the box's top (10 cm up) to the fingertip, 8.8 cm out along
            // the face from the knuckle.
            let origin_z = x.base_from_tool.translation.vector.z;
            let tip = origin_z - (kz + 0.088);
            let length = 0.10 - tip;
            for k in &c {
                assert!(k.tilt.abs() < 0.02, "{k:?}");
                assert!(
                    (k.length - length).abs() < 0.0015,
                    "{} vs {length}",
                    k.length
                );
            }
            let n = c[0].force.min(c[1].force);
            // The contact line runs through the pads' middles, half the pad under the top; the
            // centre of mass lies `below` it and d beside it.
            let below = 0.10 - k_len(&c) / 2.0 - 0.05;
            let moment = weight
                * (d * SETTLE_TILT_DEG.to_radians().cos()
                    - below * SETTLE_TILT_DEG.to_radians().sin())
                .max(0.0);
            let rho = torsion_lever(g.finger_width, k_len(&c));
            let want = (weight / (2.0 * n)).hypot(moment / (2.0 * n * rho));
            let mu = mu_required(&x, &s, &g);
            assert!((mu - want).abs() < 0.01 * want, "d {d}: μ {mu} vs {want}");
            if d < below * SETTLE_TILT_DEG.to_radians().tan() {
                // Hung below its contact line, the box settles less than 20° over: no torsion.
                assert!((mu - weight / (2.0 * n)).abs() < 1e-9, "d {d}");
            } else {
                assert!(mu > last, "d {d}: μ {mu} after {last}");
            }
            last = mu;
        }
    }

    fn k_len(c: &[FingerContact; 2]) -> f64 {
        (c[0].length + c[1].length) / 2.0
    }
}
