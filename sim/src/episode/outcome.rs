//! What an episode gives: how it ended, its contacts, times, drift and clearance, the
//! per-step trace and the log of every planning call.

use bliss_planner::serde_float;
use bliss_planner::{plan_risk, predicted_risk, Plan, PlanReport, SolveStats, Vec2, World};
use serde::{Deserialize, Serialize};

use crate::episode::refinement::RefineLog;
use crate::plants::{Collision, PhysicsStats};

/// How an episode ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "end", rename_all = "kebab-case")]
pub enum EpisodeEnd {
    /// The estimate reached the goal set and the plan is done.
    Reached,
    /// Stopped at a collision (with `stop_on_collision`).
    Collided,
    /// A planning call returned no plan.
    PlannerFailed { status: String },
    /// The verifier rejected a plan; it was not executed.
    PlanRejected { violations: Vec<String> },
    /// Too many planning calls.
    PlanLimit,
    /// The physics went unstable (NaN, explosion, sinking): the episode is void.
    Unstable { message: String },
    /// The planner or the plant failed.
    Error { message: String },
    /// Stopped by an interrupt (SIGINT, SIGTERM) before it ended; a batch does not record
    /// it, and `--resume` runs it again.
    Interrupted,
}

/// One sample of the trace (after each step).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TracePoint {
    /// Episode time, s.
    #[serde(with = "serde_float")]
    pub time: f64,
    pub truth: Vec2,
    pub estimate: Vec2,
    /// Planner's σ at this point, m.
    #[serde(with = "serde_float")]
    pub sigma: f64,
    pub scan: bool,
}

/// Everything measured in one episode. Serialised losslessly (NaN and ∞ included), so a
/// results file reads back bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    pub seed: u64,
    pub end: EpisodeEnd,
    /// Reached the goal with no collision.
    pub success: bool,
    pub collisions: Vec<Collision>,
    /// Execution time: moves × step time + scans × scan time, s.
    #[serde(with = "serde_float")]
    pub execution_time: f64,
    /// Total planning wall time (including verification), s.
    #[serde(with = "serde_float")]
    pub compute_time: f64,
    pub moves: usize,
    pub scans: usize,
    pub plans: usize,
    /// Recovery moves made because no plan met Δc from the belief.
    pub recoveries: usize,
    /// Largest ‖truth − estimate‖ seen, m.
    #[serde(with = "serde_float")]
    pub max_drift: f64,
    /// ‖truth − goal‖ at the end, m.
    #[serde(with = "serde_float")]
    pub final_goal_error: f64,
    /// Smallest verifier margin over the executed plans, m.
    #[serde(with = "serde_float")]
    pub min_plan_margin: f64,
    /// Smallest true distance between the robot's body and an obstacle over the executed
    /// moves, m (∞ without obstacles).
    #[serde(with = "serde_float")]
    pub min_clearance: f64,
    /// Largest distance between the estimate and the planned path over the executed
    /// moves (the tracking controller's cross-track error), m: 0 for the point mass; NaN
    /// in records older than it.
    #[serde(with = "serde_float", default = "not_recorded")]
    pub max_tracking_error: f64,
    /// The risk the episode's budget was charged, in the world's measure. Under `episode`
    /// semantics with the `probability` measure it is `predicted_risk` (each executed
    /// plan's first interval, charged as it starts). Otherwise it is the union bound: the
    /// sum over the executed planned steps of their risk under their plan's model
    /// (`bliss_planner::plan_risk`). Recovery moves are not charged. Under `episode`
    /// semantics with carried budgets it is at most Δc; under per-step semantics each
    /// step is held to Δc on its own. Records written before the risk search charged
    /// δ × obstacles per step (scans included); NaN in records older than that.
    #[serde(with = "serde_float", default = "not_recorded")]
    pub risk_spent: f64,
    /// The episode's collision probability under the planner's model, computed rather
    /// than bounded (`bliss_planner::predicted_risk`): every plan is carried out up to its
    /// first scan, one scan interval with its own error draw, so this is
    /// 1 − Π (1 − P(the plan's first interval)) over the executed plans (recovery moves
    /// are not charged). NaN in records older than it.
    #[serde(with = "serde_float", default = "not_recorded")]
    pub predicted_risk: f64,
    /// Σ P(the plan's first interval) over the executed plans: the sum of the hazards of
    /// the intervals the episode ran. Its mean over episodes that stop at their first
    /// collision is their collision rate under the planner's model, exactly (each
    /// interval's P is conditional on the history before it, so the count of collisions
    /// minus this sum is a martingale); `predicted_risk` is within P² of it. NaN in records
    /// older than it.
    #[serde(with = "serde_float", default = "not_recorded")]
    pub predicted_hazard: f64,
    /// Per scan, the error it corrected: estimate − truth just before the scan, in the
    /// frame of the path (empty in records older than it).
    #[serde(default)]
    pub scan_corrections: Vec<ScanCorrection>,
    /// The episode's random inputs: its seed and, per source, the standard normals drawn
    /// (the first few by value, the rest summed) and their sum of squares; enough for an
    /// importance weight (`crate::plants::noise`). Plants that list their draws only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<crate::plants::noise::NoiseRecord>,
    /// Physics speed (full-body plant only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<PhysicsStats>,
    /// One entry per planning call.
    pub plan_log: Vec<PlanLogEntry>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<TracePoint>,
    /// Every plan sent to the plant, in order (with `record_trace`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sent_plans: Vec<Plan>,
    /// The body's footprint every [`OUTLINE_INTERVAL`] s and at the end (with
    /// `record_trace`, for plants with a body).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outlines: Vec<BodyOutline>,
}

/// The error a scan corrected: the estimate minus the truth just before the scan, along
/// the planned path's direction there (the last Move's; the plant's estimated heading, or
/// the direction to the goal, before the first Move) and across it (+ left).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScanCorrection {
    /// Episode time at the start of the scan, s.
    #[serde(with = "serde_float")]
    pub time: f64,
    /// Along the path, m (+: the estimate is ahead of the truth, the odometry over-read).
    #[serde(with = "serde_float")]
    pub along: f64,
    /// Across the path, m (+: the estimate is left of the truth).
    #[serde(with = "serde_float")]
    pub cross: f64,
}

impl ScanCorrection {
    /// The correction `plant`'s next scan makes, at episode time `time`, in the frame of
    /// `direction` (unit; see the type's doc for the fallbacks).
    pub fn before_scan(plant: &dyn crate::plants::Plant, time: f64, direction: Option<Vec2>, world: &World) -> Self {
        let direction = direction
            .or_else(|| plant.heading().map(|h| Vec2::new(h.cos(), h.sin())))
            .unwrap_or_else(|| {
                let d = world.goal - plant.estimate();
                if d.norm() > 1e-9 {
                    d * (1.0 / d.norm())
                } else {
                    Vec2::new(1.0, 0.0)
                }
            });
        let e = plant.estimate() - plant.truth();
        ScanCorrection {
            time,
            along: e.dot(direction),
            cross: direction.x * e.y - direction.y * e.x,
        }
    }
}

/// Episode time between two recorded body outlines, s.
pub const OUTLINE_INTERVAL: f64 = 20.0;

/// The robot's true footprint at one instant: one convex polygon per link (top view).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyOutline {
    /// Episode time, s.
    #[serde(with = "serde_float")]
    pub time: f64,
    pub links: Vec<Vec<Vec2>>,
}

fn not_recorded() -> f64 {
    f64::NAN
}

impl RunOutcome {
    /// Sets every wall-clock measurement to 0 (planning time, per-call solve time, physics
    /// wall time): what is left depends only on the inputs and the seed.
    pub fn strip_timing(&mut self) {
        self.compute_time = 0.0;
        for p in &mut self.plan_log {
            p.stats.wall_time = 0.0;
        }
        if let Some(p) = &mut self.physics {
            p.wall_time = 0.0;
        }
    }
}

/// What one planning call returned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanLogEntry {
    pub status: String,
    pub stats: SolveStats,
    /// Objective of the returned plan (NaN without one), s.
    #[serde(with = "serde_float")]
    pub objective: f64,
    pub moves: usize,
    pub scans: usize,
    /// The plan's collision risk under the planner's model (`plan_risk`; NaN without a
    /// plan or in records older than it).
    #[serde(with = "serde_float", default = "not_recorded")]
    pub risk: f64,
    /// The plan's collision probability under the planner's model, computed
    /// (`predicted_risk`; NaN without a plan or in records older than it). `risk` is the
    /// union bound on it.
    #[serde(with = "serde_float", default = "not_recorded")]
    pub predicted_risk: f64,
    /// Planner calls of the risk search behind this plan (1: no search).
    #[serde(default = "one")]
    pub search_calls: usize,
    /// The plan was planned with every (step, obstacle) pair at this multiple of the uniform
    /// split's δ (1: the uniform split).
    #[serde(with = "serde_float", default = "one_f64")]
    pub risk_scale: f64,
    /// What the refinement did to the plan (None: not refined). The entry's moves, scans,
    /// objective and risk are those of the plan sent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine: Option<RefineLog>,
}

fn one() -> usize {
    1
}

fn one_f64() -> f64 {
    1.0
}

impl PlanLogEntry {
    /// The entry of one planning call's report in `world`, after `calls` calls of the risk
    /// search that chose `scale`.
    pub(crate) fn of(report: &PlanReport, world: &World, calls: usize, scale: f64) -> Self {
        Self {
            status: report.status.label().to_string(),
            stats: report.stats,
            objective: report.plan.as_ref().map_or(f64::NAN, |p| p.objective),
            moves: report.plan.as_ref().map_or(0, |p| p.moves()),
            scans: report.plan.as_ref().map_or(0, |p| p.scans()),
            risk: report.plan.as_ref().map_or(f64::NAN, |p| plan_risk(world, p).total),
            predicted_risk: report.plan.as_ref().map_or(f64::NAN, |p| predicted_risk(world, p).total),
            search_calls: calls,
            risk_scale: scale,
            refine: None,
        }
    }
}
