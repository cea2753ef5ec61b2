//! Spending an episode's Δc where the plan needs it.
//!
//! Under `episode` semantics a planner splits Δc uniformly, δ = Δc / (obstacles × horizon),
//! so every step keeps κσ from every obstacle. A plan's true risk (`plan_risk`: the union
//! bound over its steps and obstacles) is usually far below Δc, because most steps are far
//! from most obstacles. The search re-plans with every (step, obstacle) pair at a larger
//! δ = s × the uniform one (a per-step call with tolerance obstacles × δ) and keeps the
//! fastest plan whose true risk is still at most Δc: the risk the far steps do not use goes
//! to the tight ones. It is a one-parameter form of iterative risk allocation (Ono &
//! Williams, 2008): a bisection on log s from the uniform split up to δ = Δc (one pair may
//! take it all; per-step tolerance below 0.9), a fixed number of calls (no clock), and
//! every accepted plan passes the verifier's episode rule, so the guarantee is the uniform
//! split's. The uniform plan itself (s = 1) is always a candidate, and a faster plan
//! replaces it only when its execution time is lower.

use crate::config::RiskSemantics;
use crate::error::PlannerError;
use crate::plan::{Belief, Plan, PlanReport};
use crate::planner::{planning_horizon, Planner};
use crate::risk::RiskAllocation;
use crate::verify::verify_plan;
use crate::world::World;

/// The largest per-step tolerance (obstacles × δ) a search call may get (a Δc must stay
/// below 1).
const MAX_SEARCH_RISK: f64 = 0.9;

/// Settings of the episode risk search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RiskSearch {
    /// Bisection calls after the uniform one; 0 plans with the uniform split only.
    pub steps: usize,
}

impl Default for RiskSearch {
    /// 3 calls after the uniform one: s to within a factor top^(1/8), top = min(obstacles ×
    /// horizon, 0.9 × horizon / Δc). On the paper maps (point mass, Δc 0.05) 3 and 4 calls
    /// gave the same execution times (scans decide them), 4 at about 1.25× the planning
    /// time of 3.
    fn default() -> Self {
        Self { steps: 3 }
    }
}

/// The plan the search returns and what the search did.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchedPlan {
    /// The chosen call's report, with the wall time of every call of the search.
    pub report: PlanReport,
    /// Planning calls made (1 without a search).
    pub calls: usize,
    /// s of the chosen plan: it was planned with every pair at s × the uniform split's δ
    /// (1: the uniform split).
    pub scale: f64,
    /// κ of the chosen call's chance constraints (what the plan keeps from every edge it
    /// keeps clear of, in σ): that call's world's, over the plan's horizon (NaN without a
    /// plan).
    pub kappa: f64,
}

/// κ of the chance constraints `world` holds `report`'s plan to (NaN without a plan).
fn kappa_of(world: &World, report: &PlanReport) -> f64 {
    report.plan.as_ref().map_or(f64::NAN, |p| plan_kappa(world, p))
}

/// κ of the chance constraints a plan made in `world` keeps (uniform split of Δc over
/// the plan's horizon and the world's obstacles).
pub fn plan_kappa(world: &World, plan: &Plan) -> f64 {
    RiskAllocation::new(&world.planner, world.inflated_polygons().len(), plan.horizon).kappa
}

impl RiskSearch {
    /// Plans from `belief` in `world` (re-plans from `previous` when given, as the planner's
    /// `replan`). Without obstacles, under per-step semantics or with `steps` 0 this is one
    /// call of `planner`.
    pub fn plan(
        &self,
        planner: &dyn Planner,
        world: &World,
        belief: &Belief,
        previous: Option<&Plan>,
    ) -> Result<SearchedPlan, PlannerError> {
        let call = |w: &World| match previous {
            Some(p) => planner.replan(w, belief, p),
            None => planner.plan(w, belief),
        };
        let uniform = call(world)?;
        let cfg = &world.planner;
        let obstacles = world.obstacles.len();
        let at_goal = uniform.plan.as_ref().is_some_and(|p| p.steps.is_empty());
        let mut best = SearchedPlan {
            kappa: kappa_of(world, &uniform),
            report: uniform,
            calls: 1,
            scale: 1.0,
        };
        if self.steps == 0 || cfg.risk_semantics != RiskSemantics::Episode || obstacles == 0 || at_goal {
            return Ok(best);
        }
        // δ per (step, obstacle) pair: from the uniform split up to Δc itself (one pair may
        // take the whole budget), with the per-step tolerance obstacles × δ below 1.
        let pairs = obstacles as f64;
        let uniform_delta = cfg.risk / (pairs * planning_horizon(world, belief).max(1) as f64);
        let top = cfg.risk.min(MAX_SEARCH_RISK / pairs) / uniform_delta;
        if top <= 1.0 {
            return Ok(best);
        }
        let mut wall = best.report.stats.wall_time;
        let time_of = |r: &PlanReport| {
            r.plan
                .as_ref()
                .filter(|_| r.status.has_plan())
                .map_or(f64::INFINITY, |p| p.execution_time(cfg))
        };
        let (mut lo, mut hi) = (0.0f64, top.ln());
        for _ in 0..self.steps {
            let mid = 0.5 * (lo + hi);
            let scale = mid.exp();
            best.calls += 1;
            // Per-step semantics with tolerance obstacles × δ: every pair at δ = s × uniform
            // (below MAX_SEARCH_RISK, so the world is valid). A call that fails (the solver
            // rejecting a model) only loses this candidate: the uniform plan, or a better
            // one already found, still stands.
            let r = world
                .with_risk_semantics(pairs * uniform_delta * scale, RiskSemantics::PerStep)
                .ok()
                .and_then(|w| call(&w).ok().map(|r| (kappa_of(&w, &r), r)));
            let Some((kappa, r)) = r else {
                hi = mid;
                continue;
            };
            wall += r.stats.wall_time;
            let certified = r.status.has_plan() && r.plan.as_ref().is_some_and(|p| verify_plan(world, p).is_valid());
            if certified {
                lo = mid;
                if time_of(&r) < time_of(&best.report) - 1e-9 {
                    best.report = r;
                    best.scale = scale;
                    best.kappa = kappa;
                }
            } else {
                hi = mid;
            }
        }
        best.report.stats.wall_time = wall;
        Ok(best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::MilpPlanner;
    use crate::plan_risk::plan_risk;

    /// A wall with a gap on the way to the goal: the uniform split keeps every step κσ from
    /// both wall halves (and a far block), which the blind robot cannot do through the gap.
    fn gap_world(semantics: &str, risk: f64) -> World {
        World::from_toml_str(
            &format!(
                "name='gap'\nstart=[0.0,0.0]\ngoal=[6.0,0.0]\nbounds={{min=[-1.0,-3.0],max=[7.0,3.0]}}\n\
                 [planner]\nrisk={risk}\nrisk_semantics='{semantics}'\n\
                 uncertainty={{sigma_scan=0.02,sigma_rate=0.03}}\n\
                 [[obstacles]]\nname='south'\nvertices=[[3.0,-3.0],[3.4,-3.0],[3.4,-0.35],[3.0,-0.35]]\n\
                 [[obstacles]]\nname='north'\nvertices=[[3.0,0.35],[3.4,0.35],[3.4,3.0],[3.0,3.0]]\n\
                 [[obstacles]]\nname='far'\nvertices=[[0.0,2.0],[1.0,2.0],[1.0,2.5],[0.0,2.5]]\n"
            ),
            "gap",
        )
        .unwrap()
    }

    #[test]
    fn the_search_keeps_the_episode_risk_and_plans_faster_than_the_uniform_split() {
        let w = gap_world("episode", 0.05);
        let b = Belief::scanned_at(w.start);
        let uniform = RiskSearch { steps: 0 }.plan(&MilpPlanner, &w, &b, None).unwrap();
        let searched = RiskSearch::default().plan(&MilpPlanner, &w, &b, None).unwrap();
        let (u, s) = (
            uniform.report.plan.clone().unwrap(),
            searched.report.plan.clone().unwrap(),
        );
        let cfg = &w.planner;
        assert_eq!(searched.calls, 4);
        assert!(searched.scale > 1.0, "{searched:?}");
        assert!(
            s.execution_time(cfg) < u.execution_time(cfg) - 1e-9,
            "searched {} s, uniform {} s",
            s.execution_time(cfg),
            u.execution_time(cfg)
        );
        let (ru, rs) = (plan_risk(&w, &u).total, plan_risk(&w, &s).total);
        assert!(
            rs <= 0.05 * (1.0 + 1e-12) && ru <= rs,
            "risk: uniform {ru}, searched {rs}"
        );
        assert!(verify_plan(&w, &s).is_valid());
        // κ is the chosen call's: the searched plan keeps it, and it is below the uniform's,
        // which the searched plan does not keep.
        use crate::refine::smallest_margin;
        assert!(
            searched.kappa < uniform.kappa,
            "{} vs {}",
            searched.kappa,
            uniform.kappa
        );
        assert!(smallest_margin(&w, &s, searched.kappa) >= -1e-6);
        assert!(smallest_margin(&w, &s, uniform.kappa) < 0.0);
        assert!(smallest_margin(&w, &u, uniform.kappa) >= -1e-6);
        // The uniform split would have rejected it: some step takes more than
        // δ = Δc / (obstacles × horizon), which per-step semantics checks with Δc / horizon.
        let mut uniform_rule = w.clone();
        uniform_rule.planner.risk_semantics = RiskSemantics::PerStep;
        uniform_rule.planner.risk = 0.05 / s.horizon as f64;
        assert!(
            !verify_plan(&uniform_rule, &s).is_valid(),
            "the searched plan is within the uniform split"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(16))]
        /// On random wall gaps the searched plan never takes more than Δc (the verifier's
        /// episode rule and `plan_risk`) and is never slower than the uniform split's.
        #[test]
        fn the_searched_plan_is_within_budget_and_no_slower(
            half_gap in 0.15f64..0.6, wall_x in 1.5f64..4.0, risk in 0.01f64..0.3, rate in 0.01f64..0.08,
        ) {
            let w = World::from_toml_str(
                &format!(
                    "name='gap'\nstart=[0.0,0.0]\ngoal=[6.0,0.0]\nbounds={{min=[-1.0,-3.0],max=[7.0,3.0]}}\n\
                     [planner]\nrisk={risk}\nrisk_semantics='episode'\n\
                     uncertainty={{sigma_scan=0.02,sigma_rate={rate}}}\n\
                     [[obstacles]]\nname='south'\nvertices=[[{wall_x},-3.0],[{x1},-3.0],[{x1},-{half_gap}],[{wall_x},-{half_gap}]]\n\
                     [[obstacles]]\nname='north'\nvertices=[[{wall_x},{half_gap}],[{x1},{half_gap}],[{x1},3.0],[{wall_x},3.0]]\n",
                    x1 = wall_x + 0.4
                ),
                "gap",
            )
            .unwrap();
            let b = Belief::scanned_at(w.start);
            let uniform = RiskSearch { steps: 0 }.plan(&MilpPlanner, &w, &b, None).unwrap().report;
            let searched = RiskSearch::default().plan(&MilpPlanner, &w, &b, None).unwrap().report;
            let time = |r: &PlanReport| r.plan.as_ref().filter(|_| r.status.has_plan()).map(|p| p.execution_time(&w.planner));
            if let Some(p) = searched.plan.as_ref().filter(|_| searched.status.has_plan()) {
                let risk_taken = plan_risk(&w, p).total;
                proptest::prop_assert!(risk_taken <= risk * (1.0 + 1e-12), "takes {} of Δc {}", risk_taken, risk);
                proptest::prop_assert!(verify_plan(&w, p).is_valid());
            }
            if let Some(tu) = time(&uniform) {
                let ts = time(&searched);
                proptest::prop_assert!(ts.is_some_and(|ts| ts <= tu + 1e-9), "searched {:?} s, uniform {} s", ts, tu);
            }
        }
    }

    #[test]
    fn per_step_semantics_and_zero_steps_make_one_call() {
        let b = Belief::scanned_at(Default::default());
        for (w, search) in [
            (gap_world("per-step", 0.05), RiskSearch::default()),
            (gap_world("episode", 0.05), RiskSearch { steps: 0 }),
        ] {
            let r = search.plan(&MilpPlanner, &w, &b, None).unwrap();
            assert_eq!((r.calls, r.scale), (1, 1.0));
        }
    }
}
