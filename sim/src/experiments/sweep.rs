//! Δc sweeps: the planner's risk tolerance over a list × worlds × plants × risk semantics,
//! every cell a Monte Carlo batch with the same seeds (common random numbers, so the cells
//! differ by Δc, plant and semantics only). Both plants plan with the robot's settings, so
//! they execute the same kind of plans.

use std::sync::Arc;

use bliss_planner::{MilpPlanner, RiskMeasure, RiskSemantics, World, WorldError};
use indicatif::ProgressBar;
use serde::Serialize;

use std::sync::atomic::AtomicBool;

use crate::episode::EpisodeSettings;
use crate::episode::RunOutcome;
use crate::experiments::batch::{run_episodes, Cell};
use crate::plants::full_body::FullBodyPlant;
use crate::plants::point_mass::{PointMassParams, PointMassPlant};
use crate::plants::Plant;
use crate::report::summary::Summary;
use crate::robot::Robot;

/// The default Δc list of `sim sweep`.
pub const DEFAULT_RISKS: [f64; 6] = [0.01, 0.05, 0.1, 0.2, 0.3, 0.4];

/// Which plant a sweep cell runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SweepPlant {
    PointMass,
    FullBody,
}

impl SweepPlant {
    pub fn label(self) -> &'static str {
        match self {
            SweepPlant::PointMass => "point-mass",
            SweepPlant::FullBody => "full-body",
        }
    }
}

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    pub risks: Vec<f64>,
    pub semantics: Vec<RiskSemantics>,
    /// Under episode semantics, each of these measures gets its own cells (per-step
    /// semantics ignores the measure: one cell). Empty: the worlds' own.
    pub measures: Vec<RiskMeasure>,
    pub plants: Vec<SweepPlant>,
    /// The point mass's error model and scale (its cells only). Default: the paper's.
    pub point_mass: PointMassParams,
    /// The point mass's cells plan with the world's own settings (the paper's: its speed,
    /// step time, σ model, no body inflation) instead of the robot's. Default false: both
    /// plants run the same plans. The point has no size, so under the robot's inflation
    /// it collides less often than the plans' probability (over inflated obstacles) says.
    pub point_mass_world_settings: bool,
    /// Episodes per cell.
    pub runs: usize,
    /// Batch seed, the same for every cell.
    pub seed: u64,
}

impl SweepSpec {
    /// Number of episodes the sweep runs over `worlds` worlds.
    pub fn episodes(&self, worlds: usize) -> u64 {
        let splits: usize = self.semantics.iter().map(|&s| self.measures_of(s).len()).sum();
        (self.risks.len() * splits * self.plants.len() * self.runs * worlds) as u64
    }

    /// The measures `semantics` gets cells for (None: the world's own).
    fn measures_of(&self, semantics: RiskSemantics) -> Vec<Option<RiskMeasure>> {
        if semantics == RiskSemantics::PerStep || self.measures.is_empty() {
            vec![None]
        } else {
            self.measures.iter().copied().map(Some).collect()
        }
    }
}

/// One cell of a sweep: a world with the cell's Δc and semantics (planned with the robot's
/// settings, or the world's own for the point mass when asked), run on one plant.
pub struct SweepCell {
    pub world: World,
    pub plant: SweepPlant,
}

/// The sweep's cells in order: worlds, then semantics, then measures, then Δc, then plants.
pub fn sweep_cells(worlds: &[World], robot: &Robot, spec: &SweepSpec) -> Result<Vec<SweepCell>, WorldError> {
    let mut cells = Vec::new();
    for world in worlds {
        let robot_base = robot.planner_config_for(world);
        for &semantics in &spec.semantics {
            for measure in spec.measures_of(semantics) {
                for &risk in &spec.risks {
                    for &plant in &spec.plants {
                        let own = plant == SweepPlant::PointMass && spec.point_mass_world_settings;
                        let mut cfg = if own { world.planner.clone() } else { robot_base.clone() };
                        cfg.risk = risk;
                        cfg.risk_semantics = semantics;
                        if let Some(m) = measure {
                            cfg.risk_measure = m;
                        }
                        cells.push(SweepCell {
                            world: world.with_planner(cfg)?,
                            plant,
                        });
                    }
                }
            }
        }
    }
    Ok(cells)
}

/// A plant factory for `plant` (the full body is `robot`).
pub fn plant_maker(plant: SweepPlant, robot: Arc<Robot>, point_mass: PointMassParams) -> impl Fn() -> Box<dyn Plant> + Sync {
    move || -> Box<dyn Plant> {
        match plant {
            SweepPlant::FullBody => Box::new(FullBodyPlant::new(robot.clone())),
            SweepPlant::PointMass => Box::new(PointMassPlant::new(point_mass)),
        }
    }
}

/// The batch cells of a sweep's cells (the MILP planner, the plant of `makers[i]`, the
/// sweep's seed).
pub fn sweep_jobs<'a, M>(cells: &'a [SweepCell], makers: &'a [M], seed: u64) -> Vec<Cell<'a>>
where
    M: Fn() -> Box<dyn Plant> + Sync,
{
    cells
        .iter()
        .zip(makers)
        .map(|(c, m)| Cell {
            world: &c.world,
            planner: &MilpPlanner,
            make_plant: m,
            seed,
        })
        .collect()
}

/// The summary of every cell from its runs.
pub fn sweep_summaries(cells: &[SweepCell], runs: &[Vec<RunOutcome>]) -> Vec<Summary> {
    cells
        .iter()
        .zip(runs)
        .map(|(c, r)| Summary::new(&c.world.name, "milp", c.plant.label(), &c.world.planner, r))
        .collect()
}

/// Runs the sweep. `worlds` carry the planner settings to start from (Δc and the semantics
/// are replaced per cell); every world is planned with the robot's settings. All cells'
/// episodes run in one parallel pool; `on_cell` sees each cell as its last episode ends.
pub fn run_sweep(
    worlds: &[World],
    robot: Arc<Robot>,
    spec: &SweepSpec,
    settings: &EpisodeSettings,
    progress: Option<&ProgressBar>,
    on_cell: impl Fn(&Summary) + Sync,
) -> Result<Vec<Summary>, WorldError> {
    let cells = sweep_cells(worlds, &robot, spec)?;
    let makers: Vec<_> = cells
        .iter()
        .map(|c| plant_maker(c.plant, robot.clone(), spec.point_mass))
        .collect();
    let jobs = sweep_jobs(&cells, &makers, spec.seed);
    let episodes: Vec<(usize, usize)> = (0..cells.len())
        .flat_map(|c| (0..spec.runs).map(move |r| (c, r)))
        .collect();
    let done = std::sync::Mutex::new(vec![Vec::new(); cells.len()]);
    let never = AtomicBool::new(false);
    run_episodes(&jobs, &episodes, settings, &never, progress, &|c, r, o| {
        let mut d = done.lock().expect("no panics while counting");
        d[c].push((r, o.clone()));
        if d[c].len() == spec.runs {
            let mut runs = d[c].clone();
            runs.sort_by_key(|(r, _)| *r);
            let runs: Vec<RunOutcome> = runs.into_iter().map(|(_, o)| o).collect();
            drop(d);
            on_cell(&sweep_summaries(std::slice::from_ref(&cells[c]), &[runs])[0]);
        }
    });
    let mut d = done.into_inner().expect("no panics while counting");
    let runs: Vec<Vec<RunOutcome>> = d
        .iter_mut()
        .map(|c| {
            c.sort_by_key(|(r, _)| *r);
            c.iter().map(|(_, o)| o.clone()).collect()
        })
        .collect();
    Ok(sweep_summaries(&cells, &runs))
}
