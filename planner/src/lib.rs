//! # bliss-planner
//!
//! World model, uncertainty model and long-range planners for BLISS-TAMP (Blind-motion
//! with Intermittently Scheduled Scans): the chance-constrained MILP of the paper (with
//! the corrections listed in docs/paper-errata.md), the two-stage baseline, and an independent plan
//! verifier. No physics here: plants live in `bliss-sim`.
//!
//! Units and frames: SI throughout (metres, seconds); the ground plane is x east, y north,
//! z up.

pub mod config;
pub mod error;
pub mod error_shape;
#[cfg(test)]
mod fixtures;
pub mod generator;
pub mod geometry;
pub mod grid_path;
pub mod heightfield;
pub mod heuristic;
pub mod milp;
pub mod path_frame;
pub mod plan;
pub mod plan_risk;
pub mod predicted_risk;
pub mod planner;
pub mod pomdp;
pub mod recovery;
pub mod refine;
pub mod risk;
pub mod risk_search;
pub mod serde_float;
pub mod terrain;
pub mod two_stage;
pub mod verify;
pub mod warm_start;
pub mod world;

pub use config::{GroundRates, MilpAlgorithm, PlannerConfig, PomdpSettings, RiskMeasure, RiskSemantics, SolverSettings, UncertaintyModel};
pub use path_frame::{PathFrameModel, Sym2};
pub use error::{ConfigError, PlannerError, WorldError, WorldErrorKind};
pub use geometry::{ConvexPolygon, Vec2};
pub use milp::MilpPlanner;
pub use plan::{Belief, Plan, PlanReport, PlanStatus, SolveStats, Step};
pub use plan_risk::{plan_risk, PlanRisk};
pub use predicted_risk::{predicted_risk, PredictedRisk};
pub use planner::{planning_horizon, Planner};
pub use pomdp::PomdpPlanner;
pub use refine::{refine_plan, RefineSettings, RefineStatus, Refinement};
pub use risk_search::{RiskSearch, SearchedPlan};
pub use two_stage::TwoStagePlanner;
pub use verify::{verify_plan, Verification, Violation};
pub use world::{Bounds, Obstacle, World, WorldSpec};
