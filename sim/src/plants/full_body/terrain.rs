//! The world's terrain patches in the physics: each ground contact manifold gets the
//! friction of the patch under it (times the episode's random friction field; a screw
//! hull's friction acts only across its axis, see [`is_screw_hull`]) (rapier's `modify_solver_contacts` hook; friction is per
//! manifold in rapier 0.36, and a segment's manifold with the ground sits on one patch but
//! for the moment it crosses an edge), and the screws' traction factor is looked up under
//! each segment by the drive (`traction_at`).

use bliss_planner::terrain::Terrain;
use bliss_planner::Vec2;
use rapier3d::prelude::*;

/// Physics hooks that give ground contacts their patch's friction.
pub struct TerrainHooks {
    pub terrain: Terrain,
    /// Friction outside every patch (the world's `ground_friction`).
    pub ground_friction: f64,
    pub ground: ColliderHandle,
    /// The episode's random friction field (multiplies the patch's or the world's).
    pub friction_field: super::noise::GaussianField,
    /// The physics step, s, and gravity (world frame, m/s²): a screw hull's contacts
    /// move with the velocity the drive and gravity alone would give the hull by the end
    /// of the step (see [`is_screw_hull`]).
    pub dt: f32,
    pub gravity: Vector,
}

impl TerrainHooks {
    /// Whether ground other than a screw's needs the hook (patches or a friction field).
    pub fn is_active(&self) -> bool {
        !self.terrain.patches.is_empty() || !self.friction_field.is_zero()
    }

    /// The screw traction factor at a point of the ground plane (1 outside every patch).
    pub fn traction_at(&self, p: Vector) -> f64 {
        self.terrain
            .ground_at(Vec2::new(p.x as f64, p.y as f64), self.ground_friction)
            .1
    }
}

/// Whether a collider is a screw's hull: a round shape of a robot body. Its contact with
/// the ground is the thread's: along the screw's axis the ground's grip is the drive law's
/// (`drive::screw_force`), so the solver's Coulomb friction is told that the surface moves
/// with the hull along the axis (the contact's tangent velocity) and resists only what a
/// screw's surface really does against the ground: sliding sideways and turning about the
/// axis. A rigid hull's plain friction would also resist the forward motion, where the
/// real screw's surface turns with the thread and does not slide along the axis: that
/// drag doubled the drive law's slip (0.9 − μmg/(k·u) ≈ 0.75 of the thread speed instead
/// of the law's 0.9 on ice).
pub fn is_screw_hull(collider: &Collider) -> bool {
    use super::build::ColliderTag;
    matches!(ColliderTag::decode(collider.user_data), Some(ColliderTag::Robot(_)))
        && (collider.shape().as_cylinder().is_some()
            || collider.shape().as_capsule().is_some()
            || collider.shape().as_ball().is_some())
}

impl PhysicsHooks for TerrainHooks {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let on_ground = context.collider1 == self.ground;
        if !on_ground && context.collider2 != self.ground {
            return;
        }
        let other = if on_ground {
            context.collider2
        } else {
            context.collider1
        };
        let ModifiableContacts::Rigid(manifold) = &mut context.contacts else {
            return;
        };
        if context.colliders.get(other).is_some_and(is_screw_hull) {
            let body = if on_ground {
                context.rigid_body2
            } else {
                context.rigid_body1
            };
            if let Some(rb) = body.and_then(|h| context.bodies.get(h)) {
                // The solver drives the contact's relative tangential velocity towards this:
                // with the hull's own velocity along its axis, friction no longer sees the
                // forward motion (the thread's surface does not slide along the axis).
                let sign: f32 = if on_ground { 1.0 } else { -1.0 };
                let n = *manifold.normal;
                let axis = rb.rotation() * Vector::X;
                let along = axis - n * axis.dot(n);
                if along.length() > 1e-3 {
                    let along = along.normalize();
                    // The velocity the step's applied force and gravity give the hull, not
                    // the one it starts the step with: friction would otherwise hold the
                    // axial velocity at its start-of-step value, resisting the thrust's
                    // acceleration within each step, and the more so the better the solver
                    // converges (σ_rate on flat ice rose 40 % from 2 to 32 iterations).
                    let predicted = rb.linvel() + (rb.user_force() / rb.mass() + self.gravity) * self.dt;
                    let moving = along * predicted.dot(along) * sign;
                    for c in manifold.solver_contacts.iter_mut() {
                        c.tangent_velocity = moving;
                    }
                }
            }
        }
        if !self.is_active() {
            return;
        }
        let Some(first) = manifold.solver_contacts.first() else {
            return;
        };
        // World-space points inside the hook.
        let p = if on_ground { first.anchor1 } else { first.anchor2 };
        let at = Vec2::new(p.x as f64, p.y as f64);
        let (friction, _) = self.terrain.ground_at(at, self.ground_friction);
        *manifold.friction = (friction * self.friction_field.factor(at)) as f32;
    }
}
