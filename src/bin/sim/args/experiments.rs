//! Arguments of the experiment and benchmark commands: sweep, calibrate, tune, bench,
//! physics-bench, physics-convergence, stability.

use bliss_planner::{MilpAlgorithm, RiskMeasure, RiskSemantics};
use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::*;

#[derive(Debug, Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub episode: EpisodeArgs,
    /// World files.
    #[arg(value_name = "WORLD", required_unless_present = "from_json")]
    pub worlds: Vec<PathBuf>,
    /// Re-draw the table and plots of a saved sweep (its sweep.json) instead of running one.
    #[arg(long)]
    pub from_json: Option<PathBuf>,
    /// Δc values, comma-separated (e.g. 0.01,0.05,0.1).
    #[arg(long, value_delimiter = ',', default_values_t = bliss_sim::experiments::sweep::DEFAULT_RISKS)]
    pub risks: Vec<f64>,
    /// Plants, side by side, comma-separated (both plan with the robot's settings).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [PlantKind::PointMass, PlantKind::FullBody])]
    pub plants: Vec<PlantKind>,
    /// Risk semantics, comma-separated (per-step,episode).
    #[arg(long, value_delimiter = ',', value_parser = parse_semantics, default_value = "per-step,episode")]
    pub semantics: Vec<RiskSemantics>,
    /// Under episode semantics, the measures held to Δc, each in its own cells,
    /// comma-separated (probability,union-bound). Default: the worlds' own (probability
    /// unless a world file says otherwise).
    #[arg(long, value_delimiter = ',', value_parser = parse_measure)]
    pub measures: Vec<RiskMeasure>,
    /// The point mass's error model: independent (the paper's) or planner (one draw per
    /// scan interval: exactly the planner's N(0, σ(t)²)).
    #[arg(long, value_enum, default_value_t = bliss_sim::PointMassError::Independent)]
    pub point_mass_error: bliss_sim::PointMassError,
    /// The point mass plans with each world's own settings (the paper's: speed, step time,
    /// σ model, no inflation) instead of the robot's.
    #[arg(long)]
    pub point_mass_world_settings: bool,
    /// Episodes per cell.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Batch seed (the same seeds in every cell).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Robot parameter file (TOML naming its URDF, relative to the file). Default: the
    /// robot built into sim (robots/eels.toml and eels.urdf), from any folder.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Solver time limit per planning call, s (overrides the worlds).
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Output directory: sweep.csv, sweep.json and the plots.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    #[command(flatten)]
    pub batch: BatchArgs,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Robot parameter file (TOML naming its URDF, relative to the file). Default: the
    /// robot built into sim (robots/eels.toml and eels.urdf), from any folder.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Blind legs (each with its own terrain, gyro bias and seed).
    #[arg(long, default_value_t = 40)]
    pub legs: usize,
    /// Blind time per leg, s.
    #[arg(long, default_value_t = 80.0)]
    pub leg_time: f64,
    /// Heading change between waypoints, 1σ, rad (0 drives straight, where slip errors
    /// add up along one axis; large values spread them over both).
    #[arg(long, default_value_t = 0.1)]
    pub turn_sigma: f64,
    /// Heading of each leg's first waypoint off the body's, 1σ, rad: the legs start with a
    /// turn, as an episode does whose first leg is not along its start heading. 0: straight
    /// on.
    #[arg(long, default_value_t = 0.0)]
    pub start_turn_sigma: f64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Gravity of the open ground the legs drive on, m/s² (Enceladus: 0.113).
    #[arg(long, default_value_t = bliss_planner::world::DEFAULT_GRAVITY)]
    pub gravity: f64,
    /// Coulomb friction of that ground (ice: 0.1).
    #[arg(long, default_value_t = bliss_planner::world::DEFAULT_GROUND_FRICTION)]
    pub ground_friction: f64,
    /// Drive the legs on this world's ground instead (its terrain: slope, heightfield,
    /// patches; its gravity and friction), from its start, its obstacles removed; overrides
    /// --gravity and --ground-friction.
    #[arg(long, conflicts_with_all = ["gravity", "ground_friction"])]
    pub world: Option<std::path::PathBuf>,
    /// Calibrate on a grid of grounds instead (--frictions × --tractions × --gravities):
    /// per ground the slip model and σ_rate, the robot's [ground_drift] table, with which
    /// the odometry inverts the slip of the ground it is on and the planner grows σ by the
    /// ground a plan crosses. The robot's own calibration ground keeps its own values.
    #[arg(long, conflicts_with_all = ["world", "gravity", "ground_friction", "ablation", "no_slip_fit"])]
    pub grounds: bool,
    /// With --grounds: the grid's Coulomb frictions.
    #[arg(long, value_delimiter = ',', default_values_t = [0.1, 0.5])]
    pub frictions: Vec<f64>,
    /// With --grounds: the grid's screw-traction factors.
    #[arg(long, value_delimiter = ',', default_values_t = [0.8, 1.0, 1.2])]
    pub tractions: Vec<f64>,
    /// With --grounds: the grid's gravities, m/s².
    #[arg(long, value_delimiter = ',', default_values_t = [0.113, 9.81])]
    pub gravities: Vec<f64>,
    /// Write the fitted σ_scan and σ_rate and the direction-aware table into the robot
    /// file's [planner] table, and the fitted slip model into [odometry] (with
    /// --grounds: the [ground_drift] table; needs --robot FILE: the bundled robot cannot be
    /// written).
    #[arg(long)]
    pub write: bool,
    /// Write only the direction-aware table (RMS error along and across the path per 2 s,
    /// [planner.path_frame]) into the robot file, leaving its σ and slip model as they are
    /// (--write writes it too); needs --robot FILE.
    #[arg(long, conflicts_with_all = ["write", "grounds"])]
    pub write_path_frame: bool,
    /// Which fit --write stores: envelope (fitted to the larger of the RMS and the tail σ
    /// at every time), tail (fitted to the 90/95/99 % quantiles of |along| and |cross|,
    /// each read as a normal's σ: what the chance constraints use) or rms (fitted to the
    /// RMS error). All three are printed.
    #[arg(long, value_enum, default_value_t = CalibrationFit::Envelope)]
    pub fit: CalibrationFit,
    /// Measure the legs with the robot's odometry as it is, without fitting its slip model
    /// first (by default the slip model, speed factor as a function of thread speed and
    /// curvature, is fitted and the legs driven again with it until their mean error is
    /// within 0.2 of their spread).
    #[arg(long)]
    pub no_slip_fit: bool,
    /// Fit the odometry's lag too (`odometry.lag`: the body's speed following the slip
    /// model's through a first-order lag, seconds at low gravity). Off by default, so a
    /// calibration without it keeps the lag-free model of earlier robot files; the
    /// shipped robot's ground table was fitted with it (docs/terrain-drift.md).
    #[arg(long, conflicts_with = "no_slip_fit")]
    pub fit_lag: bool,
    /// Also print where the drift comes from: the legs rerun (with the calibrated odometry)
    /// with each random input switched off in turn (efficiency factor, ground traction and
    /// friction fields, gyro bias, gyro noise, speed noise, scan fix) and with all off
    /// (what the physics and the paths add), with each one's share of the between-leg
    /// variance at 30 s and at the legs' end.
    #[arg(long)]
    pub ablation: bool,
    /// Also write the result as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

#[derive(Debug, Args)]
pub struct TuneArgs {
    #[command(flatten)]
    pub episode: EpisodeArgs,
    /// World files (tuned one by one).
    #[arg(value_name = "WORLD", required = true)]
    pub worlds: Vec<PathBuf>,
    /// Target full-body collision rate (episodes with any contact), in (0, 1).
    #[arg(long, default_value_t = 0.05)]
    pub target: f64,
    /// Confidence that the true rate is at or below the target.
    #[arg(long, default_value_t = 0.9)]
    pub confidence: f64,
    /// Episodes per evaluated Δc.
    #[arg(long, default_value_t = 40)]
    pub runs: usize,
    /// Candidate Δc values, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = bliss_sim::experiments::tune::DEFAULT_CANDIDATES)]
    pub candidates: Vec<f64>,
    /// Risk semantics of the tuned Δc.
    #[arg(long, value_parser = parse_semantics, default_value = "episode")]
    pub risk_semantics: RiskSemantics,
    /// Robot parameter file (TOML naming its URDF, relative to the file). Default: the
    /// robot built into sim (robots/eels.toml and eels.urdf), from any folder.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Batch seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Solver time limit per planning call, s (overrides the worlds).
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Also write the result as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// With --shard, --stream or --resume, every candidate is evaluated (the whole grid,
    /// streamed, shardable) and the bisection then reads the grid: the same result as the
    /// sequential bisection, which runs fewer episodes but cannot be spread over machines.
    #[command(flatten)]
    pub batch: BatchArgs,
}

#[derive(Debug, Args)]
pub struct PhysicsBenchArgs {
    /// Robot parameter file (TOML naming its URDF, relative to the file). Default: the
    /// robot built into sim (robots/eels.toml and eels.urdf), from any folder.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Simulated seconds per repeat.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// Repeats (the table shows each and the median).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Ground under the bench world: flat ice, or seeded bumps (a heightfield, as in
    /// worlds/dunes.toml).
    #[arg(long, value_enum, default_value = "flat")]
    pub ground: bliss_sim::experiments::physics_bench::BenchGround,
}

#[derive(Debug, Args)]
pub struct ConvergenceArgs {
    /// Robot parameter file (TOML naming its URDF, relative to the file). Default: the
    /// robot built into sim (robots/eels.toml and eels.urdf), from any folder.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Physics time steps to compare, s, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [0.02, 0.01, 0.005])]
    pub dts: Vec<f64>,
    /// Solver iterations per step to compare, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [2, 4, 8])]
    pub iterations: Vec<usize>,
    /// Blind legs on open ground per setting (the same seeds at every setting).
    #[arg(long, default_value_t = 20)]
    pub legs: usize,
    /// Blind time per leg, s.
    #[arg(long, default_value_t = 40.0)]
    pub leg_time: f64,
    /// Heading change between the legs' waypoints, 1σ, rad.
    #[arg(long, default_value_t = 0.1)]
    pub turn_sigma: f64,
    /// Also run closed-loop full-body MILP episodes on this world at every setting
    /// (collision rate with its interval, drift).
    #[arg(long)]
    pub world: Option<PathBuf>,
    /// Episodes per setting with --world.
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Seed of the legs and the episodes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also write the rows as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct StabilityArgs {
    /// World files; the episodes are spread over them.
    #[arg(value_name = "WORLD", required = true)]
    pub worlds: Vec<PathBuf>,
    /// Robot parameter file (TOML naming its URDF, relative to the file). Default: the
    /// robot built into sim (robots/eels.toml and eels.urdf), from any folder.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Episodes in total.
    #[arg(long, default_value_t = 20)]
    pub episodes: usize,
    /// Batch seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Solver time limit per planning call, s.
    #[arg(long, default_value_t = 20.0)]
    pub time_limit: f64,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// World files: time the first planning call from each world's start instead of the
    /// random sweeps (with the world's settings and, with --robot, the robot's).
    #[arg(value_name = "WORLD")]
    pub world_files: Vec<PathBuf>,
    /// With WORLD files: also plan with this robot's planner settings (cruise speed, body
    /// radius + tracking margin, σ model), as the full body does.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Search algorithms to compare (reach: the exact reachable-set search, the default;
    /// scan-staged: one MILP per scan count; monolithic: the whole edge formulation as one
    /// MILP).
    #[arg(long, value_delimiter = ',', value_parser = parse_algorithm, default_values = ["reach", "scan-staged"])]
    pub algorithms: Vec<MilpAlgorithm>,
    /// Obstacle counts for the first sweep (automatic horizon; `--obstacles` with no value:
    /// none).
    #[arg(long, value_delimiter = ',', num_args = 0.., default_values_t = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12])]
    pub obstacles: Vec<usize>,
    /// Horizons N for the second sweep (`--horizons` with no value: none).
    #[arg(long, value_delimiter = ',', num_args = 0.., default_values_t = [20, 30, 40, 50, 60])]
    pub horizons: Vec<usize>,
    /// Obstacle count used in the horizon sweep.
    #[arg(long, default_value_t = 4)]
    pub horizon_obstacles: usize,
    /// Random worlds per row (seeds SEED, SEED+1, …); the row shows median and max time.
    #[arg(long, default_value_t = 3)]
    pub worlds: usize,
    /// Wall-clock safety net per planning call, s (a call that hits it says `time-limit`).
    #[arg(long, default_value_t = 30.0)]
    pub time_limit: f64,
    /// Branch-and-bound nodes per planning call (default: the planner's, 6000).
    #[arg(long)]
    pub node_limit: Option<u64>,
    /// Relative gap at which a planning call may stop (default: the planner's, 1e-4, i.e.
    /// optimal); the search then skips every stage whose proven floor is within the gap
    /// of the best plan, and the status says `within-gap` with the proven gap.
    #[arg(long)]
    pub mip_gap: Option<f64>,
    /// Seed of the first random world.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// With WORLD files: also print every MILP each call solved (scan count, horizon,
    /// status, objective, bound, nodes, time) and the time of the relaxation bounds.
    #[arg(long)]
    pub stages: bool,
    /// Also write the rows as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub(super) fn parse_algorithm(s: &str) -> Result<MilpAlgorithm, String> {
    match s {
        "scan-staged" => Ok(MilpAlgorithm::ScanStaged),
        "monolithic" => Ok(MilpAlgorithm::Monolithic),
        "reach" => Ok(MilpAlgorithm::Reach),
        _ => Err(format!("'{s}' is not one of: scan-staged, monolithic, reach")),
    }
}

/// The σ(t) fit `sim calibrate --write` stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CalibrationFit {
    /// Fitted to the larger of the RMS and the tail σ at every time.
    Envelope,
    /// Fitted to the error's 90/95/99 % quantiles (as a normal's σ).
    Tail,
    /// Fitted to the RMS error.
    Rms,
}
