//! The reachable-set search against closed forms and against the plain MILP.

use proptest::prelude::*;
use proptest::test_runner::RngSeed;

use super::{reach_search, ReachOutcome, ReachQuery};
use crate::config::{MilpAlgorithm, RiskSemantics};
use crate::milp::exactness_tests::{plain_plan_from, small_world};
use crate::milp::search::search;
use crate::milp::seed::certify;
use crate::plan::{Belief, Plan, PlanStatus};
use crate::planner::planning_horizon;
use crate::risk::RiskAllocation;
use crate::world::World;

fn world(goal: [f64; 2], obstacles: &str, planner: &str) -> World {
    let text = format!(
        "name = \"t\"\nstart = [0.0, 0.0]\ngoal = [{}, {}]\nbounds = {{ min = [-1.0, -3.0], max = [9.0, 3.0] }}\n{obstacles}\n[planner]\n{planner}\n",
        goal[0], goal[1]
    );
    World::from_toml_str(&text, "test").unwrap()
}

/// A wall across the field at x = 3–3.4 with a gap of half-width `half` about y = 0.
fn wall_with_gap(half: f64) -> String {
    format!(
        "[[obstacles]]\nname = \"low\"\nvertices = [[3.0, -3.0], [3.4, -3.0], [3.4, -{half}], [3.0, -{half}]]\n\
         [[obstacles]]\nname = \"high\"\nvertices = [[3.0, {half}], [3.4, {half}], [3.4, 3.0], [3.0, 3.0]]\n"
    )
}

/// The search from the world's start with no incumbent: its plan (or none).
fn reached(w: &World, piece_limit: usize) -> Option<Option<Plan>> {
    let b = Belief::scanned_at(w.start);
    let n = planning_horizon(w, &b);
    let kappa = RiskAllocation::new(&w.planner, w.inflated_polygons().len(), n).kappa;
    let query = ReachQuery {
        belief: &b,
        horizon: n,
        kappa,
        incumbent: f64::INFINITY,
        piece_limit,
        deadline: None,
    };
    match reach_search(w, query) {
        ReachOutcome::Finished { plan, .. } => Some(plan),
        ReachOutcome::OutOfWork { .. } => None,
    }
}

/// Empty world, goal 4 m along +x: the speed polygon's face normal to x makes a move
/// 0.5·cos(π/16) = 0.4904 m, so ⌈3.75 / 0.4904⌉ = 8 moves, and σ(4 s) = 0.22 > 0.1 forces
/// one scan: 8·0.5 + 100 = 104 s.
#[test]
fn an_empty_world_takes_the_straight_dash_and_one_scan() {
    let w = world([4.0, 0.0], "", "");
    let p = reached(&w, 1_000_000).unwrap().expect("a plan");
    assert_eq!((p.moves(), p.scans()), (8, 1));
    assert!((p.objective - 104.0).abs() < 1e-9);
    assert!(crate::verify::verify_plan(&w, &p).is_valid());
}

/// A wall across the way with a gap: with σ growing fast the gap closes for a blind robot
/// after a few moves, so the plan scans on the way (two scans), which the MILP agrees with.
#[test]
fn a_gap_that_closes_blind_needs_a_scan_before_it() {
    let w = world([7.0, 0.0], &wall_with_gap(0.25), "[planner.uncertainty]\nsigma_rate = 0.06\n");
    let p = reached(&w, 1_000_000).unwrap().expect("a plan");
    let b = Belief::scanned_at(w.start);
    let n = planning_horizon(&w, &b);
    let plain = plain_plan_from(&w, &b, n, n)
        .ok()
        .flatten()
        .expect("the MILP has a plan");
    assert!(
        (p.objective - plain.objective).abs() < 1e-9,
        "reach {} vs MILP {}",
        p.objective,
        plain.objective
    );
    assert_eq!(p.scans(), 2, "one scan before the gap and the final one");
    assert!(
        certify(&w, &b, &p, n).unwrap().is_some(),
        "the plan meets the MILP's rows"
    );
}

/// With a start-up jump (σ_start) the gap of the wall above closes sooner after a scan: the
/// search and the plain MILP (which writes the jump as σ_start·(1 − s_{j−1})) agree on the
/// optimum at every jump, the plans pass the verifier (which evaluates σ(t) itself), the
/// cost never falls as the jump grows and the largest jump costs more than none.
#[test]
fn a_start_up_jump_is_planned_alike_by_the_search_and_the_milp() {
    let wall = wall_with_gap(0.3);
    let mut costs = Vec::new();
    for start in [0.0, 0.05, 0.1] {
        let w = world(
            [7.0, 0.0],
            &wall,
            &format!("scan_time = 5.0\n[planner.uncertainty]\nsigma_rate = 0.03\nsigma_start = {start}\n"),
        );
        let p = reached(&w, 1_000_000).unwrap().expect("a plan");
        let b = Belief::scanned_at(w.start);
        let n = planning_horizon(&w, &b);
        let plain = plain_plan_from(&w, &b, n, n).ok().flatten().expect("the MILP has a plan");
        assert!(
            (p.objective - plain.objective).abs() < 1e-9,
            "σ_start {start}: reach {} vs MILP {}",
            p.objective,
            plain.objective
        );
        assert!(certify(&w, &b, &p, n).unwrap().is_some(), "σ_start {start}: the plan meets the MILP's rows");
        let check = crate::verify::verify_plan(&w, &p);
        assert!(check.is_valid(), "σ_start {start}: {check:?}");
        costs.push(p.objective);
    }
    assert!(costs.windows(2).all(|c| c[1] >= c[0] - 1e-9), "{costs:?}");
    assert!(costs[2] > costs[0] + 1e-9, "the jump changed nothing: {costs:?}");
}

/// With an odd number of speed-polygon sides D ≠ −D: a move west along a vertex covers
/// 0.5 m, east only 0.5·cos(π/5) = 0.40 m. The means within k moves of a goal to the west
/// are goal ⊕ k·(−D); with goal ⊕ k·D the search cut off the 8-move dash and called the
/// heuristic's 10 moves optimal (105 s against the MILP's 104 s).
#[test]
fn an_odd_speed_polygon_is_searched_in_the_direction_of_the_moves() {
    let text = "name = \"t\"\nstart = [0.0, 0.0]\ngoal = [-4.0, 0.0]\n\
                bounds = { min = [-5.0, -2.0], max = [1.0, 2.0] }\n[planner]\nspeed_polygon_sides = 5\n";
    let w = World::from_toml_str(text, "odd").unwrap();
    assert_eq!(w.planner.solver.algorithm, MilpAlgorithm::Reach);
    let b = Belief {
        position: w.start,
        time_since_scan: 2.0,
    };
    let n = planning_horizon(&w, &b);
    let plain = plain_plan_from(&w, &b, n, n)
        .ok()
        .flatten()
        .expect("the MILP has a plan");
    let out = search(&w, &b).unwrap();
    assert_eq!(out.status, PlanStatus::Optimal);
    let found = out.plan.unwrap();
    assert!(
        (found.objective - plain.objective).abs() < 1e-9,
        "reach {} vs MILP {}",
        found.objective,
        plain.objective
    );
    assert!(
        (plain.objective - 104.0).abs() < 1e-9,
        "8 moves west and a scan: {}",
        plain.objective
    );
    assert_eq!(out.solves, 0, "reach itself, no MILP fallback");
}

/// Out of pieces, the search says so (no claim), and the `reach` algorithm then falls back
/// to the scan-staged search with the same optimum.
#[test]
fn out_of_pieces_it_falls_back_to_the_staged_search() {
    let w = world(
        [4.0, 0.0],
        "[[obstacles]]\nname = \"box\"\nvertices = [[1.5, -0.5], [2.5, -0.5], [2.5, 0.5], [1.5, 0.5]]\n",
        "",
    );
    assert!(reached(&w, 3).is_none(), "three pieces are not enough");
    let mut cfg = w.planner.clone();
    cfg.solver.algorithm = MilpAlgorithm::Reach;
    cfg.solver.reach_pieces = 3;
    let starved = w.with_planner(cfg.clone()).unwrap();
    cfg.solver.reach_pieces = 1_000_000;
    let fed = w.with_planner(cfg).unwrap();
    let b = Belief::scanned_at(w.start);
    let (a, c) = (search(&starved, &b).unwrap(), search(&fed, &b).unwrap());
    assert_eq!(a.status, PlanStatus::Optimal);
    assert_eq!(c.status, PlanStatus::Optimal);
    assert!(a.solves > 0, "the staged search ran");
    assert_eq!(c.solves, 0, "no MILP needed");
    assert!((a.plan.unwrap().objective - c.plan.unwrap().objective).abs() < 1e-9);
}

/// 24 cases by default (CI); `BLISS_REACH_CASES=200` for a longer run.
fn config() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("BLISS_REACH_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(24),
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x5ea_c4ed),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// On seeded small random worlds, from the start and with no incumbent, the search's
    /// plan has the plain MILP's optimal objective (full horizon, every speed-up off), meets
    /// the MILP's rows and passes the verifier; where the MILP has no plan, neither has it.
    #[test]
    fn reach_finds_the_plain_milp_optimum(
        seed in 0u64..10_000,
        obstacles in 1usize..=3,
        sigma_rate in prop::sample::select(vec![0.02, 0.05, 0.1, 0.15]),
        episode in any::<bool>(),
    ) {
        let semantics = if episode { RiskSemantics::Episode } else { RiskSemantics::PerStep };
        let Some(w) = small_world(seed, obstacles, sigma_rate, semantics) else {
            return Ok(());
        };
        let b = Belief::scanned_at(w.start);
        let n = planning_horizon(&w, &b);
        let Ok(plain) = plain_plan_from(&w, &b, n, n) else {
            eprintln!("seed {seed}: plain formulation hit the wall clock; case skipped");
            return Ok(());
        };
        let found = reached(&w, 5_000_000).expect("enough pieces for a small world");
        match (&plain, &found) {
            (Some(p), Some(q)) => {
                prop_assert!((p.objective - q.objective).abs() < 1e-6, "seed {seed}: reach {} vs plain {}", q.objective, p.objective);
                prop_assert!(certify(&w, &b, q, n).unwrap().is_some(), "seed {seed}: the plan breaks a MILP row");
                let check = crate::verify::verify_plan(&w, q);
                prop_assert!(check.is_valid(), "seed {seed}: {check:?}");
            }
            (None, None) => {}
            _ => prop_assert!(false, "seed {seed}: plain {:?} vs reach {:?}", plain.map(|p| p.objective), found.map(|p| p.objective)),
        }
    }
}
