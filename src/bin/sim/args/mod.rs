//! Command-line interface of `sim`.

use std::path::PathBuf;

use bliss_planner::{MilpAlgorithm, RiskMeasure, RiskSemantics};
use bliss_sim::{PointMassError, RefineMode, RiskBudget};
use clap::{Args, Parser, Subcommand, ValueEnum};

mod experiments;
pub use experiments::*;

#[derive(Debug, Parser)]
#[command(
    name = "sim",
    version,
    about = "BLISS-TAMP: plan where to move and when to scan, and run the plan in closed loop",
    long_about = "Runs closed-loop episodes of a BLISS-TAMP planner on a plant.\n\n\
        With one world and --runs 1 it prints the episode's outcome; with several runs or worlds it prints \
        the paper's Table II columns (SR, ET, CT) per world and planner.\n\
        Units are SI (m, s); frames are Z-up (x east, y north).",
    args_conflicts_with_subcommands = true,
    after_long_help = "Exit status: 0 done; 1 an error (bad input, a file that cannot be read or written, an \
        episode that could not run); 2 a usage error (unknown flag, bad value, no world); 3 a check failed \
        (the collision-rate gate of `sim eval --gate` or `sim merge --gate`, `sim stability`); 130 \
        interrupted (Ctrl-C, SIGTERM: what finished is kept).\n\n\
        Output: tables and messages go to standard output, progress bars and warnings to standard error. \
        With --json - or --csv - the results own standard output and the tables go to standard error, \
        so `sim eval W.toml --json - | jq` reads JSON only."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate world files.
    World {
        #[command(subcommand)]
        kind: WorldCommand,
    },
    /// Monte Carlo evaluation: N episodes per world (in parallel, one recorded seed per run),
    /// collision rate with its 95 % Wilson interval, SR, ET, CT, scans, drift, throughput;
    /// with --gate, fail when the collision rate is significantly above the target.
    Eval(EvalArgs),
    /// Sweep Δc × worlds × plants × risk semantics: table, CSV, JSON and plots (SVG, PNG).
    Sweep(SweepArgs),
    /// Fit the planner's σ(t) to the full-body odometry drift (blind legs on open ground);
    /// --write puts it into the robot file.
    Calibrate(CalibrateArgs),
    /// Find the largest Δc whose full-body collision rate meets a target with confidence.
    Tune(TuneArgs),
    /// Combine the results files of a sharded batch (`--shard K/N --stream FILE`) into the
    /// table, CSV and JSON the single run gives; refuses files of different batches.
    Merge(MergeArgs),
    /// Benchmark MILP solve time against the number of obstacles and the horizon.
    Bench(BenchArgs),
    /// Benchmark the full-body physics: simulated seconds per wall second on one core.
    PhysicsBench(PhysicsBenchArgs),
    /// Rerun the same blind legs (and episodes) at several physics time steps and solver
    /// iteration counts: drift model, end-of-leg errors, collision rates per setting.
    PhysicsConvergence(ConvergenceArgs),
    /// Run full-body episodes and check the physics stayed sane (no NaN, explosion or
    /// sinking); prints one line per episode and fails if any went unstable.
    Stability(StabilityArgs),
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub gate: GateArgs,
    #[command(flatten)]
    pub estimator: EstimatorArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Estimator {
    /// Plain Monte Carlo over --runs episodes (Wilson interval).
    Mc,
    /// Importance sampling: cross-entropy stages tilt the episodes' random inputs towards
    /// collisions, then a weighted estimate with its 95 % interval (for rates of 10⁻³–10⁻²).
    Is,
}

#[derive(Debug, Clone, Args)]
pub struct EstimatorArgs {
    /// How the collision probability is estimated.
    #[arg(long, value_enum, default_value_t = Estimator::Mc)]
    pub estimator: Estimator,
    /// With --estimator is: episodes per cross-entropy stage.
    #[arg(long, default_value_t = bliss_sim::experiments::importance::ImportanceSettings::default().stage_runs)]
    pub is_stage_runs: usize,
    /// With --estimator is: most cross-entropy stages.
    #[arg(long, default_value_t = bliss_sim::experiments::importance::ImportanceSettings::default().max_stages)]
    pub is_stages: usize,
    /// With --estimator is: episodes of the estimating stage.
    #[arg(long, default_value_t = bliss_sim::experiments::importance::ImportanceSettings::default().final_runs)]
    pub is_final_runs: usize,
    /// With --estimator is: share of episodes drawn nominal (every weight ≤ 1/share).
    #[arg(long, default_value_t = bliss_sim::experiments::importance::ImportanceSettings::default().defensive)]
    pub is_defensive: f64,
    /// With --estimator is: share of a stage kept as its elite.
    #[arg(long, default_value_t = bliss_sim::experiments::importance::ImportanceSettings::default().elite_fraction)]
    pub is_elite: f64,
    /// With --estimator is: split the tilted episodes between the learnt shift and its
    /// negation, for collisions that come from either sign of an input (both walls of a
    /// passage, reached by a heading error of either sign).
    #[arg(long)]
    pub is_mirrored: bool,
    /// With --estimator is: a draw is shifted only when the elite's mean of it is this many
    /// standard errors from 0, and with --is-mirrored the first update folds by the one draw
    /// whose elite mean square is this many above 1 (0: every draw shifted by the elite's
    /// mean, folded by the closest episode). 3 keeps the tilt to the draws that matter.
    #[arg(long, default_value_t = bliss_sim::experiments::importance::ImportanceSettings::default().significance)]
    pub is_significance: f64,
}

impl EstimatorArgs {
    pub fn settings(&self) -> bliss_sim::experiments::importance::ImportanceSettings {
        bliss_sim::experiments::importance::ImportanceSettings {
            stage_runs: self.is_stage_runs,
            max_stages: self.is_stages,
            final_runs: self.is_final_runs,
            defensive: self.is_defensive,
            elite_fraction: self.is_elite,
            mirrored: self.is_mirrored,
            significance: self.is_significance,
            ..Default::default()
        }
    }
}

#[derive(Debug, Clone, Args)]
pub struct GateArgs {
    /// Exit non-zero when a world's collision rate is significantly above the target (its
    /// one-sided lower confidence bound exceeds it). Meaningful with --risk-semantics
    /// episode, where Δc bounds the whole episode's risk.
    #[arg(long)]
    pub gate: bool,
    /// Collision-rate target for the gate (default: the world's Δc).
    #[arg(long)]
    pub target: Option<f64>,
    /// Confidence of the gate's bound.
    #[arg(long, default_value_t = 0.95)]
    pub confidence: f64,
}

#[derive(Debug, Subcommand)]
pub enum WorldCommand {
    /// A random world of convex quadrilaterals (the paper's Random maps).
    Random {
        /// Generator seed: the same seed gives the same world.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Number of quadrilaterals.
        #[arg(long, default_value_t = 6)]
        obstacles: usize,
        /// World name (default: random-seed<SEED>).
        #[arg(long)]
        name: Option<String>,
        /// Write the TOML here instead of standard output.
        #[arg(long, short)]
        output: Option<PathBuf>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlannerKind {
    /// The paper's chance-constrained MILP (HiGHS).
    Milp,
    /// A* path then greedy scan scheduling (the paper's first baseline).
    TwoStage,
    /// MCTS with double progressive widening over beliefs, with a cost-to-go roadmap from
    /// the goal (the paper's second baseline).
    Pomdp,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlantKind {
    /// The articulated snake of --robot in rapier3d: screw drive, tracking controller,
    /// drifting odometry, head-raising scans, body collisions.
    FullBody,
    /// The paper's point mass with linearly growing drift.
    PointMass,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// World files (TOML). Several worlds give one table row each. A shipped world's name
    /// (standard, narrow, entrapped, random-01 … random-10, snowfield, dunes, enceladus, lunar, gap,
    /// corridor, clutter, tunnel, or
    /// worlds/NAME.toml) loads its built-in copy when there is no such file.
    #[arg(value_name = "WORLD")]
    pub worlds: Vec<PathBuf>,
    /// Planner(s); comma-separated for a side-by-side table.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [PlannerKind::Milp])]
    pub planner: Vec<PlannerKind>,
    /// Plant that executes the plans. With full-body, the planner uses the robot's cruise
    /// speed, its uncertainty model and the body radius + tracking margin as inflation.
    #[arg(long, value_enum, default_value_t = PlantKind::FullBody)]
    pub plant: PlantKind,
    /// Robot parameter file (TOML naming its URDF, relative to the file) for the full-body
    /// plant. Default: the robot built into sim (robots/eels.toml and eels.urdf).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// With --plant point-mass: plan with the robot's settings too (cruise speed, step
    /// time, inflation, σ model), so both plants run the same plans; the point mass then
    /// drifts by the robot's σ model.
    #[arg(long)]
    pub robot_planner: bool,
    /// MCAP log of the episode (Foxglove opens it); single full-body episodes only (one
    /// world, one planner, --runs 1). Default: out/<world>-seed<SEED>.mcap.
    #[arg(long)]
    pub mcap: Option<PathBuf>,
    /// Top view of a single episode (one world, one planner, --runs 1; either plant) as
    /// SVG or PNG, by the file's extension: obstacles and their inflation, the goal set,
    /// every plan sent with σ at its steps, the true and the estimated path, scans,
    /// contacts and (full body) the body's outline every 20 s.
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
    /// Write no MCAP log.
    #[arg(long, conflicts_with = "mcap")]
    pub no_mcap: bool,
    /// Episodes per world and planner.
    #[arg(long, default_value_t = 1)]
    pub runs: usize,
    /// Batch seed; run i uses a seed derived from it (printed per run in CSV/JSON).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Replay one episode with exactly this episode seed (as printed per run in the CSV,
    /// JSON and failure lines); implies --runs 1.
    #[arg(long, conflicts_with_all = ["runs", "seed"])]
    pub replay: Option<u64>,
    /// Risk tolerance Δc in (0, 1) (overrides the world file).
    #[arg(long)]
    pub risk: Option<f64>,
    /// How Δc is split: per-step (paper: Δc/N_obstacles at every step) or episode (Boole over obstacles × steps).
    #[arg(long, value_parser = parse_semantics)]
    pub risk_semantics: Option<RiskSemantics>,
    /// Under episode semantics, what is held to Δc: probability (the plan's collision
    /// probability under the planner's error model) or union-bound (Boole over steps ×
    /// obstacles). Default: the world file's (probability unless it says otherwise).
    #[arg(long, value_parser = parse_measure)]
    pub risk_measure: Option<RiskMeasure>,
    #[command(flatten)]
    pub episode: EpisodeArgs,
    /// MILP horizon N in steps (default: automatic from the shortest path).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Obstacle inflation, m (overrides the world file).
    #[arg(long)]
    pub inflation: Option<f64>,
    /// Solver time limit per planning call, s.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Relative MIP gap at which the solver stops.
    #[arg(long)]
    pub mip_gap: Option<f64>,
    /// Branch-and-bound nodes per planning call, over all its MILPs: the deterministic work
    /// limit (default 6000).
    #[arg(long)]
    pub node_limit: Option<u64>,
    /// Search of the MILP planner's formulation: reach (default; the exact reachable-set
    /// search, no branch-and-bound), scan-staged (one MILP per scan count) or monolithic
    /// (the whole edge formulation as one MILP). All three reach the same optimum.
    #[arg(long, value_parser = parse_algorithm)]
    pub algorithm: Option<MilpAlgorithm>,
    /// Solver threads per planning call.
    #[arg(long)]
    pub threads: Option<u32>,
    /// Point-mass drift relative to the planner's model (1 = the model's rate).
    #[arg(long, default_value_t = 1.0)]
    pub noise_scale: f64,
    /// Point-mass error model: independent (the paper's: scan error and drift drawn apart,
    /// so the error after t blind is √(σ_scan² + (σ_rate·t)²), below the planner's σ(t)) or
    /// planner (one draw per scan: the error is exactly the planner's N(0, σ(t)²)).
    #[arg(long, value_enum, default_value_t = PointMassError::Independent)]
    pub point_mass_error: PointMassError,
    /// The collision rule of both plants, m: the robot (its true shapes, or the point's
    /// path) within this distance of an obstacle is a collision; 0 = touching or
    /// penetrating. Farther passes are near misses (see the clearance histogram of eval).
    #[arg(long, default_value_t = 0.0)]
    pub collision_distance: f64,
    /// Write the summaries and every run as JSON to this file ('-' for standard output).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write one CSV line per run to this file ('-' for standard output).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write the MILP of the first planning call (from the start) to this file (.mps or .lp) and exit.
    #[arg(long)]
    pub export_model: Option<PathBuf>,
    /// Worker threads for the episodes (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub batch: BatchArgs,
}

/// How an episode plans (`sim`, `eval`, `sweep`, `tune`): how it shares Δc between its
/// plans, and how each plan is refined before it is sent.
#[derive(Debug, Clone, Args)]
pub struct EpisodeArgs {
    /// Under episode semantics, what each re-plan may spend: carried (what the executed
    /// steps of the earlier plans left of Δc, so Δc bounds the whole episode under the
    /// planner's model) or per-plan (every plan gets the whole Δc again, as in the paper).
    #[arg(long, value_enum, default_value_t = RiskBudget::Carried)]
    pub risk_budget: RiskBudget,
    /// Under episode semantics, planner calls of the risk search after the uniform split:
    /// each plan is re-planned with every (step, obstacle) pair at a larger risk δ (a
    /// bisection) and the fastest plan whose own risk (in the world's measure: its
    /// collision probability, or the union bound) is still within its budget is kept. 0 plans with the uniform split
    /// δ = Δc / (obstacles × horizon) only.
    #[arg(long, default_value_t = bliss_planner::RiskSearch::default().steps)]
    pub risk_search_steps: usize,
    /// Refine every plan on Clarabel before it is sent: the same scans and obstacle edges,
    /// exact speed, a path within the robot's turning radius (the first step turning from
    /// its heading), the most clearance. auto: on for the full body, off for the point
    /// mass; on; off (the planner's plans as they are).
    #[arg(long, value_enum, default_value_t = RefineMode::Auto)]
    pub refine: RefineMode,
    /// The refinement's turning radius, m (default: the plant's; the full body's is its
    /// junction spacing over its smallest yaw limit, the point mass has none).
    #[arg(long, value_parser = parse_positive_metres)]
    pub turning_radius: Option<f64>,
    /// Moves the refinement may add to a plan to round a corner tighter than the turning
    /// radius (one step time each); a plan that needs more is sent as planned and counted
    /// as untrackable.
    #[arg(long, default_value_t = bliss_planner::RefineSettings::default().max_added_moves)]
    pub max_added_moves: usize,
}

impl EpisodeArgs {
    /// The default episode settings with this budget, search and refinement.
    pub fn settings(&self) -> bliss_sim::EpisodeSettings {
        bliss_sim::EpisodeSettings {
            risk_budget: self.risk_budget,
            risk_search_steps: self.risk_search_steps,
            refine: self.refine,
            turning_radius: self.turning_radius,
            max_added_moves: self.max_added_moves,
            ..Default::default()
        }
    }
}

/// A length in metres, finite and > 0.
fn parse_positive_metres(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a finite length > 0 m, got {v}")),
        Err(e) => Err(format!("not a number: {e}")),
    }
}

/// Sharding, streaming and resuming of batches (`sim eval`, `sim WORLD… --runs N`).
#[derive(Debug, Clone, Args)]
pub struct BatchArgs {
    /// Run only shard K of N of the batch: the episodes whose index in the whole batch
    /// (cells in order, runs within a cell) is K mod N, with the same seeds as a single run.
    /// `slurm` takes K and N from SLURM_ARRAY_TASK_ID/_MIN/_COUNT (sbatch --array);
    /// `k8s/N` takes K from JOB_COMPLETION_INDEX (a Kubernetes Indexed Job). Needs
    /// --stream; `sim merge` combines the shards' streams.
    #[arg(long, value_name = "K/N|slurm|k8s/N")]
    pub shard: Option<String>,
    /// Stream every finished episode to this results file (JSON Lines: a header line, then
    /// one flushed line per episode), for `sim merge` and `--resume`. A stopped or killed
    /// batch keeps every episode that finished.
    #[arg(long, value_name = "FILE.jsonl", conflicts_with = "resume")]
    pub stream: Option<PathBuf>,
    /// Continue the batch of this results file: run only its missing episodes and append
    /// them (the command line must describe the same batch and shard). The final table,
    /// CSV and JSON are those of an uninterrupted run.
    #[arg(long, value_name = "FILE.jsonl")]
    pub resume: Option<PathBuf>,
    /// Record wall-clock measurements (planning time, physics wall time) as 0, so results
    /// files are byte-identical across machines, thread counts and shards.
    #[arg(long)]
    pub no_timing: bool,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Results files (from --stream or --resume) of the shards of one batch.
    #[arg(value_name = "FILE.jsonl", required = true)]
    pub files: Vec<PathBuf>,
    /// Merge even if some episodes of the batch are in no file (the table then covers
    /// the episodes given).
    #[arg(long)]
    pub allow_missing: bool,
    /// Write the summaries and every run as JSON to this file ('-' for standard output),
    /// as the single run would.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write one CSV line per run to this file ('-' for standard output).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// For the shards of a `sim sweep`: folder of the sweep's table, CSV, JSON and plots.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    #[command(flatten)]
    pub gate: GateArgs,
}

fn parse_measure(s: &str) -> Result<RiskMeasure, String> {
    match s {
        "probability" => Ok(RiskMeasure::Probability),
        "union-bound" => Ok(RiskMeasure::UnionBound),
        _ => Err(format!("'{s}' is not one of: probability, union-bound")),
    }
}

fn parse_semantics(s: &str) -> Result<RiskSemantics, String> {
    match s {
        "per-step" => Ok(RiskSemantics::PerStep),
        "episode" => Ok(RiskSemantics::Episode),
        _ => Err(format!("'{s}' is not one of: per-step, episode")),
    }
}
