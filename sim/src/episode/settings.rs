//! What an episode may do: its limits, the risk budget's rule and the refinement's
//! settings, with their defaults.

use bliss_planner::{RefineSettings, RiskSearch};
use serde::{Deserialize, Serialize};

use crate::episode::refinement::RefineMode;

/// Episode limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeSettings {
    /// Planning calls before the episode is abandoned. Default 20.
    pub max_plans: usize,
    /// End the episode at the first collision. Default true.
    pub stop_on_collision: bool,
    /// Keep the per-step trace in the outcome. Default false.
    pub record_trace: bool,
    /// Recovery moves allowed per episode when no plan meets Δc. Default 5.
    pub max_recoveries: usize,
    /// A robot–obstacle distance at or below this is a collision, for every plant, m.
    /// Default 0: touching or penetrating (a near miss is not a collision; it shows in
    /// `min_clearance`).
    #[serde(default)]
    pub collision_distance: f64,
    /// Under `episode` risk semantics, what each re-plan may spend. Default `carried`.
    #[serde(default)]
    pub risk_budget: RiskBudget,
    /// Under `episode` semantics, the calls of the risk search after the uniform one
    /// (`bliss_planner::RiskSearch`): each plan spends its Δc where its steps are tight
    /// instead of splitting it evenly. 0: the uniform split only. Default 4.
    #[serde(default = "default_risk_search_steps")]
    pub risk_search_steps: usize,
    /// Refine every plan before it is sent (`bliss_planner::refine_plan`: exact speed,
    /// the plant's turning radius, the most clearance). Default auto: on for the full body,
    /// off for the point mass.
    #[serde(default)]
    pub refine: RefineMode,
    /// The refinement's turning radius, m, instead of the plant's. Default None.
    #[serde(default)]
    pub turning_radius: Option<f64>,
    /// Moves the refinement may add to a plan to round a corner. Default 4.
    #[serde(default = "default_max_added_moves")]
    pub max_added_moves: usize,
}

fn default_max_added_moves() -> usize {
    RefineSettings::default().max_added_moves
}

fn default_risk_search_steps() -> usize {
    RiskSearch::default().steps
}

/// How the risk tolerance Δc is shared between the plans of one episode under `episode`
/// semantics (per-step semantics bound each step on its own and are not affected).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum RiskBudget {
    /// Each plan gets what the executed steps of the earlier plans left (Δc − spent) as
    /// the bound on its own total risk, so the union bound over every executed planned
    /// step and obstacle, and with it the episode's collision probability under the
    /// planner's model, stays ≤ Δc. A step spends its risk under its plan's model
    /// (`bliss_planner::plan_risk`: Φ(−κ*) per obstacle; a scan none). Recovery
    /// moves (made when no plan meets the budget, counted in `recoveries`) are outside
    /// the chance constraints and not charged: an episode with one is not covered.
    #[default]
    Carried,
    /// Every plan gets the whole Δc over its own horizon (the paper's receding horizon):
    /// the executed steps of all plans together can carry more than Δc.
    PerPlan,
}

/// A carried budget with less than this share of Δc left is spent. The call is still
/// made (with this share), because a robot already in the goal set needs no risk for the
/// empty plan; any other plan ends the episode as `PlannerFailed` with status
/// [`BUDGET_SPENT`], so the executed steps never spend more than Δc.
pub const MIN_BUDGET_SHARE: f64 = 1e-6;

/// The status of an episode whose carried risk budget ran out before the goal.
pub const BUDGET_SPENT: &str = "risk-budget-spent";

impl Default for EpisodeSettings {
    fn default() -> Self {
        Self {
            max_plans: 20,
            stop_on_collision: true,
            record_trace: false,
            max_recoveries: 5,
            collision_distance: 0.0,
            risk_budget: RiskBudget::Carried,
            risk_search_steps: default_risk_search_steps(),
            refine: RefineMode::Auto,
            turning_radius: None,
            max_added_moves: default_max_added_moves(),
        }
    }
}
