//! The refinement stage between planner and plant: every plan is refined on Clarabel
//! (`bliss_planner::refine_plan`) to the plant's turning radius and heading before it is
//! sent, and what the refinement did goes into the plan log.

use bliss_planner::{refine_plan, serde_float, Plan, RefineSettings, RefineStatus, World};
use serde::{Deserialize, Serialize};

use crate::plants::Plant;

/// Whether plans are refined before they are sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum RefineMode {
    /// On for plants with a body that limits its turning (the full body), off for the
    /// point mass (the paper's plans as they are).
    #[default]
    Auto,
    /// Always: to the plant's turning radius, or only for clearance and exact speed when
    /// it has none and `--turning-radius` is not given.
    On,
    /// Never: the planner's plans are sent as they are.
    Off,
}

/// What the refinement did to one plan (an entry of the plan log).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefineLog {
    pub status: RefineStatus,
    /// Turning radius the plan was refined to, m (None: no turning limit).
    pub turning_radius: Option<f64>,
    /// Smallest chance-constraint margin nᵢ·p − bᵢ − κσ of the planner's plan, m.
    #[serde(with = "serde_float")]
    pub margin_before: f64,
    /// The same of the plan sent, m (the first Move's includes the fixed start).
    #[serde(with = "serde_float")]
    pub margin_after: f64,
    /// The smallest margin over the Moves' ends (the points the refinement moves), m;
    /// NaN when the plan was not refined.
    #[serde(with = "serde_float")]
    pub slack: f64,
    /// Moves added to round corners the turning limit forbids.
    pub added_moves: usize,
    /// SOCP solves.
    pub solves: usize,
    /// Why the planner's plan was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

/// The refinement settings for `plant` under `mode` (None: plans are not refined), with
/// `turning_radius` (m) instead of the plant's when given.
pub fn settings_for(
    mode: RefineMode,
    turning_radius: Option<f64>,
    max_added_moves: usize,
    plant: &dyn Plant,
) -> Option<RefineSettings> {
    let radius = turning_radius.or_else(|| plant.turning_radius());
    let on = match mode {
        RefineMode::Off => false,
        RefineMode::On => true,
        RefineMode::Auto => plant.turning_radius().is_some(),
    };
    on.then_some(RefineSettings {
        turning_radius: radius,
        max_added_moves,
    })
}

/// Refines `plan` (made at safety factor `kappa`) for `plant` in `world`: the plan to send
/// and the log entry.
pub fn refine_for(
    world: &World,
    plan: &Plan,
    kappa: f64,
    plant: &dyn Plant,
    settings: &RefineSettings,
) -> (Plan, RefineLog) {
    let r = refine_plan(world, plan, kappa, plant.heading(), settings);
    let log = RefineLog {
        status: r.status,
        turning_radius: settings.turning_radius,
        margin_before: r.margin_before,
        margin_after: r.margin_after,
        slack: r.slack,
        added_moves: r.added_moves,
        solves: r.solves,
        detail: r.detail,
    };
    (r.plan, log)
}
