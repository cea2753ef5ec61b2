//! BLISS-TAMP MILP planner: build the formulation, solve it with HiGHS, read the plan.

pub mod formulation;
pub mod highs_backend;
pub mod model;

use std::path::Path;
use std::time::Instant;

use crate::error::PlannerError;
use crate::plan::{Belief, Plan, PlanReport, PlanStatus, SolveStats, Step};
use crate::planner::{planning_horizon, Planner};
use crate::world::World;

use formulation::{build, Formulation};
use highs_backend::{solve, SolveOptions};

/// The paper's planner: a chance-constrained MILP over Move/Scan steps.
#[derive(Debug, Clone, Copy, Default)]
pub struct MilpPlanner;

impl MilpPlanner {
    /// Builds the MILP this planner would solve from `belief` (for export or inspection).
    pub fn formulate(&self, world: &World, belief: &Belief) -> Formulation {
        build(world, belief, planning_horizon(world, belief))
    }

    /// Writes the MILP for `belief` to `path` (`.mps` or `.lp`).
    pub fn export_model(&self, world: &World, belief: &Belief, path: &Path) -> Result<(), PlannerError> {
        highs_backend::export(&self.formulate(world, belief).model, path)
    }
}

impl MilpPlanner {
    /// A feasible starting solution from the risk-aware single-scan heuristic, when it
    /// finds one that fits the model.
    fn incumbent(&self, world: &World, belief: &Belief, f: &Formulation) -> Option<Vec<f64>> {
        let cfg = &world.planner;
        // Just inside the MILP's speed polygon.
        let step = cfg.step_length() * (std::f64::consts::PI / cfg.speed_polygon_sides as f64).cos() * (1.0 - 1e-6);
        // Larger clearances make corner-wrapping steps satisfy the MILP's one-edge rule.
        [0.0, 0.25, 0.5, 1.0].iter().find_map(|&b| {
            let plan = crate::heuristic::single_scan_plan(world, belief, step, f.layout.horizon, b * step)?;
            f.assignment(world, &plan)
        })
    }
}

/// Reads the plan out of a solution: steps until the goal indicator drops to 0.
fn extract_plan(world: &World, belief: &Belief, f: &Formulation, values: &[f64], objective: f64) -> Plan {
    let cfg = &world.planner;
    let l = &f.layout;
    let mut steps = Vec::new();
    let mut t = belief.time_since_scan;
    for k in 0..l.horizon {
        if values[l.outside_goal[k].0] < 0.5 {
            break;
        }
        if values[l.scan[k].0] > 0.5 {
            steps.push(Step::Scan);
            t = 0.0;
        } else {
            t += cfg.step_time;
            let to = crate::geometry::Vec2::new(values[l.x[k + 1].0], values[l.y[k + 1].0]);
            steps.push(Step::Move { to, sigma: cfg.uncertainty.sigma(t) });
        }
    }
    Plan { start: *belief, steps, horizon: l.horizon, objective }
}

impl Planner for MilpPlanner {
    fn name(&self) -> &'static str {
        "milp"
    }

    fn plan(&self, world: &World, belief: &Belief) -> Result<PlanReport, PlannerError> {
        let t0 = Instant::now();
        let cfg = &world.planner;
        let f = self.formulate(world, belief);
        let mut stats = SolveStats {
            wall_time: 0.0,
            horizon: f.layout.horizon,
            binaries: f.model.binaries(),
            continuous: f.model.columns.len() - f.model.binaries(),
            rows: f.model.rows.len(),
            gap: f64::NAN,
        };
        if f.unreachable {
            stats.wall_time = t0.elapsed().as_secs_f64();
            return Ok(PlanReport { status: PlanStatus::Infeasible, plan: None, stats });
        }
        // Every objective value is a whole number of Move-step costs when the scan time is
        // a whole number of steps; then a gap just under one step proves optimality.
        let ratio = cfg.scan_time / cfg.step_time;
        let absolute_gap = ((ratio - ratio.round()).abs() < 1e-9).then_some(0.999 * cfg.step_time);
        let start = self.incumbent(world, belief, &f);
        let out = solve(&f.model, &cfg.solver, SolveOptions { absolute_gap, start })?;
        stats.gap = out.gap;
        // HiGHS reports the relative gap; on the lattice an absolute gap below one step is a
        // proof of optimality.
        let status = match out.status {
            PlanStatus::WithinGap { gap } if absolute_gap.is_some() && (out.objective * gap).abs() < cfg.step_time => {
                PlanStatus::Optimal
            }
            s => s,
        };
        let plan = out.values.as_ref().map(|v| extract_plan(world, belief, &f, v, out.objective));
        stats.wall_time = t0.elapsed().as_secs_f64();
        Ok(PlanReport { status, plan, stats })
    }
}
