//! Risk-aware path heuristic: a fast feasible plan with a single (final) scan, used as the
//! MILP's starting incumbent.
//!
//! A* on a grid where a cell reached after t seconds of blind motion is usable only if it
//! clears every (inflated) obstacle by κ·σ(t) plus a discretisation buffer. Arriving
//! earlier is never worse (σ grows with t), so the first arrival of A* is the one to keep.
//! The path is shortcut with the exact segment test under time-varying σ, resampled at
//! the MILP's step length and checked by the verifier.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::geometry::Vec2;
use crate::plan::{Belief, Plan, Step};
use crate::risk::RiskAllocation;
use crate::verify::{segment_margin, verify_plan};
use crate::world::World;

#[derive(Copy, Clone, PartialEq)]
struct Open {
    f: f64,
    cell: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then_with(|| other.cell.cmp(&self.cell))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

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
    let (lo, hi) = (world.bounds.lo(), world.bounds.hi());
    let nx = (((hi.x - lo.x) / res).ceil() as usize).max(1);
    let ny = (((hi.y - lo.y) / res).ceil() as usize).max(1);
    let center = |c: usize| {
        Vec2::new(
            lo.x + ((c % nx) as f64 + 0.5) * res,
            lo.y + ((c / nx) as f64 + 0.5) * res,
        )
    };
    let clearance: Vec<f64> = (0..nx * ny)
        .map(|c| {
            let p = center(c);
            obstacles
                .iter()
                .map(|o| o.max_outside_distance(p))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let cell_of = |p: Vec2| {
        let i = (((p.x - lo.x) / res).floor().max(0.0) as usize).min(nx - 1);
        let j = (((p.y - lo.y) / res).floor().max(0.0) as usize).min(ny - 1);
        j * nx + i
    };
    let (s, g) = (cell_of(belief.position), cell_of(world.goal));
    let mut best = vec![f64::INFINITY; nx * ny];
    let mut parent = vec![usize::MAX; nx * ny];
    let mut heap = BinaryHeap::new();
    best[s] = (center(s) - belief.position).norm();
    heap.push(Open {
        f: best[s] + (center(s) - world.goal).norm(),
        cell: s,
    });
    let mut closed = vec![false; nx * ny];
    while let Some(Open { cell, .. }) = heap.pop() {
        if closed[cell] {
            continue;
        }
        closed[cell] = true;
        if cell == g {
            break;
        }
        let (ci, cj) = ((cell % nx) as i64, (cell / nx) as i64);
        for (di, dj) in [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
            let (ni, nj) = (ci + di, cj + dj);
            if ni < 0 || nj < 0 || ni >= nx as i64 || nj >= ny as i64 {
                continue;
            }
            let next = nj as usize * nx + ni as usize;
            let step = if di != 0 && dj != 0 {
                std::f64::consts::SQRT_2
            } else {
                1.0
            } * res;
            let cost = best[cell] + step;
            if cost >= best[next] || clearance[next] < kappa * sigma_at(cost) + buffer {
                continue;
            }
            best[next] = cost;
            parent[next] = cell;
            heap.push(Open {
                f: cost + (center(next) - world.goal).norm(),
                cell: next,
            });
        }
    }
    if !best[g].is_finite() {
        return None;
    }
    let mut cells = vec![g];
    while *cells.last().unwrap() != s {
        cells.push(parent[*cells.last().unwrap()]);
    }
    cells.reverse();
    let mut raw = vec![belief.position];
    if cells.len() > 2 {
        raw.extend(cells[1..cells.len() - 1].iter().map(|&c| center(c)));
    }
    raw.push(world.goal);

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
    let waypoints = crate::grid_path::GridPath { points: path }.resample(step_length);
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
