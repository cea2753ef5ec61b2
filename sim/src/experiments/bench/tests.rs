use super::*;

fn standard() -> World {
    World::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds/standard.toml")).unwrap()
}

/// The first-plan bench refines each plan as an episode would and reports it: with a
/// turning radius and a heading the refinement runs and raises the smallest margin of
/// the MILP's plan (which hugs its κσ boundary); the table shows it.
#[test]
fn first_plans_report_the_refinement_of_each_plan() {
    let entry = FirstPlanWorld {
        name: "standard".into(),
        settings: "robot".into(),
        world: standard(),
        turning_radius: Some(0.37),
        heading: Some(std::f64::consts::FRAC_PI_4),
    };
    let rows = first_plans(&[entry], &[MilpAlgorithm::Reach], |_| {}).unwrap();
    let f = rows[0].refine.as_ref().expect("the first plan moves, so it is refined");
    assert_eq!(f.status, "refined", "{f:?}");
    assert!(f.solves >= 1 && f.time > 0.0, "{f:?}");
    assert!(f.margin_after > f.margin_before + 0.05, "{f:?}");
    let table = first_plan_table(&rows);
    assert!(table.contains("refined") && table.contains("1 refinements"), "{table}");
    // The plan's computed collision probability is reported beside its union bound.
    let r = &rows[0];
    assert!(r.predicted_risk > 0.0 && r.predicted_risk < r.union_bound, "{} vs {}", r.predicted_risk, r.union_bound);
    assert!(table.contains("P computed"), "{table}");
}
