//! # bliss-sim
//!
//! Plants that execute BLISS-TAMP plans (the point-mass plant of the paper; the full-body
//! rapier3d snake), the closed-loop episode, Monte Carlo batches and their reports.
//! Units SI, frame Z-up (x east, y north).

pub mod batch;
pub mod bench;
pub mod calibrate;
pub mod convergence;
pub mod drift_sources;
pub mod episode;
pub mod full_body;
pub mod physics_bench;
pub mod plan_cache;
pub mod plant;
pub mod plots;
pub mod point_mass;
pub mod recording;
pub mod refinement;
pub mod report;
pub mod results;
pub mod robot;
pub mod shard;
pub mod stats;
pub mod summary;
pub mod sweep;
pub mod tune;

pub use batch::{run_batch, run_episodes, run_seed, Cell};
pub use episode::{run_episode, run_episode_until, EpisodeEnd, EpisodeSettings, RiskBudget, RunOutcome};
pub use full_body::FullBodyPlant;
pub use plant::{Collision, MoveResult, PhysicsStats, Plant, PlantError, ScanResult};
pub use point_mass::{PointMassError, PointMassParams, PointMassPlant};
pub use refinement::{RefineLog, RefineMode};
pub use summary::{MeanSd, Summary};
