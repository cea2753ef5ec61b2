//! The importance-sampling estimator against plain Monte Carlo and against the planner
//! model's exact rate, on the point mass with the planner's own errors (where the model's
//! predicted hazard is the true collision rate).

mod common;

use bliss_planner::{MilpPlanner, RiskMeasure, World};
use bliss_sim::experiments::importance::{estimate, ImportanceEstimate, ImportanceSettings, Target};
use bliss_sim::{run_batch, EpisodeSettings, Plant, PointMassError, PointMassParams, PointMassPlant, RunOutcome};
use std::sync::atomic::AtomicBool;

fn world(name: &str, risk: f64) -> World {
    let w = World::load(common::world_path(name)).unwrap();
    let mut cfg = w.planner.clone();
    cfg.risk = risk;
    cfg.risk_semantics = bliss_planner::RiskSemantics::Episode;
    cfg.risk_measure = RiskMeasure::Probability;
    w.with_planner(cfg).unwrap()
}

fn point_mass() -> Box<dyn Plant> {
    Box::new(PointMassPlant::new(PointMassParams {
        error: PointMassError::Planner,
        ..Default::default()
    }))
}

fn plain(w: &World, runs: usize, seed: u64) -> Vec<RunOutcome> {
    run_batch(w, &MilpPlanner, &point_mass, runs, seed, &EpisodeSettings::default(), None)
}

fn importance(w: &World, settings: &ImportanceSettings, seed: u64) -> ImportanceEstimate {
    let target = Target {
        world: w,
        planner: &MilpPlanner,
        make_plant: &point_mass,
    };
    estimate(&target, settings, &EpisodeSettings::default(), seed, &AtomicBool::new(false), None).unwrap()
}

/// At a rate near 0.1, where plain Monte Carlo is affordable, the two agree within their
/// combined standard error (a weight without its μ²/2 term, or one taken against the wrong
/// distribution, moves the estimate by far more).
#[test]
fn importance_sampling_agrees_with_plain_monte_carlo_near_a_tenth() {
    let w = world("gap", 0.1);
    let runs = plain(&w, 600, 11);
    let collided = runs.iter().filter(|r| !r.collisions.is_empty()).count();
    let p_mc = collided as f64 / runs.len() as f64;
    let se_mc = (p_mc * (1.0 - p_mc) / runs.len() as f64).sqrt();
    let est = importance(
        &w,
        &ImportanceSettings {
            stage_runs: 100,
            max_stages: 2,
            final_runs: 400,
            ..Default::default()
        },
        12,
    );
    eprintln!(
        "gap Δc 0.1: plain {collided}/{} = {p_mc:.4} ± {se_mc:.4}; IS {:.4} ± {:.4} ({} hits of {}, ESS {:.0}, {} episodes), IS-weighted prediction {:.4}",
        runs.len(),
        est.probability,
        est.std_error,
        est.hits,
        est.final_episodes,
        est.effective_sample_size,
        est.episodes,
        est.predicted_rate
    );
    let se = (se_mc * se_mc + est.std_error * est.std_error).sqrt();
    assert!((est.probability - p_mc).abs() <= 3.0 * se, "IS {} vs MC {p_mc} (combined SE {se})", est.probability);
    // The tilt made collisions more frequent than nominal: it did something.
    assert!(
        est.hits as f64 / est.final_episodes as f64 > 1.5 * p_mc,
        "{} hits of {}",
        est.hits,
        est.final_episodes
    );
}

/// At Δc 0.01 the estimate's interval holds the planner model's rate (exact for this
/// plant: the mean predicted hazard of plain episodes, which varies little between them)
/// and is within ±50 % of it with fewer episodes than plain Monte Carlo would need (seed
/// 22 with the significance test: 0.522 % ± 20 % against 0.524 %).
#[test]
fn importance_sampling_measures_a_rare_rate_to_half_its_value() {
    let w = world("gap", 0.01);
    let nominal = plain(&w, 100, 21);
    let exact = nominal.iter().map(|r| r.predicted_hazard).sum::<f64>() / nominal.len() as f64;
    // With the significance test, as the full body's runs use it.
    let est = importance(&w, &ImportanceSettings { significance: 3.0, ..Default::default() }, 22);
    eprintln!(
        "gap Δc 0.01: model rate {exact:.5}; IS {:.5} [{:.5}, {:.5}] (±{:.0} %, {} hits of {}, ESS {:.0}, {} episodes; plain MC would need {:.0}); stages {:?}",
        est.probability,
        est.lower,
        est.upper,
        100.0 * est.relative_half_width(),
        est.hits,
        est.final_episodes,
        est.effective_sample_size,
        est.episodes,
        est.plain_equivalent(),
        est.stages
    );
    assert!(exact > 1e-3 && exact <= 0.01 + 1e-9, "model rate {exact}");
    assert!(est.covers(exact), "[{}, {}] misses {exact}", est.lower, est.upper);
    assert!(est.relative_half_width() <= 0.5, "±{}", est.relative_half_width());
    assert!(est.plain_equivalent() > est.episodes as f64, "{} vs {}", est.plain_equivalent(), est.episodes);
}

/// Mirrored, in the corridor (collisions at both walls, from either sign of the drift),
/// the estimate's interval holds the model's rate at Δc 0.01 (seed 32: 0.645 % ± 59 %
/// against 0.641 %, 1,200 episodes), within ±75 %.
#[test]
fn a_mirrored_tilt_measures_a_two_sided_rare_rate() {
    let w = world("corridor", 0.01);
    let nominal = plain(&w, 100, 31);
    let exact = nominal.iter().map(|r| r.predicted_hazard).sum::<f64>() / nominal.len() as f64;
    let est = importance(&w, &ImportanceSettings { mirrored: true, ..Default::default() }, 32);
    eprintln!(
        "corridor Δc 0.01, mirrored: model rate {exact:.5}; IS {:.5} [{:.5}, {:.5}] (±{:.0} %, {} hits of {}, {} episodes); stages {:?}; tilt {:?}",
        est.probability,
        est.lower,
        est.upper,
        100.0 * est.relative_half_width(),
        est.hits,
        est.final_episodes,
        est.episodes,
        est.stages,
        est.tilt
    );
    assert!(exact > 1e-3 && exact <= 0.01 + 1e-9, "model rate {exact}");
    assert!(est.covers(exact), "[{}, {}] misses {exact}", est.lower, est.upper);
    assert!(est.relative_half_width() <= 0.75, "±{}", est.relative_half_width());
}

/// Same seed, same estimate, bit for bit.
#[test]
fn the_estimate_is_deterministic() {
    let w = world("gap", 0.1);
    let s = ImportanceSettings {
        stage_runs: 40,
        max_stages: 1,
        final_runs: 40,
        ..Default::default()
    };
    assert_eq!(importance(&w, &s, 5), importance(&w, &s, 5));
}
