//! The speed-ups of the MILP search are exact: on many seeded small random worlds the
//! scan-staged search (scan-count bound, reachability tube, horizon deepening, certified
//! seeds, shortened horizons) and the monolithic search reach the same optimal objective as
//! the plain formulation with every speed-up off (full horizon, no cuts, no start, no
//! tube). And once the goal clock freezes, a longer horizon does not change the optimum.

use proptest::prelude::*;
use proptest::test_runner::RngSeed;

use crate::config::{MilpAlgorithm, RiskSemantics};
use crate::generator::{random_world, RandomWorldParams};
use crate::plan::{Belief, Plan, PlanStatus};
use crate::planner::planning_horizon;
use crate::world::{Bounds, World};

use super::formulation::{build_stage, ScanCount};
use super::highs_backend::{solve, SolveOptions};
use super::move_bound::MoveBounds;
use super::relaxation::{scan_lower_bound, ScanBound, Tube, COARSE_CELLS, FINE_CELLS};
use super::search::{extract_plan, search, search_from};
use crate::geometry::Vec2;

/// A small world: 1–3 random quadrilaterals between (0, 0) and (4.5, 3.5), with an
/// uncertainty growth that makes 0, 1 or 2 scans optimal depending on the seed.
pub(crate) fn small_world(seed: u64, obstacles: usize, sigma_rate: f64, semantics: RiskSemantics) -> Option<World> {
    let params = RandomWorldParams {
        obstacles,
        start: [0.0, 0.0],
        goal: [4.5, 3.5],
        bounds: Bounds {
            min: [-1.0, -1.0],
            max: [5.5, 4.5],
        },
        half_size: (0.3, 0.8),
        min_gap: 0.4,
        keep_clear: 0.6,
    };
    let mut spec = random_world(seed, &params).ok()?;
    spec.planner.uncertainty.sigma_rate = sigma_rate;
    spec.planner.risk_semantics = semantics;
    spec.planner.solver.node_limit = 1_000_000;
    spec.planner.solver.time_limit = 120.0;
    World::from_spec(spec, "exactness").ok()
}

/// A solve that hit the wall-clock safety net (a slow machine): the case is skipped, not
/// failed, since the claim is about optima, not speed.
pub(crate) struct Unfinished;

/// The plain formulation: horizon `n`, risk over `risk_horizon`, no scan cut, no start,
/// no tube, no shortening.
fn plain_optimum(world: &World, n: usize, risk_horizon: usize) -> Result<Option<f64>, Unfinished> {
    Ok(plain_plan(world, n, risk_horizon)?.map(|p| p.objective))
}

fn plain_plan(world: &World, n: usize, risk_horizon: usize) -> Result<Option<Plan>, Unfinished> {
    plain_plan_from(world, &Belief::scanned_at(world.start), n, risk_horizon)
}

pub(crate) fn plain_plan_from(
    world: &World,
    belief: &Belief,
    n: usize,
    risk_horizon: usize,
) -> Result<Option<Plan>, Unfinished> {
    let belief = *belief;
    let f = build_stage(world, &belief, n, risk_horizon, ScanCount::AtLeast(0), None);
    if f.unreachable {
        return Ok(None);
    }
    let out = solve(
        &f.model,
        &world.planner.solver,
        SolveOptions {
            absolute_gap: Some(0.999 * world.planner.step_time),
            ..Default::default()
        },
    )
    .unwrap();
    match out.status {
        PlanStatus::Optimal | PlanStatus::WithinGap { .. } => Ok(Some(extract_plan(
            world,
            &belief,
            &f,
            out.values.as_ref().unwrap(),
            out.objective,
        ))),
        PlanStatus::Infeasible => Ok(None),
        _ if out.time_limited => Err(Unfinished),
        s => panic!("plain formulation did not finish within its node limit: {s:?}"),
    }
}

fn searched(world: &World, algorithm: MilpAlgorithm) -> Result<Option<f64>, Unfinished> {
    let mut cfg = world.planner.clone();
    cfg.solver.algorithm = algorithm;
    let w = world.with_planner(cfg).unwrap();
    let out = search(&w, &Belief::scanned_at(w.start)).unwrap();
    if let Some(p) = &out.plan {
        let check = crate::verify::verify_plan(&w, p);
        assert!(
            check.is_valid(),
            "{algorithm} search returned a plan the verifier rejects: {check:?}"
        );
    }
    match out.status {
        PlanStatus::Optimal => Ok(Some(out.plan.unwrap().objective)),
        PlanStatus::Infeasible => Ok(None),
        PlanStatus::TimeLimit { .. } => Err(Unfinished),
        s => panic!("{algorithm} search did not finish: {s:?}"),
    }
}

/// The scan-staged search with relative gap `gap`: its objective and reported gap.
fn searched_within(world: &World, gap: f64) -> Result<(Option<f64>, f64), Unfinished> {
    let mut cfg = world.planner.clone();
    cfg.solver.mip_gap = gap;
    let w = world.with_planner(cfg).unwrap();
    let out = search(&w, &Belief::scanned_at(w.start)).unwrap();
    match out.status {
        PlanStatus::Optimal => Ok((Some(out.plan.unwrap().objective), 0.0)),
        PlanStatus::WithinGap { gap } => Ok((Some(out.plan.unwrap().objective), gap)),
        PlanStatus::Infeasible => Ok((None, 0.0)),
        PlanStatus::TimeLimit { .. } => Err(Unfinished),
        s => panic!("search with gap {gap} did not finish: {s:?}"),
    }
}

/// Fixed seed: the same worlds on every run and machine (a failure reproduces).
fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 10,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x0b11_55ed),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn speed_ups_keep_the_optimum(
        seed in 0u64..10_000,
        obstacles in 1usize..=3,
        sigma_rate in prop::sample::select(vec![0.02, 0.05, 0.1, 0.15]),
        episode in any::<bool>(),
    ) {
        let semantics = if episode { RiskSemantics::Episode } else { RiskSemantics::PerStep };
        let Some(w) = small_world(seed, obstacles, sigma_rate, semantics) else {
            return Ok(());
        };
        let belief = Belief::scanned_at(w.start);
        let n_full = planning_horizon(&w, &belief);
        let Ok(plain_best) = plain_plan(&w, n_full, n_full) else {
            eprintln!("seed {seed}: plain formulation hit the wall clock; case skipped");
            return Ok(());
        };
        let plain = plain_best.as_ref().map(|p| p.objective);
        // The relaxations hold the plain optimum: its scan count is at least the bound, and
        // each of its means lies in the tube's box for its step.
        if let Some(p) = &plain_best {
            match scan_lower_bound(&w, &belief, n_full, n_full, FINE_CELLS) {
                ScanBound::AtLeast(k) => prop_assert!(k <= p.scans(), "seed {seed}: bound {k} > {} scans", p.scans()),
                ScanBound::NoPlan => prop_assert!(false, "seed {seed}: relaxation says no plan"),
            }
            let tube = Tube::new(&w, &belief, n_full, n_full);
            let moves = MoveBounds::new(&w, &belief, n_full, COARSE_CELLS).moves(p.scans(), n_full, Some(&tube));
            prop_assert!(
                moves.is_some_and(|m| m <= p.moves()),
                "seed {seed}: move bound {moves:?} with {} scans above the optimum's {} moves", p.scans(), p.moves()
            );
            let boxes = tube.boxes(n_full).expect("the plan fits");
            for (k, q) in p.waypoints().iter().enumerate() {
                let (lo, hi) = boxes[k];
                prop_assert!(
                    q.x >= lo.x - 1e-9 && q.x <= hi.x + 1e-9 && q.y >= lo.y - 1e-9 && q.y <= hi.y + 1e-9,
                    "seed {seed}: step {k} at {q:?} outside the tube box {lo:?}..{hi:?}"
                );
            }
        }
        let (Ok(staged), Ok(monolithic)) = (searched(&w, MilpAlgorithm::ScanStaged), searched(&w, MilpAlgorithm::Monolithic)) else {
            eprintln!("seed {seed}: a search hit the wall clock; case skipped");
            return Ok(());
        };
        let same = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(x), Some(y)) => (x - y).abs() < 1e-6,
            (None, None) => true,
            _ => false,
        };
        prop_assert!(same(staged, plain), "seed {seed}: staged {staged:?} vs plain {plain:?}");
        // With a 1 % gap the plan is within the gap it reports of the plain optimum.
        if let (Some(opt), Ok((found, gap))) = (plain, searched_within(&w, 0.01)) {
            let found = found.expect("a plan exists");
            prop_assert!(gap <= 0.01 + 1e-12 && found >= opt - 1e-6, "seed {seed}: {found} (gap {gap}) vs {opt}");
            prop_assert!((found - opt) / found <= gap + 1e-9, "seed {seed}: true gap above the reported {gap}");
        }
        prop_assert!(same(monolithic, plain), "seed {seed}: monolithic {monolithic:?} vs plain {plain:?}");
        if let Ok(reach) = searched(&w, MilpAlgorithm::Reach) {
            prop_assert!(same(reach, plain), "seed {seed}: reach {reach:?} vs plain {plain:?}");
        }
    }

    #[test]
    fn optimum_does_not_change_with_a_longer_horizon(
        seed in 0u64..10_000,
        obstacles in 1usize..=2,
        extra in 3usize..10,
    ) {
        let Some(w) = small_world(seed, obstacles, 0.05, RiskSemantics::PerStep) else {
            return Ok(());
        };
        let n_full = planning_horizon(&w, &Belief::scanned_at(w.start));
        let (Ok(a), Ok(b)) = (plain_optimum(&w, n_full, n_full), plain_optimum(&w, n_full + extra, n_full)) else {
            eprintln!("seed {seed}: a plain solve hit the wall clock; case skipped");
            return Ok(());
        };
        if let (Some(a), Some(b)) = (a, b) {
            prop_assert!((a - b).abs() < 1e-6, "seed {seed}: N {n_full} gives {a}, N + {extra} gives {b}");
        } else {
            // A longer horizon can only make a plan possible, never impossible.
            prop_assert!(a.is_none(), "seed {seed}: feasible at N = {n_full} but not with {extra} more steps");
        }
    }

    /// A re-plan after a scan whose fix is off the planned scan point: with the rest of the
    /// previous plan offered as starts (`warm_start::continuations`) the search reaches the
    /// plain formulation's optimum from the fix, never below it (an uncertified start that
    /// cuts a corner or jumps too far would be).
    #[test]
    fn warm_starts_keep_the_optimum(
        seed in 0u64..10_000,
        obstacles in 1usize..=3,
        sigma_rate in prop::sample::select(vec![0.1, 0.15, 0.2]),
        dx in -0.15f64..0.15,
        dy in -0.15f64..0.15,
    ) {
        let Some(w) = small_world(seed, obstacles, sigma_rate, RiskSemantics::PerStep) else {
            return Ok(());
        };
        let first = search(&w, &Belief::scanned_at(w.start)).unwrap();
        let Some(previous) = first.plan.filter(|_| first.status == PlanStatus::Optimal) else {
            return Ok(());
        };
        let Some(k) = previous.steps.iter().position(|s| matches!(s, crate::plan::Step::Scan)) else {
            return Ok(());
        };
        if k + 1 == previous.steps.len() {
            return Ok(()); // only the final scan: nothing to continue
        }
        let fix = Belief::scanned_at(previous.waypoints()[k] + Vec2::new(dx, dy));
        let n_full = planning_horizon(&w, &fix);
        let Ok(plain) = plain_plan_from(&w, &fix, n_full, n_full) else {
            eprintln!("seed {seed}: plain formulation hit the wall clock; case skipped");
            return Ok(());
        };
        let step = super::seed::inscribed_step(&w.planner);
        let starts = crate::warm_start::continuations(&w, &fix, &previous, step, n_full);
        let out = search_from(&w, &fix, &starts).unwrap();
        if matches!(out.status, PlanStatus::TimeLimit { .. }) {
            eprintln!("seed {seed}: the re-plan hit the wall clock; case skipped");
            return Ok(());
        }
        if let Some(q) = &out.plan {
            let check = crate::verify::verify_plan(&w, q);
            prop_assert!(check.is_valid(), "seed {seed}: the warm re-plan fails the verifier: {check:?}");
        }
        match (&plain, &out.plan) {
            (Some(p), Some(q)) => prop_assert!(
                (p.objective - q.objective).abs() < 1e-6 && out.status == PlanStatus::Optimal,
                "seed {seed}: warm re-plan {} ({:?}) vs plain {}", q.objective, out.status, p.objective
            ),
            (None, q) => prop_assert!(q.is_none(), "seed {seed}: plain infeasible, warm re-plan found {q:?}"),
            (Some(p), None) => prop_assert!(false, "seed {seed}: plain {} but no warm re-plan ({:?})", p.objective, out.status),
        }
    }
}
