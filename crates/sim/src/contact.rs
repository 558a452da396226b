//! Exact contacts of a lying cylinder on a box face (the table, or a box object), in place of
//! the ones parry generates.
//!
//! parry gives a lying cylinder against a box the segment of its curved side that faces along
//! the contact normal, and the normal comes from EPA once the two overlap by a fraction of a
//! millimetre, as soft contacts do at rest. EPA's normal of a round shape is off by up to a few
//! degrees, so the segment sits beside the line the cylinder really rests on and the normal
//! force has a sideways part. Regenerated every step (the simulator does not recycle contacts,
//! so that fingers never grip on stale points), that error pumps energy into the one motion
//! nothing resists: a lying can, awake and untouched on a level table, rolls 0.3 m in 5 s
//! (measured; `tests/physics.rs`). With recycled contacts it stays put, which is why rapier's
//! default hides it; so does sleep.
//!
//! A cylinder lying on a flat face touches it along the lowest line of its curved side, and
//! both ends of that line are its caps' lowest rim points, whatever its orientation. This hook
//! replaces the pair's solver contacts by those two points, with the face's normal, whenever
//! the cylinder's axis is more than 60° from the face normal (where parry itself picks the
//! side segment) and both points lie over the face. Everything else keeps parry's contacts.

use rapier3d_f64::geometry::NEW_CONTACT_BIT;
use rapier3d_f64::math::Vector;
use rapier3d_f64::prelude::{ContactModificationContext, IntegrationParameters, PhysicsHooks};

/// The [`PhysicsHooks`] of every simulated pick: see the module's notes. Active on the
/// colliders that carry `ActiveHooks::MODIFY_SOLVER_CONTACTS` (the table, the floor and box
/// objects: a can lying on a box, or against its side, touches that face the same way).
#[derive(Debug, Default, Clone, Copy)]
pub struct CylinderOnFace;

/// parry's threshold for a cylinder's side segment: |normal · axis| < 0.5.
const SIDE_COS: f64 = 0.5;
/// parry's normal must be within this of the face's (cos 10°): farther off, the cylinder is on
/// an edge or a corner of the box, and parry's contacts stand.
const FACE_COS: f64 = 0.984_807_753_012_208;

impl PhysicsHooks for CylinderOnFace {
    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        let (Some(co1), Some(co2)) = (
            ctx.colliders.get(ctx.collider1),
            ctx.colliders.get(ctx.collider2),
        ) else {
            return;
        };
        let (cyl_first, cyl, cyl_pose, cub, cub_pose) = match (
            co1.shape().as_cylinder(),
            co2.shape().as_cuboid(),
            co1.shape().as_cuboid(),
            co2.shape().as_cylinder(),
        ) {
            (Some(cy), Some(cu), _, _) => (true, *cy, *co1.position(), *cu, *co2.position()),
            (_, _, Some(cu), Some(cy)) => (false, *cy, *co2.position(), *cu, *co1.position()),
            _ => return,
        };
        let pos1 = *co1.position();
        let Some(m) = ctx.rigid_mut() else {
            return;
        };
        let Some(&template) = m.solver_contacts.first() else {
            return;
        };
        // The normal points from collider 1 toward collider 2.
        let sign = if cyl_first { -1.0 } else { 1.0 };
        let toward_cyl = *m.normal * sign;
        // The box face toward the cylinder.
        let axes = [
            cub_pose.rotation * Vector::X,
            cub_pose.rotation * Vector::Y,
            cub_pose.rotation * Vector::Z,
        ];
        let half = cub.half_extents;
        let (k, s) = (0..3)
            .map(|k| (k, axes[k].dot(toward_cyl)))
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .map(|(k, d)| (k, d.signum()))
            .unwrap_or((2, 1.0));
        let n = axes[k] * s;
        if n.dot(toward_cyl) < FACE_COS {
            return;
        }
        let axis = cyl_pose.rotation * Vector::Y;
        let across = n - axis * n.dot(axis);
        if across.length() < (1.0 - SIDE_COS * SIDE_COS).sqrt() {
            return;
        }
        let down = across.normalize();
        let face = cub_pose.translation + n * half[k];
        // The simulator keeps rapier's default prediction distance (`integration_parameters`).
        let prediction = IntegrationParameters::default().prediction_distance();
        let mut points = [(Vector::ZERO, Vector::ZERO, 0.0); 2];
        let mut kept = 0;
        for end in [-1.0, 1.0] {
            let p = cyl_pose.translation + axis * (end * cyl.half_height) - down * cyl.radius;
            let d = (p - face).dot(n);
            let q = p - n * d;
            let over_face = (0..3)
                .filter(|&j| j != k)
                .all(|j| (q - face).dot(axes[j]).abs() <= half[j]);
            if !over_face {
                return;
            }
            if d < prediction {
                points[kept] = (p, q, d);
                kept += 1;
            }
        }
        // Each new contact takes the impulse slot of parry's nearest point (warm starting).
        let manifold = m.manifold;
        let slot = |p: Vector, taken: Option<usize>| {
            manifold
                .points
                .iter()
                .enumerate()
                .filter(|(i, _)| Some(*i) != taken || manifold.points.len() == 1)
                .min_by(|(_, a), (_, b)| {
                    let da = (pos1.transform_point(a.local_p1) - p).length_squared();
                    let db = (pos1.transform_point(b.local_p1) - p).length_squared();
                    da.total_cmp(&db)
                })
                .map(|(i, _)| i)
        };
        m.solver_contacts.clear();
        let mut taken = None;
        for &(p, q, d) in &points[..kept] {
            let Some(i) = slot(if cyl_first { p } else { q }, taken) else {
                continue;
            };
            taken = Some(i);
            let mut c = template;
            let is_new = if manifold.points[i].data.impulse == 0.0 {
                NEW_CONTACT_BIT
            } else {
                0
            };
            c.contact_id = [i as u64 | is_new];
            (c.anchor1, c.anchor2) = if cyl_first { (p, q) } else { (q, p) };
            c.dist = d;
            m.solver_contacts.push(c);
        }
        *m.normal = n * sign;
    }
}
