//! Statistics over a batch: the paper's Table II columns (SR, ET, CT) and more.

use bliss_planner::{PlannerConfig, RefineStatus, RiskSemantics};
use serde::{Deserialize, Serialize};

use crate::episode::{EpisodeEnd, RunOutcome};
use crate::report::stats::{nan_as_null, Proportion};

/// Mean and sample standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSd {
    #[serde(deserialize_with = "nan_as_null")]
    pub mean: f64,
    #[serde(deserialize_with = "nan_as_null")]
    pub sd: f64,
    pub n: usize,
}

impl MeanSd {
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().collect();
        let n = v.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                sd: f64::NAN,
                n,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self { mean, sd, n }
    }
}

impl Default for MeanSd {
    /// No values.
    fn default() -> Self {
        Self::of([])
    }
}

impl std::fmt::Display for MeanSd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.n == 0 {
            write!(f, "-")
        } else {
            let p = f.precision().unwrap_or(2);
            write!(f, "{:.p$} ± {:.p$}", self.mean, self.sd)
        }
    }
}

fn nan() -> f64 {
    f64::NAN
}

fn no_trials() -> Proportion {
    Proportion::new(0, 0, 0.95)
}

/// Of the runs that ended reached, how many truly ended within `tolerance` (m) of the goal.
fn truly_in_goal(runs: &[RunOutcome], tolerance: f64) -> Proportion {
    let reached: Vec<&RunOutcome> = runs.iter().filter(|r| r.end == EpisodeEnd::Reached).collect();
    let inside = reached.iter().filter(|r| r.final_goal_error <= tolerance).count();
    Proportion::new(inside, reached.len(), 0.95)
}

/// Whether a run says something about collisions: it ran to an end, or collided on the
/// way (the runs the collision rate is over).
fn judged(r: &RunOutcome) -> bool {
    matches!(r.end, EpisodeEnd::Reached | EpisodeEnd::Collided) || !r.collisions.is_empty()
}

/// The planner model's collision rate over the judged runs: the mean of their
/// `predicted_hazard` (NaN when there are none or one was not recorded).
fn predicted_rate(runs: &[RunOutcome]) -> f64 {
    let hazards: Vec<f64> = runs.iter().filter(|r| judged(r)).map(|r| r.predicted_hazard).collect();
    if hazards.is_empty() {
        return f64::NAN;
    }
    hazards.iter().sum::<f64>() / hazards.len() as f64
}

/// One row of the results table: a planner on a world with a plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub world: String,
    pub planner: String,
    pub plant: String,
    /// Δc.
    pub risk: f64,
    /// How Δc was split (`per-step` or `episode`).
    pub risk_semantics: String,
    /// Under `episode` semantics, the measure held to Δc (`probability` or `union-bound`);
    /// empty under per-step semantics and in records older than it.
    #[serde(default)]
    pub risk_measure: String,
    pub runs: usize,
    /// Success rate: reached the goal without collision, %.
    #[serde(deserialize_with = "nan_as_null")]
    pub success_rate: f64,
    /// Runs with at least one collision.
    pub collided_runs: usize,
    /// Collision rate over the runs that ran to an end (reached or collided) or collided
    /// on the way, with its 95 % Wilson interval.
    pub collision_rate: Proportion,
    /// The collision rate the planner's model predicts for the same runs: the mean over
    /// them of each episode's `predicted_hazard` (the sum of its executed intervals'
    /// collision probabilities), as a fraction; NaN without such runs or in records older
    /// than it.
    #[serde(default = "nan", deserialize_with = "nan_as_null")]
    pub predicted_rate: f64,
    /// Of the runs that ended reached (the estimate in the goal set: what the success rate
    /// counts), those whose true final position is within the goal tolerance, with its 95 %
    /// Wilson interval: the truth's verdict on the goal (no trials in records older than
    /// it).
    #[serde(default = "no_trials")]
    pub in_goal: Proportion,
    /// Runs whose planner returned no plan, or whose plan was rejected, or that errored.
    pub failed_runs: usize,
    /// Execution time over successful runs, s.
    pub execution_time: MeanSd,
    /// Planning time per episode over successful runs, s.
    pub compute_time: MeanSd,
    /// Scans per successful run.
    pub scans: MeanSd,
    /// Largest odometry drift per run (all runs), m.
    pub max_drift: MeanSd,
    /// Runs that needed at least one recovery move (no plan met Δc from a belief).
    #[serde(default)]
    pub recovered_runs: usize,
    /// Smallest true robot–obstacle distance per run (all runs that measured one), m.
    #[serde(default)]
    pub min_clearance: MeanSd,
    /// Largest tracking error (estimate to planned path) per run (all runs that measured
    /// one), m.
    #[serde(default)]
    pub tracking_error: MeanSd,
    /// Whether plans were refined before they were sent (`on`: some plan log says so).
    #[serde(default)]
    pub refine: String,
    /// Plans sent as the planner made them because no refinement within the turning limit
    /// was found (over all runs).
    #[serde(default)]
    pub untrackable_plans: usize,
}

impl Summary {
    /// The row's semantics with its measure: `per-step`, `episode` (held to the
    /// probability) or `episode-ub` (held to the union bound).
    pub fn semantics_label(&self) -> String {
        match self.risk_measure.as_str() {
            "union-bound" => format!("{}-ub", self.risk_semantics),
            _ => self.risk_semantics.clone(),
        }
    }

    /// Summarises `runs` of `planner` on `world` with `plant`, planned with `cfg`.
    pub fn new(world: &str, planner: &str, plant: &str, cfg: &PlannerConfig, runs: &[RunOutcome]) -> Self {
        let ok: Vec<&RunOutcome> = runs.iter().filter(|r| r.success).collect();
        let failed = runs
            .iter()
            .filter(|r| !matches!(r.end, EpisodeEnd::Reached | EpisodeEnd::Collided))
            .count();
        let collided = runs.iter().filter(|r| !r.collisions.is_empty()).count();
        let refinements = || runs.iter().flat_map(|r| &r.plan_log).filter_map(|e| e.refine.as_ref());
        let judged = runs.iter().filter(|r| judged(r)).count();
        Self {
            world: world.into(),
            planner: planner.into(),
            plant: plant.into(),
            risk: cfg.risk,
            risk_semantics: cfg.risk_semantics.to_string(),
            risk_measure: match cfg.risk_semantics {
                RiskSemantics::Episode => cfg.risk_measure.to_string(),
                RiskSemantics::PerStep => String::new(),
            },
            runs: runs.len(),
            success_rate: if runs.is_empty() {
                f64::NAN
            } else {
                100.0 * ok.len() as f64 / runs.len() as f64
            },
            collided_runs: collided,
            collision_rate: Proportion::new(collided, judged, 0.95),
            predicted_rate: predicted_rate(runs),
            in_goal: truly_in_goal(runs, cfg.goal_tolerance),
            failed_runs: failed,
            execution_time: MeanSd::of(ok.iter().map(|r| r.execution_time)),
            compute_time: MeanSd::of(ok.iter().map(|r| r.compute_time)),
            scans: MeanSd::of(ok.iter().map(|r| r.scans as f64)),
            max_drift: MeanSd::of(runs.iter().filter(|r| r.max_drift.is_finite()).map(|r| r.max_drift)),
            recovered_runs: runs.iter().filter(|r| r.recoveries > 0).count(),
            min_clearance: MeanSd::of(runs.iter().map(|r| r.min_clearance).filter(|c| c.is_finite())),
            tracking_error: MeanSd::of(runs.iter().map(|r| r.max_tracking_error).filter(|e| e.is_finite())),
            refine: if refinements().next().is_some() { "on" } else { "off" }.into(),
            untrackable_plans: refinements().filter(|r| r.status == RefineStatus::Untrackable).count(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_sd() {
        let m = MeanSd::of([1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m.mean, 2.5);
        assert!((m.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(format!("{:.1}", m), "2.5 ± 1.3");
        assert_eq!(MeanSd::of([]).to_string(), "-");
    }

    /// The truth's verdict on the goal: of the reached runs, those that truly ended within
    /// the tolerance (a reached run 1.5 m off is not; a failed run is not a trial).
    #[test]
    fn in_goal_counts_the_reached_runs_that_truly_ended_there() {
        let run = |end: EpisodeEnd, error: f64| {
            let mut r = crate::experiments::batch::failed_run(1, String::new());
            r.end = end;
            r.final_goal_error = error;
            r
        };
        let runs = [
            run(EpisodeEnd::Reached, 0.1),
            run(EpisodeEnd::Reached, 1.5),
            run(EpisodeEnd::Reached, 0.25),
            run(EpisodeEnd::PlanLimit, 0.0),
        ];
        let s = Summary::new("w", "milp", "full-body", &PlannerConfig::default(), &runs);
        assert_eq!((s.in_goal.events, s.in_goal.trials), (2, 3));
        let none = Summary::new("w", "milp", "full-body", &PlannerConfig::default(), &runs[3..]);
        assert_eq!(none.in_goal.trials, 0);
    }
}
