//! Drift calibration: drive the full-body snake blind along random paths, measure the
//! odometry error against time since the last scan, and fit the planner's uncertainty
//! model σ(t) = σ_scan + σ_rate·t (the MILP's model) to it.
//!
//! σ at time t is the RMS error along the worse of the two axes of the robot's estimated
//! frame (along-track and cross-track), so the chance constraint holds for an obstacle edge
//! of any orientation. Every leg starts with a real scan (the fix has its noise) and drives
//! for `leg_time` seconds with a heading that random-walks between waypoints.

use std::path::Path;
use std::sync::Arc;

use bliss_planner::{Belief, Plan, Step, Vec2, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::Serialize;

use crate::experiments::batch::run_seed;
use crate::plants::full_body::noise::NoiseMask;
use crate::plants::full_body::{DriveTally, FullBodyPlant};
use crate::plants::{Plant, PlantError};
use crate::robot::params::PathFrameTable;
use crate::robot::{Robot, RobotError, RobotErrorKind};

/// How to calibrate.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationSpec {
    /// Blind legs (each one episode with its own terrain, gyro bias and seed).
    pub legs: usize,
    /// Blind time per leg, s.
    pub leg_time: f64,
    /// Heading change between waypoints, 1σ, rad.
    pub turn_sigma: f64,
    /// Heading of a leg's first waypoint off the body's, 1σ, rad: the legs start with a
    /// turn, as an episode does whose first leg is not along the start's heading (0: they
    /// start straight on, and draw nothing for it).
    pub start_turn_sigma: f64,
    pub seed: u64,
    /// Gravity of the ground the legs drive on, m/s² (`World::gravity`).
    pub gravity: f64,
    /// Coulomb friction of that ground (`World::ground_friction`).
    pub ground_friction: f64,
    /// A world whose ground (terrain, gravity, friction) the legs drive on instead, from its
    /// start, with its obstacles removed (`None`: open ground with the two fields above).
    #[serde(skip)]
    pub ground: Option<World>,
    /// That world's name, for the record.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_world: Option<String>,
    /// The random inputs the legs draw (all; an ablation switches some off).
    #[serde(skip)]
    pub noise: NoiseMask,
    /// Each leg at its own speed, drawn between 40 % and 100 % of the cruise speed, instead
    /// of all at cruise (the slip fit's legs: a speed factor that depends on the speed
    /// needs legs at more than one speed).
    #[serde(skip)]
    pub vary_speed: bool,
    /// Whether the slip fit fits the odometry's lag too (otherwise it stays 0).
    pub fit_lag: bool,
}

impl CalibrationSpec {
    /// The legs on `world`'s ground (its terrain, gravity and friction).
    pub fn on_world(mut self, world: &World) -> Self {
        self.gravity = world.gravity;
        self.ground_friction = world.ground_friction;
        self.ground_world = Some(world.name.clone());
        self.ground = Some(world.clone());
        self
    }
}

impl Default for CalibrationSpec {
    fn default() -> Self {
        Self {
            legs: 40,
            leg_time: 80.0,
            turn_sigma: 0.1,
            start_turn_sigma: 0.0,
            seed: 0,
            gravity: bliss_planner::world::DEFAULT_GRAVITY,
            ground_friction: bliss_planner::world::DEFAULT_GROUND_FRICTION,
            ground: None,
            ground_world: None,
            noise: NoiseMask::ALL_ON,
            vary_speed: false,
            fit_lag: false,
        }
    }
}

/// The error statistics at one time since the scan.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CalibrationBin {
    /// Time since the scan, s.
    pub time: f64,
    pub samples: usize,
    /// RMS error along the estimated heading, m.
    pub along: f64,
    /// RMS error across it, m.
    pub cross: f64,
    /// Mean signed along-track error over the legs (estimate − truth), m: the bias.
    pub mean_along: f64,
    /// Its standard deviation over the legs, m: the spread.
    pub sd_along: f64,
    /// Mean signed cross-track error (+ left of the estimated heading), m.
    pub mean_cross: f64,
    pub sd_cross: f64,
    /// max(along, cross), the σ the fit uses, m.
    pub sigma: f64,
    /// The fitted model at this time, m.
    pub fitted: f64,
    /// The tail σ ([`tail_sigma`] of the legs' along and cross errors), m.
    pub tail: f64,
    /// The tail fit at this time, m.
    pub tail_fitted: f64,
}

/// A calibration result.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    pub spec: CalibrationSpec,
    pub bins: Vec<CalibrationBin>,
    /// σ right after a scan, m.
    pub sigma_scan: f64,
    /// Growth of σ per second blind, m/s.
    pub sigma_rate: f64,
    /// Largest |measured − fitted| over the bins, m.
    pub max_residual: f64,
    /// The same line fitted to the bins' tail σ (the quantiles the chance constraint
    /// uses), m and m/s, and its largest residual, m.
    pub tail_sigma_scan: f64,
    pub tail_sigma_rate: f64,
    pub tail_max_residual: f64,
    /// The line fitted to the larger of the two σ at every time (the RMS where the errors
    /// are light-tailed, e.g. a per-leg bias; the quantiles where they are heavy), m and m/s:
    /// what `sim calibrate --write` stores by default.
    pub envelope_sigma_scan: f64,
    pub envelope_sigma_rate: f64,
    /// The RMS error along and across the path, fitted per axis.
    pub path_frame: PathFrameFit,
    /// The same per bin as the planner's direction-aware table (each axis made
    /// non-decreasing in time): what `--write` stores in `[planner.path_frame]`.
    pub path_frame_table: PathFrameTable,
    /// Legs whose physics went unstable: left out of the bins and the fit, and reported.
    pub unstable: Vec<UnstableLeg>,
    /// The odometry's slip model fitted before these legs were driven (`sim calibrate`),
    /// with the passes it took; `None` when the legs drove the robot as it was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slip: Option<slip::SlipCalibration>,
}

impl Calibration {
    /// Whether the legs' mean signed errors, along and across, are within `ratio` of their
    /// spread (standard deviation) at every time after the first second.
    pub fn unbiased_within(&self, ratio: f64) -> bool {
        self.bins
            .iter()
            .filter(|b| b.time >= 1.0)
            .all(|b| b.mean_along.abs() <= ratio * b.sd_along && b.mean_cross.abs() <= ratio * b.sd_cross)
    }

    /// The bias's share of the mean squared error at the last time, along and across:
    /// mean² / (mean² + variance).
    pub fn bias_share(&self) -> (f64, f64) {
        self.bins.last().map_or((f64::NAN, f64::NAN), |b| {
            let share = |m: f64, sd: f64| m * m / (m * m + sd * sd);
            (share(b.mean_along, b.sd_along), share(b.mean_cross, b.sd_cross))
        })
    }
}

/// A calibration leg that ended because the simulation went unstable.
#[derive(Debug, Clone, Serialize)]
pub struct UnstableLeg {
    /// The leg's index and seed.
    pub leg: usize,
    pub seed: u64,
    /// `PlantError::Unstable`'s message.
    pub reason: String,
}

/// Quantile levels of the tail fit.
pub const TAIL_LEVELS: [f64; 3] = [0.90, 0.95, 0.99];

/// The q-quantile of `values` (linear between order statistics; `values` sorted).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// The σ a normal error would need for its tails to reach the sample's: for each level q in
/// [`TAIL_LEVELS`] and each axis, Q_q(|x|) / Φ⁻¹((1 + q)/2) (a normal's |x| has that
/// quantile at σ = 1); the largest of them. For normal errors it is the RMS; for heavier
/// tails it is larger, as the chance constraint κσ needs. NaN without samples.
pub fn tail_sigma(along: &[f64], cross: &[f64]) -> f64 {
    let mut sigma = f64::NAN;
    for axis in [along, cross] {
        if axis.is_empty() {
            continue;
        }
        let mut abs: Vec<f64> = axis.iter().map(|x| x.abs()).collect();
        abs.sort_by(f64::total_cmp);
        for q in TAIL_LEVELS {
            let s = quantile(&abs, q) / bliss_planner::risk::normal_quantile(0.5 + 0.5 * q);
            sigma = if sigma.is_nan() { s } else { sigma.max(s) };
        }
    }
    sigma
}

/// Least-squares line through (t, σ) with a non-negative intercept.
pub fn fit_line(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    let (st, ss) = points.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mt, ms) = (st / n, ss / n);
    let var: f64 = points.iter().map(|p| (p.0 - mt).powi(2)).sum();
    let cov: f64 = points.iter().map(|p| (p.0 - mt) * (p.1 - ms)).sum();
    let slope = if var > 0.0 { cov / var } else { 0.0 };
    let intercept = ms - slope * mt;
    if intercept >= 0.0 {
        (intercept, slope)
    } else {
        // Through the origin instead.
        let stt: f64 = points.iter().map(|p| p.0 * p.0).sum();
        let sts: f64 = points.iter().map(|p| p.0 * p.1).sum();
        (0.0, if stt > 0.0 { sts / stt } else { 0.0 })
    }
}

/// A power law σ(t) = a·t^p fitted by least squares of ln σ on ln t over the points with
/// t > 0 and σ > 0: (a, p); (NaN, NaN) with fewer than two such points.
pub fn fit_power(points: &[(f64, f64)]) -> (f64, f64) {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    if logs.len() < 2 {
        return (f64::NAN, f64::NAN);
    }
    let n = logs.len() as f64;
    let (mx, my) = logs.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let var: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let cov: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let p = if var > 0.0 { cov / var } else { 0.0 };
    ((my - p * mx).exp(), p)
}

/// The error in the path frame, fitted per axis: along and across the robot's estimated
/// heading, each as a line σ_scan + σ_rate·t and as a power law a·t^p (from the first
/// second on). The planner's isotropic σ is the larger axis; these say how far apart the
/// axes are and how the cross-track error grows (a heading error grows it faster than
/// linearly).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PathFrameFit {
    pub along_scan: f64,
    pub along_rate: f64,
    pub cross_scan: f64,
    pub cross_rate: f64,
    pub along_power: (f64, f64),
    pub cross_power: (f64, f64),
}

impl PathFrameFit {
    fn of(bins: &[CalibrationBin]) -> PathFrameFit {
        let along: Vec<(f64, f64)> = bins.iter().map(|b| (b.time, b.along)).collect();
        let cross: Vec<(f64, f64)> = bins.iter().map(|b| (b.time, b.cross)).collect();
        let late = |v: &[(f64, f64)]| v.iter().copied().filter(|p| p.0 >= 1.0).collect::<Vec<_>>();
        let ((along_scan, along_rate), (cross_scan, cross_rate)) = (fit_line(&along), fit_line(&cross));
        PathFrameFit {
            along_scan,
            along_rate,
            cross_scan,
            cross_rate,
            along_power: fit_power(&late(&along)),
            cross_power: fit_power(&late(&cross)),
        }
    }
}

/// The bins' RMS errors along and across the path as the planner's table, each axis its
/// running maximum (the model grows M by each row's increase, which must not be negative;
/// a bin's RMS from a few hundred legs wobbles by a few per cent).
pub fn path_frame_table(bins: &[CalibrationBin]) -> PathFrameTable {
    let running_max = |values: Vec<f64>| {
        values
            .into_iter()
            .scan(0.0f64, |m, v| {
                *m = m.max(v);
                Some(*m)
            })
            .collect::<Vec<f64>>()
    };
    PathFrameTable {
        times: bins.iter().map(|b| b.time).collect(),
        along: running_max(bins.iter().map(|b| b.along).collect()),
        cross: running_max(bins.iter().map(|b| b.cross).collect()),
    }
}

/// Open ground, no obstacles, Earth's gravity and ice.
pub fn open_world() -> World {
    open_ground(
        bliss_planner::world::DEFAULT_GRAVITY,
        bliss_planner::world::DEFAULT_GROUND_FRICTION,
    )
    .expect("valid calibration world")
}

/// Open ground, no obstacles, with this gravity (m/s²) and friction: the world of the
/// calibration legs. Out-of-range values are the world file's errors.
pub fn open_ground(gravity: f64, ground_friction: f64) -> Result<World, bliss_planner::WorldError> {
    let text = "name = \"calibration\"\nstart = [0.0, 0.0]\ngoal = [1.0, 0.0]\nbounds = { min = [-200.0, -200.0], max = [200.0, 200.0] }\n";
    let mut spec: bliss_planner::WorldSpec = toml::from_str(text).expect("valid calibration world");
    spec.gravity = Some(gravity);
    spec.ground_friction = Some(ground_friction);
    World::from_spec(spec, "<calibration ground>")
}

/// The world a leg drives in: open ground, or the given world's ground without its
/// obstacles, its bounds grown by the farthest a leg can drive (plus 5 m) so that the leg
/// stays on its heightfield (a generated one continues its bumps there, a grid its edge
/// heights; patches stay where they are).
pub fn leg_world(robot: &Robot, spec: &CalibrationSpec) -> Result<World, PlantError> {
    let Some(world) = &spec.ground else {
        return open_ground(spec.gravity, spec.ground_friction).map_err(|e| PlantError::InvalidStart(e.to_string()));
    };
    let mut w = world.clone();
    w.obstacles.clear();
    let reach = robot.planner_config(&w.planner).max_speed * spec.leg_time + 5.0;
    w.bounds.min = [
        w.start.x.min(w.bounds.min[0]) - reach,
        w.start.y.min(w.bounds.min[1]) - reach,
    ];
    w.bounds.max = [
        w.start.x.max(w.bounds.max[0]) + reach,
        w.start.y.max(w.bounds.max[1]) + reach,
    ];
    Ok(w)
}

/// One leg: (time since scan, along error, cross error) after every step, and what the
/// drive did over each step ([`DriveTally`], the slip fit's data).
pub(crate) struct Leg {
    samples: LegSamples,
    windows: Vec<DriveTally>,
}

/// A leg's waypoints from `start` facing `heading`: `steps` of `step_len` metres, the
/// heading turning by `spec.turn_sigma` (1σ) before each, and by `spec.start_turn_sigma`
/// more before the first.
fn leg_targets(
    start: Vec2,
    mut heading: f64,
    step_len: f64,
    steps: usize,
    spec: &CalibrationSpec,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec2> {
    if spec.start_turn_sigma > 0.0 {
        heading += spec.start_turn_sigma * rng.sample::<f64, _>(StandardNormal);
    }
    let mut target = start;
    (0..steps)
        .map(|_| {
            heading += spec.turn_sigma * rng.sample::<f64, _>(StandardNormal);
            target = target + Vec2::new(heading.cos(), heading.sin()) * step_len;
            target
        })
        .collect()
}

/// Drives one leg.
fn drive_leg(robot: &Arc<Robot>, seed: u64, spec: &CalibrationSpec) -> Result<Leg, PlantError> {
    let world = leg_world(robot, spec)?;
    let cfg = robot.planner_config(&world.planner);
    let step_time = cfg.step_time;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_CA11);
    let speed_share = if spec.vary_speed { rng.gen_range(0.4..=1.0) } else { 1.0 };
    let step_len = cfg.max_speed * step_time * speed_share;
    let mut plant = FullBodyPlant::new(robot.clone()).with_noise(spec.noise);
    plant.reset(&world, seed)?;
    plant.execute_scan(2.0 * robot.params.scan.raise_time + 1.0)?;
    let steps = (spec.leg_time / step_time).round() as usize;
    let mut out = Vec::with_capacity(steps + 1);
    let record = |plant: &FullBodyPlant, t: f64, out: &mut Vec<(f64, f64, f64)>| {
        let e = plant.estimate() - plant.truth();
        let h = plant.estimated_heading();
        let along = e.x * h.cos() + e.y * h.sin();
        let cross = -e.x * h.sin() + e.y * h.cos();
        out.push((t, along, cross));
    };
    record(&plant, 0.0, &mut out);
    let targets = leg_targets(plant.estimate(), plant.estimated_heading(), step_len, steps, spec, &mut rng);
    // The leg is one plan, known to the controller as a plan would be (it brakes only at
    // its end).
    let leg = Plan {
        start: Belief::scanned_at(plant.estimate()),
        steps: targets
            .iter()
            .enumerate()
            .map(|(k, &to)| Step::Move {
                to,
                sigma: cfg.uncertainty.sigma((k + 1) as f64 * step_time),
            })
            .collect(),
        horizon: steps,
        objective: steps as f64 * step_time,
    };
    plant.observe_plan(&leg, &world);
    plant.take_drive_tally();
    let mut windows = Vec::with_capacity(steps);
    for (k, &to) in targets.iter().enumerate() {
        plant.execute_move(to, step_time)?;
        record(&plant, (k + 1) as f64 * step_time, &mut out);
        windows.push(plant.take_drive_tally());
    }
    Ok(Leg { samples: out, windows })
}

pub mod grounds;
pub mod slip;

/// One leg's samples: (time since scan, along error, cross error).
type LegSamples = Vec<(f64, f64, f64)>;
/// A leg's index, seed and outcome.
type LegResult<T> = (usize, u64, Result<T, PlantError>);

/// The legs that finished, and the unstable ones listed; any other error, or every leg
/// unstable, is an error.
fn sort_legs<T>(results: Vec<LegResult<T>>) -> Result<(Vec<T>, Vec<UnstableLeg>), PlantError> {
    let mut legs = Vec::with_capacity(results.len());
    let mut unstable = Vec::new();
    let mut first_error = None;
    for (leg, seed, r) in results {
        match r {
            Ok(l) => legs.push(l),
            Err(e @ PlantError::Unstable { .. }) => {
                unstable.push(UnstableLeg {
                    leg,
                    seed,
                    reason: e.to_string(),
                });
                first_error.get_or_insert(e);
            }
            Err(e) => return Err(e),
        }
    }
    match first_error {
        Some(e) if legs.is_empty() => Err(e),
        _ => Ok((legs, unstable)),
    }
}

/// Runs the calibration legs in parallel (results independent of the thread count).
///
/// A leg whose physics goes unstable is left out and listed in `unstable` (the others are
/// still fitted); any other error, or every leg unstable, is an error.
pub fn run_calibration(robot: Arc<Robot>, spec: &CalibrationSpec) -> Result<Calibration, PlantError> {
    run_legs(robot, spec).map(|(c, _)| c)
}

/// [`run_calibration`], and every finished leg's drive windows, leg by leg (the slip fit's
/// data).
pub(crate) fn run_legs(
    robot: Arc<Robot>,
    spec: &CalibrationSpec,
) -> Result<(Calibration, Vec<Vec<DriveTally>>), PlantError> {
    let results: Vec<LegResult<Leg>> = (0..spec.legs)
        .into_par_iter()
        .map(|i| {
            let seed = run_seed(spec.seed, i as u64);
            (i, seed, drive_leg(&robot, seed, spec))
        })
        .collect();
    let (legs, unstable) = sort_legs(results)?;
    let (legs, windows): (Vec<LegSamples>, Vec<Vec<DriveTally>>) =
        legs.into_iter().map(|l| (l.samples, l.windows)).unzip();
    let n_bins = legs.iter().map(|l| l.len()).min().unwrap_or(0);
    let mut bins = Vec::with_capacity(n_bins);
    for b in 0..n_bins {
        let samples: Vec<(f64, f64, f64)> = legs.iter().map(|l| l[b]).collect();
        let n = samples.len() as f64;
        let along = (samples.iter().map(|s| s.1 * s.1).sum::<f64>() / n).sqrt();
        let cross = (samples.iter().map(|s| s.2 * s.2).sum::<f64>() / n).sqrt();
        let along_errors: Vec<f64> = samples.iter().map(|s| s.1).collect();
        let cross_errors: Vec<f64> = samples.iter().map(|s| s.2).collect();
        let (mean_along, sd_along) = mean_sd(&along_errors);
        let (mean_cross, sd_cross) = mean_sd(&cross_errors);
        bins.push(CalibrationBin {
            time: samples[0].0,
            samples: samples.len(),
            along,
            cross,
            mean_along,
            sd_along,
            mean_cross,
            sd_cross,
            sigma: along.max(cross),
            fitted: f64::NAN,
            tail: tail_sigma(&along_errors, &cross_errors),
            tail_fitted: f64::NAN,
        });
    }
    let points: Vec<(f64, f64)> = bins.iter().map(|b| (b.time, b.sigma)).collect();
    let (sigma_scan, sigma_rate) = fit_line(&points);
    let tail_points: Vec<(f64, f64)> = bins.iter().map(|b| (b.time, b.tail)).collect();
    let (tail_sigma_scan, tail_sigma_rate) = fit_line(&tail_points);
    let envelope_points: Vec<(f64, f64)> = bins.iter().map(|b| (b.time, b.sigma.max(b.tail))).collect();
    let (envelope_sigma_scan, envelope_sigma_rate) = fit_line(&envelope_points);
    let mut max_residual: f64 = 0.0;
    let mut tail_max_residual: f64 = 0.0;
    for b in &mut bins {
        b.fitted = sigma_scan + sigma_rate * b.time;
        max_residual = max_residual.max((b.sigma - b.fitted).abs());
        b.tail_fitted = tail_sigma_scan + tail_sigma_rate * b.time;
        tail_max_residual = tail_max_residual.max((b.tail - b.tail_fitted).abs());
    }
    let path_frame = PathFrameFit::of(&bins);
    let path_frame_table = path_frame_table(&bins);
    let c = Calibration {
        spec: spec.clone(),
        bins,
        sigma_scan,
        sigma_rate,
        max_residual,
        tail_sigma_scan,
        tail_sigma_rate,
        tail_max_residual,
        envelope_sigma_scan,
        envelope_sigma_rate,
        path_frame,
        path_frame_table,
        unstable,
        slip: None,
    };
    Ok((c, windows))
}

/// Mean and sample standard deviation (0 for fewer than two values).
fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = if x.len() > 1 {
        x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// Edits the robot parameter file at `path`: `edit` sets values in the named table
/// (created if missing), the rest of the file (comments included) stays as it is.
fn edit_robot_file(path: &Path, table: &str, edit: impl FnOnce(&mut toml_edit::Item)) -> Result<(), RobotError> {
    let err = |kind| RobotError {
        path: path.display().to_string(),
        kind,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(RobotErrorKind::Io(e.to_string())))?;
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| err(RobotErrorKind::Toml(e.to_string())))?;
    if !doc.contains_table(table) {
        doc[table] = toml_edit::table();
    }
    edit(&mut doc[table]);
    std::fs::write(path, doc.to_string()).map_err(|e| err(RobotErrorKind::Io(e.to_string())))
}

/// A calibrated value as written: five decimals.
fn written(v: f64) -> toml_edit::Item {
    toml_edit::value((v * 1e5).round() / 1e5)
}

/// Writes the fitted model into the robot parameter file's `[planner]` table, keeping the
/// rest of the file (comments included) as it is.
/// `note`, when given, is written as a comment after σ_rate (e.g. the ground it was
/// calibrated on).
pub fn write_planner_model(
    path: &Path,
    sigma_scan: f64,
    sigma_rate: f64,
    note: Option<&str>,
) -> Result<(), RobotError> {
    edit_robot_file(path, "planner", |t| {
        t["sigma_scan"] = written(sigma_scan);
        t["sigma_rate"] = written(sigma_rate);
        if let (Some(note), Some(v)) = (note, t["sigma_rate"].as_value_mut()) {
            v.decor_mut().set_suffix(format!(" # {note}"));
        }
    })
}

/// Writes the direction-aware table into the robot parameter file's `[planner.path_frame]`
/// (values to five decimals), replacing one that is there and keeping the rest of the file.
pub fn write_path_frame(path: &Path, table: &PathFrameTable) -> Result<(), RobotError> {
    edit_robot_file(path, "planner", |t| {
        let array = |values: &[f64]| {
            let mut a = toml_edit::Array::new();
            for &v in values {
                a.push((v * 1e5).round() / 1e5);
            }
            toml_edit::value(a)
        };
        let mut sub = toml_edit::Table::new();
        sub.insert("times", array(&table.times));
        sub.insert("along", array(&table.along));
        sub.insert("cross", array(&table.cross));
        t["path_frame"] = toml_edit::Item::Table(sub);
    })
}

/// Writes a calibrated slip model into the robot parameter file's `[odometry]` table,
/// keeping the rest of the file as it is.
pub fn write_odometry_model(path: &Path, model: &slip::SlipModel) -> Result<(), RobotError> {
    edit_robot_file(path, "odometry", |t| {
        t["speed_factor"] = written(model.speed_factor);
        t["load_slip"] = written(model.load_slip);
        t["curvature_slip"] = written(model.curvature_slip);
        t["crab"] = written(model.crab);
    })
}

/// Writes a `[ground_drift]` table into the robot parameter file (replacing one that is
/// there), keeping the rest of the file as it is; values to five decimals.
pub fn write_ground_drift(path: &Path, table: &crate::robot::ground_drift::GroundDrift) -> Result<(), RobotError> {
    let err = |kind| RobotError {
        path: path.display().to_string(),
        kind,
    };
    let round = |v: f64| (v * 1e5).round() / 1e5;
    let mut rounded = table.clone();
    for g in &mut rounded.grounds {
        *g = crate::robot::ground_drift::GroundCalibration {
            speed_factor: round(g.speed_factor),
            load_slip: round(g.load_slip),
            curvature_slip: round(g.curvature_slip),
            crab: round(g.crab),
            sigma_rate: round(g.sigma_rate),
            sigma_start: round(g.sigma_start),
            lag: round(g.lag),
        };
    }
    #[derive(Serialize)]
    struct Wrapper<'a> {
        ground_drift: &'a crate::robot::ground_drift::GroundDrift,
    }
    let text = toml::to_string(&Wrapper { ground_drift: &rounded }).map_err(|e| err(RobotErrorKind::Toml(e.to_string())))?;
    let old = std::fs::read_to_string(path).map_err(|e| err(RobotErrorKind::Io(e.to_string())))?;
    let mut doc: toml_edit::DocumentMut = old
        .parse()
        .map_err(|e: toml_edit::TomlError| err(RobotErrorKind::Toml(e.to_string())))?;
    doc.remove("ground_drift");
    // The table goes at the end, in one piece (an edit in place would scatter its
    // `[[ground_drift.grounds]]` entries between the other tables).
    let kept = doc.to_string();
    let out = format!(
        "{}\n# Drift by ground, written by `sim calibrate --grounds --write` (robots/README.md).\n{text}",
        kept.trim_end()
    );
    std::fs::write(path, out).map_err(|e| err(RobotErrorKind::Io(e.to_string())))
}

/// The calibration as a text table.
pub fn calibration_table(c: &Calibration) -> String {
    let mut s = String::new();
    if let Some(slip) = &c.slip {
        s.push_str(&slip.table());
    }
    s.push_str("   t [s]  legs  along [m]  cross [m]  mean±sd along [m]  mean±sd cross [m]  σ [m]  fit [m]  tail σ [m]  tail fit [m]\n");
    for b in &c.bins {
        s.push_str(&format!(
            "{:>8.1} {:>5} {:>10.3} {:>10.3} {:>8.3} ± {:<7.3} {:>8.3} ± {:<7.3} {:>6.3} {:>8.3} {:>11.3} {:>13.3}\n",
            b.time,
            b.samples,
            b.along,
            b.cross,
            b.mean_along,
            b.sd_along,
            b.mean_cross,
            b.sd_cross,
            b.sigma,
            b.fitted,
            b.tail,
            b.tail_fitted
        ));
    }
    let (along_bias, cross_bias) = c.bias_share();
    s.push_str(&format!(
        "bias (the legs' mean error) is {:.0} % of the squared along-track error at the end and {:.0} % of the cross-track; the rest varies between legs; mean within 0.2 sd at every time: {}\n",
        100.0 * along_bias,
        100.0 * cross_bias,
        if c.unbiased_within(0.2) { "yes" } else { "no" }
    ));
    s.push_str(&format!(
        "fit: σ(t) = {:.4} m + {:.5} m/s · t (largest residual {:.3} m)\n",
        c.sigma_scan, c.sigma_rate, c.max_residual
    ));
    s.push_str(&format!(
        "tail fit (90/95/99 % quantiles of |along| and |cross| as normal σ): σ(t) = {:.4} m + {:.5} m/s · t (largest residual {:.3} m)\n",
        c.tail_sigma_scan, c.tail_sigma_rate, c.tail_max_residual
    ));
    s.push_str(&format!(
        "envelope fit (the larger σ at every time): σ(t) = {:.4} m + {:.5} m/s · t\n",
        c.envelope_sigma_scan, c.envelope_sigma_rate
    ));
    let f = &c.path_frame;
    s.push_str(&format!(
        "per axis (RMS): along σ(t) = {:.4} m + {:.5} m/s · t or {:.5}·t^{:.2}; across σ(t) = {:.4} m + {:.5} m/s · t or {:.5}·t^{:.2}\n",
        f.along_scan, f.along_rate, f.along_power.0, f.along_power.1, f.cross_scan, f.cross_rate, f.cross_power.0, f.cross_power.1
    ));
    if !c.unstable.is_empty() {
        s.push_str(&format!(
            "{} of {} legs went unstable and are left out of the fit:\n",
            c.unstable.len(),
            c.spec.legs
        ));
        for u in &c.unstable {
            s.push_str(&format!("  leg {} (seed {}): {}\n", u.leg, u.seed, u.reason));
        }
    }
    s
}

#[cfg(test)]
mod tests;
