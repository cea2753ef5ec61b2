//! The planner interface shared by the MILP and the baselines, and the automatic horizon.

use crate::error::PlannerError;
use crate::grid_path::shortest_path;
use crate::plan::{Belief, Plan, PlanReport};
use crate::world::World;

/// A long-range planner: from a belief to a plan into the goal set, or an outcome saying
/// why not. Planners hold no per-episode state; all settings come from `world.planner`.
pub trait Planner: Send + Sync {
    /// Short name used on the command line and in reports.
    fn name(&self) -> &'static str;
    /// Plans from `belief`. Infeasibility and time-outs are outcomes in the report; `Err`
    /// is reserved for failures of the machinery (e.g. the solver rejecting the model).
    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError>;
    /// Re-plans from `belief`, the fix of the first scan of `previous` (the plan being
    /// executed). A planner that can start from the rest of `previous` overrides this (the
    /// MILP does: `warm_start`); a proven optimum must not depend on it (the plan may, among
    /// equally good ones, and so may a result the work limit ended). The default plans
    /// from scratch.
    fn replan(&self, world: &World, belief: &Belief, previous: &Plan) -> Result<PlanReport, PlannerError> {
        let _ = previous;
        self.plan(world, belief)
    }
    /// Whether `plan` is a function of the world and the belief alone (no randomness, no
    /// wall-clock budget that decides the result in normal operation), so that a batch may
    /// compute a call once and share it between episodes. Default false.
    fn deterministic(&self) -> bool {
        false
    }
}

/// Number of steps N to plan with from `belief`: the configured horizon, or
/// `horizon_factor` × (shortest grid path among the inflated obstacles / step length)
/// + `horizon_slack`.
pub fn planning_horizon(world: &World, belief: &Belief) -> usize {
    let cfg = &world.planner;
    if let Some(n) = cfg.horizon {
        return n;
    }
    let obstacles = world.inflated_polygons();
    let length = shortest_path(
        &obstacles,
        &world.bounds,
        belief.position,
        world.goal,
        cfg.two_stage.grid_resolution,
    )
    .map(|p| p.length())
    .unwrap_or_else(|| (world.goal - belief.position).norm());
    let reach = (length - cfg.goal_tolerance).max(0.0);
    (cfg.horizon_factor * reach / cfg.step_length()).ceil() as usize + cfg.horizon_slack
}
