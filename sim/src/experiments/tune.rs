//! Δc tuning: the planner Δc with the least execution time among those whose full-body
//! collision rate meets a target with a stated confidence (the one-sided Wilson upper
//! bound of the measured rate is at or below the target). A bisection over a sorted
//! candidate list finds the largest candidate that meets it, assuming the collision rate
//! does not fall as Δc grows; then the candidates below it are evaluated downwards while
//! their mean ET is not significantly above the least seen (two standard errors of the
//! difference), assuming ET does not rise with Δc. The smallest of those is chosen: the
//! same time for less risk. Every evaluated point is reported.

use std::sync::Arc;

use bliss_planner::{MilpPlanner, RiskSemantics, World, WorldError};
use indicatif::ProgressBar;
use serde::Serialize;

use crate::episode::EpisodeSettings;
use crate::experiments::batch::run_batch;
use crate::plants::full_body::FullBodyPlant;
use crate::plants::Plant;
use crate::report::stats::Proportion;
use crate::report::summary::Summary;
use crate::robot::Robot;

/// The default candidates of `sim tune`.
pub const DEFAULT_CANDIDATES: [f64; 8] = [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4];

#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct TuneSpec {
    /// Target collision rate (episodes with any body–obstacle contact), in (0, 1).
    pub target: f64,
    /// Confidence that the true rate is at or below the target, e.g. 0.95.
    pub confidence: f64,
    /// Episodes per evaluated Δc.
    pub runs: usize,
    /// Candidate Δc values (sorted ascending on use).
    pub candidates: Vec<f64>,
    pub semantics: RiskSemantics,
    pub seed: u64,
}

/// One evaluated candidate.
#[derive(Debug, Clone, Serialize)]
pub struct TunePoint {
    pub risk: f64,
    pub summary: Summary,
    /// One-sided upper confidence bound of the collision rate.
    pub upper_bound: f64,
    pub meets_target: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct TuneResult {
    pub world: String,
    pub spec: TuneSpec,
    /// In evaluation order.
    pub points: Vec<TunePoint>,
    /// The largest candidate that meets the target, if any does.
    pub largest_meeting: Option<f64>,
    /// The candidate with the least ET that meets the target: the smallest candidate at or
    /// below `largest_meeting` whose ET is not significantly above the least ET seen.
    pub chosen: Option<f64>,
}

/// Whether the mean ET of `a` is significantly above `b`'s: by more than two standard
/// errors of the difference (a row without successful runs is above every other).
pub fn significantly_slower(a: &Summary, b: &Summary) -> bool {
    let (ea, eb) = (&a.execution_time, &b.execution_time);
    if ea.n == 0 || !ea.mean.is_finite() {
        return true;
    }
    if eb.n == 0 || !eb.mean.is_finite() {
        return false;
    }
    let se2 = |m: &crate::report::summary::MeanSd| if m.sd.is_finite() { m.sd * m.sd / m.n as f64 } else { 0.0 };
    ea.mean - eb.mean > 2.0 * (se2(ea) + se2(eb)).sqrt()
}

/// The candidates in evaluation order's domain: sorted ascending, duplicates dropped.
pub fn sorted_candidates(spec: &TuneSpec) -> Vec<f64> {
    let mut candidates = spec.candidates.clone();
    candidates.sort_by(f64::total_cmp);
    candidates.dedup();
    candidates
}

/// The world a tune evaluates at `risk`: planned with the robot's settings, Δc and the
/// spec's semantics.
pub fn tune_cell(world: &World, robot: &Robot, spec: &TuneSpec, risk: f64) -> Result<World, WorldError> {
    let mut cfg = robot.planner_config_for(world);
    cfg.risk = risk;
    cfg.risk_semantics = spec.semantics;
    world.with_planner(cfg)
}

/// Bisection over the sorted candidates with `evaluate` giving the full-body summary at a
/// Δc (from episodes run now, or looked up in a merged grid: the same episodes give the
/// same result).
pub fn tune_with<E>(
    world_name: &str,
    spec: &TuneSpec,
    mut evaluate: impl FnMut(f64) -> Result<Summary, E>,
) -> Result<TuneResult, E> {
    let candidates = sorted_candidates(spec);
    let mut points: Vec<TunePoint> = Vec::new();
    let mut failure = None;
    let mut point_at = |risk: f64, points: &mut Vec<TunePoint>| -> Option<usize> {
        if let Some(i) = points.iter().position(|p| p.risk == risk) {
            return Some(i);
        }
        let summary = match evaluate(risk) {
            Ok(s) => s,
            Err(e) => {
                failure = Some(e);
                return None;
            }
        };
        let p = &summary.collision_rate;
        let upper_bound = Proportion::upper_bound(p.events, p.trials, spec.confidence);
        let meets_target = p.trials > 0 && upper_bound <= spec.target;
        points.push(TunePoint {
            risk,
            summary,
            upper_bound,
            meets_target,
        });
        Some(points.len() - 1)
    };
    let largest_meeting = bisect_largest(&candidates, |risk| {
        point_at(risk, &mut points).is_some_and(|i| points[i].meets_target)
    });
    let mut chosen = largest_meeting;
    if let Some(largest) = largest_meeting {
        let mut fastest = points.iter().position(|p| p.risk == largest).expect("evaluated");
        for &risk in candidates.iter().rev().filter(|&&r| r < largest) {
            let Some(i) = point_at(risk, &mut points) else {
                break;
            };
            if !points[i].meets_target || significantly_slower(&points[i].summary, &points[fastest].summary) {
                break;
            }
            chosen = Some(risk);
            if points[i].summary.execution_time.mean < points[fastest].summary.execution_time.mean {
                fastest = i;
            }
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    Ok(TuneResult {
        world: world_name.to_string(),
        spec: spec.clone(),
        points,
        largest_meeting,
        chosen,
    })
}

/// Tunes Δc for `world` (planned with the robot's settings) on the full-body plant.
pub fn tune_risk(
    world: &World,
    robot: Arc<Robot>,
    spec: &TuneSpec,
    settings: &EpisodeSettings,
    progress: Option<&ProgressBar>,
) -> Result<TuneResult, WorldError> {
    tune_with(&world.name, spec, |risk| {
        let cell = tune_cell(world, &robot, spec, risk)?;
        let r = robot.clone();
        let make = move || -> Box<dyn Plant> { Box::new(FullBodyPlant::new(r.clone())) };
        let runs = run_batch(&cell, &MilpPlanner, &make, spec.runs, spec.seed, settings, progress);
        Ok(Summary::new(&cell.name, "milp", "full-body", &cell.planner, &runs))
    })
}

/// The largest of the ascending `candidates` for which `meets` holds, assuming it holds
/// for every candidate below one that meets it; evaluates O(log n) candidates.
pub fn bisect_largest(candidates: &[f64], mut meets: impl FnMut(f64) -> bool) -> Option<f64> {
    let (mut lo, mut hi) = (-1i64, candidates.len() as i64);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if meets(candidates[mid as usize]) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo >= 0).then(|| candidates[lo as usize])
}

/// The smallest number of collision-free episodes whose upper bound meets `target`.
pub fn episodes_needed(target: f64, confidence: f64) -> usize {
    (1..100_000)
        .find(|&n| Proportion::upper_bound(0, n, confidence) <= target)
        .unwrap_or(100_000)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_finds_the_largest_candidate_that_meets() {
        let c = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4];
        for threshold in [0.0, 0.01, 0.03, 0.1, 0.25, 1.0] {
            let mut calls = 0;
            let got = bisect_largest(&c, |x| {
                calls += 1;
                x <= threshold
            });
            let want = c.iter().copied().rfind(|&x| x <= threshold);
            assert_eq!(got, want, "threshold {threshold}");
            assert!(calls <= 3, "{calls} evaluations for 7 candidates");
        }
    }

    /// A summary with `collided` of 100 episodes and ET mean ± sd over its 100 runs.
    fn row(collided: usize, et: f64, sd: f64) -> Summary {
        let skeleton = r#"{"world":"w","planner":"milp","plant":"full-body","risk":0.1,"risk_semantics":"episode",
            "runs":100,"success_rate":0,"collided_runs":0,"collision_rate":{"events":0,"trials":0,"rate":null,"confidence":0.95,"lower":0,"upper":1},
            "failed_runs":0,"execution_time":{"mean":0,"sd":0,"n":0},"compute_time":{"mean":0,"sd":0,"n":0},"scans":{"mean":0,"sd":0,"n":0},"max_drift":{"mean":0,"sd":0,"n":0}}"#;
        let mut s: Summary = serde_json::from_str(skeleton).unwrap();
        s.collision_rate = Proportion::new(collided, 100, 0.95);
        s.execution_time = crate::report::summary::MeanSd { mean: et, sd, n: 100 };
        s
    }

    /// Every candidate up to 0.2 meets the target; ET falls to 0.05 and is flat beyond
    /// (within noise), so the least-ET choice is 0.05, not the largest meeting 0.2; with a
    /// step at 0.2 it is 0.2.
    #[test]
    fn tuning_chooses_the_least_time_not_the_largest_risk() {
        let spec = TuneSpec {
            target: 0.1,
            confidence: 0.9,
            runs: 100,
            candidates: vec![0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4],
            semantics: RiskSemantics::Episode,
            seed: 0,
        };
        let flat = |risk: f64| -> Result<Summary, ()> {
            let collided = if risk <= 0.2 { 0 } else { 30 };
            let et = if risk < 0.05 { 300.0 } else { 200.0 + risk };
            Ok(row(collided, et, 20.0))
        };
        let r = tune_with("w", &spec, flat).unwrap();
        assert_eq!(r.largest_meeting, Some(0.2));
        assert_eq!(r.chosen, Some(0.05), "{:?}", r.points.iter().map(|p| (p.risk, p.summary.execution_time.mean)).collect::<Vec<_>>());
        let step = |risk: f64| -> Result<Summary, ()> {
            let collided = if risk <= 0.2 { 0 } else { 30 };
            let et = if risk < 0.2 { 300.0 } else { 200.0 };
            Ok(row(collided, et, 20.0))
        };
        let r = tune_with("w", &spec, step).unwrap();
        assert_eq!(r.chosen, Some(0.2));
        // Nothing meets: nothing chosen.
        let never = |_: f64| -> Result<Summary, ()> { Ok(row(50, 200.0, 1.0)) };
        assert_eq!(tune_with("w", &spec, never).unwrap().chosen, None);
    }

    #[test]
    fn episodes_needed_grows_as_the_target_shrinks() {
        let a = episodes_needed(0.1, 0.95);
        let b = episodes_needed(0.05, 0.95);
        assert!(a < b, "{a} {b}");
        // Wilson with z = 1.645 and 0 events: upper = z²/(n + z²) ≤ t ⇔ n ≥ z²(1 − t)/t.
        let z2 = 1.6448536269514722f64.powi(2);
        assert_eq!(b, (z2 * 0.95 / 0.05).ceil() as usize);
    }
}
