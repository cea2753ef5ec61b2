//! Spending an episode's Δc where the plan needs it.
//!
//! Under `episode` semantics a planner splits Δc uniformly, δ = Δc / (obstacles × horizon),
//! so every step keeps κσ from every obstacle. A plan's risk is usually far below Δc: most
//! steps are far from most obstacles, and the steps of one scan interval share one error
//! draw, so their events overlap. The search re-plans with every (step, obstacle) pair at a
//! larger δ = s × the uniform one (a per-step call with tolerance obstacles × δ) and keeps
//! the fastest plan whose risk, in the world's measure, is still at most Δc: its collision
//! probability (`predicted_risk`, the default) or the union bound over its steps and
//! obstacles (`plan_risk`). The risk the far steps do not use goes to the tight ones. It is
//! a one-parameter form of iterative risk allocation (Ono & Williams, 2008): a bisection on
//! log s from the uniform split up to per-step tolerance 0.9 (under the union bound, up to
//! δ = Δc: one pair may take it all), a fixed number of calls (no clock), and every
//! accepted plan passes the verifier's episode rule in that measure. The uniform plan
//! itself (s = 1) is always a candidate, and a faster plan replaces it only when its
//! execution time is lower. When the uniform plan's probability is above Δc (the pointwise
//! κσ rule does not bound a Move's swept probability) the bisection runs below s = 1.

use crate::config::{RiskMeasure, RiskSemantics};
use crate::error::PlannerError;
use crate::plan::{Belief, Plan, PlanReport};
use crate::planner::{planning_horizon, Planner};
use crate::risk::RiskAllocation;
use crate::verify::verify_plan;
use crate::world::World;

/// The largest per-step tolerance (obstacles × δ) a search call may get (a Δc must stay
/// below 1).
const MAX_SEARCH_RISK: f64 = 0.9;

/// When the uniform split's plan is above Δc in the world's measure (its probability: the
/// pointwise κσ rule does not bound a Move's swept probability), the search shrinks every
/// pair's δ down to the uniform one over this.
const MAX_SHRINK: f64 = 16.0;

/// Settings of the episode risk search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RiskSearch {
    /// Bisection calls after the uniform one; 0 plans with the uniform split only.
    pub steps: usize,
}

impl Default for RiskSearch {
    /// 4 calls after the uniform one: s to within a factor top^(1/16), top the ceiling over
    /// the uniform δ (0.9 × horizon / Δc held to the probability). On the paper maps (point
    /// mass with the planner's errors, Δc 0.05, 200 episodes each) 3 calls left narrow's
    /// and standard's scan-saving plans unfound on many re-plans (ET 150 and 131 s against
    /// 147 and 128 s with 4), and 5 or 6 calls gave the same plans as 4 at up to 2× its
    /// planning time.
    fn default() -> Self {
        Self { steps: 4 }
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
        // A plan is accepted when it passes the verifier's episode rule in the world's
        // measure (the uniform split always meets the union bound).
        let accepted = |r: &PlanReport| {
            r.status.has_plan() && r.plan.as_ref().is_some_and(|p| verify_plan(world, p).is_valid())
        };
        let time_of = |r: &PlanReport| {
            r.plan
                .as_ref()
                .filter(|_| r.status.has_plan())
                .map_or(f64::INFINITY, |p| p.execution_time(cfg))
        };
        let mut best_accepted = accepted(&best.report);
        // δ per (step, obstacle) pair: from the uniform split up to what the measure allows
        // one pair (the union bound: Δc itself; the probability: any δ whose plan it
        // accepts), with the per-step tolerance obstacles × δ below 1.
        let pairs = obstacles as f64;
        let uniform_delta = cfg.risk / (pairs * planning_horizon(world, belief).max(1) as f64);
        let ceiling = match cfg.risk_measure {
            RiskMeasure::UnionBound => cfg.risk.min(MAX_SEARCH_RISK / pairs),
            RiskMeasure::Probability => MAX_SEARCH_RISK / pairs,
        };
        let top = ceiling / uniform_delta;
        // Bisection on log s with lo accepted and hi not: upwards from the uniform split when
        // it is accepted, downwards (to 1 / MAX_SHRINK) when its probability is above Δc.
        let (mut lo, mut hi) = if best_accepted {
            if top <= 1.0 {
                return Ok(best);
            }
            (0.0f64, top.ln())
        } else {
            (-MAX_SHRINK.ln(), 0.0f64)
        };
        let mut wall = best.report.stats.wall_time;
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
            if accepted(&r) {
                lo = mid;
                if !best_accepted || time_of(&r) < time_of(&best.report) - 1e-9 {
                    best.report = r;
                    best.scale = scale;
                    best.kappa = kappa;
                    best_accepted = true;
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
    use crate::predicted_risk::predicted_risk;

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
        let w = gap_world("episode", 0.05).with_risk_measure(RiskMeasure::UnionBound);
        let b = Belief::scanned_at(w.start);
        let uniform = RiskSearch { steps: 0 }.plan(&MilpPlanner, &w, &b, None).unwrap();
        let searched = RiskSearch::default().plan(&MilpPlanner, &w, &b, None).unwrap();
        let (u, s) = (
            uniform.report.plan.clone().unwrap(),
            searched.report.plan.clone().unwrap(),
        );
        let cfg = &w.planner;
        assert_eq!(searched.calls, 1 + RiskSearch::default().steps);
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

    /// A 0.9 m gap 6 m from the start, where σ has grown to 0.2 m: held to the plan's
    /// probability, the search passes it blind (P 3.3e-2 of Δc 0.05, one scan: 109 s); held
    /// to the union bound (6.2e-2 for that plan, the steps in the gap counted apiece), it
    /// scans before the gap (209 s, P 1e-5).
    #[test]
    fn the_probability_search_spends_more_than_the_union_bound_search() {
        let w = World::from_toml_str(
            "name='far-gap'\nstart=[0.0,0.0]\ngoal=[9.0,0.0]\nbounds={min=[-1.0,-3.0],max=[10.0,3.0]}\n\
             [planner]\nrisk=0.05\nrisk_semantics='episode'\nuncertainty={sigma_scan=0.02,sigma_rate=0.03}\n\
             [[obstacles]]\nname='south'\nvertices=[[6.0,-3.0],[6.4,-3.0],[6.4,-0.45],[6.0,-0.45]]\n\
             [[obstacles]]\nname='north'\nvertices=[[6.0,0.45],[6.4,0.45],[6.4,3.0],[6.0,3.0]]\n",
            "far-gap",
        )
        .unwrap();
        let b = Belief::scanned_at(w.start);
        let search = RiskSearch::default();
        let by_bound = search.plan(&MilpPlanner, &w.with_risk_measure(RiskMeasure::UnionBound), &b, None).unwrap();
        let by_probability = search.plan(&MilpPlanner, &w, &b, None).unwrap();
        let (pb, pp) = (
            by_bound.report.plan.clone().unwrap(),
            by_probability.report.plan.clone().unwrap(),
        );
        let (spent_bound, spent_probability) = (predicted_risk(&w, &pb).total, predicted_risk(&w, &pp).total);
        let (tb, tp) = (pb.execution_time(&w.planner), pp.execution_time(&w.planner));
        eprintln!(
            "union-bound search: s {:.3}, P {spent_bound:.4e}, ET {tb}; probability search: s {:.3}, P {spent_probability:.4e}, ET {tp}",
            by_bound.scale, by_probability.scale,
        );
        assert!(spent_probability <= 0.05 * (1.0 + 1e-12));
        assert!(verify_plan(&w, &pp).is_valid());
        assert!(
            spent_probability > 0.5 * 0.05 && spent_probability > 100.0 * spent_bound,
            "probability search spends {spent_probability:.3e}, union-bound search {spent_bound:.3e}"
        );
        assert!(tp < tb - 50.0, "probability search {tp} s, union-bound search {tb} s");
        // The bound's own rule rejects the blind pass.
        assert!(!verify_plan(&w.with_risk_measure(RiskMeasure::UnionBound), &pp).is_valid());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(16))]
        /// On random wall gaps the searched plan never takes more than Δc in either measure
        /// (the verifier's episode rule and `plan_risk` or `predicted_risk` itself) and is
        /// never slower than the uniform split's.
        #[test]
        fn the_searched_plan_is_within_budget_and_no_slower(
            half_gap in 0.15f64..0.6, wall_x in 1.5f64..4.0, risk in 0.01f64..0.3, rate in 0.01f64..0.08,
            union_bound in proptest::bool::ANY,
        ) {
            let measure = if union_bound { RiskMeasure::UnionBound } else { RiskMeasure::Probability };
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
            .unwrap()
            .with_risk_measure(measure);
            let b = Belief::scanned_at(w.start);
            let uniform = RiskSearch { steps: 0 }.plan(&MilpPlanner, &w, &b, None).unwrap().report;
            let searched = RiskSearch::default().plan(&MilpPlanner, &w, &b, None).unwrap().report;
            let time = |r: &PlanReport| r.plan.as_ref().filter(|_| r.status.has_plan()).map(|p| p.execution_time(&w.planner));
            if let Some(p) = searched.plan.as_ref().filter(|_| searched.status.has_plan()) {
                let risk_taken = match measure {
                    RiskMeasure::UnionBound => plan_risk(&w, p).total,
                    RiskMeasure::Probability => predicted_risk(&w, p).total,
                };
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
