//! The paper's POMDP baseline (§V-B): the chance-constrained hybrid POMDP solved online by
//! MCTS with double progressive widening over Gaussian beliefs, with a cost-to-go roadmap
//! from the goal as its long-horizon extension.
//!
//! - Belief: mean position and time since the last scan (σ = σ_scan + σ_rate·t, the same
//!   model as the MILP's).
//! - Actions: Move one step in one of 8 directions (or straight into the goal when it is
//!   within a step) or Scan.
//! - Chance constraint as in the paper: a Move is allowed only when, for every obstacle,
//!   the segment keeps the mean κ·σ outside some edge (κ from the same risk allocation as
//!   the MILP and the verifier).
//! - Anytime: stops at `pomdp.iterations` simulations or `pomdp.time_limit` seconds.
//!
//! The returned plan is the tree's most visited action sequence up to its first Scan (the
//! episode re-plans from the scan's real outcome) or until the tree has too few visits to
//! trust, completed from there to the goal set
//! along the roadmap (scans inserted where a step would break the chance constraint), so
//! that it is a whole plan the verifier can check. A plan the verifier rejects is returned
//! with status `no-solution`, never as a plan to execute.

pub mod roadmap;
pub mod search;

use std::time::Instant;

use crate::error::PlannerError;
use crate::plan::{Belief, Plan, PlanReport, PlanStatus, SolveStats, Step};
use crate::planner::{planning_horizon, Planner};
use crate::risk::RiskAllocation;
use crate::verify::verify_plan;
use crate::world::World;

use self::roadmap::Roadmap;
use self::search::{Action, Search};

/// The plan follows the tree while its best action has at least this many visits; below
/// that the roadmap completion takes over.
pub const TRUSTED_VISITS: u32 = 10;

/// MCTS-DPW over beliefs with a roadmap value.
#[derive(Debug, Clone, Copy, Default)]
pub struct PomdpPlanner;

impl Planner for PomdpPlanner {
    fn name(&self) -> &'static str {
        "pomdp"
    }

    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
        let t0 = Instant::now();
        let cfg = &world.planner;
        let settings = cfg.pomdp;
        let horizon = planning_horizon(world, belief);
        let risk = RiskAllocation::new(cfg, world.obstacles.len(), horizon);
        let clearance = risk.kappa * cfg.uncertainty.sigma(cfg.step_time);
        let roadmap = Roadmap::new(world, clearance, settings.roadmap_resolution);
        let mut search = Search::new(world, &roadmap, risk.kappa, belief.position, belief.time_since_scan);
        let mut iterations = 0;
        while iterations < settings.iterations && t0.elapsed().as_secs_f64() < settings.time_limit {
            search.simulate(0, 0);
            iterations += 1;
        }
        let plan = extract_plan(&search, world, belief, horizon);
        let status = match &plan {
            Some(p) if verify_plan(world, p).is_valid() => PlanStatus::Feasible,
            Some(_) => PlanStatus::NoSolution,
            None => PlanStatus::Infeasible,
        };
        let stats = SolveStats {
            wall_time: t0.elapsed().as_secs_f64(),
            horizon,
            gap: f64::NAN,
            iterations,
            ..Default::default()
        };
        Ok(PlanReport { status, plan, stats })
    }
}

/// The tree's best action sequence up to its first Scan, completed along the roadmap; if
/// that cannot be completed within the horizon, the roadmap's plan from the root.
fn extract_plan(search: &Search, world: &World, belief: &Belief, horizon: usize) -> Option<Plan> {
    let cfg = &world.planner;
    let mut steps = Vec::new();
    let (mut mean, mut tau) = (belief.position, belief.time_since_scan);
    let mut id = 0;
    while !search.in_goal(mean, tau) && steps.len() < horizon {
        let Some((action, child, _, visits)) = search.best(id) else {
            break;
        };
        if visits < TRUSTED_VISITS {
            // Too few simulations below here to trust the tree's choice.
            break;
        }
        match action {
            Action::Move(d) => {
                mean = mean + d;
                tau += cfg.step_time;
                steps.push(Step::Move {
                    to: mean,
                    sigma: cfg.uncertainty.sigma(tau),
                });
                id = child;
            }
            Action::Scan => {
                // The plan continues from the prior mean (the paper's maximum-likelihood
                // post-scan belief); the episode re-plans from the real fix anyway.
                steps.push(Step::Scan);
                tau = 0.0;
                break;
            }
        }
    }
    let steps = complete(search, world, steps, mean, tau, horizon).or_else(|| {
        complete(
            search,
            world,
            Vec::new(),
            belief.position,
            belief.time_since_scan,
            horizon,
        )
    })?;
    let objective = steps
        .iter()
        .map(|s| match s {
            Step::Move { .. } => cfg.step_time,
            Step::Scan => cfg.scan_time,
        })
        .sum();
    Some(Plan {
        start: *belief,
        steps,
        horizon,
        objective,
    })
}

/// Extends `steps` (which end at `mean`, `tau`) into the goal set along the roadmap: each
/// step the feasible move that brings the roadmap distance down the most, a scan when no
/// move makes progress safely (or near the goal with σ still too large). `None` when stuck
/// right after a scan or past the horizon.
fn complete(
    search: &Search,
    world: &World,
    mut steps: Vec<Step>,
    mut mean: crate::geometry::Vec2,
    mut tau: f64,
    horizon: usize,
) -> Option<Vec<Step>> {
    let cfg = &world.planner;
    while !search.in_goal(mean, tau) {
        if steps.len() >= horizon {
            return None;
        }
        let here = search.distance(mean);
        let best = search
            .moves(mean, tau)
            .into_iter()
            .map(|d| (search.distance(mean + d), d))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let near_goal = (mean - world.goal).l1() <= cfg.goal_tolerance;
        match best {
            Some((d_next, d)) if !near_goal && d_next < here - 1e-9 => {
                mean = mean + d;
                tau += cfg.step_time;
                steps.push(Step::Move {
                    to: mean,
                    sigma: cfg.uncertainty.sigma(tau),
                });
            }
            _ if tau > 0.0 => {
                steps.push(Step::Scan);
                tau = 0.0;
            }
            _ => return None,
        }
    }
    Some(steps)
}

#[cfg(test)]
mod tests;
