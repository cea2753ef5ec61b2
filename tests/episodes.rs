//! Closed-loop episodes on the shipped worlds: plans verify, the point mass reaches the
//! goal, results are reproducible, and the MILP beats the two-stage baseline where the
//! paper says it should.

mod common;

use bliss_planner::{verify_plan, Belief, MilpPlanner, PlanStatus, Planner, TwoStagePlanner, World};
use bliss_sim::{run_batch, run_episode, EpisodeSettings, Plant, PointMassParams, PointMassPlant, RunOutcome};

fn world(name: &str) -> World {
    World::load(common::world_path(name)).unwrap()
}

fn episode(w: &World, planner: &dyn Planner, seed: u64) -> RunOutcome {
    let mut plant = PointMassPlant::new(PointMassParams::default());
    run_episode(
        w,
        planner,
        &mut plant,
        seed,
        &EpisodeSettings {
            record_trace: true,
            ..Default::default()
        },
    )
}

/// The outcome without wall-clock fields.
fn deterministic_part(r: &RunOutcome) -> String {
    let mut v = serde_json::to_value(r).unwrap();
    v.as_object_mut().unwrap().remove("compute_time");
    for p in v["plan_log"].as_array_mut().unwrap() {
        p["stats"].as_object_mut().unwrap().remove("wall_time");
    }
    v.to_string()
}

#[test]
fn milp_plans_on_shipped_worlds_pass_the_verifier() {
    for name in ["standard", "entrapped", "narrow"] {
        let w = world(name);
        let r = MilpPlanner.plan(&w, &Belief::scanned_at(w.start)).unwrap();
        assert_eq!(r.status, PlanStatus::Optimal, "{name}");
        let p = r.plan.unwrap();
        let v = verify_plan(&w, &p);
        assert!(v.is_valid(), "{name}: {:?}", v.violations);
        assert!(
            (p.execution_time(&w.planner) - p.objective).abs() < 1e-6,
            "objective is the execution time"
        );
    }
}

#[test]
fn two_stage_plans_pass_the_verifier_and_cost_more_on_narrow() {
    let w = world("narrow");
    let b = Belief::scanned_at(w.start);
    let ts = TwoStagePlanner.plan(&w, &b).unwrap().plan.unwrap();
    assert!(verify_plan(&w, &ts).is_valid());
    let milp = MilpPlanner.plan(&w, &b).unwrap().plan.unwrap();
    assert!(
        ts.scans() > milp.scans(),
        "two-stage goes through the gap and scans before it"
    );
    assert!(milp.objective < ts.objective);
}

#[test]
fn point_mass_episodes_reach_the_goal() {
    for name in ["standard", "narrow"] {
        let w = world(name);
        let r = episode(&w, &MilpPlanner, 11);
        assert!(r.success, "{name}: {:?}", r.end);
        assert!(r.scans >= 1 && r.plans >= 2, "final scan then a re-plan");
        assert!(r.max_drift > 0.0);
        let last = r.trace.last().unwrap();
        assert!((last.estimate - w.goal).l1() <= w.planner.goal_tolerance + 1e-6);
    }
}

#[test]
fn drift_grows_while_blind_and_a_scan_resets_it() {
    let w = world("standard");
    let r = episode(&w, &MilpPlanner, 5);
    let scan = r.trace.iter().position(|t| t.scan && t.time > 0.0).expect("a scan");
    let before = &r.trace[scan - 1];
    let early = &r.trace[2];
    let err = |t: &bliss_sim::episode::TracePoint| (t.truth - t.estimate).norm();
    assert!(err(before) > err(early), "error grows while blind");
    assert!(
        err(&r.trace[scan]) < 0.1,
        "scan resets the estimate to within scan noise"
    );
}

#[test]
fn same_seed_same_episode() {
    let w = world("entrapped");
    let a = episode(&w, &MilpPlanner, 99);
    let b = episode(&w, &MilpPlanner, 99);
    assert_eq!(deterministic_part(&a), deterministic_part(&b));
    let c = episode(&w, &MilpPlanner, 100);
    assert_ne!(a.trace, c.trace, "another seed, other noise");
}

#[test]
fn batch_is_identical_with_one_and_two_threads() {
    let w = world("standard");
    let make = || -> Box<dyn Plant> { Box::new(PointMassPlant::new(PointMassParams::default())) };
    let settings = EpisodeSettings::default();
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run_batch(&w, &TwoStagePlanner, &make, 6, 7, &settings, None))
    };
    let one: Vec<String> = run(1).iter().map(deterministic_part).collect();
    let two: Vec<String> = run(2).iter().map(deterministic_part).collect();
    assert_eq!(one, two);
}

#[test]
fn optimistic_model_shows_up_as_collisions() {
    // Drift 4x the planner's model: the point mass must hit something in some runs.
    let w = world("narrow");
    let make = || -> Box<dyn Plant> {
        Box::new(PointMassPlant::new(PointMassParams {
            noise_scale: 4.0,
            ..Default::default()
        }))
    };
    let runs = run_batch(&w, &TwoStagePlanner, &make, 20, 3, &EpisodeSettings::default(), None);
    assert!(runs.iter().any(|r| !r.collisions.is_empty()));
    assert!(runs.iter().all(|r| r.collisions.is_empty() || !r.success));
}

#[test]
fn pomdp_episode_reaches_the_goal_on_an_empty_world() {
    let w = World::from_toml_str(
        "name = \"empty\"\nstart = [0.0, 0.0]\ngoal = [6.0, 4.0]\nbounds = { min = [-1.0, -1.0], max = [7.0, 5.0] }\n",
        "<test>",
    )
    .unwrap();
    let r = episode(&w, &bliss_planner::PomdpPlanner, 3);
    assert_eq!(r.end, bliss_sim::EpisodeEnd::Reached, "{:?}", r.end);
    assert!(r.success && r.scans >= 1);
    assert!(r.final_goal_error < 0.5);
}

/// A 1.5 m corridor between two long walls, starting 1 mm from the lower wall: no plan
/// meets Δc from there (the first step cannot clear the wall by κσ), so every planning
/// call is infeasible. The episode backs away (a recovery move), re-plans and arrives.
#[test]
fn recovery_move_instead_of_giving_up_next_to_a_wall() {
    let text = "name = \"corridor\"\nstart = [0.5, -0.749]\ngoal = [7.0, 0.0]\n\
                bounds = { min = [-1.0, -2.0], max = [8.0, 2.0] }\n\
                [[obstacles]]\nvertices = [[0.0, -1.5], [6.0, -1.5], [6.0, -0.75], [0.0, -0.75]]\n\
                [[obstacles]]\nvertices = [[0.0, 0.75], [6.0, 0.75], [6.0, 1.5], [0.0, 1.5]]\n";
    let w = World::from_toml_str(text, "corridor").unwrap();
    assert_eq!(
        MilpPlanner.plan(&w, &Belief::scanned_at(w.start)).unwrap().status,
        PlanStatus::Infeasible,
        "the premise: no plan from 1 mm off the wall"
    );
    let run = |max_recoveries| {
        let mut plant = PointMassPlant::new(PointMassParams::default());
        let settings = EpisodeSettings {
            max_recoveries,
            ..Default::default()
        };
        run_episode(&w, &MilpPlanner, &mut plant, 3, &settings)
    };
    let without = run(0);
    assert!(
        matches!(without.end, bliss_sim::EpisodeEnd::PlannerFailed { .. }),
        "{:?}",
        without.end
    );
    let with = run(5);
    assert!(with.recoveries >= 1);
    assert_eq!(with.plan_log[0].status, "recovery");
    assert_eq!(with.end, bliss_sim::EpisodeEnd::Reached, "{:?}", with.plan_log);
}
