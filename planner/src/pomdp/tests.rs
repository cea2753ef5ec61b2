use super::*;
use crate::geometry::Vec2;

fn world(text: &str) -> World {
    World::from_toml_str(text, "<test>").unwrap()
}

fn empty() -> World {
    world(
        "name = \"empty\"\nstart = [0.0, 0.0]\ngoal = [5.0, 5.0]\nbounds = { min = [-1.0, -1.0], max = [6.0, 6.0] }\n",
    )
}

fn with_budget(w: &World, iterations: usize, time_limit: f64) -> World {
    let mut cfg = w.planner.clone();
    cfg.pomdp.iterations = iterations;
    cfg.pomdp.time_limit = time_limit;
    w.with_planner(cfg).unwrap()
}

fn shipped(name: &str) -> World {
    World::load(format!("{}/../worlds/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

#[test]
fn empty_world_plan_reaches_the_goal_and_verifies() {
    let w = with_budget(&empty(), 500, 10.0);
    let r = PomdpPlanner.plan(&w, &Belief::scanned_at(w.start)).unwrap();
    assert_eq!(r.status, PlanStatus::Feasible);
    let plan = r.plan.unwrap();
    assert!(verify_plan(&w, &plan).is_valid());
    // The straight 7.07 m needs 15 steps of 0.5 m at least, and one final scan.
    assert!(plan.moves() >= 15 && plan.moves() <= 20, "{} moves", plan.moves());
    assert_eq!(plan.scans(), 1);
    assert_eq!(r.stats.iterations, 500);
}

#[test]
fn same_seed_same_plan_other_seed_may_differ_but_stays_valid() {
    let w = with_budget(&shipped("standard"), 800, 30.0);
    let b = Belief::scanned_at(w.start);
    let a = PomdpPlanner.plan(&w, &b).unwrap();
    let again = PomdpPlanner.plan(&w, &b).unwrap();
    assert_eq!(a.plan, again.plan);
    let mut cfg = w.planner.clone();
    cfg.pomdp.seed = 99;
    let w2 = w.with_planner(cfg).unwrap();
    let other = PomdpPlanner.plan(&w2, &b).unwrap();
    if let Some(p) = other.plan.filter(|_| other.status.has_plan()) {
        assert!(verify_plan(&w2, &p).is_valid());
    }
}

#[test]
fn respects_its_time_budget() {
    let w = with_budget(&shipped("narrow"), usize::MAX, 0.3);
    let r = PomdpPlanner.plan(&w, &Belief::scanned_at(w.start)).unwrap();
    assert!(r.stats.iterations < usize::MAX && r.stats.iterations > 0);
    // Budget plus roadmap building and plan extraction.
    assert!(r.stats.wall_time < 0.3 + 1.0, "{} s", r.stats.wall_time);
}

#[test]
fn never_returns_an_executable_plan_the_verifier_rejects() {
    for name in ["standard", "entrapped", "narrow"] {
        let w = with_budget(&shipped(name), 600, 20.0);
        let mut plans = 0;
        for start in [w.start, Vec2::new(2.0, 1.0)] {
            let b = Belief::scanned_at(start);
            let r = PomdpPlanner.plan(&w, &b).unwrap();
            if r.status.has_plan() {
                let p = r.plan.as_ref().unwrap();
                let v = verify_plan(&w, p);
                assert!(v.is_valid(), "{name} from {start:?}: {:?}", v.violations);
                plans += 1;
            }
        }
        assert!(plans > 0, "{name}: the POMDP planner found no plan at all");
    }
}

#[test]
fn a_sealed_goal_is_infeasible_not_a_plan() {
    let w = world(
        r#"
name = "sealed"
start = [0.0, 0.0]
goal = [5.0, 5.0]
bounds = { min = [-1.0, -1.0], max = [8.0, 8.0] }
[[obstacles]]
vertices = [[3.5, 3.5], [6.5, 3.5], [6.5, 4.0], [3.5, 4.0]]
[[obstacles]]
vertices = [[3.5, 6.0], [6.5, 6.0], [6.5, 6.5], [3.5, 6.5]]
[[obstacles]]
vertices = [[3.5, 4.0], [4.0, 4.0], [4.0, 6.0], [3.5, 6.0]]
[[obstacles]]
vertices = [[6.0, 4.0], [6.5, 4.0], [6.5, 6.0], [6.0, 6.0]]
"#,
    );
    let w = with_budget(&w, 300, 10.0);
    let r = PomdpPlanner.plan(&w, &Belief::scanned_at(w.start)).unwrap();
    assert!(!r.status.has_plan(), "{:?}", r.status);
}
