//! Plans and planning outcomes: what every planner returns.

use serde::{Deserialize, Serialize};

use crate::config::PlannerConfig;
use crate::geometry::Vec2;

/// The planner's belief about the robot: Gaussian position with mean `position` and
/// σ = `UncertaintyModel::sigma(time_since_scan)` per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Belief {
    /// Estimated position (the mean), m.
    pub position: Vec2,
    /// Seconds of blind motion since the last scan.
    pub time_since_scan: f64,
}

impl Belief {
    /// Just scanned at `position`.
    pub fn scanned_at(position: Vec2) -> Self {
        Self {
            position,
            time_since_scan: 0.0,
        }
    }
}

/// One step of a plan. A Move lasts `step_time`, a Scan `scan_time`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Step {
    /// Drive blind to waypoint `to` (estimated frame); `sigma` is the predicted σ there.
    Move { to: Vec2, sigma: f64 },
    /// Stop, raise the head and scan: re-localise, σ back to `sigma_scan`.
    Scan,
}

/// A plan from a belief to the goal set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub start: Belief,
    pub steps: Vec<Step>,
    /// Horizon N the plan was made with (the risk allocation depends on it).
    pub horizon: usize,
    /// The planner's objective value, s.
    pub objective: f64,
}

impl Plan {
    /// The plan of `steps` from `start` with horizon `horizon`, its objective the execution
    /// time under `cfg` (what a heuristic or hand-built plan claims).
    pub fn timed(start: Belief, steps: Vec<Step>, horizon: usize, cfg: &PlannerConfig) -> Plan {
        let mut plan = Plan {
            start,
            steps,
            horizon,
            objective: 0.0,
        };
        plan.objective = plan.execution_time(cfg);
        plan
    }
    pub fn moves(&self) -> usize {
        self.steps.iter().filter(|s| matches!(s, Step::Move { .. })).count()
    }
    pub fn scans(&self) -> usize {
        self.steps.iter().filter(|s| matches!(s, Step::Scan)).count()
    }
    /// Execution time if carried out as planned, s.
    pub fn execution_time(&self, cfg: &PlannerConfig) -> f64 {
        self.moves() as f64 * cfg.step_time + self.scans() as f64 * cfg.scan_time
    }
    /// Mean position after each step (index 0 = start).
    pub fn waypoints(&self) -> Vec<Vec2> {
        let mut p = self.start.position;
        std::iter::once(p)
            .chain(self.steps.iter().map(|s| {
                if let Step::Move { to, .. } = s {
                    p = *to;
                }
                p
            }))
            .collect()
    }
}

/// How a planning call ended. Only the first four carry a plan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "kebab-case")]
pub enum PlanStatus {
    /// Proven optimal.
    Optimal,
    /// Stopped at the configured relative MIP gap.
    WithinGap { gap: f64 },
    /// The deterministic work limit (branch-and-bound nodes) was reached; the best plan
    /// found so far, with its proven relative gap. Machine-independent.
    NodeLimit { gap: f64 },
    /// The wall-clock safety net fired; the best plan found so far, with its gap. This
    /// outcome can depend on the machine.
    TimeLimit { gap: f64 },
    /// A plan that meets every constraint, from a planner that makes no optimality claim.
    Feasible,
    /// Proven infeasible: no plan meets the risk bound within the horizon.
    Infeasible,
    /// Stopped without any plan (time limit before the first incumbent, or a solver failure).
    NoSolution,
    /// No plan met Δc from this belief; the plan is the single recovery move that gains
    /// the most chance margin (`recovery::recovery_plan`), after which the episode
    /// re-plans. It does not meet the chance constraints and is not verified.
    Recovery,
}

impl PlanStatus {
    pub fn has_plan(&self) -> bool {
        matches!(
            self,
            PlanStatus::Optimal
                | PlanStatus::WithinGap { .. }
                | PlanStatus::NodeLimit { .. }
                | PlanStatus::TimeLimit { .. }
                | PlanStatus::Feasible
        )
    }
    pub fn label(&self) -> &'static str {
        match self {
            PlanStatus::Optimal => "optimal",
            PlanStatus::WithinGap { .. } => "within-gap",
            PlanStatus::NodeLimit { .. } => "node-limit",
            PlanStatus::TimeLimit { .. } => "time-limit",
            PlanStatus::Feasible => "feasible",
            PlanStatus::Infeasible => "infeasible",
            PlanStatus::NoSolution => "no-solution",
            PlanStatus::Recovery => "recovery",
        }
    }
}

/// Size and cost of one planning call.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SolveStats {
    /// Wall time of the call, s.
    #[serde(with = "crate::serde_float")]
    pub wall_time: f64,
    pub horizon: usize,
    pub binaries: usize,
    pub continuous: usize,
    pub rows: usize,
    /// Final relative MIP gap (0 when proven optimal; NaN when not applicable).
    #[serde(with = "crate::serde_float")]
    pub gap: f64,
    /// Search work: branch-and-bound nodes over all MILP solves (MILP), simulations
    /// (POMDP); 0 otherwise.
    #[serde(default)]
    pub iterations: usize,
    /// Convex pieces the reachable-set search made (MILP planner, `reach`); 0 otherwise.
    #[serde(default)]
    pub pieces: usize,
}

/// What a planner returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanReport {
    pub status: PlanStatus,
    pub plan: Option<Plan>,
    pub stats: SolveStats,
}
