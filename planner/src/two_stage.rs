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

    fn deterministic(&self) -> bool {
        true
    }

    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
        let t0 = Instant::now();
        let horizon = planning_horizon(world, belief);
        let plan = plan_two_stage(world, belief, world.planner.step_length(), horizon);
        let status = if plan.is_some() {
            PlanStatus::Feasible
        } else {
            PlanStatus::Infeasible
        };
        let stats = SolveStats {
            horizon,
            gap: f64::NAN,
            wall_time: t0.elapsed().as_secs_f64(),
            ..Default::default()
        };
        Ok(PlanReport { status, plan, stats })
    }
}

/// The two-stage plan with Moves of `step_length` and risk allocated for `horizon` steps,
/// or `None` when the path cannot be made safe even with scans.
pub fn plan_two_stage(world: &World, belief: &Belief, step_length: f64, horizon: usize) -> Option<Plan> {
    let cfg = &world.planner;
    let model = cfg.uncertainty;
    let obstacles = world.inflated_polygons();
    let risk = RiskAllocation::new(cfg, obstacles.len(), horizon);
    // Grow obstacles so that each step is feasible right after a scan: the path keeps
    // κ·σ(one step after a scan) away from every inflated obstacle.
    let clearance = risk.kappa * model.sigma(cfg.step_time) + 1e-3;
    let grown: Vec<_> = obstacles.iter().map(|o| o.offset(clearance)).collect();
    let path = shortest_path(
        &grown,
        &world.bounds,
        belief.position,
        world.goal,
        cfg.two_stage.grid_resolution,
    )?;
    let waypoints = path.resample(step_length);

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
                return None;
            }
            steps.push(Step::Scan);
            t = 0.0;
        }
        t += cfg.step_time;
        steps.push(Step::Move {
            to: w[1],
            sigma: model.sigma(t),
        });
    }
    if model.sigma(t) > cfg.goal_sigma {
        steps.push(Step::Scan);
    }
    let horizon = horizon.max(steps.len());
    Some(Plan::timed(*belief, steps, horizon, cfg))
}
