//! Experiments: many episodes and what they measure. Batches (Monte Carlo in parallel,
//! sharded across machines, streamed to results files), Δc sweeps and tuning, the drift
//! calibration and its ablation, physics convergence, and the planning and physics
//! benchmarks.

pub mod batch;
pub mod bench;
pub mod calibrate;
pub mod convergence;
pub mod drift_sources;
pub mod importance;
pub mod physics_bench;
pub mod plan_cache;
pub mod results;
pub mod shard;
pub mod sweep;
pub mod tune;
