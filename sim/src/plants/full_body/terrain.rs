//! The world's terrain patches in the physics: each ground contact manifold gets the
//! friction of the patch under it (rapier's `modify_solver_contacts` hook; friction is per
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
}

impl TerrainHooks {
    /// Whether the ground needs the hook at all (no patches: flat ice everywhere).
    pub fn is_active(&self) -> bool {
        !self.terrain.patches.is_empty()
    }

    /// The screw traction factor at a point of the ground plane (1 outside every patch).
    pub fn traction_at(&self, p: Vector) -> f64 {
        self.terrain
            .ground_at(Vec2::new(p.x as f64, p.y as f64), self.ground_friction)
            .1
    }
}

impl PhysicsHooks for TerrainHooks {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let on_ground = context.collider1 == self.ground;
        if !on_ground && context.collider2 != self.ground {
            return;
        }
        let ModifiableContacts::Rigid(manifold) = &mut context.contacts else {
            return;
        };
        let Some(first) = manifold.solver_contacts.first() else {
            return;
        };
        // World-space points inside the hook.
        let p = if on_ground { first.anchor1 } else { first.anchor2 };
        let (friction, _) = self
            .terrain
            .ground_at(Vec2::new(p.x as f64, p.y as f64), self.ground_friction);
        *manifold.friction = friction as f32;
    }
}
