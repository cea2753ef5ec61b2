//! Risk-aware path heuristic: a fast feasible plan with a single (final) scan, used as the
//! MILP's starting incumbent.
//!
//! A* on a grid where a cell reached after t seconds of blind motion is usable only if it
//! clears every (inflated) obstacle by κ·σ(t) plus a discretisation buffer. Arriving
//! earlier is never worse (σ grows with t), so the first arrival of A* is the one to keep.
//! The path is shortcut with the exact segment test under time-varying σ, resampled at
//! the MILP's step length and checked by the verifier.

use crate::grid_path::{Grid, GridPath};
use crate::plan::{Belief, Plan, Step};
use crate::risk::RiskAllocation;
use crate::verify::{segment_margin, verify_plan};
use crate::world::World;

/// A plan that moves blind from `belief` to the goal and scans once there, keeping every
/// chance constraint; `None` if the heuristic finds none. `step_length` is the distance of
/// one Move (at most the speed limit × step time), `horizon` the plan's N (it sets the
/// risk allocation and the longest plan allowed).
pub fn single_scan_plan(world: &World, belief: &Belief, step_length: f64, horizon: usize) -> Option<Plan> {
    let cfg = &world.planner;
    let model = cfg.uncertainty;
    let obstacles = world.inflated_polygons();
    let kappa = RiskAllocation::new(cfg, obstacles.len(), horizon).kappa;
    let res = cfg.two_stage.grid_resolution;
    // Cell centres stand for the whole cell: keep ¾ of a cell more than κσ.
    let buffer = 0.75 * res;
    let speed = step_length / cfg.step_time;
    let t0 = belief.time_since_scan;
    let sigma_at = |dist: f64| model.sigma(t0 + dist / speed);
    let grid = Grid::new(&world.bounds, res);
    let clearance: Vec<f64> = (0..grid.cells())
        .map(|c| {
            let p = grid.center(c);
            obstacles
                .iter()
                .map(|o| o.max_outside_distance(p))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    // Arriving earlier is never worse (σ grows with t), so A*'s first arrival is the one
    // to keep, and a cell's test only needs the arrival's path length.
    let raw = grid.astar(belief.position, world.goal, |c, cost| {
        clearance[c] >= kappa * sigma_at(cost) + buffer
    })?;

    // Shortcut under time-varying σ: a jump is allowed if it keeps every chance
    // constraint (with the buffer) at the times it would be flown.
    let mut path = vec![raw[0]];
    let mut dist = 0.0;
    let mut i = 0;
    while i + 1 < raw.len() {
        let mut j = raw.len() - 1;
        loop {
            let len = (raw[j] - raw[i]).norm();
            let ok = obstacles
                .iter()
                .all(|o| segment_margin(o, raw[i], raw[j], sigma_at(dist), sigma_at(dist + len), kappa) >= buffer);
            if ok || j == i + 1 {
                break;
            }
            j -= 1;
        }
        dist += (raw[j] - raw[i]).norm();
        path.push(raw[j]);
        i = j;
    }
    let waypoints = GridPath { points: path }.resample(step_length);
    let mut steps = Vec::with_capacity(waypoints.len());
    let mut t = t0;
    for w in &waypoints[1..] {
        t += cfg.step_time;
        steps.push(Step::Move {
            to: *w,
            sigma: model.sigma(t),
        });
    }
    if model.sigma(t) > cfg.goal_sigma {
        steps.push(Step::Scan);
    }
    if steps.len() > horizon {
        return None;
    }
    let mut plan = Plan {
        start: *belief,
        steps,
        horizon,
        objective: 0.0,
    };
    plan.objective = plan.execution_time(cfg);
    verify_plan(world, &plan).is_valid().then_some(plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_verified_plan_around_a_block() {
        let w = World::from_toml_str(
            r#"name = "t"
start = [0.0, 0.0]
goal = [10.0, 10.0]
bounds = { min = [-1.0, -1.0], max = [11.0, 11.0] }
[[obstacles]]
vertices = [[3.5, 3.5], [6.5, 3.5], [6.5, 6.5], [3.5, 6.5]]
"#,
            "t",
        )
        .unwrap();
        let plan = single_scan_plan(&w, &Belief::scanned_at(w.start), 0.49, 60).unwrap();
        assert_eq!(plan.scans(), 1);
        assert!(matches!(plan.steps.last(), Some(Step::Scan)));
        assert!(verify_plan(&w, &plan).is_valid());
    }
}
