//! The plan's computed collision probability predicts what episodes do: on the point mass
//! with the planner's own error model, the collision rate over many episodes matches the
//! mean of their predicted hazards, and held to the probability the episode rate stays
//! within Δc while the union bound's plans spend a fraction of it.

mod common;

use bliss_planner::{MilpPlanner, RiskMeasure, World};
use bliss_sim::{run_batch, EpisodeSettings, Plant, PointMassError, PointMassParams, PointMassPlant, RunOutcome};

/// `runs` point-mass episodes (planner's error model) on `world`, held to `measure` at Δc.
fn episodes(world: &str, risk: f64, measure: RiskMeasure, runs: usize) -> Vec<RunOutcome> {
    episodes_in(World::load(common::world_path(world)).unwrap(), risk, measure, runs)
}

fn episodes_in(w: World, risk: f64, measure: RiskMeasure, runs: usize) -> Vec<RunOutcome> {
    let mut cfg = w.planner.clone();
    cfg.risk = risk;
    cfg.risk_semantics = bliss_planner::RiskSemantics::Episode;
    cfg.risk_measure = measure;
    let w = w.with_planner(cfg).unwrap();
    let make = || -> Box<dyn Plant> {
        Box::new(PointMassPlant::new(PointMassParams {
            error: PointMassError::Planner,
            ..Default::default()
        }))
    };
    run_batch(&w, &MilpPlanner, &make, runs, 3, &EpisodeSettings::default(), None)
}

/// (collided, mean predicted hazard) over the runs.
fn observed_and_predicted(runs: &[RunOutcome]) -> (usize, f64) {
    let collided = runs.iter().filter(|r| !r.collisions.is_empty()).count();
    let predicted = runs.iter().map(|r| r.predicted_hazard).sum::<f64>() / runs.len() as f64;
    (collided, predicted)
}

/// On the gap world at Δc 0.1 the probability-held plans thread the gap blind at a
/// predicted rate near 0.1; 800 episodes collide within 3.5 binomial sd of it (a hazard
/// summed wrong, an interval charged twice or a model the point mass does not follow would
/// leave it), and the episodes differ (not one outcome copied).
#[test]
fn the_observed_collision_rate_matches_the_predicted_one() {
    let runs = episodes("gap", 0.1, RiskMeasure::Probability, 800);
    assert_rate_is_predicted(&runs, "gap, Δc 0.1");
    let distinct: std::collections::BTreeSet<u64> = runs.iter().map(|r| (r.final_goal_error * 1e9) as u64).collect();
    assert!(distinct.len() > 600, "only {} distinct outcomes", distinct.len());
}

/// Held to the union bound, the same world's episodes predict (and show) a rate far below
/// Δc; held to the probability, they spend most of it and are faster.
#[test]
fn the_probability_measure_spends_what_the_union_bound_leaves() {
    let by_bound = episodes("gap", 0.1, RiskMeasure::UnionBound, 60);
    let by_probability = episodes("gap", 0.1, RiskMeasure::Probability, 60);
    let et = |runs: &[RunOutcome]| runs.iter().map(|r| r.execution_time).sum::<f64>() / runs.len() as f64;
    let ((_, pb), (_, pp)) = (observed_and_predicted(&by_bound), observed_and_predicted(&by_probability));
    eprintln!("union bound: predicted {pb:.4}, ET {:.1} s; probability: predicted {pp:.4}, ET {:.1} s", et(&by_bound), et(&by_probability));
    assert!(pp > 3.0 * pb, "probability {pp} vs union bound {pb}");
    assert!(et(&by_probability) < et(&by_bound), "{} vs {}", et(&by_probability), et(&by_bound));
}

/// With a direction-aware table (σ across the path half of σ along it at first, growing
/// faster later, as the snake's), the point mass with the planner's errors follows the
/// table's M, and its episodes on the gap world at Δc 0.1 collide within 3.5 binomial sd
/// of the predicted rate (a probability that used the isotropic σ, or a point mass that
/// grew M another way, would leave it); the table changes the plans' predicted rate
/// against the isotropic one.
#[test]
fn the_direction_aware_prediction_matches_the_point_mass_that_follows_it() {
    let w = World::load(common::world_path("gap")).unwrap();
    let (s0, rate) = (w.planner.uncertainty.sigma_scan, w.planner.uncertainty.sigma_rate);
    let times: Vec<f64> = (0..=20).map(|k| 2.0 * k as f64).collect();
    let table = bliss_planner::PathFrameModel {
        along: times.iter().map(|t| s0 + rate * t).collect(),
        cross: times.iter().map(|t| s0 + 0.8 * rate * t * (0.8 + t / 200.0)).collect(),
        times,
        reference_rate: rate,
    };
    let mut shaped = w.planner.clone();
    shaped.path_frame = Some(table);
    let runs = episodes_in(w.with_planner(shaped).unwrap(), 0.1, RiskMeasure::Probability, 800);
    assert_rate_is_predicted(&runs, "gap, Δc 0.1, by direction");
}

/// With a start-up jump (σ_start, as at low gravity) the plans keep their distance from the
/// scan on, and the point mass that makes the jump along the first Move after each scan
/// collides on the gap world at Δc 0.1 within 3.5 binomial sd of the predicted rate (a
/// prediction or a point mass without the jump would leave it).
#[test]
fn a_start_up_jump_is_predicted_for_the_point_mass_that_makes_it() {
    let w = World::load(common::world_path("gap")).unwrap();
    let mut jumpy = w.planner.clone();
    jumpy.uncertainty.sigma_start = 0.04;
    let runs = episodes_in(w.with_planner(jumpy).unwrap(), 0.1, RiskMeasure::Probability, 800);
    assert_rate_is_predicted(&runs, "gap, Δc 0.1, σ_start 0.04");
}

/// The episodes' collision count is within 3.5 binomial sd of their mean predicted hazard,
/// which is between 0.03 and Δc 0.1.
fn assert_rate_is_predicted(runs: &[RunOutcome], label: &str) {
    let (collided, predicted) = observed_and_predicted(runs);
    let n = runs.len() as f64;
    let sd = (predicted * (1.0 - predicted) / n).sqrt();
    let observed = collided as f64 / n;
    eprintln!("{label}: {collided} of {n} collided ({observed:.4}), predicted {predicted:.4} (sd {sd:.4})");
    assert!(predicted > 0.03 && predicted <= 0.1 + 1e-9, "predicted {predicted}");
    assert!((observed - predicted).abs() <= 3.5 * sd, "observed {observed} vs predicted {predicted} ± {sd}");
}
