//! Body collision monitor and physics sanity checks: every new contact between a robot
//! link and an obstacle (with time, link, obstacle and contact point), the body's minimum
//! clearance to the obstacles, and NaN / explosion / sinking detection.

use bliss_planner::{Vec2, World};
use rapier3d::parry::query;

use super::build::{ColliderTag, Scene};
use crate::plants::{Collision, PlantError};

/// A body moving faster than this is taken as a blow-up, m/s.
pub const MAX_SANE_SPEED: f32 = 20.0;

#[derive(Debug, Clone, Default)]
pub struct ContactMonitor {
    /// (robot body, obstacle) pairs in contact after the last step.
    touching: Vec<(usize, usize)>,
    /// Smallest body–obstacle distance seen since the last `take_clearance`, m.
    clearance: f64,
    /// A pair this close or closer is in contact (the collision rule), m.
    collision_distance: f64,
}

impl ContactMonitor {
    pub fn new(collision_distance: f64) -> Self {
        Self {
            touching: Vec::new(),
            clearance: f64::INFINITY,
            collision_distance,
        }
    }

    /// New robot–obstacle contacts after a step (contacts that persist are reported once).
    /// A pair is in contact when parry's distance between the true shapes is at most the
    /// collision distance: rapier's narrow phase also keeps speculative contacts up to its
    /// prediction distance (about 2 cm) apart, which are near misses, not collisions.
    pub fn new_contacts(&mut self, scene: &Scene, world: &World, link_names: &[String], time: f64) -> Vec<Collision> {
        let mut now = Vec::new();
        let mut events = Vec::new();
        let colliders = &scene.physics.colliders;
        for (oi, &oh) in scene.obstacles.iter().enumerate() {
            for pair in scene.physics.narrow_phase.contact_pairs_with(oh) {
                if !pair.has_any_active_contact() {
                    continue;
                }
                let other = if pair.collider1 == oh {
                    pair.collider2
                } else {
                    pair.collider1
                };
                let Some(c) = colliders.get(other) else { continue };
                let Some(ColliderTag::Robot(bi)) = ColliderTag::decode(c.user_data) else {
                    continue;
                };
                if now.contains(&(bi, oi)) {
                    continue;
                }
                let o = &colliders[oh];
                let apart = query::distance(c.position(), c.shape(), o.position(), o.shape())
                    .map_or(0.0, |d| d.distance as f64);
                if apart > self.collision_distance {
                    continue;
                }
                now.push((bi, oi));
                if !self.touching.contains(&(bi, oi)) {
                    let point = match query::contact(c.position(), c.shape(), o.position(), o.shape(), 0.05) {
                        Ok(Some(k)) => Vec2::new(k.point2.x as f64, k.point2.y as f64),
                        // Separated again by more than the query margin: the link's centre.
                        _ => {
                            let t = c.position().translation;
                            Vec2::new(t.x as f64, t.y as f64)
                        }
                    };
                    events.push(Collision {
                        time,
                        link: link_names[bi].clone(),
                        obstacle: world.obstacles[oi].name.clone(),
                        point,
                    });
                }
            }
        }
        now.sort_unstable();
        self.touching = now;
        events
    }

    /// Updates the minimum clearance between any robot collider and any obstacle.
    pub fn measure_clearance(&mut self, scene: &Scene) {
        let colliders = &scene.physics.colliders;
        for b in &scene.bodies {
            for &ch in &b.colliders {
                let c = &colliders[ch];
                let aabb = c.compute_aabb();
                for &oh in &scene.obstacles {
                    let o = &colliders[oh];
                    // The boxes' gap bounds the distance from below: skip pairs that cannot
                    // beat the minimum so far.
                    let b = o.compute_aabb();
                    let gap = (b.mins - aabb.maxs)
                        .max(aabb.mins - b.maxs)
                        .max(rapier3d::prelude::Vector::ZERO);
                    if gap.length() as f64 >= self.clearance {
                        continue;
                    }
                    if let Ok(d) = query::distance(c.position(), c.shape(), o.position(), o.shape()) {
                        self.clearance = self.clearance.min(d.distance as f64);
                    }
                }
            }
        }
    }

    /// The minimum clearance since the last call, m (∞ without obstacles).
    pub fn take_clearance(&mut self) -> f64 {
        std::mem::replace(&mut self.clearance, f64::INFINITY)
    }
}

/// Fails when any body is NaN, was quarantined by rapier, moves implausibly fast, or has
/// sunk below the ground under it (the heightfield's, if any) by more than `sink_limit` metres.
///
/// rapier contains non-finite state itself: it rolls the body back to its last valid pose,
/// zeroes its velocity and disables it, so a blow-up would otherwise pass as a frozen
/// segment. Its quarantine report (and any disabled body) ends the episode here.
pub fn check_sane(scene: &Scene, time: f64, sink_limit: f32) -> Result<(), PlantError> {
    let quarantine = scene.physics.quarantine();
    for (i, b) in scene.bodies.iter().enumerate() {
        let rb = &scene.physics.bodies[b.body];
        let colliders_hit = b.colliders.iter().any(|c| quarantine.colliders().contains(c));
        if quarantine.bodies().contains(&b.body) || colliders_hit || !rb.is_enabled() {
            return Err(PlantError::Unstable {
                time,
                what: format!("body {i} was quarantined by rapier (its state became non-finite)"),
            });
        }
        let p = rb.translation();
        let v = rb.linvel();
        if !(p.is_finite() && v.is_finite() && rb.angvel().is_finite()) {
            return Err(PlantError::Unstable {
                time,
                what: format!("body {i} has a non-finite state"),
            });
        }
        if v.length() > MAX_SANE_SPEED {
            return Err(PlantError::Unstable {
                time,
                what: format!("body {i} moves at {:.1} m/s", v.length()),
            });
        }
        let ground = scene
            .hooks
            .terrain
            .height_at(bliss_planner::Vec2::new(p.x as f64, p.y as f64)) as f32;
        if p.z < ground - sink_limit {
            return Err(PlantError::Unstable {
                time,
                what: format!("body {i} sank to z = {:.3} m", p.z),
            });
        }
    }
    Ok(())
}
