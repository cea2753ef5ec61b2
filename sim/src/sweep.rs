//! Δc sweeps: the planner's risk tolerance over a list × worlds × plants × risk semantics,
//! every cell a Monte Carlo batch with the same seeds (common random numbers, so the cells
//! differ by Δc, plant and semantics only). Both plants plan with the robot's settings, so
//! they execute the same kind of plans.

use std::sync::Arc;

use bliss_planner::{MilpPlanner, RiskSemantics, World, WorldError};
use indicatif::ProgressBar;
use serde::Serialize;

use crate::batch::run_batch;
use crate::episode::EpisodeSettings;
use crate::full_body::FullBodyPlant;
use crate::plant::Plant;
use crate::point_mass::{PointMassParams, PointMassPlant};
use crate::robot::Robot;
use crate::summary::Summary;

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
    pub plants: Vec<SweepPlant>,
    /// Episodes per cell.
    pub runs: usize,
    /// Batch seed, the same for every cell.
    pub seed: u64,
}

impl SweepSpec {
    /// Number of episodes the sweep runs over `worlds` worlds.
    pub fn episodes(&self, worlds: usize) -> u64 {
        (self.risks.len() * self.semantics.len() * self.plants.len() * self.runs * worlds) as u64
    }
}

/// Runs the sweep. `worlds` carry the planner settings to start from (Δc and the semantics
/// are replaced per cell); every world is planned with the robot's settings. `on_cell` sees
/// each finished cell.
pub fn run_sweep(
    worlds: &[World],
    robot: Arc<Robot>,
    spec: &SweepSpec,
    settings: &EpisodeSettings,
    progress: Option<&ProgressBar>,
    mut on_cell: impl FnMut(&Summary),
) -> Result<Vec<Summary>, WorldError> {
    let mut rows = Vec::new();
    for world in worlds {
        let base = robot.planner_config(&world.planner);
        for &semantics in &spec.semantics {
            for &risk in &spec.risks {
                let mut cfg = base.clone();
                cfg.risk = risk;
                cfg.risk_semantics = semantics;
                let cell = world.with_planner(cfg)?;
                for &plant in &spec.plants {
                    let r = robot.clone();
                    let make = move || -> Box<dyn Plant> {
                        match plant {
                            SweepPlant::FullBody => Box::new(FullBodyPlant::new(r.clone())),
                            SweepPlant::PointMass => Box::new(PointMassPlant::new(PointMassParams::default())),
                        }
                    };
                    let runs = run_batch(&cell, &MilpPlanner, &make, spec.runs, spec.seed, settings, progress);
                    let s = Summary::new(&cell.name, "milp", plant.label(), &cell.planner, &runs);
                    on_cell(&s);
                    rows.push(s);
                }
            }
        }
    }
    Ok(rows)
}
