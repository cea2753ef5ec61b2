//! The incumbent a MILP search starts from: the cheapest of the heuristic plans (single
//! scan, two-stage, scan schedule), *certified* against the MILP's own rows.
//!
//! A heuristic plan passes the independent verifier (pointwise chance constraints) but may
//! still break a same-edge row of the MILP (one edge must clear both ends of a segment).
//! Its objective is then no upper bound on the MILP's optimum, and a horizon shortened to
//! beat it could cut the optimum off. So a plan becomes the incumbent only once a full
//! column assignment satisfies every row: its binaries from the plan, its continuous
//! columns from the LP that remains with those binaries fixed.

use crate::error::PlannerError;
use crate::plan::{Belief, Plan};
use crate::world::World;

use super::formulation::{build_stage, Formulation, ScanCount};
use super::highs_backend::complete_fixed_integers;

/// Violation up to which an assignment counts as satisfying the MILP's rows.
const ROW_TOLERANCE: f64 = 1e-7;

/// Just inside the MILP's speed polygon: the step length a heuristic plan may use.
pub fn inscribed_step(cfg: &crate::config::PlannerConfig) -> f64 {
    cfg.step_length() * (std::f64::consts::PI / cfg.speed_polygon_sides as f64).cos() * (1.0 - 1e-6)
}

/// The verified heuristic plans for a horizon of `n_full` steps, cheapest first: the
/// single-scan heuristic, the two-stage plan and the scan schedule of the label search.
pub fn heuristic_plans(world: &World, belief: &Belief, n_full: usize) -> Vec<Plan> {
    let cfg = &world.planner;
    let step = inscribed_step(cfg);
    let single = crate::heuristic::single_scan_plan(world, belief, step, n_full);
    let two_stage = crate::two_stage::plan_two_stage(world, belief, step, n_full)
        .filter(|p| p.steps.len() <= n_full && crate::verify::verify_plan(world, p).is_valid());
    let scheduled = crate::heuristic::scheduled_plan(world, belief, step, n_full);
    let mut plans: Vec<Plan> = [single, two_stage, scheduled].into_iter().flatten().collect();
    plans.sort_by(|a, b| a.objective.total_cmp(&b.objective));
    plans
}

/// The cheapest of `heuristic_plans` that certifies against the MILP's rows (`certify`),
/// or `None`.
pub fn certified_heuristic(world: &World, belief: &Belief, n_full: usize) -> Result<Option<Plan>, PlannerError> {
    for p in heuristic_plans(world, belief, n_full) {
        if let Some(c) = certify(world, belief, &p, n_full)? {
            return Ok(Some(c));
        }
    }
    Ok(None)
}

/// A column assignment of `f` for `plan` that satisfies every row and bound, or `None`.
pub fn certified_start(f: &Formulation, world: &World, plan: &Plan) -> Result<Option<Vec<f64>>, PlannerError> {
    let Some(v) = f.assignment(world, plan) else {
        return Ok(None);
    };
    if f.model.max_violation(&v) <= ROW_TOLERANCE {
        return Ok(Some(v));
    }
    complete_fixed_integers(&f.model, &v, &world.planner.solver)
}

/// `plan` certified against the stage model with its own scan count and length (risk
/// allocated over `risk_horizon`): the plan read from a feasible point of the MILP with
/// `plan`'s binaries (its scans, goal indicators and edge choices), or `None` when there
/// is none. Where `plan` itself satisfies every row that is `plan`; otherwise the LP with
/// those binaries fixed has moved its means (e.g. a warm start whose first move was too
/// long from the fix), and the plan returned is the repaired one: never `plan` as given.
pub fn certify(world: &World, belief: &Belief, plan: &Plan, risk_horizon: usize) -> Result<Option<Plan>, PlannerError> {
    let n = plan.steps.len().max(1);
    let f = build_stage(world, belief, n, risk_horizon, ScanCount::Exactly(plan.scans()), None);
    if f.unreachable {
        return Ok(None);
    }
    Ok(certified_start(&f, world, plan)?.map(|v| {
        let mut certified = super::search::extract_plan(world, belief, &f, &v, plan.objective);
        certified.horizon = plan.horizon;
        certified
    }))
}
