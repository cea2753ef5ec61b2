//! Recovery when no plan meets Δc from the current belief: the one move that gains the
//! most chance margin, after which the episode re-plans.
//!
//! This happens when a scan fix lands so close to an obstacle (or after drift) that even
//! the first step cannot clear it by κ·σ: every planner then reports `infeasible`. Giving
//! up would end the episode; a robot backs away instead. The move is chosen among 2M
//! directions (M = sides of the speed polygon), at the full inscribed step and at half of
//! it, by the largest resulting margin min_o (maxᵢ(nᵢ·p − bᵢ) − κ·σ), and kept only if it
//! improves the margin. It is reported with status `recovery` and counted in the tables.

use crate::geometry::Vec2;
use crate::plan::{Belief, Plan, Step};
use crate::planner::planning_horizon;
use crate::risk::RiskAllocation;
use crate::world::World;

/// Chance margin at `p` with clock `tau`: how far the mean clears every (inflated)
/// obstacle beyond κσ (negative inside the margin).
fn margin(world: &World, kappa: f64, p: Vec2, tau: f64) -> f64 {
    let sigma = world.planner.uncertainty.sigma(tau);
    world
        .inflated_polygons()
        .iter()
        .map(|o| o.max_outside_distance(p) - kappa * sigma)
        .fold(f64::INFINITY, f64::min)
}

/// The recovery move from `belief`, or `None` when no move improves the margin (or there
/// are no obstacles to back away from).
pub fn recovery_plan(world: &World, belief: &Belief) -> Option<Plan> {
    let cfg = &world.planner;
    let n = planning_horizon(world, belief);
    let kappa = RiskAllocation::new(cfg, world.obstacles.len(), n).kappa;
    let here = margin(world, kappa, belief.position, belief.time_since_scan);
    let tau = belief.time_since_scan + cfg.step_time;
    let step = crate::milp::seed::inscribed_step(cfg);
    let (lo, hi) = world.bounds.grown_to(belief.position);
    let directions = 2 * cfg.speed_polygon_sides;
    let mut best: Option<(f64, Vec2)> = None;
    for j in 0..directions {
        let a = std::f64::consts::TAU * j as f64 / directions as f64;
        for length in [step, 0.5 * step] {
            let to = belief.position + Vec2::new(a.cos(), a.sin()).scale(length);
            if to.x < lo.x || to.x > hi.x || to.y < lo.y || to.y > hi.y {
                continue;
            }
            let m = margin(world, kappa, to, tau);
            // Strictly better only: ties keep the first direction (deterministic).
            if best.is_none_or(|(b, _)| m > b + 1e-12) {
                best = Some((m, to));
            }
        }
    }
    let (m, to) = best?;
    (m.is_finite() && m > here + 1e-9).then(|| Plan {
        start: *belief,
        steps: vec![Step::Move {
            to,
            sigma: cfg.uncertainty.sigma(tau),
        }],
        horizon: 1,
        objective: cfg.step_time,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> World {
        World::from_toml_str(
            "name = \"r\"\nstart = [0.0, 0.0]\ngoal = [6.0, 0.0]\nbounds = { min = [-1.0, -3.0], max = [7.0, 3.0] }\n\
             [[obstacles]]\nvertices = [[2.0, -1.0], [3.0, -1.0], [3.0, 1.0], [2.0, 1.0]]\n",
            "t",
        )
        .unwrap()
    }

    #[test]
    fn backs_away_from_the_nearest_wall() {
        let w = world();
        // 1 mm left of the block's west face: the move must head west (−x).
        let b = Belief::scanned_at(Vec2::new(1.999, 0.2));
        let p = recovery_plan(&w, &b).expect("a recovery move");
        let Step::Move { to, .. } = p.steps[0] else { panic!() };
        assert!(to.x < 1.999 - 0.4, "moved to {to:?}");
        assert!((to.y - 0.2).abs() < 0.2, "mostly straight away from the face: {to:?}");
        let kappa = RiskAllocation::new(&w.planner, 1, planning_horizon(&w, &b)).kappa;
        assert!(margin(&w, kappa, to, 0.5) > margin(&w, kappa, b.position, 0.0));
    }

    #[test]
    fn no_recovery_in_open_space() {
        let w = World::from_toml_str(
            "name = \"o\"\nstart = [0.0, 0.0]\ngoal = [6.0, 0.0]\nbounds = { min = [-1.0, -3.0], max = [7.0, 3.0] }\n",
            "t",
        )
        .unwrap();
        assert!(recovery_plan(&w, &Belief::scanned_at(Vec2::new(1.0, 0.0))).is_none());
    }
}
