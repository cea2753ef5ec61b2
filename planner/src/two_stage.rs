//! The paper's two-stage baseline (§V-B): plan the path first (A* on a grid with inflated
//! obstacles, shortcut), then schedule scans along it only where the chance constraint
//! would otherwise be violated. The episode loop re-plans after each scan.

use std::time::Instant;

use crate::error::PlannerError;
use crate::grid_path::shortest_path;
use crate::plan::{Belief, Plan, PlanReport, PlanStatus, SolveStats, Step};
use crate::planner::{planning_horizon, Planner};
use crate::risk::RiskAllocation;
use crate::verify::segment_margin;
use crate::world::World;

/// A* path, then greedy scan scheduling.
#[derive(Debug, Clone, Copy, Default)]
pub struct TwoStagePlanner;

impl Planner for TwoStagePlanner {
    fn name(&self) -> &'static str {
        "two-stage"
    }

    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
        let t0 = Instant::now();
        let cfg = &world.planner;
        let model = cfg.uncertainty;
        let horizon = planning_horizon(world, belief);
        let obstacles = world.inflated_polygons();
        let risk = RiskAllocation::new(cfg, obstacles.len(), horizon);
        // Grow obstacles so that each step is feasible right after a scan: the path keeps
        // κ·σ(one step after a scan) away from every inflated obstacle.
        let clearance = risk.kappa * model.sigma(cfg.step_time) + 1e-3;
        let grown: Vec<_> = obstacles.iter().map(|o| o.offset(clearance)).collect();
        let stats = SolveStats { horizon, gap: f64::NAN, ..Default::default() };
        let finish = |status, plan, mut stats: SolveStats| {
            stats.wall_time = t0.elapsed().as_secs_f64();
            Ok(PlanReport { status, plan, stats })
        };
        let Some(path) = shortest_path(&grown, &world.bounds, belief.position, world.goal, cfg.two_stage.grid_resolution)
        else {
            return finish(PlanStatus::Infeasible, None, stats);
        };
        let waypoints = path.resample(cfg.step_length());

        let mut steps = Vec::new();
        let mut t = belief.time_since_scan;
        let clear = |a, b, t: f64| {
            obstacles
                .iter()
                .all(|o| segment_margin(o, a, b, model.sigma(t), model.sigma(t + cfg.step_time), risk.kappa) >= 0.0)
        };
        for w in waypoints.windows(2) {
            if !clear(w[0], w[1], t) {
                if t == 0.0 || !clear(w[0], w[1], 0.0) {
                    return finish(PlanStatus::Infeasible, None, stats);
                }
                steps.push(Step::Scan);
                t = 0.0;
            }
            t += cfg.step_time;
            steps.push(Step::Move { to: w[1], sigma: model.sigma(t) });
        }
        if model.sigma(t) > cfg.goal_sigma {
            steps.push(Step::Scan);
        }
        let mut plan = Plan { start: *belief, horizon: horizon.max(steps.len()), steps, objective: 0.0 };
        plan.objective = plan.execution_time(cfg);
        finish(PlanStatus::Feasible, Some(plan), stats)
    }
}
