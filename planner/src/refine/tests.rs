use super::*;
use crate::fixtures::block_world;
use crate::milp::MilpPlanner;
use crate::plan::Belief;
use crate::planner::Planner;
use crate::risk::RiskAllocation;

fn milp_plan(w: &World, from: Belief) -> (Plan, f64) {
    let plan = MilpPlanner.plan(w, &from).unwrap().plan.unwrap();
    let kappa = RiskAllocation::new(&w.planner, w.obstacles.len(), plan.horizon).kappa;
    (plan, kappa)
}

/// The path a turning limit constrains: the point behind the start along `heading`, the
/// start, and every Move end where the robot got to a new place.
fn path(w: &World, plan: &Plan, heading: Option<f64>) -> Vec<Vec2> {
    let step = w.planner.step_length();
    let mut path: Vec<Vec2> = heading
        .map(|h| plan.start.position - Vec2::new(h.cos(), h.sin()) * step)
        .into_iter()
        .collect();
    path.push(plan.start.position);
    for s in &plan.steps {
        if let Step::Move { to, .. } = *s {
            path.push(to);
        }
    }
    path
}

/// max ‖pⱼ₊₁ − 2pⱼ + pⱼ₋₁‖ over the path.
fn largest_bend(path: &[Vec2]) -> f64 {
    path.windows(3)
        .map(|w| (w[2] - w[1] * 2.0 + w[0]).norm())
        .fold(0.0, f64::max)
}

fn radius(r: f64, max_added_moves: usize) -> RefineSettings {
    RefineSettings {
        turning_radius: Some(r),
        max_added_moves,
    }
}

#[test]
fn the_refined_plan_keeps_its_steps_passes_the_verifier_and_gains_clearance() {
    let w = block_world();
    let (plan, kappa) = milp_plan(&w, Belief::scanned_at(w.start));
    let r = refine_plan(&w, &plan, kappa, None, &RefineSettings::default());
    assert_eq!(r.status, RefineStatus::Refined, "{:?}", r.detail);
    let refined = &r.plan;
    assert_eq!((refined.moves(), refined.scans()), (plan.moves(), plan.scans()));
    assert_eq!(refined.execution_time(&w.planner), plan.execution_time(&w.planner));
    let check = verify_plan(&w, refined);
    assert!(check.is_valid(), "{:?}", check.violations);
    assert!((r.margin_before - verify_plan(&w, &plan).min_margin).abs() < 1e-9);
    assert!((r.margin_after - check.min_margin).abs() < 1e-9);
    assert!(
        r.margin_after > r.margin_before + 1e-3,
        "nothing gained: {} vs {}",
        r.margin_after,
        r.margin_before
    );
}

#[test]
fn a_turning_limit_bounds_every_bend() {
    let w = block_world();
    let (plan, kappa) = milp_plan(&w, Belief::scanned_at(w.start));
    let step = w.planner.step_length();
    let limit = step * step / 2.0;
    let r = refine_plan(&w, &plan, kappa, None, &radius(2.0, 0));
    assert_eq!(r.status, RefineStatus::Refined, "{:?}", r.detail);
    assert!(verify_plan(&w, &r.plan).is_valid());
    let bend = largest_bend(&path(&w, &r.plan, None));
    assert!(bend <= limit * (1.0 + 1e-6) + 1e-9, "{bend} > {limit}");
    assert!(
        largest_bend(&path(&w, &plan, None)) > limit,
        "the MILP plan bent less than the limit already"
    );
}

#[test]
fn a_corner_too_sharp_for_the_radius_is_reported_and_the_plan_kept() {
    // The block stands between start and goal: a path with (almost) no bend cannot pass.
    let w = block_world();
    let (plan, kappa) = milp_plan(&w, Belief::scanned_at(w.start));
    let r = refine_plan(&w, &plan, kappa, None, &radius(1e4, 2));
    assert_eq!(r.status, RefineStatus::Untrackable);
    assert_eq!(r.plan, plan);
    assert_eq!(r.solves, 3, "one solve and one per added Move");
}

#[test]
fn added_moves_round_a_corner_that_the_steps_alone_cannot() {
    // Heading away from the goal: the first steps must turn round, which one bend per step
    // of at most 2·asin(L/2R) cannot do in the MILP's steps.
    let w = block_world();
    let start = Belief::scanned_at(w.start);
    let (plan, kappa) = milp_plan(&w, start);
    let heading = Some(-2.4);
    let step = w.planner.step_length();
    let r_min = step;
    let without = refine_plan(&w, &plan, kappa, heading, &radius(r_min, 0));
    assert_eq!(without.status, RefineStatus::Untrackable);
    let with = refine_plan(&w, &plan, kappa, heading, &radius(r_min, 8));
    assert_eq!(with.status, RefineStatus::Refined, "{:?}", with.detail);
    assert!(with.added_moves >= 1);
    assert_eq!(with.plan.moves(), plan.moves() + with.added_moves);
    let cfg = &w.planner;
    let extra = with.added_moves as f64 * cfg.step_time;
    assert!((with.plan.execution_time(cfg) - plan.execution_time(cfg) - extra).abs() < 1e-9);
    assert!((with.plan.objective - plan.objective - extra).abs() < 1e-9);
    assert!(verify_plan(&w, &with.plan).is_valid());
    let bend = largest_bend(&path(&w, &with.plan, heading));
    let limit = step * step / r_min;
    assert!(bend <= limit * (1.0 + 1e-6) + 1e-9, "{bend} > {limit}");
}

/// A plan that ends blind at the goal set's σ cannot take a Move more: a corner that
/// would need one is reported untrackable (with why), not tried and rejected.
#[test]
fn no_move_is_added_that_would_end_above_the_goal_sets_sigma() {
    let w = block_world();
    // Past the block, two steps from the goal: the plan goes there blind.
    let start = Belief::scanned_at(Vec2::new(9.2, 9.2));
    let (plan, kappa) = milp_plan(&w, start);
    assert_eq!(plan.scans(), 0, "{plan:?}");
    let end = end_sigma(&w, plan.start.time_since_scan, &plan.steps);
    let with_goal_sigma = |goal_sigma: f64| {
        let mut cfg = w.planner.clone();
        cfg.goal_sigma = goal_sigma;
        w.with_planner(cfg).unwrap()
    };
    let tight = with_goal_sigma(end + 1e-6);
    assert!(
        verify_plan(&tight, &plan).is_valid(),
        "the plan itself still ends in the goal set"
    );
    // Heading away from the goal, at most ~29° per step: Moves must be added.
    let heading = Some(-2.4);
    let r_min = 2.0 * w.planner.step_length();
    let r = refine_plan(&tight, &plan, kappa, heading, &radius(r_min, 8));
    assert_eq!(r.status, RefineStatus::Untrackable, "{:?}", r.detail);
    assert!(
        r.detail.as_deref().is_some_and(|d| d.contains("goal set")),
        "{:?}",
        r.detail
    );
    assert_eq!((r.plan, r.solves), (plan.clone(), 1));
    // With room in the goal set's σ the same corner is rounded by added Moves.
    let loose = refine_plan(&with_goal_sigma(1.0), &plan, kappa, heading, &radius(r_min, 8));
    assert_eq!(loose.status, RefineStatus::Refined, "{:?}", loose.detail);
    assert!(loose.added_moves >= 1);
}

#[test]
fn the_first_move_turns_from_the_heading() {
    let w = block_world();
    let (plan, kappa) = milp_plan(&w, Belief::scanned_at(w.start));
    let step = w.planner.step_length();
    let settings = radius(step, 6);
    let heading = Some(std::f64::consts::PI);
    let r = refine_plan(&w, &plan, kappa, heading, &settings);
    assert_eq!(r.status, RefineStatus::Refined, "{:?}", r.detail);
    let limit = step;
    assert!(largest_bend(&path(&w, &r.plan, heading)) <= limit * (1.0 + 1e-6) + 1e-9);
    // Without the heading the first move may leave any way; the MILP's does not start
    // backwards, so the free refinement's first bend from the heading is far above it.
    let free = refine_plan(&w, &plan, kappa, None, &settings);
    assert!(largest_bend(&path(&w, &free.plan, heading)) > limit * 1.2);
}

#[test]
fn a_plan_without_moves_is_its_own_refinement() {
    let w = block_world();
    let plan = Plan {
        start: Belief::scanned_at(w.goal),
        steps: vec![Step::Scan],
        horizon: 1,
        objective: 100.0,
    };
    let r = refine_plan(&w, &plan, 2.0, Some(0.0), &radius(0.4, 4));
    assert_eq!((r.status, &r.plan), (RefineStatus::Refined, &plan));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(8))]

    /// From any start and heading, a refined plan passes the verifier, keeps the scans,
    /// bends within the limit and keeps every chance constraint; without a turning limit
    /// it is refined and at least as clear as the input.
    #[test]
    fn refined_plans_are_verified_trackable_and_no_less_clear(
        x in -0.5f64..3.0,
        y in -0.5f64..3.0,
        heading in -3.1f64..3.1,
        r_min in 0.2f64..1.0,
    ) {
        let w = block_world();
        let (plan, kappa) = milp_plan(&w, Belief::scanned_at(Vec2::new(x, y)));
        let r = refine_plan(&w, &plan, kappa, Some(heading), &radius(r_min, 4));
        proptest::prop_assume!(r.status == RefineStatus::Refined);
        proptest::prop_assert!(verify_plan(&w, &r.plan).is_valid());
        proptest::prop_assert_eq!(r.plan.scans(), plan.scans());
        let step = w.planner.step_length();
        let limit = step * step / r_min;
        let bend = largest_bend(&path(&w, &r.plan, Some(heading)));
        proptest::prop_assert!(bend <= limit * (1.0 + 1e-6) + 1e-9, "{} > {}", bend, limit);
        proptest::prop_assert!(r.margin_after >= -1e-6);
        let free = refine_plan(&w, &plan, kappa, None, &RefineSettings::default());
        proptest::prop_assert_eq!(free.status, RefineStatus::Refined);
        proptest::prop_assert!(free.margin_after >= free.margin_before - 1e-6);
    }
}
