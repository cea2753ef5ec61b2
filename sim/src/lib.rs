//! # bliss-sim
//!
//! Everything after the planner: a plan goes to a plant, the episode loop closes it, the
//! experiments run many episodes, and the reports summarise them. Units SI, frame Z-up
//! (x east, y north).
//!
//! - [`worlds`]: the shipped worlds, built in; [`robot`]: the robot description (URDF
//!   model and parameter file, the default built in), loaded and checked.
//! - [`plants`]: what executes a plan: the [`Plant`] trait, the paper's point mass
//!   ([`plants::point_mass`]) and the articulated snake in rapier3d ([`plants::full_body`]).
//! - [`episode`]: one closed-loop episode (plan, refine, verify, execute, scan, re-plan),
//!   its outcome ([`RunOutcome`]) and its MCAP recording.
//! - [`experiments`]: batches of episodes (Monte Carlo, sharded), Δc sweeps and tuning,
//!   drift calibration, physics convergence and the benchmarks.
//! - [`report`]: statistics over a batch (Wilson intervals, Table II columns), tables, CSV,
//!   JSON and plots.

pub mod episode;
pub mod experiments;
pub mod plants;
pub mod report;
pub mod robot;
pub mod worlds;

pub use episode::refinement::{RefineLog, RefineMode};
pub use episode::{run_episode, run_episode_until, EpisodeEnd, EpisodeSettings, RiskBudget, RunOutcome};
pub use experiments::batch::{run_batch, run_episodes, run_seed, Cell};
pub use plants::full_body::FullBodyPlant;
pub use plants::point_mass::{PointMassError, PointMassParams, PointMassPlant};
pub use plants::{Collision, MoveResult, PhysicsStats, Plant, PlantError, ScanResult};
pub use report::summary::{MeanSd, Summary};
