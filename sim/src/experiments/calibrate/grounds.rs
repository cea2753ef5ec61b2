//! `sim calibrate --grounds`: the drift calibration on a grid of grounds (Coulomb friction
//! × screw-traction factor × gravity), giving the robot's `[ground_drift]` table
//! (`crate::robot::ground_drift`): per ground the fitted slip model and σ_rate.
//!
//! Each ground is open, level ground of that friction under one terrain patch of that
//! traction (the world's random ground fields on, as in every calibration), at that
//! gravity. The robot's own calibration ground (Earth's ice: the default friction,
//! traction 1, Earth's gravity) is not driven again: its entry is the robot's own
//! `[odometry]` slip model and `[planner]` σ_rate, so that a world on that ground plans and
//! drives exactly as without the table.

use std::sync::Arc;

use bliss_planner::world::DEFAULT_GRAVITY;
use bliss_planner::{World, WorldError};
use serde::Serialize;

use super::slip::calibrate_odometry;
use super::{Calibration, CalibrationSpec};
use crate::experiments::convergence::ConvergenceError;
use crate::robot::ground_drift::{GroundCalibration, GroundDrift};
use crate::robot::Robot;

/// The grid's axes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroundGrid {
    pub frictions: Vec<f64>,
    pub tractions: Vec<f64>,
    pub gravities: Vec<f64>,
}

impl Default for GroundGrid {
    /// Ice to packed regolith (friction 0.1, 0.5), soft to firm (traction 0.8, 1, 1.2),
    /// Enceladus to Earth (0.113, 9.81 m/s²): 12 grounds.
    fn default() -> Self {
        Self {
            frictions: vec![0.1, 0.5],
            tractions: vec![0.8, 1.0, 1.2],
            gravities: vec![0.113, DEFAULT_GRAVITY],
        }
    }
}

pub use crate::robot::ground_drift::is_own_ground;

/// Open level ground of this friction, covered by one patch of this traction, at this
/// gravity (the world's errors for out-of-range values).
pub fn ground_world(friction: f64, traction: f64, gravity: f64) -> Result<World, WorldError> {
    let text = format!(
        "name = \"ground f{friction} t{traction} g{gravity}\"\nstart = [0.0, 0.0]\ngoal = [1.0, 0.0]\n\
         bounds = {{ min = [-200.0, -200.0], max = [200.0, 200.0] }}\n\
         ground_friction = {friction}\ngravity = {gravity}\n\
         [[terrain.patches]]\nname = \"ground\"\nvertices = [[-200.0, -200.0], [200.0, -200.0], [200.0, 200.0], [-200.0, 200.0]]\n\
         friction = {friction}\ntraction = {traction}\n"
    );
    World::from_toml_str(&text, "<calibration ground>")
}

/// One ground's result.
#[derive(Debug, Clone, Serialize)]
pub struct GroundResult {
    pub friction: f64,
    pub traction: f64,
    pub gravity: f64,
    pub entry: GroundCalibration,
    /// The robot file's own values (not driven again).
    pub own: bool,
    /// The calibration behind a driven entry.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<Calibration>,
}

/// Why a ground gives no entry.
#[derive(Debug, thiserror::Error)]
pub enum GroundError {
    #[error(transparent)]
    Run(#[from] ConvergenceError),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("ground friction {friction}, traction {traction}, g {gravity}: {legs} legs went unstable; a fit without them is biased low")]
    Unstable {
        friction: f64,
        traction: f64,
        gravity: f64,
        legs: usize,
    },
    #[error("ground friction {friction}, traction {traction}, g {gravity}: the fitted σ_rate {rate} is not positive")]
    NoGrowth {
        friction: f64,
        traction: f64,
        gravity: f64,
        rate: f64,
    },
}

/// Calibrates `robot` on every ground of `grid` with `spec`'s legs; `fit` picks the line
/// (σ at the scan, σ_rate) of a calibration (the envelope, tail or RMS fit). A ground's
/// σ_start is that line's intercept above the robot's σ_scan (0 when below). `on_ground`
/// sees each result.
pub fn calibrate_grounds(
    robot: &Arc<Robot>,
    spec: &CalibrationSpec,
    grid: &GroundGrid,
    fit: &dyn Fn(&Calibration) -> (f64, f64),
    on_ground: &mut dyn FnMut(&GroundResult),
) -> Result<(GroundDrift, Vec<GroundResult>), GroundError> {
    let mut results = Vec::new();
    for (friction, traction, gravity) in GroundDrift::grid(&grid.frictions, &grid.tractions, &grid.gravities) {
        let result = if is_own_ground(friction, traction, gravity) {
            GroundResult {
                friction,
                traction,
                gravity,
                entry: GroundCalibration::of(&robot.params.odometry, robot.params.planner.sigma_rate, 0.0),
                own: true,
                calibration: None,
            }
        } else {
            let world = ground_world(friction, traction, gravity)?;
            let (fitted, c) = calibrate_odometry(robot.clone(), &spec.clone().on_world(&world))?;
            if !c.unstable.is_empty() {
                return Err(GroundError::Unstable {
                    friction,
                    traction,
                    gravity,
                    legs: c.unstable.len(),
                });
            }
            let (scan, r) = fit(&c);
            if !(r > 0.0) {
                return Err(GroundError::NoGrowth {
                    friction,
                    traction,
                    gravity,
                    rate: r,
                });
            }
            let start = (scan - robot.params.planner.sigma_scan).max(0.0);
            GroundResult {
                friction,
                traction,
                gravity,
                entry: GroundCalibration::of(&fitted.params.odometry, r, start),
                own: false,
                calibration: Some(c),
            }
        };
        on_ground(&result);
        results.push(result);
    }
    let table = GroundDrift {
        frictions: grid.frictions.clone(),
        tractions: grid.tractions.clone(),
        gravities: grid.gravities.clone(),
        grounds: results.iter().map(|r| r.entry).collect(),
    };
    Ok((table, results))
}
